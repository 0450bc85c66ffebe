"""``minitaxis tune``: tune one controller's settings by simulation (Optuna, optional Dask).

Every trial runs the same seeded runs (each chosen scenario or room from each
start slot ``--seeds`` times, tuning seeds from ``--seed``, default 100000, from
random starts that no evaluation uses unless ``--starts listed``) with the
settings the sampler proposes; the objective is ``--objective`` (default
``arrival``: the mean arrival median subject to ``--min-reach`` and
``--min-retention``; :mod:`sim.tune.objective`). The study
lives in ``--storage`` (SQLite by default) under ``--study``: the same command
again continues it. See :mod:`sim.tune`.
"""

import argparse
import os
import sys
import textwrap
import time

from minitaxis.cli.options import (add_room_option, add_setting_options, choice_option, dumps,
                                   duration_option, gather_settings, int_option, one_line,
                                   plan_study, timeout_option)
from minitaxis.errors import UsageError, install_hint

_WIDTH = 78
FORMATS = ("table", "json")
MAX_WORKERS = 256  # local worker processes: each is a Python process of ~100 MB

_EPILOG = """\
search spaces (--space NAME=LO:HI[:log|int] replaces or adds a dimension; a
  setting fixed with --param/--config is not tuned):
%(spaces)s

objective (the same for every controller; docs/tuning.md):
  arrival (default, lower is better): the mean over the scenarios of the
    arrival median in s (a run that never arrived counts as --duration),
    subject to, in every scenario, reach share >= --min-reach (default
    %(min_reach)g) and median retention of the runs that arrived >=
    --min-retention (default %(min_retention)g), through Optuna's
    constraints; an infeasible trial ranks after every feasible one, by how
    far it misses (sum of the shortfalls), then by its arrival.
  reach-retention (the score before, higher is better): the mean over the
    scenarios of (reach share) x (median retention of the runs that
    arrived), minus 0.001 x the mean arrival median / --duration; no
    constraints unless --min-reach/--min-retention are given.
  The objective, its bounds, --starts and what each room holds (a digest
  of its lamps, profile samples, sensor, arena, starts and zones) are
  recorded in the study: the same command continues the same study,
  another one, or a room file changed since, is refused. The first
  trial of a new study is the controller's code defaults (with the fixed
  settings), so the best is never worse than them on this objective.

starts (--starts): random (default) draws every tuning run's start from its
  seed on a stream no evaluation uses (a room's own random ring; for listed
  starts, the ring from half the nearest listed start's distance to the
  target to the farthest's): tuning never starts where compare, sim or the
  held-out suite start. listed: the rooms' own starts (as before).

storage: an Optuna database URL; the default SQLite file is created in the
  current directory. Watch a study with
  `optuna-dashboard sqlite:///minitaxis-tune.db`. Interrupting (Ctrl-C,
  SIGTERM) keeps every finished trial; the same command continues.

workers: --workers N starts a Dask LocalCluster of N processes here, on
  loopback only, its dashboard off (its HTTP port answers /health only);
  --scheduler tcp://HOST:PORT uses a running cluster (`dask scheduler`,
  then `dask worker tcp://HOST:PORT` on each machine, each with minitaxis
  installed: `pip wheel --no-deps .` in the clone builds the wheel to
  pip install there, with [tune]). Every wait on it (handshake,
  first worker) is bounded by --scheduler-timeout. A tcp:// scheduler is
  unauthenticated: anyone who reaches its port runs code on its workers.
  Beyond a network you trust, use tls://HOST:PORT with Dask's TLS
  configuration (distributed.comm.tls, or DASK_DISTRIBUTED__COMM__TLS__*
  variables; docs/reliability.md). Only the tuning processes write the
  storage; the workers only simulate.

concurrent tuners: several `tune` processes may share one --storage and
  --study: each runs its own trials until the study holds --trials; a
  running trial's heartbeat (every 5 s) keeps it alive, and a dead tuner's
  trial is failed by the others 30 s after its last heartbeat.

exit status: 0 done, 1 a runtime failure (trials failing, a cluster that
  cannot be reached), 2 a usage error (the study is left untouched),
  130 Ctrl-C, 143 SIGTERM."""


