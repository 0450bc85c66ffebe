"""A measured light profile: (distance from the peak, reading) pairs -> a curve.

The curve is a natural cubic spline through the pairs (fitted and evaluated
in pure Python: a single run needs no numpy), continued beyond the last
measured distance ``d_n`` by a Gaussian tail
``y_n * exp(-k (d^2 - d_n^2))`` that meets the spline continuously. By default
``k`` also matches the spline's slope at ``d_n`` (the curve is then smooth
there); when the spline does not fall at ``d_n`` the tail uses ``k = 0.5``
1/m^2, the decay of the thesis's Gaussian. Below the first measured distance
the curve holds the first value.

CSV format (``load_profile``): a header line ``distance_m,reading`` or
``distance_m,reading,sd,n`` (what ``minitaxis profile`` writes), then one
row per distance; ``#`` starts a comment; distances in metres from the
brightest spot, >= 0 and strictly increasing; at least three rows; readings
in any unit, none above the first (the one nearest the peak); ``sd`` the
sample standard deviation of the readings taken there (>= 0, the reading's
unit) and ``n`` how many were taken (an integer >= 1). Without a header the
columns are these, by their count (2, 3 or 4). A UTF-8 byte-order mark (as
spreadsheets save CSV) is accepted; only a regular file of at most
``MAX_PROFILE_BYTES`` is read.

The spread: with an ``sd`` column, :meth:`ProfileCurve.sd_at` interpolates it
linearly in the distance (held at the first and last measured values
outside them): the noise a room's sensor takes with ``noise = "recorded"``
(:mod:`sim.rooms`).

Overshoot rule: the curve never rises above the first reading. A cubic
spline through a flat top (equal readings near the peak, a legitimate
measurement) bulges above it between the points; that bulge is an artefact of
the interpolation, not light, and would put the field's brightest point away
from its peak. So the spline is capped at the first reading (the curve stays
continuous; :attr:`ProfileCurve.overshoot` says by how much the raw spline
rose, 0.0 for a profile that needs no cap, whose curve is then exactly the
spline). Readings so large that the spline's arithmetic overflows are refused,
naming the interval. The project's ``sim/data/example_profile.csv`` is an EXAMPLE, not the thesis's
measurements (which were not published).
"""

import bisect
import math
import os

from minitaxis import files
from minitaxis.errors import BadParameter

__all__ = ["ProfileCurve", "load_profile", "EXAMPLE_PROFILE", "natural_spline"]

EXAMPLE_PROFILE = os.path.join(os.path.dirname(__file__), "data", "example_profile.csv")
DEFAULT_TAIL_DECAY = 0.5  # 1/m^2, the thesis's Gaussian decay (lambda), used when no slope fits
MAX_PROFILE_BYTES = files.MAX_FILE_BYTES  # a profile is a few hundred pairs at most
MAX_PROFILE_POINTS = 2000
"""The most (distance, reading) pairs a profile holds: the one bound of what ``minitaxis
profile`` records (``--distances``) and what the loader reads, so a profile written is a
profile read (2000 rows of ``profile``'s output are about 130 kB, far below
:data:`MAX_PROFILE_BYTES`)."""
COLUMNS = ("distance_m", "reading", "sd", "n")  # the columns a profile may have, in order
MAX_COUNT = 10 ** 9  # readings at one distance (n): more than any recording takes


def natural_spline(xs: list[float], ys: list[float]) -> list[float]:
    """Second derivatives ``M`` of the natural cubic spline through ``(xs, ys)``.

    Solves the tridiagonal system (Thomas algorithm) with ``M[0] = M[-1] = 0``.
    """
    n = len(xs)
    m = [0.0] * n
    if n < 3:
        return m
    h = [xs[i + 1] - xs[i] for i in range(n - 1)]
    # rows i = 1..n-2: h[i-1] M[i-1] + 2 (h[i-1] + h[i]) M[i] + h[i] M[i+1] = rhs[i]
    diag = [0.0] * n
    rhs = [0.0] * n
    for i in range(1, n - 1):
        diag[i] = 2.0 * (h[i - 1] + h[i])
        rhs[i] = 6.0 * ((ys[i + 1] - ys[i]) / h[i] - (ys[i] - ys[i - 1]) / h[i - 1])
    for i in range(2, n - 1):  # forward elimination
        f = h[i - 1] / diag[i - 1]
        diag[i] -= f * h[i - 1]
        rhs[i] -= f * rhs[i - 1]
    for i in range(n - 2, 0, -1):  # back substitution
        m[i] = (rhs[i] - h[i] * m[i + 1]) / diag[i]
    return m


