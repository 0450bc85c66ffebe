"""The four-state Q-learner of the reference thesis (``docs/method.md``, "The learner's rule, exactly").

State ``s = 2*f + r``:

===== ======= ========== ==========================
``s`` phase f improved r meaning
===== ======= ========== ==========================
0     0       0          passive, not improving
1     0       1          passive, improving
2     1       0          active, not improving
3     1       1          active, improving
===== ======= ========== ==========================

Actions: 0 lets the two-state Markov switch decide the phase
(``p_active_to_passive`` when active, ``p_passive_to_active`` when passive);
1 forces a phase switch.

One decision, ``step(reading)``, in the steps ``docs/method.md`` numbers (the code's
comments carry the same numbers; :class:`minitaxis.IntLearner` and the batch
learner use them too):

1. **validate**: a reading that is not a finite real number raises
   ``BadReading`` and changes nothing;
2. **compare**: ``r = 1`` if the reading is above the previous one, else 0
   (first step: ``r = 0``);
3. **reward** of the phase ``f`` that produced the reading, memory ``m``:
   first step ``R = 0`` (``m`` untouched); passive ``R = 0`` if ``r`` else
   ``passive_penalty``; active ``R = m / 2``; then ``m = R``;
4. **update** (not on the first step; ``(s, a)`` the previous state and
   action, ``s' = 2*f + r``)::

       Q[s][a] += learning_rate * (R + discount * max(Q[s'][0], Q[s'][1]) - Q[s][a])

5. **draw** exactly three uniforms, ``u_explore, u_action, u_switch``, in
   that order, whatever branch follows;
6. **act**: ``a' = (1 if u_action < 0.5 else 0)`` if ``u_explore < epsilon``,
   else ``argmax Q[s']``, a tie to 0;
7. **switch**: ``a' = 1`` flips the phase; else it flips if ``u_switch < p``,
   ``p`` the switch probability of the phase;
8. **remember** the reading, ``s = s'``, ``a = a'``; return the new phase.

The draws are taken right after the reading is validated, before any state
changes; nothing else in a decision depends on them earlier, so the order
is the specified one and a bad random source is found before it can leave
the learner half-updated. The first draw is checked (a float in [0, 1),
else ``BadParameter`` naming the source); after it the source is called
directly, with no per-decision check.

This class holds the thesis rule alone. The reward-design variants (RQ2),
selected by :class:`Params` (``reward_rule``, ``filter_window``,
``epsilon_schedule``), live in one :class:`minitaxis.variants.Variants`
object built once from the parameters, which holds their code, their exact
specification and their state; at the defaults there is none
(``variants is None``) and the learner is exactly the rule above.

A decision allocates nothing that outlives it: the Q-table is a flat,
preallocated list of eight floats, the filter a preallocated ring of ``w``
floats, and all state lives in instance slots.
The module runs unchanged under MicroPython.
"""

from minitaxis.errors import BadParameter, BadReading
from minitaxis import variants as variants_module
from minitaxis.params import Q_BOUND, Params
from minitaxis.prng import check_stream, own_stream
from minitaxis.setting import is_bool
from minitaxis.statecheck import FLOAT, StateCheck, core_rows

_FORMAT = 1  # version of the to_dict() layout
_STATE_KEYS = ("format", "params", "q", "phase", "state", "action", "reward", "memory",
               "previous_reading", "steps", "filter_readings", "epsilon_next", "epsilon_used",
               "best_reading")


def _default_rng():
    return own_stream(None, 0)


def as_reading(reading):
    """``reading`` as a finite float, or ``BadReading`` (one line); never changes state.

    Ints, floats and numpy scalars (``float32``, ``int64``...) are accepted, as
    :class:`Params` accepts them; bools (numpy's too), ``None``, strings, NaN,
    infinities and ints beyond the float range are not.
    """
    t = type(reading)
    if t is float:
        x = reading
    elif t is int:
        try:
            x = float(reading)
        except OverflowError:
            raise BadReading("reading %r is out of the float range" % (reading,))
    else:
        if reading is None or is_bool(reading) or not hasattr(reading, "__float__"):
            raise BadReading(
                "reading %r (%s) is not a number: expected a finite float" % (reading, t.__name__)
            )
        try:
            x = float(reading)
        except (TypeError, ValueError, OverflowError):
            raise BadReading("reading %r is not a finite number" % (reading,))
    if x - x != 0.0:  # NaN or +-inf
        raise BadReading("reading %r is not finite: expected a finite float" % (reading,))
    return x


