"""What ``minitaxis run`` says about itself on ``/diagnostics``, once a second.

A ``diagnostic_msgs/DiagnosticArray`` built by hand (``diagnostic_updater``
is not on the package index) from what the run has done so far
(:class:`RunMonitor`, fed by the loop's recorder), published by
:class:`DiagnosticsPublisher` on a thread of its own on either transport, and
handed to the run's bag when there is one. One status per part, named
``minitaxis: <part>``; the parts a run does not have (odometry and battery
with ``--drive none``) are left out. Levels, by these thresholds:

============ ======================= ====================== ====================== ===========
status       OK                      WARN                   ERROR                  STALE
============ ======================= ====================== ====================== ===========
sensor       the newest reading is   older than             the sensor failed      no reading
             at most                 ``SENSOR_WARN_         (the run ends; the     yet
             ``SENSOR_WARN_          INTERVALS``            message is the fault)
             INTERVALS`` (2)         intervals (a hazard
             decision intervals old  pause says so)
odometry     the newest message is   older than             older than the drive's none yet
             at most ``ODOM_WARN_S`` ``ODOM_WARN_S``        odometry timeout
             (0.5 s) old (the        (10 messages missed)   (``--odom-timeout``:
             robot sends 20 Hz)                             the run stops)
battery      at least                below                  below                  none
             ``BATTERY_WARN``        ``BATTERY_WARN``       ``BATTERY_ERROR``      received
             (20 %)                                         (10 %)                 yet
controller   deciding                paused by a hazard;    the run ended on a     no decision
                                     or no decision for     fault (the message     yet
                                     ``CONTROLLER_WARN_     says which)
                                     INTERVALS`` (3)
                                     intervals
============ ======================= ====================== ====================== ===========

A run that ends (normally, Ctrl-C, SIGTERM) publishes one last array saying
so: the controller ``OK`` with ``stopped: <reason>``, or ``ERROR`` on a fault.
Each status carries its figures as key-value pairs (reading and its age, the
odometry's age and pose, charge and voltage, decisions, phase, state, action,
reward).
"""

import math
import sys
import threading
import time

from hal.ros2 import contract
from hal.ros2 import messages

PERIOD_S = 1.0  # 1 Hz, as diagnostic_updater's default
FLUSH_S = 1.0  # at the end, the longest wait for subscribers to acknowledge the last status
SENSOR_WARN_INTERVALS = 2.0
ODOM_WARN_S = 0.5
BATTERY_WARN = 0.20
BATTERY_ERROR = 0.10
CONTROLLER_WARN_INTERVALS = 3.0
PHASE_NAMES = {0: "passive", 1: "active"}
PREFIX = "minitaxis: "


def _fmt(value, spec="%.6g"):
    return "" if value is None else spec % value


