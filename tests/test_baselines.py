"""Baselines: each law where its behaviour is known in closed form or obvious.

Planar runs use the simulator's real world and ports (sim.world) and the
core's run_loop; the fields are small ones defined here (a linear ramp, a
heading-only cosine) or sim.fields' Gaussian.
"""

import math
import random
import struct

import pytest
from hypothesis import given, settings, strategies as st

from minitaxis import BadParameter, BadReading, Motion, run_loop
from minitaxis import controllers
from minitaxis.baselines.braitenberg import BRAKE_FLOOR, Braitenberg2b, PairReading, PairSensor
from minitaxis.baselines.extremum import ExtremumSeeking
from minitaxis.baselines.random_walk import RandomWalk
from minitaxis.baselines.run_tumble import RunAndTumble
from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S, WHEEL_BASE_M
from sim.fields import GaussianField
from sim.kinematics import wrap_angle
from sim.stereo import StereoSensor
from sim.world import SimClock, SimDrive, SimPose, SimSensor, World

rising = st.lists(st.floats(min_value=1e-3, max_value=10.0), min_size=1, max_size=200).map(
    lambda steps: [sum(steps[:i + 1]) for i in range(len(steps))])


class Ramp:
    """A field that grows along ``direction`` (rad): ``10 + slope * (p . u)``, or with
    ``log=True`` ``10 * exp(slope * (p . u))`` (a constant relative gradient)."""

    directional = False
    noisy = False

    def __init__(self, direction, slope=1.0, log=False):
        self.ux, self.uy, self.slope = math.cos(direction), math.sin(direction), slope
        self.log = log
        self.peak = (1e9 * self.ux, 1e9 * self.uy)

    def value(self, x, y, heading=0.0):
        u = x * self.ux + y * self.uy
        return 10.0 * math.exp(self.slope * u) if self.log else 10.0 + self.slope * u

    def sample(self, x, y, heading, xi):
        return self.value(x, y, heading)


class Sequence:
    """A sensor that returns the given readings in turn."""

    def __init__(self, values):
        self.values = iter(values)

    def read(self):
        return next(self.values)


def simulate(controller, field, start=(0.0, 0.0, 0.0), duration=200.0, interval=None,
             offset=0.14, seed=1, stereo=False, record=None):
    """Run ``controller`` in a real sim world; returns the world at the end."""
    world = World(*start)
    rng = random.Random(seed)
    if stereo:
        sensor = StereoSensor(world, field, rng=rng).port()
    else:
        sensor = SimSensor(world, field, offset=offset, rng=rng)
    pose = SimPose(world)
    recorder = None
    if record is not None:
        recorder = lambda t, reading, c, hazard: record.append((t,) + pose.pose())  # noqa: E731
    interval = getattr(controller, "interval", 0.5) if interval is None else interval
    run_loop(controller, sensor, SimDrive(world), SimClock(world), interval=interval,
             duration=duration, recorder=recorder)
    return world


# -- run-and-tumble ---------------------------------------------------------------------

@settings(max_examples=100, deadline=None)
@given(rising, st.integers(0, 2**32))
def test_run_tumble_never_tumbles_on_a_rising_reading(readings, seed):
    motion = Motion(rng=random.Random(seed).random)
    rt = RunAndTumble(motion)
    for i, x in enumerate(readings):
        rt.act(x)
        assert rt.phase == 1 and rt.action == 0
        assert rt.linear == motion.active_speed
        assert abs(rt.angular) <= motion.heading_noise
        assert rt.state == (2 if i == 0 else 3)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(min_value=-1e6, max_value=1e6), min_size=2, max_size=200))
def test_run_tumble_runs_exactly_when_the_reading_rose(readings):
    rt = RunAndTumble(Motion(rng=random.Random(3).random))
    prev = None
    for x in readings:
        f = rt.phase
        rt.act(x)
        if prev is not None:
            r = 1 if x > prev else 0
            assert rt.phase == r and rt.state == 2 * f + r
            assert rt.action == (1 if r != f else 0)
            if r == 0:
                assert rt.linear == 0.0 and 1.5 <= abs(rt.angular) <= 1.9  # the tumble
        prev = x
        assert rt.reward == 0.0