def shaped_reward(phase, improved, memory, passive_penalty):
    """The thesis's shaped reward ``R`` of a decision after the first (step 3 of a decision).

    ``phase`` the phase ``f`` that produced the reading, ``improved`` its ``r``
    (1 when the reading beat the previous one), ``memory`` the reward memory
    ``m``: passive (``f = 0``): ``0.0`` if improved else ``passive_penalty``;
    active (``f = 1``): ``m / 2``. The caller keeps ``m = R``. The learner and
    the environments (``sim.envs``) both use it.
    """
    if phase == 0:
        return 0.0 if improved == 1 else passive_penalty
    return memory / 2


def next_phase(phase, action, u_switch, p_active_to_passive, p_passive_to_active):
    """The phase for the next interval (step 7 of a decision): ``action`` 1 flips
    ``phase``; ``action`` 0 lets the two-state Markov switch flip it when
    ``u_switch < p`` (``p = p_active_to_passive`` when active, else
    ``p_passive_to_active``). The learner and the environments' ``thesis`` action
    mode (``sim.envs``) both use it.
    """
    if action == 1:
        return 1 - phase
    if u_switch < (p_active_to_passive if phase == 1 else p_passive_to_active):
        return 1 - phase
    return phase


def _is_uniform(u):
    return isinstance(u, float) and 0.0 <= u < 1.0


class FirstDrawCheck:
    """A learner's random source until its first draw: checks the value, then steps aside.

    ``FirstDrawCheck(owner, source, valid=None, expected="a float in [0, 1)")``:
    the first draw must pass ``valid`` (default: a float in [0, 1)), else
    ``BadParameter`` naming the source; after the first good one ``owner``
    calls the source itself, so later decisions pay nothing for the check.
    """

    __slots__ = ("_owner", "_source", "_valid", "_expected")

    def __init__(self, owner, source, valid=None, expected="a float in [0, 1)"):
        self._owner = owner
        self._source = source
        self._valid = _is_uniform if valid is None else valid
        self._expected = expected

    def __call__(self):
        u = self._source()
        if not self._valid(u):
            raise BadParameter("rng %r returned %r: expected %s"
                               % (self._source, u, self._expected))
        self._owner._random = self._source
        return u


class Readouts:
    """The read-only views a learner shares with the loop and the logs (``Learner``,
    ``IntLearner``): the slots ``_params``, ``_phase``, ``_state``, ``_action``,
    ``_steps`` and ``_previous``."""

    __slots__ = ()

    @property
    def params(self):
        """The :class:`Params` this learner runs with."""
        return self._params

    @property
    def phase(self):
        """Phase for the coming interval: 0 passive (reorient), 1 active (run)."""
        return self._phase

    @property
    def state(self):
        """State ``s = 2*f + r`` of the reading just consumed (0..3)."""
        return self._state

    @property
    def action(self):
        """Action chosen at the last decision: 0 Markov switch, 1 forced switch."""
        return self._action

    @property
    def steps(self):
        """Number of decisions taken."""
        return self._steps

    @property
    def previous_reading(self):
        """The last reading compared (the window mean if ``filter_window > 1``; as
        given for ``IntLearner``), or ``None`` before the first step."""
        return self._previous

    def _take(self, params, rng, default_source, valid, expected):
        """Check and keep the constructor's ``params`` (defaults if ``None``) and
        ``rng`` (``default_source()`` if ``None``, behind a :class:`FirstDrawCheck`)."""
        if params is None:
            params = Params()
        elif not isinstance(params, Params):
            raise BadParameter("params=%r is invalid: expected a minitaxis.Params" % (params,))
        rng = default_source() if rng is None else check_stream(rng)
        self._params = params
        if valid is None:
            self._random = FirstDrawCheck(self, rng)
        else:
            self._random = FirstDrawCheck(self, rng, valid, expected)
        return params

    def __repr__(self):
        return "%s(steps=%d, phase=%d, state=%d)" % (type(self).__name__, self._steps,
                                                      self._phase, self._state)


