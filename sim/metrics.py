"""The metrics of the thesis's study (its section 5.1), computed exactly along the path.

=============== ====================================================================
metric          definition
=============== ====================================================================
arrival_s       first time the robot centre is within ``capture_radius`` (1.0 m) of
                the peak (the target lamp's); None when it never is ("not reached",
                never a number)
decoy_arrival_s first time within ``capture_radius`` of any other lamp (a decoy,
                :class:`Decoys`); None when never (or the room has no decoy)
ended_at        where the run ended: ``"target"`` when the final position is in the
                target's zone, else ``"decoy"`` in a decoy's, else None
                (:func:`sim.zones.ended_at`)
crossing_s      first time within ``crossing_radius`` (0.1 m); None when never
retention       share of the time after arrival spent inside the capture zone
                (0..1); None when never arrived (1.0 if it arrived at the very end)
closest_m       minimum distance to the peak over the whole run
action bins     per heading-error bin (heading minus bearing to the peak, deg), the
                number of decisions and how many chose action 0 (:class:`ActionBins`)
=============== ====================================================================

Resolution: nothing is sampled. Between decisions the robot holds a constant
command, so it moves along a circle arc (or a straight segment, or stays put);
:class:`Metrics` receives every such piece from the world
(``observer.add_motion(...)``) and solves each question in closed form on it: the
distance to the peak along an arc is ``d^2 = |D|^2 + R^2 + 2R|D| sin(phi - b)``
(``D`` the arc centre minus the peak, ``R`` the signed radius), so the first
entry into a disc, the time inside it and the minimum are found from the
angular interval where ``sin`` is below a bound. A crossing that happens
between two decisions is therefore never missed. Arcs with radius above
10 km are treated as straight segments (error below 1e-6 m). A cheap bound
(``(d0 + d1 - L)/2 <= d <= (d0 + d1 + L)/2`` on a path of length ``L``) skips
the exact work on pieces that cannot matter.

:func:`from_trace` computes the same metrics from trace rows (a robot's log,
or a hand-made trace): consecutive poses are joined by straight segments, the
only thing a trace of poses can say. For the simulator's own traces the
difference is the sagitta of each arc, below 1 mm with the default motion.
"""

import math
import statistics

from sim.intervals import wilson_interval
from sim.kinematics import arc
from sim.zones import CAPTURE_RADIUS_M, CROSSING_RADIUS_M, DECOY, ended_at

__all__ = ["Metrics", "Decoys", "ActionBins", "from_trace", "summarize"]

_TWO_PI = 2.0 * math.pi
_LINE_RADIUS_M = 1e4  # arcs flatter than this are treated as straight segments


