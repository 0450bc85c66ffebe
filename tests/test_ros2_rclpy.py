"""The rclpy transport against the real ROS 2 client (rclpy of ROS 2 Jazzy, Fast DDS).

The test extra installs ``ros-jazzy-rclpy`` and the message packages on x86_64
Linux with CPython 3.10 to 3.12 (elsewhere these tests skip, and fail under CI).
Discovery stays on this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, set
by ``ros2_helpers``); every test has a domain id of its own.

One test uses a fake (``ros2_helpers_fake_rclpy``): the hazard messages, whose
package ``irobot_create_msgs`` is not on the package index, so no real client
here can carry them. Across vendors (rclpy and Cyclone DDS in separate
processes) see test_ros2_cross_vendor.py.
"""

import argparse
import sys

import pytest

import ros2_helpers as helpers
from support import wait_until

helpers.require("sim.world")
helpers.require("rclpy", "pip install -e '.[test]' (ros-jazzy-rclpy: x86_64 Linux, "
                         "CPython 3.10-3.12)")

from minitaxis import robot  # noqa: E402
from minitaxis.errors import DriveError  # noqa: E402
from hal.optional_packages import PackageMissing  # noqa: E402
from hal.ros2 import create3, light, messages, session, transport  # noqa: E402

DRIVE_KINDS = session.DRIVE_KINDS




def test_auto_picks_rclpy_only_when_it_carries_what_the_command_uses(monkeypatch):
    assert transport.choose("auto", (messages.ILLUMINANCE,)) == (
        "rclpy", "rclpy can carry every message this command uses")
    chosen, why = transport.choose("auto", DRIVE_KINDS)
    assert chosen == "dds"  # irobot_create_msgs is not installed here: dds carries hazards
    assert why == ("rclpy cannot carry hazards: the ROS 2 message package 'irobot_create_msgs' "
                   "is missing (sudo apt install ros-humble-irobot-create-msgs)")
    helpers.hide(monkeypatch, "cyclonedds")
    chosen, why = transport.choose("auto", DRIVE_KINDS, required=DRIVE_KINDS[:2])
    assert chosen == "rclpy" and why.endswith("cyclonedds is not installed either, so rclpy "
                                              "without it")
    assert transport.choose("auto", DRIVE_KINDS)[0] == "dds"  # hazards required: refuse there
    with pytest.raises(PackageMissing, match="no transport can serve this command: rclpy "
                                             "cannot carry hazards: .* and transport 'dds' "
                                             "needs the cyclonedds package"):
        transport.open_transport("auto", helpers.domain_id(), DRIVE_KINDS)


def test_a_missing_rmw_is_found_before_rcl_would_end_the_process(monkeypatch):
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
    assert transport.rmw_missing().startswith("RMW_IMPLEMENTATION=rmw_cyclonedds_cpp, but that "
                                              "middleware is not installed")
    assert transport.choose("auto", (messages.ILLUMINANCE,))[0] == "dds"
    with pytest.raises(PackageMissing, match="sudo apt install ros-humble-rmw-cyclonedds-cpp"):
        transport.open_transport("rclpy", helpers.domain_id())
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")  # installed: the wheel
    assert transport.rmw_missing() is None


@pytest.fixture
def domain():
    return helpers.domain_id()


@pytest.fixture
def twin_over_rclpy(domain):
    tr = transport.open_transport("rclpy", domain)
    try:
        with helpers.serving_twin(tr) as twin:
            yield twin
    finally:
        tr.close()


def test_endpoints_have_the_create3_names_types_and_qos(domain):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    tr = transport.open_transport("rclpy", domain)
    drive = create3.Create3Drive(tr, "robot_1", wait=False)
    observer = transport.open_transport("rclpy", domain)
    node = observer._node
    try:
        assert wait_until(lambda: node.get_subscriptions_info_by_topic("/robot_1/odom"))
        assert wait_until(lambda: node.get_publishers_info_by_topic("/robot_1/cmd_vel"))
        cmd = node.get_publishers_info_by_topic("/robot_1/cmd_vel")[0]
        assert cmd.topic_type == "geometry_msgs/msg/Twist"
        assert (cmd.qos_profile.reliability, cmd.qos_profile.durability) == (
            ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)  # (depth is not announced)
        for topic, kind in (("/robot_1/odom", "nav_msgs/msg/Odometry"),
                            ("/robot_1/battery_state", "sensor_msgs/msg/BatteryState")):
            assert wait_until(lambda: node.get_subscriptions_info_by_topic(topic))
            sub = node.get_subscriptions_info_by_topic(topic)[0]
            assert sub.topic_type == kind
            assert sub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert node.get_subscriptions_info_by_topic("/robot_1/hazard_detection") == []
        assert "irobot_create_msgs" in drive.hazards_missing
    finally:
        drive.close()
        tr.close()
        observer.close()


