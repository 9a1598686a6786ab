"""The rank rule shared by the QR helpers of hqp and sns.

Both factor a level's rows in the freedom, ``M`` (m x r), by one column-pivoted Householder QR
of ``M'`` (LAPACK ``dgeqp3``): hqp's :class:`~controller.methods.hqp.rowspace.RowSpace` and
sns's :func:`~controller.methods.sns.level.from_qr`. The numerical rank is the number of
diagonal entries of ``R`` above a threshold; the threshold is each method's own (its
documented options: hqp's ``rank_tol * max(1, |R_00|)``, sns's ``max(rcond * scale, atol)``).
"""

from __future__ import annotations

import numpy as np

_count_nonzero = np.count_nonzero
_abs = np.abs


def pivoted_rank(qr: np.ndarray, k: int, thr: float) -> int:
    """Numerical rank of ``M`` from the ``dgeqp3`` output ``qr`` of ``M'``.

    Args:
        qr: the factored ``M'`` as ``dgeqp3`` returns it (``R`` in its upper triangle).
        k: ``min(m, r)``, the number of diagonal entries of ``R`` (k >= 1).
        thr: the pivot threshold: an entry ``|R_ii|`` above it counts.

    Returns:
        The count of ``|R_ii| > thr``; ``dgeqp3`` orders them non-increasingly, so the
        matrix has full rank ``k`` when the last one is above ``thr`` (no count needed).
    """
    if abs(qr[k - 1, k - 1]) > thr:
        return k
    return int(_count_nonzero(_abs(qr.diagonal()) > thr))
