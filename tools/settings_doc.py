"""``docs/settings.md``: every controller and every setting, written from the code's own records.

    python tools/settings_doc.py            # write docs/settings.md
    python tools/settings_doc.py --check    # exit 1 if the file is not what the code says

The tables come from the registry (:mod:`minitaxis.controllers`) and the
:class:`minitaxis.setting.Setting` records of the learner, the motion
primitives, the loop, each controller and each scenario; ``tests/test_docs.py``
fails when the file and the code disagree, so the page cannot drift.
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from minitaxis import controllers, loop, motion, params  # noqa: E402
from sim import scenarios  # noqa: E402

PAGE = ROOT / "docs" / "settings.md"


def _cell(text):
    return str(text).replace("|", "\\|")


def _default(value):
    if value is None:
        return "unset"
    if isinstance(value, str):
        return "`%s`" % value
    return "%g" % value


def settings_table(records):
    """A Markdown table of ``records``: name, default, valid range, unit, meaning."""
    lines = ["| name | default | valid range | unit | meaning |", "|---|---|---|---|---|"]
    for s in records:
        shown = s.shown
        if s.unit and shown.endswith(" " + s.unit):  # the unit has a column of its own
            shown = shown[:-len(s.unit) - 1]
        lines.append("| `%s` | %s | %s | %s | %s |" % (
            s.name, _default(s.default), _cell(shown), _cell(s.unit), _cell(s.description)))
    return lines


def controllers_table():
    """The registry as a table: name, sensors, motion, interval, actions, summary."""
    lines = ["| controller | sensors | motion primitives | interval | actions | what it is |",
             "|---|---|---|---|---|---|"]
    for c in controllers.CONTROLLERS:
        interval = "own, %g s" % c.interval() if c.own_interval else "the loop's"
        lines.append("| `%s` | %d | %s | %s | %s | %s |" % (
            c.name, c.sensors, "yes" if c.uses_motion else "no", interval,
            "yes" if c.has_actions else "no", _cell(c.summary)))
    return lines


def render():
    """The page's text."""
    out = ["# Controllers and settings", "",
           "Written by `python tools/settings_doc.py` from the code's own records (the "
           "registry, `minitaxis/controllers.py`, and each setting's `Setting`); "
           "`tests/test_docs.py` checks that it still says what the code says.", "",
           "## Controllers", "",
           "Every command that takes `--controller NAME` takes these names.", ""]
    out += controllers_table()
    out += ["", "## The learner's settings", "",
            "`--param NAME=VALUE` or a TOML file's `NAME = VALUE`; in `compare` they apply to "
            "every learner row, over its variant's own.", ""]
    out += settings_table(params.SETTINGS)
    out += ["", "## The motion primitives' settings", "",
            "For every controller that drives the motion primitives.", ""]
    out += settings_table(motion.SETTINGS)
    out += ["", "## The loop's setting", "",
            "For every controller without an interval of its own.", ""]
    out += settings_table(loop.SETTINGS)
    own = [c for c in controllers.CONTROLLERS if not c.plain and c.settings]
    out += ["", "## Each controller's own settings", "",
            "Given as `CONTROLLER.NAME=VALUE` (`--param extremum-seeking.gain=10`)."]
    for c in own:
        out += ["", "### `%s`" % c.name, ""] + settings_table(c.settings)
    out += ["", "## Each scenario's settings", "",
            "Plain names; a scenario setting applies to every selected scenario that has it."]
    for name in scenarios.NAMES:
        out += ["", "### `%s`" % name, ""] + settings_table(scenarios.SETTINGS[name])
    return "\n".join(out) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="only check that docs/settings.md is current (exit 1 if not)")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = PAGE.read_text(encoding="utf-8") if PAGE.exists() else ""
        if current != text:
            print("settings_doc: %s is out of date: run python tools/settings_doc.py"
                  % PAGE.relative_to(ROOT))
            return 1
        print("settings_doc: %s is current" % PAGE.relative_to(ROOT))
        return 0
    PAGE.parent.mkdir(parents=True, exist_ok=True)
    PAGE.write_text(text, encoding="utf-8")
    print("settings_doc: wrote %s" % PAGE.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main())