def _space_lines():
    from minitaxis import controllers
    from sim import tune

    lines = []
    for c in controllers.NAMES:
        dims = ", ".join("%s %g:%g%s" % (d.name, d.low, d.high,
                                          "" if d.scale == "linear" else ":" + d.scale)
                         for d in tune.default_space(c).values())
        lines.append(textwrap.fill(dims, width=_WIDTH, initial_indent="  %-22s  " % c,
                                   subsequent_indent=" " * 26, break_on_hyphens=False))
    return "\n".join(lines)


def register(subparsers):
    """Add the ``tune`` subcommand."""
    from minitaxis import controllers
    from sim import tune
    from sim.tune import cluster

    parser = subparsers.add_parser(
        "tune", help="tune one controller's settings by simulation (Optuna; Dask optional)",
        description=textwrap.fill(
            "Search one controller's settings for the best score on chosen scenarios, each "
            "trial on the same tuning seeds, with Optuna's seeded TPE sampler; the study is "
            "stored and resumable; trials can run on Dask workers.", _WIDTH),
        epilog=_EPILOG % {"spaces": _space_lines(), "min_reach": tune.DEFAULT_MIN_REACH,
                          "min_retention": tune.DEFAULT_MIN_RETENTION},
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--controller", metavar="NAME", default=controllers.DEFAULT,
                        help="the controller to tune, any name 'minitaxis compare' knows "
                             "(default %s)" % controllers.DEFAULT)
    parser.add_argument("--scenario", action="append", metavar="NAME", default=[],
                        help="a scenario (repeatable; default the four thesis scenarios, "
                             "unless --room is given)")
    add_room_option(parser)
    parser.add_argument("--trials", metavar="N", default="50",
                        help="complete trials the study should hold (default 50)")
    parser.add_argument("--seeds", metavar="N", default="2",
                        help="seeded runs per start per trial (default 2)")
    parser.add_argument("--seed", metavar="S", default=str(tune.DEFAULT_SEED),
                        help="first tuning seed, at least %d (the default; evaluations run "
                             "seeds 0 on)" % tune.DEFAULT_SEED)
    parser.add_argument("--duration", metavar="S", default="800",
                        help="length of each run in simulated seconds (default 800)")
    parser.add_argument("--objective", metavar="NAME", default=tune.DEFAULT_OBJECTIVE,
                        help="what a trial is judged by: arrival (default; the mean arrival "
                             "median subject to --min-reach and --min-retention) or "
                             "reach-retention (the score before; see below)")
    parser.add_argument("--min-reach", metavar="R",
                        help="with every scenario's reach share at least R, 0 to 1 (default "
                             "%g for arrival, 0 for reach-retention)" % tune.DEFAULT_MIN_REACH)
    parser.add_argument("--min-retention", metavar="Q",
                        help="with every scenario's median retention (runs that arrived) at "
                             "least Q, 0 to 1 (default %g for arrival, 0 for reach-retention)"
                             % tune.DEFAULT_MIN_RETENTION)
    parser.add_argument("--starts", metavar="HOW", default="random",
                        help="random (default: drawn per run from a stream no evaluation "
                             "uses) or listed (the rooms' own starts)")
    add_setting_options(parser, "fixed learner, motion, interval, scenario or CONTROLLER.NAME")
    parser.add_argument("--space", action="append", metavar="NAME=LO:HI[:log|int]", default=[],
                        help="search NAME in [LO, HI] (repeatable; :log for a log scale, "
                             ":int for integers); default: the controller's own space")
    parser.add_argument("--storage", metavar="URL", default=tune.DEFAULT_STORAGE,
                        help="Optuna storage (default %s)" % tune.DEFAULT_STORAGE)
    parser.add_argument("--study", metavar="NAME",
                        help="study name in the storage (default: the controller's name)")
    parser.add_argument("--workers", metavar="N",
                        help="run trials on a Dask LocalCluster of N processes")
    parser.add_argument("--scheduler", metavar="URL",
                        help="run trials on an existing Dask cluster, tcp://HOST:PORT or "
                             "tls://HOST:PORT (unauthenticated unless TLS: see below)")
    parser.add_argument("--scheduler-timeout", metavar="S", default=str(cluster.DEFAULT_TIMEOUT_S),
                        help="with --scheduler: the longest wait for its handshake and for "
                             "its first worker, seconds (default %g; at most a day)"
                             % cluster.DEFAULT_TIMEOUT_S)
    parser.add_argument("--out", metavar="FILE.toml",
                        help="write the best settings in the names --param/--config take, "
                             "for 'minitaxis sim/compare/run --config FILE.toml'")
    parser.add_argument("--format", metavar="FORMAT", default="table",
                        help="table (default) or json")
    parser.add_argument("--engine", metavar="NAME", default=None,
                        help="batch (the default where numpy is installed: several trials "
                             "per batch of the vectorised engine) or scalar (the reference, "
                             "one trial at a time); recorded in the study")
    parser.add_argument("--batch-trials", metavar="K", default=None,
                        help="trials evaluated together per batch on the batch engine "
                             "(default: enough to fill %d robots, at most %d); recorded in "
                             "the study" % (tune.BATCH_ROBOTS, tune.MAX_BATCH_TRIALS))
    from minitaxis.cli import swarm_options

    swarm_options.add_options(parser, "each trial's run")
    parser.set_defaults(func=handle)
    return parser


