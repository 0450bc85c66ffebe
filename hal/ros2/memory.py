"""The ``memory`` transport: ROS 2 topics inside one process, no middleware (for tests).

The analogue of gpiozero's ``MockFactory``: the drive, the light sensor and the
twin run unchanged on it, so their logic (clipping, the keep-alive, stops,
hazards, staleness, the twin's watchdog and reflex) can be tested without DDS,
beside the real-DDS tests. What it keeps of ROS 2:

- delivery only between transports of the same domain id, on the same topic
  and kind, in publication order, on the transport's own thread (one
  dispatcher thread per transport, as a DDS listener or an rclpy executor);
- QoS matching as DDS does it: a best-effort publisher does not reach a
  reliable subscription; a topic carries one kind (a second kind is refused);
- a value must be the kind's named tuple (as rclpy refuses a wrong message type);
- ``without`` names kinds it cannot carry, as the rclpy transport cannot carry
  hazards without ``irobot_create_msgs``: ``unavailable(kind)`` says so and
  ``publisher``/``subscribe`` raise :class:`~hal.optional_packages.DrivePackageMissing`.

:meth:`MemoryTransport.settle` waits until every value published so far has
been handed to the callbacks, so a test can assert without sleeping.
"""

import queue
import sys
import threading

from hal.optional_packages import DrivePackageMissing
from hal.ros2 import contract, names
from hal.ros2 import messages

VALUE_TYPES = {messages.TWIST: messages.Velocity, messages.ODOMETRY: messages.Odom,
               messages.ILLUMINANCE: messages.Light, messages.HAZARDS: messages.Hazards,
               messages.BATTERY: messages.Battery, messages.DIAGNOSTICS: messages.Diagnostics}

_bus_lock = threading.Lock()
_endpoints = []  # (transport, domain, topic, kind) of every open transport
_subscriptions = []  # (transport, domain, topic, qos, callback)


def _reaches(publisher_qos, subscription_qos):
    return not (subscription_qos == contract.RELIABLE and publisher_qos == contract.SENSOR)


class _Publisher:
    def __init__(self, owner, topic, kind, qos):
        self._owner, self.topic, self.kind, self.qos = owner, topic, kind, qos
        self.published = 0

    def publish(self, value):
        if not isinstance(value, VALUE_TYPES[self.kind]):
            raise TypeError("%s carries %s, got %r" % (self.topic,
                                                       VALUE_TYPES[self.kind].__name__, value))
        if self._owner.closed:
            raise RuntimeError("publish on a closed memory transport")
        domain = self._owner.domain_id
        with _bus_lock:
            targets = [(t, cb) for t, d, topic, qos, cb in _subscriptions
                       if d == domain and topic == self.topic and _reaches(self.qos, qos)]
        for target, callback in targets:
            target._inbox.put((callback, value))
        self.published += 1


class MemoryTransport(contract.Transport):
    """A transport whose wire is this process's memory (see the module docstring)."""

    name = contract.MEMORY

    def __init__(self, domain_id: int = 0, without=()):
        super().__init__(names.domain_id(domain_id))
        self.without = tuple(without)
        self.closed = False
        self._inbox = queue.Queue()
        self._thread = threading.Thread(target=self._dispatch, daemon=True,
                                        name="minitaxis-memory")
        self._thread.start()

    def unavailable(self, kind):
        if kind in self.without:
            package = messages.ROS_TYPES[kind][0]
            return ("the memory transport was made without %s (as rclpy without the ROS 2 "
                    "message package %r)" % (kind, package))
        return None

    def _check(self, topic, kind, qos):
        if qos not in contract.QOS_PROFILES:
            raise ValueError("QoS %r is unknown: expected one of %s"
                             % (qos, ", ".join(contract.QOS_PROFILES)))
        why = self.unavailable(kind)
        if why:
            raise DrivePackageMissing(why, messages.ROS_TYPES[kind][0])
        topic = names.topic(topic)
        with _bus_lock:
            if any(d == self.domain_id and t == topic and k != kind
                   for _, d, t, k in _endpoints):
                raise ValueError("topic %r is already used with another type" % topic)
            _endpoints.append((self, self.domain_id, topic, kind))
        return topic

    def publisher(self, topic, kind, qos):
        return _Publisher(self, self._check(topic, kind, qos), kind, qos)

    def subscribe(self, topic, kind, qos, callback):
        entry = (self, self.domain_id, self._check(topic, kind, qos), qos, callback)
        with _bus_lock:
            _subscriptions.append(entry)
        return entry

    def _dispatch(self):
        while True:
            item = self._inbox.get()
            try:
                if item is None:
                    return
                callback, value = item
                if not self.closed:
                    try:
                        callback(value)
                    except Exception as e:  # as the dds transport: never kill the thread
                        print("minitaxis ros2: callback failed: %r" % (e,), file=sys.stderr)
            finally:
                self._inbox.task_done()

    def settle(self) -> None:
        """Return once every value delivered to this transport so far has been handled."""
        self._inbox.join()

    def close(self):
        if self.closed:
            return
        self.closed = True
        with _bus_lock:
            _subscriptions[:] = [s for s in _subscriptions if s[0] is not self]
            _endpoints[:] = [e for e in _endpoints if e[0] is not self]
        self._inbox.put(None)
        self._thread.join(timeout=2.0)
