"""A command's outputs, opened one way by every command that writes: a run's files are its own.

Every file a command writes goes through here, so one set of rules holds on
every path (``run --log/--checkpoint``, the journal, ``twin --record``,
``sim/compare/report --out DIR``, ``tune --out``, ``profile --out``):

======================== ==============================================================
rule                     how
======================== ==============================================================
resolved                 every path is resolved (``os.path.realpath``): links are
                         followed to the file they name, and every check below is of
                         that file
locked on the file       an appended output (a log, a journal, a record) is locked by
                         ``flock`` on its own open file, i.e. on its device and inode:
                         a hard link or a symlink to a live log is the same lock, so a
                         second run is refused (naming the holder's PID, read from
                         ``/proc/locks``); a checkpoint, replaced whole at each save,
                         is locked by its lock file beside the resolved path
                         (``FILE.json.lock``, holding the PID)
never another run's      an existing non-empty log is refused unless the run resumes
                         (``resume=True``); so is an existing checkpoint; a document
                         is never written over a file a live run holds, nor over a
                         run's log or checkpoint
one file, one output     any two outputs of one command that are the same file (same
                         resolved path, or same device and inode), or one on another's
                         lock file, journal or save temporaries, are refused before
                         anything is opened
appended, not truncated  logs are opened ``O_APPEND`` and never truncated (the one
                         shortening: on resume, a torn last line, bytes no decision
                         owns, is cut off while the lock is held); documents are
                         written to a temporary file beside the target and renamed
                         over it, so a link to the old file keeps the old content
regular files only       a directory, FIFO, device or socket where a file should be is
                         refused in one line (never opened: a FIFO would block)
relative paths           :func:`relative` / :func:`resolve_recorded` store a path
                         relative to the checkpoint's directory, so a run folder that
                         was moved or copied still resumes
======================== ==============================================================

Every refusal is an :class:`~minitaxis.errors.OutputError` (a ``ValueError``)
in one line naming the option and the file; commands print it and exit with
status 2, before the robot moves. CPython on Linux (``flock``); elsewhere the
PID of a holder is said to be unknown. Not one of the board files.
"""

import errno
import fcntl
import fnmatch
import os
import re
import stat
import tempfile

from minitaxis.errors import OutputError

__all__ = ["Output", "Outputs", "LOG", "CHECKPOINT", "RESERVED", "JOURNAL_SUFFIX",
           "LOCK_SUFFIX", "journal_path", "relative", "resolve_recorded", "write_document",
           "replacing", "check_document",
           "Directory", "file_name", "unique_names", "holder_pid", "is_held"]

LOCK_SUFFIX = ".lock"
JOURNAL_SUFFIX = ".journal.csv"  # a run's log kept beside its checkpoint when there is no --log
LOG = "log"  # an appended output
CHECKPOINT = "checkpoint"  # replaced whole at each save (atomically), locked by its lock file
RESERVED = "reserved"  # made by its own writer (a bag directory): only checked for collisions
_SHOWN = 200  # characters of a path a message shows
_NAME_MAX = 100  # characters of a file name made from text (file_name)
_RUN_MARKERS = (b"t,x,y,heading,reading,phase,state,action,reward,hazard",  # a run's log
                b'"kind": "minitaxis-run-checkpoint"')  # a run's checkpoint


def _shown(path):
    """A path as a message shows it: repr, cut to a readable length."""
    text = repr(path)
    return text if len(text) <= _SHOWN else "%s...(%d characters)" % (text[:_SHOWN], len(path))


def _kind_of(mode):
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def resolve(option, path):
    """``path`` resolved (links followed) as an absolute path; OutputError when unusable."""
    if not isinstance(path, str) or not path.strip():
        raise OutputError("%s %s is empty: expected a file name" % (option, _shown(path)))
    if "\x00" in path:
        raise OutputError("%s %s holds a NUL byte: expected a file name" % (option, _shown(path)))
    try:
        return os.path.realpath(path)
    except (OSError, ValueError) as e:
        raise OutputError("%s %s cannot be resolved: %s" % (option, _shown(path), e))


