"""``redctl demo``: the control node, the simulator and a target generator, with one command.

The node runs as its own process (``python -m controller.node.cli_serve``, so its loop has a
core and an interpreter to itself); the simulator, the circle target generator and the
recorder run in this process. A live status line is printed twice a second; at the end the
summary is printed and written (``summary.json``) with a plot (``demo.png``) in ``out_dir``
(see :mod:`controller.node.demo_report`).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controller.errors import InputError, RedctlError
from controller.node.cli_common import load_node_config, namespace_of
from controller.node.client import Background, NodeClient
from controller.node.demo_report import Recorder, live_line, summarize, write_outputs
from controller.node.session import client_settings, free_tcp_port, loopback_endpoint
from controller.node.sim import initial_configuration, simulator_for
from controller.ros2.bridge import root_frame
from controller.ros2.options import ros2_options
from controller.ros2.targets import TargetSender

#: the default configuration: Panda hand on a circle near its joint limits
DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "config" / "demo_panda_circle.yaml"
_AXES = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}


@dataclass(frozen=True)
class Circle:
    """A horizontal circle reached from a start point by a smoothstep approach.

    Attributes:
        center: (3,) [m, world]. radius: [m]. period: one lap [s].
        start: (3,) end-effector position at t = 0 [m]. approach: duration of the approach [s].
    """

    center: tuple[float, float, float]
    radius: float
    period: float
    start: tuple[float, float, float]
    approach: float = 1.5

    def __post_init__(self) -> None:
        if not (self.radius > 0 and self.period > 0 and self.approach >= 0):
            raise InputError("circle", "radius > 0, period > 0, approach >= 0",
                             (self.radius, self.period, self.approach))

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(position [m], velocity [m/s]) of the reference at time ``t`` [s]."""
        c = np.asarray(self.center, dtype=float)
        first = c + np.array([self.radius, 0.0, 0.0])
        if t < self.approach:
            s = t / self.approach
            blend, rate = 3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / self.approach
            delta = first - np.asarray(self.start, dtype=float)
            return np.asarray(self.start) + blend * delta, rate * delta
        w = 2.0 * math.pi / self.period
        phase = w * (t - self.approach)
        p = c + self.radius * np.array([math.cos(phase), math.sin(phase), 0.0])
        v = self.radius * w * np.array([-math.sin(phase), math.cos(phase), 0.0])
        return p, v


def tracking_task(stack: Any, name: str | None = None) -> Any:
    """The task the circle drives: ``name``, else the first task with a 3-float ``position``."""
    if name is not None:
        return stack.task(name)
    for task in stack.tasks.values():
        if task.target_fields.get("position") == 3 and hasattr(task, "frame"):
            return task
    raise InputError("demo task", "a frame/point task with a 'position' target", list(stack.tasks))


def target_fields(task: Any, p: np.ndarray, v: np.ndarray) -> dict[str, np.ndarray]:
    """``position`` and, when the task has one, its ``twist`` feedforward on its own axes."""
    fields = {"position": p}
    axes = getattr(task, "axes", None)
    if "twist" in task.target_fields and axes is not None:
        six = np.concatenate([v, np.zeros(3)])
        fields["twist"] = six[[_AXES[a] for a in axes]]
    return fields


def default_circle(cfg: Any, start: np.ndarray, *, default_config: bool) -> Circle:
    """The tuned circle for the default config; else a 0.1 m circle through the start point."""
    if default_config:
        return Circle(center=(0.5, 0.1, 0.15), radius=0.25, period=5.0, start=tuple(start))
    return Circle(center=tuple(start - np.array([0.1, 0.0, 0.0])), radius=0.1, period=4.0,
                  start=tuple(start))


def _serve_command(config: str, *, endpoint: str, namespace: str, rate: float | None,
                   ros2: bool = False) -> list[str]:
    cmd = [sys.executable, "-m", "controller.node.cli_serve", config, "--listen", endpoint,
           "--namespace", namespace, "--status-every", "5", "--quiet"]
    return cmd + (["--rate", str(rate)] if rate else []) + (["--ros2"] if ros2 else [])


