"""DeclaredEntities: close() undeclares a node's / simulator's zenoh entities once (real zenoh
sessions on loopback)."""

import threading
import time

import pytest
import zenoh

from controller.node.entities import DeclaredEntities
from controller.node.session import client_settings, free_tcp_port, node_settings


class Bridge:
    """A ROS 2 bridge's closing side: counts its close() calls."""

    def __init__(self) -> None:
        self.closed = 0

    def close(self) -> None:
        self.closed += 1


class Owner(DeclaredEntities):
    """A publisher, a subscriber and a liveliness token on ``session``, under ``ns``."""

    def __init__(self, session: zenoh.Session, ns: str, *, ros2: Bridge | None = None) -> None:
        self._pub_lock = threading.Lock()
        self._closed = False
        self.ros2 = ros2
        self.received: list[bytes] = []
        self.pub = session.declare_publisher(f"{ns}/out")
        self.sub = session.declare_subscriber(
            f"{ns}/in", lambda s: self.received.append(s.payload.to_bytes()))
        self.token = session.liveliness().declare_token(f"{ns}/alive")

    def _zenoh_entities(self):
        return (self.token, self.sub, self.pub)


def _alive(session: zenoh.Session, key: str) -> bool:
    replies = list(session.liveliness().get(key, timeout=2.0))
    return any(r.ok is not None for r in replies)


def _wait(condition, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


def test_close_undeclares_every_entity_once_and_closes_the_bridge():
    port = free_tcp_port()
    ns = "redctl_test_entities/close"
    with node_settings(port).open() as s_owner, client_settings(port).open() as s_peer:
        bridge = Bridge()
        owner = Owner(s_owner, ns, ros2=bridge)
        sender = s_peer.declare_publisher(f"{ns}/in")
        assert _wait(lambda: _alive(s_peer, f"{ns}/alive"))
        assert _wait(lambda: (sender.put(b"x"), bool(owner.received))[1])
        owner.close()
        owner.close()  # idempotent: nothing undeclared twice, the bridge closed once
        assert owner._closed and bridge.closed == 1
        with pytest.raises(zenoh.ZError):
            owner.pub.put(b"late")  # the publisher is undeclared
        assert _wait(lambda: not _alive(s_peer, f"{ns}/alive"))  # the token is gone
        count = len(owner.received)
        for _ in range(5):
            sender.put(b"y")
        time.sleep(0.2)
        assert len(owner.received) == count  # the subscriber is undeclared


def test_close_after_the_session_closed_and_as_a_context_manager():
    port = free_tcp_port()
    session = node_settings(port).open()
    owner = Owner(session, "redctl_test_entities/after")
    session.close()
    owner.close()  # the session took the entities with it: no error
    assert owner._closed
    with node_settings(free_tcp_port()).open() as s2, Owner(s2, "redctl_test_entities/cm") as o:
        assert not o._closed
    assert o._closed
    with pytest.raises(zenoh.ZError):
        o.pub.put(b"late")
