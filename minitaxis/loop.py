"""The control loop: read -> decide -> command, once per decision interval.

``run_loop`` is the same on a robot (real clock, hardware adapters) and in the
simulator (a clock that advances the simulated world). Whatever way it ends
(the duration is over, an exception, ``KeyboardInterrupt``), the drive is
stopped first.

A *controller* turns one reading into a command. It has ``act(reading)``, which
sets its attributes ``linear`` and ``angular`` (m/s, rad/s), and the logging
attributes ``phase``, ``state``, ``action`` and ``reward``.
:class:`LearnerController` is the thesis's controller: the learner picks the
phase, the motion primitive turns it into a command. Baselines implement the
same two methods.
"""

from minitaxis.errors import BadParameter
from minitaxis.learner import Learner
from minitaxis.motion import Motion
from minitaxis.params import Params
from minitaxis.setting import Setting, as_integer, as_number

DEFAULT_INTERVAL_S = 1.5  # decision interval, s; chosen with tools/sweep.py (docs/study.md)
MIN_INTERVAL_S = 0.001
"""The shortest decision interval any way in accepts, s: a decision a millisecond is
beyond what a sensor integrates or a drive follows, and it bounds a simulated run's
decisions (``duration / interval``)."""
MAX_INTERVAL_S = 86400.0
"""The longest decision interval, s: a day (longer is no run, and no sleep a port takes)."""

# The loop's setting: the decision interval of every controller without one of its own; its
# check is the interval's one validator (minitaxis.limits.interval, run_loop, every file).
SETTINGS = (Setting("interval", DEFAULT_INTERVAL_S, MIN_INTERVAL_S, MAX_INTERVAL_S, "s",
                    "decision interval: a reading, a decision and a command each interval",
                    expected="seconds, %g <= x <= %g (a day)" % (MIN_INTERVAL_S,
                                                                 MAX_INTERVAL_S)),)
# Search space of ``minitaxis tune`` for the decision interval, s: rows
# ``(name, low, high, scale)`` as motion.SPACE.
SPACE = (("interval", 0.5, 3.0, "log"),)


class LearnerReadouts:
    """``phase``, ``state``, ``action`` and ``reward`` of the learner an object holds as
    ``.learner``: the readouts a loop logs, for a controller built around a learner."""

    __slots__ = ()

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


class LearnerController(LearnerReadouts):
    """The learner and a motion primitive, as a controller for :func:`run_loop`.

    ``LearnerController(learner=None, motion=None)``; :meth:`build` makes one from a
    random source, a motion and the learner's settings (the registry's factory,
    :mod:`minitaxis.controllers`). Its checkpoint state is the learner's
    (:meth:`to_dict`, :meth:`from_dict`); the motion's settings and random stream are
    kept by the run.
    """

    __slots__ = ("learner", "motion", "linear", "angular")

    def __init__(self, learner=None, motion=None):
        self.learner = Learner() if learner is None else learner
        self.motion = Motion() if motion is None else motion
        self.linear = 0.0
        self.angular = 0.0

    @classmethod
    def build(cls, rng=None, motion=None, settings=None):
        """The learner with :class:`~minitaxis.Params` ``settings`` on ``rng``, over
        ``motion``."""
        return cls(Learner(Params(**dict(settings or {})), rng), motion)

    def to_dict(self):
        """The checkpoint state: the learner's :meth:`~minitaxis.Learner.to_dict`."""
        return self.learner.to_dict()

    @classmethod
    def from_dict(cls, d, rng=None, motion=None):
        """A controller restored from :meth:`to_dict` (every field checked)."""
        return cls(Learner.from_dict(d, rng), motion)

    def act(self, reading):
        """One decision: learner step, then the motion primitive for its phase."""
        motion = self.motion
        motion.command(self.learner.step(reading))
        self.linear = motion.linear
        self.angular = motion.angular

    # -- in a team (minitaxis.sharing): the learner's own sharing hooks ----------------------
    @property
    def team_best(self):
        """The team's best reading the learner's epsilon rule uses (None: alone)."""
        return self.learner.team_best

    @team_best.setter
    def team_best(self, value):
        self.learner.team_best = value

    def q_values(self):
        """The learner's Q-table, 8 floats."""
        return self.learner.q_values()

    def load_q(self, values):
        """Replace the learner's Q-table (a team's merge), checked."""
        self.learner.load_q(values)


def run_loop(controller, sensor, drive, clock, interval=DEFAULT_INTERVAL_S, duration=None,
             max_steps=None, hazards=None, recorder=None):
    """Run ``controller`` until ``duration`` seconds or ``max_steps`` decisions.

    Decision ``k`` happens at ``start + k * interval`` on ``clock`` (for
    ``k * interval < duration``; the last command is held until ``duration``): read the
    sensor, ``controller.act(reading)``, ``drive.command(linear, angular)``,
    then ``recorder(t, reading, controller, hazard)`` if given (``t`` seconds
    since start). While ``hazards.hazard()`` names a hazard, the drive is
    stopped and the controller is not consulted (learning pauses), only told the
    hazard's name when it has ``notice_hazard(name)``; the recorder sees
    ``reading=None`` and the hazard's name. Returns the number
    of decisions taken. The drive is stopped on every way out.
    """
    interval = SETTINGS[0].check(interval)  # the interval's one validator
    if duration is None and max_steps is None:
        raise BadParameter("run_loop needs duration= or max_steps=, got neither")
    if duration is not None:
        d = as_number(duration)
        if d is None or d != d or d < 0:  # infinity: until stopped
            raise BadParameter("duration=%r is invalid: expected seconds >= 0 (or inf)"
                               % (duration,))
    if max_steps is not None:
        n = as_integer(max_steps)
        if n is None or n < 0:
            raise BadParameter("max_steps=%r is invalid: expected an integer >= 0"
                               % (max_steps,))
    steps = 0
    try:
        start = clock.now()
        k = 0
        while True:
            if duration is not None and k * interval >= duration - 1e-9:
                clock.sleep_until(start + duration)  # execute the last interval in full
                break
            if max_steps is not None and steps >= max_steps:
                break
            clock.sleep_until(start + k * interval)
            t = clock.now() - start
            hazard = None if hazards is None else hazards.hazard()
            if hazard is not None:
                drive.stop()
                notice = getattr(controller, "notice_hazard", None)
                if notice is not None:
                    notice(hazard)
                if recorder is not None:
                    recorder(t, None, controller, hazard)
            else:
                reading = sensor.read()
                controller.act(reading)
                drive.command(controller.linear, controller.angular)
                steps += 1
                if recorder is not None:
                    recorder(t, reading, controller, None)
            k += 1
    finally:
        drive.stop()
    return steps
