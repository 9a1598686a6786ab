"""The node embedded in a Python program with a large heap, with and without ``freeze_heap``.

A program that embeds :class:`~controller.node.node.ControlNode` (as the tests, the demo and
any Python integration do) shares its interpreter with the node: a full garbage collection
(generation 2) walks every tracked object of the process while all threads wait. This runs
the Panda node (config/panda.yaml, 1 kHz) and the simulator in threads of this process, next
to a "program" that holds ``--objects`` small containers and keeps adding a few (a growing
log: what makes the collector run full collections now and then), once with
``NodeOptions.freeze_heap`` (and the simulator's) on and once off, alternating ``--repeat``
times; ``frozen`` is ``gc.get_freeze_count()`` while they run. Printed per run:
the longest full collection seen, deadline misses and skipped slots of the node's clock,
stale-state commands, and the state-to-command latency p50 / p99 / max.

Usage: ``python benchmarks/node_heap.py [--duration 10] [--objects 1000000] [--repeat 2]``.
"""

from __future__ import annotations

import argparse
import gc
import threading
import time
from pathlib import Path

import numpy as np

from controller.config import load_config
from controller.node.client import Background, NodeClient
from controller.node.node import STALE_STATE, ControlNode, NodeOptions
from controller.node.session import client_settings, free_tcp_port, node_settings
from controller.node.sim import simulator_for
from controller.runtime import Controller

ROOT = Path(__file__).resolve().parents[1]
PANDA = str(ROOT / "config" / "panda.yaml")


class _Pauses:
    """The durations of the collector's generation-2 collections (``gc.callbacks``)."""

    def __init__(self) -> None:
        self.full: list[float] = []
        self.window = (0.0, 0.0)  # only collections that start in it count [s, perf_counter]
        self._t = 0.0

    def __call__(self, phase: str, info: dict) -> None:
        if info.get("generation") != 2:
            return
        if phase == "start":
            self._t = time.perf_counter()
        elif self.window[0] <= self._t <= self.window[1]:
            self.full.append(time.perf_counter() - self._t)


def one_run(freeze: bool, duration: float, program: list, rate_hz: float) -> dict[str, float]:
    cfg = load_config(PANDA)
    port = free_tcp_port()
    pauses = _Pauses()
    stop = threading.Event()

    def grow() -> None:  # the program around the node: a log that grows a little
        while not stop.is_set():
            program.append([[time.time()] for _ in range(50)])
            time.sleep(0.005)

    with node_settings(port).open() as s_node, client_settings(port).open() as s_client, \
            client_settings(port).open() as s_sim:
        node = ControlNode(Controller.from_config(cfg), s_node,
                           NodeOptions(namespace="bench/heap", freeze_heap=freeze))
        client = NodeClient(s_client, "bench/heap")
        sim = simulator_for(cfg, s_sim, namespace="bench/heap", wire="zenoh-ext", rate_hz=rate_hz,
                            record=200_000, freeze_heap=freeze)
        grower = threading.Thread(target=grow, daemon=True)
        gc.callbacks.append(pauses)
        loops = [Background(node).start(), Background(sim).start()]
        grower.start()
        try:
            time.sleep(0.5)  # the loops are running (and the heap frozen, when it is)
            pauses.window = (time.perf_counter(), time.perf_counter() + duration)
            frozen = gc.get_freeze_count()
            time.sleep(duration)
        finally:
            stop.set()
            grower.join()
            for loop in reversed(loops):
                loop.stop()
            gc.callbacks.remove(pauses)
            stats = node.stats()
            cmds = [c for _, c in client.snapshot()[0]]
            lat = sim.latencies()
            for obj in (sim, node, client):
                obj.close()
    return {
        "frozen": frozen,
        "full_collections": len(pauses.full),
        "longest_full_ms": 1e3 * max(pauses.full, default=0.0),
        "deadline_misses": stats["deadline_misses"],
        "skipped": stats["skipped_cycles"],
        "cycles": stats["cycles"],
        "stale": sum(c.status == STALE_STATE for c in cmds),
        "lat_p50_ms": 1e3 * float(np.percentile(lat, 50)) if lat.size else float("nan"),
        "lat_p99_ms": 1e3 * float(np.percentile(lat, 99)) if lat.size else float("nan"),
        "lat_max_ms": 1e3 * float(lat.max()) if lat.size else float("nan"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per run (10)")
    parser.add_argument("--objects", type=int, default=1_000_000,
                        help="small containers the program holds (1,000,000)")
    parser.add_argument("--repeat", type=int, default=2, help="runs of each setting (2)")
    parser.add_argument("--rate", type=float, default=1000.0, help="loop rate [Hz] (1000)")
    args = parser.parse_args(argv)
    program: list = [[k] for k in range(args.objects)]  # lists: tracked by the collector
    t = time.perf_counter()
    gc.collect()
    print(f"program heap: {len(gc.get_objects()):,} tracked objects; one full collection "
          f"{1e3 * (time.perf_counter() - t):.0f} ms")
    header = ("freeze_heap", "frozen", "full_collections", "longest_full_ms", "deadline_misses", "skipped",
              "cycles", "stale", "lat_p50_ms", "lat_p99_ms", "lat_max_ms")
    print(" ".join(f"{h:>16}" for h in header))
    for _ in range(args.repeat):
        for freeze in (True, False):
            del program[args.objects:]  # the same heap at the start of every run
            row = one_run(freeze, args.duration, program, args.rate)
            cells = [str(freeze)] + [f"{row[h]:.2f}" if isinstance(row[h], float) else str(row[h])
                                     for h in header[1:]]
            print(" ".join(f"{c:>16}" for c in cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
