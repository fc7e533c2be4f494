"""Simulations with the IERS Earth (ECI = GCRF, ECF = ITRF; avid_warp.earth_orientation, kernels/frames.py).

- the device's interpolated GCRF -> ITRF rotation against erfa at off-node instants, and its angular
  velocity against avid_warp.iers' own rate (analytic ERA rate + central differences);
- a run in ECI and the same run in ECF (8x8 gravity; J2 with attitude) agree after three orbits;
- the ECF states of a GCRF run against astropy's GCRS -> ITRS at the same instants (same EOP table,
  auto-download off, pole offsets off as astropy has them);
- drag's relative wind uses the tilted spin axis (host formula with ``omega_vector_eci``);
- the scenario key [earth] model = "iers" and the EOP span errors.
"""

import datetime as dt

import numpy as np
import pytest
import warp as wp

from avid_warp import Body, ForceTerm, GravityModel, Simulation, Sphere
from avid_warp._paths import asset_path
from avid_warp.constants import EGM2008_GM as MU
from avid_warp.attitude import matrix_to_quat, qconj, qmul, quat_to_matrix
from avid_warp.earth_orientation import IersEarth
from avid_warp.frames import eci_from_ecf, ecf_from_eci
from user_terms import air_damping
from avid_warp import iers as I

EPOCH = dt.datetime(2026, 3, 1, 5, 17, 0)
R0 = np.array([[6.9e6, 1.0e5, -2.0e5], [1.0e5, -7.0e6, 3.0e5]])  # GCRF [m]
V0 = np.array([[10.0, 7500.0, 1200.0], [7400.0, 0.0, 900.0]])  # GCRF [m/s]
ORBITS3 = 3 * 5800.0  # [s]


@pytest.fixture(scope="module")
def earth():
    return IersEarth(EPOCH)


def _run(frame, earth, gravity, duration, *, attitude=False, atmosphere=None, drag_area=0.0, r=R0, v=V0):
    """States (r, v) [m, m/s] in GCRF after ``duration`` [s] of a run in ``frame`` started from GCRF (r, v)."""
    sim = Simulation(frame, gravity, device="cpu", earth=earth, attitude=attitude, atmosphere=atmosphere)
    rr, vv = (r, v) if frame == "ECI" else ecf_from_eci(earth, 0.0, r, v)[:2]
    for k in range(len(rr)):
        sim.add(Body(f"b{k}", 100.0, shape=Sphere(0.5)), r=rr[k], v=vv[k], omega=(0.01, -0.02, 0.03),
                drag_area=drag_area)
    sim.run(duration, rtol=1e-13, atol=1e-7)
    n = len(rr)
    r_out, v_out = sim.population.numpy("obj_r")[:n], sim.population.numpy("obj_v")[:n]
    if frame == "ECF":
        r_out, v_out = eci_from_ecf(earth, sim.t, r_out, v_out)[:2]
    return r_out, v_out


# -- the rotation model ---------------------------------------------------------------------------
def _device_orientation(earth, t):
    import warp as wp

    from avid_warp.kernels import frames as kf

    earth.cover(float(np.min(t)), float(np.max(t)))
    n = len(t)
    outs = [wp.empty(n, dtype=d, device="cpu") for d in (wp.float64, wp.quatd, wp.vec3d, wp.vec3d, wp.vec3d)]
    wp.launch(kf.earth_at_kernel, dim=n, inputs=[earth.device_struct("cpu"), wp.array(t, dtype=wp.float64,
              device="cpu")] + outs, device="cpu")
    return [o.numpy() for o in outs]


