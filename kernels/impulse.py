"""Single-point hard-body collision impulse (serves the response part of ``avid_warp/contact.py``).

At a contact point p with unit normal n (A -> B), the contact points move apart at
v_rel = (v_b + w_b x arm_b) - (v_a + w_a x arm_a) (world frame, arm = p - centre of mass, w turned
from body axes to the world). An impulse P on B (-P on A) changes v_rel by K P, with the contact
mass matrix  K = (1/m_a + 1/m_b) 1 - [arm_a]x Ia^-1 [arm_a]x - [arm_b]x Ib^-1 [arm_b]x,  Ia^-1 the
world-frame inverse inertia R diag(1/I) R^T, and the kinetic energy by P.v_rel + P.K P / 2.

Normal impulse: J_n = -(1 + e) v_n / (n.K n) n with v_n = v_rel.n < 0 (approaching); it removes
(1 - e^2) E_n of the energy E_n = v_n^2 / (2 n.K n) available in the normal direction. A requested
loss of a fraction f of E_n, of which a share s goes to the tangential direction, sets
e = sqrt(1 - (1 - s) f) and then removes s f E_n by a tangential impulse -j t along the slip
direction t of v_rel after the normal impulse: j u - j^2 (t.K t) / 2 = s f E_n (u = slip speed),
the smaller root, capped at j = u / (t.K t), where the slip along t stops (never reverses); a
capped impulse removes less energy than asked, and the reported loss is what was removed.

A zero principal moment (the axis of a thin rod, a point mass) gets no angular response about
that axis (its inverse is taken as 0): conservation of angular momentum then needs the contact
force to have no moment about that axis, true for a contact on the rod's axis.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

ZERO = wp.constant(wp.float64(0.0))
HALF = wp.constant(wp.float64(0.5))
ONE = wp.constant(wp.float64(1.0))


@wp.struct
class ImpulseResult:
    """Outcome of one collision."""

    impulse: wp.vec3d
    """Impulse on B, world frame [N s]; A receives the opposite."""
    vn_before: wp.float64
    """Relative normal speed v_rel . n before [m/s] (< 0: approaching)."""
    vn_after: wp.float64
    """Relative normal speed after [m/s]."""
    energy_lost: wp.float64
    """Kinetic energy removed [J]."""


@wp.func
def inverse_moments(inertia: wp.vec3d):
    """1 / I per principal axis [1/(kg m^2)], 0 where a moment is 0 (rod axis, point mass)."""
    inv = wp.vec3d(ZERO, ZERO, ZERO)
    for i in range(3):
        if inertia[i] > ZERO:
            inv[i] = ONE / inertia[i]
    return inv


@wp.func
def inverse_inertia_world(q: wp.quatd, inertia: wp.vec3d):
    """World-frame inverse inertia tensor R diag(1/I) R^T [1/(kg m^2)]."""
    rot = wp.quat_to_matrix(q)
    return rot * wp.diag(inverse_moments(inertia)) * wp.transpose(rot)


@wp.func
def skew(a: wp.vec3d):
    """[a]x, the matrix with [a]x b = a x b."""
    return wp.mat33d(ZERO, -a[2], a[1], a[2], ZERO, -a[0], -a[1], a[0], ZERO)


@wp.func
def contact_mass_matrix(inv_mass: wp.float64, inv_ia: wp.mat33d, arm_a: wp.vec3d, inv_ib: wp.mat33d, arm_b: wp.vec3d):
    """K [1/kg]: change of the relative contact velocity per unit impulse on B (and minus on A)."""
    sa = skew(arm_a)
    sb = skew(arm_b)
    return wp.diag(wp.vec3d(inv_mass, inv_mass, inv_mass)) - sa * inv_ia * sa - sb * inv_ib * sb


@wp.func
def contact_impulse(v_rel: wp.vec3d, n: wp.vec3d, k: wp.mat33d, loss_fraction: wp.float64,
                    tangential_share: wp.float64):
    """Impulse on B [N s] for relative contact velocity v_rel [m/s], normal n (A -> B), K [1/kg]."""
    r = ImpulseResult()
    vn = wp.dot(v_rel, n)
    r.vn_before = vn
    r.vn_after = vn
    r.impulse = wp.vec3d(ZERO, ZERO, ZERO)
    r.energy_lost = ZERO
    if vn >= ZERO:
        return r  # separating or resting: no collision
    knn = wp.dot(n, k * n)
    e_avail = HALF * vn * vn / knn
    normal_loss = (ONE - tangential_share) * loss_fraction
    e = wp.sqrt(wp.max(ONE - normal_loss, ZERO))
    jn = -(ONE + e) * vn / knn
    imp = jn * n
    lost = (ONE - e * e) * e_avail
    target = tangential_share * loss_fraction * e_avail
    v1 = v_rel + k * imp
    slip = v1 - wp.dot(v1, n) * n
    u = wp.length(slip)
    if target > ZERO and u > ZERO:
        t = slip / u
        ktt = wp.dot(t, k * t)
        j = u / ktt  # stops the slip along t: the most a non-reversing impulse can remove
        lt = HALF * u * u / ktt
        if target < lt:
            j = (target + target) / (u + wp.sqrt(u * u - (target + target) * ktt))  # smaller root, stable form
            lt = j * u - HALF * ktt * j * j
        imp = imp - j * t
        lost = lost + lt
    r.impulse = imp
    r.vn_after = wp.dot(v_rel + k * imp, n)
    r.energy_lost = lost
    return r


@wp.func
def point_velocity(v: wp.vec3d, q: wp.quatd, w_body: wp.vec3d, arm: wp.vec3d):
    """Velocity of the body point at arm [m] from the centre of mass [m/s], world frame."""
    return v + wp.cross(wp.quat_rotate(q, w_body), arm)


@wp.kernel
def resolve_sequential_kernel(
    # model
    obj_mass: wp.array(dtype=wp.float64),
    obj_inertia: wp.array(dtype=wp.vec3d),
    # state in
    obj_r: wp.array(dtype=wp.vec3d),
    obj_q: wp.array(dtype=wp.quatd),
    # params (one row per collision, already in resolution order)
    pair_a: wp.array(dtype=wp.int32),
    pair_b: wp.array(dtype=wp.int32),
    contact_point: wp.array(dtype=wp.vec3d),
    contact_normal: wp.array(dtype=wp.vec3d),
    loss_fraction: wp.array(dtype=wp.float64),
    tangential_share: wp.array(dtype=wp.float64),
    # out
    obj_v: wp.array(dtype=wp.vec3d),  # in/out
    obj_omega: wp.array(dtype=wp.vec3d),  # in/out
    impulse_out: wp.array(dtype=wp.vec3d),
    vn_before_out: wp.array(dtype=wp.float64),
    vn_after_out: wp.array(dtype=wp.float64),
    energy_lost_out: wp.array(dtype=wp.float64),
):
    """Apply the collisions one after another (launch with dim=1): each sees the velocities left by
    the previous ones, so an object in several pairs is handled in a fixed, documented order.

    contact_point: frame of obj_r [m]; contact_normal: unit, A -> B; loss_fraction: fraction of the
    normal-direction energy to remove [-]; tangential_share: part of that loss taken tangentially [-].
    obj_v [m/s] (frame of obj_r) and obj_omega [rad/s] (body axes) are updated in place.
    """
    for k in range(pair_a.shape[0]):
        ia = pair_a[k]
        ib = pair_b[k]
        p = contact_point[k]
        n = contact_normal[k]
        arm_a = p - obj_r[ia]  # one point for both arms: angular momentum is then conserved exactly
        arm_b = p - obj_r[ib]
        qa = obj_q[ia]
        qb = obj_q[ib]
        v_rel = (point_velocity(obj_v[ib], qb, obj_omega[ib], arm_b)
                 - point_velocity(obj_v[ia], qa, obj_omega[ia], arm_a))
        kmat = contact_mass_matrix(ONE / obj_mass[ia] + ONE / obj_mass[ib], inverse_inertia_world(qa, obj_inertia[ia]),
                                   arm_a, inverse_inertia_world(qb, obj_inertia[ib]), arm_b)
        res = contact_impulse(v_rel, n, kmat, loss_fraction[k], tangential_share[k])
        j = res.impulse
        obj_v[ia] = obj_v[ia] - j / obj_mass[ia]
        obj_v[ib] = obj_v[ib] + j / obj_mass[ib]
        obj_omega[ia] = obj_omega[ia] - wp.cw_mul(inverse_moments(obj_inertia[ia]),
                                                  wp.quat_rotate_inv(qa, wp.cross(arm_a, j)))
        obj_omega[ib] = obj_omega[ib] + wp.cw_mul(inverse_moments(obj_inertia[ib]),
                                                  wp.quat_rotate_inv(qb, wp.cross(arm_b, j)))
        impulse_out[k] = j
        vn_before_out[k] = res.vn_before
        vn_after_out[k] = res.vn_after
        energy_lost_out[k] = res.energy_lost
