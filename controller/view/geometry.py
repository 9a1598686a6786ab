"""The robot's visual parts and where they are at a configuration.

A URDF robot (``robot: {model: ...}`` from example-robot-data, or ``robot: {urdf: ...}``) shows
its visual meshes: pinocchio's visual ``GeometryModel`` (``pin.buildGeomFromUrdf`` with
``pin.VISUAL``) loads them through coal, and each geometry object gives the joint it is fixed
to, its placement in that joint's frame and the triangles. A DH robot (``robot: {dh: ...}``),
or a URDF whose meshes do not load, shows one capsule per link, from each joint's origin to
the next one's (the last to the end-effector frame). The world placement of a part at ``q`` is
``oMi[joint] * placement``: the same product as ``pin.updateGeometryPlacements``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from controller import models

#: colour of the link capsules (RGB 0-255)
CAPSULE_COLOR = (120, 160, 210)


@dataclass(frozen=True, eq=False)
class VisualPart:
    """One rigid visual piece of the robot.

    Attributes:
        name: unique name (the geometry object's, or ``link<i>`` for a capsule).
        joint: pinocchio joint id the part is fixed to (0: the world).
        placement: (4, 4) pose of the part in that joint's frame [m].
        vertices: (k, 3) mesh vertices in the part's frame, scale applied [m].
        faces: (m, 3) vertex indices of the triangles.
        color: RGB, 0-255.
        kind: ``"mesh"`` (from the URDF) or ``"capsule"``.
    """

    name: str
    joint: int
    placement: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[int, int, int]
    kind: str = "mesh"


def urdf_of(cfg: Any) -> tuple[Path, Path] | None:
    """(URDF file, package directory) of the configuration's robot, None for a DH robot."""
    section = cfg.raw.get("robot") or {}
    if "model" in section:
        return models.urdf_path(section["model"]), models.data_root().parent
    if "urdf" in section:
        path = Path(section["urdf"])
        if not path.is_absolute() and cfg.file != "<mapping>":
            path = Path(cfg.file).resolve().parent / path
        return path, path.parent
    return None


def robot_parts(cfg: Any) -> tuple[tuple[VisualPart, ...], str]:
    """The visual parts of ``cfg.robot`` and a note on where they came from.

    The note says ``"visual meshes of <file>"``, ``"link capsules (DH robot)"`` or why the
    meshes were replaced by capsules.
    """
    robot = cfg.robot
    urdf = urdf_of(cfg)
    if urdf is None:
        return capsule_parts(robot.model, robot.default_frame), "link capsules (DH robot)"
    path, package_dir = urdf
    try:
        geom = pin.buildGeomFromUrdf(robot.model, str(path), pin.VISUAL,
                                     package_dirs=[str(package_dir)])
        parts = tuple(_mesh_part(obj) for obj in geom.geometryObjects)
    except (ValueError, RuntimeError, AttributeError) as exc:
        return (capsule_parts(robot.model, robot.default_frame),
                f"link capsules (the visual meshes of {path.name} did not load: {exc})")
    return parts, f"visual meshes of {path.name}"


def _mesh_part(obj: Any) -> VisualPart:
    """A part from a pinocchio ``GeometryObject`` whose geometry is a coal mesh (BVH model)."""
    geo = obj.geometry
    vertices = np.asarray(geo.vertices(), dtype=np.float32) * np.asarray(obj.meshScale,
                                                                         dtype=np.float32)
    faces = np.array([[t[0], t[1], t[2]] for t in map(geo.tri_indices, range(geo.num_tris))],
                     dtype=np.uint32).reshape(-1, 3)
    rgb = tuple(round(255 * min(max(float(c), 0.0), 1.0)) for c in obj.meshColor[:3])
    return VisualPart(str(obj.name), int(obj.parentJoint), obj.placement.homogeneous.copy(),
                      vertices, faces, rgb, "mesh")


def capsule_parts(model: pin.Model, ee_frame: str, *, radius: float | None = None
                  ) -> tuple[VisualPart, ...]:
    """One capsule per link: joint ``j``'s origin to joint ``j+1``'s (the last: to ``ee_frame``).

    Segments are fixed in joint ``j``'s frame (``model.jointPlacements[j+1]``), so a capsule
    moves with joint ``j``. ``radius`` [m] defaults to 4 % of the summed link lengths, clipped
    to [0.01, 0.05] m. Zero-length links get no capsule.
    """
    import trimesh  # a dependency of viser (the view extra)

    segments: list[tuple[int, np.ndarray]] = []
    for j in range(model.njoints - 1):  # joint 0 is the world
        segments.append((j, model.jointPlacements[j + 1].translation.copy()))
    ee = model.frames[model.getFrameId(ee_frame)]
    segments.append((int(ee.parentJoint), ee.placement.translation.copy()))
    total = sum(float(np.linalg.norm(p)) for _, p in segments)
    r = radius if radius is not None else float(np.clip(0.04 * total, 0.01, 0.05))
    parts = []
    for i, (joint, end) in enumerate(segments):
        length = float(np.linalg.norm(end))
        if length < 1e-9:
            continue
        mesh = trimesh.creation.capsule(height=length, radius=r, count=[12, 12])
        pose = np.eye(4)
        pose[:3, :3] = _z_to(end / length)
        pose[:3, 3] = 0.5 * end
        parts.append(VisualPart(f"link{i}", joint, pose,
                                np.asarray(mesh.vertices, dtype=np.float32),
                                np.asarray(mesh.faces, dtype=np.uint32), CAPSULE_COLOR,
                                "capsule"))
    return tuple(parts)


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis onto the unit vector ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, direction)
    s, c = float(np.linalg.norm(axis)), float(direction @ z)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return pin.exp3(axis / s * np.arctan2(s, c))


def part_placements(data: pin.Data, parts: tuple[VisualPart, ...]) -> dict[str, np.ndarray]:
    """World pose (4, 4) of every part, from ``data.oMi`` (forward kinematics already run)."""
    return {p.name: data.oMi[p.joint].homogeneous @ p.placement for p in parts}
