"""The redctl closed loop the benchmarks time, and the moving target it tracks.

One cycle (:meth:`RedctlLoop.cycle`): the tracked task gets this cycle's target (position and
feedforward twist), ``Controller.step(q, qdot_prev=...)`` evaluates the stack (one FK +
Jacobians pass, every task, the cycle box), solves and guards, and ``q`` is integrated with the
commanded ``qdot`` over ``dt`` (every joint is 1-DoF revolute / prismatic, so
``q += qdot * dt`` is exact). Nothing else: statistics are gathered in :meth:`observe`, outside
the timed region.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Circle:
    """A point moving on a circle in a world plane, sampled every ``dt`` over one period.

    Attributes:
        center: (3,) circle centre [m, world].
        radius: [m].
        period: time of one turn [s].
        axes: the two world axes (0 = x, 1 = y, 2 = z) spanning the plane.
        phase: start angle [rad].
    """

    center: np.ndarray
    radius: float
    period: float
    axes: tuple[int, int] = (0, 1)
    phase: float = 0.0

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(positions (K, 3) [m], velocities (K, 3) [m/s]) at t = 0, dt, ..., one period.

        The samples are periodic, so a loop may wrap around (index modulo K).
        """
        count = max(1, round(self.period / dt))
        omega = 2.0 * math.pi / self.period
        angle = self.phase + omega * dt * np.arange(count)
        pos = np.tile(np.asarray(self.center, dtype=float), (count, 1))
        vel = np.zeros((count, 3))
        i, j = self.axes
        pos[:, i] += self.radius * np.cos(angle)
        pos[:, j] += self.radius * np.sin(angle)
        vel[:, i] = -self.radius * omega * np.sin(angle)
        vel[:, j] = self.radius * omega * np.cos(angle)
        return pos, vel

    @classmethod
    def through(cls, start: np.ndarray, *, radius: float, period: float,
                axes: tuple[int, int] = (0, 1)) -> Circle:
        """The circle that starts (t = 0) at ``start`` [m], of ``radius`` [m] and ``period`` [s].

        It turns around a centre at ``-radius`` along the first of ``axes``.
        """
        center = np.asarray(start, dtype=float).copy()
        center[axes[0]] -= radius
        return cls(center=center, radius=float(radius), period=float(period), axes=axes)


class RedctlLoop:
    """``Controller.step`` on a closed loop tracking a moving target.

    Args:
        controller: a :class:`controller.runtime.Controller`.
        task: name of the task whose target moves (a frame or point task).
        positions: (K, 3) target positions [m, world], one per cycle (wrapped).
        velocities: (K, dim) feedforward per cycle, in the task's target field ``feedforward``
            (``twist`` of a frame task, ``velocity`` of a point task), or None.
        q0: (n,) start configuration [rad or m].
        feedforward: name of the task's feedforward target field.
    """

    def __init__(self, controller: Any, task: str, positions: np.ndarray,
                 velocities: np.ndarray | None, q0: np.ndarray, *,
                 feedforward: str = "twist") -> None:
        self.controller = controller
        self.task = controller.stack.task(task)
        self.dt = float(controller.dt)
        self.q = np.array(q0, dtype=float)
        self.qdot = np.zeros_like(self.q)
        self._dq = np.zeros_like(self.q)
        self._targets = [{"position": p} if velocities is None
                         else {"position": p, feedforward: v}
                         for p, v in zip(positions, velocities if velocities is not None
                                         else positions)]
        self._k = 0
        self._count = len(self._targets)
        self._frame = getattr(self.task, "frame", None)
        self.statuses: Counter[str] = Counter()
        self.fallbacks = 0
        self.max_error = 0.0

    def cycle(self) -> Any:
        """One full control cycle; returns the guarded Solution."""
        k = self._k
        self._k = k + 1 if k + 1 < self._count else 0
        self.task.set_target(**self._targets[k])
        sol = self.controller.step(self.q, qdot_prev=self.qdot)
        qdot = sol.qdot
        np.multiply(qdot, self.dt, out=self._dq)
        self.q += self._dq
        self.qdot = qdot
        return sol

    def observe(self, sol: Any) -> None:
        """Count statuses and fallbacks; track the position error of the evaluated cycle [m].

        The error is that of the tracked frame's origin at the configuration the cycle was
        evaluated at.
        """
        self.statuses[sol.status] += 1
        if sol.info.get("fallback") is not None:
            self.fallbacks += 1
        target = self.task.target_position
        if target is not None and self._frame is not None:
            _, p = self.controller.robot.frame_placement(self._frame)
            self.max_error = max(self.max_error, float(np.linalg.norm(target - p)))

    def reset_stats(self) -> None:
        """Forget what was observed (the harness calls it after the warm-up)."""
        self.statuses.clear()
        self.fallbacks = 0
        self.max_error = 0.0

    def summary(self) -> dict[str, Any]:
        """Statuses, fallback count and the largest tracking error [m] seen."""
        return {"statuses": dict(self.statuses), "fallbacks": self.fallbacks,
                "max_tracking_error_m": self.max_error}
