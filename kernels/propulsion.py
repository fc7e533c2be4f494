"""Thrust, impulsive manoeuvres and propellant mass on the device, float64, one object per thread.

``Propulsion`` holds every burn of a simulation (host layout: avid_warp/propulsion/plan.py) and the
per-object burn list (contiguous, in time order, not overlapping), the time at which the population's
mass and inertia are valid for the burns (``obj_sync_t``), the dry mass and inertia model and the
start time of the current integration segment (``obj_seg_t``, written by the integrators).

- A **finite burn** acts over [t0, t1): thrust [N] or acceleration [m/s^2] from its profile, linear
  between nodes, in a direction of the body axes or of a frame (inertial = ECI, RTN, VNB from the
  object's inertial r and v), applied at a point of the body (torque point x F).
- An **impulsive burn** adds its delta-v at t0 (the state just after t0; at t0 itself an output shows
  the state before it).
- **Mass** is a function of time, not a state: a thrust profile's rate is its mass flow [kg/s]
  (T / (g0 Isp), or given), used as m -= integral; an acceleration profile's rate is a / (g0 Isp) [1/s]
  and an impulse's dv / (g0 Isp), used by the rocket equation m *= exp(-integral). ``mass_at`` walks the object's burns from (obj_sync_t, mass)
  to the time asked, so the integrators never integrate it (exact, and a retaken interval is
  consistent). Inertia: dry + propellant, linear in the propellant mass; the centre of mass does not
  move (ignored) and the variable-mass terms of Euler's equations (jet damping, dI/dt omega) are left
  out.
- The integrators land a step on every burn's start, end, profile node and impulse (``next_break``)
  and take the phase of a step from its start (``obj_seg_t``): a burn is on in a step that starts in
  [t0, t1), so the stage at a step's end never sees the next phase.
"""

import warp as wp

from . import ids
from .frames import EarthAt, ecf_to_eci, eci_to_ecf
from .inlining import OUT_OF_LINE

wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile

BURN_THRUST = wp.constant(ids.BURN_THRUST)
BURN_ACCELERATION = wp.constant(ids.BURN_ACCELERATION)
BURN_IMPULSE = wp.constant(ids.BURN_IMPULSE)
BURN_FRAME_BODY = wp.constant(ids.BURN_FRAME_BODY)
BURN_FRAME_INERTIAL = wp.constant(ids.BURN_FRAME_INERTIAL)
BURN_FRAME_RTN = wp.constant(ids.BURN_FRAME_RTN)
FRAME_ECI = wp.constant(ids.FRAME_ECI)
NO_BREAK = wp.constant(wp.float64(1.0e300))


@wp.struct
class Propulsion:
    burn_kind: wp.array(dtype=wp.int32)
    """BURN_THRUST, BURN_ACCELERATION or BURN_IMPULSE, shape (burns,)."""
    burn_t0: wp.array(dtype=wp.float64)
    """Start (impulse: its time) [s]."""
    burn_t1: wp.array(dtype=wp.float64)
    """End [s] (impulse: t0)."""
    burn_frame: wp.array(dtype=wp.int32)
    """BURN_FRAME_* of burn_vector."""
    burn_vector: wp.array(dtype=wp.vec3d)
    """Finite: unit thrust direction; impulse: delta-v [m/s]; components in burn_frame."""
    burn_point_body: wp.array(dtype=wp.vec3d)
    """Thrust point relative to the centre of mass, body axes [m]."""
    burn_exhaust: wp.array(dtype=wp.float64)
    """Effective exhaust speed g0 Isp [m/s] (impulses)."""
    burn_node_first: wp.array(dtype=wp.int32)
    """First profile node of each burn in node_t (finite burns)."""
    burn_node_count: wp.array(dtype=wp.int32)
    node_t: wp.array(dtype=wp.float64)
    """Profile node times from the burn start [s], increasing from 0."""
    node_value: wp.array(dtype=wp.float64)
    """Thrust [N] or acceleration [m/s^2] at each node."""
    node_rate: wp.array(dtype=wp.float64)
    """Thrust: mass flow [kg/s]; acceleration: a / (g0 Isp) [1/s]; linear between nodes."""
    node_cum: wp.array(dtype=wp.float64)
    """Integral of node_rate since the burn start: propellant [kg], or ln(m0 / m) [-]."""
    obj_first: wp.array(dtype=wp.int32)
    """First burn of each object (rows of the launch)."""
    obj_count: wp.array(dtype=wp.int32)
    """Burns of each object (0: none)."""
    obj_sync_t: wp.array(dtype=wp.float64)
    """Time [s] the object's mass and inertia refer to (impulses at it not yet applied)."""
    obj_seg_t: wp.array(dtype=wp.float64)
    """Start of the current integration segment [s] (written by the integrators)."""
    obj_dry_mass: wp.array(dtype=wp.float64)
    obj_dry_inertia: wp.array(dtype=wp.vec3d)
    obj_inertia_per_kg: wp.array(dtype=wp.vec3d)
    """Principal inertia per kg of propellant [m^2]: I = dry_inertia + (m - dry_mass) inertia_per_kg."""


