"""The batch engine agrees with the scalar engine statistically, and plugs in behind the CLI.

The two engines draw different random numbers (the scalar engine Python's
``random.Random`` streams, the batch engine counter-based numpy streams), so a
seed gives different runs; over many seeds their metrics must have the same
distributions. Per scenario, 400 runs of each engine (300 s) are compared:

* the arrival-time distributions (runs that never arrive count as later than
  the run), the retention and the closest-approach distributions by the
  two-sample Kolmogorov-Smirnov statistic ``D``, against
  ``c(alpha) sqrt((n + m) / (n m))`` with ``c = 2.69`` (alpha about 1e-6, the
  asymptotic bound, conservative with ties);
* the share of runs that reach the zone by a two-proportion z-test, ``|z| < 5``.

With nine KS and three z comparisons the chance of a false failure for a
random choice of seeds is below 1e-4 (and the seeds are fixed, so the test is
deterministic). The same check fails on deliberately broken batch engines: the
reading's sign flipped (the learner seeks darkness), the run speed 20 % low,
and the two Markov switch probabilities swapped.
"""

import contextlib
import csv
import json
import math
import os

import numpy as np
import pytest

from minitaxis.cli import main
from minitaxis.errors import BadParameter
from sim.batch_controllers import motion as batch_motion
from sim import batch_learner
from sim.batch import run_jobs as batch_engine
from sim.engine import Job, get_engine, run_jobs as scalar_engine

RUNS = 400
DURATION_S = 300.0
SCENARIOS = ("gaussian-orientation", "light-profile", "angled-lamp")
KS_C = 2.69  # c(alpha) of the KS two-sample bound, alpha ~ 1e-6
Z_MAX = 5.0


def ks_statistic(a, b):
    """Two-sample Kolmogorov-Smirnov statistic: max |F_a - F_b| over the pooled sample."""
    a, b = np.sort(a), np.sort(b)
    pooled = np.concatenate([a, b])
    fa = np.searchsorted(a, pooled, side="right") / len(a)
    fb = np.searchsorted(b, pooled, side="right") / len(b)
    return float(np.max(np.abs(fa - fb)))


def _columns(results):
    arrival = np.array([DURATION_S + 1.0 if r["arrival_s"] is None else r["arrival_s"]
                        for r in results])
    retention = np.array([-1.0 if r["retention"] is None else r["retention"] for r in results])
    closest = np.array([r["closest_m"] for r in results])
    return {"arrival": arrival, "retention": retention, "closest": closest}


def disagreements(reference, candidate):
    """The checks that fail between two lists of results (empty: they agree)."""
    ref, got = _columns(reference), _columns(candidate)
    n, m = len(reference), len(candidate)
    bound = KS_C * math.sqrt((n + m) / (n * m))
    failed = []
    for name in ("arrival", "retention", "closest"):
        d = ks_statistic(ref[name], got[name])
        if d > bound:
            failed.append("%s KS D=%.3f > %.3f" % (name, d, bound))
    p1 = float(np.mean(ref["arrival"] <= DURATION_S))
    p2 = float(np.mean(got["arrival"] <= DURATION_S))
    pooled = (p1 * n + p2 * m) / (n + m)
    se = math.sqrt(max(pooled * (1.0 - pooled), 1e-12) * (1.0 / n + 1.0 / m))
    z = (p1 - p2) / se
    if abs(z) > Z_MAX and abs(p1 - p2) > 0.01:
        failed.append("reach %.3f vs %.3f (z=%.1f)" % (p1, p2, z))
    return failed


def _jobs(name):
    return [Job(name, start_index=i % 5, seed=i, duration_s=DURATION_S) for i in range(RUNS)]


@pytest.fixture(scope="module")
def scalar_results():
    return dict((name, scalar_engine(_jobs(name))) for name in SCENARIOS)


@pytest.mark.parametrize("name", SCENARIOS)
def test_batch_engine_agrees_with_the_scalar_engine(name, scalar_results):
    batch = batch_engine(_jobs(name))
    assert disagreements(scalar_results[name], batch) == []
    med = [float(np.median([r["retention"] for r in res if r["retention"] is not None]))
           for res in (scalar_results[name], batch)]
    assert abs(med[0] - med[1]) < 0.05


