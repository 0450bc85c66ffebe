"""The metrics of :mod:`sim.metrics`, vectorised over robots (numpy), exact along arcs.

:class:`Pieces` is :class:`sim.metrics._Piece` over arrays: the same closed
forms (the distance to the peak along a circle arc is a sinusoid in the
heading, along a segment a quadratic in time), so a crossing between two
decisions is never missed. :class:`BatchMetrics` is :class:`sim.metrics.Metrics`
for N robots: arrival (first time within ``capture_radius``), first goal
crossing (``crossing_radius``), time inside the zone after arrival
(retention) and closest approach. Per piece of motion it does a handful of
whole-array operations; the exact solutions are computed only for the few
robots whose piece can change a metric:

* arrival / crossing / partial time inside: pieces whose lower distance bound
  ``(d0 + d1 - L) / 2`` is inside the radius (the bound of ``sim.metrics``);
* closest approach: pieces that pass their point nearest the peak strictly
  inside (approaching at the start, receding at the end; for pieces turning
  by less than pi that is exactly when the minimum lies inside) and whose
  bound is below the closest end point so far.

The nearest point of a piece that passes it inside is a closed form solved
at once (``|dn - |R||`` on an arc, the line distance on a segment); it also
decides whether a piece really comes within a radius, so only real entries,
partial stays and pieces turning by pi or more are queued, and solved many at a
time (see :class:`BatchMetrics`).

:class:`BatchActionBins` counts decisions and action-0 choices by heading
error, as :class:`sim.metrics.ActionBins`.
"""

import math

import numpy as np

from sim.batch_kernel import world as _loops
from sim.zones import CAPTURE_RADIUS_M, CROSSING_RADIUS_M

__all__ = ["Pieces", "BatchMetrics", "BatchActionBins"]

_TWO_PI = 2.0 * math.pi
_LINE_RADIUS_M = 1e4  # as sim.metrics: flatter arcs are straight segments
# kinds of queued piece (bits): nearest point, crossing entry, zone entry, partial stay
_CLOSEST, _CROSS, _ARRIVE, _PART = 1, 2, 4, 8
_EMPTY = np.zeros(0, dtype=np.int64)
_NO_KINDS = np.zeros(0, dtype=np.int8)


def _peak(peak):
    """``(px, py)``: floats for one peak ``(x, y)``, or arrays for one peak per robot
    (an ``(N, 2)`` array-like)."""
    arr = np.asarray(peak, dtype=np.float64)
    if arr.ndim == 1:
        return float(arr[0]), float(arr[1])
    return np.ascontiguousarray(arr[:, 0]), np.ascontiguousarray(arr[:, 1])


