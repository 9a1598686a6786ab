"""``redctl view``: a live browser view of a running node, fed read-only from its zenoh keys.

One job per module:

* :mod:`~controller.view.geometry`: the robot's visual parts (example-robot-data / URDF meshes
  through pinocchio's visual ``GeometryModel``, or link capsules for DH robots) and their world
  placements at a configuration.
* :mod:`~controller.view.feed`: the zenoh subscriptions (state, command, status, targets,
  liveliness), decoded with the node's own wire codecs; it never publishes.
* :mod:`~controller.view.elements`: what a scene is made of (frozen data) and the obstacles hook.
* :mod:`~controller.view.scene`: the scene model (part placements, frames, velocity
  bars against the cycle's box, status text) built from the feed, testable without a browser.
* :mod:`~controller.view.render`: draws a scene with viser (the only module importing it).
* :mod:`~controller.view.cli`: the ``redctl view`` command.

See docs/view.md.
"""
