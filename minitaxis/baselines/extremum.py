"""Extremum seeking for a unicycle with one sensor and no position.

Cochran and Krstic, 2009, "Nonholonomic source seeking with tuning of
angular velocity", IEEE Transactions on Automatic Control 54(4), 717-731:
the vehicle drives at a constant forward speed ``V`` and only its angular
velocity is tuned, from a sinusoidal dither demodulated by the high-passed
reading ``J``::

    v     = V
    Omega = a*omega*cos(omega*t) + c*xi*sin(omega*t)
    xi    = s/(s + h) [J]          (washout filter, corner h rad/s)

The dither term alone swings the heading by ``a*sin(omega*t)``; a sensor
that sits ahead of the centre (the measured-profile and lab fields) or a
reading that depends on the heading (the Gaussian's orientation factor)
turns that swing into a reading ripple in phase with ``sin(omega*t)``, whose
demodulation ``xi*sin(omega*t)`` averages to ``(a/2) dJ/dheading``: with
``c > 0`` the mean heading turns up the gradient. With a sensor at the
centre and no orientation factor the ripple comes from the position only
and is in phase with ``cos(omega*t)``; the washout's phase lead still gives a
(weaker) climb, strongest for ``h`` near ``omega``.

Discretisation at the decision interval ``dt`` (``k`` decisions taken,
``t_k = k*dt``; the command is held for ``dt``):

* washout (exact for a held input): ``xi_k = J_k - eta_k``,
  ``eta_{k+1} = eta_k + (1 - exp(-h*dt)) * (J_k - eta_k)``, ``eta_0 = J_0``
  (no start-up transient);
* dither: its mean over the held interval,
  ``a*(sin(omega*t_{k+1}) - sin(omega*t_k))/dt``, so the heading swing at
  the sample instants is exactly ``a*sin(omega*t_k)``; it tends to
  ``a*omega*cos(omega*t_k)`` as ``dt -> 0``;
* demodulation: ``c * xi_k * sin(omega*t_k)``;
* ``Omega`` is clipped to the Create 3 limit (:mod:`minitaxis.robot`).

The decision interval limits the dither: ``omega*dt`` must stay well below
pi (Nyquist) for the ripple to be seen, so this controller has its own
interval (:attr:`interval`, default 0.1 s, the Create 3 accepts cmd_vel at
that rate) and the harness must run it at that interval.

One deviation, on by default (``relative = 1``): ``xi`` is divided by the
low-passed level ``|eta_k|`` (not below ``level_floor``), i.e. the law acts on
the relative ripple, as if ``J`` were ``ln J``. The fields' units differ by
orders of magnitude (a Gaussian of peak 40, lux, raw counts) and a gain in
reading units cannot suit them all; ``relative = 0`` is the paper's law.

=============== ======= ======= =================================================
setting         default unit    meaning
=============== ======= ======= =================================================
``speed``       0.25    m/s     V, constant forward speed
``amplitude``   0.9     rad     a, heading dither amplitude
``frequency``   1.5     rad/s   omega, dither frequency (period 4.2 s)
``gain``        30.0    rad/s   c, demodulation gain (per unit of relative
                                ripple with ``relative = 1``)
``washout``     3.0     rad/s   h, washout corner frequency
``interval``    0.1     s       dt, this controller's decision interval
``relative``    1       -       1: demodulate ``xi/|eta|``; 0: ``xi`` (paper)
``level_floor`` 1e-9    reading smallest ``|eta|`` divided by
=============== ======= ======= =================================================

The defaults were chosen by measurement on the four thesis scenarios (a grid
over ``a``, ``omega``, ``c``, ``h`` and ``V``, 10 runs per scenario, scored
by arrivals, crossings and retention; ``docs/study.md``), within the
Create 3 limits: ``a*omega = 1.35 rad/s <= 1.9``. ``h = 3 rad/s`` is above
``omega``: the washout's phase lead is what lets it climb with a centre
sensor and no orientation factor (``gaussian-position``). At the learner's
0.5 s interval (``omega*dt = 0.75``) it still climbs the fields read ahead of
the centre but no longer the position-only Gaussian.

Logged attributes: ``phase`` always 1 (it always drives); ``state = 2 + r``
with ``r = 1`` if the reading rose; ``action`` always 0; ``reward`` always
0.0; ``xi`` the (relative) washed-out reading of the last decision.
"""

import math

from minitaxis.errors import BadParameter
from minitaxis.learner import as_reading
from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S, clip
from minitaxis.setting import Setting, apply, values
from minitaxis.statecheck import CHOICE, COUNT, NUMBER, READING, controller_state

