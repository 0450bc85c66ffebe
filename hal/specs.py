"""``--sensor`` and ``--drive`` specs of the command line: parse them and open the adapter.

=============================== ==========================================================
spec                            opens
=============================== ==========================================================
``tsl2591[:BUS[:ADDRESS]]``     :class:`hal.tsl2591.TSL2591`; BUS a number (``7`` for
                                ``/dev/i2c-7``, default 1) or a device path, ADDRESS
                                default ``0x29``; options ``--gain``, ``--integration-ms``,
                                ``--auto-range``, ``--gain-scale``
``tsl2591:emulated[=LUX]``      the same driver on an emulated chip
                                (:mod:`hal.emulated_tsl2591`) lit by a constant LUX
                                (default 100): every reading the same, wherever the robot
                                is; integrating in real time: for tests and trying the
                                CLI without hardware
``serial:PORT[@BAUD]``          :class:`hal.serial_sensor.SerialSensor`, BAUD default
                                115200; options ``--field``, ``--serial-timeout``,
                                ``--max-bad-lines``
``ros:TOPIC``                   a ROS 2 topic, through the ROS 2 plugin
``none`` (drive)                :class:`BenchDrive`: decisions are printed, nothing moves
``create3[:NAMESPACE]`` (drive) the Create 3 over ROS 2, through the ROS 2 plugin
=============================== ==========================================================

The ROS 2 plugin is ``hal.ros2.plugin`` with ``add_arguments(parser)``,
``open_sensor(spec, args)``, ``open_drive(spec, args)`` and
``probe_drive(spec, args, out) -> int``. When it cannot be imported, those
specs are a usage error that says why. Nothing heavy is imported at module
level, so the CLI's ``--help`` stays fast.
"""

import argparse
import importlib
import sys
from types import ModuleType
from typing import Any, Optional, TextIO, Tuple

from minitaxis.errors import BadParameter, UsageError
from minitaxis.ports import NullDrive

SENSOR_FORMS = "tsl2591[:BUS[:ADDRESS]], tsl2591:emulated[=LUX], serial:PORT[@BAUD], ros:TOPIC"
DRIVE_FORMS = "none, create3[:NAMESPACE]"
PLUGIN = "hal.ros2.plugin"  # the ROS 2 plugin module (see the module docstring)
DEFAULT_I2C_BUS = 1
EMULATED_LUX = 100.0


def add_sensor_options(parser: argparse.ArgumentParser) -> None:
    """The sensor settings shared by ``run`` and ``probe``."""
    from hal import serial_sensor, tsl2591

    g = parser.add_argument_group("TSL2591 options")
    g.add_argument("--gain", type=int, choices=tsl2591.GAINS, default=tsl2591.GAIN_MED,
                   help="TSL2591 gain (default %(default)s)")
    g.add_argument("--integration-ms", type=int, choices=tsl2591.INTEGRATION_TIMES_MS,
                   default=100, help="TSL2591 integration time in ms (default %(default)s); "
                                     "the decision interval may not be shorter")
    g.add_argument("--auto-range", action="store_true",
                   help="TSL2591: step gain/time down on saturation and up in low light")
    g.add_argument("--gain-scale", metavar="GAIN=FACTOR[,...]", default=None,
                   help="TSL2591: this chip's measured actual/nominal gains, e.g. "
                        "25=1.02,428=0.97 (default: nominal; matters when --auto-range "
                        "changes the gain)")
    g = parser.add_argument_group("serial sensor options")
    g.add_argument("--field", type=int, default=None,
                   help="which comma-separated field holds the reading (0 is the first; "
                        "default: the whole line)")
    g.add_argument("--serial-timeout", type=float, default=serial_sensor.DEFAULT_TIMEOUT_S,
                   metavar="S", help="longest wait for a line, seconds (default %(default)s)")
    g.add_argument("--max-bad-lines", type=int, default=serial_sensor.DEFAULT_MAX_BAD_LINES,
                   metavar="N", help="malformed lines in a row before giving up "
                                     "(default %(default)s)")


