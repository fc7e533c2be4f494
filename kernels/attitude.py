"""Quaternion and body-rate helpers shared by the kernels (one home for each formula).

Quaternions are (x, y, z, w), body -> frame; rates are in body axes [rad/s]. Host twin:
``avid_warp/attitude.py`` (``qexp``, ``qaxis``, ``rate_relative``).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile


@wp.func
def quat_exp(rotvec: wp.vec3d):
    """Unit quaternion of a rotation vector [rad]."""
    theta = wp.length(rotvec)
    half = wp.float64(0.5) * theta
    k = wp.float64(0.5)  # sin(theta/2)/theta
    if theta > wp.float64(1.0e-4):
        k = wp.sin(half) / theta
    else:
        k = wp.float64(0.5) * (wp.float64(1.0) - half * half / wp.float64(6.0))
    return wp.quatd(rotvec[0] * k, rotvec[1] * k, rotvec[2] * k, wp.cos(half))


@wp.func
def quat_axis(angle: wp.float64, axis: int):
    """Rotation by ``angle`` [rad] about coordinate axis 0, 1 or 2."""
    s = wp.sin(wp.float64(0.5) * angle)
    c = wp.cos(wp.float64(0.5) * angle)
    zero = wp.float64(0.0)
    if axis == 0:
        return wp.quatd(s, zero, zero, c)
    if axis == 1:
        return wp.quatd(zero, s, zero, c)
    return wp.quatd(zero, zero, s, c)


@wp.func
def rate_relative(q: wp.quatd, w: wp.vec3d, omega_frame: wp.vec3d) -> wp.vec3d:
    """Body rate relative to a rotating frame, body axes [rad/s]: w - R(q)^T omega_frame, for q body ->
    frame, w the inertial body rate (body axes) and omega_frame the frame's inertial rate (frame axes)."""
    return w - wp.quat_rotate_inv(q, omega_frame)


@wp.func
def euler321_from_quat(q: wp.quatd) -> wp.vec3d:
    """(roll, pitch, yaw) [rad] of a body -> frame quaternion, R = Rz(yaw) Ry(pitch) Rx(roll); pitch in
    [-pi/2, pi/2] (host twin: avid_warp.attitude.euler321_from_quat)."""
    m = wp.quat_to_matrix(wp.normalize(q))
    yaw = wp.atan2(m[1, 0], m[0, 0])
    pitch = wp.asin(wp.clamp(-m[2, 0], wp.float64(-1.0), wp.float64(1.0)))
    roll = wp.atan2(m[2, 1], m[2, 2])
    return wp.vec3d(roll, pitch, yaw)


@wp.func
def quat_from_euler321(e: wp.vec3d) -> wp.quatd:
    """Body -> frame quaternion of (roll, pitch, yaw) [rad]: Rz(yaw) Ry(pitch) Rx(roll)."""
    return quat_axis(e[2], 2) * quat_axis(e[1], 1) * quat_axis(e[0], 0)


@wp.func
def euler321_rates(e: wp.vec3d, w_rel: wp.vec3d) -> wp.vec3d:
    """(roll, pitch, yaw) rates [rad/s] from the body rates relative to the frame (p, q, r), body axes:
    singular at pitch +-90 deg (the integrators stop before: STATUS_GIMBAL_LOCK)."""
    sr = wp.sin(e[0])
    cr = wp.cos(e[0])
    yaw_rate = (w_rel[1] * sr + w_rel[2] * cr) / wp.cos(e[1])
    return wp.vec3d(w_rel[0] + yaw_rate * wp.sin(e[1]), w_rel[1] * cr - w_rel[2] * sr, yaw_rate)
