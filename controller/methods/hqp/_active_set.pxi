# The level QP of the compiled cascade (included by _kernel.pyx): a dual active-set method.
#
#     min 1/2 |E v - e|^2   s.t.   lo_i <= g_i' v <= hi_i   (i < mc; infinite sides ignored)
#
# with E (p x nv, p >= nv) of full column rank: every QP of the HQP cascade has this form
# (an equality level: E = [M; sqrt(reg) I], e = [rhs; 0]; a closest point: E = I; the slack
# phase of an inequality level: E = diag(sqrt(eps) I, I)). With E = Q R (Householder QR),
# u = R v - Q1'e turns it into a least-distance problem min 1/2 |u|^2 s.t. D u <= s
# (d_i = R^-T g_i, s_i the slack of each one-sided row at the unconstrained minimiser
# v0 = R^-1 Q1'e), solved through its dual, a non-negative least-squares problem
# (Lawson and Hanson, "Solving Least Squares Problems", ch. 23): min |F y - f|, y >= 0,
# F = [-D'; -s'] (columns normalised), f = (0, ..., 0, 1). Its residual r gives
# u = -r[:nv] / r[nv]; r = 0 proves the rows inconsistent (infeasible QP). The passive set
# of the NNLS is the active set of the QP; it can be started from a guess (the active set
# of the same QP in the previous control cycle); the passive set's QR is updated as columns
# enter and leave (O(nv^2) a step). The caller may hand over E already factored (a closest
# point: R = I; a posture level: R = sqrt(1 + reg) I; a level of few rows: the Givens QR of
# [M; sqrt(reg) I], whose polish then also costs O(m nv^2)). The point is then polished on
# the active rows (null-space least squares). Every answer is checked against the rows
# (violation <= QP_FEAS_TOL): an answer that fails the check is reported QP_FAILED, and
# the caller falls back to the reference cascade.

cdef enum:
    QP_OK = 0
    QP_INFEASIBLE = 1
    QP_FAILED = 2

cdef enum:  # what the caller of _ls_qp hands over as E (see _ls_qp)
    QP_GENERAL = 0
    QP_TRIANGULAR = 1
    QP_SCALED_EYE = 2

from libc.math cimport hypot
from libc.string cimport memmove
from scipy.linalg.cython_blas cimport drot, dtrmm, dtrmv, dtrsv
from scipy.linalg.cython_lapack cimport dlarf, dlarfg, dlartg, dorm2r

cdef struct _LowRank:
    # E = [M; s I] with M of few rows (m x nv, column-major, leading dimension m) and
    # e = [rhs; 0]: the polish then solves its null-space least squares in O(m nv^2)
    int m
    const double* M
    const double* rhs
    double s


cdef void _qr_low_rank(int m, int r, const double* Mc, double s, const double* rhs,
                       double* R, double* eh, double* a) noexcept:
    """The QR of ``E = [Mc; s I]`` ((m + r) x r, s > 0) by Givens rotations, O(m r^2).

    ``Mc``: m x r, column-major (leading dimension m). ``R`` (r x r, column-major) gets the
    upper triangle (positive diagonal), ``eh`` (r,) ``Q1' [rhs; 0]``; ``a``: r doubles of
    scratch. Each row of ``Mc`` is rotated into the triangle ``s I`` (a QR row update), so a
    level of few rows does not pay the O(r^3) of a Householder QR of E.
    """
    cdef int i, j, k
    cdef double rr, h, cs, sn, t1, t2, beta
    memset(R, 0, r * r * sizeof(double))
    for j in range(r):
        R[j + j * r] = s
        eh[j] = 0.0
    for i in range(m):
        for j in range(r):
            a[j] = Mc[i + j * m]
        beta = rhs[i]
        for j in range(r):
            if a[j] == 0.0:
                continue
            rr = R[j + j * r]
            h = hypot(rr, a[j])
            cs = rr / h
            sn = a[j] / h
            R[j + j * r] = h
            for k in range(j + 1, r):
                t1 = R[j + k * r]
                t2 = a[k]
                R[j + k * r] = cs * t1 + sn * t2
                a[k] = cs * t2 - sn * t1
            t1 = eh[j]
            eh[j] = cs * t1 + sn * beta
            beta = cs * beta - sn * t1

