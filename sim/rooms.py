"""Rooms: the one description of a simulated world, as data (a TOML file).

A room holds the lamps (their readings add), the arena and its walls, the
sensor model and where runs start. Every command that simulates (``sim``,
``compare``, ``tune``, ``twin``) reads its world from a room: the thesis's four
scenarios are rooms shipped under ``sim/data/rooms/`` (:mod:`sim.scenarios`
builds them), and ``--room FILE.toml`` reads your own. ``docs/rooms.md`` is
the user's guide; the schema in short:

================ =================== ======================================================
table            key                 meaning (unit; default)
================ =================== ======================================================
(top level)      ``name``            the room's name in tables and file names (letters,
                                     digits, ``-_.``; default the file's stem)
                 ``description``     one line for tables (default: made from the lamps)
``[arena]``      ``width``,          the walled floor, m; without ``[arena]`` the open
                 ``height``          plane
                 ``origin``          ``[x, y]`` of its lower-left corner (``[0, 0]``)
``[[lamp]]``     ``x``, ``y``        where the lamp's light peaks, m (required)
(one or more)    ``amplitude``,      a Gaussian lamp: ``amplitude * exp(-decay d^2)``
                 ``decay``           (reading at the peak; 1/m^2)
                 ``profile``         or a measured radial profile (CSV of
                                     ``minitaxis profile``; relative to the room file),
                 ``tail_decay``      its tail's decay (1/m^2; default: matched)
                 ``beam_deg``,       or a beam (the angled lamp): direction of the beam
                 ``spread_far``,     axis away from the lamp (deg), sd along it on the
                 ``spread_near``,    smooth far side and the steep lamp side, sd across
                 ``spread_across``   it, m; with ``amplitude``
                 ``flicker``         sd of a Gaussian or profile lamp's brightness at its
                                     peak, per reading (the thesis's sigma, eq. 7; 0)
                 ``target``          true on the lamp that counts (default: the brightest;
                                     every other lamp is a decoy)
``[sensor]``     ``offset``          ambient light: a reading added everywhere (0)
                 ``noise_sd``        sd of additive noise per reading (0)
                 ``shot_noise``      ``k`` of shot noise, sd ``k sqrt(reading)`` (0)
                 ``noise``           ``"recorded"``: also the spread the profile's ``sd``
                                     column recorded at the sensor's distance
                 ``quantum``         round readings to multiples of it (0: off)
                 ``saturation``      the largest reading, a full scale (none)
                 ``orientation``     the thesis's orientation factor on every lamp (false)
                 ``sensor_offset``   sensor this far ahead of the centre, m (0)
``[starts]``     ``poses``           ``[[x, y, heading_deg], ...]``: listed starts
                 ``random``          true: ``count`` random starts per seed set (5),
                 ``min_distance``,   uniform over the floor between these distances from
                 ``max_distance``    the target (m; 0 and the arena's farthest point),
                                     heading uniform; drawn from the run's seed
``[zones]``      ``capture_radius``  the arrival zone around each lamp, m (1.0)
                 ``crossing_radius`` the exact crossing, m (0.1)
================ =================== ======================================================

Every number is checked (finite, in range, coordinates within
:data:`MAX_COORD_M`); an unknown key, a lamp without a position, two targets, a
missing profile, a start outside the arena, a ring of random starts that
misses it or a target whose zone does not reach the floor is one :class:`~minitaxis.errors.BadParameter` line naming the file
and the key. Files are read by :func:`minitaxis.files.load_toml`.

API::

    from sim import rooms
    room = rooms.load("my-room.toml", sensor_noise=0.05)   # settings as --param
    room.field.value(x, y, heading)          # the light, noiseless (every lamp + ambient)
    room.start(0, seed=7)                    # (x, y, heading_deg) of a run
    room.sensor(world, rng)                  # the scalar engine's sensor port
    room.batch_sensor()                      # the batch engine's
    room.ended_at(x, y)                      # "target", "decoy" or None

Settings (``--param NAME=VALUE``) change a room as they change a thesis
scenario: :data:`LAMP_SETTINGS` the target lamp's keys, :data:`SENSOR_SETTINGS`
and :data:`ZONE_SETTINGS` the sensor's and the zones'.
"""

import math
import os
import re

from minitaxis import files, seeding
from minitaxis.errors import BadParameter
from minitaxis.robot import BODY_RADIUS_M
from sim import zones
from sim.fields import GaussianField, LampField, Oriented, ProfileField, SumField, check_sensor
from sim.profile import load_profile
from sim.sensor_model import MAX_SENSOR_OFFSET_M, SensorModel

__all__ = ["Room", "Lamp", "RandomStarts", "load", "build", "setting_names", "ROOMS_DIR",
           "LAMP_SETTINGS", "SENSOR_SETTINGS", "ZONE_SETTINGS", "MAX_COORD_M", "shipped"]