class Pieces:
    """Constant-command pieces of motion (arrays of one length) and their distance to a point.

    ``Pieces(x0, y0, h0, v, w, dt, px, py, x1, y1)``: start pose, command,
    duration (array or scalar), the peak and the end point. Methods return
    arrays; "None" of :class:`sim.metrics._Piece` is NaN here.
    """

    def __init__(self, x0, y0, h0, v, w, dt, px, py, x1, y1):
        n = len(x0)
        self.x0, self.y0, self.h0, self.v, self.w = x0, y0, h0, v, w
        if isinstance(dt, np.ndarray) and dt.shape == (n,) and dt.dtype == np.float64:
            self.dt = dt  # the queue's own column (broadcast_to costs more than the rest)
        else:
            self.dt = np.broadcast_to(np.asarray(dt, dtype=np.float64), (n,))
        self.px, self.py = px, py
        self.x1, self.y1 = x1, y1
        per_robot = isinstance(px, np.ndarray)
        with np.errstate(divide="ignore", invalid="ignore"):
            self.line = (w == 0.0) | (np.abs(v / w) > _LINE_RADIUS_M)
        self.li = self.line.nonzero()[0]
        self.ai = (~self.line).nonzero()[0]
        li, ai = self.li, self.ai
        if len(li):  # d^2(tau) = a2 tau^2 + b1 tau + c0
            h, vv = h0[li], v[li]
            ux, uy = vv * np.cos(h), vv * np.sin(h)
            qx = x0[li] - (px[li] if per_robot else px)
            qy = y0[li] - (py[li] if per_robot else py)
            self.a2 = ux * ux + uy * uy
            self.b1 = 2.0 * (qx * ux + qy * uy)
            self.c0 = qx * qx + qy * qy
        if len(ai):  # d^2(tau) = dn^2 + rr^2 + amp * sin(phi0 + w tau)
            h = h0[ai]
            rr = v[ai] / w[ai]
            cx, cy = x0[ai] - rr * np.sin(h), y0[ai] + rr * np.cos(h)
            dx = cx - (px[ai] if per_robot else px)
            dy = cy - (py[ai] if per_robot else py)
            self.dn = np.hypot(dx, dy)
            self.rr = rr
            self.amp = 2.0 * np.abs(rr) * self.dn
            beta = np.arctan2(dy, dx)
            self.phi0 = h - beta + np.where(rr > 0, 0.0, math.pi)
            self.wa = w[ai]

    # -- arcs ------------------------------------------------------------------------
    def _disc(self, radius):
        """``(start, length)`` of ``{phi: d(phi) <= radius}`` per arc; length NaN: empty."""
        k = radius * radius - self.dn * self.dn - self.rr * self.rr
        with np.errstate(divide="ignore", invalid="ignore"):
            c = k / self.amp
            s = np.arcsin(np.clip(c, -1.0, 1.0))
        start = np.pi - s
        length = np.pi + 2.0 * s
        full = c >= 1.0
        start[full] = 0.0
        length[full] = _TWO_PI
        length[c < -1.0] = np.nan
        zero = self.amp == 0.0
        start[zero] = 0.0
        length[zero] = np.where(k[zero] >= 0.0, _TWO_PI, 0.0)
        return start, length

    def _sweep(self, start, length, need=(True, True)):
        """``(first entry tau or NaN, time inside)`` of each arc's sweep in its periodic set;
        ``need`` says which of the two to compute (the other is None)."""
        w = self.wa
        o = np.where(w > 0.0, np.mod(self.phi0 - start, _TWO_PI),
                     np.mod(start + length - self.phi0, _TWO_PI))
        aw = np.abs(w)
        theta = aw * self.dt[self.ai]
        first = None
        if need[0]:
            gap = _TWO_PI - o
            first = np.where(o <= length, 0.0, np.where(gap <= theta, gap / aw, np.nan))
        if not need[1]:
            return first, None

        def cum(u):
            turns = np.floor(u / _TWO_PI)
            return turns * length + np.minimum(u - turns * _TWO_PI, length)

        return first, (cum(o + theta) - cum(o)) / aw

    # -- segments --------------------------------------------------------------------
    def _line_roots(self, radius):
        """``(lo, hi)`` tau interval within ``radius`` per segment; NaN where none."""
        a, b, c = self.a2, self.b1, self.c0 - radius * radius
        dt = self.dt[self.li]
        with np.errstate(divide="ignore", invalid="ignore"):
            disc = b * b - 4.0 * a * c
            r = np.sqrt(disc)
            lo = np.maximum((-b - r) / (2.0 * a), 0.0)
            hi = np.minimum((-b + r) / (2.0 * a), dt)
        bad = (disc < 0.0) | ~(lo <= hi)
        lo = np.where(bad, np.nan, lo)
        hi = np.where(bad, np.nan, hi)
        still = a == 0.0
        lo[still] = np.where(c[still] <= 0.0, 0.0, np.nan)
        hi[still] = np.where(c[still] <= 0.0, dt[still], np.nan)
        return lo, hi

    # -- questions -------------------------------------------------------------------
    def first_within(self, radius):
        """First ``tau`` in ``[0, dt]`` with distance <= ``radius``; NaN if never."""
        tau = np.full(len(self.x0), np.nan)
        if len(self.li):
            tau[self.li] = self._line_roots(radius)[0]
        if len(self.ai):
            start, length = self._disc(radius)
            first = self._sweep(start, length, (True, False))[0]
            tau[self.ai] = np.where(np.isnan(length), np.nan, first)
        at_start = np.hypot(self.x0 - self.px, self.y0 - self.py) <= radius
        tau[at_start] = 0.0  # decided by the end point itself, not by rounding
        late = np.isnan(tau) & (np.hypot(self.x1 - self.px, self.y1 - self.py) <= radius)
        tau[late] = self.dt[late]  # grazing entry at the very end, lost to rounding
        return tau

    def time_within(self, radius):
        """Time in ``[0, dt]`` spent at distance <= ``radius``."""
        out = np.zeros(len(self.x0))
        if len(self.li):
            lo, hi = self._line_roots(radius)
            out[self.li] = np.where(np.isnan(lo), 0.0, hi - lo)
        if len(self.ai):
            start, length = self._disc(radius)
            inside = self._sweep(start, np.where(np.isnan(length), 0.0, length),
                                 (False, True))[1]
            out[self.ai] = np.where(np.isnan(length), 0.0, inside)
        return out

    def min_distance(self, d0, d1):
        """Minimum distance to the peak along each piece (``d0``, ``d1`` at the ends)."""
        out = np.minimum(d0, d1)
        li, ai = self.li, self.ai
        if len(li):
            a, b, c = self.a2, self.b1, self.c0
            with np.errstate(divide="ignore", invalid="ignore"):
                tau = -b / (2.0 * a)
                inner = (a > 0.0) & (tau > 0.0) & (tau < self.dt[li])
                m = np.sqrt(np.maximum(0.0, c - b * b / (4.0 * a)))
            out[li] = np.where(inner, m, out[li])
        if len(ai):
            first = self._sweep(np.full(len(ai), 1.5 * math.pi), np.zeros(len(ai)),
                                (True, False))[0]
            out[ai] = np.where(np.isnan(first), out[ai], np.abs(self.dn - np.abs(self.rr)))
        return out


