"""Braitenberg vehicle 2b (:mod:`minitaxis.baselines.braitenberg`) as a batch form.

Two readings per robot and decision, ``(left, right)`` from the two-sensor
geometry :attr:`pair` (:class:`sim.stereo.StereoModel`, read by the engine);
per robot, as :class:`~minitaxis.baselines.braitenberg.Braitenberg2b`::

    diff  = (L - R) / (L + R) if L + R > 0 else 0
    m     = (L + R)/2;  m0 = the first m > 0 (held; 0 until then)
    s     = brake_share(brake, m, m0)    (1 when brake = 0)
    w     = s 2 speed gain diff / WHEEL_BASE_M,  clipped to the Create 3 limit
    v     = s speed;  state = 3 if m > previous mean else 2 (2 at first)

When no robot brakes (every ``brake`` is 0) the brake is not computed at all:
``s = 1`` leaves every product as 2b's.
"""

import numpy as np

from minitaxis.baselines.braitenberg import BRAKE_FLOOR
from minitaxis.robot import MAX_ANGULAR_RAD_S, WHEEL_BASE_M
from sim.batch_controllers import BatchController, DrivingForm, per_robot

__all__ = ["BatchBraitenberg"]


class BatchBraitenberg(DrivingForm, BatchController):
    """N Braitenberg 2b vehicles; see the module docstring."""

    may_overflow = True
    _STATE = ("prev", "state", "ref")
    _SETTINGS = ("speed", "k2", "brake")

    def __init__(self, jobs, prepared=None, slots=None):
        from sim.stereo import StereoModel

        super().__init__(jobs)
        own = self._prepared(jobs, prepared)
        self.pair = StereoModel()
        self.speed = per_robot([c.speed for c in own])
        self.k2 = per_robot([2.0 * c.speed * c.gain for c in own])  # the scalar's first products
        self.brake = per_robot([c.brake for c in own])
        self.brakes = not (isinstance(self.brake, float) and self.brake == 0.0)
        self._driving_state()
        self.ref = np.zeros(self.n)  # the brake's reference m0 (0: none yet)

    def _decide(self, reading, words, first):
        left, right = reading
        total = left + right
        with np.errstate(divide="ignore", invalid="ignore"):
            diff = np.where(total > 0.0, (left - right) / total, 0.0)
        w = self.k2 * diff
        w /= WHEEL_BASE_M
        mean = 0.5 * left
        mean += 0.5 * right
        if not self.brakes:
            np.clip(w, -MAX_ANGULAR_RAD_S, MAX_ANGULAR_RAD_S, out=w)
            return self._rose(mean, first), w
        self.ref = np.where((self.ref == 0.0) & (mean > 0.0), mean, self.ref)
        ref = self.ref
        on = (self.brake > 0.0) & (ref > 0.0) & (mean > ref)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            share = mean / ref
            share -= 1.0
            share *= self.brake
            share += 1.0
            share = 1.0 / share
        share = np.where(on, np.where(share > BRAKE_FLOOR, share, BRAKE_FLOOR), 1.0)
        w *= share
        np.clip(w, -MAX_ANGULAR_RAD_S, MAX_ANGULAR_RAD_S, out=w)
        v = self._rose(mean, first) * share
        return v, w

    has_loop = True

    @staticmethod
    def compile_loop():
        """Compile :func:`_loop` (numba; its cache keeps it)."""
        from sim.batch_kernel.jit import jit_loops

        jit_loops(globals(), ("_loop",))

    def decide_fast(self, reading, words, first, skipped=None):
        """:meth:`decide` on :func:`_loop` (the same operations; the state in place)."""
        left, right = reading
        speed, k2, brake = self._floats("speed", "k2", "brake")
        v, w = np.empty(self.n), np.empty(self.n)
        _loop(left, right, first, self._skipped(skipped), self.prev, self.state, self.steps,
              self.ref, speed, k2, brake, WHEEL_BASE_M, MAX_ANGULAR_RAD_S, BRAKE_FLOOR, v, w)
        return v, w


def _loop(left, right, first, skipped, prev, state, steps, ref, speed, k2, brake, base, limit,
          floor, v, w):
    """:meth:`BatchBraitenberg._decide` and ``_rose`` per robot, in their order."""
    for i in range(left.shape[0]):
        if skipped[i]:
            v[i] = speed[i]
            w[i] = 0.0
            continue
        total = left[i] + right[i]
        diff = (left[i] - right[i]) / total if total > 0.0 else 0.0
        om = k2[i] * diff
        om = om / base
        mean = 0.5 * left[i]
        mean = mean + 0.5 * right[i]
        if ref[i] == 0.0 and mean > 0.0:
            ref[i] = mean
        s = 1.0
        if brake[i] > 0.0:
            m0 = ref[i]
            if m0 > 0.0 and mean > m0:
                s = mean / m0
                s = s - 1.0
                s = s * brake[i]
                s = s + 1.0
                s = 1.0 / s
                s = s if s > floor else floor
            om = om * s
        if om < -limit or om != om:  # numpy.clip: NaN stays NaN
            om = om if om != om else -limit
        elif om > limit:
            om = limit
        state[i] = 2 if first else (3 if mean > prev[i] else 2)
        prev[i] = mean
        steps[i] = steps[i] + 1
        v[i] = speed[i] * s
        w[i] = om
