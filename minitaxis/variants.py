"""Reward-design variants of the learner (RQ2): the exact rules.

The thesis's rule (``docs/method.md``, "The learner's rule, exactly", steps 1-8 of a
decision) is the default. Each variant changes one step of that decision and
is selected by :class:`minitaxis.Params` fields that are off by default; they
combine freely. ``x`` is the reading after validation (step 1), ``f`` the
phase that produced it, ``m`` the reward memory.

Reward rule, ``reward_rule`` (changes step 3, reward)
-----------------------------------------------------

``"thesis"`` (default): passive ``R = 0.0 if r == 1 else passive_penalty``;
active ``R = m / 2``; then ``m = R``.

``"active-penalty"``: the active phase also penalises not improving::

    passive (f = 0): R = 0.0 if r == 1 else passive_penalty;  m = R
    active  (f = 1): R = m / 2 if r == 1 else passive_penalty; m = R

The first step is unchanged (``R = 0.0``, ``m`` untouched). Every reward
stays in ``[passive_penalty, 0]``, so the thesis rule's Q bounds
(``[passive_penalty / (1 - discount), 0]``) still hold. A run that keeps
improving still halves the memory towards 0; a run that stops improving is
penalised at once instead of inheriting a fading memory.

Sliding-window mean, ``filter_window = w`` (changes step 2, compare)
--------------------------------------------------------------------

The learner keeps the last ``w`` valid readings in a preallocated ring.
At each decision the new reading enters the ring (dropping the oldest once
``w`` are held) and the compared value is their mean::

    y = (x_{k-n+1} + ... + x_k) / n,  n = min(k + 1, w)

summed left to right from the oldest (``0.0 + x_{k-n+1} + ...``, one IEEE
addition at a time, then one division), so every engine gets the same bits.
Should that sum overflow (readings near the float limit, ~1.8e308), ``y`` is
instead the left-to-right sum of ``x_i / n``, clamped to +-1.7976931348623157e308:
the mean of finite readings is always finite.
``r = 1 if y > y_prev else 0`` with ``y_prev`` the previous decision's mean
(first step: ``r = 0``); ``y`` is what ``previous_reading`` holds and what
the stay-explore schedule sees. ``w = 1`` (default) skips the filter: ``y``
is ``x`` itself. A rejected reading never enters the ring. The filter trades
noise for latency: a turn shows in ``r`` only after about ``w/2`` decisions.

Epsilon schedule, ``epsilon_schedule`` (changes step 6, act)
------------------------------------------------------------

The draws are unchanged (three per decision, step 5); only the threshold
``e`` in ``u_explore < e`` changes.

``"static"`` (default): ``e = epsilon``.

``"decay"``: ``e_0 = epsilon`` at the first decision and after each decision
``e_{k+1} = max(floor, e_k * epsilon_decay)`` (one IEEE multiplication), with
``floor = min(epsilon_min, epsilon)`` so the schedule never rises. Decisions
on which a reading was rejected do not count.

``"stay-explore"``: ``best = max(best, y)`` (``best = y`` at the first
decision), then::

    e = epsilon          if y >= best - (1 - stay_fraction) * |best|   ("stay")
    e = epsilon_explore  otherwise                                      ("explore")

with ``(1 - stay_fraction)`` computed first. Near the best reading seen so
far (for non-negative readings: at least ``stay_fraction`` of it) the robot
explores little; well below it, it explores more. The threshold is relative
to the robot's own readings, so it needs no knowledge of the field's units.

The team's best (sharing ``best-reading``)
------------------------------------------

When the robot is one of a team that shares its best readings
(:mod:`minitaxis.sharing`), ``team_best`` holds the team's best reading before
each decision, and after the schedule's ``e``::

    e = epsilon_explore  if y < team_best - (1 - stay_fraction) * |team_best|

(else the schedule's ``e``): the stay-explore rule with the team's best in
place of the robot's own. ``team_best = None`` (the default, and every robot
alone) changes nothing.

Where the code is
-----------------

:class:`Variants` below is that code: one object, built once from
:class:`~minitaxis.Params` by :func:`build`, holding the variants' settings
and state. :func:`build` returns ``None`` at the defaults, so the thesis
rule in :class:`minitaxis.Learner` runs alone, with no variant test beyond
``variants is None``. The learner calls three hooks, one per changed step:
:meth:`Variants.compared` (step 2), :attr:`Variants.active_penalty` (step 3)
and :meth:`Variants.epsilon` (step 6).

State and reproducibility
-------------------------

The ring, the decayed ``e_k`` and ``best`` are part of the learner's state:
``to_dict()`` writes them (``filter_readings`` oldest first, ``epsilon_next``,
``best_reading``, and ``epsilon_used`` for logging) and ``from_dict()``
restores them, so a run restored mid-way continues bit for bit. No variant
allocates per decision or draws extra random numbers.

Named variants
--------------

The settings ``minitaxis compare`` runs as ``learner:<name>`` are entries of
the registry, :mod:`minitaxis.controllers` (their overrides, search spaces and
descriptions); ``learner`` alone is the thesis rule.
"""

_MAX_FLOAT = 1.7976931348623157e308  # largest finite double: the window mean never overflows

# The epsilon schedules, by name (Params.epsilon_schedule).
STATIC = "static"
DECAY = "decay"
STAY_EXPLORE = "stay-explore"


def is_thesis_rule(params):
    """True when ``params`` select no variant: the learner is exactly the thesis rule."""
    return (params.reward_rule == "thesis" and params.filter_window == 1
            and params.epsilon_schedule == STATIC)


