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

from controller.collision.pairs import NO_PAIRS, NearPairs, PairDistance
from controller.collision.reference import reference_distances, reference_rows
from controller.collision.scene import CollisionScene
from controller.errors import InputError
from tasks import _common as c
from tasks.base import Task

try:  # the compiled rows (setup.py); without it, the per-pair reference runs
    from controller.collision._kernel import damper_rows as _damper_rows
except ImportError:  # pragma: no cover - exercised where no C compiler is found
    _damper_rows = None
COMPILED_KERNEL = _damper_rows is not None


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
        # per pair of the scene: (2, n) the columns of the joint Jacobians that move its
        # bodies, signed (-1 for body a, +1 for body b; none for an obstacle or a body on the
        # universe), and its obstacle (or -1)
        model, gm, scene = robot.model, task.scene.geometry_model, task.scene
        support = np.zeros((gm.ngeoms, robot.n))
        for g, obj in enumerate(gm.geometryObjects):
            for joint in list(model.supports[int(obj.parentJoint)])[1:]:
                j = model.joints[joint]
                support[g, j.idx_v:j.idx_v + j.nv] = 1.0
        ends = scene.pairs_array
        task._signed_support = np.ascontiguousarray(
            np.stack([-support[ends[:, 0]], support[ends[:, 1]]], axis=1))
        task._obstacle = np.where(ends[:, 1] >= scene.n_bodies, ends[:, 1] - scene.n_bodies,
                                  -1).astype(np.int64)
        #: the pairs of the last fill, nearest first (arrays; :attr:`active` as a list)
        task.nearest: NearPairs = NO_PAIRS

    @property
    def active(self) -> list[PairDistance]:
        """The pairs of the last fill, nearest first (:class:`PairDistance`, one per row)."""
        return self.nearest.as_list()

    @property
    def dim(self) -> int:
        """Number of rows: ``max_rows`` (the unused ones inactive)."""
        return self.max_rows

    def fill(self, robot: Any, A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """The rows of the nearest active pairs (see the module doc); the rest inactive.

        Row ``n^T (J_b(p_b) - J_a(p_a))`` from the world-frame spatial Jacobian of every joint
        that ``Robot.update`` left in ``robot.data.J`` (pinocchio ``WORLD``: ``v(p) = v_o + w x
        p``, so ``n . v(p) = [n, p x n] . J``) on the columns of each body's joint support, in
        one compiled call (``controller/collision/_kernel.pyx``). Without the compiled kernel,
        the same numbers one pair at a time: :func:`controller.collision.reference.reference_rows`.
        """
        if not COMPILED_KERNEL:
            active = reference_distances(self.scene, self.pairs, self.influence_distance,
                                         limit=self.max_rows)
            self.nearest = NearPairs.from_list(active)
            A[...], lower[...], upper[...] = reference_rows(self, robot, active)
            return
        near = self.scene.nearest(self.pairs, self.influence_distance, limit=self.max_rows)
        self.nearest = near
        velocities = self.scene.velocities
        _damper_rows(near.points, near.normal, near.distance, near.pair, self._signed_support,
                     robot.data.J.reshape(6, -1), self.gain, self.safety_distance,
                     self._obstacle, velocities, bool(velocities.any()), A, lower, upper)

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
        out[:self.nearest.pair.size] = self.safety_distance - self.nearest.distance
        return out