#: a row may be violated by this much (times max(1, |g_i|, |bound|)) in an accepted answer
cdef double QP_FEAS_TOL = 1e-9
#: |r|^2 = 1 / (1 + |u|^2) below this: the rows are inconsistent (|u| > 1e8 times the
#: largest violation at the unconstrained minimiser)
cdef double QP_INFEAS_R2 = 1e-16
#: rounds of NNLS + polish: a row the polished point violates joins the next round's guess
cdef int QP_ROUNDS = 4
#: a row violated by more than this (times 1 + |bound|) joins the guess of the next round
cdef double QP_ADD_TOL = 1e-12
#: NNLS: a column enters when its gradient exceeds this (columns have unit norm, |r| <= 1)
cdef double NNLS_TOL = 1e-12
#: NNLS: a passive set whose least-squares factor has a pivot below this (relative) is
#: dependent (degenerate): the QP is reported QP_FAILED
cdef double NNLS_DEP = 1e-11
#: NNLS: the passive set's QR is updated (not refactored) above this many rows (nv + 1)
cdef int NNLS_UPDATE_ROWS = 24


#: why the last QP failed (for diagnostics: the kernel's decline reason)
cdef int _why = 0

cdef dict _WHY = {1: 'no regularization and a singular level Hessian', 2: 'a factorization failed', 3: 'more than MAX_QP_VARS variables', 136: 'iteration cap', 138: 'dependent active set', 149: 'entering column rejected', 203: 'memory', 221: 'QR', 228: 'E rank deficient', 231: 'QR', 248: 'triangular solve', 309: 'multiplier sign', 315: 'triangular solve', 332: 'check: lower row violated', 337: 'check: upper row violated'}


cdef inline int _decline(int why) noexcept:
    """Record ``why`` (a key of _WHY) and return 1 (the cascade's "declined")."""
    global _why
    _why = why
    return 1


cdef inline int _fail(int why) noexcept:
    global _why
    _why = why
    return QP_FAILED


cdef int _nnls_ls(int rows, int np_, const double* F, const int* idx, const double* f,
                  double* B, double* sol, double* work, int lwork) noexcept:
    """Least squares ``min |F[:, idx] s - f|`` into ``sol`` (np_,); 0, or 1 if dependent."""
    cdef int i, j, info = 0, nrhs = 1
    cdef char trans_n = b'N'
    cdef double big = 0.0, d
    if np_ > rows:
        return 1
    for j in range(np_):
        memcpy(&B[j * rows], &F[idx[j] * rows], rows * sizeof(double))
    memcpy(sol, f, rows * sizeof(double))
    dgels(&trans_n, &rows, &np_, &nrhs, B, &rows, sol, &rows, work, &lwork, &info)
    if info != 0:
        return 1
    for j in range(np_):
        d = fabs(B[j + j * rows])
        if d > big:
            big = d
    for j in range(np_):
        if not fabs(B[j + j * rows]) > NNLS_DEP * big:
            return 1
    return 0


cdef void _qr_build(int rows, int np_, const double* F, const int* idx, const double* f,
                    double* Qf, double* Rf, double* qtf, double* tau, double* work,
                    int lwork) noexcept:
    """``F[:, idx] = Qf Rf`` (Qf rows x rows explicit, Rf's upper triangle) and ``qtf = Qf'f``.

    The factorization the NNLS then updates column by column (_qr_add, _qr_remove).
    """
    cdef int i, j, info = 0, one = 1
    cdef double one_d = 1.0, zero_d = 0.0
    cdef char trans_t = b'T'
    memset(Qf, 0, rows * rows * sizeof(double))
    if np_ > 0:
        for j in range(np_):
            memcpy(&Rf[j * rows], &F[idx[j] * rows], rows * sizeof(double))
        dgeqrf(&rows, &np_, Rf, &rows, tau, work, &lwork, &info)
        memcpy(Qf, Rf, np_ * rows * sizeof(double))
        dorgqr(&rows, &rows, &np_, Qf, &rows, tau, work, &lwork, &info)
    else:
        for i in range(rows):
            Qf[i + i * rows] = 1.0
    dgemv(&trans_t, &rows, &rows, &one_d, Qf, &rows, <double*>f, &one, &zero_d, qtf, &one)


cdef int _qr_add(int rows, int np_, const double* a, double* Qf, double* Rf, double* qtf,
                 double* wv, double* work) noexcept:
    """Append column ``a`` to ``Qf Rf`` (np_ columns): a Householder reflection of
    ``(Qf'a)[np_:]``, O(rows^2). Returns 1 when there is no room (np_ == rows)."""
    cdef int i, m2, one = 1
    cdef double one_d = 1.0, zero_d = 0.0, alpha, tau
    cdef char trans_t = b'T'
    cdef char side_r = b'R'
    cdef char side_l = b'L'
    if np_ >= rows:
        return 1
    dgemv(&trans_t, &rows, &rows, &one_d, Qf, &rows, <double*>a, &one, &zero_d, wv, &one)
    m2 = rows - np_
    if m2 > 1:
        alpha = wv[np_]
        m2 = rows - np_
        dlarfg(&m2, &alpha, &wv[np_ + 1], &one, &tau)
        wv[np_] = 1.0  # v = [1; wv[np_ + 1:]]: H = I - tau v v'
        dlarf(&side_r, &rows, &m2, &wv[np_], &one, &tau, &Qf[np_ * rows], &rows, work)
        dlarf(&side_l, &m2, &one, &wv[np_], &one, &tau, &qtf[np_], &m2, work)
        wv[np_] = alpha
    for i in range(np_ + 1):
        Rf[i + np_ * rows] = wv[i]
    return 0


