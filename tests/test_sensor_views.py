"""Sensor views (avid_warp.coords.sensors): RAE against pymap3d, analytic rates against central
differences of an analytically moved Kepler orbit, flags and NaN at the undefined points (behind the
face, zenith, below the mask, Earth shadow), aspect angles against a scipy-built attitude."""

import datetime as dt

import numpy as np
import pytest

from avid_warp.coords.sensors import SensorSite, face_from_boresight, sensor_view, trajectory_views
from avid_warp.environment import body_positions
from avid_warp.frames import Earth, ecf_from_eci
from avid_warp.trajectory import Trajectory
from helpers import MU, elements_to_state

SITE = SensorSite(np.radians(42.6), np.radians(-71.5), 120.0, elevation_mask=np.radians(5.0))


def _enu_to_ecf(site, enu):
    """ECF points of ENU offsets (..., 3) from the site (pymap3d, independent of the package)."""
    pm = pytest.importorskip("pymap3d")
    x, y, z = pm.enu2ecef(enu[..., 0], enu[..., 1], enu[..., 2], site.lat, site.lon, site.h, deg=False)
    return np.stack([x, y, z], axis=-1)


def _kepler_ecf(t, earth, elements=(7.2e6, 0.05, np.radians(51.6), np.radians(280.0), np.radians(30.0))):
    """ECF states (len(t), 3) of a two-body orbit moved analytically (Kepler's equation by Newton)."""
    a, e, inc, raan, argp = elements
    n = np.sqrt(MU / a**3)
    rs, vs = [], []
    for tk in np.atleast_1d(t):
        m = n * tk
        big_e = m
        for _ in range(50):
            big_e -= (big_e - e * np.sin(big_e) - m) / (1.0 - e * np.cos(big_e))
        nu = 2.0 * np.arctan2(np.sqrt(1 + e) * np.sin(big_e / 2), np.sqrt(1 - e) * np.cos(big_e / 2))
        r, v = elements_to_state(a, e, inc, raan, argp, nu)
        rf, vf, _ = ecf_from_eci(earth, tk, r, v)
        rs.append(rf)
        vs.append(vf)
    return np.array(rs), np.array(vs)


def test_rae_matches_pymap3d():
    pm = pytest.importorskip("pymap3d")
    rng = np.random.default_rng(17)
    r = rng.normal(size=(4, 5, 3)) * 4e6 + np.array([1.5e6, -4.5e6, 4.3e6])
    view = sensor_view(SITE, r, np.zeros_like(r))
    az, el, srange = pm.ecef2aer(r[..., 0], r[..., 1], r[..., 2], SITE.lat, SITE.lon, SITE.h, deg=False)
    assert view["range"].shape == (4, 5)
    np.testing.assert_allclose(view["range"], srange, atol=1e-6, rtol=0)  # pymap3d: same formulas, 4e-9 m
    np.testing.assert_allclose(view["elevation"], el, atol=1e-9, rtol=0)
    daz = np.angle(np.exp(1j * (view["azimuth"] - az)))
    np.testing.assert_allclose(daz, 0.0, atol=1e-9)
    assert np.all((view["azimuth"] >= 0.0) & (view["azimuth"] < 2 * np.pi))
    np.testing.assert_array_equal(view["visible_horizon"], el >= np.radians(5.0))


def test_rates_match_central_differences_of_a_kepler_orbit():
    earth = Earth(theta_epoch=0.3)
    face = SensorSite(SITE.lat, SITE.lon, SITE.h, face=(np.radians(200.0), np.radians(40.0)))
    times = np.array([0.0, 700.0, 1500.0, 2600.0, 4100.0])
    h = 0.01
    r0, v0 = _kepler_ecf(times, earth)
    view = sensor_view(face, r0, v0)
    plus = sensor_view(face, *_kepler_ecf(times + h, earth))
    minus = sensor_view(face, *_kepler_ecf(times - h, earth))

    def fd(key, wrap=False):
        d = plus[key] - minus[key]
        return (np.angle(np.exp(1j * d)) if wrap else d) / (2 * h)

    np.testing.assert_allclose(view["range_rate"], fd("range"), atol=1e-5, rtol=0)
    np.testing.assert_allclose(view["azimuth_rate"], fd("azimuth", wrap=True), atol=1e-10, rtol=0)
    np.testing.assert_allclose(view["elevation_rate"], fd("elevation"), atol=1e-10, rtol=0)
    front = np.isfinite(view["u"])
    assert front.any() and (~front).any()  # both sides of the face are exercised
    for key in ("u", "v"):
        np.testing.assert_allclose(view[key + "_rate"][front], fd(key)[front], atol=1e-10, rtol=1e-7)
    assert np.all(np.isnan(view["u_rate"][~front]))


