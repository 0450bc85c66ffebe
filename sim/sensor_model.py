"""The sensor model of a room: what the robot's one light sensor reads of the room's light.

One reading, in this order (both engines):

=========== ==================================================================
step        what happens
=========== ==================================================================
light       the room's field (:mod:`sim.fields`) at the sensor's point,
            ``sensor_offset`` m ahead of the centre: every lamp (with its own
            flicker, one standard normal per flickering lamp, and the
            orientation factor when ``orientation`` is on) plus the ambient
            ``offset``
noise       ``+ sd * xi``, one standard normal ``xi``, with
            ``sd = sqrt(noise_sd^2 + shot_noise^2 * max(light, 0) + r^2)``;
            ``r`` the spread a profile recorded at the sensor's distance from
            its lamp (``noise = "recorded"``; several such lamps add in
            quadrature); no draw when all three are zero
quantum     rounded to the nearest multiple of ``quantum`` (0: off)
saturation  at most ``saturation`` (None: off), as a sensor's full scale
=========== ==================================================================

Readings are not clipped at zero: additive noise may take a dark reading
below it, as in the thesis's study.

:class:`SensorModel` holds the settings (validated; flat numbers, so the batch
engine can hold them per robot: :class:`sim.batch_world.BatchSensor`).
:meth:`SensorModel.port` is the scalar engine's sensor port: the plain
:class:`sim.world.SimSensor` when the model needs nothing beyond additive
noise and a quantum (the thesis's scenarios: its hot path, unchanged), else a
:class:`ModelSensor`.
"""

import math

from minitaxis.errors import BadParameter
from sim.world import SimSensor

__all__ = ["SensorModel", "ModelSensor", "MAX_SENSOR_OFFSET_M"]

MAX_SENSOR_OFFSET_M = 1.0
"""How far from the centre a sensor may sit, m (the Create 3's body radius is about 0.17 m)."""


