"""avid_warp.attitude_outputs: the 12 intrinsic Euler sequences against scipy, their rates against
finite differences of the angles, the LVLH / RTN / NED frames against their definitions, pymap3d and
coords.cartesian.enu_axes, and attitude relative to those frames along a simulated (J2) orbit against
finite differences of the recorded attitude."""

import warnings

import numpy as np
import pymap3d
import pytest
from scipy.spatial.transform import Rotation

from avid_warp import Body, Box, GravityModel, Simulation
from avid_warp import attitude as att
from avid_warp import attitude_outputs as ao
from avid_warp.coords.cartesian import enu_axes
from avid_warp.frames import Earth

RNG = np.random.default_rng(17)


def _quats(*shape):
    q = RNG.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _wrapped(d):
    """Angle differences [rad] folded into [-pi, pi] (a and c may sit on either side of +-pi)."""
    return np.angle(np.exp(1j * d))


def _fd5(f, h):
    """5-point central difference of samples f (5, ...) spaced h: error O(h^4)."""
    return (f[0] - 8.0 * f[1] + 8.0 * f[3] - f[4]) / (12.0 * h)


# ------------------------------------------------------------------------------- Euler angles
@pytest.mark.parametrize("seq", ao.SEQUENCES)
def test_euler_angles_match_scipy(seq):
    q = _quats(4, 16)  # leading (T, N) axes
    ours = ao.euler_angles(q, seq)
    ref = Rotation.from_quat(q.reshape(-1, 4)).as_euler(seq).reshape(4, 16, 3)
    assert ours.shape == (4, 16, 3)
    assert np.max(np.abs(_wrapped(ours - ref))) < 1e-12
    # scipy's ranges
    assert np.all(np.abs(ours[..., [0, 2]]) <= np.pi)
    lo, hi = (0.0, np.pi) if seq[0] == seq[2] else (-np.pi / 2, np.pi / 2)
    assert np.all((ours[..., 1] >= lo) & (ours[..., 1] <= hi))
    # and the angles rebuild the rotation
    back = Rotation.from_euler(seq, ours.reshape(-1, 3)).as_matrix()
    assert np.allclose(back, att.quat_to_matrix(q.reshape(-1, 4)), atol=1e-14)


@pytest.mark.parametrize("seq", ao.SEQUENCES)
def test_gimbal_lock_follows_scipy_and_rates_are_nan(seq):
    middles = (0.0, np.pi) if seq[0] == seq[2] else (np.pi / 2, -np.pi / 2)
    q = Rotation.from_euler(seq, [[0.7, b, -0.4] for b in middles]).as_quat()
    ours = ao.euler_angles(q, seq)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's "Gimbal lock detected"
        ref = Rotation.from_quat(q).as_euler(seq)
    assert np.max(np.abs(_wrapped(ours - ref))) < 1e-12
    assert np.all(ours[:, 2] == 0.0)
    rates = ao.euler_rates(q, np.array([0.1, -0.2, 0.3]), seq)  # no exception, no warning
    assert np.all(np.isnan(rates))
    # just outside the band the rates are finite
    off = Rotation.from_euler(seq, [[0.7, middles[0] + (1e-5 if seq[0] == seq[2] else -1e-5), -0.4]]).as_quat()
    assert np.all(np.isfinite(ao.euler_rates(off, np.array([0.1, -0.2, 0.3]), seq)))


def test_bad_sequence_and_reference_are_named():
    with pytest.raises(ValueError, match="seq must be one of"):
        ao.euler_angles(_quats(2), "zyx")  # extrinsic (lower case) is not offered
    with pytest.raises(ValueError, match="seq must be one of"):
        ao.euler_rates(_quats(2), np.zeros((2, 3)), "ZZY")
    with pytest.raises(ValueError, match="kind must be"):
        ao.orbit_frame_matrix(np.ones(3), np.array([0.0, 1.0, 0.0]), "VNC")


