"""ROS names on the rmw_zenoh wire: fully qualified topics, DDS type names, data keys.

From rmw_zenoh_cpp (docs/ros2.md cites the files): the data key of a topic is
``<domain_id>/<fully qualified topic, leading and trailing '/' stripped>/<DDS type name>/
<type hash>`` (``TopicInfo`` in ``liveliness_utils.cpp``); the DDS type name of
``pkg/msg/Name`` is ``pkg::msg::dds_::Name_`` (``type_support_common.cpp``); the type hash is
``RIHS01_<64 lowercase hex>`` (rosidl's ``type_hash.c``). In liveliness tokens every ``/`` of
a name is replaced by ``%`` (``mangle_name``).
"""

from __future__ import annotations

#: the character rmw_zenoh puts for '/' inside one chunk of a liveliness token
SLASH_REPLACEMENT = "%"


def fully_qualified(topic: str, namespace: str = "/") -> str:
    """The absolute ROS name of ``topic`` (relative names resolve against ``namespace``)."""
    if topic.startswith("/"):
        return topic
    return f"{namespace.rstrip('/')}/{topic}"


def dds_type_name(msgtype: str) -> str:
    """``sensor_msgs/msg/JointState`` -> ``sensor_msgs::msg::dds_::JointState_``."""
    package, kind, name = msgtype.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def strip_slashes(name: str) -> str:
    """``name`` without one leading and one trailing ``/`` (rmw_zenoh's ``strip_slashes``)."""
    start = 1 if name.startswith("/") else 0
    end = len(name) - 1 if name.endswith("/") and len(name) > start else len(name)
    return name[start:end]


def topic_key(domain_id: int, topic: str, msgtype: str, type_hash: str) -> str:
    """The data key of ``topic`` (absolute) carrying ``msgtype`` with ``type_hash`` (RIHS01)."""
    return f"{int(domain_id)}/{strip_slashes(topic)}/{dds_type_name(msgtype)}/{type_hash}"


def mangle(name: str) -> str:
    """``name`` with every ``/`` replaced by ``%`` (one chunk of a liveliness token)."""
    return name.replace("/", SLASH_REPLACEMENT)
