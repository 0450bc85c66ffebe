"""``minitaxis run`` in this process: bench runs, log, checkpoint, resume, every error path."""

import json
import os
import re
import sys

import pytest

from hal.emulated_serial import PtyDevice
from minitaxis import checkpoint
from minitaxis.params import Params
from run_support import (assert_checkpoint_is, decisions, replay, replay_logged, rows,
                         sim_plugin)
from support import random_readings


# the device fixture's readings: a new random one every 5 ms
DEVICE_STREAM = {"readings": random_readings(7, 10.0, 500.0, 5000, 3), "period_s": 0.005,
                 "fmt": "%.3f"}


def bench(device, tmp_path, *extra):
    """The learner at its code defaults (``--presets none``) on the bench."""
    return ["run", "--sensor", "serial:" + device.port, "--drive", "none", "--interval", "0.02",
            "--presets", "none",
            "--log", tmp_path / "log.csv", "--checkpoint", tmp_path / "ck.json", *extra]


def test_bench_run_writes_the_log_and_checkpoint_and_stops_the_drive(device, tmp_path, cli):
    status, out, err = cli(*bench(device, tmp_path, "--steps", 8, "--checkpoint-every", 3))
    assert status == 0, err
    log = rows(tmp_path / "log.csv")
    assert len(log) == 8
    assert list(log[0]) == ["t", "x", "y", "heading", "reading", "phase", "state", "action",
                            "reward", "hazard"]
    assert all(r["x"] == r["y"] == r["heading"] == "" for r in log)  # no pose source
    ts = [float(r["t"]) for r in log]
    assert ts == sorted(ts)
    assert all(re.match(r"\d+\.\d{6}$", r["t"]) for r in log)  # fixed decimals, no exponent
    lines = out.splitlines()
    shown = [re.match(r"drive: t (\d+\.\d{3}) s, reading (\S+) \(as sent\), phase ([01]) "
                      r"\((passive|active)\) -> v (\d\.\d{3}) m/s, w ([-+]\d\.\d{3}) rad/s$", l)
             for l in lines[:-1]]
    assert len(shown) == 8 and all(shown), lines  # one line per decision ...
    for m, row in zip(shown, log):  # ... with the logged time, reading and phase
        assert float(m.group(1)) == pytest.approx(float(row["t"]), abs=5e-4)
        assert float(m.group(2)) == pytest.approx(float(row["reading"]), rel=1e-5)
        assert m.group(3) == row["phase"] and m.group(4) == ("active", "passive")[m.group(3) == "0"]
        assert (m.group(5) == "0.000") == (m.group(3) == "0")  # passive: turning on the spot
    assert lines[-1] == "drive: stop"  # then stopped, once (the exit's second stop is silent)
    data = checkpoint.load(str(tmp_path / "ck.json"))
    assert data["reason"] == "normal end" and data["decisions"] == 8
    learner, streams = replay(log)
    assert_checkpoint_is(data, learner, streams)
    assert "normal end after 8 decisions" in err


def test_resume_continues_exactly_like_an_uninterrupted_run(device, tmp_path, cli):
    first = bench(device, tmp_path, "--steps", 7, "--seed", 5, "--param", "epsilon=0.3")
    assert cli(*first)[0] == 0
    after_first = checkpoint.load(str(tmp_path / "ck.json"))
    second = bench(device, tmp_path, "--steps", 9, "--seed", 5, "--param", "epsilon=0.3",
                   "--resume")
    status, out, err = cli(*second)
    assert status == 0, err
    assert "resuming after decision 7" in err
    log = rows(tmp_path / "log.csv")  # one header, rows of both sessions
    assert len(log) == 16
    ts = [float(r["t"]) for r in log]
    assert ts == sorted(ts) and ts[7] > ts[6]  # the log's time goes on
    # an uninterrupted run fed the same readings takes every logged decision ...
    learner, streams = replay(log, seed=5, params=Params(epsilon=0.3))
    # ... and ends in exactly the state of the resumed run
    data = checkpoint.load(str(tmp_path / "ck.json"))
    assert_checkpoint_is(data, learner, streams)
    assert data["decisions"] == 16 and after_first["decisions"] == 7