def run_demo(config: str | os.PathLike | None = None, *, duration: float = 10.0,
             out_dir: str | os.PathLike = "out/demo", rate: float | None = None,
             circle: Circle | None = None, task: str | None = None, live: bool = True,
             stream: Any = None, ros2: bool = False) -> dict[str, Any]:
    """Run node + simulator + circle targets for ``duration`` [s]; returns the summary.

    ``ros2``: joint states, commands and targets go over the ROS 2 wire (rmw_zenoh topics,
    :mod:`controller.ros2`); the report still reads the node's native command and status
    keys, which the node publishes as well.

    Raises:
        RedctlError: the node process failed to start or died.
    """
    stream = stream if stream is not None else sys.stdout
    path = str(config or DEFAULT_CONFIG)
    cfg = load_node_config(path, rate_hz=rate)
    ns = namespace_of(cfg)
    wire = cfg.node.get("wire", "zenoh-ext")
    port = free_tcp_port()
    robot, the_task = cfg.robot, tracking_task(cfg.stack, task)
    robot.update(initial_configuration(cfg))
    start = robot.point_position(the_task.frame)
    circle = circle or default_circle(cfg, start, default_config=config is None
                                      or Path(path).resolve() == DEFAULT_CONFIG)
    node_proc = subprocess.Popen(_serve_command(path, endpoint=loopback_endpoint(port),
                                                namespace=ns, rate=rate, ros2=ros2),
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        with client_settings(port).open() as session:
            client = NodeClient(session, ns, wire=wire)
            ros2_opts, send = _ros2_side(cfg, session, client, enabled=ros2)
            sim = simulator_for(cfg, session, namespace=ns, wire=wire, ros2=ros2_opts)
            sim.clock.spin_s = 0.0  # sleep only: this process also records and publishes targets
            if not client.wait_for(lambda: client.last_command() is not None
                                   or node_proc.poll() is not None, 60.0) or node_proc.poll() is not None:
                raise RedctlError(f"the node did not start: {node_proc.stderr.read().decode()[-2000:]}")
            rec = Recorder(robot, the_task.frame, cfg.stack.velocity_limits)
            sim_loop = Background(sim).start()
            t0 = time.perf_counter()
            next_line = 0.5
            try:
                while (t := time.perf_counter() - t0) < duration:
                    p, v = circle.reference(t)
                    send(the_task, target_fields(the_task, p, v))
                    rec.sample(t, p, sim.q)
                    if live and t >= next_line:
                        print(live_line(t, rec, client), file=stream, flush=True)
                        next_line += 0.5
                    if node_proc.poll() is not None:
                        raise RedctlError("the node process died: "
                                          + node_proc.stderr.read().decode()[-2000:])
                    time.sleep(0.005)  # targets and samples at ~200 Hz
            finally:
                sim_loop.stop()
                sim.close()
            exit_time = _stop(node_proc)
            cmds, statuses = client.snapshot()
            client.close()
    finally:
        if node_proc.poll() is None:
            node_proc.kill()
            node_proc.wait()
    summary = summarize(cfg, rec, cmds, statuses, duration=duration, circle=circle,
                        task=the_task.name, namespace=ns, node_exit=exit_time, node_rc=node_proc.returncode,
                        sim_counters=sim.counters.snapshot())
    summary["files"] = write_outputs(summary, rec, cmds, statuses, cfg, Path(out_dir))
    return summary


def _ros2_side(cfg: Any, session: Any, client: Any, *, enabled: bool) -> tuple[Any, Any]:
    """(ROS 2 options or None, ``send(task, fields)``: the targets on the chosen wire)."""
    if not enabled:
        return None, lambda task, fields: client.send_target(task.name, **fields)
    options = ros2_options(cfg.node.ros2, enabled=True)
    sender = TargetSender(session, options, options.world_frame or root_frame(cfg.robot))
    return options, sender.send


def _stop(proc: subprocess.Popen, timeout: float = 5.0) -> float:
    """SIGTERM the node and wait; returns the seconds it took to exit."""
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    return time.perf_counter() - t0


def format_summary(summary: dict[str, Any]) -> str:
    """The human-readable summary block."""
    s = summary
    lines = [
        (f"redctl demo: {s['config']} ({s['method']}, fallback {', '.join(s['fallback'])}), "
         f"{s['duration_s']:.1f} s"),
        (f"  loop: {s['commands']} commands, {s['rate_hz']:.0f} Hz achieved of "
         f"{s['nominal_rate_hz']:.0f}, {s['deadline_misses']} deadline misses, "
         f"{s['stale_cycles']} stale cycles, {s['fallbacks']} fallbacks, "
         f"{s['dropped_inputs']} inputs dropped; node cycle p50 {s['cycle_time_p50_ms']:.2f} ms, "
         f"p99 {s['cycle_time_p99_ms']:.2f} ms"),
        (f"  tracking ({s['task']}): error mean {s['error_mean_mm']:.2f} mm, "
         f"p95 {s['error_p95_mm']:.2f} mm, max {s['error_max_mm']:.2f} mm "
         f"(after the {s['approach_s']:.1f} s approach)"),
        (f"  bounds: max |qdot_i|/V_i = {s['max_velocity_ratio']:.3f} "
         f"(joint {s['max_velocity_joint'] + 1}), saturated in "
         f"{100 * s['saturated_fraction']:.0f} % of cycles, closest position limit "
         f"{s['min_position_margin_rad']:.3f} rad (joint {s['min_margin_joint'] + 1})"),
        "  statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(s["statuses"].items())),
        f"  node exit: rc {s['node_rc']} after SIGTERM in {s['node_exit_s']:.2f} s",
    ]
    if s.get("files"):
        lines.append("  wrote: " + ", ".join(s["files"]))
    return "\n".join(lines)

