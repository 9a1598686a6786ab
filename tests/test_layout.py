"""The habit of one test file per module (or per package, for modules tested together).

Each module of ``controller`` and ``tasks`` with code of its own (a function or a class) has a
test file named after it: ``test_<module>.py``, ``test_<package>_<module>.py``, or one of its
package's files ``test_<package>.py`` / ``test_<package>_*.py``, or of its family
(``cli_solve`` -> ``test_cli.py``) (e.g. every QP backend is
tested by ``test_qp_backends.py``, against the others). A new module without tests fails here.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS = sorted(p.stem for p in (ROOT / "tests").glob("test_*.py"))


def _has_logic(path: Path) -> bool:
    tree = ast.parse(path.read_text(), str(path))
    return any(isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
               for n in tree.body)


def matching_test_files(path: Path) -> list[str]:
    """The test files that count for one module (the names above)."""
    rel = path.relative_to(ROOT).with_suffix("")
    module = rel.name.lstrip("_")
    packages = list(rel.parts[:-1])
    family = module.split("_")[0]  # cli_solve -> cli, config_schema -> config
    names = {f"test_{module}", f"test_{family}"} | {f"test_{p}_{module}" for p in packages}
    prefixes = tuple(f"test_{p}_" for p in packages) + (f"test_{module}_",)
    return [t for t in TESTS if t in names or t in {f"test_{p}" for p in packages}
            or t.startswith(prefixes)]


def test_every_module_with_logic_has_a_test_file_named_for_it_or_its_package():
    modules = [p for pkg in ("controller", "tasks") for p in sorted((ROOT / pkg).rglob("*.py"))
               if p.name not in {"__init__.py", "__main__.py"} and _has_logic(p)]
    assert len(modules) > 60  # the scan sees the tree
    missing = [str(p.relative_to(ROOT)) for p in modules if not matching_test_files(p)]
    assert not missing, "no test file for: " + ", ".join(missing)


def test_the_naming_rule_itself():
    assert "test_robot" in matching_test_files(ROOT / "controller" / "robot.py")
    assert "test_qp_backends" in matching_test_files(ROOT / "controller" / "qp" / "daqp.py")
    assert "test_cli" in matching_test_files(ROOT / "controller" / "cli_solve.py")
    assert matching_test_files(ROOT / "controller" / "zzz" / "thing.py") == []
