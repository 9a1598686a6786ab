"""Safety pieces of the node: input watchdogs, the stop ramp, the publish guard, drop counters.

The publish guard is :func:`controller.guard.check_command` (the runtime's guard, with the
acceleration step); :func:`command_is_safe` is it as a bool.

Clock: every age here is measured on the *receiving* side with ``time.perf_counter`` [s] from
the arrival of a message, so clock offsets between machines do not matter.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from controller import guard
from controller.errors import InputError
from controller.guard import DEFAULT_TOLERANCE
from controller.node import codec
from controller.node.plausibility import Plausibility
from controller.node.wire import JointState, PayloadError, Target


class StopRamp:
    """Brings joint velocities to zero as fast as the acceleration bounds allow.

    Each call to :meth:`next` moves every joint velocity towards 0 by at most ``a_max * h``
    (``h``: the step given to it, default ``dt``; reaching 0 exactly), so the change per cycle never exceeds the acceleration bound, and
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

    def next(self, qdot: np.ndarray, *, h: float | None = None) -> np.ndarray:
        """The velocity of the next cycle on the way to zero [rad/s or m/s].

        ``h``: the time since ``qdot`` was sent [s] (None: ``dt``): the step is ``a_max * h``.
        """
        step = self._step if h is None else self.acceleration_limits * h
        mag = np.maximum(np.abs(qdot) - step, 0.0)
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
                    tol: float = DEFAULT_TOLERANCE, previous: np.ndarray | None = None,
                    max_step: np.ndarray | None = None) -> bool:
    """The final check before publishing: True when ``qdot`` is safe to publish.

    Safe: ``qdot`` finite and inside ``[lower, upper]`` (+ tol), and, with ``previous`` and
    ``max_step`` (per joint, ``a_max * h``, h the real step since it), no joint changed by more than ``max_step`` (+ tol)
    since the previous command: acceleration-continuous.

    The guard of the runtime and the node, :func:`controller.guard.check_command`, as a bool.
    """
    return guard.check_command(qdot, lower, upper, tol=tol, previous=previous,
                               max_step=max_step).passed


class Counters:
    """Thread-safe cumulative counters.

    Any thread increments (e.g. a client's callbacks or the node's loop); another reads.

    Args:
        names: the counters that exist from the start, at 0 (others are created at 0 by their
            first :meth:`inc`).
    """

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
    "state": (codec.OVERSIZED, codec.MALFORMED, codec.WRONG_LENGTH, codec.NON_FINITE,
              codec.UNKNOWN_FIELD, codec.OUT_OF_RANGE, codec.BAD_STAMP, codec.OUT_OF_ORDER),
    "target": codec.DROP_REASONS,
}

#: the drop reasons whose detail is noted for the next status (:meth:`InputChecker.take_notes`)
_NOTED_REASONS = (codec.REJECTED, codec.OUT_OF_RANGE, codec.OUT_OF_ORDER, codec.BAD_STAMP)


def drop_counter_names() -> list[str]:
    """``<kind>_received``, ``<kind>_dropped`` and ``<kind>_<reason>`` for states and targets."""
    names = []
    for kind, reasons in INPUT_DROP_REASONS.items():
        names += [f"{kind}_received", f"{kind}_dropped"] + [f"{kind}_{r}" for r in reasons]
    return names


#: a joint state stamped more than this ahead of the node's wall clock is a bad stamp: it would
#: make every later (true) state look out of order [ns]
MAX_STAMP_LEAD_NS = 3600 * 10**9


