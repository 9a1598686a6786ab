"""The collision scene of a robot: its bodies, the obstacles, and the distances of a cycle.

One :class:`pinocchio.GeometryModel` holds the robot's bodies (on their joints) and the
obstacles (on the universe joint, their pose in the placement). The placements follow the
robot's last ``update(q)``: :meth:`CollisionScene.refresh` calls
``pinocchio.updateGeometryPlacements`` on the robot's data (the joint placements of that pass,
no second forward kinematics), once per robot stamp and obstacle move.

:meth:`CollisionScene.distances` gives, for a set of pairs, the ones closer than a threshold,
nearest first: the distance ``d`` [m] (coal's signed distance minus the robot bodies'
padding; negative when the bodies overlap), the witness points on both bodies and the unit
normal ``n`` from body a to body b [world]. Far pairs are culled first by the bounding spheres
of the bodies (coal's local AABB centre and radius).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from controller.collision.geometry import RobotBodies, robot_bodies
from controller.collision.shapes import ObstacleSpec, quaternion_rotation
from controller.errors import InputError, UnknownNameError
from controller.robot import Robot

_compute_distance = pin.computeDistance


def _first(item: tuple) -> float:
    return item[0]


class PairDistance(NamedTuple):
    """One pair's distance at the robot's last update.

    Attributes:
        pair: index of the pair in :attr:`CollisionScene.pairs`.
        distance: signed distance [m], paddings taken off (< 0: overlapping).
        point_a, point_b: witness points [m, world] on body a and body b.
        normal: (3,) unit vector from body a towards body b [world].
    """

    pair: int
    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray


class CollisionScene:
    """A robot's collision bodies and the obstacles around it.

    Args:
        robot: the robot (its model and data are read, never updated here).
        obstacles: the obstacles (names unique).
        bodies: the robot's bodies (default: :func:`~controller.collision.geometry.robot_bodies`
            with ``padding``; required radii for a DH robot come through ``bodies``).
        padding: body padding [m] when ``bodies`` is not given.

    Attributes:
        n_bodies: number of robot bodies (geometry indices 0..n_bodies-1).
        obstacle_names: the obstacles in order (geometry index ``n_bodies + k``).
        links: the link name of each robot body.
        pairs: every pair ``(a, b)`` of geometry indices (a a robot body, b an obstacle or a
            robot body); ``self_pair[k]`` tells which.
    """

    def __init__(self, robot: Robot, obstacles: Sequence[ObstacleSpec] = (), *,
                 bodies: RobotBodies | None = None, padding: float = 0.0) -> None:
        self.robot = robot
        self.bodies = bodies if bodies is not None else robot_bodies(robot, padding=padding)
        self.n_bodies = len(self.bodies.objects)
        self.links = list(self.bodies.links)
        gm = pin.GeometryModel()
        for obj in self.bodies.objects:
            gm.addGeometryObject(obj)
        self.obstacles: dict[str, ObstacleSpec] = {}
        self.obstacle_names: list[str] = []
        for spec in obstacles:
            if spec.name in self.obstacles:
                raise InputError("obstacles", "unique names", f"{spec.name!r} used twice")
            self.obstacles[spec.name] = spec
            self.obstacle_names.append(spec.name)
            gm.addGeometryObject(pin.GeometryObject(spec.name, 0, spec.placement(),
                                                    spec.geometry()))
        self._index = {name: self.n_bodies + k for k, name in enumerate(self.obstacle_names)}
        #: (number of obstacles, 3) linear velocities [m/s, world], geometry ``n_bodies + k``
        self.velocities = np.zeros((len(self.obstacle_names), 3))
        pairs = [(a, self._index[o]) for o in self.obstacle_names for a in range(self.n_bodies)]
        n_obstacle_pairs = len(pairs)
        pairs += list(self.bodies.self_pairs)
        for a, b in pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        self.pairs = pairs
        self.self_pair = np.arange(len(pairs)) >= n_obstacle_pairs
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        for req in self.geometry_data.distanceRequests:
            req.enable_signed_distance = True
        pad = np.zeros(gm.ngeoms)
        pad[:self.n_bodies] = self.bodies.padding
        self._pad = pad[np.array([a for a, _ in pairs], dtype=int)] \
            + pad[np.array([b for _, b in pairs], dtype=int)] if pairs else np.zeros(0)
        self._pa = np.array([a for a, _ in pairs], dtype=int)
        self._pb = np.array([b for _, b in pairs], dtype=int)
        self._build_groups()
        self._stamp = -1
        self._version = 0
        self._seen_version = -1
        self._selection: tuple | None = None

    def _build_groups(self) -> None:
        """Bounding spheres for culling: one per geometry, its centre in the parent joint."""
        gm = self.geometry_model
        centres, radii = [], []
        for i, obj in enumerate(gm.geometryObjects):
            g = obj.geometry
            g.computeLocalAABB()
            r = float(g.aabb_radius)
            if not np.isfinite(r) or r > 1e6:  # a halfspace: never culled (NaN gap)
                centres.append(np.zeros(3))
                radii.append(np.inf)
            else:
                centre = np.array(g.aabb_center)  # an obstacle's: in its own frame (moves)
                centres.append(obj.placement.act(centre) if i < self.n_bodies else centre)
                radii.append(r)
        self._local = np.array(centres)  # body: in its joint's frame; obstacle: in its own
        self._radius = np.array(radii)
        self._world = self._local.copy()  # bodies on the universe joint stay as they are
        joints = [int(o.parentJoint) for o in gm.geometryObjects[:self.n_bodies]]
        self._moving_joints = sorted({j for j in joints if j > 0})
        self._moving_bodies = np.array([i for i, j in enumerate(joints) if j > 0], dtype=int)
        slot = {j: k for k, j in enumerate(self._moving_joints)}
        self._body_slot = np.array([slot[joints[i]] for i in self._moving_bodies], dtype=int)
        self._moving_local = self._local[self._moving_bodies]
        for name in self.obstacle_names:
            self._place(name)

    def _place(self, name: str) -> None:
        idx = self._index[name]
        m = self.geometry_model.geometryObjects[idx].placement
        self._world[idx] = m.act(self._local[idx])

    # ------------------------------------------------------------------ selection
    def select_pairs(self, *, obstacles: str | Iterable[str] = "all", self_collision: bool = True,
                     links: str | Iterable[str] = "all") -> np.ndarray:
        """Indices of the pairs with the named obstacles / self pairs, on the named links.

        Raises:
            UnknownNameError: an unknown obstacle or link (the known ones listed).
        """
        if obstacles == "all":
            obs = set(self._index.values())
        else:
            obs = set()
            for name in obstacles:
                if name not in self._index:
                    raise UnknownNameError("obstacle", name, self.obstacle_names)
                obs.add(self._index[name])
        if links == "all":
            bodies = set(range(self.n_bodies))
        else:
            bodies = set()
            for name in links:
                found = [i for i, link in enumerate(self.links) if link == name]
                if not found:
                    raise UnknownNameError("link", name, sorted(set(self.links)))
                bodies.update(found)
        keep = []
        for k, (a, b) in enumerate(self.pairs):
            if self.self_pair[k]:
                if self_collision and (a in bodies or b in bodies):
                    keep.append(k)
            elif b in obs and a in bodies:
                keep.append(k)
        return np.array(keep, dtype=int)

    # ------------------------------------------------------------------ obstacles
    def set_pose(self, name: str, position: Sequence[float],
                 quaternion: Sequence[float] = (0.0, 0.0, 0.0, 1.0), *,
                 velocity: Sequence[float] | None = None) -> None:
        """Move obstacle ``name`` to ``position`` [m, world], ``quaternion`` ``[x, y, z, w]``.

        ``velocity`` [m/s, world] is the obstacle's linear velocity from now on (the collision
        task's rows anticipate it); None keeps the current one (0 unless set).

        Raises:
            UnknownNameError: no such obstacle. InputError: a non-finite position / velocity,
            a quaternion of norm 0.
        """
        idx = self._index.get(name)
        if idx is None:
            raise UnknownNameError("obstacle", name, self.obstacle_names)
        p = np.asarray(position, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise InputError(f"obstacle {name!r} position", "3 finite numbers [m]", position)
        R = quaternion_rotation(quaternion, f"obstacle {name!r} quaternion")
        if velocity is not None:
            self.set_velocity(name, velocity)
        self.geometry_model.geometryObjects[idx].placement = pin.SE3(R, p)
        self._place(name)
        self._version += 1

    def set_velocity(self, name: str, velocity: Sequence[float]) -> None:
        """Set obstacle ``name``'s linear velocity [m/s, world] (InputError if not 3 finite)."""
        idx = self._index.get(name)
        if idx is None:
            raise UnknownNameError("obstacle", name, self.obstacle_names)
        v = np.asarray(velocity, dtype=float).reshape(-1)
        if v.shape != (3,) or not np.isfinite(v).all():
            raise InputError(f"obstacle {name!r} velocity", "3 finite numbers [m/s]", velocity)
        self.velocities[idx - self.n_bodies] = v

    def pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), p (3,) [m]) of obstacle ``name`` in the world."""
        idx = self._index.get(name)
        if idx is None:
            raise UnknownNameError("obstacle", name, self.obstacle_names)
        m = self.geometry_model.geometryObjects[idx].placement
        return m.rotation.copy(), m.translation.copy()

    # ------------------------------------------------------------------ per cycle
    def refresh(self) -> None:
        """Body placements from the robot's last update (once per robot stamp / obstacle move)."""
        robot = self.robot
        if self._stamp == robot.stamp and self._seen_version == self._version:
            return
        pin.updateGeometryPlacements(robot.model, robot.data, self.geometry_model,
                                     self.geometry_data)
        if self._moving_joints:
            oMi = robot.data.oMi
            H = np.array([oMi[j].homogeneous for j in self._moving_joints])[self._body_slot]
            self._world[self._moving_bodies] = np.einsum(
                "bij,bj->bi", H[:, :3, :3], self._moving_local) + H[:, :3, 3]
        self._stamp, self._seen_version = robot.stamp, self._version

    def distances(self, pairs: np.ndarray, threshold: float, *, limit: int | None = None
                  ) -> list[PairDistance]:
        """The pairs of ``pairs`` with ``distance < threshold`` [m], nearest first (``limit``).

        Call after ``robot.update(q)``; :meth:`refresh` runs here when needed.
        """
        self.refresh()
        if pairs.size == 0:
            return []
        sel = self._selection
        if sel is None or sel[0] is not pairs:  # per-selection index arrays, built once
            sel = self._selection = (pairs, self._pa[pairs], self._pb[pairs], self._pad[pairs],
                                     self._radius[self._pa[pairs]] + self._radius[self._pb[pairs]])
        _, a, b, pad_sel, reach = sel
        diff = self._world[a] - self._world[b]
        # (an unbounded body, a halfspace, has radius inf: gap -inf, never culled; no pair
        # has two unbounded bodies, so no inf - inf)
        gap = np.sqrt(np.einsum("ij,ij->i", diff, diff)) - reach - pad_sel
        near = pairs[gap < threshold]
        gm, gd, pad = self.geometry_model, self.geometry_data, self._pad
        found = []
        for k in near.tolist():
            res = _compute_distance(gm, gd, k)
            d = res.min_distance - pad[k]
            if d < threshold:
                found.append((d, k, res))
        found.sort(key=_first)
        if limit is not None:
            del found[limit:]
        out = []
        for d, k, res in found:
            pa, pb = res.getNearestPoint1(), res.getNearestPoint2()
            n = res.normal
            nx, ny, nz = n.tolist()
            norm2 = nx * nx + ny * ny + nz * nz
            if abs(norm2 - 1.0) > 1e-12:  # coal's normal is a unit vector, except at contact
                if norm2 < 1e-24:  # touching at one point: the normal from the witness points
                    n = pb - pa
                    norm2 = max(float(n.dot(n)), 1e-24)
                n = n / math.sqrt(norm2)
            out.append(PairDistance(k, d, pa, pb, n))
        return out

    def min_distance(self, pairs: np.ndarray | None = None) -> float:
        """The smallest distance [m] over ``pairs`` (default all) at the robot's last update."""
        pairs = np.arange(len(self.pairs)) if pairs is None else pairs
        found = self.distances(pairs, np.inf)
        return found[0].distance if found else np.inf
