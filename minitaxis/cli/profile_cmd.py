"""``minitaxis profile``: record a light profile with a real sensor, for the light-profile scenario.

::

    minitaxis profile --sensor SPEC --distances D1,D2,... --out FILE.csv
                      [--readings N] [--every S] [sensor options]

For each distance (metres from the brightest spot, nearest first) it says on
stderr where to put the sensor and waits for Enter (or ``--every S`` seconds,
without a keyboard), then takes ``--readings`` readings and shows their mean
and spread. At the end it prints the table on stdout and writes
``distance_m,reading,sd,n`` (the reading, the sample sd of the readings taken
there and how many), which ``minitaxis sim --scenario light-profile --param
profile=FILE.csv`` loads (:func:`sim.profile.load_profile`), and a room's lamp
``profile = "FILE.csv"`` with ``noise = "recorded"`` turns into the sensor's
noise, interpolated by distance (:mod:`sim.rooms`).

The rule for noise: the simulator refuses a profile whose reading rises above
its first one, since the distances are from the brightest spot. The written
reading is therefore the **non-increasing least-squares fit of the means**
(pool-adjacent-violators, :func:`non_increasing_fit`): where a mean exceeds
the one before it, the two are replaced by their average, repeatedly, until
the readings never rise with distance; every mean that already falls is
written unchanged. Such rows are marked ``pooled`` in the table and the file
keeps each raw mean in a comment.

Ctrl-C (or SIGTERM) halfway writes **nothing** (an existing ``--out`` file is
left as it was): a profile is written only when every distance is recorded,
since a cut-off one would let the simulator extrapolate the missing far end.
What was recorded so far is printed on stderr, so no reading is lost from
sight. Exit status: 0 written; 1 a sensor fault or an I/O error (nothing
written); 2 a usage error (one line; also stdin closing before the last
distance); 130 Ctrl-C; 143 SIGTERM.
"""

import argparse
import math
import os
import signal
import sys
import textwrap
import time
from typing import Callable, List, Optional, Sequence, TextIO

from minitaxis.cli.options import int_option, path_option, shown_path, timeout_option
from minitaxis.errors import UsageError
from minitaxis.cli.signals import EXIT_STATUS, StopOnSignal, Terminated

DEFAULT_READINGS = 10
HEADER = "distance_m,reading,sd,n"
_WIDTH = 78

_DESCRIPTION = (
    "Record a light profile with a real sensor: at each distance from the brightest spot "
    "(nearest first), put the sensor there, press Enter, and the command takes --readings "
    "readings and shows their mean and spread. The file it writes (distance_m,reading,sd,n) is "
    "what 'minitaxis sim --scenario light-profile --param profile=FILE.csv' loads, and what a "
    "room's lamp takes as its profile (with noise = \"recorded\", the sd as the sensor's noise).")

EPILOG = """\
noise: the simulator refuses a profile whose reading rises above its first one
(distances are from the brightest spot). So the written reading is the
non-increasing least-squares fit of the means (pool-adjacent-violators): where
a mean exceeds the one before it, both are replaced by their average, until
the readings never rise with distance. Those rows are marked 'pooled'; the
file keeps every raw mean in a comment.

Ctrl-C or SIGTERM before the last distance writes nothing (an existing --out
file is left as it was) and prints what was recorded so far on stderr.

sensor specs: %s.

exit status: 0 written; 1 a sensor fault or I/O error (nothing written);
2 usage error or an optional package missing (one line; also stdin closing
before the last distance); 130 Ctrl-C; 143 SIGTERM."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``profile`` to the subcommands."""
    from hal import specs

    p = subparsers.add_parser(
        "profile", help="record a light profile with a real sensor (for the light-profile "
                        "scenario)",
        description=textwrap.fill(_DESCRIPTION, _WIDTH),
        epilog=EPILOG % specs.SENSOR_FORMS, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sensor", required=True, metavar="SPEC",
                   help="the light sensor, as for 'minitaxis run' (e.g. tsl2591:7, "
                        "serial:/dev/ttyACM0@115200)")
    p.add_argument("--distances", required=True, metavar="D1,D2,...",
                   help="where to measure: metres from the brightest spot, >= 0, increasing, "
                        "at least 3 (e.g. 0,0.25,0.5,1,1.5,2,3)")
    p.add_argument("--readings", default=str(DEFAULT_READINGS), metavar="N",
                   help="readings per distance, averaged (default %(default)s)")
    p.add_argument("--out", required=True, metavar="FILE.csv",
                   help="the profile to write (replaced only once every distance is recorded)")
    p.add_argument("--every", metavar="S",
                   help="no keyboard: wait S seconds at each distance (to move the sensor) "
                        "instead of waiting for Enter")
    specs.add_sensor_options(p)
    specs.add_plugin_arguments(p, drive=False)  # a sensor only: no --hazards, --odom-timeout
    p.set_defaults(func=handle)