class Learner(Readouts):
    """The thesis's four-state, two-action epsilon-greedy Q-learner.

    ``Learner(params=None, rng=None)``: ``params`` a :class:`Params` (defaults
    if ``None``); ``rng`` a zero-argument callable returning floats in [0, 1)
    (default ``random.Random(0).random``; on MicroPython, which has no
    ``random.Random``, ``minitaxis.prng.XorShift32(0).random``). Call
    :meth:`step` with each reading; it returns the phase (0 passive, 1 active)
    for the next interval.
    """

    __slots__ = (
        "_params", "_random", "_q", "_learning_rate", "_discount", "_epsilon",
        "_p_active_to_passive", "_p_passive_to_active", "_penalty",
        "_phase", "_state", "_action", "_reward", "_memory", "_previous", "_steps",
        "_variants",  # a minitaxis.variants.Variants, or None: the thesis rule alone
    )

    def __init__(self, params=None, rng=None):
        params = self._take(params, rng, _default_rng, None, None)
        self._learning_rate = params.learning_rate
        self._discount = params.discount
        self._epsilon = params.epsilon
        self._p_active_to_passive = params.p_active_to_passive
        self._p_passive_to_active = params.p_passive_to_active
        self._penalty = params.passive_penalty
        self._q = [0.0] * 8
        self._variants = variants_module.build(params)
        self.reset()

    def reset(self):
        """Back to the start: Q all zero, memory zero, the initial phase."""
        q = self._q
        for i in range(8):
            q[i] = 0.0
        self._phase = self._params.initial_phase
        self._state = 0
        self._action = 0
        self._reward = 0.0
        self._memory = 0.0
        self._previous = None
        self._steps = 0
        if self._variants is not None:
            self._variants.reset()

    def step(self, reading):
        """Consume one reading; return the phase for the next interval."""
        x = reading  # 1. validate before touching anything (inline: a finite float)
        if type(x) is not float or x - x != 0.0:
            x = as_reading(x)
        rng = self._random  # 5. exactly three draws, in order (taken first: see the docstring)
        u_explore = rng()
        u_action = rng()
        u_switch = rng()
        variants = self._variants
        if variants is not None and variants.window != 1:
            x = variants.compared(x)  # variant filter_window: the window mean
        f = self._phase
        q = self._q
        prev = self._previous
        if prev is None:  # first step: r = 0, R = 0, m untouched, no update
            r = 0
            reward = 0.0
        else:
            r = 1 if x > prev else 0  # 2.
            if f == 1 and r == 0 and variants is not None and variants.active_penalty:
                reward = self._penalty  # variant active-penalty: active, no gain
            else:  # 3. passive: 0 or the penalty; active: the memory halves
                reward = shaped_reward(f, r, self._memory, self._penalty)
            self._memory = reward
        s2 = f + f + r  # 4.
        j = s2 + s2  # Q[s'] is q[j], q[j + 1]
        if prev is not None:
            i = self._state * 2 + self._action
            a0 = q[j]
            a1 = q[j + 1]
            best = a1 if a1 > a0 else a0  # max(a0, a1), as Python's max
            q[i] += self._learning_rate * (reward + self._discount * best - q[i])
        eps = self._epsilon if variants is None else variants.epsilon(x)
        if u_explore < eps:  # 6.
            a = 1 if u_action < 0.5 else 0
        else:
            a = 1 if q[j + 1] > q[j] else 0  # argmax, tie to 0
        f = next_phase(f, a, u_switch, self._p_active_to_passive,  # 7.
                       self._p_passive_to_active)
        self._previous = x  # 8.
        self._state = s2
        self._action = a
        self._reward = reward
        self._phase = f
        self._steps += 1
        return f

    @property
    def variants(self):
        """The :class:`minitaxis.variants.Variants` in use, or ``None`` (the thesis rule)."""
        return self._variants

    @property
    def reward(self):
        """Reward ``R`` given at the last decision."""
        return self._reward

    @property
    def memory(self):
        """Reward memory ``m``."""
        return self._memory

    @property
    def epsilon_used(self):
        """The epsilon of the last decision (the schedule's value; ``epsilon`` if static)."""
        v = self._variants
        return self._epsilon if v is None else v.epsilon_used

    @property
    def q(self):
        """A copy of the Q-table: 4 rows (states) of 2 floats (actions)."""
        q = self._q
        return [[q[0], q[1]], [q[2], q[3]], [q[4], q[5]], [q[6], q[7]]]

    # -- sharing in a team (minitaxis.sharing); off and free for a robot alone --------------
    @property
    def team_best(self):
        """The team's best reading the epsilon rule compares with (``best-reading``
        sharing, :mod:`minitaxis.variants`), or None (alone: the default)."""
        v = self._variants
        return None if v is None else v.team_best

    @team_best.setter
    def team_best(self, value):
        if value is None:
            if self._variants is not None:
                self._variants.team_best = None
            return
        x = as_reading(value)
        if self._variants is None:  # the variants' epsilon hook carries the team's rule
            self._variants = variants_module.Variants(self._params)
        self._variants.team_best = x

    def q_values(self):
        """The Q-table as 8 floats, ``Q[s][a]`` at index ``2 s + a`` (a copy)."""
        return list(self._q)

    def load_q(self, values):
        """Replace the Q-table by ``values`` (8 finite numbers within +-``Q_BOUND``, index
        ``2 s + a``): a merge of the team's tables. Checked before anything changes; a bad
        one is a ``BadParameter`` naming it."""
        if not isinstance(values, (list, tuple)) or len(values) != 8:
            raise BadParameter("Q-table %r is invalid: expected 8 numbers (Q[s][a] at index "
                               "2 s + a)" % (values,))
        rows = [[values[0], values[1]], [values[2], values[3]], [values[4], values[5]],
                [values[6], values[7]]]
        flat = _CHECK.q_table(rows, -Q_BOUND, Q_BOUND, "numbers")
        q = self._q
        for i in range(8):
            q[i] = flat[i]

    def to_dict(self):
        """The learner's full state as a JSON-compatible dict (not the rng)."""
        v = self._variants
        return {
            "format": _FORMAT,
            "params": self._params.to_dict(),
            "q": self.q,
            "phase": self._phase,
            "state": self._state,
            "action": self._action,
            "reward": self._reward,
            "memory": self._memory,
            "previous_reading": self._previous,
            "steps": self._steps,
            "filter_readings": [] if v is None else v.filter_readings(),
            "epsilon_next": self._epsilon if v is None else v.epsilon_next,
            "epsilon_used": self.epsilon_used,
            "best_reading": None if v is None else v.best,
        }

    @classmethod
    def from_dict(cls, d, rng=None):
        """A learner restored from :meth:`to_dict`; it continues exactly as the
        original would, given the same continuation of the random stream.

        Every field is checked (type, range, finiteness, consistency with the
        parameters and the other fields); a bad one raises ``BadParameter``
        naming it, in one line.
        """
        params = _checked_params(d)
        learner = cls(params, rng)
        state = _checked_core_state(d, params)
        q, learner._phase, learner._state, learner._action, learner._reward, \
            learner._memory, learner._previous, learner._steps = state
        for i in range(8):
            learner._q[i] = q[i]
        v = learner._variants
        restored = _checked_variant_state(d, params, learner._steps, learner._previous)
        if v is not None:
            v.restore(*restored)
        return learner


