"""The hostile cases of the crash-safety issue, one by one: one line, exit status 2, or the
documented behaviour (bounds, BOM, the spline's overshoot cap, strict traces)."""

import json
import subprocess
import sys

import pytest

from hal.serial_device import PtyDevice
from test_run_support import cli


def one_line_2(argv, capsys, expected):
    status, out, err = cli(argv, capsys)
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
    (["--param", "interval=1e-300"], "interval 1e-300 is too short: expected seconds >= 0.001"),
    (["--seeds", "9" * 26], "is too many: expected at most 100000 runs"),
    (["--seeds", "30000"], "runs: expected at most 100000"),
    (["--duration", "1e300"], "decisions a run: expected at most 10000000"),
    (["--out", ""], "--out '' is empty"),
    (["--config", ""], "--config '' is empty"),
    (["--config", "/dev/zero"], "config '/dev/zero' is not a regular file"),
])
def test_sim_refuses_in_one_line(argv, expected, capsys):
    one_line_2(["sim", "--duration", "3"] + argv, capsys, expected)


def test_a_config_that_is_not_utf8_or_not_plain_settings_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"epsilon = 0.2\n\xff\xfe\n")
    one_line_2(["sim", "--config", bad], capsys, "is not UTF-8 text: byte 14")
    bad.write_text("epsilon = nan\n")
    one_line_2(["sim", "--config", bad], capsys, "epsilon = nan is not finite")
    bad.write_text("interval = %s\n" % ("9" * 5000))
    one_line_2(["sim", "--config", bad], capsys, "holds a value Python cannot read")
    bad.write_text("epsilon = [0.1]\n")
    one_line_2(["sim", "--config", bad], capsys, "is a list")
    bad.write_bytes(b"\xef\xbb\xbfepsilon = 0.2\n")  # a BOM is fine
    status, _, err = cli(["sim", "--duration", "3", "--scenario", "gaussian-orientation",
                          "--config", bad, "--format", "json"], capsys)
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
def test_report_reads_a_trace_strictly(tmp_path, capsys, body, expected):
    path = tmp_path / "log.csv"
    path.write_text(TRACE + body)
    one_line_2(["report", path, "--peak", "1,1", "--out", tmp_path / "r"], capsys, expected)


def test_report_refuses_binary_files(tmp_path, capsys):
    path = tmp_path / "log.csv"
    path.write_bytes(TRACE.encode() + bytes(range(256)))
    one_line_2(["report", path, "--peak", "1,1"], capsys, "line 2 is malformed")
    path.write_bytes(bytes(range(256)))
    one_line_2(["report", path, "--peak", "1,1"], capsys, "is not a minitaxis trace")


def test_a_baud_rate_beyond_any_uart_is_one_line(capsys):
    with PtyDevice() as device:
        device.stream([1.0, 2.0], period_s=0.01, repeat=True)
        for baud in ("99999999999999999999", "\u00b2", "0"):
            one_line_2(["run", "--sensor", "serial:%s@%s" % (device.port, baud), "--drive",
                        "none", "--steps", 1], capsys, "baud rate %r is invalid" % baud)


def test_run_refuses_empty_paths_and_too_short_intervals(capsys):
    base = ["run", "--sensor", "tsl2591:emulated", "--drive", "none", "--steps", 1]
    one_line_2(base + ["--log", ""], capsys, "--log '' is empty")
    one_line_2(base + ["--checkpoint", ""], capsys, "--checkpoint '' is empty")
    one_line_2(base + ["--interval", "0.0001"], capsys, "--interval 0.0001 is too short")


def test_a_checkpoint_whose_learner_disagrees_with_its_run_is_refused(tmp_path, capsys):
    """A checkpoint may not say one epsilon in its run and hold a learner with another."""
    argv = ["run", "--sensor", "tsl2591:emulated", "--drive", "none", "--steps", 1,
            "--interval", "0.1", "--checkpoint", tmp_path / "ck.json"]
    assert cli(argv, capsys)[0] == 0
    data = json.loads((tmp_path / "ck.json").read_text())
    data["learner"]["params"]["epsilon"] = 0.9
    (tmp_path / "ck.json").write_text(json.dumps(data))
    one_line_2(argv + ["--resume"], capsys, "learner.params")


def test_huge_seeds_and_runs_are_refused_before_any_memory_grows():
    """The issue's case that grew memory until killed: refused at once, in a child process
    with its address space limited to 1 GiB."""
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30)); "
            "from minitaxis.cli import main; sys.exit(main(['sim', '--seeds', '9' * 26, "
            "'--duration', '1']))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "too many" in proc.stderr
