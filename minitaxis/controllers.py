"""Every controller minitaxis can run, in one registry: what it is, what builds it, what it takes.

========================== ======= ====== ======== ======= =====================================
name                       sensors motion interval actions what runs
========================== ======= ====== ======== ======= =====================================
``learner``                1       yes    loop's   yes     the thesis's four-state Q-learner
``learner:active-penalty`` 1       yes    loop's   yes     the learner, active steps penalised
``learner:filter``         1       yes    loop's   yes     the learner comparing window means
``learner:decay``          1       yes    loop's   yes     the learner, epsilon decaying
``learner:stay-explore``   1       yes    loop's   yes     the learner, epsilon off the best
``run-tumble``             1       yes    loop's   yes     run while the reading rises
``extremum-seeking``       1       no     own      no      dither + washout (Cochran, Krstic)
``braitenberg``            2       no     own      no      vehicle 2b, crossed excitatory
``random-walk``            0       yes    loop's   yes     blind Markov switch: the floor
``beeclust``               1       no     own      no      wait at meetings (team only)
========================== ======= ====== ======== ======= =====================================

Each row is one :class:`Controller`; :data:`CONTROLLERS` holds them in table
order (the order of ``minitaxis compare``'s tables), :data:`ALONE` the names of
those that run alone (every one but the team-only ones), and :func:`get` finds
one by name, the one place that says "unknown controller". Adding a controller
means adding its module (a class with ``build``, ``act``, ``to_dict`` and
``from_dict``, its ``SETTINGS`` and ``SPACE``) and one entry here; ``run``,
``sim``, ``compare``, ``tune``, the presets, ``report``, the engines and the
environments get it from the registry. Nothing else lists the names.

What an entry holds:

================= ==========================================================================
field             meaning
================= ==========================================================================
``name``          the name every command takes (``--controller NAME``)
``summary``       one line, for tables and ``--help``
``scalar``        ``"module:Class"`` of the controller for :func:`minitaxis.run_loop`: its
                  ``build(rng, motion, settings)`` is the factory, ``to_dict()`` /
                  ``from_dict(d, rng, motion)`` its checkpoint state
``batch``         ``"module:attr"`` of its form for the numpy batch engine, or None (it
                  then runs on the scalar engine); :mod:`sim.batch_controllers` sets the
                  interface (``Form.prepare(jobs)``, ``Form(jobs, prepared, slots)``,
                  ``decide``) and the engine finds a job's form here
``integer``       ``"module:Class"`` of its small-int form for a microcontroller
                  (:class:`minitaxis.IntLearner` for the learner,
                  :class:`minitaxis.IntRunTumble` for run-and-tumble), or None
``settings``      its own settings, :class:`~minitaxis.setting.Setting` records (a
                  ``"module:SETTINGS"`` string, resolved when first used)
``search``        its own search space: rows ``(name, low, high, scale)`` (or
                  ``"module:SPACE"`` strings); :meth:`Controller.space` adds the motion's
                  and the loop's when it uses them
``variant``       settings it fixes over the code defaults (the learner's variants)
``uses_motion``   whether its phase drives the learner's motion primitives
                  (:class:`minitaxis.Motion`, on the run's ``"motion"`` stream)
``sensors``       readings it needs per decision: 0 (it ignores them), 1, or 2 (a
                  two-sensor reading, ``read_pair``)
``has_actions``   whether its ``action`` means anything (else always 0)
``plain``         its settings are given without a prefix (``epsilon=0.2``: the learner's,
                  shared by every learner row); a controller's own otherwise take its name
                  as one (``extremum-seeking.gain=10``)
``sharing``       the sharing modes it takes when several robots share one room
                  (:mod:`minitaxis.sharing`; ``none`` costs nothing and is every
                  controller's); the learners take every mode
``team_only``     its law needs other robots (BEECLUST waits at meetings): it runs only
                  with several robots, and the single-robot studies (``compare``
                  without ``--robots``, the presets, the held-out suite) leave it out
================= ==========================================================================

Its interval is its own when ``interval`` is one of its settings, else the
loop's (:data:`minitaxis.loop.DEFAULT_INTERVAL_S`, ``--param interval=``).

The variants' numbers were chosen by measurement on seeds (1000 on) other than
those the study's tables use: ``filter_window`` 2 (of 2, 3, 4: every window
slowed the learner, 2 least), ``epsilon_decay`` 0.995 (of 0.99, 0.995, 0.998
with ``epsilon_min`` 0 or 0.02: no difference beyond noise; 0.995 reaches the
floor within a run), ``epsilon_explore`` 0.2 with ``stay_fraction`` 0.8 (of
0.2, 0.3 x 0.5, 0.8, 0.9).

Standard library only and MicroPython-safe to import: every heavy part is a
``"module:attr"`` string, imported when first used.
"""

