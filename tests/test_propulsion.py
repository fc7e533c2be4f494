"""Burns in the equations of motion: gravity-free delta-v against the rocket equation, finite burns in
each direction frame against a solve_ivp solution written here, a Hohmann transfer from two impulses,
a misaligned nozzle's spin-up against its closed form, propellant and delta-v in the log, burns from
events, the CPU thread split, and bad input named."""

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.propulsion import G0, FiniteBurn, ImpulsiveBurn, ThrustProfile

M0, PROP, ISP = 1000.0, 400.0, 300.0
C = G0 * ISP
FAR = np.array([7.0e6, 0.0, 0.0])  # a point in the uniform (here zero) field


def _free(rotation="auto", attitude=True, **kw):
    return Simulation("ECI", GravityModel.uniform(0.0), device="cpu", min_altitude=None, rotation=rotation,
                      attitude=attitude, **kw)


def _ball(sim, mass=M0, propellant=PROP, r=FAR, v=(0.0, 0.0, 0.0), inertia=(100.0, 100.0, 100.0), **kw):
    return sim.add(Body("b", mass, shape=Sphere(1.0), inertia=inertia), r=r, v=v, propellant=propellant, **kw)


PROFILES = {
    "thrust_isp": (ThrustProfile([0.0, 40.0, 100.0], thrust=[1500.0, 2500.0, 2000.0]), ISP),
    "mass_flow": (ThrustProfile([0.0, 30.0, 90.0], thrust=[1800.0, 2600.0, 900.0], mass_flow=[0.6, 0.9, 0.35]), None),
    "acceleration": (ThrustProfile([0.0, 50.0, 80.0], acceleration=[1.0, 3.0, 2.0]), ISP),
}


def _expected(name):
    """(delta-v [m/s], propellant [kg]) of the profile from M0, by quadrature of its own definition."""
    prof, isp = PROFILES[name]

    def lin(values):
        return lambda t: float(np.interp(t, prof.time, values))

    pts = prof.time.tolist()
    if name == "acceleration":
        dv = quad(lin(prof.value), 0.0, prof.duration, points=pts)[0]
        return dv, M0 * (1.0 - math.exp(-dv / C))
    flow = lin(prof.mass_flow) if prof.mass_flow is not None else (lambda t: lin(prof.value)(t) / C)
    used = lambda t: quad(flow, 0.0, t, points=[p for p in pts if p < t])[0]  # noqa: E731
    dv = quad(lambda t: lin(prof.value)(t) / (M0 - used(t)), 0.0, prof.duration, points=pts, epsabs=1e-12)[0]
    return dv, used(prof.duration)


@pytest.mark.parametrize("name", sorted(PROFILES))
@pytest.mark.parametrize("rotation, attitude, integrator", [("coupled", True, "dop853"), ("split", True, "dop853"),
                                                             ("auto", False, "dop853"), ("auto", True, "rk4")])
def test_gravity_free_burn_delivers_the_rocket_equation(name, rotation, attitude, integrator):
    prof, isp = PROFILES[name]
    sim = _free(rotation, attitude)
    _ball(sim)
    sim.add_burn([0], FiniteBurn(prof, start=10.5, direction=(0.0, 1.0, 0.0), frame="body", isp=isp))
    kw = {"dt": 7.0} if integrator == "rk4" else {"rtol": 1e-12, "atol": 1e-9}
    traj = sim.run(140.0, integrator=integrator, record_every=70.0 if integrator == "dop853" else 140.0, **kw)
    dv, used = _expected(name)
    v = traj.velocity[-1, 0]
    tol = 1e-10 if integrator == "dop853" else 1e-6  # RK4 dt 7 s on a smooth T / m between the nodes
    assert v[1] == pytest.approx(dv, rel=tol)
    assert abs(v[0]) + abs(v[2]) < 1e-12 * dv
    assert sim.population.numpy("obj_mass")[0] == pytest.approx(M0 - used, rel=1e-12)
    log = sim.burn_log()
    assert log["delta_v"][0] == pytest.approx(dv, rel=1e-6)  # the log's own quadrature (mass-flow case)
    assert log["propellant"][0] == pytest.approx(used, rel=1e-12)
    assert (log["t_start"][0], log["t_end"][0]) == (10.5, 10.5 + prof.duration)