def test_device_rotation_follows_erfa_between_nodes(earth):
    """Off-node instants over 3 days: the table's GCRF -> ITRF within 5e-11 rad of erfa (0.35 mm at 7000 km),
    the device equal to its host twin, and Omega within 1e-16 rad/s of avid_warp.iers' rate (5e-14 next to
    the daily EOP nodes)."""
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(-3600.0, 3 * 86400.0, 300))
    theta, m, om_ecf, om_eci, om_dot = _device_orientation(earth, t)
    host = earth.orientation(t)
    np.testing.assert_array_max_ulp(theta, host["theta"], 4)
    assert np.max(np.abs(m - host["m"])) < 1e-15 and np.max(np.abs(om_ecf - host["omega_ecf"])) < 1e-19
    exact = earth.gcrf_to_itrf_exact(t)
    d = np.swapaxes(quat_to_matrix(m), -1, -2) @ exact
    angle = np.linalg.norm(0.5 * np.stack([d[:, 2, 1] - d[:, 1, 2], d[:, 0, 2] - d[:, 2, 0],
                                           d[:, 1, 0] - d[:, 0, 1]], -1), axis=-1)
    assert np.max(angle) < 5e-11, np.max(angle)  # measured 3.3e-11 over 5 days: the splines' smoothing of the daily EOP
    # Omega from iers' dM/dt: -dM/dt M^T = [Omega_itrf x]
    utc = np.datetime64(EPOCH, "ns") + (t * 1e9).astype("timedelta64[ns]")  # no leap second in this span
    mm, dm = I.gcrf_to_itrf_matrix(utc, earth.eop, rate=True)
    skew = -dm @ np.swapaxes(mm, -1, -2)
    om_ref = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], -1)
    err = np.linalg.norm(om_ecf - om_ref, axis=-1)
    # the linear EOP's rate jumps at each UTC midnight (LOD steps, ~1e-13 rad/s); the table's is continuous
    assert np.median(err) < 1e-16 and np.max(err) < 5e-14
    # in GCRF the spin axis is the CIP: tilted by precession-nutation since J2000 (~2.6e-3 rad in 2026)
    tilt = np.arccos(om_eci[:, 2] / np.linalg.norm(om_eci, axis=-1))
    assert np.all((tilt > 2.4e-3) & (tilt < 2.7e-3))


# -- ECI and ECF runs -----------------------------------------------------------------------------
@pytest.mark.parametrize("gravity, attitude", [(GravityModel.harmonics(8), False), (GravityModel.zonal(2), True)])
def test_eci_and_ecf_runs_agree(earth, gravity, attitude):
    """Three orbits in GCRF and in ITRF (Coriolis, centrifugal and Euler terms of the interpolated rotation):
    the same trajectory to 1 mm and 1e-6 m/s (measured: ~1e-6 m)."""
    r_i, v_i = _run("ECI", earth, gravity, ORBITS3, attitude=attitude)
    r_f, v_f = _run("ECF", earth, gravity, ORBITS3, attitude=attitude)
    assert np.max(np.linalg.norm(r_i - r_f, axis=1)) < 1e-3
    assert np.max(np.linalg.norm(v_i - v_f, axis=1)) < 1e-6


def test_eci_and_ecf_runs_agree_over_two_days():
    """Two days in 6-hour calls (two UTC midnights, where the daily EOP change slope, and a table rebuild):
    ECI and ECF within 1e-4 m (measured 5e-5 m; C^1 tables, whose Euler term jumps at the nodes, gave 4 cm)."""
    earth = IersEarth(EPOCH)
    sims = [Simulation(f, GravityModel.point_mass(), device="cpu", earth=earth, attitude=False) for f in ("ECI", "ECF")]
    rf, vf = ecf_from_eci(earth, 0.0, R0, V0)[:2]
    for k in range(2):
        sims[0].add(Body(f"b{k}", 100.0, shape=Sphere(0.5)), r=R0[k], v=V0[k])
        sims[1].add(Body(f"b{k}", 100.0, shape=Sphere(0.5)), r=rf[k], v=vf[k])
    rebuilt = 0
    for t in np.arange(1, 9) * 21600.0:
        before = earth._table["t_end"]
        for sim in sims:
            sim.propagate_until(t, rtol=1e-13, atol=1e-7)
        rebuilt += earth._table["t_end"] != before
    r_f = eci_from_ecf(earth, sims[1].t, sims[1].population.numpy("obj_r")[:2])[0]
    assert rebuilt >= 1
    assert np.max(np.linalg.norm(r_f - sims[0].population.numpy("obj_r")[:2], axis=1)) < 1e-4


