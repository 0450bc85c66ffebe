"""The core on MicroPython (docs/microcontroller.md).

The files a board needs (``BOARD_FILES``) are copied alone into a scratch
directory, as ``mpremote cp`` would put them on a board, and
``tools/mp_replay.py`` runs recorded cases through them under MicroPython's
unix port. The same script runs the same cases through the core under
CPython, here in-process. The two event logs must be identical line for line:
phases, states, actions, rewards, memories, Q values, motion commands, the
control loop's records, drive commands and stops, and error types and
messages. Floats are compared by their IEEE-754 bits (hex), because
MicroPython's ``repr`` and ``%.17g`` can print the same double differently.
"""

import json
import math
import os
import random
import subprocess

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from micropython_support import (BOARD_FILES, CPYTHON_ONLY, MPY_CROSS, ROOT, assert_same_log,
                                 encode_params, f, replay_cpython, replay_micropython,
                                 run_micropython)
from minitaxis import params as params_module
from ros2_helpers import require_tool

# -- recorded inputs ------------------------------------------------------------------------

EDGE_PARAMS = (
    {},  # the defaults, as MicroPython compiles them from params.py
    {"epsilon": 0.0, "p_active_to_passive": 0.0, "p_passive_to_active": 0.0},
    {"epsilon": 1.0, "p_active_to_passive": 1.0, "p_passive_to_active": 1.0, "initial_phase": 0},
    {"learning_rate": 1.0, "discount": 0.0, "passive_penalty": 0.0},
    # the widest Q range Params accepts: |penalty| / (1 - discount) just under Q_BOUND
    {"learning_rate": 1e-300, "discount": 0.999999, "passive_penalty": -1e294},
    {"epsilon": 0.5, "p_active_to_passive": 0.5, "p_passive_to_active": 0.5, "initial_phase": 0},
    # the reward-design variants (minitaxis/variants.py)
    {"reward_rule": "active-penalty", "epsilon": 0.2},
    {"filter_window": 3, "epsilon": 0.2},
    {"filter_window": 64, "reward_rule": "active-penalty"},
    {"epsilon_schedule": "decay", "epsilon": 0.9, "epsilon_decay": 0.97, "epsilon_min": 0.05},
    {"epsilon_schedule": "stay-explore", "epsilon": 0.01, "epsilon_explore": 0.6,
     "stay_fraction": 0.5},
    {"epsilon_schedule": "stay-explore", "filter_window": 5, "stay_fraction": 1.0,
     "reward_rule": "active-penalty", "initial_phase": 0},
)


def random_params(rnd):
    def unit(low_open=False, high_open=False):
        choice = rnd.random()
        if choice < 0.1 and not low_open:
            return 0.0
        if choice < 0.2 and not high_open:
            return 1.0
        x = rnd.random()
        return x if x > 0.0 else 0.5
    return {
        "learning_rate": unit(low_open=True),
        "discount": unit(high_open=True),
        "epsilon": unit(),
        "p_active_to_passive": unit(),
        "p_passive_to_active": unit(),
        "passive_penalty": -rnd.choice((0.0, 2.0, 1.0 + 9.0 * rnd.random())),
        "initial_phase": rnd.randrange(2),
        "reward_rule": rnd.choice(("thesis", "active-penalty")),
        "filter_window": rnd.choice((1, 1, 2, 4, 17)),
        "epsilon_schedule": rnd.choice(("static", "decay", "stay-explore")),
        "epsilon_decay": unit(low_open=True),
        "epsilon_min": unit(),
        "epsilon_explore": unit(),
        "stay_fraction": unit(),
    }


def random_readings(rnd, n):
    """Varied readings: climbs, falls, ties, one-ulp steps, ints, huge and tiny values."""
    out = []
    x = 100.0 * rnd.random()
    while len(out) < n:
        kind = rnd.randrange(7)
        if kind == 0:  # a tie: the same reading again
            pass
        elif kind == 1:  # the next double up or down
            x = math.nextafter(x, math.inf if rnd.random() < 0.5 else -math.inf)
        elif kind == 2:  # an integer count (a raw ADC value)
            out.append(rnd.randrange(-10**6, 10**6))
            continue
        elif kind == 3:
            x = rnd.choice((1e300, -1e300, 5e-324, -2.5e-308, 0.0, -0.0))
        else:  # a noisy walk
            x += rnd.gauss(0.0, 5.0)
        out.append(f(x))
    return out


