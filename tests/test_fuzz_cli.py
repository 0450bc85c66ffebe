"""Fuzz: every subcommand with hostile options, and every loader with random bytes.

Argument vectors are built from each subcommand's own argparse parser (found
through the top-level parser, so a command added later is fuzzed too): a
random subset of its options, each with a hostile value (nan, inf, huge,
negative, empty, non-UTF-8, malformed settings, unwritable or special paths).
The property: the exit status is one of 0, 1, 2, 130, 143, stderr holds no
traceback, and an error takes at most a few lines.

Every command runs to the end, in this process. Options in ``BASE`` come
first (the fuzzed ones override them); those in ``LIMITS`` come last and
always win, so a run never waits on hardware or simulates for long:
``run --steps 1`` (the bench drive, the emulated TSL2591), ``probe --count 1``,
``compare --bootstrap 20``, ``tune --trials 1 --seeds 1 --duration 5`` (a fresh
SQLite study in the temporary folder each time), ``profile --readings 1
--every 0.001``, ``twin``/``publish-light --duration 0.05``. A fuzzed value of
a limited option is still parsed by argparse (its type), not checked further.

``twin`` and ``publish-light`` open a ROS 2 transport: here every transport
they ask for is the in-memory one (``hal.ros2.memory``, the same contract as
DDS and rclpy, which are tested with real DDS elsewhere), by replacing
``hal.ros2.transport.open_transport`` for the test; no option a user sees
selects it. Options in ``SKIP`` are not fuzzed in-process: ``tune --workers N``
starts a Dask cluster of N processes (seconds each; tested in the tune tests).
Commands in ``THINNED`` sweep every other value of each option (the random
fuzz still draws from all of them).
"""

import argparse
import contextlib
import io
import json
import math
import os
import re
import stat

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from minitaxis import checkpoint, motion, params
from minitaxis.cli import build_parser, main
from minitaxis.cli.options import load_config
from minitaxis.errors import BadParameter, CheckpointError, UsageError
from minitaxis.trace import TraceError, read_rows
from test_rooms import ROOM  # a good room with a decoy and random starts

STATUSES = {0, 1, 2, 130, 143}
GOOD_ROOM = ROOM.replace("noise_sd = 0.05", "noise_sd = 0.05\nshot_noise = 0.1\nquantum = 0.01\n"
                         "saturation = 100.0") + "[zones]\ncapture_radius = 1.0\n"
MAX_ERROR_LINES = 6

TUNE_DB = "tune-fuzz.db"  # in the fuzz folder, removed before each run
BASE = {
    "sim": ["--duration", "3", "--scenario", "gaussian-orientation"],
    "compare": ["--duration", "3", "--scenario", "gaussian-orientation"],
    "report": ["--peak", "1,1"],
    "run": ["--sensor", "serial:PTY", "--drive", "none", "--interval", "0.001"],
    "probe": ["--sensor", "serial:PTY"],
    "tune": ["--scenario", "gaussian-orientation", "--storage", "sqlite:///" + TUNE_DB],
    "profile": ["--sensor", "serial:PTY", "--distances", "0,1,2", "--out",
                "profile-out.csv"],
    "twin": ["--scenario", "gaussian-orientation"],
    "publish-light": ["--sensor", "tsl2591:emulated=200"],
}
LIMITS = {"run": ["--steps", "1"], "probe": ["--count", "1"], "compare": ["--bootstrap", "20"],
          "tune": ["--trials", "1", "--seeds", "1", "--duration", "5"],
          "profile": ["--readings", "1", "--every", "0.001"],
          "twin": ["--duration", "0.05"], "publish-light": ["--duration", "0.05"]}
SKIP = {"tune": ("--workers",)}
THINNED = ("tune",)  # a run opens a study (~0.3 s): the sweep takes every other value

NUMBERS = ["nan", "inf", "-inf", "1e308", "1e400", "-1", "0", "", "99999999999999999999",
           "9" * 400, "9" * 5000, "x", "\udcff", "1e-300", "\u00b2", "1,2", "2"]
