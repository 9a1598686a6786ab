"""Which of the project's source files one control cycle runs: the files a reader must follow.

Usage: ``.venv/bin/python benchmarks/cycle_files.py [--markdown]``. For each regime (the
Panda of ``config/panda.yaml``: free box; the same with a tight velocity limit so the box is
active; the SNS method), it runs a few warm-up cycles, then traces one
``Controller.step`` with ``sys.setprofile`` and lists the files of ``controller/`` and
``tasks/`` whose Python code ran (a compiled kernel counts as the ``.pyx`` file beside it,
which its Python caller names). Package ``__init__`` files that only re-export are counted
too: they are read on the way.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from controller.config import load_config, read_source
from controller.runtime import Controller

ROOT = Path(__file__).resolve().parents[1]
PANDA = ROOT / "config" / "panda.yaml"


def _recording(func, module: str, seen: set[str]):
    def call(*args, **kwargs):
        seen.add(module)
        return func(*args, **kwargs)
    return call


def files_of_one_cycle(ctrl: Controller, q: np.ndarray, warmup: int = 5) -> list[str]:
    """The project files whose code ran in one ``ctrl.step(q)`` after ``warmup`` steps."""
    qdot = np.zeros_like(q)
    for _ in range(warmup):
        qdot = ctrl.step(q, qdot_prev=qdot).qdot
    seen: set[str] = set()

    def profile(frame, event, arg):  # the sys.setprofile signature
        seen.add(frame.f_code.co_filename)

    # a compiled (Cython) function is invisible to the profiler: wrap every one that a module
    # of the project has bound, for the traced cycle
    wrapped = []
    for mod in list(sys.modules.values()):
        if not getattr(mod, "__name__", "").startswith(("controller", "tasks")):
            continue
        for attr, value in list(vars(mod).items()):
            origin = getattr(value, "__module__", None) or ""
            if type(value).__name__ == "cython_function_or_method" and \
                    origin.startswith(("controller.", "tasks.")):
                wrapped.append((mod, attr, value))
                setattr(mod, attr, _recording(value, origin, seen))
    sys.setprofile(profile)
    try:
        ctrl.step(q, qdot_prev=qdot)
    finally:
        sys.setprofile(None)
        for mod, attr, value in wrapped:
            setattr(mod, attr, value)
    out = set()
    for name in seen:
        path = Path(name)
        if path.is_absolute() and (ROOT / "controller" in path.parents
                                   or ROOT / "tasks" in path.parents):
            out.add(str(path.relative_to(ROOT)))
        elif name.startswith(("controller.", "tasks.")):  # a compiled module: its .pyx
            out.add(name.replace(".", "/") + ".pyx")
    return sorted(out)


def regimes() -> dict[str, tuple[Controller, np.ndarray]]:
    """Regime name -> (controller, configuration) for the Panda of config/panda.yaml."""
    cfg = load_config(str(PANDA))
    q = np.asarray(cfg.q0, dtype=float)
    free = Controller.from_config(cfg)
    data = read_source(str(PANDA))[1]
    data["limits"]["velocity"] = 0.02  # rad/s, every joint: the twist target saturates the box
    tight = Controller.from_config(load_config(data, base_dir=PANDA.parent))
    sns = Controller.from_config(cfg, method="sns")
    return {"hqp, free box": (free, q), "hqp, box active": (tight, q),
            "sns": (sns, q)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", action="store_true", help="a table for docs/")
    args = parser.parse_args(argv)
    rows = []
    for name, (ctrl, q) in regimes().items():
        files = files_of_one_cycle(ctrl, q)
        rows.append((name, files))
        if not args.markdown:
            print(f"{name}: {len(files)} files")
            for f in files:
                print(f"    {f}")
    if args.markdown:
        print("| regime | files one cycle runs |\n|---|---:|")
        for name, files in rows:
            print(f"| {name} | {len(files)} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
