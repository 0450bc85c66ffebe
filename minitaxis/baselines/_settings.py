"""Validated numeric settings for the baselines (one table per controller).

Each baseline declares ``SPEC``: rows ``(name, default, low, high, unit)``
with the closed range ``[low, high]``; :func:`apply` checks keyword settings
against it with the core's one range check (:func:`minitaxis.params.check_number`) and
sets them as float attributes, like :class:`minitaxis.Motion`.
"""

from minitaxis.errors import BadParameter
from minitaxis.params import check_number


def apply(obj, spec, settings, what):
    """Set every ``spec`` setting on ``obj`` from ``settings`` (or its default)."""
    names = tuple(row[0] for row in spec)
    for key in settings:
        if key not in names:
            raise BadParameter("unknown %s setting %r: expected one of %s"
                               % (what, key, ", ".join(names)))
    for name, default, low, high, unit in spec:
        setattr(obj, name, check_number(name, settings.get(name, default), low, high,
                                        expected="%r <= x <= %r %s" % (low, high, unit)))


def as_dict(obj, spec):
    """The settings of ``obj`` as a JSON-compatible dict."""
    return dict((row[0], getattr(obj, row[0])) for row in spec)
