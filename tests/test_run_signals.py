"""``minitaxis run`` in a child process against a pseudo-terminal device: SIGTERM, Ctrl-C, resume.

This is the issue's done-when: the run writes its log and checkpoint, stops on
SIGTERM (drive stopped, checkpoint saved, exit 143), and ``--resume`` continues
the learner exactly: the decisions of the interrupted-and-resumed run equal
those of an uninterrupted run fed the same readings.
"""

import os
import signal
import time

from hal.emulated_serial import PtyDevice
from minitaxis import checkpoint
from run_support import assert_checkpoint_is, replay, rows, subprocess_cli
from support import random_readings

DEADLINE_S = 30.0  # generous: only a hung child ever gets near it


DEVICE_STREAM = {"readings": random_readings(11, 1.0, 100.0, 4000, 4), "period_s": 0.004,
                 "fmt": "%.4f"}


def wait_for_rows(path, n, proc):
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the run ended early"
        if os.path.exists(path) and len(rows(path)) >= n:
            return
        time.sleep(0.02)
    raise AssertionError("fewer than %d rows in %s" % (n, path))


def finish(proc, out):
    try:
        status = proc.wait(DEADLINE_S)
    finally:
        if proc.poll() is None:
            proc.kill()
        out.close()
    return status


def argv(device, tmp_path, *extra):
    return ["run", "--sensor", "serial:" + device.port, "--drive", "none", "--interval", "0.03",
            "--presets", "none", "--seed", 3, "--log", tmp_path / "log.csv", "--checkpoint", tmp_path / "ck.json",
            "--checkpoint-every", 4, *extra]


def test_sigterm_stops_saves_exits_143_and_resume_continues_exactly(device, tmp_path):
    proc, out = subprocess_cli(argv(device, tmp_path), tmp_path / "out1.txt")
    wait_for_rows(tmp_path / "log.csv", 15, proc)
    proc.send_signal(signal.SIGTERM)
    assert finish(proc, out) == 143
    text = (tmp_path / "out1.txt").read_text()
    assert "terminated (SIGTERM)" in text
    drive_lines = [l for l in text.splitlines() if l.startswith("drive:")]
    assert drive_lines[-1] == "drive: stop"
    first = rows(tmp_path / "log.csv")
    data = checkpoint.load(str(tmp_path / "ck.json"))
    assert data["reason"] == "terminated (SIGTERM)"
    assert data["decisions"] == len(first)  # the log and the checkpoint agree, to the row
    learner, streams = replay(first, seed=3)
    assert_checkpoint_is(data, learner, streams)

    proc, out = subprocess_cli(argv(device, tmp_path, "--resume", "--steps", 12),
                               tmp_path / "out2.txt")
    assert finish(proc, out) == 0, (tmp_path / "out2.txt").read_text()
    both = rows(tmp_path / "log.csv")
    assert len(both) == len(first) + 12
    learner, streams = replay(both, seed=3)  # uninterrupted, the same readings
    assert_checkpoint_is(checkpoint.load(str(tmp_path / "ck.json")), learner, streams)


def test_ctrl_c_stops_saves_and_exits_130(device, tmp_path):
    proc, out = subprocess_cli(argv(device, tmp_path), tmp_path / "out.txt")
    wait_for_rows(tmp_path / "log.csv", 5, proc)
    proc.send_signal(signal.SIGINT)
    assert finish(proc, out) == 130
    text = (tmp_path / "out.txt").read_text()
    assert "interrupted (Ctrl-C)" in text
    assert [l for l in text.splitlines() if l.startswith("drive:")][-1] == "drive: stop"
    data = checkpoint.load(str(tmp_path / "ck.json"))
    assert data["decisions"] == len(rows(tmp_path / "log.csv"))


def test_sigterm_during_a_blocked_read_still_stops_promptly(tmp_path):
    with PtyDevice() as device:  # speaks until the run has read, then falls silent
        device.stream(range(1, 100000), period_s=0.01)
        proc, out = subprocess_cli(["run", "--sensor", "serial:" + device.port, "--drive", "none",
                                    "--interval", "0.02", "--serial-timeout", "600",
                                    "--log", tmp_path / "log.csv",
                                    "--checkpoint", tmp_path / "ck.json"], tmp_path / "out.txt")
        wait_for_rows(tmp_path / "log.csv", 1, proc)
        device.stop()
        time.sleep(0.3)  # now it waits in read() for a line that never comes
        proc.send_signal(signal.SIGTERM)
        assert finish(proc, out) == 143  # not 600 s later
    data = checkpoint.load(str(tmp_path / "ck.json"))
    assert data["decisions"] == len(rows(tmp_path / "log.csv")) >= 1
