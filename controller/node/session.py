"""Zenoh session settings: peer mode on loopback, no multicast scouting, explicit endpoints.

Defaults need no router: the control node *listens* on ``tcp/127.0.0.1:7447`` and every other
participant (simulator, robot driver, target generator) *connects* to it, listening itself on
an ephemeral loopback port. A zenoh JSON5 config file (``--zenoh-config`` or YAML
``node.zenoh_config``, a path or an inline mapping) replaces these defaults as a whole (router
mode, TLS, user/password, access control: see docs/node.md).

Endpoint precedence, for ``listen`` and ``connect`` separately (docs/node.md, "Endpoint
precedence"): an explicit ``--listen`` / ``--connect`` wins; otherwise, when both the zenoh
config and the YAML (``node.listen`` / ``node.connect``) set endpoints and they differ, the
settings are refused (:class:`EndpointConflictError`); otherwise the one that is set is used.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from controller.errors import ConfigError, ConfigProblem, RedctlError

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


class EndpointConflictError(ConfigError):
    """The zenoh config and the YAML set different endpoints, and the CLI chose none.

    A :class:`~controller.errors.ConfigError` (``redctl`` exits with code 2).

    Attributes:
        file: the YAML file (``"<node settings>"`` when not known).
        kind: ``"listen"`` or ``"connect"``.
        sources: ``(where, endpoints)`` of each side, e.g.
            ``("--zenoh-config z.json5 (listen/endpoints)", ("tls/127.0.0.1:7447",))``.
    """

    def __init__(self, kind: str, sources: Sequence[tuple[str, Sequence[str]]], *,
                 file: str = "<node settings>"):
        self.kind = kind
        self.sources = [(where, tuple(eps)) for where, eps in sources]
        self.file = file
        self.problems = [ConfigProblem(where, f"{kind} endpoints", value=list(eps))
                         for where, eps in self.sources]
        sides = "; ".join(f"{where} = {list(eps)}" for where, eps in self.sources)
        RedctlError.__init__(
            self,
            f"conflicting {kind} endpoints: {sides} (expected the same endpoints in both, or "
            f"only one of them set; or choose with --{kind} EP, which overrides both)")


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
        origin: ``"listen"`` / ``"connect"`` -> where those endpoints came from (for the start
            line), e.g. ``"--listen (overrides node.listen = [...])"``; empty when not known.
    """

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    zenoh_config: str | Mapping[str, Any] | None = None
    mode: str = "peer"
    role: str = "node"
    extra: Mapping[str, Any] = field(default_factory=dict)
    origin: Mapping[str, str] = field(default_factory=dict, compare=False)

    @classmethod
    def from_sources(
        cls,
        node_cfg: Mapping[str, Any] | None = None,
        *,
        listen: Sequence[str] | None = None,
        connect: Sequence[str] | None = None,
        zenoh_config: str | None = None,
        role: str = "node",
        yaml_file: str | None = None,
    ) -> SessionSettings:
        """Merge a YAML ``node:`` block (``RedctlConfig.node``), a zenoh config and CLI values.

        A node listens on ``node.listen`` and connects to ``node.connect``. A client (simulator,
        demo) reading the same YAML connects to the node's ``node.listen`` endpoints and to
        ``node.connect`` (a shared router, say), and listens on an ephemeral loopback port.

        Endpoints, for ``listen`` and ``connect`` separately: the CLI's when given; else those
        of the zenoh config (``zenoh_config``, else ``node.zenoh_config``: a file's
        ``listen/endpoints`` / ``connect/endpoints``, or the mapping's) and of the YAML, which
        must agree (the same endpoints, in any order) when both set some; else the one set.
        ``yaml_file`` only names the YAML in messages.

        Raises:
            EndpointConflictError: the zenoh config and the YAML set different endpoints and
                the CLI gave none of that kind.
            ConfigError: a malformed endpoint, an unknown mode or role, a missing or invalid
                config file.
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
        of_yaml = f" of {yaml_file}" if yaml_file else ""
        if role == "client":
            mode = "peer" if mode == "router" else mode
            yaml_eps = {"listen": ((), ""),
                        "connect": (yaml_listen + yaml_connect, f"node.listen + node.connect{of_yaml}")}
        else:
            yaml_eps = {"listen": (yaml_listen, f"node.listen{of_yaml}"),
                        "connect": (yaml_connect, f"node.connect{of_yaml}")}
        base = zenoh_config if zenoh_config is not None else node_cfg.get("zenoh_config")
        base_name = "--zenoh-config" if zenoh_config is not None else "node.zenoh_config"
        file_eps: dict[str, tuple[str, ...] | None] = {"listen": None, "connect": None}
        base_where = ""  # "KIND/endpoints of <the zenoh config>", KIND: listen or connect
        if isinstance(base, (str, Path)):
            base = str(base)
            if not Path(base).is_file():
                problems.append(ConfigProblem(base_name, "file not found", value=base))
            else:
                try:
                    parsed = zenoh.Config.from_file(base)
                except zenoh.ZError as exc:
                    problems.append(ConfigProblem(
                        base_name, f"not a valid zenoh config file: {exc}", value=base,
                        expected="a zenoh JSON5 configuration"))
                else:
                    file_eps = {kind: _explicit_endpoints(parsed, kind) for kind in file_eps}
            base_where = f"KIND/endpoints of {base_name} {base}"
        elif isinstance(base, Mapping):
            leaves = _leaves(base)
            for kind in file_eps:
                value = leaves.get(f"{kind}/endpoints")
                file_eps[kind] = _check_endpoints(value, f"node.zenoh_config {kind}/endpoints",
                                                  problems) if value is not None else None
            base_where = f"node.zenoh_config KIND/endpoints{of_yaml}"
        elif base is not None:
            problems.append(ConfigProblem("node.zenoh_config", "wrong type", value=base,
                                          expected="a file path or a mapping"))
        if problems:
            raise ConfigError("<node settings>", problems)
        chosen: dict[str, tuple[str, ...]] = {}
        origin: dict[str, str] = {}
        for kind, cli in (("listen", cli_listen), ("connect", cli_connect)):
            from_yaml, yaml_where = yaml_eps[kind]
            from_file = file_eps[kind]
            file_where = base_where.replace("KIND", kind, 1) if from_file is not None else ""
            others = [(w, e) for w, e in ((file_where, from_file), (yaml_where, from_yaml)) if e]
            if cli:
                chosen[kind] = cli
                origin[kind] = f"--{kind}" + (
                    ", overriding " + " and ".join(f"{w} = {list(e)}" for w, e in others)
                    if others else "")
            elif from_file and from_yaml and set(from_file) != set(from_yaml):
                raise EndpointConflictError(kind, [(file_where, from_file), (yaml_where, from_yaml)],
                                            file=yaml_file or "<node settings>")
            elif from_yaml:
                chosen[kind] = from_yaml
                origin[kind] = yaml_where + (f" (the same as {file_where})" if from_file else "")
            else:
                # the zenoh config's own endpoints (left in place), or the role's default
                chosen[kind] = ()
                origin[kind] = file_where if from_file else (
                    f"zenoh's default ({base_name} {base} sets no {kind}/endpoints)"
                    if isinstance(base, str) else "default")
        return cls(listen=chosen["listen"], connect=chosen["connect"], zenoh_config=base,
                   mode=mode, role=role, origin=origin)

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


def configured_endpoints(cfg: zenoh.Config, kind: str) -> list[str]:
    """The ``listen`` or ``connect`` endpoints a :class:`zenoh.Config` holds, for its mode.

    Read back from the config a session was opened with, this is where it listens: zenoh 1.10
    refuses to open a session when one of its listen endpoints cannot be bound. (Its Python API
    reports the bound locators only through the admin space, which the node does not enable.)
    """
    value = json.loads(cfg.get_json(f"{kind}/endpoints"))
    if isinstance(value, Mapping):  # mode-dependent: {"router": [...], "peer": [...], ...}
        value = value.get(json.loads(cfg.get_json("mode")) or "peer") or []
    return [str(ep) for ep in value]


def _explicit_endpoints(cfg: zenoh.Config, kind: str) -> tuple[str, ...] | None:
    """The endpoints a config file sets for ``kind``, None when it leaves zenoh's default."""
    if cfg.get_json(f"{kind}/endpoints") == zenoh.Config().get_json(f"{kind}/endpoints"):
        return None
    return tuple(configured_endpoints(cfg, kind)) or None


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
