"""The simulated network between the robots of one room: range, loss, latency; every byte counted.

A robot's team message (:class:`minitaxis.sharing.TeamMessage`) is broadcast
once; each other robot receives its own copy, or not:

============== ======= ===== ===========================================================
setting        default unit  what happens to the copy for one receiver
============== ======= ===== ===========================================================
comm_range_m   10000   m     lost when the receiver's centre is farther than this from
                             the sender's when it is sent (10 km: every robot of a room)
drop_rate      0       -     else lost with this probability, one uniform per copy from
                             the run's ``"comm"`` stream, drawn whatever the rate
latency_s      0       s     else delivered this long after it was sent: at the
                             receiver's first decision at or after that time
============== ======= ===== ===========================================================

The copies of one message are drawn in the receivers' order (robot 1, 2, ...;
the sender left out), the messages of one instant in the senders' order, so
a seed fixes every loss. :attr:`Network.counts` holds ``sent`` (broadcasts),
``bytes`` (their size on the wire, :func:`minitaxis.sharing.wire_size`: what
the same message costs over DDS), ``delivered``, ``dropped`` (lost by
``drop_rate``) and ``out_of_range``. How often a robot sends
(``period_s``) is the team's setting (:data:`minitaxis.sharing.SETTINGS`).
"""

import heapq
import math

from minitaxis.errors import BadParameter
from minitaxis.setting import Setting
from minitaxis.sharing import message_problem, wire_size

__all__ = ["SETTINGS", "NAMES", "Network", "settings"]

SETTINGS = (
    Setting("comm_range_m", 1e4, 0.0, 1e4, "m", "a message reaches the robots within this "
            "distance of its sender (centre to centre, when it is sent)"),
    Setting("drop_rate", 0.0, 0.0, 1.0, "(probability)", "probability that one receiver's "
            "copy of a message is lost"),
    Setting("latency_s", 0.0, 0.0, 3600.0, "s", "a message arrives this long after it was "
            "sent"),
)
NAMES = tuple(s.name for s in SETTINGS)
COUNTS = ("sent", "bytes", "delivered", "dropped", "out_of_range")


def settings(given=None):
    """The network's settings: defaults under ``given`` (checked)."""
    given = dict(given or {})
    for key in given:
        if key not in NAMES:
            raise BadParameter("unknown network setting %r: expected one of %s"
                               % (key, ", ".join(NAMES)))
    return dict((s.name, s.check(given[s.name] if s.name in given else s.default))
                for s in SETTINGS)


class Network:
    """The messages in flight between ``n`` robots (see the module docstring).

    ``Network(n, uniform, comm_range_m=1e4, drop_rate=0.0, latency_s=0.0)``: ``uniform`` a
    zero-argument source of floats in [0, 1) (the run's ``"comm"`` stream).
    """

    def __init__(self, n, uniform, comm_range_m=1e4, drop_rate=0.0, latency_s=0.0):
        self.n = n
        self._uniform = uniform
        self.comm_range_m = float(comm_range_m)
        self.drop_rate = float(drop_rate)
        self.latency_s = float(latency_s)
        self._flight = []  # heap of (arrival, order, receiver, message)
        self._order = 0
        self.counts = dict((k, 0) for k in COUNTS)

    def send(self, sender, msg, t, positions):
        """Broadcast ``msg`` from robot ``sender`` at time ``t``; ``positions`` every robot's
        ``(x, y)`` now. A message that is not a valid team message is refused
        (``BadParameter``): the simulator's robots send only their own."""
        problem = message_problem(msg)
        if problem is not None:
            raise BadParameter("robot %d sent a bad team message: %s" % (sender + 1,
                                                                         problem[1]))
        c = self.counts
        c["sent"] += 1
        c["bytes"] += wire_size(msg)
        sx, sy = positions[sender]
        arrival = t + self.latency_s
        for j in range(self.n):
            if j == sender:
                continue
            x, y = positions[j]
            if math.hypot(x - sx, y - sy) > self.comm_range_m:
                c["out_of_range"] += 1
                continue
            if self._uniform() < self.drop_rate:
                c["dropped"] += 1
                continue
            heapq.heappush(self._flight, (arrival, self._order, j, msg))
            self._order += 1

    def deliver(self, t):
        """The copies that have arrived by ``t``: ``(receiver, message, arrival)`` in arrival
        order (then sending order); each message was checked when it was sent."""
        out = []
        flight = self._flight
        while flight and flight[0][0] <= t + 1e-9:
            arrival, _, j, msg = heapq.heappop(flight)
            out.append((j, msg, arrival))
        self.counts["delivered"] += len(out)
        return out

    def in_flight(self):
        """Copies sent but not yet delivered."""
        return len(self._flight)