def test_burn_and_sun_moon_in_ecf_equal_the_gcrf_run(earth):
    """An RTN burn (directions from the inertial state: ITRF -> GCRF and back) and Sun and Moon gravity (the
    GCRF tables turned into ITRF): the ECF run is the ECI run to 1 mm after 3000 s (measured 3e-7 m; SRP is
    left out: its shadow edge makes ECF and ECI runs differ by 3e-4 m with the simple Earth too)."""
    from avid_warp.environment.third_body import ThirdBodyGravity
    from avid_warp.propulsion import FiniteBurn, ThrustProfile

    out = {}
    for frame in ("ECI", "ECF"):
        sim = Simulation(frame, GravityModel.zonal(2), device="cpu", earth=earth, attitude=False, epoch=EPOCH,
                         third_body=ThirdBodyGravity())
        rr, vv = (R0[:1], V0[:1]) if frame == "ECI" else ecf_from_eci(earth, 0.0, R0[:1], V0[:1])[:2]
        sim.add(Body("b", 100.0, shape=Sphere(0.5)), r=rr[0], v=vv[0], propellant=10.0)
        sim.add_burn([0], FiniteBurn(ThrustProfile([0.0, 300.0], thrust=[50.0, 50.0]), start=100.0,
                                     direction=(0.2, 1.0, 0.1), frame="RTN", isp=300.0))
        sim.run(3000.0, rtol=1e-13, atol=1e-7)
        r, v = sim.population.numpy("obj_r")[:1], sim.population.numpy("obj_v")[:1]
        out[frame] = eci_from_ecf(earth, sim.t, r, v)[:2] if frame == "ECF" else (r, v)
    assert np.linalg.norm(out["ECI"][0] - out["ECF"][0]) < 1e-3
    assert np.linalg.norm(out["ECI"][1] - out["ECF"][1]) < 1e-6
    assert np.linalg.norm(out["ECI"][1] - _run("ECI", earth, GravityModel.zonal(2), 3000.0, r=R0[:1], v=V0[:1])[1]) > 1.0


def test_user_term_in_ecf_components_is_frame_independent(earth):
    """A user term written in ECF (linear damping against the co-rotating air, ``ecf_to_sim`` of
    -c m v_ecf): the GCRF and ITRF runs agree (TermInput.r_ecf/v_ecf/earth of the IERS Earth), 3DOF, 1 mm."""
    out = {}
    for frame in ("ECI", "ECF"):
        sim = Simulation(frame, GravityModel.zonal(2), device="cpu", earth=earth, attitude=False,
                         terms=[ForceTerm(air_damping, name="air damping", n_user=1)])
        rr, vv = (R0[:1], V0[:1]) if frame == "ECI" else ecf_from_eci(earth, 0.0, R0[:1], V0[:1])[:2]
        sim.add(Body("b", 100.0, shape=Sphere(0.5)), r=rr[0], v=vv[0], user=[1e-7])
        sim.run(3000.0, rtol=1e-13, atol=1e-7)
        r, v = sim.population.numpy("obj_r")[:1], sim.population.numpy("obj_v")[:1]
        out[frame] = eci_from_ecf(earth, sim.t, r, v)[:2] if frame == "ECF" else (r, v)
    assert np.linalg.norm(out["ECI"][0] - out["ECF"][0]) < 1e-3
    assert np.linalg.norm(out["ECI"][1] - out["ECF"][1]) < 1e-6
    free = _run("ECI", earth, GravityModel.zonal(2), 3000.0, r=R0[:1], v=V0[:1])
    assert np.linalg.norm(out["ECI"][1] - free[1]) > 0.5  # the term acted (~2 m/s)


