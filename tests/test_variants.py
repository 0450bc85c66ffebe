"""Reward-design variants (minitaxis/variants.py) against an independent reference.

The reference below transcribes the variants' specification plainly and
shares no code with minitaxis.learner; each variant must match it bit for
bit, keep the properties docs/method.md lists (bounds, reproducibility, a
rejected reading changes nothing, exact mid-run restore) and allocate
nothing per decision.
"""

import json
import math
import random
import sys

import pytest
from hypothesis import given, settings, strategies as st

from minitaxis import BadParameter, BadReading, Learner, Params
from minitaxis import controllers, variants
from minitaxis.params import DEFAULTS

from alloc_support import assert_allocation_free, container_builds, learner_run
from support import bits

# the learner's named variants: the registry's learner entries with overrides
NAMED = [c for c in controllers.CONTROLLERS if c.plain and c.variant]


class Reference:
    """The rule of docs/method.md plus the variants of minitaxis/variants.py, written out plainly."""

    def __init__(self, p, rng):
        self.p, self.rng = p, rng
        self.Q = [[0.0, 0.0] for _ in range(4)]
        self.m = 0.0
        self.f = p["initial_phase"]
        self.prev = None
        self.s = self.a = self.R = None
        self.window = []  # raw readings, oldest first
        self.k = 0  # decisions taken
        self.e = p["epsilon"]  # decay schedule: e_k
        self.best = None
        self.eps_used = None

    def step(self, x):
        p = self.p
        if p["filter_window"] > 1:
            self.window.append(x)
            if len(self.window) > p["filter_window"]:
                self.window.pop(0)
            total = 0.0
            for v in self.window:
                total += v
            y = total / len(self.window)
            if math.isinf(y):  # overflowed: the mean of x_i / n, clamped
                total = 0.0
                for v in self.window:
                    total += v / len(self.window)
                y = max(-sys.float_info.max, min(sys.float_info.max, total))
        else:
            y = x
        first = self.prev is None
        r = 0 if first else (1 if y > self.prev else 0)
        if first:
            R = 0.0
        elif self.f == 0:
            R = 0.0 if r == 1 else p["passive_penalty"]
            self.m = R
        else:
            if p["reward_rule"] == "active-penalty" and r == 0:
                R = p["passive_penalty"]
            else:
                R = self.m / 2
            self.m = R
        s2 = 2 * self.f + r
        if not first:
            s, a = self.s, self.a
            self.Q[s][a] += p["learning_rate"] * (
                R + p["discount"] * max(self.Q[s2][0], self.Q[s2][1]) - self.Q[s][a])
        u_explore, u_action, u_switch = self.rng(), self.rng(), self.rng()
        if p["epsilon_schedule"] == "static":
            e = p["epsilon"]
        elif p["epsilon_schedule"] == "decay":
            e = self.e
            self.e = max(min(p["epsilon_min"], p["epsilon"]), self.e * p["epsilon_decay"])
        else:
            self.best = y if self.best is None else max(self.best, y)
            margin = 1 - p["stay_fraction"]
            e = p["epsilon"] if y >= self.best - margin * abs(self.best) else p["epsilon_explore"]
        self.eps_used = e
        if u_explore < e:
            a2 = 1 if u_action < 0.5 else 0
        else:
            a2 = 0 if self.Q[s2][0] >= self.Q[s2][1] else 1
        if a2 == 1:
            self.f = 1 - self.f
        else:
            q = p["p_active_to_passive"] if self.f == 1 else p["p_passive_to_active"]
            if u_switch < q:
                self.f = 1 - self.f
        self.prev, self.s, self.a, self.R = y, s2, a2, R
        self.k += 1
        return self.f


unit = st.floats(min_value=0.0, max_value=1.0)
variant_st = st.fixed_dictionaries({
    "learning_rate": st.floats(min_value=1e-6, max_value=1.0),
    "discount": st.floats(min_value=0.0, max_value=0.999),
    "epsilon": unit,
    "p_active_to_passive": unit,
    "p_passive_to_active": unit,
    "passive_penalty": st.floats(min_value=-10.0, max_value=0.0),
    "initial_phase": st.sampled_from([0, 1]),
    "reward_rule": st.sampled_from(["thesis", "active-penalty"]),
    "filter_window": st.integers(1, 9),
    "epsilon_schedule": st.sampled_from(["static", "decay", "stay-explore"]),
    "epsilon_decay": st.floats(min_value=0.5, max_value=1.0, exclude_min=True),
    "epsilon_min": unit,
    "epsilon_explore": unit,
    "stay_fraction": unit,
})
readings_st = st.lists(
    st.one_of(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False),
              st.integers(min_value=-5, max_value=5),
              st.floats(allow_nan=False, allow_infinity=False)),  # up to the float limit
    min_size=1, max_size=200)