cdef void _qr_remove(int rows, int np_, int k, double* Qf, double* Rf, double* qtf) noexcept:
    """Delete column ``k`` of ``Qf Rf`` (np_ columns): Givens rotations restore the
    triangle, O(rows (np_ - k))."""
    cdef int j, cnt, one = 1
    cdef double cs, sn, r, f1, g1, t1, t2
    for j in range(k, np_ - 1):
        memcpy(&Rf[j * rows], &Rf[(j + 1) * rows], (j + 2) * sizeof(double))
    for j in range(k, np_ - 1):
        f1 = Rf[j + j * rows]
        g1 = Rf[j + 1 + j * rows]
        dlartg(&f1, &g1, &cs, &sn, &r)
        Rf[j + j * rows] = r
        Rf[j + 1 + j * rows] = 0.0
        cnt = np_ - 2 - j
        if cnt > 0:
            drot(&cnt, &Rf[j + (j + 1) * rows], &rows, &Rf[j + 1 + (j + 1) * rows], &rows,
                 &cs, &sn)
        drot(&rows, &Qf[j * rows], &one, &Qf[(j + 1) * rows], &one, &cs, &sn)
        t1 = qtf[j]
        t2 = qtf[j + 1]
        qtf[j] = cs * t1 + sn * t2
        qtf[j + 1] = cs * t2 - sn * t1


cdef int _qr_solve(int rows, int np_, const double* Rf, const double* qtf,
                   double* sol) noexcept:
    """``sol = Rf^-1 qtf[:np_]``: the passive set's least squares; 1 if it is dependent
    (a pivot below NNLS_DEP relative), as _nnls_ls."""
    cdef int j, one = 1
    cdef double big = 0.0, d
    cdef char uplo = b'U'
    cdef char trans_n = b'N'
    cdef char diag_n = b'N'
    for j in range(np_):
        d = fabs(Rf[j + j * rows])
        if d > big:
            big = d
    for j in range(np_):
        if not fabs(Rf[j + j * rows]) > NNLS_DEP * big:
            return 1
    memcpy(sol, qtf, np_ * sizeof(double))
    dtrsv(&uplo, &trans_n, &diag_n, &np_, <double*>Rf, &rows, sol, &one)
    return 0