def test_resume_refuses_other_parameters_unless_overridden(device, tmp_path, cli):
    assert cli(*bench(device, tmp_path, "--steps", 3))[0] == 0
    status, _, err = cli(*bench(device, tmp_path, "--steps", 3, "--resume",
                               "--param", "epsilon=0.2", "--seed", 1))
    assert status == 2
    assert "settings.epsilon: checkpoint %r, requested 0.2" % Params().epsilon in err
    assert "seed: checkpoint 0, requested 1" in err and "--override-params" in err
    assert len(rows(tmp_path / "log.csv")) == 3  # nothing ran
    status, _, err = cli(*bench(device, tmp_path, "--steps", 3, "--resume", "--override-params",
                               "--param", "epsilon=0.2"))
    assert status == 0, err
    data = checkpoint.load(str(tmp_path / "ck.json"))
    assert data["run"]["settings"]["epsilon"] == 0.2
    assert data["controller"]["state"]["params"]["epsilon"] == 0.2 and data["decisions"] == 6


@pytest.mark.parametrize("case", ["exists", "needs-file", "missing", "torn", "override-alone"])
def test_checkpoint_usage_errors(device, tmp_path, cli, case):
    ck = tmp_path / "ck.json"
    argv = bench(device, tmp_path, "--steps", 2)
    if case == "exists":
        ck.write_text("{}")
        expected = "pass --resume"
    elif case == "needs-file":
        argv = ["run", "--sensor", "serial:" + device.port, "--drive", "none", "--resume"]
        expected = "--resume needs --checkpoint"
    elif case == "missing":
        argv.append("--resume")
        expected = "no checkpoint at"
    elif case == "torn":
        ck.write_text('{"kind": "minitaxis-run-checkpoint", "format": 1, "ru')
        argv.append("--resume")
        expected = "not valid JSON"
    else:
        argv.append("--override-params")
        expected = "only makes sense with --resume"
    status, out, err = cli(*argv)
    assert status == 2 and expected in err
    assert "drive:" not in out  # no drive was opened


def test_the_emulated_tsl2591_end_to_end(tmp_path, cli):
    status, out, err = cli("run", "--sensor", "tsl2591:emulated=250", "--drive", "none", "--steps",
                           3, "--interval", "0.1", "--log", tmp_path / "log.csv")
    assert status == 0, err
    assert "TSL2591 (ID 0x50) at 0x29 on emulated, gain 25x, integration 100 ms" in err
    readings = [float(r["reading"]) for r in rows(tmp_path / "log.csv")]
    assert readings == [pytest.approx(250, rel=1e-3)] * 3
    shown = [l for l in out.splitlines() if l.startswith("drive: t ")]
    assert len(shown) == 3 and all(" lux, phase " in l for l in shown)
    assert out.count("drive: stop") == 1


def test_the_bench_drive_prints_commands_or_decisions_and_a_stop_once():
    import io

    from hal.specs import BenchDrive

    out = io.StringIO()
    drive = BenchDrive(out)
    drive.command(0.2, -0.1)
    drive.stop()
    drive.stop()  # nothing new to say
    drive.show_decisions("lux")
    drive.command(0.0, 1.5)
    drive.decision(1.5, 200.01792, 0)
    drive.stop()
    assert out.getvalue().splitlines() == [
        "drive: linear 0.200 m/s, angular -0.100 rad/s",
        "drive: stop",
        "drive: t 1.500 s, reading 200.018 lux, phase 0 (passive) -> v 0.000 m/s, w +1.500 rad/s",
        "drive: stop"]


@pytest.mark.parametrize("argv,expected", [
    (["--integration-ms", "300", "--interval", "0.2"],
     "shorter than the sensor's integration time 0.3 s"),
    (["--param", "interval=0.15", "--integration-ms", "200"], "0.15 s of learner is shorter"),
])
def test_the_interval_is_never_shorter_than_the_integration_time(argv, expected, cli):
    status, out, err = cli(*["run", "--sensor", "tsl2591:emulated", "--drive", "none",
                            "--steps", 1] + argv)
    assert status == 2 and expected in err and "--interval" in err
    assert "drive:" not in out


def test_an_interval_as_long_as_the_integration_time_is_accepted(cli):
    status, _, err = cli("run", "--sensor", "tsl2591:emulated", "--drive", "none", "--steps", 1,
                         "--integration-ms", "200", "--interval", "0.2")
    assert status == 0, err


