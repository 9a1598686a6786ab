"""The ``obstacles:`` and ``collision:`` sections: the robot's collision scene.

``obstacles:`` is a list of ``{name, shape, radius | size | length | normal + offset,
position, quaternion}`` in the world frame (:class:`~controller.collision.ObstacleSpec`);
``collision:`` is ``{padding, srdf, radius}`` (the robot bodies' padding [m], the SRDF of
disabled self pairs: ``auto`` / a path / ``none``, and for a DH robot the capsule radius of
each link [m]). When either section is given, :func:`build_collision` attaches a
:class:`~controller.collision.CollisionScene` to the robot before the stack is built, so the
``collision`` tasks find the obstacles by name.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controller.collision import CollisionScene, ObstacleSpec, robot_bodies
from controller.collision.shapes import SHAPES
from controller.config.schema import (
    Problems,
    check_list,
    check_mapping,
    check_number,
    check_str,
    check_vector,
    join_path,
    numbers_in,
)
from controller.errors import InputError, RedctlError
from controller.robot import Robot

OBSTACLE_KEYS = ("name", "shape", "radius", "size", "length", "normal", "offset", "position",
                 "quaternion")
COLLISION_KEYS = ("padding", "srdf", "radius")


def build_obstacles(value: Any, problems: Problems) -> list[ObstacleSpec] | None:
    """The ``obstacles:`` list checked, or None after a problem (each at its YAML path)."""
    p = problems
    before = len(p)
    out, names = [], {}
    for i, entry in enumerate(check_list(value, "obstacles", p, what="a list of obstacles")):
        path = f"obstacles[{i}]"
        here = len(p)
        entry = check_mapping(entry, path, p, allowed=OBSTACLE_KEYS, required=("name", "shape"))
        name = check_str(entry.get("name"), f"{path}.name", p)
        shape = check_str(entry.get("shape"), f"{path}.shape", p, choices=SHAPES,
                          kind="obstacle shape")
        if name is not None and name in names:
            p.add(f"{path}.name", f"obstacle name used twice (first at obstacles[{names[name]}])",
                  value=name)
        elif name is not None:
            names[name] = i
        for key in ("radius", "length", "offset"):
            check_number(entry.get(key), f"{path}.{key}", p)
        for key, n in (("size", 3), ("normal", 3), ("position", 3), ("quaternion", 4)):
            check_vector(entry.get(key), f"{path}.{key}", p, n=n, what="numbers")
        if name is None or shape is None or len(p) != here:
            continue
        params = {k: v for k, v in numbers_in(entry).items() if v is not None}
        try:
            out.append(ObstacleSpec(**params))
        except InputError as exc:
            p.add(join_path(path, exc.what), f"expected {exc.expected}", value=exc.got)
    return out if len(p) == before else None


def build_collision(obstacles: Any, section: Any, robot: Robot | None, base: Path,
                    problems: Problems) -> CollisionScene | None:
    """Attach the collision scene to ``robot`` when ``obstacles:`` or ``collision:`` is given.

    Args:
        obstacles: the raw ``obstacles:`` section.
        section: the raw ``collision:`` section.
        robot: the robot (None: only the keys are checked).
        base: directory a relative ``srdf`` path is taken from.
        problems: collects every problem at its YAML path.
    """
    p = problems
    if obstacles is None and section is None:
        return None
    before = len(p)
    specs = build_obstacles(obstacles, p)
    sec = check_mapping(section, "collision", p, allowed=COLLISION_KEYS)
    padding = check_number(sec.get("padding"), "collision.padding", p, default=0.0, minimum=0.0)
    srdf: str | None = "auto"
    if "srdf" in sec:
        raw = sec["srdf"]
        srdf = None if raw is None or raw == "none" else check_str(raw, "collision.srdf", p)
        if srdf not in (None, "auto"):
            path = Path(srdf) if Path(srdf).is_absolute() else base / srdf
            if not path.is_file():
                p.add("collision.srdf", "file not found", value=str(path))
            srdf = str(path)
    radius = numbers_in(sec.get("radius"))
    if robot is None or specs is None or len(p) != before:
        return None
    try:
        bodies = robot_bodies(robot, padding=padding, srdf=srdf, radius=radius)
        scene = CollisionScene(robot, specs, bodies=bodies)
    except InputError as exc:
        where = "collision.radius" if exc.what == "radius" else "collision"
        p.add(where, str(exc), value=exc.got)
        return None
    except RedctlError as exc:
        p.add("collision", str(exc))
        return None
    robot.collision = scene
    return scene


def obstacle_names(raw: Mapping[str, Any]) -> list[str]:
    """The obstacle names of a raw configuration mapping (for the node's keys)."""
    return [str(o.get("name")) for o in raw.get("obstacles") or () if isinstance(o, Mapping)]
