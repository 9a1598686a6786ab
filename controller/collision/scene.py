"""The collision scene of a robot: its bodies, the obstacles, and the distances of a cycle.

One :class:`pinocchio.GeometryModel` holds the robot's bodies (on their joints) and the
obstacles (on the universe joint, their pose in the placement). The placements follow the
robot's last ``update(q)``: :meth:`CollisionScene.refresh` calls
``pinocchio.updateGeometryPlacements`` on the robot's data (the joint placements of that pass,
no second forward kinematics), once per robot stamp and obstacle move.

:meth:`CollisionScene.nearest` (arrays, :class:`~controller.collision.pairs.NearPairs`) and
:meth:`CollisionScene.distances` (a list) give, for a set of pairs, the ones closer than a
threshold, nearest first: the distance ``d`` [m] (coal's signed distance minus the robot
bodies' padding; negative when the bodies overlap), the witness points on both bodies and the
unit normal ``n`` from body a to body b [world]. Far pairs are culled first by the bounding
spheres of the bodies (coal's local AABB centre and radius) and their oriented boxes (the
local AABB), in the compiled ``_kernel``; without it the per-pair reference
(:mod:`controller.collision.reference`) runs.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import pinocchio as pin

from controller.collision.geometry import RobotBodies, robot_bodies
from controller.collision.pairs import NO_PAIRS, NearPairs, PairDistance
from controller.collision.reference import reference_distances
from controller.collision.shapes import ObstacleSpec, quaternion_rotation
from controller.errors import InputError, UnknownNameError
from controller.robot import Robot


def _three_finite(value: Sequence[float], what: str, unit: str) -> np.ndarray:
    """``value`` as a (3,) float array; InputError naming ``what`` unless 3 finite numbers."""
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise InputError(what, f"3 finite numbers [{unit}]", value)
    return v


def _first(item: tuple) -> float:
    return item[0]


_compute_distance = pin.computeDistance
try:  # the compiled glue (setup.py); without it, the per-pair reference runs
    from controller.collision._kernel import cull as _cull
    from controller.collision._kernel import pair_arrays as _pair_arrays
    from controller.collision._kernel import place_centres as _place_centres
except ImportError:  # pragma: no cover - exercised where no C compiler is found
    _cull = _pair_arrays = _place_centres = None
#: the compiled collision kernel is there (else :mod:`controller.collision.reference` runs)
COMPILED_KERNEL = _cull is not None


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
        #: (number of pairs, 2) the pairs as an array
        self.pairs_array = np.array(pairs, dtype=int).reshape(-1, 2)
        self.self_pair = np.arange(len(pairs)) >= n_obstacle_pairs
        self.geometry_model = gm
        self.reset_queries()
        pad = np.zeros(gm.ngeoms)
        pad[:self.n_bodies] = self.bodies.padding
        self._pad = pad[np.array([a for a, _ in pairs], dtype=int)] \
            + pad[np.array([b for _, b in pairs], dtype=int)] if pairs else np.zeros(0)
        self._pad_list = self._pad.tolist()
        self._pa = np.array([a for a, _ in pairs], dtype=int)
        self._pb = np.array([b for _, b in pairs], dtype=int)
        self._build_groups()
        self._stamp = -1
        self._version = 0
        self._seen_version = -1
        self._selection: tuple | None = None

    def reset_queries(self) -> None:
        """A new :attr:`geometry_data`: coal's per-pair warm starts forgotten.

        coal starts each pair's GJK from that pair's last query, so a distance depends a
        little (to GJK's tolerance, ~1e-7 m; witness points on flat faces more) on which
        queries ran before; after this call, the next queries depend on the placements only.
        """
        self.geometry_data = pin.GeometryData(self.geometry_model)
        for req in self.geometry_data.distanceRequests:
            req.enable_signed_distance = True
        self._stamp = -1

    def _build_groups(self) -> None:
        """Bounding spheres and boxes for culling: one each per geometry, in the parent joint."""
        gm = self.geometry_model
        centres, radii, halves, rots = [], [], [], []
        for i, obj in enumerate(gm.geometryObjects):
            g = obj.geometry
            g.computeLocalAABB()
            r = float(g.aabb_radius)
            # the oriented box: the local AABB (its centre is the sphere's), on the body's axes
            rots.append(obj.placement.rotation.copy() if i < self.n_bodies else np.eye(3))
            if not np.isfinite(r) or r > 1e6:  # a halfspace: never culled (NaN gap)
                centres.append(np.zeros(3))
                radii.append(np.inf)
                halves.append(np.full(3, np.inf))
            else:
                centre = np.array(g.aabb_center)  # an obstacle's: in its own frame (moves)
                centres.append(obj.placement.act(centre) if i < self.n_bodies else centre)
                radii.append(r)
                halves.append((np.array(g.aabb_local.max_) - np.array(g.aabb_local.min_)) / 2)
        self._local = np.array(centres)  # body: in its joint's frame; obstacle: in its own
        self._radius = np.array(radii)
        self._half = np.array(halves)
        self._local_rot = np.array(rots)  # body: in its joint's frame; obstacle: identity
        self._world = self._local.copy()  # bodies on the universe joint stay as they are
        self._rot = self._local_rot.copy()
        joints = [int(o.parentJoint) for o in gm.geometryObjects[:self.n_bodies]]
        self._moving_joints = sorted({j for j in joints if j > 0})
        self._moving_bodies = np.array([i for i, j in enumerate(joints) if j > 0], dtype=int)
        slot = {j: k for k, j in enumerate(self._moving_joints)}
        self._body_slot = np.array([slot[joints[i]] for i in self._moving_bodies], dtype=int)
        self._moving_local = np.ascontiguousarray(self._local[self._moving_bodies])
        self._moving_rot = np.ascontiguousarray(self._local_rot[self._moving_bodies])
        for name in self.obstacle_names:
            self._place(name)

    def _place(self, name: str) -> None:
        idx = self._index[name]
        m = self.geometry_model.geometryObjects[idx].placement
        self._world[idx] = m.act(self._local[idx])
        self._rot[idx] = m.rotation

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
                obs.add(self._obstacle(name))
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
        idx = self._obstacle(name)
        p = _three_finite(position, f"obstacle {name!r} position", "m")
        R = quaternion_rotation(quaternion, f"obstacle {name!r} quaternion")
        if velocity is not None:
            self.set_velocity(name, velocity)
        self.geometry_model.geometryObjects[idx].placement = pin.SE3(R, p)
        self._place(name)
        self._version += 1

    def set_velocity(self, name: str, velocity: Sequence[float]) -> None:
        """Set obstacle ``name``'s linear velocity [m/s, world] (InputError if not 3 finite)."""
        idx = self._obstacle(name)
        self.velocities[idx - self.n_bodies] = _three_finite(velocity, f"obstacle {name!r} velocity",
                                                             "m/s")

    def pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), p (3,) [m]) of obstacle ``name`` in the world."""
        m = self.geometry_model.geometryObjects[self._obstacle(name)].placement
        return m.rotation.copy(), m.translation.copy()

    def _obstacle(self, name: str) -> int:
        """The geometry-model index of obstacle ``name`` (UnknownNameError listing the known)."""
        idx = self._index.get(name)
        if idx is None:
            raise UnknownNameError("obstacle", name, self.obstacle_names)
        return idx

    # ------------------------------------------------------------------ per cycle
    def refresh(self) -> None:
        """Body placements from the robot's last update (once per robot stamp / obstacle move)."""
        robot = self.robot
        if self._stamp == robot.stamp and self._seen_version == self._version:
            return
        pin.updateGeometryPlacements(robot.model, robot.data, self.geometry_model,
                                     self.geometry_data)
        if self._moving_joints and COMPILED_KERNEL:  # the boxes, for the compiled culling
            oMi = robot.data.oMi
            _place_centres(np.array([oMi[j].homogeneous for j in self._moving_joints]),
                           self._body_slot, self._moving_local, self._moving_rot,
                           self._moving_bodies, self._world, self._rot)
        self._stamp, self._seen_version = robot.stamp, self._version

    def nearest(self, pairs: np.ndarray, threshold: float, *, limit: int | None = None
                ) -> NearPairs:
        """The pairs of ``pairs`` with ``distance < threshold`` [m], nearest first (``limit``).

        Call after ``robot.update(q)``; :meth:`refresh` runs here when needed. The bounding
        spheres cull (compiled, ``_kernel.pyx``), coal runs on the rest (one
        ``pinocchio.computeDistance`` each), the witness points are read for the kept ones only.
        The arrays are new each call. Without the compiled kernel, the same numbers one pair
        at a time: :func:`controller.collision.reference.reference_distances`.
        """
        if not COMPILED_KERNEL:
            return NearPairs.from_list(reference_distances(self, pairs, threshold,
                                                           limit=limit))
        self.refresh()
        if pairs.size == 0:
            return NO_PAIRS
        sel = self._selection
        if sel is None or sel[0] is not pairs or sel[1] != threshold:
            sel = self._selection = self._select(pairs, threshold)
        gm, gd, compute, pad = self.geometry_model, self.geometry_data, _compute_distance, \
            self._pad_list
        found = []
        for k in _cull(self._world, self._rot, self._half, self._radius, *sel[2:]):  # coal, through pinocchio (per-pair warm start)
            res = compute(gm, gd, k)
            d = res.min_distance - pad[k]
            if d < threshold:
                found.append((d, k, res))
        if not found:
            return NO_PAIRS
        found.sort(key=_first)  # stable: ties keep the order of ``pairs``
        if limit is not None:
            del found[limit:]
        # (k, 3, 3): p_a, p_b, n of each pair
        witness = np.array([(r.getNearestPoint1(), r.getNearestPoint2(), r.normal)
                            for _d, _k, r in found])
        pair, distance = _pair_arrays(found, witness)
        return NearPairs(pair, distance, witness[:, :2], witness[:, 2])

    def _select(self, pairs: np.ndarray, threshold: float) -> tuple:
        """Per-selection culling arrays: the geometries and the squared centre distance limit.

        A pair is kept when its bounding spheres are closer than ``threshold`` (paddings off):
        ``|c_a - c_b| - r_a - r_b - pad < threshold``, i.e. ``|c_a - c_b|^2 < limit2`` with
        ``limit2 = (threshold + r_a + r_b + pad)^2`` (a hair larger: never culls a kept pair;
        -1 when the sum is negative; inf for an unbounded body, a halfspace); and when neither
        body's oriented box is ``threshold + pad`` (+1 nm) or more from the other's sphere.
        """
        a, b = self._pa[pairs], self._pb[pairs]
        reach = threshold + self._radius[a] + self._radius[b] + self._pad[pairs]
        with np.errstate(invalid="ignore"):
            limit2 = np.where(reach > 0.0, (reach * (1.0 + 1e-9)) ** 2, -1.0)
        return (pairs, threshold, a, b, limit2, threshold + self._pad[pairs] + 1e-9,
                np.ascontiguousarray(pairs, dtype=np.int64))

    def distances(self, pairs: np.ndarray, threshold: float, *, limit: int | None = None
                  ) -> list[PairDistance]:
        """:meth:`nearest` as one :class:`PairDistance` per pair, nearest first."""
        found = self.nearest(pairs, threshold, limit=limit)
        return found.as_list()

    def min_distance(self, pairs: np.ndarray | None = None) -> float:
        """The smallest distance [m] over ``pairs`` (default all) at the robot's last update."""
        pairs = np.arange(len(self.pairs)) if pairs is None else pairs
        found = self.distances(pairs, np.inf)
        return found[0].distance if found else np.inf
