#!/usr/bin/env python3
"""What ``minitaxis run --bag`` costs per decision, beside the log row it accompanies.

Usage::

    python tools/bench_bag.py [--dir DIR] [--decisions N]

Writes N decisions (odometry, reading, command, decision: what a Create 3 run
records) into a bag in DIR with :class:`hal.ros2.bag.BagRecorder`, once with
every decision fsynced (what ``run --bag`` does: a crash or a power cut loses
at most that decision) and once only written, and, as the reference measured
in the same run, N fsynced log rows (``minitaxis.trace.CsvTrace(sync=True)``,
what ``run --log`` does). Prints the median and mean time per decision of
each and the ratios to the log row. Use the disk the robot records to (a
tmpfs such as /tmp makes fsync free). Needs the bag extra (rosbags).
"""

import argparse
import os
import statistics
import sys
import tempfile
import time
import types

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from hal.ros2 import bag, messages  # noqa: E402
from minitaxis.trace import CsvTrace  # noqa: E402


def _controller(k):
    return types.SimpleNamespace(phase=k % 2, state=k % 4, action=(k // 3) % 2,
                                 reward=-0.5 ** (k % 7))


def bag_times(directory, n, sync):
    path = os.path.join(directory, "bench-bag-%s" % ("sync" if sync else "write"))
    rec = bag.BagRecorder(path, odom="/odom", sync=sync)
    times = []
    for k in range(n):
        odom = messages.Odom(None, 0.01 * k, 0.02 * k, 0.001 * k, 0.2, 0.1)
        start = time.perf_counter()
        rec.decision(0.5 * k, 100.0 + k % 13, _controller(k), None, odom, (0.2, 0.1))
        times.append(time.perf_counter() - start)
    rec.close()
    return times


def log_times(directory, n):
    pose = types.SimpleNamespace(pose=lambda: (1.0, 2.0, 0.5))
    times = []
    with open(os.path.join(directory, "bench-log.csv"), "w") as f:
        trace = CsvTrace(f, pose=pose, sync=True)
        for k in range(n):
            start = time.perf_counter()
            trace(0.5 * k, 100.0 + k % 13, _controller(k), None)
            times.append(time.perf_counter() - start)
    return times


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dir", default=".", help="where to write (default: here)")
    parser.add_argument("--decisions", type=int, default=300, help="decisions (default 300)")
    args = parser.parse_args(argv)
    if args.decisions < 10:
        parser.error("--decisions must be >= 10")
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        rows = [("log row, fsynced (reference)", log_times(tmp, args.decisions)),
                ("bag decision, fsynced (run --bag)", bag_times(tmp, args.decisions, True)),
                ("bag decision, written only", bag_times(tmp, args.decisions, False))]
    ref = statistics.median(rows[0][1])
    print("%-36s %12s %12s %10s" % ("per decision", "median ms", "mean ms", "x log row"))
    for name, times in rows:
        med = statistics.median(times)
        print("%-36s %12.3f %12.3f %10.2f" % (name, 1e3 * med, 1e3 * statistics.fmean(times),
                                             med / ref))
    print("%d decisions each, in %s" % (args.decisions, os.path.abspath(args.dir)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
