"""The peer: the same Panda closed loop solved by pink (weighted differential IK, pin-pink).

pink poses one weighted QP per cycle in the configuration step ``dq = v dt``:
``min sum_tasks cost * ||J dq + alpha e||^2`` under its configuration and velocity limits.
The problem mirrors :func:`controller.bench.cases.panda_problem`:

* ``levels=1``: a FrameTask on the TCP (position and orientation cost 1) plus a PostureTask
  (cost 1e-3) toward mid-range - the counterpart of redctl's 6-D pose level + mid-range
  objective;
* ``levels=3``: the TCP FrameTask (cost 1), the elbow (``panda_link4``) position (cost 0.1,
  no orientation) and the posture toward q0 (cost 1e-3), *weighted*, not prioritised.

Gains: pink's task gain ``alpha`` is the fraction of the error removed per step, so
``alpha = gain * dt`` gives the same continuous gain [1/s] as redctl's tasks. Limits:
``ConfigurationLimit`` and ``VelocityLimit`` from the model (the URDF's, as redctl's box).

One timed cycle = ``FrameTask.set_target`` (a prebuilt SE3 of the circle) + ``solve_ik``
(QP build + solve; pink's default safety check of the configuration included) +
``Configuration.integrate_inplace`` (``pinocchio.integrate`` and ``update``: FK + Jacobians).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from controller.bench.cases import DT, PANDA_Q0, PERIOD, POINT_GAIN, POSE_GAIN, POSTURE_GAIN, RADIUS
from controller.bench.loop import Circle
from controller.errors import InputError, UnknownNameError
from controller.robot import Robot

#: pink task costs: hand pose, elbow position, posture
HAND_COST, ELBOW_COST, POSTURE_COST = 1.0, 0.1, 1e-3
#: QP solvers pink is benchmarked with (through qpsolvers)
PINK_SOLVERS = ("daqp", "proxqp")


def pink_available() -> str | None:
    """None when pink can run, else the reason (missing package or QP solver)."""
    try:
        import pink  # noqa: F401
        import qpsolvers
    except ImportError as exc:
        return f"pink not installed ({exc.name})"
    missing = [s for s in PINK_SOLVERS if s not in qpsolvers.available_solvers]
    return f"qpsolvers lacks {missing}" if missing else None


class PinkLoop:
    """pink's closed loop on the Panda tracking the circle of the redctl benchmark.

    Args:
        levels: 1 (pose + posture regularisation) or 3 (pose, elbow, posture; weighted).
        solver: qpsolvers name passed to ``pink.solve_ik`` (``"daqp"``, ``"proxqp"``, ...).
    """

    def __init__(self, *, levels: int, solver: str) -> None:
        import pinocchio as pin
        import qpsolvers
        from pink import Configuration
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask


        if levels not in (1, 3):
            raise InputError("pink levels", "1 or 3", levels)
        if solver not in qpsolvers.available_solvers:
            raise UnknownNameError("qpsolvers solver", solver, qpsolvers.available_solvers)
        robot = Robot.from_example_robot_data("panda")
        model = robot.model
        self.frame = robot.default_frame
        self.solver = solver
        self.dt = DT
        self.configuration = Configuration(model, model.createData(), PANDA_Q0.copy())
        start = self.configuration.get_transform_frame_to_world(self.frame)
        self.hand = FrameTask(self.frame, position_cost=HAND_COST, orientation_cost=HAND_COST,
                              gain=POSE_GAIN * DT)
        self.hand.set_target(start)
        posture = PostureTask(cost=POSTURE_COST, gain=POSTURE_GAIN * DT)
        self.tasks: list[Any] = [self.hand, posture]
        if levels == 1:
            mid = 0.5 * (robot.lower_position_limits + robot.upper_position_limits)
            posture.set_target(mid)
        else:
            posture.set_target(PANDA_Q0.copy())
            elbow = FrameTask("panda_link4", position_cost=ELBOW_COST, orientation_cost=0.0,
                              gain=POINT_GAIN * DT)
            elbow.set_target(self.configuration.get_transform_frame_to_world("panda_link4"))
            self.tasks.insert(1, elbow)
        self.limits = [ConfigurationLimit(model), VelocityLimit(model)]
        positions, _ = Circle.through(start.translation, radius=RADIUS, period=PERIOD).sample(DT)
        rotation = start.rotation.copy()
        self._targets = [pin.SE3(rotation, p) for p in positions]
        self._k = 0
        self._vmax = robot.velocity_limits.copy()
        self.statuses: Counter[str] = Counter()
        self.max_error = 0.0
        self.max_velocity_excess = 0.0
        self._p_eval = start.translation.copy()  # TCP position the next solve is evaluated at

    def cycle(self) -> np.ndarray:
        """Set the target, solve_ik, integrate (FK + Jacobians); returns the velocity [rad/s]."""
        from pink import solve_ik

        k = self._k
        self._k = k + 1 if k + 1 < len(self._targets) else 0
        self.hand.set_target(self._targets[k])
        velocity = solve_ik(self.configuration, self.tasks, self.dt, solver=self.solver,
                            limits=self.limits)
        self.configuration.integrate_inplace(velocity, self.dt)
        return velocity

    def observe(self, velocity: np.ndarray) -> None:
        """Track the TCP error [m] and how far the velocity exceeds the limits [rad/s].

        The error is taken at the configuration each solve was evaluated at, as the redctl
        loop does.
        """
        k = self._k - 1 if self._k > 0 else len(self._targets) - 1
        err = float(np.linalg.norm(self._targets[k].translation - self._p_eval))
        self.max_error = max(self.max_error, err)
        self._p_eval = self.configuration.get_transform_frame_to_world(self.frame).translation.copy()
        excess = float(np.max(np.abs(velocity) - self._vmax))
        self.max_velocity_excess = max(self.max_velocity_excess, excess)
        self.statuses["ok" if np.isfinite(velocity).all() else "non_finite"] += 1

    def reset_stats(self) -> None:
        """Forget what was observed (after the warm-up)."""
        self.statuses.clear()
        self.max_error = 0.0
        self.max_velocity_excess = 0.0

    def summary(self) -> dict[str, Any]:
        """Statuses, largest TCP error [m] and largest velocity-limit excess [rad/s]."""
        return {"statuses": dict(self.statuses), "fallbacks": 0,
                "max_tracking_error_m": self.max_error,
                "max_velocity_excess": max(0.0, self.max_velocity_excess)}
