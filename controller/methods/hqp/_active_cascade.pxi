# The compiled general cascade (included by _kernel.pyx): the box active, inequality levels.
#
# The same steps as the reference, controller.methods.hqp.cascade (Cascade and run with
# fast=True, no scaled level), level by level: the freedom x = x0 + Z z, the box and the
# fixed inequality rows C; an equality level takes its minimum-norm least-squares point when
# it is feasible, else its QP (min |M z - rhs|^2 + reg |z|^2 on the box and the fixed rows,
# widened to hold the current point), refined on the least-squares set when the QP reaches
# its image (EXACT_GATE); an inequality level its phase-1 QP (the rows as constraints) or,
# when that is infeasible, the proximal slack phase; then the final level. The QPs are
# solved by the dual active-set method of _active_set.pxi (warm-started from the previous
# cycle's active sets); the factorizations are those of RowSpace (dgeqp3, dorgqr, dtrtrs,
# dgels). A QP the method cannot solve (iteration cap, a degenerate active set, an answer
# that fails its check) makes the kernel decline: the caller runs the reference cascade.

#: the largest level QP the kernel solves (variables); larger ones go to the reference.
#: Measured up to 120 (planar chain n = 100, box active: the kernel 2-4x faster than the
#: reference cascade + daqp warm, ~2x cold; random stacks of 70-120 variables, cold: 0.3-3x
#: daqp's time); not measured beyond
MAX_QP_VARS = 128
cdef double _EXACT_GATE = 1e-4
cdef double _PIN_FACTOR = 100.0
cdef double _SLACK_PROX = 1e-4
cdef int _SLACK_STEPS = 6

cdef struct _Cas:
    int n
    int r
    int mC
    bint have_Z
    bint final_at
    double* x
    const double* lo
    const double* up
    double* Z
    double* C
    double* cl
    double* cu
    double box_tol
    double rank_tol
    double ineq_tol
    double reg


cdef struct _Buf:
    double* xt
    double* step
    double* Znew
    double* Q
    double* Mt
    double* Mc
    double* rhs
    double* y
    double* zls
    double* zqp
    double* tau
    double* E
    double* e
    double* G
    double* glo
    double* ghi
    double* D
    double* work
    int lwork
    int* jpvt
    int* warm
    int wcap


cdef bint _feasible(_Cas* c, const double* x, double* scratch) noexcept:
    """``x`` in the box relaxed by box_tol and in the fixed rows (Cascade.feasible)."""
    cdef int i, one = 1
    cdef double t = c.box_tol, one_d = 1.0, zero_d = 0.0
    cdef char trans_t = b'T'
    for i in range(c.n):
        if not (x[i] >= c.lo[i] - t and x[i] <= c.up[i] + t):
            return False
    if c.mC:
        dgemv(&trans_t, &c.n, &c.mC, &one_d, c.C, &c.n, <double*>x, &one, &zero_d, scratch,
              &one)
        for i in range(c.mC):
            if not (scratch[i] >= c.cl[i] and scratch[i] <= c.cu[i]):
                return False
    return True


cdef void _lift_add(_Cas* c, const double* base, const double* D, bint have_D, int q,
                    const double* z, double* out) noexcept:
    """``out = base + D z`` (D: n x q column-major; the identity when not have_D)."""
    cdef int i, one = 1, n = c.n
    cdef double one_d = 1.0
    cdef char trans_n = b'N'
    memcpy(out, base, n * sizeof(double))
    if not have_D:
        for i in range(n):
            out[i] += z[i]
    elif q > 0:
        dgemv(&trans_n, &n, &q, &one_d, <double*>D, &n, <double*>z, &one, &one_d, out, &one)


