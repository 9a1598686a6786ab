"""The ``node:`` section: the streaming node's namespace, timeouts, zenoh settings, ranges.

:class:`NodeSettings` is the table of the node's settings that the YAML and the node's
command line (:mod:`controller.node.cli_common`) read: a field the YAML leaves out keeps its
default, taken from :class:`~controller.node.options.NodeOptions` (the node's own, one table); the plausibility ranges default to :class:`~controller.node.plausibility.Ranges`'
and are checked against its minima (:data:`~controller.node.plausibility.RANGE_MINIMA`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from controller.config.schema import Problems, check_list, check_mapping, check_number, check_str
from controller.node import TRIGGERS, WIRE_FORMATS
from controller.node.keys import NAMESPACE_RULE, default_namespace, is_namespace
from controller.node.options import NodeOptions
from controller.node.plausibility import RANGE_MINIMA, Ranges
from controller.ros2.options import Ros2Options, build_ros2

#: the node's plausibility ranges: key -> (default, minimum, strictly above the minimum), from
#: controller.node.plausibility (Ranges' defaults, RANGE_MINIMA)
NODE_RANGE_KEYS: dict[str, tuple[float, float, bool]] = {
    f.name: (f.default, RANGE_MINIMA[f.name][0], not RANGE_MINIMA[f.name][1])
    for f in fields(Ranges)
}
NODE_MODES = ("peer", "client", "router")
#: the node's own defaults (controller.node.options.NodeOptions), the ones the YAML shares
_OPTION_DEFAULTS: dict[str, Any] = {f.name: f.default for f in fields(NodeOptions)}
#: loop rate [Hz] of the node when neither the YAML (``control.rate_hz`` / ``dt``) nor
#: ``--rate`` sets one
NODE_DEFAULT_RATE_HZ = 500.0


@dataclass(frozen=True)
class NodeSettings(Mapping[str, Any]):
    """The validated ``node:`` section, defaults filled in.

    Also a read-only mapping of the YAML keys (``settings["wire"]``, ``settings.get(...)``,
    ``dict(settings)``): the range keys read :attr:`ranges`.

    Attributes:
        namespace: key prefix ``<ns>`` of the node's keys (default ``redctl/<robot name>``).
        state_timeout: joint states older than this are stale [s], > 0.
        target_timeout: streamed targets older than this are reset [s], > 0.
        listen: zenoh endpoints to listen on (``<protocol>/<address>``).
        connect: zenoh endpoints to connect to.
        zenoh_config: a zenoh JSON5 file (an absolute path), a mapping of zenoh settings, or
            None.
        wire: payload format, one of :data:`controller.node.WIRE_FORMATS`.
        mode: zenoh mode, one of :data:`NODE_MODES`.
        ranges: the plausibility ranges of the node's inputs.
        trigger: what starts a cycle, one of :data:`controller.node.TRIGGERS`.
        ros2: the ROS 2 interface (``node.ros2``, :class:`~controller.ros2.options.Ros2Options`),
            None when the YAML has none.
    """

    namespace: str = "redctl"
    state_timeout: float = _OPTION_DEFAULTS["state_timeout"]
    target_timeout: float = _OPTION_DEFAULTS["target_timeout"]
    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    zenoh_config: str | dict[str, Any] | None = None
    wire: str = _OPTION_DEFAULTS["wire"]
    mode: str = "peer"
    ranges: Ranges = field(default_factory=Ranges)
    trigger: str = _OPTION_DEFAULTS["trigger"]
    ros2: Ros2Options | None = None

    def __getitem__(self, key: str) -> Any:
        if key in NODE_RANGE_KEYS:
            return getattr(self.ranges, key)
        if key in _FIELD_KEYS:
            return getattr(self, key)
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return iter(NODE_KEYS)

    def __len__(self) -> int:
        return len(NODE_KEYS)


_FIELD_KEYS = tuple(f.name for f in fields(NodeSettings) if f.name != "ranges")
#: the keys of the ``node:`` section
NODE_KEYS = (*_FIELD_KEYS, *NODE_RANGE_KEYS)
#: the defaults of the ``node:`` keys as a plain dict (from :class:`NodeSettings`)
DEFAULT_NODE: dict[str, Any] = dict(NodeSettings())


def build_node(value: Any, robot_name: str | None, base: Path, problems: Problems) -> NodeSettings:
    """The ``node:`` section checked, every default filled in.

    Args:
        value: the raw section (None: every default).
        robot_name: the robot's name, for the default namespace ``redctl/<name>`` (None: the
            robot could not be built; the namespace then defaults to ``redctl``).
        base: directory a relative ``zenoh_config`` path is taken from.
        problems: collects every problem, at its YAML path (``node.listen[0]``).
    """
    p = problems
    d = NodeSettings()
    sec = check_mapping(value, "node", p, allowed=NODE_KEYS)
    default_ns = default_namespace(robot_name) if robot_name is not None else d.namespace
    ns = check_str(sec.get("namespace"), "node.namespace", p, default=default_ns)
    if ns is not None and not is_namespace(ns):
        p.add("node.namespace", "not a zenoh key prefix", value=ns, expected=NAMESPACE_RULE)
    timeouts = {key: check_number(sec.get(key), f"node.{key}", p, default=getattr(d, key),
                                  positive=True)
                for key in ("state_timeout", "target_timeout")}
    ranges: dict[str, float] = {}
    for key, (default, low, strict) in NODE_RANGE_KEYS.items():
        x = check_number(sec.get(key), f"node.{key}", p, default=default,
                         positive=strict and low == 0.0, minimum=None if strict else low)
        ranges[key] = default if x is None else x
    endpoints = {key: _endpoints(sec.get(key), f"node.{key}", p) for key in ("listen", "connect")}
    zenoh_config = _zenoh_config(sec.get("zenoh_config"), base, p)
    wire = check_str(sec.get("wire"), "node.wire", p, default=d.wire, choices=WIRE_FORMATS,
                     kind="wire format")
    mode = check_str(sec.get("mode"), "node.mode", p, default=d.mode, choices=NODE_MODES,
                     kind="zenoh mode")
    trigger = check_str(sec.get("trigger"), "node.trigger", p, default=d.trigger,
                        choices=TRIGGERS, kind="node trigger")
    ros2 = build_ros2(sec.get("ros2"), p, "node.ros2")
    return NodeSettings(namespace=ns, **timeouts, **endpoints, zenoh_config=zenoh_config,
                        wire=wire, mode=mode, ranges=Ranges(**ranges), trigger=trigger,
                        ros2=ros2)


def _endpoints(value: Any, path: str, p: Problems) -> list[str]:
    """One endpoint or a list of them, each ``<protocol>/<address>``; the valid ones."""
    value = [value] if isinstance(value, str) else value
    out = []
    for i, ep in enumerate(check_list(value, path, p, what="an endpoint or a list of them")):
        ep = check_str(ep, f"{path}[{i}]", p)
        if ep is not None and "/" not in ep:
            p.add(f"{path}[{i}]", "not a zenoh endpoint", value=ep,
                  expected="<protocol>/<address>, e.g. tcp/127.0.0.1:7447")
        elif ep is not None:
            out.append(ep)
    return out


def _zenoh_config(value: Any, base: Path, p: Problems) -> str | dict[str, Any] | None:
    """``node.zenoh_config``: an existing file (made absolute against ``base``) or a mapping."""
    if isinstance(value, str):
        path = Path(value) if Path(value).is_absolute() else base / value
        if not path.is_file():
            p.add("node.zenoh_config", "file not found", value=str(path))
        return str(path)
    if isinstance(value, Mapping):
        return dict(value)
    if value is not None:
        p.add("node.zenoh_config", "wrong type", value=value,
              expected="the path of a zenoh JSON5 config file, or a mapping of settings")
    return None
