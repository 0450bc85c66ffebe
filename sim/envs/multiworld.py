"""Several robots in one room on one clock: the world the several-robot environment runs on.

The environment (:mod:`sim.envs.swarm`) asks a world for no more than this
interface, :class:`MultiRobotWorld`, so the swarm simulator slots in behind it:

=========================== ===================================================================
member                      what it must do
=========================== ===================================================================
``make(room, poses,         a world of ``len(poses)`` robots at ``poses`` (``(x, y,
uniform)``                  heading_deg)``, bodies apart) in ``room`` (its lamps, walls, sensor
                            model, zones); every random number (the sensors' noise) from
                            ``uniform``, a zero-argument source of floats in [0, 1) that also
                            has ``random()``
``n``, ``t``                robots; the shared clock, s (0 at the start)
``body_radius``             m, for the start check and the pictures
``command(i, v, w)``        hold ``(v, w)`` for robot ``i`` (clipped to the Create 3 limits)
``stop(i)``                 hold zero for robot ``i``
``advance(t)``              every robot to time ``t`` on the shared clock: exact arcs; a body
                            that meets a wall stops at the contact, as in :mod:`sim.world`;
                            two bodies that meet both stop there (they never overlap): a bump
                            for both, the wheels stopped for the rest of the interval
``hazard(i)``               ``"bump"`` once after robot ``i`` met a wall or a robot, else None
``read(i)``                 robot ``i``'s sensor reading now (the room's sensor model)
``pose(i)``                 ``(x, y, heading_rad)`` of robot ``i``
``bumps(i)``                contacts of robot ``i`` so far (walls and robots)
``measured(i)``             robot ``i``'s outcome so far: :func:`sim.engine.run_measured`'s dict
                            (``arrival_s``, ``crossing_s``, ``closest_m``, ``retention``,
                            ``decoy_arrival_s``, ``ended_at``)
``arrival(i)``,             its first entry into the capture zone (None before) and the time
``inside(i)``               spent in the zone since, s (cheap, every step)
=========================== ===================================================================

:class:`SharedWorld` is the minimal faithful version of it, built on the scalar
engine's :class:`sim.world.World` (one per robot, each with its own exact
:class:`sim.metrics.Metrics`): the robots advance together in pieces of at most
:data:`SharedWorld.PIECE_S`; a piece that would make two bodies overlap is cut at
their first contact (found by bisection to 1 um on the exact arcs), both robots
stop there, and the rest of the piece goes on for the others.
"""

import math

from minitaxis.errors import BadParameter
from minitaxis.robot import BODY_RADIUS_M
from sim.engine import run_measured, run_observer
from sim.world import SimPorts, World

__all__ = ["MultiRobotWorld", "SharedWorld"]


class MultiRobotWorld:
    """The interface of a several-robot world (see the module docstring); a class to
    document it and to check against: ``isinstance`` is not required."""

    MEMBERS = ("n", "t", "body_radius", "command", "stop", "advance", "hazard", "read", "pose",
               "bumps", "measured", "arrival", "inside")

    @classmethod
    def missing(cls, world) -> list:
        """The members ``world`` lacks."""
        return [m for m in cls.MEMBERS if not hasattr(world, m)]


