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

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from controller.linalg import _count, _decompose, _svd
from controller.methods._common import EqualityMethod, done, equality_rows, project, stack
from controller.methods.base import (
    MethodOptions,
    finite,
    nonneg,
    option,
    optional,
    positive,
    register,
    unit_interval,
)
from controller.problem import (
    ALGORITHMIC_SINGULARITY,
    SINGULAR,
    Box,
    Level,
    Solution,
    check_stack,
)


@dataclass(frozen=True)
class AugmentedOptions(MethodOptions):
    """Options of :func:`augmented`.

    Attributes:
        damping, eps: damped least squares on J_e instead of the pseudoinverse (``eps``:
            singular-region schedule).
        step: gain on the projected gradient.
        rcond, atol: rank tolerance.
    """

    method: ClassVar[str] = "augmented"
    damping: float = option(0.0, nonneg)
    eps: float | None = option(None, optional(positive))
    step: float = option(1.0, finite)
    rcond: float = option(1e-10, unit_interval)
    atol: float = option(1e-12, nonneg)


_DEFAULTS = AugmentedOptions()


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
    t0 = time.perf_counter()
    opts = AugmentedOptions.of(options) if options else _DEFAULTS
    return _augmented(levels, box, gradient, opts, t0)


def _augmented(levels: Sequence[Level], box: Box, gradient: Any, opts: AugmentedOptions,
               t0: float) -> Solution:
    """The augmented solution with validated options."""
    g = check_stack(levels, box, gradient, method="augmented")
    rows = equality_rows(levels, "augmented")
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
    """:func:`augmented` as a method object."""

    name = "augmented"
    Options = AugmentedOptions
    compute = staticmethod(_augmented)
