"""IntLearner: the thesis rule in small-int fixed point (minitaxis/intlearner.py).

Checked here under CPython: the integer helpers against exact big-int
arithmetic, every intermediate below 2**30, the rule's invariants, the same
errors as Learner, the variants, a full to_dict/from_dict round trip with
every field validated, a static check of the decision path (no float
literal, no true division) and the agreement with the float Learner on a
small sample (tools/agreement.py gives the full figure). The MicroPython
side is in tests/test_micropython_int.py.
"""

import ast
import inspect
import json
import random
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from minitaxis import BadParameter, BadReading, IntLearner, Learner, Params
from minitaxis import intlearner as il
from minitaxis.learner import FirstDrawCheck
from minitaxis.prng import XorShift32

from alloc_support import assert_allocation_free, container_builds, learner_run
from support import load_tool

ROOT = Path(__file__).resolve().parent.parent
SMALL = 1 << 30  # a MicroPython small int on a 32-bit port is below this in magnitude


# -- the integer helpers, exactly ----------------------------------------------------------

class Watch(int):
    """An int that records the magnitude of every int it takes part in (every intermediate)."""

    biggest = 0

    def __new__(cls, v):
        Watch.biggest = max(Watch.biggest, abs(int(v)))
        return int.__new__(cls, v)


def _watched(op):
    def method(self, *args):
        return Watch(getattr(int, op)(self, *[int(a) for a in args]))
    return method


for _op in ("__add__", "__radd__", "__sub__", "__rsub__", "__mul__", "__rmul__", "__rshift__",
            "__lshift__", "__and__", "__rand__", "__or__", "__ror__", "__neg__",
            "__floordiv__", "__xor__"):
    setattr(Watch, _op, _watched(_op))

wide = st.integers(-(1 << 55) + 1, (1 << 55) - 1)


@settings(max_examples=3000, deadline=None)
@given(v=st.one_of(wide, st.sampled_from([0, -1, 1, (1 << 55) - 1, -(1 << 55) + 1, -(1 << 26)])),
       f=st.one_of(st.integers(0, il.ONE), st.sampled_from([0, 1, il.ONE, il.ONE - 1])))
def test_mul_wide_gives_floor_and_remainder_exactly_and_stays_small(v, f):
    hi, lo = il.split(v)
    assert 0 <= lo < (1 << 26) and il.join(hi, lo) == v
    out = [0, 0, 0]
    Watch.biggest = 0
    il.mul_wide(out, 0, Watch(hi), Watch(lo), Watch(f))
    assert il.join(int(out[0]), int(out[1])) == (v * f) >> 26
    assert 0 <= out[1] < (1 << 26) and out[2] == (v * f) & ((1 << 26) - 1)
    assert Watch.biggest < SMALL, Watch.biggest


@settings(max_examples=3000, deadline=None)
@given(v=st.one_of(st.integers(-(1 << 54), 1 << 54),
                   st.sampled_from([0, -1, 1, (1 << 54), -(1 << 54), -(1 << 26)])),
       f=st.one_of(st.integers(0, il.FRACTION_ONE),
                   st.sampled_from([0, 1, il.FRACTION_ONE, il.FRACTION_ONE - 1, il.ONE])))
def test_mul_frac_floor_and_ceil_are_exact_and_stay_small(v, f):
    hi, lo = il.split(v)
    f1, f2 = il.limbs(f)
    for up, exact in ((0, (v * f) >> 52), (1, -((-v * f) >> 52))):  # floor, ceil
        out = [0] * 6
        Watch.biggest = 0
        il.mul_frac(out, Watch(hi), Watch(lo), Watch(f1), Watch(f2), Watch(up))
        assert il.join(int(out[0]), int(out[1])) == exact
        assert 0 <= out[1] < (1 << 26)
        assert Watch.biggest < SMALL, Watch.biggest


@settings(max_examples=2000, deadline=None)
@given(a=st.integers(0, il.SCHEDULE_ONE), f=st.integers(0, il.SCHEDULE_ONE))
def test_mul28_floor_is_exact_and_stays_small(a, f):
    Watch.biggest = 0
    assert il.mul28_floor(Watch(a), Watch(f)) == (a * f) >> 28
    assert Watch.biggest < SMALL


