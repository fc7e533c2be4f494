"""Attitude mathematics on the host (NumPy, vectorised): quaternions, rotation matrices, Euler 3-2-1.

The one host home of quaternion maths (issue 12): ``separation``, ``torque_free``, ``coords_frames``,
``recorder`` and ``sim`` call these functions instead of keeping their own copies.

Conventions, every function here:

- Quaternions are scalar-last (x, y, z, w), arrays of shape (..., 4), and rotate body -> frame:
  v_frame = R(q) v_body. "frame" is whatever the quaternion refers to (ECI or ECF in a simulation).
- Composition follows the Hamilton product: ``qmul(a, b)`` is "first b, then a", so a body -> frame
  quaternion turned by a frame rotation p is ``qmul(p, q)`` and a body-side turn d is ``qmul(q, d)``.
- Angles in rad, rates in rad/s. Broadcasting follows NumPy over the leading (...) axes.

Euler 3-2-1 angles (yaw psi about z, then pitch theta about the new y, then roll phi about the new x)
describe the same rotation: R_body_to_frame = Rz(psi) Ry(theta) Rx(phi). Returned as (roll, pitch,
yaw) [rad].

Device twins: Warp's built-ins (``wp.quat_rotate``, ``wp.quat_to_matrix``) and
``kernels/torque_free.py`` (``quat_exp``, ``quat_axis``).
"""

import numpy as np

from ._deprecated import renamed_kwargs


def qmul(a, b):
    """Hamilton product a (x) b of quaternions (..., 4), scalar last (x, y, z, w): rotation b, then a."""
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    v = aw * bv + bw * av + np.cross(av, bv)
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([v, w], axis=-1)


def qconj(a):
    """Conjugate (x, y, z, w) -> (-x, -y, -z, w) of quaternions (..., 4): the inverse rotation of a unit one."""
    return np.concatenate([-a[..., :3], a[..., 3:]], axis=-1)


def qexp(rotvec):
    """Unit quaternions (..., 4) (x, y, z, w) of rotation vectors ``rotvec`` (..., 3) [rad].

    The rotation is by |rotvec| about rotvec / |rotvec|; finite (identity) at rotvec = 0.
    """
    theta = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half_sinc = 0.5 * np.sinc(theta / (2.0 * np.pi))  # sin(theta/2) / theta, finite at 0
    return np.concatenate([rotvec * half_sinc, np.cos(0.5 * theta)], axis=-1)


def qaxis(angle, axis):
    """Quaternions (..., 4) (x, y, z, w) of rotations by ``angle`` [rad] (...) about coordinate axis ``axis``.

    ``axis`` is 0, 1 or 2 (x, y, z), a scalar or an int array broadcasting with ``angle`` (one axis per
    row). Positive angles turn counter-clockwise seen from the axis' tip (right-hand rule).
    """
    angle = np.asarray(angle, dtype=np.float64)
    axis = np.asarray(axis)
    shape = np.broadcast_shapes(angle.shape, axis.shape)
    q = np.zeros(shape + (4,))
    sin_half = np.broadcast_to(np.sin(0.5 * angle), shape)
    np.put_along_axis(q, np.broadcast_to(axis, shape)[..., None], sin_half[..., None], axis=-1)
    q[..., 3] = np.cos(0.5 * angle)
    return q


def rotate(q, v):
    """R(q) v: vectors ``v`` (..., 3) in body axes -> frame axes, for body -> frame quaternions q (..., 4).

    Uses the cross-product form v + 2 w (u x v) + 2 u x (u x v) (u = vector part, w = scalar part), so
    q need not be turned into a matrix.
    """
    qv, qw = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(qv, v)
    return v + qw * t + np.cross(qv, t)


def rotate_inv(q, vec):
    """R(q)^T vec: frame -> body components of ``vec`` (..., 3) for body -> frame quaternions q (..., 4)."""
    m = quat_to_matrix(q)
    return np.einsum("...ji,...j->...i", m, vec)


