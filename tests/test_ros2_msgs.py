"""The DDS message types of hal.ros2.dds_types produce the CDR bytes ROS 2 puts on the wire.

The reference is rosbags, an independent CDR implementation with its own ROS 2
Humble type definitions; the iRobot messages are registered from the text of
their .msg files (irobot_create_msgs). Random field values come from hypothesis.
"""

import math

from hypothesis import given, settings, strategies as st

import ros2_helpers  # noqa: E402

ros2_helpers.require("cyclonedds")
rosbags_typesys = ros2_helpers.require("rosbags.typesys")

from hal.ros2 import dds, dds_types, messages  # noqa: E402

HAZARD_DETECTION_MSG = """\
# This message describes a detected hazard.
uint8 BACKUP_LIMIT=0
uint8 BUMP=1
uint8 CLIFF=2
uint8 STALL=3
uint8 WHEEL_DROP=4
uint8 OBJECT_PROXIMITY=5

std_msgs/Header header
uint8 type
"""
HAZARD_DETECTION_VECTOR_MSG = """\
# This message contains a vector of detected hazards.

std_msgs/Header header
irobot_create_msgs/HazardDetection[] detections
"""


def _typestore():
    ts = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_HUMBLE)
    types = {}
    types.update(rosbags_typesys.get_types_from_msg(
        HAZARD_DETECTION_MSG, "irobot_create_msgs/msg/HazardDetection"))
    types.update(rosbags_typesys.get_types_from_msg(
        HAZARD_DETECTION_VECTOR_MSG, "irobot_create_msgs/msg/HazardDetectionVector"))
    ts.register(types)
    return ts


TS = _typestore()
T = TS.types

f64 = st.floats(allow_nan=False, width=64)
f32 = st.floats(allow_nan=False, width=32)
int32 = st.integers(-2 ** 31, 2 ** 31 - 1)
uint32 = st.integers(0, 2 ** 32 - 1)
uint8 = st.integers(0, 255)
text = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
               max_size=20)
covariance = st.lists(f64, min_size=36, max_size=36)


def ours_and_theirs_header(sec, nanosec, frame):
    return (dds_types.Header(stamp=dds_types.Time(sec=sec, nanosec=nanosec), frame_id=frame),
            T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec,
                                                                           nanosec=nanosec),
                                     frame_id=frame))


def same_bytes(ours, theirs, typename):
    mine = ours.serialize()
    reference = bytes(TS.serialize_cdr(theirs, typename))
    assert mine == reference, "%s differs:\n ours   %s\n rosbags %s" % (
        typename, mine.hex(), reference.hex())
    # and each side reads the other's bytes back
    assert type(ours).deserialize(reference) == ours
    return TS.deserialize_cdr(mine, typename)


def test_type_names_are_the_ros2_dds_names():
    expected = {
        dds_types.Twist: "geometry_msgs::msg::dds_::Twist_",
        dds_types.Odometry: "nav_msgs::msg::dds_::Odometry_",
        dds_types.Illuminance: "sensor_msgs::msg::dds_::Illuminance_",
        dds_types.HazardDetectionVector: "irobot_create_msgs::msg::dds_::HazardDetectionVector_",
        dds_types.HazardDetection: "irobot_create_msgs::msg::dds_::HazardDetection_",
        dds_types.BatteryState: "sensor_msgs::msg::dds_::BatteryState_",
        dds_types.DiagnosticArray: "diagnostic_msgs::msg::dds_::DiagnosticArray_",
        dds_types.DiagnosticStatus: "diagnostic_msgs::msg::dds_::DiagnosticStatus_",
        dds_types.KeyValue: "diagnostic_msgs::msg::dds_::KeyValue_",
        dds_types.Header: "std_msgs::msg::dds_::Header_",
        dds_types.Time: "builtin_interfaces::msg::dds_::Time_",
    }
    for cls, name in expected.items():
        idl = cls.__idl__
        idl.populate()
        assert idl.idl_transformed_typename == name
        assert idl.keyless, cls
        assert idl.default_version == 1, "%s would not be XCDR1" % cls.__name__


