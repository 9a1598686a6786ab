"""Property tests of SNS / Opt-SNS on random stacks (hypothesis, derandomised).

Random problems come from a drawn seed plus drawn structure (sizes, rank, zero or duplicated
rows), so Jacobians include exactly rank-deficient ones like the seed's Ex. 3, with targets in
their range three times in four (otherwise ``J qdot = s v`` holds only for s = 0), and boxes
that contain 0, exclude it per joint, or are shifted as by acceleration limits. Certificates:
box containment, ``J qdot = s v``, strict priority, a status that describes the first level,
a minimum-norm KKT certificate, and the LP-optimal scale (scipy ``linprog``).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, nnls

from controller import Box, Level
from controller.methods.sns import sns

SETTINGS = {"derandomize": True, "deadline": None, "max_examples": 200}
N_BATCH = 600


KINDS = ["full", "product", "zero_row", "dup_row"]


def make_problem(rng, n, m, kind, v_scale, zero_free=False, shifted=False):
    """(J, v, box): J (m, n) of the given structure, v (m,) (in range J three times in four), a
    box (containing 0 unless ``zero_free``, which puts some joints beyond a position limit, or
    ``shifted``, which shifts each side by up to half the width, as acceleration bounds around
    a previous command do)."""
    J = rng.standard_normal((m, n))
    if kind == "product" and m > 1:
        r = int(rng.integers(1, m))
        J = rng.standard_normal((m, r)) @ rng.standard_normal((r, n)) / np.sqrt(r)
    elif kind == "zero_row" and m > 1:
        J[rng.integers(m)] = 0.0
    elif kind == "dup_row" and m > 1:
        J[1] = 2.0 * J[0]
    v = rng.standard_normal(m) * v_scale
    if rng.random() < 0.75:
        v = reachable(J, v)
    hi = rng.uniform(0.05, 2.0, n)
    lo = -rng.uniform(0.0, 2.0, n)
    if zero_free:
        for j in np.flatnonzero(rng.random(n) < 0.3):
            if rng.random() < 0.5:
                lo[j] = rng.uniform(0.01, 0.5)
                hi[j] = lo[j] + rng.uniform(0.0, 1.0)
            else:
                hi[j] = -rng.uniform(0.01, 0.5)
                lo[j] = hi[j] - rng.uniform(0.0, 1.0)
    if shifted:
        shift = rng.uniform(-0.5, 0.5, n) * (hi - lo) * (rng.random(n) < 0.8)
        lo, hi = lo + shift, hi + shift
    return J, v, Box(lo, hi)


@st.composite
def problems(draw, zero_free=False, shifted=False):
    """(J, v, box) with m <= n <= 8; exactly rank-deficient J three times in four."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(2, 8))
    m = draw(st.integers(1, n))
    kind = draw(st.sampled_from(KINDS))
    v_scale = draw(st.sampled_from([0.2, 1.0, 3.0, 10.0]))
    return make_problem(rng, n, m, kind, v_scale, zero_free, shifted)


def reachable(J, v):
    """The least-squares target: the part of v in range J."""
    return J @ (np.linalg.pinv(J, rcond=1e-10) @ v)


def in_range(J, v):
    return np.linalg.norm(v - reachable(J, v)) <= 1e-9 * max(1.0, np.linalg.norm(v))


def lp_scale(J, v, box, *, allow_none=False):
    """Largest s in [0, 1] with J qdot = s v inside the box (None: no s fits, if allowed)."""
    m, n = J.shape
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_eq=np.hstack([J, -v[:, None]]), b_eq=np.zeros(m),
                  bounds=list(zip(box.lower, box.upper)) + [(0.0, 1.0)], method="highs",
                  options={"primal_feasibility_tolerance": 1e-10,
                           "dual_feasibility_tolerance": 1e-10})
    if allow_none and res.status == 2:
        return None
    assert res.status == 0, res.message
    return float(res.x[-1])