cdef int _assemble(_Cas* c, const double* xb, const double* D, bint have_D, int q,
                   bint widen, int nv, _Buf* b) noexcept:
    """The box and fixed rows on ``x = xb + D v[:q]`` as rows of G (row-major, nv columns).

    ``widen``: the bounds are widened to hold ``v = 0`` (by box_tol), as the reference does
    at the current point. Returns the row count (n + mC).
    """
    cdef int i, j, n = c.n, one = 1
    cdef double t = c.box_tol, lo, hi, one_d = 1.0, zero_d = 0.0
    cdef char trans_t = b'T'
    cdef char trans_n = b'N'
    cdef double* G = b.G
    memset(G, 0, (n + c.mC) * nv * sizeof(double))
    for i in range(n):
        if have_D:
            for j in range(q):
                G[i * nv + j] = D[i + j * n]
        else:
            G[i * nv + i] = 1.0
        lo = c.lo[i] - xb[i]
        hi = c.up[i] - xb[i]
        if widen:
            if lo > -t:
                lo = -t
            if hi < t:
                hi = t
        b.glo[i] = lo
        b.ghi[i] = hi
    if c.mC:
        if have_D:
            if q > 0:  # rows (C D) (q x mC column-major = mC x nv row-major, ld nv)
                dgemm(&trans_t, &trans_n, &q, &c.mC, &n, &one_d, <double*>D, &n, c.C, &n,
                      &zero_d, &G[n * nv], &nv)
        else:
            for i in range(c.mC):
                memcpy(&G[(n + i) * nv], &c.C[i * n], n * sizeof(double))
        dgemv(&trans_t, &n, &c.mC, &one_d, c.C, &n, <double*>xb, &one, &zero_d, b.y, &one)
        for i in range(c.mC):
            lo = c.cl[i] - b.y[i]
            hi = c.cu[i] - b.y[i]
            if widen:
                if lo > -t:
                    lo = -t
                if hi < t:
                    hi = t
            b.glo[n + i] = lo
            b.ghi[n + i] = hi
    return n + c.mC


cdef int _solve(int nv, int p, int mc, _Buf* b, double* v, dict warm, object key,
                int* iters, int form=QP_GENERAL, double cdiag=0.0,
                const _LowRank* lr=NULL) except -2:
    """``_ls_qp`` on the buffers, warm-started from ``warm[key]`` (updated).

    A QP of more than MAX_QP_VARS variables is not attempted (QP_FAILED). ``form``,
    ``cdiag``, ``lr``: what E is (see _ls_qp).
    """
    global _why
    if nv > MAX_QP_VARS:
        _why = 3
        return QP_FAILED
    cdef cnp.ndarray guess = warm.get(key) if warm is not None else None
    cdef int* wp = b.warm
    cdef int status
    if guess is not None and cnp.PyArray_DIM(guess, 0) == mc:
        memcpy(wp, cnp.PyArray_DATA(guess), mc * sizeof(int))
    else:
        memset(wp, 0, mc * sizeof(int))
    status = _ls_qp(nv, p, b.E, b.e, mc, b.G, b.glo, b.ghi, v, wp, iters, form, cdiag, lr)
    if status == QP_OK and warm is not None:
        if guess is None or cnp.PyArray_DIM(guess, 0) != mc:
            guess = np.empty(mc, dtype=np.intc)
            warm[key] = guess
        memcpy(cnp.PyArray_DATA(guess), wp, mc * sizeof(int))
    return status


cdef inline double rank_tol_rule(double rank_tol, double big) noexcept:
    return rank_tol * (big if big > 1.0 else 1.0)


cdef void _factor_rows(_Cas* c, int m, const double* A, _Buf* b) noexcept:
    """``Mt = (A Z)'`` (r x m column-major: column i is row i of A Z, contiguous)."""
    cdef int r = c.r, n = c.n
    cdef double one_d = 1.0, zero_d = 0.0
    cdef char trans_t = b'T'
    cdef char trans_n = b'N'
    if c.have_Z:
        dgemm(&trans_t, &trans_n, &r, &m, &n, &one_d, c.Z, &n, <double*>A, &n, &zero_d, b.Mt,
              &r)
    else:
        memcpy(b.Mt, A, m * n * sizeof(double))


cdef double minus_one_c = -1.0


