"""A registry controller on a simulated run: its seeded streams and the sensor model it needs.

Which controllers exist and how each is built is the registry's
(:mod:`minitaxis.controllers`); this module puts one on a run. :func:`build`
makes the controller from its name, its own settings and the run's seed, on the
run's seeded streams (``minitaxis.seeding.stream(seed, name)``): the
controller's own random source is the ``"learner"`` stream (the learner's three
uniforms per decision, the random walk's switch) and the motion primitives draw
from ``"motion"``. :func:`sensor_model` is the sensor model a controller needs
beyond the scenario's single sensor (two sensors,
:class:`sim.stereo.StereoModel`, 0.14 m out at +-45 deg, for a controller that
reads two). Together with :func:`sim.engine.simulate` these are everything a
study (``sim``, ``compare``, a tuner) needs to run any controller.
"""

from typing import Any, Mapping, Optional

from minitaxis import controllers as registry
from minitaxis.motion import Motion
from minitaxis.seeding import stream

__all__ = ["build", "sensor_model"]


def build(name: str, seed: int, settings: Optional[Mapping[str, Any]] = None,
          motion_settings: Optional[Mapping[str, Any]] = None):
    """Controller ``name`` for the run with ``seed``, on that run's seeded streams.

    ``settings``: the controller's own settings, over its variant's
    (``learner:filter`` is the filter variant whatever you pass); ``motion_settings``:
    the motion primitives' (checked, and used by the controllers that drive them).
    """
    entry = registry.get(name)
    motion = Motion(stream(seed, "motion").random, **dict(motion_settings or {}))
    return entry.build(stream(seed, "learner").random, motion, settings)


def sensor_model(name: str):
    """The sensor model controller ``name`` needs for :func:`sim.engine.simulate`: a
    :class:`sim.stereo.StereoModel` for one that reads two sensors, else None."""
    if registry.get(name).sensors == 2:
        from sim.stereo import StereoModel

        return StereoModel()
    return None
