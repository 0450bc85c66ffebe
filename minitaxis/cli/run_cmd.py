"""``minitaxis run``: a controller on a real sensor and drive, with a log and checkpoints.

::

    minitaxis run --sensor SPEC [--sensor SPEC] --drive SPEC [--controller NAME]
                  [--duration S | --steps N] [--interval S] [--presets FILE.toml|none]
                  [--config FILE] [--param NAME=VALUE] [--seed N] [--log FILE.csv]
                  [--checkpoint FILE.json [--checkpoint-every N] [--resume [--override-params]]]
                  [--bag DIR] [--diagnostics auto|on|off]

Specs are those of :mod:`hal.specs`. The controller (any of the registry, from
its tuned preset), its settings, interval and sensors are
:mod:`minitaxis.cli.run_plan`; the log's first lines record them
(:mod:`minitaxis.provenance`). The bag and ``/diagnostics`` are
:mod:`minitaxis.cli.run_outputs`. Three steps (:func:`handle`):

1. **open** (:func:`_open`): validate the options, open and lock the log and
   the checkpoint by the one output opener (:mod:`minitaxis.outputs`: the log
   by its inode, the checkpoint by its lock file; a second run is refused
   naming the holder's PID, a dead run's lock is taken over and said; another
   run's log or two outputs on one file are refused), restore the
   controller (checkpoint, then the log's rows after it replayed; a checkpoint
   of another controller is refused) or start one, open the sensor(s), write
   the log's provenance and header and save the checkpoint once:
   every output is proven writable before the drive opens;
2. **drive** (:func:`_drive`): open the drive and run the loop; each decision's
   log row is fsynced, then its snapshot taken, with signals held;
3. **shut down** (:func:`_shut`): stop and close the drive, save the
   checkpoint of the last logged decision, say how the run ended.

How the run ended, by the exception that ended it (:data:`OUTCOMES`, one table):

================================= ===========
way out                           exit status
================================= ===========
the duration or steps are done    0
Ctrl-C (SIGINT)                   130
SIGTERM                           143
a sensor or drive error           1 (the message names the sensor/drive and the fault)
an I/O error (log, checkpoint)    1
a checkpoint that cannot be made  1 (e.g. a non-finite value: JSON cannot hold it)
a usage error                     2
an optional package is missing    2 (the message names it and the pip extra)
any other exception               1, with its traceback
================================= ===========

One signal mechanism serves every command (:mod:`minitaxis.cli.signals`).
A signal never splits a decision's log row from its checkpoint snapshot. Resume,
replay and the loop's recorder are library logic in :mod:`minitaxis.session`
(the log, or without a regular-file ``--log`` a journal beside the checkpoint,
is the record ``--resume`` trusts; the rows after the checkpoint are replayed);
this module turns its :class:`~minitaxis.session.ResumeError` into a usage error.
"""

import argparse
import contextlib
import math
import os
import signal
import sys

from hal.optional_packages import EXIT_STATUS as EXIT_MISSING, PackageMissing
from minitaxis import limits, outputs, session
from minitaxis.cli import run_outputs, run_plan
from minitaxis.cli.options import (add_setting_options, duration_option, gather_settings,
                                   one_line, option_error, path_option, timeout_option)
from minitaxis.cli.signals import EXIT_STATUS, REASON, StopOnSignal, Terminated
from minitaxis.errors import (BadParameter, BadReading, CheckpointError, DriveError,
                              SensorError, UsageError)
from minitaxis.loop import MIN_INTERVAL_S

DEFAULT_CHECKPOINT_EVERY = 10
EXIT_SIGINT = EXIT_STATUS[signal.SIGINT]
EXIT_SIGTERM = EXIT_STATUS[signal.SIGTERM]
EPILOG = ("exit status: 0 duration or steps done; 1 a sensor, drive or I/O failure; "
          "2 usage error or an optional package missing (the message names it); "
          "130 Ctrl-C; 143 SIGTERM")


