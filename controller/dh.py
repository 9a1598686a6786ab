"""Denavit-Hartenberg tables turned into pinocchio models.

Standard DH convention: the transform from frame ``i-1`` to frame ``i`` is

    A_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)      (revolute joint i)
    A_i = Rz(theta_i) Tz(d_i + q_i) Tx(a_i) Rx(alpha_i)      (prismatic joint i)

Joint ``i`` moves about / along ``z_{i-1}``. Frame 0 (``"base"``) is the world frame. Lengths in
m, angles in rad, mass in kg, inertia in kg m^2. The pinocchio model is the only kinematics:
nothing else in redctl evaluates a DH table.
"""

from __future__ import annotations

import ast
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import pinocchio as pin

from controller.errors import ModelError

JOINT_TYPES = ("revolute", "prismatic")
_REQUIRED = ("alpha", "a", "d")
_BINOPS = (ast.Add, ast.Sub, ast.Mult, ast.Div)
_FIELDS = ("alpha", "a", "d", "theta", "type", "mass", "com", "inertia")


def _eval_expression(text: str) -> float | None:
    """Evaluate a tiny arithmetic expression of numbers and ``pi`` ("pi/2", "-0.5*pi"), or None."""
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        return None

    def ev(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
            v = ev(node.operand)
            return v if isinstance(node.op, ast.UAdd) else -v
        if isinstance(node, ast.BinOp) and isinstance(node.op, _BINOPS):
            lhs, rhs = ev(node.left), ev(node.right)
            if isinstance(node.op, ast.Add):
                return lhs + rhs
            if isinstance(node.op, ast.Sub):
                return lhs - rhs
            if isinstance(node.op, ast.Mult):
                return lhs * rhs
            return lhs / rhs
        raise ValueError("unsupported")

    try:
        return ev(tree)
    except (ValueError, ZeroDivisionError):
        return None


def _number(value: Any, where: str) -> float:
    """A finite float from a number or a ``pi`` expression string; ModelError naming ``where``."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        out = float(value)
    elif isinstance(value, str) and (parsed := _eval_expression(value)) is not None:
        out = parsed
    else:
        raise ModelError(f"{where}: expected a number, got {value!r}", field=where)
    if not math.isfinite(out):
        raise ModelError(f"{where}: expected a finite number, got {value!r}", field=where)
    return out


def _vector3(value: Any, where: str) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ModelError(f"{where}: expected 3 numbers, got {value!r}", field=where)
    x, y, z = (_number(v, f"{where}[{k}]") for k, v in enumerate(value))
    return x, y, z


def _inertia3x3(value: Any, where: str) -> tuple[tuple[float, ...], ...]:
    """A symmetric positive semi-definite 3x3 matrix from 3x3 nested numbers or a diagonal."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ModelError(
            f"{where}: expected a 3x3 matrix or 3 diagonal values, got {value!r}", field=where)
    if all(isinstance(v, (numbers.Real, str)) for v in value):
        diag = _vector3(value, where)
        mat = np.diag(diag)
    else:
        rows = []
        for r, row in enumerate(value):
            rows.append(_vector3(row, f"{where}[{r}]"))
        mat = np.array(rows)
    scale = max(1.0, float(np.abs(mat).max()))
    if not np.allclose(mat, mat.T, rtol=0.0, atol=1e-9 * scale):
        raise ModelError(f"{where}: expected a symmetric matrix, got {mat.tolist()}", field=where)
    mat = 0.5 * (mat + mat.T)
    if np.linalg.eigvalsh(mat).min() < -1e-12 * scale:
        raise ModelError(
            f"{where}: expected a positive semi-definite matrix, got {mat.tolist()}", field=where)
    return tuple(tuple(float(x) for x in row) for row in mat)


@dataclass(frozen=True)
class DHJoint:
    """One row of a standard DH table, with optional link dynamics.

    Attributes:
        alpha: link twist about x_i [rad].
        a: link length along x_i [m].
        d: link offset along z_{i-1} [m] (offset added to q for a prismatic joint).
        theta: joint-angle offset about z_{i-1} [rad] (added to q for a revolute joint).
        type: ``"revolute"`` or ``"prismatic"``.
        mass: link mass [kg], or None for a massless link.
        com: centre of mass of link i in DH frame i [m] (default origin when a mass is given).
        inertia: 3x3 inertia at the com, axes of DH frame i [kg m^2]; 3 numbers mean a diagonal.
    """

    alpha: float
    a: float
    d: float
    theta: float = 0.0
    type: str = "revolute"
    mass: float | None = None
    com: tuple[float, float, float] | None = None
    inertia: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        for name, value in _validated(self.__dict__, "DHJoint").items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_mapping(cls, row: Mapping[str, Any], *, where: str = "joint") -> DHJoint:
        """Build from ``{alpha, a, d[, theta, type, mass, com, inertia]}``; errors name where."""
        unknown = sorted(set(map(str, row)) - set(_FIELDS))
        if unknown:
            raise ModelError(
                f"{where}.{unknown[0]}: unknown field; expected one of {', '.join(_FIELDS)}",
                field=f"{where}.{unknown[0]}")
        for name in _REQUIRED:
            if name not in row:
                raise ModelError(f"{where}.{name}: missing field", field=f"{where}.{name}")
        values = {f.name: row.get(f.name, f.default) for f in fields(cls)}
        return cls(**_validated(values, where))

    @property
    def com_array(self) -> np.ndarray:
        """(3,) centre of mass in DH frame i [m] (zeros when unset)."""
        return np.zeros(3) if self.com is None else np.array(self.com)

    @property
    def inertia_matrix(self) -> np.ndarray:
        """(3, 3) inertia at the com in DH frame i [kg m^2] (zeros when unset)."""
        return np.zeros((3, 3)) if self.inertia is None else np.array(self.inertia)


