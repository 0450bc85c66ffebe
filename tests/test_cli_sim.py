"""``minitaxis sim``: table and JSON output, determinism, --out, and the error paths."""

import json

import re

import pytest

from minitaxis.cli import main
from minitaxis.trace import HEADER

RUN_KEYS = {"scenario", "start", "heading_deg", "seed", "arrival_s", "crossing_s", "closest_m",
            "retention", "decoy_arrival_s", "ended_at", "start_x", "start_y", "start_heading_deg",
            "engine"}


def sim(capsys, *argv):
    """``(exit status, stdout, stderr)`` of ``minitaxis sim ARGV``."""
    try:
        status = main(["sim"] + [str(a) for a in argv])
    except SystemExit as e:  # argparse's own errors exit from inside the parser
        status = e.code
    out, err = capsys.readouterr()
    return status, out, err


def test_table_rows_line_up_and_say_not_reached(capsys):
    status, out, err = sim(capsys, "--scenario", "gaussian-orientation", "--duration", 30)
    assert status == 0 and err == ""
    lines = out.splitlines()
    assert lines[0].startswith("gaussian-orientation: ")
    header, rows, summary = lines[1], lines[2:7], lines[7]
    assert header.split() == ["start", "heading", "seed", "arrival", "s", "crossing", "s",
                              "closest", "m", "retention", "%"]
    assert all(len(r) == len(header) for r in rows)  # aligned columns
    for col in ("seed", "arrival s", "closest m"):  # right-aligned under their headers
        end = header.index(col) + len(col)
        assert all(r[end - 1] != " " for r in rows)
    assert all("not reached" in r for r in rows)  # 30 s is too short from 4.95 m
    assert summary == ("summary: reached 0/5 [0.0-43.4 %]; crossed 0/5; arrival: not reached "
                       "in any run")


def test_table_summary_with_arrivals(capsys):
    status, out, _ = sim(capsys, "--scenario", "gaussian-orientation", "--seeds", 2)
    assert status == 0
    summary = [line for line in out.splitlines() if line.startswith("summary:")][0]
    assert summary.startswith("summary: reached ")
    assert "arrival median" in summary and "+-" in summary and "median retention" in summary
    reached = int(summary.split("reached ")[1].split("/")[0])
    assert " over the %d runs that arrived;" % reached in summary
    assert len([line for line in out.splitlines() if line.startswith("(")]) == 10


def _summary(text):
    (line,) = [l for l in text.splitlines() if l.startswith("summary:")]
    return line


def _row(seed, arrival):
    return {"scenario": "gaussian-position", "start": [0.0, 0.0], "heading_deg": 0.0,
            "seed": seed, "arrival_s": arrival, "crossing_s": None,
            "closest_m": 0.5 if arrival else 2.0, "retention": None if arrival is None else 0.5}


def test_summary_line_says_the_arrival_statistics_are_over_the_runs_that_arrived():
    from minitaxis.cli.sim_cmd import report, table
    from sim.compare import summarize as compare_summary
    from sim.scenarios import scenario

    scen = {"gaussian-position": scenario("gaussian-position")}
    results = [_row(0, 400.0), _row(1, None), _row(2, 500.0), _row(3, None), _row(4, None)]
    doc = report(results, scen)
    assert _summary(table(doc, scen)) == (
        "summary: reached 2/5 [11.8-76.9 %]; crossed 0/5; arrival median 450.0 s, mean 450.0 "
        "+- 70.7 s "
        "over the 2 runs that arrived; median retention 50.0 %")
    assert doc["summary"]["gaussian-position"]["arrival_median_s"] == 450.0  # the arrived only
    assert compare_summary(results)["arrival_median_s"] is None  # compare: 3/5 never, n.r.
    one = [_row(0, 400.0), _row(1, None)]
    assert _summary(table(report(one, scen), scen)) == (
        "summary: reached 1/2 [9.5-90.5 %]; crossed 0/2; arrival median 400.0 s, mean 400.0 s "
        "over the 1 "
        "run that arrived; median retention 50.0 %")


