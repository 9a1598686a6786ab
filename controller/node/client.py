"""A Python client of the control node, and a helper to run a loop in a background thread.

:class:`NodeClient` publishes joint states and targets, records the commands and status
messages it receives (with their arrival time), and queries ``<ns>/config``. The demo, the
benchmark and the tests use it; it is also the reference for writing a client in another
language (see docs/node.md).
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import zenoh

from controller.node.keys import Keys
from controller.node.wire import ENCODINGS, Command, JointState, PayloadError, Status, Target

if TYPE_CHECKING:
    from typing_extensions import Self


class NodeClient:
    """Talks to a node under ``namespace``.

    Args:
        session: an open zenoh session (not closed by the client).
        namespace: the node's key prefix.
        wire: payload format of the node.
        block: publish with ``CongestionControl.BLOCK`` (no sample dropped; tests) instead of
            ``DROP`` (a live client).
        record: keep every command and status received (else only the latest).
    """

    def __init__(self, session: zenoh.Session, namespace: str, *, wire: str = "zenoh-ext",
                 block: bool = False, record: bool = True) -> None:
        self.session = session
        self.keys = Keys(namespace)
        self.wire = wire
        self.record = record
        self._cc = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        self._encoding = zenoh.Encoding(ENCODINGS[wire])
        self._lock = threading.Lock()
        self.commands: list[tuple[float, Command]] = []  # (arrival [perf_counter s], command)
        self.statuses: list[tuple[float, Status]] = []
        self.undecodable = 0
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._subs = [session.declare_subscriber(self.keys.cmd, self._on_cmd),
                      session.declare_subscriber(self.keys.status, self._on_status)]

    # ------------------------------------------------------------------ receive
    def _on_cmd(self, sample: zenoh.Sample) -> None:
        self._store(sample, Command, self.commands)

    def _on_status(self, sample: zenoh.Sample) -> None:
        self._store(sample, Status, self.statuses)

    def _store(self, sample: zenoh.Sample, cls: Any, out: list) -> None:
        arrival = time.perf_counter()
        try:
            msg = cls.decode(sample.payload.to_bytes(), self.wire)
        except PayloadError:
            self.undecodable += 1
            return
        with self._lock:
            if not self.record:
                out.clear()
            out.append((arrival, msg))

    def last_command(self) -> Command | None:
        """The latest command received, or None."""
        with self._lock:
            return self.commands[-1][1] if self.commands else None

    def last_status(self) -> Status | None:
        """The latest status received, or None."""
        with self._lock:
            return self.statuses[-1][1] if self.statuses else None

    def snapshot(self) -> tuple[list[tuple[float, Command]], list[tuple[float, Status]]]:
        """Copies of the recorded commands and statuses."""
        with self._lock:
            return list(self.commands), list(self.statuses)

    def wait_for(self, predicate: Callable[[], bool], timeout: float, *, poll: float = 1e-3) -> bool:
        """Poll ``predicate`` until it is true (True) or ``timeout`` [s] passes (False)."""
        end = time.perf_counter() + timeout
        while True:
            if predicate():
                return True
            if time.perf_counter() > end:
                return False
            time.sleep(poll)

    # ------------------------------------------------------------------ send
    def _publisher(self, key: str) -> zenoh.Publisher:
        pub = self._pubs.get(key)
        if pub is None:
            pub = self._pubs[key] = self.session.declare_publisher(
                key, encoding=self._encoding, congestion_control=self._cc, express=False)
        return pub

    def send_state(self, position: Any, velocity: Any = (), *, stamp_ns: int | None = None) -> int:
        """Publish a joint state [rad, rad/s]; returns its stamp [ns]."""
        stamp = time.time_ns() if stamp_ns is None else int(stamp_ns)
        self._publisher(self.keys.state).put(JointState(stamp, position, velocity).encode(self.wire))
        return stamp

    def send_target(self, task: str, *, stamp_ns: int | None = None, **fields: Any) -> int:
        """Publish target fields of ``task`` (e.g. ``position=[x, y, z]``); returns the stamp [ns]."""
        stamp = time.time_ns() if stamp_ns is None else int(stamp_ns)
        msg = Target(stamp, fields)  # each value becomes a 1-D float array (Target's schema)
        self._publisher(self.keys.target(task)).put(msg.encode(self.wire))
        return stamp

    def send_raw(self, key: str, payload: bytes) -> None:
        """Publish raw bytes on ``key`` (a full key expression)."""
        self._publisher(key).put(payload)

    def query_config(self, *, timeout: float = 2.0) -> dict[str, Any] | None:
        """The node's ``<ns>/config`` document, or None when no node answered in time.

        A query that reaches no queryable ends at once with no reply (e.g. right after the
        sessions connected, before the node's queryable is known here): it is asked again
        every 50 ms until ``timeout`` [s].
        """
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            for reply in self.session.get(self.keys.config, timeout=max(left, 0.05)):
                if reply.ok is not None:
                    return json.loads(reply.ok.payload.to_bytes())
            if time.monotonic() + 0.05 >= deadline:
                return None
            time.sleep(0.05)

    def node_alive(self, *, timeout: float = 1.0) -> bool:
        """True when the node's liveliness token ``<ns>/alive`` is present."""
        replies = self.session.liveliness().get(self.keys.alive, timeout=timeout)
        return any(r.ok is not None for r in replies)

    def close(self) -> None:
        """Undeclare the client's publishers and subscribers."""
        for entity in (*self._subs, *self._pubs.values()):
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass  # session already closed
        self._subs, self._pubs = [], {}

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Background:
    """Runs ``loop.run(stop=...)`` (a ControlNode or a Simulator) in a daemon thread.

    Args:
        loop: the object to run: it has ``run(stop=event, **run_kwargs)``.
        **run_kwargs: further keyword arguments of ``loop.run``.
    """

    def __init__(self, loop: Any, **run_kwargs: Any) -> None:
        self.loop = loop
        self.stop_event = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._main, kwargs=run_kwargs, daemon=True,
                                        name=f"redctl-{type(loop).__name__}")

    def _main(self, **kwargs: Any) -> None:
        try:
            self.loop.run(stop=self.stop_event, **kwargs)
        except BaseException as exc:  # handed to the caller of stop() / join()
            self.error = exc
            raise

    def start(self) -> Background:
        """Start the thread; returns ``self``."""
        self._thread.start()
        return self

    @property
    def running(self) -> bool:
        """Whether the thread is still alive."""
        return self._thread.is_alive()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the loop and wait for the thread; re-raises an error the loop died of."""
        self.stop_event.set()
        self._thread.join(timeout)
        if self.error is not None:
            raise self.error

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
