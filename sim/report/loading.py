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
import json
import math
import os

from minitaxis import controllers as registry
from minitaxis.errors import MinitaxisError
from sim.metrics import from_trace
from sim.zones import CAPTURE_RADIUS_M, CROSSING_RADIUS_M, MAX_RADIUS_M

__all__ = ["ReportError", "Run", "Study", "read_trace", "read_provenance", "field_from_description",
           "load_sim_dir", "load_log"]

_EXACT = ("arrival_s", "crossing_s", "closest_m", "retention")  # taken from summary.json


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

    try:
        if data is None:
            with open(path, "rb") as f:
                data = f.read()
    except OSError as e:
        raise ReportError("cannot read trace %r: %s" % (path, e.strerror or e))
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


def load_sim_dir(directory):
    """The studies (one per scenario) of a ``minitaxis sim --out`` directory."""
    path = os.path.join(directory, "summary.json")
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except OSError as e:
        raise ReportError("cannot read %r: %s (expected a directory written by "
                          "'minitaxis sim --out DIR')" % (path, e.strerror or e))
    except ValueError as e:
        raise ReportError("%r is not valid JSON: %s" % (path, e))
    try:
        scenarios = doc["scenarios"]
        runs = doc["runs"]
        duration = doc.get("settings", {}).get("duration_s")
        studies = []
        order = list(dict.fromkeys(r["scenario"] for r in runs))  # as the study ran them
        for name in order + [n for n in scenarios if n not in order]:
            desc = scenarios[name]
            mine = [r for r in runs if r["scenario"] == name]
            if not mine:
                continue
            peak = _summary_peak(desc["peak"], name, path)
            rc = _summary_radius(desc, "capture_radius_m", CAPTURE_RADIUS_M, name, path)
            rx = _summary_radius(desc, "crossing_radius_m", CROSSING_RADIUS_M, name, path)
            loaded = []
            for r in mine:
                if not r.get("trace"):
                    raise ReportError("run %r in %r names no trace file: run 'minitaxis sim "
                                      "--out DIR' to write them" % (r, path))
                rows = read_trace(os.path.join(directory, r["trace"]))
                metrics = from_trace(rows, peak, rc, rx, duration=duration)
                for key in _EXACT:  # the simulator's exact values, not the trace's chords
                    if key in r:
                        metrics[key] = r[key]
                label = "(%g, %g) %g° s%d" % (r["start"][0], r["start"][1], r["heading_deg"],
                                              r["seed"])
                loaded.append(Run(label, rows, metrics, r))
            try:
                field = field_from_description(desc["field"])
            except Exception:  # an unknown or damaged description: draw without a heat map
                field = None
            studies.append(Study(name, desc.get("description", name), peak, rc, rx, loaded,
                                 field, desc.get("arena"), desc.get("starts"),
                                 doc.get("summary", {}).get(name), duration,
                                 doc.get("settings", {}).get("controller") or None))
    except (KeyError, TypeError, IndexError) as e:
        raise ReportError("%r is malformed (%r missing or wrong): expected the summary.json "
                          "of 'minitaxis sim --out DIR'" % (path, e))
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
