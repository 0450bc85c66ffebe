"""One validator per setting, every way in through it: random values, every door, one verdict.

For a setting and a random value (hypothesis: in range, at the edges, beyond, NaN,
infinities, 10**400, strings), each way a value comes in is asked whether it takes it:
``--param`` and ``--config`` (the command's own validation, ``sim``'s plan, no run),
a presets file, a ``tune --space`` range with the value at one end, the Python API
(``Params``, ``Job``, ``run_loop``, the ROS adapters), and a checkpoint holding it. The
property: every way gives the verdict of the setting's one range (written out here as
the oracle), and every refusal is one short line.
"""

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from minitaxis import checkpoint, limits, motion, params, seeding
from minitaxis.cli import build_parser
from minitaxis.errors import BadParameter, UsageError

pytest.importorskip("numpy")

VALUES = st.one_of(
    st.floats(), st.floats(0.0, 2.0), st.floats(-3.0, 0.0), st.integers(-3, 3),
    st.sampled_from([0.001, 0.000999, 86400.0, 86400.5, 1e-9, 1e300, 1e-300, 10 ** 400,
                     0.0, 1.0, 1.0000001, -2.0, 5e-324]))

# setting -> the oracle: its valid range as the specification states it (not the code's)
ORACLE = {
    "interval": lambda x: 0.001 <= x <= 86400.0,
    "epsilon": lambda x: 0.0 <= x <= 1.0,
    "learning_rate": lambda x: 0.0 < x <= 1.0,
    "discount": lambda x: 0.0 <= x < 1.0,
    "p_active_to_passive": lambda x: 0.0 <= x <= 1.0,
    "passive_penalty": lambda x: x <= 0.0 and -x / 0.9 <= params.Q_BOUND,
    "active_speed": lambda x: 0.0 <= x <= 0.306,
}
SPACE_OK = {"interval", "epsilon", "learning_rate", "discount", "p_active_to_passive",
            "active_speed"}


def _verdict(fn):
    """True if ``fn()`` takes the value; False if it refuses in one line."""
    try:
        fn()
    except (BadParameter, UsageError) as e:
        assert "\n" not in str(e) and len(str(e)) < 600, str(e)
        return False
    return True


def _finite(value):
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _text(value):
    return repr(value) if isinstance(value, float) else str(value)


def _toml(value):
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if value != value else ("inf" if value > 0 else "-inf")
    return _text(value)


def _cli(tmp_path, *argv):
    from minitaxis.cli import sim_cmd

    args = build_parser().parse_args(["sim", "--duration", "3", "--scenario",
                                      "gaussian-orientation", "--seeds", "1"] + list(argv))
    return sim_cmd.plan(args)


def _checkpoint(tmp_path, name, value):
    from minitaxis.learner import Learner

    streams = {"learner": seeding.stream(0, "learner"), "motion": seeding.stream(0, "motion")}
    learner = Learner(params.Params(), rng=streams["learner"].random)
    run = {"seed": 0, "interval": 0.1, "controller": "learner",
           "settings": params.Params().to_dict(), "motion": motion.Motion().to_dict()}
    data = checkpoint.make(run, learner, streams, 0, None, "started")
    if name == "interval":
        data["run"]["interval"] = value
    else:
        return None  # learner values in a checkpoint: test_fuzz_cli mutates every field
    path = tmp_path / ("ck-%d.json" % id(value))
    path.write_text(json.dumps(data, allow_nan=True))

    def load():
        try:
            checkpoint.load(str(path))
        except checkpoint.CheckpointError as e:
            raise BadParameter(str(e))
    return load