def _legend(text):
    from sim.metrics import LEGEND_TITLE

    lines = text.splitlines()
    return lines[lines.index(LEGEND_TITLE):]


def test_sim_and_compare_tables_end_with_what_each_column_means():
    """Both tables end with one line per column, and say that the thesis rule failing on the
    position-only Gaussian is the known result; without that scenario there is no such note."""
    from minitaxis.cli.sim_cmd import report, table
    from sim.compare import format_tables, summaries
    from sim.scenarios import scenario

    results = [_row(0, 400.0), _row(1, None), _row(2, 500.0)]
    position = {"gaussian-position": scenario("gaussian-position")}
    sim_legend = _legend(table(report(results, position), position))
    rows = [dict(r, controller="learner") for r in results]
    compare_legend = _legend(format_tables(summaries(rows, ["learner"], position), position))
    for lines in (sim_legend, compare_legend):
        names = [line.split()[0] for line in lines[1:] if line.startswith("  ") and
                 not line.startswith("   ")]
        assert names == ["reached", "arrival", "crossed", "retention", "closest"], lines
        note = " ".join(line.strip() for line in lines[lines.index(
            [l for l in lines if l.startswith("note:")][0]):])
        assert note.startswith("note: gaussian-position:") and "known result, not a fault" in note
        assert "1 m around" in " ".join(lines) and "0.1 m of the peak" in " ".join(lines)
    flat = [re.sub(r"\s+", " ", " ".join(lines)) for lines in (sim_legend, compare_legend)]
    assert "over the runs that arrived" in flat[0] and "over all runs" in flat[1]
    orientation = {"gaussian-orientation": scenario("gaussian-orientation")}
    other = [dict(r, scenario="gaussian-orientation") for r in results]
    assert "note:" not in "\n".join(_legend(table(report(other, orientation), orientation)))


