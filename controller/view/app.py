"""The viewer: feed, scene model and viser page together, stepped at a fixed display rate."""

from __future__ import annotations

import contextlib
import io
import threading
import time
from typing import Any

from controller.view.elements import Scene
from controller.view.feed import ViewFeed
from controller.view.scene import SceneModel

#: page updates per second
DEFAULT_UPDATE_HZ = 30.0


class Viewer:
    """A live page of the node under ``namespace``, served on ``http://host:port/``.

    Args:
        cfg: the node's configuration (the view builds its own robot and tasks from it).
        session: an open zenoh session (read-only use; not closed by the viewer).
        namespace: the node's key prefix. wire: its payload format.
        host, port: where the page is served (viser takes the next free port when ``port``
            is taken; :attr:`url` says which).
        update_hz: page updates per second.
        state_timeout: the node's state timeout [s] (default: the node's ``<ns>/config``
            answer, else the YAML's).
    """

    def __init__(self, cfg: Any, session: Any, *, namespace: str, wire: str,
                 host: str = "127.0.0.1", port: int = 8080, update_hz: float = DEFAULT_UPDATE_HZ,
                 state_timeout: float | None = None) -> None:
        import viser

        from controller.view.render import ViserView

        self.period = 1.0 / float(update_hz)
        self.feed = ViewFeed(session, namespace, wire=wire, n=cfg.robot.n)
        self.model = SceneModel(cfg, state_timeout=state_timeout)
        self._fixed_timeout = state_timeout is not None
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner regardless
            self.server = viser.ViserServer(host=host, port=int(port), verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}/"
        self.view = ViserView(self.server, self.model, title=namespace)
        self.scene: Scene | None = None
        self.steps = 0

    def step(self) -> Scene:
        """Drain the feed, update the model and draw once; returns the scene drawn."""
        update = self.feed.poll()
        if any(update.alive):  # the node (re)appeared: its settings may have changed
            doc = self.feed.query_config()
            if doc is not None:
                timeout = self.model.state_timeout
                self.model.use_node_config(doc)
                if self._fixed_timeout:
                    self.model.state_timeout = timeout
        self.scene = self.model.update(update)
        self.view.draw(self.scene)
        self.steps += 1
        return self.scene

    def run(self, *, stop: threading.Event | None = None, duration: float | None = None) -> None:
        """Step every period until ``stop`` is set or ``duration`` [s] has passed."""
        stop = stop or threading.Event()
        t0 = time.monotonic()
        next_t = t0
        while not stop.is_set() and (duration is None or time.monotonic() - t0 < duration):
            self.step()
            next_t = max(next_t + self.period, time.monotonic() - self.period)  # no catch-up burst
            stop.wait(max(0.0, next_t - time.monotonic()))

    def close(self) -> None:
        """Undeclare the subscriptions and stop the web server."""
        self.feed.close()
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
