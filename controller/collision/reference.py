"""The readable per-pair reference of the collision distances and rows.

:meth:`CollisionScene.nearest <controller.collision.scene.CollisionScene.nearest>` and
:meth:`CollisionTask.fill <tasks.collision.CollisionTask.fill>` run the compiled kernel
(``_kernel.pyx``: culling by bounding spheres, all rows in one call) every cycle; these two
functions compute the same numbers one pair at a time (one ``pinocchio.computeDistance`` and
one ``pinocchio.getJointJacobian`` per pair, no culling, no masks). They run instead when the
kernel is not compiled; ``tests/test_collision.py`` checks that both agree to 1e-12.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from controller.collision.pairs import PairDistance


def reference_distances(scene: Any, pairs: np.ndarray, threshold: float, *,
                        limit: int | None = None) -> list[PairDistance]:
    """The pairs of ``pairs`` with distance < ``threshold`` [m], nearest first, one by one."""
    scene.refresh()
    found = []
    for k in pairs.tolist():
        res = pin.computeDistance(scene.geometry_model, scene.geometry_data, k)
        d = res.min_distance - float(scene._pad[k])
        if d < threshold:
            found.append((d, k, res))
    found.sort(key=lambda item: item[0])  # stable: ties keep the pair order
    out = []
    for d, k, res in found[:limit]:
        pa, pb, n = res.getNearestPoint1(), res.getNearestPoint2(), np.array(res.normal)
        norm2 = float(n @ n)
        if abs(norm2 - 1.0) > 1e-12:  # coal's normal is a unit vector, except at contact
            if norm2 < 1e-24:  # touching at one point: the normal from the witness points
                n = pb - pa
                norm2 = max(float(n @ n), 1e-24)
            n = n / math.sqrt(norm2)
        out.append(PairDistance(k, d, pa, pb, n))
    return out


def reference_rows(task: Any, robot: Any, active: list[PairDistance] | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, lower, upper) of a :class:`~tasks.collision.CollisionTask`, one pair at a time.

    Row ``n^T (J_b(p_b) - J_a(p_a))`` with ``J(p) = J_v - [p - p_joint]x J_w`` of the body's
    joint (pinocchio ``LOCAL_WORLD_ALIGNED`` joint Jacobian; zero for an obstacle), lower bound
    ``gain (d_s - d) - n^T v_b`` (``v_b`` a moving obstacle's velocity), upper ``+inf``;
    ``active``: the pairs (default: :func:`reference_distances` of the task's).
    """
    scene = task.scene
    A = np.zeros((task.max_rows, robot.n))
    lower, upper = np.full(task.max_rows, -np.inf), np.full(task.max_rows, np.inf)
    if active is None:
        active = reference_distances(scene, task.pairs, task.influence_distance,
                                     limit=task.max_rows)

    def point_jacobian(geom: int, p: np.ndarray) -> np.ndarray:
        joint = int(scene.geometry_model.geometryObjects[geom].parentJoint)
        if joint == 0:
            return np.zeros((3, robot.n))
        J = pin.getJointJacobian(robot.model, robot.data, joint,
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).reshape(6, -1)
        r = p - robot.data.oMi[joint].translation
        return J[:3] - pin.skew(r) @ J[3:]

    for row, res in enumerate(active):
        a, b = scene.pairs[res.pair]
        A[row] = res.normal @ (point_jacobian(b, res.point_b) - point_jacobian(a, res.point_a))
        lower[row] = task.gain * (task.safety_distance - res.distance)
        if b >= scene.n_bodies:
            lower[row] -= res.normal @ scene.velocities[b - scene.n_bodies]
    return A, lower, upper
