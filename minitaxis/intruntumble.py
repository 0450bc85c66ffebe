"""Run-and-tumble in integers, for microcontrollers: :class:`IntMotion` and :class:`IntRunTumble`.

The study's fastest controller (``minitaxis.baselines.run_tumble``: run while
the reading rises, tumble otherwise, the learner's phases and motion) with
every value on the decision path a small int (below 2**30), so that on
MicroPython a decision allocates nothing and every port (single or double
precision, 32 or 64 bits) gives the same bits, as :class:`IntLearner` does.

Units: speeds in **mm/s**, turn rates in **mrad/s** (ints). The settings are
those of :class:`minitaxis.Motion`, in its units (m/s, rad/s), checked by
the same ranges and converted once to the nearest mm/s or mrad/s.

:class:`IntMotion`, ``command(phase)``: two draws ``n_rate, n_sign``, ints in
``[0, 2**24)`` from the integer source (in this order, whatever the phase, as
``Motion`` draws ``u_rate, u_sign``):

===== ===================================================================
phase command (``D = 2**24``)
===== ===================================================================
1     ``linear = active_speed``;
      ``angular = floor(heading_noise * (2 n_rate - D) / D)``
0     ``linear = passive_speed``; ``rate = turn_rate_min +
      floor((turn_rate_max - turn_rate_min) * n_rate / D)``;
      ``angular = rate if n_sign < D / 2 else -rate``
===== ===================================================================

These are ``Motion``'s formulas for ``u = n / D``, rounded down to a whole
mrad/s (within 1.5 mrad/s of the float command with the settings rounded to
mm/s and mrad/s); each product is computed exactly from 12-bit limbs.

:class:`IntRunTumble`, ``act(reading)``, ``f`` the phase that produced the
reading: ``r = 1 if reading > previous else 0`` (first reading: ``r = 0``, the
initial phase kept); the new phase is ``r``; ``state = 2 f + r``; ``action = 1``
when the phase switched; ``reward = 0``; then ``motion.command(phase)``, and
``linear``, ``angular`` are the motion's. Readings are ints or floats, only
compared (a float is never copied); NaN, infinities, None, bools and strings
raise ``BadReading`` and change nothing. It makes the phases, states and
actions of ``RunAndTumble`` for the same readings, bit for bit.
"""

from minitaxis.errors import BadParameter
from minitaxis.intlearner import _int_reading as int_reading
from minitaxis.learner import as_reading
from minitaxis.motion import NAMES, SETTINGS
from minitaxis.prng import check_stream
from minitaxis.setting import check_phase

DRAW_BITS = 24
DRAWS = 1 << DRAW_BITS  # the random source returns ints in [0, DRAWS)
HALF_DRAW = DRAWS >> 1
LIMB_BITS = 12
_LIMB = (1 << LIMB_BITS) - 1
MILLI = 1000  # m/s -> mm/s, rad/s -> mrad/s
_FORMAT = 1
_KIND = "int-run-tumble"
_INF = float("inf")


def mul_draw(a, n):
    """``floor(a * n / 2**24)`` exactly, for ``0 <= a < 2**12`` and ``|n| <= 2**24``
    (``n = nh * 2**12 + nl``; every product below 2**24)."""
    nh = n >> LIMB_BITS
    nl = n & _LIMB
    return (a * nh + ((a * nl) >> LIMB_BITS)) >> LIMB_BITS


def _milli(x):
    """A setting in m/s or rad/s (>= 0) as the nearest mm/s or mrad/s."""
    return int(x * MILLI + 0.5)


def _default_source():
    from minitaxis.prng import XorShift32

    return XorShift32(1).next24


class IntMotion:
    """:class:`minitaxis.Motion` in integers: ``command(phase)`` sets :attr:`linear` (mm/s) and
    :attr:`angular` (mrad/s), ints; ``rng`` returns ints in ``[0, 2**24)`` (default
    ``XorShift32(1).next24``). Settings as ``Motion``'s, in m/s and rad/s."""

    __slots__ = ("_rng", "_settings", "active", "noise", "passive", "rate_min", "span",
                 "linear", "angular")

    def __init__(self, rng=None, **settings):
        values = {}
        for key in settings:
            if key not in NAMES:
                raise BadParameter("unknown motion setting %r: expected one of %s"
                                   % (key, ", ".join(NAMES)))
        for s in SETTINGS:
            values[s.name] = s.check(settings[s.name] if s.name in settings else s.default)
        if values["turn_rate_min"] > values["turn_rate_max"]:
            raise BadParameter("turn_rate_min=%r is above turn_rate_max=%r: expected min <= max"
                               % (values["turn_rate_min"], values["turn_rate_max"]))
        self._rng = _default_source() if rng is None else check_stream(rng)
        self._settings = values
        self.active = _milli(values["active_speed"])
        self.noise = _milli(values["heading_noise"])
        self.passive = _milli(values["passive_speed"])
        self.rate_min = _milli(values["turn_rate_min"])
        self.span = _milli(values["turn_rate_max"]) - self.rate_min
        self.linear = 0
        self.angular = 0

    def command(self, phase):
        """Set :attr:`linear` and :attr:`angular` for ``phase`` (0 or 1); allocates nothing."""
        n_rate = self._rng()
        n_sign = self._rng()
        if phase == 1:
            self.linear = self.active
            self.angular = mul_draw(self.noise, n_rate + n_rate - DRAWS)
        else:
            rate = self.rate_min + mul_draw(self.span, n_rate)
            self.linear = self.passive
            self.angular = rate if n_sign < HALF_DRAW else -rate

    def to_dict(self):
        """The settings (m/s, rad/s) as a JSON-compatible dict."""
        return dict(self._settings)


