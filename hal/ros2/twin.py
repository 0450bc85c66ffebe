"""A digital twin: the simulator served as a Create-3-like ROS 2 endpoint.

The twin is what the Create 3 is to the adapter, with the simulator's world
behind it: the same topics, types and QoS, in real time.

=================================== ==================================================
the robot                           the twin
=================================== ==================================================
subscribes ``<ns>/cmd_vel``         the same; each command is clipped to the robot's
                                    limits and held (:class:`sim.world.SimDrive`)
0.5 s watchdog                      :class:`sim.world.World` with
                                    ``watchdog=minitaxis.robot.WATCHDOG_S``: the
                                    command lapses to zero 0.5 s after it arrived
publishes ``<ns>/odom`` at 20 Hz    the world's pose and held velocity, in the
                                    arena's frame (a robot's odom starts at its boot
                                    pose instead)
``<ns>/hazard_detection``           at 20 Hz (if the transport carries it); ``BUMP``
                                    from the moment the body meets
                                    an arena wall until the bump reflex has backed it
                                    off (``REFLEX_SPEED_M_S`` for ``REFLEX_S``; cmd_vel
                                    is ignored meanwhile, as during a robot's reflex)
``<ns>/battery_state``              1 Hz, a constant full battery (it is a twin)
(the Jetson's light sensor)         the room's reading at the sensor's point
                                    (:meth:`sim.rooms.Room.sensor`: lamps, noise,
                                    quantisation, saturation) on ``light_topic`` as
                                    ``sensor_msgs/Illuminance`` at 20 Hz
(two sensors, with ``pair_topics``) the readings of two sensors left and right of
                                    the heading (:class:`sim.stereo.StereoSensor`:
                                    0.14 m out at +-45 deg, the simulator's pair for
                                    a two-sensor controller) on the two topics, left
                                    first, at 20 Hz
=================================== ==================================================

Time is ``time.monotonic()`` (on Linux one clock for every process), world time
is seconds since :meth:`Twin.run` began. ``record`` (a text file) receives a
CSV row per event, ``time,event,linear,angular,x,y,heading``: ``start``,
``cmd`` (the command as received, before clipping), ``ignored`` (a command
during a reflex), ``watchdog`` (stamped with the instant the command lapsed),
``bump``, ``clear`` and ``end``; it is what tests measure the twin by.
"""

import csv
import math
import threading
import time

from minitaxis import seeding
from minitaxis.errors import BadParameter
from minitaxis.robot import WATCHDOG_S
from sim.world import SimDrive, World
from hal.ros2 import contract, names
from hal.ros2.create3 import hazard_policy
from hal.ros2 import messages

ODOM_HZ = 20.0  # the Create 3's odom rate (create3_docs, Odometry)
BATTERY_HZ = 1.0
REFLEX_SPEED_M_S = 0.1  # the twin's bump reflex: back off at this speed ...
REFLEX_S = 0.75  # ... for this long (7.5 cm)
FULL_BATTERY = messages.Battery(None, 1.0, 16.8)  # 4S Li-ion, charged
RECORD_COLUMNS = ("time", "event", "linear", "angular", "x", "y", "heading")


def publish_at_rate(publish, clock, start, duration, stop, rate_hz=ODOM_HZ):
    """Call ``publish(tick)`` at ``rate_hz`` from ``start`` (on ``clock``) until ``duration``
    seconds have passed (None: no end) or ``stop`` (an Event) is set; a loop that falls
    behind keeps the rate and skips the missed ticks (the twins' serving loop)."""
    period = 1.0 / rate_hz
    tick = 0
    while not stop.is_set():
        publish(tick)
        tick += 1
        if duration is not None and clock() - start >= duration:
            break
        delay = start + tick * period - clock()
        if delay < 0:  # fell behind: keep the rate, skip the missed ticks
            tick = int((clock() - start) / period) + 1
            delay = start + tick * period - clock()
        stop.wait(max(delay, 0.0))


