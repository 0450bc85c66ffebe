"""The swarm on the batch engine: many several-robot runs in one batch, each run's robots on
one clock, bodies colliding, the runs independent of one another.

``run_swarm_jobs(sjobs, progress=None) -> [row]`` takes the
:class:`sim.swarm.SwarmJob` list of the scalar swarm engine
(:func:`sim.swarm.run_swarm_jobs`) and returns the same rows
(:func:`sim.swarm.swarm_row`), with ``"engine": "batch"``.

How a run becomes batch robots: its start poses are the scalar engine's
(:func:`sim.swarm.swarm_poses`: bodies apart, clear of the walls); each robot
is one :class:`sim.engine.Job` of the batch engine (:mod:`sim.batch`) at its
pose, with its own controller state and its own counter-based random streams
(robot 0 on the run's seed, so a one-robot run is the batch engine's single
run bit for bit; robot ``k`` on :func:`robot_seed`). The robots of one run
have one interval and one duration, so they take every slot at the same
instants: that is the shared clock. Runs of one controller kind and room
geometry share a batch (never split: a batch holds whole runs).

What the shared clock adds to the batch engine's slot: the world's advance
from one slot to the next is cut into steps, per run, each as long as no two
of its bodies can touch during it (conservative advancement, vectorised over
every pair of robots of every run): for a pair with gap ``g`` (less
:data:`sim.swarm_world.CONTACT_M` / 2), speeds ``s_i``, gap rate ``g'`` and
``A = |v_i w_i| + |v_j w_j|``, the step is the larger of ``g / (s_i + s_j)``
(always safe) and the root of ``g + g' tau - A tau^2 / 2`` (safe while neither
command changes: bounded by each robot's straight-line distance to its wall
box over its speed, a lower bound on when a wall can stop it). A run's step is
its pairs' least, at least 1 ns; runs without a pair near take the whole
slot in one step. Before each step, every pair within ``CONTACT_M`` whose gap
does not open, with a body moving, is a contact: both robots stop, both count
it (``contacts``, and in ``bumps`` as at a wall) and both skip their next
decision, as after a wall. Pairs found in contact together are stopped
together (the scalar engine takes them one by one, in robot order), so the two
engines agree in distribution, not run for run (their random streams differ
as well); ``tests/test_batch_swarm.py`` compares them.

Sharing: every mode of the scalar swarm engine, with its network (range, loss,
latency, period; ``messages`` and ``bytes`` counted the same way), by
:class:`sim.batch_team.BatchTeam` around the batch form's decision: the views
receive before the slot's decisions, the merges follow them, the messages are
sent after them (:mod:`sim.swarm`'s order). A contact with another robot is
the hazard ``"robot"`` (a wall's ``"bump"``; a meeting overrides a wall), told
to the forms that listen (BEECLUST, :mod:`sim.batch_controllers.beeclust`).
Runs of one sharing mode share a batch.

Traces (``SwarmJob.trace_dir``): each robot's CSV in the scalar swarm's format
and name (:meth:`sim.swarm.SwarmJob.trace_name`; the ``team_best`` column when
the robots share). Not here: the drive watchdog (the scalar swarm engine has
it; :func:`run_mixed` sends those runs there).
"""

import dataclasses
import hashlib
import math
from typing import Callable, Optional

import numpy as np

from minitaxis import sharing
from minitaxis.errors import BadParameter
from sim import batch
from sim.batch_controllers import form as batch_form
from sim.batch_world import BatchWorld
from sim.swarm import swarm_poses, swarm_row
from sim.swarm_world import CONTACT_M

__all__ = ["run_swarm_jobs", "run_mixed", "check_job", "check_team", "has_form", "covers",
           "robot_seed", "ENGINE"]

ENGINE = "batch"
_FLOOR_S = 1e-9  # the shortest step (sim.swarm_world's)
_OPENING = 1e-12  # m/s: a gap rate above this is opening (sim.swarm_world's)
_MASK64 = (1 << 64) - 1
_SUBSET_BELOW = 4  # a step moves the robots still on their way alone below 1/4 of the batch


