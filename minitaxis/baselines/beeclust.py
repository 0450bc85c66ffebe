"""BEECLUST: the swarm gathers at the brightest place with no gradient sensing and no messages.

Schmickl, Thenius, Moeslinger, Radspieler, Kernbach, Szymanski and
Crailsheim, 2009, "Get in touch: cooperative decision making based on
robot-to-robot collisions", Autonomous Agents and Multi-Agent Systems 18(1),
133-155; on real robots Kernbach, Thenius, Kernbach and Schmickl, 2009,
"Re-embodiment of honeybee aggregation behavior in an artificial
micro-robotic system", Adaptive Behavior 17(3), 237-259. Young honeybees
gather in the warmest spot of a hive this way: each moves at random, and
when two meet they rest for a time that grows with the local quality, so
clusters form and persist where the quality is high. No robot compares
readings over time, and none sends anything: this is the no-communication
baseline of the swarm study.

Each decision, ``x`` the reading:

=============== ===================================================================
mode            what the robot does
=============== ===================================================================
run             drive straight at ``speed``
wait            after meeting another robot (hazard ``"robot"``): stand still for
                ``w(x) = wait_max * x^2 / (x^2 + theta)`` seconds, ``x`` the reading
                of the first decision after the meeting; then turn
turn            after a wall (any other hazard, ``"bump"``) or a wait: turn in place
                at ``turn_rate`` through an angle uniform in
                ``[turn_min_deg, 180]`` degrees, direction a coin flip (two uniforms
                from the controller's own random source); then run
=============== ===================================================================

Times are consumed at the decision interval: a wait of ``w`` seconds holds
``ceil(w / interval)`` decisions still; the last decision of a turn turns at
the rate that completes the angle exactly. A meeting during a turn or a wait
starts a new wait; a wall during a wait changes nothing. The controller
learns of a meeting through ``notice_hazard(name)``, which the loop calls
while it pauses for a hazard (:func:`minitaxis.run_loop`): in the simulator a
contact with another robot is ``"robot"`` (:mod:`sim.swarm_world`), one with
a wall ``"bump"``. A real Create 3 reports both as a bump, so on robots
BEECLUST needs its own way to tell another robot from a wall (the original
robots used infrared); alone it never waits.

============== ======= ======= =====================================================
setting        default unit    meaning
============== ======= ======= =====================================================
``speed``      0.2     m/s     forward speed while running
``turn_rate``  1.5     rad/s   turn rate in place
``turn_min``   90      deg     smallest random turn (the largest is 180)
``wait_max``   60      s       the longest wait, approached in bright light
``theta``      100     reading^2 ``x`` at which the wait is half of ``wait_max`` is
                               ``sqrt(theta)`` (10: a quarter of the thesis's peak 40)
``interval``   0.5     s       this controller's decision interval
============== ======= ======= =====================================================

The wait function is the authors' ``w(s) = w_max s^2 / (s^2 + theta)``; the
defaults are starting points scaled to the thesis's readings (peak 40 at the
target), not a recorded search: the swarm study tunes them like every other
controller's.

Logged attributes: ``phase`` 1 while running, 0 while waiting or turning;
``state`` 0 run, 1 wait, 2 turn; ``action`` always 0; ``reward`` always 0.0.
"""

import math

from minitaxis.learner import as_reading
from minitaxis.prng import own_stream
from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S
from minitaxis.setting import Setting, apply, values
from minitaxis.statecheck import CHOICE, NUMBER, controller_state

ROBOT_HAZARD = "robot"  # the hazard a contact with another robot is (the simulator's)
RUN = 0
WAIT = 1
TURN = 2

SETTINGS = (
    Setting("speed", 0.2, 0.0, MAX_LINEAR_M_S, "m/s", "forward speed while running"),
    Setting("turn_rate", 1.5, 0.01, MAX_ANGULAR_RAD_S, "rad/s", "turn rate in place"),
    Setting("turn_min", 90.0, 0.0, 180.0, "deg", "smallest random turn (the largest is "
            "180 deg)"),
    Setting("wait_max", 60.0, 0.0, 3600.0, "s", "the longest wait at a meeting, approached "
            "in bright light"),
    Setting("theta", 100.0, 0.0, 1e12, "reading^2", "reading squared at which a wait is half "
            "of wait_max", low_open=True),
    Setting("interval", 0.5, 1e-3, 10.0, "s", "this controller's own decision interval"),
)
_STATE = (("mode", CHOICE, (RUN, WAIT, TURN)), ("wait_s", NUMBER, (0.0, 3600.0, None)),
          ("turn_rad", NUMBER, (0.0, math.pi, None)), ("turn_sign", CHOICE, (-1, 1)),
          ("met", CHOICE, (0, 1, 2)), ("last_wait_s", NUMBER, (0.0, 3600.0, None)))