SETTINGS = (
    Setting("speed", 0.25, 0.0, MAX_LINEAR_M_S, "m/s", "V, constant forward speed"),
    Setting("amplitude", 0.9, 0.0, math.pi, "rad", "a, heading dither amplitude"),
    Setting("frequency", 1.5, 0.0, 100.0, "rad/s", "omega, dither frequency"),
    Setting("gain", 30.0, -1e6, 1e6, "rad/s", "c, demodulation gain (per unit of relative "
            "ripple with relative = 1)"),
    Setting("washout", 3.0, 0.0, 100.0, "rad/s", "h, washout corner frequency"),
    Setting("interval", 0.1, 1e-3, 10.0, "s", "dt, this controller's own decision interval"),
    Setting("relative", 1, 0, 1, "(0 or 1)", "1: demodulate xi/|eta|; 0: xi (the paper's law)"),
    Setting("level_floor", 1e-9, 1e-300, 1e300, "(reading units)", "smallest |eta| divided by"),
)
_STATE = (("k", COUNT, None), ("eta", READING, None), ("previous_reading", READING, None),
          ("xi", NUMBER, None), ("state", CHOICE, (2, 3)))

# Search space of ``minitaxis tune``: ``(name, low, high, scale)``. The interval stays at
# 0.1 s (the dither needs it; see above); the speed within the Create 3 limit, the
# angular command clipped to it as always.
SPACE = (
    ("speed", 0.05, MAX_LINEAR_M_S, "linear"),
    ("amplitude", 0.1, 1.5, "linear"),
    ("frequency", 0.3, 4.0, "log"),
    ("gain", 1.0, 300.0, "log"),
    ("washout", 0.1, 10.0, "log"),
)


class ExtremumSeeking:
    """Cochran and Krstic (2009) source seeking; see the module docstring.

    ``ExtremumSeeking(**settings)``; run it at :attr:`interval`.
    """

    name = "extremum-seeking"

    def __init__(self, **settings):
        apply(self, SETTINGS, settings, "extremum-seeking")
        if self.relative not in (0.0, 1.0):
            raise BadParameter("relative=%r is invalid: expected 0 or 1" % (self.relative,))
        self._alpha = 1.0 - math.exp(-self.washout * self.interval)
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
        """Back to ``t = 0``: dither phase zero, the washout re-primed."""
        self.state = 2
        self.xi = 0.0
        self._k = 0
        self._eta = None
        self._prev = None

    def act(self, reading):
        """One decision at ``t_k = k*interval``: washout, dither, demodulation."""
        x = as_reading(reading)
        eta = x if self._eta is None else self._eta
        xi = x - eta
        if self.relative == 1.0:
            level = abs(eta)
            xi = xi / (level if level > self.level_floor else self.level_floor)
        self._eta = eta + self._alpha * (x - eta)
        w, dt = self.frequency, self.interval
        t = self._k * dt
        s_now = math.sin(w * t)
        dither = self.amplitude * (math.sin(w * (t + dt)) - s_now) / dt
        omega = dither + self.gain * xi * s_now
        omega = clip(omega, MAX_ANGULAR_RAD_S)
        prev = self._prev
        self.state = 3 if (prev is not None and x > prev) else 2
        self._prev = x
        self.xi = xi
        self._k += 1
        self.linear = self.speed
        self.angular = omega

    def settings(self):
        """The controller's settings as a JSON-compatible dict."""
        return values(self, SETTINGS)

    def to_dict(self):
        """The checkpoint state: its settings, the dither's decision count ``k``, the
        washout's level ``eta`` and the last reading (JSON-compatible)."""
        return {"format": 1, "controller": self.name, "settings": values(self, SETTINGS),
                "state": {"k": self._k, "eta": self._eta, "previous_reading": self._prev,
                          "xi": self.xi, "state": self.state}}

    @classmethod
    def from_dict(cls, d, rng=None, motion=None):
        """A controller restored from :meth:`to_dict`, every field checked (one line)."""
        names = tuple(s.name for s in SETTINGS)
        settings, state = controller_state(d, cls.name, "ExtremumSeeking.to_dict()", _STATE,
                                           names)
        c = cls(**settings)
        k, eta, prev, xi, s = state
        if (eta is None) != (k == 0) or (prev is None) != (k == 0):
            raise BadParameter("extremum-seeking state: eta=%r, previous_reading=%r with k=%d: "
                               "expected both null exactly when k == 0" % (eta, prev, k))
        c._k, c._eta, c._prev, c.xi, c.state = k, eta, prev, xi, s
        return c
