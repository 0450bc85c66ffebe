"""One settings file for every command: what each setting is, and the line naming the unused.

``twin``, ``sim``, ``compare``, ``run`` and ``tune`` read the same
``--config FILE.toml`` / ``--param NAME=VALUE`` settings, e.g. the file
``minitaxis tune --out`` writes. A name is one of these kinds (:func:`sort`):

============ ============================================ =============================
kind         names                                        used by
============ ============================================ =============================
learner      :mod:`minitaxis.params` (``epsilon``, ...)   the learner's rows (sim,
                                                          compare, run --controller
                                                          learner...)
motion       :mod:`minitaxis.motion` (``active_speed``)   controllers that drive the
                                                          motion primitives
loop         ``interval``                                 controllers without an
                                                          interval of their own
scenario     every scenario's and room's (``ambient``)    the simulator and the twin,
                                                          for the scenarios that have it
own          ``CONTROLLER.NAME`` (``extremum-seeking.     that controller
             gain``)
============ ============================================ =============================

A name of none of these kinds is refused (one line, exit 2), whatever the
command; a name of a kind a command does not use is accepted, and the
command says so in one line on stderr (:func:`note`), e.g.::

    minitaxis twin: learner, motion and loop settings are the controller's: not used by
    the twin (epsilon, active_speed, interval)

So nothing one command accepts is refused by another.
"""

import sys

from minitaxis import controllers as registry
from minitaxis import loop, motion, params
from minitaxis.errors import BadParameter, UsageError

__all__ = ["KINDS", "LEARNER_GROUPS", "scenario_names", "sort", "split_settings", "clause",
           "line", "note",
           "kinds_phrase", "controller_clauses"]

LEARNER_GROUPS = (("learner", params.NAMES), ("motion", motion.NAMES),
                  ("loop", tuple(s.name for s in loop.SETTINGS)))
"""``(kind, names)`` of the settings every command that runs a controller understands."""

KINDS = ("learner", "motion", "loop", "scenario")
"""The kinds of plain (unprefixed) settings, in the order :func:`sort` looks them up."""

MAX_SHOWN = 8  # names shown in a note; the rest counted


def scenario_names():
    """Every setting name of a built-in scenario or of a room (``--room``), sorted."""
    from sim import rooms, scenarios

    names = set(scenarios.setting_names())
    for kind in rooms.LAMP_KEYS:
        names.update(rooms.setting_names_of(kind))
    return tuple(sorted(names))


def _plain_groups():
    return LEARNER_GROUPS + (("scenario", scenario_names()),)


def sort(settings):
    """``(plain, own)``: ``plain`` ``{kind: {name: value}}`` for every kind of
    :data:`KINDS`, ``own`` ``{controller: {name: value}}`` of the ``CONTROLLER.NAME``
    settings. A name of no kind (or a ``NAME.SETTING`` the controller lacks) is a
    UsageError naming it."""
    try:
        flat, own = registry.route(settings)
    except BadParameter as e:
        raise UsageError(str(e))
    return split_settings(flat, _plain_groups(), ", or CONTROLLER.NAME for a controller's own "
                          "(`minitaxis compare --help` lists them)"), own


def split_settings(settings, groups, more=""):
    """Route ``settings`` into ``{group: {name: value}}``; a name of no group is a UsageError
    listing the names (and ``more``, what else would be taken).

    ``groups`` is a sequence of ``(group, names)``.
    """
    out = dict((group, {}) for group, _ in groups)
    for name, value in settings.items():
        for group, names in groups:
            if name in names:
                out[group][name] = value
                break
        else:
            known = sorted(n for _, names in groups for n in names)
            raise UsageError("unknown setting %r: expected one of %s%s"
                             % (name, ", ".join(known), more))
    return out


def _names(names):
    names = list(names)
    shown = ", ".join(names[:MAX_SHOWN])
    return shown + (" and %d more" % (len(names) - MAX_SHOWN) if len(names) > MAX_SHOWN else "")


def clause(what, whose, user, names):
    """``"learner settings are the learner's: not used by run-tumble (epsilon)"``, or None
    when ``names`` is empty."""
    names = list(names)
    if not names:
        return None
    return "%s are %s: not used by %s (%s)" % (what, whose, user, _names(names))


def line(command, clauses):
    """The one line for ``command`` naming what it does not use, or None."""
    clauses = [c for c in clauses if c]
    return "minitaxis %s: %s" % (command, "; ".join(clauses)) if clauses else None


def note(command, clauses, err=None):
    """Print :func:`line` on ``err`` (stderr) when there is anything to say."""
    text = line(command, clauses)
    if text:
        print(text, file=sys.stderr if err is None else err)
    return text


def kinds_phrase(kinds):
    """``("learner", "motion", "loop")`` -> ``"learner, motion and loop settings"``."""
    kinds = list(kinds)
    words = kinds[0] if len(kinds) == 1 else "%s and %s" % (", ".join(kinds[:-1]), kinds[-1])
    return words + " settings"


def controller_clauses(user, plain, own, entry=None, chosen=()):
    """The clauses for the controller settings a command does not use: every kind of
    them when ``entry`` is None and nothing is ``chosen`` (the twin), else those that
    do not apply to ``entry`` (run) or to any of the ``chosen`` controllers (compare)."""
    entries = [entry] if entry is not None else [registry.get(c) for c in chosen]
    out = []
    if not entries:
        kinds = [k for k in ("learner", "motion", "loop") if plain[k]]
        names = [n for k in kinds for n in plain[k]]
        if own:
            kinds.append("CONTROLLER.NAME")
            names += ["%s.%s" % (c, n) for c in own for n in own[c]]
        if names:
            out.append(clause(kinds_phrase(kinds), "the controller's", user, names))
        return out
    if not any(e.plain for e in entries):
        out.append(clause("learner settings", "the learner's", user, plain["learner"]))
    if not any(e.uses_motion for e in entries):
        out.append(clause("motion settings", "the motion primitives'", user, plain["motion"]))
    if all(e.own_interval for e in entries):
        out.append(clause("loop settings", "the loop's (%s runs at its own interval)"
                          % " and ".join(e.name for e in entries), user, plain["loop"]))
    names = [e.name for e in entries]
    others = ["%s.%s" % (c, n) for c in own if c not in names for n in own[c]]
    out.append(clause("other controllers' settings", "theirs", user, others))
    return out
