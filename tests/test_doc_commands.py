"""Every command block of the README and of ``docs/`` runs, and every path they name exists.

A command block is a fenced ```` ```bash ```` block (a block of commands fenced otherwise, or
indented, is refused, so none escapes). Each page's blocks run in order, in one scratch folder
holding a copy of the repository's files (a walkthrough's later steps read what the earlier
ones wrote), with ``bash -euo pipefail``, in this environment (the `test` extra is installed),
DDS confined to loopback on a domain id of the test's own.

What runs is the block as written, with the changes of :data:`REWRITES`, each with its reason:
smaller arguments for long studies, the emulated TSL2591 for the I2C bus this machine does not
have, and a line skipped only where it acts on the host or on hardware no test can have (a
``sudo``, a board over ``mpremote``). A block that drives the Create 3 gets the digital twin
(``minitaxis twin``, a Create-3-like robot over DDS) started for it: the run is real, on the
real adapter, only the robot is simulated.
"""

import contextlib
import os
import pathlib
import re
import shutil
import signal
import textwrap
import subprocess
import sys

import pytest

import ros2_helpers as helpers
from test_readme import FORBIDDEN, exists, named_paths

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = ["README.md"] + sorted("docs/" + p.name for p in (ROOT / "docs").glob("*.md"))
COMMAND = re.compile(r"^\s*(?:\$ )?(?:minitaxis|python3?|pip3?|mpremote|mpy-cross|sudo|i2cdetect)"
                     r"[ \t](?![\w-]+: )", re.M)  # not a message ("minitaxis run: ...")
FENCE = re.compile(r"^([ \t]*)(`{3,})([^\n`]*)\n(.*?)^\1\2[ \t]*$", re.M | re.S)
# A block whose first line is ``# NAME.toml`` (or .csv) is that file: written before the commands.
NAMED_FILE = re.compile(r"\A# ([\w.-]+\.(?:toml|csv))\n")
ENV_ID = re.compile(r"\w+/\w+-v\d+")  # a Gymnasium id (minitaxis/Phototaxis-v0), not a path
COPIED = ("minitaxis", "hal", "sim", "tools", "docs", "tests", "pyproject.toml", "README.md",
          "CHANGELOG.md")

# (pattern, replacement, why): applied to each line of a block, in this order.
REWRITES = (
    (r"^python3 -m venv \.venv && \. \.venv/bin/activate && pip install [^&]*&& ", "",
     "the tests run inside that environment already"),
    (r"^(pip3? install .*)$", r"# \1",
     "the test extra is installed (and a test may not install packages)"),
    (r"^(python -m pytest.*)$", r"# \1", "the test suite itself (this test is in it)"),
    (r"^(export CYCLONEDDS_URI=.*)$", r": \1", "the network of a real robot (the test's is loopback)"),
    (r"^((?:sudo|i2cdetect|mpremote|scp|ros2|optuna-dashboard)\b.*)$", r"# \1", "acts on the host or on hardware (a board, the robot's ROS 2 tools)"),
    (r"^((?:dask (?:scheduler|worker)|.*tls://HOST)\b.*)$", r"# \1",
     "machines of a Dask cluster with certificates of your own"),
    (r"^((?:source /opt/ros|python3 -m venv --system-site-packages|cd minitaxis &&"
     r"|export (?:ROS_DOMAIN_ID|RMW_IMPLEMENTATION)=|unset ROS_LOCALHOST_ONLY).*)$", r"# \1",
     "sets up a Jetson's ROS 2 and venv (this environment is the venv; the domain the test's)"),
    (r"~/mt/bin/", "", "the Jetson's venv: here, this environment"),
    (r"^(minitaxis profile\b(?:(?!--every).)*)$", r"printf '\\n%.0s' {1..100} | \1",
     "Enter pressed at each distance"),
    (r"tsl2591:(?:/dev/i2c-\d+|\d+)(?::0x29)?", "tsl2591:emulated=200",
     "no I2C bus here: the same driver on the emulated chip"),
    (r"--peak X,Y", "--peak 3.5,3.5", "the placeholder for the source's position"),
    (r"--domain-id \d+", "--domain-id $ROS_DOMAIN_ID", "the test's own domain id"),
    (r"--seeds \d+", "--seeds 1", "small arguments"),
    (r"--trials \d+", "--trials 2", "small arguments"),
    (r"--steps \d+", "--steps 2 --interval 0.2", "small arguments: 2 decisions, 0.2 s apart"),
    (r"--readings \d+", "--readings 2", "small arguments"),
    (r"--count \d+", "--count 3", "small arguments"),
    (r"^(minitaxis (?:sim|compare|tune)\b(?:(?! --duration)[^&|;])*?)(\s*(?:[&|;#]|$))",
     r"\1 --duration 20\2", "small arguments: 20 s runs"),
    (r"(minitaxis (?:sim|compare|tune)\b[^&|;]*?--duration )\d+", r"\g<1>20", "small arguments"),
    (r"^(minitaxis tune\b(?:(?!--trials)[^&|;#])*?)(\s*(?:[&|;#]|$))", r"\1 --trials 2\2",
     "small arguments: 2 trials"),
    (r"^(minitaxis compare\b(?:(?!--seeds)[^&|;#])*?)(\s*(?:[&|;#]|$))", r"\1 --seeds 1\2",
     "small arguments: 1 seed"),
    (r"(minitaxis run\b[^&|;]*?--duration )\d+", r"\g<1>2", "small arguments: a 2 s run"),
    (r"^(minitaxis run\b(?:(?!--duration|--steps)[^&|;#])*?)(\s*(?:[&|;#]|$))",
     r"\1 --duration 2\2", "a run without an end runs until stopped"),
    (r"^(minitaxis publish-light\b[^#]*?)(\s*(?:#.*)?)$", r"\1 --duration 5 &\2",
     "serves the learner's machine: here in the background, for 5 s"),
    (r"^(minitaxis twin\b(?:(?!--duration)[^&])*)$", r"\1 --duration 2",
     "a twin in the foreground serves until Ctrl-C"),
    (r"(python tools/heldout\.py)\b", r"\1 --seeds 1 --duration 20", "small arguments"),
    (r"(python tools/hostile_examples\.py)\b", r"\1 --only 'a run folder that was moved'",
     "one example of the pass (each has its own test)"),
    (r"(python tools/(?:sweep|bench_tune)\.py)\b", r"\1 --quick", "small arguments"),
    (r"(python tools/swarm_study\.py)\b", r"\1 --robots 2 --trials 1 --tune-seeds 1 "
     r"--eval-seeds 1 --duration 20", "small arguments"),
    (r"(python tools/bench_fsync\.py)\b", r"\1 --decisions 20", "small arguments"),
    (r"(python tools/mp_bench\.py)\b", r"\1 --decisions 200 --repeats 1", "small arguments"),
    (r"(python tools/tune_all\.py)\b", r"\1 --trials 1 --seeds 1 --controller "
     r"learner --presets presets.toml --storage sqlite:///tune-all.db",
     "small arguments; never the shipped presets"),
)


