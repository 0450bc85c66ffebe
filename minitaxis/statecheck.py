"""Checking a saved state field by field: one table-driven checker, the number kind a parameter.

A controller's ``from_dict`` (``Learner``, ``IntLearner``, the baselines) must
refuse whatever a file may hold with one line naming the field, and never let a
NaN in. The checks are the same for every controller; what differs is the kind
of number its state holds:

========== ===============================================================
kind       a number field accepts
========== ===============================================================
``FLOAT``  any real number (int, float, numpy scalar) that is finite, as a
           float; integers (phase, steps) as ints or numpy integers
``INT``    Python ints only (the integer learner's exact state; on a board
           every port reads them the same)
========== ===============================================================

A state is described by a table of rows ``(field, check, argument)``;
:meth:`StateCheck.table` checks each row in order. The hot path (a decision)
never comes here: this is the cold path, shared, so the decision code of each
learner can stay its own. Standard library only; runs under MicroPython.
"""

from minitaxis.errors import BadParameter
from minitaxis.setting import as_integer, as_number, is_bool

FLOAT = "float"
INT = "int"

# Checks a table row can name.
CHOICE = "choice"  # argument: the allowed ints
COUNT = "count"  # an integer >= 0
NUMBER = "number"  # argument: (low, high) or None
READING = "reading"  # None, or a reading of the kind (INT: an int or a finite float)


class StateCheck:
    """The checks of one kind of state: ``StateCheck(what, kind, source)``.

    ``what`` names the state in every message (``"learner state"``); ``kind`` is
    :data:`FLOAT` or :data:`INT`; ``source`` says where a valid state comes from
    (``"Learner.to_dict()"``).
    """

    __slots__ = ("what", "kind", "source")

    def __init__(self, what, kind, source):
        if kind not in (FLOAT, INT):
            raise BadParameter("kind %r is invalid: expected %r or %r" % (kind, FLOAT, INT))
        self.what = what
        self.kind = kind
        self.source = source

    def bad(self, field, value, expected):
        """The one-line error for ``field`` holding ``value``."""
        return BadParameter("%s: %s=%r is invalid: expected %s"
                            % (self.what, field, value, expected))

    def fields(self, d, keys, required):
        """``d`` is a dict holding only ``keys`` and at least ``required``."""
        if not isinstance(d, dict):
            raise BadParameter("%s %r is invalid: expected a dict from %s"
                               % (self.what, type(d).__name__, self.source))
        for key in d:
            if key not in keys:
                raise BadParameter("%s: unknown field %r: expected only %s"
                                   % (self.what, key, ", ".join(keys)))
        for key in required:
            if key not in d:
                raise BadParameter("%s is incomplete: %s is missing" % (self.what, key))

    def version(self, label, value, want):
        """A ``format`` (or ``kind``) field that must be exactly ``want``."""
        if is_bool(value) or value != want:
            raise BadParameter("%s %r is not supported: expected %r" % (label, value, want))

    def _int(self, value):
        if type(value) is int:
            return value
        return as_integer(value) if self.kind == FLOAT else None

    def integer(self, field, value, low=None, high=None, expected=None):
        """``value`` as an int in ``[low, high]`` (Python ints only for ``INT``; numpy
        integers too for ``FLOAT``; never a bool)."""
        n = self._int(value)
        if n is None or (low is not None and n < low) or (high is not None and n > high):
            raise self.bad(field, value, self._int_text(low, high) if expected is None
                           else expected)
        return n

    def _int_text(self, low, high):
        noun = "an int" if self.kind == INT else "an integer"
        if low is not None and high is not None:
            return "%s in [%d, %d]" % (noun, low, high)
        if low is not None:
            return "%s >= %d" % (noun, low)
        return noun

    def number(self, field, value, low=None, high=None, expected=None):
        """A number of the kind within ``[low, high]``: a finite float for ``FLOAT``, an
        int for ``INT``."""
        if self.kind == INT:
            return self.integer(field, value, low, high, expected)
        if expected is None:
            expected = "a finite number" if low is None and high is None else \
                "a finite number in [%r, %r]" % (low, high)
        x = as_number(value)
        if x is not None and x - x != 0.0:
            raise BadParameter("%s: %s=%r is non-finite: expected %s"
                               % (self.what, field, value, expected))
        if x is None or (low is not None and x < low) or (high is not None and x > high):
            raise self.bad(field, value, expected)
        return x

    def reading(self, field, value):
        """None, or a reading: a finite float (``FLOAT``); an int or a finite float (``INT``,
        which keeps the reading as it was given)."""
        if value is None:
            return None
        if self.kind == FLOAT:
            return self.number(field, value)
        if type(value) is int:
            return value
        if type(value) is not float or value - value != 0.0:
            raise self.bad(field, value, "null, an int or a finite float")
        return value

    def choice(self, field, value, allowed):
        """One of the ints ``allowed``."""
        n = self._int(value)
        if n is None or n not in allowed:
            raise self.bad(field, value, "one of %s" % ", ".join("%d" % a for a in allowed))
        return n

    def q_table(self, rows, low, high, noun):
        """A 4 x 2 table of numbers in ``[low, high]``, flat (``Q[s][a]`` at ``2s + a``);
        ``noun`` says what a cell holds (``"numbers"``, ``"ints"``)."""
        shapes = (list,) if self.kind == INT else (list, tuple)
        if not isinstance(rows, shapes) or len(rows) != 4:
            raise self.bad("q", rows, "4 rows of 2 %s" % noun)
        if self.kind == INT:
            cell = self._int_text(low, high)
        else:
            cell = "a finite number, |x| <= %r (so no update overflows)" % (high,)
        flat = []
        for k in range(4):
            row = rows[k]
            if not isinstance(row, shapes) or len(row) != 2:
                raise self.bad("q[%d]" % k, row, "a list of 2 %s" % noun)
            for a in range(2):
                flat.append(self.number("q[%d][%d]" % (k, a), row[a], low, high, cell))
        return flat

    def table(self, d, rows):
        """The values of ``d`` checked row by row, in the order of ``rows``: each row is
        ``(field, check, argument)`` with ``check`` one of :data:`CHOICE` (argument: the
        allowed ints), :data:`COUNT`, :data:`NUMBER` (argument: ``(low, high, expected)``,
        any of them None) or :data:`READING`."""
        out = []
        for field, check, arg in rows:
            value = d[field]
            if check == CHOICE:
                out.append(self.choice(field, value, arg))
            elif check == COUNT:
                out.append(self.integer(field, value, 0))
            elif check == NUMBER:
                low, high, expected = (None, None, None) if arg is None else arg
                out.append(self.number(field, value, low, high, expected))
            else:
                out.append(self.reading(field, value))
        return out

    def first_step(self, prev, steps):
        """A previous reading is held exactly when a step has been taken."""
        if (prev is None) != (steps == 0):
            raise self.bad("previous_reading", prev,
                           "null exactly when steps == 0 (steps=%d)" % steps)


