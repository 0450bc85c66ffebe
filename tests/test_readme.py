"""The README's two commands are what CI and a newcomer run."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]


def readme_commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```(?:bash|sh|shell|console)?\n(.*?)```", text, re.S)
    lines = [l.strip() for b in blocks[:3] for l in b.splitlines()
             if l.strip() and not l.strip().startswith("#")]
    return [l[2:] if l.startswith("$ ") else l for l in lines][:2]


def test_ci_runs_exactly_the_readme_test_command():
    study, tests = readme_commands()
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert ci[-1] == tests
    assert "minitaxis sim" in study and "pytest" in tests


# ----- the README stands alone: every path it names is in the repository ---------------------

README = (ROOT / "README.md").read_text(encoding="utf-8")
TOP = sorted(p.name for p in ROOT.iterdir() if p.name not in (".git", ".venv")
             and not p.name.endswith(".egg-info"))
SOURCE_EXT = (".py", ".md", ".csv", ".toml", ".json", ".txt", ".cfg", ".yml", ".yaml")
# Folders the README's own commands create (each must follow --out, -o or mkdir in the README,
# so this list cannot hide a missing repository path). They count as outputs even when they
# exist: a non-editable `pip install .` leaves a build/ in the tree.
OUTPUT_DIRS = ("study", "cmp", "mine", "build", "results")
PATH = re.compile(r"(?<![\w/:.<@$-])((?:\.\./)*[A-Za-z0-9_.\-]+(?:/[A-Za-z0-9_.\-{},*]*)+)")
FORBIDDEN = ("shared/", "learner.md", "scenarios.md", "design.md", "style.md")


def expand(path):
    """``a/{b,c}.py`` -> ``["a/b.py", "a/c.py"]`` (the shell's brace expansion)."""
    m = re.search(r"\{([^{}]*)\}", path)
    if not m:
        return [path]
    return [q for alt in m.group(1).split(",")
            for q in expand(path[:m.start()] + alt + path[m.end():])]


def named_paths(text):
    """The repository paths ``text`` names: those starting with a top-level entry of the
    repository, and any other relative path to a source-like file outside OUTPUT_DIRS."""
    out = set()
    for m in PATH.finditer(text):
        path = m.group(1).rstrip(".,;:")
        first = path.split("/", 1)[0]
        if (first in TOP and first not in OUTPUT_DIRS) or first == "..":
            out.add(path)
        elif first not in OUTPUT_DIRS and path.endswith(SOURCE_EXT) and "<" not in path:
            out.add(path)
    return out


def exists(path):
    for p in expand(path):
        if "*" in p:
            if not list(ROOT.glob(p)):
                return False
        elif not (ROOT / p).exists():
            return False
    return True


def test_every_path_the_readme_names_exists_in_the_repository():
    paths = named_paths(README)
    assert "tools/bench.py" in paths and "sim/data/example_profile.csv" in paths  # it finds them
    missing = sorted(p for p in paths if not exists(p))
    assert not missing, "the README names paths that are not in the repository: %s" % missing


def test_the_path_check_catches_a_missing_or_outside_path():
    text = "see `minitaxis/nowhere.py`, `docs/guide.md`, `../shared/spec/x.md` and `study/a.csv`"
    paths = named_paths(text)
    assert paths == {"minitaxis/nowhere.py", "docs/guide.md", "../shared/spec/x.md"}
    assert not any(exists(p) for p in paths)
    assert exists("minitaxis/{params,ports}.py") and not exists("minitaxis/{params,nope}.py")


def test_the_readme_names_nothing_outside_the_repository():
    for word in FORBIDDEN:
        assert word not in README, word
    assert not re.search(r"\bissue\s+\d", README, re.I)  # nor the tracker's issue numbers


def test_the_output_folders_are_made_by_the_readmes_own_commands():
    for name in OUTPUT_DIRS:
        if re.search(r"(?<![\w/.-])%s/" % name, README):
            assert re.search(r"(--out|-o|mkdir -p) %s/" % name, README), name


def test_the_readme_routes_in_at_most_300_lines():
    """The README says what minitaxis is, its two commands, the extras and the commands, the
    study's answer and where to read on; everything else lives in docs/."""
    lines = README.splitlines()
    assert len(lines) <= 300, len(lines)
    heads = [l for l in lines if l.startswith("## ")]
    assert heads == ["## What it is", "## Install: the extras", "## The commands",
                     "## The study's answer", "## Where next"], heads
    for page in sorted((ROOT / "docs").glob("*.md")):
        if page.stem not in ("index", "changelog"):
            assert "docs/%s" % page.name in README, page.name  # every page is routed to
