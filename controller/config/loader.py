"""Load a configuration: read the YAML, check it section by section, build the parts.

Each section has its module (:mod:`~controller.config.robot`,
:mod:`~controller.config.control`, :mod:`~controller.config.limits`,
:mod:`~controller.config.method`, :mod:`~controller.config.stack`,
:mod:`~controller.config.objectives`, :mod:`~controller.config.targets`,
:mod:`~controller.config.node`), each with a function taking the raw section and the
:class:`~controller.config.schema.Problems` collector; :func:`load_config` runs them in order
and raises one :class:`~controller.errors.ConfigError` with every problem found.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controller.config.collision import build_collision
from controller.config.control import DEFAULT_GUARD_TOLERANCE, build_control
from controller.config.limits import build_limits
from controller.config.method import build_method_choice, check_chain
from controller.config.node import NodeSettings, build_node
from controller.config.objectives import build_objectives
from controller.config.robot import build_robot
from controller.config.schema import (
    Problems,
    check_mapping,
    check_str,
    check_vector,
    parse_yaml,
    with_lines,
)
from controller.config.stack import build_levels, build_stack
from controller.config.targets import build_targets
from controller.errors import ConfigError, ConfigProblem
from controller.robot import Robot
from controller.stack import Stack

TOP_KEYS = ("name", "description", "robot", "control", "limits", "stack", "objectives", "method",
            "q0", "targets", "node", "obstacles", "collision")


@dataclass
class RedctlConfig:
    """A validated configuration, ready to run.

    Attributes:
        file: the YAML file (``"<mapping>"`` for an in-memory mapping).
        robot: the robot model (limits overridden by ``limits:``).
        stack: the task stack built on it.
        method: method name; ``method_options`` its options (``weights`` lives in the stack).
        method_options: the method's options (numbers parsed), without ``weights``.
        fallback: fallback chain, always ending with ``"zero"``; ``fallback_options`` per name.
        dt: control period [s].
        rate_hz: control rate [Hz], ``1 / dt``.
        q0: one-shot configuration [rad or m] (``redctl solve``), or None.
        targets: one-shot targets ``{task: {field: list of floats}}`` (already applied).
        node: the node settings, defaults filled in (:class:`~controller.config.node.NodeSettings`,
            also a mapping of the ``node:`` keys).
        raw: the parsed YAML mapping.
        fallback_options: options of each fallback method, by name.
        guard_tolerance: box tolerance of the runtime guard [rad/s].
    """

    file: str
    robot: Robot
    stack: Stack
    method: str
    method_options: dict[str, Any]
    fallback: list[str]
    dt: float
    rate_hz: float
    q0: np.ndarray | None
    targets: dict[str, dict[str, Any]]
    node: NodeSettings
    raw: dict[str, Any]
    fallback_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    guard_tolerance: float = DEFAULT_GUARD_TOLERANCE


def read_source(source: str | os.PathLike | Mapping, base_dir: Any = None
                ) -> tuple[str, Any, Path, dict[str, int], list[ConfigProblem]]:
    """(file label, data, base directory, line map, early problems) of a path or a mapping.

    Args:
        source: a YAML file path, or an already parsed mapping (deep-copied).
        base_dir: directory for relative paths; default the file's directory (the current
            directory for a mapping).

    Raises:
        ConfigError: the file cannot be read, or is malformed YAML.
    """
    if isinstance(source, Mapping):
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        return "<mapping>", copy.deepcopy(dict(source)), base, {}, []
    path = Path(source)
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (FileNotFoundError, IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ConfigError(file, [ConfigProblem("<file>", f"cannot read: {exc.__class__.__name__}",
                                               value=file)]) from None
    data, lines, early = parse_yaml(text, file)
    base = Path(base_dir) if base_dir is not None else path.resolve().parent
    return file, data, base, lines, early


def load_config(source: str | os.PathLike | Mapping, *, base_dir: Any = None) -> RedctlConfig:
    """Load, validate and build a configuration.

    Args:
        source: a YAML file path, or an already parsed mapping.
        base_dir: directory for relative paths (``robot.urdf``, ``node.zenoh_config``); default
            the YAML file's directory (the current directory for a mapping).

    Raises:
        ConfigError: every problem found, each with its YAML path, value and expectation.
    """
    file, data, base, lines, early = read_source(source, base_dir)
    problems = Problems()
    problems.items.extend(early)
    cfg = build_config(data, base, file, problems)
    if problems or cfg is None:
        raise ConfigError(file, with_lines(problems.items, lines))
    return cfg


def build_config(data: Any, base: Path, file: str, problems: Problems) -> RedctlConfig | None:
    """Check every section of the parsed YAML ``data`` and build the configuration.

    Args:
        data: the parsed YAML (a mapping with at least ``robot`` and ``stack``).
        base: directory relative paths are taken from.
        file: the file label of the configuration.
        problems: collects every problem; the sections are all checked, whatever the earlier
            ones found.

    Returns:
        The configuration, or None when ``problems`` is not empty.
    """
    p = problems
    raw = check_mapping(data, "", p, allowed=TOP_KEYS, required=("robot", "stack"))
    check_str(raw.get("name"), "name", p)
    check_str(raw.get("description"), "description", p)
    robot = build_robot(raw.get("robot"), base, p)
    n = robot.n if robot is not None else None
    control = build_control(raw.get("control"), p)
    limits = build_limits(raw.get("limits"), robot, p)
    choice = build_method_choice(raw.get("method"), n, p)
    build_collision(raw.get("obstacles"), raw.get("collision"), robot, base, p)  # robot.collision
    levels = build_levels(raw.get("stack"), robot, p)
    objectives = build_objectives(raw.get("objectives"), robot, p)
    q0 = check_vector(raw.get("q0"), "q0", p, n=n)
    node = build_node(raw.get("node"), robot.name if robot is not None else None, base, p)
    stack = None
    if robot is not None and levels.levels is not None and objectives is not None \
            and limits is not None and control.dt is not None and not p:
        stack = build_stack(robot, levels.levels, objectives, control, limits, choice.weights, p)
    targets = build_targets(raw.get("targets"), levels.names,
                            stack.tasks if stack is not None else levels.tasks, p)
    if p or stack is None or robot is None or control.dt is None:
        return None
    check_chain(choice, stack, robot, q0, p)
    if p:
        return None
    return RedctlConfig(file=file, robot=robot, stack=stack, method=choice.name,
                        method_options=choice.options, fallback=choice.fallback, dt=control.dt,
                        rate_hz=1.0 / control.dt, q0=q0, targets=targets, node=node, raw=raw,
                        fallback_options=choice.fallback_options,
                        guard_tolerance=control.guard_tolerance)