class Twin:
    """The scenario ``scen`` served on ``transport`` (see the module docstring).

    ``pose`` is the start ``(x_m, y_m, heading_deg)``; ``arena`` overrides the
    scenario's walls (``(xmin, ymin, xmax, ymax)``; the default keeps them);
    ``pair_topics`` ``(left, right)`` also publishes two sensors' readings.
    """

    def __init__(self, transport, scen, pose: tuple[float, float, float], namespace: str = "",
                 light_topic: str = "/light", seed: int = 0, arena="scenario", record=None,
                 clock=time.monotonic, hazards: str = contract.HAZARDS_AUTO,
                 pair_topics: tuple[str, str] | None = None):
        self.scenario = scen
        self.namespace = names.namespace(namespace)
        self.transport = transport
        self._clock = clock
        x, y, heading_deg = pose
        self.world = World(x, y, math.radians(heading_deg),
                           arena=scen.arena if arena == "scenario" else arena,
                           watchdog=WATCHDOG_S)
        self._drive = SimDrive(self.world)
        self._sensor = scen.sensor(self.world, seeding.stream(seed, "world"))
        self._lock = threading.Lock()
        self._t0 = None
        self._reflex_until = None
        self.commands = 0
        self.ignored = 0
        self.watchdog_stops = 0
        self.bumps = 0
        self._record = csv.writer(record) if record is not None else None
        self._record_file = record
        self.record_error = None  # the OSError that stopped the record, if one did
        if record is not None:
            self._write_record(RECORD_COLUMNS)
        self.topics = dict((name, names.topic(name, self.namespace))
                           for name in ("cmd_vel", "odom", "hazard_detection", "battery_state"))
        self.topics["light"] = names.topic(light_topic)
        self._odom = transport.publisher(self.topics["odom"], messages.ODOMETRY, contract.SENSOR)
        self.hazards_missing = hazard_policy(transport, hazards, self.topics["hazard_detection"],
                                             "is not published (the twin's bump reflex still "
                                             "acts)")
        self._hazards = None if self.hazards_missing else transport.publisher(
            self.topics["hazard_detection"], messages.HAZARDS, contract.SENSOR)
        self._battery = transport.publisher(self.topics["battery_state"], messages.BATTERY,
                                            contract.SENSOR)
        self._light = transport.publisher(self.topics["light"], messages.ILLUMINANCE,
                                          contract.SENSOR)
        self._pair = self._pair_publishers(pair_topics, seed)
        transport.subscribe(self.topics["cmd_vel"], messages.TWIST, contract.RELIABLE,
                            self.receive)

    def _pair_publishers(self, pair_topics, seed):
        """``(StereoSensor, left publisher, right publisher)``, or None without topics."""
        if pair_topics is None:
            return None
        from sim.stereo import StereoSensor

        left, right = (names.topic(t) for t in pair_topics)
        if left == right or self.topics["light"] in (left, right):
            raise BadParameter("pair topics %r: expected two topics of their own, other than "
                             "the light topic %r" % (pair_topics, self.topics["light"]))
        self.topics["left"], self.topics["right"] = left, right
        # a fresh copy of the world stream, as the simulator gives its pair
        pair = StereoSensor(self.world, self.scenario.field, rng=seeding.stream(seed, "world"),
                            model=self.scenario.sensor_model)
        return (pair,) + tuple(self.transport.publisher(t, messages.ILLUMINANCE,
                                                        contract.SENSOR) for t in (left, right))

    # -- state ---------------------------------------------------------------------

    def _log(self, now, event, linear=None, angular=None):
        if self._record is None:
            return
        w = self.world
        self._write_record(("%.6f" % now, event, "" if linear is None else repr(linear),
                            "" if angular is None else repr(angular),
                            repr(w.x), repr(w.y), repr(w.heading)))

    def _write_record(self, row):
        """One row of the record; a write that fails (a full disk) ends the record, kept in
        :attr:`record_error`, and the twin serves on (the robot's side does not depend on it)."""
        try:
            self._record.writerow(row)
            self._record_file.flush()
        except OSError as e:
            self.record_error = e
            self._record = None

    def _advance(self, now):
        """Bring the world to ``now``, running the watchdog and the bump reflex; lock held."""
        if self._t0 is None:
            return
        w = self.world
        t = now - self._t0
        if self._reflex_until is not None:
            end = self._reflex_until
            w.advance(min(t, end))
            w.bumped = False
            if t < end:
                return
            w.v = w.w = 0.0
            w.command_t = end
            w.watchdog = WATCHDOG_S
            self._reflex_until = None
            self._log(self._t0 + end, "clear")
        moving = w.v != 0.0 or w.w != 0.0
        lapse = w.command_t + WATCHDOG_S
        held_v = w.v
        bumps = w.bumps
        w.advance(t)
        if w.bumps > bumps:
            self.bumps += 1
            w.bumped = False
            # the reflex: back away along the heading, against the motion that hit the wall
            w.v = -REFLEX_SPEED_M_S if held_v > 0 else REFLEX_SPEED_M_S
            w.w = 0.0
            w.command_t = w.t
            w.watchdog = None  # the robot's own motion: no cmd_vel watchdog on it
            self._reflex_until = w.t + REFLEX_S
            self._log(now, "bump")
        elif moving and w.v == 0.0 and w.w == 0.0 and lapse <= t:
            self.watchdog_stops += 1
            self._log(self._t0 + lapse, "watchdog")

    def receive(self, velocity: messages.Velocity) -> None:
        """A ``cmd_vel`` message (a :class:`messages.Velocity`) arriving now."""
        now = self._clock()
        with self._lock:
            if self._t0 is None:
                return
            self._advance(now)
            if self._reflex_until is not None:
                self.ignored += 1
                self._log(now, "ignored", velocity.linear, velocity.angular)
                return
            try:
                self._drive.command(velocity.linear, velocity.angular)  # clips, holds
            except ValueError:  # a non-finite command: the robot ignores it too
                self.ignored += 1
                self._log(now, "ignored", velocity.linear, velocity.angular)
                return
            self.commands += 1
            self._log(now, "cmd", velocity.linear, velocity.angular)

    def hazard_types(self) -> tuple[int, ...]:
        """The HazardDetection codes the twin reports now."""
        return (messages.BUMP,) if self._reflex_until is not None else ()

    def state(self) -> dict:
        """A snapshot: ``t``, ``x``, ``y``, ``heading`` (rad), ``v``, ``w``, counters."""
        with self._lock:
            if self._t0 is not None:
                self._advance(self._clock())
            w = self.world
            return {"t": w.t, "x": w.x, "y": w.y, "heading": w.heading, "v": w.v, "w": w.w,
                    "commands": self.commands, "ignored": self.ignored, "bumps": self.bumps,
                    "watchdog_stops": self.watchdog_stops,
                    "hazard": messages.pausing_hazard(self.hazard_types())}

    # -- serving ---------------------------------------------------------------------

    def _publish(self, tick):
        now = self._clock()
        with self._lock:
            self._advance(now)
            w = self.world
            odom = messages.Odom(None, w.x, w.y, w.heading, w.v, w.w)
            reading = self._sensor.read()
            pair = None if self._pair is None else self._pair[0].read_pair()
            hazards = messages.Hazards(None, self.hazard_types())
        self._odom.publish(odom)
        if self._hazards is not None:
            self._hazards.publish(hazards)
        self._light.publish(messages.Light(None, reading, 0.0))
        if pair is not None:
            for publisher, value in zip(self._pair[1:], pair):
                publisher.publish(messages.Light(None, value, 0.0))
        if tick % int(ODOM_HZ / BATTERY_HZ) == 0:
            self._battery.publish(FULL_BATTERY)

    def start(self) -> float:
        """Start world time now (:meth:`run` does it); commands before it are dropped."""
        with self._lock:
            if self._t0 is None:
                self._t0 = self._clock()
                self._log(self._t0, "start")
        return self._t0

    def run(self, duration: float | None = None, stop: threading.Event | None = None) -> None:
        """Serve until ``duration`` seconds have passed or ``stop`` (an Event) is set."""
        stop = threading.Event() if stop is None else stop
        start = self.start()
        try:
            publish_at_rate(self._publish, self._clock, start, duration, stop)
        finally:
            with self._lock:
                self._advance(self._clock())
                self._log(self._clock(), "end")
