"""The Stable-Baselines3 adapter (``sim.envs.sb3``): same-step autoreset, ``terminal_observation``
and ``TimeLimit.truncated`` in SB3's VecEnv API, without training (no torch work in the suite).

Skipped where stable-baselines3 is not installed: it comes with the ``rl`` extra (torch),
which CI's ``test`` extra leaves out; ``tools/train_rl.py`` is where it trains.
"""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from minitaxis.errors import BadParameter  # noqa: E402
from sim.envs.sb3 import PhototaxisSB3VecEnv  # noqa: E402


def test_same_step_autoreset_with_the_terminal_observation():
    venv = PhototaxisSB3VecEnv(3, obs="history", action="phase", duration_s=4.5, history=2)
    venv.seed(7)
    obs = venv.reset()
    assert obs.shape == (3, 3) and venv.observation_space.contains(obs[0])
    for k in range(3):
        obs, rewards, dones, infos = venv.step(np.ones(3, dtype=np.int64))
        assert rewards.dtype == np.float32 and len(infos) == 3
    assert dones.all()
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True and info["t"] == 4.5
        assert info["terminal_observation"].shape == (3,)
        assert not np.array_equal(info["terminal_observation"], obs[i])  # obs is the reset's
        assert info["outcome"]["decisions"] == 3
    assert all(r["t"] == 0.0 for r in venv.reset_infos)
    obs, rewards, dones, infos = venv.step(np.zeros(3, dtype=np.int64))
    assert not dones.any() and "terminal_observation" not in infos[0]
    assert not infos[0]["TimeLimit.truncated"]


def test_a_termination_is_not_a_time_limit():
    venv = PhototaxisSB3VecEnv(2, scenario="gaussian-position", action="phase",
                               end_at_arrival=True, duration_s=60.0)
    venv.venv.reset(seed=0, options={"pose": (2.3, 3.5, 0.0)})
    _, _, dones, infos = venv.step(np.ones(2, dtype=np.int64))
    assert dones.all() and not any(i["TimeLimit.truncated"] for i in infos)
    assert all(i["reached"] for i in infos)


def test_seeding_replays_and_the_autoreset_is_not_the_users():
    def run(seed):
        venv = PhototaxisSB3VecEnv(4, room="random-starts", action="phase", duration_s=30.0)
        venv.seed(seed)
        out = [venv.reset().tolist()]
        for k in range(25):
            out.append(venv.step(np.full(4, k % 2))[0].tolist())
        return out

    assert run(1) == run(1) != run(2)
    with pytest.raises(BadParameter, match="same-step autoreset"):
        PhototaxisSB3VecEnv(2, autoreset_mode="NextStep")
