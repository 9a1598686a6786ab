"""hqp's compiled active-set cascade (``active_cascade`` of controller.methods.hqp._kernel).

It must give the point of the reference cascade (controller.methods.hqp.cascade, fast=True)
with the box active and inequality levels, whatever backend the reference uses (within that
backend's accuracy), decline only rare degenerate QPs (then hqp runs the reference and says
so), be lexicographically optimal against the independent SLSQP cascade of
test_hqp_properties, solve the recorded demo QPs of tests/data as quadprog does, and leave the
box-active Panda closed loop (the bench case) as it was: the same statuses and tracking error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_hqp_fast_kernel import _random_stack  # equality stacks: rank deficient, tight boxes
from test_hqp_properties import check_lexicographic, random_stack  # mixed eq / inequality

from controller import Box, Level, hqp
from controller.errors import SolverError
from controller.methods.hqp import Hqp
from controller.methods.hqp.cascade import Cascade, run
from controller.qp import backend_class, installed_backends

try:
    from controller.methods.hqp import _kernel as compiled
except ImportError:  # not built (no C compiler at install): tests/test_packaging.py says so
    compiled = None

pytestmark = pytest.mark.skipif(compiled is None, reason="the kernel is not compiled")

DATA = Path(__file__).parent / "data"
#: agreement of the kernel's point with the reference's, relative to max(1, |qdot|): the
#: reference's QPs are solved to each backend's accuracy (the kernel's to rounding: it agrees
#: with quadprog, Goldfarb-Idnani to rounding, within 4e-7 over these stacks; daqp's
#: proximal iterations stop up to 4e-5 short on ill-conditioned levels, osqp's ADMM 2.4e-3)
TOLERANCE = {"daqp": 1e-4, "quadprog": 1e-6, "proxqp": 1e-4, "osqp": 5e-3}
BACKENDS = [b for b in TOLERANCE if b in installed_backends()]
#: stacks of each generator (2000 in all)
COUNT = 1000
#: every how many stacks each reference backend is compared on: all (proxqp's and osqp's
#: 2000 take ~3 s each)
STRIDE = {"daqp": 1, "quadprog": 1, "proxqp": 1, "osqp": 1}


def _mixed_stack(seed: int) -> tuple[list[Level], Box, np.ndarray | None]:
    """test_hqp_properties' mixed stack (inequality rows, lower == upper rows, infinite
    sides, rank-deficient levels), its box shrunk 10x in a third of the cases."""
    rng = np.random.default_rng(seed)
    levels, box = random_stack(seed, int(rng.integers(2, 8)), int(rng.integers(1, 4)))
    if rng.random() < 0.33:
        box = Box(0.1 * box.lower, 0.1 * box.upper)
    return levels, box, (rng.normal(size=box.n) if rng.random() < 0.3 else None)


def _stacks():
    return ([_random_stack(seed) for seed in range(COUNT)]
            + [_mixed_stack(seed) for seed in range(COUNT)])


STACKS = _stacks()


def _kernel(levels, box, target, warm=None):
    return compiled.active_cascade(levels, box.lower, box.upper, target, 1e-10, 1e-10, 1e-10,
                                   1e-9, warm)


KERNEL = [_kernel(*stack) for stack in STACKS]


def _reference(levels, box, target, backend):
    """The reference cascade's point and freedom left (None: the backend failed)."""
    x0 = np.minimum(np.maximum(box.lower, 0.0), box.upper)
    cas = Cascade(box.lower, box.upper, x0, backend, fast=True, reg=1e-10, rank_tol=1e-10,
                  box_tol=1e-10, ineq_tol=1e-9)
    try:
        run(cas, levels, [False] * len(levels), target, 1e-6)
    except SolverError:
        return None
    return cas


def _slacks(levels, x):
    return np.array([lev.violation(x) for lev in levels])


def assert_reference_point(out, ref, levels, tol):
    """The kernel's answer ``out`` is the reference cascade's point ``ref.x`` (and each level's
    slack) within ``tol * max(1, |qdot|)``, with its freedom left; returns (x, QP levels)."""
    x, free_dims, qp_levels, iterations = out
    scale = max(1.0, float(np.abs(ref.x).max()))
    np.testing.assert_allclose(x, ref.x, rtol=0.0, atol=tol * scale)
    np.testing.assert_allclose(_slacks(levels, x), _slacks(levels, ref.x), rtol=0.0,
                               atol=tol * scale)
    assert free_dims == ref.dim and len(qp_levels) == len(iterations)
    return x, qp_levels


