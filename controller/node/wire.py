"""The node's messages: joint state and target in, command and status out (docs/node.md).

Each message is a dataclass whose fields carry their wire schema: ``wire("i64")`` for a stamp
[ns] or a counter, ``wire("f64[]", size="n")`` for a vector of one value per joint,
``wire("map<f64[]>", size="target_fields")`` for a task's target fields of the lengths that
task gives, and so on (:func:`~controller.node.codec.wire`, the ``metadata`` of
``dataclasses.field``). The field order is the wire order.
:func:`~controller.node.codec.message` derives ``SCHEMA`` and both codecs (zenoh-ext and JSON,
with strict decoding) from those fields once, at import. ``JointState.validate`` and
``Target.validate`` check the sized fields' lengths and finiteness
(:meth:`~controller.node.codec.Message.check_sizes`) once, at the node's boundary, plus what
the schema cannot say (a stamp > 0, at least one target field).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from controller.node.codec import (
    BAD_STAMP,
    DROP_REASONS,
    ENCODINGS,
    MALFORMED,
    MAX_PAYLOAD_BYTES,
    NON_FINITE,
    OUT_OF_ORDER,
    OUT_OF_RANGE,
    OVERSIZED,
    REJECTED,
    UNKNOWN_FIELD,
    UNKNOWN_TASK,
    WRONG_LENGTH,
    Message,
    PayloadError,
    message,
    wire,
)

__all__ = [
    "BAD_STAMP",
    "DROP_REASONS",
    "ENCODINGS",
    "MALFORMED",
    "MAX_PAYLOAD_BYTES",
    "NON_FINITE",
    "OUT_OF_ORDER",
    "OUT_OF_RANGE",
    "OVERSIZED",
    "REJECTED",
    "UNKNOWN_FIELD",
    "UNKNOWN_TASK",
    "WRONG_LENGTH",
    "Command",
    "JointState",
    "Message",
    "ObstaclePose",
    "PayloadError",
    "Status",
    "Target",
    "finite_or",
]


@message
@dataclass(eq=False)
class JointState(Message):
    """Measured joint state, ``<ns>/state/joints``.

    Attributes:
        stamp_ns: sender clock at measurement [ns since the UNIX epoch], ``i64``.
        position: (n,) joint positions [rad or m], ``f64[]``.
        velocity: (n,) joint velocities [rad/s or m/s], or empty when not measured (a JSON
            sender may leave it out), ``f64[]``.
    """

    stamp_ns: int = field(metadata=wire("i64"))
    position: np.ndarray = field(metadata=wire("f64[]", size="n"))
    velocity: np.ndarray = field(metadata=wire("f64[]", size="n", or_empty=True, optional=True),
                                 default_factory=lambda: np.zeros(0))

    def validate(self, n: int) -> JointState:
        """Check lengths against ``n`` joints, finiteness and the stamp (> 0); returns self."""
        self.check_sizes(n=n)
        if self.stamp_ns <= 0:
            raise PayloadError(BAD_STAMP, f"stamp_ns {self.stamp_ns} <= 0 (0 means no state)")
        return self


@message
@dataclass(eq=False)
class Target(Message):
    """Run-time reference of one task, ``<ns>/target/<task name>``.

    Attributes:
        stamp_ns: sender clock [ns since the UNIX epoch], ``i64``.
        fields: task target field name -> values, ``map<f64[]>`` (``Task.target_fields`` gives
            names and lengths; quaternions in x, y, z, w order; a subset of the fields may be
            sent; in JSON the entries sit next to ``stamp_ns``).
    """

    stamp_ns: int = field(metadata=wire("i64"))
    fields: dict[str, np.ndarray] = field(
        metadata=wire("map<f64[]>", size="target_fields", flat=True))

    def validate(self, target_fields: Mapping[str, int]) -> Target:
        """Check names, lengths and finiteness against a task's ``target_fields``; returns self."""
        if not self.fields:
            raise PayloadError(WRONG_LENGTH, "no target field")
        self.check_sizes(target_fields=target_fields)
        return self


