"""``minitaxis probe``: find a sensor (or drive), say what it is, show a few readings.

::

    minitaxis probe --sensor SPEC [--count N] [sensor options]
    minitaxis probe --drive SPEC

For a sensor it prints what answered (TSL2591: ID, bus, address, gain and
integration time; serial: port, baud rate, field and a sample line), then
``--count`` readings and their spread, so wiring and noise can be checked
before a run. Readings are shown to six significant digits with their unit
(lux for the TSL2591; serial and ROS readings are "as sent")::

    reading 1: 200.018 lux  (ch0 2318, ch1 311 counts, gain 25x, 100 ms)
    ...
    5 readings, lux:
      mean   200.018
      min    199.912
      max    200.104
      spread   0.192  (0.096 % of the mean)
      sd       0.071
 For a drive it asks the ROS 2 plugin (``create3``). Every
failure is one line.

=========================================================== ===========
outcome                                                     exit status
=========================================================== ===========
found and read                                              0
not found, a read failed, no odometry                       1
usage error, or an optional package is missing (the message 2
says which and the pip extra that installs it)
=========================================================== ===========
"""

import argparse
import math
import sys
from typing import List, Optional, TextIO

from minitaxis.errors import UsageError

DEFAULT_COUNT = 5
SIGNIFICANT_DIGITS = 6  # shown of a reading: more than the sensors resolve, no float noise
EPILOG = ("exit status: 0 found and read; 1 not found, a read failed or no odometry; "
          "2 usage error or an optional package missing (the message names it)")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``probe`` to the subcommands."""
    from hal import specs

    p = subparsers.add_parser(
        "probe", help="check a sensor (or drive): what it is and a few readings",
        description="Find the sensor, print what it is and a few readings with their spread.",
        epilog="sensor specs: %s; drive specs: %s. %s" % (specs.SENSOR_FORMS, specs.DRIVE_FORMS,
                                                          EPILOG))
    p.add_argument("--sensor", metavar="SPEC", help="the sensor to probe")
    p.add_argument("--drive", metavar="SPEC", help="the drive to probe (create3[:NAMESPACE])")
    p.add_argument("--count", type=int, default=DEFAULT_COUNT, metavar="N",
                   help="readings to take (default %(default)s)")
    specs.add_sensor_options(p)
    specs.add_plugin_arguments(p)
    p.set_defaults(func=handle)


def spread(values: List[float]) -> dict:
    """``{"n", "mean", "min", "max", "spread", "stdev"}`` of the readings (stdev: sample)."""
    n = len(values)
    mean = math.fsum(values) / n
    var = math.fsum((v - mean) ** 2 for v in values) / (n - 1) if n > 1 else 0.0
    return {"n": n, "mean": mean, "min": min(values), "max": max(values),
            "spread": max(values) - min(values), "stdev": math.sqrt(var)}


def decimals_for(value: float) -> int:
    """Decimals showing ``value`` to :data:`SIGNIFICANT_DIGITS` significant digits (0..6)."""
    m = abs(value)
    whole = int(math.floor(math.log10(m))) + 1 if math.isfinite(m) and m >= 1 else 1
    return max(0, min(6, SIGNIFICANT_DIGITS - whole))


def spread_lines(s: dict, decimals: int, unit: str) -> List[str]:
    """The summary of :func:`spread`, one statistic a line, numbers aligned on the point."""
    numbers = [(name, "%.*f" % (decimals, s[key])) for name, key in (
        ("mean", "mean"), ("min", "min"), ("max", "max"), ("spread", "spread"), ("sd", "stdev"))]
    width = max(len(text) for _, text in numbers)
    lines = ["%d readings, %s:" % (s["n"], unit.strip("()"))]
    for name, text in numbers:
        line = "  %-6s %s" % (name, text.rjust(width))
        if name == "spread" and s["mean"]:
            line += "  (%.2g %% of the mean)" % (100.0 * s["spread"] / abs(s["mean"]))
        lines.append(line)
    return lines


def probe_sensor(spec: str, args: argparse.Namespace, out: TextIO) -> int:
    """Open, describe and read the sensor; the exit status."""
    from hal import specs
    from hal.optional_packages import EXIT_STATUS as EXIT_MISSING, PackageMissing
    from minitaxis.errors import SensorError, SensorNotFound

    try:
        sensor = specs.open_sensor(spec, args)
    except PackageMissing as e:  # the message says which package and how to install it
        print("sensor %r: cannot open: %s" % (spec, e), file=out)
        return EXIT_MISSING
    except SensorNotFound as e:
        print("sensor %r: not found: %s" % (spec, e), file=out)
        return 1
    except SensorError as e:
        print("sensor %r: cannot open: %s" % (spec, e), file=out)
        return 1
    try:
        describe = getattr(sensor, "describe", None)
        print("sensor %r: %s" % (spec, describe() if callable(describe) else type(sensor).__name__),
              file=out)
        unit = specs.reading_unit(sensor)
        values = []
        decimals = None
        for i in range(args.count):
            try:
                value = sensor.read()
            except SensorError as e:
                print("reading %d: failed: %s" % (i + 1, e), file=out)
                return 1
            values.append(value)
            extra = ""
            if getattr(sensor, "last_line", None) is not None:
                extra = "  (line %r)" % sensor.last_line
            elif getattr(sensor, "last_counts", None) is not None:
                extra = "  (ch0 %d, ch1 %d counts, gain %dx, %d ms)" % (
                    tuple(sensor.last_counts) + tuple(sensor.last_setting))
            if decimals is None:  # from the first reading, so the lines stay aligned
                decimals = decimals_for(value)
            print("reading %*d: %.*f %s%s" % (len(str(args.count)), i + 1, decimals, value, unit,
                                              extra), file=out)
        for line in spread_lines(spread(values), decimals, unit):
            print(line, file=out)
        if getattr(sensor, "bad_lines", 0):
            print("malformed lines skipped: %d" % sensor.bad_lines, file=out)
        return 0
    finally:
        close = getattr(sensor, "close", None)
        if callable(close):
            close()


def probe_drive(spec: str, args: argparse.Namespace, out: TextIO) -> int:
    """Ask the ROS 2 plugin about the drive; any drive or sensor error is one line."""
    from hal import specs
    from hal.optional_packages import EXIT_STATUS as EXIT_MISSING, PackageMissing
    from minitaxis.errors import DriveError, SensorError

    plugin = specs.ros2_plugin("drive %r" % spec)
    try:
        return plugin.probe_drive(spec, args, out) or 0
    except (DriveError, SensorError) as e:
        print("drive %r: %s" % (spec, e), file=out)
        return EXIT_MISSING if isinstance(e, PackageMissing) else 1


def handle(args: argparse.Namespace, out: Optional[TextIO] = None) -> int:
    """Probe; returns the exit status."""
    from hal import specs

    out = sys.stdout if out is None else out
    if not args.sensor and not args.drive:
        raise UsageError("nothing to probe: give --sensor SPEC and/or --drive SPEC")
    if args.count < 1:
        raise UsageError("--count %r is invalid: expected readings >= 1" % (args.count,))
    status = 0
    if args.drive:
        specs.check_drive(args.drive)
        if args.drive == "none":
            print("drive 'none': the bench drive, nothing to probe (nothing moves)", file=out)
        else:
            status = probe_drive(args.drive, args, out)
    if args.sensor:
        status = probe_sensor(args.sensor, args, out) or status
    return status
