r"""Saturation in the Null Space (SNS) for a stack of prioritised equality tasks under a box.

Flacco, De Luca, Khatib, "Control of redundant robots under hard joint constraints:
Saturation in the Null Space", IEEE T-RO 31(3), 2015: multi-task SNS with task scaling, and
``optimal=True`` for Opt-SNS (minimum norm at the largest feasible scale, per level; see
:mod:`controller.methods._sns_opt`).

Level k acts in the null space ``Z`` of the levels above (orthonormal basis, so a lower level
never changes what a higher one realises) and produces an increment
``delta = delta_N + Zf (J_k Zf)^# (s_k b_k - J_k (qdot_{k-1} + delta_N))``:
joints that would leave the box are pinned at their bound one by one (most critical first),
the task right-hand side ``b_k`` is scaled by ``s_k in [0, 1]`` only as much as needed, so the
task keeps its direction: ``J_k qdot = s_k b_k``. The first level must meet this exactly: when
``b_1`` is outside the range of ``J_1`` (a singular Jacobian), the only direction-keeping command
is ``J_1 qdot = 0``, scale 0 (as the LP ``max s : J qdot = s b, box``). Lower levels keep the
least-squares answer of task priority (what they can reach in the space left to them) and are
listed in ``info["unmet_levels"]`` when not met. Velocities in rad/s (or m/s), task rows in the
task's units.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from controller.errors import InputError, MethodError
from controller.methods._sns_opt import optimal_level
from controller.methods._sns_scaling import LevelResult, QRFactor, level_factor, lstsq, sns_level
from controller.problem import (
    BOX_VIOLATED,
    Box,
    Level,
    Solution,
    check_stack,
    priority_status,
)

_DEFAULTS: dict[str, Any] = {"step": 1.0, "tol": 1e-10, "rcond": 1e-9, "atol": 1e-12,
                             "max_iter": None, "res_tol": 1e-7}


def _options(options: dict[str, Any]) -> dict[str, Any]:
    out = dict(_DEFAULTS)
    for name, value in options.items():
        if name not in _DEFAULTS:
            raise InputError(f"sns option {name!r}", f"one of {sorted(_DEFAULTS)}",
                             "unknown option")
        if name == "max_iter":
            bad = isinstance(value, bool) or not isinstance(value, (int, np.integer))
            if value is not None and (bad or value < 1):
                raise InputError("sns option 'max_iter'", "an integer >= 1 or None", repr(value))
            out[name] = None if value is None else int(value)
            continue
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise InputError(f"sns option {name!r}", "a finite number", repr(value)) from None
        if isinstance(value, bool) or not np.isfinite(x):
            raise InputError(f"sns option {name!r}", "a finite number", repr(value))
        if name in ("tol", "atol", "res_tol") and x < 0.0:
            raise InputError(f"sns option {name!r}", "a number >= 0", repr(value))
        if name == "rcond" and not 0.0 < x < 1.0:
            raise InputError("sns option 'rcond'", "a number in (0, 1)", repr(value))
        out[name] = x
    return out


def _first_reachable(J: np.ndarray, b: np.ndarray, base: QRFactor | None,
                     res_tol: float) -> bool:
    """Whether ``b`` is in the range of ``J`` (first level, factor ``base`` of ``J``): the
    least-squares residual ``|J J^# b - b|`` is at most ``res_tol * max(1, |b|)``."""
    d = -b if base is None or base.rank == 0 else J @ lstsq(base, b) - b
    return math.sqrt(float(d @ d)) <= res_tol * max(1.0, math.sqrt(float(b @ b)))


def _level(J: np.ndarray, b: np.ndarray, qd: np.ndarray, Z: np.ndarray | None, lo: np.ndarray,
           hi: np.ndarray, kw: dict[str, Any], first: bool) -> tuple[LevelResult, bool]:
    """Basic SNS for one level. For the first level with a box excluding 0, when SNS from 0
    does not meet the task unscaled, SNS is also run from ``q0``, the box point nearest 0, as
    if a level above had produced it (the task compensating ``J q0``), and the larger feasible
    scale is kept (``delta`` is then the whole velocity ``q0 + increment``). Returns the
    result and whether it is the one from ``q0``."""
    res = sns_level(J, b, qd, Z, lo, hi, at_rest=first, **kw)
    if not first or (res.feasible and res.scale >= 1.0) or (
            np.maximum.reduce(lo, initial=0.0) <= 0.0 <= np.minimum.reduce(hi, initial=0.0)):
        return res, False
    q0 = np.minimum(np.maximum(0.0, lo), hi)
    alt = sns_level(J, b, q0, Z, lo, hi, at_rest=False, **kw)
    it = res.iterations + alt.iterations
    if alt.feasible and (not res.feasible or alt.scale > res.scale):
        return alt._replace(delta=q0 + alt.delta, iterations=it), True
    return res._replace(iterations=it), False