cdef int _nnls(int rows, int q, const double* F, const double* f, double* y, int* passive,
               double* mem, int* imem, int maxit, int* iters) noexcept:
    """Lawson-Hanson NNLS ``min |F y - f|``, ``y >= 0``; F (rows x q) column-major.

    ``passive`` (q,) in: 1 for the columns of a starting guess; out: the passive set. ``mem``
    holds ``3 rows^2 + 3 rows + 3 q + lwork`` doubles, ``imem`` q ints. Returns QP_OK or
    QP_FAILED (iteration cap, a dependent passive set). The guess is solved by one QR
    (dgels); once a column must enter, the passive set's QR is formed (Qf explicit) and
    updated as columns enter and leave (O(rows^2) a step instead of a QR from scratch),
    above NNLS_UPDATE_ROWS rows (below, the QR from scratch is cheaper).
    """
    cdef int lwork = 64 * (rows + 2)
    cdef double* B = mem
    cdef double* sol = B + rows * rows
    cdef double* res = sol + rows
    cdef double* w = res + rows
    cdef double* s = w + q
    cdef double* ynew = s + q
    cdef double* work = ynew + q
    cdef double* Qf = work + lwork
    cdef double* Rf = Qf + rows * rows
    cdef double* qtf = Rf + rows * rows
    cdef int* idx = imem
    cdef int i, j, t, np_ = 0, it = 0, best, one = 1
    cdef double alpha, a, wmax
    cdef bint allpos, first, have_qr = False
    # (small problems: a QR from scratch at each step costs less than forming Qf)
    cdef bint upd = rows > NNLS_UPDATE_ROWS
    cdef char trans_t = b'T'
    cdef double one_d = 1.0, zero_d = 0.0
    for j in range(q):
        y[j] = 0.0
    # the starting guess: its least-squares solution, less the columns that come out <= 0
    for j in range(q):
        if passive[j]:
            idx[np_] = j
            np_ += 1
    while np_ > 0:
        if _nnls_ls(rows, np_, F, idx, f, B, sol, work, lwork):
            np_ = 0  # a dependent guess: start cold
            break
        allpos = True
        t = 0
        for i in range(np_):
            if sol[i] > 0.0:
                idx[t] = idx[i]
                sol[t] = sol[i]
                t += 1
            else:
                allpos = False
        np_ = t
        if allpos:
            for i in range(np_):
                y[idx[i]] = sol[i]
            break
    for j in range(q):
        passive[j] = 0
    for i in range(np_):
        passive[idx[i]] = 1
    while True:
        # res = f - F y; w = F' res
        memcpy(res, f, rows * sizeof(double))
        for i in range(np_):
            j = idx[i]
            a = y[j]
            for t in range(rows):
                res[t] -= a * F[t + j * rows]
        dgemv(&trans_t, &rows, &q, &one_d, <double*>F, &rows, res, &one, &zero_d, w, &one)
        best = -1
        wmax = NNLS_TOL
        for j in range(q):
            if not passive[j] and w[j] > wmax:
                wmax = w[j]
                best = j
        if best < 0:
            iters[0] = it
            return QP_OK
        if upd:
            if not have_qr:
                _qr_build(rows, np_, F, idx, f, Qf, Rf, qtf, ynew, work, lwork)
                have_qr = True
            if _qr_add(rows, np_, &F[best * rows], Qf, Rf, qtf, sol, work):
                return _fail(138)
        passive[best] = 1
        idx[np_] = best
        np_ += 1
        first = True
        while True:
            it += 1
            if it > maxit:
                return _fail(136)
            if (_qr_solve(rows, np_, Rf, qtf, sol) if upd
                    else _nnls_ls(rows, np_, F, idx, f, B, sol, work, lwork)):
                return _fail(138)
            allpos = True
            for i in range(np_):
                if not sol[i] > 0.0:
                    allpos = False
                    break
            if allpos:
                for i in range(np_):
                    y[idx[i]] = sol[i]
                break
            if first and not sol[np_ - 1] > 0.0:
                return _fail(149)  # the entering column did not enter (rounding): give up
            first = False
            alpha = 2.0
            for i in range(np_):
                if not sol[i] > 0.0:
                    a = y[idx[i]] / (y[idx[i]] - sol[i])
                    if a < alpha:
                        alpha = a
            for i in range(np_):  # s: 1 for the columns that stay
                j = idx[i]
                a = y[j] + alpha * (sol[i] - y[j])
                s[i] = 1.0 if (a > 0.0 and not (sol[i] <= 0.0
                                                and y[j] / (y[j] - sol[i]) <= alpha)) else 0.0
                ynew[i] = a
            for i in range(np_):
                y[idx[i]] = ynew[i] if s[i] != 0.0 else 0.0
            for i in range(np_ - 1, -1, -1):  # the leaving columns, last first
                if s[i] == 0.0:
                    passive[idx[i]] = 0
                    if upd:
                        _qr_remove(rows, np_, i, Qf, Rf, qtf)
                    for t in range(i, np_ - 1):
                        idx[t] = idx[t + 1]
                    np_ -= 1
            if np_ == 0:
                break


cdef int _check_rows(int nv, int mc, const double* G, const double* glo, const double* ghi,
                     const double* v, double tol=QP_FEAS_TOL) noexcept:
    """0 when ``v`` meets every row within ``tol`` (relative), else 1 (lower) / 2."""
    cdef int i, k
    cdef double d, nd, scale
    for i in range(mc):
        d = 0.0
        nd = 0.0
        for k in range(nv):
            d += G[k + i * nv] * v[k]
            nd += G[k + i * nv] * G[k + i * nv]
        scale = sqrt(nd)
        if scale < 1.0:
            scale = 1.0
        if glo[i] > -INFINITY:
            if fabs(glo[i]) > scale:
                scale = fabs(glo[i])
            if glo[i] - d > tol * scale:
                return 1
        if ghi[i] < INFINITY:
            if fabs(ghi[i]) > scale:
                scale = fabs(ghi[i])
            if d - ghi[i] > tol * scale:
                return 2
    return 0


cdef int _add_violated(int nv, const double* G, const double* glo, const double* ghi,
                       const double* v, int q, const int* col_row, const int* col_side,
                       int* passive) noexcept:
    """Put the NNLS columns of the rows ``v`` violates (by > QP_ADD_TOL) in ``passive``;
    returns how many."""
    cdef int i, j, k, added = 0
    cdef double d, bound
    for j in range(q):
        if passive[j]:
            continue
        i = col_row[j]
        d = 0.0
        for k in range(nv):
            d += G[k + i * nv] * v[k]
        bound = glo[i] if col_side[j] == 1 else ghi[i]
        if (bound - d if col_side[j] == 1 else d - bound) > QP_ADD_TOL * (1.0 + fabs(bound)):
            passive[j] = 1
            added += 1
    return added


