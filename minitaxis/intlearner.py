"""The thesis's learner in fixed point, for microcontrollers: small-int arithmetic only.

:class:`IntLearner` makes the decisions of :class:`minitaxis.Learner` (same
states, actions, rewards, update and draws; the variants too) with every
int on the decision path below 2**30 in magnitude, so that on MicroPython,
where only such "small ints" live outside the heap on 32-bit ports, a
decision allocates nothing, and every port (single or double precision,
32 or 64 bits) gives the same bits.

Arithmetic, exactly
-------------------

*Wide values.* Q values, rewards, the memory and the penalty are integers
``V`` in units of ``2**-scale`` (the real value is ``V / 2**scale``), with
``|V| <= 2**54``, each held as two small ints ``hi = V >> 26`` (floor, signed)
and ``lo = V & (2**26 - 1)``. Sums and differences carry between the two
exactly; comparisons are lexicographic on ``(hi, lo)``.

*Fractions.* ``learning_rate`` is ``L = round(learning_rate * 2**52)`` and
``discount`` ``G = floor(discount * 2**52)`` (rounded down, so the integer
rule contracts at least as fast as the real one), each held as two 26-bit
limbs ``(F >> 26, F & (2**26 - 1))``: a double in [0.5, 1] has 53 bits, so
the fraction is the double itself to within 2**-53 (at 2**-26 the rounding
of ``L`` alone moved Q by 1e-8 relative within a few decisions, far more
than the double's own error). The product of a wide value and a fraction,
``V * F / 2**52``, is computed exactly (:func:`mul_frac`: two products
``V * F1`` and ``V * F2`` from 13-bit limbs, every partial product and
column sum below 2**30, their remainders carried) and rounded to an
integer: down (``floor``) for ``G * best``, for a
step down and for a step up to a target of exactly 0; up (``ceil``) for a
step up to any other target. So a value that is negative in exact
arithmetic stays negative, as a double keeps a tiny negative Q value (down
to 1e-308) where rounding to nearest would give 0 and turn a strict
comparison into a tie; and a Q value moving towards a non-zero target
reaches it exactly, as a double does, instead of stalling one unit short
(a rounded step is never past the target).

*Scale.* The largest ``S <= 100`` with ``|P| + 1 <= 2 * (2**52 - G)``,
``P = round(passive_penalty * 2**S)``: then every Q value, target and memory
stays in ``[-2**53, 0]`` (the thesis rule's bound ``P / (1 - G)``, plus one
unit of rounding per product) and every difference ``target - Q`` within
``2**54``: every ``hi`` is within ``2**28`` and every sum of two, carry
included, below ``2**29``. Defaults: ``scale = 51`` (a unit is ``4.4e-16``;
a double near 1 has ``2.2e-16``). The scale is three bits finer than a bound
of ``2**50`` would give (``tools/agreement.py`` measures what that gains).

One decision, with ``x`` the reading and ``(s, a)`` the previous state and
action, in the steps of :class:`minitaxis.Learner` (the numbering of ``docs/method.md``):

1. **validate** ``x`` as :class:`Learner` does (NaN, infinities, ``None``,
   bools, strings raise ``BadReading`` and change nothing). An int stays an
   int and a float stays the same float object: the thesis rule only
   compares readings (two variants below compute with them).
2. **compare**: ``r = 1 if x > previous else 0`` (first step ``r = 0``).
3. **reward**: passive ``R = 0 if r else P``; active ``R = m >> 1``
   (``floor(m / 2)``: a memory that was negative stays at least one unit
   negative); then ``m = R``. First step: ``R = 0``, ``m`` untouched.
4. **update**: ``T = R + floor(G * max(Q[s'][0], Q[s'][1]) / 2**52)``, then
   ``Q[s][a] += round(L * (T - Q[s][a]) / 2**52)``, rounded as above.
5. **draw** three ints ``n_explore, n_action, n_switch`` in ``[0, 2**24)``
   from the integer random source (taken first, right after step 1).
6. **act**: explore if ``n_explore < ceil(epsilon * 2**24)``: then
   ``a' = 1 if n_action < 2**23 else 0``; else the argmax, a tie to 0.
7. **switch**: ``a' == 1`` flips the phase; else it flips if
   ``n_switch < ceil(p * 2**24)``, ``p`` the switch probability of the phase.
8. **remember** ``x``, ``s = s'``, ``a = a'``; return the new phase.

With a float learner fed the uniforms ``u = n / 2**24`` of the same ints,
steps 2, 5, 6 and 7 take exactly the same branches (``u < p`` holds exactly
when ``n < ceil(p * 2**24)``); only the rounding of steps 3 and 4 differs,
by a few units of ``2**-scale``, which changes a decision only where the
float Q values of a state are that close (``tools/agreement.py``).

Variants (:mod:`minitaxis.variants`), with the same meaning:

* ``reward_rule="active-penalty"``: an active step with ``r = 0`` earns ``P``.
* ``filter_window = w``: readings must be ints with ``|x| < 2**24``; ``r``
  compares the mean of the last ``n = min(k + 1, w)`` readings, ``sum / n``,
  with the previous mean exactly (quotient, then remainders cross-multiplied;
  the sum stays below 2**30).
* ``epsilon_schedule="decay"``: ``e`` is a wide value at scale 2**50 (``e =
  hi * 2**26 + lo``, ``hi <= 2**24``), ``e_0 = ceil(epsilon * 2**50)``,
  ``e_{k+1} = max(e_min, floor(e_k * D / 2**52))`` (exact, :func:`mul_frac`)
  with ``D = round(epsilon_decay * 2**52)`` (the double to within 2**-53)
  and ``e_min = ceil(min(epsilon_min,
  epsilon) * 2**50)``; explore when ``n_explore * 2**26 < e_k``, i.e.
  ``n_explore < hi`` or ``n_explore == hi and lo > 0``, which is the float test
  ``u < e`` for ``u = n / 2**24``. The two rules' ``e_k`` then differ by at
  most about ``k`` units of 2**-50 after ``k`` decisions (1e-11 after
  10,000), where a ``D`` rounded to 2**-28 compounds its own error to about
  1e-7 within a few hundred.
* ``epsilon_schedule="stay-explore"``: readings must be ints with
  ``|x| < 2**24``. The compared value ``y`` is ``x`` itself for
  ``filter_window = 1`` and, for ``w > 1``, the window's mean in fixed
  point, ``y = floor(16 * sum / n)`` (units of 2**-4 of a reading), computed
  exactly as ``16 * q + floor(16 * rem / n)`` from ``sum = q * n + rem``,
  ``0 <= rem < n`` (``|y| < 2**28``). ``best = max(best, y)`` (``best = y``
  at the first decision; for ``w > 1`` ``best`` is in the same units, which
  ``to_dict`` writes as ``best_reading``, so ``best = floor(16 * b)`` for the
  float rule's best mean ``b``); the threshold is ``ceil(epsilon * 2**24)``
  when ``y >= best - floor(M * |best| / 2**28)``, ``M = round((1 -
  stay_fraction) * 2**28)`` (exact from 14-bit limbs), else
  ``ceil(epsilon_explore * 2**24)``. Against the float rule's
  ``y >= best - (1 - stay_fraction) * |best|`` the test differs only where
  the float threshold lies within about one unit (2**-4 of a reading for
  ``w > 1``, one count for ``w = 1``) of the compared value.

What overflows where: nothing on the decision path, given the parameters'
ranges (checked by :class:`Params`) and the reading limits above; an int
reading of any size is fine for the thesis rule (it is only compared). The
parameters are converted once, in floating point: on a port with
single-precision floats the float parameters are themselves float32, so
the integer constants can differ from CPython's; :meth:`IntLearner.from_dict`
of a state made on CPython gives the very same constants everywhere.
"""

