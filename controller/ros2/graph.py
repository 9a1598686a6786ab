"""One ROS 2 participant on rmw_zenoh: its node token, publishers and subscriptions.

:class:`Ros2Graph` holds what every ROS 2 entity of a zenoh session needs: the node's identity
(:class:`~controller.ros2.liveliness.NodeIdentity`), entity ids counted from the node's, a
liveliness token per entity, the data keys. :class:`RosPublisher` puts a payload with the
attachment rmw_zenoh requires (sequence number from 1, source time, the GID of its token).
Used by the control node's bridge, the simulator and the demo's target sender.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import zenoh

from controller.ros2 import attachment as att
from controller.ros2.keys import fully_qualified, topic_key
from controller.ros2.liveliness import (
    PUBLISHER,
    SUBSCRIPTION,
    NodeIdentity,
    Qos,
    endpoint_token,
    gid,
    node_token,
)
from controller.ros2.messages import Ros2Messages
from controller.ros2.options import Ros2Options


@dataclass
class RosPublisher:
    """A ROS publisher: zenoh publisher, its token and GID, the next sequence number.

    Attributes:
        publisher: the zenoh publisher on the data key.
        token: its liveliness token string.
        gid: the 16-byte GID (of the token).
        layout: the attachment layout (``positional`` or ``keyed``).
        seq: the sequence number of the next sample (rmw_zenoh starts at 1).
    """

    publisher: zenoh.Publisher
    token: str
    gid: bytes
    layout: str
    seq: int = 1

    def __post_init__(self) -> None:
        if len(self.gid) != att.GID_SIZE:
            raise att.AttachmentError(f"gid of {len(self.gid)} bytes, expected {att.GID_SIZE}")

    def put(self, payload: bytes) -> None:
        """Publish ``payload`` with the attachment (this sequence number, time now)."""
        if self.layout == "positional":
            attachment = att.encode_positional(self.seq, time.time_ns(), self.gid)
        else:
            attachment = att.encode(att.Attachment(self.seq, time.time_ns(), self.gid),
                                    self.layout)
        self.seq += 1
        self.publisher.put(payload, attachment=attachment)

    def undeclare(self) -> None:
        """Undeclare the zenoh publisher."""
        self.publisher.undeclare()


class Ros2Graph:
    """The entities of one ROS 2 node in a zenoh session (its ``NN`` token at once).

    Args:
        session: an open zenoh session.
        options: domain, node name, namespace, distro, attachment layout, QoS depth.
        node_name: overrides ``options.node_name`` (the simulator is another node).
    """

    def __init__(self, session: zenoh.Session, options: Ros2Options, *,
                 node_name: str | None = None) -> None:
        self.session = session
        self.options = options
        self.msgs = Ros2Messages(options.distro)
        self.identity = NodeIdentity(domain_id=int(options.domain_id),
                                     zid=str(session.info.zid()), node_id=0,
                                     namespace=options.namespace,
                                     name=node_name or options.node_name)
        self._next_id = 1
        self._qos = Qos(depth=options.qos_depth)
        #: ``"node"`` and each data key -> the liveliness token declared for it
        self.tokens: dict[str, str] = {"node": node_token(self.identity)}
        self._entities: list[Any] = [session.liveliness().declare_token(self.tokens["node"])]

    def _entity(self, kind: str, topic: str, msgtype: str) -> tuple[str, str]:
        topic = fully_qualified(topic, self.options.namespace)
        type_hash = self.msgs.hashes[msgtype]
        key = topic_key(self.identity.domain_id, topic, msgtype, type_hash)
        token = endpoint_token(self.identity, self._next_id, kind, topic, msgtype, type_hash,
                               self._qos)
        self._next_id += 1
        self.tokens[key] = token
        self._entities.append(self.session.liveliness().declare_token(token))
        return key, token

    def subscribe(self, topic: str, msgtype: str, handler: Any) -> Any:
        """A zenoh subscriber on the exact data key of ``topic`` (and its ``MS`` token).

        ``handler``: a zenoh handler (e.g. ``FifoChannel``) or a callback.
        """
        key, _ = self._entity(SUBSCRIPTION, topic, msgtype)
        sub = self.session.declare_subscriber(key, handler)
        self._entities.append(sub)
        return sub

    def advertise(self, topic: str, msgtype: str) -> RosPublisher:
        """A :class:`RosPublisher` on ``topic`` (and its ``MP`` token)."""
        key, token = self._entity(PUBLISHER, topic, msgtype)
        pub = self.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.DROP,
                                             express=False)
        rp = RosPublisher(pub, token, gid(token), self.options.attachment)
        self._entities.append(rp)
        return rp

    def check_attachment(self, sample: zenoh.Sample) -> att.Attachment:
        """The sample's attachment; :class:`~controller.ros2.attachment.AttachmentError`."""
        raw = sample.attachment
        return att.decode(raw.to_bytes() if raw is not None else None, self.options.attachment)

    def close(self) -> None:
        """Undeclare every token, subscriber and publisher (idempotent)."""
        entities, self._entities = self._entities, []
        for entity in entities:
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass  # the session was closed first
