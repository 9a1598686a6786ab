"""The hot-path shortcuts give the same results as the plain, validating paths.

Covers: ``Task.fill`` (rows written in place) against ``jacobian`` / ``bounds``;
``Stack.evaluate`` (shared buffers, ``Level._trusted``, reused Level objects, one finiteness
reduction) against levels rebuilt from scratch with the public constructors;
``Controller.step`` (guard reusing the box violation) against the plain method call on copied
levels; ``Box.violation`` against its defining formula; ``Robot.stamp`` keyed caches.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.bounds import cycle_box
from controller.errors import InputError
from controller.methods.hqp import hqp
from controller.problem import Box, Level
from controller.robot import Robot
from controller.runtime import Controller
from controller.stack import Stack
from tasks import FrameTask, JointRangeTask, MidRangeObjective, PointTask, PostureTask

DT = 0.001
Q_PANDA = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8])


@pytest.fixture(scope="module")
def panda() -> Robot:
    robot = Robot.from_example_robot_data("panda")
    robot.update(Q_PANDA)
    return robot


def _task_pairs(robot: Robot) -> list[tuple[object, object]]:
    """Two identical instances of each task variant (latching mutates a task's state)."""
    _, p_hand = robot.frame_placement(robot.default_frame)
    _, p_elbow = robot.frame_placement("panda_link4")
    quat = [0.2, -0.1, 0.9, 0.3]
    makers = [
        lambda: FrameTask("pose", robot, gain=3.0, target_position=p_hand + 0.02,
                          target_orientation=quat, twist=[0.1, 0, 0, 0, 0.2, 0]),
        lambda: FrameTask("sub", robot, axes=("rz", "x", "ry"), gain=2.0,
                          target_position=p_hand, twist=[0.1, -0.2, 0.3]),
        lambda: FrameTask("twist_only", robot, axes=("x", "y", "z"), twist=[0.1, 0.0, -0.1]),
        lambda: PointTask("elbow", robot, frame="panda_link4", gain=5.0,
                          target_position=p_elbow + 0.01),
        lambda: PointTask("off", robot, frame="panda_link6", offset=[0.05, 0.0, 0.1],
                          axes=("z", "x"), gain=2.0, target_position=[0.3, 0.1, 0.5],
                          velocity=[0.1, 0.2]),
        lambda: PointTask("vel_only", robot, frame="panda_link5", velocity=[0.0, 0.1, 0.0]),
        lambda: PostureTask("posture", robot, target=Q_PANDA, gain=1.5, velocity=0.1),
        lambda: PostureTask("some", robot, joints=[4, 2], target=[0.1, -0.2], gain=2.0),
        lambda: PostureTask("hold", robot, joints=[3, 1, 2]),
        lambda: JointRangeTask("range", robot, lower=-1.0, upper=1.0, joints=[1, 3]),
    ]
    return [(make(), make()) for make in makers]


def _filled(task, robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A = np.full((task.dim, robot.n), np.nan)
    lo, up = np.full(task.dim, np.nan), np.full(task.dim, np.nan)
    task.fill(robot, A, lo, up)
    return A, lo, up


def _plain(task, robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo, up = task.bounds(robot)
    return np.array(task.jacobian(robot)), np.array(lo, dtype=float), np.array(up, dtype=float)


def _assert_rows_equal(got, want) -> None:
    for g, w in zip(got, want):
        np.testing.assert_allclose(g, np.broadcast_to(w, g.shape), rtol=0.0, atol=1e-14)


def test_fill_equals_jacobian_and_bounds_for_every_task(panda):
    rng = np.random.default_rng(7)
    pairs = _task_pairs(panda)
    for cycle in range(12):
        q = Q_PANDA + rng.uniform(-0.3, 0.3, 7)
        panda.update(q)
        if cycle == 5:  # timed-out targets: latching happens in fill as in error()
            for fast, plain in pairs:
                fast.reset_target()
                plain.reset_target()
        for fast, plain in pairs:
            _assert_rows_equal(_filled(fast, panda), _plain(plain, panda))
    panda.update(Q_PANDA)


def _panda_stack(robot: Robot) -> Stack:
    pairs = _task_pairs(robot)
    t = {a.name: a for a, _ in pairs}
    return Stack(robot, [("hand", [t["pose"]]), ("mixed", [t["elbow"], t["range"]]),
                         ("rest", [t["off"], t["some"], t["posture"]])],
                 [MidRangeObjective("mid", robot)], dt=DT, acceleration_limits=10.0,
                 position_margin=0.01)


def _reference_levels(stack: Stack) -> list[Level]:
    """The levels rebuilt from the tasks with fresh arrays and the validating constructor."""
    out = []
    for name, tasks in stack.levels:
        A = np.vstack([np.array(t.jacobian(stack.robot)) for t in tasks])
        bounds = [t.bounds(stack.robot) for t in tasks]
        lo = np.concatenate([np.broadcast_to(b[0], (t.dim,)) for b, t in zip(bounds, tasks)])
        up = np.concatenate([np.broadcast_to(b[1], (t.dim,)) for b, t in zip(bounds, tasks)])
        out.append(Level(A, lower=lo, upper=up, name=name))
    return out


@settings(derandomize=True, deadline=None, max_examples=25)
@given(st.lists(st.floats(-0.4, 0.4), min_size=7, max_size=7),
       st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7))
def test_evaluate_equals_a_from_scratch_evaluation(panda, dq, qdot_prev):
    stack = _panda_stack(panda)
    q = Q_PANDA + np.array(dq)
    qd = np.array(qdot_prev)
    stack.evaluate(Q_PANDA)  # history must not matter
    ev = stack.evaluate(q, qdot_prev=qd)
    ref = _reference_levels(stack)
    for lev, want in zip(ev.levels, ref):
        assert lev.name == want.name and lev.is_equality == want.is_equality
        np.testing.assert_allclose(lev.A, want.A, rtol=0.0, atol=1e-14)
        np.testing.assert_allclose(lev.lower, want.lower, rtol=0.0, atol=1e-14)
        np.testing.assert_allclose(lev.upper, want.upper, rtol=0.0, atol=1e-14)
    assert [lev.is_equality for lev in ev.levels] == [True, False, True]
    box = cycle_box(q, dt=DT, q_min=panda.lower_position_limits, q_max=panda.upper_position_limits,
                    v_max=panda.velocity_limits, a_max=10.0, qdot_prev=qd, margin=0.01)
    np.testing.assert_array_equal(ev.box.lower, box.lower)
    np.testing.assert_array_equal(ev.box.upper, box.upper)
    grad = stack.objectives[0].gradient(panda)
    np.testing.assert_allclose(ev.gradient, grad, rtol=0.0, atol=1e-14)
    panda.update(Q_PANDA)


def test_levels_are_reused_and_overwritten_unless_copied(panda):
    stack = _panda_stack(panda)
    q1, q2 = Q_PANDA + 0.1, Q_PANDA - 0.2
    ev1 = stack.evaluate(q1)
    kept = ev1.copy()
    ref1 = [(lev.A.copy(), lev.lower.copy()) for lev in ev1.levels]
    ev2 = stack.evaluate(q2)
    assert all(a is b for a, b in zip(ev1.levels, ev2.levels))  # the same objects, refilled
    assert not np.array_equal(ev1.levels[0].A, ref1[0][0])  # ... so ev1 now shows q2
    for lev, (A, lo) in zip(kept.levels, ref1):  # the copy does not
        np.testing.assert_array_equal(lev.A, A)
        np.testing.assert_array_equal(lev.lower, lo)
    # the levels' arrays are views of one buffer, never aliasing each other
    total = sum(lev.m for lev in ev2.levels)
    assert total == sum(t.dim for _, ts in stack.levels for t in ts)
    ev2.levels[0].A[...] = 0.0
    assert np.any(ev2.levels[1].A != 0.0)
    panda.update(Q_PANDA)


def test_trusted_level_equals_the_validated_one():
    rng = np.random.default_rng(3)
    A, b = rng.normal(size=(4, 6)), rng.normal(size=4)
    plain = Level(A, b, name="x")
    fast = Level._trusted(A, b, b, "x", True)
    assert fast.is_equality and fast.name == "x" and fast.m == 4 and fast.n == 6
    np.testing.assert_array_equal(fast.b, plain.b)
    qdot = rng.normal(size=6)
    assert fast.violation(qdot) == plain.violation(qdot)


def test_suspicious_sums_fall_back_to_the_exact_check(panda):
    """Infinite bounds of an inequality level are fine; NaN in an equality level is named."""
    one_sided = JointRangeTask("range", panda, lower=-1.0, upper=1.0, joints=[1])
    stack = Stack(panda, [("posture", [PostureTask("p", panda)]), ("range", [one_sided])], dt=DT)
    ev = stack.evaluate(Q_PANDA)
    assert np.isfinite(ev.levels[0].lower).all()

    class NaNPosture(PostureTask):
        def fill(self, robot, A, lower, upper):
            super().fill(robot, A, lower, upper)
            lower[0] = upper[0] = math.nan

    stack = Stack(panda, [("ok", [PostureTask("p", panda)]),
                          ("broken", [NaNPosture("n", panda)])], dt=DT)
    with pytest.raises(InputError, match="'broken'"):
        stack.evaluate(Q_PANDA)

    class InfPose(PostureTask):
        def fill(self, robot, A, lower, upper):
            super().fill(robot, A, lower, upper)
            lower[0] = upper[0] = math.inf

    stack = Stack(panda, [("inf", [InfPose("i", panda)])], dt=DT)
    with pytest.raises(InputError, match="'inf'"):
        stack.evaluate(Q_PANDA)

    class Huge(PostureTask):  # finite values whose sum overflows: checked exactly, accepted
        def fill(self, robot, A, lower, upper):
            super().fill(robot, A, lower, upper)
            lower[:2] = upper[:2] = 1e308

    with np.errstate(over="ignore"):  # the sum overflows (it did before too: a warning)
        ev = Stack(panda, [("huge", [Huge("h", panda)])], dt=DT).evaluate(Q_PANDA)
    assert ev.levels[0].lower[0] == 1e308


@pytest.mark.parametrize("velocity_limit", [None, 0.3])
def test_controller_step_equals_the_plain_method_call(panda, velocity_limit):
    """The guarded step (one box check) returns what hqp gives on copied levels and box."""
    robot = Robot.from_example_robot_data("panda", velocity_limits=velocity_limit)
    robot.update(Q_PANDA)
    stack = _panda_stack(robot)
    ctl = Controller(stack, "hqp")
    rng = np.random.default_rng(11)
    q, qdot = Q_PANDA.copy(), np.zeros(7)
    for _ in range(30):
        sol = ctl.step(q, qdot_prev=qdot)
        ev = sol.info["evaluated"].copy()
        levels = [Level(lev.A, lower=lev.lower, upper=lev.upper, name=lev.name)
                  for lev in ev.levels]
        box = Box(ev.box.lower, ev.box.upper)
        plain = hqp(levels, box, gradient=ev.gradient)
        slow = hqp(levels, box, gradient=ev.gradient, fast=False)
        # a QP backend may warm-start from its last solve: equal to its tolerance
        np.testing.assert_allclose(sol.qdot, plain.qdot, rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(slow.qdot, plain.qdot, atol=1e-5)
        assert sol.status == plain.status
        assert sol.saturated == plain.saturated
        np.testing.assert_allclose(sol.residuals, plain.residuals, rtol=0.0, atol=1e-9)
        assert sol.info["raw_violation"] == pytest.approx(box.violation(plain.qdot), abs=1e-9)
        assert sol.info["raw_violation"] <= ctl.guard_tolerance
        assert sol.info["fallback"] is None and box.contains(sol.qdot)
        qdot = sol.qdot.copy()
        q = q + DT * qdot + rng.uniform(-0.02, 0.02, 7)


def test_guard_rejects_and_clips_as_before(panda):
    stack = Stack(panda, [("p", [PostureTask("p", panda, target=Q_PANDA + 1.0, gain=100.0)])],
                  dt=DT)

    def outside(levels, box, *, gradient=None):
        import time

        from controller.problem import finish
        return finish(box.upper + 1.0, levels, box, method="outside", t0=time.perf_counter())

    def barely(levels, box, *, gradient=None):
        import time

        from controller.problem import finish
        return finish(box.upper + 1e-10, levels, box, method="barely", t0=time.perf_counter())

    def nan(levels, box, *, gradient=None):
        import time

        from controller.problem import finish
        return finish(np.full(box.n, math.nan), levels, box, method="nan", t0=time.perf_counter())

    sol = Controller(stack, outside).step(Q_PANDA)
    assert sol.info["fallback"] == "zero" and sol.info["raw_violation"] == pytest.approx(1.0)
    sol = Controller(stack, barely).step(Q_PANDA)
    assert sol.info["fallback"] is None and 0.0 < sol.info["raw_violation"] <= 1e-9
    np.testing.assert_array_equal(sol.qdot, stack.evaluate(Q_PANDA).box.upper)
    assert sol.saturated == tuple(range(7))
    sol = Controller(stack, nan).step(Q_PANDA)
    assert sol.info["fallback"] == "zero" and sol.info["raw_violation"] == math.inf
    assert "non-finite" in sol.info["errors"][0]


@settings(derandomize=True, deadline=None, max_examples=60)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(0, 5), st.floats(-8, 8),
                          st.booleans(), st.booleans()), min_size=1, max_size=9))
