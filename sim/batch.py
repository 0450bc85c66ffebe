"""The ``"batch"`` engine: many simulated runs at once, vectorised over robots with numpy.

``run_jobs(jobs, progress=None) -> [result]`` takes the same
:class:`sim.engine.Job` list as the scalar engine and returns the same result
dicts, in order, with ``"engine": "batch"``. Every controller has a batch form
(:mod:`sim.batch_controllers`). Jobs are grouped only where the arithmetic
differs: the controller kind (for the learner, its variant switches), the
scenario (its field) and the watchdog; within a group every robot has its own
settings, decision interval and duration. A group is split into
:data:`MAX_ROBOTS` chunks for memory only. Groups that share the scenarios'
geometry and the watchdog run in one slot loop where that gives every robot
the same bits as its group's own batch (:func:`plan_merges`): one world and
one set of metrics move all their robots, each group's controller decides for
its own slice, so a slot's motion and metrics are paid once, not once per
controller kind.

Stepping: robot ``i`` takes its decisions at ``k * interval_i`` while
``k * interval_i < duration_i - 1e-9`` (as :func:`minitaxis.loop.run_loop`);
*slot* ``k`` is every robot's ``k``-th decision, each at its own time, so
independent robots need no shared clock. The robots are sorted by their number
of slots, longest first, so the robots still running are always a prefix:
when runs end, their results are taken and every array is cut to the prefix
(a view, no copy). Per slot ``k``:

1. the world advances every running robot along its held command from its
   slot ``k - 1`` to slot ``k`` (exact arcs, walls, watchdog;
   :mod:`sim.batch_world`; robots whose run ends here advance to their end),
   handing each piece to the metrics (:mod:`sim.batch_metrics`);
2. a robot that met a wall is stopped and skips this decision ("bump");
3. every other robot reads its sensor (one, or two for a two-sensor
   controller), its controller decides and sets the command, clipped to the
   Create 3 limits.

A shared clock (several robots in one room, bodies colliding) is a schedule in
which the robots of a room take their slots at the same times: step 1 then
moves a room's robots together, which is where contacts between them are
solved; nothing in steps 2-3 changes (a robot that does not decide at a slot
is skipped, as on a bump).

The random numbers come from counter-based per-robot streams
(:mod:`sim.batch_rng`), not from the scalar engine's ``random.Random``
streams, so a seed gives a different (equally distributed) run than under the
scalar engine, but the same run whichever jobs share its batch.
Statistical agreement with the scalar engine is tested in
``tests/test_batch_engine.py`` and ``tests/test_batch_controllers.py``; the
per-robot equality of the decisions with the scalar controllers fed the
recorded readings and uniforms (``record=True``) in ``tests/test_batch_exact.py``
and ``tests/test_batch_controllers.py``.

A reading or command that is not finite stops that robot only: the others run
to their end, and :func:`run_jobs` then raises :class:`RunFailed` naming the run
(controller, scenario, start, seed) and carrying every other run's result.

Trace files (``Job.trace_path``) are written with the core's
:class:`minitaxis.trace.CsvTrace`, row for row in the scalar engine's format.
"""

import math
from typing import Callable, Optional

import numpy as np

from minitaxis import outputs
from minitaxis.errors import BadParameter, BadReading
from minitaxis.robot import MAX_ANGULAR_RAD_S
from minitaxis.trace import CsvTrace
from sim import batch_kernel as _kernel
from sim.batch_controllers import form as batch_form
from sim.batch_metrics import BatchActionBins, BatchMetrics
from sim.batch_rng import Normals, Words, keys
from sim.batch_world import SERIES_FROM, BatchSensor, BatchWorld
from sim.batch_zones import RoomZones
from sim.engine import check_job, describe_run, result_row

__all__ = ["run_jobs", "run_batch", "Recording", "decision_times", "slot_count",
           "MAX_ROBOTS", "RunFailed", "ENGINE"]

ENGINE = "batch"
MAX_ROBOTS = 20000  # robots per batch: bounds memory (about 3 kB per robot while running)


class RunFailed(BadReading):
    """A run of a batch met a reading or command that is not finite; the message names
    it, :attr:`results` holds every job's result (None for the failed runs)."""

    def __init__(self, message, results=None, failed=()):
        super().__init__(message)
        self.results = results
        self.failed = list(failed)


def _check_seconds(name, value, positive):
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or (positive and not value > 0):
        raise BadParameter("%s=%r is invalid: expected seconds%s"
                           % (name, value, " > 0" if positive else ""))


def slot_count(duration, interval):
    """The number of decisions of :func:`minitaxis.loop.run_loop`: ``k * interval``
    while ``k * interval < duration - 1e-9``."""
    _check_seconds("interval", interval, True)
    _check_seconds("duration", duration, False)
    n = max(0, int(math.ceil((duration - 1e-9) / interval)))
    while n > 0 and (n - 1) * interval >= duration - 1e-9:
        n -= 1
    while n * interval < duration - 1e-9:
        n += 1
    return n


def decision_times(duration, interval):
    """The decision times of :func:`minitaxis.loop.run_loop`: ``k * interval`` while
    ``k * interval < duration - 1e-9``."""
    return [0.0 + k * interval for k in range(slot_count(duration, interval))]


