"""The streaming node over zenoh: joint states and targets in, joint velocity commands out.

Modules: :mod:`~controller.node.codec` (field kinds, both wire formats, strict decoding),
:mod:`~controller.node.wire` (the messages), :mod:`~controller.node.keys` (key expressions),
:mod:`~controller.node.session` (zenoh settings), :mod:`~controller.node.safety` (watchdogs,
stop ramp, input checks), :mod:`~controller.node.clock` (fixed-rate loop),
:mod:`~controller.node.trigger` (a cycle per clock tick or per new state),
:mod:`~controller.node.node` (the control node), :mod:`~controller.node.sim` (kinematic
simulator), :mod:`~controller.node.client` (a Python client), :mod:`~controller.node.demo` and
:mod:`~controller.node.demo_report` (``redctl demo``), ``cli_*`` (``redctl serve|sim|demo``).
This package module stays light: it does not import zenoh. See docs/node.md.
"""

from __future__ import annotations

#: wire formats of the node (``--wire``, YAML ``node.wire``)
WIRE_FORMATS: tuple[str, ...] = ("zenoh-ext", "json")

#: what starts a node cycle (``--trigger``, YAML ``node.trigger``; controller/node/trigger.py)
TRIGGERS: tuple[str, ...] = ("clock", "state")

__all__ = ["TRIGGERS", "WIRE_FORMATS"]
