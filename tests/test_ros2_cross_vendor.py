"""Across DDS vendors: real rclpy (Fast DDS) and Cyclone DDS, in separate processes.

Every test has a ROS domain id of its own and discovery stays on loopback
(Cyclone: ``ros2_helpers.LOOPBACK_URI``; rclpy: ``ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST``). What is measured here is what a Jetson on rclpy meets when the
robot (or the twin) speaks another vendor's DDS, and the other way round:

- the rclpy transport drives the twin served on dds, and ``run`` goes on
  without the hazard topic (no ``irobot_create_msgs`` here), saying so once;
- the dds transport drives a Create 3 stand-in written on plain rclpy;
- ``publish-light`` on one transport feeds ``run`` on the other;
- values arrive equal both ways (Twist, Odometry, Illuminance, BatteryState);
- after SIGKILL of the controller, the robot stops 0.5 s after the last command.
"""

import json
import math
import subprocess
import sys
import time

import pytest

import ros2_helpers as helpers
from support import wait_until

helpers.require("cyclonedds")
helpers.require("sim.world")
helpers.require("rclpy", "pip install -e '.[test]' (ros-jazzy-rclpy: x86_64 Linux, "
                         "CPython 3.10-3.12)")

from minitaxis import robot  # noqa: E402
from hal.ros2 import contract, create3, messages, transport  # noqa: E402

NS = "/robot_1"
HAZARD_NOTE = ("minitaxis: hazards: %s/hazard_detection is not read (the Create 3's own "
               "reflexes still act): the ROS 2 message package 'irobot_create_msgs' is missing"
               % NS)


pytestmark = pytest.mark.usefixtures("loopback")  # every test: DDS on loopback only


def test_run_over_rclpy_drives_the_twin_on_dds_without_hazards(tmp_path):
    domain = helpers.domain_id()
    with helpers.TwinProcess(tmp_path, domain, "--namespace", NS) as twin:
        result = helpers.cli("run", "--drive", "create3:%s" % NS, "--sensor", "ros:/light",
                             "--duration", 4, "--interval", 0.5, "--transport", "rclpy",
                             domain=domain, timeout=120)
        assert result.returncode == 0, result.stderr
        end = twin.events("cmd")[-1]
        twin.stop()
    summary = json.loads(twin.stdout)
    assert "Traceback" not in result.stderr
    notes = [line for line in result.stderr.splitlines() if "irobot_create_msgs" in line]
    assert len(notes) == 1 and notes[0].startswith(HAZARD_NOTE), result.stderr
    assert "sudo apt install ros-humble-irobot-create-msgs" in notes[0]
    assert summary["commands"] >= 4 * 10  # kept alive at >= 10 Hz across vendors
    assert summary["watchdog_stops"] == 0
    assert (end["linear"], end["angular"]) == (0.0, 0.0)  # the run's way out stopped it


def test_auto_says_which_transport_it_chose_and_why(tmp_path):
    domain = helpers.domain_id()
    with helpers.TwinProcess(tmp_path, domain):
        drive = helpers.cli("probe", "--drive", "create3", domain=domain)
        light = helpers.cli("probe", "--sensor", "ros:/light", "--count", 2, domain=domain)
    assert drive.returncode == 0, drive.stdout + drive.stderr
    assert ("(--transport auto chose dds: rclpy cannot carry hazards: the ROS 2 message "
            "package 'irobot_create_msgs' is missing (sudo apt install "
            "ros-humble-irobot-create-msgs))") in drive.stdout
    assert "hazard: none" in drive.stdout
    assert light.returncode == 0, light.stdout + light.stderr
    assert ("minitaxis: --transport auto chose rclpy: rclpy can carry every message this "
            "command uses") in light.stderr.splitlines()


def test_the_twin_on_rclpy_serves_a_dds_drive(tmp_path):
    domain = helpers.domain_id()
    with helpers.TwinProcess(tmp_path, domain, "--namespace", NS, "--pose", "1,3,0",
                             transport="rclpy") as twin:
        tr = transport.open_transport("dds", domain)
        drive = create3.Create3Drive(tr, NS, odom_timeout_s=10.0)
        try:
            assert drive.pose() == pytest.approx((1.0, 3.0, 0.0))
            drive.command(0.2, 0.0)
            assert wait_until(lambda: drive.odometry()[0].linear == 0.2)
        finally:
            drive.close()
            tr.close()
        assert wait_until(lambda: twin.events("cmd") and twin.events("cmd")[-1]["linear"] == 0)
        notes = [l for l in twin.stderr().splitlines() if "irobot_create_msgs" in l]
    assert len(notes) == 1 and notes[0].startswith(
        "minitaxis twin: hazards: %s/hazard_detection is not published" % NS)


