"""Geodetic <-> ECF conversion in Warp (float64), one point per thread, for large N.

Step for step the method of ``avid_warp/coords_geodetic.py`` (which documents it): the parametric
latitude beta of the foot point solves f(beta) = p sin(beta) - b z cos(beta) - c sin(beta) cos(beta) = 0
(lengths over a; c = e^2) on (0, pi/2) by Newton steps kept inside a shrinking bracket, with closed
forms on the axis and on the equatorial plane; the height is the projection on the normal.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile

GEODETIC_MAX_ITER = wp.constant(80)  # most Newton/bisection iterations [-]
GEODETIC_BETA_TOL = wp.constant(wp.float64(1e-15))  # converged step of beta [rad]
HALF_PI = wp.constant(wp.float64(1.5707963267948966))


@wp.func
def beta_on_plane(pn: wp.float64, cn: wp.float64):
    """Parametric latitude [rad] of the nearest foot point of a point on the equatorial plane."""
    if cn > wp.float64(0.0) and pn < cn:
        return wp.acos(pn / cn)  # inside the evolute: the foot point leaves the equator
    return wp.float64(0.0)


@wp.func
def beta_on_axis(zn: wp.float64, bn: wp.float64, cn: wp.float64):
    """Parametric latitude [rad] of the nearest foot point of a point on the z axis (zn >= 0)."""
    if cn < wp.float64(0.0) and bn * zn < -cn:
        return wp.asin(bn * zn / (-cn))  # inside a prolate spheroid's evolute
    return HALF_PI


@wp.func
def beta_newton(pn: wp.float64, zn: wp.float64, bn: wp.float64, cn: wp.float64):
    """Root of f(beta) on (0, pi/2) for pn > 0, zn > 0: Newton inside a bracket, else bisection."""
    lo = wp.float64(0.0)
    hi = HALF_PI
    beta = wp.atan2(zn, bn * pn)
    for _ in range(GEODETIC_MAX_ITER):
        s = wp.sin(beta)
        c = wp.cos(beta)
        fv = pn * s - bn * zn * c - cn * s * c
        if fv < wp.float64(0.0):
            lo = beta
        else:
            hi = beta
        dfv = pn * c + bn * zn * s - cn * (c - s) * (c + s)
        new = wp.float64(0.5) * (lo + hi)
        if dfv > wp.float64(0.0):
            newton = beta - fv / dfv
            if newton > lo and newton < hi:
                new = newton
        step = wp.abs(new - beta)
        beta = new
        if step <= GEODETIC_BETA_TOL:
            break
    return beta


@wp.func
def ecf_to_geodetic(r: wp.vec3d, a: wp.float64, f: wp.float64):
    """Geodetic (lat [rad], lon [rad], h [m]) of ECF point r [m] on the spheroid (a [m], f)."""
    pn = wp.sqrt(r[0] * r[0] + r[1] * r[1]) / a
    zn = wp.abs(r[2]) / a
    bn = wp.float64(1.0) - f
    cn = f * (wp.float64(2.0) - f)
    beta = wp.float64(0.0)
    if zn == wp.float64(0.0):
        beta = beta_on_plane(pn, cn)
    elif pn == wp.float64(0.0):
        beta = beta_on_axis(zn, bn, cn)
    else:
        beta = beta_newton(pn, zn, bn, cn)
    sb = wp.sin(beta)
    cb = wp.cos(beta)
    lat = wp.atan2(sb, bn * cb)
    h = a * ((pn - cb) * wp.cos(lat) + (zn - bn * sb) * wp.sin(lat))
    if r[2] < wp.float64(0.0):
        lat = -lat
    return wp.vec3d(lat, wp.atan2(r[1], r[0]), h)


@wp.func
def geodetic_bowring(r_ecf: wp.vec3d, a: wp.float64, f: wp.float64):
    """(numerator, denominator) of tan(geodetic latitude) and the geodetic height [m] of r_ecf on the
    spheroid (a [m], f) by Bowring's one-step formula without trig (Bowring 1976, Survey Review 23(181)
    323-327): < 3e-8 m and 1e-8 rad from ``ecf_to_geodetic`` between -10 km and GEO, at a fraction of its
    cost (undefined only at the Earth's centre). NumPy twin: ``avid_warp.coords.geodetic.geodetic_bowring``."""
    one = wp.float64(1.0)
    b = a * (one - f)
    e2 = f * (wp.float64(2.0) - f)
    p = wp.sqrt(r_ecf[0] * r_ecf[0] + r_ecf[1] * r_ecf[1])
    z = r_ecf[2]
    q = wp.sqrt(p * b * p * b + z * a * z * a)
    c = p * b / q
    s = z * a / q
    num = z + e2 / (one - e2) * b * s * s * s
    den = p - e2 * a * c * c * c
    k = wp.sqrt(num * num + den * den)
    sl = num / k
    h = (p * den + z * num) / k - a * wp.sqrt(one - e2 * sl * sl)
    return num, den, h


@wp.func
def geodetic_to_ecf(lla: wp.vec3d, a: wp.float64, f: wp.float64):
    """ECF position [m] of geodetic (lat [rad], lon [rad], h [m]) on the spheroid (a [m], f)."""
    e2 = f * (wp.float64(2.0) - f)
    s = wp.sin(lla[0])
    n = a / wp.sqrt(wp.float64(1.0) - e2 * s * s)
    rho = (n + lla[2]) * wp.cos(lla[0])
    return wp.vec3d(rho * wp.cos(lla[1]), rho * wp.sin(lla[1]), (n * (wp.float64(1.0) - e2) + lla[2]) * s)


@wp.kernel
def ecf_to_geodetic_kernel(
    # state in
    r_ecf_in: wp.array(dtype=wp.vec3d),
    # params
    a: wp.float64,
    f: wp.float64,
    # out
    lla_out: wp.array(dtype=wp.vec3d),
):
    i = wp.tid()
    lla_out[i] = ecf_to_geodetic(r_ecf_in[i], a, f)


@wp.kernel
def geodetic_to_ecf_kernel(
    # state in
    lla_in: wp.array(dtype=wp.vec3d),
    # params
    a: wp.float64,
    f: wp.float64,
    # out
    r_ecf_out: wp.array(dtype=wp.vec3d),
):
    i = wp.tid()
    r_ecf_out[i] = geodetic_to_ecf(lla_in[i], a, f)
