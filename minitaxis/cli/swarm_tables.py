"""What ``sim --robots`` and ``compare --robots`` print and write: swarm runs as tables and JSON.

``sim --robots N`` prints, per room, one row per run (start slot, seed, when the
first and the k-th robot arrived, how many robots ended at the target and at a
decoy, contacts, messages, bytes), then the summary with Wilson intervals
(:func:`sim.swarm_stats.summarize`); ``--format json`` the same as
``{"runs": [...], "summary": {room: {...}}}``; ``--out DIR`` every robot's
trace, ``summary.json`` (which ``minitaxis report`` reads: every robot's path
on one map per run) and ``summary.txt``. ``compare --robots N`` prints one
row per controller and room (:func:`sim.swarm_stats.format_table`).
"""

import os
import sys

from minitaxis.cli.options import dumps
from minitaxis.errors import BadParameter, BadReading, UsageError

_ROBOT_KEYS = ("robot", "arrival_s", "crossing_s", "closest_m", "retention", "decoy_arrival_s",
               "ended_at", "start_x", "start_y", "start_heading_deg", "final", "decisions",
               "bumps", "contacts", "trace")
_RUN_KEYS = ("scenario", "start_index", "seed", "controller", "share", "n_robots",
             "first_arrival_s", "k", "k_arrival_s", "at_target_end", "at_decoy_end", "messages",
             "bytes", "comm", "team", "engine")
_DIGITS = {"arrival_s": 3, "crossing_s": 3, "closest_m": 4, "retention": 4,
           "decoy_arrival_s": 3, "first_arrival_s": 3, "k_arrival_s": 3}


def _r(key, value):
    if value is None:
        return None
    if key in _DIGITS:
        return round(value, _DIGITS[key])
    if key == "final":
        return [round(v, 4) for v in value]
    return value


def rounded_run(row):
    """A run's row for JSON: rounded as ``minitaxis sim``'s, each robot's keys of
    :data:`_ROBOT_KEYS`."""
    out = dict((k, _r(k, row[k])) for k in _RUN_KEYS)
    out["robots"] = [dict((k, _r(k, r.get(k))) for k in _ROBOT_KEYS) for r in row["robots"]]
    return out


def _rounded_summary(s):
    out = {}
    for k, v in s.items():
        if isinstance(v, float):
            out[k] = round(v, 4)
        elif isinstance(v, list):
            out[k] = [None if x is None else round(x, 4) for x in v]
        else:
            out[k] = v
    return out


def run_jobs(jobs, progress=None, engine="scalar"):
    """The swarm runs of ``jobs`` (``engine`` batch: :func:`sim.batch_swarm.run_mixed`); a
    room that cannot hold the robots is a UsageError."""
    from sim.swarm import run_swarm_jobs

    try:
        if engine == "batch":
            from sim.batch_swarm import run_mixed

            return run_mixed(jobs, progress)
        return run_swarm_jobs(jobs, progress)
    except BadParameter as e:
        raise UsageError(str(e))


def _g(v):
    return ("%.2f" % v).rstrip("0").rstrip(".")


def _time(v):
    return "-" if v is None else "%.1f" % v


def sim_table(doc, scenarios, used):
    """The text of ``sim --robots``: per room the runs, then the summary."""
    from sim.intervals import format_count

    lines = []
    for name, scen in scenarios.items():
        runs = [r for r in doc["runs"] if r["scenario"] == name]
        s = doc["summary"][name]
        header = ("start", "seed", "first arrival s", "k-th arrival s", "at target", "at decoy",
                  "contacts", "messages", "kB")
        rows = [(str(r["start_index"] + 1), str(r["seed"]), _time(r["first_arrival_s"]),
                 _time(r["k_arrival_s"]), "%d/%d" % (r["at_target_end"], r["n_robots"]),
                 "%d/%d" % (r["at_decoy_end"], r["n_robots"]),
                 str(sum(x["contacts"] for x in r["robots"])), str(r["messages"]),
                 "%.1f" % (r["bytes"] / 1000.0)) for r in runs]
        widths = [max(len(c) for c in col) for col in zip(header, *rows)]
        fmt = "  ".join(["%%-%ds" % widths[0]] + ["%%%ds" % w for w in widths[1:]])
        peak = scen.peak
        lines.append("%s: %s; peak (%s, %s); %d robots (k = %d), %s, share %s"
                     % (name, scen.description, _g(peak[0]), _g(peak[1]), used["robots"],
                        s["k"], used["controller"], used["share"]))
        lines.append((fmt % header).rstrip())
        lines.extend(fmt % row for row in rows)
        lines.append("summary: first robot reached %s; k = %d reached %s; robots reached %s; "
                     "ended at the target %s, at a decoy %s"
                     % (format_count(s["first_reached"], s["runs"]), s["k"],
                        format_count(s["k_reached"], s["runs"]),
                        format_count(s["reached"], s["robot_runs"]),
                        format_count(s["at_target_end"], s["robot_runs"]),
                        format_count(s["at_decoy_end"], s["robot_runs"])))
        lines.append("summary: first arrival median %s s, k-th %s s (n.r.: more than half the "
                     "runs never); %.0f messages and %.1f kB per robot-hour; %.1f contacts per "
                     "robot-hour"
                     % (_median(s["first_arrival_median_s"]), _median(s["k_arrival_median_s"]),
                        s["messages_per_robot_hour"], s["bytes_per_robot_hour"] / 1000.0,
                        s["contacts_per_robot_hour"]))
        lines.append("")
    return "\n".join(lines)


