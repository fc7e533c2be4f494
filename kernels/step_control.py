"""Step control and dense output shared by the DOP853 kernels (kernels/integrate.py, the generic state;
kernels/dop853_rv.py, the translation-only state of 3DOF runs): status codes, step-size factors, the
combined 5th/3rd-order error, the quintic Hermite interpolant (one derivative, or a dense node's r, v, a
from one set of powers) and the re-entry crossing inside a step."""

import warp as wp

from . import ids
from .dynamics import DynParams, State
from .population import ellipsoid_radius

STATUS_OK = wp.constant(ids.STATUS_OK)
STATUS_MAX_STEPS = wp.constant(ids.STATUS_MAX_STEPS)
STATUS_NON_FINITE = wp.constant(ids.STATUS_NON_FINITE)
STATUS_STEP_UNDERFLOW = wp.constant(ids.STATUS_STEP_UNDERFLOW)
STATUS_REENTRY = wp.constant(ids.STATUS_REENTRY)
STATUS_GIMBAL_LOCK = wp.constant(ids.STATUS_GIMBAL_LOCK)

SAFETY = wp.constant(wp.float64(0.9))
FAC_MIN = wp.constant(wp.float64(0.333))
FAC_MAX = wp.constant(wp.float64(6.0))


@wp.func
def group_scale(atol: wp.float64, rtol: wp.float64, a: wp.float64, b: wp.float64) -> wp.float64:
    return atol + rtol * wp.max(a, b)


ERR_REJECT = wp.constant(wp.float64(1e10))
"""Scaled error given to a step whose estimate or result is not finite: rejected, shrunk by FAC_MIN."""


@wp.func
def step_error(hs: wp.float64, s5: wp.float64, s3: wp.float64, n_dims: int) -> wp.float64:
    """Hairer's combined 5th/3rd-order DOP853 error of a step of length hs [s] (<= 1: accept).

    s5, s3: sums of squared scaled 5th- and 3rd-order estimates (``weighted_sq``). A non-finite sum
    means the stages overflowed: the step was far too long (e.g. a 9 s first step of a body tumbling
    at 3 rad/s, 30 rad inside one step of the quadratic Euler equations), so it is rejected. Testing
    only ``denom > 0`` is false for NaN and left err = 0, which accepted the overflowed step and
    ended the run with "state became non-finite" (issue 11, item 4).
    """
    if not (wp.isfinite(s5) and wp.isfinite(s3)):
        return ERR_REJECT
    denom = s5 + wp.float64(0.01) * s3
    if denom <= wp.float64(0.0):
        return wp.float64(0.0)
    err = hs * s5 / wp.sqrt(denom * wp.float64(n_dims))
    if not wp.isfinite(err):
        return ERR_REJECT
    return err


@wp.func
def first_step_guess(y: State, n_dims: int) -> wp.float64:
    """First step [s]: 1/100 of the fastest time scale the step's error control will see.

    The orbit's is |r| / |v| (~930 s in LEO). With the rotation inside the stages (n_dims 13) the
    body's is 1 / |omega| (one radian of turn; Euler's equations are no faster since
    |d omega/dt| <= |omega|^2
    for any principal inertias, I_i >= |I_j - I_k|). Without it a tumbler's first step covered tens
    of radians and was rejected several times in a row at best.
    """
    h = wp.float64(0.01) * wp.length(y.r) / wp.max(wp.length(y.v), wp.float64(1e-3))
    spin = wp.length(y.omega)
    if n_dims == 13 and spin > wp.float64(0.0):
        h = wp.min(h, wp.float64(0.01) / spin)
    return h


