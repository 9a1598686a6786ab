"""The exact one-dimensional level QP of the HQP cascade.

A level QP left with one variable (one degree of freedom, or a scale alone) is solved
exactly, as an interval: immune to the thin feasible sets that trip QP solvers. The compiled
twin (``interval_qp`` of :mod:`controller.methods.hqp._kernel`, built by setup.py) does the
same operations in the same order; this module is the reference and the fallback.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from controller.errors import SolverError
from controller.problem import _all_true

try:  # the compiled one-dimensional QP (controller.methods.hqp._kernel, built by setup.py)
    from controller.methods.hqp._kernel import interval_qp as _compiled_interval_qp
except ImportError:  # not built: interval_qp computes it in Python
    _compiled_interval_qp = None

_min_reduce = np.minimum.reduce
_max_reduce = np.maximum.reduce


def interval_qp(h: float, f: float, g: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 lb: np.ndarray | None, ub: np.ndarray | None, level: Any) -> np.ndarray:
    """``min 1/2 h z^2 + f z`` s.t. ``lo <= g z <= hi`` (and ``lb <= z <= ub``), z scalar.

    Computed by the compiled twin of this function when it is built and takes the arrays
    (the same operations in the same order), else below.
    """
    if _compiled_interval_qp is not None:
        out = _compiled_interval_qp(h, f, g, lo, hi, lb, ub)
        if out is not None:
            z, status = out
            if status == 0:
                return np.array([z])
            _interval_failed(status == 1, level)
    z_lo, z_hi = -np.inf, np.inf
    if lb is not None:
        z_lo, z_hi = float(lb[0]), float(ub[0])
    if g.size:
        if _all_true(lo < 0.0) and _all_true(hi > 0.0):  # z = 0 strictly inside: no 0 * inf
            if _all_true(g != 0.0):
                inv = 1.0 / g
            else:
                with np.errstate(divide="ignore"):
                    inv = 1.0 / g
            t1, t2 = lo * inv, hi * inv
            z_lo = max(z_lo, float(_max_reduce(np.minimum(t1, t2))))
            z_hi = min(z_hi, float(_min_reduce(np.maximum(t1, t2))))
        else:
            pos, neg, zero = g > 0.0, g < 0.0, g == 0.0
            if pos.any():
                z_lo = max(z_lo, float(np.max(lo[pos] / g[pos])))
                z_hi = min(z_hi, float(np.min(hi[pos] / g[pos])))
            if neg.any():
                z_lo = max(z_lo, float(np.max(hi[neg] / g[neg])))
                z_hi = min(z_hi, float(np.min(lo[neg] / g[neg])))
            if zero.any() and (np.any(lo[zero] > 0.0) or np.any(hi[zero] < 0.0)):
                z_lo = np.inf
    if z_lo > z_hi:
        _interval_failed(True, level)
    if h > 0.0:
        z = -f / h
    else:  # linear (or zero) objective: the bound it decreases towards, else 0
        z = np.inf if f < 0.0 else (-np.inf if f > 0.0 else 0.0)
    z = min(max(z, z_lo), z_hi)
    if not np.isfinite(z):
        _interval_failed(False, level)
    return np.array([z])


def _interval_failed(infeasible: bool, level: Any) -> None:
    """Raise the SolverError of an infeasible (else unbounded) one-dimensional level QP."""
    what = "infeasible" if infeasible else "unbounded"
    raise SolverError("interval", f"{what} one-dimensional level QP", level=level, status=what)
