"""The compiled unsaturated SNS path (controller.methods.sns._kernel) against the reference.

Whenever it answers, sns must give what the reference path (the plain per-level loop) gives
(same scales, statuses, records, to round-off); it must answer every generic stack whose
points stay inside the box, and decline what it leaves to Python (saturation, rank
deficiency, unusual arrays).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_sns_fast_path import _assert_same, stacks

from controller import Box, Level
from controller.methods.sns import method as sns_module
from controller.methods.sns import sns

try:
    from controller.methods.sns._kernel import sns_unsaturated as compiled_unsaturated
except ImportError:  # not built (no C compiler at install): tests/test_packaging.py says so
    compiled_unsaturated = None

pytestmark = pytest.mark.skipif(compiled_unsaturated is None, reason="the kernel is not compiled")

SETTINGS = {"derandomize": True, "deadline": None, "max_examples": 300}


def _with_and_without(levels, box, **kw):
    """(compiled kernel on, off) solutions of the same problem."""
    with_c = sns(levels, box, **kw)
    saved = sns_module._compiled_unsaturated
    sns_module._compiled_unsaturated = None
    try:
        without = sns(levels, box, **kw)
    finally:
        sns_module._compiled_unsaturated = saved
    return with_c, without


@settings(**SETTINGS)
@given(stacks(), st.booleans())
def test_sns_is_the_same_with_and_without_the_compiled_path(stack, optimal):
    levels, box, gradient = stack
    _assert_same(*_with_and_without(levels, box, gradient=gradient, optimal=optimal))


@settings(**SETTINGS)
@given(st.integers(0, 2**32 - 1))
def test_compiled_answers_every_generic_stack_inside_the_box(seed):
    """Generic levels (the first of at most n rows; below, at most as many rows as freedom
    left, or any number on a one-dimensional freedom), an unbounded box: never declined."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 10))
    free = n
    levels = []
    for k in range(int(rng.integers(1, 5))):
        if k == 0:
            m = int(rng.integers(1, n + 1))
        elif free > 1:
            m = int(rng.integers(1, free + 1))
        else:
            m = int(rng.integers(1, 4))
        levels.append(Level(rng.standard_normal((m, n)), rng.standard_normal(m), name=f"l{k}"))
        free = max(free - m, 0) if free > 1 or k == 0 else 0
    box = Box(np.full(n, -np.inf), np.full(n, np.inf))
    grad = rng.standard_normal(n) if rng.random() < 0.5 else None
    out = compiled_unsaturated(levels, box.lower, box.upper, grad, 1e-9, 1e-12)
    assert out is not None
    qd, margin, ranks, residuals, b_norms, iterations, gradient_step = out
    without = _with_and_without(levels, box, gradient=grad)[1]
    scale = max(1.0, float(np.abs(without.qdot).max()))
    np.testing.assert_allclose(qd, without.qdot, rtol=0.0, atol=1e-9 * scale)
    assert ranks == [lev["rank"] if lev["iterations"] else -1 for lev in without.info["levels"]]
    assert iterations == without.info["iterations"]
    assert gradient_step == (without.info["gradient_scale"] == 1.0)
    np.testing.assert_allclose(residuals, without.residuals, rtol=0.0, atol=1e-9 * scale)
    np.testing.assert_allclose(b_norms, [np.linalg.norm(lev.lower) for lev in levels], rtol=1e-12)
    np.testing.assert_array_equal(margin, np.minimum(qd - box.lower, box.upper - qd))


def test_saturation_rank_deficiency_and_unusual_arrays_are_declined():
    rng = np.random.default_rng(2)
    n = 5
    wide = Box.symmetric(np.full(n, 10.0))
    J = rng.standard_normal((2, n))
    fits = [Level(J, [0.1, 0.2], name="a")]
    assert compiled_unsaturated(fits, wide.lower, wide.upper, None, 1e-9, 1e-12) is not None
    tight = Box.symmetric(np.full(n, 1e-4))  # the increment leaves it: the plain path pins
    assert compiled_unsaturated(fits, tight.lower, tight.upper, None, 1e-9, 1e-12) is None
    twice = [Level(np.vstack([J[0], 2.0 * J[0]]), [0.1, 0.2], name="twice")]
    assert compiled_unsaturated(twice, wide.lower, wide.upper, None, 1e-9, 1e-12) is None
    fortran = [Level(np.asfortranarray(J), [0.1, 0.2], name="F")]
    assert compiled_unsaturated(fortran, wide.lower, wide.upper, None, 1e-9, 1e-12) is None
    assert compiled_unsaturated([], wide.lower, wide.upper, None, 1e-9, 1e-12) is None
    for levels, box in ((fits, tight), (twice, wide), (fortran, wide)):  # sns still answers
        with_c, without = _with_and_without(levels, box)
        _assert_same(with_c, without)
        assert box.violation(with_c.qdot) == 0.0
