"""Benchmark problems and the cases of ``redctl bench``.

Problems (each built fresh per case: tasks keep state):

* :func:`panda_problem` - Franka Panda (7 DoF, fingers locked), 1 kHz, the TCP tracks a circle
  (radius 5 cm, period 2 s, in the world x-y plane) at a fixed orientation.
  ``levels=1``: the 6-D hand pose, a mid-range objective (posture regularisation) and the box;
  ``levels=3``: hand pose, elbow (``panda_link4``) position held, posture held at q0.
* :func:`planar_problem` - a planar nR chain from a DH table (total length 1 m, 2 rad/s),
  curled on an arc of 0.8 pi rad, 1 kHz; level 1 tracks the tip (x, y) on a circle of radius
  2 cm (period 2 s); the lower levels hold points of the inner chain (ends of links n/2, n/3,
  n/6, x and y) and the posture (see :data:`PLANAR_LEVELS`), so the outer half always moves
  the tip and the loop stays well conditioned.

Benches (tables): ``panda_pose``, ``panda_3level`` (every method), ``hqp_backends`` (hqp on
the 3-level Panda with a tight box, |qdot| <= 0.3 rad/s, every installed QP backend), ``scaling_n`` (planar n = 7, 20, 50, 100, 3
levels), ``scaling_n_box`` (the same chains with |qdot| <= 0.05 rad/s, hqp), ``scaling_levels`` (planar n = 20, 1 to 5 levels); ``peer_pink`` lives in
:mod:`controller.bench.peer_pink`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from controller.bench.harness import RowKey
from controller.bench.loop import Circle, RedctlLoop
from controller.errors import InputError
from controller.methods import LevelsTaken, method_class, method_names
from controller.qp import DEFAULT_BACKEND, installed_backends
from controller.robot import Robot
from controller.runtime import Controller
from controller.stack import Stack
from tasks import FrameTask, MidRangeObjective, PointTask, PostureTask

#: control period of every problem [s]
DT = 1e-3
#: Panda start configuration [rad] (the one of config/panda.yaml)
PANDA_Q0 = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
#: the moving target: circle radius [m] (Panda, planar chains) and period [s]
RADIUS, PLANAR_RADIUS, PERIOD = 0.05, 0.02, 2.0
#: task gains [1/s] and the weight of the mid-range objective
POSE_GAIN, POINT_GAIN, POSTURE_GAIN, MID_RANGE_WEIGHT = 50.0, 10.0, 1.0, 0.1
#: Panda joint velocity limit of the box-active case [rad/s]
TIGHT_VELOCITY = 0.3
#: the planar chains' tight joint velocity bound [rad/s] (case ``scaling_n_box``): the box is
#: active while the tip follows its circle
PLANAR_TIGHT_VELOCITY = 0.05
#: planar chains: joint velocity limit [rad/s], position limit [rad]
PLANAR_VMAX, PLANAR_QMAX = 2.0, 2.8
#: planar stacks by number of levels: what each level holds, after the tip
PLANAR_LEVELS: dict[int, tuple[str, ...]] = {
    1: ("tip",),
    2: ("tip", "posture"),
    3: ("tip", "half", "posture"),
    4: ("tip", "half", "third", "posture"),
    5: ("tip", "half", "third", "sixth", "posture"),
}
#: the held points of the planar stacks: level name -> fraction of the chain (link n * f)
PLANAR_HOLDS = {"half": 1 / 2, "third": 1 / 3, "sixth": 1 / 6}
#: methods of the scaling benches (the two strict-priority methods under a hard box)
SCALING_METHODS = ("hqp", "sns")
SCALING_N = (7, 20, 50, 100)
SCALING_LEVELS_N = 20


@dataclass
class Problem:
    """A closed-loop tracking problem, ready to be turned into a :class:`RedctlLoop`.

    Attributes:
        name: case name (``"panda_3level"``, ``"planar_n20_L3"``).
        stack: the :class:`controller.stack.Stack`.
        q0: (n,) start configuration [rad].
        tracked: name of the task whose target moves.
        positions: (K, 3) target positions [m, world]; ``feedforward`` (K, dim) twists.
        levels: number of priority levels.
    """

    name: str
    stack: Any
    q0: np.ndarray
    tracked: str
    positions: np.ndarray
    feedforward: np.ndarray
    levels: int

    @property
    def n(self) -> int:
        """Number of joints of the stack's robot."""
        return int(self.stack.n)

    def loop(self, method: str, options: dict[str, Any] | None = None) -> RedctlLoop:
        """A closed loop running ``method`` (with ``options``) through ``Controller.step``."""
        controller = Controller(self.stack, method, options=options or {})
        return RedctlLoop(controller, self.tracked, self.positions, self.feedforward, self.q0)


