"""Exact two-body propagation by universal variables in Warp (float64), one orbit per thread.

Step for step the algorithm of ``avid_warp/kepler.py`` (which documents the method and its
sources: Battin 1999 sec. 4.5, Vallado 2013 alg. 8, Conway 1986): elliptic spans reduced modulo the
period, the universal Kepler equation bracketed and solved by Laguerre-Conway steps with bisection
fallback, then the Lagrange coefficients f, g, fdot, gdot.
"""

import warp as wp

from . import ids
from .frames import surface_radius  # re-exported: surface_radius lives in kernels.frames

wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile

KEPLER_MAX_ITER = wp.constant(200)  # most root-finding iterations [-]
KEPLER_TOL = wp.constant(wp.float64(8.881784197001252e-16))  # 4 eps: converged relative step [-]
KEPLER_STALL_TOL = wp.constant(wp.float64(1e-9))  # relative step counted as the rounding floor [-]
STUMPFF_SERIES_Z = wp.constant(wp.float64(1.0))  # |z| below which C, S are Taylor series [-]
STUMPFF_SERIES_TERMS = wp.constant(14)  # Taylor terms of C(z), S(z) [-]
KEPLER_BIG = wp.constant(wp.float64(1e300))  # open bracket end [m^0.5]
TWO_PI = wp.constant(wp.float64(6.283185307179586))


@wp.struct
class KeplerState:
    """Result of one propagation."""

    r: wp.vec3d  # position after dt, frame of the input [m]
    v: wp.vec3d  # velocity after dt, frame of the input [m/s]
    ok: int  # 1: converged and finite; 0: failed (r, v then unreliable)


@wp.func
def stumpff_cs(z: wp.float64):
    """Stumpff C(z), S(z) [-], as (C, S): Taylor series for |z| < 1, else trigonometric forms."""
    if wp.abs(z) < STUMPFF_SERIES_Z:
        c = wp.float64(0.0)
        s = wp.float64(0.0)
        # Horner from the highest term: C = sum (-z)^k/(2k+2)!, S = sum (-z)^k/(2k+3)!
        for i in range(STUMPFF_SERIES_TERMS):
            k = STUMPFF_SERIES_TERMS - 1 - i
            fc = wp.float64(1.0)
            for j in range(2, 2 * k + 3):
                fc = fc * wp.float64(j)
            c = wp.float64(1.0) / fc - z * c
            s = wp.float64(1.0) / (fc * wp.float64(2 * k + 3)) - z * s
        return wp.vec2d(c, s)
    x = wp.sqrt(wp.abs(z))
    if z > wp.float64(0.0):
        sh = wp.sin(wp.float64(0.5) * x)
        return wp.vec2d(wp.float64(2.0) * sh * sh / z, (x - wp.sin(x)) / (x * x * x))
    shh = wp.sinh(wp.float64(0.5) * x)
    return wp.vec2d(wp.float64(2.0) * shh * shh / (-z), (wp.sinh(x) - x) / (x * x * x))


@wp.func
def universal_u(chi: wp.float64, alpha: wp.float64):
    """Universal functions (U0, U1, U2, U3) at anomaly chi [m^0.5] for alpha = 1/a [1/m]."""
    z = alpha * chi * chi
    cs = stumpff_cs(z)
    u0 = wp.float64(1.0) - z * cs[0]
    u1 = chi * (wp.float64(1.0) - z * cs[1])
    return wp.vec4d(u0, u1, chi * chi * cs[0], chi * chi * chi * cs[1])


