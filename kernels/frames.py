"""Frame and Earth-shape helpers shared by the kernels (one home for each formula).

- ``rotate_z(theta, x)``: Rz(theta) x, ECF -> ECI components for theta the Earth rotation angle
  (``rotate_z(-theta, x)`` goes back).
- ``surface_radius(x, a, f)``: the spheroid radius a (1 - f sin^2 phi) under the direction of x.
- ``EarthRotation`` (the run's Earth rotation model, held by ``DynParams.earth``) and ``earth_at(e, t)``,
  its orientation at t as an ``EarthAt``; every kernel site turns vectors and reads the Earth's angular
  velocity through ``eci_to_ecf`` / ``ecf_to_eci`` / ``sim_to_ecf`` / ``ecf_to_sim`` / ``omega_sim`` of it.

Two models (``EarthRotation.kind``):

- ``EARTH_SIMPLE``: ECF = Rz(-theta) ECI with theta = theta_epoch + omega t (a "true of date" frame frozen
  at the epoch), omega_E = (0, 0, omega) in both frames: the formulas the kernels always had, bit for bit.
- ``EARTH_IERS``: ECI = GCRF, ECF = ITRF: r_itrf = W R3(theta) C r_gcrf (IERS 2010 ch. 5), C the
  GCRF -> CIRS bias-precession-nutation (IAU 2006/2000A, CIO locator, dX dY), W the TIRS -> ITRF polar
  motion, theta the Earth rotation angle of UT1. C and W are tabulated as unit quaternions on nodes
  t0 + k dt with their angular velocities and interpolated C^2 (cubic Hermite rotation vectors whose node
  rates are those of a cubic spline); theta = theta_epoch + omega t + dtheta(t), dtheta (UT1 - TAI drift,
  LOD) a cubic spline too. The angular velocity of ITRF w.r.t. GCRF is exact for that interpolated
  rotation, and it and its derivative are continuous:
  Omega_itrf = omega_W + W u, u = theta' z + R3(theta) omega_C, and its derivative (the Euler term of
  the ECF equations) Omega_dot = omega_W' - omega_W x W u + W (theta'' z - theta' z x R3 omega_C +
  R3 omega_C'). Host twin: avid_warp/earth_orientation.py ``IersEarth.orientation``.
"""

import warp as wp

from . import ids
from .inlining import OUT_OF_LINE

wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile

EARTH_SIMPLE = wp.constant(0)
EARTH_IERS = wp.constant(1)
EARTH_KINDS = ("simple", "iers")
"""Names of the Earth rotation models; the index is ``EarthRotation.kind``."""
EARTH_ALL = wp.constant(0)  # earth_part: every field
EARTH_SPIN = wp.constant(1)  # theta, omega_ecf, omega_dot_ecf
EARTH_TURN = wp.constant(2)  # theta, m

_FRAME_ECI = wp.constant(ids.FRAME_ECI)


@wp.func
def rotate_z(theta: wp.float64, x: wp.vec3d) -> wp.vec3d:
    """Rz(theta) x: ECF -> ECI components for theta the Earth rotation angle."""
    c = wp.cos(theta)
    s = wp.sin(theta)
    return wp.vec3d(c * x[0] - s * x[1], s * x[0] + c * x[1], x[2])


@wp.func
def surface_radius(x: wp.vec3d, radius_equator: wp.float64, flattening: wp.float64) -> wp.float64:
    """Spheroid radius [m] under the direction of x, a (1 - f sin^2 phi) (geocentric latitude phi;
    within 30 m of the ellipsoid: enough for a re-entry threshold or a surface check, and
    frame-independent since only z matters)."""
    s = x[2] / wp.length(x)
    return radius_equator * (wp.float64(1.0) - flattening * s * s)


