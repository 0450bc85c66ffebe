"""The ``"batch"`` engine: many simulated runs at once, vectorised over robots with numpy.

``run_jobs(jobs, progress=None) -> [result]`` takes the same
:class:`sim.engine.Job` list as the scalar engine and returns the same result
dicts, in order. Jobs that share a scenario (and its settings), the duration,
the decision interval, the watchdog and the learner's variant switches run
together as one batch of robots (up to :data:`MAX_ROBOTS` at a time); the
learner's and the motion's numbers may differ from robot to robot, so a
parameter sweep is one batch.

Per decision slot ``k`` (time ``k * interval``, as :func:`minitaxis.loop.run_loop`):

1. the world advances every robot along its held command (exact arcs, walls,
   watchdog; :mod:`sim.batch_world`), handing each piece to the metrics
   (:mod:`sim.batch_metrics`, exact along arcs);
2. a robot that met a wall is stopped and skips this decision ("bump");
3. every other robot reads its sensor (:class:`sim.batch_world.BatchSensor`),
   its learner decides (:class:`sim.batch_learner.BatchLearner`, bit for bit
   the scalar learner's arithmetic) and its motion primitive sets the command
   (:class:`BatchMotion`, likewise), clipped to the Create 3 limits;

and after the last slot the world advances to the end of the run. The
result of each run is this engine's own: the random numbers come from
counter-based per-robot streams (:mod:`sim.batch_rng`), not from the scalar
engine's ``random.Random`` streams, so a seed gives a different (equally
distributed) run than under the scalar engine, but the same run whichever
jobs share its batch. Statistical agreement with the scalar engine is tested
in ``tests/test_batch_engine.py``; the per-robot equality of the learner's
decisions with :class:`minitaxis.Learner` fed the recorded readings and
uniforms (``record=True``) in ``tests/test_batch_exact.py``.

Trace files (``Job.trace_path``) are written with the core's
:class:`minitaxis.trace.CsvTrace`, row for row in the scalar engine's format.
"""

import math
from typing import Callable, Optional

import numpy as np

from minitaxis import controllers as registry
from minitaxis import outputs
from minitaxis.errors import BadParameter, BadReading
from minitaxis.motion import Motion
from minitaxis.params import Params
from minitaxis.robot import MAX_ANGULAR_RAD_S
from minitaxis.trace import CsvTrace
from sim.batch_learner import VARIANT_KEYS, BatchLearner, _per_robot
from sim.batch_metrics import BatchActionBins, BatchMetrics
from sim.batch_rng import Words, keys, normal_pair, word
from sim.batch_world import BatchWorld
from sim.batch_zones import RoomZones
from sim.engine import result_row

__all__ = ["run_jobs", "run_batch", "BatchMotion", "Recording", "decision_times", "MAX_ROBOTS"]

MAX_ROBOTS = 20000  # robots per batch: bounds memory (about 3 kB per robot while running)
_SIGNS = np.array([-1.0, 1.0])


def decision_times(duration, interval):
    """The decision times of :func:`minitaxis.loop.run_loop`: ``k * interval`` while
    ``k * interval < duration - 1e-9``."""
    if isinstance(interval, bool) or not isinstance(interval, (int, float)) \
            or not interval > 0 or not math.isfinite(interval):
        raise BadParameter("interval=%r is invalid: expected seconds > 0" % (interval,))
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) \
            or not math.isfinite(duration):
        raise BadParameter("duration=%r is invalid: expected seconds" % (duration,))
    n = max(0, int(math.ceil((duration - 1e-9) / interval)))
    while n > 0 and (n - 1) * interval >= duration - 1e-9:
        n -= 1
    while n * interval < duration - 1e-9:
        n += 1
    return [0.0 + k * interval for k in range(n)]