PARAMS = ["noise=1e308", "spread_far=1e-308", "ambient=1.7e308", "amplitude=1.7e308",
          "epsilon=" + "9" * 400, "epsilon=1e400", "epsilon=nan", "interval=1e-300",
          "interval=-1", "interval=x", "bogus=1", "=1", "epsilon=", "epsilon", "\udcff=1",
          "filter_window=99999999999999999999", "filter_window=0.5", "seed=1",
          "reward_rule=\udcff", "epsilon_schedule=", "turn_rate_min=9", "quantum=1e-308",
          "sensor_noise=1e308", "sensor_offset=1.7e308", "tail_decay=0", "decay=1e-320",
          "peak_x=1e308", "capture_radius=1e308", "beam_deg=1e308", "initial_phase=2",
          "shot_noise=1e308", "saturation=-1"]
HOSTILE = ["nan", "inf", "-inf", "1e308", "1e400", "-1e400", "-1", "0", "", " ", "-",
           "99999999999999999999", "9" * 400, "x", "\udcff", "caf\udce9", "1", "0.5", "2",
           "1,2", "1,2,3", "nan,nan", "1,2,3,4", "inf,0", "=", "a=b", "0x10", "1_000", "-0",
           "1e-300", "\x00", "\u00b2", "none"]
SPECS = ["serial:/dev/null@99999999999999999999", "serial:/dev/null@\u00b2", "serial:",
         "tsl2591:emulated=nan", "tsl2591:emulated=1e400", "tsl2591:emulated=-5",
         "tsl2591:99999999999999999999", "tsl2591:1:0x99999999999", "tsl2591:emulated=20000",
         "ros:", "create3:bad ns", "none", "lamp", "serial:/nonexistent/tty"]
SETTINGS = (list(params.NAMES) + list(motion.NAMES) + ["interval", "bogus", ""]
            + ['ambient', 'amplitude', 'beam_deg', 'capture_radius', 'crossing_radius', 'decay',
               'noise', 'peak_x', 'peak_y', 'profile', 'quantum', 'sensor_noise', 'sensor_offset',
               'spread_across', 'spread_far', 'spread_near', 'tail_decay', 'shot_noise',
               'saturation'])
PATH_WORDS = ("FILE", "DIR", "LOG", ".csv", ".json", ".toml")
DEVICES = ("/dev/zero", "/dev/full", "/dev/null")
PATH_OPTIONS = ("--out", "--log", "--checkpoint", "--config", "--record")


def _subparsers():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, dict(sub.choices)


PARSER, COMMANDS = _subparsers()


# the module_device fixture's readings: a serial light sensor (a real pty) for serial: specs
DEVICE_STREAM = {"readings": [float(i % 97 + 1) for i in range(2000)], "period_s": 0.002}


@pytest.fixture(scope="module")
def files(tmp_path_factory, module_device):
    """Paths for path options: new, garbage, a directory, special files, unwritable; and
    sensor specs naming the pty."""
    BASE["run"][1] = BASE["probe"][1] = BASE["profile"][1] = "serial:" + module_device.port
    port = module_device.port
    SPECS.extend(["serial:%s@99999999999999999999" % port, "serial:" + port, "serial:%s@0" % port])
    d = tmp_path_factory.mktemp("fuzz")
    _populate(d)
    names = ["new.out", "good.csv", "garbage.bin", "bom.toml", "nan.toml", "arr.toml", "trace.csv",
             "profile.csv", "ck.json", "nodir/x.json", "\udcff.csv", ".", "room.toml",
             "badroom.toml", "hugeroom.toml"]
    paths = [str(d / n) for n in names] + [""] + list(DEVICES) + [str(d)]
    return d, paths


def _populate(d):
    """(Re)write the fuzz folder's files: a command may replace one (profile --out FILE)."""
    (d / "good.csv").write_text("t,x,y,heading,reading,phase,state,action,reward,hazard\n"
                                "0.000000,0.0,0.0,0.0,1.0,0,0,0,0.0,\n"
                                "1.500000,0.5,0.5,45.0,2.0,1,3,0,0.0,\n")
    (d / "garbage.bin").write_bytes(bytes(range(256)) * 3)
    (d / "bom.toml").write_bytes(b"\xef\xbb\xbfepsilon = 0.2\n")
    (d / "nan.toml").write_text("epsilon = nan\n")
    (d / "arr.toml").write_text("epsilon = [1, 2]\n")
    (d / "trace.csv").write_text("t,x,y,heading,reading,phase,state,action,reward,hazard\n"
                                 "0.000000,0.0,0.0,0.0,1.0,0,0,0,0.0,\n"
                                 "1e400,1.0,1.0,0.0,1.0,0,0,0,0.0,\n")
    (d / "profile.csv").write_bytes(b"\xef\xbb\xbfdistance_m,reading\n0,1e308\n1,1.7e308\n2,0\n")
    (d / "ck.json").write_text(json.dumps({"kind": checkpoint.KIND, "format": 1, "run": {},
                                           "learner": 5, "streams": "x", "decisions": 0}))
    (d / "room.toml").write_text(GOOD_ROOM)
    (d / "badroom.toml").write_text(GOOD_ROOM.replace("noise_sd = 0.05", "noise_sd = -1"))
    (d / "hugeroom.toml").write_text(GOOD_ROOM.replace("amplitude = 40.0", "amplitude = 1.7e308")
                                     .replace("amplitude = 30.0", "amplitude = 1e308"))


