"""The several-robot PettingZoo environment (``sim.envs.swarm``) on the swarm simulator's world
(``sim.swarm_world``): PettingZoo's API and seed tests, a determinism test over 150 steps of
our own (theirs compares the first step), bodies that never overlap and bump each other,
every sharing mode over the simulated network, the state for centralised critics."""

import math
import warnings

import numpy as np
import pytest

from ros2_helpers import require  # noqa: E402  (skips, or fails under CI, when missing)

require("gymnasium")
require("pettingzoo")

from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402
from minitaxis.errors import BadParameter  # noqa: E402
from minitaxis.robot import BODY_RADIUS_M, FOOTPRINT_RADIUS_M  # noqa: E402
from sim.envs import swarm  # noqa: E402
from sim.envs.config import Uniforms  # noqa: E402
from sim.swarm_world import MultiRobotWorld, SwarmWorld  # noqa: E402

CONFIGS = [
    dict(n_robots=2, room="random-starts"),
    dict(n_robots=4, scenario="gaussian-orientation", share="best-reading", obs="history",
         action="phase"),
    dict(n_robots=5, room="heldout/decoy-dim", share="best-reading", obs="thesis",
         action="velocity", reward="sparse", end_at_arrival=True),
    dict(n_robots=3, room="decoy-window", share="q-best", obs="reading", action="phase",
         network={"drop_rate": 0.2, "latency_s": 1.0}),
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
    d = 2 * FOOTPRINT_RADIUS_M + gap
    return [(0.0, 3.5, 0.0), (d, 3.5, 180.0)]


def test_two_bodies_meet_stop_and_both_bump_and_pause():
    env = swarm.parallel_env(n_robots=2, scenario="gaussian-position", action="velocity",
                             obs="reading", duration_s=30.0)
    env.reset(seed=0, options={"poses": _facing_pair(0.2)})
    _, _, _, _, info = env.step({"robot_0": [0.5, 0.0], "robot_1": [0.5, 0.0]})
    gap = info["robot_1"]["pose"][0] - info["robot_0"]["pose"][0]
    assert gap == pytest.approx(2 * FOOTPRINT_RADIUS_M, abs=1e-5)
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
            self.inner = SwarmWorld(room, poses, uniform)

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
    assert worst >= 2 * FOOTPRINT_RADIUS_M - 1e-5 and contacts > 0


def test_best_reading_share_is_each_robots_view_of_its_team():
    """Each robot sees its own best at once and its peers' as their messages arrive: sent
    after a step, received at the next one (no latency set)."""
    env = swarm.parallel_env(n_robots=3, share="best-reading", obs="reading", action="phase",
                             duration_s=60.0)
    obs, infos = env.reset(seed=5)
    scale = env.config.reading_scale
    best = dict((a, i["reading"]) for a, i in infos.items())  # own bests; nothing received
    for a in env.possible_agents:
        assert obs[a].shape == (2,) and obs[a][1] == np.float32(best[a] / scale)
    for _ in range(10):
        sent = dict(best)  # what each robot sent after the last step
        obs, _, _, _, infos = env.step({a: 1 for a in env.agents})
        for a, i in infos.items():
            best[a] = max(best[a], i["reading"])
            team = max([best[a]] + [sent[b] for b in sent if b != a])
            assert i["team_best"] == team and obs[a][1] == np.float32(team / scale)
    assert infos["robot_0"]["contact"] in (None, "bump", "robot")
    thesis = swarm.parallel_env(n_robots=2, share="best-reading", duration_s=15.0)
    assert thesis.observation_space("robot_0").n == 8


@pytest.mark.parametrize("share,rule", [("q-average", "q_average"), ("q-best", "q_best")])
def test_q_modes_merge_the_tables_the_agents_hand_over(share, rule):
    from minitaxis import sharing

    env = swarm.parallel_env(n_robots=3, share=share, obs="thesis", action="thesis",
                             duration_s=60.0, team={"merge_every": 2})
    env.reset(seed=1)
    tables = [np.full((4, 2), -float(i + 1)) for i in range(3)]
    for i, a in enumerate(env.possible_agents):
        env.share_q(a, tables[i])
    _, _, _, _, infos = env.step({a: 0 for a in env.agents})  # tables sent after this step
    assert all("team_q" not in i for i in infos.values())
    _, _, _, _, infos = env.step({a: 0 for a in env.agents})  # step 2: merge due
    for i, a in enumerate(env.possible_agents):
        peers = [tuple(t.reshape(-1)) for j, t in enumerate(tables) if j != i]
        want = getattr(sharing, rule)(list(tables[i].reshape(-1)), peers)
        assert infos[a]["team_q"].reshape(-1).tolist() == want
    with pytest.raises(BadParameter, match="expected 4 x 2 numbers"):
        env.share_q("robot_0", [1.0, 2.0])
    with pytest.raises(BadParameter, match="not a finite number"):
        env.share_q("robot_0", np.full((4, 2), np.nan))
    while env.agents:
        _, _, _, _, infos = env.step({a: 0 for a in env.agents})
    out = infos["robot_0"]["outcome"]
    assert out["messages"] > 0 and out["bytes"] > out["messages"] * 150


@pytest.mark.parametrize("kwargs,match", [
    ({"n_robots": 0}, "n_robots=0 is invalid"),
    ({"share": "gossip"}, "share='gossip' is invalid"),
    ({"n_robots": 6, "scenario": "gaussian-orientation"}, "more than the 4 listed starts"),
    ({"share": "q-best", "network": {"drop_rate": 2}}, "drop_rate=2 is out of range"),
    ({"share": "q-best", "team": {"merge_every": 0}}, "merge_every=0 is invalid"),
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
    world = SwarmWorld(swarm.parallel_env().config.room, _facing_pair(1.0),
                       Uniforms(np.random.default_rng(0)))
    assert MultiRobotWorld.missing(world) == []
