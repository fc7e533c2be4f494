"""Sun and Moon third-body gravity, ephemerides, Earth shadow and solar radiation pressure (issue 15 item 4):
device functions against extended-precision and closed-form references, the analytic series against
astropy, and the host configuration's input checks."""

import datetime as dt
import math

import mpmath
import numpy as np
import pytest
import warp as wp

from avid_warp.environment import ephemeris as eph
from avid_warp.environment import radiation as rad
from avid_warp.environment import third_body as tbh
from avid_warp.kernels import third_body as kt

EPOCH = dt.datetime(2024, 3, 20, 12, 0, 0, tzinfo=dt.timezone.utc)
R_LEO = 6778137.0
R_GEO = 42164172.0


# ------------------------------------------------------------------------------------- test kernels
@wp.kernel
def _point_mass_kernel(mu: wp.float64, r: wp.array(dtype=wp.vec3d), s: wp.array(dtype=wp.vec3d),
                       acc_out: wp.array(dtype=wp.vec3d)):
    i = wp.tid()
    acc_out[i] = kt.point_mass_acc(mu, r[i], s[i])


@wp.kernel
def _third_body_kernel(tb: kt.ThirdBodies, t: wp.array(dtype=wp.float64), r: wp.array(dtype=wp.vec3d),
                       acc_out: wp.array(dtype=wp.vec3d), sun_out: wp.array(dtype=wp.vec3d),
                       moon_out: wp.array(dtype=wp.vec3d)):
    i = wp.tid()
    acc_out[i] = kt.third_body_acc(tb, t[i], r[i])
    sun_out[i] = kt.sun_position(tb, t[i])
    moon_out[i] = kt.moon_position(tb, t[i])


@wp.kernel
def _srp_kernel(r: wp.array(dtype=wp.vec3d), r_sun: wp.array(dtype=wp.vec3d), normal: wp.array(dtype=wp.vec3d),
                model: int, cr: wp.float64, area_over_mass: wp.float64, area: wp.float64, specular: wp.float64,
                diffuse: wp.float64, nu_out: wp.array(dtype=wp.float64), acc_out: wp.array(dtype=wp.vec3d),
                force_out: wp.array(dtype=wp.vec3d)):
    i = wp.tid()
    nu = kt.shadow_factor(r[i], r_sun[i], model)
    nu_out[i] = nu
    acc_out[i] = kt.srp_cannonball_acc(r[i], r_sun[i], cr, area_over_mass, nu)
    force_out[i] = kt.srp_flat_plate_force(normal[i], area, r[i], r_sun[i], specular, diffuse, nu)


def _vec(x, device):
    return wp.array(np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64), dtype=wp.vec3d, device=device)


def _poisoned(n, dtype, device):
    shape = (n,) if dtype is wp.float64 else (n, 3)
    return wp.array(np.full(shape, np.nan), dtype=dtype, device=device)


def _device_point_mass(mu, r, s, device):
    out = _poisoned(len(r), wp.vec3d, device)
    wp.launch(_point_mass_kernel, dim=len(r), inputs=[mu, _vec(r, device), _vec(s, device)], outputs=[out],
              device=device)
    return out.numpy()


def _srp(r, r_sun, device, *, model=2, normal=None, cr=1.0, aom=1.0, area=1.0, specular=0.0, diffuse=0.0):
    r, r_sun = np.atleast_2d(r), np.broadcast_to(r_sun, np.shape(np.atleast_2d(r)))
    normal = np.broadcast_to([1.0, 0.0, 0.0] if normal is None else normal, r.shape)
    nu, acc, force = (_poisoned(len(r), d, device) for d in (wp.float64, wp.vec3d, wp.vec3d))
    wp.launch(_srp_kernel, dim=len(r), inputs=[_vec(r, device), _vec(r_sun, device), _vec(normal, device), model,
                                               cr, aom, area, specular, diffuse], outputs=[nu, acc, force],
              device=device)
    return nu.numpy(), acc.numpy(), force.numpy()


