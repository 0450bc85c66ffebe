"""Allocation-free decisions (issue 5, section 1; design.md "Embedded-friendly core").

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

import ast
import gc
import inspect
import random
import textwrap
import threading
import tracemalloc

import pytest

from minitaxis import Learner, LearnerController, Motion, Params, run_loop
from minitaxis import learner as learner_module
from minitaxis.variants import Variants
from minitaxis.ports import ManualClock, NullDrive

WARMUP = 2_000  # decisions before measuring (specialisation, free lists, first-step branch)
FEW = 10_000
MANY = 100_000
GROWTH_LIMIT_B = 400  # "within a few hundred bytes": number churn, not containers
PEAK_LIMIT_B = 1024  # the traced peak rises by less than 1 KiB
PEAK_SLACK_B = 128  # peak(MANY) may exceed peak(FEW) by at most this: it must not grow with n

READINGS = tuple(  # varied: a noisy climb and fall, with ties; cycled through
    round(50.0 + 30.0 * random.Random(7).random() * (1 if k % 97 < 60 else -1) + (k % 13), 1)
    for k in range(1000)
)
LEARNER_PARAMS = Params(epsilon=0.2)  # explore often, so both actions and all states occur


class Measure:
    """What ``n`` decisions did to the traced heap; see the module docstring."""

    def __init__(self, n, growth, peak_rise, new_objects, threads):
        self.n = n
        self.growth = growth  # traced bytes at the end minus at the start
        self.peak_rise = peak_rise  # traced peak minus traced bytes at the start
        self.new_objects = new_objects  # type names of GC-tracked objects born in the run, alive
        self.threads = threads  # other Python threads alive (tracemalloc sees theirs too)

    def __repr__(self):
        return ("Measure(n=%d, growth=%d B, peak_rise=%d B, new_objects=%r, other threads=%r)"
                % (self.n, self.growth, self.peak_rise, self.new_objects[:10], self.threads))


def measure(run, n):
    """Warm up with ``run(WARMUP)``, then measure ``run(n)``; ``run(k)`` makes k decisions.

    Every GC-tracked object that exists before the measured run is held alive
    (``held``), so no address can be reused: an object alive afterwards whose
    ``id`` was not there before was created by a decision and outlived it,
    even where a decision replaces the one before it (free lists included).
    """
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()  # a collection would hide garbage and move the peak
    tracemalloc.start()
    try:
        run(WARMUP)
        held = gc.get_objects()
        held_ids = set(id(o) for o in held)
        tracemalloc.reset_peak()
        start, _ = tracemalloc.get_traced_memory()
        run(n)
        end, peak = tracemalloc.get_traced_memory()
        now = gc.get_objects()
        new_objects = [type(o).__name__ for o in now
                       if id(o) not in held_ids and o is not held and o is not held_ids]
    finally:
        tracemalloc.stop()
        if enabled:
            gc.enable()
    others = [t.name for t in threading.enumerate() if t is not threading.current_thread()]
    return Measure(n, end - start, peak - start, sorted(new_objects), others)


def assert_allocation_free(run, few=FEW, many=MANY):
    """The checks of the module docstring, for ``few`` and for ``many`` decisions."""
    measures = []
    for n in (few, many):
        m = measure(run, n)
        assert abs(m.growth) <= GROWTH_LIMIT_B, m
        assert m.peak_rise < PEAK_LIMIT_B, m
        assert m.new_objects == [], m
        measures.append(m)
    assert measures[1].peak_rise <= measures[0].peak_rise + PEAK_SLACK_B, measures
    return measures


# -- the decisions under test ---------------------------------------------------------------

def learner_run(learner, readings=READINGS):
    """``run(k)``: k learner decisions, cycling through ``readings``."""
    step = learner.step
    size = len(readings)

    def run(k):
        i = 0
        for _ in range(k):
            step(readings[i])
            i += 1
            if i == size:
                i = 0
    return run


class CycleSensor:
    """An in-memory sensor: returns precomputed readings in turn, allocating nothing."""

    __slots__ = ("_values", "_i")

    def __init__(self, values):
        self._values = values
        self._i = 0

    def read(self):
        i = self._i
        self._i = i + 1 if i + 1 < len(self._values) else 0
        return self._values[i]


class NoHazard:
    __slots__ = ()

    def hazard(self):
        return None


def loop_run(controller):
    """``run(k)``: one ``run_loop`` call of k decisions with in-memory ports."""
    sensor = CycleSensor(READINGS)
    drive = NullDrive()
    clock = ManualClock()
    hazards = NoHazard()

    def run(k):
        run_loop(controller, sensor, drive, clock, interval=0.5, max_steps=k, hazards=hazards)
    return run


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

_BUILDERS = (ast.List, ast.Tuple, ast.Dict, ast.Set, ast.ListComp, ast.DictComp, ast.SetComp,
             ast.GeneratorExp, ast.JoinedStr, ast.Lambda)
_CONSTRUCTORS = {"list", "dict", "tuple", "set", "frozenset", "bytearray", "bytes", "object",
                 "str", "repr", "sorted", "reversed", "enumerate", "zip", "map", "filter",
                 "range"}


def container_builds(func, only_loop_body=False):
    """Source lines in ``func`` that build a container outside the error paths
    (``raise`` statements and the exception tuples of ``except`` clauses).

    With ``only_loop_body`` the check is limited to the body of the function's
    (first) ``while``/``for`` loop: the per-decision part of a loop function.
    Assignment targets (``a, b = ...`` unpacking) build nothing and are skipped.
    """
    source = textwrap.dedent(inspect.getsource(func))
    tree = ast.parse(source)
    root = tree.body[0]
    if only_loop_body:
        root = next(n for n in ast.walk(root) if isinstance(n, (ast.While, ast.For)))
    hits = []

    def visit(node, in_raise):
        if isinstance(node, ast.Raise):
            in_raise = True
        if isinstance(node, ast.ExceptHandler) and node.type is not None:
            visit_all(node.body, in_raise)  # `except (A, B):` builds its tuple only on error
            return
        if not in_raise:
            built = isinstance(node, _BUILDERS) and not isinstance(getattr(node, "ctx", None),
                                                                    ast.Store)
            called = (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                      and node.func.id in _CONSTRUCTORS)
            if built or called:
                hits.append("%s line %d: %s" % (func.__qualname__, node.lineno,
                                                source.splitlines()[node.lineno - 1].strip()))
        visit_all(ast.iter_child_nodes(node), in_raise)

    def visit_all(nodes, in_raise):
        for child in nodes:
            visit(child, in_raise)

    visit(root, False)
    return hits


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
