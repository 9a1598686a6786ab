"""The ``targets:`` section: one-shot task targets ``{task: {field: numbers}}``, applied."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any

from controller.config.schema import Problems, check_mapping, check_vector, join_path, numbers_in
from controller.errors import RedctlError
from tasks.base import Task


def build_targets(value: Any, declared: Collection[str], tasks: Mapping[str, Task],
                  problems: Problems) -> dict[str, dict[str, Any]]:
    """The targets checked and set on their tasks (``task.set_target(**fields)``).

    Args:
        value: the raw section (None: no target).
        declared: the task names of the stack, built or not (another name is a problem).
        tasks: the tasks to set the targets on, by name (a declared task missing here could
            not be built: its targets are only checked as numbers).
        problems: collects every problem, at its YAML path (``targets.ee.twist``).

    Returns:
        ``{task: {field: list of floats}}`` (a number becomes a list of one).
    """
    p = problems
    sec = check_mapping(value, "targets", p, allowed=None)
    out: dict[str, dict[str, Any]] = {}
    for tname, fields in sec.items():
        path = join_path("targets", tname)
        fields = check_mapping(fields, path, p, allowed=None)
        values = {k: numbers_in(v) for k, v in fields.items()}
        for key, val in values.items():
            if isinstance(val, (int, float)) and not isinstance(val, bool):
                values[key] = [float(val)]
            check_vector(values[key], join_path(path, key), p, n=None)
        out[str(tname)] = values
        if tname not in declared:
            p.add(path, "unknown task", value=tname,
                  expected="one of " + ", ".join(sorted(declared)))
            continue
        task = tasks.get(tname)
        if task is None:
            continue
        for key, val in values.items():
            try:
                task.set_target(**{key: val})
            except (RedctlError, TypeError, ValueError) as exc:
                p.error(join_path(path, key), exc)
    return out
