"""The board clock (ports.TicksClock): integer milliseconds, right across the ticks wrap."""

import random

import pytest

from minitaxis.ports import TicksClock

PERIOD = 1 << 30  # MicroPython's ticks_ms period on every port


class FakeTicks:
    """ticks_ms that wraps at ``period``, and MicroPython's ticks_diff (signed, modular)."""

    def __init__(self, start, period=PERIOD):
        self.t = start
        self.period = period

    def ticks_ms(self):
        return self.t % self.period

    def ticks_diff(self, a, b):
        half = self.period // 2
        return ((a - b + half) % self.period) - half


@pytest.mark.parametrize("start", [0, PERIOD - 1, PERIOD - 1000, PERIOD // 2])
def test_time_is_exact_across_the_wrap(start):
    fake = FakeTicks(start)
    clock = TicksClock(fake.ticks_ms, fake.ticks_diff)
    rnd = random.Random(start)
    elapsed = 0
    for _ in range(2000):
        step = rnd.choice((0, 1, 999, 1500, PERIOD // 4, PERIOD // 2 - 1))
        fake.t += step
        elapsed += step
        assert clock.now_ms() == elapsed
    assert elapsed > 10 * PERIOD  # wrapped many times
    assert type(clock.now_ms()) is int
    assert clock.now() == elapsed / 1000.0


def test_the_naive_clock_would_be_wrong():
    """What the clock replaces: ticks_diff(now, start) from a fixed start goes wrong
    after half a period."""
    fake = FakeTicks(PERIOD - 10)
    start = fake.ticks_ms()
    clock = TicksClock(fake.ticks_ms, fake.ticks_diff)
    for _ in range(3):
        fake.t += PERIOD // 4
        clock.now_ms()
    assert clock.now_ms() == 3 * (PERIOD // 4)
    assert fake.ticks_diff(fake.ticks_ms(), start) != 3 * (PERIOD // 4)


def test_sleep_until_waits_in_whole_milliseconds(monkeypatch):
    import time

    slept = []
    fake = FakeTicks(0)
    monkeypatch.setattr(time, "sleep", lambda s: (slept.append(s), setattr(fake, "t",
                                                                           fake.t + int(s * 1000))))
    clock = TicksClock(fake.ticks_ms, fake.ticks_diff)
    clock.sleep_until(0.25)
    assert slept == [0.25] and clock.now_ms() == 250
    clock.sleep_until(0.1)  # in the past: no sleep
    assert slept == [0.25]