def _residuals(levels: Sequence[Level], per_level: list[dict[str, Any]], qd: np.ndarray,
               res_tol: float) -> tuple[list[float], list[int]]:
    """Residuals ``|A_k qd - b_k|`` per level and the unmet levels; fills each level's
    ``residual`` (``|A_k qd - s_k b_k|``), ``met_residual`` and ``met``."""
    residuals, unmet = [], []
    for k, (lev, e) in enumerate(zip(levels, per_level)):
        b, s = lev.lower, e["scale"]
        y = lev.A @ qd
        d = y - b
        r = math.sqrt(d @ d)
        if s == 1.0:
            r_s = r
        elif s == 0.0:
            r_s = math.sqrt(y @ y)
        else:
            d = y - s * b
            r_s = math.sqrt(d @ d)
        ok = r_s <= res_tol or r_s <= res_tol * math.sqrt(b @ b)  # res_tol * max(1, |b|)
        met = ok and s >= 1.0 - 1e-9
        e["residual"], e["met_residual"], e["met"] = r_s, ok, met
        residuals.append(r)
        if not met:
            unmet.append(k)
    return residuals, unmet


def _at_bound(margin: np.ndarray) -> tuple[int, ...]:
    """Joints within 1e-9 of a bound (the rule of ``Box.saturated``, from the margins)."""
    return tuple((margin <= 1e-9).nonzero()[0].tolist())


def _status(per_level: list[dict[str, Any]], scales: list[float], correction: float,
            tol: float) -> str:
    """:func:`controller.problem.priority_status` from the levels whose residual after scaling is
    above ``res_tol`` (a first level that found no feasible scale has scale 0: ``infeasible``);
    ``box_violated`` (never expected) when the final clip was larger than ~``1e3 tol``."""
    if correction > 1e3 * tol + 1e-9:
        return BOX_VIOLATED  # the saturation keeps every level inside: an internal error
    return priority_status([k for k, e in enumerate(per_level) if not e["met_residual"]], scales)


