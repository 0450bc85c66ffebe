"""What a new user met first: profile's help, flat and rising profiles, tune's labels.

The twin's last line and its stop within a second are in ``test_twin_stop.py``.
"""

import subprocess
import sys

import pytest

from minitaxis.cli import main

MAIN = "import sys; from minitaxis.cli import main; sys.exit(main(sys.argv[1:]))"


def cli(*argv, stdin=None, cwd=None):
    return subprocess.run([sys.executable, "-c", MAIN] + [str(a) for a in argv], input=stdin,
                          capture_output=True, text=True, timeout=300, cwd=cwd)


def help_of(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    return capsys.readouterr().out


def test_profile_help_shows_only_what_profile_uses(capsys):
    text = help_of("profile", capsys)
    for unused in ("--hazards", "--odom-timeout", "create3"):
        assert unused not in text, unused
    for used in ("--sensor", "--gain", "--field", "--domain-id", "--transport",
                 "--max-reading-age", "ros:TOPIC"):
        assert used in text, used
    assert "--odom-timeout" in help_of("run", capsys)  # run still has them


def test_profile_warns_in_one_line_when_the_recorded_profile_is_flat(tmp_path):
    out = tmp_path / "flat.csv"
    result = cli("profile", "--sensor", "tsl2591:emulated=200", "--distances", "0,1,2",
                 "--readings", 2, "--out", out, stdin="\n\n\n")
    assert result.returncode == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if "warning" in line]
    assert warnings == ["minitaxis profile: warning: the recorded profile is flat: every "
                        "distance reads 200.018, so the light gives no gradient to follow (a "
                        "constant sensor, such as tsl2591:emulated=V, reads V everywhere)"]
    assert out.exists()  # a warning, not a refusal


@pytest.mark.parametrize("rows, expected", [
    ("0,5\n1,5\n2,5\n", "is flat: every distance reads 5,"),
    ("0,10\n1,8\n2,9\n3,2\n", "rises with distance at 1 of its 3 steps (first from 8 at 1 m to "
                              "9 at 2 m)"),
])
def test_sim_warns_in_one_line_about_a_flat_or_rising_profile(tmp_path, rows, expected):
    path = tmp_path / "p.csv"
    path.write_text("distance_m,reading\n" + rows)
    result = cli("sim", "--scenario", "light-profile", "--param", "profile=%s" % path,
                 "--duration", 20)
    assert result.returncode == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and expected in warnings[0], result.stderr
    assert warnings[0].startswith("minitaxis sim: warning: light-profile: the profile %s "
                                  % path.name)


def test_the_shipped_example_profile_draws_no_warning():
    result = cli("sim", "--scenario", "light-profile", "--duration", 20)
    assert result.returncode == 0 and "warning" not in result.stderr, result.stderr


def test_profile_warns_before_the_fit_when_a_mean_rises():
    from sim.profile import shape_warning

    assert shape_warning([0, 1, 2], [3.0, 2.0, 1.0]) is None
    assert shape_warning([0, 1, 2], [3.0, 3.0, 1.0]) is None  # a flat top is no rise
    assert "at 2 of its 3 steps" in shape_warning([0, 1, 2, 3], [4.0, 4.5, 1.0, 1.5])


def test_tune_labels_its_headline_and_its_score_column():
    from minitaxis.cli.tune_cmd import format_table

    doc = {"controller": "run-tumble", "study": "s", "trials_complete": 1,
           "trials_this_call": 1, "seconds_this_call": 0.1,
           "study_settings": {"scenarios": [["gaussian-orientation", {}]], "seeds": 1,
                              "seed": 1, "duration_s": 100.0, "starts": "listed",
                              "objective": "reach-retention", "min_reach": 0.0,
                              "min_retention": 0.0,
                              "space": [["active_speed", 0.05, 0.306, "linear"]]},
           "best": {"trial": 0, "score": 0.999348, "tuned": {"active_speed": 0.1},
                    "feasible": True, "violation": 0.0,
                    "scenarios": {"gaussian-orientation": {
                        "runs": 5, "reached": 5, "retention_median": 1.0,
                        "arrival_median_s": 65.2, "score": 1.0}}}}
    lines = format_table(doc).splitlines()
    assert lines[2] == ("best: trial 0, objective 0.9993 = mean of the scenarios' reach x "
                        "retention below - 0.001 x mean arrival median / duration")
    assert lines[4].split()[-3:] == ["reach", "x", "retention"]
    assert lines[5].split()[-1] == "1.0000"
    # the arrival objective says its unit, its bounds, and when no trial met them
    doc["study_settings"].update(objective="arrival", min_reach=0.95, min_retention=0.9)
    doc["best"].update(score=65.2, feasible=False, violation=0.05)
    assert format_table(doc).splitlines()[2] == (
        "best: trial 0, objective 65.2 s = mean of the scenarios' arrival medians below, "
        "subject to reach >= 0.95 and retention >= 0.9 in each: INFEASIBLE, no trial met "
        "them (this one misses by 0.050)")