cdef int _factor(_Cas* c, int m, const double* A, _Buf* b) noexcept:
    """``Mt = (A Z)'`` (r x m) and ``Mc = A Z`` (m x r), then the pivoted QR of Mt.

    Returns RowSpace's rank (-1: a LAPACK failure); Q formed when r >= 2 and rank > 0.
    """
    cdef int r = c.r, n = c.n, i, j, k, p, info = 0
    cdef double one_d = 1.0, zero_d = 0.0, nn, big, thr
    cdef char trans_t = b'T'
    cdef char trans_n = b'N'
    if m == 0 or r == 0:
        return 0
    if c.have_Z:
        dgemm(&trans_t, &trans_n, &r, &m, &n, &one_d, c.Z, &n, <double*>A, &n, &zero_d, b.Mt,
              &r)
    else:
        memcpy(b.Mt, A, m * n * sizeof(double))
    for i in range(m):
        for j in range(r):
            b.Mc[i + j * m] = b.Mt[j + i * r]
    if r == 1:
        nn = 0.0
        for i in range(m):
            nn += b.Mt[i] * b.Mt[i]
        big = sqrt(nn)
        return 1 if big > rank_tol_rule(c.rank_tol, big) else 0
    memset(b.jpvt, 0, m * sizeof(int))
    dgeqp3(&r, &m, b.Mt, &r, b.jpvt, b.tau, b.work, &b.lwork, &info)
    if info != 0:
        return -1
    k = m if m < r else r
    thr = rank_tol_rule(c.rank_tol, fabs(b.Mt[0]))
    if fabs(b.Mt[(k - 1) + (k - 1) * r]) > thr:
        p = k
    else:
        p = 0
        for i in range(k):
            if fabs(b.Mt[i + i * r]) > thr:
                p += 1
    if p > 0:  # Q (r x r) from the k reflectors
        memset(b.Q, 0, r * r * sizeof(double))
        for j in range(k):
            memcpy(&b.Q[j * r], &b.Mt[j * r], r * sizeof(double))
        dorgqr(&r, &r, &k, b.Q, &r, b.tau, b.work, &b.lwork, &info)
        if info != 0:
            return -1
    return p


cdef int _lstsq(_Cas* c, int m, int p, const double* rhs, _Buf* b, double* z) noexcept:
    """RowSpace.lstsq: the minimum-norm least-squares ``z`` (r,) of ``M z = rhs``; 0 done."""
    cdef int r = c.r, i, j, info = 0, one = 1, nrhs = 1
    cdef double s, nn, one_d = 1.0, zero_d = 0.0
    cdef char uplo = b'U'
    cdef char trans_t = b'T'
    cdef char trans_n = b'N'
    cdef char diag_n = b'N'
    if p == 0:
        for i in range(r):
            z[i] = 0.0
        return 0
    if r == 1:
        s = 0.0
        nn = 0.0
        for i in range(m):
            s += b.Mc[i] * rhs[i]
            nn += b.Mc[i] * b.Mc[i]
        z[0] = s / nn
        return 0
    if p == m:  # Q1 R11^-T rhs[piv]
        for i in range(m):
            b.y[i] = rhs[b.jpvt[i] - 1]
        dtrtrs(&uplo, &trans_t, &diag_n, &m, &nrhs, b.Mt, &r, b.y, &m, &info)
        if info != 0:
            return 1
        dgemv(&trans_n, &r, &m, &one_d, b.Q, &r, b.y, &one, &zero_d, z, &one)
        return 0
    if p == r:  # full column rank: QR least squares on a copy of M
        memcpy(b.E, b.Mc, m * r * sizeof(double))
        memcpy(b.y, rhs, m * sizeof(double))
        dgels(&trans_n, &m, &r, &nrhs, b.E, &m, b.y, &m, b.work, &b.lwork, &info)
        if info != 0:
            return 1
        memcpy(z, b.y, r * sizeof(double))
        return 0
    # rank deficient both ways: least squares on R1' (m x p, full column rank)
    for i in range(m):
        for j in range(p):
            b.E[i + j * m] = b.Mt[j + i * r] if j <= i else 0.0
        b.y[i] = rhs[b.jpvt[i] - 1]
    dgels(&trans_n, &m, &p, &nrhs, b.E, &m, b.y, &m, b.work, &b.lwork, &info)
    if info != 0:
        return 1
    dgemv(&trans_n, &r, &p, &one_d, b.Q, &r, b.y, &one, &zero_d, z, &one)
    return 0