from minitaxis.errors import BadParameter

DEFAULT = "learner"  # the controller a command runs when none is named: the thesis's
NONE = "none"  # the sharing mode that costs nothing
_STATE_SETTINGS = ("params", "settings")  # where a to_dict() keeps its own settings


def resolve(path):
    """The object a ``"module:attr"`` string names (``attr`` may be dotted)."""
    module, _, attr = path.partition(":")
    obj = __import__(module)
    for part in module.split(".")[1:] + attr.split("."):
        obj = getattr(obj, part)
    return obj


def _rows(parts):
    out = []
    for part in parts:
        if isinstance(part, str):
            out.extend(resolve(part))
        else:
            out.append(part)
    return tuple(out)


class Controller:
    """One controller of the registry; see the module docstring for the fields.

    ``Controller(name, summary, scalar, settings=(), search=(), variant=None, batch=None,
    integer=None, uses_motion=False, sensors=1, has_actions=True, plain=False,
    sharing=("none",), team_only=False)``.
    """

    __slots__ = ("name", "summary", "scalar", "batch", "integer", "_settings", "_search",
                 "variant", "uses_motion", "sensors", "has_actions", "plain", "_sharing",
                 "team_only", "_resolved")

    def __init__(self, name, summary, scalar, settings=(), search=(), variant=None, batch=None,
                 integer=None, uses_motion=False, sensors=1, has_actions=True, plain=False,
                 sharing=(NONE,), team_only=False):
        if sensors not in (0, 1, 2):
            raise BadParameter("sensors=%r of %s is invalid: expected 0, 1 or 2"
                               % (sensors, name))
        self.name = name
        self.summary = summary
        self.scalar = scalar
        self.batch = batch
        self.integer = integer
        self._settings = settings
        self._search = search
        self.variant = dict(variant or {})
        self.uses_motion = uses_motion
        self.sensors = sensors
        self.has_actions = has_actions
        self.plain = plain
        self._sharing = sharing
        self.team_only = bool(team_only)
        self._resolved = {}

    def _get(self, key, make):
        if key not in self._resolved:
            self._resolved[key] = make()
        return self._resolved[key]

    @property
    def sharing(self):
        """The sharing modes it takes (a tuple; ``"module:attr"`` resolved when first used)."""
        s = self._sharing
        return self._get("sharing", lambda: tuple(resolve(s) if isinstance(s, str) else s))

    # -- what it takes -------------------------------------------------------------------

    @property
    def settings(self):
        """Its own settings, :class:`~minitaxis.setting.Setting` records, in order."""
        s = self._settings
        return self._get("settings", lambda: resolve(s) if isinstance(s, str) else tuple(s))

    @property
    def setting_names(self):
        """The names of its own settings."""
        return tuple(s.name for s in self.settings)

    @property
    def own_interval(self):
        """True when it runs at an interval of its own (one of its settings), else at the
        loop's."""
        return "interval" in self.setting_names

    def groups(self):
        """``(("own", records), ("motion", records), ("loop", records))``: every setting it
        takes, by who holds it (motion and loop only when it uses them)."""
        from minitaxis import loop, motion

        out = [("own", self.settings)]
        if self.uses_motion:
            out.append(("motion", motion.SETTINGS))
        if not self.own_interval:
            out.append(("loop", loop.SETTINGS))
        return tuple(out)

    def all_settings(self):
        """``{name: Setting}`` of every setting it takes (its own, the motion's, the loop's)."""
        out = {}
        for _, records in self.groups():
            for s in records:
                out[s.name] = s
        return out

    def own_names(self):
        """Every setting name it takes, in order: its own, the motion's, the loop's."""
        return tuple(self.all_settings())

    def space(self):
        """Its search space: :class:`~minitaxis.setting.Range` records over its settings
        (its own rows, then the motion's and the loop's when it uses them)."""
        return self._get("space", self._space)

    def _space(self):
        from minitaxis import loop, motion
        from minitaxis.setting import Range

        rows = _rows(self._search)
        if self.uses_motion:
            rows += motion.SPACE
        if not self.own_interval:
            rows += loop.SPACE
        known = self.all_settings()
        out = []
        for name, low, high, scale in rows:
            if name not in known:
                raise BadParameter("search range %r of %s names no setting of it"
                                   % (name, self.name))
            out.append(Range(known[name], low, high, scale))
        return tuple(out)

    # -- settings ------------------------------------------------------------------------

    def split(self, settings):
        """``(own, motion, interval or None)`` of flat ``settings`` in the names it takes;
        a name it does not take is a ``BadParameter`` listing those it does."""
        own, motion, interval = {}, {}, None
        groups = self.groups()
        for name in settings:
            for group, records in groups:
                if any(s.name == name for s in records):
                    break
            else:
                raise BadParameter("setting %r does not apply to controller %s: expected one "
                                   "of %s" % (name, self.name, ", ".join(self.own_names())))
            if group == "own":
                own[name] = settings[name]
            elif group == "motion":
                motion[name] = settings[name]
            else:
                interval = settings[name]
        return own, motion, interval

    def merged(self, own=None):
        """Its own settings as it runs them: its ``variant`` under ``own`` (a new dict)."""
        out = dict(self.variant)
        out.update(own or {})
        return out

    def check(self, own=None):
        """Every own setting, checked: code defaults <- ``variant`` <- ``own``; a bad name or
        value is a ``BadParameter`` naming it (each record checks its value, the
        controller's constructor what the values must satisfy together)."""
        given = self.merged(own)
        names = self.setting_names
        for key in given:
            if key not in names:
                raise BadParameter("setting %r does not apply to controller %s: expected one "
                                   "of %s" % (key, self.name, ", ".join(self.own_names())))
        out = dict((s.name, s.check(given[s.name] if s.name in given else s.default))
                   for s in self.settings)
        self.build(settings=out)  # what the values must satisfy together
        return out

    def full_settings(self, settings=None):
        """Every setting it takes with its value: code defaults <- ``variant`` <- the flat
        ``settings`` (checked; a ``turn_rate_min`` above ``turn_rate_max`` is refused)."""
        from minitaxis import loop
        from minitaxis.motion import Motion

        own, motion, interval = self.split(dict(settings or {}))
        out = self.check(own)
        if self.uses_motion:
            out.update(Motion(**motion).to_dict())
        if not self.own_interval:
            out["interval"] = loop.SETTINGS[0].check(
                loop.DEFAULT_INTERVAL_S if interval is None else interval)
        return out

    def interval(self, own=None, default=None):
        """The decision interval it runs at, s: its own setting (``own`` over its default)
        when it has one, else ``default`` (the loop's: ``minitaxis.loop.DEFAULT_INTERVAL_S``
        when None)."""
        if self.own_interval:
            given = self.merged(own)
            s = dict((r.name, r) for r in self.settings)["interval"]
            return s.check(given["interval"] if "interval" in given else s.default)
        if default is None:
            from minitaxis.loop import DEFAULT_INTERVAL_S

            return DEFAULT_INTERVAL_S
        return default

    # -- building and restoring ----------------------------------------------------------

    @property
    def controller_class(self):
        """The class of its scalar form (``scalar``, imported when first used)."""
        return self._get("class", lambda: resolve(self.scalar))

    def batch_form(self):
        """Its form for the batch engine (``batch`` resolved), or None."""
        return None if self.batch is None else self._get("batch", lambda: resolve(self.batch))

    def build(self, rng=None, motion=None, settings=None):
        """The controller for :func:`minitaxis.run_loop`: ``rng`` its own random source (a
        zero-argument callable of floats in [0, 1)), ``motion`` a :class:`minitaxis.Motion`
        (used only when it uses the motion primitives; default settings when None),
        ``settings`` its own, over its ``variant``."""
        if self.uses_motion and motion is None:
            from minitaxis.motion import Motion

            motion = Motion()
        return self.controller_class.build(rng, motion if self.uses_motion else None,
                                           self.merged(settings))

    def state(self, controller):
        """Its checkpoint state (JSON-compatible)."""
        return controller.to_dict()

    def restore(self, d, rng=None, motion=None):
        """A controller restored from :meth:`state` output, every field checked."""
        if self.uses_motion and motion is None:
            from minitaxis.motion import Motion

            motion = Motion()
        return self.controller_class.from_dict(d, rng, motion if self.uses_motion else None)

    @staticmethod
    def saved_settings(d):
        """The own settings a :meth:`state` dict holds (``{}`` when it holds none): under
        ``"params"`` (the learner's :class:`~minitaxis.Params`) or ``"settings"`` (the
        baselines')."""
        for key in _STATE_SETTINGS:
            if key in d:
                return d[key]
        return {}

    def resettled(self, controller, settings, rng=None, motion=None):
        """``controller`` restored with its own ``settings`` replacing the saved ones (its
        state kept: ``run --resume --override-params``)."""
        d = dict(self.state(controller))
        key = next((k for k in _STATE_SETTINGS if k in d), _STATE_SETTINGS[-1])
        d[key] = dict(self.saved_settings(d), **settings)
        return self.restore(d, rng, motion)

    def replayed(self, reading):
        """What to feed it again for a logged ``reading`` (a resumed run's replay): the
        reading itself; for a two-sensor controller, which logs the pair's mean (all its
        state depends on), the pair ``(mean, mean)``."""
        return (reading, reading) if self.sensors == 2 else reading

    def __repr__(self):
        return "Controller(%r)" % (self.name,)