def test_run_tumble_uses_the_learners_motion_stream():
    a = RunAndTumble(Motion(rng=random.Random(5).random))
    ref = Motion(rng=random.Random(5).random)
    for x in (1.0, 2.0, 1.0, 0.5, 3.0, 4.0):
        a.act(x)
        ref.command(a.phase)
        assert (a.linear, a.angular) == (ref.linear, ref.angular)
    with pytest.raises(BadReading):
        a.act(float("nan"))
    a.reset()
    assert a.phase == 1 and a._prev is None


def test_run_tumble_climbs_a_gaussian_without_orientation():
    field = GaussianField(orientation=False)
    near = 0
    for seed in range(6):
        rt = RunAndTumble(Motion(rng=random.Random(seed).random))
        w = simulate(rt, field, start=(0.0, 0.0, 0.0), duration=400.0, offset=0.0, seed=seed)
        near += math.hypot(w.x - 3.5, w.y - 3.5) < 1.5
    assert near >= 4  # started 4.95 m away


# -- random walk ------------------------------------------------------------------------

@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(min_value=-100, max_value=100), min_size=1, max_size=100),
       st.integers(0, 2**32))
def test_random_walk_is_blind(readings, seed):
    a = RandomWalk(rng=random.Random(seed).random, motion=Motion(rng=random.Random(1).random))
    b = RandomWalk(rng=random.Random(seed).random, motion=Motion(rng=random.Random(1).random))
    for x in readings:
        a.act(x)
        b.act(-x * 3.0 + 1.0)  # different readings, same phases and commands
        assert (a.phase, a.action, a.linear, a.angular) == (b.phase, b.action, b.linear, b.angular)


def test_random_walk_switch_probabilities():
    never = RandomWalk(rng=random.Random(1).random, p_stop=0.0, p_go=0.0)
    always = RandomWalk(rng=random.Random(1).random, p_stop=1.0, p_go=1.0)
    for k in range(50):
        never.act(1.0)
        always.act(1.0)
        assert never.phase == 1 and always.phase == k % 2
    mixed = RandomWalk(rng=random.Random(2).random, p_stop=0.2, p_go=0.6)
    active = 0
    n = 20000
    for _ in range(n):
        mixed.act(0.0)
        active += mixed.phase
    assert abs(active / n - 0.6 / 0.8) < 0.02  # the chain's stationary share of runs


def test_random_walk_rejects_bad_settings():
    with pytest.raises(BadParameter, match="p_stop=1.5"):
        RandomWalk(p_stop=1.5)
    with pytest.raises(BadParameter, match="unknown random-walk setting 'speed'"):
        RandomWalk(speed=1.0)


# -- extremum seeking -------------------------------------------------------------------

def heading_only(es, reading_of, heading=0.0, steps=2000):
    """Turn in place (no position): ``heading`` integrates ``angular`` exactly."""
    headings = []
    for _ in range(steps):
        es.act(reading_of(heading))
        heading += es.angular * es.interval
        headings.append(heading)
    return headings


def test_extremum_seeking_dither_alone_swings_the_heading_by_a_sin_wt():
    es = ExtremumSeeking(gain=0.0, amplitude=0.5, frequency=2.0, interval=0.1)
    hs = heading_only(es, lambda h: 5.0, heading=0.3, steps=300)
    for k, h in enumerate(hs, start=1):  # the heading after k held intervals
        assert h == pytest.approx(0.3 + 0.5 * math.sin(2.0 * 0.1 * k), abs=1e-9)
    assert es.linear == es.speed and es.phase == 1 and es.action == 0


@pytest.mark.parametrize("start", [-2.5, -1.0, 0.7, 2.0])
def test_extremum_seeking_mean_heading_turns_up_the_gradient(start):
    # The reading depends on the heading alone, peaked at 1.0 rad: the Gaussian's
    # orientation factor without the distance. The mean heading must settle there.
    target = 1.0
    es = ExtremumSeeking()
    period = int(round(2 * math.pi / es.frequency / es.interval))
    hs = heading_only(es, lambda h: 20.0 * (1.5 + math.cos(h - target)), heading=start,
                      steps=3000)
    last = hs[-period:]
    mean = math.atan2(sum(math.sin(h) for h in last), sum(math.cos(h) for h in last))
    assert abs(wrap_angle(mean - target)) < 0.2


