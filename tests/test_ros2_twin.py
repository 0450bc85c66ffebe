"""The Create 3 adapter against the digital twin, over real Cyclone DDS between processes.

The twin (``minitaxis twin``) runs in another process on loopback-only DDS with
a domain id of this test run's own; the adapter (``hal.ros2.create3``,
``hal.ros2.light``) runs here, or in a third process that the test kills. What
the twin received and did is read from its event record (``--record``),
stamped on the system-wide monotonic clock.
"""

import math
import time

import pytest

import ros2_helpers as helpers  # noqa: E402
from support import wait_until  # noqa: E402

helpers.require("cyclonedds")
helpers.require("sim.world")

from minitaxis import robot  # noqa: E402
from minitaxis.errors import DriveError, StaleReading  # noqa: E402
from hal.ros2 import contract, create3, transport  # noqa: E402
from hal.ros2.light import RosLight  # noqa: E402
NS = "/robot_1"
START = (1.0, 3.0, 0.0)  # in the angled-lamp arena: 4.85 m of room ahead


@pytest.fixture(scope="module")
def twin(module_loopback, tmp_path_factory):
    domain = helpers.domain_id()
    with helpers.TwinProcess(tmp_path_factory.mktemp("twin"), domain, "--namespace", NS,
                             "--pose", "%g,%g,%g" % START) as proc:
        yield proc


@pytest.fixture(scope="module")
def drive(twin):
    tr = transport.open_transport("dds", twin.domain)
    d = create3.Create3Drive(tr, NS, odom_timeout_s=10.0)
    yield d
    d.close()
    tr.close()


def commands_since(twin, t):
    return [e for e in twin.events("cmd") if e["time"] >= t]


def test_commands_arrive_with_their_values_and_are_kept_alive(twin, drive):
    t0 = time.monotonic()
    drive.command(0.2, 0.3)
    time.sleep(1.6)  # more than three watchdog periods without a new decision
    drive.command(5.0, -9.0)  # beyond the limits: the adapter clips
    time.sleep(0.6)
    drive.stop()
    assert wait_until(lambda: len([c for c in commands_since(twin, t0)
                                   if c["linear"] == 0.0]) >= create3.STOP_REPEATS)
    cmds = commands_since(twin, t0)
    held = [c for c in cmds if c["linear"] == 0.2]
    assert held and all(c["angular"] == 0.3 for c in held)
    gaps = [b["time"] - a["time"] for a, b in zip(held, held[1:])]
    rate = (len(held) - 1) / (held[-1]["time"] - held[0]["time"])
    print("keep-alive: %.1f Hz over %.2f s, largest gap %.3f s"
          % (rate, held[-1]["time"] - held[0]["time"], max(gaps)))
    assert rate >= 10.0, "keep-alive at %.1f Hz, below 10 Hz" % rate
    assert max(gaps) < robot.WATCHDOG_S
    clipped = [c for c in cmds if c["linear"] not in (0.2, 0.0)]
    assert len(clipped) >= 5
    assert all((c["linear"], c["angular"]) == (robot.MAX_LINEAR_M_S, -robot.MAX_ANGULAR_RAD_S)
               for c in clipped)
    # the robot never stopped on its own while the adapter held a command
    assert not [e for e in twin.events("watchdog") if e["time"] >= t0]
    # stop(): zeros, several, and nothing after them
    tail = cmds[-create3.STOP_REPEATS:]
    assert all((c["linear"], c["angular"]) == (0.0, 0.0) for c in tail)
    time.sleep(0.3)
    assert commands_since(twin, t0)[-1]["linear"] == 0.0


def test_odometry_comes_back_and_moves_as_commanded(twin, drive):
    time.sleep(0.2)
    x0, y0, h0 = drive.pose()
    t0 = time.monotonic()
    drive.command(0.25, 0.0)
    assert wait_until(lambda: drive.odometry()[0].linear == 0.25)
    time.sleep(0.8)
    drive.stop()
    assert wait_until(lambda: drive.odometry()[0].linear == 0.0)
    time.sleep(0.2)
    x1, y1, h1 = drive.pose()
    cmds = commands_since(twin, t0)
    first = next(c for c in cmds if c["linear"] == 0.25)["time"]
    zero = next(c for c in cmds if c["linear"] == 0.0)["time"]
    forward = (x1 - x0) * math.cos(h0) + (y1 - y0) * math.sin(h0)
    lateral = -(x1 - x0) * math.sin(h0) + (y1 - y0) * math.cos(h0)
    # the twin held 0.25 m/s from the first command to the first zero: that distance, no other
    assert forward == pytest.approx(0.25 * (zero - first), abs=1e-4)
    assert forward > 0.15
    assert abs(lateral) < 1e-9 and h1 == pytest.approx(h0, abs=1e-12)

    t0 = time.monotonic()
    drive.command(0.0, 1.0)  # turn left in place
    time.sleep(0.8)
    drive.stop()
    assert wait_until(lambda: drive.odometry()[0].angular == 0.0)
    time.sleep(0.2)
    x2, y2, h2 = drive.pose()
    cmds = commands_since(twin, t0)
    first = next(c for c in cmds if c["angular"] == 1.0)["time"]
    zero = next(c for c in cmds if c["angular"] == 0.0)["time"]
    assert math.remainder(h2 - h1, 2 * math.pi) == pytest.approx(zero - first, abs=1e-4)
    assert (x2, y2) == (x1, y1)


