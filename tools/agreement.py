"""How often IntLearner makes exactly the float Learner's decisions.

    python tools/agreement.py                    # 1,000 runs x 10,000 decisions
    python tools/agreement.py --runs 100 --decisions 2000 --seed 7

Each run draws a random parameter set (every Params range, the variants
included, in every combination) and a random stream of integer readings (a noisy walk with ties, as a light
sensor's counts), then feeds both learners the same readings and the same
draws: IntLearner takes ints ``n`` from ``XorShift32(seed).next24``, the
float Learner the uniforms ``n / 2**24`` of an identical source. One
differing phase changes every later reading in a real run, so a run counts
as identical only if every decision (phase and action) is. For the others
the first difference is shown with its cause: the float Q values of the
state compared (a near-tie within the integer rounding), or a threshold.

Output: an aligned table of the share of identical runs, then one line per
differing run. Exit status 0 when the share meets ``--target`` (default
0.99), 1 when it does not, 2 on bad options.
"""

import argparse
import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from minitaxis import IntLearner, Learner, Params  # noqa: E402
from minitaxis.prng import XorShift32  # noqa: E402


def random_params(rnd, edges=False):
    """A parameter set drawn uniformly across Params' ranges, variants included; with
    ``edges``, a stress mix instead: exact 0 and 1 probabilities, discount 0 or 0.1
    (each a third of the draws), where both actions of a state often earn the very
    same rewards and their Q values converge to one number."""
    def unit():
        if edges:
            c = rnd.random()
            return 0.0 if c < 0.05 else 1.0 if c < 0.1 else rnd.random()
        return rnd.random()
    schedule = rnd.choice(("static", "static", "decay", "stay-explore"))
    discount = rnd.choice((0.1, 0.0, rnd.random())) if edges else rnd.random()
    return Params(
        learning_rate=1.0 - rnd.random(),  # (0, 1]
        discount=min(discount, 0.999), epsilon=unit(),
        p_active_to_passive=unit(), p_passive_to_active=unit(),
        passive_penalty=-rnd.choice((2.0, 1.0, 10.0 * rnd.random())) if edges
        else -10.0 * rnd.random(),
        initial_phase=rnd.randrange(2),
        reward_rule=rnd.choice(("thesis", "thesis", "active-penalty")),
        filter_window=rnd.choice((1, 1, 1, 2, 3, 8)),
        epsilon_schedule=schedule, epsilon_decay=1.0 - 0.01 * rnd.random(),
        epsilon_min=0.05 * rnd.random(), epsilon_explore=unit(), stay_fraction=unit())


def random_readings(rnd, n):
    """Integer counts: a noisy walk in [0, 65535] with ties and plateaus."""
    out = []
    level = rnd.randrange(100, 60000)
    noise = rnd.choice((0, 1, 3, 30))
    for _ in range(n):
        c = rnd.random()
        if c < 0.2:
            pass  # a plateau
        else:
            level += rnd.randrange(-50, 51)
        x = level + (rnd.randrange(-noise, noise + 1) if noise else 0)
        out.append(min(65535, max(0, x)))
    return out


def compare_run(seed, decisions, edges=False):
    """``(phase_diff, action_diff)``: ``None`` or ``(k, why)`` for the first decision whose
    phase (what ``step`` returns: the decision) differs, and for the first whose action does."""
    rnd = random.Random(seed)
    params = random_params(rnd, edges)
    readings = random_readings(rnd, decisions)
    flt = Learner(params, rng=XorShift32(seed).random)
    fix = IntLearner(params, rng=XorShift32(seed).next24)
    action_diff = None
    for k in range(decisions):
        x = readings[k]
        flt.step(x)
        fix.step(x)
        if action_diff is None and flt.action != fix.action:
            action_diff = (k, _why(flt, fix))
        if flt.phase != fix.phase:
            if action_diff is not None and action_diff[0] < k:  # the tables differ since then
                return (k, "after the differing action at decision %d: %s" % action_diff), \
                    action_diff
            return (k, _why(flt, fix)), action_diff
    return None, action_diff


def _why(flt, fix):
    s = flt.state
    qf = flt.q[s]
    qi = fix.q[s]
    gap = abs(qf[0] - qf[1])
    unit = 2.0 ** -fix.scale
    if flt.state != fix.state:
        return "state %d vs %d" % (flt.state, fix.state)
    if flt.action != fix.action and gap <= 64 * unit:
        return ("near-tie in Q[%d]: float %r vs %r (gap %.3g = %.1f units of 2**-%d); "
                "int %d vs %d" % (s, qf[0], qf[1], gap, gap / unit, fix.scale, qi[0], qi[1]))
    size = max(abs(qf[0]), abs(qf[1]))
    if flt.action != fix.action and gap <= 1e-6 * size:
        return ("near-tie in Q[%d] (relative gap %.2g, beyond 64 units): float %r vs %r; "
                "int %r vs %r"
                % (s, gap / size, qf[0], qf[1], fix.real(qi[0]), fix.real(qi[1])))
    if abs(flt.epsilon_used - fix.epsilon_used) > 2.0 ** -24:
        return "epsilon threshold: float %r vs int %r" % (flt.epsilon_used, fix.epsilon_used)
    return "action %d vs %d, Q[%d] float %r int %r" % (flt.action, fix.action, s, qf, qi)


def _share(runs, differing):
    same = runs - differing
    return "%d of %d (%.1f %%)" % (same, runs, 100.0 * same / runs)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=1000, help="random runs (default 1000)")
    parser.add_argument("--decisions", type=int, default=10000,
                        help="decisions per run (default 10000)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the first run (default 1)")
    parser.add_argument("--target", type=float, default=0.99,
                        help="share of identical runs required for exit status 0 (default 0.99)")
    parser.add_argument("--edges", action="store_true",
                        help="draw the stress mix of parameters (exact 0/1 probabilities, "
                             "discount 0) instead of uniform draws over the ranges")
    args = parser.parse_args(argv)
    if args.runs < 1 or args.decisions < 1:
        parser.error("--runs and --decisions must be >= 1")
    phase_runs = []
    action_runs = []
    for i in range(args.runs):
        phase_diff, action_diff = compare_run(args.seed + i, args.decisions, args.edges)
        if phase_diff is not None:
            phase_runs.append((args.seed + i,) + phase_diff)
        if action_diff is not None:
            action_runs.append((args.seed + i,) + action_diff)
    share = (args.runs - len(phase_runs)) / args.runs
    rows = [("parameters", "stress mix (--edges)" if args.edges else "uniform over the ranges"),
            ("runs x decisions", "%d x %d" % (args.runs, args.decisions)),
            ("identical phases (the decisions)", _share(args.runs, len(phase_runs))),
            ("identical phases and actions", _share(args.runs, len(action_runs)))]
    for name, value in rows:
        print("%-34s %s" % (name, value))
    print("first differing phase:")
    for seed, k, why in phase_runs:
        print("  seed %-6d decision %-6d %s" % (seed, k, why))
    print("first differing action (the phase the same: both actions flip it, or neither):")
    for seed, k, why in action_runs:
        print("  seed %-6d decision %-6d %s" % (seed, k, why))
    return 0 if share >= args.target else 1


if __name__ == "__main__":
    sys.exit(main())