def build(params):
    """The :class:`Variants` of ``params``, or ``None`` at the defaults (the thesis rule)."""
    if is_thesis_rule(params):
        return None
    return Variants(params)


class Ring:
    """The filter's ring of the last ``window`` readings (``_ring``, ``_held``,
    ``_next_slot``), shared by :class:`Variants` and the integer learner's variants."""

    __slots__ = ()

    def filter_readings(self):
        """The readings in the ring, oldest first (empty if ``w == 1``)."""
        w = self.window
        if w == 1:
            return []
        n = self._held
        i = (self._next_slot - n) % w
        return [self._ring[(i + j) % w] for j in range(n)]

    def restore_ring(self, window):
        """The ring holding ``window`` (oldest first, already validated)."""
        for j in range(len(window)):
            self._ring[j] = window[j]
        self._held = len(window)
        self._next_slot = len(window) % self.window


def near_best(y, best, margin):
    """The stay-explore test: ``y >= best - margin * |best|`` (``margin = 1 -
    stay_fraction``): the reading is near the best one (its own, or the team's in the
    several-robot environment, ``sim.envs.swarm``)."""
    return y >= best - margin * abs(best)


class Variants(Ring):
    """The reward-design variants selected by one :class:`~minitaxis.Params`, with their state.

    Hooks for :meth:`minitaxis.Learner.step`, one per changed step (see the
    module docstring): ``compared(x)`` is the value ``r`` compares (the
    window mean, or ``x``); ``active_penalty`` is true when an active step
    that did not improve earns ``passive_penalty``; ``epsilon(y)`` is the
    threshold of this decision. No hook allocates or draws.
    """

    __slots__ = (
        "active_penalty", "window", "_ring", "_held", "_next_slot",
        "schedule", "_epsilon", "_epsilon_floor", "_decay", "epsilon_next",
        "_epsilon_explore", "_stay_margin", "best", "epsilon_used", "team_best",
    )

    def __init__(self, params):
        self.active_penalty = params.reward_rule == "active-penalty"
        self.window = params.filter_window
        self._ring = [0.0] * self.window
        self.schedule = params.epsilon_schedule
        self._epsilon = params.epsilon
        self._decay = params.epsilon_decay
        self._epsilon_floor = params.epsilon_min if params.epsilon_min < params.epsilon \
            else params.epsilon
        self._epsilon_explore = params.epsilon_explore
        self._stay_margin = 1.0 - params.stay_fraction
        self.reset()

    def reset(self):
        """Back to the start: an empty ring, ``e_0 = epsilon``, no best reading."""
        ring = self._ring
        for i in range(self.window):
            ring[i] = 0.0
        self._held = 0  # readings in the ring
        self._next_slot = 0  # where the next reading goes
        self.epsilon_next = self._epsilon  # decay: e_k of the coming decision
        self.best = None  # stay-explore: the best compared value so far
        self.epsilon_used = self._epsilon
        self.team_best = None  # sharing best-reading: the team's best reading, or None

    def compared(self, x):
        """Step 2 (compare): ``x`` enters the ring; the mean of the last ``w`` readings (``x``
        if w = 1)."""
        w = self.window
        if w == 1:
            return x
        ring = self._ring
        slot = self._next_slot
        ring[slot] = x
        slot += 1
        if slot == w:
            slot = 0
        n = self._held
        if n < w:
            n += 1
        oldest = slot - n
        if oldest < 0:
            oldest += w
        self._next_slot = slot
        self._held = n
        total = 0.0
        i = oldest
        j = 0
        while j < n:  # oldest first, one addition at a time
            total += ring[i]
            i += 1
            if i == w:
                i = 0
            j += 1
        if total - total == 0.0:
            return total / n
        return self._mean_of_parts(oldest, n)

    def _mean_of_parts(self, oldest, n):
        """The sum overflowed: add ``x_i / n`` instead, then clamp to the float range."""
        w = self.window
        ring = self._ring
        total = 0.0
        i = oldest
        j = 0
        while j < n:
            total += ring[i] / n
            i += 1
            if i == w:
                i = 0
            j += 1
        if total > _MAX_FLOAT:
            return _MAX_FLOAT
        if total < -_MAX_FLOAT:
            return -_MAX_FLOAT
        return total

    def epsilon(self, y):
        """Step 6 (act): the epsilon of this decision, given the compared value ``y``."""
        schedule = self.schedule
        if schedule == STATIC:
            eps = self._epsilon
        elif schedule == DECAY:  # e_k, then e_{k+1} = max(floor, e_k * decay)
            eps = self.epsilon_next
            nxt = eps * self._decay
            self.epsilon_next = nxt if nxt > self._epsilon_floor else self._epsilon_floor
        else:  # stay-explore: stay near the best reading so far, explore below it
            best = self.best
            if best is None or y > best:
                best = y
                self.best = y
            eps = self._epsilon if near_best(y, best, self._stay_margin) \
                else self._epsilon_explore
        team = self.team_best
        if team is not None and not near_best(y, team, self._stay_margin):
            eps = self._epsilon_explore  # best-reading sharing: below the team's best
        self.epsilon_used = eps
        return eps

    def restore(self, window, epsilon_next, epsilon_used, best):
        """The state written by :meth:`filter_readings` and the attributes, validated elsewhere."""
        self.restore_ring(window)
        self.epsilon_next = epsilon_next
        self.epsilon_used = epsilon_used
        self.best = best
