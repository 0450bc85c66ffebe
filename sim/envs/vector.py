"""``PhototaxisVectorEnv``: N robots of :class:`sim.envs.phototaxis.PhototaxisEnv` at once, on
the batch engine's world (numpy).

The robots live in one :class:`sim.batch_world.BatchWorld` (exact arcs, walls, the
Create 3's limits), read through the room's :class:`sim.batch_world.BatchSensor`
and measured by :class:`sim.batch_metrics.BatchMetrics` (and the decoys' zones,
:mod:`sim.batch_zones`): the batch engine's own parts, no second physics. Each
robot is an independent episode of the scalar environment with the same
arguments, modes, spaces and info keys, in distribution (the random numbers are
drawn differently: all of them from the vector environment's one ``np_random``).

Autoreset (``autoreset_mode``, Gymnasium 1.x): ``NEXT_STEP`` (the default) resets
an ended robot at the next ``step``, whose action for it is ignored and whose
reward is 0; ``SAME_STEP`` resets it within the step, the ended episode's
observation and info in ``info["final_obs"]`` and ``info["final_info"]``;
``DISABLED`` leaves it to ``reset(options={"reset_mask": mask})``.

Every robot steps on one clock: one step is one decision interval for all. A
robot's episode time is the time since its own reset; a last interval shorter
than the others' (``duration_s`` not a multiple of ``interval_s``) is cut for it
and it stands still for the rest of the step.

Info: the scalar environment's keys as arrays (``pose`` ``(N, 3)``; ``arrival_s``
and ``retention`` NaN where the scalar environment says None; ``ended_at`` an
object array), each with its ``_key`` mask; ``outcome`` (the result rows, an
object array) where an episode ended. ``render()`` draws every robot in one
picture of the room.
"""

import math

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from minitaxis.errors import BadParameter
from minitaxis.motion import Motion
from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S
from sim.batch_controllers.motion import BatchMotion
from sim.batch_metrics import BatchMetrics
from sim.batch_world import BatchWorld
from sim.batch_zones import BatchDecoys
from sim.engine import result_row
from sim.envs.config import OBS_BOUND, EnvConfig, Uniforms
from sim.envs.modes import discrete_action
from sim.envs.phototaxis import RENDER_MODES
from sim.zones import DECOY, TARGET

__all__ = ["PhototaxisVectorEnv", "MAX_ENVS", "markov_switch", "thesis_reward"]

MAX_ENVS = 100000


def markov_switch(phase, action, u_switch, p_active_to_passive, p_passive_to_active):
    """:func:`minitaxis.learner.next_phase` over arrays (bool phases and actions)."""
    p = np.where(phase, p_active_to_passive, p_passive_to_active)
    return phase ^ (action | (u_switch < p))


def thesis_reward(phase, improved, memory, passive_penalty):
    """:func:`minitaxis.learner.shaped_reward` over arrays (``m / 2`` as ``m * 0.5``, the same
    double)."""
    return np.where(phase, memory * 0.5, np.where(improved, 0.0, passive_penalty))