def _fixed_settings(args, controller):
    """``(fixed own settings, scenario specs, seeds, seed, duration)`` from the options."""
    from minitaxis import controllers
    from minitaxis.cli import settings_use, swarm_options
    from minitaxis.errors import BadParameter

    entry = controllers.get(controller)
    team, settings = swarm_options.plan(args, gather_settings(args))
    swarm_options.check_controller(controller, team)
    kinds, prefixed = settings_use.sort(settings)
    plain = dict((k, v) for group in kinds.values() for k, v in group.items())
    # the settings file of any command: what does not apply to this controller is named
    unused = settings_use.controller_clauses(controller, kinds, prefixed, entry=entry)
    names, seeds, seed, duration, groups, _, built, own = plan_study(args, plain, unused)
    settings_use.note("tune", unused)
    from sim import tune
    from sim.tune.heldout import check_tuning_room

    try:  # tuning shares no seed and no room with an evaluation (sim.tune.check_seed)
        tune.check_seed(seed, "--seed")
        for path in args.room or []:
            check_tuning_room(path, "--room")
    except BadParameter as e:
        raise UsageError(str(e))
    fixed = dict(prefixed.get(controller, {}))
    if entry.plain:
        fixed.update(groups["learner"])
    if entry.uses_motion:
        fixed.update(groups["motion"])
    if not entry.own_interval:
        fixed.update(groups["loop"])
    try:
        # every name applies, every value is valid
        controllers.get(controller).full_settings(fixed)
    except BadParameter as e:
        raise UsageError(str(e))
    specs = [(name, dict(own[name])) for name in names]
    swarm = team.describe() if team.several else None
    if swarm is not None:  # every run's robots placed, as the trials will place them
        from sim.tune.team import check_fit

        try:
            check_fit(tune.make_task(controller, fixed, specs, seeds, seed, duration,
                                     starts=args.starts, swarm=swarm), built)
        except BadParameter as e:
            raise UsageError("--robots %d: %s" % (team.robots, e))
    return fixed, specs, seeds, seed, duration, swarm


