"""controller.methods.augmented: extended Jacobian, ranks, algorithmic and kinematic singularities."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import Box, InputError, Level, MethodError, damped_pinv
from controller.methods.augmented import augmented

SETTINGS = settings(derandomize=True, deadline=None, max_examples=40)


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_square_nonsingular_is_the_exact_inverse(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    m1 = int(rng.integers(1, n))
    J, b = rng.standard_normal((n, n)), rng.standard_normal(n)
    sol = augmented([Level(J[:m1], b[:m1], name="a"), Level(J[m1:], b[m1:], name="b")], Box.unbounded(n))
    np.testing.assert_allclose(sol.qdot, np.linalg.solve(J, b), atol=1e-8 * (1 + np.abs(sol.qdot).max()))
    assert sol.ranks == (m1, n - m1, n) and sol.singular is False
    assert sol.status == "ok" and sol.info["exact_inverse"]


def test_algorithmic_singularity_each_task_fine_alone_conflicting_together():
    rng = np.random.default_rng(2)
    J1 = rng.standard_normal((2, 4))
    J2 = (0.3 * J1[0] - 1.2 * J1[1]).reshape(1, 4)  # in the row space of J1
    b = np.array([1.0, -1.0, 2.0])
    sol = augmented([Level(J1, b[:2], name="ee"), Level(J2, b[2:], name="aux")], Box.unbounded(4))
    assert sol.ranks == (2, 1, 2)
    assert sol.singular is True and sol.status == "algorithmic_singularity"
    Je = np.vstack((J1, J2))
    np.testing.assert_allclose(sol.qdot, np.linalg.pinv(Je) @ b, atol=1e-10)  # min-norm LS
    assert not sol.info["exact_inverse"]


def test_kinematic_singularity_of_one_level_and_the_precedence():
    J1 = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])  # rank 1 < 2 rows
    J2 = np.array([[0.0, 1.0, 0.0]])
    sol = augmented([Level(J1, [1.0, 2.0], name="ee"), Level(J2, [0.5], name="aux")], Box.unbounded(3))
    assert sol.ranks == (1, 1, 2) and sol.singular is False
    assert sol.status == "singular" and sol.info["kinematic_singular"] == ["ee"]
    np.testing.assert_allclose(sol.qdot, [1.0, 0.5, 0.0], atol=1e-12)
    # both: algorithmic wins over kinematic, and over a box violation
    J3 = np.array([[3.0, 0.0, 0.0]])
    both = augmented([Level(J1, [1.0, 2.0], name="ee"), Level(J3, [9.0], name="aux")],
                     Box.symmetric([0.1, 0.1, 0.1]))
    assert both.status == "algorithmic_singularity" and both.singular
    assert both.info["kinematic_singular"] == ["ee"] and both.info["box_violation"] > 0.0


def test_box_violation_is_reported_when_nothing_is_singular():
    sol = augmented([Level(np.eye(2), [3.0, 0.0])], Box.symmetric([1.0, 1.0]))
    assert sol.status == "box_violated" and sol.info["box_violation"] == pytest.approx(2.0)


def test_damping_near_an_algorithmic_singularity_bounds_the_solution():
    J1 = np.array([[1.0, 0.0]])
    J2 = np.array([[1.0, 1e-7]])
    levels = [Level(J1, [0.0]), Level(J2, [1.0])]
    raw = augmented(levels, Box.unbounded(2))
    assert raw.status == "ok" and np.abs(raw.qdot).max() > 1e6
    damped = augmented(levels, Box.unbounded(2), damping=0.1)
    Je = np.vstack((J1, J2))
    np.testing.assert_allclose(damped.qdot, damped_pinv(Je, 0.1) @ [0.0, 1.0], atol=1e-12)
    assert damped.info["damping_sq"] == pytest.approx(0.01) and np.abs(damped.qdot).max() < 10
    scheduled = augmented(levels, Box.unbounded(2), damping=0.1, eps=1e-3)
    assert 0.0 < scheduled.info["damping_sq"] <= 0.01


def test_gradient_is_projected_in_the_null_space_of_the_extended_jacobian():
    rng = np.random.default_rng(4)
    J1, J2 = rng.standard_normal((2, 5)), rng.standard_normal((1, 5))
    b = rng.standard_normal(3)
    g = rng.standard_normal(5)
    levels = [Level(J1, b[:2]), Level(J2, b[2:])]
    sol = augmented(levels, Box.unbounded(5), gradient=g, step=2.0)
    Je = np.vstack((J1, J2))
    Jp = np.linalg.pinv(Je)
    np.testing.assert_allclose(sol.qdot, Jp @ b + 2.0 * (np.eye(5) - Jp @ Je) @ g, atol=1e-10)
    np.testing.assert_allclose(Je @ sol.qdot, b, atol=1e-10)


def test_bad_input_and_options():
    box = Box.unbounded(2)
    eq = Level(np.eye(2), [0.0, 0.0], name="ee")
    with pytest.raises(MethodError, match="level 1 'lim'"):
        augmented([eq, Level(np.eye(2), upper=[1.0, 1.0], name="lim")], box)
    with pytest.raises(InputError, match="'damping'"):
        augmented([eq], box, damping=-0.1)
    with pytest.raises(InputError, match="'variant'"):
        augmented([eq], box, variant="siciliano")
    with pytest.raises(InputError, match=r"level 0 'x'.*\(1, 3\)"):
        augmented([Level(np.ones((1, 3)), [0.0], name="x")], box)
    with pytest.raises(InputError, match="gradient"):
        augmented([eq], box, gradient=[np.inf, 0.0])
