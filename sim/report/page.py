"""The report's HTML page and the writing of every file of a report.

:func:`write_report` draws each study's figures (:mod:`sim.report.figures`)
into PNG files and writes ``index.html`` (:func:`page`): per scenario the
summary table, one row per run, and every figure with its caption.
"""

import html
import os

from sim.metrics import summarize
from sim.report.figures import MAKERS, figures_of, matplotlib_classes
from sim.report.loading import ReportError

__all__ = ["page", "write_report"]


def _cell(v, fmt, scale=1.0):
    return "not reached" if v is None else fmt % (v * scale)


def _study_html(study, images):
    e = html.escape
    parts = ["<section><h2>%s</h2><p>%s; peak (%g, %g) m, capture zone %g m, crossing "
             "%g m.</p>" % (e(study.name), e(study.description), study.peak[0], study.peak[1],
                            study.capture_radius, study.crossing_radius)]
    parts += _provenance_html(study.provenance)
    runs = study.runs
    s = summarize([r.metrics for r in runs])
    arrival = "not reached in any run"
    if s["reached"]:
        arrival = "%.1f (mean %.1f%s)" % (s["arrival_median_s"], s["arrival_mean_s"],
                                          "" if s["arrival_sd_s"] is None
                                          else " &plusmn; %.1f" % s["arrival_sd_s"])
    parts.append("<table class='summary'><tr><th>runs</th><th>reached 1 m zone</th>"
                 "<th>crossed 0.1 m</th><th>arrival median of the arrived (s)</th>"
                 "<th>retention median (%)</th><th>closest median (m)</th></tr>")
    parts.append("<tr><td>%d</td><td>%d/%d</td><td>%d/%d</td><td>%s</td><td>%s</td><td>%s</td>"
                 "</tr></table>" % (
                     s["runs"], s["reached"], s["runs"], s["crossed"], s["runs"], arrival,
                     _cell(s["retention_median"], "%.1f", 100.0),
                     _cell(s["closest_median_m"], "%.3f")))
    parts.append("<table class='runs'><tr><th>#</th><th>run</th><th>arrival (s)</th>"
                 "<th>first crossing (s)</th><th>retention (%)</th><th>closest (m)</th></tr>")
    for i, r in enumerate(runs):
        m = r.metrics
        parts.append("<tr><td>%d</td><td>%s</td><td>%s</td><td>%s</td><td>%s</td><td>%.3f</td>"
                     "</tr>" % (i + 1, e(r.label), _cell(m["arrival_s"], "%.1f"),
                                _cell(m["crossing_s"], "%.1f"),
                                "-" if m["retention"] is None else "%.1f" % (100 * m["retention"]),
                                m["closest_m"]))
    parts.append("</table>")
    for kind in figures_of(study):
        src = images[kind]
        parts.append("<figure><img src='%s' alt='%s %s'><figcaption>%s</figcaption></figure>"
                     % (e(src), e(study.name), kind, e(_CAPTIONS[kind])))
    parts.append("</section>")
    return "\n".join(parts)


_SHOWN = (("controller", "controller"), ("settings", "settings"), ("seed", "seed"),
          ("interval", "interval (s)"), ("sensor", "sensor"), ("drive", "drive"),
          ("version", "minitaxis"))


def _shown(key, value):
    if key == "settings" and isinstance(value, dict):
        return ", ".join("%s=%s" % (k, _number(v)) for k, v in sorted(value.items()))
    if key == "sensor" and isinstance(value, list):
        return " (left), ".join(str(v) for v in value) + (" (right)" if len(value) == 2 else "")
    return _number(value)


def _number(v):
    return "%.6g" % v if isinstance(v, float) else str(v)


