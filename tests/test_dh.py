"""DH tables -> pinocchio models: validation, frames, and the seed's planar closed forms."""

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.dh import DHJoint, as_dh_joints, build_dh_model, dh_transform
from controller.errors import ModelError, RedctlError
from controller.robot import Robot


def _sums(q: np.ndarray, l: float) -> tuple[np.ndarray, np.ndarray]:
    """Seed (11)/(12): J = [-l(s1+s12+..), -l(s12+..), ..; l(c1+c12+..), l(c12+..), ..]."""
    phi = np.cumsum(q)
    s, c = np.sin(phi), np.cos(phi)
    # column i sums the terms of joints i..n
    return -l * np.cumsum(s[::-1])[::-1], l * np.cumsum(c[::-1])[::-1]


@pytest.mark.parametrize("n", [2, 3, 4])
def test_planar_ee_jacobian_matches_seed_closed_form(planar_arm, n):
    l = 0.7
    robot = planar_arm(n, l)
    rng = np.random.default_rng(100 + n)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, n)
        robot.update(q)
        jac = robot.frame_jacobian("ee")
        row_x, row_y = _sums(q, l)
        np.testing.assert_allclose(jac[0], row_x, atol=1e-12)
        np.testing.assert_allclose(jac[1], row_y, atol=1e-12)
        np.testing.assert_allclose(jac[2], 0.0, atol=1e-12)
        np.testing.assert_allclose(jac[5], 1.0, atol=1e-12)  # w_z = sum of qdots
        phi = np.cumsum(q)
        np.testing.assert_allclose(robot.point_position("ee")[:2],
                                   [l * np.cos(phi).sum(), l * np.sin(phi).sum()], atol=1e-12)


def test_link2_endpoint_matches_seed_eq13(planar_arm):
    robot = planar_arm(3, 1.0)
    rng = np.random.default_rng(13)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 3)
        robot.update(q)
        s1, c1 = np.sin(q[0]), np.cos(q[0])
        s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
        expected = np.array([[-(s1 + s12), -s12, 0.0], [c1 + c12, c12, 0.0]])
        np.testing.assert_allclose(robot.point_jacobian("link2")[:2], expected, atol=1e-12)
        np.testing.assert_allclose(robot.point_position("link2")[:2], [c1 + c12, s1 + s12],
                                   atol=1e-12)


def test_seed_ex4_golden_jacobian_and_circle(planar_arm):
    robot = planar_arm(3, 1.0)
    robot.update([np.pi / 2, np.pi / 3, -2 * np.pi / 3])
    np.testing.assert_allclose(robot.frame_jacobian("ee")[:2],
                               [[-2.0, -1.0, -0.5], [0.0, 0.0, np.sqrt(3) / 2]], atol=1e-12)
    x2, y2, _ = robot.point_position("link2")
    assert x2 ** 2 + (y2 - 1.5) ** 2 == pytest.approx(0.75, abs=1e-12)  # seed (8)


def test_seed_ex3_golden_jacobian_stretched(planar_arm):
    robot = planar_arm(4, 0.5)
    robot.update(np.zeros(4))
    np.testing.assert_allclose(robot.frame_jacobian("ee")[:2],
                               [[0, 0, 0, 0], [2.0, 1.5, 1.0, 0.5]], atol=1e-12)


def test_elbow_rotations_match_seed():
    table = [{"alpha": math.pi / 2, "a": 0, "d": 0.4}, {"alpha": 0, "a": 0.5, "d": 0},
             {"alpha": 0, "a": 0.3, "d": 0}]
    robot = Robot.from_dh(table)
    q = np.array([0.3, -0.7, 1.1])
    robot.update(q)
    c1, s1 = np.cos(q[0]), np.sin(q[0])
    r01 = np.array([[c1, 0, s1], [s1, 0, -c1], [0, 1, 0]])
    np.testing.assert_allclose(robot.frame_placement("link1")[0], r01, atol=1e-12)
    np.testing.assert_allclose(robot.frame_placement("link1")[1], [0, 0, 0.4], atol=1e-12)
    r1, _ = robot.frame_placement("link1")
    r2, _ = robot.frame_placement("link2")
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    np.testing.assert_allclose(r1.T @ r2, [[c2, -s2, 0], [s2, c2, 0], [0, 0, 1]], atol=1e-12)


def _dh_matrix(alpha, a, d, theta):
    ct, st_, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st_ * ca, st_ * sa, a * ct], [st_, ct * ca, -ct * sa, a * st_],
                     [0, sa, ca, d], [0, 0, 0, 1]])


@settings(derandomize=True, deadline=None, max_examples=40)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-1, 1), st.floats(-1, 1),
                          st.floats(-3, 3), st.booleans(), st.floats(-2, 2)),
                min_size=1, max_size=6))
def test_frames_are_products_of_dh_matrices(rows):
    """Frame k = A_1(q_1) ... A_k(q_k), with q added to theta (revolute) or d (prismatic)."""
    table = [DHJoint(al, a, d, th, "prismatic" if pr else "revolute")
             for al, a, d, th, pr, _ in rows]
    q = np.array([r[5] for r in rows])
    robot = Robot.from_dh(table)
    robot.update(q)
    t = np.eye(4)
    for k, (al, a, d, th, pr, qk) in enumerate(rows, start=1):
        t = t @ (_dh_matrix(al, a, d + qk, th) if pr else _dh_matrix(al, a, d, th + qk))
        rot, pos = robot.frame_placement(f"link{k}")
        np.testing.assert_allclose(rot, t[:3, :3], atol=1e-10)
        np.testing.assert_allclose(pos, t[:3, 3], atol=1e-10)
    np.testing.assert_allclose(robot.frame_placement("ee")[1], t[:3, 3], atol=1e-10)
    np.testing.assert_allclose(robot.frame_placement("base")[1], 0.0)


