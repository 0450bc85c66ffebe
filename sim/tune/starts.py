"""Where tuning runs start: random poses that are never an evaluation's.

``minitaxis tune`` (``--starts random``, the default) starts every run of a
trial from a pose drawn from the run's seed on the stream ``"tune-start"``
(:mod:`minitaxis.seeding`), never on the ``"start"`` stream that ``sim``,
``compare`` and the held-out suite draw a room's random starts from: whatever
seeds tuning and evaluation use, a tuning run never starts where an evaluation
run does. Where a room draws (:func:`ring`):

- a room with random starts: its own ring (``[starts]`` ``min_distance`` to
  ``max_distance`` from the target, inside the arena);
- a room with listed poses (the thesis's scenarios): the ring from half the
  nearest listed start's distance to the target out to the farthest's,
  inside the arena (the body's radius off its walls), as many start slots as
  poses; the heading is uniform.
"""

import dataclasses
import math

from minitaxis import seeding
from sim.rooms import RandomStarts, _box

__all__ = ["STREAM", "NEAR_FACTOR", "ring", "pose", "place"]

STREAM = "tune-start"
NEAR_FACTOR = 0.5
"""A room with listed starts tunes from this share of the nearest one's distance outwards."""


def ring(room):
    """The :class:`~sim.rooms.RandomStarts` tuning draws ``room``'s starts from (module
    docstring)."""
    if room.random_starts:
        return room.starts
    tx, ty = room.peak
    dists = [math.hypot(x - tx, y - ty) for x, y, _ in room.starts]
    far = max(dists)
    return RandomStarts(len(room.starts), NEAR_FACTOR * min(dists), max(far, 1e-9), room.peak,
                        None if room.arena is None else _box(room.arena))


def pose(room, seed):
    """``(x, y, heading_deg)`` of the tuning run with ``seed`` in ``room``."""
    return _draw(ring(room), seed)


def _draw(starts, seed):
    return starts.draw(seeding.stream(seed, STREAM).random)


def place(jobs, rooms):
    """``jobs`` (:class:`~sim.engine.Job`) each with its tuning start (``start`` and
    ``heading_deg`` set from :func:`pose` of its seed); ``rooms``: ``{name: Room}``."""
    rings = {}
    out = []
    for job in jobs:
        r = rings.get(job.scenario)
        if r is None:
            r = rings[job.scenario] = ring(rooms[job.scenario])
        x, y, h = _draw(r, job.seed)
        out.append(dataclasses.replace(job, start=(x, y), heading_deg=h))
    return out
