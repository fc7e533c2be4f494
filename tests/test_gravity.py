"""Gravity models against heyoka's EGM2008, an independent mpmath Cunningham recursion and closed forms."""

import dataclasses
import math

import numpy as np
import pytest

from avid_warp.dynamics import gravity as g
from avid_warp._paths import asset_path
from avid_warp.constants import EGM2008_A, EGM2008_GM, EGM96_A, EGM96_GM, STANDARD_GRAVITY

R = EGM2008_A


def _points():
    """Positions [m] at 200 km .. 40,000 km altitude, with exact and near-pole points."""
    rng = np.random.default_rng(7)
    pts = []
    for h in (200e3, 500e3, 2000e3, 20000e3, 40000e3):
        v = rng.normal(size=3)
        pts.append(v / np.linalg.norm(v) * (R + h))
    for h in (200e3, 40000e3):
        r = R + h
        pts += [[0.0, 0.0, r], [0.0, 0.0, -r], [1e-3, 2e-3, r], [10.0, -5.0, -r],
                [r * math.sin(1e-6), 0.0, r * math.cos(1e-6)]]
    return np.array(pts)


POINTS = _points()


def _point_mass(r, mu=EGM2008_GM):
    return -mu * r / np.linalg.norm(r, axis=-1, keepdims=True) ** 3


@pytest.fixture(scope="module")
def heyoka_egm2008():
    """heyoka's EGM2008 acceleration at POINTS (long double cfunc), per (degree, order); compiled once."""
    hy = pytest.importorskip("heyoka")
    assert hy.model.get_egm2008_mu() == EGM2008_GM and hy.model.get_egm2008_a() == EGM2008_A
    x, y, z = hy.make_vars("x", "y", "z")
    cache = {}

    def evaluate(n, m):
        if (n, m) not in cache:
            cf = hy.cfunc(hy.model.egm2008_acc([x, y, z], n, m), [x, y, z], fp_type=np.longdouble,
                          compact_mode=True)
            cache[n, m] = cf(np.ascontiguousarray(POINTS.T.astype(np.longdouble))).T.astype(np.float64)
        return cache[n, m]

    return evaluate


def _check_against(acc, ref):
    """1e-10 of |a|, and 1e-8 of the non-central part (what the harmonics add to the point mass)."""
    diff = np.linalg.norm(acc - ref, axis=1)
    assert np.max(diff / np.linalg.norm(ref, axis=1)) < 1e-10
    assert np.max(diff / np.linalg.norm(ref - _point_mass(POINTS), axis=1)) < 1e-8


@pytest.mark.parametrize("degree,order", [(70, 70), (20, 20), (8, 3)])
def test_harmonics_match_heyoka(device, heyoka_egm2008, degree, order):
    acc = g.acceleration(POINTS, degree=degree, order=order, device=device)
    _check_against(acc, heyoka_egm2008(degree, order))


def test_symmetric_matches_heyoka_order_zero(device, heyoka_egm2008):
    acc = g.acceleration(POINTS, degree=70, order=70, symmetric=True, device=device)
    _check_against(acc, heyoka_egm2008(70, 0))
    assert g.GravityModel.harmonics(70, symmetric=True).order == 0


def test_harmonics_single_point_shape(device, heyoka_egm2008):
    acc = g.acceleration(POINTS[0], degree=8, order=3, device=device)
    assert acc.shape == (3,)
    np.testing.assert_allclose(acc, heyoka_egm2008(8, 3)[0], rtol=1e-12)