ROOMS_DIR = os.path.join(os.path.dirname(__file__), "data", "rooms")
MAX_COORD_M = 1e4
"""The largest coordinate, size or distance a room holds, m (10 km: beyond any floor)."""
MAX_HEADING_DEG = 360.0  # |heading| and |beam direction| in degrees
MAX_LAMPS = 64
MAX_STARTS = 1000  # random start slots per seed set
DEFAULT_RANDOM_STARTS = 5  # as the thesis's five
_TRIES = 100000  # rejection draws for one random start (the ring is checked to meet the floor)
_CHECK_DRAWS = 4096  # draws of the load-time check that the ring meets the floor
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,63}\Z")

TOP_KEYS = ("name", "description", "arena", "lamp", "sensor", "starts", "zones")
ARENA_KEYS = ("width", "height", "origin")
LAMP_KEYS = {
    "gaussian": ("x", "y", "amplitude", "decay", "flicker", "target"),
    "profile": ("x", "y", "profile", "tail_decay", "flicker", "target"),
    "beam": ("x", "y", "beam_deg", "amplitude", "spread_far", "spread_near", "spread_across",
             "target"),
}
SENSOR_KEYS = ("offset", "noise_sd", "shot_noise", "noise", "quantum", "saturation",
               "orientation", "sensor_offset")
STARTS_KEYS = ("poses", "random", "min_distance", "max_distance", "count")
ZONE_KEYS = ("capture_radius", "crossing_radius")

# settings (the --param names) -> (table, key) they change; lamp ones change the target
LAMP_SETTINGS = {"peak_x": "x", "peak_y": "y", "amplitude": "amplitude", "decay": "decay",
                 "noise": "flicker", "profile": "profile", "tail_decay": "tail_decay",
                 "beam_deg": "beam_deg", "spread_far": "spread_far",
                 "spread_near": "spread_near", "spread_across": "spread_across"}
SENSOR_SETTINGS = {"ambient": "offset", "sensor_offset": "sensor_offset",
                   "sensor_noise": "noise_sd", "quantum": "quantum", "shot_noise": "shot_noise",
                   "saturation": "saturation"}
ZONE_SETTINGS = {"capture_radius": "capture_radius", "crossing_radius": "crossing_radius"}
_SETTING_OF = dict([(("lamp", k), s) for s, k in LAMP_SETTINGS.items()]
                   + [(("sensor", k), s) for s, k in SENSOR_SETTINGS.items()]
                   + [(("zones", k), s) for s, k in ZONE_SETTINGS.items()])


# -- messages ----------------------------------------------------------------------------

class _Where:
    """How messages name a file and its keys: ``room 'x.toml': [sensor] noise_sd=...``, or
    by setting names (a thesis scenario: ``sensor_noise=...``)."""

    def __init__(self, source=None, settings_names=False):
        self.source = source
        self.settings_names = settings_names

    def name(self, table, key, index=None):
        if self.settings_names and (table, key) in _SETTING_OF:
            return _SETTING_OF[(table, key)]
        if table == "lamp":
            return "[[lamp]] %d %s" % (index + 1, key) if index is not None else "[[lamp]] " + key
        return "[%s] %s" % (table, key) if table else key

    def error(self, message):
        return BadParameter(("room %r: " % self.source if self.source else "") + message)

    def keys(self, table, value, allowed, index=None, what=None):
        """``value`` if it is a table of ``allowed`` keys only."""
        label = what or ("[[lamp]] %d" % (index + 1) if table == "lamp" else "[%s]" % table)
        if not isinstance(value, dict):
            raise self.error("%s is %s: expected a table of %s" % (label, files.shown(value),
                                                                   ", ".join(allowed)))
        for key in value:
            if key not in allowed:
                raise self.error("unknown key %r in %s: expected one of %s"
                                 % (key, label, ", ".join(allowed)))
        return value

    def number(self, table, key, value, low=None, high=None, low_open=False, index=None):
        name = self.name(table, key, index)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error("%s=%r is invalid: expected a number" % (name, value))
        if not math.isfinite(value):
            raise self.error("%s=%r is invalid: expected a finite number" % (name, value))
        if (low is not None and (value <= low if low_open else value < low)) or \
                (high is not None and value > high):
            lo = "" if low is None else "%s %g" % (">" if low_open else ">=", low)
            hi = "" if high is None else "<= %g" % high
            raise self.error("%s=%r is out of range: expected %s" % (
                name, value, " and ".join(p for p in (lo, hi) if p)))
        return float(value)

    def coordinate(self, table, key, value, index=None):
        return self.number(table, key, value, -MAX_COORD_M, MAX_COORD_M, index=index)

    def boolean(self, table, key, value, index=None):
        if not isinstance(value, bool):
            raise self.error("%s=%r is invalid: expected true or false"
                             % (self.name(table, key, index), value))
        return value

    def wrap(self, error):
        """A BadParameter from a field or profile, with the file named."""
        return error if not self.source or str(error).startswith("room ") else \
            self.error(str(error))


# -- lamps -------------------------------------------------------------------------------

