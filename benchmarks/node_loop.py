"""The streaming node's closed loop at 1 kHz: Panda stack (config/panda.yaml) + the simulator.

The node runs as ``redctl serve`` in its own process (``python -m controller.node.cli_serve``);
this process runs the kinematic simulator at the same rate and records every command and
status over zenoh (loopback, peer mode). Printed at the end:

* achieved loop rate (commands received / time) and the node's deadline misses and skips;
* state-to-command latency p50 / p99: from the simulator publishing a joint state to the
  arrival of the first command computed from it (``Command.state_stamp_ns``), so it includes
  the wait for the node's next cycle (up to one period), the compute and both transports;
  split at the command's ``stamp_ns`` (the node's clock as it sends: both processes read one
  machine's clock): publication -> stamp (the transport in, the wait for the cycle, the cycle,
  the hold of the send) and stamp -> arrival (encoding, the put, the transport back, the
  simulator's wake-up);
* compute time p50 / p99: the node's whole cycle (``Status.cycle_time_s``: inputs, solve,
  guard, encode, publish) and the solve alone (``Status.solve_time_s``);
* the share of each command status (``ok``; ``infeasible`` when the first level cannot be met
  inside the box, e.g. once the arm has run into its joint limits: hqp then solves level QPs).

This process runs no Python per command or status besides the simulator's own command
callback (the statuses wait in a zenoh ring channel, never full and are decoded after the run), so the
measured end is not held up by a recorder sharing its interpreter lock.

With ``--trigger clock,state`` the node runs once per trigger (``redctl serve --trigger``:
a cycle every period, or one per new joint state) in the same invocation, alternating
``--repeat`` times, and a last table sets the figures side by side (state / clock ratios).

Usage: ``python benchmarks/node_loop.py [--duration 60] [--rate 1000] [--config FILE]
[--circle R] [--trigger clock,state] [--repeat N]``; ``make bench`` runs it twice: with the config's one-shot hand twist (which
drives the arm into its joint limits after ~6 s: then most cycles solve level QPs) and with
``--circle 0.05`` (a 5 cm circle streamed as hand targets: the closed form nearly always).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: zenoh's low-latency unicast transport (both ends must use it; no QoS priorities then)
LOWLATENCY = {"transport/unicast/lowlatency": True, "transport/unicast/qos/enabled": False}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of closed loop (60)")
    parser.add_argument("--rate", type=float, default=1000.0, help="loop rate [Hz] (1000)")
    parser.add_argument("--config", default=str(ROOT / "config" / "panda.yaml"))
    parser.add_argument("--spin", type=float, default=None, help="node busy-wait [s] (serve's)")
    parser.add_argument("--status-every", type=int, default=1, help="node status decimation")
    parser.add_argument("--circle", type=float, default=0.0, metavar="R",
                        help="stream a hand target on a horizontal circle of radius R [m] "
                             "(period 4 s, ~200 Hz, as redctl demo) instead of the config's "
                             "one-shot target (0: none)")
    parser.add_argument("--trigger", default=None, metavar="T[,T]",
                        help="node trigger(s), comma-separated: clock, state (default: the "
                             "config's)")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each trigger, alternating")
    parser.add_argument("--lowlatency", action="store_true",
                        help="the node's and this process's sessions on zenoh's low-latency "
                        "unicast transport (node.zenoh_config, docs/node.md \"Latency\")")
    parser.add_argument("--ros2", action="store_true",
                        help="the loop on the ROS 2 wire (serve --ros2, the simulator on "
                        "/joint_states and the Float64MultiArray command; docs/ros2.md)")
    args = parser.parse_args(argv)

    from controller.node import TRIGGERS
    from controller.node.cli_common import load_node_config

    cfg = load_node_config(args.config, rate_hz=args.rate)
    triggers = (args.trigger or cfg.node.trigger).split(",")
    bad = [t for t in triggers if t not in TRIGGERS]
    if bad:
        parser.error(f"--trigger {bad}: expected one of {', '.join(TRIGGERS)}")
    if args.lowlatency:  # the node reads it from its YAML: a copy beside it (relative paths)
        import yaml

        doc = yaml.safe_load(Path(args.config).read_text())
        doc.setdefault("node", {})["zenoh_config"] = dict(LOWLATENCY)
        copy = Path(args.config).with_name(f".node_loop_lowlatency_{os.getpid()}.yaml")
        copy.write_text(yaml.safe_dump(doc))
        args.config = str(copy)
    try:
        runs = [(t, run_once(args, cfg, t)) for _ in range(max(args.repeat, 1))
                for t in triggers]
    finally:
        if args.lowlatency:
            Path(args.config).unlink()
    if len(runs) > 1:
        _compare(runs)
    return 0 if all(r["rc"] == 0 for _, r in runs) else 1


def run_once(args: argparse.Namespace, cfg: Any, trigger: str) -> dict[str, float]:
    """One node process with ``trigger`` and its closed loop; prints the report, returns it."""
    import zenoh

    from controller.node.cli_common import namespace_of
    from controller.node.client import Background
    from controller.node.keys import Keys
    from controller.node.session import client_settings, free_tcp_port, loopback_endpoint
    from controller.node.sim import simulator_for
    from controller.node.wire import Status

    ns = namespace_of(cfg)
    port = free_tcp_port()
    serve = [sys.executable, "-m", "controller.node.cli_serve", args.config, "--rate",
             str(args.rate), "--listen", loopback_endpoint(port), "--namespace", ns, "--quiet",
             "--status-every", str(args.status_every), "--trigger", trigger]
    if args.spin is not None:
        serve += ["--spin", str(args.spin)]
    if args.ros2:
        serve += ["--ros2"]
    node = subprocess.Popen(serve, stderr=subprocess.PIPE)
    try:
        with client_settings(port, extra=LOWLATENCY if args.lowlatency else None).open() \
                as session:
            expected = int(args.duration * args.rate * 1.2) + 1000
            wire = cfg.node.get("wire", "zenoh-ext")
            status_sub = session.declare_subscriber(Keys(ns).status,
                                                    zenoh.handlers.RingChannel(expected))
            sim = simulator_for(cfg, session, namespace=ns, wire=wire, record=expected,
                                ros2=_ros2_options(cfg) if args.ros2 else None)
            end = time.perf_counter() + 60.0
            while sim.counters["cmd_received"] == 0:  # the node is up when it commands
                if time.perf_counter() > end or node.poll() is not None:
                    raise SystemExit(f"node did not start: {node.stderr.read().decode()}")
                time.sleep(0.01)
            with Background(sim):
                stop = threading.Event()
                streamer = threading.Thread(target=_stream_circle, daemon=True,
                                            args=(session, ns, wire, cfg, args.circle, stop))
                if args.circle > 0.0:  # from the start, through the warm-up
                    streamer.start()
                time.sleep(1.0)  # warm-up: not measured
                warm = _drain(status_sub)
                status0 = Status.decode(warm[-1], wire) if warm else None  # (none: from 0)
                lat0 = sim.latencies().size
                cmds0 = sim.counters["cmd_received"]
                states0 = sim.counters["states"]
                load0 = os.getloadavg()
                t0 = time.perf_counter()
                time.sleep(args.duration)
                elapsed = time.perf_counter() - t0
                stop.set()  # (the streamer ends before the session closes)
                if streamer.is_alive():
                    streamer.join()
                n_cmds = sim.counters["cmd_received"] - cmds0
                lat = sim.latencies()[lat0:]
                to_stamp, from_stamp = (part[lat0:] for part in sim.latency_parts())
                sim_states = sim.counters["states"] - states0
                payloads = _drain(status_sub)  # the run's, before the simulator stops
            sim.close()
    finally:
        node.send_signal(signal.SIGTERM)
        node.wait(timeout=10)
    statuses = [Status.decode(p, wire) for p in payloads]
    statuses = [s for s in statuses if status0 is None or s.seq > status0.seq]
    last = statuses[-1]

    def counted(name: str) -> int:  # during the measured run
        return last.counters[name] - (status0.counters[name] if status0 is not None else 0)

    misses, skipped = counted("deadline_misses"), counted("skipped_cycles")
    stale, fallbacks = counted("stale_cycles"), counted("fallbacks")
    cycle = np.array([s.cycle_time_s for s in statuses])
    solve = np.array([s.solve_time_s for s in statuses if s.solve_time_s > 0])
    ms = 1e3
    target = f"circle r = {args.circle} m" if args.circle > 0.0 else "config target"
    print(f"node loop{' (ROS 2 wire)' if args.ros2 else ''}{' (low-latency transport)' if args.lowlatency else ''}: {cfg.file} ({cfg.method}, "
          f"{target}, trigger {trigger}), {args.rate:.0f} Hz nominal, "
          f"{elapsed:.1f} s, "
          f"load average {load0[0]:.2f} / {os.cpu_count()} cores at start")
    print(f"  achieved rate      {n_cmds / elapsed:8.1f} Hz ({n_cmds} commands)")
    print(f"  deadline misses    {misses:8d} ({100 * misses / max(n_cmds, 1):.2f} % of cycles), "
          f"{skipped} slots skipped, {stale} stale cycles, {fallbacks} fallbacks")
    if lat.size:
        print(f"  state->command     p50 {np.percentile(lat, 50) * ms:6.3f} ms   "
              f"p99 {np.percentile(lat, 99) * ms:6.3f} ms   "
              f"({lat.size} of {sim_states} states answered)")
        print(f"    publish -> stamp p50 {np.percentile(to_stamp, 50) * ms:6.3f} ms   "
              f"p99 {np.percentile(to_stamp, 99) * ms:6.3f} ms   (transport in, wait, cycle, hold)")
        print(f"    stamp -> arrival p50 {np.percentile(from_stamp, 50) * ms:6.3f} ms   "
              f"p99 {np.percentile(from_stamp, 99) * ms:6.3f} ms   (encode, put, transport "
              "back, wake-up)")
    else:  # a Float64MultiArray command does not say which state it was computed from
        print("  state->command     not measured (ROS 2: the command carries no state stamp)")
    print(f"  cycle compute      p50 {np.percentile(cycle, 50) * ms:6.3f} ms   "
          f"p99 {np.percentile(cycle, 99) * ms:6.3f} ms")
    print(f"  solve ({_solver(statuses):>4})       p50 {np.percentile(solve, 50) * ms:6.3f} ms   "
          f"p99 {np.percentile(solve, 99) * ms:6.3f} ms")
    kinds = Counter(s.status for s in statuses)
    print("  command statuses   " + ", ".join(f"{kind} {100 * count / len(statuses):.1f} %"
                                             for kind, count in kinds.most_common()))
    print(f"  node exit rc {node.returncode}")
    return {"rc": node.returncode, "rate_hz": n_cmds / elapsed, "misses": misses,
            "miss_pct": 100 * misses / max(n_cmds, 1), "skipped": skipped, "stale": stale,
            "lat_p50_ms": np.percentile(lat, 50) * ms if lat.size else float("nan"),
            "lat_p99_ms": np.percentile(lat, 99) * ms if lat.size else float("nan"),
            "in_p50_ms": np.percentile(to_stamp, 50) * ms if lat.size else float("nan"),
            "out_p50_ms": np.percentile(from_stamp, 50) * ms if lat.size else float("nan"),
            "answered_pct": 100 * lat.size / max(sim_states, 1),
            "cycle_p50_ms": np.percentile(cycle, 50) * ms, "load": load0[0]}


def _compare(runs: list[tuple[str, dict[str, float]]]) -> None:
    """The runs side by side, and each trigger's median over its runs against the first's."""
    print("\ntrigger  load  rate [Hz]  misses  state->command p50 / p99 [ms]  answered  cycle p50"
          "  p50 in / out [ms]")
    for trigger, r in runs:
        print(f"{trigger:<7} {r['load']:5.2f}  {r['rate_hz']:8.1f}  {r['misses']:6d}  "
              f"{r['lat_p50_ms']:10.3f} / {r['lat_p99_ms']:6.3f}        {r['answered_pct']:5.1f} %"
              f"  {r['cycle_p50_ms']:6.3f} ms  {r['in_p50_ms']:5.3f} / {r['out_p50_ms']:5.3f}")
    names = list(dict.fromkeys(t for t, _ in runs))
    med = {t: {k: float(np.median([r[k] for u, r in runs if u == t]))
               for k in ("lat_p50_ms", "lat_p99_ms", "rate_hz")} for t in names}
    base = names[0]
    for t in names[1:]:
        print(f"{t} / {base} (medians): state->command p50 "
              f"{med[t]['lat_p50_ms'] / med[base]['lat_p50_ms']:.2f}x, p99 "
              f"{med[t]['lat_p99_ms'] / med[base]['lat_p99_ms']:.2f}x, command rate "
              f"{med[t]['rate_hz'] / med[base]['rate_hz']:.3f}x")


def _ros2_options(cfg: Any) -> Any:
    from controller.ros2.options import ros2_options

    return ros2_options(cfg.node.ros2, enabled=True)


def _solver(statuses: list[Any]) -> str:
    """The method of the last status that ran one ("" when none did: stale states only)."""
    return next((s.method for s in reversed(statuses) if s.method), "")


def _drain(subscriber: Any) -> list[bytes]:
    """The payloads queued in ``subscriber``'s ring channel (decoded later: fast)."""
    out = []
    while (sample := subscriber.try_recv()) is not None:
        out.append(sample.payload.to_bytes())
    return out


