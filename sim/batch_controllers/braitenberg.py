"""Braitenberg vehicle 2b (:mod:`minitaxis.baselines.braitenberg`) as a batch form.

Two readings per robot and decision, ``(left, right)`` from the two-sensor
geometry :attr:`pair` (:class:`sim.stereo.StereoModel`, read by the engine);
per robot, as :class:`~minitaxis.baselines.braitenberg.Braitenberg2b`::

    diff  = (L - R) / (L + R) if L + R > 0 else 0
    w     = 2 speed gain diff / WHEEL_BASE_M,  clipped to the Create 3 limit
    v     = speed;  state = 3 if (L + R)/2 > previous mean else 2 (2 at first)
"""

import numpy as np

from minitaxis.robot import MAX_ANGULAR_RAD_S, WHEEL_BASE_M
from sim.batch_controllers import BatchController, DrivingForm, per_robot

__all__ = ["BatchBraitenberg"]


class BatchBraitenberg(DrivingForm, BatchController):
    """N Braitenberg 2b vehicles; see the module docstring."""

    may_overflow = True
    _STATE = ("prev", "state")
    _SETTINGS = ("speed", "k2")

    def __init__(self, jobs, prepared=None, slots=None):
        from sim.stereo import StereoModel

        super().__init__(jobs)
        own = self._prepared(jobs, prepared)
        self.pair = StereoModel()
        self.speed = per_robot([c.speed for c in own])
        self.k2 = per_robot([2.0 * c.speed * c.gain for c in own])  # the scalar's first products
        self._driving_state()

    def _decide(self, reading, words, first):
        left, right = reading
        total = left + right
        with np.errstate(divide="ignore", invalid="ignore"):
            diff = np.where(total > 0.0, (left - right) / total, 0.0)
        w = self.k2 * diff
        w /= WHEEL_BASE_M
        np.clip(w, -MAX_ANGULAR_RAD_S, MAX_ANGULAR_RAD_S, out=w)
        mean = 0.5 * left
        mean += 0.5 * right
        return self._rose(mean, first), w

    has_loop = True

    @staticmethod
    def compile_loop():
        """Compile :func:`_loop` (numba; its cache keeps it)."""
        from sim.batch_kernel.jit import jit_loops

        jit_loops(globals(), ("_loop",))

    def decide_fast(self, reading, words, first, skipped=None):
        """:meth:`decide` on :func:`_loop` (the same operations; the state in place)."""
        left, right = reading
        speed, k2 = self._floats("speed", "k2")
        v, w = np.empty(self.n), np.empty(self.n)
        _loop(left, right, first, self._skipped(skipped), self.prev, self.state, self.steps,
              speed, k2, WHEEL_BASE_M, MAX_ANGULAR_RAD_S, v, w)
        return v, w


def _loop(left, right, first, skipped, prev, state, steps, speed, k2, base, limit, v, w):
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
        if om < -limit or om != om:  # numpy.clip: NaN stays NaN
            om = om if om != om else -limit
        elif om > limit:
            om = limit
        mean = 0.5 * left[i]
        mean = mean + 0.5 * right[i]
        state[i] = 2 if first else (3 if mean > prev[i] else 2)
        prev[i] = mean
        steps[i] = steps[i] + 1
        v[i] = speed[i]
        w[i] = om