def test_saturation_stops_the_run_with_a_message_naming_the_sensor(tmp_path, cli):
    argv = ["run", "--sensor", "tsl2591:emulated=20000", "--drive", "none", "--steps", 3,
            "--interval", "0.1", "--checkpoint", tmp_path / "ck.json"]
    status, out, err = cli(*argv)
    assert status == 1
    assert "sensor 'tsl2591:emulated=20000' failed" in err and "saturated" in err
    assert "--auto-range" in err
    assert out.splitlines()[-1] == "drive: stop"
    assert checkpoint.load(str(tmp_path / "ck.json"))["decisions"] == 0
    os.unlink(tmp_path / "ck.json")
    status, out, err = cli(*argv + ["--auto-range"])  # its journal is kept, never overwritten
    held = os.path.getsize(tmp_path / "ck.json.journal.csv")  # provenance and header
    assert status == 2 and "ck.json.journal.csv' holds %d bytes already" % held in err, err
    os.unlink(tmp_path / "ck.json.journal.csv")
    status, out, err = cli(*argv + ["--auto-range"])  # steps down to 1x and measures
    assert status == 0, err


def test_a_sensor_that_fails_mid_run_stops_the_drive_and_saves(tmp_path, cli):
    with PtyDevice() as device:
        device.play([("line", "%d" % i) if i % 2 == 0 else ("sleep", 0.03) for i in range(20)]
                    + [("disconnect",)])
        status, out, err = cli("run", "--sensor", "serial:" + device.port, "--drive", "none",
                               "--interval", "0.02", "--log", tmp_path / "log.csv", "--checkpoint",
                               tmp_path / "ck.json")
    assert status == 1
    assert "sensor 'serial:%s' failed" % device.port in err and "unplugged" in err
    assert out.splitlines()[-1] == "drive: stop"
    data = checkpoint.load(str(tmp_path / "ck.json"))
    assert data["reason"].startswith("sensor")
    learner, streams = replay_logged(tmp_path / "log.csv")  # the shipped preset, as logged
    assert_checkpoint_is(data, learner, streams)  # the log and the checkpoint agree


def test_a_sensor_that_is_not_there_fails_before_the_drive_opens(tmp_path, cli):
    status, out, err = cli("run", "--sensor", "serial:/dev/ttyNOPE-minitaxis", "--drive", "none",
                           "--checkpoint", tmp_path / "ck.json")
    assert status == 1 and "/dev/ttyNOPE-minitaxis" in err and "does not exist" in err
    assert out == "" and not (tmp_path / "ck.json").exists()


def test_an_unwritable_log_is_refused_before_the_drive_opens(device, tmp_path, cli):
    if not os.path.exists("/dev/full"):
        pytest.skip("needs /dev/full")
    status, out, err = cli("run", "--sensor", "serial:" + device.port, "--drive", "none",
                           "--interval", "0.02", "--steps", 50, "--log", "/dev/full",
                           "--checkpoint", tmp_path / "ck.json")
    assert status == 2 and "--log '/dev/full' is a character device: expected a regular file" \
        in err
    assert out == "" and len(err.splitlines()) == 1  # nothing opened the drive
    assert not (tmp_path / "ck.json").exists()


def test_a_log_write_failure_stops_the_drive_and_saves(device, tmp_path, cli, monkeypatch):
    """The disk fills up mid-run: a fault injected into the trace writer (no real disk here
    can be made full on demand), after the header and two rows reached the file."""
    import errno

    from minitaxis import trace

    real = trace.CsvTrace.__call__

    def full_after_two(self, *a):
        if self.rows >= 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, *a)

    monkeypatch.setattr(trace.CsvTrace, "__call__", full_after_two)
    status, out, err = cli("run", "--sensor", "serial:" + device.port, "--drive", "none",
                           "--interval", "0.02", "--steps", 50, "--log", tmp_path / "log.csv",
                           "--checkpoint", tmp_path / "ck.json")
    assert status == 1 and "cannot write the log %r" % str(tmp_path / "log.csv") in err
    assert "No space left" in err
    assert out.splitlines()[-1] == "drive: stop"
    data = checkpoint.load(str(tmp_path / "ck.json"))
    assert data["decisions"] == 2  # the failing decision never reached its snapshot
    assert data["log"]["rows"] == len(rows(tmp_path / "log.csv")) == 2