def test_stop_leaves_the_robot_at_rest(twin, drive):
    drive.command(0.2, 0.5)
    time.sleep(0.5)
    drive.stop()
    assert wait_until(lambda: drive.odometry()[0].linear == 0.0)
    before = drive.pose()
    time.sleep(robot.WATCHDOG_S + 0.4)  # past the watchdog: nothing left to lapse
    odom, age = drive.odometry()
    assert age < 0.5
    assert (odom.linear, odom.angular) == (0.0, 0.0)
    assert drive.pose() == before
    assert drive.current == (0.0, 0.0)


def test_killing_the_controller_stops_the_robot_within_the_watchdog(twin, drive):
    controller = helpers.start_controller(twin.domain, NS, 0.15, 0.0)
    try:
        assert wait_until(lambda: drive.odometry()[0].linear == 0.15)
        time.sleep(0.7)
    finally:
        t_kill = time.monotonic()
        controller.kill()  # SIGKILL: no stop(), no goodbye; only the robot's watchdog is left
        controller.wait()
    assert wait_until(lambda: [e for e in twin.events("watchdog") if e["time"] > t_kill - 1])
    stopped = [e for e in twin.events("watchdog") if e["time"] > t_kill - 1][0]["time"]
    last = max(c["time"] for c in twin.events("cmd") if c["linear"] == 0.15)
    print("kill -> last command %.3f s, kill -> robot stopped %.3f s"
          % (last - t_kill, stopped - t_kill))
    assert stopped - last == pytest.approx(robot.WATCHDOG_S, abs=1e-5)  # the twin's watchdog
    assert last - t_kill < 0.1  # nothing but the messages in flight arrived after the kill
    assert stopped - t_kill <= robot.WATCHDOG_S + 0.1
    assert wait_until(lambda: drive.odometry()[0].linear == 0.0)
    at_rest = drive.pose()
    time.sleep(0.3)
    assert drive.pose() == at_rest


def test_the_wire_carries_ros2_names_types_qos_and_xcdr1(twin, drive):
    from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
    from cyclonedds.core import InstanceState, Policy, SampleState, ViewState
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds._clayer import ddspy_take
    from hal.ros2 import dds, dds_types

    dp = DomainParticipant(twin.domain)
    publications = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
    raw = DataReader(dp, Topic(dp, "rt/robot_1/odom", dds_types.Odometry),
                     qos=dds._QOS[contract.SENSOR])
    seen = {}
    assert wait_until(lambda: seen.update((p.topic_name, p) for p in publications.take(N=50))
                      or {"rt/robot_1/cmd_vel", "rt/robot_1/odom", "rt/light",
                          "rt/robot_1/hazard_detection", "rt/robot_1/battery_state"} <= set(seen))
    assert seen["rt/robot_1/cmd_vel"].type_name == "geometry_msgs::msg::dds_::Twist_"
    assert seen["rt/robot_1/odom"].type_name == "nav_msgs::msg::dds_::Odometry_"
    assert seen["rt/light"].type_name == "sensor_msgs::msg::dds_::Illuminance_"
    assert seen["rt/robot_1/hazard_detection"].type_name == \
        "irobot_create_msgs::msg::dds_::HazardDetectionVector_"
    cmd_qos = seen["rt/robot_1/cmd_vel"].qos
    assert isinstance(cmd_qos[Policy.Reliability], Policy.Reliability.Reliable)
    assert cmd_qos[Policy.History] == Policy.History.KeepLast(10)
    assert seen["rt/robot_1/odom"].qos[Policy.Reliability] == Policy.Reliability.BestEffort
    mask = SampleState.Any | ViewState.Any | InstanceState.Any
    samples = []
    assert wait_until(lambda: samples.extend(ddspy_take(raw._ref, mask, 5)) or samples)
    data, info = samples[0]
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little endian: XCDR1, what ROS 2 Humble speaks
    odom = dds_types.Odometry.deserialize(data)
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")