def random_uniforms(rnd, n, params):
    """A recorded stream of ``n`` uniforms, with the rule's thresholds hit exactly."""
    edges = [0.0, 0.5, math.nextafter(0.5, 0.0), math.nextafter(1.0, 0.0)]
    for key in ("epsilon", "p_active_to_passive", "p_passive_to_active", "epsilon_explore"):
        v = float(params.get(key, params_module.DEFAULTS[key]))
        if v < 1.0:
            edges.append(v)
    return [f(rnd.choice(edges) if rnd.random() < 0.1 else rnd.random()) for _ in range(n)]


BAD_READINGS = ("nan", "inf", "-inf", None, "s:12.5", True, {"list": [1.0]})


def learner_case(rnd, params, n, bad=False):
    readings = random_readings(rnd, n)
    if bad:
        for token in BAD_READINGS:
            readings.insert(rnd.randrange(len(readings) + 1), token)
    return {"kind": "learner", "name": "params=%r bad=%s" % (params, bad),
            "params": encode_params(params), "readings": readings,
            "uniforms": random_uniforms(rnd, 3 * n, params)}


def motion_case(rnd, settings_, n):
    return {"kind": "motion", "name": repr(settings_),
            "settings": dict((k, f(v)) for k, v in settings_.items()),
            "phases": [rnd.randrange(2) for _ in range(n)],
            "uniforms": [f(rnd.choice((0.0, 0.5)) if rnd.random() < 0.1 else rnd.random())
                         for _ in range(2 * n)]}


def loop_case(rnd, params, n, **extra):
    case = {"kind": "loop", "name": "params=%r %r" % (params, extra),
            "params": encode_params(params), "settings": {},
            "readings": random_readings(rnd, n),
            "learner_uniforms": random_uniforms(rnd, 3 * n, params),
            "motion_uniforms": [f(rnd.random()) for _ in range(2 * n)],
            "interval": f(0.5), "max_steps": n}
    case.update(extra)
    return case


def seeded_cases():
    """A fixed, seeded set: edge and random parameters through all three parts."""
    rnd = random.Random(20240905)
    cases = []
    for p in EDGE_PARAMS:
        cases.append(learner_case(rnd, p, 150, bad=True))
    for _ in range(14):
        cases.append(learner_case(rnd, random_params(rnd), 200, bad=rnd.random() < 0.5))
    for s in ({}, {"active_speed": 0.306, "heading_noise": 0.0, "passive_speed": 0.05,
                   "turn_rate_min": 0.7, "turn_rate_max": 0.7},
              {"turn_rate_min": 0.0, "turn_rate_max": 1.9, "heading_noise": 1.9}):
        cases.append(motion_case(rnd, s, 100))
    cases.append(loop_case(rnd, {}, 120))
    cases.append(loop_case(rnd, random_params(rnd), 120, bumps=[0, 3, 4, 50]))
    cases.append(loop_case(rnd, random_params(rnd), 60, max_steps=None, duration=f(7.3),
                           interval=f(0.25), bumps=[5]))
    cases.append(loop_case(rnd, {}, 40, fail_at=17))  # a sensor error: the drive must stop
    return cases


ERRORS_CASE = {
    "kind": "errors",
    "params": [
        {"learning_rate": f(0.0)}, {"learning_rate": f(1.5)}, {"discount": f(1.0)},
        {"epsilon": f(-0.25)}, {"epsilon": "nan"}, {"discount": "inf"},
        {"passive_penalty": f(0.5)}, {"p_active_to_passive": f(2.0)},
        {"p_passive_to_active": "s:0.1"}, {"epsilon": True}, {"epsilon": None},
        {"initial_phase": 2}, {"initial_phase": f(0.5)}, {"initial_phase": True},
        {"learning_rte": f(0.1)}, {"epsilon": 1}, {"initial_phase": 0},
        {"reward_rule": "s:greedy"}, {"reward_rule": 1}, {"filter_window": 0},
        {"filter_window": 65}, {"filter_window": f(2.0)}, {"epsilon_schedule": "s:linear"},
        {"epsilon_decay": f(0.0)}, {"epsilon_min": f(1.5)}, {"stay_fraction": "nan"},
        {"filter_window": 8, "epsilon_schedule": "s:decay"},
    ],
    "motion": [
        {"active_speed": f(0.5)}, {"heading_noise": f(-0.125)}, {"turn_rate_max": "nan"},
        {"turn_rate_min": f(1.75), "turn_rate_max": f(1.5)}, {"speed": f(0.1)},
        {"rng": 5}, {"passive_speed": True}, {"active_speed": f(0.125)},
    ],
    "learner": [["s:params"], [None, 7]],
    "from_dict": [{"format": 99}, {"format": 1}, {}],
    "run_loop": [
        {"interval": f(0.0), "max_steps": 3}, {"interval": "nan", "max_steps": 3},
        {"interval": f(-1.0), "max_steps": 3}, {"interval": True, "max_steps": 3},
        {"interval": f(0.5)},
    ],
}


