"""controller.methods.pinv: plain, damped and weighted pseudoinverse with the projected gradient."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import Box, InputError, Level, MethodError, RedctlError, damped_pinv, weighted_pinv
from controller.methods import get_method
from controller.methods.pinv import pinv

SETTINGS = settings(derandomize=True, deadline=None, max_examples=40)


def case(seed, m=3, n=6):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((m, n)), rng.standard_normal(m), rng.standard_normal(n)


def test_registry_returns_this_function():
    assert get_method("pinv") is pinv


def test_levels_are_flattened_into_one_least_squares_problem():
    rng = np.random.default_rng(0)
    A1, A2 = rng.standard_normal((2, 4)), rng.standard_normal((3, 4))  # 5 rows > 4 joints
    b1, b2 = rng.standard_normal(2), rng.standard_normal(3)
    sol = pinv([Level(A1, b1, name="a"), Level(A2, b2, name="b")], Box.unbounded(4))
    J, b = np.vstack((A1, A2)), np.concatenate((b1, b2))
    np.testing.assert_allclose(sol.qdot, np.linalg.lstsq(J, b, rcond=None)[0], atol=1e-10)
    assert sol.residuals[0] > 1e-3 and sol.residuals[1] > 1e-3  # no priority: both give way
    assert sol.scales == [1.0, 1.0] and sol.status == "ok" and sol.method == "pinv"
    assert sol.info["rank"] == 4


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.floats(-2.0, 2.0))
def test_projected_gradient_keeps_the_task_and_is_the_null_space_component(seed, step):
    J, v, g = case(seed)
    sol = pinv([Level(J, v)], Box.unbounded(6), gradient=g, step=step)
    np.testing.assert_allclose(J @ sol.qdot, v, atol=1e-9)
    Jp = np.linalg.pinv(J)
    ref = Jp @ v + step * (np.eye(6) - Jp @ J) @ g
    np.testing.assert_allclose(sol.qdot, ref, atol=1e-9)


def test_damped_and_scheduled_damping():
    J, v, _ = case(1)
    sol = pinv([Level(J, v)], Box.unbounded(6), damping=0.2)
    np.testing.assert_allclose(sol.qdot, damped_pinv(J, 0.2) @ v, atol=1e-12)
    assert sol.info["damping_sq"] == pytest.approx(0.04)
    far = pinv([Level(J, v)], Box.unbounded(6), damping=0.2, eps=1e-3)
    assert far.info["damping_sq"] == 0.0
    np.testing.assert_allclose(far.qdot, np.linalg.pinv(J) @ v, atol=1e-10)
    Js = J.copy()
    Js[2] = Js[1]  # singular: the schedule damps at lambda_max
    near = pinv([Level(Js, v)], Box.unbounded(6), damping=0.2, eps=0.1)
    assert near.info["damping_sq"] == pytest.approx(0.04)
    assert np.all(np.isfinite(near.qdot))


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_weighted_solution_is_the_kkt_optimum_of_the_weighted_problem(seed):
    """qdot minimises (qdot - step g)^T W (qdot - step g) s.t. J qdot = v: W-weighted projector."""
    J, v, g = case(seed)
    rng = np.random.default_rng(seed + 1)
    M = rng.standard_normal((6, 6))
    W = M @ M.T + 0.5 * np.eye(6)
    step = 0.7
    sol = pinv([Level(J, v)], Box.unbounded(6), gradient=g, weights=W, step=step)
    K = np.block([[W, J.T], [J, np.zeros((3, 3))]])
    ref = np.linalg.solve(K, np.concatenate((W @ (step * g), v)))[:6]
    np.testing.assert_allclose(sol.qdot, ref, atol=1e-8)
    assert sol.info["weighted"]


def test_weights_as_a_diagonal_vector():
    J, v, _ = case(2)
    w = np.arange(1.0, 7.0)
    sol = pinv([Level(J, v)], Box.unbounded(6), weights=w)
    np.testing.assert_allclose(sol.qdot, weighted_pinv(J, w) @ v, atol=1e-12)
    plain = np.linalg.pinv(J) @ v  # also solves the task, with a larger W-norm
    assert sol.qdot @ (w * sol.qdot) < plain @ (w * plain)


def test_box_is_checked_not_enforced():
    J = np.array([[1.0, 1.0]])
    out = pinv([Level(J, [4.0])], Box.symmetric([1.0, 1.0]))
    np.testing.assert_allclose(out.qdot, [2.0, 2.0])
    assert out.status == "box_violated" and out.info["box_violation"] == pytest.approx(1.0)
    assert out.info["box_violation"] == Box.symmetric([1.0, 1.0]).violation(out.qdot)
    assert out.saturated == (0, 1)
    inside = pinv([Level(J, [1.0])], Box.symmetric([1.0, 1.0]))
    assert inside.status == "ok" and inside.info["box_violation"] == 0.0


def test_no_level_gives_the_gradient_step():
    g = np.array([1.0, -2.0])
    sol = pinv([], Box.unbounded(2), gradient=g, step=0.5)
    np.testing.assert_allclose(sol.qdot, 0.5 * g)
    np.testing.assert_allclose(pinv([], Box.unbounded(2)).qdot, 0.0)


def test_an_inequality_level_is_a_method_error_naming_it():
    with pytest.raises(MethodError, match="level 1 'limit'") as err:
        pinv([Level(np.eye(2), [0.0, 0.0], name="ee"), Level(np.eye(2), upper=[1.0, 1.0], name="limit")],
             Box.unbounded(2))
    assert err.value.level == "limit"


@pytest.mark.parametrize(
    "options, needle",
    [
        ({"dampin": 0.1}, "'dampin'"),
        ({"damping": -1.0}, "'damping'"),
        ({"damping": np.nan}, "'damping'"),
        ({"eps": 0.0}, "'eps'"),
        ({"step": "big"}, "'step'"),
        ({"rcond": 2.0}, "'rcond'"),
        ({"weights": np.diag([1.0, -1.0])}, "'weights'"),
        ({"weights": np.ones(3)}, "'weights'"),
    ],
)
def test_bad_options_raise_input_error_naming_them(options, needle):
    with pytest.raises(InputError, match=needle):
        pinv([Level(np.eye(2), [1.0, 0.0])], Box.unbounded(2), **options)


def test_bad_stack_raises_an_error_naming_level_and_shapes():
    with pytest.raises(InputError, match=r"level 1 'b'.*\(1, 3\)"):
        pinv([Level(np.eye(2), [0.0, 0.0], name="a"), Level(np.ones((1, 3)), [0.0], name="b")],
             Box.unbounded(2))
    with pytest.raises(InputError, match="gradient"):
        pinv([Level(np.eye(2), [0.0, 0.0])], Box.unbounded(2), gradient=[np.nan, 0.0])
    with pytest.raises(RedctlError, match="lower <= upper"):
        pinv([Level(np.eye(2), lower=[1.0, 0.0], upper=[0.0, 0.0], name="c")], Box.unbounded(2))