@pytest.mark.parametrize("name", BACKENDS)
def test_the_kernel_gives_the_reference_point_on_random_stacks(name):
    """All 2000 stacks against each native backend (the qpsolvers ones:
    tests/test_hqp_active_set_kernel_qpsolvers.py)."""
    backend = backend_class(name)()
    tol = TOLERANCE[name]
    declined = compared = box_qps = inequality_qps = loose = 0
    stride = STRIDE[name]
    for (levels, box, target), out in list(zip(STACKS, KERNEL))[::stride]:
        if isinstance(out, str):
            declined += 1
            continue
        ref = _reference(levels, box, target, backend)
        if ref is None:  # (the backend failed: hqp would report solver_failed)
            continue
        x, qp_levels = assert_reference_point(out, ref, levels, tol)
        # each QP at the current point may end box_tol (1e-10) outside, as the reference's;
        # a QP answer is accepted within 1e-9 (relative) of its rows (polished: ~1e-12)
        raw = box.violation(x)
        assert raw <= 2e-9
        loose += raw > 1e-10 * (len(qp_levels) + 1) + 1e-11
        compared += 1
        if qp_levels:
            box_qps += 1
            inequality_qps += any(not levels[lab].is_equality for lab in qp_levels
                                  if isinstance(lab, int))
    count = len(STACKS) // stride
    assert declined <= 10  # rare degenerate level QPs (4 of these 2000)
    assert compared >= count - 20 and loose <= 5
    # the stacks do exercise the active box (QPs) and the inequality levels
    assert box_qps >= 0.7 * count and inequality_qps >= 0.05 * count, (box_qps, inequality_qps)


def test_a_declined_stack_is_solved_by_the_reference_and_says_so():
    declined = [stack for stack, out in zip(STACKS, KERNEL) if isinstance(out, str)]
    assert declined
    for levels, box, target in declined:  # (fresh backends: no warm start carried over)
        sol = hqp(levels, box, gradient=target, backend=backend_class("daqp")())
        ref = hqp(levels, box, gradient=target, backend=backend_class("daqp")(), kernel=False)
        assert "a QP the active-set method did not solve" in sol.info["kernel_declined"]
        assert "kernel" not in sol.info and sol.status == ref.status
        np.testing.assert_array_equal(sol.qdot, ref.qdot)
    # a case it declines by design: no regularization and a singular level Hessian
    levels = [Level(np.ones((1, 3)), [5.0])]
    sol = hqp(levels, Box.symmetric(np.ones(3)), regularization=0.0)
    assert "no regularization" in sol.info["kernel_declined"] and sol.status == "infeasible"


def test_hqp_through_the_kernel_is_the_reference_solution():
    """hqp's Solution (status, residuals, saturation) from the kernel's point, on a sample."""
    for (levels, box, target), out in list(zip(STACKS, KERNEL))[::40]:
        sol = hqp(levels, box, gradient=target)
        ref = hqp(levels, box, gradient=target, backend="quadprog", kernel=False)
        if ref.status == "solver_failed":
            continue
        assert sol.status == ref.status, (sol.info, ref.info)
        np.testing.assert_allclose(sol.qdot, ref.qdot, rtol=0.0, atol=1e-6)
        np.testing.assert_allclose(sol.residuals, ref.residuals, rtol=0.0, atol=1e-6)
        assert box.contains(sol.qdot, tol=0.0)
        if isinstance(out, tuple) and out[2]:  # the kernel's QPs (else the closed form)
            assert sol.info["kernel"] == "active_set" and sol.info["qp_levels"] == out[2]


def test_lexicographic_optimality_against_the_independent_cascade():
    answered = 0
    for seed in range(16):
        rng = np.random.default_rng(seed + 10_000)
        sol = check_lexicographic("daqp", seed + 10_000, int(rng.integers(2, 7)),
                                  int(rng.integers(2, 4)), kernel=True)
        answered += sol.info.get("kernel") == "active_set"
    assert answered >= 12  # (the others: the closed form, box free, or a decline)


