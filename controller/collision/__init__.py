"""Collision geometry: the robot's bodies, obstacles, and the distances of a cycle.

:mod:`.shapes` (obstacle descriptions and their coal geometry), :mod:`.geometry` (the robot's
bodies from its URDF or DH table, the self pairs), :mod:`.scene` (both together, placements
per cycle, distance queries; :mod:`.pairs` their results, :mod:`.reference` the per-pair
reference of the compiled ``_kernel``). The task that uses them is :mod:`tasks.collision`.
"""

from __future__ import annotations

from controller.collision.geometry import RobotBodies, robot_bodies
from controller.collision.pairs import NearPairs, PairDistance
from controller.collision.scene import CollisionScene
from controller.collision.shapes import SHAPES, ObstacleSpec

__all__ = ["SHAPES", "CollisionScene", "NearPairs", "ObstacleSpec", "PairDistance", "RobotBodies",
           "robot_bodies"]
