"""Gravity fields on the device: point mass, zonal J_n, full spherical harmonics (Pines), uniform.

Everything is float64 and pole-safe: the harmonic sums use u = z/r and (s + i t)^m with s = x/r,
t = y/r (Pines 1973), so no 1/cos(latitude) appears anywhere.

Harmonics (kind GRAVITY_HARMONICS), with N = degree, M = order, q = R/r, fully normalised Abar_nm(u)
(the derived Legendre functions d^m P_n/du^m times the geodesy normalisation N_nm):
    a1 = sum m Abar_nm (C r_{m-1} + S i_{m-1}),      a2 = sum m Abar_nm (S r_{m-1} - C i_{m-1}),
    a3 = sum f3_nm Abar_{n,m+1} (C r_m + S i_m),     a4 = sum f4_nm Abar_{n+1,m+1} (C r_m + S i_m),
    acc = mu / r^2 * [(a1, a2, a3) - a4 (s, t, u)]  (each sum weighted by q^n), r_m + i i_m = (s + i t)^m,
with f3_nm = N_nm / N_{n,m+1} and f4_nm = N_nm / N_{n+1,m+1} (Pines 1973, AIAA J. 11(11) 1508-1511,
eqs. for a1..a4; normalised as in Lundberg & Schutz 1988, J. Guid. Control Dyn. 11(1) 31-38).
Each column k of Abar (one order) feeds the m = k terms of a1, a2 and the m = k - 1 terms of a3, a4,
so one scalar recurrence per column suffices: loop over k = 1..M+1, inner recurrence in degree j with
the previous two values. The host packs, per (k, j) in loop order, 8 float64 (HARM_STRIDE):
    [0] alpha_jk (j > k) or the diagonal Abar_kk (j == k)   [1] beta_jk
    [2] k Cbar_jk   [3] k Sbar_jk                (0 where k > M or j > N)
    [4] f3 Cbar_{j,k-1}   [5] f3 Sbar_{j,k-1}    (0 where j > N)
    [6] f4 Cbar_{j-1,k-1} [7] f4 Sbar_{j-1,k-1}
for j = k..N+1, with Abar_jk = alpha_jk u Abar_{j-1,k} - beta_jk Abar_{j-2,k}.

Zonal (kind GRAVITY_ZONAL), unnormalised J_n = -C_n0 sqrt(2n+1), P'_n = dP_n/du:
    acc = mu / r^2 * [ -rhat + sum_n J_n q^n (rhat P'_{n+1}(u) - zhat P'_n(u)) ],
    (j - 1) P'_j = (2j - 1) u P'_{j-1} - j P'_{j-2};
the host packs per j = 2..N+1 four float64 (ZONAL_STRIDE): (2j-1)/(j-1), j/(j-1), J_j, J_{j-1}
(J_1 = J_{N+1} = 0).
"""

import warp as wp

from . import ids
from .inlining import OUT_OF_LINE

wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile

GRAVITY_POINT = wp.constant(ids.GRAVITY_POINT)
GRAVITY_ZONAL = wp.constant(ids.GRAVITY_ZONAL)
GRAVITY_HARMONICS = wp.constant(ids.GRAVITY_HARMONICS)
GRAVITY_UNIFORM = wp.constant(ids.GRAVITY_UNIFORM)

HARM_STRIDE = wp.constant(ids.HARM_STRIDE)
ZONAL_STRIDE = wp.constant(ids.ZONAL_STRIDE)


@wp.struct
class GravityField:
    kind: int
    """One of GRAVITY_POINT, GRAVITY_ZONAL, GRAVITY_HARMONICS, GRAVITY_UNIFORM."""
    mu: wp.float64
    """GM of the model [m^3/s^2]."""
    radius: wp.float64
    """Reference radius of the coefficients [m]."""
    degree: int
    """Highest degree N used."""
    order: int
    """Highest order M used (0 for zonal/symmetric)."""
    uniform_acc_ecf: wp.vec3d
    """Acceleration of the uniform field in ECF [m/s^2] (kind GRAVITY_UNIFORM only)."""
    table: wp.array(dtype=wp.float64)
    """Packed recursion factors and coefficients in loop order, layout per kind (module docstring)."""


