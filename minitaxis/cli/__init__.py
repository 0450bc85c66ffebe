"""The ``minitaxis`` command line.

Each subcommand lives in a module of its own with ``register(subparsers)``,
which adds its parser and sets ``func(args) -> exit status``. Modules import
``sim``/``hal`` lazily, inside their functions, so ``--help`` stays fast and
works without optional extras.

Exit status: 0 success, 1 a runtime failure (sensor, drive, I/O), 2 a usage
error (unknown name, malformed value, unreadable file), 130 Ctrl-C,
143 SIGTERM.
"""

import argparse
import importlib
import signal
import sys

from minitaxis.cli.options import one_line
from minitaxis.errors import UsageError
from minitaxis.cli.signals import EXIT_STATUS, Terminated

# (module, what it adds); the order is the order in --help.
COMMANDS = (
    "minitaxis.cli.sim_cmd",
    "minitaxis.cli.compare_cmd",
    "minitaxis.cli.tune_cmd",
    "minitaxis.cli.report_cmd",
    "minitaxis.cli.run_cmd",
    "minitaxis.cli.probe_cmd",
    "minitaxis.cli.profile_cmd",
    "minitaxis.cli.twin_cmd",
    "minitaxis.cli.publish_cmd",
)


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (``PROG: error: MESSAGE``) and exit 2.

    Subcommand parsers are made by the same class, so every command behaves alike.
    """

    def error(self, message):
        sys.stderr.write("%s: error: %s (see %s --help)\n" % (self.prog, message, self.prog))
        sys.exit(2)


def build_parser():
    """The top-level parser with every subcommand that is installed."""
    from minitaxis import __version__

    parser = OneLineParser(
        prog="minitaxis",
        description="Single-sensor source seeking with the four-state Q-learner of the "
                    "reference thesis: simulate the study, run it on a robot, compare "
                    "controllers.",
    )
    parser.add_argument("--version", action="version", version="minitaxis " + __version__)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            importlib.import_module(name).register(sub)
        except ImportError as e:
            # An optional third-party package missing must not break the other
            # commands; a broken import of our own code must not go unnoticed.
            if (e.name or "").split(".")[0] in ("minitaxis", "hal", "sim") and e.name != name:
                raise
    return parser


def main(argv=None):
    """Entry point of the ``minitaxis`` console script; returns the exit status."""
    command = "minitaxis"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help(sys.stderr)
            return 2
        command = "minitaxis " + args.command
        return args.func(args)
    except UsageError as e:
        print("%s: error: %s" % (command, one_line(e)), file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # a signal before (or after) a command's own handling
        print("%s: interrupted" % command, file=sys.stderr)
        return EXIT_STATUS[signal.SIGINT]
    except Terminated:
        print("%s: terminated" % command, file=sys.stderr)
        return EXIT_STATUS[signal.SIGTERM]


def _terminate(signum, frame):
    raise Terminated(signum)


def console():
    """``minitaxis`` console script.

    SIGTERM raises :class:`~minitaxis.cli.signals.Terminated` from here on (as SIGINT
    raises KeyboardInterrupt), so that one arriving while the commands register, before
    a command installs its own handling, still ends in one line and 143 (not a silent
    kill); a SIGTERM ignored by the parent stays ignored.
    """
    if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _terminate)
    try:
        try:
            status = main()
        finally:  # exiting: the default disposition again
            if signal.getsignal(signal.SIGTERM) is _terminate:
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
    except KeyboardInterrupt:  # between the interpreter's start and main's first line
        status = EXIT_STATUS[signal.SIGINT]
    except Terminated:  # the same, or as main was returning
        status = EXIT_STATUS[signal.SIGTERM]
    sys.exit(status)