def test_eci_and_ecf_attitudes_agree(earth):
    """6DOF, split rotation: the ECF run's attitude (turned about Omega_itrf each step) turned to GCRF is the
    ECI run's, given the same GCRF attitude at t = 0 (1e-9 rad after 3000 s; body rates equal)."""
    q0 = matrix_to_quat(earth.ecf_to_eci_matrix(0.0))  # body axes = ITRF axes at t = 0
    out = {}
    for frame, q_start in (("ECI", q0), ("ECF", np.array([0.0, 0.0, 0.0, 1.0]))):
        sim = Simulation(frame, GravityModel.zonal(2), device="cpu", earth=earth, rotation="split")
        rr, vv = (R0[0], V0[0]) if frame == "ECI" else [x[0] for x in ecf_from_eci(earth, 0.0, R0[:1], V0[:1])[:2]]
        sim.add(Body("b", 100.0, shape=Sphere(0.5), inertia=(10.0, 20.0, 30.0)), r=rr, v=vv, q=q_start,
                omega=(0.01, -0.02, 0.03))
        sim.run(3000.0, rtol=1e-12, atol=1e-7)
        q, w = sim.population.numpy("obj_q")[0], sim.population.numpy("obj_omega")[0]
        if frame == "ECF":
            q = qmul(matrix_to_quat(earth.ecf_to_eci_matrix(sim.t)), q)
        out[frame] = (q, w)
    d = qmul(qconj(out["ECI"][0]), out["ECF"][0])
    assert 2.0 * np.linalg.norm(d[:3]) < 1e-9
    np.testing.assert_allclose(out["ECF"][1], out["ECI"][1], rtol=0.0, atol=1e-12)


def test_eci_and_ecf_runs_agree_3dof_zonal(earth):
    """3DOF J2 in GCRF (the CPU lanes path takes zonal fields about the ECI z axis: not the IERS pole)."""
    r_i, v_i = _run("ECI", earth, GravityModel.zonal(2), ORBITS3)
    r_f, v_f = _run("ECF", earth, GravityModel.zonal(2), ORBITS3)
    assert np.max(np.linalg.norm(r_i - r_f, axis=1)) < 1e-3


# -- against astropy ------------------------------------------------------------------------------
def test_ecf_states_match_astropy_itrs():
    """A GCRF run sampled at 4 instants; its states through the IERS Earth (ECF, pole offsets off) and the
    same run in ECF against astropy's GCRS -> ITRS at those instants: 1 mm, 1e-5 m/s."""
    apy_iers = pytest.importorskip("astropy.utils.iers")
    apy_iers.conf.auto_download = False
    apy_iers.conf.auto_max_age = None
    from astropy import units as u
    from astropy.coordinates import GCRS, ITRS, CartesianDifferential, CartesianRepresentation
    from astropy.time import Time

    earth = IersEarth(EPOCH, pole_offsets=False)
    gravity = GravityModel.harmonics(4)
    table = apy_iers.IERS_A.read(asset_path(I.SNAPSHOT))
    times = [1500.0, 4000.0, 8000.0, 13000.0]
    ref_r, ref_v, ecf_r, ecf_v, run_r = [], [], [], [], []
    sim_i = Simulation("ECI", gravity, device="cpu", earth=earth, attitude=False)
    sim_f = Simulation("ECF", gravity, device="cpu", earth=earth, attitude=False)
    rf, vf = ecf_from_eci(earth, 0.0, R0, V0)[:2]
    for k in range(2):
        sim_i.add(Body(f"b{k}", 100.0, shape=Sphere(0.5)), r=R0[k], v=V0[k])
        sim_f.add(Body(f"b{k}", 100.0, shape=Sphere(0.5)), r=rf[k], v=vf[k])
    with apy_iers.earth_orientation_table.set(table):
        for t in times:
            sim_i.propagate_until(t, rtol=1e-13, atol=1e-7)
            sim_f.propagate_until(t, rtol=1e-13, atol=1e-7)
            r, v = sim_i.population.numpy("obj_r")[:2], sim_i.population.numpy("obj_v")[:2]
            obstime = Time(EPOCH, scale="utc") + t * u.s
            rep = CartesianRepresentation(r.T * u.m, differentials=CartesianDifferential(v.T * u.m / u.s))
            out = GCRS(rep, obstime=obstime).transform_to(ITRS(obstime=obstime))
            ref_r.append(out.cartesian.xyz.to_value(u.m).T)
            ref_v.append(out.velocity.d_xyz.to_value(u.m / u.s).T)
            a, b = ecf_from_eci(earth, t, r, v)[:2]
            ecf_r.append(a)
            ecf_v.append(b)
            run_r.append(sim_f.population.numpy("obj_r")[:2])
    ref_r, ref_v = np.array(ref_r), np.array(ref_v)
    assert np.max(np.linalg.norm(np.array(ecf_r) - ref_r, axis=-1)) < 1e-3
    assert np.max(np.linalg.norm(np.array(ecf_v) - ref_v, axis=-1)) < 1e-5
    assert np.max(np.linalg.norm(np.array(run_r) - ref_r, axis=-1)) < 1e-3