# -- exact geometry of one piece --------------------------------------------------
class _Piece:
    """Distance to ``(px, py)`` along one constant-command piece of motion."""

    __slots__ = ("x0", "y0", "h0", "v", "w", "dt", "px", "py", "line", "a2", "b1", "c0",
                 "dn", "rr", "amp", "phi0")

    def __init__(self, x0, y0, h0, v, w, dt, px, py):
        self.x0, self.y0, self.h0, self.v, self.w, self.dt = x0, y0, h0, v, w, dt
        self.px, self.py = px, py
        self.line = w == 0.0 or abs(v / w) > _LINE_RADIUS_M
        if self.line:  # d^2(tau) = a2 tau^2 + b1 tau + c0
            ux, uy = v * math.cos(h0), v * math.sin(h0)
            qx, qy = x0 - px, y0 - py
            self.a2 = ux * ux + uy * uy
            self.b1 = 2.0 * (qx * ux + qy * uy)
            self.c0 = qx * qx + qy * qy
        else:  # d^2(tau) = dn^2 + rr^2 + amp * sin(phi0 + w tau)
            rr = v / w
            cx, cy = x0 - rr * math.sin(h0), y0 + rr * math.cos(h0)
            dx, dy = cx - px, cy - py
            self.dn = math.hypot(dx, dy)
            self.rr = rr
            self.amp = 2.0 * abs(rr) * self.dn
            beta = math.atan2(dy, dx)
            self.phi0 = h0 - beta + (0.0 if rr > 0 else math.pi)

    def _disc(self, radius):
        """The angular set ``{phi: d(phi) <= radius}`` as ``(start, length)`` mod 2 pi."""
        k = radius * radius - self.dn * self.dn - self.rr * self.rr
        if self.amp == 0.0:
            return (0.0, _TWO_PI) if k >= 0.0 else (0.0, 0.0)
        c = k / self.amp  # sin(phi) <= c
        if c >= 1.0:
            return 0.0, _TWO_PI
        if c < -1.0:
            return None
        s = math.asin(c)
        return math.pi - s, math.pi + 2.0 * s

    def _sweep(self, start, length):
        """``(first entry tau or None, time inside)`` of the sweep in the periodic set."""
        w = self.w
        if w > 0.0:
            o = (self.phi0 - start) % _TWO_PI
        else:
            o = (start + length - self.phi0) % _TWO_PI
        aw = abs(w)
        theta = aw * self.dt
        if o <= length:
            first = 0.0
        else:
            gap = _TWO_PI - o
            first = gap / aw if gap <= theta else None

        def cum(u):
            turns = math.floor(u / _TWO_PI)
            return turns * length + min(u - turns * _TWO_PI, length)

        return first, (cum(o + theta) - cum(o)) / aw

    def _line_roots(self, radius):
        """The tau interval where the segment is within ``radius``, or None."""
        a, b, c = self.a2, self.b1, self.c0 - radius * radius
        if a == 0.0:
            return (0.0, self.dt) if c <= 0.0 else None
        disc = b * b - 4.0 * a * c
        if disc < 0.0:
            return None
        r = math.sqrt(disc)
        lo, hi = (-b - r) / (2.0 * a), (-b + r) / (2.0 * a)
        lo, hi = max(lo, 0.0), min(hi, self.dt)
        return (lo, hi) if lo <= hi else None

    def first_within(self, radius):
        """First ``tau`` in ``[0, dt]`` with distance <= ``radius``, or None."""
        if math.hypot(self.x0 - self.px, self.y0 - self.py) <= radius:
            return 0.0  # decided by the end point itself, not by rounding in the closed form
        if self.line:
            span = self._line_roots(radius)
            tau = None if span is None else span[0]
        else:
            disc = self._disc(radius)
            tau = None if disc is None else self._sweep(*disc)[0]
        if tau is None:
            x1, y1, _ = arc(self.x0, self.y0, self.h0, self.v, self.w, self.dt)
            if math.hypot(x1 - self.px, y1 - self.py) <= radius:
                tau = self.dt  # grazing entry at the very end, lost to rounding
        return tau

    def time_within(self, radius):
        """Time in ``[0, dt]`` spent at distance <= ``radius``."""
        if self.line:
            span = self._line_roots(radius)
            return 0.0 if span is None else span[1] - span[0]
        disc = self._disc(radius)
        return 0.0 if disc is None else self._sweep(*disc)[1]

    def min_distance(self, d0, d1):
        """Minimum distance to the peak along the piece (``d0``, ``d1`` at its ends)."""
        if self.line:
            a, b = self.a2, self.b1
            if a > 0.0:
                tau = -b / (2.0 * a)
                if 0.0 < tau < self.dt:  # the foot of the perpendicular, evaluated directly
                    x, y, _ = arc(self.x0, self.y0, self.h0, self.v, 0.0, tau)
                    return min(d0, d1, math.hypot(x - self.px, y - self.py))
            return min(d0, d1)
        if self._sweep(1.5 * math.pi, 0.0)[0] is not None:  # passes sin(phi) = -1
            return abs(self.dn - abs(self.rr))
        return min(d0, d1)