def robot_seed(seed, k):
    """The seed of robot ``k``'s (0-based) batch streams in the run with ``seed``: the run's
    own for robot 0, else the first 8 bytes of SHA-256 of ``minitaxis/SEED/robotK``."""
    if k == 0:
        return seed
    digest = hashlib.sha256(("minitaxis/%d/robot%d" % (seed, k)).encode("ascii")).digest()
    return int.from_bytes(digest[:8], "little") & _MASK64


def check_team(controller, share):
    """``BadParameter`` unless ``controller`` with sharing mode ``share`` runs on the batch
    swarm: a controller with a batch form and a mode it takes (its registry entry's
    ``sharing``)."""
    mode = sharing.mode(share)
    form = batch_form(controller)  # "no batch form" names the controller
    missing = [a for a in mode.needs() if not hasattr(form, a)]
    if missing:  # sharing.TeamController's refusal, for the batch form
        raise BadParameter("share=%r needs a controller with %s: %s has not"
                           % (mode.name, ", ".join(missing), controller))


def has_form(controller):
    """Whether ``controller`` has a batch form (else it runs on the scalar swarm engine)."""
    try:
        batch_form(controller)
    except BadParameter:
        return False
    return True


def covers(sjob):
    """Whether the batch swarm runs ``sjob`` (:func:`check_job` passes)."""
    try:
        check_job(sjob)
    except BadParameter:
        return False
    return True


def check_job(sjob):
    """``BadParameter`` when ``sjob`` cannot run on the batch swarm: a controller without a
    batch form or a sharing mode it cannot take (:func:`check_team`), or the drive
    watchdog."""
    job = sjob.job
    check_team(job.controller, sjob.share)
    if job.watchdog_s is not None:
        raise BadParameter("the drive watchdog with several robots runs on the scalar engine")


class _Part:
    """The batch's observer (its metrics and zones) seen by a world of robots ``idx``
    only: their peaks, and every piece handed on for those robots."""

    def __init__(self, observer, idx):
        self.observer = observer
        self.idx = idx
        self.px = observer.px if np.ndim(observer.px) == 0 else observer.px[idx]
        self.py = observer.py if np.ndim(observer.py) == 0 else observer.py[idx]

    def add_motion(self, *args, idx=None, **kw):
        self.observer.add_motion(*args, idx=self.idx if idx is None else self.idx[idx], **kw)


