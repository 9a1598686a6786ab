"""ROS 2 without ROS: the node on the rmw_zenoh wire (topics, CDR, the ROS graph).

Modules, one job each: :mod:`~controller.ros2.options` (``node.ros2`` options and their YAML
check), :mod:`~controller.ros2.keys` (topic names, DDS type names, data key expressions),
:mod:`~controller.ros2.attachment` (the per-sample attachment rmw_zenoh requires),
:mod:`~controller.ros2.liveliness` (graph tokens ``NN`` / ``MP`` / ``MS``, QoS strings, GIDs),
:mod:`~controller.ros2.messages` (CDR through rosbags, to and from the node's own messages),
:mod:`~controller.ros2.bridge` (the zenoh entities of one ROS 2 node beside the native keys).
The wire, with the rmw_zenoh sources it was read from: docs/ros2.md. This package module does
not import zenoh.
"""

from __future__ import annotations
