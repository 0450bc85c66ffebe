"""The vector environment on the batch engine (``sim.envs.vector``): it agrees with N scalar
environments in distribution, honours the three autoreset modes, replays a seed, and its
array forms of the thesis's switch and reward are the learner's functions bit for bit.

Agreement: the same observation-driven policy (switch to active when a passive step
improved, else let the Markov switch decide) runs 300 episodes of 90 s in each; the
arrival, retention and closest-approach distributions are compared by the two-sample
Kolmogorov-Smirnov statistic against ``2.69 sqrt((n + m) / (n m))`` (alpha about 1e-6), the
reach share and the mean return per episode by z-tests, ``|z| < 5`` (the method of
``test_batch_engine.py``). Random numbers differ (one numpy generator for the batch), so
the check is in distribution; it fails when the batch world's speed is 20 % low.
"""

import math

import numpy as np
import pytest

from ros2_helpers import require  # noqa: E402  (skips, or fails under CI, when missing)

gym = require("gymnasium")

from gymnasium.vector import AutoresetMode  # noqa: E402
from minitaxis.errors import BadParameter  # noqa: E402
from minitaxis.learner import next_phase, shaped_reward  # noqa: E402
from sim.envs import ENV_ID, PhototaxisEnv  # noqa: E402
from sim.envs.vector import PhototaxisVectorEnv, markov_switch, thesis_reward  # noqa: E402
from test_batch_engine import KS_C, Z_MAX, ks_statistic  # noqa: E402

EPISODES = 300
DURATION_S = 90.0


def policy(obs):
    """Force a switch to active after a passive step that improved (state 1), else let the
    Markov switch decide: what the learner learns."""
    return (np.asarray(obs) == 1).astype(np.int64)


def _scalar_rows(kwargs, episodes, seed):
    env = PhototaxisEnv(**kwargs)
    rows, returns = [], []
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(int(policy(obs)))
            total += r
            done = term or trunc
        rows.append(info["outcome"])
        returns.append(total)
        obs, _ = env.reset()
    return rows, np.array(returns)


def _vector_rows(kwargs, episodes, seed):
    env = PhototaxisVectorEnv(num_envs=episodes, **kwargs)
    obs, _ = env.reset(seed=seed)
    total = np.zeros(episodes)
    rows = None
    for _ in range(env.max_episode_steps):
        obs, r, term, trunc, info = env.step(policy(obs))
        total += r
    assert (trunc | term).all()
    rows = list(info["outcome"])
    return rows, total


def _compare(a, b, ra, rb):
    def col(rows, key, none):
        return np.array([none if r[key] is None else r[key] for r in rows])

    for key, none in (("arrival_s", DURATION_S + 1.0), ("retention", -1.0), ("closest_m", 0.0)):
        d = ks_statistic(col(a, key, none), col(b, key, none))
        bound = KS_C * math.sqrt((len(a) + len(b)) / (len(a) * len(b)))
        assert d < bound, "%s: KS D=%.3f >= %.3f" % (key, d, bound)
    ka = sum(r["arrival_s"] is not None for r in a)
    kb = sum(r["arrival_s"] is not None for r in b)
    p = (ka + kb) / (len(a) + len(b))
    se = math.sqrt(max(p * (1 - p), 1e-12) * (1 / len(a) + 1 / len(b)))
    assert abs(ka / len(a) - kb / len(b)) / se < Z_MAX, (ka, kb)
    se = math.sqrt(ra.var(ddof=1) / len(ra) + rb.var(ddof=1) / len(rb))
    assert abs(ra.mean() - rb.mean()) / se < Z_MAX, (ra.mean(), rb.mean())
    return ka, kb


@pytest.mark.parametrize("kwargs", [
    dict(scenario="gaussian-orientation"),
    dict(room="heldout/decoy-dim", reward="potential"),  # walls, a decoy, noise
], ids=["open-plane", "walls-decoy"])
def test_the_vector_env_agrees_with_scalar_envs_in_distribution(kwargs):
    kwargs = dict(kwargs, duration_s=DURATION_S)
    a, ra = _scalar_rows(kwargs, EPISODES, 1)
    b, rb = _vector_rows(kwargs, EPISODES, 2)
    ka, kb = _compare(a, b, ra, rb)
    assert 0 < ka < EPISODES  # a test with power: not all, not none
    assert sum(r["bumps"] for r in a) > 0 if "room" in kwargs else True


def test_the_agreement_check_sees_a_slow_robot(monkeypatch):
    """The same check fails when the batch world runs 20 % slow."""
    from sim import batch_world

    real = batch_world.BatchWorld.command

    def slow(self, v, w, idx=None, **kw):
        return real(self, np.asarray(v) * 0.8, w, idx, **kw)

    kwargs = dict(scenario="gaussian-orientation", duration_s=DURATION_S)
    a, ra = _scalar_rows(kwargs, EPISODES, 1)
    monkeypatch.setattr(batch_world.BatchWorld, "command", slow)
    b, rb = _vector_rows(kwargs, EPISODES, 2)
    with pytest.raises(AssertionError):
        _compare(a, b, ra, rb)


