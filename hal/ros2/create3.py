"""The iRobot Create 3 as a drive, a pose source and a hazard source, over ROS 2.

========================= ===================================================
port                      how
========================= ===================================================
``command(v, w)``         clipped to the robot's limits (``minitaxis.robot``),
                          published on ``<ns>/cmd_vel`` at once and then
                          republished by a keep-alive thread at
                          ``keepalive_hz`` (20 Hz) until the next command or
                          ``stop()``, so a decision interval longer than the
                          robot's 0.5 s watchdog does not stop it
``stop()``                zero velocity, published ``STOP_REPEATS`` times (to
                          survive a lost message); halts the keep-alive
``pose()``                ``(x, y, heading)`` of the newest ``<ns>/odom``
``hazard()``              ``"bump"``, ``"cliff"``, ``"wheel_drop"`` while the
                          newest ``<ns>/hazard_detection`` lists one, else None
                          (always None when the transport cannot carry hazards:
                          ``hazards_missing`` says why; ``hazards="required"``
                          refuses instead); raises ``DriveError`` once odometry
                          has stopped
``battery()``             newest ``<ns>/battery_state`` or None
========================= ===================================================

If publishing fails in the keep-alive thread (the middleware or network
failed), the thread ends and the robot's watchdog stops it; the failure is
kept, and the next ``command()`` or ``hazard()`` raises ``DriveError`` naming
it, so a run does not go on learning from a robot that no longer moves. A
publish that fails in ``command()`` itself raises ``DriveError`` at once.

Every message is checked where it arrives (:func:`hal.ros2.messages.odom_problem`
and its siblings): odometry with a NaN, an infinity or an absurd coordinate,
a battery state outside its range or a hazard code that is not one is never
stored; the first such message makes every later call (``pose()``,
``hazard()``, ``command()``, ``battery()``) raise ``DriveError`` naming the
field, the value and the topic, so a run ends with one line (exit status 1)
and no row of the log ever holds it.

If the process dies, nothing republishes: the robot's own watchdog stops the
wheels 0.5 s after the last command. Construction waits up to
``odom_timeout_s`` for odometry and raises ``DriveError`` saying what to check
(robot off, namespace, domain id, middleware) when none comes.
"""

import collections
import math
import threading
import time

from minitaxis import limits, robot
from minitaxis.errors import BadParameter, DriveError
from minitaxis.ports import Drive
from hal.optional_packages import DrivePackageMissing
from hal.ros2 import contract, names
from hal.ros2 import messages

KEEPALIVE_HZ = 20.0  # >= 10 Hz: 10 messages inside the robot's 0.5 s watchdog
STOP_REPEATS = 3  # zero commands sent by stop()
STOP_SPACING_S = 0.02  # between them, so one lost datagram does not lose all three
ODOM_TIMEOUT_S = 5.0  # the robot publishes odom at 20 Hz (create3_docs, Odometry)
HAZARD_STALE_S = 1.0  # a hazard vector older than this no longer pauses the run
_RATE_WINDOW = 41  # odometry arrivals kept to estimate the rate


