"""The ROS 2 adapter's own logic: names, domain ids, specs and options, argument checks.

Everything here runs in one process; the middleware where one is needed is
real Cyclone DDS on loopback (see test_ros2_twin.py for the multi-process tests).
"""

import argparse
import math
import re
import sys
import time

import pytest
from hypothesis import given, strategies as st

from minitaxis.errors import BadParameter, BadReading, DriveError, UsageError
from hal.ros2 import messages, names, plugin, session

import ros2_helpers as helpers
from support import wait_until


@pytest.mark.parametrize("text, expected", [
    ("", ""), ("/", ""), ("robot_1", "/robot_1"), ("/robot_1/", "/robot_1"),
    ("/a/b_2", "/a/b_2")])
def test_namespaces_are_normalised(text, expected):
    assert names.namespace(text) == expected


@pytest.mark.parametrize("bad", ["9robot", "/robot-1", "/a//b", "robot 1", "/ä"])
def test_bad_namespaces_are_rejected_with_the_rule(bad):
    with pytest.raises(BadParameter, match="not a ROS 2 name"):
        names.namespace(bad)


def test_topics_resolve_like_ros2():
    assert names.topic("cmd_vel", "/robot_1") == "/robot_1/cmd_vel"
    assert names.topic("cmd_vel") == "/cmd_vel"
    assert names.topic("/light", "/robot_1") == "/light"  # absolute names ignore the namespace
    assert names.dds_topic("/robot_1/odom") == "rt/robot_1/odom"
    with pytest.raises(BadParameter, match="empty"):
        names.topic("/")


def test_domain_id_comes_from_the_option_then_ros_domain_id_then_zero():
    assert names.domain_id(None, {}) == 0
    assert names.domain_id(None, {"ROS_DOMAIN_ID": " 42 "}) == 42
    assert names.domain_id(7, {"ROS_DOMAIN_ID": "42"}) == 7
    for bad in ("x", "-1", "233", "1.5"):
        with pytest.raises(BadParameter, match="ROS_DOMAIN_ID"):
            names.domain_id(None, {"ROS_DOMAIN_ID": bad})
    with pytest.raises(BadParameter, match="domain id=300"):
        names.domain_id(300)


@given(st.floats(-math.pi + 1e-9, math.pi))
def test_yaw_survives_the_quaternion(h):
    back = messages.quaternion_to_yaw(*messages.yaw_to_quaternion(h))
    assert back == pytest.approx(h, abs=1e-12)


@given(st.floats(0, 4e9))
def test_stamps_split_into_valid_time_fields(t):
    sec, nanosec = messages.split_stamp(t)
    assert 0 <= nanosec < 10 ** 9
    assert messages.join_stamp(sec, nanosec) == pytest.approx(t, abs=1e-6)


def test_only_bump_cliff_and_wheel_drop_pause_the_run():
    assert messages.pausing_hazard(()) is None
    assert messages.pausing_hazard((messages.BACKUP_LIMIT, messages.OBJECT_PROXIMITY)) is None
    assert messages.pausing_hazard((messages.STALL, messages.CLIFF)) == "cliff"
    assert messages.pausing_hazard((messages.WHEEL_DROP,)) == "wheel_drop"


def test_specs():
    assert session.drive_namespace("create3") == ""
    assert session.drive_namespace("create3:/robot_1") == "/robot_1"
    assert session.sensor_topic("ros:/light") == "/light"
    assert session.sensor_topic("ros:lab/lux") == "/lab/lux"
    for bad in ("create4", "roomba:/x"):
        with pytest.raises(UsageError, match="not a Create 3"):
            plugin.open_drive(bad, argparse.Namespace())
    for bad in ("ros:", "ros", "ros:/bad topic"):
        with pytest.raises(UsageError):
            plugin.open_sensor(bad, argparse.Namespace())


@pytest.mark.parametrize("option, value", [("odom_timeout", 0.0), ("max_reading_age", -1.0),
                                           ("domain_id", 999)])
def test_bad_ros_options_are_usage_errors(option, value):
    args = argparse.Namespace(transport="dds", **{option: value})
    with pytest.raises(UsageError):
        plugin.open_drive("create3", args)


def test_the_ros_options_fit_the_run_and_probe_parsers():
    helpers.require("minitaxis.cli.run_cmd")
    from minitaxis.cli import build_parser

    args = build_parser().parse_args(
        ["run", "--drive", "create3:/r1", "--sensor", "ros:/light", "--domain-id", "5",
         "--transport", "dds", "--odom-timeout", "2", "--max-reading-age", "0.7"])
    assert (args.domain_id, args.transport, args.odom_timeout, args.max_reading_age) == (
        5, "dds", 2.0, 0.7)
    args = build_parser().parse_args(["probe", "--drive", "create3"])
    assert args.transport == "auto" and args.domain_id is None


