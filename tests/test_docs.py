"""The pages made from the code's own records say what the code says."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _tool(name):
    spec = importlib.util.spec_from_file_location("tool_" + name, ROOT / "tools" / (name + ".py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_settings_page_is_the_one_the_records_write():
    doc = _tool("settings_doc")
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
