"""IntRunTumble and IntMotion: run-and-tumble in integers, for boards.

On CPython: the same phases, states and actions as the float ``RunAndTumble``,
commands within 1.5 mrad/s of ``Motion``'s for the same draws, the exact
products, bad readings and states refused, nothing kept per decision. Under
MicroPython's unix port (from source and compiled with mpy-cross): the event
log of ``tools/mp_replay.py`` identical to CPython's line for line, and
``gc.mem_alloc()`` unmoved over 10,000 decisions (0 B per decision), for
IntRunTumble and for a whole learner decision with IntMotion.
"""

import random
import struct
import subprocess
import sys
import types

import pytest
from hypothesis import given, settings, strategies as st

from minitaxis import IntLearner, IntMotion, IntRunTumble, LearnerController, Motion
from minitaxis.baselines.run_tumble import RunAndTumble
from minitaxis.errors import BadParameter, BadReading
from minitaxis.intruntumble import DRAWS, mul_draw
from minitaxis.prng import XorShift32

from alloc_support import assert_allocation_free, container_builds, learner_run

from micropython_support import (BOARD_FILES, MICROPYTHON, MPY_CROSS, ROOT, assert_same_log,
                                 replay_cpython, replay_micropython, require_tool,
                                 run_micropython)

assert MICROPYTHON  # the tool (skips the module when missing); `board` is conftest's fixture


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 4095), st.integers(-DRAWS, DRAWS))
def test_the_product_is_exact(a, n):
    assert mul_draw(a, n) == (a * n) // DRAWS


class Recorded:
    """One stream read as ints (IntMotion) and as the floats n / 2**24 (Motion)."""

    def __init__(self, seed):
        self.source = XorShift32(seed)
        self.ints = []

    def int(self):
        n = self.source.next24()
        self.ints.append(n)
        return n


def readings(rnd, n):
    x = rnd.randrange(1000)
    out = []
    for _ in range(n):
        x += rnd.choice((-3, -1, 0, 0, 1, 2))
        out.append(x if rnd.random() < 0.5 else x + 0.25)
    return out


@pytest.mark.parametrize("motion", [{}, {"active_speed": 0.306, "heading_noise": 1.9,
                                         "passive_speed": 0.05, "turn_rate_min": 0.0,
                                         "turn_rate_max": 1.9},
                                    {"turn_rate_min": 0.7, "turn_rate_max": 0.7,
                                     "heading_noise": 0.0}])
def test_it_decides_as_the_float_run_and_tumble(motion):
    rnd = random.Random(7)
    stream = Recorded(11)
    ours = IntRunTumble(IntMotion(stream.int, **motion), initial_phase=0)
    floats = iter(())

    def uniform():
        return next(floats)

    theirs = RunAndTumble(Motion(uniform, **motion), initial_phase=0)
    for x in readings(rnd, 3000):
        ours.act(x)
        floats = iter([n / DRAWS for n in stream.ints[-2:]])
        theirs.act(x)
        assert (ours.phase, ours.state, ours.action) == (theirs.phase, theirs.state,
                                                         theirs.action)
        assert type(ours.linear) is int and type(ours.angular) is int
        assert ours.linear == round(theirs.linear * 1000)
        assert abs(ours.angular / 1000 - theirs.angular) <= 1.5e-3
    assert ours.steps == 3000 and {ours.reward, theirs.reward} == {0}


def test_bad_readings_change_nothing_and_settings_are_checked():
    c = IntRunTumble(IntMotion(XorShift32(3).next24))
    c.act(5)
    before = c.to_dict()
    for bad in (float("nan"), float("inf"), None, "7", True):
        with pytest.raises(BadReading):
            c.act(bad)
        assert c.to_dict() == before
    with pytest.raises(BadParameter, match="active_speed"):
        IntMotion(active_speed=0.5)
    with pytest.raises(BadParameter, match="unknown motion setting 'speed'"):
        IntMotion(speed=0.1)
    with pytest.raises(BadParameter, match="expected an IntMotion"):
        IntRunTumble(Motion())
    with pytest.raises(BadParameter, match="initial_phase"):
        IntRunTumble(initial_phase=2)


def test_state_round_trips_and_bad_states_are_named():
    a = IntRunTumble(IntMotion(XorShift32(9).next24, active_speed=0.1), initial_phase=0)
    b_rng = XorShift32(9)
    for x in readings(random.Random(1), 50):
        a.act(x)
        b_rng.next24(), b_rng.next24()
    b = IntRunTumble.from_dict(a.to_dict(), rng=b_rng.next24)
    for x in readings(random.Random(2), 200):
        a.act(x)
        b.act(x)
        assert (a.phase, a.state, a.action, a.linear, a.angular) == (
            b.phase, b.state, b.action, b.linear, b.angular)
    for field, value in (("phase", 2), ("state", "1"), ("steps", -1), ("previous_reading", None),
                         ("previous_reading", float("nan")), ("extra", 1)):
        d = dict(a.to_dict(), **{field: value})
        with pytest.raises(BadParameter, match=field):
            IntRunTumble.from_dict(d)


def test_a_decision_keeps_nothing_on_cpython():
    """The project's measure (tests/test_alloc.py): tracemalloc and gc over many decisions,
    and no container built on the decision path."""
    c = IntRunTumble(IntMotion(XorShift32(4).next24))
    assert_allocation_free(learner_run(types.SimpleNamespace(step=c.act)), few=5000, many=20000)
    assert container_builds(IntRunTumble.act) == container_builds(IntMotion.command) == []
    assert container_builds(mul_draw) == []