def build(args):
    """Validate every option (nothing touches the storage); a dict of what to run."""
    from minitaxis import controllers
    from minitaxis.errors import BadParameter
    from sim import tune

    try:
        controller = controllers.get(args.controller).name
    except BadParameter as e:
        raise UsageError(str(e))
    choice_option("--format", args.format, FORMATS)
    choice_option("--objective", args.objective, tune.OBJECTIVES)
    choice_option("--starts", args.starts, tune.STARTS)
    try:
        objective, min_reach, min_retention = tune.check_objective(
            args.objective, share_option("--min-reach", args.min_reach),
            share_option("--min-retention", args.min_retention),
            ("--objective", "--min-reach", "--min-retention"))
    except BadParameter as e:
        raise UsageError(str(e))
    trials = int_option("--trials", args.trials, 1)
    fixed, specs, seeds, seed, duration, swarm = _fixed_settings(args, controller)
    try:
        overrides = [tune.parse_space(text) for text in args.space]
        space = tune.build_space(controller, overrides, fixed)
    except BadParameter as e:
        raise UsageError(str(e))
    if "interval" in space:  # the shortest interval searched: at most 10**7 decisions a run
        duration_option("--duration", duration, space["interval"].low)
    if args.workers is not None and args.scheduler is not None:
        raise UsageError("--workers and --scheduler exclude each other: give one")
    workers = None if args.workers is None else int_option("--workers", args.workers, 1)
    if workers is not None and workers > MAX_WORKERS:
        raise UsageError("--workers %d is too many: expected at most %d processes"
                         % (workers, MAX_WORKERS))
    scheduler_timeout = timeout_option("--scheduler-timeout", args.scheduler_timeout)
    if args.scheduler is not None:
        from sim.tune import cluster

        try:
            cluster.check_address(args.scheduler)
        except BadParameter as e:
            raise UsageError(str(e))
    try:
        import optuna  # noqa: F401
    except ImportError as e:
        raise UsageError("tune needs Optuna: %s (%s)" % (install_hint("tune"), e))
    try:
        storage = tune.check_storage(args.storage)
    except BadParameter as e:
        raise UsageError(str(e))
    if args.out is not None:  # checked now: the trials are not run for a file never written
        _check_out(args)
    if args.study is not None and not _storable_name(args.study):
        raise UsageError("--study %r is invalid: expected a name of printable UTF-8 text"
                         % (args.study,))
    engine, batch = _engine(args, controller, swarm, workers, specs, seeds)
    meta = tune.study_meta(controller, space, specs, seeds, seed, duration, fixed, engine, batch,
                           objective, min_reach, min_retention, args.starts)
    if swarm is not None:
        meta["swarm"] = swarm  # a study of several robots is another study
    return {"controller": controller, "swarm": swarm, "trials": trials, "fixed": fixed,
            "specs": specs, "seeds": seeds, "seed": seed, "duration": duration, "space": space,
            "workers": workers, "scheduler_timeout": scheduler_timeout, "storage": storage,
            "storage_url": args.storage, "meta": meta, "study": args.study or controller,
            "engine": engine, "batch": batch, "objective": objective, "min_reach": min_reach,
            "min_retention": min_retention, "starts": args.starts}


def _check_out(args):
    """UsageError unless ``--out`` may be written: a document (:mod:`minitaxis.outputs`),
    neither the storage's database nor one of the study's inputs."""
    from minitaxis import outputs
    from minitaxis.errors import BadParameter
    from sim import tune

    try:
        real = outputs.check_document("--out", args.out)
    except BadParameter as e:
        raise UsageError(str(e))
    db = tune.storage_file(args.storage)
    if db is not None and _same_file(real, db):
        raise UsageError("--out %r is the storage's database file: expected a file of "
                         "its own (the studies live there)" % (args.out,))
    inputs = [("--room", p) for p in args.room] + ([("--config", args.config)]
                                                   if args.config else [])
    for option, path in inputs:  # the study's own inputs: a rerun must find them as they were
        if _same_file(real, os.path.realpath(path)):
            raise UsageError("--out %r is the %s file of this study: expected a file of "
                             "its own" % (args.out, option))