def _stat(path):
    try:
        return os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as e:
        if e.errno in (errno.ENOTDIR, errno.ENAMETOOLONG, errno.ELOOP):
            return None  # reported when it is opened
        raise


def _ident(st):
    return None if st is None else (st.st_dev, st.st_ino)


def holder_pid(st_dev, st_ino):
    """The PID holding a ``flock`` on the file (device, inode), from ``/proc/locks``, or None."""
    want = "%02x:%02x:%d" % (os.major(st_dev), os.minor(st_dev), st_ino)
    try:
        with open("/proc/locks", encoding="ascii", errors="replace") as f:
            for line in f:
                fields = line.split()
                if len(fields) >= 6 and fields[1] == "FLOCK" and fields[5] == want \
                        and fields[4].isdigit() and fields[0] != "->":
                    return int(fields[4])
    except OSError:
        pass
    return None


def is_held(path, lock_file=True):
    """``(held, pid)``: whether a live process holds the file at ``path`` (a run's log,
    journal or record by its ``flock``, a checkpoint by its lock file, unless not
    ``lock_file``)."""
    for candidate in (path, path + LOCK_SUFFIX) if lock_file else (path,):
        try:
            fd = os.open(candidate, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
        except OSError:
            continue
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except OSError as e:
                if e.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                    st = os.fstat(fd)
                    pid = holder_pid(st.st_dev, st.st_ino)
                    if candidate != path and pid is None:
                        from minitaxis.checkpoint import read_pid

                        pid = read_pid(fd)
                    return True, pid
                raise
            fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)
    return False, None


def _pid_text(pid):
    return "PID %d" % pid if pid is not None else "PID unknown"


def journal_path(checkpoint_path):
    """Where a run without ``--log`` keeps its decisions: beside its checkpoint."""
    return checkpoint_path + JOURNAL_SUFFIX


def relative(path, checkpoint_path):
    """``path`` as the checkpoint stores it: relative to the checkpoint's directory, so a
    moved run folder still resumes (both resolved first)."""
    base = os.path.dirname(os.path.realpath(checkpoint_path))
    return os.path.relpath(os.path.realpath(path), base)


def resolve_recorded(recorded, checkpoint_path):
    """The resolved path of a path a checkpoint recorded: relative to the checkpoint's
    directory (checkpoints of earlier versions stored it absolute: taken as is)."""
    base = os.path.dirname(os.path.realpath(checkpoint_path))
    return os.path.realpath(os.path.join(base, recorded))


