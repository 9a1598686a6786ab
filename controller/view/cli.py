"""``redctl view CONFIG``: a live browser view of a running node (read-only zenoh client)."""

from __future__ import annotations

import argparse
import sys

from controller.errors import InputError

HELP = "Live browser view of a running node: robot, targets, velocity bars, status (read-only)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``redctl view``."""
    from controller.node.cli_common import add_command_arguments

    add_command_arguments(parser,
                          config_help="the node's YAML configuration (robot, tasks, limits)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address the web page is served on (127.0.0.1; 0.0.0.0: every "
                        "interface)")
    parser.add_argument("--port", type=int, default=8080, help="web page port (8080)")
    parser.add_argument("--update-hz", type=float, default=30.0, metavar="HZ",
                        help="page updates per second (30)")
    parser.add_argument("--state-timeout", type=float, default=None, metavar="S",
                        help="FROZEN after S seconds without a joint state (default: the node's)")


def run(args: argparse.Namespace) -> int:
    """Serve the page until SIGINT/SIGTERM or ``--duration``; 0 on a clean stop."""
    from controller.node.cli_common import client_session, command_config, stop_on_signals

    if not 0 < args.port < 65536:
        raise InputError("--port", "1..65535", args.port)
    if not args.update_hz > 0:
        raise InputError("--update-hz", "> 0", args.update_hz)
    try:
        from controller.view.app import Viewer
    except ImportError as exc:
        raise InputError("redctl view", "viser installed (pip install 'redctl[view]')",
                         str(exc)) from None
    cfg = command_config(args)
    namespace, wire, settings = client_session(cfg, args)
    with stop_on_signals() as stop, settings.open() as session:
        viewer = Viewer(cfg, session, namespace=namespace, wire=wire, host=args.host,
                        port=args.port, update_hz=args.update_hz,
                        state_timeout=args.state_timeout)
        if not args.quiet:
            print(f"redctl view: {namespace} on {viewer.url} (connect "
                  f"{list(settings.connect) or 'default'})", file=sys.stderr, flush=True)
        try:
            viewer.run(stop=stop, duration=args.duration)
        finally:
            viewer.close()
        if not args.quiet:
            print(f"redctl view: stopped after {viewer.steps} page updates", file=sys.stderr)
    return 0


if __name__ == "__main__":
    from controller.node.cli_common import run_as_module

    sys.exit(run_as_module("view"))
