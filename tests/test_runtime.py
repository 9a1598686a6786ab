"""Controller: fallback chain, final guard (always finite and inside the box), targets."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.config import load_config
from controller.errors import InputError, MethodError, SolverError, UnknownNameError
from controller.methods import LevelsTaken
from controller.problem import SOLVER_FAILED, Solution, finish
from controller.robot import Robot
from controller.runtime import Controller, build_method, zero_command
from controller.stack import Stack
from tasks import FrameTask

SEED = Path(__file__).resolve().parents[1] / "config" / "seed"


def ex3_stack(*, position_limits=None) -> Stack:
    robot = Robot.from_dh([{"alpha": 0, "a": 0.5, "d": 0}] * 4, velocity_limits=[4, 2, 1, 1],
                          position_limits=position_limits)
    task = FrameTask("ee", robot, axes=["x", "y"], gain=0.0, twist=[0.0, 10.0])
    return Stack(robot, [("ee", [task])], dt=0.01)


def fake(output):
    """A method that returns ``output(levels, box)`` as its qdot."""
    def fake_method(levels, box, *, gradient=None, **options):
        qdot = np.asarray(output(levels, box), dtype=float)
        return Solution(qdot=qdot, scales=[1.0] * len(levels), residuals=[0.0] * len(levels),
                        saturated=(), status="ok", solve_time=0.0, method="fake_method")
    return fake_method


def test_guard_accepts_a_good_method():
    ctrl = Controller(ex3_stack(), "sns", fallback=["zero"])
    sol = ctrl.step(np.zeros(4))
    assert sol.method == "sns" and sol.info["fallback"] is None
    assert sol.qdot == pytest.approx([2.8235, 2.0, 1.0, 0.7059], abs=1e-4)
    assert sol.info["raw_violation"] == 0.0 and sol.info["errors"] == []
    assert sol.info["evaluated"].box is sol.info["box"]
    assert sol.info["levels"][0].name == "ee"


def test_pinv_leaves_the_box_and_falls_back_to_sns():
    ctrl = Controller(ex3_stack(), "pinv", fallback=["sns", "zero"])
    sol = ctrl.step(np.zeros(4))
    assert sol.info["fallback"] == "sns"
    assert sol.info["raw_violation"] == pytest.approx(1 / 3)
    assert "pinv: outside the box" in sol.info["errors"][0]
    assert sol.qdot == pytest.approx([2.8235, 2.0, 1.0, 0.7059], abs=1e-4)
    raw = ctrl.solve_raw(np.zeros(4))
    assert raw.status == "box_violated" and raw.qdot[2] == pytest.approx(4 / 3)


@pytest.mark.parametrize("bad", [
    lambda lv, box: np.full(box.n, np.nan),
    lambda lv, box: np.array([0.0, np.inf, 0.0, 0.0]),
    lambda lv, box: box.upper + 1e-6,
    lambda lv, box: np.zeros(box.n + 1),
])
def test_bad_output_falls_back_and_the_command_is_safe(bad):
    ctrl = Controller(ex3_stack(), fake(bad), fallback=["sns", "zero"])
    assert ctrl.method == "fake_method"
    sol = ctrl.step(np.zeros(4))
    box = sol.info["box"]
    assert sol.info["fallback"] == "sns" and sol.method == "sns"
    assert np.isfinite(sol.qdot).all() and box.contains(sol.qdot, tol=0.0)
    assert sol.info["errors"][0].startswith("fake_method: ")


def test_tiny_violation_is_clipped_not_rejected():
    ctrl = Controller(ex3_stack(), fake(lambda lv, box: box.upper + 5e-10), fallback=["zero"])
    sol = ctrl.step(np.zeros(4))
    assert sol.info["fallback"] is None and sol.method == "fake_method"
    assert np.array_equal(sol.qdot, sol.info["box"].upper)
    assert sol.info["raw_violation"] == pytest.approx(5e-10)
    assert sol.saturated == (0, 1, 2, 3)


def test_raising_and_failed_methods_fall_back_to_zero():
    def raises(levels, box, **kw):
        raise SolverError("fake", "infeasible", status="primal_infeasible")

    def failed(levels, box, **kw):
        import time
        return finish(np.zeros(box.n), levels, box, method="failed", t0=time.perf_counter(),
                      status=SOLVER_FAILED)

    q = np.array([0.1, 0.0, 0.0, 0.0])
    # position limits that exclude qdot = 0 for joint 1: the zero command is the nearest point
    stack = ex3_stack(position_limits=[[0.2, 1.0], [-1, 1], [-1, 1], [-1, 1]])
    ctrl = Controller(stack, raises, fallback=["zero"])
    sol = ctrl.step(q)
    assert sol.method == "zero" and sol.info["fallback"] == "zero"
    assert sol.info["raw_violation"] == math.inf
    assert "raises: fake: infeasible" in sol.info["errors"][0]
    box = sol.info["box"]
    assert sol.qdot == pytest.approx(zero_command(box))
    assert sol.qdot[0] == pytest.approx(box.lower[0]) and box.lower[0] > 0.0
    assert box.contains(sol.qdot, tol=0.0)
    ctrl = Controller(ex3_stack(), failed, fallback=["zero"])
    sol = ctrl.step(np.zeros(4))
    assert sol.info["fallback"] == "zero" and "solver_failed" in sol.info["errors"][0]


def test_method_error_falls_back_through_the_chain():
    def refuses(levels, box, **kw):
        raise MethodError("refuses", "no")

    ctrl = Controller(ex3_stack(), refuses, fallback=["hqp", "sns", "zero"])
    sol = ctrl.step(np.zeros(4))
    assert sol.info["fallback"] == "hqp"
    assert ctrl.fallback == ["hqp", "sns", "zero"]


@settings(derandomize=True, deadline=None, max_examples=60)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=4, max_size=4),
       st.lists(st.floats(-0.9, 0.9), min_size=4, max_size=4))
def test_every_guarded_command_is_finite_and_inside_the_box(values, q):
    out = np.array(values)
    ctrl = Controller(ex3_stack(position_limits=[[-1, 1]] * 4), fake(lambda lv, box: out),
                      fallback=["zero"])
    sol = ctrl.step(np.array(q), qdot_prev=None)
    box = sol.info["box"]
    assert np.isfinite(sol.qdot).all()
    assert box.contains(sol.qdot, tol=0.0)
    if sol.info["fallback"] is None:
        assert np.all(np.abs(sol.qdot - out) <= 1e-9)


def test_zero_fallback_is_always_appended():
    ctrl = Controller(ex3_stack(), "pinv", fallback=["sns"])
    assert ctrl.fallback == ["sns", "zero"]
    ctrl = Controller(ex3_stack(), "pinv", fallback=["zero", "sns"])
    assert ctrl.fallback == ["zero"]


def test_targets():
    ctrl = Controller(ex3_stack(), "sns")
    ctrl.set_target("ee", twist=[0.0, 1.0])
    assert ctrl.step(np.zeros(4)).info["levels"][0].b == pytest.approx([0.0, 1.0])
    ctrl.reset_target("ee")
    sol = ctrl.step(np.zeros(4))
    assert sol.info["levels"][0].b == pytest.approx([0.0, 0.0])
    assert sol.qdot == pytest.approx(np.zeros(4))
    with pytest.raises(UnknownNameError, match="ee"):
        ctrl.set_target("nope", twist=[0, 1])
    with pytest.raises(InputError):
        ctrl.set_target("ee", twist=[0, 1, 2])
    with pytest.raises(InputError):
        ctrl.set_target("ee", twist=[0, math.nan])
    with pytest.raises(InputError):
        ctrl.step(np.zeros(3))


def test_from_config_overrides():
    cfg = load_config(SEED / "ex4_3r.yaml")
    ctrl = Controller.from_config(cfg)
    assert ctrl.method == "reduced_gradient" and ctrl.n == 3 and ctrl.dt == pytest.approx(0.01)
    assert ctrl.joint_names == ["joint1", "joint2", "joint3"]
    sol = ctrl.step(cfg.q0)
    assert sol.qdot == pytest.approx([-0.4330, 0.8660, -2.0], abs=1e-4)
    assert ctrl.primary.stateful and ctrl.primary.minor == (0, 2)
    ctrl.reset()
    assert ctrl.primary.minor is None
    aug = Controller.from_config(cfg, method="augmented")
    assert aug.fallback[0] == "reduced_gradient"
    assert aug.step(cfg.q0).qdot == pytest.approx([0.0, 0.0, -2.0], abs=1e-9)
    with pytest.raises(UnknownNameError, match="hqp"):
        Controller.from_config(cfg, method="hqpp")
    with pytest.raises(UnknownNameError, match="daqp"):
        Controller.from_config(cfg, method="hqp", solver="cplex")


def test_solve_raw_with_method_and_options():
    cfg = load_config(SEED / "ex1_elbow_3r.yaml")
    ctrl = Controller.from_config(cfg)
    weighted = ctrl.solve_raw(cfg.q0)
    plain = ctrl.solve_raw(cfg.q0, method="pinv")
    again = ctrl.solve_raw(cfg.q0, method="pinv", weights="inertia")
    assert not np.allclose(weighted.qdot, plain.qdot)
    assert again.qdot == pytest.approx(weighted.qdot)
    assert weighted.info["evaluated"].weights is not None


def test_built_method_names():
    assert build_method("zero")[0].name == "zero"
    assert build_method(fake(lambda lv, box: np.zeros(box.n)))[0].name == "fake_method"
    assert build_method("reduced_gradient")[0].levels is LevelsTaken.PRIMARY
    with pytest.raises(UnknownNameError, match="sns"):
        build_method("snss")


def test_guard_tolerance_is_validated():
    with pytest.raises(InputError, match="guard_tolerance"):
        Controller(ex3_stack(), "sns", guard_tolerance=-1.0)


def test_mixed_level_with_hqp_and_refused_by_sns():
    from tasks import JointRangeTask

    robot = Robot.from_dh([{"alpha": 0, "a": 0.5, "d": 0}] * 4, velocity_limits=[4, 2, 1, 1])
    ee = FrameTask("ee", robot, axes=["x", "y"], gain=0.0, twist=[0.0, 0.2])
    keep = JointRangeTask("keep", robot, lower=-0.001, upper=0.001, joints=[1])
    stack = Stack(robot, [("mixed", [ee, keep])], dt=0.01)
    ctrl = Controller(stack, "hqp", fallback=["sns", "zero"])
    q = np.array([0.0, 0.3, -0.3, 0.2])
    sol = ctrl.step(q)
    assert sol.info["fallback"] is None and sol.method == "hqp"
    assert sol.residuals[0] < 1e-6
    lev = sol.info["levels"][0]
    assert not lev.is_equality and lev.lower[:2] == pytest.approx([0.0, 0.2])
    # the inequality row of the same level holds, to the cascade's row relaxation (ineq_tol
    # 1e-9) plus the backend's rounding (a warm-started daqp gave 0.001 + 1e-9 + 1e-15)
    assert abs(sol.qdot[0]) <= 0.001 + 2e-9
    refused = Controller(stack, "sns", fallback=["zero"]).step(q)
    assert refused.info["fallback"] == "zero" and "inequality" in refused.info["errors"][0]


def test_a_failing_qp_backend_under_hqp_falls_back_to_the_next_method():
    """A real backend failure (not a fake method): hqp's QP raises, sns takes over."""
    from controller.qp.daqp import DaqpBackend

    class BrokenDaqp(DaqpBackend):
        def _solve(self, key, H, f, C, lo, hi, lb, ub, level):
            raise SolverError("daqp", "injected failure", level=level, status="iter_limit")

    broken = BrokenDaqp()
    # (kernel False: the reference cascade, whose QPs go to the backend; the compiled kernel
    # would solve them itself)
    ctrl = Controller(ex3_stack(), "hqp", options={"backend": broken, "kernel": False},
                      fallback=["sns", "zero"])
    sol = ctrl.step(np.zeros(4))  # Ex. 3 saturates joints 2 and 3: hqp must call its QP
    assert sol.info["fallback"] == "sns" and sol.method == "sns"
    assert any("injected failure" in e for e in sol.info["errors"]), sol.info["errors"]
    assert sol.qdot == pytest.approx([2.8235, 2.0, 1.0, 0.7059], abs=1e-4)
    healthy = Controller(ex3_stack(), "hqp", options={"backend": "daqp"}, fallback=["sns"])
    assert healthy.step(np.zeros(4)).info["fallback"] is None


