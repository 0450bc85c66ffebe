#!/usr/bin/env python3
"""The held-out study: every controller, tuned presets, in rooms no controller was tuned in.

Usage::

    python tools/heldout.py                   # 200 runs per cell (--seeds 40), every room
    python tools/heldout.py --seeds 4         # a quick look (20 runs per cell)
    python tools/heldout.py --seeds 1 --duration 20   # a smoke test of the tool
    python tools/heldout.py --defaults        # also the code defaults: is a preset dominated?

The suite is the rooms under ``sim/data/rooms/heldout/`` (additive noise at two
levels, TSL2591 counts, a dimmer and a brighter decoy, random starts up to 8 m,
the source in a corner, an ambient offset, the recorded spread of a measured
profile). It is one ``minitaxis compare`` command (printed above the tables),
with the shipped presets and the evaluation seeds 0 on; the tuning
(``tools/tune_all.py``) never saw these rooms, their seeds or their starts
(tuning seeds start at 100000, and tuning starts are drawn on a stream of their
own: :mod:`sim.tune.starts`).

Per room and controller: reached n/N with its Wilson 95 % interval, the arrival
median over all runs with its bootstrap interval (``n.r.`` when more than half
never arrived), the median retention of the runs that arrived, and the runs
that ended in a decoy's zone. ``--defaults`` runs the same command with
``--presets none`` too and says, per controller and room, whether the preset is
**dominated** by the code defaults: the defaults reach at least as often, hold
the zone about as well (their retention median is not below the preset's
interval) and arrive sooner beyond both intervals (the defaults' interval ends
before the preset's begins). ``--json FILE`` writes every summary.
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis import outputs  # noqa: E402
from minitaxis.cli.options import one_line  # noqa: E402
from minitaxis.controllers import NAMES  # noqa: E402
from minitaxis.errors import BadParameter, UsageError  # noqa: E402
from sim.intervals import format_count, wilson_interval  # noqa: E402
from sim.tune.dominance import dominated  # noqa: E402
from sim.tune.heldout import heldout_rooms  # noqa: E402

SEEDS = 40  # 5 start slots x 40 seeds: 200 runs per cell


def rooms():
    """The held-out room files, sorted (:func:`sim.tune.heldout.heldout_rooms`)."""
    return heldout_rooms()


def compare_argv(paths, seeds, engine, presets=None, duration=None):
    """The one ``minitaxis compare`` command of the suite (``duration`` None: the runs' own
    length, 800 s)."""
    argv = ["compare", "--seeds", str(seeds), "--engine", engine]
    if duration is not None:
        argv += ["--duration", repr(duration)]
    if presets is not None:
        argv += ["--presets", presets]
    for p in paths:
        argv += ["--room", p]
    return argv


def shown_command(argv):
    out = []
    for a in argv:
        out.append(os.path.relpath(a, str(ROOT)) if os.path.isabs(a) else a)
    return "minitaxis " + " ".join(out)


def command_args(argv, bootstrap):
    """The parsed options of the ``compare`` command ``argv``."""
    from minitaxis.cli import build_parser

    return build_parser().parse_args(argv + ["--bootstrap", str(bootstrap)])


def check_compare(argv, bootstrap):
    """UsageError unless ``compare`` takes ``argv`` (its presets, bootstrap, seeds): checked
    before any run, as ``compare`` checks them."""
    from minitaxis.cli.compare_cmd import build

    build(command_args(argv, bootstrap))


def _check_summary(where, summary):
    """BadParameter unless ``summary`` holds every held-out room and every controller that
    runs alone, each cell the counts and medians the tables read."""
    from minitaxis.controllers import ALONE
    from minitaxis.errors import BadParameter
    from minitaxis.setting import as_integer, as_number
    from sim.rooms import load

    def number_or_none(v):
        return v is None or as_number(v) is not None

    for name in (load(p).name for p in rooms()):
        for c in ALONE:
            cell = summary.get(name, {}).get(c) if isinstance(summary.get(name), dict) else None
            ok = isinstance(cell, dict)
            if ok:
                k, n, ci = as_integer(cell.get("reached")), as_integer(cell.get("runs")), \
                    cell.get("arrival_ci_s")
                ok = (k is not None and n is not None and 0 <= k <= n
                      and number_or_none(cell.get("arrival_median_s"))
                      and number_or_none(cell.get("retention_median"))
                      and isinstance(ci, list) and len(ci) == 2
                      and all(number_or_none(v) for v in ci))
            if not ok:
                raise BadParameter("%s: summary[%r][%r] is %s: expected the counts and medians "
                                   "of an earlier --json" % (where, name, c, "missing" if cell
                                                             is None else "malformed"))


def load_defaults(path, expected_command, seeds):
    """The code defaults' ``(summary, seconds)`` from an earlier ``--json`` of ``heldout.py
    --presets none``; BadParameter (one line) unless it is one, of ``expected_command``."""
    from minitaxis import files
    from minitaxis.errors import BadParameter

    doc = files.load_json(path, "--defaults-from", expected="the --json of an earlier "
                          "'heldout.py --presets none --seeds %d'" % seeds)
    where = "--defaults-from %s" % files.shown(path, 200)
    if not isinstance(doc, dict) or not isinstance(doc.get("summary"), dict) \
            or not isinstance(doc.get("seconds"), (int, float)) \
            or isinstance(doc.get("seconds"), bool):
        raise BadParameter("%s has no summary and seconds: expected the --json of an earlier "
                           "'heldout.py --presets none --seeds %d'" % (where, seeds))
    if doc.get("command") != expected_command:
        theirs = str(doc.get("command")).split(" ")
        mine = expected_command.split(" ")
        i = next((i for i, (a, b) in enumerate(zip(theirs, mine)) if a != b),
                 min(len(theirs), len(mine)))
        raise BadParameter("%s ran another command: %s where this one has %s; expected the "
                           "--json of 'heldout.py --presets none' with the same --seeds and "
                           "--engine" % (where, files.shown(" ".join(theirs[max(0, i - 1):i + 1])),
                                         files.shown(" ".join(mine[max(0, i - 1):i + 1]))))
    _check_summary(where, doc["summary"])
    return doc["summary"], doc["seconds"]


def run(argv, bootstrap):
    """``(summary, scenarios)`` of one ``compare`` command, run here (no subprocess)."""
    from minitaxis.cli.compare_cmd import build
    from sim import compare
    from sim.engine import get_engine

    args = command_args(argv, bootstrap)
    runs, scenarios, controllers, used = build(args)
    engine = None if args.engine == "scalar" else get_engine(args.engine)
    results = compare.run_comparison(runs, scenarios, engine=engine)
    return (compare.summaries(results, controllers, list(scenarios), used["seed"],
                              used["bootstrap"]), scenarios)


def _arrival(s):
    if s["arrival_median_s"] is None:
        return "n.r."
    lo, hi = s["arrival_ci_s"]
    return "%.0f [%s-%s]" % (s["arrival_median_s"], "%.0f" % lo if lo is not None else "?",
                             "%.0f" % hi if hi is not None else "n.r.")


def _retention(s):
    return "-" if s["retention_median"] is None else "%.0f %%" % (100 * s["retention_median"])


def room_table(name, room, summary):
    """The markdown table of one room."""
    lines = ["**%s** (`%s`): %s" % (name, os.path.relpath(room.source, str(ROOT))
                                   if room.source else name, room.description), "",
             "| controller | reached [95 % CI] | arrival median s [95 % CI] | retention median |"
             " ended at a decoy |", "|---|---|---|---|---|"]
    for c in [c for c in NAMES if c in summary]:
        s = summary[c]
        lines.append("| %s | %s | %s | %s | %s |" % (
            c, format_count(s["reached"], s["runs"]), _arrival(s), _retention(s),
            "%d/%d" % (s["ended_at_decoy"], s["runs"]) if room.decoys else "-"))
    return "\n".join(lines) + "\n"


def reach_matrix(summary, names):
    """Reach of every controller (rows) in every room (columns): ``n`` of 200 and arrival."""
    lines = ["| controller | %s |" % " | ".join(n.replace("heldout-", "") for n in names),
             "|---|%s" % ("---|" * len(names))]
    for c in [c for c in NAMES if c in summary[names[0]]]:
        cells = []
        for n in names:
            s = summary[n][c]
            arrival = "n.r." if s["arrival_median_s"] is None else "%.0f s" % s["arrival_median_s"]
            cells.append("%d, %s" % (s["reached"], arrival))
        lines.append("| %s | %s |" % (c, " | ".join(cells)))
    return "\n".join(lines) + "\n"


def pooled_table(summary, names, scens):
    """Per controller, over every room: reached with its Wilson interval, the rooms where the
    reach's interval lies above 90 %, the range of the arrival medians, decoy endings."""
    lines = ["| controller | reached, all rooms [95 % CI] | rooms reached in >= 90 % "
             "(Wilson low end) | arrival medians, s | ended at a decoy (decoy rooms) |",
             "|---|---|---|---|---|"]
    decoy_rooms = [n for n in names if scens[n].decoys]
    for c in [c for c in NAMES if c in summary[names[0]]]:
        cells = [summary[n][c] for n in names]
        k, n = sum(s["reached"] for s in cells), sum(s["runs"] for s in cells)
        good = sum(1 for s in cells if wilson_interval(s["reached"], s["runs"])[0] >= 0.9)
        arrivals = [s["arrival_median_s"] for s in cells if s["arrival_median_s"] is not None]
        span = ("%.0f-%.0f (%d rooms)" % (min(arrivals), max(arrivals), len(arrivals))
                if arrivals else "n.r.")
        dk = sum(summary[r][c]["ended_at_decoy"] for r in decoy_rooms)
        dn = sum(summary[r][c]["runs"] for r in decoy_rooms)
        lines.append("| %s | %s | %d of %d | %s | %s |" % (
            c, format_count(k, n), good, len(names), span,
            format_count(dk, dn) if dn else "-"))
    return "\n".join(lines) + "\n"


