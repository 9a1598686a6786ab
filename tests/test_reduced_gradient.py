"""controller.methods.reduced_gradient: minor choice, hysteresis, the stateful ReducedGradient."""

from itertools import combinations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import Box, InputError, Level, MethodError
from controller.methods.reduced_gradient import ReducedGradient, reduced_gradient

SETTINGS = settings(derandomize=True, deadline=None, max_examples=50)


def random_task(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    m = int(rng.integers(1, n))
    return rng.standard_normal((m, n)), rng.standard_normal(m), rng.standard_normal(n)


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 3.0))
def test_task_met_exactly_and_H_ascends(seed, step):
    J, v, g = random_task(seed)
    m, n = J.shape
    box = Box.unbounded(n)
    sol = reduced_gradient([Level(J, v)], box, gradient=g, step=step)
    np.testing.assert_allclose(J @ sol.qdot, v, atol=1e-8 * (1 + np.abs(sol.qdot).max()))
    # the self-motion part (v = 0) is an ascent direction: g . qdot = step |grad_b H'|^2 >= 0
    self_motion = reduced_gradient([Level(J, np.zeros(m))], box, gradient=g, step=step)
    red = self_motion.info["reduced_gradient"]
    assert g @ self_motion.qdot == pytest.approx(step * red @ red, rel=1e-8, abs=1e-10)
    assert g @ self_motion.qdot >= -1e-12


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_determinants_are_those_of_the_ordered_minors_and_the_largest_is_chosen(seed):
    J, v, _ = random_task(seed)
    m, n = J.shape
    sol = reduced_gradient([Level(J, v)], Box.unbounded(n))
    dets = sol.info["determinants"]
    assert set(dets) == set(combinations(range(n), m))
    for cols, d in dets.items():
        assert d == pytest.approx(np.linalg.det(J[:, list(cols)]), rel=1e-9, abs=1e-12)
    best = max(dets, key=lambda c: abs(dets[c]))
    assert sol.info["minor"] == best
    assert sol.info["free"] == tuple(c for c in range(n) if c not in best)


def test_without_gradient_the_free_joints_stay_still():
    J, v, _ = random_task(3)
    sol = reduced_gradient([Level(J, v)], Box.unbounded(J.shape[1]))
    np.testing.assert_array_equal(sol.qdot[list(sol.info["free"])], 0.0)
    np.testing.assert_allclose(J @ sol.qdot, v, atol=1e-10)


def test_fixed_minor_and_a_fixed_singular_minor():
    J = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 1.0]])  # det of columns (0, 1) is 0
    box = Box.unbounded(3)
    sol = reduced_gradient([Level(J, [1.0, 1.0])], box, minor=(2, 1))
    assert sol.info["minor"] == (1, 2) and sol.status == "ok"
    np.testing.assert_allclose(sol.qdot, [0.0, 0.5, 1.0])
    bad = reduced_gradient([Level(J, [1.0, 1.0])], box, minor=[0, 1])
    assert bad.status == "singular" and bad.info["fallback"] == "pinv"
    np.testing.assert_allclose(bad.qdot, np.linalg.pinv(J) @ [1.0, 1.0], atol=1e-12)


def test_rank_deficient_task_falls_back_to_pinv_with_status_singular():
    J = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]])
    sol = reduced_gradient([Level(J, [1.0, 2.0])], Box.unbounded(3), gradient=np.ones(3))
    assert sol.status == "singular" and sol.info["minor"] is None
    np.testing.assert_allclose(J @ sol.qdot, [1.0, 2.0], atol=1e-12)


def jac_with_dets(d01, d02, d12):
    """A 2 x 3 Jacobian whose ordered minors (0,1), (0,2), (1,2) have the given determinants."""
    # J = [[1, 0, a], [0, d01, d02]] has minors d01, d02 and -a d01: a = -d12 / d01
    a = -d12 / d01
    return np.array([[1.0, 0.0, a], [0.0, d01, d02]])


def test_hysteresis_keeps_the_previous_minor_unless_another_is_clearly_better():
    J = jac_with_dets(1.0, 1.1, 0.2)
    box = Box.unbounded(3)
    lev = [Level(J, [0.0, 1.0])]
    assert reduced_gradient(lev, box).info["minor"] == (0, 2)
    kept = reduced_gradient(lev, box, previous_minor=(0, 1), hysteresis=0.2)
    assert kept.info["minor"] == (0, 1) and kept.info["switched"] is False
    switched = reduced_gradient(lev, box, previous_minor=(0, 1), hysteresis=0.05)
    assert switched.info["minor"] == (0, 2) and switched.info["switched"] is True
    # a previous minor that became singular is always left
    Js = jac_with_dets(1.0, 0.5, 0.3)
    Js[:, 2] = [0.0, 0.0]  # minors with column 2 singular
    left = reduced_gradient([Level(Js, [0.0, 1.0])], box, previous_minor=(1, 2), hysteresis=10.0)
    assert left.info["minor"] == (0, 1) and left.info["switched"] is True


