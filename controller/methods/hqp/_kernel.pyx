# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""The closed-form HQP equality cascade, compiled: one call per control cycle.

The same computation as the optimistic run of :func:`controller.methods.hqp.cascade.run` on
an equality-only stack (its reference: read that module's docstring first), in C: the same
LAPACK factorizations as :class:`~controller.methods.hqp.rowspace.RowSpace` (``dgeqp3``,
``dtrtrs``, ``dorgqr``, ``dgels``, called through :mod:`scipy.linalg.cython_lapack`) in the
same order and the same rank rule, and the products by BLAS (``dgemv``, ``dgemm`` through
:mod:`scipy.linalg.cython_blas`), so the same point up to rounding (~1e-16 relative); a
posture level of every joint (``A = I``) takes ``Z' rhs`` without a QR. On top, it computes
what :func:`controller.methods.hqp.method._solution` needs of that point (the box margins and
each level's slack), so a cycle of the common case makes one call instead of about sixty.

When the point leaves the box relaxed by ``box_tol`` it returns the same hand-over to the
general cascade as the reference run leaves in ``Cascade.handover`` (a
:class:`~controller.methods.hqp.state.Resume`: the first level whose point is outside, and
the state before it), whose QPs then handle the active box. It declines the rest, returning
None so that the caller runs the reference cascade:

* a level with a rank-deficient restriction ``A Z`` (near a singularity: rare in a loop),
* arrays that are not C-contiguous float64 of the expected shapes (never the case for the
  levels :class:`controller.stack.Stack` builds; the reference accepts anything).

Storage: ``A`` (m x n) is row-major as numpy holds it; the freedom ``Z`` (n x r), the
factored ``M' = (A Z)'`` (r x m) and ``Q`` (r x r) are column-major, as LAPACK wants them.
"""

from libc.math cimport fabs, sqrt, INFINITY
from libc.stdlib cimport free, malloc
from libc.string cimport memcpy, memset

cimport numpy as cnp

from controller.methods.hqp.state import Resume

include "_ckernel_common.pxi"
from scipy.linalg.cython_blas cimport dgemm, dgemv
from scipy.linalg.cython_lapack cimport dgels, dgeqp3, dgeqrf, dormqr, dorgqr, dtrtrs

import numpy as np

cnp.import_array()


cdef inline bint _usable_1d(object arr) noexcept:
    return _usable(arr, 1)


cdef void _clip_into(double* x, const double* lo, const double* up, int n) noexcept:
    """``x = min(max(x, lo), up)`` in place (numpy's order)."""
    cdef int i
    for i in range(n):
        if x[i] < lo[i]:
            x[i] = lo[i]
        if x[i] > up[i]:
            x[i] = up[i]


cdef object _vector(const double* v, int n):
    """A new (n,) array holding ``v``."""
    cdef cnp.ndarray out = _empty_vector(n)
    memcpy(cnp.PyArray_DATA(out), v, n * sizeof(double))
    return out


cdef object _matrix(const double* M, int n, int r):
    """A new (n, r) array (Fortran order) holding the column-major ``M`` (leading dim n)."""
    cdef cnp.npy_intp dims[2]
    dims[0] = n
    dims[1] = r
    cdef cnp.ndarray out = cnp.PyArray_EMPTY(2, dims, cnp.NPY_DOUBLE, 1)
    if r > 0:
        memcpy(cnp.PyArray_DATA(out), M, n * r * sizeof(double))
    return out


def equality_cascade(levels, object lower_obj, object upper_obj, object target_obj,
                     double rank_tol, double box_tol):
    """The strict-priority solution of equality ``levels`` when it lies inside the box.

    Args:
        levels: equality :class:`~controller.problem.Level` objects, highest priority first
            (``A qdot = lower``), each of ``n`` columns.
        lower_obj, upper_obj: (n,) the box [rad/s]; the cascade starts at its point closest
            to 0.
        target_obj: (n,) the final level's target (``step * gradient``), or None (min-norm).
        rank_tol: rank threshold of the QRs (as in ``RowSpace``).
        box_tol: relaxation of the box in the feasibility check [rad/s].

    Returns:
        ``(qdot, free_dims, margin, closest, raw, slacks)``: the point clipped into the box
        (when it left it by at most ``box_tol``), the dimension of the freedom left, the (n,)
        distance of each joint to its nearer bound [rad/s], its minimum, the box violation
        before clipping [rad/s], and the list of each level's slack ``||A qdot - b||``;
        a :class:`~controller.methods.hqp.state.Resume` when the point is outside the box
        relaxed by ``box_tol``; None when the case is declined (see the module docstring).
    """
    cdef list As = []  # every level's arrays, checked before any arithmetic
    cdef list bs = []
    cdef _Call c  # the box c.lo / c.up, the target c.extra (NULL: min-norm), the memory
    if not _begin_call(levels, lower_obj, upper_obj, target_obj, As, bs, 2, &c):
        return None
    cdef int n = c.n, mmax = c.mmax
    cdef Py_ssize_t nlev = len(levels)
    cdef int k, i, j, l, m
    cdef cnp.ndarray x_out = _empty_vector(n)
    cdef cnp.ndarray margin_out = _empty_vector(n)
    cdef double* x = <double*>cnp.PyArray_DATA(x_out)
    cdef double* mg = <double*>cnp.PyArray_DATA(margin_out)

    # the memory: Z, Znew, Q (n*n each), Mt (n*mmax), M (mmax*n), rhs, y (mmax), z, step, tau,
    # xprev (n), then LAPACK's work
    cdef double* Z = c.mem
    cdef double* Znew = Z + n * n
    cdef double* Q = Znew + n * n
    cdef double* Mt = Q + n * n
    cdef double* Mc = Mt + n * mmax
    cdef double* rhs = Mc + n * mmax
    cdef double* y = rhs + mmax
    cdef double* z = y + mmax
    cdef double* step = z + n
    cdef double* tau = step + n
    cdef double* xprev = tau + n  # x before the current level (for a hand-over)
    cdef double* work = xprev + n

    cdef bint have_Z = False  # False: the freedom is every joint (Z = I)
    cdef bint at_origin = True
    cdef bint identity, full, has_null
    cdef int r = n, p, info = 0, one = 1, nrhs = 1, new_r
    cdef double s, nn, big, thr, closest, raw
    cdef const double* A
    cdef const double* b
    cdef double* tmp
    cdef char trans_t = b'T'
    cdef char trans_n = b'N'
    cdef double one_d = 1.0, zero_d = 0.0, minus_one = -1.0
    cdef bint declined = False
    # the hand-over (see Resume): the first level whose point leaves the relaxed box
    cdef int first_out = -1, end_level = <int>nlev, r_prev
    cdef bint at_origin_prev, have_Z_prev, at_origin_end
    snap_x = snap_Z = None
    snap_origin = False

    for i in range(n):  # the point of the box closest to 0
        s = 0.0
        if s < c.lo[i]:
            s = c.lo[i]
        if s > c.up[i]:
            s = c.up[i]
        x[i] = s
        if s != 0.0:
            at_origin = False

    try:
        for k in range(nlev):
            m = _level_rows(As, bs, k, &A, &b)
            if m == 0:
                continue
            if r == 0:
                end_level = k
                break
            memcpy(xprev, x, n * sizeof(double))
            at_origin_prev, have_Z_prev, r_prev = at_origin, have_Z, r
            memcpy(rhs, b, m * sizeof(double))  # rhs = b - A x (A row-major = A' for BLAS)
            if not at_origin:
                dgemv(&trans_t, &n, &m, &minus_one, <double*>A, &n, x, &one, &one_d, rhs, &one)
            has_null = False
            new_r = r
            identity = m == n and r > 1 and A[0] == 1.0 and _is_identity(A, n)
            if identity:
                # a posture of every joint: z = Z' rhs takes all the freedom left
                if have_Z:
                    dgemv(&trans_t, &n, &r, &one_d, Z, &n, rhs, &one, &zero_d, z, &one)
                else:
                    memcpy(z, rhs, n * sizeof(double))
                new_r = 0
            else:
                # Mt = (A Z)' (r x m, column-major: Mt[j + i r] = (A Z)[i, j])
                if have_Z:  # Mt = Z' A'
                    dgemm(&trans_t, &trans_n, &r, &m, &n, &one_d, Z, &n, <double*>A, &n,
                          &zero_d, Mt, &r)
                else:
                    memcpy(Mt, A, m * n * sizeof(double))
                if r == 1:  # one degree of freedom left: RowSpace's one-column rule
                    nn = 0.0
                    for i in range(m):
                        nn += Mt[i] * Mt[i]
                    big = sqrt(nn)
                    if big > rank_tol * (big if big > 1.0 else 1.0):
                        s = 0.0
                        for i in range(m):
                            s += Mt[i] * rhs[i]
                        z[0] = s / nn
                        new_r = 0
                    else:
                        z[0] = 0.0
                else:
                    if m >= r:  # keep M (m x r, column-major) for dgels before dgeqp3 overwrites Mt
                        for i in range(m):
                            for j in range(r):
                                Mc[i + j * m] = Mt[j + i * r]
                    memset(c.jpvt, 0, m * sizeof(int))
                    dgeqp3(&r, &m, Mt, &r, c.jpvt, tau, work, &c.lwork, &info)
                    if info != 0:
                        declined = True
                        break
                    p = m if m < r else r
                    thr = fabs(Mt[0])
                    thr = rank_tol * (thr if thr > 1.0 else 1.0)
                    if not fabs(Mt[(p - 1) + (p - 1) * r]) > thr:
                        declined = True  # rank deficient: the reference's RowSpace
                        break
                    if p == m:  # full row rank: z = Q1 R11^{-T} rhs[piv]
                        if _row_space_solve(r, m, Mt, c.jpvt, tau, rhs, y, Q, work, c.lwork):
                            declined = True
                            break
                        dgemv(&trans_n, &r, &m, &one_d, Q, &r, y, &one, &zero_d, z, &one)
                        if m < r:
                            has_null = True
                            new_r = r - m
                        else:
                            new_r = 0
                    else:  # full column rank, more rows than freedom: QR least squares
                        memcpy(y, rhs, m * sizeof(double))
                        dgels(&trans_n, &m, &r, &nrhs, Mc, &m, y, &m, work, &c.lwork, &info)
                        if info != 0:
                            declined = True
                            break
                        memcpy(z, y, r * sizeof(double))
                        new_r = 0
            # x += Z z (the level's step in the freedom left)
            if have_Z:
                dgemv(&trans_n, &n, &r, &one_d, Z, &n, z, &one, &zero_d, step, &one)
            else:
                memcpy(step, z, n * sizeof(double))
            if at_origin:
                memcpy(x, step, n * sizeof(double))
                at_origin = False
            else:
                for i in range(n):
                    x[i] = x[i] + step[i]
            if has_null:  # Z <- Z Q2 (Q2 = Q[:, m:], r x new_r)
                if have_Z:
                    dgemm(&trans_n, &trans_n, &n, &new_r, &r, &one_d, Z, &n, &Q[m * r], &r,
                          &zero_d, Znew, &n)
                    tmp = Z
                    Z = Znew
                    Znew = tmp
                else:
                    memcpy(Z, &Q[m * r], n * new_r * sizeof(double))
                    have_Z = True
            r = new_r
            if first_out < 0:
                for i in range(n):
                    if not (x[i] >= c.lo[i] - box_tol and x[i] <= c.up[i] + box_tol):
                        first_out = k  # snapshot the state before this level
                        snap_x = _vector(xprev, n)
                        snap_origin = at_origin_prev
                        if have_Z_prev:  # (after a Z update, the old Z is in Znew)
                            snap_Z = _matrix(Znew if has_null else Z, n, r_prev)
                        break
        if declined:
            return None
        at_origin_end = at_origin
        memcpy(xprev, x, n * sizeof(double))  # x at the end of the levels

        if r > 0:  # the last level: min-norm, or closest to the target, in the freedom left
            for i in range(n):
                step[i] = (c.extra[i] if c.extra != NULL else 0.0) - x[i]
            if have_Z:  # x += Z (Z' d)
                dgemv(&trans_t, &n, &r, &one_d, Z, &n, step, &one, &zero_d, z, &one)
                dgemv(&trans_n, &n, &r, &one_d, Z, &n, z, &one, &one_d, x, &one)
            else:
                for i in range(n):
                    x[i] = x[i] + step[i]

        closest = _margins(x, c.lo, c.up, n, mg)
        if not closest >= -box_tol:  # (NaN fails too): the general cascade's QPs take over
            if first_out >= 0:  # at the first level whose point is outside
                return Resume(first_out, snap_x, snap_Z, snap_origin)
            # only the final point is outside: the final level is solved by a QP
            return Resume(end_level, _vector(xprev, n),
                          _matrix(Z, n, r) if have_Z or r == 0 else None, at_origin_end)
        raw = 0.0
        if closest < 0.0:  # only by the cascade's box tolerance: project
            raw = -closest
            _clip_into(x, c.lo, c.up, n)
            closest = _margins(x, c.lo, c.up, n, mg)

        slacks = []
        for k in range(nlev):
            m = _level_rows(As, bs, k, &A, &b)
            slacks.append(sqrt(_residual_sq(A, b, x, m, n, rhs)))
        return x_out, r, margin_out, closest, raw, slacks
    finally:
        free(c.mem)
        free(c.jpvt)


def point_report(levels, object qdot_obj, object lower_obj, object upper_obj):
    """What :func:`controller.methods.hqp._solution` needs of a cascade's point, in one call.

    Args:
        levels: :class:`~controller.problem.Level` objects (equality or inequality), each of
            ``n`` columns.
        qdot_obj: (n,) the cascade's point [rad/s] (not modified).
        lower_obj, upper_obj: (n,) the box [rad/s].

    Returns:
        ``(qdot, margin, closest, raw, slacks)``: a new (n,) array, the point clipped into the
        box when it leaves it (by the cascade's or a backend's tolerance), the (n,) distance
        of each joint to its nearer bound [rad/s], its minimum (inf for n = 0), the violation
        before clipping [rad/s], and each level's slack against its unscaled rows,
        ``|max(l - A qdot, 0) + max(A qdot - u, 0)|`` (``|A qdot - b|`` for an equality level);
        None when an array is not a C-contiguous float64 one of the expected shape.
    """
    if not (_usable(qdot_obj, 1) and _usable(lower_obj, 1) and _usable(upper_obj, 1)):
        return None
    cdef int n = <int>cnp.PyArray_DIM(<cnp.ndarray>qdot_obj, 0)
    if cnp.PyArray_DIM(<cnp.ndarray>lower_obj, 0) != n or \
            cnp.PyArray_DIM(<cnp.ndarray>upper_obj, 0) != n:
        return None
    cdef list As = []
    cdef list los = []
    cdef int mmax = _level_arrays(levels, n, As, los)
    if mmax < 0:
        return None
    cdef list ups = []
    cdef cnp.ndarray u_a
    for k, lev in enumerate(levels):
        u_obj = lev.upper
        if not _usable(u_obj, 1) or cnp.PyArray_DIM(<cnp.ndarray>u_obj, 0) != \
                cnp.PyArray_DIM(<cnp.ndarray>As[k], 0):
            return None
        ups.append(u_obj)
    cdef const double* lo = <const double*>cnp.PyArray_DATA(<cnp.ndarray>lower_obj)
    cdef const double* up = <const double*>cnp.PyArray_DATA(<cnp.ndarray>upper_obj)
    x_out = _vector(<const double*>cnp.PyArray_DATA(<cnp.ndarray>qdot_obj), n)
    cdef cnp.ndarray margin_out = _empty_vector(n)
    cdef double* x = <double*>cnp.PyArray_DATA(<cnp.ndarray>x_out)
    cdef double* mg = <double*>cnp.PyArray_DATA(margin_out)
    cdef double closest = _margins(x, lo, up, n, mg)
    cdef double raw = 0.0
    if closest < 0.0:  # project (as _solution: whatever the amount)
        raw = -closest
        _clip_into(x, lo, up, n)
        closest = _margins(x, lo, up, n, mg)
    cdef double* w = <double*>malloc((mmax + 1) * sizeof(double))
    if w == NULL:
        raise MemoryError()
    cdef int i, m, one = 1
    cdef double s, d, nn, one_d = 1.0, zero_d = 0.0
    cdef char trans_t = b'T'
    cdef const double* A
    cdef const double* l
    cdef const double* u
    slacks = []
    try:
        for k in range(len(As)):
            A = <const double*>cnp.PyArray_DATA(<cnp.ndarray>As[k])
            l = <const double*>cnp.PyArray_DATA(<cnp.ndarray>los[k])
            u = <const double*>cnp.PyArray_DATA(<cnp.ndarray>ups[k])
            m = <int>cnp.PyArray_DIM(<cnp.ndarray>As[k], 0)
            if m:
                dgemv(&trans_t, &n, &m, &one_d, <double*>A, &n, x, &one, &zero_d, w, &one)
            nn = 0.0
            for i in range(m):
                d = l[i] - w[i]
                s = d if d > 0.0 else 0.0
                d = w[i] - u[i]
                if d > 0.0:
                    s += d
                nn += s * s
            slacks.append(sqrt(nn))
    finally:
        free(w)
    return x_out, margin_out, closest, raw, slacks


def interval_qp(double h, double f, object g_obj, object lo_obj, object hi_obj,
                object lb_obj, object ub_obj):
    """``min 1/2 h z^2 + f z`` s.t. ``lo <= g z <= hi`` (and ``lb <= z <= ub``), z scalar.

    The computation of :func:`controller.methods.hqp.cascade._interval_qp` (the same
    divisions and products in the same order), for (m,) float64 ``g``, ``lo``, ``hi`` and
    (1,) ``lb``, ``ub`` or None. Returns ``(z, status)``: status 0 solved, 1 infeasible,
    2 unbounded; None when an array is not as expected.
    """
    cdef cnp.ndarray g_a, lo_a, hi_a
    if not (_usable_1d(g_obj) and _usable_1d(lo_obj) and _usable_1d(hi_obj)):
        return None
    g_a, lo_a, hi_a = <cnp.ndarray>g_obj, <cnp.ndarray>lo_obj, <cnp.ndarray>hi_obj
    cdef Py_ssize_t m = cnp.PyArray_DIM(g_a, 0)
    if cnp.PyArray_DIM(lo_a, 0) != m or cnp.PyArray_DIM(hi_a, 0) != m:
        return None
    cdef double z_lo = -INFINITY, z_hi = INFINITY, z, t1, t2, inv, a, b
    if lb_obj is not None:
        if not (_usable_1d(lb_obj) and _usable_1d(ub_obj)):
            return None
        z_lo = (<const double*>cnp.PyArray_DATA(<cnp.ndarray>lb_obj))[0]
        z_hi = (<const double*>cnp.PyArray_DATA(<cnp.ndarray>ub_obj))[0]
    cdef const double* g = <const double*>cnp.PyArray_DATA(g_a)
    cdef const double* lo = <const double*>cnp.PyArray_DATA(lo_a)
    cdef const double* hi = <const double*>cnp.PyArray_DATA(hi_a)
    cdef Py_ssize_t i
    cdef bint inside = True
    cdef double lo_pos = -INFINITY, hi_pos = INFINITY
    for i in range(m):
        if not (lo[i] < 0.0 and hi[i] > 0.0):
            inside = False
            break
    if m and inside:  # z = 0 strictly inside every row: the interval by products with 1/g
        for i in range(m):
            if g[i] == 0.0:
                continue  # (-inf, inf): no constraint
            inv = 1.0 / g[i]
            t1 = lo[i] * inv
            t2 = hi[i] * inv
            a = t1 if t1 < t2 else t2
            b = t2 if t1 < t2 else t1
            if a > z_lo:
                z_lo = a
            if b < z_hi:
                z_hi = b
    elif m:
        for i in range(m):
            if g[i] > 0.0:
                a, b = lo[i] / g[i], hi[i] / g[i]
            elif g[i] < 0.0:
                a, b = hi[i] / g[i], lo[i] / g[i]
            else:
                if lo[i] > 0.0 or hi[i] < 0.0:
                    lo_pos = INFINITY  # a zero row that 0 does not satisfy: infeasible
                continue
            if a > lo_pos:
                lo_pos = a
            if b < hi_pos:
                hi_pos = b
        if lo_pos > z_lo:
            z_lo = lo_pos
        if hi_pos < z_hi:
            z_hi = hi_pos
    if z_lo > z_hi:
        return 0.0, 1
    if h > 0.0:
        z = -f / h
    else:  # linear (or zero) objective: the bound it decreases towards, else 0
        z = INFINITY if f < 0.0 else (-INFINITY if f > 0.0 else 0.0)
    if z < z_lo:
        z = z_lo
    if z > z_hi:
        z = z_hi
    if not (z - z == 0.0):  # not finite
        return 0.0, 2
    return z, 0


include "_active_set.pxi"
include "_active_cascade.pxi"
