"""A run's session on the robot: resume from a checkpoint and its log, replay, record.

``minitaxis run`` (:mod:`minitaxis.cli.run_cmd`) is the command line around
this module; here is the library logic, which raises library errors
(:class:`ResumeError`, a :class:`~minitaxis.errors.CheckpointError`) and prints
nothing: what a user should be told comes back as ``notes``.

The record a resumed run trusts is its *journal*: the run's log when that is a
regular file, else a journal beside the checkpoint (:func:`journal_path`).
After SIGKILL or a power cut the checkpoint may be behind it; :func:`resume`
restores the checkpoint (the controller's state through its registry entry,
:mod:`minitaxis.controllers`) and then :func:`replay` takes again every decision
the journal holds after the checkpoint's ``log.rows`` (each must be the decision
the controller takes again), so the run continues from the last decision that
reached the log, exactly (the controller's state, the controller's and the
motion's random streams). A torn last line is cut off (and said in the notes).

:class:`Recorder` is the loop's recorder: each decision's log rows (fsynced),
then its checkpoint snapshot, with signals held, so a signal never splits a
row from its snapshot. CPython only (files, fsync); standard library only.
"""

import os

from minitaxis import checkpoint, outputs
from minitaxis.errors import BadParameter, BadReading, CheckpointError

__all__ = ["ResumeError", "Resumed", "journal_path", "open_outputs",
           "resume", "replay", "Recorder"]



class ResumeError(CheckpointError):
    """A checkpoint or its log cannot continue the requested run (the message says why)."""


class Resumed:
    """What :func:`resume` restored: ``controller`` (for :func:`minitaxis.run_loop`),
    ``streams`` (name -> ``random.Random``), ``decisions`` (taken in all), ``last_t``
    (seconds of the last decision, or None), ``log_rows`` (rows the journal held) and
    ``notes`` (lines to tell the user)."""

    __slots__ = ("controller", "streams", "decisions", "last_t", "log_rows", "notes")

    def __init__(self, controller, streams, decisions, last_t, log_rows, notes):
        self.controller = controller
        self.streams = streams
        self.decisions = decisions
        self.last_t = last_t
        self.log_rows = log_rows
        self.notes = notes


def journal_path(log, checkpoint_path):
    """The file a run's decisions are replayed from: ``log`` when given, else (with a
    checkpoint) a journal beside it; None without either."""
    if log:
        return log
    return outputs.journal_path(checkpoint_path) if checkpoint_path else None


def open_outputs(log, checkpoint_path, resume=False, reserved=()):
    """A run's outputs opened and held (:class:`minitaxis.outputs.Outputs`): ``(outputs,
    journal, checkpoint)``, each an :class:`~minitaxis.outputs.Output` or None.

    The journal is ``log`` (or the journal beside the checkpoint), appended and locked on
    its inode; the checkpoint is locked by its lock file. Everything the opener refuses
    (another run's files, two outputs on one file, an existing log or checkpoint without
    ``resume``, a directory or FIFO) is an :class:`~minitaxis.errors.OutputError`.
    ``reserved``: ``[(option, path)]`` of outputs other writers make (a bag), checked
    against these so that no two are one file.
    """
    outs = outputs.Outputs()  # the checkpoint first: a live run's is refused naming its PID
    ck = outs.add("--checkpoint", checkpoint_path, outputs.CHECKPOINT, resume) \
        if checkpoint_path else None
    path = journal_path(log, checkpoint_path)
    journal = outs.add("--log" if log else "the journal", path, outputs.LOG, resume) \
        if path else None
    for option, other in reserved:
        outs.add(option, other, outputs.RESERVED)
    outs.open()
    return outs, journal, ck


