"""Option handling shared by the subcommands: ``--param``, ``--config``, errors.

Settings are flat ``NAME=VALUE`` pairs; a TOML config file holds the same
names at its top level. Each subcommand routes names to the group that owns
them (learner, motion, loop, scenario, ...) with
:func:`minitaxis.cli.settings_use.split_settings`.
"""

import json
import math

from minitaxis import files, limits
from minitaxis.cli import settings_use
from minitaxis.cli.settings_use import LEARNER_GROUPS
from minitaxis.errors import BadParameter, UsageError
from minitaxis.setting import check_number


MAX_INT_VALUE = 2 ** 63
"""The largest integer magnitude a setting may hold (a float beyond it is accepted as a
float and checked by the setting's own range)."""

MAX_RUNS = 100000
"""The most simulated runs (scenarios x starts x seeds) one ``sim`` or ``compare`` takes:
the runs and their result rows are held in memory."""



MAX_MESSAGE = 500
"""The longest error line a command prints, characters (a message quoting a file's bytes or
a huge value is cut there, saying so)."""


def one_line(text, limit=MAX_MESSAGE):
    """``text`` as one line of at most ``limit`` characters: its first line, cut, saying how
    long it was (a NUL-filled log once made an 80 KB message)."""
    text = str(text)
    lines = text.strip().splitlines() or [""]
    first = lines[0]
    if len(first) > limit or len(lines) > 1:
        more = len(text) - len(first[:limit])
        return "%s... (%d more characters)" % (first[:limit], more) if more > 0 else first
    return first


def _shorten(text, keep=40):
    return text if len(text) <= keep else "%s...(%d characters)" % (text[:keep], len(text))


