"""The ``rclpy`` transport: ROS 2's own Python client, for a machine with ROS 2 sourced.

One rclpy context (on the requested domain id), one node and one executor
spun on a thread of its own; messages are the ROS 2 Python message classes
(``geometry_msgs``, ``nav_msgs``, ``sensor_msgs``, and ``irobot_create_msgs``
for hazards: ``sudo apt install ros-humble-irobot-create-msgs``). The
middleware is whatever ``RMW_IMPLEMENTATION`` selects, and it must match the
robot's.
"""

import importlib
import itertools
import os
import sys
import threading

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

from minitaxis.errors import DriveError
from hal.optional_packages import DrivePackageMissing
from hal.ros2 import contract, messages, names

_SPIN_TIMEOUT_S = 0.05  # how often the spin thread checks whether to stop
_names = itertools.count()



def _message_class(kind, module=None, name=None):
    """The rclpy message class of ``kind``; DrivePackageMissing naming the package if absent."""
    if not module:
        package, name = messages.ROS_TYPES[kind]
        module = package + ".msg"
    try:
        return getattr(importlib.import_module(module), name)
    except ImportError as e:
        package = module.split(".")[0]
        hint = messages.PACKAGE_HINTS.get(package, "install the ROS 2 package %s" % package)
        raise DrivePackageMissing("the ROS 2 message package %r is missing, so the rclpy "
                                  "transport cannot carry %s: %s (or --transport dds)"
                                  % (package, kind, hint), package) from e


def _qos(profile):
    if profile == contract.TEAM:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=contract.TEAM_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if profile == contract.RELIABLE:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=contract.RELIABLE_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=contract.SENSOR_DEPTH,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def _fill_header(header, stamp, frame_id=""):
    sec, nanosec = messages.split_stamp(messages.now_stamp() if stamp is None else stamp)
    header.stamp.sec = sec
    header.stamp.nanosec = nanosec
    header.frame_id = frame_id
    return header


def _stamp(header):
    return messages.join_stamp(header.stamp.sec, header.stamp.nanosec)


def _encode(kind, cls, value):
    msg = cls()
    if kind == messages.TWIST:
        msg.linear.x = float(value.linear)
        msg.angular.z = float(value.angular)
    elif kind == messages.ODOMETRY:
        _fill_header(msg.header, value.stamp, messages.ODOM_FRAME)
        msg.child_frame_id = messages.BASE_FRAME
        pose = msg.pose.pose
        pose.position.x, pose.position.y = float(value.x), float(value.y)
        q = pose.orientation
        q.x, q.y, q.z, q.w = messages.yaw_to_quaternion(value.heading)
        msg.twist.twist.linear.x = float(value.linear)
        msg.twist.twist.angular.z = float(value.angular)
    elif kind == messages.ILLUMINANCE:
        _fill_header(msg.header, value.stamp)
        msg.illuminance = float(value.lux)
        msg.variance = float(value.variance)
    elif kind == messages.HAZARDS:
        _fill_header(msg.header, value.stamp, messages.BASE_FRAME)
        item_cls = _message_class(kind, "irobot_create_msgs.msg", "HazardDetection")
        detections = []
        for code in value.types:
            item = item_cls()
            _fill_header(item.header, value.stamp, messages.BASE_FRAME)
            item.type = int(code)
            detections.append(item)
        msg.detections = detections
    elif kind == messages.BATTERY:
        _fill_header(msg.header, value.stamp)
        msg.percentage = float(value.percentage)
        msg.voltage = float(value.voltage)
        msg.present = True
    elif kind == messages.DIAGNOSTICS:
        _fill_header(msg.header, value.stamp)
        msg.status = [_status(st) for st in value.statuses]
    elif kind == messages.TEAM:
        _fill_header(msg.header, value.stamp, value.frame_id)
        msg.name = list(value.name)
        msg.position = [float(v) for v in value.position]
        msg.velocity = [float(v) for v in value.velocity]
        msg.effort = [float(v) for v in value.effort]
    return msg


def _status(st):
    """A diagnostic_msgs/DiagnosticStatus from a :class:`messages.Status`."""
    module = importlib.import_module("diagnostic_msgs.msg")
    out = module.DiagnosticStatus()
    out.level = bytes((int(st.level),))  # a ROS 2 ``byte`` is a bytes of length 1 in rclpy
    out.name, out.message, out.hardware_id = st.name, st.message, st.hardware_id
    out.values = [module.KeyValue(key=k, value=v) for k, v in st.values]
    return out