def feeder(seed, n=3 * 300):
    r = random.Random(seed)
    it = iter([r.random() for _ in range(n)])
    return lambda: next(it)


@settings(max_examples=300, deadline=None)
@given(variant_st, readings_st, st.integers(0, 2**32))
def test_every_variant_matches_the_reference_bit_for_bit(p, readings, seed):
    ref = Reference(p, feeder(seed))
    lrn = Learner(Params(**p), feeder(seed))
    for x in readings:
        assert lrn.step(x) == ref.step(x)
        assert (lrn.state, lrn.action, bits(lrn.reward)) == (ref.s, ref.a, bits(ref.R))
        assert [bits(v) for row in lrn.q for v in row] == [bits(v) for row in ref.Q for v in row]
        assert bits(lrn.previous_reading) == bits(float(ref.prev))
        assert bits(lrn.epsilon_used) == bits(ref.eps_used)


def test_named_variants_are_valid_and_distinct_from_the_default():
    assert [c.name for c in NAMED] == ["learner:" + n for n in
                                       ("active-penalty", "filter", "decay", "stay-explore")]
    for entry in NAMED:
        p = Params(**entry.variant)
        assert p != Params() and entry.summary
        assert Learner(p).to_dict()["params"] == p.to_dict()
    with pytest.raises(ValueError, match="unknown controller 'learner:nope'.*active-penalty"):
        controllers.get("learner:nope")


def test_defaults_are_the_thesis_rule():
    assert (DEFAULTS["reward_rule"], DEFAULTS["filter_window"], DEFAULTS["epsilon_schedule"]) \
        == ("thesis", 1, "static")
    explicit = Params(reward_rule="thesis", filter_window=1, epsilon_schedule="static",
                      epsilon_decay=0.5, epsilon_min=0.9, epsilon_explore=1.0, stay_fraction=0.0)
    a = Learner(Params(), random.Random(5).random)
    b = Learner(explicit, random.Random(5).random)
    for x in [1.0, 2.0, 0.5, 0.5, 3.0, 1.0] * 50:
        assert a.step(x) == b.step(x)
        assert a.epsilon_used == DEFAULTS["epsilon"]
    assert a.q == b.q and a.memory == b.memory


@pytest.mark.parametrize("name, value, expected", [
    ("reward_rule", "penalty", "'thesis' or 'active-penalty'"),
    ("reward_rule", 1, "'thesis' or 'active-penalty'"),
    ("epsilon_schedule", "linear", "'static', 'decay' or 'stay-explore'"),
    ("filter_window", 0, "1 <= x <= 64"),
    ("filter_window", 65, "1 <= x <= 64"),
    ("filter_window", 2.0, "an integer"),
    ("filter_window", True, "an integer"),
    ("epsilon_decay", 0.0, "0 < x <= 1"),
    ("epsilon_decay", 1.5, "0 < x <= 1"),
    ("epsilon_min", -0.1, "0 <= x <= 1"),
    ("epsilon_explore", float("nan"), "0 <= x <= 1"),
    ("stay_fraction", 2, "0 <= x <= 1"),
])
def test_bad_variant_values_are_named(name, value, expected):
    with pytest.raises(BadParameter) as info:
        Params(**{name: value})
    msg = str(info.value)
    assert name in msg and repr(value) in msg and expected in msg


ALL = [{}] + [entry.variant for entry in NAMED] + [
    dict(reward_rule="active-penalty", filter_window=3, epsilon_schedule="decay"),
    dict(filter_window=5, epsilon_schedule="stay-explore", epsilon=0.3),
]
IDS = ["thesis"] + [entry.name.split(":")[1] for entry in NAMED] + ["combo-decay", "combo-stay"]


@pytest.mark.parametrize("extra", ALL, ids=IDS)
@settings(max_examples=40, deadline=None)
@given(p=variant_st, readings=readings_st, seed=st.integers(0, 2**32))
def test_rewards_and_q_stay_within_bounds(extra, p, readings, seed):
    p = dict(p, **extra)
    lrn = Learner(Params(**p), random.Random(seed).random)
    pen = p["passive_penalty"]
    low = pen / (1 - p["discount"])
    for x in readings:
        lrn.step(x)
        assert pen <= lrn.reward <= 0.0
        assert all(low - 1e-12 <= v <= 0.0 for row in lrn.q for v in row)
        assert 0 <= lrn.state <= 3 and 0.0 <= lrn.epsilon_used <= 1.0


