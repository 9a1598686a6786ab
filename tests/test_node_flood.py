"""A flood of 10,000 malformed and implausible messages against `redctl serve` in its own
process, with `redctl sim` driving it, all on 127.0.0.1: every message dropped and counted,
the node's rate during the flood within 90 % of its rate before (the best of up to three
floods), commands continuous, and not one warning on the node's stderr."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import zenoh.ext as zext
from test_node_safety import assert_commands_safe

from controller.node.client import NodeClient
from controller.node.session import client_settings, free_tcp_port
from controller.node.wire import JointState, Target

ROOT = Path(__file__).resolve().parents[1]
PANDA = str(ROOT / "config" / "panda.yaml")
NS = "redctl/panda"
N = 7
WAIT = 30.0  # liveness bound [s]


def _redctl(*args: str) -> list[str]:
    return [sys.executable, "-m", "controller.cli", *args]


def malformed_payloads(count: int, seed: int = 0) -> list[tuple[str, bytes]]:
    """(``"state"`` or ``"target"``, payload): the kinds of the hypothesis flood of
    test_node_safety (truncated, wrong lengths, junk, non-finite) plus 1e308 values,
    positions out of the joint limits, bad stamps and implausible targets."""
    rng = np.random.default_rng(seed)
    q = [0.1] * N
    ns = time.time_ns()
    makers = [
        lambda: ("state", rng.bytes(int(rng.integers(0, 200)))),
        lambda: ("state", JointState(ns, [0.0] * int(rng.integers(0, 6))).encode()),
        lambda: ("state", JointState(ns, [*q[:-1], float("nan")]).encode()),
        lambda: ("state", JointState(ns, q).encode() + b"\x00"),
        lambda: ("state", zext.z_serialize("not a state").to_bytes()),
        lambda: ("state", JointState(ns, [1e308] * N).encode()),
        lambda: ("state", JointState(ns, [10.0] * N).encode()),
        lambda: ("state", JointState(ns, q, [1e308] * N).encode()),
        lambda: ("state", JointState(0, q).encode()),
        lambda: ("state", JointState(-(2**63), q).encode()),
        lambda: ("state", b'{"stamp_ns": 1, "position": [1e999]}'),
        lambda: ("target", rng.bytes(int(rng.integers(0, 40)))),
        lambda: ("target", Target(ns, {"position": np.array([1e308, -1e308, 1e308])}).encode()),
        lambda: ("target", Target(ns, {"twist": np.full(6, 1e308)}).encode()),
        lambda: ("target", Target(ns, {"quaternion": np.zeros(4)}).encode()),
        lambda: ("target", Target(ns, {"position": np.zeros(4)}).encode()),
        lambda: ("target", Target(ns, {"force": np.zeros(3)}).encode()),
        lambda: ("target", Target(ns, {"twist": np.array([50.0, 0, 0, 0, 0, 0])}).encode()),
    ]
    picks = rng.integers(0, len(makers), count)
    return [makers[k]() for k in picks]


def _status_rate(client: NodeClient, t0: float, t1: float) -> float:
    """The node's cycles per second between its statuses stamped in [t0, t1] (its own clock)."""
    rows = [(s.stamp_ns, s.counters["cycles"]) for _, s in client.snapshot()[1]
            if t0 * 1e9 <= s.stamp_ns <= t1 * 1e9]
    assert len(rows) >= 2, "no status in the window"
    (a_ns, a_cycles), (b_ns, b_cycles) = rows[0], rows[-1]
    return (b_cycles - a_cycles) / ((b_ns - a_ns) * 1e-9)


def test_flood_of_malformed_input_keeps_the_rate_and_no_warning_reaches_stderr(tmp_path):
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    log = tmp_path / "serve.err"
    with open(log, "w") as err:
        serve = subprocess.Popen(_redctl("serve", PANDA, "--listen", endpoint, "--duration", "120"),
                                 stdout=subprocess.DEVNULL, stderr=err, cwd=ROOT)
        sim = subprocess.Popen(_redctl("sim", PANDA, "--connect", endpoint, "--duration", "120",
                                       "--quiet"),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
        try:
            with client_settings(port).open() as session:
                client = NodeClient(session, NS, block=True)
                assert client.wait_for(lambda: (s := client.last_status()) is not None
                                       and s.status != "stale_state"
                                       and s.counters["cycles"] > 1000, WAIT)
                doc = client.query_config(timeout=WAIT)  # as a client written from the docs
                assert {k: t["type"] for k, t in doc["tasks"].items()} == {"hand": "frame",
                                                                           "elbow": "point"}
                assert doc["tasks"]["hand"]["target_fields"] == {"twist": 6, "position": 3,
                                                                 "quaternion": 4}
                assert doc["config"]["q0"][1] == -np.pi / 4 and doc["config"]["q0"][3] == \
                    -3 * np.pi / 4
                keys = {"state": client.keys.state, "target": client.keys.target("hand")}
                sent = {kind: 0 for kind in keys}
                # best of up to 3 floods: a flood that costs the loop its rate fails every one;
                # a machine that is busy for a moment (another process, a slow CI runner)
                # does not fail the test
                ratios = []
                for attempt in range(3):
                    before0 = time.time()
                    time.sleep(2.0)
                    before1 = time.time()
                    flood = malformed_payloads(10_000, seed=attempt)
                    t_flood = time.time()
                    for k in range(0, len(flood), 50):  # 50 every 10 ms: 5,000 per second
                        for kind, payload in flood[k:k + 50]:
                            client.send_raw(keys[kind], payload)
                        time.sleep(0.01)
                    t_end = time.time()
                    for kind in keys:
                        sent[kind] += sum(1 for k, _ in flood if k == kind)
                    assert client.wait_for(
                        lambda: client.last_status().counters["state_dropped"] == sent["state"]
                        and client.last_status().counters["target_dropped"] == sent["target"],
                        WAIT), (sent, client.last_status().counters)
                    rate_before = _status_rate(client, before0, before1)
                    rate_during = _status_rate(client, t_flood, t_end)
                    ratios.append(rate_during / rate_before)
                    print(f"\nnode rate before the flood {rate_before:.1f} Hz, during it "
                          f"{rate_during:.1f} Hz ({len(flood)} messages in "
                          f"{t_end - t_flood:.2f} s)")
                    if ratios[-1] >= 0.9:
                        break
                status = client.last_status()
                cmds = [c for _, c in client.snapshot()[0]]

                client.close()
        finally:
            for proc in (sim, serve):
                proc.terminate()
            for proc in (sim, serve):
                proc.wait(timeout=WAIT)
    assert max(ratios) >= 0.9, ratios
    assert status.counters["state_received"] >= sent["state"]
    assert status.counters["step_errors"] == 0 and status.counters["guard_rejected"] == 0
    assert status.counters["state_out_of_range"] > 0 and status.counters["state_bad_stamp"] > 0
    assert status.counters["target_rejected"] > 0
    acc = 10.0 * np.ones(N)  # config/panda.yaml: limits.acceleration 10 rad/s^2, 1 kHz
    v_max = np.array([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100])
    assert_commands_safe(cmds, v_max, acc * 1e-3)
    stderr = log.read_text()
    assert "Warning" not in stderr and "warning" not in stderr, stderr[-3000:]
