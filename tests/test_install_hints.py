"""No message, docstring or page tells a user to fetch minitaxis from the package index: it is
not there. Hints install an extra from the clone (``pip install -e '.[plot]'``); another machine
installs the wheel that ``pip wheel`` builds in the clone."""

import pathlib
import re

from minitaxis.errors import install_hint

ROOT = pathlib.Path(__file__).resolve().parents[1]
# `pip install minitaxis`, `pip install 'minitaxis[plot]'`, `pip install "minitaxis[a,b]"`, ...
FROM_THE_INDEX = re.compile(r"""pip3?\s+install\s+(?:-\S+\s+)*['"]?minitaxis(?:\[|['"\s]|$)""",
                            re.M)
SOURCES = ("minitaxis", "hal", "sim", "tools", "docs")


def files():
    yield ROOT / "README.md"
    yield ROOT / "CHANGELOG.md"
    for top in SOURCES:
        for path in sorted((ROOT / top).rglob("*")):
            if path.suffix in (".py", ".md", ".toml", ".txt") and "_build" not in path.parts:
                yield path


def test_the_pattern_sees_every_spelling_of_an_index_fetch():
    for bad in ("pip install minitaxis", "pip install 'minitaxis[plot]'",
                'pip install -q "minitaxis[tune,sim]"', "pip3 install minitaxis[dds]"):
        assert FROM_THE_INDEX.search(bad), bad
    for good in ("pip install -e '.[plot]'", "pip install '.[sim]'",
                 "pip install dist/minitaxis-0.1.0-py3-none-any.whl", "pip install mpremote"):
        assert not FROM_THE_INDEX.search(good), good


def test_nothing_tells_the_user_to_fetch_minitaxis_from_the_index():
    found = []
    for path in files():
        text = path.read_text(encoding="utf-8", errors="replace")
        for m in FROM_THE_INDEX.finditer(text):
            found.append("%s:%d: %s" % (path.relative_to(ROOT), text[:m.start()].count("\n") + 1,
                                        m.group(0).strip()))
    assert not found, found


def test_the_one_hint_installs_from_the_clone():
    assert install_hint("plot") == "pip install -e '.[plot]' in the minitaxis repository"
    assert not FROM_THE_INDEX.search(install_hint("dds"))


def test_a_missing_plot_package_names_the_hint(monkeypatch):
    import sys

    import pytest

    from sim.report import figures
    from sim.report.loading import ReportError

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(ReportError, match=re.escape(install_hint("plot"))):
        figures.matplotlib_classes()
