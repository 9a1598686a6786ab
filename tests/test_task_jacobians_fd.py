"""Finite-difference checks of EVERY registered task Jacobian and objective gradient.

Tasks: central differences of the task's measured quantity along random directions ``u``:

* position-like rows: ``d(error)/dq u = -J u``;
* frame orientation rows: ``log3(R(q + h u) R(q - h u)^T) / 2h = J_w u`` (J maps qdot to the
  angular velocity) and, with a target, ``d(error)/dq u = -Jlog3(R_t R^T) J_w u``;
* inequality rows: ``d(lower)/dq u = d(upper)/dq u = -gain J u`` where finite.

Objectives: central differences of ``value`` against ``gradient``, coordinate by coordinate.
The sets of tested types must equal ``TASK_TYPES`` / ``OBJECTIVE_TYPES``: registering a new type
without a case here fails the suite.
"""

from __future__ import annotations

import zlib

import numpy as np
import pinocchio as pin
import pytest

from controller.robot import Robot
from tasks import OBJECTIVE_TYPES, TASK_TYPES
from tasks.frame import FrameTask
from tasks.manipulability import contract_derivatives, jacobian_derivatives

H = 1e-6
LIMITS3 = [[-2.5, 2.5], [-2.0, 2.0], [-2.8, 2.8]]


def quadratic_objective(robot, q, *, scale=1.0):
    """A user objective for the ``python`` type: H = -scale * ||q||^2 / 2 + sum sin q."""
    return -0.5 * scale * float(q @ q) + float(np.sin(q).sum()), -scale * q + np.cos(q)


def _spatial_rpr() -> Robot:
    """A spatial arm with a prismatic joint: revolute, prismatic, revolute (DH)."""
    return Robot.from_dh([
        {"alpha": np.pi / 2, "a": 0.1, "d": 0.3},
        {"alpha": -np.pi / 2, "a": 0.0, "d": 0.2, "type": "prismatic"},
        {"alpha": 0.0, "a": 0.4, "d": 0.05},
    ], name="rpr", position_limits=[[-2.0, 2.0], [0.0, 0.5], [-2.0, 2.0]])


ROBOTS = {
    "panda": lambda: Robot.from_example_robot_data("panda"),
    "ur5": lambda: Robot.from_example_robot_data("ur5"),
    "planar3": lambda: Robot.from_dh([{"alpha": 0.0, "a": 1.0, "d": 0.0}] * 3,
                                     position_limits=LIMITS3),
    "rpr": _spatial_rpr,
    "panda_ball": lambda: _panda_ball(),
}


def _panda_ball() -> Robot:
    """The Panda with a collision scene holding one far sphere (never touched: smooth)."""
    from controller.collision import CollisionScene, ObstacleSpec
    robot = Robot.from_example_robot_data("panda")
    robot.collision = CollisionScene(robot, [ObstacleSpec(name="ball", shape="sphere",
                                                          radius=0.1, position=[2.0, 0.5, 0.3])])
    return robot