# ------------------------------------------------------------------------------- Euler rates
@pytest.mark.parametrize("seq", ao.SEQUENCES)
def test_euler_rates_match_finite_differences_of_a_constant_rate_turn(seq):
    """q(t) = q0 (x) exp(omega t) with omega fixed in the body: the body rate is omega at every t."""
    n, h = 32, 1e-3
    q0, omega = _quats(n), RNG.normal(scale=0.5, size=(n, 3))
    t = RNG.uniform(0.0, 10.0, n)
    steps = h * np.arange(-2, 3)[:, None, None]
    q = att.qmul(q0, att.qexp(omega * (t[:, None] + steps)))  # (5, n, 4)
    ang = np.unwrap(ao.euler_angles(q, seq), axis=0)
    fd = _fd5(ang, h)
    rates = ao.euler_rates(q[2], omega, seq)
    b = ang[2, :, 1]
    far = np.cos(b) > 0.05 if seq[0] != seq[2] else np.abs(np.sin(b)) > 0.05  # clear of the singularity
    assert far.sum() > n // 2
    assert np.max(np.abs(rates[far] - fd[far])) < 1e-8 * (1.0 + np.max(np.abs(fd[far])))


def test_zyx_rates_are_the_existing_euler321_rates():
    q, w = _quats(50), RNG.normal(size=(50, 3))
    ours = ao.euler_rates(q, w, "ZYX")[:, ::-1]  # (yaw, pitch, roll) -> (roll, pitch, yaw)
    assert np.allclose(ours, att.euler321_rates(att.euler321_from_quat(q), w), rtol=1e-12, atol=1e-14)
    assert np.allclose(ao.euler_angles(q, "ZYX")[:, ::-1], att.euler321_from_quat(q), atol=1e-14)


# ------------------------------------------------------------------------------- frames
def test_orbit_frames_are_right_handed_and_as_defined():
    r = RNG.normal(size=(20, 3)) * 7e6
    v = RNG.normal(size=(20, 3)) * 7e3
    rhat = r / np.linalg.norm(r, axis=1, keepdims=True)
    h = np.cross(r, v)
    nhat = h / np.linalg.norm(h, axis=1, keepdims=True)
    for kind in ("LVLH", "RTN"):
        m = ao.orbit_frame_matrix(r, v, kind)
        assert np.allclose(np.einsum("nji,njk->nik", m, m), np.eye(3), atol=1e-14)
        assert np.allclose(np.linalg.det(m), 1.0, atol=1e-14)
        q = ao.lvlh_quaternion(r, v) if kind == "LVLH" else ao.rtn_quaternion(r, v)
        assert np.allclose(att.quat_to_matrix(q), m, atol=1e-14)
    rtn, lvlh = ao.orbit_frame_matrix(r, v, "RTN"), ao.orbit_frame_matrix(r, v, "LVLH")
    assert np.allclose(rtn[:, :, 0], rhat, atol=1e-15) and np.allclose(rtn[:, :, 2], nhat, atol=1e-15)
    assert np.all(np.einsum("ni,ni->n", rtn[:, :, 1], v) > 0)  # T points along the motion
    assert np.allclose(lvlh[:, :, 2], -rhat, atol=1e-15) and np.allclose(lvlh[:, :, 1], -nhat, atol=1e-15)
    assert np.allclose(lvlh[:, :, 0], rtn[:, :, 1], atol=1e-15)
    # circular orbit: LVLH x is the velocity direction
    vc = np.cross(nhat, rhat) * 7.5e3
    assert np.allclose(ao.orbit_frame_matrix(r, vc, "LVLH")[:, :, 0], vc / 7.5e3, atol=1e-14)