class _SwarmBatch(batch._Batch):
    """A batch of whole runs whose robots (``team[i]``: robot ``i``'s run, in the sorted
    order) share their run's clock and collide."""

    def __init__(self, team, body_radius, crew, *args):
        self._team = np.asarray(team, dtype=np.int64)
        self._radius = float(body_radius)
        self.crew = crew  # the runs' sim.batch_team.BatchTeam, or None (mode none)
        self.min_gap = math.inf  # the least gap between two bodies seen (for the tests)
        self.team_traces = crew is not None
        super().__init__(*args)

    @property
    def team_best(self):
        """Each running robot's team best of its last decision (the traces' column)."""
        return None if self.crew is None else self.crew.team_best

    # -- set-up, once the world exists (the batch runs from its constructor) ------------
    def _run(self, slots):
        world = self.world
        if world.watchdog is not None:
            raise BadParameter("the drive watchdog with several robots runs on the scalar "
                               "engine")
        if world.arena is not None:  # the walls at the footprint's radius
            world._set_arena(world.arena, self._radius)
        n = self.n
        self.contacts = np.zeros(n, dtype=np.int64)
        self._met = np.zeros(n, dtype=bool)  # met another robot since the last slot
        if self.crew is not None:
            self.ctrl = _TeamForm(self.ctrl, self.crew)
        first = {}
        for i, r in enumerate(self._team.tolist()):
            first.setdefault(r, []).append(i)
        pi, pj = [], []
        for members in first.values():
            for a in range(len(members)):
                for b in range(a + 1, len(members)):
                    pi.append(members[a])
                    pj.append(members[b])
        self._pi = np.array(pi, dtype=np.int64)
        self._pj = np.array(pj, dtype=np.int64)
        self._runs = len(first)
        inner = world.advance

        def advance(t0, dt, observer):
            self._advance_together(inner, t0, dt, observer)

        world.advance = advance
        super()._run(slots)

    def _slot(self, k, m, walls, t):
        met = self._met[:m]
        self.met = met.copy()  # this slot's hazards that are meetings (the traces)
        if met.any():
            notice = getattr(self.ctrl, "notice_hazards", None)
            if notice is not None:
                notice(robot=met.copy())
            met[:] = False
        crew = self.crew
        if crew is not None:
            crew.receive(t)
        super()._slot(k, m, True, t)  # a contact is a hazard in rooms without walls too
        if crew is not None:
            crew.send(self.ctrl.form, t, k, self.world.x, self.world.y)

    def _shrink(self, m):
        super()._shrink(m)
        if self.crew is not None:
            self.crew.shrink(m)

    # -- the shared clock ----------------------------------------------------------------
    def _pairs(self, m):
        keep = self._pj < m  # a run's robots are contiguous and end together
        if keep.all():
            return self._pi, self._pj
        return self._pi[keep], self._pj[keep]

    def _advance_together(self, inner, t0, dt, observer):
        world = self.world
        m = world.n
        pi, pj = self._pairs(m)
        if not len(pi):
            inner(t0, dt, observer)
            return
        rem = np.array(np.broadcast_to(np.asarray(dt, dtype=np.float64), (m,)))
        t = np.array(np.broadcast_to(np.asarray(t0, dtype=np.float64), (m,)))
        team = self._team[:m]
        while True:
            geometry = self._contacts(pi, pj)
            going = rem > 0.0
            if not going.any():
                break
            if not going.all():  # runs at the slot's end move no more: their pairs rest
                keep = going[pi]
                if not keep.all():
                    pi, pj = pi[keep], pj[keep]
                    geometry = None if geometry is None else tuple(g[keep] for g in geometry)
            step = self._steps(pi, pj, team, rem, geometry)
            end = step >= rem
            step = np.where(end, rem, step)
            moving = np.flatnonzero(going)
            if len(moving) * _SUBSET_BELOW < m:  # a few runs still on their way: move them only
                self._advance_some(moving, t[moving], step[moving], observer)
            else:
                inner(t, np.where(going, step, 0.0), observer)
            t = t + step
            rem = np.where(end, 0.0, rem - step)

    def _advance_some(self, idx, t0, dt, observer):
        """Robots ``idx`` only along their held commands from ``t0`` for ``dt`` (arrays of
        theirs): a world of those robots (the batch world's state, walls and sine series)
        moves, its pieces handed to the batch's metrics for those robots, and its state is
        written back."""
        world = self.world
        part = BatchWorld.__new__(BatchWorld)
        part.n = len(idx)
        for name in ("x", "y", "h", "c", "s", "v", "w"):
            setattr(part, name, getattr(world, name)[idx])
        part.bumped = np.zeros(part.n, dtype=bool)
        part.bumps = np.zeros(part.n, dtype=np.int64)
        part.watchdog = None
        part.box = None if world.box is None else tuple(
            b if isinstance(b, float) else b[idx] for b in world.box)
        part.arena = world.arena if not isinstance(world.arena, list) else \
            [world.arena[i] for i in idx.tolist()]
        part.dt_max = world.dt_max
        part.trig = world.trig  # the batch's choice of series or libm
        part._slots = 1  # no heading wrap in a part step (the batch's own steps wrap)
        part._dotp = None
        part._spare = None
        part.fast = False
        part.advance(t0, dt, _Part(observer, idx))
        for name in ("x", "y", "h", "c", "s"):
            getattr(world, name)[idx] = getattr(part, name)
        world.v = world.v.copy()  # the held commands may be the controller's arrays
        world.w = world.w.copy()
        world.v[idx] = part.v
        world.w[idx] = part.w
        world.bumped[idx] |= part.bumped
        world.bumps[idx] += part.bumps
        world._dotp = None  # its kept heading products are stale for these robots

    def _geometry(self, pi, pj):
        world = self.world
        dx = world.x[pj] - world.x[pi]
        dy = world.y[pj] - world.y[pi]
        d = np.hypot(dx, dy)
        vx = world.v * world.c
        vy = world.v * world.s
        rate = ((vx[pj] - vx[pi]) * dx + (vy[pj] - vy[pi]) * dy) / d
        gap = d - 2.0 * self._radius
        if len(gap):
            self.min_gap = min(self.min_gap, float(gap.min()))
        return gap, rate

    def _contacts(self, pi, pj):
        """Stop every pair in contact whose gap does not open (with a body moving), until
        none is left; each stopped pair's robots count the contact and skip their next
        decision. The pairs' ``(gap, rate)`` after it (None when no body moves)."""
        world = self.world
        while True:
            v = world.v
            live = (v[pi] != 0.0) | (v[pj] != 0.0)
            if not live.any():
                return None
            gap, rate = self._geometry(pi, pj)
            touch = live & (gap <= CONTACT_M) & (rate <= _OPENING)
            if not touch.any():
                return gap, rate  # the geometry now, for the step
            a, b = pi[touch], pj[touch]
            mask = np.zeros(world.n, dtype=bool)
            mask[a] = True
            mask[b] = True
            world.stop(mask)
            world.bumped |= mask
            self._met[:world.n] |= mask
            for side in (a, b):
                np.add.at(self.contacts, side, 1)
                np.add.at(world.bumps, side, 1)

    def _wall_bound(self):
        """Per robot: a lower bound on the time until a wall stops it (its straight-line
        distance to its box over its speed; inf when still or without walls)."""
        world = self.world
        speed = np.abs(world.v)
        if world.box is None:
            return np.full(world.n, math.inf)
        bx0, by0, bx1, by1 = world.box
        dist = np.minimum(np.minimum(world.x - bx0, bx1 - world.x),
                          np.minimum(world.y - by0, by1 - world.y))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(speed > 0.0, np.maximum(dist, 0.0) / speed, math.inf)

    def _steps(self, pi, pj, team, rem, geometry=None):
        """Each robot's next step: its run's safe step (the module docstring), within
        ``rem``; ``geometry`` the pairs' ``(gap, rate)`` now, when known."""
        world = self.world
        v, w = world.v, world.w
        gap, rate = self._geometry(pi, pj) if geometry is None else geometry
        room = np.maximum(gap - 0.5 * CONTACT_M, 0.0)
        speed = np.abs(v[pi]) + np.abs(v[pj])
        accel = np.abs(v[pi] * w[pi]) + np.abs(v[pj] * w[pj])
        with np.errstate(divide="ignore", invalid="ignore"):
            first = np.where(speed > 0.0, room / speed, math.inf)
            root = (rate + np.sqrt(rate * rate + 2.0 * accel * room)) / accel
            second = np.where(accel > 0.0, root,
                              np.where(rate >= 0.0, math.inf, room / -rate))
        later = second > first
        if later.any():
            bound = self._wall_bound()
            second = np.where(later, np.minimum(second, np.minimum(bound[pi], bound[pj])),
                              second)
        pair = np.where(speed > 0.0, np.maximum(first, second), math.inf)
        run = np.full(self._runs, math.inf)
        np.minimum.at(run, self._team[pi], pair)
        step = run[team]
        return np.minimum(rem, np.maximum(step, _FLOOR_S))

    def results(self):
        rows = super().results()
        for i, row in enumerate(rows):
            if "failed" not in row:
                row["contacts"] = int(self.contacts[i])
        return rows


