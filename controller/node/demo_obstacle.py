"""``redctl demo --obstacle``: the distance to the obstacles over the run, against d_s.

The demo's node runs a configuration with a ``collision`` level (default
``config/demo_panda_obstacle.yaml``: the circle of the default demo with a sphere on it). This
module records, at the demo's pace, the smallest distance between the robot's bodies and the
obstacles (its own :class:`~controller.collision.CollisionScene` on a copy of the robot, built
from the same configuration: not the node's), and adds it to the summary and to a plot
``distance.png`` (distance over time, the safety distance as a line).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from controller.errors import InputError

#: the demo's configuration with an obstacle
OBSTACLE_CONFIG = Path(__file__).resolve().parents[2] / "config" / "demo_panda_obstacle.yaml"


def collision_task(stack: Any) -> Any:
    """The stack's first ``collision`` task (InputError when there is none)."""
    for task in stack.tasks.values():
        if type(task).__name__ == "CollisionTask":
            return task
    raise InputError("demo --obstacle", "a configuration with a collision task",
                     list(stack.tasks))


class DistanceRecorder:
    """Samples of (time [s], smallest robot-obstacle distance [m]).

    Args:
        cfg: the demo's loaded configuration (its robot has the collision scene).
    """

    def __init__(self, cfg: Any) -> None:
        self.robot = cfg.robot
        task = collision_task(cfg.stack)
        self.scene = task.scene
        self.safety_distance = task.safety_distance
        self.pairs = self.scene.select_pairs(self_collision=False)
        self.t: list[float] = []
        self.d: list[float] = []

    def sample(self, t: float, q: Any) -> None:
        """Record the distance at ``q`` [rad]."""
        self.robot.update(np.asarray(q, dtype=float))
        self.t.append(t)
        self.d.append(self.scene.min_distance(self.pairs))

    def summary(self) -> dict[str, Any]:
        """``min_distance_mm``, ``safety_distance_mm`` and the obstacles' names."""
        d = np.array(self.d) if self.d else np.array([np.nan])
        return {"min_distance_mm": float(np.nanmin(d) * 1e3) if np.isfinite(d).any()
                else float("nan"),
                "safety_distance_mm": self.safety_distance * 1e3,
                "obstacles": list(self.scene.obstacle_names)}

    def write(self, out_dir: Path) -> list[str]:
        """Write ``distance.png`` into ``out_dir``; returns its path."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / "distance.png"
        fig, ax = plt.subplots(figsize=(8, 3.2))
        ax.plot(self.t, np.array(self.d) * 1e3, lw=1.0, label="robot to obstacles")
        ax.axhline(self.safety_distance * 1e3, color="r", ls="--", lw=0.8,
                   label="safety distance d_s")
        ax.set(title="smallest distance between the robot and the obstacles",
               xlabel="time [s]", ylabel="distance [mm]")
        ax.legend(fontsize=8, loc="best")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return [str(path)]


def format_distance(summary: dict[str, Any]) -> str:
    """The summary line of the obstacle demo."""
    return (f"  obstacles {', '.join(summary['obstacles'])}: smallest distance "
            f"{summary['min_distance_mm']:.1f} mm (safety distance "
            f"{summary['safety_distance_mm']:.1f} mm)")