def test_dh_transform_is_rz_tz_tx_rx():
    j = DHJoint(alpha=0.4, a=0.3, d=0.2, theta=-0.9)
    np.testing.assert_allclose(dh_transform(j).homogeneous, _dh_matrix(0.4, 0.3, 0.2, -0.9),
                               atol=1e-14)


def test_model_names_and_joint_types():
    model = build_dh_model([DHJoint(0, 1, 0), DHJoint(0, 0, 0, type="prismatic")], name="rp")
    assert model.name == "rp" and model.nq == model.nv == 2
    assert [model.joints[i].shortname() for i in (1, 2)] == ["JointModelRZ", "JointModelPZ"]
    names = [f.name for f in model.frames]
    for frame in ("base", "link1", "link2", "ee", "joint1", "joint2"):
        assert frame in names


def test_link_inertia_is_expressed_in_dh_frame():
    """A point mass at com (l, 0, 0) of frame 1 of a 1R arm has B = m l^2 + Izz."""
    table = [{"alpha": 0, "a": 0.0, "d": 0, "mass": 2.0, "com": [0.5, 0, 0],
              "inertia": [0.1, 0.2, 0.3]}]
    robot = Robot.from_dh(table)
    assert robot.inertia(np.array([0.7]))[0, 0] == pytest.approx(2.0 * 0.25 + 0.3, abs=1e-12)
    # alpha = pi/2 swaps which link axis the joint axis is: joint axis z0 = y1
    table[0]["alpha"] = math.pi / 2
    robot = Robot.from_dh(table)
    assert robot.inertia()[0, 0] == pytest.approx(2.0 * 0.25 + 0.2, abs=1e-12)


def test_strings_with_pi_are_numbers():
    j = DHJoint.from_mapping({"alpha": "pi/2", "a": "0.5", "d": "-pi*0.25 + 1"})
    assert j.alpha == pytest.approx(math.pi / 2)
    assert j.a == 0.5 and j.d == pytest.approx(1 - math.pi / 4)


@pytest.mark.parametrize(
    "row, needle",
    [
        ({"a": 1, "d": 0}, "joints[1].alpha: missing field"),
        ({"alpha": "abc", "a": 1, "d": 0}, "joints[1].alpha: expected a number, got 'abc'"),
        ({"alpha": 0, "a": None, "d": 0}, "joints[1].a: expected a number, got None"),
        ({"alpha": 0, "a": True, "d": 0}, "joints[1].a: expected a number, got True"),
        ({"alpha": 0, "a": 1, "d": float("nan")}, "joints[1].d: expected a finite number"),
        ({"alpha": 0, "a": 1, "d": 0, "type": "spherical"}, "joints[1].type: expected 'revolute'"),
        ({"alpha": 0, "a": 1, "d": 0, "lenght": 2}, "joints[1].lenght: unknown field"),
        ({"alpha": 0, "a": 1, "d": 0, "mass": -1}, "joints[1].mass: expected a number >= 0"),
        ({"alpha": 0, "a": 1, "d": 0, "com": [0, 0, 0]}, "joints[1].mass: required when com"),
        ({"alpha": 0, "a": 1, "d": 0, "mass": 1, "com": [0, 0]}, "joints[1].com: expected 3"),
        ({"alpha": 0, "a": 1, "d": 0, "mass": 1, "com": [0, "x", 0]}, "joints[1].com[1]"),
        ({"alpha": 0, "a": 1, "d": 0, "mass": 1, "inertia": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]},
         "joints[1].inertia: expected a symmetric"),
        ({"alpha": 0, "a": 1, "d": 0, "mass": 1, "inertia": [1, -2, 1]},
         "joints[1].inertia: expected a positive semi-definite"),
    ],
)
def test_bad_rows_name_row_and_field(row, needle):
    good = {"alpha": 0, "a": 1, "d": 0}
    with pytest.raises(ModelError) as info:
        build_dh_model([good, row])
    assert needle in str(info.value)
    assert isinstance(info.value, RedctlError)
    assert info.value.field is not None and info.value.field.startswith("joints[1]")


@pytest.mark.parametrize("table, needle", [([], "empty"), ("abc", "sequence"),
                                           ([1.0], "joints[0]: expected a DHJoint")])
def test_bad_tables(table, needle):
    with pytest.raises(ModelError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        as_dh_joints(table)


def test_direct_construction_is_validated():
    with pytest.raises(ModelError, match="DHJoint.a: expected a number"):
        DHJoint(alpha=0, a="x", d=0)
    j = DHJoint(0, 1, 0, mass=1.0)
    assert j.com == (0.0, 0.0, 0.0) and np.all(j.inertia_matrix == 0)
    assert DHJoint(0, 1, 0) == DHJoint(0.0, 1.0, 0.0)  # comparable, hashable
    assert hash(DHJoint(0, 1, 0, mass=1, inertia=[1, 2, 3]))


def test_massless_dh_robot_has_zero_inertia(planar_arm):
    robot = planar_arm(2)
    np.testing.assert_array_equal(robot.inertia(), np.zeros((2, 2)))
    assert isinstance(pin.crba(robot.model, robot.model.createData(), np.zeros(2)), np.ndarray)