# -- under MicroPython ---------------------------------------------------------------------------

def f(x):
    return "f" + struct.pack("<d", x).hex()


def cases():
    rnd = random.Random(20261221)
    out = []
    for k in range(12):
        motion = {"active_speed": f(rnd.uniform(0.0, 0.306)),
                  "heading_noise": f(rnd.choice((0.0, 1.9, rnd.uniform(0.0, 1.9)))),
                  "passive_speed": f(rnd.choice((0.0, 0.05))),
                  "turn_rate_min": f(rnd.uniform(0.0, 0.9)),
                  "turn_rate_max": f(rnd.uniform(0.9, 1.9))}
        xs = [r if isinstance(r, int) else f(r) for r in readings(rnd, 400)]
        if k % 3 == 0:
            for token in ("nan", "inf", None, "s:3", True):
                xs.insert(rnd.randrange(len(xs)), token)
        case = {"kind": "intrt", "name": "motion %d" % k, "settings": motion, "readings": xs,
                "initial_phase": k % 2}
        if k % 4 == 3:
            case["draws"] = [rnd.choice((0, DRAWS // 2 - 1, DRAWS // 2, DRAWS - 1))
                             for _ in range(2 * len(xs))]
        else:
            case["seed"] = rnd.randrange(2**32)
        out.append(case)
    out.append({"kind": "intrt", "name": "bad", "settings": {"active_speed": f(0.4)}, "seed": 1,
                "readings": [1]})
    return out


def informative(log):
    steps = [line for line in log if line.startswith("intrt ") and " phase=" in line]
    assert len(steps) > 4000
    for part in ("phase=0", "phase=1", "state=0", "state=1", "state=2", "state=3", "action=1"):
        assert sum(part in line for line in steps) > 100, part
    assert len(set(line.split(" angular=")[1] for line in steps)) > 1000
    assert sum(" raised BadReading" in line for line in log) >= 15
    assert all(line == "unchanged=True" for line in log if line.startswith("unchanged="))
    assert sum(line == "intrt restored_equal=True" for line in log) == 12
    assert any(line.startswith("intrt settings raised BadParameter") for line in log)


def test_identical_under_micropython(board, tmp_path):
    cpython = replay_cpython(cases())
    assert_same_log(cpython, replay_micropython(board, cases(), tmp_path))
    informative(cpython)


def test_identical_with_mpy_cross(tmp_path):
    require_tool(MPY_CROSS, "mpy-cross", "pip install mpy-cross; part of the test extra")
    root = tmp_path / "board-mpy"
    (root / "minitaxis").mkdir(parents=True)
    for name in BOARD_FILES:
        subprocess.run([MPY_CROSS, "-o", str(root / "minitaxis" / (name + ".mpy")),
                        str(ROOT / "minitaxis" / (name + ".py"))], check=True, timeout=60)
    assert_same_log(replay_cpython(cases()[::2]), replay_micropython(root, cases()[::2],
                                                                       tmp_path))


ALLOC = """
import sys, gc
sys.path.insert(0, '.')
from minitaxis import IntLearner, IntMotion, IntRunTumble, LearnerController
from minitaxis.prng import XorShift32
readings = [((k * 7919) % 1000) + (k % 13) for k in range(1000)]

def measure(act, n):
    gc.collect()
    gc.disable()
    before = gc.mem_alloc()
    i = 0
    for _ in range(n):
        act(readings[i])
        i += 1
        if i == 1000:
            i = 0
    after = gc.mem_alloc()
    gc.enable()
    return after - before

def nothing(x):
    return 0

measure(nothing, 10)
for c in (IntRunTumble(IntMotion(XorShift32(5).next24)),
          IntRunTumble(IntMotion(XorShift32(6).next24, heading_noise=1.9, passive_speed=0.05),
                       initial_phase=0),
          LearnerController(IntLearner(rng=XorShift32(7).next24), IntMotion(XorShift32(8).next24))):
    measure(c.act, 2000)
    print(measure(c.act, 10000), c.phase in (0, 1), type(c.angular).__name__)
"""


def test_a_decision_allocates_zero_bytes_under_micropython(board):
    lines = run_micropython(board, ["-c", ALLOC])[-3:]
    assert lines == ["0 True int"] * 3, lines


def test_the_measure_sees_a_float_command(board):
    code = ALLOC.replace("measure(c.act, 10000)", "measure(lambda x: c.act(x * 1.0), 10000)")
    lines = run_micropython(board, ["-c", code])[-3:]
    assert all(int(line.split()[0]) >= 10000 * 8 for line in lines), lines


def test_it_is_loaded_on_first_use_only(board):
    code = ("import sys\nsys.path.insert(0, '.')\nimport minitaxis\n"
            "print('minitaxis.intruntumble' in sys.modules)\n"
            "c = minitaxis.IntRunTumble()\n"
            "print('minitaxis.intruntumble' in sys.modules, type(c).__name__)\n")
    assert run_micropython(board, ["-c", code])[-2:] == ["False", "True IntRunTumble"]
    cpython = subprocess.run([sys.executable, "-c", code], cwd=str(ROOT), capture_output=True,
                             text=True, timeout=60)
    assert cpython.stdout.split("\n")[:2] == ["False", "True IntRunTumble"], cpython.stderr
    with pytest.raises(AttributeError, match="IntRunTumbel"):
        import minitaxis

        minitaxis.IntRunTumbel
