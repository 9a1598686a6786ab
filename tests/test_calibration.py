"""Calibration: regressor vs finite differences of rebuilt models, spatial calibration, errors."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.calibration import PARAM_NAMES, calibrate, calibration_regressor
from controller.dh import DHJoint
from controller.errors import InputError, ModelError, UnknownNameError
from controller.robot import Robot


def fd_regressor(table, q, params, frame, point, h=1e-6):
    """Central differences of the point position over DH parameters, by rebuilding the model."""
    cols = []
    for name, i in params:
        pos = []
        for sign in (1, -1):
            rows = list(table)
            rows[i] = dataclasses.replace(rows[i], **{name: getattr(rows[i], name) + sign * h})
            robot = Robot.from_dh(rows)
            robot.update(q)
            pos.append(robot.point_position(frame, point))
        cols.append((pos[0] - pos[1]) / (2 * h))
    return np.array(cols).T


_ROW = st.tuples(st.floats(-3, 3), st.floats(-1, 1), st.floats(-1, 1), st.floats(-3, 3),
                 st.booleans())


@settings(derandomize=True, deadline=None, max_examples=25)
@given(st.lists(_ROW, min_size=1, max_size=5), st.integers(0, 2 ** 32 - 1))
def test_regressor_matches_finite_differences(rows, seed):
    table = [DHJoint(al, a, d, th, "prismatic" if pr else "revolute") for al, a, d, th, pr in rows]
    n = len(table)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1, 1, n)
    params = [(name, i) for i in range(n) for name in PARAM_NAMES]
    point = rng.uniform(-0.5, 0.5, 3)
    for frame in ("ee", f"link{max(1, n - 1)}"):
        phi = calibration_regressor(table, q, params, point_frame=frame, point=point)
        np.testing.assert_allclose(phi, fd_regressor(table, q, params, frame, point), atol=1e-6)


def test_rows_selection():
    table = [DHJoint(0.5, 0.3, 0.2), DHJoint(-0.4, 0.6, 0.1)]
    q = np.array([0.3, -0.8])
    full = calibration_regressor(table, q)
    np.testing.assert_array_equal(calibration_regressor(table, q, rows=[2, 0]), full[[2, 0]])
    np.testing.assert_array_equal(calibration_regressor(table, q, planar=True), full[:2])
    assert np.all(calibration_regressor(table, q, [("d", 1)], point_frame="link1") == 0.0)


def test_spatial_calibration_of_twists_offsets_and_lengths():
    nominal = [DHJoint(np.pi / 2, 0.0, 0.4), DHJoint(0.0, 0.5, 0.0), DHJoint(0.0, 0.4, 0.0),
               DHJoint(0.0, 0.0, 0.1, type="prismatic")]
    params = [("alpha", 0), ("a", 1), ("theta", 1), ("alpha", 1), ("a", 2), ("d", 3), ("theta", 2)]
    true_delta = np.array([0.01, -0.005, 0.02, 0.015, 0.008, -0.01, -0.01])
    true = list(nominal)
    for (name, i), dv in zip(params, true_delta):
        true[i] = dataclasses.replace(true[i], **{name: getattr(true[i], name) + dv})
    rng = np.random.default_rng(8)
    robot = Robot.from_dh(true)
    qs = np.column_stack([rng.uniform(-np.pi, np.pi, (40, 3)), rng.uniform(0, 0.3, 40)])
    meas = []
    for q in qs:
        robot.update(q)
        meas.append(robot.point_position("ee"))
    result = calibrate(nominal, qs, meas, params)
    np.testing.assert_allclose(result.delta, true_delta, atol=1e-9)
    assert result.converged and result.params == tuple(params)


@pytest.mark.parametrize(
    "kwargs, error, needle",
    [({"params": [("beta", 0)]}, InputError, "params[0]"),
     ({"params": [("a", 2)]}, InputError, "joint index 0..1"),
     ({"params": [("a", 0), ("a", 0)]}, InputError, "without repeats"),
     ({"params": []}, InputError, "non-empty"),
     ({"rows": [0, 3]}, InputError, "rows"),
     ({"rows": [0], "planar": True}, InputError, "not both"),
     ({"point_frame": "tool"}, UnknownNameError, "unknown DH frame 'tool'")],
)
def test_regressor_errors(kwargs, error, needle):
    table = [DHJoint(0, 1, 0), DHJoint(0, 1, 0)]
    with pytest.raises(error) as info:
        calibration_regressor(table, [0.0, 0.0], **kwargs)
    assert needle in str(info.value)


def test_regressor_needs_a_dh_robot(panda):
    with pytest.raises(ModelError, match="needs a DH robot"):
        calibration_regressor(panda, panda.q)


@pytest.mark.parametrize(
    "qs, meas, kwargs, needle",
    [(np.zeros((5, 3)), np.zeros((5, 2)), {}, "qs: expected shape (K, 2)"),
     (np.zeros((5, 2)), np.zeros((4, 2)), {}, "measured_positions: expected shape (5, 2)"),
     (np.zeros((5, 2)), np.full((5, 2), np.nan), {}, "measured_positions"),
     (np.zeros((5, 2)), np.zeros((5, 2)), {"iterations": 0}, "iterations: expected an integer"),
     ],
)
def test_calibrate_errors(qs, meas, kwargs, needle):
    table = [DHJoint(0, 1, 0), DHJoint(0, 1, 0)]
    with pytest.raises(InputError) as info:
        calibrate(table, qs, meas, planar=True, **kwargs)
    assert needle in str(info.value)


def test_calibrate_accepts_full_positions_with_planar_rows():
    table = [DHJoint(0, 1, 0), DHJoint(0, 1, 0)]
    qs = np.array([[0.1, 0.2], [0.5, -0.3], [1.0, 1.2]])
    robot = Robot.from_dh(table)
    meas = []
    for q in qs:
        robot.update(q)
        meas.append(robot.point_position("ee") + [0.0, 0.0, 5.0])  # z is ignored when planar
    result = calibrate(table, qs, meas, planar=True)
    assert result.residual_history[0] < 1e-12
