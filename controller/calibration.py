"""Kinematic calibration of DH parameters from measured end-effector positions (seed Ex. 5).

The regressor ``Phi`` maps small changes of chosen DH parameters to the change of a point's
world position, ``dp = Phi dphi``. It is computed analytically from the DH frames of the
pinocchio model (frame ``j-1`` axis ``z`` and origin, frame ``j`` axis ``x`` and origin):

    d p / d theta_j = z_{j-1} x (p - o_{j-1})     d p / d d_j     = z_{j-1}
    d p / d a_j     = x_j                         d p / d alpha_j = x_j x (p - o_j)

for every joint ``j`` at or before the point's frame (zero beyond it). ``calibrate`` iterates
Gauss-Newton steps (least squares per step) on a stack of experiments.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.dh import DHJoint, as_dh_joints
from controller.errors import InputError, ModelError, UnknownNameError
from controller.robot import Robot

PARAM_NAMES = ("alpha", "a", "d", "theta")
DEFAULT_PARAMS: tuple[tuple[str, int], ...] = (("a", 0), ("a", 1), ("theta", 0), ("theta", 1))
"""The seed's choice: link lengths a_1, a_2 and encoder offsets theta_1, theta_2 (0-based index)."""


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`.

    Attributes:
        table: the calibrated DH table.
        delta: (p,) total parameter change, in the order of ``params`` [m or rad].
        residual_history: RMS position error [m] before each step, and after the last one
            (length ``iterations + 1``).
        iterations: number of Gauss-Newton steps taken.
        converged: the last step was smaller than ``tol``.
        rank: rank of the stacked regressor at the last step (< p: parameters not identifiable).
        params: the calibrated parameters, as ``(name, joint index)``.
    """

    table: tuple[DHJoint, ...]
    delta: np.ndarray
    residual_history: np.ndarray
    iterations: int
    converged: bool = False
    rank: int = 0
    params: tuple[tuple[str, int], ...] = DEFAULT_PARAMS


def _check_params(params: Sequence[tuple[str, int]], n: int) -> tuple[tuple[str, int], ...]:
    out = []
    for k, item in enumerate(params):
        if (not isinstance(item, (tuple, list)) or len(item) != 2 or item[0] not in PARAM_NAMES
                or isinstance(item[1], bool) or not isinstance(item[1], (int, np.integer))
                or not 0 <= item[1] < n):
            raise InputError(f"params[{k}]", f"(name in {PARAM_NAMES}, joint index 0..{n - 1})",
                             repr(item))
        out.append((str(item[0]), int(item[1])))
    if len(set(out)) != len(out) or not out:
        raise InputError("params", "a non-empty list without repeats", repr(list(params)))
    return tuple(out)


def _rows(planar: bool, rows: Sequence[int] | None) -> np.ndarray:
    if rows is None:
        return np.array([0, 1] if planar else [0, 1, 2])
    if planar:
        raise InputError("rows", "either planar=True or rows, not both", repr(rows))
    sel = np.asarray(rows, dtype=int)
    if (sel.ndim != 1 or sel.size == 0 or sel.min() < 0 or sel.max() > 2
            or len(set(sel.tolist())) != sel.size):
        raise InputError("rows", "distinct indices among 0 (x), 1 (y), 2 (z)", repr(rows))
    return sel


def _frame_index(frame: str, n: int) -> int:
    """DH frame index of ``frame``: base -> 0, link{k} -> k, ee -> n."""
    if frame == "base":
        return 0
    if frame == "ee":
        return n
    m = re.fullmatch(r"link([1-9][0-9]*)", frame)
    if m and int(m.group(1)) <= n:
        return int(m.group(1))
    known = ["base", "ee", *(f"link{k}" for k in range(1, n + 1))]
    raise UnknownNameError("DH frame", frame, known)


def _as_robot(robot_or_table: Robot | Sequence[DHJoint | Mapping[str, Any]]) -> Robot:
    if isinstance(robot_or_table, Robot):
        if robot_or_table.dh is None:
            raise ModelError(
                f"calibration needs a DH robot; {robot_or_table.name!r} has no DH table",
                source=robot_or_table.name)
        return robot_or_table
    return Robot.from_dh(robot_or_table)


def _regressor_here(robot: Robot, params: tuple[tuple[str, int], ...], k: int,
                    point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3, p) regressor and (3,) point position at the robot's current configuration."""
    frames = ["base"] + [f"link{j}" for j in range(1, robot.n + 1)]
    p = robot.point_position(frames[k], point)
    phi = np.zeros((3, len(params)))
    for col, (name, i) in enumerate(params):
        j = i + 1  # 1-based DH row
        if j > k:
            continue
        r_prev, o_prev = robot.frame_placement(frames[j - 1])
        r_j, o_j = robot.frame_placement(frames[j])
        if name == "theta":
            phi[:, col] = np.cross(r_prev[:, 2], p - o_prev)
        elif name == "d":
            phi[:, col] = r_prev[:, 2]
        elif name == "a":
            phi[:, col] = r_j[:, 0]
        else:  # alpha
            phi[:, col] = np.cross(r_j[:, 0], p - o_j)
    return phi, p


def calibration_regressor(robot_or_table: Robot | Sequence[DHJoint | Mapping[str, Any]], q: Any,
                          params: Sequence[tuple[str, int]] = DEFAULT_PARAMS, *,
                          point_frame: str = "ee", point: Any = (0.0, 0.0, 0.0),
                          planar: bool = False, rows: Sequence[int] | None = None) -> np.ndarray:
    """Regressor Phi (m, p): d(point position)/d(DH parameters) at configuration q.

    Args:
        robot_or_table: a DH table or a robot built by :meth:`Robot.from_dh` (its q is changed).
        q: (n,) configuration [rad or m].
        params: ``(name, joint index)`` pairs, name in alpha, a, d, theta; index 0-based.
        point_frame: ``"ee"``, ``"base"`` or ``"link{k}"``.
        point: offset of the measured point in ``point_frame`` [m].
        planar: keep rows x, y (m = 2), as in the seed's planar 2R.
        rows: explicit world rows among 0, 1, 2 (instead of ``planar``); default all three.

    Returns:
        Phi with columns in ``params`` order (units m/m and m/rad), world frame rows.
    """
    robot = _as_robot(robot_or_table)
    pars, sel = _check_params(params, robot.n), _rows(planar, rows)
    k = _frame_index(point_frame, robot.n)
    robot.update(q)
    phi, _ = _regressor_here(robot, pars, k, np.asarray(point, dtype=float))
    return phi[sel]


def _apply(table: tuple[DHJoint, ...], params: tuple[tuple[str, int], ...],
           step: np.ndarray) -> tuple[DHJoint, ...]:
    rows = list(table)
    for (name, i), dv in zip(params, step):
        rows[i] = dataclasses.replace(rows[i], **{name: getattr(rows[i], name) + float(dv)})
    return tuple(rows)


def calibrate(table: Sequence[DHJoint | Mapping[str, Any]], qs: Any, measured_positions: Any,
              params: Sequence[tuple[str, int]] = DEFAULT_PARAMS, *, iterations: int = 20,
              tol: float = 1e-10, point_frame: str = "ee", point: Any = (0.0, 0.0, 0.0),
              planar: bool = False, rows: Sequence[int] | None = None) -> CalibrationResult:
    """Iterative least-squares (Gauss-Newton) calibration of DH parameters.

    Args:
        table: nominal DH table.
        qs: (K, n) measured joint positions (encoder readings) [rad or m].
        measured_positions: (K, m) measured point positions in the world frame [m], m = number of
            selected rows; (K, 3) is also accepted and the selected rows are taken.
        params: parameters to estimate, as in :func:`calibration_regressor`.
        iterations: maximum number of Gauss-Newton steps (>= 1).
        tol: stop when the step norm is below ``tol``.
        point_frame: frame of the measured point, ``"ee"``, ``"base"`` or ``"link{k}"`` (as in
            :func:`calibration_regressor`).
        point: offset of the measured point in ``point_frame`` [m].
        planar: fit the rows x, y only (m = 2), as in :func:`calibration_regressor`.
        rows: explicit world rows among 0, 1, 2 (instead of ``planar``); default all three.

    Returns:
        The calibrated table, the total change and the RMS residual history.
    """
    nominal = as_dh_joints(table)
    n = len(nominal)
    pars, sel = _check_params(params, n), _rows(planar, rows)
    k = _frame_index(point_frame, n)
    q_all = np.asarray(qs, dtype=float)
    meas = np.asarray(measured_positions, dtype=float)
    if q_all.ndim != 2 or q_all.shape[1] != n or not np.isfinite(q_all).all():
        raise InputError("qs", f"shape (K, {n}), finite", f"shape {q_all.shape}")
    n_exp = q_all.shape[0]
    if meas.ndim == 2 and meas.shape == (n_exp, 3) and sel.size < 3:
        meas = meas[:, sel]
    if meas.shape != (n_exp, sel.size) or not np.isfinite(meas).all():
        raise InputError("measured_positions", f"shape ({n_exp}, {sel.size}), finite",
                         f"shape {meas.shape}")
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise InputError("iterations", "an integer >= 1", repr(iterations))
    offset = np.asarray(point, dtype=float)

    def stacked(tab: tuple[DHJoint, ...]) -> tuple[np.ndarray, np.ndarray]:
        robot = Robot.from_dh(tab)
        phi = np.empty((n_exp, sel.size, len(pars)))
        res = np.empty((n_exp, sel.size))
        for e in range(n_exp):
            robot.update(q_all[e])
            ph, p = _regressor_here(robot, pars, k, offset)
            phi[e], res[e] = ph[sel], meas[e] - p[sel]
        return phi.reshape(-1, len(pars)), res.reshape(-1)

    def rms(res: np.ndarray) -> float:
        return float(np.sqrt(res @ res / n_exp))

    current, delta, history = nominal, np.zeros(len(pars)), []
    converged, rank, done = False, 0, 0
    for done in range(1, iterations + 1):
        phi, res = stacked(current)
        history.append(rms(res))
        step, _, rank, _ = np.linalg.lstsq(phi, res, rcond=None)
        current, delta = _apply(current, pars, step), delta + step
        if np.linalg.norm(step) < tol:
            converged = True
            break
    history.append(rms(stacked(current)[1]))
    return CalibrationResult(current, delta, np.array(history), done, converged, int(rank), pars)
