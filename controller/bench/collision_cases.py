"""The ``collision`` bench: the 3-level Panda problem with a collision level on top.

Rows (hqp, its default backend): ``panda_3level`` as it is (the reference), then the same
problem with a first level ``collision`` (:class:`tasks.collision.CollisionTask`: self
collision on, ``d_s`` 2 cm, ``d_i`` 15 cm, 12 rows) and 0, 1, 5 or 20 spheres (radius 4 cm)
around the hand, 6 to 30 cm from the robot at q0 (fixed seed; the first 6 to 12 cm away), so
the nearest ones are inside the influence distance along the way. The difference to the reference row is the cost
of the collision level per cycle; the rows 0 / 1 / 5 / 20 show how it grows with the obstacles.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from controller.bench.cases import PANDA_Q0, Case, Problem, panda_problem
from controller.collision import CollisionScene, ObstacleSpec
from controller.qp import DEFAULT_BACKEND as backend
from controller.stack import Stack
from tasks.collision import CollisionTask

#: the bench's name
COLLISION = "collision"
#: numbers of spheres of the collision rows
SPHERES = (0, 1, 5, 20)
SPHERE_RADIUS = 0.04  # m
SAFETY, INFLUENCE = 0.02, 0.15  # m


def sphere_positions(robot: Any, count: int, *, seed: int = 16) -> np.ndarray:
    """(count, 3) sphere centres [m, world] around the TCP, clear of the robot at q0.

    Drawn 10 to 45 cm from the TCP (fixed seed) and kept when the sphere is 6 to 30 cm from
    every robot body at the robot's current configuration (the first one 6 to 12 cm: it is
    inside the influence distance from the start).
    """
    rng = np.random.default_rng(seed)
    tcp = robot.point_position(robot.default_frame)
    out: list[np.ndarray] = []
    while len(out) < count:
        u = rng.normal(size=3)
        p = tcp + rng.uniform(0.10, 0.45) * u / np.linalg.norm(u)
        probe = CollisionScene(robot, [ObstacleSpec(name="probe", shape="sphere",
                                                    radius=SPHERE_RADIUS, position=p.tolist())])
        d = probe.min_distance(probe.select_pairs(self_collision=False))
        if 0.06 <= d <= (0.12 if not out else 0.30):
            out.append(p)
    return np.array(out)


def collision_problem(spheres: int) -> Problem:
    """:func:`~controller.bench.cases.panda_problem` (3 levels) with a collision level first."""
    base = panda_problem(3)
    robot = base.stack.robot
    robot.update(PANDA_Q0)
    obstacles = [ObstacleSpec(name=f"ball{k}", shape="sphere", radius=SPHERE_RADIUS,
                              position=p.tolist())
                 for k, p in enumerate(sphere_positions(robot, spheres))]
    robot.collision = CollisionScene(robot, obstacles)
    avoid = CollisionTask("avoid", robot, self=True, safety_distance=SAFETY,
                          influence_distance=INFLUENCE)
    levels: list[tuple[str, list[Any]]] = [("collision", [avoid]), *base.stack.levels]
    stack = Stack(robot, levels, base.stack.objectives, dt=base.stack.dt)
    return Problem(f"panda_collision_{spheres}", stack, base.q0, base.tracked, base.positions,
                   base.feedforward, base.levels + 1)


def collision_cases(bench: str = COLLISION) -> list[Case]:
    """The reference row and one row per number of spheres (hqp, its default backend)."""
    rows = [Case(bench, "panda_3level", "hqp", backend, 7, 3, lambda: panda_problem(3),
                 note="no collision level (reference)")]
    for count in SPHERES:
        rows.append(Case(bench, f"panda_collision_{count}", "hqp", backend, 7, 4,
                         lambda count=count: collision_problem(count),
                         note=f"{count} sphere(s) + self collision" if count
                         else "self collision only"))
    return rows
