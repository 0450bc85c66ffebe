"""The learner (and every variant) with its motion primitives, as a batch form.

:class:`BatchLearnerController` is :class:`minitaxis.loop.LearnerController` for N
robots: :class:`sim.batch_learner.BatchLearner` decides the phase (the three
uniforms ``u_explore``, ``u_action``, ``u_switch`` of the slot), then
:class:`~sim.batch_controllers.motion.BatchMotion` turns it into a command
(``u_rate``, ``u_sign``). Robots sharing a batch share the variant switches
(:func:`sim.batch_learner.variant_key`: they change the code path); every
number, the filter's window included, may differ per robot. A job's settings are
its :class:`~minitaxis.Params` settings over its registry entry's variant, as the
scalar engine builds them.
"""

import numpy as np

from minitaxis import controllers as registry
from minitaxis.loop import LearnerReadouts
from minitaxis.params import Params
from sim.batch_controllers import BatchController, distinct, floats_of, settings_key
from sim.batch_controllers import motion as _motion
from sim.batch_controllers.motion import BatchMotion, motions
from sim.batch_learner import BatchLearner, variant_key

__all__ = ["BatchLearnerController", "learner_params"]


def learner_params(jobs):
    """One validated :class:`~minitaxis.Params` per job: its settings over its entry's
    variant (built once per setting)."""
    uniq, index = distinct(jobs, lambda j: (j.controller, settings_key(j.controller_settings)))
    built = [Params(**registry.get(j.controller).merged(j.controller_settings)) for j in uniq]
    return [built[i] for i in index.tolist()]


class BatchLearnerController(LearnerReadouts, BatchController):
    """N learners and their motion primitives; see the module docstring."""

    uses_words = True
    may_overflow = False
    within_limits = True  # the motion's settings are validated within the limits
    pair = None

    @classmethod
    def prepare(cls, jobs):
        """Per job, its :class:`~minitaxis.Params` (:func:`learner_params`)."""
        return learner_params(jobs)

    @classmethod
    def group_key(cls, job, prepared=None):
        """The variant switches (:func:`sim.batch_learner.variant_key`): they change the
        code path."""
        if prepared is None:
            prepared = learner_params([job])[0]
        return variant_key(prepared)

    def __init__(self, jobs, prepared=None, slots=None):
        self.n = len(jobs)
        self.learner = BatchLearner(self._prepared(jobs, prepared))
        self.motion = BatchMotion(motions(jobs))
        self._coins = None

    @property
    def steps(self):
        return self.learner.steps

    @property
    def q(self):
        return self.learner.q

    # -- sharing in a team (sim.batch_team), as minitaxis.LearnerController's -------------
    @property
    def team_best(self):
        """The team's best reading per robot the epsilon rule compares with (best-reading
        sharing), or None."""
        return self.learner.team_best

    @team_best.setter
    def team_best(self, value):
        self.learner.team_best = None if value is None else np.asarray(value, dtype=np.float64)

    def q_values(self):
        """The Q-tables, ``(robots, 8)``: ``Q[s][a]`` at index ``2 s + a`` (the state itself)."""
        return self.learner._s.Q

    def load_q(self, rows, values):
        """Replace the Q-tables of robots ``rows`` (indices) by ``values`` ``(len(rows), 8)``."""
        self.learner._s.Q[rows] = values

    def decide(self, reading, words, first, skip=None):
        ue, us, ur = words.u_explore(), words.u_switch(), words.u_rate()
        coin_a, coin_s = words.action_coin(), words.sign_coin()
        self.learner.step(reading, ue, coin_a, us, first=first, skip=skip)
        self._coins = (ue, us, ur)
        return self.motion.command(self.learner.phase, ur, coin_s)

    def shrink(self, m):
        self.learner.shrink(m)
        self.motion.shrink(m)
        self.n = m

    def record(self):
        return {"reward": self.learner.reward}

    has_loop = True

    @staticmethod
    def compile_loop():
        """Compile :func:`_loop` and the motion's command (numba; its cache keeps them)."""
        from sim.batch_controllers import motion
        from sim.batch_kernel.jit import jit_loops

        motion.compile_loops()
        jit_loops(globals(), ("_window", "_epsilon", "_loop"))

    def decide_fast(self, reading, words, first, skipped=None):
        """:meth:`decide` on :func:`_loop`: :class:`~sim.batch_learner.BatchLearner`'s step
        and the motion's command per robot, in their order (the state in place)."""
        lrn = self.learner
        st = lrn._s
        n = self.n
        if st.buf is None:
            buf = self.__dict__.get("_nobuf")
            if buf is None:
                buf = self._nobuf = np.zeros((1, 1))
        else:
            buf = st.buf
        sched = self.__dict__.get("_sched")
        if sched is None:
            sched = self._sched = np.array([lrn._rule, lrn._w, lrn._sched], dtype=np.int64)
        settings = floats_of(lrn, ("_lr", "_gamma", "_eps", "_p10", "_p01", "_pen", "_decay",
                                   "_floor", "_eps_x", "_margin"), n)
        wr = lrn._wr
        v, w = np.empty(n), np.empty(n)
        _loop(np.asarray(reading, dtype=np.float64), first, self._skipped(skipped), sched,
              st.f, st.sa, st.R, st.m, st.prev, st.Q, st.steps, buf, st.head, st.nbuf, wr,
              st.eps_k, st.best, st.eps_used, *settings, words.u_explore(),
              words.action_coin(), words.u_switch(), words.u_rate(), words.sign_coin(),
              *self.motion.floats(n), v, w)
        return v, w


