"""``minitaxis probe``: what answered, a few readings and their spread; every failure path."""

import os
import re
import sys

import pytest

from hal.emulated_serial import PtyDevice
from minitaxis.cli.probe_cmd import spread
from run_support import sim_plugin


def test_probe_a_serial_sensor(cli):
    with PtyDevice() as device:
        device.stream(["%d,%.2f" % (i, 100 + (i % 5)) for i in range(100000)], period_s=0.005,
                      fmt="%s")
        status, out, err = cli("probe", "--sensor", "serial:%s@9600" % device.port, "--field", 1,
                               "--count", 4)
    assert status == 0, err
    lines = out.splitlines()
    assert lines[0] == ("sensor 'serial:%s@9600': serial sensor on %s at 9600 baud, reading field "
                        "1 of comma-separated lines" % (device.port, device.port))
    readings = [l for l in lines if l.startswith("reading ")]
    assert len(readings) == 4
    for line in readings:  # each as sent, 6 significant digits, with the line it came from
        m = re.match(r"reading \d: (10\d\.\d{3}) \(as sent\)  \(line '\d+,([0-9.]+)'\)$", line)
        assert m and float(m.group(1)) == float(m.group(2)), line
    assert lines[-6] == "4 readings, as sent:"
    summary = lines[-5:]
    assert [l.split()[0] for l in summary] == ["mean", "min", "max", "spread", "sd"]
    assert len({len(l.split("  (")[0]) for l in summary}) == 1  # the numbers are aligned
    assert all(re.match(r"  \S+ +\d+\.\d{3}", l) for l in summary), summary
    values = [float(l.split()[1]) for l in summary]
    shown = [float(l.split()[2]) for l in readings]
    assert values[:4] == [pytest.approx(sum(shown) / 4, abs=1e-3), min(shown), max(shown),
                          pytest.approx(max(shown) - min(shown), abs=1e-3)]


def test_probe_the_emulated_tsl2591(cli):
    status, out, err = cli("probe", "--sensor", "tsl2591:emulated=25", "--gain", 428,
                           "--integration-ms", 200, "--count", 2)
    assert status == 0, err
    lines = out.splitlines()
    assert lines[0] == ("sensor 'tsl2591:emulated=25': TSL2591 (ID 0x50) at 0x29 on emulated, "
                        "gain 428x, integration 200 ms, auto-range off")
    assert re.match(r"reading 1: 2[45]\.\d{4} lux  \(ch0 \d+, ch1 \d+ counts, gain 428x, "
                    r"200 ms\)$", lines[1])
    assert lines[-6:] == ["2 readings, lux:", "  mean   %s" % lines[1].split()[2],
                          "  min    %s" % lines[1].split()[2], "  max    %s" % lines[1].split()[2],
                          "  spread  0.0000  (0 % of the mean)", "  sd      0.0000"]


def test_probe_reports_a_missing_bus_chip_or_port(cli):
    n = 99
    while os.path.exists("/dev/i2c-%d" % n):
        n += 1
    status, out, _ = cli("probe", "--sensor", "tsl2591:%d" % n)
    assert status == 1 and "not found" in out and "/dev/i2c-%d" % n in out
    status, out, _ = cli("probe", "--sensor", "tsl2591:emulated:0x39")
    assert status == 1 and "no TSL2591 answered at address 0x39" in out
    status, out, _ = cli("probe", "--sensor", "serial:/dev/ttyNOPE-minitaxis")
    assert status == 1 and "/dev/ttyNOPE-minitaxis" in out


def test_probe_reports_a_sensor_that_answers_nothing(cli):
    with PtyDevice() as device:
        status, out, _ = cli("probe", "--sensor", "serial:" + device.port, "--serial-timeout",
                             "0.2")
    assert status == 1
    assert "reading 1: failed: serial sensor on %s: no complete reading within 0.2 s" \
        % device.port in out


def test_probe_reports_saturation(cli):
    status, out, _ = cli("probe", "--sensor", "tsl2591:emulated=30000")
    assert status == 1 and "reading 1: failed" in out and "saturated" in out


def test_probe_drives(cli, monkeypatch):
    status, out, _ = cli("probe", "--drive", "none")
    assert status == 0 and "nothing moves" in out
    plugin = sim_plugin()
    monkeypatch.setitem(sys.modules, "hal.ros2.plugin", plugin)
    status, out, _ = cli("probe", "--drive", "create3:/r2", "--sim-plugin-flag")
    assert status == 0 and out == "simulated drive for create3:/r2\n"
    assert plugin.calls == [("probe_drive", "create3:/r2", True)]  # its own options reach it
    status, out, _ = cli("probe", "--sensor", "ros:/light", "--count", 2)
    assert status == 0 and plugin.calls[-1] == ("open_sensor", "ros:/light")