def resume(checkpoint_path, journal, plan, entry, settings=None, motion_settings=None):
    """The run saved in ``checkpoint_path``, continued through ``journal`` (:class:`Resumed`;
    ``journal`` is the run's open log, an :class:`~minitaxis.outputs.Output` of
    :func:`open_outputs`, or None).

    ``plan`` is the requested run (the checkpoint's ``"run"`` layout); ``entry`` the
    :class:`~minitaxis.controllers.Controller` that runs it (it restores the saved
    state): a checkpoint of another controller is refused. ``settings`` (its own) and
    ``motion_settings``, when given, replace the saved ones after the replay
    (``--override-params``); without them a checkpoint saved with other settings is
    refused. Every refusal is a :class:`ResumeError` naming the file and the cause.
    """
    from minitaxis.motion import Motion

    try:
        data = checkpoint.load(checkpoint_path)
    except CheckpointError as e:
        raise ResumeError("cannot resume from %r: %s" % (checkpoint_path, e))
    held = data["controller"]["name"]
    if held != entry.name:
        raise ResumeError("checkpoint %r holds a run of controller %s, not %s: resume it with "
                          "--controller %s, or start afresh with another --checkpoint"
                          % (checkpoint_path, held, entry.name, held))
    diffs = checkpoint.differences(data["run"], plan)
    if diffs and settings is None:
        raise ResumeError("checkpoint %r was saved with other parameters (%s): pass the same "
                          "settings, or --override-params to continue with the new ones"
                          % (checkpoint_path, "; ".join(diffs)))
    try:
        streams = checkpoint.restore_streams(data)
        motion = Motion(rng=streams["motion"].random, **data["run"]["motion"])
        controller = entry.restore(data["controller"]["state"], streams["learner"].random,
                                   motion)
    except (CheckpointError, BadParameter, TypeError, ValueError, KeyError, AttributeError,
            OverflowError, RecursionError) as e:
        raise ResumeError("cannot resume from %r: %s" % (checkpoint_path, e))
    notes = []
    last_t, log_rows, replayed = _replay_journal(checkpoint_path, journal, data, entry,
                                                 controller, notes)
    if settings is not None:
        motion = Motion(rng=streams["motion"].random, **dict(motion_settings or {}))
        controller = entry.resettled(controller, settings, streams["learner"].random, motion)
    return Resumed(controller, streams, data["decisions"] + replayed, last_t, log_rows, notes)


def _replay_journal(checkpoint_path, journal, data, entry, controller, notes):
    """Take again the decisions ``journal`` holds after the checkpoint: ``(t of the last
    decision, rows the journal holds, decisions replayed)``. The journal is read through
    its locked file."""
    from minitaxis.limits import MAX_TRACE_BYTES
    from minitaxis.trace import TraceError, read_rows

    last_t = data.get("t")
    recorded = data.get("log")
    path = None if journal is None else journal.path
    if recorded is not None:
        # stored relative to the checkpoint (a moved run folder resumes); absolute in earlier
        # checkpoints
        expected = outputs.resolve_recorded(recorded["path"], checkpoint_path)
        if path is None or path != expected:
            raise ResumeError("checkpoint %r continues the log %r: resume with the --log of the "
                              "run it continues" % (checkpoint_path, expected))
    if journal is None or journal.created:
        if recorded is not None and recorded["rows"]:
            raise ResumeError("the log %r of checkpoint %r is missing: it holds the decisions "
                              "to continue from" % (path, checkpoint_path))
        return last_t, 0, 0
    try:
        rows, valid, torn = read_rows(path, journal.read(MAX_TRACE_BYTES))
    except (TraceError, BadParameter) as e:
        raise ResumeError("cannot resume from %r: %s" % (checkpoint_path, e))
    if torn:
        journal.cut(valid)  # the one shortening of a log: bytes no decision owns
        notes.append("dropped the torn last line of %r (%d bytes, cut short when the run was): "
                     "%s" % (path, len(torn), _shown_bytes(torn)))
    start = len(rows) if recorded is None else recorded["rows"]
    if len(rows) < start:
        raise ResumeError("log %r %s, but checkpoint %r was saved after row %d: the log is not "
                          "the one of this checkpoint"
                          % (path, "is empty" if valid == 0 else "has %d rows" % len(rows),
                             checkpoint_path, start))
    replayed = replay(controller, rows, start, path, checkpoint_path, entry.replayed)
    if replayed:
        notes.append("replayed the %d decision%s logged after the checkpoint"
                     % (replayed, "" if replayed == 1 else "s"))
    return (rows[-1].t if rows else last_t), len(rows), replayed


