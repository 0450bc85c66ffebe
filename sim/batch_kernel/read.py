"""The sensor's loops of the compiled kernel (see :mod:`sim.batch_kernel`).

:class:`Readers` reads, for every robot of a batch whose group (scenario) has a
loop, what :meth:`sim.batch_world.BatchSensor.read` computes: the field's
arithmetic in one loop over the robots, its ``exp`` by numpy on all their
arguments at once (numpy's ``exp`` may differ from libm's in the last bit, and
gives the same bits element by element on any array), and the field's value and
the sensor model (noise, shot noise, quantum, saturation) in a second loop. Fields with a loop: :class:`~sim.fields.GaussianField` (with and
without the orientation factor), :class:`~sim.fields.LampField` and
:class:`~sim.fields.ProfileField`; a sensor model with per-robot settings or a
recorded spread, and any other field (several lamps, :class:`~sim.fields.Oriented`),
read on numpy (their robots are left to the caller).

``numpy.maximum`` and ``numpy.minimum`` give their second argument when the two
are equal (the sign of a zero) and NaN when either is NaN; :func:`_np_max` and
:func:`_np_min` do the same.
"""

import math

import numpy as np

from sim.batch_kernel.jit import jit_loops
from sim.fields import ORIENTATION_FLOOR, GaussianField, LampField, ProfileField

__all__ = ["Readers"]

_LOOPS = ("_np_max", "_np_min", "_sense", "_point", "_spline", "_args", "_values")


def _np_max(a, b):
    return a if (a > b or a != a) else b


def _np_min(a, b):
    return a if (a < b or a != a) else b


def _sense(value, i, sensor, z):
    """The sensor model of :meth:`BatchSensor.read` on one field value ``value`` of robot
    ``i``: ``sensor`` = (noisy, plain, noise, shot, quantum, has_saturation, saturation),
    ``z`` the reading's last normals."""
    out = value
    if sensor[0] != 0.0:
        if sensor[1] != 0.0:
            out = out + sensor[2] * z[i]
        else:
            var = sensor[2] * sensor[2] + (sensor[3] * sensor[3]) * _np_max(out, 0.0)
            out = out + math.sqrt(var) * z[i]
    q = sensor[4]
    if q != 0.0:
        out = q * np.floor(out / q + 0.5)
    if sensor[5] != 0.0:
        out = _np_min(out, sensor[6])
    return out


def _point(x, y, c, s, i, off, turn):
    """Robot ``i``'s sensor point and heading vector: turned by ``turn`` = (flag, cos, sin)
    as ``sim.batch._Turned``, ``off`` ahead of the centre."""
    ci = c[i]
    si = s[i]
    if turn[0] != 0.0:
        ct = ci * turn[1] - si * turn[2]
        si = si * turn[1] + ci * turn[2]
        ci = ct
    px = x[i]
    py = y[i]
    if off != 0.0:
        px = x[i] + off * ci
        py = y[i] + off * si
    return px, py, ci, si


# kinds of field with a loop, and their parameter rows (``P``; ``S`` the sensor's)
_GAUSS, _LAMP, _PROFILE = 0, 1, 2
_WIDTH = 10


def _args(x, y, c, s, gid, kind, P, off, turn, dx, dy, d2, d, arg):
    """Per robot (group ``gid[i]``, -1: read on numpy): the field's arithmetic before its
    ``exp``, the argument into ``arg`` (0 where there is none)."""
    for i in range(x.shape[0]):
        g = gid[i]
        if g < 0:
            arg[i] = 0.0
            continue
        p = P[g]
        px, py, ci, si = _point(x, y, c, s, i, off[g], turn)
        k = kind[g]
        if k == 0:  # GaussianField.sample_many: dx = xc - x, d2 = dx^2 + dy^2, exp(d2 nd)
            a = p[0] - px
            b = p[1] - py
            dd = a * a
            dd = dd + b * b
            dx[i] = a
            dy[i] = b
            d2[i] = dd
            arg[i] = dd * p[2]
        elif k == 1:  # LampField.sample_many: beam coordinates, split Gaussian
            a = px - p[0]
            b = py - p[1]
            u = a * p[2] + b * p[3]
            w = b * p[2] - a * p[3]
            kk = p[4] if u >= 0.0 else p[5]
            arg[i] = -kk * u * u - p[6] * w * w
        else:  # ProfileField.sample_many: the distance; the tail's exp argument
            a = px - p[0]
            b = py - p[1]
            a = a * a
            a = a + b * b
            dist = math.sqrt(a)
            d[i] = dist
            arg[i] = p[3] * (dist * dist - p[2] * p[2]) if dist >= p[2] else 0.0


def _spline(xs, rows, d):
    """``ProfileCurve.evaluate``'s cubic at ``d`` (the interval as ``bisect_right``)."""
    last = xs.shape[0] - 2
    lo = 0
    hi = xs.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if d < xs[mid]:
            hi = mid
        else:
            lo = mid + 1
    k = lo - 1
    if k < 0:
        k = 0
    if k > last:
        k = last
    ra = rows[k, 1] - d
    rb = d - rows[k, 0]
    return (rows[k, 2] * ra * ra * ra + rows[k, 3] * rb * rb * rb) / rows[k, 4] \
        + rows[k, 5] * ra + rows[k, 6] * rb


