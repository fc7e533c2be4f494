"""Equations of motion of one rigid body: translation in ECI or ECF, attitude, composable wrenches.

State: position r and velocity v in the simulation frame [m, m/s], attitude q (body -> simulation
frame, unit quaternion x, y, z, w), angular velocity omega of the body relative to INERTIAL space,
in body axes [rad/s]. In ECF the translational equations carry the Coriolis and centrifugal terms, and
the attitude kinematics use the body's rate relative to the rotating frame, omega - R^T Omega_earth.
Forces: gravity, thrust (finite burns of kernels/propulsion.py, with ``p.thrust_on``; the mass and inertia
of a burning object follow its propellant), the cannonball drag of the co-rotating atmosphere (``drag_acc``, with ``p.drag_on``), the
aerodynamic force and moment of coefficient tables (kernels/aero.py ``aero_wrench``, with ``p.aero_on``), Sun
and Moon point-mass gravity and solar radiation pressure (kernels/third_body.py ``sun_moon_load``, with
``p.third_body_on`` / ``p.srp_on``) and the user terms.
"""

import warp as wp

from . import ids
from .atmosphere import ATMOSPHERE_EXPONENTIAL, Atmosphere, atmosphere_density
from .aero import AeroModel, aero_wrench
from .attitude import euler321_rates, quat_from_euler321, rate_relative
from .frames import (EARTH_ALL, EARTH_IERS, EARTH_SPIN, EARTH_TURN, EarthAt, EarthRotation,  # noqa: F401
                     earth_at, earth_part, ecf_to_eci, eci_to_ecf, omega_sim, rotate_z,  # rotate_z: re-exported
                     sim_to_ecf)
from .propulsion import Propulsion, impulse_dv, inertia_at, mass_at, next_break, thrust_wrench
from .inlining import OUT_OF_LINE  # noqa: F401  (re-exported)
from .gravity import (GRAVITY_POINT, GRAVITY_ZONAL, GravityField, gravity_acc_axisymmetric, gravity_acc_ecf,
                      gravity_gradient_torque_body)
from .third_body import Radiation, ThirdBodies, sun_moon_load

FRAME_ECI = wp.constant(ids.FRAME_ECI)
FRAME_ECF = wp.constant(ids.FRAME_ECF)


@wp.struct
class DynParams:
    """Per-run constants of the equations of motion."""

    frame: int  # FRAME_ECI or FRAME_ECF: the frame r, v and q refer to
    earth_omega: wp.float64  # Earth rotation rate about z [rad/s]
    earth_theta_epoch: wp.float64  # Earth rotation angle at the epoch, t = 0 [rad]
    earth: EarthRotation  # the rotation model every frame turn reads (simple: the two fields above)
    attitude: int  # 1: 6DOF (integrate q, omega); 0: 3DOF (q, omega frozen)
    rotation_split: int  # 1: rotation advanced outside the RK stages (exact torque-free flow + kicks)
    has_torque: int  # 1: some term may exert a torque (gradient torque or user terms)
    rotation_substep: wp.float64  # split scheme with torque: largest rotation angle per kick-drift-kick [rad]
    gradient_torque: int  # 1: add the gravity-gradient torque
    gravity: GravityField
    stop_on: int  # 1: an object below stop_altitude stops at the crossing (status STATUS_REENTRY)
    stop_altitude: wp.float64  # re-entry altitude over the spheroid [m] (with stop_on)
    radius_equator: wp.float64  # spheroid of the altitude: equatorial radius [m]
    flattening: wp.float64  # and flattening [-]
    drag_on: int  # 1: cannonball drag of the co-rotating atmosphere on objects with cd * drag_area > 0
    atmosphere: Atmosphere  # the density model of the drag (kind none when drag_on is 0)
    third_body_on: int  # 1: Sun and/or Moon point-mass gravity (third_body.use_sun / use_moon)
    srp_on: int  # 1: solar radiation pressure on the rows with srp.obj_area > 0
    third_body: ThirdBodies  # ephemeris table of the Sun and the Moon, ECI (filled when either flag is on)
    srp: Radiation  # radiation-pressure model; its per-object arrays are the rows of the launch
    aero_on: int  # 1: aerodynamic tables (force and moment) on the rows with aero.obj_table >= 0
    aero: AeroModel  # coefficient tables; its per-object arrays are the rows of the launch
    attitude_euler: int  # 1: the integrators carry (roll, pitch, yaw) 3-2-1 Euler angles in q.x, q.y, q.z (q.w 0)
    thrust_on: int  # 1: burns (kernels/propulsion.py) on the rows with propulsion.obj_count > 0
    propulsion: Propulsion  # burn table; its per-object arrays are the rows of the launch


