#!/usr/bin/env python3
"""The recorded tuning protocol behind the shipped presets: the same budget for every controller.

Usage::

    python tools/tune_all.py                       # the protocol; writes sim/data/presets.toml
    python tools/tune_all.py --trials 5 --seeds 1 --presets /tmp/p.toml   # a smaller budget
                                                   # (refused without --presets PATH)

For every controller of ``minitaxis compare`` (the learner with the thesis rule,
its four variants and the four baselines) it runs ``minitaxis tune`` with the
same budget on the **tuning suite** (``--suite``, default
``sim/data/tuning-suite.toml``, :mod:`sim.tune.suite`): its rooms (random
starts, sensor noise, a decoy; never a held-out room), its objective and bounds
(``arrival``: the mean arrival median with every room's reach >= 0.95 and
median retention >= 0.9), ``trials`` trials of ``rooms x 5 start slots x
seeds`` runs each, on the tuning seeds from ``seed`` (100000; every evaluation
starts at 0), from random starts drawn on a stream no evaluation uses,
Optuna's TPE seeded from ``seed``, and the code defaults as every study's
first trial. Then a **validation** on the same rooms and fresh seeds
(``validation_seed``, 200000 on; ``validation_seeds`` per start slot) re-runs
the study's ``top`` best trials and the code defaults, and the preset is the
candidate that ranks first there (feasible first, then the least shortfall,
then the objective) of those its code defaults dominate in no room
(:mod:`sim.tune.dominance`: the defaults reach as often, hold the zone as well
and arrive sooner beyond both intervals): a best trial that was only lucky on
its 80 runs does not become a preset, and no preset is worse than its code
defaults on the validation runs, by the rank or room by room. The same command gives the same presets (``--jobs N`` runs N
studies at once, the machine's cores by default: the studies are independent, so
their results do not depend on it). ``--engine batch`` (the default where numpy
is installed) evaluates several trials per batch of the vectorised engine, as
``minitaxis tune`` does; ``--engine scalar`` runs the reference engine, one trial
at a time. ``--trials``/``--seeds`` override the suite's budget (a smaller run:
the presets header says so); any run other than the suite's own (those,
``--engine``, ``--suite``, some ``--controller`` s) needs ``--presets PATH``: the
shipped presets are the protocol's. Each controller's study lives in
``--storage`` (one per controller): rerunning continues where it stopped.

The presets file holds the suite, the budget and the time each study took (its
trials' own times, summed: the same whether it ran in one call or several) at
its top, then one table per controller with the tuned settings (in the
controller's own names); ``minitaxis compare`` uses them by default
(``--presets none``: the code defaults). ``--json`` also writes every study's
document (its best trial per room).
"""

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis import controllers  # noqa: E402
from minitaxis.cli.options import one_line  # noqa: E402
from minitaxis.errors import BadParameter  # noqa: E402
from sim import presets  # noqa: E402
from sim.tune import suite as suites  # noqa: E402

SUITE_PATH = os.path.join(str(ROOT), "sim", "data", "tuning-suite.toml")


def tune_argv(controller, suite, storage):
    """The ``minitaxis tune`` arguments of ``controller``'s study in ``suite``."""
    argv = ["tune", "--controller", controller]
    for path in suite["rooms"]:
        argv += ["--room", path]
    argv += ["--objective", suite["objective"], "--min-reach", repr(suite["min_reach"]),
             "--min-retention", repr(suite["min_retention"]), "--starts", suite["starts"],
             "--trials", str(suite["trials"]), "--seeds", str(suite["seeds"]),
             "--seed", str(suite["seed"]), "--duration", repr(suite["duration"]),
             "--storage", storage, "--study", controller, "--format", "json",
             "--engine", suite["engine"]]
    return argv


class Failed(Exception):
    """A controller's ``minitaxis tune`` failed: its exit status (2: a usage error)."""

    def __init__(self, controller, status):
        super().__init__("%s failed with exit status %d" % (controller, status))
        self.controller = controller
        self.status = status

    def __reduce__(self):  # raised in a worker process, re-raised here
        return (Failed, (self.controller, self.status))


