"""Reactive run-and-tumble: the learner's non-learning twin.

The same phases and the same motion primitives (:class:`minitaxis.Motion`)
as :class:`minitaxis.LearnerController`, with the phase set by a fixed
reflex instead of a learned policy: run while the reading rises, tumble when
it does not. This is the classic bacterial strategy (Berg and Brown, 1972,
"Chemotaxis in Escherichia coli analysed by three-dimensional tracking",
Nature 239, 500-504; as a robot law: Dhariwal, Sukhatme and Requicha, 2004,
ICRA, the thesis's reference [12]) reduced to the thesis's two phases, so
that comparing it with the learner shows what learning adds.

Decision, for each reading (``f`` the phase that produced it):

=========== ==============================================================
``r``       1 if ``reading > previous reading`` else 0 (first reading: no
            comparison, the initial phase is kept)
new phase   1 (run) if ``r == 1`` else 0 (tumble)
=========== ==============================================================

Logged attributes: ``phase`` the phase for the next interval; ``state`` =
``2*f + r`` as the learner's; ``action`` 1 when the phase switched at this
decision (what the learner's forced switch would do), else 0; ``reward``
always 0.0 (nothing is learned). The motion draws its two uniforms per
decision from its own stream, exactly as under the learner.
"""

from minitaxis.errors import BadParameter
from minitaxis.learner import as_reading
from minitaxis.motion import Motion
from minitaxis.setting import check_phase
from minitaxis.statecheck import CHOICE, READING, controller_state

SETTINGS = ()  # none of its own: the motion's and the loop's settings are its settings
_STATE = (("phase", CHOICE, (0, 1)), ("state", CHOICE, (0, 1, 2, 3)),
          ("action", CHOICE, (0, 1)), ("previous_reading", READING, None))


class RunAndTumble:
    """Run while the reading rises, tumble otherwise; see the module docstring.

    ``RunAndTumble(motion=None, initial_phase=1)``: ``motion`` a
    :class:`~minitaxis.Motion` (default settings and stream if ``None``).
    """

    name = "run-tumble"

    def __init__(self, motion=None, initial_phase=1):
        self.motion = Motion() if motion is None else motion
        self.initial_phase = check_phase(initial_phase)
        self.linear = 0.0
        self.angular = 0.0
        self.reset()

    @classmethod
    def build(cls, rng=None, motion=None, settings=None):
        """The registry's factory: over ``motion`` (``rng`` unused; no settings of its own)."""
        if settings:
            raise BadParameter("run-tumble has no settings of its own (got %s): set the motion "
                               "settings instead" % ", ".join(sorted(settings)))
        return cls(motion=motion)

    def reset(self):
        """Back to the start: no previous reading, the initial phase."""
        self.phase = self.initial_phase
        self.state = 0
        self.action = 0
        self.reward = 0.0
        self._prev = None

    def act(self, reading):
        """One decision: compare with the previous reading, set the command."""
        x = as_reading(reading)
        f = self.phase
        prev = self._prev
        if prev is None:
            r = 0
            new = f
        else:
            r = 1 if x > prev else 0
            new = r
        self.state = f + f + r
        self.action = 1 if new != f else 0
        self.phase = new
        self._prev = x
        motion = self.motion
        motion.command(new)
        self.linear = motion.linear
        self.angular = motion.angular

    def settings(self):
        """The controller's settings (motion included) as a JSON-compatible dict."""
        d = {"initial_phase": self.initial_phase}
        d.update(self.motion.to_dict())
        return d

    def to_dict(self):
        """The checkpoint state (JSON-compatible; the motion's is the run's to keep)."""
        return {"format": 1, "controller": self.name,
                "settings": {"initial_phase": self.initial_phase},
                "state": {"phase": self.phase, "state": self.state, "action": self.action,
                          "previous_reading": self._prev}}

    @classmethod
    def from_dict(cls, d, rng=None, motion=None):
        """A controller restored from :meth:`to_dict`, every field checked (one line)."""
        settings, state = controller_state(d, cls.name, "RunAndTumble.to_dict()", _STATE)
        c = cls(motion=motion, **settings)
        c.phase, c.state, c.action, c._prev = state
        return c
