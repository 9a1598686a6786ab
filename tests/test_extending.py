"""The recipes of docs/extending.md, run: a task, a method and a QP backend added to redctl.

Every ``python`` block of docs/extending.md is a verbatim excerpt of this file and its
``yaml`` block is ``STACK`` (``test_the_recipes_are_excerpts_of_this_file``), so the recipes
are exactly what runs here. Each recipe keeps its own imports next to its code.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from controller import Box, ConfigError, Controller, Level, hqp, load_config
from controller import qp as qp_registry
from controller.methods import REGISTRY
from controller.qp import get_backend
from tasks import TASK_TYPES

DOC = Path(__file__).resolve().parents[1] / "docs" / "extending.md"
ROOT = DOC.parents[1]

# --- recipe 1: a task ---------------------------------------------------------------------

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from tasks import _common as c
from tasks.base import Task


class DistanceTask(Task):
    """Keep a frame's origin at ``radius`` [m] from a fixed point ``center`` (one row).

    error = radius - |p - center|; J = u' J_p with u = (p - center) / |p - center| and J_p the
    frame's world-aligned linear Jacobian. Run-time target: ``radius`` (1 float, m).
    """

    target_fields: ClassVar[Mapping[str, int]] = {"radius": 1}

    def __init__(self, name, robot, *, center, radius, frame=None, gain=1.0):
        super().__init__(name, gain=c.check_gain(gain))
        self.frame = robot.default_frame if frame is None else frame
        robot.frame_id(self.frame)  # an unknown frame raises UnknownNameError, names listed
        self.center = c.vector(center, 3, "center")
        self.radius = c.number(radius, "radius", minimum=0.0)

    @property
    def dim(self):
        return 1

    def _offset(self, robot):
        d = robot.point_position(self.frame) - self.center
        return d, max(float(np.linalg.norm(d)), 1e-9)

    def error(self, robot):
        return np.array([self.radius - self._offset(robot)[1]])

    def jacobian(self, robot):
        d, dist = self._offset(robot)
        return (d / dist @ robot.point_jacobian(self.frame)).reshape(1, -1)

    def _apply_target(self, key, value):
        self.radius = float(value[0])


def test_distance_task_jacobian_matches_finite_differences(panda):
    task = DistanceTask("reach", panda, center=[0.3, 0.2, 0.4], radius=0.3)
    rng, h = np.random.default_rng(0), 1e-6
    for _ in range(5):
        q, u = panda.random_configuration(rng), rng.normal(size=panda.n)
        panda.update(q + h * u)
        e_plus = task.error(panda)
        panda.update(q - h * u)
        e_minus = task.error(panda)
        panda.update(q)
        np.testing.assert_allclose((e_plus - e_minus) / (2 * h), -task.jacobian(panda) @ u,
                                   atol=1e-6)


STACK = {
    "robot": {"model": "panda"},
    "control": {"rate_hz": 100},
    "stack": [{"name": "reach", "tasks": [{"type": "distance", "name": "reach",
                                           "center": [0.3, 0.2, 0.4], "radius": 0.3,
                                           "gain": 5}]}],
    "method": "hqp",
    "q0": [0, "-pi/4", 0, "-3*pi/4", 0, "pi/2", "pi/4"],
}


def test_distance_task_from_yaml_in_a_closed_loop(monkeypatch):
    # in the repository: the entry "distance": DistanceTask in tasks/__init__.py TASK_TYPES
    monkeypatch.setitem(TASK_TYPES, "distance", DistanceTask)
    cfg = load_config(STACK)
    ctrl = Controller.from_config(cfg)
    task, robot, dt = cfg.stack.task("reach"), cfg.stack.robot, cfg.stack.dt
    q, qdot = np.array(cfg.q0, dtype=float), np.zeros(robot.n)
    for radius in (0.3, 0.4):
        ctrl.set_target("reach", radius=[radius])  # what a zenoh target <ns>/target/reach does
        for _ in range(200):  # 2 s at 100 Hz
            sol = ctrl.step(q, qdot_prev=qdot)
            q, qdot = q + sol.qdot * dt, sol.qdot
        robot.update(q)
        assert abs(task.error(robot)[0]) < 1e-3
        assert np.linalg.norm(robot.point_position("panda_hand_tcp") - task.center) == \
            pytest.approx(radius, abs=1e-3)


def test_distance_task_parameters_are_checked_at_load(monkeypatch):
    monkeypatch.setitem(TASK_TYPES, "distance", DistanceTask)
    task = {"type": "distance", "name": "reach", "center": [0.3, 0.2, 0.4], "radius": -1}
    with pytest.raises(ConfigError, match=r"stack\[0\]\.tasks\[0\]\.radius: .*>= 0"):
        load_config({**STACK, "stack": [{"name": "reach", "tasks": [task]}]})


# --- recipe 2: a method -------------------------------------------------------------------

import time
from dataclasses import dataclass

from controller.linalg import pinv_svd
from controller.methods import Method, MethodOptions, OptionError, option
from controller.problem import check_stack, finish


def _fraction(method, name, value):
    """A number in (0, 1), as a float (the validator of an option)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
        raise OptionError(method, name, "a number in (0, 1)", repr(value))
    return float(value)


