"""Random walk: the floor. The learner's motion with the phase chosen blind.

The same phases and motion primitives as the learner, but the phase follows
a two-state Markov chain that never looks at the reading (the reading is
still validated and logged). Whatever a controller achieves beyond this is
due to the information it takes from the readings. A blind run-and-tumble
with persistent runs is the standard null model of chemotaxis (a correlated
random walk; Berg, 1993, "Random Walks in Biology", Princeton University
Press, ch. 6).

At each decision one uniform ``u`` is drawn from the controller's own
random source, then:

============= =========================================================
phase 1 (run) switch to 0 if ``u < p_stop``
phase 0       switch to 1 if ``u < p_go``
============= =========================================================

========== ======= ===== ===================================================
setting    default unit  meaning
========== ======= ===== ===================================================
``p_stop`` 0.2     -     Pr(run -> tumble) per decision
``p_go``   0.5     -     Pr(tumble -> run) per decision
========== ======= ===== ===================================================

The defaults (runs of 5 decisions on average, tumbles of 2: running 71 % of
the time) were chosen by measurement as the strongest blind walk of a grid
``p_stop`` in {0.05, 0.1, 0.2, 0.5} x ``p_go`` in {0.1, 0.5, 0.9} (most
arrivals over 50 runs each on ``gaussian-position`` and ``angled-lamp``;
``docs/study.md``): the floor is not made weak on purpose.

Logged attributes: ``phase``; ``state = 2*f + r`` (observed, unused);
``action`` 1 when the phase switched, else 0; ``reward`` always 0.0.
"""

from minitaxis.learner import as_reading
from minitaxis.motion import Motion
from minitaxis.prng import own_stream
from minitaxis.setting import Setting, apply, check_phase, values
from minitaxis.statecheck import CHOICE, READING, controller_state

SETTINGS = (
    Setting("p_stop", 0.2, 0.0, 1.0, "(probability)", "Pr(run -> tumble) per decision"),
    Setting("p_go", 0.5, 0.0, 1.0, "(probability)", "Pr(tumble -> run) per decision"),
)
_STATE = (("phase", CHOICE, (0, 1)), ("state", CHOICE, (0, 1, 2, 3)),
          ("action", CHOICE, (0, 1)), ("previous_reading", READING, None))

# Search space of ``minitaxis tune``: ``(name, low, high, scale)`` (plus the motion's).
SPACE = (
    ("p_stop", 0.01, 1.0, "log"),
    ("p_go", 0.01, 1.0, "log"),
)


class RandomWalk:
    """A blind two-state Markov walk over the learner's motion primitives.

    ``RandomWalk(rng=None, motion=None, initial_phase=1, **settings)``.
    """

    name = "random-walk"

    def __init__(self, rng=None, motion=None, initial_phase=1, **settings):
        apply(self, SETTINGS, settings, "random-walk")
        self._rng = own_stream(rng, 2)
        self.motion = Motion() if motion is None else motion
        self.initial_phase = check_phase(initial_phase)
        self.linear = 0.0
        self.angular = 0.0
        self.reset()

    @classmethod
    def build(cls, rng=None, motion=None, settings=None):
        """The registry's factory: the switch draws from ``rng``, over ``motion``."""
        return cls(rng=rng, motion=motion, **dict(settings or {}))

    def reset(self):
        """Back to the initial phase (the random source is not rewound)."""
        self.phase = self.initial_phase
        self.state = 0
        self.action = 0
        self.reward = 0.0
        self._prev = None

    def act(self, reading):
        """One decision: one uniform, the Markov switch, the motion primitive."""
        x = as_reading(reading)
        prev = self._prev
        r = 0 if prev is None else (1 if x > prev else 0)
        f = self.phase
        u = self._rng()
        new = f
        if u < (self.p_stop if f == 1 else self.p_go):
            new = 1 - f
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
        d = values(self, SETTINGS)
        d["initial_phase"] = self.initial_phase
        d.update(self.motion.to_dict())
        return d

    def to_dict(self):
        """The checkpoint state (JSON-compatible; the random source's state is the run's)."""
        settings = values(self, SETTINGS)
        settings["initial_phase"] = self.initial_phase
        return {"format": 1, "controller": self.name, "settings": settings,
                "state": {"phase": self.phase, "state": self.state, "action": self.action,
                          "previous_reading": self._prev}}

    @classmethod
    def from_dict(cls, d, rng=None, motion=None):
        """A controller restored from :meth:`to_dict`, every field checked (one line)."""
        names = tuple(s.name for s in SETTINGS) + ("initial_phase",)
        settings, state = controller_state(d, cls.name, "RandomWalk.to_dict()", _STATE, names)
        c = cls(rng=rng, motion=motion, **settings)
        c.phase, c.state, c.action, c._prev = state
        return c
