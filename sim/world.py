"""The simulated world and the adapters that implement the core's ports over it.

The simulator runs the very same :func:`minitaxis.loop.run_loop` as the robot:
the only difference is the adapters handed to it.

============== ======================= =========================================
port           adapter                 what it does here
============== ======================= =========================================
clock          :class:`SimClock`       ``now()`` is world time; ``sleep_until(t)``
                                       advances the world to ``t``, integrating
                                       the held command (exact arcs)
drive          :class:`SimDrive`       ``command(v, w)`` clips to the Create 3
                                       limits and holds it; ``stop()`` holds 0
sensor         :class:`SimSensor`      reads the field at the sensor's point
                                       (``offset`` m ahead of the centre), adds
                                       sensor noise, quantises
pose           :class:`SimPose`        the true pose (for the trace and metrics)
hazards        :class:`SimHazards`     ``"bump"`` once after the robot met a wall
============== ======================= =========================================

:func:`ports` builds the five together as a :class:`SimPorts` (named
attributes); :func:`sim.engine.sim_ports` does it for a scenario and a seed.

World state (:class:`World`), all public attributes: ``x``, ``y`` (m),
``heading`` (rad, kept in (-pi, pi]), ``t`` (s), the held command ``v``, ``w``
and the time it was given, ``command_t``.

Walls: with an ``arena`` ``(xmin, ymin, xmax, ymax)`` the robot's centre stays
``body_radius`` inside it. A motion that would take the body through a wall
stops at the contact point, the wheels stop for the rest of the interval (as
the Create 3 does on a bump), and the hazards port reports ``"bump"`` once, at
the next decision. Turning in place against a wall, or moving along or away
from it, is free.

Limitation: there is no bump reflex. The Create 3 backs off after a bump
before it obeys commands again, and the digital twin
(:mod:`hal.ros2.twin`) models that; here the robot stays at the contact point
and the next command starts from there. A command that still drives into the
wall is stopped again at once, its turn included (the whole piece stops), so a
controller that keeps driving forward while facing the wall stays pinned there
for the rest of the run: Braitenberg 2b in ``angled-lamp`` does (in all 200
runs of ``minitaxis compare --seeds 40`` its pose freezes against a wall
within 38 s). Only a command that does not push into the wall gets the robot
free: ``v = 0`` (like the learner's passive turn in place), or a heading
along or away from it.

Watchdog: with ``watchdog=s`` (the Create 3 firmware: 0.5 s,
:data:`minitaxis.robot.WATCHDOG_S`) the held command lapses to zero ``s``
seconds after it was given. Off by default in the study, because the robot's
adapter re-sends the command to keep it alive; a digital twin can enable it.

Observer: ``observer.add_motion(t0, x0, y0, h0, v, w, dt, x1, y1)`` is called for
every piece of motion (constant ``v``, ``w`` over ``dt`` from pose
``(x0, y0, h0)`` at ``t0`` to ``(x1, y1)``); :class:`sim.metrics.Metrics`
uses it to find crossings between decisions exactly.
"""

import math

from minitaxis.errors import BadParameter
from minitaxis.robot import BODY_RADIUS_M, MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S
from sim.kinematics import arc, wrap_angle