# What ended the run: (exception, exit status, reason, then). The first row whose
# exception matches wins. ``then``: None; "usage" (after the way out, the error is
# raised again as a UsageError: one line, exit 2); "unsaved" (a checkpoint cannot be
# made: the way out does not try again); "raise" (a bug: raised again, with its traceback).
OUTCOMES = (
    (KeyboardInterrupt, EXIT_SIGINT, REASON[signal.SIGINT], None),
    (Terminated, EXIT_SIGTERM, REASON[signal.SIGTERM], None),
    (PackageMissing, EXIT_MISSING, "{part} unavailable: {e}", None),  # the drive's middleware
    ((SensorError, BadReading), 1, "sensor {sensor!r} failed: {e}", None),
    ((UsageError, BadParameter), 2, "usage error", "usage"),  # e.g. a drive plugin's options
    (DriveError, 1, "drive {drive!r} failed: {e}", None),
    (CheckpointError, 1, "checkpoint failed: {e}", "unsaved"),  # a periodic save
    (OSError, 1, "I/O error: {e}", None),
    (BaseException, 1, "unexpected error: {e!r}", "raise"),
)


def outcome(error, sensor_spec, drive_spec):
    """``(exit status, reason, then)`` for the exception that ended the run (:data:`OUTCOMES`)."""
    for kind, status, reason, then in OUTCOMES:
        if isinstance(error, kind):
            part = ("sensor %r" % (sensor_spec,) if isinstance(error, SensorError)
                    else "drive %r" % (drive_spec,))
            return status, reason.format(e=error, sensor=sensor_spec, drive=drive_spec,
                                         part=part), then
    raise AssertionError("OUTCOMES ends with BaseException")  # pragma: no cover


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``run`` to the subcommands."""
    from hal import specs
    from minitaxis import controllers
    from minitaxis.loop import DEFAULT_INTERVAL_S

    p = subparsers.add_parser(
        "run", help="run a controller on a robot (or on the bench with --drive none)",
        description="Run a controller (default: the learner) with a real sensor and drive, "
                    "until --duration/--steps or Ctrl-C/SIGTERM; the drive is stopped on "
                    "every way out. The log starts with comment lines (#) recording the "
                    "controller, its settings, the seed, the version, the sensor and drive.",
        epilog="sensor specs: %s; drive specs: %s. %s" % (specs.SENSOR_FORMS, specs.DRIVE_FORMS,
                                                          EPILOG))
    p.add_argument("--sensor", required=True, metavar="SPEC", action="append",
                   help="the light sensor; twice (left, then right) for a controller that "
                        "reads two (%s)" % ", ".join(c.name for c in controllers.CONTROLLERS
                                                     if c.sensors == 2))
    p.add_argument("--drive", required=True, metavar="SPEC",
                   help="what moves: none (bench: nothing moves) or create3[:NAMESPACE]")
    p.add_argument("--controller", default=controllers.DEFAULT, metavar="NAME",
                   help="what decides: %s (default %%(default)s; `minitaxis compare --help` "
                        "describes them)" % ", ".join(controllers.NAMES))
    p.add_argument("--presets", metavar="FILE.toml",
                   help="the controller starts from its tuned preset, as in `minitaxis "
                        "compare` (default: the presets shipped with minitaxis); FILE.toml: "
                        "another presets file; 'none': the code defaults. --config and "
                        "--param go on top")
    p.add_argument("--duration", type=float, metavar="S",
                   help="seconds to run (default: until stopped)")
    p.add_argument("--steps", type=int, metavar="N", help="decisions to take, at most")
    p.add_argument("--interval", type=float, metavar="S",
                   help="decision interval in seconds (default: --param interval=, else the "
                        "preset's, else %g; for a controller with an interval of its own, "
                        "that one: CONTROLLER.interval); at least %g s and never shorter "
                        "than the sensor's integration time" % (DEFAULT_INTERVAL_S,
                                                                 MIN_INTERVAL_S))
    add_setting_options(p, 'learner, motion, interval or CONTROLLER.NAME')
    p.add_argument("--seed", type=int, default=0,
                   help="master seed of the controller's and motion's random streams "
                        "(default 0)")
    p.add_argument("--log", metavar="FILE.csv",
                   help="append the trace (one row per decision, each fsynced; a regular file, "
                        "new or empty unless --resume, locked for the run by its inode, so a "
                        "link to it is refused too), after comment lines (#) saying what "
                        "produced it: pandas reads it with read_csv(FILE, comment='#')")
    p.add_argument("--checkpoint", metavar="FILE.json",
                   help="save the controller here at the start, every --checkpoint-every "
                        "decisions and on exit (locked for the run as FILE.json.lock; without "
                        "--log its decisions are journalled in FILE.json%s)" % outputs.JOURNAL_SUFFIX)
    p.add_argument("--checkpoint-every", type=int, default=DEFAULT_CHECKPOINT_EVERY, metavar="N",
                   help="decisions between checkpoints (default %(default)s)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run saved in --checkpoint, from the last decision that "
                        "reached its log (the rows after the checkpoint are replayed); under "
                        "the controller it holds only")
    p.add_argument("--override-params", action="store_true",
                   help="with --resume: continue even if the requested settings differ from "
                        "the checkpoint's (the requested ones are used from now on)")
    run_outputs.add_options(p)
    specs.add_sensor_options(p)
    specs.add_plugin_arguments(p)
    p.set_defaults(func=handle)


# ----- the run ---------------------------------------------------------------------------------

def _plan(args):
    """Validate the options; ``(checkpoint run, RunPlan, duration)`` (no hardware touched).

    ``args.sensors`` becomes the list of ``--sensor`` specs and ``args.sensor`` their one
    description (``LEFT + RIGHT`` for two)."""
    for option in ("--log", "--checkpoint", "--config"):
        path_option(option, getattr(args, option[2:]))
    for option in ("--odom-timeout", "--max-reading-age", "--serial-timeout"):
        timeout_option(option, getattr(args, option[2:].replace("-", "_"), None))
    chosen = run_plan.plan(args, gather_settings(args))
    args.sensors = run_plan.check_sensors(chosen.entry, args.sensor)
    args.sensor = " + ".join(args.sensors)
    _check_ros_names(args)
    duration = duration_option("--duration", args.duration, chosen.interval)
    if args.steps is not None:
        try:
            limits.steps(args.steps, "--steps")
        except BadParameter as e:
            raise option_error(e, "--steps")
    if args.checkpoint_every < 1:
        raise UsageError("--checkpoint-every %r is invalid: expected decisions >= 1"
                         % (args.checkpoint_every,))
    if args.resume and not args.checkpoint:
        raise UsageError("--resume needs --checkpoint FILE.json (the checkpoint to continue)")
    if args.override_params and not args.resume:
        raise UsageError("--override-params only makes sense with --resume")
    run_outputs.Outputs(args, None).plan()
    return chosen.checkpoint_run(args.seed), chosen, duration


def _check_ros_names(args):
    """A Create 3's namespace and a ``ros:`` sensor's topic, checked by the ROS 2 name rules
    now, before any file or port opens (no middleware is imported for it)."""
    topics = [s for s in args.sensors if s.startswith("ros:")]
    if not (args.drive.startswith("create3") or topics):
        return
    try:
        from hal.ros2 import names, session
    except ImportError:  # the ROS 2 plugin is missing: the drive's own check says so
        return
    try:
        if args.drive.startswith("create3"):
            session.drive_namespace(args.drive)
        for spec in topics:
            session.sensor_topic(spec)
        names.domain_id(getattr(args, "domain_id", None))
    except BadParameter as e:
        raise UsageError(str(e))


def _lock(run, stack):
    """Open and hold the log (or journal) and the checkpoint for the life of the run, by the
    one output opener (:func:`minitaxis.session.open_outputs`): another run's files, two
    outputs on one file, an existing log or checkpoint without --resume are refused."""
    from minitaxis import checkpoint

    args = run.args
    try:
        bag = getattr(args, "bag", None)
        outs, run.journal_out, run.checkpoint_out = session.open_outputs(
            args.log, args.checkpoint, args.resume, [("--bag", bag)] if bag else ())
    except BadParameter as e:
        raise UsageError(str(e))
    stack.callback(_close_outputs, outs, run.err)
    if run.journal_out is not None:
        run.journal = run.journal_out.path
    ck = run.checkpoint_out
    if ck is not None and ck.stale_pid is not None:
        print("minitaxis run: took over the stale lock of checkpoint %r from PID %d (that run "
              "ended without releasing it)" % (args.checkpoint, ck.stale_pid), file=run.err)
    if ck is not None and checkpoint.remove_stale_temporaries(ck.path):
        print("minitaxis run: removed the temporary file of a checkpoint save that was cut "
              "short", file=run.err)


def _close_outputs(outs, err):
    try:
        outs.close()
    except OSError as e:  # a write that failed already ended the run; say it once more
        print("minitaxis run: closing the log failed: %s" % (e.strerror or e), file=err)


def _resume(run, plan, chosen):
    """:class:`minitaxis.session.Resumed` from the checkpoint and the log after it (its
    refusals are usage errors)."""
    override = run.args.override_params
    try:
        resumed = session.resume(run.checkpoint_out.path, run.journal_out, plan, chosen.entry,
                                 chosen.own if override else None,
                                 chosen.motion if override else None)
    except session.ResumeError as e:
        raise UsageError(str(e))
    for note in resumed.notes:
        print("minitaxis run: %s" % note, file=run.err)
    run.log_rows = resumed.log_rows
    return resumed


class _Run:
    """What a run holds between its three steps (:func:`_open`, :func:`_drive`, :func:`_shut`)."""

    def __init__(self, args, err):
        self.args = args
        self.err = err
        self.guard = StopOnSignal(interrupt=True)
        self.journal = None  # the resolved path of the log or journal (once opened)
        self.journal_out = None  # its minitaxis.outputs.Output
        self.checkpoint_out = None
        self.log_rows = 0  # rows the journal held before this session
        self.traces = []  # (path, CsvTrace): the log, and the journal when it is another file
        self.controller = None  # what the loop drives (a registry controller)
        self.chosen = None  # its run_plan.RunPlan
        self.started = None  # when this session started (the log's provenance)
        self.decisions = 0  # decisions taken before this session
        self.sensor = None
        self.drive = None
        self.recorder = None
        self.save = None
        self.outputs = run_outputs.Outputs(args, err)  # --bag and /diagnostics


def handle(args: argparse.Namespace) -> int:
    """Run: open, drive, shut down; returns the exit status (see the module docstring)."""
    run = _Run(args, sys.stderr)
    with contextlib.ExitStack() as stack:
        run.guard.install()  # from the start: a signal while opening ends the run cleanly too
        stack.callback(run.guard.restore)
        status = _open(run, stack)
        if status is not None:
            return status
        status, reason, then, error = _drive(run)
        return _shut(run, status, reason, then, error)


def _open(run, stack):
    """Step 1: plan, lock, restore or start the controller, open the sensor(s), the log and
    the checkpoint, each proven writable (nothing has moved yet).

    Returns None when ready, or an exit status when the sensor cannot be opened.
    """
    from hal import specs
    from minitaxis import checkpoint

    args, err = run.args, run.err
    plan, run.chosen, run.duration = _plan(args)
    run.interval = run.chosen.interval
    _lock(run, stack)
    controller, streams, decisions, last_t = _controller(run, plan)
    offset = 0.0 if last_t is None else last_t + run.interval  # the log's time goes on
    run.controller = controller
    run.decisions = decisions

    specs.check_drive(args.drive)  # an unknown or unavailable drive fails before anything opens
    try:
        run.sensor = specs.open_sensors(args.sensors, args)
    except SensorError as e:
        print("minitaxis run: sensor %r: %s" % (args.sensor, e), file=err)
        return EXIT_MISSING if isinstance(e, PackageMissing) else 1
    if callable(getattr(run.sensor, "close", None)):
        stack.callback(run.sensor.close)
    minimum = getattr(run.sensor, "min_interval_s", 0.0) or 0.0
    if run.interval < minimum - 1e-9:
        raise UsageError("the decision interval %g s of %s is shorter than the sensor's "
                         "integration time %g s: use --interval %g or more (or a shorter "
                         "--integration-ms)" % (run.interval, run.chosen.entry.name, minimum,
                                                minimum))
    run.outputs.provenance = _provenance(run, args.resume)
    _open_traces(run)
    run.outputs.open(stack)  # the bag, proven writable like the log
    journal = run.traces[0][1] if run.traces else None
    # the log's path relative to the checkpoint, so a moved run folder resumes
    log_info = (lambda: None) if journal is None or run.checkpoint_out is None else (lambda: {
        "path": outputs.relative(run.journal, run.checkpoint_out.path),
        "rows": run.log_rows + journal.rows})

    def snapshot(t, decisions):
        return checkpoint.make(plan, controller, streams, decisions, t, "periodic", log_info())

    def save(data, reason):  # the resolved file: a link to it stays a link
        checkpoint.save(run.checkpoint_out.path, dict(data, reason=reason))

    run.save = save if args.checkpoint else None
    run.recorder = session.Recorder(run.guard, [tr for _, tr in run.traces], snapshot,
                                    run.save, args.checkpoint_every, offset, decisions, last_t)
    if run.save is not None:  # proves the checkpoint writable, and covers what was replayed
        try:
            save(run.recorder.last, "resumed" if args.resume else "started")
        except (OSError, CheckpointError) as e:
            raise UsageError(str(e))
    return None


def _controller(run, plan):
    """``(controller, streams, decisions, t of the last one)``: resumed from the checkpoint,
    or a new one on the run's seeded streams; the settings it does not use are said."""
    from minitaxis import seeding
    from minitaxis.cli import settings_use
    from minitaxis.motion import Motion

    args, chosen = run.args, run.chosen
    settings_use.note("run", chosen.unused, run.err)
    if args.resume:
        resumed = _resume(run, plan, chosen)
        return resumed.controller, resumed.streams, resumed.decisions, resumed.last_t
    streams = {"learner": seeding.stream(args.seed, "learner"),
               "motion": seeding.stream(args.seed, "motion")}
    motion = Motion(rng=streams["motion"].random, **chosen.motion) \
        if chosen.entry.uses_motion else None
    try:
        controller = chosen.entry.build(streams["learner"].random, motion, chosen.own)
    except BadParameter as e:
        raise UsageError(str(e))
    return controller, streams, 0, None


