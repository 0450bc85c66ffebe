"""Parameters of the learner (``docs/method.md``, "The learner's rule, exactly").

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
in :mod:`minitaxis.variants`); at their defaults the learner is exactly the
thesis rule. Each parameter is a :class:`minitaxis.setting.Setting` in
:data:`SETTINGS` (name, default, range, description), the one source of the
table above, of ``--help`` and of ``docs/settings.md``.

The defaults are the project's, chosen by measurement with ``tools/sweep.py``
(see ``docs/study.md``, "How the defaults were chosen"): a high ``p_active_to_passive``
(0.9), a low ``p_passive_to_active`` (0.02), a static ``epsilon`` (0.1) and a
low ``discount`` (0.1), as the thesis used; it did not publish its values.
"""

from minitaxis.errors import BadParameter
from minitaxis.setting import CHOICE, INTEGER, PHASE, Setting

# The one source of truth for the learner's names, defaults and ranges, in this order.
SETTINGS = (
    Setting("learning_rate", 0.1, 0.0, 1.0, "", "Q-learning step size (the thesis's alpha_qt)",
            low_open=True, expected="0 < x <= 1"),
    Setting("discount", 0.1, 0.0, 1.0, "", "discount factor gamma (the thesis keeps it low)",
            high_open=True, expected="0 <= x < 1"),
    Setting("epsilon", 0.1, 0.0, 1.0, "", "probability of a uniformly random action",
            expected="0 <= x <= 1"),
    Setting("p_active_to_passive", 0.9, 0.0, 1.0, "",
            "Markov switch Pr(f=0 given f=1) at a decision with a=0 (the thesis's alpha)",
            expected="0 <= x <= 1"),
    Setting("p_passive_to_active", 0.02, 0.0, 1.0, "",
            "Markov switch Pr(f=1 given f=0) at a decision with a=0 (the thesis's beta)",
            expected="0 <= x <= 1"),
    Setting("passive_penalty", -2.0, None, 0.0, "", "reward of a passive step that did not "
            "improve (the thesis's -2)", expected="x <= 0"),
    Setting("initial_phase", 1, 0, 1, "", "phase before the first decision (0 passive, "
            "1 active)", kind=PHASE),
    # Variants (RQ2), all off by default: at the defaults the learner is the thesis rule.
    # The exact rules are in minitaxis/variants.py.
    Setting("reward_rule", "thesis", unit="", description="the reward rule: 'thesis' or "
            "'active-penalty' (active steps that do not improve are penalised)", kind=CHOICE,
            choices=("thesis", "active-penalty")),
    Setting("filter_window", 1, 1, 64, "readings", "readings averaged before comparing (1: "
            "no filter)", kind=INTEGER),
    Setting("epsilon_schedule", "static", unit="", description="epsilon per decision: "
            "'static', 'decay' or 'stay-explore'", kind=CHOICE,
            choices=("static", "decay", "stay-explore")),
    Setting("epsilon_decay", 0.998, 0.0, 1.0, "", "factor per decision (epsilon_schedule "
            "'decay')", low_open=True, expected="0 < x <= 1"),
    Setting("epsilon_min", 0.005, 0.0, 1.0, "", "floor of the decay (epsilon_schedule "
            "'decay')", expected="0 <= x <= 1"),
    Setting("epsilon_explore", 0.2, 0.0, 1.0, "", "epsilon well below the best reading so far "
            "(epsilon_schedule 'stay-explore')", expected="0 <= x <= 1"),
    Setting("stay_fraction", 0.8, 0.0, 1.0, "", "share of the best reading from which the "
            "robot stays (epsilon_schedule 'stay-explore')", expected="0 <= x <= 1"),
)

# Search space of ``minitaxis tune`` for the thesis rule: rows ``(name, low, high, scale)``,
# scale ``"linear"``, ``"log"`` or ``"int"``, each inside the range above (the rule's
# semantics are untouched: only values change). p_active_to_passive stays below 1: at 1
# both actions end every active phase. The variants add theirs (their entries in
# :mod:`minitaxis.controllers`).
SPACE = (
    ("p_active_to_passive", 0.01, 0.99, "log"),
    ("p_passive_to_active", 0.005, 0.99, "log"),
    ("epsilon", 0.0, 0.3, "linear"),
    ("learning_rate", 0.01, 1.0, "log"),
    ("discount", 0.0, 0.95, "linear"),
)

NAMES = tuple(s.name for s in SETTINGS)
DEFAULTS = dict((s.name, s.default) for s in SETTINGS)


# Q stays within [passive_penalty / (1 - discount), 0] (the update is a contraction);
# keep that bound, and so every intermediate of the update, far inside the float range.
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
        for s in SETTINGS:
            values[s.name] = s.check(kwargs[s.name] if s.name in kwargs else s.default)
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
