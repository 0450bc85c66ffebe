"""The Gymnasium environment (``sim.envs``): the API checks of Gymnasium for every mode
combination, seeding, the learner's own quantities, the outcome in info, bad arguments.

Episodes are short (a few decisions to a minute of simulated time): these are API and
exactness checks; the statistics are in ``test_envs_vector.py`` on the batch engine.
"""

import itertools
import math
import warnings

import numpy as np
import pytest

from ros2_helpers import require  # noqa: E402  (skips, or fails under CI, when missing)

gym = require("gymnasium")

import sim.envs  # noqa: E402  (registers the id)
from gymnasium.utils.env_checker import check_env  # noqa: E402
from minitaxis import Learner, Params  # noqa: E402
from minitaxis.errors import BadParameter  # noqa: E402
from sim.engine import RESULT_KEYS  # noqa: E402
from sim.envs import ACTION_MODES, ENV_ID, OBS_MODES, REWARDS, PhototaxisEnv  # noqa: E402

MODES = list(itertools.product(OBS_MODES, ACTION_MODES, REWARDS))


@pytest.mark.parametrize("obs,action,reward", MODES)
def test_gymnasium_check_env_passes_without_a_warning(obs, action, reward):
    """Every combination, through gym.make (so the render modes are made again too), in a
    walled room (bumps) with warnings as errors."""
    env = gym.make(ENV_ID, room="random-starts", obs=obs, action=action, reward=reward,
                   duration_s=12.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_registration_and_max_episode_steps_from_the_duration():
    spec = gym.spec(ENV_ID)
    assert spec.entry_point == "sim.envs.phototaxis:PhototaxisEnv"
    assert spec.vector_entry_point == "sim.envs.vector:PhototaxisVectorEnv"
    env = gym.make(ENV_ID, duration_s=30.0, interval_s=1.5)
    assert env.spec.max_episode_steps == 20 == env.unwrapped.max_episode_steps
    assert gym.make(ENV_ID).spec.max_episode_steps == 534  # 800 s / 1.5 s, rounded up
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, term, trunc, info = env.step(0)
        steps += 1
        done = term or trunc
    assert trunc and not term and steps == 20 and info["t"] == 30.0
    assert set(RESULT_KEYS) <= set(info["outcome"]) and info["outcome"]["decisions"] == 20
    with pytest.raises(gym.error.ResetNeeded):
        env.unwrapped.step(0)


def _episode(env, seed, steps, actions=None):
    obs, info = env.reset(seed=seed)
    out = [(np.array(obs).tolist(), info["pose"].tolist())]
    rng = np.random.default_rng(99)
    for k in range(steps):
        a = actions[k] if actions is not None else \
            (rng.uniform(-1, 1, 2) if env.unwrapped.config.action == "velocity" else k % 3 % 2)
        obs, r, term, trunc, info = env.step(a)
        out.append((np.array(obs).tolist(), info["pose"].tolist(), r, info["reading"]))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("action", ACTION_MODES)
def test_same_seed_same_episode_other_seed_another(action):
    """Over 150 decisions (PettingZoo's and Gymnasium's own checks compare one step)."""
    env = gym.make(ENV_ID, room="random-starts", obs="history", action=action, duration_s=300.0)
    a = _episode(env, 5, 150)
    assert len(a) == 151
    assert a == _episode(env, 5, 150)
    assert a != _episode(env, 6, 150)
    b = gym.make(ENV_ID, room="random-starts", obs="history", action=action, duration_s=300.0)
    assert _episode(b, 5, 150) == a  # a new environment, the same episode


def test_unseeded_resets_continue_the_seeded_stream():
    env = PhototaxisEnv(room="random-starts", duration_s=15.0)
    env.reset(seed=1)
    first = env.reset()[1]["pose"].tolist()
    env.reset(seed=1)
    assert env.reset()[1]["pose"].tolist() == first
    assert env.reset()[1]["pose"].tolist() != first


def test_thesis_modes_are_the_learners_state_and_reward_bit_for_bit():
    """A Learner picking the phase from the environment's readings (action="phase"): the
    observation is its state and the reward its reward, every decision (an open plane: no
    paused decision)."""
    env = PhototaxisEnv(scenario="gaussian-position", obs="thesis", action="phase",
                        reward="thesis", duration_s=120.0)
    learner = Learner(Params(), rng=np.random.default_rng(3).random)
    obs, info = env.reset(seed=11)
    phase = learner.step(info["reading"])
    assert obs == learner.state
    for _ in range(80):
        obs, reward, _, trunc, info = env.step(phase)
        phase = learner.step(info["reading"])
        assert (obs, reward) == (learner.state, learner.reward)
    assert trunc


def test_thesis_action_mode_uses_the_markov_switch():
    """Action 1 always flips the phase; action 0 with both switch probabilities 0 never."""
    never = PhototaxisEnv(action="thesis", duration_s=30.0,
                          learner={"p_active_to_passive": 0.0, "p_passive_to_active": 0.0})
    never.reset(seed=0)
    assert [never.step(0)[4]["phase"] for _ in range(10)] == [1] * 10
    assert [never.step(1)[4]["phase"] for _ in range(4)] == [0, 1, 0, 1]
    always = PhototaxisEnv(action="thesis", duration_s=30.0,
                           learner={"p_active_to_passive": 1.0, "p_passive_to_active": 1.0})
    always.reset(seed=0)
    assert [always.step(0)[4]["phase"] for _ in range(4)] == [0, 1, 0, 1]


def test_velocity_is_clipped_to_the_robots_limits_and_pose_stays_out_of_obs():
    env = PhototaxisEnv(scenario="gaussian-position", obs="history", action="velocity",
                        reward="potential", history=3, duration_s=30.0)
    obs, info = env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0)})
    assert obs.shape == (5,) and info["pose"].tolist() == [0.0, 0.0, 0.0]
    first = info["reading"]
    obs, r, _, _, info = env.step(np.array([5.0, 0.0], dtype=np.float32))
    assert info["pose"][0] == pytest.approx(0.306 * 1.5) and info["phase"] == 1
    assert obs[-2:].tolist() == [1.0, 0.0]
    assert r == (info["reading"] - first) / env.config.reading_scale
    for x in (0.0, 0.459):
        assert not np.isclose(obs[:3], x).any()  # no coordinate in the observation


