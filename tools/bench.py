#!/usr/bin/env python3
"""Benchmarks of minitaxis: one table, every figure beside
its baseline, both measured in the same run.

Usage::

    python tools/bench.py               # every row group
    python tools/bench.py --only core   # one group (a prefix of its name)

The table is built from *row groups*: each is a function ``group(args) ->
(list[Row], list[str] notes)`` listed in :data:`GROUPS` with a name. To add one (the scalar
simulator, the batch engine at N = 1/100/10 000, peak memory), write the
function, keep it under ~30 s, and append ``("name", function)`` to
:data:`GROUPS`; a group's first row is the figure, the rows after it its
baselines or variants, each with a ``ratio`` to the first row where that means
something.

Group "core decision": the median time of one decision (``Learner.step``)
beside two implementations of the same rule run on the same readings and the
same random stream: a numpy 4x2 Q-table (``np.argmax``/``np.max``, as most
RL code keeps it) and a plain, readable pure-Python one written without care
for speed. Before timing, all of them are run side by side and must make the
same decisions and end with the same Q-table, bit for bit. Two reference rows
show what bounds the figure on this machine: a hand-tuned probe of the rule
(no variants, no type checks beyond "finite float") and the floor of any
implementation, a method call with its three random draws.

Group "scalar simulator": simulated seconds per wall second of one 800 s run
of ``sim.engine.run`` (the core's ``run_loop``) per scenario, default rates,
no trace output (and once with the trace CSV written to memory). Group "batch
engine": ``sim.batch.run_jobs`` at N = 10,000 / 100 / 1 robots and 800 s vs
200 s runs, other scenarios at N = 10,000, and the scalar engine on the same
jobs as the baseline, as simulated robot-seconds and robot-decisions per wall
second. Group "batch memory": the tracemalloc peak (and max RSS) of one
10,000-robot batch and of 2,500 / 5,000 / 20,000 for the growth with N, each
in a fresh interpreter.
"""

import argparse
import gc
import math
import os
import platform
import random
import shlex
import statistics
import sys
import textwrap
import time
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402  (after the path fix, so the checkout is measured)

from minitaxis import Learner, Params  # noqa: E402


class Row:
    """One line of the table: ``value`` in ``unit``, ``ratio`` to the group's figure."""

    def __init__(self, group: str, name: str, value: float, unit: str,
                 ratio: float | None = None, note: str = "") -> None:
        self.group = group
        self.name = name
        self.value = value
        self.unit = unit
        self.ratio = ratio
        self.note = note


# -- core decision: three implementations of the thesis rule, plus two references -------

class NumpyLearner:
    """The thesis rule over a numpy 4x2 Q-table, the way most RL code keeps one; everything
    else (parameters, checks, draws) is plain Python, so the table is what is measured."""

    def __init__(self, params, rng):
        self.q = np.zeros((4, 2))
        self.lr = params["learning_rate"]
        self.gamma = params["discount"]
        self.epsilon = params["epsilon"]
        self.p_switch = (params["p_passive_to_active"], params["p_active_to_passive"])
        self.penalty = params["passive_penalty"]
        self.rng = rng
        self.phase = params["initial_phase"]
        self.state = 0
        self.action = 0
        self.memory = 0.0
        self.prev = None

    def step(self, reading):
        if not math.isfinite(reading):
            raise ValueError("reading %r is not finite" % (reading,))
        f = self.phase
        if self.prev is None:
            r = 0
        else:
            r = int(reading > self.prev)
            if f == 0:
                reward = 0.0 if r else self.penalty
            else:
                reward = self.memory / 2
            self.memory = reward
        s2 = 2 * f + r
        if self.prev is not None:
            self.q[self.state, self.action] += self.lr * (
                reward + self.gamma * np.max(self.q[s2]) - self.q[self.state, self.action])
        u_explore, u_action, u_switch = self.rng(), self.rng(), self.rng()
        if u_explore < self.epsilon:
            a = int(u_action < 0.5)
        else:
            a = int(np.argmax(self.q[s2]))
        if a == 1 or u_switch < self.p_switch[f]:
            f = 1 - f
        self.prev = reading
        self.state, self.action, self.phase = s2, a, f
        return f

    def table(self):
        return self.q.tolist()


class PlainLearner:
    """The thesis rule as first written: nested lists, a params dict, a method per step."""

    def __init__(self, params, rng):
        self.params = dict(params)
        self.rng = rng
        self.q = [[0.0, 0.0] for _ in range(4)]
        self.phase = params["initial_phase"]
        self.state = 0
        self.action = 0
        self.memory = 0.0
        self.previous = None

    def check(self, reading):
        if isinstance(reading, bool) or not isinstance(reading, (int, float)) \
                or not math.isfinite(reading):
            raise ValueError("reading %r is not a finite number" % (reading,))

    def improved(self, reading):
        return 1 if self.previous is not None and reading > self.previous else 0

    def reward(self, improved):
        if self.phase == 0:
            reward = 0.0 if improved else self.params["passive_penalty"]
        else:
            reward = self.memory / 2
        self.memory = reward
        return reward

    def update(self, new_state, reward):
        old = self.q[self.state][self.action]
        target = reward + self.params["discount"] * max(self.q[new_state])
        self.q[self.state][self.action] = old + self.params["learning_rate"] * (target - old)

    def choose(self, state, u_explore, u_action):
        if u_explore < self.params["epsilon"]:
            return 1 if u_action < 0.5 else 0
        values = self.q[state]
        return values.index(max(values))  # the first maximum: a tie goes to 0

    def switch_probability(self):
        if self.phase == 1:
            return self.params["p_active_to_passive"]
        return self.params["p_passive_to_active"]

    def step(self, reading):
        self.check(reading)
        r = self.improved(reading)
        new_state = 2 * self.phase + r
        if self.previous is not None:
            self.update(new_state, self.reward(r))
        u_explore, u_action, u_switch = [self.rng() for _ in range(3)]
        action = self.choose(new_state, u_explore, u_action)
        if action == 1 or u_switch < self.switch_probability():
            self.phase = 1 - self.phase
        self.previous = reading
        self.state = new_state
        self.action = action
        return self.phase

    def table(self):
        return [list(row) for row in self.q]