from minitaxis.errors import BadParameter, BadReading
from minitaxis.learner import Readouts, as_reading
from minitaxis.params import Params
from minitaxis.setting import as_integer, is_bool
from minitaxis.statecheck import INT, StateCheck, core_rows
from minitaxis.variants import Ring, is_thesis_rule

WIDE_BITS = 26  # a wide value is hi * 2**26 + lo
LOW_MASK = (1 << WIDE_BITS) - 1
FRACTION_BITS = 52  # learning_rate, discount and epsilon_decay, as two 26-bit limbs
ONE = 1 << 26  # a limb's fraction
SCHEDULE_BITS = 28  # 1 - stay_fraction
DECAY_BITS = 50  # the decayed epsilon, a wide value
SCHEDULE_ONE = 1 << SCHEDULE_BITS
DRAW_BITS = 24
DRAWS = 1 << DRAW_BITS  # the random source returns ints in [0, DRAWS)
HALF_DRAW = DRAWS >> 1  # u_action < 0.5
Q_LIMIT_BITS = 53  # |Q|, |R|, |m| <= 2**53
FRACTION_ONE = 1 << FRACTION_BITS  # a big int on MicroPython: constructor and checks only
MAX_SCALE = 100
READING_LIMIT = 1 << 24  # variant readings: ints with |x| < READING_LIMIT
MEAN_BITS = 4  # stay-explore with filter_window > 1: the mean in units of 2**-4
_M13 = 0x1FFF
_M14 = 0x3FFF
_ROUND28 = 1 << 27
_FORMAT = 1
_KIND = "int"


