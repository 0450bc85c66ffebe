"""Braitenberg vehicle 2b: two sensors, crossed excitatory wiring.

Braitenberg, 1984, "Vehicles: Experiments in Synthetic Psychology", MIT
Press, vehicle 2b (the "aggressive" one): a light sensor on each side of the
front, each exciting the wheel on the *opposite* side, so the wheel away
from the light turns faster and the vehicle turns towards it (Shaikh and
Rano, 2020, the thesis's reference [17], give the model as a unicycle).
It senses more than the learner (two readings at once, so it sees the
gradient across its body without moving): the reference with more sensing.

Law (``L``, ``R`` the left and right readings; the sensor outputs are
normalised to their shares ``n_L = L/(L+R)``, ``n_R = R/(L+R)`` so the law
does not depend on the reading's unit; ``V`` the base wheel speed)::

    wheel_left  = V * (1 + gain * (n_R - n_L))     (right sensor excites left wheel)
    wheel_right = V * (1 + gain * (n_L - n_R))
    v = (wheel_left + wheel_right) / 2 = V
    w = (wheel_right - wheel_left) / WHEEL_BASE_M = 2*V*gain*(n_L - n_R) / WHEEL_BASE_M

With ``gain = 1`` each wheel's speed is exactly proportional to the
opposite sensor's share (``wheel_left = 2*V*n_R``): textbook 2b with
normalised sensors. ``w`` is clipped to the Create 3 limit. When
``L + R <= 0`` (no light at all) it drives straight.

The brake (vehicle 3's inhibitory speed: the more light, the slower). A
constant-speed 2b must choose between arriving soon (fast) and staying at the
light (slow). With ``brake > 0`` both wheels are scaled by ``s``, which falls
as the mean reading ``m = (L + R)/2`` rises above ``m0``, the first positive
mean reading of the run (where the vehicle started, so the law does not
depend on the reading's unit either)::

    s = 1 / (1 + brake * (m/m0 - 1))   when m > m0, else 1;   s >= BRAKE_FLOOR
    v = s * V,   w = s * 2*V*gain*(n_L - n_R) / WHEEL_BASE_M   (then clipped)

so the turning radius is 2b's (until ``w`` clips) while the vehicle slows to
``BRAKE_FLOOR * V`` at the least (it never stops dead). ``brake = 0`` (the
default) is 2b exactly, bit for bit.

============ ======= ===== ================================================
setting      default unit  meaning
============ ======= ===== ================================================
``speed``    0.25    m/s   V, forward speed
``gain``     2.0     -     steering gain on the share difference
``interval`` 0.5     s     this controller's decision interval
``brake``    0.0     -     slowing per unit of light gained (``m/m0 - 1``)
============ ======= ===== ================================================

The defaults were chosen by measurement (``docs/study.md``): ``gain`` in
{0.5, 1, 2, 4} x ``speed`` in {0.1, 0.15, 0.25} m/s on the four thesis
scenarios, 10 runs each; ``gain >= 2`` climbs as fast at every speed, 0.25 m/s
arrives soonest. A reactive vehicle is a continuous-time law: it runs at its
own interval (0.1 s measured no better than 0.5 s), whatever the learner's.

The two-sensor port
-------------------

A *two-sensor* is any object with ``read_pair() -> (left, right)``, two
fresh readings taken at the same instant by sensors left and right of the
heading. :class:`PairSensor` adapts it to the ordinary sensor port so it
runs through :func:`minitaxis.run_loop` unchanged: its ``read()`` returns a
:class:`PairReading`, a float whose value is the mean of the two (what the
trace logs) and which carries ``.left`` and ``.right``. ``act`` also takes a
plain ``(left, right)`` pair (MicroPython cannot subclass ``float``).

Logged attributes: ``phase`` always 1; ``state = 2 + r`` (``r`` = the mean
reading rose); ``action`` always 0; ``reward`` always 0.0.
"""

from minitaxis.errors import BadParameter, BadReading
from minitaxis.learner import as_reading
from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S, WHEEL_BASE_M, clip
from minitaxis.setting import Setting, apply, values
from minitaxis.statecheck import CHOICE, READING, controller_state

BRAKE_FLOOR = 0.1  # the brake's least share of the full speed: the vehicle never stops dead
SETTINGS = (
    Setting("speed", 0.25, 0.0, MAX_LINEAR_M_S, "m/s", "V, forward speed"),
    Setting("gain", 2.0, 0.0, 1e6, "(dimensionless)", "steering gain on the share difference"),
    Setting("interval", 0.5, 1e-3, 10.0, "s", "this controller's own decision interval"),
    Setting("brake", 0.0, 0.0, 1e6, "(dimensionless)",
            "vehicle-3 slowing: both wheels scaled by 1/(1 + brake (m/m0 - 1)) once the mean "
            "reading m exceeds m0, the run's first positive one (no unit); at least "
            "%r of full speed; 0 = plain 2b" % BRAKE_FLOOR),
)
_STATE = (("previous_reading", READING, None), ("state", CHOICE, (2, 3)),
          ("reference", READING, None))

# Search space of ``minitaxis tune``: ``(name, low, high, scale)``; the angular command is
# clipped to the Create 3 limit as always. ``brake`` is not in it: on the tuning suite it
# cost arrival time at every value tried (the ratio m/m0 rises long before the 1 m zone, so
# the vehicle slows on the way in), and the protocol's study with it found a best trial of
# 204 s against 7.3 s without it; ``--space brake=0:5`` tunes it.
SPACE = (
    ("speed", 0.05, MAX_LINEAR_M_S, "linear"),
    ("gain", 0.1, 20.0, "log"),
    ("interval", 0.1, 2.0, "log"),
)


