"""A Stable-Baselines3 ``VecEnv`` over :class:`sim.envs.vector.PhototaxisVectorEnv`.

``pip install -e '.[rl]'`` in the clone (stable-baselines3 and a CPU build of torch). SB3 does
not take Gymnasium's vector environments: :class:`PhototaxisSB3VecEnv` runs the
vector environment with same-step autoreset and speaks SB3's ``VecEnv`` API: ``done``
is ``terminated or truncated``; a robot whose episode ended returns its next
episode's first observation, and its info (a dict per robot) holds
``terminal_observation`` and ``TimeLimit.truncated`` (truncated and not terminated),
beside the environment's own keys (``pose``, ``reached``, ``outcome`` ...)::

    from stable_baselines3 import PPO
    from sim.envs.sb3 import PhototaxisSB3VecEnv

    venv = PhototaxisSB3VecEnv(16, room="random-starts", obs="history", action="phase")
    PPO("MlpPolicy", venv, n_steps=128, seed=0).learn(20_000)

``seed(s)`` seeds the next ``reset()`` (robot ``i`` draws from one generator seeded
with ``s``: the vector environment has one).
"""

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from minitaxis.errors import BadParameter
from sim.envs.vector import PhototaxisVectorEnv

__all__ = ["PhototaxisSB3VecEnv"]

_PER_ROBOT = ("t", "reading", "phase", "bump", "paused", "reached", "ended_at")


class PhototaxisSB3VecEnv(VecEnv):
    """``PhototaxisSB3VecEnv(num_envs, **kwargs)``: ``kwargs`` those of
    :class:`~sim.envs.phototaxis.PhototaxisEnv` (see the module docstring)."""

    def __init__(self, num_envs, **kwargs):
        if "autoreset_mode" in kwargs:
            raise BadParameter("autoreset_mode=%r: SB3 needs same-step autoreset, which this "
                               "adapter sets" % (kwargs["autoreset_mode"],))
        self.venv = PhototaxisVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP,
                                        **kwargs)
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)
        self.render_mode = self.venv.render_mode
        self._actions = None

    def reset(self):
        seed = self._seeds[0] if self._seeds else None
        obs, info = self.venv.reset(seed=seed)
        self.reset_infos = self._infos(info)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions):
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, reward, term, trunc, info = self.venv.step(self._actions)
        done = term | trunc
        final = info.get("final_info")
        infos = self._infos(final if final is not None and done.any() else info)
        if done.any():
            fresh = self._infos(info)
            for i in np.flatnonzero(done).tolist():
                infos[i]["terminal_observation"] = info["final_obs"][i]
                self.reset_infos[i] = fresh[i]
        for i in range(self.num_envs):
            infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
        return obs, reward.astype(np.float32), done, infos

    def _infos(self, info):
        """The vector environment's info arrays as one dict per robot."""
        out = []
        outcome = info.get("outcome")
        for i in range(self.num_envs):
            d = dict((k, info[k][i]) for k in _PER_ROBOT)
            d["pose"] = info["pose"][i]
            d["arrival_s"] = None if np.isnan(info["arrival_s"][i]) else \
                float(info["arrival_s"][i])
            d["retention"] = None if np.isnan(info["retention"][i]) else \
                float(info["retention"][i])
            if outcome is not None and info["_outcome"][i]:
                d["outcome"] = outcome[i]
            out.append(d)
        return out

    def close(self):
        self.venv.close()

    def get_images(self):
        return [self.venv.render()] if self.render_mode == "rgb_array" else \
            [None] * self.num_envs

    # attributes and methods of "each environment": the one vector environment's
    def get_attr(self, attr_name, indices=None):
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]
