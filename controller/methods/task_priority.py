r"""Task-priority redundancy resolution for any number of equality levels.

Siciliano-Slotine recursion (``variant="siciliano"``, default), with ``qdot_0 = 0``, ``P_0 = I``:

    qdot_k = qdot_{k-1} + (J_k P_{k-1})^# (b_k - J_k qdot_{k-1}),
    P_k    = P_{k-1} - (J_k P_{k-1})^# (J_k P_{k-1}).

Chiaverini's singularity-robust variant (``variant="chiaverini"``) drops the inverse coupling
through ``(J_k P_{k-1})^#``: ``qdot = J_1^# b_1 + P_1 J_2^# b_2 + P_2 J_3^# b_3 + ...``; lower
levels are then not met exactly even when feasible, but no term blows up at an algorithmic
singularity.

Both use ``P_k = Z_k Z_k^T`` with an orthonormal basis ``Z_k`` of the null space of the levels
1..k (``Z_k = Z_{k-1} ker(J_k Z_{k-1})``) and ``(J_k P_{k-1})^# = Z_{k-1} (J_k Z_{k-1})^#``, the
same matrices computed on the smaller ``m_k x dim(Z_{k-1})`` blocks; one SVD per level gives
the (damped) pseudoinverse and the next basis. Damping acts on the task terms only: the
projectors stay exact, so lower levels never disturb higher ones. The gradient is projected in
the last null space: ``qdot += step P_K grad H``. The box is not enforced (``box_violated``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from controller.linalg import BASIS_ZERO, _decompose
from controller.methods._common import EqualityMethod, LeastSquaresOptions, Rows, done, project
from controller.methods.base import choice, option, register
from controller.problem import Box, Level, Solution


@dataclass(frozen=True)
class TaskPriorityOptions(LeastSquaresOptions):
    """Options of :func:`task_priority`: those of the pseudoinverse methods, and the variant.

    See :class:`~controller.methods._common.LeastSquaresOptions`; the damping (``damping``,
    ``eps``) acts on every task term.

    Attributes:
        variant: ``"siciliano"`` or ``"chiaverini"``: the recursion (module docstring).
    """

    method: ClassVar[str] = "task_priority"
    variant: str = option("siciliano", choice("siciliano", "chiaverini"))


def task_priority(levels: Sequence[Level], box: Box, *, gradient: Any = None,
                  **options: Any) -> Solution:
    """Recursive task-priority solution (Siciliano-Slotine, or Chiaverini's variant).

    Args:
        levels: equality levels, highest priority first.
        box: joint-velocity bounds [rad/s]; only checked, never enforced.
        gradient: (n,) gradient of H(q) to maximise, projected in the null space of all levels.
        **options: the fields of :class:`TaskPriorityOptions` (``variant``, ``damping``,
            ``eps``, ``step``, ``rcond``, ``atol``).

    Returns:
        Solution with scales all 1.0, residuals per level and status ``box_violated`` or
        ``ok``; info: ``projected_ranks`` (rank of J_k P_{k-1} per level), ``null_dim``
        (dimension left for the gradient), ``box_violation`` [rad/s].

    Raises:
        MethodError: an inequality level. InputError: bad shapes or option (e.g. a
            ``variant`` other than the two).
    """
    return TaskPriority.call(levels, box, gradient, options)


def _task_priority(levels: Sequence[Level], box: Box, g: np.ndarray | None, rows: Rows,
                   opts: TaskPriorityOptions, t0: float) -> Solution:
    """The recursion over the checked ``rows``, one level at a time in the freedom left."""
    n = box.n
    rc, at, lam, eps = opts.rcond, opts.atol, opts.damping, opts.eps
    robust = opts.variant == "chiaverini"
    qdot = np.zeros(n)
    Z: np.ndarray | None = None  # None stands for the identity (nothing fixed yet)
    ranks: list[int] = []
    for A, b in rows:
        if Z is not None and Z.shape[1] == 0:  # no freedom left
            ranks.append(0)
            continue
        AZ = A if Z is None else A @ Z
        dec = _decompose(AZ, rc, at, lam, eps, True)
        ranks.append(dec.rank)
        if Z is None:
            qdot += dec.pinv @ (b - A @ qdot)
        elif robust:
            qdot += project(Z, _decompose(A, rc, at, lam, eps, False).pinv @ b)
        else:
            qdot += Z @ (dec.pinv @ (b - A @ qdot))
        if Z is None:
            Z = dec.basis
        else:
            Z = Z @ dec.basis
            Z[np.abs(Z) < BASIS_ZERO] = 0.0
    if g is not None and opts.step != 0.0:
        qdot += opts.step * project(Z, g)
    info = {
        "variant": opts.variant,
        "projected_ranks": tuple(ranks),
        "null_dim": n if Z is None else int(Z.shape[1]),
    }
    return done(qdot, levels, box, method="task_priority", t0=t0, info=info)


@register
class TaskPriority(EqualityMethod):
    """The recursion of :func:`task_priority` (either variant), as a method object."""

    name = "task_priority"
    Options = TaskPriorityOptions
    compute = staticmethod(_task_priority)
