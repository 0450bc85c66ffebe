"""The ``dds`` transport: ROS 2 topics spoken with the ``cyclonedds`` package, no ROS needed.

A ROS 2 topic ``/ns/name`` is the DDS topic ``rt/ns/name`` with the message
types of :mod:`hal.ros2.dds_types`; samples are XCDR1 (the only encoding ROS 2 Humble
speaks), which the writers and readers here request explicitly. This
interoperates with a robot whose ``RMW_IMPLEMENTATION`` is ``rmw_cyclonedds_cpp``
on the same domain id.
"""

import sys
import threading

from cyclonedds.core import Listener, Policy, Qos
from cyclonedds.internal import InvalidSample
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from hal.ros2 import contract, names
from hal.ros2 import dds_types
from hal.ros2 import messages

_XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)
_QOS = {
    contract.RELIABLE: Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                            Policy.History.KeepLast(contract.RELIABLE_DEPTH),
                            Policy.Durability.Volatile, _XCDR1),
    contract.SENSOR: Qos(Policy.Reliability.BestEffort,
                          Policy.History.KeepLast(contract.SENSOR_DEPTH),
                          Policy.Durability.Volatile, _XCDR1),
    contract.TEAM: Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                       Policy.History.KeepLast(contract.TEAM_DEPTH),
                       Policy.Durability.TransientLocal, _XCDR1),
}
_TAKE_BATCH = 16


def _header(stamp, frame_id=""):
    sec, nanosec = messages.split_stamp(messages.now_stamp() if stamp is None else stamp)
    return dds_types.Header(dds_types.Time(sec, nanosec), frame_id)


def _stamp(header):
    return messages.join_stamp(header.stamp.sec, header.stamp.nanosec)


def _encode_twist(v):
    return dds_types.Twist(dds_types.Vector3(float(v.linear), 0.0, 0.0),
                      dds_types.Vector3(0.0, 0.0, float(v.angular)))


def _decode_twist(m):
    return messages.Velocity(m.linear.x, m.angular.z)


def _encode_odom(o):
    qx, qy, qz, qw = messages.yaw_to_quaternion(o.heading)
    pose = dds_types.Pose(dds_types.Point(float(o.x), float(o.y), 0.0),
                          dds_types.Quaternion(qx, qy, qz, qw))
    twist = dds_types.Twist(dds_types.Vector3(float(o.linear), 0.0, 0.0),
                       dds_types.Vector3(0.0, 0.0, float(o.angular)))
    return dds_types.Odometry(_header(o.stamp, messages.ODOM_FRAME), messages.BASE_FRAME,
                         dds_types.PoseWithCovariance(pose), dds_types.TwistWithCovariance(twist))


def _decode_odom(m):
    p, q, t = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
    yaw = messages.quaternion_to_yaw(q.x, q.y, q.z, q.w)
    return messages.Odom(_stamp(m.header), p.x, p.y, yaw, t.linear.x, t.angular.z)


def _encode_light(light):
    return dds_types.Illuminance(_header(light.stamp), float(light.lux), float(light.variance))


def _decode_light(m):
    return messages.Light(_stamp(m.header), m.illuminance, m.variance)


def _encode_hazards(h):
    header = _header(h.stamp, messages.BASE_FRAME)
    return dds_types.HazardDetectionVector(header, [dds_types.HazardDetection(header, int(t))
                                               for t in h.types])


def _decode_hazards(m):
    return messages.Hazards(_stamp(m.header), tuple(d.type for d in m.detections))


def _encode_battery(b):
    return dds_types.BatteryState(_header(b.stamp), voltage=float(b.voltage),
                             percentage=float(b.percentage), present=True)


def _decode_battery(m):
    return messages.Battery(_stamp(m.header), m.percentage, m.voltage)


def _encode_diagnostics(d):
    return dds_types.DiagnosticArray(_header(d.stamp), [
        dds_types.DiagnosticStatus(int(st.level), st.name, st.message, st.hardware_id,
                                   [dds_types.KeyValue(k, v) for k, v in st.values])
        for st in d.statuses])


def _decode_diagnostics(m):
    return messages.Diagnostics(_stamp(m.header), tuple(
        messages.Status(st.level, st.name, st.message, st.hardware_id,
                        tuple((kv.key, kv.value) for kv in st.values))
        for st in m.status))