def sns(levels: Sequence[Level], box: Box, *, gradient: Any = None, optimal: bool = False,
        **options: Any) -> Solution:
    """SNS (or Opt-SNS) joint velocity for prioritised equality levels under a hard box.

    Args:
        levels: equality levels, highest priority first (inequality levels are refused).
        box: joint-velocity bounds of this cycle [rad/s]; need not contain 0.
        gradient: (n,) gradient of H(q) to maximise; ``step * gradient`` is the desired
            increment of a last, lowest-priority level acting in the null space of all tasks,
            saturated like a task and scaled (its scale is ``info["gradient_scale"]``) but never
            stopped by a rank test.
        optimal: Opt-SNS: minimum-norm increment per level at the largest feasible scale.
        **options:
            step (float, 1.0): gain on the gradient (negative descends).
            tol (float, 1e-10): slack on the box in the saturation tests [rad/s]; the output
                is finally clipped to the box (the clip size is ``info["box_correction"]``).
            rcond (float, 1e-9), atol (float, 1e-12): rank tolerances: a pivot of the QR of
                ``(J Z)^T`` counts when above ``max(rcond * scale, atol)``, scale ``|R_00|``
                for the first level and ``|J|_F`` below it (a task in the row space of the
                levels above has rank 0, it is not inverted).
            max_iter (int | None): Opt-SNS active-set steps per level (default ``10 n + 10``).
            res_tol (float, 1e-7): a level is met when ``|J_k qdot - s_k b_k|`` is at most
                ``res_tol * max(1, |b_k|)`` [task units]; the same test decides whether the
                first level's ``b`` is in the range of its Jacobian.

    Returns:
        Solution: ``scales`` one per level; ``status`` from
        :func:`controller.problem.priority_status`: ``infeasible`` (the first level got scale
        0, found no feasible scale, or its residual is above ``res_tol``), ``scaled`` (the first
        level at 0 < s < 1), ``partial`` (the first level met, a lower one scaled or unmet),
        ``ok``. ``info``: ``iterations`` (total), ``levels`` (per level: ``name``,
        ``scale``, ``saturated``, ``sides``, ``iterations``, ``rank``, ``feasible``,
        ``partial``, ``residual`` = ``|J_k qdot - s_k b_k|``, ``met_residual``, ``met``,
        ``reachable`` (first level: ``b`` in range; None below)), ``unmet_levels`` (indices of
        levels with ``s_k < 1`` or a residual above tolerance), ``saturated_sets``,
        ``gradient_scale``, ``box_correction``, ``optimal``.

    Raises:
        MethodError: an inequality level (named). InputError: shapes, gradient or options.
    """
    t0 = time.perf_counter()
    opts = _options(options)
    g = check_stack(levels, box, gradient, method="sns")
    for k, lev in enumerate(levels):
        if not lev.is_equality:
            raise MethodError("sns", f"level {k} {lev.name!r} is an inequality level; sns handles "
                              "equality levels only (use hqp)", level=lev.name or str(k))
    n = box.n
    lo, hi = box.lower, box.upper
    tol, rcond, atol, res_tol = opts["tol"], opts["rcond"], opts["atol"], opts["res_tol"]
    max_iter = opts["max_iter"] or 10 * n + 10
    want_grad = g is not None and opts["step"] != 0.0
    slack = (lo - tol, hi + tol)
    qd = np.zeros(n)
    Z: np.ndarray | None = None
    scales: list[float] = []
    per_level: list[dict[str, Any]] = []
    total_it = 0
    kw: dict[str, Any] = {"rcond": rcond, "atol": atol, "tol": tol, "box_slack": slack}
    for k, lev in enumerate(levels):
        need_null = k < len(levels) - 1 or want_grad
        b = lev.lower
        kw["null"] = need_null
        res, shifted = _level(lev.A, b, qd, Z, lo, hi, kw, k == 0)
        reachable = None
        if k == 0:
            reachable = res.rank == lev.m or _first_reachable(lev.A, b, res.base, res_tol)
            if not reachable:  # J qdot = s b only for s = 0: solve J qdot = 0
                b = np.zeros(lev.m)
                res, shifted = _level(lev.A, b, qd, Z, lo, hi, kw, True)
        delta, s, sat, sides, it = res.delta, res.scale, res.saturated, res.sides, res.iterations
        feasible, partial = res.feasible, res.partial
        if optimal and res.rank > 0 and (sat or s < 1.0 or shifted):  # else the pinv is optimal
            base = res.base if res.base is not None else level_factor(lev.A, Z, rcond, atol)
            opt = optimal_level(lev.A, b, qd, Z, lo, hi, res, base, tol=tol, max_iter=max_iter)
            delta, s, sat, sides = opt.delta, opt.scale, opt.saturated, opt.sides
            it += opt.iterations
            if opt.feasible and not feasible:
                feasible, partial = True, 0.0
        if reachable is False:
            s = 0.0
        qd = delta if k == 0 else qd + delta
        if need_null and res.base is not None and res.rank > 0:
            Z = res.base.null if Z is None else Z @ res.base.null
        total_it += it
        scales.append(s)
        per_level.append({"name": lev.name, "scale": s, "saturated": sat, "sides": sides,
                          "iterations": it, "rank": res.rank, "feasible": feasible,
                          "partial": partial, "reachable": reachable})
    if not levels and not want_grad:
        qd = np.clip(0.0, lo, hi)  # nothing asked: the smallest velocity in the box
    grad_scale = None
    if want_grad and (Z is None or Z.shape[1] > 0):
        res = sns_level(None, opts["step"] * g, qd, Z, lo, hi, rcond=rcond, atol=atol, tol=tol,
                        null=False, box_slack=slack)
        qd = qd + res.delta
        grad_scale, total_it = res.scale, total_it + res.iterations
    correction = 0.0
    margin = np.minimum(qd - lo, hi - qd)  # distance to the nearest bound, < 0 outside
    if margin.min(initial=0.0) < 0.0:  # remove round-off beyond the box (<= tol)
        raw = qd
        qd = np.minimum(np.maximum(raw, lo), hi)
        correction = float(np.max(np.abs(qd - raw)))
        margin = np.minimum(qd - lo, hi - qd)
    residuals, unmet = _residuals(levels, per_level, qd, res_tol)
    info = {"iterations": total_it, "levels": per_level, "unmet_levels": unmet,
            "saturated_sets": [e["saturated"] for e in per_level],
            "gradient_scale": grad_scale, "box_correction": correction, "optimal": bool(optimal)}
    return Solution(qdot=qd, scales=scales, residuals=residuals, saturated=_at_bound(margin),
                    status=_status(per_level, scales, correction, tol),
                    solve_time=time.perf_counter() - t0, method="sns", info=info)