def test_box_violation_equals_its_formula(rows):
    lo = np.array([-math.inf if inf_lo else a for a, _, _, inf_lo, _ in rows])
    up = np.array([math.inf if inf_up else a + w for a, w, _, _, inf_up in rows])
    qdot = np.array([x for _, _, x, _, _ in rows])
    box = Box(lo, up)
    worst = max(float(np.max(lo - qdot)), float(np.max(qdot - up)))
    assert box.violation(qdot) == (max(0.0, worst))


def test_robot_stamp_keys_the_point_cache(panda):
    task = PointTask("elbow", panda, frame="panda_link4")
    stamp = panda.stamp
    panda.update(Q_PANDA)
    assert panda.stamp == stamp + 1
    p1 = task.position(panda)
    panda.update(Q_PANDA + 0.3)
    p2 = task.position(panda)
    _, want = panda.frame_placement("panda_link4")
    np.testing.assert_allclose(p2, want, atol=1e-15)
    assert not np.allclose(p1, p2)
    panda.update(Q_PANDA)


@settings(derandomize=True, deadline=None, max_examples=80)
@given(st.floats(0.1, 10.0), st.floats(-5.0, 5.0),
       st.lists(st.tuples(st.sampled_from([0.0, 0.5, -2.0, 3.0, -0.1]), st.floats(-3.0, -1e-3),
                          st.floats(1e-3, 3.0)), min_size=1, max_size=6))