# -- the accumulator ------------------------------------------------------------------
class Metrics:
    """Arrival, crossing, retention and closest approach of one run, exactly.

    ``Metrics(peak, start=(x, y), capture_radius=1.0, crossing_radius=0.1)``;
    the world calls :meth:`add_motion` for every piece of motion; :meth:`result`
    gives the metrics as a dict. The closest approach inside a piece is worked
    out lazily: pieces that might hold a minimum below every end point are kept
    (with their lower bound) and solved in :meth:`result`, cheapest first.
    """

    __slots__ = ("px", "py", "capture_radius", "crossing_radius", "arrival", "crossing",
                 "inside", "t", "_d", "_near", "_candidates")

    def __init__(self, peak, start, capture_radius=CAPTURE_RADIUS_M,
                 crossing_radius=CROSSING_RADIUS_M, t0=0.0):
        self.px, self.py = float(peak[0]), float(peak[1])
        self.capture_radius = float(capture_radius)
        self.crossing_radius = float(crossing_radius)
        d = math.hypot(start[0] - self.px, start[1] - self.py)
        self._d = d
        self._near = d  # closest end point so far
        self._candidates = []  # (lower bound, piece args) that may hold a closer point
        self.t = t0
        self.arrival = t0 if d <= self.capture_radius else None
        self.crossing = t0 if d <= self.crossing_radius else None
        self.inside = 0.0  # time inside the capture zone since arrival

    def add_motion(self, t0, x0, y0, h0, v, w, dt, x1, y1):
        """One piece of motion: constant ``(v, w)`` for ``dt`` from ``(x0, y0, h0)`` at ``t0``."""
        d0 = self._d
        d1 = math.hypot(x1 - self.px, y1 - self.py)
        self._d = d1
        self.t = t0 + dt
        length = (v if v > 0.0 else -v) * dt
        lo = 0.5 * (d0 + d1 - length)
        near = self._near
        rc = self.capture_radius
        if length > 0.0 and lo < near:
            self._candidates.append((lo, x0, y0, h0, v, w, dt, d0, d1))
        if d1 < near:
            self._near = d1
        if lo > rc:
            return  # wholly outside the capture zone: only the closest approach can change
        hi = 0.5 * (d0 + d1 + length)
        piece = None
        if self.crossing is None and lo <= self.crossing_radius:
            piece = _Piece(x0, y0, h0, v, w, dt, self.px, self.py)
            tau = piece.first_within(self.crossing_radius) if length > 0.0 else 0.0
            if tau is not None:
                self.crossing = t0 + tau
        if self.arrival is None:
            if piece is None:
                piece = _Piece(x0, y0, h0, v, w, dt, self.px, self.py)
            tau = piece.first_within(rc) if length > 0.0 else 0.0
            if tau is None:
                return
            self.arrival = t0 + tau
        if hi <= rc or length == 0.0:
            self.inside += dt
        else:
            if piece is None:
                piece = _Piece(x0, y0, h0, v, w, dt, self.px, self.py)
            self.inside += piece.time_within(rc)


    @property
    def closest(self):
        """Minimum distance to the peak so far (solves the pending pieces)."""
        best = self._near
        pending = self._candidates
        pending.sort(key=lambda c: c[0])
        for lo, x0, y0, h0, v, w, dt, d0, d1 in pending:
            if lo >= best:
                break
            m = _Piece(x0, y0, h0, v, w, dt, self.px, self.py).min_distance(d0, d1)
            if m < best:
                best = m
        self._near = best
        self._candidates = []
        return best

    def result(self):
        """``{"arrival_s", "crossing_s", "closest_m", "retention"}``."""
        retention = None
        if self.arrival is not None:
            after = self.t - self.arrival
            retention = min(1.0, self.inside / after) if after > 0.0 else 1.0
        return {"arrival_s": self.arrival, "crossing_s": self.crossing,
                "closest_m": self.closest, "retention": retention}


class Decoys:
    """The world's observer in a room with decoys: the target's :class:`Metrics` and the
    first entry into any decoy's zone (:attr:`arrival`), exactly along the path.

    ``Decoys(metrics, decoys, start, capture_radius)``: ``metrics`` the
    target's, ``decoys`` the other lamps' peaks, ``start`` the start ``(x, y)``.
    """

    __slots__ = ("metrics", "_each")

    def __init__(self, metrics, decoys, start, capture_radius=CAPTURE_RADIUS_M):
        self.metrics = metrics
        self._each = [Metrics(d, start, capture_radius, capture_radius) for d in decoys]

    def add_motion(self, t0, x0, y0, h0, v, w, dt, x1, y1):
        self.metrics.add_motion(t0, x0, y0, h0, v, w, dt, x1, y1)
        for m in self._each:
            if m.arrival is None:
                m.add_motion(t0, x0, y0, h0, v, w, dt, x1, y1)

    @property
    def arrival(self):
        """First entry into any decoy's zone, s, or None."""
        times = [m.arrival for m in self._each if m.arrival is not None]
        return min(times) if times else None