class Recording:
    """What the engine drew and decided, per slot, for the exactness tests (``record=True``).

    Arrays of shape ``(slots, robots)``, robots in the jobs' order: ``decided``
    (bool: False on a bump, and after the robot's run has ended), ``reading``
    (the logged reading: the front sensor's), ``left`` and ``right`` (two-sensor
    controllers), the slot's uniforms ``u_explore``, ``u_action``, ``u_switch``,
    ``u_rate``, ``u_sign`` (controllers that draw them), ``phase``, ``state``,
    ``action``, ``reward``, ``v``, ``w`` (the clipped command), ``x``, ``y``,
    ``heading`` (the pose at the decision), ``times`` (the robot's time of the
    slot), what the controller adds (:meth:`BatchController.record`, e.g. ``xi``
    of extremum seeking) and ``normals`` (the reading's normals,
    ``(slots, per_slot, robots)``); ``q`` the final Q-tables ``(robots, 4, 2)`` of
    a learner. A robot's entries after its run has ended are NaN (-1 for integers).
    """

    def __init__(self, order):
        self._order = np.asarray(order, dtype=np.int64)
        self.n = len(order)
        self._rows = {}
        self.q = None

    def add(self, m, **values):
        """One slot's values of the ``m`` running robots (in sorted order)."""
        where = self._order[:m]
        for name, value in values.items():
            a = np.asarray(value)
            if a.dtype == bool:
                full = np.zeros(a.shape[:-1] + (self.n,), dtype=bool)
            elif a.dtype.kind in "iu":
                full = np.full(a.shape[:-1] + (self.n,), -1, dtype=np.int64)
            else:
                full = np.full(a.shape[:-1] + (self.n,), np.nan)
            full[..., where] = a
            self._rows.setdefault(name, []).append(full)

    def finish(self, q):
        for name, rows in self._rows.items():
            setattr(self, name, np.array(rows))
        if q is not None:
            self.q = np.zeros((self.n, 4, 2))
            self.q[self._order] = q


class _Turned:
    """The robots seen from sensors turned by a fixed angle: same centres, heading + angle."""

    __slots__ = ("world", "ca", "sa")

    def __init__(self, world, angle):
        self.world = world
        self.ca = math.cos(angle)
        self.sa = math.sin(angle)

    @property
    def x(self):
        return self.world.x

    @property
    def y(self):
        return self.world.y

    @property
    def c(self):
        return self.world.c * self.ca - self.world.s * self.sa

    @property
    def s(self):
        return self.world.s * self.ca + self.world.c * self.sa


class _Pose:  # pose port for CsvTrace over recorded rows
    __slots__ = ("p",)

    def pose(self):
        return self.p


class _Decision:  # controller-like row for CsvTrace
    __slots__ = ("phase", "state", "action", "reward", "team_best")


def _settings_key(settings):
    if not settings:
        return ()
    return tuple(sorted((k, repr(v)) for k, v in dict(settings).items()))


def scenario_key(job):
    """The key of a job's scenario (its name and settings)."""
    return (job.scenario, _settings_key(job.scenario_settings))


def geometry_key(scen):
    """What robots of one batch must share of their scenarios (rooms): the radii the
    metrics use, the decoys' peaks and the number of normals a reading takes. The field,
    the sensor model, the arena and the peak may differ (each scenario's robots read their
    own sensor, and the world and the metrics take one arena and peak per robot)."""
    return (float(scen.capture_radius), float(scen.crossing_radius),
            tuple(tuple(float(v) for v in d) for d in scen.decoys),
            scen.batch_sensor().normals_per_reading)


def group_key(job, prepared=None, scen=None):
    """Jobs with equal keys run in one batch: the controller's batch form (the registry's
    ``batch``) and what the form says splits it (the learner's variant switches), the
    scenario's geometry (:func:`geometry_key`) and the watchdog. ``prepared``: the job's
    ``Form.prepare`` value, when already built."""
    if scen is None:
        scen = job.build_scenario()
    return _key(batch_form(job.controller), job, prepared, geometry_key(scen))


def _key(form, job, prepared, geometry):
    return ((form,) + form.group_key(job, prepared) + geometry
            + (None if job.watchdog_s is None else float(job.watchdog_s),))


def _poses(jobs, scens):
    cache = {}
    out = []
    for j, scen in zip(jobs, scens):
        drawn = scen.random_starts  # then each seed has its own start
        key = (id(scen), j.start_index, j.start, j.heading_deg, j.seed if drawn else None)
        p = cache.get(key)
        if p is None:
            p = cache[key] = j.pose(scen)
        out.append(p)
    return out


def _as_slice(idx):
    """``idx`` (sorted indices) as a slice when they are one run, else as they are."""
    if not len(idx):
        return slice(0, 0)
    lo, hi = int(idx[0]), int(idx[-1]) + 1
    return slice(lo, hi) if hi - lo == len(idx) else idx


class _Subset:
    """Robots ``idx`` of a world (or of a view of one): their ``x, y, c, s``."""

    __slots__ = ("x", "y", "c", "s")

    def __init__(self, world, idx):
        self.x = world.x[idx]
        self.y = world.y[idx]
        self.c = world.c[idx]
        self.s = world.s[idx]


