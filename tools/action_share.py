#!/usr/bin/env python3
"""Share of decisions choosing action 0, by how far the robot faced from the source.

Usage::

    minitaxis sim --seeds 20 --scenario gaussian-orientation --out study/
    python tools/action_share.py study/summary.json

Reads the pooled action bins that ``minitaxis sim --out`` writes per scenario
(``scenarios.NAME.action_bins``: decisions and action-0 choices per heading-error
bin, heading minus the bearing to the peak) and prints, per scenario, the
action-0 share of the decisions whose heading error lies within 30 deg and
beyond 120 deg of the source, beside the whole table's share.
"""

import json
import sys

NEAR_DEG = 30.0
FAR_DEG = 120.0


def share(bins: dict, keep) -> float:
    """Percent of the decisions in the bins whose centre's |error| passes ``keep``."""
    width = bins["width_deg"]
    centres = [-180.0 + (i + 0.5) * width for i in range(len(bins["n"]))]
    n = sum(c for x, c in zip(centres, bins["n"]) if keep(abs(x)))
    a0 = sum(a for x, a in zip(centres, bins["action0"]) if keep(abs(x)))
    return 100.0 * a0 / n if n else float("nan")


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args in (["-h"], ["--help"]):
        print(__doc__.strip())
        return 0
    if len(args) != 1:
        print("usage: python tools/action_share.py DIR/summary.json (of minitaxis sim --out DIR)",
              file=sys.stderr)
        return 2
    try:
        with open(args[0], encoding="utf-8") as f:
            scenarios = json.load(f)["scenarios"]
    except (OSError, ValueError, KeyError) as e:
        print("cannot read %r as a minitaxis sim summary.json: %s" % (args[0], e), file=sys.stderr)
        return 2
    print("%-22s %12s %14s %10s" % ("scenario", "within 30 deg", "beyond 120 deg", "all"))
    for name, desc in scenarios.items():
        bins = desc.get("action_bins")
        if not bins:
            continue
        print("%-22s %11.0f %% %13.0f %% %8.0f %%" % (
            name, share(bins, lambda e: e < NEAR_DEG), share(bins, lambda e: e > FAR_DEG),
            share(bins, lambda e: True)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
