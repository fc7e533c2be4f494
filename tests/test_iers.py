"""avid_warp.iers against astropy.coordinates (GCRS, ITRS, TEME), offline.

astropy's GCRS is the geocentric celestial reference system; for Cartesian positions of nearby
objects with obsgeoloc = obsgeovel = 0 (the default) and the same obstime, GCRS <-> ITRS applies no
aberration or light deflection (those live in ICRS <-> GCRS), so its axes and origin are those of
the GCRF here: both geocentric, no difference at the mm level. Neither side rescales GCRS
coordinates between TCG and TT (L_G = 7e-10, 5 mm at 7000 km): both use the same TT-compatible
coordinates, so that term cancels. astropy's GCRS -> CIRS is erfa.c2i06a without the dX, dY pole
offsets, so those comparisons pass ``pole_offsets=False``; the offsets' own effect is checked
against its first-order closed form.

Both libraries are given the same Earth orientation: astropy reads the shipped snapshot with
IERS_A.read (B values where present, A elsewhere, as our reader), auto-download off. astropy's
velocities are central differences over 1 s of the whole transform (obstime +- 0.5 s), ours are
the analytic ERA rate (LOD-corrected through the slope of UT1-UTC) plus central differences of the
slow matrices.
"""

import datetime as dt
import erfa
import numpy as np
import pytest

from avid_warp import iers as I
from avid_warp._paths import asset_path

apy_iers = pytest.importorskip("astropy.utils.iers")
apy_iers.conf.auto_download = False
apy_iers.conf.auto_max_age = None
from astropy import units as u  # noqa: E402
from astropy.coordinates import GCRS, ITRS, TEME, CartesianDifferential, CartesianRepresentation  # noqa: E402
from astropy.time import Time  # noqa: E402

SNAPSHOT = asset_path(I.SNAPSHOT)
EPOCHS = [dt.datetime(2020, 1, 1, 0, 1, 0), dt.datetime(2020, 3, 1, 12, 34, 56, 789000),
          dt.datetime(2021, 12, 31, 23, 59, 59), dt.datetime(2023, 7, 4, 6, 0, 1),
          dt.datetime(2025, 2, 28, 18, 45, 0), dt.datetime(2026, 11, 30, 23, 59, 30),
          dt.datetime(2026, 12, 20, 3, 3, 3)]  # the last one in the predicted range
# astropy falling back to default EOP (outside its table) would be a silent 10 m error: make it fail
pytestmark = pytest.mark.filterwarnings("error::astropy.utils.exceptions.AstropyWarning")
MM = 1e-3
UM_S = 1e-6


@pytest.fixture(scope="module")
def eop():
    return I.EarthOrientation.from_finals(SNAPSHOT)


@pytest.fixture(scope="module")
def astropy_eop():
    table = apy_iers.IERS_A.read(SNAPSHOT)
    with apy_iers.earth_orientation_table.set(table):
        yield table


def _leo_states(n, seed):
    """n LEO states (r [m], v [m/s], GCRF): radius 6.6e6-7.5e6 m, speed ~7.5 km/s, random directions."""
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(n, 3))
    r *= rng.uniform(6.6e6, 7.5e6, (n, 1)) / np.linalg.norm(r, axis=1, keepdims=True)
    v = np.cross(r, rng.normal(size=(n, 3)))
    v *= rng.uniform(7.2e3, 7.8e3, (n, 1)) / np.linalg.norm(v, axis=1, keepdims=True)
    return r, v


def _astropy(frame_in, frame_out, r, v, times):
    t = Time(times, scale="utc")
    rep = CartesianRepresentation(r.T * u.m, differentials=CartesianDifferential(v.T * u.m / u.s))
    out = frame_in(rep, obstime=t).transform_to(frame_out(obstime=t))
    return out.cartesian.xyz.to_value(u.m).T, out.velocity.d_xyz.to_value(u.m / u.s).T


def _worst(a, b):
    return float(np.max(np.linalg.norm(a - b, axis=-1)))


# -- the finals reader ------------------------------------------------------------------------


def test_finals_reader_matches_astropy_table(eop, astropy_eop):
    mjd = np.asarray(astropy_eop["MJD"].to_value(u.d))
    assert np.array_equal(mjd, eop.mjd_utc)
    assert eop.span == (58849.0, 61749.0)
    assert eop.predicted_from == float(astropy_eop.meta["predictive_mjd"])
    arcsec = np.pi / 648000
    np.testing.assert_allclose(eop.xp, astropy_eop["PM_x"].to_value(u.arcsec) * arcsec, rtol=0, atol=1e-15)
    np.testing.assert_allclose(eop.yp, astropy_eop["PM_y"].to_value(u.arcsec) * arcsec, rtol=0, atol=1e-15)
    np.testing.assert_allclose(eop.ut1_utc, astropy_eop["UT1_UTC"].to_value(u.s), rtol=0, atol=1e-12)
    dx = astropy_eop["dX_2000A"].to_value(u.mas) * arcsec * 1e-3
    known = np.isfinite(dx)
    np.testing.assert_allclose(eop.dx[known], dx[known], rtol=0, atol=1e-18)
    assert np.all(eop.dx[~known] == 0.0)


