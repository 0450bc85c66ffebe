"""A small stand-in for ``rclpy`` and the ROS 2 message packages, for tests only.

Why it exists: the test extra installs the real rclpy (ROS 2 Jazzy wheels), and
every rclpy-transport test runs against it, but the hazard messages' package
``irobot_create_msgs`` is not on the package index, so no real client here can
carry them. The hazard test uses this fake instead. It reproduces the part of
rclpy's API the transport uses, with the behaviour that matters for its wiring:

- ``rclpy.init(context=, domain_id=)``, ``Context.ok()/try_shutdown()``;
- ``Node.create_publisher/create_subscription`` with ROS 2 name resolution
  (relative names under the node's namespace) and type checks of published
  messages (rclpy raises ``TypeError`` for a wrong type);
- delivery only between endpoints of the same domain id, topic and type, and
  QoS matching as DDS does it (a best-effort publisher does not reach a
  reliable subscription), keep-last queues of the profile's depth;
- ``SingleThreadedExecutor.spin_once(timeout_sec)`` running callbacks on the
  spinning thread;
- message classes whose fields check their types on assignment, like the
  generated rclpy classes (assigning an int to a float64 field fails).

``install(monkeypatch)`` puts the modules into ``sys.modules``; ``GRAPH``
records every endpoint created, for assertions.
"""

import collections
import enum
import importlib.machinery
import sys
import threading
import types

# -- messages ---------------------------------------------------------------------------

_F64, _F32, _INT, _UINT8, _STR, _BOOL = "float64", "float32", "int", "uint8", "string", "bool"
_SCALARS = {_F64: (float, 0.0), _F32: (float, 0.0), _INT: (int, 0), _UINT8: (int, 0),
            _STR: (str, ""), _BOOL: (bool, False)}


class _Message:
    # (name, type[, default]); type: a scalar name, a message class, ("seq", type) or
    # ("array", type, length)
    _fields = ()

    def __init__(self, **kwargs):
        for field in self._fields:
            name, kind = field[:2]
            if len(field) > 2:
                default = field[2]
            elif isinstance(kind, tuple):
                default = [] if kind[0] == "seq" else [0.0] * kind[2]
            elif isinstance(kind, str):
                default = _SCALARS[kind][1]
            else:
                default = kind()
            object.__setattr__(self, name, default)
        for name, value in kwargs.items():
            setattr(self, name, value)

    def __setattr__(self, name, value):
        kinds = dict(field[:2] for field in self._fields)
        if name not in kinds:
            raise AttributeError("%s has no field %r" % (type(self).__name__, name))
        kind = kinds[name]
        if isinstance(kind, tuple):
            element = kind[1]
            if not isinstance(value, (list, tuple)):
                raise AssertionError("The '%s' field must be a sequence" % name)
            for item in value:
                _check(name, element, item)
            if kind[0] == "array" and len(value) != kind[2]:
                raise AssertionError("The '%s' field must have %d items" % (name, kind[2]))
            value = list(value)
        else:
            _check(name, kind, value)
        object.__setattr__(self, name, value)

    def __eq__(self, other):
        return type(self) is type(other) and all(
            getattr(self, f[0]) == getattr(other, f[0]) for f in self._fields)

    def __repr__(self):
        return "%s(%s)" % (type(self).__name__, ", ".join(
            "%s=%r" % (f[0], getattr(self, f[0])) for f in self._fields))


def _check(name, kind, value):
    if isinstance(kind, str):
        python_type = _SCALARS[kind][0]
        ok = isinstance(value, python_type) and not (python_type is int and
                                                     isinstance(value, bool))
        if kind == _UINT8 and ok:
            ok = 0 <= value <= 255
        if not ok:
            raise AssertionError("The '%s' field must be of type '%s', got %r"
                                 % (name, kind, value))
    elif not isinstance(value, kind):
        raise AssertionError("The '%s' field must be a sub message of type '%s'"
                             % (name, kind.__name__))


def _message(name, fields, module):
    cls = type(name, (_Message,), {"_fields": tuple(fields), "__module__": module})
    return cls


Time = _message("Time", [("sec", _INT), ("nanosec", _INT)], "builtin_interfaces.msg")
Header = _message("Header", [("stamp", Time), ("frame_id", _STR)], "std_msgs.msg")
Vector3 = _message("Vector3", [("x", _F64), ("y", _F64), ("z", _F64)], "geometry_msgs.msg")
Twist = _message("Twist", [("linear", Vector3), ("angular", Vector3)], "geometry_msgs.msg")
Point = _message("Point", [("x", _F64), ("y", _F64), ("z", _F64)], "geometry_msgs.msg")
Quaternion = _message("Quaternion", [("x", _F64), ("y", _F64), ("z", _F64), ("w", _F64, 1.0)],
                      "geometry_msgs.msg")