def _decode(kind, msg):
    if kind == messages.TWIST:
        return messages.Velocity(msg.linear.x, msg.angular.z)
    if kind == messages.ODOMETRY:
        p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
        return messages.Odom(_stamp(msg.header), p.x, p.y,
                           messages.quaternion_to_yaw(q.x, q.y, q.z, q.w),
                           t.linear.x, t.angular.z)
    if kind == messages.ILLUMINANCE:
        return messages.Light(_stamp(msg.header), msg.illuminance, msg.variance)
    if kind == messages.HAZARDS:
        return messages.Hazards(_stamp(msg.header), tuple(d.type for d in msg.detections))
    if kind == messages.TEAM:
        return messages.Joints(_stamp(msg.header), msg.header.frame_id, tuple(msg.name),
                               tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))
    if kind == messages.DIAGNOSTICS:
        return messages.Diagnostics(_stamp(msg.header), tuple(
            messages.Status(ord(st.level), st.name, st.message, st.hardware_id,
                            tuple((kv.key, kv.value) for kv in st.values))
            for st in msg.status))
    return messages.Battery(_stamp(msg.header), msg.percentage, msg.voltage)


class _Publisher:
    def __init__(self, publisher, kind, cls):
        self._publisher = publisher
        self._kind = kind
        self._cls = cls

    def publish(self, value):
        self._publisher.publish(_encode(self._kind, self._cls, value))

    def flush(self, timeout_s):
        """Wait up to ``timeout_s`` until every matched subscription has acknowledged what
        was published (reliable topics); True when it has."""
        from rclpy.duration import Duration

        return bool(self._publisher.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9))))


class RclpyTransport(contract.Transport):
    """ROS 2 through rclpy: a private context, one node, a spin thread."""

    name = contract.RCLPY

    def __init__(self, domain_id):
        domain_id = names.domain_id(domain_id)  # checked before rcl sees it
        super().__init__(domain_id)
        self._context = Context()
        try:
            rclpy.init(context=self._context, domain_id=domain_id)
            self._node = Node("minitaxis_%d_%d" % (os.getpid(), next(_names)),
                              context=self._context)
        except Exception as e:  # rclpy's RCLError and friends: one line, not a traceback
            self._context.try_shutdown()
            raise DriveError("rclpy could not start on ROS domain %d (%s: %s): check "
                             "RMW_IMPLEMENTATION and the ROS 2 installation"
                             % (domain_id, type(e).__name__, e)) from e
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="minitaxis-rclpy", daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._closed.is_set():
            try:
                self._executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
            except Exception as e:  # context shut down under us, or a failing callback
                if self._closed.is_set():
                    return
                print("minitaxis ros2: rclpy spin failed: %r" % (e,), file=sys.stderr)

    def unavailable(self, kind):
        try:
            _message_class(kind)
            if kind == messages.HAZARDS:
                _message_class(kind, "irobot_create_msgs.msg", "HazardDetection")
        except DriveError as e:
            return str(e)
        return None

    def publisher(self, topic, kind, qos):
        topic = names.topic(topic)  # the ROS 2 name rules, before rcl sees the name
        cls = _message_class(kind)
        return _Publisher(self._node.create_publisher(cls, topic, _qos(qos)), kind, cls)

    def subscribe(self, topic, kind, qos, callback):
        topic = names.topic(topic)  # the ROS 2 name rules, before rcl sees the name
        cls = _message_class(kind)

        def on_message(msg):
            if not self._closed.is_set():
                callback(_decode(kind, msg))

        return self._node.create_subscription(cls, topic, on_message, _qos(qos))

    def describe(self):
        rmw = os.environ.get("RMW_IMPLEMENTATION", "") or "default RMW"
        return "%s (%s)" % (super().describe(), rmw)

    def close(self):
        if self._closed.is_set():
            return
        self._closed.set()
        self._thread.join(timeout=2.0)
        self._executor.remove_node(self._node)
        self._node.destroy_node()
        self._executor.shutdown(timeout_sec=1.0)
        self._context.try_shutdown()
