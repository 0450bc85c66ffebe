#!/usr/bin/env python3
"""The held-out study: every controller, tuned presets, on conditions no controller was tuned on.

Usage::

    python tools/heldout.py                 # 200 runs per cell (--seeds 40), all conditions
    python tools/heldout.py --seeds 4       # a quick look

Each condition is one ``minitaxis compare`` command (printed above its table),
with the shipped presets and the evaluation seeds (``--seed 0``); the tuning
never saw these settings. The table shows per controller and scenario: reached
n/N, the arrival median over all runs (``n.r.`` when more than half never
arrived) and the median retention of the runs that arrived.
"""

import argparse
import io
import json
import sys
from contextlib import redirect_stdout
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis.cli import main as cli_main  # noqa: E402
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


def run(condition, options, seeds):
    argv = ["compare", "--seeds", str(seeds), "--format", "json", "--bootstrap", "1"] + options
    buf = io.StringIO()
    with redirect_stdout(buf):
        status = cli_main(argv)
    if status != 0:
        raise SystemExit("heldout: %s failed (exit %d)" % (" ".join(argv), status))
    summary = json.loads(buf.getvalue())["summary"]
    shown = ["minitaxis compare --seeds %d" % seeds] + options
    print("**%s**: `%s`\n" % (condition, " ".join(shown)))
    scenarios = list(summary)
    print("| controller | %s |" % " | ".join(scenarios))
    print("|---|%s" % ("---|" * len(scenarios)))
    for c in [c for c in NAMES if c in summary[scenarios[0]]]:
        print("| %s | %s |" % (c, " | ".join(_cell(summary[s][c]) for s in scenarios)))
    print()
    sys.stdout.flush()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=40, help="runs per start (40: 200 per cell)")
    args = parser.parse_args(argv)
    print("(cells: reached, arrival median over all runs, median retention of the runs that "
          "arrived)\n")
    for condition, options in CONDITIONS:
        run(condition, options, args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