# ----- input ---------------------------------------------------------------------------------

def parse_distances(text: str) -> List[float]:
    """``"0,0.5,1"`` -> ``[0.0, 0.5, 1.0]``, checked as the profile loader checks them."""
    from minitaxis.errors import BadParameter
    from minitaxis.files import shown
    from sim.profile import ProfileCurve

    out = []
    for part in (text or "").split(","):
        try:
            value = float(part)
        except ValueError:
            raise UsageError("--distances %s: %s is not a number of metres: expected "
                             "D1,D2,... e.g. 0,0.25,0.5,1,2" % (shown(text), shown(part.strip())))
        out.append(value)
    try:  # the loader's own checks (count, finite, >= 0, increasing) on a falling dummy
        ProfileCurve(out, [float(len(out) - i) for i in range(len(out))])
    except BadParameter as e:
        raise UsageError("--distances %s: %s" % (shown(text), str(e).replace("profile ", "", 1)))
    return out


def check_out(path: str) -> None:
    """A UsageError now (before anything is recorded) if ``path`` cannot be written: a
    directory, device or pipe, or a run's file (:func:`minitaxis.outputs.check_document`)."""
    from minitaxis import outputs
    from minitaxis.errors import BadParameter

    path_option("--out", path)
    if os.path.isdir(path):
        raise UsageError("--out %r is a directory: expected a file name such as my.csv" % path)
    if os.path.exists(path) and not os.path.isfile(path):  # the rename would replace it
        raise UsageError("--out %r is not a regular file (a device or a pipe): expected a file "
                         "name such as my.csv" % path)
    try:
        outputs.check_document("--out", path)
    except BadParameter as e:
        raise UsageError(str(e))
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UsageError("--out %r: the folder %r does not exist" % (path, folder))
    if not os.access(folder, os.W_OK):
        raise UsageError("--out %r: the folder %r is not writable" % (path, folder))


# ----- the rule for noise --------------------------------------------------------------------

def non_increasing_fit(values: Sequence[float]) -> List[float]:
    """The non-increasing sequence nearest ``values`` in least squares (pool-adjacent-violators).

    Scanning nearest first, a value above the block before it is merged with
    that block into their mean, repeatedly; a sequence that never rises comes
    back unchanged. The result never rises (its first value is its largest).
    """
    blocks = []  # [sum, count] of consecutive values fitted by one mean
    for v in values:
        blocks.append([float(v), 1])
        while len(blocks) > 1 and (blocks[-2][0] / blocks[-2][1] < blocks[-1][0] / blocks[-1][1]):
            total, count = blocks.pop()
            blocks[-1][0] += total
            blocks[-1][1] += count
    out = []
    for total, count in blocks:
        out.extend([total / count] * count)
    return out


# ----- recording ------------------------------------------------------------------------------

