"""The swarm simulator: bodies that never overlap (a property test), contacts as bumps for both,
the network's range, loss and latency, same seed same swarm run, a one-robot swarm that is the
single-robot run, the sharing modes end to end, and the commands' swarm options."""

import json
import math
import random

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from minitaxis import sharing
from minitaxis.errors import BadParameter
from minitaxis.robot import BODY_RADIUS_M, FOOTPRINT_RADIUS_M
from sim import rooms
from sim.comm import Network
from sim.engine import Job, run
from sim.scenarios import scenario
from sim.swarm import SwarmJob, run_swarm, swarm_poses
from sim.swarm_world import CONTACT_M, SwarmWorld

BOX = rooms.build({"arena": {"width": 3.0, "height": 3.0},
                   "lamp": [{"x": 1.5, "y": 1.5, "amplitude": 40.0, "decay": 0.5}],
                   "starts": {"random": True}})
DECOY = {"room": "sim/data/rooms/decoy-window.toml"}


def _apart(rng, n, size=3.0):
    poses = []
    while len(poses) < n:
        p = (rng.uniform(0.2, size - 0.2), rng.uniform(0.2, size - 0.2), rng.uniform(-180, 180))
        if all(math.hypot(p[0] - q[0], p[1] - q[1]) >= 2 * FOOTPRINT_RADIUS_M for q in poses):
            poses.append(p)
    return poses


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(2, 8),
       dt=st.sampled_from([0.05, 0.3, 1.5]))
def test_bodies_never_overlap(seed, n, dt):
    """Random commands in a 3 m x 3 m box: at every instant looked at (each decision and ten
    instants between), every gap between bodies is at least half the contact distance (less
    the shortest step's travel, 0.6 nm)."""
    rng = random.Random(seed)
    world = SwarmWorld(BOX, _apart(rng, n), random.Random(0))
    worst = math.inf
    for k in range(1, 30):
        for i in range(n):
            world.hazard(i)
            world.command(i, rng.uniform(-0.4, 0.4), rng.uniform(-2.0, 2.0))
        for j in range(1, 11):
            world.advance((k - 1 + j / 10.0) * dt)
            worst = min(worst, min(world.gaps().values()))
    assert worst >= CONTACT_M / 2 - 1e-9


def test_a_contact_stops_both_and_is_a_robot_hazard_for_both():
    room = scenario("gaussian-position")
    d = 2 * FOOTPRINT_RADIUS_M + 0.2
    world = SwarmWorld(room, [(0.0, 3.5, 0.0), (d, 3.5, 180.0)], random.Random(0))
    world.command(0, 0.5, 0.0)
    world.command(1, 0.5, 0.0)  # clipped to 0.306 m/s: they meet half way
    world.advance(1.5)
    (x0, _, _), (x1, _, _) = world.pose(0), world.pose(1)
    assert x1 - x0 == pytest.approx(2 * FOOTPRINT_RADIUS_M, abs=CONTACT_M)
    assert x0 == pytest.approx(0.1, abs=CONTACT_M)
    assert [world.hazard(0), world.hazard(1)] == ["robot", "robot"]
    assert [world.hazard(0), world.hazard(1)] == [None, None]  # once
    assert world.contacts == [1, 1] and world.bumps(0) == 1
    world.command(0, 0.2, 0.0)  # pushing again: stopped at once, both
    world.advance(3.0)
    assert world.pose(0)[0] == pytest.approx(x0)
    assert [world.hazard(0), world.hazard(1)] == ["robot", "robot"]
    world.command(0, -0.2, 0.0)  # backing off is free
    world.advance(4.5)
    assert world.pose(0)[0] == pytest.approx(x0 - 0.3) and world.hazard(0) is None


def test_starts_that_overlap_are_refused():
    with pytest.raises(BadParameter, match="robots 1 and 2 start 0.200 m apart"):
        SwarmWorld(BOX, [(1.0, 1.0, 0.0), (1.2, 1.0, 0.0)])