def test_interval_qp_equals_a_row_by_row_reference(h, f, rows):
    """The one-variable level QP (vectorised, errstate only with a zero coefficient)."""
    from controller.methods.hqp.level_qp import interval_qp

    g = np.array([r[0] for r in rows])
    lo, hi = np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
    z_lo, z_hi = -1.0, 1.0
    for gi, li, ui in rows:  # l <= g z <= u, row by row
        if gi > 0.0:
            z_lo, z_hi = max(z_lo, li / gi), min(z_hi, ui / gi)
        elif gi < 0.0:
            z_lo, z_hi = max(z_lo, ui / gi), min(z_hi, li / gi)
    z = interval_qp(h, f, g, lo, hi, np.array([-1.0]), np.array([1.0]), "t")
    assert z.shape == (1,)
    assert z[0] == pytest.approx(min(max(-f / h, z_lo), z_hi), abs=1e-15)


def test_a_subclass_overriding_a_row_method_gets_the_generic_fill(panda):
    """An inherited specialised fill never bypasses a subclass's error / jacobian."""
    from tasks.base import Task

    class Shifted(PostureTask):
        def error(self, robot):
            return super().error(robot) + 1.0

    class Scaled(Shifted):  # inherits the generic fill through Shifted
        def jacobian(self, robot):
            return 2.0 * super().jacobian(robot)

    class OwnFill(PostureTask):
        def fill(self, robot, A, lower, upper):
            super().fill(robot, A, lower, upper)

    assert Shifted.fill is Task.fill and Scaled.fill is Task.fill
    assert PostureTask.fill is not Task.fill and OwnFill.fill is not Task.fill
    for cls in (Shifted, Scaled):
        fast, plain = cls("t", panda, gain=2.0), cls("t", panda, gain=2.0)
        _assert_rows_equal(_filled(fast, panda), _plain(plain, panda))
        assert np.all(_filled(fast, panda)[1] != _filled(PostureTask("p", panda, gain=2.0,
                                                                     target=fast.target),
                                                         panda)[1])


