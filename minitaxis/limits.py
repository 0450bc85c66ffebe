"""The bounds of time and size settings: one validator each, behind every way in.

============================ =================================== ====================
setting                      valid                               why
============================ =================================== ====================
decision interval            0.001 <= x <= 86400 s               a decision a
(:func:`interval`)                                               millisecond is beyond
                                                                 any sensor or drive;
                                                                 more than a day is no
                                                                 run (and no sleep)
decisions of a run           duration / interval <= 10**7        a simulated run's rows
(:func:`duration`,                                               are held in memory
:func:`steps`)
timeouts, waits, ages        0 < x <= 86400 s                    a day: beyond that a
(:func:`timeout`)                                                wait is a hang
a time read back from a      0 <= t <= 10**7 * 86400 s           what any run could
file (:func:`elapsed`)                                           have reached
============================ =================================== ====================

Every way a value comes in goes through these: the command line, TOML files
(``--config``, presets), ``tune --space`` ranges (both ends), the Python API
(:func:`minitaxis.run_loop`, :class:`sim.engine.Job`), checkpoints, journals
and the files other commands wrote. Each check is
:func:`minitaxis.setting.check_number` with these bounds (the interval's is its
:class:`~minitaxis.setting.Setting` record in :mod:`minitaxis.loop`), so a refusal is one
:class:`~minitaxis.errors.BadParameter` line naming the setting, the value
(cut to a readable length) and the range. The interval's bounds are
:mod:`minitaxis.loop`'s (``MIN_INTERVAL_S``, ``MAX_INTERVAL_S``), which
:func:`~minitaxis.run_loop` checks on a board too; this module is CPython's.
"""

from minitaxis.errors import BadParameter
from minitaxis.loop import MAX_INTERVAL_S, MIN_INTERVAL_S  # the loop's own (a board file)
from minitaxis.loop import SETTINGS as _LOOP_SETTINGS
from minitaxis.setting import as_integer, check_number

MAX_TIMEOUT_S = 86400.0
"""The longest timeout, wait or age any option takes, s (a day)."""
MAX_DECISIONS = 10 ** 7
"""The most decisions (``duration / interval``, or ``--steps``) one run takes."""
MAX_ELAPSED_S = MAX_DECISIONS * MAX_INTERVAL_S
"""The latest time a run's record can hold, s: the most decisions at the longest interval."""

MAX_POSITION_M = 1.0e6
"""The largest coordinate a pose may hold, m (1000 km: far beyond any room, far below where
distances lose their metres): odometry from the robot and poses read back from a log."""
MAX_TRACE_BYTES = 1 << 28
"""The largest trace (a run's log or journal, a simulated run's trace) read back, bytes
(256 MiB: about 3 million decisions, 50 days at the default 1.5 s)."""

INTERVAL_RANGE = _LOOP_SETTINGS[0].expected
TIMEOUT_RANGE = "seconds, 0 < x <= %g (a day)" % MAX_TIMEOUT_S


INTERVAL = _LOOP_SETTINGS[0]  # the interval's Setting record (minitaxis.loop)


def interval(value, name="interval"):
    """``value`` as a decision interval in seconds, or BadParameter (one line): the interval
    Setting's own check, under ``name``."""
    if name == INTERVAL.name:
        return INTERVAL.check(value)
    return check_number(name, value, INTERVAL.low, INTERVAL.high, expected=INTERVAL.expected)


def timeout(value, name="timeout"):
    """``value`` as a timeout, wait or age in seconds (0 < x <= a day), or BadParameter."""
    return check_number(name, value, 0.0, MAX_TIMEOUT_S, low_open=True, expected=TIMEOUT_RANGE)


def duration(value, interval_s, name="duration", zero_ok=False):
    """``value`` as a run's duration in seconds (> 0, or >= 0 with ``zero_ok``) of at most
    :data:`MAX_DECISIONS` decisions at ``interval_s`` (already checked), or BadParameter."""
    seconds = check_number(name, value, 0.0, None, low_open=not zero_ok,
                           expected="seconds >= 0" if zero_ok else "seconds > 0")
    if seconds / interval_s > MAX_DECISIONS:
        raise BadParameter("%s=%g s at interval=%g s is %.3g decisions a run: expected at most "
                           "%d (a shorter duration or a longer interval)"
                           % (name, seconds, interval_s, seconds / interval_s, MAX_DECISIONS))
    return seconds


def steps(value, name="steps"):
    """``value`` as a number of decisions, 1..:data:`MAX_DECISIONS`, or BadParameter."""
    n = as_integer(value)
    if n is None or not 1 <= n <= MAX_DECISIONS:
        text = repr(value)
        raise BadParameter("%s=%s is invalid: expected decisions, an integer 1 <= n <= %d"
                           % (name, text if len(text) <= 40 else text[:20] + "...", MAX_DECISIONS))
    return n


def elapsed(value, name="t"):
    """``value`` as a time a run's record holds (s since its start), or BadParameter."""
    return check_number(name, value, 0.0, MAX_ELAPSED_S,
                        expected="seconds, 0 <= t <= %g" % MAX_ELAPSED_S)
