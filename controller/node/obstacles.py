"""Streamed obstacle poses: ``<ns>/obstacle/<name>`` in, the robot's collision scene moved.

A perception node publishes an :class:`~controller.node.wire.ObstaclePose` (stamp, position,
quaternion; the node's wire format) per obstacle of the configuration's ``obstacles:``; the
shape stays as configured. The node polls the subscriber once per cycle, before the solve,
and moves the obstacle to the newest valid pose of each name (in the cycle's own thread, so
a cycle never sees a half-moved scene). The obstacle's velocity is estimated from its last two
poses and their stamps (``(p_k - p_{k-1}) / (stamp_k - stamp_{k-1})``, when the stamps are at
most 1 s apart; else 0): the collision rows anticipate it. An obstacle whose stream stops
keeps its last pose (there is no timeout: a stale obstacle is still an obstacle); its velocity
is set to 0 after :data:`VELOCITY_HOLD_S` of node cycles without a new pose. A pose stamped
at or before the last one of its obstacle is dropped (``out_of_order``). Counters (in the
status):
``obstacle_received``, ``obstacle_applied``, ``obstacle_dropped`` and ``obstacle_<reason>``
(``malformed``, ``wrong_length``, ``non_finite``, ``bad_stamp``, ``rejected``, ``oversized``,
``unknown_field``, ``out_of_order``, ``unknown_name``: a name the configuration does not
have, dropped).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
import zenoh

from controller.errors import RedctlError
from controller.node.keys import Keys
from controller.node.safety import Counters
from controller.node.wire import (
    BAD_STAMP,
    MALFORMED,
    NON_FINITE,
    OUT_OF_ORDER,
    OVERSIZED,
    REJECTED,
    UNKNOWN_FIELD,
    WRONG_LENGTH,
    ObstaclePose,
    PayloadError,
)

#: the reason of a pose for a name the configuration has no obstacle of
UNKNOWN_NAME = "unknown_name"
OBSTACLE_DROP_REASONS = (OVERSIZED, MALFORMED, WRONG_LENGTH, NON_FINITE, UNKNOWN_FIELD,
                         BAD_STAMP, OUT_OF_ORDER, REJECTED, UNKNOWN_NAME)
#: node time without a new pose after which an obstacle's estimated velocity is 0 [s]
VELOCITY_HOLD_S = 0.25
#: poses stamped farther apart than this give no velocity estimate [s]
MAX_ESTIMATE_GAP_S = 1.0
#: obstacle samples zenoh may queue between two cycles (older ones are dropped by zenoh)
QUEUE = 1024


def obstacle_counter_names() -> list[str]:
    """The counters of the obstacle input, all created at 0."""
    return ["obstacle_received", "obstacle_applied", "obstacle_dropped",
            *(f"obstacle_{r}" for r in OBSTACLE_DROP_REASONS)]


class ObstacleInput:
    """The subscriber of ``<ns>/obstacle/*`` and what it does to the scene each cycle.

    Args:
        session: the node's zenoh session.
        keys: the node's keys.
        scene: the robot's :class:`~controller.collision.CollisionScene`.
        wire: the node's wire format (``zenoh-ext`` or ``json``).
        counters: the node's counters (the obstacle ones are added at 0).
        dt: the node's period [s] (:meth:`poll` runs once per cycle).
    """

    def __init__(self, session: zenoh.Session, keys: Keys, scene: Any, *, wire: str,
                 counters: Counters, dt: float) -> None:
        self.scene = scene
        self.wire = wire
        self.counters = counters
        self._hold_cycles = max(1, math.ceil(VELOCITY_HOLD_S / dt))
        #: per obstacle: (stamp [ns], position [m]) of the last pose applied, cycles since
        self._last: dict[str, tuple[int, np.ndarray]] = {}
        self._idle: dict[str, int] = {}
        for name in obstacle_counter_names():
            counters.inc(name, 0)
        self._prefix = len(keys.obstacle_prefix)
        self.subscriber = session.declare_subscriber(keys.obstacle_prefix + "*",
                                                     zenoh.handlers.FifoChannel(QUEUE))

    @classmethod
    def for_node(cls, session: zenoh.Session, keys: Keys, robot: Any, *, wire: str,
                 counters: Counters, dt: float) -> ObstacleInput | None:
        """The input of a robot whose scene has obstacles, else None (nothing declared)."""
        scene = getattr(robot, "collision", None)
        if scene is None or not scene.obstacle_names:
            return None
        return cls(session, keys, scene, wire=wire, counters=counters, dt=dt)

    def _drop(self, reason: str) -> None:
        self.counters.inc("obstacle_dropped")
        self.counters.inc(f"obstacle_{reason}")

    def poll(self) -> int:
        """Apply the newest valid pose of each obstacle queued since the last call.

        Returns the number of poses applied (one per obstacle at most).
        """
        newest: dict[str, ObstaclePose] = {}
        try:
            while (sample := self.subscriber.try_recv()) is not None:
                self.counters.inc("obstacle_received")
                name = str(sample.key_expr)[self._prefix:]
                if name not in self.scene.obstacles:
                    self._drop(UNKNOWN_NAME)
                    continue
                try:
                    pose = ObstaclePose.decode(sample.payload.to_bytes(), self.wire).validate()
                except PayloadError as exc:
                    self._drop(exc.reason)
                    continue
                last = self._last.get(name)
                if (newest[name].stamp_ns if name in newest else
                        last[0] if last is not None else 0) >= pose.stamp_ns:
                    self._drop(OUT_OF_ORDER)
                    continue
                newest[name] = pose  # arrival order: the last one wins
        except zenoh.ZError:  # the node closed meanwhile
            return 0
        for name in self._idle:
            self._idle[name] += 1
            if self._idle[name] == self._hold_cycles:
                self.scene.set_velocity(name, (0.0, 0.0, 0.0))
        for name, pose in newest.items():
            last = self._last.get(name)
            velocity = np.zeros(3)
            if last is not None and (pose.stamp_ns - last[0]) * 1e-9 <= MAX_ESTIMATE_GAP_S:
                velocity = (pose.position - last[1]) / ((pose.stamp_ns - last[0]) * 1e-9)
            quaternion = pose.quaternion if pose.quaternion.size else _quaternion(self.scene, name)
            try:
                self.scene.set_pose(name, pose.position, quaternion, velocity=velocity)
            except RedctlError:
                self._drop(REJECTED)
                continue
            self._last[name] = (pose.stamp_ns, pose.position.copy())
            self._idle[name] = 0
            self.counters.inc("obstacle_applied")
        return len(newest)

    def close(self) -> None:
        """Undeclare the subscriber (the session may already be closed)."""
        try:
            self.subscriber.undeclare()
        except zenoh.ZError:
            pass


def _quaternion(scene: Any, name: str) -> list[float]:
    """The obstacle's current orientation as ``[x, y, z, w]``."""
    R, _p = scene.pose(name)
    q = pin.Quaternion(R)
    return [q.x, q.y, q.z, q.w]