def _window(buf, i, x, head, nbuf, w, top, limit):
    """:meth:`BatchLearner._window_mean` of robot ``i`` (ring of ``w`` in a buffer of
    ``top``), with its overflow fallback."""
    buf[i, head[i]] = x
    h = head[i] + 1
    if h == w:
        h = 0
    n = nbuf[i] + 1
    if n > w:
        n = w
    j = h - n
    if j < 0:
        j += w
    total = 0.0
    for k in range(top):
        if k < n:
            total = total + buf[i, (j + k) % w]
    head[i] = h
    nbuf[i] = n
    if total - total == 0.0:
        return total / n
    parts = 0.0  # the sum overflowed: x_i / n from the oldest, clamped
    for k in range(top):
        if k < n:
            parts = parts + buf[i, (j + k) % w] / n
    if parts > limit:
        return limit
    if parts < -limit:
        return -limit
    return parts


def _epsilon(sched, i, y, first, eps_k, best, eps, decay, floor, eps_x, margin):
    """:meth:`BatchLearner._epsilon` of robot ``i``: the epsilon of this decision."""
    if sched == 0:
        return eps[i]
    if sched == 1:  # decay: e_k, then e_{k+1} = max(floor, e_k * decay)
        e = eps_k[i]
        nxt = e * decay[i]
        eps_k[i] = nxt if nxt > floor[i] else floor[i]
        return e
    b = y if first else (y if y > best[i] else best[i])  # stay-explore
    best[i] = b
    return eps[i] if y >= b - margin[i] * abs(b) else eps_x[i]


def _loop(x, first, skipped, sched, f, sa, R, m, prev, Q, steps, buf, head, nbuf, wr, eps_k,
          best, eps_used, lr, gamma, eps, p10, p01, pen, decay, floor, eps_x, margin,
          u_explore, coin, u_switch, u_rate, sign_coin, active_speed, heading_noise,
          passive_speed, turn_rate_min, turn_span, v, w):
    """The learner's decision (steps 2-8 of :class:`sim.batch_learner.BatchLearner`) and its
    motion's command, per robot, in the numpy code's order."""
    rule, top, schedule = sched[0], sched[1], sched[2]
    limit = 1.7976931348623157e308
    for i in range(x.shape[0]):
        if skipped[i]:
            v[i] = 0.0
            w[i] = 0.0
            continue
        y = x[i] if top == 1 else _window(buf, i, x[i], head, nbuf, wr[i], top, limit)
        fi = f[i]
        if first:
            r = False
            R[i] = 0.0
            jl = 4 * fi
        else:
            r = y > prev[i]
            passive = 0.0 if r else pen[i]
            half = m[i] * 0.5
            active = half if rule == 0 else (half if r else pen[i])
            reward = active if fi else passive
            R[i] = reward
            m[i] = reward
            jl = 4 * fi + 2 * r
            q0 = Q[i, jl]
            q1 = Q[i, jl + 1]
            t = q0 if (q0 > q1 or q0 != q0) else q1  # numpy.maximum
            qi = Q[i, sa[i]]
            t = t * gamma[i]
            t = t + reward
            t = t - qi
            t = t * lr[i]
            t = t + qi
            Q[i, sa[i]] = t
        q0 = Q[i, jl]
        q1 = Q[i, jl + 1]
        e = _epsilon(schedule, i, y, first, eps_k, best, eps, decay, floor, eps_x, margin)
        eps_used[i] = e
        explore = u_explore[i] < e
        action = (explore and coin[i]) or ((not explore) and q1 > q0)
        markov = (u_switch[i] < p10[i]) if fi else (u_switch[i] < p01[i])
        new = fi != (action or markov)
        f[i] = new
        sa[i] = jl + action
        prev[i] = y
        steps[i] = steps[i] + 1
        v[i], w[i] = _motion._command(new, u_rate[i], sign_coin[i], active_speed[i],
                                      heading_noise[i], passive_speed[i], turn_rate_min[i],
                                      turn_span[i])