def ros2_plugin(what: str) -> ModuleType:
    """The ``hal.ros2.plugin`` module, or a UsageError saying why ``what`` is unavailable."""
    try:
        plugin = importlib.import_module(PLUGIN)
    except ImportError as e:
        from minitaxis.errors import install_hint

        raise UsageError(
            "%s is not available: the ROS 2 adapter could not be loaded (%s); it needs "
            "Cyclone DDS, %s, or a sourced ROS 2 installation with rclpy"
            % (what, e, install_hint("dds")))
    return plugin


def add_plugin_arguments(parser: argparse.ArgumentParser, **which) -> bool:
    """Let the ROS 2 plugin add its options (``--domain-id``, ...) if it is importable;
    ``which`` is passed on (``drive=False`` for a command that opens only a sensor)."""
    try:
        plugin = importlib.import_module(PLUGIN)
    except ImportError:
        return False
    plugin.add_arguments(parser, **which)
    return True


def parse_tsl2591(spec: str) -> Tuple[Any, int]:
    """``"tsl2591:7:0x29"`` -> ``(7, 0x29)``; the bus may be a path or ``("emulated", lux)``."""
    parts = spec.split(":")
    if parts[0] != "tsl2591" or len(parts) > 3:
        raise UsageError("sensor %r is malformed: expected tsl2591[:BUS[:ADDRESS]]" % (spec,))
    from hal.tsl2591 import DEFAULT_ADDRESS

    bus = DEFAULT_I2C_BUS
    if len(parts) > 1 and parts[1]:
        text = parts[1]
        if text.isdigit():
            bus = int(text)
        elif text.startswith("/"):
            bus = text
        elif text == "emulated" or text.startswith("emulated="):
            lux = EMULATED_LUX
            if "=" in text:
                try:
                    lux = float(text.split("=", 1)[1])
                except ValueError:
                    lux = -1.0
                if not 0.0 <= lux < float("inf"):
                    raise UsageError("sensor %r: emulated illuminance %r is invalid: expected "
                                     "lux >= 0" % (spec, text.split("=", 1)[1]))
            bus = ("emulated", lux)
        else:
            raise UsageError("sensor %r: bus %r is invalid: expected a bus number (7 for "
                             "/dev/i2c-7), a device path or 'emulated'" % (spec, text))
    address = DEFAULT_ADDRESS
    if len(parts) > 2 and parts[2]:
        try:
            address = int(parts[2], 0)
        except ValueError:
            address = -1
        if not 0x03 <= address <= 0x77:
            raise UsageError("sensor %r: address %r is invalid: expected a 7-bit I2C address "
                             "such as 0x29" % (spec, parts[2]))
    return bus, address


def parse_gain_scale(text: Optional[str]) -> Optional[dict]:
    """``"25=1.02,428=0.97"`` -> ``{25: 1.02, 428: 0.97}``; None stays None (nominal)."""
    if text is None:
        return None
    out = {}
    for part in text.split(","):
        gain, sep, factor = part.partition("=")
        try:
            out[int(gain)] = float(factor)
        except ValueError:
            sep = ""
        if not sep:
            raise UsageError("--gain-scale %r is malformed: expected GAIN=FACTOR[,GAIN=FACTOR...],"
                             " e.g. 25=1.02,428=0.97" % (text,))
    return out


def parse_serial(spec: str) -> Tuple[str, int]:
    """``"serial:/dev/ttyACM0@9600"`` -> ``("/dev/ttyACM0", 9600)``."""
    if not spec.startswith("serial:") or len(spec) == len("serial:"):
        raise UsageError("sensor %r is malformed: expected serial:PORT[@BAUD]" % (spec,))
    port = spec[len("serial:"):]
    from hal.serial_sensor import DEFAULT_BAUDRATE, MAX_BAUDRATE

    baud = DEFAULT_BAUDRATE
    head, sep, tail = port.rpartition("@")
    if sep:
        if not (tail.isascii() and tail.isdigit()) or len(tail) > 9 \
                or not 0 < int(tail) <= MAX_BAUDRATE:
            raise UsageError("sensor %r: baud rate %r is invalid: expected a positive integer "
                             "up to %d, such as 115200" % (spec, tail, MAX_BAUDRATE))
        port, baud = head, int(tail)
    if not port:
        raise UsageError("sensor %r: the port is empty: expected serial:PORT[@BAUD]" % (spec,))
    return port, baud