def test_dot_equals_matmul_bit_for_bit_on_the_hot_path_shapes():
    """hqp uses ``a.dot(b)`` for ``a @ b`` (half the call overhead): the same numbers."""
    rng = np.random.default_rng(5)
    for _ in range(300):
        m, r = (int(v) for v in rng.integers(1, 12, 2))
        A, x = rng.normal(size=(m, r)), rng.normal(size=r)
        Z = rng.normal(size=(r, int(rng.integers(1, 8))))
        Q = np.asfortranarray(rng.normal(size=(r, r)))
        p = int(rng.integers(1, r + 1))
        y = rng.normal(size=p)
        np.testing.assert_array_equal(A.dot(x), A @ x)
        np.testing.assert_array_equal(A.dot(Z), A @ Z)
        np.testing.assert_array_equal(Q[:, :p].dot(y), Q[:, :p] @ y)
        assert x.dot(x) == x @ x


@settings(derandomize=True, deadline=None, max_examples=60)
@given(st.lists(st.sampled_from([0.0, 1.0, -1.0, math.nan, math.inf]), min_size=0, max_size=12))
def test_all_true_equals_all(values):
    from controller.methods.hqp.cascade import _all_true

    x = np.array(values, dtype=float)
    for b in (x >= 0.0, x <= 0.0, ~np.isnan(x), x[::2] >= 0.0, np.isfinite(x)):
        assert _all_true(b) == bool(b.all())
