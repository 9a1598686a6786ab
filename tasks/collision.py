"""Collision avoidance: a velocity damper per close pair (obstacles and self collision).

For each pair (a, b) closer than the influence distance ``d_i``, the damper of Faverjon and
Tournassoud (as in Kanoun et al. and mink):

    d_dot = n^T (J_b(p_b) - J_a(p_a)) qdot >= -damping_speed (d - d_s) / (d_i - d_s)

with ``d`` the distance [m] (the robot's padding taken off), ``p_a``, ``p_b`` the witness points,
``n`` the unit normal from a to b, ``J(p)`` the world-aligned linear Jacobian of the point
fixed on the body (zero for an obstacle), ``d_s`` the safety distance. A pair inside ``d_s``
gets a positive lower bound: it is pushed apart. A moving obstacle (its velocity ``v_b`` set
on the scene, e.g. estimated from a streamed pose) adds ``n^T v_b`` to ``d_dot``: the bound
becomes ``-damping_speed (d - d_s) / (d_i - d_s) - n^T v_b``.

The level has a fixed number of rows, ``max_rows``: the closest active pairs, nearest first;
the rows left over are inactive (A = 0, bounds -inf..+inf), so the level's shape never changes.
The geometry is the robot's :class:`~controller.collision.CollisionScene` (``robot.collision``;
one without obstacles is attached when there is none).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from controller.collision.scene import CollisionScene
from controller.errors import InputError
from tasks import _common as c
from tasks.base import Task

_WORLD = pin.ReferenceFrame.WORLD


def _names(value: Any, what: str) -> str | list[str]:
    if value == "all":
        return "all"
    if isinstance(value, str) or not isinstance(value, Sequence) \
            or not all(isinstance(v, str) and v for v in value):
        raise InputError(what, "'all' or a list of names", value)
    return list(value)


class CollisionTask(Task):
    """Keep the robot's bodies ``safety_distance`` clear of obstacles and of each other.

    Args:
        name: task name.
        robot: the robot; ``robot.collision`` is its scene.
        obstacles: ``"all"`` or the obstacle names to avoid.
        self: also the robot's own pairs (self collision); YAML key ``self``.
        safety_distance: ``d_s`` [m], >= 0.
        influence_distance: ``d_i`` [m], > ``d_s``: pairs farther away give no row.
        damping_speed: the approach speed [m/s] allowed at ``d_i`` (> 0).
        links: ``"all"`` or the robot links (frame names of collision bodies) to watch.
        max_rows: the level's row count (the nearest pairs), >= 1.

    ``gain`` is ``damping_speed / (d_i - d_s)`` [1/s] (the bound is ``gain * (d_s - d)``).

    The first parameter is called ``task`` (not ``self``) so that ``self`` can be a YAML key.
    """

    kind = "inequality"
    #: rows left over are inactive (-inf..+inf): the stack sums such bounds quietly
    inactive_rows = True

    def __init__(task, name: str, robot: Any, *,
                 obstacles: Any = "all", self: bool = True, safety_distance: float = 0.02,
                 influence_distance: float = 0.15, damping_speed: float = 0.5,
                 links: Any = "all", max_rows: int = 12) -> None:
        if not isinstance(self, bool):
            raise InputError("self", "true or false", self)
        d_s = c.number(safety_distance, "safety_distance", minimum=0.0)
        d_i = c.number(influence_distance, "influence_distance")
        if d_i <= d_s:
            raise InputError("influence_distance", f"a distance > safety_distance ({d_s} m)",
                             d_i)
        speed = c.number(damping_speed, "damping_speed", minimum=0.0, strict=True)
        # the damper is ``gain * error`` with error = d_s - d and gain = speed / (d_i - d_s)
        super().__init__(name, gain=speed / (d_i - d_s))
        task.safety_distance, task.influence_distance, task.damping_speed = d_s, d_i, speed
        if isinstance(max_rows, bool) or not isinstance(max_rows, int) or max_rows < 1:
            raise InputError("max_rows", "an integer >= 1", max_rows)
        task.max_rows = max_rows
        if robot.collision is None:
            robot.collision = CollisionScene(robot)
        task.scene: CollisionScene = robot.collision
        task.pairs = task.scene.select_pairs(obstacles=_names(obstacles, "obstacles"),
                                             self_collision=self,
                                             links=_names(links, "links"))
        task.self_collision = self
        task._joints = [int(o.parentJoint) for o in task.scene.geometry_model.geometryObjects]
        #: the pairs of the last fill, nearest first (:class:`PairDistance`)
        task.active: list = []

    @property
    def dim(self) -> int:
        """Number of rows: ``max_rows`` (the unused ones inactive)."""
        return self.max_rows

    def fill(self, robot: Any, A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """The rows of the nearest active pairs (see the module doc); the rest inactive.

        Row ``n^T (J_b(p_b) - J_a(p_a))`` from the world-frame spatial joint Jacobians
        (pinocchio ``WORLD``: ``v(p) = v_o + w x p``, so ``n . v(p) = [n, p x n] . J``), one
        Jacobian read per joint.
        """
        active = self.scene.distances(self.pairs, self.influence_distance, limit=self.max_rows)
        self.active = active
        A[...] = 0.0
        lower[...] = -np.inf
        upper[...] = np.inf
        k = len(active)
        if not k:
            return
        pairs, joints, nb = self.scene.pairs, self._joints, self.scene.n_bodies
        ends = [pairs[res.pair] for res in active]
        # the Jacobians of the joints involved (slot 0: the universe, J = 0), one read each
        slots = {0: 0}
        owners = np.array([[slots.setdefault(joints[g], len(slots)) for g in pair]
                           for pair in ends])
        jac = np.zeros((len(slots), 6, robot.n))
        model, data = robot.model, robot.data
        for joint, slot in slots.items():
            if joint:
                jac[slot] = pin.getJointJacobian(model, data, joint, _WORLD).reshape(6, -1)
        normals = np.array([res.normal for res in active])
        mix = np.empty((2, k, 6))  # [n, p x n] at p_a and p_b
        mix[:, :, :3] = normals
        nx, ny, nz = normals[:, 0], normals[:, 1], normals[:, 2]
        for side, points in enumerate((np.array([res.point_a for res in active]),
                                       np.array([res.point_b for res in active]))):
            px, py, pz = points[:, 0], points[:, 1], points[:, 2]
            mix[side, :, 3] = py * nz - pz * ny
            mix[side, :, 4] = pz * nx - px * nz
            mix[side, :, 5] = px * ny - py * nx
        A[:k] = np.einsum("kc,kcn->kn", mix[1], jac[owners[:, 1]]) \
            - np.einsum("kc,kcn->kn", mix[0], jac[owners[:, 0]])
        bound = self.gain * (self.safety_distance - np.array([res.distance for res in active]))
        moving = [(row, b - nb) for row, (_a, b) in enumerate(ends) if b >= nb]
        if moving and self.scene.velocities.any():  # d_dot = n.(v_b - J_a qdot)
            rows, obs = zip(*moving)
            rows_a = np.array(rows)
            bound[rows_a] -= np.einsum("kc,kc->k", normals[rows_a],
                                       self.scene.velocities[np.array(obs)])
        lower[:k] = bound

    def jacobian(self, robot: Any) -> np.ndarray:
        """(max_rows, n): ``n^T (J_b - J_a)`` of the active pairs, zero rows after them."""
        A, lo, up = np.zeros((self.dim, robot.n)), np.zeros(self.dim), np.zeros(self.dim)
        self.fill(robot, A, lo, up)
        return A

    def bounds(self, robot: Any) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) [m/s]: the damper bound of the active rows, -inf..+inf after them."""
        A, lo, up = np.zeros((self.dim, robot.n)), np.zeros(self.dim), np.zeros(self.dim)
        self.fill(robot, A, lo, up)
        return lo, up

    def error(self, robot: Any) -> np.ndarray:
        """``d_s - d`` [m] of the active rows (positive inside the safety distance), 0 after."""
        self.fill(robot, np.zeros((self.dim, robot.n)), np.zeros(self.dim), np.zeros(self.dim))
        out = np.zeros(self.dim)
        for row, res in enumerate(self.active):
            out[row] = self.safety_distance - res.distance
        return out