def kkt_residual(J, qdot, box, tol=1e-9):
    """Stationarity residual of min |qdot|^2 s.t. J qdot = t, box, at ``qdot``.

    ``qdot = J^T lambda - sum_upper mu_i e_i + sum_lower mu_i e_i`` with ``mu >= 0``: a joint
    at its upper bound has a non-positive coefficient, at its lower bound a non-negative one,
    free joints none (``lambda`` free, eliminated by projecting on ker J; ``mu`` by NNLS).
    """
    n = qdot.shape[0]
    P = np.eye(n) - np.linalg.pinv(J, rcond=1e-10) @ J
    up = np.flatnonzero(qdot >= box.upper - tol)
    dn = np.flatnonzero(qdot <= box.lower + tol)
    B = np.hstack([-np.eye(n)[:, up], np.eye(n)[:, dn]])
    if B.shape[1] == 0:
        return float(np.linalg.norm(P @ qdot))
    mu, _ = nnls(P @ B, P @ qdot)
    return float(np.linalg.norm(P @ (qdot - B @ mu)))


@settings(**SETTINGS)
@given(problems(), st.booleans())
def test_single_task_stays_in_the_box_and_keeps_its_direction(prob, optimal):
    J, v, box = prob
    sol = sns([Level(J, v)], box, optimal=optimal)
    s = sol.scales[0]
    assert np.all(np.isfinite(sol.qdot)) and box.violation(sol.qdot) <= 1e-9
    assert sol.info["box_correction"] <= 1e-9
    assert sol.saturated == box.saturated(sol.qdot)
    assert sol.residuals == pytest.approx([np.linalg.norm(J @ sol.qdot - v)], rel=1e-12, abs=1e-15)
    assert 0.0 <= s <= 1.0
    np.testing.assert_allclose(J @ sol.qdot, s * v, atol=1e-8 * (1 + np.abs(v).max()))
    if not in_range(J, v):
        assert s == 0.0 and sol.info["levels"][0]["reachable"] is False
    assert sol.status == ("ok" if s == 1.0 else "scaled" if s > 0.0 else "infeasible")
    assert sol.info["unmet_levels"] == ([] if s == 1.0 else [0])


@settings(**SETTINGS)
@given(problems(), st.integers(0, 2**32 - 1), st.booleans())
def test_second_task_never_changes_what_the_first_realises(prob, seed, optimal):
    J1, v1, box = prob
    rng = np.random.default_rng(seed)
    m2 = int(rng.integers(1, J1.shape[1] + 1))
    J2, v2 = rng.standard_normal((m2, J1.shape[1])), rng.standard_normal(m2)
    alone = sns([Level(J1, v1)], box, optimal=optimal)
    both = sns([Level(J1, v1), Level(J2, v2)], box, optimal=optimal,
               gradient=rng.standard_normal(J1.shape[1]))
    np.testing.assert_allclose(J1 @ both.qdot, J1 @ alone.qdot, atol=1e-9 * (1 + np.abs(v1).max()))
    assert both.scales[0] == alone.scales[0]
    # the status describes the first level, then (partial) whether a lower level is unmet
    lower_unmet = 1 in both.info["unmet_levels"]
    assert both.status == ("partial" if alone.status == "ok" and lower_unmet else alone.status)
    assert (0 in both.info["unmet_levels"]) == (0 in alone.info["unmet_levels"])
    for k, e in enumerate(both.info["levels"]):
        assert (k in both.info["unmet_levels"]) == (not e["met"])
    assert box.violation(both.qdot) <= 1e-9 and np.all(np.isfinite(both.qdot))
    s2 = both.scales[1]
    if both.info["levels"][1]["feasible"] and both.info["levels"][1]["rank"] == m2:
        # a full-rank second task keeps its direction too
        np.testing.assert_allclose(J2 @ both.qdot, s2 * v2, atol=1e-7 * (1 + np.abs(v2).max()))


