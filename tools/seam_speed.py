"""Learner.step now against Learner.step at an earlier commit, timed in one run.

    python tools/seam_speed.py                # against 9275a64 (before the variant seam)
    python tools/seam_speed.py --base HEAD~3 --repeats 61

The earlier ``minitaxis/learner.py`` is read with ``git show BASE:...`` and
loaded beside the current one (both use the current ``Params``); both step
through the same 1,000 varied readings with the same random stream,
interleaved, for the defaults and two variant settings. Prints the median
ns per decision of each and the ratio old/new (above 1: the current code is
faster). Exit status 0, 2 if git cannot read the base.
"""

import argparse
import importlib.util
import random
import statistics
import subprocess
import sys
import tempfile
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from minitaxis import Learner, Params  # noqa: E402

SETTINGS = (("defaults", {}), ("filter_window=3, decay", {"filter_window": 3,
                                                          "epsilon_schedule": "decay"}),
            ("stay-explore", {"epsilon_schedule": "stay-explore"}))


def load_old(base):
    text = subprocess.run(["git", "-C", str(ROOT), "show", "%s:minitaxis/learner.py" % base],
                          capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp()) / "old_learner.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("old_learner", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.Learner


def runner(cls, params, readings):
    step = cls(params, rng=random.Random(5).random).step

    def run():
        for x in readings:
            step(x)
    run()  # warm-up
    return run


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", default="9275a64", help="git revision to compare with")
    parser.add_argument("--repeats", type=int, default=41, help="timed repeats (median)")
    args = parser.parse_args(argv)
    try:
        old = load_old(args.base)
    except (subprocess.CalledProcessError, OSError) as e:
        sys.stderr.write("seam_speed: cannot read %s: %s\n" % (args.base, e))
        return 2
    rnd = random.Random(7)
    readings = [50.0 + 30.0 * rnd.random() * (1 if k % 97 < 60 else -1) + (k % 13)
                for k in range(1000)]
    print("%-24s %12s %12s %9s" % ("setting", "old ns", "new ns", "old/new"))
    for name, kwargs in SETTINGS:
        params = Params(**kwargs)
        run_old, run_new = runner(old, params, readings), runner(Learner, params, readings)
        t_old, t_new = [], []
        for _ in range(args.repeats):
            t_old.append(timeit.timeit(run_old, number=5))
            t_new.append(timeit.timeit(run_new, number=5))
        a, b = statistics.median(t_old), statistics.median(t_new)
        print("%-24s %12.0f %12.0f %9.3f" % (name, a / 5000 * 1e9, b / 5000 * 1e9, a / b))
    return 0


if __name__ == "__main__":
    sys.exit(main())
