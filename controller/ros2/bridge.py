"""The controller as one ROS 2 node on rmw_zenoh, beside the native keys, in one session.

:class:`Ros2Bridge` declares, through a :class:`~controller.ros2.graph.Ros2Graph`, the node's
token, a subscription (token + zenoh subscriber on the exact data key: rmw_zenoh matches type
hashes exactly, no wildcard) for the joint states and for each task target topic, and a
publisher (token + zenoh publisher) for the command, the optional JointState command and
``/diagnostics``. It gives the :class:`~controller.node.node.ControlNode` its extra inputs
(:attr:`state_inputs`, :attr:`target_inputs`: a subscriber and a decoder into the node's own
messages) and takes its outputs (:meth:`publish_command`, :meth:`publish_status`). The node
keeps every rule (validation, plausibility, watchdogs, guard): the bridge only translates.

Every decoder first requires rmw_zenoh's attachment (a sample without one, or with a broken
one, is dropped as ``malformed``, as rmw_zenoh drops it).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import zenoh

from controller.node.wire import MALFORMED, Command, PayloadError, Status
from controller.ros2 import attachment as att
from controller.ros2 import messages as m
from controller.ros2.graph import Ros2Graph
from controller.ros2.options import Ros2Options
from tasks.frame import FrameTask
from tasks.point import PointTask
from tasks.posture import PostureTask

#: ``/diagnostics`` is published at most this often [Hz] (ROS tools expect ~1-10 Hz)
DIAGNOSTICS_HZ = 10.0
_FRAME_AXES = ("x", "y", "z", "rx", "ry", "rz")


def root_frame(robot: Any) -> str:
    """The model's root frame: the first frame attached to the universe (else ``universe``)."""
    frames = list(robot.model.frames)
    for frame in frames[1:]:
        if frame.parentJoint == 0:
            return str(frame.name)
    return str(frames[0].name) if frames else "universe"


class Ros2Bridge:
    """The ROS 2 side of a control node (see the module docstring).

    Args:
        session: the node's open zenoh session.
        controller: the :class:`controller.runtime.Controller` (joint names, tasks, robot).
        options: the ROS 2 options.
        queue: FIFO depth of each subscriber (the node's input queue).
    """

    def __init__(self, session: zenoh.Session, controller: Any, options: Ros2Options, *,
                 queue: int = 4096) -> None:
        self.options = options
        self.graph = Ros2Graph(session, options)
        self.msgs, self.tokens = self.graph.msgs, self.graph.tokens
        self.joint_names = [str(n) for n in controller.joint_names]
        stack = controller.stack
        self.world_frame = options.world_frame or root_frame(stack.robot)
        fifo = zenoh.handlers.FifoChannel
        matcher = m.JointMatcher(self.joint_names)
        msgs, reader = self.msgs, self.msgs.joint_state_reader()
        self.state_inputs: list[tuple[Any, Callable[[zenoh.Sample], Any]]] = [
            (self.graph.subscribe(options.joint_states, m.JOINT_STATE, fifo(queue)),
             self._checked(lambda p: m.joint_state(msgs, p, matcher, reader)))]
        self.target_inputs: list[tuple[Any, str, Callable[[zenoh.Sample], Any]]] = []
        for name, task in stack.tasks.items():
            for suffix, msgtype, decode in self._target_decoders(task):
                topic = f"{options.target_prefix}/{name}/{suffix}"
                self.target_inputs.append(
                    (self.graph.subscribe(topic, msgtype, fifo(queue)), name, decode))
        self._cmd = self.graph.advertise(options.command, m.FLOAT64_ARRAY)
        self._cmd_js = (self.graph.advertise(options.joint_velocity, m.JOINT_STATE)
                        if options.command_joint_state else None)
        self._diag = self.graph.advertise(options.diagnostics, m.DIAGNOSTIC_ARRAY)
        self._diag_next = 0.0
        self._hardware_id = str(getattr(stack.robot, "name", "robot"))

    def _target_decoders(self, task: Any) -> list[tuple[str, str, Callable[[zenoh.Sample], Any]]]:
        """(topic suffix, message type, decoder) of each target topic of ``task``.

        Frame tasks: ``twist``, ``pose`` and ``point`` (the position alone); point tasks:
        ``point``; posture tasks: ``joints`` (by name).
        """
        msgs, world = self.msgs, self.world_frame
        point = ("point", m.POINT_STAMPED, self._checked(lambda p: m.point_target(msgs, p, world)))
        if isinstance(task, FrameTask):
            rows = np.array([_FRAME_AXES.index(a) for a in task.axes], dtype=np.intp)
            return [("twist", m.TWIST_STAMPED,
                     self._checked(lambda p: m.twist_target(msgs, p, rows, world))),
                    ("pose", m.POSE_STAMPED,
                     self._checked(lambda p: m.pose_target(msgs, p, world))), point]
        if isinstance(task, PointTask):
            return [point]
        if isinstance(task, PostureTask):
            matcher = m.JointMatcher([self.joint_names[int(i)] for i in task.joints])
            reader = msgs.joint_state_reader()
            return [("joints", m.JOINT_STATE,
                     self._checked(lambda p: m.posture_target(msgs, p, matcher, reader)))]
        return []

    def _checked(self, decode: Callable[[bytes], Any]) -> Callable[[zenoh.Sample], Any]:
        """``decode`` of the payload, after the attachment check (``malformed`` without one)."""
        check, layout = att.check, self.options.attachment

        def run(sample: zenoh.Sample) -> Any:
            raw = sample.attachment
            try:
                check(raw.to_bytes() if raw is not None else None, layout)
            except att.AttachmentError as exc:
                raise PayloadError(MALFORMED, f"attachment: {exc}") from None
            return decode(sample.payload.to_bytes())
        return run

    # ---------------------------------------------------------------- outputs
    def publish_command(self, cmd: Command) -> None:
        """Publish ``cmd`` as Float64MultiArray (and JointState when configured)."""
        self._cmd.put(self.msgs.command(cmd))
        if self._cmd_js is not None:
            self._cmd_js.put(self.msgs.command_joint_state(cmd, self.joint_names))

    def publish_status(self, status: Status) -> None:
        """Publish ``status`` on ``/diagnostics`` (at most :data:`DIAGNOSTICS_HZ`)."""
        now = time.perf_counter()
        if now < self._diag_next:
            return
        self._diag_next = now + 1.0 / DIAGNOSTICS_HZ
        self._diag.put(self.msgs.diagnostics(
            status, name=f"{self.options.node_name}: controller", hardware_id=self._hardware_id,
            joint_names=self.joint_names))

    def describe(self) -> dict[str, Any]:
        """The ROS 2 side for the node's ``<ns>/config``: world frame, keys and tokens."""
        return {"domain_id": self.graph.identity.domain_id, "node": self.options.node_name,
                "world_frame": self.world_frame, "attachment": self.options.attachment,
                "tokens": dict(self.tokens)}

    def close(self) -> None:
        """Undeclare every token, subscriber and publisher (idempotent)."""
        self.graph.close()