def test_object_behind_the_face_gives_a_flag_and_nan_not_an_error():
    site = SensorSite(SITE.lat, SITE.lon, SITE.h, face=(0.0, np.radians(30.0)), fov_u=0.5, fov_v=0.5)
    # ENU offsets: on the boresight, behind it (south, high), in front but outside |u| <= 0.5, at the site
    bore = np.array([0.0, np.cos(np.radians(30.0)), np.sin(np.radians(30.0))])
    enu = np.array([1e6 * bore, [0.0, -8e5, 6e5], 1e6 * (bore + np.array([1.0, 0.0, 0.0])), [0.0, 0.0, 0.0]])
    r = _enu_to_ecf(site, enu)
    r[3] = site.r_ecf
    view = sensor_view(site, r, np.zeros_like(r))
    np.testing.assert_array_equal(view["in_fov"], [True, False, False, False])
    np.testing.assert_allclose([view["u"][0], view["v"][0]], 0.0, atol=1e-9)
    assert np.isnan(view["u"][1]) and np.isnan(view["v"][1]) and np.isnan(view["v_rate"][1])
    assert view["visible_horizon"][1] and not view["visible"][1]
    assert abs(view["u"][2] - 1.0 / np.sqrt(2.0)) < 1e-9  # right of the boresight: +u (module docstring)
    at_site = [view[k][3] for k in ("elevation", "range_rate", "u", "v")]  # the object at the site: NaN
    assert view["range"][3] == 0.0 and np.all(np.isnan(at_site)) and not view["visible"][3]
    m = face_from_boresight(0.0, np.radians(30.0))
    np.testing.assert_allclose(m.T @ m, np.eye(3), atol=1e-15)
    assert np.linalg.det(m) > 0.0


def test_zenith_gives_nan_azimuth_and_below_mask_flag():
    enu = np.array([[0.0, 0.0, 5e5], [1e6, 0.0, 1e6 * np.tan(np.radians(4.0))], [1e6, 0.0, 1e6 * np.tan(np.radians(6.0))]])
    r = _enu_to_ecf(SITE, enu)
    v = np.tile([100.0, -50.0, 7000.0], (3, 1))
    view = sensor_view(SITE, r, v)
    assert np.isnan(view["azimuth"][0]) and np.isnan(view["azimuth_rate"][0]) and np.isnan(view["elevation_rate"][0])
    assert abs(view["elevation"][0] - np.pi / 2) < 1e-9 and abs(view["range"][0] - 5e5) < 1e-6
    np.testing.assert_array_equal(view["visible_horizon"], [True, False, True])
    np.testing.assert_allclose(view["elevation"][1:], np.radians([4.0, 6.0]), atol=1e-9)
    np.testing.assert_array_equal(view["in_fov"], True)  # no face: every direction
    np.testing.assert_array_equal(view["visible"], [True, False, True])


def test_sunlit_flag_of_an_object_behind_the_earth():
    sun = np.array([1.496e11, 0.0, 0.0])
    # behind the Earth on the anti-Sun line; beside the shadow; inside the cylinder but in the conical
    # penumbra zone far out (cylindrical: dark; conical: lit, since the umbra ends at ~1.4e9 m)
    r = np.array([[-7.0e6, 0.0, 0.0], [-7.0e6, 0.0, 7.0e6], [-3.0e9, 6.0e6, 0.0], [7.0e6, 0.0, 0.0]])
    cyl = sensor_view(SITE, r, np.zeros_like(r), sun_ecf=sun, shadow="cylindrical")
    con = sensor_view(SITE, r, np.zeros_like(r), sun_ecf=sun)
    np.testing.assert_array_equal(cyl["sunlit"], [False, True, False, True])
    np.testing.assert_array_equal(con["sunlit"], [False, True, True, True])
    assert con["sun_fraction"][0] == 0.0 and con["sun_fraction"][3] == 1.0 and 0.0 < con["sun_fraction"][2] < 1.0
    assert not np.any(con["visible"] & ~con["sunlit"])
    assert "sunlit" not in sensor_view(SITE, r, np.zeros_like(r))


def test_aspect_angles_of_a_constructed_attitude():
    rot = pytest.importorskip("scipy.spatial.transform").Rotation
    enu = np.array([[3e5, 8e5, 6e5], [-5e5, -2e5, 9e5]])
    r = _enu_to_ecf(SITE, enu)
    want_az, want_el = np.radians([35.0, -120.0]), np.radians([20.0, -45.0])
    d_body = np.stack([np.cos(want_el) * np.cos(want_az), np.cos(want_el) * np.sin(want_az), np.sin(want_el)], -1)
    d_ecf = SITE.r_ecf - r
    d_ecf /= np.linalg.norm(d_ecf, axis=1, keepdims=True)
    q = np.array([rot.align_vectors(d_ecf[k:k + 1], d_body[k:k + 1])[0].as_quat() for k in range(2)])
    view = sensor_view(SITE, r, np.zeros_like(r), q_body_to_ecf=q)
    np.testing.assert_allclose(view["aspect_azimuth"], want_az, atol=1e-9)
    np.testing.assert_allclose(view["aspect_elevation"], want_el, atol=1e-9)
    np.testing.assert_allclose(view["los_body"], d_body, atol=1e-9)


