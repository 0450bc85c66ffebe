"""``minitaxis run`` against SIGKILL, power cuts, a second run and damaged files.

The soak kills a real child process at random instants (SIGKILL: no handler
runs) and resumes it, again and again, for the learner and for extremum
seeking (a baseline with state: its washout filter's level and its dither's
phase); afterwards the log must be one strictly time-ordered record and the
final checkpoint exactly the state of a fresh controller fed the logged
readings with the recorded seed and settings. A power cut is what a SIGKILL
leaves plus an unfinished last write: a torn line, appended here by hand.
"""

import json
import os
import random
import signal
import subprocess
import sys
import time

import pytest

from minitaxis import checkpoint
from minitaxis.baselines.extremum import ExtremumSeeking
from minitaxis.baselines.random_walk import RandomWalk
from minitaxis.motion import NAMES as MOTION_NAMES
from run_support import (assert_checkpoint_is, provenance, replay, replay_baseline, rows,
                         subprocess_cli)
from support import random_readings

DEADLINE_S = 30.0  # generous: only a hung child ever gets near it
SEED = 4


DEVICE_STREAM = {"readings": random_readings(5, 1.0, 100.0, 4000, 4), "period_s": 0.003,
                 "fmt": "%.4f"}


BASELINES = {"extremum-seeking": ExtremumSeeking, "random-walk": RandomWalk}


def argv(device, tmp_path, *extra, controller="learner"):
    """A bench run of ``controller`` at its code defaults (``--presets none``)."""
    return ["run", "--sensor", "serial:" + device.port, "--drive", "none", "--interval", "0.02",
            "--seed", SEED, "--log", tmp_path / "log.csv", "--checkpoint", tmp_path / "ck.json",
            "--checkpoint-every", 7, "--presets", "none", "--controller", controller, *extra]


def wait_for_rows(path, n, proc):
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError("the run ended early with status %r" % proc.returncode)
        try:
            if len(rows(path)) >= n:
                return
        except (OSError, ValueError):
            pass
        time.sleep(0.005)
    raise AssertionError("fewer than %d rows in %s" % (n, path))


def finish(proc, out):
    try:
        return proc.wait(DEADLINE_S)
    finally:
        if proc.poll() is None:
            proc.kill()
        out.close()


def independent_replay(path, log, controller="learner"):
    """A fresh ``controller`` (the learner, or a baseline's class) with the seed and the
    settings the log's provenance records, fed the logged readings: asserts every logged
    decision, one by one. ``(controller, streams)``."""
    info = provenance(path)[0].info
    assert info["controller"] == controller and info["seed"] == SEED
    if controller == "learner":
        return replay(log, seed=SEED)
    cls = BASELINES[controller]
    names = [s.name for s in sys.modules[cls.__module__].SETTINGS]
    own = dict((k, v) for k, v in info["settings"].items() if k in names)
    motion = dict((k, v) for k, v in info["settings"].items() if k in MOTION_NAMES)
    return replay_baseline(cls, log, own, seed=SEED, motion=motion)


def assert_consistent(tmp_path, controller="learner"):
    """One header, strictly increasing t, and the checkpoint = a fresh controller's replay."""
    text = (tmp_path / "log.csv").read_text()
    assert text.count("t,x,y,") == 1 and text.endswith("\n")
    log = rows(tmp_path / "log.csv")
    ts = [float(r["t"]) for r in log]
    assert all(b > a for a, b in zip(ts, ts[1:])), "t is not strictly increasing"
    data = checkpoint.load(str(tmp_path / "ck.json"))
    assert data["run"]["seed"] == SEED and data["controller"]["name"] == controller
    fresh, streams = independent_replay(tmp_path / "log.csv", log, controller)
    if controller == "learner":
        assert_checkpoint_is(data, fresh, streams)
    else:  # its whole state (the washout's level, the dither's step, ...) and the streams
        assert data["controller"]["state"] == fresh.to_dict()
        assert data["streams"] == dict((n, checkpoint.random_state(r))
                                       for n, r in streams.items())
        assert data["decisions"] == len(log)
    assert data["log"]["rows"] == len(log)
    return log


