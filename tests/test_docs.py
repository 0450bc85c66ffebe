"""The pages made from the code's own records say what the code says."""

from pathlib import Path

from support import load_tool

ROOT = Path(__file__).resolve().parent.parent


def test_the_settings_page_is_the_one_the_records_write():
    doc = load_tool("settings_doc")
    assert doc.PAGE.read_text(encoding="utf-8") == doc.render(), \
        "docs/settings.md is out of date: run python tools/settings_doc.py"


def test_the_settings_page_names_every_controller_and_setting():
    from minitaxis import controllers, loop, motion, params
    from sim import scenarios

    text = (ROOT / "docs" / "settings.md").read_text(encoding="utf-8")
    for c in controllers.CONTROLLERS:
        assert "| `%s` |" % c.name in text
    records = list(params.SETTINGS) + list(motion.SETTINGS) + list(loop.SETTINGS)
    records += [s for c in controllers.CONTROLLERS for s in c.settings]
    records += [s for spec in scenarios.SETTINGS.values() for s in spec]
    for s in records:
        assert "| `%s` |" % s.name in text, s.name


def test_the_readme_points_at_the_settings_page():
    assert "docs/settings.md" in (ROOT / "README.md").read_text(encoding="utf-8")


def _study_table(header):
    """The rows (lists of cells) of the study page's table whose header row is ``header``."""
    lines = (ROOT / "docs" / "study.md").read_text(encoding="utf-8").splitlines()
    start = lines.index(header)
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def test_the_study_controller_table_is_the_registry():
    """Every registry controller has its row, and the row says what it senses as the entry
    does (1 sensor, 2 sensors, or nothing: the floor)."""
    from minitaxis import controllers

    named = {}
    for row in _study_table("| controller | law | senses | source |"):
        first = None
        for cell in row[0].split(","):
            name = cell.strip().strip("`")
            if name.startswith(":"):  # `learner:a`, `:b` shorthand
                name = first.split(":")[0] + name
            first = first or name
            named[name] = row[2]
    assert sorted(named) == sorted(controllers.NAMES)
    words = {0: "nothing", 1: "1 sensor", 2: "2 sensors"}
    for c in controllers.CONTROLLERS:
        assert named[c.name].startswith(words[c.sensors]), (c.name, named[c.name])
