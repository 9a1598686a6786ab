"""What the demo records and reports: tracking samples, the live line, the summary, the plot."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np


class Recorder:
    """Samples of (time [s], target [m], end-effector position [m], q [rad]) at the demo's pace.

    Args:
        robot: a Robot used for forward kinematics only (not the node's).
        frame: the tracked frame.
        velocity_limits: (n,) [rad/s], for the velocity-ratio figures.
    """

    def __init__(self, robot: Any, frame: str, velocity_limits: Any) -> None:
        self.robot, self.frame = robot, frame
        self.v_max = np.asarray(velocity_limits, dtype=float)
        self.t: list[float] = []
        self.target: list[np.ndarray] = []
        self.actual: list[np.ndarray] = []
        self.q: list[np.ndarray] = []

    def sample(self, t: float, target: np.ndarray, q: np.ndarray) -> None:
        """Record one sample: FK of ``q`` against ``target``."""
        q = np.array(q, dtype=float)
        self.robot.update(q)
        self.t.append(t)
        self.target.append(np.array(target, dtype=float))
        self.actual.append(self.robot.point_position(self.frame).copy())
        self.q.append(q)

    def errors(self) -> np.ndarray:
        """Position error norms [m], one per sample."""
        if not self.t:
            return np.zeros(0)
        return np.linalg.norm(np.array(self.actual) - np.array(self.target), axis=1)


def live_line(t: float, rec: Recorder, client: Any) -> str:
    """``t=3.5 s  rate 498 Hz  err 1.23 mm  scales [1.00 1.00]  saturated [3]  ok``."""
    status = client.last_status()
    err = rec.errors()[-1] * 1e3 if rec.t else float("nan")
    if status is None:
        return f"t={t:4.1f} s  waiting for the node status"
    scales = " ".join(f"{s:.2f}" for s in status.scales)
    sat = ",".join(str(j + 1) for j in status.saturated) or "-"
    return (f"t={t:4.1f} s  rate {status.rate_hz:5.0f} Hz  err {err:6.2f} mm  scales [{scales}]  "
            f"saturated joints [{sat}]  {status.status}")


def summarize(cfg: Any, rec: Recorder, cmds: list, statuses: list, *, duration: float,
              circle: Any, task: str, namespace: str, node_exit: float, node_rc: int | None,
              sim_counters: dict[str, int]) -> dict[str, Any]:
    """The demo's figures, JSON-ready."""
    t = np.array(rec.t)
    after = t >= circle.approach
    err = rec.errors()[after] if after.any() else rec.errors()
    qd = np.array([c.qdot for _, c in cmds]) if cmds else np.zeros((0, len(rec.v_max)))
    ratio = np.abs(qd) / rec.v_max if qd.size else np.zeros((1, len(rec.v_max)))
    q = np.array(rec.q) if rec.q else np.zeros((1, len(rec.v_max)))
    lo, hi = cfg.stack.lower_position_limits, cfg.stack.upper_position_limits
    margin = np.minimum(q - lo, hi - q).min(axis=0)
    last = statuses[-1][1] if statuses else None
    counters = last.counters if last is not None else {}
    arrivals = [a for a, _ in cmds]
    span = arrivals[-1] - arrivals[0] if len(arrivals) > 1 else 0.0
    saturated = [bool(s.saturated) for _, s in statuses]
    cycle = np.array([s.cycle_time_s for _, s in statuses]) if statuses else np.zeros(1)
    return {
        "config": cfg.file, "namespace": namespace, "method": cfg.method, "fallback": cfg.fallback,
        "duration_s": duration, "nominal_rate_hz": cfg.rate_hz, "commands": len(cmds),
        "rate_hz": (len(cmds) - 1) / span if span > 0 else 0.0,
        "deadline_misses": int(counters.get("deadline_misses", 0)),
        "skipped_cycles": int(counters.get("skipped_cycles", 0)),
        "stale_cycles": _stale_after_start(cmds),
        "cycle_time_p50_ms": float(np.percentile(cycle, 50) * 1e3),
        "cycle_time_p99_ms": float(np.percentile(cycle, 99) * 1e3),
        "fallbacks": int(counters.get("fallbacks", 0)),
        # why: the status detail of each cycle that used the fallback chain (most common first)
        "fallback_reasons": dict(Counter(s.detail for _, s in statuses
                                         if s.fallback).most_common(5)),
        "dropped_inputs": int(counters.get("state_dropped", 0) + counters.get("target_dropped", 0)),
        "task": task,
        "circle": {"center_m": list(circle.center), "radius_m": circle.radius,
                   "period_s": circle.period},
        "approach_s": circle.approach,
        "error_mean_mm": float(err.mean() * 1e3) if err.size else float("nan"),
        "error_p95_mm": float(np.percentile(err, 95) * 1e3) if err.size else float("nan"),
        "error_max_mm": float(err.max() * 1e3) if err.size else float("nan"),
        "max_velocity_ratio": float(ratio.max()),
        "max_velocity_joint": int(np.argmax(ratio.max(axis=0))),
        "saturated_fraction": float(np.mean(saturated)) if saturated else 0.0,
        "min_position_margin_rad": float(margin.min()),
        "min_margin_joint": int(np.argmin(margin)),
        "statuses": dict(Counter(c.status for _, c in cmds)),
        "node_exit_s": node_exit, "node_rc": node_rc, "sim": sim_counters,
    }


def _stale_after_start(cmds: list) -> int:
    """Count the commands with status ``stale_state`` after the first one computed from a state.

    The node runs stale until the simulator's first state arrives.
    """
    started = False
    count = 0
    for _, c in cmds:
        started = started or bool(c.state_stamp_ns)
        count += started and c.status == "stale_state"
    return count


def write_outputs(summary: dict[str, Any], rec: Recorder, cmds: list, statuses: list, cfg: Any,
                  out_dir: Path) -> list[str]:
    """Write ``summary.json`` and ``demo.png`` into ``out_dir``; returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    png = out_dir / "demo.png"
    plot(png, rec, cmds, statuses, cfg, summary)
    files = [str(out_dir / "summary.json"), str(png)]
    (out_dir / "summary.json").write_text(json.dumps({**summary, "files": files}, indent=2) + "\n")
    return files


def plot(path: Path, rec: Recorder, cmds: list, statuses: list, cfg: Any,
         summary: dict[str, Any]) -> None:
    """Task error, the path in the plane, and each joint velocity against its bounds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(rec.v_max)
    rows = 1 + (n + 1) // 2
    fig = plt.figure(figsize=(12, 2.2 * rows + 1.0))
    grid = fig.add_gridspec(rows, 2, hspace=0.6, wspace=0.25)
    fig.suptitle(f"redctl demo: {cfg.robot.name}, {summary['task']} tracking a circle near the "
                 f"joint limits ({cfg.method}, {cfg.rate_hz:.0f} Hz)", fontsize=12)
    t = np.array(rec.t)
    ax = fig.add_subplot(grid[0, 0])
    ax.plot(t, rec.errors() * 1e3, lw=1.0)
    ax.axvline(summary["approach_s"], color="grey", ls=":", lw=0.8)
    ax.set(title="task position error", xlabel="time [s]", ylabel="|p - p_target| [mm]")
    ax.grid(alpha=0.3)
    ax = fig.add_subplot(grid[0, 1])
    if rec.t:
        tgt, act = np.array(rec.target), np.array(rec.actual)
        ax.plot(tgt[:, 0], tgt[:, 1], color="0.6", lw=3.0, label="target")
        ax.plot(act[:, 0], act[:, 1], lw=1.0, label="end effector")
        ax.legend(fontsize=8, loc="best")
    ax.set(title="path seen from above", xlabel="x [m]", ylabel="y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    if cmds:
        t0 = cmds[0][0]
        tc = np.array([a - t0 for a, _ in cmds])
        qd = np.array([c.qdot for _, c in cmds])
    else:
        tc, qd = np.zeros(0), np.zeros((0, n))
    for j in range(n):
        ax = fig.add_subplot(grid[1 + j // 2, j % 2])
        ax.plot(tc, qd[:, j] if qd.size else [], lw=0.8)
        for sign in (-1, 1):
            ax.axhline(sign * rec.v_max[j], color="r", ls="--", lw=0.8)
        ax.set(title=f"joint {j + 1} velocity and its bounds", xlabel="time [s]", ylabel="[rad/s]")
        ax.grid(alpha=0.3)
    if n % 2:
        ax = fig.add_subplot(grid[rows - 1, 1])
        if statuses:
            ts = np.array([a for a, _ in statuses]) - (cmds[0][0] if cmds else 0.0)
            width = max(len(s.scales) for _, s in statuses) or 1
            sc = np.full((len(statuses), width), np.nan)  # stale cycles report no scales
            for i, (_, s) in enumerate(statuses):
                sc[i, : len(s.scales)] = s.scales
            for k in range(sc.shape[1]):
                ax.plot(ts, sc[:, k], lw=0.8, label=f"level {k + 1}")
            ax.legend(fontsize=8)
        ax.set(title="task scale factors", xlabel="time [s]", ylabel="scale [-]", ylim=(-0.05, 1.05))
        ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