class RunMonitor:
    """The run's state for the diagnostics, updated by :meth:`decision` (the loop's recorder
    signature, called on the run's thread) and read by :meth:`statuses` (any thread).

    ``drive`` may offer ``odometry() -> (Odom, age_s)``, ``odom_timeout_s`` and
    ``battery() -> Battery or None`` (the Create 3 does); ``clock`` is monotonic seconds.
    """

    def __init__(self, sensor_spec: str, drive_spec: str, interval: float, drive=None,
                 controller: str = "learner", clock=time.monotonic):
        self.sensor_spec = sensor_spec
        self.drive_spec = drive_spec
        self.interval = float(interval)
        self.controller = controller
        self.drive = drive
        self._clock = clock
        self._lock = threading.Lock()
        self._started = clock()
        self._read_at = None  # monotonic time of the newest reading
        self._reading = None
        self._readings = 0
        self._decided_at = None
        self._decision = None  # (phase, state, action, reward)
        self._decisions = 0
        self._hazard = None
        self._end = None  # (level, part, message) once the run has ended

    def decision(self, t, reading, controller, hazard):
        """One recorder call of the loop: a decision, or (``reading`` None) a hazard pause."""
        now = self._clock()
        with self._lock:
            self._decided_at = now
            self._hazard = hazard
            if reading is not None:
                self._read_at = now
                self._reading = reading
                self._readings += 1
                self._decisions += 1
                self._decision = (controller.phase, controller.state, controller.action,
                                  controller.reward)

    def ended(self, reason: str, fault: str | None = None, part: str = "controller") -> None:
        """The run has ended: ``reason`` says how; ``fault`` (a message) makes ``part``
        (``"sensor"`` or ``"controller"``) ERROR."""
        with self._lock:
            if fault is None:
                self._end = (messages.OK, "controller", "stopped: %s" % reason)
            else:
                self._end = (messages.ERROR, part, fault)

    def statuses(self) -> tuple:
        """The statuses now, as :class:`messages.Status` (sensor, odometry, battery, controller)."""
        now = self._clock()
        with self._lock:
            state = dict(read_at=self._read_at, reading=self._reading, readings=self._readings,
                         decided_at=self._decided_at, decision=self._decision,
                         decisions=self._decisions, hazard=self._hazard, end=self._end)
        out = [self._sensor(now, state)]
        drive = self.drive
        if drive is not None and callable(getattr(drive, "odometry", None)):
            out.append(self._odometry(*drive.odometry()))
        if drive is not None and callable(getattr(drive, "battery", None)):
            out.append(self._battery(drive.battery()))
        out.append(self._controller(now, state))
        return tuple(out)

    def array(self) -> messages.Diagnostics:
        """The statuses now as one :class:`messages.Diagnostics` (stamped now)."""
        return messages.Diagnostics(messages.now_stamp(), self.statuses())

    # -- one status each -------------------------------------------------------------------

    def _status(self, level, part, message, hardware_id, pairs):
        return messages.Status(level, PREFIX + part, message, hardware_id,
                             tuple((k, v) for k, v in pairs))

    def _sensor(self, now, s):
        end = s["end"]
        age = None if s["read_at"] is None else now - s["read_at"]
        pairs = [("reading", _fmt(s["reading"], "%r")), ("reading age s", _fmt(age, "%.3f")),
                 ("readings", "%d" % s["readings"]), ("spec", self.sensor_spec)]
        if end is not None and end[1] == "sensor":
            return self._status(messages.ERROR, "sensor", end[2], self.sensor_spec, pairs)
        limit = SENSOR_WARN_INTERVALS * self.interval
        if age is None:
            level, message = messages.STALE, "no reading yet"
        elif age > limit:
            level = messages.WARN
            message = "the newest reading is %.2f s old (over %g intervals of %g s)%s" % (
                age, SENSOR_WARN_INTERVALS, self.interval,
                "; paused by %s" % s["hazard"] if s["hazard"] else "")
        else:
            level, message = messages.OK, "reading"
        return self._status(level, "sensor", message, self.sensor_spec, pairs)

    def _odometry(self, odom, age):
        timeout = getattr(self.drive, "odom_timeout_s", None)
        pairs = [("age s", _fmt(age, "%.3f"))]
        if odom is not None:
            pairs += [("x m", "%.4f" % odom.x), ("y m", "%.4f" % odom.y),
                      ("heading deg", "%.2f" % math.degrees(odom.heading))]
        rate = getattr(self.drive, "odom_rate", None)
        if callable(rate):
            pairs.append(("rate Hz", _fmt(rate(), "%.1f")))
        if odom is None:
            level, message = messages.STALE, "no odometry yet"
        elif timeout is not None and age > timeout:
            level, message = messages.ERROR, "no odometry for %.1f s (timeout %g s)" % (age, timeout)
        elif age > ODOM_WARN_S:
            level, message = messages.WARN, "the newest odometry is %.2f s old" % age
        else:
            level, message = messages.OK, "arriving"
        return self._status(level, "odometry", message, self.drive_spec, pairs)

    def _battery(self, battery):
        if battery is None:
            return self._status(messages.STALE, "battery", "no battery state received yet",
                                self.drive_spec, ())
        share = battery.percentage
        pairs = [("charge %", "%.1f" % (100.0 * share)), ("voltage V", "%.2f" % battery.voltage)]
        if share < BATTERY_ERROR:
            level, message = messages.ERROR, "charge below %g %%" % (100 * BATTERY_ERROR)
        elif share < BATTERY_WARN:
            level, message = messages.WARN, "charge below %g %%" % (100 * BATTERY_WARN)
        else:
            level, message = messages.OK, "charge %.0f %%" % (100.0 * share)
        return self._status(level, "battery", message, self.drive_spec, pairs)

    def _controller(self, now, s):
        decision = s["decision"]
        pairs = [("controller", self.controller), ("decisions", "%d" % s["decisions"]),
                 ("interval s", "%g" % self.interval)]
        if decision is not None:
            phase, state, action, reward = decision
            pairs += [("phase", "%d (%s)" % (phase, PHASE_NAMES.get(phase, "?"))),
                      ("state", "%r" % (state,)), ("action", "%r" % (action,)),
                      ("reward", "%r" % (reward,))]
        pairs.append(("hazard", s["hazard"] or ""))
        end = s["end"]
        if end is not None:
            level = end[0] if end[1] == "controller" else messages.ERROR
            message = end[2] if end[1] == "controller" else "stopped: the %s failed" % end[1]
        elif s["decided_at"] is None:
            level, message = messages.STALE, "no decision yet"
        elif s["hazard"]:
            level, message = messages.WARN, "paused by %s (the drive is stopped)" % s["hazard"]
        elif now - s["decided_at"] > CONTROLLER_WARN_INTERVALS * self.interval:
            level, message = messages.WARN, "no decision for %.1f s" % (now - s["decided_at"])
        else:
            level = messages.OK
            message = "deciding" if decision is None else "phase %d (%s)" % (
                decision[0], PHASE_NAMES.get(decision[0], "?"))
        return self._status(level, "controller", message, self.controller, pairs)


