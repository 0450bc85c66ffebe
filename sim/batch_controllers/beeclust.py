"""BEECLUST (:mod:`minitaxis.baselines.beeclust`) as a batch form: N robots waiting at meetings.

Per robot and decision, as :class:`~minitaxis.baselines.beeclust.Beeclust`
(the same operations in the same order): a pending meeting starts a wait of
``wait_max * x^2 / (x^2 + theta)``, a pending wall while running or an
ended wait starts a turn, then the mode's command. A turn's two uniforms are
the slot's ``u_rate`` (the angle: ``turn_min + (180 - turn_min) u``) and
``u_sign`` (the direction: ``+`` when ``u_sign < 0.5``); a decision starts at
most one turn, so one slot's words are enough.

The engine tells the form what stopped a robot before the decision it skips
(:meth:`BatchBeeclust.notice_hazards`: another robot, or a wall), as the
scalar loop calls ``notice_hazard``.
"""

import math

import numpy as np

from minitaxis.baselines import beeclust as _scalar
from sim.batch_controllers import BatchController, per_robot

__all__ = ["BatchBeeclust"]

_NOTHING, _WALL, _ROBOT = 0, 1, 2  # the scalar controller's pending hazard


class BatchBeeclust(BatchController):
    """N BEECLUST controllers; see the module docstring."""

    uses_words = True
    within_limits = True  # speed and turn rate are validated within the limits
    _STATE = ("mode", "wait_s", "turn_rad", "turn_sign", "met", "last_wait_s", "phase",
              "state")
    _SETTINGS = ("speed", "turn_rate", "turn_min", "wait_max", "theta", "interval")

    def __init__(self, jobs, prepared=None, slots=None):
        BatchController.__init__(self, jobs)
        own = self._prepared(jobs, prepared)
        for name in self._SETTINGS:
            setattr(self, name, per_robot([getattr(c, name) for c in own]))
        n = self.n
        self.mode = np.full(n, _scalar.RUN, dtype=np.int8)
        self.wait_s = np.zeros(n)
        self.turn_rad = np.zeros(n)
        self.turn_sign = np.ones(n)
        self.met = np.zeros(n, dtype=np.int8)
        self.last_wait_s = np.zeros(n)
        self.phase = np.ones(n, dtype=np.int8)
        self.state = np.zeros(n, dtype=np.int8)
        self.action = np.zeros(n, dtype=np.int8)
        self.reward = np.zeros(n)

    def notice_hazards(self, robot=None, wall=None):
        """Robots ``robot`` (bool mask) met another robot, robots ``wall`` a wall, since their
        last decision (:meth:`Beeclust.notice_hazard`: a meeting overrides a wall)."""
        if wall is not None:
            self.met = np.where(wall & (self.met == _NOTHING), np.int8(_WALL), self.met)
        if robot is not None:
            self.met = np.where(robot, np.int8(_ROBOT), self.met)

    def _decide(self, x, words, first):
        x = np.asarray(x, dtype=np.float64)
        met, self.met = self.met, np.zeros(self.n, dtype=np.int8)
        mode = self.mode.copy()
        meeting = met == _ROBOT
        x2 = x * x
        wait = self.wait_max * x2 / (x2 + self.theta)
        wait_s = np.where(meeting, wait, self.wait_s)
        self.last_wait_s = np.where(meeting, wait, self.last_wait_s)
        mode[meeting] = _scalar.WAIT
        start = ((met == _WALL) & (mode == _scalar.RUN)) | \
            ((mode == _scalar.WAIT) & (wait_s <= 1e-12))
        if start.any():  # _start_turn: the angle from u_rate, the direction from u_sign
            low = np.radians(self.turn_min)
            angle = low + (math.pi - low) * words.u_rate()
            self.turn_rad = np.where(start, angle, self.turn_rad)
            self.turn_sign = np.where(start, np.where(words.sign_coin(), 1.0, -1.0),
                                      self.turn_sign)
            mode[start] = _scalar.TURN
        dt = self.interval
        waiting = mode == _scalar.WAIT
        turning = mode == _scalar.TURN
        left = wait_s - dt
        self.wait_s = np.where(waiting, np.where(left > 0.0, left, 0.0), wait_s)
        step = self.turn_rate * dt
        last = self.turn_rad <= step + 1e-12
        rate = np.where(last, self.turn_rad / dt, self.turn_rate)
        self.turn_rad = np.where(turning, np.where(last, 0.0, self.turn_rad - step),
                                 self.turn_rad)
        v = np.where(mode == _scalar.RUN, self.speed, 0.0)
        w = np.where(turning, self.turn_sign * rate, 0.0)
        ended = turning & (self.turn_rad == 0.0)
        self.state = np.where(ended, np.int8(_scalar.TURN), mode).astype(np.int8)
        mode[ended] = _scalar.RUN  # the turn ends with this interval; the next decision runs
        self.phase = np.where(ended, False, mode == _scalar.RUN).view(np.int8)
        self.mode = mode
        self.steps += 1
        return v, w

    def shrink(self, m):
        super().shrink(m)
        self.action = self.action[:m]
        self.reward = self.reward[:m]

    def record(self):
        return {"wait_s": self.wait_s, "last_wait_s": self.last_wait_s}
