"""The node's run-time options and their defaults: one table, read by the node and the YAML.

:class:`NodeOptions` is validated at construction. It imports no zenoh, so the configuration
(:mod:`controller.config.node`) takes its defaults from here without loading the transport.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from controller.errors import InputError, UnknownNameError
from controller.node import TRIGGERS, WIRE_FORMATS
from controller.node.keys import NAMESPACE_RULE, is_namespace
from controller.node.plausibility import Ranges


@dataclass(frozen=True)
class NodeOptions:
    """Run-time options of a :class:`ControlNode` (validated at construction).

    Attributes:
        namespace: key prefix ``<ns>``.
        wire: payload format, ``"zenoh-ext"`` or ``"json"``.
        state_timeout: joint states older than this are stale [s].
        target_timeout: streamed targets older than this are reset [s].
        status_every: publish the status every N cycles (1: every cycle).
        spin_s: the loop spins this long before each deadline instead of sleeping [s].
        ranges: plausibility ranges of joint states and targets
            (:class:`~controller.node.plausibility.Ranges`).
        switch_interval_s: the interpreter's thread switch interval while the loop runs [s]
            (``sys.setswitchinterval``; it is only ever lowered), or None: left alone.
        freeze_heap: while the loop runs, the objects that existed when it started are exempt
            from the cyclic garbage collector (:func:`controller.node.clock.frozen_heap`):
            no full collection stalls the loop for tens of milliseconds. False: left alone.
        trigger: what starts a cycle: ``"clock"`` (the default, chosen by measurement: every
            ``1 / rate``) or ``"state"`` (each new joint state, at most one command per
            period; :mod:`controller.node.trigger`; docs/node.md, "Trigger").
    """

    namespace: str
    wire: str = "zenoh-ext"
    state_timeout: float = 0.1
    target_timeout: float = 0.5
    status_every: int = 1
    spin_s: float = 2e-4
    ranges: Ranges = field(default_factory=Ranges)
    switch_interval_s: float | None = 1e-4
    trigger: str = "clock"
    freeze_heap: bool = True

    def __post_init__(self) -> None:
        if not is_namespace(self.namespace):
            raise InputError("namespace", NAMESPACE_RULE, self.namespace)
        if self.wire not in WIRE_FORMATS:
            raise UnknownNameError("wire format", self.wire, WIRE_FORMATS)
        for name in ("state_timeout", "target_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(name, "a finite number > 0 [s]", value)
        if isinstance(self.status_every, bool) or not isinstance(self.status_every, int) \
                or self.status_every < 1:
            raise InputError("status_every", "an integer >= 1", self.status_every)
        if self.trigger not in TRIGGERS:
            raise UnknownNameError("node trigger", self.trigger, TRIGGERS)
        if not isinstance(self.ranges, Ranges):
            raise InputError("ranges", "a controller.node.plausibility.Ranges", self.ranges)
        if not isinstance(self.freeze_heap, bool):
            raise InputError("freeze_heap", "true or false", self.freeze_heap)
        si = self.switch_interval_s
        if si is not None and not (isinstance(si, (int, float)) and math.isfinite(si) and si > 0):
            raise InputError("switch_interval_s", "a finite number > 0 [s] or None", si)