class IntRunTumble:
    """Run while the reading rises, tumble otherwise, in integers (module docstring).

    ``IntRunTumble(motion=None, initial_phase=1)``: ``motion`` an :class:`IntMotion`
    (default settings and stream if None). A controller for :func:`minitaxis.run_loop`:
    ``act(reading)``; ``linear`` (mm/s), ``angular`` (mrad/s), ``phase``, ``state``,
    ``action``, ``reward`` (always 0) and ``steps`` after each decision.
    """

    name = "run-tumble"

    __slots__ = ("motion", "initial_phase", "phase", "state", "action", "reward", "steps",
                 "_prev", "linear", "angular")

    def __init__(self, motion=None, initial_phase=1):
        if motion is None:
            motion = IntMotion()
        elif not isinstance(motion, IntMotion):
            raise BadParameter("motion=%r is invalid: expected an IntMotion (integer commands)"
                               % (motion,))
        self.motion = motion
        self.initial_phase = check_phase(initial_phase)
        self.linear = 0
        self.angular = 0
        self.reset()

    def reset(self):
        """Back to the start: no previous reading, the initial phase."""
        self.phase = self.initial_phase
        self.state = 0
        self.action = 0
        self.reward = 0
        self.steps = 0
        self._prev = None

    def act(self, reading):
        """One decision: compare with the previous reading, set the command."""
        x = reading
        t = type(x)
        if t is float:
            if x != x or x == _INF or x == -_INF:
                as_reading(x)  # raises BadReading
        elif t is not int:
            x = int_reading(x)  # numpy ints stay ints; the rest as Learner takes them
        f = self.phase
        prev = self._prev
        if prev is None:
            r = 0
            new = f
        else:
            r = 1 if x > prev else 0
            new = r
        self.state = f + f + r
        self.action = 1 if new != f else 0
        self.phase = new
        self._prev = x
        self.steps += 1
        motion = self.motion
        motion.command(new)
        self.linear = motion.linear
        self.angular = motion.angular

    @property
    def previous_reading(self):
        """The last reading consumed, or None before the first."""
        return self._prev

    def settings(self):
        """The controller's settings (motion included, m/s and rad/s) as a dict."""
        d = {"initial_phase": self.initial_phase}
        d.update(self.motion.to_dict())
        return d

    def to_dict(self):
        """The controller's full state as a JSON-compatible dict (not the rng)."""
        return {"format": _FORMAT, "kind": _KIND, "settings": self.settings(),
                "phase": self.phase, "state": self.state, "action": self.action,
                "previous_reading": self._prev, "steps": self.steps}

    @classmethod
    def from_dict(cls, d, rng=None):
        """An IntRunTumble restored from :meth:`to_dict` (every field checked, BadParameter
        naming it); it continues exactly, given the same continuation of ``rng``."""
        if not isinstance(d, dict) or d.get("format") != _FORMAT or d.get("kind") != _KIND:
            raise BadParameter("int run-tumble state %r is invalid: expected a dict from "
                               "IntRunTumble.to_dict()" % (type(d).__name__,))
        for key in d:
            if key not in ("format", "kind", "settings", "phase", "state", "action",
                           "previous_reading", "steps"):
                raise BadParameter("int run-tumble state: unknown field %r" % (key,))
        settings = d.get("settings")
        if not isinstance(settings, dict) or "initial_phase" not in settings:
            raise BadParameter("int run-tumble state: settings=%r is invalid: expected the "
                               "dict of settings()" % (settings,))
        motion = dict(settings)
        initial = motion.pop("initial_phase")
        out = cls(IntMotion(rng, **motion), initial)
        out.phase = _field(d, "phase", (0, 1))
        out.state = _field(d, "state", (0, 1, 2, 3))
        out.action = _field(d, "action", (0, 1))
        steps = d.get("steps")
        if type(steps) is not int or steps < 0:
            raise BadParameter("int run-tumble state: steps=%r is invalid: expected an int >= 0"
                               % (steps,))
        prev = d.get("previous_reading")
        if prev is not None:
            if type(prev) is float and (prev != prev or prev in (_INF, -_INF)) or \
                    type(prev) not in (int, float):
                raise BadParameter("int run-tumble state: previous_reading=%r is invalid: "
                                   "expected null, an int or a finite float" % (prev,))
        if (prev is None) != (steps == 0):
            raise BadParameter("int run-tumble state: previous_reading=%r is invalid: expected "
                               "null exactly when steps == 0 (steps=%d)" % (prev, steps))
        out.steps = steps
        out._prev = prev
        return out


def _field(d, key, allowed):
    value = d.get(key)
    if type(value) is not int or value not in allowed:
        raise BadParameter("int run-tumble state: %s=%r is invalid: expected one of %s"
                           % (key, value, ", ".join("%d" % a for a in allowed)))
    return value