class _TeamForm:
    """A batch form with its team's rules around each decision (``before`` and ``after`` of
    :class:`sim.batch_team.BatchTeam`), as :class:`minitaxis.sharing.TeamController` is
    around one controller; every other attribute is the form's."""

    def __init__(self, form, crew):
        self.form = form
        self.crew = crew

    def __getattr__(self, name):
        return getattr(self.form, name)

    def decide(self, reading, words, first, skip=None):
        form = self.form
        deciding = np.ones(form.n, dtype=bool)
        if skip is not None:
            deciding[skip] = False
        self.crew.before(form, reading, deciding)
        v, w = form.decide(reading, words, first, skip)
        self.crew.after(form, deciding)
        return v, w


def _robot_jobs(sjob, room):
    job = sjob.job
    poses = swarm_poses(room, job.start_index, job.seed, sjob.robots, sjob.body_radius_m,
                        sjob.starts)
    paths = sjob.trace_paths() or [None] * len(poses)
    return [dataclasses.replace(job, start=(x, y), heading_deg=h, seed=robot_seed(job.seed, k),
                                trace_path=paths[k], action_bins=False)
            for k, (x, y, h) in enumerate(poses)]


def _chunks(members, run_of, max_robots):
    """``members`` (robot indices, whole runs in turn) cut into chunks of whole runs of at
    most ``max_robots`` robots (a run larger than that is a chunk of its own)."""
    out, cur = [], []
    for i in members:
        if cur and run_of[i] != run_of[cur[-1]] and len(cur) >= max_robots:
            out.append(cur)
            cur = []
        cur.append(i)
    if cur:
        out.append(cur)
    return out


