"""Stack.evaluate: rows, preallocation, mixed levels, the cycle box, gradient and weights."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.bounds import cycle_box
from controller.errors import InputError
from controller.robot import Robot
from controller.stack import EvaluatedStack, Stack
from tasks import FrameTask, ImplicitTask, JointRangeTask, PostureTask, TrigSumObjective
from tasks.base import Task


def planar(n: int = 3, link: float = 1.0, **limits) -> Robot:
    rows = [{"alpha": 0, "a": link, "d": 0, "mass": 1.0, "com": [-link / 2, 0, 0],
             "inertia": [0.01, 0.05, 0.05]} for _ in range(n)]
    return Robot.from_dh(rows, **limits)


def ex4_stack(robot: Robot) -> Stack:
    ee = FrameTask("ee", robot, axes=["x", "y"], gain=0.0, twist=[1.0, -math.sqrt(3)])
    circle = ImplicitTask("circle", robot, shape="circle", planar=True, frame="link2",
                          center=[0, 1.5, 0], radius_squared=0.75)
    h = TrigSumObjective("H", robot, terms=[{"joint": 2, "fn": "sin2"}, {"joint": 3, "fn": "sin2"}])
    return Stack(robot, [("primary", [ee]), ("aux", [circle])], [h], dt=0.01)


Q0 = np.array([math.pi / 2, math.pi / 3, -2 * math.pi / 3])


def test_levels_rows_match_the_tasks():
    robot = planar()
    stack = ex4_stack(robot)
    ev = stack.evaluate(Q0)
    assert isinstance(ev, EvaluatedStack)
    primary, aux = ev.levels
    assert primary.is_equality and aux.is_equality
    assert primary.name == "primary" and primary.A.shape == (2, 3) and aux.A.shape == (1, 3)
    # seed Ex. 4: J(q0) = [[-2, -1, -0.5], [0, 0, sqrt(3)/2]], J_a = (2.5981, 0.8660, 0)
    assert primary.A == pytest.approx(np.array([[-2, -1, -0.5], [0, 0, math.sqrt(3) / 2]]), abs=1e-12)
    assert primary.b == pytest.approx([1.0, -math.sqrt(3)])
    assert aux.A == pytest.approx(np.array([[1.5 * math.sqrt(3), math.sqrt(3) / 2, 0.0]]), abs=1e-12)
    assert aux.b == pytest.approx([0.0], abs=1e-12)
    # gradient of H = sin^2 q2 + sin^2 q3: (0, sin 2 q2, sin 2 q3)
    assert ev.gradient == pytest.approx([0.0, math.sin(2 * Q0[1]), math.sin(2 * Q0[2])])
    assert ev.weights is None
    assert ev.q == pytest.approx(Q0)
    assert stack.objective_value() == pytest.approx(math.sin(Q0[1]) ** 2 + math.sin(Q0[2]) ** 2)


def test_arrays_are_preallocated_and_copy_is_independent():
    stack = ex4_stack(planar())
    ev1 = stack.evaluate(Q0)
    A_id, lower_id = id(ev1.levels[0].A), id(ev1.levels[0].lower)
    kept = ev1.copy()
    ev2 = stack.evaluate(Q0 + 0.3)
    assert id(ev2.levels[0].A) == A_id and id(ev2.levels[0].lower) == lower_id
    assert ev2.levels[0] is ev1.levels[0]
    assert not np.allclose(kept.levels[0].A, ev2.levels[0].A)
    fresh = ex4_stack(planar()).evaluate(Q0)
    assert np.array_equal(kept.levels[0].A, fresh.levels[0].A)
    assert np.array_equal(kept.gradient, fresh.gradient)


@settings(derandomize=True, deadline=None, max_examples=40)
@given(st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6))
def test_evaluation_does_not_depend_on_history(values):
    q1, q2 = np.array(values[:3]), np.array(values[3:])
    stack = ex4_stack(planar())
    stack.evaluate(q1)
    ev = stack.evaluate(q2).copy()
    fresh = ex4_stack(planar()).evaluate(q2)
    for a, b in zip(ev.levels, fresh.levels):
        assert np.array_equal(a.A, b.A) and np.array_equal(a.lower, b.lower)
        assert np.array_equal(a.upper, b.upper)
    assert np.array_equal(ev.gradient, fresh.gradient)
    robot = planar()
    robot.update(q2)
    assert ev.levels[0].A == pytest.approx(robot.frame_jacobian("ee")[:2], abs=1e-12)


def test_mixed_level_is_one_inequality_level_with_equal_rows():
    robot = planar(velocity_limits=2.0)
    ee = FrameTask("ee", robot, axes=["x", "y"], gain=0.0, twist=[0.1, 0.2])
    rng = JointRangeTask("range", robot, lower=-1.0, upper=1.0, joints=[1])
    stack = Stack(robot, [("mixed", [ee, rng])], dt=0.01)
    (lev,) = stack.evaluate(np.zeros(3)).levels
    assert not lev.is_equality and lev.m == 3
    assert lev.lower[:2] == pytest.approx([0.1, 0.2]) and lev.upper[:2] == pytest.approx([0.1, 0.2])
    lo, up = rng.bounds(robot)
    assert lev.lower[2:] == pytest.approx(lo) and lev.upper[2:] == pytest.approx(up)
    assert lev.lower[2] < lev.upper[2]


def test_box_is_the_cycle_box_of_the_limits():
    robot = planar(velocity_limits=[1.0, 2.0, 3.0],
                   position_limits=[[-1.0, 1.0], [-2.0, 2.0], [-0.5, 0.5]])
    stack = Stack(robot, [("p", [PostureTask("p", robot)])], dt=0.1, acceleration_limits=5.0)
    q = np.array([0.95, 0.0, -0.45])
    qdot_prev = np.array([0.5, -1.0, 0.0])
    box = stack.evaluate(q, qdot_prev=qdot_prev).box
    ref = cycle_box(q, dt=0.1, q_min=robot.lower_position_limits, q_max=robot.upper_position_limits,
                    v_max=[1.0, 2.0, 3.0], a_max=5.0, qdot_prev=qdot_prev)
    assert box.lower == pytest.approx(ref.lower) and box.upper == pytest.approx(ref.upper)
    assert box.upper[0] == pytest.approx(0.5)  # (q_max - q)/dt
    # without acceleration limits only velocity and position rules act
    plain = Stack(robot, [("p", [PostureTask("p", robot)])], dt=0.1).evaluate(q).box
    assert plain.lower == pytest.approx([-1.0, -2.0, -0.5])
    assert plain.upper == pytest.approx([0.5, 2.0, 3.0])


def test_limit_overrides_and_position_margin():
    robot = planar(position_limits=[[-1.0, 1.0]] * 3)
    stack = Stack(robot, [("p", [PostureTask("p", robot)])], dt=0.5, velocity_limits=10.0,
                  position_limits=([-2.0] * 3, [2.0] * 3), position_margin=0.5)
    box = stack.evaluate(np.zeros(3)).box
    assert box.upper == pytest.approx([3.0] * 3)  # (2 - 0.5 - 0) / 0.5


def test_inertia_weights_each_cycle():
    robot = planar()
    task = FrameTask("ee", robot, axes=["x", "y"])
    stack = Stack(robot, [("ee", [task])], dt=0.01, weights="inertia")
    for q in (Q0, Q0 + 0.5):
        W = stack.evaluate(q).weights
        assert W == pytest.approx(robot.inertia(q))
    const = Stack(robot, [("ee", [FrameTask("e2", robot, axes=["x"])])], dt=0.01,
                  weights=[1.0, 2.0, 3.0])
    assert const.evaluate(Q0).weights == pytest.approx(np.diag([1.0, 2.0, 3.0]))


class _Broken(Task):
    """A task returning a NaN row or a Jacobian of the wrong shape."""

    def __init__(self, name, robot, *, nan=False, rows=1):
        super().__init__(name)
        self.nan, self.rows, self.n = nan, rows, robot.n

    @property
    def dim(self):
        return 1

    def error(self, robot):
        return np.array([math.nan if self.nan else 0.0])

    def jacobian(self, robot):
        return np.ones((self.rows, self.n))


def test_bad_task_output_is_named():
    robot = planar()
    stack = Stack(robot, [("bad", [_Broken("b", robot, nan=True)])], dt=0.01)
    with pytest.raises(InputError, match="'bad'"):
        stack.evaluate(Q0)
    stack = Stack(robot, [("bad", [_Broken("b", robot, rows=3)])], dt=0.01)
    with pytest.raises(InputError, match="'b' jacobian"):
        stack.evaluate(Q0)


def test_construction_errors():
    robot = planar()
    a = PostureTask("a", robot)
    with pytest.raises(InputError, match="unique task names"):
        Stack(robot, [("l1", [a]), ("l2", [PostureTask("a", robot)])], dt=0.01)
    with pytest.raises(InputError, match="unique level names"):
        Stack(robot, [("l", [a]), ("l", [PostureTask("b", robot)])], dt=0.01)
    with pytest.raises(InputError, match="at least one task"):
        Stack(robot, [("l", [])], dt=0.01)
    with pytest.raises(InputError, match="dt"):
        Stack(robot, [("l", [a])], dt=0.0)
    with pytest.raises(InputError, match="velocity_limits"):
        Stack(robot, [("l", [a])], dt=0.01, velocity_limits=[1.0, 2.0])
    with pytest.raises(InputError, match="weights"):
        Stack(robot, [("l", [a])], dt=0.01, weights="mass")
    with pytest.raises(InputError, match="positive definite"):
        Stack(robot, [("l", [a])], dt=0.01, weights=[1.0, -1.0, 1.0])
    with pytest.raises(InputError, match="q"):
        Stack(robot, [("l", [a])], dt=0.01).evaluate([0.0, 0.0])


def test_task_lookup():
    robot = planar()
    stack = ex4_stack(robot)
    assert stack.task("circle").name == "circle"
    assert stack.level_names == ["primary", "aux"]
    with pytest.raises(KeyError, match="circle"):
        stack.task("nope")
