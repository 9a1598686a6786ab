"""ROS 2 messages in CDR (through rosbags) to and from the node's own messages.

Inputs decode into the native :class:`~controller.node.wire.JointState` and
:class:`~controller.node.wire.Target`, so the node's own checks (lengths, finiteness, stamps,
plausibility: :class:`~controller.node.safety.InputChecker`) apply to them unchanged; what only
ROS has is checked here: joints matched by name (``missing_joint``), one name per value
(``wrong_length``), the ``header.frame_id`` of stamped targets (``wrong_frame``), CDR that does
not parse (``malformed``). Outputs encode the native :class:`~controller.node.wire.Command`
and :class:`~controller.node.wire.Status`.

rosbags is the reference codec; the two messages of every cycle (the JointState in, the
Float64MultiArray out) go through the accelerated copies of :mod:`controller.ros2.fastcdr`
unless ``Ros2Messages(fast=False)``; what the fast reader declines goes to rosbags.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from controller.node.wire import (
    MALFORMED,
    MAX_PAYLOAD_BYTES,
    OVERSIZED,
    WRONG_LENGTH,
    Command,
    JointState,
    PayloadError,
    Status,
    Target,
)
from controller.ros2.fastcdr import DiagnosticsWriter, Float64ArrayWriter, JointStateReader

#: drop reasons of ROS inputs beside the node's own (counted ``state_<reason>``, ...)
MISSING_JOINT = "missing_joint"
WRONG_FRAME = "wrong_frame"
ROS2_DROP_REASONS = (MISSING_JOINT, WRONG_FRAME)

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POINT_STAMPED = "geometry_msgs/msg/PointStamped"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
MESSAGE_TYPES = (JOINT_STATE, FLOAT64_ARRAY, TWIST_STAMPED, POSE_STAMPED, POINT_STAMPED,
                 DIAGNOSTIC_ARRAY)
_STORES = {"jazzy": Stores.ROS2_JAZZY, "kilted": Stores.ROS2_KILTED, "rolling": Stores.LATEST}
#: diagnostic_msgs/msg/DiagnosticStatus levels
OK, WARN, ERROR = 0, 1, 2
#: command statuses that are an error (the node stopped: the ramp runs)
ERROR_STATUSES = ("stale_state", "guard_rejected", "step_error")


class Ros2Messages:
    """The message types of one ROS 2 distribution and their RIHS01 type hashes.

    Args:
        distro: ``jazzy``, ``kilted`` or ``rolling`` (rosbags' type stores).
        fast: use :mod:`controller.ros2.fastcdr` for the JointState in, the command out and
            ``/diagnostics`` (False: rosbags alone, the reference).
    """

    def __init__(self, distro: str = "jazzy", *, fast: bool = True) -> None:
        self.store = get_typestore(_STORES[distro])
        self.fast = bool(fast)
        self._f64_writer = Float64ArrayWriter() if self.fast else None
        self._diag_writer = DiagnosticsWriter(self.store) if self.fast else None
        self.hashes = {t: self.store.hash_rihs01(t) for t in MESSAGE_TYPES}
        t = self.store.types
        self._time, self._header = t["builtin_interfaces/msg/Time"], t["std_msgs/msg/Header"]
        self._layout = t["std_msgs/msg/MultiArrayLayout"]([], 0)
        self._f64, self._js = t[FLOAT64_ARRAY], t[JOINT_STATE]
        self._diag, self._status = t[DIAGNOSTIC_ARRAY], t["diagnostic_msgs/msg/DiagnosticStatus"]
        self._kv = t["diagnostic_msgs/msg/KeyValue"]
        self._empty = np.zeros(0)

    def serialize(self, msg: Any, msgtype: str) -> bytes:
        """CDR (little-endian encapsulation header ``00 01 00 00``) of ``msg``."""
        return bytes(self.store.serialize_cdr(msg, msgtype))

    def deserialize(self, payload: bytes, msgtype: str) -> Any:
        """The message in ``payload``; :class:`PayloadError` (``malformed``) when not one."""
        if len(payload) > MAX_PAYLOAD_BYTES:
            raise PayloadError(OVERSIZED, f"{len(payload)} bytes > {MAX_PAYLOAD_BYTES}")
        try:
            return self.store.deserialize_cdr(payload, msgtype)
        except (SerdeError, ValueError, IndexError, KeyError, TypeError, OverflowError,
                struct.error) as exc:  # what rosbags' generated readers raise on bad bytes
            raise PayloadError(MALFORMED, f"not a {msgtype} in CDR: {exc}"[:200]) from None

    def joint_state_reader(self) -> JointStateReader | None:
        """A fast JointState reader (one per subscription: it keeps the last names), or None."""
        return JointStateReader(self.store, max_bytes=MAX_PAYLOAD_BYTES) if self.fast else None

    def header(self, stamp_ns: int, frame_id: str = "") -> Any:
        """A ``std_msgs/msg/Header`` at ``stamp_ns`` [ns since the UNIX epoch]."""
        sec, nsec = divmod(int(stamp_ns), 10**9)
        return self._header(self._time(sec, nsec), frame_id)

    # ---------------------------------------------------------------- outputs
    def command(self, cmd: Command) -> bytes:
        """``std_msgs/msg/Float64MultiArray`` of the command's joint velocities (model order)."""
        qdot = np.asarray(cmd.qdot, dtype=float)
        if self._f64_writer is not None and qdot.ndim == 1 and qdot.size:
            return self._f64_writer.encode(qdot)
        return self.serialize(self._f64(self._layout, qdot), FLOAT64_ARRAY)

    def command_joint_state(self, cmd: Command, names: Sequence[str]) -> bytes:
        """``sensor_msgs/msg/JointState`` with names and velocities of the command."""
        msg = self._js(self.header(cmd.stamp_ns), list(names), self._empty,
                       np.asarray(cmd.qdot, dtype=float), self._empty)
        return self.serialize(msg, JOINT_STATE)

    def diagnostics(self, status: Status, *, name: str, hardware_id: str,
                    joint_names: Sequence[str]) -> bytes:
        """``diagnostic_msgs/msg/DiagnosticArray``: level from the command status, key-values."""
        if status.status in ERROR_STATUSES:
            level = ERROR
        elif status.status != "ok" or status.fallback or status.saturated:
            level = WARN
        else:
            level = OK
        values = {
            "status": status.status, "method": status.method, "fallback": status.fallback,
            "scales": " ".join(f"{s:.4g}" for s in status.scales),
            "saturated_joints": " ".join(joint_names[i] for i in status.saturated
                                         if 0 <= i < len(joint_names)),
            "cycle_time_s": f"{status.cycle_time_s:.3g}", "rate_hz": f"{status.rate_hz:.1f}",
            "state_age_s": f"{status.state_age_s:.3g}",
            "timed_out_targets": " ".join(status.timed_out_targets),
            **{k: str(v) for k, v in status.counters.items()},
        }
        message = (status.status + (f" ({status.detail})" if status.detail else ""))[:400]
        writer = self._diag_writer
        if writer is not None and writer.enabled:
            sec, nsec = divmod(int(status.stamp_ns), 10**9)
            return writer.encode(sec, nsec, "", [(level, name, message, hardware_id,
                                                  list(values.items()))])
        diag = self._status(level, name, message, hardware_id,
                            [self._kv(k, v) for k, v in values.items()])
        return self.serialize(self._diag(self.header(status.stamp_ns), [diag]),
                              DIAGNOSTIC_ARRAY)


class JointMatcher:
    """Picks a model's joints by name out of ROS JointState messages.

    Args:
        names: the model's joint names, in model order.
    """

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        self._index = {name: i for i, name in enumerate(self.names)}
        self._last_names: list[str] | None = None
        self._take: np.ndarray | None = None

    def take(self, names: list[str]) -> np.ndarray:
        """Indices into a message's arrays, one per model joint (model order).

        Raises :class:`PayloadError`: ``missing_joint`` when a model joint is absent,
        ``malformed`` when a name repeats.
        """
        if names == self._last_names and self._take is not None:
            return self._take
        where = {}
        for i, name in enumerate(names):
            if name in where:
                raise PayloadError(MALFORMED, f"joint name {name!r} given twice")
            where[name] = i
        missing = [n for n in self.names if n not in where]
        if missing:
            raise PayloadError(MISSING_JOINT, f"joints {missing} not in the message "
                               f"(got {names[:12]})")
        self._take = np.array([where[n] for n in self.names], dtype=np.intp)
        self._last_names = list(names)
        return self._take


def stamp_ns(header: Any) -> int:
    """A header's stamp [ns since the UNIX epoch]."""
    return int(header.stamp.sec) * 10**9 + int(header.stamp.nanosec)


def joint_values(msg: Any, matcher: JointMatcher) -> tuple[np.ndarray, np.ndarray]:
    """(positions, velocities or empty) of ``matcher``'s joints from a ROS JointState."""
    k = len(msg.name)
    if len(msg.position) != k:
        raise PayloadError(WRONG_LENGTH, f"{k} names but {len(msg.position)} positions")
    if len(msg.velocity) not in (0, k):
        raise PayloadError(WRONG_LENGTH, f"{k} names but {len(msg.velocity)} velocities")
    take = matcher.take(msg.name)
    position = np.asarray(msg.position, float)[take]
    velocity = np.asarray(msg.velocity, float)[take] if len(msg.velocity) else \
        np.zeros(0)
    return position, velocity


def read_joint_state(msgs: Ros2Messages, payload: bytes,
                     reader: JointStateReader | None = None) -> tuple[Any, int]:
    """(message, its stamp [ns]) of a CDR JointState: ``reader`` first, else rosbags.

    The message is a rosbags JointState or a :class:`~controller.ros2.fastcdr.CdrJointState`
    (the same ``name``, ``position``, ``velocity``, ``effort``).
    """
    fast = reader.read(payload) if reader is not None else None
    if fast is not None:
        return fast, fast.stamp_ns
    msg = msgs.deserialize(payload, JOINT_STATE)
    return msg, stamp_ns(msg.header)


def joint_state(msgs: Ros2Messages, payload: bytes, matcher: JointMatcher,
                reader: JointStateReader | None = None) -> JointState:
    """The node's JointState from a CDR ``sensor_msgs/msg/JointState`` (not validated yet).

    ``reader`` (:meth:`Ros2Messages.joint_state_reader`): the fast path, rosbags when None or
    when it declines.
    """
    msg = reader.read(payload) if reader is not None else None  # read_joint_state, inlined
    if msg is not None:
        stamp = msg.sec * 1_000_000_000 + msg.nanosec
    else:
        msg = msgs.deserialize(payload, JOINT_STATE)
        stamp = stamp_ns(msg.header)
    position, velocity = joint_values(msg, matcher)
    return JointState(stamp, position, velocity)


def check_frame(header: Any, world_frame: str) -> None:
    """:class:`PayloadError` ``wrong_frame`` unless ``header.frame_id`` is ``world_frame``."""
    if header.frame_id != world_frame:
        raise PayloadError(WRONG_FRAME, f"frame_id {header.frame_id!r}, expected the world "
                           f"frame {world_frame!r}")


def twist_target(msgs: Ros2Messages, payload: bytes, rows: np.ndarray,
                 world_frame: str) -> Target:
    """``twist`` (the task's axes of [vx vy vz wx wy wz]) from a TwistStamped."""
    msg = msgs.deserialize(payload, TWIST_STAMPED)
    check_frame(msg.header, world_frame)
    lin, ang = msg.twist.linear, msg.twist.angular
    six = np.array([lin.x, lin.y, lin.z, ang.x, ang.y, ang.z])
    return Target(stamp_ns=stamp_ns(msg.header), fields={"twist": six[rows]})


def pose_target(msgs: Ros2Messages, payload: bytes, world_frame: str) -> Target:
    """``position`` and ``quaternion`` [x, y, z, w] from a PoseStamped."""
    msg = msgs.deserialize(payload, POSE_STAMPED)
    check_frame(msg.header, world_frame)
    p, q = msg.pose.position, msg.pose.orientation
    return Target(stamp_ns=stamp_ns(msg.header),
                  fields={"position": np.array([p.x, p.y, p.z]),
                          "quaternion": np.array([q.x, q.y, q.z, q.w])})


def point_target(msgs: Ros2Messages, payload: bytes, world_frame: str) -> Target:
    """``position`` from a PointStamped."""
    msg = msgs.deserialize(payload, POINT_STAMPED)
    check_frame(msg.header, world_frame)
    p = msg.point
    return Target(stamp_ns=stamp_ns(msg.header), fields={"position": np.array([p.x, p.y, p.z])})


def posture_target(msgs: Ros2Messages, payload: bytes, matcher: JointMatcher,
                   reader: JointStateReader | None = None) -> Target:
    """``position`` (and ``velocity`` when given) of a posture task's joints, by name."""
    msg, stamp = read_joint_state(msgs, payload, reader)
    position, velocity = joint_values(msg, matcher)
    fields = {"position": position}
    if velocity.size:
        fields["velocity"] = velocity
    return Target(stamp_ns=stamp, fields=fields)
