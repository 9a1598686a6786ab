"""The task library: seed golden values, conventions, targets, validation and the registry."""

from __future__ import annotations

import inspect

import numpy as np
import pinocchio as pin
import pytest

from controller.errors import InputError, UnknownNameError
from tasks import TASK_TYPES, FrameTask, ImplicitTask, PointTask, task_type
from tasks.joint_centering import JointCenteringTask
from tasks.joint_range import JointRangeTask
from tasks.plane_side import PlaneSideTask
from tasks.posture import PostureTask

Q0 = np.array([np.pi / 2, np.pi / 3, -2 * np.pi / 3])  # seed Ex. 4


def _circle(robot, **kw):
    params = {"shape": "circle", "planar": True, "frame": "link2", "center": [0.0, 1.5, 0.0],
                  "radius_squared": 0.75} | kw
    return ImplicitTask("circle", robot, **params)


# --------------------------------------------------------------------------- seed Ex. 4
@pytest.mark.parametrize("shape", ["circle", "sphere"])
def test_circle_task_reproduces_seed_auxiliary_jacobian_14(planar_arm, shape):
    robot = planar_arm(3, 1.0)
    task = _circle(robot, shape=shape, planar=(shape == "circle"))
    rng = np.random.default_rng(14)
    for q in rng.uniform(-np.pi, np.pi, size=(25, 3)):
        robot.update(q)
        c1, c12, s2 = np.cos(q[0]), np.cos(q[0] + q[1]), np.sin(q[1])
        expected = [-3 * (c1 + c12), -2 * s2 - 3 * c12, 0.0]  # (14), l = 1
        np.testing.assert_allclose(task.jacobian(robot), [expected], atol=1e-12)
        x2, y2 = np.cos(q[0]) + c12, np.sin(q[0]) + np.sin(q[0] + q[1])
        f = x2 ** 2 + (y2 - 1.5) ** 2 - 0.75
        np.testing.assert_allclose(task.bounds(robot)[0], [-task.gain * f], atol=1e-12)


def test_seed_extended_jacobian_15_at_q0(planar_arm):
    robot = planar_arm(3, 1.0)
    robot.update(Q0)
    primary = FrameTask("ee", robot, axes=["x", "y"], gain=0.0, twist=[1.0, -np.sqrt(3)])
    aux = _circle(robot)
    j_e = np.vstack((primary.jacobian(robot), aux.jacobian(robot)))
    np.testing.assert_allclose(j_e, [[-2, -1, -0.5], [0, 0, 0.8660], [2.5981, 0.8660, 0]],
                               atol=1e-4)
    assert aux.value(robot)[0] == pytest.approx(0.0, abs=1e-12)  # p2 is on the circle at q0
    b = np.concatenate((primary.bounds(robot)[0], aux.bounds(robot)[0]))
    np.testing.assert_allclose(np.linalg.solve(j_e, b), [0.0, 0.0, -2.0], atol=1e-12)


def test_point_task_on_link2_is_the_seed_jacobian_13(planar_arm):
    robot = planar_arm(3, 1.0)
    task = PointTask("p2", robot, frame="link2", axes=["x", "y"])
    for q in np.random.default_rng(13).uniform(-3, 3, size=(10, 3)):
        robot.update(q)
        s1, s12, c1, c12 = np.sin(q[0]), np.sin(q[0] + q[1]), np.cos(q[0]), np.cos(q[0] + q[1])
        np.testing.assert_allclose(task.jacobian(robot), [[-(s1 + s12), -s12, 0],
                                                          [c1 + c12, c12, 0]], atol=1e-12)
        np.testing.assert_allclose(task.position(robot)[:2], [c1 + c12, s1 + s12], atol=1e-12)