def _provenance(run, append):
    """The comment lines that start this session's part of the log."""
    import datetime

    from minitaxis import __version__, provenance

    args = run.args
    info = {"version": __version__, "controller": run.chosen.entry.name,
            "settings": run.chosen.settings(), "seed": args.seed, "interval": run.interval,
            "sensor": list(args.sensors), "drive": args.drive}
    if run.started is None:  # one instant for the log, the journal and the bag
        run.started = datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds")
    return provenance.block(info, run.started, run.decisions if append else None)


def _open_traces(run):
    """The log (or journal), opened and locked by :func:`_lock`: its header is written (and
    fsynced) before any move, unless it goes on from a resumed run's rows."""
    from minitaxis import checkpoint
    from minitaxis.trace import CsvTrace

    out = run.journal_out
    if out is None:
        return
    what = "log" if run.args.log else "journal"
    try:
        fresh = out.size() == 0
        trace = CsvTrace(out.file, header=fresh, sync=True,
                         comments=_provenance(run, not fresh))  # said per session
        trace.path = out.path
        if fresh:
            checkpoint.sync_directory(out.path)  # the new file's name survives a power cut too
    except OSError as e:
        try:
            out.file.close()  # said once, here: the unwritten header cannot be written on close
        except OSError:
            pass
        out.file = None
        raise UsageError("cannot write %s %r: %s" % (what, out.given, e.strerror or e))
    run.traces.append((out.path, trace))