def _cunningham_mp(r_ecf, c_bar, s_bar, mu, radius, degree, order):
    """Reference: unnormalised Cunningham V/W recursion (Montenbruck & Gill 2000, sec. 3.2.4) in mpmath."""
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 40
    x, y, z = (mp.mpf(float(v)) for v in r_ecf)
    r2 = x * x + y * y + z * z
    rr = radius / r2
    x0, y0, z0, rho = x * radius / r2, y * radius / r2, z * radius / r2, rr * radius
    top = degree + 1
    v = [[mp.mpf(0)] * (top + 2) for _ in range(top + 2)]
    w = [[mp.mpf(0)] * (top + 2) for _ in range(top + 2)]
    v[0][0] = radius / mp.sqrt(r2)
    for m in range(top + 1):
        if m > 0:
            v[m][m] = (2 * m - 1) * (x0 * v[m - 1][m - 1] - y0 * w[m - 1][m - 1])
            w[m][m] = (2 * m - 1) * (x0 * w[m - 1][m - 1] + y0 * v[m - 1][m - 1])
        for n in range(m + 1, top + 1):
            a, b = mp.mpf(2 * n - 1) / (n - m), mp.mpf(n + m - 1) / (n - m)
            v2 = v[n - 2][m] if n >= m + 2 else 0
            w2 = w[n - 2][m] if n >= m + 2 else 0
            v[n][m] = a * z0 * v[n - 1][m] - b * rho * v2
            w[n][m] = a * z0 * w[n - 1][m] - b * rho * w2
    ax = ay = az = mp.mpf(0)
    for n in range(degree + 1):
        for m in range(min(n, order) + 1):
            norm = mp.sqrt((2 - (m == 0)) * (2 * n + 1) * mp.factorial(n - m) / mp.factorial(n + m))
            c, s = norm * mp.mpf(float(c_bar[n, m])), norm * mp.mpf(float(s_bar[n, m]))
            if m == 0:
                ax -= c * v[n + 1][1]
                ay -= c * w[n + 1][1]
            else:
                f = mp.factorial(n - m + 2) / mp.factorial(n - m)
                ax += (-c * v[n + 1][m + 1] - s * w[n + 1][m + 1] + f * (c * v[n + 1][m - 1] + s * w[n + 1][m - 1])) / 2
                ay += (-c * w[n + 1][m + 1] + s * v[n + 1][m + 1] + f * (-c * w[n + 1][m - 1] + s * v[n + 1][m - 1])) / 2
            az += (n - m + 1) * (-c * v[n + 1][m] - s * w[n + 1][m])
    k = mp.mpf(mu) / (mp.mpf(radius) ** 2)
    return np.array([float(k * ax), float(k * ay), float(k * az)])


def test_cunningham_reference_agrees_with_heyoka(heyoka_egm2008):
    """The test's own reference is right (so the EGM96 comparison below means something)."""
    c, s = g.load_coefficients("EGM2008", 20)
    for i in (0, 5, 6):
        ref = _cunningham_mp(POINTS[i], c, s, EGM2008_GM, EGM2008_A, 20, 20)
        np.testing.assert_allclose(ref, heyoka_egm2008(20, 20)[i], rtol=1e-14, atol=1e-14)


def test_egm96_own_constants_and_reference(device):
    model = g.GravityModel.harmonics(70, model="EGM96")
    assert (model.mu, model.radius, model.model) == (EGM96_GM, EGM96_A, "EGM96")
    c96, s96 = g.load_coefficients("EGM96", 70)
    assert c96[2, 0] == -4.841653717360000e-04  # assets/egm96_n70.csv, not EGM2008's -4.84165143790815e-4
    assert c96.shape == s96.shape == (71, 71) and np.all(np.triu(c96, 1) == 0.0)
    idx = [0, 3, 5, 6]
    acc = g.acceleration(POINTS[idx], degree=70, model="EGM96", device=device)
    for a, i in zip(acc, idx):
        ref = _cunningham_mp(POINTS[i], c96, s96, EGM96_GM, EGM96_A, 70, 70)
        assert np.linalg.norm(a - ref) < 1e-8 * np.linalg.norm(ref - _point_mass(POINTS[i]))


