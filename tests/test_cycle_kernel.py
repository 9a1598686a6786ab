"""The compiled fixed cost of a cycle (controller/_cycle_kernel.pyx) equals its Python references.

Each compiled step is switched off (its module's binding set to None, so the Python reference
in that module runs) and on, on the same inputs, and the outputs are compared bit for bit:
the rows of the frame, point and posture tasks, the box (rules 1-2 and 1-4, ties at zero
included), the stack's finiteness check, ``Robot.update``'s copy of q and the guard's verdict;
then whole closed loops (hqp, sns) give the same commands with and without the kernel. The
kernel declines (returns False, writes nothing) arrays that are not as it expects.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import controller.bounds as bounds_mod
import controller.guard as guard_mod
import controller.robot as robot_mod
import controller.stack as stack_mod
import tasks.base as base_mod
import tasks.frame as frame_mod
import tasks.point as point_mod
import tasks.posture as posture_mod
from controller.bench.cases import panda_problem
from controller.bounds import CycleBounds
from controller.cycle_kernel import KERNEL
from controller.guard import PASSED, check_command
from controller.robot import Robot
from tasks import FrameTask, PointTask, PostureTask

pytestmark = pytest.mark.skipif(KERNEL is None, reason="controller._cycle_kernel not compiled")

Q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8])
#: (module, name) of every compiled step's binding
BINDINGS = [(frame_mod, "_frame_rows"), (point_mod, "_frame_rows"),
            (posture_mod, "_posture_rows"), (bounds_mod, "_position_box"),
            (bounds_mod, "_acceleration_box"),
            (stack_mod, "_all_finite"), (robot_mod, "_copy_finite"), (guard_mod, "_inside_box"),
            (base_mod, "_finite_vector")]
SETTINGS = settings(derandomize=True, deadline=None, max_examples=40)


@pytest.fixture(scope="module")
def panda() -> Robot:
    robot = Robot.from_example_robot_data("panda")
    robot.update(Q0)
    return robot


def _bits(a) -> bytes:
    return np.ascontiguousarray(a, dtype=float).tobytes()


def _rows_both_ways(task, robot, module, name):
    """(rows with the kernel, rows with the Python reference), each filled twice."""
    out = []
    for compiled in (True, False):
        saved = getattr(module, name)
        if not compiled:
            setattr(module, name, None)
        try:
            A = np.full((task.dim, robot.n), np.nan)
            lo, up = np.full(task.dim, np.nan), np.full(task.dim, np.nan)
            task.fill(robot, A, lo, up)  # the first fill caches the views
            task.fill(robot, A, lo, up)
        finally:
            setattr(module, name, saved)
        out.append((_bits(A), _bits(lo), _bits(up)))
    return out


@SETTINGS
@given(st.lists(st.floats(-0.6, 0.6), min_size=7, max_size=7),
       st.sampled_from([("x", "y", "z", "rx", "ry", "rz"), ("rz", "x", "ry"), ("y",),
                        ("rx", "ry", "rz"), ("x", "z")]),
       st.sampled_from(["panda_hand_tcp", "panda_link4", "panda_link2"]),
       st.floats(0.0, 60.0), st.booleans(), st.booleans(),
       st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6))
def test_frame_rows_equal_the_python_fill(panda, dq, axes, frame, gain, position, orientation,
                                          twist):
    panda.update(Q0 + np.array(dq))
    task = FrameTask("f", panda, frame=frame, axes=axes, gain=gain,
                     target_position=[0.3, -0.1, 0.5] if position else None,
                     target_orientation=[0.1, 0.9, -0.2, 0.3] if orientation else None,
                     twist=np.array(twist[:len(axes)]) * np.array([1.0, -0.0, 1.0, 1.0, 1.0,
                                                                  1.0])[:len(axes)])
    compiled, python = _rows_both_ways(task, panda, frame_mod, "_frame_rows")
    assert compiled == python


@SETTINGS
@given(st.lists(st.floats(-0.6, 0.6), min_size=7, max_size=7),
       st.sampled_from([("x", "y", "z"), ("y",), ("z", "x")]),
       st.sampled_from(["panda_link4", "panda_hand_tcp", "panda_link1"]),
       st.floats(0.0, 30.0), st.booleans(), st.sampled_from([0.0, -0.0, 0.2]))
def test_point_rows_equal_the_python_fill(panda, dq, axes, frame, gain, target, velocity):
    panda.update(Q0 + np.array(dq))
    task = PointTask("pt", panda, frame=frame, axes=axes, gain=gain,
                     target_position=[0.1, 0.2, 0.3] if target else None,
                     velocity=[velocity] * len(axes))  # -0.0 kept without a target
    compiled, python = _rows_both_ways(task, panda, point_mod, "_frame_rows")
    assert compiled == python


@SETTINGS
@given(st.lists(st.floats(-0.6, 0.6), min_size=7, max_size=7),
       st.sampled_from([None, [4, 2], [1, 2, 3, 4, 5, 6, 7], [7]]),
       st.sampled_from([0.0, 1.0, 2.5]), st.booleans(), st.floats(-0.2, 0.2))
def test_posture_rows_equal_the_python_fill(panda, dq, joints, gain, with_target, velocity):
    panda.update(Q0 + np.array(dq))
    k = 7 if joints is None else len(joints)
    task = PostureTask("p", panda, joints=joints, gain=gain, velocity=velocity,
                       target=np.linspace(-0.5, 0.5, k) if with_target else None)
    compiled, python = _rows_both_ways(task, panda, posture_mod, "_posture_rows")
    assert compiled == python


@st.composite
def position_boxes(draw):
    """Limits, velocity limits and q, with q on a limit (zero ties) or anywhere."""
    n = draw(st.integers(1, 8))
    fl = st.floats(-3.0, 3.0, allow_nan=False)
    lo = np.array(draw(st.lists(fl, min_size=n, max_size=n)))
    hi = lo + np.array(draw(st.lists(st.floats(0.0, 4.0), min_size=n, max_size=n)))
    if draw(st.booleans()):
        lo[0] = -np.inf
    v = np.array(draw(st.lists(st.floats(0.05, 5.0), min_size=n, max_size=n)))
    if draw(st.booleans()):
        v[-1] = np.inf
    q = np.array(draw(st.lists(st.floats(-5.0, 5.0), min_size=n, max_size=n)))
    for i, where in enumerate(draw(st.lists(st.sampled_from(["free", "lo", "hi"]),
                                            min_size=n, max_size=n))):
        if where == "lo" and np.isfinite(lo[i]):
            q[i] = lo[i]
        elif where == "hi":
            q[i] = hi[i]
    a = None  # rules 1-2 only, or with acceleration (and braking where A is finite)
    if draw(st.booleans()):
        a = np.array(draw(st.lists(st.floats(0.1, 50.0), min_size=n, max_size=n)))
        a[0] = np.inf if draw(st.booleans()) else a[0]
    qdot_prev = np.array(draw(st.lists(st.sampled_from([0.0, -0.0, 0.3, -2.0, 6.0]),
                                       min_size=n, max_size=n)))
    return lo, hi, v, q, draw(st.sampled_from([1e-3, 2e-3, 0.1])), a, qdot_prev


@settings(derandomize=True, deadline=None, max_examples=150)
@given(position_boxes())
def test_the_box_equals_the_ufuncs(case):
    lo, hi, v, q, dt, a, qdot_prev = case
    bounds = CycleBounds(lo, hi, v, dt=dt, a_max=a)
    results = []
    for compiled in (True, False):
        saved = bounds_mod._position_box, bounds_mod._acceleration_box
        if not compiled:
            bounds_mod._position_box = bounds_mod._acceleration_box = None
        try:
            for prev in (None, qdot_prev):
                box = bounds.box(q, prev)
                results.append((compiled, _bits(box.lower), _bits(box.upper), bounds.conflicts))
        finally:
            bounds_mod._position_box, bounds_mod._acceleration_box = saved
    assert [r[1:] for r in results[:2]] == [r[1:] for r in results[2:]]


def test_the_finiteness_checks_equal_their_references(panda):
    x = np.full(50, 1e308)
    with np.errstate(over="ignore"):
        assert KERNEL.all_finite(x) and not math.isfinite(x.dot(np.ones(50)))  # exact
    for bad in (math.nan, math.inf, -math.inf):
        y = x.copy()
        y[17] = bad
        assert not KERNEL.all_finite(y)
    lower, upper = -np.ones(3), np.ones(3)
    for qdot in ([0.0, 1.0, -1.0], [-0.0, 0.5, 1.0], [1.0 + 1e-16, 0.0, 0.0],
                 [1.0000001, 0.0, 0.0], [math.nan, 0.0, 0.0], [math.inf, 0.0, 0.0]):
        qdot = np.array(qdot)
        fast = check_command(qdot, lower, upper, work=np.empty(3))
        general = check_command(qdot, lower, upper)  # no work array: the general path
        assert fast == general
        assert (fast is PASSED) == KERNEL.inside_box(qdot, lower, upper)
    with pytest.raises(Exception, match="q"):
        panda.update(np.array([0.0] * 6 + [math.nan]))
    assert np.isfinite(panda.q).all()  # a refused q is not copied
    panda.update(Q0)


def test_the_kernel_declines_arrays_it_does_not_expect(panda):
    out = np.zeros(7)
    assert not KERNEL.copy_finite([0.0] * 7, out)  # a list: converted by Robot.update
    assert not KERNEL.copy_finite(np.zeros(7, dtype=np.float32), out)
    assert not KERNEL.copy_finite(np.zeros(6), out) and not out.any()
    assert not KERNEL.all_finite(np.zeros((2, 3)))
    assert KERNEL.finite_vector(np.zeros(3), 3) and not KERNEL.finite_vector(np.zeros(3), 4)
    assert not KERNEL.finite_vector([0.0] * 3, 3) and not KERNEL.finite_vector(np.zeros((3, 1)), 3)
    assert not KERNEL.inside_box(np.zeros(3), -np.ones(2), np.ones(2))
    bounds = np.full((2, 2), 5.0)
    assert KERNEL.acceleration_box(np.array([0.0, math.nan]), np.zeros(2), np.ones((2, 2)),
                                   -np.ones((2, 2)), np.ones((2, 2)), -np.ones(2), np.ones(2),
                                   True, bounds) == -1  # refused by CycleBounds._check
    assert np.all(bounds == 5.0)
    S, A, lo, up = np.eye(7), np.full((7, 7), 5.0), np.zeros(7), np.zeros(7)
    joints = np.arange(7, dtype=np.intp)
    assert not KERNEL.posture_rows(S, [0.0] * 7, joints, np.zeros(7), 1.0, np.zeros(7), A, lo, up)
    assert not KERNEL.posture_rows(S, np.zeros(7), joints + 1, np.zeros(7), 1.0, np.zeros(7),
                                   A, lo, up)  # a joint index out of range
    frozen = np.zeros((7, 7))
    frozen.flags.writeable = False
    assert not KERNEL.posture_rows(S, np.zeros(7), joints, np.zeros(7), 1.0, np.zeros(7),
                                   frozen, lo, up)
    assert np.all(A == 5.0)  # nothing written
    J, support, p = panda.data.J, np.ones(7, dtype=np.intp), np.zeros(3)
    rows = np.array([0, 6], dtype=np.intp)  # row 6 does not exist
    assert not KERNEL.frame_rows(J, support, p, None, None, rows, 1.0, True, np.zeros(2),
                                 np.zeros((2, 7)), np.zeros(2), np.zeros(2))


@pytest.mark.parametrize("compiled", [True, False])
def test_set_target_checks_finiteness_the_same_either_way(panda, compiled, monkeypatch):
    if not compiled:
        monkeypatch.setattr(base_mod, "_finite_vector", None)
    task = FrameTask("f", panda)
    task.set_target(position=np.full(3, 1e308), twist=np.zeros(6))  # a sum overflows: finite
    unaligned = np.frombuffer(b"\0" + np.zeros(3).tobytes(), dtype=float, offset=1)
    assert not unaligned.flags.aligned
    task.set_target(position=unaligned)  # declined by the kernel: the Python checks decide
    task.set_target(position=[0.1, 0.2, 0.3])  # a list: converted, then checked
    with pytest.raises(Exception, match="3 floats"):
        task.set_target(position=np.zeros(4))
    for bad in (math.nan, math.inf):
        with pytest.raises(Exception, match="finite"):
            task.set_target(position=np.array([0.0, bad, 0.0]))
    assert task.target_position.tolist() == [0.1, 0.2, 0.3]  # the refused ones left it


def _loop_commands(method: str, cycles: int) -> bytes:
    loop = panda_problem(3).loop(method)
    out = [np.array(loop.cycle().qdot) for _ in range(cycles)]
    return np.concatenate(out).tobytes()


@pytest.mark.parametrize("method", ["hqp", "sns"])
def test_closed_loops_give_the_same_commands_with_and_without_the_kernel(method, monkeypatch):
    compiled = _loop_commands(method, 150)
    for module, name in BINDINGS:
        monkeypatch.setattr(module, name, None)
    assert _loop_commands(method, 150) == compiled
