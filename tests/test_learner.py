"""The learner against the rule of docs/method.md: an independent reference and every listed invariant."""

import json
import math
import random

import pytest
from hypothesis import given, settings, strategies as st

from minitaxis import BadReading, Learner, Params
from minitaxis.params import NAMES
from support import bits


class Reference:
    """The rule of docs/method.md transcribed plainly, sharing no code with minitaxis.learner."""

    def __init__(self, p, rng):
        self.p, self.rng = p, rng
        self.Q = [[0.0, 0.0] for _ in range(4)]
        self.m = 0.0
        self.f = p["initial_phase"]
        self.prev = None
        self.s = None
        self.a = None
        self.R = None

    def step(self, reading):
        first = self.prev is None
        r = 0 if first else (1 if reading > self.prev else 0)
        if first:
            R = 0.0
        elif self.f == 0:
            R = 0.0 if r == 1 else self.p["passive_penalty"]
            self.m = R
        else:
            R = self.m / 2
            self.m = R
        s2 = 2 * self.f + r
        if not first:
            s, a = self.s, self.a
            self.Q[s][a] += self.p["learning_rate"] * (
                R + self.p["discount"] * max(self.Q[s2][0], self.Q[s2][1]) - self.Q[s][a])
        u_explore, u_action, u_switch = self.rng(), self.rng(), self.rng()
        if u_explore < self.p["epsilon"]:
            a2 = 1 if u_action < 0.5 else 0
        else:
            a2 = 0 if self.Q[s2][0] >= self.Q[s2][1] else 1
        if a2 == 1:
            self.f = 1 - self.f
        else:
            p = self.p["p_active_to_passive"] if self.f == 1 else self.p["p_passive_to_active"]
            if u_switch < p:
                self.f = 1 - self.f
        self.prev, self.s, self.a, self.R = reading, s2, a2, R
        return self.f



unit = st.floats(min_value=0.0, max_value=1.0)
params_st = st.fixed_dictionaries({
    "learning_rate": st.floats(min_value=1e-6, max_value=1.0),
    "discount": st.floats(min_value=0.0, max_value=0.999),
    "epsilon": unit,
    "p_active_to_passive": unit,
    "p_passive_to_active": unit,
    "passive_penalty": st.floats(min_value=-10.0, max_value=0.0),
    "initial_phase": st.sampled_from([0, 1]),
})
readings_st = st.lists(
    st.one_of(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False),
              st.integers(min_value=-5, max_value=5)),
    min_size=1, max_size=300)


def replay(seed):
    """A recorded stream: the same uniforms for both implementations."""
    r = random.Random(seed)
    return [r.random() for _ in range(3 * 400)]


def feeder(values):
    it = iter(values)
    return lambda: next(it)


@settings(max_examples=300, deadline=None)
@given(params_st, readings_st, st.integers(0, 2**32))
def test_matches_independent_reference_bit_for_bit(p, readings, seed):
    stream = replay(seed)
    ref = Reference(p, feeder(stream))
    lrn = Learner(Params(**p), feeder(stream))
    for x in readings:
        assert lrn.step(x) == ref.step(x)
        assert (lrn.state, lrn.action, bits(lrn.reward)) == (ref.s, ref.a, bits(ref.R))
        assert [bits(v) for row in lrn.q for v in row] == [bits(v) for row in ref.Q for v in row]
        assert bits(lrn.memory) == bits(ref.m)
    assert lrn.steps == len(readings)


def test_draws_exactly_three_uniforms_per_decision_in_order():
    calls = []

    def rng():
        calls.append(len(calls))
        return 0.99

    lrn = Learner(Params(epsilon=0.0), rng)
    for x in [1.0, 2.0, 1.0, 1.0, 5.0]:
        lrn.step(x)
    assert len(calls) == 15


def test_explore_uses_second_draw_and_switch_third():
    # u_explore < eps -> action from u_action; u_switch then unused for a=1.
    seq = iter([0.0, 0.2, 0.9])  # explore, action 1 (0.2 < 0.5), switch draw
    lrn = Learner(Params(epsilon=0.5, initial_phase=1), lambda: next(seq))
    assert lrn.step(1.0) == 0 and lrn.action == 1
    seq2 = iter([0.9, 0.0, 0.1])  # exploit (tie -> 0), Markov switch with u=0.1 < 0.6
    lrn2 = Learner(Params(epsilon=0.5, p_active_to_passive=0.6, initial_phase=1),
                   lambda: next(seq2))
    assert lrn2.step(1.0) == 0 and lrn2.action == 0