@wp.func
def hermite5(p0: wp.vec3d, v0: wp.vec3d, a0: wp.vec3d, p1: wp.vec3d, v1: wp.vec3d, a1: wp.vec3d,
             h: wp.float64, s: wp.float64, order: int) -> wp.vec3d:
    """Quintic Hermite interpolant of a step of length h (r, v, a at both ends) at s = tau / h in [0, 1].

    order 0: position, 1: velocity, 2: acceleration. Interpolation error O(h^6) in position, i.e. ~2 cm
    for a 100 s LEO step: the dense output the collision screening bounds (with that margin).
    """
    one = wp.float64(1.0)
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    if order == 0:
        h0 = one - wp.float64(10.0) * s3 + wp.float64(15.0) * s4 - wp.float64(6.0) * s5
        h1 = s - wp.float64(6.0) * s3 + wp.float64(8.0) * s4 - wp.float64(3.0) * s5
        h2 = wp.float64(0.5) * s2 - wp.float64(1.5) * s3 + wp.float64(1.5) * s4 - wp.float64(0.5) * s5
        h5 = wp.float64(0.5) * s3 - s4 + wp.float64(0.5) * s5
        h4 = -wp.float64(4.0) * s3 + wp.float64(7.0) * s4 - wp.float64(3.0) * s5
        return h0 * p0 + (one - h0) * p1 + (h1 * v0 + h4 * v1) * h + (h2 * a0 + h5 * a1) * (h * h)
    if order == 1:
        d0 = (-wp.float64(30.0) * s2 + wp.float64(60.0) * s3 - wp.float64(30.0) * s4) / h
        d1 = one - wp.float64(18.0) * s2 + wp.float64(32.0) * s3 - wp.float64(15.0) * s4
        d2 = s - wp.float64(4.5) * s2 + wp.float64(6.0) * s3 - wp.float64(2.5) * s4
        d4 = -wp.float64(12.0) * s2 + wp.float64(28.0) * s3 - wp.float64(15.0) * s4
        d5 = wp.float64(1.5) * s2 - wp.float64(4.0) * s3 + wp.float64(2.5) * s4
        return d0 * (p0 - p1) + d1 * v0 + d4 * v1 + (d2 * a0 + d5 * a1) * h
    e0 = (-wp.float64(60.0) * s + wp.float64(180.0) * s2 - wp.float64(120.0) * s3) / (h * h)
    e1 = (-wp.float64(36.0) * s + wp.float64(96.0) * s2 - wp.float64(60.0) * s3) / h
    e2 = one - wp.float64(9.0) * s + wp.float64(18.0) * s2 - wp.float64(10.0) * s3
    e4 = (-wp.float64(24.0) * s + wp.float64(84.0) * s2 - wp.float64(60.0) * s3) / h
    e5 = wp.float64(3.0) * s - wp.float64(12.0) * s2 + wp.float64(10.0) * s3
    return e0 * (p0 - p1) + e1 * v0 + e4 * v1 + e2 * a0 + e5 * a1


@wp.struct
class Hermite5:
    """r [m], v [m/s], a [m/s^2] of a quintic Hermite interpolant at one point (``hermite5_rva``)."""

    r: wp.vec3d
    v: wp.vec3d
    a: wp.vec3d


@wp.func
def hermite5_rva(p0: wp.vec3d, v0: wp.vec3d, a0: wp.vec3d, p1: wp.vec3d, v1: wp.vec3d, a1: wp.vec3d,
                 h: wp.float64, s: wp.float64) -> Hermite5:
    """``hermite5`` of orders 0, 1 and 2 at once (a dense node's r, v, a): the powers of s and the shared
    difference p0 - p1 are formed once; each basis is evaluated with ``hermite5``'s operations in its order, so
    the three vectors are its three values (one call instead of three per dense node)."""
    one = wp.float64(1.0)
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    dp = p0 - p1
    out = Hermite5()
    h0 = one - wp.float64(10.0) * s3 + wp.float64(15.0) * s4 - wp.float64(6.0) * s5
    h1 = s - wp.float64(6.0) * s3 + wp.float64(8.0) * s4 - wp.float64(3.0) * s5
    h2 = wp.float64(0.5) * s2 - wp.float64(1.5) * s3 + wp.float64(1.5) * s4 - wp.float64(0.5) * s5
    h5 = wp.float64(0.5) * s3 - s4 + wp.float64(0.5) * s5
    h4 = -wp.float64(4.0) * s3 + wp.float64(7.0) * s4 - wp.float64(3.0) * s5
    out.r = h0 * p0 + (one - h0) * p1 + (h1 * v0 + h4 * v1) * h + (h2 * a0 + h5 * a1) * (h * h)
    d0 = (-wp.float64(30.0) * s2 + wp.float64(60.0) * s3 - wp.float64(30.0) * s4) / h
    d1 = one - wp.float64(18.0) * s2 + wp.float64(32.0) * s3 - wp.float64(15.0) * s4
    d2 = s - wp.float64(4.5) * s2 + wp.float64(6.0) * s3 - wp.float64(2.5) * s4
    d4 = -wp.float64(12.0) * s2 + wp.float64(28.0) * s3 - wp.float64(15.0) * s4
    d5 = wp.float64(1.5) * s2 - wp.float64(4.0) * s3 + wp.float64(2.5) * s4
    out.v = d0 * dp + d1 * v0 + d4 * v1 + (d2 * a0 + d5 * a1) * h
    e0 = (-wp.float64(60.0) * s + wp.float64(180.0) * s2 - wp.float64(120.0) * s3) / (h * h)
    e1 = (-wp.float64(36.0) * s + wp.float64(96.0) * s2 - wp.float64(60.0) * s3) / h
    e2 = one - wp.float64(9.0) * s + wp.float64(18.0) * s2 - wp.float64(10.0) * s3
    e4 = (-wp.float64(24.0) * s + wp.float64(84.0) * s2 - wp.float64(60.0) * s3) / h
    e5 = wp.float64(3.0) * s - wp.float64(12.0) * s2 + wp.float64(10.0) * s3
    out.a = e0 * dp + e1 * v0 + e4 * v1 + e2 * a0 + e5 * a1
    return out


