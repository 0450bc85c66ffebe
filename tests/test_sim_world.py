"""The simulated world and its port adapters: walls (bumps), watchdog, sensor model, run_loop."""

import math
import random

import pytest
from hypothesis import given, settings, strategies as st

from minitaxis import LearnerController, run_loop
from minitaxis.errors import BadParameter
from minitaxis.robot import BODY_RADIUS_M, SENSOR_OFFSET_M, WATCHDOG_S
from sim.fields import GaussianField, LampField
from sim.world import (Normals, SimClock, SimDrive, SimHazards, SimPose, SimSensor, World,
                       ports)

ARENA = (0.0, 0.0, 6.0, 6.0)
EDGE = 6.0 - BODY_RADIUS_M


def test_driving_into_a_wall_stops_at_contact_and_bumps_once():
    world = World(5.0, 3.0, 0.0, arena=ARENA)
    drive, hazards = SimDrive(world), SimHazards(world)
    drive.command(0.3, 0.0)
    world.advance(10.0)
    assert (world.x, world.y, world.t) == (pytest.approx(EDGE), 3.0, 10.0)
    assert (world.v, world.w) == (0.0, 0.0)  # the wheels stopped
    assert world.bumps == 1
    assert hazards.hazard() == "bump"
    assert hazards.hazard() is None  # reported once


def test_contact_time_is_exact():
    class Log:
        def __init__(self):
            self.pieces = []

        def add_motion(self, *args):
            self.pieces.append(args)

    log = Log()
    world = World(5.0, 3.0, 0.0, arena=ARENA, observer=log)
    SimDrive(world).command(0.2, 0.0)
    world.advance(10.0)
    (t0, *_, dt, x1, _), still = log.pieces
    assert dt == pytest.approx((EDGE - 5.0) / 0.2, abs=1e-9)
    assert still[4:7] == (0.0, 0.0, pytest.approx(10.0 - dt))  # v, w, then rest of the interval


def test_at_the_wall_turning_in_place_and_moving_along_or_away_are_free():
    world = World(EDGE, 3.0, 0.0, arena=ARENA)
    drive = SimDrive(world)
    drive.command(0.0, 1.9)
    world.advance(1.0)
    assert world.bumps == 0 and world.heading == pytest.approx(1.9)
    world.heading = math.pi / 2
    drive.command(0.3, 0.0)
    world.advance(2.0)
    assert world.bumps == 0 and world.y == pytest.approx(3.3)
    world.heading = math.pi
    drive.command(0.3, 0.0)
    world.advance(3.0)
    assert world.bumps == 0 and world.x == pytest.approx(EDGE - 0.3)


def test_curving_into_a_corner():
    world = World(5.5, 5.5, 0.3, arena=ARENA)
    SimDrive(world).command(0.3, 0.5)
    world.advance(5.0)
    assert world.bumps == 1
    assert world.x == pytest.approx(EDGE, abs=1e-9) or world.y == pytest.approx(EDGE, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10 ** 6))
def test_the_robot_never_leaves_the_arena(seed):
    rng = random.Random(seed)
    world = World(rng.uniform(0.15, 5.85), rng.uniform(0.15, 5.85), rng.uniform(-3, 3),
                  arena=ARENA)
    drive = SimDrive(world)
    for _ in range(200):
        drive.command(rng.uniform(-0.4, 0.4), rng.uniform(-2.5, 2.5))
        world.advance(world.t + rng.uniform(0.05, 4.0))
        assert BODY_RADIUS_M - 1e-9 <= world.x <= EDGE + 1e-9
        assert BODY_RADIUS_M - 1e-9 <= world.y <= EDGE + 1e-9


def test_start_outside_the_arena_is_refused():
    with pytest.raises(BadParameter, match="outside the arena"):
        World(0.05, 3.0, 0.0, arena=ARENA)


def test_watchdog_stops_a_command_that_is_not_renewed():
    world = World(watchdog=WATCHDOG_S)
    SimDrive(world).command(0.2, 0.0)
    world.advance(2.0)
    assert world.x == pytest.approx(0.2 * WATCHDOG_S)
    assert (world.v, world.w) == (0.0, 0.0)
    free = World()
    SimDrive(free).command(0.2, 0.0)
    free.advance(2.0)
    assert free.x == pytest.approx(0.4)  # off by default


def test_sensor_reads_ahead_of_the_centre_and_quantises():
    world = World(2.0, 3.5, 0.0)
    field = GaussianField(noise=0.0, orientation=False)
    ahead = SimSensor(world, field, offset=SENSOR_OFFSET_M)
    assert ahead.point() == (2.0 + SENSOR_OFFSET_M, 3.5, 0.0)
    assert ahead.read() == field.value(2.0 + SENSOR_OFFSET_M, 3.5)
    counts = SimSensor(world, field, quantum=1.0)
    assert counts.read() == round(field.value(2.0, 3.5))
    with pytest.raises(BadParameter, match="quantum"):
        SimSensor(world, field, quantum=-1.0)


def test_sensor_noise_comes_from_the_world_stream_in_order():
    world = World(1.0, 1.0, 0.0)
    field = GaussianField()  # noisy: one xi per reading, then the sensor's own
    sensor = SimSensor(world, field, noise=0.5, rng=random.Random(7))
    normals = Normals(random.Random(7)).block()
    first = sensor.read()
    assert first == pytest.approx(field.sample(1.0, 1.0, 0.0, normals[0]) + 0.5 * normals[1])
    second = sensor.read()
    assert second == pytest.approx(field.sample(1.0, 1.0, 0.0, normals[2]) + 0.5 * normals[3])


def test_normals_are_standard():
    draws = []
    normals = Normals(random.Random(3))
    for _ in range(40):
        draws += normals.block()
    mean = sum(draws) / len(draws)
    var = sum((d - mean) ** 2 for d in draws) / len(draws)
    assert abs(mean) < 0.05 and abs(var - 1.0) < 0.05


def test_the_core_loop_runs_in_the_world_and_stops_the_drive():
    world = World(0.0, 0.0, 0.0)
    sim = ports(world, GaussianField(), rng=random.Random(1))
    clock, drive, sensor, pose, hazards = sim.clock, sim.drive, sim.sensor, sim.pose, sim.hazards
    assert hazards is None and isinstance(clock, SimClock) and isinstance(pose, SimPose)
    steps = run_loop(LearnerController(), sensor, drive, clock, 0.5, duration=10.0)
    assert steps == 20 and world.t == 10.0
    assert (world.v, world.w) == (0.0, 0.0) and drive.stops >= 1


def test_bumps_pause_the_learner_in_the_loop():
    world = World(5.5, 3.0, 0.0, arena=ARENA)
    sim = ports(world, LampField(), SENSOR_OFFSET_M, rng=random.Random(1))
    clock, drive, sensor, hazards = sim.clock, sim.drive, sim.sensor, sim.hazards

    class Forward:
        linear, angular, phase, state, action, reward = 0.3, 0.0, 1, 3, 0, 0.0

        def act(self, reading):
            pass

    rows = []
    run_loop(Forward(), sensor, drive, clock, 2.0, duration=10.0, hazards=hazards,
             recorder=lambda t, r, c, h: rows.append((t, r, h)))
    assert world.bumps >= 2
    unreported = 1 if world.bumped else 0  # a bump in the last interval has no decision after it
    assert [h for _, _, h in rows].count("bump") == world.bumps - unreported
    assert all(r is None for _, r, h in rows if h == "bump")