def test_encapsulation_is_plain_little_endian_cdr():
    # 0x0001 = CDR_LE, which is XCDR1 for a final type: what ROS 2 Humble sends.
    assert dds_types.Twist().serialize()[:4] == b"\x00\x01\x00\x00"


def vector3(ours, x, y, z):
    if ours:
        return dds_types.Vector3(x=x, y=y, z=z)
    return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def twist(ours, v):
    cls = dds_types.Twist if ours else T["geometry_msgs/msg/Twist"]
    return cls(linear=vector3(ours, *v[:3]), angular=vector3(ours, *v[3:]))


@settings(max_examples=60, deadline=None)
@given(st.lists(f64, min_size=6, max_size=6))
def test_twist(v):
    back = same_bytes(twist(True, v), twist(False, v), "geometry_msgs/msg/Twist")
    assert back.linear.x == v[0] and back.angular.z == v[5]


def odometry(ours, header, child, pose, pose_cov, vel, vel_cov):
    import numpy as np
    name = (lambda n: getattr(dds_types, n)) if ours else (
        lambda n: T[("nav_msgs/msg/" if n == "Odometry" else "geometry_msgs/msg/") + n])
    if not ours:
        pose_cov = np.array(pose_cov, dtype=np.float64)
        vel_cov = np.array(vel_cov, dtype=np.float64)
    return name("Odometry")(
        header=header, child_frame_id=child,
        pose=name("PoseWithCovariance")(
            pose=name("Pose")(position=name("Point")(x=pose[0], y=pose[1], z=pose[2]),
                              orientation=name("Quaternion")(x=pose[3], y=pose[4], z=pose[5],
                                                             w=pose[6])),
            covariance=pose_cov),
        twist=name("TwistWithCovariance")(twist=twist(ours, vel), covariance=vel_cov))


@settings(max_examples=60, deadline=None)
@given(int32, uint32, text, text, st.lists(f64, min_size=7, max_size=7), covariance,
       st.lists(f64, min_size=6, max_size=6), covariance)
def test_odometry(sec, nanosec, frame, child, pose, pose_cov, vel, vel_cov):
    header, rheader = ours_and_theirs_header(sec, nanosec, frame)
    back = same_bytes(odometry(True, header, child, pose, pose_cov, vel, vel_cov),
                      odometry(False, rheader, child, pose, pose_cov, vel, vel_cov),
                      "nav_msgs/msg/Odometry")
    assert back.child_frame_id == child and back.header.frame_id == frame


@settings(max_examples=60, deadline=None)
@given(int32, uint32, text, f64, f64)
def test_illuminance(sec, nanosec, frame, lux, variance):
    header, rheader = ours_and_theirs_header(sec, nanosec, frame)
    back = same_bytes(dds_types.Illuminance(header=header, illuminance=lux, variance=variance),
                      T["sensor_msgs/msg/Illuminance"](header=rheader, illuminance=lux,
                                                       variance=variance),
                      "sensor_msgs/msg/Illuminance")
    assert back.illuminance == lux


@settings(max_examples=60, deadline=None)
@given(int32, uint32, text,
       st.lists(st.tuples(int32, uint32, text, uint8), max_size=6))
def test_hazard_detection_vector(sec, nanosec, frame, items):
    header, rheader = ours_and_theirs_header(sec, nanosec, frame)
    ours = dds_types.HazardDetectionVector(header, [
        dds_types.HazardDetection(
            header=dds_types.Header(stamp=dds_types.Time(sec=s, nanosec=n), frame_id=f), type=code)
        for s, n, f, code in items])
    theirs = T["irobot_create_msgs/msg/HazardDetectionVector"](rheader, [
        T["irobot_create_msgs/msg/HazardDetection"](header=ours_and_theirs_header(s, n, f)[1],
                                                    type=code)
        for s, n, f, code in items])
    back = same_bytes(ours, theirs, "irobot_create_msgs/msg/HazardDetectionVector")
    assert [d.type for d in back.detections] == [code for *_, code in items]


