"""The digital twin's physics, on a clock the test sets: watchdog, clipping, walls, reflex.

The twin (``hal.ros2.twin.Twin``) is given the in-memory transport (its logic
needs no middleware; over real DDS it is tested in test_ros2_twin.py and
test_ros2_cross_vendor.py) and a hand-driven clock, and commands are handed to
``receive`` exactly as its cmd_vel subscription does; so every number below is
exact, not timed.
"""

import io
import math

import pytest

import ros2_helpers as helpers  # noqa: E402

helpers.require("sim.world")
from minitaxis import robot  # noqa: E402
from hal.ros2 import messages, transport  # noqa: E402
from hal.ros2.twin import REFLEX_S, REFLEX_SPEED_M_S, Twin  # noqa: E402
from sim.scenarios import scenario  # noqa: E402


class Clock:
    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


@pytest.fixture
def make():
    opened = []

    def make(pose=(1.0, 3.0, 0.0), name="angled-lamp"):
        tr = transport.open_transport("memory", helpers.domain_id())
        opened.append(tr)
        clock = Clock()
        record = io.StringIO()
        twin = Twin(tr, scenario(name), pose, record=record, clock=clock)
        twin.start()
        return twin, clock, record

    yield make
    for tr in opened:
        tr.close()


def events(record, kind):
    lines = record.getvalue().splitlines()[1:]
    return [line.split(",") for line in lines if line.split(",")[1] == kind]


def test_the_watchdog_stops_the_robot_half_a_second_after_the_last_command(make):
    twin, clock, record = make()
    twin.receive(messages.Velocity(0.2, 0.0))
    clock.t += 0.3
    assert twin.state()["x"] == pytest.approx(1.06)
    clock.t += 0.7
    state = twin.state()
    assert state["x"] == pytest.approx(1.0 + 0.2 * robot.WATCHDOG_S)  # moved 0.5 s, no more
    assert (state["v"], state["w"], state["watchdog_stops"]) == (0.0, 0.0, 1)
    (row,) = events(record, "watchdog")
    assert float(row[0]) == pytest.approx(100.0 + robot.WATCHDOG_S)


def test_commands_within_the_watchdog_keep_it_moving(make):
    twin, clock, _ = make()
    for _ in range(10):  # 10 Hz for 1 s
        twin.receive(messages.Velocity(0.1, 0.0))
        clock.t += 0.1
    state = twin.state()
    assert state["watchdog_stops"] == 0 and state["v"] == 0.1
    assert state["x"] == pytest.approx(1.1)


def test_commands_are_clipped_to_the_robot_limits(make):
    twin, clock, record = make()
    twin.receive(messages.Velocity(1.0, -5.0))
    state = twin.state()
    assert (state["v"], state["w"]) == (robot.MAX_LINEAR_M_S, -robot.MAX_ANGULAR_RAD_S)
    (row,) = events(record, "cmd")
    assert (float(row[2]), float(row[3])) == (1.0, -5.0)  # the record keeps what was sent


def test_a_non_finite_command_is_ignored(make):
    twin, clock, _ = make()
    twin.receive(messages.Velocity(0.1, 0.0))
    twin.receive(messages.Velocity(math.nan, 0.0))
    state = twin.state()
    assert state["ignored"] == 1 and state["v"] == 0.1


def test_a_wall_bumps_and_the_reflex_backs_off_ignoring_commands(make):
    twin, clock, record = make(pose=(0.5, 3.0, 180.0))  # facing the wall x = 0, 0.35 m away
    for _ in range(14):  # contact after 1.17 s
        twin.receive(messages.Velocity(0.3, 0.0))
        clock.t += 0.1
    state = twin.state()
    assert state["bumps"] == 1 and state["hazard"] == "bump"
    assert twin.hazard_types() == (messages.BUMP,)
    bump_t = float(events(record, "bump")[0][0])
    # contact at 0.35 / 0.3 s; detected at the next command; reflex backs off from there
    assert 100.0 + 0.35 / 0.3 <= bump_t <= 100.0 + 0.35 / 0.3 + 0.1
    assert state["ignored"] >= 1  # commands during the reflex do nothing
    clock.t = bump_t + REFLEX_S + 0.01
    state = twin.state()
    assert state["hazard"] is None and (state["v"], state["w"]) == (0.0, 0.0)
    assert state["x"] == pytest.approx(robot.BODY_RADIUS_M + REFLEX_SPEED_M_S * REFLEX_S)
    assert events(record, "clear")
    twin.receive(messages.Velocity(0.1, 0.0))  # commands are obeyed again
    assert twin.state()["v"] == 0.1


def test_open_plane_scenarios_have_no_walls(make):
    twin, clock, _ = make(pose=(0.0, 0.0, 180.0), name="gaussian-orientation")
    for _ in range(10):
        twin.receive(messages.Velocity(0.3, 0.0))
        clock.t += 0.1
    state = twin.state()
    assert state["bumps"] == 0 and state["x"] == pytest.approx(-0.3)


def test_the_command_line_twin_ends_on_sigterm_with_143_and_a_summary(tmp_path, loopback):
    import json

    helpers.require("cyclonedds")
    twin = helpers.TwinProcess(tmp_path, helpers.domain_id(), "--scenario", "light-profile",
                               "--start", "3")
    assert twin.stop() == 143
    summary = json.loads(twin.stdout)
    assert summary["scenario"] == "light-profile" and summary["start"] == [7.0, 0.0, 0.0]
    assert twin.events("end")
