"""What an environment is made of: its room, its modes and its clock, validated once.

:class:`EnvConfig` is shared by the single environment
(:class:`sim.envs.phototaxis.PhototaxisEnv`), the vector environment
(:class:`sim.envs.vector.PhototaxisVectorEnv`) and the several-robot one
(:mod:`sim.envs.swarm`), so the three read the same keyword arguments, build the
same spaces and draw starts the same way. Every bad argument is one
:class:`~minitaxis.errors.BadParameter` line naming the value and what was
expected.

The room (``room=`` or ``scenario=``, never both) is the one description of the
world (:mod:`sim.rooms`): ``room`` is a :class:`~sim.rooms.Room`, a room file
(TOML) or the name of a shipped room (``"random-starts"``,
``"heldout/corner"``); ``scenario`` one of the thesis's scenarios
(:data:`sim.scenarios.NAMES`, default ``"gaussian-orientation"``); ``settings``
the ``--param`` settings over either.
"""

import math
import os

from minitaxis.errors import BadParameter
from minitaxis.loop import DEFAULT_INTERVAL_S
from minitaxis.motion import Motion
from minitaxis.params import Params
from minitaxis.setting import as_integer, as_number
from sim import rooms, scenarios
from sim.batch import decision_times
from sim.engine import DEFAULT_DURATION_S
from sim.rooms import Room

__all__ = ["EnvConfig", "Uniforms", "OBS_MODES", "ACTION_MODES", "REWARDS", "DEFAULT_HISTORY",
           "OBS_BOUND", "MAX_HISTORY", "MAX_DURATION_S"]

OBS_MODES = ("thesis", "reading", "history")
ACTION_MODES = ("thesis", "phase", "velocity")
REWARDS = ("thesis", "sparse", "potential")
DEFAULT_SCENARIO = "gaussian-orientation"
DEFAULT_HISTORY = 8
MAX_HISTORY = 1024
MAX_DURATION_S = 1e6
OBS_BOUND = 8.0
"""Scaled readings in an observation are clipped to ``[-OBS_BOUND, OBS_BOUND]`` (eight times
the scale: only a reading far beyond the room's brightest ever meets it)."""


class Uniforms:
    """Uniform floats in [0, 1) from a numpy ``Generator``, drawn in blocks of :data:`BLOCK`.

    Callable (a zero-argument random source for :class:`~minitaxis.motion.Motion`, the
    switch and :meth:`sim.rooms.RandomStarts.draw`) and with ``random()`` (what
    :class:`sim.world.Normals` takes), so every random number of an episode comes from
    the environment's ``np_random``.
    """

    BLOCK = 256

    __slots__ = ("_gen", "_buf", "_i")

    def __init__(self, generator):
        self._gen = generator
        self._buf = ()
        self._i = 0

    def random(self) -> float:
        i = self._i
        if i >= len(self._buf):
            self._buf = self._gen.random(self.BLOCK).tolist()
            i = 0
        self._i = i + 1
        return self._buf[i]

    __call__ = random


def _choice(name, value, allowed):
    if not isinstance(value, str) or value not in allowed:
        raise BadParameter("%s=%r is invalid: expected one of %s" % (name, value,
                                                                    ", ".join(allowed)))
    return value


def _seconds(name, value, high):
    x = as_number(value)
    if x is None or not math.isfinite(x) or not 0.0 < x <= high:
        raise BadParameter("%s=%r is invalid: expected seconds, 0 < x <= %g" % (name, value, high))
    return x


def _settings(name, value):
    if value is None:
        return {}
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise BadParameter("%s=%r is invalid: expected a dict of setting names to values"
                           % (name, value))
    return dict(value)


def resolve_room(room=None, scenario=None, settings=None) -> Room:
    """The room an environment runs in (see the module docstring)."""
    settings = _settings("settings", settings)
    if room is not None and scenario is not None:
        raise BadParameter("room=%r and scenario=%r are both given: expected one of them"
                           % (room, scenario))
    if room is None:
        name = DEFAULT_SCENARIO if scenario is None else scenario
        if not isinstance(name, str) or name not in scenarios.NAMES:
            raise BadParameter("scenario=%r is invalid: expected one of %s"
                               % (name, ", ".join(scenarios.NAMES)))
        return scenarios.scenario(name, **settings)
    if isinstance(room, Room):
        if settings:
            raise BadParameter("settings=%r with a built Room: expected a room file or name "
                               "(settings are applied when a room is read)" % (settings,))
        return room
    if not isinstance(room, (str, os.PathLike)) or not os.fspath(room).strip():
        raise BadParameter("room=%r is invalid: expected a Room, a room file (TOML) or a "
                           "shipped room's name" % (room,))
    path = os.fspath(room)
    if not os.path.exists(path):
        shipped = rooms.shipped(path)
        if not os.path.isfile(shipped):
            raise BadParameter("room=%r is neither a file nor a shipped room: expected a "
                               "room file (TOML) or one of %s" % (room, ", ".join(shipped_names())))
        path = shipped
    return rooms.load(path, **settings)


def shipped_names():
    """The shipped rooms' names, as ``room=`` takes them (``heldout/...`` included)."""
    out = []
    for sub in ("", "heldout"):
        folder = os.path.join(rooms.ROOMS_DIR, sub)
        for f in sorted(os.listdir(folder)):
            if f.endswith(".toml"):
                out.append((sub + "/" if sub else "") + f[:-5])
    return out