cdef inline void _ormqr(char* side, char* trans, int* m, int* n, int* k, double* a,
                        int* lda, double* tau, double* c, int* ldc, double* work, int* lwork,
                        int* info) noexcept:
    """dormqr; its unblocked dorm2r (what dormqr itself runs below its block size) for k <=
    32, without dormqr's block-size query (~1 us a call: it dominated the small QPs)."""
    if k[0] <= 32:
        dorm2r(side, trans, m, n, k, a, lda, tau, c, ldc, work, info)
    else:
        dormqr(side, trans, m, n, k, a, lda, tau, c, ldc, work, lwork, info)


cdef int _polish(int nv, int p, const double* R, double cdiag, const _LowRank* lr,
                 const double* ehat, const double* G, const double* glo, const double* ghi,
                 int q, const int* col_row, const int* col_side, const int* passive, double* v,
                 double* mem) noexcept:
    """``min |R v - ehat|`` with the active rows as equalities (null-space method) into v.

    ``R``: the upper triangle of the QR of E (leading dimension p), or ``cdiag > 0``: R is
    ``cdiag I`` (R unread); the active rows are the NNLS columns in ``passive``. With
    ``G_W' = Q [R_w; 0]``: ``v = Q [y; t]``, ``y = R_w^-T b_W`` and ``t`` the least squares
    of ``R Q[:, w:] t = ehat - R Q[:, :w] y`` (``t = Q[:, w:]' ehat / cdiag`` when R is
    ``cdiag I``); Q is applied by its reflectors (dormqr), never formed. With ``lr`` (E =
    [M; s I], e = [rhs; 0]: |R v - ehat|^2 = s^2 |v|^2 + |M v - rhs|^2 + const) ``t`` is the
    least squares of ``[M Q[:, w:]; s I] t = [rhs - M Q[:, :w] y; 0]``, by the Givens QR of
    _qr_low_rank (O(m nv^2) instead of O(nv^3)). ``mem``:
    3 nv^2 + 4 nv + 64 (nv + 2) doubles. Returns 0, or 1 when the active rows are dependent
    (a degenerate vertex: the LDP's point stands).
    """
    cdef double* Gw = mem  # G_W' (nv x w), then its QR
    cdef double* QN = Gw + nv * nv  # Q[:, w:] (nv x nf)
    cdef double* RN = QN + nv * nv  # R Q[:, w:]
    cdef double* tau = RN + nv * nv
    cdef double* y = tau + nv
    cdef double* rhs = y + nv
    cdef double* t = rhs + nv
    cdef double* work = t + nv
    cdef int lwork = 64 * (nv + 2)
    cdef int i, j, w = 0, info = 0, one = 1, nf, m
    cdef double big = 0.0, one_d = 1.0, s
    cdef double* B
    cdef char uplo = b'U'
    cdef char trans_t = b'T'
    cdef char trans_n = b'N'
    cdef char diag_n = b'N'
    cdef char side_l = b'L'
    for j in range(q):
        if passive[j]:
            if w >= nv:
                return 1
            i = col_row[j]
            memcpy(&Gw[w * nv], &G[i * nv], nv * sizeof(double))
            y[w] = glo[i] if col_side[j] == 1 else ghi[i]
            w += 1
    if w == 0:
        return 1
    dgeqrf(&nv, &w, Gw, &nv, tau, work, &lwork, &info)
    if info != 0:
        return 1
    for j in range(w):
        if fabs(Gw[j + j * nv]) > big:
            big = fabs(Gw[j + j * nv])
    for j in range(w):
        if not fabs(Gw[j + j * nv]) > 1e-10 * big:
            return 1
    dtrtrs(&uplo, &trans_t, &diag_n, &w, &one, Gw, &nv, y, &w, &info)  # R_w^-T b_W
    if info != 0:
        return 1
    nf = nv - w
    if cdiag > 0.0:  # v = Q [y; (Q' ehat)[w:] / cdiag]
        for i in range(nv):
            t[i] = ehat[i] / cdiag
        if nf > 0:
            _ormqr(&side_l, &trans_t, &nv, &one, &w, Gw, &nv, tau, t, &nv, work, &lwork,
                   &info)
            if info != 0:
                return 1
        memcpy(t, y, w * sizeof(double))
        _ormqr(&side_l, &trans_n, &nv, &one, &w, Gw, &nv, tau, t, &nv, work, &lwork, &info)
        if info != 0:
            return 1
        memcpy(v, t, nv * sizeof(double))
        return 0
    memset(v, 0, nv * sizeof(double))  # v = Q [y; 0]
    memcpy(v, y, w * sizeof(double))
    _ormqr(&side_l, &trans_n, &nv, &one, &w, Gw, &nv, tau, v, &nv, work, &lwork, &info)
    if info != 0:
        return 1
    if nf == 0:
        return 0
    if lr != NULL:
        m = lr.m
        for i in range(m):  # QN = Q' M' (nv x m), rhs = lr.rhs - M v
            s = lr.rhs[i]
            for j in range(nv):
                QN[j + i * nv] = lr.M[i + j * m]
                s -= lr.M[i + j * m] * v[j]
            rhs[i] = s
        _ormqr(&side_l, &trans_t, &nv, &m, &w, Gw, &nv, tau, QN, &nv, work, &lwork, &info)
        if info != 0:
            return 1
        B = QN + nv * m  # B = M Q[:, w:] (m x nf, leading dimension m)
        for i in range(m):
            for j in range(nf):
                B[i + j * m] = QN[w + j + i * nv]
        _qr_low_rank(m, nf, B, lr.s, rhs, RN, t, RN + nf * nf)
        dtrsv(&uplo, &trans_n, &diag_n, &nf, RN, &nf, t, &one)
        memmove(&t[w], t, nf * sizeof(double))  # v += Q [0; t]
        memset(t, 0, w * sizeof(double))
        _ormqr(&side_l, &trans_n, &nv, &one, &w, Gw, &nv, tau, t, &nv, work, &lwork, &info)
        if info != 0:
            return 1
        for i in range(nv):
            v[i] += t[i]
        return 0
    memset(QN, 0, nv * nf * sizeof(double))  # Q[:, w:] = Q [0; I]
    for j in range(nf):
        QN[w + j + j * nv] = 1.0
    _ormqr(&side_l, &trans_n, &nv, &nf, &w, Gw, &nv, tau, QN, &nv, work, &lwork, &info)
    if info != 0:
        return 1
    memcpy(RN, QN, nv * nf * sizeof(double))  # RN = R Q[:, w:]
    dtrmm(&side_l, &uplo, &trans_n, &diag_n, &nv, &nf, &one_d, <double*>R, &p, RN, &nv)
    memcpy(rhs, v, nv * sizeof(double))  # rhs = ehat - R v
    dtrmv(&uplo, &trans_n, &diag_n, &nv, <double*>R, &p, rhs, &one)
    for i in range(nv):
        rhs[i] = ehat[i] - rhs[i]
    dgels(&trans_n, &nv, &nf, &one, RN, &nv, rhs, &nv, work, &lwork, &info)
    if info != 0:
        return 1
    dgemv(&trans_n, &nv, &nf, &one_d, QN, &nv, rhs, &one, &one_d, v, &one)  # v += QN t
    return 0