class SharedWorld:
    """N robots in one room on one clock, on :class:`sim.world.World` (see the module
    docstring). ``SharedWorld(room, poses, uniform, body_radius=BODY_RADIUS_M)``."""

    PIECE_S = 0.05  # longest piece between contact checks (1.5 cm at the top speed)
    _TOL_M = 1e-6  # bisection to this gap; bodies closer than 2 r - tol overlap

    def __init__(self, room, poses, uniform, body_radius=BODY_RADIUS_M):
        self.room = room
        self.body_radius = float(body_radius)
        poses = [tuple(float(v) for v in p) for p in poses]
        if not poses:
            raise BadParameter("a SharedWorld needs at least one robot")
        self.n = len(poses)
        for i in range(self.n):
            for j in range(i):
                d = math.hypot(poses[i][0] - poses[j][0], poses[i][1] - poses[j][1])
                if d < 2.0 * self.body_radius:
                    raise BadParameter("robots %d and %d start %.3f m apart: expected at least "
                                       "%.2f m (two bodies)" % (j, i, d, 2 * self.body_radius))
        self.t = 0.0
        self._metrics, self._observers, self._worlds, self._ports = [], [], [], []
        for x, y, h in poses:
            metrics, observer = run_observer(room, x, y)
            world = World(x, y, math.radians(h), arena=room.arena, body_radius=body_radius,
                          observer=observer)
            self._metrics.append(metrics)
            self._observers.append(observer)
            self._worlds.append(world)
            self._ports.append(SimPorts(world, room.sensor(world, uniform)))

    # -- the ports of each robot -------------------------------------------------------
    def command(self, i, v, w):
        self._ports[i].drive.command(v, w)

    def stop(self, i):
        self._ports[i].drive.stop()

    def read(self, i) -> float:
        return self._ports[i].sensor.read()

    def pose(self, i) -> tuple:
        w = self._worlds[i]
        return w.x, w.y, w.heading

    def hazard(self, i):
        w = self._worlds[i]
        if w.bumped:
            w.bumped = False
            return "bump"
        return None

    def bumps(self, i) -> int:
        return self._worlds[i].bumps

    def measured(self, i) -> dict:
        return run_measured(self.room, self._metrics[i], self._observers[i], self._worlds[i])

    def arrival(self, i):
        return self._metrics[i].arrival

    def inside(self, i) -> float:
        return self._metrics[i].inside

    # -- the shared clock --------------------------------------------------------------
    def advance(self, t):
        """Every robot to time ``t`` (see the module docstring)."""
        while t - self.t > 1e-12:
            dt = min(self.PIECE_S, t - self.t)
            hit = self._first_contact(dt)
            if hit is None:
                self._move(self.t + dt)
                continue
            tau, pairs = hit
            self._move(self.t + tau)
            for i in set(k for pair in pairs for k in pair):
                w = self._worlds[i]
                w.v = w.w = 0.0  # the wheels stop, as at a wall
                w.bumped = True
                w.bumps += 1

    def _move(self, t):
        for w in self._worlds:
            w.advance(t)
        self.t = t

    def _ghosts(self, dt):
        """Every robot's ``(x, y)`` after ``dt`` more of its held command (walls included),
        computed on copies (no metrics)."""
        out = []
        for w in self._worlds:
            if w.v == 0.0:
                out.append((w.x, w.y))
                continue
            g = World(w.x, w.y, w.heading, arena=w.arena, body_radius=w.body_radius)
            g.v, g.w, g.t = w.v, w.w, w.t
            g.advance(w.t + dt)
            out.append((g.x, g.y))
        return out

    def _overlapping(self, ends):
        lim = 2.0 * self.body_radius - self._TOL_M
        pairs = []
        moving = [w.v != 0.0 for w in self._worlds]
        for i in range(self.n):
            for j in range(i):
                if (moving[i] or moving[j]) and \
                        math.hypot(ends[i][0] - ends[j][0], ends[i][1] - ends[j][1]) < lim:
                    pairs.append((j, i))
        return pairs

    def _first_contact(self, dt):
        """``(tau, pairs)``: the first time in ``[0, dt]`` two bodies meet and the pairs that
        meet then, or None."""
        pairs = self._overlapping(self._ghosts(dt))
        if not pairs:
            return None
        best, first = dt, []
        for pair in pairs:
            lo, hi = 0.0, dt  # no overlap at lo (the bodies never overlap), overlap at hi
            while (hi - lo) * 0.306 * 2 > self._TOL_M:
                mid = 0.5 * (lo + hi)
                if pair in self._overlapping(self._ghosts(mid)):
                    hi = mid
                else:
                    lo = mid
            if lo < best - 1e-12:
                best, first = lo, [pair]
            elif abs(lo - best) <= 1e-12:
                first.append(pair)
        return best, first
