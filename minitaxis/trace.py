"""The trace: one CSV row per decision, the same for the simulator and a robot.

======== ====== ==========================================================
column   unit   meaning
======== ====== ==========================================================
t        s      time since the start of the run
x, y     m      robot centre (empty when no pose source exists)
heading  deg    robot heading, (-180, 180] (empty without a pose source)
reading  any    the sensor reading consumed at this decision
phase           phase chosen for the next interval (0 passive, 1 active)
state           learner state of this reading (0..3)
action          action chosen (0 Markov switch, 1 forced switch)
reward          reward given at this decision
hazard          empty, or the hazard that paused the run ("bump", ...)
======== ====== ==========================================================

Lines that start with ``#`` are comments: ``minitaxis run`` starts its log with
its provenance (:mod:`minitaxis.provenance`: controller, settings, seed,
version, sensor, drive) and a resumed run adds a block before its first row.
Ordinary tools skip them: pandas ``read_csv(path, comment="#")``.

``t`` is written with six decimals (``"%.6f"``, microseconds: ``0.000003``,
never ``2.645000222400995e-06``); the pose, reading and reward with ``repr``,
so they read back as exactly the floats the run used.

:func:`read_rows` reads a trace back strictly (every cell parsed and checked,
``t`` finite and strictly increasing); a last line without its newline (a
write cut short by a power cut) is set aside as ``torn``, not an error.
"""

import math
import os
import stat

from minitaxis import files
from minitaxis.errors import BadParameter, DriveError
from minitaxis.limits import MAX_ELAPSED_S, MAX_POSITION_M, MAX_TRACE_BYTES

COLUMNS = ("t", "x", "y", "heading", "reading", "phase", "state", "action", "reward", "hazard")
HEADER = ",".join(COLUMNS) + "\n"


def _num(v):
    return "" if v is None else repr(v)


def heading_deg(rad):
    """A heading in radians as degrees in (-180, 180]."""
    d = math.degrees(math.atan2(math.sin(rad), math.cos(rad)))
    return 180.0 if d == -180.0 else d


class CsvTrace:
    """A loop recorder that writes the trace to an open text file.

    ``CsvTrace(file, pose=None, flush=True)``: ``pose`` is a pose port
    (``pose() -> (x, y, heading_rad)``) or ``None`` for empty pose cells;
    with ``flush`` every row is flushed so a crash of the program loses at
    most that row; with ``sync`` as well every row (and the header) is
    fsynced to the disk, so a power cut loses at most that row too (a file
    that is not a regular file, like ``/dev/stdout``, is only flushed).
    ``comments`` (text of ``#`` lines, each ending in a newline) is written first, before
    the header (or, with ``header=False``, before the rows this trace appends).
    """

    def __init__(self, file, pose=None, flush=True, header=True, sync=False, comments=""):
        self.file = file
        self.pose = pose
        self.flush = flush or sync
        self.sync = sync and _is_regular(file)
        self.rows = 0
        if comments and not all(line.startswith("#") for line in comments.splitlines()):
            raise ValueError("comments %r: expected lines that start with '#'" % (comments,))
        if header or comments:
            file.write(comments + (HEADER if header else ""))
            self._flush()

    def __call__(self, t, reading, controller, hazard):
        if self.pose is not None:
            x, y, h = _checked_pose(self.pose.pose())
            pose = "%r,%r,%r" % (x, y, heading_deg(h))
        else:
            pose = ",,"
        if reading is None:
            row = "%.6f,%s,,,,,,%s\n" % (t, pose, hazard or "")
        else:
            row = "%.6f,%s,%s,%s,%s,%s,%s,%s\n" % (
                t, pose, _num(reading), _num(controller.phase), _num(controller.state),
                _num(controller.action), _num(controller.reward), hazard or "")
        self.file.write(row)
        self.rows += 1
        self._flush()

    def _flush(self):
        if self.flush:
            self.file.flush()
            if self.sync:
                os.fsync(self.file.fileno())


def _checked_pose(pose):
    """``(x, y, heading)`` as floats, or DriveError: a pose the log cannot hold is a fault of
    the pose source (the robot's port), never a row."""
    try:
        x, y, h = pose
        values = (float(x), float(y), float(h))
    except (TypeError, ValueError, OverflowError):
        raise DriveError("the pose source returned %s: expected (x_m, y_m, heading_rad)"
                         % (repr(pose)[:80],))
    if any(isinstance(v, bool) for v in (x, y, h)) or any(v - v != 0.0 for v in values):
        raise DriveError("the pose source returned %s: expected three finite numbers"
                         % (repr(pose)[:80],))
    return values


def _is_regular(file):
    try:
        return stat.S_ISREG(os.fstat(file.fileno()).st_mode)
    except (AttributeError, OSError, ValueError):  # no file descriptor (io.StringIO, ...)
        return False


class TraceError(ValueError):
    """A file is not a well-formed trace; the message names the file, the line and the cell."""