@pytest.mark.parametrize("direction", [0.0, 2.0, -2.5])
def test_extremum_seeking_follows_a_ramp_with_a_front_sensor(direction):
    es = ExtremumSeeking()
    path = []
    w = simulate(es, Ramp(direction, 1.0, log=True), start=(0.0, 0.0, direction + 2.0),
                 duration=120.0,
                 offset=0.14, record=path)
    progress = w.x * math.cos(direction) + w.y * math.sin(direction)
    assert progress > 0.5 * es.speed * 120.0  # most of the way along the gradient
    late = path[len(path) // 2:]
    dx, dy = late[-1][1] - late[0][1], late[-1][2] - late[0][2]
    assert abs(wrap_angle(math.atan2(dy, dx) - direction)) < 0.3


def test_extremum_seeking_clips_and_validates():
    es = ExtremumSeeking(gain=1e5)
    for x in (1.0, 100.0, 0.01, 50.0, 1e-3):
        es.act(x)
        assert abs(es.angular) <= MAX_ANGULAR_RAD_S
    with pytest.raises(BadParameter, match="speed=0.5"):
        ExtremumSeeking(speed=0.5)
    with pytest.raises(BadParameter, match="relative=0.5"):
        ExtremumSeeking(relative=0.5)
    with pytest.raises(BadReading):
        es.act(float("inf"))


def test_extremum_seeking_relative_law_ignores_the_reading_scale():
    a, b = ExtremumSeeking(), ExtremumSeeking()
    for k in range(200):
        x = 3.0 + math.sin(0.37 * k) + 0.01 * k
        a.act(x)
        b.act(1000.0 * x)
        assert a.angular == pytest.approx(b.angular, rel=1e-9, abs=1e-12)
    paper = ExtremumSeeking(relative=0)
    c = ExtremumSeeking(relative=0)
    for k in range(50):
        paper.act(1.0 + 0.1 * math.sin(k))
        c.act(2.0 + 0.1 * math.sin(k))  # an offset washes out: same command
        assert paper.angular == pytest.approx(c.angular, abs=1e-9)


# -- Braitenberg 2b -----------------------------------------------------------------------

@settings(max_examples=100, deadline=None)
@given(st.floats(min_value=0.0, max_value=1e4), st.floats(min_value=0.0, max_value=1e4))
def test_braitenberg_turns_towards_the_brighter_side(left, right):
    b = Braitenberg2b()
    b.act(PairReading(left, right))
    assert b.linear == b.speed
    if left + right > 0:
        want = 2 * b.speed * b.gain * (left - right) / (left + right) / WHEEL_BASE_M
        assert b.angular == pytest.approx(max(-MAX_ANGULAR_RAD_S, min(MAX_ANGULAR_RAD_S, want)))
    if left > right:
        assert b.angular > 0
    elif left < right:
        assert b.angular < 0
    else:
        assert b.angular == 0


def test_braitenberg_gain_one_is_crossed_proportional_wiring():
    b = Braitenberg2b(gain=1.0, speed=0.1)
    b.act(PairReading(3.0, 1.0))
    v, w = b.linear, b.angular
    wheel_left = v - w * WHEEL_BASE_M / 2
    wheel_right = v + w * WHEEL_BASE_M / 2
    assert wheel_left == pytest.approx(2 * 0.1 * 1.0 / 4.0)  # the right sensor's share
    assert wheel_right == pytest.approx(2 * 0.1 * 3.0 / 4.0)  # the left sensor's share


def test_braitenberg_needs_a_pair_reading():
    b = Braitenberg2b()
    with pytest.raises(BadReading, match="two-sensor"):
        b.act(1.0)
    with pytest.raises(BadReading):
        b.act(PairReading(1.0, 2.0).__class__.__new__(PairReading, 1.0, float("nan")))
    r = PairReading(2.0, 4.0)
    assert float(r) == 3.0 and (r.left, r.right) == (2.0, 4.0) and "%r" % r == "3.0"
    with pytest.raises(BadParameter, match="read_pair"):
        PairSensor(object())
    with pytest.raises(BadParameter, match="speed"):
        Braitenberg2b(speed=MAX_LINEAR_M_S + 0.1)


# -- Braitenberg's brake (vehicle 3's inhibitory speed) ------------------------------------

def _driven(b, pairs):
    out = []
    for pair in pairs:
        b.act(PairReading(*pair))
        out.append((b.linear, b.angular))
    return out


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(min_value=0.0, max_value=1e4),
                          st.floats(min_value=0.0, max_value=1e4)), min_size=1, max_size=8))
