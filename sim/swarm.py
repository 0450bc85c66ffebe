"""The swarm engine: N robots in one room on one clock, each its own controller, sharing or not.

:func:`simulate_swarm` is the one place a several-robot run is assembled
(room, start poses, one controller per robot, seed, duration, interval, the
sharing mode and the network -> the run's row), as :func:`sim.engine.simulate`
is for one robot; :func:`run_swarm` does it for a :class:`SwarmJob`.

The loop, at each decision time ``t_k = k * interval`` (``t_k < duration``),
the world frozen at ``t_k``:

1. the network hands every copy that has arrived by ``t_k`` to its receiver's
   :class:`~minitaxis.sharing.TeamView`; each view forgets the peers silent
   for longer than ``team_timeout_s``;
2. each robot in turn (robot 1 first) does what :func:`minitaxis.run_loop`
   does for one: after a contact (``"robot"``, another robot; ``"bump"``, a
   wall) it stops and skips the decision (its controller is told the hazard
   when it listens); else it reads its sensor, its controller decides (with
   the sharing mode's rule around it, :class:`~minitaxis.sharing.TeamController`)
   and the command is held;
3. each robot whose message is due sends it (in robot order) through
   :class:`sim.comm.Network`;

then the world moves every robot to ``t_{k+1}`` (:class:`sim.swarm_world.SwarmWorld`:
bodies never overlap). At the end the world runs to ``duration`` and every
drive is stopped.

Random streams: robot ``i`` (0-based) draws from
``minitaxis.seeding.robot_stream(seed, name, i)`` for ``"learner"``,
``"motion"`` and ``"world"`` (robot 0's are the run's own streams, so a
one-robot swarm without sharing is the single-robot run, bit for bit); the
network's losses from ``stream(seed, "comm")``; the starts from
``stream(seed, "start")`` (:func:`swarm_poses`).

The run's row (:data:`ROW_KEYS`): ``scenario``, ``start_index``, ``seed``,
``controller``, ``share``, ``n_robots``; ``robots``, per robot the
single-robot result row (:func:`sim.engine.result_row`: ``arrival_s``,
``ended_at``, ``decoy_arrival_s``, ...) with ``robot`` (1-based), ``contacts``
(with other robots) and ``trace`` (its trace file's name, or None);
``first_arrival_s`` (the first robot's arrival), ``k`` = ceil(N/2) and
``k_arrival_s`` (when the k-th robot arrived; None when fewer did);
``at_target_end`` and ``at_decoy_end`` (robots whose run ended in the
target's zone, in a decoy's); ``messages`` and ``bytes`` (broadcasts and their
size on the wire); ``comm`` (the network's counts) and ``team`` (messages kept
and dropped by reason, Q-table merges); ``engine`` (``"scalar"`` here, ``"batch"``
from :mod:`sim.batch_swarm`).
"""

import contextlib
import dataclasses
import math
import os
from typing import Any, Callable, Mapping, Optional

from minitaxis import controllers as registry
from minitaxis import outputs, seeding, sharing
from minitaxis.errors import BadParameter, BadReading
from minitaxis.motion import Motion
from minitaxis.robot import FOOTPRINT_RADIUS_M
from minitaxis.trace import CsvTrace, heading_deg
from sim import comm
from sim.engine import Job, describe_run, result_row
from sim.swarm_world import SwarmWorld, check_apart
from sim.world import SimPose

__all__ = ["SwarmJob", "swarm_poses", "check_fit", "place", "build_robot", "simulate_swarm", "run_swarm",
           "run_swarm_jobs", "swarm_row", "ROW_KEYS", "MAX_ROBOTS", "robot_id", "k_of"]

MAX_ROBOTS = 64
ROW_KEYS = ("scenario", "start_index", "seed", "controller", "share", "n_robots", "robots",
            "first_arrival_s", "k", "k_arrival_s", "at_target_end", "at_decoy_end",
            "messages", "bytes", "comm", "team", "engine")
_START_TRIES = 1000  # random draws per robot before "they do not fit"


