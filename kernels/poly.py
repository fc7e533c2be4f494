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


@wp.func
def control_points_sphere(cp: ControlPoints) -> wp.vec4d:
    """Sphere (centre [m], radius [m]) around the control points, packed as (cx, cy, cz, radius); the
    centre is the middle of their bounding box."""
    lo = wp.min(wp.min(wp.min(cp.b0, cp.b1), wp.min(cp.b2, cp.b3)), wp.min(cp.b4, cp.b5))
    hi = wp.max(wp.max(wp.max(cp.b0, cp.b1), wp.max(cp.b2, cp.b3)), wp.max(cp.b4, cp.b5))
    c = wp.float64(0.5) * (lo + hi)
    # one square root of the largest squared distance: the same number as the largest length (a
    # correctly rounded sqrt is monotonic), at one sixth of the square roots
    r2 = wp.max(wp.max(wp.max(wp.length_sq(cp.b0 - c), wp.length_sq(cp.b1 - c)),
                       wp.max(wp.length_sq(cp.b2 - c), wp.length_sq(cp.b3 - c))),
                wp.max(wp.length_sq(cp.b4 - c), wp.length_sq(cp.b5 - c)))
    return wp.vec4d(c[0], c[1], c[2], wp.sqrt(r2))


@wp.func
def radial_range(cp: ControlPoints, centre: wp.vec3d) -> wp.vec2d:
    """Bounds [m] of the distance from the frame origin (the Earth's centre in ECI and ECF) along the
    path: every x in the control points' hull has |x| <= max |b_k| and |x| >= x . u >= min b_k . u for
    the unit vector u towards the hull's centre (valid for any origin). A short LEO arc's range is its
    radial drift plus its sagitta (~0.4 km for 20 s), against a swept sphere of ~75 km: the
    per-interval form of the classical perigee-apogee filter. Widened by 1e-12 relative + 1 nm (~1e4
    ulps at 7e6 m) so rounding never cuts a pair."""
    u = wp.normalize(centre)
    lo = wp.min(wp.min(wp.min(wp.dot(cp.b0, u), wp.dot(cp.b1, u)), wp.min(wp.dot(cp.b2, u), wp.dot(cp.b3, u))),
                wp.min(wp.dot(cp.b4, u), wp.dot(cp.b5, u)))
    hi = wp.sqrt(wp.max(wp.max(wp.max(wp.length_sq(cp.b0), wp.length_sq(cp.b1)),
                               wp.max(wp.length_sq(cp.b2), wp.length_sq(cp.b3))),
                        wp.max(wp.length_sq(cp.b4), wp.length_sq(cp.b5))))  # (one sqrt, as above)
    slack = wp.float64(1.0e-12) * hi + wp.float64(1.0e-9)
    return wp.vec2d(wp.max(lo - slack, wp.float64(0.0)), hi + slack)


@wp.func
def relative_sphere(cp: ControlPoints, r0: wp.vec3d, r1: wp.vec3d, r2: wp.vec3d, r3: wp.vec3d, r4: wp.vec3d,
                    r5: wp.vec3d) -> wp.vec4d:
    """Sphere (cx, cy, cz, radius) [m] around the control points minus a reference path's (r0..r5): the
    moving-frame bound of ``comoving.py``. The radius is widened by 1e-12 of the absolute coordinates
    + 1 nm, so the rounding of the differences never cuts a pair."""
    rel = ControlPoints()
    rel.b0 = cp.b0 - r0
    rel.b1 = cp.b1 - r1
    rel.b2 = cp.b2 - r2
    rel.b3 = cp.b3 - r3
    rel.b4 = cp.b4 - r4
    rel.b5 = cp.b5 - r5
    sph = control_points_sphere(rel)
    scale = wp.max(wp.length(cp.b0), wp.length(cp.b5)) + wp.length(cp.b0 - cp.b5)
    radius = sph[3] * wp.float64(1.0 + 1.0e-12) + wp.float64(1.0e-12) * scale + wp.float64(1.0e-9)
    return wp.vec4d(sph[0], sph[1], sph[2], radius)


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