def test_outcome_metrics_are_independent_of_the_reward():
    """The same seed and actions under the three rewards: the same path and outcome."""
    outs = []
    for reward in REWARDS:
        env = PhototaxisEnv(scenario="gaussian-orientation", action="phase", reward=reward,
                            duration_s=60.0)
        env.reset(seed=4, options={"pose": (2.6, 3.5, 0.0)})
        rewards, infos = [], []
        for k in range(40):
            _, r, _, _, info = env.step(1)
            rewards.append(r)
            infos.append({key: info[key] for key in ("reached", "arrival_s", "retention",
                                                     "ended_at", "t")})
        outs.append((rewards, infos, info["outcome"]))
    assert outs[0][1] == outs[1][1] == outs[2][1] and outs[0][2] == outs[1][2] == outs[2][2]
    assert outs[0][0] != outs[1][0] != outs[2][0]
    assert outs[1][1][-1]["reached"] and outs[1][1][-1]["ended_at"] in ("target", None)
    sparse = np.array(outs[1][0])
    assert set(sparse.tolist()) <= {0.0, 1.0} and sparse.sum() > 0


def test_a_bump_pauses_the_next_decision_as_the_run_loop_does():
    env = PhototaxisEnv(room="random-starts", action="phase", duration_s=60.0)
    env.reset(seed=0, options={"pose": (9.6, 5.0, 0.0)})  # 0.25 m from the wall, facing it
    _, _, _, _, info = env.step(1)
    assert info["bump"] and not info["paused"] and info["pose"][0] == pytest.approx(9.85)
    _, _, _, _, info = env.step(1)  # ignored: the robot stands still for one interval
    assert info["paused"] and not info["bump"] and info["pose"][0] == pytest.approx(9.85)
    assert env.outcome()["bumps"] == 1 and env.outcome()["decisions"] == 1


def test_end_at_arrival_terminates():
    env = PhototaxisEnv(scenario="gaussian-position", action="phase", end_at_arrival=True)
    env.reset(seed=0, options={"pose": (1.5, 3.5, 0.0)})
    term = False
    for k in range(10):
        _, _, term, trunc, info = env.step(1)
        if term:
            break
    assert term and not trunc and info["reached"]
    assert info["outcome"]["arrival_s"] == pytest.approx((2.0 - 1.0) / 0.2, abs=0.3)


def test_render_modes():
    env = PhototaxisEnv(room="heldout/decoy-dim", render_mode="rgb_array", duration_s=30.0)
    env.reset(seed=0)
    env.step(1)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert (frame == 255).all(axis=2).any()  # the robot's body
    text = PhototaxisEnv(render_mode="ansi", duration_s=30.0)
    text.reset(seed=0)
    out = text.render()
    assert "T" in out and "reading" in out.splitlines()[-1]


@pytest.mark.parametrize("kwargs,match", [
    ({"obs": "pixels"}, "obs='pixels' is invalid"),
    ({"action": 2}, "action=2 is invalid"),
    ({"reward": "dense"}, "reward='dense' is invalid"),
    ({"history": 0}, "history=0 is invalid"),
    ({"duration_s": float("nan")}, "duration_s=nan is invalid"),
    ({"interval_s": 0}, "interval_s=0 is invalid"),
    ({"room": "no-such-room"}, "neither a file nor a shipped room"),
    ({"room": "random-starts", "scenario": "angled-lamp"}, "both given"),
    ({"scenario": "lab"}, "scenario='lab' is invalid"),
    ({"settings": {"noise": -1}}, "noise"),
    ({"learner": {"epsilon": 2}}, "epsilon=2"),
    ({"motion": {"active_speed": 1.0}}, "active_speed=1.0"),
    ({"start": 7}, "start=7 is invalid"),
    ({"reading_scale": 0}, "reading_scale=0 is invalid"),
    ({"render_mode": "human"}, "render_mode='human' is invalid"),
])
def test_bad_arguments_are_one_line_naming_the_value(kwargs, match):
    with pytest.raises(BadParameter, match=match) as e:
        PhototaxisEnv(**kwargs)
    assert "\n" not in str(e.value)


def test_bad_actions_and_options():
    env = PhototaxisEnv(duration_s=15.0)
    with pytest.raises(BadParameter, match="unknown option 'seed'"):
        env.reset(options={"seed": 1})
    with pytest.raises(BadParameter, match=r"pose=\(1, 2\) is invalid"):
        env.reset(options={"pose": (1, 2)})
    env.reset(seed=0)
    for bad in (2, -1, 0.5, "1", None):
        with pytest.raises(BadParameter, match="expected 0 or 1"):
            env.step(bad)
    v = PhototaxisEnv(action="velocity", duration_s=15.0)
    v.reset(seed=0)
    with pytest.raises(BadParameter, match="expected 2 finite numbers"):
        v.step([math.nan, 0.0])
    walled = PhototaxisEnv(room="random-starts")
    with pytest.raises(BadParameter, match="outside the arena"):
        walled.reset(options={"pose": (0.0, 0.0, 0.0)})
