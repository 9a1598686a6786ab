"""The one guard (controller.guard): finite, inside the box, acceleration step; the fast path
against the general one; and the runtime and the node calling the same function."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_node_safety import PANDA

from controller import guard
from controller.config import load_config
from controller.guard import PASSED, Verdict, box_excess, check_command, finite, step_excess
from controller.node.node import ControlNode, NodeOptions
from controller.node.safety import command_is_safe
from controller.node.session import free_tcp_port, node_settings
from controller.node.wire import JointState
from controller.problem import Box
from controller.robot import Robot
from controller.runtime import Controller
from controller.stack import Stack
from tasks import FrameTask

LO, HI = np.array([-1.0, -0.5, 0.0]), np.array([1.0, 0.5, 0.0])
EPS = 2.0**-20  # exact in binary: 1.0 + EPS - 1.0 == EPS
SETTINGS = settings(derandomize=True, deadline=None, max_examples=300)


def work() -> np.ndarray:
    return np.full(3, np.nan)  # the scratch array's contents never matter


# ---------------------------------------------------------------- finite
@pytest.mark.parametrize("entries, expected", [
    ([], True), ([0.0, -0.0, 5e-324], True), ([1e308, 1e308, 1e308], True),  # the sum overflows
    ([math.nan], False), ([0.0, math.inf], False), ([-math.inf, 1.0], False),
    ([1e308, 1e308, math.nan], False),
])
def test_finite(entries, expected):
    with np.errstate(over="ignore"):
        assert finite(np.array(entries, dtype=float)) is expected


# ---------------------------------------------------------------- inside the box
@pytest.mark.parametrize("qdot", [[0.0, 0.0, 0.0], [1.0, -0.5, 0.0], [-1.0, 0.5, -0.0]])
def test_inside_and_exactly_on_a_bound_passes_on_both_paths(qdot):
    qdot = np.array(qdot)
    assert check_command(qdot, LO, HI, work=work()) is PASSED
    assert check_command(qdot, LO, HI) == (True, 0.0, "")
    assert check_command(qdot, LO, HI, tol=0.0) == (True, 0.0, "")
    assert command_is_safe(qdot, LO, HI, tol=0.0) and Box(LO, HI).contains(qdot, tol=0.0)


def test_signed_zero_on_a_zero_bound_passes():
    """The clip may give -0.0 for 0.0: the fast test says no, the general path decides yes."""
    for z in (0.0, -0.0):
        qdot = np.array([0.0, 0.0, z])
        assert check_command(qdot, LO, np.array([1.0, 0.5, -0.0]), tol=0.0, work=work()).passed


@pytest.mark.parametrize("bad, reason", [
    ([math.nan, 0.0, 0.0], "non-finite qdot"),
    ([0.0, math.inf, 0.0], "non-finite qdot"),
    ([0.0, 0.0], "qdot of shape (2,)"),
    ([[0.0, 0.0, 0.0]], "qdot of shape (1, 3)"),
])
def test_non_finite_or_wrong_shape_fails_with_infinite_excess(bad, reason):
    for w in (None, work()):
        v = check_command(np.array(bad), LO, HI, work=w)
        assert v == Verdict(False, math.inf, reason)
    assert not command_is_safe(np.array(bad), LO, HI)


def test_inf_fails_even_inside_an_infinite_bound():
    inf = np.full(3, math.inf)
    qdot = np.array([math.inf, 0.0, 0.0])
    assert check_command(qdot, -inf, inf, work=work()) == (False, math.inf, "non-finite qdot")
    assert check_command(np.array([1e308, 0.0, 0.0]), -inf, inf, work=work()) is PASSED


def test_the_tolerance_is_inclusive():
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    at_tol = np.array([1.0 + EPS, 0.0, -1.0 - EPS])
    assert box_excess(at_tol, lo, hi) == EPS
    assert check_command(at_tol, lo, hi, tol=EPS, work=work()) == (True, EPS, "")
    assert check_command(at_tol, lo, hi, tol=EPS / 2) == (False, EPS, "outside the box by 9.54e-07")
    assert check_command(at_tol, lo, hi, tol=0.0).reason.startswith("outside the box by")
    assert Box(lo, hi).contains(at_tol, tol=EPS) and not Box(lo, hi).contains(at_tol, tol=0.0)


def test_lists_are_checked_like_arrays():
    assert check_command([0.5, 0.0, 0.0], LO, HI, work=work()) == (True, 0.0, "")
    assert check_command([2.0, 0.0, 0.0], LO, HI).excess == 1.0


def test_box_excess_reads_zero_with_a_nan():
    """Box.violation's rule, as before the guard module: a NaN entry propagates through the
    maximum and compares False, so the excess reads 0.0 (the guard checks finiteness first)."""
    assert box_excess(np.array([math.nan, 0.0, 0.0]), LO, HI) == 0.0
    assert box_excess(np.array([math.nan, 2.0, 0.0]), LO, HI) == 0.0
    assert check_command(np.array([math.nan, 2.0, 0.0]), LO, HI).excess == math.inf
    assert Box(LO, HI).violation(np.array([0.0, -1.0, 0.25])) == 0.5


# ---------------------------------------------------------------- the acceleration step
def test_a_step_of_exactly_a_dt_passes_without_tolerance():
    a, dt = 10.0, 1e-3
    max_step = np.full(3, a * dt)
    previous = np.zeros(3)
    qdot = np.array([a * dt, -a * dt, 0.0])
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    assert check_command(qdot, lo, hi, tol=0.0, previous=previous, max_step=max_step,
                         work=work()) is PASSED
    assert check_command(qdot, lo, hi, tol=0.0, previous=previous, max_step=max_step).passed
    assert step_excess(qdot, previous, max_step) == 0.0


def test_a_step_beyond_a_dt_passes_only_within_the_tolerance():
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    previous, max_step = np.array([0.5, 0.0, 0.0]), np.full(3, 0.25)
    qdot = np.array([0.75 + EPS, 0.0, 0.0])  # a step of 0.25 + EPS, exactly
    assert step_excess(qdot, previous, max_step) == EPS
    kw = {"previous": previous, "max_step": max_step}
    assert check_command(qdot, lo, hi, tol=EPS, work=work(), **kw) == (True, 0.0, "")
    v = check_command(qdot, lo, hi, tol=0.0, work=work(), **kw)
    assert not v.passed and v.excess == EPS and "changed by" in v.reason
    assert not command_is_safe(qdot, lo, hi, tol=0.0, **kw)
    assert command_is_safe(qdot, lo, hi, tol=0.0)  # no previous command: the box only


def test_an_infinite_max_step_does_not_limit():
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    qdot, previous = np.array([1.0, -1.0, 0.0]), np.array([-1.0, 1.0, 0.0])
    max_step = np.array([math.inf, math.inf, 0.0])
    assert check_command(qdot, lo, hi, previous=previous, max_step=max_step,
                         work=work()) is PASSED


# ---------------------------------------------------------------- fast path == general path
values = st.one_of(st.floats(-2.0, 2.0),
                   st.sampled_from([0.0, -0.0, 1.0, -1.0, 1.0 + EPS, math.inf, math.nan]))


@SETTINGS
@given(st.lists(values, min_size=3, max_size=3), st.lists(st.floats(-1.0, 1.0), min_size=3,
                                                           max_size=3),
       st.sampled_from([None, 0.0, 0.25, math.inf]), st.sampled_from([0.0, 1e-9, EPS]))
def test_the_fast_path_decides_as_the_general_path(qdot, previous, step, tol):
    qdot, lo, hi = np.array(qdot), np.full(3, -1.0), np.full(3, 1.0)
    kw = {} if step is None else {"previous": np.array(previous), "max_step": np.full(3, step)}
    with np.errstate(invalid="ignore", over="ignore"):
        fast = check_command(qdot, lo, hi, tol=tol, work=work(), **kw)
        plain = check_command(qdot, lo, hi, tol=tol, **kw)
        assert fast == plain
        finite_ = bool(np.isfinite(qdot).all())
        inside = finite_ and bool((np.maximum(lo - qdot, qdot - hi) <= tol).all())
        if step is not None and inside:
            inside = bool((np.abs(qdot - kw["previous"]) - kw["max_step"] <= tol).all())
    assert fast.passed == inside


# ---------------------------------------------------------------- one function for all
def _spy(monkeypatch):
    calls = []
    real = guard.check_command

    def spy(qdot, lower, upper, **kw):
        calls.append(kw)
        return real(qdot, lower, upper, **kw)

    monkeypatch.setattr(guard, "check_command", spy)
    return calls


def test_the_runtime_calls_the_guard(monkeypatch):
    robot = Robot.from_dh([{"alpha": 0, "a": 0.5, "d": 0}] * 4, velocity_limits=[4, 2, 1, 1])
    task = FrameTask("ee", robot, axes=["x", "y"], gain=0.0, twist=[0.0, 10.0])
    ctrl = Controller(Stack(robot, [("ee", [task])], dt=0.01), "pinv", fallback=["sns"])
    calls = _spy(monkeypatch)
    result = ctrl.cycle(np.zeros(4))  # pinv leaves the box, sns passes: two verdicts
    assert result.fallback == "sns" and len(calls) == 2
    assert all(kw["tol"] == ctrl.guard_tolerance and "previous" not in kw for kw in calls)


def test_a_rejection_by_the_guard_is_a_fallback(monkeypatch):
    """What the guard function says decides: a patched guard that refuses the configured
    method's command sends the cycle down the fallback chain."""
    robot = Robot.from_dh([{"alpha": 0, "a": 0.5, "d": 0}] * 4, velocity_limits=[4, 2, 1, 1])
    task = FrameTask("ee", robot, axes=["x", "y"], gain=0.0, twist=[0.0, 10.0])
    ctrl = Controller(Stack(robot, [("ee", [task])], dt=0.01), "sns", fallback=["zero"])
    real, seen = guard.check_command, []

    def refuse_first(qdot, lower, upper, **kw):
        seen.append(1)
        return Verdict(False, 7.0, "refused") if len(seen) == 1 else real(qdot, lower, upper, **kw)

    monkeypatch.setattr(guard, "check_command", refuse_first)
    result = ctrl.cycle(np.zeros(4))
    assert result.fallback == "zero" and result.errors == ("sns: refused",)
    assert result.raw_violation == 7.0


