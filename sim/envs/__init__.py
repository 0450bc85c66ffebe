"""Reinforcement-learning environments on the simulator: Gymnasium and PettingZoo.

``pip install -e '.[envs]'`` in the clone (gymnasium, pettingzoo). Importing this package
registers ``minitaxis/Phototaxis-v0`` (Gymnasium 1.x has no plug-in namespaces:
``import sim.envs`` first, or ``gym.make("sim.envs:minitaxis/Phototaxis-v0")``)::

    import gymnasium as gym
    import sim.envs

    env = gym.make("minitaxis/Phototaxis-v0", room="random-starts", obs="history",
                   action="phase", reward="thesis")
    envs = gym.make_vec("minitaxis/Phototaxis-v0", num_envs=256,
                        vectorization_mode="vector_entry_point")

================================ ===========================================================
module                           what
================================ ===========================================================
:mod:`sim.envs.phototaxis`       :class:`PhototaxisEnv`: one robot in a room (the scalar
                                 engine's world; the modes' tables)
:mod:`sim.envs.vector`           :class:`PhototaxisVectorEnv`: N robots on the batch engine
:mod:`sim.envs.sb3`              a Stable-Baselines3 ``VecEnv`` over the vector environment
:mod:`sim.envs.swarm`            the several-robot PettingZoo ``ParallelEnv``
:mod:`sim.envs.config`           the arguments they share (room, modes, clock)
:mod:`sim.envs.render`           RGB and text frames
================================ ===========================================================

``docs/envs.md`` is the user's guide.
"""

try:
    import gymnasium
except ImportError as e:  # pragma: no cover - the extra is missing
    from minitaxis.errors import install_hint

    raise ImportError("sim.envs needs gymnasium (and pettingzoo for the swarm): "
                      + install_hint("envs")) from e

from sim.envs.config import ACTION_MODES, OBS_MODES, REWARDS, EnvConfig
from sim.envs.phototaxis import PhototaxisEnv

__all__ = ["ENV_ID", "PhototaxisEnv", "PhototaxisVectorEnv", "EnvConfig", "OBS_MODES",
           "ACTION_MODES", "REWARDS", "register"]

ENV_ID = "minitaxis/Phototaxis-v0"


def register():
    """Register :data:`ENV_ID` with Gymnasium (done on import; again is a no-op)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="sim.envs.phototaxis:PhototaxisEnv",
                           vector_entry_point="sim.envs.vector:PhototaxisVectorEnv")


def __getattr__(name):
    """``PhototaxisVectorEnv``, imported on first use."""
    if name == "PhototaxisVectorEnv":
        from sim.envs.vector import PhototaxisVectorEnv

        return PhototaxisVectorEnv
    raise AttributeError("module 'sim.envs' has no attribute %r" % (name,))


register()
