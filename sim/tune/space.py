"""Search spaces of ``minitaxis tune``: dimensions over a controller's own settings.

A dimension (:class:`Dim`) is ``(name, low, high, scale)`` with scale
``"linear"``, ``"log"`` or ``"int"``, in the controller's own setting names
(:mod:`sim.presets`). A controller's default space is its registry entry's
(:meth:`minitaxis.controllers.Controller.space`: ranges over its settings,
declared beside its code); :func:`default_space` turns it into dimensions,
:func:`build_space` applies ``--space`` (whose bounds must be values the setting
takes) and the fixed settings, and :func:`trial_settings` draws one trial's
settings from it.
"""

import math

from minitaxis import controllers as registry
from minitaxis.errors import BadParameter
from minitaxis.setting import SCALES

__all__ = ["Dim", "default_space", "parse_space", "build_space", "trial_settings"]


class Dim:
    """One dimension of a search space."""

    __slots__ = ("name", "low", "high", "scale")

    def __init__(self, name, low, high, scale="linear"):
        if scale not in SCALES:
            raise BadParameter("scale %r of %s is unknown: expected one of %s"
                               % (scale, name, ", ".join(SCALES)))
        for v in (low, high):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise BadParameter("range of %s is invalid: %r is not a finite number"
                                   % (name, v))
        if not low < high:
            raise BadParameter("range %r:%r of %s is %s: expected LO < HI" % (
                low, high, name, "empty" if low == high else "inverted"))
        if scale == "log" and low <= 0:
            raise BadParameter("range %r:%r of %s is invalid for log: expected LO > 0"
                               % (low, high, name))
        if scale == "int":
            low, high = int(math.ceil(low)), int(math.floor(high))
            if not low < high:
                raise BadParameter("range of %s holds fewer than two integers" % name)
        self.name, self.low, self.high, self.scale = name, low, high, scale

    def as_list(self):
        return [self.name, self.low, self.high, self.scale]

    def suggest(self, trial):
        if self.scale == "int":
            return trial.suggest_int(self.name, self.low, self.high)
        return trial.suggest_float(self.name, float(self.low), float(self.high),
                                   log=self.scale == "log")

    def __repr__(self):
        return "Dim(%r, %r, %r, %r)" % (self.name, self.low, self.high, self.scale)


def default_space(controller):
    """``{name: Dim}``: ``controller``'s own search space (see the module docstring)."""
    return dict((r.name, Dim(r.name, r.low, r.high, r.scale))
                for r in registry.get(controller).space())


def parse_space(text):
    """``"NAME=LO:HI[:log|linear|int]"`` -> :class:`Dim` (a :class:`BadParameter` if malformed)."""
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or not name.strip() or len(parts) not in (2, 3):
        raise BadParameter("--space %r is malformed: expected NAME=LO:HI[:log|int]" % (text,))
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise BadParameter("--space %r is malformed: LO and HI must be numbers" % (text,))
    scale = parts[2].strip() if len(parts) == 3 else "linear"
    return Dim(name.strip(), low, high, scale)


def build_space(controller, overrides=(), fixed=None):
    """The default space of ``controller`` with ``overrides`` (Dims) replacing or adding
    dimensions (any own setting name, once; not one ``fixed`` sets), minus the names
    ``fixed`` sets."""
    space = default_space(controller)
    known = registry.get(controller).all_settings()
    given = set()
    for dim in overrides:
        if dim.name not in known:
            raise BadParameter("unknown space name %r for %s: expected one of %s"
                               % (dim.name, controller, ", ".join(known)))
        if dim.name in given:  # the second range replaced the first, silently
            raise BadParameter("--space %s is given twice: expected one range per setting"
                               % dim.name)
        given.add(dim.name)
        if dim.name in (fixed or {}):  # it was fixed, and the range dropped, silently
            raise BadParameter("--space %s searches a setting --param/--config fixes (%s=%r): "
                               "expected one of the two" % (dim.name, dim.name,
                                                            fixed[dim.name]))
        for bound in (dim.low, dim.high):  # a search proposes only values the setting takes
            try:
                known[dim.name].check(bound)
            except BadParameter as e:
                raise BadParameter("--space %s=%r:%r goes beyond the setting: %s"
                                   % (dim.name, dim.low, dim.high, e))
        space[dim.name] = dim
    for name in fixed or {}:
        space.pop(name, None)
    if not space:
        raise BadParameter("nothing left to tune for %s: every dimension is fixed" % controller)
    return space


def trial_settings(space, fixed, trial):
    """The own settings of a trial: ``fixed`` plus a value drawn per dimension (a drawn
    turn_rate_min above turn_rate_max is swapped, or set to the fixed one of the two)."""
    settings = dict(fixed)
    for dim in space.values():
        settings[dim.name] = dim.suggest(trial)
    lo, hi = settings.get("turn_rate_min"), settings.get("turn_rate_max")
    if lo is not None and hi is not None and lo > hi:
        if "turn_rate_min" in fixed:
            settings["turn_rate_max"] = lo
        elif "turn_rate_max" in fixed:
            settings["turn_rate_min"] = hi
        else:
            settings["turn_rate_min"], settings["turn_rate_max"] = hi, lo
    return settings
