"""Options of the node's ROS 2 interface (YAML ``node.ros2``), validated at construction.

:class:`Ros2Options` is the typed table; :func:`build_ros2` checks the raw YAML mapping and
reports problems at their YAML paths (``node.ros2.domain_id``). No zenoh import here.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from controller.errors import InputError, UnknownNameError

#: ROS 2 distributions whose message definitions (rosbags type stores) the node knows
DISTROS: tuple[str, ...] = ("jazzy", "kilted", "rolling")
#: attachment layouts: ``positional`` (rmw_zenoh jazzy >= 0.2.4, kilted, rolling >= 0.6.0) and
#: ``keyed`` (jazzy 0.2.0 - 0.2.3: the names before each value); docs/ros2.md
ATTACHMENT_FORMATS: tuple[str, ...] = ("positional", "keyed")
#: a ROS name: ``/``-separated tokens of letters, digits and ``_``, not starting with a digit
_NAME_RE = re.compile(r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_NODE_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: the largest ROS domain id (rcl: 0 <= id <= 232 on Linux)
MAX_DOMAIN_ID = 232


def _domain_from_env() -> int:
    raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not raw:
        return 0
    try:
        value = int(raw)
    except ValueError:
        raise InputError("ROS_DOMAIN_ID", f"an integer in [0, {MAX_DOMAIN_ID}]", raw) from None
    return value


@dataclass(frozen=True)
class Ros2Options:
    """The node's ROS 2 interface (defaults: a ros2_control velocity controller setup).

    Topic names are absolute (``/joint_states``) or relative to :attr:`namespace`.

    Attributes:
        domain_id: ROS domain id (the first chunk of every key); None: ``ROS_DOMAIN_ID`` from
            the environment, else 0 (resolved at construction).
        node_name: ROS node name of the controller.
        namespace: ROS namespace of the node (``/``: none).
        distro: ROS 2 distribution of the message definitions, one of :data:`DISTROS`.
        attachment: per-sample attachment layout, one of :data:`ATTACHMENT_FORMATS`.
        joint_states: topic of the joint states in (``sensor_msgs/msg/JointState``).
        command: topic of the joint velocity command out (``std_msgs/msg/Float64MultiArray``,
            model joint order, every cycle).
        command_joint_state: also publish the command as a ``sensor_msgs/msg/JointState``
            (names and velocities) on :attr:`joint_velocity`.
        joint_velocity: topic of that JointState command.
        diagnostics: topic of the status (``diagnostic_msgs/msg/DiagnosticArray``).
        target_prefix: prefix of the target topics ``<prefix>/<task>/twist|pose|point|joints``.
        world_frame: the only ``header.frame_id`` accepted on stamped targets; None: the
            model's root frame.
        qos_depth: history depth announced in the liveliness tokens (KEEP_LAST, RELIABLE,
            VOLATILE).
    """

    domain_id: int | None = None
    node_name: str = "redctl"
    namespace: str = "/"
    distro: str = "jazzy"
    attachment: str = "positional"
    joint_states: str = "/joint_states"
    command: str = "/forward_velocity_controller/commands"
    command_joint_state: bool = False
    joint_velocity: str = "/redctl/joint_velocity"
    diagnostics: str = "/diagnostics"
    target_prefix: str = "/redctl"
    world_frame: str | None = None
    qos_depth: int = 10

    def __post_init__(self) -> None:
        domain = self.domain_id if self.domain_id is not None else _domain_from_env()
        if isinstance(domain, bool) or not isinstance(domain, int) \
                or not 0 <= domain <= MAX_DOMAIN_ID:
            raise InputError("domain_id", f"an integer in [0, {MAX_DOMAIN_ID}]", domain)
        object.__setattr__(self, "domain_id", domain)
        if not isinstance(self.node_name, str) or not _NODE_NAME_RE.match(self.node_name):
            raise InputError("node_name", "a ROS node name (letters, digits, _)", self.node_name)
        if not isinstance(self.namespace, str) or not (
                self.namespace == "/" or (self.namespace.startswith("/")
                                          and _NAME_RE.match(self.namespace))):
            raise InputError("namespace", "'/' or an absolute ROS name like /arm",
                             self.namespace)
        if self.distro not in DISTROS:
            raise UnknownNameError("ROS 2 distro", self.distro, DISTROS)
        if self.attachment not in ATTACHMENT_FORMATS:
            raise UnknownNameError("attachment format", self.attachment, ATTACHMENT_FORMATS)
        for name in ("joint_states", "command", "joint_velocity", "diagnostics",
                     "target_prefix"):
            value = getattr(self, name)
            if not isinstance(value, str) or not _NAME_RE.match(value):
                raise InputError(name, "a ROS topic name like /joint_states", value)
        if not isinstance(self.command_joint_state, bool):
            raise InputError("command_joint_state", "true or false", self.command_joint_state)
        if self.world_frame is not None and (not isinstance(self.world_frame, str)
                                             or not self.world_frame):
            raise InputError("world_frame", "a non-empty frame name or None", self.world_frame)
        if isinstance(self.qos_depth, bool) or not isinstance(self.qos_depth, int) \
                or not 1 <= self.qos_depth <= 10**6:
            raise InputError("qos_depth", "an integer >= 1", self.qos_depth)


#: the keys of ``node.ros2``
ROS2_KEYS: tuple[str, ...] = tuple(f.name for f in fields(Ros2Options))


def build_ros2(value: Any, problems: Any, path: str = "node.ros2") -> Ros2Options | None:
    """``node.ros2`` checked: None when absent (or ``false``), else :class:`Ros2Options`.

    ``true`` or ``{}`` gives every default. Each problem is recorded at its YAML path
    (``node.ros2.domain_id``) in ``problems`` (a :class:`controller.config.schema.Problems`).
    """
    if value is None or value is False:
        return None
    if value is True:
        value = {}
    if not isinstance(value, Mapping):
        problems.add(path, "wrong type", value=value,
                     expected="a mapping of ROS 2 options, or true")
        return None
    kwargs: dict[str, Any] = {}
    for key, item in value.items():
        if key not in ROS2_KEYS:
            problems.add(f"{path}.{key}", "unknown key", value=str(key),
                         expected="one of " + ", ".join(ROS2_KEYS))
            continue
        try:  # each key alone, so the error names its own path
            Ros2Options(**{key: item})
        except (InputError, UnknownNameError) as exc:
            problems.error(f"{path}.{key}", exc)
            continue
        kwargs[key] = item
    try:
        return Ros2Options(**kwargs)
    except (InputError, UnknownNameError) as exc:
        problems.error(path, exc)
        return None


def ros2_options(configured: Ros2Options | None, *, enabled: bool) -> Ros2Options | None:
    """The ROS 2 options a command runs with: the YAML's, else the defaults when ``--ros2``.

    ``node.ros2`` in the YAML turns ROS 2 on by itself; ``--ros2`` without it uses every
    default.
    """
    if configured is not None:
        return configured
    return Ros2Options() if enabled else None


def ros2_line(bridge: Any) -> str:
    """``, ROS 2 node /redctl (domain 0)`` for a start line ("" without ROS 2)."""
    if bridge is None:
        return ""
    o = bridge.options
    name = f"{o.namespace.rstrip('/')}/{o.node_name}"
    return f", ROS 2 node {name} (domain {o.domain_id}, {o.distro}, world frame " \
           f"{bridge.world_frame})"