@settings(max_examples=100, deadline=None)
@given(params_st, readings_st, st.integers(0, 2**32))
def test_state_is_2f_plus_r_of_the_reading_just_consumed(p, readings, seed):
    lrn = Learner(Params(**p), random.Random(seed).random)
    prev = None
    for x in readings:
        f = lrn.phase
        lrn.step(x)
        r = 0 if prev is None else int(x > prev)
        assert lrn.state == 2 * f + r and 0 <= lrn.state <= 3
        prev = x


@settings(max_examples=100, deadline=None)
@given(params_st, readings_st, st.integers(0, 2**32))
def test_q_stays_within_contraction_bounds(p, readings, seed):
    lrn = Learner(Params(**p), random.Random(seed).random)
    low = p["passive_penalty"] / (1 - p["discount"])
    for x in readings:
        lrn.step(x)
        assert p["passive_penalty"] <= lrn.reward <= 0.0
        for row in lrn.q:
            for v in row:
                assert low - 1e-12 <= v <= 0.0


@settings(max_examples=100, deadline=None)
@given(params_st, st.integers(0, 2**32), st.integers(2, 60))
def test_active_reward_halves_and_keeps_its_sign(p, seed, n):
    # Start mid-run: active, memory holding a passive penalty; no Markov switching.
    p = dict(p, epsilon=0.0, p_active_to_passive=0.0)
    d = Learner(Params(**p)).to_dict()
    d.update(phase=1, memory=p["passive_penalty"], previous_reading=0.0, steps=5)
    lrn = Learner.from_dict(d, random.Random(seed).random)
    m = lrn.memory
    for i in range(n):
        if lrn.phase != 1:  # a learned forced switch ends the run of active steps
            break
        lrn.step(float(i % 3))
        assert lrn.reward == m / 2
        assert lrn.reward == 0.0 or (lrn.reward < 0) == (m < 0)
        assert abs(lrn.reward) <= abs(m)
        m = lrn.reward


def test_epsilon_zero_takes_argmax_ties_to_zero():
    lrn = Learner(Params(epsilon=0.0, p_active_to_passive=0.0, p_passive_to_active=0.0,
                         initial_phase=1), random.Random(3).random)
    lrn.step(1.0)
    assert lrn.action == 0  # all zeros: tie -> 0
    # s' = 3 (active, improving); make Q[3][1] strictly best via state restore
    d = lrn.to_dict()
    d["q"][3] = [-1.0, -0.5]
    d["q"][2] = [-0.5, -0.5]
    l2 = Learner.from_dict(d, random.Random(4).random)
    l2.step(2.0)  # improving -> s' = 3 -> argmax 1 (forced switch)
    assert l2.state == 3 and l2.action == 1 and l2.phase == 0


@settings(max_examples=100, deadline=None)
@given(params_st, readings_st, st.integers(0, 2**32))
def test_switching_rules(p, readings, seed):
    never = Learner(Params(**dict(p, p_active_to_passive=0.0, p_passive_to_active=0.0)),
                    random.Random(seed).random)
    always = Learner(Params(**dict(p, p_active_to_passive=1.0, p_passive_to_active=1.0)),
                     random.Random(seed).random)
    for x in readings:
        for lrn, markov_flips in ((never, False), (always, True)):
            f = lrn.phase
            lrn.step(x)
            if lrn.action == 1:
                assert lrn.phase == 1 - f
            else:
                assert lrn.phase == (1 - f if markov_flips else f)


bad_readings = [float("nan"), float("inf"), -float("inf"), None, "3.0", b"1", [1.0], True,
                object(), complex(1, 0), 10**400]


def _reading_id(value):
    """A test id that is the same in every process (an object's repr holds its address)."""
    return type(value).__name__ if type(value) is object else repr(value)


@pytest.mark.parametrize("bad", bad_readings, ids=_reading_id)
def test_rejected_reading_changes_nothing(bad):
    a = Learner(Params(epsilon=0.3), random.Random(7).random)
    b = Learner(Params(epsilon=0.3), random.Random(7).random)
    for x in (1.0, 0.5, 2.0):
        a.step(x)
        b.step(x)
    before = json.dumps(a.to_dict())
    with pytest.raises(ValueError) as info:
        a.step(bad)
    assert isinstance(info.value, BadReading)
    assert json.dumps(a.to_dict()) == before
    for x in (3.0, 1.0, 1.0, 4.0):
        assert a.step(x) == b.step(x)
    assert a.to_dict() == b.to_dict()