cdef int _ls_qp(int nv, int p, double* E, double* e, int mc, const double* G,
                const double* glo, const double* ghi, double* v, int* warm, int* iters,
                int form=QP_GENERAL, double cdiag=0.0, const _LowRank* lr=NULL) noexcept:
    """``min 1/2 |E v - e|^2`` s.t. ``glo <= G v <= ghi`` into ``v`` (nv,).

    ``E`` (p x nv, column-major) and ``e`` (p,) are overwritten; ``G`` (mc x nv) is
    row-major. ``warm`` (mc,) or NULL: in, a guess of the active rows (1 lower, 2 upper,
    0 inactive); out, the active rows found. ``form``: QP_GENERAL (E is factored here),
    QP_TRIANGULAR (E already holds the upper triangle R of its QR, leading dimension p, and
    ``e[:nv]`` holds ``Q1'e``), QP_SCALED_EYE (R is ``cdiag I``, E unread, ``e[:nv]`` holds
    ``Q1'e``). ``lr``: E is ``[M; s I]`` of a level of few rows (see _polish), or NULL. Returns QP_OK, QP_INFEASIBLE or QP_FAILED.
    """
    cdef int i, j, k, info = 0, one = 1, q = 0, rows = nv + 1, lwork, rnd, it = 0
    cdef bint polished
    cdef char uplo = b'U'
    cdef char trans_t = b'T'
    cdef char trans_n = b'N'
    cdef char diag_n = b'N'
    cdef char side_l = b'L'
    cdef double one_d = 1.0, zero_d = 0.0, big = 0.0, d, sl, nd, alpha, viol, scale, den
    cdef bint violated = False
    iters[0] = 0
    if nv == 0:
        for i in range(mc):
            if glo[i] > 0.0 or ghi[i] < 0.0:
                return QP_INFEASIBLE
        return QP_OK
    lwork = 64 * (nv + p + 2 * mc + 2)
    cdef Py_ssize_t size = (nv + 3 * nv * mc + 2 * nv + 4 * mc + lwork
                            + rows * (rows + 3) + 6 * mc + 64 * (rows + 2) + 5 * nv * nv + 4 * nv
                            + 2 * rows * rows + 3 * rows + 2 * mc)  # (the NNLS's Qf, Rf)
    cdef double* mem = <double*>malloc(size * sizeof(double))
    cdef int* imem = <int*>malloc((8 * mc + 2) * sizeof(int))
    if mem == NULL or imem == NULL:
        free(mem)
        free(imem)
        return _fail(203)
    cdef double* tau = mem
    cdef double* Dt = tau + nv  # R^-T G' (nv x mc)
    cdef double* gv = Dt + nv * mc
    cdef double* v0 = gv + mc
    cdef double* u = v0 + nv
    cdef double* F = u + nv  # (nv + 1) x (2 mc)
    cdef double* y = F + rows * 2 * mc
    cdef double* work = y + 2 * mc
    cdef double* fvec = work + lwork
    cdef double* nmem = fvec + rows
    cdef int* col_row = imem  # the row of each NNLS column, and its side (1 lower, 2 upper)
    cdef int* col_side = col_row + 2 * mc
    cdef int* passive = col_side + 2 * mc
    cdef int status = QP_FAILED
    try:
        if form == QP_SCALED_EYE:
            if not cdiag > 0.0:
                return _fail(228)
            for k in range(nv):  # v0 = (Q'e)[:nv] / cdiag
                v0[k] = e[k] / cdiag
        else:
            if form == QP_GENERAL:
                dgeqrf(&p, &nv, E, &p, tau, work, &lwork, &info)
                if info != 0:
                    return _fail(221)
            for j in range(nv):
                d = fabs(E[j + j * p])
                if d > big:
                    big = d
            for j in range(nv):
                if not fabs(E[j + j * p]) > 1e-13 * big:
                    return _fail(228)
            if form == QP_GENERAL:
                dormqr(&side_l, &trans_t, &p, &one, &nv, E, &p, tau, e, &p, work, &lwork,
                       &info)
                if info != 0:
                    return _fail(231)
            memcpy(v0, e, nv * sizeof(double))  # v0 = R^-1 (Q'e)[:nv]
            dtrtrs(&uplo, &trans_n, &diag_n, &nv, &one, E, &p, v0, &nv, &info)
        if info != 0 or mc == 0:
            memcpy(v, v0, nv * sizeof(double))
            return QP_OK if info == 0 else QP_FAILED
        dgemv(&trans_t, &nv, &mc, &one_d, <double*>G, &nv, v0, &one, &zero_d, gv, &one)
        for i in range(mc):
            if gv[i] > ghi[i] or gv[i] < glo[i]:
                violated = True
                break
        if not violated:
            memcpy(v, v0, nv * sizeof(double))
            return QP_OK
        if form == QP_SCALED_EYE:
            for k in range(nv * mc):
                Dt[k] = G[k] / cdiag
        else:
            memcpy(Dt, G, nv * mc * sizeof(double))
            dtrtrs(&uplo, &trans_t, &diag_n, &nv, &mc, E, &p, Dt, &nv, &info)
            if info != 0:
                return _fail(248)
        # the one-sided rows d'u <= s; alpha: the largest distance of v0 to a violated row
        alpha = 0.0
        for i in range(mc):
            nd = 0.0
            for k in range(nv):
                nd += Dt[k + i * nv] * Dt[k + i * nv]
            nd = sqrt(nd)
            for j in range(2):
                if j == 0:
                    if not glo[i] > -INFINITY:
                        continue
                    sl = gv[i] - glo[i]
                else:
                    if not ghi[i] < INFINITY:
                        continue
                    sl = ghi[i] - gv[i]
                if nd == 0.0:  # a row constant in v
                    if sl < 0.0:
                        return QP_INFEASIBLE
                    continue
                if -sl / nd > alpha:
                    alpha = -sl / nd
                col_row[q] = i
                col_side[q] = j + 1
                y[q] = nd
                q += 1
        if alpha == 0.0:
            memcpy(v, v0, nv * sizeof(double))
            return QP_OK
        for j in range(q):  # F's columns: [-d; -s / alpha] (d of the lower side: -d_i), unit
            i = col_row[j]
            sl = (gv[i] - glo[i]) if col_side[j] == 1 else (ghi[i] - gv[i])
            sl = -sl / alpha
            d = -1.0 if col_side[j] == 2 else 1.0
            nd = y[j] * y[j] + sl * sl
            scale = 1.0 / sqrt(nd)
            for k in range(nv):
                F[k + j * rows] = d * Dt[k + i * nv] * scale
            F[nv + j * rows] = sl * scale
            passive[j] = 1 if (warm != NULL and warm[i] == col_side[j]) else 0
        for k in range(rows):  # f = e_nv
            fvec[k] = 0.0 if k < nv else 1.0
        for rnd in range(QP_ROUNDS):
            status = _nnls(rows, q, F, fvec, y, passive, nmem, passive + q,
                           20 * (q + nv) + 20, &it)
            iters[0] += it
            if status != QP_OK:
                return status
            # r = F y - f; u = -r[:nv] / r[nv] (times alpha: the scaling of s)
            for k in range(rows):
                work[k] = -1.0 if k == nv else 0.0
            for j in range(q):
                if y[j] != 0.0:
                    for k in range(rows):
                        work[k] += y[j] * F[k + j * rows]
            den = 0.0
            for k in range(rows):
                den += work[k] * work[k]
            if den < QP_INFEAS_R2:
                return QP_INFEASIBLE
            den = -work[nv]
            if not den > 0.0:
                return _fail(309)
            for k in range(nv):
                u[k] = alpha * work[k] / den  # -r / r[nv] = r / den
            # v = v0 + R^-1 u  (u = R v - Q1'e)
            if form == QP_SCALED_EYE:
                for k in range(nv):
                    u[k] /= cdiag
            else:
                dtrtrs(&uplo, &trans_n, &diag_n, &nv, &one, E, &p, u, &nv, &info)
                if info != 0:
                    return _fail(315)
            for k in range(nv):
                v[k] = v0[k] + u[k]
            # the exact point of the active set found (the LDP's point carries the
            # conditioning of R in its weakly curved directions), else the LDP's point
            polished = _polish(nv, p, E, cdiag if form == QP_SCALED_EYE else 0.0, lr, e, G,
                               glo, ghi, q, col_row, col_side, passive, u, nmem) == 0
            if polished and _check_rows(nv, mc, G, glo, ghi, u, QP_ADD_TOL) == 0:
                memcpy(v, u, nv * sizeof(double))
                break
            # rows the rounding left out of the active set: into the guess, and again; after
            # the last round, the polished point or the LDP's, within QP_FEAS_TOL
            if rnd == QP_ROUNDS - 1 or not _add_violated(nv, G, glo, ghi, u if polished else v,
                                                        q, col_row, col_side, passive):
                if polished and _check_rows(nv, mc, G, glo, ghi, u) == 0:
                    memcpy(v, u, nv * sizeof(double))
                    break
                j = _check_rows(nv, mc, G, glo, ghi, v)
                if j == 0:
                    break
                return _fail(332 if j == 1 else 337)
        if warm != NULL:
            for i in range(mc):
                warm[i] = 0
            for j in range(q):
                if passive[j]:
                    warm[col_row[j]] = col_side[j]
        return QP_OK
    finally:
        free(mem)
        free(imem)


