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