def _pose_task(robot: Any, name: str, frame: str, axes: tuple[str, ...]) -> Any:

    rot, pos = robot.frame_placement(frame)
    quat = pin.Quaternion(rot).coeffs()  # [x, y, z, w]
    return FrameTask(name, robot, frame=frame, axes=axes, gain=POSE_GAIN,
                     target_position=pos, target_orientation=quat)


def _hold_point(robot: Any, name: str, frame: str, axes: tuple[str, ...]) -> Any:

    return PointTask(name, robot, frame=frame, axes=axes, gain=POINT_GAIN,
                     target_position=robot.point_position(frame))


def _circle(robot: Any, frame: str, axes_rows: np.ndarray, radius: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """Target positions (K, 3) [m] and feedforward of a circle through the frame's position.

    The circle has ``radius`` [m] and passes through the frame's current position; the
    feedforward (K, len(axes_rows)) [m/s, rad/s] rows follow the frame task's axes.
    """
    _, start = robot.frame_placement(frame)
    pos, vel = Circle.through(start, radius=radius, period=PERIOD).sample(DT)
    twist = np.zeros((pos.shape[0], 6))
    twist[:, :3] = vel
    return pos, twist[:, axes_rows]


def panda_problem(levels: int, *, velocity_limit: float | None = None) -> Problem:
    """The Panda tracking problem with 1 level (+ mid-range objective) or 3 levels.

    ``velocity_limit`` [rad/s] replaces the URDF's joint velocity limits (2.2-2.6 rad/s, never
    reached on the circle): with :data:`TIGHT_VELOCITY` the box is active in about 90 % of the
    cycles (case ``panda_3level_box``), so hqp solves QPs instead of its closed-form shortcut.
    """
    if levels not in (1, 3):
        raise InputError("panda_problem levels", "1 or 3", levels)
    robot = Robot.from_example_robot_data("panda")
    robot.update(PANDA_Q0)
    frame = robot.default_frame
    hand = _pose_task(robot, "hand", frame, ("x", "y", "z", "rx", "ry", "rz"))
    stack_levels: list[tuple[str, list[Any]]] = [("hand", [hand])]
    objectives: list[Any] = []
    if levels == 1:
        objectives.append(MidRangeObjective("mid_range", robot, weight=MID_RANGE_WEIGHT))
    else:
        stack_levels.append(("elbow", [_hold_point(robot, "elbow", "panda_link4", ("x", "y", "z"))]))
        stack_levels.append(("posture", [PostureTask("posture", robot, target=PANDA_Q0,
                                                     gain=POSTURE_GAIN)]))
    stack = Stack(robot, stack_levels, objectives, dt=DT, velocity_limits=velocity_limit)
    pos, ff = _circle(robot, frame, np.arange(6), RADIUS)
    name = "panda_pose" if levels == 1 else "panda_3level"
    if velocity_limit is not None:
        name += "_box"
    return Problem(name, stack, PANDA_Q0.copy(), "hand", pos, ff, levels)


def planar_robot(n: int) -> Any:
    """A planar nR chain from a DH table: links of 1/n m, |qdot| <= 2 rad/s, |q| <= 2.8 rad."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise InputError("planar chain n", "an integer >= 2", repr(n))
    table = [{"alpha": 0.0, "a": 1.0 / n, "d": 0.0} for _ in range(n)]
    return Robot.from_dh(table, name=f"planar{n}r", velocity_limits=PLANAR_VMAX,
                         position_limits=[[-PLANAR_QMAX, PLANAR_QMAX]] * n)


def planar_q0(n: int) -> np.ndarray:
    """Start configuration [rad]: the chain curled on an arc of 0.8 pi rad.

    That is well away from the outstretched singularity.
    """
    return np.full(n, 0.8 * math.pi / n)


def planar_problem(n: int, levels: int, *, velocity_limit: float | None = None) -> Problem:
    """The planar tracking problem with ``n`` joints and 1 to 5 levels (:data:`PLANAR_LEVELS`).

    ``velocity_limit`` [rad/s] replaces the chain's 2 rad/s (:data:`PLANAR_TIGHT_VELOCITY`:
    the box is active, case ``planar_n<n>_L<levels>_box``).
    """
    if levels not in PLANAR_LEVELS:
        raise InputError("planar_problem levels", f"one of {sorted(PLANAR_LEVELS)}", levels)
    robot = planar_robot(n)
    q0 = planar_q0(n)
    robot.update(q0)
    links = {name: max(1, int(n * f)) for name, f in PLANAR_HOLDS.items()}
    stack_levels: list[tuple[str, list[Any]]] = []
    for what in PLANAR_LEVELS[levels]:
        if what == "tip":
            task = _pose_task(robot, "tip", "ee", ("x", "y"))
        elif what == "posture":
            task = PostureTask("posture", robot, target=q0, gain=POSTURE_GAIN)
        else:
            task = _hold_point(robot, what, f"link{links[what]}", ("x", "y"))
        stack_levels.append((what, [task]))
    stack = Stack(robot, stack_levels, dt=DT, velocity_limits=velocity_limit)
    pos, ff = _circle(robot, "ee", np.array([0, 1]), PLANAR_RADIUS)
    name = f"planar_n{n}_L{levels}" + ("_box" if velocity_limit is not None else "")
    return Problem(name, stack, q0, "tip", pos, ff, levels)


@dataclass
class Case(RowKey):
    """One row to measure: its key, a problem builder, a method's options.

    ``build`` returns a fresh :class:`Problem`; ``note`` is printed in the table.
    """

    build: Callable[[], Problem]
    options: dict[str, Any] = field(default_factory=dict)
    note: str = ""


def not_applicable(method: str, levels: int) -> str | None:
    """Why ``method`` cannot run a stack of ``levels`` levels, or None."""
    if method_class(method).levels is LevelsTaken.PRIMARY and levels > 1:
        return "takes one level (the primary) plus the objective gradient"
    return None


def method_note(method: str, levels: int) -> str:
    """What a reader must know about a row (how the method treats the levels)."""
    if method in ("pinv", "augmented") and levels > 1:
        return "levels stacked, no priorities"
    if method in ("pinv", "task_priority"):
        return "box not enforced (guard)"
    return ""


def _default_backend() -> str:

    return DEFAULT_BACKEND


def _method_cases(bench: str, methods: tuple[str, ...], builder: Callable[[], Problem], *,
                  name: str, n: int, levels: int) -> list[Case]:
    out = []
    for m in methods:
        backend = _default_backend() if m == "hqp" else None
        out.append(Case(bench, name, m, backend, n, levels, builder, note=method_note(m, levels)))
    return out


def bench_cases(bench: str) -> list[Case]:
    """The cases of one redctl bench (see the module docstring)."""
    if bench == "panda_pose":
        return _method_cases(bench, tuple(method_names()), lambda: panda_problem(1),
                             name="panda_pose", n=7, levels=1)
    if bench == "panda_3level":
        return _method_cases(bench, tuple(method_names()), lambda: panda_problem(3),
                             name="panda_3level", n=7, levels=3)
    if bench == "hqp_backends":  # the compiled cascade, then the reference with each backend
        box = lambda: panda_problem(3, velocity_limit=TIGHT_VELOCITY)
        note = f"|qdot| <= {TIGHT_VELOCITY} rad/s"
        return [Case(bench, "panda_3level_box", "hqp", b, 7, 3, box, options={"backend": b},
                     note=note) for b in installed_backends()] + [
            Case(bench, "panda_3level_box_ref", "hqp", b, 7, 3, box,
                 options={"backend": b, "kernel": False}, note=note + ", kernel=False")
            for b in installed_backends()]
    if bench == "scaling_n_box":
        return [Case(bench, f"planar_n{n}_L3_box", "hqp", _default_backend(), n, 3,
                     lambda n=n: planar_problem(n, 3, velocity_limit=PLANAR_TIGHT_VELOCITY),
                     note=f"|qdot| <= {PLANAR_TIGHT_VELOCITY} rad/s") for n in SCALING_N]
    if bench == "scaling_n":
        return [c for n in SCALING_N for c in _method_cases(
            bench, SCALING_METHODS, lambda n=n: planar_problem(n, 3), name=f"planar_n{n}_L3",
            n=n, levels=3)]
    if bench == "scaling_levels":
        n = SCALING_LEVELS_N
        return [c for L in sorted(PLANAR_LEVELS) for c in _method_cases(
            bench, SCALING_METHODS, lambda L=L: planar_problem(n, L), name=f"planar_n{n}_L{L}",
            n=n, levels=L)]
    raise InputError("bench", f"one of {REDCTL_BENCHES}", bench)


#: the redctl benches, in the order ``redctl bench`` runs them
REDCTL_BENCHES = ("panda_pose", "panda_3level", "hqp_backends", "scaling_n", "scaling_n_box",
                  "scaling_levels")
