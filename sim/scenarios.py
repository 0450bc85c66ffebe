"""The scenarios of the thesis's study and their settings: four rooms shipped as files.

Each scenario is a room file under ``sim/data/rooms/`` (:mod:`sim.rooms`, the
one description of a world), built by :func:`scenario` with its ``--param``
settings over it; the defaults below are the files' values.

======================== ===========================================================
name                     what the robot senses
======================== ===========================================================
``gaussian-orientation`` thesis eq. 5-7 with the orientation factor: the reading
                         depends on where the robot faces (sensor at the centre)
``gaussian-position``    the same field without the orientation factor: position
                         only
``light-profile``        a measured radial light profile (spline + Gaussian tail;
                         by default the project's EXAMPLE profile) read 0.14 m
                         ahead of the centre, where the front sensor sits
``angled-lamp``          a model of the lab's field: the thesis's lamp was aimed
                         from the corner (6, 6) of a 6 m x 6 m arena towards (0, 6);
                         modelled is the light it casts, not the lamp: a bright spot
                         at (4.5, 5) with the beam axis y = 5 running along -x
                         through it, steep on the lamp side (x > 4.5), smooth
                         beyond (:class:`~sim.fields.LampField`); no light source
                         sits at (6, 6). Walls stop the robot (a bump)
======================== ===========================================================

Starts: the first three use the five of the thesis (section 5.2),
:data:`THESIS_STARTS`, on an open plane. ``angled-lamp`` has five of its own
inside the arena, :data:`LAMP_STARTS`: near the beam's path, as the thesis's
lab runs were ("the gradient just is not visible enough" at (0, 0)), 2.7 to
3.6 m from the bright spot, facing along the beam, away from it, and across.

Settings (``--param NAME=VALUE``; each scenario takes the ones it lists in
:data:`SETTINGS`, with these defaults):

================= ============ ============ ============ ============ =====================
setting           gaussian-*   light-prof.  angled-lamp  unit         meaning
================= ============ ============ ============ ============ =====================
peak_x, peak_y    3.5, 3.5     3.5, 3.5     4.5, 5.0     m            source / bright spot
amplitude         40.0         -            1000.0       reading      L0; lamp above ambient
decay             0.5          -            -            1/m^2        lambda of eq. 7
noise             0.1          0.1          -            reading      sigma of eq. 6-7 (sd at
                                                                      the peak)
profile           -            example      -            path         CSV distance_m,reading
tail_decay        -            matched      -            1/m^2        decay of the tail
beam_deg          -            -            180.0        deg          beam direction
ambient           -            -            20.0         counts       room light
spread_far        -            -            2.5          m            sd along beam, far side
spread_near       -            -            0.8          m            sd along beam, lamp side
spread_across     -            -            1.2          m            sd across the beam
sensor_offset     0.0          0.14         0.14         m            sensor ahead of centre
sensor_noise      0.0          0.0          2.0          reading      additive sd per reading
quantum           0.0          0.0          1.0          reading      round to multiples (0 off;
                                                                      1 = integer counts)
capture_radius    1.0          1.0          1.0          m            arrival zone
crossing_radius   0.1          0.1          0.1          m            "exact" crossing
================= ============ ============ ============ ============ =====================
"""

import math
import os

from minitaxis.errors import BadParameter
from minitaxis.setting import NUMBER, OPTIONAL, TEXT, Setting
from sim import rooms
from sim.profile import EXAMPLE_PROFILE

__all__ = ["scenario", "NAMES", "SETTINGS", "THESIS_STARTS", "LAMP_STARTS",
           "ARENA_M", "setting_names", "DESCRIPTIONS", "ROOM"]

NAMES = ("gaussian-orientation", "gaussian-position", "light-profile", "angled-lamp")

ROOM = "room"
"""The scenario setting that names a room file (``--room FILE.toml`` sets it): the scenario
is then that file's room, the other settings over it."""