def dominance_table(tuned, defaults, names):
    lines = ["| controller | rooms where the code defaults dominate the preset |", "|---|---|"]
    verdicts = {}
    for c in [c for c in NAMES if c in tuned[names[0]]]:
        where = [n for n in names if dominated(tuned[n][c], defaults[n][c])]
        verdicts[c] = where
        lines.append("| %s | %s |" % (c, ", ".join(n.replace("heldout-", "") for n in where)
                                      or "none"))
    return "\n".join(lines) + "\n", verdicts


def main(argv=None):
    from sim.compare import DEFAULT_BOOTSTRAP

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=SEEDS,
                        help="runs per start slot (%d: 200 per cell)" % SEEDS)
    parser.add_argument("--engine", choices=("scalar", "batch"), default="batch",
                        help="the engine (batch, the default: numpy)")
    parser.add_argument("--presets", help="presets file (default the shipped one)")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="seconds per run (default 800, the suite's: a shorter run is a "
                             "smoke test, not the study)")
    parser.add_argument("--defaults", action="store_true",
                        help="also run the code defaults (--presets none) and check that no "
                             "preset is dominated by them")
    parser.add_argument("--defaults-from", metavar="FILE.json",
                        help="with --defaults: read the code defaults' summaries from the --json "
                             "of an earlier 'heldout.py --presets none' (same --seeds) instead "
                             "of running them")
    parser.add_argument("--bootstrap", type=int, default=DEFAULT_BOOTSTRAP,
                        help="bootstrap resamples per median's interval (%d)" % DEFAULT_BOOTSTRAP)
    parser.add_argument("--json", metavar="FILE", help="also write every summary as JSON")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error("--seeds %d: expected at least 1" % args.seeds)
    if args.defaults_from and not args.defaults:
        parser.error("--defaults-from needs --defaults")
    paths = rooms()
    argv_tuned = compare_argv(paths, args.seeds, args.engine, args.presets, args.duration)
    argv_none = compare_argv(paths, args.seeds, args.engine, "none", args.duration)
    earlier = None
    try:  # every input and output checked before the first run: a bad one costs nothing
        check_compare(argv_tuned, args.bootstrap)
        if args.json:
            real = outputs.check_document("--json", args.json)
            from sim import presets as presets_mod

            inputs = [("a held-out room", p) for p in paths] + [
                ("--presets", args.presets or presets_mod.PRESETS_PATH)] + (
                [("--defaults-from", args.defaults_from)] if args.defaults_from else [])
            for option, p in inputs:  # the suite's own files: never written over
                if p != "none" and os.path.exists(p) and os.path.exists(real) \
                        and os.path.samefile(real, p) or os.path.realpath(p) == real:
                    raise UsageError("--json %r is %s file of this suite: expected a file of "
                                     "its own" % (args.json, option if option.startswith("a ")
                                                  else "the " + option))
        if args.defaults_from:
            earlier = load_defaults(args.defaults_from, shown_command(argv_none), args.seeds)
    except (UsageError, BadParameter) as e:
        print("heldout.py: error: %s" % one_line(e), file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    tuned, scens = run(argv_tuned, args.bootstrap)
    took = time.perf_counter() - t0
    names = list(scens)
    runs = sum(s["runs"] for per in tuned.values() for s in per.values())
    print("Held-out suite: `%s` (%d runs, %.0f s here)\n" % (shown_command(argv_tuned), runs,
                                                             took))
    print("Over all rooms:\n")
    print(pooled_table(tuned, names, scens))
    print("Reached (of %d) and arrival median per room:\n" % (5 * args.seeds))
    print(reach_matrix(tuned, names))
    for n in names:
        print(room_table(n, scens[n], tuned[n]))
    doc = {"command": shown_command(argv_tuned), "seconds": took, "runs": runs,
           "summary": tuned}
    if args.defaults:
        t1 = time.perf_counter()
        if earlier is not None:
            defaults, took_none = earlier
        else:
            defaults, _ = run(argv_none, args.bootstrap)
            took_none = time.perf_counter() - t1
        print("Code defaults: `%s` (%.0f s)\n" % (shown_command(argv_none), took_none))
        print(reach_matrix(defaults, names))
        text, verdicts = dominance_table(tuned, defaults, names)
        print("Dominated presets (the defaults reach at least as often, hold the zone about "
              "as well and arrive sooner beyond both intervals):\n")
        print(text)
        doc.update({"defaults_command": shown_command(argv_none), "defaults": defaults,
                    "dominated": verdicts})
    if args.json:  # whole or not at all, never over a run's file (minitaxis.outputs)
        try:
            outputs.write_document("--json", args.json, json.dumps(doc, indent=1,
                                                                   sort_keys=True))
        except (OSError, ValueError) as e:
            print("heldout.py: error: %s" % one_line(e), file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