@wp.func
def kepler_propagate(mu: wp.float64, r: wp.vec3d, v: wp.vec3d, dt: wp.float64):
    """State after dt [s] on the two-body orbit through (r [m], v [m/s]) about GM mu [m^3/s^2]."""
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    sqmu = wp.sqrt(mu)
    r0n = wp.length(r)
    sigma0 = wp.dot(r, v) / sqmu
    alpha = wp.float64(2.0) / r0n - wp.dot(v, v) / mu
    hv = wp.cross(r, v)
    p = wp.dot(hv, hv) / mu

    # elliptic: reduce dt modulo the period (accuracy independent of the number of revolutions)
    dtr = dt
    bound_ell = KEPLER_BIG
    if alpha > zero:
        bound_ell = TWO_PI / wp.sqrt(alpha)
        period = TWO_PI / (sqmu * alpha * wp.sqrt(alpha))
        if period < KEPLER_BIG:
            revs = wp.floor(dt / period + wp.float64(0.5))
            if revs != zero:
                dtr = dt - revs * period
    # bracket: |chi| <= 2 pi/sqrt(alpha) and <= sqrt(mu)|dt|/r_p (F' = |r| >= r_p), 1% margin
    ecc = wp.sqrt(wp.max(zero, one - p * alpha))
    r_p = p / (one + ecc)
    bound_rp = KEPLER_BIG
    if r_p > zero:
        bound_rp = sqmu * wp.abs(dtr) / r_p
    bound = wp.min(wp.min(bound_ell, bound_rp) * wp.float64(1.01), KEPLER_BIG)
    lo = -bound
    hi = zero
    if dtr > zero:
        lo = zero
        hi = bound

    # starting guess (Vallado 2013 alg. 8), kept inside (lo, hi)
    sgn = one
    if dtr < zero:
        sgn = -one
    guess = sqmu * dtr / r0n
    if alpha > zero:
        guess = sqmu * alpha * dtr
    elif alpha < zero:
        a = one / alpha
        den = sigma0 * sqmu + sgn * wp.sqrt(wp.abs(mu * a)) * (one - r0n * alpha)
        arg = (wp.float64(-2.0) * mu * alpha * dtr) / den
        guess = sgn * wp.sqrt(wp.abs(a)) * wp.log(arg)
    if not (wp.isfinite(guess) and guess > lo and guess < hi):
        guess = wp.min(wp.max(sqmu * dtr / r0n, lo), hi)
        if not (guess > lo and guess < hi):
            guess = wp.float64(0.5) * (lo + hi)
    chi = guess

    done = int(0)
    if dtr == zero:
        chi = zero
        done = 1
    step_prev = KEPLER_BIG
    it = int(0)
    while done == 0 and it < KEPLER_MAX_ITER:
        it += 1
        u = universal_u(chi, alpha)
        f = r0n * u[1] + sigma0 * u[2] + u[3] - sqmu * dtr
        fp = r0n * u[0] + sigma0 * u[1] + u[2]
        fpp = sigma0 * u[0] + (one - alpha * r0n) * u[1]
        above = f > zero
        if not wp.isfinite(f):
            above = chi > zero  # F increases: an overflowed F lies on chi's side
        if above:
            hi = chi
        else:
            lo = chi
        # Laguerre-Conway step with n = 5 (Conway 1986, eq. 9)
        step = wp.float64(5.0) * f / (fp + wp.sqrt(wp.abs(wp.float64(16.0) * fp * fp - wp.float64(20.0) * f * fpp)))
        new = chi - step
        ok_step = wp.isfinite(new) and new > lo and new < hi
        size = wp.abs(step)
        tiny = size <= KEPLER_TOL * wp.abs(chi) or f == zero
        stalled = ok_step and size >= wp.float64(0.5) * step_prev and size <= KEPLER_STALL_TOL * wp.abs(chi)
        narrow = hi - lo <= KEPLER_TOL * wp.max(wp.abs(lo), wp.abs(hi))
        if not (ok_step or tiny):
            if hi >= KEPLER_BIG:
                new = wp.float64(2.0) * wp.abs(lo) + one
            elif lo <= -KEPLER_BIG:
                new = wp.float64(-2.0) * wp.abs(hi) - one
            else:
                new = wp.float64(0.5) * (lo + hi)
        chi = new
        step_prev = KEPLER_BIG
        if ok_step:
            step_prev = size
        if tiny or stalled or narrow:
            done = 1

    # Lagrange coefficients; g = (r0 U1 + sigma0 U2)/sqrt(mu) avoids dt - U3/sqrt(mu) cancelling
    u = universal_u(chi, alpha)
    rn = r0n * u[0] + sigma0 * u[1] + u[2]
    f = one - u[2] / r0n
    g = (r0n * u[1] + sigma0 * u[2]) / sqmu
    fdot = -sqmu * u[1] / (rn * r0n)
    gdot = one - u[2] / rn
    out = KeplerState()
    out.r = f * r + g * v
    out.v = fdot * r + gdot * v
    out.ok = 0
    if done == 1 and wp.isfinite(out.r) and wp.isfinite(out.v):
        out.ok = 1
    return out


