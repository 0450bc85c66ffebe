"""Several digital twins in one room: N Create-3-like endpoints on one simulated world.

``minitaxis twin --robots N --namespace /robot`` serves ``/robot_1`` ..
``/robot_N``: each robot is what :class:`hal.ros2.twin.Twin` is for one (its
``cmd_vel``, clipped and held, the 0.5 s watchdog, ``odom`` and
``hazard_detection`` at 20 Hz, ``battery_state`` at 1 Hz, the bump reflex), and
all of them move on one :class:`sim.swarm_world.SwarmWorld` in real time, so
the robots see each other as obstacles: bodies never overlap, and a robot whose
motion meets another robot bumps as at a wall (``BUMP`` on its hazard topic,
the reflex backing it off, its ``cmd_vel`` ignored meanwhile); the robot it
met reports the bump too and stops, but has no motion of its own to reflex
from. Each robot's reading is published under its own namespace,
``/robot_k/light`` (``minitaxis run --sensor ros:/robot_k/light``), from the
room's sensor model on that robot's own noise stream.

``record`` receives one CSV row per event, :data:`RECORD_COLUMNS`: the
single twin's columns with the robot's namespace first (``start``, ``cmd``,
``ignored``, ``watchdog``, ``bump``, ``clear``, ``end``).
"""

import csv
import math
import threading
import time

from minitaxis import seeding
from minitaxis.errors import BadParameter
from minitaxis.robot import WATCHDOG_S
from sim.swarm_world import SwarmWorld
from hal.ros2 import contract, messages, names
from hal.ros2.create3 import hazard_policy
from hal.ros2.twin import (BATTERY_HZ, FULL_BATTERY, ODOM_HZ, REFLEX_S, REFLEX_SPEED_M_S,
                           publish_at_rate)

__all__ = ["SwarmTwin", "RECORD_COLUMNS", "namespaces"]

RECORD_COLUMNS = ("robot", "time", "event", "linear", "angular", "x", "y", "heading")


def namespaces(prefix, n):
    """``/robot_1`` .. ``/robot_N`` for prefix ``/robot``."""
    base = names.namespace(prefix)
    if not base:
        raise BadParameter("--namespace is empty: several robots need a prefix such as "
                                 "/robot (served as /robot_1, /robot_2, ...)")
    return [names.namespace("%s_%d" % (base, i + 1)) for i in range(n)]


class _Robot:
    """One robot's endpoint: its topics, publishers, counters and reflex."""

    def __init__(self, index, namespace):
        self.index = index
        self.namespace = namespace
        self.topics = dict((t, names.topic(t, namespace)) for t in
                           ("cmd_vel", "odom", "hazard_detection", "battery_state", "light"))
        self.reflex_until = None
        self.commands = 0
        self.ignored = 0
        self.watchdog_stops = 0
        self.bumps = 0
        self.publishers = {}


