"""The fast per-cycle evaluation gives the numbers of the plain computation, bit for bit.

Covers the shortcuts of ``Stack.evaluate``'s hot path against references written here from the
definitions: the task rows (``FrameTask`` / ``PointTask`` / ``PostureTask.fill``, placement
read through cached views of the pinocchio data, 0-d gains) against pinocchio's SE3 API and the
task formulas; the cycle box (fused position / velocity clip, row-wise clipping, skipped
all-infinite rules) against the broadcasting implementation it replaced; the one-reduction
finiteness check; the reused ``EvaluatedStack``; ``Task.set_target`` (no conversion of a
float64 array, finiteness by a float sum) against the converting path, and its errors.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.bounds import CycleBounds
from controller.errors import InputError
from controller.problem import Box
from controller.robot import Robot
from controller.stack import EvaluatedStack, Stack
from tasks import FrameTask, JointRangeTask, MidRangeObjective, PointTask, PostureTask
from tasks._common import PlacementViews

DT = 1e-3
Q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8])
SETTINGS = settings(derandomize=True, deadline=None, max_examples=60)
WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@pytest.fixture(scope="module")
def panda() -> Robot:
    robot = Robot.from_example_robot_data("panda")
    robot.update(Q0)
    return robot


def _same_bits(got: np.ndarray, want: np.ndarray) -> None:
    """Equal arrays, signed zeros and all."""
    got, want = np.ascontiguousarray(got, float), np.ascontiguousarray(want, float)
    assert got.shape == want.shape
    assert got.tobytes() == want.tobytes(), (got, want)


def _filled(task, robot):
    A = np.full((task.dim, robot.n), np.nan)
    lo, up = np.full(task.dim, np.nan), np.full(task.dim, np.nan)
    task.fill(robot, A, lo, up)
    return A, lo, up


# ---------------------------------------------------------------- references from definitions
def _frame_reference(task: FrameTask, robot: Robot, p_target, R_target, twist):
    """Rows of a frame task from pinocchio's SE3 objects: J, twist + gain * error."""
    fid = robot.frame_id(task.frame)
    J = np.array(pin.getFrameJacobian(robot.model, robot.data, fid, WORLD_ALIGNED))
    placement = robot.data.oMf[fid]
    e = np.zeros(6)
    if p_target is not None:
        e[:3] = p_target - placement.translation
    if R_target is not None:
        e[3:] = pin.log3(R_target.dot(placement.rotation.T))
    rows = [("x", "y", "z", "rx", "ry", "rz").index(a) for a in task.axes]
    b = twist + task.gain * e[rows]
    return J[rows], b


def _point_reference(task: PointTask, robot: Robot, p_target, velocity):
    fid = robot.frame_id(task.frame)
    J = np.array(pin.getFrameJacobian(robot.model, robot.data, fid, WORLD_ALIGNED))
    placement = robot.data.oMf[fid]
    if np.any(task.offset != 0.0):
        r = placement.rotation @ task.offset
        p = placement.translation + r
        skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        Jp = J[:3] - skew @ J[3:]
    else:
        p, Jp = placement.translation.copy(), J[:3]
    rows = [("x", "y", "z").index(a) for a in task.axes]
    b = velocity.copy() if p_target is None else velocity + task.gain * (p_target - p)[rows]
    return Jp[rows], b


