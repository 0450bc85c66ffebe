#!/usr/bin/env python3
"""Choose the default parameters by measurement: a small, staged sweep.

Usage::

    python tools/sweep.py              # the sweep behind the defaults (~2-4 min, one core)
    python tools/sweep.py --quick      # a smaller grid, for a look (~30 s)
    python tools/sweep.py --json FILE  # also write every measurement as JSON

Everything runs the real simulator (``sim.engine.run``: the core's learner and
``run_loop`` in the simulated world), one process, so it stays within one core.

Stages (each prints a markdown table):

1. **Screen** on ``gaussian-orientation``: a grid over the decision interval,
   the passive turn rate and the two Markov switch probabilities (the
   parameters the issue's exploration found to matter most), 4 seeded runs
   per start (20 runs), learner settings otherwise at the thesis-like
   ``epsilon = 0.05``, ``learning_rate = 0.1``, ``discount = 0.1``.
2. **Refine**: the best 3 of stage 1 crossed with epsilon, active speed and
   (learning rate, discount), same runs; the discount stays low (0 or 0.1),
   as in the thesis ("focus on immediate reward").
3. **Confirm**: the best 5 of stages 1-2 on 100 fresh runs of
   ``gaussian-orientation`` (20 per start) and 20 runs of each other scenario.
   The chosen defaults are the confirmed configuration that passes the bar
   (at least 95 % of runs reach the 1 m zone, median retention after arrival
   at least 90 %) with the best mean score over all four scenarios, among
   those with ``p_active_to_passive < 1``. With 1 both actions end every
   active phase after one interval, so the learner would have no choice left
   in its active states and the thesis's two-state switch would no longer
   be random; the best such configuration is confirmed too, for comparison.
4. **Sensitivity**: the chosen configuration with one parameter changed at a
   time (100 runs of ``gaussian-orientation`` each).

Score of a configuration on a scenario: share of runs that arrive times the
median retention (0 when none arrive); ties go to the faster median arrival.
Seeds: stages 1-2 use 10000+, stages 3-4 use 20000+, so the figures the
study prints (``minitaxis sim`` with ``--seed 0``) are on runs the sweep never saw.
"""

import argparse
import itertools
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis import motion  # noqa: E402
from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S  # noqa: E402
from sim.engine import Job, run  # noqa: E402
from sim.scenarios import NAMES, scenario  # noqa: E402

BAR_REACHED = 0.95  # the bar: at least 95 % of runs reach the 1 m zone ...
BAR_RETENTION = 0.90  # ... with a median retention after arrival of at least 90 %
SCREEN_SEED = 10000
CONFIRM_SEED = 20000

LEARNER_KEYS = ("p_active_to_passive", "p_passive_to_active", "epsilon", "learning_rate",
                "discount")
MOTION_KEYS = motion.NAMES
# The screen's starting point: the motion settings it never varies (passive_speed,
# heading_noise) at the core's defaults; the others are this sweep's own start values
# (the turn rates are replaced by every stage-1 grid point).
BASE = dict(motion.DEFAULTS, interval=0.5, p_active_to_passive=0.6, p_passive_to_active=0.03,
            epsilon=0.05, learning_rate=0.1, discount=0.1, active_speed=0.25)

_SCENARIOS = {}


def _scenario(name):
    if name not in _SCENARIOS:
        _SCENARIOS[name] = scenario(name)
    return _SCENARIOS[name]


def evaluate(config, name="gaussian-orientation", per_start=4, seed0=SCREEN_SEED):
    """Run ``config`` ``per_start`` times from each start of ``name``; summary dict."""
    scen = _scenario(name)
    learner = dict((k, config[k]) for k in LEARNER_KEYS)
    motion = dict((k, config[k]) for k in MOTION_KEYS)
    results = []
    for i in range(len(scen.starts)):
        for k in range(per_start):
            job = Job(name, start_index=i, seed=seed0 + i * per_start + k,
                      interval_s=config["interval"], controller_settings=learner,
                      motion_settings=motion)
            results.append(run(job, scen))
    arrivals = [r["arrival_s"] for r in results if r["arrival_s"] is not None]
    retentions = [r["retention"] for r in results if r["retention"] is not None]
    reached = len(arrivals) / len(results)
    retention = statistics.median(retentions) if retentions else 0.0
    return {"runs": len(results), "reached": reached, "retention": retention,
            "arrival": statistics.median(arrivals) if arrivals else None,
            "crossed": sum(r["crossing_s"] is not None for r in results) / len(results),
            "score": reached * retention}