@pytest.mark.parametrize("controller, rounds", [("learner", 8), ("extremum-seeking", 6)])
def test_sigkill_at_random_instants_loses_nothing(device, tmp_path, controller, rounds):
    rng = random.Random(2026)
    resume = []
    kills = torn = cut = 0
    for round_ in range(rounds):
        proc, out = subprocess_cli(argv(device, tmp_path, *resume, controller=controller),
                                   tmp_path / "out.txt")
        before = len(rows(tmp_path / "log.csv")) if resume else 0
        wait_for_rows(tmp_path / "log.csv", before + 1, proc)  # it is deciding ...
        time.sleep(rng.uniform(0.0, 0.25))  # ... and dies anywhere in a decision
        proc.send_signal(signal.SIGKILL)
        assert finish(proc, out) == -signal.SIGKILL
        kills += 1
        said = (tmp_path / "out.txt").read_text()
        assert "Traceback" not in said
        if resume:
            assert "took over the stale lock" in said, said
        assert ("dropped the torn last line" in said) == cut, said
        resume = ["--resume"]
        cut = 0
        if round_ % 3 == 2 or (round_ >= rounds - 3 and not torn):
            cut = _cut_the_last_row(tmp_path, rng)  # and the power went, too
            torn += cut
    proc, out = subprocess_cli(argv(device, tmp_path, "--resume", "--steps", 5,
                                    controller=controller), tmp_path / "out.txt")
    assert finish(proc, out) == 0, (tmp_path / "out.txt").read_text()
    log = assert_consistent(tmp_path, controller)
    assert kills == rounds and len(log) >= rounds + 5 and torn >= 1
    assert len(provenance(tmp_path / "log.csv")) == rounds + 1  # a block per session
    assert not [n for n in os.listdir(tmp_path) if n.endswith(".tmp") or n.endswith(".lock")]


def _cut_the_last_row(tmp_path, rng):
    """What a power cut during the last write leaves: part of the last row (only a row the
    checkpoint does not cover: the ones it covers were fsynced before it was saved)."""
    data = (tmp_path / "log.csv").read_bytes()
    covered = checkpoint.load(str(tmp_path / "ck.json"))["log"]["rows"]
    lines = data.split(b"\n")[:-1]
    logged = len([line for line in lines if not line.startswith(b"#")]) - 1  # not the header
    if logged <= covered or lines[-1].startswith(b"#"):
        return 0
    keep = rng.randrange(1, len(lines[-1]))
    (tmp_path / "log.csv").write_bytes(data[:len(data) - len(lines[-1]) - 1 + keep])
    return 1


def test_a_torn_last_line_is_dropped_and_said(device, tmp_path, cli):
    assert cli(*argv(device, tmp_path, "--steps", 9))[0] == 0
    with open(tmp_path / "log.csv", "a") as f:
        f.write("0.180000,,,,42.5,1,3")  # the power went while this row was written
    status, _, err = cli(*argv(device, tmp_path, "--steps", 4, "--resume"))
    assert status == 0, err
    assert "dropped the torn last line of %r (20 bytes" % str(tmp_path / "log.csv") in err
    assert len(assert_consistent(tmp_path)) == 13


def test_decisions_logged_after_the_checkpoint_are_replayed(device, tmp_path, cli):
    """What a SIGKILL between periodic checkpoints leaves: a checkpoint behind the log."""
    assert cli(*argv(device, tmp_path, "--steps", 10))[0] == 0
    log = rows(tmp_path / "log.csv")
    learner, streams = replay(log[:3], seed=SEED)
    old = checkpoint.load(str(tmp_path / "ck.json"))
    behind = checkpoint.make(old["run"], learner, streams, learner.steps,
                             float(log[2]["t"]), "periodic",
                             {"path": str(tmp_path / "log.csv"), "rows": 3})
    checkpoint.save(str(tmp_path / "ck.json"), behind)
    status, _, err = cli(*argv(device, tmp_path, "--steps", 2, "--resume"))
    assert status == 0, err
    assert "replayed the 7 decisions logged after the checkpoint" in err
    assert "resuming after decision 10" in err
    assert len(assert_consistent(tmp_path)) == 12