def _median(v):
    return "n.r." if v is None else "%.1f" % v


def document(rows, scenarios, used):
    """``{"runs": [...], "summary": {room: {...}}}`` of ``sim --robots``."""
    from sim.swarm_stats import summarize

    summary = {}
    for name in scenarios:
        mine = [r for r in rows if r["scenario"] == name]
        summary[name] = _rounded_summary(summarize(mine, used["duration_s"], used["seed"], name))
    return {"runs": [rounded_run(r) for r in rows], "summary": summary}


def sim_output(args, jobs, scenarios, used, progress, out=None):
    """Run ``sim --robots``, print, write into ``out`` (the held ``--out`` directory, or
    None); the exit status."""
    try:
        rows = run_jobs(jobs, progress, used.get("engine", "scalar"))
    except (OSError, BadReading) as e:  # a trace the disk refused; a run that failed
        print("minitaxis sim: error: %s" % e, file=sys.stderr)
        return 1
    doc = document(rows, scenarios, used)
    text = sim_table(doc, scenarios, used)
    sys.stdout.write(dumps(doc) + "\n" if args.format == "json" else text)
    if out is not None:
        full = dict(doc, scenarios=dict((n, s.describe()) for n, s in scenarios.items()),
                    settings=used)
        try:
            out.write("summary.json", dumps(full) + "\n")
            out.write("summary.txt", text)
        except (OSError, BadParameter) as e:
            print("minitaxis sim: error: cannot write the summary: %s" % e, file=sys.stderr)
            return 1
    return 0


def _team(used):
    from minitaxis.cli.swarm_options import Team

    return Team(used["robots"], used["share"], used["team"], used["network"])


def compare_summaries(rows, controllers, scenarios, used):
    """``{room: {controller: summary}}`` of ``compare --robots``."""
    from sim.swarm_stats import summarize

    out = {}
    for name in scenarios:
        out[name] = {}
        for c in controllers:
            mine = [r for r in rows if r["scenario"] == name and r["controller"] == c]
            out[name][c] = summarize(mine, used["duration_s"], used["seed"],
                                     "%s/%s" % (name, c), used["bootstrap"])
    return out


def compare_table(summary, scenarios, used):
    """The text of ``compare --robots``: a table per room, a row per controller."""
    from sim.swarm_stats import format_table

    parts = []
    for name, per in summary.items():
        scen = scenarios[name]
        first = next(iter(per.values()))
        title = ("%s: %s (%d runs per controller: %d starts x %d seeds; %d robots, k = %d, "
                 "share %s)" % (name, scen.description, first["runs"], len(scen.starts),
                                used["seeds"], used["robots"], first["k"], used["share"]))
        parts.append(format_table(title, list(per.items())))
    parts.append("first/k reached: runs in which the first / k = ceil(N/2) robots entered the "
                 "target's 1 m zone; arrival medians over all runs (n.r.: more than half never); "
                 "at target/decoy: robots whose run ended in that zone; Wilson 95 % intervals.\n")
    return "\n".join(parts)


def check_compare_fit(runs, scenarios, used):
    """UsageError unless every run of ``compare --robots`` places its robots: before its
    ``--out`` directory is made."""
    from minitaxis.cli.swarm_options import check_fit, swarm_jobs

    check_fit(swarm_jobs(runs, _team(used), None), scenarios)


def compare_output(args, runs, scenarios, controllers, used, progress, out=None):
    """Run ``compare --robots``, print, write into ``out`` (the held ``--out`` directory, or
    None); the exit status."""
    from minitaxis import outputs
    from minitaxis.cli.swarm_options import check_fit, swarm_jobs
    from sim import compare

    trace_dir = None
    if out is not None:
        trace_dir = lambda job: os.path.join(out.path, compare.trace_dir_name(job.controller))  # noqa: E731
    sjobs = swarm_jobs(runs, _team(used), trace_dir)
    check_fit(sjobs, scenarios)
    if out is not None:
        try:
            out.check([p for sjob in sjobs for p in sjob.trace_paths()])
        except BadParameter as e:
            raise UsageError(str(e))
    try:
        rows = run_jobs(sjobs, progress, used.get("engine", "scalar"))
    except (OSError, BadReading) as e:
        print("minitaxis compare: error: %s" % e, file=sys.stderr)
        return 1
    summary = compare_summaries(rows, controllers, scenarios, used)
    text = compare_table(summary, scenarios, used)
    doc = {"settings": used, "runs": [rounded_run(r) for r in rows],
           "summary": dict((n, dict((c, _rounded_summary(s)) for c, s in per.items()))
                           for n, per in summary.items())}
    sys.stdout.write(dumps(doc) + "\n" if args.format == "json" else text)
    if out is None:
        return 0
    try:
        described = dict((n, s.describe()) for n, s in scenarios.items())
        for c in controllers:
            mine = [r for r in rows if r["controller"] == c]
            part = document(mine, scenarios, used)
            part["scenarios"] = described
            part["settings"] = dict(used, controller=c)
            outputs.write_document("--out file", os.path.join(
                out.path, compare.trace_dir_name(c), "summary.json"), dumps(part) + "\n",
                protect=False)
        out.write("compare.txt", text)
        out.write("compare.json", dumps(doc) + "\n")
    except (OSError, BadParameter) as e:
        print("minitaxis compare: error: cannot write the summaries: %s" % e, file=sys.stderr)
        return 1
    return 0