@wp.func
def _acc_point(mu: wp.float64, r_ecf: wp.vec3d):
    inv_r = wp.float64(1.0) / wp.sqrt(wp.dot(r_ecf, r_ecf))
    return r_ecf * (-mu * inv_r * inv_r * inv_r)


@wp.func
def _acc_zonal(field: GravityField, r_ecf: wp.vec3d):
    inv_r = wp.float64(1.0) / wp.sqrt(wp.dot(r_ecf, r_ecf))
    rhat = r_ecf * inv_r
    q = field.radius * inv_r
    uq = rhat[2] * q
    q2 = q * q
    # e_j = q^(j-1) P'_j(u): e_0 = 0, e_1 = 1
    e1 = wp.float64(1.0)
    e2 = wp.float64(0.0)
    sum_z = wp.float64(0.0)  # sum J_n q^(n-1) P'_n
    sum_r = wp.float64(0.0)  # sum J_n q^n P'_(n+1)
    idx = int(0)
    for _j in range(2, field.degree + 2):
        e = field.table[idx] * uq * e1 - field.table[idx + 1] * q2 * e2
        sum_z += field.table[idx + 2] * e
        sum_r += field.table[idx + 3] * e
        e2 = e1
        e1 = e
        idx += ZONAL_STRIDE
    mu_r2 = field.mu * inv_r * inv_r
    return mu_r2 * ((sum_r - wp.float64(1.0)) * rhat - wp.vec3d(wp.float64(0.0), wp.float64(0.0), q * sum_z))


@wp.func
def _acc_j2(mu: wp.float64, radius: wp.float64, j2: wp.float64, r_ecf: wp.vec3d):
    """Point mass + J2 in closed form (the degree-2 zonal field without the recurrence's table reads):
    a = -mu/r^3 [x (1 - f), y (1 - f), z (1 - f + 2c)], c = 3/2 J2 (R/r)^2, f = c (5 z^2/r^2 - 1)."""
    inv_r2 = wp.float64(1.0) / wp.dot(r_ecf, r_ecf)
    k = mu * inv_r2 * wp.sqrt(inv_r2)
    c = wp.float64(1.5) * j2 * radius * radius * inv_r2
    f = c * (wp.float64(5.0) * r_ecf[2] * r_ecf[2] * inv_r2 - wp.float64(1.0))
    kxy = k * (f - wp.float64(1.0))
    kz = kxy - wp.float64(2.0) * k * c
    return wp.vec3d(kxy * r_ecf[0], kxy * r_ecf[1], kz * r_ecf[2])


@wp.func
def gravity_acc_axisymmetric(field: GravityField, r: wp.vec3d) -> wp.vec3d:
    """Acceleration [m/s^2] of a field symmetric about the Earth's axis (kind GRAVITY_POINT or GRAVITY_ZONAL)
    at ``r`` [m] in ECI or ECF alike: the field commutes with any turn about z, so no Earth angle is
    needed (the simple Earth model only: with the IERS Earth the ECI z axis is not the ITRF pole, and a
    zonal field in ECI goes through ``gravity_acc_ecf`` of the turned position). J2 alone takes the closed
    form (``_acc_j2``); J2..Jn the recurrence."""
    if field.kind == GRAVITY_ZONAL:
        if field.degree == 2:
            return _acc_j2(field.mu, field.radius, field.table[2], r)  # row j = 2 holds J_2 at [2]
        return _acc_zonal(field, r)
    return _acc_point(field.mu, r)


