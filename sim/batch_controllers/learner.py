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

from minitaxis import controllers as registry
from minitaxis.params import Params
from sim.batch_controllers import BatchController, distinct, settings_key
from sim.batch_controllers.motion import BatchMotion, motions
from sim.batch_learner import BatchLearner, variant_key

__all__ = ["BatchLearnerController", "learner_params"]


def learner_params(jobs):
    """One validated :class:`~minitaxis.Params` per job: its settings over its entry's
    variant (built once per setting)."""
    uniq, index = distinct(jobs, lambda j: (j.controller, settings_key(j.controller_settings)))
    built = [Params(**registry.get(j.controller).merged(j.controller_settings)) for j in uniq]
    return [built[i] for i in index.tolist()]


class BatchLearnerController(BatchController):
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
    def phase(self):
        return self.learner.phase

    @property
    def state(self):
        return self.learner.state

    @property
    def action(self):
        return self.learner.action

    @property
    def reward(self):
        return self.learner.reward

    @property
    def steps(self):
        return self.learner.steps

    @property
    def q(self):
        return self.learner.q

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