def open_sensor(spec: str, args: argparse.Namespace) -> Any:
    """Open the sensor ``spec`` with the options in ``args``; its ``spec`` attribute is set.

    Malformed specs and options are UsageErrors; a sensor that cannot be
    found or read raises the sensor error of its adapter.
    """
    if spec == "tsl2591" or spec.startswith("tsl2591:"):
        from hal.tsl2591 import TSL2591

        bus, address = parse_tsl2591(spec)
        if isinstance(bus, tuple):
            from hal.emulated_tsl2591 import EmulatedTSL2591
            from minitaxis.ports import MonotonicClock

            bus = EmulatedTSL2591(illuminance=bus[1], clock=MonotonicClock())
        try:
            sensor = TSL2591(bus=bus, address=address, gain=args.gain,
                             integration_ms=args.integration_ms, auto_range=args.auto_range,
                             gain_scale=parse_gain_scale(getattr(args, "gain_scale", None)))
        except BadParameter as e:
            raise UsageError("sensor %r: %s" % (spec, e))
    elif spec.startswith("serial:"):
        from hal.serial_sensor import SerialSensor

        port, baud = parse_serial(spec)
        try:
            sensor = SerialSensor(port, baudrate=baud, field=args.field,
                                  timeout=args.serial_timeout, max_bad_lines=args.max_bad_lines)
        except BadParameter as e:
            raise UsageError("sensor %r: %s" % (spec, e))
    elif spec.startswith("ros:"):
        sensor = ros2_plugin("sensor %r" % spec).open_sensor(spec, args)
    else:
        raise UsageError("sensor %r is unknown: expected one of %s" % (spec, SENSOR_FORMS))
    try:
        sensor.spec = spec
    except AttributeError:
        pass
    return sensor


class SensorPair:
    """Two opened sensors, left and right of the heading, as one sensor port for a
    controller that reads two (``run --sensor LEFT --sensor RIGHT``).

    ``read_pair()`` reads the left, then the right; ``read()`` returns both as one
    :class:`minitaxis.baselines.braitenberg.PairReading` (a float: their mean, what the
    log records; ``.left``, ``.right``: what the controller steers by). Its
    ``min_interval_s`` is the longer of the two integration times; ``close()`` closes
    both.
    """

    def __init__(self, left: Any, right: Any) -> None:
        self.left = left
        self.right = right
        self.min_interval_s = max(getattr(left, "min_interval_s", 0.0) or 0.0,
                                  getattr(right, "min_interval_s", 0.0) or 0.0)
        units = set(getattr(s, "unit", None) for s in (left, right))
        self.unit = units.pop() if len(units) == 1 else None

    def read_pair(self) -> Tuple[float, float]:
        return self.left.read(), self.right.read()

    def read(self) -> float:
        from minitaxis.baselines.braitenberg import PairReading

        left, right = self.read_pair()
        return PairReading(left, right)

    def describe(self) -> str:
        return "left %s; right %s" % tuple(
            s.describe() if callable(getattr(s, "describe", None)) else repr(getattr(s, "spec", s))
            for s in (self.left, self.right))

    def close(self) -> None:
        try:
            _close(self.left)
        finally:
            _close(self.right)


def _close(sensor):
    close = getattr(sensor, "close", None)
    if callable(close):
        close()