class _Readers:
    """The readings of a batch whose robots may be in different scenarios: each
    scenario's sensor (:class:`BatchSensor`: its field and sensor model) reads its own
    robots, and a two-sensor controller's pair at ``pair``'s geometry."""

    def __init__(self, scens, which, pair):
        self.groups = []
        for g, scen in enumerate(scens):
            front = scen.batch_sensor()
            two = None
            if pair is not None:  # the room's sensor model at the pair's mounting offset
                m = scen.sensor_model
                two = BatchSensor(scen.field, pair.offset, m.noise_sd, m.quantum, m.shot_noise,
                                  m.saturation, m.recorded)
            idx = None if len(scens) == 1 else _as_slice(np.flatnonzero(which == g))
            self.groups.append([front, two, idx])
        self.which = np.asarray(which, dtype=np.int64)  # each robot's group
        self.per = self.groups[0][0].normals_per_reading
        self.angles = None if pair is None else (pair.angle, -pair.angle)
        self._fast = None

    def shrink(self, m):
        self.which = self.which[:m]
        for g in self.groups:
            idx = g[2]
            if isinstance(idx, slice):
                g[2] = slice(min(idx.start, m), min(idx.stop, m))
            elif idx is not None:
                g[2] = _as_slice(idx[idx < m])

    def loops(self):
        """Read on the compiled loops (:class:`sim.batch_kernel.read.Readers`) where a
        group's field and sensor model have one, on numpy where not: :meth:`read_fast`."""
        from sim.batch_kernel.read import Readers

        fronts = [g[0] for g in self.groups]
        pairs = [g[1] for g in self.groups]
        self._fast = (Readers(fronts), None if self.angles is None else Readers(pairs))
        self._turns = [np.zeros(3)] + ([] if self.angles is None else [
            np.array([1.0, math.cos(a), math.sin(a)]) for a in self.angles])
        self._gid = [None if r is None else np.where(r.kind.take(self.which) >= 0,
                                                     self.which, -1)
                     for r in self._fast]

    def read_fast(self, world, normals, which):
        """:meth:`read` on the loops (the same readings), numpy for the groups without."""
        m = len(world.x)
        out = np.empty(m)
        loops = self._fast[1 if which else 0]
        gid = self._gid[1 if which else 0]
        if gid.shape[0] != m:
            gid = self._gid[1 if which else 0] = gid[:m]
        loops.read(world.x, world.y, world.c, world.s, gid, normals, self._turns[which], out)
        if len(self.groups) == 1 and loops.kind[0] >= 0:
            return out
        for j, (front, two, idx) in enumerate(self.groups):
            if loops.kind[j] >= 0:
                continue
            w = _Turned(world, self.angles[which - 1]) if which else world
            sensor = two if which else front
            if idx is None:
                return sensor.read(w, normals)
            if (idx.stop > idx.start) if isinstance(idx, slice) else len(idx):
                out[idx] = sensor.read(_Subset(w, idx), [z[idx] for z in normals])
        return out

    def read(self, world, normals, which):
        """``which`` 0: the front sensor; 1, 2: the left and right of the pair."""
        if which:
            world = _Turned(world, self.angles[which - 1])
        if len(self.groups) == 1:
            front, two, _ = self.groups[0]
            return (two if which else front).read(world, normals)
        out = np.empty(len(world.x))
        for front, two, idx in self.groups:
            if (idx.stop > idx.start) if isinstance(idx, slice) else len(idx):
                out[idx] = (two if which else front).read(_Subset(world, idx),
                                                          [z[idx] for z in normals])
        return out


def _name_robot(message, jobs):
    """``message`` with "robot i" replaced by the job it runs (controller, scenario, start,
    seed)."""
    import re

    return re.sub(r"robot (\d+)", lambda m: describe_run(jobs[int(m.group(1))]), message, count=1)


def _scenarios_of(jobs, scen=None, cache=None):
    """The scenario of each job (``scen`` for all when given), built once per setting."""
    if scen is not None:
        return [scen] * len(jobs)
    cache = {} if cache is None else cache
    out = []
    for j in jobs:
        key = scenario_key(j)
        built = cache.get(key)
        if built is None:
            built = cache[key] = j.build_scenario()
        out.append(built)
    return out


def _sorted_order(counts, scens):
    """A batch's robot order: longest first (the running robots are a prefix), then by
    scenario (one slice each)."""
    first_seen = {}
    group = [first_seen.setdefault(id(sc), len(first_seen)) for sc in scens]
    return sorted(range(len(counts)), key=lambda i: (-counts[i], group[i]))


def run_batch(jobs, scen=None, record=False, _prepared=None, _scens=None, fast=None):
    """Run ``jobs`` (one batch: the same :func:`group_key`) together; return their results
    in order, and a :class:`Recording` too with ``record=True``. ``scen``: the scenario of
    every job, when they share one (else each job's is built). Runs that met a
    non-finite reading or command have ``{"failed": message}`` instead of a result.
    ``fast``: run the slots on the compiled loops (:mod:`sim.batch_kernel`; None: as
    :func:`sim.batch_kernel.use_for` says for this batch's slots); the same results."""
    jobs = list(jobs)
    if not jobs:
        return ([], None) if record else []
    form = batch_form(jobs[0].controller)
    scens = _scens if _scens is not None else _scenarios_of(jobs, scen)
    if _scens is None:
        batches = plan_batches(jobs, len(jobs), scens)
        if len(batches) > 1:
            raise BadParameter("run_batch needs jobs of one controller kind, scenario "
                               "geometry and watchdog: got %d different" % len(batches))
        _prepared = batches[0][1] if _prepared is None else _prepared
    if _prepared is None:
        _prepared = form.prepare(jobs)
    counts = [slot_count(float(j.duration_s), float(j.interval_s)) for j in jobs]
    order = _sorted_order(counts, scens)
    sj = [jobs[i] for i in order]
    if fast is None:
        fast = _kernel.use_for(max(counts), len(jobs))
    run = _Batch(sj, [counts[i] for i in order], [scens[i] for i in order], form,
                 [_prepared[i] for i in order], record, order, fast)
    sorted_results = run.results()
    results = [None] * len(jobs)
    for pos, i in enumerate(order):
        results[i] = sorted_results[pos]
    if record:
        return results, run.rec
    return results


