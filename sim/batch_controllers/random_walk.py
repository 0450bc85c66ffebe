"""The random walk (:mod:`minitaxis.baselines.random_walk`), the floor, as a batch form.

Per robot and decision, as :class:`~minitaxis.baselines.random_walk.RandomWalk`,
with its one uniform ``u`` the slot's ``u_switch``::

    new    = 1 - f if u < (p_stop if f == 1 else p_go) else f
    state  = 2 f + r  (r = x > previous, 0 at the first decision; unused)
    action = new != f;  reward = 0.0

then the motion primitive of the new phase (``u_rate``, ``u_sign``).
"""

import numpy as np

from sim.batch_controllers import BatchController, per_robot
from sim.batch_controllers import motion as _motion
from sim.batch_controllers.motion import PhaseForm

__all__ = ["BatchRandomWalk"]


class BatchRandomWalk(PhaseForm, BatchController):
    """N random walks; see the module docstring."""

    uses_words = True
    _SETTINGS = ("p_stop", "p_go")

    def __init__(self, jobs, prepared=None, slots=None):
        BatchController.__init__(self, jobs)
        own = self._prepared(jobs, prepared)
        self.p_stop = per_robot([c.p_stop for c in own])
        self.p_go = per_robot([c.p_go for c in own])
        self._phase_state(jobs, [bool(c.initial_phase) for c in own])

    def _decide(self, x, words, first):
        f = self.phase
        r = np.zeros(self.n, dtype=bool) if first else x > self.prev
        new = f ^ (words.u_switch() < np.where(f, self.p_stop, self.p_go))
        return self._drive(f, r, new, x, words)

    def decide_fast(self, reading, words, first, skipped=None):
        """:meth:`decide` on :func:`_loop` (the same operations; the state in place)."""
        p_stop, p_go = self._floats("p_stop", "p_go")
        return self._run_loop(reading, first, skipped, words.u_switch(), p_stop, p_go,
                              words.u_rate(), words.sign_coin())


def _loop(x, first, skipped, phase, state, action, prev, steps, u_switch, p_stop, p_go, u_rate,
          sign_coin, active_speed, heading_noise, passive_speed, turn_rate_min, turn_span, v, w):
    """:meth:`BatchRandomWalk._decide` and ``PhaseForm._drive`` per robot, in their order."""
    for i in range(x.shape[0]):
        if skipped[i]:
            v[i] = 0.0
            w[i] = 0.0
            continue
        f = phase[i]
        r = False if first else x[i] > prev[i]
        new = f != (u_switch[i] < (p_stop[i] if f else p_go[i]))
        state[i] = 2 * f + r
        action[i] = new != f
        phase[i] = new
        prev[i] = x[i]
        steps[i] = steps[i] + 1
        v[i], w[i] = _motion._command(new, u_rate[i], sign_coin[i], active_speed[i],
                                      heading_noise[i], passive_speed[i], turn_rate_min[i],
                                      turn_span[i])