def _rank_key(m):
    return (-m["score"], m["arrival"] if m["arrival"] is not None else 1e9)


def passes(m):
    return m["reached"] >= BAR_REACHED and m["retention"] >= BAR_RETENTION


def eligible(config):
    """May be chosen: the Markov switch stays random (see the module docstring)."""
    return config["p_active_to_passive"] < 1.0


def _label(config, keys):
    return ", ".join("%s=%g" % (k, config[k]) for k in keys)


def _row(config, keys, m):
    arrival = "-" if m["arrival"] is None else "%.0f" % m["arrival"]
    return "| %s | %d | %.0f %% | %.1f %% | %s | %.0f %% | %.3f |" % (
        " | ".join("%g" % config[k] for k in keys), m["runs"], 100 * m["reached"],
        100 * m["retention"], arrival, 100 * m["crossed"], m["score"])


def _table(title, keys, rows):
    print("\n### %s\n" % title)
    print("| %s | runs | reached | median retention | median arrival s | crossed | score |"
          % " | ".join(keys))
    print("|%s" % ("---|" * (len(keys) + 6)))
    for config, m in rows:
        print(_row(config, keys, m))
    sys.stdout.flush()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a smaller grid")
    parser.add_argument("--json", metavar="FILE", help="write every measurement as JSON")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    log = []

    # 1. screen
    intervals = (0.5, 1.0, 1.5, 2.0) if args.quick else (0.5, 1.0, 1.5, 2.0, 2.5)
    top = (1.5, MAX_ANGULAR_RAD_S)  # tumbles near the robot's fastest turn
    turns = ((1.2, 1.5), top) if args.quick else ((0.8, 1.0), (1.2, 1.5), top)
    a2ps = (0.4, 0.8, 1.0) if args.quick else (0.4, 0.6, 0.8, 0.9, 1.0)
    p2as = (0.02, 0.1) if args.quick else (0.02, 0.05, 0.1)
    screen = []
    for interval, (tmin, tmax), a2p, p2a in itertools.product(intervals, turns, a2ps, p2as):
        config = dict(BASE, interval=interval, turn_rate_min=tmin, turn_rate_max=tmax,
                      p_active_to_passive=a2p, p_passive_to_active=p2a)
        screen.append((config, evaluate(config)))
    screen.sort(key=lambda cm: _rank_key(cm[1]))
    keys1 = ("interval", "turn_rate_max", "p_active_to_passive", "p_passive_to_active")
    print("## Sweep of the defaults (gaussian-orientation unless stated)\n")
    print("Stage 1, screen: %d configurations x 20 runs; best 12 (all in the JSON):"
          % len(screen))
    _table("Stage 1: screen", keys1, screen[:12])
    log += [("screen", c, m) for c, m in screen]

    # 2. refine the best 3 eligible
    refine = []
    eps = (0.0, 0.05, 0.1) if args.quick else (0.0, 0.02, 0.05, 0.1)
    speeds = (0.2, MAX_LINEAR_M_S)
    lr_gamma = ((0.1, 0.1), (0.3, 0.1), (0.1, 0.0))  # a low discount, as the thesis
    for config0, _ in [cm for cm in screen if eligible(cm[0])][:3]:
        for e, s, (lr, g) in itertools.product(eps, speeds, lr_gamma):
            config = dict(config0, epsilon=e, active_speed=s, learning_rate=lr, discount=g)
            refine.append((config, evaluate(config)))
    refine.sort(key=lambda cm: _rank_key(cm[1]))
    keys2 = keys1 + ("epsilon", "active_speed", "learning_rate", "discount")
    _table("Stage 2: refine (best 12 of %d)" % len(refine), keys2, refine[:12])
    log += [("refine", c, m) for c, m in refine]

    # 3. confirm the best 5 on fresh seeds, all scenarios
    pool = sorted(screen + refine, key=lambda cm: _rank_key(cm[1]))
    seen, finalists = set(), []
    for config, _ in [cm for cm in pool if eligible(cm[0])]:
        key = tuple(sorted(config.items()))
        if key not in seen:
            seen.add(key)
            finalists.append(config)
        if len(finalists) == 5:
            break
    finalists.append(next(c for c, _ in pool if not eligible(c)))  # for comparison
    confirmed = []
    print("\n### Stage 3: confirm (fresh seeds; gaussian-orientation 100 runs, others 20)\n")
    print("| configuration | %s | passes bar | mean score |" % " | ".join(NAMES))
    print("|---|%s---|---|" % ("---|" * len(NAMES)))
    for config in finalists:
        per = {}
        for name in NAMES:
            per[name] = evaluate(config, name, per_start=20 if name == NAMES[0] else 4,
                                 seed0=CONFIRM_SEED)
        mean = statistics.fmean(m["score"] for m in per.values())
        confirmed.append((config, per, mean))
        cells = ["%.0f %% / %.0f %%" % (100 * m["reached"], 100 * m["retention"])
                 for m in per.values()]
        print("| %s | %s | %s | %.3f |" % (_label(config, keys2), " | ".join(cells),
                                          "yes" if passes(per[NAMES[0]]) else "no", mean))
        sys.stdout.flush()
        log.append(("confirm", config, per))
    print("\n(cells: reached / median retention)")
    ok = [c for c in confirmed if passes(c[1][NAMES[0]]) and eligible(c[0])]
    pick = max(ok or confirmed, key=lambda c: (c[2], -(c[1][NAMES[0]]["arrival"] or 1e9)))
    best = pick[0]
    print("\nChosen%s: %s" % ("" if ok else " (NO configuration passed the bar)",
                              _label(best, keys2 + ("turn_rate_min", "passive_speed",
                                                    "heading_noise"))))

    # 4. sensitivity around the choice
    changes = [("interval", v) for v in (0.5, 1.0, 1.5, 2.0, 2.5)] + \
        [("p_active_to_passive", v) for v in (0.4, 0.6, 0.8, 0.9, 1.0)] + \
        [("p_passive_to_active", v) for v in (0.0, 0.02, 0.05, 0.1, 0.2)] + \
        [("epsilon", v) for v in (0.0, 0.02, 0.05, 0.1, 0.2)] + \
        [("turn", v) for v in ((0.8, 1.0), (1.2, 1.5), top, (MAX_ANGULAR_RAD_S,) * 2)] + \
        [("active_speed", v) for v in (0.15, 0.2, 0.25, MAX_LINEAR_M_S)] + \
        [("passive_speed", v) for v in (0.05, 0.1)] + \
        [("learning_rate", v) for v in (0.05, 0.1, 0.3, 0.6)] + \
        [("discount", v) for v in (0.0, 0.1, 0.5, 0.9)]
    if args.quick:
        changes = changes[::3]
    print("\n### Stage 4: one change at a time from the chosen configuration "
          "(100 fresh runs each)\n")
    print("| change | reached | median retention | median arrival s | crossed |")
    print("|---|---|---|---|---|")
    base_m = pick[1][NAMES[0]]
    print("| (chosen) | %.0f %% | %.1f %% | %.0f | %.0f %% |" % (
        100 * base_m["reached"], 100 * base_m["retention"], base_m["arrival"] or 0,
        100 * base_m["crossed"]))
    for key, value in changes:
        if key == "turn":
            if (best["turn_rate_min"], best["turn_rate_max"]) == value:
                continue
            config = dict(best, turn_rate_min=value[0], turn_rate_max=value[1])
            label = "turn rate %g-%g rad/s" % value
        else:
            if best[key] == value:
                continue
            config = dict(best, **{key: value})
            label = "%s = %g" % (key, value)
        m = evaluate(config, per_start=20, seed0=CONFIRM_SEED)
        arrival = "-" if m["arrival"] is None else "%.0f" % m["arrival"]
        print("| %s | %.0f %% | %.1f %% | %s | %.0f %% |" % (
            label, 100 * m["reached"], 100 * m["retention"], arrival, 100 * m["crossed"]))
        sys.stdout.flush()
        log.append(("sensitivity", config, m))
    print("\nSweep took %.0f s." % (time.perf_counter() - t0))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"chosen": best, "log": log}, f, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
