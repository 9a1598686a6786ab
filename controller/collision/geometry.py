"""The robot's collision bodies: from its URDF (pinocchio + coal) or capsules along a DH chain.

URDF robots: the URDF's ``<collision>`` geometries are loaded by pinocchio
(``buildModelsFromUrdf(..., COLLISION)``) and reduced with the same locked joints as the
kinematic model, so each body hangs on a joint of :attr:`Robot.model`. A mesh is replaced by
its convex hull (coal's ``buildConvexHull``): GJK distances with witness points on a convex
body are fast and smooth, and the hull contains the mesh, so a distance to the hull never
exceeds the distance to the mesh (conservative). Primitive geometries (boxes, spheres,
cylinders) are kept as given, except that the several boxes / hulls of one link (the Panda's
fingers: 4 boxes each) become one convex hull of them all (conservative too, and a quarter of
the pairs). Every body is grown by ``padding`` [m]: the distances reported
are coal's minus the padding of each robot body involved.

Self collision: every pair of bodies on different links, except the pairs the SRDF disables
(``<disable_collisions link1= link2=/>``) and, without an SRDF, the pairs of bodies on
adjacent joints (parent and child). Bodies on the same joint (e.g. the Panda's locked fingers
and its hand) never form a pair.

DH robots (:meth:`Robot.from_dh`): link i is a capsule of ``radius[i]`` [m] from the origin of
joint i to the origin of DH frame i (the segment fixed on joint i's body; a zero-length
segment is a sphere); self pairs are links at least two apart.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from controller import models
from controller.errors import InputError, ModelError
from controller.robot import Robot, lock_plan


@dataclass
class RobotBodies:
    """The collision bodies of a robot.

    Attributes:
        objects: one :class:`pinocchio.GeometryObject` per body, parent joint in
            :attr:`Robot.model` (meshes already convex hulls).
        links: the link (frame) name of each body.
        self_pairs: the body index pairs ``(i, j)``, ``i < j``, checked for self collision.
        padding: added around every body [m].
        srdf: the SRDF the disabled pairs came from, or None.
    """

    objects: list[Any]
    links: list[str]
    self_pairs: list[tuple[int, int]]
    padding: float
    srdf: str | None


def srdf_disabled_pairs(path: str | Path) -> set[frozenset[str]]:
    """The link pairs an SRDF disables (``<disable_collisions link1 link2>``).

    Raises:
        ModelError: the file is missing or not XML.
    """
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{path}: SRDF does not read: {exc}", source=str(path)) from exc
    return {frozenset((e.get("link1", ""), e.get("link2", "")))
            for e in root.iter("disable_collisions")}


def default_srdf(robot: Robot) -> str | None:
    """The SRDF next to the robot's URDF (``../srdf/<urdf stem>.srdf``), if the file exists."""
    if robot.urdf is None:
        return None
    urdf = Path(robot.urdf)
    candidate = urdf.parent.parent / "srdf" / f"{urdf.stem}.srdf"
    return str(candidate) if candidate.is_file() else None


def _package_dirs(urdf: str) -> list[str]:
    dirs = [str(Path(urdf).resolve().parents[i]) for i in range(min(3, len(Path(urdf).parents)))]
    try:
        dirs.insert(0, str(models.data_root().parent))
    except ModelError:
        pass
    return dirs


def _urdf_bodies(robot: Robot, padding: float, srdf: str | None) -> RobotBodies:
    try:
        full, geom = pin.buildModelsFromUrdf(robot.urdf, _package_dirs(robot.urdf),
                                             geometry_types=[pin.COLLISION])
    except (ValueError, RuntimeError) as exc:
        raise ModelError(f"{robot.urdf}: collision geometry does not load: {exc}",
                         source=robot.urdf) from exc
    if len(robot.locked_joints):
        full, geom = pin.buildReducedModel(full, geom, *lock_plan(full, robot.locked_joints))
    if [str(n) for n in full.names[1:]] != robot.joint_names:
        raise ModelError(f"{robot.urdf}: the collision model's joints differ from the robot's",
                         source=robot.urdf)
    objects, links = [], []
    for obj in geom.geometryObjects:
        g = obj.geometry
        if isinstance(g, coal.BVHModelBase):
            g.buildConvexHull(True, "Qt")
            obj.geometry = g.convex
        objects.append(obj)
        links.append(str(full.frames[obj.parentFrame].name))
    objects, links = _merge_links(objects, links)
    disabled = srdf_disabled_pairs(srdf) if srdf is not None else set()
    parents = [int(full.parents[j]) for j in range(full.njoints)]
    pairs = []
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            ji, jj = objects[i].parentJoint, objects[j].parentJoint
            if ji == jj or links[i] == links[j] or frozenset((links[i], links[j])) in disabled:
                continue
            if srdf is None and (parents[ji] == jj or parents[jj] == ji):
                continue
            pairs.append((i, j))
    return RobotBodies(objects, links, pairs, padding, srdf)


