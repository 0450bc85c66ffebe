"""``minitaxis/Phototaxis-v0``: one robot, one light sensor, one room, as a Gymnasium environment.

The robot is the simulator's own (:mod:`sim.world`: exact arcs, walls, the
Create 3's limits), in a room (:mod:`sim.rooms`), read through the room's sensor
model; the outcome is measured by :mod:`sim.metrics` exactly along the path, as
in ``minitaxis sim``. Nothing here is a second physics.

One step is one decision interval (``interval_s``, 1.5 s): the action's command
is held for the interval, then the sensor is read. An episode lasts
``duration_s`` (800 s, as the thesis's runs): ``max_episode_steps`` decisions, and
the last step is truncated. A robot that met a wall is stopped and its next
decision is paused, as the simulator's run loop does: the step after
``info["bump"]`` ignores its action (``info["paused"]``).

========== ================= =================================================================
argument   values            meaning
========== ================= =================================================================
``obs``    ``thesis``        Discrete(4): the learner's state ``s = 2 f + r`` (``f`` the phase
                             of the interval just run, ``r`` 1 when the reading beat the
                             previous one; 0 at reset)
           ``reading``       Box (1,): the reading / ``reading_scale``
           ``history``       Box (k+1,): the last ``history`` readings / ``reading_scale``,
                             oldest first (the first reading repeated at reset), and the phase
                             ``f``; with ``action="velocity"`` the last command
                             ``(v / 0.306, w / 1.9)`` instead of the phase (Box (k+2,))
``action`` ``thesis``        Discrete(2): the learner's actions: 0 lets the two-state Markov
                             switch pick the phase (``p_active_to_passive``,
                             ``p_passive_to_active``), 1 forces a switch; the motion primitive
                             of the phase (:class:`minitaxis.motion.Motion`) drives
           ``phase``         Discrete(2): 0 passive (turn in place), 1 active (drive on),
                             through the same motion primitives
           ``velocity``      Box [-1, 1]^2: ``(v / 0.306 m/s, w / 1.9 rad/s)``, the Create
                             3's limits; outside them clipped, as the robot does; the phase is
                             1 when ``v > 0``
``reward`` ``thesis``        the learner's shaped reward (``minitaxis.learner.shaped_reward``):
                             passive 0 if the reading improved else ``passive_penalty`` (-2);
                             active the halving memory
           ``sparse``        1 when the robot's centre ends the step in the capture zone (1 m),
                             else 0
           ``potential``     the change of the reading over the step / ``reading_scale``
========== ================= =================================================================

Other arguments: ``room``, ``scenario``, ``settings`` (the world:
:mod:`sim.envs.config`), ``history`` (k, 8), ``duration_s`` (800),
``interval_s`` (1.5), ``start`` (None: a start drawn each episode; an index),
``learner`` (:class:`~minitaxis.params.Params` settings: the switch, the
penalty, ``initial_phase``), ``motion`` (:class:`~minitaxis.motion.Motion`
settings), ``reading_scale`` (None: the room's brightest reading,
``room.field.max_reading``, or its saturation), ``end_at_arrival`` (False:
terminate when the robot first enters the capture zone), ``render_mode``
(``"rgb_array"`` or ``"ansi"``).

``reset(seed=..., options={"start": i} | {"pose": (x, y, heading_deg)})``.

Info, every step: ``t`` (s), ``pose`` (``[x, y, heading_rad]``: never in the
observation), ``reading`` (raw), ``phase``, ``bump``, ``paused``, and the
outcome, independent of the reward: ``reached`` (entered the capture zone yet),
``arrival_s`` (None before), ``retention`` (share of the time since arrival
spent in the zone; None before), ``ended_at`` (the zone the robot is in now:
``"target"``, ``"decoy"`` or None; at the last step where the run ended). The
last step adds ``outcome``: the run's result row, the very row ``minitaxis sim``
prints (:func:`sim.engine.result_row`).

Randomness: every number comes from ``self.np_random`` (seeded by
``reset(seed=...)``, ``super().reset`` first): the start, the switch (one
uniform a decision in ``thesis`` mode), the motion primitive (two) and the
sensor's noise, in that order.
"""

