"""The scalar engine: one simulated run = one call of the core's ``run_loop``.

:func:`simulate` is the one place a simulated run is assembled (scenario,
start pose, controller, seed, duration, interval, recorders, optional sensor
model -> result row); :func:`run` does it for a :class:`Job`, and ``compare``
and tuning call it with controllers from :mod:`sim.controllers`.

A run is described by a :class:`Job` (scenario, start, seed, duration and the
settings); an *engine* is a function ``engine(jobs, progress=None) -> results``
taking a list of jobs and returning one result dict per job, in order. This
module's :func:`run_jobs` is the ``"scalar"`` engine (pure Python, no numpy);
:func:`get_engine` resolves engine names, so others (``"batch"``,
``sim.batch.run_jobs``) plug in behind the same job description.

Random streams: ``minitaxis.seeding.stream(seed, name)``: ``"learner"`` feeds
the learner (three uniforms per decision), ``"motion"`` the motion primitives
(two per decision), ``"world"`` the field's and the sensor's noise (in that
order, one normal each per reading when that noise is on).

Result dict, the *result row* of both engines (JSON-compatible,
:func:`result_row`, keys :data:`RESULT_KEYS`): ``scenario``, ``start_index``, ``start``
``[x, y]``, ``heading_deg``, ``seed``, ``arrival_s``, ``crossing_s``,
``closest_m``, ``retention``, ``decoy_arrival_s``, ``ended_at`` (see
:mod:`sim.metrics`), ``decisions``, ``bumps``, ``final`` ``[x, y,
heading_deg]``, ``start_x``, ``start_y``, ``start_heading_deg`` (the start
pose again, flat: drawn from the seed in a room with random starts),
``engine`` (``"scalar"`` or ``"batch"``: which engine ran it), and
``action_bins`` when the job asks for them.
"""

import dataclasses
import importlib
import math
from typing import Any, Callable, Iterable, Mapping, Optional

from minitaxis import controllers as registry
from minitaxis import limits, outputs
from minitaxis.errors import BadReading
from minitaxis.loop import DEFAULT_INTERVAL_S, run_loop
from minitaxis.seeding import stream
from minitaxis.trace import CsvTrace, heading_deg
from sim import controllers
from sim.metrics import ActionBins, Decoys, Metrics
from sim.rooms import Room
from sim.scenarios import scenario as build_scenario
from sim.world import SimPorts, World

__all__ = ["Job", "simulate", "sim_ports", "run_observer", "run_measured", "result_row",
           "RESULT_KEYS", "trace_recorder", "rows_recorder", "run", "run_job", "run_jobs",
           "check_job", "get_engine", "ENGINES", "DEFAULT_DURATION_S", "RowRecorder"]

DEFAULT_DURATION_S = 800.0  # thesis section 5.2: simulated runs last 800 s

# The result row of one run, in this order (both engines): see the module docstring.
RESULT_KEYS = ("scenario", "start_index", "start", "heading_deg", "seed", "arrival_s",
               "crossing_s", "closest_m", "retention", "decoy_arrival_s", "ended_at",
               "decisions", "bumps", "final", "start_x", "start_y", "start_heading_deg",
               "engine")


@dataclasses.dataclass(frozen=True)
class Job:
    """Everything that determines one run (two equal jobs give the same result, bit for bit).

    ``controller`` is a name of the registry (:mod:`minitaxis.controllers`);
    ``controller_settings`` are its own settings as it runs them (its variant's
    included: the learner's are :class:`~minitaxis.Params` settings),
    ``motion_settings`` and ``scenario_settings`` the motion primitives' and the
    scenario's; each holds only the settings that differ from the defaults.
    ``interval_s`` is the interval the controller runs at (its own, or the
    loop's). ``start_index`` picks one of the scenario's starts (a room with
    random starts draws it from ``seed``); ``start`` and ``heading_deg`` override
    it when given. A room file runs with the scenario setting ``room`` (its path):
    ``Job(name, scenario_settings={"room": "my-room.toml"})``. ``trace_path``:
    write the trace CSV there. ``action_bins``: also count action 0 by
    heading-error bin. ``watchdog_s``: enable the drive watchdog (None: off, as in
    the study).
    """

    scenario: str
    start_index: int = 0
    seed: int = 0
    duration_s: float = DEFAULT_DURATION_S
    interval_s: float = DEFAULT_INTERVAL_S
    controller_settings: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    motion_settings: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    scenario_settings: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    start: Optional[tuple] = None
    heading_deg: Optional[float] = None
    trace_path: Optional[str] = None
    action_bins: bool = False
    watchdog_s: Optional[float] = None
    controller: str = registry.DEFAULT

    def __post_init__(self):
        # the bounds every way in shares (minitaxis.limits): a run of at most 10**7 decisions
        limits.duration(self.duration_s, limits.interval(self.interval_s, "interval_s"),
                        "duration_s", zero_ok=True)

    def build_scenario(self) -> Room:
        """The job's :class:`~sim.rooms.Room`."""
        return build_scenario(self.scenario, **dict(self.scenario_settings))

    def pose(self, scen: Room) -> tuple:
        """``(x, y, heading_deg)`` the run starts from (a random start: drawn from the
        job's seed)."""
        x, y, h = scen.start(self.start_index, self.seed)
        if self.start is not None:
            x, y = self.start
        if self.heading_deg is not None:
            h = self.heading_deg
        return float(x), float(y), float(h)


