"""``minitaxis report``: the thesis's figures and one HTML page from traces.

``minitaxis report DIR`` reads what ``minitaxis sim --out DIR`` wrote;
``minitaxis report LOG.csv --peak X,Y`` one trace of ``minitaxis run --log``;
``minitaxis report BAG_DIR --peak X,Y`` the bag of ``minitaxis run --bag``, as its log.
See :mod:`sim.report` for the figures. Needs matplotlib (the ``plot`` extra).
"""

import argparse
import math
import os
import sys
import textwrap

from minitaxis.cli.options import path_option, shown_path
from minitaxis.errors import UsageError

_WIDTH = 78  # help text width (the epilog's), kept under RawDescriptionHelpFormatter

_EPILOG = """\
figures per scenario (PNG): NAME-trajectories (paths over the field's heat
map, source, 1 m zone, starts, and a zoom on the 0.5 m around the source with
the 0.1 m disc), NAME-xy (x(t), y(t), peak dashed), NAME-bars (arrival, first
0.1 m crossing, retention per run), NAME-actions (action-0 share by
heading-error bin; not for braitenberg or extremum-seeking, which have no
actions); index.html shows them with the summary tables. Past 10 runs the
figures' key names each start (with its number of runs) instead of each run.

exit status: 0 written, 1 an I/O error while writing, 2 a usage error
(missing or malformed input, matplotlib not installed)."""


def register(subparsers):
    """Add the ``report`` subcommand."""
    from sim.zones import CAPTURE_RADIUS_M, CROSSING_RADIUS_M

    parser = subparsers.add_parser(
        "report", help="figures (PNG) and an HTML page from sim --out, run --log or run --bag",
        description=textwrap.fill(
            "Draw the thesis's figures from the traces of 'minitaxis sim --out DIR' (or one "
            "'minitaxis run --log' CSV, or the bag of 'minitaxis run --bag', read as its log) and "
            "write an HTML page showing them with the summary table.", _WIDTH),
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("source", metavar="DIR|LOG.csv|BAG_DIR",
                        help="a directory written by 'minitaxis sim --out', a trace CSV, or a "
                             "bag directory written by 'minitaxis run --bag'")
    parser.add_argument("--out", metavar="DIR",
                        help="where to write the figures and index.html (default: "
                             "DIR/report, or LOG-report beside a CSV)")
    parser.add_argument("--peak", metavar="X,Y",
                        help="the source's position in metres (required for a trace CSV or a "
                             "bag)")
    parser.add_argument("--capture-radius", metavar="M", default=str(CAPTURE_RADIUS_M),
                        help="capture zone radius for a trace CSV (default %g m)"
                             % CAPTURE_RADIUS_M)
    parser.add_argument("--crossing-radius", metavar="M", default=str(CROSSING_RADIUS_M),
                        help="exact-crossing radius for a trace CSV (default %g m)"
                             % CROSSING_RADIUS_M)
    parser.add_argument("--title", default="minitaxis report", help="the page's title")

    parser.set_defaults(func=handle)
    return parser




def _metres(option, text):
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise UsageError("%s %r is not a number of metres" % (option, text))
    from sim.zones import MAX_RADIUS_M

    if not (math.isfinite(value) and 0 < value <= MAX_RADIUS_M):
        raise UsageError("%s %r is out of range: expected metres in (0, %g]"
                         % (option, text, MAX_RADIUS_M))
    return value


def _peak(text):
    parts = (text or "").split(",")
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise UsageError("--peak %r is malformed: expected X,Y in metres, e.g. 4.5,5" % (text,))
    if not (math.isfinite(x) and math.isfinite(y)):
        raise UsageError("--peak %r is not finite" % (text,))
    return x, y


def _is_bag(source):
    return os.path.isdir(source) and os.path.isfile(os.path.join(source, "metadata.yaml"))


def _load_bag(args, source):
    """The study of a ``run --bag`` directory, read as the run's log."""
    from sim import report

    if not args.peak:
        raise UsageError("a bag needs --peak X,Y (where the source is): the bag does not know it")
    try:
        import rosbags  # noqa: F401
    except ImportError:
        from hal.optional_packages import needs

        raise UsageError(needs("reading a bag", "rosbags", "bag"))
    from hal.ros2 import bag

    try:
        text = bag.trace_text(source)
    except bag.BagError as e:
        raise UsageError(str(e))
    return report.load_log(source.rstrip("/"), _peak(args.peak),
                           _metres("--capture-radius", args.capture_radius),
                           _metres("--crossing-radius", args.crossing_radius),
                           data=text.encode("ascii"))


def handle(args):
    """Load the traces, write the figures and the page; exit status."""
    from sim import report
    from sim.report.figures import matplotlib_classes

    source = path_option("source", args.source)
    try:
        args.title.encode("utf-8")
    except UnicodeEncodeError:
        raise UsageError("--title %r is not valid text: expected UTF-8" % (args.title,))
    path_option("--out", args.out)
    try:
        if _is_bag(source):
            studies, out = _load_bag(args, source), args.out or source.rstrip("/") + "-report"
        elif os.path.isdir(source):
            studies = report.load_sim_dir(source)
            out = args.out or os.path.join(source, "report")
        elif os.path.isfile(source):
            if not args.peak:
                raise UsageError("a trace CSV needs --peak X,Y (where the source is): the log "
                                 "does not know it")
            studies = report.load_log(source, _peak(args.peak),
                                      _metres("--capture-radius", args.capture_radius),
                                      _metres("--crossing-radius", args.crossing_radius))
            out = args.out or os.path.splitext(source)[0] + "-report"
        else:
            raise UsageError("%r does not exist: expected a 'minitaxis sim --out' directory or "
                             "a trace CSV" % source)
        matplotlib_classes()
    except report.ReportError as e:
        raise UsageError(str(e))
    try:
        written = report.write_report(studies, out, args.title)
    except report.ReportError as e:
        print("minitaxis report: error: %s" % e, file=sys.stderr)
        return 1
    for path in written:
        sys.stdout.write(shown_path(path) + "\n")
    return 0
