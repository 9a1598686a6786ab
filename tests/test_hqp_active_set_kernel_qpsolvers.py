"""hqp's compiled active-set cascade against the reference cascade on the qpsolvers backends.

The same 2000 random stacks as tests/test_hqp_active_set_kernel.py (rank-deficient equality
stacks with tight boxes, mixed equality / inequality stacks): every qpsolvers backend the
reference runs on (clarabel's interior point, piqp's proximal interior point, HiGHS, and the
solvers the native backends wrap, through qpsolvers) gives the kernel's point to its accuracy.
"""

from __future__ import annotations

import pytest
from test_hqp_active_set_kernel import KERNEL, STACKS, _reference, assert_reference_point, compiled

from controller.qp import backend_class, installed_backends

pytestmark = pytest.mark.skipif(compiled is None, reason="the kernel is not compiled")

#: agreement relative to max(1, |qdot|), 10x the worst measured over the 2000 stacks
#: (clarabel 2.9e-6, piqp 7.2e-7, highs 1.1e-5, daqp 2.2e-7, osqp 1.1e-7, proxqp, quadprog)
TOLERANCE = {"qpsolvers:clarabel": 3e-5, "qpsolvers:piqp": 1e-5, "qpsolvers:highs": 1e-4,
             "qpsolvers:daqp": 1e-5, "qpsolvers:osqp": 1e-5, "qpsolvers:proxqp": 1e-5,
             "qpsolvers:quadprog": 1e-6}
#: every how many stacks: all 2000 for the solvers only qpsolvers reaches; 500 for those the
#: native backends run on all 2000 in tests/test_hqp_active_set_kernel.py (test budget)
STRIDE = {"qpsolvers:clarabel": 1, "qpsolvers:piqp": 1, "qpsolvers:highs": 1}
#: the share of stacks on which a backend may fail (hqp then reports solver_failed): highs
#: failed 40 of the 2000, osqp through qpsolvers 35
MAX_FAILED = 0.03
BACKENDS = [b for b in TOLERANCE if b in installed_backends()]


@pytest.mark.filterwarnings("ignore")  # qpsolvers warns on each infeasible or unbounded QP
@pytest.mark.parametrize("name", BACKENDS)
def test_the_kernel_gives_the_reference_point_on_the_qpsolvers_backends(name):
    backend = backend_class(name)()
    tol, stride = TOLERANCE[name], STRIDE.get(name, 4)
    compared = failed = box_qps = 0
    for (levels, box, target), out in list(zip(STACKS, KERNEL))[::stride]:
        if isinstance(out, str):  # declined (rare degenerate QPs): the reference runs alone
            continue
        ref = _reference(levels, box, target, backend)
        if ref is None:  # the backend failed (hqp would report solver_failed)
            failed += 1
            continue
        _x, qp_levels = assert_reference_point(out, ref, levels, tol)
        compared += 1
        box_qps += bool(qp_levels)
    count = len(STACKS) // stride
    assert failed <= MAX_FAILED * count, failed
    assert compared >= (1 - MAX_FAILED) * count - 10 and box_qps >= 0.7 * compared
