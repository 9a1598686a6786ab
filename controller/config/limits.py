"""The ``limits:`` section: joint velocity, acceleration and position limits.

Each limit is a number (every joint) or one entry per joint; ``inf`` is allowed. What the
section leaves out keeps the robot model's value. :meth:`Limits.apply` writes them into the
robot (the stack reads its limits there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.config.schema import Problems, check_mapping, check_vector
from controller.robot import Robot

LIMIT_KEYS = ("velocity", "acceleration", "position")


@dataclass(frozen=True)
class Limits:
    """The validated ``limits:`` section; None where the robot's own limit stays.

    Attributes:
        velocity: (n,) joint velocity limits [rad/s or m/s], > 0.
        acceleration: (n,) joint acceleration limits [rad/s^2 or m/s^2], > 0.
        lower: (n,) lower joint position limits [rad or m] (the robot's when not given).
        upper: (n,) upper joint position limits [rad or m] (the robot's when not given).
    """

    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None

    def apply(self, robot: Robot) -> None:
        """Replace the robot's limit arrays by read-only copies of the given ones.

        A robot's limit arrays are replaced, never edited in place: tasks cache what they
        derive from them by identity.
        """
        if self.velocity is not None:
            robot.velocity_limits = _read_only(self.velocity)
        if self.acceleration is not None:
            robot.acceleration_limits = _read_only(self.acceleration)
        robot.lower_position_limits = _read_only(self.lower)
        robot.upper_position_limits = _read_only(self.upper)


def build_limits(value: Any, robot: Robot | None, problems: Problems) -> Limits | None:
    """The ``limits:`` section checked against the robot's joint count, or None.

    Args:
        value: the raw section (None: the robot's limits).
        robot: the robot (its n and position limits), or None when it could not be built
            (the vector lengths are then not checked).
        problems: collects every problem, at its YAML path (``limits.position.lower[2]``).
    """
    p = problems
    n = robot.n if robot is not None else None
    sec = check_mapping(value, "limits", p, allowed=LIMIT_KEYS)
    before = len(p)
    vel, acc = (check_vector(sec.get(key), f"limits.{key}", p, n=n, allow_scalar=True,
                             positive=True, allow_inf=True)
                for key in ("velocity", "acceleration"))
    pos = check_mapping(sec.get("position"), "limits.position", p, allowed=("lower", "upper"))
    lo = check_vector(pos.get("lower"), "limits.position.lower", p, n=n, allow_scalar=True,
                      allow_inf=True)
    up = check_vector(pos.get("upper"), "limits.position.upper", p, n=n, allow_scalar=True,
                      allow_inf=True)
    if robot is not None:
        lo = robot.lower_position_limits if lo is None else lo
        up = robot.upper_position_limits if up is None else up
        if lo is not None and up is not None and np.any(lo > up):
            i = int(np.argmax(lo > up))
            p.add(f"limits.position.lower[{i}]", "lower above upper",
                  value=float(lo[i]), expected=f"<= {float(up[i])}")
    if len(p) != before:
        return None
    return Limits(velocity=vel, acceleration=acc, lower=lo, upper=up)


def _read_only(values: np.ndarray) -> np.ndarray:
    """A read-only float copy of ``values``."""
    arr = np.array(values, dtype=float)
    arr.flags.writeable = False
    return arr
