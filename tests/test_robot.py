"""Robot: validation, cached kinematics, Jacobians against finite differences, limits, errors."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.dh import DHJoint
from controller.errors import InputError, ModelError, RedctlError, UnknownNameError
from controller.robot import Robot

H = 1e-6


def spatial_table(rows):
    return [DHJoint(al, a, d, th, "prismatic" if pr else "revolute") for al, a, d, th, pr in rows]


_ROWS = st.lists(st.tuples(st.floats(-3, 3), st.floats(-1, 1), st.floats(-1, 1),
                           st.floats(-3, 3), st.booleans()), min_size=1, max_size=7)


@settings(derandomize=True, deadline=None, max_examples=30)
@given(_ROWS, st.integers(0, 2 ** 32 - 1))
def test_dh_frame_jacobians_match_finite_differences(fd_frame_jacobian, rows, seed):
    robot = Robot.from_dh(spatial_table(rows))
    q = robot.random_configuration(np.random.default_rng(seed))
    robot.update(q)
    for frame in ("ee", f"link{max(1, len(rows) // 2)}"):
        robot.update(q)
        jac = robot.frame_jacobian(frame)
        np.testing.assert_allclose(jac, fd_frame_jacobian(robot, frame, q), atol=1e-6)


@settings(derandomize=True, deadline=None, max_examples=30)
@given(_ROWS, st.integers(0, 2 ** 32 - 1),
       st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)))
def test_point_jacobian_matches_finite_differences(rows, seed, point):
    robot = Robot.from_dh(spatial_table(rows))
    q = robot.random_configuration(np.random.default_rng(seed))
    robot.update(q)
    jac = robot.point_jacobian("ee", point)
    fd = np.zeros((3, robot.n))
    for i in range(robot.n):
        dq = np.zeros(robot.n)
        dq[i] = H
        robot.update(q + dq)
        p_p = robot.point_position("ee", point)
        robot.update(q - dq)
        fd[:, i] = (p_p - robot.point_position("ee", point)) / (2 * H)
    np.testing.assert_allclose(jac, fd, atol=1e-6)


def test_point_position_uses_frame_coordinates(planar_arm):
    robot = planar_arm(2, 1.0)
    robot.update([np.pi / 2, 0.0])
    # x of the ee frame points along the arm (+y world): a point 0.5 further out
    np.testing.assert_allclose(robot.point_position("ee", [0.5, 0, 0]), [0, 2.5, 0], atol=1e-12)
    np.testing.assert_allclose(robot.point_jacobian("ee", [0.5, 0, 0])[:2],
                               [[-2.5, -1.5], [0, 0]], atol=1e-12)


def test_update_caches_and_queries_do_not_recompute(planar_arm):
    robot = planar_arm(3)
    q = np.array([0.1, 0.2, 0.3])
    robot.update(q)
    q[:] = 9.0  # caller's array may change afterwards
    np.testing.assert_allclose(robot.q, [0.1, 0.2, 0.3])
    j1 = robot.frame_jacobian("ee")
    b = robot.inertia(np.array([1.0, 2.0, 3.0]))  # other q: must not disturb cached kinematics
    assert b.shape == (3, 3)
    np.testing.assert_array_equal(robot.frame_jacobian("ee"), j1)
    j1[:] = 0.0  # returned arrays are the caller's
    assert np.any(robot.frame_jacobian("ee") != 0.0)
    _rot, pos = robot.frame_placement("ee")
    pos[:] = 100.0
    assert robot.frame_placement("ee")[1][0] < 10.0


def test_inertia_is_symmetric_positive_definite(panda):
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = panda.random_configuration(rng)
        b = panda.inertia(q)
        np.testing.assert_array_equal(b, b.T)
        assert np.linalg.eigvalsh(b).min() > 0.0
        # pinocchio's kinetic energy agrees: T = 1/2 v^T B v
        v = rng.normal(size=panda.n)
        data = panda.model.createData()
        assert pin.computeKineticEnergy(panda.model, data, q, v) == pytest.approx(
            0.5 * v @ b @ v, rel=1e-10)


@pytest.mark.parametrize(
    "q, needle",
    [(np.zeros(2), "q: expected length 3, got shape (2,)"),
     (np.zeros((3, 1)), "q: expected length 3, got shape (3, 1)"),
     ([0.0, np.nan, 0.0], "q: expected finite values, got nan at index 1"),
     ([0.0, 0.0, np.inf], "q: expected finite values, got inf at index 2")],
)
def test_update_rejects_bad_q(planar_arm, q, needle):
    robot = planar_arm(3)
    robot.update([0.1, 0.2, 0.3])
    with pytest.raises(InputError) as info:
        robot.update(q)
    assert needle in str(info.value) and info.value.what == "q"
    np.testing.assert_allclose(robot.q, [0.1, 0.2, 0.3])  # a rejected q changes nothing


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_huge_finite_q_is_accepted(planar_arm):
    robot = planar_arm(2)
    robot.update([1e200, 1e200])  # q @ q overflows; the exact check must still accept it
    np.testing.assert_array_equal(robot.q, [1e200, 1e200])


def test_one_joint_robot_has_2d_jacobians():
    robot = Robot.from_dh([DHJoint(0, 1, 0)])
    robot.update([0.0])
    assert robot.frame_jacobian("ee").shape == (6, 1)
    np.testing.assert_allclose(robot.point_jacobian("ee", [1, 0, 0]), [[0], [2], [0]])


def test_inertia_rejects_bad_q(planar_arm):
    with pytest.raises(InputError, match="q: expected length 2"):
        planar_arm(2).inertia([0.0, np.nan])


def test_unknown_frame_lists_known_frames(planar_arm):
    robot = planar_arm(2)
    for call in (robot.frame_jacobian, robot.frame_placement, robot.point_jacobian,
                 robot.point_position, robot.frame_id):
        with pytest.raises(UnknownNameError) as info:
            call("hand")
        assert info.value.kind == "frame" and info.value.name == "hand"
        assert "ee" in info.value.known and "link2" in str(info.value)
        assert isinstance(info.value, RedctlError)


def test_unknown_ee_frame_at_construction():
    with pytest.raises(UnknownNameError, match="unknown frame 'tip'"):
        Robot.from_dh([DHJoint(0, 1, 0)], ee_frame="tip")


def test_dh_limits_default_inf_and_override(planar_arm):
    robot = planar_arm(2)
    assert np.all(np.isinf(robot.velocity_limits)) and np.all(np.isinf(robot.acceleration_limits))
    assert np.all(robot.lower_position_limits == -np.inf)
    robot = planar_arm(2, velocity_limits=[1.0, 2.0], acceleration_limits=5.0,
                       position_limits=[[-1, 1], [-2, 0.5]])
    np.testing.assert_array_equal(robot.velocity_limits, [1.0, 2.0])
    np.testing.assert_array_equal(robot.acceleration_limits, [5.0, 5.0])
    np.testing.assert_array_equal(robot.lower_position_limits, [-1, -2])
    np.testing.assert_array_equal(robot.upper_position_limits, [1, 0.5])
    assert robot.default_frame == "ee" and robot.joint_names == ["joint1", "joint2"]


@pytest.mark.parametrize(
    "kwargs, needle",
    [({"velocity_limits": [1.0]}, "velocity_limits: expected a number or shape (2,)"),
     ({"velocity_limits": [1.0, 0.0]}, "velocity_limits: expected values > 0"),
     ({"acceleration_limits": -1.0}, "acceleration_limits: expected values > 0"),
     ({"position_limits": [-1, 1]}, "position_limits: expected shape (2, 2)"),
     ({"position_limits": [[1, -1], [0, 1]]}, "position_limits: expected lower <= upper")],
)
def test_bad_limits(planar_arm, kwargs, needle):
    with pytest.raises(InputError) as info:
        planar_arm(2, **kwargs)
    assert needle in str(info.value)


def test_urdf_limits_and_overrides(panda):
    assert panda.n == 7
    np.testing.assert_allclose(panda.velocity_limits, [2.175] * 4 + [2.61] * 3)
    assert panda.upper_position_limits[3] == pytest.approx(-0.0698)
    assert np.all(np.isinf(panda.acceleration_limits))
    fast = Robot.from_example_robot_data("panda", velocity_limits=1.0, acceleration_limits=10.0)
    np.testing.assert_array_equal(fast.velocity_limits, np.ones(7))
    np.testing.assert_array_equal(fast.acceleration_limits, np.full(7, 10.0))


def test_initial_q_is_within_limits(panda):
    assert np.all(panda.q >= panda.lower_position_limits)
    assert np.all(panda.q <= panda.upper_position_limits)


def test_random_configuration_within_limits(panda, planar_arm):
    rng = np.random.default_rng(0)
    qs = np.array([panda.random_configuration(rng) for _ in range(200)])
    assert np.all(qs >= panda.lower_position_limits) and np.all(qs <= panda.upper_position_limits)
    arm = Robot.from_dh([DHJoint(0, 1, 0), DHJoint(0, 0, 0, type="prismatic")])
    qs = np.array([arm.random_configuration(rng) for _ in range(200)])
    assert np.abs(qs[:, 0]).max() <= np.pi and np.abs(qs[:, 1]).max() <= 1.0
    assert np.ptp(qs[:, 0]) > 3.0  # really spread over the range


def test_urdf_missing_file(tmp_path):
    path = tmp_path / "nope.urdf"
    with pytest.raises(ModelError) as info:
        Robot.from_urdf(path)
    assert str(path) in str(info.value) and "not found" in str(info.value)
    assert info.value.source == str(path)


def test_urdf_that_does_not_parse(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(ModelError) as info:
        Robot.from_urdf(path)
    assert str(path) in str(info.value) and "does not parse" in str(info.value)


def test_urdf_with_continuous_joint_is_refused(tmp_path):
    path = tmp_path / "cont.urdf"
    path.write_text(
        "<robot name='c'><link name='a'/><link name='b'/>"
        "<joint name='spin' type='continuous'><parent link='a'/><child link='b'/>"
        "<axis xyz='0 0 1'/></joint></robot>")
    with pytest.raises(ModelError, match="joint 'spin'.*only 1-DoF"):
        Robot.from_urdf(path)


def test_urdf_lock_at_given_value(tmp_path):
    path = tmp_path / "rr.urdf"
    joint = ("<joint name='{n}' type='revolute'><parent link='{p}'/><child link='{c}'/>"
             "<origin xyz='{x} 0 0'/><axis xyz='0 0 1'/>"
             "<limit lower='-3' upper='3' velocity='2' effort='1'/></joint>")
    path.write_text("<robot name='rr'><link name='l0'/><link name='l1'/><link name='l2'/>"
                    + joint.format(n="j1", p="l0", c="l1", x=0)
                    + joint.format(n="j2", p="l1", c="l2", x=1) + "</robot>")
    full = Robot.from_urdf(path)
    assert full.n == 2 and full.default_frame == "l2" and full.name == "rr"
    locked = Robot.from_urdf(path, locked_joints={"j1": np.pi / 2}, ee_frame="l2")
    assert locked.n == 1 and locked.joint_names == ["j2"]
    np.testing.assert_allclose(locked.frame_placement("l2")[1], [0, 1, 0], atol=1e-12)
    with pytest.raises(UnknownNameError, match="unknown joint 'j3'; known: j1, j2"):
        Robot.from_urdf(path, locked_joints=["j3"])
