"""Run checkpoints: JSON files written atomically, so a run can resume exactly.

A checkpoint of ``minitaxis run`` holds (``FORMAT`` 2)::

    {"kind": "minitaxis-run-checkpoint", "format": 2,
     "run":        {"seed": ..., "interval": ..., "controller": NAME,
                    "settings": {its own settings}, "motion": {...}},
     "controller": {"name": NAME, "state": its state (the registry's ``state()``)},
     "streams":    {"learner": <random state>, "motion": <random state>},
     "decisions": n, "t": seconds of the last decision, "reason": why it was saved,
     "saved_at": ISO 8601 UTC,
     "log":        {"path": the run's log (absolute), "rows": rows it held at this state}}

``NAME`` is the controller's name in :mod:`minitaxis.controllers` (``learner``,
``run-tumble``, ...): ``minitaxis run --resume`` continues a checkpoint only
under the controller it holds. Format 1 (earlier versions: the learner's state
under ``"learner"``, its parameters under ``run.learner``) is read as the
learner's.

``run`` are the parameters a resumed run must match (:func:`differences`);
``streams`` are the states of the ``minitaxis.seeding`` streams after the
last decision, so the controller (the learner's draws, the random walk's) and
the motion primitives draw on exactly where they stopped. Writing is atomic (temporary file in the same directory,
fsync, rename, fsync of the directory): a crash leaves the old checkpoint or
the new one, never half of one. CPython only.

:func:`load` is strict: every field is checked (type, range, finiteness and
consistency), so whatever the file holds, reading it either gives a
checkpoint that resumes or a :class:`CheckpointError` naming the file and the
field. ``"log"`` (absent in checkpoints of earlier versions) ties the
checkpoint to the run's log: the rows after ``rows`` are decisions taken
after this state, which ``minitaxis run --resume`` replays.

:func:`lock` holds a lock file beside a run's checkpoint or log for the life
of the run (``flock``, so a killed run never leaves it held).
"""

import datetime
import errno
import fcntl
import glob
import json
import math
import os
import random
import tempfile
from typing import Dict, List, Optional, Tuple

from minitaxis import controllers as registry
from minitaxis import limits
from minitaxis.errors import BadParameter, CheckpointError

KIND = "minitaxis-run-checkpoint"
FORMAT = 2
OLD_FORMATS = (1,)  # read and turned into FORMAT's layout (:func:`_upgrade`)
_FORMAT1_KEY = "learner"  # where format 1 kept the state (and run.* the parameters)


def random_state(rng: random.Random) -> dict:
    """The state of a ``random.Random`` as JSON-compatible data."""
    version, internal, gauss_next = rng.getstate()
    return {"version": version, "internal": list(internal), "gauss_next": gauss_next}


def set_random_state(rng: random.Random, state: dict) -> None:
    """Restore :func:`random_state` output into ``rng``; malformed is a CheckpointError."""
    try:
        check_random_state(state)
        internal = tuple(int(v) for v in state["internal"])
        rng.setstate((int(state["version"]), internal, state["gauss_next"]))
    except (KeyError, TypeError, ValueError, OverflowError) as e:
        raise CheckpointError("random stream state is malformed: %s" % (e,))


def _is_int(v):
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_random_state(state) -> None:
    """ValueError unless ``state`` is :func:`random_state` output of CPython's Mersenne Twister."""
    if not isinstance(state, dict):
        raise ValueError("expected an object, got %s" % type(state).__name__)
    internal = state.get("internal")
    if state.get("version") != 3 or isinstance(state.get("version"), bool):
        raise ValueError("version %r: expected 3" % (state.get("version"),))
    if not isinstance(internal, list) or len(internal) != 625:
        raise ValueError("internal: expected a list of 625 integers")
    if not all(_is_int(v) and 0 <= v < 2 ** 32 for v in internal[:624]):
        raise ValueError("internal: expected 624 words in [0, 2**32) and an index")
    if not (_is_int(internal[624]) and 0 <= internal[624] <= 624):
        raise ValueError("internal index %r: expected 0..624" % (internal[624],))
    gauss = state.get("gauss_next")
    if gauss is not None and not _is_number(gauss):
        raise ValueError("gauss_next %r: expected null or a finite number" % (gauss,))


def save(path: str, data: dict) -> None:
    """Write ``data`` (a dict) to ``path`` atomically; raises OSError naming the file.

    Data JSON cannot hold exactly (NaN, infinity, a non-JSON type) is a
    CheckpointError naming the file and the value; the old checkpoint stays.
    """
    try:
        text = json.dumps(data, sort_keys=True, allow_nan=False, indent=1) + "\n"
    except (TypeError, ValueError) as e:
        raise CheckpointError("cannot write checkpoint %r: the run's state is not storable "
                              "as JSON (%s); the previous checkpoint is kept" % (path, e))
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp",
                               dir=directory)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise OSError(e.errno, "cannot write checkpoint %r: %s" % (path, e.strerror or e))
    sync_directory(path)  # make the rename itself durable


