#!/usr/bin/env python3
"""The recorded tuning protocol behind the shipped presets: the same budget for every controller.

Usage::

    python tools/tune_all.py                       # the protocol; writes sim/data/presets.toml
    python tools/tune_all.py --trials 5 --seeds 1 --presets /tmp/p.toml   # a quick look

For every controller of ``minitaxis compare`` (the learner with the thesis rule,
its four variants and the four baselines) it runs ``minitaxis tune`` with the
same budget: ``--trials`` trials, each on the four thesis scenarios from each
start ``--seeds`` times, on the tuning seeds from ``--seed`` (default 100000;
the study's evaluation seeds start at 0), 800 s runs, Optuna's TPE seeded from
``--seed`` (as ``minitaxis tune`` seeds it), each study in one process, so the same
command gives the same presets (``--jobs N`` runs N studies at once, the machine's cores
by default: the studies are independent, so their results do not depend on it). ``--engine batch`` (the default where numpy is installed)
evaluates several trials per batch of the vectorised engine, as ``minitaxis tune``
does (the number per batch is recorded in each study); ``--engine scalar`` runs
the reference engine, one trial at a time. Each controller's study lives in
``--storage`` (one study per controller): rerunning continues where it stopped.

The presets file holds the budget and the time each study took at its top,
then one table per controller with the tuned settings (in the controller's own
names); ``minitaxis compare`` uses them by default (``--presets none``: the
code defaults).
"""

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis import controllers  # noqa: E402
from sim import compare, presets  # noqa: E402

PROTOCOL_TRIALS = 100  # the budget the shipped presets were tuned with (their header)
CLI = [sys.executable, "-c", "import sys; from minitaxis.cli import main; sys.exit(main())"]


def tune_one(controller, args, log):
    """Run ``minitaxis tune`` for ``controller``; its JSON document."""
    argv = ["tune", "--controller", controller, "--trials", str(args.trials),
            "--seeds", str(args.seeds), "--seed", str(args.seed), "--duration",
            str(args.duration), "--storage", args.storage, "--study", controller,
            "--format", "json", "--engine", args.engine]
    t0 = time.perf_counter()
    proc = subprocess.run(CLI + argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, cwd=str(ROOT))
    took = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise SystemExit("tune_all: %s failed with exit status %d" % (controller,
                                                                      proc.returncode))
    doc = json.loads(proc.stdout)
    doc["wall_s"] = took
    log.write("%s: %d trials, best score %.4f, %.0f s\n" % (
        controller, doc["trials_complete"], doc["best"]["score"], took))
    log.flush()
    return doc


def default_jobs():
    """The machine's cores (the studies are independent processes)."""
    return max(1, os.cpu_count() or 1)


def build_parser():
    """The options; their defaults are the protocol that wrote the shipped presets."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=PROTOCOL_TRIALS,
                        help="trials per controller (%d, the shipped presets' budget)"
                        % PROTOCOL_TRIALS)
    parser.add_argument("--seeds", type=int, default=4,
                        help="runs per start per trial (4: 80 runs per trial)")
    parser.add_argument("--seed", type=int, default=100000, help="first tuning seed (100000)")
    parser.add_argument("--duration", type=float, default=800.0, help="run length s (800)")
    parser.add_argument("--storage", default="sqlite:///tune-all.db",
                        help="Optuna storage of the studies (sqlite:///tune-all.db)")
    parser.add_argument("--presets", default=presets.PRESETS_PATH,
                        help="presets file to write (default the package's)")
    parser.add_argument("--json", metavar="FILE", help="also write every study's result")
    parser.add_argument("--controller", action="append", default=[],
                        help="only these controllers (default: all of compare)")
    parser.add_argument("--jobs", type=int, default=default_jobs(),
                        help="studies run at once, each in its own process (default %d: the "
                             "machine's cores); the studies do not depend on it"
                             % default_jobs())
    parser.add_argument("--engine", choices=("scalar", "batch"), default=compare.default_engine(),
                        help="the engine of every study (default %s: batch where numpy is "
                             "installed)" % compare.default_engine())
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error("--jobs %d is invalid: expected an integer >= 1" % args.jobs)
    names = args.controller or list(controllers.NAMES)
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=min(args.jobs, len(names))) as pool:
        futures = [(c, pool.submit(tune_one, c, args, sys.stderr)) for c in names]
        docs = dict((c, f.result()) for c, f in futures)
    total = time.perf_counter() - t0
    budget = {"trials": args.trials, "seeds_per_start": args.seeds, "tuning_seed": args.seed,
              "duration_s": args.duration, "scenarios": "the four thesis scenarios",
              "engine": args.engine,
              "sampler": "Optuna TPE, seeded, %s" % (
                  "one trial at a time" if args.engine == "scalar" else
                  "k trials per batch (constant liar), k in each study")}
    comments = ["Tuned presets of minitaxis compare (code defaults <- variant <- preset <- "
                "--config/--param).",
                "Written by: python tools/tune_all.py --trials %d --seeds %d --seed %d "
                "--duration %g --engine %s --jobs %d" % (args.trials, args.seeds, args.seed,
                                                         args.duration, args.engine, args.jobs),
                "Budget per controller: %d trials x %d runs (4 scenarios x 5 starts x %d "
                "seeds), tuning seeds %d+." % (args.trials, 20 * args.seeds, args.seeds,
                                               args.seed),
                "Time: %.0f s in all; per controller: %s." % (total, ", ".join(
                    "%s %.0f s" % (c, d["wall_s"]) for c, d in docs.items())),
                "Best score per controller: %s." % ", ".join(
                    "%s %.4f" % (c, d["best"]["score"]) for c, d in docs.items())]
    tables = dict((c, d["best"]["tuned"]) for c, d in docs.items())
    text = presets.dumps_toml(budget, tables, comments)
    os.makedirs(os.path.dirname(os.path.abspath(args.presets)), exist_ok=True)
    with open(args.presets, "w", encoding="utf-8") as f:
        f.write(text)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"budget": budget, "total_s": total, "studies": docs}, f, indent=1,
                      sort_keys=True)
    sys.stderr.write("tune_all: %d controllers in %.0f s; presets in %s\n"
                     % (len(docs), total, args.presets))
    return 0


if __name__ == "__main__":
    sys.exit(main())
