"""The tuning study: Optuna's seeded TPE sampler, ask and tell, a storage that resumes and
that concurrent tuners share.

A trial's simulation runs where the executor sends it (:mod:`sim.tune.executors`);
the tuning processes alone talk to the storage. A study records what it tunes
(controller, space, scenarios, seeds, duration, fixed settings, the engine and
``k``, the trials evaluated per batch) in its user attributes; resuming it with
other ones is refused (:class:`StudyMismatch`). On a resumed study the sampler is
seeded with ``seed + trials already in it``, so a resumed study never re-proposes
its first points; with ``k > 1`` it runs with Optuna's constant liar, so the ``k``
points of one batch spread out.

Concurrent tuners
-----------------
Several ``minitaxis tune`` processes may work on one study at once (the same
``--storage`` and ``--study``), as Optuna's RDB storage allows: each asks for
its own trials and tells their results, and the study ends when it holds the
requested number of complete trials (a few more when tuners finish
together). Each tuner records a **heartbeat** for each of its running trials
every :data:`HEARTBEAT_S` seconds (Optuna's ``trial_heartbeats`` table). A
trial whose heartbeat is older than :data:`GRACE_S` belongs to a tuner that
died (SIGKILL, a power cut): any tuner of the study marks it failed, when it
starts and then every heartbeat; so is a running trial that never had a
heartbeat and started longer than :data:`GRACE_S` ago (its tuner died between
asking for it and its first heartbeat). No tuner ever fails a trial of a live one;
if one is ended anyway (a tuner stalled past the grace period), its result
is dropped with one line and the tuner goes on.

SQLite (the default) serialises writes: each connection waits up to
:data:`SQLITE_BUSY_S` for the others' writes. For many tuners on many
machines, use a server database (``postgresql://...``).

The storage file
----------------
A ``sqlite:///FILE`` storage is checked before Optuna opens it: ``FILE`` must
be new or an SQLite database (its 16-byte header), a regular file, not a file
a live run holds, and writable (a real write, rolled back: a read-only file
or a read-only URL says so). A damaged database or study (``database disk
image is malformed``, user attributes that are not JSON) is one line naming
the storage and the cause.
"""

import math
import os
import stat
import threading
import time

from minitaxis.errors import BadParameter
from sim.tune.objective import (DEFAULT_OBJECTIVE, DIRECTIONS, Stopped, check_objective,
                                check_rooms, check_seed, rank_key)
from sim.tune.space import trial_settings

__all__ = ["DEFAULT_STORAGE", "META_KEY", "HEARTBEAT_S", "GRACE_S", "SQLITE_BUSY_S",
           "StudyMismatch", "StorageError", "study_meta", "check_storage", "close_storage",
           "storage_file", "room_contents",
           "open_study", "enqueue_defaults", "complete_trials", "best_trial", "best_settings",
           "violation", "optimize", "Heartbeats", "describe_error"]

DEFAULT_STORAGE = "sqlite:///minitaxis-tune.db"
META_KEY = "minitaxis"

HEARTBEAT_S = 5
"""Seconds between a tuner's heartbeats of its running trials."""
GRACE_S = 30
"""Seconds without a heartbeat after which a running trial is its dead tuner's, and failed."""
SQLITE_BUSY_S = 60
"""Seconds an SQLite connection waits for another tuner's write before it gives up."""
SQLITE_HEADER = b"SQLite format 3\x00"
SQLITE_PRAGMAS = ("PRAGMA journal_mode=WAL", "PRAGMA synchronous=NORMAL")
"""Every SQLite connection of a study: write-ahead logging, synced at checkpoints rather
than at every commit (Optuna commits about 17 times per trial; a synced commit costs
5-10 ms on a loaded disk, 0.02 ms in WAL). A killed tuner loses nothing; a power cut may
lose the last commits, never the database. Where WAL cannot be had (a read-only
directory, a network file system), the database keeps its own journal."""


class StudyMismatch(BadParameter):
    """An existing study was made for another controller, space, scenarios or runs."""


