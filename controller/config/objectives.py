"""The ``objectives:`` section: the functions the methods ascend in the null space."""

from __future__ import annotations

from typing import Any

from controller.config.entries import build_entry
from controller.config.schema import Problems, check_list
from controller.robot import Robot
from tasks import OBJECTIVE_TYPES
from tasks.base import Objective


def build_objectives(value: Any, robot: Robot | None, problems: Problems
                     ) -> list[Objective] | None:
    """Every objective of ``objectives:`` (``{type, name, ...}``; the name defaults to the type).

    Args:
        value: the raw section (None: no objective).
        robot: the robot they are built on, or None (the keys are still checked).
        problems: collects every problem, at its YAML path (``objectives[0].terms[1].fn``).

    Returns:
        The objectives, or None when some entry has a problem.
    """
    before = len(problems)
    names: set[str] = set()
    out = [build_entry(spec, f"objectives[{k}]", OBJECTIVE_TYPES, "objective type", names, robot,
                       problems, name_required=False)
           for k, spec in enumerate(check_list(value, "objectives", problems,
                                               what="a list of objectives"))]
    return out if len(problems) == before else None