@message
@dataclass(eq=False)
class ObstaclePose(Message):
    """Pose of one configured obstacle, ``<ns>/obstacle/<obstacle name>``.

    Attributes:
        stamp_ns: sender clock [ns since the UNIX epoch], ``i64`` (> 0).
        position: (3,) obstacle position [m, world], ``f64[]``.
        quaternion: (4,) orientation ``[x, y, z, w]`` in the world (norm > 0, normalised on
            arrival), or empty to keep the current one (a JSON sender may leave it out),
            ``f64[]``.
    """

    stamp_ns: int = field(metadata=wire("i64"))
    position: np.ndarray = field(metadata=wire("f64[]", size="xyz"))
    quaternion: np.ndarray = field(metadata=wire("f64[]", size="xyzw", or_empty=True,
                                                 optional=True),
                                   default_factory=lambda: np.zeros(0))

    def validate(self) -> ObstaclePose:
        """Check the lengths, finiteness, the stamp (> 0) and the quaternion's norm; self."""
        self.check_sizes(xyz=3, xyzw=4)
        if self.stamp_ns <= 0:
            raise PayloadError(BAD_STAMP, f"stamp_ns {self.stamp_ns} <= 0")
        if self.quaternion.size and not float(self.quaternion @ self.quaternion) > 1e-18:
            raise PayloadError(REJECTED, "quaternion of norm 0")
        return self


@message
@dataclass(eq=False)
class Command(Message):
    """Joint velocity command, ``<ns>/cmd/joint_velocity``.

    Attributes:
        seq: command counter, +1 per control cycle from 0, ``i64``.
        stamp_ns: node clock when the command was computed [ns since the UNIX epoch], ``i64``.
        qdot: (n,) joint velocities [rad/s or m/s], finite and inside the cycle's box, ``f64[]``
            (a receiver checks it with ``check_sizes(n=...)``).
        status: solution status (``ok``, ``scaled``, ...) or a node status (``stale_state``,
            ``guard_rejected``, ``step_error``), ``str``.
        scales: one task scale factor per priority level (empty when no solve ran), ``f64[]``.
        state_stamp_ns: ``stamp_ns`` of the joint state the command was computed from (0 when
            none: watchdog ramp) [ns], ``i64``.
    """

    seq: int = field(metadata=wire("i64"))
    stamp_ns: int = field(metadata=wire("i64"))
    qdot: np.ndarray = field(metadata=wire("f64[]", size="n"))
    status: str = field(metadata=wire("str"))
    scales: np.ndarray = field(metadata=wire("f64[]"))
    state_stamp_ns: int = field(metadata=wire("i64"), default=0)


@message
@dataclass(eq=False)
class Status(Message):
    """Node status, ``<ns>/status`` (every cycle, or every N cycles).

    Attributes:
        seq: ``seq`` of the last command published.
        stamp_ns: node clock [ns since the UNIX epoch].
        status: status of that command.
        method: method that produced it (the configured one or a fallback; ``""`` when none ran).
        fallback: name of the fallback used this cycle, ``""`` when the configured method succeeded.
        solve_time_s: method solve time [s].
        cycle_time_s: whole cycle compute time: inputs, solve, guard, encode [s].
        state_age_s: age of the joint state used [s] (since its arrival), -1.0 when none received.
        rate_hz: achieved loop rate over the last second [Hz].
        scales: per-level scale factors.
        residuals: per-level residual norms (task units).
        saturated: indices of joints at a bound of the box.
        timed_out_targets: tasks whose streamed target timed out (reset to zero feedforward).
        counters: cumulative counters (received inputs, dropped inputs by reason, deadline
            misses, fallbacks, ...); see docs/node.md.
        detail: why this cycle fell back or stopped (the rejected methods' reasons, the step
            error), ``""`` otherwise.
    """

    seq: int = field(metadata=wire("i64"))
    stamp_ns: int = field(metadata=wire("i64"))
    status: str = field(metadata=wire("str"))
    method: str = field(metadata=wire("str"))
    fallback: str = field(metadata=wire("str"))
    solve_time_s: float = field(metadata=wire("f64"))
    cycle_time_s: float = field(metadata=wire("f64"))
    state_age_s: float = field(metadata=wire("f64"))
    rate_hz: float = field(metadata=wire("f64"))
    scales: np.ndarray = field(metadata=wire("f64[]"))
    residuals: np.ndarray = field(metadata=wire("f64[]"))
    saturated: list[int] = field(metadata=wire("i64[]"))
    timed_out_targets: list[str] = field(metadata=wire("str[]"))
    counters: dict[str, int] = field(metadata=wire("map<i64>"))
    detail: str = field(metadata=wire("str"), default="")


def finite_or(value: float, default: float) -> float:
    """``value`` when finite, else ``default`` (status floats must stay JSON-encodable)."""
    return value if math.isfinite(value) else default