@wp.struct
class State:
    """One object's state: r, v in the simulation frame; q body -> frame; omega body rates (inertial)."""

    r: wp.vec3d
    v: wp.vec3d
    q: wp.quatd
    omega: wp.vec3d


@wp.struct
class TermInput:
    """What a force/torque term sees: the state in both frames and the object's model parameters.

    ``omega`` is the body's angular velocity; ``w`` holds the same value under its old name, for one
    release (deprecated: read ``x.omega``; ``w`` will be removed in the next release).
    """

    t: wp.float64  # simulation time since the epoch [s]
    obj: int  # object index (row of `user`)
    frame: int  # FRAME_ECI or FRAME_ECF
    theta: wp.float64  # Earth rotation angle at t [rad] (simple model: ECF -> ECI is Rz(theta))
    earth: EarthAt  # the Earth's orientation at t (kernels/frames.py: eci_to_ecf, ecf_to_eci, omega_sim)
    r: wp.vec3d  # position in the simulation frame [m]
    v: wp.vec3d  # velocity in the simulation frame [m/s]
    r_ecf: wp.vec3d  # position in ECF [m]
    v_ecf: wp.vec3d  # velocity relative to the rotating Earth, ECF axes [m/s]
    q: wp.quatd  # attitude body -> simulation frame
    omega: wp.vec3d  # body angular velocity (inertial) in body axes [rad/s]
    w: wp.vec3d  # DEPRECATED old name of omega (the same value), removed in the next release
    mass: wp.float64  # [kg]
    inertia: wp.vec3d  # principal inertias [kg m^2]
    user: wp.array2d(dtype=wp.float64)  # per-object user parameters, shape (obj_capacity, n_user)


@wp.struct
class Wrench:
    """Result of a term: force in the SIMULATION frame [N], torque in BODY axes [N m]."""

    force: wp.vec3d
    torque: wp.vec3d


@wp.func
def zero_wrench(x: TermInput) -> Wrench:
    """The neutral term (no force, no torque)."""
    out = Wrench()
    out.force = wp.vec3d()
    out.torque = wp.vec3d()
    return out


@wp.func
def earth_angle(p: DynParams, t: wp.float64) -> wp.float64:
    """Earth angle [rad] of the SIMPLE model at t (kept for callers of the simple model; the equations of
    motion read ``earth_at(p.earth, t)``, right for both models)."""
    return p.earth_theta_epoch + p.earth_omega * t


@wp.func
def omega_earth(p: DynParams) -> wp.vec3d:
    """(0, 0, omega) [rad/s]: the SIMPLE model's Earth rate (both frames); IERS: ``earth_at(...).omega_*``."""
    return wp.vec3d(wp.float64(0.0), wp.float64(0.0), p.earth_omega)


@wp.func
def rotating_frame_acc(ea: EarthAt, r: wp.vec3d, v: wp.vec3d, acc: wp.vec3d) -> wp.vec3d:
    """acc [m/s^2] plus the fictitious terms of ECF at position r [m], velocity v [m/s] (ECF): Coriolis
    -2 Omega x v, centrifugal -Omega x (Omega x r), and for IERS the Euler term -dOmega/dt x r."""
    om = ea.omega_ecf
    out = acc - wp.float64(2.0) * wp.cross(om, v) - wp.cross(om, wp.cross(om, r))
    if ea.kind == EARTH_IERS:
        out = out - wp.cross(ea.omega_dot_ecf, r)
    return out


