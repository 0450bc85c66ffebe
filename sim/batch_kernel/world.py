"""The world's and the metrics' loops of the compiled kernel (see :mod:`sim.batch_kernel`).

:func:`arcs` is :meth:`sim.batch_world.BatchWorld._arcs` (with
:class:`~sim.batch_world.SinCos`: libm's ``sin``/``cos``, which numpy's equal,
or the same series from 2,048 robots on) and the walls' near test of
:meth:`~sim.batch_world.BatchWorld._walls`, in one loop; :func:`pieces` is the
distances to the peak of :meth:`~sim.batch_world.BatchWorld.advance` and the
pass of :meth:`sim.batch_metrics.BatchMetrics.add_motion` over every robot
(which pieces to queue, the closest approach, the time inside, who arrived), in
one loop. Both do the numpy code's operations in its order.
"""

import math

import numpy as np

from sim.batch_kernel.jit import jit_loops

__all__ = ["arcs", "pieces"]

_PI = math.pi
_LOOPS = ("_nearest", "_arc_loop", "_forward_turns", "_entry", "_pieces_loop")


def _arc_loop(x0, y0, h0, c0, s0, v, w, move, per_robot, series, coefs, halvings, scale,
              x1, y1, h1, c1, s1, walls, bx0, by0, bx1, by1, near_out):
    n = x0.shape[0]
    nn = 0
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
        if walls:  # near a wall: within reach of this piece (the numpy near test)
            j = i if walls == 2 else 0
            reach = abs(v[i]) * dt
            if reach > 0.0 and (x0[i] - bx0[j] <= reach or bx1[j] - x0[i] <= reach
                                or y0[i] - by0[j] <= reach or by1[j] - y0[i] <= reach):
                near_out[nn] = i
                nn += 1
    return nn


def arcs(world, x0, y0, h0, c0, s0, v, w, move, x1, y1, h1, c1, s1):
    """The arcs of :meth:`BatchWorld.advance` into ``x1 .. s1``; the indices of the robots
    near a wall (those :meth:`BatchWorld._walls` solves), or None without walls."""
    per_robot = isinstance(move, np.ndarray)
    mv = move if per_robot else np.array([move], dtype=np.float64)
    trig = world.trig
    k = world.__dict__.get("_kk")
    if k is None:
        k = world._kk = {"coefs": np.array(trig.coefs, dtype=np.float64),
                         "near": np.empty(world.n, dtype=np.int64), "box": _box(world)}
    box = k["box"]
    near = k["near"]
    if near.shape[0] < x0.shape[0]:
        near = k["near"] = np.empty(x0.shape[0], dtype=np.int64)
    walls = 0 if world.box is None else (2 if isinstance(world.box[0], np.ndarray) else 1)
    if walls == 2 and box[0].shape[0] != x0.shape[0]:
        box = k["box"] = _box(world)
    nn = _arc_loop(x0, y0, h0, c0, s0, v, w, mv, per_robot, trig.uses_series(world.n),
                   k["coefs"], trig.halvings, trig.scale, x1, y1, h1, c1, s1, walls, *box, near)
    return None if not walls else near[:nn]


def _box(world):
    if world.box is None:
        z = np.zeros(1)
        return z, z, z, z
    return tuple(np.asarray(b, dtype=np.float64).reshape(-1) for b in world.box)


def _nearest(x0, y0, v, w, c0, s0, px, py):
    qx, qy = x0 - px, y0 - py
    if w == 0.0:
        return abs(qx * s0 - qy * c0)
    rr = v / w
    if abs(rr) > 1e4:
        return abs(qx * s0 - qy * c0)
    ax, ay = qx - rr * s0, qy + rr * c0
    return abs(math.sqrt(ax * ax + ay * ay) - abs(rr))


def _forward_turns(v, w, dt, per_dt, may_turn_pi):
    """What add_motion finds first: no robot reversing (forward), a piece turning by pi."""
    vmin = 0.0
    wmax = 0.0
    wmin = 0.0
    top = dt[0]
    for i in range(v.shape[0]):
        if v[i] < vmin:
            vmin = v[i]
        if w[i] > wmax:
            wmax = w[i]
        if w[i] < wmin:
            wmin = w[i]
        if per_dt and dt[i] > top:
            top = dt[i]
    wabs = wmax if wmax >= -wmin else -wmin
    return vmin >= 0.0, may_turn_pi and wabs * top >= _PI