class Lamp:
    """One lamp of a room: where its light peaks and how it falls off.

    Attributes: ``kind`` (``"gaussian"``, ``"profile"``, ``"beam"``), ``x``,
    ``y``, ``target`` and the kind's own keys (see the module docstring), as
    numbers; ``curve`` the loaded :class:`~sim.profile.ProfileCurve` of a
    profile lamp; ``brightness`` its reading at the peak.
    """

    __slots__ = ("kind", "x", "y", "target", "amplitude", "decay", "flicker", "profile",
                 "tail_decay", "curve", "beam_deg", "spread_far", "spread_near",
                 "spread_across")

    def __init__(self, kind, x, y, target=None, **values):
        self.kind = kind
        self.x = x
        self.y = y
        self.target = target
        for name in self.__slots__[4:]:
            setattr(self, name, values.get(name))

    @property
    def peak(self):
        return (self.x, self.y)

    @property
    def brightness(self) -> float:
        """The reading at the lamp's peak (above the ambient)."""
        return self.curve.peak_reading if self.kind == "profile" else self.amplitude

    def field(self, orientation=False, ambient=0.0):
        """This lamp alone as a :mod:`sim.fields` field (``ambient``: a beam lamp's level)."""
        if self.kind == "gaussian":
            return GaussianField(self.peak, self.amplitude, self.decay, self.flicker,
                                 orientation=orientation)
        if self.kind == "profile":
            f = ProfileField(self.curve, self.peak, self.flicker)
        else:
            f = LampField(self.peak, self.beam_deg, self.amplitude, ambient, self.spread_far,
                          self.spread_near, self.spread_across)
        return Oriented(f) if orientation else f

    def to_dict(self) -> dict:
        """The lamp in the room file's keys (a profile by its absolute path)."""
        d = {"x": self.x, "y": self.y}
        for key in LAMP_KEYS[self.kind][2:]:
            value = getattr(self, key)
            if value is not None and key != "target":
                d[key] = value
        d["target"] = bool(self.target)
        return d

    def __repr__(self):
        return "Lamp(%s at (%g, %g)%s)" % (self.kind, self.x, self.y,
                                          ", target" if self.target else "")


def _lamp_kind(where, raw, index):
    if "profile" in raw:
        kind = "profile"
    elif "beam_deg" in raw:
        kind = "beam"
    else:
        kind = "gaussian"
    for key in raw:
        if key not in LAMP_KEYS[kind]:
            known = sorted(set(k for keys in LAMP_KEYS.values() for k in keys))
            if key in known:
                raise where.error("%s does not apply to a %s lamp: expected one of %s" % (
                    where.name("lamp", key, index), kind, ", ".join(LAMP_KEYS[kind])))
            raise where.error("unknown key %r in [[lamp]] %d: expected one of %s"
                              % (key, index + 1, ", ".join(known)))
    return kind


def _required(where, raw, key, index, what):
    if key not in raw:
        raise where.error("[[lamp]] %d has no %s: expected %s" % (index + 1, key, what))
    return raw[key]


def _lamp(where, raw, index, base_dir):
    """One validated :class:`Lamp` from its table."""
    where.keys("lamp", raw, sorted(set(k for keys in LAMP_KEYS.values() for k in keys)), index)
    kind = _lamp_kind(where, raw, index)
    if "x" not in raw or "y" not in raw:
        raise where.error("[[lamp]] %d has no position: expected x and y (m)" % (index + 1))
    x = where.coordinate("lamp", "x", raw["x"], index)
    y = where.coordinate("lamp", "y", raw["y"], index)
    target = where.boolean("lamp", "target", raw["target"], index) if "target" in raw else None
    values = {}
    if kind in ("gaussian", "profile"):
        values["flicker"] = where.number("lamp", "flicker", raw.get("flicker", 0.0), 0.0,
                                         index=index)
    if kind in ("gaussian", "beam"):
        values["amplitude"] = where.number(
            "lamp", "amplitude", _required(where, raw, "amplitude", index,
                                           "the reading at its peak"), 0.0, low_open=True,
            index=index)
    if kind == "gaussian":
        values["decay"] = where.number("lamp", "decay", _required(
            where, raw, "decay", index, "decay in 1/m^2 (or a profile, or a beam)"), 0.0,
            low_open=True, index=index)
    elif kind == "beam":
        values["beam_deg"] = where.number("lamp", "beam_deg", raw["beam_deg"], -MAX_HEADING_DEG,
                                          MAX_HEADING_DEG, index=index)
        for key in ("spread_far", "spread_near", "spread_across"):
            values[key] = where.number("lamp", key, _required(where, raw, key, index, "m"),
                                       0.0, MAX_COORD_M, low_open=True, index=index)
    else:
        path = raw["profile"]
        if not isinstance(path, str) or not path.strip():
            raise where.error("%s=%r is invalid: expected a path to a CSV file"
                              % (where.name("lamp", "profile", index), path))
        full = path if os.path.isabs(path) or base_dir is None else os.path.join(base_dir, path)
        tail = raw.get("tail_decay")
        if tail is not None:
            tail = where.number("lamp", "tail_decay", tail, 0.0, low_open=True, index=index)
        try:
            values["curve"] = load_profile(full, tail)
        except BadParameter as e:
            raise where.wrap(e)
        values["profile"] = os.path.abspath(full)
        values["tail_decay"] = tail
    return Lamp(kind, x, y, target, **values)