TASK_CASES = [
    ("frame", "panda", {"gain": 2.0, "target_position": [0.4, 0.1, 0.5],
                            "target_orientation": [0.0, 1.0, 0.0, 0.0]}),
    ("frame", "panda", {"frame": "panda_link5", "axes": ["rz", "x", "ry"],
                            "target_orientation": [0.1, 0.2, 0.3, 0.9]}),
    ("frame", "ur5", {"axes": ["x", "y", "z"], "target_position": [0.3, 0.2, 0.1]}),
    ("frame", "planar3", {"axes": ["x", "y", "rz"], "target_position": [1.0, 1.0, 0.0],
                              "target_orientation": [0.0, 0.0, 0.38268343, 0.92387953]}),
    ("frame", "rpr", {"twist": [0.1, 0, 0, 0, 0, 0.2]}),
    ("point", "panda", {"frame": "panda_link4", "offset": [0.05, -0.1, 0.2],
                            "target_position": [0.2, 0.2, 0.6]}),
    ("point", "planar3", {"frame": "link2", "axes": ["x", "y"], "target_position": [0.5, 1.0, 0.0]}),
    ("point", "rpr", {"offset": [0.1, 0.0, 0.0], "target_position": [0.0, 0.0, 0.0]}),
    ("implicit", "planar3", {"shape": "circle", "planar": True, "frame": "link2", "center": [0, 1.5, 0],
                                 "radius_squared": 0.75}),
    ("implicit", "panda", {"shape": "circle", "center": [0.4, 0.0, 0.5], "radius": 0.1,
                               "normal": [0.0, 1.0, 1.0]}),
    ("implicit", "panda", {"shape": "sphere", "frame": "panda_link6", "offset": [0.0, 0.1, 0.0],
                               "center": [0.3, 0.3, 0.3], "radius": 0.2}),
    ("implicit", "rpr", {"shape": "plane", "center": [0.0, 0.0, 0.4], "normal": [1.0, 2.0, 3.0]}),
    ("posture", "panda", {"target": [0.1] * 7}),
    ("posture", "planar3", {"joints": [3, "joint1"], "target": [0.5, -0.5]}),
    ("joint_centering", "panda", {"joints": ["panda_joint2", 4]}),
    ("joint_centering", "rpr", {}),
    ("plane_side", "panda", {"normal": [0.0, 0.0, 1.0], "origin": [0.0, 0.0, 0.3], "margin": 0.05,
                                 "offset": [0.0, 0.0, 0.1], "gain": 3.0}),
    ("plane_side", "planar3", {"frame": "link2", "normal": [1.0, 1.0, 0.0], "gain": 0.5}),
    ("joint_range", "panda", {"joints": [1, 2, 7], "lower": [-1.0, -0.5, -2.0],
                                  "upper": [1.0, 0.5, 2.0], "gain": 4.0}),
    ("joint_range", "rpr", {"lower": -1.0, "upper": 1.0}),
    ("collision", "panda_ball", {"self": False, "links": ["panda_hand"], "max_rows": 2,
                                 "influence_distance": 10.0, "damping_speed": 2.0}),
]

OBJECTIVE_CASES = [
    ("manipulability", "panda", {}),
    ("manipulability", "panda", {"axes": ["x", "y", "z"], "frame": "panda_link7"}),
    ("manipulability", "planar3", {"axes": ["x", "y"]}),
    ("manipulability", "rpr", {"axes": ["x", "y", "rz"]}),
    ("manipulability", "ur5", {"axes": ["x", "y", "z", "rx", "ry", "rz"]}),
    ("mid_range", "panda", {}),
    ("mid_range", "planar3", {"joints": [1, 3]}),
    ("trig_sum", "planar3", {"terms": [{"joint": 2, "fn": "sin2"}, {"joint": 3, "fn": "sin2"}]}),
    ("trig_sum", "panda", {"terms": [{"joint": "panda_joint4", "fn": "cos2", "weight": 2.0},
                                      {"joint": 4, "fn": "sin2", "weight": -0.5},
                                      {"joint": 1, "fn": "sin2"}], "weight": 0.3}),
    ("python", "panda", {"function": f"{__name__}:quadratic_objective",
                             "params": {"scale": 0.5}}),
]


def _case_id(case):
    return f"{case[0]}-{case[1]}-{TASK_CASES.index(case) if case in TASK_CASES else OBJECTIVE_CASES.index(case)}"


def test_every_registered_type_has_a_case():
    assert {c[0] for c in TASK_CASES} == set(TASK_TYPES)
    assert {c[0] for c in OBJECTIVE_CASES} == set(OBJECTIVE_TYPES)


def _configurations(robot, count, seed):
    rng = np.random.default_rng(seed)
    return [robot.random_configuration(rng) for _ in range(count)], rng


def _frame_orientation_checks(task, robot, q, u, jac):
    """Angular rows: J_w u against the rotation increment; error rows against -Jlog3 J_w u."""
    rows = task._rows
    ang = [k for k, r in enumerate(rows) if r >= 3]
    if not ang:
        return
    robot.update(q + H * u)
    r_p = robot.data.oMf[task._fid].rotation.copy()
    robot.update(q - H * u)
    r_m = robot.data.oMf[task._fid].rotation.copy()
    robot.update(q)
    omega = pin.log3(r_p @ r_m.T) / (2 * H)
    full_w = robot.frame_jacobian(task.frame)[3:] @ u
    np.testing.assert_allclose(jac[ang] @ u, full_w[rows[ang] - 3], atol=1e-6)
    np.testing.assert_allclose(full_w, omega, atol=1e-6)
    if task.target_rotation is not None:
        r_now = robot.data.oMf[task._fid].rotation
        expected = -pin.Jlog3(task.target_rotation @ r_now.T) @ full_w
        de = _central(lambda: task.error(robot), robot, q, u)
        np.testing.assert_allclose(de[ang], expected[rows[ang] - 3], atol=1e-5)


