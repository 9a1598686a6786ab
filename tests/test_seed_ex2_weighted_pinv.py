"""Seed Ex. 2: the weighted pseudoinverse J_W^# = W^{-1/2} (J W^{-1/2})^#, valid when J loses rank.

Which identities hold (checked below): (i) J J# J = J, (ii) J# J J# = J#, (iii) (J J#)^T = J J#
and the W-weighted symmetry (J# J)^T W = W J# J; the plain symmetry (iv) (J# J)^T = J# J does
not hold for a general W (that is why J_W^# is not the Moore-Penrose pseudoinverse).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import InputError, weighted_pinv

SETTINGS = settings(derandomize=True, deadline=None, max_examples=60)


def random_case(seed, full_row_rank=False):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    m = int(rng.integers(1, n + 1)) if full_row_rank else int(rng.integers(1, 8))
    r = m if full_row_rank else int(rng.integers(0, min(m, n)))  # rank-deficient unless asked
    J = rng.standard_normal((m, r)) @ rng.standard_normal((r, n))
    M = rng.standard_normal((n, n))
    W = M @ M.T + 0.1 * np.eye(n)
    return J, W


def sym_inv_sqrt(W):
    """W^{-1/2}, the symmetric root, computed independently of the library (eigh)."""
    lam, Q = np.linalg.eigh(W)
    return (Q / np.sqrt(lam)) @ Q.T


def tol(J, Jw):
    return 1e-8 * (1.0 + np.abs(J).max()) * (1.0 + np.abs(Jw).max())


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_three_identities_and_weighted_symmetry_hold_for_rank_deficient_J(seed):
    J, W = random_case(seed)
    Jw = weighted_pinv(J, W)
    t = tol(J, Jw)
    np.testing.assert_allclose(J @ Jw @ J, J, atol=t)  # (i)
    np.testing.assert_allclose(Jw @ J @ Jw, Jw, atol=t * (1.0 + np.abs(Jw).max()))  # (ii)
    np.testing.assert_allclose((J @ Jw).T, J @ Jw, atol=t)  # (iii)
    np.testing.assert_allclose((Jw @ J).T @ W, W @ Jw @ J, atol=t * (1.0 + np.abs(W).max()))


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_it_is_the_symmetric_root_form_4(seed):
    J, W = random_case(seed)
    S = sym_inv_sqrt(W)
    ref = S @ np.linalg.pinv(J @ S, rcond=1e-10)
    np.testing.assert_allclose(weighted_pinv(J, W), ref, atol=tol(J, ref))


@SETTINGS
@given(st.integers(0, 2**31 - 1))
def test_it_equals_the_explicit_form_3_when_J_has_full_row_rank(seed):
    J, W = random_case(seed, full_row_rank=True)
    Wi = np.linalg.inv(W)
    ref = Wi @ J.T @ np.linalg.inv(J @ Wi @ J.T)
    np.testing.assert_allclose(weighted_pinv(J, W), ref, atol=tol(J, ref))


def test_plain_symmetry_iv_fails_for_a_general_weight():
    J, W = random_case(1, full_row_rank=True)
    Jw = weighted_pinv(J, W)
    assert np.abs((Jw @ J).T - Jw @ J).max() > 1e-3
    np.testing.assert_allclose(weighted_pinv(J, np.eye(J.shape[1])), np.linalg.pinv(J), atol=1e-10)


def test_it_gives_the_weighted_minimum_norm_least_squares_solution():
    rng = np.random.default_rng(4)
    J = rng.standard_normal((3, 1)) @ rng.standard_normal((1, 5))  # rank 1, v not in its range
    M = rng.standard_normal((5, 5))
    W = M @ M.T + np.eye(5)
    v = rng.standard_normal(3)
    x = weighted_pinv(J, W) @ v
    x_ls = np.linalg.pinv(J) @ v
    np.testing.assert_allclose(J @ x, J @ x_ls, atol=1e-10)  # also a least-squares solution
    Z = np.linalg.svd(J)[2][1:].T  # ker J
    for _ in range(20):  # any other least-squares solution has a larger W-norm
        y = x + Z @ rng.standard_normal(4)
        assert y @ W @ y >= x @ W @ x - 1e-10


def test_a_diagonal_given_as_a_vector_equals_the_diagonal_matrix():
    rng = np.random.default_rng(8)
    J = rng.standard_normal((2, 4))
    w = np.array([1.0, 2.0, 0.5, 3.0])
    np.testing.assert_allclose(weighted_pinv(J, w), weighted_pinv(J, np.diag(w)), atol=1e-12)


@pytest.mark.parametrize(
    "W, needle",
    [
        (np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "symmetric"),
        (np.diag([1.0, -1.0, 1.0]), "positive definite"),
        (np.zeros((3, 3)), "positive definite"),
        (np.array([1.0, 0.0, 1.0]), "positive diagonal"),
        (np.array([1.0, np.nan, 1.0]), "finite"),
        (np.eye(2), "shape"),
    ],
)
def test_a_weight_that_is_not_spd_raises_input_error(W, needle):
    with pytest.raises(InputError, match=needle):
        weighted_pinv(np.ones((1, 3)), W)
