"""The hostile cases of the crash-safety issue, one by one: one line, exit status 2, or the
documented behaviour (bounds, BOM, the spline's overshoot cap, strict traces)."""

import json
import os
import re
import subprocess
import sys

import pytest

from hal.emulated_serial import PtyDevice


def one_line_2(argv, cli, expected):
    status, out, err = cli(*argv)
    assert status == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert expected in err, err
    return err


@pytest.mark.parametrize("argv,expected", [
    (["--param", "noise=1e308"], "noise=1e+308"),
    (["--scenario", "angled-lamp", "--param", "spread_far=1e-308"],
     "spread_far=1e-308 is too small"),
    (["--scenario", "angled-lamp", "--param", "ambient=1.7e308", "--param", "amplitude=1.7e308"],
     "ambient + amplitude"),
    (["--scenario", "angled-lamp", "--param", "sensor_noise=1e308"], "sensor_noise=1e+308"),
    (["--scenario", "angled-lamp", "--param", "quantum=1e-308"], "quantum=1e-308"),
    (["--param", "epsilon=" + "9" * 400], "(400 characters)' is out of range"),
    (["--param", "interval=1e-300"],
     "interval=1e-300 is out of range: expected seconds, 0.001 <= x <= 86400 (a day)"),
    (["--seeds", "9" * 26], "is too many: expected at most 100000 runs"),
    (["--seeds", "30000"], "runs: expected at most 100000"),
    (["--duration", "1e300"], "decisions a run: expected at most 10000000"),
    (["--out", ""], "--out '' is empty"),
    (["--config", ""], "--config '' is empty"),
    (["--config", "/dev/zero"], "config '/dev/zero' is not a regular file"),
])
def test_sim_refuses_in_one_line(argv, expected, cli):
    one_line_2(["sim", "--duration", "3"] + argv, cli, expected)


def test_a_config_that_is_not_utf8_or_not_plain_settings_is_one_line(tmp_path, cli):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"epsilon = 0.2\n\xff\xfe\n")
    one_line_2(["sim", "--config", bad], cli, "is not UTF-8 text: byte 14")
    bad.write_text("epsilon = nan\n")
    one_line_2(["sim", "--config", bad], cli, "epsilon=nan is invalid: expected a finite number")
    bad.write_text("interval = %s\n" % ("9" * 5000))
    one_line_2(["sim", "--config", bad], cli, "holds a value Python cannot read")
    bad.write_text("epsilon = [0.1]\n")
    one_line_2(["sim", "--config", bad], cli, "is a list")
    bad.write_bytes(b"\xef\xbb\xbfepsilon = 0.2\n")  # a BOM is fine
    status, _, err = cli("sim", "--duration", "3", "--scenario", "gaussian-orientation",
                         "--config", bad, "--format", "json")
    assert status == 0, err


def test_a_profile_saved_by_a_spreadsheet_with_a_bom_is_accepted(tmp_path):
    from sim.profile import load_profile

    path = tmp_path / "p.csv"
    path.write_bytes(b"\xef\xbb\xbfdistance_m,reading\r\n0,50\r\n0.5,30\r\n1.5,5\r\n")
    assert load_profile(str(path)).readings == (50.0, 30.0, 5.0)


def test_profiles_that_overflow_or_are_not_files_are_refused_naming_them(tmp_path):
    from minitaxis.errors import BadParameter
    from sim.profile import load_profile

    path = tmp_path / "big.csv"
    path.write_text("distance_m,reading\n0,1.7e308\n1,1e308\n2,0\n")
    with pytest.raises(BadParameter, match="overflow"):
        load_profile(str(path))
    with pytest.raises(BadParameter, match="not a regular file"):
        load_profile("/dev/zero")