def mul_wide(out, k, hi, lo, f):
    """``V * f = (out[k] * 2**26 + out[k+1]) * 2**26 + out[k+2]``, exactly: the
    floor of ``V * f / 2**26`` as ``(hi, lo)`` and the remainder in
    ``[0, 2**26)``, for ``V = hi * 2**26 + lo``, ``|V| < 2**55``,
    ``0 <= f <= 2**26`` (every intermediate below 2**30).

    ``V = v3*2**39 + v2*2**26 + v1*2**13 + v0`` (``v3`` signed, the others in
    [0, 2**13)) and ``f = f2*2**26 + f1*2**13 + f0``; the columns of the
    product are summed; the two lowest are the remainder.
    """
    v0 = lo & _M13
    v1 = lo >> 13
    v2 = hi & _M13
    v3 = hi >> 13
    f0 = f & _M13
    f1 = (f >> 13) & _M13
    if f >> 26:  # f == 2**26: the value itself
        out[k] = hi
        out[k + 1] = lo
        out[k + 2] = 0
        return
    c0 = v0 * f0
    carry = (c0 >> 13) + v1 * f0 + v0 * f1
    x = (carry >> 13) + v2 * f0 + v1 * f1  # column 2: the result's lowest 13 bits and up
    r0 = x & _M13
    y = (x >> 13) + v3 * f0 + v2 * f1
    r1 = y & _M13
    z = (y >> 13) + v3 * f1
    out[k] = z
    out[k + 1] = (r1 << 13) | r0
    out[k + 2] = ((carry & _M13) << 13) | (c0 & _M13)


def mul_frac(out, hi, lo, f1, f2, up):
    """``out[0], out[1] = floor(V * F / 2**52)`` (``up = 0``) or ``ceil(...)``
    (``up = 1``) as ``(hi, lo)``, exactly, for ``F = f1 * 2**26 + f2 <= 2**52``
    (``f2 < 2**26``) and ``V`` as in :func:`mul_wide`; ``out`` holds 6 ints.

    With ``V * f1 = H1 * 2**26 + R1`` and ``V * f2 = (h * 2**26 + l) * 2**26 + R2``
    (two :func:`mul_wide`), ``V * F / 2**52 = H1 + h + (R1 + l + R2 / 2**26) / 2**26``.
    """
    mul_wide(out, 0, hi, lo, f1)
    mul_wide(out, 3, hi, lo, f2)
    t = out[2] + out[4]  # R1 + l, below 2**27
    if up:
        t += LOW_MASK if out[5] == 0 else _WIDE_ONE
    t = out[1] + out[3] + (t >> WIDE_BITS)
    out[0] += t >> WIDE_BITS
    out[1] = t & LOW_MASK


def mul28_floor(a, f):
    """``floor(a * f / 2**28)`` for ``0 <= a < 2**28``, ``0 <= f <= 2**28`` (exact)."""
    a1 = a >> 14
    a0 = a & _M14
    f1 = f >> 14
    f0 = f & _M14
    return a1 * f1 + ((a1 * f0 + a0 * f1 + ((a0 * f0) >> 14)) >> 14)


def fraction(x, bits=FRACTION_BITS):
    """``x`` in [0, 1] as an int at scale ``2**bits``, rounded to nearest."""
    return int(x * (1 << bits) + 0.5)


def threshold(p, bits=DRAW_BITS):
    """``ceil(p * 2**bits)``: ``u < p`` exactly when ``n < threshold(p)`` for ``u = n / 2**bits``."""
    t = p * (1 << bits)
    n = int(t)
    return n + 1 if n < t else n


def choose_scale(penalty, discount):
    """``(scale, P)``: the largest ``S <= 100`` with ``|P| + 1 <= 2 * (2**52 - G)``."""
    room = 2.0 * (FRACTION_ONE - discount)
    s = MAX_SCALE
    while s > -1100:
        p = float(int(-penalty * (2.0 ** s) + 0.5)) if -penalty * (2.0 ** s) < 2.0 ** 60 \
            else 2.0 ** 60
        if p + 1.0 <= room:
            return s, -p
        s -= 1
    raise BadParameter("passive_penalty=%r is out of range for IntLearner" % (penalty,))


