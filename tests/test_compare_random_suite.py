"""Random problems of the comparison suite and their oracles (LP scale, min-norm KKT check)."""

import sys
from collections import Counter

import numpy as np
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.compare import random_suite as rs
from controller.errors import InputError, RedctlError
from controller.methods import get_method
from controller.problem import Box

SPEC = rs.RandomSpec(count=80, seed=11)


def _min_norm_qp(J, b, box):
    """Reference minimum-norm solution of J x = b inside the box (daqp through qpsolvers)."""
    n = J.shape[1]
    return qpsolvers.solve_qp(np.eye(n), np.zeros(n), A=J, b=b, lb=box.lower, ub=box.upper,
                              solver="daqp")


def test_problems_are_deterministic_and_independent_of_the_split():
    a = rs.make_suite(SPEC)
    b = rs.make_suite(SPEC, indices=list(range(40, 80)))
    for p, q in zip(a[40:], b):
        assert p.kind == q.kind and p.index == q.index
        np.testing.assert_array_equal(p.J, q.J)
        np.testing.assert_array_equal(p.v, q.v)
        np.testing.assert_array_equal(p.lower, q.lower)
    c = rs.make_suite(rs.RandomSpec(count=80, seed=12))
    assert any(not np.array_equal(p.J, q.J) for p, q in zip(a, c))


def test_sizes_kinds_and_ranks_follow_the_spec():
    probs = rs.make_suite(rs.RandomSpec(count=300, seed=3))
    kinds = Counter(p.kind for p in probs)
    assert set(kinds) == set(rs.KINDS)
    assert {p.m for p in probs} == {2, 3, 6}
    assert {p.n for p in probs} == set(range(3, 11))
    for p in probs:
        assert np.all(p.lower <= 0.0) and np.all(p.upper >= 0.0)
        U, _s, _ = np.linalg.svd(p.J)
        resid = p.v - U[:, : p.rank] @ (U[:, : p.rank].T @ p.v)
        if p.kind == "regular":
            assert p.rank == min(p.m, p.n) and p.m <= p.n
        else:
            assert p.rank < p.m
        if p.kind == "infeasible":
            assert np.linalg.norm(resid) > 1e-6 * np.linalg.norm(p.v)
        else:
            assert np.linalg.norm(resid) <= 1e-8 * max(1.0, np.linalg.norm(p.v))


def test_lp_scale_is_feasible_and_maximal():
    for p in rs.make_suite(SPEC)[:40]:
        box = p.box()
        s, x = rs.lp_optimal_scale(p.J, p.v, box)
        assert 0.0 <= s <= 1.0
        np.testing.assert_allclose(p.J @ x, s * p.v, atol=1e-7)
        assert box.violation(x) <= 1e-7
        if s < 1.0 - 1e-6:  # a slightly larger scale is infeasible
            n = p.n
            bigger = qpsolvers.solve_qp(np.eye(n), np.zeros(n), A=p.J, b=(s + 1e-4) * p.v,
                                        lb=p.lower, ub=p.upper, solver="daqp")
            assert bigger is None or box.violation(bigger) > 1e-7 or \
                np.linalg.norm(p.J @ bigger - (s + 1e-4) * p.v) > 1e-7


def test_shifted_boxes_may_exclude_zero_and_then_the_lp_scale_is_undefined():
    probs = rs.make_suite(rs.RandomSpec(count=200, seed=4, shifted_box=0.5))
    outside = [p for p in probs if np.any(p.lower > 0.0) or np.any(p.upper < 0.0)]
    assert len(outside) >= 20
    scales = [rs.lp_optimal_scale(p.J, p.v, p.box())[0] for p in outside]
    assert any(np.isnan(s) for s in scales) and any(s > 0.0 for s in scales)
    for p, s in zip(outside, scales):
        if np.isnan(s):  # then no qdot in the box has J qdot = 0
            n = p.n
            x = qpsolvers.solve_qp(np.eye(n), np.zeros(n), A=p.J, b=np.zeros(p.m), lb=p.lower,
                                   ub=p.upper, solver="daqp")
            assert x is None or p.box().violation(x) > 1e-7 or np.linalg.norm(p.J @ x) > 1e-7


def test_infeasible_problems_have_zero_lp_scale():
    probs = [p for p in rs.make_suite(rs.RandomSpec(count=200, seed=5)) if p.kind == "infeasible"]
    assert len(probs) >= 5
    for p in probs:
        assert rs.lp_optimal_scale(p.J, p.v, p.box())[0] == pytest.approx(0.0, abs=1e-9)


def test_certificate_accepts_the_min_norm_point_and_rejects_others():
    checked = rejected = 0
    for p in rs.make_suite(SPEC):
        box = p.box()
        s, vertex = rs.lp_optimal_scale(p.J, p.v, box)
        b = s * p.v
        x = _min_norm_qp(p.J, b, box)
        assert x is not None
        cert = rs.min_norm_certificate(p.J, b, box, x)
        assert cert.passed, (p.index, cert)
        checked += 1
        if np.linalg.norm(vertex) > np.linalg.norm(x) + 1e-6:  # feasible, larger norm
            bad = rs.min_norm_certificate(p.J, b, box, vertex)
            assert bad.feasible and not bad.passed and bad.stationarity > 1e-6
            rejected += 1
    assert checked == SPEC.count and rejected >= 20