@pytest.mark.parametrize("decay", [1.0, 0.999, 0.995, 0.9, 0.5, 1 - 2**-53, 0.7071067811865476])
def test_decayed_epsilon_follows_the_double_to_its_own_precision(decay):
    params = Params(epsilon_schedule="decay", epsilon=0.3, epsilon_decay=decay,
                    epsilon_min=0.001)
    flt = Learner(params, rng=XorShift32(2).random)
    fix = IntLearner(params, rng=XorShift32(2).next24)
    v = fix._variants
    assert abs(v._d1 / 2.0**26 + v._d2 / 2.0**52 - decay) <= 2.0**-53
    for k in range(20000):
        flt.step(k % 7)
        fix.step(k % 7)
        e_f, e_i = flt.epsilon_used, fix.epsilon_used
        # two products rounded down per decision: at most 2 units of 2**-50 each
        assert abs(e_f - e_i) <= (2 * k + 2) * 2.0**-50, (k, e_f, e_i)
        assert all(abs(part) < SMALL for part in (v._eh, v._el, v._uh, v._ul))


def test_decayed_epsilon_test_is_the_float_test_at_the_boundary():
    fix = IntLearner(Params(epsilon_schedule="decay", epsilon_decay=1.0))
    v = fix._variants
    for hi in (0, 1, 5, 2**24):
        for lo in (0, 1, 2**26 - 1):
            for n in (hi - 1, hi, hi + 1):
                if 0 <= n < il.DRAWS and hi * 2**26 + lo <= 2**50:
                    v._eh, v._el = hi, lo
                    want = n / il.DRAWS < (hi * 2**26 + lo) / 2.0**50
                    assert v.explores(n, 0) == want, (hi, lo, n)


@pytest.mark.parametrize("p", [0.0, 0.1, 0.5, 0.9, 1.0, 5e-324, 0.02, 1 - 2**-53])
def test_thresholds_make_the_float_and_int_tests_agree(p):
    t = il.threshold(p)
    for n in (0, 1, t - 1, t, t + 1, il.DRAWS - 1):
        if 0 <= n < il.DRAWS:
            assert (n / il.DRAWS < p) == (n < t), (p, n, t)


def test_scale_of_the_defaults_and_its_bound():
    lrn = IntLearner()
    assert lrn.scale == 51 and lrn.penalty == -2 * 2**51
    g = lrn._discount
    assert abs(lrn.penalty) + 1 <= 2 * (il.FRACTION_ONE - g)
    for pen, gamma in ((-1e294, 0.0), (-1e-30, 0.5), (0.0, 0.999999), (-10.0, 0.999999)):
        s = IntLearner(Params(passive_penalty=pen, discount=gamma))
        assert abs(s.penalty) + 1 <= 2 * (il.FRACTION_ONE - s._discount), (pen, gamma)


@settings(max_examples=60, deadline=None)
@given(lr=st.floats(0.0, 1.0, exclude_min=True), pen=st.floats(-1e-20, 0.0),
       decay=st.floats(0.0, 1.0, exclude_min=True))
def test_parameters_the_fixed_point_cannot_hold_are_refused_in_one_line(lr, pen, decay):
    """Representability: a value Params takes but the fixed point would round to 0 (no
    learning, no penalty, epsilon gone at once) is refused naming it; every other value
    keeps its meaning (a non-zero rate or penalty stays non-zero)."""
    params = Params(learning_rate=lr, passive_penalty=pen, epsilon_decay=decay,
                    epsilon_schedule="decay")
    try:
        lrn = IntLearner(params)
    except BadParameter as e:
        assert "rounds to 0 in IntLearner's fixed point" in str(e) and "\n" not in str(e)
        assert lr < 2 ** -53 or (pen != 0 and abs(pen) < 2 ** -101) or decay < 2 ** -53
        return
    assert lrn._learning_rate > 0 and (pen == 0) == (lrn.penalty == 0)


# -- the rule --------------------------------------------------------------------------

finite_params = st.fixed_dictionaries({
    "learning_rate": st.floats(2 ** -52, 1.0),  # what the fixed point holds (refused below)
    "discount": st.floats(0.0, 0.9999),
    "epsilon": st.floats(0.0, 1.0),
    "p_active_to_passive": st.floats(0.0, 1.0),
    "p_passive_to_active": st.floats(0.0, 1.0),
    "passive_penalty": st.one_of(st.just(0.0), st.floats(-1e6, -2 ** -100)),
    "initial_phase": st.integers(0, 1),
    "reward_rule": st.sampled_from(["thesis", "active-penalty"]),
    "filter_window": st.sampled_from([1, 1, 2, 5, 64]),
    "epsilon_schedule": st.sampled_from(["static", "decay", "stay-explore"]),
    "epsilon_decay": st.floats(0.5, 1.0),
    "stay_fraction": st.floats(0.0, 1.0),
})


