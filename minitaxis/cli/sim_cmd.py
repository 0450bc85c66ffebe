"""``minitaxis sim``: the thesis's simulation study (or any part of it), deterministic.

By default: ``gaussian-orientation``, ``gaussian-position`` and ``light-profile``
from the five starts of the thesis, and ``angled-lamp`` from its own five
starts inside the arena, 800 s each, one seeded run per start. Run ``k``
(0-based) from start ``i`` gets the seed ``--seed + i * --seeds + k``: the same
seeds in every scenario, so scenarios are compared on the same random streams.
"""

import argparse
import os
import sys
import textwrap

from minitaxis import outputs
from minitaxis.cli.options import (MAX_RUNS, add_room_option, add_setting_options,
                                   choice_option, dumps, gather_settings, plan_study)
from minitaxis.errors import BadParameter, BadReading, UsageError
from minitaxis.limits import MAX_DECISIONS
from minitaxis.loop import MIN_INTERVAL_S

_WIDTH = 78  # help text width (the epilog's), kept under RawDescriptionHelpFormatter

FORMATS = ("table", "json")
ENGINE_NAMES = ("scalar", "batch")
_RUN_KEYS = ("scenario", "start", "heading_deg", "seed", "arrival_s", "crossing_s", "closest_m",
             "retention", "decoy_arrival_s", "ended_at", "start_x", "start_y",
             "start_heading_deg", "engine")
_ROUND = {"arrival_s": 3, "crossing_s": 3, "closest_m": 4, "retention": 4,
          "arrival_median_s": 3, "arrival_mean_s": 3, "arrival_sd_s": 3,
          "retention_median": 4, "closest_median_m": 4, "decoy_arrival_s": 3, "reach_ci": 4}

_EPILOG = """\
scenarios:
%(scenarios)s

settings for --param / --config:
  (NAME=default; ranges, units and meanings in docs/settings.md, written from
  the same records)
%(learner)s
%(motion)s
%(loop)s
%(scenario)s

rooms: --room FILE.toml runs a room file of your own (lamps, arena, sensor
model, starts; docs/rooms.md), named by its name (or file name); scenario
settings apply to it as to a scenario (the target lamp's, the sensor's, the
zones'; plus shot_noise and saturation).

output: a table per scenario (one row per run, then reached n/N [Wilson 95 %%
interval], median and mean +- sd of the arrival time over the runs that
arrived, median retention; in a room with decoys also when each run entered
a decoy's zone and where it ended) or, with --format json, one object
{"runs": [...], "summary": {scenario: {...}}}. Runs that never reach the 1 m
zone are "not reached" (null in JSON), never a number, and are left out of
the arrival statistics (counted in "reached" instead). Run keys: the start
(start_x, start_y, start_heading_deg), arrival_s, crossing_s, closest_m,
retention, decoy_arrival_s (first entry into another lamp's zone) and
ended_at ("target", "decoy" or null: the zone the run ended in). Summary
keys: runs, reached, reach_ci (Wilson 95 %%, shares), crossed, ended_at_decoy;
arrival_median_s, arrival_mean_s, arrival_sd_s: over the runs that arrived
only (null when none did; sd null below two); retention_median: over the
runs that arrived; closest_median_m: over all runs. ('minitaxis compare'
ranks runs that never arrived last instead, so its arrival median can be
"n.r.".)

exit status: 0 done, 1 a run failed, 2 a usage error (unknown name, bad value,
unreadable file)."""


# What the command line adds to a scenario's description (sim.scenarios.DESCRIPTIONS).
_NOTES = {
    "light-profile": "your own profile: --param profile=FILE.csv",
    "angled-lamp": "bumps are recorded in the trace",
}


def _names_line(label, names):
    return textwrap.fill(", ".join(names), width=_WIDTH, initial_indent="  %-9s " % label,
                         subsequent_indent=" " * 12, break_on_hyphens=False)


