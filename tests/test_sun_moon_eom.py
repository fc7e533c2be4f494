"""Sun/Moon third-body gravity and solar radiation pressure in the equations of motion (docs/third_body.md),
against references built here: a SciPy DOP853 orbit whose Sun and Moon come from astropy directly, the
closed-form tidal and cannonball accelerations at the recorded states, the flat plate's torque, the ECF
run against the ECI run turned into ECF, bit-identical CPU threads, and the missing-epoch error.

Reference frame: the package's ECI is the CIRS of the epoch (docs/third_body.md, "Frame and time"), so
the references take astropy's geometric geocentric positions (``get_body_barycentric`` of the body minus
the Earth's, GCRS axes) and turn them with ERFA's full IAU 2006/2000A GCRS -> CIRS matrix ``c2i06a`` of
the epoch (the package uses a truncated series for that matrix: within 0.12", test bound 0.3").
astropy's IERS auto-download is off: UTC -> TT/TDB needs no Earth-orientation table.
"""

import datetime as dt
import math

import numpy as np
import pytest

from avid_warp import Body, Earth, GravityModel, Simulation, Sphere
from avid_warp.environment import SolarRadiationPressure, ThirdBodyGravity
from avid_warp.environment import ephemeris as eph

EPOCH = dt.datetime(2024, 3, 20, 12, tzinfo=dt.timezone.utc)  # equinox: GEO passes through the shadow daily
R_GEO = 42164172.0  # [m]
P_1AU = 4.56e-6  # [N/m^2] (Montenbruck & Gill sec. 3.4.1)
FRAME_ERROR = 0.3 / 206264.806  # [rad] test bound of the package's GCRS -> ECI matrix against c2i06a


@pytest.fixture(autouse=True)
def _offline_astropy():
    iers = pytest.importorskip("astropy.utils.iers")
    with iers.conf.set_temp("auto_download", False):
        yield


def _mu():
    return float(GravityModel.point_mass().mu)


def _astropy_eci(t):
    """{"sun": (N, 3), "moon": (N, 3)} geometric geocentric positions [m] in the ECI of EPOCH at times t [s]."""
    import astropy.units as u
    import erfa
    from astropy.coordinates import get_body_barycentric
    from astropy.time import Time

    t0 = Time(EPOCH.replace(tzinfo=None), scale="utc")
    gcrs_to_cirs = erfa.c2i06a(t0.tt.jd1, t0.tt.jd2)
    times = t0 + np.asarray(t, dtype=np.float64) * u.s
    earth = get_body_barycentric("earth", times)
    return {b: np.atleast_2d((get_body_barycentric(b, times) - earth).xyz.to_value(u.m).T) @ gcrs_to_cirs.T
            for b in ("sun", "moon")}


def _tidal(mu, r, s):
    """mu (d/|d|^3 - s/|s|^3), d = s - r (the direct form; loses log10(s/r) digits: ~1e-12 relative at GEO)."""
    d = s - r
    return mu * (d / np.linalg.norm(d, axis=-1, keepdims=True) ** 3 - s / np.linalg.norm(s, axis=-1, keepdims=True) ** 3)


def _cannonball(r, s, cr, aom):
    """P Cr A/m (AU/|s - r|)^2 along (r - s)/|r - s|, sunlit."""
    d = r - s
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    return P_1AU * cr * aom * (eph.AU / dist) ** 2 * d / dist


def _geo_state():
    v = math.sqrt(_mu() / R_GEO) * np.array([0.0, math.cos(0.02), math.sin(0.02)])
    return np.array([R_GEO, 0.0, 0.0]), v


