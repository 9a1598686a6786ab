"""example-robot-data lookup: every listed robot loads offline; Panda/UR5 Jacobians are right."""

import numpy as np
import pytest

from controller import models
from controller.errors import RedctlError, UnknownNameError
from controller.robot import Robot

EXPECTED_DOF = {"panda": 7, "ur3": 6, "ur5": 6, "ur10": 6, "xarm7": 7, "so101": 5, "z1": 6}


def test_data_root_is_installed_share_dir():
    root = models.data_root()
    assert (root / "robots" / "panda_description").is_dir()
    assert root.parts[-3:] == ("cmeel.prefix", "share", "example-robot-data")


def test_table_and_expectations_agree():
    assert set(models.KNOWN_MODELS) == set(EXPECTED_DOF)


@pytest.mark.parametrize("name", sorted(EXPECTED_DOF))
def test_every_known_model_loads(name):
    robot = Robot.from_example_robot_data(name)
    spec = models.model_spec(name)
    assert robot.n == EXPECTED_DOF[name] == robot.model.nq == robot.model.nv
    assert robot.name == name and robot.default_frame == spec.ee_frame
    assert not set(spec.locked_joints) & set(robot.joint_names)
    assert np.all(np.isfinite(robot.velocity_limits)) and np.all(robot.velocity_limits > 0)
    q = robot.random_configuration(np.random.default_rng(1))
    robot.update(q)
    assert robot.frame_jacobian(robot.default_frame).shape == (6, robot.n)


def test_panda_fingers_locked_by_default_and_unlockable(panda):
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert panda.default_frame == "panda_hand_tcp"
    full = Robot.from_example_robot_data("panda", locked_joints=(), ee_frame="panda_hand")
    assert full.n == 9 and full.default_frame == "panda_hand"


def test_panda_tcp_is_below_the_hand(panda):
    """The TCP sits 0.1034 m along the hand's z axis (Franka's flange-to-TCP offset)."""
    panda.update(panda.random_configuration(np.random.default_rng(2)))
    r_hand, p_hand = panda.frame_placement("panda_hand")
    _, p_tcp = panda.frame_placement("panda_hand_tcp")
    np.testing.assert_allclose(r_hand.T @ (p_tcp - p_hand), [0, 0, 0.1034], atol=1e-9)


@pytest.mark.parametrize("fixture, frames", [("panda", ["panda_hand_tcp", "panda_link4"]),
                                             ("ur5", ["tool0", "forearm_link"])])
def test_frame_jacobians_match_finite_differences(request, fixture, frames, fd_frame_jacobian):
    robot = request.getfixturevalue(fixture)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = robot.random_configuration(rng)
        for frame in frames:
            robot.update(q)
            jac = robot.frame_jacobian(frame)
            np.testing.assert_allclose(jac, fd_frame_jacobian(robot, frame, q), atol=1e-6)


def test_unknown_name_lists_known_names():
    with pytest.raises(UnknownNameError) as info:
        Robot.from_example_robot_data("pandas")
    err = info.value
    assert isinstance(err, RedctlError) and err.name == "pandas"
    assert "panda" in err.known and "ur5" in err.known
    assert "unknown example-robot-data model 'pandas'; known:" in str(err)
    assert "ur5" in str(err)