class ActionBins:
    """Loop recorder: decisions and action-0 choices per heading-error bin.

    ``ActionBins(pose, peak, width_deg=10.0)``: ``pose`` a pose port. Bin ``i``
    covers heading errors ``[-180 + i*width, -180 + (i+1)*width)`` degrees.
    """

    def __init__(self, pose, peak, width_deg=10.0):
        if not (width_deg > 0.0 and (360.0 / width_deg) == int(360.0 / width_deg)):
            raise ValueError("width_deg=%r is invalid: expected a divisor of 360" % (width_deg,))
        self.pose = pose
        self.px, self.py = float(peak[0]), float(peak[1])
        self.width_deg = float(width_deg)
        self.n = [0] * int(360.0 / width_deg)
        self.action0 = [0] * len(self.n)

    def __call__(self, t, reading, controller, hazard):
        if reading is None:
            return
        action = getattr(controller, "action", None)
        if action is None:
            return
        x, y, h = self.pose.pose()
        self.add(x, y, h, action)

    def add(self, x, y, heading_rad, action):
        """Count one decision taken at pose ``(x, y, heading_rad)``."""
        err = math.degrees(heading_rad - math.atan2(self.py - y, self.px - x))
        err = (err + 180.0) % 360.0 - 180.0
        i = min(int((err + 180.0) // self.width_deg), len(self.n) - 1)
        self.n[i] += 1
        if action == 0:
            self.action0[i] += 1

    def result(self):
        """``{"width_deg", "n", "action0", "share"}`` (share None for empty bins)."""
        return {"width_deg": self.width_deg, "n": list(self.n), "action0": list(self.action0),
                "share": [a / n if n else None for a, n in zip(self.action0, self.n)]}


def _cell(row, name):
    v = row[name] if isinstance(row, dict) else row[_COLUMN_INDEX[name]]
    if v is None or v == "":
        return None
    return float(v) if name != "hazard" else v


_COLUMN_INDEX = {n: i for i, n in enumerate(("t", "x", "y", "heading", "reading", "phase",
                                               "state", "action", "reward", "hazard"))}


def from_trace(rows, peak, capture_radius=CAPTURE_RADIUS_M, crossing_radius=CROSSING_RADIUS_M,
               duration=None, width_deg=10.0, decoys=()):
    """Metrics and action bins from trace rows (dicts or sequences in ``COLUMNS`` order).

    Values may be numbers or CSV strings. Poses are joined by straight segments;
    the last pose is held until ``duration`` when given. Rows without a pose are
    skipped. Returns ``metrics`` (as :meth:`Metrics.result`) plus ``action_bins``,
    ``decoy_arrival_s`` (first entry into the zone of any of ``decoys``, the
    other lamps' peaks) and ``ended_at`` (the last pose's zone).
    """
    poses = []
    bins = ActionBins(None, peak, width_deg)
    for row in rows:
        t, x, y = _cell(row, "t"), _cell(row, "x"), _cell(row, "y")
        if t is None or x is None or y is None:
            continue
        poses.append((t, x, y))
        heading, action = _cell(row, "heading"), _cell(row, "action")
        if heading is not None and action is not None and _cell(row, "reading") is not None:
            bins.add(x, y, math.radians(heading), int(action))
    if not poses:
        raise ValueError("trace has no rows with t, x and y: cannot compute metrics")
    t0, x0, y0 = poses[0]
    m = Metrics(peak, (x0, y0), capture_radius, crossing_radius, t0=t0)
    watch = Decoys(m, decoys, (x0, y0), capture_radius)
    for (ta, xa, ya), (tb, xb, yb) in zip(poses, poses[1:]):
        dt = tb - ta
        if dt <= 0.0:
            raise ValueError("trace time goes from %r to %r: expected increasing t" % (ta, tb))
        dist = math.hypot(xb - xa, yb - ya)
        watch.add_motion(ta, xa, ya, math.atan2(yb - ya, xb - xa), dist / dt, 0.0, dt, xb, yb)
    tl, xl, yl = poses[-1]
    if duration is not None and duration > tl:
        watch.add_motion(tl, xl, yl, 0.0, 0.0, 0.0, duration - tl, xl, yl)
    out = m.result()
    out["action_bins"] = bins.result()
    out["decoy_arrival_s"] = watch.arrival
    out["ended_at"] = ended_at(xl, yl, peak, decoys, capture_radius)
    return out


def summarize(results):
    """Summary of a list of run results (dicts with the :meth:`Metrics.result` keys).

    ``runs``, ``reached`` (arrived) with ``reach_ci`` (its Wilson 95 % interval
    as shares, :func:`sim.intervals.wilson_interval`), ``crossed``,
    ``ended_at_decoy`` (runs whose ``ended_at`` is ``"decoy"``); ``arrival_median_s``,
    ``arrival_mean_s``, ``arrival_sd_s`` (sample sd; None below two arrivals)
    over the runs that arrived only (None when none did); ``retention_median``
    over the runs that arrived; ``closest_median_m`` over all runs. Runs that
    never arrived are counted in ``reached``, never averaged. (The comparison's
    :func:`sim.compare.summarize` instead takes the arrival median over all runs,
    ranking those that never arrived last.)
    """
    arrivals = [r["arrival_s"] for r in results if r["arrival_s"] is not None]
    retentions = [r["retention"] for r in results if r["retention"] is not None]
    closest = [r["closest_m"] for r in results]
    return {
        "runs": len(results),
        "reached": len(arrivals),
        "reach_ci": wilson_interval(len(arrivals), len(results)),
        "crossed": sum(1 for r in results if r["crossing_s"] is not None),
        "ended_at_decoy": sum(1 for r in results if r.get("ended_at") == DECOY),
        "arrival_median_s": statistics.median(arrivals) if arrivals else None,
        "arrival_mean_s": statistics.fmean(arrivals) if arrivals else None,
        "arrival_sd_s": statistics.stdev(arrivals) if len(arrivals) > 1 else None,
        "retention_median": statistics.median(retentions) if retentions else None,
        "closest_median_m": statistics.median(closest) if closest else None,
    }


# ----- what the tables' columns mean -------------------------------------------------------

LEGEND_TITLE = "what the columns mean:"
"""The first line of the legend that ends every ``sim`` and ``compare`` table."""

KNOWN_RESULT_SCENARIO = "gaussian-position"
"""The thesis scenario where the thesis's reward rule is known to fail (the study's RQ1)."""

_LEGEND_WIDTH = 100


def legend(scenarios, over_all_runs=False):
    """The lines that end a table of ``scenarios`` (name -> room): one per column (reached,
    arrival, crossed, retention, closest), then, when the position-only Gaussian is among them,
    that the thesis rule failing there is the known result. ``over_all_runs``: the arrival
    median is over all runs, those that never arrived ranked last (``compare``); else over
    the runs that arrived (``sim``)."""
    import textwrap

    zones = set((float(s.capture_radius), float(s.crossing_radius)) for s in scenarios.values())
    if len(zones) == 1:
        ((capture, crossing),) = zones
        capture, crossing = "%g m" % capture, "%g m" % crossing
    else:
        capture = crossing = "the scenario's radius"
    if over_all_runs:
        arrival = ("median time of the first entry into that zone, s, over all runs with its 95 % "
                   "bootstrap interval (a run that never arrived ranks last: n.r. when more "
                   "than half never did)")
        retention = "median over the runs that arrived of the share of the time after arrival"
        closest = "median over the runs of the nearest the robot's centre came to the peak, m"
    else:
        arrival = ("time of the first entry into that zone, s (the summary's median and mean "
                   "are over the runs that arrived)")
        retention = "share of the time after arrival"
        closest = "the nearest the robot's centre came to the peak, m"
    rows = (
        ("reached", "runs that entered the capture zone (%s around the target's peak), n/N "
                    "with its Wilson 95 %% interval" % capture),
        ("arrival", arrival),
        ("crossed", "runs that came within %s of the peak (crossing: the first time, s)"
                    % crossing),
        ("retention", retention + " spent inside the capture zone, %"),
        ("closest", closest),
    )
    lines = [LEGEND_TITLE]
    for name, text in rows:
        lines.extend(textwrap.wrap(text, _LEGEND_WIDTH, initial_indent="  %-10s " % name,
                                   subsequent_indent=" " * 13))
    if KNOWN_RESULT_SCENARIO in scenarios:
        lines.extend(textwrap.wrap(
            "%s: few arrivals for the thesis's reward rule (learner) are the known result, not "
            "a fault: the reading depends on position only and the sensor sits at the robot's "
            "centre, so turning in place changes it only by noise, and the rule's active "
            "reward ignores whether the reading improved (docs/study.md)."
            % KNOWN_RESULT_SCENARIO, _LEGEND_WIDTH, initial_indent="note: ",
            subsequent_indent="      "))
    return lines