class BatchMotion:
    """:class:`minitaxis.motion.Motion` for N robots (same arithmetic, bit for bit).

    ``BatchMotion(settings)``: one validated :class:`~minitaxis.motion.Motion`
    per robot (its settings are used; its random source is not).
    :meth:`command` turns phases and the two uniforms into ``(v, w)``.
    """

    def __init__(self, motions):
        motions = list(motions)
        self.active_speed = _per_robot([m.active_speed for m in motions])
        self.heading_noise = _per_robot([m.heading_noise for m in motions])
        self.passive_speed = _per_robot([m.passive_speed for m in motions])
        self.turn_rate_min = _per_robot([m.turn_rate_min for m in motions])
        self.turn_span = _per_robot([m.turn_rate_max - m.turn_rate_min for m in motions])

    def _get(self, name, idx):
        p = getattr(self, name)
        return p if idx is None or isinstance(p, float) else p[idx]

    def command(self, phase, u_rate, sign_coin, idx=None):
        """``(v, w)`` per robot: active ``(active_speed, heading_noise (2 u_rate - 1))``,
        passive ``(passive_speed, +-(turn_rate_min + (max - min) u_rate))``, ``+`` when
        ``u_sign < 0.5`` (``sign_coin``)."""
        run_w = np.multiply(u_rate, 2.0)  # heading_noise * (2 u - 1), in place
        run_w -= 1.0
        run_w *= self._get("heading_noise", idx)
        turn_w = np.multiply(u_rate, self._get("turn_span", idx))  # min + (max - min) u
        turn_w += self._get("turn_rate_min", idx)
        turn_w *= _SIGNS.take(sign_coin.view(np.int8))  # +-rate, exactly
        run_v, turn_v = self._get("active_speed", idx), self._get("passive_speed", idx)
        if isinstance(run_v, float) and isinstance(turn_v, float):
            v = np.array([turn_v, run_v]).take(phase.view(np.int8))
        else:
            v = np.where(phase, run_v, turn_v)
        return v, np.where(phase, run_w, turn_w)


class Recording:
    """What the engine drew and decided, per slot, for the exactness tests (``record=True``).

    Arrays of shape ``(slots, robots)``: ``decided`` (bool: False on a bump),
    ``reading``, ``u_explore``, ``u_action``, ``u_switch``, ``u_rate``,
    ``u_sign``, ``phase``, ``state``, ``action``, ``reward``, ``v``, ``w``,
    ``x``, ``y``, ``heading`` (the pose at the decision) and ``xi`` (the
    normals of the reading, ``(slots, per_reading, robots)``); ``q`` the final
    Q-tables ``(robots, 4, 2)``; ``times`` the slot times.
    """

    FIELDS = ("decided", "reading", "u_explore", "u_action", "u_switch", "u_rate", "u_sign",
              "phase", "state", "action", "reward", "v", "w", "x", "y", "heading", "xi")

    def __init__(self):
        self._rows = dict((name, []) for name in self.FIELDS)
        self.q = None
        self.times = None

    def add(self, **values):
        for name, value in values.items():
            self._rows[name].append(np.array(value, copy=True))

    def finish(self, q, times):
        for name, rows in self._rows.items():
            setattr(self, name, np.array(rows))
        self.q = np.array(q, copy=True)
        self.times = np.array(times)


class _Normals:
    """The world stream's standard normals, ``per_reading`` per decision slot, in order:
    normal ``m`` is half ``m % 2`` of Box-Muller pair ``m // 2`` (word ``m // 2``)."""

    def __init__(self, key, per_reading):
        self.key = key
        self.per = per_reading
        self._pair = -1
        self._z = None

    def _get(self, m):
        j = m // 2
        if j != self._pair:
            self._z = normal_pair(word(self.key, j))
            self._pair = j
        return self._z[m % 2]

    def slot(self, k):
        return [self._get(self.per * k + i) for i in range(self.per)]


class _Pose:  # pose port for CsvTrace over recorded rows
    __slots__ = ("p",)

    def pose(self):
        return self.p


class _Decision:  # controller-like row for CsvTrace
    __slots__ = ("phase", "state", "action", "reward")


def _batch_key(job, params):
    return (job.scenario, _settings_key(job.scenario_settings), float(job.duration_s),
            float(job.interval_s), None if job.watchdog_s is None else float(job.watchdog_s),
            _variants(params))


_VARIANT_CACHE = {}


def _variants(params):
    key = id(params)
    hit = _VARIANT_CACHE.get(key)
    if hit is None or hit[0] is not params:
        hit = _VARIANT_CACHE[key] = (params, tuple(getattr(params, k) for k in VARIANT_KEYS))
        if len(_VARIANT_CACHE) > 4096:
            _VARIANT_CACHE.clear()
    return hit[1]


def _settings_key(settings):
    if not settings:
        return ()
    return tuple(sorted((k, repr(v)) for k, v in dict(settings).items()))


def _learner_params(jobs, cache=None):
    """``Params`` per job, built once per distinct setting (they are validated here)."""
    cache = {} if cache is None else cache
    out = []
    for j in jobs:
        key = _settings_key(j.controller_settings)
        p = cache.get(key)
        if p is None:
            p = cache[key] = Params(**dict(j.controller_settings))
        out.append(p)
    return out


def _motions(jobs):
    cache = {}
    out = []
    for j in jobs:
        key = _settings_key(j.motion_settings)
        m = cache.get(key)
        if m is None:
            m = cache[key] = Motion(None, **dict(j.motion_settings))
        out.append(m)
    return out