def test_a_log_that_does_not_follow_from_the_checkpoint_is_refused(device, tmp_path, cli):
    assert cli(*argv(device, tmp_path, "--steps", 6))[0] == 0
    log = rows(tmp_path / "log.csv")
    learner, streams = replay(log[:2], seed=SEED)  # the state after row 2, exactly ...
    old = checkpoint.load(str(tmp_path / "ck.json"))
    checkpoint.save(str(tmp_path / "ck.json"), checkpoint.make(
        old["run"], learner, streams, learner.steps, float(log[1]["t"]), "periodic",
        {"path": "log.csv", "rows": 2}))  # ... so rows 3..6 are replayed; one was altered:
    text = (tmp_path / "log.csv").read_text().splitlines(True)
    line = [i for i, t in enumerate(text) if not t.startswith("#")][5]  # the 5th row
    cells = text[line].split(",")
    cells[5] = "1" if cells[5] == "0" else "0"  # another phase than the learner chose
    text[line] = ",".join(cells)
    (tmp_path / "log.csv").write_text("".join(text))
    status, out, err = cli(*argv(device, tmp_path, "--steps", 2, "--resume"))
    assert status == 2 and "does not follow from checkpoint" in err
    assert "line %d " % (line + 1) in err  # the altered row's line: comments counted
    assert out == "" and len(err.splitlines()) == 1


def test_resuming_with_another_log_is_refused(device, tmp_path, cli):
    assert cli(*argv(device, tmp_path, "--steps", 3))[0] == 0
    other = argv(device, tmp_path, "--steps", 3, "--resume")
    other[other.index("--log") + 1] = tmp_path / "other.csv"
    status, out, err = cli(*other)
    assert status == 2 and "continues the log %r" % str(tmp_path / "log.csv") in err
    assert out == ""


def test_a_second_run_on_the_same_files_is_refused_naming_the_holder(device, tmp_path, cli):
    proc, out = subprocess_cli(argv(device, tmp_path), tmp_path / "out.txt")
    try:
        wait_for_rows(tmp_path / "log.csv", 1, proc)
        for extra in (["--resume"], []):
            second = argv(device, tmp_path, "--steps", 1, *extra)
            if not extra:  # a fresh run on another checkpoint, but the same log
                second[second.index("--checkpoint") + 1] = tmp_path / "other.json"
            status, printed, err = cli(*second)
            assert status == 2 and printed == "", err
            assert "is in use by another run (PID %d" % proc.pid in err
            assert len(err.splitlines()) == 1
    finally:
        proc.send_signal(signal.SIGTERM)
        assert finish(proc, out) == 143
    assert_consistent(tmp_path)


def test_a_stale_lock_is_taken_over_and_said(device, tmp_path, cli):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # a PID that no longer runs
    (tmp_path / "ck.json.lock").write_text("%d\n" % dead.pid)
    status, _, err = cli(*argv(device, tmp_path, "--steps", 2))
    assert status == 0, err
    assert ("took over the stale lock of checkpoint %r from PID %d"
            % (str(tmp_path / "ck.json"), dead.pid)) in err
    assert not (tmp_path / "ck.json.lock").exists()  # released at the end


def test_an_unwritable_checkpoint_is_found_before_the_drive_opens(device, tmp_path, cli):
    status, out, err = cli("run", "--sensor", "serial:" + device.port, "--drive", "none",
                           "--interval", "0.02", "--steps", 3, "--checkpoint",
                           tmp_path / "nodir" / "x.json")
    assert status == 2 and "nodir" in err and "No such file or directory" in err
    assert out == "" and len(err.splitlines()) == 1