def _central(fn, robot, q, u):
    robot.update(q + H * u)
    plus = np.array(fn(), dtype=float)
    robot.update(q - H * u)
    minus = np.array(fn(), dtype=float)
    robot.update(q)
    return (plus - minus) / (2 * H)


@pytest.mark.parametrize("case", TASK_CASES, ids=_case_id)
def test_task_jacobian_matches_finite_differences(case):
    ttype, robot_key, params = case
    robot = ROBOTS[robot_key]()
    task = TASK_TYPES[ttype]("t", robot, **params)
    qs, rng = _configurations(robot, 4, seed=zlib.crc32(f"{ttype}/{robot_key}".encode()))
    for q in qs:
        robot.update(q)
        jac = task.jacobian(robot)
        assert jac.shape == (task.dim, robot.n)
        assert task.error(robot).shape == (task.dim,)
        for _ in range(3):
            u = rng.normal(size=robot.n)
            ju = jac @ u
            if task.kind == "inequality":
                lo_d = _central(lambda: np.nan_to_num(task.bounds(robot)[0], posinf=0.0,
                                                      neginf=0.0), robot, q, u)
                up_d = _central(lambda: np.nan_to_num(task.bounds(robot)[1], posinf=0.0,
                                                      neginf=0.0), robot, q, u)
                fin = np.isfinite(task.bounds(robot)[0])
                np.testing.assert_allclose(lo_d[fin], -task.gain * ju[fin], atol=1e-6, rtol=1e-6)
                fin = np.isfinite(task.bounds(robot)[1])
                np.testing.assert_allclose(up_d[fin], -task.gain * ju[fin], atol=1e-6, rtol=1e-6)
            de = _central(lambda: task.error(robot), robot, q, u)
            if isinstance(task, FrameTask):
                lin = [k for k, r in enumerate(task._rows) if r < 3]
                if task.target_position is not None:
                    np.testing.assert_allclose(de[lin], -ju[lin], atol=1e-6, rtol=1e-6)
                dp = _central(lambda: robot.data.oMf[task._fid].translation.copy(), robot, q, u)
                np.testing.assert_allclose(ju[lin], dp[task._rows[lin]], atol=1e-6, rtol=1e-6)
                _frame_orientation_checks(task, robot, q, u, jac)
            else:
                np.testing.assert_allclose(de, -ju, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("case", OBJECTIVE_CASES, ids=_case_id)
def test_objective_gradient_matches_finite_differences(case):
    otype, robot_key, params = case
    robot = ROBOTS[robot_key]()
    obj = OBJECTIVE_TYPES[otype]("h", robot, **params)
    qs, _ = _configurations(robot, 4, seed=zlib.crc32(f"{otype}/{robot_key}".encode()))
    for q in qs:
        robot.update(q)
        grad = obj.gradient(robot)
        value = obj.value(robot)
        assert grad.shape == (robot.n,) and np.isfinite(value)
        fd = np.array([_central(lambda: obj.value(robot), robot, q, e) for e in np.eye(robot.n)])
        scale = max(1.0, float(np.abs(fd).max()))
        np.testing.assert_allclose(grad, fd, atol=1e-6 * scale)
        robot.update(q)
        assert obj.value(robot) == pytest.approx(value)  # the cache follows q


@pytest.mark.parametrize("robot_key", ["panda", "planar3", "rpr", "ur5"])
def test_jacobian_derivatives_match_finite_differences(robot_key):
    """The column formula dJ/dq behind the manipulability gradient, checked entry by entry."""
    robot = ROBOTS[robot_key]()
    qs, rng = _configurations(robot, 3, seed=7)
    frame = robot.default_frame
    for q in qs:
        robot.update(q)
        jac = robot.frame_jacobian(frame)
        djac = jacobian_derivatives(jac)
        fd = np.array([_central(lambda: robot.frame_jacobian(frame), robot, q, e)
                       for e in np.eye(robot.n)])
        np.testing.assert_allclose(djac, fd, atol=1e-6)
        y = rng.normal(size=(6, robot.n))
        np.testing.assert_allclose(contract_derivatives(jac, y),
                                   np.einsum("ab,iab->i", y, djac), atol=1e-12)
