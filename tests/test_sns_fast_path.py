"""SNS fast path (the compiled ``sns_unsaturated``) against the plain path, and its rules.

The fast path solves a cycle whose every unsaturated increment fits the box in one compiled
call, and declines the rest, which the plain path (every level through ``sns_level``, the
reference) solves. Both must give the same velocity (to round-off: the kernel's
one-dimensional null-space rule divides instead of factoring), the same scales, statuses,
saturated joints, per-level records and unmet levels, on random stacks that saturate, do
not, exclude 0, have rank deficient or dependent levels, a gradient, and for Opt-SNS. The
kernel's certified rank rules (``one_dim_rank``, ``identity_rank_is_clear``) are checked
against the QR here.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import Box, InputError, Level
from controller.methods.sns import method as sns_module
from controller.methods.sns import sns
from controller.methods.sns.level import (
    identity_rank_is_clear,
    level_factor,
    one_dim,
    one_dim_rank,
)

try:
    from controller.methods.sns._kernel import sns_unsaturated as compiled_unsaturated
except ImportError:  # not built: the fast and the plain path are then the same path
    compiled_unsaturated = None

SETTINGS = {"derandomize": True, "deadline": None, "max_examples": 300}
KINDS = ["full", "full", "product", "zero_row", "dup_row", "above"]


def _jacobian(rng, m, n, kind, above):
    J = rng.standard_normal((m, n))
    if kind == "product" and m > 1:
        r = int(rng.integers(1, m))
        J = rng.standard_normal((m, r)) @ rng.standard_normal((r, n))
    elif kind == "zero_row" and m > 1:
        J[rng.integers(m)] = 0.0
    elif kind == "dup_row" and m > 1:
        J[1] = 2.0 * J[0]
    elif kind == "above" and above is not None:  # rows in the row space of the level above
        J = rng.standard_normal((m, above.shape[0])) @ above
    return J


@st.composite
def stacks(draw):
    """(levels, box, gradient): 1-4 levels on 2-8 joints, the first one often with m = n - 1
    (a one-dimensional null space below it, as a 6-D pose on 7 joints); boxes wide (nothing
    saturates), tight, excluding 0, shifted or unbounded."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(2, 8))
    count = draw(st.integers(1, 4))
    levels, above = [], None
    for k in range(count):
        m = n - 1 if (k == 0 and draw(st.booleans())) else draw(st.integers(1, n))
        J = _jacobian(rng, m, n, draw(st.sampled_from(KINDS)), above)
        b = rng.standard_normal(m) * draw(st.sampled_from([0.05, 0.3, 1.0, 3.0]))
        if rng.random() < 0.75:  # in the range of J
            b = J @ (np.linalg.pinv(J, rcond=1e-10) @ b)
        levels.append(Level(J, b, name=f"l{k}"))
        above = J
    kind = draw(st.sampled_from(["wide", "wide", "tight", "zero_free", "shifted", "unbounded"]))
    width = {"wide": 50.0, "tight": 0.5}.get(kind, 2.0)
    hi = rng.uniform(0.05, 1.0, n) * width
    lo = -rng.uniform(0.05, 1.0, n) * width
    if kind == "zero_free":
        j = int(rng.integers(n))
        lo[j], hi[j] = (0.1, 0.5) if rng.random() < 0.5 else (-0.5, -0.1)
    elif kind == "shifted":
        shift = rng.uniform(-0.5, 0.5, n) * (hi - lo)
        lo, hi = lo + shift, hi + shift
    elif kind == "unbounded":
        lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    gradient = rng.standard_normal(n) if draw(st.booleans()) else None
    return levels, Box(lo, hi), gradient


def _both(levels, box, **kw):
    """(fast path on, fast path off) solutions of the same problem."""
    assert sns_module._compiled_unsaturated is compiled_unsaturated
    fast = sns(levels, box, **kw)
    sns_module._compiled_unsaturated = None
    try:
        plain = sns(levels, box, **kw)
    finally:
        sns_module._compiled_unsaturated = compiled_unsaturated
    return fast, plain


def _fast_takes(levels, box, gradient):
    """Whether the compiled fast path answers (None when it is not built)."""
    if compiled_unsaturated is None:
        return None
    return compiled_unsaturated(levels, box.lower, box.upper, gradient, 1e-9, 1e-12) is not None


