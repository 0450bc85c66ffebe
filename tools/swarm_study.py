#!/usr/bin/env python3
"""RQ3, the swarm study: does sharing beat the decoy, by how much, and at what cost?

Usage::

    python tools/swarm_study.py --out rq3/                 # the study of docs/swarm.md
    python tools/swarm_study.py --out /tmp/q --trials 3 --eval-seeds 1 --robots 2   # a look

Cells: the learner (the thesis rule) at every team size of ``--robots``
(default 1, 2, 4, 8) with every sharing mode (a team of one shares nothing,
so N = 1 runs ``none`` only), and every team-only controller of the registry
(BEECLUST, the no-communication swarm baseline) at each size above one.

1. **Tuning**, the same budget for every cell: ``minitaxis tune --robots N
   --share MODE`` with ``--trials`` trials (default 50), each of ``--tune-seeds``
   runs (default 2) from each of the tuning room's 5 random start slots, 800 s,
   on the tuning seeds from 100000, every robot scored by the protocol's
   objective; ``best-reading`` also searches its rule's two settings
   (``epsilon_explore`` 0-0.6, ``stay_fraction`` 0.5-0.99, the stay-explore
   variant's ranges). Tuned in the tuning room only
   (``sim/data/rooms/decoy-window.toml``).
2. **Evaluation**: ``minitaxis compare --robots N --share MODE --config CELL.toml
   --presets none --seeds E`` (default E = 20: 100 runs per room) on the
   evaluation seeds from 0, in the tuning room and in the two held-out decoy rooms
   no cell was tuned on (``heldout/decoy-dim``, ``heldout/decoy-bright``).
3. **Tables** (Markdown, ``OUT/rq3.md`` and stdout): per room, per cell, the
   robots that ended at the target and at a decoy with Wilson 95 % intervals,
   the runs in which the first and the k-th robot arrived, the arrival medians,
   and the cost in messages and kB per robot-hour.

Every step writes its result under ``--out`` and is skipped when the result is
there already, so a run that stops continues where it stopped. Both steps run on
the batch swarm (``--engine batch``, the default: tuning evaluates several trials
per batch, as ``tune`` does for one robot) or on the scalar swarm engine
(``--engine scalar``). ``OUT/study.json`` records the budget (``--trials``,
``--tune-seeds``, ``--eval-seeds``, ``--duration``) and the engine: continuing with
others is refused, never mixed; every option is checked before anything is made.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis import controllers, files, outputs, sharing  # noqa: E402
from minitaxis.cli.options import (choice_option, duration_option, int_option,  # noqa: E402
                                   one_line, path_option)
from minitaxis.errors import BadParameter, UsageError  # noqa: E402

CLI = [sys.executable, "-c", "import sys; from minitaxis.cli import main; sys.exit(main())"]
ROOMS = os.path.join(ROOT, "sim", "data", "rooms")
TUNING_ROOM = os.path.join(ROOMS, "decoy-window.toml")
HELDOUT_ROOMS = (os.path.join(ROOMS, "heldout", "decoy-dim.toml"),
                 os.path.join(ROOMS, "heldout", "decoy-bright.toml"))
BEST_READING_SPACE = ("epsilon_explore=0:0.6", "stay_fraction=0.5:0.99")


def cells(robots):
    """``[(name, controller, N, mode)]``: the learner with every mode, the team-only ones."""
    out = []
    team_only = [c.name for c in controllers.CONTROLLERS if c.team_only]
    for n in robots:
        for mode in (sharing.MODES if n > 1 else (sharing.NONE,)):
            out.append(("%s-n%d-%s" % (controllers.DEFAULT, n, mode), controllers.DEFAULT, n,
                        mode))
        if n > 1:
            out += [("%s-n%d-%s" % (c, n, sharing.NONE), c, n, sharing.NONE) for c in team_only]
    return out


class Failed(Exception):
    """A step failed: one line; ``status`` 2 for a usage error, else 1."""

    def __init__(self, message, status=1):
        super().__init__(message)
        self.status = status


def _cli(argv, log):
    t0 = time.perf_counter()
    proc = subprocess.run(CLI + [str(a) for a in argv], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, cwd=str(ROOT))
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise Failed("%s failed with exit status %d" % (" ".join(map(str, argv[:3])),
                                                        proc.returncode),
                     2 if proc.returncode == 2 else 1)
    return proc.stdout, time.perf_counter() - t0


def tune(cell, args, log):
    """Tune one cell (skipped when its settings file exists); the file's path."""
    name, controller, n, mode = cell
    path = os.path.join(args.out, "cells", name + ".toml")
    if os.path.exists(path):
        return path
    argv = ["tune", "--controller", controller, "--room", TUNING_ROOM, "--robots", n,
            "--share", mode, "--trials", args.trials, "--seeds", args.tune_seeds,
            "--duration", args.duration, "--storage",
            "sqlite:///" + os.path.join(os.path.abspath(args.out), "tune.db"),
            "--study", name, "--out", path, "--format", "json", "--engine", args.engine]
    if mode == sharing.BEST_READING:
        for dim in BEST_READING_SPACE:
            argv += ["--space", dim]
    out, took = _cli(argv, log)
    doc = json.loads(out)
    log.write("tune %s: %d trials, best %.4f, %.0f s\n" % (name, doc["trials_complete"],
                                                          doc["best"]["score"], took))
    log.flush()
    return path


