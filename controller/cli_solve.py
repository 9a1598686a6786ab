"""``redctl solve`` / ``validate`` / ``methods``: one-shot use of a YAML task stack.

* ``redctl solve FILE [--method M] [--solver S] [--guarded] [--json]``: evaluate the stack at the
  file's ``q0`` with its ``targets`` and print the method's raw solution (``--guarded``: through
  the runtime guard and fallback chain instead). ``--json`` prints one JSON object: method,
  qdot, scales, residuals, saturated, status, solve_time, (ranks, singular), joint_names,
  levels, q, box, info (its JSON-safe entries).
* ``redctl validate FILE``: load and check everything, print a summary.
* ``redctl methods``: the methods and the installed QP backends (native, then qpsolvers').
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from types import SimpleNamespace
from typing import Any

import numpy as np


# ---------------------------------------------------------------------- helpers
def _json_value(value: Any) -> Any:
    """A JSON-safe copy of ``value`` (inf/NaN -> None), or ``...`` when it has none."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        out = [_json_value(v) for v in value]
        return ... if any(v is ... for v in out) else out
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        out_d = {k: _json_value(v) for k, v in value.items()}
        return ... if any(v is ... for v in out_d.values()) else out_d
    return ...


def solution_json(sol: Any, ctrl: Any, q: np.ndarray) -> dict[str, Any]:
    """The ``--json`` object of a solution."""
    out = sol.as_dict()
    ev = sol.info.get("evaluated") or ctrl.last
    out["joint_names"] = list(ctrl.joint_names)
    out["levels"] = [lev.name for lev in ev.levels] if ev is not None else []
    out["q"] = [float(x) for x in q]
    if ev is not None:
        out["box"] = {"lower": _json_value(ev.box.lower), "upper": _json_value(ev.box.upper)}
    info = {}
    for key, value in sol.info.items():
        if key in ("evaluated", "levels", "box"):
            continue
        safe = _json_value(value)
        if safe is not ...:
            info[key] = safe
    out["info"] = info
    return out


def _fmt(x: float) -> str:
    return f"{x: .4f}" if math.isfinite(x) else (" inf" if x > 0 else "-inf")


def solution_table(sol: Any, ctrl: Any, q: np.ndarray, file: str) -> str:
    """A readable table of a solution."""
    ev = sol.info.get("evaluated") or ctrl.last
    head = f"{file}: method {sol.method}, status {sol.status}, "
    lines = [head + f"solve time {sol.solve_time * 1e3:.3f} ms"]
    width = max(5, *(len(n) for n in ctrl.joint_names))
    lines.append(f"  {'joint':<{width}}  {'q':>9}  {'qdot':>9}  {'lower':>9}  {'upper':>9}")
    for i, name in enumerate(ctrl.joint_names):
        mark = "  saturated" if i in sol.saturated else ""
        lo = ev.box.lower[i] if ev is not None else -math.inf
        up = ev.box.upper[i] if ev is not None else math.inf
        lines.append(f"  {name:<{width}}  {_fmt(q[i]):>9}  {_fmt(sol.qdot[i]):>9}  "
                     f"{_fmt(lo):>9}  {_fmt(up):>9}{mark}")
    names = [lev.name for lev in ev.levels] if ev is not None else []
    lw = max(5, *(len(n) for n in names)) if names else 5
    lines.append(f"  {'level':<{lw}}  {'rows':>4}  {'scale':>9}  {'residual':>10}")
    for k, (scale, res) in enumerate(zip(sol.scales, sol.residuals)):
        name = names[k] if k < len(names) else str(k)
        rows = ev.levels[k].m if ev is not None and k < len(ev.levels) else 0
        lines.append(f"  {name:<{lw}}  {rows:>4}  {_fmt(scale):>9}  {res:>10.3g}")
    if sol.ranks is not None:
        lines.append(f"  ranks {tuple(sol.ranks)}, algorithmic singularity: {bool(sol.singular)}")
    if sol.info.get("fallback") and "raw_violation" in sol.info:
        lines.append(f"  guard: fell back to {sol.info['fallback']} "
                     f"({'; '.join(sol.info.get('errors', []))})")
    return "\n".join(lines)


def _q0(cfg: Any) -> np.ndarray:
    if cfg.q0 is not None:
        return np.array(cfg.q0, dtype=float)
    import pinocchio as pin

    robot = cfg.robot
    return np.clip(pin.neutral(robot.model), robot.lower_position_limits,
                   robot.upper_position_limits)


