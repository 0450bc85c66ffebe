"""Learner.step now against Learner.step at an earlier commit, timed in one run.

    python tools/seam_speed.py                # against 9275a64 (before the variant seam)
    python tools/seam_speed.py --base HEAD~3 --repeats 61

The core package at BASE (``minitaxis/``, read with ``git archive``) is loaded
beside the current one under the name ``minitaxis_base`` (its own imports
renamed to match), so the earlier learner runs with its own ``Params`` and
helpers whatever moved since; both step through the same 1,000 varied readings
with the same random stream, interleaved, for the defaults and two variant
settings. Prints the median ns per decision of each and the ratio old/new
(above 1: the current code is faster). Exit status 0, 2 if git cannot read the
base.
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
    """``(Learner, Params)`` of the core package at git revision ``base``."""
    import io
    import re
    import tarfile

    data = subprocess.run(["git", "-C", str(ROOT), "archive", base, "minitaxis"],
                          capture_output=True, check=True).stdout
    tmp = Path(tempfile.mkdtemp())
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        for member in tar.getmembers():
            if member.isfile() and member.name.endswith(".py"):
                rel = member.name.replace("minitaxis/", "minitaxis_base/", 1)
                text = tar.extractfile(member).read().decode("utf-8")
                text = re.sub(r"\bminitaxis\b(?=[. ])", "minitaxis_base", text)
                (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
                (tmp / rel).write_text(text)
    sys.path.insert(0, str(tmp))
    learner = importlib.import_module("minitaxis_base.learner")
    params = importlib.import_module("minitaxis_base.params")
    return learner.Learner, params.Params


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
        old, old_params = load_old(args.base)
    except (subprocess.CalledProcessError, OSError) as e:
        sys.stderr.write("seam_speed: cannot read %s: %s\n" % (args.base, e))
        return 2
    rnd = random.Random(7)
    readings = [50.0 + 30.0 * rnd.random() * (1 if k % 97 < 60 else -1) + (k % 13)
                for k in range(1000)]
    print("%-24s %12s %12s %9s" % ("setting", "old ns", "new ns", "old/new"))
    for name, kwargs in SETTINGS:
        run_old = runner(old, old_params(**kwargs), readings)
        run_new = runner(Learner, Params(**kwargs), readings)
        t_old, t_new = [], []
        for _ in range(args.repeats):
            t_old.append(timeit.timeit(run_old, number=5))
            t_new.append(timeit.timeit(run_new, number=5))
        a, b = statistics.median(t_old), statistics.median(t_new)
        print("%-24s %12.0f %12.0f %9.3f" % (name, a / 5000 * 1e9, b / 5000 * 1e9, a / b))
    return 0


if __name__ == "__main__":
    sys.exit(main())