class ProfileCurve:
    """Reading as a function of the distance from the peak (spline + Gaussian tail).

    ``ProfileCurve(distances, readings, tail_decay=None, source="", path=None,
    sds=None, counts=None)``; ``curve(d)`` evaluates it (pure Python).
    ``tail_decay`` None matches the spline's slope at the last point (see the
    module docstring). ``source`` names the data in :meth:`describe`, ``path``
    (default ``source``) in errors. ``sds`` and ``counts``: the spread of the
    readings at each distance and how many there were (None when not recorded);
    :meth:`sd_at` interpolates the spread.
    Distances are from the peak, so no reading may exceed the first one (the
    one nearest the peak): a profile whose largest reading lies farther out is
    rejected, since the field's peak would then not be its brightest point.
    """

    def __init__(self, distances, readings, tail_decay=None, source="", path=None, sds=None,
                 counts=None):
        xs = [float(d) for d in distances]
        ys = [float(r) for r in readings]
        label = path or source
        where = " in %s" % label if label else ""
        self.sds = None if sds is None else _spreads(sds, len(xs), where)
        self.counts = None if counts is None else _counts(counts, len(xs), where)
        if len(xs) != len(ys):
            raise BadParameter("profile%s has %d distances but %d readings: expected pairs"
                               % (where, len(xs), len(ys)))
        if len(xs) > MAX_PROFILE_POINTS:
            raise BadParameter("profile%s has %d points: expected at most %d (distance, reading) "
                               "pairs" % (where, len(xs), MAX_PROFILE_POINTS))
        if len(xs) < 3:
            raise BadParameter("profile%s has %d points: expected at least 3 (distance, reading) "
                               "pairs" % (where, len(xs)))
        for d, r in zip(xs, ys):
            if not (math.isfinite(d) and math.isfinite(r)):
                raise BadParameter("profile%s has a non-finite pair (%r, %r): expected numbers"
                                   % (where, d, r))
        if xs[0] < 0.0:
            raise BadParameter("profile%s starts at distance %r: expected distances >= 0"
                               % (where, xs[0]))
        for a, b in zip(xs, xs[1:]):
            if not b > a:
                raise BadParameter("profile%s distances %r then %r: expected strictly increasing"
                                   % (where, a, b))
        top = max(range(len(ys)), key=ys.__getitem__)  # the first index of the largest
        if ys[top] > ys[0]:
            raise BadParameter("profile%s has its largest reading %r at distance %r m, above the "
                               "reading %r at the first distance %r m: expected distances from "
                               "the peak, the brightest point, so no reading above the first"
                               % (where, ys[top], xs[top], ys[0], xs[0]))
        self.distances = tuple(xs)
        self.readings = tuple(ys)
        self.source = source
        self._m = natural_spline(xs, ys)
        self._h = [b - a for a, b in zip(xs, xs[1:])]
        self._check_spline(where)
        n = len(xs)
        dn, yn = xs[-1], ys[-1]
        h, m = self._h[-1], self._m
        slope = (ys[-1] - ys[-2]) / h + h * (2.0 * m[n - 1] + m[n - 2]) / 6.0  # S'(d_n)
        self.end_slope = slope
        if tail_decay is None:
            falls = slope < 0.0 and yn > 0.0
            tail_decay = -slope / (2.0 * dn * yn) if falls else DEFAULT_TAIL_DECAY
        elif isinstance(tail_decay, bool) or not isinstance(tail_decay, (int, float)) \
                or not math.isfinite(tail_decay) or tail_decay <= 0.0:
            raise BadParameter("tail_decay=%r is invalid: expected a number > 0 (1/m^2)"
                               % (tail_decay,))
        if not (math.isfinite(slope) and math.isfinite(tail_decay) and tail_decay > 0.0):
            raise BadParameter("profile%s: the tail's decay %r (from the slope %r at %r m) is not "
                               "a finite number > 0: the readings are too large or too close "
                               "together for the spline" % (where, tail_decay, slope, dn))
        self.tail_decay = float(tail_decay)

    def _check_spline(self, where):
        """BadParameter when the spline overflows; sets the cap of the overshoot rule (module
        docstring) from the spline's extrema, where a cubic is largest."""
        xs, ys, limit = self.distances, self.readings, self.readings[0]
        self._cap = None
        if not all(math.isfinite(v) for v in self._m):
            raise BadParameter("profile%s: readings up to %r overflow the spline's arithmetic: "
                               "expected readings of a smaller magnitude" % (where, max(ys)))
        highest = limit
        for i, h in enumerate(self._h):
            for d in self._extrema(i, h) + [xs[i] + 0.5 * h]:
                v = self(d)
                if not math.isfinite(v):
                    raise BadParameter("profile%s: the spline overflows between %r and %r m: "
                                       "expected readings of a smaller magnitude"
                                       % (where, xs[i], xs[i + 1]))
                highest = max(highest, v)
        self.overshoot = highest - limit
        if self.overshoot > 0.0:
            self._cap = limit

    def _extrema(self, i, h):
        """Distances inside interval ``i`` where the cubic's slope is zero (at most two)."""
        xs, ys, m = self.distances, self.readings, self._m
        # S(d) with a = x1 - d, b = d - x0: S'(d) = -m0 a^2/(2h) + m1 b^2/(2h) + (y1-y0)/h
        #   - (m1 - m0) h / 6, a quadratic in b (a = h - b)
        m0, m1 = m[i], m[i + 1]
        qa = (m1 - m0) / (2.0 * h)
        qb = m0
        qc = -m0 * h / 2.0 + (ys[i + 1] - ys[i]) / h - (m1 - m0) * h / 6.0
        roots = []
        if qa == 0.0:
            if qb != 0.0:
                roots.append(-qc / qb)
        else:
            disc = qb * qb - 4.0 * qa * qc
            if disc >= 0.0:
                r = math.sqrt(disc)
                roots.extend(((-qb + r) / (2.0 * qa), (-qb - r) / (2.0 * qa)))
        return [xs[i] + b for b in roots if math.isfinite(b) and 0.0 < b < h]

    @property
    def has_sd(self) -> bool:
        """Whether the spread of the readings was recorded (an ``sd`` column)."""
        return self.sds is not None

    def sd_at(self, d: float) -> float:
        """The recorded spread at distance ``d``: linear between the measured distances,
        the first (last) value before (beyond) them. ValueError without an ``sd`` column."""
        sds = self.sds
        if sds is None:
            raise ValueError("this profile has no sd column")
        xs = self.distances
        if d <= xs[0]:
            return sds[0]
        if d >= xs[-1]:
            return sds[-1]
        i = bisect.bisect_right(xs, d) - 1
        return sds[i] + (sds[i + 1] - sds[i]) * ((d - xs[i]) / (xs[i + 1] - xs[i]))

    def sd_many(self, d):
        """:meth:`sd_at` at every distance of the numpy array ``d`` (``numpy.interp``)."""
        import numpy as np

        if self.sds is None:
            raise ValueError("this profile has no sd column")
        return np.interp(d, self.distances, self.sds)

    @property
    def peak_reading(self) -> float:
        """The curve's value at distance 0."""
        return self(0.0)

    def __call__(self, d: float) -> float:
        xs = self.distances
        if d >= xs[-1]:
            dn = xs[-1]
            return self.readings[-1] * math.exp(-self.tail_decay * (d * d - dn * dn))
        if d <= xs[0]:
            return self.readings[0]
        i = bisect.bisect_right(xs, d) - 1
        h = self._h[i]
        a = xs[i + 1] - d
        b = d - xs[i]
        m = self._m
        ys = self.readings
        v = ((m[i] * a * a * a + m[i + 1] * b * b * b) / (6.0 * h)
             + (ys[i] / h - m[i] * h / 6.0) * a + (ys[i + 1] / h - m[i + 1] * h / 6.0) * b)
        cap = self._cap
        return cap if cap is not None and v > cap else v

    def evaluate(self, d):
        """The curve at every distance of the numpy array ``d`` (vectorised ``curve(d)``:
        the same formulas and operands; numpy is imported only here)."""
        import numpy as np

        tables = self.__dict__.get("_tables")
        if tables is None:
            tables = self._tables = self._interval_table(np)
        xs, rows, step = tables
        d = np.asarray(d, dtype=np.float64)
        last = len(xs) - 2
        if step is not None:  # a uniform grid: the interval by arithmetic, then as bisect_right
            i = np.floor((d - xs[0]) / step)
            np.clip(i, 0, last, out=i)
            i = i.astype(np.int64)
            i -= xs.take(i) > d
            np.clip(i, 0, last, out=i)
            i += (i < last) & (xs.take(np.minimum(i + 1, last + 1)) <= d)
        else:
            i = np.clip(np.searchsorted(xs, d, side="right") - 1, 0, last)
        x_i, x_j, m_i, m_j, six_h, c_a, c_b = rows.take(i, axis=0).T
        a = x_j - d
        b = d - x_i
        out = (m_i * a * a * a + m_j * b * b * b) / six_h + c_a * a + c_b * b
        dn = xs[-1]
        tail = d >= dn
        if tail.any():
            out = np.where(tail, self.readings[-1] * np.exp(-self.tail_decay * (d * d - dn * dn)),
                           out)
        low = d <= xs[0]
        if low.any():
            out[low] = self.readings[0]
        if self._cap is not None:
            np.minimum(out, self._cap, out=out)
        return out

    def _interval_table(self, np):
        """Per interval ``i`` the operands of :meth:`__call__`: ``x_i``, ``x_{i+1}``,
        ``M_i``, ``M_{i+1}``, ``6 h``, ``y_i / h - M_i h / 6``, ``y_{i+1} / h - M_{i+1} h / 6``
        (computed as there), and the grid step when the distances are evenly spaced."""
        xs = list(self.distances)
        ys, m = self.readings, self._m
        rows = []
        for i, h in enumerate(self._h):
            rows.append((xs[i], xs[i + 1], m[i], m[i + 1], 6.0 * h,
                         ys[i] / h - m[i] * h / 6.0, ys[i + 1] / h - m[i + 1] * h / 6.0))
        n = len(xs)
        step = (xs[-1] - xs[0]) / (n - 1)
        even = all(abs(x - (xs[0] + k * step)) <= 1e-9 * step for k, x in enumerate(xs))
        return np.array(xs), np.array(rows), (step if even else None)

    def describe(self) -> dict:
        """The curve's data, enough to redraw it."""
        d = {"source": self.source, "distances_m": list(self.distances),
             "readings": list(self.readings), "tail_decay": self.tail_decay}
        if self.sds is not None:
            d["sd"] = list(self.sds)
        if self.counts is not None:
            d["n"] = list(self.counts)
        return d