def _ways(tmp_path, name, value):
    """``{way: callable}``: each door the value may come in by."""
    from sim import presets
    from sim.engine import Job
    from sim.tune import space

    text = _text(value)
    config = tmp_path / ("c-%d.toml" % id(value))
    config.write_text("%s = %s\n" % (name, _toml(value)))
    preset = tmp_path / ("p-%d.toml" % id(value))
    preset.write_text("[learner]\n%s = %s\n" % (name, _toml(value)))
    ways = {
        "--param": lambda: _cli(tmp_path, "--param", "%s=%s" % (name, text)),
        "--config": lambda: _cli(tmp_path, "--config", str(config)),
        "presets": lambda: presets.load(str(preset)),
    }
    if name in SPACE_OK and _finite(value):
        other = {"interval": 1.0, "active_speed": 0.1, "passive_penalty": -1.0}.get(name, 0.5)
        if float(value) != other:
            low, high = sorted((float(value), other))
            ways["--space"] = lambda: space.build_space("learner", [space.Dim(name, low, high)])
    if name == "interval":
        ways["Job"] = lambda: Job("gaussian-orientation", duration_s=1.0, interval_s=value)
        ways["run_loop"] = lambda: _run_loop(value)
        ways["limits"] = lambda: limits.interval(value)
        ways["checkpoint"] = _checkpoint(tmp_path, name, value)
    elif name == "active_speed":
        ways["Motion"] = lambda: motion.Motion(**{name: value})
    else:
        ways["Params"] = lambda: params.Params(**{name: value})
    return dict((k, v) for k, v in ways.items() if v is not None)


def _run_loop(value):
    from minitaxis.loop import LearnerController, run_loop
    from minitaxis.ports import ManualClock, NullDrive

    class Const:
        def read(self):
            return 1.0

    run_loop(LearnerController(), Const(), NullDrive(), ManualClock(), value, max_steps=1)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(ORACLE)), value=VALUES)
def test_every_way_in_gives_the_settings_one_verdict(tmp_path, name, value):
    ok = _finite(value) and not isinstance(value, bool) and ORACLE[name](float(value))
    if name == "interval" and ok and 3.0 / float(value) > limits.MAX_DECISIONS:
        ok = False  # the decision-count bound at --duration 3 (never at these values)
    verdicts = dict((way, _verdict(fn)) for way, fn in _ways(tmp_path, name, value).items())
    assert set(verdicts.values()) == {ok}, (name, value, verdicts)


@settings(max_examples=60, deadline=None)
@given(value=VALUES, option=st.sampled_from(["--odom-timeout", "--max-reading-age",
                                             "--serial-timeout"]))
def test_every_timeout_is_bounded_by_a_day_on_the_command_line_and_in_the_api(value, option):
    from hal.ros2 import create3, light

    ok = _finite(value) and not isinstance(value, bool) and 0.0 < float(value) <= 86400.0
    args = ["run", "--sensor", "tsl2591:emulated", "--drive", "none", option, _text(value)]
    from minitaxis.cli import run_cmd

    def cli():
        try:
            parsed = build_parser().parse_args(args)
        except SystemExit:  # argparse's own type check (float): a malformed number
            raise UsageError("argparse refused %s" % _text(value)[:40])
        run_cmd._plan(parsed)

    verdicts = {"cli": _verdict(cli), "limits": _verdict(lambda: limits.timeout(value))}
    if option == "--odom-timeout":
        verdicts["Create3Drive"] = _verdict(lambda: _drive(create3, value))
    elif option == "--max-reading-age":
        verdicts["RosLight"] = _verdict(lambda: _light(light, value))
    if not _finite(value) and verdicts["cli"] and not ok:
        pytest.fail("%s %r taken" % (option, value))
    assert set(verdicts.values()) == {ok}, (option, value, verdicts)


def _drive(create3, value):
    from hal.ros2.memory import MemoryTransport

    tr = MemoryTransport(0)
    try:
        create3.Create3Drive(tr, odom_timeout_s=value, wait=False).close()
    finally:
        tr.close()


def _light(light, value):
    from hal.ros2.memory import MemoryTransport

    tr = MemoryTransport(0)
    try:
        light.RosLight(tr, "/light", max_age_s=value).close()
    finally:
        tr.close()
