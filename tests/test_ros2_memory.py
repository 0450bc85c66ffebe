"""Adapter logic on the in-memory transport (no middleware), beside the real-DDS tests.

The memory transport (``hal.ros2.memory``) keeps what the adapters rely on of
ROS 2 (domains, topics, one type per topic, QoS matching, callbacks on the
transport's own thread), so the Create 3 drive, the light sensor and the twin
run here unchanged and fast. What travels on a real wire is tested against
Cyclone DDS and real rclpy in test_ros2_twin.py and test_ros2_rclpy.py.
"""

import pytest

import ros2_helpers
from support import wait_until

ros2_helpers.require("sim.world")

from minitaxis import robot  # noqa: E402
from minitaxis.errors import DriveError, StaleReading  # noqa: E402
from hal.optional_packages import PackageMissing  # noqa: E402
from hal.ros2 import contract, create3, light, messages, transport  # noqa: E402
from hal.ros2.memory import MemoryTransport  # noqa: E402


@pytest.fixture
def bus():
    opened = []

    def make(domain=7, without=()):
        tr = MemoryTransport(domain, without=without)
        opened.append(tr)
        return tr

    yield make
    for tr in opened:
        tr.close()


@pytest.fixture
def twin(bus):
    with ros2_helpers.serving_twin(bus()) as served:
        yield served


def test_the_factory_opens_it_by_name():
    tr = transport.open_transport("memory", 5)
    try:
        assert (tr.name, tr.domain_id, tr.chosen_because) == ("memory", 5, None)
    finally:
        tr.close()


def test_delivery_keeps_domain_topic_type_and_qos(bus):
    a, b, other = bus(1), bus(1), bus(2)
    got, elsewhere, reliable = [], [], []
    b.subscribe("/light", messages.ILLUMINANCE, contract.SENSOR, got.append)
    b.subscribe("/cmd", messages.TWIST, contract.RELIABLE, reliable.append)
    other.subscribe("/light", messages.ILLUMINANCE, contract.SENSOR, elsewhere.append)
    pub = a.publisher("/light", messages.ILLUMINANCE, contract.SENSOR)
    for lux in (1.0, 2.0, 3.0):
        pub.publish(messages.Light(None, lux, 0.0))
    a.publisher("/cmd", messages.TWIST, contract.SENSOR).publish(messages.Velocity(1.0, 0.0))
    b.settle()
    assert [v.lux for v in got] == [1.0, 2.0, 3.0]
    assert elsewhere == [] and reliable == []  # other domain; best effort -> reliable: no match
    with pytest.raises(TypeError):
        pub.publish(messages.Velocity(0.0, 0.0))
    with pytest.raises(ValueError, match="another type"):
        a.publisher("/light", messages.TWIST, contract.RELIABLE)


def test_the_drive_against_the_twin_clips_bumps_and_stops(bus, twin):
    drive = create3.Create3Drive(bus(), "/robot_1", odom_timeout_s=2.0)
    try:
        assert drive.pose() == pytest.approx((0.6, 3.0, 3.14159265), abs=1e-6)
        assert drive.hazards_missing is None
        drive.command(9.0, 0.0)  # clipped to the robot's limit, towards the wall at x = 0
        assert wait_until(lambda: drive.odometry()[0].linear == robot.MAX_LINEAR_M_S)
        assert wait_until(lambda: drive.hazard() == "bump")
        drive.stop()
        assert wait_until(lambda: drive.hazard() is None)
        assert twin.state()["bumps"] == 1 and drive.pose()[0] > robot.BODY_RADIUS_M
    finally:
        drive.close()
    assert twin.state()["v"] == 0.0


def test_without_hazards_the_drive_goes_on_and_says_which_package(bus, twin):
    tr = bus(without=(messages.HAZARDS,))
    drive = create3.Create3Drive(tr, "/robot_1", odom_timeout_s=2.0)
    try:
        assert "irobot_create_msgs" in drive.hazards_missing
        assert drive.hazards_missing.startswith("hazards: /robot_1/hazard_detection is not read")
        assert "hazards not read" in drive.describe()
        drive.command(9.0, 0.0)
        assert wait_until(lambda: twin.state()["bumps"] == 1)
        assert drive.hazard() is None  # nothing to read: the robot's reflexes act alone
    finally:
        drive.close()
    with pytest.raises(PackageMissing, match="--hazards required, but .*irobot_create_msgs"):
        create3.Create3Drive(tr, "/robot_1", hazards="required")


def test_a_twin_without_hazards_still_serves_the_rest(bus):
    from sim.scenarios import scenario
    from hal.ros2.twin import Twin

    served = Twin(bus(without=(messages.HAZARDS,)), scenario("angled-lamp"), (1.0, 3.0, 0.0))
    assert served.hazards_missing.startswith("hazards: /hazard_detection is not published")
    with pytest.raises(PackageMissing):
        Twin(bus(without=(messages.HAZARDS,)), scenario("angled-lamp"), (1.0, 3.0, 0.0),
             hazards="required")


def test_a_lost_robot_is_a_drive_error_naming_what_to_check(bus, twin):
    with pytest.raises(DriveError, match=r"no odometry on /robot_2/odom .*namespace"):
        create3.Create3Drive(bus(), "/robot_2", odom_timeout_s=0.2)


def test_light_is_fresh_on_every_read_and_stale_when_it_stops(bus):
    pub_side, sub_side = bus(), bus()
    sensor = light.RosLight(sub_side, "/light", max_age_s=0.2, first_timeout_s=0.5)
    publisher = light.LightPublisher(pub_side, "/light")
    publisher.publish(42.0)
    assert sensor.read() == 42.0
    with pytest.raises(StaleReading, match="no newer one came"):
        sensor.read()  # the same message twice is never handed out
    sensor.close()