def _target_index(where, lamps):
    flagged = [i for i, lamp in enumerate(lamps) if lamp.target]
    if len(flagged) > 1:
        raise where.error("lamps %s are all target = true: expected one target (the others "
                          "are decoys)" % " and ".join(str(i + 1) for i in flagged))
    if flagged:
        return flagged[0]
    if all(lamp.target is False for lamp in lamps):
        raise where.error("every lamp says target = false: expected one target")
    candidates = [i for i, lamp in enumerate(lamps) if lamp.target is None]
    return max(candidates, key=lambda i: (lamps[i].brightness, -i))


# -- starts ------------------------------------------------------------------------------

class RandomStarts:
    """Random start poses: ``count`` slots, each run's pose drawn from its seed.

    Uniform over the floor between ``min_distance`` and ``max_distance`` from
    ``centre`` (the target), inside ``box`` (the arena less the body's radius,
    or None), the heading uniform in [-180, 180) degrees. ``len()`` is
    ``count``, as a tuple of listed poses has its length.
    """

    __slots__ = ("count", "min_distance", "max_distance", "centre", "box")

    def __init__(self, count, min_distance, max_distance, centre, box):
        self.count = count
        self.min_distance = min_distance
        self.max_distance = max_distance
        self.centre = centre
        self.box = box

    def __len__(self):
        return self.count

    def _inside(self, x, y):
        b = self.box
        return b is None or (b[0] <= x <= b[2] and b[1] <= y <= b[3])

    def _point(self, u1, u2):
        lo, hi = self.min_distance, self.max_distance
        r = math.sqrt(lo * lo + u1 * (hi * hi - lo * lo))
        a = 2.0 * math.pi * u2
        return self.centre[0] + r * math.cos(a), self.centre[1] + r * math.sin(a)

    def pose(self, seed):
        """``(x, y, heading_deg)`` of the run with ``seed``: :meth:`draw` from
        ``minitaxis.seeding.stream(seed, "start")``."""
        return self.draw(seeding.stream(seed, "start").random)

    def poses(self, seed, count):
        """``count`` poses from the run's stream, one after the other (several robots in one
        run; the first is :meth:`pose`)."""
        rng = seeding.stream(seed, "start").random
        return [self.draw(rng) for _ in range(count)]

    def draw(self, uniform):
        """One pose from ``uniform`` (a zero-argument callable of floats in [0, 1), e.g. a
        ``random.Random``'s or a numpy Generator's ``random``): three uniforms a try (radius,
        angle, heading), rejected until inside the box."""
        for _ in range(_TRIES):
            u1, u2, u3 = uniform(), uniform(), uniform()
            x, y = self._point(u1, u2)
            if self._inside(x, y):
                return (x, y, 360.0 * u3 - 180.0)
        raise BadParameter("no random start found in %d tries: the ring between %g and %g m "
                           "barely meets the arena" % (_TRIES, self.min_distance,
                                                       self.max_distance))

    def to_dict(self) -> dict:
        return {"random": True, "count": self.count, "min_distance": self.min_distance,
                "max_distance": self.max_distance}


def _box(arena, radius=BODY_RADIUS_M):
    x0, y0, x1, y1 = arena
    return (x0 + radius, y0 + radius, x1 - radius, y1 - radius)


