"""The guard's fast check in ``Controller.step`` decides as the plain definitions, bit for bit.

Covers the shortcuts of the guard's fast path (``controller.guard``, used by ``Controller.step``):
``guard.finite`` (a float sum, the exact check only when it is not finite) against
``np.isfinite(...).all()``; ``guard.exactly_inside`` (one clip and a bytes comparison) against
the two comparisons ``lower <= qdot <= upper``; and ``Controller.step`` on random
configurations against the same controller with the fast check switched off (every command
through the general path of ``guard.check_command`` and the fallback chain): same command
bytes, same ``info`` entries in the same order.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import guard, runtime
from controller.problem import Box, finish
from controller.robot import Robot
from controller.runtime import Controller
from controller.stack import Stack
from tasks import FrameTask, PointTask, PostureTask

DT = 1e-3
Q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8])
SETTINGS = settings(derandomize=True, deadline=None, max_examples=300)
#: the controller's entries of ``info``, in the order ``_reported`` writes them
CONTROLLER_KEYS = ["fallback", "raw_violation", "errors", "evaluated", "levels", "box",
                   "cycle_time"]

special = st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, math.inf, -math.inf, math.nan])
values = st.one_of(st.floats(-3.0, 3.0), special)


def _plain_inside(qdot: np.ndarray, box: Box) -> bool:
    return bool(np.all(box.lower <= qdot) and np.all(qdot <= box.upper))


def _zero_at_a_zero_bound(qdot: np.ndarray, box: Box) -> bool:
    """A zero entry of ``qdot`` on a zero bound (the clip may flip the sign of the zero)."""
    return bool(np.any((qdot == 0.0) & ((box.lower == 0.0) | (box.upper == 0.0))))


@st.composite
def boxes_and_commands(draw):
    n = draw(st.integers(1, 8))
    bound = st.one_of(st.floats(-2.0, 2.0), st.sampled_from([0.0, -0.0, math.inf, -math.inf]))
    a = np.array(draw(st.lists(bound, min_size=n, max_size=n)))
    b = np.array(draw(st.lists(bound, min_size=n, max_size=n)))
    lower, upper = np.minimum(a, b), np.maximum(a, b)
    lower[lower == math.inf], upper[upper == -math.inf] = 0.0, 0.0
    qdot = np.array(draw(st.lists(values, min_size=n, max_size=n)))
    on_bound = draw(st.lists(st.sampled_from(["free", "lo", "up"]), min_size=n, max_size=n))
    for i, where in enumerate(on_bound):  # exactly on a bound: the ties of the comparisons
        if where == "lo" and math.isfinite(lower[i]):
            qdot[i] = lower[i]
        elif where == "up" and math.isfinite(upper[i]):
            qdot[i] = upper[i]
    return Box(lower, upper), qdot


@SETTINGS
@given(st.lists(values, min_size=0, max_size=9))
def test_finite_equals_isfinite_all(entries):
    qdot = np.array(entries, dtype=float)
    with np.errstate(over="ignore"):  # the float sum of huge entries overflows: exact check
        assert guard.finite(qdot) == bool(np.isfinite(qdot).all())


@SETTINGS
@given(boxes_and_commands())
def test_inside_and_finite_equal_the_comparisons(case):
    box, qdot = case
    work = np.full(qdot.size, np.nan)
    with np.errstate(over="ignore"):
        fast = guard.exactly_inside(qdot, box.lower, box.upper, work) and guard.finite(qdot)
    plain = bool(np.isfinite(qdot).all()) and _plain_inside(qdot, box)
    if fast:  # never accepts what the plain check refuses
        assert plain
    elif plain:  # refuses only a signed zero on a zero bound (the general path then decides)
        assert _zero_at_a_zero_bound(qdot, box)


@pytest.fixture(scope="module")
def panda() -> Robot:
    robot = Robot.from_example_robot_data("panda", velocity_limits=0.3)
    robot.update(Q0)
    return robot


def _stack(robot: Robot) -> Stack:
    _, p_hand = robot.frame_placement(robot.default_frame)
    hand = FrameTask("hand", robot, gain=50.0, target_position=p_hand,
                     target_orientation=[0.0, 1.0, 0.0, 0.0])
    elbow = PointTask("elbow", robot, frame="panda_link4", gain=10.0,
                      target_position=robot.point_position("panda_link4"))
    posture = PostureTask("posture", robot, target=Q0, gain=1.0)
    return Stack(robot, [("hand", [hand]), ("elbow", [elbow]), ("posture", [posture])], dt=DT)


def _scripted(kind: str):
    """A deterministic custom method: its command is a function of the box only."""

    def method(levels, box, *, gradient=None):
        lo, up = box.lower, box.upper
        qdot = {"middle": 0.5 * (lo + up), "upper": up.copy(), "lower": lo.copy(),
                "barely": up + 1e-10, "outside": up + 1.0, "nan": np.full(box.n, math.nan),
                "zeros": np.where(lo == 0.0, -0.0, np.where(up == 0.0, 0.0, 0.5 * (lo + up)))
                }[kind]
        sol = finish(qdot, levels, box, method=kind, t0=time.perf_counter())
        sol.info["where"] = "scripted"  # a method's own entry, kept before the controller's
        return sol

    method.__name__ = kind
    return method


def _controllers(panda: Robot, method):
    """The same controller twice, on two stacks of the same tasks (tasks hold state)."""
    return Controller(_stack(panda), method, fallback=("pinv",)), \
        Controller(_stack(panda), method, fallback=("pinv",))


def _assert_same_step(fast, plain) -> None:
    assert fast.qdot.tobytes() == plain.qdot.tobytes()
    assert fast.status == plain.status and fast.saturated == plain.saturated
    assert list(fast.info) == list(plain.info)
    for key in ("fallback", "raw_violation", "errors", "where"):
        assert fast.info.get(key) == plain.info.get(key), key
    assert list(fast.info)[-len(CONTROLLER_KEYS):] == CONTROLLER_KEYS


@pytest.mark.parametrize("method", ["hqp", "pinv", "middle", "upper", "lower", "barely",
                                    "outside", "nan", "zeros"])
def test_step_equals_the_general_guard_on_random_configurations(panda, monkeypatch, method):
    real = method if method in ("hqp", "pinv") else _scripted(method)
    fast_ctl, plain_ctl = _controllers(panda, real)
    rng = np.random.default_rng(7)
    qs = [Q0 + rng.uniform(-0.3, 0.3, 7) for _ in range(25)]
    for q in qs[::3]:  # joints exactly on a position limit: zero bounds (signed-zero ties)
        q[1], q[3] = panda.lower_position_limits[1], panda.upper_position_limits[3]
    qdots = [rng.uniform(-0.2, 0.2, 7) for _ in range(25)]
    fast = [fast_ctl.step(q, qdot_prev=qd) for q, qd in zip(qs, qdots)]
    fast = [(s.qdot.copy(), s) for s in fast]
    real = guard.check_command

    def general_path_only(qdot, lower, upper, **kw):  # no work array: no fast path
        return real(qdot, lower, upper, **{**kw, "work": None})

    monkeypatch.setattr(guard, "check_command", general_path_only)
    for (qdot, sol), q, qd in zip(fast, qs, qdots):
        plain = plain_ctl.step(q, qdot_prev=qd)
        assert qdot.tobytes() == plain.qdot.tobytes()
        _assert_same_step(sol, plain)


def test_a_function_method_gets_its_options_in_a_fresh_dict(panda):
    """A custom callable's options are copied once, when the method is built; every call
    gets them in a fresh dict (the callee may change it), and no options give a plain call."""
    seen = []

    def method(levels, box, *, gradient=None, **options):
        seen.append(dict(options))
        options["mutated"] = True  # the callee's own dict: the method's is not touched
        return finish(0.5 * (box.lower + box.upper), levels, box, method="m",
                      t0=time.perf_counter())

    ev = _stack(panda).evaluate(Q0)
    given = {"a": 1}
    built, weights = runtime.build_method(method, given)
    call = runtime.cycle_call(built, weights)
    call(ev)
    given["b"] = 2  # edited after construction: the method was built with {"a": 1}
    call(ev)
    runtime.cycle_call(*runtime.build_method(method))(ev)
    assert seen == [{"a": 1}, {"a": 1}, {}]
    assert built.kwargs == {"a": 1} and given == {"a": 1, "b": 2}