class RowRecorder:
    """Loop recorder that keeps trace rows in memory, as tuples in ``COLUMNS`` order
    (heading in degrees, empty cells as None)."""

    def __init__(self, pose, rows=None):
        self.pose = pose
        self.rows = [] if rows is None else rows

    def __call__(self, t, reading, controller, hazard):
        x, y, h = self.pose.pose()
        if reading is None:
            self.rows.append((t, x, y, heading_deg(h), None, None, None, None, None, hazard))
        else:
            self.rows.append((t, x, y, heading_deg(h), reading, controller.phase,
                              controller.state, controller.action, controller.reward, hazard))


class _Fanout:
    def __init__(self, recorders):
        self.recorders = recorders

    def __call__(self, t, reading, controller, hazard):
        for r in self.recorders:
            r(t, reading, controller, hazard)


def trace_recorder(file) -> Callable[[SimPorts], Callable]:
    """A recorder factory for :func:`simulate`: the trace CSV into the open text ``file``
    (the core's :class:`~minitaxis.trace.CsvTrace`)."""
    return lambda sim: CsvTrace(file, pose=sim.pose, flush=False)


def rows_recorder(rows: list) -> Callable[[SimPorts], Callable]:
    """A recorder factory for :func:`simulate`: the trace rows appended to ``rows`` as
    tuples (:class:`RowRecorder`)."""
    return lambda sim: RowRecorder(sim.pose, rows)


def sim_ports(world: World, scen: Room, seed: int, sensor_model=None) -> SimPorts:
    """The run's ports over ``world`` (:class:`~sim.world.SimPorts`): the room's
    sensor (:meth:`sim.rooms.Room.sensor`: its light, offset, noise, quantum, ...) on
    ``stream(seed, "world")``, or what ``sensor_model.sensor(world, scen, front, rng)``
    makes of it, ``rng`` a fresh copy of that stream (:class:`sim.stereo.StereoModel`:
    two sensors)."""
    sim = SimPorts(world, scen.sensor(world, stream(seed, "world")))
    if sensor_model is not None:
        sim.sensor = sensor_model.sensor(world, scen, sim.sensor, stream(seed, "world"))
    return sim


def result_row(scenario: str, start_index: Optional[int], seed: int, pose, metrics: Mapping,
               decisions: int, bumps: int, final, action_bins: Optional[dict] = None,
               engine: str = "scalar") -> dict:
    """One run's result row, :data:`RESULT_KEYS` in order (both engines build it here).

    ``pose``: the start ``(x, y, heading_deg)``; ``metrics``: the
    :meth:`sim.metrics.Metrics.result` keys, and ``decoy_arrival_s`` and
    ``ended_at`` (None when left out); ``final``: ``(x, y, heading_deg)`` at the
    end; ``engine``: the engine's name; ``action_bins``
    (:meth:`sim.metrics.ActionBins.result`) is added when given.
    """
    x, y, h = pose
    out = {"scenario": scenario, "start_index": start_index, "start": [x, y], "heading_deg": h,
           "seed": seed, "arrival_s": metrics["arrival_s"], "crossing_s": metrics["crossing_s"],
           "closest_m": metrics["closest_m"], "retention": metrics["retention"],
           "decoy_arrival_s": metrics.get("decoy_arrival_s"),
           "ended_at": metrics.get("ended_at"), "decisions": decisions, "bumps": bumps,
           "final": list(final), "start_x": x, "start_y": y, "start_heading_deg": h,
           "engine": engine}
    if action_bins is not None:
        out["action_bins"] = action_bins
    return out


