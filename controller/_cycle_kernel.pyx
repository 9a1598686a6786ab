# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""The fixed cost of a control cycle, compiled: task rows, the box, the finiteness checks.

Each function here is the compiled copy of one hot-path step whose readable Python reference
stays where it was (and runs where this module is not compiled):

* :func:`frame_rows` - the rows of :meth:`tasks.frame.FrameTask.fill` and of
  :meth:`tasks.point.PointTask.fill` (a point at the frame origin), the world-aligned frame
  Jacobian taken from pinocchio's joint Jacobians ``data.J`` as
  ``pinocchio::getFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` computes it
  (``v - p x w`` on the columns of the frame's supporting joints, 0 elsewhere);
* :func:`posture_rows` - :meth:`tasks.posture.PostureTask.fill`;
* :func:`position_box` - the box of :class:`controller.bounds.CycleBounds` when only the
  velocity and position rules apply (``clip((limits - q) / dt, -V, V)``), and
  :func:`acceleration_box` - its acceleration rule clipped into the velocity rule, with the
  test that every joint is too far from its limits for rules 2-3 to bind;
* :func:`all_finite`, :func:`inside_box`, :func:`copy_finite` - the finiteness checks of the
  stack's rows and of the guard, and ``Robot.update``'s copy of ``q``.

The arithmetic is that of the references, operation by operation in the same order (no fused
multiply-add: the module is compiled without ``-ffp-contract``), so the numbers are the same
bit for bit; tests/test_cycle_kernel.py checks each function against its reference. Every
function first checks its arrays (float64, the expected shapes; any strides) and returns
False without writing when they are not as expected, so the caller runs the reference.
"""

from libc.math cimport isfinite, isnan

cimport numpy as cnp

cnp.import_array()


cdef inline bint _f64(cnp.ndarray a, int ndim) noexcept:
    return (a is not None and cnp.PyArray_TYPE(a) == cnp.NPY_DOUBLE
            and cnp.PyArray_NDIM(a) == ndim and cnp.PyArray_ISALIGNED(a))


cdef inline bint _vec(cnp.ndarray a, Py_ssize_t size) noexcept:
    return _f64(a, 1) and cnp.PyArray_DIM(a, 0) == size


cdef inline bint _mat(cnp.ndarray a, Py_ssize_t rows, Py_ssize_t cols) noexcept:
    return _f64(a, 2) and cnp.PyArray_DIM(a, 0) == rows and cnp.PyArray_DIM(a, 1) == cols


cdef inline bint _writable(cnp.ndarray a) noexcept:
    return cnp.PyArray_ISWRITEABLE(a)


cdef inline double _get1(cnp.ndarray a, Py_ssize_t i) noexcept:
    return (<double*>(cnp.PyArray_BYTES(a) + i * cnp.PyArray_STRIDE(a, 0)))[0]


cdef inline double* _at1(cnp.ndarray a, Py_ssize_t i) noexcept:
    return <double*>(cnp.PyArray_BYTES(a) + i * cnp.PyArray_STRIDE(a, 0))


cdef inline double _get2(cnp.ndarray a, Py_ssize_t i, Py_ssize_t j) noexcept:
    return (<double*>(cnp.PyArray_BYTES(a) + i * cnp.PyArray_STRIDE(a, 0)
                      + j * cnp.PyArray_STRIDE(a, 1)))[0]


cdef inline double* _at2(cnp.ndarray a, Py_ssize_t i, Py_ssize_t j) noexcept:
    return <double*>(cnp.PyArray_BYTES(a) + i * cnp.PyArray_STRIDE(a, 0)
                     + j * cnp.PyArray_STRIDE(a, 1))


cdef inline bint _index_vector(cnp.ndarray a, Py_ssize_t size, Py_ssize_t bound) noexcept:
    """An intp vector of ``size`` entries, each in ``[0, bound)``."""
    cdef Py_ssize_t k, v
    if (a is None or cnp.PyArray_TYPE(a) != cnp.NPY_INTP or cnp.PyArray_NDIM(a) != 1
            or cnp.PyArray_DIM(a, 0) != size or not cnp.PyArray_ISALIGNED(a)):
        return False
    for k in range(size):
        v = (<Py_ssize_t*>(cnp.PyArray_BYTES(a) + k * cnp.PyArray_STRIDE(a, 0)))[0]
        if v < 0 or v >= bound:
            return False
    return True


cdef inline Py_ssize_t _index(cnp.ndarray a, Py_ssize_t k) noexcept:
    return (<Py_ssize_t*>(cnp.PyArray_BYTES(a) + k * cnp.PyArray_STRIDE(a, 0)))[0]


def frame_rows(cnp.ndarray J, cnp.ndarray support, cnp.ndarray p, cnp.ndarray p_target,
               cnp.ndarray angular, cnp.ndarray rows, double gain, bint feedback,
               cnp.ndarray velocity, cnp.ndarray A, cnp.ndarray lower, cnp.ndarray upper):
    """The rows of a frame (or frame-origin point) task: ``A = J_wa[rows]``, ``b`` both bounds.

    ``J_wa`` is the world-aligned Jacobian of the frame at ``p``; ``b = e[rows] * gain +
    velocity`` with ``e = (p_target - p, angular)`` (each part 0 when None), or ``b =
    velocity`` itself without ``feedback`` (a point task without a target: a ``-0.0`` stays).

    Args:
        J: (6, n) pinocchio's ``data.J`` (joint Jacobians, world frame).
        support: (n,) intp, 1 for the columns of the joints supporting the frame, else 0.
        p: (3,) frame position [m, world].
        p_target: (3,) target position [m], or None.
        angular: (3,) orientation error [rad], or None.
        rows: (k,) intp rows of ``[v_x v_y v_z w_x w_y w_z]`` taken, each in 0..5.
        gain: feedback gain [1/s].
        feedback: False for ``b = velocity`` (no error term at all).
        velocity: (k,) feedforward.
        A: (k, n) output rows. lower, upper: (k,) output bounds.

    Returns:
        True when written; False (nothing written) when an array is not as described.
    """
    cdef Py_ssize_t n, k, i, r, c
    cdef double e[6]
    cdef double v, w0, w1, w2, p0, p1, p2
    if not (_f64(J, 2) and cnp.PyArray_DIM(J, 0) == 6 and _vec(p, 3)):
        return False
    n = cnp.PyArray_DIM(J, 1)
    if rows is None:
        return False
    k = cnp.PyArray_DIM(rows, 0) if cnp.PyArray_NDIM(rows) == 1 else -1
    if not (k > 0 and _index_vector(rows, k, 6) and _index_vector(support, n, 2)
            and _vec(velocity, k) and _mat(A, k, n) and _vec(lower, k) and _vec(upper, k)
            and _writable(A) and _writable(lower) and _writable(upper)):
        return False
    if p_target is not None and not _vec(p_target, 3):
        return False
    if angular is not None and not _vec(angular, 3):
        return False
    p0, p1, p2 = _get1(p, 0), _get1(p, 1), _get1(p, 2)
    for i in range(3):
        e[i] = 0.0 if p_target is None else _get1(p_target, i) - _get1(p, i)
        e[3 + i] = 0.0 if angular is None else _get1(angular, i)
    for c in range(n):
        if _index(support, c) == 0:
            for i in range(k):
                _at2(A, i, c)[0] = 0.0
            continue
        w0, w1, w2 = _get2(J, 3, c), _get2(J, 4, c), _get2(J, 5, c)
        for i in range(k):
            r = _index(rows, i)
            if r == 0:  # v - p x w, as Eigen's cross product: (p1 w2 - p2 w1, ...)
                v = _get2(J, 0, c) - (p1 * w2 - p2 * w1)
            elif r == 1:
                v = _get2(J, 1, c) - (p2 * w0 - p0 * w2)
            elif r == 2:
                v = _get2(J, 2, c) - (p0 * w1 - p1 * w0)
            else:
                v = _get2(J, r, c)
            _at2(A, i, c)[0] = v
    for i in range(k):
        if feedback:
            v = e[_index(rows, i)] * gain + _get1(velocity, i)
        else:
            v = _get1(velocity, i)
        _at1(lower, i)[0] = v
        _at1(upper, i)[0] = v
    return True


def posture_rows(cnp.ndarray S, object q_in, cnp.ndarray joints, cnp.ndarray target,
                 double gain, cnp.ndarray velocity, cnp.ndarray A, cnp.ndarray lower,
                 cnp.ndarray upper):
    """The rows of a posture task: ``A = S``, ``b = (target - q[joints]) * gain + velocity``.

    The product is skipped for ``gain == 1`` (``x * 1.0 == x``), as the reference does.

    Args:
        S: (k, n) selection matrix.
        q_in: (n,) configuration [rad or m] (anything else: False).
        joints: (k,) intp selected joints.
        target: (k,) target of the selected joints.
        gain: [1/s].
        velocity: (k,) feedforward [rad/s or m/s].
        A: (k, n) output rows. lower, upper: (k,) output bounds.

    Returns:
        True when written; False (nothing written) when an array is not as described.
    """
    cdef Py_ssize_t n, k, i, c
    cdef double v
    cdef cnp.ndarray q
    if not (_f64(S, 2) and cnp.PyArray_Check(q_in)):
        return False
    q = <cnp.ndarray>q_in
    k, n = cnp.PyArray_DIM(S, 0), cnp.PyArray_DIM(S, 1)
    if not (_vec(q, n) and _index_vector(joints, k, n) and _vec(target, k)
            and _vec(velocity, k) and _mat(A, k, n) and _vec(lower, k) and _vec(upper, k)
            and _writable(A) and _writable(lower) and _writable(upper)):
        return False
    for i in range(k):
        for c in range(n):
            _at2(A, i, c)[0] = _get2(S, i, c)
    for i in range(k):
        v = _get1(target, i) - _get1(q, _index(joints, i))
        if gain != 1.0:
            v = v * gain
        v = v + _get1(velocity, i)
        _at1(lower, i)[0] = v
        _at1(upper, i)[0] = v
    return True


cdef inline double _clip(double x, double lo, double hi) noexcept:
    """numpy's clip of a float: ``min(max(x, lo), hi)``, NaN kept, ties to the bound."""
    if not (isnan(x) or x > lo):
        x = lo
    if not (isnan(x) or x < hi):
        x = hi
    return x


def position_box(cnp.ndarray limits, cnp.ndarray q, double inv_dt, cnp.ndarray v_lower,
                 cnp.ndarray v_upper, cnp.ndarray bounds):
    """``bounds = clip((limits - q) * inv_dt, v_lower, v_upper)`` row by row (rules 1 and 2).

    Args:
        limits: (2, n) position limits (row 0 lower, row 1 upper) [rad or m].
        q: (n,) configuration.
        inv_dt: 1 / dt [1/s].
        v_lower, v_upper: (2, n) the velocity box as clip limits (each row ``-V`` / ``V``).
        bounds: (2, n) output box (row 0 lower, row 1 upper) [rad/s or m/s].

    Returns:
        True when written; False (nothing written) when an array is not as described.
    """
    cdef Py_ssize_t n, i, j
    if not _f64(limits, 2) or cnp.PyArray_DIM(limits, 0) != 2:
        return False
    n = cnp.PyArray_DIM(limits, 1)
    if not (_vec(q, n) and _mat(v_lower, 2, n) and _mat(v_upper, 2, n) and _mat(bounds, 2, n)
            and _writable(bounds)):
        return False
    for i in range(2):
        for j in range(n):
            _at2(bounds, i, j)[0] = _clip((_get2(limits, i, j) - _get1(q, j)) * inv_dt,
                                          _get2(v_lower, i, j), _get2(v_upper, i, j))
    return True


def all_finite(cnp.ndarray x):
    """True when ``x`` is a float64 vector whose every entry is finite."""
    cdef Py_ssize_t i, n
    if not _f64(x, 1):
        return False
    n = cnp.PyArray_DIM(x, 0)
    for i in range(n):
        if not isfinite(_get1(x, i)):
            return False
    return True


def inside_box(cnp.ndarray qdot, cnp.ndarray lower, cnp.ndarray upper):
    """True when ``qdot`` is a float64 (n,) vector, finite, with ``lower <= qdot <= upper``.

    ``lower`` and ``upper`` are (n,) float64 too (else False).
    """
    cdef Py_ssize_t i, n
    cdef double x
    if not _f64(qdot, 1):
        return False
    n = cnp.PyArray_DIM(qdot, 0)
    if not (_vec(lower, n) and _vec(upper, n)):
        return False
    for i in range(n):
        x = _get1(qdot, i)
        if not (isfinite(x) and _get1(lower, i) <= x and x <= _get1(upper, i)):
            return False
    return True


def copy_finite(object q, cnp.ndarray out):
    """Copy ``q`` into ``out`` when it is a float64 vector of ``out``'s length, all finite.

    Returns True when copied; False (``out`` untouched) for anything else, which the caller
    converts and checks itself.
    """
    cdef Py_ssize_t i, n
    cdef cnp.ndarray a
    if type(q) is not cnp.ndarray:
        return False
    a = <cnp.ndarray>q
    if not (_f64(out, 1) and _writable(out)):
        return False
    n = cnp.PyArray_DIM(out, 0)
    if not _vec(a, n):
        return False
    for i in range(n):
        if not isfinite(_get1(a, i)):
            return False
    for i in range(n):
        _at1(out, i)[0] = _get1(a, i)
    return True


def acceleration_box(object qdot_prev_in, cnp.ndarray q, cnp.ndarray a_dt,
                     cnp.ndarray v_lower, cnp.ndarray v_upper, cnp.ndarray far_lo,
                     cnp.ndarray far_hi, bint check_far, cnp.ndarray bounds):
    """Rule 4 clipped into rule 1, ``bounds = clip(qdot_prev + a_dt, v_lower, v_upper)``.

    With ``check_far``, also whether every joint is far from its limits
    (``far_lo < q < far_hi``), so that rules 2 and 3 cannot bind.

    Args:
        qdot_prev_in: (n,) the previous command [rad/s or m/s] (anything else: declined).
        q: (n,) configuration [rad or m].
        a_dt: (2, n) the acceleration rule's offsets (row 0 ``-A dt``, row 1 ``A dt``).
        v_lower, v_upper: (2, n) the velocity box as clip limits.
        far_lo, far_hi: (n,) the positions between which rules 2 and 3 cannot bind.
        check_far: whether to test them.
        bounds: (2, n) output box.

    Returns:
        -1: declined (nothing written; also for a non-finite ``qdot_prev``, which the caller
        refuses); 1: written and every joint far from its limits (``check_far``); 0: written.
    """
    cdef Py_ssize_t n, i, j
    cdef cnp.ndarray qd
    if not (_f64(a_dt, 2) and cnp.PyArray_DIM(a_dt, 0) == 2 and cnp.PyArray_Check(qdot_prev_in)):
        return -1
    n = cnp.PyArray_DIM(a_dt, 1)
    qd = <cnp.ndarray>qdot_prev_in
    if not (_vec(qd, n) and _vec(q, n) and _mat(v_lower, 2, n) and _mat(v_upper, 2, n)
            and _vec(far_lo, n) and _vec(far_hi, n) and _mat(bounds, 2, n)
            and _writable(bounds)):
        return -1
    for j in range(n):
        if not isfinite(_get1(qd, j)):
            return -1
    for i in range(2):
        for j in range(n):
            _at2(bounds, i, j)[0] = _clip(_get1(qd, j) + _get2(a_dt, i, j),
                                          _get2(v_lower, i, j), _get2(v_upper, i, j))
    if not check_far:
        return 0
    for j in range(n):
        if not (_get1(q, j) > _get1(far_lo, j) and _get1(q, j) < _get1(far_hi, j)):
            return 0
    return 1


def finite_vector(object x, Py_ssize_t size):
    """True when ``x`` is a float64 ndarray of shape ``(size,)`` whose entries are all finite.

    (``Task.set_target``'s checks of a run-time target in one call; False for anything else,
    which the caller converts and checks itself.)
    """
    cdef Py_ssize_t i
    cdef cnp.ndarray a
    if type(x) is not cnp.ndarray:
        return False
    a = <cnp.ndarray>x
    if not _vec(a, size):
        return False
    for i in range(size):
        if not isfinite(_get1(a, i)):
            return False
    return True
