"""Option handling shared by the subcommands: ``--param``, ``--config``, errors.

Settings are flat ``NAME=VALUE`` pairs; a TOML config file holds the same
names at its top level. Each subcommand routes names to the group that owns
them (learner, motion, loop, scenario, ...) with :func:`split_settings`.
"""

import json
import math

from minitaxis import motion, params
from minitaxis.errors import UsageError  # noqa: F401 (defined there so hal can raise it too)

LOOP_NAMES = ("interval",)

# Groups every command that runs the learner understands.
LEARNER_GROUPS = (("learner", params.NAMES), ("motion", motion.NAMES), ("loop", LOOP_NAMES))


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
            raise UsageError("value %r is not finite" % text)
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
        out[name] = parse_value(value.strip())
    return out


def load_config(path):
    """The top-level settings of a TOML file; unreadable or invalid is a UsageError."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except OSError as e:
        raise UsageError("cannot read config %r: %s" % (path, e.strerror or e))
    except tomllib.TOMLDecodeError as e:
        raise UsageError("config %r is not valid TOML: %s" % (path, e))
    for key, value in data.items():
        if isinstance(value, dict):
            raise UsageError("config %r: table [%s] is not supported: put the settings at "
                             "the top level (the --param names)" % (path, key))
    return data


def gather_settings(args):
    """``--config`` then ``--param`` (which wins) merged into one dict."""
    settings = {}
    if getattr(args, "config", None):
        settings.update(load_config(args.config))
    settings.update(parse_params(getattr(args, "param", None)))
    return settings


def split_settings(settings, groups):
    """Route ``settings`` into ``{group: {name: value}}``; unknown names are a UsageError.

    ``groups`` is a sequence of ``(group, names)``.
    """
    out = dict((group, {}) for group, _ in groups)
    for name, value in settings.items():
        for group, names in groups:
            if name in names:
                out[group][name] = value
                break
        else:
            known = sorted(n for _, names in groups for n in names)
            raise UsageError("unknown setting %r: expected one of %s" % (name, ", ".join(known)))
    return out


def add_setting_options(parser, kinds="learner, motion, interval or scenario"):
    """Add ``--param NAME=VALUE`` (repeatable) and ``--config FILE.toml``.

    ``kinds`` says which settings the command accepts, for its ``--help``.
    """
    parser.add_argument("--param", action="append", metavar="NAME=VALUE", default=[],
                        help="set a %s setting (repeatable); `minitaxis sim --help` "
                             "lists the names" % kinds)
    parser.add_argument("--config", metavar="FILE.toml",
                        help="read settings from a TOML file (same names as --param; "
                             "--param wins)")


def int_option(option, text, low=None):
    """``text`` as an int for ``option``, at least ``low``; else a UsageError."""
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise UsageError("%s %r is not an integer" % (option, text))
    if low is not None and value < low:
        raise UsageError("%s %r is out of range: expected an integer >= %d" % (option, text, low))
    return value


def seconds_option(option, value):
    """``value`` (text or number) as seconds > 0 for ``option``; ``None`` stays ``None``."""
    if value is None:
        return None
    if isinstance(value, bool):
        raise UsageError("%s %r is invalid: expected a number of seconds > 0" % (option, value))
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        raise UsageError("%s %r is invalid: expected a number of seconds > 0" % (option, value))
    if not (math.isfinite(seconds) and seconds > 0.0):
        raise UsageError("%s %r is invalid: expected seconds > 0" % (option, value))
    return seconds


def choice_option(option, value, choices):
    """``value`` if it is one of ``choices``; else a UsageError naming them."""
    if value not in choices:
        raise UsageError("%s %r is unknown: expected one of %s" % (option, value, ", ".join(choices)))
    return value


def plan_study(args, settings):
    """What ``sim`` and ``compare`` share: scenarios, seeds, duration and settings.

    Validates ``--scenario``, ``--seeds``, ``--seed``, ``--duration`` and
    ``settings`` (learner, motion, loop and the chosen scenarios' settings) and
    builds each scenario. Returns ``(names, seeds, seed, duration, groups,
    interval, scenarios, own)``: ``scenarios[name]`` the built scenario and
    ``own[name]`` the settings that apply to it.
    """
    from minitaxis.errors import BadParameter
    from minitaxis.loop import DEFAULT_INTERVAL_S
    from sim import scenarios as sc

    names = list(dict.fromkeys(args.scenario)) or list(sc.NAMES)
    for name in names:
        if name not in sc.NAMES:
            raise UsageError("unknown scenario %r: expected one of %s"
                             % (name, ", ".join(sc.NAMES)))
    seeds = int_option("--seeds", args.seeds, 1)
    seed = int_option("--seed", args.seed)
    duration = seconds_option("--duration", args.duration)
    scenario_names = sorted(set(n for name in names for n in sc.setting_names(name)))
    groups = split_settings(settings, LEARNER_GROUPS + (("scenario", scenario_names),))
    interval = groups["loop"].get("interval", DEFAULT_INTERVAL_S)
    if isinstance(interval, bool) or not isinstance(interval, (int, float)) \
            or not (math.isfinite(interval) and interval > 0):
        raise UsageError("interval=%r is invalid: expected seconds > 0" % (interval,))
    scenarios, own = {}, {}
    for name in names:
        own[name] = dict((k, v) for k, v in groups["scenario"].items()
                         if k in sc.setting_names(name))
        try:
            scenarios[name] = sc.scenario(name, **own[name])
        except BadParameter as e:
            raise UsageError("scenario %s: %s" % (name, e))
    return names, seeds, seed, duration, groups, float(interval), scenarios, own


def dumps(obj):
    """JSON for stdout: stable key order, no NaN."""
    return json.dumps(obj, sort_keys=True, allow_nan=False, indent=2)