def _mp_two_term(mu, r, s):
    """mu (d/|d|^3 - s/|s|^3) in 50-digit arithmetic from the float64 inputs (the direct formula)."""
    mpmath.mp.dps = 50
    out = []
    for ri, si in zip(r, s):
        rv = [mpmath.mpf(float(x)) for x in ri]
        sv = [mpmath.mpf(float(x)) for x in si]
        dv = [a - b for a, b in zip(sv, rv)]
        dn3 = mpmath.sqrt(sum(x * x for x in dv)) ** 3
        sn3 = mpmath.sqrt(sum(x * x for x in sv)) ** 3
        out.append([float(mpmath.mpf(mu) * (dx / dn3 - sx / sn3)) for dx, sx in zip(dv, sv)])
    return np.array(out)


def _directions(n, seed):
    u = np.random.default_rng(seed).normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


# ------------------------------------------------------------------------------------- third body
@pytest.mark.parametrize("radius", [R_LEO, R_GEO], ids=["LEO", "GEO"])
@pytest.mark.parametrize("body", ["sun", "moon"])
def test_point_mass_acc_matches_extended_precision_and_beats_the_direct_form(device, radius, body):
    mu = eph.GM_SUN if body == "sun" else eph.GM_MOON
    s = eph.body_positions(EPOCH, np.linspace(0.0, 20 * 86400.0, 12), body)
    r = radius * _directions(12, 1)
    ref = _mp_two_term(mu, r, s)
    scale = np.linalg.norm(ref, axis=1)
    safe = np.max(np.linalg.norm(_device_point_mass(mu, r, s, device) - ref, axis=1) / scale)
    host = np.max(np.linalg.norm(tbh.point_mass_acc(mu, r, s) - ref, axis=1) / scale)
    d = s - r
    direct = mu * (d / np.linalg.norm(d, axis=1, keepdims=True) ** 3 - s / np.linalg.norm(s, axis=1, keepdims=True) ** 3)
    naive = np.max(np.linalg.norm(direct - ref, axis=1) / scale)
    assert safe < 2e-15 and host < 2e-15
    if radius == R_LEO and body == "sun":  # 4.3 digits lost by the direct form: the safe form must win
        assert naive > 1e-13 and naive > 100 * safe


@pytest.mark.parametrize("body", ["sun", "moon"])
def test_point_mass_acc_is_the_tidal_acceleration_along_and_across_the_body_line(device, body):
    mu = eph.GM_SUN if body == "sun" else eph.GM_MOON
    s = eph.body_positions(EPOCH, [0.0], body)[0]
    dist = np.linalg.norm(s)
    u = s / dist
    w = np.cross(u, [0.0, 0.0, 1.0])
    w /= np.linalg.norm(w)
    x = np.array([R_LEO, -R_LEO, R_GEO, -R_GEO])
    r = np.concatenate([x[:, None] * u, R_GEO * w[None, :]])
    acc = _device_point_mass(mu, r, np.broadcast_to(s, r.shape), device)
    along = acc[:4] @ u
    np.testing.assert_allclose(acc, _mp_two_term(mu, r, np.broadcast_to(s, r.shape)), rtol=2e-15, atol=0.0)
    tidal = tbh.tidal_acc_along_line(mu, dist, x)
    eps = x / dist  # exact ratio on the line: ((1 - eps)^-2 - 1) / (2 eps) = 1 + 3 eps / 2 + 2 eps^2 + ...
    assert np.all(np.abs(along / tidal - 1.0 - 1.5 * eps) <= 3.0 * eps**2)
    np.testing.assert_allclose(np.linalg.norm(acc[:4] - along[:, None] * u, axis=1), 0.0, atol=1e-12 * np.abs(along).max())
    across = acc[4] @ w  # compression across the line: -mu y / d^3 (1 + O((y/d)^2))
    assert abs(across / (-mu * R_GEO / dist**3) - 1.0) < 2.0 * (R_GEO / dist) ** 2 + 1e-12


