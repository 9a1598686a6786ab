"""``redctl demo``: the circle reference, the target fields, and a short real run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from controller.cli import main as redctl
from controller.config import load_config
from controller.errors import InputError, UnknownNameError
from controller.node.demo import DEFAULT_CONFIG, Circle, target_fields, tracking_task

ROOT = Path(__file__).resolve().parents[1]


def test_circle_reference_is_continuous_and_consistent():
    circle = Circle(center=(0.5, 0.1, 0.15), radius=0.25, period=5.0, start=(0.3, 0.0, 0.5))
    p, v = circle.reference(0.0)
    np.testing.assert_allclose(p, [0.3, 0.0, 0.5])
    np.testing.assert_allclose(v, 0.0, atol=1e-12)  # smoothstep: starts at rest
    h = 1e-6
    for t in (0.3, 1.2, 1.5 + 1e-3, 2.0, 4.7, 9.0):
        fd = (circle.reference(t + h)[0] - circle.reference(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(circle.reference(t)[1], fd, atol=1e-5)
    p_end, _ = circle.reference(1.5 - 1e-9)
    p_circ, v_circ = circle.reference(1.5)
    np.testing.assert_allclose(p_end, p_circ, atol=1e-6)
    np.testing.assert_allclose(p_circ, [0.75, 0.1, 0.15])
    assert np.linalg.norm(v_circ) == pytest.approx(2 * math.pi * 0.25 / 5.0)
    for t in (2.0, 3.3, 6.1):
        p, _ = circle.reference(t)
        assert np.linalg.norm(p[:2] - [0.5, 0.1]) == pytest.approx(0.25) and p[2] == 0.15
    with pytest.raises(InputError):
        Circle(center=(0, 0, 0), radius=0.0, period=1.0, start=(0, 0, 0))


def test_target_fields_follow_the_task_axes():
    cfg = load_config(str(DEFAULT_CONFIG))
    hand = tracking_task(cfg.stack)
    assert hand.name == "hand"
    fields = target_fields(hand, np.array([0.4, 0.0, 0.3]), np.array([0.1, 0.2, 0.0]))
    assert fields["twist"].tolist() == [0.1, 0.2, 0.0] and fields["position"].tolist() == [0.4, 0.0, 0.3]
    hand.set_target(**fields)  # the task accepts them as they are
    panda = load_config(str(ROOT / "config" / "panda.yaml"))
    six = target_fields(tracking_task(panda.stack), np.zeros(3), np.array([0.1, 0.2, 0.3]))
    assert six["twist"].tolist() == [0.1, 0.2, 0.3, 0.0, 0.0, 0.0]
    assert tracking_task(panda.stack, "hand").name == "hand"
    with pytest.raises(UnknownNameError):
        tracking_task(panda.stack, "nope")


def test_demo_runs_and_writes_summary_and_plot(tmp_path, capsys):
    out = tmp_path / "demo"
    rc = redctl(["demo", "--duration", "3", "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "redctl demo:" in text and "tracking (hand)" in text and "wrote:" in text
    summary = json.loads((out / "summary.json").read_text())
    png = (out / "demo.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    # rc 0: the node stopped on SIGTERM itself (the demo kills it after a grace period: rc -9)
    assert summary["node_rc"] == 0
    # the loop ran throughout: each of the 3 s of 500 Hz slots after the first command ran a
    # cycle (its command received) or was counted as skipped by the node's clock, however slow
    # the machine (measured: 1500-2100 on a loaded VM). 10 % room for what the summary cannot
    # see: skips after its last status (every 5 cycles), commands lost in transit
    slots = summary["commands"] + summary["skipped_cycles"]
    assert slots > 0.9 * 500 * 3, text
    assert summary["max_velocity_ratio"] <= 1.0 + 1e-9  # no command beyond a bound
    assert summary["sim"]["cmd_clipped"] == 0 and summary["sim"]["cmd_dropped"] == 0
    assert np.isfinite(summary["error_mean_mm"]), text
    # tracking is asserted for a run that held its rate, by the node's own counters: its
    # bounds are shaped for the nominal period while the simulator integrates real time, so a
    # starved loop (measured on a loaded VM: 200-250 Hz, 50-70 % of slots skipped, or stale
    # states) tracks worse, by up to 500 mm -- a figure for the benchmarks, not a defect
    if summary["stale_cycles"] == 0 and summary["skipped_cycles"] <= 0.1 * slots:
        # typically 1-6 mm (the circle's far side reaches the elbow's limit: brief excursions)
        assert summary["error_mean_mm"] < 50.0, text
    assert summary["dropped_inputs"] == 0
    # every cycle that used the fallback chain says why (the node's status detail)
    reasons = summary["fallback_reasons"]
    assert isinstance(reasons, dict) and all(isinstance(k, str) for k in reasons)
    assert sum(reasons.values()) <= summary["fallbacks"]
    if summary["fallbacks"] == 0:
        assert reasons == {}
    assert sorted(summary["files"]) == sorted([str(out / "summary.json"), str(out / "demo.png")])
