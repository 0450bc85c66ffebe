"""The ports: what the core needs from the world, and nothing more.

Adapters (``hal/`` for hardware, ``sim/`` for the simulator) implement these;
the core never imports them. Any object with the right methods will do: the
classes below document the contract and give a base to inherit from, like
gpiozero's pin factories.

========== ============================================ ===========================
port       methods                                      notes
========== ============================================ ===========================
sensor     ``read() -> float``                          one fresh reading, any unit;
                                                        raises ``SensorError``
drive      ``command(linear_m_s, angular_rad_s)``,      ``stop()`` must be safe to
           ``stop()``                                   call at any time, repeatedly
clock      ``now() -> float`` (monotonic seconds),      the simulator's clock
           ``sleep_until(t)``                           advances the world instead;
                                                        a board's: ``TicksClock``
pose       ``pose() -> (x_m, y_m, heading_rad)``        optional; logging/metrics
                                                        only, never the learner
hazards    ``hazard() -> str or None``                  optional; a name ("bump",
                                                        "cliff", ...) while the
                                                        run must pause
========== ============================================ ===========================
"""

import time


class Sensor:
    """A source of scalar readings: ``read()`` returns one fresh float."""

    def read(self):
        raise NotImplementedError

    def close(self):
        """Release the underlying port; the default holds nothing."""


class Drive:
    """Something that moves: ``command(v, w)`` in m/s and rad/s, ``stop()``."""

    def command(self, linear_m_s, angular_rad_s):
        raise NotImplementedError

    def stop(self):
        raise NotImplementedError

    def close(self):
        """Release the underlying port; the default holds nothing."""


class Clock:
    """Monotonic time: ``now()`` in seconds and ``sleep_until(t)``."""

    def now(self):
        raise NotImplementedError

    def sleep_until(self, t):
        raise NotImplementedError


class TicksClock(Clock):
    """A board's clock: integer milliseconds accumulated from successive ``ticks_diff`` calls.

    ``TicksClock(ticks_ms=None, ticks_diff=None)`` (default: ``time.ticks_ms``
    and ``time.ticks_diff``). Each :meth:`now_ms` adds
    ``ticks_diff(ticks_ms(), last)`` to a running total, so the time stays
    right across the wrap of the ticks counter (every 2**30 ms, about 12.4
    days, on MicroPython; ``ticks_diff`` is right for calls less than half a
    period, about 6.2 days, apart: call it at least that often, as any
    control loop does). The total is an int and so exact at any age (past
    2**30 ms it becomes a long int on a 32-bit port); :meth:`now` gives
    seconds as a float (on a single-precision port a float holds whole
    milliseconds only up to 2**24 ms, about 4.7 h: use :meth:`now_ms` for
    intervals on such a board).
    """

    __slots__ = ("_ticks_ms", "_ticks_diff", "_last", "_ms")

    def __init__(self, ticks_ms=None, ticks_diff=None):
        self._ticks_ms = time.ticks_ms if ticks_ms is None else ticks_ms
        self._ticks_diff = time.ticks_diff if ticks_diff is None else ticks_diff
        self._last = self._ticks_ms()
        self._ms = 0

    def now_ms(self):
        """Milliseconds since the clock was made, an int (monotonic, wrap-safe)."""
        now = self._ticks_ms()
        self._ms += self._ticks_diff(now, self._last)
        self._last = now
        return self._ms

    def now(self):
        return self.now_ms() / 1000.0

    def sleep_until(self, t):
        delay_ms = int((t - self.now()) * 1000.0)
        if delay_ms > 0:
            if hasattr(time, "sleep_ms"):
                time.sleep_ms(delay_ms)
            else:
                time.sleep(delay_ms / 1000.0)


def _monotonic():
    # MicroPython's unix port lacks time.monotonic; its ticks_ms, accumulated
    # wrap-safely, is the equivalent.
    if hasattr(time, "monotonic"):
        return time.monotonic
    return TicksClock().now


class MonotonicClock(Clock):
    """Wall-clock time for a real robot: ``time.monotonic`` and ``time.sleep``
    (on MicroPython: a :class:`TicksClock`)."""

    def __init__(self):
        self._now = _monotonic()

    def now(self):
        return self._now()

    def sleep_until(self, t):
        delay = t - self._now()
        if delay > 0:
            time.sleep(delay)


class ManualClock(Clock):
    """An in-memory clock for replays and tests: ``sleep_until`` jumps to that time.

    ``run_loop`` with this clock runs as fast as the ports allow; allocation-free.
    """

    __slots__ = ("t",)

    def __init__(self, t=0.0):
        self.t = t

    def now(self):
        return self.t

    def sleep_until(self, t):
        if t > self.t:
            self.t = t


class NullDrive(Drive):
    """A drive that moves nothing and remembers the last command (bench mode)."""

    def __init__(self):
        self.linear = 0.0
        self.angular = 0.0
        self.commands = 0
        self.stops = 0

    def command(self, linear_m_s, angular_rad_s):
        self.linear = linear_m_s
        self.angular = angular_rad_s
        self.commands += 1

    def stop(self):
        self.linear = 0.0
        self.angular = 0.0
        self.stops += 1