@settings(max_examples=150, deadline=None)
@given(p=finite_params, readings=st.lists(st.integers(-2**23, 2**23), min_size=1, max_size=80),
       seed=st.integers(0, 2**40))
def test_invariants_and_small_ints(p, readings, seed):
    params = Params(**p)
    lrn = IntLearner(params, rng=XorShift32(seed).next24)
    for x in readings:
        f = lrn.step(x)
        assert f == lrn.phase and lrn.state in (0, 1, 2, 3) and lrn.action in (0, 1)
        assert lrn.penalty <= lrn.reward <= 0 and lrn.penalty <= lrn.memory <= 0
        for row in lrn.q:
            for v in row:
                assert -(1 << 53) <= v <= 0
        assert all(abs(v) < SMALL for v in lrn._q)  # every limb a small int
    assert lrn.steps == len(readings)


def test_a_rejected_reading_changes_nothing_and_raises_what_learner_raises():
    for bad in (float("nan"), float("inf"), -float("inf"), None, "12", True, np.bool_(True),
                [1.0]):
        a, b = IntLearner(), Learner()
        a.step(5)
        before = a.to_dict()
        with pytest.raises(BadReading) as ei:
            a.step(bad)
        with pytest.raises(BadReading) as ef:
            b.step(bad)
        assert str(ei.value) == str(ef.value)
        assert a.to_dict() == before


def test_readings_int_float_and_numpy_all_compare():
    a = IntLearner(rng=XorShift32(1).next24)
    b = IntLearner(rng=XorShift32(1).next24)
    for k, x in enumerate([3, 4.5, np.int64(7), np.float32(2.5), 10**40, -3]):
        a.step(x)
        b.step(float(x) if k != 4 else x)
        assert (a.state, a.phase) == (b.state, b.phase)
    assert type(a.previous_reading) is int


def test_variant_readings_must_be_small_ints():
    for params in (Params(filter_window=3), Params(epsilon_schedule="stay-explore"),
                   Params(filter_window=64, epsilon_schedule="stay-explore")):
        lrn = IntLearner(params)
        lrn.step(5)
        for bad in (2.5, 2**24, -2**24):
            before = lrn.to_dict()
            with pytest.raises(BadReading, match="expected an int, |x| < 2"):
                lrn.step(bad)
            assert lrn.to_dict() == before
        lrn.step(2**24 - 1)


STAY_ONLY = dict(epsilon_schedule="stay-explore", epsilon=0.0, epsilon_explore=1.0)


def _stay_explore_pair(seed, **kwargs):
    params = Params(**dict(STAY_ONLY, **kwargs))
    return (Learner(params, rng=XorShift32(seed).random),
            IntLearner(params, rng=XorShift32(seed).next24))


@pytest.mark.parametrize("seed", range(6))
def test_window_with_stay_explore_makes_the_float_rules_choices(seed):
    # readings multiples of 48 and a window of 4: every mean is an int, and with
    # stay_fraction 0.75 the float threshold best - 0.25 * |best| is exact too, so the
    # float and the integer stay test must agree at every decision (epsilon 0 against 1
    # makes the test's outcome the decision's epsilon)
    flt, fix = _stay_explore_pair(seed, filter_window=4, stay_fraction=0.75)
    rnd = random.Random(seed)
    level = rnd.randrange(100, 1000)
    explored = 0
    for k in range(3000):
        level = max(0, level + rnd.randrange(-20, 21))
        assert flt.step(48 * level) == fix.step(48 * level), k
        assert flt.epsilon_used == fix.epsilon_used, k
        explored += fix.epsilon_used == 1.0
    assert 0 < explored < 3000  # both branches taken
    assert fix.to_dict()["best_reading"] == 16 * flt.to_dict()["best_reading"]