def core_rows(penalty, zero, expected=None):
    """The rows every learner's state shares, in order: phase, state, action, reward and
    memory in ``[penalty, zero]`` (``expected`` says so in a message, None: the kind's
    words), steps, the previous reading."""
    bounds = (penalty, zero, expected)
    return (("phase", CHOICE, (0, 1)), ("state", CHOICE, (0, 1, 2, 3)),
            ("action", CHOICE, (0, 1)), ("reward", NUMBER, bounds), ("memory", NUMBER, bounds),
            ("steps", COUNT, None), ("previous_reading", READING, None))


CONTROLLER_STATE_FORMAT = 1
_CONTROLLER_KEYS = ("format", "controller", "settings", "state")


def controller_state(d, name, source, rows, setting_names=("initial_phase",)):
    """``(settings, values)`` of the checkpoint state ``d`` of controller ``name``.

    The layout every baseline's ``to_dict`` writes: ``{"format": 1, "controller": name,
    "settings": {...}, "state": {...}}``; ``settings`` may hold only ``setting_names``
    (their values are checked by the controller's constructor), ``state`` exactly the
    fields of ``rows`` (checked here, as floats, in row order).
    """
    check = StateCheck("%s state" % name, FLOAT, source)
    check.fields(d, _CONTROLLER_KEYS, _CONTROLLER_KEYS)
    check.version("%s format" % name, d["format"], CONTROLLER_STATE_FORMAT)
    if d["controller"] != name:
        raise check.bad("controller", d["controller"], repr(name))
    settings = d["settings"]
    if not isinstance(settings, dict):
        raise check.bad("settings", settings, "a dict of its settings")
    for key in settings:
        if key not in setting_names:
            raise check.bad("settings", settings, "only %s" % ", ".join(setting_names))
    state = d["state"]
    names = tuple(row[0] for row in rows)
    check.fields(state, names, names)
    return dict(settings), check.table(state, rows)