@wp.func
def dense_rows(i: int, next_dense: int, n_dense: int, collision_interval: wp.float64, step_end: wp.float64,
               hs: wp.float64, hh: wp.float64, last: int, r0: wp.vec3d, v0: wp.vec3d, a0: wp.vec3d, r1: wp.vec3d,
               v1: wp.vec3d, a1: wp.vec3d, dense_r_out: wp.array2d(dtype=wp.vec3d),
               dense_v_out: wp.array2d(dtype=wp.vec3d), dense_a_out: wp.array2d(dtype=wp.vec3d)) -> int:
    """Write the dense rows j >= next_dense of row i that fall in the accepted step ending at ``step_end``
    [s from the launch's start] (|step| hs, signed hh) from its quintic Hermite interpolant (the interval's
    last row from the end state itself); returns the next row to write."""
    j = next_dense
    while j <= n_dense and wp.float64(j) * collision_interval <= step_end * (wp.float64(1.0) + wp.float64(1e-14)):
        if j == n_dense and last == 1:
            dense_r_out[i, j] = r1
            dense_v_out[i, j] = v1
            dense_a_out[i, j] = a1
        else:
            node = hermite5_rva(r0, v0, a0, r1, v1, a1, hh, (wp.float64(j) * collision_interval - (step_end - hs)) / hs)
            dense_r_out[i, j] = node.r
            dense_v_out[i, j] = node.v
            dense_a_out[i, j] = node.a
        j += 1
    return j


@wp.func
def dense_rest(i: int, next_dense: int, n_dense: int, r: wp.vec3d, dense_r_out: wp.array2d(dtype=wp.vec3d),
               dense_v_out: wp.array2d(dtype=wp.vec3d), dense_a_out: wp.array2d(dtype=wp.vec3d)):
    """The rows j >= next_dense of row i after a re-entry stop: at rest at r."""
    for j in range(next_dense, n_dense + 1):
        dense_r_out[i, j] = r
        dense_v_out[i, j] = wp.vec3d()
        dense_a_out[i, j] = wp.vec3d()


@wp.func
def height_over_stop(p: DynParams, x: wp.vec3d) -> wp.float64:
    """Height [m] of x over the spheroid along its radius (kernels.population.ellipsoid_radius: the
    geodetic height h within 5.6e-6 |h|) less the re-entry altitude: negative below it."""
    return wp.length(x) - ellipsoid_radius(x, p.radius_equator, p.flattening) - p.stop_altitude


CROSSING_ITERATIONS = 60  # bisection halvings of a step when locating a crossing (2^-60 of the step)


@wp.func
def hermite_crossing(p: DynParams, r0: wp.vec3d, v0: wp.vec3d, a0: wp.vec3d, r1: wp.vec3d, v1: wp.vec3d,
                     a1: wp.vec3d, hh: wp.float64) -> wp.float64:
    """Fraction s in [0, 1] of a step of length hh [s] (start above the re-entry altitude, end below) at
    which its quintic Hermite path crosses the altitude, by bisection."""
    lo = wp.float64(0.0)
    hi = wp.float64(1.0)
    for _k in range(CROSSING_ITERATIONS):
        mid = wp.float64(0.5) * (lo + hi)
        if height_over_stop(p, hermite5(r0, v0, a0, r1, v1, a1, hh, mid, 0)) < wp.float64(0.0):
            hi = mid
        else:
            lo = mid
    return wp.float64(0.5) * (lo + hi)
