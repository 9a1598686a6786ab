# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""SNS when no joint saturates, compiled: the common case of the control loop in one call.

The same computation as the reference, the plain per-level path of
:func:`controller.methods.sns.sns` (:func:`~controller.methods.sns.level.sns_level` level by
level), on a cycle where every level's unsaturated increment (and the gradient step) keeps
the point inside the box: the same LAPACK factorizations as
:func:`~controller.methods.sns.level.level_factor` (``dgeqp3``, ``dtrtrs``, ``dorgqr`` through
:mod:`scipy.linalg.cython_lapack`), the same rank rules, and the products by BLAS (``dgemv``,
``dgemm`` through :mod:`scipy.linalg.cython_blas`), so the same point up to rounding. Two
shortcuts skip a QR: a one-dimensional null space (``(J z)^# t = (J z . t) / |J z|^2``, rank
by :func:`~controller.methods.sns.level.one_dim_rank`'s certified rule) and a posture of every
joint (``Z Z' t``, rank by :func:`~controller.methods.sns.level.identity_rank_is_clear`).
On top it returns what :func:`controller.methods.sns.sns` builds its Solution from: the box
margins, each level's rank and residual ``|A qdot - b|`` and ``|b|``.

Every decision that rounding could tip is taken only when it is clear by a relative margin of
1e-8 (rank tests against their thresholds); anything else is declined (None) and the caller
runs the reference path, which then takes the same decision with its own rounding. Declined:

* a point (after any level, or after the gradient step) with a joint outside its bounds, even
  within ``tol``: the saturation of the plain path takes over;
* a first level that is empty, rank deficient or with more rows than joints (it may be
  unreachable); a lower level ``J Z`` that is rank deficient or has more rows than freedom
  (the plain path's normal equations), except a posture of every joint (``J = I``: ``J Z``
  has orthonormal columns, see :func:`controller.methods.sns.level.identity_rank_is_clear`); a
  rank decision too close to its threshold;
* arrays that are not C-contiguous float64 of the expected shapes.
"""

from libc.math cimport fabs, sqrt, INFINITY
from libc.stdlib cimport free, malloc
from libc.string cimport memcpy, memset

cimport numpy as cnp
from scipy.linalg.cython_blas cimport dgemm, dgemv
from scipy.linalg.cython_lapack cimport dgeqp3, dorgqr, dtrtrs

cnp.import_array()

include "_ckernel_common.pxi"

#: unit round-off of float64, as in controller.methods.sns.level
cdef double _EPS = 2.3e-16
#: relative margin by which a rank decision must be clear to be taken here
cdef double _CLEAR = 1e-8


cdef inline bint _inside(const double* x, const double* lo, const double* up, int n,
                         double lim2) noexcept:
    """Every joint of ``x`` within its bounds (first an inner-radius test: ``|x|^2 <= lim2``
    means every joint is more than 1e-9 inside)."""
    cdef int i
    cdef double s = 0.0
    for i in range(n):
        s += x[i] * x[i]
    if s <= lim2:
        return True
    for i in range(n):
        if not (x[i] >= lo[i] and x[i] <= up[i]):
            return False
    return True


def sns_unsaturated(levels, object lower_obj, object upper_obj, object grad_obj,
                    double rcond, double atol):
    """The SNS solution of equality ``levels`` when no joint needs to saturate.

    Args:
        levels: the stack's equality levels (:class:`~controller.problem.Level`,
            ``A qdot = lower`` with ``n`` columns), the highest priority first.
        lower_obj, upper_obj: (n,) the box [rad/s].
        grad_obj: (n,) the gradient step (``step * gradient``) of the last level, or None.
        rcond, atol: the rank tolerances of :func:`controller.methods.sns.sns`.

    Returns:
        ``(qdot, margin, ranks, residuals, b_norms, iterations)``: the velocity [rad/s], the
        (n,) distance of each joint to its nearer bound [rad/s], per level its rank in the
        freedom left (-1: the level could not act: no freedom, no rows, or rank 0 below the
        first), ``|A qdot - b|`` and ``|b|``, and the number of increments applied (the
        gradient step included); None when declined (see the module docstring).
    """
    cdef Py_ssize_t nlev = len(levels)
    if nlev == 0:
        return None
    cdef list As = []
    cdef list bs = []
    cdef _Call c  # the box c.lo / c.up, the gradient step c.extra (NULL: none), the memory
    if not _begin_call(levels, lower_obj, upper_obj, grad_obj, As, bs, 1, &c):
        return None
    cdef int n = c.n, mmax = c.mmax
    cdef int k, i, j, l, m
    cdef cnp.ndarray x_out = _empty_vector(n)
    cdef cnp.ndarray margin_out = _empty_vector(n)
    cdef double* qd = <double*>cnp.PyArray_DATA(x_out)
    cdef double* mg = <double*>cnp.PyArray_DATA(margin_out)

    cdef double* Z = c.mem         # (n x d), column-major, leading dimension n
    cdef double* Znew = Z + n * n
    cdef double* Q = Znew + n * n  # (d x d), column-major
    cdef double* Mt = Q + n * n    # (d x m): (J Z)'
    cdef double* t = Mt + n * mmax  # (m,)
    cdef double* y = t + mmax      # (m,)
    cdef double* z = y + mmax      # (d,)
    cdef double* full = z + n      # (n,) the level's increment
    cdef double* new = full + n    # (n,)
    cdef double* tau = new + n     # (n,) Householder scalars
    cdef double* work = tau + n

    cdef int d = n, r, info = 0, nrhs = 1, it = 0
    cdef bint null, have_Z = False, acted
    cdef double s, nn, fro2, fro, rel, err, thr, lim, lim2, rho, big
    cdef const double* A
    cdef const double* b
    cdef double* tmp
    cdef char trans_t = b'T'
    cdef char trans_n = b'N'
    cdef int one = 1
    cdef double one_d = 1.0, zero_d = 0.0, minus_one = -1.0
    cdef bint identity
    ranks = []

    # the inner radius of the box around 0 (< 0 when it excludes 0)
    rho = INFINITY
    for i in range(n):
        s = c.up[i] if c.up[i] < -c.lo[i] else -c.lo[i]
        if s < rho:
            rho = s
    lim = rho - 2e-9
    lim2 = lim * lim * (1.0 - 1e-10) if lim > 0.0 else -1.0

    try:
        # ---- the first level (qd = 0, Z = I)
        m = _level_rows(As, bs, 0, &A, &b)
        null = nlev > 1 or c.extra != NULL
        if m == 0 or m > n:
            return None
        for i in range(m):  # Mt = J' (n x m), the same matrix f2py hands dgeqp3
            for j in range(n):
                Mt[j + i * n] = A[i * n + j]
        memset(c.jpvt, 0, m * sizeof(int))
        dgeqp3(&n, &m, Mt, &n, c.jpvt, tau, work, &c.lwork, &info)
        if info != 0:
            return None
        thr = rcond * fabs(Mt[0])
        if thr < atol:
            thr = atol
        # the same QR output as level_factor's: its rank decision is taken bit for bit
        if not fabs(Mt[(m - 1) + (m - 1) * n]) > thr:
            return None  # rank deficient: maybe unreachable, the plain path decides
        if _row_space_solve(n, m, Mt, c.jpvt, tau, b, y, Q, work, c.lwork):
            return None
        dgemv(&trans_n, &n, &m, &one_d, Q, &n, y, &one, &zero_d, qd, &one)  # qd = Q1 y
        if not _inside(qd, c.lo, c.up, n, lim2):
            return None
        if null:
            d = n - m
            memcpy(Z, &Q[m * n], n * d * sizeof(double))
            have_Z = True
        ranks.append(m)
        it = 1

        # ---- the levels below, in the freedom Z (n x d) left by those above
        for k in range(1, nlev):
            m = _level_rows(As, bs, k, &A, &b)
            acted = False
            r = 0
            if d > 0 and m > 0:
                null = k < nlev - 1 or c.extra != NULL
                memcpy(t, b, m * sizeof(double))  # t = b - J qd (J row-major = J' for BLAS)
                dgemv(&trans_t, &n, &m, &minus_one, <double*>A, &n, qd, &one, &one_d, t, &one)
                identity = m == n and d > 1 and A[0] == 1.0 and _is_identity(A, n)
                if identity:
                    # a posture of every joint: (J Z)^# t = Z' t (identity_rank_is_clear)
                    thr = rcond * sqrt(<double>n)
                    if thr < atol:
                        thr = atol
                    if not 1.0 / sqrt(<double>(n - d + 1)) > thr * (1.0 + 1e-8):
                        return None
                    dgemv(&trans_t, &n, &d, &one_d, Z, &n, t, &one, &zero_d, z, &one)
                    dgemv(&trans_n, &n, &d, &one_d, Z, &n, z, &one, &zero_d, full, &one)
                    acted = True
                    r = d
                    if null:
                        d = 0  # it takes all the freedom left
                elif d > 1 and m > d:
                    return None  # more rows than freedom: the plain path's normal equations
                else:
                    fro2 = 0.0
                    for i in range(m * n):
                        fro2 += A[i] * A[i]
                    # Mt = (J Z)' = Z' J' (d x m)
                    dgemm(&trans_t, &trans_n, &d, &m, &n, &one_d, Z, &n, <double*>A, &n,
                          &zero_d, Mt, &d)
                if identity:
                    pass
                elif d == 1:  # (J z)^# t = (J z . t) / |J z|^2; no room is left after it
                    nn = 0.0
                    for i in range(m):
                        nn += Mt[i] * Mt[i]
                    rel = 4.0 * (m * n + 2) * _EPS + _CLEAR
                    if null:  # one_dim_rank's certified rule, with the margin _CLEAR
                        fro = sqrt(fro2)
                        err = 2.0 * (n + 2) * _EPS * fro
                        thr = rcond * fro
                        if thr < atol:
                            thr = atol
                        if sqrt(nn / m) * (1.0 - rel) - err > thr * (1.0 + rel):
                            acted = True
                        elif not sqrt(nn) * (1.0 + rel) + err <= thr * (1.0 - rel):
                            return None  # too close to call here
                    else:  # one_dim's rule
                        lim = rcond * rcond * fro2
                        if lim < atol * atol:
                            lim = atol * atol
                        if nn > lim * (1.0 + rel):
                            acted = True
                        elif not nn <= lim * (1.0 - rel):
                            return None
                    if acted:
                        s = 0.0
                        for i in range(m):
                            s += Mt[i] * t[i]
                        s = s / nn
                        for i in range(n):
                            full[i] = Z[i] * s
                        r = 1
                        if null:
                            d = 0  # the one-dimensional freedom is used up
                else:  # level_factor: pivoted QR of (J Z)', rank against rcond |J|_F
                    thr = rcond * sqrt(fro2)
                    if thr < atol:
                        thr = atol
                    memset(c.jpvt, 0, m * sizeof(int))
                    dgeqp3(&d, &m, Mt, &d, c.jpvt, tau, work, &c.lwork, &info)
                    if info != 0:
                        return None
                    if not fabs(Mt[(m - 1) + (m - 1) * d]) > thr * (1.0 + _CLEAR):
                        return None  # rank deficient, or too close to call: the plain path
                    if _row_space_solve(d, m, Mt, c.jpvt, tau, t, y, Q, work, c.lwork):
                        return None
                    # z = Q1 y (d,), then full = Z z
                    dgemv(&trans_n, &d, &m, &one_d, Q, &d, y, &one, &zero_d, z, &one)
                    dgemv(&trans_n, &n, &d, &one_d, Z, &n, z, &one, &zero_d, full, &one)
                    acted = True
                    r = m
                    if null:  # Z <- Z Q2 (Q2 = Q[:, m:], d x (d - m))
                        l = d - m
                        dgemm(&trans_n, &trans_n, &n, &l, &d, &one_d, Z, &n, &Q[m * d], &d,
                              &zero_d, Znew, &n)
                        tmp = Z
                        Z = Znew
                        Znew = tmp
                        d = d - m
            if not acted:
                ranks.append(-1)
                continue
            for i in range(n):
                new[i] = qd[i] + full[i]
            if not _inside(new, c.lo, c.up, n, lim2):
                return None
            memcpy(qd, new, n * sizeof(double))
            it += 1
            ranks.append(r)

        # ---- the gradient step in the freedom left: qd + Z Z' grad
        if c.extra != NULL and d > 0:
            dgemv(&trans_t, &n, &d, &one_d, Z, &n, <double*>c.extra, &one, &zero_d, z, &one)
            memcpy(new, qd, n * sizeof(double))
            dgemv(&trans_n, &n, &d, &one_d, Z, &n, z, &one, &one_d, new, &one)
            if not _inside(new, c.lo, c.up, n, lim2):
                return None
            memcpy(qd, new, n * sizeof(double))
            it += 1
            gradient_step = True
        else:
            gradient_step = False

        _margins(qd, c.lo, c.up, n, mg)
        residuals = []
        b_norms = []
        for k in range(nlev):
            m = _level_rows(As, bs, k, &A, &b)
            big = 0.0
            for i in range(m):
                big += b[i] * b[i]
            residuals.append(sqrt(_residual_sq(A, b, qd, m, n, t)))
            b_norms.append(sqrt(big))
        return x_out, margin_out, ranks, residuals, b_norms, it, gradient_step
    finally:
        free(c.mem)
        free(c.jpvt)