@contextlib.contextmanager
def broken(kind):
    """A deliberately wrong batch engine, for the duration of the block."""
    if kind == "sign":
        orig = batch_learner.BatchLearner.step

        def step(self, x, *args, **kw):
            return orig(self, -np.asarray(x), *args, **kw)
        target, attr, value = batch_learner.BatchLearner, "step", step
    elif kind == "speed":
        orig = batch_motion.BatchMotion.command

        def command(self, *args, **kw):
            v, w = orig(self, *args, **kw)
            return 0.8 * v, w
        target, attr, value = batch_motion.BatchMotion, "command", command
    else:
        orig = batch_learner.BatchLearner.__init__

        def init(self, params):
            orig(self, params)
            self._p10, self._p01 = self._p01, self._p10
        target, attr, value = batch_learner.BatchLearner, "__init__", init
    setattr(target, attr, value)
    try:
        yield
    finally:
        setattr(target, attr, orig)


@pytest.mark.parametrize("kind, name", [("sign", "angled-lamp"), ("speed", "light-profile"),
                                        ("switch", "gaussian-orientation")])
def test_the_check_catches_a_broken_engine(kind, name, scalar_results, monkeypatch):
    monkeypatch.setenv("MINITAXIS_KERNEL", "numpy")  # the numpy code is what is broken
    with broken(kind):
        batch = batch_engine(_jobs(name))
    assert disagreements(scalar_results[name], batch) != []


# -- plugged in behind the engine registry and the CLI ----------------------------------
def test_registry_resolves_the_batch_engine():
    assert get_engine("batch") is batch_engine


def _cli(capsys, *argv):
    status = main(list(argv))
    out = capsys.readouterr().out
    return status, out


def test_cli_batch_engine_prints_the_scalar_formats(capsys, tmp_path):
    base = ["sim", "--scenario", "gaussian-orientation", "--scenario", "angled-lamp",
            "--seeds", "2", "--duration", "60"]
    out = {}
    for engine in ("scalar", "batch"):
        status, text = _cli(capsys, *(base + ["--engine", engine, "--format", "json"]))
        assert status == 0
        out[engine] = json.loads(text)
        status, table = _cli(capsys, *(base + ["--engine", engine]))
        assert status == 0
        out[engine + "-table"] = table
    s, b = out["scalar"], out["batch"]
    assert [sorted(r) for r in s["runs"]] == [sorted(r) for r in b["runs"]]
    assert [(r["scenario"], r["start"], r["heading_deg"], r["seed"]) for r in s["runs"]] == \
        [(r["scenario"], r["start"], r["heading_deg"], r["seed"]) for r in b["runs"]]
    assert sorted(s["summary"]) == sorted(b["summary"])
    assert all(sorted(s["summary"][k]) == sorted(b["summary"][k]) for k in s["summary"])
    ts, tb = out["scalar-table"].splitlines(), out["batch-table"].splitlines()
    assert len(ts) == len(tb)
    assert [line.split(":")[0] for line in ts if line.endswith("m")] == \
        [line.split(":")[0] for line in tb if line.endswith("m")]
    assert [line.split() for line in ts if line.startswith("start")] == \
        [line.split() for line in tb if line.startswith("start")]


