"""hqp properties on random stacks: lexicographic optimality against an independent cascade,
LP-optimal scaling, fast path == plain path, every backend agrees."""

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, minimize

from controller import Box, Level
from controller.methods.hqp import hqp
from controller.qp import backend_class, reset_backends, verified_backends

SETTINGS = {"derandomize": True, "deadline": None}


def random_stack(seed: int, n: int, n_levels: int, *, equality_only: bool = False,
                 small: bool = False):
    """Random levels (mixed equality/inequality, some rank deficient) and a box around 0."""
    rng = np.random.default_rng(seed)
    levels = []
    for k in range(n_levels):
        m = int(rng.integers(1, n + 1))
        if rng.random() < 0.3 and m > 1:  # rank deficient: a product of thin factors
            rank = int(rng.integers(1, m))
            A = rng.standard_normal((m, rank)) @ rng.standard_normal((rank, n))
        else:
            A = rng.standard_normal((m, n))
        scale = 0.2 if small else float(rng.uniform(0.3, 3.0))
        if equality_only or rng.random() < 0.6:
            levels.append(Level(A, scale * rng.standard_normal(m), name=f"eq{k}"))
        else:
            centre = scale * rng.standard_normal(m)
            width = rng.uniform(0.0, 0.5, m)
            width[rng.random(m) < 0.2] = 0.0  # some rows with lower == upper
            lo, hi = centre - width, centre + width
            lo[rng.random(m) < 0.3] = -np.inf
            levels.append(Level(A, lower=lo, upper=hi, name=f"in{k}"))
    box = Box(-rng.uniform(0.2, 1.5, n), rng.uniform(0.2, 1.5, n))
    return levels, box


# --- the independent cascade: SLSQP on the literal fixed-slack formulation ----------------
def _independent_rows(E, e, tol=1e-9):
    """Rows of ``E x = e`` made independent (SVD), so SLSQP gets a regular system."""
    if E.shape[0] == 0:
        return E, e
    U, S, Vt = np.linalg.svd(E, full_matrices=False)
    keep = S > tol * max(1.0, S[0])
    return Vt[keep], (U[:, keep].T @ e) / S[keep]


def oracle_cascade(levels, box, x_hints):
    """Optimal slack norm of every level, each level solved with the higher slacks fixed.

    Each level minimises the squared distance of ``A_j x`` to ``[l_j, u_j]`` (the optimal
    slack for that x) over x with SLSQP. Equality level j is then fixed as
    ``A_j x = A_j x_j*``; inequality level j as ``l_j + w_j* <= A_j x <= u_j + w_j*`` (Kanoun
    et al.), relaxed by 1e-8.
    """
    n = box.n
    E, e = np.zeros((0, n)), np.zeros(0)
    ineqs = []  # (A, lo, hi)
    bounds = list(zip(box.lower, box.upper))
    norms = []
    x_start = np.clip(np.zeros(n), box.lower, box.upper)
    for k, lev in enumerate(levels):
        Ei, ei = _independent_rows(E, e)
        eq_level = lev.is_equality
        cons = []
        if Ei.shape[0]:
            cons.append({"type": "eq", "fun": lambda x, Ei=Ei, ei=ei: Ei @ x - ei,
                         "jac": lambda x, Ei=Ei: Ei})
        for A, lo, hi in ineqs:
            for side, sign in ((lo, 1.0), (hi, -1.0)):
                fin = np.isfinite(side)
                if fin.any():
                    Af, sf = A[fin], side[fin]
                    cons.append({"type": "ineq",
                                 "fun": lambda x, Af=Af, sf=sf, sg=sign: sg * (Af @ x - sf) + 1e-8,
                                 "jac": lambda x, Af=Af, sg=sign: sg * Af})
        A, lo, hi = lev.A, lev.lower, lev.upper

        def fun(x, A=A, lo=lo, hi=hi):
            # squared distance of A x to [lo, hi]: the optimal slack for this x (C1, convex)
            y = A @ x
            w = y - np.clip(y, lo, hi)
            return w @ w, 2.0 * A.T @ w
        best = None
        for x0 in [x_start] + list(x_hints[k:k + 1]):
            res = minimize(fun, x0, jac=True, method="SLSQP", bounds=bounds, constraints=cons,
                           options={"ftol": 1e-15, "maxiter": 500})
            viol = max([0.0] + [float(-np.min(c["fun"](res.x))) if c["type"] == "ineq"
                                else float(np.max(np.abs(c["fun"](res.x)))) for c in cons])
            if viol < 1e-6 and (best is None or res.fun < best.fun):
                best = res
        assert best is not None, f"oracle found no feasible point at level {k}"
        x = np.clip(best.x[:n], box.lower, box.upper)
        norms.append(float(np.sqrt(max(best.fun, 0.0))))
        y = lev.A @ x
        if eq_level:
            E = np.vstack((E, lev.A))
            e = np.concatenate((e, y))
        else:
            w = y - np.clip(y, lev.lower, lev.upper)
            ineqs.append((lev.A, lev.lower + w, lev.upper + w))
        x_start = x
    return norms