def test_braitenberg_brake_zero_is_2b_bit_for_bit(pairs):
    plain, braked = Braitenberg2b(speed=0.2, gain=3.0), Braitenberg2b(speed=0.2, gain=3.0,
                                                                       brake=0.0)
    assert Braitenberg2b().brake == 0.0
    got, want = _driven(braked, pairs), _driven(plain, pairs)
    assert [(struct.pack("<dd", *c)) for c in got] == [(struct.pack("<dd", *c)) for c in want]


def test_braitenberg_brake_slows_with_more_light_and_keeps_the_floor():
    b = Braitenberg2b(speed=0.25, gain=2.0, brake=0.5)
    b.act(PairReading(0.0, 0.0))  # no light yet: no reference, full speed
    assert b.linear == 0.25 and b._ref is None
    speeds = [v for v, _ in _driven(b, [(2.0, 2.0), (1.0, 1.0), (3.0, 3.0), (6.0, 6.0),
                                        (20.0, 20.0), (1e6, 1e6)])]
    assert speeds[:2] == [0.25, 0.25]  # at or below the first light: full speed
    assert speeds[2] == pytest.approx(0.25 / (1.0 + 0.5 * 0.5))  # m/m0 = 1.5
    assert speeds[2] > speeds[3] > speeds[4] > speeds[5]
    assert speeds[5] == BRAKE_FLOOR * 0.25  # never stops dead
    # the brake scales both wheels: the turning radius is 2b's until w clips
    free, braked = Braitenberg2b(speed=0.25, gain=0.5), Braitenberg2b(speed=0.25, gain=0.5,
                                                                       brake=1.0)
    for c in (free, braked):
        c.act(PairReading(1.0, 1.0))
        c.act(PairReading(2.2, 1.8))
    assert braked.linear == pytest.approx(0.125)
    assert braked.linear / braked.angular == pytest.approx(free.linear / free.angular)
    # the reference is the run's: reset forgets it, a checkpoint keeps it
    again = Braitenberg2b.from_dict(braked.to_dict())
    assert again._ref == 1.0 and _driven(again, [(3.0, 2.0)]) == _driven(braked, [(3.0, 2.0)])
    braked.reset()
    braked.act(PairReading(4.0, 4.0))
    assert braked._ref == 4.0 and braked.linear == 0.25


def test_braitenberg_bad_brake_is_refused_in_one_line():
    for bad in (-0.1, float("nan"), float("inf"), "1", True, None):
        with pytest.raises(BadParameter, match="brake") as caught:
            Braitenberg2b(brake=bad)
        assert "\n" not in str(caught.value)
    state = Braitenberg2b(brake=1.0).to_dict()
    for ref in (0.0, -1.0, float("nan"), "x"):
        state["state"]["reference"] = ref
        with pytest.raises(BadParameter, match="reference") as caught:
            Braitenberg2b.from_dict(state)
        assert "\n" not in str(caught.value)
    del state["state"]["reference"]
    with pytest.raises(BadParameter, match="reference"):
        Braitenberg2b.from_dict(state)


def test_stereo_sensor_geometry():
    world = World(1.0, 2.0, 0.5)
    field = Ramp(0.5 + math.pi / 2)  # grows to the robot's left
    s = StereoSensor(world, field, offset=0.2, angle=math.pi / 2)
    left, right = s.read_pair()
    assert left == pytest.approx(field.value(1.0, 2.0) + 0.2)
    assert right == pytest.approx(field.value(1.0, 2.0) - 0.2)
    reading = s.port().read()
    assert reading.left > reading.right and float(reading) == pytest.approx(field.value(1.0, 2.0))
    with pytest.raises(BadParameter, match="offset"):
        StereoSensor(world, field, offset=0.0)


@pytest.mark.parametrize("orientation", [True, False])
def test_braitenberg_reaches_the_gaussian_peak(orientation):
    field = GaussianField(orientation=orientation)
    for start in [(0.0, 0.0, 0.0), (0.0, 0.0, math.pi), (7.0, 7.0, 0.0)]:
        track = []
        simulate(Braitenberg2b(), field, start=start, duration=200.0, stereo=True, record=track)
        closest = min(math.hypot(x - 3.5, y - 3.5) for _, x, y, _ in track)
        assert closest < 0.5