def test_without_cyclonedds_the_dds_transport_says_how_to_install_it(monkeypatch):
    from hal.ros2 import transport

    for name in [n for n in sys.modules if n.split(".")[0] == "cyclonedds"] + ["cyclonedds"]:
        monkeypatch.setitem(sys.modules, name, None)  # as if it were not installed
    monkeypatch.delitem(sys.modules, "hal.ros2.dds", raising=False)
    with pytest.raises(DriveError, match=re.escape("pip install -e '.[dds]' in the minitaxis repository")):
        transport.open_transport("dds", 0)


@pytest.fixture
def dds(loopback):
    helpers.require("cyclonedds")
    from hal.ros2 import transport

    tr = transport.open_transport("dds", helpers.domain_id())
    yield tr
    tr.close()


def test_drive_rejects_non_finite_commands_and_slow_keepalive(dds):
    from hal.ros2.create3 import Create3Drive

    with pytest.raises(BadParameter, match="keepalive_hz"):
        Create3Drive(dds, wait=False, keepalive_hz=5)
    drive = Create3Drive(dds, wait=False)
    try:
        for v, w in ((math.nan, 0.0), (0.0, math.inf), ("0.1", 0.0), (True, 0.0)):
            with pytest.raises(BadParameter):
                drive.command(v, w)
        assert drive.sent == 0  # nothing invalid went out
    finally:
        drive.close()


def test_stop_halts_the_keepalive(dds):
    from hal.ros2.create3 import STOP_REPEATS, Create3Drive

    drive = Create3Drive(dds, wait=False)
    try:
        drive.command(0.1, 0.0)
        time.sleep(0.3)
        assert drive.sent >= 4  # kept alive at 20 Hz
        drive.stop()
        after = drive.sent
        time.sleep(0.3)
        assert drive.sent == after  # nothing more once stopped
        assert drive.current == (0.0, 0.0)
    finally:
        drive.close()
    assert drive.sent == after + STOP_REPEATS  # close() stops once more


def test_a_non_finite_illuminance_is_a_bad_reading(dds):
    from hal.ros2 import contract
    from hal.ros2.light import LightPublisher, RosLight

    light = RosLight(dds, "/lux", max_age_s=0.5, first_timeout_s=5.0)
    with pytest.raises(BadReading):
        LightPublisher(dds, "/lux").publish(math.nan)  # the publisher refuses to send it
    raw = dds.publisher("/lux", messages.ILLUMINANCE, contract.SENSOR)
    time.sleep(0.3)
    raw.publish(messages.Light(None, math.nan, 0.0))  # someone else's publisher does send it
    with pytest.raises(BadReading, match="/lux"):
        light.read()


class BreakableTransport:
    """The real DDS transport, except that publishing raises ``broken`` once it is set
    (a network or middleware failure)."""

    def __init__(self, inner):
        self.inner = inner
        self.domain_id = inner.domain_id
        self.name = inner.name
        self.broken = None

    def publisher(self, topic, kind, qos):
        real = self.inner.publisher(topic, kind, qos)
        outer = self

        class Publisher:
            def publish(self, value):
                if outer.broken is not None:
                    raise outer.broken
                real.publish(value)

        return Publisher()

    def subscribe(self, topic, kind, qos, callback):
        return self.inner.subscribe(topic, kind, qos, callback)

    def describe(self):
        return self.inner.describe()

    def close(self):
        pass




def odometry_flowing(dds, drive):
    """Publish odometry on the drive's topic until the drive has some."""
    from hal.ros2 import contract

    odom = dds.publisher(drive.topics["odom"], messages.ODOMETRY, contract.SENSOR)
    return wait_until(lambda: odom.publish(messages.Odom(None, 0.0, 0.0, 0.0, 0.0, 0.0))
                      or drive.odometry()[0] is not None), odom