def test_ned_axes_match_pymap3d_and_enu_axes():
    lla = np.column_stack([RNG.uniform(-1.5, 1.5, 12), RNG.uniform(-3.1, 3.1, 12), RNG.uniform(0, 2e6, 12)])
    x, y, z = pymap3d.geodetic2ecef(lla[:, 0], lla[:, 1], lla[:, 2], deg=False)
    r = np.column_stack([x, y, z])
    lat, lon, _ = pymap3d.ecef2geodetic(x, y, z, deg=False)
    m = ao.ned_matrix(r)
    north = np.column_stack(pymap3d.enu2uvw(0.0, 1.0, 0.0, lat, lon, deg=False))
    east = np.column_stack(pymap3d.enu2uvw(1.0, 0.0, 0.0, lat, lon, deg=False))
    down = np.column_stack(pymap3d.enu2uvw(0.0, 0.0, -1.0, lat, lon, deg=False))
    assert np.allclose(m, np.stack([north, east, down], -1), atol=1e-12)
    for k in range(len(r)):
        enu = enu_axes(lat[k], lon[k])
        assert np.allclose(m[k], enu[:, [1, 0, 2]] * [1.0, 1.0, -1.0], atol=1e-12)
    assert np.allclose(att.quat_to_matrix(ao.ned_quaternion(r)), m, atol=1e-14)
    # a point at rest on the Earth: the NED frame turns at the Earth's rate only
    earth = Earth()
    assert np.allclose(ao.ned_rate(r, np.zeros_like(r), earth=earth), earth.omega_vector, atol=1e-18)


def test_relative_attitude_composes_like_scipy():
    qb, qr = _quats(30), _quats(30)
    rel = ao.attitude_relative(qb, qr)
    ref = (Rotation.from_quat(qr).inv() * Rotation.from_quat(qb)).as_matrix()
    assert np.allclose(att.quat_to_matrix(rel), ref, atol=1e-14)


# ------------------------------------------------------------------------------- along an orbit
R0 = np.array([7.0e6, 0.0, 0.0])
V0 = np.array([0.0, 6500.0, 3800.0])  # inclined ~30 deg: J2 turns the orbit plane
Q0 = np.array([0.1, 0.2, -0.1, 0.97]) / np.linalg.norm([0.1, 0.2, -0.1, 0.97])
H = 0.05  # finite-difference spacing [s]
CENTERS = np.array([150.0, 300.0, 450.0])
TIMES = np.sort((CENTERS[:, None] + H * np.arange(-2, 3)[None, :]).ravel())
FD_TOL = 5e-9  # [rad/s]: 5-point differences at H resolve < 1e-9 here (tumbling at ~0.1 rad/s)


@pytest.fixture(scope="module")
def runs():
    """{frame: (sim, traj)}: one tumbling box on a J2 orbit for 600 s, the same inertial start in ECI and ECF."""
    out = {}
    for frame in ("ECI", "ECF"):
        sim = Simulation(frame, GravityModel.zonal(2), device="cpu", exact="off", rotation="coupled")
        v = V0 if frame == "ECI" else V0 - np.cross(sim.earth.omega_vector, R0)
        sim.add(Body("b", 100.0, shape=Box(1.0, 2.0, 3.0), inertia=(30.0, 50.0, 70.0)), r=R0, v=v, q=Q0,
                omega=(0.02, -0.03, 0.05))
        out[frame] = (sim, sim.run(600.0, rtol=1e-12, atol=1e-12, record_times=TIMES))
    return out


def _stencils(traj, x):
    """Rows of x (T, ...) at the stencil times, as (5, len(CENTERS), ...)."""
    idx = np.searchsorted(traj.t, TIMES)
    assert np.allclose(traj.t[idx], TIMES, atol=1e-9)
    return np.swapaxes(x[idx].reshape((len(CENTERS), 5) + x.shape[1:]), 0, 1)


def _fd_error(traj, angles, rates):
    ang = np.unwrap(_stencils(traj, angles), axis=0)
    return np.max(np.abs(_fd5(ang, H) - _stencils(traj, rates)[2]))


