"""The documentation site builds with every warning an error, and shows what it must.

``sphinx-build -W --keep-going -b html docs OUT`` is what a reader (and CI) runs; a docstring
that reStructuredText cannot parse, a page missing from the table of contents or a link to a
page that is not there fails it. The `docs` extra (Sphinx, furo, MyST, sphinx-argparse) is
part of the `test` extra, so the README's one test command builds the site.
"""

import html
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    result = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         str(ROOT / "docs"), str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, "sphinx-build -W failed:\n" + result.stderr[-6000:]
    return out


def ids(page):
    return set(re.findall(r'id="([^"]+)"', page.read_text(encoding="utf-8")))


def test_the_site_builds_with_warnings_as_errors(site):
    pages = sorted(p.stem for p in (ROOT / "docs").glob("*.md"))
    built = sorted(p.stem for p in site.glob("*.html")
                   if p.stem not in ("genindex", "search", "py-modindex"))
    assert built == pages  # every page is built (and -W means every one is in a toctree)


@pytest.mark.parametrize("name", [
    "minitaxis.Learner", "minitaxis.Learner.step", "minitaxis.IntLearner",
    "minitaxis.Params", "minitaxis.LearnerController", "minitaxis.run_loop",
    "minitaxis.ports.Sensor", "minitaxis.ports.Drive", "minitaxis.ports.Clock",
    "minitaxis.ports.MonotonicClock", "minitaxis.ports.TicksClock",
    "minitaxis.baselines.run_tumble.RunAndTumble", "minitaxis.baselines.extremum.ExtremumSeeking",
    "minitaxis.baselines.braitenberg.Braitenberg2b", "minitaxis.baselines.random_walk.RandomWalk",
    "sim.engine.simulate", "sim.engine.run", "sim.engine.run_jobs", "sim.engine.Job",
    "sim.batch.run_jobs", "sim.compare.run_comparison", "sim.rooms.Room", "sim.rooms.load",
    "sim.envs.phototaxis.PhototaxisEnv",
])
def test_the_api_reference_shows_the_public_api(site, name):
    assert name in ids(site / "api.html"), name


def test_the_cli_page_shows_every_subcommand_and_option(site):
    from minitaxis.cli import build_parser

    text = html.unescape((site / "cli.html").read_text(encoding="utf-8"))
    found = ids(site / "cli.html")
    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.choices and a.dest == "command"]
    assert len(sub.choices) >= 9
    for name, command in sub.choices.items():
        assert "minitaxis-" + name in found, name
        for action in command._actions:
            for flag in action.option_strings:
                assert flag in text, (name, flag)