def _entry(m, spin, cz, az, cr, rc, crossed, arrived, i):
    """The kinds (bits: crossing 2, zone 4) to queue for a piece whose nearest distance
    is ``m``; marks the robots that certainly enter."""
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
    return kind


def _pieces_loop(x0, y0, v, w, dt, per_dt, x1, y1, c1, s1, d0, d1, dot0, dot1, c0, s0,
                 px, py, per_peak, near, inside, arrived, crossed, rc, cr, may_turn_pi,
                 all_arrived, all_crossed, big_out, enter_out, enter_kind, part_out, full_out,
                 counts):
    n = x0.shape[0]
    forward, turns = _forward_turns(v, w, dt, per_dt, may_turn_pi)
    nb = ne = npart = n_arrived = n_crossed = 0
    for i in range(n):
        # the distance to the peak and the heading . (position - peak) at the end
        pxi = px[i] if per_peak else px[0]
        pyi = py[i] if per_peak else py[0]
        dx = x1[i] - pxi
        dy = y1[i] - pyi
        dd = dx * dx
        dd = dd + dy * dy
        d1[i] = math.sqrt(dd)
        dot1[i] = dx * c1[i] + dy * s1[i]
        t = dt[i] if per_dt else dt[0]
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
                m = d0[i] if d0[i] < d1[i] else d1[i]
                if passing and v[i] != 0.0 and not spin:
                    q = _nearest(x0[i], y0[i], v[i], w[i], c0[i], s0[i], pxi, pyi)
                    if q < m:
                        m = q
                kind = _entry(m, spin, cz, az, cr, rc, crossed, arrived, i)
                if kind:
                    enter_out[ne] = i
                    enter_kind[ne] = kind
                    ne += 1
        if not all_arrived and d1[i] <= rc:
            arrived[i] = True
        if not all_crossed and d1[i] <= cr:
            crossed[i] = True
        n_arrived += arrived[i]
        n_crossed += crossed[i]
    counts[0] = nb
    counts[1] = ne
    counts[2] = npart
    counts[3] = n_arrived
    counts[4] = n_crossed


def pieces(metrics, x0, y0, v, w, dt, x1, y1, c1, s1, d1, dot1, dot0, c0, s0):
    """The end distances ``d1`` and dots ``dot1`` of every robot's piece, and
    :meth:`BatchMetrics.add_motion`'s pass over them (``idx`` None): updates ``near``,
    ``inside``, ``arrived``, ``crossed``; returns the pieces to queue, in the numpy code's
    order: ``(spinning, entering, entering kinds, partial, full)`` and whether every robot
    has arrived and crossed."""
    n = x0.shape[0]
    per_dt = isinstance(dt, np.ndarray)
    per_peak = isinstance(metrics.px, np.ndarray)
    bufs = metrics.__dict__.get("_kbufs")
    if bufs is None or bufs[0].shape[0] != n:
        bufs = metrics._kbufs = (np.empty(n, np.int64), np.empty(n, np.int64),
                                 np.empty(n, np.int8), np.empty(n, np.int64),
                                 np.empty(n, np.bool_), np.zeros(5, np.int64),
                                 None if per_peak else np.array([metrics.px]),
                                 None if per_peak else np.array([metrics.py]))
    big, enter, kinds, part, full, counts, px1, py1 = bufs
    _pieces_loop(x0, y0, v, w, dt if per_dt else np.array([dt]), per_dt, x1, y1, c1, s1,
                 metrics.d, d1, dot0, dot1, c0, s0, metrics.px if per_peak else px1,
                 metrics.py if per_peak else py1, per_peak, metrics.near, metrics.inside,
                 metrics.arrived, metrics.crossed, metrics.rc, metrics.cr, metrics.may_turn_pi,
                 metrics.all_arrived, metrics.all_crossed, big, enter, kinds, part, full,
                 counts)
    nb, ne, npart, na, nc = counts.tolist()
    return big[:nb], enter[:ne], kinds[:ne], part[:npart], full, na == n, nc == n


def compile_loops():
    """Compile this module's loops (numba's cache keeps them between processes)."""
    jit_loops(globals(), _LOOPS)
