"""Targeting helpers (avid_warp.dynamics.targeting), each manoeuvre checked by propagating it: rendezvous and
intercept (Kepler and an independent SciPy DOP853 integration; lamberthub's Izzo 2015 solver), Hohmann
(circular at r2 after both burns, the textbook total, Vallado's example, the package's Simulation), the IADC
graveyard rule, the avoidance burn (achieved miss by SciPy integration, the Clohessy-Wiltshire drift, a
brute-force minimum-norm check) and bad input."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.collision.conjunctions import rtn_axes
from avid_warp.dynamics.kepler import propagate
from avid_warp.dynamics.lambert import LEFT, RIGHT, lambert
from avid_warp.dynamics.targeting import (avoidance_burn, graveyard_raise, hohmann, hohmann_burns,
                                          iadc_graveyard_delta_altitude, rendezvous, rtn_basis, transfer,
                                          vnb_basis)

from helpers import MU, elements_to_state

R_GEO = 42164.1e3


def _ivp(r, v, t, mu=MU):
    """Independent reference: SciPy DOP853 on the two-body ODE, rtol 1e-13."""
    def rhs(_, y):
        return np.concatenate([y[3:], -mu * y[:3] / np.linalg.norm(y[:3]) ** 3])

    sol = solve_ivp(rhs, (0.0, t), np.concatenate([r, v]), method="DOP853", rtol=1e-13, atol=1e-8)
    return sol.y[:3, -1], sol.y[3:, -1]


def _ecc(r, v, mu=MU):
    return np.linalg.norm(((v @ v - mu / np.linalg.norm(r)) * r - (r @ v) * v) / mu)


def _rel(a, b):
    return np.linalg.norm(np.asarray(a) - b) / np.linalg.norm(b)


# -- frames ------------------------------------------------------------------------------------------------
def test_rtn_and_vnb_bases_are_right_handed_and_agree_with_the_conjunction_frame():
    r, v = elements_to_state(8000e3, 0.2, 0.7, 0.3, 1.1, 0.8)
    rtn, vnb = rtn_basis(r, v), vnb_basis(r, v)
    for m in (rtn, vnb):
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(rtn, rtn_axes(r[None], v[None])[0], atol=1e-15)
    np.testing.assert_allclose(vnb[0], v / np.linalg.norm(v), atol=1e-15)
    np.testing.assert_allclose(vnb[1], rtn[2], atol=1e-15)
    # circular orbit: V = T and B = V x N = R (outward)
    rc, vc = elements_to_state(7000e3, 0.0, 0.5, 0.1, 0.0, 2.0)
    np.testing.assert_allclose(vnb_basis(rc, vc)[[0, 2]], rtn_basis(rc, vc)[[1, 0]], atol=1e-14)


# -- rendezvous and intercept ------------------------------------------------------------------------------
CASES = [  # (chaser elements, target elements, tof [s], revs)
    ((7000e3, 0.001, 0.9, 0.2, 0.0, 0.0), (7400e3, 0.01, 0.92, 0.22, 0.5, 1.0), 2400.0, 0),
    ((6800e3, 0.0, 0.3, 1.0, 0.0, 2.0), (26560e3, 0.1, 0.96, 1.2, 0.3, 0.4), 15000.0, 0),
    ((7000e3, 0.001, 0.9, 0.2, 0.0, 0.0), (7100e3, 0.001, 0.9, 0.2, 0.0, 0.3), 12000.0, 1),
]


def _states(case):
    ce, te, tof, revs = case
    return (*elements_to_state(*ce), *elements_to_state(*te), tof, revs)


@pytest.mark.parametrize("case", CASES)
def test_rendezvous_meets_the_target_and_matches_its_velocity(case):
    r1, v1, r2, v2, tof, revs = _states(case)
    sol = rendezvous(r1, v1, r2, v2, tof, mu=MU, revs=revs)
    r_end, v_end = propagate(r1, v1 + sol.dv1_eci, tof, mu=MU)
    r_tgt, v_tgt = propagate(r2, v2, tof, mu=MU)
    assert _rel(r_end, r_tgt) < 1e-9
    assert _rel(v_end + sol.dv2_eci, v_tgt) < 1e-9
    # an independent integrator for both the chaser and the target
    r_end_i, v_end_i = _ivp(r1, v1 + sol.dv1_eci, tof)
    r_tgt_i, v_tgt_i = _ivp(r2, v2, tof)
    assert _rel(r_end_i, r_tgt_i) < 1e-6
    assert _rel(v_end_i + sol.dv2_eci, v_tgt_i) < 1e-6
    np.testing.assert_allclose(sol.v_depart_eci - v1, sol.dv1_eci, atol=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_rendezvous_delta_v_matches_lamberthub(case):
    hub = pytest.importorskip("lamberthub")
    r1, v1, r2, v2, tof, revs = _states(case)
    sol = rendezvous(r1, v1, r2, v2, tof, mu=MU, revs=revs)
    r_meet, v_tgt = propagate(r2, v2, tof, mu=MU)
    best = None
    for low in ((True,) if revs == 0 else (True, False)):
        va, vb = hub.izzo2015(MU, r1, r_meet, tof, M=revs, low_path=low, atol=1e-15, rtol=1e-15, maxiter=200)
        cost = np.linalg.norm(va - v1) + np.linalg.norm(v_tgt - vb)
        if best is None or cost < best[0]:
            best = (cost, va - v1, v_tgt - vb)
    assert _rel(sol.dv1_eci, best[1]) < 1e-8
    assert _rel(sol.dv2_eci, best[2]) < 1e-8


def test_multi_revolution_branches_and_least_delta_v_choice():
    r1, v1, r2, v2, tof, revs = _states(CASES[2])
    sols = [rendezvous(r1, v1, r2, v2, tof, mu=MU, revs=revs, branch=b) for b in (LEFT, RIGHT)]
    costs = [np.linalg.norm(s.dv1_eci) + np.linalg.norm(s.dv2_eci) for s in sols]
    auto = rendezvous(r1, v1, r2, v2, tof, mu=MU, revs=revs)
    np.testing.assert_array_equal(auto.dv1_eci, sols[int(np.argmin(costs))].dv1_eci)
    for s in sols:
        r_end, _ = propagate(r1, v1 + s.dv1_eci, tof, mu=MU)
        assert _rel(r_end, s.r_meet_eci) < 1e-9


def test_vectorised_rendezvous_equals_single_problems():
    st = [_states(c) for c in CASES[:2]]
    r1, v1, r2, v2 = (np.array([s[k] for s in st]) for k in range(4))
    tof = np.array([s[4] for s in st])
    many = rendezvous(r1, v1, r2, v2, tof, mu=MU)
    for i, s in enumerate(st):
        one = rendezvous(*s[:5], mu=MU)
        np.testing.assert_allclose(many.dv1_eci[i], one.dv1_eci, rtol=0, atol=1e-12)
        np.testing.assert_allclose(many.dv2_eci[i], one.dv2_eci, rtol=0, atol=1e-12)


def test_transfer_intercepts_a_fixed_point():
    r1, v1 = elements_to_state(7000e3, 0.01, 0.5, 0.0, 0.0, 0.0)
    r2 = np.array([-3.0e6, 8.0e6, 2.0e6])
    sol = transfer(r1, v1, r2, 3000.0, mu=MU)
    r_end, v_end = _ivp(r1, v1 + sol.dv1_eci, 3000.0)
    assert _rel(r_end, r2) < 1e-8
    assert _rel(v_end, sol.v_arrive_eci) < 1e-8
    va, _ = lambert(r1, r2, 3000.0, mu=MU)
    np.testing.assert_allclose(sol.dv1_eci, va - v1, atol=1e-12)


# -- Hohmann -----------------------------------------------------------------------------------------------
def test_hohmann_vallado_example_6_1():
    # Vallado, Fundamentals of Astrodynamics and Applications, Example 6-1: 191.34411 km -> 35781.34857 km
    mu = 3.986004418e14
    dv1, dv2, tof = hohmann(6378.137e3 + 191.34411e3, 6378.137e3 + 35781.34857e3, mu=mu)
    assert dv1 == pytest.approx(2457.038, abs=2e-3)
    assert dv2 == pytest.approx(1478.187, abs=2e-3)
    assert tof / 3600.0 == pytest.approx(5.256713, abs=2e-6)


@pytest.mark.parametrize("r1,r2", [(7000e3, 8000e3), (7000e3, R_GEO), (R_GEO, 7000e3), (7000e3, 7000e3)])
def test_hohmann_equals_vis_viva_and_circularises_by_kepler(r1, r2):
    dv1, dv2, tof = hohmann(r1, r2, mu=MU)
    a = 0.5 * (r1 + r2)
    # the textbook total from vis-viva speeds at the two apsides
    v_peri, v_apo = np.sqrt(MU * (2 / r1 - 1 / a)), np.sqrt(MU * (2 / r2 - 1 / a))
    total = abs(v_peri - np.sqrt(MU / r1)) + abs(np.sqrt(MU / r2) - v_apo)
    assert abs(dv1) + abs(dv2) == pytest.approx(total, rel=1e-13, abs=1e-12)
    assert tof == pytest.approx(np.pi * np.sqrt(a**3 / MU), rel=1e-14)
    r, v = elements_to_state(r1, 0.0, 0.9, 0.4, 0.0, 1.3)
    b1, b2 = hohmann_burns(r, v, r2, mu=MU)
    assert b1.t_offset == 0.0 and b2.t_offset == pytest.approx(tof, rel=1e-15)
    assert np.linalg.norm(b1.dv_eci) + np.linalg.norm(b2.dv_eci) == pytest.approx(total, rel=1e-9, abs=1e-9)
    ra, va = propagate(r, v + b1.dv_eci, b2.t_offset, mu=MU)
    va = va + b2.dv_eci
    assert _ecc(ra, va) < 1e-12
    assert np.linalg.norm(ra) == pytest.approx(r2, rel=1e-9)
    # still circular at r2 half an orbit later; the plane has not moved
    rb, vb = propagate(ra, va, 0.5 * 2 * np.pi * np.sqrt(r2**3 / MU), mu=MU)
    assert np.linalg.norm(rb) == pytest.approx(r2, rel=1e-12)
    h0, h1 = np.cross(r, v), np.cross(rb, vb)
    assert np.linalg.norm(np.cross(h0 / np.linalg.norm(h0), h1 / np.linalg.norm(h1))) < 1e-13


def test_hohmann_by_numerical_propagation(device):
    r1, r2 = 7000e3, 9000e3
    r, v = elements_to_state(r1, 0.0, 0.6, 0.2, 0.0, 0.4)
    b1, b2 = hohmann_burns(r, v, r2, mu=MU)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, exact="off")
    sim.add(Body("sat", 100.0, shape=Sphere(1.0)), r=r, v=v + b1.dv_eci)
    sim.run(b2.t_offset, rtol=1e-12, atol=1e-6)
    st = sim.state()
    sim.population.update_rows("obj_v", [0], st["v"][0] + b2.dv_eci)
    sim.run(0.3 * 2 * np.pi * np.sqrt(r2**3 / MU), rtol=1e-12, atol=1e-6)
    end = sim.state()
    assert abs(np.linalg.norm(st["r"][0]) / r2 - 1.0) < 1e-8
    assert _ecc(end["r"][0], end["v"][0]) < 1e-8
    assert abs(np.linalg.norm(end["r"][0]) / r2 - 1.0) < 1e-8


def test_planned_impulses_flown_as_burns_circularise_at_r2(device):
    """hohmann_burns' impulses through ``PlannedImpulse.burn`` and ``sim.add_burn``: the simulation's own
    impulsive burns (inertial axes) put the satellite on the circular orbit at r2, with the propellant of
    the rocket equation."""
    r1, r2, isp = 7000e3, 9000e3, 320.0
    r, v = elements_to_state(r1, 0.0, 0.6, 0.2, 0.0, 0.4)
    planned = hohmann_burns(r, v, r2, mu=MU)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, exact="off")
    sim.add(Body("sat", 100.0, shape=Sphere(1.0)), r=r, v=v, propellant=40.0)
    for p in planned:
        sim.add_burn([0], p.burn(0.0, isp))  # planned from the state at t = 0
    sim.run(planned[1].t_offset + 3000.0, rtol=1e-12, atol=1e-6)
    end = sim.state()
    assert _ecc(end["r"][0], end["v"][0]) < 1e-8
    assert abs(np.linalg.norm(end["r"][0]) / r2 - 1.0) < 1e-8
    dv = sum(np.linalg.norm(p.dv_eci) for p in planned)
    assert sim.population.numpy("obj_mass")[0] == pytest.approx(100.0 * np.exp(-dv / (9.80665 * isp)), rel=1e-12)


def test_iadc_graveyard_rule_and_raise():
    assert iadc_graveyard_delta_altitude(1.5, 0.02) == pytest.approx(235e3 + 1000e3 * 0.03, rel=1e-15)
    assert iadc_graveyard_delta_altitude(0.0, 0.0) == 235e3
    dh = iadc_graveyard_delta_altitude(1.3, 0.01)
    r, v = np.array([R_GEO, 0.0, 0.0]), np.array([0.0, np.sqrt(MU / R_GEO), 0.0])
    b1, b2 = graveyard_raise(r, v, dh, mu=MU)
    ra, va = propagate(r, v + b1.dv_eci, b2.t_offset, mu=MU)
    assert np.linalg.norm(ra) - R_GEO == pytest.approx(dh, rel=1e-8)
    assert _ecc(ra, va + b2.dv_eci) < 1e-12
    dv1, dv2, _ = hohmann(R_GEO, R_GEO + dh, mu=MU)
    assert np.linalg.norm(b1.dv_eci) == pytest.approx(dv1, rel=1e-12)
    # small raise: total ~ v_c dh / (2 r) (first order in dh/r = 0.6 %), ~3.6 m/s per 100 km at GEO
    assert dv1 + dv2 == pytest.approx(np.sqrt(MU / R_GEO) * dh / (2 * R_GEO), rel=0.01)


# -- collision avoidance -----------------------------------------------------------------------------------
def _circular_encounter(periods_to_tca=2.0, offset=(0.0, 0.0, 0.0), a=7000e3):
    r, v = elements_to_state(a, 0.0, 0.9, 0.3, 0.0, 0.5)
    period = 2 * np.pi * np.sqrt(a**3 / MU)
    tca = periods_to_tca * period
    r_p, v_p = propagate(r, v, tca, mu=MU)
    return r, v, r_p + np.asarray(offset), v_p, tca, period


def _achieved(r, v, res, tca, r_sec, v_sec=None):
    """Miss of the burn by SciPy integration: coast to the burn, add dv, coast to tca."""
    r_b, v_b = _ivp(r, v, res.t_offset) if res.t_offset > 0 else (r, v)
    r_t, v_t = _ivp(r_b, v_b + res.dv_eci, tca - res.t_offset)
    d = r_t - r_sec
    if v_sec is not None:
        w = (v_t - v_sec) / np.linalg.norm(v_t - v_sec)
        d = d - (d @ w) * w
    return np.linalg.norm(d)


@pytest.mark.parametrize("lead_periods", [0.75, 1.5])
def test_along_track_avoidance_reaches_the_miss_and_matches_clohessy_wiltshire(lead_periods):
    r, v, r_sec, _, tca, period = _circular_encounter()
    lead = lead_periods * period
    res = avoidance_burn(r, v, r_sec, tca, lead, 1000.0, mu=MU)
    assert res.frame == "RTN" and res.t_offset == pytest.approx(tca - lead)
    assert abs(res.dv_local[0]) < 1e-12 and abs(res.dv_local[2]) < 1e-12  # along T only
    assert res.miss_before < 1e-3
    assert res.miss_after == pytest.approx(1000.0, rel=1e-6)
    assert _achieved(r, v, res, tca, r_sec) == pytest.approx(1000.0, rel=1e-2)
    # Clohessy-Wiltshire: a tangential kick dv moves the chaser by x = 2 (1 - cos nt)/n dv (radial) and
    # y = (4 sin nt / n - 3 t) dv (along-track) after t: |dv| = 1000 m / |(x, y)| per m/s
    n = 2 * np.pi / period
    x, y = 2 * (1 - np.cos(n * lead)) / n, 4 * np.sin(n * lead) / n - 3 * lead
    assert abs(res.dv_local[1]) == pytest.approx(1000.0 / np.hypot(x, y), rel=2e-3)


def test_avoidance_in_vnb_along_a_chosen_direction_on_an_eccentric_orbit():
    r, v = elements_to_state(9000e3, 0.3, 1.0, 0.2, 0.7, 0.1)
    tca, lead = 20000.0, 7000.0
    r_p, _ = propagate(r, v, tca, mu=MU)
    r_sec = r_p + np.array([120.0, -80.0, 40.0])
    direction = np.array([1.0, 0.0, 1.0])  # in VNB axes: half velocity, half binormal
    res = avoidance_burn(r, v, r_sec, tca, lead, 2000.0, mu=MU, frame="VNB", direction=direction)
    np.testing.assert_allclose(np.cross(res.dv_local, direction), 0.0, atol=1e-12)
    r_b, v_b = propagate(r, v, tca - lead, mu=MU)
    np.testing.assert_allclose(vnb_basis(r_b, v_b).T @ res.dv_local, res.dv_eci, atol=1e-14)
    assert _achieved(r, v, res, tca, r_sec) == pytest.approx(2000.0, rel=1e-2)


def test_encounter_plane_avoidance():
    r, v, r_sec, v_p, tca, period = _circular_encounter(offset=(30.0, 0.0, 0.0))
    # a secondary crossing at 60 deg in the primary's local horizontal plane
    rot = np.cross(r_sec / np.linalg.norm(r_sec), v_p)
    v_sec = 0.5 * v_p + np.sqrt(0.75) * rot
    res = avoidance_burn(r, v, r_sec, tca, 0.6 * period, 500.0, mu=MU, v_secondary_at_tca_eci=v_sec)
    assert res.miss_after == pytest.approx(500.0, rel=1e-6)
    assert _achieved(r, v, res, tca, r_sec, v_sec) == pytest.approx(500.0, rel=1e-2)


def test_min_norm_avoidance_is_the_cheapest_direction():
    r, v, r_sec, _, tca, period = _circular_encounter(offset=(50.0, 200.0, 30.0))
    lead = 1.2 * period
    res = avoidance_burn(r, v, r_sec, tca, lead, 1500.0, mu=MU, direction="min-norm")
    assert _achieved(r, v, res, tca, r_sec) == pytest.approx(1500.0, rel=1e-2)
    along = avoidance_burn(r, v, r_sec, tca, lead, 1500.0, mu=MU)
    assert np.linalg.norm(res.dv_eci) <= np.linalg.norm(along.dv_eci) * (1 + 1e-9)
    # brute force over burn directions (RTN): none reaches 1500 m with a smaller burn (to the sampling)
    rng = np.random.default_rng(3)
    best = np.inf
    for u in rng.normal(size=(300, 3)):
        try:
            best = min(best, np.linalg.norm(avoidance_burn(r, v, r_sec, tca, lead, 1500.0, mu=MU, direction=u).dv_eci))
        except ValueError:
            continue
    assert np.linalg.norm(res.dv_eci) <= best * (1 + 1e-6)
    assert best < np.linalg.norm(res.dv_eci) * 1.05  # and the sampling comes close to it


# -- bad input ---------------------------------------------------------------------------------------------
def _bad_calls():
    r, v = elements_to_state(7000e3, 0.0, 0.5, 0.0, 0.0, 0.0)
    r2, v2 = elements_to_state(7200e3, 0.0, 0.5, 0.0, 0.0, 1.0)
    rs, _ = propagate(r, v, 6000.0, mu=MU)
    rs = rs + [0.0, 0.0, 10.0]
    geo_e = (np.array([R_GEO, 0.0, 0.0]), np.array([0.0, 1.01 * np.sqrt(MU / R_GEO), 0.0]))
    return [
        (lambda: rendezvous(r, v, r2, v2, 0.0, mu=MU), "tof must be > 0"),
        (lambda: rendezvous(np.zeros(3), v, r2, v2, 100.0, mu=MU), "r1_eci must be a non-zero"),
        (lambda: rendezvous(r, [np.nan, 0, 0], r2, v2, 100.0, mu=MU), "v1_eci must be finite"),
        (lambda: rendezvous(r, v, r2, r2, 100.0, mu=MU), "r2_eci x v2_eci must be non-zero"),
        (lambda: rendezvous(r, v, r2, v2, 100.0, mu=-1.0), "mu must be > 0"),
        (lambda: rendezvous(r, v, r2, v2, 100.0, mu=MU, revs=1), "minimum"),
        (lambda: rendezvous(r, v, r2, v2, 3000.0, mu=MU, revs=1, branch=2), "branch must be"),
        (lambda: transfer(r, v, -2.0 * r, 3000.0, mu=MU), "collinear"),
        (lambda: transfer(r, v, [1.0, 2.0], 3000.0, mu=MU), "r2_eci must have shape"),
        (lambda: hohmann(-1.0, 8e6, mu=MU), "r1 must be > 0"),
        (lambda: hohmann(7e6, np.inf, mu=MU), "r2 must be finite"),
        (lambda: hohmann_burns(*geo_e, 5e7, mu=MU), "eccentricity"),
        (lambda: hohmann_burns(r, v, 0.0, mu=MU), "r_target must be > 0"),
        (lambda: graveyard_raise(r, v, -5.0, mu=MU), "delta_altitude must be > 0"),
        (lambda: iadc_graveyard_delta_altitude(3.0, 0.01), r"cr must be in \[0, 2.5\]"),
        (lambda: iadc_graveyard_delta_altitude(1.0, -0.01), "area_over_mass must be >= 0"),
        (lambda: avoidance_burn(r, v, rs, 6000.0, 7000.0, 1000.0, mu=MU), "lead_time must be in"),
        (lambda: avoidance_burn(r, v, rs, -1.0, 100.0, 1000.0, mu=MU), "tca must be > 0"),
        (lambda: avoidance_burn(r, v, rs, 6000.0, 3000.0, 5.0, mu=MU), "miss_distance must exceed"),
        (lambda: avoidance_burn(r, v, rs, 6000.0, 3000.0, 1e3, mu=MU, frame="LVLH"), "frame must be"),
        (lambda: avoidance_burn(r, v, rs, 6000.0, 3000.0, 1e3, mu=MU, direction=[0, 0, 0]), "direction must be a"),
        (lambda: avoidance_burn(r, v, rs, 6000.0, 3000.0, 1e3, mu=MU, direction="up"), "direction must be None"),
        (lambda: avoidance_burn(r, v, rs[:2], 6000.0, 3000.0, 1e3, mu=MU), "r_secondary_at_tca_eci must have"),
        (lambda: rtn_basis(r, np.zeros(3)), "r_eci x v_eci must be non-zero"),
        (lambda: vnb_basis(r, "fast"), "v_eci must be numeric"),
    ]


@pytest.mark.parametrize("k", range(len(_bad_calls())))
def test_bad_input_names_the_argument(k):
    call, match = _bad_calls()[k]
    with pytest.raises((ValueError, TypeError), match=match):
        call()


def test_direction_without_effect_is_refused():
    # a cross-track kick half a period before tca: no cross-track (and first-order no in-plane) displacement
    r, v, r_sec, _, tca, period = _circular_encounter(offset=(0.0, 0.0, 100.0))
    with pytest.raises(ValueError, match="cannot be reached|does not change"):
        avoidance_burn(r, v, r_sec, tca, 0.5 * period, 1000.0, mu=MU, direction=[0.0, 0.0, 1.0])