def _representable(params, learning_rate, penalty):
    """BadParameter when a parameter would lose its meaning in fixed point: a learning rate
    or an epsilon decay that rounds to 0 (no learning, epsilon gone at once), a penalty that
    rounds to 0 (an unpunished passive step). The float learner takes them; this one
    refuses them, naming the value and the smallest it holds."""
    if learning_rate == 0:
        raise BadParameter("learning_rate=%r rounds to 0 in IntLearner's fixed point (steps of "
                           "2**-52): expected learning_rate >= %.3g"
                           % (params.learning_rate, 0.5 / FRACTION_ONE))
    if params.passive_penalty != 0.0 and penalty == 0:
        raise BadParameter("passive_penalty=%r rounds to 0 in IntLearner's fixed point (units "
                           "of 2**-%d): expected 0 or |passive_penalty| >= %.3g"
                           % (params.passive_penalty, MAX_SCALE, 0.5 * 2.0 ** -MAX_SCALE))
    if params.epsilon_schedule == "decay" and fraction(params.epsilon_decay) == 0:
        raise BadParameter("epsilon_decay=%r rounds to 0 in IntLearner's fixed point (steps of "
                           "2**-52): expected epsilon_decay >= %.3g"
                           % (params.epsilon_decay, 0.5 / FRACTION_ONE))


def split(v):
    """A wide value (an int, or a float holding one) as ``(hi, lo)``."""
    hi = v // 67108864  # 2**26, floor
    return int(hi), int(v - hi * 67108864)


def join(hi, lo):
    """``hi * 2**26 + lo`` (a big int on MicroPython: not for the decision path)."""
    return hi * 67108864 + lo


def limbs(f):
    """A fraction at scale 2**52 as ``(f >> 26, f & (2**26 - 1))``, two small ints."""
    return f >> WIDE_BITS, f & LOW_MASK


def _default_source():
    from minitaxis.prng import XorShift32

    return XorShift32(0).next24


def _is_draw(n):
    return isinstance(n, int) and not is_bool(n) and 0 <= n < DRAWS