def test_an_unexpected_exception_still_stops_the_drive_and_saves(device, tmp_path, capsys,
                                                                monkeypatch, cli):
    from minitaxis.loop import LearnerController

    def broken(self, reading):
        if self.learner.steps >= 3:
            raise ZeroDivisionError("a bug")
        self.motion.command(self.learner.step(reading))
        self.linear, self.angular = self.motion.linear, self.motion.angular

    monkeypatch.setattr(LearnerController, "act", broken)
    with pytest.raises(ZeroDivisionError):
        cli(*bench(device, tmp_path))
    out, err = capsys.readouterr()
    assert out.splitlines()[-1] == "drive: stop" and "unexpected error" in err
    assert checkpoint.load(str(tmp_path / "ck.json"))["decisions"] == 3


def test_a_drive_with_pose_and_hazards_fills_the_log(device, tmp_path, cli, monkeypatch):
    plugin = sim_plugin()
    monkeypatch.setitem(sys.modules, "hal.ros2.plugin", plugin)
    status, out, err = cli("run", "--sensor", "serial:" + device.port, "--drive", "create3:/r1",
                           "--interval", "0.02", "--steps", 40, "--sim-plugin-flag", "--log",
                           tmp_path / "log.csv", "--checkpoint", tmp_path / "ck.json")
    assert status == 0, err
    assert plugin.calls == [("open_drive", "create3:/r1")]
    drive = plugin.drives[0]
    assert drive.closed and not drive.moving_at_close and drive.stops >= 1
    log = rows(tmp_path / "log.csv")
    assert all(r["x"] and r["y"] and r["heading"] for r in log)  # pose in every row
    assert len({(r["x"], r["y"], r["heading"]) for r in log}) > 1  # it moved
    bumps = [r for r in log if r["hazard"]]
    assert bumps and all(r["hazard"] == "bump" and r["reading"] == "" for r in bumps)
    assert len(decisions(log)) == 40  # hazard rows pause learning, they are not decisions
    learner, streams = replay_logged(tmp_path / "log.csv")
    assert_checkpoint_is(checkpoint.load(str(tmp_path / "ck.json")), learner, streams)


@pytest.mark.parametrize("spec,kind", [("create3", "drive"), ("create3:/robot1", "drive"),
                                       ("ros:/light", "sensor")])
def test_ros2_specs_without_the_plugin_say_why_and_exit_2(spec, kind, device, cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "hal.ros2.plugin", None)  # as if not importable
    sensor = spec if kind == "sensor" else "serial:" + device.port
    drive = spec if kind == "drive" else "none"
    status, out, err = cli("run", "--sensor", sensor, "--drive", drive, "--steps", 1)
    assert status == 2
    assert "%s %r is not available" % (kind, spec) in err
    assert "pip install -e '.[dds]'" in err and "rclpy" in err
    assert "drive:" not in out


@pytest.mark.parametrize("argv,expected", [
    (["--sensor", "tsl2591:i2c7"], "bus 'i2c7' is invalid"),
    (["--sensor", "tsl2591:7:0x99"], "address '0x99' is invalid"),
    (["--sensor", "tsl2591:7:zz"], "address 'zz' is invalid"),
    (["--sensor", "tsl2591:1:2:3"], "expected tsl2591[:BUS[:ADDRESS]]"),
    (["--sensor", "tsl2591:emulated=bright"], "emulated illuminance 'bright' is invalid"),
    (["--sensor", "serial:"], "expected serial:PORT[@BAUD]"),
    (["--sensor", "serial:/dev/ttyACM0@fast"], "baud rate 'fast' is invalid"),
    (["--sensor", "lamp"], "sensor 'lamp' is unknown"),
    (["--drive", "tank"], "drive 'tank' is unknown"),
    (["--duration", "-1"], "--duration -1.0 is out of range: expected seconds > 0"),
    (["--duration", "nan"], "--duration nan is invalid"),
    (["--interval", "0"], "--interval 0.0 is out of range: expected seconds, 0.001 <= x"),
    (["--interval", "1e300"], "--interval 1e+300 is out of range"),
    (["--odom-timeout", "1e300"], "--odom-timeout 1e+300 is out of range: expected seconds, "
                                  "0 < x <= 86400 (a day)"),
    (["--max-reading-age", "1e300"], "--max-reading-age 1e+300 is out of range"),
    (["--steps", str(10 ** 8)], "--steps 100000000 is invalid"),
    (["--drive", "create3:/" + "a" * 300], "namespace '/aaaa"),  # before anything opens
    (["--steps", "0"], "--steps 0 is invalid"),
    (["--checkpoint-every", "0"], "--checkpoint-every 0 is invalid"),
    (["--param", "epsilon=2"], "epsilon=2 is out of range"),
    (["--param", "bogus=1"], "unknown setting 'bogus'"),
    (["--param", "interval=fast"], "--param interval 'fast' is invalid"),
    (["--serial-timeout", "0"], "--serial-timeout 0.0 is out of range"),
])
def test_usage_errors_exit_2_with_the_bad_value(argv, expected, cli):
    base = {"--sensor": "tsl2591:emulated", "--drive": "none"}
    full = ["run"]
    for key, value in base.items():
        if key not in argv:
            full += [key, value]
    if "--serial-timeout" in argv:
        full[full.index("tsl2591:emulated")] = "serial:/dev/null"
    status, out, err = cli(*full + argv + ["--steps" if "--steps" not in argv else "--seed", "1"])
    assert status == 2, err
    assert expected in err
    assert "drive:" not in out