class DiagnosticsPublisher:
    """:meth:`RunMonitor.array` every ``period_s`` on ``transport`` (``/diagnostics``,
    reliable) and to each of ``sinks`` (``sink(diagnostics)``, e.g. the bag), from a thread
    of its own; ``transport`` may be None (the sinks only).

    :meth:`close` stops the thread and sends one last array (the run's end). A publish
    that fails is said once on ``err`` and ends the publishing, never the run.
    """

    def __init__(self, monitor: RunMonitor, transport=None, sinks=(), period_s: float = PERIOD_S,
                 err=None):
        self.monitor = monitor
        self.transport = transport
        self.sinks = list(sinks)
        self.period_s = float(period_s)
        self.err = err
        self.published = 0
        self.failure = None
        self._publisher = None if transport is None else transport.publisher(
            messages.DIAGNOSTICS_TOPIC, messages.DIAGNOSTICS, contract.RELIABLE)
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="minitaxis-diagnostics",
                                        daemon=True)
        self._thread.start()

    def _run(self):
        while True:
            self.send()
            if self.failure is not None or self._stop.wait(self.period_s):
                return

    def send(self) -> None:
        """Publish the statuses now (and hand them to the sinks)."""
        with self._send_lock:
            if self.failure is not None:
                return
            array = self.monitor.array()
            try:
                if self._publisher is not None:
                    self._publisher.publish(array)
                for sink in self.sinks:
                    sink(array)
            except Exception as e:  # the run goes on; its log and drive do not depend on this
                self.failure = e
                print("minitaxis run: diagnostics stopped: publishing on %s failed (%s: %s)"
                      % (messages.DIAGNOSTICS_TOPIC, type(e).__name__, e),
                      file=sys.stderr if self.err is None else self.err, flush=True)
                return
            self.published += 1

    def close(self) -> None:
        """Stop the thread, send the last array, release the transport."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.send()
        flush = getattr(self._publisher, "flush", None)
        if flush is not None and self.failure is None:  # the last status reaches who listens
            try:
                flush(FLUSH_S)
            except Exception:  # the run's end does not depend on it
                pass
        self.sinks = []
        if self.transport is not None:
            self.transport.close()
            self.transport = None