def study_meta(controller, space, scenario_specs, seeds, seed, duration, fixed, engine="scalar",
               batch=1, objective=DEFAULT_OBJECTIVE, min_reach=None, min_retention=None,
               starts="random"):
    """What a study tunes and how it judges, as stored in its user attributes
    (JSON-compatible): the engine and ``batch`` (``k``, trials per batch) too, since both
    change what a seed gives; the same command again finds the same study, another
    objective, bound, start rule or engine is refused (:class:`StudyMismatch`)."""
    objective, min_reach, min_retention = check_objective(objective, min_reach, min_retention)
    check_seed(seed)  # a study's runs: never an evaluation's seeds or rooms
    check_rooms(scenario_specs)
    return {"controller": controller, "space": [d.as_list() for d in space.values()],
            "scenarios": [[n, dict(s)] for n, s in scenario_specs], "seeds": seeds,
            "seed": seed, "duration_s": float(duration), "fixed": dict(fixed),
            "engine": engine, "batch_trials": int(batch),
            "objective": objective, "direction": DIRECTIONS[objective],
            "min_reach": min_reach, "min_retention": min_retention, "starts": starts,
            ROOM_CONTENTS: room_contents(scenario_specs)}


ROOM_CONTENTS = "room_contents"
"""The study attribute of :func:`room_contents`."""


def room_contents(scenario_specs):
    """``{scenario: digest}`` of what each scenario's room is (:meth:`sim.rooms.Room.describe`:
    its lamps with a profile's samples, sensor, arena, starts and zones), so that a study
    whose room file (or profile) changed since is refused, not continued in another room
    under the same path."""
    import hashlib
    import json

    from sim.scenarios import scenario

    out = {}
    for name, settings in scenario_specs:  # read now: a trial's cache may hold the old room
        room = scenario(name, **dict(settings))
        out[name] = hashlib.sha256(json.dumps(room.describe(), sort_keys=True, default=repr)
                                   .encode("utf-8")).hexdigest()[:16]
    return out


def _quiet_optuna():
    import warnings

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    # ask-and-tell with heartbeats is what this module does on purpose (its own heartbeat thread)
    warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used")
    return optuna


class StorageError(BadParameter):
    """The storage cannot hold the study: missing, not a database, read-only, damaged."""


def _first_line(e):
    text = (str(e).strip().splitlines() or [type(e).__name__])[0]
    return text if len(text) <= 200 else text[:200] + "..."


def root_cause(e):
    """The innermost exception of ``e``'s chain (SQLAlchemy and Optuna wrap the database's
    own error, e.g. ``attempt to write a readonly database``, in generic ones)."""
    seen = set()
    while id(e) not in seen:
        seen.add(id(e))
        inner = e.__cause__ or e.__context__
        if inner is None:
            break
        e = inner
    return e


def describe_error(e):
    """One line for a storage error: the database's own words when it has them."""
    inner = root_cause(e)
    if inner is not e and type(inner).__module__.startswith(("sqlite3", "json")):
        return "%s: %s" % (type(inner).__name__, _first_line(inner))
    return "%s: %s" % (type(e).__name__, _first_line(e))


def _sqlite_file(url):
    """``(path, read_only_url)`` of a ``sqlite:///`` URL, or None for another database."""
    if not url.startswith("sqlite:"):
        return None
    try:
        from sqlalchemy.engine import make_url

        parsed = make_url(url)
    except Exception as e:
        raise StorageError("storage %r is invalid: %s" % (url, _first_line(e)))
    database = parsed.database or ""
    if not database or database == ":memory:":
        return None
    query = dict(parsed.query)
    if database.startswith("file:") and query.get("uri") in ("true", "1"):
        return None  # an SQLite URI: its own options; the write probe tells
    return database


def storage_file(url):
    """The resolved path of the SQLite file an Optuna storage URL names, or None (another
    database, or in memory): no output of a command may be that file."""
    path = _sqlite_file(url) if isinstance(url, str) else None
    return None if path is None else os.path.realpath(path)