def tune_one(controller, suite, storage, log):
    """Run ``minitaxis tune`` for ``controller`` in this process (its imports paid once per
    process, not once per study); its JSON document."""
    import contextlib
    import io

    from minitaxis.cli import main as cli_main

    t0 = time.perf_counter()
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli_main(tune_argv(controller, suite, storage))
    took = time.perf_counter() - t0
    sys.stderr.write(err.getvalue())  # tune's own lines (a dropped trial), if any
    if status != 0:
        raise Failed(controller, status)
    doc = json.loads(out.getvalue())
    doc["wall_s"] = took
    best = doc["best"]
    log.write("%s: %d trials, best trial %d, objective %.4g%s, %.0f s\n" % (
        controller, doc["trials_complete"], best["trial"], best["score"],
        "" if best["feasible"] else " (infeasible by %.3f)" % best["violation"], took))
    log.flush()
    return doc


def candidates(storage, controller, top):
    """``[(label, own settings, tuned values)]``: the ``top`` best complete trials of
    ``controller``'s study (:func:`sim.tune.best_trial`'s order) and its code-defaults
    trial (the code defaults themselves when that trial did not complete)."""
    import optuna

    from sim import tune

    # closed before returning: a worker runs further studies on this file, and opening
    # it then (the storage check) must find no connection of this process open, whose
    # locks closing another descriptor of the file would drop
    opened = optuna.storages.RDBStorage(storage)
    try:
        study = optuna.load_study(study_name=controller, storage=opened)
        trials = tune.complete_trials(study)
        direction = study.direction.name.lower()
    finally:
        tune.close_storage(opened)
    ranked = sorted(trials, key=lambda t: tune.rank_key(direction, t.value, tune.violation(t))
                    + (t.number,))
    chosen = ranked[:top]
    chosen += [t for t in trials if t.user_attrs.get("code_defaults") and t not in chosen]
    # the tuned values as the trial ran them (its settings: a drawn turn_rate_min above
    # turn_rate_max was swapped), not the sampler's raw params
    out = [("code defaults (trial %d)" % t.number if t.user_attrs.get("code_defaults")
            else "trial %d" % t.number, dict(t.user_attrs["settings"]),
            dict((k, t.user_attrs["settings"][k]) for k in t.params)) for t in chosen]
    if not any(t.user_attrs.get("code_defaults") for t in chosen):
        # its code-defaults trial did not complete (stopped in the first batch, say): the
        # defaults are still a candidate, and the one the dominance rule compares with
        from minitaxis import controllers as registry

        full = registry.get(controller).full_settings()
        out.append(("code defaults", full, dict((k, full[k]) for k in
                                                tune.default_space(controller) if k in full)))
    return out


def choose(scored):
    """``(best, {label: rooms})`` of the validation's candidates ``scored``, a list of
    ``(rank key, label, tuned values, outcome with "summaries")`` holding the code defaults
    (label ``code defaults ...``): the best-ranked candidate its code defaults dominate in
    no room, and for each candidate the rooms where they do."""
    from sim.tune.dominance import dominated_rooms

    scored = sorted(scored, key=lambda x: x[0])
    defaults = next(x[3]["summaries"] for x in scored if x[1].startswith("code defaults"))
    beaten = {x[1]: dominated_rooms(x[3]["summaries"], defaults) for x in scored}
    return next(x for x in scored if not beaten[x[1]]), beaten  # never the defaults


def validate(controller, suite, storage, log):
    """The candidate that ranks first on the validation runs: ``(label, tuned values,
    [(label, outcome)])``."""
    from sim import tune

    specs = [(name, {"room": path}) for name, path in zip(suite["names"], suite["rooms"])]
    chosen = candidates(storage, controller, suite["top"])
    tasks = [tune.make_task(controller, settings, specs, suite["validation_seeds"],
                            suite["validation_seed"], suite["duration"], suite["engine"],
                            objective=suite["objective"], min_reach=suite["min_reach"],
                            min_retention=suite["min_retention"], starts=suite["starts"],
                            summaries=True)
             for _, settings, _ in chosen]
    if suite["engine"] == "batch":  # every candidate's runs in one batch (the same results)
        outs = tune.evaluate_many(tasks)
        for out in outs:
            if isinstance(out, Exception):
                raise out
    else:
        outs = [tune.evaluate(task) for task in tasks]
    scored = []
    seconds = 0.0
    for (label, settings, tuned), out in zip(chosen, outs):
        seconds += out["seconds"]
        scored.append((tune.rank_key(tune.DIRECTIONS[suite["objective"]], out["score"],
                                     out["violation"]), label, tuned, out))
    scored.sort(key=lambda x: x[0])
    best, beaten = choose(scored)
    log.write("%s: validation picks %s (objective %.4g%s) of %s%s\n" % (
        controller, best[1], best[3]["score"], "" if not best[3]["violation"] else
        ", infeasible by %.3f" % best[3]["violation"], ", ".join(x[1] for x in scored),
        "".join("; %s dominated by the code defaults in %s" % (label, ", ".join(rooms))
                for label, rooms in beaten.items() if rooms)))
    log.flush()
    return best[1], best[2], [(x[1], {"score": x[3]["score"], "violation": x[3]["violation"],
                                      "dominated_in": beaten[x[1]]})
                              for x in scored], seconds


