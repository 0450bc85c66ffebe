"""Small input files read strictly: regular files only, bounded in size, UTF-8 (a BOM allowed).

The one reader behind every file a user hands the command line: ``--config``
and tuned-presets TOML, light-profile CSV. A directory, a device such as
``/dev/zero`` or a FIFO is refused before it is opened (instead of read
forever, or waited on); a file over its limit is refused before it is parsed.
Every error is one :class:`~minitaxis.errors.BadParameter` line naming the
file. CPython only (not one of the board files).
"""

import os
import stat

from minitaxis.errors import BadParameter

__all__ = ["MAX_FILE_BYTES", "BOM", "read_bytes", "read_text", "load_toml"]

MAX_FILE_BYTES = 1 << 20
"""The largest input file read, bytes (1 MiB: a config, presets or profile is a few kB)."""

BOM = b"\xef\xbb\xbf"  # a UTF-8 byte-order mark, as spreadsheets and some editors save


def _expected(expected):
    return ": expected " + expected if expected else ""


def read_bytes(path, what, limit=MAX_FILE_BYTES, expected=""):
    """The bytes of the regular file ``path`` (at most ``limit``), a leading BOM removed.

    ``what`` names the file in messages ("config", "profile"); ``expected``, if
    given, says what the file should hold.
    """
    try:
        if os.path.exists(path) and not os.path.isfile(path):  # never open a FIFO or device
            raise BadParameter("%s %r is not a regular file%s" % (what, path, _expected(expected)))
        with open(path, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise BadParameter("%s %r is not a regular file%s"
                                   % (what, path, _expected(expected)))
            data = f.read(limit + 1)
    except OSError as e:
        raise BadParameter("cannot read %s %r: %s" % (what, path, e.strerror or e))
    except ValueError as e:  # a path with a NUL byte
        raise BadParameter("cannot read %s %r: %s" % (what, path, e))
    if len(data) > limit:
        raise BadParameter("%s %r is larger than %d bytes%s"
                           % (what, path, limit, _expected(expected)))
    return data[len(BOM):] if data.startswith(BOM) else data


def read_text(path, what, limit=MAX_FILE_BYTES, expected=""):
    """:func:`read_bytes` decoded as UTF-8; bytes that are not UTF-8 are one error line."""
    data = read_bytes(path, what, limit, expected)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise BadParameter("%s %r is not UTF-8 text: byte %d (%r) is invalid%s"
                           % (what, path, e.start, data[e.start:e.start + 1], _expected(expected)))


def load_toml(path, what, limit=MAX_FILE_BYTES):
    """The TOML document in ``path`` as a dict; anything unreadable is one error line."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    text = read_text(path, what, limit)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise BadParameter("%s %r is not valid TOML: %s" % (what, path, e))
    except RecursionError:
        raise BadParameter("%s %r is not valid TOML: nested too deeply" % (what, path))
    except ValueError as e:  # e.g. an integer of more digits than Python converts
        raise BadParameter("%s %r holds a value Python cannot read: %s" % (what, path, e))