def robot_id(i):
    """Robot ``i``'s (0-based) id in its team: ``robot_1`` for robot 0 (the twin's
    namespaces too)."""
    return "robot_%d" % (i + 1)


def k_of(n):
    """``k = ceil(n / 2)``: the robots of :func:`simulate_swarm`'s ``k_arrival_s``."""
    return (n + 1) // 2


def check_robots(n):
    """``n`` as a number of robots 1..:data:`MAX_ROBOTS`, else ``BadParameter``."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_ROBOTS:
        raise BadParameter("robots=%r is invalid: expected an integer 1..%d" % (n, MAX_ROBOTS))
    return n


def _free(p, taken, r2, box):
    """Whether a body at ``p`` clears those ``taken`` (centres ``r2`` apart) and the walls
    (its centre inside ``box``, or no walls)."""
    if box is not None and not (box[0] <= p[0] <= box[2] and box[1] <= p[1] <= box[3]):
        return False
    return all(math.hypot(p[0] - q[0], p[1] - q[1]) >= r2 for q in taken)


def _box(room, radius):
    """Where a body's centre may be in ``room``'s walls (None: no walls)."""
    a = room.arena
    return None if a is None else (a[0] + radius, a[1] + radius, a[2] - radius, a[3] - radius)


START_RULES = ("room", "tune")
"""Where a run's robots start: ``room`` (the room's own starts, as ``sim`` and ``compare``
place them) or ``tune`` (tuning's ring and stream, :mod:`sim.tune.starts`: never where an
evaluation starts)."""


def swarm_poses(room, start_index, seed, n, body_radius=FOOTPRINT_RADIUS_M, starts="room"):
    """The ``n`` start poses ``(x, y, heading_deg)`` of a run, bodies apart (:func:`place`):
    random starts from ``stream(seed, "start")`` (robot 1's is the single-robot run's
    start); listed starts from ``start_index`` on, in the room's order and round.
    ``starts="tune"``: every robot from tuning's ring of the room on its stream
    (:mod:`sim.tune.starts`; robot 1's is the single-robot tuning run's start)."""
    if starts == "tune":
        from sim.tune.starts import STREAM, ring

        return place(room, n, seeding.stream(seed, STREAM).random, None, body_radius,
                     ring(room))
    if starts != "room":
        raise BadParameter("starts=%r is unknown: expected one of %s"
                           % (starts, ", ".join(START_RULES)))
    count = len(room.starts)
    return place(room, n, seeding.stream(seed, "start").random,
                 [(start_index + k) % count for k in range(count)], body_radius)


def check_fit(sjobs, rooms):
    """``BadParameter`` (one line naming the room, the start slot and the seed) unless every
    run of ``sjobs`` (:class:`SwarmJob`) places its robots in its room (``rooms``: name ->
    Room), as the run will place them: the draws of one seed may fit where another's do
    not, so every run is tried before any runs or writes."""
    for sjob in sjobs:
        job = sjob.job
        try:
            swarm_poses(rooms[job.scenario], job.start_index, job.seed, sjob.robots,
                        sjob.body_radius_m, sjob.starts)
        except BadParameter as e:
            raise BadParameter("%s (start %d, seed %d)" % (e, job.start_index + 1, job.seed))


def place(room, n, uniform, order=None, body_radius=FOOTPRINT_RADIUS_M, ring=None):
    """``n`` start poses in ``room``, bodies of ``body_radius`` apart and clear of the walls:
    its random starts (or ``ring``'s, a :class:`~sim.rooms.RandomStarts`) drawn from
    ``uniform`` one after the other, a pose whose body would
    overlap one already placed (or a wall: the room draws for the single robot's smaller
    body) drawn again; or its listed starts in ``order`` (indices; default the room's), each
    skipped when a robot already covers it or it is nearer a wall than the body. Too many
    robots for the room is a ``BadParameter`` saying how many fit."""
    check_robots(n)
    r2 = 2.0 * body_radius
    box = _box(room, body_radius)
    taken = []
    if ring is not None or room.random_starts:
        ring = room.starts if ring is None else ring
        for _ in range(n):
            for _ in range(_START_TRIES):
                p = ring.draw(uniform)
                if _free(p, taken, r2, box):
                    break
            else:
                raise BadParameter("%d robots do not fit apart in the random starts of %s: "
                                   "%d placed in %d draws; expected fewer robots or a wider "
                                   "[starts] ring" % (n, room.name, len(taken), _START_TRIES))
            taken.append(p)
        return taken
    for k in (range(len(room.starts)) if order is None else order):
        p = tuple(float(v) for v in room.starts[k])
        if _free(p, taken, r2, box):
            taken.append(p)
            if len(taken) == n:
                return taken
    raise BadParameter("robots=%d is more than the %d listed starts of %s that fit apart: "
                       "expected at most %d robots, or a room with random starts"
                       % (n, len(taken), room.name, len(taken)))


def build_robot(name, seed, i, settings=None, motion_settings=None):
    """Controller ``name`` for robot ``i`` (0-based) of the run with ``seed``, on that
    robot's streams (:func:`sim.controllers.build`'s, for robot 0)."""
    entry = registry.get(name)
    motion = Motion(seeding.robot_stream(seed, "motion", i).random,
                    **dict(motion_settings or {}))
    return entry.build(seeding.robot_stream(seed, "learner", i).random, motion, settings)


def _team(controllers, share, team):
    """The robots' :class:`~minitaxis.sharing.TeamController` s, or the controllers alone
    (``none``)."""
    mode = sharing.mode(share)
    if mode.name == sharing.NONE:
        return list(controllers), None
    ids = [robot_id(i) for i in range(len(controllers))]
    views = [sharing.TeamView(ids[i], team["team_timeout_s"], ids)
             for i in range(len(controllers))]
    wrapped = [sharing.TeamController(c, share, v, team["merge_every"], team["period_s"])
               for c, v in zip(controllers, views)]
    return wrapped, views


def _ports(world, room, seed, sensor_model):
    """Each robot's sensor on its own ``"world"`` stream (:func:`sim.engine.sim_ports`'s
    for robot 0), or what ``sensor_model`` makes of it."""
    for i, w in enumerate(world.worlds):
        sensor = room.sensor(w, seeding.robot_stream(seed, "world", i))
        if sensor_model is not None:
            sensor = sensor_model.sensor(w, room, sensor, seeding.robot_stream(seed, "world", i))
        world.sensors[i] = sensor


class _Run:
    """The state of one swarm run between the loop's steps."""

    def __init__(self, world, controllers, views, network, recorders):
        self.world = world
        self.controllers = controllers
        self.views = views
        self.network = network
        self.recorders = recorders
        self.decisions = [0] * world.n

    def receive(self, t):
        if self.views is None:
            return
        for j, msg, _ in self.network.deliver(t):
            self.views[j].receive(msg, t, checked=True)
        for v in self.views:
            v.expire(t)

    def decide(self, t):
        world = self.world
        for i, c in enumerate(self.controllers):
            hazard = world.hazard(i)
            rec = self.recorders[i]
            if hazard is not None:
                world.stop(i)
                notice = getattr(c, "notice_hazard", None)
                if notice is not None:
                    notice(hazard)
                if rec is not None:
                    rec(t, None, c, hazard)
                continue
            reading = world.read(i)
            c.act(reading)
            world.command(i, c.linear, c.angular)
            self.decisions[i] += 1
            if rec is not None:
                rec(t, reading, c, None)

    def send(self, t):
        if self.views is None:
            return
        positions = [(w.x, w.y) for w in self.world.worlds]
        for i, c in enumerate(self.controllers):
            if c.due(t):
                self.network.send(i, c.message(t), t, positions)