def _engine(args, controller, swarm, workers, specs, seeds):
    """``(engine, trials per batch)`` of ``--engine`` and ``--batch-trials`` (several robots:
    the batch swarm too, its trials' robots counted to fill a batch)."""
    from minitaxis.errors import BadParameter
    from sim import tune
    engine = tune.default_engine() if args.engine is None else args.engine
    choice_option("--engine", engine, tune.ENGINES)
    if swarm is not None and engine == "batch":
        from sim import batch_swarm

        try:
            batch_swarm.check_team(controller, swarm["share"])
        except BadParameter as e:
            raise UsageError(str(e))
    if engine == "batch":
        try:
            import numpy  # noqa: F401
        except ImportError as e:
            raise UsageError("--engine batch needs numpy: %s (%s)" % (install_hint("sim"), e))
    runs = tune.runs_per_trial(specs, seeds)
    if swarm is not None:  # a trial's robots fill a batch as a trial's runs do
        runs *= swarm["robots"]
    if args.batch_trials is not None:
        if engine != "batch" or workers is not None or args.scheduler is not None:
            raise UsageError("--batch-trials needs --engine batch in this process (no "
                             "--workers/--scheduler)")
        batch = int_option("--batch-trials", args.batch_trials, 1)
    elif engine == "batch" and workers is None and args.scheduler is None:
        batch = tune.batch_trials(runs)
    else:
        batch = 1
    return engine, batch


def _same_file(a, b):
    """Whether the resolved paths ``a`` and ``b`` are one file (one path, or one inode)."""
    return a == b or (os.path.exists(a) and os.path.exists(b) and os.path.samefile(a, b))


def share_option(option, text):
    """``text`` of a share option as a float (None stays None); UsageError unless a number
    (the range is :func:`sim.tune.check_objective`'s)."""
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise UsageError("%s %r is invalid: expected a share from 0 to 1" % (option, text))


def _storable_name(name):
    """A study name the storage can hold: not blank, printable, valid UTF-8."""
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return bool(name.strip()) and name.isprintable()


def _progress(t0):
    from sim import tune

    def show(done, total, study):
        best = tune.best_trial(study)
        sys.stderr.write("\rtune: trial %d/%d, best %.4f%s (trial %d), %.0f s\x1b[K"
                         % (done, total, best.value, "" if not tune.violation(best)
                            else " infeasible", best.number, time.perf_counter() - t0))
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def _executor(plan, args, stop):
    from sim import tune
    from sim.tune import cluster

    if plan["workers"] is None and args.scheduler is None:
        if plan["engine"] == "batch":
            return tune.BatchExecutor(plan["batch"], stop)
        return tune.LocalExecutor(stop)
    try:
        return tune.DaskExecutor(plan["workers"], args.scheduler, plan["scheduler_timeout"],
                                 stop)
    except ImportError as e:
        raise UsageError("--workers/--scheduler need Dask: %s (%s)"
                         % (install_hint("tune"), e))
    except cluster.Stopped:
        raise  # a signal while the cluster was being reached: the caller says so
    except (OSError, TimeoutError) as e:  # sim.tune.cluster.ClusterError is an OSError
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise _Runtime(first if args.scheduler and args.scheduler in first else
                       "cannot start or reach the Dask cluster: %s" % first)
    except Exception as e:  # distributed's own kinds (a nanny that failed to start, ...)
        from sim.tune.study import describe_error

        raise _Runtime("cannot start or reach the Dask cluster: %s" % describe_error(e))


def _say(line):
    print("minitaxis tune: %s" % line, file=sys.stderr)


class _Runtime(Exception):
    """A runtime failure: one line, exit status 1."""


