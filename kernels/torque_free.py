"""Exact torque-free rigid-body rotation as a Warp function (serves ``avid_warp/torque_free.py``).

``torque_free_step(q, w, inertia, dt)`` advances a unit quaternion q_body_to_frame (x, y, z, w)
and the body-axis angular velocity w [rad/s] of a body with principal inertias ``inertia``
[kg m^2] (body axes, any order) by dt [s] of torque-free motion, in closed form: principal-axis
spin, axisymmetric precession, or the Jacobi elliptic solution with the precession angle from
Carlson's R_J (see the host module's docstring for the construction). Every loop has a fixed trip
count, so the cost per call is bounded and the same for every body.

Special functions (float64):
* Jacobi sn, cn, dn: ``LANDEN_LEVELS`` descending (m <= 1/2, A&S 16.12) or ascending (m > 1/2,
  A&S 16.14) Landen transformations, parameter passed as m1 = 1 - m.
* Carlson R_F, R_J by the duplication theorem with fixed step counts and the degree-7 / degree-5
  series of DLMF 19.36.1 and 19.36.2 (B. C. Carlson, "Numerical computation of real or complex
  elliptic integrals", Numer. Algorithms 10 (1995) 13-26).
"""

import warp as wp

from .attitude import quat_axis, quat_exp  # re-exported: the quaternion helpers live in kernels.attitude

wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile

LANDEN_LEVELS = 6
"""Landen steps: m goes 1/2 -> 3e-2 -> 6e-5 -> 2e-10 -> 2e-21 -> 3e-43 -> ~1e-86 [-]."""

CARLSON_STEPS = 16
"""Duplication steps of R_F and R_J: arguments as far apart as 1e-100 : 1 converge to rounding
(14 steps reach 1e-30 : 1; each further step squares the ratio handled)."""

M1_FLOOR = 1.0e-100
"""Smallest complementary parameter kept off the separatrix (m1 in (0, M1_FLOOR) is raised to it):
far below what rounding of the state can resolve, and within reach of CARLSON_STEPS [-]."""

vec6d = wp.types.vector(length=LANDEN_LEVELS, dtype=wp.float64)


@wp.struct
class RotState:
    """Attitude and body rates after a torque-free step."""

    q: wp.quatd
    """Attitude body -> frame, unit quaternion (x, y, z, w)."""
    omega: wp.vec3d
    """Inertial angular velocity in body axes [rad/s]."""


# ---------------------------------------------------------------- Jacobi elliptic functions
@wp.func
def jacobi_sn_cn_dn(u: wp.float64, m1: wp.float64):
    """(sn, cn, dn)(u | m = 1 - m1) for m1 in [0, 1]."""
    one = wp.float64(1.0)
    roots = vec6d()
    v = u
    if m1 >= wp.float64(0.5):
        # descending Landen: m -> ((1 - kc)/(1 + kc))^2 towards 0
        mu = one - m1
        for i in range(LANDEN_LEVELS):
            kc = wp.sqrt(one - mu)
            r = mu / ((one + kc) * (one + kc))
            roots[i] = r
            v = v / (one + r)
            mu = r * r
        sn = wp.sin(v)
        cn = wp.cos(v)
        dn = one
        for j in range(LANDEN_LEVELS):
            r = roots[LANDEN_LEVELS - 1 - j]
            den = one + r * sn * sn
            sn_next = (one + r) * sn / den
            cn = cn * dn / den
            dn = (one - r * sn * sn) / den
            sn = sn_next
        return wp.vec3d(sn, cn, dn)
    # ascending Landen: m1 -> ((1 - k)/(1 + k))^2 towards 0 (m towards 1)
    mu1 = m1
    for i in range(LANDEN_LEVELS):
        k = wp.sqrt(one - mu1)
        r = mu1 / ((one + k) * (one + k))
        roots[i] = r
        v = v / (one + r)
        mu1 = r * r
    e = wp.exp(-wp.abs(v))
    sn = wp.sign(v) * (one - e * e) / (one + e * e)
    cn = wp.float64(2.0) * e / (one + e * e)
    dn = cn
    for j in range(LANDEN_LEVELS):
        r = roots[LANDEN_LEVELS - 1 - j]
        d2 = dn * dn
        sn = (one + r) * sn * cn / dn
        cn = (d2 - r) / ((one - r) * dn)
        dn = (d2 + r) / ((one + r) * dn)
    return wp.vec3d(sn, cn, dn)


