"""Several robots in one room as a PettingZoo ``ParallelEnv``: ``parallel_env(n_robots=N, ...)``.

Agents ``robot_0`` .. ``robot_{N-1}``, each the robot of
:class:`sim.envs.phototaxis.PhototaxisEnv` with the same observation, action and
reward modes (:mod:`sim.envs.modes`), all in one room on one clock, the swarm
simulator's (:class:`sim.swarm_world.SwarmWorld`): bodies never overlap, a contact
between two robots is a bump for both, as a wall is, and pauses their next decision. One step is
one decision interval for every robot; the episode is truncated for all at the
duration. With ``end_at_arrival=True`` an agent that enters the capture zone
terminates and leaves :attr:`agents`; its robot stays in the room, stopped, an
obstacle to the others.

Sharing (``share=``): the sharing modes of the swarm study, exactly
(:mod:`minitaxis.sharing`), over the same simulated network (:mod:`sim.comm`:
``network={"comm_range_m", "drop_rate", "latency_s"}``; ``team={"period_s",
"merge_every", "team_timeout_s"}``). After each step every robot that is due
sends its team message (its best reading this episode; in the merge modes the
Q-table its agent last handed over); each robot's view of its team holds the
newest message of each peer that reached it (sent at a step, it arrives at a
later one). What the agents see:

================ ============================================================================
mode             observation and info
================ ============================================================================
``none``         nothing (the default): each agent observes what it alone would
``best-reading`` ``team_best = max(own best, peers' best in its view)``. A Box observation
                 gains ``team_best / reading_scale`` as its last entry; the ``thesis``
                 observation becomes Discrete(8): ``s + 4 b`` with ``b = 1`` while the
                 robot's reading is below the team's best by the stay-explore rule
                 (:func:`minitaxis.variants.near_best`, ``1 - stay_fraction`` of it);
                 info ``team_best``
``q-average``,   the same observation and ``team_best``; an agent that learns a Q-table
``q-best``       hands it over with :meth:`SwarmEnv.share_q` (4 x 2, the learner's layout);
                 every ``merge_every`` steps its info holds ``team_q``, its last table
                 merged with its peers' by the mode's rule (AVE-Q or BEST-Q), for the
                 agent to load
================ ============================================================================

The last step's ``outcome`` adds the run's ``messages`` and ``bytes`` (its team's).
:meth:`SwarmEnv.state` (for centralised critics) holds, per robot in agent order,
``x``, ``y`` (m), ``cos``, ``sin`` of the heading, the reading / ``reading_scale``
and the phase. Per-agent info is the single environment's (``pose`` included:
never in the observation), and the last step adds each robot's ``outcome``.

Starts: ``options={"poses": [(x, y, heading_deg), ...]}``, else drawn: a room's
random starts for every robot (bodies apart), or its listed starts in a random
order, skipping one that another robot's body already covers (too few is an
error naming how many fit). ``world=`` takes a factory ``world(room, poses,
uniform)`` of another :class:`sim.swarm_world.MultiRobotWorld` (the default
:class:`sim.swarm_world.SwarmWorld`).
"""

import functools
import math

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from minitaxis import sharing
from minitaxis.errors import BadParameter
from minitaxis.setting import as_integer
from minitaxis.trace import heading_deg
from minitaxis.variants import near_best
from sim import comm
from sim.engine import result_row
from sim.envs.config import OBS_BOUND, EnvConfig, Uniforms
from sim.envs.modes import RobotModes, in_zone
from sim.envs.phototaxis import RENDER_MODES
from sim.rooms import MAX_COORD_M
from sim.swarm import MAX_ROBOTS, place
from sim.swarm_world import MultiRobotWorld, SwarmWorld

__all__ = ["parallel_env", "SwarmEnv", "SHARES"]

SHARES = sharing.MODES


def parallel_env(n_robots=2, room=None, scenario=None, settings=None, share="none", **kwargs):
    """The several-robot environment (:class:`SwarmEnv`); see the module docstring."""
    return SwarmEnv(n_robots, room, scenario, settings, share, **kwargs)


def _robot_index(agent):
    return int(agent.split("_")[1])