def test_array_forms_are_the_learners_functions_bit_for_bit():
    rng = np.random.default_rng(0)
    f, a = rng.random(1000) < 0.5, rng.random(1000) < 0.3
    u, r = rng.random(1000), rng.random(1000) < 0.5
    m = -rng.random(1000) * 2
    got = markov_switch(f, a, u, 0.9, 0.02)
    want = [next_phase(int(fi), int(ai), ui, 0.9, 0.02) for fi, ai, ui in zip(f, a, u)]
    assert got.astype(int).tolist() == want
    got = thesis_reward(f, r, m, -2.0)
    want = [shaped_reward(int(fi), int(ri), mi, -2.0) for fi, ri, mi in zip(f, r, m)]
    assert got.tolist() == want


def test_make_vec_and_the_spaces():
    envs = gym.make_vec(ENV_ID, num_envs=5, vectorization_mode="vector_entry_point",
                        obs="history", action="velocity", duration_s=6.0, history=4)
    assert isinstance(envs.unwrapped, PhototaxisVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = envs.reset(seed=0)
    assert obs.shape == (5, 6) and envs.observation_space.contains(obs)
    obs, r, term, trunc, info = envs.step(envs.action_space.sample())
    assert envs.observation_space.contains(obs) and r.shape == (5,)
    assert info["pose"].shape == (5, 3) and info["_pose"].all()
    assert envs.unwrapped.single_observation_space == PhototaxisEnv(
        obs="history", action="velocity", history=4).observation_space


def _run(env, seed, steps):
    obs, _ = env.reset(seed=seed)
    out = [obs.tolist()]
    for k in range(steps):
        obs, r, term, trunc, info = env.step(np.full(env.num_envs, k % 2))
        out.append((obs.tolist(), r.tolist(), info["pose"].tolist()))
    return out


def test_same_seed_same_run_other_seed_another():
    make = lambda: PhototaxisVectorEnv(num_envs=6, room="random-starts", obs="history",  # noqa
                                       action="phase", duration_s=60.0)
    a = _run(make(), 3, 120)  # two episodes and the autoreset between them
    assert a == _run(make(), 3, 120) and a != _run(make(), 4, 120)


def test_next_step_autoreset():
    env = PhototaxisVectorEnv(num_envs=3, duration_s=4.5)
    env.reset(seed=0)
    for _ in range(3):
        obs, r, term, trunc, info = env.step(np.zeros(3, dtype=int))
    assert trunc.all() and info["_outcome"].all() and info["t"].tolist() == [4.5] * 3
    assert [row["decisions"] for row in info["outcome"]] == [3, 3, 3]
    obs, r, term, trunc, info = env.step(np.ones(3, dtype=int))  # the reset step
    assert not trunc.any() and r.tolist() == [0.0] * 3 and info["t"].tolist() == [0.0] * 3
    assert obs.tolist() == [2, 2, 2]  # the thesis state at a start: active, not improving


def test_same_step_autoreset_and_a_short_last_interval_out_of_step():
    """end_at_arrival puts robots out of step; a 5 s run ends with a 0.5 s interval."""
    env = PhototaxisVectorEnv(num_envs=4, scenario="gaussian-position", action="phase",
                              autoreset_mode=AutoresetMode.SAME_STEP, duration_s=5.0,
                              end_at_arrival=True)
    env.reset(seed=0, options={"pose": (2.3, 3.5, 0.0)})  # arrives at about 1 s
    obs, r, term, trunc, info = env.step(np.ones(4, dtype=int))
    assert term.all() and info["_final_obs"].all() and info["t"].tolist() == [0.0] * 4
    final = info["final_info"]
    assert all(row["arrival_s"] == pytest.approx(1.0, abs=0.05) for row in final["outcome"])
    env = PhototaxisVectorEnv(num_envs=2, scenario="gaussian-position", action="phase",
                              autoreset_mode=AutoresetMode.SAME_STEP, duration_s=5.0)
    env.reset(seed=0)
    env.step(np.ones(2, dtype=int))
    env.reset(options={"reset_mask": np.array([False, True])})  # robot 1 a step behind
    for _ in range(3):
        obs, r, term, trunc, info = env.step(np.ones(2, dtype=int))
    assert trunc.tolist() == [True, False] and info["final_info"]["t"][0] == 5.0
    assert info["t"].tolist() == [0.0, 4.5]
    obs, r, term, trunc, info = env.step(np.ones(2, dtype=int))
    assert trunc.tolist() == [False, True] and info["final_info"]["t"][1] == 5.0
    assert info["final_info"]["outcome"][1]["decisions"] == 4


def test_disabled_autoreset_needs_a_reset_mask():
    env = PhototaxisVectorEnv(num_envs=2, duration_s=3.0, autoreset_mode="Disabled")
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=int))
    _, _, _, trunc, _ = env.step(np.zeros(2, dtype=int))
    assert trunc.all()
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2, dtype=int))
    obs, info = env.reset(options={"reset_mask": np.array([True, True])})
    assert info["t"].tolist() == [0.0, 0.0]
    env.step(np.zeros(2, dtype=int))


@pytest.mark.parametrize("kwargs,match", [
    ({"num_envs": 0}, "num_envs=0 is invalid"),
    ({"autoreset_mode": "Later"}, "autoreset_mode='Later' is invalid"),
    ({"obs": "image"}, "obs='image' is invalid"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(BadParameter, match=match):
        PhototaxisVectorEnv(**kwargs)


def test_bad_actions():
    env = PhototaxisVectorEnv(num_envs=3, duration_s=6.0)
    env.reset(seed=0)
    with pytest.raises(BadParameter, match="action=2 is invalid"):
        env.step(np.array([0, 2, 1]))
    with pytest.raises(BadParameter, match="expected 3 actions"):
        env.step(np.array([0, 1]))
