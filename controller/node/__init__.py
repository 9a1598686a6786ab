"""The streaming node over zenoh: joint states and targets in, joint velocity commands out.

Modules: :mod:`~controller.node.wire` (payloads, both formats), :mod:`~controller.node.session`
(zenoh settings), :mod:`~controller.node.safety` (watchdogs, stop ramp, input checks),
:mod:`~controller.node.clock` (fixed-rate loop), :mod:`~controller.node.node` (the control
node), :mod:`~controller.node.sim` (kinematic simulator), :mod:`~controller.node.demo`.
This package module stays light: it does not import zenoh.
"""

from __future__ import annotations

#: wire formats of the node (``--wire``, YAML ``node.wire``)
WIRE_FORMATS: tuple[str, ...] = ("zenoh-ext", "json")

__all__ = ["WIRE_FORMATS"]
