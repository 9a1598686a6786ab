"""Safety pieces of the node: input watchdogs, the stop ramp, the publish guard, drop counters.

Clock: every age here is measured on the *receiving* side with ``time.perf_counter`` [s] from
the arrival of a message, so clock offsets between machines do not matter.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from controller.errors import InputError
from controller.node.wire import (
    DROP_REASONS,
    MALFORMED,
    NON_FINITE,
    OVERSIZED,
    UNKNOWN_FIELD,
    UNKNOWN_TASK,
    WRONG_LENGTH,
    JointState,
    PayloadError,
    Target,
)


class StopRamp:
    """Brings joint velocities to zero as fast as the acceleration bounds allow.

    Each call to :meth:`next` moves every joint velocity towards 0 by at most ``a_max * dt``
    (reaching 0 exactly), so the change per cycle never exceeds the acceleration bound, and
    the ramp stays inside every box that contains both 0 and the starting velocity.

    Args:
        acceleration_limits: (n,) bounds [rad/s^2 or m/s^2], > 0; ``inf`` stops in one cycle.
        dt: control period [s].
    """

    def __init__(self, acceleration_limits: Any, dt: float) -> None:
        a = np.asarray(acceleration_limits, dtype=float).reshape(-1)
        if a.size == 0 or np.isnan(a).any() or (a <= 0.0).any():
            raise InputError("acceleration_limits", "values > 0 (inf allowed)", a.tolist())
        if not (math.isfinite(dt) and dt > 0.0):
            raise InputError("dt", "a finite number > 0 [s]", dt)
        self.acceleration_limits = a
        self.dt = float(dt)
        self._step = a * self.dt  # largest velocity change per cycle [rad/s]

    def next(self, qdot: np.ndarray) -> np.ndarray:
        """The velocity of the next cycle on the way to zero [rad/s or m/s]."""
        mag = np.maximum(np.abs(qdot) - self._step, 0.0)
        return np.copysign(mag, qdot) + 0.0  # + 0.0 turns -0.0 into 0.0

    def cycles_to_stop(self, qdot: np.ndarray) -> int:
        """Number of :meth:`next` calls that bring ``qdot`` to exactly zero (counted, not estimated)."""
        cycles = 0
        while np.any(qdot != 0.0):
            qdot = self.next(qdot)
            cycles += 1
        return cycles

    def time_to_stop(self, qdot: np.ndarray) -> float:
        """Time the ramp takes from ``qdot`` to zero [s] (whole cycles)."""
        return self.cycles_to_stop(qdot) * self.dt


class Watchdog:
    """The age of the latest input against a timeout.

    Args:
        timeout: inputs older than this are stale [s], > 0.
    """

    def __init__(self, timeout: float) -> None:
        if not (math.isfinite(timeout) and timeout > 0.0):
            raise InputError("timeout", "a finite number > 0 [s]", timeout)
        self.timeout = float(timeout)

    def age(self, arrival: float | None, now: float) -> float | None:
        """Seconds since ``arrival`` (``None`` when nothing ever arrived)."""
        return None if arrival is None else now - arrival

    def stale(self, arrival: float | None, now: float) -> bool:
        """True when nothing arrived or the last arrival is older than the timeout."""
        return arrival is None or now - arrival > self.timeout


def command_is_safe(qdot: np.ndarray, lower: np.ndarray, upper: np.ndarray, *,
                    tol: float = 1e-9) -> bool:
    """The final check before publishing: ``qdot`` finite and inside ``[lower, upper]`` (+ tol)."""
    return bool(
        qdot.shape == lower.shape
        and np.isfinite(qdot).all()
        and (qdot >= lower - tol).all()
        and (qdot <= upper + tol).all()
    )


class Counters:
    """Thread-safe cumulative counters (zenoh callbacks increment, the loop reads)."""

    def __init__(self, names: Iterable[str] = ()) -> None:
        self._lock = threading.Lock()
        self._values: dict[str, int] = {name: 0 for name in names}

    def inc(self, name: str, amount: int = 1) -> None:
        """Add ``amount`` to counter ``name`` (created at 0)."""
        with self._lock:
            self._values[name] = self._values.get(name, 0) + amount

    def __getitem__(self, name: str) -> int:
        return self._values.get(name, 0)

    def snapshot(self) -> dict[str, int]:
        """A copy of every counter."""
        with self._lock:
            return dict(self._values)


#: the drop reasons each input kind can have
INPUT_DROP_REASONS: dict[str, tuple[str, ...]] = {
    "state": (OVERSIZED, MALFORMED, WRONG_LENGTH, NON_FINITE, UNKNOWN_FIELD),
    "target": DROP_REASONS,
}


def drop_counter_names() -> list[str]:
    """``<kind>_received``, ``<kind>_dropped`` and ``<kind>_<reason>`` for states and targets."""
    names = []
    for kind, reasons in INPUT_DROP_REASONS.items():
        names += [f"{kind}_received", f"{kind}_dropped"] + [f"{kind}_{r}" for r in reasons]
    return names


class InputChecker:
    """Decodes and validates incoming payloads, counting every drop by reason.

    Args:
        n: number of joints of the robot.
        target_fields: task name -> that task's ``target_fields`` (field name -> length).
        wire: ``"zenoh-ext"`` or ``"json"``.
        counters: where the ``state_*`` and ``target_*`` counts go.
    """

    def __init__(self, n: int, target_fields: Mapping[str, Mapping[str, int]], *, wire: str,
                 counters: Counters) -> None:
        self.n = int(n)
        self.target_fields = {k: dict(v) for k, v in target_fields.items()}
        self.wire = wire
        self.counters = counters

    def _drop(self, kind: str, exc: PayloadError) -> None:
        self.counters.inc(f"{kind}_dropped")
        self.counters.inc(f"{kind}_{exc.reason}")

    def state(self, payload: bytes) -> JointState | None:
        """The decoded, validated joint state, or None (counted) when it must be dropped."""
        self.counters.inc("state_received")
        try:
            return JointState.decode(payload, self.wire).validate(self.n)
        except PayloadError as exc:
            self._drop("state", exc)
            return None

    def target(self, task: str, payload: bytes) -> Target | None:
        """The decoded, validated target of ``task``, or None (counted) when it must be dropped."""
        self.counters.inc("target_received")
        try:
            fields = self.target_fields.get(task)
            if fields is None:
                raise PayloadError(UNKNOWN_TASK, f"no task {task!r}; known: {sorted(self.target_fields)}")
            return Target.decode(payload, self.wire).validate(fields)
        except PayloadError as exc:
            self._drop("target", exc)
            return None

    def rejected_target(self) -> None:
        """Count a target the controller refused (``set_target`` raised)."""
        self.counters.inc("target_dropped")
        self.counters.inc("target_rejected")