def _basis(frame, r, v):
    """Rows: the frame's axes in ECI (RTN: R, T, N; VNB: V, N, B), as the docs define them."""
    n = np.cross(r, v) / np.linalg.norm(np.cross(r, v))
    if frame == "RTN":
        rh = r / np.linalg.norm(r)
        return np.array([rh, np.cross(n, rh), n])
    vh = v / np.linalg.norm(v)
    return np.array([vh, n, np.cross(vh, n)])


@pytest.mark.parametrize("frame", ["inertial", "RTN", "VNB", "body"])
def test_finite_burn_in_each_frame_matches_solve_ivp(frame):
    """A 300 s ramped burn from a 7000 km circular orbit (point mass), then a coast: the state after
    1200 s against scipy's DOP853 of r'' = -mu r / r^3 + T(t) d / m(t), m' = -T / (g0 Isp)."""
    gravity = GravityModel.point_mass()
    mu = gravity.mu
    r0 = np.array([7.0e6, 0.0, 0.0])
    v0 = math.sqrt(mu / 7.0e6) * np.array([0.0, math.cos(0.3), math.sin(0.3)])
    prof = ThrustProfile([0.0, 100.0, 300.0], thrust=[200.0, 600.0, 400.0])
    d = np.array([0.3, 0.8, -0.5]) / np.linalg.norm([0.3, 0.8, -0.5])
    q = np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9])
    from scipy.spatial.transform import Rotation

    sim = Simulation("ECI", gravity, device="cpu", attitude=False, exact="off")
    _ball(sim, r=r0, v=v0, q=q)
    sim.add_burn([0], FiniteBurn(prof, start=100.0, direction=d, frame=frame, isp=ISP))
    traj = sim.run(1200.0, rtol=1e-13, atol=1e-9, record_every=600.0)

    def rhs(t, y, on):
        r, v, m = y[:3], y[3:6], y[6]
        acc = -mu * r / np.linalg.norm(r) ** 3
        thrust = np.interp(t - 100.0, prof.time, prof.value) if on else 0.0
        if thrust:
            axes = np.eye(3) if frame == "inertial" else (
                Rotation.from_quat(q).as_matrix().T if frame == "body" else _basis(frame, r, v))
            acc = acc + thrust / m * (d @ axes)
        return np.concatenate([v, acc, [-thrust / C]])

    y, ref = np.concatenate([r0, v0, [M0]]), []
    for a, b in [(0.0, 100.0), (100.0, 200.0), (200.0, 400.0), (400.0, 600.0), (600.0, 1200.0)]:  # the kinks
        on = 100.0 <= a < 400.0  # the segments end on the kinks: each has one phase
        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-13, atol=1e-8, args=(on,)).y[:, -1]
        if b in (600.0, 1200.0):
            ref.append(y)
    ref = np.array(ref)
    assert np.max(np.abs(traj.position[1:, 0] - ref[:, :3])) < 1e-4
    assert np.max(np.abs(traj.velocity[1:, 0] - ref[:, 3:6])) < 1e-7
    moved = np.linalg.norm(traj.position[-1, 0] - _coast(sim, r0, v0, mu))
    assert moved > 1.0e3  # the burn did something measurable


def _coast(sim, r0, v0, mu):
    from avid_warp.dynamics.kepler import propagate

    return propagate(r0, v0, 1200.0, mu=mu)[0]


def test_rtn_burn_in_ecf_equals_the_eci_run():
    """The same RTN burn in an ECF simulation (directions from the inertial state) gives the ECI run's
    trajectory, turned into ECF."""
    gravity = GravityModel.zonal(2)
    r0 = np.array([6.9e6, 0.0, 0.0])
    v0 = math.sqrt(gravity.mu / 6.9e6) * np.array([0.0, 0.8, 0.6])
    prof = ThrustProfile([0.0, 200.0], thrust=[500.0, 500.0])
    out = {}
    for frame in ("ECI", "ECF"):
        sim = Simulation(frame, gravity, device="cpu", attitude=False)
        v = v0 if frame == "ECI" else v0 - np.cross([0.0, 0.0, sim.earth.omega], r0)
        _ball(sim, r=r0, v=v)
        sim.add_burn([0], FiniteBurn(prof, start=50.0, direction=(0.2, 1.0, 0.1), frame="RTN", isp=ISP))
        out[frame] = (sim, sim.run(600.0, rtol=1e-12, atol=1e-6, record_every=600.0))
    sim_ecf, ecf = out["ECF"]
    theta = sim_ecf.earth.omega * 600.0 + sim_ecf.earth.theta_epoch
    c, s = math.cos(theta), math.sin(theta)
    r_eci = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ ecf.position[-1, 0]
    assert np.linalg.norm(r_eci - out["ECI"][1].position[-1, 0]) < 2e-3


