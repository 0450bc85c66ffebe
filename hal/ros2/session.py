"""What a command opens on ROS 2: its specs parsed, its options checked, one shared transport.

Used by :mod:`hal.ros2.plugin` (``run``) and :mod:`hal.ros2.probe` (``probe``),
so neither reaches into the other.

- :func:`drive_namespace`, :func:`sensor_topic`: the ``create3[:NS]`` and
  ``ros:TOPIC`` specs;
- :func:`needs`: the message kinds a command's ``--drive``/``--sensor`` use,
  and those it cannot go without (hazards only with ``--hazards required``),
  which ``--transport auto`` chooses by;
- :func:`shared_transport`: a drive and a sensor opened in one process share
  one transport (one DDS participant or rclpy node); it closes with the last
  of them;
- :func:`note`: a line on stderr, printed once per process (the transport
  ``auto`` chose and why; hazards not read).
"""

import sys
import threading

from minitaxis import limits
from minitaxis.errors import BadParameter, UsageError
from hal.ros2 import contract, names, transport as factory
from hal.ros2 import messages

DRIVE_NAME = "create3"
SENSOR_PREFIX = "ros"
DRIVE_KINDS = (messages.TWIST, messages.ODOMETRY, messages.HAZARDS, messages.BATTERY)
SENSOR_KINDS = (messages.ILLUMINANCE,)


def drive_namespace(spec: str) -> str:
    """``"create3"`` -> ``""``, ``"create3:/robot_1"`` -> ``"/robot_1"``."""
    name, _, ns = spec.partition(":")
    if name.strip().lower() != DRIVE_NAME:
        raise BadParameter("drive %r is not a Create 3: expected create3 or "
                           "create3:NAMESPACE (e.g. create3:/robot_1)" % (spec,))
    return names.namespace(ns.strip())


def sensor_topic(spec: str) -> str:
    """``"ros:/light"`` -> ``"/light"``."""
    prefix, sep, topic = spec.partition(":")
    if prefix.strip().lower() != SENSOR_PREFIX or not sep or not topic.strip():
        raise BadParameter("sensor %r is not a ROS 2 topic: expected ros:TOPIC "
                           "(e.g. ros:/light)" % (spec,))
    return names.topic(topic.strip())


def option(args, name, default):
    """``args.name``, or ``default`` when it is absent or None."""
    value = getattr(args, name, None)
    return default if value is None else value


def usage(fn, *a):
    """``fn(*a)``, with a BadParameter turned into a UsageError (exit status 2)."""
    try:
        return fn(*a)
    except BadParameter as e:
        raise UsageError(str(e)) from e


def _check_seconds(args, name, flag):
    value = getattr(args, name, None)
    if value is not None:
        limits.timeout(value, flag)  # 0 < x <= a day: beyond that a wait is a hang


def hazards(args) -> str:
    """``--hazards`` (``auto`` when the command has no such option)."""
    policy = option(args, "hazards", contract.HAZARDS_AUTO)
    if policy not in contract.HAZARD_POLICIES:
        raise BadParameter("--hazards %r is invalid: expected one of %s"
                           % (policy, ", ".join(contract.HAZARD_POLICIES)))
    return policy


def needs(args) -> tuple[tuple, tuple]:
    """``(kinds used, kinds required)`` by the ``--drive``/``--sensor`` in ``args``."""
    drive = (getattr(args, "drive", None) or "").strip().lower()
    sensors = [(s or "").strip().lower() for s in getattr(args, "sensors", None)
               or [getattr(args, "sensor", None)]]  # ``run``: one spec or two (a pair)
    used = DRIVE_KINDS if drive.startswith(DRIVE_NAME) or not (drive or any(sensors)) else ()
    if any(s.startswith(SENSOR_PREFIX + ":") for s in sensors):
        used = used + SENSOR_KINDS
    required = used
    if hazards(args) != contract.HAZARDS_REQUIRED:
        required = tuple(k for k in used if k != messages.HAZARDS)
    return used, required


_noted = set()


def note(line: str | None, out=None) -> None:
    """Print ``minitaxis: <line>`` on stderr (or ``out``), once per process per line."""
    if not line or line in _noted:
        return
    _noted.add(line)
    print("minitaxis: %s" % line, file=sys.stderr if out is None else out, flush=True)


class _SharedTransport(contract.Transport):
    """A reference to a process-wide transport; ``close()`` releases the reference."""

    def __init__(self, key, inner):
        super().__init__(inner.domain_id)
        self._key = key
        self._inner = inner
        self.name = inner.name
        self.chosen_because = inner.chosen_because
        self._released = False

    def publisher(self, topic, kind, qos):
        return self._inner.publisher(topic, kind, qos)

    def subscribe(self, topic, kind, qos, callback):
        return self._inner.subscribe(topic, kind, qos, callback)

    def unavailable(self, kind):
        return self._inner.unavailable(kind)

    def describe(self):
        return self._inner.describe()

    def close(self):
        with _shared_lock:
            if self._released:
                return
            self._released = True
            entry = _shared[self._key]
            entry[1] -= 1
            if entry[1] > 0:
                return
            del _shared[self._key]
        self._inner.close()


_shared = {}
_shared_lock = threading.Lock()


def shared_transport(args, announce: bool = True) -> contract.Transport:
    """A reference to the transport ``args.transport`` on ``args.domain_id``; ``auto``
    chooses by what ``args``' drive and sensor use, and :func:`note` says what it chose."""
    used, required = needs(args)
    kind = factory.resolve(option(args, "transport", contract.AUTO), used, required)
    domain = names.domain_id(getattr(args, "domain_id", None))
    key = (kind, domain)
    with _shared_lock:
        entry = _shared.get(key)
        if entry is None:
            opened = factory.open_transport(option(args, "transport", contract.AUTO), domain,
                                            used, required)
            entry = _shared[key] = [opened, 0]
        entry[1] += 1
        shared = _SharedTransport(key, entry[0])
    if announce:
        note(factory.choice_line(shared))
    return shared


def transport_for(args, announce: bool = True) -> contract.Transport:
    """The options checked (a bad one is a BadParameter), then :func:`shared_transport`."""
    _check_seconds(args, "odom_timeout", "--odom-timeout")
    _check_seconds(args, "max_reading_age", "--max-reading-age")
    hazards(args)
    names.domain_id(getattr(args, "domain_id", None))  # a bad id is a usage error, not a drive one
    return shared_transport(args, announce)
