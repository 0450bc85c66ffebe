"""The package boundaries, checked from the source: no import loops, hal/ free of the CLI, short functions.

Read statically (every ``import`` statement, lazy ones inside functions included), so a loop that
only a rarely taken branch would close is caught as well.
"""

import ast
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
