#!/usr/bin/env python3
"""What surviving a power cut costs ``minitaxis run`` per decision: fsync of each log row.

Usage::

    python tools/bench_fsync.py [--dir DIR] [--decisions N]

Runs the recorder of ``minitaxis run`` (one log row, the snapshot of the
learner and its two random streams, a checkpoint every 10 decisions) after
real learner decisions, twice on the same readings: with every row fsynced
(what ``run`` does) and with rows only flushed (what survives SIGKILL but not
a power cut). Both write to files in ``DIR`` (default: the current directory;
use the disk the robot logs to: a tmpfs such as /tmp makes fsync free).
Prints the median and mean time per decision of each and their ratios,
measured in the same run.
"""

import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from minitaxis import checkpoint, seeding  # noqa: E402
from minitaxis.session import Recorder  # noqa: E402
from minitaxis.cli.signals import StopOnSignal  # noqa: E402
from minitaxis.learner import Learner  # noqa: E402
from minitaxis.loop import LearnerController  # noqa: E402
from minitaxis.motion import Motion  # noqa: E402
from minitaxis.params import Params  # noqa: E402
from minitaxis.trace import CsvTrace  # noqa: E402


def per_decision(directory, decisions, sync):
    """Seconds per decision (each one: learner step, log row, snapshot, periodic save)."""
    streams = {"learner": seeding.stream(0, "learner"), "motion": seeding.stream(0, "motion")}
    learner = Learner(Params(), rng=streams["learner"].random)
    controller = LearnerController(learner, Motion(rng=streams["motion"].random))
    run = {"seed": 0, "interval": 0.1, "controller": "learner",
           "settings": Params().to_dict(), "motion": Motion().to_dict()}
    log_path = os.path.join(directory, "bench-%s.csv" % ("sync" if sync else "flush"))
    ck_path = os.path.join(directory, "bench-%s.json" % ("sync" if sync else "flush"))
    times = []
    with open(log_path, "w") as f:
        trace = CsvTrace(f, sync=sync)

        def snapshot(t, decisions):
            return checkpoint.make(run, learner, streams, decisions, t, "periodic",
                                   {"path": log_path, "rows": trace.rows})

        def save(data, reason):
            checkpoint.save(ck_path, dict(data, reason=reason))

        recorder = Recorder(StopOnSignal(), [trace], snapshot, save, 10, 0.0, 0)
        for k in range(decisions):
            reading = 10.0 + (k * 7919 % 101)
            start = time.perf_counter()
            controller.act(reading)
            recorder(k * 0.1, reading, controller, None)
            times.append(time.perf_counter() - start)
    for path in (log_path, ck_path):
        os.unlink(path)
    return statistics.median(times), statistics.mean(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dir", default=".", help="where to write (default: .)")
    parser.add_argument("--decisions", type=int, default=400, help="decisions per variant")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(dir=args.dir, prefix=".bench-fsync-") as d:
        flushed = per_decision(d, args.decisions, sync=False)
        synced = per_decision(d, args.decisions, sync=True)
    print("%-40s %10s %7s %10s %7s" % ("per decision (%d decisions)" % args.decisions,
                                         "median", "ratio", "mean", "ratio"))
    for label, (median, mean) in (("log row flushed (survives SIGKILL)", flushed),
                                  ("log row fsynced (survives a power cut)", synced)):
        print("%-40s %7.3f ms %7.2f %7.3f ms %7.2f" % (label, median * 1e3, median / flushed[0],
                                                       mean * 1e3, mean / flushed[1]))
    print("(the mean includes the checkpoint saved every 10 decisions, fsynced in both)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
