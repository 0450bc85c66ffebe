"""The swarm on the batch engine: a one-robot run is the batch engine's single run bit for bit,
bodies never overlap in a crowded room, the same seeds give the same rows, the scalar swarm
engine agrees in distribution, and the commands' --robots --engine batch."""

import dataclasses
import json
import math

import pytest

from minitaxis import controllers as registry
from minitaxis.robot import BODY_RADIUS_M
from sim import batch
from sim.batch_swarm import robot_seed, run_mixed, run_swarm_jobs
from sim.engine import Job
from sim.swarm import SwarmJob, run_swarm_jobs as scalar_swarm
from sim.swarm_world import CONTACT_M

pytest.importorskip("numpy")

DECOY = {"room": "sim/data/rooms/decoy-window.toml"}
BOX = """name = "box"
[arena]
width = 3.0
height = 3.0
[[lamp]]
x = 1.5
y = 1.5
amplitude = 40.0
decay = 0.5
[starts]
random = true
"""


def _decoy_runs(n_runs, robots, duration, controller="learner"):
    interval = registry.get(controller).interval()  # BEECLUST's own, else the loop's
    return [SwarmJob(Job("decoy-window", start_index=i % 5, seed=i, duration_s=duration,
                         interval_s=interval, scenario_settings=DECOY, controller=controller),
                     robots=robots)
            for i in range(n_runs)]


def _robot_row(row):
    return dict((k, v) for k, v in row.items() if k not in ("robot", "contacts", "trace"))


@pytest.mark.parametrize("name,settings", [("gaussian-orientation", {}), ("decoy-window", DECOY)])
def test_a_one_robot_batch_swarm_is_the_batch_engines_single_run_bit_for_bit(name, settings):
    jobs = [Job(name, start_index=i, seed=10 + i, duration_s=200.0, scenario_settings=settings)
            for i in range(3)]
    swarm = run_swarm_jobs([SwarmJob(j, robots=1, body_radius_m=BODY_RADIUS_M) for j in jobs])
    single = batch.run_jobs(jobs)
    assert [_robot_row(r["robots"][0]) for r in swarm] == single
    assert all(r["engine"] == "batch" and r["n_robots"] == 1 for r in swarm)


def test_robot_streams_are_the_runs_for_robot_1_and_distinct_for_the_others():
    assert robot_seed(7, 0) == 7
    seeds = {robot_seed(s, k) for s in range(50) for k in range(1, 9)}
    assert len(seeds) == 400 and not seeds & set(range(50))


def test_bodies_never_overlap_in_a_crowded_room_and_meet_often(tmp_path):
    (tmp_path / "box.toml").write_text(BOX)
    sjobs = [SwarmJob(Job("box", seed=s, duration_s=120.0, interval_s=0.5,
                          scenario_settings={"room": str(tmp_path / "box.toml")}), robots=8)
             for s in range(12)]
    gaps = []
    rows = run_swarm_jobs(sjobs, _gaps=gaps)
    assert min(gaps) >= CONTACT_M / 2 - 1e-9  # within the step floor's 0.6 nm
    contacts = sum(r["contacts"] for row in rows for r in row["robots"])
    assert contacts > 50  # eight bodies in 3 m x 3 m meet, and stop for it
    for row in rows:
        assert all(r["bumps"] >= r["contacts"] for r in row["robots"])
        ends = [r["final"][:2] for r in row["robots"]]
        assert all(math.dist(a, b) >= 0.34 - 1e-6 for i, a in enumerate(ends)
                   for b in ends[i + 1:])


def test_same_seeds_same_rows():
    sjobs = _decoy_runs(6, 3, 150.0)
    assert run_swarm_jobs(sjobs) == run_swarm_jobs(sjobs)