def test_egm96_differs_from_egm2008_at_expected_level(device):
    rng = np.random.default_rng(3)
    v = rng.normal(size=(16, 3))
    r = v / np.linalg.norm(v, axis=1, keepdims=True) * (R + 400e3)
    diff = np.linalg.norm(g.acceleration(r, model="EGM96", device=device) - g.acceleration(r, device=device), axis=1)
    # the two models differ by a few mGal at the surface (sub-metre geoid): 1e-7 .. 1e-5 m/s^2 at 400 km
    assert 1e-7 < diff.max() < 2e-5 and diff.min() > 1e-9


def test_zonal_j2_closed_form(device):
    j2 = -g.load_coefficients("EGM2008", 2)[0][2, 0] * math.sqrt(5.0)
    r = POINTS
    rn = np.linalg.norm(r, axis=1)
    zr2 = (r[:, 2] / rn) ** 2
    k = 1.5 * j2 * (R / rn) ** 2
    ref = -EGM2008_GM * r / rn[:, None] ** 3
    ref[:, :2] *= (1.0 - k * (5.0 * zr2 - 1.0))[:, None]
    ref[:, 2] *= 1.0 - k * (5.0 * zr2 - 3.0)
    acc = g.acceleration(r, model=g.GravityModel.zonal(2), device=device)
    np.testing.assert_allclose(acc, ref, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("degree,model", [(6, "EGM2008"), (18, "EGM96"), (70, "EGM2008")])
def test_zonal_matches_order_zero_harmonics(device, degree, model):
    zonal = g.GravityModel.zonal(degree, model=model)
    acc_z = g.acceleration(POINTS, model=zonal, device=device)
    acc_h = g.acceleration(POINTS, degree=degree, order=0, model=model, device=device)
    np.testing.assert_array_less(np.linalg.norm(acc_z - acc_h, axis=1), 1e-12 * np.linalg.norm(acc_h, axis=1))
    # and it is not the point mass: J2 shows at the 1e-3 level
    assert np.min(np.linalg.norm(acc_z - _point_mass(POINTS), axis=1) / np.linalg.norm(acc_z, axis=1)) > 1e-5


def test_zonal_j_matches_asset_table():
    table = np.loadtxt(asset_path("zonal_J.csv"), delimiter=",", skiprows=1)
    for model, col in (("EGM2008", 2), ("EGM96", 4)):
        c, _ = g.load_coefficients(model, 18)
        np.testing.assert_allclose(-c[2:19, 0] * np.sqrt(2 * np.arange(2, 19) + 1), table[:, col], rtol=1e-14)


def test_point_mass_exact(device):
    mu = 3.5e14
    acc = g.acceleration(POINTS, model=g.GravityModel.point_mass(mu), device=device)
    np.testing.assert_allclose(acc, _point_mass(POINTS, mu), rtol=4e-16, atol=0)
    acc0 = g.acceleration(POINTS, degree=0, device=device)  # degree-0 harmonics is the point mass too
    np.testing.assert_allclose(acc0, _point_mass(POINTS), rtol=1e-15)


def test_uniform_exact(device):
    model = g.GravityModel.uniform(3.0, down_ecf=(0.0, 3.0, -4.0))
    expected = 3.0 * np.array([0.0, 3.0, -4.0]) / 5.0
    np.testing.assert_allclose(model.uniform_acc_ecf, expected, rtol=2e-16, atol=0)
    acc = g.acceleration(POINTS, model=model, device=device)
    assert np.all(acc == np.array(model.uniform_acc_ecf))  # the same everywhere, bit for bit
    default = g.acceleration(POINTS[:2], model=g.GravityModel.uniform(), device=device)
    assert np.all(default == np.array([0.0, 0.0, -STANDARD_GRAVITY]))


def test_gradient_torque_sphere_is_zero(device):
    torque = g.gravity_gradient_torque(POINTS, [5.0, 5.0, 5.0], device=device)
    assert np.all(np.abs(torque) <= 1e-18 * 5.0 * np.linalg.norm(POINTS, axis=1, keepdims=True))


def test_gradient_torque_closed_form(device):
    # r_b in the body x-y plane at angle th: tau_z = 3 mu / r^3 (B - A) sin th cos th, tau_x = tau_y = 0
    a_, b_, c_ = 10.0, 30.0, 35.0
    th = np.linspace(0.1, 3.0, 7)
    rn = 7.0e6
    r_body = np.stack([rn * np.cos(th), rn * np.sin(th), np.zeros_like(th)], axis=1)
    model = g.GravityModel.point_mass(gradient_torque=True)
    torque = g.gravity_gradient_torque(r_body, [a_, b_, c_], model=model, device=device)
    ref = 3.0 * EGM2008_GM / rn**3 * (b_ - a_) * np.sin(th) * np.cos(th)
    np.testing.assert_allclose(torque[:, 2], ref, rtol=1e-13)
    assert np.all(np.abs(torque[:, :2]) <= 1e-13 * np.abs(ref).max())
    uniform = g.gravity_gradient_torque(r_body, [a_, b_, c_], model=g.GravityModel.uniform(), device=device)
    assert np.all(uniform == 0.0)


def test_model_is_immutable_and_field_cached():
    model = g.GravityModel.harmonics(8, 3, gradient_torque=True)
    assert (model.kind, model.degree, model.order, model.model, model.gradient_torque) == ("harmonics", 8, 3, "EGM2008", True)
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.degree = 9
    f = model.field("cpu")
    assert f is model.field("cpu")
    assert (f.degree, f.order, f.mu, f.radius) == (8, 3, EGM2008_GM, EGM2008_A)
    assert f.table.shape[0] == 8 * sum(8 + 2 - k for k in range(1, 3 + 2))


@pytest.mark.parametrize(
    "call,field",
    [
        (lambda: g.GravityModel.harmonics(71), "degree"),
        (lambda: g.GravityModel.harmonics(-1), "degree"),
        (lambda: g.GravityModel.harmonics(float("nan")), "degree"),
        (lambda: g.GravityModel.harmonics(2.5), "degree"),
        (lambda: g.GravityModel.harmonics(True), "degree"),
        (lambda: g.GravityModel.harmonics(10, 11), "order"),
        (lambda: g.GravityModel.harmonics(10, -1), "order"),
        (lambda: g.GravityModel.harmonics(10, model="EGM84"), "model"),
        (lambda: g.GravityModel.harmonics(10, symmetric="yes"), "symmetric"),
        (lambda: g.GravityModel.zonal(1), "degree"),
        (lambda: g.GravityModel.zonal(71), "degree"),
        (lambda: g.GravityModel.zonal(4, model=None), "model"),
        (lambda: g.GravityModel.point_mass(-1.0), "mu"),
        (lambda: g.GravityModel.point_mass(float("nan")), "mu"),
        (lambda: g.GravityModel.point_mass(gradient_torque=1), "gradient_torque"),
        (lambda: g.GravityModel.uniform(-9.8), "g"),
        (lambda: g.GravityModel.uniform(down_ecf=(0.0, 0.0, 0.0)), "down_ecf"),
        (lambda: g.GravityModel.uniform(down_ecf=(0.0, float("nan"), 1.0)), "down_ecf"),
        (lambda: g.acceleration([1.0, 2.0]), "r_ecf"),
        (lambda: g.acceleration([0.0, 0.0, 0.0]), "r_ecf"),
        (lambda: g.acceleration([7e6, np.inf, 0.0]), "r_ecf"),
        (lambda: g.acceleration([7e6, 0.0, 0.0], degree=80), "degree"),
        (lambda: g.load_coefficients("EGM2008", 71), "degree"),
        (lambda: g.load_coefficients("JGM3", 10), "model"),
        (lambda: g.gravity_gradient_torque([7e6, 0.0, 0.0], [1.0, -1.0, 1.0]), "inertia"),
    ],
)
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ValueError, match=field):
        call()
