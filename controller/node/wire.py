"""The node's messages: joint state and target in, command and status out (docs/node.md).

Each message is a dataclass with its ordered ``SCHEMA`` of (field, kind); encoding and strict
decoding in both wire formats come from :class:`~controller.node.codec.Message`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar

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
    "PayloadError",
    "Status",
    "Target",
    "finite_or",
]


def _require_finite(arr: np.ndarray, what: str) -> None:
    if not np.isfinite(arr).all():  # ndarray.all: half the cost of np.all here
        raise PayloadError(NON_FINITE, f"{what} has NaN or inf")


@dataclass(eq=False)
class JointState(Message):
    """Measured joint state, ``<ns>/state/joints``.

    Attributes:
        stamp_ns: sender clock at measurement [ns since the UNIX epoch].
        position: (n,) joint positions [rad or m].
        velocity: (n,) joint velocities [rad/s or m/s], or empty when not measured.
    """

    SCHEMA: ClassVar = (("stamp_ns", "i64"), ("position", "f64[]"), ("velocity", "f64[]"))
    OPTIONAL: ClassVar = frozenset({"velocity"})

    stamp_ns: int
    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.position = np.asarray(self.position, dtype=float).reshape(-1)
        self.velocity = np.asarray(self.velocity, dtype=float).reshape(-1)

    def validate(self, n: int) -> JointState:
        """Check lengths against ``n`` joints and finiteness; returns self."""
        if self.position.shape != (n,):
            raise PayloadError(WRONG_LENGTH, f"position has {self.position.size} values, expected {n}")
        if self.velocity.size not in (0, n):
            raise PayloadError(WRONG_LENGTH, f"velocity has {self.velocity.size} values, expected 0 or {n}")
        _require_finite(self.position, "position")
        _require_finite(self.velocity, "velocity")
        if self.stamp_ns <= 0:
            raise PayloadError(BAD_STAMP, f"stamp_ns {self.stamp_ns} <= 0 (0 means no state)")
        return self


@dataclass(eq=False)
class Target(Message):
    """Run-time reference of one task, ``<ns>/target/<task name>``.

    Attributes:
        stamp_ns: sender clock [ns since the UNIX epoch].
        fields: task target field name -> values (``Task.target_fields`` gives names and
            lengths; quaternions in x, y, z, w order; a subset of the fields may be sent).
    """

    SCHEMA: ClassVar = (("stamp_ns", "i64"), ("fields", "map<f64[]>"))
    FLAT: ClassVar = "fields"

    stamp_ns: int
    fields: dict[str, np.ndarray]

    def validate(self, target_fields: Mapping[str, int]) -> Target:
        """Check names, lengths and finiteness against a task's ``target_fields``; returns self."""
        if not self.fields:
            raise PayloadError(WRONG_LENGTH, "no target field")
        for key, value in self.fields.items():
            if key not in target_fields:
                raise PayloadError(UNKNOWN_FIELD, f"field {key!r} not in {sorted(target_fields)}")
            if value.shape != (target_fields[key],):
                raise PayloadError(WRONG_LENGTH,
                                   f"field {key!r} has {value.size} values, expected {target_fields[key]}")
            _require_finite(value, f"field {key!r}")
        return self


@dataclass(eq=False)
class Command(Message):
    """Joint velocity command, ``<ns>/cmd/joint_velocity``.

    Attributes:
        seq: command counter, +1 per control cycle from 0.
        stamp_ns: node clock when the command was computed [ns since the UNIX epoch].
        qdot: (n,) joint velocities [rad/s or m/s], finite and inside the cycle's box.
        status: solution status (``ok``, ``scaled``, ...) or a node status (``stale_state``,
            ``guard_rejected``, ``step_error``).
        scales: one task scale factor per priority level (empty when no solve ran).
        state_stamp_ns: ``stamp_ns`` of the joint state the command was computed from (0 when
            none: watchdog ramp).
    """

    SCHEMA: ClassVar = (("seq", "i64"), ("stamp_ns", "i64"), ("qdot", "f64[]"), ("status", "str"),
                        ("scales", "f64[]"), ("state_stamp_ns", "i64"))

    seq: int
    stamp_ns: int
    qdot: np.ndarray
    status: str
    scales: np.ndarray
    state_stamp_ns: int = 0

    def __post_init__(self) -> None:
        self.qdot = np.asarray(self.qdot, dtype=float).reshape(-1)
        self.scales = np.asarray(self.scales, dtype=float).reshape(-1)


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

    SCHEMA: ClassVar = (
        ("seq", "i64"), ("stamp_ns", "i64"), ("status", "str"), ("method", "str"),
        ("fallback", "str"), ("solve_time_s", "f64"), ("cycle_time_s", "f64"),
        ("state_age_s", "f64"), ("rate_hz", "f64"), ("scales", "f64[]"), ("residuals", "f64[]"),
        ("saturated", "i64[]"), ("timed_out_targets", "str[]"), ("counters", "map<i64>"),
        ("detail", "str"),
    )

    seq: int
    stamp_ns: int
    status: str
    method: str
    fallback: str
    solve_time_s: float
    cycle_time_s: float
    state_age_s: float
    rate_hz: float
    scales: np.ndarray
    residuals: np.ndarray
    saturated: list[int]
    timed_out_targets: list[str]
    counters: dict[str, int]
    detail: str = ""


def finite_or(value: float, default: float) -> float:
    """``value`` when finite, else ``default`` (status floats must stay JSON-encodable)."""
    return value if math.isfinite(value) else default