@wp.kernel
def kepler_propagate_kernel(
    # state in
    r_in: wp.array(dtype=wp.vec3d),
    v_in: wp.array(dtype=wp.vec3d),
    dt: wp.array(dtype=wp.float64),
    # params
    mu: wp.float64,
    # state out
    r_out: wp.array(dtype=wp.vec3d),
    v_out: wp.array(dtype=wp.vec3d),
    ok_out: wp.array(dtype=wp.int32),
):
    """Propagate each (r_in[i] [m], v_in[i] [m/s]) by dt[i] [s]; ok_out[i] = 1 on success."""
    i = wp.tid()
    s = kepler_propagate(mu, r_in[i], v_in[i], dt[i])
    r_out[i] = s.r
    v_out[i] = s.v
    ok_out[i] = wp.int32(s.ok)


STATUS_MEETS_SURFACE = wp.constant(ids.STATUS_MEETS_SURFACE)  # the exact path went below the surface


@wp.func
def arc_passes_periapsis(mu: wp.float64, r: wp.vec3d, v: wp.vec3d, r1: wp.vec3d, v1: wp.vec3d,
                         dt: wp.float64) -> int:
    """1 if the two-body arc from (r, v) over dt [s] (either sign) to (r1, v1) passes its periapsis."""
    zero = wp.float64(0.0)
    alpha = wp.float64(2.0) / wp.length(r) - wp.dot(v, v) / mu
    if alpha <= zero:  # parabola / hyperbola: one periapsis, reached when the radial speed changes sign
        if wp.dot(r, v) * dt < zero and wp.dot(r1, v1) * dt >= zero:
            return 1
        return 0
    a = wp.float64(1.0) / alpha
    n = wp.sqrt(mu * alpha * alpha * alpha)
    if n * wp.abs(dt) >= TWO_PI:
        return 1
    e_cos = wp.float64(1.0) - wp.length(r) * alpha
    e_sin = wp.dot(r, v) / wp.sqrt(mu * a)
    ecc_anomaly = wp.atan2(e_sin, e_cos)
    m0 = ecc_anomaly - e_sin  # mean anomaly, in (-pi - e, pi + e)
    m0 = m0 - TWO_PI * wp.floor(m0 / TWO_PI)  # [0, 2 pi)
    m1 = m0 + n * dt
    if m1 >= TWO_PI or (m1 <= zero and m0 > zero):
        return 1
    return 0


@wp.kernel
def flag_surface_arcs(
    # state in (the end of the exact interval; the arc is followed back over -dt)
    active: wp.array(dtype=wp.int32),
    r_in: wp.array(dtype=wp.vec3d),
    v_in: wp.array(dtype=wp.vec3d),
    # state in/out
    status: wp.array(dtype=wp.int32),  # in/out: kept where already set, else STATUS_MEETS_SURFACE or 0
    # params
    mu: wp.float64,
    dt: wp.float64,
    altitude_min: wp.float64,
    radius_equator: wp.float64,
    flattening: wp.float64,
):
    """Set STATUS_MEETS_SURFACE where the two-body arc of the last exact interval (of length dt [s],
    ending at (r_in, v_in)) went below altitude_min [m]: its periapsis when the arc contains it, else
    its lower end. A closed form keeps going through the Earth (a radial fall "bounces" through the
    centre), so the host must be told."""
    i = wp.tid()
    if active[i] == 0 or status[i] != 0:
        return
    r1 = r_in[i]
    v1 = v_in[i]
    start = kepler_propagate(mu, r1, v1, -dt)
    low = r1
    if start.ok == 1 and wp.length(start.r) < wp.length(r1):
        low = start.r
    height = wp.length(low) - surface_radius(low, radius_equator, flattening)
    if start.ok == 1 and arc_passes_periapsis(mu, start.r, start.v, r1, v1, dt) == 1:
        hv = wp.cross(r1, v1)
        p = wp.dot(hv, hv) / mu
        e_vec = ((wp.dot(v1, v1) - mu / wp.length(r1)) * r1 - wp.dot(r1, v1) * v1) / mu
        ecc = wp.length(e_vec)
        r_p = p / (wp.float64(1.0) + ecc)
        surface = radius_equator  # a circle's direction of periapsis is undefined: the equator is lowest
        if ecc > wp.float64(1e-10):
            surface = surface_radius(e_vec, radius_equator, flattening)
        height = wp.min(height, r_p - surface)
    if height < altitude_min:
        status[i] = STATUS_MEETS_SURFACE