Pose = _message("Pose", [("position", Point), ("orientation", Quaternion)], "geometry_msgs.msg")
PoseWithCovariance = _message("PoseWithCovariance",
                              [("pose", Pose), ("covariance", ("array", _F64, 36))],
                              "geometry_msgs.msg")
TwistWithCovariance = _message("TwistWithCovariance",
                               [("twist", Twist), ("covariance", ("array", _F64, 36))],
                               "geometry_msgs.msg")
Odometry = _message("Odometry", [("header", Header), ("child_frame_id", _STR),
                                 ("pose", PoseWithCovariance), ("twist", TwistWithCovariance)],
                    "nav_msgs.msg")
Illuminance = _message("Illuminance", [("header", Header), ("illuminance", _F64),
                                       ("variance", _F64)], "sensor_msgs.msg")
BatteryState = _message("BatteryState", [
    ("header", Header), ("voltage", _F32), ("temperature", _F32), ("current", _F32),
    ("charge", _F32), ("capacity", _F32), ("design_capacity", _F32), ("percentage", _F32),
    ("power_supply_status", _UINT8), ("power_supply_health", _UINT8),
    ("power_supply_technology", _UINT8), ("present", _BOOL),
    ("cell_voltage", ("seq", _F32)), ("cell_temperature", ("seq", _F32)),
    ("location", _STR), ("serial_number", _STR)], "sensor_msgs.msg")
HazardDetection = _message("HazardDetection", [("header", Header), ("type", _UINT8)],
                           "irobot_create_msgs.msg")
HazardDetectionVector = _message("HazardDetectionVector",
                                 [("header", Header), ("detections", ("seq", HazardDetection))],
                                 "irobot_create_msgs.msg")

# -- QoS ----------------------------------------------------------------------------------


class ReliabilityPolicy(enum.Enum):
    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2


class HistoryPolicy(enum.Enum):
    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2


class DurabilityPolicy(enum.Enum):
    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2


class QoSProfile:
    def __init__(self, *, history=HistoryPolicy.KEEP_LAST, depth=None,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE):
        if history == HistoryPolicy.KEEP_LAST and depth is None:
            raise ValueError("A QoSProfile with KEEP_LAST needs a depth")  # as rclpy
        self.history, self.depth = history, depth
        self.reliability, self.durability = reliability, durability


def _as_profile(qos):
    if isinstance(qos, int):
        return QoSProfile(depth=qos)
    if not isinstance(qos, QoSProfile):
        raise TypeError("qos_profile must be a QoSProfile or an int, got %r" % (qos,))
    return qos


def _compatible(pub, sub):
    return not (sub.reliability == ReliabilityPolicy.RELIABLE
                and pub.reliability == ReliabilityPolicy.BEST_EFFORT)


# -- the graph: every endpoint of every context in this process ---------------------------------

class _Graph:
    def __init__(self):
        self.lock = threading.Lock()
        self.publishers = []
        self.subscriptions = []
        self.inits = []  # domain ids passed to rclpy.init

    def reset(self):
        with self.lock:
            self.publishers, self.subscriptions, self.inits = [], [], []


GRAPH = _Graph()


class Context:
    def __init__(self):
        self._ok = False
        self.domain_id = None
        self.wakeup = threading.Condition()

    def ok(self):
        return self._ok

    def try_shutdown(self):
        self._ok = False

    def shutdown(self):
        if not self._ok:
            raise RuntimeError("Context must be initialized before it can be shutdown")
        self._ok = False


_default_context = Context()


def init(*, args=None, context=None, domain_id=None, signal_handler_options=None):
    context = _default_context if context is None else context
    if context.ok():
        raise RuntimeError("Context.init() must only be called once")
    if domain_id is not None and not (isinstance(domain_id, int) and 0 <= domain_id <= 232):
        raise ValueError("invalid domain id %r" % (domain_id,))
    context.domain_id = 0 if domain_id is None else domain_id
    context._ok = True
    GRAPH.inits.append(context.domain_id)


def _resolve(name, namespace):
    if not name or name.endswith("/") or "//" in name:
        raise ValueError("Invalid topic name %r" % name)
    if name.startswith("/"):
        return name
    return namespace.rstrip("/") + "/" + name