@pytest.mark.parametrize("controller", ["learner", "random-walk"])
def test_without_a_log_the_journal_beside_the_checkpoint_keeps_every_decision(device, tmp_path,
                                                                              controller):
    """SIGKILL between checkpoints, then --resume: the journal's decisions are replayed
    (the random walk's phase and its random stream too)."""
    base = ["run", "--sensor", "serial:" + device.port, "--drive", "none", "--interval", "0.02",
            "--seed", SEED, "--checkpoint", tmp_path / "ck.json", "--checkpoint-every", 50,
            "--presets", "none", "--controller", controller]
    proc, out = subprocess_cli(base, tmp_path / "out.txt")
    wait_for_rows(tmp_path / "ck.json.journal.csv", 5, proc)
    proc.send_signal(signal.SIGKILL)
    finish(proc, out)
    logged = len(rows(tmp_path / "ck.json.journal.csv"))
    proc, out = subprocess_cli(base + ["--resume", "--steps", 1], tmp_path / "out.txt")
    assert finish(proc, out) == 0, (tmp_path / "out.txt").read_text()
    said = (tmp_path / "out.txt").read_text()
    assert "replayed the %d decisions" % logged in said
    data = checkpoint.load(str(tmp_path / "ck.json"))
    journal = tmp_path / "ck.json.journal.csv"
    fresh, streams = independent_replay(journal, rows(journal), controller)
    if controller == "learner":
        assert_checkpoint_is(data, fresh, streams)
    else:
        assert data["controller"]["state"] == fresh.to_dict()
        assert data["streams"] == dict((n, checkpoint.random_state(r))
                                       for n, r in streams.items())
    assert data["decisions"] == logged + 1


def _good_checkpoint(device, tmp_path, cli):
    assert cli(*argv(device, tmp_path, "--steps", 3))[0] == 0
    return json.loads((tmp_path / "ck.json").read_text())


DAMAGE = {
    "streams a string": lambda d: d.update(streams="x"),
    "controller a number": lambda d: d.update(controller=5),
    "controller unknown": lambda d: d["controller"].update(name="moon"),
    "controller not the run's": lambda d: d["controller"].update(name="run-tumble"),
    "t a string": lambda d: d.update(t="abc"),
    "t negative": lambda d: d.update(t=-1.0),
    "decisions a float": lambda d: d.update(decisions=3.0),
    "decisions disagree": lambda d: d.update(decisions=4),
    "seed a string": lambda d: d["run"].update(seed="0"),
    "interval zero": lambda d: d["run"].update(interval=0),
    "motion a list": lambda d: d["run"].update(motion=[1]),
    "random word too big": lambda d: d["streams"]["learner"]["internal"].__setitem__(3, 2 ** 40),
    "random index out of range": lambda d: d["streams"]["motion"]["internal"].__setitem__(
        624, 999),
    "gauss_next a string": lambda d: d["streams"]["motion"].update(gauss_next="x"),
    "q a dict": lambda d: d["controller"]["state"].update(q={"a": 1}),
    "learner params a list": lambda d: d["controller"]["state"].update(params=[]),
    "log rows negative": lambda d: d["log"].update(rows=-1),
    "log a string": lambda d: d.update(log="x"),
}


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_every_damaged_checkpoint_field_is_one_line_and_exit_2(device, tmp_path, cli, case):
    data = _good_checkpoint(device, tmp_path, cli)
    DAMAGE[case](data)
    (tmp_path / "ck.json").write_text(json.dumps(data))
    status, out, err = cli(*argv(device, tmp_path, "--steps", 1, "--resume"))
    assert status == 2 and out == "", err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err


@pytest.mark.parametrize("text", ["[" * 100000 + "]" * 100000, '{"a": NaN}', "\xff\xfe{}",
                                  '{"kind": "minitaxis-run-checkpoint", "format": 1, "run": '
                                  '{}, "learner": {}, "streams": {}, "decisions": 0, "x": '
                                  + "[" * 5000 + "]" * 5000 + "}"])