def test_a_keepalive_that_cannot_publish_fails_the_next_command_and_hazard(dds):
    from hal.ros2.create3 import Create3Drive

    net = BreakableTransport(dds)
    drive = Create3Drive(net, wait=False, odom_timeout_s=60.0)
    try:
        assert odometry_flowing(dds, drive)[0]
        drive.command(0.1, 0.0)
        assert drive.hazard() is None and drive.failure is None
        net.broken = OSError(101, "Network is unreachable")
        assert wait_until(lambda: drive.failure is not None)  # the keep-alive hit it
        message = ("the keep-alive failed to republish the command on /cmd_vel (OSError: "
                   "[Errno 101] Network is unreachable), so the robot has stopped")
        with pytest.raises(DriveError, match=re.escape(message)):
            drive.hazard()
        with pytest.raises(DriveError, match="keep-alive failed"):
            drive.command(0.1, 0.0)
        assert drive.current == (0.0, 0.0)  # nothing claims to be kept alive
    finally:
        drive.close()


def test_a_command_that_cannot_be_published_is_a_drive_error(dds):
    from hal.ros2.create3 import Create3Drive

    net = BreakableTransport(dds)
    drive = Create3Drive(net, wait=False)
    try:
        net.broken = OSError(101, "Network is unreachable")
        with pytest.raises(DriveError, match=r"publishing the command on /cmd_vel failed "
                                             r"\(OSError: \[Errno 101\] Network is unreachable\)"):
            drive.command(0.1, 0.0)
        assert drive.current == (0.0, 0.0)  # nothing is kept alive
    finally:
        drive.close()


def test_run_loop_ends_when_the_keepalive_fails(dds):
    """The run stops at the next decision instead of learning from a robot that stopped."""
    helpers.require("sim.world")
    from hal.ros2.create3 import Create3Drive
    from minitaxis.loop import LearnerController, run_loop
    from minitaxis.ports import MonotonicClock
    from sim.fields import GaussianField
    from sim.world import SimSensor, World

    net = BreakableTransport(dds)
    drive = Create3Drive(net, wait=False, odom_timeout_s=60.0)
    decisions = []

    def recorder(t, reading, controller, hazard):
        decisions.append(t)
        if len(decisions) == 3:  # the network fails while the command is being kept alive
            net.broken = OSError(101, "Network is unreachable")
            assert wait_until(lambda: drive.failure is not None)

    try:
        assert odometry_flowing(dds, drive)[0]
        sensor = SimSensor(World(), GaussianField(peak=(1.0, 0.0), noise=0.0))
        with pytest.raises(DriveError, match="keep-alive failed .* Network is unreachable"):
            run_loop(LearnerController(), sensor, drive, MonotonicClock(), interval=0.05,
                     max_steps=1000, hazards=drive, recorder=recorder)
        assert len(decisions) == 3  # not one decision more
    finally:
        drive.close()


def test_require_skips_without_ci_and_fails_under_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="minitaxis_no_such_module"):
        helpers.require("minitaxis_no_such_module")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match=r"\$CI is set"):
        helpers.require("minitaxis_no_such_module")
    with pytest.raises(pytest.fail.Exception, match="`mpy-cross` command is missing"):
        helpers.require_tool(None, "mpy-cross", "pip install mpy-cross")
    assert helpers.require("math") is math and helpers.require_tool("/x", "x", "") == "/x"
    assert [helpers.in_ci({"CI": v}) for v in ("true", "1", "", "false", "0")] == [
        True, True, False, False, False]
    assert helpers.in_ci({}) is False


@pytest.mark.parametrize("ci", [None, "true"])
def test_a_broken_cyclonedds_install_fails_ci_instead_of_skipping(ci):
    """The DDS message tests with cyclonedds unimportable: skipped locally, failed in CI."""
    import os
    import subprocess

    env = dict(os.environ)
    env.pop("CI", None)
    if ci:
        env["CI"] = ci
    code = ("import sys; sys.modules['cyclonedds'] = None; import pytest; "
            "sys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', '-n0', %r]))"  # here, hidden
            % os.path.join(os.path.dirname(__file__), "test_ros2_msgs.py"))
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                            text=True, timeout=120, cwd=os.path.dirname(os.path.dirname(__file__)))
    if ci:
        assert result.returncode != 0, result.stdout
        assert "the test environment is incomplete" in result.stdout
    else:
        assert result.returncode == 5, result.stdout  # pytest's "no tests ran": all skipped
        assert "1 skipped" in result.stdout and "cyclonedds cannot be imported" in result.stdout


def test_renamed_modules_are_gone_under_their_old_names():
    """No alias outlives a rename (CHANGELOG.md lists the old names and the new ones)."""
    import importlib

    for old in ("hal.missing", "hal.serial_device", "hal.ros2.values", "hal.ros2.msgs"):
        with pytest.raises(ModuleNotFoundError):
            importlib.import_module(old)