_KEEP = "\xa0=\xa0"  # " = " that textwrap must not break (it breaks at ASCII spaces only)


def _scenario_lines(sc):
    """One entry per scenario: its description, where the sensor reads, the CLI's note."""
    lines = []
    for name in sc.NAMES:
        offset = dict((s.name, s.default) for s in sc.SETTINGS[name])["sensor_offset"]
        where = "read at the centre" if offset == 0 else "read %g m ahead of the centre" % offset
        notes = [_NOTES[name]] if name in _NOTES else []
        text = "; ".join([sc.DESCRIPTIONS[name], where] + notes).replace(" = ", _KEEP)
        lines.append(textwrap.fill(text, width=_WIDTH, initial_indent="  %-20s  " % name,
                                   subsequent_indent=" " * 24, break_on_hyphens=False))
    return "\n".join(lines).replace(_KEEP, " = ")


def _scenario_settings_line(sc):
    """The scenario settings: those every scenario has, then each scenario's own."""
    names = [sc.setting_names(name) for name in sc.NAMES]
    common = [n for n in names[0] if all(n in other for other in names[1:])]
    groups = []  # (own names, scenarios that have exactly these)
    for name, own in zip(sc.NAMES, names):
        own = tuple(n for n in own if n not in common)
        for group in groups:
            if group[0] == own:
                group[1].append(name)
                break
        else:
            groups.append((own, [name]))
    parts = ["%s (%s)" % (", ".join(own), ", ".join(which)) for own, which in groups if own]
    parts.append("%s (all)" % ", ".join(common))
    return _names_line("scenario", ["; ".join(parts) + ". A scenario setting applies to "
                                    "every selected scenario that has it."])


def _settings_line(label, records):
    """``name=default`` for each :class:`~minitaxis.setting.Setting` of ``records``."""
    return _names_line(label, ["%s=%s" % (s.name, s.default if isinstance(s.default, str)
                                          else "%g" % s.default) for s in records])


def register(subparsers):
    """Add the ``sim`` subcommand."""
    from minitaxis import loop, motion, params
    from sim import scenarios as sc

    epilog = _EPILOG % {"scenarios": _scenario_lines(sc),
                        "learner": _settings_line("learner", params.SETTINGS),
                        "motion": _settings_line("motion", motion.SETTINGS),
                        "loop": _settings_line("loop", loop.SETTINGS),
                        "scenario": _scenario_settings_line(sc)}
    parser = subparsers.add_parser(
        "sim", help="simulate the thesis's study (deterministic for a --seed)",
        description=textwrap.fill(
            "Simulate the four-state Q-learner in the thesis's scenarios and print arrival "
            "time, first goal crossing, closest approach and retention per run.", _WIDTH),
        epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", action="append", metavar="NAME", default=[],
                        help="a scenario to run (repeatable; default: all four, in the order "
                             "listed below, unless --room is given)")
    add_room_option(parser)
    parser.add_argument("--seeds", metavar="N", default="1",
                        help="seeded runs per start (default 1; at most %d runs in all, "
                             "scenarios x starts x seeds)" % MAX_RUNS)
    parser.add_argument("--duration", metavar="S", default="800",
                        help="length of each run in simulated seconds (default 800, as the "
                             "thesis; at most %d decisions a run, and interval >= %g s)"
                             % (MAX_DECISIONS, MIN_INTERVAL_S))
    parser.add_argument("--seed", metavar="S", default="0",
                        help="master seed, an integer (default 0); the same seed prints the "
                             "same output, byte for byte")
    add_setting_options(parser)
    parser.add_argument("--out", metavar="DIR",
                        help="also write one trace CSV per run (t,x,y,heading,reading,phase,"
                             "state,action,reward,hazard), summary.txt (the table) and "
                             "summary.json (the JSON output, each run's trace file, and per "
                             "scenario the peak, zone radii, arena, starts, field description "
                             "and the action-0 share by heading-error bin)")
    parser.add_argument("--format", metavar="FORMAT", default="table",
                        help="table (default) or json")
    parser.add_argument("--engine", metavar="NAME", default="scalar",
                        help="scalar (default: the pure-Python engine running the core's "
                             "loop) or batch (numpy, many runs at once, when installed)")
    parser.add_argument("--controller", metavar="NAME",
                        help="the controller to run, any name 'minitaxis compare' knows "
                             "(default: the learner), at its code defaults under --config and "
                             "--param (its own settings as NAME.SETTING)")
    from minitaxis.cli import swarm_options

    swarm_options.add_options(parser)

    parser.set_defaults(func=handle)
    return parser



