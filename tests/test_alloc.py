"""Allocation-free decisions (docs/microcontroller.md, "Allocation-free decisions").

A decision (``Learner.step``, and the control loop's read -> act -> command
path) must create no container or instance that outlives it. Measured with
``tracemalloc`` and ``gc.get_objects()`` over many decisions on varied
readings, after a warm-up:

* the traced memory ends within a few hundred bytes of where it started
  (CPython's own number objects churn: a new float or a counter above 256
  replaces the old one; that is not growth);
* the traced peak rises by less than 1 KiB and does not grow with the number
  of decisions (10 000 vs 100 000);
* ``gc.get_objects()`` counts no new container or instance: no GC-tracked
  object (list, dict, tuple, set, instance) created by the decisions is alive
  afterwards, not even one that replaces its predecessor at every decision.

Short-lived containers, created and freed inside one decision, leave no trace
in either measure, so the per-decision functions are also checked statically:
their code builds no container display and calls no container constructor
outside ``raise`` statements.

Each measure is shown to fail on a deliberately allocating step.
"""

import random

import pytest

from alloc_support import (FEW, GROWTH_LIMIT_B, LEARNER_PARAMS, MANY, READINGS, WARMUP,
                           assert_allocation_free, container_builds, learner_run, loop_run,
                           measure)
from minitaxis import Learner, LearnerController, Motion, Params, run_loop
from minitaxis import learner as learner_module
from minitaxis.variants import Variants


def _visits(params, readings):
    """States and actions a learner visits on ``readings`` (unmeasured; shows they vary)."""
    learner = Learner(params, rng=random.Random(3).random)
    seen = set()
    for x in readings:
        learner.step(x)
        seen.add((learner.state, learner.action))
    return seen


def test_readings_are_varied():
    seen = _visits(LEARNER_PARAMS, READINGS * 3)
    assert set(s for s, _ in seen) == {0, 1, 2, 3}
    assert set(a for _, a in seen) == {0, 1}


def test_learner_step_allocates_nothing():
    learner = Learner(LEARNER_PARAMS, rng=random.Random(3).random)
    assert_allocation_free(learner_run(learner))
    assert learner.steps == 2 * WARMUP + FEW + MANY
    assert any(v != 0.0 for row in learner.q for v in row)  # the Q-table was really updated


def test_learner_step_allocates_nothing_with_every_branch_forced():
    # epsilon 1 with both switch probabilities 1, then epsilon 0 with both 0
    for params in (Params(epsilon=1.0, p_active_to_passive=1.0, p_passive_to_active=1.0),
                   Params(epsilon=0.0, p_active_to_passive=0.0, p_passive_to_active=0.0,
                          initial_phase=0)):
        assert_allocation_free(learner_run(Learner(params, rng=random.Random(4).random)),
                               many=3 * FEW)


def test_control_loop_decision_allocates_nothing():
    learner = Learner(LEARNER_PARAMS, rng=random.Random(5).random)
    controller = LearnerController(learner, Motion(rng=random.Random(6).random))
    assert_allocation_free(loop_run(controller))
    assert learner.steps == 2 * WARMUP + FEW + MANY


# -- the measures can fail ---------------------------------------------------------------

class HistoryLearner(Learner):
    """Deliberately allocating: keeps every reading (growth)."""

    __slots__ = ("history",)

    def __init__(self, *args, **kwargs):
        Learner.__init__(self, *args, **kwargs)
        self.history = []

    def step(self, reading):
        self.history.append(reading)
        return Learner.step(self, reading)


class SnapshotLearner(Learner):
    """Deliberately allocating: a fresh list per decision replaces the last one
    (no growth, but a container built by a decision outlives it)."""

    __slots__ = ("last",)

    def step(self, reading):
        f = Learner.step(self, reading)
        self.last = [self.state, self.action]
        return f


class Record:
    __slots__ = ("state", "action")

    def __init__(self, state, action):
        self.state = state
        self.action = action


class RecordLearner(SnapshotLearner):
    """Deliberately allocating: a fresh instance per decision replaces the last one."""

    __slots__ = ()

    def step(self, reading):
        f = Learner.step(self, reading)
        self.last = Record(self.state, self.action)
        return f


def test_measure_detects_growth():
    m = measure(learner_run(HistoryLearner(rng=random.Random(3).random)), FEW)
    assert m.growth > FEW * 8, m  # one list slot per decision at least


@pytest.mark.parametrize("cls, kind", [(SnapshotLearner, "list"), (RecordLearner, "Record")])
def test_measure_detects_a_container_that_outlives_its_decision(cls, kind):
    m = measure(learner_run(cls(rng=random.Random(3).random)), FEW)
    assert m.new_objects == [kind], m
    assert abs(m.growth) <= GROWTH_LIMIT_B  # invisible to the byte counts alone
    with pytest.raises(AssertionError):
        assert_allocation_free(learner_run(cls(rng=random.Random(3).random)))


# -- static check: no container built per decision, even a short-lived one ------------------

def test_per_decision_code_builds_no_container():
    hits = []
    for func in (Learner.step, Variants.compared, Variants._mean_of_parts, Variants.epsilon,
                 learner_module.as_reading, learner_module.FirstDrawCheck.__call__,
                 Motion.command, LearnerController.act):
        hits += container_builds(func)
    hits += container_builds(run_loop, only_loop_body=True)
    assert hits == []


def test_static_check_detects_a_short_lived_container():
    def step(self, reading):
        a, b = self.pair  # unpacking: allowed
        if reading != reading:
            raise ValueError("bad %r" % (reading,))  # error path: allowed
        best = max((a, b))  # a tuple built and dropped within the decision
        return best

    hits = container_builds(step)
    assert len(hits) == 1 and "max((a, b))" in hits[0], hits