def _reference_box(bounds: CycleBounds, q: np.ndarray, qdot_prev) -> tuple[np.ndarray, np.ndarray]:
    """The box written plainly: every rule a (2, n) array, broadcast, applied in the priority
    order velocity, acceleration, position, braking (controller.bounds)."""
    lo, hi, v = bounds.q_lo, bounds.q_hi, bounds.v_max
    limits = np.vstack((lo, hi))
    box = np.vstack((-v, v))

    def apply(rule):
        rule = np.maximum(rule, box[0])
        rule = np.minimum(rule, box[1])
        box[...] = rule

    a = bounds.a_max
    if a is not None and qdot_prev is not None:
        apply(np.asarray(qdot_prev, float) + np.vstack((-a * bounds.dt, a * bounds.dt)))
    free = ~(np.isfinite(a) & np.isfinite(limits)) if a is not None else None
    if a is None or (free & np.isfinite(limits)).any():  # rule 2 where no braking rule holds it
        apply((limits - q) * (1.0 / bounds.dt))
    if a is not None and not free.all():
        a_dt = np.where(np.isfinite(a), a, 0.0) * bounds.dt
        inv = np.where(free, 0.0, 2.0 / np.where(free, 1.0, a_dt * bounds.dt))
        x = (q - np.where(free, 0.0, limits)) * (inv * np.array([[1.0], [-1.0]]))  # 2 d/(A dt^2)
        k = np.floor(np.sqrt(np.maximum(x, 0.0) + 0.25) - 0.5)
        rule = (x / (k + 1.0) + k) * (np.where(free, 0.0, 0.5 * a_dt)
                                      * np.array([[-1.0], [1.0]]))
        if free.any():
            np.copyto(rule, np.where(free, np.array([[-np.inf], [np.inf]]), 0.0), where=free)
        past = x < 0.0  # past a limit: that row (rule 2) wins where the rows cross
        rule[0] = np.where(past[1], np.minimum(rule[0], rule[1]), rule[0])
        rule[1] = np.where(past[0], np.maximum(rule[1], rule[0]), rule[1])
        apply(rule)
    return box[0], box[1]


# ---------------------------------------------------------------- task rows
@SETTINGS
@given(st.lists(st.floats(-0.5, 0.5), min_size=7, max_size=7),
       st.lists(finite, min_size=3, max_size=3), st.lists(finite, min_size=4, max_size=4),
       st.lists(finite, min_size=6, max_size=6), st.floats(0.0, 80.0),
       st.sampled_from([("x", "y", "z", "rx", "ry", "rz"), ("rz", "x", "ry"), ("y",),
                        ("rx", "ry", "rz"), ("x", "z")]))
def test_frame_fill_equals_the_se3_definition(panda, dq, dp, quat, twist, gain, axes):
    panda.update(Q0 + np.array(dq))
    _, p = panda.frame_placement(panda.default_frame)
    if np.linalg.norm(quat) < 1e-3:
        quat = [0.0, 0.0, 0.0, 1.0]
    task = FrameTask("f", panda, axes=axes, gain=gain)
    tw = np.array(twist[:len(axes)])
    task.set_target(position=p + 0.1 * np.array(dp), quaternion=np.array(quat), twist=tw)
    A, lo, up = _filled(task, panda)
    J, b = _frame_reference(task, panda, task.target_position, task.target_rotation, tw)
    _same_bits(A, J)
    _same_bits(lo, b)
    _same_bits(up, b)
    for got, want in zip((A, lo), (task.jacobian(panda), task.bounds(panda)[0])):
        _same_bits(got, want)
    panda.update(Q0)


def test_frame_fill_follows_the_robot_and_the_latched_pose(panda):
    """Views of the data stay valid over updates; latching reads the same placement."""
    rng = np.random.default_rng(4)
    task = FrameTask("f", panda, gain=5.0)  # no pose target: pure twist, then latched
    for k in range(20):
        q = panda.random_configuration(rng)
        panda.update(q)
        if k == 10:
            task.reset_target()
        A, lo, _ = _filled(task, panda)
        J, b = _frame_reference(task, panda, task.target_position, task.target_rotation,
                                task.feedforward())
        _same_bits(A, J)
        _same_bits(lo, b)
        if k == 10:  # latched at this q: zero error
            _, p = panda.frame_placement(panda.default_frame)
            _same_bits(task.target_position, p)
            assert np.all(lo[:3] == 0.0) and np.all(np.abs(lo[3:]) < 1e-14)
    panda.update(Q0)


@SETTINGS
@given(st.lists(st.floats(-0.5, 0.5), min_size=7, max_size=7),
       st.lists(finite, min_size=3, max_size=3), st.lists(finite, min_size=3, max_size=3),
       st.floats(0.0, 30.0), st.booleans(),
       st.sampled_from([("x", "y", "z"), ("y",), ("z", "x")]),
       st.sampled_from([(0.0, 0.0, 0.0), (0.05, 0.0, 0.1)]))
