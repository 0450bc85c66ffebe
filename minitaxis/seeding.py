"""Independent, named random streams from one master seed.

The learner, the motion primitives and the simulated world each draw from a
stream of their own, so changing one (say, the field's noise) never shifts
another (the learner's three draws per decision). ``"start"`` is a simulated
room's random start pose (the same for every engine), ``"tune-start"`` a tuning
run's (``sim.tune.starts``: never an evaluation's start).
"""

import random

STREAMS = ("learner", "motion", "world", "start", "tune-start")


def stream(seed, name):
    """A ``random.Random`` for stream ``name`` of master ``seed`` (an int)."""
    if name not in STREAMS:
        raise ValueError("unknown stream %r: expected one of %s" % (name, ", ".join(STREAMS)))
    return random.Random("minitaxis/%d/%s" % (seed, name))
