#!/usr/bin/env python3
"""The held-out study: every controller, tuned presets, on conditions no controller was tuned on.

Usage::

    python tools/heldout.py                 # 200 runs per cell (--seeds 40), all conditions
    python tools/heldout.py --seeds 4       # a quick look

Each condition is one ``minitaxis compare`` command (printed above its table),
with the shipped presets and the evaluation seeds (``--seed 0``); the tuning
never saw these settings. The conditions' runs go to the engine together (on the
batch engine a run does not depend on which runs share its batch, so each table
is the one its command prints, and the conditions share the decision slots). The table shows per controller and scenario: reached
n/N, the arrival median over all runs (``n.r.`` when more than half never
arrived) and the median retention of the runs that arrived.
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis.controllers import NAMES  # noqa: E402

OPEN = ["--scenario", "gaussian-orientation", "--scenario", "gaussian-position",
        "--scenario", "light-profile"]
LAMP = ["--scenario", "angled-lamp"]
GAUSS = ["--scenario", "gaussian-orientation", "--scenario", "gaussian-position"]

# (condition, its settings as compare options)
CONDITIONS = (
    ("noise x3 (field noise 0.1 -> 0.3)", OPEN + ["--param", "noise=0.3"]),
    ("noise x3 (lamp sensor noise 2 -> 6 counts)", LAMP + ["--param", "sensor_noise=6"]),
    ("source moved to (5, 2) (starts 2.8-7.1 m away)",
     OPEN + ["--param", "peak_x=5", "--param", "peak_y=2"]),
    ("bright spot moved to (3, 4)", LAMP + ["--param", "peak_x=3", "--param", "peak_y=4"]),
    ("flatter field (decay 0.5 -> 0.25)", GAUSS + ["--param", "decay=0.25"]),
    ("flatter lamp (spreads x1.6)", LAMP + ["--param", "spread_far=4", "--param",
                                            "spread_near=1.3", "--param", "spread_across=1.9"]),
)


def _cell(s):
    arrival = "n.r." if s["arrival_median_s"] is None else "%.0f s" % s["arrival_median_s"]
    ret = "-" if s["retention_median"] is None else "%.0f %%" % (100 * s["retention_median"])
    return "%d/%d, %s, %s" % (s["reached"], s["runs"], arrival, ret)


def _compare_argv(options, seeds, engine):
    return ["compare", "--seeds", str(seeds), "--format", "json", "--bootstrap", "1",
            "--engine", engine] + options


def plan(options, seeds, engine):
    """``(runs, scenarios, controllers, used)`` of one condition's ``minitaxis compare``."""
    from minitaxis.cli import build_parser
    from minitaxis.cli.compare_cmd import build

    return build(build_parser().parse_args(_compare_argv(options, seeds, engine)))


def table(condition, options, seeds, summary, engine="batch"):
    """The markdown table of one condition."""
    from sim.compare import default_engine

    shown = ["minitaxis compare --seeds %d" % seeds] + (
        [] if engine == default_engine() else ["--engine", engine]) + options
    lines = ["**%s**: `%s`" % (condition, " ".join(shown)), ""]
    scenarios = list(summary)
    lines.append("| controller | %s |" % " | ".join(scenarios))
    lines.append("|---|%s" % ("---|" * len(scenarios)))
    for c in [c for c in NAMES if c in summary[scenarios[0]]]:
        lines.append("| %s | %s |" % (c, " | ".join(_cell(summary[s][c]) for s in scenarios)))
    return "\n".join(lines) + "\n"


def run_all(conditions, seeds, engine):
    """Every condition's summary, the runs of all of them on the engine at once."""
    from minitaxis.cli.options import UsageError
    from sim import compare
    from sim.engine import get_engine

    plans = []
    for condition, options in conditions:
        try:
            plans.append(plan(options, seeds, engine))
        except UsageError as e:
            raise SystemExit("heldout: %s: %s" % (condition, e))
    runs = [r for p in plans for r in p[0]]
    # the conditions share scenario names with different settings: every engine (the
    # scalar one too) builds each run's room from its job
    results = compare.run_comparison(runs, {}, engine=get_engine(engine))
    out = []
    at = 0
    for (runs_c, scens, controllers, used) in plans:
        mine = results[at:at + len(runs_c)]
        at += len(runs_c)
        out.append(compare.summaries(mine, controllers, list(scens), used["seed"],
                                     used["bootstrap"]))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=40, help="runs per start (40: 200 per cell)")
    from sim.compare import default_engine

    parser.add_argument("--engine", choices=("scalar", "batch"), default=default_engine(),
                        help="the engine of every condition (default %s: batch where numpy is "
                             "installed)" % default_engine())
    args = parser.parse_args(argv)
    print("(cells: reached, arrival median over all runs, median retention of the runs that "
          "arrived)\n")
    summaries = run_all(CONDITIONS, args.seeds, args.engine)
    for (condition, options), summary in zip(CONDITIONS, summaries):
        print(table(condition, options, args.seeds, summary, args.engine))
    return 0


if __name__ == "__main__":
    sys.exit(main())