@pytest.mark.parametrize("extra", ALL, ids=IDS)
@settings(max_examples=25, deadline=None)
@given(p=variant_st, readings=readings_st, seed=st.integers(0, 2**32), data=st.data())
def test_restore_mid_run_continues_bit_for_bit(extra, p, readings, seed, data):
    p = dict(p, **extra)
    cut = data.draw(st.integers(0, len(readings)))
    rng = random.Random(seed)
    orig = Learner(Params(**p), rng.random)
    for x in readings[:cut]:
        orig.step(x)
    saved = json.loads(json.dumps(orig.to_dict(), allow_nan=False))
    copy = random.Random()
    copy.setstate(rng.getstate())
    restored = Learner.from_dict(saved, copy.random)
    assert restored.to_dict() == orig.to_dict()
    for x in readings[cut:]:
        assert restored.step(x) == orig.step(x)
        assert bits(restored.reward) == bits(orig.reward)
    assert restored.to_dict() == orig.to_dict()


@pytest.mark.parametrize("extra", ALL, ids=IDS)
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), None, "2.0", True])
def test_a_rejected_reading_changes_nothing(extra, bad):
    p = Params(**dict(extra, epsilon=0.3))
    a = Learner(p, random.Random(9).random)
    b = Learner(p, random.Random(9).random)
    for x in (1.0, 0.5, 2.0, 2.5):
        a.step(x)
        b.step(x)
    before = json.dumps(a.to_dict())
    with pytest.raises(BadReading):
        a.step(bad)
    assert json.dumps(a.to_dict()) == before
    for x in (3.0, 1.0, 1.0, 4.0, 0.0, 5.0):
        assert a.step(x) == b.step(x)
    assert a.to_dict() == b.to_dict()


@pytest.mark.parametrize("extra", ALL, ids=IDS)
def test_same_inputs_same_results(extra):
    runs = []
    for _ in range(2):
        lrn = Learner(Params(**dict(extra, epsilon=0.2)), random.Random(11).random)
        rows = []
        for k in range(500):
            x = 10.0 + ((k * 7919) % 13) - (k % 5) * 0.5
            rows.append((lrn.step(x), lrn.state, lrn.action, bits(lrn.reward),
                         bits(lrn.epsilon_used)))
        runs.append((rows, json.dumps(lrn.to_dict())))
    assert runs[0] == runs[1]