class Output:
    """One output of a command: its option, the path given and resolved, its kind."""

    def __init__(self, option, path, kind=LOG, resume=False, protect=True, resumable=None):
        self.option = option
        self.resumable = option in ("--log", "the journal") if resumable is None else resumable
        self.given = path
        self.path = resolve(option, path)
        self.kind = kind
        self.resume = resume
        self.protect = protect
        self.file = None  # the open text file of an appended output
        self.created = False
        self.lock = None  # the lock of a checkpoint (minitaxis.checkpoint.Lock)
        self.stale_pid = None  # a checkpoint's lock taken over from this dead run's PID

    def derived(self):
        """``[(path or glob pattern, what it is)]``: the files this output occupies besides
        itself (a checkpoint: its lock file and the temporaries of a save)."""
        if self.kind != CHECKPOINT:
            return []
        head, base = os.path.split(self.path)
        return [(self.path + LOCK_SUFFIX, "the lock file of"),
                (os.path.join(head, "." + base + ".*.tmp"), "a save temporary of")]

    def describe(self):
        return "%s %s" % (self.option, _shown(self.given))

    # -- appended outputs ----------------------------------------------------------------

    def _open_append(self):
        flags = os.O_RDWR | os.O_APPEND | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC
        existed = os.path.lexists(self.path)
        try:
            fd = os.open(self.path, flags | (0 if existed else os.O_CREAT | os.O_EXCL), 0o644)
        except OSError as e:
            if e.errno == errno.ENXIO:  # a FIFO without a reader: never wait on it
                raise OutputError("%s is a FIFO (named pipe): expected a regular file"
                                  % self.describe())
            if e.errno == errno.EISDIR:
                raise OutputError("%s is a directory: expected a file name"
                                  % self.describe())
            raise OutputError("cannot open %s: %s" % (self.describe(), e.strerror or e))
        self.created = not existed
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                raise OutputError("%s is %s: expected a regular file"
                                  % (self.describe(), _kind_of(st.st_mode)))
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                if e.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                    raise OutputError("cannot lock %s: %s" % (self.describe(),
                                                              e.strerror or e))
                raise OutputError("%s is in use by another run (%s; the same file, maybe "
                                  "through a link): wait for it to end, or stop it"
                                  % (self.describe(), _pid_text(holder_pid(st.st_dev,
                                                                           st.st_ino))))
            if st.st_size and not self.resume:
                raise OutputError("%s holds %d bytes already: %schoose another file (it is "
                                  "never overwritten)" % (
                                      self.describe(), st.st_size,
                                      "pass --resume (with its --checkpoint) to continue that "
                                      "run, or " if self.resumable else ""))
            os.set_blocking(fd, True)
        except BaseException:
            os.close(fd)
            raise
        self.file = os.fdopen(fd, "a", encoding="utf-8", newline="")
        return self.file

    def size(self):
        """The appended output's size in bytes, from its open file."""
        self.file.flush()
        return os.fstat(self.file.fileno()).st_size

    def read(self, limit):
        """The appended output's bytes (at most ``limit``; more is an OutputError), read
        through the locked file, not by its name."""
        size = self.size()
        if size > limit:
            raise OutputError("%s is %d bytes: more than the %d a run reads back"
                              % (self.describe(), size, limit))
        chunks, offset = [], 0
        while offset < size:
            chunk = os.pread(self.file.fileno(), min(1 << 20, size - offset), offset)
            if not chunk:
                break
            chunks.append(chunk)
            offset += len(chunk)
        return b"".join(chunks)

    def cut(self, valid):
        """Cut a torn last line off (the bytes after ``valid``): the one in-place shortening
        of a log, done under its lock, of bytes no decision owns."""
        self.file.flush()
        os.ftruncate(self.file.fileno(), valid)

    # -- checkpoints ---------------------------------------------------------------------

    def _open_checkpoint(self):
        from minitaxis import checkpoint

        st = _stat(self.path)
        if st is not None and not stat.S_ISREG(st.st_mode):
            raise OutputError("%s is %s: expected a checkpoint file name (e.g. run1.json)"
                              % (self.describe(), _kind_of(st.st_mode)))
        if st is not None:
            held, pid = is_held(self.path, lock_file=False)
            if held:  # a live run's log: a save would replace it
                raise OutputError("%s is in use by another run (%s): choose another file"
                                  % (self.describe(), _pid_text(pid)))
        try:
            self.lock = checkpoint.Lock(self.path, self.option.lstrip("-"))
        except checkpoint.LockHeld as e:
            raise OutputError(str(e))
        except OSError as e:
            raise OutputError("cannot write %s: %s" % (self.describe(), e.strerror or e))
        self.stale_pid = self.lock.stale_pid
        if st is not None and not self.resume:
            self.lock.release()
            self.lock = None
            raise OutputError("%s exists: pass --resume to continue that run, or remove it (or "
                              "choose another file) to start afresh" % self.describe())

    def close(self):
        if self.file is not None:
            try:
                self.file.close()
            finally:
                self.file = None
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    def discard(self):
        """Close, and remove the file if this open created it and it is still empty."""
        created = self.created and self.file is not None
        path = self.path
        empty = created and self.size() == 0
        self.close()
        if empty:
            try:
                os.unlink(path)
            except OSError:
                pass