def plan(args):
    """Validate the options and build ``(jobs, scenarios, settings)``; UsageError on bad input.
    With ``--robots`` the jobs are :class:`sim.swarm.SwarmJob` s."""
    import dataclasses

    from minitaxis import controllers as registry
    from minitaxis.cli import swarm_options
    from minitaxis.errors import BadParameter
    from minitaxis.motion import Motion
    from minitaxis.params import Params
    from sim import compare

    choice_option("--format", args.format, FORMATS)
    choice_option("--engine", args.engine, ENGINE_NAMES)
    team, settings = swarm_options.plan(args, gather_settings(args))
    name = args.controller or registry.DEFAULT
    try:
        entry = registry.get(name)
    except BadParameter as e:
        raise UsageError(str(e))
    swarm_options.check_controller(name, team)
    names, seeds, seed, duration, groups, interval, built, owns, own = _plan_study(
        args, settings, entry)
    learner, motion = groups["learner"], groups["motion"]
    try:
        flat = dict(own.get(name, {}))
        if entry.plain:
            flat.update(learner)
        if entry.uses_motion:
            flat.update(motion)
        if not entry.own_interval:
            flat.update(groups["loop"])
        full = entry.full_settings(flat)  # every name applies, every value is valid
        params = Params(**learner) if entry.plain else None
        motion_used = Motion(**motion).to_dict()
        given = groups["loop"].get("interval")
        jobs = compare.plan([name], built, seeds, seed, duration,
                            None if given is None else float(given), learner, motion, owns, own)
    except BadParameter as e:
        raise UsageError(str(e))
    if args.out:
        jobs = [dataclasses.replace(job, trace_path=os.path.join(args.out, compare.trace_name(job)),
                                    action_bins=True) for job in jobs]
    used = {"seed": seed, "seeds": seeds, "duration_s": duration, "interval_s": float(interval),
            "learner": None if params is None else params.to_dict(), "motion": motion_used,
            "engine": args.engine}
    if params is None:
        del used["learner"]
    if args.controller:
        used["interval_s"] = jobs[0].interval_s
        used["controller"] = name
        used["controller_settings"] = full
    if team.several:
        jobs = swarm_options.swarm_jobs(jobs, team, (lambda job: args.out) if args.out else None)
        swarm_options.check_fit(jobs, built)
        if args.engine == "batch":
            from sim import batch_swarm

            try:
                batch_swarm.check_job(jobs[0])
            except BadParameter as e:
                raise UsageError(str(e))
        used.update(team.describe())
        used["controller"] = name
    return jobs, built, used


def _plan_study(args, settings, entry):
    """:func:`plan_study` over the settings sim uses (the controller's: for the learner its
    own, the motion's, the interval; the chosen scenarios'), and that controller's own
    ``NAME.SETTING`` s; the others (other controllers', other scenarios') are named in one
    line."""
    from minitaxis.cli import settings_use

    plain, own = settings_use.sort(settings)
    flat = dict((k, v) for group in plain.values() for k, v in group.items())
    if entry.plain:  # learner.NAME: the learner's own, spelled out
        flat.update(own.get(entry.name, {}))
    unused = []
    study = plan_study(args, flat, unused)
    unused += settings_use.controller_clauses("sim, which runs the %s" % entry.name, plain, own,
                                              entry=entry)
    settings_use.note("sim", unused)
    return study + (dict((c, v) for c, v in own.items() if c == entry.name),)


