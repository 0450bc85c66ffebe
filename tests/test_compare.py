"""``minitaxis compare`` and sim.compare: same seeds, same output; honest medians and intervals."""

import json
import math
import random
import statistics

import pytest
from hypothesis import given, settings, strategies as st

from minitaxis import controllers
from minitaxis.cli import main
from sim import compare
from sim.scenarios import scenario

SMALL = ["--seeds", "1", "--duration", "60"]


# -- bootstrap -----------------------------------------------------------------------------

values_st = st.lists(st.one_of(st.floats(min_value=-1e6, max_value=1e6),
                               st.just(math.inf)), min_size=1, max_size=40)


@settings(max_examples=200, deadline=None)
@given(values_st, st.integers(0, 2**32), st.integers(1, 300))
def test_bootstrap_interval_contains_the_sample_median(values, seed, resamples):
    med, lo, hi = compare.bootstrap_median(values, resamples, random.Random(seed))
    assert med == statistics.median(values)
    assert lo <= med <= hi
    assert min(values) <= lo and hi <= max(values)


def test_bootstrap_is_deterministic_and_exact_for_a_constant_sample():
    a = compare.bootstrap_median([3.0, 1.0, 4.0, 1.0, 5.0], 500, random.Random("x"))
    b = compare.bootstrap_median([3.0, 1.0, 4.0, 1.0, 5.0], 500, random.Random("x"))
    assert a == b
    assert compare.bootstrap_median([2.5] * 7, 100) == (2.5, 2.5, 2.5)
    assert compare.bootstrap_median([], 100) == (None, None, None)
    with pytest.raises(ValueError, match="resamples=0"):
        compare.bootstrap_median([1.0], 0)


def test_bootstrap_interval_narrows_with_more_data():
    rng = random.Random(1)
    small = [rng.gauss(100, 20) for _ in range(10)]
    big = [rng.gauss(100, 20) for _ in range(400)]
    _, lo1, hi1 = compare.bootstrap_median(small, 1000, random.Random(2))
    _, lo2, hi2 = compare.bootstrap_median(big, 1000, random.Random(2))
    assert hi2 - lo2 < hi1 - lo1
    assert lo2 < 100 < hi2


def _result(arrival, retention=None, crossing=None, closest=1.0):
    return {"arrival_s": arrival, "retention": retention, "crossing_s": crossing,
            "closest_m": closest}


def test_summary_counts_not_reached_runs_and_never_averages_them():
    most_fail = [_result(None, closest=2.0), _result(None, closest=3.0), _result(None),
                 _result(100.0, 0.5, 150.0, 0.05), _result(200.0, 0.9, None, 0.2)]
    s = compare.summarize(most_fail, resamples=200)
    assert (s["runs"], s["reached"], s["crossed"]) == (5, 2, 1)
    assert s["arrival_median_s"] is None  # 3 of 5 never arrived: the median is "not reached"
    assert s["arrival_ci_s"][1] is None
    assert s["retention_median"] == 0.7  # over the two arrivals only
    assert s["closest_median_m"] == 1.0
    most_arrive = most_fail[2:] + [_result(50.0, 1.0), _result(60.0, 1.0)]
    s2 = compare.summarize(most_arrive, resamples=200)
    assert s2["arrival_median_s"] == 100.0  # ranks: 50, 60, 100, 200, not reached
    nobody = compare.summarize([_result(None)] * 3, resamples=50)
    assert nobody["reached"] == 0 and nobody["retention_median"] is None
    assert nobody["arrival_median_s"] is None and nobody["arrival_ci_s"] == [None, None]


# -- the command -----------------------------------------------------------------------------

def test_same_seeds_twice_give_the_same_table(cli):
    args = SMALL + ["--scenario", "gaussian-orientation", "--scenario", "angled-lamp"]
    code1, out1, _ = cli("compare", *args)
    code2, out2, _ = cli("compare", *args)
    assert code1 == code2 == 0 and out1 == out2
    for name in controllers.NAMES:
        assert out1.count("\n" + name + " ") == 2  # one row per scenario
    assert "reached" in out1 and "[95% CI]" in out1
    _, other, _ = cli("compare", *(args + ["--seed", "1"]))
    assert other != out1


