"""The several-robot PettingZoo environment (``sim.envs.swarm``) and its minimal shared-clock
world (``sim.envs.multiworld``): PettingZoo's API and seed tests, a determinism test over
150 steps of our own (theirs compares the first step), bodies that never overlap and bump
each other, the sharing modes, the state for centralised critics."""

import math
import warnings

import numpy as np
import pytest

from ros2_helpers import require  # noqa: E402  (skips, or fails under CI, when missing)

require("gymnasium")
require("pettingzoo")

from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402
from minitaxis.errors import BadParameter  # noqa: E402
from minitaxis.robot import BODY_RADIUS_M  # noqa: E402
from sim.envs import swarm  # noqa: E402
from sim.envs.config import Uniforms  # noqa: E402
from sim.envs.multiworld import MultiRobotWorld, SharedWorld  # noqa: E402

CONFIGS = [
    dict(n_robots=2, room="random-starts"),
    dict(n_robots=4, scenario="gaussian-orientation", share="best-reading", obs="history",
         action="phase"),
    dict(n_robots=5, room="heldout/decoy-dim", share="best-reading", obs="thesis",
         action="velocity", reward="sparse", end_at_arrival=True),
]


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_pettingzoo_parallel_api_and_seed_tests(kwargs):
    kwargs = dict(kwargs, duration_s=45.0)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", ".*option 'options'")  # the API test's unknown option
        parallel_api_test(swarm.parallel_env(**kwargs), num_cycles=100)
    parallel_seed_test(lambda: swarm.parallel_env(**kwargs), num_cycles=40)