def test_two_impulses_make_the_hohmann_transfer():
    gravity = GravityModel.point_mass()
    mu, r1, r2 = gravity.mu, 7.0e6, 8.0e6
    a_t = 0.5 * (r1 + r2)
    dv1 = math.sqrt(mu / r1) * (math.sqrt(r2 / a_t) - 1.0)
    dv2 = math.sqrt(mu / r2) * (1.0 - math.sqrt(r1 / a_t))
    half = math.pi * math.sqrt(a_t ** 3 / mu)
    sim = Simulation("ECI", gravity, device="cpu", attitude=False, exact="off")
    _ball(sim, r=(r1, 0.0, 0.0), v=(0.0, math.sqrt(mu / r1), 0.0))
    sim.add_burn([0], ImpulsiveBurn((dv1, 0.0, 0.0), time=100.0, frame="VNB", isp=ISP))
    sim.add_burn([0], ImpulsiveBurn((dv2, 0.0, 0.0), time=100.0 + half, frame="VNB", isp=ISP))
    traj = sim.run(100.0 + half + 2000.0, rtol=1e-13, atol=1e-6)
    r, v = traj.position[-1, 0], traj.velocity[-1, 0]
    energy = 0.5 * v @ v - mu / np.linalg.norm(r)
    e_vec = np.cross(v, np.cross(r, v)) / mu - r / np.linalg.norm(r)
    assert -mu / (2.0 * energy) == pytest.approx(r2, rel=1e-9)
    assert np.linalg.norm(e_vec) < 1e-9
    masses = M0 * np.exp(-np.cumsum([dv1, dv2]) / C)
    np.testing.assert_allclose(sim.burn_log()["mass_after"], masses, rtol=1e-13)
    np.testing.assert_allclose(sim.burn_log()["delta_v"], [dv1, dv2], rtol=1e-12)


def test_misaligned_nozzle_spins_the_body_as_the_closed_form():
    """Thrust T along body x through (0, d, 0): torque -d T about z; I_z falls with the propellant
    (dry + linear model), so omega_z(t) = -d T int dt / I_z(m(t))."""
    d, thrust, dry_iz = 0.05, 1000.0, 60.0
    prof = ThrustProfile([0.0, 60.0], thrust=[thrust, thrust])
    sim = _free("coupled")
    _ball(sim, inertia=(100.0, 100.0, 100.0), dry_inertia=(60.0, 60.0, dry_iz))
    sim.add_burn([0], FiniteBurn(prof, start=0.0, direction=(1.0, 0.0, 0.0), isp=ISP, thrust_point_body=(0.0, d, 0.0)))
    traj = sim.run(80.0, rtol=1e-12, atol=1e-12, record_every=80.0)

    def i_z(t):
        m = M0 - thrust * min(t, 60.0) / C
        return dry_iz + (m - (M0 - PROP)) * (100.0 - dry_iz) / PROP

    spin = -d * thrust * quad(lambda t: 1.0 / i_z(t), 0.0, 60.0)[0]
    assert traj.omega[-1, 0, 2] == pytest.approx(spin, rel=1e-9)
    m_end = M0 - thrust * 60.0 / C
    np.testing.assert_allclose(sim.population.numpy("obj_inertia")[0],
                               np.array([60.0, 60.0, dry_iz]) + (m_end - 600.0) * np.array([40.0, 40.0, 40.0]) / PROP,
                               rtol=1e-12)


