"""One version: ``minitaxis.__version__`` is set once; the package metadata (pyproject reads it),
``minitaxis --version`` and the changelog's latest release say the same, and the changelog keeps
the Keep a Changelog form."""

import importlib.metadata
import pathlib
import re
import subprocess
import sys

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

import minitaxis

ROOT = pathlib.Path(__file__).resolve().parents[1]
CHANGELOG = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
RELEASE = re.compile(r"^## \[(\d+\.\d+\.\d+)\] - (\d{4}-\d{2}-\d{2})$")
SECTIONS = ("Added", "Changed", "Deprecated", "Removed", "Fixed", "Security")


def releases():
    return [RELEASE.match(line).groups() for line in CHANGELOG.splitlines()
            if RELEASE.match(line)]


def test_the_version_is_set_in_one_place_and_everyone_agrees():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {
        "attr": "minitaxis.__version__"}
    assert importlib.metadata.version("minitaxis") == minitaxis.__version__, \
        "the installed metadata is stale: pip install -e '.[test]' again"
    out = subprocess.run([sys.executable, "-c", "from minitaxis.cli import console; console()",
                          "--version"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "minitaxis " + minitaxis.__version__
    assert releases()[0][0] == minitaxis.__version__  # the latest release is this version


def test_the_changelog_keeps_the_keep_a_changelog_form():
    lines = CHANGELOG.splitlines()
    assert lines[0] == "# Changelog" and "keepachangelog.com" in CHANGELOG
    heads = [line for line in lines if line.startswith("## ")]
    assert heads[0] == "## [Unreleased]"
    assert all(RELEASE.match(h) for h in heads[1:]), heads
    versions = [tuple(int(p) for p in v.split(".")) for v, _ in releases()]
    dates = [d for _, d in releases()]
    assert versions == sorted(versions, reverse=True) and len(set(versions)) == len(versions)
    assert dates == sorted(dates, reverse=True)
    for line in lines:
        if line.startswith("### "):
            assert line[4:].split(" (")[0] in SECTIONS, line
