"""Manipulability objective ``w(q) = sqrt(det(J J^T))`` of a frame, with its analytic gradient.

``J`` is the frame's world-aligned Jacobian restricted to the chosen axes (rows
``[v_x v_y v_z w_x w_y w_z]``, linear velocity of the frame origin and angular velocity). The
gradient uses the derivatives of the Jacobian columns, computed from ``J`` itself: for joints
``i, j`` supporting the frame (``i <= j`` means ``i`` is ``j``'s ancestor or ``j``),

    dJ_j/dq_i = [w_i x v_j ; w_i x w_j]    (i <= j),
    dJ_j/dq_i = [w_j x v_i ; 0]            (i > j),

valid for revolute and prismatic joints (``w = 0`` for a prismatic joint). With the SVD
``J = U S V^T``, ``dw/dq_i = sum_k (prod_{l != k} s_l) u_k^T (dJ/dq_i) v_k``, which equals
``w trace((J J^T)^-1 (dJ/dq_i) J^T)`` away from singularities and stays finite at them (there it
is an ascent direction of ``w``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from controller.errors import InputError
from tasks import _common as c
from tasks.base import CachedObjective


def jacobian_derivatives(jac: np.ndarray) -> np.ndarray:
    """``dJ/dq`` of a world-aligned frame Jacobian (6, n) of a chain: shape (n, 6, n).

    ``out[i]`` is ``dJ/dq_i``. Joints are in pinocchio order (a parent before its children).
    """
    n = jac.shape[1]
    v, w = jac[:3], jac[3:]
    sk = np.zeros((n, 3, 3))
    sk[:, 0, 1], sk[:, 0, 2], sk[:, 1, 2] = -w[2], w[1], -w[0]
    sk[:, 1, 0], sk[:, 2, 0], sk[:, 2, 1] = w[2], -w[1], w[0]
    wxv = sk @ v  # [i, :, j] = w_i x v_j
    wxw = sk @ w  # [i, :, j] = w_i x w_j
    upper = np.triu(np.ones((n, n), dtype=bool))[:, None, :]  # [i, 0, j] = i <= j
    out = np.empty((n, 6, n))
    out[:, :3, :] = np.where(upper, wxv, wxv.transpose(2, 1, 0))
    out[:, 3:, :] = np.where(upper, wxw, 0.0)
    return out


_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0
_EPS2 = np.zeros((3, 6, 6))  # [i, j, k]: cross product of the linear rows, plus of the angular rows
_EPS2[:, :3, :3] = _EPS
_EPS2[:, 3:, 3:] = _EPS


def contract_derivatives(jac: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``g_i = <y, dJ/dq_i>`` (Frobenius) for all i in O(n), without forming ``dJ/dq``.

    Args:
        jac: (6, n) world-aligned frame Jacobian of a chain.
        y: (6, n) weights.

    Same result as ``np.einsum("ab,iab->i", y, jacobian_derivatives(jac))``: with the column
    formulas, ``g_i = w_i . sum_{j>=i} (v_j x ya_j + w_j x yb_j) + v_i . sum_{j<i} ya_j x w_j``.
    """
    v, w = jac[:3], jac[3:]
    upper = np.einsum("ijk,jn,kn->in", _EPS2, jac, y)  # v_j x ya_j + w_j x yb_j
    lower = np.einsum("ijk,jn,kn->in", _EPS, y[:3], w)  # ya_j x w_j
    suffix = np.cumsum(upper[:, ::-1], axis=1)[:, ::-1]
    prefix = np.zeros_like(lower)
    np.cumsum(lower[:, :-1], axis=1, out=prefix[:, 1:])
    return np.einsum("an,an->n", w, suffix) + np.einsum("an,an->n", v, prefix)


class ManipulabilityObjective(CachedObjective):
    """``H = weight * sqrt(det(J J^T))`` of a frame's Jacobian on a subset of axes (maximised).

    Args:
        name: label.
        robot: the robot.
        frame: frame name (default ``robot.default_frame``).
        axes: subset of ``["x", "y", "z", "rx", "ry", "rz"]``, at most ``robot.n`` of them.
        weight: scale of value and gradient, > 0.

    Units: ``H`` in the product of the selected rows' units (e.g. m^2 for two linear axes).
    """

    def __init__(self, name: str, robot: Any, *, frame: str | None = None,
                 axes: Sequence[str] = c.ALL_FRAME_AXES, weight: float = 1.0) -> None:
        super().__init__(name, robot, weight=c.check_weight(weight))
        self.frame, self._fid = c.frame_id(robot, frame)
        self._rows = c.axes_rows(axes, c.FRAME_AXES)
        if self._rows.size > robot.n:
            raise InputError("axes", f"at most {robot.n} axes (the robot has {robot.n} joints; "
                             "more rows make det(J J^T) identically 0)", list(axes))
        self.axes = tuple(axes)
        self._y = np.zeros((6, robot.n))

    def _compute(self, robot: Any) -> tuple[float, np.ndarray]:
        """``(sqrt(det(J J^T)), its gradient)`` at the robot's configuration, unweighted."""
        jac = pin.getFrameJacobian(robot.model, robot.data, self._fid, c.WORLD_ALIGNED)
        u, s, vt = np.linalg.svd(jac[self._rows], full_matrices=False)
        w = float(np.prod(s))
        if s[-1] > 1e-6 * s[0]:
            cof = w / s
        else:  # near a singularity: prod_{l != k} s_l without dividing by s_k ~ 0
            cof = np.array([np.prod(np.delete(s, k)) for k in range(s.size)])
        # dw/dq_i = sum_k cof_k u_k^T dJ_i v_k = <U diag(cof) V^T, dJ_i>
        self._y[self._rows] = (u * cof) @ vt
        return w, contract_derivatives(jac, self._y)
