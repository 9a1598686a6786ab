"""``redctl serve CONFIG``: run the streaming controller node over zenoh until stopped."""

from __future__ import annotations

import argparse
import sys

from controller.blas import limit_blas_threads
from controller.node.cli_common import (
    add_session_arguments,
    load_node_config,
    node_options,
    session_settings,
    stop_on_signals,
)

HELP = "Run the streaming controller node over zenoh (joint states in, joint velocities out)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``redctl serve``."""
    parser.add_argument("config", help="YAML configuration (robot, stack, method, node)")
    add_session_arguments(parser)
    parser.add_argument("--status-every", type=int, default=None, metavar="N",
                        help="publish the status every N cycles (default 1: every cycle)")
    parser.add_argument("--state-timeout", type=float, default=None, metavar="S",
                        help="joint states older than S seconds are stale (default YAML, 0.1)")
    parser.add_argument("--target-timeout", type=float, default=None, metavar="S",
                        help="streamed targets older than S seconds are reset (default YAML, 0.5)")
    parser.add_argument("--spin", type=float, default=None, metavar="S",
                        help="busy-wait the last S seconds before each deadline instead of "
                        "sleeping (default 0.0002; 0 on a loaded machine)")
    parser.add_argument("--method", default=None, help="override the configured method")
    parser.add_argument("--solver", default=None, help="QP backend, e.g. daqp")
    parser.add_argument("--quiet", action="store_true", help="no start/stop lines on stderr")


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM or ``--duration``; 0 on a clean stop."""
    limit_blas_threads(1)  # small matrices: BLAS threads cost more than they save
    from controller.node.node import ControlNode
    from controller.runtime import Controller

    cfg = load_node_config(args.config, rate_hz=args.rate)
    controller = Controller.from_config(cfg, method=args.method, solver=args.solver)
    options = node_options(cfg, args)
    settings = session_settings(cfg, args, role="node")
    with stop_on_signals() as stop, settings.open() as session:
        node = ControlNode(controller, session, options,
                           description={"file": cfg.file, "config": cfg.raw})
        if not args.quiet:
            print(f"redctl serve: {options.namespace} at {node.rate_hz:g} Hz, method "
                  f"{controller.method} (fallback {', '.join(controller.fallback)}), wire "
                  f"{options.wire}, listen {list(settings.listen) or 'default'}", file=sys.stderr)
        try:
            node.run(duration=args.duration, stop=stop)
        finally:
            node.close()
    if not args.quiet:
        c = node.counters.snapshot()
        print(f"redctl serve: stopped after {c['cycles']} cycles, "
              f"{node.clock.deadline_misses} deadline misses, {c['stale_cycles']} stale, "
              f"{c['state_dropped'] + c['target_dropped']} inputs dropped, "
              f"{c['fallbacks']} fallbacks", file=sys.stderr)
    return 0



if __name__ == "__main__":
    from controller.node.cli_common import run_as_module

    sys.exit(run_as_module("serve"))