class _Batch:
    """One batch run (robots sorted longest first): the slot loop and the results."""

    # what a shared clock adds to the traces (sim.batch_swarm): per running robot, whether
    # its hazard this slot is another robot (else a wall), and its team's best reading
    met = None
    team_best = None
    team_traces = False  # the traces have the team_best column

    def __init__(self, jobs, counts, scens, form, prepared, record, order, fast=False):
        uniq, which = self._world(jobs, counts, scens)
        n = self.n
        slots = int(self.counts[0]) if n else 0
        self.ctrl = form(jobs, prepared, slots)
        self.readers = _Readers(uniq, which, self.ctrl.pair)
        per = self.per = self.readers.per
        self.pair = self.ctrl.pair
        seeds = [j.seed for j in jobs]
        self.words = Words(keys(seeds, "decide")) if self.ctrl.uses_words else None
        self.normals = Normals(keys(seeds, "world"), per * (3 if self.pair else 1))
        self._outputs(jobs, record, order)
        self.q_final = np.zeros((n, 4, 2)) if record and hasattr(self.ctrl, "q") else None
        # the compiled loops: not with the watchdog, a recording, traces or action bins
        self.fast = bool(fast) and self.world.watchdog is None and not record \
            and not self.traced and self.bins is None
        if self.fast:
            _kernel.compile_all()
            self.world.fast = True
            self.readers.loops()
            if self.ctrl.has_loop:
                self.ctrl.compile_loop()
        self._run(slots)

    def _world(self, jobs, counts, scens, series=None):
        """The robots' world, metrics and zones (what every controller of a batch shares);
        ``(distinct scenarios, each robot's)``. ``series``: the world's sin/cos rule (None:
        by the batch's size, :class:`sim.batch_world.SinCos`)."""
        self.jobs = jobs
        self.scens = scens
        distinct = {}
        which = np.array([distinct.setdefault(id(sc), len(distinct)) for sc in scens],
                         dtype=np.int64)
        uniq = list(dict((id(sc), sc) for sc in scens).values())
        scen = uniq[0]
        n = self.n = len(jobs)
        self.counts = np.array(counts, dtype=np.int64)
        self.intervals = np.array([float(j.interval_s) for j in jobs])
        self.durations = np.array([float(j.duration_s) for j in jobs])
        self.uniform = bool((self.intervals == self.intervals[0]).all())
        self.same_end = bool((self.durations == self.durations[0]).all())
        self.poses = _poses(jobs, scens)
        last = np.maximum(self.counts - 1, 0) * self.intervals
        dt_max = float(np.max(np.maximum(self.intervals, self.durations - last)))
        x = np.array([p[0] for p in self.poses])
        y = np.array([p[1] for p in self.poses])
        h = np.radians(np.array([p[2] for p in self.poses]))
        arena = scen.arena
        peak = scen.peak
        if len(uniq) > 1:  # one arena and peak per robot, where the scenarios differ
            if len(set(repr(sc.arena) for sc in uniq)) > 1:
                arena = [sc.arena for sc in scens]
            if len(set(tuple(sc.peak) for sc in uniq)) > 1:
                peak = np.array([sc.peak for sc in scens], dtype=np.float64)
        try:
            self.world = BatchWorld(x, y, h, dt_max, arena=arena, watchdog=jobs[0].watchdog_s,
                                    series=series)
        except BadParameter as e:
            raise BadParameter(_name_robot(str(e), jobs))
        self.metrics = BatchMetrics(peak, self.world.x, self.world.y, scen.capture_radius,
                                    scen.crossing_radius)
        self.metrics.may_turn_pi = MAX_ANGULAR_RAD_S * dt_max >= math.pi
        # decoys (the same in every scenario of a batch: geometry_key); the world tells
        # zones.observer of every motion
        self.zones = RoomZones(self.metrics, scen, self.world.x, self.world.y)
        self._peak = peak
        return uniq, which

    def _outputs(self, jobs, record, order):
        """Action bins, traces, the recording and the results' places."""
        n, peak = self.n, self._peak
        self.want_bins = [j.action_bins for j in jobs]
        self.bins = BatchActionBins(n, peak) if any(self.want_bins) else None
        self.traced = [i for i, j in enumerate(jobs) if j.trace_path]
        self.trace_rows = dict((i, []) for i in self.traced)
        self.traced_idx = np.array(self.traced, dtype=np.int64)
        self.rec = Recording(order) if record else None
        self.dead = np.zeros(n, dtype=bool)
        self.failed = {}  # sorted position -> message
        self.out = [None] * n  # per sorted position: (metrics, decisions, bumps, final)

    # -- the slot loop ---------------------------------------------------------------
    def _run(self, slots):
        # m_k: robots with more than k slots (a prefix: counts are descending)
        neg = -self.counts
        active = np.searchsorted(neg, -np.arange(slots + 1), side="left")
        world, metrics = self.world, self.metrics
        walls = world.box is not None
        m_prev = self.n
        t_prev = 0.0
        for k in range(slots + 1):
            m = int(active[k])
            if k or m < m_prev:
                t_prev = self._advance(k, m, m_prev, t_prev)
            if m < m_prev:
                self._finish(m, m_prev, t_prev)
                self._shrink(m)
                if not isinstance(t_prev, float):
                    t_prev = t_prev[:m]
                m_prev = m
            if m == 0:
                break
            self._slot(k, m, walls, t_prev)

    def _advance(self, k, m, m_prev, t_prev):
        """Move the running robots to slot ``k`` (those whose run ends: to their end)."""
        if self.uniform:
            tk = 0.0 + k * float(self.intervals[0])
            dt = tk - t_prev
        else:
            tk = self.intervals[:m_prev] * k
            dt = tk - t_prev
        if m < m_prev:  # runs that end now: their last piece lasts to the run's end
            if m == 0 and self.same_end and isinstance(t_prev, float):
                dt = max(0.0, float(self.durations[0]) - t_prev)
            else:
                if isinstance(dt, float):
                    dt = np.full(m_prev, dt)
                if k == 0:
                    dt[:m] = 0.0
                dt[m:] = np.maximum(0.0, self.durations[m:m_prev] - t_prev
                                    if isinstance(t_prev, float) else
                                    self.durations[m:m_prev] - t_prev[m:])
        self.world.advance(t_prev, dt, self.zones.observer)
        return tk

    def _slot(self, k, m, walls, t):
        world, ctrl = self.world, self.ctrl
        skip = hazard = None
        idx = None
        if walls and world.bumped.any():
            hazard = world.bumped.copy()
            world.stop(hazard)
            world.bumped[:] = False
            notice = getattr(ctrl, "notice_hazards", None)
            if notice is not None:  # a controller that listens (BEECLUST): a wall
                notice(wall=hazard)
        dead = self.dead
        anydead = bool(dead.any()) if self.failed else False
        if anydead:
            hazard = dead.copy() if hazard is None else hazard | dead
            world.stop(dead)
        if self.words is not None:
            self.words.draw(k)
        front = left = right = None
        readers, per = self.readers, self.per
        read = readers.read_fast if self.fast else readers.read
        if self.pair is None:
            front = reading = read(world, self.normals.slot(k, 0, per), 0)
            total = reading
        else:
            left = read(world, self.normals.slot(k, per, per), 1)
            right = read(world, self.normals.slot(k, 2 * per, per), 2)
            reading = (left, right)
            total = left + right
            if self.traced or self.rec is not None:
                front = readers.read(world, self.normals.slot(k, 0, per), 0)
        if not math.isfinite(float(np.add.reduce(total))):
            bad = ~np.isfinite(total)
            if hazard is not None:
                bad &= ~hazard
            if bad.any():
                self._fail(bad, reading, "reading")
                hazard = bad if hazard is None else hazard | bad
                world.stop(bad)
        if hazard is not None:
            skip = np.flatnonzero(hazard)
            if self.bins is not None:
                idx = np.flatnonzero(~hazard)
        if self.fast and ctrl.has_loop:
            v, w = ctrl.decide_fast(reading, self.words, k == 0, hazard)
        else:
            v, w = ctrl.decide(reading, self.words, k == 0, skip)
        v, w, hazard, skip = self._commands(ctrl, v, w, hazard, skip)
        world.command(v, w, clip=not ctrl.within_limits)
        if self.bins is not None:
            if idx is None:
                self.bins.add(world.x, world.y, world.h, ctrl.action)
            else:
                self.bins.add(world.x[idx], world.y[idx], world.h[idx], ctrl.action[idx], idx=idx)
        if self.traced:
            _trace_slot(self.trace_rows, self.traced_idx, t, world, front, ctrl, hazard,
                        self.met, self.team_best)
        if self.rec is not None:
            self._record(k, m, t, front, left, right, hazard)

    def _commands(self, ctrl, v, w, hazard, skip, lo=0):
        """``(v, w, hazard, skip)``: the decided commands with a non-finite one's run
        stopped (robots ``lo`` on) and every skipped robot's zero."""
        if ctrl.may_overflow and not math.isfinite(float(np.add.reduce(w)) +
                                                   float(np.add.reduce(v))):
            bad = ~(np.isfinite(w) & np.isfinite(v))
            self._fail(bad, w, "command", lo)
            v = np.where(bad, 0.0, v)
            w = np.where(bad, 0.0, w)
            hazard = bad if hazard is None else hazard | bad
            skip = np.flatnonzero(hazard)
        if skip is not None and len(skip):  # a skipped robot stays stopped: no command
            v = np.array(v, dtype=np.float64)
            w = np.array(w, dtype=np.float64)
            v[skip] = 0.0
            w[skip] = 0.0
        return v, w, hazard, skip

    def _record(self, k, m, t, front, left, right, hazard):
        world, ctrl, words = self.world, self.ctrl, self.words
        decided = np.ones(m, dtype=bool) if hazard is None else ~hazard
        times = np.broadcast_to(np.asarray(t, dtype=np.float64), (m,))
        values = dict(decided=decided, reading=front, phase=ctrl.phase, state=ctrl.state,
                      action=ctrl.action, reward=ctrl.reward, v=world.v, w=world.w, x=world.x,
                      y=world.y, heading=world.h, times=times)
        if left is not None:
            values.update(left=left, right=right)
        if words is not None:
            values.update(u_explore=words.u_explore(), u_action=words.u_action(),
                          u_switch=words.u_switch(), u_rate=words.u_rate(),
                          u_sign=words.u_sign())
        values.update(ctrl.record())
        xi = self.normals.slot(k)
        values["normals"] = np.array(xi).reshape(len(xi), m)
        self.rec.add(m, **values)

    def _fail(self, bad, values, what, lo=0):
        """Stop the runs where ``bad`` (robots ``lo`` on), naming each once."""
        for i in np.flatnonzero(bad).tolist():
            if lo + i not in self.failed:
                value = values[i] if not isinstance(values, tuple) else \
                    (float(values[0][i]), float(values[1][i]))
                self.failed[lo + i] = ("%s %r of %s is not finite: expected a finite float; "
                                       "the run was stopped"
                                       % (what, value if isinstance(value, tuple)
                                          else float(value), describe_run(self.jobs[lo + i])))
        self.dead[lo:lo + len(bad)] |= bad

    # -- runs that end -------------------------------------------------------------------
    def _finish(self, lo, hi, t_prev):
        """Take the results of robots ``[lo, hi)``, whose runs have just ended."""
        world, metrics = self.world, self.metrics
        t_last = np.maximum(self.counts[:hi] - 1, 0) * self.intervals[:hi]  # the last slot's
        metrics.t = np.maximum(self.durations[:hi], t_last)
        arrival, crossing, closest, retention = metrics.columns()
        decoys = self.zones.decoys
        decoy_arrival = [None] * hi if decoys is None else decoys.arrivals()
        h = np.array(world.h[lo:hi])
        world._wrap(h)
        fh = np.degrees(np.arctan2(np.sin(h), np.cos(h)))  # trace.heading_deg
        fh[fh == -180.0] = 180.0
        fx, fy, fh = world.x[lo:hi].tolist(), world.y[lo:hi].tolist(), fh.tolist()
        decisions = self._decisions_of(lo, hi)
        bumps = world.bumps[lo:hi].tolist()
        for j, i in enumerate(range(lo, hi)):
            mi = {"arrival_s": arrival[i], "crossing_s": crossing[i], "closest_m": closest[i],
                  "retention": retention[i], "decoy_arrival_s": decoy_arrival[i],
                  "ended_at": self.scens[i].ended_at(fx[j], fy[j])}
            self.out[i] = (mi, decisions[j], bumps[j], (fx[j], fy[j], fh[j]))
        if self.q_final is not None:
            self.q_final[lo:hi] = self.ctrl.q[lo:hi]

    def _decisions_of(self, lo, hi):
        """The decisions taken by robots ``[lo, hi)``."""
        return self.ctrl.steps[lo:hi].tolist()

    def _shrink_world(self, m):
        self.world.shrink(m)
        self.metrics.shrink(m)
        if self.zones.decoys is not None:
            for each in self.zones.decoys._each:
                each.shrink(m)
        self.dead = self.dead[:m]

    def _shrink(self, m):
        self._shrink_world(m)
        self.ctrl.shrink(m)
        if self.words is not None:
            self.words.shrink(m)
        self.normals.shrink(m)
        self.readers.shrink(m)
        if self.bins is not None:
            self.bins.shrink(m)
        if self.traced:
            self.traced_idx = self.traced_idx[self.traced_idx < m]

    def results(self):
        """Every robot's result row (sorted order); failed runs as ``{"failed": message}``."""
        for i in self.traced:
            _write_trace(self.jobs[i].trace_path, self.trace_rows[i], self.team_traces)
        if self.rec is not None:
            self.rec.finish(self.q_final)
        rows = []
        for i, job in enumerate(self.jobs):
            name = self.scens[i].name
            if i in self.failed:
                rows.append({"failed": self.failed[i]})
                continue
            mi, decisions, bumps, final = self.out[i]
            rows.append(result_row(name, job.start_index, job.seed, self.poses[i], mi, decisions,
                                   bumps, final,
                                   self.bins.result(i) if self.want_bins[i] else None,
                                   engine=ENGINE))
        return rows