class Point:
    """The readings taken at one distance."""

    def __init__(self, distance: float, readings: List[float]) -> None:
        self.distance = distance
        self.readings = readings

    @property
    def stats(self) -> dict:
        from minitaxis.cli.probe_cmd import spread

        return spread(self.readings)


def waiter(every: Optional[float], stdin: TextIO, err: TextIO, total: int) -> Callable:
    """``wait(k, distance)``: tell where to put the sensor, then wait for Enter (or S s)."""
    def wait(k, distance):
        where = "distance %d of %d: put the sensor %s" % (
            k + 1, total, "at the brightest spot (0 m)" if distance == 0 else
            "%g m from the brightest spot" % distance)
        if every is not None:
            err.write("%s; reading in %g s\n" % (where, every))
            err.flush()
            time.sleep(every)
            return
        err.write("%s, then press Enter\n" % where)
        err.flush()
        if not stdin.readline():
            raise UsageError("stdin closed before distance %g m (%d of %d): nothing written; "
                             "press Enter at each distance, or give --every S to record "
                             "without a keyboard" % (distance, k + 1, total))
    return wait


def record(sensor, distances: Sequence[float], n: int, wait: Callable, err: TextIO,
           points: List[Point], unit: str = "") -> List[Point]:
    """For each distance: ``wait(k, d)``, then ``n`` readings; each point is appended to
    ``points`` as soon as it is complete (so an interruption leaves what was recorded)."""
    show = getattr(err, "isatty", lambda: False)()
    for k, d in enumerate(distances):
        wait(k, d)
        values = []
        for i in range(n):
            if show:
                err.write("\r  reading %d of %d" % (i + 1, n))
                err.flush()
            values.append(float(sensor.read()))
        if show:
            err.write("\r" + " " * 24 + "\r")
        points.append(Point(d, values))
        err.write("  %s\n" % point_line(points[-1], unit))
        err.flush()
    return points


def point_line(point: Point, unit: str = "") -> str:
    """``"0.25 m: mean 123.456, sd 0.123, spread 0.456 (min 123.2, max 123.7) lux"``, aligned."""
    from minitaxis.cli.probe_cmd import decimals_for

    s = point.stats
    dec = decimals_for(s["mean"])
    return "%7.3f m: mean %12.*f  sd %10.*f  spread %10.*f  (min %.*f, max %.*f)%s" % (
        point.distance, dec, s["mean"], dec, s["stdev"], dec, s["spread"], dec, s["min"], dec,
        s["max"], " " + unit if unit else "")


def table(points: Sequence[Point], fitted: Sequence[float]) -> List[str]:
    """The summary: distance, readings, mean, sd, spread, written value (and 'pooled')."""
    from minitaxis.cli.probe_cmd import decimals_for

    stats = [p.stats for p in points]
    dec = max([decimals_for(s["mean"]) for s in stats] + [0])
    rows = [("distance_m", "n", "mean", "sd", "spread", "written", "")]
    for p, s, w in zip(points, stats, fitted):
        rows.append(("%.3f" % p.distance, "%d" % s["n"], "%.*f" % (dec, s["mean"]),
                     "%.*f" % (dec, s["stdev"]), "%.*f" % (dec, s["spread"]),
                     "%.*f" % (dec, w), "" if w == s["mean"] else "pooled"))
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    return [("  ".join(c.rjust(wd) for c, wd in zip(r[:6], widths)) + "  " + r[6]).rstrip()
            for r in rows]


def write_profile(path: str, points: Sequence[Point], fitted: Sequence[float],
                  note: str) -> None:
    """Write the profile atomically (a temporary file renamed over ``path``)."""
    lines = ["# light profile recorded by minitaxis profile: %s" % note,
             "# reading = non-increasing fit of the means (pool-adjacent-violators); sd = the"
             " sample sd of the n readings; the raw mean after each row",
             HEADER]
    for p, w in zip(points, fitted):
        s = p.stats
        lines.append("%.9g,%.9g,%.9g,%d  # mean %.9g%s" % (
            p.distance, w, s["stdev"], s["n"], s["mean"], ", pooled" if w != s["mean"] else ""))
    from minitaxis import outputs

    outputs.write_document("--out", path, "\n".join(lines) + "\n")  # atomic, never a run's