def brake_share(brake, mean, reference):
    """The brake's speed share ``s`` (see the module docstring): 1 while ``brake`` is 0, no
    reference is held or ``mean <= reference``; else ``1/(1 + brake (mean/reference - 1))``,
    at least :data:`BRAKE_FLOOR`. The batch form repeats these operations in this order."""
    if brake > 0.0 and reference is not None and mean > reference:
        s = 1.0 / (1.0 + brake * (mean / reference - 1.0))
        return s if s > BRAKE_FLOOR else BRAKE_FLOOR
    return 1.0


class PairReading(float):
    """A two-sensor reading: its float value is the mean; ``.left``, ``.right``."""

    __slots__ = ("left", "right")

    def __new__(cls, left, right):
        left = as_reading(left)
        right = as_reading(right)
        self = float.__new__(cls, 0.5 * left + 0.5 * right)
        self.left = left
        self.right = right
        return self


class PairSensor:
    """The ordinary sensor port over a two-sensor: ``read()`` -> :class:`PairReading`."""

    def __init__(self, pair):
        if not callable(getattr(pair, "read_pair", None)):
            raise BadParameter("pair=%r is invalid: expected an object with read_pair()" % (pair,))
        self.pair = pair

    def read(self):
        left, right = self.pair.read_pair()
        return PairReading(left, right)

    def read_pair(self):
        return self.pair.read_pair()

    def close(self):
        close = getattr(self.pair, "close", None)
        if close is not None:
            close()


class Braitenberg2b:
    """Crossed excitatory two-sensor vehicle; feed it :class:`PairReading` values."""

    name = "braitenberg"

    def __init__(self, **settings):
        apply(self, SETTINGS, settings, "braitenberg")
        self.linear = 0.0
        self.angular = 0.0
        self.phase = 1
        self.action = 0
        self.reward = 0.0
        self.reset()

    @classmethod
    def build(cls, rng=None, motion=None, settings=None):
        """The registry's factory (no random source, no motion primitives)."""
        return cls(**dict(settings or {}))

    def reset(self):
        """Forget the previous reading and the brake's reference."""
        self.state = 2
        self._prev = None
        self._ref = None

    def act(self, reading):
        """One decision from a two-sensor reading (``.left``, ``.right``)."""
        left = getattr(reading, "left", None)
        right = getattr(reading, "right", None)
        if left is None or right is None:
            if not isinstance(reading, (tuple, list)) or len(reading) != 2:
                raise BadReading("reading %r has no .left/.right: Braitenberg 2b needs a "
                                 "two-sensor reading (wrap the sensor in PairSensor, or pass "
                                 "(left, right))" % (reading,))
            left, right = reading
        left = as_reading(left)
        right = as_reading(right)
        total = left + right
        if total > 0.0:
            diff = (left - right) / total  # n_L - n_R
        else:
            diff = 0.0
        w = 2.0 * self.speed * self.gain * diff / WHEEL_BASE_M
        mean = 0.5 * left + 0.5 * right
        if self._ref is None and mean > 0.0:
            self._ref = mean
        s = brake_share(self.brake, mean, self._ref)
        w = clip(w * s, MAX_ANGULAR_RAD_S)
        prev = self._prev
        self.state = 3 if (prev is not None and mean > prev) else 2
        self._prev = mean
        self.linear = self.speed * s
        self.angular = w

    def settings(self):
        """The controller's settings as a JSON-compatible dict."""
        return values(self, SETTINGS)

    def to_dict(self):
        """The checkpoint state: its settings, the last mean reading and the brake's
        reference (JSON-compatible)."""
        return {"format": 1, "controller": self.name, "settings": values(self, SETTINGS),
                "state": {"previous_reading": self._prev, "state": self.state,
                          "reference": self._ref}}

    @classmethod
    def from_dict(cls, d, rng=None, motion=None):
        """A controller restored from :meth:`to_dict`, every field checked (one line); a
        checkpoint of 0.1.0 (no brake, so no ``reference``) resumes as plain 2b."""
        names = tuple(s.name for s in SETTINGS)
        state = d.get("state") if isinstance(d, dict) else None
        old = d.get("settings") if isinstance(d, dict) else None
        legacy = isinstance(state, dict) and "reference" not in state \
            and isinstance(old, dict) and "brake" not in old
        if legacy:  # 0.1.0's layout: no brake, so the reference changes nothing; it is the
            # last positive reading, as a state the new layout can hold
            prev = state.get("previous_reading")
            positive = isinstance(prev, (int, float)) and not isinstance(prev, bool) \
                and prev > 0.0
            d = dict(d, state=dict(state, reference=prev if positive else None))
        settings, state = controller_state(d, cls.name, "Braitenberg2b.to_dict()", _STATE,
                                           names)
        prev, ref = state[0], state[2]
        if ref is not None and not ref > 0.0:
            raise BadParameter("%s state: reference=%r is invalid: expected null or a mean "
                               "reading > 0" % (cls.name, ref))
        if ref is None and prev is not None and prev > 0.0:
            raise BadParameter("%s state: reference=null with previous_reading=%r is "
                               "invalid: expected the run's first positive mean reading, "
                               "held once one was seen" % (cls.name, prev))
        c = cls(**settings)
        c._prev, c.state, c._ref = state
        return c
