"""``minitaxis publish-light``: a local sensor's readings reach ``ros:TOPIC`` in another process.

The publisher runs the real TSL2591 driver on the emulated chip
(``tsl2591:emulated=LUX``) in a child process; this process reads the topic
with the same ``RosLight`` sensor that ``minitaxis run --sensor ros:TOPIC`` uses.
"""

import json
import math
import subprocess
import sys

import pytest

import ros2_helpers as helpers  # noqa: E402

helpers.require("cyclonedds")
helpers.require("hal.specs")
from hal.ros2 import transport  # noqa: E402
from hal.ros2.light import RosLight  # noqa: E402


def test_readings_of_a_local_sensor_arrive_on_the_topic(loopback):
    domain = helpers.domain_id()
    proc = subprocess.Popen(
        [sys.executable, "-c", helpers.MAIN, "publish-light", "--sensor", "tsl2591:emulated=250",
         "--topic", "/lab/lux", "--rate", "10", "--duration", "4", "--transport", "dds",
         "--domain-id", str(domain)],
        env=helpers.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with transport.open_transport("dds", domain) as tr:
            light = RosLight(tr, "/lab/lux", max_age_s=0.5, first_timeout_s=10.0)
            readings = [light.read() for _ in range(6)]
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    # the emulated chip is lit with 250 lux; the driver's lux formula gives about that back
    assert all(math.isfinite(r) and r == pytest.approx(250, rel=0.1) for r in readings), readings
    summary = json.loads(out)
    assert summary["topic"] == "/lab/lux" and summary["failed_reads"] == 0
    assert 25 <= summary["published"] <= 41  # 10 Hz for 4 s, give or take the edges
    assert "sensor_msgs/Illuminance on /lab/lux at 10 Hz" in err


def test_a_sensor_that_cannot_be_opened_is_exit_status_1(loopback):
    result = helpers.cli("publish-light", "--sensor", "serial:/dev/minitaxis-no-such-port",
                         "--duration", "1", "--transport", "dds", domain=helpers.domain_id())
    assert result.returncode == 1
    assert "minitaxis-no-such-port" in result.stderr


@pytest.mark.parametrize("argv, needle", [
    (["--rate", "0"], "--rate 0.0 is invalid"),
    (["--topic", "/bad topic"], "is not a ROS 2 name"),
    (["--rate", "50"], "faster than the sensor's integration time"),
])
def test_bad_options_are_usage_errors(loopback, argv, needle):
    result = helpers.cli("publish-light", "--sensor", "tsl2591:emulated", "--duration", "1",
                         "--transport", "dds", *argv, domain=helpers.domain_id())
    assert result.returncode == 2, result.stderr
    assert needle in result.stderr


@pytest.mark.parametrize("argv", [
    ["publish-light", "--sensor", "tsl2591:emulated", "--duration", "1"],
    ["twin", "--duration", "1"],
    ["run", "--sensor", "tsl2591:emulated", "--drive", "create3", "--steps", "1"],
    ["run", "--sensor", "ros:/light", "--drive", "none", "--steps", "1"],
    ["probe", "--drive", "create3"],
    ["probe", "--sensor", "ros:/light"],
])
def test_without_cyclonedds_every_command_says_which_extra_and_exits_2(argv):
    """One exit status (2, a setup problem) for a missing optional package, in every command,
    with one line naming the package and both ways to install it; never a traceback.
    rclpy is hidden too: with it (the test extra installs it) auto would pick rclpy."""
    result = helpers.cli(*argv, domain=helpers.domain_id(), hidden=("cyclonedds", "rclpy"))
    text = result.stdout + result.stderr
    assert result.returncode == 2, text
    assert "Traceback" not in text
    lines = [l for l in text.splitlines() if "cyclonedds" in l]
    assert len(lines) == 1, text
    assert "needs the cyclonedds package, which is not installed" in lines[0]
    assert "pip install -e '.[dds]' in the minitaxis repository" in lines[0]
    assert "rclpy" in lines[0]


@pytest.mark.parametrize("package,spec", [("smbus2", "tsl2591:1"), ("serial", "serial:/dev/x")])
def test_without_the_hal_packages_publish_light_and_run_exit_2(package, spec):
    for argv in (["publish-light", "--sensor", spec, "--duration", "1"],
                 ["run", "--sensor", spec, "--drive", "none", "--steps", "1"]):
        result = helpers.cli(*argv, domain=helpers.domain_id(), hidden=(package,))
        assert result.returncode == 2, result.stderr
        assert "pip install -e '.[hal]'" in result.stderr and "Traceback" not in \
            result.stderr