def test_certificate_rejects_an_infeasible_point():
    J = np.array([[1.0, 1.0, 0.0]])
    box = Box.symmetric([1.0, 1.0, 1.0])
    assert not rs.min_norm_certificate(J, [1.0], box, np.array([0.3, 0.3, 0.0])).feasible
    assert not rs.min_norm_certificate(J, [1.0], box, np.array([1.5, -0.5, 0.0])).feasible
    assert rs.min_norm_certificate(J, [1.0], box, np.array([0.5, 0.5, 0.0])).passed


def test_seed_ex3_sns_solution_is_certified_and_the_alternative_is_not():
    """Seed Ex. 3: (2.8235, 2, 1, 0.7059) is the minimum-norm feasible solution; the other
    feasible solution of the text, (4, 0.8571, 0.5714, 0.2857) with norm 4.1404, is not."""
    J = np.array([[0.0, 0.0, 0.0, 0.0], [2.0, 1.5, 1.0, 0.5]])
    v = np.array([0.0, 10.0])
    box = Box.symmetric([4.0, 2.0, 1.0, 1.0])
    assert rs.lp_optimal_scale(J, v, box)[0] == pytest.approx(1.0)
    assert rs.min_norm_certificate(J, v, box, np.array([48 / 17, 2.0, 1.0, 12 / 17])).passed
    other = rs.min_norm_certificate(J, v, box, np.array([4.0, 6 / 7, 4 / 7, 2 / 7]))
    assert other.feasible and not other.passed


def test_lp_oracle_agrees_with_hqp_scaling_on_every_problem():
    hqp = get_method("hqp")
    spec = rs.RandomSpec(count=100, seed=2017, shifted_box=0.2)
    worst, compared = 0.0, 0
    for p in rs.make_suite(spec):
        box = p.box()
        s_lp, _ = rs.lp_optimal_scale(p.J, p.v, box)
        if np.isnan(s_lp):  # not even s = 0 is feasible: no scale to agree on
            continue
        compared += 1
        sol = hqp(p.levels(), box, scaling=True)
        worst = max(worst, abs(sol.scales[0] - s_lp))
        assert sol.scales[0] == pytest.approx(s_lp, abs=1e-6), (p.index, p.kind, sol.status)
    assert worst <= 1e-6 and compared >= 90


@settings(derandomize=True, deadline=None, max_examples=40)
@given(seed=st.integers(0, 10_000), index=st.integers(0, 10_000))
def test_any_problem_is_valid_input(seed, index):
    p = rs.make_problem(rs.RandomSpec(count=1, seed=seed), index)
    levels, box = p.levels(), p.box()
    assert levels[0].A.shape == (p.m, p.n) and box.n == p.n
    assert np.all(np.isfinite(p.J)) and np.all(np.isfinite(p.v))
    assert 2 <= p.m <= 6 and 3 <= p.n <= 10


@pytest.mark.parametrize("kwargs, what", [
    ({"count": 0}, "count"), ({"count": 5, "n_range": (4, 3)}, "n"),
    ({"count": 5, "rank_deficient": 0.7, "infeasible": 0.5}, "rank_deficient + infeasible"),
    ({"count": 5, "load": (0.0, 1.0)}, "load"), ({"count": 5, "m_values": ()}, "m"),
])
def test_bad_specs_are_refused(kwargs, what):
    with pytest.raises(InputError) as info:
        rs.RandomSpec(**kwargs)
    assert info.value.what == f"random {what}"


def test_missing_scipy_gives_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "scipy", None)
    monkeypatch.setitem(sys.modules, "scipy.optimize", None)
    with pytest.raises(rs.MissingDependencyError) as info:
        rs.lp_optimal_scale(np.eye(2), np.ones(2), Box.symmetric([1.0, 1.0]))
    assert isinstance(info.value, RedctlError) and info.value.package == "scipy"
    assert "pip install scipy" in str(info.value)


def test_lp_oracle_agrees_with_hqp_scaling_on_the_shipped_1000_problem_suite():
    """The shipped config/scenarios/random_1000.yaml, all 1000 problems, as `compare` runs it."""
    from pathlib import Path

    from controller.compare.scenario import load_scenario

    path = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "random_1000.yaml"
    scenario = load_scenario(path)
    assert scenario.spec.count == 1000
    hqp = get_method("hqp")
    compared = 0
    for p in rs.make_suite(scenario.spec):
        box = p.box()
        s_lp, _ = rs.lp_optimal_scale(p.J, p.v, box)
        if np.isnan(s_lp):
            continue
        compared += 1
        sol = hqp(p.levels(), box, scaling=True)
        assert sol.scales[0] == pytest.approx(s_lp, abs=1e-6), (p.index, p.kind, sol.status)
    assert compared >= 950  # the rest have a box admitting no J qdot = 0 (no scale defined)