def test_the_spline_is_capped_at_the_first_reading():
    """The overshoot rule: a flat top's cubic bulge is capped; a profile needing no cap is
    exactly its spline."""
    import numpy as np

    from sim.profile import ProfileCurve

    flat = ProfileCurve([0.0, 0.2, 1.0], [5.0, 5.0, 2.0])
    assert flat.overshoot > 0.0
    grid = [i / 1000 for i in range(1001)]
    assert max(flat(d) for d in grid) == 5.0
    assert float(np.max(flat.evaluate(np.array(grid)))) == 5.0
    falling = ProfileCurve([0.0, 0.5, 1.0, 2.0], [10.0, 8.0, 4.0, 1.0])
    assert falling.overshoot == 0.0 and falling._cap is None


TRACE = "t,x,y,heading,reading,phase,state,action,reward,hazard\n"


@pytest.mark.parametrize("body,expected", [
    ("0.000000,0.0,0.0,0.0,1.0,0,0,0,0.0,\n1e400,1.0,1.0,0.0,1.0,0,0,0,0.0,\n",
     "t '1e400' is not finite"),
    ("0.000000,0.0,0.0,0.0,1.0,0,0,0,0.0,\n0.000000,1.0,1.0,0.0,1.0,0,0,0,0.0,\n",
     "expected strictly increasing time"),
    ("0.000000,0.0,0.0,0.0,nan,0,0,0,0.0,\n", "reading 'nan' is not finite"),
    ("0.000000,0.0,0.0,0.0,1.0,7,0,0,0.0,\n", "phase '7' is invalid"),
])
def test_report_reads_a_trace_strictly(tmp_path, cli, body, expected):
    path = tmp_path / "log.csv"
    path.write_text(TRACE + body)
    one_line_2(["report", path, "--peak", "1,1", "--out", tmp_path / "r"], cli, expected)


def test_report_refuses_binary_files(tmp_path, cli):
    path = tmp_path / "log.csv"
    path.write_bytes(TRACE.encode() + bytes(range(256)))
    one_line_2(["report", path, "--peak", "1,1"], cli, "line 2 is malformed")
    path.write_bytes(bytes(range(256)))
    one_line_2(["report", path, "--peak", "1,1"], cli, "is not a minitaxis trace")


def test_a_baud_rate_beyond_any_uart_is_one_line(cli):
    with PtyDevice() as device:
        device.stream([1.0, 2.0], period_s=0.01, repeat=True)
        for baud in ("99999999999999999999", "\u00b2", "0"):
            one_line_2(["run", "--sensor", "serial:%s@%s" % (device.port, baud), "--drive",
                        "none", "--steps", 1], cli, "baud rate %r is invalid" % baud)


def test_run_refuses_empty_paths_and_too_short_intervals(cli):
    base = ["run", "--sensor", "tsl2591:emulated", "--drive", "none", "--steps", 1]
    one_line_2(base + ["--log", ""], cli, "--log '' is empty")
    one_line_2(base + ["--checkpoint", ""], cli, "--checkpoint '' is empty")
    one_line_2(base + ["--interval", "0.0001"], cli,
               "--interval 0.0001 is out of range: expected seconds, 0.001 <= x")


def test_a_checkpoint_whose_learner_disagrees_with_its_run_is_refused(tmp_path, cli):
    """A checkpoint may not say one epsilon in its run and hold a learner with another."""
    argv = ["run", "--sensor", "tsl2591:emulated", "--drive", "none", "--steps", 1,
            "--interval", "0.1", "--checkpoint", tmp_path / "ck.json"]
    assert cli(*argv)[0] == 0
    data = json.loads((tmp_path / "ck.json").read_text())
    data["controller"]["state"]["params"]["epsilon"] = 0.9
    (tmp_path / "ck.json").write_text(json.dumps(data))
    one_line_2(argv + ["--resume"], cli, "disagree with run.settings (epsilon: state 0.9")


def test_huge_seeds_and_runs_are_refused_before_any_memory_grows():
    """The issue's case that grew memory until killed: refused at once, in a child process
    with its address space limited to 1 GiB."""
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "
            "from minitaxis.cli import main; sys.exit(main(['sim', '--seeds', '9' * 26, "
            "'--duration', '1']))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "too many" in proc.stderr


# ----- the gaps closed after the merge ----------------------------------------------------------

