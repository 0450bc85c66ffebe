"""The random walk (:mod:`minitaxis.baselines.random_walk`), the floor, as a batch form.

Per robot and decision, as :class:`~minitaxis.baselines.random_walk.RandomWalk`,
with its one uniform ``u`` the slot's ``u_switch``::

    new    = 1 - f if u < (p_stop if f == 1 else p_go) else f
    state  = 2 f + r  (r = x > previous, 0 at the first decision; unused)
    action = new != f;  reward = 0.0

then the motion primitive of the new phase (``u_rate``, ``u_sign``).
"""

import numpy as np

from minitaxis.baselines import make as make_baseline
from sim.batch_controllers import BatchController, distinct, per_robot, settings_key
from sim.batch_controllers.motion import PhaseForm

__all__ = ["BatchRandomWalk"]


class BatchRandomWalk(PhaseForm, BatchController):
    """N random walks; see the module docstring."""

    name = "random-walk"
    uses_words = True
    _SETTINGS = ("p_stop", "p_go")

    def __init__(self, jobs):
        BatchController.__init__(self, jobs)
        uniq, index = distinct(jobs, lambda j: settings_key(j.baseline_settings))
        built = [make_baseline(self.name, dict(j.baseline_settings)) for j in uniq]
        own = [built[i] for i in index.tolist()]
        self.p_stop = per_robot([c.p_stop for c in own])
        self.p_go = per_robot([c.p_go for c in own])
        self._phase_state(jobs, [bool(c.initial_phase) for c in own])

    def _decide(self, x, words, first):
        f = self.phase
        r = np.zeros(self.n, dtype=bool) if first else x > self.prev
        new = f ^ (words.u_switch() < np.where(f, self.p_stop, self.p_go))
        return self._drive(f, r, new, x, words)