cdef void _commit_null(_Cas* c, int p, _Buf* b) noexcept:
    """``Z <- Z Q[:, p:]`` (the null space of the factored rows; p = their rank > 0)."""
    cdef int n = c.n, r = c.r, q = c.r - p
    cdef double one_d = 1.0, zero_d = 0.0
    cdef char trans_n = b'N'
    cdef double* tmp
    if r == 1:  # the one-column rule: rank 1 takes the freedom
        c.r = 0
        return
    if c.have_Z:
        if q > 0:
            dgemm(&trans_n, &trans_n, &n, &q, &r, &one_d, c.Z, &n, &b.Q[p * r], &r, &zero_d,
                  b.Znew, &n)
        tmp = c.Z
        c.Z = b.Znew
        b.Znew = tmp
    else:
        if q > 0:
            memcpy(c.Z, &b.Q[p * r], n * q * sizeof(double))
        c.have_Z = True
    c.r = q


cdef int _equality(_Cas* c, int k, int m, const double* A, const double* bvec,
                   const double* target, _Buf* b, list labels, list iters, dict warm) except -2:
    """One equality level (run's checked branch with fast=True); 0 done, 1 declined."""
    cdef int n = c.n, r = c.r, i, j, p, q, mc, it = 0, st, pE, one = 1, form
    cdef double rho, s, nn, gate, cd, one_d = 1.0, zero_d = 0.0
    cdef char trans_t = b'T'
    cdef char trans_n = b'N'
    cdef bint refined = False
    cdef bint have_D = False
    cdef double* tmp
    cdef _LowRank low
    cdef const _LowRank* lrp = NULL
    cdef bint identity = r > 1 and m == n and _is_identity(A, n)  # _ckernel_common.pxi
    memcpy(b.rhs, bvec, m * sizeof(double))  # rhs = b - A x
    dgemv(&trans_t, &n, &m, &minus_one_c, <double*>A, &n, c.x, &one, &one_d, b.rhs, &one)
    if identity:
        # a posture of every joint: M = Z has orthonormal columns (full column rank), its
        # least squares is Z' rhs and it takes all the freedom left (as the closed form)
        p = r
        if c.have_Z:
            memcpy(b.Mc, c.Z, n * r * sizeof(double))
            dgemv(&trans_t, &n, &r, &one_d, c.Z, &n, b.rhs, &one, &zero_d, b.zls, &one)
        else:
            memset(b.Mc, 0, n * n * sizeof(double))
            for i in range(n):
                b.Mc[i + i * n] = 1.0
            memcpy(b.zls, b.rhs, n * sizeof(double))
    else:
        p = _factor(c, m, A, b)
        if p < 0 or _lstsq(c, m, p, b.rhs, b, b.zls):
            return _decline(2)
    _lift_add(c, c.x, c.Z, c.have_Z, r, b.zls, b.xt)
    if _feasible(c, b.xt, b.y):
        memcpy(c.x, b.xt, n * sizeof(double))
    else:
        rho = 0.0
        for j in range(r):
            s = 0.0
            for i in range(m):
                s += b.Mc[i + j * m] * b.Mc[i + j * m]
            if s > rho:
                rho = s
        rho = c.reg * (rho if rho > 1.0 else 1.0)
        form = QP_GENERAL
        cd = 0.0
        if identity:  # E'E = Z'Z + rho I = (1 + rho) I: R = sqrt(1 + rho) I, Q1'e = Z'rhs / R
            cd = sqrt(1.0 + rho)
            pE = r
            form = QP_SCALED_EYE
            for i in range(r):
                b.e[i] = b.zls[i] / cd
        elif rho > 0.0 and 4 * m <= r:  # few rows: the QR of E by Givens rotations
            pE = r
            form = QP_TRIANGULAR
            _qr_low_rank(m, r, b.Mc, sqrt(rho), b.rhs, b.E, b.e, b.step)
            low.m, low.M, low.rhs, low.s = m, b.Mc, b.rhs, sqrt(rho)
            lrp = &low
        elif rho > 0.0:
            pE = m + r
            for j in range(r):
                for i in range(m):
                    b.E[i + j * pE] = b.Mc[i + j * m]
                for i in range(r):
                    b.E[m + i + j * pE] = sqrt(rho) if i == j else 0.0
        else:
            if p < r or m < r:
                return _decline(1)
            pE = m
            memcpy(b.E, b.Mc, m * r * sizeof(double))
        if form == QP_GENERAL:
            memcpy(b.e, b.rhs, m * sizeof(double))
            for i in range(m, pE):
                b.e[i] = 0.0
        mc = _assemble(c, c.x, c.Z, c.have_Z, r, True, r, b)
        st = _solve(r, pE, mc, b, b.zqp, warm, ("level", k), &it, form, cd, lrp)
        if st != QP_OK:
            return 1
        labels.append(k)
        iters.append(it)
        if p > 0:
            for i in range(r):
                b.step[i] = b.zqp[i] - b.zls[i]
            nn = 0.0
            s = 0.0
            for i in range(m):
                gate = 0.0
                for j in range(r):
                    gate += b.Mc[i + j * m] * b.step[j]
                nn += gate * gate
                s += b.rhs[i] * b.rhs[i]
            s = sqrt(s)
            q = r - p
            if sqrt(nn) <= _EXACT_GATE * (s if s > 1.0 else 1.0) and q > 0 and r > 1:
                # the least-squares set base + D t (base = b.xt, D = Z N) is refined
                if c.have_Z:
                    dgemm(&trans_n, &trans_n, &n, &q, &r, &one_d, c.Z, &n, &b.Q[p * r], &r,
                          &zero_d, b.D, &n)
                else:
                    memcpy(b.D, &b.Q[p * r], n * q * sizeof(double))
                have_D = True
                for i in range(n):
                    b.step[i] = b.xt[i] - (target[i] if target != NULL else 0.0)
                dgemv(&trans_t, &n, &q, &one_d, b.D, &n, b.step, &one, &zero_d, b.e, &one)
                for i in range(q):  # E = I
                    b.e[i] = -b.e[i]
                mc = _assemble(c, b.xt, b.D, True, q, False, q, b)
                st = _solve(q, q, mc, b, b.zqp, warm, ("exact", k), &it, QP_SCALED_EYE, 1.0)
                if st == QP_FAILED:
                    return 1
                if st == QP_OK:
                    _lift_add(c, b.xt, b.D, True, q, b.zqp, c.x)
                    labels.append(("exact", k))
                    iters.append(it)
                    refined = True
        if not refined:
            _lift_add(c, c.x, c.Z, c.have_Z, r, b.zqp, b.xt)
            memcpy(c.x, b.xt, n * sizeof(double))
    if p > 0 and have_D:  # Z Q[:, p:] is D already: _commit_null without its product
        tmp = c.Z
        c.Z = b.D
        b.D = tmp
        c.have_Z = True
        c.r = r - p
    elif p > 0:
        _commit_null(c, p, b)
    c.final_at = refined
    return 0