import math

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from minitaxis.errors import BadParameter
from minitaxis.learner import next_phase, shaped_reward
from minitaxis.motion import Motion
from minitaxis.params import as_integer
from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S
from minitaxis.trace import heading_deg
from sim.engine import result_row, run_measured, run_observer
from sim.envs.config import OBS_BOUND, EnvConfig, Uniforms
from sim.world import SimPorts, World

__all__ = ["PhototaxisEnv", "RENDER_MODES"]

RENDER_MODES = ("rgb_array", "ansi")


class PhototaxisEnv(gym.Env):
    """One robot seeking the target lamp of a room; see the module docstring."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 8}

    def __init__(self, room=None, scenario=None, settings=None, obs="thesis", action="thesis",
                 reward="thesis", render_mode=None, **options):
        self.config = EnvConfig(room, scenario, settings, obs, action, reward, **options)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise BadParameter("render_mode=%r is invalid: expected None or one of %s"
                               % (render_mode, ", ".join(RENDER_MODES)))
        self.render_mode = render_mode
        self.observation_space = self.config.observation_space()
        self.action_space = self.config.action_space()
        self._spec = None
        self._world = None
        self._done = False
        self._trail = []
        self._bounds = None
        self._render_cache = {}

    # max_episode_steps comes from the duration: gym.make's spec gets it
    @property
    def max_episode_steps(self) -> int:
        """Decisions in an episode (``duration_s`` / ``interval_s``, rounded up)."""
        return self.config.steps

    @property
    def spec(self):
        return self._spec

    @spec.setter
    def spec(self, spec):
        if spec is not None and spec.max_episode_steps is None:
            import dataclasses

            spec = dataclasses.replace(spec, max_episode_steps=self.config.steps)
        self._spec = spec

    # -- episode -----------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        cfg = self.config
        room = cfg.room
        u = self._uniform = Uniforms(self.np_random)
        x, y, h = self._start = cfg.start_pose(u, options)
        self._metrics, self._observer = run_observer(room, x, y)
        world = self._world = World(x, y, math.radians(h), arena=room.arena,
                                    observer=self._observer)
        self._ports = SimPorts(world, room.sensor(world, u))
        self._motion = Motion(u, **cfg.motion_settings)
        self._phase = cfg.params.initial_phase
        self._memory = 0.0
        self._k = 0
        self._pending = False  # the robot met a wall: the next decision is paused
        self._done = False
        self._command = (0.0, 0.0)
        reading = self._ports.sensor.read()
        self._reading = reading
        self._history = [self._scaled(reading)] * cfg.history
        self._trail = [(x, y)]
        self._bounds = None
        return self._observation(0), self._info(reading, False, False)

    def step(self, action):
        if self._world is None or self._done:
            raise ResetNeeded("step() before reset() or after the episode ended: call reset()")
        cfg = self.config
        ports = self._ports
        paused = self._pending
        if paused:
            ports.drive.stop()
            self._command = (0.0, 0.0)
        else:
            v, w = self._act(action)
            ports.drive.command(v, w)
            self._command = (ports.world.v, ports.world.w)
        self._k += 1
        k = self._k
        world = self._world
        world.advance(cfg.times[k] if k < cfg.steps else cfg.duration_s)
        hazards = ports.hazards
        bump = hazards is not None and hazards.hazard() == "bump"
        self._pending = bump
        reading = ports.sensor.read()
        improved = 1 if reading > self._reading else 0
        reward = self._reward(reading, improved)
        self._reading = reading
        hist = self._history
        del hist[0]
        hist.append(self._scaled(reading))
        self._trail.append((world.x, world.y))
        truncated = k >= cfg.steps
        terminated = cfg.end_at_arrival and self._metrics.arrival is not None
        self._done = truncated or terminated
        info = self._info(reading, bump, paused)
        if self._done:
            info["outcome"] = self.outcome()
        return self._observation(improved), reward, terminated, truncated and not terminated, info

    def _act(self, action):
        """The command ``(v, w)`` of ``action``; sets the phase."""
        mode = self.config.action
        if mode == "velocity":
            a = np.asarray(action, dtype=np.float64)
            if a.shape != (2,) or not np.isfinite(a).all():
                raise BadParameter("action=%r is invalid: expected 2 finite numbers (v, w) in "
                                   "[-1, 1]" % (action,))
            a = np.clip(a, -1.0, 1.0)
            v, w = float(a[0]) * MAX_LINEAR_M_S, float(a[1]) * MAX_ANGULAR_RAD_S
            self._phase = 1 if v > 0.0 else 0
            return v, w
        a = as_integer(action)
        if a is None and isinstance(action, np.ndarray) and action.shape == ():
            a = as_integer(action.item())
        if a not in (0, 1):
            raise BadParameter("action=%r is invalid: expected 0 or 1" % (action,))
        if mode == "thesis":
            p = self.config.params
            self._phase = next_phase(self._phase, a, self._uniform(), p.p_active_to_passive,
                                     p.p_passive_to_active)
        else:
            self._phase = a
        motion = self._motion
        motion.command(self._phase)
        return motion.linear, motion.angular

    def _reward(self, reading, improved):
        cfg = self.config
        if cfg.reward == "thesis":
            r = shaped_reward(self._phase, improved, self._memory, cfg.params.passive_penalty)
            self._memory = r
            return float(r)
        if cfg.reward == "potential":
            return (reading - self._reading) / cfg.reading_scale
        room = cfg.room
        d = math.hypot(self._world.x - room.peak[0], self._world.y - room.peak[1])
        return 1.0 if d <= room.capture_radius else 0.0

    def _scaled(self, reading):
        s = reading / self.config.reading_scale
        return OBS_BOUND if s > OBS_BOUND else -OBS_BOUND if s < -OBS_BOUND else s

    def _observation(self, improved):
        cfg = self.config
        if cfg.obs == "thesis":
            return np.int64(2 * self._phase + improved)
        if cfg.obs == "reading":
            return np.array(self._history[-1:], dtype=np.float32)
        if cfg.action == "velocity":
            v, w = self._command
            tail = [v / MAX_LINEAR_M_S, w / MAX_ANGULAR_RAD_S]
        else:
            tail = [float(self._phase)]
        return np.array(self._history + tail, dtype=np.float32)

    def _info(self, reading, bump, paused):
        w = self._world
        m = self._metrics
        arrival = m.arrival
        retention = None
        if arrival is not None:
            after = m.t - arrival
            retention = min(1.0, m.inside / after) if after > 0.0 else 1.0
        return {"t": w.t, "pose": np.array([w.x, w.y, w.heading]), "reading": reading,
                "phase": self._phase, "bump": bump, "paused": paused,
                "reached": arrival is not None, "arrival_s": arrival, "retention": retention,
                "ended_at": self.config.room.ended_at(w.x, w.y)}

    def outcome(self) -> dict:
        """The episode's result row so far (:func:`sim.engine.result_row`: the row of
        ``minitaxis sim``); ``decisions`` counts the steps that were not paused."""
        w = self._world
        if w is None:
            raise ResetNeeded("outcome() before reset(): call reset()")
        room = self.config.room
        measured = run_measured(room, self._metrics, self._observer, w)
        return result_row(room.name, self.config.start, None, self._start, measured,
                          self._k - w.bumps + (1 if self._pending else 0), w.bumps,
                          (w.x, w.y, heading_deg(w.heading)))

    # -- rendering ---------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: make the environment with "
                            "render_mode='rgb_array' or 'ansi'")
            return None
        from sim.envs import render

        if self._world is None:
            raise ResetNeeded("render() before reset(): call reset()")
        w = self._world
        robots = [(w.x, w.y, w.heading, self._trail)]
        status = "t %6.1f s  reading %9.3f  phase %d  %s" % (
            w.t, self._reading, self._phase,
            "reached" if self._metrics.arrival is not None else "not reached")
        if self.render_mode == "ansi":
            return render.ansi(self.config.room, robots, self._view(), status)
        return render.rgb(self.config.room, robots, self._view(), self._render_cache)

    def _view(self):
        from sim.envs import render

        if self._bounds is None:
            self._bounds = render.view(self.config.room, [self._start])
        return self._bounds

    def close(self):
        self._world = None
