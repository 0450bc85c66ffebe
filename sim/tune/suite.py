"""The tuning suite: the rooms, objective and budget ``tools/tune_all.py`` tunes every controller
with, as a TOML file (``sim/data/tuning-suite.toml`` ships the protocol's).

================= ======================================================================
key               meaning (default)
================= ======================================================================
``rooms``         room files, relative to the suite file (required, 1 to 16); none may be
                  a held-out room (under ``heldout/``, links resolved, named ``heldout-*``,
                  or a copy of one's lamps, sensor and arena under another name)
``objective``     ``arrival`` or ``reach-retention`` (``arrival``)
``min_reach``     every room's reach share at least this, 0 to 1 (the objective's)
``min_retention`` every room's median retention at least this, 0 to 1 (the objective's)
``starts``        ``random`` or ``listed`` (``random``: never an evaluation's start)
``trials``        complete trials per controller, 1 to 10000 (required)
``seeds``         runs per start slot per trial, 1 to 1000 (required)
``seed``          first tuning seed, at least :data:`sim.tune.objective.DEFAULT_SEED` (100000)
``duration``      seconds per run, above 0, at most a day (800)
``top``           candidates the validation re-runs: the study's best ``top`` trials and
                  the code defaults, 1 to 50 (5)
``validation_seeds`` runs per start slot of the validation, 1 to 1000 (8)
``engine``        ``scalar`` (one trial at a time) or ``batch`` (k trials a batch); the
                  default is ``minitaxis tune``'s (:func:`sim.tune.objective.default_engine`:
                  ``batch`` where numpy is installed)
``validation_seed`` its first seed, at least :data:`sim.tune.objective.DEFAULT_SEED`, its runs apart
                  from the trials' (200000)
================= ======================================================================

Every value is checked by the check its option has on the command line
(:func:`sim.tune.check_objective` for the objective and its bounds); a bad
one is one :class:`~minitaxis.errors.BadParameter` line naming the file and
the key.
"""

import math
import os

from minitaxis import files
from minitaxis.errors import BadParameter
from sim.tune.objective import DEFAULT_SEED, STARTS, check_objective

__all__ = ["load", "KEYS", "HELDOUT_PREFIX", "HELDOUT_DIR", "heldout_rooms", "is_heldout"]

KEYS = ("rooms", "objective", "min_reach", "min_retention", "starts", "trials", "seeds",
        "seed", "duration", "top", "validation_seeds", "validation_seed", "engine")
ENGINES = ("scalar", "batch")
MAX_TRIALS = 10000
MAX_SEEDS = 1000
MAX_ROOMS = 16
MAX_DURATION_S = 86400.0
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


def is_heldout(path, room):
    """Whether ``room`` (loaded from ``path``) belongs to the held-out suite: a file under a
    ``heldout`` directory (links resolved), a name ``heldout-*``, or the world (lamps,
    sensor, arena) of a room of :data:`HELDOUT_DIR` under another name or file."""
    from sim import rooms as rooms_mod

    parts = os.path.realpath(path).split(os.sep)
    if "heldout" in parts[:-1] or room.name.startswith(HELDOUT_PREFIX):
        return True
    world = _world(room)
    return any(_world(rooms_mod.load(p)) == world for p in heldout_rooms())


def _int(where, key, value, low, high):
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise BadParameter("%s: %s=%r is invalid: expected an integer %d to %d"
                           % (where, key, value, low, high))
    return value


def load(path):
    """The suite in ``path``: ``{"path", "rooms": [absolute paths], "names", "objective",
    "min_reach", "min_retention", "starts", "trials", "seeds", "seed", "duration"}``."""
    from sim import rooms as rooms_mod

    path = os.fspath(path)
    where = "tuning suite %s" % files.shown(path, 80)
    doc = files.load_toml(path, "tuning suite")
    unknown = sorted(set(doc) - set(KEYS))
    if unknown:
        raise BadParameter("%s: unknown key %r: expected %s" % (where, unknown[0],
                                                                ", ".join(KEYS)))
    for key in ("rooms", "trials", "seeds"):
        if key not in doc:
            raise BadParameter("%s has no %s" % (where, key))
    listed = doc["rooms"]
    if not isinstance(listed, list) or not 1 <= len(listed) <= MAX_ROOMS \
            or not all(isinstance(p, str) and p for p in listed):
        raise BadParameter("%s: rooms=%r is invalid: expected 1 to %d room files"
                           % (where, listed, MAX_ROOMS))
    base = os.path.dirname(os.path.abspath(path))
    paths, names = [], []
    for rel in listed:
        full = rel if os.path.isabs(rel) else os.path.join(base, rel)
        room = rooms_mod.load(full)  # a bad room is its own one line
        if is_heldout(full, room):
            raise BadParameter("%s: room %r is a held-out room: the tuning suite is never the "
                               "evaluation suite" % (where, rel))
        if room.name in names:
            raise BadParameter("%s: two rooms are named %r" % (where, room.name))
        paths.append(full)
        names.append(room.name)
    try:
        objective, min_reach, min_retention = check_objective(
            doc.get("objective", "arrival"), doc.get("min_reach"), doc.get("min_retention"))
    except BadParameter as e:
        raise BadParameter("%s: %s" % (where, e))
    starts = doc.get("starts", "random")
    if starts not in STARTS:
        raise BadParameter("%s: starts=%r is unknown: expected one of %s"
                           % (where, starts, ", ".join(STARTS)))
    trials = _int(where, "trials", doc["trials"], 1, MAX_TRIALS)
    seeds = _int(where, "seeds", doc["seeds"], 1, MAX_SEEDS)
    seed = _int(where, "seed", doc.get("seed", DEFAULT_SEED), DEFAULT_SEED, 2 ** 62)
    duration = doc.get("duration", 800.0)
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) \
            or not math.isfinite(duration) or not 0 < duration <= MAX_DURATION_S:
        raise BadParameter("%s: duration=%r is invalid: expected seconds above 0, at most %g"
                           % (where, duration, MAX_DURATION_S))
    engine = doc.get("engine")
    if engine is None:
        from sim.tune.objective import default_engine

        engine = default_engine()
    if engine not in ENGINES:
        raise BadParameter("%s: engine=%r is unknown: expected one of %s"
                           % (where, engine, ", ".join(ENGINES)))
    top = _int(where, "top", doc.get("top", 5), 1, 50)
    vseeds = _int(where, "validation_seeds", doc.get("validation_seeds", 8), 1, MAX_SEEDS)
    vseed = _int(where, "validation_seed", doc.get("validation_seed", 2 * DEFAULT_SEED),
                 DEFAULT_SEED, 2 ** 62)
    slots = max(len(rooms_mod.load(p).starts) for p in paths)
    if vseed < seed + slots * seeds and seed < vseed + slots * vseeds:
        raise BadParameter("%s: validation seeds %d+ overlap the trials' seeds %d to %d: "
                           "expected seeds of their own" % (where, vseed, seed,
                                                            seed + slots * seeds - 1))
    return {"path": os.path.abspath(path), "rooms": paths, "names": names,
            "objective": objective, "min_reach": min_reach, "min_retention": min_retention,
            "starts": starts, "trials": trials, "seeds": seeds, "seed": seed,
            "duration": float(duration), "top": top, "validation_seeds": vseeds,
            "validation_seed": vseed, "engine": engine}
