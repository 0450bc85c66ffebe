"""The scenarios of the thesis's study (``scenarios.md``) and their settings.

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
from minitaxis.robot import SENSOR_OFFSET_M
from sim.fields import GaussianField, LampField, ProfileField, check_sensor
from sim.profile import EXAMPLE_PROFILE, load_profile
from sim.zones import CAPTURE_RADIUS_M, CROSSING_RADIUS_M

__all__ = ["Scenario", "scenario", "NAMES", "SETTINGS", "THESIS_STARTS", "LAMP_STARTS",
           "ARENA_M", "setting_names", "DESCRIPTIONS"]

# (x m, y m, heading deg): thesis section 5.2
THESIS_STARTS = ((0.0, 0.0, 0.0), (0.0, 0.0, 180.0), (7.0, 0.0, 0.0), (0.0, 7.0, 0.0),
                 (7.0, 7.0, 0.0))
# inside the 6 m x 6 m arena, near the beam's path (see the module docstring)
LAMP_STARTS = ((1.5, 5.0, 0.0), (1.5, 5.0, 180.0), (1.5, 3.0, 0.0), (3.0, 2.0, 90.0),
               (5.5, 2.5, 90.0))
ARENA_M = (0.0, 0.0, 6.0, 6.0)  # the thesis's lab arena, xmin, ymin, xmax, ymax

NAMES = ("gaussian-orientation", "gaussian-position", "light-profile", "angled-lamp")

_COMMON = (
    ("capture_radius", CAPTURE_RADIUS_M, "m, arrival zone"),
    ("crossing_radius", CROSSING_RADIUS_M, "m, exact crossing"),
)
_GAUSS = (
    ("peak_x", 3.5, "m"), ("peak_y", 3.5, "m"), ("amplitude", 40.0, "L0"),
    ("decay", 0.5, "1/m^2, lambda"), ("noise", 0.1, "sigma"),
    ("sensor_offset", 0.0, "m"), ("sensor_noise", 0.0, "sd"), ("quantum", 0.0, "step, 0 off"),
)
SETTINGS = {
    "gaussian-orientation": _GAUSS + _COMMON,
    "gaussian-position": _GAUSS + _COMMON,
    "light-profile": (
        ("profile", None, "CSV path, default the shipped example"),
        ("tail_decay", None, "1/m^2, default matches the spline's slope"),
        ("peak_x", 3.5, "m"), ("peak_y", 3.5, "m"), ("noise", 0.1, "sigma at the peak"),
        ("sensor_offset", SENSOR_OFFSET_M, "m"), ("sensor_noise", 0.0, "sd"),
        ("quantum", 0.0, "step, 0 off"),
    ) + _COMMON,
    "angled-lamp": (
        ("peak_x", 4.5, "m"), ("peak_y", 5.0, "m"), ("beam_deg", 180.0, "deg"),
        ("amplitude", 1000.0, "counts above ambient"), ("ambient", 20.0, "counts"),
        ("spread_far", 2.5, "m"), ("spread_near", 0.8, "m"), ("spread_across", 1.2, "m"),
        ("sensor_offset", SENSOR_OFFSET_M, "m"), ("sensor_noise", 2.0, "counts"),
        ("quantum", 1.0, "counts"),
    ) + _COMMON,
}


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
    return dict((n, d) for n, d, _ in SETTINGS[name])[setting]


# One line per scenario (with its default settings), for tables and --help.
DESCRIPTIONS = {
    "gaussian-orientation": "Gaussian field (thesis eq. 5-7) with the orientation factor",
    "gaussian-position": "Gaussian field (thesis eq. 5-7) without the orientation factor",
    "light-profile": "measured light profile (example), spline + Gaussian tail, front sensor",
    "angled-lamp": _lamp_description((_default("angled-lamp", "peak_x"),
                                      _default("angled-lamp", "peak_y")),
                                     _default("angled-lamp", "beam_deg")),
}


def setting_names(name=None):
    """The setting names of scenario ``name``, or of all scenarios (sorted, unique)."""
    if name is None:
        return tuple(sorted(set(n for spec in SETTINGS.values() for n, _, _ in spec)))
    _check_name(name)
    return tuple(n for n, _, _ in SETTINGS[name])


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


class Scenario:
    """One scenario, built: field, sensor model, arena, starts, metric radii.

    Attributes: ``name``, ``description``, ``field`` (see :mod:`sim.fields`),
    ``peak``, ``starts`` (tuple of ``(x, y, heading_deg)``), ``sensor_offset``,
    ``sensor_noise``, ``quantum``, ``arena`` (None or ``(xmin, ymin, xmax,
    ymax)``), ``capture_radius``, ``crossing_radius``, ``settings`` (every
    setting with its value). Immutable by convention: shared between runs.
    """

    def __init__(self, name, field, starts, settings, arena=None, description=None):
        self.name = name
        self.description = DESCRIPTIONS[name] if description is None else description
        self.field = field
        self.peak = field.peak
        self.starts = tuple(starts)
        self.settings = dict(settings)
        self.sensor_offset = _num("sensor_offset", settings["sensor_offset"])
        self.sensor_noise = _num("sensor_noise", settings["sensor_noise"])
        self.quantum = _num("quantum", settings["quantum"])
        if self.sensor_noise < 0 or self.quantum < 0:
            raise BadParameter("sensor_noise=%r, quantum=%r: expected both >= 0"
                               % (self.sensor_noise, self.quantum))
        # readings that overflow are refused here, where every command builds its scenarios
        check_sensor(field, self.sensor_noise, self.quantum)
        self.capture_radius = _num("capture_radius", settings["capture_radius"])
        self.crossing_radius = _num("crossing_radius", settings["crossing_radius"])
        if not 0.0 < self.crossing_radius <= self.capture_radius:
            raise BadParameter("crossing_radius=%r, capture_radius=%r: expected 0 < crossing "
                               "<= capture" % (self.crossing_radius, self.capture_radius))
        self.arena = arena

    def start(self, index):
        """Start ``index`` (0-based) as ``(x, y, heading_deg)``."""
        if isinstance(index, bool) or not isinstance(index, int) \
                or not 0 <= index < len(self.starts):
            raise BadParameter("start %r of %s is invalid: expected 0..%d"
                               % (index, self.name, len(self.starts) - 1))
        return self.starts[index]

    def describe(self):
        """JSON-compatible description: enough for a report to redraw the field and zones."""
        return {
            "name": self.name,
            "description": self.description,
            "peak": list(self.peak),
            "capture_radius_m": self.capture_radius,
            "crossing_radius_m": self.crossing_radius,
            "arena": None if self.arena is None else list(self.arena),
            "starts": [list(s) for s in self.starts],
            "sensor": {"offset_m": self.sensor_offset, "noise": self.sensor_noise,
                       "quantum": self.quantum},
            "field": self.field.describe(),
            "settings": dict(self.settings),
        }

    def __repr__(self):
        return "Scenario(%r)" % self.name


def scenario(name, **settings):
    """Build scenario ``name`` with some settings changed (see the module docstring).

    Unknown names or settings and bad values raise
    :class:`~minitaxis.errors.BadParameter` naming them.
    """
    _check_name(name)
    spec = SETTINGS[name]
    known = dict((n, d) for n, d, _ in spec)
    for key in settings:
        if key not in known:
            raise BadParameter("unknown setting %r for scenario %s: expected one of %s"
                               % (key, name, ", ".join(n for n, _, _ in spec)))
    values = dict(known)
    values.update(settings)
    for key, value in values.items():
        if key not in ("profile", "tail_decay"):
            values[key] = _num(key, value)
    peak = (values["peak_x"], values["peak_y"])
    if name.startswith("gaussian-"):
        field = GaussianField(peak, values["amplitude"], values["decay"], values["noise"],
                              orientation=(name == "gaussian-orientation"))
        return Scenario(name, field, THESIS_STARTS, values)
    if name == "light-profile":
        profile = values["profile"]
        if profile is not None and not isinstance(profile, str):
            raise BadParameter("profile=%r is invalid: expected a path to a CSV file" % (profile,))
        tail = values["tail_decay"]
        if tail is not None:
            tail = _num("tail_decay", tail)
        curve = load_profile(profile, tail)
        field = ProfileField(curve, peak, values["noise"])
        return Scenario(name, field, THESIS_STARTS, values,
                        description=_profile_description(profile))
    field = LampField(peak, values["beam_deg"], values["amplitude"], values["ambient"],
                      values["spread_far"], values["spread_near"], values["spread_across"])
    return Scenario(name, field, LAMP_STARTS, values, arena=ARENA_M,
                    description=_lamp_description(peak, values["beam_deg"]))