def _check_sqlite_file(url, path):
    from minitaxis.outputs import is_held

    try:
        st = os.stat(path)
    except FileNotFoundError:
        head = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(head):
            raise StorageError("storage %r: directory %r does not exist" % (url, head))
        return
    except OSError as e:
        raise StorageError("storage %r cannot be read: %s" % (url, e.strerror or e))
    if not stat.S_ISREG(st.st_mode):
        raise StorageError("storage %r is not a regular file: expected an SQLite database "
                           "file" % (url,))
    held, pid = is_held(path)
    if held:
        raise StorageError("storage %r is a file a live run holds (PID %s): choose another "
                           "database file" % (url, pid if pid is not None else "unknown"))
    if st.st_size:
        try:
            with open(path, "rb") as f:
                head = f.read(len(SQLITE_HEADER))
        except OSError as e:
            raise StorageError("storage %r cannot be read: %s" % (url, e.strerror or e))
        if head != SQLITE_HEADER:
            raise StorageError("storage %r is not an SQLite database (it starts with %r): "
                               "choose another file, or restore the study's database"
                               % (url, head[:16]))


def _probe_write(url, storage):
    """StorageError unless the database takes a write (made, then rolled back)."""
    conn = storage.engine.raw_connection()
    try:
        cur = conn.cursor()
        cur.execute("BEGIN IMMEDIATE")
        version = cur.execute("PRAGMA user_version").fetchone()[0]
        cur.execute("PRAGMA user_version = %d" % int(version))
        conn.rollback()
    except Exception as e:
        text = _first_line(e)
        if "readonly" in text or "read-only" in text:
            raise StorageError("storage %r is read-only (%s): the study cannot be written; "
                               "check the file's permissions, or copy it" % (url, text))
        raise StorageError("storage %r cannot be written: %s" % (url, describe_error(e)))
    finally:
        conn.close()


def _set_pragmas(dbapi_connection, record=None):
    """:data:`SQLITE_PRAGMAS` on a new SQLite connection (a pragma the file refuses, e.g.
    WAL in a read-only directory, leaves its default)."""
    cur = dbapi_connection.cursor()
    try:
        for pragma in SQLITE_PRAGMAS:
            try:
                cur.execute(pragma).fetchall()
            except Exception:
                pass
    finally:
        cur.close()


class _sqlite_pragmas:
    """While Optuna makes an SQLite storage's engine (it connects at once, to make its
    tables), every new SQLAlchemy connection gets :data:`SQLITE_PRAGMAS`; the engine keeps
    the listener for the connections it makes later."""

    def __init__(self, sqlite):
        self.sqlite = sqlite

    def __enter__(self):
        if self.sqlite:
            from sqlalchemy import event
            from sqlalchemy.engine import Engine

            event.listen(Engine, "connect", _set_pragmas)
        return self

    def __exit__(self, *exc):
        if self.sqlite:
            from sqlalchemy import event
            from sqlalchemy.engine import Engine

            event.remove(Engine, "connect", _set_pragmas)
        return False


def check_storage(url, default=DEFAULT_STORAGE):
    """An Optuna RDB storage for ``url`` with heartbeats on, its file and its writability
    checked (module docstring); a bad one is a :class:`StorageError` (one line)."""
    optuna = _quiet_optuna()
    if not isinstance(url, str) or "://" not in url:
        raise StorageError("storage %r is invalid: expected a database URL such as %s"
                           % (url, default))
    sqlite = url.startswith("sqlite:")
    path = _sqlite_file(url)
    if path is not None:
        _check_sqlite_file(url, path)
    kwargs = {"connect_args": {"timeout": SQLITE_BUSY_S}} if sqlite else {}
    for attempt in range(5):
        try:
            with _sqlite_pragmas(sqlite):
                storage = optuna.storages.RDBStorage(url, engine_kwargs=kwargs,
                                                     heartbeat_interval=HEARTBEAT_S,
                                                     grace_period=GRACE_S)
            if sqlite:  # the connections it makes from now on
                from sqlalchemy import event

                event.listen(storage.engine, "connect", _set_pragmas)
            break
        except Exception as e:  # SQLAlchemy and Optuna raise many kinds; all are a bad URL
            cause = str(root_cause(e))
            if attempt < 4 and ("already exists" in cause or "UNIQUE constraint" in cause):
                time.sleep(0.2 * (attempt + 1))  # another tuner made the tables just now
                continue
            raise StorageError("storage %r cannot be opened: %s" % (url, describe_error(e)))
    if sqlite:
        _probe_write(url, storage)
    return storage


