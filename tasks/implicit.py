"""Implicit task: keep a point fixed on a link on a curve or surface ``f(p) = 0``.

Each constraint ``f_k`` gives one row, exactly ``grad f_k(p)^T J_p(q)`` (no normalisation), with
right-hand side ``-gain * f_k(p)``, so ``d f_k / dt = -gain * f_k`` in closed loop. ``p`` is the
world position of the point [m] and ``J_p`` its world-aligned linear Jacobian.

Shapes (``c`` = ``center``, ``n`` = unit ``normal``, ``r`` = radius):

* ``sphere``: ``f = ||p - c||^2 - r^2`` [m^2], one row ``2 (p - c)^T J_p``.
* ``plane``: ``f = n . (p - c)`` [m] (signed distance, ``c`` a point of the plane), one row
  ``n^T J_p``.
* ``circle`` with ``planar: true``: for a point moving in the circle's plane (planar arms):
  ``f = ||P (p - c)||^2 - r^2`` with ``P = I - n n^T``, one row ``2 (P (p - c))^T J_p``. For the
  seed's ``x^2 + (y - 1.5)^2 = 0.75`` this is ``(2 x, 2 (y - 1.5), 0) J_p``.
* ``circle`` with ``planar: false`` (3-D circle = sphere of radius r about c intersected with the
  plane through c normal to n): two rows, the sphere row then the plane row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from controller.errors import InputError
from tasks import _common as c
from tasks.base import Task

SHAPES = ("sphere", "circle", "plane")


class ImplicitTask(Task):
    """Keep a point on a sphere, a circle or a plane, through ``grad f^T J_p qdot = -gain f``.

    Args:
        name: task name.
        robot: the robot.
        shape: ``"sphere"``, ``"circle"`` or ``"plane"``.
        frame: frame the point is fixed in (default ``robot.default_frame``).
        offset: (3,) point coordinates in ``frame`` [m].
        center: (3,) [m, world]: centre of the sphere / circle, or a point of the plane.
        radius: radius [m] (sphere, circle), > 0; give this or ``radius_squared``.
        radius_squared: squared radius [m^2] (sphere, circle), > 0, e.g. 0.75 for the seed.
        normal: (3,) plane normal (plane, circle; normalised here) [world]; default ``[0, 0, 1]``.
        planar: circle only: one in-plane row (True) or two rows sphere + plane (False).
        gain: gain on ``f`` [1/s], >= 0.

    Run-time targets: ``center`` (3 floats, m): moves the shape. ``reset_target()`` keeps the
    shape where it is (the constraint itself is the safe reference).
    """

    target_fields: ClassVar[Mapping[str, int]] = {"center": 3}

    def __init__(
        self,
        name: str,
        robot: Any,
        *,
        shape: str,
        frame: str | None = None,
        offset: Sequence[float] = (0.0, 0.0, 0.0),
        center: Sequence[float] = (0.0, 0.0, 0.0),
        radius: float | None = None,
        radius_squared: float | None = None,
        normal: Sequence[float] = (0.0, 0.0, 1.0),
        planar: bool = False,
        gain: float = 1.0,
    ) -> None:
        super().__init__(name, gain=c.check_gain(gain))
        if shape not in SHAPES:
            raise InputError("shape", f"one of {list(SHAPES)}", repr(shape))
        if not isinstance(planar, bool):
            raise InputError("planar", "true or false", repr(planar))
        self.shape = shape
        self.frame, self._fid = c.frame_id(robot, frame)
        off = c.vector(offset, 3, "offset")
        self._offset = off if np.any(off != 0.0) else None
        self._kin = c.PointKinematics(self._fid, self._offset)
        self.center = c.vector(center, 3, "center")
        self.normal = c.unit_vector(normal, "normal")
        self.r2 = 0.0
        if shape == "plane":
            for key, val in (("radius", radius), ("radius_squared", radius_squared)):
                if val is not None:
                    raise InputError(key, "no radius for a plane", val)
            if planar:
                raise InputError("planar", "false for a plane (planar is a circle option)", True)
        else:
            if (radius is None) == (radius_squared is None):
                raise InputError("radius", "exactly one of radius / radius_squared",
                                 f"radius={radius}, radius_squared={radius_squared}")
            if radius is not None:
                self.r2 = c.number(radius, "radius", minimum=0.0, strict=True) ** 2
            else:
                self.r2 = c.number(radius_squared, "radius_squared", minimum=0.0, strict=True)
            if shape == "sphere" and planar:
                raise InputError("planar", "false for a sphere (planar is a circle option)", True)
        self.planar = planar
        self._P = np.eye(3) - np.outer(self.normal, self.normal)
        self._dim = 2 if shape == "circle" and not planar else 1

    @property
    def dim(self) -> int:
        """Number of rows: 2 for a 3-D circle (sphere row, plane row), else 1."""
        return self._dim

    def _f_and_grad(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constraint values f (dim,) and their gradients (dim, 3) at the world point p."""
        d = p - self.center
        if self.shape == "plane":
            return np.array([self.normal @ d]), self.normal.reshape(1, 3)
        if self.shape == "circle" and self.planar:
            dp = self._P @ d
            return np.array([dp @ dp - self.r2]), (2.0 * dp).reshape(1, 3)
        f_sphere = d @ d - self.r2
        if self.shape == "sphere":
            return np.array([f_sphere]), (2.0 * d).reshape(1, 3)
        return np.array([f_sphere, self.normal @ d]), np.vstack((2.0 * d, self.normal))

    def value(self, robot: Any) -> np.ndarray:
        """Constraint values ``f(p)`` (dim,) [m^2 for sphere/circle rows, m for plane rows]."""
        return self._f_and_grad(self._kin(robot)[0])[0]

    def error(self, robot: Any) -> np.ndarray:
        """``-f(p)`` (so the rows' right-hand side is ``gain * error = -gain f``)."""
        return -self.value(robot)

    def jacobian(self, robot: Any) -> np.ndarray:
        """(dim, n) rows ``grad f(p)^T J_p(q)``."""
        p, jac = self._kin(robot)
        return self._f_and_grad(p)[1] @ jac

    def _apply_target(self, key: str, value: np.ndarray) -> None:
        self.center = value.copy()
