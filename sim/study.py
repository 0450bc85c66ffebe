"""The tuning study's storage: checked before use, shared safely by concurrent tuners.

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
starts and then every heartbeat. No tuner ever fails a trial of a live one;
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

import os
import threading
import time

from minitaxis.errors import BadParameter

__all__ = ["HEARTBEAT_S", "GRACE_S", "SQLITE_BUSY_S", "StorageError", "check_storage",
           "open_study", "Heartbeats", "root_cause"]

HEARTBEAT_S = 5
"""Seconds between a tuner's heartbeats of its running trials."""
GRACE_S = 30
"""Seconds without a heartbeat after which a running trial is its dead tuner's, and failed."""
SQLITE_BUSY_S = 60
"""Seconds an SQLite connection waits for another tuner's write before it gives up."""
SQLITE_HEADER = b"SQLite format 3\x00"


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
    import stat as stat_mod

    if not stat_mod.S_ISREG(st.st_mode):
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


def check_storage(url, default="sqlite:///minitaxis-tune.db"):
    """An Optuna RDB storage for ``url`` with heartbeats on, its file and its writability
    checked (module docstring); a bad one is a :class:`StorageError` (one line)."""
    from sim.tune import _quiet_optuna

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
            storage = optuna.storages.RDBStorage(url, engine_kwargs=kwargs,
                                                 heartbeat_interval=HEARTBEAT_S,
                                                 grace_period=GRACE_S)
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


def fail_stale(study):
    """Mark failed the running trials of dead tuners (no heartbeat for :data:`GRACE_S`)."""
    import optuna

    optuna.storages.fail_stale_trials(study)


def open_study(storage, name, meta, seed, meta_key="minitaxis"):
    """The study ``name`` (created if new), checked against ``meta``, with a TPE sampler
    seeded ``seed + len(trials)`` (modulo 2**32); running trials of dead tuners (no
    heartbeat for :data:`GRACE_S`) are failed, those of live tuners left alone."""
    from sim.tune import StudyMismatch, _quiet_optuna

    optuna = _quiet_optuna()
    try:
        try:
            study = optuna.load_study(study_name=name, storage=storage)
        except KeyError:
            try:
                study = optuna.create_study(study_name=name, storage=storage,
                                            direction="maximize")
                study.set_user_attr(meta_key, meta)
            except optuna.exceptions.DuplicatedStudyError:  # another tuner made it just now
                study = optuna.load_study(study_name=name, storage=storage)
        old = study.user_attrs.get(meta_key)
        if old is None and not study.trials:  # made by a tuner that is setting it up now
            study.set_user_attr(meta_key, meta)
            old = meta
        if old != meta:
            diff = sorted(k for k in meta if not isinstance(old, dict) or old.get(k) != meta.get(k))
            raise StudyMismatch("study %r in this storage was made with other %s: choose "
                                "another --study, or the same options" % (name, ", ".join(diff)))
        fail_stale(study)
        # Optuna takes seeds in [0, 2**32): any tuning seed (negative, or huge) is folded there
        study.sampler = optuna.samplers.TPESampler(seed=(seed + len(study.trials)) % 2 ** 32)
    except BadParameter:
        raise
    except Exception as e:
        raise StorageError("study %r cannot be read from the storage: %s"
                           % (name, describe_error(e)))
    return study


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