__all__ = ["World", "SimClock", "SimDrive", "SimSensor", "SimPose", "SimHazards", "Normals",
           "SimPorts", "ports"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_TOL_M = 1e-12  # a body this far past a wall bound counts as touching it
_SMALL = 1e-4   # |w dt / 2| below which sin(a)/a uses its series


class World:
    """A robot pose in the plane, optionally walled in; see the module docstring.

    ``World(x=0.0, y=0.0, heading=0.0, arena=None, body_radius=BODY_RADIUS_M,
    watchdog=None, observer=None)``.
    """

    __slots__ = ("x", "y", "heading", "t", "v", "w", "command_t", "arena", "body_radius",
                 "watchdog", "_observer", "_observe", "bumped", "bumps", "_box", "_simple")

    def __init__(self, x=0.0, y=0.0, heading=0.0, arena=None, body_radius=BODY_RADIUS_M,
                 watchdog=None, observer=None):
        self.x = float(x)
        self.y = float(y)
        self.heading = wrap_angle(float(heading))
        self.t = 0.0
        self.v = 0.0
        self.w = 0.0
        self.command_t = 0.0
        self.body_radius = float(body_radius)
        self.watchdog = None if watchdog is None else float(watchdog)
        if self.watchdog is not None and not self.watchdog > 0.0:
            raise BadParameter("watchdog=%r is invalid: expected seconds > 0 or None" % (watchdog,))
        self.observer = observer
        self.bumped = False
        self.bumps = 0
        self.arena = None
        self._box = None
        if arena is not None:
            xmin, ymin, xmax, ymax = (float(a) for a in arena)
            r = self.body_radius
            if not (xmax - xmin > 2 * r and ymax - ymin > 2 * r):
                raise BadParameter("arena=%r is too small for a body of radius %r m" % (arena, r))
            self.arena = (xmin, ymin, xmax, ymax)
            self._box = (xmin + r, ymin + r, xmax - r, ymax - r)
            bx0, by0, bx1, by1 = self._box
            if not (bx0 <= self.x <= bx1 and by0 <= self.y <= by1):
                raise BadParameter("start (%r, %r) is outside the arena %r for a body of "
                                   "radius %r m" % (x, y, self.arena, r))
        self._simple = self._box is None and self.watchdog is None

    @property
    def observer(self):
        """The object told of every piece of motion (``add_motion``), or None."""
        return self._observer

    @observer.setter
    def observer(self, observer):
        observe = None
        if observer is not None:
            observe = getattr(observer, "add_motion", None)
            if not callable(observe):
                raise BadParameter("observer=%r is invalid: expected an object with "
                                   "add_motion(t0, x0, y0, h0, v, w, dt, x1, y1)" % (observer,))
        self._observer = observer
        self._observe = observe

    # -- physics -----------------------------------------------------------------
    def advance(self, t):
        """Integrate the held command from :attr:`t` to ``t`` (no-op if ``t <= self.t``)."""
        dt = t - self.t
        if not dt > 0.0:
            return
        if not self._simple:
            self._advance_general(t)
            return
        v = self.v
        w = self.w
        x = self.x
        y = self.y
        h = self.heading
        if v != 0.0:  # kinematics.arc, inlined: this is the hot path
            a = 0.5 * w * dt
            if -_SMALL < a < _SMALL:
                c = v * dt * (1.0 - a * a / 6.0)
            else:
                c = v * dt * math.sin(a) / a
            m = h + a
            x1 = x + c * math.cos(m)
            y1 = y + c * math.sin(m)
        else:
            x1 = x
            y1 = y
        h1 = h + w * dt
        if h1 > _PI or h1 <= -_PI:
            h1 = wrap_angle(h1)
        observe = self._observe
        if observe is not None:
            observe(self.t, x, y, h, v, w, dt, x1, y1)
        self.x = x1
        self.y = y1
        self.heading = h1
        self.t = t

    def _advance_general(self, t):
        if self.watchdog is not None and (self.v != 0.0 or self.w != 0.0):
            lapse = self.command_t + self.watchdog
            if lapse < t:
                if lapse > self.t:
                    self._piece(lapse - self.t)
                self.v = 0.0
                self.w = 0.0
        if t > self.t:
            self._piece(t - self.t)
        self.t = t

    def _piece(self, dt):
        """Move with the held command for ``dt``, stopping at a wall; advances :attr:`t`."""
        v, w = self.v, self.w
        x, y, h, t0 = self.x, self.y, self.heading, self.t
        tau = dt
        contact = False
        if self._box is not None and v != 0.0:
            hit = self._contact(x, y, h, v, w, dt)
            if hit is not None:
                tau, contact = hit, True
        x1, y1, h1 = arc(x, y, h, v, w, tau)
        if self._box is not None:
            bx0, by0, bx1, by1 = self._box
            x1 = bx0 if x1 < bx0 else bx1 if x1 > bx1 else x1
            y1 = by0 if y1 < by0 else by1 if y1 > by1 else y1
        if h1 > _PI or h1 <= -_PI:
            h1 = wrap_angle(h1)
        observe = self._observe
        if tau > 0.0 and observe is not None:
            observe(t0, x, y, h, v, w, tau, x1, y1)
        self.x, self.y, self.heading, self.t = x1, y1, h1, t0 + tau
        if contact:
            self.bumped = True
            self.bumps += 1
            self.v = 0.0
            self.w = 0.0
            rest = dt - tau
            if rest > 0.0:
                if observe is not None:
                    observe(self.t, x1, y1, h1, 0.0, 0.0, rest, x1, y1)
                self.t = t0 + dt

    def _contact(self, x, y, h, v, w, dt):
        """First time in ``[0, dt]`` the body meets a wall, or None."""
        bx0, by0, bx1, by1 = self._box
        reach = abs(v) * dt
        if x - bx0 > reach and bx1 - x > reach and y - by0 > reach and by1 - y > reach:
            return None
        # Split [0, dt] where cos or sin of the heading changes sign: on each piece
        # x(tau) and y(tau) are monotone, so a wall is crossed at most once there.
        cuts = [0.0]
        if w != 0.0:
            h_end = h + w * dt
            lo, hi = (h, h_end) if w > 0 else (h_end, h)
            k = math.ceil(lo / (_PI / 2))
            while k * (_PI / 2) < hi:
                tau = (k * (_PI / 2) - h) / w
                if 0.0 < tau < dt:
                    cuts.append(tau)
                k += 1
            cuts.sort()
        cuts.append(dt)

        def excess_of(tau, i):  # how far past wall i the centre is at tau
            px, py, _ = arc(x, y, h, v, w, tau)
            return (bx0 - px, px - bx1, by0 - py, py - by1)[i]

        for ta, tb in zip(cuts, cuts[1:]):
            end = arc(x, y, h, v, w, tb)
            ends = (bx0 - end[0], end[0] - bx1, by0 - end[1], end[1] - by1)
            if max(ends) <= _TOL_M:
                continue
            first = tb
            for i in range(4):
                if ends[i] <= _TOL_M:
                    continue
                a, b = ta, tb  # excess_of(a, i) <= 0 < excess_of(b, i) on a monotone piece
                if excess_of(a, i) >= -_TOL_M:
                    first = min(first, a)
                    continue
                for _ in range(60):
                    mid = 0.5 * (a + b)
                    if excess_of(mid, i) > 0.0:
                        b = mid
                    else:
                        a = mid
                first = min(first, a)
            return first
        return None


# -- ports -------------------------------------------------------------------------
class SimClock:
    """Clock port: world time; ``sleep_until(t)`` advances the world to ``t``.

    ``sleep_until`` is the world's :meth:`World.advance` itself (one call less
    per decision on the hot path).
    """

    __slots__ = ("world", "sleep_until")

    def __init__(self, world):
        self.world = world
        self.sleep_until = world.advance

    def now(self):
        return self.world.t


class SimDrive:
    """Drive port: clips ``(v, w)`` to the Create 3 limits and holds it in the world."""

    __slots__ = ("world", "commands", "stops")

    def __init__(self, world):
        self.world = world
        self.commands = 0
        self.stops = 0

    def command(self, linear_m_s, angular_rad_s):
        v = linear_m_s
        w = angular_rad_s
        if v - v != 0.0 or w - w != 0.0:
            raise BadParameter("command (%r, %r) is not finite: expected m/s and rad/s" % (v, w))
        world = self.world
        world.v = MAX_LINEAR_M_S if v > MAX_LINEAR_M_S else -MAX_LINEAR_M_S \
            if v < -MAX_LINEAR_M_S else v
        world.w = MAX_ANGULAR_RAD_S if w > MAX_ANGULAR_RAD_S else -MAX_ANGULAR_RAD_S \
            if w < -MAX_ANGULAR_RAD_S else w
        world.command_t = world.t
        self.commands += 1

    def stop(self):
        world = self.world
        world.v = 0.0
        world.w = 0.0
        world.command_t = world.t
        self.stops += 1


class Normals:
    """Standard normal draws from a ``random.Random``, by Box-Muller in blocks.

    Each pair of uniforms ``(u1, u2)`` gives ``r cos(2 pi u1)`` then
    ``r sin(2 pi u1)`` with ``r = sqrt(-2 ln(1 - u2))``; blocks of
    :data:`BLOCK` normals are made at a time (three times cheaper than
    ``random.gauss`` per draw). The sequence depends only on the stream.
    """

    BLOCK = 256

    __slots__ = ("_random",)

    def __init__(self, rng):
        self._random = rng.random

    def block(self):
        """The next :data:`BLOCK` normals, as a list."""
        r = self._random
        out = []
        put = out.append
        log, sqrt, cos, sin = math.log, math.sqrt, math.cos, math.sin
        for _ in range(self.BLOCK // 2):
            a = _TWO_PI * r()
            rad = sqrt(-2.0 * log(1.0 - r()))
            put(rad * cos(a))
            put(rad * sin(a))
        return out


class SimSensor:
    """Sensor port: the field read at the sensor's point, with sensor noise and quantisation.

    ``SimSensor(world, field, offset=0.0, noise=0.0, quantum=0.0, rng=None)``:
    the sensor sits ``offset`` m ahead of the centre along the heading. Per
    reading it draws, from ``rng`` (the world's ``random.Random`` stream, via
    :class:`Normals`), one standard normal for the field's own noise when
    ``field.noisy``, then one for an additive ``N(0, noise^2)`` when
    ``noise > 0``; with ``quantum > 0`` the reading is then rounded to the
    nearest multiple of it (``quantum=1``: integer counts, as a TSL2591 gives).
    """

    __slots__ = ("world", "field", "offset", "noise", "quantum", "_sample", "_noisy", "_normals",
                 "_buf", "_i")

    def __init__(self, world, field, offset=0.0, noise=0.0, quantum=0.0, rng=None):
        import random

        for name, value in (("offset", offset), ("noise", noise), ("quantum", quantum)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or (name != "offset" and value < 0.0):
                raise BadParameter("sensor %s=%r is invalid: expected a finite number%s"
                                   % (name, value, "" if name == "offset" else " >= 0"))
        self.world = world
        self.field = field
        self.offset = float(offset)
        self.noise = float(noise)
        self.quantum = float(quantum)
        self._normals = Normals(random.Random(0) if rng is None else rng)
        self._buf = ()
        self._i = 0
        self._sample = field.sample
        self._noisy = bool(field.noisy)

    def point(self):
        """``(x, y, heading)`` of the sensor now."""
        w = self.world
        h = w.heading
        off = self.offset
        if off:
            return w.x + off * math.cos(h), w.y + off * math.sin(h), h
        return w.x, w.y, h

    def _normal(self):
        i = self._i
        if i >= len(self._buf):
            self._buf = self._normals.block()
            i = 0
        self._i = i + 1
        return self._buf[i]

    def read(self):
        w = self.world
        h = w.heading
        if self._noisy:  # self._normal(), inlined
            i = self._i
            buf = self._buf
            if i >= len(buf):
                buf = self._buf = self._normals.block()
                i = 0
            self._i = i + 1
            xi = buf[i]
        else:
            xi = 0.0
        off = self.offset
        if off:
            c = self._sample(w.x + off * math.cos(h), w.y + off * math.sin(h), h, xi)
        else:
            c = self._sample(w.x, w.y, h, xi)
        if self.noise:
            c += self.noise * self._normal()
        q = self.quantum
        if q:
            c = q * math.floor(c / q + 0.5)
        return c


class SimPose:
    """Pose port: the world's true ``(x, y, heading_rad)``."""

    __slots__ = ("world",)

    def __init__(self, world):
        self.world = world

    def pose(self):
        w = self.world
        return w.x, w.y, w.heading


class SimHazards:
    """Hazards port: ``"bump"`` once after the robot met a wall, else None."""

    __slots__ = ("world",)

    def __init__(self, world):
        self.world = world

    def hazard(self):
        w = self.world
        if w.bumped:
            w.bumped = False
            return "bump"
        return None


class SimPorts:
    """The five ports :func:`minitaxis.loop.run_loop` needs, over one :class:`World`.

    Attributes: ``world``, ``clock`` (:class:`SimClock`), ``drive``
    (:class:`SimDrive`), ``sensor`` (:class:`SimSensor`, or what a sensor model
    put in its place), ``pose`` (:class:`SimPose`) and ``hazards``
    (:class:`SimHazards`, None when the world has no walls: nothing can pause the
    run).
    """

    __slots__ = ("world", "clock", "drive", "sensor", "pose", "hazards")

    def __init__(self, world, sensor):
        self.world = world
        self.clock = SimClock(world)
        self.drive = SimDrive(world)
        self.sensor = sensor
        self.pose = SimPose(world)
        self.hazards = SimHazards(world) if world.arena is not None else None


def ports(world, field, offset=0.0, noise=0.0, quantum=0.0, rng=None):
    """The :class:`SimPorts` over ``world``, its sensor a :class:`SimSensor` reading
    ``field`` (``offset``, ``noise``, ``quantum`` and ``rng`` as for SimSensor)."""
    return SimPorts(world, SimSensor(world, field, offset, noise, quantum, rng))