def _shown_bytes(data, keep=40):
    """``data`` as a message shows it: its first bytes, and how many there were."""
    text = repr(data[:keep])
    return text if len(data) <= keep else "%s... (%d bytes)" % (text, len(data))


def replay(controller, rows, start, path="log", source="the checkpoint", fed=None):
    """Feed ``controller`` the readings of ``rows[start:]`` (hazard rows skipped), checking
    that each decision is the logged one; how many were replayed. ``fed(reading)`` is
    what to give it for a logged reading (default the reading itself;
    :meth:`minitaxis.controllers.Controller.replayed`).

    A reading the controller refuses, or a decision (phase, state, action, reward) other
    than the logged one, is a :class:`ResumeError` naming ``path`` and the line.
    """
    replayed = 0
    for i, row in enumerate(rows[start:], start + 2):
        line = i if row.line is None else row.line
        if row.hazard is not None:
            continue
        try:
            controller.act(row.reading if fed is None else fed(row.reading))
        except BadReading as e:
            raise ResumeError("log %r line %d: %s" % (path, line, e))
        got = (controller.phase, controller.state, controller.action, controller.reward)
        logged = (row.phase, row.state, row.action, row.reward)
        if got != logged:
            raise ResumeError("log %r line %d does not follow from checkpoint %r (phase, state, "
                              "action, reward logged %r, replayed %r): it is another run's log"
                              % (path, line, source, logged, got))
        replayed += 1
    return replayed


class Recorder:
    """The loop's recorder: log rows (fsynced), then the checkpoint snapshot, signals held.

    ``Recorder(guard, traces, snapshot, save, every, offset, start_decisions, last_t=None)``:
    ``guard.held()`` a context in which signals wait; ``traces`` the
    :class:`~minitaxis.trace.CsvTrace` s each decision is written to;
    ``snapshot(t, decisions)`` a checkpoint dict of the state after the decision at
    ``t``, the ``decisions``-th in all; ``save(data, reason)``
    writes one (None: no checkpoint, and no snapshots are made); a save every ``every``
    decisions; ``offset`` added to the loop's time (a resumed run's log goes on);
    ``start_decisions`` taken before this session. ``show(t, reading, phase)``, when
    set, is told each decision (the bench drive's display).
    """

    def __init__(self, guard, traces, snapshot, save, every, offset, start_decisions,
                 last_t=None):
        self.guard = guard
        self.traces = traces
        self.show = None
        self.snapshot = snapshot
        self.save = save
        self.every = every
        self.offset = offset
        self.start_decisions = start_decisions
        self.decisions = 0
        self.last = snapshot(last_t, start_decisions) if save is not None else None

    def __call__(self, t, reading, controller, hazard):
        with self.guard.held():
            t += self.offset
            for trace in self.traces:
                try:
                    trace(t, reading, controller, hazard)
                except OSError as e:
                    raise OSError(e.errno, "cannot write the log %r: %s"
                                  % (getattr(trace, "path", None) or trace.file.name,
                                     e.strerror or e))
            if reading is not None:
                if self.show is not None:
                    self.show(t, reading, controller.phase)
                self.decisions += 1
                if self.save is not None:
                    self.last = self.snapshot(t, self.start_decisions + self.decisions)
                    if self.decisions % self.every == 0:
                        self.save(self.last, "periodic")