def run_observer(scen: Room, x: float, y: float) -> tuple:
    """``(metrics, observer)`` of a run from ``(x, y)`` in ``scen``: the target's
    :class:`~sim.metrics.Metrics`, and the world's observer (the metrics themselves, or a
    :class:`~sim.metrics.Decoys` over them in a room with decoys)."""
    metrics = Metrics(scen.peak, (x, y), scen.capture_radius, scen.crossing_radius)
    if scen.decoys:
        return metrics, Decoys(metrics, scen.decoys, (x, y), scen.capture_radius)
    return metrics, metrics


def run_measured(scen: Room, metrics: Metrics, observer, world: World) -> dict:
    """The measured part of a result row (:meth:`sim.metrics.Metrics.result`,
    ``decoy_arrival_s`` and ``ended_at``) of a run whose :func:`run_observer` gave
    ``(metrics, observer)``, its robot now where ``world`` holds it."""
    measured = metrics.result()
    measured["decoy_arrival_s"] = observer.arrival if observer is not metrics else None
    measured["ended_at"] = scen.ended_at(world.x, world.y)
    return measured


def simulate(scen: Room, pose: tuple, controller, seed: int,
             duration_s: float = DEFAULT_DURATION_S, interval_s: float = DEFAULT_INTERVAL_S,
             recorders: Iterable[Callable[[SimPorts], Callable]] = (), sensor_model=None, *,
             start_index: Optional[int] = None, watchdog_s: Optional[float] = None,
             action_bins: bool = False) -> dict:
    """Simulate one run and return its result row: the one place a simulated run is assembled.

    ``scen``: a :class:`~sim.rooms.Room` (field, arena, sensor model,
    zones); ``pose``: the start ``(x, y, heading_deg)``; ``controller``: any
    controller for :func:`minitaxis.loop.run_loop` (:func:`sim.controllers.build`
    makes one by name on the seeded streams); ``seed``: the run's seed, which
    fixes the world's noise, ``stream(seed, "world")``; ``duration_s``,
    ``interval_s``: the run's length and decision interval; ``recorders``:
    factories ``make(ports) -> recorder`` (:func:`trace_recorder`,
    :func:`rows_recorder`, or your own given the run's
    :class:`~sim.world.SimPorts`); ``sensor_model``: None for the scenario's
    single sensor, else see :func:`sim_ports` (:func:`sim.controllers.sensor_model`
    gives a controller's). Keyword-only: ``start_index`` (copied into the row),
    ``watchdog_s`` (the drive watchdog, None off), ``action_bins`` (count action
    0 by heading-error bin into the row).

    Builds the :class:`~sim.metrics.Metrics` observer, the
    :class:`~sim.world.World` at ``pose`` inside the scenario's arena, the ports
    (:func:`sim_ports`) and the recorders, runs the core's ``run_loop`` and
    returns :func:`result_row`. Deterministic: the same arguments give the same
    row, bit for bit.
    """
    x, y, h = pose
    metrics, watch = run_observer(scen, x, y)
    world = World(x, y, math.radians(h), arena=scen.arena, observer=watch, watchdog=watchdog_s)
    sim = sim_ports(world, scen, seed, sensor_model)
    chain = [make(sim) for make in recorders]
    bins = None
    if action_bins:
        bins = ActionBins(sim.pose, scen.peak)
        chain.append(bins)
    recorder = None if not chain else chain[0] if len(chain) == 1 else _Fanout(chain)
    decisions = run_loop(controller, sim.sensor, sim.drive, sim.clock, interval_s,
                         duration=duration_s, hazards=sim.hazards, recorder=recorder)
    measured = run_measured(scen, metrics, watch, world)
    return result_row(scen.name, start_index, seed, (x, y, h), measured, decisions,
                      world.bumps, (world.x, world.y, heading_deg(world.heading)),
                      None if bins is None else bins.result())