def test_the_recorded_demo_level_qp_is_solved_as_quadprog_solves_it():
    d = np.load(DATA / "demo_daqp_level_qp.npz")
    H, f, C, lo, hi = d["H"], d["f"], d["C"], d["lo"], d["hi"]
    R = np.linalg.cholesky(H).T  # H = R'R: 1/2 v'Hv + f'v = 1/2 |R v + R^-T f|^2 + const
    v, status, _ = compiled.least_squares_qp(R, -np.linalg.solve(R.T, f), C, lo, hi)
    ref = backend_class("quadprog")().solve(H, f, C, lo, hi, None, None, level=0)
    assert status == 0
    np.testing.assert_allclose(v, ref.x, rtol=0.0, atol=1e-7)
    assert np.all(C @ v >= lo - 1e-9) and np.all(C @ v <= hi + 1e-9)


def test_the_recorded_demo_cycle_gives_quadprogs_solution():
    d = np.load(DATA / "demo_daqp_spurious_infeasible.npz")
    levels = [Level(d["A0"], d["b0"], name="position"),
              Level(d["A1"], d["b1"], name="orientation")]
    box, g = Box(d["lower"], d["upper"]), d["gradient"]
    sol = hqp(levels, box, gradient=g)
    ref = hqp(levels, box, gradient=g, backend="quadprog", kernel=False)
    assert sol.info["kernel"] == "active_set" and sol.status == ref.status == "infeasible"
    np.testing.assert_allclose(sol.qdot, ref.qdot, rtol=0.0, atol=1e-6)
    np.testing.assert_allclose(sol.residuals, ref.residuals, rtol=0.0, atol=1e-7)


def test_warm_starts_change_iterations_not_the_solution_and_reset_forgets_them():
    method = Hqp()
    total_warm = total_cold = 0
    for (levels, box, target), out in list(zip(STACKS, KERNEL))[:100]:
        if isinstance(out, str) or not out[2]:
            continue
        # the same stack twice: the second run starts from the first one's active sets
        method.solve(levels, box, target)
        warm = method.solve(levels, box, target)
        cold = hqp(levels, box, gradient=target)
        np.testing.assert_allclose(warm.qdot, cold.qdot, rtol=0.0, atol=1e-9)
        total_warm += sum(warm.info["iterations"])
        total_cold += sum(cold.info["iterations"])
        method.reset()
        assert not method.warm
    assert total_warm < total_cold


def test_scaling_fast_false_and_kernel_false_run_the_reference():
    levels, box, _ = _random_stack(3)
    for options in ({"scaling": True}, {"fast": False}, {"kernel": False}):
        sol = hqp(levels, box, **options)
        assert "kernel" not in sol.info and "kernel_declined" not in sol.info


def test_the_box_active_panda_loop_keeps_its_statuses_and_tracking_error():
    """The bench case panda_3level_box, 300 cycles (the box active from cycle ~190 on), with and
    without the kernel."""
    from controller.bench.cases import TIGHT_VELOCITY, panda_problem

    runs = {}
    for kernel in (True, False):
        loop = panda_problem(3, velocity_limit=TIGHT_VELOCITY).loop(
            "hqp", {"backend": "daqp", "kernel": kernel})
        statuses, qdots, answered = [], [], 0
        for _ in range(300):
            sol = loop.cycle()
            loop.observe(sol)
            statuses.append(sol.status)
            qdots.append(sol.qdot.copy())
            answered += sol.info.get("kernel") == "active_set"
        runs[kernel] = statuses, np.array(qdots), loop.max_error, answered, loop.fallbacks
    (s1, q1, e1, a1, f1), (s0, q0, e0, a0, f0) = runs[True], runs[False]
    assert s1 == s0 and f1 == f0 == 0
    assert a1 >= 100 and a0 == 0  # the box is active (QPs) in most cycles
    np.testing.assert_allclose(q1, q0, rtol=0.0, atol=1e-6)
    assert e1 == pytest.approx(e0, rel=1e-6)


#: the share of the large stacks' levels of few rows (1-8, as robot tasks); the others have
#: n/4 to n/2 rows
MANY_ROWS = 0.6


