"""The per-cycle joint-velocity box: rules, priorities and the never-empty guarantee."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.bounds import CycleBounds, cycle_box
from controller.errors import InputError
from controller.problem import Box

SETTINGS = settings(derandomize=True, deadline=None, max_examples=300)


@st.composite
def joint_cases(draw, *, inside: bool | None = None, with_acc: bool = True):
    """(q, q_min, q_max, v_max, a_max, qdot_prev, dt) for n joints, in arbitrary states."""
    n = draw(st.integers(1, 7))
    fl = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    q_min = np.array(draw(st.lists(fl(-3.0, 0.0), min_size=n, max_size=n)))
    width = np.array(draw(st.lists(fl(1e-3, 4.0), min_size=n, max_size=n)))
    q_max = q_min + width
    if inside is True:
        frac = np.array(draw(st.lists(fl(0.0, 1.0), min_size=n, max_size=n)))
        q = q_min + frac * width
    elif inside is False:
        out = np.array(draw(st.lists(fl(1e-6, 2.0), min_size=n, max_size=n)))
        side = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        q = np.where(side, q_max + out, q_min - out)
    else:
        q = np.array(draw(st.lists(fl(-5.0, 5.0), min_size=n, max_size=n)))
    v_max = np.array(draw(st.lists(fl(0.05, 5.0), min_size=n, max_size=n)))
    a_max = np.array(draw(st.lists(fl(0.1, 50.0), min_size=n, max_size=n))) if with_acc else None
    qdot_prev = np.array(draw(st.lists(fl(-6.0, 6.0), min_size=n, max_size=n))) \
        if with_acc and draw(st.booleans()) else None
    dt = draw(st.sampled_from([1e-3, 2e-3, 1e-2, 0.1]))
    return q, q_min, q_max, v_max, a_max, qdot_prev, dt


def _box(case, **kw):
    q, q_min, q_max, v_max, a_max, qdot_prev, dt = case
    return cycle_box(q, dt=dt, q_min=q_min, q_max=q_max, v_max=v_max, a_max=a_max,
                     qdot_prev=qdot_prev, **kw)


@SETTINGS
@given(joint_cases())
def test_box_is_never_empty_and_within_velocity_limits(case):
    box = _box(case)
    v_max = case[3]
    assert np.all(box.lower <= box.upper)
    assert np.all(box.lower >= -v_max) and np.all(box.upper <= v_max)


@SETTINGS
@given(joint_cases(inside=True), st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7))
def test_integrating_inside_the_box_never_leaves_the_range(case, frac):
    q, q_min, q_max, *_, dt = case
    box = _box(case)
    qdot = box.lower + np.array(frac[: q.size]) * (box.upper - box.lower)
    for candidate in (qdot, box.lower, box.upper):
        q_next = q + candidate * dt
        tol = 1e-12 * (1.0 + np.abs(q))
        assert np.all(q_next <= q_max + tol) and np.all(q_next >= q_min - tol)


@SETTINGS
@given(joint_cases(inside=False))
def test_a_joint_beyond_its_limit_may_only_move_back(case):
    q, q_min, q_max, v_max, *_, dt = case
    box = _box(case)
    above, below = q > q_max, q < q_min
    assert np.all(box.upper[above] < 0.0) and np.all(box.lower[below] > 0.0)
    # sent back at least at the one-period rate, capped at the velocity limit
    back_up = np.maximum((q_max - q)[above] / dt, -v_max[above])
    back_lo = np.minimum((q_min - q)[below] / dt, v_max[below])
    assert np.all(box.upper[above] <= back_up * (1 - 1e-12))
    assert np.all(box.lower[below] >= back_lo * (1 - 1e-12))
    assert np.all(box.lower >= -v_max) and np.all(box.upper <= v_max)


@SETTINGS
@given(joint_cases())
def test_acceleration_limits_hold_whenever_compatible(case):
    q, q_min, q_max, v_max, a_max, qdot_prev, dt = case
    if qdot_prev is None:
        qdot_prev = np.zeros(q.size)
    without = _box((q, q_min, q_max, v_max, a_max, None, dt))  # rules 1-3 only
    box = _box((q, q_min, q_max, v_max, a_max, qdot_prev, dt))
    acc_lo, acc_up = qdot_prev - a_max * dt, qdot_prev + a_max * dt
    fits = (np.maximum(acc_lo, without.lower) <= np.minimum(acc_up, without.upper))
    # compatible: the box is exactly the intersection, so inside the acceleration window
    np.testing.assert_allclose(box.lower[fits], np.maximum(acc_lo, without.lower)[fits])
    np.testing.assert_allclose(box.upper[fits], np.minimum(acc_up, without.upper)[fits])
    # not compatible: the box is the point of rules 1-3 nearest to the acceleration window
    for i in np.flatnonzero(~fits):
        assert box.lower[i] == box.upper[i]
        nearest = without.upper[i] if acc_lo[i] > without.upper[i] else without.lower[i]
        assert box.lower[i] == pytest.approx(nearest)


@SETTINGS
@given(joint_cases(inside=True, with_acc=False))
def test_without_acceleration_limits_the_box_is_position_and_velocity(case):
    q, q_min, q_max, v_max, _, _, dt = case
    box = _box(case)
    np.testing.assert_allclose(box.lower, np.maximum((q_min - q) / dt, -v_max))
    np.testing.assert_allclose(box.upper, np.minimum((q_max - q) / dt, v_max))


def test_shaped_bounds_formula_in_range():
    """max((q_min - q)/dt, -V, -sqrt(2 A (q - q_min))) and its mirror, term by term."""
    q_min, q_max = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    q = np.array([0.0, 0.995, -0.9])
    v, a, dt = np.array([2.0, 2.0, 2.0]), np.array([10.0, 100.0, 0.5]), 0.01
    box = cycle_box(q, dt=dt, q_min=q_min, q_max=q_max, v_max=v, a_max=a)
    expected_up = np.minimum.reduce([(q_max - q) / dt, v, np.sqrt(2 * a * (q_max - q))])
    expected_lo = np.maximum.reduce([(q_min - q) / dt, -v, -np.sqrt(2 * a * (q - q_min))])
    np.testing.assert_allclose(box.upper, expected_up)
    np.testing.assert_allclose(box.lower, expected_lo)
    # joint 1: the one-period position rule is the tightest (0.5), joint 2: braking (0.316)
    assert box.upper[1] == pytest.approx(0.5) and box.lower[2] == pytest.approx(-np.sqrt(0.1))


def test_priorities_on_a_fast_joint_near_its_limit():
    """Braking beats acceleration: a joint at 0.9 rad/s, 1 cm from the limit, must brake hard."""
    box = cycle_box([1.99], dt=0.01, q_min=[-2.0], q_max=[2.0], v_max=[1.0], a_max=[5.0],
                    qdot_prev=[0.9])
    assert box.lower[0] == box.upper[0] == pytest.approx(np.sqrt(2 * 5.0 * 0.01))


def test_margin_shrinks_the_range_and_infinite_limits_are_free():
    box = cycle_box([0.95, 0.0], dt=0.1, q_min=[-1.0, -np.inf], q_max=[1.0, np.inf],
                    v_max=[10.0, np.inf], a_max=[np.inf, 3.0], qdot_prev=[0.0, 1.0], margin=0.1)
    assert box.upper[0] == pytest.approx(-0.5)  # beyond 1 - 0.1: moves back
    assert box.lower[0] == pytest.approx(-10.0)  # (−0.9 − 0.95)/0.1 = −18.5, capped at V
    np.testing.assert_allclose([box.lower[1], box.upper[1]], [0.7, 1.3])


def test_cycle_bounds_reuses_its_arrays_and_matches_cycle_box():
    rng = np.random.default_rng(3)
    lo, hi = -np.ones(7), np.ones(7)
    cb = CycleBounds(lo, hi, 1.5, dt=1e-3, a_max=20.0)
    first = cb.box(np.zeros(7), np.zeros(7))
    lower_id = id(first.lower)
    for _ in range(20):
        q, qd = rng.uniform(-1.2, 1.2, 7), rng.uniform(-2, 2, 7)
        box = cb.box(q, qd)
        ref = cycle_box(q, dt=1e-3, q_min=lo, q_max=hi, v_max=1.5, a_max=20.0, qdot_prev=qd)
        assert box is first and id(box.lower) == lower_id
        np.testing.assert_array_equal(box.lower, ref.lower)
        np.testing.assert_array_equal(box.upper, ref.upper)
        assert isinstance(ref, Box) and ref.lower is not box.lower


def test_closed_loop_with_adversarial_commands_stays_in_range():
    """Always command the upper bound: the joint stops at its limit, never beyond."""
    cb = CycleBounds([-1.0], [1.0], 2.0, dt=1e-3, a_max=10.0)
    q, qd = np.array([0.0]), np.array([0.0])
    for _ in range(3000):
        qd = cb.box(q, qd).upper.copy()
        q = q + qd * 1e-3
        assert q[0] <= 1.0 + 1e-12
    assert q[0] == pytest.approx(1.0, abs=1e-3) and abs(qd[0]) < 0.2


def test_from_robot_uses_the_robot_limits(planar_arm):
    robot = planar_arm(2, position_limits=[[-1.0, 1.0], [-2.0, 2.0]], velocity_limits=[1.0, 2.0],
                       acceleration_limits=[5.0, 5.0])
    box = CycleBounds.from_robot(robot, dt=0.01).box([0.9995, 0.0], [0.04, 0.0])
    # joint 1: position (0.05) < braking (0.0707), acceleration window [-0.01, 0.09] compatible
    assert box.upper[0] == pytest.approx(0.05) and box.lower[0] == pytest.approx(-0.01)
    np.testing.assert_allclose([box.lower[1], box.upper[1]], [-0.05, 0.05])  # A dt
    free = CycleBounds.from_robot(robot, dt=0.01, use_acceleration=False).box([0.0, 0.0])
    np.testing.assert_allclose(free.upper, [1.0, 2.0])


@pytest.mark.parametrize("kwargs, what", [
    ({"dt": 0.0}, "dt"),
    ({"v_max": [1.0, -1.0]}, "v_max"),
    ({"a_max": [1.0, 0.0]}, "a_max"),
    ({"q_min": [0.0, 0.5], "q_max": [1.0, 0.4]}, "position limits"),
    ({"margin": 0.6}, "position limits"),
    ({"margin": -0.1}, "margin"),
    ({"v_max": [1.0, 1.0, 1.0]}, "v_max"),
])
def test_bad_limits_are_rejected_with_the_name(kwargs, what):
    args = {"dt": 0.01, "q_min": [-0.5, -0.5], "q_max": [0.5, 0.5], "v_max": [1.0, 1.0]} | kwargs
    with pytest.raises(InputError) as err:
        CycleBounds(args.pop("q_min"), args.pop("q_max"), args.pop("v_max"), **args)
    assert err.value.what == what


def test_bad_cycle_inputs_are_rejected():
    cb = CycleBounds([-1.0, -1.0], [1.0, 1.0], 1.0, dt=0.01, a_max=1.0)
    with pytest.raises(InputError, match="q"):
        cb.box([0.0])
    with pytest.raises(InputError, match="qdot_prev"):
        cb.box([0.0, 0.0], [np.nan, 0.0])