@wp.struct
class EarthRotation:
    """The Earth rotation model of a run (``DynParams.earth``); the tables are used by kind EARTH_IERS only.

    Between nodes k and k + 1 (s in [0, 1]) C = exp(rho(s)) C_k with rho the cubic Hermite from 0 to
    ``c_step[k]`` whose slopes are -``c_rate`` at the nodes (so C, its angular velocity and that of ITRF
    are continuous: no velocity jumps in the ECF equations); W the same; dtheta the cubic Hermite of its
    node values and rates."""

    kind: int  # EARTH_SIMPLE or EARTH_IERS
    omega: wp.float64  # rotation rate [rad/s] (simple: about z; IERS: nominal ERA rate)
    theta_epoch: wp.float64  # Earth rotation angle at t = 0 [rad]
    t0: wp.float64  # time of node 0 [s since the epoch]
    dt: wp.float64  # node step [s]
    n: int  # number of nodes (>= 2 for EARTH_IERS)
    c_node: wp.array(dtype=wp.quatd)  # GCRF -> CIRS rotation C at the nodes (r_cirs = rotate(c, r_gcrf)), (n,)
    c_step: wp.array(dtype=wp.vec3d)  # rotation vector of C_k+1 C_k^T [rad], (n - 1,)
    c_rate: wp.array(dtype=wp.vec3d)  # angular velocity of C at the nodes, CIRS axes [rad/s], (n,)
    w_node: wp.array(dtype=wp.quatd)  # TIRS -> ITRF polar motion W at the nodes, (n,)
    w_step: wp.array(dtype=wp.vec3d)  # rotation vector of W_k+1 W_k^T [rad], (n - 1,)
    w_rate: wp.array(dtype=wp.vec3d)  # angular velocity of W at the nodes, ITRF axes [rad/s], (n,)
    dtheta_node: wp.array(dtype=wp.float64)  # theta - (theta_epoch + omega t) at the nodes [rad], (n,)
    dtheta_rate: wp.array(dtype=wp.float64)  # its rate at the nodes [rad/s], (n,)
    half_node: wp.array(dtype=wp.vec2d)  # (sin, cos) of -theta_k / 2 at the nodes (theta_k: theta at node k), (n,)


@wp.struct
class EarthAt:
    """The Earth's orientation at one instant (``earth_at``)."""

    kind: int  # EARTH_SIMPLE or EARTH_IERS
    theta: wp.float64  # Earth rotation angle [rad] (simple: ECF -> ECI is Rz(theta); IERS: the ERA)
    m: wp.quatd  # IERS: GCRF -> ITRF, r_itrf = quat_rotate(m, r_gcrf)
    omega_ecf: wp.vec3d  # angular velocity of ECF w.r.t. ECI, ECF components [rad/s]
    omega_eci: wp.vec3d  # the same vector in ECI components [rad/s]
    omega_dot_ecf: wp.vec3d  # its time derivative, ECF components [rad/s^2] (zero for the simple model)


@wp.func
def _hermite_basis(s: wp.float64, h: wp.float64):
    """Weights of (p0, m0, p1, m1) in the cubic Hermite on [0, 1] (values p0, p1, slopes m0, m1 per second,
    step h [s]) for its value, d/dt and d2/dt2: three vec4d, computed once for every table column."""
    s2 = s * s
    s3 = s2 * s
    one = wp.float64(1.0)
    two = wp.float64(2.0)
    three = wp.float64(3.0)
    six = wp.float64(6.0)
    inv = one / h
    a = six * (s2 - s) * inv
    b = (wp.float64(12.0) * s - six) * inv * inv
    val = wp.vec4d(two * s3 - three * s2 + one, (s3 - two * s2 + s) * h, three * s2 - two * s3, (s3 - s2) * h)
    d1 = wp.vec4d(a, three * s2 - wp.float64(4.0) * s + one, -a, three * s2 - two * s)
    d2 = wp.vec4d(b, (six * s - wp.float64(4.0)) * inv, -b, (six * s - two) * inv)
    return val, d1, d2


@wp.func
def _combine(wt: wp.vec4d, p0: wp.float64, m0: wp.float64, p1: wp.float64, m1: wp.float64) -> wp.float64:
    return wt[0] * p0 + wt[1] * m0 + wt[2] * p1 + wt[3] * m1


@wp.func
def _turn_vec(wt: wp.vec4d, step: wp.vec3d, rate0: wp.vec3d, rate1: wp.vec3d) -> wp.vec3d:
    """The Hermite (weights ``wt``) from 0 to ``step`` with slopes -rate0, -rate1 (a slow rotation vector)."""
    return wt[2] * step - wt[1] * rate0 - wt[3] * rate1


@wp.func
def _sin_cos_small(b: wp.float64):
    """(sin b, cos b) by their Taylor series for |b| <= 0.14 (node_step <= 3600 s): error < 1e-21."""
    b2 = b * b
    one = wp.float64(1.0)
    sb = b * (one - b2 / wp.float64(6.0) * (one - b2 / wp.float64(20.0) * (one - b2 / wp.float64(42.0) * (
        one - b2 / wp.float64(72.0) * (one - b2 / wp.float64(110.0))))))
    cb = one - b2 / wp.float64(2.0) * (one - b2 / wp.float64(12.0) * (one - b2 / wp.float64(30.0) * (
        one - b2 / wp.float64(56.0) * (one - b2 / wp.float64(90.0) * (one - b2 / wp.float64(132.0))))))
    return sb, cb