def _encode_joints(j):
    return dds_types.JointState(_header(j.stamp, j.frame_id), list(j.name),
                                [float(v) for v in j.position], [float(v) for v in j.velocity],
                                [float(v) for v in j.effort])


def _decode_joints(m):
    return messages.Joints(_stamp(m.header), m.header.frame_id, tuple(m.name),
                           tuple(m.position), tuple(m.velocity), tuple(m.effort))


CODECS = {
    messages.TWIST: (dds_types.Twist, _encode_twist, _decode_twist),
    messages.ODOMETRY: (dds_types.Odometry, _encode_odom, _decode_odom),
    messages.ILLUMINANCE: (dds_types.Illuminance, _encode_light, _decode_light),
    messages.HAZARDS: (dds_types.HazardDetectionVector, _encode_hazards, _decode_hazards),
    messages.BATTERY: (dds_types.BatteryState, _encode_battery, _decode_battery),
    messages.DIAGNOSTICS: (dds_types.DiagnosticArray, _encode_diagnostics, _decode_diagnostics),
    messages.TEAM: (dds_types.JointState, _encode_joints, _decode_joints),
}
"""kind -> (message class, encode(value) -> message, decode(message) -> value)."""


class _Publisher:
    def __init__(self, writer, encode):
        self._writer = writer
        self._encode = encode

    def publish(self, value):
        self._writer.write(self._encode(value))

    def flush(self, timeout_s):
        """Wait up to ``timeout_s`` until every matched reader has acknowledged what was
        written (reliable topics); True when it has."""
        from cyclonedds.util import duration

        try:
            return bool(self._writer.wait_for_acks(duration(nanoseconds=int(timeout_s * 1e9))))
        except Exception:  # a timeout is reported as an error by some versions
            return False


class DdsTransport(contract.Transport):
    """ROS 2 over Cyclone DDS directly (one domain participant)."""

    name = contract.DDS

    def __init__(self, domain_id):
        domain_id = names.domain_id(domain_id)  # checked before Cyclone DDS sees it
        super().__init__(domain_id)
        self._participant = DomainParticipant(domain_id)
        self._topics = {}
        self._entities = []  # writers, readers and listeners, deleted on close
        self._lock = threading.Lock()
        self._closed = False

    def _topic(self, ros_topic, kind):
        cls = CODECS[kind][0]
        key = names.dds_topic(ros_topic)  # the ROS 2 name rules, before Cyclone sees the name
        found = self._topics.get(key)
        if found is None:
            found = self._topics[key] = Topic(self._participant, key, cls)
        elif found.data_type is not cls:
            raise ValueError("topic %r is already used with another type" % ros_topic)
        return found

    def publisher(self, topic, kind, qos):
        _, encode, _ = CODECS[kind]
        writer = DataWriter(self._participant, self._topic(topic, kind), qos=_QOS[qos])
        self._entities.append(writer)
        return _Publisher(writer, encode)

    def subscribe(self, topic, kind, qos, callback):
        _, _, decode = CODECS[kind]

        def on_data_available(reader):
            try:
                samples = reader.take(N=_TAKE_BATCH)
            except Exception:  # reader deleted while closing
                return
            for sample in samples:
                if self._closed or isinstance(sample, InvalidSample):
                    continue  # an invalid sample (instance state change) carries no data
                try:
                    callback(decode(sample))
                except Exception as e:  # never let a callback kill Cyclone's thread
                    print("minitaxis ros2: callback for %s failed: %r" % (topic, e),
                          file=sys.stderr)

        listener = Listener(on_data_available=on_data_available)
        reader = DataReader(self._participant, self._topic(topic, kind), qos=_QOS[qos],
                            listener=listener)
        self._entities.append((reader, listener))
        return reader

    def close(self):
        with self._lock:
            if self._closed:
                return
            self._closed = True
        for entity in reversed(self._entities):
            if isinstance(entity, tuple):
                entity[0].set_listener(None)
                entity = entity[0]
            entity.__del__()
        self._entities = []
        self._topics = {}
        self._participant.__del__()  # dds_delete: leaves the domain now, not at GC time
