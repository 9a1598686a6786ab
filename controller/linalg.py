r"""Small dense linear algebra for redundancy resolution, fast enough for a 1 kHz loop.

Every function takes a task Jacobian ``J`` of shape (m, n) (m task rows, n joints) and works in
whatever units its rows carry. Rank decisions use a tolerance relative to the largest singular
value: a singular value ``s`` counts when ``s > max(rcond * s_max, atol)``.

Speed: for an undamped pseudoinverse (or a scheduled damping far from the singular region)
with ``m <= n`` and a well-conditioned ``J`` (a Cholesky-based bound on its condition number
below 1e3), the pseudoinverse is computed from the Cholesky factor of the small ``m x m``
matrix ``J J^T`` (about 2x faster than an SVD); this is mathematically the same matrix, since
then every singular value passes the rank test. Otherwise one SVD is used (LAPACK gesdd
through scipy, without numpy's wrapper overhead), and :func:`decompose` returns the
pseudoinverse, the rank and a null-space basis from that single SVD, so that callers never
factor a matrix twice. The underscore kernels (``_decompose``, ``_svd``, ``_count``) skip input
validation; they are for the method modules, which hold validated :class:`Level` arrays.

Damped least squares (:func:`damped_pinv`): ``J^T (J J^T + lambda^2 I)^-1``. With ``eps`` the
damping is switched on only near a singularity (the schedule of Nakamura/Maciejewski-Klein,
used by Chiaverini): ``lambda^2 = (1 - (sigma_min / eps)^2) lambda_max^2`` when
``sigma_min < eps``, else 0.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from scipy.linalg import lapack

from controller.errors import InputError

#: entries of a null-space basis below this magnitude are set to 0 (they cause spurious failures)
BASIS_ZERO = 1e-14
#: largest Cholesky-bounded condition number of ``J J^T (+ lambda^2 I)`` for the fast path
_FAST_COND = 1e6


class Decomposition(NamedTuple):
    """What :func:`decompose` returns.

    Attributes:
        pinv: (n, m) pseudoinverse (damped when a damping was applied).
        basis: (n, n - rank) orthonormal basis of ker J, or None when not asked for.
        rank: numerical rank of J.
        damping_sq: the lambda^2 actually applied (0.0 when undamped).
        sigma: singular values of J (descending), or None on the Cholesky fast path.
    """

    pinv: np.ndarray
    basis: np.ndarray | None
    rank: int
    damping_sq: float
    sigma: np.ndarray | None


# ---------------------------------------------------------------------------------------------
# validation
def _matrix(J: Any, what: str = "J") -> np.ndarray:
    try:
        arr = np.asarray(J, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(what, "a numeric (m, n) matrix", type(J).__name__, detail=str(exc)) from None
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2:
        raise InputError(what, "a 2-D (m, n) matrix", f"shape {arr.shape}")
    if not _all_finite(arr):
        raise InputError(what, "finite entries", "NaN or inf")
    return arr


def _all_finite(arr: np.ndarray) -> bool:
    # the sum is finite iff every entry is, unless finite entries overflow: then check each
    return math.isfinite(float(arr.sum())) or bool(np.isfinite(arr).all())


def _num(value: Any, what: str, expected: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(what, expected, repr(value)) from None


def _tolerances(rcond: Any, atol: Any) -> tuple[float, float]:
    rc = _num(rcond, "rcond", "a number in [0, 1)")
    at = _num(atol, "atol", "a finite number >= 0")
    if not 0.0 <= rc < 1.0:
        raise InputError("rcond", "a number in [0, 1)", rcond)
    if not (math.isfinite(at) and at >= 0.0):
        raise InputError("atol", "a finite number >= 0", atol)
    return rc, at


def _damping_args(damping: Any, eps: Any) -> tuple[float, float | None]:
    lam = _num(damping, "damping", "a finite number >= 0")
    if not (math.isfinite(lam) and lam >= 0.0):
        raise InputError("damping", "a finite number >= 0", damping)
    if eps is None:
        return lam, None
    e = _num(eps, "eps", "a finite number > 0 (or None)")
    if not (math.isfinite(e) and e > 0.0):
        raise InputError("eps", "a finite number > 0 (or None)", eps)
    return lam, e


# ---------------------------------------------------------------------------------------------
# kernels (no validation; J is a finite float (m, n) array)
def _svd(J: np.ndarray, full: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """U, s, Vt of J; ``full`` gives the square (n, n) Vt needed for a null-space basis."""
    m, n = J.shape
    if m == 0 or n == 0:
        return np.zeros((m, 0)), np.zeros(0), np.eye(n) if full else np.zeros((0, n))
    u, s, vt, info = lapack.dgesdd(J, full_matrices=int(full))
    if info != 0:  # divide-and-conquer did not converge: use the QR-iteration driver
        u, s, vt, info = lapack.dgesvd(J, full_matrices=int(full))
        if info != 0:
            u, s, vt = np.linalg.svd(J, full_matrices=full)
    return u, s, vt


def _count(s: np.ndarray, rcond: float, atol: float) -> int:
    if s.size == 0:
        return 0
    return int(np.count_nonzero(s > max(rcond * s[0], atol)))


def damping_schedule(sigma_min: float, damping: float, eps: float | None) -> float:
    """Damping factor lambda^2 for a smallest singular value ``sigma_min``.

    Args:
        sigma_min: smallest singular value of the Jacobian (task units per rad/s).
        damping: lambda_max, the damping at the singularity (task units).
        eps: width of the singular region; None applies ``damping`` everywhere.

    Returns:
        ``damping**2`` when ``eps`` is None; otherwise
        ``(1 - (sigma_min/eps)**2) * damping**2`` inside the region ``sigma_min < eps``, else 0.
    """
    if eps is None:
        return damping * damping
    if sigma_min >= eps:
        return 0.0
    return (1.0 - (sigma_min / eps) ** 2) * damping * damping


def _cholesky_pinv(J: np.ndarray, rcond: float, atol: float) -> np.ndarray | None:
    """``J^T (J J^T)^-1`` from a Cholesky factor, or None when not safely applicable.

    Returned only when J provably has full row rank under the (rcond, atol) test and is well
    conditioned: sigma_min >= 1/||L^-1||_F, sigma_max <= ||J||_F, cond(J J^T) <= 1e6.
    """
    m, n = J.shape
    if m == 0 or m > n:
        return None
    G = J @ J.T
    L, info = lapack.dpotrf(G, lower=1)
    if info != 0:
        return None
    Li, info = lapack.dtrtri(L, lower=1)
    if info != 0:
        return None
    li_norm2 = float(np.vdot(Li, Li))
    if math.sqrt(float(np.vdot(G, G))) * li_norm2 > _FAST_COND:
        return None
    sigma_low = 1.0 / math.sqrt(li_norm2)
    sigma_high = math.sqrt(float(np.vdot(J, J)))
    if not sigma_low > max(rcond * sigma_high, atol):
        return None
    M = Li @ J
    return M.T @ Li


def _from_svd(u: np.ndarray, s: np.ndarray, vt: np.ndarray, r: int, lam2: float) -> np.ndarray:
    n, m = vt.shape[1], u.shape[0]
    if lam2 > 0.0:
        k = s.size
        return (vt[:k].T * (s / (s * s + lam2))) @ u[:, :k].T
    if r == 0:
        return np.zeros((n, m))
    return (vt[:r].T / s[:r]) @ u[:, :r].T


def _decompose(J: np.ndarray, rcond: float, atol: float, damping: float, eps: float | None,
               basis: bool) -> Decomposition:
    m, n = J.shape
    # fast path: undamped, or scheduled damping away from the singular region (then lambda = 0)
    if not basis and (damping == 0.0 or eps is not None):
        P = _cholesky_pinv(J, rcond, atol)
        if P is not None:
            if eps is None:
                return Decomposition(P, None, m, 0.0, None)
            # ||P||_2 = 1/sigma_min <= ||P||_F: a lower bound on sigma_min
            if 1.0 / math.sqrt(float(np.vdot(P, P))) >= eps:
                return Decomposition(P, None, m, 0.0, None)
    u, s, vt = _svd(J, full=basis)
    r = _count(s, rcond, atol)
    sigma_min = float(s[-1]) if (s.size and s.size == min(m, n)) else 0.0
    lam2 = damping_schedule(sigma_min, damping, eps) if damping > 0.0 else 0.0
    P = _from_svd(u, s, vt, r, lam2)
    Z = None
    if basis:
        Z = vt[r:].T.copy()
        Z[np.abs(Z) < BASIS_ZERO] = 0.0
    return Decomposition(P, Z, r, lam2, s)


# ---------------------------------------------------------------------------------------------
# public API
def decompose(
    J: Any,
    *,
    rcond: float = 1e-10,
    atol: float = 0.0,
    damping: float = 0.0,
    eps: float | None = None,
    basis: bool = False,
) -> Decomposition:
    """Pseudoinverse (optionally damped), rank and optionally a null-space basis from one factorisation.

    Args:
        J: (m, n) matrix.
        rcond: rank tolerance relative to the largest singular value.
        atol: absolute floor of the rank tolerance (task units).
        damping: lambda (or lambda_max with ``eps``) of damped least squares; 0 = undamped.
        eps: singular-region width of the damping schedule (see :func:`damping_schedule`).
        basis: also return an orthonormal basis of ker J (always of the *undamped* J).
    """
    Jm = _matrix(J)
    rc, at = _tolerances(rcond, atol)
    lam, e = _damping_args(damping, eps)
    return _decompose(Jm, rc, at, lam, e, basis)


def pinv_svd(J: Any, *, rcond: float = 1e-10, atol: float = 0.0) -> np.ndarray:
    """Moore-Penrose pseudoinverse J^# (n, m), singular values below ``max(rcond*s_max, atol)`` dropped."""
    return decompose(J, rcond=rcond, atol=atol).pinv