@settings(max_examples=50, deadline=None)
@given(params_st, readings_st, st.integers(0, 2**32),
       st.lists(st.sampled_from([float("nan"), None, "x", float("inf")]), max_size=5))
def test_rejected_readings_interleaved_are_invisible(p, readings, seed, bads):
    a = Learner(Params(**p), random.Random(seed).random)
    b = Learner(Params(**p), random.Random(seed).random)
    for i, x in enumerate(readings):
        if i < len(bads):
            with pytest.raises(ValueError):
                a.step(bads[i])
        assert a.step(x) == b.step(x)
    assert a.to_dict() == b.to_dict()


@settings(max_examples=50, deadline=None)
@given(params_st, readings_st, st.integers(0, 2**32))
def test_same_inputs_same_results(p, readings, seed):
    runs = []
    for _ in range(2):
        lrn = Learner(Params(**p), random.Random(seed).random)
        runs.append([(lrn.step(x), lrn.state, lrn.action, bits(lrn.reward)) for x in readings]
                    + [tuple(bits(v) for row in lrn.q for v in row)])
    assert runs[0] == runs[1]


@settings(max_examples=50, deadline=None)
@given(params_st, readings_st, st.integers(0, 2**32), st.data())
def test_restored_mid_run_continues_exactly(p, readings, seed, data):
    cut = data.draw(st.integers(0, len(readings)))
    rng = random.Random(seed)
    orig = Learner(Params(**p), rng.random)
    for x in readings[:cut]:
        orig.step(x)
    saved = json.loads(json.dumps(orig.to_dict()))  # through real JSON
    rng_copy = random.Random()
    rng_copy.setstate(rng.getstate())
    restored = Learner.from_dict(saved, rng_copy.random)
    for x in readings[cut:]:
        assert restored.step(x) == orig.step(x)
    assert restored.to_dict() == orig.to_dict()


def test_q_is_a_copy():
    lrn = Learner()
    lrn.step(1.0)
    lrn.step(0.0)
    q = lrn.q
    q[0][0] = 123.0
    q.append([1, 2])
    assert lrn.q != q and len(lrn.q) == 4 and all(len(r) == 2 for r in lrn.q)


def test_read_only_attributes():
    lrn = Learner()
    for name in ("phase", "state", "action", "reward", "steps", "q"):
        with pytest.raises(AttributeError):
            setattr(lrn, name, 1)


def test_reset_returns_to_start():
    p = Params(initial_phase=0)
    lrn = Learner(p, random.Random(1).random)
    for x in (1.0, 0.0, 2.0, 3.0):
        lrn.step(x)
    lrn.reset()
    assert lrn.q == [[0.0, 0.0]] * 4 and lrn.steps == 0 and lrn.phase == 0
    assert lrn.memory == 0.0 and lrn.previous_reading is None


def test_default_rng_is_random_0():
    a = Learner()
    b = Learner(rng=random.Random(0).random)
    for x in (1.0, 2.0, 0.5, 0.5, 3.0, 1.0) * 20:
        assert a.step(x) == b.step(x)
    assert a.to_dict() == b.to_dict()


@pytest.mark.parametrize("mutate, word", [
    (lambda d: d.pop("q"), "incomplete"),
    (lambda d: d.__setitem__("q", [[0.0, 0.0]] * 3), "4 rows"),
    (lambda d: d["q"][0].__setitem__(0, float("nan")), "non-finite"),
    (lambda d: d.__setitem__("phase", 2), "phase"),
    (lambda d: d.__setitem__("steps", -1), "steps"),
    (lambda d: d.__setitem__("format", 99), "format"),
    (lambda d: d["params"].__setitem__("epsilon", 3), "epsilon"),
])
def test_from_dict_rejects_malformed_state(mutate, word):
    d = Learner().to_dict()
    mutate(d)
    with pytest.raises(ValueError, match=word):
        Learner.from_dict(d)


def test_constructor_rejects_bad_arguments():
    with pytest.raises(ValueError, match="params"):
        Learner(params={"epsilon": 0.1})
    with pytest.raises(ValueError, match="rng"):
        Learner(rng=0.5)


def test_to_dict_is_json_and_names_every_parameter():
    d = Learner().to_dict()
    assert json.loads(json.dumps(d, allow_nan=False)) == d
    assert set(d["params"]) == set(NAMES)
    assert not any(isinstance(v, float) and math.isnan(v) for v in d.values())
