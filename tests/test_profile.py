"""``minitaxis profile``: a light profile recorded from the emulated TSL2591 and from a serial
device on a pseudo-terminal, Enter fed on stdin per distance; noisy readings, Ctrl-C and SIGTERM
halfway, bad input; every written file loads in the simulator."""

import io
import os
import signal
import subprocess
import time

import pytest
from hypothesis import given, strategies as st

from hal.emulated_tsl2591 import EmulatedTSL2591, VirtualClock
from hal.emulated_serial import PtyDevice
from hal.tsl2591 import TSL2591
from minitaxis.cli import main
from minitaxis.cli.profile_cmd import non_increasing_fit, record
from sim.profile import load_profile
from run_support import CLI

DEADLINE_S = 30.0  # only a hung child gets near it


def sim_accepts(path, capsys):
    """``minitaxis sim --scenario light-profile --param profile=PATH`` runs (exit 0)."""
    status = main(["sim", "--scenario", "light-profile", "--param", "profile=%s" % path,
                   "--seeds", "1", "--duration", "30"])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "reached" in out


# ----- the rule for noise ----------------------------------------------------------------

def test_a_falling_profile_is_written_unchanged_and_a_rise_is_pooled():
    assert non_increasing_fit([5.0, 4.0, 4.0, 1.0]) == [5.0, 4.0, 4.0, 1.0]
    assert non_increasing_fit([5.0, 3.0, 4.0, 1.0]) == [5.0, 3.5, 3.5, 1.0]
    assert non_increasing_fit([3.0, 1.0, 2.0, 6.0]) == [3.0, 3.0, 3.0, 3.0]  # pooled to the top
    assert non_increasing_fit([1.0]) == [1.0]


@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=30))
def test_the_fit_never_rises_keeps_the_total_and_is_nearest(values):
    fit = non_increasing_fit(values)
    assert len(fit) == len(values)
    assert all(b <= a for a, b in zip(fit, fit[1:]))
    assert sum(fit) == pytest.approx(sum(values), rel=1e-9, abs=1e-6)
    if all(b <= a for a, b in zip(values, values[1:])):
        assert fit == [float(v) for v in values]
    # no other non-increasing sequence of these shifted values is nearer (least squares)
    sq = sum((f - v) ** 2 for f, v in zip(fit, values))
    flat = [sum(values) / len(values)] * len(values)
    assert sq <= sum((f - v) ** 2 for f, v in zip(flat, values)) * (1 + 1e-9) + 1e-6


# ----- the emulated TSL2591 ------------------------------------------------------------------

def test_record_from_the_emulated_tsl2591_with_noise_that_rises(tmp_path, capsys):
    """The real driver against the register-level chip; 'moving the sensor' sets the chip's
    light; the 1.0 m mean lies above the 0.5 m one (a reflection, say) and is pooled."""
    clock = VirtualClock()
    chip = EmulatedTSL2591(illuminance=0.0, clock=clock)
    sensor = TSL2591(chip, clock=clock, gain=25, integration_ms=100)
    lux = {0.0: 400.0, 0.5: 150.0, 1.0: 170.0, 2.0: 20.0}
    moved = []

    def wait(k, d):
        moved.append(d)
        chip.illuminance = lux[d]

    err = io.StringIO()
    points = record(sensor, list(lux), 4, wait, err, [], "lux")
    assert moved == list(lux) and [p.distance for p in points] == list(lux)
    means = [p.stats["mean"] for p in points]
    for m, want in zip(means, lux.values()):
        assert m == pytest.approx(want, rel=0.01)
    lines = err.getvalue().splitlines()
    assert len(lines) == 4 and len({l.index("mean") for l in lines}) == 1  # aligned
    fit = non_increasing_fit(means)
    assert fit[1] == fit[2] == pytest.approx((means[1] + means[2]) / 2)
    assert fit[0] == means[0] and fit[3] == means[3]


def test_the_cli_records_the_emulated_chip_with_enter_on_stdin(tmp_path, capsys, monkeypatch):
    out = tmp_path / "flat.csv"
    monkeypatch.setattr("sys.stdin", io.StringIO("\n\n\n"))
    status = main(["profile", "--sensor", "tsl2591:emulated=50", "--distances", "0,0.5,1.5",
                   "--readings", "2", "--out", str(out)])
    stdout, stderr = capsys.readouterr()
    assert status == 0, stderr
    assert stderr.count("then press Enter") == 3
    assert "put the sensor at the brightest spot (0 m)" in stderr
    assert "put the sensor 1.5 m from the brightest spot" in stderr
    table = stdout.splitlines()
    assert table[0].split() == ["distance_m", "n", "mean", "sd", "spread", "written"]
    assert len({len(l) for l in table[:4]}) == 1  # the columns line up
    assert "wrote %s: 3 distances, 2 readings each" % out in stdout
    curve = load_profile(str(out))
    assert curve.distances == (0.0, 0.5, 1.5)
    assert all(r == pytest.approx(50.0, rel=0.01) for r in curve.readings)
    sim_accepts(out, capsys)


