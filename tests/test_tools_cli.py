"""The command lines (the tools and the CLI's help) say what the docs say they do."""

import subprocess
import sys
from pathlib import Path

from sim import presets
from support import load_tool

ROOT = Path(__file__).resolve().parent.parent


def test_tune_all_defaults_are_the_budget_of_the_shipped_presets():
    # The study page says `python tools/tune_all.py` writes sim/data/presets.toml: its defaults
    # (the tuning suite's) must be the budget recorded at the top of that file (it once
    # defaulted to 80 trials where the file was written with 100).
    budget = presets._read_toml(presets.PRESETS_PATH)
    tune_all = load_tool("tune_all")
    args = tune_all.build_parser().parse_args([])
    suite = tune_all.load_suite(args)
    assert (suite["trials"], suite["seeds"], suite["seed"], suite["duration"],
            suite["objective"], suite["min_reach"], suite["min_retention"], suite["starts"],
            suite["top"], suite["validation_seeds"], suite["validation_seed"]) == (
        budget["trials"], budget["seeds_per_start"], budget["tuning_seed"], budget["duration_s"],
        budget["objective"], budget["min_reach"], budget["min_retention"], budget["starts"],
        budget["top"], budget["validation_seeds"], budget["validation_seed"])
    assert budget["suite"] == "sim/data/tuning-suite.toml"
    assert "A SMALLER BUDGET" not in open(presets.PRESETS_PATH, encoding="utf-8").read()


def run_tool(name, *argv):
    return subprocess.run([sys.executable, str(ROOT / "tools" / (name + ".py"))] + list(argv),
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=str(ROOT))


def test_action_share_help_explains_its_input_and_exits_0():
    proc = run_tool("action_share", "--help")
    assert proc.returncode == 0, proc.stderr
    assert "summary.json" in proc.stdout and "minitaxis sim" in proc.stdout
    assert proc.stderr == ""


def test_action_share_still_refuses_a_missing_file_in_one_line():
    proc = run_tool("action_share", "no-such-dir/summary.json")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "no-such-dir/summary.json" in proc.stderr


def test_bench_help_names_no_issue_number():
    proc = run_tool("bench", "--help")
    assert proc.returncode == 0, proc.stderr
    assert "issue" not in proc.stdout.lower()


def test_param_help_points_at_a_help_that_lists_the_names():
    # `run --help` and `twin --help` once sent the user to the README for the setting names;
    # they point at `sim --help`, which lists every one of them.
    for command in ("run", "twin"):
        proc = subprocess.run([sys.executable, "-c", "import sys; from minitaxis.cli import main; "
                               "sys.exit(main())", command, "--help"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, cwd=str(ROOT))
        assert proc.returncode == 0, proc.stderr
        text = " ".join(proc.stdout.split())
        assert "the README" not in text and "`minitaxis sim --help` lists the names" in text
    sim = subprocess.run([sys.executable, "-c", "import sys; from minitaxis.cli import main; "
                          "sys.exit(main())", "sim", "--help"], stdout=subprocess.PIPE,
                         text=True, cwd=str(ROOT)).stdout
    assert "settings for --param / --config:" in sim and "sensor_offset" in sim


def test_space_syntax_names_the_int_scale_in_usage_and_error():
    # The tuning page documents --space NAME=LO:HI[:log|int]; the usage line and the error for a
    # malformed --space once left ':int' out.
    import pytest

    from minitaxis.errors import BadParameter
    from sim import tune

    with pytest.raises(BadParameter, match=r"expected NAME=LO:HI\[:log\|int\]"):
        tune.parse_space("interval")
    assert tune.parse_space("filter_window=1:4:int").scale == "int"
    usage = subprocess.run([sys.executable, "-c", "import sys; from minitaxis.cli import main; "
                            "sys.exit(main())", "tune", "--help"], stdout=subprocess.PIPE,
                           text=True, cwd=str(ROOT)).stdout
    assert "[--space NAME=LO:HI[:log|int]]" in usage


def test_swarm_study_checks_its_options_and_its_directory_before_anything(tmp_path):
    # --robots x or '' was a traceback; --robots 0, --trials 0, --duration nan failed in the
    # first tune process (exit 1) after the directories were made; an --out that is a file
    # was a traceback; a study continued with another budget reused the old cells silently;
    # a torn evaluation JSON was a traceback on resume.
    import json

    (tmp_path / "file").write_text("mine")
    small = ["--trials", "1", "--tune-seeds", "1", "--eval-seeds", "1", "--duration", "20"]
    for argv, expected in [
            (["--robots", "x"], "--robots 'x' is not an integer"),
            (["--robots", ""], "--robots '' is not an integer"),
            (["--robots", "2,65"], "robots=65 is invalid"),
            (["--robots", "0"], "--robots '0' is out of range"),
            (["--trials", "0"], "--trials '0' is out of range"),
            (["--duration", "nan"], "--duration nan is invalid"),
            (["--out", str(tmp_path / "file")], "is not a directory")]:
        out = tmp_path / "new"
        proc = run_tool("swarm_study", "--out", str(out), "--robots", "1", *small, *argv)
        assert proc.returncode == 2, (argv, proc.stderr)
        assert expected in proc.stderr and proc.stderr.count("\n") == 1, (argv, proc.stderr)
        assert not out.exists() and (tmp_path / "file").read_text() == "mine"
    study = tmp_path / "study"
    (study / "cells").mkdir(parents=True)
    (study / "eval").mkdir()
    (study / "cells" / "learner-n1-none.toml").write_text("")
    proc = run_tool("swarm_study", "--out", str(study), "--robots", "1", *small)
    assert proc.returncode == 2 and "holds results without study.json" in proc.stderr
    (study / "study.json").write_text(json.dumps(
        {"trials": 1, "tune_seeds": 1, "eval_seeds": 1, "duration": 20.0, "engine": "batch"}))
    proc = run_tool("swarm_study", "--out", str(study), "--robots", "1", *small[:-2],
                    "--duration", "40")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "made with other options: --duration 20.0 (this run: 40.0)" in proc.stderr
    (study / "eval" / "learner-n1-none.json").write_text("{")
    proc = run_tool("swarm_study", "--out", str(study), "--robots", "1", *small)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "is not valid JSON" in proc.stderr and "remove it" in proc.stderr