class Outputs:
    """The outputs of one command, checked together, opened together, held to the end.

    ``outs = Outputs(); log = outs.add("--log", path, LOG, resume)``;
    ``outs.open()`` checks every pair (one file, one output), then opens and
    locks each (a refusal closes what was opened and removes what was created);
    ``outs.close()`` (or ``with``) releases them.
    """

    def __init__(self):
        self.items = []

    def add(self, option, path, kind=LOG, resume=False):
        """Register an output (``LOG``, ``CHECKPOINT``, or ``RESERVED``: a path another writer
        makes, such as a bag directory, checked against the others but not opened here)."""
        out = Output(option, path, kind, resume)
        self.items.append(out)
        return out

    def check(self):
        """OutputError naming the first two outputs that are the same file or collide."""
        seen = []
        for out in self.items:
            st = _stat(out.path)
            for other, other_st in seen:
                if out.path == other.path or (st is not None and other_st is not None
                                              and _ident(st) == _ident(other_st)):
                    raise OutputError("%s and %s are the same file: give each output a file "
                                      "of its own" % (other.describe(), out.describe()))
                for a, b in ((out, other), (other, out)):
                    for pattern, what in b.derived():
                        if fnmatch.fnmatchcase(a.path, pattern) or _same(a.path, pattern):
                            raise OutputError("%s is %s %s: choose another file"
                                              % (a.describe(), what, b.describe()))
            seen.append((out, st))

    def open(self):
        self.check()
        opened = []
        try:
            for out in self.items:
                if out.kind == CHECKPOINT:
                    out._open_checkpoint()
                elif out.kind == LOG:
                    out._open_append()
                opened.append(out)
        except BaseException:
            for out in reversed(opened):
                out.discard()
            raise
        return self

    def close(self):
        for out in reversed(self.items):
            out.close()

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc):
        self.close()


def _same(path, other):
    """Whether ``path`` and the existing file ``other`` are one file (device and inode)."""
    if "*" in other:
        return False
    a, b = _stat(path), _stat(other)
    return a is not None and b is not None and _ident(a) == _ident(b)


# -- whole documents ---------------------------------------------------------------------------

def _is_run_output(path):
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        head = os.pread(fd, 1 << 16, 0)
    finally:
        os.close(fd)
    return head.startswith(_RUN_MARKERS[0]) or _RUN_MARKERS[1] in head


def check_document(option, path, protect=True):
    """The resolved path a document may be written to, or OutputError: not a directory,
    FIFO or device, not held by a live run, and (``protect``) not a run's log or
    checkpoint."""
    real = resolve(option, path)
    st = _stat(real)
    if st is None:
        return real
    if not stat.S_ISREG(st.st_mode):
        raise OutputError("%s %s is %s: expected a regular file" % (option, _shown(path),
                                                                     _kind_of(st.st_mode)))
    held, pid = is_held(real)
    if held:
        raise OutputError("%s %s is in use by a run (%s): it is not replaced; choose another "
                          "file" % (option, _shown(path), _pid_text(pid)))
    if protect and _is_run_output(real):
        raise OutputError("%s %s is a run's log or checkpoint: it is not replaced; choose "
                          "another file" % (option, _shown(path)))
    return real


class replacing:
    """``with replacing(option, path) as f``: a file that becomes the whole file ``path``
    (resolved, checked by :func:`check_document`) when the block ends without error:
    written to a temporary file beside it, fsynced, renamed over it. On an error the
    temporary file is removed and ``path`` is as it was. ``binary`` for bytes."""

    def __init__(self, option, path, protect=True, binary=False, encoding="utf-8"):
        self.option, self.given = option, path
        self.path = check_document(option, path, protect)
        self.binary, self.encoding = binary, encoding
        self.file = None
        self._tmp = None

    def __enter__(self):
        head, base = os.path.split(self.path)
        try:
            fd, self._tmp = tempfile.mkstemp(prefix="." + base[:_NAME_MAX] + ".", suffix=".tmp",
                                             dir=head)
        except OSError as e:
            raise OSError(e.errno, "cannot write %s %s: %s" % (self.option, _shown(self.given),
                                                                e.strerror or e))
        self.file = os.fdopen(fd, "wb") if self.binary else \
            os.fdopen(fd, "w", encoding=self.encoding, newline="")
        return self.file

    def __exit__(self, kind, error, tb):
        from minitaxis.checkpoint import sync_directory

        try:
            if kind is None:
                self.file.flush()
                os.fsync(self.file.fileno())
            self.file.close()
            if kind is None:
                os.replace(self._tmp, self.path)
                self._tmp = None
                sync_directory(self.path)
        except OSError as e:
            raise OSError(e.errno, "cannot write %s %s: %s" % (self.option, _shown(self.given),
                                                                e.strerror or e))
        finally:
            if self._tmp is not None:
                try:
                    os.unlink(self._tmp)
                except OSError:
                    pass
        return False