def _assert_same(fast, plain):
    np.testing.assert_allclose(fast.qdot, plain.qdot, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(fast.scales, plain.scales, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(fast.residuals, plain.residuals, rtol=0.0, atol=1e-12)
    assert fast.status == plain.status
    assert fast.saturated == plain.saturated
    fi, pi = fast.info, plain.info
    assert fi["saturated_sets"] == pi["saturated_sets"]
    assert fi["unmet_levels"] == pi["unmet_levels"]
    assert fi["iterations"] == pi["iterations"]
    assert fi["gradient_scale"] == pi["gradient_scale"]
    assert fi["optimal"] == pi["optimal"]
    assert fi["box_correction"] == pytest.approx(pi["box_correction"], abs=1e-12)
    assert len(fi["levels"]) == len(pi["levels"])
    for a, b in zip(fi["levels"], pi["levels"]):
        assert list(a) == list(b)  # same keys, same order
        for key in a:
            if isinstance(a[key], float):
                assert a[key] == pytest.approx(b[key], abs=1e-12), key
            else:
                assert a[key] == b[key], key


@settings(**SETTINGS)
@given(stacks(), st.booleans())
def test_fast_path_equals_plain_path(stack, optimal):
    levels, box, gradient = stack
    fast, plain = _both(levels, box, gradient=gradient, optimal=optimal)
    _assert_same(fast, plain)


@settings(**SETTINGS)
@given(stacks())
def test_fast_path_equals_plain_path_with_options(stack):
    levels, box, gradient = stack
    fast, plain = _both(levels, box, gradient=gradient, step=-0.5, tol=0.0,
                        rcond=1e-6)
    _assert_same(fast, plain)


def _panda_like(rng, width):
    """A 6-D pose, a 3-D point and a 7-D posture level on 7 joints (the bench's shapes)."""
    n = 7
    levels = [Level(rng.standard_normal((6, n)), rng.standard_normal(6) * 0.1, name="pose"),
              Level(rng.standard_normal((3, n)), rng.standard_normal(3) * 0.1, name="elbow"),
              Level(np.eye(n), rng.standard_normal(n) * 0.1, name="posture")]
    return levels, Box.symmetric(np.full(n, width))


@pytest.mark.parametrize("width", [5.0, 0.02])
@pytest.mark.parametrize("optimal", [False, True])
def test_panda_shapes_fast_and_plain_agree(width, optimal):
    """Wide box: the fast path does every level (and the gradient); tight box: it hands over
    to the plain path at the first level."""
    rng = np.random.default_rng(7)
    for _ in range(30):
        levels, box = _panda_like(rng, width)
        for lev_set, g in ((levels, None), (levels[:1], rng.standard_normal(7))):
            assert _fast_takes(lev_set, box, g) in (width > 1.0, None)
            fast, plain = _both(lev_set, box, gradient=g, optimal=optimal)
            _assert_same(fast, plain)
            if width > 1.0:
                assert fast.status == ("ok" if g is not None else "partial")
                assert fast.saturated == () and all(s == 1.0 for s in fast.scales)


def test_fast_path_hands_over_at_the_saturating_level():
    """Level 0 fits, level 1 leaves the box: the fast path declines and the plain path pins
    joints at level 1."""
    rng = np.random.default_rng(3)
    n = 5
    J0, J1 = rng.standard_normal((2, n)), rng.standard_normal((2, n))
    q1 = rng.standard_normal(n)
    levels = [Level(J0, np.zeros(2), name="a"), Level(J1, 10.0 * J1 @ q1, name="b")]
    box = Box.symmetric(np.full(n, 0.5))
    assert _fast_takes(levels, box, None) in (False, None)
    fast, plain = _both(levels, box)
    _assert_same(fast, plain)
    assert not fast.info["saturated_sets"][0] and fast.info["levels"][0]["rank"] == 2
    assert fast.info["saturated_sets"][1]  # the second level pinned joints


def test_one_dim_rank_matches_the_qr_rule():
    """The certified rank of ``J z`` (one column) is the QR's rank, or -1 (too close to call)
    near the threshold (always at it); far from it, it always decides."""
    rng = np.random.default_rng(11)
    rcond, atol = 1e-9, 1e-12
    for i in range(400):
        m, n = int(rng.integers(1, 7)), int(rng.integers(2, 9))
        J = rng.standard_normal((m, n))
        z = rng.standard_normal(n)
        z /= np.linalg.norm(z)
        # put J z at a random distance from the rank threshold (often right at it)
        base = rcond * np.linalg.norm(J)
        target = base * float(np.exp(rng.uniform(-3, 3))) if i % 2 else base * (1 + 1e-14)
        Mv0 = J @ z
        if np.linalg.norm(Mv0) > 0:
            J = J + np.outer((target / np.max(np.abs(Mv0)) - 1.0) * Mv0, z)
        Mv = J @ z
        r = one_dim_rank(J, Mv, float(Mv @ Mv), rcond, atol)
        ref = level_factor(J, z[:, None], rcond, atol, null=True).rank
        assert r in (ref, -1)
        ratio = np.max(np.abs(Mv)) / max(rcond * np.linalg.norm(J), atol)
        if not 0.1 < ratio < 10.0:
            assert r == ref
        elif abs(ratio - 1.0) < 1e-12:
            assert r == -1  # left to the QR


def test_one_dim_keeps_the_einsum_rule_at_the_threshold():
    """``one_dim`` decides ``|J z|^2 > max(rcond^2 |J|_F^2, atol^2)`` as before (einsum sum)
    even when the BLAS sum of ``|J|_F^2`` alone would decide differently."""
    rng = np.random.default_rng(5)
    rcond, atol = 1e-3, 0.0
    for _ in range(200):
        J = rng.standard_normal((3, 4))
        z = rng.standard_normal(4)
        z /= np.linalg.norm(z)
        Mv = J @ z
        lim = rcond * rcond * float(np.einsum("ij,ij->", J, J))
        # scale the component of J along z so that |J z|^2 is within a few ulps of lim
        J = J + np.outer(Mv * (np.sqrt(lim / float(Mv @ Mv)) * (1 + rng.uniform(-4e-16, 4e-16))
                               - 1.0), z)
        Mv = J @ z
        want = float(Mv @ Mv) > max(rcond * rcond * float(np.einsum("ij,ij->", J, J)),
                                    atol * atol)
        got = one_dim(J, z, np.ones(3), rcond, atol) is not None
        assert got == want


def test_gradient_validation_is_unchanged():
    """The read-only gradient shortcut accepts what check_stack accepts and refuses the rest."""
    J = np.array([[1.0, 0.0, 0.0]])
    box = Box.symmetric([1.0, 1.0, 1.0])
    ref = sns([Level(J, [0.1])], box, gradient=np.array([0.1, 0.2, 0.3]))
    for g in ([0.1, 0.2, 0.3], np.array([[0.1], [0.2], [0.3]]), np.array([0.1, 0.2, 0.3], "f4")):
        np.testing.assert_allclose(sns([Level(J, [0.1])], box, gradient=g).qdot, ref.qdot,
                                   atol=1e-7)
    for g, msg in (([0.1, np.nan, 0.0], "finite"), ([0.1, 0.2], "shape"),
                   (np.array([np.inf, 0.0, 0.0]), "finite")):
        with pytest.raises(InputError, match=msg):
            sns([Level(J, [0.1])], box, gradient=g)
    g = np.array([0.1, 0.2, 0.3])
    sns([Level(J, [0.1])], box, gradient=g, step=2.0)
    np.testing.assert_array_equal(g, [0.1, 0.2, 0.3])  # not modified


@settings(**SETTINGS)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_a_posture_level_is_solved_without_a_qr_and_equals_the_plain_path(seed, optimal):
    """A posture of every joint below levels that leave d > 1 freedom: the fast path's
    ``Z Z' t`` (rank d, certified by identity_rank_is_clear) against the plain path's QR."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 12))
    levels = []
    free = n
    while free > 2 and len(levels) < 2:
        m = int(rng.integers(1, free - 1))
        levels.append(Level(rng.standard_normal((m, n)), rng.standard_normal(m) * 0.2,
                            name=f"l{len(levels)}"))
        free -= m
    levels.append(Level(np.eye(n), rng.standard_normal(n) * 0.3, name="posture"))
    width = float(rng.choice([100.0, 2.0, 0.3]))
    box = Box.symmetric(np.full(n, width))
    gradient = rng.standard_normal(n) if rng.random() < 0.3 else None
    if _fast_takes(levels, box, gradient):
        ranks = compiled_unsaturated(levels, box.lower, box.upper, gradient, 1e-9, 1e-12)[2]
        assert ranks[-1] == free  # the posture level's rank: the freedom it had
    fast, plain = _both(levels, box, gradient=gradient, optimal=optimal)
    _assert_same(fast, plain)


def test_identity_rank_is_clear_is_the_qr_rank():
    """The certificate holds where it claims: the QR of an orthonormal Z' has rank d."""
    rng = np.random.default_rng(4)
    for _ in range(200):
        n = int(rng.integers(2, 40))
        d = int(rng.integers(1, n + 1))
        Z = np.linalg.qr(rng.standard_normal((n, d)))[0]
        assert identity_rank_is_clear(n, d, 1e-9, 1e-12)
        assert level_factor(np.eye(n), Z, 1e-9, 1e-12).rank == d
    assert not identity_rank_is_clear(100, 50, 0.02, 1e-12)  # a huge rcond
