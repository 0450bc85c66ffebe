"""``/diagnostics``: what ``minitaxis run`` says about itself, checked from another process.

The levels (:mod:`hal.ros2.diagnostics`) are checked first against a clock and
a drive the test sets; then ``minitaxis run`` runs in a process of its own
against the twin (a third process), over real DDS on loopback with a domain id
per test, while this process listens on ``/diagnostics``: over Cyclone DDS and
over the real rclpy (Jazzy, Fast DDS), each publishing to the other. The bytes
of the messages are checked against rosbags in ``test_ros2_msgs.py``.
"""

import time
import types

import pytest

import ros2_helpers as helpers
from run_support import rows
from support import wait_until

helpers.require("cyclonedds")
helpers.require("sim.world")

from hal.ros2 import contract, diagnostics, messages, transport  # noqa: E402

NAMES = ["minitaxis: sensor", "minitaxis: odometry", "minitaxis: battery",
         "minitaxis: controller"]


# -- the levels, by their thresholds ------------------------------------------------------------

class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Drive:
    """What the monitor asks of a Create 3 drive, set by the test."""

    odom_timeout_s = 5.0

    def __init__(self):
        self.odom, self.age, self.charge = None, None, None

    def odometry(self):
        return self.odom, self.age

    def battery(self):
        return None if self.charge is None else messages.Battery(None, self.charge, 16.0)


def controller(phase=1):
    return types.SimpleNamespace(phase=phase, state=3, action=0, reward=-0.5)


def levels(monitor):
    return dict((s.name.split(": ")[1], (s.level, s.message)) for s in monitor.statuses())


def test_levels_follow_the_documented_thresholds():
    clock, drive = Clock(), Drive()
    m = diagnostics.RunMonitor("tsl2591:7", "create3", 1.5, drive=drive, clock=clock)
    got = levels(m)
    assert [s.name for s in m.statuses()] == NAMES
    assert {k: v[0] for k, v in got.items()} == dict.fromkeys(
        ("sensor", "odometry", "battery", "controller"), messages.STALE)
    m.decision(0.0, 200.0, controller(), None)
    drive.odom, drive.age, drive.charge = messages.Odom(1.0, 1, 2, 0.5, 0.2, 0.0), 0.05, 0.5
    got = levels(m)
    assert {k: v[0] for k, v in got.items()} == dict.fromkeys(got, messages.OK)
    assert got["controller"][1] == "phase 1 (active)"
    clock.t += diagnostics.SENSOR_WARN_INTERVALS * 1.5 + 0.01  # a decision overdue
    drive.age, drive.charge = diagnostics.ODOM_WARN_S + 0.01, diagnostics.BATTERY_WARN - 0.01
    got = levels(m)
    assert got["sensor"][0] == got["odometry"][0] == got["battery"][0] == messages.WARN
    assert got["controller"][0] == messages.OK  # 3 intervals before the controller warns
    clock.t += 1.5
    assert levels(m)["controller"][0] == messages.WARN
    drive.age, drive.charge = 5.01, diagnostics.BATTERY_ERROR - 0.01
    got = levels(m)
    assert got["odometry"][0] == got["battery"][0] == messages.ERROR
    m.decision(1.5, None, controller(), "bump")  # a hazard pauses the run
    clock.t += 3.1
    got = levels(m)
    assert got["controller"] == (messages.WARN, "paused by bump (the drive is stopped)")
    assert got["sensor"][0] == messages.WARN and got["sensor"][1].endswith("paused by bump")
    m.ended("sensor 'tsl2591:7' failed: saturated", fault="sensor 'tsl2591:7' failed: "
            "saturated", part="sensor")
    got = levels(m)
    assert got["sensor"] == (messages.ERROR, "sensor 'tsl2591:7' failed: saturated")
    assert got["controller"] == (messages.ERROR, "stopped: the sensor failed")


def test_a_bench_run_has_no_odometry_or_battery_and_ends_ok():
    m = diagnostics.RunMonitor("tsl2591:emulated", "none", 0.5, drive=object(), clock=Clock())
    m.decision(0.0, 3.0, controller(0), None)
    m.ended("normal end")
    statuses = m.statuses()
    assert [s.name for s in statuses] == [NAMES[0], NAMES[3]]
    assert statuses[1].level == messages.OK and statuses[1].message == "stopped: normal end"
    assert dict(statuses[1].values)["phase"] == "0 (passive)"


def test_a_failing_publish_ends_the_diagnostics_not_the_caller():
    class Broken:
        def publisher(self, *a):
            return types.SimpleNamespace(publish=self.fail)

        def fail(self, value):
            raise RuntimeError("network gone")

        def close(self):
            pass

    import io

    err = io.StringIO()
    m = diagnostics.RunMonitor("x", "none", 0.5, clock=Clock())
    pub = diagnostics.DiagnosticsPublisher(m, Broken(), period_s=0.01, err=err)
    assert wait_until(lambda: pub.failure is not None, 5.0)
    pub.close()
    assert err.getvalue().count("diagnostics stopped") == 1


# -- from another process, over real DDS -------------------------------------------------------

@pytest.fixture(autouse=True)
def on_loopback(loopback):
    """conftest's ``loopback`` for every test here: this process's DDS stays on loopback."""