def test_the_network_drops_delays_and_limits_range_and_counts_everything():
    msg = sharing.TeamMessage("robot_1", 0, 5.0, None, 0.0)
    where = [(0.0, 0.0), (1.0, 0.0), (5.0, 0.0)]
    net = Network(3, random.Random(1).random, comm_range_m=2.0, latency_s=0.75)
    net.send(0, msg, 0.0, where)
    assert net.counts["out_of_range"] == 1 and net.in_flight() == 1
    assert net.deliver(0.7) == [] and net.deliver(0.75) == [(1, msg, 0.75)]
    assert net.counts["delivered"] == 1 and net.counts["bytes"] == sharing.wire_size(msg)
    lossy = Network(3, random.Random(2).random, drop_rate=0.5)
    for k in range(400):
        lossy.send(k % 3, msg, float(k), where)
    c = lossy.counts
    assert c["sent"] == 400 and c["dropped"] + lossy.in_flight() == 800
    assert 330 < c["dropped"] < 470  # binomial(800, 0.5): 400 +- 5 sd
    dead = Network(3, random.Random(2).random, drop_rate=1.0)
    dead.send(0, msg, 0.0, where)
    assert dead.deliver(1.0) == [] and dead.counts["dropped"] == 2
    with pytest.raises(BadParameter, match="robot 1 sent a bad team message"):
        dead.send(0, sharing.TeamMessage("robot_1", 0, math.nan, None, 0.0), 0.0, where)


def _row_without(row):
    return dict((k, v) for k, v in row.items() if k not in ("robot", "contacts", "trace"))


@pytest.mark.parametrize("name,settings", [("gaussian-orientation", {}), ("angled-lamp", {}),
                                           ("decoy-window", DECOY)])
def test_a_one_robot_swarm_is_the_single_robot_run_bit_for_bit(name, settings):
    job = Job(name, start_index=1, seed=7, duration_s=300.0, scenario_settings=settings)
    swarm = run_swarm(SwarmJob(job, robots=1, body_radius_m=BODY_RADIUS_M))
    assert _row_without(swarm["robots"][0]) == run(job)
    assert swarm["messages"] == 0 and swarm["n_robots"] == 1 and swarm["k"] == 1


@pytest.mark.parametrize("share", sharing.MODES)
def test_same_seed_same_swarm_run_and_another_seed_another(share):
    def once(seed):
        return run_swarm(SwarmJob(Job("decoy-window", seed=seed, duration_s=200.0,
                                      scenario_settings=DECOY), robots=3, share=share,
                                  network={"drop_rate": 0.3, "latency_s": 1.0}))
    a = once(4)
    assert a == once(4)
    assert a["robots"] != once(5)["robots"]
    if share == sharing.NONE:
        assert a["messages"] == 0 and a["team"]["accepted"] == 0
    else:
        c = a["comm"]
        assert a["messages"] == c["sent"] > 0 and c["dropped"] > 0
        assert c["delivered"] + c["dropped"] <= 2 * c["sent"]  # each message, two receivers
        assert a["team"]["accepted"] == c["delivered"]
        assert a["bytes"] == c["bytes"] > a["messages"] * 90
    if share in (sharing.Q_AVERAGE, sharing.Q_BEST):
        assert a["team"]["merges"] > 0


def test_the_row_counts_arrivals_and_where_the_robots_ended():
    row = run_swarm(SwarmJob(Job("decoy-window", seed=1, scenario_settings=DECOY), robots=4))
    arrivals = sorted(r["arrival_s"] for r in row["robots"] if r["arrival_s"] is not None)
    assert row["k"] == 2
    assert row["first_arrival_s"] == (arrivals[0] if arrivals else None)
    assert row["k_arrival_s"] == (arrivals[1] if len(arrivals) > 1 else None)
    assert row["at_target_end"] == sum(r["ended_at"] == "target" for r in row["robots"])
    assert row["at_decoy_end"] == sum(r["ended_at"] == "decoy" for r in row["robots"])
    assert [r["robot"] for r in row["robots"]] == [1, 2, 3, 4]