def test_the_config_file_sets_parameters(device, tmp_path, cli):
    config = tmp_path / "run.toml"
    config.write_text("epsilon = 0.4\nactive_speed = 0.2\ninterval = 0.03\n")
    status, _, err = cli(*bench(device, tmp_path, "--steps", 2, "--config", config))
    assert status == 0, err
    data = json.loads((tmp_path / "ck.json").read_text())
    assert data["run"]["settings"]["epsilon"] == 0.4
    assert data["run"]["motion"]["active_speed"] == 0.2
    assert data["run"]["interval"] == 0.02  # --interval wins over the file


def test_a_ros_sensor_through_the_plugin(tmp_path, cli, monkeypatch):
    plugin = sim_plugin()
    monkeypatch.setitem(sys.modules, "hal.ros2.plugin", plugin)
    status, _, err = cli("run", "--sensor", "ros:/light", "--drive", "none", "--steps", 3,
                         "--interval", "0.01", "--log", tmp_path / "log.csv")
    assert status == 0, err
    assert plugin.calls == [("open_sensor", "ros:/light")]
    assert len(rows(tmp_path / "log.csv")) == 3


@pytest.mark.parametrize("spec,expected", [
    ("tsl2591", (1, 0x29)),
    ("tsl2591:7", (7, 0x29)),
    ("tsl2591:/dev/i2c-7:0x29", ("/dev/i2c-7", 0x29)),
    ("tsl2591:1:41", (1, 41)),
    ("tsl2591::0x28", (1, 0x28)),
    ("tsl2591:emulated", (("emulated", 100.0), 0x29)),
    ("tsl2591:emulated=1e3", (("emulated", 1000.0), 0x29)),
])
def test_tsl2591_specs(spec, expected):
    from hal.specs import parse_tsl2591
    assert parse_tsl2591(spec) == expected


@pytest.mark.parametrize("spec,expected", [
    ("serial:/dev/ttyACM0", ("/dev/ttyACM0", 115200)),
    ("serial:/dev/ttyUSB1@9600", ("/dev/ttyUSB1", 9600)),
    ("serial:socket://robot.local:5000@57600", ("socket://robot.local:5000", 57600)),
    ("serial:loop://", ("loop://", 115200)),
])
def test_serial_specs(spec, expected):
    from hal.specs import parse_serial
    assert parse_serial(spec) == expected


def test_a_duration_ends_the_run_normally(device, tmp_path, cli):
    status, _, err = cli(*bench(device, tmp_path, "--duration", "0.2"))
    assert status == 0, err
    n = len(rows(tmp_path / "log.csv"))
    assert 1 <= n <= 10  # decisions at 0, 0.02, ... below 0.2 s
    assert checkpoint.load(str(tmp_path / "ck.json"))["decisions"] == n


def test_a_sensor_giving_nan_is_a_sensor_failure(tmp_path, cli, monkeypatch):
    plugin = sim_plugin()
    nan_light = type("NanLight", (), {"read": lambda self: float("nan")})  # a broken sensor
    plugin.open_sensor = lambda spec, args: nan_light()
    monkeypatch.setitem(sys.modules, "hal.ros2.plugin", plugin)
    status, out, err = cli("run", "--sensor", "ros:/light", "--drive", "none", "--steps", 3,
                           "--checkpoint", tmp_path / "ck.json")
    assert status == 1 and "sensor 'ros:/light' failed" in err and "nan" in err
    assert out.splitlines()[-1] == "drive: stop"
    assert checkpoint.load(str(tmp_path / "ck.json"))["controller"]["state"]["steps"] == 0


