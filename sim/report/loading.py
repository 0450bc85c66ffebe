"""The report's input: a ``minitaxis sim --out`` directory or a robot's trace CSV, as studies.

:func:`load_sim_dir` reads ``summary.json`` (which names each run's trace CSV
and describes each scenario's field, peak and zones) and every trace it names;
:func:`load_log` reads one trace CSV written by ``minitaxis run --log`` (with
the peak given, since a robot's log does not know where the source is), and
its provenance (the ``#`` lines: controller, settings, seed, version, sensor,
drive), which the page shows. Each
gives :class:`Study` objects, one per scenario, holding :class:`Run` objects.

Metrics: for a simulator directory, arrival, crossing, closest approach and
retention are the simulator's exact values from ``summary.json``; the action
bins (and everything for a robot's log) come from the trace rows through
:func:`sim.metrics.from_trace` (poses joined by straight segments).
"""

import csv
import io
import math
import os

from minitaxis import controllers as registry
from minitaxis import files, limits
from minitaxis.errors import BadParameter, MinitaxisError
from minitaxis.setting import check_number
from sim.metrics import from_trace
from sim.zones import CAPTURE_RADIUS_M, CROSSING_RADIUS_M, MAX_RADIUS_M

__all__ = ["ReportError", "Run", "Study", "read_trace", "read_provenance", "field_from_description",
           "load_sim_dir", "load_log"]

_EXACT = ("arrival_s", "crossing_s", "closest_m", "retention")  # taken from summary.json
MAX_SUMMARY_BYTES = 1 << 26
"""The largest ``summary.json`` read, bytes (64 MiB: 100,000 runs of about 600 bytes each)."""


class ReportError(MinitaxisError, ValueError):
    """The report's input is missing, malformed, or a dependency is not installed."""



class Run:
    """One run: its label, trace rows (dicts of CSV strings) and metrics."""

    def __init__(self, label, rows, metrics, meta=None):
        self.label = label
        self.rows = rows
        self.metrics = metrics
        self.meta = meta or {}
        self.t = [float(r["t"]) for r in rows if r["x"] not in ("", None)]
        self.x = [float(r["x"]) for r in rows if r["x"] not in ("", None)]
        self.y = [float(r["y"]) for r in rows if r["x"] not in ("", None)]


class Study:
    """One scenario's runs and what is known about its world."""

    def __init__(self, name, description, peak, capture_radius, crossing_radius, runs,
                 field=None, arena=None, starts=None, summary=None, duration=None,
                 controller=None, provenance=None):
        self.name = name
        self.description = description
        self.peak = peak
        self.capture_radius = capture_radius
        self.crossing_radius = crossing_radius
        self.runs = runs
        self.field = field
        self.arena = arena
        self.starts = starts or []
        self.summary = summary
        self.duration = duration
        self.controller = registry.DEFAULT if controller is None else controller
        self.provenance = list(provenance or ())  # minitaxis.provenance.Block s of a run's log


def read_trace(path, data=None, comments=None):
    """The rows of a trace CSV as dicts; :class:`ReportError` when it is not one.

    Read strictly (:func:`minitaxis.trace.read_rows`): every cell a finite number
    of its kind, ``t`` strictly increasing; a torn last line is left out; ``#``
    lines (a run log's provenance) go to the list ``comments`` when given.
    ``data``: the trace's bytes when they do not come from ``path`` (a bag's, say).
    """
    from minitaxis.trace import TraceError, read_rows

    if data is None:
        try:  # the strict reader: a regular file (never a FIFO or /dev/zero), bounded
            data = files.read_bytes(path, "trace", limits.MAX_TRACE_BYTES)
        except BadParameter as e:
            raise ReportError(str(e))
    if not data:
        raise ReportError("trace %r is empty: expected a trace CSV written by 'minitaxis run "
                          "--log' or 'minitaxis sim --out' (a run that never started?)" % path)
    try:
        _, valid, _ = read_rows(path, data, comments)
    except TraceError as e:
        raise ReportError(str(e))
    lines = [line for line in data[:valid].decode("utf-8").splitlines(True)
             if not line.startswith("#")]
    return list(csv.DictReader(io.StringIO("".join(lines), newline="")))


def read_provenance(path, comments):
    """The :class:`minitaxis.provenance.Block` s of a log's comment lines (ReportError when
    one is malformed)."""
    from minitaxis import provenance

    try:
        return provenance.parse(comments)[0]
    except ValueError as e:
        raise ReportError("trace %r: provenance %s" % (path, e))


def field_from_description(desc):
    """The :mod:`sim.fields` field a scenario's ``describe()["field"]`` describes, or None
    (:func:`sim.fields.from_description`: a room's several lamps too)."""
    from sim.fields import from_description

    return from_description(desc)