def _poses(jobs, scen):
    cache = {}
    out = []
    drawn = scen.random_starts  # then each seed has its own start
    for j in jobs:
        key = (j.start_index, j.start, j.heading_deg, j.seed if drawn else None)
        p = cache.get(key)
        if p is None:
            p = cache[key] = j.pose(scen)
        out.append(p)
    return out


def run_batch(jobs, scen=None, record=False, _params=None):
    """Run ``jobs`` (one batch: same scenario, duration, interval, watchdog and variant
    switches) together; return their results, and a :class:`Recording` too with
    ``record=True``."""
    jobs = list(jobs)
    if not jobs:
        return ([], None) if record else []
    if _params is None:  # (run_jobs has grouped them already)
        params = _learner_params(jobs)
        keyset = set(_batch_key(j, p) for j, p in zip(jobs, params))
        if len(keyset) > 1:
            raise BadParameter("run_batch needs jobs that share scenario, settings, duration, "
                               "interval, watchdog and variants: got %d different"
                               % len(keyset))
    else:
        params = _params
    job0 = jobs[0]
    if scen is None:
        scen = job0.build_scenario()
    motions = _motions(jobs)
    poses = _poses(jobs, scen)
    n = len(jobs)
    times = decision_times(float(job0.duration_s), float(job0.interval_s))
    duration = float(job0.duration_s)
    interval = float(job0.interval_s)
    x = np.array([p[0] for p in poses])
    y = np.array([p[1] for p in poses])
    h = np.radians(np.array([p[2] for p in poses]))
    try:
        world = BatchWorld(x, y, h, max(interval, duration - (times[-1] if times else 0.0)),
                           arena=scen.arena, watchdog=job0.watchdog_s)
    except BadParameter as e:
        raise BadParameter(_name_robot(str(e), jobs))
    metrics = BatchMetrics(scen.peak, world.x, world.y, scen.capture_radius, scen.crossing_radius)
    metrics.may_turn_pi = MAX_ANGULAR_RAD_S * world.dt_max >= math.pi
    zones = RoomZones(metrics, scen, world.x, world.y)  # decoys; zones.observer sees motion
    sensor = scen.batch_sensor()
    learner = BatchLearner(params)
    motion = BatchMotion(motions)
    seeds = [j.seed for j in jobs]
    words = Words(keys(seeds, "decide"))
    normals = _Normals(keys(seeds, "world"), sensor.normals_per_reading)
    want_bins = [j.action_bins for j in jobs]
    bins = BatchActionBins(n, scen.peak) if any(want_bins) else None
    traced = [i for i, j in enumerate(jobs) if j.trace_path]
    trace_rows = dict((i, []) for i in traced)
    traced_idx = np.array(traced, dtype=np.int64)
    rec = Recording() if record else None
    walls = world.box is not None
    t_prev = 0.0
    try:
        t_prev = _slots(times, world, zones.observer, sensor, learner, motion, words, normals, bins,
                        traced, trace_rows, traced_idx, rec, n, walls)
    except BadReading as e:
        raise BadReading(_name_robot(str(e), jobs))
    world.advance(t_prev, duration - t_prev, zones.observer)
    world.finish()
    metrics.t = max(duration, t_prev)
    for i in traced:
        _write_trace(jobs[i].trace_path, trace_rows[i])
    results = []
    decisions = learner.steps.tolist()
    bumps = world.bumps.tolist()
    fh = np.degrees(np.arctan2(np.sin(world.h), np.cos(world.h)))  # trace.heading_deg
    fh[fh == -180.0] = 180.0
    fx, fy, fh = world.x.tolist(), world.y.tolist(), fh.tolist()
    arrival, crossing, closest, retention = metrics.columns()
    decoy_arrival, ended = zones.columns(world.x, world.y)
    name = scen.name
    for i, job in enumerate(jobs):
        metrics_i = {"arrival_s": arrival[i], "crossing_s": crossing[i], "closest_m": closest[i],
                     "retention": retention[i], "decoy_arrival_s": decoy_arrival[i],
                     "ended_at": ended[i]}
        results.append(result_row(name, job.start_index, job.seed, poses[i], metrics_i,
                                  decisions[i], bumps[i], (fx[i], fy[i], fh[i]),
                                  bins.result(i) if want_bins[i] else None))
    if rec is not None:
        rec.finish(learner.q, times)
        return results, rec
    return results