def _spreads(values, n, where):
    out = [float(v) for v in values]
    if len(out) != n:
        raise BadParameter("profile%s has %d distances but %d sd values: expected one per "
                           "distance" % (where, n, len(out)))
    for v in out:
        if not (math.isfinite(v) and v >= 0.0):
            raise BadParameter("profile%s has sd %r: expected a finite spread >= 0" % (where, v))
    return tuple(out)


def _counts(values, n, where):
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v != int(v) or not 1 <= v <= MAX_COUNT:
            raise BadParameter("profile%s has n %r: expected a whole number of readings, 1 to "
                               "%d" % (where, v, MAX_COUNT))
        out.append(int(v))
    if len(out) != n:
        raise BadParameter("profile%s has %d distances but %d n values: expected one per "
                           "distance" % (where, n, len(out)))
    return tuple(out)


def load_profile(path=None, tail_decay=None) -> ProfileCurve:
    """A :class:`ProfileCurve` from a CSV file (the shipped example when ``path`` is None).

    Columns ``distance_m,reading`` and optionally ``sd`` then ``n`` (see the
    module docstring). Raises :class:`~minitaxis.errors.BadParameter` naming
    the file (and line) when it cannot be read or holds anything else.
    """
    if path is None:
        path = EXAMPLE_PROFILE
    path = os.fspath(path)
    expected = "a CSV of distance_m,reading (and optionally sd,n)"
    data = files.read_bytes(path, "profile", MAX_PROFILE_BYTES, expected)
    try:
        lines = data.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        raise BadParameter("profile %r is not a text file: expected %s" % (path, expected))
    columns = None
    rows = []
    for number, line in enumerate(lines, 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        cells = [c.strip() for c in text.split(",")]
        if columns is None:
            if cells[0].lower().startswith("distance"):
                columns = _header(path, number, cells)
                continue
            columns = COLUMNS[:len(cells)] if 2 <= len(cells) <= 4 else COLUMNS[:2]
        if len(cells) != len(columns):
            raise BadParameter("profile %r line %d: %r has %d fields: expected %s"
                               % (path, number, line, len(cells), ",".join(columns)))
        try:
            values = [float(c) for c in cells]
        except ValueError:
            raise BadParameter("profile %r line %d: %r is not %d numbers: expected %s"
                               % (path, number, line, len(cells), ",".join(columns)))
        rows.append(values)
    columns = columns or COLUMNS[:2]
    table = list(zip(*rows)) if rows else [()] * len(columns)
    sds = table[2] if len(columns) > 2 else None
    counts = table[3] if len(columns) > 3 else None
    return ProfileCurve(table[0], table[1], tail_decay, source=os.path.basename(path),
                        path=path, sds=sds, counts=counts)


def _header(path, number, cells):
    """The columns of a header line: distance and reading (under any names, as before the
    spread was recorded), then optionally ``sd`` and ``n``."""
    extra = tuple(c.lower() for c in cells[2:])  # the first two may carry any names
    if len(cells) < 2 or extra not in ((), COLUMNS[2:3], COLUMNS[2:]):
        raise BadParameter("profile %r line %d: header %r: expected distance_m,reading or "
                           "distance_m,reading,sd,n" % (path, number, ",".join(cells)))
    return COLUMNS[:len(cells)]


def shape_warning(distances, readings, what="the profile"):
    """One line when a profile is flat, or rises with distance anywhere; else None.

    Distances are from the brightest spot, so readings should fall (or hold) as they
    grow. A flat profile (every reading equal: a constant sensor, such as the emulated
    ``tsl2591:emulated=V``, which reads V everywhere) gives the simulated robot no
    gradient to follow; a rise is noise or a reflection (``minitaxis profile`` pools
    it, the spline follows it).
    """
    xs = [float(d) for d in distances]
    ys = [float(r) for r in readings]
    if not ys:
        return None
    if max(ys) == min(ys):
        return ("%s is flat: every distance reads %.6g, so the light gives no gradient to "
                "follow (a constant sensor, such as tsl2591:emulated=V, reads V everywhere)"
                % (what, ys[0]))
    rises = [i for i in range(len(ys) - 1) if ys[i + 1] > ys[i]]
    if not rises:
        return None
    i = rises[0]
    return ("%s rises with distance at %d of its %d steps (first from %.6g at %g m to %.6g "
            "at %g m): distances are from the brightest spot, so a rise is noise or a "
            "reflection" % (what, len(rises), len(ys) - 1, ys[i], xs[i], ys[i + 1], xs[i + 1]))