def close_storage(storage):
    """Close ``storage``'s database connections (an SQLite file's write-ahead log is then
    written back into it and removed: the file alone holds the study)."""
    engine = getattr(storage, "engine", None)
    if engine is not None:
        engine.dispose()


def fail_stale(study):
    """Mark failed the running trials of dead tuners: those whose heartbeat is older than
    the grace period (:data:`GRACE_S`), and those that never had one and started longer ago
    than that (a tuner killed between Optuna's ask and its first heartbeat: Optuna's own
    check passes over a trial without a heartbeat, which would stay RUNNING forever)."""
    import optuna

    optuna.storages.fail_stale_trials(study)
    storage = study._storage  # Optuna wraps an RDB storage in its cache
    backend = getattr(storage, "_backend", storage)
    if not isinstance(backend, optuna.storages.RDBStorage) or backend.heartbeat_interval is None:
        return
    for trial_id in _unbeaten_stale(study, backend):
        try:
            storage.set_trial_state_values(trial_id, state=optuna.trial.TrialState.FAIL)
        except optuna.exceptions.UpdateFinishedTrialError:
            pass  # another tuner (or its own tell) ended it just now


def claim_waiting_atomically(study):
    """Make ``study``'s pop of an enqueued (waiting) trial, such as the code defaults, one
    conditional UPDATE. Optuna reads the trial's state and then writes RUNNING, relying on
    ``SELECT ... FOR UPDATE``, which SQLite ignores: two tuners starting together could both
    pop trial 0, run it, and the second's result was dropped as "ended by another tuner"."""
    import optuna

    backend = getattr(study._storage, "_backend", study._storage)
    if not isinstance(backend, optuna.storages.RDBStorage):
        return
    waiting = optuna.trial.TrialState.WAITING

    def pop():
        for trial in study._storage.get_all_trials(study._study_id, deepcopy=False,
                                                   states=(waiting,)):
            if claim(backend, trial._trial_id):
                return trial._trial_id
        return None

    study._pop_waiting_trial_id = pop


def claim(storage, trial_id):
    """Set the waiting trial ``trial_id`` of RDB ``storage`` running, started now, in one
    transaction that first takes the write lock: True if this call claimed it, False if it
    was not waiting (another tuner's by now)."""
    import datetime

    import optuna
    from optuna.storages._rdb import models
    from optuna.storages._rdb.storage import _create_scoped_session

    state = optuna.trial.TrialState
    with _create_scoped_session(storage.scoped_session, True) as session:
        claimed = (session.query(models.TrialModel)
                   .filter(models.TrialModel.trial_id == trial_id,
                           models.TrialModel.state == state.WAITING)
                   .update({models.TrialModel.state: state.RUNNING},
                           synchronize_session=False))
        if claimed != 1:
            return False
        session.get(models.TrialModel, trial_id).datetime_start = datetime.datetime.now()
    return True


def _unbeaten_stale(study, storage):
    """Ids of ``study``'s running trials without a heartbeat that started more than the
    grace period ago (on this machine's clock, as Optuna stamps a trial's start)."""
    import datetime

    import optuna
    from optuna.storages._rdb import models
    from optuna.storages._rdb.storage import _create_scoped_session

    grace = storage.grace_period if storage.grace_period is not None else GRACE_S
    running = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
    cutoff = datetime.datetime.now() - datetime.timedelta(seconds=grace)
    old = dict((t._trial_id, t) for t in running
               if t.datetime_start is not None and t.datetime_start < cutoff)
    if not old:
        return []
    with _create_scoped_session(storage.scoped_session) as session:
        beating = set(row[0] for row in session.query(models.TrialHeartbeatModel.trial_id)
                      .filter(models.TrialHeartbeatModel.trial_id.in_(list(old))).all())
    return sorted(i for i in old if i not in beating)


