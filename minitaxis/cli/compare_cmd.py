"""``minitaxis compare``: the learner, its variants and the baselines on the same seeds.

Every controller runs every chosen scenario from each start ``--seeds`` times
(run ``k`` from start ``i`` gets seed ``--seed + i*--seeds + k``, as in
``minitaxis sim``); per scenario a table gives reached n/N, the arrival median
with a 95 % bootstrap interval, crossed n/N, the retention median with its
interval and the median closest approach. See :mod:`sim.compare`.
"""

import argparse
import os
import sys
import textwrap

from minitaxis.cli.options import (add_room_option, add_setting_options, choice_option, dumps,
                                   gather_settings, int_option, plan_study)
from minitaxis.errors import BadParameter, UsageError

_WIDTH = 78  # help text width (the epilog's), kept under RawDescriptionHelpFormatter

FORMATS = ("table", "json")
ENGINE_NAMES = ("scalar", "batch")
MAX_BOOTSTRAP = 100000
"""The most bootstrap resamples per interval (50 times the default): the resamples are
held in memory, so an unbounded count grows it until the machine gives out."""

_EPILOG = """\
controllers (default: all, in this order):
%(controllers)s

%(scenarios)s

settings for --param / --config: the learner, motion, interval and scenario
  settings of `minitaxis sim` (learner settings apply to every learner row, on
  top of its variant's own), and a controller's own settings as
  CONTROLLER.NAME (default, range); the same file serves sim, twin and run,
  and settings that apply to no chosen controller or scenario are named in
  one line:
%(own)s

presets: each controller starts from its tuned preset (--presets; 'none'
  for the code defaults): code defaults <- variant <- preset <- --config <-
  --param.

statistics: reached n/N with its Wilson 95 %% score interval (reach_ci in
  JSON, as shares; in a room with decoys also the runs that ended at one,
  ended_at_decoy); arrival median over all runs, a run that never arrived
  ranking after every arrival ("n.r." when more than half never arrived);
  retention median over the runs that arrived; 95 %% percentile-bootstrap
  intervals of the medians with --bootstrap resamples from a seeded generator:
  the same command prints the same output, byte for byte. In --format json,
  arrival_median_s and arrival_ci_s are this median and interval (null for
  n.r.), unlike 'minitaxis sim', whose arrival_median_s is over the runs that
  arrived only (as are the summary.json files --out writes per controller).

exit status: 0 done, 1 a run failed, 2 a usage error."""


def _controller_lines():
    """One line per controller of the registry: its summary, and its interval when it has
    one of its own."""
    from minitaxis import controllers

    rows = [(c.name, c.summary + (", %g s interval" % c.interval() if c.own_interval else ""))
            for c in controllers.CONTROLLERS]
    return "\n".join(textwrap.fill(text, width=_WIDTH, initial_indent="  %-22s  " % name,
                                    subsequent_indent=" " * 26, break_on_hyphens=False)
                     for name, text in rows)


def _own_lines():
    """The own settings of every controller whose settings take its name as a prefix, each
    with its default and range (from its :class:`~minitaxis.setting.Setting` records)."""
    from minitaxis import controllers

    lines = []
    for c in controllers.CONTROLLERS:
        if c.plain or not c.settings:
            continue
        text = "; ".join("%s=%g (%s)" % (s.name, s.default, s.shown) for s in c.settings)
        lines.append(textwrap.fill(text, width=_WIDTH, initial_indent="    %s." % c.name,
                                   subsequent_indent=" " * 6, break_on_hyphens=False))
    return "\n".join(lines)


def _scenarios_line():
    from sim.scenarios import NAMES

    return textwrap.fill("scenarios (default: all, in this order): " + ", ".join(NAMES),
                         width=_WIDTH, subsequent_indent="  ", break_on_hyphens=False)


