"""IntLearner under MicroPython: no allocation per decision, the same bits as CPython.

Runs the board's files (``micropython_support.BOARD_FILES``, as a board holds
them) under MicroPython's unix port, from source and compiled with
mpy-cross, and compares the event logs of ``tools/mp_replay.py`` with
CPython's line for line: phases, states, actions, rewards, memories and Q
values (ints, so exact on any port), errors, and the to_dict/from_dict round
trip. ``gc.mem_alloc()`` around 10,000 decisions after a warm-up, with
``gc.disable()``, must not move.
"""

import random
import struct
import subprocess
import sys

from micropython_support import (BOARD_FILES, MPY_CROSS, ROOT, assert_same_log, encode_params,
                                 replay_cpython, replay_micropython, run_micropython)
from ros2_helpers import require_tool


def int_params(rnd):
    schedule = rnd.choice(("static", "decay", "stay-explore"))
    return {
        "learning_rate": rnd.choice((1.0, 0.1, 1.0 - rnd.random())),
        "discount": rnd.choice((0.0, 0.1, 0.99 * rnd.random())),
        "epsilon": rnd.choice((0.0, 1.0, rnd.random())),
        "p_active_to_passive": rnd.choice((0.0, 1.0, rnd.random())),
        "p_passive_to_active": rnd.choice((0.0, 1.0, rnd.random())),
        "passive_penalty": -rnd.choice((0.0, 2.0, 1e-9, 1e290, 10.0 * rnd.random())),
        "initial_phase": rnd.randrange(2),
        "reward_rule": rnd.choice(("thesis", "active-penalty")),
        "filter_window": rnd.choice((1, 2, 7, 64)),
        "epsilon_schedule": schedule,
        "epsilon_decay": 1.0 - 0.1 * rnd.random(),
        "epsilon_min": 0.1 * rnd.random(),
        "epsilon_explore": rnd.random(),
        "stay_fraction": rnd.random(),
    }


def int_case(rnd, params, n, bad=False, floats=False):
    readings = []
    x = rnd.randrange(0, 65536)
    for _ in range(n):
        x = max(-2**24 + 1, min(2**24 - 1, x + rnd.randrange(-40, 41) * rnd.randrange(0, 3)))
        readings.append(x)
    if floats:  # the thesis rule compares a float reading as it is
        readings = [r if rnd.random() < 0.5 else "f" + struct.pack("<d", r + 0.25).hex()
                    for r in readings]
    if bad:
        for token in ("nan", "inf", None, "s:3", True, "f000000000000f83f"):  # ... 1.5
            readings.insert(rnd.randrange(len(readings) + 1), token)
    case = {"kind": "int", "name": "int params=%r" % (params,), "params": encode_params(params),
            "readings": readings}
    if rnd.random() < 0.7:
        case["seed"] = rnd.randrange(2**32)
    else:
        case["draws"] = [rnd.choice((0, 2**23 - 1, 2**23, 2**24 - 1)) if rnd.random() < 0.1
                         else rnd.randrange(2**24) for _ in range(3 * len(readings))]
    return case


def int_cases():
    rnd = random.Random(20261214)
    cases = [int_case(rnd, {}, 3000), int_case(rnd, {}, 300, floats=True, bad=True)]
    for _ in range(24):
        cases.append(int_case(rnd, int_params(rnd), 400, bad=rnd.random() < 0.5))
    cases.append({"kind": "ticks", "start": 2**30 - 2500, "steps": [0, 1000, 1000, 1000, 1,
                                                                     2**29 - 1, 2**29 - 1, 7]})
    return cases


def _informative(log):
    steps = [line for line in log if line.startswith("int ") and " phase=" in line]
    assert len(steps) > 10000
    for field in ("phase=0", "phase=1", "state=0", "state=3", "action=0", "action=1"):
        assert sum(field in line for line in steps) > 100, field
    assert len(set(line.split(" q=")[1] for line in steps)) > 3000
    assert sum("raised BadReading" in line for line in log) >= 20
    assert all(line == "unchanged=True" for line in log if line.startswith("unchanged="))
    restored = [line for line in log if line.startswith("int restored_equal=")]
    assert len(restored) == 26 and all(line.endswith("True") for line in restored)