def rank(J: Any, *, rcond: float = 1e-10, atol: float = 0.0) -> int:
    """Numerical rank: number of singular values above ``max(rcond * s_max, atol)``."""
    Jm = _matrix(J)
    rc, at = _tolerances(rcond, atol)
    if Jm.size == 0:
        return 0
    s = lapack.dgesdd(Jm, compute_uv=0)[1]
    return _count(s, rc, at)


def damped_pinv(J: Any, damping: float, *, eps: float | None = None, rcond: float = 1e-10,
                atol: float = 0.0) -> np.ndarray:
    """Damped least-squares inverse ``J^T (J J^T + lambda^2 I)^-1`` (n, m).

    Args:
        J: (m, n) matrix.
        damping: lambda >= 0 (task units); with ``eps`` it is lambda_max of the schedule.
        eps: None (constant damping) or the singular-region width: lambda^2 =
            (1 - (sigma_min/eps)^2) lambda_max^2 when sigma_min < eps, else 0 (no damping).
        rcond: rank tolerance relative to the largest singular value, used when the applied
            damping is 0 (plain pseudoinverse).
        atol: absolute floor of that rank tolerance (task units).
    """
    return decompose(J, damping=damping, eps=eps, rcond=rcond, atol=atol).pinv


def weight_inverse_root(W: Any, n: int | None = None, *, what: str = "W") -> np.ndarray:
    """A matrix S (n, n) with ``S S^T = W^-1``, so that ``J_W^# = S (J S)^#``.

    For a diagonal W given as (n,) positive entries S = diag(1/sqrt(w)) = W^{-1/2}; for a full
    SPD (n, n) W, S = L^{-T} from the Cholesky factor W = L L^T (it gives the same J_W^# as the
    symmetric root W^{-1/2}, since the weighted minimum-norm solution is unique).

    Raises:
        InputError: W not finite, not symmetric, not positive definite, or of the wrong size.
    """
    try:
        Wm = np.asarray(W, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(what, "an SPD (n, n) matrix or (n,) positive diagonal", type(W).__name__,
                         detail=str(exc)) from None
    size = Wm.shape[0] if Wm.ndim >= 1 else 0
    if n is not None and (Wm.ndim not in (1, 2) or size != n):
        raise InputError(what, f"shape ({n},) or ({n}, {n})", f"shape {Wm.shape}")
    if not np.all(np.isfinite(Wm)):
        raise InputError(what, "finite entries", "NaN or inf")
    if Wm.ndim == 1:
        if not np.all(Wm > 0.0):
            raise InputError(what, "a positive diagonal (all entries > 0)", f"min {Wm.min()}")
        return np.diag(1.0 / np.sqrt(Wm))
    if Wm.ndim != 2 or Wm.shape[0] != Wm.shape[1]:
        raise InputError(what, "a square (n, n) matrix", f"shape {Wm.shape}")
    asym = float(np.max(np.abs(Wm - Wm.T), initial=0.0))
    if asym > 1e-10 * max(1.0, float(np.max(np.abs(Wm), initial=0.0))):
        raise InputError(what, "a symmetric matrix", f"max |W - W^T| = {asym:.3g}")
    L, info = lapack.dpotrf(Wm, lower=1)
    if info != 0:
        raise InputError(what, "a positive definite matrix", "Cholesky failed (not SPD)")
    Li, info = lapack.dtrtri(L, lower=1)
    if info != 0:
        raise InputError(what, "a positive definite matrix", "singular Cholesky factor")
    return Li.T


def weighted_pinv(J: Any, W: Any, *, rcond: float = 1e-10, atol: float = 0.0, damping: float = 0.0,
                  eps: float | None = None) -> np.ndarray:
    """Weighted pseudoinverse ``J_W^# = W^{-1/2} (J W^{-1/2})^#`` (n, m) (seed Ex. 2, form (4)).

    Valid when J loses rank; equals ``W^-1 J^T (J W^-1 J^T)^-1`` when J has full row rank.
    ``J_W^# v`` minimises ``qdot^T W qdot`` among the least-squares solutions of ``J qdot = v``.

    Args:
        J: (m, n) matrix.
        W: SPD (n, n) matrix (e.g. the inertia matrix) or (n,) positive diagonal.
        rcond: rank tolerance relative to the largest singular value of ``J W^{-1/2}``.
        atol: absolute floor of that rank tolerance.
        damping: optional damped least squares on ``J W^{-1/2}``: lambda >= 0 (see
            :func:`damped_pinv`); 0 is none.
        eps: None (constant damping) or the singular-region width of the damping schedule, as
            in :func:`damped_pinv`.
    """
    Jm = _matrix(J)
    S = weight_inverse_root(W, Jm.shape[1])
    return S @ decompose(Jm @ S, rcond=rcond, atol=atol, damping=damping, eps=eps).pinv


def null_space_projector(J: Any, J_pinv: Any = None, *, rcond: float = 1e-10,
                         atol: float = 0.0) -> np.ndarray:
    """``I - J_pinv J`` (n, n); ``J_pinv`` defaults to :func:`pinv_svd` of J.

    With a weighted pseudoinverse it is the W-weighted projector; with a damped one it is not
    an exact projector.
    """
    Jm = _matrix(J)
    n = Jm.shape[1]
    if J_pinv is None:
        P = pinv_svd(Jm, rcond=rcond, atol=atol)
    else:
        P = _matrix(J_pinv, "J_pinv")
        if P.shape != (n, Jm.shape[0]):
            raise InputError("J_pinv", f"shape {(n, Jm.shape[0])} to match J {Jm.shape}",
                             f"shape {P.shape}")
    out = -(P @ Jm)
    out.flat[:: n + 1] += 1.0
    return out


def null_space_basis(J: Any, *, rcond: float = 1e-10, atol: float = 0.0) -> np.ndarray:
    """Orthonormal basis Z (n, n - rank) of ker J; entries below 1e-14 in magnitude are zeroed."""
    return decompose(J, rcond=rcond, atol=atol, basis=True).basis