def evaluate(cell, config, args, log):
    """The evaluation of one cell (skipped when done): its ``compare --format json``."""
    name, controller, n, mode = cell
    path = os.path.join(args.out, "eval", name + ".json")
    if not os.path.exists(path):
        argv = ["compare", "--controller", controller, "--robots", n, "--share", mode,
                "--config", config, "--presets", "none", "--seeds", args.eval_seeds,
                "--duration", args.duration, "--room", TUNING_ROOM, "--format", "json",
                "--engine", args.engine]
        for room in HELDOUT_ROOMS:
            argv += ["--room", room]
        out, took = _cli(argv, log)
        outputs.write_document("--out", path, out)  # whole or not at all: a resume reads it
        log.write("evaluate %s: %.0f s\n" % (name, took))
        log.flush()
    try:
        return files.load_json(path, "evaluation", limit=64 * files.MAX_FILE_BYTES)
    except BadParameter as e:
        raise Failed("%s; remove it to evaluate the cell again" % e, 2)


def _pct(k, n, ci):
    return "%d/%d [%.0f-%.0f %%]" % (k, n, 100 * ci[0], 100 * ci[1])


def _t(v):
    return "n.r." if v is None else "%.0f s" % v


def tables(results, args):
    """The Markdown tables, one per room."""
    rooms = list(next(iter(results.values()))["summary"])
    lines = []
    for room in rooms:
        lines += ["", "**%s** (%s runs per cell, %s s; evaluation seeds 0 on)"
                  % (room, int(args.eval_seeds) * 5, args.duration), "",
                  "| cell | robots at the target at the end | at a decoy | first robot "
                  "reached | k = ceil(N/2) reached | first arrival | k-th arrival | messages "
                  "/ robot-h | kB / robot-h |", "|---|---|---|---|---|---|---|---|---|"]
        for (name, controller, n, mode), doc in results.items():
            s = doc["summary"][room][controller]
            lines.append("| %s, N = %d, %s | %s | %s | %s | %s | %s | %s | %.0f | %.1f |" % (
                controller, n, mode, _pct(s["at_target_end"], s["robot_runs"], s["at_target_ci"]),
                _pct(s["at_decoy_end"], s["robot_runs"], s["at_decoy_ci"]),
                _pct(s["first_reached"], s["runs"], s["first_reached_ci"]),
                _pct(s["k_reached"], s["runs"], s["k_reached_ci"]),
                _t(s["first_arrival_median_s"]), _t(s["k_arrival_median_s"]),
                s["messages_per_robot_hour"], s["bytes_per_robot_hour"] / 1000.0))
    return "\n".join(lines) + "\n"


MANIFEST = "study.json"
"""The options a study directory was made with (``--out``): a resume with others is refused."""


