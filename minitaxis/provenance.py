"""A run's provenance: what produced a log, as ``#`` comment lines in the log itself.

``minitaxis run`` starts its log (and the journal beside its checkpoint) with a
block of comment lines, and a resumed run appends one more block before its
first row, so the log says which controller, settings, seed, package version,
sensor and drive produced each of its rows::

    # minitaxis run: started 2026-05-01T12:00:00+00:00
    # version: "0.1.0"
    # controller: "learner"
    # settings: {"discount": 0.73, ..., "interval": 1.5}
    # seed: 4
    # interval: 1.5
    # sensor: ["tsl2591:7"]
    # drive: "create3:/robot_1"
    t,x,y,heading,reading,phase,state,action,reward,hazard
    ...
    # minitaxis run: resumed after decision 120, 2026-05-01T12:10:00+00:00
    # version: "0.1.0"
    ...

Every value is JSON (:data:`KEYS`; ``sensor`` is a list: two specs, left then
right, for a controller that reads two sensors). A line that starts with
``#`` is a comment wherever it stands, so ordinary tools read the log by
skipping them: pandas ``read_csv(path, comment="#")``, R ``read.csv(path,
comment.char="#")``, Python ``csv.DictReader(l for l in f if not
l.startswith("#"))``. :func:`parse` turns a log's comment lines back into
blocks; a comment line it does not know (a person's note) is kept as such.

Standard library only (``json``); CPython (the robot's side).
"""

import json

__all__ = ["KEYS", "MARK", "block", "parse", "Block"]

MARK = "minitaxis run:"  # the first line of a block: "# minitaxis run: started ..."
KEYS = ("version", "controller", "settings", "seed", "interval", "sensor", "drive")
"""What a block records, in order: the package version, the controller's registry name,
every setting it runs with (its own, the motion's, the interval), the master seed, the
decision interval in s, the sensor spec(s) and the drive spec."""


def block(info, started, resumed_after=None):
    """The comment lines (text, each ending in a newline) of one session: ``info`` holds
    :data:`KEYS`; ``started`` an ISO 8601 time; ``resumed_after`` the decisions taken
    before this session (None: the run starts here)."""
    missing = [k for k in KEYS if k not in info]
    if missing:
        raise ValueError("provenance lacks %s" % ", ".join(missing))
    head = ("started %s" % started if resumed_after is None else
            "resumed after decision %d, %s" % (resumed_after, started))
    lines = ["# %s %s\n" % (MARK, head)]
    for key in KEYS:
        lines.append("# %s: %s\n" % (key, json.dumps(info[key], sort_keys=True,
                                                     allow_nan=False)))
    return "".join(lines)


class Block:
    """One session's provenance read back: ``info`` ``{key: value}``, ``started`` (the
    text after "started"/"resumed after decision N,"), ``resumed_after`` (None for the
    first session), ``line`` (where the block starts, 1-based)."""

    __slots__ = ("info", "started", "resumed_after", "line")

    def __init__(self, started, resumed_after, line):
        self.info = {}
        self.started = started
        self.resumed_after = resumed_after
        self.line = line

    def __repr__(self):
        return "Block(line %d, %r)" % (self.line, self.info)


def _head(text, line):
    rest = text[len(MARK):].strip()
    if rest.startswith("started "):
        return Block(rest[len("started "):], None, line)
    if rest.startswith("resumed after decision "):
        number, _, started = rest[len("resumed after decision "):].partition(",")
        if number.strip().isdigit():
            return Block(started.strip(), int(number), line)
    raise ValueError("line %d: %r is not a provenance block's first line" % (line, text))


def parse(comments):
    """``(blocks, notes)`` of a log's comment lines: ``comments`` are ``(line number, text
    after the '#')`` pairs; ``blocks`` the :class:`Block` s in order, ``notes`` the other
    comment lines' ``(line, text)``. A known key whose value is not JSON is a ValueError
    naming the line."""
    blocks, notes = [], []
    for line, raw in comments:
        text = raw.strip()
        if text.startswith(MARK):
            blocks.append(_head(text, line))
            continue
        key, sep, value = text.partition(":")
        if blocks and sep and key in KEYS and key not in blocks[-1].info:
            try:
                blocks[-1].info[key] = json.loads(value)
            except ValueError:
                raise ValueError("line %d: %s %r is not JSON" % (line, key, value.strip()))
            continue
        notes.append((line, raw))
    return blocks, notes
