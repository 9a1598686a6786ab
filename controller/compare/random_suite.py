"""Seeded random single-task problems and their reference answers.

A problem is one equality level ``J qdot = v`` (J is m x n) under a joint-velocity box. Problem
``i`` of a suite is drawn from ``numpy.random.default_rng([seed, i])``, so it does not depend on
how the suite is split across worker processes.

Kinds:
    ``regular``: J of full rank min(m, n) with v in its range (m <= n: any v).
    ``rank_deficient``: rank(J) < min(m, n), v in the range of J.
    ``infeasible``: v has a component outside the range of J: no scale s > 0 is feasible.

Oracles (scipy is imported lazily, only here): :func:`lp_optimal_scale` (the largest scale
``s in [0, 1]`` with ``J qdot = s v`` inside the box) and :func:`min_norm_certificate` (KKT
conditions of ``min ||qdot|| s.t. J qdot = b, box``).
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from controller.errors import InputError, RedctlError
from controller.problem import Box, Level

KINDS = ("regular", "rank_deficient", "infeasible")


class MissingDependencyError(RedctlError, ImportError):
    """An optional package needed by a feature is not installed.

    Attributes:
        package: the distribution to install (``pip install <package>``).
        feature: what needs it.
    """

    def __init__(self, package: str, feature: str):
        self.package = package
        self.feature = feature
        super().__init__(f"{feature} needs the optional package {package!r}: "
                         f"pip install {package}  (or pip install 'redctl[test]')")


def optional_module(name: str, *, package: str, feature: str) -> ModuleType:
    """The optional module ``name``, imported; MissingDependencyError when it is not installed.

    ``package`` (what to ``pip install``) and ``feature`` (what needs it) go into the error.
    """
    try:
        return importlib.import_module(name)
    except ImportError:
        raise MissingDependencyError(package, feature) from None


def _optimize() -> Any:
    return optional_module("scipy.optimize", package="scipy",
                           feature="the random-suite oracles (LP scale, KKT check)")


@dataclass(frozen=True)
class RandomSpec:
    """How to draw a suite of random problems.

    Attributes:
        count: number of problems.
        seed: base seed; problem ``i`` uses ``default_rng([seed, i])``.
        m_values: task dimensions to draw from.
        n_range: inclusive (min, max) number of joints.
        rank_deficient: probability of a rank-deficient J.
        infeasible: probability of a v outside the range of J.
        load: (min, max) of the load factor: the largest ratio |pinv(J) v|_i / bound_i, drawn
            log-uniformly (below 1 the pseudoinverse is feasible, far above 1 scaling is needed).
        bound_range: (min, max) of each box side [rad/s], drawn uniformly.
        zero_bound: probability that one side of a joint's box is 0 (a joint at a position limit).
        shifted_box: probability that the whole box is shifted by up to half its width per joint,
            so that it may exclude 0 (as acceleration bounds do around a previous command);
            when not even ``s = 0`` is feasible the LP-optimal scale is undefined (NaN).
    """

    count: int
    seed: int = 0
    m_values: tuple[int, ...] = (2, 3, 6)
    n_range: tuple[int, int] = (3, 10)
    rank_deficient: float = 0.15
    infeasible: float = 0.1
    load: tuple[float, float] = (0.3, 5.0)
    bound_range: tuple[float, float] = (0.2, 2.0)
    zero_bound: float = 0.05
    shifted_box: float = 0.0

    def __post_init__(self) -> None:
        if self.count < 1:
            raise InputError("random count", "an integer >= 1", self.count)
        if not self.m_values or min(self.m_values) < 1:
            raise InputError("random m", "a non-empty list of integers >= 1", self.m_values)
        lo, hi = self.n_range
        if lo < 1 or hi < lo:
            raise InputError("random n", "[min, max] with 1 <= min <= max", self.n_range)
        for name in ("rank_deficient", "infeasible", "zero_bound", "shifted_box"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise InputError(f"random {name}", "a probability in [0, 1]", p)
        if self.rank_deficient + self.infeasible > 1.0:
            raise InputError("random rank_deficient + infeasible", "a sum <= 1",
                             self.rank_deficient + self.infeasible)
        if not 0.0 < self.load[0] <= self.load[1]:
            raise InputError("random load", "[min, max] with 0 < min <= max", self.load)
        if not 0.0 < self.bound_range[0] <= self.bound_range[1]:
            raise InputError("random bound_range", "[min, max] with 0 < min <= max", self.bound_range)


@dataclass(frozen=True)
class RandomProblem:
    """One drawn problem: ``J qdot = v`` under ``lower <= qdot <= upper`` [rad/s]."""

    index: int
    kind: str
    J: np.ndarray
    v: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    rank: int

    @property
    def m(self) -> int:
        """Number of task rows."""
        return self.J.shape[0]

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.J.shape[1]

    def levels(self) -> list[Level]:
        """The single equality level, named ``task``."""
        return [Level(self.J, self.v, name="task")]

    def box(self) -> Box:
        """The joint-velocity box ``[lower, upper]`` [rad/s]."""
        return Box(self.lower, self.upper)


def _range_basis(J: np.ndarray, tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases of range(J) and of its orthogonal complement in R^m."""
    U, s, _ = np.linalg.svd(J)
    r = int(np.sum(s > tol * max(1.0, s[0] if s.size else 1.0)))
    return U[:, :r], U[:, r:]


