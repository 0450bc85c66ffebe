"""Several robots in one room on one clock: the swarm's physics, where bodies never overlap.

The one several-robot world: the swarm engine (:mod:`sim.swarm`), the
several-robot environment (:mod:`sim.envs.swarm`) and the several-robot twin
(:mod:`hal.ros2.swarm_twin`) all run on :class:`SwarmWorld`. Each robot is a
:class:`sim.world.World` (its walls, its watchdog, the exact metrics as its
observer); this module adds the shared clock and the contacts between bodies.

=========================== ===================================================================
member                      what it does (:class:`MultiRobotWorld`, the interface)
=========================== ===================================================================
``n``, ``t``                robots; the shared clock, s (0 at the start)
``body_radius``             m (:data:`minitaxis.robot.FOOTPRINT_RADIUS_M`, 0.17)
``command(i, v, w)``        hold ``(v, w)`` for robot ``i``, clipped to the Create 3 limits
``stop(i)``                 hold zero for robot ``i``
``advance(t)``              every robot to ``t`` (below)
``hazard(i)``               once after a contact: ``"robot"`` (another robot) or ``"bump"``
                            (a wall), else None
``read(i)``                 robot ``i``'s reading now (the room's sensor model)
``pose(i)``                 ``(x, y, heading_rad)``
``bumps(i)``                contacts of robot ``i`` so far, walls and robots
``measured(i)``             its outcome so far (:func:`sim.engine.run_measured`)
``arrival(i)``,             its first entry into the capture zone (None before) and the time
``inside(i)``               in the zone since, s
=========================== ===================================================================

The motion between two bodies
-----------------------------

Every robot holds its command between decisions and moves along an exact arc
(:func:`sim.kinematics.arc`). ``advance(t)`` moves all robots together in
steps, each as long as no two bodies can touch during it (conservative
advancement). For a pair with gap ``g = d - 2 r`` between the bodies,
speeds ``s_i = |v_i|`` and ``g' = dg/dt`` now, the gap after a time ``tau``
is at least

* ``g - (s_i + s_j) tau``, always (a wall or the watchdog only slows a robot), and
* ``g + g' tau - A tau^2 / 2`` with ``A = |v_i w_i| + |v_j w_j|`` (the two
  centripetal accelerations bound the distance's second derivative from
  below) while neither robot's command changes, i.e. before the next wall
  contact or watchdog lapse of either;

a step is the longest time for which the larger bound keeps every gap at
least :data:`CONTACT_M` / 2. When a gap is within :data:`CONTACT_M` (1 um)
and not opening (``g' <= 0``) with a body moving, the two robots are in
contact: both stop, as at a wall (the wheels stopped until the next command),
and both report the hazard ``"robot"`` at their next decision; a command that
still drives into the other body is stopped again at once. Gaps therefore
never fall below ``CONTACT_M / 2`` (less at most what two robots travel in
the shortest step, :data:`_FLOOR_S` = 1 ns: 0.6 nm): bodies never overlap, and
a contact is found to within 1 um of where it happens. One robot alone takes one step per
``advance``: exactly the single-robot engine's motion.
"""

import math

from minitaxis.errors import BadParameter
from minitaxis.robot import FOOTPRINT_RADIUS_M
from sim.engine import run_measured, run_observer
from sim.world import SimDrive, World

__all__ = ["MultiRobotWorld", "SwarmWorld", "CONTACT_M", "ROBOT_HAZARD"]

CONTACT_M = 1e-6  # two bodies this close (gap between them) are touching
ROBOT_HAZARD = "robot"  # the hazard of a contact with another robot
WALL_HAZARD = "bump"  # the hazard of a contact with a wall (sim.world.SimHazards')
_FLOOR_S = 1e-9  # shortest step: a contact at once still lets the world move on
_OPENING = 1e-12  # m/s: a gap rate above this is opening


class MultiRobotWorld:
    """The interface of a several-robot world (the module docstring); a class to document it
    and to check against: ``isinstance`` is not required."""

    MEMBERS = ("n", "t", "body_radius", "command", "stop", "advance", "hazard", "read", "pose",
               "bumps", "measured", "arrival", "inside")

    @classmethod
    def missing(cls, world) -> list:
        """The members ``world`` lacks."""
        return [m for m in cls.MEMBERS if not hasattr(world, m)]


