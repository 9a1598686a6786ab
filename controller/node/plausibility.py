"""Plausibility of the node's inputs: a joint state or a task target the robot could really have.

A payload that decodes, has the right lengths and only finite numbers can still be absurd: a
position target 1e308 m away, joints 10 rad past their limits, a twist of 1000 m/s. Such
input would make the task rows overflow (the robot stops) or the controller answer with the
largest velocities the box allows. The node checks every input on arrival against the ranges
below and drops an implausible one whole; the last good input stays in force (docs/node.md,
"Plausibility").

Ranges (the numbers are :class:`Ranges` fields, set by YAML ``node:`` keys of the same name):

==========================  ===============================================================
input                       plausible when
==========================  ===============================================================
state ``position``          inside the joint limits widened by ``state_tolerance`` [rad, m]
state ``velocity``          ``|v| <= state_velocity_factor * V`` per joint (V: velocity limit)
target world position       ``|p| <= reach + target_reach_margin`` [m]: reach is the length
(frame / point ``position``,  of the kinematic chain from the world origin to the task's
``center``, ``origin``)      frame (sum of the joint offsets plus prismatic travel, plus a
                            point task's offset; the robot's longest chain for tasks
                            without a frame)
target linear velocity      ``|v| <= max_linear_speed`` [m/s] (the linear part of a twist)
target angular velocity     ``|w| <= max_angular_speed`` [rad/s] (the angular part)
target ``quaternion``       norm in ``[1e-6, 1e6]`` (normalisable; it is normalised)
posture ``position``        inside the selected joints' limits widened by ``state_tolerance``
posture ``velocity``        ``|v| <= state_velocity_factor * V`` of the selected joints
any other field             every ``|value| <= 1e6``
==========================  ===============================================================

Every check compares magnitudes before it squares anything, so no value (1e308 included)
overflows or warns.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.errors import InputError

#: magnitude above which any target number is implausible (no physical quantity of a
#: manipulator task in SI units comes near it)
MAX_MAGNITUDE = 1e6
#: accepted norm range of a target quaternion (it is normalised)
QUATERNION_NORM = (1e-6, 1e6)
#: angular axis names of a frame task's twist rows
_ANGULAR_AXES = frozenset({"rx", "ry", "rz"})


#: the lowest value of each :class:`Ranges` field, and whether that value itself is allowed
#: (the YAML ``node:`` keys of the same names are checked against it at load time)
RANGE_MINIMA: dict[str, tuple[float, bool]] = {
    "state_tolerance": (0.0, True), "state_velocity_factor": (1.0, True),
    "target_reach_margin": (0.0, True), "max_linear_speed": (0.0, False),
    "max_angular_speed": (0.0, False),
}


@dataclass(frozen=True)
class Ranges:
    """The plausibility ranges of the node's inputs (validated at construction).

    Attributes:
        state_tolerance: how far a measured (or posture target) joint position may lie
            outside the joint limits [rad or m], >= 0.
        state_velocity_factor: a measured (or posture target) joint velocity may reach this
            multiple of the joint's velocity limit, >= 1.
        target_reach_margin: added to the kinematic reach for world-position targets [m], >= 0.
        max_linear_speed: largest linear target velocity (twist, point velocity) [m/s], > 0.
        max_angular_speed: largest angular target velocity (twist) [rad/s], > 0.
    """

    state_tolerance: float = 0.05
    state_velocity_factor: float = 2.0
    target_reach_margin: float = 0.5
    max_linear_speed: float = 2.0
    max_angular_speed: float = 2.0 * math.pi

    def __post_init__(self) -> None:
        for name, (low, inclusive) in RANGE_MINIMA.items():
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) \
                and math.isfinite(value) and (value >= low if inclusive else value > low)
            if not ok:
                raise InputError(f"node.{name}", f"a finite number {'>=' if inclusive else '>'} "
                                 f"{low:g}", value)


def chain_reach(robot: Any, frame: str | None = None) -> float:
    """Upper bound of the distance from the world origin to ``frame`` [m] over every configuration.

    The sum of the joint placement offsets along its chain, the frame's offset, and the travel
    of prismatic joints (the largest chain of the model when ``frame`` is None).
    """
    model = robot.model
    if frame is None:
        return max(chain_reach(robot, str(f.name)) for f in model.frames)
    fr = model.frames[robot.frame_id(frame)]
    joint = int(fr.parentJoint if hasattr(fr, "parentJoint") else fr.parent)
    reach = float(np.linalg.norm(fr.placement.translation))
    while joint > 0:
        reach += float(np.linalg.norm(model.jointPlacements[joint].translation))
        idx = model.joints[joint].idx_q
        lo, hi = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
        if robot.joint_types[joint - 1] == "prismatic":
            travel = max(abs(lo), abs(hi))
            reach += travel if math.isfinite(travel) else MAX_MAGNITUDE
        joint = int(model.parents[joint])
    return reach


def _too_big(values: np.ndarray) -> bool:
    """Some |value| above MAX_MAGNITUDE (no squaring: 1e308 does not overflow)."""
    return values.size > 0 and float(np.abs(values).max()) > MAX_MAGNITUDE


def _norm(values: np.ndarray) -> float:
    """Euclidean norm of values already known to be at most MAX_MAGNITUDE."""
    return math.sqrt(float(values.dot(values)))


class Plausibility:
    """The checks of this module, built once for a robot and its tasks.

    Args:
        robot: the controller's :class:`~controller.robot.Robot` (limits, model).
        tasks: task name -> task (their ``target_fields``; frame / point tasks their frame).
        ranges: the ranges.

    :meth:`state` and :meth:`target` return ``None`` for plausible input, else the reason.
    """

    def __init__(self, robot: Any, tasks: Mapping[str, Any], ranges: Ranges) -> None:
        self.ranges = ranges
        tol = ranges.state_tolerance
        self._q_lo = np.asarray(robot.lower_position_limits, dtype=float) - tol
        self._q_hi = np.asarray(robot.upper_position_limits, dtype=float) + tol
        self._v_max = ranges.state_velocity_factor * np.abs(
            np.asarray(robot.velocity_limits, dtype=float))
        self.robot_reach = chain_reach(robot)
        self._checks: dict[str, dict[str, Callable[[np.ndarray], str | None]]] = {
            name: {key: self._field_check(robot, task, key, size)
                   for key, size in dict(task.target_fields).items()}
            for name, task in tasks.items()
        }

    # ------------------------------------------------------------------ states
    def state(self, position: np.ndarray, velocity: np.ndarray) -> str | None:
        """Why a measured state is implausible, or None (finite, right lengths: checked)."""
        out = np.flatnonzero((position < self._q_lo) | (position > self._q_hi))
        if out.size:
            i = int(out[0])
            return (f"joint {i} position {position[i]:.6g} outside its limits widened by "
                    f"{self.ranges.state_tolerance:g} [{self._q_lo[i]:.6g}, {self._q_hi[i]:.6g}]")
        if velocity.size:
            fast = np.flatnonzero(np.abs(velocity) > self._v_max)
            if fast.size:
                i = int(fast[0])
                return (f"joint {i} velocity {velocity[i]:.6g} above "
                        f"{self.ranges.state_velocity_factor:g} x its limit ({self._v_max[i]:.6g})")
        return None

    # ------------------------------------------------------------------ targets
    def target(self, task: str, fields: Mapping[str, np.ndarray]) -> str | None:
        """Why a target (fields of known names and lengths, finite) is implausible, or None."""
        checks = self._checks[task]
        for key, value in fields.items():
            why = checks[key](value)
            if why is not None:
                return f"task {task!r} field {key!r}: {why}"
        return None

    def _field_check(self, robot: Any, task: Any, key: str,
                     size: int) -> Callable[[np.ndarray], str | None]:
        r = self.ranges
        joints = getattr(task, "joints", None)
        if joints is not None and key in ("position", "velocity"):  # a posture task
            idx = np.asarray(joints, dtype=int)
            if key == "position":
                return self._joint_range(self._q_lo[idx], self._q_hi[idx])
            return self._joint_speed(self._v_max[idx])
        if key in ("position", "center", "origin") and size == 3:
            frame = getattr(task, "frame", None) if key == "position" else None
            reach = chain_reach(robot, frame) if frame else self.robot_reach
            offset = getattr(task, "offset", None)  # a point task's point on its frame [m]
            if frame and offset is not None:
                reach += float(np.linalg.norm(offset))
            reach += r.target_reach_margin
            return self._within_reach(reach)
        if key == "quaternion":
            return _quaternion
        if key == "twist":
            axes = list(getattr(task, "axes", ("x", "y", "z", "rx", "ry", "rz")))
            angular = np.array([a in _ANGULAR_AXES for a in axes], dtype=bool)
            return self._twist(angular)
        if key == "velocity" and size <= 3:  # a point task's linear velocity
            return self._speed(r.max_linear_speed, "m/s")
        return _bounded

    @staticmethod
    def _joint_range(lo: np.ndarray, hi: np.ndarray) -> Callable[[np.ndarray], str | None]:
        def check(value: np.ndarray) -> str | None:
            out = np.flatnonzero((value < lo) | (value > hi))
            if out.size:
                i = int(out[0])
                return f"entry {i} = {value[i]:.6g} outside [{lo[i]:.6g}, {hi[i]:.6g}]"
            return None
        return check

    @staticmethod
    def _joint_speed(v_max: np.ndarray) -> Callable[[np.ndarray], str | None]:
        def check(value: np.ndarray) -> str | None:
            fast = np.flatnonzero(np.abs(value) > v_max)
            if fast.size:
                i = int(fast[0])
                return f"entry {i} = {value[i]:.6g} above {v_max[i]:.6g}"
            return None
        return check

    @staticmethod
    def _within_reach(reach: float) -> Callable[[np.ndarray], str | None]:
        return _norm_at_most(reach, lambda d: f"{d} m from the world origin, beyond the "
                             f"reach {reach:.3f} m")

    @staticmethod
    def _speed(limit: float, unit: str) -> Callable[[np.ndarray], str | None]:
        return _norm_at_most(limit, lambda v: f"speed {v} {unit} above {limit:g} {unit}")

    def _twist(self, angular: np.ndarray) -> Callable[[np.ndarray], str | None]:
        linear_ok = self._speed(self.ranges.max_linear_speed, "m/s")
        angular_ok = self._speed(self.ranges.max_angular_speed, "rad/s")

        def check(value: np.ndarray) -> str | None:
            why = linear_ok(value[~angular])
            return why if why is not None else angular_ok(value[angular])
        return check


def _norm_at_most(limit: float, why: Callable[[str], str]) -> Callable[[np.ndarray], str | None]:
    """A check that the norm of a value is at most ``limit``; ``why(shown norm)`` says why not."""
    def check(value: np.ndarray) -> str | None:
        norm = math.inf if _too_big(value) else _norm(value)
        if norm > limit:
            return why(f"{norm:.4g}" if math.isfinite(norm) else f"> {MAX_MAGNITUDE:g}")
        return None
    return check


def _quaternion(value: np.ndarray) -> str | None:
    lo, hi = QUATERNION_NORM
    if _too_big(value) or not lo <= _norm(value) <= hi:
        return f"quaternion norm outside [{lo:g}, {hi:g}] (not normalisable)"
    return None


def _bounded(value: np.ndarray) -> str | None:
    if _too_big(value):
        return f"a value of magnitude {np.abs(value).max():.3g} above {MAX_MAGNITUDE:g}"
    return None
