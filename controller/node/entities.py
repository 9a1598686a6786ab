"""What a node or a simulator declares on its zenoh session, undeclared once by ``close()``.

:class:`ControlNode <controller.node.node.ControlNode>` and :class:`Simulator
<controller.node.sim.Simulator>` publish from their loop while another thread may close them:
both hold one lock around each publication and around the closed flag, so that once
``close()`` has set the flag no publication starts on an undeclared publisher.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import zenoh

if TYPE_CHECKING:
    from typing_extensions import Self


class DeclaredEntities:
    """Mixin: ``close()`` undeclares the zenoh entities of :meth:`_zenoh_entities` once.

    The class sets, at construction: ``_pub_lock`` (a :class:`threading.Lock` its publishers
    hold), ``_closed`` (False; publications check it under the lock) and ``ros2`` (a ROS 2
    bridge with a ``close()``, or None). Used as a context manager, it closes on exit. The
    session itself stays open (its owner closes it).
    """

    _pub_lock: threading.Lock
    _closed: bool
    ros2: Any

    def _zenoh_entities(self) -> Sequence[Any]:
        """The declared publishers, subscribers, queryables and tokens, in undeclare order."""
        raise NotImplementedError

    def close(self) -> None:
        """Undeclare every zenoh entity, then close the ROS 2 bridge; the session stays open.

        Idempotent, and safe while the loop runs: later publications send nothing.
        """
        with self._pub_lock:
            if self._closed:
                return
            self._closed = True
        for entity in self._zenoh_entities():
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass  # the session was closed first: nothing left to undeclare
        if self.ros2 is not None:
            self.ros2.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