class IntVariants(Ring):
    """The variants of one :class:`Params` in integer arithmetic (module docstring)."""

    __slots__ = ("active_penalty", "window", "ints_only", "schedule", "_ring", "_held",
                 "_next_slot", "_sum", "_epsilon", "_explore", "_margin", "best", "_stay_from",
                 "_used", "_mean_bits", "_w",
                 # decay: e_k and the e of the last decision as (hi, lo); D1, D2; e_min, e_0
                 "_eh", "_el", "_uh", "_ul", "_d1", "_d2", "_e_min", "_e0")

    def __init__(self, params):
        self.active_penalty = params.reward_rule == "active-penalty"
        self.window = params.filter_window
        self.schedule = params.epsilon_schedule
        self.ints_only = self.window > 1 or self.schedule == "stay-explore"
        self._mean_bits = MEAN_BITS if self.window > 1 else 0  # stay-explore's y: x * 2**bits
        self._ring = [0] * self.window
        self._epsilon = threshold(params.epsilon)
        self._explore = threshold(params.epsilon_explore)
        eps_min = params.epsilon_min if params.epsilon_min < params.epsilon else params.epsilon
        self._e_min = split(threshold(eps_min, DECAY_BITS))
        self._d1, self._d2 = limbs(fraction(params.epsilon_decay))
        self._w = [0, 0, 0, 0, 0, 0]
        self._margin = fraction(1.0 - params.stay_fraction, SCHEDULE_BITS)
        self._e0 = split(threshold(params.epsilon, DECAY_BITS))
        self.reset()

    def reset(self):
        """Back to the start: an empty ring, ``e_0``, no best reading."""
        for i in range(self.window):
            self._ring[i] = 0
        self._held = 0
        self._next_slot = 0
        self._sum = 0
        self._eh, self._el = self._uh, self._ul = self._e0
        self.best = None
        self._stay_from = 0
        self._used = self._epsilon

    def check(self, x):
        """BadReading unless ``x`` is an int with ``|x| < 2**24`` (the variants that compute)."""
        if type(x) is not int or x >= READING_LIMIT or x <= -READING_LIMIT:
            raise BadReading("reading %r is invalid for IntLearner with filter_window=%d and "
                             "epsilon_schedule=%r: expected an int, |x| < 2**24"
                             % (x, self.window, self.schedule))

    def improved(self, x):
        """Window ``w > 1``: ``x`` enters the ring; 1 if the new mean beats the previous."""
        w = self.window
        n_prev = self._held
        s_prev = self._sum
        ring = self._ring
        slot = self._next_slot
        total = s_prev + x
        if n_prev == w:
            total -= ring[slot]
            n = w
        else:
            n = n_prev + 1
        ring[slot] = x
        slot += 1
        if slot == w:
            slot = 0
        self._next_slot = slot
        self._held = n
        self._sum = total
        if n_prev == 0:
            return 0
        q = total // n  # mean = q + rem / n, 0 <= rem < n
        q_prev = s_prev // n_prev
        if q != q_prev:
            return 1 if q > q_prev else 0
        return 1 if (total - q * n) * n_prev > (s_prev - q_prev * n_prev) * n else 0

    def explores(self, n, x):
        """Step 6's test for this decision's ``n_explore`` (and the schedule's update)."""
        schedule = self.schedule
        if schedule == "static":
            t = self._epsilon
            self._used = t
            return n < t
        if schedule == "decay":
            return self._decays(n)
        if self._mean_bits:  # y = floor(mean * 2**4), exact: |y| < 2**28
            x = self.mean16()
        best = self.best
        if best is None or x > best:
            self.best = x
            self._stay_from = x - mul28_floor(x if x >= 0 else -x, self._margin)
        t = self._epsilon if x >= self._stay_from else self._explore
        self._used = t
        return n < t

    def _decays(self, n):
        """Decay: explore when ``n * 2**26 < e_k``; then ``e_{k+1}`` (module docstring)."""
        eh = self._eh
        el = self._el
        self._uh = eh
        self._ul = el
        w = self._w
        mul_frac(w, eh, el, self._d1, self._d2, 0)
        nh = w[0]
        nl = w[1]
        low = self._e_min
        if nh < low[0] or (nh == low[0] and nl < low[1]):
            nh = low[0]
            nl = low[1]
        self._eh = nh
        self._el = nl
        return n < eh or (n == eh and el > 0)

    def used(self):
        """The threshold of the last decision: an int at scale 2**24, or 2**50 for decay."""
        return join(self._uh, self._ul) if self.schedule == "decay" else self._used

    def e_next(self):
        """Decay: ``e_k`` of the coming decision, an int at scale 2**50."""
        return join(self._eh, self._el)

    def mean16(self):
        """``floor(16 * sum / n)`` of the ring: ``16 q + floor(16 rem / n)`` for
        ``sum = q n + rem``, ``0 <= rem < n`` (every int below 2**29)."""
        n = self._held
        total = self._sum
        q = total // n
        return (q << MEAN_BITS) + (((total - q * n) << MEAN_BITS) // n)

    def restore(self, window, e_next, explore_used, best):
        self.restore_ring(window)
        self._sum = sum(window)
        if self.schedule == "decay":
            self._eh, self._el = split(e_next)
            self._uh, self._ul = split(explore_used)
        else:
            self._used = explore_used
        self.best = best
        if best is not None:
            self._stay_from = best - mul28_floor(best if best >= 0 else -best, self._margin)




def _int_reading(x):
    """A reading that is neither an int nor a float: an integer stays an integer
    (numpy ``int64``), anything else goes through :func:`as_reading`."""
    n = as_integer(x)
    return n if n is not None else as_reading(x)


_WIDE_ONE = 1 << WIDE_BITS
_INF = float("inf")


class IntLearner(Readouts):
    """The thesis's learner in fixed point (see the module docstring for the arithmetic).

    ``IntLearner(params=None, rng=None)``: ``params`` a :class:`Params`
    (converted once); ``rng`` a zero-argument callable returning ints in
    ``[0, 2**24)`` (default ``minitaxis.prng.XorShift32(0).next24``, the same
    stream on every interpreter). ``step(reading) -> phase`` as
    :meth:`Learner.step`. ``q``, ``reward`` and ``memory`` are ints in units
    of ``2**-scale`` (:meth:`real` converts).
    """

    __slots__ = (
        "_params", "_random", "scale", "_q", "_scratch", "_learning_rate", "_discount",
        "_l1", "_l2", "_g1", "_g2",  # the two fractions' limbs
        "_penalty_hi", "_penalty_lo", "_epsilon", "_p_active_to_passive",
        "_p_passive_to_active", "_phase", "_state", "_action", "_reward_hi", "_reward_lo",
        "_memory_hi", "_memory_lo", "_previous", "_steps",
        "_variants",  # an IntVariants, or None: the thesis rule alone
    )

    def __init__(self, params=None, rng=None):
        params = self._take(params, rng, _default_source, _is_draw, "an int in [0, 2**24)")
        self._learning_rate = fraction(params.learning_rate)
        self._discount = int(params.discount * FRACTION_ONE)  # rounded down: see the docstring
        self.scale, penalty = choose_scale(params.passive_penalty, self._discount)
        _representable(params, self._learning_rate, penalty)
        self._penalty_hi, self._penalty_lo = split(penalty)
        self._epsilon = threshold(params.epsilon)
        self._p_active_to_passive = threshold(params.p_active_to_passive)
        self._p_passive_to_active = threshold(params.p_passive_to_active)
        self._q = [0] * 16  # Q[s][a] is (q[4s + 2a], q[4s + 2a + 1]) = (hi, lo)
        self._scratch = [0, 0, 0, 0, 0, 0]
        self._set_limbs()
        self._variants = None if is_thesis_rule(params) else IntVariants(params)
        self.reset()

    def _set_limbs(self):
        self._l1, self._l2 = limbs(self._learning_rate)
        self._g1, self._g2 = limbs(self._discount)

    def reset(self):
        """Back to the start: Q all zero, memory zero, the initial phase."""
        q = self._q
        for i in range(16):
            q[i] = 0
        self._phase = self._params.initial_phase
        self._state = 0
        self._action = 0
        self._reward_hi = self._reward_lo = 0
        self._memory_hi = self._memory_lo = 0
        self._previous = None
        self._steps = 0
        if self._variants is not None:
            self._variants.reset()

    def step(self, reading):
        """Consume one reading; return the phase for the next interval."""
        x = reading  # 1. validate; comparisons only, so a float is never copied
        t = type(x)
        if t is float:
            if x != x or x == _INF or x == -_INF:
                as_reading(x)  # raises BadReading
        elif t is not int:
            x = _int_reading(x)
        variants = self._variants
        if variants is not None and variants.ints_only:
            variants.check(x)
        rng = self._random  # 5. exactly three draws, in order (taken first)
        n_explore = rng()
        n_action = rng()
        n_switch = rng()
        f = self._phase
        prev = self._previous
        rh = rl = 0  # the reward, (hi, lo)
        if prev is None:  # first step: r = 0, R = 0, m untouched, no update
            r = 0
            if variants is not None and variants.window > 1:
                variants.improved(x)
        else:
            if variants is not None and variants.window > 1:  # 2.
                r = variants.improved(x)
            else:
                r = 1 if x > prev else 0
            if f == 0 and r == 0:  # 3. passive, no gain
                rh = self._penalty_hi
                rl = self._penalty_lo
            elif f == 1:
                if r == 0 and variants is not None and variants.active_penalty:
                    rh = self._penalty_hi
                    rl = self._penalty_lo
                else:  # the memory halves, rounded down
                    mh = self._memory_hi
                    ml = self._memory_lo
                    rh = mh >> 1
                    rl = (ml >> 1) | ((mh & 1) << 25)
            self._memory_hi = rh
            self._memory_lo = rl
            self._update(self._state * 2 + self._action, f + f + r, rh, rl)  # 4.
        s2 = f + f + r
        if variants is None:  # 6.
            explore = n_explore < self._epsilon
        else:
            explore = variants.explores(n_explore, x)
        if explore:
            a = 1 if n_action < HALF_DRAW else 0
        else:
            q = self._q
            k = s2 * 4  # Q[s'][0] is q[k], q[k+1]; Q[s'][1] is q[k+2], q[k+3]
            a = 1 if q[k + 2] > q[k] or (q[k + 2] == q[k] and q[k + 3] > q[k + 1]) else 0
        if a == 1:  # 7.
            f = 1 - f
        elif n_switch < (self._p_active_to_passive if f == 1 else self._p_passive_to_active):
            f = 1 - f
        self._previous = x  # 8.
        self._state = s2
        self._action = a
        self._reward_hi = rh
        self._reward_lo = rl
        self._phase = f
        self._steps += 1
        return f

    def _update(self, i, s2, rh, rl):
        """Step 4: ``Q[i] += mul(R + mul(max(Q[s2]), G) - Q[i], L)``, ``i = 2s + a``."""
        q = self._q
        k = s2 * 4
        bh = q[k]
        bl = q[k + 1]
        ch = q[k + 2]
        cl = q[k + 3]
        if ch > bh or (ch == bh and cl > bl):
            bh = ch
            bl = cl
        w = self._scratch
        mul_frac(w, bh, bl, self._g1, self._g2, 0)
        th = rh + w[0]  # the target R + G * best
        tl = rl + w[1]
        if tl > LOW_MASK:
            tl -= _WIDE_ONE
            th += 1
        k = i + i
        dh = th - q[k]  # target - Q[i]
        dl = tl - q[k + 1]
        if dl < 0:
            dl += _WIDE_ONE
            dh -= 1
        mul_frac(w, dh, dl, self._l1, self._l2, 1 if dh >= 0 and (th != 0 or tl != 0) else 0)
        nh = q[k] + w[0]
        nl = q[k + 1] + w[1]
        if nl > LOW_MASK:
            nl -= _WIDE_ONE
            nh += 1
        q[k] = nh
        q[k + 1] = nl

    @property
    def reward(self):
        """Reward ``R`` of the last decision, an int in units of ``2**-scale``."""
        return join(self._reward_hi, self._reward_lo)

    @property
    def memory(self):
        """Reward memory ``m``, an int in units of ``2**-scale``."""
        return join(self._memory_hi, self._memory_lo)

    @property
    def penalty(self):
        """``passive_penalty`` as used: an int in units of ``2**-scale``."""
        return join(self._penalty_hi, self._penalty_lo)

    @property
    def epsilon_used(self):
        """The epsilon of the last decision, as a float (its integer threshold / 2**24)."""
        v = self._variants
        if v is None:
            return self._epsilon / DRAWS
        if v.schedule == "decay":
            return v.used() / (2.0 ** DECAY_BITS)
        return v.used() / DRAWS

    @property
    def q(self):
        """A copy of the Q-table: 4 rows of 2 ints, in units of ``2**-scale``."""
        q = self._q
        return [[join(q[4 * s], q[4 * s + 1]), join(q[4 * s + 2], q[4 * s + 3])]
                for s in range(4)]

    def real(self, value):
        """An int of :attr:`q`, :attr:`reward` or :attr:`memory` as the real number it stands for."""
        return value / (2.0 ** self.scale)

    def to_dict(self):
        """The learner's full state as a JSON-compatible dict (not the rng)."""
        v = self._variants
        return {
            "format": _FORMAT,
            "kind": _KIND,
            "params": self._params.to_dict(),
            "constants": self._constants(),
            "q": self.q,
            "phase": self._phase,
            "state": self._state,
            "action": self._action,
            "reward": self.reward,
            "memory": self.memory,
            "previous_reading": self._previous,
            "steps": self._steps,
            "filter_readings": [] if v is None else v.filter_readings(),
            "epsilon_next": None if v is None or v.schedule != "decay" else v.e_next(),
            "epsilon_used": self._epsilon if v is None else v.used(),
            "best_reading": None if v is None else v.best,
        }

    def _constants(self):
        return {"scale": self.scale, "penalty": self.penalty,
                "learning_rate": self._learning_rate, "discount": self._discount,
                "epsilon": self._epsilon, "p_active_to_passive": self._p_active_to_passive,
                "p_passive_to_active": self._p_passive_to_active}

    @classmethod
    def from_dict(cls, d, rng=None):
        """An IntLearner restored from :meth:`to_dict`, every field checked
        (``BadParameter`` naming it, in one line); it continues exactly as the
        original would, given the same continuation of the random stream. The
        integer constants are taken from ``d``, so a state made on CPython
        gives the very same learner on any port."""
        params, constants = _checked_header(d)
        learner = cls(params, rng)
        _apply_constants(learner, constants)
        _restore_core(learner, d)
        if learner._variants is not None:
            _restore_variants(learner, d)
        elif d.get("filter_readings", []) != [] or d.get("best_reading") is not None \
                or d.get("epsilon_next") is not None:
            raise BadParameter("int learner state: variant fields are set but params select "
                               "the thesis rule: expected [], null, null")
        elif d.get("epsilon_used", learner._epsilon) != learner._epsilon:
            raise _CHECK.bad("epsilon_used", d.get("epsilon_used"), "%d" % learner._epsilon)
        return learner



# -- from_dict: every field checked (the shared table-driven checker, ints) -----------------

_KEYS = ("format", "kind", "params", "constants", "q", "phase", "state", "action", "reward",
         "memory", "previous_reading", "steps", "filter_readings", "epsilon_next",
         "epsilon_used", "best_reading")
_CHECK = StateCheck("int learner state", INT, "IntLearner.to_dict()")


def _checked_header(d):
    _CHECK.fields(d, _KEYS, _KEYS[:12])
    _CHECK.version("int learner format", d["format"], _FORMAT)
    if d["kind"] != _KIND:
        raise _CHECK.bad("kind", d["kind"], repr(_KIND))
    if not isinstance(d["params"], dict):
        raise _CHECK.bad("params", d["params"], "a dict of learner parameters")
    if not isinstance(d["constants"], dict):
        raise _CHECK.bad("constants", d["constants"], "a dict of the integer constants")
    return Params.from_dict(d["params"]), d["constants"]


def _apply_constants(learner, given):
    """The integer constants from ``given``: each within one unit of this port's own
    conversion of the params (they may differ by that on a float32 port)."""
    own = learner._constants()
    for key in given:
        if key not in own:
            raise BadParameter("int learner state: unknown constant %r: expected %s"
                               % (key, ", ".join(sorted(own))))
    for key in own:
        if key not in given:
            raise BadParameter("int learner state is incomplete: constants.%s is missing" % key)
    scale = _CHECK.integer("constants.scale", given["scale"], own["scale"] - 1, own["scale"] + 1)
    for key, low, high in (("learning_rate", 1, FRACTION_ONE), ("discount", 0, FRACTION_ONE - 1),
                           ("epsilon", 0, DRAWS), ("p_active_to_passive", 0, DRAWS),
                           ("p_passive_to_active", 0, DRAWS)):
        mine = own[key]
        _CHECK.integer("constants." + key, given[key], max(low, mine - 1), min(high, mine + 1))
    pen = int(-learner._params.passive_penalty * (2.0 ** scale) + 0.5)
    penalty = _CHECK.integer("constants.penalty", given["penalty"], -pen - 1, min(0, -pen + 1))
    if 1 - penalty > 2 * (FRACTION_ONE - given["discount"]):
        raise _CHECK.bad("constants.penalty", penalty, "|penalty| + 1 <= 2 * (2**52 - discount)")
    learner.scale = scale
    learner._penalty_hi, learner._penalty_lo = split(penalty)
    learner._learning_rate = given["learning_rate"]
    learner._discount = given["discount"]
    learner._set_limbs()
    learner._epsilon = given["epsilon"]
    learner._p_active_to_passive = given["p_active_to_passive"]
    learner._p_passive_to_active = given["p_passive_to_active"]


def _restore_core(learner, d):
    flat = _CHECK.q_table(d["q"], -(1 << Q_LIMIT_BITS), 0, "ints")
    for i in range(8):
        learner._q[2 * i], learner._q[2 * i + 1] = split(flat[i])
    pen = learner.penalty
    phase, state, action, reward, memory, steps, prev = _CHECK.table(d, core_rows(pen, 0))
    v = learner._variants
    if prev is not None and v is not None and v.ints_only:
        v.check(prev)
    _CHECK.first_step(prev, steps)
    learner._phase, learner._state, learner._action = phase, state, action
    learner._reward_hi, learner._reward_lo = split(reward)
    learner._memory_hi, learner._memory_lo = split(memory)
    learner._previous = prev
    learner._steps = steps


def _restore_variants(learner, d):
    v = learner._variants
    steps = learner._steps
    window = d.get("filter_readings", [])
    want = 0 if v.window == 1 else min(steps, v.window)
    if not isinstance(window, list) or len(window) != want:
        raise _CHECK.bad("filter_readings", window, "a list of %d ints (filter_window=%d, "
                         "steps=%d)" % (want, v.window, steps))
    for i in range(len(window)):
        _CHECK.integer("filter_readings[%d]" % i, window[i], 1 - READING_LIMIT,
                       READING_LIMIT - 1)
    if want and window[-1] != learner._previous:
        raise _CHECK.bad("filter_readings", window, "the last one equal to previous_reading")
    e_next = d.get("epsilon_next")
    used = d.get("epsilon_used")
    if v.schedule == "decay":
        low, high = join(v._e_min[0], v._e_min[1]), join(v._e0[0], v._e0[1])
        e_next = _CHECK.integer("epsilon_next", e_next, low, high)
        used = _CHECK.integer("epsilon_used", used, low, high)
    else:
        if e_next is not None:
            raise _CHECK.bad("epsilon_next", e_next, "null (no decay)")
        allowed = (v._epsilon, v._explore) if v.schedule == "stay-explore" else (v._epsilon,)
        if used is None:
            used = v._epsilon
        used = _CHECK.choice("epsilon_used", used, allowed)
    best = d.get("best_reading")
    if v.schedule == "stay-explore" and steps > 0:
        limit = READING_LIMIT << v._mean_bits  # y in units of 2**-bits
        best = _CHECK.integer("best_reading", best, 1 - limit, limit - 1)
    elif best is not None:
        raise _CHECK.bad("best_reading", best,
                         "null (only stay-explore, after a step, keeps one)")
    v.restore(window, e_next if e_next is not None else join(v._e0[0], v._e0[1]), used, best)
    if best is not None:
        y = v.mean16() if v._mean_bits else learner._previous
        if best < y:
            raise _CHECK.bad("best_reading", best,
                             "an int >= the last compared value (%r)" % (y,))