@wp.func
def drag_acc(p: DynParams, ea: EarthAt, t: wp.float64, r: wp.vec3d, v: wp.vec3d, mass: wp.float64,
             cda: wp.float64) -> wp.vec3d:
    """Cannonball drag [m/s^2] in the simulation frame: -1/2 rho (Cd A / m) |v_rel| v_rel, v_rel the
    velocity relative to the co-rotating atmosphere (v - Omega_E x r in ECI, Omega_E in ECI components from
    ``ea``; v itself in ECF), rho from ``p.atmosphere`` at the Earth-fixed position. cda = Cd A [m^2]; 0 for
    an object without drag."""
    return drag_added(p.atmosphere, p.frame, ea, t, r, v, mass, cda, wp.vec3d())


@wp.func(**OUT_OF_LINE)  # optional model: its own struct by value, no DynParams copy (kernels/inlining.py)
def drag_added(atm: Atmosphere, frame: int, ea: EarthAt, t: wp.float64, r: wp.vec3d, v: wp.vec3d,
               mass: wp.float64, cda: wp.float64, acc: wp.vec3d) -> wp.vec3d:
    """acc [m/s^2] plus the cannonball drag of ``drag_acc`` (atmosphere ``atm``, simulation frame ``frame``)."""
    out = acc
    if cda > wp.float64(0.0):
        r_ecf = r
        v_rel = v
        if frame == FRAME_ECI:
            v_rel = v - wp.cross(ea.omega_eci, r)
            # the simple model's exponential density: geodetic height is the same for r (no sin/cos)
            if atm.kind != ATMOSPHERE_EXPONENTIAL or ea.kind == EARTH_IERS:
                r_ecf = eci_to_ecf(ea, r)
        rho = atmosphere_density(atm, r_ecf, ea.theta, t)
        out = acc + (wp.float64(-0.5) * rho * cda / mass * wp.length(v_rel)) * v_rel
    return out


@wp.struct
class Loads:
    """Translational acceleration in the simulation frame [m/s^2] and external torque, body axes [N m]."""

    acc: wp.vec3d
    torque: wp.vec3d


@wp.func(**OUT_OF_LINE)  # optional model: its own structs by value, not DynParams (kernels/inlining.py)
def aero_added(aero: AeroModel, atm: Atmosphere, frame: int, ea: EarthAt, t: wp.float64, y: State, obj: int,
               mass: wp.float64, loads_in: Loads) -> Loads:
    """``loads_in`` plus the acceleration [m/s^2] (simulation frame) and torque [N m] (body axes) of the
    object's aerodynamic table (none for a row without one): the same relative wind and atmosphere as
    ``drag_acc``."""
    out = loads_in
    if aero.obj_table[obj] >= 0:
        ecf = 0
        if frame == FRAME_ECF:
            ecf = 1
        # the stage's q is off the unit sphere (the RK stages move it as a 4-vector): its direction is the attitude
        f, m = aero_wrench(aero, atm, ecf, ea, t, y.r, y.v, wp.normalize(y.q), obj)
        out.acc = out.acc + f / mass
        out.torque = out.torque + m
    return out


@wp.func
def burning_mass(p: DynParams, t: wp.float64, obj: int, mass: wp.float64) -> wp.float64:
    """The object's mass [kg] at t: ``mass`` (the population's) less the propellant its burns used since
    the population's mass was set (kernels/propulsion.py ``mass_at``); ``mass`` without burns."""
    if p.thrust_on != 0:
        if p.propulsion.obj_count[obj] > 0:
            return mass_at(p.propulsion, obj, mass, t, p.propulsion.obj_seg_t[obj], 1)
    return mass


@wp.func
def burning_inertia(p: DynParams, obj: int, mass: wp.float64, m: wp.float64, inertia: wp.vec3d) -> wp.vec3d:
    """Principal inertias [kg m^2] at mass m (dry + propellant model) when burns changed it from ``mass``."""
    if m != mass:
        return inertia_at(p.propulsion, obj, m)
    return inertia


