"""Parameters of the learner (``learner.md``, "Parameters").

========================= ============ ===================================== ===========
name                      thesis       meaning                               valid range
========================= ============ ===================================== ===========
``learning_rate``         alpha_qt     Q-learning step size                  0 < x <= 1
``discount``              gamma        discount factor                       0 <= x < 1
``epsilon``               epsilon      probability of a random action        0 <= x <= 1
``p_active_to_passive``   alpha        Markov switch Pr(f=0 | f=1), a = 0    0 <= x <= 1
``p_passive_to_active``   beta         Markov switch Pr(f=1 | f=0), a = 0    0 <= x <= 1
``passive_penalty``       -2           reward of a passive step, no gain     x <= 0
``initial_phase``         -            phase before the first decision       0 or 1
``reward_rule``           -            ``thesis`` or ``active-penalty``      a name
``filter_window``         -            readings averaged before comparing    1..64
``epsilon_schedule``      -            ``static``, ``decay``, ``stay-explore`` a name
``epsilon_decay``         -            factor per decision (``decay``)       0 < x <= 1
``epsilon_min``           -            floor of the decay (``decay``)        0 <= x <= 1
``epsilon_explore``       -            epsilon off the peak (``stay-explore``) 0 <= x <= 1
``stay_fraction``         -            stay threshold (``stay-explore``)     0 <= x <= 1
========================= ============ ===================================== ===========

The last seven select the reward-design variants of RQ2 (specified exactly
in :mod:`minitaxis.variants`); at their defaults the learner is exactly
``learner.md``.

The defaults are the project's, chosen by measurement with ``tools/sweep.py``
(see the README, "How the defaults were chosen"): a high ``p_active_to_passive``
(0.9), a low ``p_passive_to_active`` (0.02), a static ``epsilon`` (0.1) and a
low ``discount`` (0.1), as the thesis used; it did not publish its values.
"""

from minitaxis.errors import BadParameter

# name -> (default, low, high, low_open, high_open, description of the range).
# The one source of truth for names, defaults and ranges.
_SPEC = (
    ("learning_rate", 0.1, 0.0, 1.0, True, False, "0 < x <= 1"),
    ("discount", 0.1, 0.0, 1.0, False, True, "0 <= x < 1"),
    ("epsilon", 0.1, 0.0, 1.0, False, False, "0 <= x <= 1"),
    ("p_active_to_passive", 0.9, 0.0, 1.0, False, False, "0 <= x <= 1"),
    ("p_passive_to_active", 0.02, 0.0, 1.0, False, False, "0 <= x <= 1"),
    ("passive_penalty", -2.0, None, 0.0, False, False, "x <= 0"),
    ("initial_phase", 1, 0, 1, False, False, "0 or 1"),
    # Variants (RQ2), all off by default: the defaults are exactly learner.md.
    # The exact rules are in minitaxis/variants.py.
    ("reward_rule", "thesis", None, None, False, False, "'thesis' or 'active-penalty'"),
    ("filter_window", 1, 1, 64, False, False, "an integer, 1 <= x <= 64"),
    ("epsilon_schedule", "static", None, None, False, False,
     "'static', 'decay' or 'stay-explore'"),
    ("epsilon_decay", 0.998, 0.0, 1.0, True, False, "0 < x <= 1"),
    ("epsilon_min", 0.005, 0.0, 1.0, False, False, "0 <= x <= 1"),
    ("epsilon_explore", 0.2, 0.0, 1.0, False, False, "0 <= x <= 1"),
    ("stay_fraction", 0.8, 0.0, 1.0, False, False, "0 <= x <= 1"),
)