def simulate_swarm(room, poses, controllers, seed, duration_s, interval_s, share=sharing.NONE,
                   team=None, network=None, recorders=None, sensor_model=None, *,
                   start_index=None, controller_name=None,
                   body_radius=FOOTPRINT_RADIUS_M) -> dict:
    """One several-robot run; its row (the module docstring).

    ``room`` a :class:`~sim.rooms.Room`; ``poses`` one ``(x, y, heading_deg)`` per robot;
    ``controllers`` one controller per robot (:func:`build_robot`); ``share`` a mode of
    :mod:`minitaxis.sharing`; ``team`` its settings (:func:`minitaxis.sharing.settings`),
    ``network`` the network's (:func:`sim.comm.settings`); ``recorders`` a factory
    ``make(i, pose) -> recorder`` of robot ``i``'s loop recorder (``pose`` its pose port),
    or None; ``sensor_model`` as for :func:`sim.engine.simulate`; ``body_radius`` each
    body's, m (the Create 3's footprint; the single robot's
    :data:`minitaxis.robot.BODY_RADIUS_M` makes a one-robot swarm the single run).
    """
    n = check_robots(len(poses))
    sharing.check_team(share, n)
    if len(controllers) != n:
        raise BadParameter("%d controllers for %d robots" % (len(controllers), n))
    team = sharing.settings(team)
    net = comm.settings(network)
    world = SwarmWorld(room, poses, body_radius=body_radius)
    _ports(world, room, seed, sensor_model)
    wrapped, views = _team(controllers, share, team)
    made = [None] * n if recorders is None else [recorders(i, SimPose(w))
                                                 for i, w in enumerate(world.worlds)]
    run = _Run(world, wrapped, views, comm.Network(n, seeding.stream(seed, "comm").random, **net),
               made)
    k = 0
    try:
        while k * interval_s < duration_s - 1e-9:
            t = k * interval_s
            world.advance(t)
            run.receive(t)
            run.decide(t)
            run.send(t)
            k += 1
        world.advance(duration_s)
    finally:
        for i in range(n):
            world.stop(i)
    views = run.views
    world = run.world
    robots = []
    for i in range(world.n):
        w = world.worlds[i]
        robots.append(result_row(room.name, start_index, seed, poses[i], world.measured(i),
                                 run.decisions[i], world.bumps(i),
                                 (w.x, w.y, heading_deg(w.heading))))
    team = _no_team()
    if views is not None:
        for v, c in zip(run.views, run.controllers):
            team["accepted"] += v.accepted
            team["merges"] += c.merges
            for r, m in v.rejected.items():
                team["rejected"][r] += m
    return swarm_row(room.name, start_index, seed, controller_name, share, robots,
                     world.contacts, dict(run.network.counts), team)