def listen(kind, domain):
    """A transport of ``kind`` in this process and the ``(arrival, Diagnostics)`` it hears."""
    if kind == "rclpy":
        helpers.require("rclpy", "pip install -e '.[test]' (ros-jazzy-rclpy)")
    tr = transport.open_transport(kind, domain)
    heard = []
    tr.subscribe(messages.DIAGNOSTICS_TOPIC, messages.DIAGNOSTICS, contract.RELIABLE,
                 lambda d: heard.append((time.monotonic(), d)))
    return tr, heard


def by_name(array):
    return dict((s.name, s) for s in array.statuses)


@pytest.mark.parametrize("run_over, listen_over", [("dds", "rclpy"), ("rclpy", "dds")])
def test_a_run_publishes_its_state_at_1_hz(tmp_path, run_over, listen_over):
    if run_over == "rclpy":
        helpers.require("rclpy", "pip install -e '.[test]' (ros-jazzy-rclpy)")
    domain = helpers.domain_id()
    log = tmp_path / "run.csv"
    tr, heard = listen(listen_over, domain)
    try:
        with helpers.TwinProcess(tmp_path, domain) as twin:
            result = helpers.cli("run", "--drive", "create3", "--sensor", "ros:/light",
                                 "--duration", 4, "--interval", 0.5, "--transport", run_over,
                                 "--log", log, domain=domain, timeout=120)
            twin.stop()
        assert result.returncode == 0, result.stderr
        assert wait_until(lambda: heard and "stopped" in by_name(
            heard[-1][1])["minitaxis: controller"].message, 5.0), heard[-1:]
    finally:
        tr.close()
    arrays = [d for _, d in heard]
    assert all([s.name for s in d.statuses] == NAMES for d in arrays)
    assert 3 <= len(arrays) <= 4 + 3  # 1 Hz over 4 s, and the last one (discovery may miss one)
    decided = sum(1 for row in rows(log) if row["reading"])
    running = [by_name(d) for d in arrays[:-1]]
    assert any(s["minitaxis: controller"].level == messages.OK
               and dict(s["minitaxis: controller"].values)["decisions"] != "0" for s in running)
    steady = [s for s in running if s["minitaxis: sensor"].level == messages.OK]
    assert steady, [(s.name, s.level, s.message) for s in arrays[-2].statuses]
    for s in steady:
        assert s["minitaxis: odometry"].level == messages.OK
        assert s["minitaxis: battery"].level == messages.OK  # the twin's full battery
        assert dict(s["minitaxis: battery"].values)["charge %"] == "100.0"
        assert float(dict(s["minitaxis: sensor"].values)["reading age s"]) <= 1.0
    last = by_name(arrays[-1])
    assert last["minitaxis: controller"].level == messages.OK
    assert last["minitaxis: controller"].message == "stopped: normal end"
    assert dict(last["minitaxis: controller"].values)["decisions"] == str(decided)
    counts = [int(dict(by_name(d)["minitaxis: controller"].values)["decisions"])
              for d in arrays]
    assert counts == sorted(counts) and counts[-1] == decided


def test_a_sensor_that_never_reads_is_stale_then_an_error(tmp_path):
    domain = helpers.domain_id()
    tr, heard = listen("dds", domain)
    try:
        with helpers.TwinProcess(tmp_path, domain):
            result = helpers.cli("run", "--drive", "create3", "--sensor", "ros:/nothing",
                                 "--duration", 10, "--odom-timeout", 2.5, "--transport", "dds",
                                 domain=domain, timeout=120)
        assert result.returncode == 1, result.stderr
        assert wait_until(lambda: heard and by_name(heard[-1][1])[
            "minitaxis: sensor"].level == messages.ERROR, 5.0)
    finally:
        tr.close()
    first, last = by_name(heard[0][1]), by_name(heard[-1][1])
    assert first["minitaxis: sensor"].level == messages.STALE
    assert first["minitaxis: sensor"].message == "no reading yet"
    assert "no sensor_msgs/Illuminance on /nothing" in last["minitaxis: sensor"].message
    assert last["minitaxis: controller"].level == messages.ERROR
    assert last["minitaxis: odometry"].level == messages.OK  # the robot was there all along


def test_a_bench_run_publishes_with_diagnostics_on(tmp_path):
    domain = helpers.domain_id()
    tr, heard = listen("dds", domain)
    try:
        result = helpers.cli("run", "--drive", "none", "--sensor", "tsl2591:emulated=200",
                             "--steps", 4, "--interval", 0.5, "--diagnostics", "on",
                             "--transport", "dds", domain=domain, timeout=120)
        assert result.returncode == 0, result.stderr
        assert wait_until(lambda: heard and "stopped" in by_name(
            heard[-1][1])["minitaxis: controller"].message, 5.0)
    finally:
        tr.close()
    assert all([s.name for s in d.statuses] == [NAMES[0], NAMES[3]] for _, d in heard)
    last = by_name(heard[-1][1])
    assert dict(last["minitaxis: controller"].values)["decisions"] == "4"
    assert dict(last["minitaxis: sensor"].values)["spec"] == "tsl2591:emulated=200"
