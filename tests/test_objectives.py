"""Objectives H(q): seed golden values, closed forms, singular cases, validation, registry."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from controller.errors import InputError, UnknownNameError
from tasks import OBJECTIVE_TYPES, objective_type
from tasks.manipulability import ManipulabilityObjective
from tasks.mid_range import MidRangeObjective
from tasks.python_objective import PythonObjective
from tasks.trig_sum import TrigSumObjective

Q0 = np.array([np.pi / 2, np.pi / 3, -2 * np.pi / 3])
CALLS: list[np.ndarray] = []


def counted_objective(robot, q):
    """value = sum q, gradient ones; records each call."""
    CALLS.append(q.copy())
    return float(q.sum()), np.ones(robot.n)


def wrong_length(robot, q):
    return 0.0, np.zeros(robot.n + 1)


def not_a_pair(robot, q):
    return 1.0


NOT_CALLABLE = 3


def nan_beyond_one(robot, q):
    return (float("nan") if q[0] > 1.0 else 0.0), np.zeros(robot.n)


def test_trig_sum_reproduces_seed_gradient_at_q0(planar_arm):
    robot = planar_arm(3)
    h = TrigSumObjective("H", robot, terms=[{"joint": 2, "fn": "sin2"},
                                            {"joint": 3, "fn": "sin2"}])
    robot.update(Q0)
    np.testing.assert_allclose(h.gradient(robot), [0.0, 0.8660, 0.8660], atol=1e-4)
    assert h.value(robot) == pytest.approx(1.5)  # sin^2(pi/3) + sin^2(-2pi/3)


def test_trig_sum_cos_terms_names_and_weights(planar_arm):
    robot = planar_arm(2)
    h = TrigSumObjective("H", robot, weight=2.0, terms=[
        {"joint": "joint1", "fn": "cos2", "weight": 3.0}, {"joint": 1, "fn": "sin2"}])
    q = np.array([0.4, -1.0])
    robot.update(q)
    assert h.value(robot) == pytest.approx(2.0 * (3 * np.cos(0.4) ** 2 + np.sin(0.4) ** 2))
    np.testing.assert_allclose(h.gradient(robot), [2.0 * (-3 + 1) * np.sin(0.8), 0.0])


def test_manipulability_of_planar_2r_is_l1_l2_sin_q2(planar_arm):
    robot = planar_arm(2, [1.0, 0.5])
    w = ManipulabilityObjective("w", robot, axes=["x", "y"])
    for q in np.random.default_rng(5).uniform(-3, 3, size=(10, 2)):
        robot.update(q)
        assert w.value(robot) == pytest.approx(0.5 * abs(np.sin(q[1])), abs=1e-12)
        np.testing.assert_allclose(w.gradient(robot),
                                   [0.0, 0.5 * np.cos(q[1]) * np.sign(np.sin(q[1]))], atol=1e-10)


def test_manipulability_matches_the_determinant_on_panda(panda):
    w = ManipulabilityObjective("w", panda, axes=["x", "y", "z", "rx", "ry", "rz"], weight=3.0)
    panda.update(panda.random_configuration(np.random.default_rng(0)))
    jac = panda.frame_jacobian(panda.default_frame)
    assert w.value(panda) == pytest.approx(3.0 * np.sqrt(np.linalg.det(jac @ jac.T)), rel=1e-10)


def test_manipulability_gradient_at_a_singularity_is_finite_and_ascends(planar_arm):
    robot = planar_arm(2)
    w = ManipulabilityObjective("w", robot, axes=["x", "y"])
    q = np.array([0.3, 0.0])  # stretched: singular
    robot.update(q)
    g = w.gradient(robot)
    assert w.value(robot) == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.isfinite(g)) and abs(g[1]) == pytest.approx(1.0)
    robot.update(q + 1e-3 * g)
    assert w.value(robot) > 1e-4


def test_mid_range_value_and_gradient(planar_arm):
    robot = planar_arm(3, position_limits=[[-1.0, 3.0], [-2.0, 2.0], [0.0, 1.0]])
    h = MidRangeObjective("m", robot, joints=[1, 3])
    robot.update([1.0, 1.0, 0.5])  # both selected joints at mid-range
    assert h.value(robot) == 0.0 and np.all(h.gradient(robot) == 0.0)
    robot.update([3.0, 1.0, 0.0])
    assert h.value(robot) == pytest.approx(-(0.5 ** 2 + 0.5 ** 2) / 4)
    np.testing.assert_allclose(h.gradient(robot), [-(2.0 / 16) / 2, 0.0, (0.5 / 1) / 2])


def test_mid_range_gradient_follows_replaced_limits_and_equals_its_formula(panda):
    """The cached constants are rebuilt when the robot's limits are replaced; the limit
    arrays themselves cannot be edited in place (that would bypass the cache)."""
    every = MidRangeObjective("all", panda)
    some = MidRangeObjective("some", panda, joints=[2, 5])
    rng = np.random.default_rng(4)

    def formula(robot, joints):
        lo, hi = robot.lower_position_limits[joints], robot.upper_position_limits[joints]
        g = np.zeros(robot.n)
        g[joints] = -((robot.q[joints] - 0.5 * (lo + hi)) / (hi - lo) ** 2) / len(joints)
        return g

    for _ in range(5):
        panda.update(rng.uniform(panda.lower_position_limits, panda.upper_position_limits))
        np.testing.assert_allclose(every.gradient(panda), formula(panda, np.arange(7)),
                                   rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(some.gradient(panda), formula(panda, np.array([1, 4])),
                                   rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError):
        panda.lower_position_limits[0] = -10.0
    old = (panda.lower_position_limits, panda.upper_position_limits)
    try:
        panda.lower_position_limits = old[0] - 1.0  # replaced: honoured at the next call
        np.testing.assert_allclose(every.gradient(panda), formula(panda, np.arange(7)),
                                   rtol=1e-12, atol=1e-15)
    finally:
        panda.lower_position_limits, panda.upper_position_limits = old


def test_python_objective_is_called_once_per_configuration(panda):
    CALLS.clear()
    h = PythonObjective("u", panda, function=f"{__name__}:counted_objective", weight=2.0)
    assert len(CALLS) == 1  # checked at construction
    panda.update(np.full(7, 0.1))
    assert h.value(panda) == pytest.approx(2.0 * 0.7)
    np.testing.assert_allclose(h.gradient(panda), np.full(7, 2.0))
    assert len(CALLS) == 2


def test_python_objective_bad_result_at_run_time_names_the_objective(panda):
    panda.update(np.zeros(7))
    h = PythonObjective("u", panda, function=f"{__name__}:nan_beyond_one")
    panda.update(np.full(7, 1.5))
    with pytest.raises(InputError) as err:
        h.gradient(panda)
    assert err.value.what == "objective 'u'" and "nan_beyond_one" in str(err.value)


@pytest.mark.parametrize("path, needle", [
    ("no_colon", "import path"),
    ("a:b:c", "import path"),
    (":f", "import path"),
    ("no_such_module_xyz:f", "cannot import"),
    (f"{__name__}:missing", "no attribute"),
    (f"{__name__}:NOT_CALLABLE", "callable"),
    (f"{__name__}:wrong_length", "7 floats"),
    (f"{__name__}:not_a_pair", "pair"),
])
def test_python_objective_path_and_result_are_validated(panda, path, needle):
    with pytest.raises(InputError) as err:
        PythonObjective("u", panda, function=path)
    assert needle in str(err.value)
    assert err.value.what == "function" and path in str(err.value)


@pytest.mark.parametrize("otype, params, what", [
    ("manipulability", {"weight": 0.0}, "weight"),
    ("manipulability", {"axes": ["x", "y", "z"]}, "axes"),  # 3 rows on a 2R arm
    ("manipulability", {"axes": ["w"]}, "axes[0]"),
    ("mid_range", {"joints": [5]}, "joints[0]"),
    ("trig_sum", {"terms": []}, "terms"),
    ("trig_sum", {"terms": [{"joint": 1, "fn": "tan"}]}, "terms[0].fn"),
    ("trig_sum", {"terms": [{"joint": 1}]}, "terms[0].fn"),
    ("trig_sum", {"terms": [{"joint": 1, "fn": "sin2", "gain": 1}]}, "terms[0].gain"),
    ("trig_sum", {"terms": [{"joint": 1, "fn": "sin2"}, {"joint": 9, "fn": "sin2"}]},
     "terms[1].joint"),
    ("python", {"function": "math:sqrt", "params": [1]}, "params"),
])
def test_bad_parameters_raise_input_error_naming_the_parameter(planar_arm, otype, params, what):
    robot = planar_arm(2, position_limits=[[-1.0, 1.0]] * 2)
    with pytest.raises(InputError) as err:
        OBJECTIVE_TYPES[otype]("h", robot, **params)
    assert err.value.what == what


def test_unknown_joint_name_and_type():
    from controller.robot import Robot

    robot = Robot.from_dh([{"alpha": 0.0, "a": 1.0, "d": 0.0}] * 2)
    with pytest.raises(UnknownNameError):
        TrigSumObjective("h", robot, terms=[{"joint": "elbow", "fn": "sin2"}])
    assert objective_type("trig_sum") is TrigSumObjective
    with pytest.raises(UnknownNameError) as err:
        objective_type("manipulabilty")
    assert "manipulability" in err.value.known


@pytest.mark.parametrize("otype", sorted(OBJECTIVE_TYPES))
def test_constructors_take_name_robot_then_keyword_only_params(otype):
    params = list(inspect.signature(OBJECTIVE_TYPES[otype]).parameters.values())
    assert [p.name for p in params[:2]] == ["name", "robot"]
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in params[2:])