def _starts(where, raw, arena, target):
    where.keys("starts", raw, STARTS_KEYS)
    box = None if arena is None else _box(arena)
    if "poses" in raw:
        for key in ("random", "min_distance", "max_distance", "count"):
            if key in raw:
                raise where.error("[starts] has poses and %s: expected listed poses or "
                                  "random = true, not both" % key)
        poses = raw["poses"]
        if not isinstance(poses, list) or not poses or len(poses) > MAX_STARTS:
            raise where.error("[starts] poses=%s is invalid: expected 1 to %d poses "
                              "[[x, y, heading_deg], ...]"
                              % (files.shown(poses) if not isinstance(poses, list) else
                                 "[...%d poses]" % len(poses), MAX_STARTS))
        out = []
        for i, pose in enumerate(poses):
            if not isinstance(pose, list) or len(pose) != 3:
                raise where.error("[starts] pose %d is %s: expected [x, y, heading_deg]"
                                  % (i + 1, files.shown(pose)))
            x = where.coordinate("starts", "pose %d x" % (i + 1), pose[0])
            y = where.coordinate("starts", "pose %d y" % (i + 1), pose[1])
            h = where.number("starts", "pose %d heading_deg" % (i + 1), pose[2],
                             -MAX_HEADING_DEG, MAX_HEADING_DEG)
            if box is not None and not (box[0] <= x <= box[2] and box[1] <= y <= box[3]):
                raise where.error("[starts] pose %d (%g, %g) is outside the arena %r for a "
                                  "body of radius %g m" % (i + 1, x, y, list(arena),
                                                           BODY_RADIUS_M))
            out.append((x, y, h))
        return tuple(out)
    if not raw.get("random", False):
        raise where.error("[starts] has no poses: expected poses = [[x, y, heading_deg], ...] "
                          "or random = true")
    where.boolean("starts", "random", raw["random"])
    count = raw.get("count", DEFAULT_RANDOM_STARTS)
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_STARTS:
        raise where.error("[starts] count=%r is invalid: expected an integer 1 to %d"
                          % (count, MAX_STARTS))
    lo = where.number("starts", "min_distance", raw.get("min_distance", 0.0), 0.0,
                      MAX_COORD_M)
    if box is None:
        if "max_distance" not in raw:
            raise where.error("[starts] random without an [arena] needs max_distance (m)")
        farthest = None
    else:
        farthest = max(math.hypot(cx - target[0], cy - target[1])
                       for cx in (box[0], box[2]) for cy in (box[1], box[3]))
        if lo > farthest:
            raise where.error("[starts] min_distance=%r is larger than the arena: no point of "
                              "it is farther than %.3f m from the target" % (lo, farthest))
    hi = where.number("starts", "max_distance", raw.get("max_distance", farthest), 0.0,
                      MAX_COORD_M, low_open=True)
    if not hi > lo:
        raise where.error("[starts] max_distance=%r is not above min_distance=%r" % (hi, lo))
    starts = RandomStarts(count, lo, hi, target, box)
    if box is not None:  # the ring must meet the floor: a fixed set of draws finds it
        probe = seeding.stream(0, "start").random
        if not any(starts._inside(*starts._point(probe(), probe()))
                   for _ in range(_CHECK_DRAWS)):
            raise where.error("[starts] the ring %g to %g m from the target misses the arena "
                              "(or barely meets it): expected distances that reach its floor"
                              % (lo, hi))
    return starts


# -- the room ----------------------------------------------------------------------------

class Room:
    """A room, built: its lamps, light field, sensor model, arena, starts and zones.

    Attributes: ``name``, ``description``, ``source`` (the file, or None),
    ``lamps`` (:class:`Lamp`), ``target`` (the lamp that counts), ``decoys``
    (the other lamps' peaks), ``peak`` (the target's), ``field`` (the room's
    light: every lamp and the ambient offset, :mod:`sim.fields`),
    ``sensor_model`` (:class:`~sim.sensor_model.SensorModel`), ``arena``
    (None or ``(xmin, ymin, xmax, ymax)``), ``starts`` (a tuple of ``(x, y,
    heading_deg)`` or :class:`RandomStarts`), ``capture_radius``,
    ``crossing_radius``, ``settings`` (every setting with its value). Shared
    between runs: treat as immutable. ``sensor_offset``, ``sensor_noise`` and
    ``quantum`` are the sensor model's (the names of a scenario's settings).
    """

    def __init__(self, name, lamps, target, sensor_model, field, starts, arena=None,
                 capture_radius=zones.CAPTURE_RADIUS_M, crossing_radius=zones.CROSSING_RADIUS_M,
                 description=None, settings=None, source=None):
        self.name = name
        self.lamps = tuple(lamps)
        self.target = lamps[target]
        self.decoys = tuple(lamp.peak for i, lamp in enumerate(lamps) if i != target)
        self.peak = self.target.peak
        self.sensor_model = sensor_model
        self.field = field
        self.starts = starts
        self.arena = arena
        self.capture_radius = capture_radius
        self.crossing_radius = crossing_radius
        self.description = description or _describe_lamps(self)
        self.settings = dict(settings or {})
        self.source = source

    # the names a scenario's settings had
    @property
    def sensor_offset(self) -> float:
        return self.sensor_model.sensor_offset

    @property
    def sensor_noise(self) -> float:
        return self.sensor_model.noise_sd

    @property
    def quantum(self) -> float:
        return self.sensor_model.quantum

    @property
    def random_starts(self) -> bool:
        """Whether the starts are drawn from each run's seed."""
        return isinstance(self.starts, RandomStarts)

    def start(self, index, seed=None):
        """Start ``index`` (0-based) as ``(x, y, heading_deg)``; with random starts, the
        pose of the run with ``seed`` (required then)."""
        if isinstance(index, bool) or not isinstance(index, int) \
                or not 0 <= index < len(self.starts):
            raise BadParameter("start %r of %s is invalid: expected 0..%d"
                               % (index, self.name, len(self.starts) - 1))
        if self.random_starts:
            if isinstance(seed, bool) or not isinstance(seed, int):
                raise BadParameter("start %d of %s is random: expected the run's seed, got %r"
                                   % (index, self.name, seed))
            return self.starts.pose(seed)
        return self.starts[index]

    def sensor(self, world, rng, offset=None):
        """The scalar engine's sensor port for ``world`` (normals from ``rng``, the run's
        world stream); ``offset`` overrides the mounting offset (:mod:`sim.stereo`)."""
        return self.sensor_model.port(world, self.field, rng, offset)

    def batch_sensor(self):
        """The batch engine's sensor (:class:`sim.batch_world.BatchSensor`; numpy)."""
        from sim.batch_world import BatchSensor

        return BatchSensor.from_model(self.field, self.sensor_model)

    def ended_at(self, x, y):
        """Where a run whose robot ends at ``(x, y)`` ended: ``"target"``, ``"decoy"``, None."""
        return zones.ended_at(x, y, self.peak, self.decoys, self.capture_radius)

    def to_dict(self) -> dict:
        """The room as a room file's document (profiles by absolute path): ``build`` of it
        gives this room again."""
        d = {"name": self.name, "description": self.description,
             "lamp": [lamp.to_dict() for lamp in self.lamps],
             "sensor": self.sensor_model.to_dict(),
             "starts": self.starts.to_dict() if self.random_starts
             else {"poses": [list(p) for p in self.starts]},
             "zones": {"capture_radius": self.capture_radius,
                       "crossing_radius": self.crossing_radius}}
        if self.arena is not None:
            x0, y0, x1, y1 = self.arena
            d["arena"] = {"width": x1 - x0, "height": y1 - y0, "origin": [x0, y0]}
        return d

    def describe(self) -> dict:
        """JSON-compatible description: enough for a report to redraw the field and zones
        (``room``: the whole room, :meth:`to_dict`, with ``decoys``)."""
        room = self.to_dict()
        room["decoys"] = [list(p) for p in self.decoys]
        if self.source:
            room["source"] = self.source
        return {
            "name": self.name,
            "description": self.description,
            "peak": list(self.peak),
            "capture_radius_m": self.capture_radius,
            "crossing_radius_m": self.crossing_radius,
            "arena": None if self.arena is None else list(self.arena),
            "starts": [] if self.random_starts else [list(s) for s in self.starts],
            "sensor": {"offset_m": self.sensor_offset, "noise": self.sensor_noise,
                       "quantum": self.quantum},
            "field": self.field.describe(),
            "settings": dict(self.settings),
            "room": room,
        }

    def __repr__(self):
        return "Room(%r)" % self.name


