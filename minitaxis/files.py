"""Input files read strictly: regular files only, bounded in size, UTF-8 (a BOM allowed).

The one reader behind every file a user or another run can hand us:
``--config`` and presets TOML, light-profile CSV, ``summary.json``, run
checkpoints, traces and journals. A directory, a device such as ``/dev/zero``
or a FIFO is refused before it is opened (instead of read forever, or waited
on: the file is opened non-blocking and checked again by its descriptor); a
file over its limit is refused before it is parsed. JSON and TOML are read
with their numbers checked (no NaN or infinity, no integer beyond 2**63) and
their nesting bounded (:data:`MAX_DEPTH`). A name read from a file is used as
a path only through :func:`member` (a plain file name inside a directory).
Every error is one :class:`~minitaxis.errors.BadParameter` line naming the
file. CPython only (not one of the board files).
"""

import json
import os
import stat

from minitaxis.errors import BadParameter

__all__ = ["MAX_FILE_BYTES", "MAX_DEPTH", "MAX_INT", "BOM", "read_bytes", "read_text",
           "load_toml", "load_json", "member", "check_tree"]

MAX_FILE_BYTES = 1 << 20
"""The largest input file read, bytes (1 MiB: a config, presets or profile is a few kB)."""
MAX_DEPTH = 32
"""The deepest nesting of lists and tables a JSON or TOML file may hold (ours hold 4)."""
MAX_INT = 2 ** 63
"""The largest integer magnitude a file may hold."""
_SHOWN = 60
_PATH_SHOWN = 200

BOM = b"\xef\xbb\xbf"  # a UTF-8 byte-order mark, as spreadsheets and some editors save


def _expected(expected):
    return ": expected " + expected if expected else ""


def shown(value, keep=_SHOWN):
    """``repr(value)`` cut to ``keep`` characters (a path, a value read from a file)."""
    text = repr(value)
    if len(text) <= keep:
        return text
    return "%s...(%d characters)" % (text[:keep], len(value) if isinstance(value, (str, bytes))
                                     else len(text))


def _kind(mode):
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "a special file"


def read_bytes(path, what, limit=MAX_FILE_BYTES, expected=""):
    """The bytes of the regular file ``path`` (at most ``limit``), a leading BOM removed.

    ``what`` names the file in messages ("config", "profile"); ``expected``, if
    given, says what the file should hold.
    """
    try:
        if os.path.exists(path) and not os.path.isfile(path):  # never open a FIFO or device
            raise BadParameter("%s %s is not a regular file (%s)%s"
                               % (what, shown(path, _PATH_SHOWN), _kind(os.stat(path).st_mode),
                                  _expected(expected)))
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)  # a FIFO cannot block
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise BadParameter("%s %s is not a regular file%s"
                                   % (what, shown(path, _PATH_SHOWN), _expected(expected)))
            data = f.read(limit + 1)
    except BadParameter:
        raise
    except OSError as e:
        raise BadParameter("cannot read %s %s: %s" % (what, shown(path, _PATH_SHOWN), e.strerror or e))
    except ValueError as e:  # a path with a NUL byte
        raise BadParameter("cannot read %s %s: %s" % (what, shown(path, _PATH_SHOWN), e))
    if data is None:  # pragma: no cover - a regular file never reads as "would block"
        data = b""
    if len(data) > limit:
        raise BadParameter("%s %s is larger than %d bytes%s"
                           % (what, shown(path, _PATH_SHOWN), limit, _expected(expected)))
    return data[len(BOM):] if data.startswith(BOM) else data


def read_text(path, what, limit=MAX_FILE_BYTES, expected=""):
    """:func:`read_bytes` decoded as UTF-8; bytes that are not UTF-8 are one error line."""
    data = read_bytes(path, what, limit, expected)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise BadParameter("%s %s is not UTF-8 text: byte %d (%r) is invalid%s"
                           % (what, shown(path, _PATH_SHOWN), e.start, data[e.start:e.start + 1],
                              _expected(expected)))


