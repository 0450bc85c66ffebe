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