@renamed_kwargs(omega_body="omega")
def rate_relative(q, omega, omega_frame):
    """Body rate relative to a rotating frame, in body axes [rad/s]: omega - R(q)^T omega_frame.

    q (..., 4): body -> frame quaternions (x, y, z, w); omega (..., 3): inertial angular velocity of
    the body in body axes [rad/s]; omega_frame (..., 3) or (3,): inertial angular velocity of the
    frame in frame axes [rad/s] (``Earth.omega_vector`` for ECF; zero for ECI, where the result is
    omega). These are the (p, q, r) that ``euler321_rates`` takes (``omega_body=`` is the deprecated
    keyword). Device twin: ``kernels/attitude.py`` (omega_rel of the attitude equation in ECF).
    """
    return omega - rotate_inv(q, omega_frame)


def quat_to_matrix(q):
    """Rotation matrices body -> frame, shape (..., 3, 3), of quaternions (..., 4) (x, y, z, w).

    A single quaternion (4,) gives one (3, 3) matrix. The quaternion is assumed unit (not normalised).
    """
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quat(m):
    """Unit quaternions (..., 4) (x, y, z, w) of rotation matrices (..., 3, 3) (Shepperd's branch choice).

    Inverse of ``quat_to_matrix`` up to the sign of q (q and -q are the same rotation); the branch with
    the largest of 4 x^2, 4 y^2, 4 z^2, 4 w^2 is taken for accuracy, and the result is normalised.
    """
    m = np.asarray(m, dtype=np.float64)
    tr = np.trace(m, axis1=-2, axis2=-1)
    diag = np.diagonal(m, axis1=-2, axis2=-1)
    # 4 candidate magnitudes 4 x^2, 4 y^2, 4 z^2, 4 w^2; take the largest for accuracy
    cand = np.stack([1 + 2 * diag[..., 0] - tr, 1 + 2 * diag[..., 1] - tr, 1 + 2 * diag[..., 2] - tr, 1 + tr], -1)
    k = np.argmax(cand, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], -1)[..., 0], 1e-300))
    x = np.select([k == 0, k == 1, k == 2, k == 3], [0.25 * s, (m[..., 0, 1] + m[..., 1, 0]) / s,
                  (m[..., 0, 2] + m[..., 2, 0]) / s, (m[..., 2, 1] - m[..., 1, 2]) / s])
    y = np.select([k == 0, k == 1, k == 2, k == 3], [(m[..., 0, 1] + m[..., 1, 0]) / s, 0.25 * s,
                  (m[..., 1, 2] + m[..., 2, 1]) / s, (m[..., 0, 2] - m[..., 2, 0]) / s])
    z = np.select([k == 0, k == 1, k == 2, k == 3], [(m[..., 0, 2] + m[..., 2, 0]) / s,
                  (m[..., 1, 2] + m[..., 2, 1]) / s, 0.25 * s, (m[..., 1, 0] - m[..., 0, 1]) / s])
    w = np.select([k == 0, k == 1, k == 2, k == 3], [(m[..., 2, 1] - m[..., 1, 2]) / s,
                  (m[..., 0, 2] - m[..., 2, 0]) / s, (m[..., 1, 0] - m[..., 0, 1]) / s, 0.25 * s])
    q = np.stack([x, y, z, w], -1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def euler321_from_quat(q):
    """(roll, pitch, yaw) [rad] of body -> frame quaternions (..., 4); pitch in [-pi/2, pi/2]."""
    m = quat_to_matrix(q)
    yaw = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    pitch = np.arcsin(np.clip(-m[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(m[..., 2, 1], m[..., 2, 2])
    return np.stack([roll, pitch, yaw], -1)


def euler321_rates(euler, w_rel_body):
    """(roll, pitch, yaw) rates [rad/s] from body rates relative to the frame (p, q, r) [rad/s].

    ``w_rel_body`` is ``rate_relative(q, omega, omega_frame)``. Singular at pitch = +-90 deg
    (gimbal lock), where the yaw and roll rates are undefined (inf).
    """
    roll, pitch = euler[..., 0], euler[..., 1]
    p, qq, r = np.moveaxis(w_rel_body, -1, 0)
    sr, cr = np.sin(roll), np.cos(roll)
    cp = np.cos(pitch)
    with np.errstate(divide="ignore", invalid="ignore"):
        yaw_rate = (qq * sr + r * cr) / cp
    roll_rate = p + yaw_rate * np.sin(pitch)
    pitch_rate = qq * cr - r * sr
    return np.stack([roll_rate, pitch_rate, yaw_rate], -1)
