"""Team messages and the several-robot twin on the in-memory transport (fast logic tests), the
team message's bytes against rosbags, and ``run --share``'s refusals; across processes and
vendors, on real Cyclone DDS and real rclpy, in test_ros2_team_dds.py."""

import io
import math
import time

import pytest

import ros2_helpers
from support import wait_until

ros2_helpers.require("sim.world")

from minitaxis import sharing  # noqa: E402
from minitaxis.errors import BadParameter  # noqa: E402
from minitaxis.robot import BODY_RADIUS_M, FOOTPRINT_RADIUS_M  # noqa: E402
from hal.ros2 import contract, create3, messages  # noqa: E402
from hal.ros2.memory import MemoryTransport  # noqa: E402
from hal.ros2.swarm_twin import SwarmTwin, namespaces  # noqa: E402
from hal.ros2.team import TeamLink  # noqa: E402

TOPIC = "/team"


@pytest.fixture
def bus():
    opened = []

    def make(domain=11):
        tr = MemoryTransport(domain)
        opened.append(tr)
        return tr

    yield make
    for tr in opened:
        tr.close()


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def link(bus, robot, mode=sharing.BEST_READING, clock=None, **kw):
    err = io.StringIO()
    made = TeamLink(bus(), TOPIC, robot, mode, {"team_timeout_s": 5.0}, err=err,
                    clock=clock or time.monotonic, **kw)
    return made, err


def settle(*links):
    for l in links:
        l.transport.settle()


def test_messages_flow_a_late_robot_gets_the_latest_and_own_ones_are_ignored(bus):
    a, a_err = link(bus, "robot_1")
    a.publish(sharing.TeamMessage("robot_1", 0, 5.0, None, 1.0))
    a.publish(sharing.TeamMessage("robot_1", 1, 7.0, None, 2.0))
    b, _ = link(bus, "robot_2")  # joins after both were sent: transient local, depth 1
    settle(a, b)
    assert b.view.latest("robot_1").best == 7.0 and b.view.accepted == 1
    assert a.own == 2 and a.view.peers() == []  # its own, handed back, not a peer
    b.publish(sharing.TeamMessage("robot_2", 0, 9.0, None, 3.0))
    settle(a, b)
    assert a.view.team_best(1.0) == 9.0
    assert "robot_2 joined (best reading 9)" in a_err.getvalue()


def test_bad_team_messages_are_dropped_counted_and_said_once(bus):
    a, err = link(bus, "robot_1", team=("robot_1", "robot_2", "robot_3"))
    raw = bus().publisher(TOPIC, messages.TEAM, contract.TEAM)
    good = sharing.to_wire(sharing.TeamMessage("robot_2", 0, 3.0, None, 0.0), "0000aaaa")
    bad = [
        messages.Joints(0.0, "robot_2", ("arm_joint",), (0.1,), (), ()),  # not a team message
        messages.Joints(0.0, "robot_2", good[2], (0.0, math.nan), (), ()),  # a NaN
        messages.Joints(0.0, "robot_2", good[2], (0.0, 1.0), tuple([0.0] * 4096), ()),  # huge Q
        messages.Joints(0.0, "robot_9", good[2], (0.0, 1.0), (), ()),  # unknown
        messages.Joints(0.0, "robot_1", good[2], (0.0, 1.0), (), ()),  # my id, not my nonce
        messages.Joints(0.0, "robot_2", good[2], (0.5, 1.0), (), ()),  # seq 0.5
        messages.Joints(math.inf, "robot_2", good[2], (1.0, 1.0), (), ()),  # stamp
    ]
    for j in bad:
        raw.publish(j)
    raw.publish(messages.Joints(*good))
    settle(a)
    r = a.view.rejected
    assert (r["type"], r["reading"], r["q-table"], r["unknown"], r["duplicate"], r["seq"],
            r["stamp"]) == (1, 1, 1, 1, 1, 1, 1)
    assert a.view.accepted == 1 and a.view.team_best(0.0) == 3.0
    text = err.getvalue()
    assert text.count("team message dropped") == 7 and "Traceback" not in text
    assert "another robot sends as 'robot_1'" in text


def test_a_silent_robot_is_dropped_after_the_timeout_and_the_log_says_so(bus):
    clock = Clock()
    a, err = link(bus, "robot_1", clock=clock)
    b, _ = link(bus, "robot_2", clock=clock)
    b.publish(sharing.TeamMessage("robot_2", 0, 3.0, None, 0.0))
    settle(a, b)
    clock.t += 4.9
    a.expire()
    assert a.view.peers() == ["robot_2"]
    clock.t += 0.2
    a.expire()
    assert a.view.peers() == [] and a.dropped == ["robot_2"]
    assert "robot_2 silent for 5 s: dropped from the team; going on with robot_1" in \
        err.getvalue()