# Search space of ``minitaxis tune`` (``sim/tune.py``) for the thesis rule: rows
# ``(name, low, high, scale)``, scale ``"linear"``, ``"log"`` or ``"int"``, each inside
# the range above (learner.md's semantics are untouched: only values change).
# p_active_to_passive stays below 1: at 1 both actions end every active phase.
# The variants add theirs (``SPACES`` in minitaxis/variants.py).
SPACE = (
    ("p_active_to_passive", 0.01, 0.99, "log"),
    ("p_passive_to_active", 0.005, 0.99, "log"),
    ("epsilon", 0.0, 0.3, "linear"),
    ("learning_rate", 0.01, 1.0, "log"),
    ("discount", 0.0, 0.95, "linear"),
)

# Parameters that take one of a few names, and the names.
CHOICES = {
    "reward_rule": ("thesis", "active-penalty"),
    "epsilon_schedule": ("static", "decay", "stay-explore"),
}

NAMES = tuple(row[0] for row in _SPEC)
DEFAULTS = dict((row[0], row[1]) for row in _SPEC)


def is_bool(value):
    """True for ``True``/``False`` and numpy's booleans: never a number here."""
    return isinstance(value, bool) or type(value).__name__ in ("bool_", "bool")


def as_number(value):
    """``value`` as a float if it is a real number (int, float, or a numpy scalar), else
    ``None``. Bools, ``None`` and strings are not numbers. May return inf or NaN; an int
    beyond the float range gives ``inf`` (the caller reports it as not finite)."""
    t = type(value)
    if t is float:
        return value
    if t is int:
        try:
            return float(value)
        except OverflowError:
            return float("inf")
    if value is None or is_bool(value) or isinstance(value, str) \
            or not hasattr(value, "__float__"):
        return None
    try:
        return float(value)  # numpy float32/int64, Fraction, Decimal...
    except OverflowError:
        return float("inf")
    except (TypeError, ValueError):
        return None


def as_integer(value):
    """``value`` as an int if it is an integer (int or a numpy integer), else ``None``."""
    if type(value) is int:
        return value
    if value is None or is_bool(value) or isinstance(value, (str, float)) \
            or not hasattr(value, "__index__"):
        return None
    try:
        return int(value.__index__())
    except (TypeError, ValueError):
        return None


def check_number(name, value, low=None, high=None, low_open=False, high_open=False,
                 expected=None):
    """``value`` as a finite float within the range, or ``BadParameter`` (one line).

    The one numeric range check of the core, used by :class:`Params`,
    :class:`minitaxis.Motion` and the baselines' settings. ``low``/``high`` are
    the bounds (``None``: unbounded), closed unless ``low_open``/``high_open``;
    ``expected`` describes the range in the message (default: built from the
    bounds). Accepts ints, floats and numpy scalars, as :meth:`Learner.step`
    does; rejects bools, ``None``, strings, NaN, infinities and ints beyond the
    float range, naming ``name`` and the value.
    """
    if expected is None:
        expected = _range_text(low, high, low_open, high_open)
    x = as_number(value)
    if x is None:
        raise BadParameter("%s=%r is invalid: expected a number, %s" % (name, value, expected))
    if x - x != 0.0:
        raise BadParameter("%s=%s is invalid: expected a finite number, %s"
                           % (name, _short(value), expected))
    bad = False
    if low is not None:
        bad = x <= low if low_open else x < low
    if high is not None and not bad:
        bad = x >= high if high_open else x > high
    if bad:
        raise BadParameter("%s=%s is out of range: expected %s" % (name, _short(value), expected))
    return x


def _range_text(low, high, low_open, high_open):
    left = "" if low is None else "%r %s " % (low, "<" if low_open else "<=")
    right = "" if high is None else " %s %r" % ("<" if high_open else "<=", high)
    return left + "x" + right


def _short(value):
    """``repr(value)``, cut to one readable line for huge ints (``10**400``)."""
    text = repr(value)
    if len(text) > 40:
        text = text[:20] + "...(%d digits)" % len(text)
    return text