# ---------------------------------------------------------------- CycleResult
def test_cycle_returns_a_typed_result_and_step_its_solution():
    from controller import CycleResult

    ctrl = Controller(ex3_stack(), "pinv", fallback=["sns", "zero"])
    result = ctrl.cycle(np.zeros(4))
    assert isinstance(result, CycleResult)
    sol = result.solution
    assert result.fallback == "sns" and result.method == "sns" and result.status == "ok"
    assert result.errors == tuple(sol.info["errors"]) and "pinv: outside the box" in result.errors[0]
    assert result.raw_violation == pytest.approx(1 / 3) == sol.info["raw_violation"]
    assert result.box is sol.info["box"] is result.evaluated.box and result.qdot is sol.qdot
    assert result.levels is result.evaluated.levels and result.levels[0].name == "ee"
    assert result.evaluated is ctrl.last and 0.0 < result.cycle_time == sol.info["cycle_time"]
    assert result.box.contains(result.qdot, tol=0.0)
    with pytest.raises(AttributeError):
        result.fallback = None  # immutable
    stepped = Controller(ex3_stack(), "pinv", fallback=["sns", "zero"]).step(np.zeros(4))
    assert isinstance(stepped, Solution) and stepped.qdot.tobytes() == sol.qdot.tobytes()
    assert [k for k in stepped.info if k != "cycle_time"] == [k for k in sol.info
                                                              if k != "cycle_time"]


def test_cycle_result_of_the_common_case():
    ctrl = Controller(ex3_stack(), "sns", fallback=["zero"])
    result = ctrl.cycle(np.zeros(4))
    assert result.fallback is None and result.errors == () and result.raw_violation == 0.0
    assert result.solution.info["fallback"] is None and result.solution.info["errors"] == []
