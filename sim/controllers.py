"""Controllers by name: the one place a simulated run's controller is built.

========================== ================================================================
name                       what runs
========================== ================================================================
``learner``                the thesis's learner (``minitaxis.Learner``) and motion primitives
``learner:<variant>``      the learner with a reward-design variant of
                           :mod:`minitaxis.variants` (``active-penalty``, ``filter``,
                           ``decay``, ``stay-explore``)
``run-tumble``             :mod:`minitaxis.baselines.run_tumble`, the non-learning twin
``extremum-seeking``       :mod:`minitaxis.baselines.extremum`, at its own 0.1 s interval
``braitenberg``            :mod:`minitaxis.baselines.braitenberg` over two sensors
                           (:class:`sim.stereo.StereoModel`, 0.14 m out at +-45 deg),
                           at its own 0.5 s interval
``random-walk``            :mod:`minitaxis.baselines.random_walk`, the floor
========================== ================================================================

:func:`build` makes the controller from its name, settings and seed, on the
run's seeded streams (``minitaxis.seeding.stream(seed, name)``): the learner
draws from ``"learner"`` and the motion primitives from ``"motion"``; the
baselines that share the motion primitives draw their motion from the same
``"motion"`` stream (the random walk its switch from ``"learner"``).
:func:`sensor_model` is the sensor model a controller needs beyond the
scenario's single sensor (None for all but ``braitenberg``) and
:func:`decision_interval` the interval it runs at. Together with
:func:`sim.engine.simulate` these are everything a study (``sim``,
``compare``, a tuner) needs to run any controller.
"""

from typing import Any, Mapping, Optional

from minitaxis import variants
from minitaxis.baselines import NAMES as BASELINE_NAMES, NEEDS_PAIR, make as make_baseline
from minitaxis.errors import BadParameter
from minitaxis.learner import Learner
from minitaxis.loop import LearnerController
from minitaxis.motion import Motion
from minitaxis.params import Params
from minitaxis.seeding import stream

__all__ = ["CONTROLLERS", "LEARNER", "check_controller", "is_learner", "learner_settings",
           "build", "sensor_model", "decision_interval"]

LEARNER = "learner"
CONTROLLERS = (LEARNER,) + tuple("learner:" + v for v in variants.NAMES) + BASELINE_NAMES


def check_controller(name: str) -> str:
    """``name`` if it is a controller, else :class:`BadParameter` listing them."""
    if name not in CONTROLLERS:
        raise BadParameter("unknown controller %r: expected one of %s"
                           % (name, ", ".join(CONTROLLERS)))
    return name


def is_learner(name: str) -> bool:
    """Whether controller ``name`` is the learner or one of its variants."""
    return name.startswith(LEARNER)


def _with_variant(name, settings):
    out = {}
    if name.startswith("learner:"):
        out.update(variants.settings(name.split(":", 1)[1]))
    out.update(settings or {})
    return out


def learner_settings(name: str, settings: Optional[Mapping[str, Any]] = None) -> dict:
    """The Params settings of learner controller ``name``: defaults <- variant <- ``settings``
    (validated now, the message naming the bad value)."""
    out = _with_variant(name, settings)
    Params(**out)
    return out


def build(name: str, seed: int, learner_settings: Optional[Mapping[str, Any]] = None,
          motion_settings: Optional[Mapping[str, Any]] = None,
          baseline_settings: Optional[Mapping[str, Any]] = None):
    """Controller ``name`` for the run with ``seed``, on that run's seeded streams.

    ``learner_settings``: the :class:`~minitaxis.params.Params` settings of a
    learner controller, over its variant's own (``learner:filter`` is the
    filter variant whatever you pass; :func:`learner_settings` gives the merged
    settings, and passing those again changes nothing); ``motion_settings``: the
    motion primitives' (for the learner, run-tumble and random-walk);
    ``baseline_settings``: a baseline's own settings.
    """
    check_controller(name)
    motion = Motion(stream(seed, "motion").random, **dict(motion_settings or {}))
    if is_learner(name):
        params = Params(**_with_variant(name, learner_settings))
        learner = Learner(params, stream(seed, "learner").random)
        return LearnerController(learner, motion)
    return make_baseline(name, dict(baseline_settings or {}), rng=stream(seed, "learner").random,
                         motion=motion)


def sensor_model(name: str):
    """The sensor model controller ``name`` needs for :func:`sim.engine.simulate`:
    a :class:`sim.stereo.StereoModel` for a two-sensor baseline, else None."""
    check_controller(name)
    if name in NEEDS_PAIR:
        from sim.stereo import StereoModel

        return StereoModel()
    return None


def decision_interval(name: str, default: float,
                      baseline_settings: Optional[Mapping[str, Any]] = None) -> float:
    """The decision interval controller ``name`` runs at: a baseline's own when it has
    one (extremum-seeking, braitenberg), else ``default``."""
    check_controller(name)
    if is_learner(name):
        return default
    return getattr(make_baseline(name, dict(baseline_settings or {})), "interval", default)
