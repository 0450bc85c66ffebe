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
from sim.batch_controllers.motion import BatchMotion, motions

__all__ = ["BatchRunTumble"]


class BatchRunTumble(BatchController):
    """N run-and-tumble controllers; see the module docstring."""

    name = "run-tumble"
    uses_words = True
    _STATE = ("phase", "state", "action", "prev")

    def __init__(self, jobs):
        super().__init__(jobs)
        ms = motions(jobs)
        seen = {}
        for j, m in zip(jobs, ms):  # the scalar constructor validates (one validator)
            key = id(m), repr(sorted(dict(j.baseline_settings).items()))
            if key not in seen:
                seen[key] = make_baseline(self.name, dict(j.baseline_settings), motion=m)
        phase0 = [c.initial_phase for c in seen.values()][0]
        self.motion = BatchMotion(ms)
        self.phase = np.full(self.n, bool(phase0))
        self.state = np.zeros(self.n, dtype=np.int8)
        self.action = np.zeros(self.n, dtype=np.int8)
        self.prev = np.zeros(self.n)
        self.reward = np.zeros(self.n)

    def _decide(self, x, words, first):
        f = self.phase
        if first:
            r = np.zeros(self.n, dtype=bool)
            new = f.copy()
        else:
            r = x > self.prev
            new = r
        self.state = f.view(np.int8) * np.int8(2) + r.view(np.int8)
        self.action = (new != f).view(np.int8)
        self.phase = new
        self.prev = np.array(x, dtype=np.float64)
        self.steps += 1
        return self.motion.command(new, words.u_rate(), words.sign_coin())

    def shrink(self, m):
        super().shrink(m)
        self.motion.shrink(m)
        self.reward = self.reward[:m]