@wp.func(**OUT_OF_LINE)  # optional model: its own struct by value, not DynParams (kernels/inlining.py)
def thrust_added(prop: Propulsion, frame: int, ea: EarthAt, t: wp.float64, y: State, obj: int, mass: wp.float64,
                 loads_in: Loads) -> Loads:
    """``loads_in`` plus the acceleration [m/s^2] and body torque [N m] of the object's finite burn on at t
    (mass: at t; none for a row without burns)."""
    out = loads_in
    if prop.obj_count[obj] > 0:
        force, torque = thrust_wrench(prop, obj, frame, ea, t, y.r, y.v, wp.normalize(y.q),
                                      mass)  # a stage's q is off the unit sphere
        out.acc = out.acc + force / mass
        out.torque = out.torque + torque
    return out


@wp.func(**OUT_OF_LINE)  # optional model: its own structs by value, not DynParams (kernels/inlining.py)
def sun_moon_added(tb: ThirdBodies, rad: Radiation, gravity_on: int, srp_on: int, frame: int, ea: EarthAt,
                   t: wp.float64, y: State, obj: int, mass: wp.float64, loads_in: Loads) -> Loads:
    """``loads_in`` plus the Sun/Moon gravity and radiation-pressure loads (kernels/third_body.py)."""
    env = sun_moon_load(tb, rad, gravity_on, srp_on, frame, ea, t, y.r, wp.normalize(y.q), obj,
                        mass)  # a stage's q is off the unit sphere
    out = loads_in
    out.acc = out.acc + env.acc
    out.torque = out.torque + env.torque
    return out


@wp.func
def other_models_on(p: DynParams) -> int:
    """1 when aerodynamic tables, burns, Sun/Moon gravity or radiation pressure act (``other_loads_added``)."""
    if p.aero_on != 0 or p.thrust_on != 0 or p.third_body_on != 0 or p.srp_on != 0:
        return 1
    return 0


@wp.func
def other_loads_added(p: DynParams, ea: EarthAt, t: wp.float64, y: State, obj: int, mass: wp.float64,
                      loads_in: Loads) -> Loads:
    """``loads_in`` plus, in this order, the aerodynamic table's, the burn's and the Sun/Moon/radiation
    loads on object ``obj`` (mass [kg] at t): acceleration [m/s^2] in the simulation frame, torque [N m]
    in body axes. One out-of-line call per model that is on, each on its own structs: the stack frame is
    the largest of theirs, not a copy of DynParams (kernels/inlining.py)."""
    out = loads_in
    if p.aero_on != 0:
        out = aero_added(p.aero, p.atmosphere, p.frame, ea, t, y, obj, mass, out)
    if p.thrust_on != 0:
        out = thrust_added(p.propulsion, p.frame, ea, t, y, obj, mass, out)
    if p.third_body_on != 0 or p.srp_on != 0:
        out = sun_moon_added(p.third_body, p.srp, p.third_body_on, p.srp_on, p.frame, ea, t, y, obj, mass, out)
    return out


@wp.func
def has_burns(p: DynParams, obj: int) -> int:
    """1 when the object has burns (the integrators then land on their breakpoints)."""
    if p.thrust_on != 0:
        if p.propulsion.obj_count[obj] > 0:
            return 1
    return 0


@wp.func
def begin_burn_segment(p: DynParams, obj: int, t: wp.float64, r: wp.vec3d, v: wp.vec3d, q: wp.quatd) -> wp.vec3d:
    """Start an integration segment at t [s] (a launch's start or a breakpoint): its burn phase is the one
    at t, and the impulses at t act now; returns the velocity after them [m/s]."""
    p.propulsion.obj_seg_t[obj] = t
    return v + impulse_dv(p.propulsion, obj, p.frame, earth_at(p.earth, t), t, r, v, q)