def _check(name, value, low=0.0, high=None, low_open=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise BadParameter("%s=%r is invalid: expected a finite number" % (name, value))
    if value < low or (low_open and value == low) or (high is not None and value > high):
        raise BadParameter("%s=%r is out of range: expected %s%s" % (
            name, value, "%s %g" % (">" if low_open else ">=", low),
            "" if high is None else " and <= %g" % high))
    return float(value)


class SensorModel:
    """The settings of a room's sensor (see the module docstring).

    ``SensorModel(offset=0.0, noise_sd=0.0, shot_noise=0.0, quantum=0.0,
    saturation=None, orientation=False, sensor_offset=0.0, recorded=())``:
    ``offset`` the ambient reading (the room's field includes it; kept here as
    the setting), ``recorded`` a tuple of ``(x, y, curve)``: the lamps whose
    profile's spread (:meth:`sim.profile.ProfileCurve.sd_at`) the noise takes.
    ``labels`` maps a setting to the name messages use for it.
    """

    __slots__ = ("offset", "noise_sd", "shot_noise", "quantum", "saturation", "orientation",
                 "sensor_offset", "recorded")

    def __init__(self, offset=0.0, noise_sd=0.0, shot_noise=0.0, quantum=0.0, saturation=None,
                 orientation=False, sensor_offset=0.0, recorded=(), labels=None):
        label = (labels or {}).get
        self.offset = _check(label("offset", "offset"), offset)
        self.noise_sd = _check(label("noise_sd", "noise_sd"), noise_sd)
        self.shot_noise = _check(label("shot_noise", "shot_noise"), shot_noise)
        self.quantum = _check(label("quantum", "quantum"), quantum)
        self.saturation = None if saturation is None else _check(
            label("saturation", "saturation"), saturation, 0.0, low_open=True)
        if self.saturation is not None and self.saturation <= self.offset:
            raise BadParameter("%s=%r is at or below the ambient %s=%r: every reading would be "
                               "the full scale; expected a saturation above the ambient level"
                               % (label("saturation", "saturation"), saturation,
                                  label("offset", "offset"), offset))
        if not isinstance(orientation, bool):
            raise BadParameter("%s=%r is invalid: expected true or false"
                               % (label("orientation", "orientation"), orientation))
        self.orientation = orientation
        self.sensor_offset = _check(label("sensor_offset", "sensor_offset"), sensor_offset,
                                    -MAX_SENSOR_OFFSET_M, MAX_SENSOR_OFFSET_M)
        self.recorded = tuple(recorded)

    @property
    def noisy(self) -> bool:
        """Whether a reading draws a normal for the sensor's noise."""
        return bool(self.noise_sd or self.shot_noise or self.recorded)

    @property
    def simple(self) -> bool:
        """Whether :class:`sim.world.SimSensor` reads it (additive noise and a quantum only)."""
        return not (self.shot_noise or self.recorded) and self.saturation is None

    def max_sd(self, top: float) -> float:
        """A bound on the noise's sd where the light is at most ``top``."""
        if not (self.shot_noise or self.recorded):  # the ports add noise_sd * a normal
            return self.noise_sd
        rec = max([max(curve.sds) for _, _, curve in self.recorded] + [0.0])
        # the variance as the ports form it, by products (a square beyond the float range is
        # inf, so the bound is too, and the room is refused; ** raised OverflowError)
        var = (self.noise_sd * self.noise_sd + self.shot_noise * self.shot_noise * max(top, 0.0)
               + len(self.recorded) * rec * rec)
        return math.sqrt(var)

    def port(self, world, field, rng, offset=None):
        """The scalar engine's sensor port over ``world`` reading ``field`` (the room's
        light) with normals from ``rng``; ``offset`` overrides ``sensor_offset``."""
        off = self.sensor_offset if offset is None else offset
        if self.simple and field.normals <= 1:
            return SimSensor(world, field, off, self.noise_sd, self.quantum, rng)
        return ModelSensor(world, field, self, rng, off)

    def to_dict(self) -> dict:
        """The settings in the room file's ``[sensor]`` names (``noise`` when recorded)."""
        d = {"offset": self.offset, "noise_sd": self.noise_sd, "shot_noise": self.shot_noise,
             "quantum": self.quantum, "orientation": self.orientation,
             "sensor_offset": self.sensor_offset}
        if self.saturation is not None:
            d["saturation"] = self.saturation
        if self.recorded:
            d["noise"] = "recorded"
        return d

    def __repr__(self):
        return "SensorModel(%s)" % ", ".join("%s=%r" % kv for kv in self.to_dict().items())


class ModelSensor(SimSensor):
    """Sensor port with the whole model: several flickering lamps, shot noise, the recorded
    spread and saturation (see the module docstring); :class:`sim.world.SimSensor`'s draws,
    in its order: the field's normals, then the sensor's."""

    __slots__ = ("shot2", "saturation", "recorded", "_k", "_sensor_noise")

    def __init__(self, world, field, model, rng, offset=None):
        off = model.sensor_offset if offset is None else offset
        super().__init__(world, field, off, model.noise_sd, model.quantum, rng)
        self.shot2 = model.shot_noise * model.shot_noise
        self.saturation = model.saturation
        self.recorded = model.recorded
        self._k = field.normals
        self._sensor_noise = model.noisy

    def read(self):
        w = self.world
        h = w.heading
        off = self.offset
        if off:
            px, py = w.x + off * math.cos(h), w.y + off * math.sin(h)
        else:
            px, py = w.x, w.y
        k = self._k
        if k == 0:
            xi = 0.0
        elif k == 1:
            xi = self._normal()
        else:
            xi = [self._normal() for _ in range(k)]
        c = self._sample(px, py, h, xi)
        if self._sensor_noise:
            if self.shot2 or self.recorded:
                var = self.noise * self.noise
                if c > 0.0:
                    var += self.shot2 * c
                for xc, yc, curve in self.recorded:
                    s = curve.sd_at(math.hypot(px - xc, py - yc))
                    var += s * s
                c += math.sqrt(var) * self._normal()
            else:
                c += self.noise * self._normal()
        q = self.quantum
        if q:
            c = q * math.floor(c / q + 0.5)
        sat = self.saturation
        if sat is not None and c > sat:
            c = sat
        return c
