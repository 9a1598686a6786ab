"""PNG figures of a comparison (matplotlib, Agg backend, no display needed).

Per scenario, from the results of all its methods:

* trajectory: ``<scenario>_task_error.png`` (task error per level over time),
  ``<scenario>_scale.png`` (scale factor per level over time), ``<scenario>_joint_velocities.png``
  (raw method output per joint against the cycle's box), ``<scenario>_compute_time.png``;
* oneshot: ``<scenario>_joint_velocities.png`` (bars against the box),
  ``<scenario>_compute_time.png``;
* random: ``<scenario>_compute_time.png`` and ``<scenario>_scale_vs_lp.png`` (each method's
  scale against the LP-optimal scale).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def _grid(count: int) -> tuple[int, int]:
    cols = 1 if count <= 3 else 2
    return int(np.ceil(count / cols)), cols


def plot_compute_time(results: Sequence[Any], path: Path, *, title: str) -> Path:
    """Box plot of solve times per method [us] (log scale), whiskers at the 1st/99th percentile."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(results) + 2), 4.0))
    data = [np.asarray(r.series.get("solve_time_us", []), float) for r in results]
    data = [d[np.isfinite(d) & (d > 0)] if d.size else np.array([np.nan]) for d in data]
    ax.boxplot([d if d.size else np.array([np.nan]) for d in data], whis=(1, 99), showfliers=True,
               flierprops={"markersize": 2})
    ax.set_xticks(range(1, len(results) + 1), [r.label for r in results], rotation=20)
    ax.set_yscale("log")
    ax.set_ylabel("solve time [us]")
    ax.set_title(title)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    return _save(fig, path)


def plot_levels_over_time(results: Sequence[Any], path: Path, *, key: str, ylabel: str,
                          title: str) -> Path:
    """One subplot per level: ``series[key][:, level]`` against time, one line per method."""
    plt = _pyplot()
    names = results[0].level_names
    fig, axes = plt.subplots(len(names), 1, figsize=(7.5, 2.6 * len(names) + 0.6), squeeze=False,
                             sharex=True)
    for k, name in enumerate(names):
        ax = axes[k, 0]
        for r in results:
            s = r.series
            if key in s and s[key].ndim == 2 and s[key].shape[1] > k:
                ax.plot(s["t"], s[key][:, k], label=r.label, lw=1.2)
        ax.set_ylabel(ylabel)
        ax.set_title(f"level {k + 1}: {name}", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.suptitle(title)
    return _save(fig, path)


def plot_joint_velocities(results: Sequence[Any], path: Path, *, title: str) -> Path:
    """Trajectory: per joint, each method's raw qdot [rad/s] with its box (dashed)."""
    plt = _pyplot()
    usable = [r for r in results if "qdot_raw" in r.series]
    n = usable[0].series["qdot_raw"].shape[1]
    rows, cols = _grid(n)
    fig, axes = plt.subplots(rows, cols, figsize=(6.0 * cols, 2.2 * rows + 0.8), squeeze=False,
                             sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    joint_names = usable[0].joint_names or [f"q{i + 1}" for i in range(n)]
    for i in range(n):
        ax = axes[i // cols, i % cols]
        for j, r in enumerate(usable):
            s, col = r.series, colors[j % len(colors)]
            ax.plot(s["t"], s["qdot_raw"][:, i], color=col, lw=1.1, label=r.label)
            for side in ("lower", "upper"):
                ax.plot(s["t"], s[side][:, i], color=col, lw=0.8, ls="--", alpha=0.7)
        ax.set_title(f"joint {i + 1} ({joint_names[i]})", fontsize=9)
        ax.set_ylabel("qdot [rad/s]")
        ax.grid(True, alpha=0.3)
    for i in range(n, rows * cols):
        axes[i // cols, i % cols].set_visible(False)
    for c in range(cols):
        axes[-1, c].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(title + "\n(solid: raw method output; dashed: the cycle's box)", fontsize=10)
    return _save(fig, path)


def plot_oneshot_velocities(results: Sequence[Any], path: Path, *, title: str) -> Path:
    """One-shot: grouped bars of each method's qdot per joint [rad/s], the box as black ticks."""
    plt = _pyplot()
    usable = [r for r in results if "qdot_raw" in r.series and np.all(np.isfinite(r.series["qdot_raw"][0]))]
    if not usable:
        usable = results[:1]
    n = usable[0].series["qdot_raw"].shape[1]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * n + 3), 4.0))
    width = 0.8 / max(1, len(usable))
    x = np.arange(n)
    for j, r in enumerate(usable):
        ax.bar(x + (j - (len(usable) - 1) / 2) * width, r.series["qdot_raw"][0], width, label=r.label)
    lo, hi = usable[0].series["lower"][0], usable[0].series["upper"][0]
    for i in range(n):
        for b in (lo[i], hi[i]):
            if np.isfinite(b):
                ax.hlines(b, i - 0.45, i + 0.45, colors="k", lw=1.6)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xticks(x, usable[0].joint_names or [f"q{i + 1}" for i in range(n)])
    ax.set_ylabel("qdot [rad/s]")
    ax.set_title(title + " (black: joint-velocity bounds)")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    return _save(fig, path)


def plot_scale_vs_lp(results: Sequence[Any], path: Path, *, title: str) -> Path:
    """Random suite: each method's scale against the LP-optimal scale (on the diagonal = optimal)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    for r in results:
        s = r.series
        if "lp_scale" in s:
            ax.scatter(s["lp_scale"], s["scales"][:, 0], s=8, alpha=0.6, label=r.label)
    ax.plot([0, 1], [0, 1], color="k", lw=0.8)
    ax.set_xlabel("LP-optimal scale [-]")
    ax.set_ylabel("method scale [-]")
    ax.set_xlim(-0.05, 1.05)
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def plot_scenario(results: Sequence[Any], out_dir: str | Path) -> list[Path]:
    """Every figure of one scenario's results (same scenario, one entry per method)."""
    ok = [r for r in results if r.series and r.series.get("t") is not None and len(r.series["t"])]
    if not ok:
        return []
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name, kind = ok[0].scenario, ok[0].kind
    paths = [plot_compute_time(ok, out / f"{name}_compute_time.png",
                               title=f"{name}: method compute time")]
    if kind == "trajectory":
        has_track = all("tracking" in r.series for r in ok)
        paths.append(plot_levels_over_time(
            ok, out / f"{name}_task_error.png", key="tracking" if has_track else "residuals",
            ylabel="task error [task units]" if has_track else "residual [task units/s]",
            title=f"{name}: task error per level"))
        paths.append(plot_levels_over_time(ok, out / f"{name}_scale.png", key="scales",
                                           ylabel="scale [-]", title=f"{name}: task scale factor"))
        if any("qdot_raw" in r.series for r in ok):
            paths.append(plot_joint_velocities(ok, out / f"{name}_joint_velocities.png",
                                               title=f"{name}: joint velocities"))
    elif kind == "oneshot" and "qdot_raw" in ok[0].series:
        paths.append(plot_oneshot_velocities(ok, out / f"{name}_joint_velocities.png",
                                             title=f"{name}: joint velocities"))
    elif kind == "random":
        paths.append(plot_scale_vs_lp(ok, out / f"{name}_scale_vs_lp.png",
                                      title=f"{name}: scale vs LP-optimal scale"))
    return paths
