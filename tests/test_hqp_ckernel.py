"""The compiled hqp kernels (controller.methods.hqp._kernel) against the Python reference.

The compiled kernel must return the point of the reference, the general cascade's optimistic
run (the same factorizations; only the rounding of the small products differs), whenever it
answers, and its hand-over when the run needs a QP; answer on every full-rank equality stack
whose point is inside the box, decline (None) only the cases it leaves to Python, and give
through ``hqp`` the same Solution as the reference path. The compiled one-dimensional level
QP and point report (of the general cascade) equal their Python references.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_hqp_fast_kernel import _random_stack  # the same random stacks
from test_hqp_fast_kernel import reference as _python  # the reference: the cascade's run

from controller import Box, Level, hqp
from controller.methods.hqp import method as hqp_module
from controller.methods.hqp.state import Resume
from controller.qp.daqp import DaqpBackend

try:
    from controller.methods.hqp import _kernel as compiled
except ImportError:  # not built (no C compiler at install): tests/test_packaging.py says so
    compiled = None
compiled_cascade = None if compiled is None else compiled.equality_cascade

pytestmark = pytest.mark.skipif(compiled_cascade is None, reason="the kernel is not compiled")


def _rounding(x: np.ndarray) -> float:
    """Agreement expected of two roundings of the same factorizations: 1e-10 relative (the
    products are summed in another order; random levels have condition numbers up to ~1e4)."""
    return 1e-10 * max(1.0, float(np.abs(x).max(initial=0.0)))


def _assert_same_point(out, ref, levels, box):
    x, free, margin, closest, raw, slacks = out
    rx = np.minimum(np.maximum(ref[0], box.lower), box.upper)
    np.testing.assert_allclose(x, rx, rtol=0.0, atol=_rounding(rx))
    assert free == ref[1]
    np.testing.assert_array_equal(margin, np.minimum(x - box.lower, box.upper - x))
    assert closest == float(margin.min()) and closest >= 0.0
    assert raw == pytest.approx(max(0.0, -ref[3]), abs=_rounding(rx))
    assert len(slacks) == len(levels)
    for lev, s in zip(levels, slacks):
        assert s == pytest.approx(float(np.linalg.norm(lev.A @ x - lev.lower)), rel=1e-12,
                                  abs=_rounding(x))
    assert box.violation(x) == 0.0


@settings(max_examples=400, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_compiled_equals_python_or_declines_what_python_hands_over(seed):
    levels, box, gradient = _random_stack(seed)
    out = compiled_cascade(levels, box.lower, box.upper, gradient, 1e-10, 1e-10)
    ref = _python(levels, box, gradient)
    if isinstance(ref, Resume):  # the general cascade's QPs are needed: the same hand-over
        if out is not None:  # (None: declined, e.g. a rank-deficient level)
            _assert_same_resume(out, ref)
    elif out is not None:
        assert not isinstance(out, Resume)
        _assert_same_point(out, ref, levels, box)


def _assert_same_resume(out, ref):
    assert isinstance(out, Resume)
    assert out.level == ref.level and out.at_origin == ref.at_origin
    np.testing.assert_allclose(out.x, ref.x, rtol=0.0, atol=_rounding(ref.x))
    if ref.Z is None:
        assert out.Z is None
    else:  # the same basis (the same factorizations), to rounding
        assert out.Z.shape == ref.Z.shape
        np.testing.assert_allclose(out.Z, ref.Z, rtol=0.0, atol=1e-9)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_compiled_answers_every_full_rank_stack_inside_the_box(seed):
    """Generic (full-rank) levels of any shape, a posture level, a wide box: no decline."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 12))
    levels = [Level(rng.normal(size=(m, n)), rng.normal(size=m) * 0.1, name=f"l{k}")
              for k, m in enumerate(rng.integers(0, n + 3, size=int(rng.integers(1, 5))))]
    if rng.random() < 0.5:
        levels.append(Level(np.eye(n), rng.normal(size=n) * 0.1, name="posture"))
    box = Box.symmetric(np.full(n, 1e6))
    target = rng.normal(size=n) if rng.random() < 0.5 else None
    out = compiled_cascade(levels, box.lower, box.upper, target, 1e-10, 1e-10)
    ref = _python(levels, box, target)
    assert not isinstance(ref, Resume) and out is not None
    _assert_same_point(out, ref, levels, box)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_a_point_outside_the_box_hands_over_like_the_python_kernel(seed):
    """Generic levels in a tight box: the compiled kernel's Resume is the Python one."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 10))
    levels = [Level(rng.normal(size=(m, n)), rng.normal(size=m), name=f"l{k}")
              for k, m in enumerate(rng.integers(0, n + 1, size=int(rng.integers(1, 4))))]
    if rng.random() < 0.5:
        levels.insert(int(rng.integers(0, len(levels) + 1)),
                      Level(np.eye(n), rng.normal(size=n), name="posture"))
    lower = -rng.uniform(0.0, 0.5, n)
    upper = rng.uniform(0.0, 0.5, n)
    if rng.random() < 0.2:  # a box that excludes 0
        lower, upper = lower + 0.6, upper + 0.6
    box = Box(lower, upper)
    target = rng.normal(size=n) if rng.random() < 0.3 else None
    out = compiled_cascade(levels, box.lower, box.upper, target, 1e-10, 1e-10)
    ref = _python(levels, box, target)
    assert out is not None  # generic levels: never declined
    if isinstance(ref, Resume):
        _assert_same_resume(out, ref)
    else:
        _assert_same_point(out, ref, levels, box)


def test_a_rank_deficient_level_and_unusual_arrays_are_declined():
    rng = np.random.default_rng(1)
    box = Box.symmetric(np.full(5, 10.0))
    row = rng.normal(size=5)
    deficient = [Level(np.vstack([row, 2.0 * row]), [0.1, 0.2], name="twice")]
    assert compiled_cascade(deficient, box.lower, box.upper, None, 1e-10, 1e-10) is None
    fortran = [Level(np.asfortranarray(rng.normal(size=(2, 5))), [0.1, 0.2], name="F")]
    assert not fortran[0].A.flags.c_contiguous or fortran[0].A.shape[0] == 1
    assert compiled_cascade(fortran, box.lower, box.upper, None, 1e-10, 1e-10) is None
    assert compiled_cascade([], box.lower[:0], box.upper[:0], None, 1e-10, 1e-10) is None
    # and hqp still answers them (the reference cascade), as it does without the compiled one
    for levels in (deficient, fortran):
        sol = hqp(levels, box)
        assert sol.status == "ok" and sol.info["qp_levels"] == []


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_hqp_gives_the_same_solution_with_and_without_the_compiled_kernel(seed):
    levels, box, gradient = _random_stack(seed)
    # the closed form alone (the active-set cascade has its own tests: the same backend's
    # QPs on both sides here); a fresh backend each: no warm start carried over
    saved = hqp_module._compiled_cascade, hqp_module._compiled_active
    hqp_module._compiled_active = lambda *args: "off"
    try:
        with_c = hqp(levels, box, gradient=gradient, backend=DaqpBackend())
        hqp_module._compiled_cascade = None
        without = hqp(levels, box, gradient=gradient, backend=DaqpBackend())
    finally:
        hqp_module._compiled_cascade, hqp_module._compiled_active = saved
    assert with_c.status == without.status and with_c.saturated == without.saturated
    np.testing.assert_allclose(with_c.qdot, without.qdot, rtol=0.0, atol=_rounding(without.qdot))
    np.testing.assert_allclose(with_c.residuals, without.residuals, rtol=0.0,
                               atol=_rounding(without.qdot))
    for key in ("qp_levels", "free_dims", "unmet_levels", "backend"):
        assert with_c.info[key] == without.info[key], key
    assert with_c.info["box_violation_raw"] == pytest.approx(without.info["box_violation_raw"],
                                                             abs=_rounding(without.qdot))


def test_any_sequence_of_levels_is_taken():
    rng = np.random.default_rng(5)
    levels = [Level(rng.normal(size=(3, 6)), rng.normal(size=3) * 0.1, name="a"),
              Level(np.eye(6), rng.normal(size=6) * 0.1, name="posture")]
    box = Box.symmetric(np.full(6, 10.0))
    as_list = compiled_cascade(levels, box.lower, box.upper, None, 1e-10, 1e-10)
    as_tuple = compiled_cascade(tuple(levels), box.lower, box.upper, None, 1e-10, 1e-10)
    assert as_list is not None and as_tuple is not None
    np.testing.assert_array_equal(as_list[0], as_tuple[0])
    assert hqp(tuple(levels), box).status == hqp(levels, box).status == "partial"


@settings(max_examples=400, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_compiled_interval_qp_equals_the_python_one(seed):
    """The one-dimensional level QP: the same z (the same operations in the same order) or
    the same failure, with rows through 0 or not, zero rows, infinite bounds, z bounds."""
    from controller.errors import SolverError
    from controller.methods.hqp import level_qp

    rng = np.random.default_rng(seed)
    m = int(rng.integers(0, 6))
    g = rng.normal(size=m) * rng.choice([1e-3, 1.0, 1e3])
    if m and rng.random() < 0.3:
        g[int(rng.integers(m))] = 0.0
    lo = -rng.uniform(0.0, 2.0, m)
    hi = rng.uniform(0.0, 2.0, m)
    if m and rng.random() < 0.3:  # rows that z = 0 does not satisfy
        lo[0], hi[0] = (0.5, 1.0) if rng.random() < 0.5 else (-1.0, -0.5)
    if m and rng.random() < 0.2:
        lo[-1] = -np.inf
    bounds = (np.array([-rng.uniform(0, 3)]), np.array([rng.uniform(0, 3)])) \
        if rng.random() < 0.5 else (None, None)
    h = float(rng.choice([0.0, rng.uniform(0.0, 5.0)]))
    f = float(rng.normal())

    def solve():
        try:
            return level_qp.interval_qp(h, f, g, lo, hi, *bounds, "lev")
        except SolverError as err:
            return err.status

    compiled = solve()
    saved = level_qp._compiled_interval_qp
    level_qp._compiled_interval_qp = None
    try:
        plain = solve()
    finally:
        level_qp._compiled_interval_qp = saved
    if isinstance(plain, str):
        assert compiled == plain
    else:
        assert not isinstance(compiled, str)
        np.testing.assert_array_equal(compiled, plain)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_point_report_equals_the_python_margins_clip_and_slacks(seed):
    from controller.guard import into_box
    from controller.methods.hqp.method import _slacks

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 9))
    levels = []
    for k in range(int(rng.integers(0, 4))):
        m = int(rng.integers(0, n + 2))
        A = rng.normal(size=(m, n))
        if rng.random() < 0.5:
            levels.append(Level(A, rng.normal(size=m), name=f"eq{k}"))
        else:
            lower = rng.normal(size=m) - 1.0
            upper = lower + rng.uniform(0.0, 2.0, m)
            if m and rng.random() < 0.3:
                upper[0] = np.inf
            levels.append(Level(A, lower=lower, upper=upper, name=f"in{k}"))
    box = Box(-rng.uniform(0.1, 1.0, n), rng.uniform(0.1, 1.0, n))
    qdot = rng.uniform(-1.2, 1.2, n)  # often a little outside the box
    out = compiled.point_report(levels, qdot, box.lower, box.upper)
    before = qdot.copy()
    x, margin, closest, raw = into_box(qdot, box.lower, box.upper)
    slacks, _ = _slacks(levels, x, [1.0] * len(levels), True)
    np.testing.assert_array_equal(qdot, before)  # the input is not modified
    np.testing.assert_array_equal(out[0], x)
    np.testing.assert_array_equal(out[1], margin)
    assert out[2] == closest and out[3] == raw
    np.testing.assert_allclose(out[4], slacks, rtol=1e-12, atol=1e-14)
