"""Extremum seeking (:mod:`minitaxis.baselines.extremum`) as a batch form.

Per robot and decision ``k`` (its own decision count, so a bump delays the
dither as it does on the scalar controller), as
:class:`~minitaxis.baselines.extremum.ExtremumSeeking`::

    eta   = x at the first decision
    xi    = x - eta;  relative: xi = xi / max(|eta|, level_floor)  (``>``, as the scalar)
    eta   = eta + alpha (x - eta),  alpha = 1 - exp(-washout interval)
    Omega = dither[k] + gain xi sin_now[k],  clipped to the Create 3 limit
    v     = speed;  state = 3 if x > previous else 2 (2 at the first decision)

The dither's transcendentals depend on the settings and ``k`` only:
``sin_now[k] = sin(omega t_k)`` and ``dither[k] = a (sin(omega (t_k + dt)) -
sin_now[k]) / dt`` with ``t_k = k dt`` are tabulated once per distinct
``(amplitude, frequency, interval)`` with :func:`math.sin` (the scalar
controller's own libm calls, so the tables are bit for bit its values), and a
decision is one gather from them. ``alpha`` is the scalar controller's own.
"""

import math

import numpy as np

from minitaxis.robot import MAX_ANGULAR_RAD_S
from sim.batch_controllers import BatchController, DrivingForm, distinct, per_robot

__all__ = ["BatchExtremumSeeking", "dither_tables"]


def dither_tables(amplitude, frequency, interval, count):
    """``(sin_now, dither)`` for decisions ``0 .. count - 1``, as the scalar computes them."""
    w, dt, a = frequency, interval, amplitude
    ts = [k * dt for k in range(count)]
    s_now = list(map(math.sin, [w * t for t in ts]))
    s_next = list(map(math.sin, [w * (t + dt) for t in ts]))
    dither = [a * (s1 - s0) / dt for s0, s1 in zip(s_now, s_next)]
    return np.array(s_now, dtype=np.float64), np.array(dither, dtype=np.float64)


class BatchExtremumSeeking(DrivingForm, BatchController):
    """N extremum-seeking controllers; see the module docstring. ``slots``: the most
    decisions any robot takes (the tables' length)."""

    may_overflow = True
    _STATE = ("eta", "prev", "state", "xi", "row")
    _SETTINGS = ("speed", "gain", "alpha", "floor", "relative", "col")

    def __init__(self, jobs, prepared=None, slots=None):
        super().__init__(jobs)
        own = self._prepared(jobs, prepared)
        self.speed = per_robot([c.speed for c in own])
        self.gain = per_robot([c.gain for c in own])
        self.alpha = per_robot([c._alpha for c in own])
        self.floor = per_robot([c.level_floor for c in own])
        self.relative = np.array([c.relative == 1.0 for c in own])
        if slots is None:
            from sim.batch import slot_count

            slots = max(slot_count(float(j.duration_s), c.interval) for j, c in zip(jobs, own))
        self.slots = max(1, int(slots))
        # one table column per distinct (amplitude, frequency, interval)
        dkeys, dindex = distinct(own, lambda c: (c.amplitude, c.frequency, c.interval))
        cols = [dither_tables(c.amplitude, c.frequency, c.interval, self.slots) for c in dkeys]
        self._sin = np.stack([c[0] for c in cols], axis=1).reshape(-1)  # [k * S + s]
        self._dither = np.stack([c[1] for c in cols], axis=1).reshape(-1)
        self._ncol = len(dkeys)
        self.col = dindex
        self.all_relative = bool(self.relative.all())
        self._driving_state()
        self.eta = np.zeros(self.n)
        self.xi = np.zeros(self.n)
        self.row = np.zeros(self.n, dtype=np.int64)  # k * S: the decision's table row

    def _decide(self, x, words, first):
        x = np.asarray(x, dtype=np.float64)
        eta = x.copy() if first else self.eta
        xi = x - eta
        if self.all_relative:
            level = np.abs(eta)
            xi /= np.where(level > self.floor, level, self.floor)
        elif self.relative.any():
            level = np.abs(eta)
            xi = np.where(self.relative, xi / np.where(level > self.floor, level, self.floor), xi)
        step = x - eta
        step *= self.alpha
        self.eta = eta + step
        at = self.row + self.col
        omega = self.gain * xi
        omega *= self._sin.take(at)
        omega = self._dither.take(at) + omega
        np.clip(omega, -MAX_ANGULAR_RAD_S, MAX_ANGULAR_RAD_S, out=omega)
        self.xi = xi
        self.row = self.row + self._ncol
        return self._rose(x, first), omega

    def record(self):
        return {"xi": self.xi}

    has_loop = True

    @staticmethod
    def compile_loop():
        """Compile :func:`_loop` (numba; its cache keeps it)."""
        from sim.batch_kernel.jit import jit_loops

        jit_loops(globals(), _LOOPS)

    def decide_fast(self, reading, words, first, skipped=None):
        """:meth:`decide` on :func:`_loop` (the same operations; the state in place)."""
        x = np.asarray(reading, dtype=np.float64)
        speed, gain, alpha, floor = self._floats("speed", "gain", "alpha", "floor")
        v, w = np.empty(self.n), np.empty(self.n)
        _loop(x, first, self._skipped(skipped), self.eta, self.xi, self.prev, self.state,
              self.steps, self.row, self.col, self._ncol, self.relative, speed, gain, alpha,
              floor, self._sin, self._dither, MAX_ANGULAR_RAD_S, v, w)
        return v, w


_LOOPS = ("_loop",)


def _loop(x, first, skipped, eta, xis, prev, state, steps, row, col, ncol, relative, speed,
          gain, alpha, floor, sin_now, dither, limit, v, w):
    """:meth:`BatchExtremumSeeking._decide` and ``_rose`` per robot, in their order."""
    for i in range(x.shape[0]):
        if skipped[i]:
            v[i] = speed[i]
            w[i] = 0.0
            continue
        xv = x[i]
        e = xv if first else eta[i]
        xi = xv - e
        if relative[i]:
            level = abs(e)
            xi = xi / (level if level > floor[i] else floor[i])
        step = xv - e
        step = step * alpha[i]
        eta[i] = e + step
        at = row[i] + col[i]
        om = gain[i] * xi
        om = om * sin_now[at]
        om = dither[at] + om
        if om < -limit or om != om:  # numpy.clip: NaN stays NaN
            om = om if om != om else -limit
        elif om > limit:
            om = limit
        xis[i] = xi
        row[i] = row[i] + ncol
        state[i] = 2 if first else (3 if xv > prev[i] else 2)
        prev[i] = xv
        steps[i] = steps[i] + 1
        v[i] = speed[i]
        w[i] = om