class ProbeLearner:
    """Reference: the rule hand-tuned (flat table, slots, no variants): a floor for the rule."""

    __slots__ = ("q", "prev", "f", "s", "a", "m", "rng", "lr", "g", "eps", "p10", "p01", "pen")

    def __init__(self, params, rng):
        self.q = [0.0] * 8
        self.prev = None
        self.f = params["initial_phase"]
        self.s = self.a = 0
        self.m = 0.0
        self.rng = rng
        self.lr = params["learning_rate"]
        self.g = params["discount"]
        self.eps = params["epsilon"]
        self.p10 = params["p_active_to_passive"]
        self.p01 = params["p_passive_to_active"]
        self.pen = params["passive_penalty"]

    def step(self, x):
        if type(x) is not float or x - x != 0.0:
            raise ValueError("reading %r is not a finite float" % (x,))
        f = self.f
        q = self.q
        prev = self.prev
        if prev is None:
            r = 0
        else:
            r = 1 if x > prev else 0
            if f == 0:
                rew = 0.0 if r else self.pen
            else:
                rew = self.m / 2
            self.m = rew
        s2 = f + f + r
        j = s2 + s2
        if prev is not None:
            a0 = q[j]
            a1 = q[j + 1]
            i = self.s * 2 + self.a
            q[i] += self.lr * (rew + self.g * (a1 if a1 > a0 else a0) - q[i])
        rng = self.rng
        u1 = rng()
        u2 = rng()
        u3 = rng()
        if u1 < self.eps:
            a = 1 if u2 < 0.5 else 0
        else:
            a = 1 if q[j + 1] > q[j] else 0
        if a == 1 or u3 < (self.p10 if f == 1 else self.p01):
            f = 1 - f
        self.prev = x
        self.s = s2
        self.a = a
        self.f = f
        return f

    def table(self):
        q = self.q
        return [[q[0], q[1]], [q[2], q[3]], [q[4], q[5]], [q[6], q[7]]]


class FloorStep:
    """Reference: a method call and three random draws, the least any decision costs."""

    __slots__ = ("rng",)

    def __init__(self, params, rng):
        self.rng = rng

    def step(self, x):
        rng = self.rng
        rng()
        rng()
        rng()
        return 0


def _core_table(learner):
    return learner.q if isinstance(learner, Learner) else learner.table()


def _state(learner):
    if isinstance(learner, Learner):
        return learner.state, learner.action
    if isinstance(learner, ProbeLearner):
        return learner.s, learner.a
    return learner.state, learner.action