# -- from_dict: every field checked (the shared table-driven checker, floats) ---------------

_CHECK = StateCheck("learner state", FLOAT, "Learner.to_dict()")


def _checked_params(d):
    """The format and the :class:`Params` of a state dict, checked."""
    _CHECK.fields(d, _STATE_KEYS, _STATE_KEYS[:10])
    _CHECK.version("learner format", d["format"], _FORMAT)
    p = d["params"]
    if not isinstance(p, dict):
        raise _CHECK.bad("params", p, "a dict of learner parameters")
    return Params.from_dict(p)


def _checked_core_state(d, params):
    """The thesis rule's state from ``d``: Q, phase, state, action, reward, memory,
    previous reading and steps, each checked."""
    pen = params.passive_penalty
    flat = _CHECK.q_table(d["q"], -Q_BOUND, Q_BOUND, "numbers")
    rows = core_rows(pen, 0.0, "a finite number in [passive_penalty, 0] = [%r, 0]" % (pen,))
    phase, state, action, reward, memory, steps, prev = _CHECK.table(d, rows)
    _CHECK.first_step(prev, steps)
    return flat, phase, state, action, reward, memory, prev, steps


def _checked_variant_state(d, p, steps, prev):
    """The variants' state from ``d`` (missing keys allowed where unused), checked:
    ``(window, epsilon_next, epsilon_used, best)``."""
    w = p.filter_window
    window = d.get("filter_readings", [])
    if not isinstance(window, list):
        raise _CHECK.bad("filter_readings", window, "a list")
    want = 0 if w == 1 else min(steps, w)
    if len(window) != want:
        raise BadParameter("learner state: filter_readings holds %d readings: expected %d "
                           "(filter_window=%d, steps=%d)" % (len(window), want, w, steps))
    window = [_CHECK.number("filter_readings[%d]" % i, window[i], expected="a finite number "
                            "(non-finite readings are never held)") for i in range(len(window))]
    schedule = p.epsilon_schedule
    eps_next = d.get("epsilon_next")
    if eps_next is None:
        if schedule == variants_module.DECAY and steps > 0:
            raise BadParameter("learner state is incomplete: epsilon_next is missing")
        eps_next = p.epsilon
    # Range only: a state saved with other parameters (minitaxis run --resume
    # --override-params) carries the old schedule's values, and continues from them.
    eps_next = _CHECK.number("epsilon_next", eps_next, 0.0, 1.0, "0 <= x <= 1")
    eps_used = _CHECK.number("epsilon_used", d.get("epsilon_used", p.epsilon), 0.0, 1.0,
                             "0 <= x <= 1")
    best = d.get("best_reading")
    if best is not None:
        best = _CHECK.number("best_reading", best)
    if schedule == variants_module.STAY_EXPLORE and steps > 0:
        if best is None:
            raise BadParameter("learner state is incomplete: best_reading is missing")
        if p.filter_window == 1 and best < prev:
            raise _CHECK.bad("best_reading", best,
                             "a finite number >= previous_reading (%r)" % (prev,))
    return window, eps_next, eps_used, best