def _sweep_values(action, paths):
    """Every hostile value of ``action``'s kind, for the one-option-at-a-time sweep."""
    option = (action.option_strings or [action.dest])[-1]
    metavar = str(action.metavar or "")
    if action.nargs == 0:
        return [None]
    if option in PATH_OPTIONS or not action.option_strings or \
            any(w in metavar for w in PATH_WORDS):
        return paths
    if metavar == "SPEC":
        return SPECS
    if option == "--param":
        return PARAMS + ["profile=" + p for p in paths]
    return NUMBERS


def _benign(action):
    """The option's own default as text, when it has a single one (else None)."""
    default = action.default
    if default is None or default is argparse.SUPPRESS or isinstance(default, (list, bool)):
        return None
    return str(default)


def _value(action, draw, paths):
    """A value for ``action``: hostile, or (sometimes) its default, so that the fuzz also
    reaches the checks behind the first option."""
    benign = _benign(action)
    if benign is not None and draw(st.booleans()):
        return benign
    option = (action.option_strings or [action.dest])[-1]
    metavar = str(action.metavar or "")
    if option in PATH_OPTIONS or not action.option_strings or \
            any(w in metavar for w in PATH_WORDS):
        return draw(st.sampled_from(paths))
    if metavar == "SPEC":
        return draw(st.sampled_from(SPECS + HOSTILE))
    if option == "--param":
        name = draw(st.sampled_from(SETTINGS))
        value = draw(st.sampled_from(HOSTILE + (paths if name == "profile" else [])))
        return draw(st.sampled_from([name + "=" + value, value]))
    if action.choices:
        return draw(st.sampled_from([str(c) for c in action.choices] + HOSTILE))
    return draw(st.one_of(st.sampled_from(HOSTILE),
                          st.floats(-10, 10).map(repr), st.integers(-3, 3).map(str),
                          st.text(max_size=6)))


@st.composite
def argvs(draw, command, paths):
    """An argument vector for ``command`` drawn from its parser."""
    sub = COMMANDS[command]
    actions = [a for a in sub._actions if not isinstance(a, argparse._HelpAction)
               and not set(a.option_strings) & set(SKIP.get(command, ()))]
    chosen = draw(st.lists(st.sampled_from(actions), max_size=4))
    argv = [command] + BASE.get(command, [])
    for action in actions:  # required ones first (so the fuzz reaches past argparse)
        if action.required and action.option_strings and \
                action.option_strings[-1] not in BASE.get(command, []):
            argv += [action.option_strings[-1], _value(action, draw, paths)]
    positional = []
    for action in chosen:
        if not action.option_strings:
            positional.append(_value(action, draw, paths))
        elif action.nargs == 0:  # a flag
            argv.append(action.option_strings[-1])
        else:
            argv += [action.option_strings[-1], _value(action, draw, paths)]
    for action in actions:
        if not action.option_strings and not positional:
            positional.append(_value(action, draw, paths))
    # "--" keeps a positional that starts with "-" a positional
    return argv + LIMITS.get(command, []) + (["--"] + positional[:1] if positional else [])


def _capture():
    out = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")  # strict, as a UTF-8 stdout is
    err = io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors="backslashreplace")
    return out, err


def run_main(argv):
    """(status, stderr) of ``minitaxis argv`` in this process; anything but SystemExit
    or a return escaping ``main`` fails the test (that is the traceback a user sees)."""
    out, err = _capture()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as e:
            status = 0 if e.code is None else e.code
        sys_err = err
        sys_err.flush()
        out.flush()
    return status, err.buffer.getvalue().decode("utf-8", "replace")


# What a command says on stderr on its way (not errors): profile's prompts and each
# distance's statistics.
PROGRESS = re.compile(r"distance \d+ of \d+: put the sensor |\s+-?[\d.]+ m: mean ")