# -- the tests -----------------------------------------------------------------------------

def test_board_files_are_exactly_what_the_core_imports(board):
    """The core imports, under MicroPython, only the board files, none of the CPython-only
    modules; and every board file is needed by `import minitaxis`, the ports or
    `minitaxis.IntRunTumble` (loaded on first use)."""
    code = ("import sys\nsys.path.insert(0, '.')\nimport minitaxis, minitaxis.ports\n"
            "from minitaxis import Params, Learner, Motion, LearnerController, run_loop\n"
            "from minitaxis import IntRunTumble\n"  # loaded on first use
            "from minitaxis.ports import MonotonicClock, NullDrive\n"
            "LearnerController()\n"  # default sources: the board's XorShift32
            "print(' '.join(sorted(k for k in sys.modules if k.startswith('minitaxis'))))\n")
    loaded = run_micropython(board, ["-c", code])[-1].split()
    expected = sorted("minitaxis" if n == "__init__" else "minitaxis." + n for n in BOARD_FILES)
    assert loaded == expected
    assert not any(m.startswith(CPYTHON_ONLY) for m in loaded)


def test_core_default_sources_work_under_micropython(board):
    """No rng given: the defaults (XorShift32 streams on MicroPython, which lacks random.Random)."""
    code = ("import sys\nsys.path.insert(0, '.')\nfrom minitaxis import LearnerController\n"
            "c = LearnerController()\nfor k in range(200):\n    c.act(float(k % 7))\n"
            "print(c.learner.steps, c.phase in (0, 1), -1.9 <= c.angular <= 1.9)\n")
    assert run_micropython(board, ["-c", code])[-1] == "200 True True"


def test_seeded_cases_identical_under_micropython(board, tmp_path):
    cases = seeded_cases() + [ERRORS_CASE, {"kind": "clock"}]
    cpython = replay_cpython(cases)
    assert_same_log(cpython, replay_micropython(board, cases, tmp_path))
    _assert_log_is_informative(cpython)


def _assert_log_is_informative(log):
    """The cases exercise what they claim to (so an equal log means something)."""
    steps = [line for line in log if line.startswith("step ") and " raised " not in line]
    assert len(steps) > 2000
    for field in ("phase=0", "phase=1", "state=0", "state=1", "state=2", "state=3",
                  "action=0", "action=1"):
        assert sum(field in line for line in steps) > 50, field
    q_values = set(line.split(" q=")[1] for line in steps)
    assert len(q_values) > 500  # Q-tables really change
    rewards = set(line.split(" reward=")[1].split()[0] for line in steps)
    assert len(rewards) > 20  # the halving memory, the penalties
    bad = [line for line in log if line.startswith("step ") and " raised " in line]
    assert len(bad) >= 6 * len(BAD_READINGS)
    assert all(" raised BadReading valueerror=True " in line for line in bad), bad[:3]
    unchanged = [line for line in log if line.startswith("unchanged=")]
    assert unchanged and all(line == "unchanged=True draws_unchanged=True" for line in unchanged)
    assert all(line.startswith("restored_equal=True") for line in log
               if line.startswith("restored_equal="))
    records = [line for line in log if line.startswith("record ")]
    assert any("hazard=s:bump" in line for line in records)
    assert sum(line.startswith("drive command") for line in log) > 250
    # the failing sensor: run_loop raised SensorError, and the drive was stopped after it
    i = next(i for i, line in enumerate(log) if line.startswith("run_loop raised SensorError"))
    assert log[i - 1] == "drive stop" and "oserror=True" in log[i]
    errors = [line for line in log if line.startswith(("params raised", "motion raised",
                                                       "learner raised", "from_dict raised",
                                                       "run_loop raised BadParameter"))]
    assert len(errors) >= 30 and all("valueerror=True" in line for line in errors), errors
    assert "clock float=True advanced=True" in log