class BatchMetrics:
    """:class:`sim.metrics.Metrics` for N robots sharing the radii.

    ``BatchMetrics(peak, x, y, capture_radius, crossing_radius)`` with the
    start positions; ``peak`` one ``(x, y)``, or one per robot (``(N, 2)``); the world calls :meth:`add_motion` for every piece of motion
    (all robots at once) and :meth:`result` gives per-robot values.

    The exact solutions are deferred, as :class:`sim.metrics.Metrics` defers
    the closest approach: each piece only sorts the robots with whole-array
    comparisons (the bound ``lo = (d0 + d1 - L) / 2``), adds whole pieces inside
    the zone to the time inside, and queues the few pieces that need the full
    closed forms of :class:`Pieces` (an entry into the zone or the crossing
    disc, for its time; a partial stay; a turn by pi or more). The queue is
    solved in one vectorised pass when it holds :data:`QUEUE` pieces or two per
    robot, whichever is more, and at :meth:`result` / :meth:`columns`. A robot
    counts as *arrived* for the bookkeeping once one of its pieces certainly
    enters the zone; its arrival time and the time inside during that piece
    come from the queue.
    """

    QUEUE = 4096  # queued pieces (at least; 2 per robot) that trigger a solve (~100 B each)
    _FIELDS = ("id", "t0", "x0", "y0", "h0", "v", "w", "dt", "x1", "y1", "d0", "d1", "full")

    def __init__(self, peak, x, y, capture_radius=CAPTURE_RADIUS_M,
                 crossing_radius=CROSSING_RADIUS_M, t0=0.0):
        self.px, self.py = _peak(peak)
        self.rc = float(capture_radius)
        self.cr = float(crossing_radius)
        d = np.hypot(x - self.px, y - self.py)
        self.n = len(d)
        self.d = d
        self.near = d.copy()
        self.t = t0  # end of the last piece: the engine sets it (retention's denominator)
        self.arrival = np.where(d <= self.rc, t0, np.nan)
        self.crossing = np.where(d <= self.cr, t0, np.nan)
        self.inside = np.zeros(self.n)
        self.arrived = ~np.isnan(self.arrival)  # known to have arrived (time maybe queued)
        self.crossed = ~np.isnan(self.crossing)
        self.all_arrived = np.count_nonzero(self.arrived) == len(self.arrived)
        self.all_crossed = np.count_nonzero(self.crossed) == len(self.crossed)
        self._queue = []  # rows of queued pieces, each with its kinds (bits)
        # False when no piece can turn by pi (the world sets it: |w| dt_max < pi)
        self.may_turn_pi = True
        self._queued = 0
        self.queue_limit = max(self.QUEUE, 2 * self.n)  # queued pieces that trigger a solve
        self._lists = None  # per-robot values as lists, made by result()

    def add_motion(self, t0, x0, y0, h0, v, w, dt, x1, y1, d1, dot0, dot1, idx=None, c0=None,
                   s0=None):
        """Pieces of motion: ``(v, w)`` held ``dt`` from ``(x0, y0, h0)`` at ``t0`` to
        ``(x1, y1)``; ``d1`` their end distances to the peak; ``dot0``, ``dot1`` the
        heading dotted with (position - peak) at the start and end; ``c0``, ``s0``
        optionally ``cos h0``, ``sin h0`` (saves computing them).

        All arrays cover every robot, or the robots ``idx`` (a subset, e.g. the
        pause after a bump); ``dt`` may be a scalar or an array.
        """
        self._lists = None
        if idx is not None and not np.count_nonzero(v) and self._standing(idx, d1):
            return
        if idx is None:
            d0, near, inside = self.d, self.near, self.inside
            arrived, crossed = self.arrived, self.crossed
        else:
            d0, near, inside = self.d[idx], self.near[idx], self.inside[idx]
            arrived, crossed = self.arrived[idx], self.crossed[idx]
        args = (idx, t0, x0, y0, h0, v, w, dt, x1, y1, d0, d1)
        self._unit = (c0, s0)
        forward = v.min(initial=0.0) >= 0.0  # the usual case: no reversing
        turns = self.may_turn_pi and self._turns(w, dt)
        length = v * dt if forward else np.abs(v) * dt
        lo = 0.5 * ((d0 + d1) - length)
        # falls at the start, rises at the end: the piece passes its nearest point inside
        if forward:
            passing = (dot0 <= 0.0) & (dot1 >= 0.0)
        else:
            passing = (v * dot0 <= 0.0) & (v * dot1 >= 0.0)
        cand = lo < near
        cand &= passing
        cand &= length > 0.0
        if turns:
            cand |= (lo < near) & (np.abs(w) * dt >= math.pi) & (length > 0.0)
        if np.count_nonzero(cand):
            self._closest_candidates(cand.nonzero()[0], args, length, near)
        np.minimum(near, d1, out=near)
        zone = lo <= self.rc
        if np.count_nonzero(zone):
            full = lo + length <= self.rc  # wholly inside (a standing piece: when in the zone)
            full &= zone
            cz = None if self.all_crossed else zone & (lo <= self.cr) & ~crossed
            az = None if self.all_arrived else zone & ~arrived
            sure = zone if az is None else zone & arrived
            inside += (full & sure) * dt
            part = (sure & ~full).nonzero()[0]
            k, kinds = self._entering(cz, az, args, passing, crossed, arrived)
            if len(part):
                k = np.concatenate([k, part])
                kinds = np.concatenate([kinds, np.full(len(part), _PART, dtype=np.int8)])
            self._push(kinds, k, args, full)
        if not self.all_arrived:
            arrived |= d1 <= self.rc
        if not self.all_crossed:
            crossed |= d1 <= self.cr
        if idx is None:
            self.d = d1
        else:
            self.d[idx] = d1
            self.near[idx] = near
            self.inside[idx] = inside
            self.arrived[idx] = arrived
            self.crossed[idx] = crossed
        self._after_pieces()

    def _standing(self, idx, d1):
        """Standing pieces of robots ``idx`` (the rest of an interval after a bump) when none
        of them is in the zone: what :meth:`add_motion` would do for them (no nearest point
        inside, no entry, no time inside), in a few operations; False (nothing done) when
        one of them is in the zone."""
        d0 = self.d[idx]
        if np.count_nonzero(0.5 * (d0 + d1) <= self.rc):
            return False
        self.near[idx] = np.minimum(self.near[idx], d1)
        if not self.all_arrived:
            self.arrived[idx] |= d1 <= self.rc
        if not self.all_crossed:
            self.crossed[idx] |= d1 <= self.cr
        self.d[idx] = d1
        self._after_pieces()
        return True

    def _after_pieces(self):
        """The bookkeeping after a call of :meth:`add_motion`: the all-arrived flags, and the
        queue solved when it is full."""
        if not self.all_arrived:
            self.all_arrived = np.count_nonzero(self.arrived) == len(self.arrived)
        if not self.all_crossed:
            self.all_crossed = np.count_nonzero(self.crossed) == len(self.crossed)
        if self._queued >= self.queue_limit:
            self.solve()


    def add_pieces(self, t0, x0, y0, h0, v, w, dt, x1, y1, c1, s1, d1, dot0, dot1, c0, s0):
        """:meth:`add_motion` for every robot on the compiled loop
        (:func:`sim.batch_kernel.world.pieces`), which also writes the end distances ``d1``
        and dots ``dot1`` (from the end headings ``c1``, ``s1``): the same decisions and
        the same queue, in the same order, as the numpy code."""
        self._lists = None
        args = (None, t0, x0, y0, h0, v, w, dt, x1, y1, self.d, d1)
        self._unit = (c0, s0)
        big, enter, kinds, part, full, all_arrived, all_crossed = _loops.pieces(
            self, x0, y0, v, w, dt, x1, y1, c1, s1, d1, dot1, dot0, c0, s0)
        if len(big):
            self._push(np.full(len(big), _CLOSEST, dtype=np.int8), big.copy(), args)
        if len(enter) or len(part):
            k = np.concatenate([enter, part])
            kk = np.concatenate([kinds, np.full(len(part), _PART, dtype=np.int8)])
            self._push(kk, k, args, full)
        self.d = d1
        self.all_arrived = self.all_arrived or all_arrived
        self.all_crossed = self.all_crossed or all_crossed
        if self._queued >= self.queue_limit:
            self.solve()

    def shrink(self, m):
        """Keep robots ``[:m]`` (the batch engine drops robots whose run has ended; their
        results were taken). Solves the queue first."""
        if self._queued or self._queue:
            self.solve()
        for name in ("d", "near", "arrival", "crossing", "inside", "arrived", "crossed"):
            setattr(self, name, getattr(self, name)[:m])
        if isinstance(self.px, np.ndarray):
            self.px, self.py = self.px[:m], self.py[:m]
        if isinstance(self.t, np.ndarray):
            self.t = self.t[:m]
        self.n = m
        self._lists = None
        self.all_arrived = np.count_nonzero(self.arrived) == len(self.arrived)
        self.all_crossed = np.count_nonzero(self.crossed) == len(self.crossed)

    @staticmethod
    def _turns(w, dt):
        """Whether any piece may turn by pi or more (then the sign test is not enough)."""
        top = float(dt.max()) if isinstance(dt, np.ndarray) else dt
        return max(float(w.max(initial=0.0)), -float(w.min(initial=0.0))) * top >= math.pi

    def _entering(self, cz, az, args, passing, crossed, arrived):
        """``(pieces, kinds)`` to queue for a possible entry into the crossing disc (``cz``)
        or the zone (``az``), by the closed-form nearest point of :meth:`_nearest` or the end
        points when the nearest point is not inside the piece (1e-9 m slack; pieces turning
        by pi or more always). Robots that certainly enter (1e-12 m inside) are marked in
        ``crossed`` / ``arrived`` at once: the time is in the queue, later pieces need not be."""
        need = cz if az is None else az if cz is None else cz | az
        k = _EMPTY if need is None else need.nonzero()[0]
        if not len(k):
            return _EMPTY, _NO_KINDS
        idx, t0, x0, y0, h0, v, w, dt, x1, y1, d0, d1 = args
        dtk = dt[k] if isinstance(dt, np.ndarray) else dt
        big = np.abs(w[k]) * dtk >= math.pi
        inner = passing[k] & (v[k] != 0.0) & ~big
        m = np.minimum(d0[k], d1[k])
        j = inner.nonzero()[0]
        if len(j):
            m[j] = np.minimum(m[j], self._nearest(k[j], args))
        kinds = np.zeros(len(k), dtype=np.int8)
        for mask, radius, bit, done in ((cz, self.cr, _CROSS, crossed),
                                        (az, self.rc, _ARRIVE, arrived)):
            if mask is None:
                continue
            mk = mask[k]
            kinds |= (mk & ((m <= radius + 1e-9) | big)).view(np.int8) * np.int8(bit)
            done[k[mk & (m <= radius - 1e-12) & ~big]] = True
        keep = kinds != 0
        return k[keep], kinds[keep]

    def _nearest(self, k, args):
        """Distance from the peak to the circle (or line) of pieces ``k``: their nearest
        point when they pass it inside (:meth:`Pieces.min_distance` without the sweep)."""
        idx, t0, x0, y0, h0, v, w, dt, x1, y1, d0, d1 = args
        vk, wk = v[k], w[k]
        c0, s0 = self._unit
        if c0 is None:
            h = h0[k]
            sh, ch = np.sin(h), np.cos(h)
        else:
            sh, ch = s0[k], c0[k]
        px, py = self.px, self.py
        if isinstance(px, np.ndarray):
            px, py = px[k], py[k]
        qx, qy = x0[k] - px, y0[k] - py
        with np.errstate(divide="ignore", invalid="ignore"):
            rr = vk / wk
            line = (wk == 0.0) | (np.abs(rr) > _LINE_RADIUS_M)
            ax, ay = qx - rr * sh, qy + rr * ch  # arc centre - peak
            arc = np.abs(np.sqrt(ax * ax + ay * ay) - np.abs(rr))
        return np.where(line, np.abs(qx * sh - qy * ch), arc)

    def _closest_candidates(self, k, args, length, near):
        """The nearest points of pieces ``k``, which fall at the start and rise at the end.

        Turning by less than pi, such a piece passes its nearest point inside, so
        the minimum is the closed form of :meth:`Pieces.min_distance` without the
        sweep test: ``|dn - |R||`` on an arc (``dn`` the distance from the arc's
        centre to the peak), the distance to the line on a segment. Pieces that
        turn by pi or more are queued for the full solution.
        """
        idx, t0, x0, y0, h0, v, w, dt, x1, y1, d0, d1 = args
        dtk = dt[k] if isinstance(dt, np.ndarray) else dt
        big = np.abs(w[k]) * dtk >= math.pi
        if np.count_nonzero(big):
            self._push(np.full(int(big.sum()), _CLOSEST, dtype=np.int8), k[big], args)
            k = k[~big]
        near[k] = np.minimum(near[k], self._nearest(k, args))

    def _push(self, kinds, k, args, full=None):
        """Queue pieces ``k`` with their ``kinds`` (bits: closest, cross, arrive, part)."""
        if not len(k):
            return
        idx, t0, x0, y0, h0, v, w, dt, x1, y1, d0, d1 = args
        n = len(k)
        ids = k if idx is None else idx[k]
        t0k = t0[k] if isinstance(t0, np.ndarray) else np.full(n, t0)
        dtk = dt[k] if isinstance(dt, np.ndarray) else np.full(n, dt)
        fk = np.zeros(n, dtype=bool) if full is None else full[k]
        self._queue.append((ids, t0k, x0[k], y0[k], h0[k], v[k], w[k], dtk, x1[k], y1[k],
                            d0[k], d1[k], fk, kinds))
        self._queued += n

    def _take(self):
        """The queue as one dict of arrays (``_FIELDS`` and ``kind``), emptied; or None."""
        rows = self._queue
        self._queue = []
        if not rows:
            return None
        if len(rows) == 1:  # one push since the last solve (the vector environment's step)
            return dict(zip(self._FIELDS + ("kind",), rows[0]))
        return dict(zip(self._FIELDS + ("kind",), (np.concatenate(c) for c in zip(*rows))))

    @classmethod
    def _select(cls, q, bit):
        """The queued pieces of one kind, or None."""
        if not q["any"] & bit:
            return None
        of = q["kind"] & bit
        k = of.nonzero()[0]
        if not len(k):
            return None
        if len(k) == len(of):  # all of them: the arrays as they are
            return dict((f, q[f]) for f in cls._FIELDS)
        return dict((f, q[f][k]) for f in cls._FIELDS)

    def _pieces(self, q):
        px, py = self.px, self.py
        if isinstance(px, np.ndarray):
            px, py = px[q["id"]], py[q["id"]]
        return Pieces(q["x0"], q["y0"], q["h0"], q["v"], q["w"], q["dt"], px, py,
                      q["x1"], q["y1"])

    def _first(self, q, radius):
        """Earliest entry time per robot among the queued pieces (NaN where none)."""
        tau = np.where(q["v"] * q["dt"] != 0.0, self._pieces(q).first_within(radius), 0.0)
        when = np.full(self.n, np.nan)
        hit = ~np.isnan(tau)
        np.fmin.at(when, q["id"][hit], q["t0"][hit] + tau[hit])
        return when

    def solve(self):
        """Solve the queued pieces (closest points, entries, partial stays)."""
        whole = self._take()
        self._queued = 0
        if whole is None:
            return
        whole["any"] = int(np.bitwise_or.reduce(whole["kind"]))  # the kinds queued at all
        q = self._select(whole, _CLOSEST)
        if q is not None:
            m = self._pieces(q).min_distance(q["d0"], q["d1"])
            np.minimum.at(self.near, q["id"], m)
        q = self._select(whole, _CROSS)
        if q is not None:
            when = self._first(q, self.cr)
            new = np.isnan(self.crossing) & ~np.isnan(when)
            self.crossing[new] = when[new]
            self.crossed |= new
            self.all_crossed = np.count_nonzero(self.crossed) == len(self.crossed)
        q = self._select(whole, _ARRIVE)
        if q is not None:
            when = self._first(q, self.rc)
            new = np.isnan(self.arrival) & ~np.isnan(when)
            self.arrival[new] = when[new]
            self.arrived |= new
            self.all_arrived = np.count_nonzero(self.arrived) == len(self.arrived)
            a = self.arrival[q["id"]]
            after = ~np.isnan(a) & (q["t0"] + q["dt"] >= a)  # the arrival piece and later
            gain = np.where(q["full"], q["dt"], 0.0)
            k = (after & ~q["full"]).nonzero()[0]
            if len(k):
                sub = dict((f, q[f][k]) for f in self._FIELDS)
                gain[k] = self._pieces(sub).time_within(self.rc)
            np.add.at(self.inside, q["id"][after], gain[after])
        q = self._select(whole, _PART)
        if q is not None:
            np.add.at(self.inside, q["id"], self._pieces(q).time_within(self.rc))

    def restart(self, idx, x, y, t):
        """Robots ``idx`` start a new run at ``(x, y)`` at time ``t`` (the queue is solved
        first, so nothing pending belongs to their old run): the vector environment."""
        if self._queued:
            self.solve()
        self._lists = None
        px, py = (p if isinstance(p, float) else p[idx] for p in (self.px, self.py))
        d = np.hypot(x - px, y - py)
        self.d[idx] = d
        self.near[idx] = d
        self.arrival[idx] = np.where(d <= self.rc, t, np.nan)
        self.crossing[idx] = np.where(d <= self.cr, t, np.nan)
        self.inside[idx] = 0.0
        self.arrived[idx] = d <= self.rc
        self.crossed[idx] = d <= self.cr
        self.all_arrived = np.count_nonzero(self.arrived) == len(self.arrived)
        self.all_crossed = np.count_nonzero(self.crossed) == len(self.crossed)

    def columns(self):
        """``(arrival_s, crossing_s, closest_m, retention)`` as lists over the robots,
        None for "never" (retention None when never arrived), as :meth:`result`."""
        if self._queued:
            self.solve()
        arrival = self.arrival
        after = self.t - arrival
        with np.errstate(invalid="ignore", divide="ignore"):
            retention = np.where(after > 0.0, np.minimum(1.0, self.inside / after), 1.0)
        never = np.isnan(arrival)

        def listed(values, none):
            out = values.tolist()
            for i in none.nonzero()[0].tolist():
                out[i] = None
            return out

        return (listed(arrival, never), listed(self.crossing, np.isnan(self.crossing)),
                self.near.tolist(), listed(retention, never))

    def result(self, i):
        """``{"arrival_s", "crossing_s", "closest_m", "retention"}`` of robot ``i``."""
        if self._queued:
            self.solve()
        if self._lists is None:
            self._lists = (self.arrival.tolist(), self.crossing.tolist(), self.near.tolist(),
                           self.inside.tolist())
        arrivals, crossings, nears, insides = self._lists
        arrival = arrivals[i]
        crossing = crossings[i]
        retention = None
        if arrival == arrival:  # not NaN
            after = self.t - arrival
            retention = min(1.0, insides[i] / after) if after > 0.0 else 1.0
        return {"arrival_s": None if arrival != arrival else arrival,
                "crossing_s": None if crossing != crossing else crossing,
                "closest_m": nears[i], "retention": retention}


