"""Run-and-tumble (:mod:`minitaxis.baselines.run_tumble`) as a batch form.

Per robot and decision, as :class:`~minitaxis.baselines.run_tumble.RunAndTumble`
(``f`` the phase that produced the reading)::

    r      = x > previous              (first decision: r = 0, the phase is kept)
    phase  = r                          (first decision: f)
    state  = 2 f + r;  action = phase != f;  reward = 0.0

then the motion primitive of the new phase (``u_rate``, ``u_sign``).
"""

import numpy as np

from sim.batch_controllers import BatchController
from sim.batch_controllers import motion as _motion
from sim.batch_controllers.motion import PhaseForm

__all__ = ["BatchRunTumble"]


class BatchRunTumble(PhaseForm, BatchController):
    """N run-and-tumble controllers; see the module docstring."""

    uses_words = True

    def __init__(self, jobs, prepared=None, slots=None):
        BatchController.__init__(self, jobs)
        own = self._prepared(jobs, prepared)  # the scalar constructor validates
        self._phase_state(jobs, [bool(c.initial_phase) for c in own])

    def _decide(self, x, words, first):
        f = self.phase
        if first:
            r = np.zeros(self.n, dtype=bool)
            new = f.copy()
        else:
            r = x > self.prev
            new = r
        return self._drive(f, r, new, x, words)

    def decide_fast(self, reading, words, first, skipped=None):
        """:meth:`decide` on :func:`_loop` (the same operations; the state in place)."""
        return self._run_loop(reading, first, skipped, words.u_rate(), words.sign_coin())


def _loop(x, first, skipped, phase, state, action, prev, steps, u_rate, sign_coin,
          active_speed, heading_noise, passive_speed, turn_rate_min, turn_span, v, w):
    """:meth:`BatchRunTumble._decide` and ``PhaseForm._drive`` per robot, in their order."""
    for i in range(x.shape[0]):
        if skipped[i]:
            v[i] = 0.0
            w[i] = 0.0
            continue
        f = phase[i]
        r = False if first else x[i] > prev[i]
        new = f if first else r
        state[i] = 2 * f + r
        action[i] = new != f
        phase[i] = new
        prev[i] = x[i]
        steps[i] = steps[i] + 1
        v[i], w[i] = _motion._command(new, u_rate[i], sign_coin[i], active_speed[i],
                                      heading_noise[i], passive_speed[i], turn_rate_min[i],
                                      turn_span[i])