def check(args):
    """``(team sizes, {option: value})`` of the options, each checked as ``tune`` and
    ``compare`` check it; UsageError (one line) on a bad one, before anything is made."""
    from sim.swarm import check_robots
    from sim.tune import default_space

    robots = []
    for text in args.robots.split(","):
        n = int_option("--robots", text.strip(), 1)
        try:
            check_robots(n)
        except BadParameter as e:
            raise UsageError("--robots %r: %s" % (args.robots, e))
        if n not in robots:
            robots.append(n)
    options = {"trials": int_option("--trials", args.trials, 1),
               "tune_seeds": int_option("--tune-seeds", args.tune_seeds, 1),
               "eval_seeds": int_option("--eval-seeds", args.eval_seeds, 1),
               "duration": duration_option("--duration", args.duration,
                                           default_space(controllers.DEFAULT)["interval"].low),
               "engine": choice_option("--engine", args.engine, ("batch", "scalar"))}
    return robots, options


def start(out, options):
    """Make the study directory ``out`` (``cells/``, ``eval/``) or check that the one there
    was made with ``options`` (its :data:`MANIFEST`): a study continued with another budget
    would mix its cells silently. UsageError (one line) otherwise; nothing is made then."""
    path_option("--out", out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise UsageError("--out %r is not a directory: expected the study's directory"
                         % (out,))
    manifest = os.path.join(out, MANIFEST)
    if os.path.exists(manifest):
        made = files.load_json(manifest, "study manifest")
        diff = [k for k in options if not isinstance(made, dict) or made.get(k) != options[k]]
        if diff:
            raise UsageError("--out %r holds a study made with other options: %s; choose "
                             "another --out, or the same options" % (out, ", ".join(
                                 "--%s %s (this run: %s)" % (k.replace("_", "-"),
                                                             made.get(k) if isinstance(made, dict)
                                                             else "?", options[k])
                                 for k in diff)))
    elif any(os.listdir(os.path.join(out, sub)) for sub in ("cells", "eval")
             if os.path.isdir(os.path.join(out, sub))):
        raise UsageError("--out %r holds results without %s (its options unknown): choose "
                         "another --out" % (out, MANIFEST))
    for sub in ("cells", "eval"):
        os.makedirs(os.path.join(out, sub), exist_ok=True)
    if not os.path.exists(manifest):
        outputs.write_document("--out", manifest, json.dumps(options, sort_keys=True) + "\n")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="the study's directory (resumable)")
    parser.add_argument("--robots", default="1,2,4,8", help="team sizes (1,2,4,8)")
    parser.add_argument("--trials", default="50", help="tuning trials per cell (50)")
    parser.add_argument("--tune-seeds", default="2", help="runs per start slot per trial (2)")
    parser.add_argument("--eval-seeds", default="20", help="evaluation runs per start slot (20)")
    parser.add_argument("--duration", default="800", help="run length, s (800)")
    parser.add_argument("--engine", default="batch",
                        help="batch (default: the batch swarm, several trials per batch) or "
                             "scalar (the reference swarm engine, one run at a time)")
    args = parser.parse_args(argv)
    try:
        robots, options = check(args)
        start(args.out, options)
    except (UsageError, BadParameter) as e:
        print("swarm_study: error: %s" % one_line(e), file=sys.stderr)
        return 2
    log = sys.stderr
    t0 = time.perf_counter()
    results = {}
    try:
        for cell in cells(robots):
            results[cell] = evaluate(cell, tune(cell, args, log), args, log)
        text = tables(results, args)
        outputs.write_document("--out", os.path.join(args.out, "rq3.md"), text)
    except Failed as e:
        print("swarm_study: error: %s" % one_line(e), file=sys.stderr)
        return e.status
    except (OSError, ValueError) as e:
        print("swarm_study: error: %s" % one_line(e), file=sys.stderr)
        return 1
    sys.stdout.write(text)
    log.write("swarm_study: %d cells in %.0f s\n" % (len(results), time.perf_counter() - t0))
    return 0


if __name__ == "__main__":
    sys.exit(main())