def _stream_circle(session: Any, ns: str, wire: str, cfg: Any, radius: float,
                   stop: threading.Event) -> None:
    """Send the tracked task a circle target (through the hand's start position) at ~200 Hz
    until ``stop`` is set: the node then tracks a moving target instead of running into its
    joint limits under the config's constant twist."""
    import zenoh

    from controller.node.demo import Circle, target_fields, tracking_task
    from controller.node.keys import Keys
    from controller.node.sim import initial_configuration
    from controller.node.wire import ENCODINGS, Target

    robot, task = cfg.robot, tracking_task(cfg.stack)
    robot.update(initial_configuration(cfg))
    start = robot.point_position(task.frame)
    circle = Circle(center=tuple(start - np.array([radius, 0.0, 0.0])), radius=radius,
                    period=4.0, start=tuple(start), approach=0.0)
    publisher = session.declare_publisher(  # (a publisher only: no Python per command here)
        Keys(ns).target(task.name), encoding=zenoh.Encoding(ENCODINGS[wire]),
        congestion_control=zenoh.CongestionControl.DROP)
    t0 = time.perf_counter()
    while not stop.wait(0.005):
        p, v = circle.reference(time.perf_counter() - t0)
        publisher.put(Target(time.time_ns(), target_fields(task, p, v)).encode(wire))
    publisher.undeclare()


if __name__ == "__main__":
    sys.exit(main())