def _run(env, seed, steps):
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(1)
    out = [sorted((a, np.array(o).tolist()) for a, o in obs.items())]
    for _ in range(steps):
        if not env.agents:
            break
        actions = {a: (rng.uniform(-1, 1, 2) if env.config.action == "velocity"
                       else int(rng.integers(2))) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(actions)
        out.append((sorted((a, np.array(o).tolist()) for a, o in obs.items()),
                    sorted(rew.items()),
                    sorted((a, i["pose"].tolist(), i["bump"]) for a, i in infos.items()),
                    env.state().tolist()))
    return out


def test_same_seed_same_run_over_150_steps_and_another_seed_another():
    make = lambda: swarm.parallel_env(n_robots=4, room="random-starts", share="best-reading",  # noqa
                                      obs="history", action="phase", duration_s=300.0)
    a = _run(make(), 3, 150)
    assert len(a) == 151
    assert a == _run(make(), 3, 150)
    assert a != _run(make(), 4, 150)
    assert any(b for step in a[1:] for _, _, b in step[2])  # bumps happened: walls or robots


def test_spaces_are_the_same_object_and_state_is_in_its_space():
    env = swarm.parallel_env(n_robots=3, duration_s=15.0)
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2"]
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
    env.reset(seed=0)
    s = env.state()
    assert s.shape == (18,) and env.state_space.contains(s)
    with pytest.raises(BadParameter, match="agent 'robot_9' is not one of"):
        env.observation_space("robot_9")


def _facing_pair(gap):
    """Two robots on the x axis of an open plane, facing each other, ``gap`` m apart."""
    d = 2 * BODY_RADIUS_M + gap
    return [(0.0, 3.5, 0.0), (d, 3.5, 180.0)]


def test_two_bodies_meet_stop_and_both_bump_and_pause():
    env = swarm.parallel_env(n_robots=2, scenario="gaussian-position", action="velocity",
                             obs="reading", duration_s=30.0)
    env.reset(seed=0, options={"poses": _facing_pair(0.2)})
    _, _, _, _, info = env.step({"robot_0": [0.5, 0.0], "robot_1": [0.5, 0.0]})
    gap = info["robot_1"]["pose"][0] - info["robot_0"]["pose"][0]
    assert gap == pytest.approx(2 * BODY_RADIUS_M, abs=1e-5)
    assert info["robot_0"]["bump"] and info["robot_1"]["bump"]
    assert info["robot_0"]["pose"][0] == pytest.approx(0.1, abs=1e-5)  # met half way
    _, _, _, _, info = env.step({"robot_0": [1.0, 0.0], "robot_1": [1.0, 0.0]})
    assert info["robot_0"]["paused"] and info["robot_1"]["paused"]
    _, _, _, _, info = env.step({"robot_0": [1.0, 0.0], "robot_1": [0.0, 1.0]})
    assert info["robot_0"]["bump"] and info["robot_1"]["bump"]  # pushing again: stopped at once
    assert info["robot_0"]["pose"][0] == pytest.approx(0.1, abs=1e-5)
    _, _, _, _, info = env.step({"robot_0": [-1.0, 0.0], "robot_1": [0.0, 1.0]})  # paused
    _, _, _, _, info = env.step({"robot_0": [-1.0, 0.0], "robot_1": [0.0, 1.0]})
    assert not info["robot_0"]["bump"] and not info["robot_1"]["bump"]  # apart, or turning
    assert info["robot_0"]["pose"][0] == pytest.approx(0.1 - 0.306 * 1.5, abs=1e-3)


def test_bodies_never_overlap():
    """Eight robots driving at random in a 4 m x 4 m room for 200 decisions."""
    class Small:
        def __init__(self, room, poses, uniform):
            self.inner = SharedWorld(room, poses, uniform)

        def __getattr__(self, name):
            return getattr(self.inner, name)

    from sim import rooms
    room = rooms.build({"arena": {"width": 4.0, "height": 4.0}, "lamp": [
        {"x": 2.0, "y": 2.0, "amplitude": 40.0, "decay": 0.5}], "starts": {"random": True}})
    env = swarm.parallel_env(n_robots=8, room=room, action="velocity", obs="reading",
                             duration_s=300.0, world=Small)
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    worst, contacts = math.inf, 0
    for _ in range(200):
        _, _, _, _, infos = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        contacts += sum(i["bump"] for i in infos.values())
        p = np.array([i["pose"][:2] for i in infos.values()])
        d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
        worst = min(worst, d[np.triu_indices(8, 1)].min())
    assert worst >= 2 * BODY_RADIUS_M - 1e-5 and contacts > 0


def test_best_reading_share_is_the_team_maximum():
    env = swarm.parallel_env(n_robots=3, share="best-reading", obs="reading", action="phase",
                             duration_s=60.0)
    obs, infos = env.reset(seed=5)
    best = max(i["reading"] for i in infos.values())
    scale = env.config.reading_scale
    for a in env.possible_agents:
        assert obs[a].shape == (2,) and obs[a][1] == np.float32(best / scale)
    seen = best
    for _ in range(10):
        obs, _, _, _, infos = env.step({a: 1 for a in env.agents})
        seen = max([seen] + [i["reading"] for i in infos.values()])
        assert all(i["team_best"] == seen for i in infos.values())
    thesis = swarm.parallel_env(n_robots=2, share="best-reading", duration_s=15.0)
    assert thesis.observation_space("robot_0").n == 8


@pytest.mark.parametrize("kwargs,match", [
    ({"n_robots": 0}, "n_robots=0 is invalid"),
    ({"share": "q-average"}, "merges the learners' Q-tables"),
    ({"share": "gossip"}, "share='gossip' is invalid"),
    ({"n_robots": 6, "scenario": "gaussian-orientation"}, "more than the 4 of"),
    ({"world": 3}, "world=3 is invalid"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(BadParameter, match=match):
        swarm.parallel_env(**kwargs).reset(seed=0)


def test_a_world_that_lacks_the_interface_is_named():
    class Half:
        def __init__(self, room, poses, uniform):
            self.n = len(poses)

    with pytest.raises(BadParameter, match="lacks t, body_radius, command"):
        swarm.parallel_env(world=Half).reset(seed=0)
    world = SharedWorld(swarm.parallel_env().config.room, _facing_pair(1.0),
                        Uniforms(np.random.default_rng(0)))
    assert MultiRobotWorld.missing(world) == []