def test_help_documents_the_json_summary_keys(capsys):
    with pytest.raises(SystemExit):
        main(["sim", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "arrival_median_s, arrival_mean_s, arrival_sd_s: over the runs that arrived only" in out
    assert "closest_median_m: over all runs" in out


def test_json_shape(capsys):
    status, out, _ = sim(capsys, "--scenario", "gaussian-position", "--scenario", "angled-lamp",
                         "--duration", 60, "--format", "json")
    assert status == 0
    doc = json.loads(out)
    assert set(doc) == {"runs", "summary"}
    assert len(doc["runs"]) == 10 and set(doc["summary"]) == {"gaussian-position", "angled-lamp"}
    for r in doc["runs"]:
        assert set(r) == RUN_KEYS
        assert isinstance(r["start"], list) and len(r["start"]) == 2
        if r["arrival_s"] is None:
            assert r["retention"] is None and r["crossing_s"] is None
        else:
            assert 0.0 <= r["retention"] <= 1.0
    s = doc["summary"]["angled-lamp"]
    assert s["runs"] == 5 and 0 <= s["reached"] <= 5
    assert [r["seed"] for r in doc["runs"][:5]] == [0, 1, 2, 3, 4]


def test_same_seed_same_bytes_other_seed_other_output(capsys):
    argv = ("--scenario", "light-profile", "--duration", 120, "--seed", 7, "--format", "json")
    a = sim(capsys, *argv)[1]
    b = sim(capsys, *argv)[1]
    assert a == b
    c = sim(capsys, "--scenario", "light-profile", "--duration", 120, "--seed", 8,
            "--format", "json")[1]
    assert c != a
    seeds = [r["seed"] for r in json.loads(c)["runs"]]
    assert seeds == [8, 9, 10, 11, 12]


def test_seeds_per_start(capsys):
    doc = json.loads(sim(capsys, "--scenario", "gaussian-position", "--seeds", 3,
                         "--duration", 10, "--format", "json")[1])
    assert [r["seed"] for r in doc["runs"]] == list(range(15))
    assert [tuple(r["start"]) for r in doc["runs"][:4]] == [(0.0, 0.0)] * 3 + [(0.0, 0.0)]


def test_out_writes_traces_and_summaries(tmp_path, capsys):
    out_dir = tmp_path / "study"
    status, out, _ = sim(capsys, "--scenario", "angled-lamp", "--duration", 60, "--out", out_dir)
    assert status == 0
    summary = json.loads((out_dir / "summary.json").read_text())
    assert (out_dir / "summary.txt").read_text() == out
    assert len(summary["runs"]) == 5
    for run in summary["runs"]:
        trace = out_dir / run["trace"]
        assert trace.read_text().startswith(HEADER)
        assert set(run) == RUN_KEYS | {"trace"}
    lamp = summary["scenarios"]["angled-lamp"]
    assert lamp["peak"] == [4.5, 5.0] and lamp["capture_radius_m"] == 1.0
    assert lamp["crossing_radius_m"] == 0.1 and lamp["arena"] == [0.0, 0.0, 6.0, 6.0]
    assert lamp["field"]["kind"] == "lamp" and lamp["field"]["beam_deg"] == 180.0
    assert summary["settings"]["duration_s"] == 60.0
    bins = lamp["action_bins"]
    assert len(bins["n"]) == 36 and sum(bins["n"]) > 0
    assert all(s is None or 0.0 <= s <= 1.0 for s in bins["share"])
    assert summary["summary"]["angled-lamp"]["runs"] == 5


def test_params_and_config(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text("epsilon = 0.3\nnoise = 0.5\ninterval = 2.0\n")
    doc = lambda *a: json.loads(sim(capsys, "--scenario", "gaussian-position",  # noqa: E731
                                    "--duration", 60, "--format", "json", *a)[1])
    base = doc()
    with_config = doc("--config", config)
    assert with_config != base
    assert doc("--config", config, "--param", "epsilon=0.3") == with_config
    assert doc("--param", "epsilon=0.3", "--param", "noise=0.5", "--param", "interval=2") \
        == with_config


@pytest.mark.parametrize("argv, message", [
    (["--scenario", "moon"], "unknown scenario 'moon'"),
    (["--param", "bogus=1"], "unknown setting 'bogus'"),
    (["--param", "epsilon"], "malformed"),
    (["--param", "epsilon=2"], "epsilon=2"),
    (["--param", "interval=0"], "interval=0"),
    (["--param", "decay=-1", "--scenario", "gaussian-position"], "decay"),
    (["--param", "profile=/no/such.csv", "--scenario", "light-profile"], "cannot read profile"),
    (["--config", "/no/such.toml"], "cannot read config"),
    (["--seeds", "0"], "--seeds"),
    (["--seeds", "many"], "not an integer"),
    (["--duration", "-5"], "--duration"),
    (["--duration", "nan"], "--duration"),
    (["--seed", "1.5"], "--seed"),
    (["--format", "xml"], "--format 'xml'"),
    (["--engine", "warp"], "--engine 'warp'"),
    (["--seeds"], "expected one argument"),
])
def test_usage_errors_are_one_line_and_exit_2(argv, message, capsys):
    status, out, err = sim(capsys, *argv)
    assert status == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("minitaxis sim: error: ")
    assert message in err


def test_bad_config_and_unwritable_out(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("epsilon = = 1\n")
    status, _, err = sim(capsys, "--config", bad)
    assert status == 2 and "not valid TOML" in err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    status, _, err = sim(capsys, "--duration", 1, "--out", blocker / "sub")
    assert status == 2 and "--out" in err


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit) as e:
        main(["sim", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for option in ("--scenario", "--seeds", "--duration", "--seed", "--param", "--config",
                   "--out", "--format", "--engine"):
        assert option in out
    for name in ("gaussian-orientation", "gaussian-position", "light-profile", "angled-lamp",
                 "p_active_to_passive", "turn_rate_max", "interval", "sensor_noise"):
        assert name in out


def test_no_progress_when_stderr_is_not_a_terminal(capsys):
    status, _, err = sim(capsys, "--scenario", "gaussian-position", "--duration", 5)
    assert status == 0 and err == ""


def test_a_users_profile_is_named_and_a_bad_one_is_a_usage_error(tmp_path, capsys):
    mine = tmp_path / "mine.csv"
    mine.write_text("distance_m,reading\n0.0,10\n0.5,8\n1.0,5\n2.0,1\n")
    status, out, _ = sim(capsys, "--scenario", "light-profile", "--duration", 5,
                         "--param", "profile=%s" % mine)
    assert status == 0
    assert out.startswith("light-profile: measured light profile from %s," % mine)
    assert "example" not in out.splitlines()[0]
    ring = tmp_path / "ring.csv"
    ring.write_text("distance_m,reading\n0.0,5\n0.3,9\n1.0,2\n")
    status, out, err = sim(capsys, "--scenario", "light-profile", "--param", "profile=%s" % ring)
    assert status == 2 and out == "" and err.count("\n") == 1
    assert str(ring) in err and "at distance 0.3 m" in err


def test_help_takes_scenarios_and_their_settings_from_sim_scenarios(capsys):
    from sim import scenarios as sc

    with pytest.raises(SystemExit):
        main(["sim", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for name in sc.NAMES:
        assert "%s %s; read " % (name, sc.DESCRIPTIONS[name]) in out
        for setting in sc.setting_names(name):
            assert setting in out
    from minitaxis.robot import SENSOR_OFFSET_M

    assert "read %g m ahead of the centre" % SENSOR_OFFSET_M in out


def test_a_reading_that_is_not_finite_is_one_line_exit_1_naming_the_run_as_compare(
        capsys, monkeypatch, tmp_path):
    # A room's sensor model that gave NaN ended sim in a traceback (compare said one line,
    # exit 1). The sensor is made to fail here: no shipped room's model can give NaN.
    import math

    from sim import world

    orig = world.SimSensor.read
    calls = []

    def read(self):
        calls.append(1)
        return math.nan if len(calls) > 3 else orig(self)

    monkeypatch.setattr(world.SimSensor, "read", read)
    argv = ["--scenario", "gaussian-orientation", "--seeds", "1", "--duration", "20",
            "--engine", "scalar"]
    status, out, err = sim(capsys, *argv, "--out", tmp_path / "out")
    assert status == 1 and out == "" and err.count("\n") == 1, err
    assert err.startswith("minitaxis sim: error: the run of learner in gaussian-orientation "
                          "from start 0 with seed 0: "), err
    assert "nan" in err and "Traceback" not in err
    assert not list((tmp_path / "out").glob("*.csv")) and not (tmp_path / "out" /
                                                               "summary.json").exists()
    calls.clear()
    compared = main(["compare", *argv, "--controller", "learner"])
    _, cerr = capsys.readouterr()
    assert compared == status and cerr == err.replace("minitaxis sim:", "minitaxis compare:")


def test_a_batch_run_that_fails_is_the_same_one_line_in_sim_as_in_compare(capsys,
                                                                          monkeypatch):
    # sim caught OSError and BadParameter only: the batch engine's RunFailed (a BadReading)
    # was a traceback.
    import numpy as np

    from sim import batch_world

    monkeypatch.setenv("MINITAXIS_KERNEL", "numpy")
    orig = batch_world.BatchSensor.read

    def read(self, world, normals):
        out = orig(self, world, normals).copy()
        out[1:2] = np.nan  # the second run's sensor fails
        return out

    monkeypatch.setattr(batch_world.BatchSensor, "read", read)
    argv = ["--scenario", "gaussian-orientation", "--seeds", "1", "--duration", "20",
            "--engine", "batch"]
    status, out, err = sim(capsys, *argv)
    assert status == 1 and out == "" and err.count("\n") == 1, err
    assert "the run of learner in gaussian-orientation from start 1 with seed 1" in err, err
    compared = main(["compare", *argv, "--controller", "learner"])
    _, cerr = capsys.readouterr()
    assert compared == status and cerr == err.replace("minitaxis sim:", "minitaxis compare:")