def blocks(page):
    """``(line, info, body)`` of every fenced block of ``page``."""
    text = (ROOT / page).read_text(encoding="utf-8")
    return [(text[:m.start()].count("\n") + 1, m.group(3).strip(), textwrap.dedent(m.group(4)))
            for m in FENCE.finditer(text)]


def command_blocks(page):
    return [(line, body) for line, info, body in blocks(page)
            if info.split()[:1] in (["bash"], ["sh"], ["shell"])]


def rewrite(body):
    """The block as the test runs it (:data:`REWRITES`), continuation lines joined."""
    out = []
    for line in body.replace("\\\n", " ").splitlines():
        line = line.strip()
        if line.startswith("$ "):
            line = line[2:]
        for pattern, replacement, _ in REWRITES:
            line = re.sub(pattern, replacement, line)
        out.append(line)
    return "\n".join(out) + "\n"


def robots(page):
    """The namespaces of the Create 3s the page's blocks drive without starting a twin."""
    spaces = set()
    for _, body in command_blocks(page):
        script = rewrite(body)
        if "minitaxis twin" not in script:
            spaces.update(re.findall(r"--drive create3(?::(\S+))?", script))
    return sorted(spaces)


@contextlib.contextmanager
def twins(page, env):
    """A twin for each robot of :func:`robots`, serving while the page runs; its light goes to a
    topic of its own, so a ``ros:/light`` of the page reads the page's own publisher, and it
    serves the two sensors a two-sensor controller reads (``ros:/light/left``, ``/right``)."""
    procs = [subprocess.Popen([sys.executable, "-c", helpers.MAIN, "twin", "--scenario",
                               "angled-lamp", "--light-topic", "/twin_light",
                               "--pair-topics", "/light/left,/light/right"]
                              + (["--namespace", ns] if ns else []), env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for ns in robots(page)]
    try:
        yield
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


def sandbox(tmp_path):
    for name in COPIED:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, tmp_path / name, ignore=shutil.ignore_patterns(
                "__pycache__", "_build", "*.pyc"))
        else:
            shutil.copy(src, tmp_path / name)
    return tmp_path


def run_page(page, tmp_path):
    folder = sandbox(tmp_path)
    for _, info, body in blocks(page):
        named = NAMED_FILE.match(body)
        if named:
            (folder / named.group(1)).write_text(body, encoding="utf-8")
    env = helpers.env(helpers.domain_id())
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    with twins(page, env):
        for line, body in command_blocks(page):
            script = rewrite(body) + "wait\n"  # for what a block started in the background
            result = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=folder,
                                    env=env, capture_output=True, text=True, timeout=600,
                                    stdin=subprocess.DEVNULL)
            assert result.returncode == 0, "%s:%d failed (exit %d):\n%s\n--- stderr:\n%s" % (
                page, line, result.returncode, script, result.stderr[-4000:])