def _large_stack(seed: int) -> tuple[list[Level], Box, np.ndarray | None]:
    """A stack of 70-120 variables (above the old MAX_QP_VARS = 64) with the box active.

    Levels of few rows (the Givens QR and polish of E = [M; sqrt(rho) I]), of many rows,
    rank deficient (thin products, a repeated row), a posture of every joint (A = I), an
    inequality level now and then; tight boxes, sometimes excluding 0; a target sometimes.
    """
    rng = np.random.default_rng(seed + 50_000)
    n = int(rng.integers(70, 121))
    levels: list[Level] = []
    for k in range(int(rng.integers(2, 5))):
        few = rng.random() < MANY_ROWS
        m = int(rng.integers(1, 9)) if few else int(rng.integers(n // 4, n // 2))
        if rng.random() < 0.3 and m > 1:  # rank deficient: a product of thin factors
            rank = int(rng.integers(1, m))
            A = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        else:
            A = rng.normal(size=(m, n))
        if m > 1 and rng.random() < 0.2:  # an exactly repeated row
            A[-1] = A[0]
        if rng.random() < 0.15:
            lo = rng.normal(size=m) - rng.uniform(0.0, 0.3, m)
            hi = lo + rng.uniform(0.0, 0.6, m)
            lo[rng.random(m) < 0.3] = -np.inf
            levels.append(Level(A, lower=lo, upper=hi, name=f"in{k}"))
        else:
            levels.append(Level(A, rng.normal(size=m), name=f"eq{k}"))
    if rng.random() < 0.4:
        levels.append(Level(np.eye(n), rng.normal(size=n), name="posture"))
    width = rng.choice([0.02, 0.1, 0.5])
    lower, upper = -rng.uniform(0.2, 1.0, n) * width, rng.uniform(0.2, 1.0, n) * width
    if rng.random() < 0.1:  # a box that excludes 0
        shift = rng.uniform(0.0, 0.05, n)
        lower, upper = lower + width + shift, upper + width + shift
    return levels, Box(lower, upper), (rng.normal(size=n) if rng.random() < 0.3 else None)


LARGE = [_large_stack(seed) for seed in range(40)]
LARGE_KERNEL = [_kernel(*stack, {}) for stack in LARGE]


@pytest.mark.parametrize("name", [b for b in ("daqp", "quadprog") if b in BACKENDS])
def test_the_kernel_gives_the_reference_point_on_stacks_of_70_to_120_variables(name):
    """Level QPs of more than 64 variables (once left to the reference cascade) in the kernel.

    On these random stacks the kernel declines about half (22 of 40: an answer that fails
    its row check by 1e-3 to 1e-2, mostly on QPs of 50-75 variables, as the kernel before the
    QR updates did with the size cap lifted: its dual NNLS on the LDP of a level QP whose
    Hessian is regularised by 1e-10 in the level's null space), and hqp answers those by the
    reference cascade (next test); the planar chains of the bench are all answered.
    """
    backend = backend_class(name)()
    tol = TOLERANCE[name]
    compared = large_qps = 0
    for (levels, box, target), out in zip(LARGE, LARGE_KERNEL):
        if isinstance(out, str):
            continue
        ref = _reference(levels, box, target, backend)
        if ref is None:  # (the backend failed)
            continue
        x, qp_levels = assert_reference_point(out, ref, levels, tol)
        assert box.violation(x) <= 2e-9
        compared += 1
        large_qps += bool(qp_levels)
    assert compared >= 15 and large_qps >= 12, (compared, large_qps)


def test_a_declined_large_stack_is_solved_by_the_reference_and_says_so():
    declined = [stack for stack, out in zip(LARGE, LARGE_KERNEL) if isinstance(out, str)]
    for levels, box, target in declined[:6]:
        sol = hqp(levels, box, gradient=target, backend=backend_class("daqp")())
        ref = hqp(levels, box, gradient=target, backend=backend_class("daqp")(), kernel=False)
        assert "a QP the active-set method did not solve" in sol.info["kernel_declined"]
        assert "kernel" not in sol.info and sol.status == ref.status
        np.testing.assert_array_equal(sol.qdot, ref.qdot)