# what notice_hazard leaves for the next decision: nothing, a wall, a robot
_NOTHING, _WALL, _ROBOT = 0, 1, 2

# Search space of ``minitaxis tune``: ``(name, low, high, scale)``.
SPACE = (
    ("speed", 0.05, MAX_LINEAR_M_S, "linear"),
    ("turn_min", 0.0, 180.0, "linear"),
    ("wait_max", 1.0, 300.0, "log"),
    ("theta", 1.0, 10000.0, "log"),
    ("interval", 0.2, 2.0, "log"),
)


class Beeclust:
    """BEECLUST (Schmickl et al. 2009); see the module docstring.

    ``Beeclust(rng=None, **settings)``: ``rng`` the source of the turns' two uniforms.
    """

    name = "beeclust"

    def __init__(self, rng=None, **settings):
        apply(self, SETTINGS, settings, "beeclust")
        self._rng = own_stream(rng, 3)
        self.linear = 0.0
        self.angular = 0.0
        self.action = 0
        self.reward = 0.0
        self.reset()

    @classmethod
    def build(cls, rng=None, motion=None, settings=None):
        """The registry's factory: the turns draw from ``rng`` (no motion primitives)."""
        return cls(rng=rng, **dict(settings or {}))

    def reset(self):
        """Back to running, nothing pending."""
        self.mode = RUN
        self.wait_s = 0.0
        self.turn_rad = 0.0
        self.turn_sign = 1
        self.last_wait_s = 0.0
        self._met = _NOTHING
        self._sync()

    def _sync(self):
        self.phase = 1 if self.mode == RUN else 0
        self.state = self.mode

    def wait_time(self, reading):
        """``w(x) = wait_max * x^2 / (x^2 + theta)``, s."""
        x2 = reading * reading
        return self.wait_max * x2 / (x2 + self.theta)

    def notice_hazard(self, name):
        """The loop paused for hazard ``name``: another robot (:data:`ROBOT_HAZARD`) or a
        wall (anything else); it acts at the next decision."""
        if name == ROBOT_HAZARD:
            self._met = _ROBOT
        elif self._met == _NOTHING:
            self._met = _WALL

    def _start_turn(self):
        u_angle = self._rng()
        u_sign = self._rng()
        low = math.radians(self.turn_min)
        self.turn_rad = low + (math.pi - low) * u_angle
        self.turn_sign = 1 if u_sign < 0.5 else -1
        self.mode = TURN

    def act(self, reading):
        """One decision: a pending meeting or wall first, then the current mode's command."""
        x = as_reading(reading)
        met, self._met = self._met, _NOTHING
        if met == _ROBOT:
            self.wait_s = self.last_wait_s = self.wait_time(x)
            self.mode = WAIT
        elif met == _WALL and self.mode == RUN:
            self._start_turn()
        if self.mode == WAIT and self.wait_s <= 1e-12:
            self._start_turn()
        dt = self.interval
        if self.mode == WAIT:
            self.wait_s = max(0.0, self.wait_s - dt)
            self.linear, self.angular = 0.0, 0.0
        elif self.mode == TURN:
            step = self.turn_rate * dt
            if self.turn_rad <= step + 1e-12:  # the last piece: exactly the rest of the angle
                rate, self.turn_rad = self.turn_rad / dt, 0.0
            else:
                rate, self.turn_rad = self.turn_rate, self.turn_rad - step
            self.linear, self.angular = 0.0, self.turn_sign * rate
        else:
            self.linear, self.angular = self.speed, 0.0
        if self.mode == TURN and self.turn_rad == 0.0:
            self.mode = RUN  # the turn ends with this interval; the next decision runs
            self.state = TURN
            self.phase = 0
            return
        self._sync()

    def settings(self):
        """The controller's settings as a JSON-compatible dict."""
        return values(self, SETTINGS)

    def to_dict(self):
        """The checkpoint state (JSON-compatible; the random source's state is the run's)."""
        return {"format": 1, "controller": self.name, "settings": values(self, SETTINGS),
                "state": {"mode": self.mode, "wait_s": self.wait_s, "turn_rad": self.turn_rad,
                          "turn_sign": self.turn_sign, "met": self._met,
                          "last_wait_s": self.last_wait_s}}

    @classmethod
    def from_dict(cls, d, rng=None, motion=None):
        """A controller restored from :meth:`to_dict`, every field checked (one line)."""
        names = tuple(s.name for s in SETTINGS)
        settings, state = controller_state(d, cls.name, "Beeclust.to_dict()", _STATE, names)
        c = cls(rng=rng, **settings)
        c.mode, c.wait_s, c.turn_rad, c.turn_sign, c._met, c.last_wait_s = state
        c._sync()
        return c
