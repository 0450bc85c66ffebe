"""Data from the robot is checked at the port: a bad value is a drive fault, never a log row.

Hostile messages (hypothesis: NaN, infinities, huge and wrong-typed fields) are
published by another publisher on the robot's topics, here on the in-memory
transport (the drive's logic is the same on every transport; the DDS wire is
tested elsewhere). Whatever arrives, the drive either carries a pose a log can
hold or raises DriveError in one line naming the field; and a whole ``run``
fed NaN odometry mid-run ends with exit status 1, one line, and a log every
row of which reads back.
"""

import math
import threading

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import ros2_helpers as helpers

helpers.require("sim.world")

from hal.ros2 import contract, create3, messages  # noqa: E402
from hal.ros2.memory import MemoryTransport  # noqa: E402
from minitaxis.errors import DriveError  # noqa: E402
from minitaxis.trace import read_rows  # noqa: E402
from test_fuzz_cli import memory_transport, run_main  # noqa: E402,F401

_ANY = st.one_of(st.floats(), st.floats(-1e7, 1e7), st.integers(-10 ** 20, 10 ** 20),
                 st.none(), st.text(max_size=3), st.booleans())
_ODOM = st.builds(messages.Odom, _ANY, _ANY, _ANY, _ANY, _ANY, _ANY)
_BATTERY = st.builds(messages.Battery, _ANY, _ANY, _ANY)
_HAZARDS = st.builds(messages.Hazards, _ANY,
                     st.lists(st.one_of(st.integers(-5, 300), st.booleans(), st.floats()),
                              max_size=3).map(tuple))
_GOOD = messages.Odom(1.0, 0.5, 0.25, 0.1, 0.0, 0.0)


@pytest.fixture
def drive():
    domain = helpers.domain_id()
    tr = MemoryTransport(domain)
    robot = MemoryTransport(domain)  # "another publisher on the domain"
    d = create3.Create3Drive(tr, wait=False)
    pubs = dict((kind, robot.publisher(d.topics[topic], kind, contract.SENSOR))
                for kind, topic in ((messages.ODOMETRY, "odom"),
                                    (messages.BATTERY, "battery_state"),
                                    (messages.HAZARDS, "hazard_detection")))
    pubs[messages.ODOMETRY].publish(_GOOD)
    yield d, tr, robot, pubs
    d.close()
    tr.close()
    robot.close()


def _one_line_fault(fn, *args):
    with pytest.raises(DriveError) as e:
        fn(*args)
    text = str(e.value)
    assert "\n" not in text and len(text) < 400 and "malformed" in text, text
    return text


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=st.one_of(_ODOM, _BATTERY, _HAZARDS))
def test_every_value_is_carried_or_a_one_line_drive_fault(drive, value):
    d, tr, robot, pubs = drive
    d._bad = None  # each example starts from a drive that has seen only good messages
    kind = {messages.Odom: messages.ODOMETRY, messages.Battery: messages.BATTERY,
            messages.Hazards: messages.HAZARDS}[type(value)]
    problem = {messages.ODOMETRY: messages.odom_problem, messages.BATTERY:
               messages.battery_problem, messages.HAZARDS: messages.hazards_problem}[kind]
    try:
        bad = problem(value)
    except (TypeError, AttributeError):  # a field of the wrong type is refused as bad
        pytest.fail("the check itself failed on %r" % (value,))
    pubs[kind].publish(value)
    pubs[messages.ODOMETRY].publish(_GOOD)  # fresh odometry: the robot is alive
    robot.settle()
    tr.settle()
    if bad is None:
        x, y, h = d.pose()
        assert all(math.isfinite(v) for v in (x, y, h))
        d.hazard()
        d.command(0.1, 0.0)
        return
    for fn, args in ((d.pose, ()), (d.hazard, ()), (d.command, (0.1, 0.0))):
        _one_line_fault(fn, *args)
    if kind == messages.BATTERY:  # never kept: the battery read is the last good one
        assert d.battery() is not value


def test_nan_odometry_mid_run_ends_it_with_one_line_and_a_readable_log(tmp_path, monkeypatch,
                                                                      memory_transport):
    """The hostile pass's case: NaN odometry from another publisher during ``run``."""
    from hal.ros2 import transport

    domain = helpers.domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.chdir(tmp_path)
    hostile = transport.open_transport("memory", domain)
    odom = hostile.publisher("/odom", messages.ODOMETRY, contract.SENSOR)
    stop = threading.Event()

    def robot():  # good odometry at 50 Hz, then NaN from the 40th message on
        for i in range(100000):
            bad = i >= 40
            odom.publish(messages.Odom(float(i), math.nan if bad else 0.01 * i, 0.0, 0.0,
                                       0.0, 0.0))
            if stop.wait(0.02):
                return

    thread = threading.Thread(target=robot, daemon=True)
    thread.start()
    try:
        status, err = run_main(["run", "--drive", "create3", "--sensor", "tsl2591:emulated=200",
                                "--integration-ms", "100", "--interval", "0.1",
                                "--steps", "200", "--log", "x.csv", "--checkpoint", "x.json"])
    finally:
        stop.set()
        thread.join(5)
        hostile.close()
    assert status == 1, err
    fault = [line for line in err.splitlines() if "failed" in line]
    assert len(fault) == 1 and "odometry x=nan" in fault[0] and "/odom" in fault[0], err
    rows, _, torn = read_rows("x.csv")
    assert rows and not torn
    assert all(math.isfinite(r.x) and math.isfinite(r.y) for r in rows)
