"""The batch engine's learner and motion against the core's, bit for bit.

For random parameters (variants included), random readings (with ties, signed
zeros and repeats), random uniforms and random subsets of deciding robots,
every robot of :class:`sim.batch_learner.BatchLearner` must take the same
phases, states, actions and rewards and end with the same Q-table as a
:class:`minitaxis.Learner` fed that robot's readings and uniforms; and
:class:`sim.batch_controllers.motion.BatchMotion` the same commands as :class:`minitaxis.motion.Motion`.
"""


import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from minitaxis import BadReading, Learner, Params
from minitaxis.errors import BadParameter
from minitaxis.motion import Motion
from sim.batch_controllers.motion import BatchMotion
from sim.batch_learner import BatchLearner
from support import Replay, bits

unit = st.floats(0.0, 1.0)
probability = st.one_of(st.sampled_from([0.0, 1.0, 0.5]), unit)


@st.composite
def learner_params(draw, variant):
    kw = dict(learning_rate=draw(st.one_of(st.just(1.0), st.floats(1e-6, 1.0))),
              discount=draw(st.one_of(st.sampled_from([0.0, -0.0]), st.floats(0.0, 0.999))),
              epsilon=draw(probability),
              p_active_to_passive=draw(probability),
              p_passive_to_active=draw(probability),
              passive_penalty=draw(st.one_of(st.sampled_from([-2.0, -0.0, 0.0]),
                                             st.floats(-1e6, 0.0))),
              initial_phase=draw(st.sampled_from([0, 1])))
    kw.update(variant)
    if variant.get("epsilon_schedule") == "decay":
        kw["epsilon_decay"] = draw(st.floats(0.5, 1.0))
        kw["epsilon_min"] = draw(unit)
    if variant.get("epsilon_schedule") == "stay-explore":
        kw["epsilon_explore"] = draw(unit)
        kw["stay_fraction"] = draw(unit)
    return Params(**kw)


VARIANTS = [{}, {"reward_rule": "active-penalty"}, {"filter_window": 3},
            {"epsilon_schedule": "decay"}, {"epsilon_schedule": "stay-explore"},
            {"reward_rule": "active-penalty", "filter_window": 2, "epsilon_schedule": "decay"}]


@st.composite
def scenario(draw):
    variant = draw(st.sampled_from(VARIANTS))
    n = draw(st.integers(1, 40))
    params = [draw(learner_params(variant)) for _ in range(n)]
    steps = draw(st.integers(1, 40))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    return params, steps, seed


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenario())
def test_batch_learner_equals_scalar_learner_bit_for_bit(case):
    params, steps, seed = case
    n = len(params)
    rng = np.random.default_rng(seed)
    levels = np.array([-1.0, -0.0, 0.0, 0.5, 1.0, 2.0])  # ties and signed zeros on purpose
    readings = np.where(rng.random((steps, n)) < 0.5, levels[rng.integers(0, 6, (steps, n))],
                        rng.normal(0.0, 10.0, (steps, n)))
    uniforms = rng.random((steps, n, 3))
    uniforms[rng.random((steps, n, 3)) < 0.1] = 0.0
    deciding = rng.random((steps, n)) < 0.8
    deciding[0] = True  # every robot decides at the first slot, as in the engine
    batch = BatchLearner(params)
    sources = [Replay() for _ in range(n)]
    scalars = [Learner(p, src) for p, src in zip(params, sources)]
    for t in range(steps):
        idx = None if deciding[t].all() else np.flatnonzero(deciding[t])
        u = uniforms[t]
        if idx is not None and rng.random() < 0.5:  # the engine's way: full arrays and skip
            x = np.where(deciding[t], readings[t], np.nan)  # a skipped reading is never read
            batch.step(x, u[:, 0], u[:, 1] < 0.5, u[:, 2], first=(t == 0),
                       skip=np.flatnonzero(~deciding[t]))
        else:
            sel = slice(None) if idx is None else idx
            batch.step(readings[t][sel], u[:, 0][sel], (u[:, 1] < 0.5)[sel], u[:, 2][sel],
                       idx=idx, first=(t == 0))
        for i in np.flatnonzero(deciding[t]):
            sources[i].values = [float(v) for v in u[i]]
            phase = scalars[i].step(float(readings[t, i]))
            assert sources[i].values == []  # exactly three draws
            assert phase == int(batch.phase[i])
            assert scalars[i].state == int(batch.state[i])
            assert scalars[i].action == int(batch.action[i])
            assert bits(scalars[i].reward) == bits(batch.reward[i])
            assert bits(scalars[i].memory) == bits(batch.memory[i])
            assert bits(scalars[i].previous_reading) == bits(batch.previous_reading[i])
            assert bits(scalars[i].epsilon_used) == bits(batch.epsilon_used[i])
    for i in range(n):
        got = [bits(v) for v in batch.q[i].reshape(-1)]
        want = [bits(v) for row in scalars[i].q for v in row]
        assert got == want
        assert scalars[i].steps == int(batch.steps[i])


