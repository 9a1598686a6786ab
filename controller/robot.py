"""The robot model: a pinocchio model, its data, and the joint limits.

All kinematics go through pinocchio. ``update(q)`` runs one forward-kinematics + joint-Jacobian
pass per control cycle; every query afterwards reads the cached data. Positions in m, angles in
rad, Jacobians world-aligned (pinocchio ``LOCAL_WORLD_ALIGNED``), rows
``[v_x v_y v_z w_x w_y w_z]``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from controller import models
from controller.cycle_kernel import KERNEL
from controller.dh import DHJoint, as_dh_joints, build_dh_model
from controller.errors import InputError, ModelError, UnknownNameError

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# the per-cycle pinocchio calls, bound once (hot path)
_joint_jacobians, _frame_placements = pin.computeJointJacobians, pin.updateFramePlacements
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
_BIG = 1e300  # pinocchio writes DBL_MAX for "no limit"
#: the compiled check-and-copy of a float64 q (None: not compiled)
_copy_finite = None if KERNEL is None else KERNEL.copy_finite


_ORIGIN = (0.0, 0.0, 0.0)  # default point; identity-checked for a fast path


def _per_joint(value: Any, n: int, what: str, *, positive: bool) -> np.ndarray:
    """A scalar or (n,) limit vector; InputError names ``what``."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(what, f"a number or shape ({n},)", f"shape {arr.shape}")
    if np.isnan(arr).any() or (positive and (arr <= 0.0).any()):
        raise InputError(what, "values > 0 (inf allowed)" if positive else "no NaN", arr.tolist())
    return arr.copy()


