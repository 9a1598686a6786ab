"""Helpers shared by the classic methods: options, equality-level stacking, projection, status."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from controller.errors import MethodError
from controller.methods.base import (
    Method,
    MethodOptions,
    finite,
    nonneg,
    option,
    optional,
    positive,
    unit_interval,
)
from controller.problem import BOX_VIOLATED, OK, Box, Level, Solution, check_stack, finish

#: each level's ``(A, b)``: its matrix (m, n) and right-hand side (m,) (:func:`equality_rows`)
Rows = list[tuple[np.ndarray, np.ndarray]]

#: box tolerance of the status, as in :func:`controller.problem.finish` [rad/s]
BOX_TOL = 1e-7


@dataclass(frozen=True)
class LeastSquaresOptions(MethodOptions):
    """The options the pseudoinverse methods share (``pinv``, ``task_priority``, ``augmented``).

    Each method's own options add to these (its docstring says how it applies them).

    Attributes:
        damping: damped least squares lambda (or lambda_max with ``eps``), >= 0.
        eps: singular-region width of the damping schedule
            ``lambda^2 = (1 - (sigma_min/eps)^2) lambda_max^2`` for ``sigma_min < eps``, or None
            (:func:`controller.linalg.damped_pinv`).
        step: gain on the projected gradient (negative descends).
        rcond, atol: rank tolerance ``max(rcond * sigma_max, atol)``.
    """

    damping: float = option(0.0, nonneg)
    eps: float | None = option(None, optional(positive))
    step: float = option(1.0, finite)
    rcond: float = option(1e-10, unit_interval)
    atol: float = option(1e-12, nonneg)


class EqualityMethod(Method):
    """A method of equality levels only, computed by one function of the checked stack.

    Subclasses set ``name``, ``Options`` and ``compute``, a function
    ``compute(levels, box, g, rows, options, t0) -> Solution``: ``g`` the checked gradient
    (or None), ``rows`` the levels' :data:`Rows`, ``options`` the validated options and
    ``t0`` the start time [s, perf_counter] the Solution's ``solve_time`` is measured from.
    """

    compute: ClassVar[Callable[..., Solution]]

    def solve(self, levels: Sequence[Level], box: Box, gradient: Any = None) -> Solution:
        """The solution of ``compute`` with this object's options."""
        t0 = time.perf_counter()
        g = check_stack(levels, box, gradient, method=self.name)
        return self.compute(levels, box, g, equality_rows(levels, self.name), self.options, t0)

    @classmethod
    def call(cls, levels: Sequence[Level], box: Box, gradient: Any,
             options: Mapping[str, Any]) -> Solution:
        """The free function's solution: keyword ``options`` validated (none: the defaults).

        Raises:
            MethodError: an inequality level. InputError: bad shapes or option.
        """
        t0 = time.perf_counter()
        opts = cls.Options.of(options) if options else default_options(cls.Options)
        g = check_stack(levels, box, gradient, method=cls.name)
        return cls.compute(levels, box, g, equality_rows(levels, cls.name), opts, t0)

    def check(self, levels: Sequence[Level], box: Box) -> None:
        """Equality levels only (MethodError naming the first inequality level)."""
        equality_rows(levels, self.name)


@functools.cache
def default_options(cls: type[MethodOptions]) -> MethodOptions:
    """``cls()``, built once per options class (options are frozen: one object serves all)."""
    return cls()


def equality_rows(levels: Sequence[Level], method: str) -> Rows:
    """(A, b) of every level; an inequality level raises MethodError naming it."""
    rows = []
    for k, lev in enumerate(levels):
        if not lev.is_equality:
            raise MethodError(
                method,
                f"level {k} {lev.name!r} is an inequality level; {method} handles equality levels "
                "only (use hqp: it takes inequality levels)",
                level=lev.name or str(k),
            )
        rows.append((lev.A, lev.lower))
    return rows


def stack(rows: Sequence[tuple[np.ndarray, np.ndarray]], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Stack (A, b) pairs into one (sum m_k, n) system (0 rows when there is none)."""
    if not rows:
        return np.zeros((0, n)), np.zeros(0)
    if len(rows) == 1:
        return rows[0]
    return np.vstack([A for A, _ in rows]), np.concatenate([b for _, b in rows])


def project(Z: np.ndarray | None, g: np.ndarray) -> np.ndarray:
    """``Z Z^T g``: the orthogonal projection of g on span Z (Z None = identity)."""
    return g.copy() if Z is None else Z @ (Z.T @ g)


def box_violation(qdot: np.ndarray, box: Box) -> float:
    """Largest amount by which qdot leaves the box [rad/s] (0.0 inside); same as Box.violation, faster."""
    if qdot.size == 0:
        return 0.0
    return max(0.0, float(np.maximum(box.lower - qdot, qdot - box.upper).max()))


def done(qdot: np.ndarray, levels: Sequence[Level], box: Box, *, method: str, t0: float,
         info: dict[str, Any], status: str | None = None, **extra: Any) -> Solution:
    """:func:`controller.problem.finish` with ``info["box_violation"]`` [rad/s] filled in.

    The status defaults to ``box_violated`` (violation > BOX_TOL) or ``ok`` (scales are all
    1 here).
    """
    viol = box_violation(qdot, box)
    info["box_violation"] = viol
    if status is None:
        status = BOX_VIOLATED if viol > BOX_TOL else OK
    return finish(qdot, levels, box, method=method, t0=t0, status=status, info=info, **extra)