cdef int _inequality(_Cas* c, int k, int m0, const double* A0, const double* lo0,
                     const double* hi0, _Buf* b, list labels, list iters, dict warm,
                     double* Ak, double* lo, double* hi, double* w) except -2:
    """One inequality level (Cascade.inequality with fast=True); 0 done, 1 declined."""
    cdef int n = c.n, r, i, j, m = 0, mc, it = 0, st, one = 1, nv, mp, p, steps
    cdef double one_d = 1.0, zero_d = 0.0, wmax = 0.0, yi, cl, eps, s, dz, zmax
    cdef char trans_t = b'T'
    cdef bint done
    for i in range(m0):  # the rows with a finite side
        if lo0[i] > -INFINITY or hi0[i] < INFINITY:
            memcpy(&Ak[m * n], &A0[i * n], n * sizeof(double))
            lo[m] = lo0[i]
            hi[m] = hi0[i]
            m += 1
    if m == 0:
        return 0
    dgemv(&trans_t, &n, &m, &one_d, Ak, &n, c.x, &one, &zero_d, b.rhs, &one)  # y = A x
    for i in range(m):
        yi = b.rhs[i]
        cl = lo[i] if yi < lo[i] else (hi[i] if yi > hi[i] else yi)
        w[i] = yi - cl
        if fabs(w[i]) > wmax:
            wmax = fabs(w[i])
    r = c.r
    if wmax > c.ineq_tol and r > 0:
        _factor_rows(c, m, Ak, b)  # Mt = (A Z)' without the QR
        mc = _assemble(c, c.x, c.Z, c.have_Z, r, True, r, b)
        for i in range(m):  # phase 1: the level's rows as constraints, closest point
            memcpy(&b.G[(mc + i) * r], &b.Mt[i * r], r * sizeof(double))
            b.glo[mc + i] = lo[i] - b.rhs[i]
            b.ghi[mc + i] = hi[i] - b.rhs[i]
        for i in range(r):  # E = I, e = 0
            b.e[i] = 0.0
        st = _solve(r, r, mc + m, b, b.zqp, warm, ("level", k), &it, QP_SCALED_EYE, 1.0)
        if st == QP_OK:
            labels.append(k)
            iters.append(it)
        elif st == QP_INFEASIBLE:  # the slack phase: proximal steps on (z, w)
            eps = 0.0
            for i in range(m):
                s = 0.0
                for j in range(r):
                    s += b.Mt[j + i * r] * b.Mt[j + i * r]
                if s > eps:
                    eps = s
            eps = _SLACK_PROX * (eps if eps > 1.0 else 1.0)
            nv = r + m
            for i in range(r):
                b.zls[i] = 0.0  # zk
            for steps in range(_SLACK_STEPS):
                mc = _assemble(c, c.x, c.Z, c.have_Z, r, True, nv, b)
                for i in range(m):
                    memset(&b.G[(mc + i) * nv], 0, nv * sizeof(double))
                    memcpy(&b.G[(mc + i) * nv], &b.Mt[i * r], r * sizeof(double))
                    b.G[(mc + i) * nv + r + i] = -1.0
                    b.glo[mc + i] = lo[i] - b.rhs[i]
                    b.ghi[mc + i] = hi[i] - b.rhs[i]
                memset(b.E, 0, nv * nv * sizeof(double))
                for i in range(nv):
                    b.E[i + i * nv] = sqrt(eps) if i < r else 1.0
                    b.e[i] = sqrt(eps) * b.zls[i] if i < r else 0.0
                st = _solve(nv, nv, mc + m, b, b.zqp, warm, ("slack", k), &it,
                            QP_TRIANGULAR)  # (E diagonal, positive: its own R, Q = I)
                if st != QP_OK:
                    return 1
                labels.append(("slack", k))
                iters.append(it)
                dz = 0.0
                zmax = 0.0
                for i in range(r):
                    if fabs(b.zqp[i] - b.zls[i]) > dz:
                        dz = fabs(b.zqp[i] - b.zls[i])
                    if fabs(b.zqp[i]) > zmax:
                        zmax = fabs(b.zqp[i])
                done = dz <= 1e-12 * (1.0 + zmax)
                memcpy(b.zls, b.zqp, r * sizeof(double))
                if done:
                    break
            memcpy(b.zqp, b.zls, r * sizeof(double))
        else:
            return 1
        _lift_add(c, c.x, c.Z, c.have_Z, r, b.zqp, b.xt)
        memcpy(c.x, b.xt, n * sizeof(double))
        c.final_at = False
        dgemv(&trans_t, &n, &m, &one_d, Ak, &n, c.x, &one, &zero_d, b.rhs, &one)
        for i in range(m):
            yi = b.rhs[i]
            cl = lo[i] if yi < lo[i] else (hi[i] if yi > hi[i] else yi)
            w[i] = yi - cl
    # pinned rows (violated at the optimum, or lower == upper) shrink the freedom; the
    # others join the fixed rows, widened by their slack and ineq_tol
    mp = 0
    for i in range(m):
        if fabs(w[i]) > _PIN_FACTOR * c.ineq_tol or hi[i] - lo[i] <= c.ineq_tol:
            memcpy(&b.G[mp * n], &Ak[i * n], n * sizeof(double))  # (G as scratch)
            mp += 1
    if mp:
        p = _factor(c, mp, b.G, b)
        if p < 0:
            return _decline(2)
        if p > 0:
            _commit_null(c, p, b)
    for i in range(m):
        if not (fabs(w[i]) > _PIN_FACTOR * c.ineq_tol or hi[i] - lo[i] <= c.ineq_tol):
            memcpy(&c.C[c.mC * n], &Ak[i * n], n * sizeof(double))
            c.cl[c.mC] = lo[i] + (w[i] if w[i] < 0.0 else 0.0) - c.ineq_tol
            c.cu[c.mC] = hi[i] + (w[i] if w[i] > 0.0 else 0.0) + c.ineq_tol
            c.mC += 1
    return 0