@dataclass(frozen=True)
class ScaledPinvOptions(MethodOptions):
    """Options of scaled_pinv. rcond: relative cutoff of the singular values."""

    method: ClassVar[str] = "scaled_pinv"
    rcond: float = option(1e-10, _fraction)


class ScaledPinv(Method):
    """The pseudoinverse of every level stacked, moved toward the box point nearest 0 until it
    fits the box: qdot = z + s (J^# b - z), z = clip(0, lower, upper), s in [0, 1] largest.

    Inside the box by construction; the task direction is kept while s > 0; ``gradient`` is
    not used. Status ``scaled`` when s < 1, else ``ok``.
    """

    name = "scaled_pinv"
    Options = ScaledPinvOptions

    def solve(self, levels, box, gradient=None):
        t0 = time.perf_counter()
        check_stack(levels, box, gradient, method=self.name)
        J = np.vstack([lev.A for lev in levels])
        b = np.concatenate([lev.b for lev in levels])  # equality levels only: .b raises otherwise
        z = np.clip(0.0, box.lower, box.upper)
        d = pinv_svd(J, rcond=self.options.rcond) @ b - z
        room = np.where(d > 0, box.upper - z, box.lower - z)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = float(min(1.0, np.min(np.where(d != 0, room / d, np.inf))))
        return finish(z + s * d, levels, box, method=self.name, t0=t0,
                      scales=[s] * len(levels))


def test_scaled_pinv_on_seed_ex3():
    levels = [Level([[0, 0, 0, 0], [2, 1.5, 1, 0.5]], [0, 10], name="ee")]
    sol = ScaledPinv().solve(levels, Box.symmetric([4, 2, 1, 1]))
    np.testing.assert_allclose(sol.qdot, [2, 1.5, 1, 0.5])  # 0.75 x (8/3, 2, 4/3, 2/3)
    assert sol.status == "scaled" and sol.scales == [pytest.approx(0.75)]
    assert sol.saturated == (2,)
    with pytest.raises(OptionError, match="scaled_pinv option 'rcond'"):
        ScaledPinv(rcond=2.0)  # checked once, when the method is built


def test_scaled_pinv_runs_the_panda_through_controller_step():
    cfg = load_config(ROOT / "config/panda.yaml")
    ctrl = Controller(cfg.stack, ScaledPinv(), fallback=["zero"])
    ctrl.set_target("hand", twist=[0.3, 0.0, 0.1, 0.0, 0.0, 0.5])  # fast: the box bites
    q, qdot, statuses = np.array(cfg.q0, dtype=float), np.zeros(cfg.stack.n), set()
    for _ in range(1000):  # 1 s at 1 kHz, acceleration limits 10 rad/s^2
        sol = ctrl.step(q, qdot_prev=qdot)
        assert sol.method == "scaled_pinv" and sol.info["fallback"] is None
        assert sol.info["raw_violation"] == 0.0 and sol.info["box"].contains(sol.qdot, tol=0.0)
        q, qdot = q + sol.qdot * cfg.stack.dt, sol.qdot
        statuses.add(sol.status)
    assert statuses == {"ok", "scaled"}


def test_scaled_pinv_by_name_in_a_yaml_file(monkeypatch):
    """What ``@register`` gives: ``method: scaled_pinv`` in a YAML file, its options checked
    by building ScaledPinvOptions, each bad one reported at its YAML path."""
    monkeypatch.setitem(REGISTRY, "scaled_pinv", ScaledPinv)  # what @register does
    raw = yaml.safe_load((ROOT / "config/seed/ex3_4r.yaml").read_text(encoding="utf-8"))
    cfg = load_config({**raw, "method": {"name": "scaled_pinv", "options": {"rcond": 1e-8}}})
    sol = Controller.from_config(cfg).step(cfg.q0)
    assert sol.method == "scaled_pinv" and sol.info["fallback"] is None
    np.testing.assert_allclose(sol.qdot, [2, 1.5, 1, 0.5])
    with pytest.raises(ConfigError, match=r"method\.options\.damping: unknown option") as err:
        load_config({**raw, "method": {"name": "scaled_pinv",
                                       "options": {"damping": 0.1, "rcond": 2}}})
    assert "method.options.rcond: scaled_pinv option 'rcond': expected a number in (0, 1)" \
        in str(err.value)


# --- recipe 3: a QP backend ---------------------------------------------------------------

from typing import Any

import qpsolvers

from controller.errors import SolverError
from controller.qp.base import QPBackend, QPResult, definite