# The shipped files, parsed once; their rooms give the defaults.
_DOCS = dict((name, rooms._read(rooms.shipped(name))) for name in NAMES)
_ROOMS = dict((name, rooms.build(_DOCS[name], name=name, base_dir=rooms.ROOMS_DIR,
                                 source=rooms.shipped(name)))
              for name in NAMES)

# (x m, y m, heading deg): thesis section 5.2
THESIS_STARTS = _ROOMS["gaussian-orientation"].starts
# inside the 6 m x 6 m arena, near the beam's path (see the module docstring)
LAMP_STARTS = _ROOMS["angled-lamp"].starts
ARENA_M = _ROOMS["angled-lamp"].arena  # the thesis's lab arena, xmin, ymin, xmax, ymax

# setting -> (unit, what it is), per scenario (the defaults are the room files'); the
# profile's None is the room's own (the shipped example), the tail's None the matched decay
_COMMON = (("capture_radius", "m", "arrival zone"), ("crossing_radius", "m", "exact crossing"))
_SENSOR = (("sensor_offset", "m", "sensor ahead of the centre"),
           ("sensor_noise", "reading", "additive sd per reading"),
           ("quantum", "reading", "readings rounded to multiples (0 off; 1 = integer counts)"))
_GAUSS = (("peak_x", "m", "source"), ("peak_y", "m", "source"),
          ("amplitude", "reading", "L0 of thesis eq. 6"),
          ("decay", "1/m^2", "lambda of thesis eq. 7"),
          ("noise", "reading", "sigma of thesis eq. 6-7 (sd at the peak)")) + _SENSOR + _COMMON
_UNITS = {
    "gaussian-orientation": _GAUSS,
    "gaussian-position": _GAUSS,
    "light-profile": (
        ("profile", "path", "CSV distance_m,reading; default the shipped example"),
        ("tail_decay", "1/m^2", "decay of the tail; default matches the spline's slope"),
        ("peak_x", "m", "source"), ("peak_y", "m", "source"),
        ("noise", "reading", "sigma at the peak"),
    ) + _SENSOR + _COMMON,
    "angled-lamp": (
        ("peak_x", "m", "bright spot"), ("peak_y", "m", "bright spot"),
        ("beam_deg", "deg", "beam direction"), ("amplitude", "counts", "lamp above ambient"),
        ("ambient", "counts", "room light"), ("spread_far", "m", "sd along the beam, far side"),
        ("spread_near", "m", "sd along the beam, lamp side"),
        ("spread_across", "m", "sd across the beam"),
        ("sensor_offset", "m", "sensor ahead of the centre"),
        ("sensor_noise", "counts", "additive sd per reading"),
        ("quantum", "counts", "readings rounded to multiples (1 = integer counts)"),
    ) + _COMMON,
}
_OWN_DEFAULT = {"profile": None, "tail_decay": None}
_KINDS = {"profile": TEXT, "tail_decay": OPTIONAL}
# Each scenario's settings (``--param NAME=VALUE``), as Setting records.
SETTINGS = dict(
    (name, tuple(Setting(n, _OWN_DEFAULT[n] if n in _OWN_DEFAULT else _ROOMS[name].settings[n],
                         unit=unit, description=what, kind=_KINDS.get(n, NUMBER))
                 for n, unit, what in spec))
    for name, spec in _UNITS.items())


def _lamp_description(peak, beam_deg):
    """What angled-lamp models, from its settings: the field about the bright spot (no
    lamp is placed; the lamp side is where it would be)."""
    b = beam_deg % 360.0
    aligned = {0.0: ("+x", "y = %g" % peak[1], "x < %g" % peak[0]),
               90.0: ("+y", "x = %g" % peak[0], "y < %g" % peak[1]),
               180.0: ("-x", "y = %g" % peak[1], "x > %g" % peak[0]),
               270.0: ("-y", "x = %g" % peak[0], "y > %g" % peak[1])}
    if b in aligned:
        direction, axis, side = aligned[b]
        side = "lamp side (%s)" % side
    else:
        direction, axis, side = "%g deg" % b, "through the spot at %g deg" % b, "lamp side"
    x0, y0, x1, y1 = ARENA_M
    return ("lamp beam along %s: bright spot (%g, %g), beam axis %s, steep on the %s, smooth "
            "beyond; %g m x %g m walled arena" % (direction, peak[0], peak[1], axis, side,
                                                   x1 - x0, y1 - y0))