def test_window_with_stay_explore_tracks_fractional_means():
    # stay_fraction 1: stay only at the best mean itself; means of 3 readings differ
    # by thirds, which 2**-4 units tell apart: 0, 1/2, 2/3, 1/3 (below the best: explore),
    # 2/3 (the best again: stay), 1, 7/3, 2/3 (explore)
    flt, fix = _stay_explore_pair(1, filter_window=3, stay_fraction=1.0)
    for x, want in ((0, 0.0), (1, 0.0), (1, 0.0), (-1, 1.0), (2, 0.0), (2, 0.0), (3, 0.0),
                    (-3, 1.0)):
        flt.step(x)
        fix.step(x)
        assert fix.epsilon_used == flt.epsilon_used == want, x
    assert fix.to_dict()["best_reading"] == 16 * 7 // 3  # floor(16 * 7/3): mean of 2, 2, 3


def test_window_with_stay_explore_round_trip_checks_the_best_mean():
    flt, fix = _stay_explore_pair(2, filter_window=3)
    for x in (5, 9, 20, 1, 1):
        fix.step(x)
    d = fix.to_dict()
    assert d["best_reading"] == 16 * 34 // 3  # the mean of 5, 9, 20, in units of 2**-4
    assert IntLearner.from_dict(d).to_dict() == d
    d["best_reading"] = 16 * 22 // 3 - 1  # below the ring's own mean (1, 1, 20)
    with pytest.raises(BadParameter, match="best_reading"):
        IntLearner.from_dict(d)


def test_window_compares_exact_means():
    never = dict(epsilon=0.0, p_active_to_passive=0.0, p_passive_to_active=0.0)
    lrn = IntLearner(Params(filter_window=3, **never))
    flt = Learner(Params(filter_window=3, **never), rng=XorShift32(0).random)
    for x in [1, 2, 2, 3, 3, 3, 1, 9, 0, 0, 5, -7, 4]:
        lrn.step(x)
        flt.step(x)
        assert lrn.state == flt.state, x


@pytest.mark.parametrize("source, shown", [(lambda: 2**24, "16777216"), (lambda: -1, "-1"),
                                           (lambda: 0.5, "0.5"), (lambda: True, "True")])
def test_the_integer_source_is_checked_at_its_first_draw(source, shown):
    lrn = IntLearner(rng=source)
    with pytest.raises(BadParameter, match="returned " + shown):
        lrn.step(1)
    assert lrn.steps == 0


def test_after_the_first_draw_the_integer_source_is_called_directly():
    src = XorShift32(9).next24
    lrn = IntLearner(rng=src)
    lrn.step(1)
    assert lrn._random is src


# -- state ---------------------------------------------------------------------------------

def _run(params, n=300, seed=4):
    g = XorShift32(seed)
    lrn = IntLearner(params, rng=g.next24)
    rnd = random.Random(seed)
    for _ in range(n):
        lrn.step(rnd.randrange(1000))
    return lrn, g


@pytest.mark.parametrize("params", [Params(), Params(filter_window=5, epsilon_schedule="decay"),
                                    Params(epsilon_schedule="stay-explore",
                                           reward_rule="active-penalty"),
                                    Params(epsilon_schedule="stay-explore", filter_window=3)])
def test_round_trip_continues_bit_for_bit(params):
    lrn, g = _run(params)
    d = json.loads(json.dumps(lrn.to_dict()))
    copy_source = XorShift32(0)
    copy_source._hi, copy_source._lo = g._hi, g._lo
    restored = IntLearner.from_dict(d, rng=copy_source.next24)
    assert restored.to_dict() == d
    rnd = random.Random(11)
    for _ in range(300):
        x = rnd.randrange(1000)
        assert lrn.step(x) == restored.step(x)
    assert lrn.to_dict() == restored.to_dict()


@pytest.mark.parametrize("field, value", [
    ("q", [[0, 0]] * 3), ("q", [{"a": 0, "b": 0}] + [[0, 0]] * 3), ("q", [[1, 0]] + [[0, 0]] * 3),
    ("q", [[0.5, 0]] + [[0, 0]] * 3), ("q", [[True, 0]] + [[0, 0]] * 3), ("phase", 2),
    ("state", True), ("reward", 1), ("memory", -2**60), ("steps", -1), ("steps", 0),
    ("previous_reading", float("nan")), ("previous_reading", "3"), ("kind", "float"),
    ("format", 2), ("constants", 5), ("epsilon_used", 7), ("filter_readings", [1]),
    ("best_reading", 3), ("epsilon_next", 5), ("extra", 1), ("params", {"epsilon": 7}),
])
def test_from_dict_rejects_each_bad_field(field, value):
    d = _run(Params())[0].to_dict()
    d[field] = value
    with pytest.raises(BadParameter) as e:
        IntLearner.from_dict(d)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("key, delta", [("scale", 2), ("learning_rate", 2), ("penalty", 5),
                                        ("epsilon", -2)])