def _run(plan, args, stop):
    """Open the study and optimize; ``(study, trials run in this call, seconds)``."""
    from minitaxis.errors import BadParameter
    from sim import tune

    from sim.tune.cluster import Stopped as ClusterStopped

    try:  # the cluster first: one that cannot be reached leaves the study untouched
        executor = _executor(plan, args, stop.event.is_set)
    except ClusterStopped:
        return None, 0, 0.0
    try:
        study = tune.open_study(plan["storage"], plan["study"], plan["meta"], plan["seed"])
        tune.enqueue_defaults(study, plan["controller"], plan["space"], plan["fixed"])
    except BadParameter as e:
        executor.close()
        raise UsageError(str(e))
    except BaseException:
        executor.close()
        raise
    before = len(tune.complete_trials(study))
    t0 = time.perf_counter()

    def task_of(settings):
        return tune.make_task(plan["controller"], settings, plan["specs"], plan["seeds"],
                              plan["seed"], plan["duration"], plan["engine"],
                              objective=plan["objective"], min_reach=plan["min_reach"],
                              min_retention=plan["min_retention"], starts=plan["starts"],
                              swarm=plan["swarm"])

    progress = _progress(t0) if sys.stderr.isatty() else None
    try:
        done = tune.optimize(study, plan["trials"], plan["space"], plan["fixed"], task_of,
                             executor, stop=stop.event.is_set, progress=progress, say=_say)
    except Exception as e:
        from sim.tune.study import describe_error

        raise _Runtime("trials failed: %s" % describe_error(e))
    finally:
        executor.close()
    return study, done - before, time.perf_counter() - t0


def handle(args):
    """Tune; print the best settings; exit status."""
    from minitaxis.cli.signals import StopOnSignal

    stop = StopOnSignal().install()  # first: a signal while the options are checked counts
    opened = {}
    try:
        return _handle(args, stop, opened)
    finally:
        if "storage" in opened:  # its connections closed: the study's file whole at rest
            from sim import tune

            tune.close_storage(opened["storage"])


def _handle(args, stop, opened):
    try:
        plan = build(args)
        opened["storage"] = plan["storage"]
        if stop.status:
            print("minitaxis tune: interrupted before the study was opened; nothing touched",
                  file=sys.stderr)
            return stop.status
        study, ran, seconds = _run(plan, args, stop)
    except _Runtime as e:
        print("minitaxis tune: error: %s" % one_line(e), file=sys.stderr)
        return 1
    finally:
        stop.restore()
    if study is None:  # a signal while the cluster was being reached: nothing was touched
        print("minitaxis tune: interrupted while reaching the Dask cluster; the study is "
              "untouched", file=sys.stderr)
        return stop.status or 130
    try:
        doc = document(plan, study, ran, seconds)
    except Exception as e:  # the storage holds what another process wrote there
        from sim.tune.study import describe_error

        print("minitaxis tune: error: the study's best trial cannot be read: %s"
              % describe_error(e), file=sys.stderr)
        return 1
    if stop.status:
        print("minitaxis tune: interrupted: %d complete trials kept in study %r; the same "
              "command continues it" % (doc["trials_complete"], plan["study"]), file=sys.stderr)
        return stop.status
    sys.stdout.write(dumps(doc) + "\n" if args.format == "json" else format_table(doc))
    if args.out and doc["best"] is not None:
        try:
            write_out(args.out, plan, doc)
        except (OSError, ValueError) as e:  # the disk, or the file became a run's meanwhile
            print("minitaxis tune: error: cannot write --out %r: %s" % (args.out, e),
                  file=sys.stderr)
            return 1
    return 0


def document(plan, study, ran, seconds):
    """The result as a JSON-compatible dict."""
    from minitaxis import controllers
    from sim import presets, tune

    best, settings = tune.best_settings(study)
    doc = {"controller": plan["controller"], "study": plan["study"],
           "storage": plan["storage_url"],
           "trials_requested": plan["trials"],
           "trials_complete": len(tune.complete_trials(study)), "trials_this_call": ran,
           "seconds_this_call": round(seconds, 3),
           "seconds_all_trials": round(sum(t.user_attrs.get("seconds", 0.0)
                                           for t in tune.complete_trials(study)), 3),
           "study_settings": plan["meta"],
           "best": None}
    if best is not None:
        full = controllers.get(plan["controller"]).full_settings(settings)
        doc["best"] = {"trial": best.number, "score": best.value,
                       "objective": plan["objective"], "feasible": not tune.violation(best),
                       "violation": tune.violation(best),
                       "constraints": dict(best.constraints),
                       "tuned": dict((k, settings[k]) for k in plan["space"]),
                       "settings": presets.param_names(plan["controller"], full),
                       "scenarios": best.user_attrs.get("scenarios")}
    return doc