def test_point_fill_equals_the_definition(panda, dq, dp, vel, gain, with_target, axes, offset):
    panda.update(Q0 + np.array(dq))
    task = PointTask("pt", panda, frame="panda_link4", axes=axes, gain=gain, offset=offset)
    v = np.array(vel[:len(axes)])
    task.set_target(velocity=v)
    if with_target:
        task.set_target(position=task.position(panda) + 0.1 * np.array(dp))
    A, lo, up = _filled(task, panda)
    J, b = _point_reference(task, panda, task.target_position, v)
    np.testing.assert_allclose(A, J, rtol=0.0, atol=1e-15)  # offset: skew product order
    if np.all(task.offset == 0.0):
        _same_bits(A, J)
        _same_bits(lo, b)
    _same_bits(lo, task.bounds(panda)[0])
    _same_bits(up, lo)
    panda.update(Q0)


@SETTINGS
@given(st.lists(st.floats(-0.5, 0.5), min_size=7, max_size=7),
       st.lists(finite, min_size=7, max_size=7), st.sampled_from([0.0, 1.0, 2.5, 0.3]),
       st.sampled_from([None, [4, 2], [1, 2, 3, 4, 5, 6, 7]]), st.floats(-0.2, 0.2))
def test_posture_fill_equals_the_definition(panda, dq, target, gain, joints, velocity):
    q = Q0 + np.array(dq)
    panda.update(q)
    task = PostureTask("p", panda, joints=joints, gain=gain, velocity=velocity)
    k = task.dim
    task.set_target(position=np.array(target[:k]))
    A, lo, up = _filled(task, panda)
    idx = np.arange(7) if joints is None else np.array(joints) - 1
    S = np.zeros((k, 7))
    S[np.arange(k), idx] = 1.0
    b = np.full(k, velocity) + gain * (np.array(target[:k]) - panda.q[idx])
    _same_bits(A, S)
    _same_bits(lo, b)
    _same_bits(up, b)
    panda.update(Q0)


def test_posture_rows_are_rewritten_after_a_caller_overwrote_them(panda):
    stack = Stack(panda, [("p", [PostureTask("p", panda, target=Q0)])], dt=DT)
    ev = stack.evaluate(Q0)
    ev.levels[0].A[...] = 7.0
    ev = stack.evaluate(Q0 + 0.1)
    _same_bits(ev.levels[0].A, np.eye(7))


def test_a_gain_set_after_construction_is_used_by_fill(panda):
    for task in (FrameTask("f", panda, gain=2.0, twist=[0.1] * 6,
                           target_position=[0.3, 0.0, 0.5]),
                 PointTask("pt", panda, frame="panda_link4", gain=2.0,
                           target_position=[0.1, 0.2, 0.3]),
                 PostureTask("p", panda, gain=2.0, target=Q0 + 0.2)):
        before = _filled(task, panda)[1]
        task.gain = 7.0
        assert task.gain == 7.0
        after = _filled(task, panda)[1]
        assert not np.array_equal(before, after)
        _same_bits(after, task.bounds(panda)[0])


def test_placement_views_alias_the_data_and_follow_a_new_data_object(panda):
    fid = panda.frame_id("panda_link4")
    views = PlacementViews(fid)
    p, R, R_T = views(panda)
    assert views.data is panda.data
    rng = np.random.default_rng(2)
    for _ in range(5):
        panda.update(panda.random_configuration(rng))
        R_now, p_now = panda.frame_placement("panda_link4")
        _same_bits(p, p_now)
        _same_bits(R, R_now)
        _same_bits(R_T, R_now.T)
    other = Robot.from_example_robot_data("panda")
    other.update(Q0 + 0.3)
    p2, _, _ = views(other)
    assert views.data is other.data
    _same_bits(p2, other.frame_placement("panda_link4")[1])
    panda.update(Q0)


def test_placement_views_are_not_cached_when_the_data_gives_copies():
    class Copies:  # a data whose oMf hands out fresh copies: never cached
        def __init__(self):
            self.M = pin.SE3.Random()

        @property
        def oMf(self):
            return [self.M.copy()]

    class FakeRobot:
        data = Copies()

    views = PlacementViews(0)
    robot = FakeRobot()
    p1, _, _ = views(robot)
    assert views.data is None
    robot.data.M.translation = np.array([1.0, 2.0, 3.0])
    p2, _, _ = views(robot)
    _same_bits(p2, [1.0, 2.0, 3.0])
    assert not np.array_equal(p1, p2)