@pytest.mark.parametrize("window", [2, 3, 5])
def test_a_window_sum_that_overflows_takes_the_scalar_fallback_bit_for_bit(window):
    """Readings near the float limit overflow the window's sum: every robot's compared value
    (the left-to-right sum of ``x_i / n``, clamped) and its decisions are the scalar's."""
    big = np.finfo(np.float64).max
    rng = np.random.default_rng(window)
    n, steps = 12, 30
    levels = np.array([big, -big, 0.9 * big, -0.6 * big, 1e308, 1.0, -3.0, 0.0])
    readings = levels[rng.integers(0, len(levels), (steps, n))]
    readings[:, 0] = big  # one robot that always overflows, one that never does
    readings[:, 1] = rng.normal(0.0, 1.0, steps)
    uniforms = rng.random((steps, n, 3))
    params = [Params(filter_window=window, epsilon=0.3) for _ in range(n)]
    batch = BatchLearner(params)
    sources = [Replay() for _ in range(n)]
    scalars = [Learner(p, src) for p, src in zip(params, sources)]
    overflowed = 0
    for t in range(steps):
        u = uniforms[t]
        batch.step(readings[t], u[:, 0], u[:, 1] < 0.5, u[:, 2], first=(t == 0))
        for i in range(n):
            sources[i].values = [float(v) for v in u[i]]
            assert scalars[i].step(float(readings[t, i])) == int(batch.phase[i])
            assert (scalars[i].state, scalars[i].action) == (int(batch.state[i]),
                                                              int(batch.action[i]))
            y = scalars[i].previous_reading
            assert bits(y) == bits(batch.previous_reading[i]), (t, i)
            assert np.isfinite(batch.previous_reading[i])
            overflowed += abs(y) >= 0.5 * big
    assert overflowed > steps  # the fallback was taken, many times
    for i in range(n):
        assert [bits(v) for v in batch.q[i].reshape(-1)] == [bits(v) for row in scalars[i].q
                                                              for v in row]


def test_rejected_reading_changes_nothing():
    batch = BatchLearner([Params(), Params()])
    batch.step(np.array([1.0, 2.0]), np.array([0.9, 0.9]), np.array([True, True]),
               np.array([0.9, 0.9]), first=True)
    before = (batch.q.copy(), batch.phase.copy(), batch.previous_reading.copy())
    with pytest.raises(BadReading, match="robot 1"):
        batch.step(np.array([1.0, float("nan")]), np.array([0.9, 0.9]),
                   np.array([True, True]), np.array([0.9, 0.9]))
    assert np.array_equal(batch.q, before[0]) and np.array_equal(batch.phase, before[1])
    assert np.array_equal(batch.previous_reading, before[2])


def test_mixed_variants_are_refused():
    with pytest.raises(BadParameter, match="filter_window"):
        BatchLearner([Params(), Params(filter_window=2)])


motion_rate = st.floats(0.0, 1.9)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 0.306), motion_rate, st.floats(0.0, 0.306), motion_rate,
                          motion_rate), min_size=1, max_size=20),
       st.integers(0, 2 ** 32 - 1))
def test_batch_motion_equals_scalar_motion_bit_for_bit(rows, seed):
    motions = []
    for active, noise, passive, a, b in rows:
        lo, hi = min(a, b), max(a, b)
        motions.append(Motion(None, active_speed=active, heading_noise=noise,
                              passive_speed=passive, turn_rate_min=lo, turn_rate_max=hi))
    n = len(motions)
    rng = np.random.default_rng(seed)
    batch = BatchMotion(motions)
    for _ in range(5):
        phase = rng.random(n) < 0.5
        u_rate, u_sign = rng.random(n), rng.random(n)
        v, w = batch.command(phase, u_rate, u_sign < 0.5)
        for i, m in enumerate(motions):
            m._rng = iter([float(u_rate[i]), float(u_sign[i])]).__next__
            m.command(int(phase[i]))
            assert bits(m.linear) == bits(v[i]) and bits(m.angular) == bits(w[i])
