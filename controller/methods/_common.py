"""Helpers shared by the classic methods: equality-level stacking, projection, the status."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np

from controller.errors import MethodError
from controller.methods.base import Method
from controller.problem import BOX_VIOLATED, OK, Box, Level, Solution, finish

#: box tolerance of the status, as in :func:`controller.problem.finish` [rad/s]
BOX_TOL = 1e-7


class EqualityMethod(Method):
    """A method of equality levels only, computed by one function of its validated options.

    Subclasses set ``name``, ``Options`` and ``compute``, a function
    ``compute(levels, box, gradient, options, t0) -> Solution`` (``t0``: the start time
    [s, perf_counter] the Solution's ``solve_time`` is measured from).
    """

    compute: ClassVar[Callable[..., Solution]]

    def solve(self, levels: Sequence[Level], box: Box, gradient: Any = None) -> Solution:
        """The solution of ``compute`` with this object's options."""
        return self.compute(levels, box, gradient, self.options, time.perf_counter())

    def check(self, levels: Sequence[Level], box: Box) -> None:
        """Equality levels only (MethodError naming the first inequality level)."""
        equality_rows(levels, self.name)


def equality_rows(levels: Sequence[Level], method: str) -> list[tuple[np.ndarray, np.ndarray]]:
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