def _settable(name, setting):
    from sim import scenarios as sc

    return setting in sc.setting_names(name)


@pytest.mark.parametrize("setting,value", [("sensor_noise", 1e308), ("quantum", 1e-308)])
def test_every_scenario_refuses_readings_that_overflow_where_it_is_built(setting, value):
    """The overflow check runs in the scenario itself (every command builds its scenarios
    there), under the current setting names: skipping it lets these through."""
    from minitaxis.errors import BadParameter
    from sim import scenarios as sc

    names = [n for n in sc.NAMES if _settable(n, setting)]
    assert names  # the setting still exists under this name
    for name in names:
        with pytest.raises(BadParameter, match=re.escape("%s=%r" % (setting, value))):
            sc.scenario(name, **{setting: value})
        sc.scenario(name, **{setting: 0.5})  # an ordinary value is fine


@pytest.mark.parametrize("param,expected", [
    ("sensor_noise=1e308", "sensor_noise=1e+308"), ("quantum=1e-308", "quantum=1e-308"),
    ("spread_far=1e-308", "spread_far=1e-308 is too small"),
])
def test_twin_validates_its_scenario_settings_as_sim_does(param, expected, cli):
    one_line_2(["twin", "--scenario", "angled-lamp", "--param", param, "--duration", "0.1"],
               cli, expected)


def test_compare_bootstrap_has_a_documented_upper_bound(capsys, cli):
    from minitaxis.cli.compare_cmd import MAX_BOOTSTRAP

    one_line_2(["compare", "--duration", "3", "--scenario", "gaussian-orientation",
                "--bootstrap", MAX_BOOTSTRAP + 1], cli,
               "--bootstrap '%d' is too many: expected at most %d" % (MAX_BOOTSTRAP + 1,
                                                                       MAX_BOOTSTRAP))
    with pytest.raises(SystemExit):
        cli("compare", "--help")
    assert "1 to %d" % MAX_BOOTSTRAP in capsys.readouterr().out.replace("\n", " ") \
        .replace("  ", " ")


@pytest.mark.parametrize("key,value,expected", [
    ("capture_radius_m", 1e300, "scenario gaussian-orientation"),
    ("crossing_radius_m", -1, "scenario gaussian-orientation"),
    ("capture_radius_m", "x", "scenario gaussian-orientation"),
    ("peak", [1e400, 0], "Infinity is not a number JSON can hold"),  # the strict reader's
    ("peak", [0, 0, 0], "scenario gaussian-orientation")])
def test_report_bounds_what_summary_json_says(tmp_path, cli, key, value, expected):
    """A radius (or peak) from summary.json beyond what the figures draw is one line, not a
    hang in matplotlib."""
    out = tmp_path / "s"
    status, _, err = cli("sim", "--duration", "3", "--scenario", "gaussian-orientation", "--seeds",
                         1, "--out", out)
    assert status == 0, err
    doc = json.loads((out / "summary.json").read_text())
    doc["scenarios"]["gaussian-orientation"][key] = value
    (out / "summary.json").write_text(json.dumps(doc))
    one_line_2(["report", out, "--out", tmp_path / "r"], cli, expected)


def test_a_presets_file_of_garbage_is_one_line(tmp_path, cli):
    bad = tmp_path / "p.toml"
    for data, expected in ((bytes(range(256)), "is not UTF-8 text"),
                           (b"[learner]\nepsilon = " + b"9" * 5000 + b"\n", "cannot read"),
                           (b"a = " + b"[" * 5000, "not valid TOML")):
        bad.write_bytes(data)
        one_line_2(["compare", "--duration", "3", "--scenario", "gaussian-orientation",
                    "--presets", bad], cli, expected)
    one_line_2(["compare", "--duration", "3", "--presets", "/dev/zero"], cli,
               "not a regular file")