class _Part:
    """The robots ``[lo, hi)`` of a merged batch that one group's controller drives, with
    that group's sensors and random streams (``m``: how many of them still run)."""

    __slots__ = ("lo", "hi", "m", "ctrl", "readers", "per", "words", "normals")

    def __init__(self, form, jobs, scens, prepared, lo, hi, slots):
        distinct = {}
        which = np.array([distinct.setdefault(id(sc), len(distinct)) for sc in scens],
                         dtype=np.int64)
        uniq = list(dict((id(sc), sc) for sc in scens).values())
        self.lo, self.hi, self.m = lo, hi, hi - lo
        self.ctrl = form(jobs, prepared, slots)
        self.readers = _Readers(uniq, which, self.ctrl.pair)
        self.per = self.readers.per
        seeds = [j.seed for j in jobs]
        self.words = Words(keys(seeds, "decide")) if self.ctrl.uses_words else None
        self.normals = Normals(keys(seeds, "world"), self.per * (3 if self.ctrl.pair else 1))

    def shrink(self, m):
        self.m = m
        self.ctrl.shrink(m)
        if self.words is not None:
            self.words.shrink(m)
        self.normals.shrink(m)
        self.readers.shrink(m)


class _Merged(_Batch):
    """Several batches (groups of :func:`group_key`) in one slot loop: one world, one
    metrics and zones for all their robots, so that a slot's numpy calls for the motion and
    the metrics are paid once for all of them; each group keeps its controller, its
    sensors and its random streams on its own slice of the robots, in the order its own
    batch has. :func:`plan_merges` merges only groups that give each robot the same bits
    as its own batch: the groups' runs are ordered so that the running robots stay a
    prefix and each group one slice (no group's run lengths overlap another's), each group
    is below the size from which the world uses its sin/cos series (the merged world keeps
    libm), and nothing is traced, recorded or binned."""

    def __init__(self, jobs, counts, scens, groups, order):
        self._world(jobs, counts, scens, series=False)
        self.parts = [_Part(form, jobs[lo:hi], scens[lo:hi], prepared, lo, hi,
                            int(self.counts[lo])) for form, lo, hi, prepared in groups]
        self._outputs(jobs, False, order)
        self.q_final = None
        self.fast = False
        self.ctrl = None
        self.clip = not all(part.ctrl.within_limits for part in self.parts)
        self._run(int(self.counts[0]) if self.n else 0)

    def _slot(self, k, m, walls, t):
        world = self.world
        hazard = None
        if walls and world.bumped.any():
            hazard = world.bumped.copy()
            world.stop(hazard)
            world.bumped[:] = False
        if self.failed and self.dead.any():
            hazard = self.dead.copy() if hazard is None else hazard | self.dead
            world.stop(self.dead)
        v_all = np.empty(m)
        w_all = np.empty(m)
        for part in self.parts:
            lo = part.lo
            if lo >= m:
                break
            hi = lo + part.m
            v, w = self._decide(part, k, _Subset(world, slice(lo, hi)),
                                None if hazard is None else hazard[lo:hi])
            v_all[lo:hi] = v
            w_all[lo:hi] = w
        world.command(v_all, w_all, clip=self.clip)  # elementwise: as each group's own

    def _decide(self, part, k, world, hazard):
        """One part's readings and decision, as :meth:`_Batch._slot` makes them; its
        commands (the world clips them), zero where it skips."""
        ctrl, readers, per, normals = part.ctrl, part.readers, part.per, part.normals
        lo = part.lo
        if part.words is not None:
            part.words.draw(k)
        if ctrl.pair is None:
            reading = total = readers.read(world, normals.slot(k, 0, per), 0)
        else:
            left = readers.read(world, normals.slot(k, per, per), 1)
            right = readers.read(world, normals.slot(k, 2 * per, per), 2)
            reading = (left, right)
            total = left + right
        if not math.isfinite(float(np.add.reduce(total))):
            bad = ~np.isfinite(total)
            if hazard is not None:
                bad &= ~hazard
            if bad.any():
                self._fail(bad, reading, "reading", lo)
                hazard = bad if hazard is None else hazard | bad
        skip = None if hazard is None else np.flatnonzero(hazard)
        v, w = ctrl.decide(reading, part.words, k == 0, skip)
        return self._commands(ctrl, v, w, hazard, skip, lo)[:2]

    def _decisions_of(self, lo, hi):
        out = []
        for part in self.parts:
            a, b = max(lo, part.lo), min(hi, part.lo + part.m)
            if a < b:
                out += part.ctrl.steps[a - part.lo:b - part.lo].tolist()
        return out

    def _shrink(self, m):
        self._shrink_world(m)
        for part in self.parts:
            keep = min(max(m - part.lo, 0), part.m)
            if keep < part.m:
                part.shrink(keep)