class PhototaxisVectorEnv(VectorEnv):
    """``num_envs`` robots; the other arguments are :class:`PhototaxisEnv`'s (see the module
    docstring)."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 8,
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs=1, room=None, scenario=None, settings=None, obs="thesis",
                 action="thesis", reward="thesis", render_mode=None,
                 autoreset_mode=AutoresetMode.NEXT_STEP, **options):
        n = num_envs
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_ENVS:
            raise BadParameter("num_envs=%r is invalid: expected an integer 1 <= n <= %d"
                               % (num_envs, MAX_ENVS))
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise BadParameter("autoreset_mode=%r is invalid: expected one of %s" % (
                autoreset_mode, ", ".join(m.name for m in AutoresetMode)))
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise BadParameter("render_mode=%r is invalid: expected None or one of %s"
                               % (render_mode, ", ".join(RENDER_MODES)))
        self.config = cfg = EnvConfig(room, scenario, settings, obs, action, reward, **options)
        self.num_envs = int(n)
        self.autoreset_mode = mode
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.render_mode = render_mode
        self.single_observation_space = cfg.observation_space()
        self.single_action_space = cfg.action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.max_episode_steps = cfg.steps
        self._motion = BatchMotion([Motion(None, **cfg.motion_settings)])
        room = cfg.room
        self._world = None
        self._metrics = None
        self._decoys = None
        self._sensor = room.batch_sensor()
        self._render_cache = {}

    # -- resets ------------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None and self._world is not None:
            self._uniform = Uniforms(self.np_random)  # the new generator's
        options = {} if options is None else dict(options)
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != bool or mask.shape != (self.num_envs,):
                raise BadParameter("reset_mask=%r is invalid: expected %d bools"
                                   % (options.get("reset_mask"), self.num_envs))
        if self._world is None or mask is None:
            self._build(options)
            idx = np.arange(self.num_envs)
        else:
            idx = np.flatnonzero(mask)
            self._restart(idx, options)
        self._ended[idx] = False
        return self._observation(), self._info(idx, np.zeros(self.num_envs, dtype=bool),
                                               np.zeros(self.num_envs, dtype=bool))

    def _draw(self, count, options):
        u = self._uniform
        poses, index = [], []
        for _ in range(count):
            p, i = self.config.start_pose(u, options)
            poses.append(p)
            index.append(i)
        return np.array(poses, dtype=np.float64).reshape(count, 3), index

    def _build(self, options):
        """A new world of every robot (the first reset, or a reset of all)."""
        cfg, n = self.config, self.num_envs
        room = cfg.room
        self._uniform = Uniforms(self.np_random)
        poses, index = self._draw(n, options)
        dt_max = max(cfg.interval_s, cfg.duration_s - cfg.times[-1])
        self._world = BatchWorld(poses[:, 0], poses[:, 1], np.radians(poses[:, 2]), dt_max,
                                 arena=room.arena)
        w = self._world
        self._metrics = BatchMetrics(room.peak, w.x, w.y, room.capture_radius,
                                     room.crossing_radius)
        self._metrics.may_turn_pi = MAX_ANGULAR_RAD_S * dt_max >= math.pi
        self._decoys = BatchDecoys(self._metrics, room.decoys, w.x, w.y, room.capture_radius) \
            if room.decoys else None
        self._clock = 0.0  # the shared clock, s
        self._t0 = np.zeros(n)  # each robot's episode start on it
        self._k = np.zeros(n, dtype=np.int64)  # decisions of the episode so far
        self._paused_n = np.zeros(n, dtype=np.int64)
        self._pending = np.zeros(n, dtype=bool)
        self._ended = np.zeros(n, dtype=bool)
        self._phase = np.full(n, bool(cfg.params.initial_phase))
        self._memory = np.zeros(n)
        self._command = np.zeros((n, 2))
        self._start = poses
        self._start_index = index
        self._trails = [[tuple(p[:2])] for p in poses] if self.render_mode else None
        reading = self._read()
        self._reading = reading
        self._hist = np.repeat(self._scaled(reading)[:, None], cfg.history, axis=1)
        self._improved = np.zeros(n, dtype=bool)
        self._end_clock = self._inside_end = None
        self._bump_seen = np.zeros(n, dtype=bool)

    def _restart(self, idx, options):
        """New episodes for robots ``idx`` in the running world."""
        if not len(idx):
            return
        cfg = self.config
        poses, index = self._draw(len(idx), options)
        x, y = poses[:, 0], poses[:, 1]
        self._world.place(idx, x, y, np.radians(poses[:, 2]))
        self._metrics.restart(idx, x, y, self._clock)
        if self._decoys is not None:
            self._decoys.restart(idx, x, y, self._clock)
        self._t0[idx] = self._clock
        self._k[idx] = 0
        self._paused_n[idx] = 0
        self._pending[idx] = False
        self._phase[idx] = bool(cfg.params.initial_phase)
        self._memory[idx] = 0.0
        self._command[idx] = 0.0
        self._start[idx] = poses
        for j, i in enumerate(idx.tolist()):
            self._start_index[i] = index[j]
            if self._trails is not None:
                self._trails[i] = [tuple(poses[j, :2])]
        reading = self._read()[idx]
        self._reading[idx] = reading
        self._hist[idx] = self._scaled(reading)[:, None]
        self._improved[idx] = False

    # -- one step --------------------------------------------------------------------------
    def step(self, actions):
        if self._world is None:
            raise ResetNeeded("step() before reset(): call reset()")
        n = self.num_envs
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._ended.any():
            raise ResetNeeded("robots %s ended their episodes: reset(options={'reset_mask': "
                              "...}) them first" % np.flatnonzero(self._ended)[:8].tolist())
        fresh = self._ended.copy() if mode == AutoresetMode.NEXT_STEP else \
            np.zeros(n, dtype=bool)
        # the usual step has no robot starting anew: every mask below is then the plain
        # value (N = 256 costs the number of numpy calls, not their length)
        any_fresh = bool(np.count_nonzero(fresh))
        acting = ~fresh  # an ended robot stands still this step and starts anew at its end
        paused = self._pending & acting if any_fresh else self._pending.copy()
        any_paused = bool(np.count_nonzero(paused))
        deciding = acting & ~paused if any_paused or any_fresh else acting
        v, w = self._commands(actions, deciding)
        world = self._world
        if any_paused or any_fresh:
            v, w = np.where(deciding, v, 0.0), np.where(deciding, w, 0.0)
        world.command(v, w)
        if any_fresh:
            self._command[:, 0] = np.where(acting, world.v, self._command[:, 0])
            self._command[:, 1] = np.where(acting, world.w, self._command[:, 1])
        else:
            self._command[:, 0] = world.v
            self._command[:, 1] = world.w
        reward, terminated, truncated = self._advance(acting, paused, any_fresh)
        if any_fresh:
            self._restart(fresh.nonzero()[0], None)
        obs = self._observation()
        info = self._info(None, self._bump_seen, paused)
        done = terminated | truncated
        any_done = bool(np.count_nonzero(done))
        if any_done:
            info["outcome"], info["_outcome"] = self._rows(done, info), done.copy()
        if mode == AutoresetMode.SAME_STEP and any_done:
            idx = np.flatnonzero(done)
            fo = np.empty(n, dtype=object)
            for i in idx.tolist():
                fo[i] = obs[i]
            self._restart(idx, None)
            final_info = info
            obs = self._observation()
            info = self._info(None, self._bump_seen & ~done, paused & ~done)
            info["final_obs"], info["_final_obs"] = fo, done.copy()
            info["final_info"], info["_final_info"] = final_info, done.copy()
            done = np.zeros(n, dtype=bool)
        self._ended = done
        if any_fresh:
            reward = np.where(fresh, 0.0, reward)
        return obs, reward, terminated, truncated, info

    def _commands(self, actions, deciding):
        """``(v, w)`` per robot from ``actions``; updates the phases of ``deciding``."""
        cfg, n = self.config, self.num_envs
        gen = self.np_random
        if cfg.action == "velocity":
            a = np.asarray(actions, dtype=np.float64)
            if a.shape != (n, 2) or not np.isfinite(a).all():
                raise BadParameter("actions of shape %s are invalid: expected (%d, 2) finite "
                                   "numbers in [-1, 1]" % (a.shape, n))
            a = np.clip(a, -1.0, 1.0)
            v, w = a[:, 0] * MAX_LINEAR_M_S, a[:, 1] * MAX_ANGULAR_RAD_S
            self._phase = np.where(deciding, v > 0.0, self._phase)
            return v, w
        a = np.asarray(actions)
        if a.shape != (n,) or a.dtype.kind not in "iub" or (
                a.dtype.kind != "b" and (a.min() < 0 or a.max() > 1)):
            if a.shape == (n,):
                bad = [x for x in a.tolist() if x not in (0, 1)][:1]
                discrete_action(bad[0] if bad else a[0])  # names the value
            raise BadParameter("actions of shape %s are invalid: expected %d actions 0 or 1"
                               % (a.shape, n))
        a = a.astype(bool)
        if cfg.action == "thesis":
            p = cfg.params
            nxt = markov_switch(self._phase, a, gen.random(n), p.p_active_to_passive,
                                p.p_passive_to_active)
        else:
            nxt = a
        self._phase = np.where(deciding, nxt, self._phase)
        u = gen.random((2, n))
        return self._motion.command(self._phase, u[0], u[1] < 0.5)

    def _advance(self, acting, paused, any_fresh=True):
        """The interval for every robot: readings, rewards, ``(reward, terminated,
        truncated)``; ``any_fresh`` False: every robot is ``acting``."""
        cfg = self.config
        world, m = self._world, self._metrics
        k = self._k + acting
        last = acting & (k >= cfg.steps) if any_fresh else k >= cfg.steps
        dt_last = cfg.duration_s - cfg.times[-1]
        observer = m if self._decoys is None else self._decoys
        t0 = self._clock
        early = None
        n_last = np.count_nonzero(last)
        if n_last and n_last < len(last) and dt_last < cfg.interval_s - 1e-12:
            # some robots' last interval is short: they end within the step, then stand still
            world.advance(t0, dt_last, observer)
            if m._queued:
                m.solve()
            early = (self._read(), world.bumped.copy(), m.inside.copy())
            world.stop(last)
            world.advance(t0 + dt_last, cfg.interval_s - dt_last, observer)
            self._clock = t0 + cfg.interval_s
        else:
            dt = dt_last if n_last == len(last) else cfg.interval_s
            world.advance(t0, dt, observer)
            self._clock = t0 + dt
        reading = self._read()
        bump = world.bumped.copy()
        self._end_clock = None  # every robot's interval ended on the clock
        self._inside_end = None
        if early is not None:
            reading = np.where(last, early[0], reading)
            bump = np.where(last, early[1], bump)
            self._end_clock = np.where(last, t0 + dt_last, self._clock)
            self._inside_end = early[2]
        if world.box is not None:
            world.bumped[:] = False
        self._paused_n += paused
        self._k = k
        improved = reading > self._reading
        reward = self._reward(reading, improved, acting, any_fresh)
        hist = self._hist
        if any_fresh:
            self._bump_seen = bump & acting
            self._pending = np.where(acting, bump, self._pending)
            self._reading = np.where(acting, reading, self._reading)
            sel = acting.nonzero()[0]
            hist[sel, :-1] = hist[sel, 1:]
            hist[sel, -1] = self._scaled(reading[sel])
            self._improved = np.where(acting, improved, self._improved)
        else:
            self._bump_seen = bump
            self._pending = bump.copy()
            self._reading = reading
            sel = None
            hist[:, :-1] = hist[:, 1:]
            hist[:, -1] = self._scaled(reading)
            self._improved = improved
        if self._trails is not None:
            for i in (range(self.num_envs) if sel is None else sel.tolist()):
                self._trails[i].append((float(world.x[i]), float(world.y[i])))
        if cfg.end_at_arrival:
            terminated = acting & m.arrived
            truncated = last & ~terminated
        else:
            terminated = np.zeros(self.num_envs, dtype=bool)
            truncated = last
        return reward, terminated, truncated

    def _reward(self, reading, improved, acting, any_fresh=True):
        cfg = self.config
        if cfg.reward == "thesis":
            r = thesis_reward(self._phase, improved, self._memory, cfg.params.passive_penalty)
            self._memory = np.where(acting, r, self._memory) if any_fresh else r
            return r
        if cfg.reward == "potential":
            return (reading - self._reading) / cfg.reading_scale
        room = cfg.room
        w = self._world
        return (np.hypot(w.x - room.peak[0], w.y - room.peak[1])
                <= room.capture_radius).astype(np.float64)

    # -- what the robots see and what is told ---------------------------------------------
    def _read(self):
        sensor = self._sensor
        k = sensor.normals_per_reading
        normals = list(self.np_random.standard_normal((k, self.num_envs))) if k else []
        return sensor.read(self._world, normals)

    def _scaled(self, reading):
        return np.clip(reading / self.config.reading_scale, -OBS_BOUND, OBS_BOUND)

    def _observation(self):
        cfg = self.config
        if cfg.obs == "thesis":
            return (2 * self._phase.astype(np.int64) + self._improved).astype(np.int64)
        if cfg.obs == "reading":
            return self._hist[:, -1:].astype(np.float32)
        if cfg.action == "velocity":
            tail = self._command / np.array([MAX_LINEAR_M_S, MAX_ANGULAR_RAD_S])
        else:
            tail = self._phase[:, None].astype(np.float64)
        return np.concatenate([self._hist, tail], axis=1).astype(np.float32)

    def _info(self, idx, bump, paused):
        """The step's info (the scalar environment's keys as arrays); ``idx`` the robots it
        is about (their ``_key`` masks True), None: all."""
        world, m = self._world, self._metrics
        if m._queued:
            m.solve()
        now = self._end_clock  # None: every robot's interval ended on the clock
        if now is None:
            now, inside = self._clock, m.inside
        else:
            now = np.where(self._k == 0, self._clock, now)
            inside = m.inside if self._inside_end is None else \
                np.where(now < self._clock, self._inside_end, m.inside)
        t = now - self._t0
        arrival = m.arrival - self._t0
        with np.errstate(invalid="ignore", divide="ignore"):
            after = now - m.arrival
            retention = np.where(after > 0.0, np.minimum(1.0, inside / after), 1.0)
        retention = np.where(np.isnan(arrival), np.nan, retention)
        ended = self._ended_at()
        pose = np.empty((self.num_envs, 3))
        pose[:, 0], pose[:, 1] = world.x, world.y
        np.arctan2(world.s, world.c, out=pose[:, 2])
        info = {"t": t, "pose": pose,
                "reading": self._reading.copy(), "phase": self._phase.astype(np.int64),
                "bump": bump.copy(), "paused": paused.copy(), "reached": m.arrived.copy(),
                "arrival_s": arrival, "retention": retention, "ended_at": ended}
        if idx is None:
            mask = np.ones(self.num_envs, dtype=bool)
        else:
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[idx] = True
        for key in list(info):
            info["_" + key] = mask
        return info

    def _ended_at(self):
        """:func:`sim.batch_zones.ended_at_many` as an object array, without a Python loop."""
        room, world = self.config.room, self._world
        rc = room.capture_radius
        out = np.full(self.num_envs, None, dtype=object)
        for dx, dy in room.decoys:
            out[np.hypot(world.x - dx, world.y - dy) <= rc] = DECOY
        out[np.hypot(world.x - room.peak[0], world.y - room.peak[1]) <= rc] = TARGET
        return out

    def _rows(self, done, info):
        """The result rows of the robots whose episodes end now (an object array)."""
        m, world, room = self._metrics, self._world, self.config.room
        decoy = self._decoys.arrivals() if self._decoys is not None else None
        out = np.empty(self.num_envs, dtype=object)
        hdeg = np.degrees(np.arctan2(world.s, world.c))
        for i in np.flatnonzero(done).tolist():
            shift = float(self._t0[i])
            arrival, crossing = float(m.arrival[i]), float(m.crossing[i])
            retention = float(info["retention"][i])
            measured = {"arrival_s": None if arrival != arrival else arrival - shift,
                        "crossing_s": None if crossing != crossing else crossing - shift,
                        "closest_m": float(m.near[i]),
                        "retention": None if retention != retention else retention,
                        "decoy_arrival_s": None if decoy is None or decoy[i] is None
                        else decoy[i] - shift,
                        "ended_at": info["ended_at"][i]}
            out[i] = result_row(room.name, self._start_index[i], None,
                                tuple(self._start[i].tolist()), measured,
                                int(self._k[i] - self._paused_n[i]), int(world.bumps[i]),
                                (float(world.x[i]), float(world.y[i]), float(hdeg[i])))
        return out

    def render(self):
        """One frame of every robot in the room (None without a ``render_mode``)."""
        from sim.envs import render

        if self._world is None:
            raise ResetNeeded("render() before reset(): call reset()")
        w = self._world
        robots = [(float(w.x[i]), float(w.y[i]), float(w.h[i]),
                   self._trails[i] if self._trails is not None else [])
                  for i in range(self.num_envs)]
        return render.frame(self.render_mode, self.config.room, robots,
                            render.view(self.config.room, [tuple(p) for p in self._start]),
                            "t %6.1f s  %d robots" % (self._clock, self.num_envs),
                            self._render_cache)

    def close_extras(self, **kwargs):
        self._world = None