# ---------------------------------------------------------------- Carlson symmetric integrals
@wp.func
def carlson_rf(x: wp.float64, y: wp.float64, z: wp.float64):
    """R_F(x, y, z) for x, y, z >= 0, at most one zero."""
    a = (x + y + z) / wp.float64(3.0)
    for _ in range(CARLSON_STEPS):
        sx = wp.sqrt(x)
        sy = wp.sqrt(y)
        sz = wp.sqrt(z)
        lam = sx * sy + sy * sz + sz * sx
        x = wp.float64(0.25) * (x + lam)
        y = wp.float64(0.25) * (y + lam)
        z = wp.float64(0.25) * (z + lam)
        a = wp.float64(0.25) * (a + lam)
    dx = (a - x) / a
    dy = (a - y) / a
    dz = -(dx + dy)
    e2 = dx * dy - dz * dz
    e3 = dx * dy * dz
    # DLMF 19.36.1
    s = (
        wp.float64(1.0)
        - e2 / wp.float64(10.0)
        + e3 / wp.float64(14.0)
        + e2 * e2 / wp.float64(24.0)
        - wp.float64(3.0) * e2 * e3 / wp.float64(44.0)
        - wp.float64(5.0) * e2 * e2 * e2 / wp.float64(208.0)
        + wp.float64(3.0) * e3 * e3 / wp.float64(104.0)
        + e2 * e2 * e3 / wp.float64(16.0)
    )
    return s / wp.sqrt(a)


@wp.func
def carlson_rc1(e: wp.float64):
    """R_C(1, 1 + e) for e > -1 (the degenerate integral used inside R_J)."""
    if wp.abs(e) < wp.float64(1.0e-3):
        # 1 - e/3 + e^2/5 - ... (truncation below 1e-19); exact integer divisions, since Warp
        # writes a float literal such as wp.float64(1.0 / 3.0) with fewer than 17 digits
        c5 = wp.float64(-1.0) / wp.float64(11.0)
        c4 = wp.float64(1.0) / wp.float64(9.0) + e * c5
        c3 = wp.float64(-1.0) / wp.float64(7.0) + e * c4
        c2 = wp.float64(1.0) / wp.float64(5.0) + e * c3
        c1 = wp.float64(-1.0) / wp.float64(3.0) + e * c2
        return wp.float64(1.0) + e * c1
    if e > wp.float64(0.0):
        s = wp.sqrt(e)
        return wp.atan(s) / s
    s = wp.sqrt(-e)
    return wp.float64(0.5) * wp.log((wp.float64(1.0) + s) / (wp.float64(1.0) - s)) / s