@wp.func
def burn_break(p: DynParams, obj: int, t: wp.float64) -> wp.float64:
    """The next time after t [s] where a step must end (a burn's start, end, profile node or impulse)."""
    return next_break(p.propulsion, obj, t)


@wp.func
def end_burns(p: DynParams, obj: int, t: wp.float64, m_sync: wp.float64, mass: wp.array(dtype=wp.float64),
              inertia: wp.array(dtype=wp.vec3d)):
    """At the end of a launch (time t [s]): the population's mass and inertia become those at t (impulses
    at t not yet applied) and the burns' reference time t."""
    m = mass_at(p.propulsion, obj, m_sync, t, t, 0)
    if m != m_sync:
        inertia[obj] = inertia_at(p.propulsion, obj, m)
    mass[obj] = m
    p.propulsion.obj_sync_t[obj] = t


@wp.func
def state_axpy(y: State, a: wp.float64, k: State) -> State:
    """y + a k, component-wise (the quaternion as a 4-vector)."""
    out = State()
    out.r = y.r + a * k.r
    out.v = y.v + a * k.v
    out.q = y.q + a * k.q
    out.omega = y.omega + a * k.omega
    return out


@wp.func
def euler_rigid_body(omega: wp.vec3d, inertia: wp.vec3d, torque: wp.vec3d) -> wp.vec3d:
    """d omega/dt from Euler's equations in principal axes; an axis with zero inertia (ideal rod) keeps
    its rate."""
    iw = wp.cw_mul(inertia, omega)
    rhs = torque - wp.cross(omega, iw)
    out = wp.vec3d()
    for k in range(3):
        if inertia[k] > wp.float64(0.0):
            out[k] = rhs[k] / inertia[k]
    return out


@wp.func
def earth_needed(p: DynParams, t: wp.float64) -> EarthAt:
    """The Earth's orientation at t with what the built-in terms read of it (IERS: each part costs; user
    terms may read anything: ``earth_at`` for them): the spin alone for gravity, drag and tables in ECF,
    the turn alone for gravity (and Sun/Moon) in ECI; everything with burns, Sun/Moon in ECF, or drag or
    tables in ECI."""
    part = EARTH_ALL
    if p.frame == FRAME_ECF:
        if p.thrust_on == 0 and p.third_body_on == 0 and p.srp_on == 0:
            part = EARTH_SPIN
    elif p.drag_on == 0 and p.aero_on == 0 and p.thrust_on == 0:
        part = EARTH_TURN
    return earth_part(p.earth, t, part)


@wp.func
def earth_for_terms(p: DynParams, t: wp.float64) -> EarthAt:
    """Every field of the Earth's orientation at t (what a user term may read through ``TermInput.earth``)."""
    return earth_at(p.earth, t)


