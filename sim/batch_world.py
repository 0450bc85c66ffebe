"""The simulated world of :mod:`sim.world` for N robots at once (numpy).

:class:`BatchWorld` holds every robot's pose and held command in arrays and
advances them all by one piece of motion per call, with the semantics of
:class:`sim.world.World`:

* exact arcs of constant ``(v, w)`` (:func:`sim.kinematics.arc`, the chord
  form ``chord = v dt sin(a)/a`` along ``heading + a``, ``a = w dt / 2``);
  commands clipped to the Create 3 limits as :class:`sim.world.SimDrive`;
  headings wrapped into ``(-pi, pi]`` every :data:`WRAP_SLOTS` steps and by
  :meth:`BatchWorld.finish`;
* walls (an ``arena``): the body stops at the first contact, solved in closed
  form on the arc (the heading where ``x`` or ``y`` reaches the wall, then one
  Newton step on the chord form), the wheels stop for the rest of the interval
  and :attr:`bumped` is set (the engine reports ``"bump"`` at the next
  decision);
* the watchdog: a command lapses ``watchdog`` s after it was given.

Every piece of motion is handed to a :class:`sim.batch_metrics.BatchMetrics`
(its ``add_motion``), which solves arrival, crossing, retention and closest approach on
it exactly.

Speed: besides ``x``, ``y`` and the heading angle, each robot keeps its
heading as a unit vector ``(c, s)``, rotated by the exact angle of each arc,
so a step needs the sine and cosine of ``a`` only (evaluated by their Taylor
series, after halving ``a`` until it is below 0.75 rad: within 5e-16 of libm),
not of the heading: that removes four transcendental calls per robot and
step. The vector is re-derived from the angle every :data:`RENORM_SLOTS`
steps, so the two never drift apart by more than a few 1e-15.

:class:`BatchSensor` reads the field at every robot's sensor point with the
sensor model of :class:`sim.world.SimSensor` (offset ahead of the centre, the
field's own noise, additive sensor noise, quantisation), using
``field.sample_many``, and with a room's whole model
(:mod:`sim.sensor_model`: shot noise, the recorded spread, saturation, several
flickering lamps), its settings one number or one per robot.
"""

import math

import numpy as np

from minitaxis.errors import BadParameter
from minitaxis.robot import BODY_RADIUS_M, MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S
from sim.batch_kernel import world as _loops

