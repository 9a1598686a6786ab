"""``redctl serve CONFIG``: run the streaming controller node over zenoh until stopped."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from controller.node import TRIGGERS, cli_common
from controller.ros2.options import ros2_line, ros2_options

HELP = "Run the streaming controller node over zenoh (joint states in, joint velocities out)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``redctl serve``."""
    cli_common.add_command_arguments(parser,
                                     config_help="YAML configuration (robot, stack, method, node)")
    parser.add_argument("--status-every", type=int, default=None, metavar="N",
                        help="publish the status every N cycles (default 1: every cycle)")
    parser.add_argument("--state-timeout", type=float, default=None, metavar="S",
                        help="joint states older than S seconds are stale (default YAML, 0.1)")
    parser.add_argument("--target-timeout", type=float, default=None, metavar="S",
                        help="streamed targets older than S seconds are reset (default YAML, 0.5)")
    parser.add_argument("--spin", type=float, default=None, metavar="S",
                        help="busy-wait the last S seconds before each deadline instead of "
                        "sleeping (default 0.0002; 0 on a loaded machine)")
    parser.add_argument("--trigger", choices=TRIGGERS, default=None,
                        help="what starts a cycle: 'clock' (every 1/rate) or 'state' (each new "
                        "joint state, at most one command per period) (default YAML, clock)")
    parser.add_argument("--method", default=None, help="override the configured method")
    parser.add_argument("--solver", default=None, help="QP backend, e.g. daqp")
    parser.add_argument("--ros2", action="store_true",
                        help="also speak ROS 2 over rmw_zenoh (YAML node.ros2 or its defaults; "
                        "docs/ros2.md)")


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM or ``--duration``; 0 on a clean stop."""
    cfg = cli_common.command_config(args)
    import zenoh

    from controller.node.node import ControlNode
    from controller.runtime import Controller

    settings = cli_common.session_settings(cfg, args, role="node")  # endpoint conflicts: exit 2
    controller = Controller.from_config(cfg, method=args.method, solver=args.solver)
    options = cli_common.node_options(cfg, args)
    zenoh_cfg = settings.zenoh_config_object()
    with cli_common.stop_on_signals() as stop, zenoh.open(zenoh_cfg) as session:
        node = ControlNode(controller, session, options,
                           description={"file": cfg.file, "config": served_config(cfg)},
                           ros2=ros2_options(cfg.node.ros2, enabled=args.ros2))
        cli_common.run_until_stopped(
            node, args, stop,
            started=f"redctl serve: {options.namespace} at {node.rate_hz:g} Hz, method "
            f"{controller.method} (fallback {', '.join(controller.fallback)}), wire "
            f"{options.wire}{ros2_line(node.ros2)}, trigger {options.trigger}, "
            f"{endpoints_line(zenoh_cfg, settings)}",
            stopped=lambda c: f"redctl serve: stopped after {c['cycles']} cycles, "
            f"{node.clock.deadline_misses} deadline misses, {c['stale_cycles']} stale, "
            f"{c['state_dropped'] + c['target_dropped']} inputs dropped, "
            f"{c['fallbacks']} fallbacks")
    return 0


def endpoints_line(zenoh_cfg: Any, settings: Any) -> str:
    """``listening on [...] (from ...)`` and, if any, ``connecting to [...] (from ...)``.

    The endpoints are read back from the config the session was opened with (zenoh does not
    open a session whose listen endpoints cannot be bound); ``settings.origin`` says where
    they came from.
    """
    from controller.node.session import configured_endpoints

    parts = []
    for kind, verb in (("listen", "listening on"), ("connect", "connecting to")):
        eps = configured_endpoints(zenoh_cfg, kind)
        if kind == "connect" and not eps:
            continue
        where = settings.origin.get(kind)
        parts.append(f"{verb} {eps}" + (f" (from {where})" if where else ""))
    return ", ".join(parts)


if __name__ == "__main__":
    from controller.node.cli_common import run_as_module

    sys.exit(run_as_module("serve"))


def served_config(cfg: Any) -> dict[str, Any]:
    """The YAML as parsed, with ``q0`` as numbers [rad or m].

    The YAML may hold expressions such as ``"-pi/4"``.
    """
    raw = dict(cfg.raw)
    if "q0" in raw:
        raw["q0"] = [float(x) for x in cfg.q0]
    return raw