@settings(**SETTINGS)
@given(problems())
def test_opt_sns_is_minimum_norm(prob):
    """At the scale it reports (in particular at scale 1) Opt-SNS passes the KKT certificate."""
    J, v, box = prob
    sol = sns([Level(J, v)], box, optimal=True)
    assert kkt_residual(J, sol.qdot, box) <= 1e-7 * (1 + np.linalg.norm(sol.qdot))
    basic = sns([Level(J, v)], box)
    if basic.scales[0] == sol.scales[0]:
        assert np.linalg.norm(sol.qdot) <= np.linalg.norm(basic.qdot) + 1e-9


@settings(**SETTINGS)
@given(problems())
def test_scales_against_the_lp_optimum(prob):
    J, v, box = prob
    s_lp = lp_scale(J, v, box)
    s_sns = sns([Level(J, v)], box).scales[0]
    s_opt = sns([Level(J, v)], box, optimal=True).scales[0]
    assert s_sns <= s_lp + 1e-9  # basic SNS: never above the LP, not always at it
    if np.all(box.lower < 0.0) and np.all(box.upper > 0.0) and in_range(J, v):
        assert s_sns > 0.0  # its first scaling step already fits a positive scale
    assert s_opt == pytest.approx(s_lp, abs=1e-7)  # Opt-SNS continuation reaches it
    assert s_sns <= s_opt + 1e-9


def lp_scale_below(J1, q1, J2, v2, box):
    """Largest s with J1 dq = 0, J2 (q1 + dq) = s v2 in the box, or None when none exists."""
    m1, n = J1.shape
    m2 = J2.shape[0]
    A = np.vstack([np.hstack([J1, np.zeros((m1, 1))]), np.hstack([J2, -v2[:, None]])])
    bounds = [(lo - x, hi - x) for lo, hi, x in zip(box.lower, box.upper, q1)] + [(0.0, 1.0)]
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_eq=A, b_eq=np.concatenate([np.zeros(m1), -J2 @ q1]), bounds=bounds,
                  method="highs", options={"primal_feasibility_tolerance": 1e-10,
                                           "dual_feasibility_tolerance": 1e-10})
    assert m2 >= 1 and res.status in (0, 2), res.message
    return float(res.x[-1]) if res.status == 0 else None


@settings(**SETTINGS)
@given(problems(shifted=True))
def test_opt_sns_reaches_the_lp_scale_in_shifted_boxes(prob):
    """Boxes that may exclude 0 (acceleration limits): Opt-SNS's phase 1 finds a feasible scale
    whenever the LP has one, and ends at the LP-optimal scale with the minimum norm there."""
    J, v, box = prob
    s_lp = lp_scale(J, v, box, allow_none=True)
    opt = sns([Level(J, v)], box, optimal=True)
    basic = sns([Level(J, v)], box)
    for sol in (opt, basic):
        assert np.all(np.isfinite(sol.qdot)) and box.violation(sol.qdot) <= 1e-9
        if sol.info["levels"][0]["feasible"]:
            np.testing.assert_allclose(J @ sol.qdot, sol.scales[0] * v,
                                       atol=1e-8 * (1 + np.abs(v).max()))
    lev = opt.info["levels"][0]
    if s_lp is None:  # not even J qdot = 0 fits in the box
        assert not lev["feasible"] and opt.scales[0] == 0.0 and opt.status == "infeasible"
        assert not basic.info["levels"][0]["feasible"]
        return
    assert lev["feasible"] and opt.scales[0] == pytest.approx(s_lp, abs=1e-7)
    assert basic.scales[0] <= s_lp + 1e-9
    assert kkt_residual(J, opt.qdot, box) <= 1e-7 * (1 + np.linalg.norm(opt.qdot))
    assert opt.status == ("ok" if s_lp == 1.0 else "scaled" if opt.scales[0] > 0.0
                          else "infeasible")