def _crew(sjobs, runs, local, jobs):
    """The :class:`sim.batch_team.BatchTeam` of a batch's robots (``runs[i]`` robot ``i``'s
    SwarmJob, ``local[i]`` its index in its run), or None in mode ``none``."""
    share = sjobs[0].share
    if share == sharing.NONE:
        return None
    from sim.batch_team import BatchTeam

    ids = {}
    run = [ids.setdefault(id(s), len(ids)) for s in runs]
    return BatchTeam(share, run, local, [s.robots for s in runs], [j.seed for j in jobs],
                     [s.team for s in runs], [s.network for s in runs])


def _run_chunk(jobs, scens, prepared, run_of, body_radius, sjobs, local):
    """One batch of whole runs: its robots' rows, the least gap, and per run (its index
    in ``sjobs``) the network's and the team's counts."""
    counts = [batch.slot_count(float(j.duration_s), float(j.interval_s)) for j in jobs]
    seen = {}
    group = [seen.setdefault(id(sc), len(seen)) for sc in scens]
    order = sorted(range(len(jobs)), key=lambda i: (-counts[i], group[i]))  # stable: runs stay whole
    compact = {}
    team = [compact.setdefault(run_of[i], len(compact)) for i in order]
    crew = _crew(sjobs, [sjobs[run_of[i]] for i in order], [local[i] for i in order],
                 [jobs[i] for i in order])
    run = _SwarmBatch(team, body_radius, crew, [jobs[i] for i in order],
                      [counts[i] for i in order], [scens[i] for i in order],
                      batch_form(jobs[0].controller), [prepared[i] for i in order], False,
                      order, False)
    rows = run.results()
    out = [None] * len(jobs)
    for pos, i in enumerate(order):
        out[i] = rows[pos]
    talk = {}
    if crew is not None:
        for r, c in compact.items():
            talk[r] = crew.run_counts(c)
    return out, run.min_gap, talk