def plan_merges(jobs, batches, scens, fast, max_robots=MAX_ROBOTS):
    """``[[batch, ...]]``: :func:`plan_batches`' batches in the slot loops that run them;
    a list of several is one :class:`_Merged` loop (its conditions there), ``fast[b]``
    whether batch ``b`` runs on the compiled loops (such a batch runs alone)."""
    alone, pools = [], {}
    for b, (chunk, _) in enumerate(batches):
        job = jobs[chunk[0]]
        if fast[b] or len(chunk) >= SERIES_FROM or any(
                jobs[i].trace_path or jobs[i].action_bins for i in chunk):
            alone.append([b])
            continue
        key = (geometry_key(scens[chunk[0]]),
               None if job.watchdog_s is None else float(job.watchdog_s))
        pools.setdefault(key, []).append(b)
    out = []
    for members in pools.values():
        spans = {}
        for b in members:
            counts = [slot_count(float(jobs[i].duration_s), float(jobs[i].interval_s))
                      for i in batches[b][0]]
            spans[b] = (max(counts), min(counts))
        members.sort(key=lambda b: (-spans[b][0], -spans[b][1], b))
        loop, size = [], 0
        for b in members:
            n = len(batches[b][0])
            if loop and (spans[loop[-1]][1] < spans[b][0] or size + n > max_robots):
                out.append(loop)
                loop, size = [], 0
            loop.append(b)
            size += n
        if loop:
            out.append(loop)
    return sorted(alone + out)


