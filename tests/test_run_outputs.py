"""``minitaxis run`` on outputs that are not its own: the hostile pass's cases, end to end.

The opener's rules are fuzzed in test_outputs.py; here the command itself: a
second run through a hard link or a symlink to a live log is refused and the
live run goes on and resumes; a log and a checkpoint on one file, or a log on
the checkpoint's lock file, are refused; an existing log is never truncated;
a directory, a FIFO or an empty log say what they are; a run folder that was
moved resumes.
"""

import os
import signal
import threading
import time

import pytest

from minitaxis.trace import read_rows
from run_support import subprocess_cli

BENCH = ["run", "--sensor", "tsl2591:emulated=200", "--drive", "none", "--interval", "0.1"]


def one_line_2(cli, *argv):
    status, out, err = cli(*argv)
    assert status == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def wait_for(predicate, proc, timeout=60):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert proc.poll() is None, "the live run ended early"
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def test_a_link_to_a_live_log_is_refused_and_the_live_run_resumes(tmp_path, cli):
    log, ck = tmp_path / "live.csv", tmp_path / "live.json"
    proc, out = subprocess_cli(BENCH + ["--log", log, "--checkpoint", ck], tmp_path / "out.txt")
    try:
        wait_for(lambda: log.exists() and len(read_rows(str(log))[0]) >= 5, proc)
        os.link(log, tmp_path / "hard.csv")
        os.symlink(log, tmp_path / "soft.csv")
        for name in ("hard.csv", "soft.csv"):
            for extra in ([], ["--resume"]):
                err = one_line_2(cli, *BENCH, "--steps", 3, "--log", tmp_path / name,
                                 "--checkpoint", tmp_path / ("other-%s.json" % name), *extra)
                assert "is in use by another run (PID %d" % proc.pid in err, err
        before = len(read_rows(str(log))[0])
        time.sleep(0.3)
        assert len(read_rows(str(log))[0]) > before  # the live run went on writing
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        out.close()
    rows, _, torn = read_rows(str(log))
    status, _, err = cli(*BENCH, "--steps", 3, "--log", log, "--checkpoint", ck, "--resume")
    assert status == 0, err  # no NUL bytes, no truncation: it resumes
    assert len(read_rows(str(log))[0]) == len(rows) + 3


def test_an_existing_log_is_never_truncated(tmp_path, cli):
    log = tmp_path / "a.csv"
    assert cli(*BENCH, "--steps", 3, "--log", log, "--checkpoint", tmp_path / "a.json")[0] == 0
    before = log.read_bytes()
    err = one_line_2(cli, *BENCH, "--steps", 3, "--log", log, "--checkpoint", tmp_path / "b.json")
    assert "holds %d bytes already" % len(before) in err
    assert log.read_bytes() == before
    assert not (tmp_path / "b.json").exists() and not (tmp_path / "b.json.lock").exists()


@pytest.mark.parametrize("log,expected", [
    ("x.json", "are the same file"),
    ("x.json.lock", "is the lock file of --checkpoint"),
    (".x.json.a1b2.tmp", "is a save temporary of --checkpoint"),
])
def test_a_log_on_the_checkpoint_or_its_lock_is_refused(tmp_path, cli, log, expected):
    err = one_line_2(cli, *BENCH, "--steps", 3, "--log", tmp_path / log,
                     "--checkpoint", tmp_path / "x.json")
    assert expected in err, err
    assert os.listdir(tmp_path) == []  # nothing made, nothing deleted


def test_a_directory_a_fifo_and_an_empty_log_say_what_they_are(tmp_path, cli):
    (tmp_path / "d").mkdir()
    err = one_line_2(cli, *BENCH, "--steps", 3, "--checkpoint", tmp_path / "d")
    assert "--checkpoint '%s' is a directory" % (tmp_path / "d") in err
    os.mkfifo(tmp_path / "fifo")
    done = []
    t = threading.Thread(target=lambda: done.append(cli(*BENCH, "--steps", 3, "--log",
                                                        tmp_path / "fifo")))
    t.start()
    t.join(20)
    assert done, "--log FIFO blocked"
    assert done[0][0] == 2 and "is a FIFO (named pipe): expected a regular file" in done[0][2]
    (tmp_path / "empty.json").write_text("")
    err = one_line_2(cli, *BENCH, "--steps", 3, "--checkpoint", tmp_path / "empty.json",
                     "--resume")
    assert "checkpoint '%s' is empty" % (tmp_path / "empty.json") in err, err
    argv = BENCH + ["--steps", 3, "--log", tmp_path / "e.csv", "--checkpoint", tmp_path / "e.json"]
    assert cli(*argv)[0] == 0
    (tmp_path / "e.csv").write_bytes(b"")
    err = one_line_2(cli, *argv, "--resume")
    assert "log '%s' is empty, but checkpoint" % (tmp_path / "e.csv") in err, err


def test_a_moved_run_folder_resumes(tmp_path, cli):
    run = tmp_path / "run"
    run.mkdir()
    argv = BENCH + ["--steps", 4, "--log", run / "log.csv", "--checkpoint", run / "ck.json"]
    assert cli(*argv)[0] == 0
    moved = tmp_path / "elsewhere" / "run-copy"
    moved.parent.mkdir()
    os.rename(run, moved)
    status, _, err = cli(*BENCH, "--steps", 4, "--log", moved / "log.csv",
                         "--checkpoint", moved / "ck.json", "--resume")
    assert status == 0, err
    assert len(read_rows(str(moved / "log.csv"))[0]) == 8