def test_stateful_reduced_gradient_counts_switches():
    rg = ReducedGradient(hysteresis=0.2)
    box = Box.unbounded(3)
    seq = [(1.0, 0.5, 0.3), (1.0, 1.1, 0.3), (1.0, 1.15, 0.3), (1.0, 1.5, 0.3), (1.0, 1.3, 0.3),
           (1.0, 0.9, 0.3)]
    minors, switched = [], []
    for dets in seq:
        sol = rg([Level(jac_with_dets(*dets), [1.0, 0.0])], box, gradient=np.ones(3))
        minors.append(sol.info["minor"])
        switched.append(sol.info["switched"])
    assert minors == [(0, 1), (0, 1), (0, 1), (0, 2), (0, 2), (0, 2)]
    assert switched == [False, False, False, True, False, False]
    assert rg.switches == 1 and rg.minor == (0, 2)
    rg.reset()
    assert rg.minor is None and rg.switches == 0


def test_several_levels_inequality_or_square_are_method_errors():
    box = Box.unbounded(3)
    eq = Level(np.ones((1, 3)), [1.0], name="ee")
    with pytest.raises(MethodError, match="exactly one"):
        reduced_gradient([eq, eq], box)
    with pytest.raises(MethodError, match="exactly one"):
        reduced_gradient([], box)
    with pytest.raises(MethodError, match="level 0 'lim'"):
        reduced_gradient([Level(np.ones((1, 3)), upper=[1.0], name="lim")], box)
    with pytest.raises(MethodError, match="1 <= m < n"):
        reduced_gradient([Level(np.eye(3), np.zeros(3), name="sq")], box)


def test_too_many_minors_is_refused():
    lev = [Level(np.ones((6, 12)), np.zeros(6))]
    with pytest.raises(MethodError, match="924 minors"):
        reduced_gradient(lev, Box.unbounded(12), max_minors=500)


@pytest.mark.parametrize(
    "options, needle",
    [
        ({"minor": (0, 0)}, "'minor'"),
        ({"minor": (0, 5)}, "'minor'"),
        ({"minor": (0,)}, "'minor'"),
        ({"previous_minor": "ab"}, "'previous_minor'"),
        ({"hysteresis": -0.1}, "'hysteresis'"),
        ({"step": np.inf}, "'step'"),
        ({"max_minors": 0}, "'max_minors'"),
        ({"gain": 1.0}, "'gain'"),
    ],
)
def test_bad_options_raise_input_error_naming_them(options, needle):
    lev = [Level(np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]]), [0.0, 0.0])]
    with pytest.raises(InputError, match=needle):
        reduced_gradient(lev, Box.unbounded(3), **options)


def test_class_refuses_previous_minor_and_bad_options():
    with pytest.raises(InputError, match="previous_minor"):
        ReducedGradient(previous_minor=(0, 1))
    with pytest.raises(InputError, match="'hysteresis'"):
        ReducedGradient(hysteresis=-1.0)
    with pytest.raises(InputError, match="'gain'"):
        ReducedGradient(gain=2.0)


def test_zero_jacobian_falls_back_and_the_class_restarts_when_the_task_changes_size():
    box = Box.unbounded(3)
    zero = reduced_gradient([Level(np.zeros((1, 3)), [0.0])], box)
    assert zero.status == "singular" and zero.info["fallback"] == "pinv"
    np.testing.assert_array_equal(zero.qdot, 0.0)
    rg = ReducedGradient()
    rg([Level(np.array([[1.0, 2.0, 0.5], [0.0, 1.0, 3.0]]), [0.0, 0.0])], box)
    assert rg.minor is not None and len(rg.minor) == 2
    one = rg([Level(np.array([[0.0, 0.0, 2.0]]), [1.0])], box)  # now a 1-row task
    assert one.info["minor"] == (2,) and one.info["switched"] is False and rg.switches == 0
    np.testing.assert_allclose(one.qdot, [0.0, 0.0, 0.5])


def test_bad_stack_names_level_and_shapes():
    with pytest.raises(InputError, match=r"level 0 'ee'.*\(1, 4\)"):
        reduced_gradient([Level(np.ones((1, 4)), [0.0], name="ee")], Box.unbounded(3))
    with pytest.raises(InputError, match="gradient"):
        reduced_gradient([Level(np.ones((1, 3)), [0.0])], Box.unbounded(3), gradient=[0.0, np.nan, 1.0])
