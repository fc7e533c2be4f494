"""Lambert solver: textbook examples, lamberthub (Izzo 2015 and Gooding 1990 implementations) on
single- and multi-revolution cases, recovery of known orbits, Kepler self-consistency, near-180 deg
transfers, retrograde motion, the multi-revolution feasibility limit and bad input."""

import numpy as np
import pytest

from avid_warp import lambert as lambert_reexported
from avid_warp.constants import EGM2008_GM
from avid_warp.dynamics.kepler import propagate
from avid_warp.dynamics.lambert import LEFT, RIGHT, lambert, lambert_min_tof

MU = EGM2008_GM
R = 7.0e6
lamberthub = pytest.importorskip("lamberthub")
HUB_TOL = dict(atol=1e-15, rtol=1e-15, maxiter=200)  # the defaults stop at ~1e-7 in x


def _rel(a, b):
    return np.linalg.norm(np.asarray(a) - b, axis=-1) / np.linalg.norm(b, axis=-1)


def _lands(r1, v1, tof, r2, tol=1e-8):
    """Kepler propagation of (r1, v1) for tof ends on r2 (relative)."""
    r_end, _ = propagate(r1, v1, tof, mu=MU)
    return np.all(_rel(r_end, r2) < tol)


def test_package_reexports_lambert():
    assert lambert_reexported is lambert


def test_curtis_example_5_2():
    # Curtis, Orbital Mechanics for Engineering Students, Example 5.2 (km, km/s, mu = 398600)
    v1, v2 = lambert([5000e3, 10000e3, 2100e3], [-14600e3, 2500e3, 7000e3], 3600.0, mu=398600e9)
    np.testing.assert_allclose(v1 / 1e3, [-5.9925, 1.9254, 3.2456], atol=6e-5)
    np.testing.assert_allclose(v2 / 1e3, [-3.3125, -4.1966, -0.38529], atol=6e-5)


def test_vallado_example_7_5():
    # Vallado, Fundamentals of Astrodynamics and Applications, Example 7-5 (short way, 76 min)
    v1, v2 = lambert([15945.34e3, 0.0, 0.0], [12214.83899e3, 10249.46731e3, 0.0], 76 * 60.0, mu=3.986004418e14)
    np.testing.assert_allclose(v1 / 1e3, [2.058913, 2.915965, 0.0], atol=1.5e-6)
    np.testing.assert_allclose(v2 / 1e3, [-3.451565, 0.910315, 0.0], atol=1.5e-6)


def _pairs(n, seed):
    rng = np.random.default_rng(seed)
    r1 = rng.normal(size=(n, 3)) * 1e7
    r2 = rng.normal(size=(n, 3)) * 1e7
    return r1, r2, rng


@pytest.mark.parametrize("prograde", [True, False])
def test_single_revolution_matches_lamberthub(prograde):
    r1, r2, rng = _pairs(12, seed=1)
    tof = 10 ** rng.uniform(2.7, 4.7, 12)
    v1, v2 = lambert(r1, r2, tof, mu=MU, prograde=prograde)
    for i in range(12):
        for solver in (lamberthub.izzo2015, lamberthub.gooding1990):
            h1, h2 = solver(MU, r1[i], r2[i], tof[i], M=0, prograde=prograde, **HUB_TOL)
            assert _rel(v1[i], h1) < 1e-10 and _rel(v2[i], h2) < 1e-10, (solver, i)


@pytest.mark.parametrize("revs", [1, 2, 3])
@pytest.mark.parametrize("prograde", [True, False])
def test_multi_revolution_both_branches_match_lamberthub(revs, prograde):
    r1, r2, rng = _pairs(6, seed=revs)
    tof = lambert_min_tof(r1, r2, revs, mu=MU, prograde=prograde) * rng.uniform(1.02, 2.0, 6)
    v1, v2 = lambert(r1, r2, tof, mu=MU, prograde=prograde, revs=revs)
    assert v1.shape == (2, 6, 3) and v2.shape == (2, 6, 3)
    # lamberthub's low_path=True is the right branch (x > x_Tmin), False the left one
    for i in range(6):
        for branch, low in ((LEFT, False), (RIGHT, True)):
            for solver in (lamberthub.izzo2015, lamberthub.gooding1990):
                h1, h2 = solver(MU, r1[i], r2[i], tof[i], M=revs, prograde=prograde, low_path=low, **HUB_TOL)
                assert _rel(v1[branch, i], h1) < 1e-9 and _rel(v2[branch, i], h2) < 1e-9, (solver, i, branch)
        assert _rel(v1[LEFT, i], v1[RIGHT, i]) > 1e-3  # two distinct orbits
    for branch in (LEFT, RIGHT):
        assert _lands(r1, v1[branch], tof, r2)