class Publisher:
    def __init__(self, node, msg_type, topic, qos):
        self.node, self.msg_type, self.topic, self.qos = node, msg_type, topic, qos
        self.published = []

    def publish(self, msg):
        if not isinstance(msg, self.msg_type):
            raise TypeError("Expected %s, got %s" % (self.msg_type, type(msg)))
        if not self.node.context.ok():
            raise RuntimeError("publish on a shut down context")
        self.published.append(msg)
        with GRAPH.lock:
            targets = [s for s in GRAPH.subscriptions if s.topic == self.topic
                       and s.msg_type is self.msg_type and not s.destroyed
                       and s.node.context.domain_id == self.node.context.domain_id
                       and _compatible(self.qos, s.qos)]
        for sub in targets:
            sub.deliver(msg)


class Subscription:
    def __init__(self, node, msg_type, topic, callback, qos):
        self.node, self.msg_type, self.topic, self.callback, self.qos = (
            node, msg_type, topic, callback, qos)
        self.queue = collections.deque(maxlen=qos.depth or None)
        self.destroyed = False

    def deliver(self, msg):
        cond = self.node.context.wakeup
        with cond:
            self.queue.append(msg)
            cond.notify_all()


class Node:
    def __init__(self, node_name, *, context=None, namespace=None):
        self.context = _default_context if context is None else context
        if not self.context.ok():
            raise RuntimeError("rclpy.init() has not been called")
        self.name = node_name
        self.namespace = namespace or "/"
        self.publishers, self.subscriptions = [], []

    def get_name(self):
        return self.name

    def create_publisher(self, msg_type, topic, qos_profile):
        pub = Publisher(self, msg_type, _resolve(topic, self.namespace), _as_profile(qos_profile))
        with GRAPH.lock:
            GRAPH.publishers.append(pub)
        self.publishers.append(pub)
        return pub

    def create_subscription(self, msg_type, topic, callback, qos_profile):
        sub = Subscription(self, msg_type, _resolve(topic, self.namespace), callback,
                           _as_profile(qos_profile))
        with GRAPH.lock:
            GRAPH.subscriptions.append(sub)
        self.subscriptions.append(sub)
        return sub

    def destroy_node(self):
        for sub in self.subscriptions:
            sub.destroyed = True


class SingleThreadedExecutor:
    def __init__(self, *, context=None):
        self.context = _default_context if context is None else context
        self.nodes = []
        self.is_shutdown = False

    def add_node(self, node):
        self.nodes.append(node)
        return True

    def remove_node(self, node):
        self.nodes.remove(node)

    def _ready(self):
        for node in self.nodes:
            for sub in node.subscriptions:
                if sub.queue and not sub.destroyed:
                    return sub
        return None

    def spin_once(self, timeout_sec=None):
        if self.is_shutdown or not self.context.ok():
            raise RuntimeError("spin_once on a shut down executor/context")
        cond = self.context.wakeup
        with cond:
            sub = self._ready()
            if sub is None:
                cond.wait(timeout_sec)
                sub = self._ready()
            msg = sub.queue.popleft() if sub is not None else None
        if msg is not None:
            sub.callback(msg)

    def shutdown(self, timeout_sec=None):
        self.is_shutdown = True
        return True


# -- installing the modules ---------------------------------------------------------------------

def _module(name, **attrs):
    module = types.ModuleType(name)
    module.__spec__ = importlib.machinery.ModuleSpec(name, None)
    module.__dict__.update(attrs)
    return module


def modules():
    """The fake modules by name."""
    here = sys.modules[__name__]
    rclpy = _module("rclpy", init=init, Context=Context, GRAPH=GRAPH, FAKE=True)
    out = {
        "rclpy": rclpy,
        "rclpy.context": _module("rclpy.context", Context=Context),
        "rclpy.node": _module("rclpy.node", Node=Node),
        "rclpy.executors": _module("rclpy.executors",
                                   SingleThreadedExecutor=SingleThreadedExecutor),
        "rclpy.qos": _module("rclpy.qos", QoSProfile=QoSProfile, HistoryPolicy=HistoryPolicy,
                             ReliabilityPolicy=ReliabilityPolicy,
                             DurabilityPolicy=DurabilityPolicy),
    }
    for package in ("builtin_interfaces", "std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs",
                    "irobot_create_msgs"):
        classes = dict((n, c) for n, c in vars(here).items()
                       if isinstance(c, type) and issubclass(c, _Message) and c is not _Message
                       and c.__module__ == package + ".msg")
        msg = _module(package + ".msg", **classes)
        out[package] = _module(package, msg=msg)
        out[package + ".msg"] = msg
    return out


def install(monkeypatch, without=()):
    """Make ``import rclpy`` (and the message packages) load the fakes; ``without`` names
    packages to leave missing (e.g. ``("irobot_create_msgs",)``)."""
    GRAPH.reset()
    for name, module in modules().items():
        if name.split(".")[0] in without:
            monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError
        else:
            monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.delitem(sys.modules, "hal.ros2.rclpy_transport", raising=False)