def _rngs(rng, n):
    """``n`` random sources: the list given, or one shared object ``n`` times."""
    if isinstance(rng, (list, tuple)):
        if len(rng) != n:
            raise BadParameter("rng holds %d sources for %d robots" % (len(rng), n))
        return list(rng)
    return [rng] * n


def check_apart(poses, body_radius=FOOTPRINT_RADIUS_M):
    """``BadParameter`` naming the first two ``poses`` whose bodies would overlap."""
    for i in range(len(poses)):
        for j in range(i):
            d = math.hypot(poses[i][0] - poses[j][0], poses[i][1] - poses[j][1])
            if d < 2.0 * body_radius:
                raise BadParameter("robots %d and %d start %.3f m apart: expected at least "
                                   "%.2f m (two bodies of radius %g m)"
                                   % (j + 1, i + 1, d, 2 * body_radius, body_radius))


class SwarmWorld:
    """N robots in one room on one clock (see the module docstring).

    ``SwarmWorld(room, poses, rng=None, body_radius=FOOTPRINT_RADIUS_M, watchdog=None)``:
    ``poses`` ``(x, y, heading_deg)`` per robot, bodies apart; ``rng`` the source of the
    sensors' noise (an object with ``random()``, or a list of one per robot; None: no
    sensors are built, set :attr:`sensors` yourself); ``watchdog`` each robot's drive
    watchdog, s (None: off, as in the study). :attr:`worlds` holds each robot's
    :class:`sim.world.World`, :attr:`drives` its :class:`sim.world.SimDrive`.
    """

    def __init__(self, room, poses, rng=None, body_radius=FOOTPRINT_RADIUS_M, watchdog=None):
        self.room = room
        self.body_radius = float(body_radius)
        poses = [tuple(float(v) for v in p) for p in poses]
        if not poses:
            raise BadParameter("a SwarmWorld needs at least one robot")
        check_apart(poses, self.body_radius)
        self.n = len(poses)
        self.t = 0.0
        self.worlds, self.drives, self._metrics, self._observers = [], [], [], []
        for x, y, h in poses:
            metrics, observer = run_observer(room, x, y)
            world = World(x, y, math.radians(h), arena=room.arena, body_radius=body_radius,
                          observer=observer, watchdog=watchdog)
            self._metrics.append(metrics)
            self._observers.append(observer)
            self.worlds.append(world)
            self.drives.append(SimDrive(world))
        self.sensors = [None] * self.n
        if rng is not None:
            self.sensors = [room.sensor(w, r) for w, r in zip(self.worlds, _rngs(rng, self.n))]
        self._met = [False] * self.n  # a robot contact not yet reported
        self.contacts = [0] * self.n  # robot contacts so far
        self.steps = 0  # steps taken (for the benchmarks)

    # -- each robot's ports ---------------------------------------------------------------
    def command(self, i, v, w):
        self.drives[i].command(v, w)

    def stop(self, i):
        self.drives[i].stop()

    def read(self, i) -> float:
        return self.sensors[i].read()

    def pose(self, i) -> tuple:
        w = self.worlds[i]
        return w.x, w.y, w.heading

    def hazard(self, i):
        """``"robot"`` once after robot ``i`` met another robot, ``"bump"`` once after it met a
        wall (both pending: ``"robot"``, the wall's is cleared too), else None."""
        w = self.worlds[i]
        if self._met[i]:
            self._met[i] = False
            w.bumped = False
            return ROBOT_HAZARD
        if w.bumped:
            w.bumped = False
            return WALL_HAZARD
        return None

    def bumps(self, i) -> int:
        return self.worlds[i].bumps + self.contacts[i]

    def measured(self, i) -> dict:
        return run_measured(self.room, self._metrics[i], self._observers[i], self.worlds[i])

    def arrival(self, i):
        return self._metrics[i].arrival

    def inside(self, i) -> float:
        return self._metrics[i].inside

    def gaps(self):
        """Every pair's gap between the bodies, m: ``{(i, j): g}`` for ``i < j``."""
        r2 = 2.0 * self.body_radius
        out = {}
        for i in range(self.n):
            for j in range(i + 1, self.n):
                a, b = self.worlds[i], self.worlds[j]
                out[(i, j)] = math.hypot(b.x - a.x, b.y - a.y) - r2
        return out

    # -- the shared clock -------------------------------------------------------------------
    def advance(self, t):
        """Every robot to time ``t`` (see the module docstring); no-op if ``t <= self.t``."""
        while t - self.t > 1e-12:
            step = self._step(t - self.t)
            end = t if step >= t - self.t else self.t + step
            for w in self.worlds:
                w.advance(end)
            self.t = end
            self.steps += 1
        self._step(0.0)  # contacts at the end: reported at the decision that follows

    def _event(self, k, horizon):
        """Time until robot ``k``'s command changes by itself (a wall, the watchdog), within
        ``horizon`` (``horizon`` when none)."""
        w = self.worlds[k]
        out = horizon
        if w.watchdog is not None and (w.v != 0.0 or w.w != 0.0):
            out = min(out, max(0.0, w.command_t + w.watchdog - w.t))
        if w.v != 0.0:
            hit = w.wall_time(out)
            if hit is not None:
                out = min(out, hit)
        return out

    def _velocities(self):
        ws = self.worlds
        return ([w.v * math.cos(w.heading) for w in ws], [w.v * math.sin(w.heading) for w in ws])

    def _contacts(self):
        """Stop every pair in contact whose gap does not open, until none is left (stopping a
        robot can close the gap it had been opening with a third)."""
        ws = self.worlds
        r2 = 2.0 * self.body_radius
        found = True
        while found:
            found = False
            vx, vy = self._velocities()
            for i in range(self.n):
                a = ws[i]
                for j in range(i + 1, self.n):
                    b = ws[j]
                    if (a.v == 0.0 and b.v == 0.0) or \
                            abs(b.x - a.x) > r2 + CONTACT_M or abs(b.y - a.y) > r2 + CONTACT_M:
                        continue
                    dx, dy = b.x - a.x, b.y - a.y
                    d = math.hypot(dx, dy)
                    if d - r2 > CONTACT_M:
                        continue
                    if ((vx[j] - vx[i]) * dx + (vy[j] - vy[i]) * dy) / d <= _OPENING:
                        self._touch(i, j)
                        vx[i] = vy[i] = vx[j] = vy[j] = 0.0
                        found = True

    def _step(self, horizon):
        """Stop the pairs in contact that do not open (:meth:`_contacts`); the longest safe
        step up to ``horizon`` (at least :data:`_FLOOR_S`, at most ``horizon``)."""
        self._contacts()
        ws = self.worlds
        n = self.n
        if horizon <= 0.0:
            return 0.0
        moving = [w.v != 0.0 for w in ws]
        if not any(moving):
            return horizon
        vx, vy = self._velocities()
        r2 = 2.0 * self.body_radius
        half = 0.5 * CONTACT_M
        step = horizon
        events = {}
        for i in range(n):
            a = ws[i]
            for j in range(i + 1, n):
                if not (moving[i] or moving[j]):
                    continue
                b = ws[j]
                dx, dy = b.x - a.x, b.y - a.y
                d = math.hypot(dx, dy)
                room = d - r2 - half
                if room < 0.0:
                    room = 0.0
                first = room / (abs(a.v) + abs(b.v))
                if first >= step:
                    continue
                rate = ((vx[j] - vx[i]) * dx + (vy[j] - vy[i]) * dy) / d  # the gap's rate
                accel = abs(a.v * a.w) + abs(b.v * b.w)
                if accel > 0.0:
                    second = (rate + math.sqrt(rate * rate + 2.0 * accel * room)) / accel
                else:
                    second = horizon if rate >= 0.0 else room / -rate
                if second > first:
                    for k in (i, j):
                        if k not in events:
                            events[k] = self._event(k, horizon)
                    second = min(second, events[i], events[j])
                step = min(step, max(first, second))
        return min(horizon, max(step, _FLOOR_S))

    def _touch(self, i, j):
        """Robots ``i`` and ``j`` are in contact: both stop, both report it."""
        for k in (i, j):
            w = self.worlds[k]
            w.v = w.w = 0.0
            self._met[k] = True
            self.contacts[k] += 1