def test_truncate_cuts_a_burn_to_the_propellant_left():
    prof = ThrustProfile([0.0, 200.0], thrust=[3000.0, 3000.0])  # 204 kg: more than the 150 left
    sim = _free()
    _ball(sim, propellant=150.0)
    with pytest.raises(ValueError, match="propellant"):
        sim.add_burn([0], FiniteBurn(prof, start=5.0, isp=ISP))
    sim.add_burn([0], FiniteBurn(prof, start=5.0, isp=ISP), if_short="truncate")
    sim.run(250.0, rtol=1e-12, atol=1e-9)
    log = sim.burn_log()
    assert sim.population.numpy("obj_mass")[0] == pytest.approx(M0 - 150.0, rel=1e-12)
    assert log["truncated"][0] and log["t_end"][0] == pytest.approx(5.0 + 150.0 * C / 3000.0, rel=1e-12)
    assert log["delta_v"][0] == pytest.approx(C * math.log(M0 / (M0 - 150.0)), rel=1e-12)
    with pytest.raises(ValueError, match="left"):
        sim.add_burn([0], ImpulsiveBurn((1.0, 0.0, 0.0), time=300.0, isp=ISP))


def test_burns_from_events_start_at_the_event_time():
    """A "burn" event with a time-less impulse, and a burn added by another event's handler."""
    from avid_warp.events import Outcome

    sim = _free()
    _ball(sim)
    sim.events.schedule(50.0, "burn", [0], burn=ImpulsiveBurn((0.0, 2.0, 0.0), frame="inertial", isp=ISP))

    def ignite(sim_, event, _rng):
        sim_.add_burn(event.ids, FiniteBurn(ThrustProfile([0.0, 10.0], thrust=[100.0, 100.0]), direction=(0.0, 0.0, 1.0),
                                            frame="inertial", isp=ISP), start=event.time)
        return Outcome(removed=np.zeros(0, dtype=np.int64), spawned=np.zeros(0, dtype=np.int64))

    sim.events.register("ignite", ignite)
    sim.events.schedule(80.0, "ignite", [0])
    traj = sim.run(100.0, rtol=1e-12, atol=1e-9)
    m1 = M0 * math.exp(-2.0 / C)
    vz = C * math.log(m1 / (m1 - 1000.0 / C))
    np.testing.assert_allclose(traj.velocity[-1, 0], [0.0, 2.0, vz], rtol=1e-12, atol=1e-12)
    assert traj.position[-1, 0, 1] - FAR[1] == pytest.approx(2.0 * 50.0, rel=1e-12)
    kinds = list(sim.events.log()["kind"])
    assert (kinds.count("burn"), kinds.count("ignite"), kinds.count("burn_end")) == (1, 1, 2)


def test_threads_split_the_burning_population_bit_for_bit(monkeypatch):
    n = 9000  # > 2 * 4096 rows: the CPU launch runs in thread slices
    rng = np.random.default_rng(3)
    out = []
    for threads in ("1", "2"):
        monkeypatch.setenv("AVID_WARP_CPU_THREADS", threads)
        sim = _free(attitude=False)
        r = FAR + rng.normal(0.0, 1e3, (n, 3)) * 0.0 + np.arange(n)[:, None] * np.array([10.0, 0.0, 0.0])
        sim.add_many(Body("d", M0, shape=Sphere(1.0)), r=r, v=np.zeros((n, 3)), propellant=PROP)
        ids = np.arange(0, n, 3)
        sim.add_burn(ids, FiniteBurn(ThrustProfile([0.0, 20.0], thrust=[500.0, 900.0]), start=5.0, isp=ISP))
        sim.run(40.0, rtol=1e-10, atol=1e-9)
        out.append((sim.population.numpy("obj_v"), sim.population.numpy("obj_mass")))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])
    assert out[0][0][0, 0] > 0.0 and out[0][0][1, 0] == 0.0  # row 0 burned, row 1 did not


