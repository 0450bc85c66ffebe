"""Rooms: the schema, bad rooms, lamps that add, the sensor model in both engines,
random starts, where runs end, and the two engines agreeing on a room with a decoy."""

import json
import math
import os
import random
import re

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from minitaxis.robot import BODY_RADIUS_M

from minitaxis.cli import main
from minitaxis.errors import BadParameter
from sim import rooms, scenarios
from sim.batch_world import BatchSensor, BatchWorld
from sim.engine import Job, get_engine
from sim.intervals import format_count, wilson_interval
from sim.metrics import from_trace
from sim.sensor_model import ModelSensor
from sim.world import SimSensor, World

HERE = os.path.dirname(os.path.abspath(__file__))
DOCS = os.path.join(os.path.dirname(HERE), "docs", "rooms.md")

ROOM = """\
name = "two-lamps"
[arena]
width = 8.0
height = 8.0
[[lamp]]
x = 5.0
y = 5.0
amplitude = 40.0
decay = 0.5
flicker = 0.1
target = true
[[lamp]]
x = 1.0
y = 7.0
amplitude = 30.0
decay = 0.4
[sensor]
orientation = true
noise_sd = 0.05
[starts]
random = true
min_distance = 2.0
max_distance = 5.0
"""


def write(tmp_path, text, name="room.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def shipped_rooms():
    out = []
    for folder, _, names in os.walk(rooms.ROOMS_DIR):
        out += [os.path.join(folder, n) for n in sorted(names) if n.endswith(".toml")]
    return out


# -- the schema ------------------------------------------------------------------------------

@pytest.mark.parametrize("path", shipped_rooms(), ids=os.path.basename)
def test_every_shipped_room_loads_and_rebuilds_from_its_document(path):
    room = rooms.load(path)
    again = rooms.build(room.to_dict())
    described = room.describe()
    assert described["room"].pop("source") == path
    assert again.describe() == described
    assert json.dumps(room.describe())  # JSON as it is
    assert len(room.starts) >= 1 and room.field.value(*room.peak) > 0.0


def test_the_heldout_suite_has_the_conditions_it_promises():
    held = [rooms.load(p) for p in shipped_rooms() if "%sheldout%s" % (os.sep, os.sep) in p]
    assert len(held) >= 9
    models = [r.sensor_model for r in held]
    assert sorted(m.noise_sd for m in models if not m.shot_noise and not m.offset
                  and m.noise_sd)[:2] == [0.05, 0.2]  # additive noise at two levels
    assert any(m.shot_noise and m.quantum == 1.0 and m.saturation for m in models)
    assert any(m.offset for m in models) and any(m.recorded for m in models)
    decoyed = [r for r in held if r.decoys]
    assert any(max(l.brightness for l in r.lamps if not l.target) < r.target.brightness
               for r in decoyed)
    assert any(max(l.brightness for l in r.lamps if not l.target) > r.target.brightness
               for r in decoyed)
    assert any(r.random_starts and r.starts.max_distance >= 8.0 for r in held)
    assert any(r.arena and min(abs(r.peak[0] - r.arena[0]), abs(r.peak[1] - r.arena[1])) <= 1.0
               for r in held)  # the source in a corner


@pytest.mark.parametrize("name", scenarios.NAMES)
def test_a_thesis_scenario_is_its_room_file(name):
    """The scenario and the shipped file build the same world (field, sensor, starts)."""
    scen = scenarios.scenario(name)
    room = rooms.load(rooms.shipped(name))
    assert scen.field.describe() == room.field.describe()
    assert scen.sensor_model.to_dict() == room.sensor_model.to_dict()
    assert scen.starts == room.starts and scen.arena == room.arena
    assert dict((s.name, s.default) for s in scenarios.SETTINGS[name]
                if s.default is not None) == \
        dict((n, v) for n, v in room.settings.items()
             if n in scenarios.setting_names(name) and n not in ("profile", "tail_decay"))


def test_a_room_file_takes_settings_as_a_scenario_does(tmp_path):
    path = write(tmp_path, ROOM)
    room = rooms.load(path, sensor_noise=0.2, peak_x=4.0, shot_noise=0.1, capture_radius=0.5)
    assert room.sensor_model.noise_sd == 0.2 and room.sensor_model.shot_noise == 0.1
    assert room.peak == (4.0, 5.0) and room.capture_radius == 0.5
    assert room.settings["sensor_noise"] == 0.2
    with pytest.raises(BadParameter, match="beam_deg does not apply to the target"):
        rooms.load(path, beam_deg=90.0)
    # the same through the scenario setting the CLI uses
    assert scenarios.scenario("mine", room=path, amplitude=50.0).target.amplitude == 50.0


def test_the_brightest_lamp_is_the_target_unless_one_says_so(tmp_path):
    text = ROOM.replace("target = true\n", "")
    room = rooms.load(write(tmp_path, text))
    assert room.peak == (5.0, 5.0) and room.decoys == ((1.0, 7.0),)
    swapped = rooms.load(write(tmp_path, text.replace("amplitude = 30.0", "amplitude = 50.0")))
    assert swapped.peak == (1.0, 7.0) and swapped.decoys == ((5.0, 5.0),)


# -- bad rooms -------------------------------------------------------------------------------

BAD = [
    (ROOM.replace("[sensor]", "[sensor]\nbogus = 1"), "unknown key 'bogus' in [sensor]"),
    (ROOM + "\n[extra]\nx = 1\n", "unknown key 'extra' in the room"),
    (ROOM.replace("x = 1.0\ny = 7.0\n", ""), "[[lamp]] 2 has no position"),
    (ROOM.replace("noise_sd = 0.05", "noise_sd = -0.05"), "noise_sd=-0.05 is out of range"),
    (ROOM.replace("noise_sd = 0.05", "shot_noise = -1"), "shot_noise=-1 is out of range"),
    (ROOM.replace("flicker = 0.1", "flicker = -0.1"), "flicker=-0.1 is out of range"),
    (ROOM.replace("amplitude = 30.0\ndecay = 0.4", 'profile = "missing.csv"'),
     "cannot read profile"),
    (ROOM.replace("decay = 0.4", "decay = 0.4\ntarget = true"), "lamps 1 and 2 are all target"),
    (ROOM.replace("[starts]\nrandom = true\nmin_distance = 2.0\nmax_distance = 5.0",
                  "[starts]\nposes = [[9.0, 1.0, 0.0]]"), "pose 1 (9, 1) is outside the arena"),
    (ROOM.replace("min_distance = 2.0", "min_distance = 20.0").replace("max_distance = 5.0",
                                                                         "max_distance = 30.0"),
     "min_distance=20.0 is larger than the arena"),
    (ROOM.replace("amplitude = 40.0", "amplitude = nan"), "amplitude=nan is invalid"),
    (ROOM.replace("amplitude = 40.0", "amplitude = inf"), "amplitude=inf is invalid"),
    (ROOM.replace("x = 5.0", "x = 1e300"), "x=1e+300 is out of range"),
    (ROOM.replace("amplitude = 40.0", "amplitude = 1.7e308").replace("amplitude = 30.0",
                                                                     "amplitude = 1e308"),
     "beyond the float range"),  # each lamp is finite, their sum is not
    (ROOM.replace("width = 8.0", "width = 1e9"), "width=1000000000.0 is out of range"),
    (ROOM.replace("decay = 0.5", "decay = 0.5\nprofile = 'x.csv'"), "amplitude does not apply "
     "to a profile lamp"),
    (ROOM.replace("noise_sd = 0.05", 'noise = "loud"'), "noise='loud' is invalid"),
    (ROOM.replace("noise_sd = 0.05", 'noise = "recorded"'), "needs a lamp whose profile has an "
     "sd column"),
    (ROOM.replace("noise_sd = 0.05", "saturation = 0.0"), "saturation=0.0 is out of range"),
    (ROOM.replace("noise_sd = 0.05", "offset = 10.0\nsaturation = 5.0"),
     "saturation=5.0 is at or below the ambient"),
    (ROOM.replace("orientation = true", "orientation = 1"), "orientation=1 is invalid"),
    (ROOM.replace("[starts]\nrandom = true", "[starts]\nrandom = false"), "[starts] has no poses"),
    (ROOM.split("[starts]")[0], "the room has no [starts]"),
    (ROOM.replace("min_distance = 2.0", "min_distance = 2.0\nposes = [[1, 1, 0]]"),
     "[starts] has poses and random"),
    (ROOM.replace("max_distance = 5.0", "max_distance = 1.0"),
     "max_distance=1.0 is not above min_distance=2.0"),
    (ROOM.replace('name = "two-lamps"', 'name = "../x"'), "name='../x' is invalid"),
    (ROOM.replace("[arena]\nwidth = 8.0\nheight = 8.0\n", "").replace("max_distance = 5.0\n",
                                                                       ""),
     "random without an [arena] needs max_distance"),
    ("lamp = 3\n[starts]\nposes=[[0,0,0]]\n", "expected 1 to 64 [[lamp]] tables"),
    ("[starts]\nposes=[[0,0,0]]\n", "the room has no [[lamp]]"),
    ("[[lamp]]\nx = 1\ny = 1\ndecay = 1\n[starts]\nposes=[[0,0,0]]\n", "[[lamp]] 1 has no "
     "amplitude"),
    ("[[lamp]]\nx = 1\ny = true\namplitude = 1\ndecay = 1\n[starts]\nposes=[[0,0,0]]\n",
     "[[lamp]] 1 y=True is invalid: expected a number"),
    (ROOM.replace("[zones]", "") + "[zones]\ncrossing_radius = 2.0\n",
     "expected 0 < crossing <= capture"),
    ("x = [1, 2", "is not valid TOML"),
    # shot noise whose variance overflows: an OverflowError traceback at 1e300 (with
    # noise_sd), or a room that loaded and whose first reading was inf (alone)
    (ROOM.replace("noise_sd = 0.05", "shot_noise = 1e300"), "beyond the float range"),
    (ROOM.replace("noise_sd = 0.05", "noise_sd = 1e300\nshot_noise = 1.0"),
     "beyond the float range"),
    # a target outside the walls: no run could ever arrive (it loaded, every run failed)
    (ROOM.replace("x = 5.0", "x = 20.0"), "the target (lamp 1, its peak at (20, 5)) is 12.2 m"),
    (ROOM.replace("x = 5.0", "x = 8.5") + "[zones]\ncapture_radius = 0.5\n",
     "not within its capture_radius 0.5 m: no run could arrive"),
]


@pytest.mark.parametrize("text,expected", BAD, ids=[str(i) for i in range(len(BAD))])
def test_a_bad_room_is_one_error_naming_the_file_and_key(tmp_path, text, expected):
    path = write(tmp_path, text)
    with pytest.raises(BadParameter) as e:
        rooms.load(path)
    message = str(e.value)
    assert expected in message and path in message, message
    assert "\n" not in message


@pytest.mark.parametrize("command", ["sim", "compare", "tune"])
def test_a_bad_room_on_the_command_line_is_one_line_exit_2_nothing_written(tmp_path, capsys,
                                                                           command):
    path = write(tmp_path, ROOM.replace("noise_sd = 0.05", "noise_sd = -1"))
    out = tmp_path / "out"
    extra = {"sim": ["--out", str(out)], "compare": ["--out", str(out)],
             "tune": ["--out", str(out / "t.toml"), "--storage",
                      "sqlite:///" + str(tmp_path / "t.db")]}[command]
    status = main([command, "--room", path, "--duration", "5"] + extra)
    err = capsys.readouterr().err
    assert status == 2 and len(err.splitlines()) == 1 and "noise_sd=-1 is" in err, err
    assert not out.exists() and not (tmp_path / "t.db").exists()


def test_the_twin_refuses_a_bad_room_in_one_line(tmp_path, capsys):
    path = write(tmp_path, ROOM.replace("x = 5.0", "x = nan"))
    assert main(["twin", "--room", path, "--duration", "0.05"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "x=nan" in err


def test_two_rooms_of_one_name_are_refused(tmp_path, capsys):
    a = write(tmp_path, ROOM, "a.toml")
    b = write(tmp_path, ROOM, "b.toml")
    assert main(["sim", "--room", a, "--room", b, "--duration", "5"]) == 2
    assert "already chosen" in capsys.readouterr().err


# -- lamps add ---------------------------------------------------------------------------------

def _metres(lo, hi):
    return st.floats(lo, hi).map(lambda v: round(v, 6))  # no subnormal offsets from a lamp


LAMP = st.fixed_dictionaries({
    "x": _metres(-5, 5), "y": _metres(-5, 5),
    "kind": st.sampled_from(["gaussian", "beam", "profile"]),
    "amplitude": st.floats(0.5, 100), "decay": st.floats(0.05, 2.0),
    "beam_deg": st.floats(-180, 180), "spread": st.floats(0.3, 3.0),
    "flicker": st.floats(0, 1)})


def _lamp_doc(lamp, profile):
    d = {"x": lamp["x"], "y": lamp["y"]}
    if lamp["kind"] == "gaussian":
        d.update(amplitude=lamp["amplitude"], decay=lamp["decay"], flicker=lamp["flicker"])
    elif lamp["kind"] == "beam":
        d.update(amplitude=lamp["amplitude"], beam_deg=lamp["beam_deg"],
                 spread_far=lamp["spread"], spread_near=0.5 * lamp["spread"],
                 spread_across=lamp["spread"])
    else:
        d.update(profile=profile, flicker=lamp["flicker"])
    return d


def _doc(lamps, orientation, offset):
    return {"lamp": lamps, "sensor": {"orientation": orientation, "offset": offset},
            "starts": {"poses": [[0.0, 0.0, 0.0]]}}


@settings(max_examples=60, deadline=None)
@given(lamps=st.lists(LAMP, min_size=1, max_size=4), orientation=st.booleans(),
       offset=st.floats(0, 50), points=st.lists(st.tuples(_metres(-8, 8), _metres(-8, 8),
                                                          st.floats(-4, 4)),
                                                min_size=1, max_size=5))
def test_the_readings_of_the_lamps_add(lamps, orientation, offset, points):
    from sim.profile import EXAMPLE_PROFILE

    docs = [_lamp_doc(lamp, EXAMPLE_PROFILE) for lamp in lamps]
    room = rooms.build(_doc(docs, orientation, offset))
    alone = [rooms.build(_doc([d], orientation, 0.0)) for d in docs]
    xs = np.array([p[0] for p in points])
    ys = np.array([p[1] for p in points])
    hs = np.array([p[2] for p in points])
    many = room.field.sample_many(xs, ys, np.cos(hs), np.sin(hs), None)
    for k, (x, y, h) in enumerate(points):
        parts = [r.field.value(x, y, h) for r in alone]
        want = offset + math.fsum(parts)
        got = room.field.value(x, y, h)
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
        assert many[k] == pytest.approx(want, rel=1e-9, abs=1e-12)  # the batch form too
        if orientation:  # every lamp is seen through its own orientation factor
            assert all(p <= r.field.value(x, y, h) * 10 + 1e-300 for p, r in zip(parts, alone))


def test_each_flickering_lamp_takes_its_own_normal():
    doc = _doc([{"x": 0.0, "y": 0.0, "amplitude": 10.0, "decay": 0.1, "flicker": 1.0},
                {"x": 3.0, "y": 0.0, "amplitude": 10.0, "decay": 0.1, "flicker": 2.0}],
               False, 0.0)
    field = rooms.build(doc).field
    assert field.normals == 2
    base = field.value(1.0, 0.0)
    e0, e1 = math.exp(-0.1), math.exp(-0.4)
    assert field.sample(1.0, 0.0, 0.0, (1.0, 0.0)) == pytest.approx(base + 1.0 * e0)
    assert field.sample(1.0, 0.0, 0.0, (0.0, 1.0)) == pytest.approx(base + 2.0 * e1)


# -- the sensor model ---------------------------------------------------------------------------

def _flat_room(**sensor):
    """A room whose light is 100 everywhere near the origin (a wide, flat Gaussian)."""
    doc = _doc([{"x": 0.0, "y": 0.0, "amplitude": 100.0, "decay": 1e-12}], False, 0.0)
    doc["sensor"] = sensor
    return rooms.build(doc)


def _scalar_readings(room, n, seed=1):
    world = World(0.0, 0.0, 0.0)
    sensor = room.sensor(world, random.Random(seed))
    return np.array([sensor.read() for _ in range(n)])


def _batch_readings(room, n, seed=1):
    world = BatchWorld(np.zeros(n), np.zeros(n), np.zeros(n), 1.0)
    sensor = room.batch_sensor()
    rng = np.random.default_rng(seed)
    normals = [rng.standard_normal(n) for _ in range(sensor.normals_per_reading)]
    return sensor.read(world, normals)


@pytest.mark.parametrize("readings", [_scalar_readings, _batch_readings], ids=["scalar", "batch"])
@pytest.mark.parametrize("sensor,sd", [({"noise_sd": 2.0}, 2.0),
                                       ({"shot_noise": 0.5}, 0.5 * 10.0),
                                       ({"noise_sd": 3.0, "shot_noise": 0.4},
                                        math.hypot(3.0, 0.4 * 10.0))])
def test_the_sd_of_many_noisy_readings_is_the_set_value(readings, sensor, sd):
    values = readings(_flat_room(**sensor), 20000)
    assert abs(np.std(values, ddof=1) - sd) <= 0.05 * sd
    assert abs(np.mean(values) - 100.0) < 0.1


@pytest.mark.parametrize("readings", [_scalar_readings, _batch_readings], ids=["scalar", "batch"])
def test_quantum_and_saturation_act_after_the_noise(readings):
    values = readings(_flat_room(noise_sd=5.0, quantum=2.0, saturation=104.0), 5000)
    assert np.all(values <= 104.0) and np.any(values == 104.0)
    below = values[values < 104.0]
    assert np.all(below == 2.0 * np.round(below / 2.0))


def test_the_plain_sensor_is_the_thesis_one_and_the_model_sensor_reads_the_same():
    """Additive noise and a quantum only: the SimSensor of before rooms; the ModelSensor
    makes the same numbers from the same stream."""
    room = _flat_room(noise_sd=1.5, quantum=0.5)
    world = World(0.0, 0.0, 0.0)
    plain = room.sensor(world, random.Random(3))
    assert type(plain) is SimSensor
    full = ModelSensor(world, room.field, room.sensor_model, random.Random(3))
    assert [plain.read() for _ in range(300)] == [full.read() for _ in range(300)]


RECORDED = ("distance_m,reading,sd,n\n0.0,50,1.0,20\n1.0,30,3.0,20\n2.0,10,5.0,20\n"
            "3.0,2,2.0,20\n")


def test_recorded_noise_is_the_profile_spread_interpolated_by_distance(tmp_path):
    profile = write(tmp_path, RECORDED, "p.csv")
    room = rooms.load(write(tmp_path, '[[lamp]]\nx = 0.0\ny = 0.0\nprofile = "p.csv"\n'
                                      '[sensor]\nnoise = "recorded"\n[starts]\nposes = '
                                      '[[1.5, 0, 0]]\n'))
    curve = room.target.curve
    assert curve.sd_at(0.5) == pytest.approx(2.0) and curve.sd_at(1.25) == pytest.approx(3.5)
    assert curve.sd_at(9.0) == 2.0 and curve.counts == (20, 20, 20, 20)
    assert rooms.load(profile.replace("p.csv", "room.toml")).sensor_model.recorded
    for x, sd in ((0.5, 2.0), (1.5, 4.0), (2.5, 3.5), (6.0, 2.0)):
        world = World(x, 0.0, 0.0)
        sensor = room.sensor(world, random.Random(5))
        values = np.array([sensor.read() for _ in range(20000)])
        assert abs(np.std(values, ddof=1) - sd) <= 0.05 * sd, x
        n = 20000
        bw = BatchWorld(np.full(n, x), np.zeros(n), np.zeros(n), 1.0)
        got = room.batch_sensor().read(bw, [np.random.default_rng(2).standard_normal(n)])
        assert abs(np.std(got, ddof=1) - sd) <= 0.05 * sd, x


def test_a_profile_without_the_spread_still_loads_and_one_with_it_describes_it(tmp_path):
    from sim.profile import load_profile

    old = load_profile(write(tmp_path, "distance_m,reading\n0,3\n1,2\n2,1\n", "old.csv"))
    assert not old.has_sd and "sd" not in old.describe()
    bare = load_profile(write(tmp_path, "0,3,0.1,5\n1,2,0.2,5\n2,1,0.3,5\n", "bare.csv"))
    assert bare.sds == (0.1, 0.2, 0.3) and bare.describe()["n"] == [5, 5, 5]
    for text, expected in (("distance_m,reading,sd,n\n0,3,-1,5\n1,2,0,5\n2,1,0,5\n", "sd -1.0"),
                           ("distance_m,reading,sd,n\n0,3,1,0.5\n1,2,0,5\n2,1,0,5\n", "n 0.5"),
                           ("distance_m,reading,bogus\n0,3,1\n1,2,0\n2,1,0\n", "header")):
        with pytest.raises(BadParameter, match=re.escape(expected)):
            load_profile(write(tmp_path, text, "bad.csv"))


def test_the_batch_sensor_holds_settings_per_robot():
    a, b = _flat_room(noise_sd=1.0, quantum=0.5), _flat_room(noise_sd=4.0, quantum=0.0)
    n = 6
    world = BatchWorld(np.zeros(n), np.zeros(n), np.zeros(n), 1.0)
    normals = [np.linspace(-2, 2, n)]
    both = BatchSensor.per_robot(a.field, [a.sensor_model, b.sensor_model] * 3).read(
        world, normals)
    alone = [r.batch_sensor().read(world, normals) for r in (a, b)]
    assert np.array_equal(both[0::2], alone[0][0::2]) and np.array_equal(both[1::2],
                                                                         alone[1][1::2])
    with pytest.raises(BadParameter, match="cannot share a batch"):
        BatchSensor.per_robot(a.field, [a.sensor_model, _flat_room().sensor_model])


def test_both_engines_read_a_multi_lamp_room_alike():
    """The same poses and normals give the same readings in the scalar and batch sensors
    (lamps, flicker, shot noise, quantum, saturation, front sensor)."""
    doc = _doc([{"x": 2.0, "y": 1.0, "amplitude": 40.0, "decay": 0.5, "flicker": 0.3},
                {"x": -1.0, "y": 2.0, "beam_deg": 30.0, "amplitude": 25.0, "spread_far": 2.0,
                 "spread_near": 0.7, "spread_across": 1.0},
                {"x": 0.0, "y": -2.0, "amplitude": 10.0, "decay": 0.2, "flicker": 0.5}],
               True, 3.0)
    doc["sensor"].update(noise_sd=0.2, shot_noise=0.3, quantum=0.01, saturation=60.0,
                         sensor_offset=0.14)
    room = rooms.build(doc)
    rng = np.random.default_rng(4)
    n = 50
    x, y, h = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    normals = [rng.standard_normal(n) for _ in range(room.batch_sensor().normals_per_reading)]
    assert len(normals) == 3
    batch = room.batch_sensor().read(BatchWorld(x, y, h, 1.0), normals)

    for i in range(n):
        world = World(x[i], y[i], h[i])
        sensor = room.sensor(world, random.Random(0))
        sensor._buf = [float(z[i]) for z in normals]  # this robot's normals, in draw order
        sensor._i = 0
        assert sensor.read() == pytest.approx(batch[i], abs=0.011), i


# -- random starts ------------------------------------------------------------------------------

def test_random_starts_are_the_same_per_seed_and_differ_across_seeds(tmp_path):
    room = rooms.load(write(tmp_path, ROOM))
    poses = [room.start(0, seed) for seed in range(200)]
    assert poses == [room.start(3, seed) for seed in range(200)]  # the seed decides
    assert len(set(poses)) == 200
    r = BODY_RADIUS_M
    box = (r, r, 8.0 - r, 8.0 - r)
    for x, y, h in poses:
        assert box[0] <= x <= box[2] and box[1] <= y <= box[3] and -180.0 <= h < 180.0
        assert 2.0 <= math.hypot(x - 5.0, y - 5.0) <= 5.0
    again = rooms.load(write(tmp_path, ROOM, "again.toml"))
    assert [again.start(0, s) for s in range(200)] == poses
    with pytest.raises(BadParameter, match="random: expected the run's seed"):
        room.start(0)
    several = room.starts.poses(7, 4)  # several robots in one run: the first is the run's
    assert several[0] == room.start(0, 7) and len(set(several)) == 4
    gen = np.random.default_rng(3)  # any uniform source, e.g. an environment's np_random
    assert room.starts.draw(gen.random) == room.starts.draw(np.random.default_rng(3).random)


def test_random_starts_are_the_runs_start_in_both_engines(tmp_path):
    path = write(tmp_path, ROOM)
    jobs = [Job("two-lamps", start_index=i % 5, seed=s, duration_s=20.0,
                scenario_settings={"room": path}) for i, s in enumerate(range(10, 20))]
    rows = [get_engine(e)(jobs) for e in ("scalar", "batch")]
    room = rooms.load(path)
    for job, a, b in zip(jobs, *rows):
        pose = room.start(0, job.seed)
        assert (a["start_x"], a["start_y"], a["start_heading_deg"]) == pose
        assert (b["start_x"], b["start_y"], b["start_heading_deg"]) == pose
        assert a["start"] == [pose[0], pose[1]]


def test_a_room_with_random_starts_prints_the_same_bytes_for_a_seed(tmp_path, capsys):
    path = write(tmp_path, ROOM)
    outs = []
    for seed in (0, 0, 1):
        assert main(["sim", "--room", path, "--duration", "30", "--seed", str(seed),
                     "--format", "json"]) == 0
        outs.append(capsys.readouterr().out)
    assert outs[0] == outs[1] != outs[2]


# -- where runs end -----------------------------------------------------------------------------

def _trace(points):
    return [{"t": t, "x": x, "y": y, "heading": 0.0, "reading": 1.0, "phase": 0, "state": 0,
             "action": 0, "reward": 0.0, "hazard": ""} for t, x, y in points]


@pytest.mark.parametrize("points,ended,decoy", [
    ([(0, 0.0, 0.0), (10, 4.5, 0.0)], "target", None),            # ends in the target zone
    ([(0, 0.0, 0.0), (10, 0.0, 9.5)], "decoy", 9.0 / 0.95),  # ends in the decoy's
    ([(0, 0.0, 0.0), (10, 0.0, 10.0), (20, 0.0, 0.0)], None, 9.0),  # passes through the decoy
    ([(0, 0.0, 0.0), (10, 2.0, 0.0)], None, None),                  # nowhere
    ([(0, 5.0, 0.0), (10, 5.0, 0.5)], "target", None),             # never leaves the target
])
def test_ended_at_on_hand_made_traces(points, ended, decoy):
    out = from_trace(_trace(points), peak=(5.0, 0.0), decoys=[(0.0, 10.0)])
    assert out["ended_at"] == ended
    if decoy is None:
        assert out["decoy_arrival_s"] is None
    else:
        assert out["decoy_arrival_s"] == pytest.approx(decoy)


def test_target_zone_wins_where_it_overlaps_a_decoys():
    out = from_trace(_trace([(0, 0.0, 0.0), (5, 1.4, 0.0)]), peak=(2.0, 0.0), decoys=[(1.0, 0.0)])
    assert out["ended_at"] == "target" and out["decoy_arrival_s"] == pytest.approx(0.0)


# -- Wilson intervals ---------------------------------------------------------------------------

@pytest.mark.parametrize("k,n,low,high", [
    # Newcombe (1998), Statistics in Medicine 17:857-872, Table I, method 3 (Wilson score)
    (81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718)])
def test_the_wilson_interval_equals_the_published_reference(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert round(lo, 4) == low and round(hi, 4) == high


def test_wilson_in_closed_form_at_the_ends_and_in_tables():
    z = 1.959963984540054
    assert wilson_interval(10, 10)[0] == pytest.approx(10 / (10 + z * z))
    assert wilson_interval(0, 10)[1] == pytest.approx(z * z / (10 + z * z))
    assert wilson_interval(0, 0) == [None, None]
    assert format_count(199, 200) == "199/200 [97.2-99.9 %]"
    assert format_count(200, 200) == "200/200 [98.1-100.0 %]"
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_summaries_carry_reach_ci_and_ended_at_decoy():
    from sim.compare import summarize as compare_summary
    from sim.metrics import summarize

    rows = [{"arrival_s": 10.0 if i < 7 else None, "crossing_s": None, "closest_m": 0.1,
             "retention": 1.0 if i < 7 else None, "ended_at": "decoy" if i >= 8 else None}
            for i in range(10)]
    for s in (summarize(rows), compare_summary(rows)):
        assert s["reach_ci"] == wilson_interval(7, 10) and s["ended_at_decoy"] == 2


# -- the two engines agree on a room with a decoy -----------------------------------------------

DECOY_ROOM = ROOM.replace("amplitude = 30.0", "amplitude = 35.0")
RUNS = 300


def _decoy_jobs(path):
    return [Job("two-lamps", start_index=i % 5, seed=i, duration_s=300.0,
                scenario_settings={"room": path}) for i in range(RUNS)]


def _decoy_disagreements(ref, got):
    from test_batch_engine import disagreements, ks_statistic

    failed = disagreements(ref, got)
    n, m = len(ref), len(got)
    p1 = np.mean([r["ended_at"] == "decoy" for r in ref])
    p2 = np.mean([r["ended_at"] == "decoy" for r in got])
    pooled = (p1 * n + p2 * m) / (n + m)
    se = math.sqrt(max(pooled * (1 - pooled), 1e-12) * (1 / n + 1 / m))
    if abs(p1 - p2) / se > 5.0 and abs(p1 - p2) > 0.01:
        failed.append("ended at decoy %.3f vs %.3f" % (p1, p2))
    da = [np.array([1e9 if r["decoy_arrival_s"] is None else r["decoy_arrival_s"] for r in x])
          for x in (ref, got)]
    if ks_statistic(*da) > 2.69 * math.sqrt((n + m) / (n * m)):
        failed.append("decoy arrival KS")
    return failed


@pytest.fixture(scope="module")
def decoy_room(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("room") / "two-lamps.toml")
    with open(path, "w") as f:
        f.write(DECOY_ROOM)
    return path, get_engine("scalar")(_decoy_jobs(path))


def test_the_engines_agree_on_a_room_with_a_decoy(decoy_room):
    path, scalar = decoy_room
    assert 0.1 < np.mean([r["ended_at"] == "decoy" for r in scalar]) < 0.9  # a real decoy
    batch = get_engine("batch")(_decoy_jobs(path))
    assert _decoy_disagreements(scalar, batch) == []


def test_the_agreement_check_catches_a_batch_sensor_blind_to_the_decoy(decoy_room, monkeypatch):
    path, scalar = decoy_room
    real = rooms.Room.batch_sensor

    def target_only(self):
        sensor = real(self)
        sensor.field = self.field.parts[0]  # the decoy's light left out
        return sensor

    monkeypatch.setattr(rooms.Room, "batch_sensor", target_only)
    batch = get_engine("batch")(_decoy_jobs(path))
    assert _decoy_disagreements(scalar, batch) != []


# -- the documentation's example runs -----------------------------------------------------------

def test_the_docs_example_room_and_code_run(tmp_path, monkeypatch):
    with open(DOCS, encoding="utf-8") as f:
        text = f.read()
    toml = re.search(r"```toml\n(?:# my-room.toml\n)?(name = \"kitchen\".*?)```", text, re.S).group(1)
    code = re.search(r"## From Python\n\n```python\n(.*?)```", text, re.S).group(1)
    (tmp_path / "my-room.toml").write_text(toml)
    monkeypatch.chdir(tmp_path)
    room = rooms.load("my-room.toml")
    assert room.name == "kitchen" and len(room.decoys) == 1 and room.random_starts
    exec(compile(code, "docs/rooms.md", "exec"), {})


# -- the commands ---------------------------------------------------------------------------

def test_sim_runs_a_room_and_says_where_each_run_ended(tmp_path, capsys):
    path = write(tmp_path, DECOY_ROOM)
    out = tmp_path / "out"
    assert main(["sim", "--room", path, "--seeds", "2", "--duration", "200", "--out",
                 str(out)]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[0].startswith("two-lamps: room: Gaussian lamp at (5, 5), 1 decoy")
    assert lines[1].split()[-4:] == ["decoy", "s", "ended", "at"]
    assert re.search(r"summary: reached \d+/10 \[[\d.]+-[\d.]+ %\]; crossed \d+/10; ended at a "
                     r"decoy \d+/10 \[", text)
    doc = json.loads((out / "summary.json").read_text())
    room = doc["scenarios"]["two-lamps"]["room"]
    assert len(room["lamp"]) == 2 and room["decoys"] == [[1.0, 7.0]]
    assert doc["scenarios"]["two-lamps"]["field"]["kind"] == "sum"
    for run in doc["runs"]:
        assert run["ended_at"] in ("target", "decoy", None)
        assert [run["start_x"], run["start_y"]] == run["start"]
        assert (out / run["trace"]).exists()
    assert doc["summary"]["two-lamps"]["ended_at_decoy"] == sum(
        r["ended_at"] == "decoy" for r in doc["runs"])


def test_compare_runs_rooms_beside_scenarios_with_wilson_intervals(tmp_path, capsys):
    path = write(tmp_path, DECOY_ROOM)
    assert main(["compare", "--room", path, "--scenario", "gaussian-orientation", "--seeds", "1",
                 "--duration", "100", "--bootstrap", "20", "--controller", "learner",
                 "--controller", "run-tumble", "--format", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["summary"]) == {"gaussian-orientation", "two-lamps"}
    s = doc["summary"]["two-lamps"]["run-tumble"]
    assert s["reach_ci"] == [round(v, 4) for v in wilson_interval(s["reached"], s["runs"])]
    assert "ended_at_decoy" in s and all("ended_at" in r for r in doc["runs"])
    assert main(["compare", "--room", path, "--seeds", "1", "--duration", "100", "--bootstrap",
                 "20", "--controller", "run-tumble"]) == 0
    table = capsys.readouterr().out
    assert "ended at decoy" in table and "reached [95% CI]" in table


def test_twin_serves_a_room_from_its_seeded_random_start(tmp_path):
    from minitaxis.cli import build_parser
    from minitaxis.cli import twin_cmd

    path = write(tmp_path, ROOM)
    args = build_parser().parse_args(["twin", "--room", path, "--seed", "4", "--start", "2",
                                      "--param", "sensor_noise=0.3"])
    scen, pose, _ = twin_cmd.build(args)
    assert scen.name == "two-lamps" and scen.sensor_noise == 0.3
    assert pose == rooms.load(path).start(1, 4)


def test_profile_writes_the_spread_and_count_that_recorded_noise_reads(tmp_path, capsys):
    from sim.profile import load_profile

    out = tmp_path / "p.csv"
    assert main(["profile", "--sensor", "tsl2591:emulated=200", "--distances", "0,1,2",
                 "--readings", "4", "--every", "0.001", "--out", str(out)]) == 0
    capsys.readouterr()
    lines = [l for l in out.read_text().splitlines() if not l.startswith("#")]
    assert lines[0] == "distance_m,reading,sd,n"
    curve = load_profile(str(out))
    assert curve.has_sd and curve.counts == (4, 4, 4) and all(s >= 0.0 for s in curve.sds)
    room = rooms.load(write(tmp_path, '[[lamp]]\nx = 0\ny = 0\nprofile = "p.csv"\n[sensor]\n'
                                      'noise = "recorded"\n[starts]\nposes = [[1, 0, 0]]\n'))
    assert room.sensor_model.recorded[0][2].sds == curve.sds


@pytest.mark.parametrize("text, expected", [
    (ROOM.replace("[[lamp]]\nx = 1.0", "[[lamp]]\nx = 1.0") + "".join(
        "[[lamp]]\nx = 1.0\ny = 1.0\namplitude = 1.0\ndecay = 1.0\n" for _ in range(64)),
     "lamp=[...66 tables]"),
    (ROOM.split("[starts]")[0] + "[starts]\nposes = [%s]\n" % ", ".join(["[1.0, 1.0, 0.0]"] * 1001),
     "poses=[...1001 poses] is invalid"),
    (ROOM.split("[starts]")[0] + "[starts]\nposes = [[1.0, 1.0, 0.0, %s]]\n"
     % ", ".join(["1.0"] * 50000), "pose 1 is [1.0, 1.0, 0.0, 1.0"),
    ('description = "%s"\n' % ("x" * 100000) + ROOM, "description='xxx"),
])
def test_a_huge_value_in_a_room_is_named_in_a_short_line(tmp_path, text, expected):
    # The loader quoted the whole value: a 50,000-number pose was a 500 KB message (the CLI
    # cut it; the API, the tuning suite and the tools did not).
    with pytest.raises(BadParameter) as e:
        rooms.load(write(tmp_path, text))
    assert expected in str(e.value) and len(str(e.value)) < 400, str(e.value)[:500]


def test_tune_out_never_replaces_its_own_room_file(tmp_path, capsys):
    # tune --room r.toml --out r.toml wrote the best settings over the room (rc 0): the next
    # run of the same command could not read its room.
    from minitaxis.cli import main

    room = tmp_path / "r.toml"
    room.write_text(open(rooms.shipped("random-starts"), encoding="utf-8").read())
    before = room.read_text()
    link = tmp_path / "link.toml"
    link.symlink_to(room)
    for out in (room, link):
        status = main(["tune", "--room", str(room), "--out", str(out), "--trials", "1",
                       "--seeds", "1", "--duration", "10", "--engine", "scalar",
                       "--storage", "sqlite:///%s" % (tmp_path / "t.db")])
        err = capsys.readouterr().err
        assert status == 2 and "is the --room file of this study" in err, err
        assert room.read_text() == before