@wp.func
def profile_at(pr: Propulsion, b: int, s: wp.float64):
    """(value, cumulative rate) of burn b's profile at s [s] from its start (clamped to its nodes): the
    value linear between nodes, the cumulative the exact integral of the linear rate."""
    first = int(pr.burn_node_first[b])
    n = int(pr.burn_node_count[b])
    x = wp.clamp(s, pr.node_t[first], pr.node_t[first + n - 1])
    lo = int(0)
    hi = n - 1
    while hi - lo > 1:  # node_t[first + lo] <= x <= node_t[first + hi]
        mid = (lo + hi) // 2
        if pr.node_t[first + mid] <= x:
            lo = mid
        else:
            hi = mid
    t_a = pr.node_t[first + lo]
    dt = pr.node_t[first + hi] - t_a
    f = wp.float64(0.0)
    if dt > wp.float64(0.0):
        f = (x - t_a) / dt
    value = pr.node_value[first + lo] + f * (pr.node_value[first + hi] - pr.node_value[first + lo])
    rate_a = pr.node_rate[first + lo]
    rate_x = rate_a + f * (pr.node_rate[first + hi] - rate_a)
    return value, pr.node_cum[first + lo] + wp.float64(0.5) * (x - t_a) * (rate_a + rate_x)


@wp.func
def finite_mass_step(pr: Propulsion, b: int, m: wp.float64, t_from: wp.float64, t_to: wp.float64) -> wp.float64:
    """Mass after finite burn b acts from t_from to t_to (either order; clamped to the burn)."""
    t0 = pr.burn_t0[b]
    t1 = pr.burn_t1[b]
    lo = wp.clamp(t_from, t0, t1)
    hi = wp.clamp(t_to, t0, t1)
    if lo == hi:
        return m
    _v0, c0 = profile_at(pr, b, lo - t0)
    _v1, c1 = profile_at(pr, b, hi - t0)
    if pr.burn_kind[b] == BURN_THRUST:
        return m - (c1 - c0)
    return m * wp.exp(-(c1 - c0))


@wp.func(**OUT_OF_LINE)  # heavy, optional: kernels/inlining.py
def mass_at(pr: Propulsion, obj: int, m_sync: wp.float64, tau: wp.float64, seg: wp.float64,
            include_seg: int) -> wp.float64:
    """Mass [kg] at time tau of a step starting at seg, from m_sync at obj_sync_t: the burns between, in
    time order (backwards when seg is before the sync time). An impulse at seg counts as applied when
    include_seg is 1 (inside a step that starts there), not when 0 (the state at the end of a run)."""
    ts = pr.obj_sync_t[obj]
    first = int(pr.obj_first[obj])
    n = int(pr.obj_count[obj])
    m = m_sync
    for k in range(n):
        b = first + k
        if seg < ts:
            b = first + n - 1 - k
        if pr.burn_kind[b] == BURN_IMPULSE:
            ti = pr.burn_t0[b]
            ratio = wp.exp(-wp.length(pr.burn_vector[b]) / pr.burn_exhaust[b])
            if seg >= ts:
                if ti >= ts and (ti < seg or (ti == seg and include_seg == 1)):
                    m = m * ratio
            elif ti < ts and (ti > seg or (ti == seg and include_seg == 0)):
                m = m / ratio
        else:
            m = finite_mass_step(pr, b, m, ts, tau)
    return m


@wp.func(**OUT_OF_LINE)  # heavy, optional: kernels/inlining.py
def inertia_at(pr: Propulsion, obj: int, m: wp.float64) -> wp.vec3d:
    """Principal inertias [kg m^2] at mass m: dry + propellant, linear in the propellant mass."""
    return pr.obj_dry_inertia[obj] + (m - pr.obj_dry_mass[obj]) * pr.obj_inertia_per_kg[obj]


@wp.func
def next_break(pr: Propulsion, obj: int, t: wp.float64) -> wp.float64:
    """The first time after t [s] where a burn of obj starts, ends, has a profile node or an impulse
    (NO_BREAK when none): the integrators land a step there."""
    out = NO_BREAK
    first = int(pr.obj_first[obj])
    later = int(0)  # burns are in time order: after the first that starts later, none can come first
    for k in range(int(pr.obj_count[obj])):
        b = first + k
        t0 = pr.burn_t0[b]
        if later == 0 and t0 > t:
            out = wp.min(out, t0)
            later = 1
        if later == 0 and pr.burn_kind[b] != BURN_IMPULSE and t < pr.burn_t1[b]:
            nf = int(pr.burn_node_first[b])
            nn = int(pr.burn_node_count[b])
            lo = int(0)
            hi = nn - 1
            s = t - t0
            while hi - lo > 1:  # the first node after s
                mid = (lo + hi) // 2
                if pr.node_t[nf + mid] <= s:
                    lo = mid
                else:
                    hi = mid
            node = t0 + pr.node_t[nf + hi]
            if node <= t:
                node = pr.burn_t1[b]
            out = wp.min(out, wp.min(node, pr.burn_t1[b]))
    return out


