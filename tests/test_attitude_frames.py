"""avid_warp.attitude (quaternion maths) against SciPy, and avid_warp.frames ECI <-> ECF of states."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from avid_warp import attitude as att
from avid_warp.io import recorder as recorder
from avid_warp.frames import Earth, ecf_from_eci, eci_from_ecf, inertial_velocity

RNG = np.random.default_rng(12)
N = 64


def _quats(n=N):
    q = RNG.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_quat_to_matrix_and_back_match_scipy():
    q = _quats()
    m = att.quat_to_matrix(q)
    assert np.allclose(m, Rotation.from_quat(q).as_matrix(), atol=1e-14)
    back = att.matrix_to_quat(m)
    assert np.allclose(np.abs(np.einsum("ni,ni->n", back, q)), 1.0, atol=1e-14)  # same rotation, q or -q
    assert att.quat_to_matrix(q[0]).shape == (3, 3)


def test_qmul_qconj_match_scipy_composition():
    a, b = _quats(), _quats()
    ab = att.qmul(a, b)
    assert np.allclose(Rotation.from_quat(ab).as_matrix(), (Rotation.from_quat(a) * Rotation.from_quat(b)).as_matrix(),
                       atol=1e-14)
    ident = att.qmul(a, att.qconj(a))
    assert np.allclose(ident, [0.0, 0.0, 0.0, 1.0], atol=1e-15)


def test_qexp_and_qaxis_match_scipy_rotvec():
    rv = RNG.normal(size=(N, 3))
    assert np.allclose(att.quat_to_matrix(att.qexp(rv)), Rotation.from_rotvec(rv).as_matrix(), atol=1e-14)
    assert np.array_equal(att.qexp(np.zeros(3)), [0.0, 0.0, 0.0, 1.0])
    angle = RNG.uniform(-7, 7, N)
    for axis in range(3):
        rotvec = np.zeros((N, 3))
        rotvec[:, axis] = angle
        assert np.allclose(att.quat_to_matrix(att.qaxis(angle, axis)), Rotation.from_rotvec(rotvec).as_matrix(),
                           atol=1e-14)
    axes = RNG.integers(0, 3, N)  # one axis per row
    rows = att.qaxis(angle, axes)
    for i in range(N):
        assert np.array_equal(rows[i], att.qaxis(angle[i], axes[i]))


def test_rotate_rotate_inv_match_scipy():
    q, v = _quats(), RNG.normal(size=(N, 3))
    rot = Rotation.from_quat(q)
    assert np.allclose(att.rotate(q, v), rot.apply(v), atol=1e-14)
    assert np.allclose(att.rotate_inv(q, v), rot.apply(v, inverse=True), atol=1e-14)


def test_rate_relative_is_body_rate_minus_frame_rate_in_body_axes():
    q, w = _quats(), RNG.normal(size=(N, 3))
    omega_frame = Earth().omega_vector
    expect = w - Rotation.from_quat(q).apply(omega_frame, inverse=True)
    assert np.allclose(att.rate_relative(q, w, omega_frame), expect, atol=1e-16)
    # bit for bit the expression the recorder and the simulation use today
    assert np.array_equal(att.rate_relative(q, w, omega_frame), w - att.rotate_inv(q, omega_frame))
    assert np.array_equal(att.rate_relative(q, w, np.zeros(3)), w)


def test_qaxis_z_then_q_is_the_recorder_frame_turn():
    """qmul(qaxis(theta, 2), q) equals the recorder's Rz(theta) q (its _quat_rot_z), bit for bit."""
    q = _quats(1000)
    for theta in RNG.uniform(-10, 10, 20):
        c, s = np.cos(0.5 * theta), np.sin(0.5 * theta)
        x, y, z, w = q.T
        ref = np.stack([c * x - s * y, c * y + s * x, c * z + s * w, c * w - s * z], axis=-1)
        assert np.array_equal(att.qmul(att.qaxis(theta, 2), q) + 0.0, ref + 0.0)


# ---------------------------------------------------------------------------- frames
def _ref_eci_from_ecf(t, r, v, a, earth):
    """The recorder's ECF -> ECI of one sample as it stood before frames.py took it over (reference)."""
    rot = earth.ecf_to_eci_matrix(t)
    w = earth.omega_vector
    wr = np.cross(w, r)
    v_in = v + wr
    a_in = a + 2.0 * np.cross(w, v) + np.cross(w, wr)
    return r @ rot.T, v_in @ rot.T, a_in @ rot.T


def _ref_ecf_from_eci(t, r, v, a, earth):
    rot = earth.ecf_to_eci_matrix(t)
    w = earth.omega_vector
    r_f, v_in, a_in = r @ rot, v @ rot, a @ rot
    wr = np.cross(w, r_f)
    v_f = v_in - wr
    a_f = a_in - 2.0 * np.cross(w, v_f) - np.cross(w, wr)
    return r_f, v_f, a_f


def _states(n=N):
    return RNG.normal(size=(n, 3)) * 7e6, RNG.normal(size=(n, 3)) * 7e3, RNG.normal(size=(n, 3)) * 10.0


@pytest.mark.parametrize("earth", [Earth(), Earth.at_epoch(2460000.25), Earth.non_rotating(0.4)])
def test_eci_ecf_bit_for_bit_with_the_recorder(earth):
    r, v, a = _states()
    for t in (0.0, 86400.0 / 7.0, -3.0e5):
        for mine, ref, old in ((eci_from_ecf, _ref_eci_from_ecf, "_eci_from_ecf"),
                               (ecf_from_eci, _ref_ecf_from_eci, "_ecf_from_eci")):
            got = mine(earth, t, r, v, a)
            for x, y in zip(got, ref(t, r, v, a, earth)):
                assert np.array_equal(x, y)
            if hasattr(recorder, old):  # while the recorder keeps its copy
                for x, y in zip(got, getattr(recorder, old)(t, r, v, a, earth)):
                    assert np.array_equal(x, y)


def test_eci_ecf_round_trip_partial_states_and_per_row_times():
    earth = Earth.at_epoch(2460000.25)
    r, v, a = _states()
    t = RNG.uniform(-1e5, 1e5, N)
    back = ecf_from_eci(earth, t, *eci_from_ecf(earth, t, r, v, a))
    for x, y in zip(back, (r, v, a)):
        assert np.allclose(x, y, rtol=0, atol=1e-9 * np.max(np.abs(y)))
    for k in range(N):  # one time per row = that row at its own scalar time
        row = eci_from_ecf(earth, t[k], r[k], v[k], a[k])
        assert all(np.allclose(x[k], y, rtol=0, atol=4e-16 * np.linalg.norm(y))
                   for x, y in zip(eci_from_ecf(earth, t, r, v, a), row))
    r_only = eci_from_ecf(earth, 10.0, r)
    assert r_only[1] is None and r_only[2] is None
    assert np.array_equal(r_only[0], eci_from_ecf(earth, 10.0, r, v)[0])
    with pytest.raises(ValueError, match="needs the velocity"):
        ecf_from_eci(earth, 10.0, r, a=a)


def test_inertial_velocity_is_eci_velocity_in_ecf_axes():
    earth = Earth.at_epoch(2460000.25)
    r, v, _ = _states()
    v_in = inertial_velocity(earth, r, v)
    _, v_eci, _ = eci_from_ecf(earth, 0.0, r, v)
    assert np.allclose(v_in @ earth.ecf_to_eci_matrix(0.0).T, v_eci, rtol=0, atol=1e-9)
    assert np.array_equal(v_in, v + np.cross([0.0, 0.0, earth.omega], r))