class BatchActionBins:
    """Decisions and action-0 choices per heading-error bin, per robot
    (:class:`sim.metrics.ActionBins`: bin ``i`` covers ``[-180 + i w, -180 + (i+1) w)`` deg)."""

    def __init__(self, n, peak, width_deg=10.0):
        if not (width_deg > 0.0 and (360.0 / width_deg) == int(360.0 / width_deg)):
            raise ValueError("width_deg=%r is invalid: expected a divisor of 360" % (width_deg,))
        self.px, self.py = _peak(peak)
        self.width_deg = float(width_deg)
        self.bins = int(360.0 / width_deg)
        self.n = np.zeros((n, self.bins), dtype=np.int64)
        self.action0 = np.zeros((n, self.bins), dtype=np.int64)
        self._base = np.arange(n, dtype=np.int64) * self.bins

    def shrink(self, m):
        """Count for robots ``[:m]`` only from now on (their counts are kept)."""
        self._base = self._base[:m]
        if isinstance(self.px, np.ndarray):
            self.px, self.py = self.px[:m], self.py[:m]

    def add(self, x, y, heading, action, idx=None):
        """Count one decision per robot (or per robot of ``idx``) at pose ``(x, y, heading)``."""
        px, py = self.px, self.py
        if isinstance(px, np.ndarray) and idx is not None:
            px, py = px[idx], py[idx]
        err = np.degrees(heading - np.arctan2(py - y, px - x))
        err = np.mod(err + 180.0, 360.0) - 180.0
        i = np.minimum(np.floor_divide(err + 180.0, self.width_deg).astype(np.int64),
                       self.bins - 1)
        flat = (self._base if idx is None else self._base[idx]) + i
        self.n.reshape(-1)[flat] += 1
        self.action0.reshape(-1)[flat] += (action == 0)

    def result(self, i):
        n = [int(k) for k in self.n[i]]
        a0 = [int(k) for k in self.action0[i]]
        return {"width_deg": self.width_deg, "n": n, "action0": a0,
                "share": [a / k if k else None for a, k in zip(a0, n)]}