# -- drag -----------------------------------------------------------------------------------------
def test_drag_relative_wind_uses_the_tilted_spin_axis(earth):
    """ECI (GCRF) drag at t = 0 and after 1000 s: the acceleration less point-mass gravity is
    -1/2 rho Cd A / m |v_rel| v_rel with v_rel = v - Omega_gcrf x r (``omega_vector_eci``), to 1e-7
    relative; with Omega along the GCRF z axis it would differ by 6.5e-5 relative here (1.3 m/s of wind)."""
    from avid_warp.environment.atmosphere import ExponentialAtmosphere

    atm = ExponentialAtmosphere()
    r = np.array([[6.6e6, 1.0e5, 1.5e6]])
    v = np.cross(r, [0.3, -0.4, 1.0])
    v *= 7700.0 / np.linalg.norm(v)
    sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", earth=earth, attitude=False, atmosphere=atm)
    sim.add(Body("d", 100.0, shape=Sphere(0.5)), r=r[0], v=v[0], cd=2.2, drag_area=1.5)
    for t in (0.0, 1000.0):
        sim.propagate_until(t, rtol=1e-12, atol=1e-6)
        s = sim._sample()
        rr, vv = s["position"][:1], s["velocity"][:1]
        drag = s["acceleration"][0] + MU * rr[0] / np.linalg.norm(rr[0]) ** 3
        rho = atm.density(ecf_from_eci(earth, t, rr)[0], t)[0]

        def formula(omega):
            v_rel = vv[0] - np.cross(omega, rr[0])
            return -0.5 * rho * 2.2 * 1.5 / 100.0 * np.linalg.norm(v_rel) * v_rel

        want = formula(earth.omega_vector_eci(t))
        assert np.linalg.norm(drag - want) < 1e-7 * np.linalg.norm(want)  # gravity's rounding: ~1e-14 m/s^2
        naive = formula(np.array([0.0, 0.0, earth.omega]))
        assert np.linalg.norm(naive - want) > 2e-5 * np.linalg.norm(want)  # measured 6.5e-5


# -- host interface, scenario, EOP span -----------------------------------------------------------
def test_host_transforms_are_inverse_and_match_the_table(earth):
    rng = np.random.default_rng(1)
    t = rng.uniform(0.0, 86400.0, 5)
    r, v, a = rng.normal(size=(3, 5, 3)) * np.array([7e6, 7e3, 9.0])[:, None, None]
    back = ecf_from_eci(earth, t, *eci_from_ecf(earth, t, r, v, a))
    for x, y in zip(back, (r, v, a)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * np.max(np.abs(y)))
    m = earth.ecf_to_eci_matrix(t)
    np.testing.assert_allclose(m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), (5, 3, 3)), atol=1e-15)


def test_eop_outside_the_file_is_an_error_naming_its_dates():
    with pytest.raises(ValueError, match="2020-01-01.*2027-12-10"):
        IersEarth(dt.datetime(2019, 6, 1))
    late = IersEarth(dt.datetime(2027, 12, 1))
    with pytest.raises(ValueError, match="2027-12-10"):
        late.cover(0.0, 20 * 86400.0)
    sim = Simulation("ECI", GravityModel.zonal(2), device="cpu", earth=late, attitude=False)
    sim.add(Body("b", 100.0, shape=Sphere(0.5)), r=R0[0], v=V0[0])
    with pytest.raises(ValueError, match="2020-01-01.*2027-12-10"):
        sim.run(20 * 86400.0)
    assert sim.t == 0.0


