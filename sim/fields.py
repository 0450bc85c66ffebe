"""Light fields: what a sensor at a point, facing a heading, would read.

Every field has the same small API, so baselines with two sensors, the batch
engine, a heat map or a digital twin can evaluate it without running a robot:

=============================== ==============================================
member                          meaning
=============================== ==============================================
``value(x, y, heading=0.0)``    noiseless reading of a sensor at ``(x, y)`` (m)
                                facing ``heading`` (rad); pure Python, no numpy
``sample(x, y, heading, xi)``   the reading with the field's own noise, given
                                one standard normal draw ``xi`` (ignored when
                                the field has no noise)
``noisy``                       True when ``sample`` uses ``xi`` (the sensor
                                then draws one normal per reading for it)
``peak``                        ``(x, y)`` of the source: the centre of the
                                capture zone of the metrics
``directional``                 True when the reading depends on the heading
``describe()``                  a JSON-compatible dict with the kind and every
                                parameter: enough to redraw the field
``sample_many(x, y, cos_h,``    :meth:`sample` over numpy arrays, the heading as
``sin_h, xi=None)``             its unit vector (the batch engine, heat maps)
=============================== ==============================================

Where the sensor sits on the robot (at its centre, or 0.14 m ahead) is not
the field's business: :class:`sim.world.SimSensor` works out the sensor's
point and passes it in. Sensor noise and quantisation also live there.

Several lamps: ``normals`` is the number of standard normals a reading takes
(0 or 1 for one lamp; one per noisy lamp for a :class:`SumField`, whose
``sample`` then takes them as a sequence, in lamp order, and ``sample_many``
as a list of arrays).

Fields
------
:class:`GaussianField` thesis eq. 5-7 (orientation factor on or off);
:class:`ProfileField` a measured radial profile (spline + Gaussian tail);
:class:`LampField` the light of a lamp aimed at an angle: a split, rotated
anisotropic Gaussian about the bright spot plus an ambient level;
:class:`Oriented` any of them seen through the thesis's orientation factor;
:class:`SumField` several lamps whose readings add, plus an ambient level (a
room's light, :mod:`sim.rooms`). :func:`from_description` rebuilds any of them
from its ``describe()``.
"""

import math

from minitaxis.errors import BadParameter
from sim.profile import ProfileCurve

__all__ = ["GaussianField", "ProfileField", "LampField", "Oriented", "SumField", "ORIENTATION_FLOOR",
           "check_sensor", "from_description"]

ORIENTATION_FLOOR = 0.1  # f(phi) = max(0.1, cos(phi - theta)), thesis eq. 5