def test_light_over_ros_is_fresh_on_every_read(twin, drive):
    light = RosLight(drive.transport, "/light", max_age_s=0.5)
    readings = [light.read() for _ in range(5)]
    assert all(isinstance(r, float) and math.isfinite(r) for r in readings)
    assert light.received >= 5  # each read consumed a message of its own
    light.close()


def test_wrong_domain_id_is_an_error_naming_what_to_check(twin, loopback):
    other = (twin.domain + 1) % 233
    with transport.open_transport("dds", other) as tr:
        start = time.monotonic()
        with pytest.raises(DriveError) as e:
            create3.Create3Drive(tr, NS, odom_timeout_s=1.0)
        assert time.monotonic() - start < 5.0
    text = str(e.value)
    for needle in ("no odometry", "robot is on", "namespace", "/robot_1", "domain id",
                   "here %d" % other, "rmw_cyclonedds_cpp", "RMW_IMPLEMENTATION"):
        assert needle in text, needle


def test_wrong_namespace_is_an_error_too(twin, loopback):
    with transport.open_transport("dds", twin.domain) as tr:
        with pytest.raises(DriveError, match="robot_2/odom"):
            create3.Create3Drive(tr, "/robot_2", odom_timeout_s=1.0)


def test_probe_reports_odometry_rate_and_battery(twin, drive):
    import argparse
    import io

    from hal.ros2 import plugin

    args = argparse.Namespace(domain_id=twin.domain, transport="dds", odom_timeout=5.0)
    out = io.StringIO()
    assert plugin.probe_drive("create3:" + NS, args, out) == 0
    report = out.getvalue()
    assert "odometry: yes" in report and "/robot_1/odom" in report
    rate = float(report.split("odometry: yes, ")[1].split(" Hz")[0])
    assert 10.0 < rate < 30.0  # the twin publishes at 20 Hz
    assert "battery: 100 %" in report and "dds transport, ROS domain %d" % twin.domain in report


def test_probe_without_a_robot_fails_with_the_checklist(loopback):
    import argparse
    import io

    from hal.ros2 import plugin

    args = argparse.Namespace(domain_id=helpers.domain_id(), transport="dds", odom_timeout=0.5)
    out = io.StringIO()
    assert plugin.probe_drive("create3", args, out) == 1
    assert "odometry: none" in out.getvalue() and "check:" in out.getvalue()


def test_a_wall_pauses_the_run_until_the_reflex_backs_off(loopback, tmp_path):
    domain = helpers.domain_id()
    with helpers.TwinProcess(tmp_path, domain, "--pose", "0.5,3,180", name="wall") as twin, \
            transport.open_transport("dds", domain) as tr:
        drive = create3.Create3Drive(tr, "", odom_timeout_s=10.0)
        try:
            drive.command(0.3, 0.0)  # towards the wall at x = 0, 0.35 m away
            assert wait_until(lambda: drive.hazard() == "bump", timeout=5.0)
            drive.stop()  # what run_loop does while a hazard is reported
            x, _, _ = drive.pose()
            assert x == pytest.approx(robot.BODY_RADIUS_M, abs=0.02)
            assert wait_until(lambda: drive.hazard() is None, timeout=5.0)
            time.sleep(0.2)
            x_after, _, _ = drive.pose()
            assert x_after > robot.BODY_RADIUS_M + 0.05  # the reflex backed it off the wall
            assert twin.events("bump") and twin.events("clear")
        finally:
            drive.close()


def test_a_dead_light_publisher_makes_reads_stale(loopback, tmp_path):
    domain = helpers.domain_id()
    with transport.open_transport("dds", domain) as tr:
        twin = helpers.TwinProcess(tmp_path, domain, name="light")
        light = RosLight(tr, "/light", max_age_s=0.3, first_timeout_s=10.0)
        assert math.isfinite(light.read())
        twin.stop()
        time.sleep(0.4)
        with pytest.raises(StaleReading, match="/light"):
            light.read()


def test_losing_odometry_mid_run_is_a_drive_error(loopback, tmp_path):
    domain = helpers.domain_id()
    with transport.open_transport("dds", domain) as tr:
        twin = helpers.TwinProcess(tmp_path, domain, name="lost")
        drive = create3.Create3Drive(tr, "", odom_timeout_s=0.5)
        assert drive.hazard() is None
        twin.stop()
        time.sleep(0.7)
        with pytest.raises(DriveError, match="odometry on /odom stopped"):
            drive.hazard()
        drive.close()