def active_cascade(levels, object lower_obj, object upper_obj, object target_obj,
                   double reg, double rank_tol, double box_tol, double ineq_tol,
                   dict warm=None):
    """The strict-priority solution of ``levels`` under the box, box active or not.

    The reference's cascade (``fast=True``, no scaled level) in C, its level QPs solved by
    the dual active-set method of ``_active_set.pxi``, warm-started from ``warm``.

    Args:
        levels: equality or inequality :class:`~controller.problem.Level` objects, highest
            priority first, each of ``n`` columns.
        lower_obj, upper_obj: (n,) the box [rad/s]; the cascade starts at its point closest
            to 0.
        target_obj: (n,) the final level's target (``step * gradient``), or None (min-norm).
        reg, rank_tol, box_tol, ineq_tol: the options of the same names (``reg``:
            ``regularization``).
        warm: the active sets of the previous cycle, by QP (read and updated), or None.

    Returns:
        ``(qdot, free_dims, qp_levels, iterations)``: the cascade's point (not clipped),
        the dimension of the freedom left, the labels of the QPs solved (as the reference's
        ``info["qp_levels"]``) and their iteration counts; or a str saying why the kernel
        declines (the caller then runs the reference cascade).
    """
    if not (_usable(lower_obj, 1) and _usable(upper_obj, 1)):
        return "arrays"
    cdef int n = <int>cnp.PyArray_DIM(<cnp.ndarray>lower_obj, 0)
    if cnp.PyArray_DIM(<cnp.ndarray>upper_obj, 0) != n or n == 0:
        return "arrays"
    cdef const double* tg = NULL
    if target_obj is not None:
        if not _usable(target_obj, 1) or cnp.PyArray_DIM(<cnp.ndarray>target_obj, 0) != n:
            return "arrays"
        tg = <const double*>cnp.PyArray_DATA(<cnp.ndarray>target_obj)
    cdef list As = []
    cdef list los = []
    cdef list ups = []
    cdef list eqs = []
    cdef int mmax = _level_arrays(levels, n, As, los)
    if mmax < 0:
        return "arrays"
    cdef int mtot = 0, k, m, i
    for k, lev in enumerate(levels):
        m = <int>cnp.PyArray_DIM(<cnp.ndarray>As[k], 0)
        mtot += m
        eq = bool(lev.is_equality)
        eqs.append(eq)
        u_obj = lev.upper
        if not eq and (not _usable(u_obj, 1) or cnp.PyArray_DIM(<cnp.ndarray>u_obj, 0) != m):
            return "arrays"
        ups.append(u_obj)
    cdef int nm = n + mmax
    cdef int grow = n + mtot + mmax
    cdef int lwork = _NB * (nm + 2) + 3 * nm + 1
    cdef Py_ssize_t size = (7 * n + 4 * n * n + 2 * n * mmax + 2 * mmax + 3 * nm + nm * nm
                            + nm + grow * nm + 2 * grow + mtot * n + 2 * mtot
                            + mmax * n + 3 * mmax + lwork + 16)
    cdef double* mem = <double*>malloc(size * sizeof(double))
    cdef int* imem = <int*>malloc((nm + grow + 2) * sizeof(int))
    if mem == NULL or imem == NULL:
        free(mem)
        free(imem)
        raise MemoryError()
    cdef _Cas c
    cdef _Buf b
    cdef double* ptr = mem
    c.n = n
    c.r = n
    c.mC = 0
    c.have_Z = False
    c.final_at = False
    c.lo = <const double*>cnp.PyArray_DATA(<cnp.ndarray>lower_obj)
    c.up = <const double*>cnp.PyArray_DATA(<cnp.ndarray>upper_obj)
    c.box_tol, c.rank_tol, c.ineq_tol, c.reg = box_tol, rank_tol, ineq_tol, reg
    cdef cnp.npy_intp dims[1]
    dims[0] = n
    cdef cnp.ndarray x_out = cnp.PyArray_EMPTY(1, dims, cnp.NPY_DOUBLE, 0)
    c.x = <double*>cnp.PyArray_DATA(x_out)
    c.Z = ptr; ptr += n * n
    b.Znew = ptr; ptr += n * n
    b.Q = ptr; ptr += n * n
    b.D = ptr; ptr += n * n
    b.xt = ptr; ptr += n
    b.step = ptr; ptr += nm
    b.Mt = ptr; ptr += n * mmax
    b.Mc = ptr; ptr += n * mmax
    b.rhs = ptr; ptr += mmax + n
    b.y = ptr; ptr += grow
    b.zls = ptr; ptr += nm
    b.zqp = ptr; ptr += nm
    b.tau = ptr; ptr += nm
    b.E = ptr; ptr += nm * nm + nm
    b.e = ptr; ptr += nm + 1
    b.G = ptr; ptr += grow * nm
    b.glo = ptr; ptr += grow
    b.ghi = ptr; ptr += grow
    c.C = ptr; ptr += mtot * n
    c.cl = ptr; ptr += mtot
    c.cu = ptr; ptr += mtot
    cdef double* Ak = ptr
    ptr += mmax * n
    cdef double* lo_k = ptr
    ptr += mmax
    cdef double* hi_k = ptr
    ptr += mmax
    cdef double* w_k = ptr
    ptr += mmax
    b.work = ptr
    b.lwork = lwork
    b.jpvt = imem
    b.warm = imem + nm
    b.wcap = grow
    cdef list labels = []
    cdef list iters = []
    cdef const double* A
    cdef const double* bv
    cdef const double* hv
    cdef double s, one_d = 1.0, zero_d = 0.0
    cdef int one = 1, r, mc, it = 0, st
    cdef char trans_t = b'T'
    try:
        for i in range(n):  # the point of the box closest to 0
            s = 0.0
            if s < c.lo[i]:
                s = c.lo[i]
            if s > c.up[i]:
                s = c.up[i]
            c.x[i] = s
        for k in range(len(As)):
            m = _level_rows(As, los, k, &A, &bv)
            if c.r == 0:
                break
            if m == 0:
                continue
            if eqs[k]:
                if _equality(&c, k, m, A, bv, tg, &b, labels, iters, warm):
                    return f"level {k}: a QP the active-set method did not solve ({_WHY.get(_why, _why)})"
            else:
                hv = <const double*>cnp.PyArray_DATA(<cnp.ndarray>ups[k])
                if _inequality(&c, k, m, A, bv, hv, &b, labels, iters, warm, Ak, lo_k,
                               hi_k, w_k):
                    return f"level {k}: a QP the active-set method did not solve ({_WHY.get(_why, _why)})"
        r = c.r
        if r > 0 and not c.final_at:  # the final level: closest to the target in the freedom
            for i in range(n):
                b.step[i] = (tg[i] if tg != NULL else 0.0) - c.x[i]
            if c.have_Z:
                dgemv(&trans_t, &n, &r, &one_d, c.Z, &n, b.step, &one, &zero_d, b.e, &one)
            else:
                memcpy(b.e, b.step, n * sizeof(double))
            _lift_add(&c, c.x, c.Z, c.have_Z, r, b.e, b.xt)
            if _feasible(&c, b.xt, b.y):
                memcpy(c.x, b.xt, n * sizeof(double))
            else:
                mc = _assemble(&c, c.x, c.Z, c.have_Z, r, True, r, &b)  # (E = I)
                st = _solve(r, r, mc, &b, b.zqp, warm, "final", &it, QP_SCALED_EYE, 1.0)
                if st != QP_OK:
                    return f"final level: a QP the active-set method did not solve ({_WHY.get(_why, _why)})"
                labels.append("final")
                iters.append(it)
                _lift_add(&c, c.x, c.Z, c.have_Z, r, b.zqp, b.xt)
                memcpy(c.x, b.xt, n * sizeof(double))
        return x_out, c.r, labels, iters
    finally:
        free(mem)
        free(imem)
