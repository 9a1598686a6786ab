# The pieces the compiled kernels share (included by hqp/_kernel.pyx and sns/_kernel.pyx;
# the including module cimports numpy as cnp, cython_blas' dgemv and cython_lapack's dtrtrs
# and dorgqr, libc's memcpy / memset, malloc / free and INFINITY).
#
# Storage conventions: a level's A (m x n) is row-major as numpy holds it, which BLAS reads as
# the column-major A' (n x m, leading dimension n); the factored M' (r x m), Q (r x r) and the
# freedom bases are column-major.


#: block size assumed for the LAPACK workspaces (any size is valid; larger is not faster
#: on matrices this small)
cdef int _NB = 64


cdef inline bint _usable(object arr, int ndim) noexcept:
    """``arr`` is an aligned C-contiguous float64 ndarray with ``ndim`` dimensions."""
    if type(arr) is not cnp.ndarray:
        return False
    cdef cnp.ndarray a = <cnp.ndarray>arr
    return (cnp.PyArray_NDIM(a) == ndim and cnp.PyArray_TYPE(a) == cnp.NPY_DOUBLE
            and cnp.PyArray_ISCARRAY_RO(a))



cdef inline cnp.ndarray _empty_vector(int n):
    """A new uninitialised (n,) float64 array (a kernel's output)."""
    cdef cnp.npy_intp dims[1]
    dims[0] = n
    return cnp.PyArray_EMPTY(1, dims, cnp.NPY_DOUBLE, 0)


cdef inline bint _is_identity(const double* A, int n) noexcept:
    """The row-major (n, n) ``A`` is the identity, to the letter (a posture of every joint)."""
    cdef int i, j
    for i in range(n):
        for j in range(n):
            if A[i * n + j] != (1.0 if i == j else 0.0):
                return False
    return True


cdef double _margins(const double* x, const double* lo, const double* up, int n,
                     double* mg) noexcept:
    """``mg = min(x - lo, up - x)`` (n,) [rad/s]; returns its minimum (inf for n = 0)."""
    cdef int i
    cdef double s, closest = INFINITY
    for i in range(n):
        s = x[i] - lo[i]
        if up[i] - x[i] < s:
            s = up[i] - x[i]
        mg[i] = s
        if s < closest:
            closest = s
    return closest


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


cdef struct _Call:
    # one call of an equality kernel (hqp's cascade, unsaturated SNS), from _begin_call
    int n                # joints
    int mmax             # the most rows of a level
    const double* lo     # (n,) the box [rad/s]
    const double* up
    const double* extra  # (n,) the kernel's optional vector (hqp: the target, sns: the
                         # gradient step), NULL for None
    double* mem          # the kernel's own vectors, then LAPACK's workspace (lwork doubles)
    int lwork
    int* jpvt            # (mmax + 1,) dgeqp3's pivots


cdef bint _begin_call(object levels, object lower_obj, object upper_obj, object extra_obj,
                      list As, list bs, int level_copies, _Call* c) except -1:
    """Check an equality kernel's arguments and allocate its work memory, into ``c``.

    The box ``lower_obj`` / ``upper_obj`` and ``extra_obj`` (None, or a vector as long) must
    be C-contiguous float64 (n,) arrays, n > 0, and the levels' arrays as
    :func:`_level_arrays` wants them (appended to ``As`` / ``bs``); False when one is not
    (nothing allocated: the kernel declines). Else ``c.mem`` holds the layout both kernels
    use, ``3 n^2 + level_copies n mmax + 2 mmax + 4 n`` doubles (Z, Znew, Q; the level in
    the freedom and the kernel's copies of it; two (mmax,) and four (n,) vectors), then
    LAPACK's workspace; the caller frees ``c.mem`` and ``c.jpvt``. MemoryError when they
    cannot be allocated.
    """
    if not (_usable(lower_obj, 1) and _usable(upper_obj, 1)):
        return False
    cdef int n = <int>cnp.PyArray_DIM(<cnp.ndarray>lower_obj, 0)
    if cnp.PyArray_DIM(<cnp.ndarray>upper_obj, 0) != n or n == 0:
        return False
    c.extra = NULL
    if extra_obj is not None:
        if not _usable(extra_obj, 1) or cnp.PyArray_DIM(<cnp.ndarray>extra_obj, 0) != n:
            return False
        c.extra = <const double*>cnp.PyArray_DATA(<cnp.ndarray>extra_obj)
    cdef int mmax = _level_arrays(levels, n, As, bs)
    if mmax < 0:
        return False
    c.n, c.mmax = n, mmax
    c.lo = <const double*>cnp.PyArray_DATA(<cnp.ndarray>lower_obj)
    c.up = <const double*>cnp.PyArray_DATA(<cnp.ndarray>upper_obj)
    c.lwork = _NB * (n + mmax + 2) + 3 * (n + mmax) + 1
    cdef Py_ssize_t vectors = 3 * n * n + level_copies * n * mmax + 2 * mmax + 4 * n
    c.mem = <double*>malloc((vectors + c.lwork) * sizeof(double))
    c.jpvt = <int*>malloc((mmax + 1) * sizeof(int))
    if c.mem == NULL or c.jpvt == NULL:
        free(c.mem)
        free(c.jpvt)
        raise MemoryError()
    return True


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