def _validated(values: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Check and normalise the fields of one DH row; ModelError names ``where.field``."""
    out: dict[str, Any] = {}
    for name in ("alpha", "a", "d", "theta"):
        out[name] = _number(values[name], f"{where}.{name}")
    jtype = values["type"]
    if jtype not in JOINT_TYPES:
        raise ModelError(
            f"{where}.type: expected 'revolute' or 'prismatic', got {jtype!r}",
            field=f"{where}.type")
    out["type"] = jtype
    mass = values["mass"]
    if mass is None:
        for name in ("com", "inertia"):
            if values[name] is not None:
                raise ModelError(f"{where}.mass: required when {name} is given",
                                 field=f"{where}.mass")
        out.update(mass=None, com=None, inertia=None)
        return out
    out["mass"] = _number(mass, f"{where}.mass")
    if out["mass"] < 0.0:
        raise ModelError(f"{where}.mass: expected a number >= 0, got {mass!r}",
                         field=f"{where}.mass")
    com, inertia = values["com"], values["inertia"]
    out["com"] = (0.0, 0.0, 0.0) if com is None else _vector3(com, f"{where}.com")
    out["inertia"] = (((0.0,) * 3,) * 3 if inertia is None
                      else _inertia3x3(inertia, f"{where}.inertia"))
    return out


def as_dh_joints(joints: Sequence[DHJoint | Mapping[str, Any]]) -> tuple[DHJoint, ...]:
    """Normalise a DH table (DHJoint objects or mappings) to a tuple of DHJoint.

    Raises:
        ModelError: empty table, a row of the wrong kind, or a bad field (``joints[i].field``).
    """
    if isinstance(joints, (str, bytes, Mapping)) or not isinstance(joints, Sequence):
        raise ModelError(f"joints: expected a sequence of DH rows, got {joints!r}", field="joints")
    if len(joints) == 0:
        raise ModelError("joints: expected at least one DH row, got an empty table", field="joints")
    out = []
    for i, row in enumerate(joints):
        if isinstance(row, DHJoint):
            out.append(row)
        elif isinstance(row, Mapping):
            out.append(DHJoint.from_mapping(row, where=f"joints[{i}]"))
        else:
            raise ModelError(f"joints[{i}]: expected a DHJoint or a mapping, got {row!r}",
                             field=f"joints[{i}]")
    return tuple(out)


def dh_transform(joint: DHJoint) -> pin.SE3:
    """The constant part of A_i at q_i = 0: Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st = math.cos(joint.theta), math.sin(joint.theta)
    ca, sa = math.cos(joint.alpha), math.sin(joint.alpha)
    rot = np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])
    return pin.SE3(rot, np.array([joint.a * ct, joint.a * st, joint.d]))


def build_dh_model(joints: Sequence[DHJoint | Mapping[str, Any]], *, name: str = "dh") -> pin.Model:
    """A pinocchio model of a serial DH chain.

    Joint i is ``"joint{i}"`` (pinocchio RZ or PZ about z_{i-1}); its child placement is A_i(0).
    Frames: ``"base"`` (frame 0 = world), ``"link{i}"`` (DH frame i, i = 1..N), ``"ee"``
    (= frame N), plus pinocchio's joint frames ``"joint{i}"``. Link i's inertia is in DH frame i.
    """
    table = as_dh_joints(joints)
    model = pin.Model()
    model.name = name
    model.addFrame(pin.Frame("base", 0, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    parent, placement = 0, pin.SE3.Identity()
    for i, row in enumerate(table, start=1):
        jmodel = pin.JointModelRZ() if row.type == "revolute" else pin.JointModelPZ()
        jid = model.addJoint(parent, jmodel, placement, f"joint{i}")
        model.addJointFrame(jid)
        a_i = dh_transform(row)
        if row.mass is not None:
            body = pin.Inertia(row.mass, row.com_array, row.inertia_matrix)
            model.appendBodyToJoint(jid, body, a_i)
        model.addFrame(pin.Frame(f"link{i}", jid, a_i, pin.FrameType.OP_FRAME))
        parent, placement = jid, a_i
    model.addFrame(pin.Frame("ee", parent, placement, pin.FrameType.OP_FRAME))
    return model