def test_drive_and_light_over_rclpy_against_the_twin(twin_over_rclpy, domain):
    twin = twin_over_rclpy
    assert "is not published" in twin.hazards_missing  # no irobot_create_msgs: no hazards
    tr = transport.open_transport("rclpy", domain)
    drive = create3.Create3Drive(tr, "/robot_1", odom_timeout_s=10.0)
    sensor = light.RosLight(tr, "/light", first_timeout_s=10.0)
    try:
        assert drive.pose() == pytest.approx((0.6, 3.0, 3.14159265), abs=1e-6)
        assert sensor.read() > 0.0 and sensor.read() > 0.0
        assert wait_until(lambda: drive.battery() is not None)
        assert drive.battery().percentage == pytest.approx(1.0)
        drive.command(9.0, 0.0)  # clipped to 0.306 m/s, towards the wall at x = 0
        assert wait_until(lambda: drive.odometry()[0].linear == robot.MAX_LINEAR_M_S)
        assert wait_until(lambda: twin.state()["bumps"] == 1)  # the twin's reflex acts alone
        assert drive.hazard() is None
        drive.stop()
        assert wait_until(lambda: drive.odometry()[0].linear == 0.0)
    finally:
        drive.close()
        sensor.close()
        tr.close()


def test_other_domain_sees_nothing_and_says_what_to_check(twin_over_rclpy, domain):
    tr = transport.open_transport("rclpy", (domain + 1) % 233)
    try:
        with pytest.raises(DriveError) as e:
            create3.Create3Drive(tr, "/robot_1", odom_timeout_s=0.5)
        assert "here %d" % ((domain + 1) % 233) in str(e.value)
        assert "RMW_IMPLEMENTATION here is the ROS 2 default" in str(e.value)
    finally:
        tr.close()


def test_plugin_drive_and_sensor_share_one_transport(twin_over_rclpy, domain, capsys):
    from hal.ros2 import plugin

    args = argparse.Namespace(domain_id=domain, transport="rclpy", odom_timeout=10.0,
                              max_reading_age=1.0, hazards="auto", drive="create3:/robot_1",
                              sensor="ros:/light")
    drive = plugin.open_drive("create3:/robot_1", args)
    sensor = plugin.open_sensor("ros:/light", args)
    try:
        assert sensor.transport._inner is drive.transport._inner  # one rclpy context for both
        assert sensor.read() > 0.0
        assert "rclpy transport, ROS domain %d" % domain in drive.describe()
    finally:
        drive.close()
        assert sensor.read() > 0.0  # the sensor still holds the transport
        sensor.close()
    assert session._shared == {}
    err = capsys.readouterr().err
    assert [line for line in err.splitlines() if "irobot_create_msgs" in line] == [
        line for line in err.splitlines() if line.startswith("minitaxis: hazards: ")]
    args.hazards = "required"
    with pytest.raises(PackageMissing, match="--hazards required, but"):
        plugin.open_drive("create3:/robot_1", args)
    assert session._shared == {}


def test_values_survive_the_real_rclpy_messages_both_ways():
    from hal.ros2 import rclpy_transport as rt

    cases = [
        (messages.TWIST, messages.Velocity(0.25, -1.5)),
        (messages.ODOMETRY, messages.Odom(1700000000.25, 1.0, -2.0, 0.5, 0.1, -0.2)),
        (messages.ILLUMINANCE, messages.Light(1700000000.5, 321.5, 0.0)),
        (messages.BATTERY, messages.Battery(1700000002.0, 0.5, 15.5)),
    ]
    for kind, value in cases:
        cls = rt._message_class(kind)
        assert cls.__module__.startswith(messages.ROS_TYPES[kind][0])  # the real package
        assert rt._decode(kind, rt._encode(kind, cls, value)) == pytest.approx(value), kind


def test_hazards_survive_the_messages_with_a_fake_irobot_create_msgs(monkeypatch):
    """A fake: irobot_create_msgs is not on the package index, so no real client here can
    carry hazards. The fake's message classes check field types as generated ones do."""
    import ros2_helpers_fake_rclpy as fake

    fake.install(monkeypatch)
    try:
        from hal.ros2 import rclpy_transport as rt

        value = messages.Hazards(1700000001.0, (messages.BUMP, messages.CLIFF))
        msg = rt._encode(messages.HAZARDS, rt._message_class(messages.HAZARDS), value)
        assert [d.type for d in msg.detections] == [1, 2]
        assert rt._decode(messages.HAZARDS, msg) == value
    finally:
        sys.modules.pop("hal.ros2.rclpy_transport", None)