def test_closest_median_has_sims_three_decimals(cli):
    args = SMALL + ["--scenario", "angled-lamp", "--controller", "learner", "--controller",
                    "random-walk"]
    _, table, _ = cli("compare", *args)
    _, doc, _ = cli("compare", *(args + ["--format", "json"]))
    summary = json.loads(doc)["summary"]["angled-lamp"]
    for name in ("learner", "random-walk"):
        row = next(line for line in table.splitlines() if line.startswith(name + " "))
        cell = row.split()[-1]
        assert len(cell.split(".")[1]) == 3
        assert float(cell) == pytest.approx(summary[name]["closest_median_m"], abs=6e-4)


def test_json_output_is_deterministic_and_every_controller_sees_the_same_seeds(cli):
    args = SMALL + ["--scenario", "gaussian-position", "--format", "json", "--bootstrap", "300"]
    code, out, _ = cli("compare", *args)
    assert code == 0
    doc = json.loads(out)
    assert cli("compare", *args)[1] == out
    pairs = {}
    for run in doc["runs"]:
        pairs.setdefault(run["controller"], set()).add((run["start_index"], run["seed"]))
    assert set(pairs) == set(controllers.NAMES)
    assert len(set(frozenset(p) for p in pairs.values())) == 1  # identical for all
    for c, s in doc["summary"]["gaussian-position"].items():
        assert s["runs"] == 5 and 0 <= s["crossed"] <= s["reached"] <= 5
        if s["arrival_median_s"] is not None and s["arrival_ci_s"][0] is not None:
            assert s["arrival_ci_s"][0] <= s["arrival_median_s"]
        if s["retention_median"] is not None:
            assert s["retention_ci"][0] <= s["retention_median"] <= s["retention_ci"][1]


@pytest.mark.parametrize("engine", ["scalar", "batch"])
def test_the_learner_row_is_the_sim_study(capsys, cli, engine):
    common = ["--seeds", "2", "--duration", "120", "--scenario", "light-profile", "--format",
              "json", "--param", "epsilon=0.1", "--engine", engine]
    assert main(["sim"] + common) == 0
    sim_doc = json.loads(capsys.readouterr()[0])
    code, out, _ = cli("compare", *(common + ["--controller", "learner", "--presets", "none"]))
    assert code == 0
    runs = json.loads(out)["runs"]
    key = lambda r: (r["seed"], r["arrival_s"], r["crossing_s"], r["closest_m"])  # noqa: E731
    assert sorted(map(key, runs)) == sorted(map(key, sim_doc["runs"]))
    assert set(r["engine"] for r in runs) == set(r["engine"] for r in sim_doc["runs"]) == {engine}


def test_variants_and_baselines_run_with_their_own_settings(cli):
    code, out, _ = cli("compare", "--seeds", "1", "--duration", "30", "--format", "json",
                       "--scenario", "gaussian-orientation", "--controller", "learner:filter",
                       "--controller", "extremum-seeking", "--param", "extremum-seeking.gain=5",
                       "--param", "filter_window=6")
    assert code == 0
    doc = json.loads(out)
    assert doc["settings"]["baseline"] == {"extremum-seeking": {"gain": 5}}
    scen = {"gaussian-orientation": scenario("gaussian-orientation")}
    runs = compare.plan(["learner:filter", "extremum-seeking"], scen, 1, duration=30.0,
                        shared={"filter_window": 6}, own={"extremum-seeking": {"gain": 5}})
    # the user's value over the variant's 2
    assert runs[0].controller_settings == {"filter_window": 6}
    es = [r for r in runs if r.controller == "extremum-seeking"]
    assert all(r.interval_s == 0.1 for r in es)  # its own decision interval
    assert all(r.controller_settings == {"gain": 5} for r in es)
    result = compare.run_one(es[0], scen["gaussian-orientation"])
    assert result["decisions"] == 300