def test_finals_interpolation_matches_astropy(eop, astropy_eop):
    mjd = np.array([58849.0, 59000.25, 60123.7, 61000.999, 61377.5, 61700.125])
    s = eop.at(mjd)
    jd1, jd2 = np.full_like(mjd, 2400000.5), mjd
    np.testing.assert_allclose(s.ut1_utc, astropy_eop.ut1_utc(jd1, jd2).to_value(u.s), rtol=0, atol=1e-12)
    xp, yp = astropy_eop.pm_xy(jd1, jd2)
    np.testing.assert_allclose(s.xp, xp.to_value(u.rad), rtol=0, atol=1e-16)
    np.testing.assert_allclose(s.yp, yp.to_value(u.rad), rtol=0, atol=1e-16)


def test_bulletin_a_choice_differs_only_where_b_exists(eop):
    a = I.EarthOrientation.from_finals(SNAPSHOT, prefer="A")
    late = a.mjd_utc > 61345.0  # the snapshot's last Bulletin B row
    assert np.array_equal(a.ut1_utc[late], eop.ut1_utc[late])
    assert 0 < np.max(np.abs(a.ut1_utc[~late] - eop.ut1_utc[~late])) < 1e-3  # A vs B: < 1 ms


def test_outside_the_span_names_it(eop):
    with pytest.raises(ValueError, match=r"MJD 58849 \(2020-01-01\) .. 61749 \(2027-12-10\)"):
        eop.at(61750.0)
    with pytest.raises(ValueError, match="outside the Earth orientation data"):
        I.gcrf_to_itrf(np.array([7e6, 0, 0]), None, dt.datetime(2019, 12, 31, 23), eop)


