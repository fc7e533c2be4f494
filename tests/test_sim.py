"""Integration of translation and attitude: conservation laws, convergence order, closed forms."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import avid_warp
from avid_warp import Body, Box, GravityModel, Simulation, Sphere
from avid_warp.attitude import quat_to_matrix

from helpers import MU, R_EARTH, elements_to_state, state_to_raan_argp

SAT = Body("sat", 500.0, shape=Sphere(1.0))
J2_EGM2008 = 1.082626173852223e-03  # unnormalised J2 of EGM2008 (tide-free), assets/zonal_J.csv


def two_body_sim(device, *, attitude=False, e=0.1, a=7000e3, exact="off"):
    # a textbook orbit whose periapsis (6300 km) lies inside the Earth: a test of the mathematics, so the
    # surface check is off (min_altitude=None)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=attitude, exact=exact,
                     min_altitude=None)
    r, v = elements_to_state(a, e, 0.5, 0.3, 0.2, 0.0)
    sim.add(SAT, r=r, v=v)
    return sim, 2 * np.pi * np.sqrt(a**3 / MU)


def energy_and_h(traj):
    r, v = traj.position[:, 0], traj.velocity[:, 0]
    energy = 0.5 * np.sum(v * v, 1) - MU / np.linalg.norm(r, axis=1)
    h = np.linalg.norm(np.cross(r, v), axis=1)
    return energy, h


def test_two_body_adaptive_conserves_energy_and_momentum(device):
    sim, period = two_body_sim(device)
    traj = sim.run(10 * period, rtol=1e-13, atol=1e-12, record_every=period)
    energy, h = energy_and_h(traj)
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-10
    assert np.max(np.abs(h / h[0] - 1)) < 1e-10
    # after whole periods the orbit closes on itself (no precession in two-body motion)
    assert np.linalg.norm(traj.position[-1, 0] - traj.position[0, 0]) < 1e-2
    assert traj.propagator[0] == "dop853" and traj.steps[0] > 0


def test_rk4_converges_at_fourth_order(device):
    errors = []
    for dt in (60.0, 30.0, 15.0):
        sim, period = two_body_sim(device)
        ref, _ = two_body_sim(device)
        span = 3600.0
        traj = sim.run(span, integrator="rk4", dt=dt)
        exact = ref.run(span, rtol=1e-14, atol=1e-12)
        errors.append(np.linalg.norm(traj.position[-1, 0] - exact.position[-1, 0]))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 14.0) & (ratios < 18.0)), (errors, ratios)


@pytest.mark.parametrize("inc_deg", [28.5, 51.6, 97.8])
def test_j2_secular_rates_of_node_and_perigee(device, inc_deg):
    gravity = GravityModel.zonal(2)
    sim = Simulation("ECI", gravity, device=device, attitude=False)
    a, e, inc = 7000e3, 0.01, np.radians(inc_deg)
    r, v = elements_to_state(a, e, inc, 0.4, 0.5, 0.0, mu=gravity.mu)
    sim.add(SAT, r=r, v=v)
    days = 10
    traj = sim.run(days * 86400.0, rtol=1e-11, atol=1e-9, record_every=300.0)
    raan, argp = state_to_raan_argp(traj.position[:, 0], traj.velocity[:, 0], mu=gravity.mu)
    t = traj.t
    raan_rate = np.polyfit(t, raan, 1)[0]
    argp_rate = np.polyfit(t, argp, 1)[0]
    j2 = J2_EGM2008
    n = np.sqrt(gravity.mu / a**3)
    p = a * (1 - e * e)
    k = 1.5 * n * j2 * (gravity.radius / p) ** 2
    assert raan_rate == pytest.approx(-k * np.cos(inc), rel=0.01)
    assert argp_rate == pytest.approx(0.5 * k * (5 * np.cos(inc) ** 2 - 1), rel=0.01)


def inertial_angular_momentum(traj, inertia):
    q, w = traj.q[:, 0], traj.omega[:, 0]
    return np.einsum("tij,tj->ti", quat_to_matrix(q), inertia * w)


@pytest.mark.parametrize("rotation,exact", [("coupled", "off"), ("split", "off"), ("split", "auto")])
def test_torque_free_body_keeps_energy_and_angular_momentum(device, rotation, exact):
    inertia = np.array([10.0, 20.0, 30.0])
    body = Body("box", 100.0, shape=Box(1.0, 1.0, 1.0), inertia=inertia)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, rotation=rotation, exact=exact)
    r, v = elements_to_state(7000e3, 0.0, 0.5, 0.0, 0.0, 0.0)
    w0 = np.array([0.3, 0.05, 0.6])
    sim.add(body, r=r, v=v, omega=w0)
    spin_period = 2 * np.pi / np.linalg.norm(w0)
    traj = sim.run(1000 * spin_period, rtol=1e-13, atol=1e-13, record_every=100 * spin_period)
    w = traj.omega[:, 0]
    energy = 0.5 * np.sum(inertia * w * w, 1)
    h_vec = inertial_angular_momentum(traj, inertia)
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-10
    assert np.max(np.linalg.norm(h_vec - h_vec[0], axis=1)) / np.linalg.norm(h_vec[0]) < 1e-10
    assert np.allclose(np.linalg.norm(traj.q[:, 0], axis=1), 1.0, atol=1e-15)
    expected = {"coupled": "dop853", "split": "dop853+torque_free"}[rotation] if exact == "off" else "kepler+torque_free"
    assert traj.propagator[0] == expected


def euler_rhs(_t, w, inertia):
    return (np.cross(inertia * w, w)) / inertia


@pytest.mark.parametrize("rotation", ["coupled", "split"])
def test_intermediate_axis_flip_period_matches_scipy(device, rotation):
    inertia = np.array([1.0, 2.0, 3.0])
    w0 = np.array([1e-3, 1.0, 1e-3])
    body = Body("wingnut", 1.0, shape=Sphere(0.1), inertia=inertia)
    sim = Simulation("ECI", GravityModel.zonal(2), device=device, rotation=rotation)
    r, v = elements_to_state(7000e3, 0.0, 0.5, 0.0, 0.0, 0.0)
    sim.add(body, r=r, v=v, omega=w0)
    span, every = 120.0, 0.25
    traj = sim.run(span, rtol=1e-13, atol=1e-14, record_every=every)
    ref = solve_ivp(euler_rhs, (0, span), w0, method="DOP853", rtol=1e-12, atol=1e-14, args=(inertia,),
                    t_eval=traj.t, dense_output=True)
    w = traj.omega[:, 0]
    assert np.max(np.abs(w - ref.y.T)) < 1e-7

    def flips(t, w2):
        idx = np.nonzero(np.sign(w2[1:]) != np.sign(w2[:-1]))[0]
        return t[idx] - w2[idx] * (t[idx + 1] - t[idx]) / (w2[idx + 1] - w2[idx])

    ours, theirs = flips(traj.t, w[:, 1]), flips(traj.t, ref.y[1])
    assert len(ours) >= 3 and len(ours) == len(theirs)
    assert np.allclose(np.diff(ours), np.diff(theirs), rtol=1e-6)


def rot_z(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def test_eci_and_ecf_runs_agree(device):
    earth = avid_warp.Earth(theta_epoch=0.7)
    gravity = GravityModel.zonal(4, gradient_torque=True)
    inertia = np.array([50.0, 80.0, 120.0])
    body = Body("sat", 300.0, shape=Box(2.0, 1.0, 1.0), inertia=inertia)
    r_eci, v_eci = elements_to_state(6900e3, 0.02, 1.0, 0.3, 0.1, 0.2, mu=gravity.mu)
    q_eci = np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9])
    w0 = np.array([0.01, -0.02, 0.015])
    omega = np.array([0.0, 0.0, earth.omega])
    rz = rot_z(-earth.theta_epoch)
    r_ecf = rz @ r_eci
    v_ecf = rz @ v_eci - np.cross(omega, r_ecf)
    half = -earth.theta_epoch / 2
    q_ecf = quat_mul(np.array([0.0, 0.0, np.sin(half), np.cos(half)]), q_eci)
    runs = {}
    for frame, (r, v, q) in {"ECI": (r_eci, v_eci, q_eci), "ECF": (r_ecf, v_ecf, q_ecf)}.items():
        sim = Simulation(frame, gravity, earth=earth, device=device)
        sim.add(body, r=r, v=v, q=q, omega=w0)
        runs[frame] = sim.run(6 * 3600.0, rtol=1e-13, atol=1e-12, record_every=3600.0)
    eci, ecf = runs["ECI"], runs["ECF"]
    for k, t in enumerate(eci.t):
        back = rot_z(earth.rotation_angle(t))
        r_back = back @ ecf.position[k, 0]
        v_back = back @ (ecf.velocity[k, 0] + np.cross(omega, ecf.position[k, 0]))
        assert np.linalg.norm(r_back - eci.position[k, 0]) < 1e-6 * np.linalg.norm(r_back)
        assert np.linalg.norm(v_back - eci.velocity[k, 0]) < 1e-6 * np.linalg.norm(v_back)
        attitude_back = back @ quat_to_matrix(ecf.q[k, 0])
        assert np.max(np.abs(attitude_back - quat_to_matrix(eci.q[k, 0]))) < 1e-6
        w_eci = eci.omega[k, 0]
        assert np.linalg.norm(ecf.omega[k, 0] - w_eci) < 1e-6 * np.linalg.norm(w_eci)


def test_3dof_translation_equals_6dof_without_torque(device):
    gravity = GravityModel.zonal(6)
    r, v = elements_to_state(7100e3, 0.01, 0.9, 0.0, 0.0, 0.0, mu=gravity.mu)
    out = {}
    for att in (False, True):
        sim = Simulation("ECI", gravity, device=device, attitude=att)
        sim.add(SAT, r=r, v=v, omega=[0.02, 0.01, -0.03])
        out[att] = sim.run(5400.0, integrator="rk4", dt=10.0, record_every=600.0)
    assert np.array_equal(out[False].position, out[True].position)
    assert np.array_equal(out[False].velocity, out[True].velocity)
    # 3DOF really holds the attitude; 6DOF really turns
    assert np.array_equal(out[False].q[0], out[False].q[-1])
    assert not np.allclose(out[True].q[0], out[True].q[-1])


def test_exact_propagators_are_used_where_they_apply(device):
    kepler = pytest.importorskip("avid_warp.dynamics.kepler")
    torque_free = pytest.importorskip("avid_warp.dynamics.torque_free")
    inertia = np.array([2.0, 3.0, 5.0])
    body = Body("tumbler", 10.0, shape=Sphere(0.5), inertia=inertia)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, min_altitude=None)  # periapsis 4900 km
    r, v = elements_to_state(7000e3, 0.3, 0.5, 0.1, 0.2, 0.3)
    w0 = np.array([3.0, -1.0, 2.0])  # a fast tumbler: ~0.6 s spin period
    sim.add(body, r=r, v=v, omega=w0)
    span = 3 * 86400.0
    traj = sim.run(span)
    assert traj.propagator[0] == "kepler+torque_free" and traj.steps[0] == 1
    r_ref, v_ref = kepler.propagate(r, v, span, mu=MU)
    q_ref, w_ref = torque_free.propagate(np.array([0.0, 0.0, 0.0, 1.0]), w0, inertia, span)
    assert np.linalg.norm(traj.position[-1, 0] - r_ref) < 1e-9 * np.linalg.norm(r_ref)
    assert np.allclose(traj.omega[-1, 0], w_ref, rtol=1e-9, atol=1e-9)
    assert min(np.linalg.norm(traj.q[-1, 0] - q_ref), np.linalg.norm(traj.q[-1, 0] + q_ref)) < 1e-8
    # with J2 the orbit needs the integrator, but the tumbling no longer sets its steps
    steps = {}
    for w in (np.zeros(3), w0):
        other = Simulation("ECI", GravityModel.zonal(2), device=device, min_altitude=None)
        other.add(body, r=r, v=v, omega=w)
        out = other.run(86400.0, rtol=1e-11)
        steps[np.any(w != 0)] = int(out.steps[0])
        assert out.propagator[0] == "dop853+torque_free"
    assert steps[True] == steps[False]


def test_split_rotation_with_gravity_gradient_converges_to_coupled(device):
    gravity = GravityModel.zonal(2, gradient_torque=True)
    inertia = np.array([100.0, 400.0, 500.0])
    body = Body("bar", 50.0, shape=Box(4.0, 1.0, 1.0), inertia=inertia)
    r, v = elements_to_state(6900e3, 0.01, 0.8, 0.0, 0.0, 0.0, mu=gravity.mu)
    out = {}
    for rotation in ("coupled", "split"):
        sim = Simulation("ECI", gravity, device=device, rotation=rotation)
        sim.add(body, r=r, v=v, omega=[0.0, 0.0, 0.002])
        out[rotation] = sim.run(4 * 5700.0, rtol=1e-12, atol=1e-12, dt=30.0, record_every=5700.0)
    w_c, w_s = out["coupled"].omega[:, 0], out["split"].omega[:, 0]
    # the gradient torque really acts (the rates change by far more than the splitting error)
    assert np.max(np.abs(w_c[-1] - w_c[0])) > 1e-4
    assert np.max(np.abs(w_s - w_c)) < 1e-3 * np.max(np.abs(w_c[-1] - w_c[0]))


def test_backpropagation_check_reports_recovery_error(device):
    sim, period = two_body_sim(device, e=0.3)
    traj = sim.run(period, rtol=1e-12, record_every=period / 4, backprop_check=1e-3)
    assert traj.backprop_error.shape == (1, 2)
    assert traj.backprop_error[0, 0] < 1e-3 and traj.backprop_ok[0]
    loose, _ = two_body_sim(device, e=0.3)
    coarse = loose.run(period, rtol=1e-5, record_every=period / 4, backprop_check=1e-3)
    assert coarse.backprop_error[0, 0] > traj.backprop_error[0, 0]
    assert not coarse.backprop_ok[0]


def test_every_object_lands_on_output_times(device):
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False)
    rs, vs = zip(*[elements_to_state(a, 0.05, 0.3, 0.0, 0.0, 0.0) for a in (6800e3, 8000e3, 20000e3, 42164e3)])
    sim.add_many(SAT, r=np.array(rs), v=np.array(vs))
    traj = sim.run(3000.0, rtol=1e-12, record_every=250.0)
    # each recorded state equals an independent Kepler solution at exactly that time
    kepler = pytest.importorskip("avid_warp.dynamics.kepler")
    for k in (1, len(traj.t) - 1):
        r_ref, _ = kepler.propagate(np.array(rs), np.array(vs), traj.t[k], mu=MU)
        assert np.max(np.linalg.norm(traj.position[k] - r_ref, axis=1) / np.linalg.norm(r_ref, axis=1)) < 1e-10


def test_bad_inputs_raise_named_errors(device):
    with pytest.raises(ValueError, match="frame"):
        Simulation("GCRF", device=device)
    sim, _ = two_body_sim(device)
    with pytest.raises(ValueError, match="duration"):
        sim.run(0.0)
    with pytest.raises(ValueError, match="record_every"):
        sim.run(100.0, record_every=30.0)
    with pytest.raises(ValueError, match="dt"):
        sim.run(100.0, integrator="rk4")
    with pytest.raises(ValueError, match="integrator"):
        sim.run(100.0, integrator="euler")
    with pytest.raises(ValueError, match="rtol"):
        sim.run(100.0, rtol=10.0)
    with pytest.raises(ValueError, match="backprop_check"):
        sim.run(100.0, integrator="rk4", dt=10.0, backprop_check=1.0)
    with pytest.raises(ValueError, match="r must be finite"):
        sim.add(SAT, r=[np.nan, 0, 0], v=[0, 0, 0])
    with pytest.raises(ValueError, match="q must be unit"):
        sim.add(SAT, r=[7e6, 0, 0], v=[0, 7e3, 0], q=[0, 0, 0, 2.0])
    with pytest.raises(ValueError, match="device"):
        Simulation(device="tpu:3")


def test_dense_output_matches_kepler_between_steps(device):
    kepler = pytest.importorskip("avid_warp.dynamics.kepler")
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False)
    rs, vs = zip(*[elements_to_state(a, e, 0.3, 0.1, 0.2, 0.5) for a, e in ((6800e3, 0.001), (7200e3, 0.05),
                                                                           (26000e3, 0.7))])
    r0, v0 = np.array(rs), np.array(vs)
    sim.add_many(SAT, r=r0, v=v0)
    # steps capped at 60 s so the Hermite error (O(h^6)) is known: ~1e-4 m at 60 s, 0.03-0.4 m at 150 s
    times, dense_r, dense_v, dense_a = sim.advance_dense(1200.0, 10.0, h_max=60.0)
    dr, dv, da = (x.numpy()[:3] for x in (dense_r, dense_v, dense_a))
    steps = sim.population.numpy("obj_steps_accepted")
    assert np.all(steps < len(times) - 1)  # samples really fall inside steps, not on their ends
    for j, t in enumerate(times):
        r_ref, v_ref = kepler.propagate(r0, v0, t, mu=MU)
        a_ref = -MU * r_ref / np.linalg.norm(r_ref, axis=1, keepdims=True) ** 3
        assert np.all(np.linalg.norm(dr[:, j] - r_ref, axis=1) < 5e-4)  # metres
        assert np.all(np.linalg.norm(dv[:, j] - v_ref, axis=1) < 2e-5)  # m/s
        assert np.all(np.linalg.norm(da[:, j] - a_ref, axis=1) < 2e-6)  # m/s^2
    assert np.allclose(dr[:, -1], sim.state()["r"], rtol=0, atol=0)  # the last sample is the end state
    # the next chunk written into the same buffers equals a freshly allocated one, bit for bit
    twin = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False)
    twin.add_many(SAT, r=r0, v=v0)
    twin.advance_dense(1200.0, 10.0, h_max=60.0)
    reused = sim.advance_dense(1200.0, 10.0, h_max=60.0, out=(dense_r, dense_v, dense_a))
    fresh = twin.advance_dense(1200.0, 10.0, h_max=60.0)
    assert reused[1] is dense_r
    for a, b in zip(reused[1:], fresh[1:]):
        assert a.numpy()[:3].tobytes() == b.numpy()[:3].tobytes()
    with pytest.raises(ValueError, match="out dense_r must be a vec3d array of shape"):
        sim.advance_dense(600.0, 10.0, out=(dense_r, dense_v, dense_a))