def test_braitenberg_runs_on_two_sensors():
    scen = {"gaussian-position": scenario("gaussian-position")}
    runs = compare.plan(["braitenberg"], scen, 1, duration=120.0)
    results = compare.run_comparison(runs, scen)
    assert all(r["closest_m"] < 0.3 for r in results)  # it climbs: both sensors are read


@pytest.mark.parametrize("argv, word", [
    (["--controller", "nope"], "unknown controller 'nope'"),
    (["--scenario", "moon"], "unknown scenario 'moon'"),
    (["--seeds", "0"], "--seeds '0'"),
    (["--duration", "-1"], "--duration -1.0 is out of range"),
    (["--format", "xml"], "--format 'xml'"),
    (["--bootstrap", "x"], "--bootstrap 'x'"),
    (["--param", "epsilon=2"], "epsilon=2"),
    (["--param", "random-walk.speed=1"], "random-walk has p_stop, p_go"),
    (["--param", "moon.gain=1"], "'moon' is not a controller"),
    (["--param", "gain=1"], "unknown setting 'gain'"),
])
def test_usage_errors_are_one_line_and_exit_2(cli, argv, word):
    code, out, err = cli("compare", *argv)
    assert code == 2 and out == ""
    assert word in err and err.count("\n") == 1


def test_out_writes_traces_the_report_can_draw_for_every_controller(tmp_path, capsys, cli):
    out = tmp_path / "cmp"
    code, table, _ = cli("compare", "--seeds", "1", "--duration", "30", "--scenario",
                         "angled-lamp", "--controller", "braitenberg", "--controller",
                         "learner:decay", "--out", str(out), "--presets", "none")
    assert code == 0
    assert (out / "compare.txt").read_text() == table
    assert json.loads((out / "compare.json").read_text())["settings"]["seeds"] == 1
    for name, interval in (("braitenberg", 0.5), ("learner-decay", None)):
        doc = json.loads((out / name / "summary.json").read_text())
        assert len(doc["runs"]) == 5 and "angled-lamp" in doc["scenarios"]
        if interval is not None:
            assert doc["settings"]["interval_s"] == interval
        for run in doc["runs"]:
            rows = (out / name / run["trace"]).read_text().splitlines()
            assert rows[0].startswith("t,x,y,heading,reading") and len(rows) > 2
    assert main(["report", str(out / "braitenberg")]) == 0
    assert (out / "braitenberg" / "report" / "index.html").exists()
    capsys.readouterr()
    code, _, err = cli("compare", "--out", str(tmp_path / "batch"), "--engine", "batch",
                       "--controller", "braitenberg", "--controller", "extremum-seeking",
                       "--scenario", "angled-lamp", "--seeds", "1", "--duration", "20")
    assert code == 0, err
    for name in ("braitenberg", "extremum-seeking"):
        doc = json.loads((tmp_path / "batch" / name / "summary.json").read_text())
        for run in doc["runs"]:
            rows = (tmp_path / "batch" / name / run["trace"]).read_text().splitlines()
            assert rows[0].startswith("t,x,y,heading,reading") and len(rows) > 2


def test_help_lists_every_controller_with_its_own_description_and_interval(capsys):
    from sim.scenarios import NAMES

    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for entry in controllers.CONTROLLERS:
        assert "%s %s" % (entry.name, entry.summary) in out
    assert "last %d readings" % controllers.get("learner:filter").variant["filter_window"] in out
    assert "decays by %g per" % controllers.get("learner:decay").variant["epsilon_decay"] in out
    for name in ("extremum-seeking", "braitenberg"):
        assert "%g s interval" % controllers.get(name).interval() in out
        for s in controllers.get(name).settings:  # each own setting with its default and range
            assert "%s=%g (%s)" % (s.name, s.default, s.shown) in out
    assert ", ".join(NAMES) in out


@pytest.mark.parametrize("command", ["sim", "compare", "report", "tune"])
def test_help_is_wrapped_and_has_no_doubled_percent(command, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    assert "%%" not in out
    assert max(len(line) for line in out.splitlines()) <= 79