def test_huge_int_reading_rejected_under_both(board, tmp_path):
    # an int beyond the float range: CPython's float() overflows, MicroPython's gives inf;
    # either way a BadReading (ValueError) that changes nothing, though the messages differ
    rnd = random.Random(3)
    case = learner_case(rnd, {}, 20)
    case["readings"].insert(10, 10**400)
    case["messages"] = False
    cpython = replay_cpython([case])
    assert_same_log(cpython, replay_micropython(board, [case], tmp_path))
    assert "step 10 raised BadReading valueerror=True oserror=False msg=-" in cpython
    assert "unchanged=True draws_unchanged=True" in cpython


def test_a_one_ulp_difference_shows(board, tmp_path):
    """The comparison is bit-exact: one ulp more learning rate changes the log."""
    rnd = random.Random(11)
    case = learner_case(rnd, {}, 100)
    changed = json.loads(json.dumps(case))
    changed["params"]["learning_rate"] = f(math.nextafter(0.1, 1.0))
    cpython = replay_cpython([case])
    micropython = replay_micropython(board, [changed], tmp_path)
    with pytest.raises(AssertionError, match="logs differ"):
        assert_same_log(cpython, micropython)



def test_precompiled_core_replays_identically(tmp_path):
    """The board files compiled with mpy-cross (what a board with little RAM should get)."""
    require_tool(MPY_CROSS, "mpy-cross", "pip install mpy-cross, matching the micropython "
                                         "version; part of the test extra")
    root = tmp_path / "board-mpy"
    (root / "minitaxis").mkdir(parents=True)
    for name in BOARD_FILES:
        subprocess.run([MPY_CROSS, "-o", str(root / "minitaxis" / (name + ".mpy")),
                        str(ROOT / "minitaxis" / (name + ".py"))], check=True, timeout=60)
    cases = seeded_cases()[::3] + [ERRORS_CASE]
    log = replay_micropython(root, cases, tmp_path)
    assert_same_log(replay_cpython(cases), log)
    code = "import sys\nsys.path.insert(0, '.')\nimport minitaxis\nprint(minitaxis.__file__)\n"
    assert run_micropython(root, ["-c", code])[-1].endswith("__init__.mpy")


# -- hypothesis: random parameter sets, readings and streams ----------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False)
unit = st.floats(0.0, 1.0)
params_strategy = st.fixed_dictionaries({
    "learning_rate": st.floats(0.0, 1.0, exclude_min=True),
    "discount": st.floats(0.0, 1.0, exclude_max=True),
    "epsilon": unit,
    "p_active_to_passive": unit,
    "p_passive_to_active": unit,
    "passive_penalty": st.floats(max_value=0.0, allow_infinity=False),
    "initial_phase": st.integers(0, 1),
    "reward_rule": st.sampled_from(("thesis", "active-penalty")),
    "filter_window": st.integers(1, 64),
    "epsilon_schedule": st.sampled_from(("static", "decay", "stay-explore")),
    "epsilon_decay": st.floats(0.0, 1.0, exclude_min=True),
    "epsilon_min": unit,
    "epsilon_explore": unit,
    "stay_fraction": unit,
}).filter(lambda p: -p["passive_penalty"] / (1.0 - p["discount"]) <= params_module.Q_BOUND)


@st.composite
def hypothesis_cases(draw):
    params = draw(params_strategy)
    readings = draw(st.lists(st.one_of(finite, st.integers(-2**60, 2**60)),
                             min_size=1, max_size=40))
    n = len(readings)
    stream = st.floats(0.0, 1.0, exclude_max=True)
    uniforms = draw(st.lists(stream, min_size=3 * n, max_size=3 * n))
    tokens = [r if isinstance(r, int) else f(r) for r in readings]
    learner = {"kind": "learner", "params": encode_params(params), "readings": tokens,
               "uniforms": [f(u) for u in uniforms]}
    motion_uniforms = draw(st.lists(stream, min_size=2 * n, max_size=2 * n))
    loop = {"kind": "loop", "params": encode_params(params), "settings": {},
            "readings": tokens, "learner_uniforms": learner["uniforms"],
            "motion_uniforms": [f(u) for u in motion_uniforms], "interval": f(0.5),
            "max_steps": n}
    return [learner, loop]


@settings(max_examples=int(os.environ.get("MINITAXIS_MP_EXAMPLES", "25")), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(cases=hypothesis_cases())
def test_random_cases_identical_under_micropython(board, tmp_path, cases):
    assert_same_log(replay_cpython(cases), replay_micropython(board, cases, tmp_path))
