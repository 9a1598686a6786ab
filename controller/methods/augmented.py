r"""Task augmentation (extended Jacobian): all levels stacked and solved as one system.

``J_e = [J_1; ...; J_k]``, ``b_e = [b_1; ...; b_k]``, ``qdot = J_e^{-1} b_e`` when J_e is square
and nonsingular, else the least-squares minimum-norm ``J_e^# b_e`` (damped when asked).

Singularities (seed Ex. 4): ``ranks = (rank J_1, ..., rank J_k, rank J_e)``. An *algorithmic*
singularity is ``rank J_e < sum_i rank J_i`` (each task is fine alone, together they conflict);
a *kinematic* singularity of a level is ``rank J_i < m_i``. Status precedence:
``algorithmic_singularity`` > ``singular`` > ``box_violated`` > ``ok``; the box violation is
always in ``info["box_violation"]``, so a lower-precedence condition is never hidden.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from controller.linalg import _count, _decompose, _svd
from controller.methods._common import (
    EqualityMethod,
    LeastSquaresOptions,
    Rows,
    done,
    project,
    stack,
)
from controller.methods.base import register
from controller.problem import ALGORITHMIC_SINGULARITY, SINGULAR, Box, Level, Solution


@dataclass(frozen=True)
class AugmentedOptions(LeastSquaresOptions):
    """Options of :func:`augmented`: those of the pseudoinverse methods.

    See :class:`~controller.methods._common.LeastSquaresOptions`; the damping (``damping``,
    ``eps``) acts on J_e instead of its pseudoinverse.
    """

    method: ClassVar[str] = "augmented"


def _rank(A: np.ndarray, rcond: float, atol: float) -> int:
    return _count(_svd(A, False)[1], rcond, atol)


def augmented(levels: Sequence[Level], box: Box, *, gradient: Any = None, **options: Any) -> Solution:
    """Solve the extended system ``J_e qdot = b_e`` and report (algorithmic) singularities.

    Args:
        levels: equality levels (their order only matters for the reported ranks).
        box: joint-velocity bounds [rad/s]; only checked, never enforced.
        gradient: (n,) gradient of H(q) to maximise, projected in ker J_e (no effect when
            J_e is square and nonsingular).
        **options: the fields of :class:`AugmentedOptions` (``damping``, ``eps``, ``step``,
            ``rcond``, ``atol``).

    Returns:
        Solution with ``ranks``, ``singular`` (algorithmic singularity) and status as in the
        module docstring; qdot is returned in every case. info: ``kinematic_singular`` (names
        of rank-deficient levels), ``exact_inverse`` (bool), ``damping_sq``, ``box_violation``.

    Raises:
        MethodError: an inequality level. InputError: bad shapes or option.
    """
    return Augmented.call(levels, box, gradient, options)


def _augmented(levels: Sequence[Level], box: Box, g: np.ndarray | None, rows: Rows,
               opts: AugmentedOptions, t0: float) -> Solution:
    """``J_e qdot = b_e`` for the checked ``rows``: solved when square, else least squares."""
    n = box.n
    rc, at = opts.rcond, opts.atol
    level_ranks = [_rank(A, rc, at) for A, _ in rows]
    Je, be = stack(rows, n)
    dec = _decompose(Je, rc, at, opts.damping, opts.eps, g is not None)
    exact = Je.shape == (n, n) and dec.rank == n and dec.damping_sq == 0.0
    qdot = np.linalg.solve(Je, be) if exact else dec.pinv @ be
    if g is not None and opts.step != 0.0 and dec.basis.shape[1] > 0:
        qdot += opts.step * project(dec.basis, g)
    algorithmic = dec.rank < sum(level_ranks)
    kinematic = [lev.name or str(k) for k, (lev, r) in enumerate(zip(levels, level_ranks)) if r < lev.m]
    status = ALGORITHMIC_SINGULARITY if algorithmic else (SINGULAR if kinematic else None)
    info = {"kinematic_singular": kinematic, "exact_inverse": exact, "damping_sq": dec.damping_sq}
    return done(qdot, levels, box, method="augmented", t0=t0, status=status,
                  ranks=(*level_ranks, dec.rank), singular=algorithmic, info=info)


@register
class Augmented(EqualityMethod):
    """The extended-Jacobian solution of :func:`augmented`, as a method object."""

    name = "augmented"
    Options = AugmentedOptions
    compute = staticmethod(_augmented)
