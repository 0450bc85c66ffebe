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
from minitaxis.trace import heading_deg
from sim.engine import result_row, run_measured, run_observer
from sim.envs.config import EnvConfig, Uniforms
from sim.envs.modes import RobotModes, in_zone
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
        u = Uniforms(self.np_random)
        self._start, self._start_index = cfg.start_pose(u, options)
        x, y, h = self._start
        self._metrics, self._observer = run_observer(room, x, y)
        world = self._world = World(x, y, math.radians(h), arena=room.arena,
                                    observer=self._observer)
        self._ports = SimPorts(world, room.sensor(world, u))
        self._robot = RobotModes(cfg, u)
        self._k = 0
        self._pending = False  # the robot met a wall: the next decision is paused
        self._done = False
        reading = self._ports.sensor.read()
        obs = self._robot.start(reading)
        self._trail = [(x, y)]
        self._bounds = None
        return obs, self._info(reading, False, False)

    def step(self, action):
        """One decision: apply ``action`` for one decision interval, then read the sensor.

        Returns ``(observation, reward, terminated, truncated, info)`` as Gymnasium's
        ``Env.step``: ``terminated`` when ``end_at_arrival`` and the robot reached the target
        zone, ``truncated`` when the episode's decisions are used up; a bump pauses the next
        step (the robot stops); ``info`` carries the reading and, at the end, ``outcome``.
        """
        if self._world is None or self._done:
            raise ResetNeeded("step() before reset() or after the episode ended: call reset()")
        cfg = self.config
        ports = self._ports
        robot = self._robot
        paused = self._pending
        if paused:
            ports.drive.stop()
            robot.pause()
        else:
            ports.drive.command(*robot.act(action))
        self._k += 1
        k = self._k
        world = self._world
        world.advance(cfg.times[k] if k < cfg.steps else cfg.duration_s)
        hazards = ports.hazards
        bump = hazards is not None and hazards.hazard() == "bump"
        self._pending = bump
        reading = ports.sensor.read()
        improved, reward = robot.consume(reading, in_zone(cfg.room, world.x, world.y))
        self._trail.append((world.x, world.y))
        truncated = k >= cfg.steps
        terminated = cfg.end_at_arrival and self._metrics.arrival is not None
        self._done = truncated or terminated
        info = self._info(reading, bump, paused)
        if self._done:
            info["outcome"] = self.outcome()
        return robot.observation(improved), reward, terminated, truncated and not terminated, \
            info

    def _info(self, reading, bump, paused):
        w = self._world
        m = self._metrics
        arrival = m.arrival
        retention = None
        if arrival is not None:
            after = m.t - arrival
            retention = min(1.0, m.inside / after) if after > 0.0 else 1.0
        return {"t": w.t, "pose": np.array([w.x, w.y, w.heading]), "reading": reading,
                "phase": self._robot.phase, "bump": bump, "paused": paused,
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
        return result_row(room.name, self._start_index, None, self._start, measured,
                          self._k - w.bumps + (1 if self._pending else 0), w.bumps,
                          (w.x, w.y, heading_deg(w.heading)))

    # -- rendering ---------------------------------------------------------------------
    def render(self):
        from sim.envs import render

        if self._world is None:
            raise ResetNeeded("render() before reset(): call reset()")
        w = self._world
        status = "t %6.1f s  reading %9.3f  phase %d  %s" % (
            w.t, self._robot.reading, self._robot.phase,
            "reached" if self._metrics.arrival is not None else "not reached")
        return render.frame(self.render_mode, self.config.room,
                            [(w.x, w.y, w.heading, self._trail)], self._view(), status,
                            self._render_cache)

    def _view(self):
        from sim.envs import render

        if self._bounds is None:
            self._bounds = render.view(self.config.room, [self._start])
        return self._bounds

    def close(self):
        self._world = None
