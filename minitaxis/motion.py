"""Motion primitives: the phase chosen by the learner -> a velocity command.

===== ======= ========================================================
phase name    command held for the coming interval
===== ======= ========================================================
1     active  ``linear = active_speed``, ``angular`` uniform in
              ``[-heading_noise, heading_noise]`` (small heading noise)
0     passive ``linear = passive_speed``, ``angular = +-rate`` with the
              rate uniform in ``[turn_rate_min, turn_rate_max]`` and the
              direction a fair coin (reorient, "tumble")
===== ======= ========================================================

Each call draws exactly two uniforms from the motion's own random source
(``u_rate``, then ``u_sign``), whatever the phase, so the learner's stream is
never touched and runs replay exactly. Defaults lie within the Create 3
limits of :mod:`minitaxis.robot` and were chosen by measurement with
``tools/sweep.py`` (``docs/study.md``, "How the defaults were chosen"): runs at 0.2 m/s,
tumbles turning at 1.5-1.9 rad/s (near the robot's 1.9 rad/s maximum) in place.
"""

from minitaxis.errors import BadParameter
from minitaxis.prng import own_stream
from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S
from minitaxis.setting import Setting, apply, values

# The one source of the motion settings, their defaults and ranges (within the Create 3 limits).
SETTINGS = (
    Setting("active_speed", 0.2, 0.0, MAX_LINEAR_M_S, "m/s", "forward speed in the active phase "
            "(run)"),
    Setting("heading_noise", 0.1, 0.0, MAX_ANGULAR_RAD_S, "rad/s", "largest angular rate of the "
            "active phase's heading noise"),
    Setting("passive_speed", 0.0, 0.0, MAX_LINEAR_M_S, "m/s", "forward speed in the passive "
            "phase (0: turn in place)"),
    Setting("turn_rate_min", 1.5, 0.0, MAX_ANGULAR_RAD_S, "rad/s", "slowest turn rate of the "
            "passive phase (tumble)"),
    Setting("turn_rate_max", 1.9, 0.0, MAX_ANGULAR_RAD_S, "rad/s", "fastest turn rate of the "
            "passive phase (tumble)"),
)
NAMES = tuple(s.name for s in SETTINGS)
DEFAULTS = dict((s.name, s.default) for s in SETTINGS)

# Search space of ``minitaxis tune``: rows ``(name, low, high, scale)``, scale ``"linear"``,
# ``"log"`` or ``"int"``; within the Create 3 limits. A drawn turn_rate_min above
# turn_rate_max is swapped before use (the run uses the sorted pair). passive_speed and
# heading_noise stay at their defaults (turn in place, straight runs).
SPACE = (
    ("active_speed", 0.05, MAX_LINEAR_M_S, "linear"),
    ("turn_rate_min", 0.3, MAX_ANGULAR_RAD_S, "linear"),
    ("turn_rate_max", 0.3, MAX_ANGULAR_RAD_S, "linear"),
)


class Motion:
    """Maps a phase to ``(linear, angular)``; see the module docstring.

    ``command(phase)`` sets :attr:`linear` (m/s) and :attr:`angular` (rad/s)
    and returns nothing, so a decision allocates nothing.
    """

    __slots__ = NAMES + ("_rng", "linear", "angular")

    def __init__(self, rng=None, **settings):
        apply(self, SETTINGS, settings, "motion")
        if self.turn_rate_min > self.turn_rate_max:
            raise BadParameter("turn_rate_min=%r is above turn_rate_max=%r: expected min <= max"
                               % (self.turn_rate_min, self.turn_rate_max))
        self._rng = own_stream(rng, 1)
        self.linear = 0.0
        self.angular = 0.0

    def command(self, phase):
        """Set :attr:`linear` and :attr:`angular` for ``phase`` (0 or 1)."""
        u_rate = self._rng()
        u_sign = self._rng()
        if phase == 1:
            self.linear = self.active_speed
            self.angular = self.heading_noise * (2.0 * u_rate - 1.0)
        else:
            rate = self.turn_rate_min + (self.turn_rate_max - self.turn_rate_min) * u_rate
            self.linear = self.passive_speed
            self.angular = rate if u_sign < 0.5 else -rate

    def to_dict(self):
        """The settings as a JSON-compatible dict."""
        return values(self, SETTINGS)
