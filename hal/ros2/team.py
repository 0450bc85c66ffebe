"""Team messages over ROS 2: one robot's side of ``minitaxis run --share TOPIC``.

Every robot of the team publishes its team message (:mod:`minitaxis.sharing`)
on one topic and subscribes to it; the message travels as a
``sensor_msgs/msg/JointState`` (its layout: :func:`minitaxis.sharing.to_wire`),
reliable and transient-local with depth 1 (:data:`hal.ros2.contract.TEAM`), so a
robot that joins late gets every peer's latest message at once. It runs on the
``dds`` and the ``rclpy`` transports alike, and across them.

:class:`TeamLink` is the robot's link: its :class:`~minitaxis.sharing.TeamView`
(behind a lock: the transport's thread fills it, the control loop reads it),
its publisher, and the log lines a team's life needs, each printed once: a
peer that joins, a peer silent for ``team_timeout_s`` that is dropped from the
team while the others go on, the first message dropped for each reason (not a
team message, a NaN, a bad Q-table, an unknown robot, another robot with this
robot's id). :meth:`TeamLink.wrap` makes the controller the loop drives: the
sharing mode's rule around it and, after each decision, its message when one
is due. Messages this robot sent come back to it (DDS delivers a participant's
own samples); the random nonce each message carries tells them apart from a
duplicate id's.
"""

import os
import sys
import threading
import time

from minitaxis import sharing
from minitaxis.errors import BadParameter
from hal.ros2 import contract, messages, names

__all__ = ["TeamLink", "LockedView"]


class LockedView(sharing.TeamView):
    """A :class:`~minitaxis.sharing.TeamView` whose every use holds one lock."""

    def __init__(self, robot, timeout_s, team=None):
        super().__init__(robot, timeout_s, team)
        self.lock = threading.RLock()

    def receive(self, msg, now, checked=False):
        with self.lock:
            return super().receive(msg, now, checked)

    def reject(self, reason, detail):
        with self.lock:
            return super().reject(reason, detail)

    def expire(self, now):
        with self.lock:
            return super().expire(now)

    def peers(self):
        with self.lock:
            return super().peers()

    def team_best(self, own_best):
        with self.lock:
            return super().team_best(own_best)

    def q_tables(self):
        with self.lock:
            return super().q_tables()


class _Member(sharing.TeamController):
    """The controller the loop drives: the mode's rule, then the message when due."""

    def __init__(self, controller, link):
        s = link.settings
        super().__init__(controller, link.mode, link.view, s["merge_every"], s["period_s"])
        self.link = link

    def act(self, reading):
        self.link.expire()
        super().act(reading)
        now = self.link.clock()
        if self.due(now):
            self.link.publish(self.message(messages.now_stamp(), now))


class TeamLink:
    """One robot's team link on ``transport`` (see the module docstring).

    ``TeamLink(transport, topic, robot, mode, settings=None, team=None, err=None,
    clock=time.monotonic)``: ``robot`` this robot's id, ``mode`` a sharing mode other
    than ``none``, ``settings`` the team's (:func:`minitaxis.sharing.settings`), ``team``
    the ids that may send (None: any), ``err`` where the log lines go (stderr).
    """

    def __init__(self, transport, topic, robot, mode, settings=None, team=None, err=None,
                 clock=time.monotonic):
        self.topic = names.topic(topic)
        self.mode = sharing.mode(mode).name
        if self.mode == sharing.NONE:
            raise BadParameter("a team link needs a sharing mode other than none")
        self.settings = sharing.settings(settings)
        self.view = LockedView(robot, self.settings["team_timeout_s"], team)
        self.robot = self.view.robot
        self.clock = clock
        self.err = sys.stderr if err is None else err
        self.nonce = os.urandom(sharing.NONCE_CHARS // 2).hex()
        self.transport = transport
        self.sent = 0
        self.own = 0  # own messages handed back
        self.joined = []  # ids in the order they joined
        self.dropped = []  # ids dropped for silence, in order
        self._noted = 0
        self._lock = threading.Lock()
        self._publisher = transport.publisher(self.topic, messages.TEAM, contract.TEAM)
        transport.subscribe(self.topic, messages.TEAM, contract.TEAM, self._on_message)

    def _say(self, line):
        print("minitaxis run: team: %s" % line, file=self.err, flush=True)

    def _notes(self):
        with self._lock:
            new = self.view.notes[self._noted:]
            self._noted += len(new)
        for note in new:
            self._say(note + " (further ones are counted, not printed)")

    def _on_message(self, joints):
        msg, extra = sharing.from_wire(joints.stamp, joints.frame_id, joints.name,
                                       joints.position, joints.velocity, joints.effort)
        if msg is None:
            self.view.reject(*extra)
        elif extra == self.nonce:
            self.own += 1  # this robot's own message, handed back by DDS
            return
        else:
            with self.view.lock:
                known = msg.robot in self.view.peers()
                kept = self.view.receive(msg, self.clock())
            if kept and not known:
                self.joined.append(msg.robot)
                self._say("%s joined (best reading %g); the team: %s"
                          % (msg.robot, msg.best, ", ".join([self.robot] + self.view.peers())))
        self._notes()

    def publish(self, msg):
        """Send this robot's message ``msg``."""
        self._publisher.publish(messages.Joints(*sharing.to_wire(msg, self.nonce)))
        self.sent += 1

    def expire(self):
        """Drop the peers silent for longer than the timeout, saying so."""
        for robot in self.view.expire(self.clock()):
            self.dropped.append(robot)
            self._say("%s silent for %g s: dropped from the team; going on with %s"
                      % (robot, self.view.timeout_s,
                         ", ".join([self.robot] + self.view.peers())))

    def wrap(self, controller):
        """The controller the loop drives: ``controller`` as this robot of the team."""
        return _Member(controller, self)

    def summary(self):
        """One line: what this robot sent, kept and dropped."""
        rejected = dict((k, v) for k, v in self.view.rejected.items() if v)
        return ("sent %d messages on %s (%s), kept %d from %d robots (%s)%s%s" % (
            self.sent, self.topic, self.mode, self.view.accepted, len(self.joined),
            ", ".join(self.joined) or "none", "; dropped " + ", ".join(
                "%d %s" % (v, k) for k, v in rejected.items()) if rejected else "",
            "; silent and dropped: " + ", ".join(self.dropped) if self.dropped else ""))