def sync_directory(path: str) -> None:
    """fsync the directory holding ``path``, so a new or renamed entry survives a power cut
    (best effort: some file systems refuse it)."""
    try:
        dfd = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def load(path: str) -> dict:
    """Read a checkpoint; missing, unreadable or not a run checkpoint is a CheckpointError.

    Read by the strict reader (:func:`minitaxis.files.load_json`: a regular file of at
    most :data:`MAX_BYTES`, numbers finite, integers within 2**63, nesting bounded), then
    checked field by field.
    """
    from minitaxis import files

    if not os.path.lexists(path):
        raise CheckpointError("no checkpoint at %r" % (path,))
    if os.path.isdir(path):
        raise CheckpointError("checkpoint %r is a directory: expected a checkpoint file (e.g. "
                              "run1.json)" % (path,))
    try:
        data = files.load_json(path, "checkpoint", MAX_BYTES)
    except BadParameter as e:
        raise CheckpointError(str(e))
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise CheckpointError("%r is not a minitaxis run checkpoint (no \"kind\": %r)"
                              % (path, KIND))
    if data.get("format") in OLD_FORMATS and not isinstance(data.get("format"), bool):
        data = _upgrade(data)
    if data.get("format") != FORMAT or isinstance(data.get("format"), bool):
        raise CheckpointError("checkpoint %r has format %r: expected %r"
                              % (path, data.get("format"), FORMAT))
    for key in ("run", "controller", "streams", "decisions"):
        if key not in data:
            raise CheckpointError("checkpoint %r lacks %r" % (path, key))
    try:
        _check(data)
    except ValueError as e:
        raise CheckpointError("checkpoint %r is damaged: %s" % (path, e))
    return data


MAX_BYTES = 1 << 20  # a run checkpoint is about 30 kB (two 625-word random states)


def _upgrade(data: dict) -> dict:
    """A format-1 checkpoint (the learner's state under ``"learner"``) in FORMAT's layout."""
    out = dict(data, format=FORMAT)
    run = data.get("run")
    if isinstance(run, dict) and _FORMAT1_KEY in run:
        run = dict(run)
        run["settings"] = run.pop(_FORMAT1_KEY)
        run["controller"] = registry.DEFAULT
        out["run"] = run
    if _FORMAT1_KEY in data:
        out["controller"] = {"name": registry.DEFAULT, "state": out.pop(_FORMAT1_KEY)}
    return out


def _check(data: dict) -> None:
    """ValueError naming the first field of a loaded checkpoint that is wrong (the state's
    meaning is checked by the controller's own ``from_dict`` when it is restored)."""
    run = data["run"]
    if not isinstance(run, dict):
        raise ValueError("run %r: expected an object" % (run,))
    if not _is_int(run.get("seed")):
        raise ValueError("run.seed %r: expected an integer" % (run.get("seed"),))
    try:  # the interval's own bounds, as on the command line (minitaxis.limits)
        limits.interval(run.get("interval"), "run.interval")
    except BadParameter as e:
        raise ValueError(str(e))
    for key in ("settings", "motion"):
        if not isinstance(run.get(key), dict):
            raise ValueError("run.%s %r: expected an object" % (key, run.get(key)))
    held = data["controller"]
    if not isinstance(held, dict) or not isinstance(held.get("state"), dict):
        raise ValueError("controller %r: expected {\"name\": NAME, \"state\": {...}}"
                         % (held,))
    try:
        entry = registry.get(held.get("name"))
    except BadParameter as e:
        raise ValueError("controller.name: %s" % (e,))
    if run.get("controller") != entry.name:
        raise ValueError("run.controller %r but the state is controller %s's: expected the "
                         "same" % (run.get("controller"), entry.name))
    saved = entry.saved_settings(held["state"])
    if not isinstance(saved, dict):
        raise ValueError("controller.state's settings %r: expected an object" % (saved,))
    differ = sorted(k for k in saved if k in run["settings"] and saved[k] != run["settings"][k])
    if differ:
        raise ValueError("controller.state's settings disagree with run.settings (%s): "
                         "expected the same" % "; ".join(
                             "%s: state %r, run %r" % (k, saved[k], run["settings"][k])
                             for k in differ))
    streams = data["streams"]
    if not isinstance(streams, dict):
        raise ValueError("streams %r: expected an object" % (streams,))
    for name, state in streams.items():
        try:
            check_random_state(state)
        except ValueError as e:
            raise ValueError("streams.%s: %s" % (name, e))
    decisions = data["decisions"]
    if not (_is_int(decisions) and decisions >= 0):
        raise ValueError("decisions %r: expected an integer >= 0" % (decisions,))
    steps = held["state"].get("steps", decisions)  # a state that counts its decisions
    if steps != decisions or isinstance(steps, bool):
        raise ValueError("decisions %r but controller.state.steps %r: expected them equal"
                         % (decisions, steps))
    t = data.get("t")
    if t is not None:
        try:
            limits.elapsed(t, "t")
        except BadParameter as e:
            raise ValueError(str(e))
    if "reason" in data and not isinstance(data["reason"], str):
        raise ValueError("reason %r: expected a string" % (data["reason"],))
    log = data.get("log")
    if log is not None:
        if not isinstance(log, dict) or not (_is_int(log.get("rows")) and log["rows"] >= 0) \
                or not isinstance(log.get("path"), str):
            raise ValueError("log %r: expected {\"path\": FILE, \"rows\": n >= 0}" % (log,))


