"""The small dense QP every backend solves, and the shared backend machinery.

Standard form (all arrays dense, float64)::

    minimise    1/2 x' H x + f' x
    subject to  lo <= C x <= hi        (general rows; +-inf allowed)
                lb <=   x <= ub        (optional simple bounds; +-inf allowed)

``H`` must be symmetric positive semidefinite; backends that need it definite (quadprog) add
the smallest diagonal shift that makes a Cholesky factorisation succeed. A backend keeps one
solver object per problem shape ``(n, m, has_bounds)``, builds it on first use and from then
on only updates its data and warm-starts it from the previous solution of that shape.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from controller.errors import InputError, SolverError

_all = np.logical_and.reduce  # ndarray.all without its Python-level wrapper

#: finite stand-in for an infinite bound, for solvers that want finite numbers
BIG = 1e30


@dataclass
class QPResult:
    """Outcome of one QP solve.

    Attributes:
        x: (n,) the solution.
        status: the backend's own status text (``"solved"`` when it has no text).
        iterations: iterations the backend reports, or None.
    """

    x: np.ndarray
    status: str
    iterations: int | None = None


class QPBackend(abc.ABC):
    """A QP solver behind the standard form of this module.

    Subclasses define ``name``, ``package`` (the module that must be importable), the default
    ``settings`` and ``_solve``. Keyword arguments of the constructor override settings.
    """

    name: ClassVar[str] = ""
    package: ClassVar[str] = ""
    defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, **settings: Any) -> None:
        unknown = set(settings) - set(self.defaults)
        if unknown:
            from controller.errors import UnknownNameError

            raise UnknownNameError(f"{self.name} setting", min(unknown), self.defaults)
        self.settings: dict[str, Any] = {**self.defaults, **settings}
        self._cache: dict[tuple[int, int, bool], Any] = {}

    def solve(
        self,
        H: np.ndarray,
        f: np.ndarray,
        C: np.ndarray | None = None,
        lo: np.ndarray | None = None,
        hi: np.ndarray | None = None,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
        *,
        level: Any = None,
    ) -> QPResult:
        """Solve the QP; raise :class:`SolverError` (with ``level``) when the backend fails.

        Args:
            H: (n, n) symmetric PSD Hessian.
            f: (n,) linear term.
            C: (m, n) general rows, or None for none.
            lo, hi: (m,) bounds of the rows (``-inf``/``inf`` allowed).
            lb, ub: (n,) simple bounds, or None for none.
            level: label of the hierarchy level, carried by a :class:`SolverError`.
        """
        n = f.shape[0]
        if C is None:
            C = np.zeros((0, n))
            lo = hi = np.zeros(0)
        if H.shape != (n, n) or C.shape[1] != n or lo.shape != (C.shape[0],) or hi.shape != lo.shape:
            raise InputError("QP data", f"H ({n}, {n}), C (m, {n}), lo/hi (m,)",
                             f"H {H.shape}, C {C.shape}, lo {lo.shape}, hi {hi.shape}")
        has_bounds = lb is not None
        if has_bounds and (lb.shape != (n,) or ub is None or ub.shape != (n,)):
            raise InputError("QP bounds", f"lb, ub of shape ({n},)",
                             f"{None if lb is None else lb.shape}, {None if ub is None else ub.shape}")
        result = self._solve((n, C.shape[0], has_bounds), H, f, C, lo, hi, lb, ub, level)
        if not _all(np.isfinite(result.x)):
            raise SolverError(self.name, "returned a non-finite solution", level=level,
                              status=result.status)
        return result

    @abc.abstractmethod
    def _solve(
        self,
        key: tuple[int, int, bool],
        H: np.ndarray,
        f: np.ndarray,
        C: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        lb: np.ndarray | None,
        ub: np.ndarray | None,
        level: Any,
    ) -> QPResult:
        """Backend-specific solve of a validated problem of shape ``key``."""

    def reset(self) -> None:
        """Forget every cached solver object (the next solve of each shape builds anew)."""
        self._cache.clear()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, shapes cached: {len(self._cache)})"


def definite(H: np.ndarray, *, floor: float = 1e-12) -> np.ndarray:
    """``H`` or ``H + eps I`` with the smallest ``eps`` (from ``floor`` up) that is definite.

    For backends that require a positive-definite Hessian. ``floor`` is relative to the
    largest diagonal entry of ``H`` (or absolute when ``H`` is zero).
    """
    scale = max(float(np.max(np.abs(np.diag(H)), initial=0.0)), 1.0)
    eps = 0.0
    for _ in range(8):
        try:
            np.linalg.cholesky(H if eps == 0.0 else H + eps * np.eye(H.shape[0]))
            return H if eps == 0.0 else H + eps * np.eye(H.shape[0])
        except np.linalg.LinAlgError:
            eps = floor * scale if eps == 0.0 else eps * 100.0
    return H + eps * np.eye(H.shape[0])