def test_probe_without_the_ros2_plugin_says_why(cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "hal.ros2.plugin", None)
    for argv in (["--drive", "create3"], ["--sensor", "ros:/light"]):
        status, _, err = cli(*["probe"] + argv)
        assert status == 2 and "is not available" in err and "'.[dds]'" in err


@pytest.mark.parametrize("argv,expected", [
    ([], "nothing to probe"),
    (["--sensor", "tsl2591:emulated", "--count", "0"], "--count 0 is invalid"),
    (["--drive", "tank"], "drive 'tank' is unknown"),
    (["--sensor", "gizmo"], "sensor 'gizmo' is unknown"),
])
def test_probe_usage_errors(argv, expected, cli):
    status, _, err = cli(*["probe"] + argv)
    assert status == 2 and expected in err


@pytest.mark.parametrize("value,decimals", [(200.01792, 3), (24.9986, 4), (0.0202, 5),
                                            (36000.5, 1), (123456.0, 0), (0.0, 5), (-5.0, 5)])
def test_readings_show_six_significant_digits(value, decimals):
    from minitaxis.cli.probe_cmd import decimals_for

    assert decimals_for(value) == decimals


def test_spread():
    s = spread([1.0, 2.0, 3.0, 6.0])
    assert s == {"n": 4, "mean": 3.0, "min": 1.0, "max": 6.0, "spread": 5.0,
                 "stdev": pytest.approx((14.0 / 3) ** 0.5)}
    assert spread([5.0])["stdev"] == 0.0


@pytest.mark.parametrize("transport", ["auto", "dds"])
def test_probe_drive_without_cyclonedds_is_one_line_and_exit_2(transport, cli, monkeypatch):
    import ros2_helpers

    ros2_helpers.hide(monkeypatch, "cyclonedds")
    if transport == "auto":  # else auto picks the real rclpy that the test extra installs
        ros2_helpers.hide(monkeypatch, "rclpy")
    status, out, err = cli("probe", "--drive", "create3", "--transport", transport)
    assert status == 2, (out, err)
    assert out.splitlines() == [
        "drive: create3, namespace (none)",
        "transport: unavailable: transport 'dds' needs the cyclonedds package, which is not "
        "installed: pip install -e '.[dds]' in the minitaxis repository; or source a ROS 2 installation and use rclpy (--transport rclpy)"]
    assert err == ""


def test_probe_drive_rclpy_without_ros2_says_source_it(cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "rclpy", None)
    status, out, _ = cli("probe", "--drive", "create3:/r1", "--transport", "rclpy")
    assert status == 2
    assert out.splitlines()[-1].startswith("transport: unavailable: transport 'rclpy' needs a "
                                           "ROS 2 installation")
    assert "source /opt/ros/humble/setup.bash" in out


def test_probe_drive_failures_from_the_plugin_are_one_line(cli, monkeypatch):
    from minitaxis.errors import DriveError

    plugin = sim_plugin()

    def probe_drive(spec, args, out):
        raise DriveError("the robot said no")

    plugin.probe_drive = probe_drive
    monkeypatch.setitem(sys.modules, "hal.ros2.plugin", plugin)
    status, out, _ = cli("probe", "--drive", "create3")
    assert status == 1 and out == "drive 'create3': the robot said no\n"


@pytest.mark.parametrize("spec,package", [("tsl2591:1", "smbus2"),
                                          ("serial:/dev/ttyUSB0", "pyserial")])
def test_probe_a_sensor_whose_package_is_missing_says_so(spec, package, cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "smbus2" if package == "smbus2" else "serial", None)
    status, out, _ = cli("probe", "--sensor", spec)
    assert status == 2
    assert "not found" not in out
    assert out.splitlines() == ["sensor %r: cannot open: the %s needs the %s package, which is "
                                "not installed: pip install -e '.[hal]' in the minitaxis "
                                "repository"
                                % (spec, "TSL2591 driver" if package == "smbus2" else
                                   "serial sensor", package)]


def test_probe_help_lists_the_exit_statuses(capsys, cli):
    with pytest.raises(SystemExit):
        cli("probe", "--help")
    text = " ".join(capsys.readouterr()[0].split())
    assert "2 usage error or an optional package missing" in text


def test_probe_with_a_measured_gain_scale(cli):
    status, out, err = cli("probe", "--sensor", "tsl2591:emulated=250", "--gain-scale", "25=1.25",
                           "--count", 1)  # an emulated chip at nominal gain
    assert status == 0, err
    assert out.splitlines()[0].endswith("auto-range off, gain scale 25x*1.25")
    assert float(out.splitlines()[1].split()[2]) == pytest.approx(250 / 1.25, rel=2e-3)
    for bad, expected in (("25:1.02", "is malformed"), ("24=1.0", "gain 24 is invalid"),
                          ("25=3", "gain_scale[25]=3.0 is invalid")):
        status, _, err = cli("probe", "--sensor", "tsl2591:emulated", "--gain-scale", bad)
        assert status == 2 and expected in err, err