class Row:
    """One trace row read back: floats, ints, None for empty cells, ``hazard`` a str or None;
    ``line`` its line in the file (1-based; None when not read from one)."""

    __slots__ = COLUMNS + ("line",)

    def __init__(self, values, line=None):
        for name, value in zip(COLUMNS, values):
            setattr(self, name, value)
        self.line = line

    def __repr__(self):
        return "Row(%s)" % ", ".join("%s=%r" % (n, getattr(self, n)) for n in COLUMNS)


def _float_cell(text, name, empty_ok):
    if text == "":
        if empty_ok:
            return None
        raise ValueError("%s is empty" % name)
    value = float(text)  # ValueError for anything that is not a number
    if not math.isfinite(value):
        raise ValueError("%s %r is not finite" % (name, text))
    return value


def _int_cell(text, name, choices):
    if text not in choices:
        raise ValueError("%s %r is invalid: expected one of %s" % (name, text, ", ".join(choices)))
    return int(text)


def parse_row(line):
    """A :class:`Row` from one line without its newline; ValueError naming the bad cell."""
    cells = line.split(",")
    if len(cells) != len(COLUMNS):
        raise ValueError("%d cells: expected %d (%s)" % (len(cells), len(COLUMNS), HEADER.strip()))
    t = _float_cell(cells[0], "t", False)
    if not 0.0 <= t <= MAX_ELAPSED_S:
        raise ValueError("t %r is out of range: expected seconds, 0 <= t <= %g"
                         % (cells[0][:40], MAX_ELAPSED_S))
    pose = [_float_cell(c, n, True) for c, n in zip(cells[1:4], ("x", "y", "heading"))]
    for value, name in zip(pose[:2], ("x", "y")):
        if value is not None and abs(value) > MAX_POSITION_M:
            raise ValueError("%s %r is out of range: expected |%s| <= %g m"
                             % (name, value, name, MAX_POSITION_M))
    if (pose[0] is None) != (pose[1] is None):
        raise ValueError("x and y: expected both or neither")
    hazard = cells[9] or None
    if hazard is not None and not hazard.replace("_", "").replace("-", "").isalnum():
        raise ValueError("hazard %r is not a hazard name" % (hazard,))
    if hazard is not None:
        if any(cells[4:9]):
            raise ValueError("a hazard row has a decision (reading ... reward)")
        return Row([t] + pose + [None] * 5 + [hazard])
    reading = _float_cell(cells[4], "reading", False)
    phase = _int_cell(cells[5], "phase", ("0", "1"))
    state = _int_cell(cells[6], "state", ("0", "1", "2", "3"))
    action = _int_cell(cells[7], "action", ("0", "1"))
    reward = _float_cell(cells[8], "reward", False)
    return Row([t] + pose + [reading, phase, state, action, reward, None])


def read_rows(path, data=None, comments=None):
    """``(rows, valid_bytes, torn)`` of the trace at ``path``: the :class:`Row` s, the length
    of the well-formed part and the torn last line (bytes without a newline, else ``b""``).

    ``data`` is the file's content when already read; ``comments``, a list, receives the
    ``#`` lines as ``(line number, text after the '#')``. A missing header, a malformed
    line, a non-finite or non-increasing ``t`` or binary content is a :class:`TraceError`
    naming the file and the line. A file that holds only comments (and perhaps a header
    cut short) has logged nothing: ``([], 0, data)``.
    """
    if data is None:
        try:  # the strict reader: a regular file, at most MAX_TRACE_BYTES
            data = files.read_bytes(path, "trace", MAX_TRACE_BYTES)
        except BadParameter as e:
            raise TraceError(str(e))
    lines = data.split(b"\n")
    torn = lines.pop()  # b"" when the file ends with its newline
    found = [] if comments is None else comments
    rows = []
    header = False
    last_t = None
    for i, raw in enumerate(lines, 1):
        if raw.startswith(b"#"):
            found.append((i, _comment(path, i, raw)))
            continue
        if not header:
            if raw.rstrip(b"\r") != HEADER.strip().encode():
                raise TraceError("%r is not a minitaxis trace: expected the header %s"
                                 % (path, HEADER.strip()))
            header = True
            continue
        try:
            line = raw.decode("ascii").rstrip("\r")
            row = parse_row(line)
        except ValueError as e:  # UnicodeDecodeError included
            raise TraceError("trace %r line %d is malformed: %s" % (path, i, e))
        if last_t is not None and not row.t > last_t:
            raise TraceError("trace %r line %d: t goes from %r to %r: expected strictly "
                             "increasing time" % (path, i, last_t, row.t))
        last_t = row.t
        row.line = i
        rows.append(row)
    if not header:
        if torn.startswith(b"#") or HEADER.encode().startswith(torn):  # nothing logged
            return [], 0, data
        raise TraceError("%r is not a minitaxis trace: expected the header %s"
                         % (path, HEADER.strip()))
    return rows, len(data) - len(torn), torn


def _comment(path, i, raw):
    try:
        return raw[1:].decode("utf-8").rstrip("\r")
    except UnicodeDecodeError:
        raise TraceError("trace %r line %d: a comment that is not UTF-8 text" % (path, i))