@wp.func
def inertial_rv(frame: int, ea: EarthAt, r: wp.vec3d, v: wp.vec3d):
    """(r, v) in ECI from the simulation frame (ids.FRAME_ECI or ids.FRAME_ECF), Earth orientation ``ea``."""
    if frame == FRAME_ECI:
        return r, v
    return ecf_to_eci(ea, r), ecf_to_eci(ea, v + wp.cross(ea.omega_ecf, r))


@wp.func
def burn_direction(pr: Propulsion, b: int, frame: int, ea: EarthAt, r: wp.vec3d, v: wp.vec3d, q: wp.quatd) -> wp.vec3d:
    """burn_vector[b] in the simulation frame: body axes through q; inertial (ECI), RTN (R along r, N
    along r x v, T = N x R) or VNB (V along v, N along r x v, B = V x N) from the inertial r, v."""
    x = pr.burn_vector[b]
    mode = int(pr.burn_frame[b])
    if mode == BURN_FRAME_BODY:
        return wp.quat_rotate(q, x)
    ri, vi = inertial_rv(frame, ea, r, v)
    d = x
    if mode != BURN_FRAME_INERTIAL:
        n_hat = wp.normalize(wp.cross(ri, vi))
        if mode == BURN_FRAME_RTN:
            r_hat = wp.normalize(ri)
            d = x[0] * r_hat + x[1] * wp.cross(n_hat, r_hat) + x[2] * n_hat
        else:
            v_hat = wp.normalize(vi)
            d = x[0] * v_hat + x[1] * n_hat + x[2] * wp.cross(v_hat, n_hat)
    if frame == FRAME_ECI:
        return d
    return eci_to_ecf(ea, d)


@wp.func
def thrust_wrench(pr: Propulsion, obj: int, frame: int, ea: EarthAt, tau: wp.float64,
                  r: wp.vec3d, v: wp.vec3d, q: wp.quatd, m: wp.float64):
    """(force [N] in the simulation frame, torque [N m] in body axes) of the finite burn of obj that is on
    in the current segment (obj_seg_t in [t0, t1)), evaluated at time tau; zero when none is."""
    force = wp.vec3d()
    torque = wp.vec3d()
    seg = pr.obj_seg_t[obj]
    first = int(pr.obj_first[obj])
    for k in range(int(pr.obj_count[obj])):
        b = first + k
        if pr.burn_kind[b] != BURN_IMPULSE and pr.burn_t0[b] <= seg and seg < pr.burn_t1[b]:
            value, _cum = profile_at(pr, b, tau - pr.burn_t0[b])
            magnitude = value
            if pr.burn_kind[b] == BURN_ACCELERATION:
                magnitude = m * value
            force = magnitude * burn_direction(pr, b, frame, ea, r, v, q)
            torque = wp.cross(pr.burn_point_body[b], wp.quat_rotate_inv(q, force))
    return force, torque


@wp.func
def impulse_dv(pr: Propulsion, obj: int, frame: int, ea: EarthAt, t: wp.float64,
               r: wp.vec3d, v: wp.vec3d, q: wp.quatd) -> wp.vec3d:
    """Velocity change [m/s] (simulation frame) of the impulses of obj at exactly t (each on the state
    the previous one left)."""
    dv = wp.vec3d()
    first = int(pr.obj_first[obj])
    for k in range(int(pr.obj_count[obj])):
        b = first + k
        if pr.burn_kind[b] == BURN_IMPULSE and pr.burn_t0[b] == t:
            dv = dv + burn_direction(pr, b, frame, ea, r, v + dv, q)
    return dv


@wp.kernel
def masses_kernel(
    # model
    pr: Propulsion,
    mass: wp.array(dtype=wp.float64),
    # state in
    obj: wp.array(dtype=wp.int32),
    tau: wp.array(dtype=wp.float64),
    applied: wp.array(dtype=wp.int32),
    # outputs
    mass_out: wp.array(dtype=wp.float64),
):
    """Mass [kg] of object obj[k] at tau[k] [s], impulses at tau[k] applied when applied[k] is 1 (the host's
    checks and the burn log read the same function as the integrators)."""
    k = wp.tid()
    i = int(obj[k])
    m = mass[i]
    if pr.obj_count[i] > 0:
        m = mass_at(pr, i, m, tau[k], tau[k], int(applied[k]))
    mass_out[k] = m