# ------------------------------------------------------------------------------ orbit against SciPy
def _reference_orbit(t_out, bodies, srp_aom=0.0, cr=1.3):
    """SciPy DOP853 (rtol 1e-12) of point-mass Earth + ``bodies`` (+ shadowless cannonball SRP), the Sun
    and Moon from astropy every 10 min through a cubic spline (its error: < 1e-3 m for the Moon)."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    mu = _mu()
    grid = np.arange(-3600.0, t_out[-1] + 3600.1, 600.0)
    pos = _astropy_eci(grid)
    spline = {b: CubicSpline(grid, pos[b]) for b in pos}
    gm = {"sun": eph.GM_SUN, "moon": eph.GM_MOON}

    def rhs(t, y):
        r = y[:3]
        acc = -mu * r / np.linalg.norm(r) ** 3
        for body in bodies:
            acc = acc + _tidal(gm[body], r, spline[body](t))
        if srp_aom:
            acc = acc + _cannonball(r, spline["sun"](t), cr, srp_aom)
        return np.concatenate([y[3:], acc])

    r0, v0 = _geo_state()
    sol = solve_ivp(rhs, (0.0, t_out[-1]), np.concatenate([r0, v0]), method="DOP853", rtol=1e-12, atol=1e-6,
                    t_eval=t_out)
    assert sol.success
    return sol.y[:3].T


def _sim_orbit(duration, samples, ephemeris, srp_aom=0.0, cr=1.3):
    srp = SolarRadiationPressure(shadow="none", cr=cr) if srp_aom else None
    sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", epoch=EPOCH,
                     third_body=ThirdBodyGravity(ephemeris=ephemeris), srp=srp)
    r0, v0 = _geo_state()
    mass = 1000.0
    sim.add(Body("geo", mass, shape=Sphere(1.0)), r=r0, v=v0, srp_area=srp_aom * mass if srp_aom else None)
    return sim.run(duration, rtol=1e-12, atol=1e-6, record_every=duration / samples)


# relative error of the tidal acceleration implied by the ephemeris error (docs/third_body.md): a direction
# error delta turns it by <= 6 delta relative (a = mu/d^3 (3 (r.s) s - r)), a distance error eps scales it by 3 eps
_EPHEMERIS_EPS = {
    # astropy source: the table's own positions are astropy's; left is the frame matrix (<= 0.3") and the
    # Hermite table (0.18 m Sun, 0.015 m Moon: < 1e-10 relative)
    "astropy": {"sun": 6 * FRAME_ERROR, "moon": 6 * FRAME_ERROR},
    # analytic series against astropy (2019-2035 maxima): Sun 0.0072 deg, 7.1e-5; Moon 0.070 deg, 1.15e-3
    "analytic": {"sun": 6 * math.radians(0.0072) + 3 * 7.1e-5, "moon": 6 * math.radians(0.070) + 3 * 1.15e-3},
}


@pytest.mark.parametrize("ephemeris, srp_aom", [("astropy", 0.0), ("analytic", 0.0), ("astropy", 0.02)])
def test_geo_orbit_with_sun_and_moon_matches_scipy_with_astropy_positions(ephemeris, srp_aom):
    """GEO (inclination 0.02 rad) for 1.5 days under point-mass Earth + Sun + Moon (+ shadowless cannonball
    SRP, A/m 0.02 m^2/kg, Cr 1.3) against SciPy DOP853 (rtol 1e-12) whose Sun and Moon are astropy's.

    Bound: the orbit's response is linear in the small perturbing acceleration, so an acceleration wrong
    by a fraction eps of a body's tidal term moves the orbit by about eps times the displacement D that
    body causes (measured from the reference with the body left out), with a factor 2 for the different
    pattern of the error in time: 2 (eps_moon D_moon + eps_sun D_sun) + 5 mm (two integrators at rtol
    1e-12). eps (``_EPHEMERIS_EPS``): astropy 8.7e-6 for both (the 0.3" frame bound), analytic 7.3e-3 +
    3.5e-3 = 1.1e-2 (Moon: 0.07 deg, 1.15e-3 in distance) and 9.7e-4 (Sun: 0.0072 deg, 7.1e-5). With
    D_moon = 3.4 km and D_sun = 4.0 km (measured) that is 0.13 m (astropy; measured 3.1 mm, with or
    without SRP) and 81 m (analytic; measured 5.7 m)."""
    duration, samples = 1.5 * 86400.0, 6
    t_out = np.linspace(0.0, duration, samples + 1)
    traj = _sim_orbit(duration, samples, ephemeris, srp_aom)
    ref = _reference_orbit(t_out, ("sun", "moon"), srp_aom)
    np.testing.assert_allclose(traj.t, t_out, rtol=0, atol=1e-6)
    shift = {body: np.max(np.linalg.norm(_reference_orbit(t_out, tuple({"sun", "moon"} - {body}), srp_aom) - ref,
                                         axis=-1)) for body in ("sun", "moon")}
    eps = _EPHEMERIS_EPS[ephemeris]
    bound = 2.0 * (eps["moon"] * shift["moon"] + eps["sun"] * shift["sun"]) + 5e-3
    err = np.max(np.linalg.norm(traj.position[:, 0] - ref, axis=-1))
    assert min(shift.values()) > 1000.0  # each body moves GEO by km in 1.5 days
    assert err < bound, (err, bound, shift)
    assert bound < 0.05 * min(shift.values())  # the test can tell a missing (or doubled) body


# ------------------------------------------------------------------------------ reported acceleration
def test_reported_acceleration_is_gravity_plus_tidal_plus_cannonball_and_no_srp_in_umbra():
    """At each recorded state (t = 0 .. 1200 s every 300 s, between the table's 1 h nodes), the trajectory's
    acceleration minus -mu r/|r|^3 equals sum_b mu_b (d/|d|^3 - s/|s|^3) + P Cr A/m (AU/|s - r|)^2 along
    (r - s)/|r - s| for a sunlit GEO object, and the tidal part alone for one behind the Earth (conical
    umbra: the separation of the Sun's and the Earth's centres, seen from it, < b - a). Sun and Moon from
    astropy (c2i06a): bound 6 x 0.3" of the tidal and SRP terms plus 1e-15 m/s^2 of rounding (the gravity
    subtracted is 0.22 m/s^2), far below the SRP term itself (1.2e-7 m/s^2)."""
    from avid_warp.environment.radiation import R_EARTH_SHADOW, R_SUN

    mu, mass, cr, aom = _mu(), 500.0, 1.3, 0.02
    sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", epoch=EPOCH,
                     third_body=ThirdBodyGravity(ephemeris="astropy"), srp=SolarRadiationPressure(shadow="conical"))
    s0 = _astropy_eci([0.0])["sun"][0]
    u_sun = s0 / np.linalg.norm(s0)
    side = np.cross([0.0, 0.0, 1.0], u_sun)
    side /= np.linalg.norm(side)
    lit = R_GEO * (0.5 * u_sun + math.sqrt(0.75) * side)  # 60 deg from the Sun line
    behind = -R_GEO * u_sun
    speed = math.sqrt(mu / R_GEO)
    for name, r in (("lit", lit), ("behind", behind)):
        v = speed * np.cross([0.0, 0.0, 1.0], r / R_GEO)
        sim.add(Body(name, mass, shape=Sphere(1.0)), r=r, v=v, cr=cr, srp_area=aom * mass)
    traj = sim.run(1200.0, rtol=1e-12, atol=1e-6, record_every=300.0)
    bodies = _astropy_eci(traj.t)
    r = traj.position
    s, m = bodies["sun"][:, None, :], bodies["moon"][:, None, :]
    tidal = _tidal(eph.GM_SUN, r, s) + _tidal(eph.GM_MOON, r, m)
    srp = _cannonball(r, s, cr, aom)
    d = s - r
    a = np.arcsin(R_SUN / np.linalg.norm(d, axis=-1))
    b = np.arcsin(R_EARTH_SHADOW / np.linalg.norm(r, axis=-1))
    c = np.arccos(np.sum(-r * d, axis=-1) / np.linalg.norm(r, axis=-1) / np.linalg.norm(d, axis=-1))
    assert np.all(c[:, 0] >= a[:, 0] + b[:, 0]) and np.all(c[:, 1] <= b[:, 1] - a[:, 1])  # lit / umbra throughout
    srp[:, 1] = 0.0
    residual = traj.acceleration + mu * r / np.linalg.norm(r, axis=-1, keepdims=True) ** 3 - tidal - srp
    tol = 6 * FRAME_ERROR * (np.linalg.norm(tidal, axis=-1) + np.linalg.norm(srp, axis=-1)) + 1e-15
    assert np.all(np.linalg.norm(residual, axis=-1) < tol)
    assert np.all(tol[:, 0] < 1e-3 * np.linalg.norm(srp[:, 0], axis=-1))


# ------------------------------------------------------------------------------ ECF = ECI turned
def _eclipse_run(frame, earth, duration, record_every):
    sim = Simulation(frame, GravityModel.point_mass(), device="cpu", earth=earth, epoch=EPOCH,
                     third_body=ThirdBodyGravity(ephemeris="analytic"), srp=SolarRadiationPressure(shadow="conical"))
    r0 = np.array([R_GEO, 0.0, 0.0])
    v0 = math.sqrt(_mu() / R_GEO) * np.array([0.0, 1.0, 0.0])  # equatorial at the equinox: through the shadow
    if frame == "ECF":
        rot = earth.ecf_to_eci_matrix(0.0)
        r0, v0 = r0 @ rot, v0 @ rot - np.cross(earth.omega_vector, r0 @ rot)
    sim.add(Body("geo", 800.0, shape=Sphere(1.0)), r=r0, v=v0, cr=1.5, srp_area=20.0)
    return sim.run(duration, rtol=1e-12, atol=1e-6, record_every=record_every, dt=60.0)


def test_ecf_run_is_the_eci_run_turned_into_ecf():
    """The same GEO object (Sun + Moon, cannonball SRP with the conical shadow, one eclipse in the day) run
    in ECI and in ECF (Earth at the epoch's rotation angle): the ECF trajectory is Rz(-theta(t)) of the
    ECI one in position, R^T v - w x r in velocity, R^T a - 2 w x v - w x (w x r) in acceleration.

    Steps capped at 60 s (penumbra: 2 min at GEO): at rtol 1e-12 alone DOP853 takes ~1500 s steps across
    the shadow's edges and misses them by 1.4 m a day in either frame (docs/third_body.md, "Accuracy at
    shadow crossings"); capped, the two frames agree to 1.6e-5 m, 4e-10 m/s, 1.4e-14 m/s^2 (measured)."""
    earth = Earth.at_epoch(EPOCH)
    duration, every = 86400.0, 3 * 3600.0
    eci = _eclipse_run("ECI", earth, duration, every)
    ecf = _eclipse_run("ECF", earth, duration, every)
    rot_t = np.swapaxes(earth.ecf_to_eci_matrix(eci.t), -1, -2)  # ECI -> ECF at each sample
    w = earth.omega_vector
    r_f = np.einsum("tij,tj->ti", rot_t, eci.position[:, 0])
    v_f = np.einsum("tij,tj->ti", rot_t, eci.velocity[:, 0]) - np.cross(w, r_f)
    a_f = (np.einsum("tij,tj->ti", rot_t, eci.acceleration[:, 0]) - 2.0 * np.cross(w, v_f)
           - np.cross(w, np.cross(w, r_f)))
    assert np.max(np.linalg.norm(ecf.position[:, 0] - r_f, axis=-1)) < 1e-4
    assert np.max(np.linalg.norm(ecf.velocity[:, 0] - v_f, axis=-1)) < 1e-8
    assert np.max(np.linalg.norm(ecf.acceleration[:, 0] - a_f, axis=-1)) < 1e-13
    # the eclipse happened: the SRP term (4.56e-6 * 1.5 * 20 / 800 = 1.7e-7 m/s^2) was off for a while
    sun = eph.body_positions(EPOCH, np.linspace(0.0, duration, 97), "sun", "analytic")
    theta = np.linspace(0.0, duration, 97) * math.sqrt(_mu() / R_GEO ** 3)
    r = R_GEO * np.stack([np.cos(theta), np.sin(theta), 0.0 * theta], axis=-1)
    from avid_warp.environment.radiation import shadow_factor

    assert np.any(shadow_factor(r, sun, "conical") == 0.0) and np.any(shadow_factor(r, sun, "conical") == 1.0)


# ------------------------------------------------------------------------------ flat plate torque
def _plate_force(n, e, area, dist, specular, diffuse):
    """Montenbruck & Gill eq. 3.75 + Lambertian diffuse, sunlit one-sided plate (n . e > 0) [N]."""
    cos_t = float(n @ e)
    p = P_1AU * (eph.AU / dist) ** 2
    return -p * area * cos_t * ((1.0 - specular) * e + 2.0 * (specular * cos_t + diffuse / 3.0) * n)


def _quat_rotate(q, v):
    x = np.asarray(q[:3])
    return v + 2.0 * q[3] * np.cross(x, v) + 2.0 * np.cross(x, np.cross(x, v))


@pytest.mark.parametrize("rotation", ["split", "coupled"])
def test_flat_plate_offset_gives_torque_offset_cross_force(rotation):
    """A flat plate (area 4 m^2, specular 0.3, diffuse 0.2, normal body x) whose centre of pressure is
    offset c = (0.2, -0.1, 0.5) m from the centre of mass: the reported angular acceleration is
    I^-1 (c x F_body - omega x I omega) and the acceleration gravity + F/m (F from M&G eq. 3.75 with the
    Sun of the analytic source, the run's; shadow off), to 1e-9 relative (+ 1e-15 m/s^2, the rounding of
    the 0.22 m/s^2 of gravity subtracted). Integrated 20 s from rest, the
    body rate is I^-1 (c x F_body) t to 1e-5 of its norm (the plate turns by 5e-7 rad meanwhile), in both rotation
    schemes (the split scheme applies the torque as kicks)."""
    mu, mass = _mu(), 50.0
    inertia = np.array([2000.0, 3000.0, 4000.0])
    offset = np.array([0.2, -0.1, 0.5])
    srp = SolarRadiationPressure(model="flat_plate", shadow="none", normal_body=(1.0, 0.0, 0.0), area=4.0,
                                 specular=0.3, diffuse=0.2, offset_body=tuple(offset))
    r0 = np.array([0.0, R_GEO, 0.0])
    sun0 = eph.body_positions(EPOCH, [0.0], "sun", "analytic")[0]
    e0 = (sun0 - r0) / np.linalg.norm(sun0 - r0)
    # attitude: body x (the normal) 50 deg from the Sun direction, turned about e0 x z
    axis = np.cross(e0, [0.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    half = 0.5 * math.radians(50.0)
    q_turn = np.append(math.sin(half) * axis, math.cos(half))
    # q0 takes body x onto e0, then q_turn tilts it: q = q_turn (x) q0
    a0 = np.cross([1.0, 0.0, 0.0], e0)
    h0 = 0.5 * math.acos(float(e0[0]))
    q0 = np.append(math.sin(h0) * a0 / np.linalg.norm(a0), math.cos(h0))
    q = np.append(q_turn[3] * q0[:3] + q0[3] * q_turn[:3] + np.cross(q_turn[:3], q0[:3]),
                  q_turn[3] * q0[3] - q_turn[:3] @ q0[:3])
    n_eci = _quat_rotate(q, np.array([1.0, 0.0, 0.0]))
    assert float(n_eci @ e0) == pytest.approx(math.cos(math.radians(50.0)), abs=1e-12)
    omega0 = np.array([1e-5, -2e-5, 5e-6])
    v0 = math.sqrt(mu / R_GEO) * np.array([-1.0, 0.0, 0.0])
    body = Body("plate", mass, shape=Sphere(1.0), inertia=tuple(inertia))

    def run(omega, duration):
        sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", epoch=EPOCH, srp=srp, rotation=rotation)
        sim.add(body, r=r0, v=v0, q=q, omega=omega)
        return sim.run(duration, rtol=1e-12, atol=1e-9, record_every=duration)

    traj = run(omega0, 1.0)
    force = _plate_force(n_eci, e0, 4.0, np.linalg.norm(sun0 - r0), 0.3, 0.2)
    q_inv = np.append(-q[:3], q[3])
    torque = np.cross(offset, _quat_rotate(q_inv, force))
    omega_dot = (torque - np.cross(omega0, inertia * omega0)) / inertia
    np.testing.assert_allclose(traj.angular_acceleration[0, 0], omega_dot, rtol=1e-9, atol=0)
    accel = -mu * r0 / np.linalg.norm(r0) ** 3 + force / mass
    assert np.linalg.norm(traj.acceleration[0, 0] - accel) < 1e-9 * np.linalg.norm(force / mass) + 1e-15
    spun = run((0.0, 0.0, 0.0), 20.0)
    expected = torque / inertia * 20.0
    assert np.linalg.norm(spun.omega[-1, 0] - expected) < 1e-5 * np.linalg.norm(expected)


# ------------------------------------------------------------------------------ threads and errors
def test_threaded_cpu_launch_with_srp_is_bit_identical(monkeypatch):
    """N = 9000 (> 2 x 4096: the CPU launch is cut into per-thread slices, and with them the per-object SRP
    arrays, avid_warp/stepping.py ``_params_rows``), each object its own srp_area and cr: states and
    reported accelerations with AVID_WARP_CPU_THREADS=2 are bit-identical to one thread, and the slices
    did start past row 0 (a wrong slice would hand the second thread the first thread's areas)."""
    from avid_warp import stepping

    n = 9000
    rng = np.random.default_rng(7)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(u, rng.normal(size=(n, 3)))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    radius = 8.0e6
    r, v = radius * u, math.sqrt(_mu() / radius) * w
    area, cr = rng.uniform(0.5, 20.0, n), rng.uniform(1.0, 2.0, n)
    starts = []
    real = stepping._params_rows

    def spy(x, a, b):
        starts.append(a)
        return real(x, a, b)

    monkeypatch.setattr(stepping, "_params_rows", spy)
    out = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("AVID_WARP_CPU_THREADS", threads)
        sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", epoch=EPOCH, attitude=False,
                         srp=SolarRadiationPressure(shadow="conical"), third_body=ThirdBodyGravity())
        sim.add_many(Body("d", 100.0, shape=Sphere(1.0)), r=r, v=v, srp_area=area, cr=cr)
        out[threads] = sim.run(60.0, record_every=30.0)
    assert max(starts) > 0
    for name in ("position", "velocity", "acceleration"):
        np.testing.assert_array_equal(getattr(out["2"], name), getattr(out["1"], name), err_msg=name)
    # the areas mattered: the SRP term of each object is nu P Cr A/m (AU/|s - r|)^2 (2e-8 .. 2e-6 m/s^2)
    from avid_warp.environment.radiation import shadow_factor

    free = Simulation("ECI", GravityModel.point_mass(), device="cpu", epoch=EPOCH, attitude=False,
                      third_body=ThirdBodyGravity())
    free.add_many(Body("d", 100.0, shape=Sphere(1.0)), r=r[:50], v=v[:50])
    extra = np.linalg.norm(out["1"].acceleration[0, :50] - free.run(30.0).acceleration[0], axis=-1)
    sun = eph.body_positions(EPOCH, [0.0], "sun", "analytic")[0]
    nu = shadow_factor(r[:50], sun, "conical")
    expected = nu * P_1AU * cr[:50] * area[:50] / 100.0 * (eph.AU / np.linalg.norm(sun - r[:50], axis=-1)) ** 2
    assert np.sum(nu == 1.0) > 20 and np.sum(nu == 0.0) > 2
    np.testing.assert_allclose(extra, expected, rtol=1e-6, atol=1e-15)


def test_third_body_or_srp_without_an_epoch_is_refused():
    for kwargs in ({"third_body": ThirdBodyGravity()}, {"srp": SolarRadiationPressure()}):
        with pytest.raises(ValueError, match=r"need the epoch of t = 0.*epoch=datetime"):
            Simulation("ECI", GravityModel.point_mass(), device="cpu", **kwargs)
    with pytest.raises(TypeError, match="epoch must be a datetime"):
        Simulation("ECI", device="cpu", epoch="2024-03-20", third_body=ThirdBodyGravity())
    with pytest.raises(ValueError, match="srp_area > 0 needs radiation pressure"):
        Simulation("ECI", device="cpu", epoch=EPOCH).add(Body("b", 1.0, shape=Sphere(0.1)), r=(R_GEO, 0, 0),
                                                         v=(0, 3074.7, 0), srp_area=1.0)