@wp.func
def carlson_rj(x: wp.float64, y: wp.float64, z: wp.float64, p: wp.float64):
    """R_J(x, y, z, p) for x, y, z >= 0 (at most one zero) and p > 0."""
    a = (x + y + z + wp.float64(2.0) * p) / wp.float64(5.0)
    delta = (p - x) * (p - y) * (p - z)
    total = wp.float64(0.0)
    fac = wp.float64(1.0)  # 4^-m
    fac3 = wp.float64(1.0)  # 4^-3m
    for _ in range(CARLSON_STEPS):
        sx = wp.sqrt(x)
        sy = wp.sqrt(y)
        sz = wp.sqrt(z)
        sp = wp.sqrt(p)
        lam = sx * sy + sy * sz + sz * sx
        d = (sp + sx) * (sp + sy) * (sp + sz)
        total = total + fac * carlson_rc1(fac3 * delta / (d * d)) / d
        fac = wp.float64(0.25) * fac
        fac3 = wp.float64(0.015625) * fac3  # 4^-3
        x = wp.float64(0.25) * (x + lam)
        y = wp.float64(0.25) * (y + lam)
        z = wp.float64(0.25) * (z + lam)
        p = wp.float64(0.25) * (p + lam)
        a = wp.float64(0.25) * (a + lam)
    dx = (a - x) / a
    dy = (a - y) / a
    dz = (a - z) / a
    dp = -wp.float64(0.5) * (dx + dy + dz)
    e2 = dx * dy + dx * dz + dy * dz - wp.float64(3.0) * dp * dp
    e3 = dx * dy * dz + wp.float64(2.0) * e2 * dp + wp.float64(4.0) * dp * dp * dp
    e4 = (wp.float64(2.0) * dx * dy * dz + e2 * dp + wp.float64(3.0) * dp * dp * dp) * dp
    e5 = dx * dy * dz * dp * dp
    # DLMF 19.36.2
    s = (
        wp.float64(1.0)
        - wp.float64(3.0) * e2 / wp.float64(14.0)
        + e3 / wp.float64(6.0)
        + wp.float64(9.0) * e2 * e2 / wp.float64(88.0)
        - wp.float64(3.0) * e4 / wp.float64(22.0)
        - wp.float64(9.0) * e2 * e3 / wp.float64(52.0)
        + wp.float64(3.0) * e5 / wp.float64(26.0)
    )
    return fac * s / (a * wp.sqrt(a)) + wp.float64(6.0) * total


@wp.func
def pi_minus_f(s: wp.float64, c: wp.float64, d: wp.float64, n: wp.float64):
    """Pi(n; phi | m) - F(phi | m) for |phi| <= pi/2 from s = sin phi, c = cos phi, d = dn (n <= 0)."""
    rj = carlson_rj(c * c, d * d, wp.float64(1.0), wp.float64(1.0) - n * s * s)
    return n / wp.float64(3.0) * s * s * s * rj


@wp.func
def separatrix_pi_minus_f(u: wp.float64, n: wp.float64):
    """Pi - F on the separatrix (m = 1): [n u + r atan(r tanh u)] / (1 - n), r^2 = -n."""
    r = wp.sqrt(-n)
    return (n * u + r * wp.atan(r * wp.tanh(u))) / (wp.float64(1.0) - n)


@wp.func
def align_quat(h_body: wp.vec3d, pole: int):
    """Body -> aligned frame: Rx(beta) Rz(alpha) P_pole maps h/|h| to z (singular on the pole axis)."""
    v1 = h_body[(pole + 1) % 3]
    v2 = h_body[(pole + 2) % 3]
    v3 = h_body[pole]
    alpha = wp.atan2(v1, v2)
    beta = wp.atan2(wp.sqrt(v1 * v1 + v2 * v2), v3)
    half = wp.float64(0.5)
    # P_k: cyclic rotation taking e_k to z, e_{k+1} to x
    p = wp.quatd(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), wp.float64(1.0))
    if pole == 0:
        p = wp.quatd(-half, -half, -half, half)
    elif pole == 1:
        p = wp.quatd(half, half, half, half)
    return quat_axis(beta, 0) * quat_axis(alpha, 2) * p


@wp.func
def vec_with(v: wp.vec3d, i: int, x: wp.float64):
    """Copy of v with component i set to x."""
    out = v
    out[i] = x
    return out


# ---------------------------------------------------------------- the three cases
@wp.func
def _finish(q0: wp.quatd, q: wp.quatd, w: wp.vec3d):
    qn = wp.normalize(q)
    if wp.dot(qn, q0) < wp.float64(0.0):
        qn = -qn
    out = RotState()
    out.q = qn
    out.omega = w
    return out