def register(subparsers):
    """Add the ``compare`` subcommand."""
    epilog = _EPILOG % {"controllers": _controller_lines(), "scenarios": _scenarios_line(),
                        "own": _own_lines()}
    parser = subparsers.add_parser(
        "compare", help="compare the learner, its variants and baselines on the same seeds",
        description=textwrap.fill(
            "Run controllers over scenarios and seeds, the same seeds for each, and print per "
            "scenario reached n/N, arrival and retention medians with 95 % bootstrap "
            "intervals, crossings and the closest approach.", _WIDTH),
        epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--controller", action="append", metavar="NAME", default=[],
                        help="a controller (repeatable; default: all)")
    parser.add_argument("--scenario", action="append", metavar="NAME", default=[],
                        help="a scenario (repeatable; default: the four thesis scenarios, "
                             "unless --room is given)")
    add_room_option(parser)
    parser.add_argument("--seeds", metavar="N", default="4",
                        help="seeded runs per start (default 4: 20 runs per scenario)")
    parser.add_argument("--seed", metavar="S", default="0", help="master seed (default 0)")
    parser.add_argument("--duration", metavar="S", default="800",
                        help="length of each run in simulated seconds (default 800)")
    add_setting_options(parser)
    parser.add_argument("--format", metavar="FORMAT", default="table",
                        help="table (default) or json")
    parser.add_argument("--bootstrap", metavar="B", default="2000",
                        help="bootstrap resamples per interval, 1 to %d (default 2000)"
                             % MAX_BOOTSTRAP)
    parser.add_argument("--out", metavar="DIR",
                        help="also write every run's trace and, per controller, DIR/CONTROLLER/"
                             "summary.json in the format of 'minitaxis sim --out', so "
                             "'minitaxis report DIR/CONTROLLER' draws its figures; and "
                             "DIR/compare.txt, DIR/compare.json")
    parser.add_argument("--presets", metavar="FILE.toml",
                        help="per-controller settings under --config/--param (default: the "
                             "tuned presets shipped with minitaxis, from tools/tune_all.py); "
                             "'none': every controller at its code defaults")
    parser.add_argument("--engine", metavar="NAME", default=None,
                        help="batch (the default where numpy is installed: every controller "
                             "on the vectorised engine, its own counter-based random "
                             "streams) or scalar (the reference: the core's run_loop, one run "
                             "at a time, Python's random streams; the default without numpy). "
                             "A seed gives different runs on the two, equally distributed "
                             "(docs/engines.md)")
    from minitaxis.cli import swarm_options

    swarm_options.add_options(parser, "every run")

    parser.set_defaults(func=handle)
    return parser



def build(args):
    """Validate the options; return ``(runs, scenarios, controllers, used)``."""
    from minitaxis import controllers as registry
    from minitaxis.cli import settings_use, swarm_options
    from minitaxis.errors import BadParameter

    team, settings = swarm_options.plan(args, gather_settings(args))
    controllers = list(dict.fromkeys(args.controller)) or \
        swarm_options.default_controllers(team)
    try:
        for name in controllers:
            registry.get(name)
    except BadParameter as e:
        raise UsageError(str(e))
    for name in controllers:
        swarm_options.check_controller(name, team)
    kinds, own = settings_use.sort(settings)
    plain = dict((k, v) for group in kinds.values() for k, v in group.items())
    unused = settings_use.controller_clauses("this comparison", kinds, own, chosen=controllers)
    resamples = int_option("--bootstrap", args.bootstrap, 1)
    if resamples > MAX_BOOTSTRAP:
        raise UsageError("--bootstrap %r is too many: expected at most %d resamples"
                         % (args.bootstrap, MAX_BOOTSTRAP))
    choice_option("--format", args.format, FORMATS)
    if args.engine is None:
        from sim.compare import default_engine

        args.engine = default_engine()  # several robots: the batch swarm where it covers them
    choice_option("--engine", args.engine, ENGINE_NAMES)
    names, seeds, seed, duration, groups, interval, built, own_settings = plan_study(
        args, plain, unused)
    settings_use.note("compare", unused)
    own = dict((c, v) for c, v in own.items() if c in controllers)
    if team.several and args.engine == "batch":
        from sim import batch_swarm

        for name in controllers:
            if batch_swarm.has_form(name):
                try:
                    batch_swarm.check_team(name, team.share)
                except BadParameter as e:
                    raise UsageError(str(e))
    from sim import presets as presets_mod

    try:
        tuned = {} if args.presets == "none" else presets_mod.load(
            None if args.presets is None else args.presets)
        given = groups["loop"].get("interval")
        runs = presets_mod.plan(controllers, built, seeds, seed, duration,
                                None if given is None else float(given), groups["learner"],
                                groups["motion"], own_settings, own, tuned, out=args.out)
    except BadParameter as e:
        raise UsageError(str(e))
    used = {"seed": seed, "seeds": seeds, "duration_s": duration, "interval_s": float(interval),
            "bootstrap": resamples, "learner": groups["learner"], "motion": groups["motion"],
            "scenario": own_settings, "baseline": own, "engine": args.engine,
            "controllers": controllers,
            "presets": (args.presets or "shipped") if tuned else "none",
            "preset_settings": dict((c, tuned[c]) for c in controllers if c in tuned)}
    if team.several:
        used.update(team.describe())
    return runs, built, controllers, used


def _progress():
    def show(done, total, job):
        job = getattr(job, "job", job)  # a swarm job: its robot 1's
        sys.stderr.write("\rcompare: %d/%d runs (%s, %s, seed %d)\x1b[K"
                         % (done, total, job.controller, job.scenario, job.seed))
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def _rounded(v, digits):
    return None if v is None else round(v, digits)


