"""An optional compiled kernel (numba) for the batch engine's hottest step, bit for bit.

With numba installed (``pip install 'minitaxis[accel]'``) and
``MINITAXIS_KERNEL=numba`` in the environment, the batch world's arc step (:meth:`sim.batch_world.BatchWorld.advance`) and the metrics' classification
of each piece (:meth:`sim.batch_metrics.BatchMetrics.add_motion`) run as two
compiled loops over the robots instead of about a hundred numpy calls per slot.
They do the same IEEE operations in the same order as the numpy code (the
sines and cosines of the arc from libm, as numpy's, or by the same series for
2,048 robots and more), so a run gives the same result, bit for bit, with or
without numba (``tests/test_batch_kernel.py`` checks it). Walls, the watchdog,
the heading wraps and the exact solutions of the queued pieces stay in numpy.

It is off by default: it saves about a quarter of a small batch's time per
decision slot, but importing numba and loading the compiled code costs about two
seconds per process, which only studies of some 100,000 slots and more win back
(``tools/bench.py --only compiled``; docs/engines.md). Since it changes no
result, turning it on for a long study changes only the time.
"""

import math
import os

import numpy as np

__all__ = ["available", "enabled", "arc_step", "distances", "classify"]

_PI = math.pi
_READY = False  # the loops below compiled (on first use)


def available():
    """Whether numba is installed (without importing it)."""
    import importlib.util

    return importlib.util.find_spec("numba") is not None


def enabled():
    """Whether the compiled kernel is used: ``MINITAXIS_KERNEL=numba`` and numba installed."""
    return os.environ.get("MINITAXIS_KERNEL", "") == "numba" and available()


def _build():
    """Compile the loops (numba's cache keeps them between processes)."""
    global _READY, _arc, _distances, _nearest, _classify
    if not _READY:
        import numba

        jit = numba.njit(cache=True, nogil=True)
        _nearest = jit(_nearest)  # first: _classify calls it
        _arc, _distances, _classify = jit(_arc), jit(_distances), jit(_classify)
        _READY = True


def _arc(x0, y0, h0, c0, s0, v, w, move, per_robot, series, coefs, halvings, scale,
         x1, y1, h1, c1, s1):
    n = x0.shape[0]
    for i in range(n):
        dt = move[i] if per_robot else move[0]
        if per_robot:
            a = w[i] * dt
            a = a * 0.5
        else:
            a = w[i] * (0.5 * dt)
        if series:
            b = a * scale if halvings else a
            z = b * b
            sinc = coefs[0]
            for j in range(1, coefs.shape[0]):
                sinc = sinc * z
                sinc = sinc + coefs[j]
            sa = b * sinc
            t = sa * sa
            t = 1.0 - t
            ca = math.sqrt(t)
            for _ in range(halvings):
                sinc = sinc * ca
                t = sa * sa
                sa = sa * ca
                sa = sa * 2.0
                ca = ca * ca
                ca = ca - t
        else:
            sa = math.sin(a)
            if abs(a) < 1e-4:
                sinc = 1.0 - a * a / 6.0
            else:
                sinc = sa / a
            ca = math.cos(a)
        chord = v[i] * dt
        chord = chord * sinc
        cm = c0[i] * ca - s0[i] * sa
        sm = s0[i] * ca + c0[i] * sa
        x1[i] = chord * cm + x0[i]
        y1[i] = chord * sm + y0[i]
        c1[i] = cm * ca - sm * sa
        s1[i] = sm * ca + cm * sa
        h1[i] = w[i] * dt + h0[i]


def arc_step(trig, series, x0, y0, h0, c0, s0, v, w, move, x1, y1, h1, c1, s1):
    """The arcs of :meth:`BatchWorld.advance` into ``x1 .. s1`` (``trig`` its
    :class:`~sim.batch_world.SinCos`; ``series``: whether it takes its series for these)."""
    per_robot = isinstance(move, np.ndarray)
    mv = move if per_robot else np.array([move], dtype=np.float64)
    coefs = np.array(trig.coefs, dtype=np.float64)
    _build()
    _arc(x0, y0, h0, c0, s0, v, w, mv, per_robot, series, coefs, trig.halvings, trig.scale,
         x1, y1, h1, c1, s1)


def _distances(x1, y1, c1, s1, px, py, per_peak, d1, dot1):
    for i in range(x1.shape[0]):
        dx = x1[i] - (px[i] if per_peak else px[0])
        dy = y1[i] - (py[i] if per_peak else py[0])
        d = dx * dx
        d = d + dy * dy
        d1[i] = math.sqrt(d)
        dot1[i] = dx * c1[i] + dy * s1[i]


def distances(x1, y1, c1, s1, px, py, d1, dot1):
    """``d1`` (distance to the peak) and ``dot1`` (heading . (position - peak))."""
    per = isinstance(px, np.ndarray)
    _build()
    _distances(x1, y1, c1, s1, px if per else np.array([px]), py if per else np.array([py]),
               per, d1, dot1)