@wp.func
def _axisymmetric(q: wp.quatd, w: wp.vec3d, inertia: wp.vec3d, dt: wp.float64):
    s = 2
    if inertia[1] == inertia[2]:
        s = 0
    elif inertia[0] == inertia[2]:
        s = 1
    i_t = inertia[(s + 1) % 3]
    lam = (i_t - inertia[s]) * w[s] / i_t
    h = wp.cw_mul(inertia, w)
    # precession about the fixed H at H / I_t, then the body spin about the symmetry axis
    q_new = q * quat_exp(h * (dt / i_t)) * quat_axis(lam * dt, s)
    w_new = wp.quat_rotate(quat_axis(-lam * dt, s), w)
    return _finish(q, q_new, w_new)


@wp.func
def _triaxial(q: wp.quatd, w: wp.vec3d, inertia: wp.vec3d, dt: wp.float64):
    # sort the axes: lo <= mid <= hi
    lo = 0
    hi = 0
    for i in range(1, 3):
        if inertia[i] < inertia[lo]:
            lo = i
        if inertia[i] >= inertia[hi]:
            hi = i
    mid = 3 - lo - hi
    i_mid = inertia[mid]
    # H^2 - 2T I_mid, from the two like-signed-difference terms
    delta = inertia[lo] * (inertia[lo] - i_mid) * w[lo] * w[lo]
    delta = delta + inertia[hi] * (inertia[hi] - i_mid) * w[hi] * w[hi]
    # family: circulation about the max axis (delta = H^2 - 2T I_mid >= 0) or the min axis
    e = hi
    c = lo
    if delta >= wp.float64(0.0):
        e = lo
        c = hi
    i1 = inertia[e]
    i2 = i_mid
    i3 = inertia[c]
    w1 = w[e]
    w2 = w[mid]
    w3 = w[c]
    d31 = i3 - i1
    d32 = i3 - i2
    d21 = i2 - i1
    p1 = i1 * d31 * w1 * w1 + i2 * d32 * w2 * w2  # 2T I3 - H^2
    p3 = i2 * d21 * w2 * w2 + i3 * d31 * w3 * w3  # H^2 - 2T I1
    one = wp.float64(1.0)
    zero = wp.float64(0.0)
    if p1 * d31 <= zero or p3 * d31 <= zero:
        # p1, p3 share the sign of d31; zero means the off-axis rates underflowed: a spin to rounding
        return _finish(q, q * quat_exp(w * dt), w)
    m = wp.clamp(d21 * p1 / (d32 * p3), zero, one)
    m1 = wp.clamp(d31 * delta / (d32 * p3), zero, one)
    if m1 > zero:
        m1 = wp.max(m1, wp.float64(M1_FLOOR))
    n = -i1 * p1 / (i3 * p3)
    amp1 = wp.sqrt(p1 / (i1 * d31))
    amp2 = wp.sqrt(p1 / (i2 * d32))
    amp3 = wp.sqrt(p3 / (i3 * d31))
    omega_p = wp.sqrt(d32 * p3 / (i1 * i2 * i3))
    sigma = wp.where(w3 >= zero, one, -one)
    s1 = wp.where(w1 >= zero, one, -one)
    parity = wp.where((mid - e + 3) % 3 == 1, one, -one)
    nu = s1 * parity * sigma * wp.sign(d32)
    # initial amplitude in [-pi/2, pi/2]
    sn0 = w2 / amp2
    cn0 = wp.abs(w1) / amp1
    nrm = wp.sqrt(sn0 * sn0 + cn0 * cn0)
    sn0 = sn0 / nrm
    cn0 = cn0 / nrm
    dn0 = wp.sqrt(m1 + m * cn0 * cn0)
    sn = zero
    cn = zero
    dn = zero
    dj = zero  # (Pi - F)(u) - (Pi - F)(u0)
    if m1 == zero:
        # separatrix: sech / tanh, aperiodic
        # sinh u0 = sn0 / cn0 (finite: cn0 > 0 off the equilibrium, where atanh(sn0) may round to inf)
        x = sn0 / cn0
        u0 = wp.sign(x) * wp.log(wp.abs(x) + wp.sqrt(x * x + one))
        u = u0 + nu * omega_p * dt
        ex = wp.exp(-wp.abs(u))
        sn = wp.tanh(u)
        cn = wp.float64(2.0) * ex / (one + ex * ex)
        dn = cn
        dj = separatrix_pi_minus_f(u, n) - separatrix_pi_minus_f(u0, n)
    else:
        kk = carlson_rf(zero, m1, one)
        jc = pi_minus_f(one, zero, wp.sqrt(m1), n)
        u0 = sn0 * carlson_rf(cn0 * cn0, dn0 * dn0, one)
        u = u0 + nu * omega_p * dt
        # reduce by the half period 2K: sn, cn flip sign, Pi - F gains 2 (Pi_c - K)
        half = wp.floor((u + kk) / (wp.float64(2.0) * kk))
        ur = u - wp.float64(2.0) * kk * half
        f = jacobi_sn_cn_dn(ur, m1)
        flip = one - wp.float64(2.0) * (half - wp.float64(2.0) * wp.floor(wp.float64(0.5) * half))
        sn = flip * f[0]
        cn = flip * f[1]
        dn = f[2]
        j0 = pi_minus_f(sn0, cn0, dn0, n)
        dj = wp.float64(2.0) * half * jc + pi_minus_f(f[0], f[1], f[2], n) - j0
    w_new = vec_with(vec_with(vec_with(w, e, s1 * amp1 * cn), mid, amp2 * sn), c, sigma * amp3 * dn)
    h0 = wp.cw_mul(inertia, w)
    h_norm = wp.length(h0)
    psi = h_norm * dt / i3 + h_norm * (one / i3 - one / i1) * nu / omega_p * dj
    a0 = align_quat(h0, e)
    a1 = align_quat(wp.cw_mul(inertia, w_new), e)
    q_new = q * wp.quat_inverse(a0) * quat_axis(psi, 2) * a1
    return _finish(q, q_new, w_new)