def _run_merged(jobs, batches, scens):
    """Run several batches in one :class:`_Merged` slot loop; their results, per batch."""
    sj, ss, counts, groups, order, spans = [], [], [], [], [], []
    for chunk, prepared in batches:
        c = [slot_count(float(jobs[i].duration_s), float(jobs[i].interval_s)) for i in chunk]
        local = _sorted_order(c, [scens[i] for i in chunk])
        lo = len(sj)
        sj += [jobs[chunk[i]] for i in local]
        ss += [scens[chunk[i]] for i in local]
        counts += [c[i] for i in local]
        groups.append((batch_form(jobs[chunk[0]].controller), lo, len(sj),
                       [prepared[i] for i in local]))
        order += [lo + i for i in local]  # unused (no recording): the sorted positions
        spans.append((lo, local))
    run = _Merged(sj, counts, ss, groups, order)
    rows = run.results()
    out = []
    for (lo, local), (chunk, _) in zip(spans, batches):
        mine = [None] * len(chunk)
        for pos, i in enumerate(local):
            mine[i] = rows[lo + pos]
        out.append(mine)
    return out


def _trace_slot(rows, idx, t, world, reading, ctrl, hazard, met=None, team_best=None):
    """One slot's trace rows of robots ``idx``: ``(t, pose, decision, extra)``, ``extra``
    the hazard's name (``"robot"`` where ``met``, else ``"bump"``) or the decision's
    ``team_best`` (None without a team)."""
    xs, ys, hs = world.x[idx], world.y[idx], world.h[idx]
    rd, ph = reading[idx], np.asarray(ctrl.phase)[idx]
    st, ac, rw = ctrl.state[idx], ctrl.action[idx], ctrl.reward[idx]
    ts = np.broadcast_to(np.asarray(t, dtype=np.float64), (len(world.x),))[idx]
    hz = None if hazard is None else hazard[idx]
    mt = None if met is None else met[idx]
    tb = None if team_best is None else team_best[idx]
    for j, i in enumerate(idx.tolist()):
        pose = (float(xs[j]), float(ys[j]), float(hs[j]))
        if hz is not None and hz[j]:
            rows[i].append((float(ts[j]), pose, None,
                            "robot" if mt is not None and mt[j] else "bump"))
        else:
            rows[i].append((float(ts[j]), pose, (float(rd[j]), int(ph[j]), int(st[j]),
                                                 int(ac[j]), float(rw[j])),
                            None if tb is None else float(tb[j])))


