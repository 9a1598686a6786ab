"""The acceleration rule at a step ``h`` below the period: ``|qdot - qdot_prev| <= a_max * h``.

``h`` (``0 < h <= dt``) flows ``Controller.cycle`` -> ``Stack.evaluate`` -> the box's
acceleration rule; the position and braking rules keep the period (controller/bounds.py). The
node passes the time between its publishes (tests/test_node_trigger.py). Oracle: the box is
recomputed here from the rules of the module doc written out (braking counted in whole
periods, not by the closed form).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller import bounds as bounds_module
from controller.bounds import CycleBounds
from controller.config import load_config
from controller.errors import InputError
from controller.runtime import Controller

ROOT = Path(__file__).resolve().parents[1]
PANDA = str(ROOT / "config" / "panda.yaml")


def _braking_speed(a, d, dt):
    """The module doc's ``b(d)``: the largest speed that stops within ``d`` braking at ``a``
    in whole periods, ``a dt (K/2 + x/(K+1))``, ``x = d/(a dt^2)``, ``K`` the largest integer
    with ``K (K+1) / 2 <= x`` (found by that condition from a guess, not by the closed form)."""
    x = d / (a * dt * dt)
    k = np.maximum(np.floor(np.sqrt(2.0 * x)) - 3.0, 0.0)  # a guess at or below K
    for _ in range(8):
        k = np.where((k + 1) * (k + 2) / 2 <= x, k + 1, k)
    assert ((k * (k + 1) / 2 <= x) & ((k + 1) * (k + 2) / 2 > x)).all()
    return a * dt * (k / 2 + x / (k + 1))


def _expected_box(q_min, q_max, v, a, dt, q, qdot_prev, h):
    """Rules 1, 4 (at step ``h``), 2, 3 (at the period) in that priority order, each clipped
    into the box of the ones before: ``upper = min(max(u, lower), upper)``, then ``lower =
    min(max(l, lower), upper)`` (for ``q`` inside its range)."""
    lower, upper = -v, v
    rules = [(qdot_prev - a * h, qdot_prev + a * h), ((q_min - q) / dt, (q_max - q) / dt),
             (-_braking_speed(a, q - q_min, dt), _braking_speed(a, q_max - q, dt))]
    for rule_lower, rule_upper in rules:
        upper = np.minimum(np.maximum(rule_upper, lower), upper)
        lower = np.minimum(np.maximum(rule_lower, lower), upper)
    return lower, upper


def _cases(rng, count, n=7):
    for _ in range(count):
        q_min = rng.uniform(-3.0, 0.0, n)
        q_max = q_min + rng.uniform(1e-2, 4.0, n)
        # inside the range, some joints near a limit
        q = q_min + rng.choice([rng.uniform(0.0, 1.0), rng.uniform(0.0, 1e-3)], n) * (q_max - q_min)
        q = np.clip(q, q_min, q_max)
        v = rng.uniform(0.1, 3.0, n)
        a = rng.uniform(0.5, 40.0, n)
        dt = float(rng.choice([1e-3, 5e-3, 1e-2]))
        qdot_prev = rng.uniform(-1.0, 1.0, n) * v
        yield q_min, q_max, v, a, dt, q, qdot_prev


@pytest.mark.parametrize("compiled", [True, False])
def test_box_at_a_shorter_step_scales_only_the_acceleration_rows(monkeypatch, compiled):
    """The box at ``h < dt`` is the box of the rules written out with the acceleration rows
    at ``h`` and the position and braking rows at the period (compiled box kernel or not);
    ``h = dt`` is the default box, to the bit."""
    if not compiled:
        monkeypatch.setattr(bounds_module, "_acceleration_box", None)
    rng = np.random.default_rng(1414)
    shorter = 0
    for q_min, q_max, v, a, dt, q, qdot_prev in _cases(rng, 300):
        cb = CycleBounds(q_min, q_max, v, dt=dt, a_max=a)
        default = cb.box(q, qdot_prev)
        default = default.lower.copy(), default.upper.copy()
        at_dt = cb.box(q, qdot_prev, h=dt)
        np.testing.assert_array_equal(at_dt.lower, default[0])
        np.testing.assert_array_equal(at_dt.upper, default[1])
        case = (q_min, q_max, v, a, dt, q, qdot_prev)
        np.testing.assert_allclose(default, _expected_box(*case, dt), rtol=0, atol=1e-9)
        for h in (dt * rng.uniform(0.01, 1.0), 0.05 * dt):
            box = cb.box(q, qdot_prev, h=h)
            lower, upper = _expected_box(*case, h)
            np.testing.assert_allclose(box.lower, lower, rtol=0, atol=1e-9)
            np.testing.assert_allclose(box.upper, upper, rtol=0, atol=1e-9)
            assert (box.lower <= box.upper).all()
            # the acceleration rule at h holds on the whole box (qdot_prev inside [-V, V])
            step = np.maximum(np.abs(box.lower - qdot_prev), np.abs(box.upper - qdot_prev))
            assert (step <= a * h * (1 + 1e-12) + 1e-15).all()
            shorter += not np.array_equal(box.upper - box.lower, default[1] - default[0])
    assert shorter > 300  # the shorter step changed the box in most cases


def test_bad_step_is_rejected_with_its_name():
    cb = CycleBounds([-1.0], [1.0], 1.0, dt=0.01, a_max=5.0)
    for bad in (0.0, -1e-3, 0.02, float("nan"), float("inf")):
        with pytest.raises(InputError, match=r"\bh\b"):
            cb.box([0.0], [0.0], h=bad)


def test_controller_cycle_respects_the_acceleration_rule_at_its_step():
    """Panda (config/panda.yaml, a_max 10 rad/s^2): every guarded command of a cycle at step
    ``h`` is within ``a_max * h`` of the previous one, and inside its box."""
    cfg = load_config(PANDA)
    ctrl = Controller.from_config(cfg)
    a = ctrl.stack.acceleration_limits
    v = ctrl.stack.velocity_limits
    dt = ctrl.dt
    rng = np.random.default_rng(7)
    binding = 0
    for _ in range(60):
        q = cfg.q0 + rng.normal(0.0, 0.1, ctrl.n)
        qdot_prev = rng.uniform(-0.5, 0.5, ctrl.n) * v
        h = dt * rng.uniform(0.05, 1.0)
        result = ctrl.cycle(q, qdot_prev=qdot_prev, h=h)
        step = np.abs(result.qdot - qdot_prev)
        assert (step <= a * h + 1e-9).all(), (h, step.max(), (a * h).max())
        assert result.box.contains(result.qdot)
        binding += bool((step > 0.99 * a * h).any())
    assert binding > 10  # the rule bound in many cycles: the check is not vacuous