def open_study(storage, name, meta, seed, meta_key=META_KEY):
    """The study ``name`` (created if new, in ``meta``'s ``direction``, default maximize),
    checked against ``meta``, with a TPE sampler seeded ``seed + len(trials)`` (modulo
    2**32), with the constant liar when ``meta`` evaluates several trials per batch;
    running trials of dead tuners (no heartbeat for :data:`GRACE_S`) are failed, those of
    live tuners left alone."""
    optuna = _quiet_optuna()
    direction = meta.get("direction", "maximize") if isinstance(meta, dict) else "maximize"
    try:
        try:
            study = optuna.load_study(study_name=name, storage=storage)
        except KeyError:
            try:
                study = optuna.create_study(study_name=name, storage=storage,
                                            direction=direction)
                study.set_user_attr(meta_key, meta)
            except optuna.exceptions.DuplicatedStudyError:  # another tuner made it just now
                study = optuna.load_study(study_name=name, storage=storage)
        old = study.user_attrs.get(meta_key)
        if old is None and not study.trials:  # made by a tuner that is setting it up now
            study.set_user_attr(meta_key, meta)
            old = meta
        if old != meta:
            diff = sorted(k for k in meta if not isinstance(old, dict) or old.get(k) != meta.get(k))
            if diff == [ROOM_CONTENTS] and ROOM_CONTENTS not in old:
                raise StudyMismatch("study %r in this storage was made before a study recorded "
                                    "what its rooms hold: its trials cannot be told to be of "
                                    "these rooms; choose another --study" % name)
            if diff == [ROOM_CONTENTS] and isinstance(old.get(ROOM_CONTENTS), dict):
                changed = sorted(n for n, d in meta[ROOM_CONTENTS].items()
                                 if old[ROOM_CONTENTS].get(n) != d)
                raise StudyMismatch("study %r in this storage was made in another %s: its "
                                    "room file or profile changed since; choose another "
                                    "--study, or restore the file" % (name, " and ".join(
                                        repr(n) for n in changed)))
            raise StudyMismatch("study %r in this storage was made with other %s: choose "
                                "another --study, or the same options" % (name, ", ".join(diff)))
        fail_stale(study)
        claim_waiting_atomically(study)
        # Optuna takes seeds in [0, 2**32): any tuning seed (negative, or huge) is folded there
        liar = int(meta.get("batch_trials", 1)) > 1
        study.sampler = optuna.samplers.TPESampler(seed=(seed + len(study.trials)) % 2 ** 32,
                                                   constant_liar=liar)
    except BadParameter:
        raise
    except Exception as e:
        raise StorageError("study %r cannot be read from the storage: %s"
                           % (name, describe_error(e)))
    return study


def enqueue_defaults(study, controller, space, fixed):
    """Make the first trial of a new ``study`` its controller's code defaults (its variant's,
    under ``fixed``), so the best trial is never worse than the defaults on the tuning
    objective (a default outside the searched range is still run as it is). Returns the
    enqueued values, or None when the study already holds trials."""
    from minitaxis import controllers as registry

    if study.trials:
        return None
    full = registry.get(controller).full_settings(fixed)
    params = dict((name, full[name]) for name in space if name in full)
    import warnings

    with warnings.catch_warnings():  # a default beyond a --space range: run as it is
        warnings.simplefilter("ignore")
        study.enqueue_trial(params, user_attrs={"code_defaults": True})
    return params


def complete_trials(study):
    import optuna

    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def violation(trial):
    """How far ``trial`` misses its constraints: the sum of their positive values (0:
    feasible, or a trial without constraints)."""
    return sum(v for v in trial.constraints.values() if v > 0)


def best_trial(study):
    """The best complete trial (:func:`sim.tune.objective.rank_key`: feasible ones first,
    then the least violation, then the objective in the study's direction), or None."""
    trials = complete_trials(study)
    if not trials:
        return None
    direction = study.direction.name.lower()
    return min(trials, key=lambda t: rank_key(direction, t.value, violation(t)) + (t.number,))


def best_settings(study):
    """``(trial, own settings)`` of the best complete trial (:func:`best_trial`), or
    ``(None, None)``."""
    best = best_trial(study)
    if best is None:
        return None, None
    return best, dict(best.user_attrs["settings"])