def build_parser():
    """The options; without any, the protocol that wrote the shipped presets."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", default=SUITE_PATH,
                        help="the tuning suite file (default sim/data/tuning-suite.toml)")
    parser.add_argument("--trials", type=int, help="trials per controller (default: the suite's)")
    parser.add_argument("--seeds", type=int,
                        help="runs per start slot per trial (default: the suite's)")
    parser.add_argument("--storage", default="sqlite:///tune-all.db",
                        help="Optuna storage of the studies (sqlite:///tune-all.db)")
    parser.add_argument("--presets", default=presets.PRESETS_PATH,
                        help="presets file to write (default the package's)")
    parser.add_argument("--json", metavar="FILE", help="also write every study's result")
    parser.add_argument("--controller", action="append", default=[],
                        help="only these controllers (default: all of compare)")
    parser.add_argument("--engine", choices=("scalar", "batch"),
                        help="the engine of every study (default: the suite's)")
    parser.add_argument("--jobs", type=int, default=max(1, os.cpu_count() or 1),
                        help="studies run at once, in that many worker processes, each "
                             "study then validated by its worker (default: the machine's "
                             "cores); the studies do not depend on it")
    return parser


class Usage(Exception):
    """A usage error of tune_all: one line, exit status 2, nothing run or written."""


def load_suite(args):
    """The suite with the budget overrides applied and checked as the file's values are;
    :class:`Usage` (one line) on a bad one."""
    try:
        suite = suites.load(args.suite)
    except BadParameter as e:
        raise Usage(str(e))
    check_shipped(args, suite)
    if args.engine is not None:
        suite["engine"] = args.engine
    if args.jobs < 1:
        raise Usage("--jobs %d is invalid: expected an integer >= 1" % args.jobs)
    for key in ("trials", "seeds"):
        value = getattr(args, key)
        if value is not None:
            try:
                suite[key] = suites._int("--" + key, key, value, 1, suites.MAX_TRIALS
                                         if key == "trials" else suites.MAX_SEEDS)
            except BadParameter as e:
                raise Usage(str(e))
    for c in args.controller:
        try:
            name = controllers.get(c).name
        except BadParameter as e:
            raise Usage(str(e))
        if name not in controllers.ALONE:
            raise Usage("--controller %s runs only in a team (several robots): expected one of "
                        "%s" % (name, ", ".join(controllers.ALONE)))
    return suite


def _same(a, b):
    a, b = os.path.realpath(a), os.path.realpath(b)
    return a == b or (os.path.exists(a) and os.path.exists(b) and os.path.samefile(a, b))


def check_budget(storage, names, trials):
    """:class:`Usage` when a study of ``names`` in ``storage`` already holds more complete
    trials than the budget's ``trials``: tune would run none, and the presets would come
    from a larger budget than the header states (and than the other controllers had)."""
    import optuna

    from sim import tune

    path = tune.storage_file(storage)
    if path is not None and not os.path.exists(path):
        return  # a new SQLite file: no study yet
    opened = optuna.storages.RDBStorage(storage)
    try:
        held = dict((s.study_name, s) for s in optuna.get_all_study_summaries(opened))
        for name in names:
            if name not in held:
                continue
            study = optuna.load_study(study_name=name, storage=opened)
            done = len(tune.complete_trials(study))
            if done > trials:
                raise Usage("study %r in %s holds %d complete trials, more than the %d of "
                            "this run's budget: every controller gets the same budget; "
                            "expected another --storage (or --trials %d)"
                            % (name, storage, done, trials, done))
    finally:
        tune.close_storage(opened)


def check_shipped(args, suite):
    """:class:`Usage` when ``--presets`` is the shipped presets file
    (:data:`sim.presets.PRESETS_PATH`, the default) and the run is not the suite's own protocol: another suite, a budget or
    engine other than the suite file's, or only some controllers. The package's presets are
    what ``compare`` runs by default and what the README's numbers come from; a smaller or
    other run goes to a file of its own (``--presets PATH``)."""
    if not _same(args.presets, presets.PRESETS_PATH):
        return
    other = []
    if not _same(args.suite, SUITE_PATH):
        other.append("--suite %s" % args.suite)
    for key in ("trials", "seeds", "engine"):
        value = getattr(args, key)
        if value is not None and value != suite[key]:
            other.append("--%s %s" % (key, value))
    if args.controller:  # the file holds every controller's presets, or none of this run's
        try:
            chosen = set(controllers.get(c).name for c in args.controller)
        except BadParameter:
            chosen = set()
        if chosen != set(controllers.ALONE):
            other.append("--controller %s" % args.controller[0])
    if other:
        raise Usage("%s is not the suite's own protocol: it would write the shipped presets "
                    "(sim/data/presets.toml) that compare runs by default: expected --presets "
                    "PATH for a file of its own" % " ".join(other))


def check_outputs(args, suite=None):
    """Every output checked before any study runs (:mod:`minitaxis.outputs`: a regular file,
    not a run's, and the presets, the JSON and the storage's file three files); the
    storage opened once (:func:`sim.tune.check_storage`: its URL, file and writability); none
    of them the suite file or one of its rooms.
    :class:`Usage` on a bad one."""
    from minitaxis import outputs
    from sim import tune

    try:
        paths = [("--presets", outputs.check_document("--presets", args.presets))]
        if args.json:
            paths.append(("--json", outputs.check_document("--json", args.json)))
        sqlite = tune.storage_file(args.storage)
        if sqlite is None and args.storage.startswith("sqlite:") and (
                args.storage.rstrip("/") in ("sqlite:", "sqlite:") or ":memory:" in args.storage
                or "mode=memory" in args.storage):
            raise BadParameter("--storage %r is in memory: expected a database file the tune "
                               "processes share, such as sqlite:///tune-all.db" % args.storage)
        if sqlite is not None:
            paths.append(("--storage", sqlite))
        paths.append(("--suite", os.path.realpath(args.suite)))  # inputs: never written
        paths += [("a room of the suite", os.path.realpath(p))
                  for p in (suite or {}).get("rooms", ())]
        for i, (a, pa) in enumerate(paths):
            for b, pb in paths[i + 1:]:
                if pa == pb or (os.path.exists(pa) and os.path.exists(pb)
                                and os.path.samefile(pa, pb)):
                    raise BadParameter("%s and %s are the same file %r: expected files of "
                                       "their own" % (a, b, pa))
        storage = tune.check_storage(args.storage)
    except BadParameter as e:
        raise Usage(str(e))
    tune.close_storage(storage)


def header(suite, args, docs, total):
    """``(budget table, comments)`` of the presets file."""
    rel = os.path.relpath(suite["path"], str(ROOT))
    smaller = args.trials is not None or args.seeds is not None
    runs = 5 * len(suite["rooms"]) * suite["seeds"]
    budget = {"suite": rel, "rooms": ", ".join(suite["names"]), "objective": suite["objective"],
              "min_reach": suite["min_reach"], "min_retention": suite["min_retention"],
              "starts": suite["starts"], "trials": suite["trials"],
              "seeds_per_start": suite["seeds"], "tuning_seed": suite["seed"],
              "duration_s": suite["duration"],
              "engine": suite["engine"],
              "sampler": "Optuna TPE, seeded, %s, code defaults first" % (
                  "one trial at a time" if suite["engine"] == "scalar" else
                  "k trials per batch (constant liar), k in each study"),
              "top": suite["top"], "validation_seeds": suite["validation_seeds"],
              "validation_seed": suite["validation_seed"]}
    command = "python tools/tune_all.py" + ("" if rel == os.path.join("sim", "data",
                                                                      "tuning-suite.toml")
                                            else " --suite %s" % rel)
    if args.trials is not None:
        command += " --trials %d" % args.trials
    if args.seeds is not None:
        command += " --seeds %d" % args.seeds
    if args.engine is not None:
        command += " --engine %s" % args.engine
    comments = [
        "Tuned presets of minitaxis compare (code defaults <- variant <- preset <- "
        "--config/--param).",
        "Written by: %s%s" % (command, "  (A SMALLER BUDGET than the suite's protocol)"
                              if smaller else ""),
        "Budget per controller: %d trials x %d runs (%d rooms x 5 start slots x %d seeds), "
        "tuning seeds %d+, random starts." % (suite["trials"], runs, len(suite["rooms"]),
                                              suite["seeds"], suite["seed"]),
        "Objective: %s%s." % (suite["objective"], " (mean arrival median s) subject to reach "
                              ">= %g and retention >= %g in every room"
                              % (suite["min_reach"], suite["min_retention"])
                              if suite["objective"] == "arrival" else ""),
        "Time (the trials' own, summed over each study, + the validation's): %.0f s in all; "
        "per controller: %s." % (
            sum(d["seconds_all_trials"] + d["validation"]["seconds"] for d in docs.values()),
            ", ".join("%s %.0f + %.0f s" % (c, d["seconds_all_trials"],
                                            d["validation"]["seconds"])
                      for c, d in docs.items())),
        "Best trial per controller: %s." % ", ".join(
            "%s %.4g%s" % (c, d["best"]["score"], "" if d["best"]["feasible"]
                           else " (infeasible)") for c, d in docs.items()),
        "Validation (the %d best trials and the code defaults on %d fresh runs each, seeds "
        "%d+) chose: %s." % (suite["top"], 5 * len(suite["rooms"]) * suite["validation_seeds"],
                             suite["validation_seed"], ", ".join(
                                 "%s %s (%.4g%s)" % (c, d["validation"]["chosen"],
                                                    _chosen(d)["score"],
                                                    "" if not _chosen(d)["violation"]
                                                    else ", infeasible")
                                 for c, d in docs.items()))]
    return budget, comments


def _chosen(doc):
    """The validation's outcome of the candidate it chose (not always the first ranked:
    a candidate its code defaults dominate is passed over)."""
    return dict(doc["validation"]["ranking"])[doc["validation"]["chosen"]]


def study(controller, suite, storage):
    """``controller``'s study and its validation: ``(document, tuned values)``."""
    doc = tune_one(controller, suite, storage, sys.stderr)
    label, tuned, ranking, seconds = validate(controller, suite, storage, sys.stderr)
    doc["validation"] = {"chosen": label, "ranking": ranking, "seconds": seconds}
    return doc, tuned


