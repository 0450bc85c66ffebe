"""Per-controller settings: which names a controller takes, the tuned presets, TOML files.

A controller's *own settings* are flat ``{name: value}`` in the names of its
code: the learner's (:mod:`minitaxis.params`) and the motion's
(:mod:`minitaxis.motion`) names and ``interval`` for the learner rows; the
motion names and ``interval`` for ``run-tumble`` and ``random-walk`` (plus the
random walk's ``p_stop``/``p_go``); a baseline's own names (its ``SPEC``) for
``extremum-seeking`` and ``braitenberg``. On the command line (``--param``,
``--config``) a baseline's own names carry its name as a prefix
(``extremum-seeking.gain``), the others are plain (:func:`param_names`).

The shipped presets (:data:`PRESETS_PATH`, ``sim/data/presets.toml``) hold one
table per controller, written by ``tools/tune_all.py`` from one recorded
tuning protocol; ``minitaxis compare`` layers them as
``code defaults <- variant <- preset <- --config/--param`` (:func:`plan`).
``minitaxis sim`` and ``run`` do not read them.
"""

import os

from minitaxis import files, limits
from minitaxis import motion as motion_mod
from minitaxis import params as params_mod
from minitaxis.baselines import NAMES as BASELINE_NAMES, setting_names
from minitaxis.errors import BadParameter
from minitaxis.loop import DEFAULT_INTERVAL_S
from sim.controllers import is_learner, learner_settings

__all__ = ["PRESETS_PATH", "uses_motion", "own_names", "split", "param_names",
           "from_params", "full_settings", "load", "dumps_toml", "plan"]

MAX_PRESETS_BYTES = files.MAX_FILE_BYTES
"""The largest presets file read (1 MiB; the shipped one is a few kB)."""

PRESETS_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "presets.toml")


def uses_motion(controller):
    """Whether ``controller`` drives through the motion primitives at the loop's interval."""
    return is_learner(controller) or controller in ("run-tumble", "random-walk")


def _baseline_own(controller):
    return () if is_learner(controller) else setting_names(controller)


def own_names(controller):
    """Every own-setting name ``controller`` takes (see the module docstring)."""
    names = list(_baseline_own(controller))
    if is_learner(controller):
        names += params_mod.NAMES
    if uses_motion(controller):
        names += list(motion_mod.NAMES) + ["interval"]
    return tuple(names)


def split(controller, settings):
    """``(learner, motion, interval or None, baseline)`` of own ``settings`` of ``controller``;
    a name it does not take is a :class:`BadParameter`."""
    learner, motion, baseline = {}, {}, {}
    interval = None
    own = _baseline_own(controller)
    for name, value in settings.items():
        if name in own:
            baseline[name] = value
        elif is_learner(controller) and name in params_mod.NAMES:
            learner[name] = value
        elif uses_motion(controller) and name in motion_mod.NAMES:
            motion[name] = value
        elif uses_motion(controller) and name == "interval":
            interval = value
        else:
            raise BadParameter("setting %r does not apply to controller %s: expected one of %s"
                               % (name, controller, ", ".join(own_names(controller))))
    return learner, motion, interval, baseline


def param_names(controller, settings):
    """Own ``settings`` in the names ``--param``/``--config`` take (baselines prefixed)."""
    own = _baseline_own(controller)
    return dict(((controller + "." + k) if k in own else k, v) for k, v in settings.items())


def from_params(controller, settings):
    """The inverse of :func:`param_names`: ``--param`` names -> own names."""
    prefix = controller + "."
    return dict((k[len(prefix):] if k.startswith(prefix) else k, v) for k, v in settings.items())


def full_settings(controller, settings=None):
    """Every own setting of ``controller``: code defaults <- its variant <- ``settings``
    (validated; a ``turn_rate_min`` above ``turn_rate_max`` is a BadParameter)."""
    from minitaxis.baselines import make

    settings = dict(settings or {})
    learner, motion, interval, baseline = split(controller, settings)
    out = {}
    if is_learner(controller):
        out.update(params_mod.Params(**learner_settings(controller, learner)).to_dict())
    if uses_motion(controller):
        out.update(motion_mod.Motion(**motion).to_dict())
        out["interval"] = limits.interval(DEFAULT_INTERVAL_S if interval is None else interval)
    if not is_learner(controller) and controller != "run-tumble":
        b = make(controller, baseline, rng=lambda: 0.5)
        out.update(dict((k, getattr(b, k)) for k in setting_names(controller)))
    return out


def load(path=None):
    """``{controller: own settings}`` of a presets file (default the shipped one; none if
    it does not exist). Unknown controllers or names are a :class:`BadParameter`."""
    from sim.compare import check_controller

    path = PRESETS_PATH if path is None else path
    if path == PRESETS_PATH and not os.path.exists(path):
        return {}
    data = _read_toml(path)
    out = {}
    for controller, table in data.items():
        if not isinstance(table, dict):
            continue  # top-level notes (budget, seeds) are not settings
        check_controller(controller)
        try:
            full_settings(controller, table)  # every name applies, every value is valid
        except BadParameter as e:
            raise BadParameter("presets %s [%s]: %s" % (files.shown(path, 200),
                                                        files.shown(controller), e))
        out[controller] = dict(table)
    return out


def _read_toml(path):
    return files.load_toml(path, "presets", MAX_PRESETS_BYTES)


def _toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return "%d" % value
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"%s"' % value.replace("\\", "\\\\").replace('"', '\\"')
    raise BadParameter("value %r cannot be written to TOML" % (value,))


def _toml_key(key):
    bare = all(c.isalnum() or c in "_-" for c in key)
    return key if bare and key else '"%s"' % key


def dumps_toml(settings, tables=None, comments=()):
    """TOML text: ``comments`` as ``#`` lines, top-level ``settings``, then ``tables``
    (``{name: {key: value}}``). Keys with a dot are quoted, so they stay flat."""
    lines = ["# " + c if c else "#" for c in comments]
    for k, v in settings.items():
        lines.append("%s = %s" % (_toml_key(k), _toml_value(v)))
    for name, table in (tables or {}).items():
        lines.append("")
        lines.append("[%s]" % _toml_key(name))
        for k, v in table.items():
            lines.append("%s = %s" % (_toml_key(k), _toml_value(v)))
    return "\n".join(lines) + "\n"


def plan(controllers, scenarios, seeds, seed=0, duration=800.0, interval=None, learner=None,
         motion=None, scenario_settings=None, baseline_settings=None, presets=None, out=None):
    """:func:`sim.compare.plan` with each controller's preset under the given settings:
    ``code defaults <- variant <- presets[controller] <- learner/motion/interval/baseline``.
    ``interval=None``: the preset's, else the default."""
    from sim import compare

    presets = presets or {}
    baseline_settings = baseline_settings or {}
    runs = []
    for c in controllers:
        compare.check_controller(c)
        pl, pm, pi, pb = split(c, presets.get(c, {}))
        pl.update(learner or {})
        pm.update(motion or {})
        pb.update(baseline_settings.get(c, {}))
        step = interval if interval is not None else (DEFAULT_INTERVAL_S if pi is None else pi)
        runs += compare.plan([c], scenarios, seeds, seed, duration, float(step), pl, pm,
                             scenario_settings, {c: pb} if pb else {}, out=out)
    return runs