def test_the_node_calls_the_same_guard(monkeypatch):
    real, port = guard.check_command, free_tcp_port()
    with node_settings(port).open() as session:
        node = ControlNode(Controller.from_config(load_config(PANDA)), session,
                           NodeOptions(namespace="redctl/guardtest"))
        try:
            q = np.array(load_config(PANDA).q0, dtype=float)
            node._state = (JointState(time.time_ns(), q), time.perf_counter())
            calls = _spy(monkeypatch)
            cmd, sol = node.cycle()
            assert sol is not None and cmd.status == sol.status and type(cmd.status) is str
            # the runtime's verdict(s), then the node's own, with the acceleration step
            assert len(calls) >= 2 and "previous" not in calls[0]
            node_kw = calls[-1]
            assert node_kw["previous"] is not None
            np.testing.assert_array_equal(node_kw["max_step"], node._max_step)
            assert node.last_result is not None and node.last_result.solution is sol

            def refuse(qdot, lower, upper, **kw):  # the node's check refuses
                if "previous" in kw:
                    return Verdict(False, 1.0, "refused")
                return real(qdot, lower, upper, **kw)

            monkeypatch.setattr(guard, "check_command", refuse)
            node._state = (JointState(time.time_ns(), q), time.perf_counter())
            cmd, _ = node.cycle()
            assert cmd.status == "guard_rejected" and node.counters["guard_rejected"] == 1
        finally:
            node.close()