def check(argv, status, err):
    assert status in STATUSES, (argv, status, err)
    assert "Traceback" not in err, (argv, err)
    if status:
        errors = [line for line in err.splitlines() if not PROGRESS.match(line)]
        assert len(errors) <= MAX_ERROR_LINES, (argv, err)


FULL = sorted(COMMANDS)


def test_every_subcommand_is_fuzzed():
    """A command added later needs its BASE (and LIMITS, if it could run long) here."""
    assert set(BASE) == set(COMMANDS) and len(COMMANDS) >= 9


@pytest.fixture
def memory_transport(monkeypatch):
    """Every ROS 2 transport a command opens is the in-memory one (see the docstring)."""
    from hal.ros2 import contract, messages, transport

    real = transport.open_transport

    def memory(kind=contract.AUTO, domain_id=None, needs=messages.KINDS, required=None):
        transport.choose(kind, needs, required)  # the option is still checked as given
        return real(contract.MEMORY, domain_id, needs, required)

    monkeypatch.setattr(transport, "open_transport", memory)


def _fresh(directory):
    """Before each run: the fuzz files as they were, no tune study left from the last."""
    _populate(directory)
    for name in (TUNE_DB, "profile-out.csv"):
        if (directory / name).exists():
            os.remove(directory / name)
    for stale in ("ck.json.lock", "new.out.lock", "garbage.bin.lock"):
        assert not (directory / stale).exists()  # every run released its locks
    for device in DEVICES:  # no run replaced a device it was given as a path (as root it can)
        assert stat.S_ISCHR(os.stat(device).st_mode), device


@pytest.mark.parametrize("command", FULL)
def test_commands_run_on_hostile_options(command, files, monkeypatch, memory_transport):
    directory, paths = files
    monkeypatch.chdir(directory)

    @settings(max_examples=40, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def fuzz(data):
        argv = data.draw(argvs(command, paths))
        _fresh(directory)
        status, err = run_main(argv)
        check(argv, status, err)

    fuzz()


@pytest.mark.parametrize("command", FULL)
def test_each_option_with_each_hostile_value(command, files, monkeypatch, memory_transport):
    """The sweep: one option at a time, every hostile value of its kind, the rest BASE."""
    directory, paths = files
    monkeypatch.chdir(directory)
    sub = COMMANDS[command]
    for action in sub._actions:
        if isinstance(action, argparse._HelpAction) or \
                set(action.option_strings) & set(SKIP.get(command, ())):
            continue
        for k, value in enumerate(_sweep_values(action, paths)):
            if command in THINNED and k % 2:
                continue
            argv = [command] + BASE[command]
            if not action.option_strings:
                tail = ["--", value]
            else:
                argv += [action.option_strings[-1]] + ([] if value is None else [value])
                tail = ["--", str(directory / "good.csv")] if command == "report" else []
            argv += LIMITS.get(command, []) + tail
            _fresh(directory)
            status, err = run_main(argv)
            check(argv, status, err)


# ----- loaders: random bytes -------------------------------------------------------------------

def _good_checkpoint():
    from minitaxis import seeding
    from minitaxis.learner import Learner

    streams = {"learner": seeding.stream(0, "learner"), "motion": seeding.stream(0, "motion")}
    learner = Learner(params.Params(), rng=streams["learner"].random)
    run = {"seed": 0, "interval": 0.1, "controller": "learner",
           "settings": params.Params().to_dict(), "motion": motion.Motion().to_dict()}
    return checkpoint.make(run, learner, streams, 0, None, "started")


GOOD = json.dumps(_good_checkpoint()).encode()
GOOD_CONFIG = b"epsilon = 0.2\nactive_speed = 0.15\nnoise = 0.3\n"
GOOD_TRACE = (b"t,x,y,heading,reading,phase,state,action,reward,hazard\n"
              b"0.0,0.0,0.0,0.0,12.5,1,0,0,0.0,\n1.5,0.3,0.0,0.0,13.0,1,3,0,0.0,\n")


def _loaders():
    """Every loader of a user's file, the error it must raise on anything else, and a valid
    sample it must accept (so a loader that refused everything would fail here)."""
    from sim import rooms
    from sim.profile import EXAMPLE_PROFILE, load_profile
    from sim.report import ReportError, read_trace

    with open(EXAMPLE_PROFILE, "rb") as f:
        profile = f.read()
    with open(rooms.shipped("gaussian-orientation"), "rb") as f:
        room = f.read()
    return ((checkpoint.load, CheckpointError, GOOD), (load_config, UsageError, GOOD_CONFIG),
            (load_profile, BadParameter, profile), (read_rows, TraceError, GOOD_TRACE),
            (read_trace, ReportError, GOOD_TRACE), (rooms.load, BadParameter, room))


LOADERS = _loaders()
SAMPLES = [sample for _, _, sample in LOADERS]
JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=4),
                    lambda kids: st.lists(kids, max_size=3)
                    | st.dictionaries(st.text(max_size=4), kids, max_size=3), max_leaves=8)