# -- registry ---------------------------------------------------------------------------

BASELINES = [c for c in controllers.CONTROLLERS if not c.plain]  # the registry's non-learners


def test_the_registry_builds_every_baseline_by_name():
    for entry in BASELINES:
        c = entry.build(rng=random.Random(1).random, motion=Motion())
        assert c.name == entry.name
        for attr in ("linear", "angular", "phase", "state", "action", "reward"):
            assert hasattr(c, attr)
        c.reset()
        assert set(entry.setting_names) <= set(c.settings())
        assert [s.default for s in entry.settings] == [c.settings()[n]
                                                       for n in entry.setting_names]
    with pytest.raises(BadParameter, match="unknown controller 'x'"):
        controllers.get("x")
    with pytest.raises(BadParameter, match="no settings"):
        controllers.get("run-tumble").build(settings={"speed": 1})


def _fed(c, n=40, seed=3):
    rnd = random.Random(seed)
    for _ in range(n):
        x = 10.0 + rnd.random()
        c.act(PairReading(x, x + rnd.random() - 0.5) if c.name == "braitenberg" else x)


def _copy(rng):
    twin = random.Random()
    twin.setstate(rng.getstate())
    return twin


@pytest.mark.parametrize("entry", BASELINES, ids=lambda e: e.name)
def test_a_restored_baseline_continues_exactly(entry):
    """The checkpoint state round-trips through JSON, and given its random sources where
    they stood, the restored controller goes on as the original does."""
    import json

    src, mot = random.Random(5), random.Random(6)
    a = entry.build(rng=src.random, motion=Motion(mot.random))
    _fed(a)
    d = json.loads(json.dumps(entry.state(a)))
    b = entry.restore(d, rng=_copy(src).random, motion=Motion(_copy(mot).random))
    assert entry.state(b) == d
    for k in range(30):
        x = 11.0 + 0.1 * (k % 7)
        reading = PairReading(x, x + 0.2) if entry.sensors == 2 else x
        a.act(reading)
        b.act(reading)
        assert (b.phase, b.state, b.action, b.linear, b.angular) == \
            (a.phase, a.state, a.action, a.linear, a.angular), (entry.name, k)


@pytest.mark.parametrize("entry", BASELINES, ids=lambda e: e.name)
def test_a_damaged_baseline_state_is_one_line(entry):
    c = entry.build(rng=random.Random(1).random, motion=Motion())
    _fed(c, 5)
    good = entry.state(c)
    for damage in ({"format": 2}, {"controller": "learner"}, {"settings": 5},
                   {"settings": {"moon": 1}}, {"state": {}}, {"extra": 1},
                   {"state": dict(good["state"], previous_reading=float("nan"))},
                   {"state": dict(good["state"], state=7)}):
        d = dict(good, **damage)
        with pytest.raises(BadParameter) as e:
            entry.restore(d)
        assert "\n" not in str(e.value) and entry.name in str(e.value), str(e.value)
    with pytest.raises(BadParameter, match="expected a dict"):
        entry.restore([1, 2])


def test_a_braitenberg_checkpoint_of_0_1_0_resumes_as_plain_2b():
    """0.1.0 had no brake and kept no reference: its checkpoint resumes; one with a brake
    but no reference is not one of 0.1.0's, and is refused in one line."""
    old = {"format": 1, "controller": "braitenberg",
           "settings": {"speed": 0.2, "gain": 3.0, "interval": 0.5},
           "state": {"previous_reading": 4.5, "state": 3}}
    c = Braitenberg2b.from_dict(old)
    assert (c.brake, c._prev, c.state, c._ref) == (0.0, 4.5, 3, 4.5)
    assert Braitenberg2b.from_dict(c.to_dict()).to_dict() == c.to_dict()
    braking = dict(old, settings=dict(old["settings"], brake=1.0))
    with pytest.raises(BadParameter, match="reference"):
        Braitenberg2b.from_dict(braking)
    # the new layout: a positive reading seen means the reference is held
    lost = dict(braking, state=dict(old["state"], reference=None))
    with pytest.raises(BadParameter, match="reference=null with previous_reading=4.5"):
        Braitenberg2b.from_dict(lost)
    assert Braitenberg2b.from_dict(dict(lost, state=dict(lost["state"], reference=2.0)))._ref \
        == 2.0