class SwarmEnv(ParallelEnv):
    """N robots seeking the target lamp of one room; see the module docstring."""

    metadata = {"name": "minitaxis_swarm_v0", "render_modes": list(RENDER_MODES),
                "render_fps": 8, "is_parallelizable": True}

    def __init__(self, n_robots=2, room=None, scenario=None, settings=None, share="none",
                 obs="thesis", action="thesis", reward="thesis", render_mode=None,
                 world=None, team=None, network=None, **options):
        n = as_integer(n_robots)
        if n is None or not 1 <= n <= MAX_ROBOTS:
            raise BadParameter("n_robots=%r is invalid: expected an integer 1 <= n <= %d"
                               % (n_robots, MAX_ROBOTS))
        self.mode = sharing.mode(share)
        self.team = sharing.settings(team)
        self.network_settings = comm.settings(network)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise BadParameter("render_mode=%r is invalid: expected None or one of %s"
                               % (render_mode, ", ".join(RENDER_MODES)))
        if world is not None and not callable(world):
            raise BadParameter("world=%r is invalid: expected a factory world(room, poses, "
                               "uniform)" % (world,))
        self.config = EnvConfig(room, scenario, settings, obs, action, reward, **options)
        self.n_robots = n
        self.share = self.mode.name
        self.render_mode = render_mode
        self._make_world = SwarmWorld if world is None else world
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
        self._start_team(u)
        obs, infos = {}, {}
        for i, agent in enumerate(self.possible_agents):
            reading = self.world.read(i)
            self._robots[i].start(reading)
            self._best[i] = reading
        for i, agent in enumerate(self.possible_agents):
            obs[agent] = self._observation(i, 0)
            infos[agent] = self._info(i, False, False)
        self._send(range(self.n_robots))
        return obs, infos

    # -- the team: the swarm study's sharing seam and network --------------------------
    def _start_team(self, uniform):
        n = self.n_robots
        self._views = [sharing.TeamView(a, self.team["team_timeout_s"], self.possible_agents)
                       for a in self.possible_agents]
        self._network = comm.Network(n, uniform, **self.network_settings)
        self._seq = [0] * n
        self._sent_at = [None] * n
        self._tables = [None] * n  # the Q-table each agent last handed over (share_q)

    def share_q(self, agent, q):
        """Hand over ``agent``'s Q-table (4 x 2 finite numbers, ``Q[s][a]``; the learner's
        layout), sent with its next messages in the merge modes (``q-average``,
        ``q-best``); a bad table is a ``BadParameter``."""
        self._check_agent(agent)
        rows = np.asarray(q, dtype=np.float64) if not isinstance(q, str) else None
        if rows is None or rows.shape != (4, 2):
            raise BadParameter("Q-table %r of %s is invalid: expected 4 x 2 numbers"
                               % (q, agent))
        flat = tuple(float(v) for v in rows.reshape(-1))
        problem = sharing.message_problem(sharing.TeamMessage(agent, 0, 0.0, flat, 0.0))
        if problem is not None:
            raise BadParameter("Q-table of %s: %s" % (agent, problem[1]))
        self._tables[_robot_index(agent)] = flat

    def _receive(self):
        t = self.world.t
        for j, msg, _ in self._network.deliver(t):
            self._views[j].receive(msg, t, checked=True)
        for view in self._views:
            view.expire(t)

    def _send(self, robots):
        if self.mode.name == sharing.NONE:
            return
        world, t = self.world, self.world.t
        period = self.team["period_s"]
        where = [world.pose(i)[:2] for i in range(self.n_robots)]
        for i in robots:
            if self._sent_at[i] is not None and t - self._sent_at[i] < period - 1e-9:
                continue
            q = self._tables[i] if self.mode.sends_q else None
            msg = sharing.TeamMessage(self.possible_agents[i], self._seq[i], self._best[i], q, t)
            self._network.send(i, msg, t, where)
            self._seq[i] += 1
            self._sent_at[i] = t

    def _merged(self, i):
        """The merge of robot ``i``'s last table with its peers', or None (no merge due)."""
        m = self.mode
        if m.merge is None or self._tables[i] is None or self._k % self.team["merge_every"]:
            return None
        tables = self._views[i].q_tables()
        if not tables:
            return None
        flat = m.merge(list(self._tables[i]), tables)
        return np.array(flat, dtype=np.float64).reshape(4, 2)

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
        contact = [world.hazard(i) for i in range(self.n_robots)]
        bump = [h is not None for h in contact]  # a wall ("bump") or a robot ("robot")
        self._pending = bump
        self._receive()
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
            infos[agent]["contact"] = contact[i]
            merged = self._merged(i)
            if merged is not None:
                infos[agent]["team_q"] = merged
            if terms[agent] or truncs[agent]:
                infos[agent]["outcome"] = self.outcome(i)
        self._send(live)
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def _team_best(self, i):
        return self._views[i].team_best(self._best[i])

    def _observation(self, i, improved):
        robot = self._robots[i]
        base = robot.observation(improved)
        if self.share == "none":
            return base
        best = self._team_best(i)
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
        if self.share != "none":
            info["team_best"] = self._team_best(i)
        return info

    def outcome(self, i) -> dict:
        """Robot ``i``'s result row so far (:func:`sim.engine.result_row`), with the team's
        ``messages`` and ``bytes`` so far."""
        world = self.world
        x, y, h = world.pose(i)
        row = result_row(self.config.room.name, None, None, self._start[i], world.measured(i),
                         self._k - world.bumps(i) + (1 if self._pending[i] else 0),
                         world.bumps(i), (x, y, heading_deg(h)))
        row["messages"] = self._network.counts["sent"]
        row["bytes"] = self._network.counts["bytes"]
        return row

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
        order = None if room.random_starts else sorted(range(len(room.starts)),
                                                       key=lambda _: u())
        return place(room, self.n_robots, u, order)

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