#: box violation of the cascade's point before the final clip: ~0 for the active-set
#: backends; osqp stops at eps 1e-7 (max 8.6e-8 over 1500 random stacks); proxqp's solves
#: are accepted at a primal residual of 1e-9 each and the cascade widens the box to contain
#: the current point, so a few QPs in a row can add up (max 1.6e-9 over 1000 random stacks);
#: the qpsolvers backends are accepted by the same KKT check (primal 1e-9 per QP)
RAW_BOX = {"daqp": 1e-9, "quadprog": 1e-9, "osqp": 1e-6, "proxqp": 5e-9,
           "qpsolvers:clarabel": 5e-9, "qpsolvers:piqp": 5e-9}


def check_lexicographic(backend: str, seed: int, n: int, n_levels: int, *,
                        kernel: bool = False) -> Any:
    """hqp on ``random_stack(seed, n, n_levels)`` meets the oracle's slacks level by level.

    ``kernel``: hqp's compiled kernel may answer (else the reference cascade and ``backend``
    solve every QP). Returns the Solution.
    """
    levels, box = random_stack(seed, n, n_levels)
    # a fresh instance: no warm start carried over from other tests (deterministic)
    sol = hqp(levels, box, backend=backend_class(backend)(), kernel=kernel)
    assert sol.status in ("ok", "partial", "infeasible"), sol.info
    assert sol.info["box_violation_raw"] <= RAW_BOX[backend] and box.contains(sol.qdot, tol=0.0)
    ref = oracle_cascade(levels, box, [sol.qdot] * n_levels)
    for k, (mine, theirs) in enumerate(zip(sol.info["slacks"], ref)):
        # the oracle starts from hqp's point too, so it can only be better if hqp is not optimal
        assert mine <= theirs + 1e-5 * (1.0 + theirs), (k, mine, theirs)
        assert mine >= theirs - 1e-5 * (1.0 + theirs), (k, mine, theirs)
        if abs(mine - theirs) > 1e-7 * (1.0 + theirs):
            break  # a tiny difference up the hierarchy changes what the next levels can do
    return sol


@pytest.mark.parametrize("backend", verified_backends())
@settings(max_examples=30, **SETTINGS)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 6), n_levels=st.integers(2, 3))
def test_lexicographic_optimality_against_an_independent_cascade(backend, seed, n, n_levels):
    check_lexicographic(backend, seed, n, n_levels)


#: stacks proxqp once failed (before its KKT check, cold solves and retries): solver_failed
#: on a spurious PROXQP_PRIMAL_INFEASIBLE (21, 2299185480), a phase-1 QP of an infeasible
#: level run to max_iter for 48 s and 3.8 s (3965899313, 4015631560), a "solved" level slack
#: above the optimum (2030948842: 0.490274 vs 0.490253, 632334446: 2.251393 vs 2.251269 at
#: level 0, 2936075117: 1.421524 vs 1.421481)
PROXQP_ONCE_FAILED = [(21, 5, 3), (2299185480, 6, 2), (3965899313, 5, 3), (4015631560, 4, 2),
                      (2030948842, 5, 3), (632334446, 4, 2), (2936075117, 4, 3)]


@pytest.mark.skipif("proxqp" not in verified_backends(), reason="proxsuite not installed")
@pytest.mark.parametrize(("seed", "n", "n_levels"), PROXQP_ONCE_FAILED)
def test_stacks_proxqp_once_failed_are_lexicographically_optimal(seed, n, n_levels):
    check_lexicographic("proxqp", seed, n, n_levels)


# --- scaling reaches the LP-optimal scale ---------------------------------------------------
def lp_scale(J, v, box):
    """max s s.t. J qdot = s v, box, 0 <= s <= 1 (HiGHS)."""
    m, n = J.shape
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_eq=np.hstack((J, -v[:, None])), b_eq=np.zeros(m),
                  bounds=list(zip(box.lower, box.upper)) + [(0.0, 1.0)], method="highs")
    assert res.status == 0
    return float(res.x[-1])


@settings(max_examples=60, **SETTINGS)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 7), m=st.integers(1, 6),
       rank_deficient=st.booleans(), in_range=st.booleans(), gain=st.floats(0.1, 20.0))
def test_scaling_reaches_the_lp_optimal_scale(seed, n, m, rank_deficient, in_range, gain):
    rng = np.random.default_rng(seed)
    m = min(m, n)
    if rank_deficient and m > 1:
        J = rng.standard_normal((m, m - 1)) @ rng.standard_normal((m - 1, n))
    else:
        J = rng.standard_normal((m, n))
    v = J @ rng.standard_normal(n) if in_range else rng.standard_normal(m)
    v *= gain
    box = Box(-rng.uniform(0.1, 1.5, n), rng.uniform(0.1, 1.5, n))
    posture = Level(np.eye(n), rng.standard_normal(n))
    sol = hqp([Level(J, v), posture], box, scaling=[True, False])
    s_lp = lp_scale(J, v, box)
    assert sol.scales[0] == pytest.approx(s_lp, abs=1e-6)
    assert np.linalg.norm(J @ sol.qdot - sol.scales[0] * v) <= 1e-6 * (1.0 + np.linalg.norm(v))
    assert box.contains(sol.qdot, tol=0.0) and sol.info["box_violation_raw"] <= 1e-9
    assert sol.status in ("ok", "scaled", "partial", "infeasible")
    if s_lp > 1.0 - 1e-9:
        assert sol.scales[0] == 1.0