class QpsolversBackend(QPBackend):
    """Any solver qpsolvers knows (the ``solver`` setting): rows as G x <= h and A x = b."""

    name = "qpsolvers"
    package = "qpsolvers"
    defaults: ClassVar[dict[str, Any]] = {"solver": "quadprog"}

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level):
        n = key[0]
        if lb is not None:  # the simple bounds as n more rows
            C, lo, hi = np.vstack((C, np.eye(n))), np.r_[lo, lb], np.r_[hi, ub]
        eq = lo == hi
        up, dn = ~eq & np.isfinite(hi), ~eq & np.isfinite(lo)
        G, h = np.vstack((C[up], -C[dn])), np.r_[hi[up], -lo[dn]]
        try:
            x = qpsolvers.solve_qp(definite(H), f, G if h.size else None, h if h.size else None,
                                   C[eq] if eq.any() else None, lo[eq] if eq.any() else None,
                                   solver=self.settings["solver"])
        except ValueError as exc:  # quadprog: "constraints are inconsistent", ...
            raise SolverError(self.name, str(exc), level=level, status="failed") from None
        if x is None:
            raise SolverError(self.name, "no solution", level=level, status="failed")
        return QPResult(x=np.asarray(x, dtype=float), status="solved")


def test_qpsolvers_backend_equals_daqp_on_small_qps():
    rng, ours, daqp = np.random.default_rng(1), QpsolversBackend(), get_backend("daqp")
    for n in (2, 3, 5):
        M, C, x0 = rng.normal(size=(n + 1, n)), rng.normal(size=(3, n)), rng.normal(size=n)
        H, f = M.T @ M + 0.1 * np.eye(n), rng.normal(size=n)
        lo, hi = C @ x0 - rng.uniform(0, 0.5, 3), C @ x0 + rng.uniform(0, 0.5, 3)
        lo[0] = hi[0]  # one equality row
        lo[1] = -np.inf  # one one-sided row
        lb, ub = x0 - 0.5, x0 + 0.5
        a, b = ours.solve(H, f, C, lo, hi, lb, ub), daqp.solve(H, f, C, lo, hi, lb, ub)
        np.testing.assert_allclose(a.x, b.x, atol=1e-7)


def test_hqp_with_the_qpsolvers_backend_equals_hqp_with_daqp():
    rng, with_qps = np.random.default_rng(2), 0
    for _ in range(20):
        levels = [Level(rng.normal(size=(2, 5)), rng.normal(size=2), name="task"),
                  Level(rng.normal(size=(2, 5)), lower=[-0.2, -np.inf], upper=[0.2, 0.1],
                        name="limit"),
                  Level(np.eye(5), np.zeros(5), name="posture")]
        box = Box.symmetric(rng.uniform(0.3, 1.0, 5))  # tight: most levels need a QP
        ours = hqp(levels, box, backend=QpsolversBackend())
        ref = hqp(levels, box, backend="daqp")
        assert ours.info["backend"] == "qpsolvers" and ours.status == ref.status
        np.testing.assert_allclose(ours.qdot, ref.qdot, atol=1e-6)
        with_qps += bool(ours.info["qp_levels"])
    assert with_qps >= 10  # the backend really solved level QPs


def test_qpsolvers_backend_by_name(monkeypatch):
    """What ``register_backend`` gives: the backend by name (``--solver mine``), through
    hqp's box-active cascade, with the same commands as daqp."""
    monkeypatch.setattr(qp_registry, "BACKENDS", dict(qp_registry.BACKENDS))
    monkeypatch.setattr(qp_registry, "_PACKAGES", dict(qp_registry._PACKAGES))
    monkeypatch.setattr(qp_registry, "_CLASSES", dict(qp_registry._CLASSES))
    monkeypatch.setattr(qp_registry, "_INSTANCES", dict(qp_registry._INSTANCES))
    qp_registry.register_backend("mine", QpsolversBackend)
    assert "mine" in qp_registry.installed_backends()
    raw = yaml.safe_load((ROOT / "config/panda.yaml").read_text(encoding="utf-8"))
    raw["limits"]["velocity"] = 0.3  # the box is active: hqp solves level QPs
    cfg = load_config(raw)
    ours = Controller.from_config(cfg, solver="mine")
    ref = Controller.from_config(load_config(raw), solver="daqp")  # a stack of its own
    q, qdot, qps = np.array(cfg.q0, dtype=float), np.zeros(7), 0
    for _ in range(50):
        a, b = ours.step(q, qdot_prev=qdot), ref.step(q, qdot_prev=qdot)
        assert a.info["fallback"] is None and a.info["backend"] == "qpsolvers"
        np.testing.assert_allclose(a.qdot, b.qdot, atol=1e-6)
        q, qdot, qps = q + a.qdot * 1e-3, a.qdot, qps + bool(a.info["qp_levels"])
    assert qps > 0


# --- the document ---------------------------------------------------------------------------

def test_the_recipes_are_excerpts_of_this_file():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.DOTALL)
    source = Path(__file__).read_text(encoding="utf-8")
    assert len(blocks) >= 3
    for block in blocks:
        assert block in source, f"docs/extending.md block not in {__file__}:\n{block}"
    (stack,) = re.findall(r"```yaml\n(.*?)```", DOC.read_text(encoding="utf-8"), re.DOTALL)
    assert yaml.safe_load(stack) == STACK