# The pages whose blocks run longest, each set run from a file of its own, so that the two
# test workers (one file at a time each) share them; every other page runs here.
SHARDS = {"test_doc_commands_robot.py": ("docs/robot.md", "docs/swarm.md"),
          "test_doc_commands_study.py": ("docs/study.md",),
          "test_doc_commands_tuning.py": ("docs/tuning.md",)}


def runnable_pages(shard=None):
    """The pages with command blocks that run from the file ``shard`` (None: this one)."""
    runnable = [p for p in PAGES if command_blocks(p)]
    if shard is not None:
        return [p for p in runnable if p in SHARDS[shard]]
    elsewhere = {p for pages in SHARDS.values() for p in pages}
    return [p for p in runnable if p not in elsewhere]


@pytest.mark.parametrize("page", runnable_pages())
def test_the_pages_command_blocks_run(page, tmp_path):
    run_page(page, tmp_path)


def test_every_page_with_commands_runs_from_one_file():
    runs = [p for shard in [None, *SHARDS] for p in runnable_pages(shard)]
    assert sorted(runs) == sorted(p for p in PAGES if command_blocks(p))
    assert all((ROOT / "tests" / shard).is_file() for shard in SHARDS)


@pytest.mark.parametrize("page", PAGES)
def test_every_command_block_is_fenced_as_bash(page):
    """Commands in a block of another kind, or in an indented block, would escape the run."""
    text = (ROOT / page).read_text(encoding="utf-8")
    bad = [line for line, info, body in blocks(page)
           if info.split()[:1] not in (["bash"], ["sh"], ["shell"], ["python"], ["toml"],
                                       ["{eval-rst}"], ["{toctree}"], ["{argparse}"],
                                       ["{include}"], ["csv"], ["xml"], ["json"])
           and COMMAND.search(body)]
    outside = FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text).splitlines()
    bad += [i + 1 for i, line in enumerate(outside)
            if line.startswith("    ") and COMMAND.match(line.strip())
            and (i == 0 or not outside[i - 1].strip() or outside[i - 1].startswith("    "))
            and not outside[i - 1].lstrip().startswith(("-", "*", "|"))]
    assert not bad, "%s: commands outside a ```bash block at lines %s" % (page, bad)


@pytest.mark.parametrize("page", [p for p in PAGES if p != "README.md"])
def test_every_path_a_page_names_exists(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    made = set(re.findall(r"(?:--out|--log|--bag|-o|mkdir -p|mv \S+) ([\w.-]+)/?", text))
    missing = sorted(p for p in named_paths(text)
                     if not (exists(p) or (ROOT / "docs" / p).resolve().exists()
                             or p.split("/")[0] in made or ENV_ID.fullmatch(p)
                             or p.startswith("docs/_build/")))  # the site sphinx-build writes
    assert not missing, "%s names paths that are not in the repository: %s" % (page, missing)


@pytest.mark.parametrize("page", [p for p in PAGES if p != "README.md"])
def test_no_page_names_anything_outside_the_repository(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    assert not [word for word in FORBIDDEN if word in text]
    assert not re.search(r"\bissue\s+\d", text, re.I)  # nor the tracker's issue numbers


@pytest.mark.parametrize("page", PAGES)
def test_every_python_block_is_python(page):
    import ast

    for line, info, body in blocks(page):
        if info.split()[:1] == ["python"]:
            try:
                ast.parse(body)
            except SyntaxError as e:
                pytest.fail("%s:%d: %s" % (page, line + (e.lineno or 0), e))


def test_the_rewrites_shrink_and_stand_in_as_they_say():
    assert rewrite("minitaxis sim --seeds 20\n") == "minitaxis sim --seeds 1 --duration 20\n"
    assert rewrite("minitaxis sim --duration 800 --out a/ && minitaxis report a/\n") == \
        "minitaxis sim --duration 20 --out a/ && minitaxis report a/\n"
    assert rewrite("minitaxis run --sensor tsl2591:7 --drive none --duration 200\n") == \
        "minitaxis run --sensor tsl2591:emulated=200 --drive none --duration 2\n"
    assert rewrite("minitaxis run --drive create3 --config a.toml   # on the robot\n") == \
        "minitaxis run --drive create3 --config a.toml --duration 2   # on the robot\n"
    assert rewrite("sudo usermod -aG i2c $USER\n") == "# sudo usermod -aG i2c $USER\n"
    assert rewrite("pip install x && x serve\n") == "# pip install x && x serve\n"
    assert rewrite("minitaxis tune --trials 60 --out a.toml   # note\n") == \
        "minitaxis tune --trials 2 --out a.toml --duration 20   # note\n"
    assert rewrite("minitaxis tune --controller learner --workers 2\n") == \
        "minitaxis tune --controller learner --workers 2 --duration 20 --trials 2\n"
