"""What a fresh clone needs: the files are tracked, CI calls the README's test command."""

import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parents[1]


def tracked() -> set[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.fail("the suite runs from a git checkout (CI clones the repository)")
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    return set(out.stdout.split())


def test_the_files_a_fresh_clone_needs_are_tracked():
    files = tracked()
    for name in ("README.md", "pyproject.toml", "setup.py", "Makefile", ".ci/run",
                 "controller/methods/hqp/_kernel.pyx", "controller/methods/sns/_kernel.pyx",
                 "controller/methods/_ckernel_common.pxi", "MANIFEST.in",
                 "controller/methods/hqp/_active_set.pxi",
                 "controller/methods/hqp/_active_cascade.pxi",
                 "controller/py.typed",
                 "tasks/py.typed", "config/seed/ex3_4r.yaml", "config/seed/ex4_3r.yaml",
                 "config/seed/ex1_elbow_3r.yaml", "config/panda.yaml", "config/ur5.yaml"):
        assert name in files, f"{name} is not tracked by git: a fresh clone would miss it"
    docs = [f for f in files if f.startswith("docs/") and f.endswith(".md")]
    assert len(docs) >= 6
    for link in ("docs/yaml.md", "docs/node.md", "docs/compare.md", "docs/performance.md"):
        assert link in (ROOT / "README.md").read_text(encoding="utf-8") and link in files


def test_ci_calls_the_readme_test_command_and_nothing_else():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "make demo" in readme and "make test" in readme
    ci = [ln.strip() for ln in (ROOT / ".ci/run").read_text().splitlines()
          if ln.strip() and not ln.strip().startswith("#")]
    commands = [ln for ln in ci if not ln.startswith(("set ", "cd "))]
    assert commands == ["make test"], ci
    make = (ROOT / "Makefile").read_text()
    assert "\ntest:" in make and "\ndemo:" in make and "-m venv" in make


def test_pyproject_declares_the_packages_the_script_and_one_version():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    project = meta["project"]
    assert project["scripts"]["redctl"] == "controller.cli:main"
    assert project["requires-python"] == ">=3.10"
    assert {"test", "dev"} <= set(project["optional-dependencies"])
    assert meta["tool"]["setuptools"]["dynamic"]["version"]["attr"] == "controller._version.__version__"
    import controller

    assert controller.__version__ and sys.modules["controller"].__file__.startswith(str(ROOT))


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler on this machine")
def test_the_kernels_are_compiled_where_a_c_compiler_is_found():
    """pip install builds controller.methods.hqp._kernel, sns._kernel, controller._cycle_kernel
    and controller.collision._kernel (setup.py), and hqp, sns, the cycle and the collision task
    use them. The build is optional, so a silent failure would only cost the loop ~10-15 us a
    cycle: it fails here instead."""
    from controller.methods.hqp import method as hqp_module
    from controller.methods.sns import method as sns_module

    kernel = importlib.import_module("controller.methods.hqp._kernel")
    assert hqp_module.COMPILED_KERNEL
    assert hqp_module._compiled_cascade is kernel.equality_cascade
    kernel = importlib.import_module("controller.methods.sns._kernel")
    assert sns_module.COMPILED_KERNEL
    assert sns_module._compiled_unsaturated is kernel.sns_unsaturated
    from controller import cycle_kernel, guard, stack
    from tasks import frame

    kernel = importlib.import_module("controller._cycle_kernel")
    assert cycle_kernel.COMPILED and cycle_kernel.KERNEL is kernel
    assert frame._frame_rows is kernel.frame_rows and stack._all_finite is kernel.all_finite
    assert guard._inside_box is kernel.inside_box
    from controller.collision import scene as collision_scene
    from tasks import collision as collision_task

    kernel = importlib.import_module("controller.collision._kernel")
    assert collision_scene.COMPILED_KERNEL and collision_task.COMPILED_KERNEL
    assert collision_task._damper_rows is kernel.damper_rows


def test_the_install_goes_on_when_the_kernels_cannot_be_compiled(tmp_path):
    """setup.py with a compiler that always fails: exit 0, a warning per kernel, no library
    (redctl then runs the Python references). setuptools' ``optional=True`` alone stopped the
    editable install."""
    pytest.importorskip("Cython")
    shutil.copy(ROOT / "setup.py", tmp_path)
    methods = ROOT / "controller" / "methods"
    sources = [*methods.glob("*.pxi"), *methods.glob("*/*.pyx"), *methods.glob("*/*.pxi"),
               *(ROOT / "controller").glob("*.pyx"),
               *(ROOT / "controller" / "collision").glob("*.pyx")]
    assert len(sources) == 7  # the shared include, two method kernels, hqp's two includes,
    # the cycle kernel, the collision kernel
    for source in sources:
        dest = tmp_path / source.relative_to(ROOT)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(source, dest)
    false = shutil.which("false") or "/bin/false"
    env = {**os.environ, "CC": false}
    out = subprocess.run([sys.executable, "setup.py", "build_ext", "--inplace"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    for name in ("methods.hqp._kernel", "methods.sns._kernel", "_cycle_kernel",
                 "collision._kernel"):
        assert f"controller.{name} not compiled" in out.stderr
    assert not list(tmp_path.rglob("*.so"))
