"""Per-controller settings: which names a controller takes, the tuned presets, TOML files.

A controller's *own settings* are flat ``{name: value}`` in the names of its
code: its :class:`~minitaxis.setting.Setting` records (the learner's are
:mod:`minitaxis.params`'), the motion's (:mod:`minitaxis.motion`) when it
drives the motion primitives, and ``interval`` (:mod:`minitaxis.loop`) when it
runs at the loop's interval (:meth:`minitaxis.controllers.Controller.split`).
On the command line (``--param``, ``--config``) a controller's own names carry
its name as a prefix (``extremum-seeking.gain``) unless its settings are plain
(the learner's, shared by every learner row); the motion's and the loop's are
always plain (:func:`param_names`).

The shipped presets (:data:`PRESETS_PATH`, ``sim/data/presets.toml``) hold one
table per controller, written by ``tools/tune_all.py`` from one recorded
tuning protocol; ``minitaxis compare`` layers them as
``code defaults <- variant <- preset <- --config/--param`` (:func:`plan`).
``minitaxis sim`` and ``run`` do not read them.
"""

import os

from minitaxis import controllers as registry
from minitaxis import files
from minitaxis.errors import BadParameter

__all__ = ["PRESETS_PATH", "param_names", "from_params", "load", "dumps_toml", "plan"]

MAX_PRESETS_BYTES = files.MAX_FILE_BYTES
"""The largest presets file read (1 MiB; the shipped one is a few kB)."""

PRESETS_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "presets.toml")


def param_names(controller, settings):
    """Own ``settings`` in the names ``--param``/``--config`` take (own names prefixed, unless
    the controller's settings are plain)."""
    entry = registry.get(controller)
    own = () if entry.plain else entry.setting_names
    return dict(((controller + "." + k) if k in own else k, v) for k, v in settings.items())


def from_params(controller, settings):
    """The inverse of :func:`param_names`: ``--param`` names -> own names."""
    prefix = controller + "."
    return dict((k[len(prefix):] if k.startswith(prefix) else k, v) for k, v in settings.items())


def load(path=None):
    """``{controller: own settings}`` of a presets file (default the shipped one; none if
    it does not exist). Unknown controllers or names are a :class:`BadParameter`."""
    path = PRESETS_PATH if path is None else path
    if path == PRESETS_PATH and not os.path.exists(path):
        return {}
    data = _read_toml(path)
    out = {}
    for controller, table in data.items():
        if not isinstance(table, dict):
            continue  # top-level notes (budget, seeds) are not settings
        try:  # every name applies, every value is valid (an interval of 1e-9 s is not)
            registry.get(controller).full_settings(table)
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


def plan(controllers, scenarios, seeds, seed=0, duration=800.0, interval=None, shared=None,
         motion=None, scenario_settings=None, own=None, presets=None, out=None):
    """:func:`sim.compare.plan` with each controller's preset under the given settings:
    ``code defaults <- variant <- presets[controller] <- shared, motion, interval, own``.
    ``interval=None``: the preset's, else the default."""
    from sim import compare

    presets = presets or {}
    own = own or {}
    runs = []
    for c in controllers:
        entry = registry.get(c)
        p_own, p_motion, p_interval = entry.split(presets.get(c, {}))
        if entry.plain:
            p_own.update(shared or {})
        p_own.update(own.get(c, {}))
        p_motion.update(motion or {})
        step = interval if interval is not None else p_interval
        runs += compare.plan([c], scenarios, seeds, seed, duration,
                             None if step is None else float(step), {}, p_motion,
                             scenario_settings, {c: p_own} if p_own else {}, out=out)
    return runs