def _describe_lamps(room):
    """A one-line description made from a room's lamps and sensor."""
    kinds = {"gaussian": "Gaussian", "profile": "profile", "beam": "beam"}
    t = room.target
    parts = ["%s lamp at (%g, %g)" % (kinds[t.kind], t.x, t.y)]
    if room.decoys:
        parts.append("%d decoy%s" % (len(room.decoys), "" if len(room.decoys) == 1 else "s"))
    m = room.sensor_model
    noise = [n for n, on in (("additive", m.noise_sd), ("shot", m.shot_noise),
                             ("recorded", m.recorded)) if on]
    if noise:
        parts.append("%s noise" % "+".join(noise))
    if room.random_starts:
        parts.append("random starts")
    return "room: " + ", ".join(parts)


# -- building ----------------------------------------------------------------------------

def _apply(where, raw, overrides):
    """``raw`` (a lamp's or a table's keys) with ``overrides`` ``{key: value}`` set; None
    removes a key (a profile's matched tail)."""
    out = dict(raw)
    for key, value in overrides.items():
        if value is None:
            out.pop(key, None)
        else:
            out[key] = value
    return out


def _split_settings(where, settings, kind):
    """``settings`` (--param names) as ``{"lamp"|"sensor"|"zones": {key: value}}``."""
    groups = {"lamp": {}, "sensor": {}, "zones": {}}
    for name, value in settings.items():
        if name in LAMP_SETTINGS:
            key = LAMP_SETTINGS[name]
            if key not in LAMP_KEYS[kind]:
                raise where.error("setting %s does not apply to the target, a %s lamp: "
                                  "expected one of %s" % (name, kind, ", ".join(
                                      setting_names_of(kind))))
            if key == "profile" and value is not None and not isinstance(value, str):
                raise where.error("profile=%r is invalid: expected a path to a CSV file"
                                  % (value,))
            groups["lamp"][key] = value  # a profile given here is relative to the cwd
        elif name in SENSOR_SETTINGS:
            groups["sensor"][SENSOR_SETTINGS[name]] = value
        elif name in ZONE_SETTINGS:
            groups["zones"][ZONE_SETTINGS[name]] = value
        else:
            raise where.error("unknown setting %r: expected one of %s"
                              % (name, ", ".join(setting_names_of(kind))))
    return groups


def setting_names_of(kind):
    """The settings a room whose target is a ``kind`` lamp takes, in table order."""
    lamp = [s for s, k in LAMP_SETTINGS.items() if k in LAMP_KEYS[kind]]
    return tuple(lamp + list(SENSOR_SETTINGS) + list(ZONE_SETTINGS))