_LEARNER = "minitaxis.loop:LearnerController"
_PARAMS = "minitaxis.params:SETTINGS"
_BATCH_LEARNER = "sim.batch_controllers.learner:BatchLearnerController"
_INT_LEARNER = "minitaxis.intlearner:IntLearner"


_SHARING_MODES = "minitaxis.sharing:MODES"  # every mode


def _learner(name, summary, variant=None, search=()):
    """A learner entry; ``summary`` may name its variant's numbers (``%(filter_window)d``)."""
    return Controller(name, summary % dict(variant or {}), _LEARNER, _PARAMS, ("minitaxis.params:SPACE",) + search,
                      variant, batch=_BATCH_LEARNER, integer=_INT_LEARNER, uses_motion=True,
                      plain=True, sharing=_SHARING_MODES)


CONTROLLERS = (
    _learner(DEFAULT, "the thesis's four-state Q-learner (docs/method.md)"),
    _learner("learner:active-penalty", "active steps that do not improve get passive_penalty",
             {"reward_rule": "active-penalty"}),
    _learner("learner:filter", "r compares means of the last %(filter_window)d readings",
             {"filter_window": 2},
             (("filter_window", 2, 8, "int"),)),
    _learner("learner:decay", "epsilon decays by %(epsilon_decay)g per decision to "
             "epsilon_min",
             {"epsilon_schedule": "decay", "epsilon_decay": 0.995},
             (("epsilon_decay", 0.98, 0.9999, "linear"), ("epsilon_min", 0.0, 0.05, "linear"))),
    _learner("learner:stay-explore", "epsilon_explore below stay_fraction of the best reading "
             "so far", {"epsilon_schedule": "stay-explore"},
             (("epsilon_explore", 0.0, 0.6, "linear"), ("stay_fraction", 0.5, 0.99, "linear"))),
    Controller("run-tumble", "run while the reading rises, tumble otherwise (no learning)",
               "minitaxis.baselines.run_tumble:RunAndTumble",
               "minitaxis.baselines.run_tumble:SETTINGS",
               batch="sim.batch_controllers.run_tumble:BatchRunTumble",
               integer="minitaxis.intruntumble:IntRunTumble", uses_motion=True),
    Controller("extremum-seeking", "Cochran & Krstic 2009: dither + washout",
               "minitaxis.baselines.extremum:ExtremumSeeking",
               "minitaxis.baselines.extremum:SETTINGS", ("minitaxis.baselines.extremum:SPACE",),
               batch="sim.batch_controllers.extremum:BatchExtremumSeeking", has_actions=False),
    Controller("braitenberg", "vehicle 2b, two sensors, crossed excitatory",
               "minitaxis.baselines.braitenberg:Braitenberg2b",
               "minitaxis.baselines.braitenberg:SETTINGS",
               ("minitaxis.baselines.braitenberg:SPACE",),
               batch="sim.batch_controllers.braitenberg:BatchBraitenberg", sensors=2,
               has_actions=False),
    Controller("random-walk", "blind run-and-tumble: the floor",
               "minitaxis.baselines.random_walk:RandomWalk",
               "minitaxis.baselines.random_walk:SETTINGS",
               ("minitaxis.baselines.random_walk:SPACE",),
               batch="sim.batch_controllers.random_walk:BatchRandomWalk", uses_motion=True,
               sensors=0),
    Controller("beeclust", "BEECLUST: rest at each meeting, longer in brighter light (no "
               "messages)", "minitaxis.baselines.beeclust:Beeclust",
               "minitaxis.baselines.beeclust:SETTINGS", ("minitaxis.baselines.beeclust:SPACE",),
               batch="sim.batch_controllers.beeclust:BatchBeeclust", has_actions=False,
               team_only=True),
)
NAMES = tuple(c.name for c in CONTROLLERS)
ALONE = tuple(c.name for c in CONTROLLERS if not c.team_only)
_BY_NAME = dict((c.name, c) for c in CONTROLLERS)


def get(name):
    """The :class:`Controller` called ``name``; ``BadParameter`` listing every name if none is."""
    entry = _BY_NAME.get(name) if isinstance(name, str) else None
    if entry is None:
        raise BadParameter("unknown controller %r: expected one of %s" % (name, ", ".join(NAMES)))
    return entry


def route(settings):
    """``(plain, {controller: {own name: value}})``: the ``NAME.SETTING`` settings of
    ``settings`` (a controller's own, its name as a prefix) apart from the plain ones."""
    plain, prefixed = {}, {}
    for key, value in settings.items():
        owner, dot, name = key.rpartition(".")
        if not dot:
            plain[key] = value
            continue
        if owner not in _BY_NAME:
            raise BadParameter("unknown setting %r: %r is not a controller (expected one of %s)"
                               % (key, owner, ", ".join(NAMES)))
        entry = _BY_NAME[owner]
        if name not in entry.setting_names:
            raise BadParameter("unknown setting %r: %s has %s" % (
                key, owner, ", ".join(entry.setting_names) or "no settings of its own"))
        prefixed.setdefault(owner, {})[name] = value
    return plain, prefixed