def test_third_body_acc_and_table_positions_on_the_device(device):
    gravity = tbh.ThirdBodyGravity()
    table = gravity.table(EPOCH, 3 * 86400.0)
    t = np.concatenate([table.t[:-1] + 0.5 * table.t_step, [0.0, table.t_end]])
    r = np.vstack([R_LEO * _directions(len(t) // 2, 2), R_GEO * _directions(len(t) - len(t) // 2, 3)])
    acc, sun, moon = (_poisoned(len(t), wp.vec3d, device) for _ in range(3))
    wp.launch(_third_body_kernel, dim=len(t), inputs=[gravity.device_struct(table, device),
                                                      wp.array(t, dtype=wp.float64, device=device), _vec(r, device)],
              outputs=[acc, sun, moon], device=device)
    # the device's Hermite is the host's, and both stay within a metre of the series between nodes
    np.testing.assert_allclose(sun.numpy(), table.position("sun", t), rtol=1e-14)
    np.testing.assert_allclose(moon.numpy(), table.position("moon", t), rtol=1e-14)
    assert np.abs(sun.numpy() - eph.body_positions(EPOCH, t, "sun")).max() < 1.0
    assert np.abs(moon.numpy() - eph.body_positions(EPOCH, t, "moon")).max() < 0.1
    np.testing.assert_allclose(acc.numpy(), gravity.acceleration(table, t, r), rtol=1e-12, atol=1e-22)
    moon_only = tbh.ThirdBodyGravity(bodies=("moon",))
    out = _poisoned(len(t), wp.vec3d, device)
    wp.launch(_third_body_kernel, dim=len(t), inputs=[moon_only.device_struct(table, device),
                                                      wp.array(t, dtype=wp.float64, device=device), _vec(r, device)],
              outputs=[out, sun, moon], device=device)
    np.testing.assert_allclose(out.numpy(), tbh.point_mass_acc(eph.GM_MOON, r, table.position("moon", t)), rtol=1e-12)
    wp.launch(_third_body_kernel, dim=len(t), inputs=[tbh.no_third_bodies_struct(device),
                                                      wp.array(t, dtype=wp.float64, device=device), _vec(r, device)],
              outputs=[out, sun, moon], device=device)
    np.testing.assert_array_equal(out.numpy(), 0.0)


# ------------------------------------------------------------------------------------- ephemerides
def test_gcrs_to_eci_matrix_is_erfas_c2i06a_within_a_third_of_an_arcsecond():
    erfa = pytest.importorskip("erfa")
    for year in (2000, 2012, 2024, 2040):
        epoch = dt.datetime(year, 7, 1)
        days = float(eph.julian_centuries_tt(epoch, 0.0)) * 36525.0
        ref = erfa.c2i06a(2451545.0, days)
        assert np.abs(eph.gcrs_to_eci_matrix(epoch) - ref).max() < 0.3 * math.pi / 648000.0, year


def test_analytic_series_against_astropy_over_a_year():
    """The accuracy stated in ephemeris.py and docs/third_body.md (measured: Sun 0.0058 deg, 5.1e-5 in
    distance; Moon 397 km, 0.055 deg, 374 km in distance over 2024, hourly)."""
    pytest.importorskip("astropy")
    epoch = dt.datetime(2024, 1, 1)
    t = np.arange(0.0, 366 * 86400.0, 3 * 3600.0)
    for body, max_angle, max_dist_rel, max_pos in (("sun", 0.007, 6e-5, 2e7), ("moon", 0.065, 1.15e-3, 4.5e5)):
        a = eph.body_positions(epoch, t, body, "analytic")
        ref = eph.body_positions(epoch, t, body, "astropy")
        na, nr = np.linalg.norm(a, axis=1), np.linalg.norm(ref, axis=1)
        angle = np.degrees(np.arccos(np.clip(np.sum(a * ref, axis=1) / (na * nr), -1.0, 1.0)))
        assert angle.max() < max_angle, body
        assert np.abs(na / nr - 1.0).max() < max_dist_rel, body
        assert np.linalg.norm(a - ref, axis=1).max() < max_pos, body


def test_astropy_table_interpolates_its_source_and_is_geometric():
    pytest.importorskip("astropy")
    table = tbh.ThirdBodyGravity(ephemeris="astropy", step=3 * 3600.0).table(EPOCH, 2 * 86400.0)
    mid = table.t[:-1] + 0.5 * table.t_step
    for body, tol in (("sun", 1.0), ("moon", 2.0)):  # measured 0.18 m, 0.41 m at 3 h
        assert np.abs(table.position(body, mid) - eph.body_positions(EPOCH, mid, body, "astropy")).max() < tol
    # geometric, not apparent: astropy's get_sun (GCRS) is 20" (aberration) away from the table's Sun
    from astropy.coordinates import get_sun
    from astropy.time import Time

    apparent = get_sun(Time(EPOCH.replace(tzinfo=None), scale="utc")).cartesian.xyz.to_value("m")
    geometric = eph.astropy_gcrs(EPOCH, [0.0], "sun")[0]
    angle = math.degrees(math.acos(apparent @ geometric / np.linalg.norm(apparent) / np.linalg.norm(geometric))) * 3600
    assert 15.0 < angle < 25.0


# ------------------------------------------------------------------------------------- shadow
def _shadow_geometry():
    r_sun = np.array([eph.AU, 0.0, 0.0])
    dist = eph.AU
    l_u = dist * rad.R_EARTH_SHADOW / (rad.R_SUN - rad.R_EARTH_SHADOW)  # umbra vertex behind the Earth
    l_p = dist * rad.R_EARTH_SHADOW / (rad.R_SUN + rad.R_EARTH_SHADOW)  # penumbra vertex in front
    x = 2.0e7  # distance behind the Earth's centre [m]
    rho_u = (l_u - x) * math.tan(math.asin(rad.R_EARTH_SHADOW / l_u))
    rho_p = (l_p + x) * math.tan(math.asin(rad.R_EARTH_SHADOW / l_p))
    return r_sun, x, rho_u, rho_p


def test_shadow_umbra_sunlight_and_penumbra_edges_match_the_tangent_cones(device):
    r_sun, x, rho_u, rho_p = _shadow_geometry()
    rho = np.array([0.0, rho_u - 10.0, rho_u + 10.0, 0.5 * (rho_u + rho_p), rho_p - 10.0, rho_p + 10.0, 0.0])
    r = np.stack([np.full_like(rho, -x), rho, np.zeros_like(rho)], axis=1)
    r[-1, 0] = +x  # on the day side
    nu, _, _ = _srp(r, r_sun, device, model=kt.SHADOW_CONICAL)
    assert nu[0] == 0.0 and nu[1] == 0.0 and nu[5] == 1.0 and nu[6] == 1.0
    assert 0.0 < nu[2] < 1e-3 and 1.0 - 1e-3 < nu[4] < 1.0 and 0.2 < nu[3] < 0.8
    np.testing.assert_allclose(nu, rad.shadow_factor(r, r_sun, "conical"), atol=1e-12)
    # the penumbra's width at x: 2 x (R_sun / AU) to first order, with the cone geometry
    assert abs((rho_p - rho_u) / (2.0 * x * rad.R_SUN / eph.AU) - 1.0) < 1e-3
    # mid-penumbra: the visible fraction of the solar disk, counted on a grid in the sky plane
    rr = r[3]
    d = r_sun - rr
    a, b = math.asin(rad.R_SUN / np.linalg.norm(d)), math.asin(rad.R_EARTH_SHADOW / np.linalg.norm(rr))
    c = math.atan2(np.linalg.norm(np.cross(rr, d)), -rr @ d)
    g = np.linspace(-a, a, 1501)
    gx, gy = np.meshgrid(g, g)
    disk = gx**2 + gy**2 <= a * a
    seen = disk & ((gx - c) ** 2 + gy**2 > b * b)
    assert abs(nu[3] - seen.sum() / disk.sum()) < 2e-3


def test_cylindrical_shadow_and_none(device):
    r_sun = np.array([0.0, eph.AU, 0.0])
    r = np.array([[0.0, -R_GEO, 0.0], [0.99 * rad.R_EARTH_SHADOW, -R_GEO, 0.0], [1.01 * rad.R_EARTH_SHADOW, -R_GEO, 0.0],
                  [0.0, R_GEO, 0.0], [R_LEO, 0.0, 0.0]])
    nu, _, _ = _srp(r, r_sun, device, model=kt.SHADOW_CYLINDRICAL)
    np.testing.assert_array_equal(nu, [0.0, 0.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(rad.shadow_factor(r, r_sun, "cylindrical"), nu)
    nu_none, _, _ = _srp(r, r_sun, device, model=kt.SHADOW_NONE)
    np.testing.assert_array_equal(nu_none, 1.0)


def test_shadow_ids_and_constants_agree_with_the_host():
    assert [kt.SHADOW_NONE, kt.SHADOW_CYLINDRICAL, kt.SHADOW_CONICAL] == [rad.SHADOW_MODELS.index(m) for m in rad.SHADOW_MODELS]
    assert (kt.R_SUN, kt.R_EARTH_SHADOW, kt.AU, kt.SRP_P_1AU) == (rad.R_SUN, rad.R_EARTH_SHADOW, eph.AU,
                                                                 rad.SRP_PRESSURE_1AU)


# ------------------------------------------------------------------------------------- radiation pressure
def test_cannonball_at_one_au_is_p_cr_a_over_m_away_from_the_sun(device):
    r = np.array([[R_GEO, 0.0, 0.0]])
    u = np.array([0.6, 0.8, 0.0])
    r_sun = r[0] + eph.AU * u
    _, acc, _ = _srp(r, r_sun, device, model=kt.SHADOW_NONE, cr=1.5, aom=0.02)
    np.testing.assert_allclose(acc[0], -1.5 * 0.02 * 4.56e-6 * u, rtol=1e-14)
    np.testing.assert_allclose(rad.srp_cannonball_acc(r, r_sun, 1.5, 0.02), acc, rtol=1e-14)
    _, acc2, _ = _srp(r, r[0] + 2.0 * eph.AU * u, device, model=kt.SHADOW_NONE, cr=1.5, aom=0.02)
    np.testing.assert_allclose(acc2[0], acc[0] / 4.0, rtol=1e-14)  # inverse square


def test_flat_plate_specular_doubles_absorbed_and_pushes_along_the_normal(device):
    r = np.array([R_GEO, 0.0, 0.0])
    u = np.array([0.0, 1.0, 0.0])
    r_sun = r + eph.AU * u
    p, area = 4.56e-6, 2.0
    _, _, absorbed = _srp(r, r_sun, device, model=kt.SHADOW_NONE, normal=u, area=area)
    _, _, mirror = _srp(r, r_sun, device, model=kt.SHADOW_NONE, normal=u, area=area, specular=1.0)
    _, _, lambert = _srp(r, r_sun, device, model=kt.SHADOW_NONE, normal=u, area=area, diffuse=1.0)
    np.testing.assert_allclose(absorbed[0], -p * area * u, rtol=1e-14)
    np.testing.assert_allclose(mirror[0], 2.0 * absorbed[0], rtol=1e-14)
    np.testing.assert_allclose(lambert[0], (1.0 + 2.0 / 3.0) * absorbed[0], rtol=1e-14)
    theta = math.radians(50.0)
    n = np.array([math.sin(theta), math.cos(theta), 0.0])  # 50 deg off the Sun line
    _, _, oblique = _srp(r, r_sun, device, model=kt.SHADOW_NONE, normal=n, area=area, specular=1.0)
    np.testing.assert_allclose(oblique[0], -2.0 * p * area * math.cos(theta) ** 2 * n, rtol=1e-13)
    _, _, mixed = _srp(r, r_sun, device, model=kt.SHADOW_NONE, normal=n, area=area, specular=0.3, diffuse=0.2)
    np.testing.assert_allclose(mixed[0], rad.srp_flat_plate_force(n, area, r, r_sun, 0.3, 0.2)[0], rtol=1e-13)
    _, _, unlit = _srp(r, r_sun, device, model=kt.SHADOW_NONE, normal=-u, area=area, specular=1.0)
    np.testing.assert_array_equal(unlit[0], 0.0)


def test_solar_radiation_pressure_config_acceleration():
    srp = rad.SolarRadiationPressure(cr=1.2, area_over_mass=0.05, shadow="conical")
    r_sun = eph.body_positions(EPOCH, [0.0], "sun")[0]
    r = np.array([R_GEO * r_sun / np.linalg.norm(r_sun), -R_GEO * r_sun / np.linalg.norm(r_sun)])
    acc = srp.acceleration(r, r_sun)
    assert np.all(acc[1] == 0.0) and np.linalg.norm(acc[0]) > 0.9 * 1.2 * 0.05 * 4.56e-6
    plate = rad.SolarRadiationPressure(model="flat_plate", normal_body=(0.0, 0.0, 2.0), area=3.0, specular=0.5)
    half_turn = [math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4)]  # body z -> ECI -y
    acc = plate.acceleration(r[:1], r_sun, mass=[10.0], q=half_turn)
    n = np.array([0.0, -1.0, 0.0])
    np.testing.assert_allclose(acc, rad.srp_flat_plate_force(n, 3.0, r[:1], r_sun, 0.5, 0.0) / 10.0, rtol=1e-12,
                               atol=1e-25)


# ------------------------------------------------------------------------------------- inputs
@pytest.mark.parametrize("kwargs, match", [
    ({"model": "sphere"}, "model must be one of"),
    ({"shadow": "umbra"}, "shadow must be one of"),
    ({"cr": -0.1}, r"cr must be in \[0, 2.5\]"),
    ({"cr": "x"}, "cr must be a number"),
    ({"area_over_mass": 0.0}, "area_over_mass must be > 0"),
    ({"area_over_mass": float("nan")}, "area_over_mass must be in"),
    ({"specular": 0.7, "diffuse": 0.4}, "specular \\+ diffuse must be <= 1"),
    ({"diffuse": 1.5}, r"diffuse must be in \[0, 1\]"),
    ({"normal_body": (0.0, 0.0, 0.0)}, "normal_body must be a finite 3-vector"),
    ({"normal_body": (1.0, 0.0)}, "normal_body must be a finite 3-vector"),
])
def test_solar_radiation_pressure_rejects_bad_inputs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rad.SolarRadiationPressure(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    ({"bodies": ("sun", "mars")}, "bodies must be a non-empty subset"),
    ({"bodies": ()}, "bodies must be a non-empty subset"),
    ({"ephemeris": "jpl"}, "ephemeris must be one of"),
    ({"step": 10.0}, r"step must be in \[60, 86400\]"),
    ({"mu_moon": 0.0}, r"mu_moon must be in \(0, 1e\+21\]"),
    ({"mu_sun": True}, "mu_sun must be in"),
])
def test_third_body_gravity_rejects_bad_inputs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        tbh.ThirdBodyGravity(**kwargs)


def test_ephemeris_rejects_bad_inputs_and_checks_coverage():
    with pytest.raises(TypeError, match="epoch must be a datetime"):
        eph.build_table("2024-01-01", 86400.0)
    with pytest.raises(ValueError, match="duration must be a finite number >= 0"):
        eph.build_table(EPOCH, -1.0)
    with pytest.raises(ValueError, match="ephemeris source must be one of"):
        eph.body_positions(EPOCH, [0.0], "sun", source="de440")
    with pytest.raises(ValueError, match="body must be one of"):
        eph.body_positions(EPOCH, [0.0], "mars")
    table = eph.build_table(EPOCH, 86400.0)
    table.check_covers(0.0, 86400.0)
    with pytest.raises(ValueError, match="ephemeris table covers"):
        table.check_covers(0.0, 2 * 86400.0)
    assert tbh.ThirdBodyGravity(bodies="moon").bodies == ("moon",)
