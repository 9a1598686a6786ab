"""The closed-form (optimistic) run of the general cascade, the reference of the compiled one.

The optimistic run of :func:`controller.methods.hqp.cascade.run` hands over (``cas.handover``,
a Resume, as the compiled kernel returns it) exactly when the run needs a QP, at the level
where its own check starts the QPs; the cascade resumed from that hand-over (as hqp resumes
it after the compiled kernel) makes the same QPs and reaches the same point.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import Box, Level, hqp
from controller.methods.hqp.cascade import Cascade, run
from controller.methods.hqp.state import Resume
from controller.qp.daqp import DaqpBackend


def _random_stack(seed: int) -> tuple[list[Level], Box, np.ndarray | None]:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 9))
    levels = []
    for k in range(int(rng.integers(1, 5))):
        m = int(rng.integers(0, n + 2))
        rank = int(rng.integers(0, m + 1)) if m else 0
        A = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n)) if rank else np.zeros((m, n))
        if m and rng.random() < 0.2:  # an exactly repeated row
            A[-1] = A[0]
        levels.append(Level(A, rng.normal(size=m), name=f"l{k}"))
    if rng.random() < 0.35:  # a posture of every joint (the kernel's identity shortcut)
        levels.insert(int(rng.integers(0, len(levels) + 1)),
                      Level(np.eye(n), rng.normal(size=n), name="posture"))
    width = rng.choice([0.05, 0.5, 3.0, 100.0])
    lower = -rng.uniform(0.0, width, n)
    upper = rng.uniform(0.0, width, n)
    if rng.random() < 0.15:  # a box that excludes 0
        shift = rng.uniform(0.0, 0.1, n)
        lower, upper = lower + width + shift, upper + width + shift
    gradient = rng.normal(size=n) if rng.random() < 0.3 else None
    return levels, Box(lower, upper), gradient


def _general(levels: list[Level], box: Box, target: np.ndarray | None,
             resume: Resume | None = None) -> Cascade:
    """The general cascade from the start, or resumed where the kernel handed over (a fresh
    backend each time: no warm start carried from one to the other)."""
    x0 = np.minimum(np.maximum(box.lower, 0.0), box.upper)
    cas = Cascade(box.lower, box.upper, x0, DaqpBackend(), fast=True, reg=1e-10,
                  rank_tol=1e-10, box_tol=1e-10, ineq_tol=1e-9)
    if resume is None:
        run(cas, levels, [False] * len(levels), target, 1e-6)
    else:
        cas.x, cas.Z, cas.at_origin = resume.x, resume.Z, resume.at_origin
        run(cas, levels, [False] * len(levels), target, 1e-6, start=resume.level, resumed=True)
    return cas


def reference(levels: list[Level], box: Box, target: np.ndarray | None
              ) -> tuple[np.ndarray, int, np.ndarray, float] | Resume:
    """What the compiled closed form must return: the optimistic run's hand-over when it
    needs a QP, else ``(qdot, free_dims, margin, closest)`` of its point."""
    cas = _general(levels, box, target)
    if cas.handover is not None:
        return cas.handover
    assert not cas.qp_levels
    margin = np.minimum(cas.x - box.lower, box.upper - cas.x)
    return cas.x, cas.dim, margin, float(margin.min()) if margin.size else np.inf


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_the_optimistic_run_hands_over_where_it_needs_a_qp_and_resumes_alike(seed):
    levels, box, gradient = _random_stack(seed)
    cas = _general(levels, box, gradient)
    out = cas.handover
    if out is not None:
        assert cas.qp_levels, "the run handed over on a problem the closed form solves"
        # it hands over where the general cascade's own check sends it: the same first QP
        first = cas.qp_levels[0]
        assert out.level == (len(levels) if first == "final" else first)
        resumed = _general(levels, box, gradient, resume=out)
        assert resumed.qp_levels == cas.qp_levels
        assert resumed.handover is None  # (a resumed run makes no optimistic run)
        np.testing.assert_allclose(resumed.x, cas.x, rtol=0.0, atol=1e-9)
        return
    assert not cas.qp_levels
    x, free, margin, closest = reference(levels, box, gradient)
    np.testing.assert_array_equal(x, cas.x)
    assert free == cas.dim
    assert closest == pytest.approx(float(margin.min(initial=np.inf)), abs=0.0)
    assert closest >= -1e-10


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_hqp_fast_equals_the_qp_cascade(seed):
    """Through hqp: the fast result (kernel or general) against fast=False (every level a QP)."""
    levels, box, gradient = _random_stack(seed)
    fast = hqp(levels, box, gradient=gradient, backend="daqp")
    plain = hqp(levels, box, gradient=gradient, backend="daqp", fast=False)
    if "solver_failed" in (fast.status, plain.status):
        return  # compared elsewhere (the backends' own failure modes)
    np.testing.assert_allclose(fast.residuals, plain.residuals, rtol=0.0, atol=1e-5)
    np.testing.assert_allclose(fast.qdot, plain.qdot, rtol=0.0, atol=1e-5)
    assert box.violation(fast.qdot) == 0.0


def test_kernel_is_taken_on_an_equality_stack_and_reports_like_the_cascade():
    rng = np.random.default_rng(3)
    levels = [Level(rng.normal(size=(3, 7)), rng.normal(size=3) * 0.1, name="a"),
              Level(rng.normal(size=(2, 7)), rng.normal(size=2) * 0.1, name="b")]
    box = Box.symmetric(np.full(7, 10.0))
    sol = hqp(levels, box)
    assert sol.info["qp_levels"] == [] and sol.info["free_dims"] == 2
    assert sol.status == "ok" and sol.saturated == ()
    assert sol.residuals == pytest.approx([0.0, 0.0], abs=1e-12)
    cas = _general(levels, box, None)
    np.testing.assert_allclose(sol.qdot, cas.x, rtol=0.0, atol=1e-12)
    # a box that cuts the closed form off: the general cascade (with QPs) answers
    tight = Box.symmetric(np.full(7, 1e-3))
    sol = hqp(levels, tight)
    assert sol.info["qp_levels"] and box.violation(sol.qdot) == 0.0
    assert tight.violation(sol.qdot) == 0.0