def varied_readings(n: int, seed: int = 1) -> list[float]:
    """Readings of a noisy climb and fall with ties: every state and both actions occur."""
    rnd = random.Random(seed)
    out = []
    x = 50.0
    for k in range(n):
        x += rnd.gauss(0.3 if (k // 50) % 2 == 0 else -0.3, 1.0)
        out.append(round(x, 1))  # rounding makes ties (r = 0 on equal readings)
    return out


def verify_same_decisions(params: dict, n: int = 20_000, seed: int = 7) -> tuple[int, int]:
    """Run the implementations side by side; any difference in phase, state, action or the
    final Q-table (compared bit for bit) stops the benchmark."""
    readings = varied_readings(n, seed)
    learner = Learner(Params(**params), rng=random.Random(seed).random)
    others = [(cls.__name__, cls(params, random.Random(seed).random))
              for cls in (NumpyLearner, PlainLearner, ProbeLearner)]
    for k, x in enumerate(readings):
        phase = learner.step(x)
        want = (phase, learner.state, learner.action)
        for name, other in others:
            got = (other.step(x),) + _state(other)
            if got != want:
                raise SystemExit("%s differs from Learner.step at decision %d: %r != %r"
                                 % (name, k, got, want))
    want = [[v.hex() for v in row] for row in learner.q]
    for name, other in others:
        got = [[float(v).hex() for v in row] for row in _core_table(other)]
        if got != want:
            raise SystemExit("%s ends with another Q-table: %r != %r" % (name, got, want))
    seen = set()
    probe = Learner(Params(**params), rng=random.Random(seed).random)
    for x in readings:
        probe.step(x)
        seen.add((probe.state, probe.action))
    return n, len(seen)


def median_ns_per_decision(steps: dict[str, Callable[[float], int]], readings: list[float],
                           repeats: int) -> dict[str, tuple[float, float, float]]:
    """Median (and quartiles) over ``repeats`` of the time per decision of each step
    function, timed in turn (interleaved, rotating the order) on the same readings."""
    names = list(steps)
    samples = dict((name, []) for name in names)
    n = len(readings)
    clock = time.perf_counter_ns
    enabled = gc.isenabled()
    gc.disable()
    try:
        for rep in range(repeats):
            order = names[rep % len(names):] + names[:rep % len(names)]
            for name in order:
                step = steps[name]
                t0 = clock()
                for x in readings:
                    step(x)
                samples[name].append((clock() - t0) / n)
    finally:
        if enabled:
            gc.enable()
    out = {}
    for name in names:
        q = statistics.quantiles(samples[name], n=4)
        out[name] = (statistics.median(samples[name]), q[0], q[2])
    return out


def core_decision(args: argparse.Namespace) -> tuple[list[Row], list[str]]:
    """One learner decision: Learner.step beside its baselines (see the module docstring)."""
    defaults = Params().to_dict()
    for name, off in (("reward_rule", "thesis"), ("filter_window", 1),
                      ("epsilon_schedule", "static")):
        if defaults.get(name, off) != off:
            raise SystemExit("the default Params use a variant (%s=%r); the baselines "
                             "implement the thesis rule only" % (name, defaults[name]))
    checked, visited = verify_same_decisions(defaults)
    readings = varied_readings(1000, seed=3)
    impls = (
        ("minitaxis Learner.step", Learner(Params(), rng=random.Random(5).random).step),
        ("numpy 4x2 table", NumpyLearner(defaults, random.Random(5).random).step),
        ("plain pure Python", PlainLearner(defaults, random.Random(5).random).step),
        ("ref: hand-tuned probe", ProbeLearner(defaults, random.Random(5).random).step),
        ("ref: call + 3 draws", FloorStep(defaults, random.Random(5).random).step),
    )
    for _, step in impls:  # warm up: specialisation, caches
        for x in readings:
            step(x)
    timed = median_ns_per_decision(dict(impls), readings, args.repeats)
    base = timed[impls[0][0]][0]
    REFERENCE["probe_ns"] = probe = timed[impls[3][0]][0]
    REFERENCE["numpy_ns"] = timed[impls[1][0]][0]
    ratio = base / probe
    targets = {
        impls[0][0]: ("%.2fx the probe; target <= %.1fx the probe: %s"
                      % (ratio, CORE_TARGET_X_PROBE,
                         _verdict(ratio <= CORE_TARGET_X_PROBE, ratio / CORE_TARGET_X_PROBE - 1.0))),
        impls[1][0]: ("target >= 5x: %s" % _verdict(timed[impls[1][0]][0] >= 5 * base)),
        impls[2][0]: ("target >= 1.2x: %s" % _verdict(timed[impls[2][0]][0] >= 1.2 * base)),
        impls[3][0]: "the rule without variants or counters: what it costs here",
        impls[4][0]: "floor of any implementation",
    }
    rows = []
    for name, _ in impls:
        median, q1, q3 = timed[name]
        rows.append(Row("core decision", name, median, "ns",
                        None if name == impls[0][0] else median / base,
                        "IQR %.0f-%.0f; %s" % (q1, q3, targets[name])))
    notes = [
        "core decision: median over %d repeats of the mean time of 1,000 decisions on varied "
        "readings (loop included), default Params, implementations interleaved; before timing, "
        "the first four made the same decisions on %s readings (%d (state, action) pairs "
        "visited) and ended with bit-identical Q-tables."
        % (args.repeats, "{:,}".format(checked), visited),
    ]
    return rows, notes


# The targets, as ratios to references measured in the same run, so that a verdict does not
# depend on the machine. They were set as absolute figures (decision < 1 us, scalar >= 50,000x
# real time, batch >= 10 M robot-s/s) on a machine where the hand-tuned probe took 0.5 us and
# the numpy 4x2 table 9 us per decision; divided by those, they are these ratios.
REFERENCE_PROBE_NS = 500.0  # the probe's time on the machine the absolute targets were set on
REFERENCE_NUMPY_NS = 9000.0  # the numpy 4x2 table's there
CORE_TARGET_X_PROBE = 1000.0 / REFERENCE_PROBE_NS  # Learner.step <= 2x the probe
REFERENCE: dict[str, float] = {}  # this run's probe_ns and numpy_ns (see reference_ns)


def reference_ns(args: argparse.Namespace) -> dict[str, float]:
    """This run's per-decision times of the hand-tuned probe and the numpy 4x2 table, the
    yardsticks of every verdict; measured by the core group (run now if it was not)."""
    if not REFERENCE:
        core_decision(args)
    return REFERENCE


def _verdict(met: bool, short_by: float | None = None) -> str:
    if met:
        return "met"
    return "missed" if short_by is None else "missed by %.0f %%" % (100 * short_by)


# -- simulator: the scalar engine, one 800 s run ----------------------------------------

SIM_SCENARIOS = ("gaussian-orientation", "gaussian-position", "light-profile", "angled-lamp")
SCALAR_TARGET_X = 50_000  # simulated s per wall s: the scalar engine's target
BATCH_TARGET = 10e6  # simulated robot-s per wall s at N = 10,000: the batch engine's target


def _median_wall(fn, repeats: int) -> float:
    """Median wall time in seconds of ``fn()`` over ``repeats`` calls."""
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def scalar_simulator(args: argparse.Namespace) -> tuple[list[Row], list[str]]:
    """One 800 s run of the scalar engine (the core's run_loop) per scenario, default rates."""
    import io

    from sim.engine import DEFAULT_DURATION_S, Job, run

    runs = max(5, args.repeats // 2)
    rows = []
    first = 1.0
    for name in SIM_SCENARIOS + ("gaussian-orientation+trace",):
        scen_name, _, trace = name.partition("+")
        jobs = [Job(scen_name, start_index=k % 5, seed=k) for k in range(runs)]
        scen = jobs[0].build_scenario()
        run(jobs[0], scen)  # warm up
        samples = []
        for job in jobs:
            sink = io.StringIO() if trace else None
            t0 = time.perf_counter()
            run(job, scen, trace=sink)
            samples.append(time.perf_counter() - t0)
        wall = statistics.median(samples)
        speed = DEFAULT_DURATION_S / wall
        if not rows:
            first = speed
            limit = 1e9 * DEFAULT_DURATION_S / SCALAR_TARGET_X / REFERENCE_PROBE_NS
            probes = wall * 1e9 / reference_ns(args)["probe_ns"]
            note = ("%.1f ms per run = %s probe decisions; target <= %s: %s" % (
                wall * 1e3, "{:,.0f}".format(probes), "{:,.0f}".format(limit),
                _verdict(probes <= limit, probes / limit - 1.0)))
        else:
            note = "%.1f ms per run" % (wall * 1e3)
        label = "%s, 800 s%s" % (scen_name, ", trace CSV to memory" if trace else "")
        rows.append(Row("scalar simulator", label, speed, "sim s/s",
                        speed / first if rows else None, note))
    notes = ["scalar simulator: median wall time of %d seeded 800 s runs (5 starts, default "
             "rates: interval %.1f s), sim.engine.run without trace output unless stated; "
             "the thesis simulated in real time (1 sim s/s)."
             % (runs, Job("gaussian-orientation").interval_s)]
    return rows, notes


# -- the batch engine -------------------------------------------------------------------

def _batch_jobs(name: str, n: int, duration: float):
    from sim.engine import Job

    return [Job(name, start_index=k % 5, seed=k, duration_s=duration) for k in range(n)]


def batch_engine(args: argparse.Namespace) -> tuple[list[Row], list[str]]:
    """The numpy batch engine at N = 10,000 / 100 / 1, run length 800 s vs 200 s, other
    scenarios, and the scalar engine as the baseline, all in this run."""
    from sim.batch import run_jobs as batch_run
    from sim.engine import run_jobs as scalar_run

    repeats = 5
    batch_run(_batch_jobs("gaussian-orientation", 200, 100.0))  # warm up
    cases = [("gaussian-orientation", 10_000, 800.0), ("gaussian-orientation", 100, 800.0),
             ("gaussian-orientation", 1, 800.0), ("gaussian-orientation", 10_000, 200.0)]
    cases += [(name, 10_000, 800.0) for name in SIM_SCENARIOS[1:]]
    measured = {}
    for name, n, duration in cases:
        jobs = _batch_jobs(name, n, duration)
        decisions = []

        def once():
            decisions[:] = [sum(r["decisions"] for r in batch_run(jobs))]

        wall = _median_wall(once, repeats)
        measured[(name, n, duration)] = (wall, decisions[0])
    scalar_jobs = _batch_jobs("gaussian-orientation", 20, 800.0)
    scalar_wall = _median_wall(lambda: scalar_run(scalar_jobs), 3) / len(scalar_jobs)
    rows = []
    first = 1.0
    for (name, n, duration), (wall, decisions) in measured.items():
        speed = n * duration / wall
        rate = decisions / wall
        note = "%s decisions/s; %.3f s wall" % (format_value(rate), wall)
        if not rows:
            first = speed
            per_numpy = speed * reference_ns(args)["numpy_ns"] * 1e-9
            want = BATCH_TARGET * REFERENCE_NUMPY_NS * 1e-9
            note += ("; %.1f robot-s per numpy-table decision; target >= %.0f: %s"
                     % (per_numpy, want, _verdict(per_numpy >= want, 1.0 - per_numpy / want)))
        label = "N = %s, %s, %.0f s" % ("{:,}".format(n), name, duration)
        rows.append(Row("batch engine", label, speed, "robot-s/s",
                        speed / first if rows else None, note))
    rows.append(Row("batch engine", "scalar engine, 1 run at a time", 800.0 / scalar_wall,
                    "robot-s/s", 800.0 / scalar_wall / first,
                    "%.1f ms per 800 s run (the same jobs)" % (scalar_wall * 1e3)))
    t_big = measured[("gaussian-orientation", 10_000, 800.0)][0]
    t_100 = measured[("gaussian-orientation", 100, 800.0)][0]
    t_1 = measured[("gaussian-orientation", 1, 800.0)][0]
    t_short = measured[("gaussian-orientation", 10_000, 200.0)][0]
    slots = len(decision_times_of(800.0))
    per_robot = (t_big - t_100) / (10_000 - 100)  # wall s per robot-run, from the fit
    fixed = t_100 - 100 * per_robot
    per_slot = (t_big - t_short) / (slots - len(decision_times_of(200.0)))
    notes = [
        "batch engine: median wall time of %d calls of sim.batch.run_jobs (setup and result "
        "dicts included), seeds 0..N-1 over the 5 starts, default rates; robot-s/s = N x run "
        "length / wall time. Growth with N (800 s runs): t = %.3f s + N x %.1f us, i.e. %.0f ns "
        "per robot-decision on top of a fixed %.2f ms per decision slot (the numpy calls' own "
        "cost, which dominates below N ~ %s: N = 1 and N = 100 take %.2f s and %.2f s). "
        "Growth with run length (N = 10,000): 800 s takes %.2f x the time of 200 s for %.1f x "
        "the decision slots (%.2f ms per slot; setup and result dicts are the rest)."
        % (repeats, fixed, per_robot * 1e6, per_robot / slots * 1e9, fixed / slots * 1e3,
           "{:,}".format(int(round(fixed / per_robot, -2))), t_1, t_100, t_big / t_short,
           slots / len(decision_times_of(200.0)), per_slot * 1e3),
    ]
    return rows, notes


def decision_times_of(duration: float) -> list[float]:
    """The decision times of a run of ``duration`` at the default interval."""
    from minitaxis.loop import DEFAULT_INTERVAL_S
    from sim.batch import decision_times

    return decision_times(duration, DEFAULT_INTERVAL_S)


_MEMORY_PROBE = r"""
import json, resource, sys, tracemalloc
from sim.engine import Job
from sim.batch import run_batch
n = int(sys.argv[1])
jobs = [Job("gaussian-orientation", start_index=k % 5, seed=k) for k in range(n)]
scen = jobs[0].build_scenario()
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
tracemalloc.start()
results = run_batch(jobs, scen)
current, peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"peak": peak, "rss_before_kib": before, "rss_after_kib": after}))
"""


def batch_memory(args: argparse.Namespace) -> tuple[list[Row], list[str]]:
    """Peak memory of one batch of N robots (800 s), each N in a fresh interpreter."""
    import json
    import subprocess

    sizes = (10_000, 2_500, 5_000, 20_000)
    rows = []
    first = 1.0
    per_robot = []
    mib_of = {}
    for n in sizes:
        out = subprocess.run([sys.executable, "-c", _MEMORY_PROBE, str(n)], cwd=str(ROOT),
                             capture_output=True, text=True, check=True).stdout
        m = json.loads(out.strip().splitlines()[-1])
        mib = mib_of[n] = m["peak"] / 2 ** 20
        grown = (m["rss_after_kib"] - m["rss_before_kib"]) / 1024.0
        per_robot.append(m["peak"] / n)
        if not rows:
            first = mib
        rows.append(Row("batch memory", "peak traced, N = %s" % "{:,}".format(n), mib, "MiB",
                        mib / first if rows else None,
                        "%.0f B per robot; max RSS %.0f MiB, +%.0f MiB over the interpreter "
                        "before the run" % (m["peak"] / n, m["rss_after_kib"] / 1024.0, grown)))
    slope = (mib_of[20_000] - mib_of[2_500]) / (20_000 - 2_500) * 2 ** 20
    notes = ["batch memory: tracemalloc peak of one sim.batch.run_batch call (800 s, the result "
             "dicts included) in a fresh interpreter per N: about %.1f MiB + N x %.2f kB from "
             "N = 2,500 to 20,000 (%.0f-%.0f B per robot), i.e. linear in N; run_jobs splits "
             "larger job lists into batches of sim.batch.MAX_ROBOTS = 20,000 robots, so memory "
             "stays bounded beyond that. Max RSS includes the interpreter, numpy and the job list."
             % ((mib_of[2_500] * 2 ** 20 - 2_500 * slope) / 2 ** 20, slope / 1000.0,
                min(per_robot), max(per_robot))]
    return rows, notes


# -- every controller on the batch engine ----------------------------------------------

def controller_cases() -> list[tuple[str, float, float]]:
    """``(name, interval, duration)`` of every registry controller with a batch form: at its
    own interval or the thesis's 1.5 s, runs of ``800 * min(1, interval)`` s (800 slots at
    most)."""
    from minitaxis import controllers as registry

    out = []
    for entry in registry.CONTROLLERS:
        if entry.batch is None:  # scalar only (a team controller): nothing to time here
            continue
        interval = float(entry.interval(None, 1.5))
        out.append((entry.name, interval, 800.0 * min(1.0, interval)))
    return out


def batch_controllers(args: argparse.Namespace) -> tuple[list[Row], list[str]]:
    """Per robot-decision cost of every controller's batch form at N = 10,000 (gaussian-
    orientation, each at its own interval), as a ratio to the learner's."""
    from minitaxis import controllers as registry
    from sim.batch import run_jobs as batch_run
    from sim.engine import Job

    n = 10_000
    rows = []
    base = None
    for name, interval, duration in controller_cases():
        jobs = [Job("gaussian-orientation", start_index=k % 5, seed=k, duration_s=duration,
                    interval_s=interval, controller=name) for k in range(n)]
        batch_run(jobs[:50])  # warm up
        decisions = []

        def once():
            decisions[:] = [sum(r["decisions"] for r in batch_run(jobs))]

        wall = _median_wall(once, 3)
        ns = wall / decisions[0] * 1e9
        if base is None:
            base = ns
        ratio = ns / base
        note = "%.0f s runs at %g s: %s robot-decisions in %.2f s" % (
            duration, interval, "{:,}".format(decisions[0]), wall)
        if name != registry.DEFAULT:
            note += "; target <= 2x the learner: %s" % _verdict(ratio <= 2.0, ratio / 2.0 - 1.0)
        rows.append(Row("batch controllers", "%s, N = 10,000" % name, ns, "ns/decision",
                        None if name == registry.DEFAULT else ratio, note))
    notes = ["batch controllers: median wall time of 3 calls of sim.batch.run_jobs on 10,000 "
             "robots (gaussian-orientation, 5 starts, default settings, each controller at its "
             "own interval or 1.5 s, runs of 800 x min(1, interval) s; setup and result dicts "
             "included) per robot-decision taken. Extremum seeking and Braitenberg read their "
             "field once (twice: left and right) per decision at a 0.1 s / 0.5 s interval."]
    return rows, notes


def _cli_seconds(argv: list[str]) -> tuple[float, float]:
    """``(wall, CPU)`` seconds of ``minitaxis ARGV`` run in this process, its output
    discarded."""
    import contextlib
    import io

    from minitaxis.cli import main as cli_main

    t0, c0 = time.perf_counter(), time.process_time()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        status = cli_main(argv)
    if status != 0:
        raise SystemExit("bench: minitaxis %s failed (exit %d)" % (" ".join(argv), status))
    return time.perf_counter() - t0, time.process_time() - c0


def _warm_imports() -> None:
    """Import what either engine's compare and tune import (numpy, the engines, Optuna and
    its storage's SQLAlchemy and Alembic), so that neither engine's first timed call pays
    the other's imports."""
    import optuna  # noqa: F401

    import sim.batch  # noqa: F401
    import sim.compare  # noqa: F401
    from sim import tune

    storage = tune.check_storage("sqlite:///:memory:")
    tune.close_storage(storage)


COMPARE_ARGV = ["compare", "--seeds", "20", "--format", "json"]
COMPARE_RUNS_PER_CONTROLLER = 4 * 5 * 20  # the thesis's 4 scenarios x 5 starts x --seeds


def compare_controllers() -> int:
    """The controllers ``minitaxis compare`` runs by default (every one of the registry's
    that runs alone)."""
    from minitaxis import controllers as registry

    return len(registry.ALONE)


def heavy_controller() -> str:
    """The registry's controller with the shortest decision interval (extremum seeking, 0.1 s:
    the most decision slots per run, the heaviest to tune)."""
    from minitaxis import controllers as registry

    return min(registry.CONTROLLERS, key=lambda e: e.interval(None, 1.5)).name


def light_controller() -> str:
    """The registry's first baseline (settings not the learner's) that drives the motion
    primitives from one sensor (run-and-tumble: the lightest to tune)."""
    from minitaxis import controllers as registry

    return next(e.name for e in registry.CONTROLLERS
                if not e.plain and e.uses_motion and e.sensors == 1)


def tune_cases() -> tuple[tuple[str, int], ...]:
    """Tuning a baseline: the heaviest of the protocol and the lightest, one batch of
    k = 13 trials x 80 runs each on the batch engine."""
    return ((heavy_controller(), 13), (light_controller(), 13))


def _tune_argv(controller, trials):
    return ["tune", "--controller", controller, "--trials", str(trials), "--seeds", "4",
            "--format", "json"]


def study(args: argparse.Namespace) -> tuple[list[Row], list[str]]:
    """The study on both engines: compare of all controllers at --seeds 20 and tuning a
    baseline, batch beside scalar in this run; and the held-out suite on the batch engine."""
    import tempfile

    rows = []
    _warm_imports()
    scalar, scalar_cpu = _cli_seconds(COMPARE_ARGV + ["--engine", "scalar"])
    batch, batch_cpu = _cli_seconds(COMPARE_ARGV + ["--engine", "batch"])
    ratio = scalar / batch
    rows.append(Row("study", "compare, all controllers, --seeds 20, batch", batch, "s", None,
                    "%.1fx faster than scalar (CPU: %.1f s, %.1fx); target >= 10x: %s"
                    % (ratio, batch_cpu, scalar_cpu / batch_cpu,
                       _verdict(ratio >= 10.0, 1.0 - ratio / 10.0))))
    rows.append(Row("study", "compare, all controllers, --seeds 20, scalar", scalar, "s",
                    scalar / batch, "the reference engine (the core's run_loop); CPU %.1f s"
                    % scalar_cpu))
    for controller, trials in tune_cases():
        with tempfile.TemporaryDirectory() as tmp:
            times = {}
            for engine in ("batch", "scalar"):
                url = "sqlite:///" + os.path.join(tmp, engine + ".db")
                times[engine] = _cli_seconds(_tune_argv(controller, trials)
                                             + ["--engine", engine, "--storage", url])
        ratio = times["scalar"][0] / times["batch"][0]
        label = "tune %s, %d trials x 80 runs" % (controller, trials)
        rows.append(Row("study", label + ", batch", times["batch"][0], "s", None,
                        "%.1fx faster than scalar (CPU: %.1f s, %.1fx); target >= 4x: %s"
                        % (ratio, times["batch"][1], times["scalar"][1] / times["batch"][1],
                           _verdict(ratio >= 4.0, 1.0 - ratio / 4.0))))
        rows.append(Row("study", label + ", scalar", times["scalar"][0], "s", ratio,
                        "the reference engine, one trial at a time; CPU %.1f s"
                        % times["scalar"][1]))
    sys.path.insert(0, str(ROOT / "tools"))
    import contextlib
    import io

    import heldout

    t0, c0 = time.perf_counter(), time.process_time()
    with contextlib.redirect_stdout(io.StringIO()):
        heldout.main([])
    held, cpu = time.perf_counter() - t0, time.process_time() - c0
    runs = len(heldout.rooms()) * compare_controllers() * 5 * heldout.SEEDS
    per_run = held / runs
    scalar_per_run = scalar / (compare_controllers() * COMPARE_RUNS_PER_CONTROLLER)
    rows.append(Row("study", "held-out suite (tools/heldout.py), batch", held, "s", None,
                    "%s runs (%d rooms x %d controllers x %d), %.1f s of CPU; %.2f ms per run, "
                    "%.1fx less than a run of the scalar compare above (%.1f ms)"
                    % ("{:,}".format(runs), len(heldout.rooms()), compare_controllers(),
                       5 * heldout.SEEDS, cpu, per_run * 1e3, scalar_per_run / per_run,
                       scalar_per_run * 1e3)))
    notes = ["study: wall and CPU time of one run each, in this process, after the imports "
             "both engines share (numpy, the engines, Optuna, SQLAlchemy and Alembic: else the "
             "first engine timed pays them; a fresh process adds about 2-3 s to either), the "
             "storage's setup and the sampler's own time included: `minitaxis %s --engine E`, `minitaxis %s --engine E "
             "--storage <fresh sqlite>` for each tuned controller (the batch engine evaluates "
             "its k = 13 trials as one batch; docs/engines.md) and `python tools/heldout.py` "
             "(200 runs per cell, its default; the batch engine). The held-out suite is not "
             "run on the scalar engine here (it would take several minutes): its ratio is per "
             "run, against the scalar compare's runs of the same controllers in this run "
             "(other rooms: an estimate, not a measurement of the suite on the scalar "
             "engine). Its first target, <= 20 s, was set for an earlier suite of 6 "
             "conditions; the suite is now %d rooms x %d controllers x 200 runs."
             % (" ".join(COMPARE_ARGV), " ".join(_tune_argv("C", 13)), len(heldout.rooms()),
                compare_controllers())]
    return rows, notes


# -- the compiled kernel (numba), measured against numpy in the same run -----------------

def kernel_cases() -> tuple[tuple[str, str, int, float, float], ...]:
    """``(controller, scenario, N, duration, interval)``: the heaviest controller at small
    and large N, the learner at N = 10,000, and the heaviest in the lamp room."""
    from minitaxis import controllers as registry

    heavy = heavy_controller()
    return ((heavy, "gaussian-orientation", 100, 300.0, 0.1),
            (heavy, "gaussian-orientation", 1000, 300.0, 0.1),
            (registry.DEFAULT, "gaussian-orientation", 10_000, 300.0, 1.5),
            (heavy, "angled-lamp", 100, 300.0, 0.1))


def auto_slots() -> int:
    """The slots from which ``MINITAXIS_KERNEL=auto`` loads the compiled loops."""
    from sim.batch_kernel import AUTO_SLOTS

    return AUTO_SLOTS


def compiled_kernel(args: argparse.Namespace) -> tuple[list[Row], list[str]]:
    """The batch engine per decision slot with the optional numba kernel (sim.batch_kernel)
    and with numpy alone, interleaved, on the same jobs; the results must be equal."""
    from sim import batch_kernel
    from sim.batch import run_jobs as batch_run
    from sim.engine import Job

    if not batch_kernel.available():
        return [], ["compiled kernel: skipped, numba is not installed (pip install "
                    "'minitaxis[accel]')."]
    rows = []
    saved = os.environ.get("MINITAXIS_KERNEL")
    try:
        for controller, scen, n, duration, interval in kernel_cases():
            jobs = [Job(scen, start_index=k % 5, seed=k, duration_s=duration,
                        interval_s=interval, controller=controller) for k in range(n)]
            times = {"numba": [], "numpy": []}
            out = {}
            for rep in range(3):
                for mode in ("numba", "numpy"):
                    os.environ["MINITAXIS_KERNEL"] = mode  # "numpy": anything but "numba"
                    if rep == 0:
                        batch_run(jobs[:4])  # warm up (the kernel compiles once per machine)
                    t0 = time.perf_counter()
                    out[mode] = batch_run(jobs)
                    times[mode].append(time.perf_counter() - t0)
            if out["numba"] != out["numpy"]:
                raise SystemExit("bench: the kernel's results differ from numpy's (%s, N = %d)"
                                 % (controller, n))
            slots = max(r["decisions"] + r["bumps"] for r in out["numpy"])
            t_np, t_nb = min(times["numpy"]), min(times["numba"])
            label = "%s, %s, N = %s" % (controller, scen, "{:,}".format(n))
            rows.append(Row("compiled kernel", label + ", numpy", t_np / slots * 1e6, "us/slot",
                            None, "%.2f s for %d slots" % (t_np, slots)))
            rows.append(Row("compiled kernel", label + ", numba", t_nb / slots * 1e6, "us/slot",
                            t_nb / t_np, "%.2f s; the same results, bit for bit" % t_nb))
    finally:
        if saved is None:
            os.environ.pop("MINITAXIS_KERNEL", None)
        else:
            os.environ["MINITAXIS_KERNEL"] = saved
    import subprocess

    probe = ("import os, sys, time; os.environ['MINITAXIS_KERNEL'] = sys.argv[1]; "
             "t = time.perf_counter(); from minitaxis import controllers as reg; "
             "from sim.batch import run_jobs; from sim.engine import Job; "
             "run_jobs([Job('gaussian-orientation', seed=k, duration_s=3.0, controller=e.name) "
             "for k in range(2) for e in reg.CONTROLLERS if e.batch]); "
             "print(time.perf_counter() - t)")
    start = {}
    for mode in ("numba", "numpy"):
        start[mode] = float(subprocess.run([sys.executable, "-c", probe, mode], cwd=str(ROOT),
                                           check=True, capture_output=True, text=True).stdout)
    rows.append(Row("compiled kernel", "start-up: import numba, load every compiled loop",
                    start["numba"] - start["numpy"], "s", None,
                    "per process, from numba's cache (fresh interpreters: a 3 s run of every "
                    "controller with and without the loops)"))
    notes = ["compiled kernel: best of 3 interleaved calls of sim.batch.run_jobs with "
             "MINITAXIS_KERNEL=numba (the whole decision slot compiled: the world's arcs, the "
             "distances and the metrics' pass, the fields and the sensor model, each batch "
             "form's decision; sim/batch_kernel) and MINITAXIS_KERNEL=numpy; the ratio is "
             "numba / numpy. The default (auto) loads the loops once a process has asked for "
             "%d decision slots: the start-up (last row) is paid once per process and is won "
             "back only after start-up / (numpy - numba) slots." % auto_slots()]
    return rows, notes


# -- the table -------------------------------------------------------------------------

GROUPS = [
    ("core decision", core_decision),
    ("scalar simulator", scalar_simulator),
    ("batch engine", batch_engine),
    ("batch memory", batch_memory),
    ("batch controllers", batch_controllers),
    ("compiled kernel", compiled_kernel),
    ("study", study),
]


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_lines() -> list[str]:
    return [
        "machine: %s, %d logical CPUs, %s" % (cpu_model(), os.cpu_count() or 0,
                                             platform.platform()),
        "python:  %s %s, numpy %s" % (platform.python_implementation(),
                                      platform.python_version(), np.__version__),
        "command: %s" % shlex.join([Path(sys.executable).name] + sys.argv),
    ]


def format_value(value: float) -> str:
    if value >= 100:
        return "{:,.0f}".format(value)
    return "%.3g" % value


def format_table(rows: list[Row]) -> str:
    header = ("group", "measurement", "median", "unit", "x first row", "note")
    body = [(r.group, r.name, format_value(r.value), r.unit,
             "" if r.ratio is None else "%.2fx" % r.ratio, r.note) for r in rows]
    widths = [max(len(line[i]) for line in [header] + body) for i in range(len(header))]
    right = (False, False, True, False, True, False)

    def fmt(line):
        cells = [c.rjust(w) if r else c.ljust(w) for c, w, r in zip(line, widths, right)]
        return "  ".join(cells).rstrip()

    rule = "  ".join("-" * w for w in widths)
    return "\n".join([fmt(header), rule] + [fmt(line) for line in body])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", action="append", metavar="GROUP",
                        help="run only the row groups whose name starts with GROUP")
    parser.add_argument("--repeats", type=int, default=41,
                        help="timed repeats per figure (default 41)")
    args = parser.parse_args(argv)
    groups = [(n, fn) for n, fn in GROUPS
              if not args.only or any(n.startswith(o) for o in args.only)]
    if not groups:
        parser.error("no row group matches %r; groups: %s"
                     % (args.only, ", ".join(n for n, _ in GROUPS)))
    for line in machine_lines():
        print(line)
    print()
    start = time.perf_counter()
    rows = []
    notes = []
    for _, fn in groups:
        group_rows, group_notes = fn(args)
        rows += group_rows
        notes += group_notes
    print(format_table(rows))
    print()
    verdicts = ("verdicts: each target is a ratio to a reference measured in this run (the "
                "hand-tuned probe for the core decision and the scalar simulator, the numpy 4x2 "
                "table for the batch engine), derived from the absolute targets and the "
                "references' times (probe %.0f ns, numpy table %.0f ns) on the machine they "
                "were set on; the absolute figures above are this machine's only."
                % (REFERENCE_PROBE_NS, REFERENCE_NUMPY_NS))
    for note in ['"x first row": the figure divided by its group\'s first row.', verdicts] + notes:
        print(textwrap.fill(note, width=100))
    print("(%.1f s)" % (time.perf_counter() - start))
    return 0


if __name__ == "__main__":
    sys.exit(main())