# ---------------------------------------------------------------- the box
@st.composite
def limit_cases(draw):
    n = draw(st.integers(1, 7))
    fl = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    lo = np.array(draw(st.lists(fl(-3.0, 0.0), min_size=n, max_size=n)))
    hi = lo + np.array(draw(st.lists(fl(1e-3, 4.0), min_size=n, max_size=n)))
    kind = draw(st.sampled_from(["finite", "some_inf", "all_inf"]))
    if kind != "finite":
        mask = np.ones(n, bool) if kind == "all_inf" else np.array(
            draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        lo, hi = np.where(mask, -np.inf, lo), np.where(mask, np.inf, hi)
    v = np.array(draw(st.lists(fl(0.05, 5.0), min_size=n, max_size=n)))
    v_kind = draw(st.sampled_from(["finite", "some_inf", "all_inf"]))
    if v_kind == "all_inf":
        v[:] = np.inf
    elif v_kind == "some_inf":
        v[np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))] = np.inf
    a = None
    if draw(st.booleans()):
        a = np.array(draw(st.lists(fl(0.1, 50.0), min_size=n, max_size=n)))
        if draw(st.booleans()):
            a[np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))] = np.inf
    # q anywhere, or exactly on a (finite) limit: the braking rule's -0.0 / +0.0 ties
    where = draw(st.lists(st.sampled_from(["free", "lo", "hi"]), min_size=n, max_size=n))
    q = np.array(draw(st.lists(fl(-5.0, 5.0), min_size=n, max_size=n)))
    margin = draw(st.sampled_from([0.0, 0.0, 1e-4]))
    for i, w in enumerate(where):
        if w == "lo" and np.isfinite(lo[i]):
            q[i] = lo[i] + margin
        elif w == "hi" and np.isfinite(hi[i]):
            q[i] = hi[i] - margin
    qdot_prev = np.array(draw(st.lists(fl(-6.0, 6.0), min_size=n, max_size=n))) \
        if draw(st.booleans()) else None
    dt = draw(st.sampled_from([1e-3, 2e-3, 0.1]))
    return q, lo, hi, v, a, qdot_prev, dt, margin


@settings(derandomize=True, deadline=None, max_examples=400)
@given(limit_cases())
def test_box_equals_the_broadcasting_reference_bit_for_bit(case):
    q, lo, hi, v, a, qdot_prev, dt, margin = case
    if margin > 0.0 and np.any(lo + margin > hi - margin):
        return
    bounds = CycleBounds(lo, hi, v, dt=dt, a_max=a, margin=margin)
    bounds.box(q + 0.01, None)  # history must not matter
    box = bounds.box(q, qdot_prev)
    want_lo, want_up = _reference_box(bounds, q, qdot_prev)
    _same_bits(box.lower, want_lo)
    _same_bits(box.upper, want_up)


# ---------------------------------------------------------------- the stack
def _stack(robot: Robot, **kw) -> Stack:
    _, p_hand = robot.frame_placement(robot.default_frame)
    hand = FrameTask("hand", robot, gain=50.0, target_position=p_hand,
                     target_orientation=[0.0, 1.0, 0.0, 0.0])
    elbow = PointTask("elbow", robot, frame="panda_link4", gain=10.0,
                      target_position=robot.point_position("panda_link4"))
    posture = PostureTask("posture", robot, target=Q0, gain=1.0)
    rng_task = JointRangeTask("range", robot, lower=-1.0, upper=1.0, joints=[1, 3])
    return Stack(robot, [("hand", [hand]), ("elbow", [elbow, rng_task]), ("posture", [posture])],
                 [MidRangeObjective("mid", robot)], dt=DT, **kw)


@SETTINGS
@given(st.lists(st.floats(-0.4, 0.4), min_size=7, max_size=7),
       st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
       st.lists(finite, min_size=3, max_size=3))