@settings(**SETTINGS)
@given(st.integers(0, 2**32 - 1), st.integers(3, 8), st.booleans())
def test_second_level_scale_against_its_lp(seed, n, shifted):
    """Given what level 1 produced, level 2's scale vs the LP over the null space of level 1."""
    rng = np.random.default_rng(seed)
    m1 = int(rng.integers(1, n))
    m2 = int(rng.integers(1, n - m1 + 1))
    J1, J2 = rng.standard_normal((m1, n)), rng.standard_normal((m2, n))
    v1, v2 = rng.standard_normal(m1), rng.standard_normal(m2) * rng.choice([0.3, 1.0, 3.0])
    lo, hi = -rng.uniform(0.2, 2.0, n), rng.uniform(0.2, 2.0, n)
    if shifted:
        shift = rng.uniform(-0.5, 0.5, n) * (hi - lo)
        lo, hi = lo + shift, hi + shift
    box = Box(lo, hi)
    for optimal in (False, True):
        q1 = sns([Level(J1, v1)], box, optimal=optimal).qdot
        sol = sns([Level(J1, v1), Level(J2, v2)], box, optimal=optimal)
        s_lp = lp_scale_below(J1, q1, J2, v2, box)
        s2, feasible = sol.scales[1], sol.info["levels"][1]["feasible"]
        assert (1 in sol.info["unmet_levels"]) == (not sol.info["levels"][1]["met"])
        if s_lp is None:  # not even J2 qdot = 0 fits: reported so by both variants
            assert not feasible and s2 == 0.0 and 1 in sol.info["unmet_levels"]
        elif optimal:
            assert feasible and s2 == pytest.approx(s_lp, abs=1e-7)
        else:
            assert s2 <= s_lp + 1e-9


@settings(**SETTINGS)
@given(problems(zero_free=True), st.booleans())
def test_boxes_without_zero_are_respected(prob, optimal):
    J, v, box = prob
    sol = sns([Level(J, v), Level(np.eye(J.shape[1]), 0.1 * np.ones(J.shape[1]))], box,
              optimal=optimal)
    assert np.all(np.isfinite(sol.qdot)) and box.violation(sol.qdot) <= 1e-9
    lev = sol.info["levels"][0]
    if lev["feasible"]:
        np.testing.assert_allclose(J @ sol.qdot, sol.scales[0] * v,
                                   atol=1e-8 * (1 + np.abs(v).max()))
    else:
        assert sol.status == "infeasible" and sol.scales[0] == 0.0


def test_share_of_basic_sns_below_the_lp_scale(record_property):
    """Measured, not guaranteed: how often and by how much basic SNS misses the LP scale."""
    rng = np.random.default_rng(20240601)
    gaps, opt_gaps = [], []
    for i in range(N_BATCH):
        n = int(rng.integers(2, 9))
        J, v, box = make_problem(rng, n, int(rng.integers(1, n + 1)), KINDS[i % 4],
                                 float(rng.choice([1.0, 3.0, 10.0])))
        s_lp = lp_scale(J, v, box)
        gaps.append(s_lp - sns([Level(J, v)], box).scales[0])
        opt_gaps.append(s_lp - sns([Level(J, v)], box, optimal=True).scales[0])
    gaps, opt_gaps = np.array(gaps), np.array(opt_gaps)
    below = gaps > 1e-7
    summary = (f"basic SNS below the LP scale in {below.mean():.1%} of {N_BATCH} problems "
               f"(mean gap when below {gaps[below].mean() if below.any() else 0.0:.3f}, "
               f"max {gaps.max():.3f}); Opt-SNS max gap {np.abs(opt_gaps).max():.1e}")
    print(summary)
    record_property("sns_lp_gap", summary)
    assert np.all(gaps >= -1e-9)  # never above the LP optimum
    assert np.all(np.abs(opt_gaps) <= 1e-7)
    assert below.mean() < 0.15  # regression guard on this fixed batch (measured ~4-5 %)
