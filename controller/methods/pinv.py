r"""Pseudoinverse family: plain, damped and weighted pseudoinverse of the stacked equality levels.

``qdot = J^# b + step (I - J^# J) grad H`` with ``J``, ``b`` all equality levels stacked.
Priorities are flattened: every level counts the same (least squares over all rows).
The box is *not* enforced: the raw output is returned and flagged ``box_violated`` when it
leaves the box (seed Ex. 3: 4R at q = 0 gives qdot_3 = 1.3333 > V_3 = 1).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from controller.linalg import _decompose, weight_inverse_root
from controller.methods._common import (
    done,
    equality_rows,
    finite,
    nonneg,
    optional,
    parse_options,
    positive,
    stack,
    unit_interval,
)
from controller.problem import Box, Level, Solution, check_stack

_SPEC = {
    "damping": (0.0, nonneg),
    "eps": (None, optional(positive)),
    "weights": (None, None),
    "step": (1.0, finite),
    "rcond": (1e-10, unit_interval),
    "atol": (1e-12, nonneg),
}


def pinv(levels: Sequence[Level], box: Box, *, gradient: Any = None, **options: Any) -> Solution:
    """Pseudoinverse solution of all equality levels stacked, plus the projected gradient.

    Args:
        levels: equality levels, priority order (flattened: all rows are weighted alike).
        box: joint-velocity bounds [rad/s]; only checked, never enforced.
        gradient: (n,) gradient of H(q) to maximise; projected in the null space of J.
        **options:
            damping (float, 0.0): damped least squares lambda (or lambda_max with ``eps``).
            eps (float | None): singular-region width of the damping schedule
                ``lambda^2 = (1 - (sigma_min/eps)^2) lambda_max^2`` for ``sigma_min < eps``.
            weights (array | None): SPD (n, n) matrix (e.g. the inertia matrix) or (n,)
                positive diagonal W: minimises ``qdot^T W qdot``; the gradient then goes
                through the W-weighted projector ``I - J_W^# J``.
            step (float, 1.0): gain on the projected gradient (negative descends).
            rcond (float, 1e-10), atol (float, 1e-12): rank tolerance
                ``max(rcond * sigma_max, atol)``.

    Returns:
        Solution with status ``box_violated`` or ``ok``; info: ``rank`` of J (of ``J W^{-1/2}``
        when weighted), ``damping_sq`` (applied lambda^2), ``box_violation`` [rad/s].

    Raises:
        MethodError: an inequality level. InputError: bad shapes, option or weights.
    """
    t0 = time.perf_counter()
    opts = parse_options("pinv", options, _SPEC)
    g = check_stack(levels, box, gradient, method="pinv")
    n = box.n
    J, b = stack(equality_rows(levels, "pinv"), n)
    S = None
    if opts["weights"] is not None:
        S = weight_inverse_root(opts["weights"], n, what="pinv option 'weights'")
        dec = _decompose(J @ S, opts["rcond"], opts["atol"], opts["damping"], opts["eps"], False)
        Jp = S @ dec.pinv
    else:
        dec = _decompose(J, opts["rcond"], opts["atol"], opts["damping"], opts["eps"], False)
        Jp = dec.pinv
    qdot = Jp @ b
    if g is not None and opts["step"] != 0.0:
        qdot += opts["step"] * (g - Jp @ (J @ g))
    info = {"rank": dec.rank, "damping_sq": dec.damping_sq,
            "weighted": S is not None}
    return done(qdot, levels, box, method="pinv", t0=t0, info=info)