def _summary_radius(desc, key, default, name, path):
    """A zone radius of scenario ``name`` in ``path``: metres in (0, MAX_RADIUS_M]."""
    value = desc.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not (math.isfinite(value) and 0 < value <= MAX_RADIUS_M):
        raise ReportError("%r: scenario %s: %s=%r is out of range: expected metres in (0, %g]"
                          % (path, name, key, value, MAX_RADIUS_M))
    return float(value)


def _summary_peak(value, name, path):
    """The source of scenario ``name`` in ``path``: two finite numbers of metres."""
    if not isinstance(value, list) or len(value) != 2 or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
            for v in value):
        raise ReportError("%r: scenario %s: peak %r is invalid: expected [x, y] in metres"
                          % (path, name, value))
    return (float(value[0]), float(value[1]))


def _number(value, what, low=None, high=None, none_ok=False):
    """``value`` checked as a finite number in ``[low, high]`` (or None) for ``what``."""
    if value is None and none_ok:
        return None
    try:
        return check_number(what, value, low, high)
    except BadParameter as e:
        raise ReportError(str(e))


def _run_meta(r, path):
    """What the report reads of one run of ``summary.json``, every value checked: numbers
    finite and in range, the trace a plain file name (never a path out of the directory)."""
    if not isinstance(r, dict):
        raise ReportError("%r: a run is %s: expected an object" % (path, type(r).__name__))
    start = r.get("start")
    if not isinstance(start, list) or len(start) != 2:
        raise ReportError("%r: run start %s is invalid: expected [x, y] in metres"
                          % (path, files.shown(start)))
    for v in start:
        _number(v, "start", -limits.MAX_POSITION_M, limits.MAX_POSITION_M)
    _number(r.get("heading_deg"), "heading_deg", -1e6, 1e6)
    if isinstance(r.get("seed"), bool) or not isinstance(r.get("seed"), int):
        raise ReportError("%r: run seed %s is invalid: expected an integer"
                          % (path, files.shown(r.get("seed"))))
    for key in _EXACT:
        if key in r:
            _number(r[key], key, 0.0, 1.0 if key == "retention" else limits.MAX_ELAPSED_S,
                    none_ok=True)
    return r


def _arena(value, name, path):
    """A scenario's arena ``[x0, y0, x1, y1]`` (metres, x0 < x1, y0 < y1), or None."""
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 4:
        raise ReportError("%r: scenario %s: arena %s is invalid: expected [x0, y0, x1, y1]"
                          % (path, name, files.shown(value)))
    x0, y0, x1, y1 = (_number(v, "arena", -limits.MAX_POSITION_M, limits.MAX_POSITION_M)
                      for v in value)
    if not (x0 < x1 and y0 < y1):
        raise ReportError("%r: scenario %s: arena %s is empty: expected x0 < x1 and y0 < y1"
                          % (path, name, files.shown(value)))
    return [x0, y0, x1, y1]


def _starts(value, name, path):
    """A scenario's listed starts ``[[x, y, heading], ...]`` (checked), or None."""
    if value is None:
        return None
    if not isinstance(value, list) or not all(
            isinstance(p, list) and 2 <= len(p) <= 3 for p in value):
        raise ReportError("%r: scenario %s: starts %s are invalid: expected [[x, y, heading], "
                          "...]" % (path, name, files.shown(value)))
    return [[_number(v, "start", -limits.MAX_POSITION_M, limits.MAX_POSITION_M) for v in p]
            for p in value]


def _load_run(directory, path, r, peak, rc, rx, duration):
    """One run of ``summary.json`` (checked by :func:`_run_meta`) with its trace's rows."""
    if not r.get("trace"):
        raise ReportError("run %s in %r names no trace file: run 'minitaxis sim --out DIR' to "
                          "write them" % (files.shown(r), path))
    try:  # a plain file name inside the directory, never a path out of it
        trace = files.member(directory, r["trace"], "trace")
    except BadParameter as e:
        raise ReportError("%r: %s" % (path, e))
    rows = read_trace(trace)
    metrics = from_trace(rows, peak, rc, rx, duration=duration)
    for key in _EXACT:  # the simulator's exact values, not the trace's chords
        if key in r:
            metrics[key] = r[key]
    label = "(%g, %g) %g° s%d" % (r["start"][0], r["start"][1], r["heading_deg"], r["seed"])
    return Run(label, rows, metrics, r)