def test_evaluate_equals_the_rows_of_each_task(panda, dq, qdot_prev, dp):
    stack = _stack(panda, acceleration_limits=10.0, position_margin=0.01)
    q, qd = Q0 + np.array(dq), np.array(qdot_prev)
    stack.task("hand").set_target(twist=np.array(dp + dp), position=np.array(dp) + 0.3)
    ev = stack.evaluate(q, qdot_prev=qd)
    for lev, (_, tasks) in zip(ev.levels, stack.levels):
        A = np.vstack([np.array(t.jacobian(panda)) for t in tasks])
        lo = np.concatenate([np.broadcast_to(t.bounds(panda)[0], (t.dim,)) for t in tasks])
        up = np.concatenate([np.broadcast_to(t.bounds(panda)[1], (t.dim,)) for t in tasks])
        _same_bits(lev.A, A)
        _same_bits(lev.lower, lo)
        _same_bits(lev.upper, up)
    want_lo, want_up = _reference_box(stack.bounds, q, qd)
    _same_bits(ev.box.lower, want_lo)
    _same_bits(ev.box.upper, want_up)
    _same_bits(ev.gradient, np.zeros(7) + stack.objectives[0].gradient(panda))  # summed into 0
    panda.update(Q0)


def test_non_finite_rows_are_still_named_after_the_one_reduction(panda):
    stack = _stack(panda)
    stack.evaluate(Q0)
    hand = stack.task("hand")
    hand._velocity[0] = math.nan  # a NaN the validation of set_target would refuse
    with pytest.raises(InputError, match="'hand'"):
        stack.evaluate(Q0)
    hand._velocity[0] = math.inf
    with pytest.raises(InputError, match="'hand'"):
        stack.evaluate(Q0)
    hand._velocity[0] = 0.0
    stack.evaluate(Q0)  # inequality level with infinite bounds: fine
    with pytest.raises(InputError, match="q"):
        stack.evaluate(np.full(7, math.nan))