def _points(obj: Any) -> np.ndarray | None:
    """The vertices of a box or convex body in its parent joint's frame, else None."""
    g = obj.geometry
    if isinstance(g, coal.Box):
        h = np.array(g.halfSide)
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                          for sz in (-1, 1)]) * h
    elif isinstance(g, coal.ConvexBase):
        local = np.array(g.points())
    else:
        return None
    m = obj.placement
    return local @ m.rotation.T + m.translation


def _merge_links(objects: list[Any], links: list[str]) -> tuple[list[Any], list[str]]:
    """One convex hull per link whose several geometries are all boxes or convex bodies.

    The Panda's fingers are 4 boxes each: one hull each instead (it contains the boxes, so
    the distance is conservative), which divides their pairs by 4.
    """
    out, out_links, done = [], [], set()
    for i, link in enumerate(links):
        if link in done:
            continue
        group = [j for j, other in enumerate(links) if other == link]
        points = [_points(objects[j]) for j in group]
        if len(group) == 1 or any(p is None for p in points) \
                or len({objects[j].parentJoint for j in group}) != 1:
            out += [objects[j] for j in group]
            out_links += [link] * len(group)
        else:
            vertices = coal.StdVec_Vec3s()
            for p in np.vstack(points):
                vertices.append(p)
            hull = coal.Convex.convexHull(vertices, False, "Qt")
            first = objects[i]
            out.append(pin.GeometryObject(f"{link}_hull", first.parentJoint, first.parentFrame,
                                          pin.SE3.Identity(), hull))
            out_links.append(link)
        done.add(link)
    return out, out_links


def _capsule(p0: np.ndarray, p1: np.ndarray, radius: float) -> tuple[Any, pin.SE3]:
    """A capsule from p0 to p1 (joint frame) and its placement (local z along the segment)."""
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        return coal.Sphere(radius), pin.SE3(np.eye(3), p0)
    rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis / length)
    return coal.Capsule(radius, length), pin.SE3(rot.toRotationMatrix(), (p0 + p1) / 2.0)


def _dh_bodies(robot: Robot, radius: Any, padding: float) -> RobotBodies:
    n = robot.n
    r = np.asarray(radius, dtype=float)
    r = np.full(n, float(r)) if r.ndim == 0 else r
    if r.shape != (n,) or not np.isfinite(r).all() or (r <= 0.0).any():
        raise InputError("radius", f"a number or {n} numbers > 0 [m] (one per link)",
                         np.asarray(radius).tolist())
    objects, links = [], []
    for i in range(1, n + 1):
        frame = robot.model.frames[robot.frame_id(f"link{i}")]
        geom, placement = _capsule(np.zeros(3), np.array(frame.placement.translation), r[i - 1])
        objects.append(pin.GeometryObject(f"link{i}_capsule", i, placement, geom))
        links.append(f"link{i}")
    pairs = [(i, j) for i in range(n) for j in range(i + 2, n)]
    return RobotBodies(objects, links, pairs, padding, None)


def robot_bodies(robot: Robot, *, padding: float = 0.0, srdf: str | None = "auto",
                 radius: Any = None) -> RobotBodies:
    """The collision bodies of ``robot`` (see the module doc).

    Args:
        robot: a URDF / example-robot-data robot, or a DH robot.
        padding: grown around every body [m], >= 0.
        srdf: an SRDF file of disabled pairs; ``"auto"`` the one next to the URDF (if any);
            None: no SRDF (adjacent joints skipped).
        radius: DH robots: the capsule radius of every link [m], a number or one per link
            (required for a DH robot, refused for a URDF one).

    Raises:
        InputError: a bad padding / radius. ModelError: the geometry does not load.
    """
    padding = float(padding)
    if not np.isfinite(padding) or padding < 0.0:
        raise InputError("padding", "a finite number >= 0 [m]", padding)
    if robot.dh is not None:
        if radius is None:
            raise InputError("radius", "a capsule radius per link [m] for a DH robot", None)
        return _dh_bodies(robot, radius, padding)
    if radius is not None:
        raise InputError("radius", "no radius (a URDF robot has its own geometry)", radius)
    if robot.urdf is None:
        raise ModelError("the robot has no URDF to read collision geometry from",
                         source=robot.name)
    if srdf == "auto":
        srdf = default_srdf(robot)
    return _urdf_bodies(robot, padding, srdf)