# ----- the command ----------------------------------------------------------------------------

def handle(args: argparse.Namespace, stdin: Optional[TextIO] = None) -> int:
    """Record and write the profile; the exit status (see the module docstring)."""
    from hal import specs
    from hal.optional_packages import EXIT_STATUS as EXIT_MISSING, PackageMissing
    from minitaxis.errors import SensorError

    err = sys.stderr
    distances = parse_distances(args.distances)
    n = int_option("--readings", args.readings, low=1)
    every = timeout_option("--every", args.every)  # a wait: at most a day
    check_out(args.out)
    try:
        sensor = specs.open_sensor(args.sensor, args)
    except SensorError as e:
        print("minitaxis profile: sensor %r: %s" % (args.sensor, e), file=err)
        return EXIT_MISSING if isinstance(e, PackageMissing) else 1
    unit = specs.reading_unit(sensor)
    points: List[Point] = []
    wait = waiter(every, sys.stdin if stdin is None else stdin, err, len(distances))
    signals = StopOnSignal(interrupt=True).install()
    try:
        record(sensor, distances, n, wait, err, points, unit)
    except (KeyboardInterrupt, Terminated) as e:
        sig = signal.SIGINT if isinstance(e, KeyboardInterrupt) else signal.SIGTERM
        _interrupted(args.out, points, len(distances), err)
        return EXIT_STATUS[sig]
    except SensorError as e:
        print("minitaxis profile: sensor %r: %s; nothing written" % (args.sensor, e), file=err)
        return 1
    finally:
        signals.restore()
        close = getattr(sensor, "close", None)
        if callable(close):
            close()
    return _finish(args, points, unit, n)


def _interrupted(out: str, points: Sequence[Point], total: int, err: TextIO) -> None:
    print("minitaxis profile: interrupted after %d of %d distances: nothing written to %r (a "
          "profile is written only when every distance is recorded)" % (len(points), total, out),
          file=err)
    if points:
        print("recorded so far:", file=err)
        for line in table(points, [p.stats["mean"] for p in points]):
            print("  " + line, file=err)


def _finish(args: argparse.Namespace, points: Sequence[Point], unit: str, n: int) -> int:
    from minitaxis.errors import BadParameter
    from sim.profile import ProfileCurve

    from sim.profile import shape_warning

    means = [p.stats["mean"] for p in points]
    warning = shape_warning([p.distance for p in points], means, "the recorded profile")
    if warning:
        print("minitaxis profile: warning: %s" % warning, file=sys.stderr)
    fitted = non_increasing_fit(means)
    try:  # what the simulator will check when it loads the file
        ProfileCurve([p.distance for p in points], fitted)
    except BadParameter as e:
        print("minitaxis profile: the recorded profile is unusable: %s; nothing written" % e,
              file=sys.stderr)
        return 1
    note = "sensor %s, %d readings per distance, readings %s" % (args.sensor, n, unit)
    try:
        write_profile(args.out, points, fitted, note)
    except (OSError, BadParameter) as e:  # the disk, or --out became a run's file meanwhile
        print("minitaxis profile: cannot write %r: %s; nothing written"
              % (args.out, getattr(e, "strerror", None) or e), file=sys.stderr)
        return 1
    for line in table(points, fitted):
        print(line)
    pooled = sum(1 for p, w in zip(points, fitted) if w != p.stats["mean"])
    print("wrote %s: %d distances, %d readings each%s; use it with --scenario light-profile "
          "--param profile=%s" % (shown_path(args.out), len(points), n,
                                  ", %d means pooled (they rose with distance)" % pooled
                                  if pooled else "", shown_path(args.out)))
    return 0