def _number(name, value, low=None, low_open=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise BadParameter("%s=%r is invalid: expected a finite number" % (name, value))
    if low is not None and (value <= low if low_open else value < low):
        raise BadParameter("%s=%r is out of range: expected %s %r"
                           % (name, value, ">" if low_open else ">=", low))
    return float(value)


NOISE_SIGMAS = 10.0
"""How many standard deviations of noise a reading must hold without overflowing: a field's
``amplitude + NOISE_SIGMAS * noise`` must be a finite float (a normal draw beyond 10 sd
has probability below 1e-23)."""


def _finite(value, setting, what):
    """``value`` (a quantity derived from settings) if finite; else BadParameter naming them."""
    if not math.isfinite(value):
        raise BadParameter("%s: %s is %r, beyond the float range: expected smaller values"
                           % (setting, what, value))
    return value


def _inverse_square(name, spread):
    """``0.5 / spread**2`` for a spread setting; BadParameter when it over- or underflows."""
    sq = spread * spread
    if not sq > 0.0 or not math.isfinite(0.5 / sq):
        raise BadParameter("%s=%r is too small: 1 / (2 %s^2) overflows; expected a spread of "
                           "at least 1e-150 m" % (name, spread, name))
    return 0.5 / sq


def check_sensor(field, sensor_noise=0.0, quantum=0.0, names=("sensor_noise", "quantum")):
    """BadParameter when a simulated sensor's readings of ``field`` would overflow: the
    field's largest reading plus :data:`NOISE_SIGMAS` sd of ``sensor_noise`` must be a
    finite float, and so must that reading divided by the ``quantum`` it is rounded to.
    ``names``: what the messages call the two settings."""
    noise_name, quantum_name = names
    top = _finite(field.max_reading + NOISE_SIGMAS * sensor_noise,
                  "%s=%r" % (noise_name, sensor_noise),
                  "the largest reading + %g %s" % (NOISE_SIGMAS, noise_name))
    if quantum:
        _finite(top / quantum, "%s=%r" % (quantum_name, quantum),
                "the largest reading %r in quanta" % (top,))


def _point(name, value):
    try:
        x, y = value
    except (TypeError, ValueError):
        raise BadParameter("%s=%r is invalid: expected a point (x, y) in metres" % (name, value))
    # + 0.0 turns -0.0 into 0.0: at the peak itself atan2(0, 0) must give the documented 0
    return (_number(name + "_x", x) + 0.0, _number(name + "_y", y) + 0.0)


class GaussianField:
    """The thesis's reward field (eq. 5-7).

    ``C(x, y, phi) = f(phi) * (L0 + sigma*xi) * exp(-lambda*((x-xc)^2 + (y-yc)^2))``,
    ``xi ~ N(0, 1)`` per reading; ``f = 1`` with ``orientation=False``, else
    ``f = max(0.1, cos(phi - theta))`` with ``theta = atan2(yc - y, xc - x)``
    (at the peak itself ``theta`` is taken as 0).

    ============== ======= ====== ==========================================
    argument       default unit   meaning
    ============== ======= ====== ==========================================
    ``peak``       (3.5,   m      ``(xc, yc)``
                   3.5)
    ``amplitude``  40.0    any    ``L0``, the reading at the peak
    ``decay``      0.5     1/m^2  ``lambda`` (the thesis prints -0.5; +0.5
                                  is the peaked field it meant)
    ``noise``      0.1     any    ``sigma``, sd of the noise on ``L0``
    ``orientation`` True   -      apply the orientation factor ``f``
    ============== ======= ====== ==========================================
    """

    __slots__ = ("peak", "amplitude", "decay", "noise", "orientation", "noisy", "_xc", "_yc",
                 "_nd")

    def __init__(self, peak=(3.5, 3.5), amplitude=40.0, decay=0.5, noise=0.1, orientation=True):
        self.peak = _point("peak", peak)
        self.amplitude = _number("amplitude", amplitude, 0.0, low_open=True)
        self.decay = _number("decay", decay, 0.0, low_open=True)
        self.noise = _number("noise", noise, 0.0)
        _finite(self.amplitude + NOISE_SIGMAS * self.noise, "amplitude=%r, noise=%r"
                % (self.amplitude, self.noise), "amplitude + %g noise" % NOISE_SIGMAS)
        if not isinstance(orientation, bool):
            raise BadParameter("orientation=%r is invalid: expected true or false" % (orientation,))
        self.orientation = orientation
        self.noisy = self.noise > 0.0
        self._xc, self._yc = self.peak
        self._nd = -self.decay

    @property
    def directional(self) -> bool:
        return self.orientation

    @property
    def normals(self) -> int:
        """Standard normals per reading: 1 with noise, else 0."""
        return 1 if self.noisy else 0

    @property
    def max_reading(self) -> float:
        """A bound on the magnitude of any reading (noise up to :data:`NOISE_SIGMAS` sd)."""
        return self.amplitude + NOISE_SIGMAS * self.noise

    def value(self, x: float, y: float, heading: float = 0.0) -> float:
        """Noiseless ``C`` (``xi = 0``) at ``(x, y)`` facing ``heading``."""
        dx = self._xc - x
        dy = self._yc - y
        c = self.amplitude * math.exp(-self.decay * (dx * dx + dy * dy))
        if self.orientation:
            f = math.cos(heading - math.atan2(dy, dx))
            return c * (f if f > ORIENTATION_FLOOR else ORIENTATION_FLOOR)
        return c

    def sample(self, x: float, y: float, heading: float, xi: float) -> float:
        """``C`` with the standard normal draw ``xi`` (eq. 7)."""
        dx = self._xc - x
        dy = self._yc - y
        c = (self.amplitude + self.noise * xi) * math.exp(self._nd * (dx * dx + dy * dy))
        if self.orientation:
            f = math.cos(heading - math.atan2(dy, dx))
            return c * (f if f > ORIENTATION_FLOOR else ORIENTATION_FLOOR)
        return c

    def sample_many(self, x, y, cos_h, sin_h, xi=None):
        """:meth:`sample` over numpy arrays (the batch engine): the heading is given as
        its unit vector ``(cos_h, sin_h)``, ``xi`` one normal per point (None: noiseless).

        ``cos(heading - theta)`` is evaluated as ``(cos_h dx + sin_h dy) / d``, the same
        value without the arctangent; at the peak itself (``d = 0``) it is ``cos_h``.
        """
        import numpy as np

        dx = self._xc - x  # (in place from here: few temporaries, for speed)
        dy = self._yc - y
        d2 = dx * dx
        t = dy * dy
        d2 += t
        c = np.multiply(d2, self._nd)
        np.exp(c, out=c)
        if xi is None:
            c *= self.amplitude
        else:
            np.multiply(xi, self.noise, out=t)
            t += self.amplitude  # the level L0 + sigma xi
            c *= t
        if self.orientation:
            d = np.sqrt(d2, out=d2)
            f = np.multiply(cos_h, dx, out=dx)
            f += np.multiply(sin_h, dy, out=dy)
            if d.all():
                f /= d
            else:  # at the peak: theta = atan2(0, 0) = 0, the factor is cos(heading)
                with np.errstate(divide="ignore", invalid="ignore"):
                    f /= d
                f = np.where(d > 0.0, f, cos_h)
            c *= np.maximum(f, ORIENTATION_FLOOR, out=f)
        return c

    def describe(self) -> dict:
        return {"kind": "gaussian", "peak": list(self.peak), "amplitude": self.amplitude,
                "decay": self.decay, "noise": self.noise, "orientation": self.orientation}


class ProfileField:
    """A radially symmetric field from a measured profile (:class:`~sim.profile.ProfileCurve`).

    ``C(x, y) = curve(|(x, y) - peak|) * (L0 + sigma*xi) / L0`` with
    ``L0 = curve(0)``: the noise has the same form as the Gaussian field's,
    ``sigma`` being its sd at the peak. No orientation factor: directional
    information comes from reading at a front-mounted sensor.
    """

    __slots__ = ("curve", "peak", "noise", "noisy", "_xc", "_yc", "_rel")

    directional = False

    @property
    def normals(self) -> int:
        """Standard normals per reading: 1 with noise, else 0."""
        return 1 if self.noisy else 0

    def __init__(self, curve, peak=(3.5, 3.5), noise=0.1):
        if not isinstance(curve, ProfileCurve):
            raise BadParameter("curve=%r is invalid: expected a sim.profile.ProfileCurve"
                               % (curve,))
        self.curve = curve
        self.peak = _point("peak", peak)
        self.noise = _number("noise", noise, 0.0)
        top = curve.peak_reading
        if self.noise and not top > 0.0:
            raise BadParameter("profile peak reading %r with noise=%r: expected a peak > 0 "
                               "(noise is relative to it)" % (top, self.noise))
        self._rel = self.noise / top if self.noise else 0.0
        _finite(top * (1.0 + NOISE_SIGMAS * self._rel), "noise=%r with the profile's peak "
                "reading %r" % (self.noise, top), "the peak reading + %g noise" % NOISE_SIGMAS)
        self.noisy = self.noise > 0.0
        self._xc, self._yc = self.peak

    @property
    def max_reading(self) -> float:
        """A bound on the magnitude of any reading (noise up to :data:`NOISE_SIGMAS` sd)."""
        c = self.curve
        return max(abs(c.readings[0]), max(abs(r) for r in c.readings)) * (
            1.0 + NOISE_SIGMAS * self._rel)

    def value(self, x: float, y: float, heading: float = 0.0) -> float:
        """Noiseless reading at ``(x, y)`` (the heading does not matter)."""
        return self.curve(math.hypot(x - self._xc, y - self._yc))

    def sample(self, x: float, y: float, heading: float, xi: float) -> float:
        return self.curve(math.hypot(x - self._xc, y - self._yc)) * (1.0 + self._rel * xi)

    def sample_many(self, x, y, cos_h, sin_h, xi=None):
        """:meth:`sample` over numpy arrays (see :meth:`GaussianField.sample_many`)."""
        import numpy as np

        dx = x - self._xc
        dy = y - self._yc
        dx *= dx
        dx += np.multiply(dy, dy, out=dy)
        c = self.curve.evaluate(np.sqrt(dx, out=dx))  # the hypot, without libm's slow hypot
        return c if xi is None else c * (1.0 + self._rel * xi)

    def describe(self) -> dict:
        d = {"kind": "profile", "peak": list(self.peak), "noise": self.noise}
        d.update(self.curve.describe())
        return d


class LampField:
    """The light of a lamp aimed at an angle (the thesis's lab): elongated, with a smooth and
    a steep side.

    What is modelled is the light on the floor, not the lamp: a split Gaussian
    about the bright spot ``peak``, whose beam axis is the line through
    ``peak`` along ``beam_deg``. The defaults stand for the thesis's lamp,
    aimed from the corner (6, 6) towards (0, 6): bright spot (4.5, 5), beam axis
    y = 5 running along -x, steep on the lamp side (x > 4.5), smooth beyond.
    No light source sits at (6, 6): the reading there is the near-side tail.

    In beam coordinates about the bright spot ``peak`` (``u`` along the beam
    direction ``beam_deg``, pointing away from the lamp; ``s`` across it)::

        C = ambient + amplitude * exp(-u^2 / (2 s_u^2) - s^2 / (2 spread_across^2))

    with ``s_u = spread_far`` for ``u >= 0`` (beyond the spot, the smooth side)
    and ``spread_near`` for ``u < 0`` (towards the lamp, the steep side): a
    split Gaussian, continuous with a continuous slope. Noise is the sensor's
    (:class:`sim.world.SimSensor`), not the lamp's.

    ================= ========== ====== ====================================
    argument          default    unit   meaning
    ================= ========== ====== ====================================
    ``peak``          (4.5, 5.0) m      centre of the bright spot
    ``beam_deg``      180.0      deg    direction of the beam axis through
                                        ``peak``, away from the lamp (180:
                                        along -x, the axis y = peak_y)
    ``amplitude``     1000.0     counts reading above ambient at the spot
    ``ambient``       20.0       counts room light everywhere
    ``spread_far``    2.5        m      sd along the beam, far (smooth) side
    ``spread_near``   0.8        m      sd along the beam, lamp (steep) side
    ``spread_across`` 1.2        m      sd across the beam
    ================= ========== ====== ====================================
    """

    __slots__ = ("peak", "beam_deg", "amplitude", "ambient", "spread_far", "spread_near",
                 "spread_across", "_xc", "_yc", "_c", "_s", "_kf", "_kn", "_ka")

    directional = False
    noisy = False
    normals = 0

    def __init__(self, peak=(4.5, 5.0), beam_deg=180.0, amplitude=1000.0, ambient=20.0,
                 spread_far=2.5, spread_near=0.8, spread_across=1.2):
        self.peak = _point("peak", peak)
        self.beam_deg = _number("beam_deg", beam_deg)
        self.amplitude = _number("amplitude", amplitude, 0.0, low_open=True)
        self.ambient = _number("ambient", ambient, 0.0)
        self.spread_far = _number("spread_far", spread_far, 0.0, low_open=True)
        self.spread_near = _number("spread_near", spread_near, 0.0, low_open=True)
        self.spread_across = _number("spread_across", spread_across, 0.0, low_open=True)
        self._xc, self._yc = self.peak
        b = math.radians(self.beam_deg)
        self._c, self._s = math.cos(b), math.sin(b)
        _finite(self.ambient + self.amplitude, "ambient=%r, amplitude=%r"
                % (self.ambient, self.amplitude), "the brightest reading ambient + amplitude")
        self._kf = _inverse_square("spread_far", self.spread_far)
        self._kn = _inverse_square("spread_near", self.spread_near)
        self._ka = _inverse_square("spread_across", self.spread_across)

    @property
    def max_reading(self) -> float:
        """A bound on the magnitude of any reading."""
        return self.ambient + self.amplitude

    def value(self, x: float, y: float, heading: float = 0.0) -> float:
        """Noiseless reading at ``(x, y)`` (the heading does not matter)."""
        dx = x - self._xc
        dy = y - self._yc
        u = dx * self._c + dy * self._s
        s = dy * self._c - dx * self._s
        k = self._kf if u >= 0.0 else self._kn
        return self.ambient + self.amplitude * math.exp(-k * u * u - self._ka * s * s)

    def sample(self, x: float, y: float, heading: float, xi: float) -> float:
        return self.value(x, y, heading)

    def sample_many(self, x, y, cos_h, sin_h, xi=None):
        """:meth:`value` over numpy arrays (see :meth:`GaussianField.sample_many`)."""
        import numpy as np

        dx = x - self._xc
        dy = y - self._yc
        u = dx * self._c + dy * self._s
        s = dy * self._c - dx * self._s
        k = np.where(u >= 0.0, self._kf, self._kn)
        return self.ambient + self.amplitude * np.exp(-k * u * u - self._ka * s * s)

    def describe(self) -> dict:
        return {"kind": "lamp", "peak": list(self.peak), "beam_deg": self.beam_deg,
                "amplitude": self.amplitude, "ambient": self.ambient,
                "spread_far": self.spread_far, "spread_near": self.spread_near,
                "spread_across": self.spread_across}


def _orientation_factor(heading, dx, dy):
    """``max(ORIENTATION_FLOOR, cos(heading - atan2(dy, dx)))`` (thesis eq. 5)."""
    f = math.cos(heading - math.atan2(dy, dx))
    return f if f > ORIENTATION_FLOOR else ORIENTATION_FLOOR


def _orientation_many(np, cos_h, sin_h, dx, dy):
    """:func:`_orientation_factor` over arrays (heading as its unit vector; at the lamp
    itself the factor is ``max(floor, cos_h)``, as ``atan2(0, 0) = 0`` makes it)."""
    d = np.sqrt(dx * dx + dy * dy)
    f = cos_h * dx + sin_h * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(d > 0.0, f / d, cos_h)
    return np.maximum(f, ORIENTATION_FLOOR)


class Oriented:
    """``inner`` (a field without an orientation factor) read through the thesis's factor.

    ``C = f(phi) * inner(x, y)`` with ``f = max(0.1, cos(phi - theta))`` and
    ``theta`` the bearing from ``(x, y)`` to the field's peak, as
    :class:`GaussianField` with ``orientation=True`` (which has it built in).
    """

    __slots__ = ("inner", "peak", "noisy", "normals", "_xc", "_yc")

    directional = True

    def __init__(self, inner):
        if getattr(inner, "directional", False):
            raise BadParameter("%r already depends on the heading: expected a field without "
                               "an orientation factor" % (inner,))
        self.inner = inner
        self.peak = inner.peak
        self.noisy = inner.noisy
        self.normals = inner.normals
        self._xc, self._yc = self.peak

    @property
    def max_reading(self) -> float:
        return self.inner.max_reading

    def value(self, x: float, y: float, heading: float = 0.0) -> float:
        return self.inner.value(x, y, heading) * _orientation_factor(heading, self._xc - x,
                                                                     self._yc - y)

    def sample(self, x: float, y: float, heading: float, xi: float) -> float:
        return self.inner.sample(x, y, heading, xi) * _orientation_factor(heading, self._xc - x,
                                                                          self._yc - y)

    def sample_many(self, x, y, cos_h, sin_h, xi=None):
        import numpy as np

        c = self.inner.sample_many(x, y, cos_h, sin_h, xi)
        return c * _orientation_many(np, cos_h, sin_h, self._xc - x, self._yc - y)

    def describe(self) -> dict:
        d = dict(self.inner.describe())
        d["orientation"] = True
        return d


class SumField:
    """Several lamps whose readings add, plus an ambient level: the light of a room.

    ``SumField(parts, ambient=0.0, peak=None)``: ``parts`` the lamps' fields
    (any of this module's), ``ambient`` a constant reading everywhere (>= 0),
    ``peak`` the capture zone's centre (default the first part's peak)::

        C = ambient + sum_i C_i(x, y, phi)

    Each noisy part takes its own standard normal (``normals`` of them a
    reading, in part order): :meth:`sample` takes them as one float when there
    is one, else as a sequence; :meth:`sample_many` as an array or a list of
    arrays.
    """

    __slots__ = ("parts", "ambient", "peak", "noisy", "normals", "directional", "_flags")

    def __init__(self, parts, ambient=0.0, peak=None):
        parts = tuple(parts)
        if not parts:
            raise BadParameter("a SumField needs at least one lamp")
        self.parts = parts
        self.ambient = _number("ambient", ambient, 0.0)
        self.peak = parts[0].peak if peak is None else _point("peak", peak)
        self._flags = tuple(bool(p.noisy) for p in parts)
        self.normals = sum(p.normals for p in parts)
        if any(p.normals > 1 for p in parts):
            raise BadParameter("a SumField's parts take one normal each at most")
        self.noisy = self.normals > 0
        self.directional = any(p.directional for p in parts)
        _finite(self.max_reading, "%d lamps and ambient=%r" % (len(parts), self.ambient),
                "the brightest reading, every lamp at its peak")

    @property
    def max_reading(self) -> float:
        """A bound on the magnitude of any reading: the parts' bounds and the ambient, added."""
        return self.ambient + sum(p.max_reading for p in self.parts)  # inf if it overflows

    def value(self, x: float, y: float, heading: float = 0.0) -> float:
        c = self.ambient
        for p in self.parts:
            c += p.value(x, y, heading)
        return c

    def sample(self, x: float, y: float, heading: float, xi) -> float:
        c = self.ambient
        if self.normals == 1:
            for p, noisy in zip(self.parts, self._flags):
                c += p.sample(x, y, heading, xi if noisy else 0.0)
            return c
        j = 0
        for p, noisy in zip(self.parts, self._flags):
            if noisy:
                c += p.sample(x, y, heading, xi[j])
                j += 1
            else:
                c += p.sample(x, y, heading, 0.0)
        return c

    def sample_many(self, x, y, cos_h, sin_h, xi=None):
        """:meth:`sample` over numpy arrays (``xi``: an array, a list of arrays, or None)."""
        if xi is not None and self.normals == 1:
            xi = [xi]
        out = None
        j = 0
        for p, noisy in zip(self.parts, self._flags):
            z = None
            if noisy and xi is not None:
                z = xi[j]
                j += 1
            c = p.sample_many(x, y, cos_h, sin_h, z)
            if out is None:
                out = c + self.ambient
            else:
                out += c
        return out

    def describe(self) -> dict:
        return {"kind": "sum", "peak": list(self.peak), "ambient": self.ambient,
                "lamps": [p.describe() for p in self.parts]}


def from_description(desc):
    """The field a ``describe()`` dict describes (every kind of this module), or None for
    a kind it does not know."""
    from sim.profile import ProfileCurve

    kind = desc.get("kind")
    if kind == "gaussian":
        return GaussianField(desc["peak"], desc["amplitude"], desc["decay"], desc["noise"],
                             orientation=desc["orientation"])
    if kind == "profile":
        curve = ProfileCurve(desc["distances_m"], desc["readings"], desc.get("tail_decay"),
                             sds=desc.get("sd"), counts=desc.get("n"))
        field = ProfileField(curve, desc["peak"], desc["noise"])
    elif kind == "lamp":
        field = LampField(desc["peak"], desc["beam_deg"], desc["amplitude"], desc["ambient"],
                          desc["spread_far"], desc["spread_near"], desc["spread_across"])
    elif kind == "sum":
        parts = [from_description(d) for d in desc["lamps"]]
        if any(p is None for p in parts):
            return None
        return SumField(parts, desc["ambient"], desc["peak"])
    else:
        return None
    return Oriented(field) if desc.get("orientation") else field
