"""The package boundaries, checked from the source: no import loops, hal/ free of the CLI, short
functions, one registry of controllers, no aliases, nothing that points outside the repository.

Read statically (every ``import`` statement, lazy ones inside functions included), so a loop that
only a rarely taken branch would close is caught as well.
"""

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("minitaxis", "hal", "sim")
MAX_FUNCTION_LINES = 80


def _modules():
    mods = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            mods[".".join(parts)] = path
    return mods


MODULES = _modules()
TREES = {name: ast.parse(path.read_text(encoding="utf-8"), str(path)) for name, path in MODULES.items()}


def _own(name):
    """The project module that importing ``name`` executes last (None for other packages)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def _imported(module, tree):
    """Every (module name, line) that ``module`` imports, relative imports resolved."""
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module
            for alias in node.names:
                sub = source + "." + alias.name
                yield (sub if sub in MODULES else source), node.lineno


def _graph():
    graph = {}
    for module, tree in TREES.items():
        graph[module] = {}
        for name, line in _imported(module, tree):
            target = _own(name)
            if target is not None and target != module:
                graph[module].setdefault(target, line)
    return graph


GRAPH = _graph()


def _cycles(graph):
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, stack, on_stack, found, counter = {}, {}, [], set(), [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph[root]))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter[0]
                    counter[0] += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(graph[child])))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_the_checker_sees_a_loop():
    assert _cycles({"a": {"b": 1}, "b": {"c": 1}, "c": {"a": 1}, "d": {"a": 1}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b": 1}, "b": {}}) == []


def test_no_import_cycles():
    loops = [" -> ".join(c + [c[0]]) for c in _cycles(GRAPH)]
    assert not loops, "import loops (lazy imports included): %s" % "; ".join(loops)


def test_hal_does_not_import_the_cli():
    bad = ["%s (line %d) imports %s" % (m, line, t) for m, deps in GRAPH.items() if m.startswith("hal")
           for t, line in deps.items() if t.startswith("minitaxis.cli")]
    assert not bad, bad


def _core_module(name):
    return name.startswith("minitaxis") and not name.startswith("minitaxis.cli")


def test_the_core_imports_only_the_standard_library():
    """``minitaxis`` outside ``minitaxis.cli`` imports neither hal/sim nor any third-party package."""
    stdlib = set(sys.stdlib_module_names) | {"micropython", "machine", "utime", "ucollections", "tomli"}
    bad = []
    for module, tree in TREES.items():
        if not _core_module(module):
            continue
        for name, line in _imported(module, tree):
            top = name.split(".")[0]
            if top in ("hal", "sim") or (top != "minitaxis" and top not in stdlib):
                bad.append("%s (line %d) imports %s" % (module, line, name))
    assert not bad, bad


@pytest.mark.parametrize("package", PACKAGES)
def test_functions_are_short(package):
    long = []
    for module, tree in TREES.items():
        if module.split(".")[0] != package:
            continue
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append("%s.%s: %d lines" % (module, node.name, lines))
    assert not long, "functions over %d lines: %s" % (MAX_FUNCTION_LINES, ", ".join(long))


# -- one registry: no controller name spelled, no branch on one, outside it ------------------

from minitaxis import controllers as registry  # noqa: E402

CHECKED_DIRS = PACKAGES + ("tools",)


def _source_files():
    for top in CHECKED_DIRS:
        for path in sorted((ROOT / top).rglob("*.py")):
            yield path.relative_to(ROOT).as_posix(), path.read_text(encoding="utf-8")


def _own_modules():
    """The registry and, per entry, the modules its lazy strings name (its own module)."""
    own = {"minitaxis/controllers.py"}
    for entry in registry.CONTROLLERS:
        strings = [entry.scalar, entry.batch, entry.integer, entry._settings]
        strings += [s for s in entry._search if isinstance(s, str)]
        for s in strings:
            if isinstance(s, str):
                own.add(s.partition(":")[0].replace(".", "/") + ".py")
    return own


def _is_name(text, names):
    """A controller name, or the start of one up to its colon (``"learner:"``)."""
    return text in names or (text.endswith(":") and any(n.startswith(text) for n in names))


def controller_name_uses(files, names, default, allowed):
    """``path:line: what`` for every controller name spelled (any but ``default``, which is
    also a stream's and a settings group's name) and every branch on one (``default``
    included) in ``files`` (path -> source) outside ``allowed``."""
    found = []
    for path, source in files.items():
        if path in allowed:
            continue
        tree = ast.parse(source, path)
        for node in ast.walk(tree):
            if isinstance(node, ast.Compare):
                parts = [node.left] + list(node.comparators)
                operands = parts + [e for p in parts if isinstance(p, (ast.Tuple, ast.List,
                                                                       ast.Set))
                                    for e in p.elts]
                consts = [c for c in operands
                          if isinstance(c, ast.Constant) and isinstance(c.value, str)]
                if any(_is_name(c.value, names + (default,)) for c in consts):
                    found.append("%s:%d: branches on a controller name" % (path, node.lineno))
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                    and node.func.attr in ("startswith", "endswith") and node.args \
                    and isinstance(node.args[0], ast.Constant) \
                    and isinstance(node.args[0].value, str) \
                    and any(n.startswith(node.args[0].value) for n in names + (default,)):
                found.append("%s:%d: branches on a controller name" % (path, node.lineno))
            elif isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and node.value != default and _is_name(node.value, names):
                found.append("%s:%d: spells %r" % (path, node.lineno, node.value))
    return sorted(set(found))


def test_the_name_checker_sees_a_planted_name_and_a_branch():
    names = ("learner", "learner:filter", "run-tumble")
    planted = {
        "sim/a.py": 'NAMES = ("run-tumble",)\n',
        "sim/b.py": 'def f(name):\n    return name == "learner"\n',
        "sim/c.py": 'def f(name):\n    return name.startswith("learner")\n',
        "sim/d.py": 'X = "learner:" + "filter"\n',
        "sim/e.py": 'STREAM = "learner"  # a stream, not a controller\n"""run-tumble in a doc"""\n',
        "minitaxis/controllers.py": 'NAMES = ("run-tumble",)\n',
    }
    found = controller_name_uses(planted, names, "learner", {"minitaxis/controllers.py"})
    assert [f.split(":")[0] for f in found] == ["sim/a.py", "sim/b.py", "sim/c.py", "sim/d.py"]


def test_no_controller_name_outside_the_registry_and_its_own_modules():
    found = controller_name_uses(dict(_source_files()), tuple(n for n in registry.NAMES
                                                              if n != registry.DEFAULT),
                                 registry.DEFAULT, _own_modules())
    assert not found, "controller names outside minitaxis/controllers.py:\n" + "\n".join(found)


# -- no aliases --------------------------------------------------------------------------------

ALIAS_WORDS = ("kept for a release", "old name", "for a release", "formerly", "deprecated",
               "backward compat", "backwards compat")


def _old_module_names():
    """The last part of every module path in CHANGELOG.md's rename table's old column."""
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    out = set()
    for line in text.splitlines():
        if line.startswith("| `") and "|" in line[1:]:
            old = line.split("|")[1]
            for word in old.replace("`", " ").replace(",", " ").split():
                if word.startswith(("hal.", "sim.", "minitaxis.")) and "(" not in word:
                    out.add(word.split(".")[-1])
    return out - set(p.rsplit(".", 1)[-1] for p in MODULES)


def alias_findings(files, modules, old_names):
    """``path:line: what`` for every alias in ``files`` (path -> source): a ``sys.modules``
    swap, a module or class attribute that is only another name (``Run = ComparisonRun``,
    ``X = module.X``), a module ``__getattr__`` outside a package's ``__init__`` (which may
    load its names lazily), a re-export in ``__all__`` of a module
    that is not a package's ``__init__``, a project module imported under the name of
    another module or of one renamed (``old_names``), or words saying one is kept."""
    found = []
    for path, source in files.items():
        tree = ast.parse(source, path)
        lowered = source.lower()
        for word in ALIAS_WORDS:
            if word in lowered:
                line = lowered[:lowered.index(word)].count("\n") + 1
                found.append("%s:%d: says %r" % (path, line, word))
        defined, imported = set(), set()
        bodies = [tree.body] + [n.body for n in ast.walk(tree) if isinstance(n, ast.ClassDef)]
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
                defined.add(node.name)
                # a package's __init__ may load its names lazily; elsewhere it is an alias
                if node.name == "__getattr__" and not path.endswith("__init__.py"):
                    found.append("%s:%d: a module __getattr__" % (path, node.lineno))
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                imported.update((a.asname or a.name).split(".")[0] for a in node.names)
            elif isinstance(node, ast.Assign):
                defined.update(t.id for t in node.targets if isinstance(t, ast.Name))
        for body in bodies:
            here = defined | set(n.name for n in body if isinstance(n, (ast.FunctionDef,
                                                                        ast.AsyncFunctionDef)))
            for node in body:
                if not (isinstance(node, ast.Assign) and len(node.targets) == 1
                        and isinstance(node.targets[0], ast.Name)):
                    continue
                target, value = node.targets[0].id, node.value
                if target.startswith("__"):
                    continue
                if isinstance(value, ast.Name) and value.id != target and \
                        (value.id in here or value.id in imported):
                    found.append("%s:%d: %s is only another name for %s"
                                 % (path, node.lineno, target, value.id))
                if isinstance(value, ast.Attribute) and value.attr == target:
                    found.append("%s:%d: %s re-exports %s" % (path, node.lineno, target,
                                                             ast.unparse(value)))
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign) and any(
                    isinstance(t, ast.Subscript) and ast.unparse(t.value) == "sys.modules"
                    for t in node.targets):
                found.append("%s:%d: a sys.modules swap" % (path, node.lineno))
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for a in node.names:
                    if not a.asname:
                        continue
                    base = node.module + "." + a.name if isinstance(node, ast.ImportFrom) \
                        and node.module else a.name
                    if base not in modules:
                        continue
                    alias = a.asname.lstrip("_")
                    own = base.rsplit(".", 1)[-1]
                    others = set(m.rsplit(".", 1)[-1] for m in modules) - {own}
                    if alias in others or alias in old_names:
                        found.append("%s:%d: %s imported as %s" % (path, node.lineno, base,
                                                                   a.asname))
        if not path.endswith("__init__.py"):
            for node in tree.body:
                if isinstance(node, ast.Assign) and any(
                        isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
                    for e in getattr(node.value, "elts", []):
                        if isinstance(e, ast.Constant) and e.value in imported \
                                and e.value not in defined:
                            found.append("%s:%d: __all__ re-exports %s"
                                         % (path, node.lineno, e.value))
    return sorted(set(found))


def test_the_alias_checker_sees_every_planted_kind():
    modules = {"hal.messages", "hal.transport", "hal.contract"}
    planted = {
        "hal/a.py": "import sys, importlib\nsys.modules[__name__] = importlib.import_module('x')\n",
        "hal/b.py": "class ComparisonRun:\n    pass\n\n\nRun = ComparisonRun\n",
        "hal/c.py": "class M:\n    def add_motion(self):\n        pass\n\n    arc = add_motion\n",
        "hal/d.py": "from hal import messages as values\n",
        "hal/e.py": "from hal import contract as _transport\n",
        "hal/f.py": "from hal.contract import SENSOR\n\n__all__ = ['SENSOR']\n",
        "hal/g.py": "import hal.files\nMAX = 1\nMAX_FILE_BYTES = hal.files.MAX_FILE_BYTES\n",
        "hal/h.py": "def __getattr__(name):\n    pass\n",
        "hal/i.py": "X = 1  # the old name, kept for a release\n",
        "hal/ok.py": "import math\nfrom hal import messages\n_PI = math.pi\nA = 1\n"
                     "__slots__ = A\n",
    }
    found = alias_findings(planted, modules, {"values"})
    assert sorted(set(f.split(":")[0] for f in found)) == ["hal/%s.py" % c for c in "abcdefghi"]


def test_no_alias_anywhere():
    files = dict((p, s) for p, s in _source_files() if not p.startswith("tools/"))
    found = alias_findings(files, set(MODULES), _old_module_names())
    assert not found, "aliases:\n" + "\n".join(found)


# -- the project stands alone: no pointer outside the repository -----------------------------

OUTSIDE = re.compile(r"learner\.md|scenarios\.md|design\.md|style\.md|\bshared/(spec|reference)"
                     r"|\.\./shared|\bissue \d+", re.IGNORECASE)
# these two name the pointers to forbid them
POINTER_CHECKERS = ("tests/test_readme.py", "tests/test_structure.py")


def test_nothing_points_outside_the_repository():
    found = []
    for top in CHECKED_DIRS + ("tests",):
        for path in sorted((ROOT / top).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel in POINTER_CHECKERS:
                continue
            for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if OUTSIDE.search(line):
                    found.append("%s:%d: %s" % (rel, i, line.strip()))
    assert not found, "pointers outside the repository:\n" + "\n".join(found)
