"""The task and objective library, and the registries the YAML loader builds from.

``TASK_TYPES`` / ``OBJECTIVE_TYPES`` map the YAML ``type:`` names to classes. Every class is
built as ``Cls(name, robot, **params)``: the YAML parameters are the keyword-only arguments of
its constructor (plain numbers, lists, strings, mappings). See docs/tasks.md.
"""

from __future__ import annotations

from controller.errors import UnknownNameError
from tasks.base import Objective, Task
from tasks.collision import CollisionTask
from tasks.frame import FrameTask
from tasks.implicit import ImplicitTask
from tasks.joint_centering import JointCenteringTask
from tasks.joint_range import JointRangeTask
from tasks.manipulability import ManipulabilityObjective
from tasks.mid_range import MidRangeObjective
from tasks.plane_side import PlaneSideTask
from tasks.point import PointTask
from tasks.posture import PostureTask
from tasks.python_objective import PythonObjective
from tasks.trig_sum import TrigSumObjective

TASK_TYPES: dict[str, type[Task]] = {
    "frame": FrameTask,
    "point": PointTask,
    "implicit": ImplicitTask,
    "posture": PostureTask,
    "joint_centering": JointCenteringTask,
    "plane_side": PlaneSideTask,
    "joint_range": JointRangeTask,
    "collision": CollisionTask,
}

OBJECTIVE_TYPES: dict[str, type[Objective]] = {
    "manipulability": ManipulabilityObjective,
    "mid_range": MidRangeObjective,
    "trig_sum": TrigSumObjective,
    "python": PythonObjective,
}


def task_type(name: str) -> type[Task]:
    """The task class of a YAML ``type:`` name; UnknownNameError lists the known ones."""
    try:
        return TASK_TYPES[name]
    except KeyError:
        raise UnknownNameError("task type", name, TASK_TYPES) from None


def objective_type(name: str) -> type[Objective]:
    """The objective class of a YAML ``type:`` name; UnknownNameError lists the known ones."""
    try:
        return OBJECTIVE_TYPES[name]
    except KeyError:
        raise UnknownNameError("objective type", name, OBJECTIVE_TYPES) from None


__all__ = [
    "OBJECTIVE_TYPES",
    "TASK_TYPES",
    "CollisionTask",
    "FrameTask",
    "ImplicitTask",
    "JointCenteringTask",
    "JointRangeTask",
    "ManipulabilityObjective",
    "MidRangeObjective",
    "Objective",
    "PlaneSideTask",
    "PointTask",
    "PostureTask",
    "PythonObjective",
    "Task",
    "TrigSumObjective",
    "objective_type",
    "task_type",
]