def test_from_dict_constants_must_match_the_params(key, delta):
    d = _run(Params())[0].to_dict()
    d["constants"][key] += delta
    with pytest.raises(BadParameter, match="constants." + key):
        IntLearner.from_dict(d)


# -- the decision path: small ints only ------------------------------------------------------

DECISION_PATH = (il.IntLearner.step, il.IntLearner._update, il.mul_wide, il.mul_frac,
                 il.mul28_floor, il.IntVariants.check, il.IntVariants.improved,
                 il.IntVariants.explores, il.IntVariants._decays, il.IntVariants.mean16,
                 FirstDrawCheck.__call__, XorShift32.next24)


def float_work(func):
    """Float literals and true divisions in ``func`` outside ``raise`` statements."""
    source = textwrap.dedent(inspect.getsource(func))
    hits = []

    def visit(node, in_raise):
        in_raise = in_raise or isinstance(node, ast.Raise)
        if not in_raise:
            if isinstance(node, ast.Constant) and isinstance(node.value, float):
                hits.append("%s: float literal %r" % (func.__qualname__, node.value))
            if isinstance(node, (ast.BinOp, ast.AugAssign)) and isinstance(node.op, ast.Div):
                hits.append("%s line %d: true division" % (func.__qualname__, node.lineno))
        for child in ast.iter_child_nodes(node):
            visit(child, in_raise)

    visit(ast.parse(source), False)
    return hits


def test_decision_path_has_no_float_literal_or_true_division():
    assert [h for f in DECISION_PATH for h in float_work(f)] == []
    assert [h for f in DECISION_PATH for h in container_builds(f)] == []


def test_the_static_check_can_fail():
    def step(self, x):
        if x != x:
            raise ValueError("bad %r" % (x / 2.0,))  # error path: allowed
        return self.q / 2 + 0.5

    assert len(float_work(step)) == 2


def test_int_learner_allocates_nothing_under_cpython():
    lrn = IntLearner(Params(epsilon=0.2), rng=XorShift32(3).next24)
    readings = tuple(int(50 + 30 * random.Random(k).random()) for k in range(1000))
    # 5,000 and 20,000 decisions, as IntRunTumble's: every int past 256 of the fixed-point
    # arithmetic and the XorShift32 draws is an allocation, which tracemalloc makes ~20
    # times slower (100,000 took a minute); a leak of one object per decision shows as
    # 80 KB at 5,000, and the peak still has to stay put from 5,000 to 20,000
    assert_allocation_free(learner_run(lrn, readings), few=5_000, many=20_000)


# -- agreement with the float learner (tools/agreement.py for the full figure) ----------------

def test_agreement_with_the_float_learner_on_a_sample():
    tool = load_tool("agreement")
    runs = 40
    differing = [seed for seed in range(1, runs + 1)
                 if tool.compare_run(seed, 2000)[0] is not None]
    assert len(differing) <= 1, differing  # the full figure: >= 99 % of 1,000 x 10,000


def test_the_agreement_check_sees_a_difference():
    tool = load_tool("agreement")
    params = Params(epsilon=0.3)
    flt = Learner(params, rng=XorShift32(5).random)
    fix = IntLearner(params.replace(epsilon=0.31), rng=XorShift32(5).next24)
    readings = tool.random_readings(random.Random(5), 3000)
    phases_f = [flt.step(x) for x in readings]
    phases_i = [fix.step(x) for x in readings]
    assert phases_f != phases_i


def test_identical_draws_give_identical_phases_when_q_is_irrelevant():
    # epsilon 1: every action is random, so Q never matters; all phases must agree exactly
    params = Params(epsilon=1.0, p_active_to_passive=0.3, p_passive_to_active=0.6)
    flt = Learner(params, rng=XorShift32(8).random)
    fix = IntLearner(params, rng=XorShift32(8).next24)
    for k in range(5000):
        assert flt.step(k % 17) == fix.step(k % 17)