def test_cli_batch_engine_writes_the_same_trace_files(capsys, tmp_path):
    dirs = {}
    for engine in ("scalar", "batch"):
        d = tmp_path / engine
        status, _ = _cli(capsys, "sim", "--scenario", "angled-lamp", "--seeds", "3",
                         "--duration", "120", "--param", "interval=0.5", "--engine", engine,
                         "--out", str(d))
        assert status == 0
        dirs[engine] = d
    names = sorted(os.listdir(dirs["scalar"]))
    assert names == sorted(os.listdir(dirs["batch"]))
    hazards = 0
    for name in names:
        if not name.endswith(".csv"):
            continue
        rows = {}
        for engine in ("scalar", "batch"):
            with open(dirs[engine] / name, newline="") as f:
                rows[engine] = list(csv.reader(f))
        s, b = rows["scalar"], rows["batch"]
        assert s[0] == b[0]  # the header
        assert all(len(r) == len(s[0]) for r in s + b)
        assert [r[0] for r in s[:3]] == [r[0] for r in b[:3]]  # decision times
        for r in b[1:]:
            float(r[0]), float(r[1]), float(r[2]), float(r[3])
            if r[9]:
                assert r[9] == "bump" and r[4:9] == [""] * 5
                hazards += 1
            else:
                float(r[4]), int(r[5]), int(r[6]), int(r[7]), float(r[8])
    assert hazards > 0
    with open(dirs["batch"] / "summary.json") as f:
        summary = json.load(f)
    assert summary["settings"]["engine"] == "batch"


def test_trace_rows_match_the_result(tmp_path):
    path = str(tmp_path / "t.csv")
    job = Job("angled-lamp", seed=3, duration_s=200.0, interval_s=0.5, trace_path=path)
    result = batch_engine([job])[0]
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len([r for r in rows if not r["hazard"]]) == result["decisions"]
    assert len([r for r in rows if r["hazard"] == "bump"]) == result["bumps"]
    from sim.metrics import from_trace

    m = from_trace(rows, (4.5, 5.0), duration=200.0)
    if result["arrival_s"] is not None:
        assert m["arrival_s"] == pytest.approx(result["arrival_s"], abs=1.0)


def test_action_bins_are_reported_when_asked():
    jobs = [Job("gaussian-orientation", seed=i, duration_s=100.0, action_bins=(i % 2 == 0))
            for i in range(4)]
    results = batch_engine(jobs)
    for job, r in zip(jobs, results):
        assert ("action_bins" in r) == job.action_bins
        if job.action_bins:
            assert sum(r["action_bins"]["n"]) == r["decisions"]
            assert len(r["action_bins"]["n"]) == 36


def test_bad_jobs_are_refused_with_a_clear_message():
    with pytest.raises(BadParameter, match="epsilon"):
        batch_engine([Job("gaussian-orientation", controller_settings={"epsilon": 2.0})])
    with pytest.raises(BadParameter, match="angled-lamp from start 0 with seed 4 is outside"):
        batch_engine([Job("angled-lamp", seed=3), Job("angled-lamp", seed=4, start=(7.0, 7.0))])
    with pytest.raises(BadParameter, match="unknown scenario"):
        batch_engine([Job("nowhere")])
    with pytest.raises(BadParameter, match="interval"):
        batch_engine([Job("gaussian-orientation", interval_s=0.0)])


def test_zero_and_odd_durations_follow_run_loop():
    from sim.engine import run

    for duration in (0.0, 0.2, 1.6, 3.0):
        job = Job("gaussian-orientation", seed=1, duration_s=duration)
        got = batch_engine([job])[0]
        want = run(job)
        assert got["decisions"] == want["decisions"]
        assert (got["arrival_s"] is None) == (want["arrival_s"] is None)


def test_controller_kinds_in_one_slot_loop_give_each_run_its_own_batchs_row():
    """run_jobs runs every controller kind of a compare in one slot loop (sim.batch's merged
    batches): each run's row is the one its own group's batch gives, bit for bit."""
    from sim import batch

    names = ("extremum-seeking", "braitenberg", "learner", "run-tumble")
    jobs = [Job(scen, start_index=k % 5, seed=k, duration_s=40.0, controller=c)
            for c in names for scen in ("gaussian-orientation", "angled-lamp")
            for k in range(6)]
    scens = batch._scenarios_of(jobs)
    batches = batch.plan_batches(jobs, batch.MAX_ROBOTS, scens)
    loops = batch.plan_merges(jobs, batches, scens, [False] * len(batches))
    assert max(len(loop) for loop in loops) > 1  # something was merged
    merged = batch_engine(jobs)
    for chunk, _ in batches:
        alone = batch.run_batch([jobs[i] for i in chunk])
        assert [merged[i] for i in chunk] == alone