def parse_value(text):
    """``"0.5"`` -> 0.5, ``"3"`` -> 3, ``"true"`` -> True, otherwise the string."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            value = kind(text)
        except ValueError:
            continue
        if isinstance(value, float) and not math.isfinite(value):
            raise UsageError("value %r is not finite" % (_shorten(text),))
        if isinstance(value, int) and abs(value) > MAX_INT_VALUE:
            raise UsageError("value %r is out of range: expected a number of magnitude "
                             "at most %g" % (_shorten(text), MAX_INT_VALUE))
        return value
    return text


def parse_params(pairs):
    """``["a=1", "b=x"]`` -> ``{"a": 1, "b": "x"}``; malformed pairs are a UsageError."""
    out = {}
    for pair in pairs or ():
        name, sep, value = pair.partition("=")
        name = name.strip()
        if not sep or not name or not value.strip():
            raise UsageError("--param %r is malformed: expected NAME=VALUE" % pair)
        try:
            out[name] = parse_value(value.strip())
        except UsageError as e:  # name the setting as well as the value
            raise UsageError("--param %s: %s" % (_shorten(name), e))
    return out


def read_small_file(path, what, limit=files.MAX_FILE_BYTES):
    """:func:`minitaxis.files.read_bytes`, its error as a UsageError."""
    try:
        return files.read_bytes(path, what, limit)
    except BadParameter as e:
        raise UsageError(str(e))


def load_config(path):
    """The top-level settings of a TOML file; unreadable or invalid is a UsageError.

    Only a regular file (at most :data:`minitaxis.files.MAX_FILE_BYTES`, UTF-8, a BOM allowed;
    read by :func:`minitaxis.files.load_toml`) holding top-level
    ``name = value`` pairs of booleans, integers, finite floats or strings.
    """
    try:
        settings = files.load_toml(path, "config")
    except BadParameter as e:
        raise UsageError(str(e))
    for key, value in settings.items():
        if isinstance(value, dict):
            raise UsageError("config %r: table [%s] is not supported: put the settings at "
                             "the top level (the --param names)" % (path, key))
        if isinstance(value, float) and not math.isfinite(value):
            raise UsageError("config %r: %s = %r is not finite" % (path, key, value))
        if isinstance(value, int) and not isinstance(value, bool) and \
                abs(value) > MAX_INT_VALUE:
            raise UsageError("config %r: %s = %s is out of range: expected a number of "
                             "magnitude at most %g" % (path, key, _shorten(str(value)),
                                                       MAX_INT_VALUE))
        if not isinstance(value, (bool, int, float, str)):
            raise UsageError("config %r: %s = %r is a %s: expected a number, true/false or a "
                             "string" % (path, key, value, type(value).__name__))
    return settings


def gather_settings(args):
    """``--config`` then ``--param`` (which wins) merged into one dict."""
    settings = {}
    if path_option("--config", getattr(args, "config", None)):
        settings.update(load_config(args.config))
    settings.update(parse_params(getattr(args, "param", None)))
    return settings


def add_setting_options(parser, kinds="learner, motion, interval or scenario"):
    """Add ``--param NAME=VALUE`` (repeatable) and ``--config FILE.toml``.

    ``kinds`` says which settings the command accepts, for its ``--help``.
    """
    parser.add_argument("--param", action="append", metavar="NAME=VALUE", default=[],
                        help="set a %s setting (repeatable); `minitaxis sim --help` "
                             "lists the names" % kinds)
    parser.add_argument("--config", metavar="FILE.toml",
                        help="read settings from a TOML file (same names as --param; "
                             "--param wins); the file of any command (sim, compare, run, "
                             "twin, tune --out) is taken: the settings this command does not "
                             "use are named in one line")


def add_group(parser, title, options):
    """A group ``title`` of ``parser``'s options (a section of ``--help``) holding
    ``options``, ``(flag, settings)`` pairs added in order as ``add_argument(flag,
    **settings)``; returns the group."""
    g = parser.add_argument_group(title)
    for flag, settings in options:
        g.add_argument(flag, **settings)
    return g


def int_option(option, text, low=None):
    """``text`` as an int for ``option``, at least ``low``; else a UsageError."""
    try:
        value = int(text)
    except (TypeError, ValueError, OverflowError):
        raise UsageError("%s %r is not an integer" % (option, _shorten(str(text))))
    if low is not None and value < low:
        raise UsageError("%s %r is out of range: expected an integer >= %d" % (option, text, low))
    return value


def _number_text(option, value, expected):
    """``value`` (text or number) as a float for ``option``, or a UsageError."""
    if isinstance(value, bool):
        raise UsageError("%s %r is invalid: expected %s" % (option, value, expected))
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise UsageError("%s %s is invalid: expected %s"
                         % (option, _shorten(repr(value)), expected))


def option_error(e, option):
    """A BadParameter about ``option`` as the UsageError a command prints: ``--every -1 is
    ...`` as an option is written, rather than ``--every=-1``."""
    text = str(e)
    if option.startswith("--") and text.startswith(option + "="):
        text = option + " " + text[len(option) + 1:]
    return UsageError(text)


def _limit(check, option, value):
    """``check(value, option)`` of :mod:`minitaxis.limits`, its refusal a UsageError."""
    try:
        return check(value, option)
    except BadParameter as e:
        raise option_error(e, option)


def seconds_option(option, value):
    """``value`` (text or number) as seconds > 0 for ``option`` (a duration, at most
    :data:`minitaxis.limits.MAX_ELAPSED_S`); ``None`` stays ``None``."""
    if value is None:
        return None
    seconds = _number_text(option, value, "a number of seconds > 0")
    try:
        return check_number(option, seconds, 0.0, limits.MAX_ELAPSED_S, low_open=True,
                                   expected="seconds > 0")
    except BadParameter as e:
        raise option_error(e, option)


def timeout_option(option, value):
    """``value`` as a timeout, wait or age for ``option``: 0 < x <= a day
    (:func:`minitaxis.limits.timeout`); ``None`` stays ``None``."""
    if value is None:
        return None
    return _limit(limits.timeout, option, _number_text(option, value, limits.TIMEOUT_RANGE))


def interval_option(option, value):
    """``value`` as a decision interval in seconds (:func:`minitaxis.limits.interval`)."""
    if value is None:
        return None
    return _limit(limits.interval, option, _number_text(option, value, limits.INTERVAL_RANGE))


def duration_option(option, value, interval):
    """``value`` as a run's duration at ``interval``: at most
    :data:`~minitaxis.limits.MAX_DECISIONS` decisions (:func:`minitaxis.limits.duration`)."""
    if value is None:
        return None
    seconds = _number_text(option, value, "a number of seconds > 0")
    try:
        return limits.duration(seconds, interval, option)
    except BadParameter as e:
        raise option_error(e, option)


def path_option(option, value):
    """``value`` unless it is an empty path (which would silently mean "nothing")."""
    if value is not None and not value.strip():
        raise UsageError("%s %r is empty: expected a file or directory name" % (option, value))
    return value


def shown_path(path):
    """``path`` printable on a strict UTF-8 stream: the bytes of a name that is not valid
    UTF-8 (a surrogate-escaped one) shown as backslash escapes."""
    try:
        raw = path.encode("utf-8", "surrogateescape")
    except UnicodeEncodeError:  # a lone surrogate no file name decodes to
        return path.encode("utf-8", "backslashreplace").decode("utf-8")
    return raw.decode("utf-8", "backslashreplace")


def choice_option(option, value, choices):
    """``value`` if it is one of ``choices``; else a UsageError naming them."""
    if value not in choices:
        raise UsageError("%s %r is unknown: expected one of %s" % (option, value, ", ".join(choices)))
    return value


def add_room_option(parser, repeatable=True):
    """Add ``--room FILE.toml`` (a room file, :mod:`sim.rooms`; repeatable by default)."""
    parser.add_argument(
        "--room", action="append" if repeatable else "store", metavar="FILE.toml",
        default=[] if repeatable else None,
        help="a room file: lamps, arena, sensor model and starts (see docs/rooms.md; the "
             "thesis scenarios are such files under sim/data/rooms/)%s" % (
                 "; repeatable, run beside any --scenario (without --scenario, only the "
                 "rooms run)" if repeatable else ""))


def load_rooms(paths, taken=()):
    """``{name: (absolute path, Room)}`` of the room files ``paths``; UsageError on a bad
    file (one line naming it and the key) or two rooms of one name (or one of ``taken``)."""
    from minitaxis.errors import BadParameter
    import os

    from sim import rooms

    out = {}
    for path in paths or ():
        path_option("--room", path)
        try:
            room = rooms.load(path)
        except BadParameter as e:
            raise UsageError(str(e))
        if room.name in out or room.name in taken:
            raise UsageError("--room %r: a room or scenario named %r is already chosen: give "
                             "the room a name of its own (name = \"...\" in the file)"
                             % (path, room.name))
        out[room.name] = (os.path.abspath(path), room)
    return out


def plan_study(args, settings, unused=None):
    """What ``sim`` and ``compare`` share: scenarios and rooms, seeds, duration, settings.

    Validates ``--scenario``, ``--room``, ``--seeds``, ``--seed``,
    ``--duration`` and ``settings`` (learner, motion, loop and scenario
    settings, :mod:`minitaxis.cli.settings_use`) and builds each scenario (a
    room file's under its name, with the setting ``room`` naming the file).
    Returns ``(names, seeds, seed, duration, groups, interval, scenarios, own)``:
    ``scenarios[name]`` the built scenario and ``own[name]`` the settings that
    apply to it. A scenario setting that applies to none of the chosen scenarios
    is not used: its clause goes to the list ``unused`` (when None, the command
    says it in one line itself).
    """
    from minitaxis.errors import BadParameter
    from minitaxis.loop import DEFAULT_INTERVAL_S
    from sim import rooms as rooms_mod
    from sim import scenarios as sc

    path_option("--out", getattr(args, "out", None))
    room_paths = getattr(args, "room", None) or []
    names = list(dict.fromkeys(args.scenario)) or ([] if room_paths else list(sc.NAMES))
    for name in names:
        if name not in sc.NAMES:
            raise UsageError("unknown scenario %r: expected one of %s"
                             % (name, ", ".join(sc.NAMES)))
    files = load_rooms(room_paths, names)
    names += list(files)
    seeds = int_option("--seeds", args.seeds, 1)
    if seeds > MAX_RUNS:
        raise UsageError("--seeds %r is too many: expected at most %d runs in all"
                         % (args.seeds, MAX_RUNS))
    seed = int_option("--seed", args.seed)
    if abs(seed) > MAX_INT_VALUE:
        raise UsageError("--seed %r is out of range: expected an integer of magnitude at most "
                         "2**63" % (_shorten(str(args.seed)),))
    def names_of(name):
        if name in files:
            return rooms_mod.setting_names(files[name][1])
        return sc.setting_names(name)

    scenario_names = sorted(set(n for name in names for n in names_of(name)))
    groups = settings_use.split_settings(settings, LEARNER_GROUPS + (("scenario",
                                                         settings_use.scenario_names()),))
    other = settings_use.clause("settings of other scenarios", "theirs", ", ".join(names),
                                [n for n in groups["scenario"] if n not in scenario_names])
    if unused is not None:
        unused.append(other)
    else:
        settings_use.note(getattr(args, "command", None) or "sim", [other])
    interval = groups["loop"].get("interval", DEFAULT_INTERVAL_S)
    if isinstance(interval, str):  # a setting of TOML or --param text that is not a number
        raise UsageError("interval=%s is invalid: expected %s"
                         % (_shorten(repr(interval)), limits.INTERVAL_RANGE))
    interval = _limit(limits.interval, "interval", interval)
    duration = duration_option("--duration", args.duration, interval)
    scenarios, own = {}, {}
    for name in names:
        own[name] = dict((k, v) for k, v in groups["scenario"].items() if k in names_of(name))
        if name in files:
            own[name][sc.ROOM] = files[name][0]
        try:
            scenarios[name] = sc.scenario(name, **own[name])  # checks the sensor too
        except BadParameter as e:
            raise UsageError("scenario %s: %s" % (name, e))
    runs = sum(len(scenarios[name].starts) for name in names) * seeds
    if runs > MAX_RUNS:
        raise UsageError("%d scenario starts x --seeds %d is %d runs: expected at most %d"
                         % (runs // seeds, seeds, runs, MAX_RUNS))
    return names, seeds, seed, duration, groups, float(interval), scenarios, own


def dumps(obj):
    """JSON for stdout: stable key order, no NaN."""
    return json.dumps(obj, sort_keys=True, allow_nan=False, indent=2)
