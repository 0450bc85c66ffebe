"""Two light sensors on the simulated robot: the two-sensor port (``read_pair``).

For :class:`minitaxis.baselines.braitenberg.Braitenberg2b`, the reference
with more sensing than the learner. The sensors sit ``offset`` m from the
robot's centre at ``+-angle`` from the heading (left is ``+angle``,
counter-clockwise), each looking along its own direction ``heading +-
angle``::

    left  = centre + offset * (cos(h + angle), sin(h + angle)), facing h + angle
    right = centre + offset * (cos(h - angle), sin(h - angle)), facing h - angle

Every field of :mod:`sim.fields` supports this (``sample(x, y, heading,
xi)`` at any point and direction): on a field without an orientation
factor the two readings differ by position, on the Gaussian with its
orientation factor also by direction. Each sensor is a
:class:`sim.world.SimSensor` over a rotated view of the world, so noise and
quantisation are exactly the single sensor's; each of the two draws its
normals (in blocks, :class:`sim.world.Normals`) from the one ``rng`` given.

Defaults: ``offset = SENSOR_OFFSET_M`` (0.14 m, the learner's front sensor)
and ``angle = 45 deg``: the sensors 0.2 m apart, within the Create 3's
0.15 m body radius.

A *sensor model* tells :func:`sim.engine.simulate` what the run's sensor port
is, beside the scenario's own single sensor: ``model.sensor(world, scenario,
front, rng) -> sensor port``, where ``front`` is the scenario's sensor (a
:class:`sim.world.SimSensor`) and ``rng`` a fresh copy of the run's world
stream. :class:`StereoModel` is the two-sensor one: its port reads the front
sensor and then the pair, and returns a :class:`StereoReading`, a float whose
value is the front sensor's reading (what the trace logs, as for every
controller) carrying the pair as ``.left`` and ``.right`` (what Braitenberg
2b steers by).
"""

import math

from minitaxis.baselines.braitenberg import PairSensor
from minitaxis.errors import BadParameter
from minitaxis.robot import SENSOR_OFFSET_M
from sim.world import SimSensor

__all__ = ["StereoSensor", "StereoModel", "StereoReading", "DEFAULT_ANGLE_RAD"]

DEFAULT_ANGLE_RAD = math.radians(45.0)  # each sensor's angle off the heading


class _TurnedView:
    """The world seen from a sensor turned ``turn`` rad: same centre, heading + turn."""

    __slots__ = ("world", "turn")

    def __init__(self, world, turn):
        self.world = world
        self.turn = turn

    @property
    def x(self):
        return self.world.x

    @property
    def y(self):
        return self.world.y

    @property
    def heading(self):
        return self.world.heading + self.turn


def _check_geometry(offset, angle):
    if isinstance(angle, bool) or not isinstance(angle, (int, float)) \
            or not 0.0 < angle <= math.pi / 2:
        raise BadParameter("angle=%r is invalid: expected radians in (0, pi/2]" % (angle,))
    if isinstance(offset, bool) or not isinstance(offset, (int, float)) or not offset > 0.0:
        raise BadParameter("offset=%r is invalid: expected metres > 0 (two sensors at the "
                           "centre would read the same)" % (offset,))


class StereoSensor:
    """Two sensors left and right of the heading; ``read_pair() -> (left, right)``.

    ``StereoSensor(world, field, offset=SENSOR_OFFSET_M, angle=DEFAULT_ANGLE_RAD,
    noise=0.0, quantum=0.0, rng=None, model=None)``; ``noise``, ``quantum`` and
    ``rng`` as for :class:`sim.world.SimSensor`, or a room's whole
    ``model`` (:class:`sim.sensor_model.SensorModel`, its mounting offset
    replaced by ``offset``) instead of ``noise`` and ``quantum``. :meth:`port`
    gives the ordinary sensor port (``read()`` returns a ``PairReading``) for
    :func:`minitaxis.run_loop`.
    """

    def __init__(self, world, field, offset=SENSOR_OFFSET_M, angle=DEFAULT_ANGLE_RAD,
                 noise=0.0, quantum=0.0, rng=None, model=None):
        _check_geometry(offset, angle)
        import random

        rng = random.Random(0) if rng is None else rng
        self.world = world
        self.field = field
        self.offset = float(offset)
        self.angle = float(angle)
        views = (_TurnedView(world, self.angle), _TurnedView(world, -self.angle))
        if model is None:
            self.left, self.right = (SimSensor(v, field, offset, noise, quantum, rng)
                                     for v in views)
        else:
            self.left, self.right = (model.port(v, field, rng, self.offset) for v in views)

    def read_pair(self):
        """``(left, right)``: one fresh reading from each sensor, left first."""
        return self.left.read(), self.right.read()

    def read(self):
        """The mean of the pair, for a single-sensor consumer."""
        left, right = self.read_pair()
        return 0.5 * left + 0.5 * right

    def port(self):
        """The sensor port for :func:`minitaxis.run_loop`: ``read()`` -> ``PairReading``."""
        return PairSensor(self)


class StereoReading(float):
    """The front sensor's reading (the float value) with the pair's: ``.left``, ``.right``."""

    __slots__ = ("left", "right")

    def __new__(cls, front, left, right):
        self = float.__new__(cls, front)
        self.left = float(left)
        self.right = float(right)
        return self


class _FrontAndPair:
    """Sensor port: the front sensor, then the pair; ``read()`` -> :class:`StereoReading`."""

    __slots__ = ("front", "pair")

    def __init__(self, front, pair):
        self.front = front
        self.pair = pair

    def read(self):
        front = self.front.read()
        left, right = self.pair.read_pair()
        return StereoReading(front, left, right)

    def read_pair(self):
        return self.pair.read_pair()


class StereoModel:
    """The two-sensor sensor model for :func:`sim.engine.simulate` (see the module docstring).

    ``StereoModel(offset=SENSOR_OFFSET_M, angle=DEFAULT_ANGLE_RAD)``: the pair's
    geometry; its noise and quantisation are the room's sensor model.
    """

    __slots__ = ("offset", "angle")

    def __init__(self, offset=SENSOR_OFFSET_M, angle=DEFAULT_ANGLE_RAD):
        _check_geometry(offset, angle)
        self.offset = float(offset)
        self.angle = float(angle)

    def sensor(self, world, scenario, front, rng):
        """The run's sensor port: ``front`` and a :class:`StereoSensor` drawing from ``rng``."""
        pair = StereoSensor(world, scenario.field, offset=self.offset, angle=self.angle,
                            rng=rng, model=scenario.sensor_model)
        return _FrontAndPair(front, pair)

    def __repr__(self):
        return "StereoModel(offset=%r, angle=%r)" % (self.offset, self.angle)