def check_phase(value, name="initial_phase"):
    """``value`` as a phase, 0 or 1, or ``BadParameter`` naming ``name`` and the value."""
    x = as_integer(value)
    if x is None and not is_bool(value):
        f = as_number(value)
        x = int(f) if f is not None and f in (0.0, 1.0) else None
    if x not in (0, 1):
        raise BadParameter("%s=%s is invalid: expected 0 or 1" % (name, _short(value)))
    return x


def _check(name, value, low, high, low_open, high_open, rng):
    if name == "initial_phase":
        return check_phase(value, name)
    if name in CHOICES:
        if not isinstance(value, str) or value not in CHOICES[name]:
            raise BadParameter("%s=%r is invalid: expected %s" % (name, value, rng))
        return value
    if name == "filter_window":
        n = as_integer(value)
        if n is None or not low <= n <= high:
            raise BadParameter("%s=%s is invalid: expected %s" % (name, _short(value), rng))
        return n
    return check_number(name, value, low, high, low_open, high_open, rng)


# Q stays within [passive_penalty / (1 - discount), 0] (learner.md); keep that
# bound, and so every intermediate of the update, far inside the float range.
Q_BOUND = 1e300


class Params:
    """The learner's parameters, validated at construction.

    ``Params(epsilon=0.1)`` keeps every other value at its default. Invalid
    values raise :class:`~minitaxis.errors.BadParameter` (a ``ValueError``)
    naming the parameter, the value and the valid range, in one line (an int
    beyond the float range, such as ``10**400``, included). Numbers may be
    ints, floats or numpy scalars (``float32``, ``int64``...), converted to
    Python floats (ints for ``initial_phase`` and ``filter_window``), exactly
    what :meth:`Learner.step` accepts as a reading; bools (numpy's too) are
    rejected by both. So that no update can
    overflow to inf or NaN, ``|passive_penalty| / (1 - discount)`` must stay
    below ``Q_BOUND``. Instances are read-only (each parameter is a property;
    no ``__setattr__`` override, which some MicroPython builds lack);
    :meth:`replace` returns a changed copy.
    """

    __slots__ = ("_values",)

    def __init__(self, **kwargs):
        for key in kwargs:
            if key not in DEFAULTS:
                raise BadParameter(
                    "unknown parameter %r: expected one of %s" % (key, ", ".join(NAMES))
                )
        values = {}
        for row in _SPEC:
            name = row[0]
            values[name] = _check(name, kwargs.get(name, row[1]), *row[2:])
        pen, gamma = values["passive_penalty"], values["discount"]
        if -pen / (1.0 - gamma) > Q_BOUND:
            raise BadParameter(
                "passive_penalty=%r with discount=%r is out of range: Q could reach %r; "
                "expected |passive_penalty| / (1 - discount) <= %r"
                % (kwargs.get("passive_penalty", pen), kwargs.get("discount", gamma),
                   pen / (1.0 - gamma), Q_BOUND))
        self._values = values

    def replace(self, **changes):
        """A copy with some values changed (validated like the constructor)."""
        d = self.to_dict()
        d.update(changes)
        return Params(**d)

    def to_dict(self):
        """The parameters as a JSON-compatible dict."""
        return dict((name, getattr(self, name)) for name in NAMES)

    @classmethod
    def from_dict(cls, d):
        """Parameters from :meth:`to_dict` output (unknown keys are an error)."""
        if not isinstance(d, dict):
            raise BadParameter("params %r are invalid: expected a dict of learner parameters"
                               % (type(d).__name__,))
        for key in d:
            if not isinstance(key, str):
                raise BadParameter("unknown parameter %r: expected one of %s"
                                   % (key, ", ".join(NAMES)))
        return cls(**d)

    def __eq__(self, other):
        return isinstance(other, Params) and self.to_dict() == other.to_dict()

    def __repr__(self):
        return "Params(%s)" % ", ".join("%s=%r" % (n, getattr(self, n)) for n in NAMES)


def _reader(name):
    return property(lambda self: self._values[name], doc="the learner's %s (read-only)" % name)


for _name in NAMES:
    setattr(Params, _name, _reader(_name))
del _name
