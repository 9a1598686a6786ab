"""hqp's compiled active-set cascade against the reference cascade on the qpsolvers backends.

The same random stacks as tests/test_hqp_active_set_kernel.py (rank-deficient equality
stacks with tight boxes, mixed equality / inequality stacks), every ``STRIDE``-th of the 2000:
the qpsolvers backends the reference runs on (clarabel's interior point, piqp's proximal
interior point, HiGHS) give the kernel's point to their accuracy.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_hqp_active_set_kernel import KERNEL, STACKS, _reference, _slacks, compiled

from controller.qp import backend_class, installed_backends

pytestmark = pytest.mark.skipif(compiled is None, reason="the kernel is not compiled")

#: agreement relative to max(1, |qdot|): measured worst 1.0e-8 (clarabel), 1.3e-8 (piqp),
#: 3.8e-10 (highs) over these stacks
TOLERANCE = {"qpsolvers:clarabel": 1e-6, "qpsolvers:piqp": 1e-6, "qpsolvers:highs": 1e-6}
#: every how many stacks (the test budget: ~1.3 / 0.3 / 1.4 s per 100 stacks)
STRIDE = {"qpsolvers:clarabel": 10, "qpsolvers:piqp": 5, "qpsolvers:highs": 10}
BACKENDS = [b for b in TOLERANCE if b in installed_backends()]


@pytest.mark.filterwarnings("ignore")  # qpsolvers warns on each infeasible or unbounded QP
@pytest.mark.parametrize("name", BACKENDS)
def test_the_kernel_gives_the_reference_point_on_the_qpsolvers_backends(name):
    backend = backend_class(name)()
    tol, stride = TOLERANCE[name], STRIDE[name]
    compared = failed = box_qps = 0
    for (levels, box, target), out in list(zip(STACKS, KERNEL))[::stride]:
        if isinstance(out, str):  # declined (rare degenerate QPs): the reference runs alone
            continue
        ref = _reference(levels, box, target, backend)
        if ref is None:  # the backend failed (hqp would report solver_failed)
            failed += 1
            continue
        x, free_dims, qp_levels, _iterations = out
        scale = max(1.0, float(np.abs(ref.x).max()))
        np.testing.assert_allclose(x, ref.x, rtol=0.0, atol=tol * scale)
        np.testing.assert_allclose(_slacks(levels, x), _slacks(levels, ref.x), rtol=0.0,
                                   atol=tol * scale)
        assert free_dims == ref.dim
        compared += 1
        box_qps += bool(qp_levels)
    count = len(STACKS) // stride
    assert failed <= 0.03 * count, failed  # highs: 4 of 200 here
    assert compared >= count - 0.05 * count and box_qps >= 0.7 * compared