class EnvConfig:
    """One environment's validated arguments (see the module docstring and
    :class:`sim.envs.phototaxis.PhototaxisEnv` for their meaning).

    Attributes: ``room``, ``obs``, ``action``, ``reward``, ``history``, ``duration_s``,
    ``interval_s``, ``times`` (the decision times, :func:`sim.batch.decision_times`),
    ``steps`` (their number: an episode's steps), ``start`` (None or an index),
    ``params`` (:class:`~minitaxis.params.Params`), ``motion_settings`` (validated by
    :class:`~minitaxis.motion.Motion`), ``reading_scale``, ``end_at_arrival``.
    """

    def __init__(self, room=None, scenario=None, settings=None, obs="thesis", action="thesis",
                 reward="thesis", history=DEFAULT_HISTORY, duration_s=DEFAULT_DURATION_S,
                 interval_s=DEFAULT_INTERVAL_S, start=None, learner=None, motion=None,
                 reading_scale=None, end_at_arrival=False):
        self.room = resolve_room(room, scenario, settings)
        self.obs = _choice("obs", obs, OBS_MODES)
        self.action = _choice("action", action, ACTION_MODES)
        self.reward = _choice("reward", reward, REWARDS)
        k = as_integer(history)
        if k is None or not 1 <= k <= MAX_HISTORY:
            raise BadParameter("history=%r is invalid: expected an integer 1 <= k <= %d"
                               % (history, MAX_HISTORY))
        self.history = k
        self.duration_s = _seconds("duration_s", duration_s, MAX_DURATION_S)
        self.interval_s = _seconds("interval_s", interval_s, self.duration_s)
        self.times = decision_times(self.duration_s, self.interval_s)
        self.steps = len(self.times)
        if start is not None:
            i = as_integer(start)
            if i is None or not 0 <= i < len(self.room.starts):
                raise BadParameter("start=%r is invalid: expected None (a start drawn each "
                                   "episode) or an index 0..%d of %s's starts"
                                   % (start, len(self.room.starts) - 1, self.room.name))
            start = i
        self.start = start
        self.params = Params(**_settings("learner", learner))
        self.motion_settings = _settings("motion", motion)
        Motion(None, **self.motion_settings)  # validated now
        if reading_scale is None:
            scale = self.room.field.max_reading
            if self.room.sensor_model.saturation is not None:
                scale = min(scale, self.room.sensor_model.saturation)
        else:
            scale = as_number(reading_scale)
            if scale is None or not math.isfinite(scale) or not scale > 0.0:
                raise BadParameter("reading_scale=%r is invalid: expected a reading > 0 (None: "
                                   "the room's brightest)" % (reading_scale,))
        self.reading_scale = float(scale)
        if not isinstance(end_at_arrival, bool):
            raise BadParameter("end_at_arrival=%r is invalid: expected True or False"
                               % (end_at_arrival,))
        self.end_at_arrival = end_at_arrival

    # -- spaces ------------------------------------------------------------------------
    @property
    def obs_size(self) -> int:
        """Length of a ``reading`` or ``history`` observation."""
        if self.obs == "reading":
            return 1
        return self.history + (2 if self.action == "velocity" else 1)

    def observation_space(self):
        """A new observation space (Discrete(4), or a float32 Box)."""
        import numpy as np
        from gymnasium import spaces

        if self.obs == "thesis":
            return spaces.Discrete(4)
        low = np.full(self.obs_size, -OBS_BOUND, dtype=np.float32)
        high = np.full(self.obs_size, OBS_BOUND, dtype=np.float32)
        if self.obs == "history":
            if self.action == "velocity":
                low[-2:], high[-2:] = -1.0, 1.0
            else:
                low[-1], high[-1] = 0.0, 1.0
        return spaces.Box(low, high, dtype=np.float32)

    def action_space(self):
        """A new action space (Discrete(2), or the float32 Box [-1, 1]^2 of (v, w))."""
        import numpy as np
        from gymnasium import spaces

        if self.action == "velocity":
            return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        return spaces.Discrete(2)

    # -- starts ------------------------------------------------------------------------
    def start_pose(self, uniform, options=None) -> tuple:
        """``((x, y, heading_deg), index)`` of an episode: ``options["pose"]`` or
        ``options["start"]`` (an index) when given, else the ``start`` argument, else a
        start drawn from ``uniform`` (one of the listed starts, uniformly; a room with
        random starts: :meth:`sim.rooms.RandomStarts.draw`); ``index`` the listed start's,
        or None."""
        room = self.room
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise BadParameter("options=%r is invalid: expected a dict (start, pose)" % (options,))
        for key in options:
            if key not in ("start", "pose"):
                raise BadParameter("unknown option %r: expected start (an index) or pose "
                                   "(x, y, heading_deg)" % (key,))
        if "pose" in options:
            return self._pose(options["pose"]), None
        index = self.start
        if "start" in options:
            index = as_integer(options["start"])
            if index is None or not 0 <= index < len(room.starts):
                raise BadParameter("start=%r is invalid: expected an index 0..%d of %s's starts"
                                   % (options["start"], len(room.starts) - 1, room.name))
        if room.random_starts:
            return room.starts.draw(uniform), None
        if index is None:
            index = min(int(uniform() * len(room.starts)), len(room.starts) - 1)
        return tuple(float(v) for v in room.starts[index]), index

    def _pose(self, pose):
        try:
            x, y, h = (as_number(v) for v in pose)
        except (TypeError, ValueError):
            x = None
        if x is None or y is None or h is None or not all(map(math.isfinite, (x, y, h))):
            raise BadParameter("pose=%r is invalid: expected (x m, y m, heading_deg), finite"
                               % (pose,))
        arena = self.room.arena
        if arena is not None:
            from minitaxis.robot import BODY_RADIUS_M as r

            if not (arena[0] + r <= x <= arena[2] - r and arena[1] + r <= y <= arena[3] - r):
                raise BadParameter("pose=%r is outside the arena %r for a body of radius %g m"
                                   % (pose, list(arena), r))
        return (x, y, h)