def _round(v, digits):
    if isinstance(v, list):
        return [None if x is None else round(x, digits) for x in v]
    return None if v is None else round(v, digits)


def _rounded(d):
    out = {}
    for k, v in d.items():
        out[k] = _round(v, _ROUND[k]) if k in _ROUND else v
    return out


def report(results, scenarios):
    """The JSON document: ``{"runs": [...], "summary": {scenario: {...}}}``."""
    from sim.metrics import summarize

    runs = [_rounded(dict((k, r.get(k)) for k in _RUN_KEYS)) for r in results]
    summary = {}
    for name in scenarios:
        summary[name] = _rounded(summarize([r for r in results if r["scenario"] == name]))
    return {"runs": runs, "summary": summary}


def _pooled_bins(results):
    """Action-0 counts by heading-error bin, summed over ``results`` (None if not counted)."""
    bins = [r["action_bins"] for r in results if r.get("action_bins")]
    if not bins:
        return None
    n = [sum(col) for col in zip(*(b["n"] for b in bins))]
    a0 = [sum(col) for col in zip(*(b["action0"] for b in bins))]
    return {"width_deg": bins[0]["width_deg"], "n": n, "action0": a0,
            "share": [a / k if k else None for a, k in zip(a0, n)]}


def _num(v, fmt):
    return "not reached" if v is None else fmt % v


def _g(v):
    return ("%.2f" % v).rstrip("0").rstrip(".")


def table(doc, scenarios):
    """The text table: per scenario, aligned rows then the summary line (a room with decoys
    adds when each run entered a decoy's zone and where it ended)."""
    from sim.intervals import format_count
    from sim.metrics import legend

    lines = []
    for name, scen in scenarios.items():
        decoys = bool(getattr(scen, "decoys", ()))
        header = ("start", "heading", "seed", "arrival s", "crossing s", "closest m",
                  "retention %") + (("decoy s", "ended at") if decoys else ())
        runs = [r for r in doc["runs"] if r["scenario"] == name]
        rows = [("(%s, %s)" % (_g(r["start"][0]), _g(r["start"][1])), _g(r["heading_deg"]),
                 str(r["seed"]), _num(r["arrival_s"], "%.1f"), _num(r["crossing_s"], "%.1f"),
                 "%.3f" % r["closest_m"],
                 "-" if r["retention"] is None else "%.1f" % (100.0 * r["retention"]))
                + ((_num(r.get("decoy_arrival_s"), "%.1f").replace("not reached", "-"),
                    r.get("ended_at") or "-") if decoys else ())
                for r in runs]
        widths = [max(len(c) for c in col) for col in zip(header, *rows)]
        peak = scen.peak
        lines.append("%s: %s; peak (%s, %s), capture %s m, crossing %s m"
                     % (name, scen.description, _g(peak[0]), _g(peak[1]),
                        _g(scen.capture_radius), _g(scen.crossing_radius)))
        fmt = "  ".join(["%%-%ds" % widths[0]] + ["%%%ds" % w for w in widths[1:]])
        lines.append((fmt % header).rstrip())
        for row in rows:
            lines.append(fmt % row)
        s = doc["summary"][name]
        parts = ["reached %s" % format_count(s["reached"], s["runs"]),
                 "crossed %d/%d" % (s["crossed"], s["runs"])]
        if decoys:
            parts.append("ended at a decoy %s" % format_count(s["ended_at_decoy"], s["runs"]))
        if s["reached"]:
            arrival = "arrival median %.1f s, mean %.1f" % (s["arrival_median_s"],
                                                           s["arrival_mean_s"])
            arrival += " s" if s["arrival_sd_s"] is None else " +- %.1f s" % s["arrival_sd_s"]
            arrival += " over the %d run%s that arrived" % (s["reached"],
                                                           "" if s["reached"] == 1 else "s")
            parts.append(arrival)
            parts.append("median retention %.1f %%" % (100.0 * s["retention_median"]))
        else:
            parts.append("arrival: not reached in any run")
        lines.append("summary: " + "; ".join(parts))
        lines.append("")
    lines.extend(legend(scenarios) + [""])
    return "\n".join(lines)