class SwarmTwin:
    """``room`` served for ``len(poses)`` robots on ``transport`` (see the module docstring).

    ``SwarmTwin(transport, room, poses, prefix="/robot", seed=0, record=None,
    clock=time.monotonic, hazards="auto")``: ``poses`` one ``(x_m, y_m, heading_deg)`` per
    robot, bodies apart.
    """

    def __init__(self, transport, room, poses, prefix="/robot", seed=0, record=None,
                 clock=time.monotonic, hazards=contract.HAZARDS_AUTO):
        self.room = room
        self.transport = transport
        self._clock = clock
        self.robots = [_Robot(i, ns) for i, ns in enumerate(namespaces(prefix, len(poses)))]
        rngs = [seeding.robot_stream(seed, "world", i) for i in range(len(poses))]
        self.world = SwarmWorld(room, poses, rngs, watchdog=WATCHDOG_S)
        self._lock = threading.Lock()
        self._t0 = None
        self._record = csv.writer(record) if record is not None else None
        self._record_file = record
        self.record_error = None
        if record is not None:
            self._write(RECORD_COLUMNS)
        self.hazards_missing = hazard_policy(transport, hazards, self.robots[0].topics[
            "hazard_detection"], "is not published for any robot (the twins' bump reflexes "
                                 "still act)")
        for r in self.robots:
            pub = r.publishers
            pub["odom"] = transport.publisher(r.topics["odom"], messages.ODOMETRY, contract.SENSOR)
            if not self.hazards_missing:
                pub["hazards"] = transport.publisher(r.topics["hazard_detection"],
                                                     messages.HAZARDS, contract.SENSOR)
            pub["battery"] = transport.publisher(r.topics["battery_state"], messages.BATTERY,
                                                 contract.SENSOR)
            pub["light"] = transport.publisher(r.topics["light"], messages.ILLUMINANCE,
                                               contract.SENSOR)
            transport.subscribe(r.topics["cmd_vel"], messages.TWIST, contract.RELIABLE,
                                lambda v, r=r: self.receive(r.index, v))

    # -- the record ---------------------------------------------------------------------
    def _write(self, row):
        try:
            self._record.writerow(row)
            self._record_file.flush()
        except OSError as e:
            self.record_error = e
            self._record = None

    def _log(self, i, now, event, linear=None, angular=None):
        if self._record is None:
            return
        w = self.world.worlds[i]
        self._write((self.robots[i].namespace, "%.6f" % now, event,
                     "" if linear is None else repr(linear),
                     "" if angular is None else repr(angular), repr(w.x), repr(w.y),
                     repr(w.heading)))

    # -- the world in real time ---------------------------------------------------------
    def _advance(self, now):
        """Bring the world to ``now``: reflexes that end, watchdogs, new contacts; lock held."""
        if self._t0 is None:
            return
        t = now - self._t0
        while True:
            ends = [(r.reflex_until, r.index) for r in self.robots
                    if r.reflex_until is not None and r.reflex_until <= t]
            if not ends:
                break
            end, i = min(ends)
            self._step(end)
            self._clear(i, end)
        self._step(t)

    def _step(self, t):
        world = self.world
        before = [(w.v != 0.0 or w.w != 0.0, w.command_t, w.v, world.bumps(i))
                  for i, w in enumerate(world.worlds)]
        world.advance(t)
        for i, (moving, given, held_v, bumps) in enumerate(before):
            w, r = world.worlds[i], self.robots[i]
            if world.bumps(i) > bumps:
                world.hazard(i)  # the twin's own bookkeeping; the robot learns of it by BUMP
                r.bumps += 1
                self._log(i, self._t0 + t, "bump")
                if held_v != 0.0 and r.reflex_until is None:  # its own motion hit: back off
                    w.v = -REFLEX_SPEED_M_S if held_v > 0 else REFLEX_SPEED_M_S
                    w.w = 0.0
                    w.command_t = w.t
                    w.watchdog = None
                    r.reflex_until = t + REFLEX_S
                elif r.reflex_until is not None:  # met something while backing off: stop
                    w.v = w.w = 0.0
            elif moving and w.v == 0.0 and w.w == 0.0 and r.reflex_until is None \
                    and given + WATCHDOG_S <= t:
                r.watchdog_stops += 1
                self._log(i, self._t0 + given + WATCHDOG_S, "watchdog")

    def _clear(self, i, end):
        w, r = self.world.worlds[i], self.robots[i]
        w.v = w.w = 0.0
        w.command_t = end
        w.watchdog = WATCHDOG_S
        r.reflex_until = None
        self._log(i, self._t0 + end, "clear")

    def receive(self, i, velocity):
        """A ``cmd_vel`` message for robot ``i`` arriving now."""
        now = self._clock()
        with self._lock:
            if self._t0 is None:
                return
            self._advance(now)
            r = self.robots[i]
            if r.reflex_until is not None:
                r.ignored += 1
                self._log(i, now, "ignored", velocity.linear, velocity.angular)
                return
            try:
                self.world.command(i, velocity.linear, velocity.angular)
            except ValueError:  # a non-finite command: ignored, as the robot does
                r.ignored += 1
                self._log(i, now, "ignored", velocity.linear, velocity.angular)
                return
            r.commands += 1
            self._log(i, now, "cmd", velocity.linear, velocity.angular)

    def state(self):
        """A snapshot per robot: ``namespace``, ``x``, ``y``, ``heading``, ``v``, ``w``,
        counters; and ``t``."""
        with self._lock:
            if self._t0 is not None:
                self._advance(self._clock())
            out = []
            for r, w in zip(self.robots, self.world.worlds):
                out.append({"namespace": r.namespace, "x": w.x, "y": w.y, "heading": w.heading,
                            "v": w.v, "w": w.w, "commands": r.commands, "ignored": r.ignored,
                            "bumps": r.bumps, "watchdog_stops": r.watchdog_stops,
                            "contacts": self.world.contacts[r.index]})
            return {"t": self.world.t, "robots": out}

    # -- serving ---------------------------------------------------------------------------
    def _publish(self, tick):
        now = self._clock()
        with self._lock:
            self._advance(now)
            out = []
            for r, w in zip(self.robots, self.world.worlds):
                hazards = (messages.BUMP,) if r.reflex_until is not None else ()
                out.append((r, messages.Odom(None, w.x, w.y, w.heading, w.v, w.w),
                            self.world.read(r.index), messages.Hazards(None, hazards)))
        for r, odom, reading, hazards in out:
            r.publishers["odom"].publish(odom)
            if "hazards" in r.publishers:
                r.publishers["hazards"].publish(hazards)
            r.publishers["light"].publish(messages.Light(None, reading, 0.0))
            if tick % int(ODOM_HZ / BATTERY_HZ) == 0:
                r.publishers["battery"].publish(FULL_BATTERY)

    def start(self):
        """Start world time now (commands before it are dropped)."""
        with self._lock:
            if self._t0 is None:
                self._t0 = self._clock()
                for i in range(len(self.robots)):
                    self._log(i, self._t0, "start")
        return self._t0

    def run(self, duration=None, stop=None):
        """Serve until ``duration`` seconds have passed or ``stop`` (an Event) is set."""
        stop = threading.Event() if stop is None else stop
        start = self.start()
        try:
            publish_at_rate(self._publish, self._clock, start, duration, stop)
        finally:
            with self._lock:
                self._advance(self._clock())
                for i in range(len(self.robots)):
                    self._log(i, self._clock(), "end")