# ---------------------------------------------------------------------- solve
def _solve_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="YAML task stack")
    parser.add_argument("--method", "-m", help="override the configured method")
    parser.add_argument("--solver", "-s", help="QP backend (hqp), e.g. daqp, proxqp, osqp, quadprog, "
                        "qpsolvers:clarabel (see redctl methods)")
    parser.add_argument("--guarded", action="store_true",
                        help="run the runtime guard and fallback chain (default: raw method output)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _solve_run(args: argparse.Namespace) -> int:
    from controller.config import load_config
    from controller.runtime import Controller

    # anything a backend prints (OSQP prints "Polishing ...") goes to stderr: stdout stays
    # the table or the one JSON object
    with contextlib.redirect_stdout(sys.stderr):
        cfg = load_config(args.file)
        ctrl = Controller.from_config(cfg, method=args.method, solver=args.solver)
        q = _q0(cfg)
        sol = ctrl.step(q) if args.guarded else ctrl.solve_raw(q)
    if args.json:
        print(json.dumps(solution_json(sol, ctrl, q)))
    else:
        print(solution_table(sol, ctrl, q, cfg.file))
    return 0


# ---------------------------------------------------------------------- validate
def _validate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="YAML task stack")


def _validate_run(args: argparse.Namespace) -> int:
    from controller.config import load_config

    cfg = load_config(args.file)
    stack = cfg.stack
    levels = ", ".join(f"{lev.name} ({lev.m} rows)" for lev in stack.evaluate(_q0(cfg)).levels)
    opts = ", ".join(f"{k}={v}" for k, v in cfg.method_options.items())
    if stack.weights_spec is not None:
        weights = stack.weights_spec if isinstance(stack.weights_spec, str) else "matrix"
        opts = ", ".join(filter(None, [opts, f"weights={weights}"]))
    print(f"{cfg.file}: ok")
    print(f"  robot {cfg.robot.name}: {cfg.robot.n} joints, ee frame {cfg.robot.default_frame}")
    print(f"  levels: {levels}")
    print(f"  objectives: {', '.join(o.name for o in stack.objectives) or 'none'}")
    print(f"  method {cfg.method}" + (f" ({opts})" if opts else "")
          + f", fallback {' -> '.join(cfg.fallback)}, {cfg.rate_hz:g} Hz")
    return 0


# ---------------------------------------------------------------------- methods
def _methods_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _methods_run(args: argparse.Namespace) -> int:
    from controller.methods import get_method, method_names

    rows = []
    for name in method_names():
        try:
            doc = (get_method(name).__doc__ or "").strip().splitlines()
            rows.append((name, True, doc[0] if doc else ""))
        except ImportError as exc:  # the method's module is missing from this installation
            rows.append((name, False, f"not available: {exc}"))
    try:
        from controller.qp import DEFAULT_BACKEND, native_backends, qpsolvers_backends

        native, bridged, default = native_backends(), qpsolvers_backends(), DEFAULT_BACKEND
    except ImportError:
        native, bridged, default = [], [], None
    if args.json:
        print(json.dumps({"methods": [n for n, ok, _ in rows if ok],
                          "unavailable": [n for n, ok, _ in rows if not ok],
                          "backends": native + bridged, "native_backends": native,
                          "qpsolvers_backends": bridged, "default_backend": default}))
        return 0
    width = max(len(n) for n, _, _ in rows)
    print("methods:")
    for name, ok, doc in rows:
        print(f"  {name:<{width}}  {doc}")
    print("QP backends (installed, native): " + (", ".join(
        f"{b} (default)" if b == default else b for b in native) or "none"))
    print("QP backends (installed, through qpsolvers): " + (", ".join(bridged) or "none"))
    return 0


solve = SimpleNamespace(
    HELP="evaluate a YAML stack at its q0 and print the solution",
    add_arguments=_solve_arguments, run=_solve_run)
validate = SimpleNamespace(
    HELP="check a YAML stack and report every error with its path",
    add_arguments=_validate_arguments, run=_validate_run)
methods = SimpleNamespace(
    HELP="list the methods and the installed QP backends",
    add_arguments=_methods_arguments, run=_methods_run)

__all__ = ["methods", "solution_json", "solution_table", "solve", "validate"]

if __name__ == "__main__":  # pragma: no cover
    from controller.cli import main

    sys.exit(main(["solve", *sys.argv[1:]]))
