"""Several robots in one room as a PettingZoo ``ParallelEnv``: ``parallel_env(n_robots=N, ...)``.

Agents ``robot_0`` .. ``robot_{N-1}``, each the robot of
:class:`sim.envs.phototaxis.PhototaxisEnv` with the same observation, action and
reward modes (:mod:`sim.envs.modes`), all in one room on one clock
(:mod:`sim.envs.multiworld`): bodies never overlap, a contact between two robots
is a bump for both, as a wall is, and pauses their next decision. One step is
one decision interval for every robot; the episode is truncated for all at the
duration. With ``end_at_arrival=True`` an agent that enters the capture zone
terminates and leaves :attr:`agents`; its robot stays in the room, stopped, an
obstacle to the others.

Sharing (``share=``), what each robot is told of the others, every decision:

================ ============================================================================
mode             what is sent and how it is observed
================ ============================================================================
``none``         nothing (the default): each agent observes what it alone would
``best-reading`` each robot sends the best reading it has had this episode; every robot
                 receives every message at once (no range, loss or latency here). A Box
                 observation gains the team's best reading / ``reading_scale`` as its last
                 entry; the ``thesis`` observation becomes Discrete(8): ``s + 4 b`` with
                 ``b = 1`` while the robot's reading is below the team's best by the
                 stay-explore rule (:func:`minitaxis.variants.near_best`, ``1 -
                 stay_fraction`` of it)
================ ============================================================================

The learners' own merges (``q-average``, ``q-best``) belong to controllers that
hold a Q-table (the swarm study), not to an environment whose agents learn by
themselves: asking for them is refused with that reason.

:meth:`SwarmEnv.state` (for centralised critics) holds, per robot in agent order,
``x``, ``y`` (m), ``cos``, ``sin`` of the heading, the reading / ``reading_scale``
and the phase. Per-agent info is the single environment's (``pose`` included:
never in the observation), and the last step adds each robot's ``outcome``.

Starts: ``options={"poses": [(x, y, heading_deg), ...]}``, else drawn: a room's
random starts for every robot (bodies apart), or its listed starts in a random
order, skipping one that another robot's body already covers (too few is an
error naming how many fit). ``world=`` takes a factory ``world(room, poses,
uniform)`` of another :class:`sim.envs.multiworld.MultiRobotWorld` (the default
:class:`sim.envs.multiworld.SharedWorld`).
"""

import functools
import math

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from minitaxis.errors import BadParameter
from minitaxis.setting import as_integer
from minitaxis.trace import heading_deg
from minitaxis.variants import near_best
from sim.engine import result_row
from sim.envs.config import OBS_BOUND, EnvConfig, Uniforms
from sim.envs.modes import RobotModes, in_zone
from sim.envs.multiworld import MultiRobotWorld, SharedWorld
from sim.envs.phototaxis import RENDER_MODES
from sim.rooms import MAX_COORD_M

__all__ = ["parallel_env", "SwarmEnv", "SHARES", "MAX_ROBOTS"]

SHARES = ("none", "best-reading")
MAX_ROBOTS = 64
_LEARNER_SHARES = ("q-average", "q-best")
_START_TRIES = 1000


def parallel_env(n_robots=2, room=None, scenario=None, settings=None, share="none", **kwargs):
    """The several-robot environment (:class:`SwarmEnv`); see the module docstring."""
    return SwarmEnv(n_robots, room, scenario, settings, share, **kwargs)