def format_table(doc):
    """The text report: the study, the best trial per scenario, the tuned settings."""
    from sim import tune
    from sim.intervals import format_count

    meta = doc["study_settings"]
    team = meta.get("swarm")
    lines = ["tune: %s on %s; %d seed%s per start from seed %d, %s starts, %g s runs%s" % (
        doc["controller"], ", ".join(n for n, _ in meta["scenarios"]), meta["seeds"],
        "" if meta["seeds"] == 1 else "s", meta["seed"], meta.get("starts", "listed"),
        meta["duration_s"],
        "" if not team else "; %d robots per run, share %s, every robot scored"
        % (team["robots"], team["share"])),
        "study %r: %d complete trials (%d in this call, %.1f s)" % (
            doc["study"], doc["trials_complete"], doc["trials_this_call"],
            doc["seconds_this_call"])]
    best = doc["best"]
    if best is None:
        return "\n".join(lines + ["no complete trial yet"]) + "\n"
    if meta["objective"] == "arrival":
        lines.append("best: trial %d, objective %.1f s = mean of the scenarios' arrival "
                     "medians below, subject to reach >= %g and retention >= %g in each%s"
                     % (best["trial"], best["score"], meta["min_reach"], meta["min_retention"],
                        "" if best["feasible"] else
                        ": INFEASIBLE, no trial met them (this one misses by %.3f)"
                        % best["violation"]))
    else:
        lines.append("best: trial %d, objective %.4f = mean of the scenarios' reach x "
                     "retention below - %g x mean arrival median / duration%s"
                     % (best["trial"], best["score"], tune.TIE_WEIGHT,
                        "" if best["feasible"] else
                        "; INFEASIBLE, misses its bounds by %.3f" % best["violation"]))
    lines.append("")
    rows = [("scenario", "reached [95% CI]", "retention median %", "arrival median s",
             "reach x retention")]
    for name, s in (best["scenarios"] or {}).items():
        rows.append((name, format_count(s["reached"], s["runs"]),
                     "%.1f" % (100 * s["retention_median"]), "%.1f" % s["arrival_median_s"],
                     "%.4f" % s["score"]))
    lines += _aligned(rows)
    lines.append("")
    space = dict((d[0], d) for d in meta["space"])
    rows = [("setting", "best", "searched")]
    for name, value in best["tuned"].items():
        d = space[name]
        rows.append((name, "%.6g" % value, "%g:%g%s" % (d[1], d[2], "" if d[3] == "linear"
                                                         else ":" + d[3])))
    lines += _aligned(rows)
    return "\n".join(lines) + "\n"


def _aligned(rows):
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    fmt = "  ".join(["%%-%ds" % widths[0]] + ["%%%ds" % w for w in widths[1:]])
    return [(fmt % r).rstrip() for r in rows]


def write_out(path, plan, doc):
    """The best settings as TOML, in the names ``--param``/``--config`` take."""
    from sim import presets

    best = doc["best"]
    comments = ("minitaxis tune: best of study %r, controller %s, trial %d, score %.6f"
                % (doc["study"], doc["controller"], best["trial"], best["score"]),
                "every setting of the controller (tuned and fixed); use with "
                "'minitaxis compare --controller %s --config FILE'" % doc["controller"])
    from minitaxis import outputs

    # whole or not at all, never over a run's file (minitaxis.outputs)
    outputs.write_document("--out", path, presets.dumps_toml(best["settings"],
                                                             comments=comments))