def least_squares_qp(object E_obj, object e_obj, object G_obj, object lo_obj, object hi_obj,
                     object warm_obj=None):
    """``min 1/2 |E v - e|^2`` s.t. ``lo <= G v <= hi``: the kernel's level QP, from Python.

    Args:
        E_obj: (p, nv) float64, full column rank (p >= nv).
        e_obj: (p,) float64.
        G_obj: (mc, nv) float64 (C-contiguous); lo_obj, hi_obj: (mc,) (infinite sides allowed).
        warm_obj: (mc,) intc array: a guess of the active rows (1 lower, 2 upper), updated
            with the active rows found; or None.

    Returns:
        ``(v, status, iterations)``: status 0 solved, 1 infeasible, 2 failed (then v is
        meaningless).
    """
    E = np.asfortranarray(E_obj, dtype=np.float64).copy(order="F")
    e = np.array(e_obj, dtype=np.float64)
    G = np.ascontiguousarray(G_obj, dtype=np.float64)
    lo = np.ascontiguousarray(lo_obj, dtype=np.float64)
    hi = np.ascontiguousarray(hi_obj, dtype=np.float64)
    cdef int p = <int>E.shape[0], nv = <int>E.shape[1], mc = <int>G.shape[0], it = 0
    if G.shape[1] != nv or e.shape[0] != p or lo.shape[0] != mc or hi.shape[0] != mc or p < nv:
        raise ValueError("least_squares_qp: inconsistent shapes")
    v = np.zeros(nv)
    cdef cnp.ndarray w
    cdef int* wp = NULL
    if warm_obj is not None:
        w = warm_obj
        if w.dtype != np.intc or w.shape[0] != mc:
            raise ValueError("least_squares_qp: warm must be an (mc,) intc array")
        wp = <int*>cnp.PyArray_DATA(w)
    st = _ls_qp(nv, p, <double*>cnp.PyArray_DATA(E), <double*>cnp.PyArray_DATA(e), mc,
                <const double*>cnp.PyArray_DATA(G), <const double*>cnp.PyArray_DATA(lo),
                <const double*>cnp.PyArray_DATA(hi), <double*>cnp.PyArray_DATA(v), wp, &it)
    return v, st, it