def test_starts_listed_in_turn_and_random_ones_apart():
    room = scenario("gaussian-orientation")  # (0,0) twice, (7,0), (0,7), (7,7)
    assert swarm_poses(room, 0, 0, 3) == [(0.0, 0.0, 0.0), (7.0, 0.0, 0.0), (0.0, 7.0, 0.0)]
    assert swarm_poses(room, 3, 0, 2) == [(0.0, 7.0, 0.0), (7.0, 7.0, 0.0)]
    with pytest.raises(BadParameter, match="more than the 4 listed starts"):
        swarm_poses(room, 0, 0, 5)
    decoy = rooms.load(DECOY["room"])
    poses = swarm_poses(decoy, 0, 9, 8)
    assert poses[0] == decoy.start(0, 9)
    assert all(math.dist(p[:2], q[:2]) >= 2 * FOOTPRINT_RADIUS_M for i, p in enumerate(poses)
               for q in poses[:i])
    with pytest.raises(BadParameter, match="do not fit apart"):
        swarm_poses(BOX, 0, 0, 64)


def test_beeclust_rests_at_meetings_longer_in_brighter_light():
    from minitaxis import controllers

    bee = controllers.get("beeclust").build(random.Random(0).random)
    assert bee.wait_time(0.0) == 0.0
    assert bee.wait_time(10.0) == pytest.approx(30.0)  # theta = 100: half of wait_max at 10
    assert bee.wait_time(40.0) > 0.9 * bee.wait_max
    bee.notice_hazard("robot")
    bee.act(10.0)
    assert (bee.linear, bee.angular, bee.phase, bee.state) == (0.0, 0.0, 0, 1)
    for _ in range(59):  # 30 s at 0.5 s per decision
        bee.act(10.0)
        assert bee.state == 1
    bee.act(10.0)
    assert bee.state == 2 and bee.angular != 0.0 and bee.linear == 0.0  # the turn
    turned = abs(bee.angular) * bee.interval
    while bee.state == 2:
        bee.act(10.0)
        turned += abs(bee.angular) * bee.interval if bee.state == 2 else 0.0
    assert math.radians(90.0) - 1e-9 <= turned <= math.pi + 1e-9
    assert (bee.linear, bee.angular, bee.phase) == (bee.speed, 0.0, 1)
    bee.notice_hazard("bump")  # a wall: turn at once, no wait
    bee.act(10.0)
    assert bee.state == 2
    restored = controllers.get("beeclust").restore(bee.to_dict())
    assert restored.to_dict() == bee.to_dict()


def test_sim_robots_table_json_and_out(cli, tmp_path):
    status, out, err = cli("sim", "--room", DECOY["room"], "--robots", 3, "--share",
                           "best-reading", "--duration", 100, "--format", "json", "--out",
                           tmp_path)
    assert status == 0, err
    doc = json.loads(out)
    assert len(doc["runs"]) == 5 and all(r["n_robots"] == 3 for r in doc["runs"])
    s = doc["summary"]["decoy-window"]
    assert s["robot_runs"] == 15 and len(s["reach_ci"]) == 2 and s["messages_per_run"] > 0
    saved = json.loads((tmp_path / "summary.json").read_text())
    traces = [r["trace"] for run_ in saved["runs"] for r in run_["robots"]]
    assert len(traces) == 15 and all((tmp_path / t).exists() for t in traces)
    assert (tmp_path / traces[0]).read_text().startswith(
        "t,x,y,heading,reading,phase,state,action,reward,hazard,team_best\n")
    status, out, _ = cli("sim", "--room", DECOY["room"], "--robots", 2, "--duration", 50)
    assert status == 0 and "summary: first robot reached" in out and "2 robots (k = 1)" in out