def _progress():
    def show(done, total, job):
        job = getattr(job, "job", job)  # a swarm job: its robot 1's
        sys.stderr.write("\rsim: %d/%d runs (%s, start %d, seed %d)\x1b[K"
                         % (done, total, job.scenario, job.start_index + 1, job.seed))
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def _warn_profiles(scenarios):
    """One line per light profile that is flat or rises with distance (sim.profile)."""
    from sim.profile import shape_warning

    for name, scen in scenarios.items():
        field = getattr(scen, "field", None)
        for part in getattr(field, "parts", None) or (field,):  # a room's lamps, or one field
            curve = getattr(part, "curve", None)
            if curve is None:
                continue
            warning = shape_warning(curve.distances, curve.readings,
                                    "%s: the profile %s" % (name, curve.source or "given"))
            if warning:
                print("minitaxis sim: warning: %s" % warning, file=sys.stderr)


def handle(args):
    """Run the study; print the table or JSON; exit status."""
    jobs, scenarios, used = plan(args)
    _warn_profiles(scenarios)
    from sim.engine import get_engine

    try:
        engine = get_engine(args.engine)
    except LookupError as e:
        raise UsageError(str(e))
    if not args.out:
        return _study(args, engine, jobs, scenarios, used, None)
    try:  # held for the command's life; every file it will write checked before any run
        out = outputs.Directory("--out", args.out).open()
    except BadParameter as e:
        raise UsageError(str(e))
    try:
        try:
            out.check([p for job in jobs for p in _trace_paths(job)]
                      + [out.path_of("summary.json"), out.path_of("summary.txt")])
        except BadParameter as e:
            raise UsageError(str(e))
        return _study(args, engine, jobs, scenarios, used, out)
    finally:
        out.close()


def _trace_paths(job):
    """The trace files a job writes: its own, or each robot's of a swarm job."""
    paths = getattr(job, "trace_paths", None)
    return paths() if paths is not None else [job.trace_path]


def _study(args, engine, jobs, scenarios, used, out):
    """Run the jobs, print the result, write the summaries into ``out`` (a held
    :class:`minitaxis.outputs.Directory`, or None); the exit status."""
    from sim import compare

    progress = _progress() if sys.stderr.isatty() else None
    if "robots" in used:
        from minitaxis.cli import swarm_tables

        return swarm_tables.sim_output(args, jobs, scenarios, used, progress, out)
    try:
        results = compare.run_comparison(jobs, scenarios, progress=progress,
                                         engine=None if args.engine == "scalar" else engine)
    except (OSError, BadReading, BadParameter) as e:  # a trace the disk refused, or that
        # became a run's; a reading that is not finite (named with its run, as compare says it)
        print("minitaxis sim: error: %s" % e, file=sys.stderr)
        return 1
    doc = report(results, scenarios)
    text = dumps(doc) + "\n" if args.format == "json" else table(doc, scenarios)
    sys.stdout.write(text)
    if out is not None:
        full = dict(doc)
        full["runs"] = [dict(run, trace=os.path.basename(job.trace_path))
                        for run, job in zip(doc["runs"], jobs)]
        full["scenarios"] = dict((name, scen.describe()) for name, scen in scenarios.items())
        for name, described in full["scenarios"].items():
            described["action_bins"] = _pooled_bins([r for r in results if r["scenario"] == name])
        full["settings"] = used
        try:
            out.write("summary.json", dumps(full) + "\n")
            out.write("summary.txt", table(doc, scenarios))
        except (OSError, BadParameter) as e:
            print("minitaxis sim: error: cannot write the summary: %s" % e, file=sys.stderr)
            return 1
    return 0