def heaviest_first(names):
    """``names`` by decisions per run, most first (the studies that take longest start
    first, so that the workers end together)."""
    return sorted(names, key=lambda c: controllers.get(c).interval(None, 1.5))


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        suite = load_suite(args)
        check_outputs(args, suite)
    except Usage as e:
        print("tune_all: error: %s" % one_line(e), file=sys.stderr)
        return 2
    names = args.controller or list(controllers.ALONE)
    try:
        check_budget(args.storage, names, suite["trials"])
    except Usage as e:
        print("tune_all: error: %s" % one_line(e), file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    jobs = min(args.jobs, len(names))
    try:
        if jobs == 1:
            done = dict((c, study(c, suite, args.storage)) for c in names)
        else:  # forked workers: this process's imports, each study's own storage connection
            import multiprocessing

            with ProcessPoolExecutor(jobs,
                                     mp_context=multiprocessing.get_context("fork")) as pool:
                futures = dict((c, pool.submit(study, c, suite, args.storage))
                               for c in heaviest_first(names))
                done = dict((c, futures[c].result()) for c in names)
    except Failed as e:
        print("tune_all: error: %s" % e, file=sys.stderr)
        return e.status if e.status == 2 else 1
    docs = dict((c, done[c][0]) for c in names)
    tables = dict((c, done[c][1]) for c in names)
    total = time.perf_counter() - t0
    budget, comments = header(suite, args, docs, total)
    text = presets.dumps_toml(budget, tables, comments)
    from minitaxis import outputs

    try:  # each whole or not at all, never over a run's file (minitaxis.outputs)
        os.makedirs(os.path.dirname(os.path.abspath(args.presets)), exist_ok=True)
        outputs.write_document("--presets", args.presets, text)
        if args.json:
            outputs.write_document("--json", args.json, json.dumps(
                {"budget": budget, "total_s": total, "studies": docs}, indent=1,
                sort_keys=True))
    except (OSError, ValueError) as e:
        print("tune_all: error: %s" % one_line(e), file=sys.stderr)
        return 1
    sys.stderr.write("tune_all: %d controllers in %.0f s; presets in %s\n"
                     % (len(docs), total, args.presets))
    return 0


if __name__ == "__main__":
    sys.exit(main())
