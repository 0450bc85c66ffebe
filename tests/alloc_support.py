"""Measuring that decisions allocate nothing: shared by test_alloc, test_intlearner and test_variants.

- :func:`measure` / :func:`assert_allocation_free`: what ``n`` decisions did to the
  traced heap and the GC-tracked objects (see ``tests/test_alloc.py`` for the checks
  and the tests that show each one fails on an allocating step);
- :func:`learner_run` / :func:`loop_run`: ``run(k)`` callables making k decisions;
- :func:`container_builds`: the static check, source lines of a per-decision function
  that build a container outside the error paths.
"""

import ast
import gc
import inspect
import random
import textwrap
import threading
import tracemalloc

from minitaxis import Params, run_loop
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

    The collector stays off; a collection of the youngest generation after the
    warm-up moves every GC-tracked object alive then out of it, so what is in
    generation 0 after the measured run (``gc.get_objects(0)``) was created by a
    decision and outlived it, even where a decision replaces the one before it
    (free lists included): a cost in the objects born in the run, not in all the
    objects of the process (hundreds of thousands late in the suite).
    """
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()  # a collection would hide garbage and move the peak
    tracemalloc.start()
    try:
        run(WARMUP)
        gc.collect(0)  # what the warm-up left alive is now older than generation 0
        tracemalloc.reset_peak()
        start, _ = tracemalloc.get_traced_memory()
        run(n)
        end, peak = tracemalloc.get_traced_memory()
        young = gc.get_objects(0)  # taken before anything else is built
    finally:
        tracemalloc.stop()
        if enabled:
            gc.enable()
    new_objects = sorted(type(o).__name__ for o in young)
    others = [t.name for t in threading.enumerate() if t is not threading.current_thread()]
    return Measure(n, end - start, peak - start, new_objects, others)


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