@pytest.mark.parametrize("make, error, message", [
    (lambda: ThrustProfile([0.0, 5.0, 4.0], thrust=[1.0, 1.0, 1.0]), ValueError, "strictly increasing"),
    (lambda: ThrustProfile([1.0, 5.0], thrust=[1.0, 1.0]), ValueError, "must start at 0"),
    (lambda: ThrustProfile([0.0, 5.0], thrust=[1.0, -1.0]), ValueError, "thrust must be in [0"),
    (lambda: ThrustProfile([0.0, 5.0], thrust=[1.0, 1.0], acceleration=[1.0, 1.0]), ValueError, "exactly one"),
    (lambda: ThrustProfile([0.0, 5.0], acceleration=[1.0, 1.0], mass_flow=[1.0, 1.0]), ValueError, "mass_flow"),
    (lambda: FiniteBurn(ThrustProfile([0.0, 5.0], thrust=[1.0, 1.0]), 0.0), ValueError, "FiniteBurn.isp [s] is required"),
    (lambda: FiniteBurn(ThrustProfile([0.0, 5.0], thrust=[1.0, 1.0]), 0.0, isp=0.5), ValueError, "isp must be in"),
    (lambda: FiniteBurn(ThrustProfile([0.0, 5.0], thrust=[1.0, 1.0]), 0.0, isp=300, direction=(0, 0, 0)), ValueError,
     "non-zero direction"),
    (lambda: ImpulsiveBurn((1.0, 0.0, 0.0), 0.0, frame="LVLH", isp=300.0), ValueError, "frame must be one of"),
    (lambda: ImpulsiveBurn((1.0, 0.0, 0.0), 0.0, isp=math.nan), ValueError, "isp must be in"),
])
def test_bad_profiles_and_burns_are_refused_naming_the_field(make, error, message):
    with pytest.raises(error) as e:
        make()
    assert message in str(e.value)


@pytest.mark.parametrize("text, message", [
    ("time [s],thrust\n0,1\n1,1\n", "needs its unit"),
    ("time [s],thrust [lbf]\n0,1\n1,1\n", "needs its unit"),
    ("time [s],force [N]\n0,1\n1,1\n", "must be one of time"),
    ("time [s],thrust [kN]\n0,1\n2,1\n1,1\n", ":4: time must be strictly increasing"),
    ("time [s],thrust [N]\n0,1\n1,x\n", ":3: column 2 'thrust [N]' must be a number"),
    ("# only a comment\n", "no header line"),
])
def test_bad_profile_files_name_the_line(tmp_path, text, message):
    path = tmp_path / "motor.csv"
    path.write_text(text)
    with pytest.raises(ValueError) as e:
        ThrustProfile.from_csv(path)
    assert message in str(e.value) and str(path) in str(e.value)


def test_profile_file_units_are_converted(tmp_path):
    path = tmp_path / "motor.csv"
    path.write_text("# a test motor\ntime [min],thrust [kN],mass_flow [g/s]\n0,1.5,500\n1,2.0,700\n")
    prof = ThrustProfile.from_csv(path)
    np.testing.assert_array_equal(prof.time, [0.0, 60.0])
    np.testing.assert_array_equal(prof.value, [1500.0, 2000.0])
    np.testing.assert_allclose(prof.mass_flow, [0.5, 0.7])
    assert prof.source == "a test motor"


def test_bad_plans_are_refused_naming_the_object():
    sim = _free()
    _ball(sim)
    sim.add(Body("inert", 10.0, shape=Sphere(0.1)), r=FAR + 100.0, v=(0.0, 0.0, 0.0))
    burn = FiniteBurn(ThrustProfile([0.0, 10.0], thrust=[10.0, 10.0]), 20.0, isp=ISP)
    with pytest.raises(ValueError, match="propellant must be in"):
        _ball(sim, propellant=M0, r=FAR + 200.0)
    with pytest.raises(ValueError, match="'inert'.* has no propellant model"):
        sim.add_burn([1], burn)
    sim.add_burn([0], burn)
    with pytest.raises(ValueError, match="overlaps burn 0"):
        sim.add_burn([0], burn, start=25.0)
    with pytest.raises(ValueError, match="overlaps"):
        sim.add_burn([0], ImpulsiveBurn((1.0, 0.0, 0.0), 22.0, isp=ISP))
    with pytest.raises(ValueError, match="ids must be object indices"):
        sim.add_burn([5], burn)
    with pytest.raises(ValueError, match="not reversible"):
        sim.run(-10.0)
    sim.run(40.0)
    with pytest.raises(ValueError, match="cannot act in the past"):
        sim.add_burn([0], burn)
    with pytest.raises(TypeError, match="burn must be"):
        sim.events.schedule(50.0, "burn", [0], burn="fire")