def _no_team():
    return {"accepted": 0, "rejected": dict((r, 0) for r in sharing.REASONS), "merges": 0}


def swarm_row(scenario, start_index, seed, controller, share, robots, contacts, counts=None,
              team=None, engine="scalar") -> dict:
    """The row of one several-robot run (the module docstring; both swarm engines build it
    here): ``robots`` each robot's :func:`sim.engine.result_row` (its ``seed`` set to the
    run's), ``contacts`` each robot's contacts with the others, ``counts`` the network's
    (:class:`sim.comm.Network`; None: nothing sent), ``team`` the views' counts, ``engine``
    the engine that ran it."""
    if counts is None:
        counts = dict((c, 0) for c in comm.COUNTS)
    for i, row in enumerate(robots):
        row["seed"] = seed
        row["robot"] = i + 1
        row["contacts"] = int(contacts[i])
        row["trace"] = None
    n = len(robots)
    arrivals = sorted(r["arrival_s"] for r in robots if r["arrival_s"] is not None)
    k = k_of(n)
    return {"scenario": scenario, "start_index": start_index, "seed": seed,
            "controller": controller, "share": share, "n_robots": n,
            "robots": robots, "first_arrival_s": arrivals[0] if arrivals else None,
            "k": k, "k_arrival_s": arrivals[k - 1] if len(arrivals) >= k else None,
            "at_target_end": sum(1 for r in robots if r["ended_at"] == "target"),
            "at_decoy_end": sum(1 for r in robots if r["ended_at"] == "decoy"),
            "messages": counts["sent"], "bytes": counts["bytes"], "comm": counts,
            "team": _no_team() if team is None else team, "engine": engine}


