"""Task targets sent as ROS 2 messages (the demo's target generator on the ROS 2 wire).

A frame task's ``twist`` goes out as a ``geometry_msgs/msg/TwistStamped`` on
``<prefix>/<task>/twist`` (the task's axes placed in [vx vy vz wx wy wz], the others 0); a
``position`` with a ``quaternion`` as a PoseStamped on ``.../pose``, a ``position`` alone as a
PointStamped on ``.../point``; all stamped in the world frame.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import zenoh

from controller.ros2 import messages as m
from controller.ros2.graph import Ros2Graph, RosPublisher
from controller.ros2.options import Ros2Options

_FRAME_AXES = ("x", "y", "z", "rx", "ry", "rz")


class TargetSender:
    """Publishes targets of a stack's tasks as the ROS 2 node ``<node_name>_targets``.

    Args:
        session: an open zenoh session.
        options: the ROS 2 options (domain, target prefix).
        world_frame: the ``header.frame_id`` of every target.
    """

    def __init__(self, session: zenoh.Session, options: Ros2Options, world_frame: str) -> None:
        self.graph = Ros2Graph(session, options, node_name=f"{options.node_name}_targets")
        self.options, self.world_frame = options, world_frame
        self._pubs: dict[tuple[str, str], RosPublisher] = {}
        t = self.graph.msgs.store.types
        self._twist, self._vec = t["geometry_msgs/msg/Twist"], t["geometry_msgs/msg/Vector3"]
        self._point, self._pose = t["geometry_msgs/msg/Point"], t["geometry_msgs/msg/Pose"]
        self._quat = t["geometry_msgs/msg/Quaternion"]
        self._types = {m.TWIST_STAMPED: t[m.TWIST_STAMPED], m.POSE_STAMPED: t[m.POSE_STAMPED],
                       m.POINT_STAMPED: t[m.POINT_STAMPED]}

    def _put(self, task: str, suffix: str, msgtype: str, body: Any, stamp_ns: int) -> None:
        pub = self._pubs.get((task, suffix))
        if pub is None:
            pub = self.graph.advertise(f"{self.options.target_prefix}/{task}/{suffix}", msgtype)
            self._pubs[(task, suffix)] = pub
        msg = self._types[msgtype](self.graph.msgs.header(stamp_ns, self.world_frame), body)
        pub.put(self.graph.msgs.serialize(msg, msgtype))

    def send(self, task: Any, fields: Mapping[str, Any], *, stamp_ns: int | None = None) -> None:
        """Send ``fields`` (the node's target field names) of ``task`` (a task object)."""
        stamp = time.time_ns() if stamp_ns is None else stamp_ns
        if "twist" in fields:
            six = np.zeros(6)
            six[[_FRAME_AXES.index(a) for a in task.axes]] = np.asarray(fields["twist"], float)
            body = self._twist(self._vec(*six[:3]), self._vec(*six[3:]))
            self._put(task.name, "twist", m.TWIST_STAMPED, body, stamp)
        if "position" in fields:
            p = self._point(*np.asarray(fields["position"], dtype=float))
            if "quaternion" in fields:
                body = self._pose(p, self._quat(*np.asarray(fields["quaternion"], dtype=float)))
                self._put(task.name, "pose", m.POSE_STAMPED, body, stamp)
            else:
                self._put(task.name, "point", m.POINT_STAMPED, p, stamp)

    def close(self) -> None:
        """Undeclare every entity (idempotent)."""
        self.graph.close()