@pytest.mark.parametrize("argv,message", [
    (["--robots", "0"], "--robots '0' is out of range"),
    (["--robots", "65"], "--robots 65 is too many"),
    (["--robots", "two"], "--robots 'two' is not an integer"),
    (["--robots", "8", "--scenario", "gaussian-orientation"], "more than the 4 listed starts"),
    (["--share", "q-best"], "applies to several robots in one room"),
    (["--param", "drop_rate=0.5"], "applies to several robots in one room"),
    (["--robots", "2", "--share", "gossip"], "--share 'gossip' is unknown"),
    (["--robots", "2", "--param", "drop_rate=1.5"], "drop_rate=1.5 is out of range"),
    (["--robots", "2", "--param", "merge_every=0"], "merge_every=0 is invalid"),
    (["--controller", "beeclust"], "needs other robots"),
    (["--robots", "2", "--controller", "beeclust", "--share", "best-reading"],
     "does not take --share best-reading"),
    (["--robots", "2", "--engine", "batch", "--controller", "beeclust", "--share", "q-best"],
     "does not take --share q-best"),
    (["--controller", "nope"], "unknown controller 'nope'"),
    (["--controller", "run-tumble", "--param", "nope=0.2"], "nope"),
])
def test_bad_swarm_options_are_one_line(cli, argv, message):
    status, out, err = cli("sim", "--duration", 3, *argv)
    assert status == 2 and out == ""
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_sim_controller_runs_any_controller_alone(cli):
    status, out, err = cli("sim", "--controller", "run-tumble", "--scenario",
                           "gaussian-orientation", "--duration", 60, "--format", "json")
    assert status == 0, err
    status2, out2, _ = cli("compare", "--controller", "run-tumble", "--scenario",
                           "gaussian-orientation", "--duration", 60, "--seeds", 1,
                           "--presets", "none", "--format", "json", "--bootstrap", 10,
                           "--engine", "scalar")
    mine = [(r["seed"], r["arrival_s"]) for r in json.loads(out)["runs"]]
    theirs = [(r["seed"], r["arrival_s"]) for r in json.loads(out2)["runs"]]
    assert mine == theirs  # the same runs as compare's, at the code defaults


def test_compare_robots_ranks_every_controller_that_takes_the_mode(cli):
    status, out, err = cli("compare", "--room", DECOY["room"], "--robots", 2, "--share",
                           "q-average", "--duration", 60, "--seeds", 1, "--bootstrap", 20,
                           "--presets", "none")
    assert status == 0, err
    rows = [line.split()[0] for line in out.splitlines()[2:] if line.strip()][:-1]
    assert rows[:2] == ["learner", "learner:active-penalty"] and "run-tumble" not in rows
    assert "2 robots, k = 1, share q-average" in out.splitlines()[0]


def test_tuning_robots_start_on_tunings_ring_never_where_an_evaluation_starts():
    # tune --robots N (default --starts random) placed its robots from the rooms' own starts
    # (the listed poses compare and the held-out suite start from) while the study recorded
    # random starts.
    from sim import tune
    from sim.tune.starts import pose
    from sim.tune.team import team_jobs as swarm_jobs

    room = scenario("gaussian-orientation")
    swarm = {"robots": 3, "share": "none", "team": {}, "network": {}}
    specs = [("gaussian-orientation", {})]
    task = tune.make_task("random-walk", {}, specs, 2, 100000, 10.0, swarm=swarm)
    jobs = swarm_jobs(task, {"gaussian-orientation": room})
    assert {j.starts for j in jobs} == {"tune"} and len(jobs) == 2 * len(room.starts)
    listed = {tuple(p[:2]) for p in room.starts}
    for sjob in jobs:
        poses = swarm_poses(room, sjob.job.start_index, sjob.job.seed, 3, starts=sjob.starts)
        assert poses[0] == pose(room, sjob.job.seed)  # robot 1: the one-robot tuning start
        assert not listed & {tuple(p[:2]) for p in poses}
        assert all(math.dist(p[:2], q[:2]) >= 2 * FOOTPRINT_RADIUS_M
                   for i, p in enumerate(poses) for q in poses[:i])
    task = tune.make_task("random-walk", {}, specs, 1, 100000, 10.0, swarm=swarm,
                          starts="listed")
    sjob = swarm_jobs(task, {"gaussian-orientation": room})[0]
    assert swarm_poses(room, 0, sjob.job.seed, 3, starts=sjob.starts) == swarm_poses(
        room, 0, sjob.job.seed, 3)


