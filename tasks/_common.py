"""Validation and small kinematic helpers shared by the task and objective modules.

Every validator raises :class:`~controller.errors.InputError` whose ``what`` is the name of the
constructor parameter (``"target_position"``, ``"terms[1].fn"``), so the YAML loader can prefix
it with the path of the task in the file.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from controller.errors import InputError, UnknownNameError

#: pinocchio's world-aligned reference frame, the one every task Jacobian is expressed in
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: axis name -> row of a world-aligned frame Jacobian ``[v_x v_y v_z w_x w_y w_z]``
FRAME_AXES: dict[str, int] = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
LINEAR_AXES: dict[str, int] = {"x": 0, "y": 1, "z": 2}
#: every axis of a frame task, in row order (the default ``axes`` of frame-based tasks)
ALL_FRAME_AXES: tuple[str, ...] = tuple(FRAME_AXES)


def number(value: Any, what: str, *, minimum: float | None = None, strict: bool = False) -> float:
    """A finite float, optionally ``>= minimum`` (``> minimum`` when ``strict``)."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    out = float(value) if ok else math.nan
    if not ok or not math.isfinite(out):
        raise InputError(what, "a finite number", repr(value))
    if minimum is not None and (out <= minimum if strict else out < minimum):
        raise InputError(what, f"a number {'>' if strict else '>='} {minimum}", out)
    return out


def vector(value: Any, size: int, what: str) -> np.ndarray:
    """A finite float vector of length ``size`` (a fresh array)."""
    if isinstance(value, (str, bytes)) or value is None:
        raise InputError(what, f"{size} numbers", repr(value))
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(what, f"{size} numbers", repr(value)) from None
    if arr.shape != (size,):
        raise InputError(what, f"{size} numbers", f"{arr.size} values")
    if not np.all(np.isfinite(arr)):
        raise InputError(what, "finite numbers", arr.tolist())
    return arr


