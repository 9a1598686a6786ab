# The pieces the compiled kernels share (included by hqp/_kernel.pyx and sns/_kernel.pyx;
# the including module cimports numpy as cnp, cython_blas' dgemv and cython_lapack's dtrtrs
# and dorgqr, and libc's memcpy / memset).
#
# Storage conventions: a level's A (m x n) is row-major as numpy holds it, which BLAS reads as
# the column-major A' (n x m, leading dimension n); the factored M' (r x m), Q (r x r) and the
# freedom bases are column-major.


cdef inline bint _usable(object arr, int ndim) noexcept:
    """``arr`` is an aligned C-contiguous float64 ndarray with ``ndim`` dimensions."""
    if type(arr) is not cnp.ndarray:
        return False
    cdef cnp.ndarray a = <cnp.ndarray>arr
    return (cnp.PyArray_NDIM(a) == ndim and cnp.PyArray_TYPE(a) == cnp.NPY_DOUBLE
            and cnp.PyArray_ISCARRAY_RO(a))


cdef int _level_arrays(object levels, int n, list As, list bs):
    """Append each level's ``A`` and ``lower`` (its right-hand side) to ``As`` / ``bs``.

    Returns the largest row count, or -1 when an array is not a C-contiguous float64 one of
    the expected shape ((m, n) and (m,)): the kernels then decline (None).
    """
    cdef int m, mmax = 0
    cdef cnp.ndarray A_a, b_a
    for lev in levels:
        A_obj = lev.A
        b_obj = lev.lower
        if not (_usable(A_obj, 2) and _usable(b_obj, 1)):
            return -1
        A_a = <cnp.ndarray>A_obj
        b_a = <cnp.ndarray>b_obj
        m = <int>cnp.PyArray_DIM(A_a, 0)
        if cnp.PyArray_DIM(A_a, 1) != n or cnp.PyArray_DIM(b_a, 0) != m:
            return -1
        if m > mmax:
            mmax = m
        As.append(A_a)
        bs.append(b_a)
    return mmax


cdef inline int _level_rows(list As, list bs, Py_ssize_t k, const double** A,
                            const double** b):
    """Level ``k`` of the lists :func:`_level_arrays` filled: its ``A`` and ``b`` data in
    ``A[0]`` / ``b[0]``; returns its row count m."""
    cdef cnp.ndarray A_a = <cnp.ndarray>As[k]
    A[0] = <const double*>cnp.PyArray_DATA(A_a)
    b[0] = <const double*>cnp.PyArray_DATA(<cnp.ndarray>bs[k])
    return <int>cnp.PyArray_DIM(A_a, 0)


cdef int _row_space_solve(int r, int m, double* Mt, const int* jpvt, double* tau,
                          const double* rhs, double* y, double* Q, double* work,
                          int lwork) noexcept:
    """From ``dgeqp3``'s pivoted QR of ``M'`` (r x m, full row rank m <= r, in ``Mt``):
    ``y = R11^{-T} rhs[piv]`` (m,) and the orthogonal ``Q`` (r x r), so that the minimum-norm
    solution of ``M z = rhs`` is ``Q[:, :m] y`` and ``Q[:, m:]`` spans its null space.
    Returns LAPACK's info (0: done)."""
    cdef int i, j, info = 0, nrhs = 1
    cdef char uplo = b'U'
    cdef char trans_t = b'T'
    cdef char diag_n = b'N'
    for i in range(m):
        y[i] = rhs[jpvt[i] - 1]
    dtrtrs(&uplo, &trans_t, &diag_n, &m, &nrhs, Mt, &r, y, &m, &info)
    if info != 0:
        return info
    memset(Q, 0, r * r * sizeof(double))  # the reflectors: the first m columns of Mt
    for j in range(m):
        memcpy(&Q[j * r], &Mt[j * r], r * sizeof(double))
    dorgqr(&r, &r, &m, Q, &r, tau, work, &lwork, &info)
    return info


cdef double _residual_sq(const double* A, const double* b, const double* x, int m, int n,
                         double* w) noexcept:
    """``|A x - b|^2`` for a row-major (m, n) ``A``; ``w`` (m,) is scratch."""
    cdef int i, one = 1
    cdef double one_d = 1.0, minus_one = -1.0, s = 0.0
    cdef char trans_t = b'T'
    memcpy(w, b, m * sizeof(double))
    dgemv(&trans_t, &n, &m, &one_d, <double*>A, &n, <double*>x, &one, &minus_one, w, &one)
    for i in range(m):
        s += w[i] * w[i]
    return s
