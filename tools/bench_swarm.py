#!/usr/bin/env python3
"""The swarm on the batch engine beside the scalar swarm engine: the same several-robot runs
on both, in one process, one after the other; the ratio of their times and what each run's
robots reached (the two agree in distribution, not run for run).

Usage::

    python tools/bench_swarm.py                       # 200 runs of 4 robots, 300 s, decoy-window
    python tools/bench_swarm.py --runs 50 --robots 8 --duration 800
    python tools/bench_swarm.py --share q-average --runs 400      # a sharing mode
    python tools/bench_swarm.py --controller beeclust             # BEECLUST
"""

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis import controllers  # noqa: E402
from sim.batch_swarm import run_swarm_jobs as batch_swarm  # noqa: E402
from sim.engine import Job  # noqa: E402
from sim.swarm import SwarmJob, run_swarm_jobs as scalar_swarm  # noqa: E402

ROOM = os.path.join(ROOT, "sim", "data", "rooms", "decoy-window.toml")


def _share(rows, key):
    n = sum(r["n_robots"] for r in rows)
    return sum(r[key] for r in rows) / n


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=200, help="several-robot runs (200)")
    parser.add_argument("--robots", type=int, default=4, help="robots a run (4)")
    parser.add_argument("--duration", type=float, default=300.0, help="run length, s (300)")
    parser.add_argument("--room", default=ROOM, help="room file (decoy-window)")
    parser.add_argument("--share", default="none", help="sharing mode (none)")
    parser.add_argument("--controller", default="learner", help="controller (learner)")
    args = parser.parse_args(argv)
    name = Path(args.room).stem
    interval = controllers.get(args.controller).interval()  # its own, else the loop's
    sjobs = [SwarmJob(Job(name, start_index=i % 5, seed=i, duration_s=args.duration,
                          interval_s=interval, scenario_settings={"room": args.room},
                          controller=args.controller),
                      robots=args.robots, share=args.share)
             for i in range(args.runs)]
    times = {}
    for label, engine in (("scalar", scalar_swarm), ("batch", batch_swarm)):
        t0 = time.perf_counter()
        rows = engine(sjobs)
        times[label] = time.perf_counter() - t0
        contacts = sum(x["contacts"] for r in rows for x in r["robots"]) / (
            args.runs * args.robots)
        messages = sum(r["messages"] for r in rows) / args.runs
        print("%-6s %8.2f s  robots at the target %.3f, at a decoy %.3f, contacts per robot "
              "%.1f, messages per run %.0f" % (label, times[label], _share(rows, "at_target_end"),
                                               _share(rows, "at_decoy_end"), contacts, messages))
    print("batch / scalar time: %.2f (%d runs of %d robots, %g s, %s, %s, share %s; CPython %s)"
          % (times["batch"] / times["scalar"], args.runs, args.robots, args.duration, name,
             args.controller, args.share, sys.version.split()[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