class Robot:
    """A pinocchio model plus its data; all kinematics go through pinocchio.

    The limits default to the model's (URDF) values.

    Args:
        model: pinocchio model whose joints are all 1-DoF revolute/prismatic.
        name: robot name (default ``model.name``).
        ee_frame: default end-effector frame (default: last frame on the last joint).
        velocity_limits: scalar or (n,) > 0 [rad/s or m/s]; overrides the model's.
        position_limits: (n, 2) rows ``(lower, upper)`` [rad or m]; overrides the model's.
        acceleration_limits: scalar or (n,) > 0 [rad/s^2 or m/s^2]; default inf.
        dh: the DH table the model was built from, if any.
        source: where the model came from, used in error messages.

    Attributes:
        name: model name.
        model, data: the pinocchio model and the data of the last :meth:`update`.
        n: number of joints (``model.nv``; every joint is 1-DoF revolute or prismatic).
        joint_names: joint names in q order.
        joint_types: ``"revolute"`` or ``"prismatic"`` per joint.
        q: configuration of the last :meth:`update`, shape (n,) [rad or m].
        lower_position_limits, upper_position_limits: (n,) [rad or m], inf when unlimited.
        velocity_limits: (n,) [rad/s or m/s], inf when unknown.
        acceleration_limits: (n,) [rad/s^2 or m/s^2], inf when unknown.
        default_frame: end-effector frame name.
        dh: the DH table for robots built by :meth:`from_dh`, else None.
    """

    def __init__(self, model: pin.Model, *, name: str | None = None, ee_frame: str | None = None,
                 velocity_limits: Any = None, position_limits: Any = None,
                 acceleration_limits: Any = None, dh: Sequence[DHJoint] | None = None,
                 source: str = "model"):
        """Wrap a pinocchio model; limits default to the model's (URDF) values."""
        types = []
        for jid in range(1, model.njoints):
            jm, jname = model.joints[jid], model.names[jid]
            kind = jm.shortname()
            if jm.nq != 1 or jm.nv != 1 or kind not in _REVOLUTE | _PRISMATIC:
                raise ModelError(
                    f"{source}: joint {jname!r} is {kind} (nq={jm.nq}, nv={jm.nv}); only 1-DoF "
                    "revolute or prismatic joints are supported (lock it or change the model)",
                    source=source, field=jname)
            types.append("revolute" if kind in _REVOLUTE else "prismatic")
        self.model = model
        self.data = model.createData()
        self._dyn_data = model.createData()  # CRBA scratch, so inertia(q) never touches self.data
        self.name = name or model.name or "robot"
        self.n = model.nv
        self.joint_names = [str(model.names[j]) for j in range(1, model.njoints)]
        self.joint_types = types
        self.dh = tuple(dh) if dh is not None else None
        self._revolute = np.array([t == "revolute" for t in types], dtype=bool)
        self._set_limits(velocity_limits, position_limits, acceleration_limits)
        self._frame_ids: dict[str, int] = {}
        for fid, frame in enumerate(model.frames):
            self._frame_ids.setdefault(str(frame.name), fid)  # first of duplicate names wins
        if ee_frame is None:
            last = model.njoints - 1
            ee_frame = [f.name for f in model.frames if f.parentJoint == last][-1]
        self.frame_id(ee_frame)
        self.default_frame = str(ee_frame)
        self._shape = (self.n,)
        self._one_joint = self.n == 1
        self.q = np.zeros(self.n)
        #: number of :meth:`update` calls (caches of per-configuration values key on it)
        self.stamp = 0
        #: the URDF file and locked joints the model came from (None / () otherwise), and the
        #: collision scene (:class:`controller.collision.CollisionScene`) attached, if any
        self.urdf: str | None = None
        self.locked_joints: Sequence[str] | Mapping[str, float] = ()
        self.collision: Any = None
        self.update(np.clip(pin.neutral(model), self.lower_position_limits,
                            self.upper_position_limits))

    def _set_limits(self, velocity: Any, position: Any, acceleration: Any) -> None:
        n, m = self.n, self.model

        def clean(x: np.ndarray, fill: float) -> np.ndarray:
            x = np.array(x, dtype=float)
            x[np.abs(x) >= _BIG] = fill
            return x

        lower = clean(m.lowerPositionLimit, -np.inf)
        upper = clean(m.upperPositionLimit, np.inf)
        if position is not None:
            arr = np.asarray(position, dtype=float)
            if arr.shape != (n, 2) or np.isnan(arr).any():
                raise InputError("position_limits", f"shape ({n}, 2) of (lower, upper) rows",
                                 f"shape {arr.shape}" if arr.shape != (n, 2) else arr.tolist())
            lower, upper = arr[:, 0].copy(), arr[:, 1].copy()
        if (lower > upper).any():
            bad = int(np.argmax(lower > upper))
            raise InputError("position_limits", "lower <= upper",
                             f"joint {self.joint_names[bad]!r}: ({lower[bad]}, {upper[bad]})")
        vel = clean(m.velocityLimit, np.inf)
        vel[vel <= 0.0] = np.inf  # a zero URDF velocity means "not given"
        if velocity is not None:
            vel = _per_joint(velocity, n, "velocity_limits", positive=True)
        acc = np.full(n, np.inf)
        if acceleration is not None:
            acc = _per_joint(acceleration, n, "acceleration_limits", positive=True)
        for arr in (lower, upper, vel, acc):  # replaced, never edited in place (caches)
            arr.flags.writeable = False
        self.lower_position_limits, self.upper_position_limits = lower, upper
        self.velocity_limits, self.acceleration_limits = vel, acc

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_dh(cls, joints: Sequence[DHJoint | Mapping[str, Any]], *, name: str = "dh",
                ee_frame: str = "ee", velocity_limits: Any = None, position_limits: Any = None,
                acceleration_limits: Any = None) -> Robot:
        """A robot from a standard DH table (see :mod:`controller.dh`); frames base, link1..N, ee.

        Unset limits are inf (position, velocity, acceleration).
        """
        table = as_dh_joints(joints)
        return cls(build_dh_model(table, name=name), name=name, ee_frame=ee_frame,
                   velocity_limits=velocity_limits, position_limits=position_limits,
                   acceleration_limits=acceleration_limits, dh=table, source="dh")

    @classmethod
    def from_urdf(cls, path: str | os.PathLike, *,
                  locked_joints: Sequence[str] | Mapping[str, float] = (),
                  ee_frame: str | None = None, name: str | None = None,
                  velocity_limits: Any = None, position_limits: Any = None,
                  acceleration_limits: Any = None) -> Robot:
        """A robot from a URDF file (meshes are not loaded).

        Args:
            path: URDF file.
            locked_joints: joint names to fix, at the neutral value clipped into their limits, or a
                mapping ``{name: value}`` [rad or m].
            ee_frame: default end-effector frame (default: last frame on the last joint).
            name: robot name (default: the URDF's).
            velocity_limits: scalar or (n,) > 0 [rad/s or m/s]; overrides the URDF's, given
                for the joints left after locking.
            position_limits: (n, 2) rows ``(lower, upper)`` [rad or m]; overrides the URDF's,
                for the joints left after locking.
            acceleration_limits: scalar or (n,) > 0 [rad/s^2 or m/s^2], for the joints left
                after locking; default inf.

        Raises:
            ModelError: the file is missing or does not parse (the message names the path).
            UnknownNameError: a locked joint or the ee frame is not in the model.
        """
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise ModelError(f"{path}: URDF file not found", source=path)
        try:
            full = pin.buildModelFromUrdf(path)
        except (ValueError, RuntimeError) as exc:
            raise ModelError(f"{path}: URDF does not parse: {exc}", source=path) from exc
        model = _lock(full, locked_joints) if len(locked_joints) else full
        robot = cls(model, name=name, ee_frame=ee_frame, velocity_limits=velocity_limits,
                    position_limits=position_limits, acceleration_limits=acceleration_limits,
                    source=path)
        robot.urdf, robot.locked_joints = path, locked_joints
        return robot

    @classmethod
    def from_example_robot_data(cls, name: str, *, locked_joints: Sequence[str] | None = None,
                                ee_frame: str | None = None, **limits: Any) -> Robot:
        """A robot shipped by example-robot-data, offline (names: :data:`models.KNOWN_MODELS`).

        ``locked_joints`` / ``ee_frame`` default to the table's (Panda: fingers locked, 7 DoF,
        ee ``panda_hand_tcp``; UR5: ee ``tool0``). ``limits`` are passed to :meth:`from_urdf`.
        """
        spec = models.model_spec(name)
        return cls.from_urdf(models.urdf_path(name), name=name,
                             locked_joints=spec.locked_joints if locked_joints is None
                             else locked_joints,
                             ee_frame=spec.ee_frame if ee_frame is None else ee_frame, **limits)

    # ------------------------------------------------------------------ per cycle
    def update(self, q: Any) -> None:
        """Set the configuration: one FK + joint Jacobians + frame placements pass.

        Args:
            q: (n,) joint positions [rad or m].

        Raises:
            InputError: wrong length or non-finite entries.
        """
        own, model, data = self.q, self.model, self.data
        # compiled: a finite float64 q of length n is checked and copied in one call;
        # anything else is converted and checked here
        if _copy_finite is None or not _copy_finite(q, own):
            q = np.asarray(q, dtype=float)
            if q.shape != self._shape:
                raise InputError("q", f"length {self.n}", f"shape {q.shape}")
            # NaN / inf make the (Python float) sum non-finite; the exact check only then (a
            # finite q whose sum overflows passes it)
            if not math.isfinite(sum(q.tolist())):
                bad = np.flatnonzero(~np.isfinite(q))
                if bad.size:
                    raise InputError("q", "finite values", f"{q[bad[0]]} at index {int(bad[0])}")
            own[...] = q  # (``[...]`` copies ~0.05 us faster than ``[:]``; the same numbers)
        _joint_jacobians(model, data, own)  # includes forward kinematics
        _frame_placements(model, data)
        self.stamp += 1

    def frame_id(self, name: str) -> int:
        """Index of frame ``name``; UnknownNameError lists the known frames."""
        try:
            return self._frame_ids[name]
        except KeyError:
            raise UnknownNameError("frame", name, self._frame_ids) from None

    @property
    def frame_names(self) -> list[str]:
        """All frame names of the model."""
        return list(self._frame_ids)

    def frame_placement(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), p (3,) [m]) of ``frame`` in the world frame, at the last update."""
        m = self.data.oMf[self.frame_id(frame)]
        return m.rotation.copy(), m.translation.copy()

    def frame_jacobian(self, frame: str) -> np.ndarray:
        """(6, n) world-aligned Jacobian of ``frame``: rows [v_x v_y v_z w_x w_y w_z]."""
        jac = pin.getFrameJacobian(self.model, self.data, self.frame_id(frame), _WORLD_ALIGNED)
        return jac.reshape(6, 1) if self._one_joint else jac  # pinocchio gives (6,) for n = 1

    def point_position(self, frame: str, point: Any = _ORIGIN) -> np.ndarray:
        """(3,) world position [m] of a point fixed in ``frame`` (``point`` in frame coords, m)."""
        m = self.data.oMf[self.frame_id(frame)]
        if point is _ORIGIN:
            return m.translation.copy()
        return m.translation + m.rotation @ np.asarray(point, dtype=float)

    def point_jacobian(self, frame: str, point: Any = _ORIGIN) -> np.ndarray:
        """(3, n) world-aligned linear Jacobian of a point fixed in ``frame`` (coords in frame).

        ``J_v - skew(R p) J_w`` from the frame Jacobian, with ``R p`` the offset in world axes.
        """
        fid = self.frame_id(frame)
        jac = pin.getFrameJacobian(self.model, self.data, fid, _WORLD_ALIGNED)
        if self._one_joint:
            jac = jac.reshape(6, 1)
        if point is _ORIGIN:
            return jac[:3]
        x, y, z = (self.data.oMf[fid].rotation @ np.asarray(point, dtype=float)).tolist()
        # [I, -skew(r)] @ [J_v; J_w]
        mix = np.array(((1.0, 0.0, 0.0, 0.0, z, -y), (0.0, 1.0, 0.0, -z, 0.0, x),
                        (0.0, 0.0, 1.0, y, -x, 0.0)))
        return mix @ jac

    def inertia(self, q: Any = None) -> np.ndarray:
        """(n, n) joint-space inertia B(q) [kg m^2 / kg] by CRBA, symmetrised; q defaults to self.q.

        Uses its own pinocchio data, so the cached kinematics of :meth:`update` are untouched.
        """
        if q is None:
            q = self.q
        else:
            q = np.asarray(q, dtype=float)
            if q.shape != self._shape or not np.isfinite(q).all():
                raise InputError("q", f"length {self.n}, finite", f"{q.tolist()}")
        upper = np.triu(pin.crba(self.model, self._dyn_data, q))
        return upper + np.triu(upper, 1).T

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """(n,) uniform sample within the position limits.

        Unlimited revolute joints are drawn in [-pi, pi], unlimited prismatic ones in [-1, 1] m.
        """
        lo = np.where(np.isfinite(self.lower_position_limits), self.lower_position_limits,
                      np.where(self._revolute, -np.pi, -1.0))
        hi = np.where(np.isfinite(self.upper_position_limits), self.upper_position_limits,
                      np.where(self._revolute, np.pi, 1.0))
        return rng.uniform(lo, hi)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, ee={self.default_frame!r})"


def _lock(model: pin.Model, locked: Sequence[str] | Mapping[str, float]) -> pin.Model:
    """A reduced model with the ``locked`` joints fixed (neutral clipped into limits, or given)."""
    return pin.buildReducedModel(model, *lock_plan(model, locked))


def lock_plan(model: pin.Model, locked: Sequence[str] | Mapping[str, float]
              ) -> tuple[list[int], np.ndarray]:
    """(joint ids to lock, reference q) for ``pin.buildReducedModel`` (also of a geometry model).

    Raises:
        UnknownNameError: a locked joint is not in the model.
    """
    known = [str(n) for n in model.names[1:]]
    q_ref = np.clip(pin.neutral(model), model.lowerPositionLimit, model.upperPositionLimit)
    ids = []
    for jname in locked:
        if not model.existJointName(jname):
            raise UnknownNameError("joint", jname, known)
        jid = model.getJointId(jname)
        if isinstance(locked, Mapping):
            idx, nq = model.idx_qs[jid], model.nqs[jid]
            q_ref[idx:idx + nq] = float(locked[jname])
        ids.append(jid)
    return ids, q_ref