def load_sim_dir(directory):
    """The studies (one per scenario) of a ``minitaxis sim --out`` directory.

    ``summary.json`` is read by the strict reader (:func:`minitaxis.files.load_json`: a
    regular file, bounded, numbers finite, nesting bounded); every value the report uses
    is checked; a run's trace is found only as a plain file name inside ``directory``
    (:func:`minitaxis.files.member`).
    """
    path = os.path.join(directory, "summary.json")
    try:
        doc = files.load_json(path, "summary", MAX_SUMMARY_BYTES,
                              "the summary.json of 'minitaxis sim --out DIR'")
    except BadParameter as e:
        raise ReportError(str(e))
    if not isinstance(doc, dict) or not isinstance(doc.get("scenarios"), dict) \
            or not isinstance(doc.get("runs"), list):
        raise ReportError("%r is malformed: expected the summary.json of 'minitaxis sim --out "
                          "DIR' (an object with \"scenarios\" and \"runs\")" % path)
    try:
        scenarios = doc["scenarios"]
        runs = doc["runs"]
        settings = doc.get("settings", {})
        if not isinstance(settings, dict):
            raise TypeError("settings")
        duration = _number(settings.get("duration_s"), "duration_s", 0.0, limits.MAX_ELAPSED_S,
                           none_ok=True)
        for r in runs:
            _run_meta(r, path)
            if not isinstance(r.get("scenario"), str):
                raise ReportError("%r: run scenario %s is invalid: expected a name"
                                  % (path, files.shown(r.get("scenario"))))
        studies = []
        order = list(dict.fromkeys(r["scenario"] for r in runs))  # as the study ran them
        for name in order + [n for n in scenarios if n not in order]:
            desc = scenarios[name]
            if not isinstance(desc, dict):
                raise ReportError("%r: scenario %s is %s: expected an object"
                                  % (path, files.shown(name), type(desc).__name__))
            mine = [r for r in runs if r["scenario"] == name]
            if not mine:
                continue
            peak = _summary_peak(desc["peak"], name, path)
            rc = _summary_radius(desc, "capture_radius_m", CAPTURE_RADIUS_M, name, path)
            rx = _summary_radius(desc, "crossing_radius_m", CROSSING_RADIUS_M, name, path)
            loaded = [_load_run(directory, path, r, peak, rc, rx, duration) for r in mine]
            try:
                field = field_from_description(desc["field"])
            except Exception:  # an unknown or damaged description: draw without a heat map
                field = None
            description = desc.get("description", name)
            controller = settings.get("controller") or None
            if not isinstance(description, str) or not isinstance(controller, (str, type(None))):
                raise TypeError("description")
            summary = doc.get("summary", {})
            studies.append(Study(name, description, peak, rc, rx, loaded, field,
                                 _arena(desc.get("arena"), name, path),
                                 _starts(desc.get("starts"), name, path),
                                 summary.get(name) if isinstance(summary, dict) else None,
                                 duration, controller))
    except (KeyError, TypeError, IndexError, ValueError) as e:
        if isinstance(e, ReportError):
            raise
        raise ReportError("%r is malformed (%s missing or wrong): expected the summary.json "
                          "of 'minitaxis sim --out DIR'" % (path, files.shown(str(e))))
    if not studies:
        raise ReportError("%r lists no runs" % path)
    return studies


def _text(name):
    """A file name as text a page can hold (bytes that are not UTF-8 shown as U+FFFD)."""
    return name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")


def load_log(path, peak, capture_radius=CAPTURE_RADIUS_M, crossing_radius=CROSSING_RADIUS_M,
             data=None):
    """A study of one ``minitaxis run --log`` trace; ``peak`` is the source's ``(x, y)``;
    ``data`` the trace's bytes when not read from ``path`` (a ``run --bag``'s)."""
    comments = []
    rows = read_trace(path, data, comments)
    blocks = read_provenance(path, comments)
    controller = blocks[0].info.get("controller") if blocks else None
    if controller not in registry.NAMES:
        controller = None  # a log of an earlier version, or not ours: the learner's figures
    if not any(r["x"] not in ("", None) for r in rows):
        raise ReportError("trace %r has no poses (x, y empty): the figures need a pose "
                          "source (odometry) in the log" % path)
    try:
        metrics = from_trace(rows, peak, capture_radius, crossing_radius)
    except ValueError as e:
        raise ReportError("trace %r: %s" % (path, e))
    name = _text(os.path.splitext(os.path.basename(path))[0])
    first = next(r for r in rows if r["x"] not in ("", None))
    start = [float(first["x"]), float(first["y"]), float(first["heading"] or 0.0)]
    return [Study(name, "robot log %s" % _text(os.path.basename(path)), tuple(peak),
                  capture_radius, crossing_radius, [Run(name, rows, metrics)], starts=[start],
                  controller=controller, provenance=blocks)]
