"""Seed Ex. 3 and Ex. 4 at matrix level: golden values of the classic methods (4 decimals, as printed).

The Jacobians are computed here from the planar kinematics of the exercises, not typed in.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from controller import Box, Level
from controller.linalg import rank
from controller.methods import get_method

GOLD = {"atol": 5e-5, "rtol": 0.0}  # the seed prints 4 decimals


def planar_jacobian(q, link):
    """(2, n) end-point Jacobian of a planar nR arm with equal links [m per rad]."""
    angles = np.cumsum(q)
    s, c = np.sin(angles), np.cos(angles)
    return link * np.array([-np.cumsum(s[::-1])[::-1], np.cumsum(c[::-1])[::-1]])


def circle_jacobian(q):
    """Ex. 4 auxiliary task: p2 (end of link 2) stays on x^2 + (y - 1.5)^2 = 0.75; (1, 3) row."""
    x2 = np.cos(q[0]) + np.cos(q[0] + q[1])
    y2 = np.sin(q[0]) + np.sin(q[0] + q[1])
    J2 = np.hstack((planar_jacobian(q[:2], 1.0), np.zeros((2, 1))))
    return (2.0 * np.array([x2, y2 - 1.5]) @ J2).reshape(1, 3)


def circle_residual(q):
    x2 = np.cos(q[0]) + np.cos(q[0] + q[1])
    y2 = np.sin(q[0]) + np.sin(q[0] + q[1])
    return x2**2 + (y2 - 1.5) ** 2 - 0.75


Q0 = np.array([np.pi / 2, np.pi / 3, -2 * np.pi / 3])
V4 = np.array([1.0, -np.sqrt(3.0)])


def grad_H(q):
    """H = sin^2 q2 + sin^2 q3 -> (0, sin 2 q2, sin 2 q3)."""
    return np.array([0.0, 2 * np.sin(q[1]) * np.cos(q[1]), 2 * np.sin(q[2]) * np.cos(q[2])])


# ---------------------------------------------------------------------------------- Ex. 3
def test_ex3_pinv_leaves_the_box():
    J = planar_jacobian(np.zeros(4), 0.5)
    np.testing.assert_allclose(J, [[0, 0, 0, 0], [2, 1.5, 1, 0.5]], atol=1e-15)
    box = Box.symmetric([4.0, 2.0, 1.0, 1.0])
    levels = [Level(J, [0.0, 10.0], name="ee")]
    sol = get_method("pinv")(levels, box)
    np.testing.assert_allclose(sol.qdot, [2.6667, 2.0000, 1.3333, 0.6667], **GOLD)
    assert sol.status == "box_violated"
    assert sol.info["box_violation"] == pytest.approx(1.3333 - 1.0, abs=5e-5)  # joint 3
    assert sol.residuals == [pytest.approx(0.0, abs=1e-12)]  # v is in the range of J
    assert sol.info["rank"] == 1
    # one level: task priority is the pseudoinverse; augmentation flags the rank-1 Jacobian
    tp = get_method("task_priority")(levels, box)
    np.testing.assert_allclose(tp.qdot, sol.qdot, atol=1e-12)
    assert tp.status == "box_violated"
    aug = get_method("augmented")(levels, box)
    np.testing.assert_allclose(aug.qdot, sol.qdot, atol=1e-12)
    assert aug.ranks == (1, 1) and aug.status == "singular"


# ---------------------------------------------------------------------------------- Ex. 4
def test_ex4_reduced_gradient_picks_minor_q1_q3():
    J = planar_jacobian(Q0, 1.0)
    np.testing.assert_allclose(J, [[-2, -1, -0.5], [0, 0, np.sqrt(3) / 2]], atol=1e-15)
    g = grad_H(Q0)
    np.testing.assert_allclose(g, [0.0, 0.8660, 0.8660], **GOLD)
    sol = get_method("reduced_gradient")([Level(J, V4, name="ee")], Box.unbounded(3), gradient=g)
    dets = sol.info["determinants"]  # key: kept columns (0-based, in order)
    assert dets[(1, 2)] == pytest.approx(-0.8660, abs=5e-5)  # det J_{-1}
    assert dets[(0, 2)] == pytest.approx(-1.7321, abs=5e-5)  # det J_{-2}
    assert dets[(0, 1)] == pytest.approx(0.0, abs=1e-12)  # det J_{-3}: singular
    assert sol.info["minor"] == (0, 2) and sol.info["free"] == (1,)  # q_a = (q1, q3), q_b = q2
    np.testing.assert_allclose(sol.info["reduced_gradient"], [0.8660], **GOLD)
    np.testing.assert_allclose(sol.qdot, [-0.4330, 0.8660, -2.0000], **GOLD)
    assert sol.status == "ok"


def test_ex4_augmented_with_the_circle_task_at_q0():
    assert circle_residual(Q0) == pytest.approx(0.0, abs=1e-12)  # p2 already on the circle
    Ja = circle_jacobian(Q0)
    c1, c12, s2 = np.cos(Q0[0]), np.cos(Q0[0] + Q0[1]), np.sin(Q0[1])
    np.testing.assert_allclose(Ja, [[-3 * (c1 + c12), -2 * s2 - 3 * c12, 0.0]], atol=1e-12)  # (14)
    np.testing.assert_allclose(Ja, [[2.5981, 0.8660, 0.0]], **GOLD)
    J = planar_jacobian(Q0, 1.0)
    aug = get_method("augmented")
    for v, gold in ((V4, [0.0, 0.0, -2.0]), (np.array([1.0, 1.0]), [1.5774, -4.7321, 1.1547])):
        sol = aug([Level(J, v, name="ee"), Level(Ja, [0.0], name="circle")], Box.unbounded(3))
        np.testing.assert_allclose(sol.qdot, gold, **GOLD)
        assert sol.ranks == (2, 1, 3) and sol.singular is False and sol.status == "ok"
        assert sol.info["exact_inverse"]


def _ik_on_circle(phi):
    """(q1, q2) putting p2 at angle phi on the circle (elbow up)."""
    r0 = np.sqrt(0.75)
    x, y = r0 * np.cos(phi), 1.5 + r0 * np.sin(phi)
    q2 = np.arccos((x * x + y * y - 2.0) / 2.0)
    q1 = np.arctan2(y, x) - np.arctan2(np.sin(q2), 1.0 + np.cos(q2))
    return q1, q2


@pytest.mark.parametrize("phi", [np.pi, 3.5, 4.2])
def test_ex4_an_algorithmic_singularity_on_the_circle_is_flagged(phi):
    """Scan q3 on the constraint manifold for det J_e = 0 with rank J = 2 and rank J_a = 1."""
    q1, q2 = _ik_on_circle(phi)

    def q_of(q3):
        return np.array([q1, q2, q3])

    def det_e(q3):
        q = q_of(q3)
        return np.linalg.det(np.vstack((planar_jacobian(q, 1.0), circle_jacobian(q))))

    grid = np.linspace(-np.pi, np.pi, 73)
    vals = np.array([det_e(t) for t in grid])
    i = int(np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0])
    q3 = brentq(det_e, grid[i], grid[i + 1], xtol=1e-15)
    q = q_of(q3)
    assert circle_residual(q) == pytest.approx(0.0, abs=1e-12)
    J, Ja = planar_jacobian(q, 1.0), circle_jacobian(q)
    assert rank(J) == 2 and rank(Ja) == 1
    levels = [Level(J, [1.0, 1.0], name="ee"), Level(Ja, [0.0], name="circle")]
    sol = get_method("augmented")(levels, Box.unbounded(3))
    assert sol.ranks == (2, 1, 2) and sol.singular is True
    assert sol.status == "algorithmic_singularity"
    assert np.all(np.isfinite(sol.qdot))
    assert sum(sol.residuals) > 1e-3  # the two tasks cannot be executed together for this v
    # away from the singular q3 the pair is regular again
    q_off = q_of(q3 + 0.2)
    off = get_method("augmented")(
        [Level(planar_jacobian(q_off, 1.0), [1.0, 1.0]), Level(circle_jacobian(q_off), [0.0])],
        Box.unbounded(3))
    assert off.ranks == (2, 1, 3) and off.status == "ok"