def test_the_scalar_swarm_engine_agrees_in_distribution():
    sjobs = _decoy_runs(100, 3, 300.0)
    a, b = run_swarm_jobs(sjobs), scalar_swarm(sjobs)

    def rates(rows):
        n = sum(r["n_robots"] for r in rows)
        return (sum(r["at_target_end"] for r in rows) / n,
                sum(r["at_decoy_end"] for r in rows) / n,
                sum(r["first_arrival_s"] is not None for r in rows) / len(rows),
                sum(x["contacts"] for r in rows for x in r["robots"]) / n)

    (ta, da, fa, ca), (tb, db, fb, cb) = rates(a), rates(b)
    for p, q, n in ((ta, tb, 300), (da, db, 300), (fa, fb, 100)):
        pooled = (p + q) / 2
        assert abs(p - q) <= 4 * math.sqrt(max(pooled * (1 - pooled), 0.01) * 2 / n)
    assert ca > 0 and cb > 0 and abs(ca - cb) <= 0.3 * max(ca, cb)


def _agree(a, b, robots_share=True):
    """Reach at the end, decoy at the end and first arrival within binomial noise (4 sigma
    of the pooled rate), and the first arrivals' medians within 35 %."""
    n_robots = sum(r["n_robots"] for r in a)

    def rates(rows):
        return (sum(r["at_target_end"] for r in rows) / n_robots,
                sum(r["at_decoy_end"] for r in rows) / n_robots,
                sum(r["first_arrival_s"] is not None for r in rows) / len(rows))

    for p, q, n in zip(rates(a), rates(b), (n_robots, n_robots, len(a))):
        pooled = (p + q) / 2
        assert abs(p - q) <= 4 * math.sqrt(max(pooled * (1 - pooled), 0.01) * 2 / n), (p, q)
    ma, mb = (sorted(r["first_arrival_s"] for r in rows if r["first_arrival_s"] is not None)
              for rows in (a, b))
    if len(ma) > 10 and len(mb) > 10:
        qa, qb = ma[len(ma) // 2], mb[len(mb) // 2]
        assert abs(qa - qb) <= 0.35 * max(qa, qb), (qa, qb)


@pytest.mark.parametrize("share,network", [
    ("best-reading", {}),
    ("q-average", {"latency_s": 2.0}),
    ("q-best", {"drop_rate": 0.3, "comm_range_m": 3.0}),
])
def test_every_sharing_mode_agrees_with_the_scalar_swarm_in_distribution(share, network):
    sjobs = [dataclasses.replace(s, share=share, network=network)
             for s in _decoy_runs(60, 3, 300.0)]
    a, b = run_swarm_jobs(sjobs), scalar_swarm(sjobs)
    _agree(a, b)
    for key in ("sent", "bytes"):  # a robot sends after each decision: within 5 %
        x, y = (sum(r["comm"][key] for r in rows) for rows in (a, b))
        assert abs(x - y) <= 0.05 * y
    for rows in (a, b):
        assert all(r["messages"] == r["comm"]["sent"] and r["bytes"] > 0 for r in rows)
    if share != "best-reading":
        ma, mb = (sum(r["team"]["merges"] for r in rows) for rows in (a, b))
        assert ma > 0 and abs(ma - mb) <= 0.1 * mb
    if "drop_rate" in network:
        for rows in (a, b):
            c = dict((k, sum(r["comm"][k] for r in rows)) for k in ("dropped", "delivered"))
            assert 0.2 < c["dropped"] / (c["dropped"] + c["delivered"]) < 0.4


def test_beeclust_agrees_with_the_scalar_swarm_in_distribution():
    sjobs = _decoy_runs(40, 4, 400.0, "beeclust")
    a, b = run_swarm_jobs(sjobs), scalar_swarm(sjobs)
    _agree(a, b)
    ca, cb = (sum(x["contacts"] for r in rows for x in r["robots"]) for rows in (a, b))
    assert ca > 100 and abs(ca - cb) <= 0.3 * max(ca, cb)


def test_every_run_is_covered_but_the_watchdogs():
    sjobs = _decoy_runs(2, 2, 60.0, "beeclust") + _decoy_runs(2, 2, 60.0)
    sjobs[1] = dataclasses.replace(sjobs[1], job=dataclasses.replace(sjobs[1].job,
                                                                     watchdog_s=1.0))
    rows = run_mixed(sjobs)
    assert [r["engine"] for r in rows] == ["batch", "scalar", "batch", "batch"]
    assert rows[1] == scalar_swarm(sjobs[1:2])[0]


def test_traces_are_the_scalar_swarms_format_and_report_draws_them(cli, tmp_path):
    out = tmp_path / "out"
    status, _, err = cli("sim", "--room", DECOY["room"], "--robots", 3, "--engine", "batch",
                         "--share", "best-reading", "--duration", 60, "--seeds", 1, "--out",
                         out, "--format", "json")
    assert status == 0, err
    doc = json.loads((out / "summary.json").read_text())
    traces = [r["trace"] for run_ in doc["runs"] for r in run_["robots"]]
    assert len(traces) == 15 and all((out / t).exists() for t in traces)
    assert doc["settings"]["engine"] == "batch"
    text = (out / traces[0]).read_text()
    assert text.startswith("t,x,y,heading,reading,phase,state,action,reward,hazard,team_best\n")
    rows = [line.split(",") for line in text.splitlines()[1:]]
    assert len(rows) == 40 and all(r[10] for r in rows if not r[9])  # 60 s at 1.5 s
    status, _, err = cli("report", out)
    assert status == 0, err


def test_sim_and_compare_robots_on_the_batch_engine(cli):
    status, out, err = cli("sim", "--room", DECOY["room"], "--robots", 3, "--engine", "batch",
                           "--duration", 100, "--format", "json", "--share", "q-average")
    assert status == 0, err
    doc = json.loads(out)
    assert len(doc["runs"]) == 5 and all(r["n_robots"] == 3 for r in doc["runs"])
    assert all(r["messages"] > 0 for r in doc["runs"])
    status, out, err = cli("compare", "--room", DECOY["room"], "--robots", 2, "--duration", 60,
                           "--controller", "learner", "--controller", "beeclust", "--format",
                           "json")
    assert status == 0, err
    doc = json.loads(out)
    assert doc["settings"]["engine"] == "batch"  # compare's default


@pytest.mark.parametrize("argv", [
    ["--robots", "2", "--controller", "beeclust", "--share", "best-reading"],
    ["--robots", "2", "--share", "gossip"],
    ["--robots", "2", "--param", "drop_rate=1.5"],
    ["--robots", "2", "--param", "merge_every=0"],
    ["--robots", "65"],
    ["--robots", "8", "--scenario", "gaussian-orientation"],
])
def test_bad_input_is_the_scalar_paths_one_line(cli, argv):
    lines = []
    for engine in ("scalar", "batch"):
        status, out, err = cli("sim", "--duration", 3, "--engine", engine, *argv)
        assert status == 2 and out == "" and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1
        lines.append(err)
    assert lines[0] == lines[1]


def test_tune_robots_runs_several_trials_per_batch_of_the_batch_swarm(cli, tmp_path):
    db = "sqlite:///" + str(tmp_path / "t.db")
    status, out, err = cli("tune", "--room", DECOY["room"], "--robots", 2, "--share", "q-best",
                           "--trials", 3, "--seeds", 1, "--duration", 30, "--format", "json",
                           "--storage", db, "--study", "b")
    assert status == 0, err
    doc = json.loads(out)
    used = doc["study_settings"]
    assert used["engine"] == "batch" and used["batch_trials"] == 16  # 10 runs x 2 robots
    assert used["swarm"]["share"] == "q-best" and doc["trials_complete"] == 3
    status, out, err = cli("tune", "--room", DECOY["room"], "--robots", 2, "--trials", 1,
                           "--seeds", 1, "--duration", 30, "--format", "json", "--storage",
                           db, "--study", "s", "--engine", "scalar")
    assert status == 0, err and json.loads(out)["study_settings"]["batch_trials"] == 1