def test_trajectory_views_of_an_eci_trajectory():
    earth = Earth(theta_epoch=1.1)
    times = np.array([0.0, 600.0, 1200.0])
    traj = Trajectory("ECI", ["a", "b"])
    rot = pytest.importorskip("scipy.spatial.transform").Rotation
    q_eci = rot.from_euler("zyx", [[0.3, -0.2, 1.0], [2.0, 0.4, -0.5]]).as_quat()
    rows = []
    for tk in times:
        ra, va = elements_to_state(7.0e6, 0.01, np.radians(60.0), 0.2, 0.0, 7.3e-4 * tk)
        rb, vb = elements_to_state(2.6e7, 0.6, np.radians(63.4), 1.0, np.radians(270.0), 0.5 + 1e-4 * tk)
        r, v = np.array([ra, rb]), np.array([va, vb])
        rows.append((tk, r, v))
        z = np.zeros((2, 3))
        traj.append(tk, position=r, velocity=v, acceleration=z, euler_321=z, euler_rates=z,
                    angular_acceleration=z, q=q_eci, omega=z, active=np.array([True, tk < 1000.0]))
    epoch = dt.datetime(2024, 6, 21, 12, 0, 0)
    view = trajectory_views(traj, SITE, earth=earth, epoch=epoch)
    assert view["range"].shape == (3, 2) and view["los_body"].shape == (3, 2, 3)
    assert np.isnan(view["range"][2, 1]) and not view["visible"][2, 1]  # inactive: NaN, False
    for k, (tk, r, v) in enumerate(rows):
        rf, vf, _ = ecf_from_eci(earth, tk, r, v)
        m = earth.ecf_to_eci_matrix(tk).T @ rot.from_quat(q_eci).as_matrix()
        q_ecf = rot.from_matrix(m).as_quat()
        ref = sensor_view(SITE, rf, vf, q_body_to_ecf=q_ecf, t=tk, epoch=epoch, earth=earth)
        n = 2 if tk < 1000.0 else 1
        for key in ("range", "elevation", "range_rate", "elevation_rate", "aspect_azimuth", "sun_fraction"):
            np.testing.assert_allclose(view[key][k, :n], ref[key][:n], rtol=1e-12, atol=1e-9)
    # the analytic Sun at the June solstice, noon UTC: Sun's ECF direction near lat +23.4 deg
    sun_eci = body_positions(epoch, [0.0], "sun")
    assert abs(np.degrees(np.arcsin(sun_eci[0, 2] / np.linalg.norm(sun_eci[0]))) - 23.44) < 0.05


def test_bad_site_inputs_name_the_field():
    with pytest.raises(ValueError, match="SensorSite.lat"):
        SensorSite(2.0, 0.0)
    with pytest.raises(ValueError, match="SensorSite.fov_u"):
        SensorSite(0.1, 0.2, fov_u=0.3)
    with pytest.raises(ValueError, match="SensorSite.face"):
        SensorSite(0.1, 0.2, face=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="shadow"):
        sensor_view(SITE, np.ones(3) * 7e6, np.zeros(3), sun_ecf=np.ones(3), shadow="umbra")


def test_trajectory_views_of_a_simulated_pass_match_pymap3d():
    """A real ECI run (J2, 10 min, record_times) seen from a site under its track: RAE against
    pymap3d.ecef2aer of the states turned to ECF here, and the range rate against the differences of
    the range at close measurement times."""
    import pymap3d

    from avid_warp import Body, GravityModel, Simulation, Sphere

    lat, lon = np.radians(10.0), np.radians(35.0)
    site = SensorSite(lat, lon, 100.0, elevation_mask=np.radians(5.0))
    sim = Simulation("ECI", GravityModel.zonal(2), device="cpu", attitude=False)
    r, v = elements_to_state(6.9e6, 0.001, np.radians(51.6), np.radians(30.0), 0.0, 0.0)
    sim.add(Body("sat", 10.0, shape=Sphere(0.2)), r=r, v=v)
    times = np.concatenate([np.arange(30.0, 600.0, 30.0), [299.95, 300.05]])
    traj = sim.run(600.0, record_times=np.sort(times), rtol=1e-12, atol=1e-6)
    views = trajectory_views(traj, site, earth=sim.earth)
    r_ecf = np.array([ecf_from_eci(sim.earth, tk, traj.position[k], traj.velocity[k])[0]
                      for k, tk in enumerate(traj.t)])
    az, el, rng = pymap3d.ecef2aer(r_ecf[..., 0], r_ecf[..., 1], r_ecf[..., 2], 10.0, 35.0, 100.0)
    np.testing.assert_allclose(views["range"], rng, rtol=0.0, atol=1e-6)
    np.testing.assert_allclose(views["elevation"], np.radians(el), rtol=0.0, atol=1e-9)
    k = int(np.argmin(np.abs(traj.t - 300.0)))  # 299.95, 300, 300.05 s: central difference of the range
    rate = (views["range"][k + 1, 0] - views["range"][k - 1, 0]) / 0.1
    assert views["range_rate"][k, 0] == pytest.approx(rate, abs=2e-3)
    assert np.array_equal(views["visible_horizon"], views["elevation"] >= np.radians(5.0))
