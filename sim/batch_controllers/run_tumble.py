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