def test_a_status_member_encodes_as_its_plain_string_on_both_wires():
    """The node publishes ``str(status)``; the member itself would give the same bytes."""
    from controller.node.wire import Command
    from controller.problem import SCALED

    def cmd(status):
        return Command(seq=3, stamp_ns=5, qdot=np.array([0.1, -0.2]), status=status,
                       scales=np.array([1.0, 0.5]), state_stamp_ns=4)

    for wire in ("zenoh-ext", "json"):
        assert cmd(SCALED).encode(wire) == cmd("scaled").encode(wire) == cmd(str(SCALED)).encode(wire)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_into_box_projects_round_off_and_reports_the_margins(seed):
    """The methods' last step (hqp and sns): against an independent clip, bit for bit."""
    from controller.guard import into_box

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 9))
    lower, upper = -rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 1.0, n)
    qdot = rng.uniform(-1.1, 1.1, n)
    x, margin, closest, raw = into_box(qdot, lower, upper)
    clipped = np.clip(qdot, lower, upper)
    np.testing.assert_array_equal(x, clipped)
    np.testing.assert_array_equal(margin, np.minimum(clipped - lower, upper - clipped))
    assert closest == margin.min()
    assert raw == float(np.max(np.abs(clipped - qdot)))  # sns's box_correction, as it was
    if raw == 0.0:
        assert x is qdot  # inside: the point itself, not a copy