def document(results, summary, used):
    """The JSON document: settings, per-scenario summaries and every run's metrics."""
    runs = [{"controller": r["controller"], "engine": r.get("engine", used.get("engine")),
             "scenario": r["scenario"], "start_index": r["start_index"], "seed": r["seed"],
             "arrival_s": _rounded(r["arrival_s"], 3), "crossing_s": _rounded(r["crossing_s"], 3),
             "closest_m": _rounded(r["closest_m"], 4), "retention": _rounded(r["retention"], 4),
             "decoy_arrival_s": _rounded(r["decoy_arrival_s"], 3), "ended_at": r["ended_at"],
             "start_x": r["start_x"], "start_y": r["start_y"],
             "start_heading_deg": r["start_heading_deg"]}
            for r in results]
    rounded = {}
    for scen, per in summary.items():
        rounded[scen] = {}
        for c, s in per.items():
            rounded[scen][c] = {
                "runs": s["runs"], "reached": s["reached"],
                "reach_ci": [_rounded(v, 4) for v in s["reach_ci"]], "crossed": s["crossed"],
                "ended_at_decoy": s["ended_at_decoy"],
                "arrival_median_s": _rounded(s["arrival_median_s"], 3),
                "arrival_ci_s": [_rounded(v, 3) for v in s["arrival_ci_s"]],
                "retention_median": _rounded(s["retention_median"], 4),
                "retention_ci": [_rounded(v, 4) for v in s["retention_ci"]],
                "closest_median_m": _rounded(s["closest_median_m"], 4)}
    return {"settings": used, "summary": rounded, "runs": runs}


def handle(args):
    """Run the comparison; print the tables or JSON; exit status."""
    runs, scenarios, controllers, used = build(args)
    from sim import compare

    engine = None
    if args.engine != "scalar":
        from sim.engine import get_engine

        try:
            engine = get_engine(args.engine)
        except LookupError as e:
            raise UsageError(str(e))
    if "robots" in used:  # every run's robots placed before anything is made
        from minitaxis.cli import swarm_tables

        swarm_tables.check_compare_fit(runs, scenarios, used)
    if not args.out:
        return _compare(args, engine, runs, scenarios, controllers, used)
    from minitaxis import outputs

    try:  # held for the command's life; every file it will write checked before any run
        out = outputs.Directory("--out", args.out).open()
        try:
            for c in controllers:
                os.makedirs(os.path.join(out.path, compare.trace_dir_name(c)), exist_ok=True)
        except OSError as e:
            out.close()
            raise UsageError("cannot write to --out %r: %s" % (args.out, e.strerror or e))
        try:
            out.check([job.trace_path for job in runs if "robots" not in used] + [
                os.path.join(out.path, compare.trace_dir_name(c), "summary.json")
                for c in controllers] + [out.path_of("compare.txt"), out.path_of("compare.json")])
        except BadParameter:
            out.close()
            raise
    except BadParameter as e:
        raise UsageError(str(e))
    try:
        return _compare(args, engine, runs, scenarios, controllers, used, out)
    finally:
        out.close()


def _compare(args, engine, runs, scenarios, controllers, used, out=None):
    """Run the comparison, print it, write the summaries into ``out`` (a held
    :class:`minitaxis.outputs.Directory`, or None); the exit status."""
    from sim import compare

    progress = _progress() if sys.stderr.isatty() else None
    from minitaxis.errors import BadReading

    if "robots" in used:
        from minitaxis.cli import swarm_tables

        return swarm_tables.compare_output(args, runs, scenarios, controllers, used, progress,
                                           out)
    try:
        results = compare.run_comparison(runs, scenarios, progress=progress, engine=engine)
    except (OSError, BadReading, BadParameter) as e:
        print("minitaxis compare: error: %s" % e, file=sys.stderr)
        return 1
    summary = compare.summaries(results, controllers, list(scenarios), used["seed"],
                                used["bootstrap"])
    doc = document(results, summary, used)
    text = compare.format_tables(summary, scenarios, seeds=used["seeds"])
    sys.stdout.write(dumps(doc) + "\n" if args.format == "json" else text)
    if out is not None:
        try:
            write_out(out, runs, results, scenarios, controllers, used, doc, text)
        except (OSError, BadParameter) as e:
            print("minitaxis compare: error: cannot write the summaries: %s" % e,
                  file=sys.stderr)
            return 1
    return 0


def write_out(out, runs, results, scenarios, controllers, used, doc, text):
    """Per controller a ``summary.json`` like ``minitaxis sim --out``'s; the tables (``out``:
    a held :class:`minitaxis.outputs.Directory`)."""
    from minitaxis import outputs
    from minitaxis.cli.sim_cmd import report as sim_report
    from sim import compare

    described = dict((name, scen.describe()) for name, scen in scenarios.items())
    for c in controllers:
        mine = [(job, res) for job, res in zip(runs, results) if job.controller == c]
        part = sim_report([res for _, res in mine], scenarios)
        part["runs"] = [dict(row, trace=os.path.basename(job.trace_path))
                        for row, (job, _) in zip(part["runs"], mine)]
        part["scenarios"] = described
        part["settings"] = dict(used, controller=c, interval_s=mine[0][0].interval_s)
        outputs.write_document("--out file", os.path.join(out.path, compare.trace_dir_name(c),
                                                          "summary.json"), dumps(part) + "\n",
                               protect=False)
    out.write("compare.txt", text)
    out.write("compare.json", dumps(doc) + "\n")