def test_the_wrapped_controller_uses_the_team_and_publishes_after_each_decision(bus):
    from sim.controllers import build

    a, _ = link(bus, "robot_1", sharing.Q_AVERAGE)
    b, _ = link(bus, "robot_2", sharing.Q_AVERAGE)
    ca, cb = a.wrap(build("learner", 1)), b.wrap(build("learner", 2))
    for x in (1.0, 0.5, 0.7, 0.2):
        ca.act(x)
        cb.act(x + 1.0)
        settle(a, b)
    assert a.sent == b.sent == 4 and a.view.latest("robot_2").q is not None
    assert ca.team_best == 2.0 and a.view.latest("robot_2").best == 2.0


def _drive(bus, ns):
    return create3.Create3Drive(bus(), ns, odom_timeout_s=3.0)


def test_the_several_robot_twin_serves_each_namespace_and_bodies_bump(bus):
    from sim.scenarios import scenario

    d = 2 * FOOTPRINT_RADIUS_M + 0.3
    poses = [(2.0, 3.0, 0.0), (2.0 + d, 3.0, 180.0), (5.0, 5.0, 90.0)]
    record = io.StringIO()
    twin = SwarmTwin(bus(), scenario("gaussian-position"), poses, "/robot", record=record)
    assert [r.namespace for r in twin.robots] == ["/robot_1", "/robot_2", "/robot_3"]
    assert twin.robots[2].topics["light"] == "/robot_3/light"
    import threading
    stop = threading.Event()
    serving = threading.Thread(target=twin.run, kwargs={"stop": stop}, daemon=True)
    serving.start()
    drives = [_drive(bus, ns) for ns in ("/robot_1", "/robot_2", "/robot_3")]
    try:
        assert drives[2].pose() == pytest.approx((5.0, 5.0, math.pi / 2), abs=1e-6)
        drives[0].command(0.3, 0.0)
        drives[1].command(0.3, 0.0)  # towards each other: they meet after 0.5 s
        assert wait_until(lambda: twin.state()["robots"][0]["bumps"] >= 1, timeout=5)
        state = twin.state()["robots"]
        assert state[1]["bumps"] >= 1 and state[2]["bumps"] == 0
        assert state[1]["x"] - state[0]["x"] >= 2 * FOOTPRINT_RADIUS_M - 1e-6
        assert wait_until(lambda: drives[0].hazard() == "bump", timeout=3)
        assert wait_until(lambda: ",clear," in record.getvalue(), timeout=3)  # reflex over
        for dr in drives[:2]:
            dr.stop()
    finally:
        for dr in drives:
            dr.close()
        stop.set()
        serving.join(5)
    text = record.getvalue()
    assert text.startswith("robot,time,event,linear,angular,x,y,heading")
    assert "/robot_1," in text and ",bump," in text and ",clear," in text


def test_namespaces_need_a_prefix():
    assert namespaces("robot", 2) == ["/robot_1", "/robot_2"]
    with pytest.raises(BadParameter, match="several robots need a prefix"):
        namespaces("", 2)


def test_the_team_message_is_jointstate_on_the_wire_as_rosbags_reads_it():
    ros2_helpers.require("cyclonedds")
    typesys = ros2_helpers.require("rosbags.typesys")
    import numpy as np

    from hal.ros2 import dds

    ts = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    msg = sharing.TeamMessage("robot_3", 41, 12.25, tuple(-0.5 * i for i in range(8)), 17.5)
    ours = dds.CODECS[messages.TEAM][1](messages.Joints(*sharing.to_wire(msg, "deadbeef")))
    raw = ours.serialize()
    assert len(raw) == sharing.wire_size(msg)
    back = ts.deserialize_cdr(raw, "sensor_msgs/msg/JointState")
    assert back.header.frame_id == "robot_3" and list(back.name) == [sharing.WIRE_MARKER,
                                                                      "deadbeef"]
    assert list(back.position) == [41.0, 12.25] and list(back.velocity) == list(msg.q)
    theirs = ts.serialize_cdr(back, "sensor_msgs/msg/JointState")
    assert bytes(theirs) == raw
    assert np.array(back.effort).size == 0


@pytest.mark.parametrize("argv,message", [
    (["--share", "/team bad"], "is not a ROS 2 name"),
    (["--share", "/team", "--share-mode", "gossip"], "--share-mode 'gossip' is unknown"),
    (["--share", "/team", "--team", "robot_1,robot_1"], "names a robot twice"),
    (["--share", "/team", "--team", "robot_2,robot_3"], "does not name this robot"),
    (["--share", "/team", "--robot-id", "1robot"], "--robot-id '1robot' is invalid"),
    (["--share", "/team", "--team-timeout", "0"], "team_timeout_s=0 is out of range"),
    (["--share", "/team", "--merge-every", "x"], "--merge-every 'x' is not an integer"),
])
def test_bad_share_options_are_one_line(cli, argv, message):
    status, out, err = cli("run", "--sensor", "tsl2591:emulated", "--drive", "create3:/robot_1",
                           "--steps", 1, *argv)
    assert status == 2 and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_share_needs_a_robot_id_without_a_namespace(cli):
    status, _, err = cli("run", "--sensor", "tsl2591:emulated", "--drive", "none", "--steps", 1,
                         "--share", "/team")
    assert status == 2 and "--share needs --robot-id ID" in err
