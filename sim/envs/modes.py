"""One robot's side of the modes (:mod:`sim.envs.phototaxis` has their tables): what an
action commands, what the robot observes and what it is rewarded.

:class:`RobotModes` keeps the little state the modes need (the phase, the reward
memory, the last readings, the last command) and is shared by the single
environment and the several-robot one (:mod:`sim.envs.swarm`), so both mean the
same by every mode. The thesis's parts are the learner's own functions
(:func:`minitaxis.learner.next_phase`, :func:`minitaxis.learner.shaped_reward`)
and motion primitives (:class:`minitaxis.motion.Motion`).
"""

import math

import numpy as np

from minitaxis.errors import BadParameter
from minitaxis.learner import next_phase, shaped_reward
from minitaxis.motion import Motion
from minitaxis.setting import as_integer
from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S
from sim.envs.config import OBS_BOUND

__all__ = ["RobotModes", "discrete_action", "velocity_action"]


def discrete_action(action) -> int:
    """``action`` as 0 or 1 (an int, a numpy integer or a 0-d integer array), else
    :class:`~minitaxis.errors.BadParameter`."""
    a = as_integer(action)
    if a is None and isinstance(action, np.ndarray) and action.shape == ():
        a = as_integer(action.item())
    if a not in (0, 1):
        raise BadParameter("action=%r is invalid: expected 0 or 1" % (action,))
    return a


def velocity_action(action) -> tuple:
    """``action`` (two numbers in [-1, 1], clipped) as ``(v m/s, w rad/s)``."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (2,) or not np.isfinite(a).all():
        raise BadParameter("action=%r is invalid: expected 2 finite numbers (v, w) in [-1, 1]"
                           % (action,))
    a = np.clip(a, -1.0, 1.0)
    return float(a[0]) * MAX_LINEAR_M_S, float(a[1]) * MAX_ANGULAR_RAD_S


class RobotModes:
    """One robot's modes over an episode: ``RobotModes(config, uniform)`` (an
    :class:`~sim.envs.config.EnvConfig` and the episode's uniform source); :meth:`start`
    with the first reading, then per decision :meth:`act` (or :meth:`pause`) and
    :meth:`consume`."""

    __slots__ = ("config", "uniform", "motion", "phase", "memory", "reading", "history",
                 "command")

    def __init__(self, config, uniform):
        self.config = config
        self.uniform = uniform
        self.motion = Motion(uniform, **config.motion_settings)
        self.phase = config.params.initial_phase
        self.memory = 0.0
        self.reading = None
        self.history = []
        self.command = (0.0, 0.0)

    def scaled(self, reading) -> float:
        s = reading / self.config.reading_scale
        return OBS_BOUND if s > OBS_BOUND else -OBS_BOUND if s < -OBS_BOUND else s

    def start(self, reading):
        """The episode's first reading (no decision before it); returns the observation."""
        self.reading = reading
        self.history = [self.scaled(reading)] * self.config.history
        return self.observation(0)

    def act(self, action) -> tuple:
        """The command ``(v, w)`` of ``action`` (validated); sets the phase."""
        mode = self.config.action
        if mode == "velocity":
            v, w = velocity_action(action)
            self.phase = 1 if v > 0.0 else 0
        else:
            a = discrete_action(action)
            if mode == "thesis":
                p = self.config.params
                self.phase = next_phase(self.phase, a, self.uniform(), p.p_active_to_passive,
                                        p.p_passive_to_active)
            else:
                self.phase = a
            motion = self.motion
            motion.command(self.phase)
            v, w = motion.linear, motion.angular
        self.command = (max(-MAX_LINEAR_M_S, min(MAX_LINEAR_M_S, v)),
                        max(-MAX_ANGULAR_RAD_S, min(MAX_ANGULAR_RAD_S, w)))
        return v, w

    def pause(self):
        """A paused decision (the robot met a wall or another robot): it stands still and
        keeps its phase."""
        self.command = (0.0, 0.0)

    def consume(self, reading, in_zone) -> tuple:
        """The reading at the end of the interval: ``(improved, reward)``; ``in_zone``:
        whether the robot's centre is in the capture zone now (the sparse reward)."""
        cfg = self.config
        improved = 1 if reading > self.reading else 0
        if cfg.reward == "thesis":
            reward = self.memory = shaped_reward(self.phase, improved, self.memory,
                                                 cfg.params.passive_penalty)
        elif cfg.reward == "potential":
            reward = (reading - self.reading) / cfg.reading_scale
        else:
            reward = 1.0 if in_zone else 0.0
        self.reading = reading
        hist = self.history
        del hist[0]
        hist.append(self.scaled(reading))
        return improved, float(reward)

    def observation(self, improved):
        """The observation after a reading whose comparison gave ``improved``."""
        cfg = self.config
        if cfg.obs == "thesis":
            return np.int64(2 * self.phase + improved)
        if cfg.obs == "reading":
            return np.array(self.history[-1:], dtype=np.float32)
        if cfg.action == "velocity":
            v, w = self.command
            tail = [v / MAX_LINEAR_M_S, w / MAX_ANGULAR_RAD_S]
        else:
            tail = [float(self.phase)]
        return np.array(self.history + tail, dtype=np.float32)


def in_zone(room, x, y) -> bool:
    """Whether ``(x, y)`` is in ``room``'s capture zone."""
    return math.hypot(x - room.peak[0], y - room.peak[1]) <= room.capture_radius
