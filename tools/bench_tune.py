#!/usr/bin/env python3
"""What a tuning trial costs, and where the batch engine pays (ratios, measured in one run).

Usage::

    python tools/bench_tune.py            # about a minute or two on a quiet core
    python tools/bench_tune.py --quick    # fewer sizes
    python tools/bench_tune.py --storage sqlite:///tune-all.db   # the protocol's trials

1. **Engine crossover**: one learner trial (the four thesis scenarios, 800 s runs,
   default settings) of 20 to 640 runs on the scalar and on the batch engine (best
   of 3 each, after a warm-up); the ratio scalar/batch per size. ``sim.tune.BATCH_MIN_RUNS`` should
   sit where the ratio passes 1.
2. **Trial time per controller** at the protocol's size (80 runs per trial).
3. **Growth**: wall time of ``minitaxis tune`` (run-tumble) for 10, 20, 40 trials
   (1 seed per start), for 1, 2, 4 seeds per start (10 trials), and for
   extremum-seeking (heavier trials) in process, with ``--workers 1`` and
   ``--workers 2`` (needs Dask), each as a ratio to the first of its group.
"""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis import controllers  # noqa: E402
from sim import tune  # noqa: E402
from sim.scenarios import NAMES  # noqa: E402

SPECS = [(n, {}) for n in NAMES]
LEARNER = controllers.DEFAULT
# The growth runs: the first baseline (settings not the learner's) that drives the motion
# primitives (run-and-tumble, the cheapest), and the first with an interval of its own
# (extremum seeking, the heaviest trials: 8,000 decisions a run).
LIGHT = next(c.name for c in controllers.CONTROLLERS if not c.plain and c.uses_motion)
HEAVY = next(c.name for c in controllers.CONTROLLERS if c.own_interval)


def _time(fn, repeat=1):
    """The shortest of ``repeat`` wall times of ``fn()`` (the least disturbed by other load)."""
    best = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        t = time.perf_counter() - t0
        best = t if best is None else min(best, t)
    return best


def crossover(sizes):
    print("## Engine crossover (learner, 4 scenarios, 800 s runs)\n")
    print("| runs per trial | scalar s | batch s | scalar / batch |")
    print("|---|---|---|---|")
    tune.simulate(LEARNER, {}, SPECS, 1, 100000, 800.0, "scalar")  # warm up both engines
    tune.simulate(LEARNER, {}, SPECS, 1, 100000, 800.0, "batch")
    for seeds in sizes:
        a = _time(lambda: tune.simulate(LEARNER, {}, SPECS, seeds, 100000, 800.0, "scalar"), 3)
        b = _time(lambda: tune.simulate(LEARNER, {}, SPECS, seeds, 100000, 800.0, "batch"), 3)
        print("| %d | %.2f | %.2f | %.2f |" % (20 * seeds, a, b, a / b))
        sys.stdout.flush()
    print("\n(sim.tune.BATCH_MIN_RUNS = %d)\n" % tune.BATCH_MIN_RUNS)


def per_controller(seeds=4):
    print("## One trial per controller (%d runs, scalar engine, code defaults)\n" % (20 * seeds))
    print("| controller | s per trial |")
    print("|---|---|")
    for c in controllers.NAMES:
        t = _time(lambda: tune.simulate(c, {}, SPECS, seeds, 100000, 800.0, "scalar"), 2)
        print("| %s | %.2f |" % (c, t))
        sys.stdout.flush()
    print()


def _tune(tmp, name, *extra):
    from minitaxis.cli import main

    argv = ["tune", "--controller", LIGHT, "--storage",
            "sqlite:///" + os.path.join(tmp, name + ".db"), "--format", "json"] + list(extra)
    if "--controller" in extra:  # the last --controller wins
        argv = argv[:1] + argv[3:]
    devnull = open(os.devnull, "w")
    old = sys.stdout
    sys.stdout = devnull
    try:
        t = _time(lambda: main(argv))
    finally:
        sys.stdout = old
        devnull.close()
    return t


def growth(quick):
    print("## Growth of `minitaxis tune` wall time (%s, 4 scenarios, 800 s runs)\n" % LIGHT)
    print("| what | wall s | ratio to the first |")
    print("|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        groups = [("trials", [("%d trials" % n, ["--trials", str(n), "--seeds", "1"])
                              for n in ((10, 20) if quick else (10, 20, 40))]),
                  ("seeds", [("%d seeds per start" % s, ["--trials", "10", "--seeds", str(s)])
                             for s in ((1, 2) if quick else (1, 2, 4))])]
        try:
            import distributed  # noqa: F401
            es = ["--controller", HEAVY, "--trials", "12", "--seeds", "2"]
            groups.append(("workers", [("%s, 12 trials, in process" % HEAVY, es)] + [
                ("%s, 12 trials, --workers %d" % (HEAVY, w), es + ["--workers", str(w)])
                for w in (1, 2)]))
        except ImportError:
            pass
        for gname, rows in groups:
            first = None
            for i, (label, extra) in enumerate(rows):
                t = _tune(tmp, "%s%d" % (gname, i), *extra)
                first = first or t
                print("| %s | %.2f | %.2f |" % (label, t, t / first))
                sys.stdout.flush()
    print()


def from_storage(url):
    """Per study of ``url`` (e.g. tools/tune_all.py's): simulation per trial, the gap
    between trials (ask, tell, storage), first 10 and last 10 trials, the whole span."""
    import statistics

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    print("## Trials of the studies in %s\n" % url)
    print("| study | trials | simulation s per trial (first 10 / last 10) | gap between "
          "trials s (first 10 / last 10) | span s |")
    print("|---|---|---|---|---|")
    for summary in optuna.get_all_study_summaries(url):
        study = optuna.load_study(study_name=summary.study_name, storage=url)
        ts = [t for t in study.trials if t.state.name == "COMPLETE"]
        if len(ts) < 2:
            continue
        sim = [t.user_attrs.get("seconds", 0.0) for t in ts]
        gaps = [(b.datetime_start - a.datetime_complete).total_seconds()
                for a, b in zip(ts, ts[1:])]
        span = (ts[-1].datetime_complete - ts[0].datetime_start).total_seconds()
        print("| %s | %d | %.2f (%.2f / %.2f) | %.3f (%.3f / %.3f) | %.0f |" % (
            summary.study_name, len(ts), statistics.fmean(sim), statistics.fmean(sim[:10]),
            statistics.fmean(sim[-10:]), statistics.fmean(gaps), statistics.fmean(gaps[:10]),
            statistics.fmean(gaps[-10:]), span))
    print()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer sizes")
    parser.add_argument("--storage", metavar="URL",
                        help="only summarise the trials of the studies in this storage (e.g. "
                             "sqlite:///tune-all.db after tools/tune_all.py)")
    args = parser.parse_args(argv)
    if args.storage:
        from_storage(args.storage)
        return 0
    crossover((1, 4, 16) if args.quick else (1, 2, 4, 8, 12, 16, 32))
    per_controller()
    growth(args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
