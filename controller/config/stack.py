"""The ``stack:`` section (priority levels of tasks) and the :class:`~controller.stack.Stack`.

:func:`build_levels` checks and builds every task of every level; :func:`build_stack` puts
the levels, the objectives, the control period and the limits together.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from controller.config.control import Control
from controller.config.entries import build_entry
from controller.config.limits import Limits
from controller.config.schema import Problems, check_list, check_mapping, check_str
from controller.errors import RedctlError
from controller.robot import Robot
from controller.stack import Stack
from tasks import TASK_TYPES
from tasks.base import Objective, Task


@dataclass
class Levels:
    """The checked ``stack:`` section.

    Attributes:
        levels: (level name, tasks) in priority order, or None when some entry has a problem.
        names: the task names declared, built or not (targets may only name these).
        tasks: the tasks built, by name (also when another entry failed).
    """

    levels: list[tuple[str, list[Task]]] | None = None
    names: set[str] = field(default_factory=set)
    tasks: dict[str, Task] = field(default_factory=dict)


def build_levels(value: Any, robot: Robot | None, problems: Problems) -> Levels:
    """Every level of ``stack:``, each ``{name, tasks}`` with at least one task.

    Args:
        value: the raw section (a list of levels).
        robot: the robot the tasks are built on, or None (the keys are still checked).
        problems: collects every problem, at its YAML path (``stack[1].tasks[0].frame``).
    """
    p = problems
    levels = check_list(value, "stack", p, what="a list of levels")
    if isinstance(value, list) and not levels:
        p.add("stack", "empty stack", expected="at least one level")
    before = len(p)
    out = Levels()
    built, level_names = [], set()
    for i, lev in enumerate(levels):
        path = f"stack[{i}]"
        lev = check_mapping(lev, path, p, allowed=("name", "tasks"), required=("name", "tasks"))
        lname = check_str(lev.get("name"), f"{path}.name", p, default=f"level{i + 1}")
        if lname in level_names:
            p.add(f"{path}.name", "duplicate level name", value=lname)
        level_names.add(lname)
        tasks = check_list(lev.get("tasks"), f"{path}.tasks", p, what="a list of tasks")
        if "tasks" in lev and not tasks and isinstance(lev.get("tasks"), list):
            p.add(f"{path}.tasks", "empty level", expected="at least one task")
        level = []
        for j, spec in enumerate(tasks):
            task = build_entry(spec, f"{path}.tasks[{j}]", TASK_TYPES, "task type", out.names,
                               robot, p, name_required=True)
            if task is not None:
                out.tasks[task.name] = task
            level.append(task)
        built.append((lname, level))
    if len(p) == before:
        out.levels = built
    return out


def build_stack(robot: Robot, levels: list[tuple[str, list[Task]]], objectives: list[Objective],
                control: Control, limits: Limits, weights: Any, problems: Problems
                ) -> Stack | None:
    """The stack of the checked sections, or None after recording its problem at ``stack``.

    The ``limits:`` are written into the robot first (:meth:`Limits.apply`); ``weights`` is
    the method's weights source (None, ``"inertia"``, a diagonal or a matrix).
    """
    limits.apply(robot)
    try:
        return Stack(robot, levels, objectives, dt=control.dt, weights=weights,
                     position_margin=control.position_margin)
    except RedctlError as exc:
        problems.add("stack", str(exc))
    return None