def setting_names(room):
    """The settings (``--param`` names) that change ``room`` (a :class:`Room`)."""
    return setting_names_of(room.target.kind)


def _settings_of(room):
    """Every setting of ``room`` with its value (for ``describe()``)."""
    out = {}
    t, m = room.target, room.sensor_model
    for name in setting_names(room):
        if name in LAMP_SETTINGS:
            out[name] = getattr(t, LAMP_SETTINGS[name])
        elif name in ZONE_SETTINGS:
            out[name] = getattr(room, ZONE_SETTINGS[name])
        else:
            out[name] = getattr(m, SENSOR_SETTINGS[name])
    return out


def _sensor(where, raw, lamps):
    where.keys("sensor", raw, SENSOR_KEYS)
    recorded = ()
    if "noise" in raw:
        if raw["noise"] != "recorded":
            raise where.error("[sensor] noise=%r is invalid: expected \"recorded\" (the "
                              "profile's spread; noise_sd sets additive noise)" % (raw["noise"],))
        recorded = tuple((lamp.x, lamp.y, lamp.curve) for lamp in lamps
                         if lamp.kind == "profile" and lamp.curve.has_sd)
        if not recorded:
            raise where.error("[sensor] noise = \"recorded\" needs a lamp whose profile has an "
                              "sd column (what minitaxis profile writes)")
    values = {}
    for key in ("offset", "noise_sd", "shot_noise", "quantum"):
        if key in raw:
            values[key] = where.number("sensor", key, raw[key], 0.0)
    if raw.get("saturation") is not None:
        values["saturation"] = where.number("sensor", "saturation", raw["saturation"], 0.0,
                                            low_open=True)
    if "orientation" in raw:
        values["orientation"] = where.boolean("sensor", "orientation", raw["orientation"])
    if "sensor_offset" in raw:
        values["sensor_offset"] = where.number("sensor", "sensor_offset", raw["sensor_offset"],
                                               -MAX_SENSOR_OFFSET_M, MAX_SENSOR_OFFSET_M)
    labels = dict((key, where.name("sensor", key)) for key in SENSOR_KEYS)
    try:
        return SensorModel(recorded=recorded, labels=labels, **values)
    except BadParameter as e:
        raise where.wrap(e)


def _arena(where, raw):
    where.keys("arena", raw, ARENA_KEYS)
    for key in ("width", "height"):
        if key not in raw:
            raise where.error("[arena] has no %s: expected width and height (m)" % key)
    w = where.number("arena", "width", raw["width"], 0.0, MAX_COORD_M, low_open=True)
    h = where.number("arena", "height", raw["height"], 0.0, MAX_COORD_M, low_open=True)
    if not (w > 2 * BODY_RADIUS_M and h > 2 * BODY_RADIUS_M):
        raise where.error("[arena] %g m x %g m is too small for a body of radius %g m"
                          % (w, h, BODY_RADIUS_M))
    origin = raw.get("origin", [0.0, 0.0])
    if not isinstance(origin, list) or len(origin) != 2:
        raise where.error("[arena] origin=%r is invalid: expected [x, y] (m)" % (origin,))
    x0 = where.coordinate("arena", "origin x", origin[0])
    y0 = where.coordinate("arena", "origin y", origin[1])
    return (x0, y0, x0 + w, y0 + h)


def _zones(where, raw):
    where.keys("zones", raw, ZONE_KEYS)
    rc = where.number("zones", "capture_radius", raw.get("capture_radius",
                                                         zones.CAPTURE_RADIUS_M),
                      0.0, zones.MAX_RADIUS_M, low_open=True)
    cr = where.number("zones", "crossing_radius", raw.get("crossing_radius",
                                                          zones.CROSSING_RADIUS_M),
                      0.0, zones.MAX_RADIUS_M, low_open=True)
    if not cr <= rc:
        raise where.error("%s=%r, %s=%r: expected 0 < crossing <= capture" % (
            where.name("zones", "crossing_radius"), cr, where.name("zones", "capture_radius"),
            rc))
    return rc, cr


def _field(lamps, model):
    """The room's light: one lamp's own field when that says it all (the thesis's
    scenarios: the same objects as before rooms), else a :class:`~sim.fields.SumField`."""
    target = next(lamp for lamp in lamps if lamp.target)
    ambient = model.offset
    if len(lamps) == 1:
        lamp = lamps[0]
        if not ambient:
            return lamp.field(model.orientation)
        if lamp.kind == "beam" and not model.orientation:
            return lamp.field(False, ambient)  # the angled lamp's own ambient level
    return SumField([lamp.field(model.orientation) for lamp in lamps], ambient, target.peak)


