# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
# cython: initializedcheck=False, nonecheck=False
"""The collision level's per-cycle glue, compiled: culling, unit normals, damper rows.

The same numbers as the per-pair reference (:mod:`controller.collision.reference`, which
runs when this kernel is not compiled), in three calls around coal:

* :func:`cull`: the pairs whose bounding spheres are closer than the limit (squared centre
  distance against ``limit2``, see ``CollisionScene._select``);
* :func:`pair_arrays`: from the kept ``(d, k, res)`` of coal, the pair and distance arrays,
  the normals made unit (coal's is, except at contact; touching at one point: from the
  witness points), as the reference does;
* :func:`damper_rows`: row ``n . (J_b(p_b) - J_a(p_a))`` from the world-frame spatial joint
  Jacobians ``J`` of ``Robot.update`` (``n . v(p) = [n, p x n] . J``, kept on each body's
  joint-support columns, signed), lower bound ``gain (d_s - d) - n . v_b``, the rows after the
  ``k`` pairs inactive (0, -inf..+inf).
"""

from libc.math cimport fabs, sqrt, INFINITY

import numpy as np


cdef inline double _box_gap(const double[:, ::1] world, const double[:, :, ::1] rot,
                            const double[:, ::1] half, Py_ssize_t box, Py_ssize_t ball,
                            double radius) noexcept nogil:
    """Lower bound [m] of the distance of geometry ``box`` (inside its oriented box) to
    geometry ``ball`` (inside its sphere of ``radius`` around ``world[ball]``)."""
    cdef double d[3]
    cdef double x, e, s = 0.0
    cdef Py_ssize_t i
    for i in range(3):
        d[i] = world[ball, i] - world[box, i]
    for i in range(3):  # the centre in the box's axes, its excess over the half extents
        x = rot[box, 0, i] * d[0] + rot[box, 1, i] * d[1] + rot[box, 2, i] * d[2]
        e = fabs(x) - half[box, i]
        if e > 0.0:
            s += e * e
    return sqrt(s) - radius


def cull(const double[:, ::1] world, const double[:, :, ::1] rot, const double[:, ::1] half,
         const double[::1] radius, const long[::1] a, const long[::1] b,
         const double[::1] limit2, const double[::1] reach, const long[::1] pairs):
    """Pairs ``pairs[i]`` whose bodies may be closer than ``reach[i]`` [m] (a list).

    Culled when the bounding spheres' squared centre distance is >= ``limit2[i]``, or when the
    oriented box (local AABB, axes ``rot``, half extents ``half``) of one body is
    ``>= reach[i]`` from the bounding sphere of the other (both lower bounds of coal's
    distance); a body with an infinite radius (a halfspace) is never culled.
    """
    cdef Py_ssize_t i, ga, gb, m = pairs.shape[0]
    cdef double dx, dy, dz
    out = []
    for i in range(m):
        ga, gb = a[i], b[i]
        dx = world[ga, 0] - world[gb, 0]
        dy = world[ga, 1] - world[gb, 1]
        dz = world[ga, 2] - world[gb, 2]
        if dx * dx + dy * dy + dz * dz >= limit2[i]:
            continue
        if radius[ga] != INFINITY and radius[gb] != INFINITY and (
                _box_gap(world, rot, half, ga, gb, radius[gb]) >= reach[i]
                or _box_gap(world, rot, half, gb, ga, radius[ga]) >= reach[i]):
            continue
        out.append(pairs[i])
    return out


def pair_arrays(list found, double[:, :, ::1] witness):
    """(pair, distance) arrays of ``found`` [(d, k, res)], ``witness[:, 2]`` made unit."""
    cdef Py_ssize_t i, c, k = len(found)
    cdef double n2, x, y, z
    pair = np.empty(k, dtype=np.int64)
    dist = np.empty(k)
    cdef long[::1] p = pair
    cdef double[::1] d = dist
    for i in range(k):
        item = found[i]
        d[i] = item[0]
        p[i] = item[1]
        x, y, z = witness[i, 2, 0], witness[i, 2, 1], witness[i, 2, 2]
        n2 = x * x + y * y + z * z
        if fabs(n2 - 1.0) > 1e-12:
            if n2 < 1e-24:  # touching at one point: the normal from the witness points
                x = witness[i, 1, 0] - witness[i, 0, 0]
                y = witness[i, 1, 1] - witness[i, 0, 1]
                z = witness[i, 1, 2] - witness[i, 0, 2]
                n2 = max(x * x + y * y + z * z, 1e-24)
            n2 = sqrt(n2)
            witness[i, 2, 0], witness[i, 2, 1], witness[i, 2, 2] = x / n2, y / n2, z / n2
    return pair, dist


def damper_rows(const double[:, :, :] points, const double[:, :] normal,
                const double[::1] distance, const long[::1] pair,
                const double[:, :, ::1] signed_support, const double[:, :] J,
                double gain, double d_s, const long[::1] obstacle,
                const double[:, ::1] velocities, bint moving,
                double[:, :] A, double[:] lower, double[:] upper):
    """Fill ``A``, ``lower``, ``upper`` (rows, bounds [m/s]) of the ``k`` pairs, then inactive."""
    cdef Py_ssize_t r, s, c, j, g, k = pair.shape[0], n = J.shape[1], rows = A.shape[0]
    cdef double mix[6]
    cdef double acc, sign, nx, ny, nz, px, py, pz, bound
    for r in range(rows):
        upper[r] = INFINITY
        if r >= k:
            lower[r] = -INFINITY
            for j in range(n):
                A[r, j] = 0.0
            continue
        g = pair[r]
        nx, ny, nz = normal[r, 0], normal[r, 1], normal[r, 2]
        for j in range(n):
            A[r, j] = 0.0
        for s in range(2):
            px, py, pz = points[r, s, 0], points[r, s, 1], points[r, s, 2]
            mix[0], mix[1], mix[2] = nx, ny, nz
            mix[3] = py * nz - pz * ny
            mix[4] = pz * nx - px * nz
            mix[5] = px * ny - py * nx
            for j in range(n):
                sign = signed_support[g, s, j]
                if sign != 0.0:
                    acc = 0.0
                    for c in range(6):
                        acc = acc + mix[c] * J[c, j]
                    A[r, j] += sign * acc
        bound = gain * (d_s - distance[r])
        if moving and obstacle[g] >= 0:  # d_dot = n.(v_b - J_a qdot)
            c = obstacle[g]
            bound -= (nx * velocities[c, 0] + ny * velocities[c, 1] + nz * velocities[c, 2])
        lower[r] = bound


def place_centres(const double[:, :, ::1] H, const long[::1] slot,
                  const double[:, ::1] local, const double[:, :, ::1] local_rot,
                  const long[::1] bodies, double[:, ::1] world, double[:, :, ::1] rot):
    """``world[bodies[i]] = H[slot[i]] (local[i], 1)``: bounding-sphere centres [m, world];
    ``rot[bodies[i]] = R(H[slot[i]]) local_rot[i]``: the axes of the bodies' boxes."""
    cdef Py_ssize_t i, r, c, s, g, m = bodies.shape[0]
    for i in range(m):
        s, g = slot[i], bodies[i]
        for r in range(3):
            world[g, r] = (H[s, r, 0] * local[i, 0] + H[s, r, 1] * local[i, 1]
                           + H[s, r, 2] * local[i, 2] + H[s, r, 3])
            for c in range(3):
                rot[g, r, c] = (H[s, r, 0] * local_rot[i, 0, c] + H[s, r, 1] * local_rot[i, 1, c]
                                + H[s, r, 2] * local_rot[i, 2, c])