def test_implicit_3d_circle_has_sphere_and_plane_rows(panda):
    task = ImplicitTask("c", panda, shape="circle", center=[0.4, 0.0, 0.5], radius=0.1,
                        normal=[0.0, 0.0, 2.0])
    assert task.dim == 2
    p = task._f_and_grad  # the two constraints at a point on the circle vanish
    f, grad = p(np.array([0.5, 0.0, 0.5]))
    np.testing.assert_allclose(f, [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(grad, [[0.2, 0.0, 0.0], [0.0, 0.0, 1.0]])  # not normalised
    plane = ImplicitTask("pl", panda, shape="plane", center=[0.0, 0.0, 0.5], normal=[0, 0, -3])
    panda.update(np.zeros(7))
    z = panda.frame_placement(panda.default_frame)[1][2]
    assert plane.value(panda)[0] == pytest.approx(-(z - 0.5))  # unit normal: signed distance [m]


# --------------------------------------------------------------------------- frame task
def test_frame_orientation_error_is_world_aligned_log3(panda):
    rng = np.random.default_rng(1)
    panda.update(panda.random_configuration(rng))
    rot, pos = panda.frame_placement(panda.default_frame)
    e0 = np.array([0.2, -0.1, 0.3])
    target = pin.exp3(e0) @ rot  # rotate by e0 about world axes
    quat = pin.Quaternion(target)
    task = FrameTask("ee", panda, target_position=pos + [0.01, 0.0, -0.02],
                     target_orientation=[quat.x, quat.y, quat.z, quat.w])  # [x, y, z, w]
    np.testing.assert_allclose(task.error(panda), [0.01, 0.0, -0.02, *e0], atol=1e-12)


def test_frame_quaternion_order_is_xyzw(planar_arm):
    robot = planar_arm(2, 1.0)
    robot.update([0.0, 0.0])
    half = 0.25  # rotation of 0.5 rad about z
    task = FrameTask("ee", robot, axes=["rz"], target_orientation=[0, 0, np.sin(half),
                                                                    np.cos(half)])
    np.testing.assert_allclose(task.error(robot), [0.5], atol=1e-12)


def test_frame_task_closed_loop_converges_exponentially(panda):
    rng = np.random.default_rng(2)
    q = panda.random_configuration(rng)
    panda.update(q)
    rot, pos = panda.frame_placement(panda.default_frame)
    target = pin.exp3(np.array([0.3, 0.2, -0.2])) @ rot
    quat = pin.Quaternion(target)
    task = FrameTask("ee", panda, gain=5.0, target_position=pos + [0.05, -0.05, 0.03],
                     target_orientation=[quat.x, quat.y, quat.z, quat.w])
    e_start = np.linalg.norm(task.error(panda))
    dt, steps = 1e-3, 400
    for _ in range(steps):
        b, _ = task.bounds(panda)
        q = q + dt * np.linalg.pinv(task.jacobian(panda)) @ b
        panda.update(q)
    ratio = np.linalg.norm(task.error(panda)) / e_start
    assert ratio == pytest.approx(np.exp(-5.0 * dt * steps), rel=0.05)


def test_frame_axes_subset_rows_follow_the_given_order(panda):
    panda.update(np.full(7, 0.1))
    task = FrameTask("f", panda, axes=["rz", "x"], twist=[1, 2, 3, 4, 5, 6])
    full = panda.frame_jacobian(panda.default_frame)
    np.testing.assert_array_equal(task.jacobian(panda), full[[5, 0]])
    np.testing.assert_array_equal(task.feedforward(), [6.0, 1.0])  # 6 numbers: picked
    assert task.target_fields == {"twist": 2, "position": 3, "quaternion": 4}
    assert np.all(task.error(panda) == 0.0)  # no target: pure velocity tracking


def test_frame_targets_and_reset(panda):
    panda.update(np.zeros(7))
    task = FrameTask("f", panda, gain=1.0)
    task.set_target(twist=[0.1, 0, 0, 0, 0, 0.2])
    np.testing.assert_allclose(task.bounds(panda)[0], [0.1, 0, 0, 0, 0, 0.2])
    task.reset_target()  # no pose target: the current pose is latched and held
    assert np.all(task.feedforward() == 0.0)
    q1 = np.full(7, 0.05)
    panda.update(q1)
    np.testing.assert_allclose(task.error(panda), np.zeros(6), atol=1e-15)
    assert task.target_position is not None
    panda.update(np.zeros(7))
    assert np.linalg.norm(task.error(panda)) > 1e-3  # moved away: servoed back
    task.set_target(twist=[0.0] * 6)  # streaming again: latched pose dropped
    assert task.target_position is None and np.all(task.error(panda) == 0.0)
    task.set_target(position=[0.3, 0.0, 0.4], quaternion=[0, 0, 0, 2.0])
    task.reset_target()  # a pose target that was set is kept
    np.testing.assert_allclose(task.target_position, [0.3, 0.0, 0.4])
    np.testing.assert_allclose(task.target_rotation, np.eye(3))
    with pytest.raises(InputError):
        task.set_target(twist=[1.0, 2.0])
    with pytest.raises(InputError):
        task.set_target(quaternion=[0.0, 0.0, 0.0, 0.0])


def test_set_checked_target_applies_what_set_target_applies(panda):
    """The node's entry (values checked at decode by ``Target.validate``): the same effect as
    ``set_target`` for valid values, and a value the task itself refuses still raises."""
    panda.update(np.zeros(7))
    fields = {"position": np.array([0.3, 0.0, 0.4]), "quaternion": np.array([0.0, 0, 0, 2.0]),
              "twist": np.array([0.1, 0, 0, 0, 0, 0.2])}
    checked, plain = FrameTask("f", panda), FrameTask("f", panda)
    checked.set_checked_target(fields)
    plain.set_target(**fields)
    np.testing.assert_array_equal(checked.target_position, plain.target_position)
    np.testing.assert_array_equal(checked.target_rotation, plain.target_rotation)
    np.testing.assert_array_equal(checked.feedforward(), plain.feedforward())
    with pytest.raises(InputError, match="quaternion"):
        checked.set_checked_target({"quaternion": np.zeros(4)})


def test_point_targets_and_offset(panda):
    panda.update(np.zeros(7))
    task = PointTask("p", panda, frame="panda_link7", offset=[0.0, 0.0, 0.1], axes=["z"],
                     velocity=[0.0, 0.0, -0.1])
    rot, pos = panda.frame_placement("panda_link7")
    np.testing.assert_allclose(task.position(panda), pos + rot @ [0, 0, 0.1])
    np.testing.assert_allclose(task.feedforward(), [-0.1])
    task.reset_target()
    assert task.feedforward()[0] == 0.0 and task.error(panda)[0] == 0.0
    panda.update(np.full(7, 0.2))
    assert task.error(panda)[0] != 0.0  # holds the latched position
    task.set_target(velocity=[0.05])
    assert task.target_position is None


@pytest.mark.parametrize("drop", ["reset_target", "hold"])
@pytest.mark.parametrize("cls", [PointTask, FrameTask])
def test_a_position_target_set_while_a_latch_is_pending_is_kept(panda, cls, drop):
    """reset_target / hold latch the current position at the next evaluation, unless a target
    arrives before it: that target is kept (PointTask used to overwrite it)."""
    panda.update(np.zeros(7))
    task = cls("t", panda)
    getattr(task, drop)()
    task.set_target(position=[0.4, 0.1, 0.5])
    task.error(panda)
    np.testing.assert_array_equal(task.target_position, [0.4, 0.1, 0.5])
    task.set_target(**{next(iter(task.target_fields)): np.zeros(task.dim)})
    np.testing.assert_array_equal(task.target_position, [0.4, 0.1, 0.5])  # set, not latched


# --------------------------------------------------------------------------- joint tasks
def test_posture_latches_the_first_configuration_and_takes_targets(planar_arm):
    robot = planar_arm(3)
    task = PostureTask("post", robot, joints=[3, 1], gain=2.0)
    robot.update([0.1, 0.2, 0.3])
    np.testing.assert_array_equal(task.error(robot), [0.0, 0.0])
    robot.update([0.0, 0.0, 0.0])
    np.testing.assert_allclose(task.bounds(robot)[0], [0.6, 0.2])
    np.testing.assert_array_equal(task.jacobian(robot), [[0, 0, 1], [1, 0, 0]])
    task.set_target(position=[1.0, -1.0], velocity=[0.5, 0.5])
    np.testing.assert_allclose(task.bounds(robot)[0], [2.5, -1.5])
    task.reset_target()
    np.testing.assert_allclose(task.bounds(robot)[0], [2.0, -2.0])


def test_joint_centering_reads_limits_at_evaluation(planar_arm):
    robot = planar_arm(2, position_limits=[[-1.0, 2.0], [-1.0, 1.0]])
    task = JointCenteringTask("c", robot, gain=1.0)
    robot.update([0.0, 0.5])
    np.testing.assert_allclose(task.error(robot), [0.5, -0.5])
    robot.upper_position_limits = np.array([3.0, 1.0])
    np.testing.assert_allclose(task.error(robot), [1.0, -0.5])
    with pytest.raises(InputError) as err:
        JointCenteringTask("c", planar_arm(2))  # no finite limits at all
    assert err.value.what == "joints"


def test_inequality_tasks_are_velocity_dampers(planar_arm):
    robot = planar_arm(2)
    robot.update([0.0, 0.0])  # ee at (2, 0)
    side = PlaneSideTask("wall", robot, normal=[-1.0, 0.0, 0.0], origin=[2.5, 0.0, 0.0],
                         margin=0.1, gain=2.0)
    assert side.kind == "inequality" and side.distance(robot) == pytest.approx(0.5)
    lo, up = side.bounds(robot)
    assert lo[0] == pytest.approx(-2.0 * (0.5 - 0.1)) and up[0] == np.inf
    np.testing.assert_allclose(side.jacobian(robot), [[0.0, 0.0]], atol=1e-15)
    rng = JointRangeTask("range", robot, joints=["joint2"], lower=-0.5, upper=0.5, gain=3.0)
    robot.update([0.0, 0.7])  # beyond the upper end: may only move back
    lo, up = rng.bounds(robot)
    assert up[0] == pytest.approx(-0.6) and lo[0] == pytest.approx(-3.6)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("ttype, params, what", [
    ("frame", {"gain": -1.0}, "gain"),
    ("frame", {"axes": ["x", "q"]}, "axes[1]"),
    ("frame", {"axes": ["x", "x"]}, "axes"),
    ("frame", {"axes": []}, "axes"),
    ("frame", {"target_position": [0.0, 1.0]}, "target_position"),
    ("frame", {"target_orientation": [0.0, 0.0, 0.0, 0.0]}, "target_orientation"),
    ("frame", {"axes": ["x", "y"], "twist": [1.0, 2.0, 3.0]}, "twist"),
    ("point", {"offset": [0.0, float("nan"), 0.0]}, "offset"),
    ("point", {"axes": ["rx"]}, "axes[0]"),
    ("implicit", {"shape": "torus"}, "shape"),
    ("implicit", {"shape": "sphere"}, "radius"),
    ("implicit", {"shape": "sphere", "radius": 1.0, "radius_squared": 1.0}, "radius"),
    ("implicit", {"shape": "circle", "radius": -1.0}, "radius"),
    ("implicit", {"shape": "plane", "normal": [0.0, 0.0, 0.0]}, "normal"),
    ("implicit", {"shape": "plane", "radius": 1.0}, "radius"),
    ("implicit", {"shape": "sphere", "radius": 1.0, "planar": True}, "planar"),
    ("posture", {"joints": [0]}, "joints[0]"),
    ("posture", {"joints": [1, 1]}, "joints"),
    ("posture", {"target": [0.0, 1.0]}, "target"),
    ("plane_side", {"normal": [0.0, 0.0]}, "normal"),
    ("plane_side", {"normal": [0, 0, 1], "margin": "big"}, "margin"),
    ("joint_range", {"lower": 1.0, "upper": 0.0}, "lower"),
    ("joint_range", {"lower": -1.0, "upper": 1.0, "gain": 0.0}, "gain"),
    ("joint_centering", {"joints": "joint1"}, "joints"),
])
def test_bad_parameters_raise_input_error_naming_the_parameter(planar_arm, ttype, params, what):
    robot = planar_arm(3, position_limits=[[-1.0, 1.0]] * 3)
    with pytest.raises(InputError) as err:
        TASK_TYPES[ttype]("t", robot, **params)
    assert err.value.what == what


@pytest.mark.parametrize("ttype, params, kind", [
    ("frame", {"frame": "hand"}, "frame"),
    ("point", {"frame": "link9"}, "frame"),
    ("posture", {"joints": ["joint1", "elbow"]}, "joint"),
])
def test_unknown_names_list_the_known_ones(planar_arm, ttype, params, kind):
    robot = planar_arm(3)
    with pytest.raises(UnknownNameError) as err:
        TASK_TYPES[ttype]("t", robot, **params)
    assert err.value.kind == kind and len(err.value.known) > 0


def test_task_type_lookup_names_the_known_types():
    assert task_type("frame") is FrameTask
    with pytest.raises(UnknownNameError) as err:
        task_type("frmae")
    assert "frame" in err.value.known


_YAML_DEFAULTS = (type(None), bool, int, float, str, tuple, list)


@pytest.mark.parametrize("ttype", sorted(TASK_TYPES))
def test_constructors_take_name_robot_then_keyword_only_yaml_params(ttype):
    cls = TASK_TYPES[ttype]
    params = list(inspect.signature(cls).parameters.values())
    assert [p.name for p in params[:2]] == ["name", "robot"]
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in params[2:])
    for p in params[2:]:
        assert p.default is inspect.Parameter.empty or isinstance(p.default, _YAML_DEFAULTS)
    assert cls.kind in ("equality", "inequality")