def test_int_cases_identical_under_micropython(board, tmp_path):
    cases = int_cases()
    cpython = replay_cpython(cases)
    assert_same_log(cpython, replay_micropython(board, cases, tmp_path))
    _informative(cpython)
    ticks = [line for line in cpython if line.startswith("ticks ")]
    assert [int(line.split("ms=")[1]) for line in ticks] == [
        0, 1000, 2000, 3000, 3001, 3001 + 2**29 - 1, 3001 + 2 * (2**29 - 1), 3008 + 2**30 - 2]


def test_int_cases_identical_with_mpy_cross(tmp_path):
    require_tool(MPY_CROSS, "mpy-cross", "pip install mpy-cross; part of the test extra")
    root = tmp_path / "board-mpy"
    (root / "minitaxis").mkdir(parents=True)
    for name in BOARD_FILES:
        subprocess.run([MPY_CROSS, "-o", str(root / "minitaxis" / (name + ".mpy")),
                        str(ROOT / "minitaxis" / (name + ".py"))], check=True, timeout=60)
    cases = int_cases()[::2]
    assert_same_log(replay_cpython(cases), replay_micropython(root, cases, tmp_path))
    code = ("import sys\nsys.path.insert(0, '.')\nimport minitaxis.intlearner as m\n"
            "print(m.__file__)\n")
    assert run_micropython(root, ["-c", code])[-1].endswith("intlearner.mpy")


ALLOC = """
import sys, gc
sys.path.insert(0, '.')
from minitaxis import IntLearner, Params
from minitaxis.prng import XorShift32
readings = [((k * 7919) % 1000) + (k % 13) for k in range(1000)]

def measure(step, n):
    gc.collect()
    gc.disable()
    before = gc.mem_alloc()
    i = 0
    for _ in range(n):
        step(readings[i])
        i += 1
        if i == 1000:
            i = 0
    after = gc.mem_alloc()
    gc.enable()
    return after - before

def nothing(x):
    return 0

measure(nothing, 10)  # the harness itself, once, before measuring
for kwargs in PARAMS:
    lrn = IntLearner(Params(**kwargs), rng=XorShift32(5).next24)
    measure(lrn.step, 2000)  # warm-up
    print(measure(lrn.step, 10000), lrn.steps, min(min(row) for row in lrn.q) < 0)
"""

ALLOC_PARAMS = [{}, {"epsilon": 0.3, "filter_window": 4, "reward_rule": "active-penalty"},
                {"epsilon_schedule": "decay"}, {"epsilon_schedule": "stay-explore"},
                {"epsilon_schedule": "stay-explore", "filter_window": 5, "epsilon": 0.05,
                 "epsilon_explore": 0.5},
                {"epsilon": 0.0, "p_active_to_passive": 0.0, "p_passive_to_active": 0.0,
                 "passive_penalty": -1e290, "initial_phase": 0}]


def test_int_learner_step_allocates_zero_bytes(board):
    code = ALLOC.replace("PARAMS", repr(ALLOC_PARAMS))
    lines = run_micropython(board, ["-c", code])[-len(ALLOC_PARAMS):]
    assert lines == ["0 12000 True"] * len(ALLOC_PARAMS), lines


def test_the_allocation_measure_sees_an_allocating_step(board):
    code = ALLOC.replace("lrn.step, 10000", "lambda x: lrn.step(x) + 0.5, 10000")
    lines = run_micropython(board, ["-c", code.replace("PARAMS", "[{}]")])[-1:]
    assert int(lines[0].split()[0]) >= 10000 * 8, lines  # one boxed float per decision


def test_the_board_benchmark_runs():
    """tools/mp_bench.py, tiny sizes: the table has every row, IntLearner and the integer
    controllers allocate 0 B."""
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "mp_bench.py"),
                           "--decisions", "200", "--repeats", "1", "--no-heapsize"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if "MicroPython, ." in line]
    assert len(rows) == 12
    assert all(line.split()[-3] == "0.0" for line in rows
               if line.startswith(("IntLearner", "IntRunTumble")) or "IntMotion" in line)
    assert "board files (%d)" % len(BOARD_FILES) in proc.stdout