BATTERY_FLOATS = ("voltage", "temperature", "current", "charge", "capacity",
                  "design_capacity", "percentage")
BATTERY_CODES = ("power_supply_status", "power_supply_health", "power_supply_technology")


@settings(max_examples=40, deadline=None)
@given(int32, uint32, text, st.lists(f32, min_size=7, max_size=7), st.tuples(uint8, uint8, uint8),
       st.booleans(), st.lists(f32, max_size=4), st.lists(f32, max_size=4), text, text)
def test_battery_state(sec, nanosec, frame, floats, codes, present, cells, temps, loc, serial):
    import numpy as np
    header, rheader = ours_and_theirs_header(sec, nanosec, frame)
    fields = dict(zip(BATTERY_FLOATS, floats))
    fields.update(zip(BATTERY_CODES, codes))
    fields.update(present=present, location=loc, serial_number=serial)
    ours = dds_types.BatteryState(header=header, cell_voltage=cells, cell_temperature=temps,
                                  **fields)
    theirs = T["sensor_msgs/msg/BatteryState"](
        header=rheader, cell_voltage=np.array(cells, dtype=np.float32),
        cell_temperature=np.array(temps, dtype=np.float32), **fields)
    same_bytes(ours, theirs, "sensor_msgs/msg/BatteryState")


statuses = st.lists(st.tuples(st.integers(0, 3), text, text, text,
                              st.lists(st.tuples(text, text), max_size=5)), max_size=5)


@settings(max_examples=60, deadline=None)
@given(int32, uint32, text, statuses)
def test_diagnostic_array(sec, nanosec, frame, items):
    header, rheader = ours_and_theirs_header(sec, nanosec, frame)
    ours = dds_types.DiagnosticArray(header, [
        dds_types.DiagnosticStatus(level, name, message, hw, [dds_types.KeyValue(k, v) for k, v in kvs])
        for level, name, message, hw, kvs in items])
    status, kv = T["diagnostic_msgs/msg/DiagnosticStatus"], T["diagnostic_msgs/msg/KeyValue"]
    theirs = T["diagnostic_msgs/msg/DiagnosticArray"](rheader, [
        status(level=level, name=name, message=message, hardware_id=hw,
               values=[kv(key=k, value=v) for k, v in kvs])
        for level, name, message, hw, kvs in items])
    back = same_bytes(ours, theirs, "diagnostic_msgs/msg/DiagnosticArray")
    assert [s.level for s in back.status] == [item[0] for item in items]
    encode, decode = dds.CODECS[messages.DIAGNOSTICS][1:]
    value = messages.Diagnostics(1.5, tuple(messages.Status(level, name, message, hw, tuple(kvs))
                                          for level, name, message, hw, kvs in items))
    assert decode(dds_types.DiagnosticArray.deserialize(encode(value).serialize())) == value


@settings(max_examples=60, deadline=None)
@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.floats(-math.pi + 1e-9, math.pi),
       st.floats(-1, 1), st.floats(-2, 2), st.floats(0, 2e9))
def test_codecs_round_trip_the_neutral_values(x, y, heading, v, w, stamp):
    encode, decode = dds.CODECS[messages.ODOMETRY][1:]
    odom = decode(dds_types.Odometry.deserialize(encode(
        messages.Odom(stamp, x, y, heading, v, w)).serialize()))
    assert (odom.x, odom.y, odom.linear, odom.angular) == (x, y, v, w)
    assert abs(math.remainder(odom.heading - heading, 2 * math.pi)) < 1e-9
    assert abs(odom.stamp - stamp) < 1e-6
    encode, decode = dds.CODECS[messages.TWIST][1:]
    assert decode(encode(messages.Velocity(v, w))) == (v, w)
    encode, decode = dds.CODECS[messages.HAZARDS][1:]
    assert decode(encode(messages.Hazards(stamp, (1, 2, 4)))).types == (1, 2, 4)