def _drive(run):
    """Step 2: open the drive and run the loop; ``(status, reason, then, error)`` of its end."""
    from hal import specs
    from minitaxis.loop import run_loop
    from minitaxis.ports import MonotonicClock

    args, recorder = run.args, run.recorder
    try:
        try:
            run.drive = drive = specs.open_drive(args.drive, args)
            pose = drive if callable(getattr(drive, "pose", None)) else None
            pose, loop_recorder = run.outputs.attach(run, drive, pose, recorder)
            for trace in recorder.traces:
                trace.pose = pose
            hazards = drive if callable(getattr(drive, "hazard", None)) else None
            if callable(getattr(drive, "show_decisions", None)):  # the bench drive
                drive.show_decisions(specs.reading_unit(run.sensor))
                recorder.show = drive.decision
            print("minitaxis run: %s; %s; interval %g s%s" % (
                _describe(run.sensor, args.sensor), _describe(drive, args.drive), run.interval,
                "; resuming after decision %d" % run.decisions if args.resume else ""),
                file=run.err)
            forever = run.duration is None and args.steps is None
            run_loop(run.controller, run.sensor, drive, MonotonicClock(), run.interval,
                     duration=math.inf if forever else run.duration, max_steps=args.steps,
                     hazards=hazards, recorder=loop_recorder)
        finally:
            run.guard.hold_all()  # from here on, signals wait until the way out is done
    except BaseException as e:  # noqa: B902 -- every way out is in OUTCOMES
        return outcome(e, args.sensor, args.drive) + (e,)
    return 0, "normal end", None, None


