"""benchmarks/node_loop.py (the node half of ``make bench``) runs end to end: a real node
process and simulator on loopback zenoh, for one second, with the streamed circle target.
Only the report's shape is checked: benchmarks print figures, tests never time anything."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_node_loop_runs_and_reports_rate_latency_and_statuses():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "node_loop.py"),
                          "--duration", "1", "--circle", "0.05"], capture_output=True, text=True,
                         timeout=180, check=False, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    text = out.stdout
    assert "circle r = 0.05 m" in text
    for line in ("achieved rate", "deadline misses", "state->command", "cycle compute",
                 "solve ( hqp)", "command statuses", "node exit rc 0"):
        assert line in text, f"{line!r} missing from:\n{text}"
    statuses = text.split("command statuses", 1)[1].splitlines()[0]
    assert "ok" in statuses  # the hand tracks the circle: the closed form answers
