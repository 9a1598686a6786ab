"""What the view hears from a node: zenoh subscriptions, decoded with the node's wire codecs.

Read-only: the feed declares subscribers (``<ns>/state/joints``, ``<ns>/cmd/joint_velocity``,
``<ns>/status``, ``<ns>/target/*``, ``<ns>/obstacle/*``: the poses a perception node streams
to the node), a liveliness subscriber on ``<ns>/alive`` and asks
``<ns>/config`` with a ``get``; it declares no publisher and puts nothing. Samples wait in ring
channels (the newest ones kept, no Python in zenoh's threads) until :meth:`ViewFeed.poll`
drains and decodes them. Subscriptions do not depend on the node's session, so a node that
stops and starts again is heard again as soon as zenoh reconnects.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import zenoh

from controller.node.keys import Keys
from controller.node.wire import (
    Command,
    JointState,
    ObstaclePose,
    PayloadError,
    Status,
    Target,
)

#: samples kept per key between two polls (the newest win)
RING_DEPTH = 512


@dataclass
class FeedUpdate:
    """Everything decoded by one :meth:`ViewFeed.poll`, oldest first.

    Attributes:
        states: joint states (lengths checked against the robot).
        commands: commands (lengths checked).
        statuses: status messages.
        targets: ``(task name, {field: values})`` in arrival order.
        obstacles: ``(obstacle name, pose)`` in arrival order (validated ObstaclePose).
        alive: liveliness changes of ``<ns>/alive``: True (node appeared), False (gone).
        dropped: samples that did not decode, by key kind (``state``, ``cmd``, ...).
    """

    states: list[JointState] = field(default_factory=list)
    commands: list[Command] = field(default_factory=list)
    statuses: list[Status] = field(default_factory=list)
    targets: list[tuple[str, dict[str, np.ndarray]]] = field(default_factory=list)
    obstacles: list[tuple[str, ObstaclePose]] = field(default_factory=list)
    alive: list[bool] = field(default_factory=list)
    dropped: dict[str, int] = field(default_factory=dict)


class ViewFeed:
    """Subscriptions of one viewer to the node under ``namespace``.

    Args:
        session: an open zenoh session (not closed by the feed).
        namespace: the node's key prefix.
        wire: the node's payload format (``zenoh-ext`` or ``json``).
        n: number of joints (vectors of another length are dropped).
    """

    def __init__(self, session: zenoh.Session, namespace: str, *, wire: str, n: int) -> None:
        self.session, self.keys, self.wire, self.n = session, Keys(namespace), wire, n
        ring = zenoh.handlers.RingChannel
        self._subs = {
            "state": session.declare_subscriber(self.keys.state, ring(RING_DEPTH)),
            "cmd": session.declare_subscriber(self.keys.cmd, ring(RING_DEPTH)),
            "status": session.declare_subscriber(self.keys.status, ring(RING_DEPTH)),
            "target": session.declare_subscriber(f"{self.keys.target_prefix}*", ring(RING_DEPTH)),
            "obstacle": session.declare_subscriber(f"{self.keys.obstacle_prefix}*",
                                                   ring(RING_DEPTH)),
        }
        self._alive = session.liveliness().declare_subscriber(
            self.keys.alive, zenoh.handlers.FifoChannel(64), history=True)

    def poll(self) -> FeedUpdate:
        """Drain every channel and decode; undecodable samples are counted, not raised."""
        out = FeedUpdate()
        for kind, sub in self._subs.items():
            while (sample := sub.try_recv()) is not None:
                try:
                    self._decode(kind, sample, out)
                except PayloadError:
                    out.dropped[kind] = out.dropped.get(kind, 0) + 1
        while (sample := self._alive.try_recv()) is not None:
            out.alive.append(sample.kind == zenoh.SampleKind.PUT)
        return out

    def _decode(self, kind: str, sample: zenoh.Sample, out: FeedUpdate) -> None:
        payload = sample.payload.to_bytes()
        if kind == "state":
            out.states.append(JointState.decode(payload, self.wire).validate(self.n))
        elif kind == "cmd":
            cmd = Command.decode(payload, self.wire)
            cmd.check_sizes(n=self.n)
            out.commands.append(cmd)
        elif kind == "status":
            out.statuses.append(Status.decode(payload, self.wire))
        elif kind == "obstacle":
            name = str(sample.key_expr)[len(self.keys.obstacle_prefix):]
            out.obstacles.append((name, ObstaclePose.decode(payload, self.wire).validate()))
        else:
            task = str(sample.key_expr)[len(self.keys.target_prefix):]
            out.targets.append((task, Target.decode(payload, self.wire).fields))

    def query_config(self, *, timeout: float = 0.5) -> dict[str, Any] | None:
        """The node's ``<ns>/config`` JSON document, or None when no node answered in time."""
        deadline = time.monotonic() + timeout
        for reply in self.session.get(self.keys.config, timeout=timeout):
            if reply.ok is not None:
                try:
                    return json.loads(reply.ok.payload.to_bytes())
                except ValueError:
                    return None
            if time.monotonic() > deadline:
                break
        return None

    def close(self) -> None:
        """Undeclare the subscribers (the session stays open)."""
        for sub in (*self._subs.values(), self._alive):
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass  # session already closed
        self._subs = {}
