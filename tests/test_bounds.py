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


def _bounds_of(case, **kw):
    """(the box of ``case``, the joints whose position / braking rule conflicted with the
    acceleration rule)."""
    q, q_min, q_max, v_max, a_max, qdot_prev, dt = case
    cb = CycleBounds(q_min, q_max, v_max, dt=dt, a_max=a_max, **kw)
    box = cb.box(q, qdot_prev)
    return Box(box.lower, box.upper), cb.conflicts


@SETTINGS
@given(joint_cases(inside=True), st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7))
def test_integrating_inside_the_box_never_leaves_the_range_without_a_conflict(case, frac):
    """Every joint whose rules did not conflict with the acceleration rule stays in range over
    the next period (the conflicting ones are listed, and brake at A instead)."""
    q, q_min, q_max, *_, dt = case
    box, conflicts = _bounds_of(case)
    fine = np.ones(q.size, dtype=bool)
    fine[list(conflicts)] = False
    qdot = box.lower + np.array(frac[: q.size]) * (box.upper - box.lower)
    for candidate in (qdot, box.lower, box.upper):
        q_next = q + candidate * dt
        tol = 1e-12 * (1.0 + np.abs(q))
        assert np.all((q_next <= q_max + tol)[fine]) and np.all((q_next >= q_min - tol)[fine])


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.sampled_from([1e-3, 2e-3, 1e-2]))
def test_an_arm_that_follows_its_commands_never_meets_a_conflict(seed, dt):
    """From rest inside the range, any command inside each cycle's box, integrated exactly:
    no rule ever conflicts, the range and the acceleration bound always hold."""
    rng = np.random.default_rng(seed)
    n = 4
    q_min = rng.uniform(-2.0, -0.01, n)
    q_max = q_min + rng.uniform(0.01, 3.0, n)
    v_max, a_max = rng.uniform(0.1, 3.0, n), rng.uniform(0.5, 40.0, n)
    cb = CycleBounds(q_min, q_max, v_max, dt=dt, a_max=a_max)
    q, qd = q_min + rng.uniform(0.0, 1.0, n) * (q_max - q_min), np.zeros(n)
    for _ in range(300):
        box = cb.box(q, qd)
        assert cb.conflicts == ()
        pick = rng.choice(3, n)  # lower bound, upper bound or a random point: adversarial
        new = np.where(pick == 0, box.lower, np.where(pick == 1, box.upper, box.lower
                       + rng.uniform(0.0, 1.0, n) * (box.upper - box.lower)))
        assert np.all(np.abs(new - qd) <= a_max * dt * (1 + 1e-12) + 1e-15)
        qd = new
        q = q + qd * dt
        tol = 1e-12 * (1.0 + np.abs(q))
        assert np.all(q <= q_max + tol) and np.all(q >= q_min - tol)


@SETTINGS
@given(joint_cases(inside=False))
def test_a_joint_beyond_its_limit_may_only_move_back(case):
    """Sent back at the one-period rate, capped at the velocity limit and, when the previous
    command is known, at the acceleration bound from it (the joint brakes first: reported)."""
    q, q_min, q_max, v_max, a_max, qdot_prev, dt = case
    box, conflicts = _bounds_of(case)
    above, below = q > q_max, q < q_min
    back_up = np.maximum((q_max - q)[above] / dt, -v_max[above])
    back_lo = np.minimum((q_min - q)[below] / dt, v_max[below])
    if qdot_prev is not None:  # the acceleration window, inside the velocity limits
        acc_lo = np.clip(qdot_prev - a_max * dt, -v_max, v_max)
        acc_up = np.clip(qdot_prev + a_max * dt, -v_max, v_max)
        back_up = np.maximum(back_up, acc_lo[above])
        back_lo = np.minimum(back_lo, acc_up[below])
        movable_up, movable_lo = acc_lo[above] < 0.0, acc_up[below] > 0.0
        stuck = np.flatnonzero(above)[~movable_up].tolist() + \
            np.flatnonzero(below)[~movable_lo].tolist()
        assert set(stuck) <= set(conflicts)
    else:
        movable_up, movable_lo = np.ones(above.sum(), bool), np.ones(below.sum(), bool)
    assert np.all(box.upper[above][movable_up] < 0.0)
    assert np.all(box.lower[below][movable_lo] > 0.0)
    assert np.all(box.upper[above] <= back_up + 1e-12 * (1 + np.abs(back_up)))
    assert np.all(box.lower[below] >= back_lo - 1e-12 * (1 + np.abs(back_lo)))