def make_derivative(user_term):
    """Right-hand side f(t, y) and the torque kick I^-1 tau(t, y) for a (composed) user term
    ``user_term(TermInput) -> Wrench``. Returns (derivative, angular_kick)."""
    earth_now = earth_needed if user_term is zero_wrench else earth_for_terms  # no user term: the parts needed

    @wp.func
    def loads(
        p: DynParams,
        ea: EarthAt,
        t: wp.float64,
        y: State,
        obj: int,
        mass: wp.float64,
        inertia: wp.vec3d,
        cda: wp.float64,
        user: wp.array2d(dtype=wp.float64),
    ) -> Loads:
        theta = ea.theta
        om = ea.omega_ecf
        x = TermInput()
        x.t = t
        x.obj = obj
        x.frame = p.frame
        x.theta = theta
        x.earth = ea
        x.r = y.r
        x.v = y.v
        x.q = y.q
        x.omega = y.omega
        x.w = y.omega  # deprecated field, kept for one release
        x.mass = mass
        x.inertia = inertia
        x.user = user
        acc = wp.vec3d()
        if p.frame == FRAME_ECI:
            x.r_ecf = eci_to_ecf(ea, y.r)
            x.v_ecf = eci_to_ecf(ea, y.v) - wp.cross(om, x.r_ecf)
            acc = ecf_to_eci(ea, gravity_acc_ecf(p.gravity, x.r_ecf))
        else:
            x.r_ecf = y.r
            x.v_ecf = y.v
            # fictitious forces of the rotating frame: Coriolis and centrifugal (IERS: and the Euler term)
            acc = rotating_frame_acc(ea, y.r, y.v, gravity_acc_ecf(p.gravity, y.r))
        if p.drag_on != 0:
            acc = drag_added(p.atmosphere, p.frame, ea, t, y.r, y.v, mass, cda, acc)
        wrench = user_term(x)
        out = Loads()
        out.acc = acc + wrench.force / mass
        out.torque = wrench.torque
        if other_models_on(p) != 0:
            out = other_loads_added(p, ea, t, y, obj, mass, out)
        if p.attitude != 0 and p.gradient_torque != 0:
            r_body = wp.quat_rotate_inv(y.q, x.r)
            out.torque = out.torque + gravity_gradient_torque_body(p.gravity, r_body, inertia)
        return out

    # inlined (the heavy models inside are out of line on their own structs: kernels/inlining.py)
    @wp.func
    def derivative(
        p: DynParams,
        t: wp.float64,
        y: State,
        obj: int,
        mass: wp.float64,
        inertia: wp.vec3d,
        cda: wp.float64,
        user: wp.array2d(dtype=wp.float64),
    ) -> State:
        m = burning_mass(p, t, obj, mass)
        inert = burning_inertia(p, obj, mass, m, inertia)
        y_att = y  # the state with its attitude as a quaternion (Euler-angle charts: converted)
        if p.attitude_euler != 0:
            y_att.q = quat_from_euler321(wp.vec3d(y.q[0], y.q[1], y.q[2]))
        ea = earth_now(p, t)
        f = loads(p, ea, t, y_att, obj, m, inert, cda, user)
        dy = State()
        dy.r = y.v
        dy.v = f.acc
        dy.q = wp.quatd(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
        dy.omega = wp.vec3d()
        if p.attitude != 0 and p.rotation_split == 0:
            dy.omega = euler_rigid_body(y.omega, inert, f.torque)
            omega_rel = y.omega
            if p.frame == FRAME_ECF:
                omega_rel = rate_relative(y_att.q, y.omega, ea.omega_ecf)
            if p.attitude_euler != 0:
                e_dot = euler321_rates(wp.vec3d(y.q[0], y.q[1], y.q[2]), omega_rel)
                dy.q = wp.quatd(e_dot[0], e_dot[1], e_dot[2], wp.float64(0.0))
            else:
                # dq/dt = 1/2 q (x) (omega_rel, 0): body rates act on the right
                dy.q = wp.float64(0.5) * (y.q * wp.quatd(omega_rel[0], omega_rel[1], omega_rel[2], wp.float64(0.0)))
        return dy

    @wp.func
    def angular_kick(
        p: DynParams,
        t: wp.float64,
        y: State,
        obj: int,
        mass: wp.float64,
        inertia: wp.vec3d,
        cda: wp.float64,
        user: wp.array2d(dtype=wp.float64),
    ) -> wp.vec3d:
        """I^-1 tau [rad/s^2], body axes: the rate change the split scheme applies as half kicks."""
        out = wp.vec3d()
        if p.has_torque != 0:
            m = burning_mass(p, t, obj, mass)
            inert = burning_inertia(p, obj, mass, m, inertia)
            f = loads(p, earth_now(p, t), t, y, obj, m, inert, cda, user)
            for k in range(3):
                if inert[k] > wp.float64(0.0):
                    out[k] = f.torque[k] / inert[k]
        return out

    derivative.user_term = user_term  # read by make_translational_acc: a run without user terms skips loads()
    return derivative, angular_kick


@wp.func
def gravity_only_acc(
    p: DynParams,
    t: wp.float64,
    y: State,
    obj: int,
    mass: wp.float64,
    inertia: wp.vec3d,
    cda: wp.float64,
    user: wp.array2d(dtype=wp.float64),
) -> wp.vec3d:
    """Acceleration [m/s^2] in the simulation frame when no user term acts: gravity, plus in ECF the frame's
    Coriolis and centrifugal terms (the sum ``loads`` forms, without its TermInput). A point or zonal field
    is symmetric about z, so in ECI it is evaluated on r itself: no Earth angle, no sin/cos per stage.
    With ``p.drag_on`` the cannonball drag (``drag_acc``) is added, with ``p.aero_on`` the tables' force; with
    ``p.third_body_on`` / ``p.srp_on`` the
    Sun and Moon terms (``sun_moon_load``, q of ``y`` orienting a flat plate)."""
    acc = wp.vec3d()
    ea = earth_needed(p, t)
    if p.frame == FRAME_ECI:
        # the simple model's pole is the ECI z axis; IERS tilts it (precession): zonal through ITRF then
        if p.gravity.kind == GRAVITY_POINT or (p.gravity.kind == GRAVITY_ZONAL and ea.kind != EARTH_IERS):
            acc = gravity_acc_axisymmetric(p.gravity, y.r)
        else:
            acc = ecf_to_eci(ea, gravity_acc_ecf(p.gravity, eci_to_ecf(ea, y.r)))
    else:
        acc = rotating_frame_acc(ea, y.r, y.v, gravity_acc_ecf(p.gravity, y.r))
    m = burning_mass(p, t, obj, mass)
    if p.drag_on != 0:
        acc = drag_added(p.atmosphere, p.frame, ea, t, y.r, y.v, m, cda, acc)
    if other_models_on(p) != 0:
        # 3DOF: q of y, the frozen attitude, orients the table
        acc = other_acc_added(p, ea, t, y, obj, m, acc)
    return acc


@wp.func
def other_acc_added(p: DynParams, ea: EarthAt, t: wp.float64, y: State, obj: int, m: wp.float64,
                    acc_in: wp.vec3d) -> wp.vec3d:
    """``acc_in`` [m/s^2] plus, in this order, the accelerations of the aerodynamic table, the burn and the
    Sun/Moon/radiation pressure (``other_loads_added`` without the torques)."""
    loads = Loads()
    loads.acc = acc_in
    loads.torque = wp.vec3d()
    return other_loads_added(p, ea, t, y, obj, m, loads).acc


def make_translational_acc(derivative):
    """acc(p, t, y, obj, mass, inertia, cda, user) -> vec3d [m/s^2], the translational part of ``derivative``
    (from ``make_derivative``) for 3DOF runs: ``gravity_only_acc`` when it was built without user terms,
    else its full right-hand side's dv/dt (q and omega of ``y`` held at their values)."""
    if getattr(derivative, "user_term", None) is zero_wrench:
        return gravity_only_acc

    @wp.func
    def acc_with_terms(
        p: DynParams,
        t: wp.float64,
        y: State,
        obj: int,
        mass: wp.float64,
        inertia: wp.vec3d,
        cda: wp.float64,
        user: wp.array2d(dtype=wp.float64),
    ) -> wp.vec3d:
        return derivative(p, t, y, obj, mass, inertia, cda, user).v

    return acc_with_terms


@wp.func
def ecf_to_sim(x: TermInput, vec_ecf: wp.vec3d) -> wp.vec3d:
    """Components of an ECF vector in the simulation frame (for terms computed in ECF, e.g. drag)."""
    if x.frame == FRAME_ECI:
        return ecf_to_eci(x.earth, vec_ecf)
    return vec_ecf


def compose_terms(terms):
    """One Warp function summing the wrenches of ``terms`` (each ``f(TermInput) -> Wrench``)."""
    if not terms:
        return zero_wrench
    head = terms[0]
    rest = compose_terms(terms[1:])

    @wp.func
    def summed(x: TermInput) -> Wrench:
        a = head(x)
        b = rest(x)
        out = Wrench()
        out.force = a.force + b.force
        out.torque = a.torque + b.torque
        return out

    return summed
