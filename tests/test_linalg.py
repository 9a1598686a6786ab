"""controller.linalg: pseudoinverses, rank, damping schedule, null-space projector and basis."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import InputError
from controller import linalg as la

SETTINGS = settings(derandomize=True, deadline=None, max_examples=60)


def low_rank(rng, m, n, r):
    """A random (m, n) matrix of rank exactly r (r <= min(m, n))."""
    return rng.standard_normal((m, r)) @ rng.standard_normal((r, n))


dims = st.tuples(st.integers(1, 7), st.integers(1, 8), st.integers(0, 2**31 - 1))


@SETTINGS
@given(dims)
def test_pinv_svd_meets_the_four_moore_penrose_conditions_when_rank_deficient(d):
    m, n, seed = d
    rng = np.random.default_rng(seed)
    r = int(rng.integers(0, min(m, n) + 1))
    J = low_rank(rng, m, n, r)
    P = la.pinv_svd(J)
    assert P.shape == (n, m)
    scale = 1.0 + np.abs(J).max() * np.abs(P).max()
    np.testing.assert_allclose(J @ P @ J, J, atol=1e-9 * scale)
    np.testing.assert_allclose(P @ J @ P, P, atol=1e-9 * scale * np.abs(P).max())
    np.testing.assert_allclose((J @ P).T, J @ P, atol=1e-9 * scale)
    np.testing.assert_allclose((P @ J).T, P @ J, atol=1e-9 * scale)
    assert la.rank(J) == r


@pytest.mark.parametrize("cond", [1.0, 10.0, 1e5, 1e9])
def test_pinv_svd_matches_numpy_on_both_the_cholesky_and_the_svd_path(cond):
    rng = np.random.default_rng(3)
    U, _ = np.linalg.qr(rng.standard_normal((4, 4)))
    V, _ = np.linalg.qr(rng.standard_normal((7, 7)))
    s = np.geomspace(1.0, 1.0 / cond, 4)
    J = (U * s) @ V[:4]
    ref = np.linalg.pinv(J, rcond=1e-12)
    np.testing.assert_allclose(la.pinv_svd(J), ref, rtol=1e-6 * cond, atol=1e-9 * cond)
    dec = la.decompose(J)
    assert dec.rank == 4
    assert (dec.sigma is None) == (cond <= 10.0)  # Cholesky fast path only when well conditioned
    # a fast-path result is only returned when it is provably full rank: sigma cut at rcond
    if cond > 2.0:
        assert la.decompose(J, rcond=1.5 / cond).rank == 3


def test_tall_zero_and_empty_matrices():
    rng = np.random.default_rng(0)
    J = rng.standard_normal((7, 3))
    np.testing.assert_allclose(la.pinv_svd(J) @ J, np.eye(3), atol=1e-12)
    assert np.array_equal(la.pinv_svd(np.zeros((2, 3))), np.zeros((3, 2)))
    assert la.rank(np.zeros((2, 3))) == 0
    assert la.pinv_svd(np.zeros((0, 3))).shape == (3, 0)
    np.testing.assert_array_equal(la.null_space_basis(np.zeros((0, 3))), np.eye(3))
    assert la.rank(np.zeros((0, 3))) == 0


def test_atol_makes_a_numerically_zero_matrix_rank_zero():
    J = np.array([[6e-17, -3e-17, 0.0]])
    assert la.rank(J) == 1  # relative tolerance alone sees a "full-rank" row
    assert la.rank(J, atol=1e-12) == 0
    assert np.abs(la.pinv_svd(J, atol=1e-12)).max() == 0.0


def test_damped_pinv_tends_to_pinv_as_damping_goes_to_zero_on_full_rank_J():
    rng = np.random.default_rng(5)
    J = rng.standard_normal((3, 6))
    ref = np.linalg.pinv(J)
    errs = [np.abs(la.damped_pinv(J, lam) - ref).max() for lam in (1e-1, 1e-2, 1e-3, 1e-4)]
    assert all(b < a / 50 for a, b in itertools.pairwise(errs))  # O(lambda^2)
    assert errs[-1] < 1e-6
    np.testing.assert_allclose(la.damped_pinv(J, 0.0), ref, atol=1e-12)


@pytest.mark.parametrize("r", [3, 2, 0])
def test_damped_pinv_is_the_dls_formula_and_stays_bounded_when_singular(r):
    rng = np.random.default_rng(7)
    J = low_rank(rng, 3, 5, r)
    lam = 0.3
    ref = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(3), np.eye(3))
    np.testing.assert_allclose(la.damped_pinv(J, lam), ref, atol=1e-12)
    assert np.abs(la.damped_pinv(J, lam)).max() <= 1.0 / (2 * lam) + 1e-12  # s/(s^2+l^2) <= 1/2l


def test_schedule_gives_zero_damping_away_from_the_singular_region():
    rng = np.random.default_rng(11)
    U, _ = np.linalg.qr(rng.standard_normal((2, 2)))
    V, _ = np.linalg.qr(rng.standard_normal((4, 4)))

    def jac(sigma_min):
        return (U * np.array([2.0, sigma_min])) @ V[:2]

    far = jac(0.5)
    dec = la.decompose(far, damping=0.2, eps=0.1)
    assert dec.damping_sq == 0.0
    np.testing.assert_allclose(dec.pinv, np.linalg.pinv(far), atol=1e-12)
    near = jac(0.05)
    dec = la.decompose(near, damping=0.2, eps=0.1)
    assert dec.damping_sq == pytest.approx((1 - 0.5**2) * 0.04)
    lam2 = dec.damping_sq
    ref = near.T @ np.linalg.inv(near @ near.T + lam2 * np.eye(2))
    np.testing.assert_allclose(la.damped_pinv(near, 0.2, eps=0.1), ref, atol=1e-12)
    at = jac(0.0)
    assert la.decompose(at, damping=0.2, eps=0.1).damping_sq == pytest.approx(0.04)
    assert la.damping_schedule(0.3, 0.2, None) == pytest.approx(0.04)
    assert la.damping_schedule(0.3, 0.2, 0.3) == 0.0


@SETTINGS
@given(dims)
def test_projector_and_basis_span_the_null_space(d):
    m, n, seed = d
    rng = np.random.default_rng(seed)
    r = int(rng.integers(0, min(m, n) + 1))
    J = low_rank(rng, m, n, r)
    P = la.null_space_projector(J)
    Z = la.null_space_basis(J)
    assert Z.shape == (n, n - r)
    tol = 1e-9 * (1.0 + np.abs(J).max())
    np.testing.assert_allclose(J @ P, 0.0, atol=tol)
    np.testing.assert_allclose(P @ P, P, atol=1e-9)
    np.testing.assert_allclose(P, P.T, atol=1e-9)
    np.testing.assert_allclose(Z.T @ Z, np.eye(n - r), atol=1e-12)
    np.testing.assert_allclose(J @ Z, 0.0, atol=tol)
    np.testing.assert_allclose(Z @ Z.T, P, atol=1e-8)
    dec = la.decompose(J, basis=True)
    assert dec.rank == r and dec.basis.shape == Z.shape


def test_basis_has_no_tiny_entries():
    J = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 1.0, 0.0]])
    Z = la.null_space_basis(J)
    nz = np.abs(Z[Z != 0.0])
    assert nz.size and nz.min() >= 1e-14
    np.testing.assert_allclose(Z[0], 0.0, atol=0.0)  # joint 0 is fixed by row 0: exactly zero


def test_projector_accepts_a_given_pseudoinverse_and_checks_its_shape():
    J = np.array([[1.0, 2.0, 0.0]])
    W = np.array([1.0, 4.0, 2.0])
    Pw = la.null_space_projector(J, la.weighted_pinv(J, W))
    np.testing.assert_allclose(J @ Pw, 0.0, atol=1e-14)
    np.testing.assert_allclose(Pw.T @ np.diag(W), np.diag(W) @ Pw, atol=1e-12)  # W-symmetric
    with pytest.raises(InputError, match="J_pinv"):
        la.null_space_projector(J, np.zeros((1, 3)))


def test_weight_inverse_root_squares_to_the_inverse_weight():
    rng = np.random.default_rng(2)
    M = rng.standard_normal((4, 4))
    W = M @ M.T + 0.5 * np.eye(4)
    S = la.weight_inverse_root(W)
    np.testing.assert_allclose(S @ S.T, np.linalg.inv(W), atol=1e-10)
    np.testing.assert_allclose(la.weight_inverse_root([4.0, 1.0]), np.diag([0.5, 1.0]))


@pytest.mark.parametrize(
    "call, needle",
    [
        (lambda: la.pinv_svd([[np.nan, 1.0]]), "finite"),
        (lambda: la.pinv_svd(np.zeros((2, 2, 2))), "2-D"),
        (lambda: la.pinv_svd([["a", 1.0]]), "numeric"),
        (lambda: la.pinv_svd(np.eye(2), rcond=1.5), "rcond"),
        (lambda: la.rank(np.eye(2), atol=-1.0), "atol"),
        (lambda: la.damped_pinv(np.eye(2), -0.1), "damping"),
        (lambda: la.damped_pinv(np.eye(2), 0.1, eps=0.0), "eps"),
        (lambda: la.damped_pinv(np.eye(2), "x"), "damping"),
        (lambda: la.weighted_pinv(np.eye(2), np.eye(3)), "shape"),
    ],
)
def test_bad_input_raises_input_error_naming_it(call, needle):
    with pytest.raises(InputError, match=needle):
        call()