@dataclasses.dataclass(frozen=True)
class SwarmJob:
    """Everything that determines one several-robot run (equal jobs, equal rows).

    ``job``: the run as for one robot (:class:`sim.engine.Job`: scenario, start, seed,
    duration, interval, controller and its settings); ``robots``: how many;
    ``share``, ``team``, ``network``: the sharing mode and its settings
    (:mod:`minitaxis.sharing`, :mod:`sim.comm`; only those that differ from the
    defaults); ``trace_dir``: write each robot's trace CSV there (:func:`trace_name`);
    ``body_radius_m``: each body's radius (the Create 3's footprint, 0.17 m); ``starts``:
    where the robots start (:data:`START_RULES`, :func:`swarm_poses`).
    """

    job: Job
    robots: int = 2
    share: str = sharing.NONE
    team: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    network: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    trace_dir: Optional[str] = None
    body_radius_m: float = FOOTPRINT_RADIUS_M
    starts: str = "room"

    def __post_init__(self):
        sharing.check_team(self.share, self.robots)  # a team of one shares nothing

    def trace_name(self, i):
        """Robot ``i``'s (0-based) trace file name: ``SCENARIO-startS-seedN-robotK.csv``."""
        j = self.job
        return "%s-start%d-seed%d-robot%d.csv" % (j.scenario, j.start_index + 1, j.seed, i + 1)

    def trace_paths(self):
        """Every robot's trace path (none without :attr:`trace_dir`)."""
        if self.trace_dir is None:
            return []
        return [os.path.join(self.trace_dir, self.trace_name(i)) for i in range(self.robots)]


def run_swarm(sjob: SwarmJob, room=None) -> dict:
    """Run ``sjob`` once through :func:`simulate_swarm`; its row (traces written when
    ``sjob.trace_dir`` is set)."""
    from sim import controllers as sim_controllers

    job = sjob.job
    room = job.build_scenario() if room is None else room
    poses = swarm_poses(room, job.start_index, job.seed, sjob.robots, sjob.body_radius_m,
                        sjob.starts)
    ctrls = [build_robot(job.controller, job.seed, i, job.controller_settings,
                         job.motion_settings) for i in range(sjob.robots)]
    model = sim_controllers.sensor_model(job.controller)
    recorders = None
    with contextlib.ExitStack() as stack:  # each trace written whole, or not at all
        files = [stack.enter_context(outputs.replacing("trace", path, protect=False))
                 for path in sjob.trace_paths()]
        if files:
            team = sjob.share != sharing.NONE

            def recorders(i, pose):
                return CsvTrace(files[i], pose=pose, flush=False, team=team)
        try:
            row = simulate_swarm(room, poses, ctrls, job.seed, job.duration_s, job.interval_s,
                                 sjob.share, sjob.team, sjob.network, recorders, model,
                                 start_index=job.start_index, controller_name=job.controller,
                                 body_radius=sjob.body_radius_m)
        except BadReading as e:  # named as a single run's failure is (sim.engine.run_job)
            raise BadReading("%s (%d robots): %s" % (describe_run(job), sjob.robots, e)) \
                from None
    if sjob.trace_dir is not None:
        for i, r in enumerate(row["robots"]):
            r["trace"] = sjob.trace_name(i)
    return row


def run_swarm_jobs(jobs, progress: Optional[Callable] = None) -> list:
    """The scalar swarm engine: every :class:`SwarmJob` in order; ``progress(done, total,
    sjob)`` after each. Rooms are built once per distinct setting."""
    cache = {}
    out = []
    jobs = list(jobs)
    for i, sjob in enumerate(jobs):
        key = (sjob.job.scenario, tuple(sorted(dict(sjob.job.scenario_settings).items())))
        if key not in cache:
            cache[key] = sjob.job.build_scenario()
        out.append(run_swarm(sjob, cache[key]))
        if progress is not None:
            progress(i + 1, len(jobs), sjob)
    return out
