"""Quintic Hermite polynomial of one interval, in monomial and Bernstein form (the kernels' one home).

An object's path on an interval [t_j, t_j + h] is the quintic Hermite polynomial through (r, v, a) at
both ends, written in s = (t - t_j) / h in [0, 1]:

* monomial form p(s) = c0 + c1 s + ... + c5 s^5 (``Quintic``: evaluation and derivatives by Horner),
* Bernstein form with control points b0..b5 (``ControlPoints``: b0 = r0, b1 = r0 + h v0 / 5,
  b2 = r0 + 2 h v0 / 5 + h^2 a0 / 20, and mirrored at s = 1). The curve lies in the convex hull of
  its control points (G. Farin, "Curves and Surfaces for CAGD", 5th ed., 2002, ch. 4).

Used by the broad phase (``broadphase.py``); the integrator's dense output (``integrate.hermite5``,
basis form) is the same polynomial.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.struct
class Quintic:
    """Path over one interval, p(s) = sum_k c_k s^k [m], s in [0, 1]; node values kept exactly."""

    c0: wp.vec3d
    c1: wp.vec3d
    c2: wp.vec3d
    c3: wp.vec3d
    c4: wp.vec3d
    c5: wp.vec3d
    p0: wp.vec3d  # p(0) [m]
    w0: wp.vec3d  # dp/ds (0) = h v0 [m]
    p1: wp.vec3d  # p(1) [m]
    w1: wp.vec3d  # dp/ds (1) = h v1 [m]


@wp.func
def quintic_from_hermite(p0: wp.vec3d, v0: wp.vec3d, a0: wp.vec3d, p1: wp.vec3d, v1: wp.vec3d, a1: wp.vec3d,
                         h: wp.float64) -> Quintic:
    """Monomial coefficients of the quintic Hermite interpolant (expanded ``integrate.hermite5`` basis)."""
    d = p0 - p1
    hv0 = h * v0
    hv1 = h * v1
    ha0 = (h * h) * a0
    ha1 = (h * h) * a1
    q = Quintic()
    q.c0 = p0
    q.c1 = hv0
    q.c2 = wp.float64(0.5) * ha0
    q.c3 = wp.float64(-10.0) * d - wp.float64(6.0) * hv0 - wp.float64(4.0) * hv1 - wp.float64(1.5) * ha0 \
        + wp.float64(0.5) * ha1
    q.c4 = wp.float64(15.0) * d + wp.float64(8.0) * hv0 + wp.float64(7.0) * hv1 + wp.float64(1.5) * ha0 - ha1
    q.c5 = wp.float64(-6.0) * d - wp.float64(3.0) * hv0 - wp.float64(3.0) * hv1 - wp.float64(0.5) * ha0 \
        + wp.float64(0.5) * ha1
    q.p0 = p0
    q.w0 = hv0
    q.p1 = p1
    q.w1 = hv1
    return q


@wp.func
def quintic_pos(q: Quintic, s: wp.float64) -> wp.vec3d:
    if s == wp.float64(0.0):
        return q.p0
    if s == wp.float64(1.0):
        return q.p1
    return ((((q.c5 * s + q.c4) * s + q.c3) * s + q.c2) * s + q.c1) * s + q.c0


@wp.func
def quintic_rate(q: Quintic, s: wp.float64) -> wp.vec3d:
    """dp/ds [m] (velocity times h)."""
    if s == wp.float64(0.0):
        return q.w0
    if s == wp.float64(1.0):
        return q.w1
    return (((wp.float64(5.0) * q.c5 * s + wp.float64(4.0) * q.c4) * s + wp.float64(3.0) * q.c3) * s
            + wp.float64(2.0) * q.c2) * s + q.c1


@wp.func
def quintic_curv(q: Quintic, s: wp.float64) -> wp.vec3d:
    """d2p/ds2 [m]."""
    return ((wp.float64(20.0) * q.c5 * s + wp.float64(12.0) * q.c4) * s + wp.float64(6.0) * q.c3) * s \
        + wp.float64(2.0) * q.c2


@wp.struct
class ControlPoints:
    """Bernstein control points b0..b5 [m] of one interval's path (the path lies in their convex hull)."""

    b0: wp.vec3d
    b1: wp.vec3d
    b2: wp.vec3d
    b3: wp.vec3d
    b4: wp.vec3d
    b5: wp.vec3d


@wp.func
def control_points(p0: wp.vec3d, v0: wp.vec3d, a0: wp.vec3d, p1: wp.vec3d, v1: wp.vec3d, a1: wp.vec3d,
                   h: wp.float64) -> ControlPoints:
    """Control points of the quintic Hermite path through (p, v, a) at both ends of an interval of h [s]."""
    fifth = wp.float64(0.2)
    hh = h * h / wp.float64(20.0)
    cp = ControlPoints()
    cp.b0 = p0
    cp.b5 = p1
    cp.b1 = p0 + (fifth * h) * v0
    cp.b2 = p0 + (wp.float64(2.0) * fifth * h) * v0 + hh * a0
    cp.b4 = p1 - (fifth * h) * v1
    cp.b3 = p1 - (wp.float64(2.0) * fifth * h) * v1 + hh * a1
    return cp


# ---------------------------------------------------------------- dense output of a few objects
@wp.kernel
def compact_dense(
    # state in
    dense_r: wp.array2d(dtype=wp.vec3d),
    dense_v: wp.array2d(dtype=wp.vec3d),
    dense_a: wp.array2d(dtype=wp.vec3d),
    # params
    rows: wp.array(dtype=wp.int32),
    j0: int,
    s0: wp.float64,
    collision_interval: wp.float64,
    # out
    out_r: wp.array2d(dtype=wp.vec3d),
    out_v: wp.array2d(dtype=wp.vec3d),
    out_a: wp.array2d(dtype=wp.vec3d),
):
    """Dense output of the objects ``rows`` from time t_j0 + s0 h on (launch dim (len(rows), M + 1)):
    column 0 is the interval-j0 quintic at s0 in [0, 1) (r [m], v [m/s], a [m/s^2]), column c >= 1
    the node j0 + c. Costs O(len(rows) M), whatever the population."""
    k, c = wp.tid()
    i = rows[k]
    if c > 0:
        out_r[k, c] = dense_r[i, j0 + c]
        out_v[k, c] = dense_v[i, j0 + c]
        out_a[k, c] = dense_a[i, j0 + c]
        return
    if s0 == wp.float64(0.0):
        out_r[k, 0] = dense_r[i, j0]
        out_v[k, 0] = dense_v[i, j0]
        out_a[k, 0] = dense_a[i, j0]
        return
    h = collision_interval
    q = quintic_from_hermite(dense_r[i, j0], dense_v[i, j0], dense_a[i, j0], dense_r[i, j0 + 1], dense_v[i, j0 + 1],
                             dense_a[i, j0 + 1], h)
    out_r[k, 0] = quintic_pos(q, s0)
    out_v[k, 0] = quintic_rate(q, s0) / h
    out_a[k, 0] = quintic_curv(q, s0) / (h * h)