def _values(c, s, gid, kind, P, S, T, XS, ROWS, turn, e, dx, dy, d2, d, xi, z, out):
    """Per robot of a group with a loop: the field's value from its ``exp`` ``e``, then the
    sensor model, into ``out``."""
    for i in range(c.shape[0]):
        g = gid[i]
        if g < 0:
            continue
        p = P[g]
        sensor = S[g]
        k = kind[g]
        if k == 0:
            v = e[i]
            if sensor[7] != 0.0:
                v = v * (xi[i] * p[4] + p[3])
            else:
                v = v * p[3]
            if p[5] != 0.0:  # the orientation factor, max(floor, cos(heading - bearing))
                ci = c[i]
                si = s[i]
                if turn[0] != 0.0:
                    ct = ci * turn[1] - si * turn[2]
                    si = si * turn[1] + ci * turn[2]
                    ci = ct
                dist = math.sqrt(d2[i])
                f = ci * dx[i]
                f = f + si * dy[i]
                if dist > 0.0:
                    f = f / dist
                else:
                    f = ci
                v = v * _np_max(f, ORIENTATION_FLOOR)
        elif k == 1:
            v = p[7] + p[8] * e[i]
        else:
            t = T[g]
            dist = d[i]
            v = _spline(XS[t[0]:t[0] + t[1]], ROWS[t[2]:t[2] + t[1] - 1], dist)
            if dist >= p[2]:
                v = p[4] * e[i]
            if dist <= p[8]:
                v = p[5]
            if p[6] != 0.0:
                v = _np_min(v, p[7])
            if sensor[7] != 0.0:
                v = v * (1.0 + p[9] * xi[i])
        out[i] = _sense(v, i, sensor, z)


class Readers:
    """The loop readers of one batch's groups (one :class:`~sim.batch_world.BatchSensor`
    each, in group order; None: the group reads on numpy): their fields' and sensors'
    settings as the loops take them. :meth:`read` fills the readings of every robot of a
    group with a loop."""

    def __init__(self, sensors):
        g = len(sensors)
        self.kind = np.full(g, -1, dtype=np.int64)
        self.P = np.zeros((g, _WIDTH))
        self.S = np.zeros((g, 8))
        self.off = np.zeros(g)
        self.T = np.zeros((g, 3), dtype=np.int64)
        xs_all, rows_all = [np.zeros(2)], [np.zeros((1, 7))]
        at_x, at_r = 2, 1
        for j, sensor in enumerate(sensors):
            if sensor is None or not _supported(sensor):
                continue
            f = sensor.field
            sat = sensor.saturation
            self.S[j] = (float(sensor.sensor_noisy), float(sensor._plain), sensor.noise,
                         sensor.shot_noise, sensor.quantum, float(sat is not None),
                         0.0 if sat is None else float(sat), float(sensor.field_normals > 0))
            self.off[j] = sensor.offset
            if isinstance(f, GaussianField):
                self.kind[j] = _GAUSS
                row = (f._xc, f._yc, f._nd, f.amplitude, f.noise, float(f.orientation))
            elif isinstance(f, LampField):
                self.kind[j] = _LAMP
                row = (f._xc, f._yc, f._c, f._s, f._kf, f._kn, f._ka, f.ambient, f.amplitude)
            else:
                self.kind[j] = _PROFILE
                curve = f.curve
                xs, rows, _ = curve._interval_table(np)
                cap = curve._cap
                row = (f._xc, f._yc, float(xs[-1]), -curve.tail_decay, curve.readings[-1],
                       curve.readings[0], float(cap is not None),
                       0.0 if cap is None else float(cap), float(xs[0]), f._rel)
                self.T[j] = (at_x, len(xs), at_r)
                xs_all.append(np.asarray(xs, dtype=np.float64))
                rows_all.append(np.asarray(rows, dtype=np.float64))
                at_x += len(xs)
                at_r += len(rows)
            self.P[j, :len(row)] = row
        self.XS = np.ascontiguousarray(np.concatenate(xs_all))
        self.ROWS = np.ascontiguousarray(np.concatenate(rows_all))
        self._scratch = None

    @property
    def any(self):
        """Whether some group reads on a loop."""
        return bool((self.kind >= 0).any())

    def read(self, x, y, c, s, gid, normals, turn, out):
        """The readings of the robots of groups with a loop into ``out`` (``gid``: each
        robot's group; ``normals`` the reading's normals, ``turn`` = (flag, cos, sin) of
        the sensor's turn)."""
        m = x.shape[0]
        bufs = self._scratch
        if bufs is None or bufs[0].shape[0] != m:
            bufs = self._scratch = tuple(np.empty(m) for _ in range(5)) + (np.zeros(m),)
        dx, dy, d2, d, arg, zeros = bufs
        _args(x, y, c, s, gid, self.kind, self.P, self.off, turn, dx, dy, d2, d, arg)
        np.exp(arg, out=arg)
        xi = normals[0] if normals else zeros
        z = normals[-1] if normals else zeros
        _values(c, s, gid, self.kind, self.P, self.S, self.T, self.XS, self.ROWS, turn, arg,
                dx, dy, d2, d, xi, z, out)


def _supported(sensor):
    """Whether ``sensor``'s field has a loop and its settings are one number each."""
    if type(sensor.field) not in (GaussianField, LampField, ProfileField) or sensor.recorded:
        return False
    return not any(isinstance(v, np.ndarray) for v in (
        sensor.offset, sensor.noise, sensor.quantum, sensor.shot_noise, sensor.saturation))


def compile_loops():
    """Compile this module's loops (numba's cache keeps them between processes)."""
    jit_loops(globals(), _LOOPS)