def test_tune_refuses_what_its_storage_cannot_hold(tmp_path, cli):
    base = ["tune", "--trials", 1, "--seeds", 1, "--duration", 3, "--scenario",
            "gaussian-orientation", "--storage", "sqlite:///%s" % (tmp_path / "t.db")]
    one_line_2(base + ["--study", "caf\udce9"], cli, "--study 'caf\\udce9' is invalid")
    one_line_2(base + ["--study", " "], cli, "is invalid")
    # Optuna's sampler takes [0, 2**32): a tuning seed beyond it is folded there
    status, out, err = cli(*base + ["--seed", str(2 ** 40), "--study", "big"])
    assert status == 0 and "Traceback" not in err, err
    # below the tuning seeds (the evaluation seeds 0 to 99999) or beyond 2**62: refused
    for seed in ("-1", str(2 ** 62 + 1)):
        one_line_2(base + ["--seed", seed], cli, "--seed %s is invalid: expected a tuning seed"
                   % seed)


def test_profile_and_ros_commands_refuse_bad_values_in_one_line(tmp_path, cli):
    one_line_2(["profile", "--sensor", "tsl2591:emulated=200", "--distances", "0,1,2",
                "--out", "", "--every", "0.001"], cli, "--out '' is empty")
    for command in (["twin", "--duration", "0.1"],
                    ["publish-light", "--sensor", "tsl2591:emulated", "--duration", "0.1"]):
        one_line_2(command + ["--domain-id", "9" * 20], cli, "is invalid: expected an integer")
    one_line_2(["publish-light", "--sensor", "tsl2591:emulated", "--rate", "1e-300"], cli,
               "--rate 1e-300 is invalid: expected 0.01 <= HZ <= 200")


def test_profile_never_replaces_a_device_or_a_pipe(tmp_path, cli):
    """The profile is written by renaming a temporary file over --out: over a device (as
    root, /dev/null) or a pipe that would replace it, so such an --out is refused."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    one_line_2(["profile", "--sensor", "tsl2591:emulated=200", "--distances", "0,1,2",
                "--out", fifo, "--every", "0.001"], cli, "is not a regular file")
    assert not fifo.is_file() and fifo.is_fifo()


def test_profile_prints_a_name_that_is_not_utf8(tmp_path, cli, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, out, err = cli("profile", "--sensor", "tsl2591:emulated=200", "--distances", "0,1,2",
                           "--readings", 1, "--every", "0.001", "--out", "p\udcff.csv")
    assert status == 0, err
    assert "wrote p\\xff.csv" in out and (tmp_path / "p\udcff.csv").exists()


def test_twin_refuses_a_record_that_is_not_a_regular_file(cli, monkeypatch):
    """--record on /dev/full: refused before the twin serves (the record is an output like
    a run's log: a regular file of its own). (The in-memory transport stands in for DDS.)"""
    from hal.ros2 import contract, transport

    real = transport.open_transport
    monkeypatch.setattr(transport, "open_transport",
                        lambda kind, domain, needs, required=None:
                        real(contract.MEMORY, domain, needs, required))
    status, out, err = cli("twin", "--scenario", "gaussian-orientation", "--duration", "0.1",
                           "--record", "/dev/full")
    assert status == 2, err
    assert err.splitlines() == ["minitaxis twin: error: --record '/dev/full' is a character "
                                "device: expected a regular file"]


def test_a_second_run_on_a_live_runs_checkpoint_names_the_holder(tmp_path, cli):
    """Without --resume, the checkpoint "exists" message says to remove it: never of the
    checkpoint of a run still going; that one names the holder instead."""
    from minitaxis import checkpoint

    ck = tmp_path / "ck.json"
    argv = ["run", "--sensor", "tsl2591:emulated", "--drive", "none", "--steps", 1,
            "--interval", "0.1", "--checkpoint", ck]
    assert cli(*argv)[0] == 0
    held = checkpoint.Lock(str(ck), "checkpoint")  # a live run's lock (another description)
    try:
        one_line_2(argv, cli, "is in use by another run (PID %d" % os.getpid())
    finally:
        held.release()
    one_line_2(argv, cli, "exists: pass --resume")
    assert not (tmp_path / "ck.json.lock").exists()