def test_tune_robots_checks_every_runs_placement_before_the_study(tmp_path):
    # The check tried each start slot's first seed only: a seed further on whose draws
    # could not place the robots failed the trials at run time, exit 1, a study created.
    import subprocess
    import sys

    optuna = pytest.importorskip("optuna")
    room = tmp_path / "tiny.toml"
    room.write_text('name = "tiny"\n[arena]\nwidth = 1.2\nheight = 1.2\n[[lamp]]\nx = 0.6\n'
                    'y = 0.6\namplitude = 40.0\ndecay = 0.5\n[starts]\nrandom = true\n'
                    'count = 2\nmin_distance = 0.2\nmax_distance = 0.5\n', encoding="utf-8")
    storage = "sqlite:///%s" % (tmp_path / "t.db")
    proc = subprocess.run(
        [sys.executable, "-c", "import sys; from minitaxis.cli import main; sys.exit(main())",
         "tune", "--room", str(room), "--robots", "5", "--seeds", "50", "--trials", "1",
         "--duration", "2", "--engine", "scalar", "--storage", storage],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    assert proc.stderr.count("\n") == 1 and "5 robots do not fit apart" in proc.stderr
    assert ", seed 1000" in proc.stderr  # the run it found
    assert optuna.study.get_all_study_names(storage) == []


def test_sim_and_compare_check_every_runs_placement_before_writing(cli, tmp_path):
    # Only the first run of each room was tried: seed 86 of this room cannot place 5 robots,
    # so sim failed after writing the traces of the runs before it into --out (and compare
    # after making its directories).
    room = tmp_path / "tiny.toml"
    room.write_text('name = "tiny"\n[arena]\nwidth = 1.2\nheight = 1.2\n[[lamp]]\nx = 0.6\n'
                    'y = 0.6\namplitude = 40.0\ndecay = 0.5\n[starts]\nrandom = true\n'
                    'count = 2\nmin_distance = 0.2\nmax_distance = 0.5\n', encoding="utf-8")
    for command in ("sim", "compare"):
        out = tmp_path / command
        status, stdout, err = cli(command, "--room", room, "--robots", 5, "--seeds", 50,
                                  "--duration", 2, "--out", out,
                                  *(["--controller", "random-walk"] if command == "compare"
                                    else []))
        assert status == 2 and stdout == "", err
        assert err.count("\n") == 1 and "5 robots do not fit apart" in err, err
        assert "(start 2, seed 86)" in err and not out.exists()


@pytest.mark.parametrize("mode", [m for m in sharing.MODES if m != sharing.NONE])
def test_sharing_in_a_team_of_one_is_refused_on_every_way_in(tmp_path, cli, mode):
    # --robots 1 --share q-best ran: a robot alone "shared" with nobody, and its rows said
    # share q-best. A team of one shares nothing: sim, compare, tune and the API refuse it.
    db = tmp_path / "t.db"
    small = ["--scenario", "gaussian-orientation", "--seeds", "1", "--duration", "5"]
    for command in (["sim", "--out", tmp_path / "out"], ["compare"],
                    ["tune", "--trials", "1", "--storage", "sqlite:///%s" % db]):
        status, out, err = cli(*command, *small, "--robots", "1", "--share", mode)
        assert status == 2 and out == "" and err.count("\n") == 1, (command, err)
        assert "--share %s needs at least 2 robots: --robots 1 has no peer" % mode in err, err
    assert not db.exists() and not (tmp_path / "out").exists()
    job = Job("gaussian-orientation", duration_s=5.0)
    with pytest.raises(BadParameter, match="share=%s needs at least 2 robots: robots=1" % mode):
        SwarmJob(job, robots=1, share=mode)
    from sim import tune
    from sim.swarm import simulate_swarm

    with pytest.raises(BadParameter, match="needs at least 2 robots"):
        simulate_swarm(scenario("gaussian-orientation"), [(0.0, 0.0, 0.0)], [None], 0, 5.0,
                       1.5, share=mode)
    with pytest.raises(BadParameter, match="needs at least 2 robots"):
        tune.make_task("random-walk", {}, [("gaussian-orientation", {})], 1, 100000, 5.0,
                       swarm={"robots": 1, "share": mode, "team": {}, "network": {}})
    # a team of one sharing nothing is the single run (the engines' equivalence checks)
    assert SwarmJob(job, robots=1).share == sharing.NONE
    assert sharing.check_team(mode, 2) == mode
    for bad in ("2", 2.0, True, 0, None):  # a count that is not one: the same one line
        with pytest.raises(BadParameter, match="expected a whole number of robots"):
            SwarmJob(job, robots=bad, share=mode)
