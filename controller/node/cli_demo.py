"""``redctl demo [CONFIG]``: node + simulator + circle targets, live status, summary and plot."""

from __future__ import annotations

import argparse
import sys

from controller.blas import limit_blas_threads

HELP = "Demo: the node, a simulator and a circle target, with a live status, a summary and a plot."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``redctl demo``."""
    parser.add_argument("config", nargs="?", default=None,
                        help="YAML configuration (default: config/demo_panda_circle.yaml)")
    parser.add_argument("--duration", type=float, default=10.0, metavar="S", help="seconds (10)")
    parser.add_argument("--out", default="out/demo", metavar="DIR",
                        help="where summary.json and demo.png go (out/demo)")
    parser.add_argument("--rate", type=float, default=None, metavar="HZ",
                        help="loop rate [Hz] (default: the YAML's)")
    parser.add_argument("--task", default=None, help="task to drive (default: the first with a "
                        "3-float position target)")
    parser.add_argument("--center", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                        help="circle center [m, world]")
    parser.add_argument("--radius", type=float, default=None, metavar="M", help="circle radius [m]")
    parser.add_argument("--period", type=float, default=None, metavar="S", help="one lap [s]")
    parser.add_argument("--quiet", action="store_true", help="no live status line")
    parser.add_argument("--ros2", action="store_true",
                        help="the loop on the ROS 2 wire: /joint_states, the Float64MultiArray "
                        "command and the targets over rmw_zenoh (docs/ros2.md)")


def run(args: argparse.Namespace) -> int:
    """Run the demo; 0 when it completed and the node stopped cleanly."""
    limit_blas_threads(1)  # small matrices: BLAS threads cost more than they save
    from dataclasses import replace

    from controller.node.demo import (
        DEFAULT_CONFIG,
        default_circle,
        format_summary,
        run_demo,
        tracking_task,
    )

    circle = None
    if args.center is not None or args.radius is not None or args.period is not None:
        from controller.node.cli_common import load_node_config
        from controller.node.sim import initial_configuration

        cfg = load_node_config(args.config or str(DEFAULT_CONFIG), rate_hz=args.rate)
        task = tracking_task(cfg.stack, args.task)
        cfg.robot.update(initial_configuration(cfg))
        start = cfg.robot.point_position(task.frame)
        circle = default_circle(cfg, start, default_config=args.config is None)
        changes = {k: v for k, v in (("center", tuple(args.center) if args.center else None),
                                     ("radius", args.radius), ("period", args.period))
                   if v is not None}
        circle = replace(circle, **changes)
    summary = run_demo(args.config, duration=args.duration, out_dir=args.out, rate=args.rate,
                       circle=circle, task=args.task, live=not args.quiet, ros2=args.ros2)
    print(format_summary(summary))
    return 0 if summary["node_rc"] == 0 else 1



if __name__ == "__main__":
    from controller.node.cli_common import run_as_module

    sys.exit(run_as_module("demo"))