def test_active_penalty_penalises_an_active_step_that_does_not_improve():
    never_switch = dict(epsilon=0.0, p_active_to_passive=0.0, p_passive_to_active=0.0,
                        initial_phase=1, passive_penalty=-2.0, learning_rate=1e-6)

    def stay_active(params):  # action 0 (no forced switch) made far better in every state
        d = Learner(params).to_dict()
        d["q"] = [[0.0, -1000.0] for _ in range(4)]
        return Learner.from_dict(d, random.Random(1).random)

    thesis = stay_active(Params(**never_switch))
    penal = stay_active(Params(reward_rule="active-penalty", **never_switch))
    readings = [5.0, 6.0, 6.0, 7.0, 3.0, 8.0]
    got_t, got_p = [], []
    for x in readings:
        thesis.step(x)
        penal.step(x)
        assert thesis.phase == penal.phase == 1
        got_t.append(thesis.reward)
        got_p.append(penal.reward)
    assert got_t == [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # m = 0 halves to 0 whatever happens
    assert got_p == [0.0, 0.0, -2.0, -1.0, -2.0, -1.0]  # no gain: penalty; gain: m/2


def test_filter_compares_window_means():
    lrn = Learner(Params(filter_window=3, epsilon=0.0, p_active_to_passive=0.0,
                         p_passive_to_active=0.0), random.Random(2).random)
    # raw readings jump up and down; the 3-mean rises steadily: 1, 1.5, 2, 3, 4
    expected_means = [1.0, 1.5, 2.0, 3.0, 4.0]
    states = []
    for x, y in zip([1.0, 2.0, 3.0, 4.0, 5.0], expected_means):
        lrn.step(x)
        assert lrn.previous_reading == y
        states.append(lrn.state % 2)
    assert states == [0, 1, 1, 1, 1]
    noisy = [10.0, 12.0, 9.0, 13.0, 10.0, 14.0]  # raw r would alternate 0,1,0,1,0,1
    lrn2 = Learner(Params(filter_window=2), random.Random(2).random)
    rs = []
    for x in noisy:
        lrn2.step(x)
        rs.append(lrn2.state % 2)
    # 2-means: 10, 11, 10.5, 11, 11.5, 12
    assert rs == [0, 1, 0, 1, 1, 1] and lrn2.previous_reading == 12.0


def test_decay_schedule_follows_the_recursion_and_never_rises():
    p = Params(epsilon_schedule="decay", epsilon=0.4, epsilon_decay=0.5, epsilon_min=0.06)
    lrn = Learner(p, random.Random(3).random)
    seen = []
    for k in range(6):
        lrn.step(float(k))
        seen.append(lrn.epsilon_used)
    assert seen == [0.4, 0.2, 0.1, 0.06, 0.06, 0.06]
    low = Learner(Params(epsilon_schedule="decay", epsilon=0.01, epsilon_min=0.2),
                  random.Random(3).random)
    for k in range(5):
        low.step(float(k))
        assert low.epsilon_used == 0.01  # floor = min(epsilon_min, epsilon): never rises


def test_stay_explore_uses_the_explore_epsilon_below_the_best_reading():
    p = Params(epsilon_schedule="stay-explore", epsilon=0.01, epsilon_explore=0.5,
               stay_fraction=0.8)
    lrn = Learner(p, random.Random(4).random)
    modes = []
    for x in [10.0, 20.0, 17.0, 15.0, 15.9, 25.0, 19.0]:
        lrn.step(x)
        modes.append(lrn.epsilon_used)
    # best: 10, 20, 20, 20, 20, 25, 25; stay while x >= 0.8 * best
    assert modes == [0.01, 0.01, 0.01, 0.5, 0.5, 0.01, 0.5]
    neg = Learner(Params(epsilon_schedule="stay-explore", epsilon=0.0, epsilon_explore=1.0,
                         stay_fraction=0.5), random.Random(4).random)
    neg.step(-10.0)
    assert neg.epsilon_used == 0.0  # the best itself is always "stay", sign or not
    neg.step(-14.0)
    assert neg.epsilon_used == 0.0  # within 50 % of |best| below it
    neg.step(-16.0)
    assert neg.epsilon_used == 1.0


@pytest.mark.parametrize("mutate, word", [
    (lambda d: d.__setitem__("filter_readings", [1.0]), "filter_readings holds 1"),
    (lambda d: d["filter_readings"].__setitem__(0, float("nan")), "non-finite"),
    (lambda d: d.pop("epsilon_next"), "epsilon_next"),
    (lambda d: d.__setitem__("epsilon_next", 1.5), "epsilon_next"),
    (lambda d: d.pop("best_reading"), "best_reading"),
])
def test_from_dict_rejects_malformed_variant_state(mutate, word):
    p = Params(filter_window=3, epsilon_schedule="decay")
    if "best" in word:
        p = Params(epsilon_schedule="stay-explore")
    lrn = Learner(p)
    for x in (1.0, 2.0, 3.0, 4.0):
        lrn.step(x)
    d = lrn.to_dict()
    mutate(d)
    with pytest.raises(BadParameter, match=word):
        Learner.from_dict(d)


def test_window_mean_of_huge_readings_stays_finite():
    big = sys.float_info.max
    lrn = Learner(Params(filter_window=3), random.Random(1).random)
    for x in (big, big, big, -big, big):
        lrn.step(x)
        assert math.isfinite(lrn.previous_reading)
    assert lrn.previous_reading == big / 3  # the sum of (big, -big, big) is finite: / 3
    d = json.loads(json.dumps(lrn.to_dict(), allow_nan=False))
    assert Learner.from_dict(d).to_dict() == lrn.to_dict()
    lrn.step(big)  # window (-big, big, big): finite sum again
    lrn.step(big)  # window (big, big, big): overflows, then x_i / 3 summed
    assert lrn.previous_reading == big / 3 + big / 3 + big / 3 or lrn.previous_reading == big


def test_state_written_before_the_variants_still_loads():
    d = Learner().to_dict()
    for key in ("filter_readings", "epsilon_next", "epsilon_used", "best_reading"):
        d.pop(key)
    assert Learner.from_dict(d).to_dict() == Learner().to_dict()


def test_step_builds_no_container():
    assert container_builds(Learner.step) == []


@pytest.mark.parametrize("extra", ALL[1:], ids=IDS[1:])
def test_every_variant_allocates_nothing_per_decision(extra):
    lrn = Learner(Params(**dict(extra, epsilon=0.2)), random.Random(8).random)
    assert_allocation_free(learner_run(lrn), few=3_000, many=12_000)


def test_the_default_learner_holds_no_variant_object():
    """The seam: at the defaults the thesis rule runs alone (variants is None); any
    variant builds one Variants object, once, that holds the variants' state."""
    assert Learner().variants is None
    assert variants.build(Params()) is None
    for entry in NAMED:
        lrn = Learner(Params(**entry.variant))
        assert isinstance(lrn.variants, variants.Variants), entry.name
    v = Learner(Params(reward_rule="active-penalty")).variants
    assert v.active_penalty and v.window == 1 and v.schedule == variants.STATIC