def _shut(run, status, reason, then, error):
    """Step 3: stop and close the drive, save the checkpoint, say how the run ended."""
    args, err, recorder = run.args, run.err, run.recorder
    if run.drive is not None:
        status = _shut_down(run.drive, err, status)
    status = run.outputs.finish(status, reason, error)  # after the stop: bag, last diagnostics
    saved = False
    if run.save is not None and then != "unsaved":
        try:
            run.save(recorder.last, reason)
            saved = True
        except (OSError, CheckpointError) as e:
            print("minitaxis run: %s" % (e,), file=err)
            status = status or 1
    print("minitaxis run: %s after %d decisions (%d in all)%s" % (
        one_line(reason), recorder.decisions, recorder.start_decisions + recorder.decisions,
        "; checkpoint saved to %s" % args.checkpoint if saved else
        "; checkpoint NOT saved" if args.checkpoint else ""), file=err)
    if then == "raise":
        raise error
    if then == "usage":
        raise UsageError(str(error))
    return status


def _describe(thing, spec):
    describe = getattr(thing, "describe", None)
    return describe() if callable(describe) else repr(spec)


def _shut_down(drive, err, status):
    """Stop the drive again (run_loop did; a signal may have cut that short) and close it."""
    for step in ("stop", "close"):
        fn = getattr(drive, step, None)
        if not callable(fn):
            continue
        try:
            fn()
        except (DriveError, OSError) as e:
            print("minitaxis run: drive %s failed: %s" % (step, e), file=err)
            status = status or 1
    return status