def _kill_and_measure(controller, moving, last_command, stopped):
    """SIGKILL the controller once it has moved the robot a while; returns
    ``(kill -> last command, last command -> stop, kill -> stop)`` in seconds."""
    try:
        assert wait_until(moving)
        time.sleep(0.7)
    finally:
        t_kill = time.monotonic()
        controller.kill()  # SIGKILL: no stop(), no goodbye; only the robot's watchdog is left
        controller.wait()
    assert wait_until(lambda: stopped(t_kill) is not None)
    last, stop = last_command(), stopped(t_kill)
    print("kill -> last command %.3f s, last command -> stopped %.3f s, kill -> stopped %.3f s"
          % (last - t_kill, stop - last, stop - t_kill))
    return last - t_kill, stop - last, stop - t_kill


def test_sigkill_of_an_rclpy_controller_stops_the_twin_on_dds(tmp_path):
    domain = helpers.domain_id()
    with helpers.TwinProcess(tmp_path, domain, "--namespace", NS) as twin:
        controller = helpers.start_controller(domain, NS, 0.15, 0.0, transport="rclpy")
        measured = _kill_and_measure(
            controller, lambda: any(e["linear"] == 0.15 for e in twin.events("cmd")),
            lambda: max(e["time"] for e in twin.events("cmd") if e["linear"] == 0.15),
            lambda t: next((e["time"] for e in twin.events("watchdog") if e["time"] > t - 1),
                           None))
    after_kill, watchdog, total = measured
    assert after_kill < 0.1  # nothing but the messages in flight arrived after the kill
    assert watchdog == pytest.approx(robot.WATCHDOG_S, abs=1e-5)  # the twin's watchdog
    assert total <= robot.WATCHDOG_S + 0.1


def test_dds_drives_a_create3_stand_in_on_rclpy_and_sigkill_stops_it(tmp_path):
    domain = helpers.domain_id()
    record = tmp_path / "stand-in.csv"
    stand_in = helpers.start_stand_in(domain, NS, record)
    try:
        probe = helpers.cli("probe", "--drive", "create3:%s" % NS, "--transport", "dds",
                            domain=domain)
        assert probe.returncode == 0, probe.stdout + probe.stderr
        assert "odometry: yes" in probe.stdout and "battery: not published" in probe.stdout
        controller = helpers.start_controller(domain, NS, 0.15, 0.0, transport="dds")
        after_kill, watchdog, total = _kill_and_measure(
            controller, lambda: helpers.rows(record, "cmd"),
            lambda: max(r[0] for r in helpers.rows(record, "cmd") if r[2] == 0.15),
            lambda t: next((r[0] for r in helpers.rows(record, "watchdog") if r[0] > t - 1),
                           None))
    finally:
        stand_in.terminate()
        stand_in.wait(timeout=10)
    assert [r[2] for r in helpers.rows(record, "cmd")][-1] == 0.15  # the kill: no stop sent
    assert after_kill < 0.1
    assert watchdog == pytest.approx(robot.WATCHDOG_S, abs=0.06)  # the stand-in ticks at 20 Hz
    assert total <= robot.WATCHDOG_S + 0.15


@pytest.mark.parametrize("publisher,runner", [("rclpy", "dds"), ("dds", "rclpy")])
def test_publish_light_on_one_transport_feeds_run_on_the_other(publisher, runner):
    domain = helpers.domain_id()
    pub = helpers.spawn("publish-light", "--sensor", "tsl2591:emulated=250", "--rate", 10,
                        "--duration", 20, "--transport", publisher, domain=domain)
    try:
        result = helpers.cli("run", "--sensor", "ros:/light", "--drive", "none", "--steps", 4,
                             "--interval", 0.5, "--transport", runner, domain=domain)
    finally:
        pub.terminate()
        pub.communicate(timeout=20)
    assert result.returncode == 0, result.stderr
    readings = [float(line.split("reading ")[1].split()[0])
                for line in result.stdout.splitlines() if "reading " in line]
    assert len(readings) == 4 and all(240.0 < r < 260.0 for r in readings), result.stdout


ECHO = """
import json, sys, time
from hal.ros2 import contract, messages as m, transport
tr = transport.open_transport(sys.argv[1], int(sys.argv[2]))
def relay(kind):
    out = tr.publisher("/echo/out_" + kind, kind, contract.RELIABLE)
    def on_value(value):
        print(json.dumps([kind, list(value)]), flush=True)
        out.publish(value)
    tr.subscribe("/echo/in_" + kind, kind, contract.RELIABLE, on_value)
for kind in (m.TWIST, m.ODOMETRY, m.ILLUMINANCE, m.BATTERY):
    relay(kind)
print("ready", flush=True)
time.sleep(float(sys.argv[3]))
tr.close()
"""