class InputChecker:
    """Decodes and validates incoming payloads, counting every drop by reason.

    Checks, in order: size, decoding, lengths, finiteness, the stamp (> 0 and at most
    :data:`MAX_STAMP_LEAD_NS` ahead of the node's wall clock: ``bad_stamp``), then
    plausibility (:mod:`controller.node.plausibility`) and, for states, the order of stamps: a
    state stamped before the last accepted one is dropped (``out_of_order``) while that one is
    fresh (arrived less than ``order_window`` ago; after that any stamp starts a new sequence,
    so a sender whose clock stepped back is not locked out). A dropped input changes nothing:
    the last good one stays in force (and a state ages towards the watchdog).

    Args:
        n: number of joints of the robot.
        target_fields: task name -> that task's ``target_fields`` (field name -> length).
        wire: ``"zenoh-ext"`` or ``"json"``.
        counters: where the ``state_*`` and ``target_*`` counts go.
        plausibility: the range checks, or None (none: decoding checks only).
        order_window: how long the last accepted state's stamp orders later ones [s] (the
            node passes its state timeout).
    """

    def __init__(self, n: int, target_fields: Mapping[str, Mapping[str, int]], *, wire: str,
                 counters: Counters, plausibility: Plausibility | None = None,
                 order_window: float = math.inf) -> None:
        self.n = int(n)
        self.target_fields = {k: dict(v) for k, v in target_fields.items()}
        self.wire = wire
        self.counters = counters
        self.plausibility = plausibility
        self._lock = threading.Lock()
        self.order_window = float(order_window)
        self._last_stamp = 0  # stamp_ns of the last accepted state
        self._last_arrival = -math.inf  # its arrival [perf_counter s]
        self._notes: list[str] = []  # why inputs were rejected, for the next status detail

    def _drop(self, kind: str, exc: PayloadError) -> None:
        self.counters.inc(f"{kind}_dropped")
        self.counters.inc(f"{kind}_{exc.reason}")
        if exc.reason in _NOTED_REASONS:
            with self._lock:
                if len(self._notes) < 8:
                    self._notes.append(f"{kind} {exc.reason}: {exc.detail}")

    def take_notes(self) -> list[str]:
        """The reasons of the inputs rejected since the last call (at most 8), oldest first."""
        with self._lock:
            notes, self._notes = self._notes, []
        return notes

    @property
    def last_stamp(self) -> int:
        """``stamp_ns`` of the last accepted state (0: none yet)."""
        return self._last_stamp

    def state(self, payload: Any, *, superseded: int | None = None,
              decode: Callable[[Any], JointState] | None = None) -> JointState | None:
        """The decoded, validated joint state, or None (counted) when it must be dropped.

        ``decode``: turns ``payload`` into a JointState (raising PayloadError), for another
        wire (:mod:`controller.ros2`); default: the node's own codec (``payload``: bytes).

        ``superseded``: a newer state of the same batch was already accepted, and this is the
        stamp of the state accepted before that batch: the payload is checked (out of order
        when stamped before it) and its drop counted, but it does not enter the order of
        stamps (the state is returned, to be discarded).
        """
        self.counters.inc("state_received")
        try:
            state = (JointState.decode(payload, self.wire) if decode is None
                     else decode(payload)).validate(self.n)
            if self.plausibility is not None:
                why = self.plausibility.state(state.position, state.velocity)
                if why is not None:
                    raise PayloadError(codec.OUT_OF_RANGE, why)
            if state.stamp_ns > time.time_ns() + MAX_STAMP_LEAD_NS:
                raise PayloadError(codec.BAD_STAMP, f"stamp_ns {state.stamp_ns} more than "
                                   f"{MAX_STAMP_LEAD_NS // 10**9} s ahead of the node's clock")
            if superseded is not None:
                if state.stamp_ns < superseded:
                    raise PayloadError(codec.OUT_OF_ORDER, f"stamp_ns {state.stamp_ns} before the "
                                       f"last accepted state's {superseded}")
                return state
            now = time.perf_counter()
            with self._lock:
                if state.stamp_ns < self._last_stamp and \
                        now - self._last_arrival <= self.order_window:
                    raise PayloadError(codec.OUT_OF_ORDER, f"stamp_ns {state.stamp_ns} before "
                                       f"the last accepted state's {self._last_stamp}")
                self._last_stamp, self._last_arrival = state.stamp_ns, now
            return state
        except PayloadError as exc:
            self._drop("state", exc)
            return None

    def target(self, task: str, payload: Any, *,
               decode: Callable[[Any], Target] | None = None) -> Target | None:
        """The decoded, validated target of ``task``, or None (counted) when it must be dropped.

        ``decode``: as for :meth:`state`.
        """
        self.counters.inc("target_received")
        try:
            fields = self.target_fields.get(task)
            if fields is None:
                raise PayloadError(codec.UNKNOWN_TASK,
                                   f"no task {task!r}; known: {sorted(self.target_fields)}")
            target = (Target.decode(payload, self.wire) if decode is None
                      else decode(payload)).validate(fields)
            if self.plausibility is not None:
                why = self.plausibility.target(task, target.fields)
                if why is not None:
                    raise PayloadError(codec.REJECTED, why)
            return target
        except PayloadError as exc:
            self._drop("target", exc)
            return None

    def rejected_target(self, why: str = "") -> None:
        """Count a target the controller refused (``set_target`` raised)."""
        self._drop("target", PayloadError(codec.REJECTED, why or "refused by the task"))
