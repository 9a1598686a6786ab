"""Level QPs a backend fails on although they are feasible are retried (the cascade, DAQP).

The recorded case comes from the demo's closed loop (acceleration-shaped box 0.04 rad/s
wide, excluding 0): DAQP called the orientation level infeasible while the cascade's
current point, within box_tol (1e-10) of a bound, is feasible by construction.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller import Box, Level, hqp
from controller.errors import SolverError
from controller.methods.hqp import cascade as _hqp_cascade
from controller.methods.hqp.cascade import Cascade
from controller.methods.hqp.state import LevelLabel
from controller.qp.daqp import DaqpBackend

CASE = Path(__file__).parent / "data" / "demo_daqp_spurious_infeasible.npz"


def _recorded():
    d = np.load(CASE)
    levels = [Level(d["A0"], d["b0"], name="position"), Level(d["A1"], d["b1"], name="orientation")]
    return levels, Box(d["lower"], d["upper"]), d["gradient"]


def test_the_recorded_demo_cycle_is_solved_not_failed():
    levels, box, g = _recorded()
    # the backends themselves (the compiled kernel would solve both QPs)
    sol = hqp(levels, box, gradient=g, backend=DaqpBackend(), kernel=False)
    ref = hqp(levels, box, gradient=g, backend="quadprog", kernel=False)
    assert sol.status == ref.status == "infeasible"  # the position level cannot be met
    assert box.violation(sol.qdot) == 0.0
    np.testing.assert_allclose(sol.qdot, ref.qdot, rtol=0.0, atol=1e-5)
    np.testing.assert_allclose(sol.residuals, ref.residuals, rtol=0.0, atol=1e-6)


class FailsFirst(DaqpBackend):
    """DAQP that fails its first solve with 'infeasible' (as it did on the recorded case)."""

    def __init__(self):
        super().__init__()
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level):
        self.calls.append((lo.copy(), hi.copy()))
        if len(self.calls) == 1:
            raise SolverError(self.name, "no solution", level=level, status="infeasible")
        return super()._solve(key, H, f, C, lo, hi, lb, ub, level)


def _cascade(backend, n=4):
    lower, upper = np.full(n, -1.0), np.full(n, 1.0)
    cas = Cascade(lower, upper, np.zeros(n), backend, fast=False, reg=1e-10, rank_tol=1e-10,
                  box_tol=1e-10, ineq_tol=1e-9)
    cas.Z = np.eye(n)[:, :3]
    cas.x = np.array([1.0, 0.2, 0.0, 0.0])  # on the upper bound of joint 0
    cas.at_origin = False
    return cas


def test_a_qp_at_the_current_point_is_retried_with_a_wider_margin():
    be = FailsFirst()
    cas = _cascade(be)
    z = cas.qp(np.eye(3), -np.ones(3), LevelLabel.level(1))
    (lo1, hi1), (lo2, hi2) = be.calls
    assert np.all(lo2 <= lo1) and np.all(hi2 >= hi1)
    assert hi2[0] == pytest.approx(_hqp_cascade.RETRY_MARGIN)  # the active bound widened
    assert hi1[0] == pytest.approx(cas.box_tol)
    assert cas.qp_levels == [("retry", 1)]
    x = cas.x + cas.Z @ z
    assert x[0] <= 1.0 + _hqp_cascade.RETRY_MARGIN + 1e-12


def test_no_retry_away_from_the_current_point_or_with_level_rows():
    cas = _cascade(FailsFirst())
    with pytest.raises(SolverError):  # base given: z = 0 is not known to be feasible
        cas.qp(np.eye(3), -np.ones(3), LevelLabel.level(1), base=np.zeros(4), D=cas.Z)
    cas = _cascade(FailsFirst())
    rows = (np.ones((1, 3)), np.array([5.0]), np.array([6.0]))
    with pytest.raises(SolverError):  # the level's own rows may really be infeasible
        cas.qp(np.eye(3), np.zeros(3), LevelLabel.level(1), rows=rows)


LEVEL_QP = Path(__file__).parent / "data" / "demo_daqp_level_qp.npz"


def test_daqp_retries_a_level_qp_it_called_infeasible(monkeypatch):
    """The orientation-level QP of another demo cycle (H = M'M + 1e-10 I, cond 2e10; z = 0
    feasible with margin 1e-10): DAQP's default proximal weight calls it infeasible, the
    retry with a stronger one solves it, to the optimum quadprog finds."""
    from controller.qp import daqp as daqp_module
    from controller.qp.quadprog import QuadprogBackend

    d = np.load(LEVEL_QP)
    H, f, C, lo, hi = d["H"], d["f"], d["C"], d["lo"], d["hi"]
    assert np.all(lo <= 0.0) and np.all(hi >= 0.0)  # z = 0 is feasible
    res = DaqpBackend().solve(H, f, C, lo, hi, level=1)
    assert res.status.endswith("(retry)")
    y = C @ res.x
    assert np.all(y >= lo - 1e-9) and np.all(y <= hi + 1e-9)
    ref = QuadprogBackend().solve(H, f, C, lo, hi, level=1)
    obj = lambda x: 0.5 * x @ H @ x + f @ x
    assert obj(res.x) == pytest.approx(obj(ref.x), rel=1e-6, abs=1e-12)
    monkeypatch.setattr(daqp_module, "RETRY_EPS_PROX", DaqpBackend.defaults["eps_prox"])
    with pytest.raises(SolverError):  # without the stronger proximal weight: "infeasible"
        DaqpBackend().solve(H, f, C, lo, hi, level=1)
