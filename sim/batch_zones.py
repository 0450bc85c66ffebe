"""Decoy zones for the batch engine: :class:`sim.metrics.Decoys` and
:func:`sim.zones.ended_at` over N robots (numpy).

:class:`BatchDecoys` is the world's observer in a room with decoys: it hands
every piece of motion to the target's :class:`sim.batch_metrics.BatchMetrics`
unchanged and, with the distances and heading products worked out for each
decoy's peak, to one more ``BatchMetrics`` per decoy, whose arrival is the
first entry into that decoy's zone (exact along arcs, as the target's).
"""

import numpy as np

from sim.batch_metrics import BatchMetrics
from sim.zones import DECOY, TARGET

__all__ = ["BatchDecoys", "RoomZones", "ended_at_many"]


class BatchDecoys:
    """``BatchDecoys(metrics, decoys, x, y, capture_radius)``: ``metrics`` the target's
    :class:`~sim.batch_metrics.BatchMetrics`, ``decoys`` the other lamps' peaks, ``x``,
    ``y`` the start positions."""

    def __init__(self, metrics, decoys, x, y, capture_radius):
        self.metrics = metrics
        self.px, self.py = metrics.px, metrics.py  # the world measures against the target
        self._each = [BatchMetrics(d, x, y, capture_radius, capture_radius) for d in decoys]

    def add_motion(self, t0, x0, y0, h0, v, w, dt, x1, y1, d1, dot0, dot1, idx=None, c0=None,
                   s0=None):
        self.metrics.add_motion(t0, x0, y0, h0, v, w, dt, x1, y1, d1, dot0, dot1, idx=idx,
                                c0=c0, s0=s0)
        self._decoys(t0, x0, y0, h0, v, w, dt, x1, y1, idx, c0, s0)

    def add_pieces(self, t0, x0, y0, h0, v, w, dt, x1, y1, c1, s1, d1, dot0, dot1, c0, s0):
        """:meth:`add_motion` of every robot with the target's metrics on the compiled
        loop (:meth:`~sim.batch_metrics.BatchMetrics.add_pieces`)."""
        self.metrics.add_pieces(t0, x0, y0, h0, v, w, dt, x1, y1, c1, s1, d1, dot0, dot1,
                                c0, s0)
        self._decoys(t0, x0, y0, h0, v, w, dt, x1, y1, None, c0, s0)

    def _decoys(self, t0, x0, y0, h0, v, w, dt, x1, y1, idx, c0, s0):
        moving = bool(np.any(v))
        if moving:
            c0 = np.cos(h0) if c0 is None else c0
            s0 = np.sin(h0) if s0 is None else s0
            h1 = h0 + w * dt
            c1, s1 = np.cos(h1), np.sin(h1)
        for m in self._each:
            if m.all_arrived:
                continue
            dx0, dy0 = x0 - m.px, y0 - m.py
            dx1, dy1 = x1 - m.px, y1 - m.py
            dd = np.sqrt(dx1 * dx1 + dy1 * dy1)
            if moving:
                e0 = dx0 * c0 + dy0 * s0
                e1 = dx1 * c1 + dy1 * s1
            else:
                e0 = e1 = np.zeros(len(dd))
            m.add_motion(t0, x0, y0, h0, v, w, dt, x1, y1, dd, e0, e1, idx=idx, c0=c0, s0=s0)

    def restart(self, idx, x, y, t):
        """Robots ``idx`` start a new run at ``(x, y)`` at time ``t`` (every decoy's metrics;
        the target's are the caller's)."""
        for m in self._each:
            m.restart(idx, x, y, t)

    def arrivals(self):
        """First entry into any decoy's zone per robot, as a list (None: never)."""
        when = np.full(self.metrics.n, np.nan)
        for m in self._each:
            if m._queued:
                m.solve()
            when = np.fmin(when, m.arrival)
        out = when.tolist()
        return [None if v != v else v for v in out]


def ended_at_many(x, y, target, decoys, radius):
    """:func:`sim.zones.ended_at` for every robot: a list of ``"target"``, ``"decoy"``, None."""
    at_target = np.hypot(x - target[0], y - target[1]) <= radius
    at_decoy = np.zeros(len(at_target), dtype=bool)
    for dx, dy in decoys:
        at_decoy |= np.hypot(x - dx, y - dy) <= radius
    return [TARGET if t else DECOY if d else None
            for t, d in zip(at_target.tolist(), at_decoy.tolist())]


class RoomZones:
    """A room's zones in one batch: :attr:`observer` is what the world tells of every
    motion (the target's metrics, or a :class:`BatchDecoys` over them when the room has
    decoys); :meth:`columns` gives each robot's decoy arrival and where it ended."""

    def __init__(self, metrics, room, x, y):
        self.room = room
        self.decoys = BatchDecoys(metrics, room.decoys, x, y, room.capture_radius) \
            if room.decoys else None
        self.observer = metrics if self.decoys is None else self.decoys

    def columns(self, x, y):
        """``(decoy_arrival_s, ended_at)`` as lists over the robots at final ``x``, ``y``."""
        room = self.room
        arrivals = [None] * len(x) if self.decoys is None else self.decoys.arrivals()
        return arrivals, ended_at_many(x, y, room.peak, room.decoys, room.capture_radius)