def open_sensors(specs: Any, args: argparse.Namespace) -> Any:
    """One sensor (``open_sensor``) for one spec; a :class:`SensorPair` for two (left, right;
    the left is closed again when the right cannot be opened)."""
    specs = list(specs)
    if len(specs) == 1:
        return open_sensor(specs[0], args)
    left = open_sensor(specs[0], args)
    try:
        right = open_sensor(specs[1], args)
    except BaseException:
        _close(left)
        raise
    pair = SensorPair(left, right)
    pair.spec = " + ".join(specs)
    return pair


PHASE_NAMES = {0: "passive", 1: "active"}


def reading_unit(sensor: Any) -> str:
    """The unit of ``sensor``'s readings for display: its ``unit`` attribute (``"lux"`` for
    the TSL2591), else ``"(as sent)"`` (serial and ROS readings are whatever the sender sends)."""
    return getattr(sensor, "unit", None) or "(as sent)"


def format_reading(value: float, unit: str) -> str:
    """A reading for people: 6 significant digits and the unit, ``"200.018 lux"``."""
    return "%.6g %s" % (value, unit)


class BenchDrive(NullDrive):
    """``--drive none``: nothing moves; what the drive is told is printed to ``out``.

    Each command prints ``drive: linear 0.200 m/s, angular +0.000 rad/s``. After
    :meth:`show_decisions` (``minitaxis run`` calls it) a run calls
    :meth:`decision` after each command instead, which prints one line per
    decision with its time, reading and phase::

        drive: t 1.500 s, reading 200.018 lux, phase 1 (active) -> v 0.200 m/s, w +0.000 rad/s

    A stop prints ``drive: stop`` once: stopping again with no command in
    between (the loop stops on its way out, the run once more on exit) prints
    nothing.
    """

    def __init__(self, out: Optional[TextIO] = None) -> None:
        NullDrive.__init__(self)
        self.out = sys.stdout if out is None else out
        self.unit = None
        self._per_decision = False
        self._stopped = False

    def _write(self, line):
        self.out.write(line + "\n")
        self.out.flush()

    def command(self, linear_m_s, angular_rad_s):
        NullDrive.command(self, linear_m_s, angular_rad_s)
        self._stopped = False
        if not self._per_decision:
            self._write("drive: linear %.3f m/s, angular %+.3f rad/s"
                        % (linear_m_s, angular_rad_s))

    def show_decisions(self, unit: str) -> None:
        """Print one line per :meth:`decision` (readings in ``unit``) instead of per command."""
        self._per_decision = True
        self.unit = unit

    def decision(self, t: float, reading: float, phase: int) -> None:
        """Print the decision at ``t``: its reading, the phase chosen and the command given."""
        self._write("drive: t %.3f s, reading %s, phase %d (%s) -> v %.3f m/s, w %+.3f rad/s"
                    % (t, format_reading(reading, self.unit or "(as sent)"), phase,
                       PHASE_NAMES.get(phase, "?"), self.linear, self.angular))

    def stop(self):
        NullDrive.stop(self)
        if not self._stopped:
            self._stopped = True
            self._write("drive: stop")

    def describe(self):
        return "bench drive (none): decisions are printed, nothing moves"


def check_drive(spec: str) -> None:
    """A UsageError now if ``spec`` is unknown or its adapter is unavailable."""
    if spec == "none":
        return
    if spec == "create3" or spec.startswith("create3:"):
        ros2_plugin("drive %r" % spec)
        return
    raise UsageError("drive %r is unknown: expected one of %s" % (spec, DRIVE_FORMS))


def open_drive(spec: str, args: argparse.Namespace, out: Optional[TextIO] = None) -> Any:
    """Open the drive ``spec``: ``none`` or ``create3[:NAMESPACE]`` (the ROS 2 plugin)."""
    if spec == "none":
        return BenchDrive(out)
    if spec == "create3" or spec.startswith("create3:"):
        return ros2_plugin("drive %r" % spec).open_drive(spec, args)
    raise UsageError("drive %r is unknown: expected one of %s" % (spec, DRIVE_FORMS))