def test_a_drive_plugin_refusing_its_options_is_a_usage_error(tmp_path, cli, monkeypatch):
    from minitaxis.errors import BadParameter

    plugin = sim_plugin()

    def refuse(spec, args):
        raise BadParameter("namespace %r is invalid: expected /NAME" % spec.split(":", 1)[1])

    plugin.open_drive = refuse
    monkeypatch.setitem(sys.modules, "hal.ros2.plugin", plugin)
    # a name the ROS 2 rules take (one that breaks them is refused before the plugin runs)
    status, out, err = cli("run", "--sensor", "tsl2591:emulated", "--drive",
                           "create3:/no_such_robot", "--steps", 1, "--checkpoint",
                           tmp_path / "ck.json")
    assert status == 2 and "namespace '/no_such_robot' is invalid" in err
    assert out == ""  # no drive was opened, so there was nothing to stop


def _q_overflows_after(monkeypatch, steps):
    """From decision ``steps`` on, the learner's saved state holds an infinite Q value (what an
    overflowing update would leave; the parameters now exclude it, a corrupted state may not)."""
    from minitaxis.learner import Learner

    real = Learner.to_dict

    def to_dict(self):
        data = real(self)
        if self.steps >= steps:
            data["q"] = [[float("inf"), 0.0]] + data["q"][1:]
        return data

    monkeypatch.setattr(Learner, "to_dict", to_dict)


def test_a_final_checkpoint_that_cannot_be_written_is_one_line_and_exit_1(device, tmp_path,
                                                                          cli, monkeypatch):
    _q_overflows_after(monkeypatch, 5)
    status, out, err = cli(*bench(device, tmp_path, "--steps", 5))  # no periodic save
    assert status == 1
    lines = err.splitlines()
    assert lines[-2] == ("minitaxis run: cannot write checkpoint %r: the run's state is not "
                         "storable as JSON (Out of range float values are not JSON compliant: "
                         "inf); the previous checkpoint is kept" % str(tmp_path / "ck.json"))
    assert lines[-1] == ("minitaxis run: normal end after 5 decisions (5 in all); "
                         "checkpoint NOT saved")
    assert out.splitlines()[-1] == "drive: stop"
    kept = checkpoint.load(str(tmp_path / "ck.json"))  # the one saved before the drive opened
    assert kept["reason"] == "started" and kept["decisions"] == 0


def test_a_periodic_checkpoint_that_cannot_be_written_ends_the_run(device, tmp_path, cli,
                                                                   monkeypatch):
    _q_overflows_after(monkeypatch, 5)
    status, out, err = cli(*bench(device, tmp_path, "--steps", 50, "--checkpoint-every", 3))
    assert status == 1
    assert "Traceback" not in err and err.count("not storable as JSON") == 1
    assert err.splitlines()[-1].startswith("minitaxis run: checkpoint failed: cannot write ")
    assert err.splitlines()[-1].endswith("after 6 decisions (6 in all); checkpoint NOT saved")
    assert out.splitlines()[-1] == "drive: stop"
    data = checkpoint.load(str(tmp_path / "ck.json"))  # the last good one
    assert data["decisions"] == 3
    assert len(rows(tmp_path / "log.csv")) == 6


def test_snapshots_are_made_only_for_a_checkpoint(device, tmp_path, cli, monkeypatch):
    """Without --checkpoint no decision pays for copying the learner and two random states."""
    made = []
    real = checkpoint.make
    monkeypatch.setattr(checkpoint, "make", lambda *a, **k: made.append(a) or real(*a, **k))
    argv = ["run", "--sensor", "serial:" + device.port, "--drive", "none", "--interval", "0.02",
            "--steps", 6]
    status, _, err = cli(*argv)
    assert status == 0, err
    assert made == [] and "normal end after 6 decisions (6 in all)" in err
    status, _, err = cli(*argv + ["--checkpoint", tmp_path / "ck.json", "--checkpoint-every", 4])
    assert status == 0, err
    assert len(made) == 1 + 6  # the start, then one per decision
    assert checkpoint.load(str(tmp_path / "ck.json"))["decisions"] == 6
