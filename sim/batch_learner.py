"""The thesis's learner, vectorised over robots (numpy), bit for bit.

:class:`BatchLearner` holds N learners in arrays and takes one decision for
all of them (or for a subset) per call: the same arithmetic, in the same
order, on IEEE doubles as :class:`minitaxis.Learner`, so each robot's phases,
actions, rewards and Q values equal those of a scalar learner fed the same
readings and the same uniforms, bit for bit (``tests/test_batch_learner.py``).

Per decision, for every robot, in the steps of the learner's rule
(``docs/method.md``, "The learner's rule, exactly")::

    1. validate: every reading finite, else BadReading naming the robot, nothing changed
    2. compare:  r = y > previous                   (0 at the first decision)
    3. reward:   R = 0 (first) | passive: 0 if r else passive_penalty | active: m / 2;
                 m = R                              (not at the first decision)
    4. update:   s' = 2 f + r;
                 Q[s][a] += learning_rate * (R + discount * max(Q[s'][0], Q[s'][1]) - Q[s][a])
    5. draw:     u_explore, u_action, u_switch      (given, drawn by the engine)
    6. act:      a' = (u_action < 0.5) if u_explore < epsilon else argmax Q[s'] (tie -> 0)
    7. switch:   f = 1 - f if a' == 1 or u_switch < (p_active_to_passive if f else
                 p_passive_to_active)
    8. remember: previous = y, s = s', a = a'

``max`` is Python's (``a1 if a1 > a0 else a0``) and ``m / 2`` is computed
as ``m * 0.5`` (the same double). The reward-design variants of
:mod:`minitaxis.variants` (``reward_rule``, ``filter_window``,
``epsilon_schedule``) are supported with the same arithmetic; within one
:class:`BatchLearner` they must be the same for every robot (the engine
groups jobs by them), while every numeric parameter may differ per robot. The
filter's window mean takes the scalar's fallback where the window's sum
overflows (the left-to-right sum of ``x_i / n``, clamped to the largest finite
double), so the two agree near the float limit too.

The Q-table is a ``(N, 8)`` array: ``Q[n, 2*s + a]``.
"""

import math
import sys

import numpy as np

from minitaxis.errors import BadParameter, BadReading
from minitaxis.params import Params

__all__ = ["BatchLearner", "VARIANT_KEYS", "variant_key"]

# Params fields that must agree within one batch (they change the code path); the
# filter's window may differ per robot, only whether there is one (w > 1) must agree.
VARIANT_KEYS = ("reward_rule", "filter_window", "epsilon_schedule")
_MAX_FLOAT = sys.float_info.max  # the window mean's clamp (the scalar learner's)


def variant_key(params):
    """What robots of one :class:`BatchLearner` share: the reward rule, whether the
    readings are filtered (``filter_window > 1``) and the epsilon schedule."""
    return (params.reward_rule, params.filter_window > 1, params.epsilon_schedule)


def _per_robot(values):
    """One float per robot: a Python float when all are bitwise equal (cheaper), else an array."""
    arr = np.array(values, dtype=np.float64)
    bits = arr.view(np.uint64)
    if (bits == bits[0]).all():
        return float(arr[0])
    return arr


def _take(p, idx):
    return p if isinstance(p, float) else p[idx]


class _State:
    """The learners' state arrays (all robots, or a gathered subset)."""

    __slots__ = ("n", "f", "sa", "R", "m", "prev", "Q", "steps", "buf", "head", "nbuf",
                 "eps_k", "best", "eps_used", "base8")

    def __init__(self, n, w, phase0, eps0):
        self.n = n
        self.f = np.array(phase0, dtype=bool).reshape(n)  # phase for the coming interval
        self.sa = np.zeros(n, dtype=np.int8)  # 2*s + a of the last decision
        self.R = np.zeros(n)
        self.m = np.zeros(n)
        self.prev = np.zeros(n)
        self.Q = np.zeros((n, 8))
        self.steps = np.zeros(n, dtype=np.int64)
        self.buf = np.zeros((n, w)) if w > 1 else None
        self.head = np.zeros(n, dtype=np.int64)
        self.nbuf = np.zeros(n, dtype=np.int64)
        self.eps_k = np.array(np.broadcast_to(eps0, (n,)), dtype=np.float64)
        self.best = np.zeros(n)
        self.eps_used = self.eps_k.copy()
        self.base8 = np.arange(n, dtype=np.int64) * 8

    _ARRAYS = ("f", "sa", "R", "m", "prev", "Q", "steps", "head", "nbuf", "eps_k", "best",
               "eps_used")

    def gather(self, idx):
        sub = _State.__new__(_State)
        sub.n = len(idx)
        for name in self._ARRAYS:
            setattr(sub, name, getattr(self, name)[idx])
        sub.buf = None if self.buf is None else self.buf[idx]
        sub.base8 = np.arange(sub.n, dtype=np.int64) * 8
        return sub

    def scatter(self, idx, sub):
        for name in self._ARRAYS:
            getattr(self, name)[idx] = getattr(sub, name)
        if self.buf is not None:
            self.buf[idx] = sub.buf

    def shrink(self, m):
        """Keep robots ``[:m]`` (views)."""
        self.n = m
        for name in self._ARRAYS + ("base8",):
            setattr(self, name, getattr(self, name)[:m])
        if self.buf is not None:
            self.buf = self.buf[:m]