@wp.func(**OUT_OF_LINE)  # heavy, optional: kernels/inlining.py
def _acc_harmonics(field: GravityField, r_ecf: wp.vec3d):
    inv_r = wp.float64(1.0) / wp.sqrt(wp.dot(r_ecf, r_ecf))
    s = r_ecf[0] * inv_r
    t = r_ecf[1] * inv_r
    u = r_ecf[2] * inv_r
    q = field.radius * inv_r
    uq = u * q
    q2 = q * q
    a1 = wp.float64(0.0)
    a2 = wp.float64(0.0)
    a3 = wp.float64(0.0)
    a4 = wp.float64(0.0)
    re = wp.float64(1.0)  # r_(k-1) + i i_(k-1) = (s + i t)^(k-1)
    im = wp.float64(0.0)
    qk = wp.float64(1.0)  # q^(k-1): column values carry q^(j-1), the common 1/q leaves the loop
    idx = int(0)
    tab = field.table
    for k in range(1, field.order + 2):
        p2 = wp.float64(0.0)
        p1 = tab[idx] * qk
        s_c = p1 * tab[idx + 2]
        s_s = p1 * tab[idx + 3]
        s3_c = p1 * tab[idx + 4]
        s3_s = p1 * tab[idx + 5]
        s4_c = p1 * tab[idx + 6]
        s4_s = p1 * tab[idx + 7]
        idx += HARM_STRIDE
        for _j in range(k + 1, field.degree + 2):
            p = tab[idx] * uq * p1 - tab[idx + 1] * q2 * p2
            s_c += p * tab[idx + 2]
            s_s += p * tab[idx + 3]
            s3_c += p * tab[idx + 4]
            s3_s += p * tab[idx + 5]
            s4_c += p * tab[idx + 6]
            s4_s += p * tab[idx + 7]
            p2 = p1
            p1 = p
            idx += HARM_STRIDE
        a1 += re * s_c + im * s_s
        a2 += re * s_s - im * s_c
        a3 += re * s3_c + im * s3_s
        a4 += re * s4_c + im * s4_s
        re_next = re * s - im * t
        im = re * t + im * s
        re = re_next
        qk = qk * q
    mu_r2 = field.mu * inv_r * inv_r
    return mu_r2 * (wp.vec3d(q * a1, q * a2, q * a3) - a4 * wp.vec3d(s, t, u))


@wp.func
def gravity_acc_ecf(field: GravityField, r_ecf: wp.vec3d) -> wp.vec3d:
    """Gravitational acceleration [m/s^2] in ECF at ``r_ecf`` [m] (ECF, from the Earth's centre)."""
    if field.kind == GRAVITY_HARMONICS:
        return _acc_harmonics(field, r_ecf)
    if field.kind == GRAVITY_ZONAL:
        return _acc_zonal(field, r_ecf)
    if field.kind == GRAVITY_UNIFORM:
        return field.uniform_acc_ecf
    return _acc_point(field.mu, r_ecf)


@wp.func
def gravity_gradient_torque_body(field: GravityField, r_body: wp.vec3d, inertia: wp.vec3d) -> wp.vec3d:
    """Gravity-gradient torque [N m] in body axes: 3 mu / r^5 (r_b x I r_b); zero for the uniform field.

    ``r_body``: Earth centre -> centre of mass in body axes [m]; ``inertia``: principal inertias [kg m^2].
    """
    if field.kind == GRAVITY_UNIFORM:
        return wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    r2 = wp.dot(r_body, r_body)
    inv_r = wp.float64(1.0) / wp.sqrt(r2)
    inv_r2 = inv_r * inv_r
    i_r = wp.cw_mul(inertia, r_body)
    return wp.cross(r_body, i_r) * (wp.float64(3.0) * field.mu * inv_r2 * inv_r2 * inv_r)


@wp.kernel
def gravity_acc_kernel(
    # state in
    r_ecf: wp.array(dtype=wp.vec3d),
    # params
    field: GravityField,
    # out
    acc_ecf_out: wp.array(dtype=wp.vec3d),
):
    i = wp.tid()
    acc_ecf_out[i] = gravity_acc_ecf(field, r_ecf[i])


@wp.kernel
def gravity_torque_kernel(
    # model
    inertia: wp.array(dtype=wp.vec3d),
    # state in
    r_body: wp.array(dtype=wp.vec3d),
    # params
    field: GravityField,
    # out
    torque_body_out: wp.array(dtype=wp.vec3d),
):
    i = wp.tid()
    torque_body_out[i] = gravity_gradient_torque_body(field, r_body[i], inertia[i])
