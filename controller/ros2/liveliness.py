"""Liveliness tokens of the ROS graph on rmw_zenoh: node, publisher, subscription, QoS, GID.

The kinds: node ``NN``, publisher ``MP``, subscription ``MS``.

Read from rmw_zenoh_cpp ``src/detail/liveliness_utils.cpp`` (``Entity::Entity``,
``qos_to_keyexpr``, ``mangle_name``) and ``src/detail/qos.cpp`` (the defaults a QoS string
leaves out); docs/ros2.md cites the release. A token is

``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/<namespace>/<node>``
``[/<topic>/<DDS type>/<type hash>/<qos>]``

with every name mangled (``/`` -> ``%``; the root namespace and the default enclave ``/`` are
``%``). The QoS string is ``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:
<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>``, each component empty when it equals
rmw_zenoh's default (RELIABLE, VOLATILE, KEEP_LAST, depth 42, infinite durations, AUTOMATIC).
An entity's GID is XXH3-128 of its token string, the low 64 bits then the high 64 bits, each
little-endian (``simplified_XXH3_128bits``, copied ``low64`` first).
"""

from __future__ import annotations

from dataclasses import dataclass

import xxhash

from controller.ros2.keys import dds_type_name, mangle

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIPTION = "NN", "MP", "MS"
#: rmw ``rmw_qos_reliability_policy_e`` / ``..._durability_...`` / ``..._history_...`` values
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
#: rmw_zenoh's defaults (qos.cpp): a component equal to its default is left empty
DEFAULT_RELIABILITY, DEFAULT_DURABILITY, DEFAULT_HISTORY, DEFAULT_DEPTH = (
    RELIABLE, VOLATILE, KEEP_LAST, 42)


@dataclass(frozen=True)
class Qos:
    """The QoS of a publisher or subscription (durations infinite, liveliness automatic).

    Attributes:
        reliability: :data:`RELIABLE` or :data:`BEST_EFFORT`.
        durability: :data:`VOLATILE` or :data:`TRANSIENT_LOCAL`.
        history: :data:`KEEP_LAST` or :data:`KEEP_ALL`.
        depth: history depth.
    """

    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 10

    def keyexpr(self) -> str:
        """The token's QoS chunk (``::,10:,:,:,,`` for reliable, volatile, keep last 10)."""
        def part(value: int, default: int) -> str:
            return "" if value == default else str(value)
        return (f"{part(self.reliability, DEFAULT_RELIABILITY)}:"
                f"{part(self.durability, DEFAULT_DURABILITY)}:"
                f"{part(self.history, DEFAULT_HISTORY)},{part(self.depth, DEFAULT_DEPTH)}"
                ":,:,:,,")


@dataclass(frozen=True)
class NodeIdentity:
    """Who the tokens belong to.

    Attributes:
        domain_id: ROS domain id.
        zid: the zenoh session id as zenoh prints it (lowercase hex).
        node_id: the node's entity id in its context (rmw_zenoh counts from 0).
        namespace: ROS namespace (``/``: root).
        name: ROS node name.
        enclave: security enclave (``/``: the default).
    """

    domain_id: int
    zid: str
    node_id: int
    namespace: str
    name: str
    enclave: str = "/"

    def prefix(self, entity_id: int, kind: str) -> str:
        """The token up to the node name, for entity ``entity_id`` of ``kind``."""
        return "/".join((ADMIN_SPACE, str(self.domain_id), self.zid, str(self.node_id),
                         str(entity_id), kind, mangle(self.enclave), mangle(self.namespace),
                         mangle(self.name)))


def node_token(node: NodeIdentity) -> str:
    """The ``NN`` token of the node (its entity id is its node id)."""
    return node.prefix(node.node_id, NODE)


def endpoint_token(node: NodeIdentity, entity_id: int, kind: str, topic: str, msgtype: str,
                   type_hash: str, qos: Qos) -> str:
    """The ``MP`` / ``MS`` token of a publisher / subscription on ``topic`` (absolute)."""
    return "/".join((node.prefix(entity_id, kind), mangle(topic), mangle(dds_type_name(msgtype)),
                     mangle(type_hash), qos.keyexpr()))


def gid(token: str) -> bytes:
    """The 16-byte GID of the entity whose token is ``token``."""
    h = xxhash.xxh3_128_intdigest(token.encode())
    return (h & (2**64 - 1)).to_bytes(8, "little") + (h >> 64).to_bytes(8, "little")