def per_joint(value: Any, size: int, what: str) -> np.ndarray:
    """A number broadcast to ``size`` joints, or a vector of length ``size``."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return np.full(size, number(value, what))
    return vector(value, size, what)


def unit_vector(value: Any, what: str) -> np.ndarray:
    """A 3-vector normalised to unit length (refuses a zero vector)."""
    arr = vector(value, 3, what)
    norm = float(np.linalg.norm(arr))
    if norm < 1e-9:
        raise InputError(what, "a non-zero 3-vector", arr.tolist())
    return arr / norm


def quaternion_matrix(value: Any, what: str) -> np.ndarray:
    """Rotation matrix of a quaternion given as ``[x, y, z, w]`` (normalised; refuses zero)."""
    xyzw = vector(value, 4, what)
    norm = float(np.linalg.norm(xyzw))
    if norm < 1e-9:
        raise InputError(what, "a non-zero quaternion [x, y, z, w]", xyzw.tolist())
    x, y, z, w = xyzw / norm
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


def axes_rows(axes: Any, allowed: dict[str, int], what: str = "axes") -> np.ndarray:
    """Row indices of a list of distinct axis names (in the order given)."""
    if isinstance(axes, str) or not isinstance(axes, Sequence) or len(axes) == 0:
        raise InputError(what, f"a non-empty list of {list(allowed)}", repr(axes))
    rows = []
    for k, name in enumerate(axes):
        if name not in allowed:
            raise InputError(f"{what}[{k}]", f"one of {list(allowed)}", repr(name))
        if allowed[name] in rows:
            raise InputError(what, "distinct axis names", list(axes))
        rows.append(allowed[name])
    return np.array(rows, dtype=np.intp)


def axes_vector(value: Any, rows: np.ndarray, full: int, what: str) -> np.ndarray:
    """A finite vector on the axes ``rows``: ``len(rows)`` numbers, or ``full`` (one per axis).

    Of ``full`` numbers the selected axes are taken (a fresh array either way).
    """
    size = len(value) if hasattr(value, "__len__") and not isinstance(value, str) else -1
    if size == full and rows.size != full:
        return vector(value, full, what)[rows]
    return vector(value, rows.size, what)


def row_selector(rows: np.ndarray) -> slice | np.ndarray:
    """Return ``rows`` as a slice when they are consecutive and ascending, else as they are.

    A slice is basic indexing: a view, ~0.2 us cheaper than a fancy-index copy;
    ``x[row_selector(rows)]`` has the values of ``x[rows]``.
    """
    start = int(rows[0])
    if np.array_equal(rows, np.arange(start, start + rows.size)):
        return slice(start, start + rows.size)
    return rows


def frame_id(robot: Any, frame: Any, what: str = "frame") -> tuple[str, int]:
    """(name, pinocchio id) of a frame; ``None`` means ``robot.default_frame``.

    Raises:
        UnknownNameError: the robot has no frame of that name (the known ones are listed).
    """
    if frame is None:
        frame = robot.default_frame
    if not isinstance(frame, str):
        raise InputError(what, "a frame name", repr(frame))
    return frame, robot.frame_id(frame)


def joint_index(robot: Any, joint: Any, what: str) -> int:
    """0-based index of a joint given by name or by 1-based number (``2`` is q2)."""
    if isinstance(joint, str):
        if joint not in robot.joint_names:
            raise UnknownNameError("joint", joint, robot.joint_names)
        return robot.joint_names.index(joint)
    if isinstance(joint, numbers.Integral) and not isinstance(joint, bool):
        if not 1 <= int(joint) <= robot.n:
            raise InputError(what, f"a joint number in 1..{robot.n} or a joint name", joint)
        return int(joint) - 1
    raise InputError(what, "a joint name or a 1-based joint number", repr(joint))


def joint_indices(robot: Any, joints: Any, what: str = "joints") -> np.ndarray:
    """0-based indices of a list of distinct joints (names or 1-based numbers); None = all."""
    if joints is None:
        return np.arange(robot.n, dtype=np.intp)
    if isinstance(joints, (str, bytes)) or not isinstance(joints, Sequence) or len(joints) == 0:
        raise InputError(what, "a non-empty list of joint names or 1-based numbers", repr(joints))
    idx = [joint_index(robot, j, f"{what}[{k}]") for k, j in enumerate(joints)]
    if len(set(idx)) != len(idx):
        raise InputError(what, "distinct joints", list(joints))
    return np.array(idx, dtype=np.intp)


def limited_joints(robot: Any, joints: Any, what: str = "joints") -> np.ndarray:
    """Like :func:`joint_indices`, but every joint must have finite position limits.

    ``None`` selects every joint with finite limits (InputError when there is none).
    """
    lo, hi = robot.lower_position_limits, robot.upper_position_limits
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    if joints is None:
        idx = np.flatnonzero(finite).astype(np.intp)
        if idx.size == 0:
            raise InputError(what, "a robot with finite position limits on some joint",
                             "no joint with finite limits")
        return idx
    idx = joint_indices(robot, joints, what)
    for k, i in enumerate(idx):
        if not finite[i]:
            raise InputError(f"{what}[{k}]", "a joint with finite position limits",
                             f"{robot.joint_names[i]!r} limits ({lo[i]}, {hi[i]})")
    return idx


def skew(v: np.ndarray) -> np.ndarray:
    """(3, 3) cross-product matrix: ``skew(v) @ x == cross(v, x)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def point_kinematics(robot: Any, fid: int, offset: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) [m] and world-aligned linear Jacobian (3, n) of a point.

    The point is fixed in frame ``fid``, at ``offset`` (frame coordinates, m; None = origin).
    Reads the robot's cached kinematics (``robot.update(q)`` first).
    """
    placement = robot.data.oMf[fid]
    jac = pin.getFrameJacobian(robot.model, robot.data, fid, WORLD_ALIGNED)
    if offset is None:
        return placement.translation.copy(), jac[:3].copy()
    r = placement.rotation @ offset
    return placement.translation + r, jac[:3] - skew(r) @ jac[3:]


_EMPTY3 = np.zeros(3)  # PlacementViews.views before the first call


class PlacementViews:
    """Arrays that alias one frame's placement in a robot's pinocchio data.

    ``views(robot)`` returns ``(p (3,) [m], R (3, 3), R.T)``, the translation and rotation of
    ``robot.data.oMf[fid]`` (and the transposed view of the rotation), without building the
    SE3 and ndarray wrappers every call (~0.9 us). The arrays are views of the data's own
    memory: every ``robot.update`` refreshes them in place (pinocchio never reallocates
    ``oMf``), so they are made once per data object (the data is kept referenced, so the
    memory stays valid) and are read-only for the caller. When ``oMf[fid]`` turns out to give
    copies (two reads at different addresses), the placement is read afresh every call.

    With the views it also keeps, for the compiled rows (:mod:`controller._cycle_kernel`),
    ``jacobians``: a view of the data's joint Jacobians ``data.J`` (6, n), or None when the
    data gives copies, and ``support``: (n,) intp, 1 on the columns of the joints that move
    the frame (``model.supports`` of its parent joint), the columns pinocchio's frame
    Jacobian fills.

    Args:
        fid: pinocchio id of the frame.
    """

    __slots__ = ("data", "fid", "jacobians", "support", "views")

    def __init__(self, fid: int) -> None:
        self.fid = fid
        #: the data object ``views`` alias (None: nothing cached); hot paths may test
        #: ``robot.data is obj.data`` and read ``obj.views`` themselves
        self.data: Any = None
        self.views: tuple[np.ndarray, np.ndarray, np.ndarray] = (_EMPTY3, _EMPTY3, _EMPTY3)
        self.jacobians: np.ndarray | None = None
        self.support = np.zeros(0, dtype=np.intp)

    def __call__(self, robot: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        data = robot.data
        if data is self.data:
            return self.views
        first, second = data.oMf[self.fid], data.oMf[self.fid]
        p, R = first.translation, first.rotation
        views = (p, R, R.T)
        if _address(p) == _address(second.translation) and _address(R) == _address(second.rotation):
            self.jacobians, self.support = _joint_jacobians(robot, self.fid)
            self.data, self.views = data, views  # both reads alias the data: cacheable
        return views


def _joint_jacobians(robot: Any, fid: int) -> tuple[np.ndarray | None, np.ndarray]:
    """(a view of ``robot.data.J``, or None when it is not one; the frame's support columns)."""
    model, data = robot.model, robot.data
    J, again = getattr(data, "J", None), getattr(data, "J", None)
    support = np.zeros(model.nv, dtype=np.intp)
    if not (isinstance(J, np.ndarray) and isinstance(again, np.ndarray)
            and J.shape == (6, model.nv) and J.dtype == np.float64
            and _address(J) == _address(again)):
        return None, support
    for joint in model.supports[model.frames[fid].parentJoint]:
        if joint > 0:
            start = model.idx_vs[joint]
            support[start:start + model.nvs[joint]] = 1
    return J, support


def _address(arr: np.ndarray) -> int:
    return int(arr.__array_interface__["data"][0])


class PointKinematics:
    """Position and linear Jacobian of a point fixed on a link, computed once per configuration.

    ``kin(robot)`` returns ``(p (3,), J_p (3, n))`` (world, world-aligned; see
    :func:`point_kinematics`), cached on the robot's ``q``: error and Jacobian of a task in the
    same cycle share one evaluation (the key is the robot's update count ``stamp``, or
    ``q``'s bytes for a robot without one). The returned arrays are shared: do not modify them.

    Args:
        fid: pinocchio id of the frame the point is fixed in.
        offset: (3,) point coordinates in that frame [m], or None for the frame origin.
    """

    __slots__ = ("_jac", "_key", "_p", "_robot", "fid", "offset")

    def __init__(self, fid: int, offset: np.ndarray | None) -> None:
        self.fid, self.offset = fid, offset
        self._key: bytes | None = None
        self._robot: Any = None
        self._p = self._jac = np.zeros(0)

    def __call__(self, robot: Any) -> tuple[np.ndarray, np.ndarray]:
        # a Robot counts its updates (cheaper than hashing q); other robots: q's bytes
        stamp = getattr(robot, "stamp", None)
        key = robot.q.tobytes() if stamp is None else stamp
        if key != self._key or robot is not self._robot:
            self._p, self._jac = point_kinematics(robot, self.fid, self.offset)
            self._key, self._robot = key, robot
        return self._p, self._jac


def check_gain(value: Any) -> float:
    """A feedback gain [1/s]: finite and >= 0."""
    return number(value, "gain", minimum=0.0)


def check_weight(value: Any) -> float:
    """An objective weight: finite and > 0."""
    return number(value, "weight", minimum=0.0, strict=True)