@pytest.mark.parametrize("frame", ["ECI", "ECF"])
@pytest.mark.parametrize("reference", ao.REFERENCES)
def test_relative_rates_match_finite_differences_along_an_orbit(runs, frame, reference):
    sim, traj = runs[frame]
    for seq in ao.SEQUENCES:
        angles, rates = ao.trajectory_attitude(traj, seq, reference, earth=sim.earth)
        assert angles.shape == rates.shape == (len(traj.t), 1, 3)
        assert _fd_error(traj, angles, rates) < FD_TOL, seq


@pytest.mark.parametrize("reference", ["LVLH", "RTN", "NED"])
def test_relative_attitude_does_not_depend_on_the_simulation_frame(runs, reference):
    (sim_i, traj_i), (sim_f, traj_f) = runs["ECI"], runs["ECF"]
    for seq in ("ZYX", "ZXZ"):
        a_i, w_i = ao.trajectory_attitude(traj_i, seq, reference, earth=sim_i.earth)
        a_f, w_f = ao.trajectory_attitude(traj_f, seq, reference, earth=sim_f.earth)
        assert np.max(np.abs(_wrapped(a_i - a_f))) < 1e-8 and np.max(np.abs(w_i - w_f)) < 1e-10


def test_every_frame_rate_term_is_needed(runs):
    """Dropping the J2 out-of-plane term (LVLH), the transport rate (NED) or the Earth's rate (ECF frame)
    breaks the finite-difference agreement by far more than its tolerance."""
    sim, traj = runs["ECI"]
    r, v, q, w = traj.position[:, 0], traj.velocity[:, 0], traj.q[:, 0], traj.omega[:, 0]
    q_rel = ao.attitude_relative(q, ao.lvlh_quaternion(r, v))
    angles = ao.euler_angles(q_rel, "ZYX")
    no_a = ao.euler_rates(q_rel, ao.relative_rate(q, w, ao.orbit_frame_rate(r, v)), "ZYX")
    assert _fd_error(traj, angles[:, None], no_a[:, None]) > 20 * FD_TOL
    sim_f, traj_f = runs["ECF"]
    r_f, v_f, q_f, w_f = traj_f.position[:, 0], traj_f.velocity[:, 0], traj_f.q[:, 0], traj_f.omega[:, 0]
    q_rel = ao.attitude_relative(q_f, ao.ned_quaternion(r_f))
    angles = ao.euler_angles(q_rel, "ZYX")
    earth_only = ao.euler_rates(q_rel, ao.relative_rate(q_f, w_f, sim_f.earth.omega_vector), "ZYX")
    assert _fd_error(traj_f, angles[:, None], earth_only[:, None]) > 20 * FD_TOL
    inertial = ao.euler_rates(q_f, w_f, "ZYX")
    assert _fd_error(traj_f, ao.euler_angles(q_f, "ZYX")[:, None], inertial[:, None]) > 20 * FD_TOL
    with pytest.raises(ValueError, match="reference must be one of"):
        ao.trajectory_attitude(traj, "ZYX", "ENU")


def test_orbit_frame_rate_matches_finite_differences_of_its_axes(runs):
    """dM/dt M^T = [omega]x for the RTN axes M of the recorded J2 orbit (ECI)."""
    _, traj = runs["ECI"]
    r, v, a = traj.position[:, 0], traj.velocity[:, 0], traj.acceleration[:, 0]
    m = ao.orbit_frame_matrix(r, v, "RTN")
    st = _stencils(traj, m)
    skew = np.einsum("kij,klj->kil", _fd5(st, H), st[2])
    omega_fd = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], -1)
    omega = _stencils(traj, ao.orbit_frame_rate(r, v, a))[2]
    assert np.max(np.abs(omega_fd - omega)) < 1e-11
    out_of_plane = np.einsum("ki,ki->k", omega, st[2][:, :, 0])
    assert np.all(np.abs(out_of_plane) > 1e-7)  # the J2 term is there and resolved