def _load_ratio(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest |x_i| / bound_i over the joints whose bound on x_i's side is non-zero."""
    side = np.where(x >= 0.0, upper, -lower)
    ok = side > 1e-12
    if not np.any(ok):
        return 0.0
    return float(np.max(np.abs(x[ok]) / side[ok]))


def make_problem(spec: RandomSpec, index: int) -> RandomProblem:
    """Draw problem ``index`` of the suite ``spec`` (deterministic in (spec, index))."""
    rng = np.random.default_rng([int(spec.seed), int(index)])
    m = int(rng.choice(np.asarray(spec.m_values)))
    n = int(rng.integers(spec.n_range[0], spec.n_range[1] + 1))
    u = rng.random()
    kind = "infeasible" if u < spec.infeasible else (
        "rank_deficient" if u < spec.infeasible + spec.rank_deficient else "regular")
    full = min(m, n)
    if kind == "infeasible" and full == m:  # v can leave range(J) only if rank(J) < m
        rank = int(rng.integers(1, m)) if m > 1 else 0
    elif kind == "rank_deficient":
        rank = int(rng.integers(1, full)) if full > 1 else 0
    else:
        rank = full
    if rank == full:
        J = rng.standard_normal((m, n))
    elif rank == 0:
        J = np.zeros((m, n))
    else:
        J = rng.standard_normal((m, rank)) @ rng.standard_normal((rank, n))
    upper = rng.uniform(*spec.bound_range, size=n)
    lower = -rng.uniform(*spec.bound_range, size=n)
    upper[rng.random(n) < spec.zero_bound] = 0.0
    lower[rng.random(n) < spec.zero_bound] = 0.0
    if spec.shifted_box and rng.random() < spec.shifted_box:
        shift = rng.uniform(-0.5, 0.5, size=n) * (upper - lower)
        lower, upper = lower + shift, upper + shift
    rng_basis, null_basis = _range_basis(J)
    v = rng_basis @ rng.standard_normal(rng_basis.shape[1]) if rng_basis.shape[1] else np.zeros(m)
    x = np.linalg.pinv(J) @ v
    ratio = _load_ratio(x, lower, upper)
    load = float(np.exp(rng.uniform(np.log(spec.load[0]), np.log(spec.load[1]))))
    if ratio > 0.0:
        v = v * (load / ratio)
    if null_basis.shape[1] and (kind == "infeasible" or rank < m):
        if kind == "infeasible":
            w = null_basis @ rng.standard_normal(null_basis.shape[1])
            v = v + w * (max(np.linalg.norm(v), 1.0) / np.linalg.norm(w))
        elif kind == "regular":  # m > n: v stays in range(J), the rows are dependent
            kind = "rank_deficient"
    return RandomProblem(index=int(index), kind=kind, J=J, v=v, lower=lower, upper=upper,
                         rank=int(np.linalg.matrix_rank(J)) if J.any() else 0)


def make_suite(spec: RandomSpec, indices: Sequence[int] | None = None) -> list[RandomProblem]:
    """Problems ``indices`` (default: all ``spec.count``) of the suite."""
    idx = range(spec.count) if indices is None else indices
    return [make_problem(spec, i) for i in idx]


def _bounds(box: Box) -> list[tuple[float | None, float | None]]:
    return [(None if not np.isfinite(lo) else float(lo), None if not np.isfinite(hi) else float(hi))
            for lo, hi in zip(box.lower, box.upper)]


def lp_optimal_scale(J: np.ndarray, v: np.ndarray, box: Box) -> tuple[float, np.ndarray]:
    """The largest task scale: ``max s in [0, 1] s.t. J qdot = s v, lower <= qdot <= upper``.

    Solved with ``scipy.optimize.linprog`` (HiGHS). Returns ``(s, qdot)``; when not even
    ``s = 0`` is feasible (0 outside the box and J qdot = 0 impossible) returns ``(nan, nan...)``.
    """
    opt = _optimize()
    J = np.asarray(J, float)
    v = np.asarray(v, float).reshape(-1)
    m, n = J.shape
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_eq = np.hstack([J, -v[:, None]])
    res = opt.linprog(c, A_eq=A_eq, b_eq=np.zeros(m), bounds=_bounds(box) + [(0.0, 1.0)],
                      method="highs")
    if res.status != 0:
        return float("nan"), np.full(n, np.nan)
    return float(min(max(res.x[-1], 0.0), 1.0)), np.asarray(res.x[:n], float)


@dataclass(frozen=True)
class Certificate:
    """Outcome of the minimum-norm KKT check.

    Attributes:
        passed: True when qdot is feasible and some multipliers satisfy the KKT conditions.
        feasible: ``J qdot = b`` and the box hold (within tolerance).
        stationarity: smallest achievable max-violation of the KKT stationarity/sign
            conditions [rad/s]; 0 at the exact minimum-norm point.
        reason: ``""`` when passed, else a short explanation.
    """

    passed: bool
    feasible: bool
    stationarity: float
    reason: str = ""


def min_norm_certificate(J: np.ndarray, b: np.ndarray, box: Box, qdot: np.ndarray, *,
                         tol: float = 1e-6) -> Certificate:
    """Check that ``qdot`` solves ``min ||qdot||^2 / 2 s.t. J qdot = b, lower <= qdot <= upper``.

    KKT (the problem is strictly convex, so they are sufficient and the point is unique):
    ``qdot = J^T lam + mu`` with ``mu_i >= 0`` at a lower bound, ``mu_i <= 0`` at an upper
    bound, ``mu_i = 0`` for a free joint. The best multipliers ``lam`` are found by an LP that
    minimises the largest violation ``t`` of these conditions; the check passes when
    ``t <= tol * max(1, max_i |qdot_i|)``; activity uses the same tolerance.
    """
    opt = _optimize()
    J = np.asarray(J, float)
    b = np.asarray(b, float).reshape(-1)
    x = np.asarray(qdot, float).reshape(-1)
    m, n = J.shape
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        return Certificate(False, False, float("inf"), "qdot is not a finite (n,) vector")
    ref = max(1.0, float(np.max(np.abs(x))))
    eq_err = float(np.linalg.norm(J @ x - b))
    if eq_err > tol * max(1.0, float(np.linalg.norm(b))) or box.violation(x) > tol * ref:
        return Certificate(False, False, float("inf"),
                           f"infeasible: |J qdot - b| = {eq_err:.3g}, box {box.violation(x):.3g}")
    at_lo = x <= box.lower + tol * ref
    at_hi = x >= box.upper - tol * ref
    rows: list[np.ndarray] = []
    rhs: list[float] = []
    for i in range(n):
        if at_lo[i] and at_hi[i]:
            continue  # fixed joint: mu free
        col = J[:, i]
        if not at_hi[i]:  # free or at lower: mu_i = x_i - col.lam >= -t
            rows.append(np.append(col, -1.0))
            rhs.append(x[i])
        if not at_lo[i]:  # free or at upper: mu_i <= t
            rows.append(np.append(-col, -1.0))
            rhs.append(-x[i])
    if not rows:
        return Certificate(True, True, 0.0)
    c = np.zeros(m + 1)
    c[-1] = 1.0
    res = opt.linprog(c, A_ub=np.array(rows), b_ub=np.array(rhs),
                      bounds=[(None, None)] * m + [(0.0, None)], method="highs")
    if res.status != 0:
        return Certificate(False, True, float("inf"), f"KKT LP failed: {res.message}")
    t = float(res.x[-1])
    passed = t <= tol * ref
    return Certificate(passed, True, t, "" if passed else f"KKT stationarity violated by {t:.3g} rad/s")
