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

from controller.errors import InputError, SolverError, UnknownNameError

_all = np.logical_and.reduce  # ndarray.all without its Python-level wrapper
_max = np.maximum.reduce  # likewise ndarray.max
_sum = np.add.reduce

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

    Args:
        **settings: backend settings overriding ``defaults``; each name must be one of
            ``defaults`` (:class:`~controller.errors.UnknownNameError` otherwise).
    """

    name: ClassVar[str] = ""
    package: ClassVar[str] = ""
    defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, **settings: Any) -> None:
        unknown = set(settings) - set(self.defaults)
        if unknown:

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
            lo: (m,) lower bounds of the rows (``-inf`` allowed).
            hi: (m,) upper bounds of the rows (``inf`` allowed).
            lb: (n,) lower simple bounds on ``x``, or None for no simple bounds.
            ub: (n,) upper simple bounds on ``x``, required with ``lb``.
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


@dataclass
class KKTResiduals:
    """How far ``(x, z)`` is from a KKT point of the standard-form QP (absolute values).

    Attributes:
        primal: largest violation of ``lo <= Cx <= hi`` and ``lb <= x <= ub``.
        dual: ``||Hx + f + C'z_C + z_box||_inf`` with multipliers that push on an infinite
            side dropped (they are not dual feasible).
        gap: duality gap ``x'Hx + f'x + sum(hi [z]+ + lo [z]-)`` (0 at the optimum; with
            ``dual`` ~0 it bounds the objective's excess over the optimum).
        dual_scale, gap_scale: the magnitudes the two are compared with (``max |Hx|, |f|,
            |C'z|`` and ``max |x'Hx|, |f'x|, |support|``).
        z_norm: ``||z||_1`` of those multipliers.
    """

    primal: float
    dual: float
    gap: float
    dual_scale: float
    gap_scale: float
    z_norm: float

    def passed(self, primal_tol: float, dual_tol: float, gap_tol: float) -> bool:
        """Whether the residuals meet the tolerances.

        Primal absolute, dual relative (``dual_tol * (1 + dual_scale)``), gap within
        ``gap_tol * (1 + gap_scale) + primal_tol * z_norm``.

        The gap is ``x'r + sum_i z_i (b_i - c_i'x)`` (``r`` the dual residual, ``b_i`` the
        side ``z_i`` pushes on): a point that meets its active rows only to ``primal_tol``
        has a gap of up to ``primal_tol * ||z||_1`` at an exact multiplier, so that much is
        what the primal tolerance already allows (complementarity to ``primal_tol``).

        Args:
            primal_tol: absolute tolerance on :attr:`primal`.
            dual_tol: tolerance on :attr:`dual`, relative to ``1 + dual_scale``.
            gap_tol: tolerance on :attr:`gap`, relative to ``1 + gap_scale``.
        """
        return (self.primal <= primal_tol and self.dual <= dual_tol * (1.0 + self.dual_scale)
                and abs(self.gap) <= gap_tol * (1.0 + self.gap_scale) + primal_tol * self.z_norm)



def kkt_residuals(H: np.ndarray, f: np.ndarray, C: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  lb: np.ndarray | None, ub: np.ndarray | None, x: np.ndarray,
                  z: np.ndarray) -> KKTResiduals:
    """KKT residuals of a solution ``x`` with multipliers ``z`` (``Hx + f + C'z_C + z_box = 0``).

    ``z`` holds the row multipliers (m,) followed, with bounds, by the box multipliers (n,);
    positive at an upper side, negative at a lower one. A few vector operations (~15 us at
    n = 7): cheap enough to check every solve of an iterative backend.
    """
    m = C.shape[0]
    Hx = H.dot(x)
    if lb is None:
        y = C.dot(x)
    elif m:  # the box as n more rows with C = I
        y = np.concatenate((C.dot(x), x))
        lo, hi = np.concatenate((lo, lb)), np.concatenate((hi, ub))
    else:  # the box only
        y, lo, hi = x, lb, ub
    side = np.where(z > 0.0, hi, lo)  # the bound each multiplier pushes on
    valid = np.isfinite(side)  # a multiplier on an infinite side is not dual feasible
    zs = np.where(valid, z, 0.0)
    support = float(zs.dot(np.where(valid, side, 0.0)))
    if m:
        Cz = C.T.dot(zs[:m])
        if lb is not None:
            Cz += zs[m:]
    else:
        Cz = zs if lb is not None else np.zeros_like(x)
    xHx, fx = float(x.dot(Hx)), float(f.dot(x))
    return KKTResiduals(
        primal=float(_max(np.maximum(lo - y, y - hi), initial=0.0)),
        dual=float(_max(np.abs(Hx + f + Cz), initial=0.0)), gap=xHx + fx + support,
        dual_scale=float(_max(np.abs(np.concatenate((Hx, f, Cz))), initial=0.0)),
        gap_scale=max(abs(xHx), abs(fx), abs(support)), z_norm=float(_sum(np.abs(zs))))