def run(job: Job, scen: Optional[Room] = None, controller=None, trace=None,
        rows: Optional[list] = None, sensor_model=None) -> dict:
    """Run ``job`` once through :func:`simulate`; return its result dict.

    ``scen``: the job's scenario, already built (saves re-reading a profile);
    ``controller``: any controller (default: ``job.controller`` on the job's settings
    and seed, :func:`sim.controllers.build`); ``trace``: an open text file for the trace
    CSV; ``rows``: a list that receives the trace rows as tuples
    (:class:`RowRecorder`); ``sensor_model``: as for :func:`simulate` (default: the one
    ``job.controller`` needs when the controller is the job's).
    """
    if scen is None:
        scen = job.build_scenario()
    if controller is None:
        controller = controllers.build(job.controller, job.seed, job.controller_settings,
                                       job.motion_settings)
        if sensor_model is None:
            sensor_model = controllers.sensor_model(job.controller)
    recorders = []
    if trace is not None:
        recorders.append(trace_recorder(trace))
    if rows is not None:
        recorders.append(rows_recorder(rows))
    return simulate(scen, job.pose(scen), controller, job.seed, job.duration_s, job.interval_s,
                    recorders, sensor_model, start_index=job.start_index,
                    watchdog_s=job.watchdog_s, action_bins=job.action_bins)


def describe_run(job: Job) -> str:
    """The words that name ``job``'s run in a message: ``the run of CONTROLLER in SCENARIO
    from start I with seed S`` (both engines' failures name a run so)."""
    return "the run of %s in %s from start %d with seed %d" % (
        job.controller, job.scenario, job.start_index, job.seed)


def run_job(job: Job, scen: Optional[Room] = None, controller=None,
            sensor_model=None) -> dict:
    """:func:`run`, writing the trace CSV to ``job.trace_path`` when it is set. A reading
    that is not finite (:class:`~minitaxis.errors.BadReading`, a room's sensor model's)
    is re-raised naming the run (:func:`describe_run`); its trace is not written."""
    try:
        if not job.trace_path:
            return run(job, scen, controller=controller, sensor_model=sensor_model)
        # written whole or not at all, never through a link into another run's file
        with outputs.replacing("trace", job.trace_path, protect=False) as f:
            return run(job, scen, controller=controller, trace=f, sensor_model=sensor_model)
    except BadReading as e:
        raise BadReading("%s: %s" % (describe_run(job), e)) from None


def check_job(job: Job) -> Job:
    """The one validator of a job's run description, for both engines: the controller (a
    name of the registry), the decision interval (the message of
    :func:`minitaxis.loop.run_loop`), the duration and the watchdog. (The settings are validated by the controllers' own constructors,
    which both engines call.) Raises :class:`~minitaxis.errors.BadParameter`."""
    from minitaxis.errors import BadParameter

    registry.get(job.controller)
    for name, value, positive in (("interval", job.interval_s, True),
                                  ("duration", job.duration_s, False)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or (positive and not value > 0):
            raise BadParameter("%s=%r is invalid: expected seconds%s"
                               % (name, value, " > 0" if positive else ""))
    w = job.watchdog_s
    if w is not None and (isinstance(w, bool) or not isinstance(w, (int, float))
                          or not w > 0 or not math.isfinite(w)):
        raise BadParameter("watchdog=%r is invalid: expected seconds > 0 or None" % (w,))
    return job


def _scenario_key(job):
    return job.scenario, tuple(sorted(dict(job.scenario_settings).items()))


def run_jobs(jobs, progress: Optional[Callable[[int, int, Job], None]] = None) -> list:
    """The ``"scalar"`` engine: run every job in order; ``progress(done, total, job)``
    is called after each. Scenarios are built once per distinct setting."""
    cache = {}
    results = []
    jobs = list(jobs)
    for job in jobs:
        check_job(job)
    for i, job in enumerate(jobs):
        key = _scenario_key(job)
        scen = cache.get(key)
        if scen is None:
            scen = cache[key] = job.build_scenario()
        results.append(run_job(job, scen))
        if progress is not None:
            progress(i + 1, len(jobs), job)
    return results


ENGINES = {"scalar": "sim.engine:run_jobs", "batch": "sim.batch:run_jobs"}


def get_engine(name: str) -> Callable:
    """The engine function called ``name`` (``"scalar"`` or ``"batch"``).

    Raises ``LookupError`` naming what is missing when the engine is unknown or
    cannot be imported (the batch engine needs numpy: ``pip install -e '.[sim]'`` in the clone).
    """
    target = ENGINES.get(name)
    if target is None:
        raise LookupError("unknown engine %r: expected one of %s" % (name, ", ".join(ENGINES)))
    module, _, attr = target.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as e:
        raise LookupError("engine %r is not available (%s)" % (name, e))

