"""The rank rule of hqp and sns (controller/methods/_qr.py) against an independent oracle."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg.lapack import dgeqp3

from controller.methods._qr import pivoted_rank


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_pivoted_rank_is_the_number_of_singular_values_clearly_above_the_threshold(seed):
    """Random m x r matrices of a chosen rank: the count of |R_ii| above the threshold equals
    the rank (singular values from the SVD, an independent factorisation), with the threshold
    far from every singular value (rank decisions at the threshold itself are ill-posed)."""
    rng = np.random.default_rng(seed)
    m, r = int(rng.integers(1, 8)), int(rng.integers(1, 8))
    k = min(m, r)
    rank = int(rng.integers(0, k + 1))
    M = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, r)) if rank else np.zeros((m, r))
    qr, _, _, _, info = dgeqp3(np.asfortranarray(M.T))
    assert info == 0
    thr = 1e-8 * max(1.0, np.linalg.norm(M))
    sv = np.linalg.svd(M, compute_uv=False)
    assert pivoted_rank(qr, k, thr) == int((sv > 1e3 * thr).sum()) == rank


def test_full_rank_is_decided_by_the_last_pivot_alone():
    qr = np.diag([3.0, 2.0, 1.0])
    assert pivoted_rank(qr, 3, 0.5) == 3
    assert pivoted_rank(qr, 3, 1.5) == 2
    assert pivoted_rank(qr, 3, 5.0) == 0
