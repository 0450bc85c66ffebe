"""What tuning never shares with an evaluation: the held-out suite's rooms.

``tools/heldout.py`` evaluates every controller in the rooms of :data:`HELDOUT_DIR`;
no tuning runs in one of them (``minitaxis tune --room``, the tuning suite's ``rooms``,
the :mod:`sim.tune` API: :func:`check_tuning_room`), whatever it is called or wherever
the file lies: a room is held out when its file is under a ``heldout`` directory (links
resolved), its name starts ``heldout-``, or its world (lamps, sensor, arena) is a
held-out room's. (The seeds: :func:`sim.tune.objective.check_seed`.)
"""

import functools
import os

from minitaxis.errors import BadParameter

__all__ = ["HELDOUT_PREFIX", "HELDOUT_DIR", "heldout_rooms", "heldout_match", "is_heldout",
           "check_tuning_room"]

HELDOUT_PREFIX = "heldout-"
HELDOUT_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data",
                           "rooms", "heldout")
"""The held-out suite's rooms (``tools/heldout.py`` evaluates every controller in them)."""


def heldout_rooms():
    """The held-out suite's room files (:data:`HELDOUT_DIR`), sorted."""
    return sorted(os.path.join(HELDOUT_DIR, n) for n in os.listdir(HELDOUT_DIR)
                  if n.endswith(".toml"))


def _world(room):
    """What a room is, whatever it is called and wherever it starts: its lamps, sensor and
    arena (:meth:`sim.rooms.Room.to_dict` less its name, description, starts and zones)."""
    d = room.to_dict()
    return repr((d["lamp"], d["sensor"], d.get("arena")))


def heldout_match(path, room):
    """Which held-out room ``room`` (loaded from ``path``) is, in a few words
    (``heldout/corner.toml``, ``a copy of heldout/corner.toml``), or None: a file under a
    ``heldout`` directory (links resolved), a name ``heldout-*``, or the world (lamps,
    sensor, arena) of a room of :data:`HELDOUT_DIR` under another name or file."""
    parts = os.path.realpath(path).split(os.sep)
    if "heldout" in parts[:-1]:
        return "/".join(parts[-2:])
    if room.name.startswith(HELDOUT_PREFIX):
        return "named %r" % room.name
    world = _world(room)
    for p, held in _heldout_worlds():
        if held == world:
            return "a copy of heldout/%s" % os.path.basename(p)
    return None


@functools.lru_cache(maxsize=1)
def _heldout_worlds():
    """``((path, world), ...)`` of the held-out rooms, read once a process (every trial's
    check compares with them; the package's files do not change under it)."""
    from sim import rooms as rooms_mod

    return tuple((p, _world(rooms_mod.load(p))) for p in heldout_rooms())


def is_heldout(path, room):
    """Whether ``room`` (loaded from ``path``) belongs to the held-out suite
    (:func:`heldout_match`)."""
    return heldout_match(path, room) is not None


def check_tuning_room(path, name="room"):
    """:class:`BadParameter` (one line naming the file and the held-out room) when the room
    file ``path`` belongs to the held-out suite (:func:`heldout_match`): tuning never runs
    in a room the held-out suite evaluates in. ``name``: how the message names the file
    (``--room``, ``room``). A bad file is its own one line (:func:`sim.rooms.load`)."""
    from sim import rooms as rooms_mod

    why = heldout_match(path, rooms_mod.load(path))
    if why is not None:
        raise BadParameter("%s%s%r is a held-out room (%s): the held-out suite "
                           "(tools/heldout.py) shares no room with tuning: expected a room of "
                           "your own or of sim/data/rooms/tuning/"
                           % (name, " " if name.startswith("-") else "=", path, why))