def build(doc, name=None, base_dir=None, source=None, settings=None, description=None,
          settings_names=False):
    """A :class:`Room` from a room document (the parsed TOML, see the module docstring).

    ``name``: the room's name (default the document's ``name``, else
    ``"room"``); ``base_dir``: what a relative profile path is relative to;
    ``source``: the file, named in messages; ``settings``: ``--param``
    settings over the document; ``description``: overrides the document's;
    ``settings_names``: messages name settings, not keys (a thesis scenario).
    """
    where = _Where(source, settings_names)
    where.keys("", doc, TOP_KEYS, what="the room")
    name = name if name is not None else doc.get("name", "room")
    if not isinstance(name, str) or not _NAME.match(name):
        raise where.error("name=%r is invalid: expected 1 to 64 letters, digits, '-', '_' or "
                          "'.' (not starting with '.' or '-')" % (name,))
    if description is None:
        description = doc.get("description")
        if description is not None and (not isinstance(description, str)
                                        or not description.isprintable()
                                        or len(description) > 200):
            raise where.error("description=%s is invalid: expected one line of at most 200 "
                              "printable characters" % (files.shown(description),))
    raw_lamps = doc.get("lamp")
    if not isinstance(raw_lamps, list) or not raw_lamps or len(raw_lamps) > MAX_LAMPS:
        raise where.error("the room has %s: expected 1 to %d [[lamp]] tables" % (
            "no [[lamp]]" if raw_lamps is None else "lamp=%s" % (
                "[...%d tables]" % len(raw_lamps) if isinstance(raw_lamps, list)
                else files.shown(raw_lamps)), MAX_LAMPS))
    lamps = [_lamp(where, raw, i, base_dir) for i, raw in enumerate(raw_lamps)]
    target = _target_index(where, lamps)
    groups = _split_settings(where, dict(settings or {}), lamps[target].kind)
    if groups["lamp"]:
        base = dict(raw_lamps[target])
        if "profile" in base and base_dir is not None and not os.path.isabs(base["profile"]):
            base["profile"] = os.path.join(base_dir, base["profile"])
        lamps[target] = _lamp(where, _apply(where, base, groups["lamp"]), target, None)
    for i, lamp in enumerate(lamps):
        lamp.target = i == target
    sensor = where.keys("sensor", doc.get("sensor", {}), SENSOR_KEYS)
    model = _sensor(where, _apply(where, sensor, groups["sensor"]), lamps)
    try:
        field = _field(lamps, model)
        names = (where.name("sensor", "noise_sd"), where.name("sensor", "quantum"))
        if model.simple or not model.noisy:
            check_sensor(field, model.noise_sd, model.quantum, names)
        else:
            check_sensor(field, model.max_sd(field.max_reading), model.quantum,
                         ("the sensor's noise sd (noise_sd, shot_noise, the recorded spread)",
                          names[1]))
    except BadParameter as e:
        raise where.wrap(e)
    arena = _arena(where, doc["arena"]) if "arena" in doc else None
    if "starts" not in doc:
        raise where.error("the room has no [starts]: expected poses = [[x, y, heading_deg], "
                          "...] or random = true")
    rc, cr = _zones(where, _apply(where, where.keys("zones", doc.get("zones", {}), ZONE_KEYS),
                                  groups["zones"]))
    if arena is not None:  # the target's zone must meet the floor, or no run can arrive
        box, (px, py) = _box(arena), lamps[target].peak
        gap = math.hypot(max(box[0] - px, 0.0, px - box[2]), max(box[1] - py, 0.0, py - box[3]))
        if gap >= rc:
            raise where.error("the target (lamp %d, its peak at (%g, %g)) is %.3g m from where a "
                              "body of radius %g m can be in the arena %r, not within its "
                              "capture_radius %g m: no run could arrive; expected the target's "
                              "zone to reach the floor" % (target + 1, px, py, gap, BODY_RADIUS_M,
                                                           list(arena), rc))
    starts = _starts(where, doc["starts"], arena, lamps[target].peak)
    room = Room(name, lamps, target, model, field, starts, arena, rc, cr, description,
                source=source)
    room.settings = _settings_of(room)
    return room


def _read(path):
    """The parsed room file (one error line when it is not a TOML file)."""
    return files.load_toml(path, "room")


def _stem_name(path):
    stem = os.path.splitext(os.path.basename(path))[0]
    name = re.sub(r"[^A-Za-z0-9._-]+", "-", stem).lstrip(".-")[:64]
    return name or "room"


def load(path, name=None, **settings):
    """The :class:`Room` in the TOML file ``path``, with ``settings`` (``--param`` names)
    over it. ``name`` overrides the file's ``name`` (default: the file's stem)."""
    path = os.fspath(path)
    doc = _read(path)
    if name is None:
        name = doc.get("name", _stem_name(path)) if isinstance(doc, dict) else None
    return build(doc, name=name, base_dir=os.path.dirname(os.path.abspath(path)),
                 source=path, settings=settings)


def shipped(name):
    """The path of the shipped room ``name`` (``sim/data/rooms/NAME.toml``)."""
    return os.path.join(ROOMS_DIR, name + ".toml")
