"""Plumbing shared by ``redctl serve``, ``redctl sim``, ``redctl view`` and ``redctl demo``.

Configuration loading with a rate override, the node's namespace and options from the YAML
``node:`` block and the command line, the common arguments (configuration, zenoh session,
``--quiet``), a client's namespace, wire format and session, SIGINT/SIGTERM handling and the
run of a node or simulator loop with its start and stop lines.
"""

from __future__ import annotations

import argparse
import copy
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from controller.blas import limit_blas_threads
from controller.node import WIRE_FORMATS

if TYPE_CHECKING:
    from controller.config import RedctlConfig


def add_session_arguments(parser: argparse.ArgumentParser) -> None:
    """``--namespace --wire --listen --connect --zenoh-config --rate --duration``."""
    parser.add_argument("--rate", type=float, default=None, metavar="HZ",
                        help="loop rate [Hz] (default: the YAML's control.rate_hz, else 500)")
    parser.add_argument("--namespace", default=None, metavar="NS",
                        help="key prefix (default: YAML node.namespace, else redctl/<robot name>)")
    parser.add_argument("--wire", choices=WIRE_FORMATS, default=None,
                        help="payload format (default: YAML node.wire, else zenoh-ext)")
    parser.add_argument("--listen", action="append", default=None, metavar="EP",
                        help="zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)")
    parser.add_argument("--connect", action="append", default=None, metavar="EP",
                        help="zenoh endpoint to connect to (repeatable)")
    parser.add_argument("--zenoh-config", default=None, metavar="FILE",
                        help="zenoh JSON5 config file (router mode, TLS, user/password, ...)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="stop after S seconds (default: run until SIGINT/SIGTERM)")


def add_command_arguments(parser: argparse.ArgumentParser, *, config_help: str) -> None:
    """The arguments of every node command: the YAML, the session's and ``--quiet``.

    ``config`` (positional, its help ``config_help``), then :func:`add_session_arguments`.
    """
    parser.add_argument("config", help=config_help)
    add_session_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no start/stop lines on stderr")


def command_config(args: argparse.Namespace) -> RedctlConfig:
    """The configuration a node command runs: ``args.config`` at ``--rate``.

    BLAS is set to one thread first: the cycle's matrices are small, threads cost more than
    they save (:mod:`controller.blas`).
    """
    limit_blas_threads(1)
    return load_node_config(args.config, rate_hz=args.rate)


def load_node_config(path: str, *, rate_hz: float | None = None) -> RedctlConfig:
    """Load a YAML configuration for the node, at the rate the node is to run at.

    The rate is ``rate_hz``, else the YAML's rate, else
    :data:`controller.config.node.NODE_DEFAULT_RATE_HZ`. The
    controller's per-cycle bounds (position and acceleration limits over one period)
    depend on the rate, so a new rate means a new stack, not just a faster loop.
    """
    # not at the top: the subcommands' parsers (redctl --help) import this module
    from controller.config import NODE_DEFAULT_RATE_HZ, load_config

    cfg = load_config(path)
    control = cfg.raw.get("control") or {}
    if rate_hz is None and "rate_hz" not in control and "dt" not in control:
        rate_hz = NODE_DEFAULT_RATE_HZ
    if rate_hz is None or abs(rate_hz * cfg.dt - 1.0) < 1e-9:
        return cfg
    raw = copy.deepcopy(cfg.raw)
    control = dict(raw.get("control") or {})
    control.pop("dt", None)
    control["rate_hz"] = float(rate_hz)
    raw["control"] = control
    rebuilt = load_config(raw, base_dir=Path(path).resolve().parent)
    rebuilt.file = cfg.file  # same file, another rate
    return rebuilt


def namespace_of(cfg: RedctlConfig, override: str | None = None) -> str:
    """``override``, else the YAML's ``node.namespace``, else ``redctl/<robot name>``.

    The configuration's namespace is the checked one, its default filled in at load time
    (:func:`controller.config.node.build_node`).
    """
    return override or cfg.node.namespace


def client_session(cfg: RedctlConfig, args: argparse.Namespace) -> tuple[str, str, Any]:
    """``(namespace, wire, settings)`` of a client command (``redctl sim``, ``redctl view``).

    The namespace and the wire format are the command line's, else the YAML ``node:``
    block's, else the defaults (``redctl/<robot name>``, ``zenoh-ext``); ``settings`` the
    client's zenoh :class:`~controller.node.session.SessionSettings`
    (:func:`session_settings`).
    """
    namespace = namespace_of(cfg, args.namespace)
    wire = args.wire or cfg.node.get("wire") or "zenoh-ext"
    return namespace, wire, session_settings(cfg, args, role="client")


def node_options(cfg: RedctlConfig, args: argparse.Namespace) -> Any:
    """:class:`~controller.node.node.NodeOptions` from the YAML ``node:`` block and ``args``.

    A value the command line does not give is the configuration's (its defaults are
    :class:`~controller.config.node.NodeSettings`', the one table of the node's defaults).
    """
    from controller.node.node import NodeOptions  # imports zenoh

    node = cfg.node
    return NodeOptions(
        ranges=node.ranges,
        namespace=namespace_of(cfg, getattr(args, "namespace", None)),
        wire=_first(getattr(args, "wire", None), node.wire),
        state_timeout=_first(getattr(args, "state_timeout", None), node.state_timeout),
        target_timeout=_first(getattr(args, "target_timeout", None), node.target_timeout),
        status_every=_first(getattr(args, "status_every", None), 1),
        spin_s=_first(getattr(args, "spin", None), 2e-4),
        trigger=_first(getattr(args, "trigger", None), node.trigger),
    )


def _first(*values: Any) -> Any:
    """The first value that is not None."""
    return next(v for v in values if v is not None)


def session_settings(cfg: Any, args: argparse.Namespace, *, role: str) -> Any:
    """Zenoh settings from the YAML ``node:`` block and the CLI endpoints / config file.

    Raises:
        EndpointConflictError: the zenoh config and the YAML set different endpoints (docs/node.md,
            "Endpoint precedence"); ``redctl`` exits with code 2.
    """
    from controller.node.session import SessionSettings

    return SessionSettings.from_sources(cfg.node, listen=args.listen, connect=args.connect,
                                        zenoh_config=args.zenoh_config, role=role,
                                        yaml_file=getattr(cfg, "file", None))


@contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while the block runs (main thread only)."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def handler(signum: int, frame: Any) -> None:
        stop.set()

    for sig in previous:
        signal.signal(sig, handler)
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def run_until_stopped(loop: Any, args: argparse.Namespace, stop: threading.Event, *,
                      started: str, stopped: Callable[[dict[str, int]], str]) -> None:
    """Run a node or a simulator ``loop`` until ``stop`` is set or ``--duration``, then close it.

    Unless ``--quiet``: the line ``started`` goes to stderr first and, once the loop ended and
    is closed, ``stopped(counters)`` with a snapshot of the loop's counters.
    """
    if not args.quiet:
        print(started, file=sys.stderr)
    try:
        loop.run(duration=args.duration, stop=stop)
    finally:
        loop.close()
    if not args.quiet:
        print(stopped(loop.counters.snapshot()), file=sys.stderr)


def run_as_module(command: str, argv: list[str] | None = None) -> int:
    """``python -m controller.node.cli_<command> ARGS`` = ``redctl <command> ARGS``."""
    from controller.cli import main as redctl_main

    return redctl_main([command, *(sys.argv[1:] if argv is None else argv)])
