"""Hostile inputs to the core: one-line errors, never a traceback or a NaN in the state.

Covers Params (huge ints, numpy scalars, non-dicts), Learner.step (numpy
scalars alike with Params), the random source (checked at its first draw)
and Learner.from_dict (every field validated, naming it).
"""

import json
import math
import random

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from minitaxis import BadParameter, BadReading, Learner, Motion, Params
from minitaxis.params import NAMES
from minitaxis.setting import check_number


# -- Params: huge ints, numpy scalars --------------------------------------------------------

@pytest.mark.parametrize("name", ["epsilon", "learning_rate", "discount", "passive_penalty",
                                  "p_active_to_passive", "epsilon_decay"])
@pytest.mark.parametrize("value", [10**400, -10**400, 10**308 * 10])
def test_huge_ints_are_a_one_line_bad_parameter(name, value):
    with pytest.raises(BadParameter) as e:
        Params(**{name: value})
    text = str(e.value)
    assert "\n" not in text and name in text and len(text) < 200, text
    assert "finite" in text


def test_huge_ints_in_motion_and_settings_too():
    with pytest.raises(BadParameter, match="active_speed"):
        Motion(active_speed=10**400)
    with pytest.raises(BadParameter, match="x="):
        check_number("x", 10**999, 0.0, 1.0)


@pytest.mark.parametrize("make", [np.float32, np.float64, np.int64, np.int32, np.uint8])
def test_numpy_scalars_accepted_alike_by_params_and_step(make):
    one = make(1)
    p = Params(epsilon=make(0) if make not in (np.float32, np.float64) else make(0.25),
               learning_rate=one, initial_phase=make(0), filter_window=make(2)
               if make in (np.int64, np.int32, np.uint8) else 1)
    assert type(p.epsilon) is float and type(p.learning_rate) is float
    assert type(p.initial_phase) is int and type(p.filter_window) is int
    lrn = Learner(p, rng=random.Random(1).random)
    ref = Learner(Params(**p.to_dict()), rng=random.Random(1).random)
    for k in range(50):
        lrn.step(make(k % 7))
        ref.step(float(make(k % 7)))
    assert lrn.to_dict() == ref.to_dict()
    assert json.dumps(lrn.to_dict())  # plain Python numbers only


@pytest.mark.parametrize("value", [np.bool_(True), np.bool_(False), True])
def test_bools_rejected_alike_by_params_and_step(value):
    with pytest.raises(BadParameter):
        Params(epsilon=value)
    with pytest.raises(BadReading):
        Learner().step(value)


def test_float_filter_window_and_fractional_phase_rejected():
    for kwargs in ({"filter_window": 2.0}, {"filter_window": np.float32(2)},
                   {"initial_phase": 0.5}, {"initial_phase": np.int64(2)}):
        with pytest.raises(BadParameter, match=list(kwargs)[0]):
            Params(**kwargs)


@pytest.mark.parametrize("bad", [5, "x", [1], None])
def test_params_from_dict_needs_a_dict(bad):
    with pytest.raises(BadParameter, match="params"):
        Params.from_dict(bad)


# -- the random source: checked at its first draw --------------------------------------------

@pytest.mark.parametrize("source, shown", [
    (lambda: 1.5, "1.5"), (lambda: -0.25, "-0.25"), (lambda: None, "None"),
    (lambda: 1, "1"), (lambda: float("nan"), "nan"), (lambda: 1.0, "1.0"), (lambda: "0.5", "'0.5'"),
])
def test_a_bad_random_source_is_named_at_its_first_draw(source, shown):
    lrn = Learner(rng=source)
    before = lrn.to_dict()
    with pytest.raises(BadParameter) as e:
        lrn.step(1.0)
    text = str(e.value)
    assert text.startswith("rng ") and "returned " + shown in text and "[0, 1)" in text, text
    assert "\n" not in text
    assert lrn.to_dict() == before  # nothing changed


def test_a_restored_learner_checks_its_new_source_too():
    lrn = Learner(rng=random.Random(1).random)
    for x in (1.0, 2.0, 3.0):
        lrn.step(x)
    d = lrn.to_dict()
    restored = Learner.from_dict(d, rng=lambda: 2.0)
    with pytest.raises(BadParameter, match="returned 2.0"):
        restored.step(4.0)
    assert restored.to_dict() == d


def test_after_the_first_draw_the_source_is_called_directly():
    source = random.Random(3).random
    lrn = Learner(rng=source)
    assert lrn._random is not source  # the one-shot check
    lrn.step(1.0)
    assert lrn._random is source  # no per-decision cost afterwards
    ref = Learner(rng=random.Random(3).random)
    ref.step(1.0)
    for k in range(100):
        assert lrn.step(float(k % 5)) == ref.step(float(k % 5))


def test_numpy_generator_floats_are_a_fine_source():
    """np.float64 draws are floats: the learner takes them, and decides exactly as it does
    on the same numbers as Python floats (the first-draw check passes them, no per-step
    cost follows)."""
    source = np.random.default_rng(1).random
    lrn = Learner(Params(epsilon=0.5), rng=source)  # explore often: every draw matters
    same = np.random.default_rng(1)
    ref = Learner(Params(epsilon=0.5), rng=lambda: float(same.random()))
    readings = [float(k % 7) + 0.25 * (k % 3) for k in range(200)]
    phases = [lrn.step(x) for x in readings]
    assert phases == [ref.step(x) for x in readings]
    assert lrn.to_dict() == ref.to_dict()
    assert lrn._random is source  # after the checked first draw, called directly
    assert set(phases) == {0, 1}  # both phases occur: the draws were used