def test_leap_second_step_is_not_interpolated():
    """A 1 s step of UT1-UTC at a node (leap second) stays a step: the day before moves smoothly."""
    e = I.EarthOrientation(np.array([0.0, 1.0, 2.0]), np.zeros(3), np.zeros(3),
                           np.array([-0.40, -0.41 + 1.0, 0.58]), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(e.at(np.array([0.5, 1.0, 1.5])).ut1_utc, [-0.405, 0.59, 0.585], atol=1e-12)
    np.testing.assert_allclose(e.at(0.5).ut1_utc_rate, -0.01 / 86400.0, rtol=1e-12)


def test_env_variable_points_to_another_file(tmp_path, monkeypatch):
    path = tmp_path / "finals2000A.daily"
    lines = open(SNAPSHOT, encoding="ascii").readlines()[100:110]
    path.write_text("".join(lines), encoding="ascii")
    monkeypatch.setenv(I.ENV_FINALS, str(path))
    e = I.EarthOrientation.default()
    assert e.source == str(path) and e.span == (58949.0, 58958.0)


# -- GCRF <-> ITRF ----------------------------------------------------------------------------


def _epoch_states(seed=1):
    r, v = _leo_states(len(EPOCHS) * 3, seed)
    return r, v, [t for t in EPOCHS for _ in range(3)]


def test_gcrf_to_itrf_matches_astropy_to_the_millimetre(eop, astropy_eop):
    r, v, times = _epoch_states()
    ri, vi = I.gcrf_to_itrf(r, v, times, eop, pole_offsets=False)
    ra, va = _astropy(GCRS, ITRS, r, v, times)
    assert _worst(ri, ra) < MM
    assert _worst(vi, va) < UM_S


def test_itrf_to_gcrf_matches_astropy_and_inverts(eop, astropy_eop):
    r, v, times = _epoch_states(seed=2)
    rg, vg = I.itrf_to_gcrf(r, v, times, eop, pole_offsets=False)
    ra, va = _astropy(ITRS, GCRS, r, v, times)
    assert _worst(rg, ra) < MM
    assert _worst(vg, va) < UM_S
    rb, vb = I.gcrf_to_itrf(rg, vg, times, eop, pole_offsets=False)
    assert _worst(rb, r) < 1e-8 and _worst(vb, v) < 1e-9


def test_pole_offsets_are_the_first_order_rotation_of_dx_dy(eop, astropy_eop):
    """With dX, dY: Q' = Q + [[0,0,-dX],[0,0,-dY],[dX,dY,0]] to first order (IERS 2010 eq. 5.10)."""
    r, v, times = _epoch_states(seed=3)
    ri, _ = I.gcrf_to_itrf(r, v, times, eop, pole_offsets=True)
    ra, _ = I.gcrf_to_itrf(r, v, times, eop, pole_offsets=False)
    m = I.gcrf_to_itrf_matrix(times, eop, pole_offsets=False)
    utc1, utc2 = I.utc_julian_dates(times)
    s = eop.at(utc1 - 2400000.5 + utc2)
    dq = np.zeros((len(times), 3, 3))
    dq[:, 0, 2], dq[:, 1, 2], dq[:, 2, 0], dq[:, 2, 1] = -s.dx, -s.dy, s.dx, s.dy
    tt = erfa.taitt(*erfa.utctai(utc1, utc2))
    w_r3 = m @ np.swapaxes(erfa.c2i06a(*tt), -1, -2)  # M = W R3 Q
    expect = np.einsum("nij,njk,nk->ni", w_r3, dq, r)
    assert _worst(ri - ra, expect) < 1e-4  # left out: X dX, Y dY terms (and s06's), ~3e-12 rad, 2e-5 m
    assert 1e-3 < _worst(ri, ra) < 0.05  # the offsets are mm-cm at LEO


def test_velocity_is_the_derivative_of_the_position(eop):
    """A straight GCRF path r0 + v0 t: ITRF velocity equals the 5-point derivative of ITRF position."""
    r0, v0 = _leo_states(4, seed=4)
    t0 = np.datetime64("2024-05-05T05:05:05", "ns")
    _, vi = I.gcrf_to_itrf(r0, v0, [t0] * 4, eop)
    h = 2.0
    der = 0
    for k, c in ((-2, 1), (-1, -8), (1, 8), (2, -1)):
        t = t0 + np.timedelta64(int(k * h * 1e9), "ns")
        der = der + c * I.gcrf_to_itrf(r0 + v0 * k * h, None, [t] * 4, eop)[0]
    assert _worst(vi, der / (12 * h)) < 1e-6


def test_nominal_rate_differs_by_the_lod_term(eop):
    r, v = _leo_states(3, seed=5)
    t = [dt.datetime(2022, 2, 2, 2, 2, 2)] * 3
    _, v_lod = I.gcrf_to_itrf(r, v, t, eop)
    ri, v_nom = I.gcrf_to_itrf(r, v, t, eop, lod=False)
    rate = eop.at(np.full(3, 59612.0 + 7322 / 86400.0)).ut1_utc_rate
    expect = I.ERA_RATE * np.abs(rate) * np.hypot(ri[:, 0], ri[:, 1])  # omega x r, |omega| = ERA_RATE rate
    np.testing.assert_allclose(np.linalg.norm(v_lod - v_nom, axis=1), expect, rtol=1e-3)


# -- TEME -------------------------------------------------------------------------------------


def test_teme_matches_astropy(eop, astropy_eop):
    r, v, times = _epoch_states(seed=6)
    rg, vg = I.teme_to_gcrf(r, v, times, eop, pole_offsets=False)
    ra, va = _astropy(TEME, GCRS, r, v, times)
    assert _worst(rg, ra) < MM and _worst(vg, va) < UM_S
    ri, vi = I.teme_to_itrf(r, v, times, eop)
    ra, va = _astropy(TEME, ITRS, r, v, times)
    assert _worst(ri, ra) < MM and _worst(vi, va) < UM_S


def test_teme_round_trip(eop):
    r, v, times = _epoch_states(seed=7)
    rg, vg = I.teme_to_gcrf(r, v, times, eop)
    rt, vt = I.gcrf_to_teme(rg, vg, times, eop)
    assert _worst(rt, r) < 1e-8 and _worst(vt, v) < 1e-9


def test_single_state_and_scalar_time(eop):
    t = dt.datetime(2024, 1, 1, tzinfo=dt.timezone(dt.timedelta(hours=2)))  # 2023-12-31 22:00 UTC
    r, v = I.gcrf_to_itrf(np.array([7e6, 0.0, 0.0]), np.array([0.0, 7.5e3, 0.0]), t, eop)
    rr, vv = I.gcrf_to_itrf(np.array([[7e6, 0.0, 0.0]]), np.array([[0.0, 7.5e3, 0.0]]),
                            [dt.datetime(2023, 12, 31, 22)], eop)
    assert r.shape == (3,) and np.array_equal(r, rr[0]) and np.array_equal(v, vv[0])