def test_the_evaluated_stack_object_is_reused_and_its_fields_reset(panda):
    stack = _stack(panda)
    ev1 = stack.evaluate(Q0)
    assert isinstance(ev1, EvaluatedStack)
    ev1.gradient, ev1.levels = None, []  # a caller replacing fields does not leak
    ev2 = stack.evaluate(Q0 + 0.1)
    assert ev2 is ev1
    assert len(ev2.levels) == 3 and ev2.gradient is not None and ev2.box is stack.bounds._box
    assert ev2.weights is None
    np.testing.assert_array_equal(ev2.q, Q0 + 0.1)
    kept = ev2.copy()
    stack.evaluate(Q0)
    np.testing.assert_array_equal(kept.q, Q0 + 0.1)
    inertia = _stack(panda, weights="inertia")
    a, b = inertia.evaluate(Q0), inertia.evaluate(Q0 + 0.2)
    assert a is not b and not np.allclose(a.weights, b.weights)
    np.testing.assert_allclose(b.weights, panda.inertia(), rtol=0.0, atol=0.0)
    constant = _stack(panda, weights=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    np.testing.assert_array_equal(constant.evaluate(Q0).weights, np.diag(np.arange(1.0, 8.0)))
    panda.update(Q0)


# ---------------------------------------------------------------- set_target
def _state(task):
    return {k: (None if v is None else np.array(v, float)) for k, v in vars(task).items()
            if k in ("_p_target", "_R_target", "_velocity", "_target")}


@SETTINGS
@given(st.lists(finite, min_size=3, max_size=3), st.lists(finite, min_size=6, max_size=6))
def test_set_target_of_arrays_equals_the_converting_path(panda, pos, twist):
    fast, plain = FrameTask("f", panda), FrameTask("f", panda)
    fast.set_target(position=np.array(pos), twist=np.array(twist))
    plain.set_target(position=list(pos), twist=[[x] for x in twist])  # converted, reshaped
    for key, value in _state(fast).items():
        if value is None:
            assert _state(plain)[key] is None
        else:
            _same_bits(value, _state(plain)[key])
    fast_p, plain_p = PostureTask("p", panda), PostureTask("p", panda)
    fast_p.set_target(position=np.arange(7.0), velocity=np.ones(7))
    plain_p.set_target(position=list(range(7)), velocity=np.ones(7, dtype=np.float32))
    _same_bits(fast_p.target, plain_p.target)
    _same_bits(fast_p.feedforward(), plain_p.feedforward())


@pytest.mark.parametrize("value", [
    np.array([1.0, math.nan, 0.0]), np.array([math.inf, 0.0, 0.0]), [0.0, -math.inf, 1.0],
    np.array([1e308, -1e308, math.nan]), np.array([math.inf, -math.inf, 0.0]),
])
def test_set_target_still_refuses_non_finite_values(panda, value):
    task = PointTask("pt", panda, frame="panda_link4", target_position=[0.1, 0.2, 0.3])
    with pytest.raises(InputError, match="'position'") as info:
        task.set_target(position=value)
    assert "finite" in str(info.value)
    np.testing.assert_array_equal(task.target_position, [0.1, 0.2, 0.3])  # unchanged


@pytest.mark.parametrize("fields, needle", [
    ({"position": np.zeros(4)}, "'position'"),
    ({"position": np.zeros((2, 3))}, "'position'"),
    ({"twist": np.zeros(5)}, "'twist'"),
    ({"velocity": np.zeros(6)}, "'velocity'"),
    ({"quaternion": np.array([0.0, 0.0, 0.0, 0.0])}, "'quaternion'"),
])
def test_set_target_still_refuses_bad_fields(panda, fields, needle):
    task = FrameTask("f", panda)
    with pytest.raises(InputError, match=needle):
        task.set_target(**fields)


def test_set_target_accepts_huge_finite_values_without_warnings(panda):
    task = FrameTask("f", panda)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        task.set_target(twist=np.full(6, 1e308))  # the float sum overflows: exact check
    assert np.all(task.feedforward() == 1e308)


def test_robot_update_checks_q_by_a_float_sum(panda):
    with pytest.raises(InputError, match="index 2"):
        panda.update(np.array([0.0, 0.0, math.nan, 0.0, 0.0, 0.0, 0.0]))
    with pytest.raises(InputError, match="index 0"):
        panda.update(np.array([math.inf, -math.inf, 0.0, 0.0, 0.0, 0.0, 0.0]))
    before = panda.stamp
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pinocchio on absurd angles; only the check matters
        panda.update(np.array([1e308, 1e308, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert panda.stamp == before + 1
    panda.update(Q0)
    _same_bits(panda.q, Q0)


def test_box_object_is_the_evaluated_one(panda):
    stack = _stack(panda)
    ev = stack.evaluate(Q0)
    assert isinstance(ev.box, Box) and ev.box is stack.bounds._box


def test_row_selector_selects_the_same_rows():
    from tasks._common import row_selector

    x = np.arange(12.0).reshape(6, 2)
    for rows in ([0, 1, 2, 3, 4, 5], [3, 4, 5], [1], [5, 0, 2], [2, 1], [0, 2]):
        idx = np.array(rows, dtype=np.intp)
        sel = row_selector(idx)
        assert isinstance(sel, slice) == (rows == list(range(rows[0], rows[0] + len(rows))))
        _same_bits(x[sel], x[idx])


def test_box_still_checks_qdot_prev():
    bounds = CycleBounds([-1.0, -1.0], [1.0, 1.0], 2.0, dt=DT, a_max=10.0)
    for bad in ([0.0, math.nan], [math.inf, 0.0], [0.0]):
        with pytest.raises(InputError, match="qdot_prev"):
            bounds.box([0.0, 0.0], bad)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        box = bounds.box([0.0, 0.0], [1e308, 1e308])  # finite; the sum overflows
    assert np.all(box.upper <= 2.0)


def test_a_subclass_redefining_gain_gets_the_generic_fill(panda):
    from tasks.base import Task

    class Fixed(PostureTask):
        gain = 3.0  # a plain class attribute: no 0-d gain array behind it

    assert Fixed.fill is Task.fill
    task = Fixed("p", panda, target=Q0 + 0.1)
    _, lo, _ = _filled(task, panda)
    _same_bits(lo, task.bounds(panda)[0])