def _write_trace(path, rows, team=False):
    """Write the rows of :func:`_trace_slot` to ``path`` as the scalar engine does (``team``:
    with the team_best column, as the scalar swarm's)."""
    pose = _Pose()
    decision = _Decision()
    with outputs.replacing("trace", path, protect=False) as f:  # as the scalar engine's
        trace = CsvTrace(f, pose=pose, flush=False, team=team)
        for t, p, d, extra in rows:
            pose.p = p
            if d is None:
                trace(t, None, decision, extra)
            else:
                reading, decision.phase, decision.state, decision.action, decision.reward = d
                decision.team_best = extra
                trace(t, reading, decision, None)


def plan_batches(jobs, max_robots=MAX_ROBOTS, scens=None):
    """``[(indices, prepared)]``: the batches :func:`run_jobs` runs (by :func:`group_key`,
    each split into chunks of at most ``max_robots``); ``prepared`` each job's
    ``Form.prepare`` value (its validated settings)."""
    scens = _scenarios_of(jobs) if scens is None else scens
    forms = [batch_form(j.controller) for j in jobs]
    prepared = [None] * len(jobs)
    by_form = {}
    for i, f in enumerate(forms):
        by_form.setdefault(f, []).append(i)
    for f, members in by_form.items():  # once per setting, validated by the scalar factory
        for i, p in zip(members, f.prepare([jobs[i] for i in members])):
            prepared[i] = p
    geometry = {}
    groups = {}
    for i, job in enumerate(jobs):
        scen = scens[i]
        geo = geometry.get(id(scen))
        if geo is None:
            geo = geometry[id(scen)] = geometry_key(scen)
        groups.setdefault(_key(forms[i], job, prepared[i], geo), []).append(i)
    out = []
    for members in groups.values():
        for start in range(0, len(members), max_robots):
            chunk = members[start:start + max_robots]
            out.append((chunk, [prepared[i] for i in chunk]))
    return out


def run_jobs(jobs, progress: Optional[Callable] = None, max_robots: int = MAX_ROBOTS) -> list:
    """The ``"batch"`` engine: every job's result dict, in order (see the module docstring).

    ``progress(done, total, job)`` is called for each job once its batch is done.
    Raises :class:`RunFailed` (every other result in its ``results``) when a run met a
    non-finite reading or command.
    """
    jobs = list(jobs)
    if isinstance(max_robots, bool) or not isinstance(max_robots, int) or max_robots < 1:
        raise BadParameter("max_robots=%r is invalid: expected an integer >= 1" % (max_robots,))
    for job in jobs:  # the scalar engine's one validator, before any batch runs
        check_job(job)
        batch_form(job.controller)  # the registry's form, or "no batch form"
    results = [None] * len(jobs)
    scens = _scenarios_of(jobs)
    failed = []
    done = 0
    batches = plan_batches(jobs, max_robots, scens)
    # the compiled loops or numpy, once for the call: by its slots (the same results)
    # (the batches it suits: auto leaves large ones on numpy)
    fast = _kernel.use_for(sum(max(slot_count(float(jobs[i].duration_s),
                                              float(jobs[i].interval_s)) for i in chunk)
                               for chunk, _ in batches if _kernel.suits(len(chunk))))
    fast = [fast and _kernel.suits(len(chunk)) for chunk, _ in batches]
    for loop in plan_merges(jobs, batches, scens, fast, max_robots):
        if len(loop) > 1:
            ran = _run_merged(jobs, [batches[b] for b in loop], scens)
        else:
            chunk, prepared = batches[loop[0]]
            ran = [run_batch([jobs[i] for i in chunk], _scens=[scens[i] for i in chunk],
                             _prepared=prepared, fast=fast[loop[0]])]
        for b, batch in zip(loop, ran):
            for i, r in zip(batches[b][0], batch):
                if "failed" in r:
                    failed.append((i, r["failed"]))
                    r = None
                results[i] = r
                done += 1
                if progress is not None:
                    progress(done, len(jobs), jobs[i])
    if failed:
        failed.sort()
        more = "" if len(failed) == 1 else " (and %d more runs)" % (len(failed) - 1)
        raise RunFailed(failed[0][1] + more, results, [i for i, _ in failed])
    return results
