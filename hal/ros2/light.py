"""Light readings over ROS 2: a ``sensor_msgs/Illuminance`` subscriber as a sensor port.

``RosLight(transport, "/light").read()`` returns the illuminance of a message
that arrived after the previous ``read()`` returned: it never hands the
learner the same message twice. If none has arrived yet it waits for one, up
to ``max_age_s`` (the first read waits up to ``first_timeout_s``, for
discovery); if none comes, it raises ``StaleReading`` (a ``SensorError``).
Age is measured on this machine's monotonic clock from the arrival, since the
publisher's clock (``header.stamp``) may be set differently.

:class:`LightPublisher` is the other end: it publishes a local sensor's
readings (``minitaxis publish-light``).
"""

import math
import threading
import time

from minitaxis import limits
from minitaxis.errors import BadReading, StaleReading
from minitaxis.ports import Sensor
from hal.ros2 import contract, names
from hal.ros2 import messages

MAX_AGE_S = 1.0  # default: a reading older than this is stale (the twin publishes at 20 Hz)
FIRST_TIMEOUT_S = 5.0  # the first reading may wait for discovery


def _positive(value, name):
    return limits.timeout(value, name)  # 0 < x <= a day


class RosLight(Sensor):
    """Illuminance from a ROS 2 topic: one fresh, unused message per ``read()``."""

    def __init__(self, transport, topic: str = "/light", max_age_s: float = MAX_AGE_S,
                 first_timeout_s: float = FIRST_TIMEOUT_S, owns_transport: bool = False):
        self.topic = names.topic(topic)
        self.max_age_s = _positive(max_age_s, "max_age_s")
        self.first_timeout_s = _positive(first_timeout_s, "first_timeout_s")
        self.transport = transport
        self._owns_transport = owns_transport
        self._cond = threading.Condition()
        self._latest = None
        self._latest_at = None
        self._received = 0
        self._used = 0  # value of _received when read() last returned
        self._closed = False
        transport.subscribe(self.topic, messages.ILLUMINANCE, contract.SENSOR, self._on_light)

    def _on_light(self, light):
        with self._cond:
            self._latest = light
            self._latest_at = time.monotonic()
            self._received += 1
            self._cond.notify_all()

    def describe(self) -> str:
        """One line for the run's log."""
        return "sensor_msgs/Illuminance on %s over %s (max age %g s)" % (
            self.topic, self.transport.describe(), self.max_age_s)

    @property
    def received(self) -> int:
        """How many messages have arrived."""
        return self._received

    def read(self) -> float:
        """The illuminance of the newest unused message; waits up to ``max_age_s`` for one."""
        start = time.monotonic()
        wait = self.max_age_s if self._used else max(self.max_age_s, self.first_timeout_s)
        deadline = start + wait
        with self._cond:
            while True:
                now = time.monotonic()
                if self._received > self._used and now - self._latest_at <= self.max_age_s:
                    break
                if now >= deadline:
                    raise StaleReading(self._stale_message(now, now - start))
                self._cond.wait(deadline - now)
            light = self._latest
            self._used = self._received
        problem = messages.light_problem(light)
        if problem is not None:
            raise BadReading("%s on %s" % (problem, self.topic))
        return light.lux

    def _stale_message(self, now, waited):
        if self._latest is None:
            return ("no sensor_msgs/Illuminance on %s within %.1f s over %s: is "
                    "`minitaxis publish-light --topic %s` (or the twin) running on the same "
                    "domain id and middleware?"
                    % (self.topic, waited, self.transport.describe(), self.topic))
        return ("the newest reading on %s is %.2f s old (max age %.2f s) and no newer one "
                "came: the publisher stopped or is slower than the decision interval "
                "(raise --max-reading-age, or its --rate)"
                % (self.topic, now - self._latest_at, self.max_age_s))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._owns_transport:
            self.transport.close()


class LightPublisher:
    """Publishes readings as ``sensor_msgs/Illuminance`` on ``topic`` (best effort)."""

    def __init__(self, transport, topic: str = "/light"):
        self.topic = names.topic(topic)
        self.transport = transport
        self._publisher = transport.publisher(self.topic, messages.ILLUMINANCE, contract.SENSOR)
        self.published = 0

    def publish(self, lux: float, variance: float = 0.0, stamp: float | None = None) -> None:
        """Publish one reading (``stamp`` defaults to now)."""
        lux = float(lux)
        if not math.isfinite(lux):
            raise BadReading("reading %r is not a finite number; not published" % (lux,))
        self._publisher.publish(messages.Light(messages.now_stamp() if stamp is None else stamp,
                                             lux, float(variance)))
        self.published += 1