def make(run: dict, controller, streams: Dict[str, random.Random], decisions: int,
         t: Optional[float], reason: str, log: Optional[dict] = None) -> dict:
    """A checkpoint dict: run parameters (``run["controller"]`` names the controller), the
    controller's state (``controller.to_dict()``, under ``"controller"`` with its name),
    the named random streams (and ``log``, ``{"path": ..., "rows": ...}``, when given)."""
    data = {
        "kind": KIND,
        "format": FORMAT,
        "run": run,
        "controller": {"name": run["controller"], "state": controller.to_dict()},
        "streams": dict((name, random_state(rng)) for name, rng in streams.items()),
        "decisions": decisions,
        "t": t,
        "reason": reason,
        "saved_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    if log is not None:
        data["log"] = log
    return data


def differences(saved: dict, requested: dict, prefix: str = "") -> List[str]:
    """``["learner.epsilon: checkpoint 0.1, requested 0.05", ...]`` between two nested dicts."""
    out = []
    for key in sorted(set(saved) | set(requested)):
        a = saved.get(key, "(absent)")
        b = requested.get(key, "(absent)")
        if isinstance(a, dict) and isinstance(b, dict):
            out.extend(differences(a, b, prefix + key + "."))
        elif a != b:
            out.append("%s%s: checkpoint %r, requested %r" % (prefix, key, a, b))
    return out


def restore_streams(data: dict, names: Tuple[str, ...] = ("learner", "motion")
                    ) -> Dict[str, random.Random]:
    """Fresh ``random.Random`` objects in the states the checkpoint saved."""
    streams = data["streams"]
    out = {}
    for name in names:
        if name not in streams:
            raise CheckpointError("checkpoint lacks the %r random stream" % (name,))
        rng = random.Random()
        set_random_state(rng, streams[name])
        out[name] = rng
    return out


def remove_stale_temporaries(path: str) -> int:
    """Remove what a save killed half-way left beside ``path``; how many files (hold the lock)."""
    directory = os.path.dirname(os.path.abspath(path))
    pattern = os.path.join(glob.escape(directory), "." + glob.escape(os.path.basename(path))
                           + ".*.tmp")
    removed = 0
    for tmp in glob.glob(pattern):
        try:
            os.unlink(tmp)
            removed += 1
        except OSError:
            pass
    return removed


class LockHeld(CheckpointError):
    """Another live process holds the lock; ``pid`` is its process id (None if unknown)."""

    def __init__(self, message, pid=None):
        super().__init__(message)
        self.pid = pid


class Lock:
    """An exclusive lock on ``path`` (held in ``path + ".lock"``, which names the holder's PID).

    ``Lock(path, what)`` acquires it or raises :class:`LockHeld` (held by a live
    run) or ``OSError`` (the lock file cannot be made); :attr:`stale_pid` is the
    PID of a run that died holding it (its lock was taken over), else None.
    :meth:`release` removes the lock file.
    """

    def __init__(self, path: str, what: str) -> None:
        self.path = path + ".lock"
        self.stale_pid = None
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                pid = read_pid(fd)
                os.close(fd)
                if e.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                    raise
                raise LockHeld("%s %r is in use by another run (PID %s, lock file %r): wait "
                               "for it to end, or stop it" % (what, path, pid or "unknown",
                                                               self.path), pid)
            if _same_file(fd, self.path):
                break
            os.close(fd)  # the holder removed the file between our open and flock: again
        self.fd = fd
        old = read_pid(fd)
        if old is not None and old != os.getpid():
            self.stale_pid = old
        os.ftruncate(fd, 0)
        os.pwrite(fd, b"%d\n" % os.getpid(), 0)

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None


def _same_file(fd, path):
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def read_pid(fd):
    """The PID written in the lock file open as ``fd``, or None (empty or not a number)."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii").strip()
        return int(text) if text.isdigit() else None
    except (OSError, ValueError):
        return None