class SwarmEnv(ParallelEnv):
    """N robots seeking the target lamp of one room; see the module docstring."""

    metadata = {"name": "minitaxis_swarm_v0", "render_modes": list(RENDER_MODES),
                "render_fps": 8, "is_parallelizable": True}

    def __init__(self, n_robots=2, room=None, scenario=None, settings=None, share="none",
                 obs="thesis", action="thesis", reward="thesis", render_mode=None,
                 world=None, **options):
        n = as_integer(n_robots)
        if n is None or not 1 <= n <= MAX_ROBOTS:
            raise BadParameter("n_robots=%r is invalid: expected an integer 1 <= n <= %d"
                               % (n_robots, MAX_ROBOTS))
        if share in _LEARNER_SHARES:
            raise BadParameter("share=%r merges the learners' Q-tables: that is the swarm "
                               "study's (controllers that hold one), not an environment's, "
                               "whose agents learn themselves; expected one of %s"
                               % (share, ", ".join(SHARES)))
        if not isinstance(share, str) or share not in SHARES:
            raise BadParameter("share=%r is invalid: expected one of %s" % (share,
                                                                           ", ".join(SHARES)))
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise BadParameter("render_mode=%r is invalid: expected None or one of %s"
                               % (render_mode, ", ".join(RENDER_MODES)))
        if world is not None and not callable(world):
            raise BadParameter("world=%r is invalid: expected a factory world(room, poses, "
                               "uniform)" % (world,))
        self.config = EnvConfig(room, scenario, settings, obs, action, reward, **options)
        self.n_robots = n
        self.share = share
        self.render_mode = render_mode
        self._make_world = SharedWorld if world is None else world
        self.possible_agents = ["robot_%d" % i for i in range(n)]
        self.agents = []
        self._obs_space = self._observation_space()
        self._act_space = self.config.action_space()
        self.state_space = self._state_space()
        self.world = None
        self._np_random = None
        self._render_cache = {}

    # -- spaces: one object per agent, the same every call ------------------------------
    def _observation_space(self):
        base = self.config.observation_space()
        if self.share == "none":
            return base
        if isinstance(base, spaces.Discrete):
            return spaces.Discrete(8)
        low = np.append(base.low, -OBS_BOUND).astype(np.float32)
        high = np.append(base.high, OBS_BOUND).astype(np.float32)
        return spaces.Box(low, high, dtype=np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        self._check_agent(agent)
        return self._copy(self._obs_space)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        self._check_agent(agent)
        return self._copy(self._act_space)

    @staticmethod
    def _copy(space):
        import copy

        return copy.deepcopy(space)  # each agent its own (seeded on its own by the tests)

    def _check_agent(self, agent):
        if agent not in self.possible_agents:
            raise BadParameter("agent %r is not one of %s" % (agent, ", ".join(
                self.possible_agents)))

    def _state_space(self):
        arena = self.config.room.arena
        lo_x, lo_y, hi_x, hi_y = arena if arena is not None else \
            (-MAX_COORD_M, -MAX_COORD_M, MAX_COORD_M, MAX_COORD_M)
        low = np.tile(np.array([lo_x, lo_y, -1.0, -1.0, -OBS_BOUND, 0.0], dtype=np.float32),
                      self.n_robots)
        high = np.tile(np.array([hi_x, hi_y, 1.0, 1.0, OBS_BOUND, 1.0], dtype=np.float32),
                       self.n_robots)
        return spaces.Box(low, high, dtype=np.float32)

    # -- episode -----------------------------------------------------------------------
    def reset(self, seed=None, options=None):
        if seed is not None or self._np_random is None:
            self._np_random, _ = gymnasium.utils.seeding.np_random(seed)
        u = Uniforms(self._np_random)
        poses = self._poses(u, options)
        self._start = poses
        self.world = self._make_world(self.config.room, poses, u)
        missing = MultiRobotWorld.missing(self.world)
        if missing:
            raise BadParameter("world %r lacks %s: expected a MultiRobotWorld"
                               % (self.world, ", ".join(missing)))
        self.agents = list(self.possible_agents)
        self._robots = [RobotModes(self.config, u) for _ in range(self.n_robots)]
        self._pending = [False] * self.n_robots
        self._best = [None] * self.n_robots
        self._k = 0
        self._trails = [[p[:2]] for p in poses]
        obs, infos = {}, {}
        for i, agent in enumerate(self.possible_agents):
            reading = self.world.read(i)
            self._robots[i].start(reading)
            self._best[i] = reading
        for i, agent in enumerate(self.possible_agents):
            obs[agent] = self._observation(i, 0)
            infos[agent] = self._info(i, False, False)
        return obs, infos

    def step(self, actions):
        if self.world is None or not self.agents:
            raise gymnasium.error.ResetNeeded("step() before reset() or after the episode "
                                              "ended: call reset()")
        if not isinstance(actions, dict):
            raise BadParameter("actions=%r is invalid: expected a dict agent -> action"
                               % (actions,))
        for agent in actions:
            if agent not in self.agents:
                raise BadParameter("action for %r, which is not a live agent: expected %s"
                                   % (agent, ", ".join(self.agents)))
        cfg, world = self.config, self.world
        live = [int(a.split("_")[1]) for a in self.agents]
        paused = list(self._pending)
        for i in range(self.n_robots):
            agent = self.possible_agents[i]
            if i not in live or paused[i] or agent not in actions:
                world.stop(i)  # a paused, finished or silent robot stands still
                self._robots[i].pause()
            else:
                world.command(i, *self._robots[i].act(actions[agent]))
        self._k += 1
        k = self._k
        world.advance(cfg.times[k] if k < cfg.steps else cfg.duration_s)
        bump = [world.hazard(i) == "bump" for i in range(self.n_robots)]
        self._pending = bump
        improved, rewards = {}, {}
        for i in live:
            reading = world.read(i)
            x, y, _ = world.pose(i)
            improved[i], rewards[self.possible_agents[i]] = self._robots[i].consume(
                reading, in_zone(cfg.room, x, y))
            if reading > self._best[i]:
                self._best[i] = reading
            self._trails[i].append((x, y))
        obs, terms, truncs, infos = {}, {}, {}, {}
        over = k >= cfg.steps
        for i in live:
            agent = self.possible_agents[i]
            obs[agent] = self._observation(i, improved[i])
            terms[agent] = cfg.end_at_arrival and world.arrival(i) is not None
            truncs[agent] = over and not terms[agent]
            infos[agent] = self._info(i, bump[i], paused[i])
            if terms[agent] or truncs[agent]:
                infos[agent]["outcome"] = self.outcome(i)
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def _team_best(self):
        return max(self._best)

    def _observation(self, i, improved):
        robot = self._robots[i]
        base = robot.observation(improved)
        if self.share == "none":
            return base
        best = self._team_best()
        if self.config.obs == "thesis":
            margin = 1.0 - self.config.params.stay_fraction
            below = 0 if near_best(robot.reading, best, margin) else 1
            return np.int64(base + 4 * below)
        return np.append(base, np.float32(robot.scaled(best))).astype(np.float32)

    def _info(self, i, bump, paused):
        world = self.world
        x, y, h = world.pose(i)
        arrival = world.arrival(i)
        retention = None
        if arrival is not None:
            after = world.t - arrival
            retention = min(1.0, world.inside(i) / after) if after > 0.0 else 1.0
        info = {"t": world.t, "pose": np.array([x, y, h]), "reading": self._robots[i].reading,
                "phase": self._robots[i].phase, "bump": bump, "paused": paused,
                "reached": arrival is not None, "arrival_s": arrival, "retention": retention,
                "ended_at": self.config.room.ended_at(x, y)}
        if self.share == "best-reading":
            info["team_best"] = self._team_best()
        return info

    def outcome(self, i) -> dict:
        """Robot ``i``'s result row so far (:func:`sim.engine.result_row`)."""
        world = self.world
        x, y, h = world.pose(i)
        return result_row(self.config.room.name, None, None, self._start[i], world.measured(i),
                          self._k - world.bumps(i) + (1 if self._pending[i] else 0),
                          world.bumps(i), (x, y, heading_deg(h)))

    def state(self):
        """Every robot's ``x, y, cos h, sin h, reading / scale, phase`` (agent order)."""
        if self.world is None:
            raise gymnasium.error.ResetNeeded("state() before reset(): call reset()")
        out = []
        for i in range(self.n_robots):
            x, y, h = self.world.pose(i)
            robot = self._robots[i]
            out += [x, y, math.cos(h), math.sin(h), robot.scaled(robot.reading),
                    float(robot.phase)]
        return np.clip(np.array(out, dtype=np.float32), self.state_space.low,
                       self.state_space.high)

    # -- starts --------------------------------------------------------------------------
    def _poses(self, u, options):
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise BadParameter("options=%r is invalid: expected a dict (poses)" % (options,))
        for key in options:
            if key != "poses":  # PettingZoo's own API test passes an unknown one
                gymnasium.logger.warn("option %r is not one of poses: ignored" % (key,))
        if "poses" in options:
            poses = options["poses"]
            if not isinstance(poses, (list, tuple)) or len(poses) != self.n_robots:
                raise BadParameter("poses=%r is invalid: expected %d poses (x, y, heading_deg)"
                                   % (poses, self.n_robots))
            return [self.config._pose(p) for p in poses]
        room = self.config.room
        r2 = 2.0 * self._body_radius()
        taken = []

        def free(p):
            return all(math.hypot(p[0] - q[0], p[1] - q[1]) >= r2 for q in taken)

        if room.random_starts:
            for _ in range(self.n_robots):
                for _ in range(_START_TRIES):
                    p = room.starts.draw(u)
                    if free(p):
                        break
                else:
                    raise BadParameter("%d robots do not fit apart in %s's random starts"
                                       % (self.n_robots, room.name))
                taken.append(p)
            return taken
        order = sorted(range(len(room.starts)), key=lambda _: u())
        for i in order:
            p = tuple(float(v) for v in room.starts[i])
            if free(p):
                taken.append(p)
            if len(taken) == self.n_robots:
                return taken
        raise BadParameter("n_robots=%d is more than the %d of %s's listed starts that fit "
                           "apart: give options={'poses': [...]} or a room with random starts"
                           % (self.n_robots, len(taken), room.name))

    def _body_radius(self):
        from minitaxis.robot import BODY_RADIUS_M

        return BODY_RADIUS_M

    # -- rendering -----------------------------------------------------------------------
    def render(self):
        from sim.envs import render

        if self.world is None:
            raise gymnasium.error.ResetNeeded("render() before reset(): call reset()")
        robots = [self.world.pose(i) + (self._trails[i],) for i in range(self.n_robots)]
        status = "t %6.1f s  %d robots  reached %d" % (
            self.world.t, self.n_robots,
            sum(self.world.arrival(i) is not None for i in range(self.n_robots)))
        return render.frame(self.render_mode, self.config.room, robots,
                            render.view(self.config.room, self._start), status,
                            self._render_cache)

    def close(self):
        self.world = None
