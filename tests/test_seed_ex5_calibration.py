"""Seed Ex. 5: the 2 x 4 calibration regressor of a planar 2R and its use in calibration."""

import numpy as np
import pytest

from controller.calibration import DEFAULT_PARAMS, calibrate, calibration_regressor
from controller.dh import DHJoint
from controller.robot import Robot

L1, L2 = 1.0, 0.7
NOMINAL = [DHJoint(alpha=0.0, a=L1, d=0.0), DHJoint(alpha=0.0, a=L2, d=0.0)]


def seed_phi(q: np.ndarray, a1: float, a2: float) -> np.ndarray:
    """Phi = [J_a J_theta] of the seed."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    j_a = np.array([[c1, c12], [s1, s12]])
    j_t = np.array([[-a1 * s1 - a2 * s12, -a2 * s12], [a1 * c1 + a2 * c12, a2 * c12]])
    return np.hstack([j_a, j_t])


def test_regressor_equals_seed_phi():
    rng = np.random.default_rng(5)
    robot = Robot.from_dh(NOMINAL)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 2)
        phi = calibration_regressor(robot, q, DEFAULT_PARAMS, planar=True)
        assert phi.shape == (2, 4)
        np.testing.assert_allclose(phi, seed_phi(q, L1, L2), atol=1e-12)
        # the same from the bare table
        np.testing.assert_allclose(calibration_regressor(NOMINAL, q, planar=True), phi, atol=0)


def simulate(rng, n_exp=50, sigma=1e-4):
    """True robot: a1 += 0.01, a2 -= 0.02, encoder offsets +0.02 and -0.015 rad."""
    true_delta = np.array([0.01, -0.02, 0.02, -0.015])
    true = [DHJoint(0.0, L1 + true_delta[0], 0.0, theta=true_delta[2]),
            DHJoint(0.0, L2 + true_delta[1], 0.0, theta=true_delta[3])]
    robot = Robot.from_dh(true)
    qs = rng.uniform(-np.pi, np.pi, (n_exp, 2))
    meas = []
    for q in qs:
        robot.update(q)
        meas.append(robot.point_position("ee")[:2] + rng.normal(0.0, sigma, 2))
    return qs, np.array(meas), true_delta


def test_calibration_recovers_lengths_and_offsets():
    sigma = 1e-4
    qs, meas, true_delta = simulate(np.random.default_rng(55), sigma=sigma)
    result = calibrate(NOMINAL, qs, meas, DEFAULT_PARAMS, iterations=20, planar=True)
    # estimation error of a 4-parameter LS fit of 100 equations: ~ sigma / 5; within the noise
    np.testing.assert_allclose(result.delta, true_delta, atol=sigma)
    assert result.table[0].a == pytest.approx(L1 + true_delta[0], abs=sigma)
    assert result.table[1].theta == pytest.approx(true_delta[3], abs=sigma)
    hist = result.residual_history
    assert hist[0] > 100 * sigma  # the nominal model is clearly off
    assert np.all(np.diff(hist) <= 1e-15)  # never increases
    assert hist[-1] == pytest.approx(np.sqrt(2) * sigma, rel=0.3)  # down to the noise level
    assert result.converged and result.iterations < 10 and result.rank == 4
    assert len(hist) == result.iterations + 1


def test_noise_free_calibration_is_exact():
    qs, meas, true_delta = simulate(np.random.default_rng(56), n_exp=10, sigma=0.0)
    result = calibrate(NOMINAL, qs, meas, planar=True)
    np.testing.assert_allclose(result.delta, true_delta, atol=1e-12)
    assert result.residual_history[-1] < 1e-12


def test_one_experiment_is_rank_deficient_for_four_parameters():
    qs, meas, _ = simulate(np.random.default_rng(57), n_exp=1)
    result = calibrate(NOMINAL, qs, meas, planar=True, iterations=3)
    assert result.rank == 2