@SETTINGS
@given(joint_cases())
def test_acceleration_limits_always_hold(case):
    """Velocity first, then acceleration: the box always lies in the acceleration window
    (clipped to the velocity limits). Where rules 2-3 fit in it, the box is their
    intersection; where they do not, the box is the point of the window nearest to them and
    the joint is reported as a conflict."""
    q, q_min, q_max, v_max, a_max, qdot_prev, dt = case
    if qdot_prev is None:
        qdot_prev = np.zeros(q.size)
    without, _ = _bounds_of((q, q_min, q_max, v_max, a_max, None, dt))  # rules 1-3 only
    box, conflicts = _bounds_of((q, q_min, q_max, v_max, a_max, qdot_prev, dt))
    acc_lo = np.clip(qdot_prev - a_max * dt, -v_max, v_max)
    acc_up = np.clip(qdot_prev + a_max * dt, -v_max, v_max)
    assert np.all(box.lower >= acc_lo) and np.all(box.upper <= acc_up)
    fits = (np.maximum(acc_lo, without.lower) <= np.minimum(acc_up, without.upper))
    np.testing.assert_allclose(box.lower[fits], np.maximum(acc_lo, without.lower)[fits])
    np.testing.assert_allclose(box.upper[fits], np.minimum(acc_up, without.upper)[fits])
    assert set(np.flatnonzero(~fits).tolist()) <= set(conflicts)
    for i in np.flatnonzero(~fits):
        assert box.lower[i] == box.upper[i]
        nearest = acc_lo[i] if acc_lo[i] > without.upper[i] else acc_up[i]
        assert box.lower[i] == pytest.approx(nearest)


@SETTINGS
@given(joint_cases(inside=True, with_acc=False))
def test_without_acceleration_limits_the_box_is_position_and_velocity(case):
    q, q_min, q_max, v_max, _, _, dt = case
    box = _box(case)
    np.testing.assert_allclose(box.lower, np.maximum((q_min - q) / dt, -v_max))
    np.testing.assert_allclose(box.upper, np.minimum((q_max - q) / dt, v_max))


def _stops_within(v, d, a, dt):
    """Braking from ``v`` at ``a`` in whole periods of ``dt`` travels at most ``d``."""
    travelled = 0.0
    while v > 0.0:
        travelled += v * dt
        v -= a * dt
    return travelled <= d * (1 + 1e-12)


def _braking(a, d, dt):
    """The largest speed from which braking at A in whole periods stops within d, found by
    bisection on the simulated stop (an oracle independent of the closed form)."""
    out = []
    for a_i, d_i in zip(np.broadcast_to(a, np.shape(d)).tolist(), np.atleast_1d(d).tolist()):
        lo, hi = 0.0, 1.0 + 2.0 * np.sqrt(2 * a_i * max(d_i, 0.0))
        for _ in range(100 if d_i > 0.0 else 0):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _stops_within(mid, d_i, a_i, dt) else (lo, mid)
        out.append(lo)
    return np.array(out)


def test_shaped_bounds_formula_in_range():
    """max((q_min - q)/dt, -V, -b(q - q_min)) and its mirror, term by term."""
    q_min, q_max = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    q = np.array([0.0, 0.995, -0.9])
    v, a, dt = np.array([2.0, 2.0, 2.0]), np.array([10.0, 100.0, 0.5]), 0.01
    box = cycle_box(q, dt=dt, q_min=q_min, q_max=q_max, v_max=v, a_max=a)
    expected_up = np.minimum.reduce([(q_max - q) / dt, v, _braking(a, q_max - q, dt)])
    expected_lo = np.maximum.reduce([(q_min - q) / dt, -v, -_braking(a, q - q_min, dt)])
    np.testing.assert_allclose(box.upper, expected_up)
    np.testing.assert_allclose(box.lower, expected_lo)
    # joint 1: the one-period position rule is the tightest (0.5), joint 2: braking (0.3137)
    assert box.upper[1] == pytest.approx(0.5)
    assert -box.lower[2] == pytest.approx(np.sqrt(0.1), abs=0.5 * 0.5 * 0.01)  # ~sqrt(2 A d)


def test_acceleration_beats_position_on_a_fast_joint_near_its_limit():
    """A joint at 0.9 rad/s, 1 cm from the limit cannot stop there at A: it brakes at A (no
    velocity jump), and the conflict is reported."""
    cb = CycleBounds([-2.0], [2.0], [1.0], dt=0.01, a_max=[5.0])
    box = cb.box([1.99], [0.9])
    assert box.lower[0] == box.upper[0] == pytest.approx(0.9 - 5.0 * 0.01)
    assert cb.conflicts == (0,)
    cb.box([0.0], [0.9])
    assert cb.conflicts == ()  # per cycle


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
        assert cb.conflicts == ()  # it follows its commands: the rules never conflict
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
