"""``minitaxis run --bag DIR``: the run as a rosbag2 (MCAP), checked message by message against its log.

Every bag here is opened with rosbags' own reader (``rosbags.highlevel.AnyReader``
over ``rosbags.rosbag2.Reader``), not with ours, and decoded with the message
definitions the bag carries (an empty type store). The runs are real processes: on the bench (the emulated
TSL2591) and against the twin over Cyclone DDS on loopback; the crash is a
real SIGKILL at random instants.
"""

import io
import math
import os
import random
import signal
import struct
import subprocess
import sys
import time
import types

import pytest

import ros2_helpers as helpers
from support import wait_until

helpers.require("rosbags.rosbag2")

from hal.ros2 import bag, messages  # noqa: E402
from minitaxis import robot  # noqa: E402
from minitaxis.trace import CsvTrace, read_rows  # noqa: E402

BENCH = ("--sensor", "tsl2591:emulated=200", "--drive", "none")


def rosbags_messages(path):
    """``[(topic, msgtype, ns, message)]`` as rosbags' reader gives them, decoded with the
    message definitions the bag carries (an empty type store: no code or types of ours)."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn, ns, raw in reader.messages():
            out.append((conn.topic, conn.msgtype, ns, reader.deserialize(raw, conn.msgtype)))
    return out


def summary_start(bag_dir):
    """The footer's summary offset: 0 for a bag cut short, the summary's start once closed."""
    with open(os.path.join(bag_dir, os.path.basename(bag_dir) + ".mcap"), "rb") as f:
        f.seek(-37 + 9, 2)
        return struct.unpack("<Q", f.read(8))[0]


def check_against_log(bag_dir, log, poses=False):
    """Every decision of the bag equals its row of the log; the reading, odometry and command
    of the same decision agree with it. Returns (rows, decisions)."""
    rows, _, _ = read_rows(str(log))
    got = rosbags_messages(bag_dir)
    at = {}
    for topic, msgtype, ns, msg in got:
        at.setdefault(ns, {})[msgtype] = msg
    decisions = [(ns, m) for _, msgtype, ns, m in got if msgtype == bag.DECISION_MSGTYPE]
    assert len(decisions) <= len(rows)
    for row, (ns, d) in zip(rows, decisions):
        assert float("%.6f" % d.t) == row.t
        assert (d.hazard or None) == row.hazard
        same = at[ns]
        if row.hazard is None:
            assert (d.reading, d.phase, d.state, d.action, d.reward) == (
                row.reading, row.phase, row.state, row.action, row.reward)
            assert same[bag.ILLUMINANCE].illuminance == row.reading
        else:
            assert math.isnan(d.reading) and bag.ILLUMINANCE not in same
            cmd = same[bag.TWIST]
            assert (cmd.linear.x, cmd.angular.z) == (0.0, 0.0)  # paused: the drive stopped
        cmd = same[bag.TWIST]
        assert abs(cmd.linear.x) <= robot.MAX_LINEAR_M_S and abs(cmd.angular.z) <= 1.9
        if poses:
            odom = same[bag.ODOMETRY]
            p, q = odom.pose.pose.position, odom.pose.pose.orientation
            assert (p.x, p.y) == (row.x, row.y)
            heading = math.degrees(messages.quaternion_to_yaw(q.x, q.y, q.z, q.w))
            assert abs(math.remainder(heading - row.heading, 360.0)) < 1e-9
        else:
            assert bag.ODOMETRY not in same
    return rows, decisions, got


def test_a_bench_run_bag_matches_its_log_message_by_message(tmp_path):
    log, out = tmp_path / "run.csv", tmp_path / "run-bag"
    result = helpers.cli("run", *BENCH, "--steps", 25, "--interval", 0.1, "--log", log,
                         "--bag", out, domain=helpers.domain_id())
    assert result.returncode == 0, result.stderr
    assert "bag %s: 25 decisions" % out in result.stderr
    rows, decisions, got = check_against_log(out, log)
    assert len(decisions) == len(rows) == 25
    topics = dict((t, ty) for t, ty, _, _ in got)
    assert topics == {"/cmd_vel": bag.TWIST, bag.READING_TOPIC: bag.ILLUMINANCE,
                      bag.DECISION_TOPIC: bag.DECISION_MSGTYPE,
                      "/diagnostics": bag.DIAGNOSTIC_ARRAY}
    last = [m for t, _, _, m in got if t == "/cmd_vel"][-1]
    assert (last.linear.x, last.angular.z) == (0.0, 0.0)  # the stop on the way out
    assert [ns for _, _, ns, _ in got] == sorted(ns for _, _, ns, _ in got)
    for source in (out, log):  # report takes the bag as it takes the log: same refusal here
        shown = helpers.cli("report", source, "--peak", "4.5,5", domain=0)
        assert shown.returncode == 2 and "has no poses" in shown.stderr, shown.stderr
    diags = [m for _, ty, _, m in got if ty == bag.DIAGNOSTIC_ARRAY]
    assert diags and diags[-1].status[-1].message == "stopped: normal end"
    from rosbags.rosbag2 import Reader

    with Reader(out) as reader:  # the clean close: metadata.yaml counts every message
        assert reader.message_count == len(got)
    assert summary_start(out) > 0  # and the footer points at a summary


def test_a_twin_run_bag_matches_its_log_and_reports_as_the_log(tmp_path):
    domain = helpers.domain_id()
    log, out = tmp_path / "twin.csv", tmp_path / "twin-bag"
    helpers.require("cyclonedds")
    with helpers.TwinProcess(tmp_path, domain, "--namespace", "/robot_1") as twin:
        result = helpers.cli("run", "--drive", "create3:/robot_1", "--sensor", "ros:/light",
                             "--duration", 4, "--interval", 0.5, "--transport", "dds",
                             "--log", log, "--bag", out, domain=domain, timeout=120)
        twin.stop()
    assert result.returncode == 0, result.stderr
    rows, decisions, got = check_against_log(out, log, poses=True)
    assert len(decisions) == len(rows) == 8
    topics = set(t for t, _, _, _ in got)
    assert {"/robot_1/cmd_vel", "/robot_1/odom"} <= topics
    from sim import report

    from_log = report.load_log(str(log), (4.5, 5.0))[0].runs[0]
    from_bag = report.load_log(str(out), (4.5, 5.0), data=bag.trace_text(out).encode())[0].runs[0]
    assert from_bag.metrics == from_log.metrics
    assert (from_bag.x, from_bag.y) == (from_log.x, from_log.y)
    assert sorted(os.listdir(out)) == ["metadata.yaml", "twin-bag.mcap"]


def logged(log):
    """Lines of the log after its provenance (# lines): the header and the rows."""
    return sum(1 for line in log.read_text().splitlines(True)
               if line.endswith("\n") and not line.startswith("#"))


def test_sigkill_at_random_instants_leaves_a_readable_bag(tmp_path):
    rnd = random.Random(20261221)
    for k in range(4):
        log, out = tmp_path / ("k%d.csv" % k), tmp_path / ("k%d" % k)
        proc = helpers.spawn("run", *BENCH, "--interval", 0.1, "--log", log, "--bag", out,
                             domain=helpers.domain_id())
        want = rnd.randrange(2, 14)
        ok = wait_until(lambda: log.exists() and logged(log) > want,
                                timeout=60)
        time.sleep(rnd.uniform(0.0, 0.1))  # anywhere within a decision, writes included
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
        assert ok and proc.returncode == -signal.SIGKILL
        rows, decisions, got = check_against_log(out, log)  # rosbags reads it, every message
        assert summary_start(out) == 0  # no close ran: the summary-less footer of a commit
        assert len(rows) - 1 <= len(decisions) <= len(rows), (len(rows), len(decisions))
        assert len(decisions) >= want - 1


def test_sigint_closes_the_bag_and_the_last_command_is_a_stop(tmp_path):
    log, out = tmp_path / "i.csv", tmp_path / "i"
    proc = helpers.spawn("run", *BENCH, "--interval", 0.1, "--log", log, "--bag", out,
                         domain=helpers.domain_id())
    assert wait_until(lambda: log.exists() and logged(log) > 6, 60)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    rows, decisions, got = check_against_log(out, log)
    assert len(decisions) == len(rows)
    assert summary_start(out) > 0  # the way out closed the bag
    last = [m for t, _, _, m in got if t == "/cmd_vel"][-1]
    assert (last.linear.x, last.angular.z) == (0.0, 0.0)
    assert [m for _, ty, _, m in got if ty == bag.DIAGNOSTIC_ARRAY][-1].status[-1].message \
        == "stopped: interrupted (Ctrl-C)"


def test_an_existing_bag_directory_or_link_is_refused_and_left_alone(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere")
    for target, what in ((mine, "exists"), (link, "exists"),
                         (tmp_path / "no" / "bag", "does not exist")):
        result = helpers.cli("run", *BENCH, "--steps", 2, "--bag", target,
                             "--log", tmp_path / "x.csv", domain=helpers.domain_id())
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and what in lines[0] and str(target) in lines[0], lines
    assert os.listdir(mine) == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep"
    assert os.path.islink(link) and not (tmp_path / "nowhere").exists()
    assert not (tmp_path / "x.csv").exists()  # refused before anything was opened


def test_a_run_that_never_decides_leaves_no_bag(tmp_path):
    helpers.require("cyclonedds")
    out = tmp_path / "none"
    result = helpers.cli("run", "--drive", "create3", "--sensor", "tsl2591:emulated=200",
                         "--transport", "dds", "--odom-timeout", 0.5, "--bag", out,
                         "--steps", 3, domain=helpers.domain_id())
    assert result.returncode == 1, result.stderr  # no robot: no odometry
    assert "removed the empty bag" in result.stderr
    assert not out.exists()


def test_hazard_rows_and_the_trace_read_back_equal_the_trace_written(tmp_path):
    """In one process: what the bag gives back as a log is what the log writer wrote."""
    rec = bag.BagRecorder(tmp_path / "h", odom="/odom", sync=False)
    log = io.StringIO()
    trace = CsvTrace(log)
    pose = types.SimpleNamespace(value=None, pose=lambda: pose.value)
    trace.pose = pose
    rnd = random.Random(3)
    for k in range(40):
        hazard = "bump" if k % 9 == 4 else None
        odom = messages.Odom(None, rnd.uniform(-5, 5), rnd.uniform(-5, 5), 0.0, 0.1, 0.0)
        pose.value = (odom.x, odom.y, odom.heading)
        c = types.SimpleNamespace(phase=k % 2, state=k % 4, action=(k // 3) % 2,
                                  reward=-rnd.random(), linear=0.1, angular=-0.3)
        reading = None if hazard else rnd.uniform(0, 1e4)
        trace(0.25 * k + 1e-6, reading, c, hazard)
        rec.decision(0.25 * k + 1e-6, reading, c, hazard, odom,
                     (0.0, 0.0) if hazard else (c.linear, c.angular))
    rec.close()
    assert bag.trace_text(tmp_path / "h") == log.getvalue()
    rows = bag.decisions(tmp_path / "h")
    assert [r["hazard"] for r in rows].count("bump") == 4
    assert all(r["command"] == (0.0, 0.0) for r in rows if r["hazard"])


def test_report_refuses_a_directory_that_is_not_a_run_bag(tmp_path):
    other = tmp_path / "other"
    rec = bag.BagRecorder(other, sync=False)  # a bag with no decision topic messages
    rec.close()
    result = helpers.cli("report", other, "--peak", "1,1", domain=0)
    assert result.returncode == 2
    assert "holds no minitaxis_msgs/msg/Decision messages" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_the_bag_benchmark_runs(tmp_path):
    proc = subprocess.run([sys.executable, str(os.path.join(
        os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools", "bench_bag.py")),
        "--dir", str(tmp_path), "--decisions", "10"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert [line.split()[0] for line in proc.stdout.splitlines()[1:4]] == ["log", "bag", "bag"]
    assert os.listdir(tmp_path) == []  # its files went with its temporary directory


def test_a_bag_that_cannot_be_written_ends_the_run_with_the_drive_stopped(tmp_path, capsys,
                                                                          monkeypatch):
    """A full disk under the bag: exit status 1 naming the bag, and the drive's last word is
    its stop (the bench drive prints what it is told)."""
    from minitaxis.cli import main

    real = bag.BagRecorder.decision
    calls = []

    def failing(self, *a, **kw):
        calls.append(1)
        if len(calls) == 4:
            raise OSError(28, "No space left on device")
        return real(self, *a, **kw)

    monkeypatch.setattr(bag.BagRecorder, "decision", failing)
    status = main(["run", *BENCH, "--steps", "10", "--interval", "0.1", "--bag",
                   str(tmp_path / "full"), "--log", str(tmp_path / "full.csv")])
    out, err = capsys.readouterr()
    assert status == 1
    assert "cannot write the bag" in err and "No space left on device" in err
    assert out.strip().splitlines()[-1] == "drive: stop"
    rows, decisions, _ = check_against_log(tmp_path / "full", tmp_path / "full.csv")
    assert len(decisions) == 3 and len(rows) == 4  # the log has the row the bag could not take