def run_swarm_jobs(sjobs, progress: Optional[Callable] = None,
                   max_robots: int = batch.MAX_ROBOTS, _gaps=None) -> list:
    """The batch swarm engine: every :class:`sim.swarm.SwarmJob`'s row, in order (the module
    docstring); ``progress(done, total, sjob)`` as each batch ends. A run that met a
    non-finite reading or command raises :class:`sim.batch.RunFailed` naming it, the other
    rows in its ``results``. ``_gaps``: a list the least gap of each batch is appended to
    (the tests)."""
    sjobs = list(sjobs)
    for sjob in sjobs:
        check_job(sjob)
    rooms = {}
    jobs, run_of, room_of, local = [], [], [], []
    for r, sjob in enumerate(sjobs):
        key = batch.scenario_key(sjob.job)
        room = rooms.get(key)
        if room is None:
            room = rooms[key] = sjob.job.build_scenario()
        mine = _robot_jobs(sjob, room)
        jobs += mine
        run_of += [r] * len(mine)
        room_of += [room] * len(mine)
        local += list(range(len(mine)))
    kinds = sorted({(sjob.body_radius_m, sjob.share) for sjob in sjobs})
    rows = [None] * len(jobs)
    talk = {}
    failed = []
    done = 0
    for members, prepared in batch.plan_batches(jobs, len(jobs) or 1, room_of):
        by_index = dict(zip(members, prepared))
        for kind in kinds:  # one body radius and one sharing mode per batch
            mine = [i for i in members
                    if (sjobs[run_of[i]].body_radius_m, sjobs[run_of[i]].share) == kind]
            for chunk in _chunks(mine, run_of, max_robots):
                out, gap, said = _run_chunk(
                    [jobs[i] for i in chunk], [room_of[i] for i in chunk],
                    [by_index[i] for i in chunk], [run_of[i] for i in chunk], kind[0], sjobs,
                    [local[i] for i in chunk])
                talk.update(said)
                if _gaps is not None:
                    _gaps.append(gap)
                for i, row in zip(chunk, out):
                    rows[i] = row
                runs = sorted(set(run_of[i] for i in chunk))
                done += len(runs)
                if progress is not None:
                    progress(done, len(sjobs), sjobs[runs[-1]])
    out = []
    start = 0
    for r, sjob in enumerate(sjobs):
        mine = rows[start:start + sjob.robots]
        start += sjob.robots
        bad = [row["failed"] for row in mine if "failed" in row]
        if bad:
            failed.append((r, bad[0]))
            out.append(None)
            continue
        contacts = [row.pop("contacts") for row in mine]
        job = sjob.job
        row = swarm_row(mine[0]["scenario"], job.start_index, job.seed, job.controller,
                        sjob.share, mine, contacts, *talk.get(r, (None, None)), engine=ENGINE)
        if sjob.trace_dir is not None:
            for i, robot in enumerate(row["robots"]):
                robot["trace"] = sjob.trace_name(i)
        out.append(row)
    if failed:
        more = "" if len(failed) == 1 else " (and %d more runs)" % (len(failed) - 1)
        raise batch.RunFailed(failed[0][1] + more, out, [r for r, _ in failed])
    return out


def run_mixed(sjobs, progress: Optional[Callable] = None) -> list:
    """Every row, in order: the runs the batch swarm covers (:func:`covers`) on it
    (:func:`run_swarm_jobs`), the others (a controller without a batch form, the drive
    watchdog) on the scalar swarm engine (:func:`sim.swarm.run_swarm_jobs`)."""
    from sim import swarm

    sjobs = list(sjobs)
    on_batch = [i for i, s in enumerate(sjobs) if covers(s)]
    rest = [i for i, s in enumerate(sjobs) if not covers(s)]
    rows = [None] * len(sjobs)
    offset = 0
    for idx, run in ((on_batch, run_swarm_jobs), (rest, swarm.run_swarm_jobs)):
        if not idx:
            continue

        def step(done, _total, sjob, offset=offset):
            if progress is not None:
                progress(offset + done, len(sjobs), sjob)

        for i, row in zip(idx, run([sjobs[i] for i in idx], step)):
            rows[i] = row
        offset += len(idx)
    return rows