def _slots(times, world, metrics, sensor, learner, motion, words, normals, bins, traced,
           trace_rows, traced_idx, rec, n, walls):
    """Every decision slot of the run (see the module docstring); the last slot's time."""
    t_prev = 0.0
    for k, t in enumerate(times):
        if k:
            world.advance(t_prev, t - t_prev, metrics)
        t_prev = t
        idx = skip = None
        if walls and world.bumped.any():
            hazard = world.bumped.copy()
            world.stop(hazard)
            world.bumped[:] = False
            skip = np.flatnonzero(hazard)
            if bins is not None:
                idx = np.flatnonzero(~hazard)
        else:
            hazard = None
        words.draw(k)
        xi = normals.slot(k)
        reading = sensor.read(world, xi)
        ue, us, ur = words.u_explore(), words.u_switch(), words.u_rate()
        coin_a, coin_s = words.action_coin(), words.sign_coin()
        learner.step(reading, ue, coin_a, us, first=(k == 0), skip=skip)
        v, w = motion.command(learner.phase, ur, coin_s)
        if skip is not None:  # a bumped robot stays stopped: no decision, no command
            v[skip] = 0.0
            w[skip] = 0.0
        world.command(v, w)
        if bins is not None:
            if idx is None:
                bins.add(world.x, world.y, world.h, learner.action)
            else:
                bins.add(world.x[idx], world.y[idx], world.h[idx], learner.action[idx], idx=idx)
        if traced:
            _trace_slot(trace_rows, traced_idx, t, world, reading, learner, hazard)
        if rec is not None:
            decided = np.ones(n, dtype=bool) if hazard is None else ~hazard
            rec.add(decided=decided, reading=reading, u_explore=ue, u_action=words.u_action(),
                    u_switch=us, u_rate=ur, u_sign=words.u_sign(), phase=learner.phase,
                    state=learner.state, action=learner.action, reward=learner.reward,
                    v=world.v, w=world.w, x=world.x, y=world.y, heading=world.h,
                    xi=np.array(xi).reshape(len(xi), n))
    return t_prev


def _name_robot(message, jobs):
    """``message`` with "robot i" replaced by the job it runs (scenario, start, seed)."""
    import re

    def job(match):
        j = jobs[int(match.group(1))]
        return "the run of %s from start %d with seed %d" % (j.scenario, j.start_index, j.seed)

    return re.sub(r"robot (\d+)", job, message, count=1)


def _trace_slot(rows, idx, t, world, reading, learner, hazard):
    xs, ys, hs = world.x[idx], world.y[idx], world.h[idx]
    rd, ph = reading[idx], learner.phase[idx]
    st, ac, rw = learner.state[idx], learner.action[idx], learner.reward[idx]
    hz = None if hazard is None else hazard[idx]
    for j, i in enumerate(idx.tolist()):
        pose = (float(xs[j]), float(ys[j]), float(hs[j]))
        if hz is not None and hz[j]:
            rows[i].append((t, pose, None))
        else:
            rows[i].append((t, pose, (float(rd[j]), int(ph[j]), int(st[j]), int(ac[j]),
                                      float(rw[j]))))


def _write_trace(path, rows):
    pose = _Pose()
    decision = _Decision()
    with outputs.replacing("trace", path, protect=False) as f:  # as the scalar engine's
        trace = CsvTrace(f, pose=pose, flush=False)
        for t, p, d in rows:
            pose.p = p
            if d is None:
                trace(t, None, decision, "bump")
            else:
                reading, decision.phase, decision.state, decision.action, decision.reward = d
                trace(t, reading, decision, None)


def run_jobs(jobs, progress: Optional[Callable] = None, max_robots: int = MAX_ROBOTS) -> list:
    """The ``"batch"`` engine: every job's result dict, in order (see the module docstring).

    ``progress(done, total, job)`` is called for each job once its batch is done.
    """
    jobs = list(jobs)
    if isinstance(max_robots, bool) or not isinstance(max_robots, int) or max_robots < 1:
        raise BadParameter("max_robots=%r is invalid: expected an integer >= 1" % (max_robots,))
    for job in jobs:
        if registry.get(job.controller).batch_form() is not BatchLearner:
            raise BadParameter("controller %s has no batch form yet: run it on the scalar "
                               "engine" % (job.controller,))
    groups = {}
    params = _learner_params(jobs)
    for i, job in enumerate(jobs):
        groups.setdefault(_batch_key(job, params[i]), []).append(i)
    results = [None] * len(jobs)
    scens = {}
    done = 0
    for key, members in groups.items():
        skey = key[:2]
        scen = scens.get(skey)
        if scen is None:
            scen = scens[skey] = jobs[members[0]].build_scenario()
        for start in range(0, len(members), max_robots):
            chunk = members[start:start + max_robots]
            batch = run_batch([jobs[i] for i in chunk], scen, _params=[params[i] for i in chunk])
            for i, r in zip(chunk, batch):
                results[i] = r
                done += 1
                if progress is not None:
                    progress(done, len(jobs), jobs[i])
    return results