def load_toml(path, what, limit=MAX_FILE_BYTES):
    """The TOML document in ``path`` as a dict, its numbers and nesting checked
    (:func:`check_tree`); anything unreadable is one error line."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    text = read_text(path, what, limit)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise BadParameter("%s %s is not valid TOML: %s" % (what, shown(path, _PATH_SHOWN), _line(e)))
    except RecursionError:
        raise BadParameter("%s %s is not valid TOML: nested too deeply" % (what, shown(path, _PATH_SHOWN)))
    except ValueError as e:  # e.g. an integer of more digits than Python converts
        raise BadParameter("%s %s holds a value Python cannot read: %s"
                           % (what, shown(path, _PATH_SHOWN), _line(e)))
    check_tree(doc, "%s %s" % (what, shown(path, _PATH_SHOWN)))
    return doc


def _line(e):
    text = (str(e).strip().splitlines() or [type(e).__name__])[0]
    return text if len(text) <= 200 else text[:200] + "..."


def _json_int(text):
    if len(text.lstrip("-")) > 19 or abs(int(text)) > MAX_INT:
        raise ValueError("the integer %s is out of range: expected a magnitude at most 2**63"
                         % (text if len(text) <= 24 else text[:20] + "...(%d digits)" % len(text)))
    return int(text)


def _json_float(text):
    value = float(text)
    if value - value != 0.0:
        raise ValueError("the number %s is not finite" % (text[:24],))
    return value


def _json_constant(name):
    raise ValueError("%s is not a number JSON can hold" % name)


def load_json(path, what, limit=MAX_FILE_BYTES, expected=""):
    """The JSON document in ``path``: a regular file of at most ``limit`` bytes, UTF-8,
    every number finite, every integer within 2**63, nested at most :data:`MAX_DEPTH`
    levels; anything else is one :class:`BadParameter` line naming the file."""
    text = read_text(path, what, limit, expected)
    if not text.strip():
        raise BadParameter("%s %s is empty%s" % (what, shown(path, _PATH_SHOWN),
                                                 _expected(expected or "a JSON document")))
    try:
        doc = json.loads(text, parse_int=_json_int, parse_float=_json_float,
                         parse_constant=_json_constant)
    except RecursionError:
        raise BadParameter("%s %s is not valid JSON: nested more than %d levels deep"
                           % (what, shown(path, _PATH_SHOWN), MAX_DEPTH))
    except ValueError as e:  # json.JSONDecodeError and the number checks above
        raise BadParameter("%s %s is not valid JSON: %s%s" % (what, shown(path, _PATH_SHOWN), _line(e),
                                                             _expected(expected)))
    check_tree(doc, "%s %s" % (what, shown(path, _PATH_SHOWN)))
    return doc


def check_tree(doc, where, max_depth=MAX_DEPTH):
    """BadParameter unless ``doc`` (parsed JSON or TOML) nests at most ``max_depth`` levels
    and holds only finite numbers and integers within 2**63 (checked without recursion);
    the message names the key that holds the bad value."""
    stack = [(doc, 1, "")]
    while stack:
        node, depth, key = stack.pop()
        if isinstance(node, (dict, list)):
            if depth > max_depth:
                raise BadParameter("%s is nested more than %d levels deep (at %s)"
                                   % (where, max_depth, shown(key or "the top")))
            items = node.items() if isinstance(node, dict) else enumerate(node)
            stack.extend((child, depth + 1, _key(key, k)) for k, child in items)
        elif isinstance(node, float):
            if node - node != 0.0:
                raise BadParameter("%s: %s=%r is invalid: expected a finite number"
                                   % (where, key or "value", node))
        elif isinstance(node, int) and not isinstance(node, bool) and abs(node) > MAX_INT:
            raise BadParameter("%s: %s=%s is out of range: expected a magnitude at most 2**63"
                               % (where, key or "value",
                                  "(an integer of %d digits)" % len(str(abs(node)))))


def _key(prefix, k):
    if isinstance(k, int):
        return "%s[%d]" % (prefix, k)
    k = k if len(k) <= 40 else k[:40] + "..."
    return "%s.%s" % (prefix, k) if prefix else k


def member(directory, name, what="file"):
    """``directory/name`` for a ``name`` read from a file, which must be a plain file name
    (no directory part, not ``.`` or ``..``, no NUL, at most 255 bytes); else BadParameter.
    A name a file hands us never leads outside ``directory``."""
    if not isinstance(name, str) or not name or name in (".", "..") or "/" in name \
            or "\x00" in name or os.sep in name or len(name.encode("utf-8", "replace")) > 255:
        raise BadParameter("%s name %s is not a plain file name in %s: expected a name such as "
                           "'run-1.csv', without a directory" % (what, shown(name),
                                                                 shown(directory, _PATH_SHOWN)))
    return os.path.join(directory, name)
