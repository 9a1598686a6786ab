"""No import circles between the modules of ``controller`` and ``tasks``.

Two independent checks:

* **Static**: every ``import`` statement of every module, at module level or inside a function
  (a function-local import is still a dependency, only a later one), is an edge of a graph of
  modules (except those under ``if TYPE_CHECKING:``, which never run); importing ``a.b.c`` also depends on the packages ``a`` and ``a.b`` (their
  ``__init__`` runs first). A strongly connected component of more than one module is a
  circle, reported with its edges.
* **Dynamic**: in fresh interpreters, every module is imported in three orders (tasks first,
  the node first, the configuration first); a circle that only bites in some order fails there.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("controller", "tasks")


def module_files() -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the packages."""
    mods: dict[str, Path] = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = f
    return mods


def _targets(node: ast.Import | ast.ImportFrom, module: str, is_package: bool,
             mods: dict[str, Path]) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = node.module or ""
    if node.level:
        parts = module.split(".") if is_package else module.split(".")[:-1]
        parts = parts[: len(parts) - (node.level - 1)]
        base = ".".join(parts + ([node.module] if node.module else []))
    return [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]


def _is_type_checking(node: ast.AST) -> bool:
    """``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``): imports for annotations only."""
    if not isinstance(node, ast.If):
        return False
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def import_graph() -> dict[str, dict[str, int]]:
    """module -> {module it imports: line of the first such import}, within the packages."""
    mods = module_files()
    graph: dict[str, dict[str, int]] = {m: {} for m in mods}
    for module, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        typing_only = {id(n) for block in ast.walk(tree) if _is_type_checking(block)
                       for stmt in block.body for n in ast.walk(stmt)}
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)) or id(node) in typing_only:
                continue
            for target in _targets(node, module, path.name == "__init__.py", mods):
                while target and target not in mods:  # ``from pkg.mod import name``
                    target = target.rpartition(".")[0]
                while target:  # the module and every package above it
                    # (a module's own packages are being imported already: no edge to them)
                    if target != module and not module.startswith(target + "."):
                        graph[module].setdefault(target, node.lineno)
                    target = target.rpartition(".")[0]
    return graph


def circles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root, deps in graph.items():
        if root in index:
            continue
        work = [(root, iter(deps))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, edges = work[-1]
            w = next(edges, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(graph[w])))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_the_graph_sees_function_local_imports_and_parent_packages():
    """The checker itself: a local import is an edge, and so is the package of a module."""
    graph = import_graph()
    assert "controller" in graph["tasks.base"]  # the package's __init__ runs first
    assert any("controller.methods" in deps for deps in graph.values())
    assert "controller.problem" not in graph["controller.guard"]  # only for annotations
    toy = {"a": {"b": 1}, "b": {"c": 2}, "c": {"a": 3}, "d": {"a": 4}}
    assert circles(toy) == [["a", "b", "c"]]
    assert circles({"a": {"b": 1}, "b": {}}) == []


def test_no_import_circle_between_modules():
    graph = import_graph()
    found = circles(graph)
    detail = ["; ".join(f"{a} -> {b} (line {graph[a][b]})" for a in comp for b in graph[a]
                        if b in comp) for comp in found]
    assert not found, "import circles: " + " | ".join(detail)


@pytest.mark.parametrize("first", ["tasks", "controller.node.node", "controller.config"])
def test_every_module_imports_in_a_fresh_interpreter(first):
    names = [m for m in module_files() if not m.endswith("__main__")]
    order = [first] + [m for m in names if m != first]
    if first == "controller.config":
        order = [first] + sorted(set(names) - {first}, reverse=True)
    code = "import importlib, sys\nfor m in sys.argv[1:]:\n    importlib.import_module(m)\n"
    run = subprocess.run([sys.executable, "-c", code, *order], capture_output=True, text=True,
                         cwd=ROOT, timeout=300, check=False)
    assert run.returncode == 0, run.stderr[-2000:]


def _lazy_allowed(module: str) -> bool:
    """Where a project module may be imported inside a function.

    The command-line entry points (``redctl --help`` must not import pinocchio, zenoh and
    every method) and ``controller.qp``, which defers the optional qpsolvers adapter (its
    module imports ``qpsolvers`` at its top).
    """
    leaf = module.rpartition(".")[2]
    return leaf == "cli" or leaf.startswith("cli_") or module == "controller.qp"


def function_local_project_imports() -> list[tuple[str, int, str]]:
    """(module, line, imported module) for each import of a project module inside a function."""
    found = []
    for module, path in module_files().items():
        tree = ast.parse(path.read_text(), str(path))
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if not isinstance(node, (ast.Import, ast.ImportFrom)):
                    continue
                for target in _targets(node, module, path.name == "__init__.py", module_files()):
                    if target.partition(".")[0] in PACKAGES:
                        found.append((module, node.lineno, target))
    return found


def test_project_modules_are_imported_lazily_only_by_command_line_entry_points():
    """A function-local import hides a dependency: only the CLI (start-up time) and the
    optional qpsolvers adapter may defer one; everywhere else it is at the module's top."""
    found = function_local_project_imports()
    assert found, "the scan finds the CLI's lazy imports (it is looking)"
    bad = [f"{m}:{line} imports {t}" for m, line, t in found if not _lazy_allowed(m)]
    assert not bad, "move to the module's top: " + "; ".join(bad)