def test_scenario_earth_model_iers(tmp_path):
    from avid_warp.scenario import ScenarioError, loads_scenario

    base = 'epoch = 2026-03-01T05:17:00Z\nduration = 60.0\n{earth}\n[[bodies]]\nname = "a"\nmass = 10.0\n' \
           'shape = {kind = "sphere", radius = 0.5}\n' \
           'state = {system = "KEPLER", a = 6778137.0, e = 0.0, i_deg = 51.6, raan_deg = 30.0, argp = 0.0, nu = 0.0}\n'
    sc = loads_scenario(base.replace("{earth}", '[earth]\nmodel = "iers"'), base_dir=str(tmp_path))
    assert isinstance(sc.earth, IersEarth) and sc.earth.node_step == 1800.0
    sim, traj = sc.run(device="cpu")
    assert sim.earth is sc.earth and traj.t[-1] == 60.0
    with pytest.raises(ScenarioError, match=r"earth\.model.*\['simple', 'iers'\]"):
        loads_scenario(base.replace("{earth}", '[earth]\nmodel = "itrf"'), base_dir=str(tmp_path))
    with pytest.raises(ScenarioError, match=r"earth\.eop.*file not found"):
        loads_scenario(base.replace("{earth}", '[earth]\nmodel = "iers"\neop = "nope.txt"'), base_dir=str(tmp_path))
    with pytest.raises(ScenarioError, match=r"earth\.omega.*not accepted"):
        loads_scenario(base.replace("{earth}", '[earth]\nmodel = "iers"\nomega = 7e-5'), base_dir=str(tmp_path))
    lines = open(asset_path(I.SNAPSHOT)).read().splitlines()
    (tmp_path / "f.txt").write_text("\n".join(lines[:400]) + "\n")  # 2020-01-01 .. 2021-02-03
    with pytest.raises(ScenarioError, match=r"2020-01-01.*2021-02-03"):
        loads_scenario(base.replace("{earth}", '[earth]\nmodel = "iers"\neop = "f.txt"'), base_dir=str(tmp_path))


def test_recorder_ecf_output_of_a_gcrf_run(earth, tmp_path):
    """HDF5 recorders of an ECI (GCRF) run in ECI and in ECF: the ECF file's states are ``ecf_from_eci`` of
    the ECI file's with the IERS Earth, its attitudes the GCRF ones turned by ITRF <- GCRF, and the file
    names the Earth model."""
    pytest.importorskip("h5py")
    from avid_warp.io.recorder import Recorder, read_run

    sim = Simulation("ECI", GravityModel.zonal(2), device="cpu", earth=earth)
    sim.add(Body("b", 100.0, shape=Sphere(0.5), inertia=(10.0, 20.0, 30.0)), r=R0[0], v=V0[0],
            omega=(0.01, -0.02, 0.03))
    paths = {f: tmp_path / f"{f}.h5" for f in ("ECI", "ECF")}
    traj = sim.run(1800.0, record_every=600.0, sinks=[Recorder(p, system=f) for f, p in paths.items()])
    eci, ecf = read_run(paths["ECI"]), read_run(paths["ECF"])
    assert ecf.meta["earth_model"] == "iers" and ecf.meta["earth_node_step"] == 1800.0
    for k, t in enumerate(traj.t):
        r, v, a = ecf_from_eci(earth, t, eci["position"][k], eci["velocity"][k], eci["acceleration"][k])
        np.testing.assert_allclose(ecf["position"][k], r, rtol=1e-14, atol=1e-8)
        np.testing.assert_allclose(ecf["velocity"][k], v, rtol=1e-13, atol=1e-11)
        np.testing.assert_allclose(ecf["acceleration"][k], a, rtol=1e-12, atol=1e-14)
        m_ecf = np.swapaxes(earth.ecf_to_eci_matrix(t), -1, -2) @ quat_to_matrix(eci["q"][k])
        np.testing.assert_allclose(quat_to_matrix(ecf["q"][k]), m_ecf, rtol=0.0, atol=1e-13)