def test_deeply_nested_or_non_json_checkpoints_are_one_line(device, tmp_path, cli, text):
    (tmp_path / "ck.json").write_bytes(text.encode("utf-8", "surrogateescape")
                                       if "\xff" not in text else b"\xff\xfe{}")
    status, out, err = cli(*argv(device, tmp_path, "--steps", 1, "--resume"))
    assert status == 2 and out == "" and len(err.splitlines()) == 1, err


def test_sigint_during_start_up_is_one_line_and_130(tmp_path):
    """Ctrl-C while the commands register and the sensor opens: no traceback.

    (From the console script's first line on; a signal while the interpreter
    itself starts is Python's to report.)
    """
    # the harness's own lines between "up" and console() may take the signal too: that
    # window is the test's, not the program's, so it is told apart ("harness", 130)
    child = ("import sys\nsys.argv[1:] = %r\nfrom minitaxis.cli import console\n"
             "try:\n    print('up', flush=True)\n    console()\n"
             "except KeyboardInterrupt:\n    sys.stderr.write('harness\\n')\n"
             "    sys.exit(130)\n")
    statuses = set()
    for delay in (0.0, 0.02, 0.05, 0.1, 0.2, 0.35):
        argv = ["run", "--sensor", "tsl2591:emulated", "--drive", "none", "--steps", "1",
                "--interval", "0.1", "--checkpoint", str(tmp_path / ("ck%s.json" % delay))]
        proc = subprocess.Popen([sys.executable, "-c", child % (argv,)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        assert proc.stdout.readline() == b"up\n"
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=DEADLINE_S)
        assert b"Traceback" not in err, err.decode()
        assert len(err.decode().splitlines()) <= 3, err.decode()
        statuses.add(proc.returncode)
    # -SIGINT: the run had ended and the interpreter was exiting, with the default handler
    # back (a shell reports it as 130 too)
    assert statuses <= {0, 130, -signal.SIGINT} and 130 in statuses


def test_sigterm_while_the_commands_register_is_one_line_and_143():
    """SIGTERM from the console script's first line on, before a command installs its own
    handling (registering the commands takes a fifth of a second: a ``tune`` stopped
    then was killed silently, -15): one line and 143. In a child, so that a regression
    kills the child, not the test run."""
    child = ("import os, signal, sys\nfrom minitaxis import cli\nreal = cli.build_parser\n"
             "def registering():\n    os.kill(os.getpid(), signal.SIGTERM)\n"
             "    return real()\n"
             "cli.build_parser = registering\nsys.argv = ['minitaxis', 'tune', '--help']\n"
             "cli.console()\n")
    proc = subprocess.run([sys.executable, "-c", child], capture_output=True,
                          timeout=DEADLINE_S)
    assert (proc.returncode, proc.stderr, proc.stdout) == (143, b"minitaxis: terminated\n",
                                                           b"")


def test_a_log_that_is_not_a_trace_is_refused_on_resume(device, tmp_path, cli):
    assert cli(*argv(device, tmp_path, "--steps", 3))[0] == 0
    (tmp_path / "log.csv").write_bytes(b"t,x,y,heading,reading,phase,state,action,reward,"
                                       b"hazard\n" + bytes(range(256)) + b"\n")
    status, out, err = cli(*argv(device, tmp_path, "--steps", 1, "--resume"))
    assert status == 2 and out == "" and len(err.splitlines()) == 1
    assert "line 2 is malformed" in err


def test_the_lock_names_its_holder_and_is_released(tmp_path):
    path = str(tmp_path / "ck.json")
    first = checkpoint.Lock(path, "checkpoint")
    assert first.stale_pid is None
    with pytest.raises(checkpoint.LockHeld) as e:  # a second holder, even in this process
        checkpoint.Lock(path, "checkpoint")
    assert e.value.pid == os.getpid() and "PID %d" % os.getpid() in str(e.value)
    first.release()
    assert not os.path.exists(path + ".lock")
    checkpoint.Lock(path, "checkpoint").release()
