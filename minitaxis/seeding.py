"""Independent, named random streams from one master seed.

The learner, the motion primitives and the simulated world each draw from a
stream of their own, so changing one (say, the field's noise) never shifts
another (the learner's three draws per decision). ``"start"`` is a simulated
room's random start pose (the same for every engine); ``"tune-start"`` a tuning
run's (``sim.tune.starts``: never an evaluation's start); ``"comm"`` the
simulated network's losses (several robots, :mod:`sim.comm`).

Several robots in one run (:mod:`sim.swarm`): robot 0 draws from the run's
own streams, so a one-robot swarm is the single-robot run, draw for draw;
robot ``k > 0`` from streams of its own (:func:`robot_stream`).
"""

import random

STREAMS = ("learner", "motion", "world", "start", "comm", "tune-start")


def stream(seed, name):
    """A ``random.Random`` for stream ``name`` of master ``seed`` (an int)."""
    if name not in STREAMS:
        raise ValueError("unknown stream %r: expected one of %s" % (name, ", ".join(STREAMS)))
    return random.Random("minitaxis/%d/%s" % (seed, name))


def robot_stream(seed, name, robot):
    """Stream ``name`` of robot ``robot`` (0-based) in the run with master ``seed``: robot 0's
    is :func:`stream` itself, robot ``k``'s ``"minitaxis/SEED/NAME/robotK"``."""
    if robot == 0:
        return stream(seed, name)
    if name not in STREAMS:
        raise ValueError("unknown stream %r: expected one of %s" % (name, ", ".join(STREAMS)))
    if isinstance(robot, bool) or not isinstance(robot, int) or robot < 0:
        raise ValueError("robot %r is invalid: expected an index >= 0" % (robot,))
    return random.Random("minitaxis/%d/%s/robot%d" % (seed, name, robot))