def _default(name, setting):
    return dict((s.name, s.default) for s in SETTINGS[name])[setting]


# One line per scenario (with its default settings), for tables and --help.
DESCRIPTIONS = {
    "gaussian-orientation": _ROOMS["gaussian-orientation"].description,
    "gaussian-position": _ROOMS["gaussian-position"].description,
    "light-profile": _ROOMS["light-profile"].description,
    "angled-lamp": _lamp_description((_default("angled-lamp", "peak_x"),
                                      _default("angled-lamp", "peak_y")),
                                     _default("angled-lamp", "beam_deg")),
}


def setting_names(name=None):
    """The setting names of scenario ``name``, or of all scenarios (sorted, unique)."""
    if name is None:
        return tuple(sorted(set(s.name for spec in SETTINGS.values() for s in spec)))
    _check_name(name)
    return tuple(s.name for s in SETTINGS[name])


def _check_name(name):
    if name not in SETTINGS:
        raise BadParameter("unknown scenario %r: expected one of %s" % (name, ", ".join(NAMES)))


def _profile_description(path):
    """The light-profile description: "example" only for the shipped example profile."""
    if path is None or os.path.realpath(path) == os.path.realpath(EXAMPLE_PROFILE):
        return DESCRIPTIONS["light-profile"]
    return "measured light profile from %s, spline + Gaussian tail, front sensor" % (path,)


def _num(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise BadParameter("%s=%r is invalid: expected a finite number" % (name, value))
    return float(value)


def scenario(name, **settings):
    """Build scenario ``name`` with some settings changed (see the module docstring): its
    shipped room file with the settings over it, a :class:`~sim.rooms.Room`.

    With the setting ``room`` (a path), the scenario is that room file's room,
    named ``name``, the other settings over it (:func:`sim.rooms.load`).
    Unknown names or settings and bad values raise
    :class:`~minitaxis.errors.BadParameter` naming them.
    """
    if ROOM in settings:
        path = settings.pop(ROOM)
        if not isinstance(path, str) or not path.strip():
            raise BadParameter("room=%r is invalid: expected a path to a room file (TOML)"
                               % (path,))
        return rooms.load(path, name=name, **settings)
    _check_name(name)
    spec = SETTINGS[name]
    known = dict((s.name, s.default) for s in spec)
    for key in settings:
        if key not in known:
            raise BadParameter("unknown setting %r for scenario %s: expected one of %s"
                               % (key, name, ", ".join(s.name for s in spec)))
    values = dict(known)
    values.update(settings)
    for key, value in values.items():
        if key not in ("profile", "tail_decay"):
            values[key] = _num(key, value)
    if values.get("tail_decay") is not None:
        values["tail_decay"] = _num("tail_decay", values["tail_decay"])
    changed = dict((k, v) for k, v in values.items() if k in settings)
    if name == "light-profile":
        description = _profile_description(values["profile"])
        if values["profile"] is None:
            changed.pop("profile", None)  # the room's own: the shipped example
    elif name == "angled-lamp":
        description = _lamp_description((values["peak_x"], values["peak_y"]),
                                        values["beam_deg"])
    else:
        description = DESCRIPTIONS[name]
    room = rooms.build(_DOCS[name], name=name, base_dir=rooms.ROOMS_DIR, settings=changed,
                       description=description, settings_names=True)
    room.settings = values
    return room
