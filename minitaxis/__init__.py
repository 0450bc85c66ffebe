"""minitaxis: find the peak of a scalar field with one sensor and a four-state Q-learner.

The core (this package) is standard library only and runs under MicroPython:
:class:`Params`, :class:`Learner` (floats), :class:`IntLearner` (the same rule
in small-int fixed point, for microcontrollers), :class:`Motion`,
:class:`IntRunTumble` and :class:`IntMotion` (run-and-tumble in integers, for
microcontrollers; loaded on first use, so a board that runs only the learner
neither holds ``intruntumble.py`` nor spends heap on it),
:func:`run_loop` and the ports it drives. Every controller a command can run
is one entry of :mod:`minitaxis.controllers`; every setting one
:class:`minitaxis.setting.Setting`. Hardware adapters live in ``hal``, the
simulator in ``sim``.
"""

from minitaxis.errors import (BadParameter, BadReading, MinitaxisError, SensorError)
from minitaxis.params import Params
from minitaxis.learner import Learner
from minitaxis.intlearner import IntLearner
from minitaxis.motion import Motion
from minitaxis.loop import DEFAULT_INTERVAL_S, LearnerController, run_loop

__version__ = "0.1.0"
__all__ = ["Params", "Learner", "IntLearner", "IntRunTumble", "IntMotion", "Motion", "LearnerController", "run_loop", "DEFAULT_INTERVAL_S",
           "MinitaxisError", "BadParameter", "BadReading", "SensorError"]


_LAZY = ("IntRunTumble", "IntMotion")


def __getattr__(name):
    """``minitaxis.IntRunTumble`` and ``minitaxis.IntMotion``, imported on first use."""
    if name in _LAZY:
        import minitaxis.intruntumble

        return getattr(minitaxis.intruntumble, name)
    raise AttributeError("module 'minitaxis' has no attribute %r" % (name,))