def write_document(option, path, content, protect=True, encoding="utf-8"):
    """Write ``content`` (text, or bytes) as the whole file ``path`` (:class:`replacing`);
    returns the resolved path. OSError (naming the file) if the disk refuses."""
    binary = isinstance(content, bytes)
    with replacing(option, path, protect, binary, encoding) as f:
        f.write(content)
    return os.path.realpath(path)


class Directory:
    """An output directory (``--out DIR``), created and held for the command's life.

    Held by ``flock`` on the directory itself, so a second command writing the same
    directory (through any name) is refused; :meth:`path` confines a name (made safe
    by :func:`file_name`) to it; :meth:`write` writes a document in it.
    """

    def __init__(self, option, path):
        self.option = option
        self.given = path
        self.path = resolve(option, path)
        self._fd = None

    def open(self):
        st = _stat(self.path)
        if st is not None and not stat.S_ISDIR(st.st_mode):
            raise OutputError("%s %s is %s: expected a directory" % (
                self.option, _shown(self.given), _kind_of(st.st_mode)))
        try:
            os.makedirs(self.path, exist_ok=True)
            fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        except OSError as e:
            raise OutputError("cannot write to %s %s: %s" % (self.option, _shown(self.given),
                                                              e.strerror or e))
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            st = os.fstat(fd)
            os.close(fd)
            if e.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                raise OutputError("%s %s is being written by another minitaxis command (%s): "
                                  "wait for it, or choose another directory" % (
                                      self.option, _shown(self.given),
                                      _pid_text(holder_pid(st.st_dev, st.st_ino))))
            raise OutputError("cannot lock %s %s: %s" % (self.option, _shown(self.given),
                                                          e.strerror or e))
        self._fd = fd
        try:
            probe_fd, probe = tempfile.mkstemp(prefix=".minitaxis-write-test.", dir=self.path)
            os.close(probe_fd)
            os.unlink(probe)
        except OSError as e:
            self.close()
            raise OutputError("cannot write to %s %s: %s" % (self.option, _shown(self.given),
                                                              e.strerror or e))
        return self

    def check(self, paths):
        """OutputError now, before any is written, if a file among ``paths`` (inside this
        directory) cannot be replaced: a directory or device there, or a live run's file."""
        for path in paths:
            if os.path.dirname(os.path.realpath(path)) != self.path and \
                    not os.path.realpath(path).startswith(self.path + os.sep):
                raise OutputError("%s file %s is outside %s" % (self.option, _shown(path),
                                                                _shown(self.given)))
            check_document("%s file" % self.option, path, protect=False)

    def path_of(self, name):
        """The path of the file ``name`` (made safe: :func:`file_name`) in this directory."""
        return os.path.join(self.path, file_name(name))

    def write(self, name, content, protect=False):
        """Write the document ``name`` (made safe) in this directory; its path."""
        return write_document("%s file" % self.option, self.path_of(name), content, protect)

    def replacing(self, name, protect=False, binary=False):
        """:class:`replacing` for the file ``name`` (made safe) in this directory."""
        return replacing("%s file" % self.option, self.path_of(name), protect, binary)

    def close(self):
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc):
        self.close()


_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def file_name(text, default="unnamed"):
    """A file name made from text read from a file (a scenario's name, a label): letters,
    digits, ``.``, ``_`` and ``-`` only (anything else becomes ``_``), no leading dot or
    dash, at most 100 characters: never a path, never ``..``."""
    name = _UNSAFE.sub("_", text if isinstance(text, str) else str(text)).lstrip(".-")
    name = name[:_NAME_MAX]
    return name or default


def unique_names(texts):
    """``{text: file name}`` for distinct texts: :func:`file_name` of each, made unique with
    ``-2``, ``-3``... where two texts give the same name."""
    out, used = {}, set()
    for text in texts:
        base = file_name(text)
        name, k = base, 1
        while name.lower() in used:
            k += 1
            name = "%s-%d" % (base[:_NAME_MAX - 8], k)
        used.add(name.lower())
        out[text] = name
    return out
