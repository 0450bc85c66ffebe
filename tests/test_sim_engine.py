"""The scalar engine: every scenario through the same checks, traces, and 'the default learns'."""

import csv
import io

import pytest

from minitaxis.errors import BadParameter
from minitaxis.robot import BODY_RADIUS_M
from minitaxis.trace import COLUMNS, HEADER
from sim.engine import Job, get_engine, run, run_jobs
from sim.metrics import from_trace
from sim.scenarios import LAMP_STARTS, NAMES, THESIS_STARTS, scenario

SHORT_S = 240.0


@pytest.fixture(scope="module")
def scenarios():
    return {name: scenario(name) for name in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_every_scenario_same_seed_same_run_bit_for_bit(name, scenarios):
    scen = scenarios[name]
    job = Job(name, start_index=2, seed=11, duration_s=SHORT_S)
    rows_a, rows_b, rows_c = [], [], []
    a = run(job, scen, rows=rows_a)
    b = run(job, scenario(name), rows=rows_b)  # a freshly built scenario changes nothing
    assert a == b and rows_a == rows_b
    c = run(Job(name, start_index=2, seed=12, duration_s=SHORT_S), scen, rows=rows_c)
    assert rows_c != rows_a
    assert a["scenario"] == name and a["start"] == list(scen.starts[2][:2])
    assert a["decisions"] == sum(1 for r in rows_a if r[9] is None)
    assert all(len(r) == len(COLUMNS) for r in rows_a)
    assert (a["arrival_s"] is None) == (a["retention"] is None)
    if a["crossing_s"] is not None:
        assert a["arrival_s"] <= a["crossing_s"]
    assert a["closest_m"] >= 0.0
    assert c["seed"] == 12


@pytest.mark.parametrize("name", NAMES)
def test_every_scenario_trace_csv_matches_rows_and_metrics(name, scenarios):
    scen = scenarios[name]
    job = Job(name, start_index=0, seed=3, duration_s=SHORT_S)
    buf, rows = io.StringIO(), []
    result = run(job, scen, trace=buf, rows=rows)
    text = buf.getvalue()
    assert text.startswith(HEADER)
    parsed = list(csv.DictReader(io.StringIO(text)))
    assert len(parsed) == len(rows)
    assert [float(r["x"]) for r in parsed] == [r[1] for r in rows]
    # the trace alone gives the same metrics, up to the sagitta of each arc (mm)
    again = from_trace(parsed, scen.peak, duration=SHORT_S)
    assert again["closest_m"] == pytest.approx(result["closest_m"], abs=0.01)
    if result["arrival_s"] is not None and again["arrival_s"] is not None:
        assert again["arrival_s"] == pytest.approx(result["arrival_s"], abs=1.5)


def test_angled_lamp_starts_inside_and_bumps_are_in_the_trace(scenarios):
    scen = scenarios["angled-lamp"]
    assert scen.starts == LAMP_STARTS and scen.arena == (0.0, 0.0, 6.0, 6.0)
    bumps = 0
    for i in range(5):
        rows = []
        r = run(Job("angled-lamp", start_index=i, seed=i, duration_s=400.0), scen, rows=rows)
        assert r["bumps"] >= sum(1 for row in rows if row[9] == "bump")
        bumps += r["bumps"]
        r = BODY_RADIUS_M
        assert all(r - 1e-9 <= row[1] <= 6 - r + 1e-9 and r - 1e-9 <= row[2] <= 6 - r + 1e-9
                   for row in rows)
    assert bumps > 0  # in 2000 s of driving near walls the robot meets one


def test_the_default_configuration_learns(scenarios):
    """gaussian-orientation, defaults, 2 seeded runs per start: most reach the 1 m zone.

    (The study's 100-run figures come from ``minitaxis sim --scenario
    gaussian-orientation --seeds 20``.)"""
    scen = scenarios["gaussian-orientation"]
    assert scen.starts == THESIS_STARTS
    jobs = [Job("gaussian-orientation", start_index=i, seed=i * 2 + k)
            for i in range(5) for k in range(2)]
    results = run_jobs(jobs)
    reached = [r for r in results if r["arrival_s"] is not None]
    assert len(reached) >= 8
    retention = sorted(r["retention"] for r in reached)
    assert retention[len(retention) // 2] >= 0.8


def test_run_jobs_reports_progress_and_writes_traces(tmp_path):
    path = tmp_path / "t.csv"
    seen = []
    jobs = [Job("gaussian-position", duration_s=30.0, trace_path=str(path)),
            Job("gaussian-position", start_index=1, duration_s=30.0)]
    results = run_jobs(jobs, progress=lambda d, n, j: seen.append((d, n, j.start_index)))
    assert seen == [(1, 2, 0), (2, 2, 1)]
    assert path.read_text().startswith(HEADER)
    assert [r["start_index"] for r in results] == [0, 1]


def test_job_overrides_the_start_and_counts_action_bins(scenarios):
    r = run(Job("gaussian-orientation", start=(3.5, 3.0), heading_deg=90.0, duration_s=60.0,
                action_bins=True), scenarios["gaussian-orientation"])
    assert r["start"] == [3.5, 3.0] and r["heading_deg"] == 90.0
    assert r["arrival_s"] == 0.0  # started inside the zone
    assert sum(r["action_bins"]["n"]) == r["decisions"]


def test_another_controller_runs_through_the_same_loop(scenarios):
    class Straight:
        linear, angular, phase, state, action, reward = 0.2, 0.0, 1, None, None, None

        def act(self, reading):
            pass

    r = run(Job("gaussian-position", start=(0.0, 3.5), heading_deg=0.0, duration_s=20.0),
            scenarios["gaussian-position"], controller=Straight())
    assert r["final"][0] == pytest.approx(4.0) and r["closest_m"] == pytest.approx(0.0, abs=1e-9)
    assert r["crossing_s"] == pytest.approx(17.0)


def test_watchdog_job(scenarios):
    r = run(Job("gaussian-position", seed=1, duration_s=60.0, interval_s=2.0, watchdog_s=0.5),
            scenarios["gaussian-position"])
    free = run(Job("gaussian-position", seed=1, duration_s=60.0, interval_s=2.0),
               scenarios["gaussian-position"])
    assert r["final"] != free["final"]


def test_bad_jobs_and_engines():
    with pytest.raises(BadParameter, match="start 7"):
        run(Job("gaussian-orientation", start_index=7))
    with pytest.raises(BadParameter, match="unknown scenario"):
        run(Job("nowhere"))
    with pytest.raises(BadParameter, match="unknown setting 'ambient'"):
        run(Job("gaussian-position", scenario_settings={"ambient": 1.0}))
    with pytest.raises(ValueError, match="epsilon"):
        run(Job("gaussian-position", controller_settings={"epsilon": 2.0}))
    assert get_engine("scalar") is run_jobs
    with pytest.raises(LookupError, match="unknown engine"):
        get_engine("quantum")
