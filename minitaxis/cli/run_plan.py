"""What ``minitaxis run`` runs: the controller, its settings, its interval, its sensors.

``run --controller NAME`` takes any controller of the registry
(:mod:`minitaxis.controllers`), set up as ``minitaxis compare`` sets it up:

    code defaults <- variant <- preset <- --config <- --param <- --interval

The preset is the controller's table of the shipped tuned presets
(:data:`sim.presets.PRESETS_PATH`), of ``--presets FILE.toml``, or none with
``--presets none``. Settings are those of every command
(:mod:`minitaxis.cli.settings_use`): the learner's (plain names, for the learner
and its variants), the motion's, the loop's ``interval``, a controller's own
as ``CONTROLLER.NAME``, and scenario settings; those the controller does not
take are named in one line. A controller with an interval of its own
(extremum seeking's 0.1 s, a Braitenberg vehicle's) runs at it: ``--interval``
sets it (``CONTROLLER.interval``), the loop's ``interval`` setting does not.

A controller that reads two sensors (Braitenberg 2b) takes ``--sensor`` twice,
left then right; every other one takes it once.
"""

from minitaxis import controllers as registry
from minitaxis.errors import BadParameter, UsageError

__all__ = ["RunPlan", "plan", "check_sensors"]

PRESETS_NONE = "none"


class RunPlan:
    """The controller of a run and everything it is set up with.

    ``entry`` the registry's :class:`~minitaxis.controllers.Controller`; ``own`` its own
    settings (checked, over its variant); ``motion`` the motion's (``{}`` for a
    controller without motion primitives); ``interval`` its decision interval, s;
    ``preset`` where its preset came from ("shipped", a file, "none"); ``unused`` the
    clauses naming the settings it does not use.
    """

    def __init__(self, entry, own, motion, interval, preset, unused):
        self.entry = entry
        self.own = own
        self.motion = motion
        self.interval = interval
        self.preset = preset
        self.unused = unused

    def checkpoint_run(self, seed):
        """The checkpoint's ``"run"``: what a resumed run must match."""
        return {"seed": seed, "interval": self.interval, "controller": self.entry.name,
                "settings": dict(self.own), "motion": dict(self.motion)}

    def settings(self):
        """Every setting it runs with, flat: its own, the motion's, the interval."""
        out = dict(self.own)
        out.update(self.motion)
        out["interval"] = self.interval
        return out


def _preset(args, entry):
    """``(the controller's preset table, where it came from)``."""
    from minitaxis.cli.options import path_option
    from sim import presets

    source = path_option("--presets", getattr(args, "presets", None))
    if source == PRESETS_NONE:
        return {}, PRESETS_NONE
    try:
        tables = presets.load(source)
    except BadParameter as e:
        raise UsageError(str(e))
    return dict(tables.get(entry.name, {})), source or "shipped"


def plan(args, settings):
    """The :class:`RunPlan` of ``args`` (``--controller``, ``--presets``, ``--interval``)
    and the flat ``settings`` (``--config`` then ``--param``)."""
    from minitaxis.cli import settings_use
    from minitaxis.cli.options import interval_option
    from minitaxis.loop import DEFAULT_INTERVAL_S
    from minitaxis.motion import Motion

    try:
        entry = registry.get(getattr(args, "controller", None) or registry.DEFAULT)
    except BadParameter as e:
        raise UsageError(str(e))
    table, source = _preset(args, entry)
    plain, prefixed = settings_use.sort(settings)
    try:
        own, motion, interval = entry.split(table)
    except BadParameter as e:
        raise UsageError("--presets %s: %s" % (source, e))
    if entry.plain:
        own.update(plain["learner"])
    own.update(prefixed.get(entry.name, {}))
    motion.update(plain["motion"] if entry.uses_motion else {})
    given = args.interval
    if entry.own_interval:
        if given is not None:
            own["interval"] = interval_option("--interval", given)
    elif given is not None:
        interval = interval_option("--interval", given)
    elif "interval" in plain["loop"]:
        interval = interval_option("--param interval", plain["loop"]["interval"])
    try:
        own = entry.check(own)
        if entry.own_interval:
            interval = entry.interval(own)
        motion = Motion(**motion).to_dict() if entry.uses_motion else {}
    except BadParameter as e:
        raise UsageError(str(e))
    interval = interval_option("interval", DEFAULT_INTERVAL_S if interval is None else interval)
    unused = settings_use.controller_clauses(entry.name, plain, prefixed, entry=entry)
    unused.append(settings_use.clause("scenario settings", "the simulator's and the twin's",
                                      "run", plain["scenario"]))
    return RunPlan(entry, own, motion, float(interval), source, unused)


def check_sensors(entry, specs):
    """The ``--sensor`` specs for ``entry``: two (left, right) for a controller that reads
    two, else one; a UsageError in one line otherwise."""
    specs = list(specs or ())
    need = 2 if entry.sensors == 2 else 1
    if len(specs) == need:
        return specs
    given = ", ".join(repr(s) for s in specs)
    if need == 2:
        raise UsageError("controller %s reads two sensors: give --sensor twice, left then "
                         "right (got %d: %s)" % (entry.name, len(specs), given))
    raise UsageError("controller %s reads one sensor: give --sensor once (got %d: %s)"
                     % (entry.name, len(specs), given))