@wp.func
def torque_free_step(q: wp.quatd, w: wp.vec3d, inertia: wp.vec3d, dt: wp.float64):
    """Exact torque-free motion over dt [s]: q_body_to_frame (x, y, z, w), w body rates [rad/s],
    inertia principal moments about the body axes [kg m^2] (any order). Returns a RotState."""
    zero = wp.float64(0.0)
    nonzero = 0
    for i in range(3):
        if w[i] != zero:
            nonzero += 1
    if nonzero <= 1:
        # principal-axis spin (or rest): w is constant
        return _finish(q, q * quat_exp(w * dt), w)
    if inertia[0] == inertia[1] or inertia[1] == inertia[2] or inertia[0] == inertia[2]:
        return _axisymmetric(q, w, inertia, dt)
    return _triaxial(q, w, inertia, dt)


@wp.kernel
def torque_free_kernel(
    # model
    inertia: wp.array(dtype=wp.vec3d),
    # state in
    q_in: wp.array(dtype=wp.quatd),
    omega_in: wp.array(dtype=wp.vec3d),
    # params
    dt: wp.float64,
    # state out
    q_out: wp.array(dtype=wp.quatd),
    omega_out: wp.array(dtype=wp.vec3d),
):
    """Advance every body by dt [s] of torque-free rotation (q_out/omega_out may alias q_in/omega_in)."""
    tid = wp.tid()
    s = torque_free_step(q_in[tid], omega_in[tid], inertia[tid], dt)
    q_out[tid] = s.q
    omega_out[tid] = s.omega
