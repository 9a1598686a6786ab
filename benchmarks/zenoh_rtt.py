"""The floor under the node's state -> command latency: a zenoh round trip on loopback.

Two processes, connected as the node and the simulator are (``node_settings`` /
``client_settings``: peer mode, TCP on 127.0.0.1): the echo process answers each ping with a
payload of the same size on another key, in a subscriber callback (the least Python an answer
can take); this process publishes a ping, waits for its echo (a blocking receive on a FIFO
channel) and records the round trip. A state -> command latency is that round trip plus the
node's wait, cycle and hold: no node can answer in less than this in Python on this machine.

Usage: ``python benchmarks/zenoh_rtt.py [--count 5000] [--size 120]`` (120 bytes: about a
Panda JointState and Command in the zenoh-ext wire format).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import subprocess
import sys
import time

import numpy as np
import zenoh

from controller.node.session import client_settings, free_tcp_port, node_settings


LOWLATENCY = {"transport/unicast/lowlatency": True, "transport/unicast/qos/enabled": False}


def echo(port: int, seconds: float, extra: dict | None = None) -> None:
    """Answer every ping on ``rtt/ping`` with the same payload on ``rtt/pong``."""
    with node_settings(port, extra=extra).open() as session:
        pub = session.declare_publisher("rtt/pong", express=True)
        session.declare_subscriber("rtt/ping", lambda sample: pub.put(sample.payload))
        time.sleep(seconds)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=5000, help="round trips (5000)")
    parser.add_argument("--size", type=int, default=120, help="payload bytes (120)")
    parser.add_argument("--lowlatency", action="store_true",
                        help="both sessions with zenoh's low-latency unicast transport")
    parser.add_argument("--echo", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.echo is not None:
        echo(args.echo, 120.0, LOWLATENCY if args.lowlatency else None)
        return 0
    port = free_tcp_port()
    extra = LOWLATENCY if args.lowlatency else None
    peer = subprocess.Popen([sys.executable, __file__, "--echo", str(port)]
                            + (["--lowlatency"] if args.lowlatency else []))
    try:
        time.sleep(1.0)
        with client_settings(port, extra=extra).open() as session:
            pongs = session.declare_subscriber("rtt/pong", zenoh.handlers.FifoChannel(16))
            ping = session.declare_publisher("rtt/ping", express=True)
            payload = bytes(args.size)
            for _ in range(200):  # the route is up: answers arrive
                ping.put(payload)
                if pongs.handler.try_recv() is not None:
                    break
                time.sleep(0.01)
            time.sleep(0.2)
            while pongs.handler.try_recv() is not None:
                pass
            rtt = np.empty(args.count)
            for k in range(args.count):
                t0 = time.perf_counter()
                ping.put(payload)
                pongs.handler.recv()
                rtt[k] = time.perf_counter() - t0
                time.sleep(0.0005)
    finally:
        peer.terminate()
        peer.wait(timeout=10)
    us = 1e6 * rtt
    print(("low-latency transport: " if args.lowlatency else "") + f"zenoh {importlib.metadata.version('eclipse-zenoh')} round trip on loopback, {args.size}-byte payloads, "
          f"{args.count} pings: p50 {np.percentile(us, 50):.0f} us, p90 "
          f"{np.percentile(us, 90):.0f} us, p99 {np.percentile(us, 99):.0f} us, "
          f"min {us.min():.0f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