def _nearest(x0, y0, v, w, c0, s0, px, py):
    qx, qy = x0 - px, y0 - py
    if w == 0.0:
        return abs(qx * s0 - qy * c0)
    rr = v / w
    if abs(rr) > 1e4:
        return abs(qx * s0 - qy * c0)
    ax, ay = qx - rr * s0, qy + rr * c0
    return abs(math.sqrt(ax * ax + ay * ay) - abs(rr))


def _classify(x0, y0, v, w, dt, per_dt, x1, y1, d0, d1, dot0, dot1, c0, s0, px, py,
              per_peak, near, inside, arrived, crossed, rc, cr, forward, turns, all_arrived,
              all_crossed, big_out, enter_out, enter_kind, part_out, full_out):
    n = x0.shape[0]
    nb = 0
    ne = 0
    npart = 0
    for i in range(n):
        t = dt[i] if per_dt else dt[0]
        pxi = px[i] if per_peak else px[0]
        pyi = py[i] if per_peak else py[0]
        length = v[i] * t if forward else abs(v[i]) * t
        lo = 0.5 * ((d0[i] + d1[i]) - length)
        if forward:
            passing = dot0[i] <= 0.0 and dot1[i] >= 0.0
        else:
            passing = v[i] * dot0[i] <= 0.0 and v[i] * dot1[i] >= 0.0
        spin = abs(w[i]) * t >= _PI
        cand = lo < near[i] and passing and length > 0.0
        if turns and lo < near[i] and spin and length > 0.0:
            cand = True
        if cand:
            if spin:
                big_out[nb] = i
                nb += 1
            else:
                m = _nearest(x0[i], y0[i], v[i], w[i], c0[i], s0[i], pxi, pyi)
                if m < near[i]:
                    near[i] = m
        if d1[i] < near[i]:
            near[i] = d1[i]
        zone = lo <= rc
        full_out[i] = False
        if zone:
            full = lo + length <= rc
            full_out[i] = full
            cz = (not all_crossed) and lo <= cr and not crossed[i]
            az = (not all_arrived) and not arrived[i]
            sure = True if all_arrived else arrived[i]
            if full and sure:
                inside[i] = inside[i] + t
            if sure and not full:
                part_out[npart] = i
                npart += 1
            if cz or az:
                inner = passing and v[i] != 0.0 and not spin
                m = d0[i] if d0[i] < d1[i] else d1[i]
                if inner:
                    q = _nearest(x0[i], y0[i], v[i], w[i], c0[i], s0[i], pxi, pyi)
                    if q < m:
                        m = q
                kind = 0
                if cz:
                    if m <= cr + 1e-9 or spin:
                        kind |= 2
                    if m <= cr - 1e-12 and not spin:
                        crossed[i] = True
                if az:
                    if m <= rc + 1e-9 or spin:
                        kind |= 4
                    if m <= rc - 1e-12 and not spin:
                        arrived[i] = True
                if kind:
                    enter_out[ne] = i
                    enter_kind[ne] = kind
                    ne += 1
        if not all_arrived and d1[i] <= rc:
            arrived[i] = True
        if not all_crossed and d1[i] <= cr:
            crossed[i] = True
    return nb, ne, npart


def classify(metrics, x0, y0, v, w, dt, x1, y1, d0, d1, dot0, dot1, c0, s0, forward, turns):
    """:meth:`BatchMetrics.add_motion`'s pass over every robot (``idx`` None) in one loop:
    updates ``near``, ``inside``, ``arrived``, ``crossed`` and returns the pieces to queue,
    in the numpy code's order: ``(spinning, entering, entering kinds, partial, full)``."""
    n = x0.shape[0]
    per_dt = isinstance(dt, np.ndarray)
    per_peak = isinstance(metrics.px, np.ndarray)
    bufs = getattr(metrics, "_kbufs", None)
    if bufs is None or bufs[0].shape[0] != n:
        bufs = metrics._kbufs = (np.empty(n, np.int64), np.empty(n, np.int64),
                                 np.empty(n, np.int8), np.empty(n, np.int64),
                                 np.empty(n, np.bool_))
    big, enter, kinds, part, full = bufs
    _build()
    nb, ne, npart = _classify(
        x0, y0, v, w, dt if per_dt else np.array([dt]), per_dt, x1, y1, d0, d1, dot0, dot1,
        c0, s0, metrics.px if per_peak else np.array([metrics.px]),
        metrics.py if per_peak else np.array([metrics.py]), per_peak, metrics.near,
        metrics.inside, metrics.arrived, metrics.crossed, metrics.rc, metrics.cr, forward,
        turns, metrics.all_arrived, metrics.all_crossed, big, enter, kinds, part, full)
    return big[:nb], enter[:ne], kinds[:ne], part[:npart], full
