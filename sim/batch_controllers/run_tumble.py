"""Run-and-tumble (:mod:`minitaxis.baselines.run_tumble`) as a batch form.

Per robot and decision, as :class:`~minitaxis.baselines.run_tumble.RunAndTumble`
(``f`` the phase that produced the reading)::

    r      = x > previous              (first decision: r = 0, the phase is kept)
    phase  = r                          (first decision: f)
    state  = 2 f + r;  action = phase != f;  reward = 0.0

then the motion primitive of the new phase (``u_rate``, ``u_sign``).
"""

import numpy as np

from minitaxis.baselines import make as make_baseline
from sim.batch_controllers import BatchController
from sim.batch_controllers.motion import PhaseForm, motions

__all__ = ["BatchRunTumble"]


class BatchRunTumble(PhaseForm, BatchController):
    """N run-and-tumble controllers; see the module docstring."""

    name = "run-tumble"
    uses_words = True

    def __init__(self, jobs):
        BatchController.__init__(self, jobs)
        seen = {}
        for j, m in zip(jobs, motions(jobs)):  # the scalar constructor validates
            key = id(m), repr(sorted(dict(j.baseline_settings).items()))
            if key not in seen:
                seen[key] = make_baseline(self.name, dict(j.baseline_settings), motion=m)
        phase0 = [c.initial_phase for c in seen.values()][0]
        self._phase_state(jobs, [bool(phase0)] * self.n)

    def _decide(self, x, words, first):
        f = self.phase
        if first:
            r = np.zeros(self.n, dtype=bool)
            new = f.copy()
        else:
            r = x > self.prev
            new = r
        return self._drive(f, r, new, x, words)