class BatchLearner:
    """N learners of the thesis's rule in numpy arrays; see the module docstring.

    ``BatchLearner(params)``: ``params`` a list of :class:`minitaxis.Params`,
    one per robot, agreeing on :data:`VARIANT_KEYS`. :meth:`step` takes one
    decision; the properties give the state after it.
    """

    def __init__(self, params):
        params = list(params)
        if not params:
            raise BadParameter("BatchLearner needs at least one Params, got none")
        distinct = {}  # id -> (position, Params): robots usually share a few settings
        index = np.empty(len(params), dtype=np.int64)
        for i, p in enumerate(params):
            slot = distinct.get(id(p))
            if slot is None:
                if not isinstance(p, Params):
                    raise BadParameter("params holds %r: expected minitaxis.Params" % (p,))
                slot = distinct[id(p)] = (len(distinct), p)
            index[i] = slot[0]
        uniq = [p for _, p in sorted(distinct.values(), key=lambda t: t[0])]
        first = uniq[0]
        for key in ("reward_rule", "epsilon_schedule"):
            values = sorted(set(repr(getattr(p, key)) for p in uniq))
            if len(values) > 1:
                raise BadParameter("a BatchLearner needs one %s for all robots, got %s: "
                                   "group the robots by it" % (key, ", ".join(values)))
        if len(set(p.filter_window > 1 for p in uniq)) > 1:
            raise BadParameter("a BatchLearner needs filter_window > 1 for all robots or for "
                               "none: group the robots by it")
        self.n = len(params)
        self.params = params

        def per_robot(get):
            values = _per_robot([get(p) for p in uniq])
            return values if isinstance(values, float) else values[index]

        self._rule = 1 if first.reward_rule == "active-penalty" else 0
        self._w = max(p.filter_window for p in uniq)  # the ring's size (1: no filter)
        self._wr = np.array([p.filter_window for p in uniq], dtype=np.int64)[index]
        self._sched = ("static", "decay", "stay-explore").index(first.epsilon_schedule)
        self._lr = per_robot(lambda p: p.learning_rate)
        self._gamma = per_robot(lambda p: p.discount)
        self._eps = per_robot(lambda p: p.epsilon)
        self._p10 = per_robot(lambda p: p.p_active_to_passive)
        self._p01 = per_robot(lambda p: p.p_passive_to_active)
        self._pen = per_robot(lambda p: p.passive_penalty)
        self._decay = per_robot(lambda p: p.epsilon_decay)
        self._floor = per_robot(lambda p: p.epsilon_min if p.epsilon_min < p.epsilon
                                else p.epsilon)
        self._eps_x = per_robot(lambda p: p.epsilon_explore)
        self._margin = per_robot(lambda p: 1.0 - p.stay_fraction)
        phase0 = np.array([p.initial_phase for p in uniq], dtype=bool)[index]
        eps0 = np.array([p.epsilon for p in uniq])[index]
        self._s = _State(self.n, self._w, phase0, eps0)
        # sharing best-reading (minitaxis.variants): the team's best reading per robot,
        # set before each decision by the batch swarm's team (sim.batch_team), or None
        self.team_best = None

    _PER_ROBOT = ("_lr", "_gamma", "_eps", "_p10", "_p01", "_pen", "_decay", "_floor",
                  "_eps_x", "_margin", "_wr")

    def shrink(self, m):
        """Keep robots ``[:m]`` (the batch engine drops robots whose run has ended)."""
        self._s.shrink(m)
        for name in self._PER_ROBOT:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                setattr(self, name, value[:m])
        self.params = self.params[:m]
        self.n = m
        self.__dict__.pop("_bufs", None)

    # -- state ---------------------------------------------------------------------
    @property
    def phase(self) -> np.ndarray:
        """Phase for the coming interval per robot (bool: True = active)."""
        return self._s.f

    @property
    def state(self) -> np.ndarray:
        """State ``s = 2 f + r`` of the last reading consumed, per robot."""
        return self._s.sa >> 1

    @property
    def action(self) -> np.ndarray:
        """Action of the last decision, per robot (0 or 1)."""
        return self._s.sa & 1

    @property
    def reward(self) -> np.ndarray:
        return self._s.R

    @property
    def memory(self) -> np.ndarray:
        return self._s.m

    @property
    def q(self) -> np.ndarray:
        """The Q-tables, ``(N, 4, 2)`` (a view)."""
        return self._s.Q.reshape(self.n, 4, 2)

    @property
    def steps(self) -> np.ndarray:
        return self._s.steps

    @property
    def previous_reading(self) -> np.ndarray:
        return self._s.prev

    @property
    def epsilon_used(self) -> np.ndarray:
        return self._s.eps_used

    # -- one decision --------------------------------------------------------------
    def step(self, x, u_explore, action_coin, u_switch, idx=None, first=False, skip=None):
        """One decision for every robot (``idx`` None) or for robots ``idx``.

        ``x``, ``u_explore``, ``action_coin`` (``u_action < 0.5``, bool) and
        ``u_switch`` have one entry per deciding robot. ``first``: this is the
        first decision of every deciding robot (steps 2-4: r = 0,
        R = 0, no update). Raises :class:`~minitaxis.errors.BadReading`
        naming the robot when a reading is not finite, before any change.

        ``skip``: instead of ``idx``, the indices of the few robots that do not
        decide, with full-length arrays (cheaper than gathering the others: all
        decide, then the skipped robots get their state back).
        """
        if skip is not None:
            if len(skip) * 4 > self.n:  # many skip: gather the deciding ones instead
                keep = np.ones(self.n, dtype=bool)
                keep[skip] = False
                idx = np.flatnonzero(keep)
                return self.step(x[idx], u_explore[idx], action_coin[idx], u_switch[idx],
                                 idx=idx, first=first)
            saved = self._s.gather(skip)
            x = np.array(x, dtype=np.float64)
            x[skip] = 0.0  # their readings are not consumed (and must not stop the others)
            self.step(x, u_explore, action_coin, u_switch, first=first)
            self._s.scatter(skip, saved)
            return self._s.f
        x = np.asarray(x, dtype=np.float64)
        if not math.isfinite(x.sum()) and not np.isfinite(x).all():  # (a finite sum: all are)
            bad = int(np.flatnonzero(~np.isfinite(x))[0])
            robot = bad if idx is None else int(idx[bad])
            raise BadReading("reading %r of robot %d is not finite: expected a finite float"
                             % (float(x[bad]), robot))
        if idx is None:
            self._decide(self._s, None, x, u_explore, action_coin, u_switch, first)
        else:
            sub = self._s.gather(idx)
            self._decide(sub, idx, x, u_explore, action_coin, u_switch, first)
            self._s.scatter(idx, sub)
        return self._s.f

    def _decide(self, st, idx, x, u_explore, coin, u_switch, first):
        lr, gamma, pen = self._lr, self._gamma, self._pen
        if idx is not None:
            lr, gamma, pen = _take(lr, idx), _take(gamma, idx), _take(pen, idx)
        y = x if self._w == 1 else self._window_mean(st, x, idx)
        f = st.f
        q = st.Q.reshape(-1)
        f4 = f.view(np.int8) * np.int8(4)
        if first:
            r = np.zeros(st.n, dtype=bool)
            st.R = np.zeros(st.n)
            jl = f4  # Q[s'] with s' = 2f, as a flat offset 2 s' within the robot's row
            j = st.base8 + jl
        else:
            r = y > st.prev
            if isinstance(pen, float):  # 0.0 if r else pen, as a lookup (exact)
                passive = np.array([pen, 0.0]).take(r.view(np.int8))
            else:
                passive = np.where(r, 0.0, pen)
            half = st.m * 0.5  # m / 2, the same double
            active = half if self._rule == 0 else np.where(r, half, pen)
            reward = np.where(f, active, passive)
            st.R = reward
            st.m = reward
            jl = f4 + r.view(np.int8) * np.int8(2)
            j, j1, i, q0, q1, qi = self._scratch(st.n)
            np.add(st.base8, jl, out=j)
            np.add(j, 1, out=j1)
            q.take(j, out=q0)
            q.take(j1, out=q1)
            # max(q0, q1) as Python's (a1 if a1 > a0 else a0): the two differ only for
            # signed zeros, and no Q value is ever -0.0 (0.0 + x is never -0.0)
            t = np.maximum(q0, q1, out=q1)
            np.add(st.base8, st.sa, out=i)
            q.take(i, out=qi)
            # qi + lr * (R + gamma * best - qi), the same operations in the same order
            t *= gamma
            t += reward
            t -= qi
            t *= lr
            t += qi
            q[i] = t
        if first:
            j1 = j + 1
            q0, q1 = q.take(j), q.take(j1)
        else:
            q.take(j, out=q0)
            q.take(j1, out=q1)
        eps = self._epsilon(st, idx, y, first)
        explore = u_explore < eps
        action = (explore & coin) | (~explore & (q1 > q0))
        p10 = self._p10 if idx is None else _take(self._p10, idx)
        p01 = self._p01 if idx is None else _take(self._p01, idx)
        markov = (f & (u_switch < p10)) | (~f & (u_switch < p01))
        st.f = f ^ (action | markov)
        st.sa = jl + action.view(np.int8)
        st.prev = y
        st.steps += 1

    def _scratch(self, n):
        """Reused index and value buffers for ``n`` robots (``j, j + 1, i, q0, q1, qi``)."""
        bufs = self.__dict__.get("_bufs")
        if bufs is None or bufs[0].shape[0] != n:
            ints = tuple(np.empty(n, dtype=np.int64) for _ in range(3))
            bufs = self._bufs = ints + tuple(np.empty(n) for _ in range(3))
        return bufs

    def _epsilon(self, st, idx, y, first):
        if self._sched == 0:
            eps = self._eps if idx is None else _take(self._eps, idx)
            if self.team_best is None:
                return eps
        elif self._sched == 1:  # decay: e_k, then e_{k+1} = max(floor, e_k * decay)
            eps = st.eps_k
            decay = self._decay if idx is None else _take(self._decay, idx)
            floor = self._floor if idx is None else _take(self._floor, idx)
            nxt = eps * decay
            st.eps_k = np.where(nxt > floor, nxt, floor)
        else:  # stay-explore
            best = y.copy() if first else np.where(y > st.best, y, st.best)
            st.best = best
            margin = self._margin if idx is None else _take(self._margin, idx)
            eps0 = self._eps if idx is None else _take(self._eps, idx)
            epsx = self._eps_x if idx is None else _take(self._eps_x, idx)
            eps = np.where(y >= best - margin * np.abs(best), eps0, epsx)
        team = self.team_best
        if team is not None:  # best-reading sharing: below the team's best, explore
            if idx is not None:
                team = team[idx]
            margin = self._margin if idx is None else _take(self._margin, idx)
            epsx = self._eps_x if idx is None else _take(self._eps_x, idx)
            eps = np.where(y >= team - margin * np.abs(team), eps, epsx)
        st.eps_used = np.array(eps, dtype=np.float64) if np.ndim(eps) else \
            np.full(st.n, eps)
        return eps

    def _window_mean(self, st, x, idx=None):
        """The mean of the last w readings (each robot its own w), summed oldest first as
        in variants.py."""
        w = self._wr if idx is None else self._wr[idx]
        rows = np.arange(st.n)
        st.buf[rows, st.head] = x
        head = st.head + 1
        head[head == w] = 0
        n = np.minimum(st.nbuf + 1, w)
        i = head - n
        i[i < 0] += w[i < 0]
        total = np.zeros(st.n)
        terms = [st.buf[rows, (i + k) % w] for k in range(self._w)]
        with np.errstate(over="ignore", invalid="ignore"):
            for k, term in enumerate(terms):
                total = np.where(k < n, total + term, total)
        st.head = head
        st.nbuf = n
        mean = total / n
        over = ~np.isfinite(total)  # the scalar's total - total != 0: the sum overflowed
        if over.any():
            mean[over] = _mean_of_parts([t[over] for t in terms], n[over])
        return mean


def _mean_of_parts(terms, n):
    """The window mean of robots whose sum overflowed, as the scalar learner's fallback: the
    left-to-right sum of ``x_i / n`` from the oldest (``terms[k]``, used while ``k < n``),
    clamped to the largest finite double."""
    total = np.zeros(len(n))
    with np.errstate(over="ignore"):
        for k, term in enumerate(terms):
            total = np.where(k < n, total + term / n, total)
    return np.clip(total, -_MAX_FLOAT, _MAX_FLOAT)