__all__ = ["BatchWorld", "BatchSensor", "SinCos", "RENORM_SLOTS", "SERIES_FROM"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_TOL_M = 1e-12  # as sim.world: this far past a wall bound counts as touching it
_LINE_W = 1e-9  # |w| (rad/s) below which a contact is solved on the straight line
_OUT_SIGN = np.array([[1.0], [-1.0], [1.0], [-1.0]])  # walls x = max, x = min, y = max, y = min
_Q_SIGN = np.array([[-1.0], [-1.0], [1.0], [1.0]])  # contact_times: sin th rows, cos th rows
WRAP_SLOTS = 8  # wrap the heading angles into (-pi, pi] this often (and at the end)
RENORM_SLOTS = 64  # re-derive the heading vector from the angle this often (a multiple)
_HALF_BELOW = 0.75  # rad: halve the angle until it is below this before the series
SERIES_FROM = 2048  # robots: below this, two libm calls beat ~30 calls of the series


class SinCos:
    """``sinc(a)``, ``sin(a)``, ``cos(a)`` for ``|a| <= amax``, by series and doubling.

    ``a`` is scaled by ``2**-h`` until ``|a| <= 0.75``; ``sinc`` of the small
    angle is its Taylor series in ``a**2`` (terms until the next is below
    1e-17 relative), ``sin = a sinc``, ``cos = sqrt(1 - sin**2)``; then ``h``
    doublings (``sinc(2b) = sinc(b) cos(b)``, ``sin 2b = 2 sin b cos b``,
    ``cos 2b = cos^2 b - sin^2 b``): within a few 1e-16 of libm. Above
    ``amax = pi``, and for fewer than 2048 angles (where the ~30 numpy calls of
    the series cost more than they save), numpy's own are used.
    """

    def __init__(self, amax, series=None):
        self.amax = float(amax)
        # None: the series from 2,048 angles on; True / False: always / never (a batch fixes
        # it from its size at the start, so a robot's bits do not change as runs end)
        self.series = series
        self.halvings = 0
        b = self.amax
        while b > _HALF_BELOW:
            b *= 0.5
            self.halvings += 1
        self.libm = self.amax > _PI
        terms = []  # sinc(b) = sum_k (-1)^k b^(2k) / (2k+1)!
        k = 0
        while True:
            coef = (-1.0) ** k / math.factorial(2 * k + 1)
            terms.append(coef)
            if abs(coef) * max(b, 1e-3) ** (2 * k) < 1e-18:
                break
            k += 1
        self.coefs = tuple(reversed(terms))  # Horner, highest first
        self.scale = 2.0 ** -self.halvings

    def uses_series(self, n):
        """Whether ``n`` angles are evaluated by the series (else by libm)."""
        if self.libm:
            return False
        return n >= SERIES_FROM if self.series is None else self.series

    def _buffers(self, n):
        bufs = self.__dict__.get("_bufs")
        if bufs is None or bufs[0].shape[0] != n:
            bufs = self._bufs = tuple(np.empty(n) for _ in range(5))
        return bufs

    def __call__(self, a, need_sinc=True):
        """``(sinc, sin, cos)`` of the array ``a`` (``sinc`` None unless ``need_sinc``).

        The results live in buffers of this object: use them before the next call.
        """
        if not self.uses_series(a.shape[0]):
            s = np.sin(a)
            with np.errstate(divide="ignore", invalid="ignore"):
                sinc = np.where(np.abs(a) < 1e-4, 1.0 - a * a / 6.0, s / a)
            return sinc, s, np.cos(a)
        b, z, sinc, s, c = self._buffers(a.shape[0])
        if self.halvings:
            np.multiply(a, self.scale, out=b)
        else:
            b[...] = a
        np.multiply(b, b, out=z)
        coefs = self.coefs
        sinc.fill(coefs[0])
        for k in coefs[1:]:
            np.multiply(sinc, z, out=sinc)
            np.add(sinc, k, out=sinc)
        np.multiply(b, sinc, out=s)
        t = z  # scratch from here on
        np.multiply(s, s, out=t)
        np.subtract(1.0, t, out=t)
        np.sqrt(t, out=c)
        for _ in range(self.halvings):
            if need_sinc:
                np.multiply(sinc, c, out=sinc)
            np.multiply(s, s, out=t)
            np.multiply(s, c, out=s)
            np.multiply(s, 2.0, out=s)
            np.multiply(c, c, out=c)
            np.subtract(c, t, out=c)
        return (sinc if need_sinc else None), s, c


class BatchWorld:
    """N robot poses in the plane, optionally walled in; see the module docstring.

    ``BatchWorld(x, y, heading, dt_max, arena=None, body_radius=BODY_RADIUS_M,
    watchdog=None, series=None)``: start arrays (heading in rad); ``dt_max`` the longest
    piece of motion (it sizes the series for ``sin``/``cos``); ``series``: the series
    (True) or libm (False) for ``sin``/``cos``, None: by the number of robots.
    """

    def __init__(self, x, y, heading, dt_max, arena=None, body_radius=BODY_RADIUS_M,
                 watchdog=None, series=None):
        self.n = len(x)
        self.x = np.array(x, dtype=np.float64)
        self.y = np.array(y, dtype=np.float64)
        h = np.arctan2(np.sin(heading), np.cos(heading))
        self.h = np.where(h == -_PI, _PI, h)
        self.c = np.cos(self.h)
        self.s = np.sin(self.h)
        self.v = np.zeros(self.n)
        self.w = np.zeros(self.n)
        self.bumped = np.zeros(self.n, dtype=bool)
        self.bumps = np.zeros(self.n, dtype=np.int64)
        self.watchdog = None if watchdog is None else float(watchdog)
        if self.watchdog is not None and not self.watchdog > 0.0:
            raise BadParameter("watchdog=%r is invalid: expected seconds > 0 or None" % (watchdog,))
        self.arena = None
        self.box = None
        r = float(body_radius)
        if arena is not None:
            self._set_arena(arena, r)
        self.dt_max = float(dt_max)
        # the series or libm for this batch's whole run, by its size at the start (or as
        # the caller says: a merged batch keeps each of its groups' own rule)
        self.trig = SinCos(0.5 * MAX_ANGULAR_RAD_S * self.dt_max,
                           series=self.n >= SERIES_FROM if series is None else bool(series))
        self._slots = 0
        self._dotp = None  # (metrics, heading . (position - peak)) after the last step
        self._spare = None  # buffers the next step writes into (made on first use)
        self.fast = False  # the compiled loops (sim.batch_kernel; the batch engine sets it)

    def _set_arena(self, arena, r):
        """One arena ``(xmin, ymin, xmax, ymax)`` for every robot, or a list of one per robot
        (None: no walls for that robot; the box bounds are then infinite)."""
        per_robot = isinstance(arena, list)
        arenas = arena if per_robot else [arena]
        boxes = []
        for a in arenas:
            if a is None:
                boxes.append((-math.inf, -math.inf, math.inf, math.inf))
                continue
            xmin, ymin, xmax, ymax = (float(v) for v in a)
            if not (xmax - xmin > 2 * r and ymax - ymin > 2 * r):
                raise BadParameter("arena=%r is too small for a body of radius %r m" % (a, r))
            boxes.append((xmin + r, ymin + r, xmax - r, ymax - r))
        if per_robot:
            if all(a is None for a in arenas):
                return
            if len(arenas) != self.n:
                raise BadParameter("arena holds %d arenas for %d robots: expected one per robot"
                                   % (len(arenas), self.n))
            self.arena = list(arenas)
            self.box = tuple(np.array(col) for col in zip(*boxes))
        else:
            self.arena = tuple(float(v) for v in arena)
            self.box = boxes[0]
        bx0, by0, bx1, by1 = self.box
        out = ~((bx0 <= self.x) & (self.x <= bx1) & (by0 <= self.y) & (self.y <= by1))
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise BadParameter("start (%r, %r) of robot %d is outside the arena %r for a "
                               "body of radius %r m" % (float(self.x[i]), float(self.y[i]), i,
                                                        arenas[i if per_robot else 0], r))

    # -- the drive ----------------------------------------------------------------
    def command(self, v, w, idx=None, clip=True):
        """Hold ``(v, w)``, clipped to the Create 3 limits (all robots or robots ``idx``);
        ``clip=False``: the caller guarantees they are within them."""
        if clip:
            v = _clipped(np.asarray(v, dtype=np.float64), MAX_LINEAR_M_S)
            w = _clipped(np.asarray(w, dtype=np.float64), MAX_ANGULAR_RAD_S)
        if idx is None:
            self.v, self.w = v, w
        else:
            self.v[idx] = v
            self.w[idx] = w

    def stop(self, mask):
        """Hold zero for the robots where ``mask`` is True (new arrays: the commands given
        may be the caller's)."""
        self.v = np.where(mask, 0.0, self.v)
        self.w = np.where(mask, 0.0, self.w)

    def place(self, idx, x, y, heading):
        """Put robots ``idx`` at ``(x, y, heading)`` (arrays, rad), standing still, no bump
        pending, no bumps counted: a new episode for them (the vector environment)."""
        h = np.arctan2(np.sin(heading), np.cos(heading))
        h = np.where(h == -_PI, _PI, h)
        if self.box is not None:
            bx0, by0, bx1, by1 = (b if isinstance(b, float) else b[idx] for b in self.box)
            out = ~((bx0 <= x) & (x <= bx1) & (by0 <= y) & (y <= by1))
            if np.any(out):
                raise BadParameter("start (%r, %r) is outside the arena %r" % (
                    float(np.asarray(x)[out][0]), float(np.asarray(y)[out][0]), self.arena))
        self.x[idx], self.y[idx], self.h[idx] = x, y, h
        self.c[idx], self.s[idx] = np.cos(h), np.sin(h)
        self.v = self.v.copy()
        self.w = self.w.copy()
        self.v[idx] = 0.0
        self.w[idx] = 0.0
        self.bumped[idx] = False
        self.bumps[idx] = 0
        self._dotp = None  # the kept heading products are stale now

    # -- physics ------------------------------------------------------------------
    def advance(self, t0, dt, metrics):
        """Integrate every robot's held command from ``t0`` for ``dt`` seconds (each a
        float, or one value per robot: robots on their own clocks)."""
        per_robot = isinstance(dt, np.ndarray)
        if per_robot:
            if not (dt > 0.0).any():
                return
        elif not dt > 0.0:
            return
        move = dt
        lapse = False
        if self.watchdog is not None:
            if per_robot:
                lapse = bool((dt > self.watchdog).any())
                if lapse:
                    move = np.minimum(dt, self.watchdog)
            elif self.watchdog < dt:
                lapse = True
                move = self.watchdog  # the command lapses: move, then stand still
        x0, y0, h0, c0, s0 = self.x, self.y, self.h, self.c, self.s
        v, w = self.v, self.w
        nxt, (a, chord, cm, sm, t1, dx1, dy1) = self._scratch()
        x1, y1, h1, c1, s1, d1, dot1 = nxt
        near = None
        if self.fast:  # the compiled loop: the same operations (sim.batch_kernel.world)
            near = _loops.arcs(self, x0, y0, h0, c0, s0, v, w, move, x1, y1, h1, c1, s1)
        else:
            self._arcs(x0, y0, h0, c0, s0, v, w, move, per_robot, a, chord, cm, sm, t1,
                       x1, y1, h1, c1, s1)
        tau = move
        hit = None
        if self.box is not None:
            tau, hit = self._walls(x0, y0, h0, c0, s0, v, w, move, x1, y1, h1, c1, s1, near)
        self._slots += 1
        if self._slots % WRAP_SLOTS == 0:
            self._wrap(h1)
            if self._slots % RENORM_SLOTS == 0:
                np.cos(h1, out=c1)
                np.sin(h1, out=s1)
        dot0 = self._dot(metrics)
        if self.fast:
            metrics.add_pieces(t0, x0, y0, h0, v, w, tau, x1, y1, c1, s1, d1, dot0, dot1,
                               c0, s0)
        else:
            px, py = metrics.px, metrics.py
            np.subtract(x1, px, out=dx1)
            np.subtract(y1, py, out=dy1)
            np.multiply(dx1, dx1, out=d1)
            d1 += np.multiply(dy1, dy1, out=t1)
            np.sqrt(d1, out=d1)
            np.multiply(dx1, c1, out=dot1)
            dot1 += np.multiply(dy1, s1, out=t1)
            metrics.add_motion(t0, x0, y0, h0, v, w, tau, x1, y1, d1, dot0, dot1, c0=c0, s0=s0)
        self._spare = (x0, y0, h0, c0, s0) + self._swap_d(d1, dot1)
        self.x, self.y, self.h, self.c, self.s = x1, y1, h1, c1, s1
        self._dotp = (metrics, dot1)
        rest_mask = None
        if hit is not None and len(hit):
            self.v = v = v.copy()
            self.w = w = w.copy()
            v[hit] = 0.0
            w[hit] = 0.0
            self.bumped[hit] = True
            self.bumps[hit] += 1
            rest_mask = hit
        if lapse:  # watchdog: everyone stands still for the rest
            self.v = np.zeros(self.n)
            self.w = np.zeros(self.n)
            idx = np.arange(self.n)
            tau_all = np.broadcast_to(np.asarray(tau, dtype=np.float64), (self.n,))
            rest = np.broadcast_to(np.asarray(dt, dtype=np.float64), (self.n,)) - tau_all
            self._rest(metrics, t0, tau_all, idx, rest, d1, dot1)
        elif rest_mask is not None:
            dts = dt[rest_mask] if per_robot else dt
            rest = dts - tau[rest_mask]
            self._rest(metrics, t0, tau[rest_mask], rest_mask, rest, d1[rest_mask],
                       dot1[rest_mask])

    def _arcs(self, x0, y0, h0, c0, s0, v, w, move, per_robot, a, chord, cm, sm, t1,
              x1, y1, h1, c1, s1):
        """The exact arcs of the held commands, into ``x1 .. s1`` (numpy)."""
        if per_robot:
            np.multiply(w, move, out=a)
            a *= 0.5
        else:
            np.multiply(w, 0.5 * move, out=a)
        sinc, sa, ca = self.trig(a)
        np.multiply(v, move, out=chord)
        chord *= sinc
        np.multiply(c0, ca, out=cm)  # heading at mid-arc: (c, s) rotated by a
        cm -= np.multiply(s0, sa, out=t1)
        np.multiply(s0, ca, out=sm)
        sm += np.multiply(c0, sa, out=t1)
        np.multiply(chord, cm, out=x1)
        x1 += x0
        np.multiply(chord, sm, out=y1)
        y1 += y0
        np.multiply(cm, ca, out=c1)  # heading at the end: rotated by a once more
        c1 -= np.multiply(sm, sa, out=t1)
        np.multiply(sm, ca, out=s1)
        s1 += np.multiply(cm, sa, out=t1)
        np.multiply(w, move, out=h1)
        h1 += h0

    def shrink(self, m):
        """Keep robots ``[:m]`` (views; the batch engine drops robots whose run has ended)."""
        for name in ("x", "y", "h", "c", "s", "v", "w", "bumped", "bumps"):
            setattr(self, name, getattr(self, name)[:m])
        if self.box is not None and isinstance(self.box[0], np.ndarray):
            self.box = tuple(b[:m] for b in self.box)
            self.arena = self.arena[:m]
        if self._spare is not None:
            self._spare = tuple(b[:m] for b in self._spare)
            self._tmp = tuple(b[:m] for b in self._tmp)
            self._dd = [b[:m] for b in self._dd]
        if self._dotp is not None:
            self._dotp = (self._dotp[0], self._dotp[1][:m])
        self.n = m

    def _scratch(self):
        """The next pose buffers (they become the state) and scratch arrays."""
        if self._spare is None:
            n = self.n
            self._spare = tuple(np.empty(n) for _ in range(7))
            self._tmp = tuple(np.empty(n) for _ in range(7))
            self._dd = [np.empty(n), np.empty(n)]  # distance and dot buffers in turn
        return self._spare, self._tmp

    def _swap_d(self, d1, dot1):
        """The (distance, dot) buffers the next step may write: the ones not in use."""
        free = self._dd
        self._dd = [d1, dot1]
        return tuple(free)

    def _dot(self, metrics):
        """Heading dotted with (position - peak) now (kept from the last step)."""
        if self._dotp is not None and self._dotp[0] is metrics:
            return self._dotp[1]
        return (self.x - metrics.px) * self.c + (self.y - metrics.py) * self.s

    def finish(self):
        """Wrap every heading into (-pi, pi] (they are wrapped lazily while running)."""
        self._wrap(self.h)

    def _rest(self, metrics, t0, tau, idx, rest, d1, dot1):
        """A stationary piece after ``tau`` for robots ``idx`` (bump or lapsed command)."""
        keep = rest > 0.0
        if np.count_nonzero(keep) < len(keep):
            idx, rest, d1, dot1 = idx[keep], rest[keep], d1[keep], dot1[keep]
            tau = tau[keep] if np.ndim(tau) else tau
        if not len(idx):
            return
        zero = np.zeros(len(idx))
        x, y, h = self.x[idx], self.y[idx], self.h[idx]
        if isinstance(t0, np.ndarray):
            t0 = t0[idx]
        metrics.add_motion(t0 + tau, x, y, h, zero, zero, rest, x, y, d1, dot1, dot1, idx=idx)

    @staticmethod
    def _wrap(h):
        """``h`` wrapped into (-pi, pi] in place."""
        h -= np.rint(h * (1.0 / _TWO_PI)) * _TWO_PI
        hi = h > _PI
        if np.count_nonzero(hi):
            h[hi] -= _TWO_PI
        lo = h <= -_PI
        if np.count_nonzero(lo):
            h[lo] += _TWO_PI

    # -- walls --------------------------------------------------------------------
    def _walls(self, x0, y0, h0, c0, s0, v, w, move, x1, y1, h1, c1, s1, k=None):
        """First contacts with the walls: fix the poses of the robots that hit one.

        Returns ``(tau, hit)``: per-robot time moved (an array) and the indices of
        the robots that met a wall. Updates ``x1, y1, h1, c1, s1`` in place. ``k``: the
        robots near a wall, when known (the compiled loop finds them).
        """
        bx0, by0, bx1, by1 = self.box
        if k is None:
            reach = np.abs(v) * move
            # within reach of some wall: the nearest wall's gap (a minimum is one of the four
            # gaps exactly, so this is the same test as one comparison per wall)
            gap = np.minimum(np.minimum(x0 - bx0, bx1 - x0), np.minimum(y0 - by0, by1 - y0))
            near = (reach > 0.0) & (gap <= reach)
            k = near.nonzero()[0]
        per_robot = isinstance(move, np.ndarray)
        tau = move.copy() if per_robot else np.full(self.n, move)
        if not len(k):
            return tau, k
        mk = move[k] if per_robot else move
        if isinstance(bx0, np.ndarray):  # one arena per robot: these robots' bounds
            bx0, by0, bx1, by1 = bx0[k], by0[k], bx1[k], by1[k]
        box = (bx0, by0, bx1, by1)
        tk = contact_times(x0[k], y0[k], h0[k], v[k], w[k], mk, box)
        # a robot whose end point is outside without a contact found (grazing): stop at once
        x1k, y1k = x1[k], y1[k]
        out = ((x1k < bx0 - _TOL_M) | (x1k > bx1 + _TOL_M) | (y1k < by0 - _TOL_M)
               | (y1k > by1 + _TOL_M))
        tk = np.where(out & ~(tk <= mk), 0.0, tk)
        hit_local = tk <= mk
        hit = k[hit_local]
        if not len(hit):
            return tau, hit
        th = tk[hit_local]
        xs, ys, hs = _arc(x0[hit], y0[hit], h0[hit], v[hit], w[hit], th)
        if isinstance(bx0, np.ndarray):
            bx0, by0, bx1, by1 = bx0[hit_local], by0[hit_local], bx1[hit_local], by1[hit_local]
        x1[hit] = np.clip(xs, bx0, bx1)
        y1[hit] = np.clip(ys, by0, by1)
        h1[hit] = hs
        c1[hit] = np.cos(hs)
        s1[hit] = np.sin(hs)
        tau[hit] = th
        return tau, hit



def _clipped(a, limit):
    """``a`` clipped to ``[-limit, limit]`` (a copy only when something is out of range)."""
    if a.size and (a.max() > limit or a.min() < -limit):
        return np.clip(a, -limit, limit)
    return a


def _arc(x, y, h, v, w, dt, heading=True):
    """:func:`sim.kinematics.arc` over arrays (libm sin/cos; for the few contact robots);
    ``heading=False``: the end position only (the heading None)."""
    a = 0.5 * w * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        sinc = np.where(np.abs(a) < 1e-4, 1.0 - a * a / 6.0, np.sin(a) / a)
    chord = v * dt * sinc
    mid = h + a
    return x + chord * np.cos(mid), y + chord * np.sin(mid), (h + w * dt if heading else None)


def _wall_excess(x, y, box):
    bx0, by0, bx1, by1 = box
    return np.array([x - bx1, bx0 - x, y - by1, by0 - y])


def contact_times(x0, y0, h0, v, w, dt, box):
    """First time in ``[0, dt]`` each path leaves ``box`` (inf if it does not).

    The centre follows the exact arc ``x = x0 + R (sin(h0 + w t) - sin h0)``,
    ``y = y0 - R (cos(h0 + w t) - cos h0)`` with ``R = v / w`` (a segment when
    ``|w| < 1e-9``). For each wall the heading at which the path crosses it
    outwards is found in closed form (one family of solutions mod 2 pi per
    wall), the first one ahead is taken and polished by a Newton step on the
    chord form. A robot touching a wall and moving out through it hits at once.

    The robots here are few (those near a wall), so the cost is the number of numpy
    calls, not their length: the four walls are rows of one array, and the segment or
    arc solution is computed only when some robot needs it.
    """
    bx0, by0, bx1, by1 = box
    sh, ch = np.sin(h0), np.cos(h0)
    # the four walls as rows: x = bx1, x = bx0, y = by1, y = by0, outward sign +1/-1
    if isinstance(bx0, np.ndarray):
        bound = np.array([bx1, bx0, by1, by0])
    else:
        bound = np.array([[bx1], [bx0], [by1], [by0]])
    out_sign = _OUT_SIGN
    p0 = np.array([x0, x0, y0, y0])
    comp = np.array([ch, ch, sh, sh])  # the heading's component along each wall's axis
    aw = np.abs(w)
    arcs = aw >= _LINE_W
    n_arcs = np.count_nonzero(arcs)
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = p0 - bound
        g0 = out_sign * gap  # excess at the start (<= 0 inside)
        vs = v * out_sign
        vel = vs * comp  # outward speed at the start
        moving_out = vel > 0.0
        touching = (g0 >= -_TOL_M) & moving_out  # at a wall and moving out: hits at once
        if n_arcs < len(arcs):  # segments: g(t) = g0 + vel t
            t_line = np.where(moving_out, np.maximum(-g0 / vel, 0.0), np.inf)
        if n_arcs:  # arcs: the heading theta where the coordinate reaches the bound
            rr = v / w if n_arcs == len(arcs) else np.where(arcs, v / w, np.inf)
            # x = x0 + R (sin th - sin h0) = bound: sin th = sin h0 + (bound - x0) / R;
            # y = y0 - R (cos th - cos h0) = bound: cos th = cos h0 - (bound - y0) / R
            # (bound - p0 = -gap exactly, so both are one expression over the four rows)
            q = np.array([sh, sh, ch, ch]) + _Q_SIGN * (gap / rr)
            qc = np.clip(q, -1.0, 1.0)
            outward = vs > 0.0
            theta = np.empty_like(p0)
            base = np.arcsin(qc[:2])  # outward means out_sign * v cos th > 0
            theta[:2] = np.where(outward[:2], base, _PI - base)
            base = np.arccos(qc[2:])  # outward means out_sign * v sin th > 0
            theta[2:] = np.where(outward[2:], base, -base)
            ahead = theta - h0  # turned through, the way the robot turns (h0 - theta: -ahead)
            turn = np.mod(np.where(w > 0.0, ahead, -ahead), _TWO_PI)
            at_start = (turn < 1e-12) | (turn > _TWO_PI - 1e-12)
            turn = np.where(at_start, np.where(touching, 0.0, _TWO_PI), turn)
            t = np.where(np.abs(q) <= 1.0, turn / aw, np.inf)
            if n_arcs < len(arcs):
                t = np.where(arcs, t, t_line)
        else:
            t = t_line
        t[touching] = 0.0
        best = t.min(axis=0)
    best[best > dt] = np.inf
    hit = (np.isfinite(best) & (best > 0.0)).nonzero()[0]
    if len(hit):
        _polish(best, hit, x0, y0, h0, v, w, dt, box)
    return best


def _polish(best, hit, x0, y0, h0, v, w, dt, box):
    """:func:`contact_times`' one Newton step on the exact chord form for the robots ``hit``
    (their contact times ``best`` > 0), kept only where it helps; ``best`` in place."""
    bx0, by0, bx1, by1 = box
    t = best[hit]
    xh, yh, hh0, vh, wh = x0[hit], y0[hit], h0[hit], v[hit], w[hit]
    xs, ys, _ = _arc(xh, yh, hh0, vh, wh, t, heading=False)
    if isinstance(bx0, np.ndarray):
        box = (bx0[hit], by0[hit], bx1[hit], by1[hit])
    g = _wall_excess(xs, ys, box)
    wall = np.argmax(g, axis=0)
    cols = np.arange(len(hit))
    gw = g[wall, cols]
    hh = hh0 + wh * t
    c, s = np.cos(hh), np.sin(hh)
    speed = vh * np.array([c, -c, s, -s])
    sw = speed[wall, cols]
    with np.errstate(divide="ignore", invalid="ignore"):
        t2 = np.clip(t - gw / sw, 0.0, dt[hit] if isinstance(dt, np.ndarray) else dt)
    xs2, ys2, _ = _arc(xh, yh, hh0, vh, wh, t2, heading=False)
    g2 = np.max(_wall_excess(xs2, ys2, box), axis=0)
    better = np.isfinite(t2) & (np.abs(g2) < np.abs(gw))
    best[hit] = np.where(better, t2, t)


class BatchSensor:
    """:class:`sim.world.SimSensor` for N robots: field at the sensor point, noise, quantum;
    with a room's whole sensor model (:mod:`sim.sensor_model`: several flickering lamps,
    shot noise, the recorded spread, saturation) when built by :meth:`from_model`.

    ``BatchSensor(field, offset=0.0, noise=0.0, quantum=0.0, shot_noise=0.0,
    saturation=None, recorded=())``. ``offset`` (the mounting offset, m),
    ``noise``, ``quantum``, ``shot_noise`` and ``saturation`` may each be one
    number or an array with one value per robot (robots of different rooms that
    share the field and :attr:`normals_per_reading` can share a batch).

    ``read(world, normals)`` returns one reading per robot; ``normals`` is the
    list of standard-normal arrays of this reading (:attr:`normals_per_reading`
    of them: first the field's own, ``field.normals``, then one for the
    sensor's noise when it has any).
    """

    def __init__(self, field, offset=0.0, noise=0.0, quantum=0.0, shot_noise=0.0,
                 saturation=None, recorded=()):
        values = {"offset": offset, "noise": noise, "quantum": quantum, "shot_noise": shot_noise}
        if saturation is not None:
            values["saturation"] = saturation
        for name, value in values.items():
            values[name] = _setting(name, value, name != "offset")
        self.field = field
        self.offset = values["offset"]
        self.noise = values["noise"]
        self.quantum = values["quantum"]
        self.shot_noise = values["shot_noise"]
        self.saturation = values.get("saturation")
        self.recorded = tuple(recorded)
        self.noisy = bool(field.noisy)
        self.field_normals = int(getattr(field, "normals", int(self.noisy)))
        self.sensor_noisy = bool(_any(self.noise) or _any(self.shot_noise) or self.recorded)
        self.normals_per_reading = self.field_normals + int(self.sensor_noisy)
        self._plain = not (_any(self.shot_noise) or self.recorded)

    @classmethod
    def from_model(cls, field, model):
        """The batch sensor of a :class:`sim.sensor_model.SensorModel` reading ``field``."""
        return cls(field, model.sensor_offset, model.noise_sd, model.quantum, model.shot_noise,
                   model.saturation, model.recorded)

    @classmethod
    def per_robot(cls, field, models):
        """One sensor for robots with their own :class:`~sim.sensor_model.SensorModel`
        each (one per robot, in order), reading one ``field``: their settings as arrays
        (a setting every robot shares stays one number). Every model must draw the same
        normals per reading (all noisy or none; the same recorded spread)."""
        models = list(models)
        if not models:
            raise BadParameter("per_robot needs at least one sensor model")
        noisy = set(m.noisy for m in models)
        recorded = set(tuple(id(c) for _, _, c in m.recorded) for m in models)
        if len(noisy) > 1 or len(recorded) > 1:
            raise BadParameter("sensor models that draw different normals per reading cannot "
                               "share a batch: group robots with and without sensor noise apart")

        def column(name):
            vals = [getattr(m, name) for m in models]
            return vals[0] if all(v == vals[0] for v in vals) else np.array(vals, dtype=float)

        sats = [m.saturation for m in models]
        saturation = sats[0] if all(v == sats[0] for v in sats) else np.array(
            [np.inf if v is None else v for v in sats])
        return cls(field, column("sensor_offset"), column("noise_sd"), column("quantum"),
                   column("shot_noise"), saturation, models[0].recorded)

    def read(self, world, normals):
        c, s = world.c, world.s
        off = self.offset
        if _any(off):
            px = world.x + off * c
            py = world.y + off * s
        else:
            px, py = world.x, world.y
        k = self.field_normals
        xi = None if k == 0 else normals[0] if k == 1 else normals[:k]
        out = self.field.sample_many(px, py, c, s, xi)
        if self.sensor_noisy:
            if self._plain:
                out = out + self.noise * normals[-1]
            else:
                var = np.multiply(self.noise, self.noise) + np.multiply(
                    np.multiply(self.shot_noise, self.shot_noise), np.maximum(out, 0.0))
                for xc, yc, curve in self.recorded:
                    r = curve.sd_many(np.hypot(px - xc, py - yc))
                    var = var + r * r
                out = out + np.sqrt(var) * normals[-1]
        q = self.quantum
        if isinstance(q, np.ndarray):
            safe = np.where(q > 0.0, q, 1.0)
            out = np.where(q > 0.0, safe * np.floor(out / safe + 0.5), out)
        elif q:
            out = q * np.floor(out / q + 0.5)
        if self.saturation is not None:
            out = np.minimum(out, self.saturation)
        return out


def _any(value):
    """Whether a setting (a number or a per-robot array) is nonzero anywhere."""
    return bool(np.any(value)) if isinstance(value, np.ndarray) else bool(value)


def _setting(name, value, nonnegative):
    """A sensor setting as a float or a float array, finite (and >= 0 unless the offset)."""
    if isinstance(value, np.ndarray):
        arr = value.astype(np.float64)
        bad = ~np.isfinite(arr) | ((arr < 0.0) if nonnegative else False)
        if name == "saturation":
            bad = np.isnan(arr) | (arr <= 0.0)
        if bad.any():
            raise BadParameter("sensor %s=%r (robot %d) is invalid: expected a finite number%s"
                               % (name, float(arr[bad][0]), int(np.flatnonzero(bad)[0]),
                                  " >= 0" if nonnegative else ""))
        return arr
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or (nonnegative and value < 0.0):
        raise BadParameter("sensor %s=%r is invalid: expected a finite number%s"
                           % (name, value, " >= 0" if nonnegative else ""))
    return float(value)
