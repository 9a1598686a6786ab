"""Obstacle shapes: a validated description and the coal geometry built from it.

Shapes (lengths in m, every pose in the world frame, quaternion ``[x, y, z, w]``):

* ``sphere``: ``radius``;
* ``box``: ``size`` = full extents ``[x, y, z]`` along the obstacle's axes;
* ``capsule``: ``radius`` and ``length`` (of the segment between the two half-spheres, along the
  obstacle's z axis, centred on ``position``);
* ``cylinder``: ``radius`` and ``length`` (along the obstacle's z axis, centred);
* ``halfspace``: the solid ``{x : normal . x <= offset}`` (``normal`` in the obstacle's axes,
  normalised here; with the default pose, the world's), so the robot stays on the side the
  normal points to.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from controller.errors import InputError

SHAPES = ("sphere", "box", "capsule", "cylinder", "halfspace")
#: the parameters each shape needs (beyond name, shape, position, quaternion)
SHAPE_PARAMETERS: dict[str, tuple[str, ...]] = {
    "sphere": ("radius",),
    "box": ("size",),
    "capsule": ("radius", "length"),
    "cylinder": ("radius", "length"),
    "halfspace": ("normal", "offset"),
}
_ALL_PARAMETERS = ("radius", "size", "length", "normal", "offset")


def _vector(value: Any, n: int, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1) if value is not None else None
    if arr is None or arr.size != n or not np.isfinite(arr).all():
        raise InputError(what, f"{n} finite numbers", value)
    return arr


def _length(value: Any, what: str, *, positive: bool = True) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(what, "a number [m]", value) from None
    if not math.isfinite(x) or (x <= 0.0 if positive else x < 0.0):
        raise InputError(what, "a finite number > 0 [m]" if positive else
                         "a finite number >= 0 [m]", value)
    return x


def quaternion_rotation(quaternion: Any, what: str = "quaternion") -> np.ndarray:
    """(3, 3) rotation of a quaternion ``[x, y, z, w]`` (normalised; norm 0 is an InputError)."""
    x, y, z, w = _vector(quaternion, 4, what).tolist()
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm < 1e-9:
        raise InputError(what, "a quaternion [x, y, z, w] of norm > 0", quaternion)
    return pin.Quaternion(w / norm, x / norm, y / norm, z / norm).toRotationMatrix()


@dataclass(frozen=True)
class ObstacleSpec:
    """One obstacle, validated at construction (an :class:`InputError` names the field).

    Args:
        name: unique name (also the stream key ``<ns>/obstacle/<name>``).
        shape: one of :data:`SHAPES`.
        radius: sphere / capsule / cylinder radius [m], > 0.
        size: box full extents (3,) [m], each > 0.
        length: capsule segment / cylinder length [m], >= 0 for a capsule, > 0 for a cylinder.
        normal: halfspace normal (3,), towards the free side (normalised).
        offset: halfspace offset [m]: the solid is ``normal . x <= offset``.
        position: (3,) [m, world].
        quaternion: (4,) ``[x, y, z, w]`` orientation in the world.
    """

    name: str
    shape: str
    radius: float | None = None
    size: Sequence[float] | None = None
    length: float | None = None
    normal: Sequence[float] | None = None
    offset: float | None = None
    position: Sequence[float] = (0.0, 0.0, 0.0)
    quaternion: Sequence[float] = (0.0, 0.0, 0.0, 1.0)
    rotation: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Check every field (the shape's parameters present and in range, no foreign one)."""
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise InputError("name", "a non-empty string without '/'", self.name)
        if self.shape not in SHAPES:
            raise InputError("shape", "one of " + ", ".join(SHAPES), self.shape)
        needed = SHAPE_PARAMETERS[self.shape]
        for key in _ALL_PARAMETERS:
            given = getattr(self, key) is not None
            if key in needed and not given:
                raise InputError(key, f"a value (a {self.shape} needs "
                                 + ", ".join(needed) + ")", None)
            if key not in needed and given:
                raise InputError(key, f"not given for a {self.shape} (it takes "
                                 + ", ".join(needed) + ")", getattr(self, key))
        put = object.__setattr__
        if self.radius is not None:
            put(self, "radius", _length(self.radius, "radius"))
        if self.length is not None:
            put(self, "length", _length(self.length, "length",
                                        positive=self.shape == "cylinder"))
        if self.size is not None:
            size = _vector(self.size, 3, "size")
            if (size <= 0.0).any():
                raise InputError("size", "3 numbers > 0 [m]", size.tolist())
            put(self, "size", tuple(size.tolist()))
        if self.normal is not None:
            normal = _vector(self.normal, 3, "normal")
            norm = float(np.linalg.norm(normal))
            if norm < 1e-9:
                raise InputError("normal", "a vector of norm > 0", normal.tolist())
            put(self, "normal", tuple((normal / norm).tolist()))
        if self.offset is not None:
            offset = float(self.offset)
            if not math.isfinite(offset):
                raise InputError("offset", "a finite number [m]", self.offset)
            put(self, "offset", offset)
        put(self, "position", tuple(_vector(self.position, 3, "position").tolist()))
        put(self, "rotation", quaternion_rotation(self.quaternion))
        put(self, "quaternion", tuple(_vector(self.quaternion, 4, "quaternion").tolist()))

    def geometry(self) -> coal.CollisionGeometry:
        """The coal geometry of the shape, in the obstacle's own frame."""
        if self.shape == "sphere":
            return coal.Sphere(self.radius)
        if self.shape == "box":
            return coal.Box(*self.size)
        if self.shape == "capsule":
            return coal.Capsule(self.radius, self.length)  # coal takes the full length
        if self.shape == "cylinder":
            return coal.Cylinder(self.radius, self.length)
        return coal.Halfspace(np.array(self.normal), self.offset)

    def placement(self) -> pin.SE3:
        """The configured pose in the world."""
        return pin.SE3(self.rotation, np.array(self.position))