@wp.func
def _small_turn(rho: wp.vec3d, node: wp.quatd) -> wp.quatd:
    """exp(rho) node for a rotation vector |rho| << 1 [rad] (not normalised: |q| - 1 = |rho|^2 / 8, ~1e-17)."""
    half = wp.float64(0.5)
    return wp.quatd(half * rho[0], half * rho[1], half * rho[2], wp.float64(1.0)) * node


@wp.func(**OUT_OF_LINE)  # heavy, optional: kernels/inlining.py
def _earth_iers(e: EarthRotation, t: wp.float64, part: int) -> EarthAt:
    """IERS orientation at t (see ``earth_at``), the fields of ``part`` (EARTH_ALL, EARTH_SPIN, EARTH_TURN)."""
    out = EarthAt()
    out.kind = e.kind
    x = (t - e.t0) / e.dt
    k = wp.clamp(int(wp.floor(x)), 0, e.n - 2)
    s = wp.clamp(x - wp.float64(k), wp.float64(0.0), wp.float64(1.0))
    wv, w1, w2 = _hermite_basis(s, e.dt)
    c_step = e.c_step[k]
    c_r0 = e.c_rate[k]
    c_r1 = e.c_rate[k + 1]
    w_step = e.w_step[k]
    w_r0 = e.w_rate[k]
    w_r1 = e.w_rate[k + 1]
    d0 = e.dtheta_node[k]
    d1 = e.dtheta_node[k + 1]
    r0 = e.dtheta_rate[k]
    r1 = e.dtheta_rate[k + 1]
    w = _small_turn(_turn_vec(wv, w_step, w_r0, w_r1), e.w_node[k])
    theta = e.theta_epoch + e.omega * t + _combine(wv, d0, r0, d1, r1)
    # R3(theta) turns the frame: the active rotation Rz(-theta), quaternion (0, 0, sin(-theta/2), cos(-theta/2)),
    # from the node's half angle and the small one since the node (no sin/cos call)
    sb, cb = _sin_cos_small(wp.float64(-0.5) * (e.omega * (t - (e.t0 + wp.float64(k) * e.dt))
                                                + _combine(wv, wp.float64(0.0), r0, d1 - d0, r1)))
    hk = e.half_node[k]
    rz = wp.quatd(wp.float64(0.0), wp.float64(0.0), hk[0] * cb + hk[1] * sb, hk[1] * cb - hk[0] * sb)
    out.theta = theta
    if part != EARTH_TURN:
        theta_dot = e.omega + _combine(w1, d0, r0, d1, r1)
        z = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(1.0))
        om_w = -_turn_vec(w1, w_step, w_r0, w_r1)
        rc = wp.quat_rotate(rz, -_turn_vec(w1, c_step, c_r0, c_r1))  # omega_C in TIRS axes
        wu = wp.quat_rotate(w, theta_dot * z + rc)
        out.omega_ecf = om_w + wu
        u_dot = _combine(w2, d0, r0, d1, r1) * z - theta_dot * wp.cross(z, rc) \
            - wp.quat_rotate(rz, _turn_vec(w2, c_step, c_r0, c_r1))
        out.omega_dot_ecf = -_turn_vec(w2, w_step, w_r0, w_r1) - wp.cross(om_w, wu) + wp.quat_rotate(w, u_dot)
    if part != EARTH_SPIN:
        out.m = wp.normalize(w * (rz * _small_turn(_turn_vec(wv, c_step, c_r0, c_r1), e.c_node[k])))
        if part == EARTH_ALL:
            out.omega_eci = wp.quat_rotate_inv(out.m, out.omega_ecf)
    return out


@wp.func
def earth_at(e: EarthRotation, t: wp.float64) -> EarthAt:
    """Orientation of the Earth at t [s since the epoch]. IERS: t is clamped to the table (the host
    covers every launch's span first: ``IersEarth.cover``)."""
    return earth_part(e, t, EARTH_ALL)


@wp.func
def earth_part(e: EarthRotation, t: wp.float64, part: int) -> EarthAt:
    """``earth_at`` limited, for the IERS model, to what a caller reads (the simple model sets everything,
    at no cost): EARTH_ALL; EARTH_SPIN theta, omega_ecf, omega_dot_ecf (ECF equations of gravity, drag,
    tables; m and omega_eci unset); EARTH_TURN theta and m (ECI gravity; the rates unset)."""
    if e.kind != EARTH_IERS:
        out = EarthAt()
        out.kind = e.kind
        out.theta = e.theta_epoch + e.omega * t
        out.omega_ecf = wp.vec3d(wp.float64(0.0), wp.float64(0.0), e.omega)
        out.omega_eci = out.omega_ecf
        return out
    return _earth_iers(e, t, part)