def _orbits(n, seed, max_periods):
    """Known orbits (periapsis above the Earth) and the position after tof on each."""
    rng = np.random.default_rng(seed)
    ecc = rng.uniform(0.0, 0.8, n)
    rp = rng.uniform(6.7e6, 2e7, n)
    vp = np.sqrt(MU * (1.0 + ecc) / rp)
    incl = rng.uniform(0.05, 1.4, n)
    r0 = np.stack([rp, np.zeros(n), np.zeros(n)], axis=1)
    v0 = np.stack([np.zeros(n), vp * np.cos(incl), vp * np.sin(incl)], axis=1)
    r1, v1 = propagate(r0, v0, rng.uniform(0, 5000, n), mu=MU)
    a = rp / (1.0 - ecc)
    period = 2.0 * np.pi * np.sqrt(a**3 / MU)
    tof = period * rng.uniform(0.05, max_periods, n)
    r2, v2 = propagate(r1, v1, tof, mu=MU)
    return r1, v1, r2, v2, tof, period


def test_recovers_the_velocities_of_known_orbits():
    r1, v1, r2, v2, tof, _ = _orbits(200, seed=5, max_periods=0.95)
    # all inclinations < 90 deg: prograde; drop transfers within 1e-6 rad of 0/180 deg
    s = np.linalg.norm(np.cross(r1, r2), axis=1) / (np.linalg.norm(r1, axis=1) * np.linalg.norm(r2, axis=1))
    keep = s > 1e-6
    u1, u2 = lambert(r1[keep], r2[keep], tof[keep], mu=MU)
    assert np.max(_rel(u1, v1[keep])) < 1e-10
    assert np.max(_rel(u2, v2[keep])) < 1e-10
    assert _lands(r1[keep], u1, tof[keep], r2[keep], tol=1e-12)


def test_recovers_known_multi_revolution_orbits_on_one_branch():
    r1, v1, r2, v2, tof, period = _orbits(60, seed=6, max_periods=4.0)
    revs = np.floor(tof / period).astype(int)
    for m in (1, 2, 3):
        sel = revs == m
        u1, _ = lambert(r1[sel], r2[sel], tof[sel], mu=MU, revs=m)
        err = np.minimum(_rel(u1[LEFT], v1[sel]), _rel(u1[RIGHT], v1[sel]))
        assert np.max(err) < 1e-9


def test_hyperbolic_transfer():
    r1, r2 = np.array([R, 0.0, 0.0]), np.array([0.0, 2.0 * R, 0.3 * R])
    v1, v2 = lambert(r1, r2, 600.0, mu=MU)
    energy = 0.5 * np.dot(v1, v1) - MU / R
    assert energy > 0.0
    h1, _ = lamberthub.izzo2015(MU, r1, r2, 600.0, **HUB_TOL)
    assert _rel(v1, h1) < 1e-10
    assert _lands(r1, v1, 600.0, r2, tol=1e-12)


@pytest.mark.parametrize("angle_deg", [179.99, 180.01, 179.9999])
@pytest.mark.parametrize("prograde", [True, False])
def test_near_180_degree_transfers(angle_deg, prograde):
    th = np.radians(angle_deg)
    r1, r2 = np.array([R, 0.0, 0.0]), 1.3 * R * np.array([np.cos(th), np.sin(th), 0.0])
    for tof in (3000.0, 2.0e4):
        v1, v2 = lambert(r1, r2, tof, mu=MU, prograde=prograde)
        assert _lands(r1, v1, tof, r2, tol=1e-12)
        h1, _ = lamberthub.gooding1990(MU, r1, r2, tof, prograde=prograde, **HUB_TOL)
        # lamberthub loses digits here (its plane/geometry terms); ours stay at rounding level
        assert _rel(v1, h1) < (1e-11 if angle_deg != 179.9999 else 1e-9)


