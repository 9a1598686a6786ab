"""Zenoh session settings: peer mode on loopback, no multicast scouting, explicit endpoints.

Defaults need no router: the control node *listens* on ``tcp/127.0.0.1:7447`` and every other
participant (simulator, robot driver, target generator) *connects* to it, listening itself on
an ephemeral loopback port. A zenoh JSON5 config file (``--zenoh-config`` or YAML
``node.zenoh_config``, a path or an inline mapping) replaces these defaults as a whole (router
mode, TLS, user/password, access control: see docs/node.md); endpoints given explicitly still
override the file's.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from controller.errors import ConfigError, ConfigProblem

#: default port of the control node (zenoh's usual port)
DEFAULT_PORT = 7447
#: default endpoint the control node listens on and the others connect to
DEFAULT_NODE_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_PORT}"
#: listen endpoint of participants that only connect: loopback, port chosen by the OS
EPHEMERAL_LOOPBACK = "tcp/127.0.0.1:0"

_SCHEMES = ("tcp", "udp", "tls", "quic", "unixsock-stream", "ws", "unixpipe", "serial", "vsock")


def loopback_endpoint(port: int) -> str:
    """``tcp/127.0.0.1:<port>``."""
    return f"tcp/127.0.0.1:{int(port)}"


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _check_endpoints(value: Any, path: str, problems: list[ConfigProblem]) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, (list, tuple)):
        problems.append(ConfigProblem(path, "not a list of endpoints", value=value,
                                      expected="a list like ['tcp/127.0.0.1:7447']"))
        return ()
    out = []
    for i, ep in enumerate(value):
        scheme = ep.split("/", 1)[0] if isinstance(ep, str) and "/" in ep else None
        if scheme not in _SCHEMES:
            problems.append(ConfigProblem(f"{path}[{i}]", "not a zenoh endpoint", value=ep,
                                          expected=f"<{'|'.join(_SCHEMES[:4])}|...>/<address>"))
            continue
        out.append(ep)
    return tuple(out)


@dataclass(frozen=True)
class SessionSettings:
    """Where a participant listens and connects, its zenoh mode, and an optional base config.

    Attributes:
        listen: endpoints to listen on (``()``: the role's loopback default).
        connect: endpoints to connect to.
        zenoh_config: a zenoh JSON5 file path (the whole configuration, replacing the built-in
            defaults), or a mapping of zenoh settings applied leaf by leaf *over* the defaults
            (nested ``{"transport": {"auth": ...}}`` or ``{"transport/auth/usrpwd/user": ...}``).
        mode: ``"peer"`` (default), ``"client"`` (needs a router in ``connect``) or
            ``"router"``; ignored with a config file (the file sets the mode).
        role: ``"node"`` (listens on :data:`DEFAULT_NODE_ENDPOINT` by default) or ``"client"``
            (connects to it by default and listens on an ephemeral loopback port).
        extra: zenoh config key -> JSON-encodable value, inserted last (e.g. auth settings).
    """

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    zenoh_config: str | Mapping[str, Any] | None = None
    mode: str = "peer"
    role: str = "node"
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_sources(
        cls,
        node_cfg: Mapping[str, Any] | None = None,
        *,
        listen: Sequence[str] | None = None,
        connect: Sequence[str] | None = None,
        zenoh_config: str | None = None,
        role: str = "node",
    ) -> SessionSettings:
        """Merge a YAML ``node:`` block (``RedctlConfig.node``) with CLI values (CLI wins).

        A node listens on ``node.listen`` and connects to ``node.connect``. A client (simulator,
        demo) reading the same YAML connects to the node's ``node.listen`` endpoints and to
        ``node.connect`` (a shared router, say), and listens on an ephemeral loopback port.

        Raises:
            ConfigError: a malformed endpoint, an unknown mode or role, a missing config file.
        """
        node_cfg = dict(node_cfg or {})
        problems: list[ConfigProblem] = []
        if role not in ("node", "client"):
            problems.append(ConfigProblem("role", "unknown role", value=role, expected="node or client"))
        mode = node_cfg.get("mode") or "peer"
        if mode not in ("peer", "client", "router"):
            problems.append(ConfigProblem("node.mode", "unknown zenoh mode", value=mode,
                                          expected="peer, client or router"))
        yaml_listen = _check_endpoints(node_cfg.get("listen"), "node.listen", problems)
        yaml_connect = _check_endpoints(node_cfg.get("connect"), "node.connect", problems)
        cli_listen = _check_endpoints(listen, "--listen", problems)
        cli_connect = _check_endpoints(connect, "--connect", problems)
        if role == "client":
            lis = cli_listen
            con = cli_connect or yaml_listen + yaml_connect
            mode = "peer" if mode == "router" else mode
        else:
            lis = cli_listen or yaml_listen
            con = cli_connect or yaml_connect
        base = zenoh_config if zenoh_config is not None else node_cfg.get("zenoh_config")
        if isinstance(base, (str, Path)):
            if not Path(base).is_file():
                problems.append(ConfigProblem("--zenoh-config" if zenoh_config else "node.zenoh_config",
                                              "file not found", value=str(base)))
            base = str(base)
        elif base is not None and not isinstance(base, Mapping):
            problems.append(ConfigProblem("node.zenoh_config", "wrong type", value=base,
                                          expected="a file path or a mapping"))
        if problems:
            raise ConfigError("<node settings>", problems)
        return cls(listen=lis, connect=con, zenoh_config=base, mode=mode, role=role)

    def zenoh_config_object(self) -> zenoh.Config:
        """The :class:`zenoh.Config` these settings describe.

        Precedence, lowest first: the config file (or the built-in loopback defaults, then a
        ``zenoh_config`` mapping), then the explicit ``listen`` / ``connect`` endpoints, then
        ``extra``.
        """
        if isinstance(self.zenoh_config, str):
            cfg = zenoh.Config.from_file(self.zenoh_config)
        else:
            cfg = zenoh.Config()
            cfg.insert_json5("mode", json.dumps(self.mode))
            cfg.insert_json5("scouting/multicast/enabled", "false")
            listen: tuple[str, ...] = ()
            if self.mode != "client":
                listen = (DEFAULT_NODE_ENDPOINT,) if self.role == "node" else (EPHEMERAL_LOOPBACK,)
            connect = (DEFAULT_NODE_ENDPOINT,) if self.role == "client" else ()
            cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
            cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
            for key, value in _leaves(self.zenoh_config or {}).items():
                cfg.insert_json5(key, json.dumps(value))
        if self.listen:
            cfg.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        if self.connect:
            cfg.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        for key, value in self.extra.items():
            cfg.insert_json5(key, json.dumps(value))
        return cfg

    def open(self) -> zenoh.Session:
        """Open a zenoh session with these settings (close it, or use it in a ``with``)."""
        return zenoh.open(self.zenoh_config_object())


def _leaves(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a/b": 1}`` (lists are values).

    Inserting a whole subtree with ``Config.insert_json5`` resets its other keys to zenoh's
    defaults (e.g. ``scouting`` would turn multicast back on), so a mapping is applied leaf by
    leaf over the loopback defaults.
    """
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            out.update(_leaves(value, path + "/"))
        else:
            out[path] = value
    return out


def node_settings(port: int, *, extra: Mapping[str, Any] | None = None) -> SessionSettings:
    """Settings of a node listening on ``tcp/127.0.0.1:<port>`` (tests, demo).

    ``extra``: zenoh config key -> value (JSON-encodable), e.g. ``{"transport/auth/usrpwd/user": "u"}``.
    """
    return SessionSettings(listen=(loopback_endpoint(port),), role="node", extra=dict(extra or {}))


def client_settings(port: int, *, extra: Mapping[str, Any] | None = None) -> SessionSettings:
    """Settings of a participant connecting to a node on ``tcp/127.0.0.1:<port>``."""
    return SessionSettings(connect=(loopback_endpoint(port),), role="client", extra=dict(extra or {}))
