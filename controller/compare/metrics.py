"""Per-solve samples and their aggregates: the numbers of one (scenario, method) row.

A :class:`Sample` is what one call of a method contributes: the raw output and the command that
was applied (the same in one-shot and random rows; clipped into the box by the guard in
trajectory rows), per-level residuals and scales, timing and status. :func:`aggregate` turns a
list of samples into the flat columns of the results table; :func:`series` into arrays for the
plots. Units: qdot [rad/s or m/s], residuals [task units/s], tracking errors [task units],
angles [deg], times [us] in the columns ([s] in samples).
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.problem import ALGORITHMIC_SINGULARITY, Box, Level, Solution

#: status of a sample whose method raised (the exception text is in ``Sample.error``)
ERROR = "error"


def direction_error_deg(achieved: np.ndarray, desired: np.ndarray, *, eps: float = 1e-12) -> float:
    """Angle between ``achieved`` and ``desired`` [deg]; NaN when either is (near) zero."""
    na, nd = float(np.linalg.norm(achieved)), float(np.linalg.norm(desired))
    if na <= eps or nd <= eps:
        return float("nan")
    a, d = np.asarray(achieved, float) / na, np.asarray(desired, float) / nd
    # 2 atan2(|a - d|, |a + d|): accurate near 0 and 180 deg, unlike arccos of the dot product
    return float(np.degrees(2.0 * np.arctan2(np.linalg.norm(a - d), np.linalg.norm(a + d))))


def box_point_nearest(box: Box, qdot: np.ndarray) -> np.ndarray:
    """``qdot`` clipped into the box, non-finite entries replaced by the point nearest 0."""
    x = np.where(np.isfinite(qdot), qdot, 0.0)
    return np.clip(x, box.lower, box.upper)


@dataclass
class Sample:
    """One solve.

    Attributes:
        t: time [s] (trajectories) or the sample index (one-shot repeats, random problems).
        status: the Solution status, or :data:`ERROR` when the method raised.
        solve_time: wall-clock time of the method [s].
        qdot_raw: (n,) method output [rad/s], before any guard.
        qdot: (n,) applied command [rad/s].
        lower, upper: (n,) box of this cycle [rad/s].
        residuals: per level, norm of the violation of its rows by the applied ``qdot``.
        scales: per level, the scale factor the method reported (NaN on error).
        direction_errors: per level, angle between ``A qdot`` and ``b`` [deg] (NaN for
            inequality levels and zero right-hand sides).
        box_violation: largest amount by which ``qdot_raw`` leaves the box [rad/s].
        switched: the method changed its internal selection (reduced-gradient minor).
        minor: the method's selection, when it reports one (``Solution.info["minor"]``).
        objective: H(q) at this sample, when the stack has objectives.
        tracking: per level, norm of the task error (desired minus current) [task units].
        error: exception text when the method raised.
        q: (n,) configuration of the cycle [rad or m] (trajectories).
    """

    t: float
    status: str
    solve_time: float
    qdot_raw: np.ndarray
    qdot: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    residuals: list[float]
    scales: list[float]
    direction_errors: list[float]
    box_violation: float
    switched: bool = False
    minor: Any = None
    objective: float | None = None
    tracking: list[float] | None = None
    error: str | None = None
    q: np.ndarray | None = None


def _minor_key(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return tuple(value.tolist())
    if isinstance(value, list):
        return tuple(value)
    return value


def make_sample(levels: Sequence[Level], box: Box, solution: Solution, *, t: float,
                qdot: np.ndarray | None = None, objective: float | None = None,
                tracking: list[float] | None = None) -> Sample:
    """The sample of one successful solve; ``qdot`` is the applied command (default: raw)."""
    raw = np.asarray(solution.qdot, float).reshape(-1)
    applied = raw if qdot is None else np.asarray(qdot, float).reshape(-1)
    finite = bool(np.all(np.isfinite(applied)))
    residuals = [lev.violation(applied) if finite else float("nan") for lev in levels]
    dirs = [direction_error_deg(lev.A @ applied, lev.b) if (lev.is_equality and finite)
            else float("nan") for lev in levels]
    scales = [float(s) for s in solution.scales][: len(levels)]
    scales += [float("nan")] * (len(levels) - len(scales))
    viol = box.violation(raw) if np.all(np.isfinite(raw)) else float("inf")
    info = solution.info or {}
    return Sample(t=float(t), status=str(solution.status), solve_time=float(solution.solve_time),
                  qdot_raw=raw, qdot=applied, lower=box.lower.copy(), upper=box.upper.copy(),
                  residuals=residuals, scales=scales, direction_errors=dirs, box_violation=viol,
                  switched=bool(info.get("switched", False)), minor=_minor_key(info.get("minor")),
                  objective=objective, tracking=tracking)


def error_sample(levels: Sequence[Level], box: Box, exc: BaseException, *, t: float,
                 solve_time: float, qdot: np.ndarray | None = None,
                 objective: float | None = None, tracking: list[float] | None = None) -> Sample:
    """The sample of a solve whose method raised.

    The applied command is ``qdot`` [rad/s or m/s] (default: the box point nearest 0, as the
    runtime's ``zero`` fallback).
    """
    applied = box_point_nearest(box, np.zeros(box.n)) if qdot is None else np.asarray(qdot, float)
    nan = float("nan")
    return Sample(t=float(t), status=ERROR, solve_time=float(solve_time),
                  qdot_raw=np.full(box.n, nan), qdot=applied, lower=box.lower.copy(),
                  upper=box.upper.copy(), residuals=[lev.violation(applied) for lev in levels],
                  scales=[nan] * len(levels), direction_errors=[nan] * len(levels),
                  box_violation=nan, objective=objective, tracking=tracking,
                  error=f"{type(exc).__name__}: {exc}")


def _nan_stat(values: np.ndarray, how: str) -> float:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan")
    if how == "rms":
        return float(np.sqrt(np.mean(v * v)))
    return float({"max": np.max, "min": np.min, "mean": np.mean}[how](v))


def time_stats_us(solve_times_s: Sequence[float]) -> dict[str, float]:
    """p50, p99 and max of solve times, in microseconds."""
    t = np.asarray(solve_times_s, float) * 1e6
    if t.size == 0:
        return {"time_p50_us": float("nan"), "time_p99_us": float("nan"), "time_max_us": float("nan")}
    return {"time_p50_us": float(np.percentile(t, 50)), "time_p99_us": float(np.percentile(t, 99)),
            "time_max_us": float(np.max(t))}


def count_switches(samples: Sequence[Sample]) -> int:
    """Method-selection events: ``info["switched"]`` flags, else changes of ``info["minor"]``."""
    flagged = sum(1 for s in samples if s.switched)
    if flagged:
        return flagged
    minors = [s.minor for s in samples if s.minor is not None]
    return sum(1 for a, b in itertools.pairwise(minors) if a != b)


def status_counts(samples: Sequence[Sample]) -> dict[str, int]:
    """Number of samples per status, sorted by status name."""
    return dict(sorted(Counter(s.status for s in samples).items()))


def format_counts(counts: dict[str, int]) -> str:
    """``{"ok": 3, "scaled": 1}`` -> ``"ok:3;scaled:1"``."""
    return ";".join(f"{k}:{v}" for k, v in counts.items())


def aggregate(samples: Sequence[Sample], *, n_levels: int) -> dict[str, Any]:
    """The columns of one results row (see docs/compare.md for their meaning)."""
    if not samples:
        return {"samples": 0}
    res = np.array([s.residuals for s in samples], float).reshape(len(samples), n_levels)
    sca = np.array([s.scales for s in samples], float).reshape(len(samples), n_levels)
    dirs = np.array([s.direction_errors for s in samples], float).reshape(len(samples), n_levels)
    norms = np.array([np.linalg.norm(s.qdot) for s in samples])
    out: dict[str, Any] = {
        "samples": len(samples),
        "errors": sum(1 for s in samples if s.status == ERROR),
        "task_error_rms": _nan_stat(res[:, 0], "rms") if n_levels else float("nan"),
        "task_error_max": _nan_stat(res[:, 0], "max") if n_levels else float("nan"),
        "scale_min": _nan_stat(sca[:, 0], "min") if n_levels else float("nan"),
        "scale_mean": _nan_stat(sca[:, 0], "mean") if n_levels else float("nan"),
        "dir_err_mean_deg": _nan_stat(dirs[:, 0], "mean") if n_levels else float("nan"),
        "dir_err_max_deg": _nan_stat(dirs[:, 0], "max") if n_levels else float("nan"),
        "qdot_norm_mean": _nan_stat(norms, "mean"),
        "qdot_norm_max": _nan_stat(norms, "max"),
        "box_violation_max": _nan_stat(np.array([s.box_violation for s in samples]), "max"),
        "n_algorithmic_singularity": sum(1 for s in samples if s.status == ALGORITHMIC_SINGULARITY),
        "n_switches": count_switches(samples),
        "status_counts": format_counts(status_counts(samples)),
    }
    h = np.array([np.nan if s.objective is None else s.objective for s in samples], float)
    if np.any(np.isfinite(h)):
        fin = h[np.isfinite(h)]
        out.update(H_start=float(fin[0]), H_end=float(fin[-1]), H_delta=float(fin[-1] - fin[0]))
    track = [s.tracking for s in samples if s.tracking is not None]
    tr = np.array(track, float).reshape(len(track), n_levels) if track else None
    if tr is not None:
        out["track_rms"] = _nan_stat(tr[:, 0], "rms")
        out["track_max"] = _nan_stat(tr[:, 0], "max")
    for k in range(n_levels):
        j = k + 1
        out[f"err_rms_{j}"] = _nan_stat(res[:, k], "rms")
        out[f"err_max_{j}"] = _nan_stat(res[:, k], "max")
        out[f"scale_min_{j}"] = _nan_stat(sca[:, k], "min")
        out[f"scale_mean_{j}"] = _nan_stat(sca[:, k], "mean")
        out[f"dir_err_max_deg_{j}"] = _nan_stat(dirs[:, k], "max")
        if tr is not None:
            out[f"track_rms_{j}"] = _nan_stat(tr[:, k], "rms")
            out[f"track_max_{j}"] = _nan_stat(tr[:, k], "max")
    out.update(time_stats_us([s.solve_time for s in samples]))
    first_error = next((s.error for s in samples if s.error), None)
    if first_error:
        out["note"] = first_error
    return out


def series(samples: Sequence[Sample]) -> dict[str, np.ndarray]:
    """Arrays over samples for the plots.

    ``t``, ``residuals`` (S, L), ``scales`` (S, L), ``solve_time_us`` (S,), ``box_violation``
    (S,) and, when every sample has the same number of joints, ``qdot``, ``qdot_raw``,
    ``lower``, ``upper`` (S, n); ``tracking`` (S, L) and ``objective`` (S,), ``q`` (S, n) when
    recorded.
    """
    out: dict[str, np.ndarray] = {
        "t": np.array([s.t for s in samples], float),
        "residuals": np.array([s.residuals for s in samples], float),
        "scales": np.array([s.scales for s in samples], float),
        "solve_time_us": np.array([s.solve_time for s in samples], float) * 1e6,
        "box_violation": np.array([s.box_violation for s in samples], float),
    }
    if samples and len({s.qdot.shape for s in samples}) == 1:
        for key in ("qdot", "qdot_raw", "lower", "upper"):
            out[key] = np.array([getattr(s, key) for s in samples], float)
    if samples and all(s.tracking is not None for s in samples):
        out["tracking"] = np.array([s.tracking for s in samples], float)
    if samples and all(s.q is not None for s in samples):
        out["q"] = np.array([s.q for s in samples], float)
    if samples and all(s.objective is not None for s in samples):
        out["objective"] = np.array([s.objective for s in samples], float)
    return out


def random_columns(scales: Sequence[float], lp_scales: Sequence[float],
                   certificates: Sequence[bool | None], *, tol: float = 1e-6) -> dict[str, Any]:
    """Random-suite columns: how the methods' scales compare with the LP-optimal ones.

    The share of problems whose scale is below the LP-optimal one (and the mean / max gap over
    those), the share whose reported scale is above it (a scale no feasible direction-keeping
    command achieves: the box is left or the task missed), and the share of checked solutions
    failing the minimum-norm certificate (``certificates[i]`` is None when the check did not
    apply: it applies when the method reports scale 1 on a problem whose LP-optimal scale is
    1).
    """
    s = np.asarray(scales, float)
    lp = np.asarray(lp_scales, float)
    gap = lp - s
    valid = np.isfinite(gap)
    below = valid & (gap > tol)
    above = valid & (gap < -tol)
    checked = [c for c in certificates if c is not None]
    return {
        "lp_below_share": float(np.sum(below) / max(1, np.sum(valid))),
        "lp_above_share": float(np.sum(above) / max(1, np.sum(valid))),
        "lp_gap_mean": float(np.mean(gap[below])) if np.any(below) else 0.0,
        "lp_gap_max": float(np.max(gap[below])) if np.any(below) else 0.0,
        "lp_scale_mean": _nan_stat(lp, "mean"),
        "cert_checked": len(checked),
        "cert_fail_share": float(sum(1 for c in checked if not c) / len(checked)) if checked else float("nan"),
    }


def compare_expected(expected: dict[str, Any], first: Sample | None, row: dict[str, Any], *,
                     tol: float) -> dict[str, Any]:
    """Compare a row with its ``expected:`` values (absolute tolerance ``tol``).

    Keys: ``qdot`` (the first sample's raw output, max abs difference), ``norm`` (its norm),
    ``scale`` (``scale_min``), ``box_violation`` (``box_violation_max``), ``task_error``
    (``task_error_max``), ``status`` (the first sample's status, exact).

    Returns:
        ``expected`` (text of the expected values), ``expected_ok`` and ``expected_max_diff``.
    """
    diffs: list[float] = []
    ok = True
    parts: list[str] = []
    for key, want in expected.items():
        if key == "qdot":
            parts.append("qdot=(" + ", ".join(f"{x:.4f}" for x in want) + ")")
            got = None if first is None else first.qdot_raw
            if got is None or got.shape != (len(want),) or not np.all(np.isfinite(got)):
                ok = False
                continue
            diffs.append(float(np.max(np.abs(got - np.asarray(want, float)))))
        elif key == "status":
            parts.append(f"status={want}")
            ok = ok and first is not None and first.status == want
        else:
            parts.append(f"{key}={want:.4f}")
            got_v = {"norm": None if first is None else float(np.linalg.norm(first.qdot_raw)),
                     "scale": row.get("scale_min"), "box_violation": row.get("box_violation_max"),
                     "task_error": row.get("task_error_max")}[key]
            if got_v is None or not np.isfinite(got_v):
                ok = False
                continue
            diffs.append(abs(float(got_v) - float(want)))
    max_diff = max(diffs) if diffs else float("nan")
    ok = ok and all(d <= tol for d in diffs)
    return {"expected": " ".join(parts), "expected_ok": bool(ok), "expected_max_diff": max_diff}