def test_every_records_without_a_keyboard(tmp_path, capsys, monkeypatch):
    out = tmp_path / "every.csv"
    monkeypatch.setattr("sys.stdin", io.StringIO(""))  # no keyboard at all
    status = main(["profile", "--sensor", "tsl2591:emulated=80", "--distances", "0,1,2",
                   "--readings", "1", "--every", "0.01", "--out", str(out)])
    stderr = capsys.readouterr()[1]
    assert status == 0, stderr
    assert stderr.count("reading in 0.01 s") == 3 and "Enter" not in stderr
    assert len(load_profile(str(out)).distances) == 3


def test_stdin_closing_early_writes_nothing(tmp_path, capsys, monkeypatch):
    out = tmp_path / "early.csv"
    monkeypatch.setattr("sys.stdin", io.StringIO("\n"))  # Enter once, then end of input
    status = main(["profile", "--sensor", "tsl2591:emulated=50", "--distances", "0,1,2",
                   "--readings", "1", "--out", str(out)])
    err = capsys.readouterr()[1]
    assert status == 2
    last = err.splitlines()[-1]
    assert "stdin closed before distance 1 m (2 of 3): nothing written" in last
    assert "--every S" in last and not out.exists()


@pytest.mark.parametrize("argv, word", [
    (["--distances", "0,x,1"], "--distances '0,x,1': 'x' is not a number of metres"),
    (["--distances", "0,1"], "has 2 points: expected at least 3"),
    (["--distances", "0,2,1"], "expected strictly increasing"),
    (["--distances=-1,0,1"], "expected distances >= 0"),
    (["--distances", "0,1,inf"], "non-finite"),
    (["--distances", "0,1,2", "--readings", "0"], "--readings '0' is out of range"),
    (["--distances", "0,1,2", "--readings", "many"], "--readings 'many' is not an integer"),
    (["--distances", "0,1,2", "--every", "-1"], "--every -1.0 is out of range"),
    (["--distances", "0,1,2", "--every", "1e300"], "--every 1e+300 is out of range"),
    (["--distances", "0,1,2", "--sensor", "lamp"], "sensor 'lamp' is unknown"),
    (["--distances", "0,1,2", "--out", "/nonexistent-dir/p.csv"], "does not exist"),
    (["--out", "x.csv"], "--distances"),  # missing
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, word):
    full = ["profile", "--sensor", "tsl2591:emulated=50", "--out", str(tmp_path / "p.csv")]
    try:
        status = main(full + argv)
    except SystemExit as e:  # argparse's own errors (a missing option)
        status = e.code
    err = capsys.readouterr()[1]
    assert status == 2
    assert word in err and err.count("\n") == 1, err
    assert not (tmp_path / "p.csv").exists()


def test_out_may_not_be_a_directory(tmp_path, capsys):
    status = main(["profile", "--sensor", "tsl2591:emulated", "--distances", "0,1,2",
                   "--out", str(tmp_path)])
    err = capsys.readouterr()[1]
    assert status == 2 and "is a directory" in err and err.count("\n") == 1


# ----- a serial device on a pseudo-terminal, in a child process -------------------------------

LEVELS = (100.0, 60.0, 30.0, 33.0, 10.0)  # 1.5 m reads above 1.0 m: a rise to pool
NOISE = (-0.5, 0.25, 0.5, -0.25, 0.0)


def start(device, out_path, distances="0,0.5,1,1.5,2.5", readings=5):
    argv = CLI + ["profile", "--sensor", "serial:%s@9600" % device.port, "--distances",
                  distances, "--readings", str(readings), "--out", str(out_path)]
    return subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def next_prompt(proc):
    """Read the child's stderr up to its next prompt; the prompt's distance index (0-based)."""
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        assert line, "the child ended before prompting"
        if line.startswith("distance "):
            return int(line.split()[1]) - 1
    raise AssertionError("no prompt")


def place(device, level):
    """'Move the sensor': the device now prints noisy readings around ``level``."""
    device.stream([level + e for e in NOISE], period_s=0.004, fmt="%.3f", repeat=True)
    time.sleep(0.05)  # a few lines at the new place are buffered before Enter


def finish(proc):
    try:
        out, err = proc.communicate(timeout=DEADLINE_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, out, err


def test_a_serial_sensor_profile_with_noise_is_pooled_and_loads(tmp_path, capsys):
    path = tmp_path / "serial.csv"
    with PtyDevice() as device:
        device.stream([999.0], period_s=0.004, fmt="%.3f", repeat=True)
        proc = start(device, path)
        for k, level in enumerate(LEVELS):
            assert next_prompt(proc) == k
            place(device, level)
            proc.stdin.write("\n")
            proc.stdin.flush()
        status, out, err = finish(proc)
    assert status == 0, err
    assert "2 means pooled" in out
    pooled = [l for l in out.splitlines() if l.endswith("pooled")]
    assert [l.split()[0] for l in pooled] == ["1.000", "1.500"]
    curve = load_profile(str(path))
    assert curve.distances == (0.0, 0.5, 1.0, 1.5, 2.5)
    r = curve.readings
    assert r[2] == r[3] and 30.0 < r[2] < 33.0  # the rise averaged away
    for got, level in ((r[0], 100.0), (r[1], 60.0), (r[4], 10.0)):
        assert abs(got - level) <= 0.5  # the means of the noisy readings
    text = path.read_text()
    assert text.count("pooled") == 2 and "# mean 3" in text  # the raw means are kept
    sim_accepts(path, capsys)


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_halfway_writes_nothing_and_shows_what_was_recorded(tmp_path, sig, status):
    path = tmp_path / "kept.csv"
    path.write_text("distance_m,reading\n0,3\n1,2\n2,1\n")  # an earlier profile stays as it was
    before = path.read_bytes()
    with PtyDevice() as device:
        device.stream([50.0], period_s=0.004, fmt="%.3f", repeat=True)
        proc = start(device, path)
        for k in range(2):
            assert next_prompt(proc) == k
            place(device, LEVELS[k])
            proc.stdin.write("\n")
            proc.stdin.flush()
        assert next_prompt(proc) == 2  # waiting at the third distance
        proc.send_signal(sig)
        got, out, err = finish(proc)
    assert got == status, err
    assert "interrupted after 2 of 5 distances: nothing written" in err
    assert path.read_bytes() == before
    assert not [f for f in os.listdir(tmp_path) if f != "kept.csv"]  # no temporary file left
    recorded = err.split("recorded so far:")[1].splitlines()
    assert recorded[1].split()[:2] == ["distance_m", "n"]
    assert [l.split()[0] for l in recorded[2:4]] == ["0.000", "0.500"]
    assert out == ""


def test_help_explains_every_option_the_noise_rule_and_ctrl_c(capsys):
    with pytest.raises(SystemExit) as e:
        main(["profile", "--help"])
    assert e.value.code == 0
    text = capsys.readouterr()[0]
    for option, words in (("--sensor SPEC", "sensor"), ("--distances D1,D2,...", "metres"),
                          ("--readings N", "per distance"), ("--out FILE.csv", "write"),
                          ("--every S", "seconds")):
        at = text.index(option, text.index("options:"))
        assert words in text[at:at + 300], option
    assert "pool-adjacent-violators" in text and "writes nothing" in text
    assert "130 Ctrl-C" in text and "143 SIGTERM" in text


class MovingStdin:
    """stdin fed one Enter per distance; before each Enter the 'sensor is moved': the emulated
    chip (built by the CLI itself) is lit with that distance's illuminance."""

    def __init__(self, chips, lux):
        self.chips = chips
        self.lux = list(lux)

    def readline(self):
        if not self.lux:
            return ""
        self.chips[-1].illuminance = self.lux.pop(0)
        return "\n"


def test_the_cli_pools_a_noisy_rise_from_the_emulated_chip(tmp_path, capsys, monkeypatch):
    import hal.emulated_tsl2591 as emulated

    chips = []
    real_init = emulated.EmulatedTSL2591.__init__

    def init(self, *args, **kwargs):
        real_init(self, *args, **kwargs)
        chips.append(self)

    monkeypatch.setattr(emulated.EmulatedTSL2591, "__init__", init)
    monkeypatch.setattr("sys.stdin", MovingStdin(chips, [300.0, 120.0, 130.0, 40.0]))
    out = tmp_path / "noisy.csv"
    status = main(["profile", "--sensor", "tsl2591:emulated", "--distances", "0,0.5,1,2",
                   "--readings", "2", "--out", str(out)])
    stdout, stderr = capsys.readouterr()
    assert status == 0, stderr
    assert len(chips) == 1 and stderr.count("then press Enter") == 4
    rows = [l.split() for l in stdout.splitlines()[1:5]]
    assert [r[-1] == "pooled" for r in rows] == [False, True, True, False]
    curve = load_profile(str(out))
    assert curve.readings[1] == curve.readings[2] == pytest.approx(125.0, rel=0.01)
    assert curve.readings[0] == pytest.approx(300.0, rel=0.01)
    sim_accepts(out, capsys)
