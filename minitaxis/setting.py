"""One record per setting (name, default, range, unit, description) and the one range check.

Every setting minitaxis takes (the learner's, the motion primitives', the
loop's, each baseline's and each scenario's) is a :class:`Setting`; its
:meth:`Setting.check` is the check every way in uses (constructors, the command
line, TOML files, presets, search spaces). A search space is a tuple of
:class:`Range` records, each a range over one setting that must lie inside the
setting's own. The help texts and ``docs/settings.md`` are made from these
records (``tools/settings_doc.py``), so they cannot drift from the code.

:func:`check_number` is the one numeric range check of the core: it accepts
ints, floats and numpy scalars, as :meth:`minitaxis.Learner.step` does, and
rejects bools, ``None``, strings, NaN, infinities and ints beyond the float
range, naming the setting and the value in one line. Standard library only;
runs under MicroPython.
"""

from minitaxis.errors import BadParameter

# Kinds of value a setting holds.
NUMBER = "number"  # a finite float within [low, high] (or the open bounds)
INTEGER = "integer"  # an int within [low, high]
PHASE = "phase"  # 0 or 1
CHOICE = "choice"  # one of a few names
TEXT = "text"  # a string (a path), or None for "the default"
OPTIONAL = "optional"  # None, or a finite number

# Scales of a search range.
SCALES = ("linear", "log", "int")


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

    ``low``/``high`` are the bounds (``None``: unbounded), closed unless
    ``low_open``/``high_open``; ``expected`` describes the range in the message
    (default: built from the bounds).
    """
    if expected is None:
        expected = range_text(low, high, low_open, high_open)
    x = as_number(value)
    if x is None:
        raise BadParameter("%s=%r is invalid: expected a number, %s" % (name, value, expected))
    if x - x != 0.0:
        raise BadParameter("%s=%s is invalid: expected a finite number, %s"
                           % (name, short(value), expected))
    bad = False
    if low is not None:
        bad = x <= low if low_open else x < low
    if high is not None and not bad:
        bad = x >= high if high_open else x > high
    if bad:
        raise BadParameter("%s=%s is out of range: expected %s" % (name, short(value), expected))
    return x


def range_text(low, high, low_open=False, high_open=False, fmt="%r"):
    """``"0.0 < x <= 1.0"`` for the bounds (``None``: unbounded on that side), each bound
    written with ``fmt``."""
    left = "" if low is None else (fmt + " %s ") % (low, "<" if low_open else "<=")
    right = "" if high is None else (" %s " + fmt) % ("<" if high_open else "<=", high)
    return left + "x" + right


def short(value):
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
        raise BadParameter("%s=%s is invalid: expected 0 or 1" % (name, short(value)))
    return x


def _names_text(choices):
    quoted = ["'%s'" % c for c in choices]
    if len(quoted) == 1:
        return quoted[0]
    return ", ".join(quoted[:-1]) + " or " + quoted[-1]


class Setting:
    """One setting: ``name``, ``default``, the valid range, ``unit`` and ``description``.

    ``Setting(name, default, low=None, high=None, unit="", description="", kind=NUMBER,
    low_open=False, high_open=False, choices=(), expected=None)``: ``kind`` is one of
    :data:`NUMBER` (a finite float), :data:`INTEGER`, :data:`PHASE` (0 or 1),
    :data:`CHOICE` (one of ``choices``), :data:`TEXT` (a path, or None) or
    :data:`OPTIONAL` (None or a finite number); ``low``/``high`` bound a number
    (``None``: unbounded), closed unless ``low_open``/``high_open``. ``expected`` is
    the range as the messages say it (default: from the bounds, written exactly, and
    the unit); ``shown`` the same for tables and help (the bounds to 6 digits).
    :meth:`check` returns the value as the setting holds it.
    """

    __slots__ = ("name", "default", "low", "high", "low_open", "high_open", "unit",
                 "description", "kind", "choices", "expected", "shown")

    def __init__(self, name, default, low=None, high=None, unit="", description="",
                 kind=NUMBER, low_open=False, high_open=False, choices=(), expected=None):
        self.name = name
        self.default = default
        self.low = low
        self.high = high
        self.low_open = low_open
        self.high_open = high_open
        self.unit = unit
        self.description = description
        self.kind = kind
        self.choices = tuple(choices)
        self.expected = self._expected("%r") if expected is None else expected
        self.shown = self._expected("%g") if expected is None else expected

    def _expected(self, fmt):
        kind = self.kind
        if kind == PHASE:
            return "0 or 1"
        if kind == CHOICE:
            return _names_text(self.choices)
        if kind == TEXT:
            return "a path"
        if kind == OPTIONAL:
            return "a finite number, or unset"
        if kind == INTEGER:
            return "an integer, %s" % range_text(self.low, self.high)
        if self.low is None and self.high is None:
            return "a finite number"
        text = range_text(self.low, self.high, self.low_open, self.high_open, fmt)
        return text + " " + self.unit if self.unit else text

    def check(self, value):
        """``value`` as this setting holds it, or ``BadParameter`` naming it, in one line."""
        kind = self.kind
        if kind == NUMBER:
            return check_number(self.name, value, self.low, self.high, self.low_open,
                                self.high_open, self.expected)
        if kind == PHASE:
            return check_phase(value, self.name)
        if kind == INTEGER:
            n = as_integer(value)
            if n is None or (self.low is not None and n < self.low) \
                    or (self.high is not None and n > self.high):
                raise BadParameter("%s=%s is invalid: expected %s"
                                   % (self.name, short(value), self.expected))
            return n
        if kind == CHOICE:
            if not isinstance(value, str) or value not in self.choices:
                raise BadParameter("%s=%r is invalid: expected %s"
                                   % (self.name, value, self.expected))
            return value
        if kind == TEXT:
            if value is not None and not isinstance(value, str):
                raise BadParameter("%s=%r is invalid: expected %s"
                                   % (self.name, value, self.expected))
            return value
        if value is None:  # OPTIONAL
            return None
        return check_number(self.name, value, expected=self.expected)

    def __repr__(self):
        return "Setting(%r, %r, %s)" % (self.name, self.default, self.expected)


class Range:
    """A search range over one :class:`Setting`: ``low``..``high`` on ``scale``.

    ``scale`` is ``"linear"``, ``"log"`` (``low > 0``) or ``"int"``. Both bounds must
    pass the setting's own :meth:`Setting.check` and ``low < high``: a search can only
    propose values the setting takes.
    """

    __slots__ = ("setting", "low", "high", "scale")

    def __init__(self, setting, low, high, scale="linear"):
        if scale not in SCALES:
            raise BadParameter("scale %r of %s is unknown: expected one of %s"
                               % (scale, setting.name, ", ".join(SCALES)))
        setting.check(low)
        setting.check(high)
        if not low < high:
            raise BadParameter("range %r:%r of %s is %s: expected LO < HI" % (
                low, high, setting.name, "empty" if low == high else "inverted"))
        if scale == "log" and low <= 0:
            raise BadParameter("range %r:%r of %s is invalid for log: expected LO > 0"
                               % (low, high, setting.name))
        self.setting = setting
        self.low = low
        self.high = high
        self.scale = scale

    @property
    def name(self):
        """The setting's name."""
        return self.setting.name

    def __repr__(self):
        return "Range(%r, %r, %r, %r)" % (self.setting.name, self.low, self.high, self.scale)


def table(settings):
    """``{name: Setting}`` of a sequence of records, refusing a name given twice."""
    out = {}
    for s in settings:
        if s.name in out:
            raise BadParameter("setting %r is declared twice" % (s.name,))
        out[s.name] = s
    return out


def apply(obj, settings, given, what):
    """Set every one of ``settings`` on ``obj`` from ``given`` (or its default), checked;
    a name ``given`` holds that is not one of them is a ``BadParameter`` naming ``what``."""
    names = [s.name for s in settings]
    for key in given:
        if key not in names:
            raise BadParameter("unknown %s setting %r: expected one of %s"
                               % (what, key, ", ".join(names)))
    for s in settings:
        setattr(obj, s.name, s.check(given[s.name] if s.name in given else s.default))


def values(obj, settings):
    """The values of ``settings`` held by ``obj``, as a JSON-compatible dict."""
    return dict((s.name, getattr(obj, s.name)) for s in settings)