def optimize(study, trials, space, fixed, task_of, executor, stop=None, progress=None,
             max_failures=3, say=None):
    """Ask and tell until ``study`` holds ``trials`` complete trials (or ``stop()``).

    ``task_of(settings)`` -> the task of a trial; ``progress(done, trials, study)`` after
    each complete trial. A trial interrupted by ``stop`` or lost with its worker is told
    failed (it never counts towards ``trials``); ``max_failures`` failed trials in a row
    raise the last error. Other tuners may work on the same study meanwhile
    (module docstring): the complete trials are counted in the storage, each running trial
    of this tuner has a heartbeat, and a trial another tuner ended is dropped with a line
    to ``say``. Returns the number of complete trials.
    """
    import optuna

    fail = optuna.trial.TrialState.FAIL
    done = len(complete_trials(study))
    inflight = {}
    failures = 0

    def tell(trial, *args, attrs=(), constraints=(), **kwargs):
        try:
            for key, value in attrs:
                trial.set_user_attr(key, value)
            set_constraints(trial, constraints)
            study.tell(trial, *args, **kwargs)
        except optuna.exceptions.UpdateFinishedTrialError:
            if say is not None:
                say("trial %d was ended by another tuner of the study (no heartbeat for %d s):"
                    " its result is dropped" % (trial.number, GRACE_S))
            return False
        return True

    beats = Heartbeats(study)
    try:
        while done < trials and not (stop is not None and stop()):
            while done + len(inflight) < trials and len(inflight) < executor.width:
                trial = study.ask()
                beats.add(trial)
                settings = trial_settings(space, fixed, trial)
                trial.set_user_attr("settings", settings)
                inflight[executor.submit(task_of(settings))] = trial
            for fut in executor.wait(list(inflight), timeout=0.25):
                trial = inflight.pop(fut)
                beats.discard(trial)
                try:
                    out = executor.result(fut)
                except Stopped:
                    tell(trial, state=fail)
                    continue
                except Exception:
                    tell(trial, state=fail)
                    failures += 1
                    if failures >= max_failures:
                        raise
                    continue
                failures = 0
                attrs = [(key, out[key]) for key in ("scenarios", "seconds", "engine")
                         if key in out]
                if tell(trial, out["score"], attrs=attrs,
                        constraints=sorted((out.get("constraints") or {}).items())) \
                        and progress is not None:
                    progress(len(complete_trials(study)), trials, study)
            done = len(complete_trials(study))  # this tuner's and any other's
    finally:
        beats.close()
        executor.cancel(list(inflight))
        for trial in inflight.values():
            tell(trial, state=fail)
    return done


def set_constraints(trial, constraints):
    """``Trial.set_constraint(key, value)`` for each pair of a new trial (Optuna's
    constraints: what TPE ranks by), the same system attributes written, without the read
    of all the trial's system attributes that each call makes first (a storage round trip
    per constraint: a fifth of a short study's time)."""
    from optuna.trial._trial import _CONSTRAINTS_KEY

    for key, value in constraints:
        value = float(value)
        if math.isnan(value):
            raise ValueError("constraint %r is NaN: expected a number" % (key,))
        name = "%s:%s" % (_CONSTRAINTS_KEY, key)
        trial.storage.set_trial_system_attr(trial._trial_id, name, value)
        trial._cached_frozen_trial.system_attrs[name] = value


class Heartbeats:
    """A thread that records a heartbeat of each running trial of this tuner every
    :data:`HEARTBEAT_S` seconds, and fails the trials of dead tuners; ``with`` or
    :meth:`close` stops it."""

    def __init__(self, study):
        self.study = study
        self._storage = study._storage
        self._trials = set()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.error = None
        self._thread = threading.Thread(target=self._run, name="minitaxis-heartbeat",
                                        daemon=True)
        self._thread.start()

    def add(self, trial):
        """A trial this tuner runs: its first heartbeat now, then every HEARTBEAT_S."""
        self._storage.record_heartbeat(trial._trial_id)
        with self._lock:
            self._trials.add(trial._trial_id)

    def discard(self, trial):
        with self._lock:
            self._trials.discard(trial._trial_id)

    def _run(self):
        while not self._stop.wait(HEARTBEAT_S):
            with self._lock:
                ids = list(self._trials)
            try:
                for trial_id in ids:
                    self._storage.record_heartbeat(trial_id)
                fail_stale(self.study)
            except Exception as e:  # kept; the loop says it once the trial ends
                self.error = e

    def close(self):
        self._stop.set()
        self._thread.join(5)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
