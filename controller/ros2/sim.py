"""The simulator's ROS 2 side: ``/joint_states`` out, the velocity command in.

What a ros2_control robot with a ``JointGroupVelocityController`` puts on the wire: a
``sensor_msgs/msg/JointState`` (names, positions, velocities) and, in, the
``std_msgs/msg/Float64MultiArray`` command in the controller's joint order. The simulator
(:class:`controller.node.sim.Simulator`) keeps its own integration and watchdog; this only
encodes its states and decodes commands into the node's :class:`~controller.node.wire.Command`
(the array carries no stamp or status: ``seq`` is the attachment's, ``state_stamp_ns`` 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import zenoh

from controller.node.wire import MALFORMED, Command, JointState, PayloadError
from controller.ros2 import attachment as att
from controller.ros2 import messages as m
from controller.ros2.graph import Ros2Graph
from controller.ros2.options import Ros2Options


class SimWire:
    """A simulated robot as the ROS 2 node ``<node_name>_sim``.

    Args:
        session: an open zenoh session.
        options: the ROS 2 options (topics, domain).
        joint_names: the names published, in the simulator's (model) order.
    """

    def __init__(self, session: zenoh.Session, options: Ros2Options,
                 joint_names: Sequence[str]) -> None:
        self.graph = Ros2Graph(session, options, node_name=f"{options.node_name}_sim")
        self.names = [str(n) for n in joint_names]
        self._js = self.graph.msgs.store.types[m.JOINT_STATE]
        self._empty = np.zeros(0)
        self.state_publisher = self.graph.advertise(options.joint_states, m.JOINT_STATE)
        self._options = options

    def subscribe_commands(self, callback: Any) -> Any:
        """Declare the command subscription; ``callback(sample)`` runs per command."""
        return self.graph.subscribe(self._options.command, m.FLOAT64_ARRAY, callback)

    def encode_state(self, state: JointState) -> bytes:
        """CDR ``sensor_msgs/msg/JointState`` of a simulator state."""
        msg = self._js(self.graph.msgs.header(state.stamp_ns), self.names,
                       np.asarray(state.position, dtype=float),
                       np.asarray(state.velocity, dtype=float), self._empty)
        return self.graph.msgs.serialize(msg, m.JOINT_STATE)

    def decode_command(self, sample: zenoh.Sample) -> Command:
        """The command of a Float64MultiArray sample; :class:`PayloadError` when not one."""
        try:
            a = self.graph.check_attachment(sample)
        except att.AttachmentError as exc:
            raise PayloadError(MALFORMED, f"attachment: {exc}") from None
        msg = self.graph.msgs.deserialize(sample.payload.to_bytes(), m.FLOAT64_ARRAY)
        return Command(seq=a.sequence_number, stamp_ns=a.source_timestamp_ns,
                       qdot=np.asarray(msg.data, dtype=float), status="", scales=self._empty)

    def close(self) -> None:
        """Undeclare every entity (idempotent)."""
        self.graph.close()