# -- from_dict: every field ----------------------------------------------------------------

def _state():
    lrn = Learner(Params(epsilon=0.3), rng=random.Random(2).random)
    for k in range(30):
        lrn.step(float(k % 4))
    return lrn.to_dict()


@pytest.mark.parametrize("field, value", [
    ("q", {"a": 1}), ("q", [[0.0, 0.0]] * 3), ("q", [{"a": 0.0, "b": 0.0}] + [[0.0, 0.0]] * 3),
    ("q", [[0.0, 0.0, 0.0]] + [[0.0, 0.0]] * 3), ("q", [[True, 0.0]] + [[0.0, 0.0]] * 3),
    ("q", [["0", 0.0]] + [[0.0, 0.0]] * 3), ("q", [[1e305, 0.0]] + [[0.0, 0.0]] * 3),
    ("q", "x"), ("phase", 2), ("phase", True), ("phase", 0.5), ("state", 4), ("state", "1"),
    ("action", -1), ("reward", float("nan")), ("reward", 1.0), ("reward", -3.0),
    ("memory", float("inf")), ("memory", None), ("previous_reading", "2"),
    ("previous_reading", float("nan")), ("previous_reading", None), ("steps", -1),
    ("steps", 2.5), ("steps", True), ("steps", 0), ("format", True), ("format", 2),
    ("params", 5), ("params", "x"), ("params", {"epsilon": 2.0}), ("filter_readings", "x"),
    ("filter_readings", [1.0]), ("epsilon_next", 1.5), ("epsilon_used", -0.2),
    ("epsilon_used", "0.1"), ("best_reading", float("nan")), ("best_reading", "1"), ("extra", 1),
])
def test_from_dict_rejects_each_bad_field_in_one_line(field, value):
    d = _state()
    d[field] = value
    with pytest.raises(BadParameter) as e:
        Learner.from_dict(d)
    text = str(e.value)
    assert "\n" not in text and len(text) < 400, text
    assert field.split("[")[0] in text or (field == "params" and "epsilon" in text), text


@pytest.mark.parametrize("missing", ["q", "phase", "steps", "params", "format"])
def test_from_dict_names_a_missing_field(missing):
    d = _state()
    del d[missing]
    with pytest.raises(BadParameter, match=missing):
        Learner.from_dict(d)


@pytest.mark.parametrize("bad", [None, 5, "x", [1, 2]])
def test_from_dict_of_a_non_dict(bad):
    with pytest.raises(BadParameter, match="expected a dict"):
        Learner.from_dict(bad)


def test_from_dict_checks_variant_state():
    decay = Learner(Params(epsilon_schedule="decay", epsilon=0.5, epsilon_min=0.1),
                    rng=random.Random(1).random)
    for k in range(10):
        decay.step(float(k))
    d = decay.to_dict()
    assert Learner.from_dict(d).to_dict() == d
    for value in (-0.05, 1.5, float("inf")):
        with pytest.raises(BadParameter, match="epsilon_next"):
            Learner.from_dict(dict(d, epsilon_next=value))
    stay = Learner(Params(epsilon_schedule="stay-explore"), rng=random.Random(1).random)
    for x in (3.0, 5.0, 4.0):
        stay.step(x)
    d = stay.to_dict()
    with pytest.raises(BadParameter, match="best_reading"):
        Learner.from_dict(dict(d, best_reading=1.0))  # below the last compared reading
    assert Learner.from_dict(d).to_dict() == d


def test_a_state_saved_with_other_parameters_continues():
    """As minitaxis run --resume --override-params does: the old variant values are in range,
    so the learner continues with the new parameters from the saved state."""
    lrn = Learner(Params(epsilon_schedule="decay", epsilon=0.5), rng=random.Random(1).random)
    for k in range(10):
        lrn.step(float(k))
    d = dict(lrn.to_dict(), params=Params(epsilon=0.2).to_dict())
    restored = Learner.from_dict(d, rng=random.Random(2).random)
    restored.step(3.0)
    assert restored.epsilon_used == 0.2


finite = st.floats(allow_nan=False, allow_infinity=False)
junk = st.one_of(st.none(), st.booleans(), st.text(max_size=5), finite,
                 st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                 st.lists(finite, max_size=3), st.dictionaries(st.text(max_size=3), finite,
                                                               max_size=2))


@settings(max_examples=300, deadline=None)
@given(field=st.sampled_from(sorted(_state())), value=junk)
def test_from_dict_never_tracebacks_and_never_holds_a_nan(field, value):
    d = _state()
    d[field] = value
    try:
        lrn = Learner.from_dict(d, rng=random.Random(0).random)
    except BadParameter as e:
        assert "\n" not in str(e)
        return
    state = lrn.to_dict()
    for row in state["q"]:
        assert all(math.isfinite(v) for v in row)
    for key in ("reward", "memory"):
        assert math.isfinite(state[key])
    lrn.step(1.0)  # and it keeps working


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(NAMES), value=junk)
def test_params_never_traceback(name, value):
    try:
        p = Params(**{name: value})
    except BadParameter as e:
        assert "\n" not in str(e) and len(str(e)) < 300
        return
    assert Params.from_dict(json.loads(json.dumps(p.to_dict()))) == p