def _changes(first, info):
    """``["drive create3:/r2", "settings gain=7", ...]``: what a resumed session changed."""
    out = []
    for key, _ in _SHOWN:
        old, new = first.get(key), info.get(key)
        if old == new:
            continue
        if key == "settings" and isinstance(old, dict) and isinstance(new, dict):
            new = dict((k, v) for k, v in new.items() if old.get(k, object()) != v)
        out.append("%s %s" % (key, _shown(key, new)))
    return out


def _provenance_html(blocks):
    """The run's provenance (its log's ``#`` lines) as a table, one row per session."""
    if not blocks:
        return []
    e = html.escape
    first = blocks[0].info
    out = ["<table class='provenance'><tr><th colspan='2'>what produced this log (started "
           "%s)</th></tr>" % e(blocks[0].started)]
    for key, label in _SHOWN:
        if key in first:
            out.append("<tr><th>%s</th><td style='text-align:left'>%s</td></tr>"
                       % (e(label), e(_shown(key, first[key]))))
    for b in blocks[1:]:
        changed = _changes(first, b.info)
        out.append("<tr><th>resumed</th><td style='text-align:left'>after decision %s, %s%s"
                   "</td></tr>" % (b.resumed_after, e(b.started),
                                   "; changed: " + e("; ".join(changed)) if changed else ""))
    out.append("</table>")
    return out


_CAPTIONS = {
    "trajectories": "Trajectories over the field (heat map: the reading facing the source), "
                    "source (star), capture zone (dashed) and 0.1 m disc, start markers.",
    "xy": "x(t) and y(t) of each run; dashed: the peak's coordinates.",
    "bars": "Per run: arrival in the capture zone, first crossing of the 0.1 m disc "
            "(n.r.: never), retention after arrival.",
    "actions": "Share of decisions choosing action 0 per 10 degree heading-error bin; line: "
               "decisions per bin.",
}


def page(studies, images, title="minitaxis report"):
    """The HTML page showing every figure with the summary tables."""
    e = html.escape
    body = "\n".join(_study_html(s, images[s.name]) for s in studies)
    return ("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>%s</title>\n"
            "<style>body{font-family:sans-serif;max-width:60em;margin:auto}"
            "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;"
            "padding:.2em .5em;text-align:right}img{max-width:100%%}</style></head>\n"
            "<body><h1>%s</h1>\n%s\n</body></html>\n" % (e(title), e(title), body))


def write_report(studies, out_dir, title="minitaxis report"):
    """Write every figure and ``index.html`` into ``out_dir``; returns the paths written.

    ``out_dir`` is held while it is written (:class:`minitaxis.outputs.Directory`: a second
    report into it is refused); each file is written whole (a temporary file renamed), never
    through a link; file names made from scenario names (which come from a file) are made
    safe and distinct (:func:`minitaxis.outputs.unique_names`), so no name leads out of
    ``out_dir``.
    """
    import io

    from minitaxis import outputs
    from minitaxis.errors import BadParameter

    matplotlib_classes()  # fail before writing anything when matplotlib is missing
    try:
        out = outputs.Directory("--out", out_dir).open()
    except BadParameter as e:
        raise ReportError(str(e))
    safe = outputs.unique_names([study.name for study in studies])
    written = []
    images = {}
    try:
        for study in studies:
            images[study.name] = {}
            for kind in figures_of(study):
                fig = MAKERS[kind](study)
                name = "%s-%s.png" % (safe[study.name], kind)
                png = io.BytesIO()
                fig.savefig(png, format="png")
                try:
                    written.append(out.write(name, png.getvalue()))
                except (OSError, BadParameter) as e:
                    raise ReportError("cannot write %r: %s" % (out.path_of(name),
                                                               getattr(e, "strerror", None) or e))
                images[study.name][kind] = name
        try:
            written.append(out.write("index.html", page(studies, images, title)))
        except (OSError, BadParameter) as e:
            raise ReportError("cannot write %r: %s" % (out.path_of("index.html"),
                                                       getattr(e, "strerror", None) or e))
    finally:
        out.close()
    return written