# --- the fast path is exact -------------------------------------------------------------------
@settings(max_examples=60, **SETTINGS)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 7), n_levels=st.integers(1, 3),
       small=st.booleans(), use_gradient=st.booleans())
def test_fast_path_equals_plain_path(seed, n, n_levels, small, use_gradient):
    reset_backends()  # cold solvers: warm starts move the QP answers within ~1e-6
    levels, box = random_stack(seed, n, n_levels, small=small)
    g = np.random.default_rng(seed + 1).standard_normal(n) if use_gradient else None
    fast = hqp(levels, box, gradient=g, fast=True)
    plain = hqp(levels, box, gradient=g, fast=False)
    assert plain.info["qp_levels"] or not levels  # fast=False always goes through the QP
    np.testing.assert_allclose(fast.info["slacks"], plain.info["slacks"], atol=1e-6, rtol=1e-6)
    np.testing.assert_allclose(fast.qdot, plain.qdot, atol=1e-5)


# --- every backend gives the same solution ------------------------------------------------
#: agreement with daqp (proxqp, cold and KKT-checked: worst over 997 random stacks 6.9e-7 on
#: the slacks, 2.7e-6 on qdot)
TOLERANCE = {"daqp": 1e-9, "quadprog": 1e-5, "osqp": 1e-5, "proxqp": 1e-5,
             "qpsolvers:clarabel": 1e-5, "qpsolvers:piqp": 1e-5}


@settings(max_examples=30, **SETTINGS)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 7), n_levels=st.integers(1, 3))
def test_every_backend_gives_the_same_solution(seed, n, n_levels):
    levels, box = random_stack(seed, n, n_levels)
    # fresh instances: no warm start carried over from other examples (deterministic)
    sols = {b: hqp(levels, box, backend=backend_class(b)(), kernel=False)
            for b in verified_backends()}
    ref = sols["daqp"]
    for name, sol in sols.items():
        tol = TOLERANCE[name]
        assert sol.status == ref.status, (name, sol.status, ref.status, sol.info)
        np.testing.assert_allclose(sol.info["slacks"], ref.info["slacks"], atol=tol, rtol=tol,
                                   err_msg=name)
        np.testing.assert_allclose(sol.qdot, ref.qdot, atol=10 * tol, err_msg=name)
        assert sol.info["box_violation_raw"] <= 1e-9, (name, sol.info["box_violation_raw"])


#: scale agreement with the LP per backend (worst over 2000 random problems of this kind:
#: 3e-10 for daqp, quadprog and osqp; 2.8e-9 for proxqp over 1000, whose KKT check turns
#: its inaccurate scale QPs into retries); osqp's scale QP is an LP in disguise that ADMM
#: sometimes does not finish: it is retried with other settings and, if it still fails,
#: solved by HiGHS (docs/methods_hqp.md)
SCALE_TOL = {"daqp": 1e-6, "quadprog": 1e-6, "osqp": 1e-6, "proxqp": 1e-6,
             "qpsolvers:clarabel": 1e-6, "qpsolvers:piqp": 1e-6}


@pytest.mark.parametrize("backend", verified_backends())
@settings(max_examples=60, **SETTINGS)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 7), m=st.integers(1, 6),
       in_range=st.booleans(), gain=st.floats(0.1, 20.0))
def test_scaling_reaches_the_lp_optimal_scale_on_every_backend(backend, seed, n, m, in_range,
                                                               gain):
    rng = np.random.default_rng(seed)
    m = min(m, n)
    J = rng.standard_normal((m, n))
    v = (J @ rng.standard_normal(n) if in_range else rng.standard_normal(m)) * gain
    box = Box(-rng.uniform(0.1, 1.5, n), rng.uniform(0.1, 1.5, n))
    sol = hqp([Level(J, v), Level(np.eye(n), rng.standard_normal(n))], box,
              scaling=[True, False], backend=backend_class(backend)())  # fresh: deterministic
    assert sol.status in ("ok", "scaled", "partial"), (sol.status, sol.info)
    assert "scale_fallback" not in sol.info  # s = 0 is always feasible here (0 in the box)
    assert sol.scales[0] == pytest.approx(lp_scale(J, v, box), abs=SCALE_TOL[backend])
    tol = SCALE_TOL[backend]
    assert np.linalg.norm(J @ sol.qdot - sol.scales[0] * v) <= 10 * tol * (1.0 + np.linalg.norm(v))
    assert box.contains(sol.qdot, tol=0.0)