def _finite(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise BadParameter("%s=%r is invalid: expected a finite number" % (name, value))
    return float(value)


def what_to_check(transport, namespace: str) -> str:
    """The list of causes when nothing arrives from the robot."""
    shown = namespace or "none"
    return ("check: (1) the robot is on and its ROS 2 application is running; "
            "(2) the namespace (here %s; the robot's is in its web app, Application > "
            "Configuration); (3) the domain id (here %d, from --domain-id or ROS_DOMAIN_ID; "
            "it must equal the robot's ROS_DOMAIN_ID); (4) %s; "
            "(5) the network (same subnet, multicast allowed)"
            % (shown, transport.domain_id, contract.rmw_hint(transport.name)))


NOT_READ = "is not read (the Create 3's own reflexes still act)"


def hazard_policy(transport, hazards: str, topic: str, outcome: str = NOT_READ) -> str | None:
    """None if ``transport`` carries hazards; else, for ``hazards="auto"``, the one line
    saying that ``topic`` ``outcome`` and which package would bring it, or, for
    ``"required"``, DrivePackageMissing."""
    if hazards not in contract.HAZARD_POLICIES:
        raise BadParameter("hazards=%r is invalid: expected one of %s"
                           % (hazards, ", ".join(contract.HAZARD_POLICIES)))
    unavailable = getattr(transport, "unavailable", None)  # duck-typed transports carry all
    why = unavailable(messages.HAZARDS) if unavailable is not None else None
    if why is None:
        return None
    package = messages.ROS_TYPES[messages.HAZARDS][0]
    if hazards == contract.HAZARDS_REQUIRED:
        raise DrivePackageMissing("--hazards required, but %s" % why, package)
    return "hazards: %s %s: %s" % (topic, outcome, why)


class Create3Drive(Drive):
    """A Create 3 behind ``transport`` (see the module docstring)."""

    def __init__(self, transport, namespace: str = "", odom_timeout_s: float = ODOM_TIMEOUT_S,
                 keepalive_hz: float = KEEPALIVE_HZ, owns_transport: bool = False,
                 wait: bool = True, hazards: str = contract.HAZARDS_AUTO):
        self.namespace = names.namespace(namespace)
        self.odom_timeout_s = limits.timeout(odom_timeout_s, "odom_timeout_s")
        hz = _finite(keepalive_hz, "keepalive_hz")
        if not hz >= 10.0:
            raise BadParameter("keepalive_hz=%r is invalid: expected >= 10 Hz (the robot "
                               "stops 0.5 s after the last command)" % (keepalive_hz,))
        self.transport = transport
        self._owns_transport = owns_transport
        self._period = 1.0 / hz
        self._lock = threading.Lock()  # guards the command state and its publication
        self._data = threading.Condition()
        self._linear = 0.0
        self._angular = 0.0
        self._active = False
        self._closed = False
        self._failure = None  # what ended the keep-alive; raised by command() and hazard()
        self.sent = 0  # cmd_vel messages published
        self._odom = None
        self._odom_at = None
        self._odom_times = collections.deque(maxlen=_RATE_WINDOW)
        self._hazards = None
        self._hazards_at = None
        self._battery = None
        self._bad = None  # the first malformed message: every later call is a drive fault
        self.topics = dict((name, names.topic(name, self.namespace))
                           for name in ("cmd_vel", "odom", "hazard_detection", "battery_state"))
        self.hazards_missing = None  # why the hazard topic is not read, or None
        try:
            self._connect(transport, hazards)
            self._stop_event = threading.Event()
            self._thread = threading.Thread(target=self._keepalive, daemon=True,
                                            name="create3-keepalive")
            self._thread.start()
            if wait:
                self.wait_for_odom(self.odom_timeout_s)
        except BaseException:
            self.close()
            raise

    def _connect(self, transport, hazards):
        """The endpoints; the hazard topic only if the transport can carry it (see
        :func:`hazard_policy`)."""
        self._cmd = transport.publisher(self.topics["cmd_vel"], messages.TWIST,
                                        contract.RELIABLE)
        transport.subscribe(self.topics["odom"], messages.ODOMETRY, contract.SENSOR,
                            self._on_odom)
        self.hazards_missing = hazard_policy(transport, hazards, self.topics["hazard_detection"])
        if self.hazards_missing is None:
            transport.subscribe(self.topics["hazard_detection"], messages.HAZARDS,
                                contract.SENSOR, self._on_hazards)
        transport.subscribe(self.topics["battery_state"], messages.BATTERY,
                            contract.SENSOR, self._on_battery)

    def describe(self) -> str:
        """One line for the run's log."""
        return "Create 3 (namespace %s) over %s, keep-alive %.0f Hz%s" % (
            self.namespace or "none", self.transport.describe(), 1.0 / self._period,
            ", hazards not read" if self.hazards_missing else "")

    # -- incoming ---------------------------------------------------------------

    def _refuse(self, topic, problem):
        """A malformed message: kept (the first), raised by every later call as a drive fault."""
        with self._data:
            if self._bad is None:
                self._bad = "%s on %s" % (problem, self.topics[topic])
            self._data.notify_all()

    def _check_data(self):
        bad = self._bad
        if bad is not None:
            raise DriveError("the robot reported a malformed value (%s): another publisher on "
                             "the domain, or a fault of the robot; the run does not log it"
                             % bad)

    def _on_odom(self, odom):
        problem = messages.odom_problem(odom)
        if problem is not None:
            return self._refuse("odom", problem)
        now = time.monotonic()
        with self._data:
            self._odom = odom
            self._odom_at = now
            self._odom_times.append(now)
            self._data.notify_all()

    def _on_hazards(self, hazards):
        problem = messages.hazards_problem(hazards)
        if problem is not None:
            return self._refuse("hazard_detection", problem)
        with self._data:
            self._hazards = hazards
            self._hazards_at = time.monotonic()

    def _on_battery(self, battery):
        problem = messages.battery_problem(battery)
        if problem is not None:
            return self._refuse("battery_state", problem)
        with self._data:
            self._battery = battery

    def wait_for_odom(self, timeout_s: float) -> messages.Odom:
        """The newest odometry, waiting up to ``timeout_s`` for the first; else DriveError."""
        deadline = time.monotonic() + timeout_s
        with self._data:
            while self._odom is None:
                self._check_data()
                left = deadline - time.monotonic()
                if left <= 0:
                    raise DriveError("no odometry on %s within %.1f s over %s; %s"
                                     % (self.topics["odom"], timeout_s, self.transport.describe(),
                                        what_to_check(self.transport, self.namespace)))
                self._data.wait(left)
            return self._odom

    def odometry(self) -> tuple[messages.Odom | None, float | None]:
        """The newest :class:`messages.Odom` and its age in seconds, or ``(None, None)``."""
        with self._data:
            if self._odom is None:
                return None, None
            return self._odom, time.monotonic() - self._odom_at

    def odom_rate(self) -> float | None:
        """Odometry messages per second over the last ones received, or None."""
        with self._data:
            times = list(self._odom_times)
        if len(times) < 2 or times[-1] <= times[0]:
            return None
        return (len(times) - 1) / (times[-1] - times[0])

    def pose(self) -> tuple[float, float, float]:
        """``(x_m, y_m, heading_rad)`` from the newest odometry (checked where it arrived)."""
        self._check_data()
        odom, _ = self.odometry()
        if odom is None:
            raise DriveError("no odometry received yet on %s" % self.topics["odom"])
        return odom.x, odom.y, odom.heading

    def hazard(self) -> str | None:
        """The pausing hazard the robot reports now (``"bump"``, ...), or None.

        Raises ``DriveError`` when odometry has not arrived for ``odom_timeout_s``:
        the robot is gone, and driving on blind would be wrong.
        """
        self._check_keepalive()
        self._check_data()
        now = time.monotonic()
        with self._data:
            odom_at, hazards, hazards_at = self._odom_at, self._hazards, self._hazards_at
        if odom_at is None or now - odom_at > self.odom_timeout_s:
            raise DriveError("odometry on %s stopped %s; %s" % (
                self.topics["odom"],
                "before it started" if odom_at is None else "%.1f s ago" % (now - odom_at),
                what_to_check(self.transport, self.namespace)))
        if hazards is None or now - hazards_at > HAZARD_STALE_S:
            return None
        return messages.pausing_hazard(hazards.types)

    def battery(self) -> messages.Battery | None:
        """The newest :class:`messages.Battery` (only well-formed ones are kept), or None if
        the robot published none."""
        with self._data:
            return self._battery

    # -- outgoing ---------------------------------------------------------------

    def _publish(self, linear, angular):
        self._cmd.publish(messages.Velocity(linear, angular))
        self.sent += 1

    def _check_keepalive(self):
        failure = self._failure
        if failure is not None:
            raise DriveError(
                "the keep-alive failed to republish the command on %s (%s: %s), so the robot "
                "has stopped (its 0.5 s watchdog): check the network and the middleware"
                % (self.topics["cmd_vel"], type(failure).__name__, failure))

    def command(self, linear_m_s: float, angular_rad_s: float) -> None:
        """Drive at ``linear_m_s`` and ``angular_rad_s``, clipped to the robot's limits."""
        linear = robot.clip(_finite(linear_m_s, "linear_m_s"), robot.MAX_LINEAR_M_S)
        angular = robot.clip(_finite(angular_rad_s, "angular_rad_s"), robot.MAX_ANGULAR_RAD_S)
        with self._lock:
            if self._closed:
                raise DriveError("the Create 3 drive is closed")
            self._check_keepalive()
            self._check_data()
            self._linear, self._angular, self._active = linear, angular, True
            try:
                self._publish(linear, angular)
            except Exception as e:
                self._linear = self._angular = 0.0
                self._active = False
                raise DriveError("publishing the command on %s failed (%s: %s): check the "
                                 "network and the middleware"
                                 % (self.topics["cmd_vel"], type(e).__name__, e)) from e

    @property
    def failure(self) -> BaseException | None:
        """The exception that ended the keep-alive, or None while it works."""
        return self._failure

    @property
    def current(self) -> tuple[float, float]:
        """The command being kept alive, ``(linear, angular)``; zeros when stopped."""
        with self._lock:
            return self._linear, self._angular

    def stop(self) -> None:
        """Publish zero velocity several times and halt the keep-alive."""
        with self._lock:
            self._linear = self._angular = 0.0
            self._active = False
            if not hasattr(self, "_cmd"):
                return
            for i in range(STOP_REPEATS):
                if i:
                    time.sleep(STOP_SPACING_S)
                try:
                    self._publish(0.0, 0.0)
                except Exception:  # transport already gone: the robot's watchdog stops it
                    return

    def _keepalive(self):
        deadline = time.monotonic()
        while True:
            deadline += self._period
            delay = deadline - time.monotonic()
            if delay < 0:  # fell behind (a stall): resume the rhythm, no burst
                deadline, delay = time.monotonic(), 0.0
            if self._stop_event.wait(delay):
                return
            with self._lock:
                if self._active and not self._closed:
                    try:
                        self._publish(self._linear, self._angular)
                    except Exception as e:  # kept for command() and hazard() to raise
                        self._failure = e
                        self._linear = self._angular = 0.0
                        self._active = False
                        return

    def close(self) -> None:
        """Stop the robot (if this drive ever moved it), end the keep-alive, close the
        transport if owned."""
        if self._closed:
            return
        if self.sent:
            self.stop()
        with self._lock:
            self._closed = True
        event = getattr(self, "_stop_event", None)
        if event is not None:
            event.set()
            self._thread.join(timeout=2.0)
        if self._owns_transport:
            self.transport.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