@wp.func
def earth_simple(theta: wp.float64, omega: wp.float64) -> EarthAt:
    """The simple model's orientation at Earth angle theta [rad], rate omega [rad/s] about z."""
    out = EarthAt()
    out.kind = EARTH_SIMPLE
    out.theta = theta
    out.omega_ecf = wp.vec3d(wp.float64(0.0), wp.float64(0.0), omega)
    out.omega_eci = out.omega_ecf
    return out


@wp.func
def eci_to_ecf(a: EarthAt, x: wp.vec3d) -> wp.vec3d:
    """ECI components of a vector -> ECF components (simple: Rz(-theta) x)."""
    if a.kind != EARTH_IERS:
        return rotate_z(-a.theta, x)
    return wp.quat_rotate(a.m, x)


@wp.func
def ecf_to_eci(a: EarthAt, x: wp.vec3d) -> wp.vec3d:
    """ECF components of a vector -> ECI components (simple: Rz(theta) x)."""
    if a.kind != EARTH_IERS:
        return rotate_z(a.theta, x)
    return wp.quat_rotate_inv(a.m, x)


@wp.func
def sim_to_ecf(a: EarthAt, frame: int, x: wp.vec3d) -> wp.vec3d:
    """Simulation-frame components (ids.FRAME_ECI or FRAME_ECF) of a vector -> ECF components."""
    if frame == _FRAME_ECI:
        return eci_to_ecf(a, x)
    return x


@wp.func
def ecf_to_sim(a: EarthAt, frame: int, x: wp.vec3d) -> wp.vec3d:
    """ECF components of a vector -> simulation-frame components."""
    if frame == _FRAME_ECI:
        return ecf_to_eci(a, x)
    return x


@wp.func
def eci_to_sim(a: EarthAt, frame: int, x: wp.vec3d) -> wp.vec3d:
    """ECI components of a vector -> simulation-frame components."""
    if frame == _FRAME_ECI:
        return x
    return eci_to_ecf(a, x)


@wp.func
def omega_sim(a: EarthAt, frame: int) -> wp.vec3d:
    """Angular velocity of the Earth (ECF w.r.t. ECI) in simulation-frame components [rad/s]."""
    if frame == _FRAME_ECI:
        return a.omega_eci
    return a.omega_ecf


@wp.func
def earth_turn_ecf(e: EarthRotation, t: wp.float64, dt: wp.float64) -> wp.quatd:
    """Turn of ECF w.r.t. ECI over [t, t + dt], as the quaternion mapping body->ECF(t) onto body->ECF(t + dt)
    (simple: the turn -omega dt about z; IERS: -|Omega| dt about Omega_itrf at t + dt/2, whose change over a
    step, ~1e-16 rad/s^2 x dt, is neglected)."""
    if e.kind != EARTH_IERS:
        s = wp.sin(wp.float64(0.5) * (-e.omega * dt))
        c = wp.cos(wp.float64(0.5) * (-e.omega * dt))
        return wp.quatd(wp.float64(0.0), wp.float64(0.0), s, c)
    om = earth_part(e, t + wp.float64(0.5) * dt, EARTH_SPIN).omega_ecf
    rate = wp.length(om)
    half = wp.float64(-0.5) * rate * dt
    axis = om / rate
    sh = wp.sin(half)
    return wp.quatd(axis[0] * sh, axis[1] * sh, axis[2] * sh, wp.cos(half))


@wp.kernel
def earth_at_kernel(
    # params
    e: EarthRotation,
    # state in
    t: wp.array(dtype=wp.float64),
    # outputs
    theta_out: wp.array(dtype=wp.float64),
    m_out: wp.array(dtype=wp.quatd),
    omega_ecf_out: wp.array(dtype=wp.vec3d),
    omega_eci_out: wp.array(dtype=wp.vec3d),
    omega_dot_out: wp.array(dtype=wp.vec3d),
):
    """``earth_at`` at each t[i] (host twin checks and tests)."""
    i = wp.tid()
    a = earth_at(e, t[i])
    theta_out[i] = a.theta
    m_out[i] = a.m
    omega_ecf_out[i] = a.omega_ecf
    omega_eci_out[i] = a.omega_eci
    omega_dot_out[i] = a.omega_dot_ecf