def test_trigger_ignites_a_separated_stage_at_the_separation_time():
    """add_burn_trigger("separation", ..., objects="spawned", propellant=): both parts get 50 kg of
    propellant and fire at the separation time (60 s); their velocities change by the rocket equation."""
    from avid_warp.events.separation import ChildPose, composite_body

    half = Body("half", 400.0, shape=Sphere(0.5), inertia=(40.0, 40.0, 40.0))
    parent, children = composite_body("stack", [ChildPose(half, [0.0, 0.0, 1.0]), ChildPose(half, [0.0, 0.0, -1.0])])
    sim = _free("coupled")
    sim.add(parent, r=FAR, v=(0.0, 0.0, 0.0))
    sim.events.schedule(60.0, "separation", [0], children=children)
    burn = FiniteBurn(ThrustProfile([0.0, 10.0], thrust=[200.0, 200.0]), direction=(0.0, 0.0, 1.0), frame="inertial",
                      isp=ISP)
    sim.add_burn_trigger("separation", burn, objects="spawned", propellant=50.0)
    with pytest.raises(ValueError, match="without a start time"):
        sim.add_burn_trigger("separation", burn.at(5.0))
    sim.run(100.0, rtol=1e-12, atol=1e-9)
    log = sim.burn_log()
    assert sorted(log["obj"]) == [1, 2] and np.all(log["t_start"] == 60.0)
    dv = C * math.log(400.0 / (400.0 - 2000.0 / C))
    np.testing.assert_allclose(sim.population.numpy("obj_v")[1:, 2], dv, rtol=1e-12)
    np.testing.assert_allclose(sim.population.numpy("obj_mass")[1:], 400.0 - 2000.0 / C, rtol=1e-12)


def test_altitude_trigger_fires_at_the_crossing():
    """An impulse triggered at 500 km going down on an elliptic orbit (point mass): the final state is
    Kepler's from the crossing (found here by bisection on the closed form) with the delta-v there."""
    from avid_warp.coords import ecf_to_geodetic
    from avid_warp.dynamics.kepler import propagate
    from avid_warp.frames import ecf_from_eci

    gravity = GravityModel.point_mass()
    mu = gravity.mu
    r0, v0 = np.array([7.6e6, 0.0, 0.0]), np.array([0.0, 6.9e3, 1.2e3])  # near apogee, descending
    sim = Simulation("ECI", gravity, device="cpu", attitude=False, exact="off")
    _ball(sim, r=r0, v=v0)
    burn = ImpulsiveBurn((0.0, 0.0, 20.0), frame="inertial", isp=ISP)
    sim.add_altitude_trigger([0], 500e3, burn, crossing="down")
    traj = sim.run(3000.0, rtol=1e-12, atol=1e-6, record_every=600.0)

    def height(t):
        r, _ = propagate(r0, v0, t, mu=mu)
        return ecf_to_geodetic(ecf_from_eci(sim.earth, t, r)[0])[2]

    lo, hi = 0.0, 3000.0
    assert height(lo) > 500e3 > height(hi)
    while hi - lo > 1e-7:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if height(mid) > 500e3 else (lo, mid)
    log = sim.burn_log()
    assert log["t_start"][0] == pytest.approx(hi, abs=2e-6)
    r_c, v_c = propagate(r0, v0, hi, mu=mu)
    r_end, v_end = propagate(r_c, v_c + np.array([0.0, 0.0, 20.0]), 3000.0 - hi, mu=mu)
    assert np.linalg.norm(traj.position[-1, 0] - r_end) < 0.05  # 1e-6 s of 7 km/s, plus the integration
    assert np.linalg.norm(traj.velocity[-1, 0] - v_end) < 1e-4
    with pytest.raises(ValueError, match="dop853"):
        sim2 = Simulation("ECI", gravity, device="cpu", attitude=False)
        _ball(sim2, r=r0, v=v0)
        sim2.add_altitude_trigger([0], 500e3, burn)
        sim2.run(60.0, integrator="rk4", dt=10.0)