BYTES = st.one_of(st.binary(max_size=300), st.sampled_from(SAMPLES + [b"\xef\xbb\xbf" + GOOD]),
                  st.sampled_from(SAMPLES).flatmap(
                      lambda s: st.binary(max_size=40).map(lambda b: s[:len(s) // 2] + b)))


@pytest.mark.parametrize("load, errors, sample", LOADERS, ids=lambda v: getattr(v, "__name__", ""))
def test_every_loader_accepts_its_valid_sample(tmp_path, load, errors, sample):
    path = tmp_path / "f"
    path.write_bytes(sample)
    assert load(str(path)) is not None


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=BYTES)
def test_random_bytes_in_every_loader_are_its_own_error(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("bytes") / "f"
    path.write_bytes(data)
    for load, errors, sample in LOADERS:
        try:
            load(str(path))
        except errors:
            # refusing is right for anything but the loader's own valid sample
            assert data != sample, "%s refused its valid sample" % load.__name__


def _mutate(doc, keys, value):
    node = doc
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value


def _key_paths(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from _key_paths(v, prefix + (k,))


KEY_PATHS = [p for p in _key_paths(_good_checkpoint()) if "internal" not in p[-1:]] + \
    [("streams", "learner", "internal")]


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(keys=st.sampled_from(KEY_PATHS), value=JSON)
def test_a_checkpoint_with_any_field_replaced_resumes_or_is_one_line(tmp_path_factory, keys,
                                                                     value):
    d = tmp_path_factory.mktemp("mut")
    doc = _good_checkpoint()
    _mutate(doc, keys, value)
    (d / "ck.json").write_text(json.dumps(doc))
    argv = ["run", "--sensor", "tsl2591:emulated", "--drive", "none", "--steps", "1",
            "--interval", "0.1", "--resume", "--checkpoint", str(d / "ck.json")]
    status, err = run_main(argv)
    check(argv, status, err)
    assert status in (0, 2), err
    if status == 0:  # what was resumed is a checkpoint the strict loader accepts again
        checkpoint.load(str(d / "ck.json"))
    assert os.listdir(d) == ["ck.json"] or "ck.json.journal.csv" in os.listdir(d)


def _room_doc():
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    return tomllib.loads(GOOD_ROOM)


ROOM_PATHS = [p for p in _key_paths(_room_doc())] + [("lamp",), ("lamp", 0), ("lamp", 1)]
TOML_VALUES = st.recursive(st.none() | st.booleans() | st.integers(-10 ** 30, 10 ** 30)
                           | st.floats() | st.text(max_size=6),
                           lambda kids: st.lists(kids, max_size=3)
                           | st.dictionaries(st.sampled_from(["x", "y", "amplitude", "decay",
                                                              "profile", "bogus", "target"]),
                                             kids, max_size=3), max_leaves=8)


def _room_mutate(doc, keys, value):
    node = doc
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value


@settings(max_examples=200, deadline=None, suppress_health_check=list(HealthCheck))
@given(keys=st.sampled_from(ROOM_PATHS), value=TOML_VALUES, extra=st.booleans())
def test_a_room_with_any_field_replaced_builds_or_is_one_line(keys, value, extra):
    """Any key of a good room replaced by any TOML-like value (or a key added): the room
    builds, or the loader says what is wrong in one line; nothing else escapes."""
    from sim import rooms

    doc = _room_doc()
    if extra:
        node = doc
        for k in keys[:-1]:
            node = node[k]
        if isinstance(node, dict):
            node["extra_key"] = value
    else:
        _room_mutate(doc, keys, value)
    try:
        room = rooms.build(doc, source="fuzz.toml")
    except BadParameter as e:
        assert "\n" not in str(e) and str(e).startswith("room 'fuzz.toml': ")
        return
    top = room.field.max_reading
    assert math.isfinite(top) and room.start(0, 1) is not None