SENT = {
    messages.TWIST: messages.Velocity(0.25, -1.5),
    messages.ODOMETRY: messages.Odom(1700000000.25, 1.5, -2.25, 0.5, 0.125, -0.375),
    messages.ILLUMINANCE: messages.Light(1700000000.5, 321.5, 0.25),
    messages.BATTERY: messages.Battery(1700000002.0, 0.5, 15.5),
}


def _same(a, b):
    """Equal field by field; the heading passes through a quaternion (float rounding)."""
    if isinstance(a, messages.Odom):
        return a._replace(heading=0.0) == b._replace(heading=0.0) and \
            math.isclose(a.heading, b.heading, abs_tol=1e-12)
    return a == b


@pytest.mark.parametrize("here,there", [("dds", "rclpy"), ("rclpy", "dds")])
def test_values_arrive_equal_both_ways(here, there):
    """``here`` publishes each kind; the echo process on ``there`` prints what it decoded
    (here -> there) and publishes it back (there -> here)."""
    domain = helpers.domain_id()
    echo = subprocess.Popen([sys.executable, "-c", ECHO, there, str(domain), "30"],
                            env=helpers.env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert echo.stdout.readline().strip() == "ready", echo.stderr.read()
    tr = transport.open_transport(here, domain)
    back = {}
    try:
        pubs = dict((k, tr.publisher("/echo/in_" + k, k, contract.RELIABLE)) for k in SENT)
        for kind in SENT:
            tr.subscribe("/echo/out_" + kind, kind, contract.RELIABLE,
                         lambda value, kind=kind: back.setdefault(kind, value))
        deadline = time.monotonic() + 15
        while len(back) < len(SENT) and time.monotonic() < deadline:
            for kind, pub in pubs.items():
                if kind not in back:
                    pub.publish(SENT[kind])
            time.sleep(0.1)
    finally:
        tr.close()
        echo.kill()
        out, _ = echo.communicate()
    heard = {}
    for line in out.splitlines():
        kind, fields = json.loads(line)
        heard.setdefault(kind, type(SENT[kind])(*fields))
    assert set(back) == set(SENT) == set(heard)
    for kind, value in SENT.items():
        assert _same(heard[kind], value), (here, "->", there, kind, heard[kind])
        assert _same(back[kind], value), (there, "->", here, kind, back[kind])


@pytest.mark.parametrize("argv", [
    ["probe", "--drive", "create3", "--transport", "rclpy"],
    ["twin", "--duration", "1", "--transport", "rclpy"],
    ["run", "--sensor", "ros:/light", "--drive", "none", "--steps", "1", "--transport", "rclpy"],
])
def test_a_missing_rmw_is_one_line_and_exit_2(argv):
    result = helpers.cli(*argv, domain=helpers.domain_id(),
                         extra_env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"})
    text = result.stdout + result.stderr
    assert result.returncode == 2, text
    assert "Traceback" not in text
    lines = [line for line in text.splitlines() if "rmw_cyclonedds_cpp" in line]
    assert len(lines) == 1 and "that middleware is not installed: sudo apt install " \
        "ros-humble-rmw-cyclonedds-cpp" in lines[0], text


def test_an_unreachable_robot_over_rclpy_is_one_line_and_exit_1():
    result = helpers.cli("probe", "--drive", "create3", "--transport", "rclpy",
                         "--odom-timeout", 0.5, domain=helpers.domain_id())
    assert result.returncode == 1, result.stdout + result.stderr
    assert "Traceback" not in result.stdout + result.stderr
    assert [line for line in result.stdout.splitlines() if line.startswith("error: ")][0] \
        .startswith("error: no odometry on /odom within 0.5 s over rclpy transport")


def test_hazards_required_refuses_on_rclpy_with_exit_2(tmp_path):
    domain = helpers.domain_id()
    result = helpers.cli("probe", "--drive", "create3", "--transport", "rclpy", "--hazards",
                         "required", domain=domain)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "error: --hazards required, but the ROS 2 message package 'irobot_create_msgs' " \
           "is missing" in result.stdout
    twin = helpers.cli("twin", "--duration", 1, "--transport", "rclpy", "--hazards",
                       "required", domain=domain)
    assert twin.returncode == 2 and "Traceback" not in twin.stderr, twin.stderr
    assert "--hazards required, but" in twin.stderr
