"""hqp equals task priority on equality-only stacks whose solution stays inside the box.

With the box inactive, the HQP cascade reduces to the Siciliano-Slotine recursion: each level's
minimum-norm least-squares step in the null space of the higher ones, and (with a gradient)
``qdot_K + step P_K grad`` as the closest point to ``step * grad`` in the last null space.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import Box, Level
from controller.methods.hqp import hqp
from controller.methods.task_priority import task_priority


def equality_stack(seed: int, n: int, n_levels: int):
    rng = np.random.default_rng(seed)
    levels = []
    for _ in range(n_levels):
        m = int(rng.integers(1, n + 1))
        if rng.random() < 0.3 and m > 1:  # rank deficient rows
            A = rng.standard_normal((m, m - 1)) @ rng.standard_normal((m - 1, n))
        else:
            A = rng.standard_normal((m, n))
        levels.append(Level(A, 0.1 * rng.standard_normal(m)))
    return levels


@settings(max_examples=80, derandomize=True, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 8), n_levels=st.integers(1, 4),
       with_gradient=st.booleans())
def test_hqp_equals_task_priority_when_the_box_is_not_touched(seed, n, n_levels, with_gradient):
    levels = equality_stack(seed, n, n_levels)
    g = np.random.default_rng(seed + 7).standard_normal(n) if with_gradient else None
    tp = task_priority(levels, Box.unbounded(n), gradient=g, step=0.5)
    box = Box.symmetric(np.abs(tp.qdot) + 1.0)  # strictly inside: the box is not touched
    sol = hqp(levels, box, gradient=g, step=0.5)
    assert sol.info["qp_levels"] == []  # closed form all the way
    np.testing.assert_allclose(sol.qdot, tp.qdot, atol=1e-9, rtol=1e-9)
    np.testing.assert_allclose(sol.residuals, tp.residuals, atol=1e-9)


def test_seed_ex3_without_bounds_is_the_pseudoinverse_solution():
    J = np.array([[0.0, 0.0, 0.0, 0.0], [2.0, 1.5, 1.0, 0.5]])
    v = np.array([0.0, 10.0])
    tp = task_priority([Level(J, v)], Box.unbounded(4))
    sol = hqp([Level(J, v)], Box.unbounded(4))
    np.testing.assert_allclose(tp.qdot, [2.6667, 2.0, 1.3333, 0.6667], atol=1e-4)
    np.testing.assert_allclose(sol.qdot, tp.qdot, atol=1e-12)


@settings(max_examples=30, derandomize=True, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 7), n_levels=st.integers(1, 3))
def test_hqp_through_the_qp_backends_equals_task_priority(seed, n, n_levels):
    """The same equality as above with ``fast=False``: every level goes through the backend."""
    from controller.qp import reset_backends, verified_backends

    levels = equality_stack(seed, n, n_levels)
    tp = task_priority(levels, Box.unbounded(n))
    box = Box.symmetric(np.abs(tp.qdot) + 1.0)
    reset_backends()
    for backend in verified_backends():
        sol = hqp(levels, box, backend=backend, fast=False)
        assert sol.info["qp_levels"]  # the cascade called the QP backend
        tol = 1e-5
        np.testing.assert_allclose(sol.qdot, tp.qdot, atol=tol, err_msg=backend)
