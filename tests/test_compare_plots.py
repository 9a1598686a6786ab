"""PNG figures: written, non-empty, titled, axes labelled with units."""

import numpy as np
import pytest

from controller.compare import plots
from controller.compare.runner import PairResult


def _traj(label, scale=1.0):
    t = np.linspace(0.0, 1.0, 11)
    n = 3
    return PairResult(
        scenario="traj", kind="trajectory", file="x.yaml", label=label, method=label, row={},
        series={"t": t, "residuals": np.c_[0.1 * t, t], "scales": np.c_[np.full(11, scale), np.ones(11)],
                "tracking": np.c_[0.01 * t, 0.02 * t], "solve_time_us": np.linspace(10, 50, 11),
                "qdot_raw": np.outer(t, [1.0, -2.0, 0.5]), "qdot": np.outer(t, [1.0, -1.0, 0.5]),
                "lower": -np.ones((11, n)), "upper": np.ones((11, n))},
        level_names=["ee", "circle"], joint_names=["j1", "j2", "j3"])


@pytest.fixture
def captured(monkeypatch):
    figs = []
    original = plots._save

    def save(fig, path):
        figs.append([(ax.get_title(), ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes
                     if ax.get_visible()] + [("suptitle", fig._suptitle.get_text() if fig._suptitle else "", "")])
        return original(fig, path)

    monkeypatch.setattr(plots, "_save", save)
    return figs


def _check_png(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_trajectory_figures(tmp_path, captured):
    paths = plots.plot_scenario([_traj("pinv"), _traj("hqp", 0.8)], tmp_path)
    assert [p.name for p in paths] == ["traj_compute_time.png", "traj_task_error.png", "traj_scale.png",
                                       "traj_joint_velocities.png"]
    for p in paths:
        _check_png(p)
    labels = [lab for fig in captured for lab in fig]
    ylabels = {y for _, _, y in labels}
    assert {"solve time [us]", "task error [task units]", "scale [-]", "qdot [rad/s]"} <= ylabels
    assert "time [s]" in {x for _, x, _ in labels}
    titles = " ".join(t for t, _, _ in labels)
    assert "traj: method compute time" in titles and "level 2: circle" in titles
    assert "joint 2 (j2)" in titles


def test_oneshot_and_random_figures(tmp_path, captured):
    one = _traj("sns")
    one.kind, one.scenario = "oneshot", "one"
    one.series = {k: v[:1] for k, v in one.series.items()}
    rnd = _traj("hqp")
    rnd.kind, rnd.scenario = "random", "rnd"
    rnd.series = {"t": np.arange(5.0), "scales": np.linspace(0, 1, 5)[:, None],
                  "lp_scale": np.linspace(0, 1, 5), "solve_time_us": np.arange(1.0, 6.0)}
    paths = plots.plot_scenario([one], tmp_path) + plots.plot_scenario([rnd], tmp_path)
    assert [p.name for p in paths] == ["one_compute_time.png", "one_joint_velocities.png",
                                       "rnd_compute_time.png", "rnd_scale_vs_lp.png"]
    for p in paths:
        _check_png(p)
    labels = [lab for fig in captured for lab in fig]
    assert ("rnd: scale vs LP-optimal scale", "LP-optimal scale [-]", "method scale [-]") in labels


def test_nothing_to_plot(tmp_path):
    empty = _traj("x")
    empty.series = {}
    assert plots.plot_scenario([empty], tmp_path) == []
