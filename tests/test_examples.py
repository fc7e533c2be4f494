"""The scenario examples, run small: ECF launch against the ballistic parabola (non-rotating Earth) and an
independent scipy integration of the rotating-frame equations; the tumbling rocket body's angular momentum
(constant without torque, changed by the integral of an independently computed gravity-gradient torque
with it, Euler's equations at every sample); the debris field's count, altitudes, spread and the
invariants of an axisymmetric field (energy with J2..J6 from assets/zonal_J.csv, z angular momentum)."""

import importlib.util
import os

import numpy as np
import pymap3d
import pytest
from scipy.integrate import simpson, solve_ivp
from scipy.special import eval_legendre

from avid_warp import attitude as att

from helpers import MU, R_EARTH, elements_to_state

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OMEGA_EARTH = 7.2921150e-5  # WGS84 [rad/s]
G0 = 9.80665


def example(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", os.path.join(ROOT, "examples", f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ---------------------------------------------------------------------------------------------
# launch in ECF


def launch_initial():
    """r0 [m], v0 [m/s], g [m/s^2] in ECF of the scenario's launch, from pymap3d."""
    lat, lon, h = 28.5729, -80.6490, 3.0
    r0 = np.array(pymap3d.geodetic2ecef(lat, lon, h))
    v0 = np.array(pymap3d.enu2uvw(150.0, 60.0, 900.0, lat, lon))
    up = np.array(pymap3d.enu2uvw(0.0, 0.0, 1.0, lat, lon))
    return r0, v0, -G0 * up


def test_launch_without_rotation_is_the_parabola():
    data = example("launch_ecf").run(duration=60.0, record_every=5.0, rotating=False, device="cpu")
    traj = data["traj"]
    r0, v0, g = launch_initial()
    t = traj.t[:, None]
    np.testing.assert_allclose(traj.position[:, 0], r0 + v0 * t + 0.5 * g * t**2, rtol=0, atol=1e-5)
    np.testing.assert_allclose(traj.velocity[:, 0], v0 + g * t, rtol=0, atol=1e-8)
    np.testing.assert_allclose(traj.acceleration[:, 0], np.broadcast_to(g, (len(t), 3)), rtol=0, atol=1e-9)
    # up in the site's ENU axes: v_up t - g t^2 / 2
    np.testing.assert_allclose(data["enu"][:, 0, 2], 900.0 * traj.t - 0.5 * G0 * traj.t**2, rtol=0, atol=1e-5)


def test_launch_with_rotation_matches_scipy_in_the_rotating_frame():
    traj = example("launch_ecf").run(duration=60.0, record_every=10.0, rotating=True, device="cpu")["traj"]
    r0, v0, g = launch_initial()
    w = np.array([0.0, 0.0, OMEGA_EARTH])

    def rhs(_, y):
        r, v = y[:3], y[3:]
        return np.concatenate([v, g - 2.0 * np.cross(w, v) - np.cross(w, np.cross(w, r))])

    ref = solve_ivp(rhs, (0.0, 60.0), np.concatenate([r0, v0]), method="DOP853", t_eval=traj.t,
                    rtol=1e-13, atol=1e-9).y.T
    np.testing.assert_allclose(traj.position[:, 0], ref[:, :3], rtol=0, atol=1e-3)
    np.testing.assert_allclose(traj.velocity[:, 0], ref[:, 3:], rtol=0, atol=1e-6)
    parabola = r0 + v0 * 60.0 + 0.5 * g * 60.0**2
    assert np.linalg.norm(traj.position[-1, 0] - parabola) > 50.0  # Coriolis + centrifugal are present


# ---------------------------------------------------------------------------------------------
# tumbling rocket body


def gradient_torque_body(r_eci, q, inertia):
    """3 mu / r^5 (r_b x I r_b) [N m] in body axes, r_b = R(q)^T r_eci (point-mass mu)."""
    r_b = np.einsum("tji,tj->ti", att.quat_to_matrix(q), r_eci)
    r = np.linalg.norm(r_b, axis=1, keepdims=True)
    return 3.0 * MU / r**5 * np.cross(r_b, inertia * r_b)


def test_rocket_body_without_torque_keeps_energy_and_momentum():
    data = example("tumbling_rocket_body").run(duration=600.0, record_every=60.0, gradient_torque=False, device="cpu")
    h, e = data["h_eci"][:, 0], data["rot_energy"][:, 0]
    np.testing.assert_allclose(data["traj"].omega[0, 0], np.radians([10.0, 0.5, 2.0]), rtol=1e-15)
    assert np.max(np.abs(e - e[0])) < 1e-11 * e[0]
    assert np.max(np.linalg.norm(h - h[0], axis=1)) < 1e-11 * np.linalg.norm(h[0])
    # the body really tumbles: its axes turn through many revolutions
    assert len(np.unique(np.round(data["traj"].q[:, 0, 3], 3))) > 5


def test_rocket_body_momentum_changes_by_the_torque_integral():
    data = example("tumbling_rocket_body").run(duration=120.0, record_every=1.0, device="cpu")
    traj, inertia = data["traj"], data["inertia"][0]
    q, w = traj.q[:, 0], traj.omega[:, 0]
    tau_b = gradient_torque_body(traj.position[:, 0], q, inertia)
    assert np.max(np.linalg.norm(tau_b, axis=1)) > 0.01  # [N m]: a real torque
    # Euler's equations at every sample: I w_dot + w x I w = tau
    lhs = inertia * traj.angular_acceleration[:, 0] + np.cross(w, inertia * w)
    np.testing.assert_allclose(lhs, tau_b, rtol=0, atol=1e-8 * np.max(np.abs(tau_b)))
    # inertial angular momentum: dH/dt = R(q) tau_b
    tau_eci = np.einsum("tij,tj->ti", att.quat_to_matrix(q), tau_b)
    dh = data["h_eci"][-1, 0] - data["h_eci"][0, 0]
    integral = simpson(tau_eci, x=traj.t, axis=0)
    assert np.linalg.norm(dh) > 1.0  # [kg m^2/s]
    np.testing.assert_allclose(dh, integral, rtol=0, atol=1e-4 * np.linalg.norm(dh))


# ---------------------------------------------------------------------------------------------
# debris field


def zonal_energy(r, v):
    """Specific energy [J/kg] under J2..J6 (assets/zonal_J.csv, EGM2008), independent Legendre sum."""
    table = np.loadtxt(os.path.join(ROOT, "assets", "zonal_J.csv"), delimiter=",", skiprows=1)
    rn = np.linalg.norm(r, axis=-1)
    s = r[..., 2] / rn
    u = 1.0
    for row in table[table[:, 0] <= 6]:
        n, j_n = int(row[0]), row[2]
        u = u - j_n * (R_EARTH / rn) ** n * eval_legendre(n, s)
    return 0.5 * np.sum(v * v, axis=-1) - MU / rn * u


def test_debris_field_small():
    n = 200
    data = example("debris_field").run(n, duration=960.0, record_every=480.0, device="cpu")
    traj = data["traj"]
    assert traj.position.shape == (3, n + 1, 3) and traj.names[0] == "sat" and traj.names[1] == "debris_0"
    assert np.all(traj.active)
    assert 300e3 < data["altitude"].min() and data["altitude"].max() < 1000e3
    # the satellite and the cloud's parent from the file's elements (independent conversion)
    deg = np.radians
    r_sat, v_sat = elements_to_state(6978137.0, 0.001, deg(97.8), deg(30.0), deg(90.0), 0.0)
    np.testing.assert_allclose(traj.position[0, 0], r_sat, rtol=1e-14, atol=1e-7)
    np.testing.assert_allclose(traj.velocity[0, 0], v_sat, rtol=1e-14, atol=1e-10)
    r_p, v_p = elements_to_state(6978137.0, 0.001, deg(97.8), deg(30.0), deg(90.0), deg(0.5))
    dr, dv = traj.position[0, 1:] - r_p, traj.velocity[0, 1:] - v_p
    np.testing.assert_allclose(dr.std(axis=0), 20e3, rtol=0.15)
    np.testing.assert_allclose(dv.std(axis=0), 10.0, rtol=0.15)
    assert np.all(np.abs(dr.mean(axis=0)) < 4 * 20e3 / np.sqrt(n))
    # invariants of an axisymmetric field in the inertial frame
    e = zonal_energy(traj.position, traj.velocity)
    np.testing.assert_allclose(e, np.broadcast_to(e[0], e.shape), rtol=1e-10)
    h_z = np.cross(traj.position, traj.velocity)[..., 2]
    np.testing.assert_allclose(h_z, np.broadcast_to(h_z[0], h_z.shape), rtol=1e-10)
    # debris tumble (omega_sigma 3 deg/s) and random attitudes
    assert np.degrees(traj.omega[0, 1:]).std() == pytest.approx(3.0, rel=0.15)
    assert abs(traj.q[0, 1:, 3].mean()) < 0.2


# ---------------------------------------------------------------------------------------------
# the README's first example


def test_leo_debris_keeps_the_zonal_invariants():
    n = 24
    sim, traj = example("leo_debris").run(n, 0.25, device="cpu", record_every=300.0)
    assert traj.position.shape == (4, n + 1, 3) and np.all(traj.active)
    assert traj.names[0] == "sat" and sim.population.obj_count == n + 1
    np.testing.assert_allclose(traj.t, [0.0, 300.0, 600.0, 900.0], rtol=0, atol=1e-9)
    # orbits from the shell generator: perigee and apogee inside 300 km * (1 - 0.01) .. 1200 km * (1 + 0.01)
    r = np.linalg.norm(traj.position, axis=-1)
    assert 6378137.0 + 220e3 < r.min() and r.max() < 6378137.0 + 1280e3
    # energy (J2..J6, independent Legendre sum) and the z angular momentum of an axisymmetric field
    e = zonal_energy(traj.position, traj.velocity)
    np.testing.assert_allclose(e, np.broadcast_to(e[0], e.shape), rtol=1e-10)
    h_z = np.cross(traj.position, traj.velocity)[..., 2]
    np.testing.assert_allclose(h_z, np.broadcast_to(h_z[0], h_z.shape), rtol=1e-10)
    # no torque: spheres and the box spinning about a principal axis keep their body rates
    np.testing.assert_allclose(traj.omega, np.broadcast_to(traj.omega[0], traj.omega.shape),
                               rtol=0, atol=1e-13)
    np.testing.assert_allclose(traj.omega[0, 0], [0.0, 0.0, 0.001], rtol=0, atol=0)
    assert np.std(traj.omega[0, 1:]) == pytest.approx(0.05, rel=0.3)
