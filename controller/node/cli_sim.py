"""``redctl sim CONFIG``: a kinematic simulator node for the robot of a configuration."""

from __future__ import annotations

import argparse
import sys

from controller.node import cli_common

HELP = "Kinematic simulator: integrates joint velocity commands, publishes joint states."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``redctl sim``."""
    cli_common.add_command_arguments(
        parser, config_help="YAML configuration (its robot, limits, q0 and node keys)")
    parser.add_argument("--latency", type=float, default=0.0, metavar="S",
                        help="delay before each joint state is published [s]")
    parser.add_argument("--noise", type=float, default=0.0, metavar="STD",
                        help="std of Gaussian noise on the published positions [rad or m]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise")
    parser.add_argument("--ros2", action="store_true",
                        help="publish /joint_states and take the Float64MultiArray command over "
                        "rmw_zenoh (YAML node.ros2 or its defaults; docs/ros2.md)")


def run(args: argparse.Namespace) -> int:
    """Simulate until SIGINT/SIGTERM or ``--duration``; 0 on a clean stop."""
    cfg = cli_common.command_config(args)
    from controller.node.sim import simulator_for
    from controller.ros2.options import ros2_options

    namespace, wire, settings = cli_common.client_session(cfg, args)
    with cli_common.stop_on_signals() as stop, settings.open() as session:
        sim = simulator_for(cfg, session, namespace=namespace, wire=wire, latency=args.latency,
                            noise=args.noise, seed=args.seed,
                            ros2=ros2_options(cfg.node.ros2, enabled=args.ros2))
        cli_common.run_until_stopped(
            sim, args, stop,
            started=f"redctl sim: {namespace if sim.ros2 is None else 'ROS 2'} at "
            f"{1.0 / sim.dt:g} Hz, {sim.n} joints, connect "
            f"{list(settings.connect) or 'default'}",
            stopped=lambda c: f"redctl sim: stopped after {c['states']} states, "
            f"{c['cmd_received']} commands ({c['cmd_dropped']} dropped, {c['cmd_clipped']} "
            "clipped)")
    return 0


if __name__ == "__main__":
    from controller.node.cli_common import run_as_module

    sys.exit(run_as_module("sim"))