def test_prograde_and_retrograde_senses():
    r1, r2 = np.array([R, 0.0, 0.0]), np.array([0.5 * R, R, 0.2 * R])
    v_pro, _ = lambert(r1, r2, 2500.0, mu=MU, prograde=True)
    v_ret, _ = lambert(r1, r2, 2500.0, mu=MU, prograde=False)
    assert np.cross(r1, v_pro)[2] > 0.0 and np.cross(r1, v_ret)[2] < 0.0
    assert _lands(r1, v_ret, 2500.0, r2, tol=1e-12)


@pytest.mark.parametrize("revs", [1, 4])
def test_minimum_time_of_flight_bounds_the_multi_revolution_solutions(revs):
    r1, r2 = np.array([R, 0.0, 0.0]), np.array([0.0, 1.5 * R, 0.1 * R])
    t_min = lambert_min_tof(r1, r2, revs, mu=MU)
    with pytest.raises(ValueError, match=f"revs={revs}"):
        lambert(r1, r2, t_min * (1.0 - 1e-7), mu=MU, revs=revs)
    # Gooding's method (lamberthub), independently, has no solution just below our minimum and
    # both just above. (lamberthub's izzo2015 places T_min ~3e-7 too high: its Halley search
    # for dT/dx = 0 keeps T fixed at the starting point's value.)
    for low in (True, False):
        with pytest.raises(ValueError):
            lamberthub.gooding1990(MU, r1, r2, t_min * (1.0 - 1e-8), M=revs, low_path=low, **HUB_TOL)
        lamberthub.gooding1990(MU, r1, r2, t_min * (1.0 + 1e-8), M=revs, low_path=low, **HUB_TOL)
    v1, _ = lambert(r1, r2, t_min * (1.0 + 1e-10), mu=MU, revs=revs)
    assert _rel(v1[LEFT], v1[RIGHT]) < 1e-4  # the branches meet at the minimum
    assert _lands(r1, v1[LEFT], t_min * (1.0 + 1e-10), r2, tol=1e-12)
    assert _lands(r1, v1[RIGHT], t_min * (1.0 + 1e-10), r2, tol=1e-12)


def test_shapes():
    r1, r2 = np.array([R, 0.0, 0.0]), np.array([0.0, 1.5 * R, 0.1 * R])
    v1, v2 = lambert(r1, r2, 3000.0, mu=MU)
    assert v1.shape == (3,) and v2.shape == (3,)
    v1m, _ = lambert(r1, r2, 3.0e4, mu=MU, revs=1)
    assert v1m.shape == (2, 3)
    vb, _ = lambert(np.stack([r1, r1]), np.stack([r2, r2]), [3000.0, 3000.0], mu=MU)
    assert vb.shape == (2, 3)
    np.testing.assert_array_equal(vb[1], v1)


@pytest.mark.parametrize(
    "r2,tof,kwargs,match",
    [
        ([-2.0 * R, 0.0, 0.0], 3000.0, {}, "collinear"),
        ([3.0 * R, 0.0, 0.0], 3000.0, {}, "collinear"),
        ([0.0, R, 0.0], 0.0, {}, "tof"),
        ([0.0, R, 0.0], -5.0, {}, "tof"),
        ([0.0, np.nan, 0.0], 3000.0, {}, "r2"),
        ([0.0, R, 0.0], np.inf, {}, "tof"),
        ([0.0, R, 0.0], 3000.0, {"revs": 3}, "revs=3"),
        ([0.0, R, 0.0], 3000.0, {"revs": -1}, "revs"),
        ([0.0, R, 0.0], 3000.0, {"mu": 0.0}, "mu"),
        ([0.0, 0.0, 0.0], 3000.0, {}, "r2"),
    ],
)
def test_bad_input_and_degenerate_geometry_raise(r2, tof, kwargs, match):
    with pytest.raises(ValueError, match=match):
        lambert([R, 0.0, 0.0], r2, tof, **kwargs)
