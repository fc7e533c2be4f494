"""Physics of the propulsion examples (issue 16): examples/missile_boost.py (boost on the shipped motor
curve, separation) against SciPy and conservation laws, examples/leo_raise_and_avoid.py (finite-burn
raise, conjunction warning, avoidance burn) against vis-viva, the rocket equation and the requested miss."""

import os
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from avid_warp import asset_path
from avid_warp.attitude import quat_to_matrix
from avid_warp.constants import EGM2008_A, EGM2008_GM
from avid_warp.propulsion import G0

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples"))

import leo_raise_and_avoid as leo  # noqa: E402
import missile_boost  # noqa: E402


def _j2():
    """EGM2008 unnormalised J2 from the shipped table (the model GravityModel.zonal(2) uses)."""
    table = np.genfromtxt(asset_path("zonal_J.csv"), delimiter=",", names=True)
    return float(table["J_n_EGM2008"][table["n"] == 2][0])


def _gravity_j2(r, j2):
    """Point mass + J2 acceleration [m/s^2] (ECI, z the polar axis): the textbook closed form."""
    x, y, z = r
    rn = np.linalg.norm(r)
    k = 1.5 * j2 * EGM2008_GM * EGM2008_A**2 / rn**5
    f = 5.0 * z * z / (rn * rn)
    return -EGM2008_GM * r / rn**3 + k * np.array([x * (f - 1.0), y * (f - 1.0), z * (f - 3.0)])


def _rotate(axis, angle, x):
    """x turned by ``angle`` [rad] about the unit ``axis`` (Rodrigues)."""
    c, s = np.cos(angle), np.sin(angle)
    return c * x + s * np.cross(axis, x) + (1.0 - c) * np.dot(axis, x) * axis


def _rz(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_missile_boost_burnout_matches_solve_ivp_and_the_motor_integrals(device):
    """Burnout state (62 s) of the 6DOF ECF run against SciPy DOP853 of the same point-mass-body equations
    in ECI written here: J2 gravity, thrust T(t) linear between the CSV's nodes along the nose, which
    turns at the constant inertial pitch rate about the fixed pitch axis (torque-free, spin about a
    principal axis), mass m0 - integral of the linear mass flow; propellant and delta-v from the CSV."""
    data = missile_boost.run(62.0, device=device)
    sim, b = data["sim"], data["burnout"]
    csv = np.genfromtxt(asset_path(missile_boost.MOTOR), delimiter=",", comments="#", skip_header=7)
    t_n, thrust_n, flow_n = csv.T
    used = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t_n) * (flow_n[1:] + flow_n[:-1]))])
    m0 = float(missile_boost.vehicle(used[-1])[0].mass)
    log = data["burn_log"]
    assert log["propellant"][0] == pytest.approx(used[-1], rel=1e-12)  # the profile's mass-flow integral
    assert b["mass"] == pytest.approx(m0 - used[-1], rel=1e-12)
    assert b["mass"] == pytest.approx(missile_boost.BOOSTER_DRY + missile_boost.RV_MASS, rel=1e-12)

    def mass(t):
        k = min(np.searchsorted(t_n, t, side="right") - 1, t_n.size - 2)
        s = (flow_n[k + 1] - flow_n[k]) / (t_n[k + 1] - t_n[k])
        return m0 - used[k] - (t - t_n[k]) * (flow_n[k] + 0.5 * s * (t - t_n[k]))

    w_e = np.array([0.0, 0.0, sim.earth.omega])
    rot0 = quat_to_matrix(data["q0"])  # body -> ECF = body -> ECI at t = 0 (Earth angle 0 at the epoch)
    nose0, axis = rot0[:, 2], rot0[:, 1]
    rate = data["omega0"][1]
    j2 = _j2()

    def rhs(t, y):
        nose = _rotate(axis, rate * t, nose0)
        return np.concatenate([y[3:], _gravity_j2(y[:3], j2) + np.interp(t, t_n, thrust_n) / mass(t) * nose])

    y = np.concatenate([data["r0_ecf"], np.cross(w_e, data["r0_ecf"])])
    for t_a, t_b in zip(t_n[:-1], t_n[1:]):  # segment by segment: the thrust has kinks at the nodes
        y = solve_ivp(rhs, (t_a, t_b), y, method="DOP853", rtol=1e-12, atol=1e-8).y[:, -1]
    rz = _rz(sim.earth.theta_epoch + sim.earth.omega * 62.0)
    r_eci = rz @ b["r_ecf"]
    v_eci = rz @ (b["v_ecf"] + np.cross(w_e, b["r_ecf"]))
    assert np.linalg.norm(r_eci - y[:3]) < 1e-4  # m (measured 3e-7 m on the CPU), of 80 km climbed
    assert np.linalg.norm(v_eci - y[3:]) < 1e-5  # m/s (measured 2.5e-8 m/s), of 4.1 km/s
    assert b["speed_eci"] == pytest.approx(np.linalg.norm(y[3:]), abs=1e-5)
    # delta-v delivered: integral of T/m (the rocket equation for a variable Isp), and the gravity loss
    tq = np.union1d(np.linspace(0.0, 62.0, 62001), t_n)
    ideal = np.trapezoid(np.interp(tq, t_n, thrust_n) / np.array([mass(t) for t in tq]), tq)
    assert log["delta_v"][0] == pytest.approx(ideal, rel=1e-6)
    loss = ideal - np.linalg.norm(y[3:] - np.cross(w_e, data["r0_ecf"]))
    assert 200.0 < loss < 62.0 * 9.81  # gravity loss: positive, below g * burn time (never vertical)


def test_missile_separation_conserves_momentum_and_pushes_the_rv_forward(device):
    """At t_sep the booster and the RV carry the burnt-out stack's momentum and angular momentum (about its
    centre of mass, frame axes), and separate along the axis at J (1/m_booster + 1/m_rv)."""
    data = missile_boost.run(80.0, device=device)
    s = data["separation"]
    assert s is not None and s["t"] == pytest.approx(67.0)
    m, v, r = s["children_mass"], s["children_v"], s["children_r"]
    p_parent = s["parent_mass"] * s["parent_v"]
    assert np.linalg.norm(m @ v - p_parent) <= 1e-12 * np.linalg.norm(p_parent)
    assert np.isclose(m.sum(), s["parent_mass"], rtol=1e-12)

    def spin(q, inertia, omega):  # the separation reads the attitude normalised (RigidState)
        return quat_to_matrix(q / np.linalg.norm(q)) @ (inertia * omega)

    com = s["parent_r"]
    l_parent = spin(s["parent_q"], s["parent_inertia"], s["parent_omega"])
    # ECF: a child's velocity relative to the parent's is (omega - Omega_E) x d; inertially omega x d
    earth = np.array([0.0, 0.0, data["sim"].earth.omega])
    l_kids = sum(np.cross(r[k] - com, m[k] * (v[k] - s["parent_v"] + np.cross(earth, r[k] - com)))
                 + spin(s["children_q"][k], s["children_inertia"][k], s["children_omega"][k]) for k in range(2))
    # rounding: the children's positions are stored at |r| ~ 6.4e6 m (eps |r| ~ 1.4e-9 m of lever arm)
    rounding = 4.0 * np.finfo(float).eps * np.linalg.norm(com) * np.sum(m * np.linalg.norm(v - s["parent_v"], axis=1))
    assert np.linalg.norm(l_kids - l_parent) <= rounding + 1e-12 * np.linalg.norm(l_parent)
    booster, rv = (0, 1) if s["names"][0].endswith("_0") else (1, 0)
    axis = r[rv] - r[booster]
    axis /= np.linalg.norm(axis)
    dv = v[rv] - v[booster]
    rigid = np.cross(quat_to_matrix(s["parent_q"]) @ s["parent_omega"], r[rv] - r[booster])  # the stack's turn
    expect = missile_boost.SPRING_IMPULSE * (1.0 / m[booster] + 1.0 / m[rv])
    assert np.dot(dv - rigid, axis) == pytest.approx(expect, rel=1e-9)
    assert m[rv] == pytest.approx(missile_boost.RV_MASS) and m[booster] == pytest.approx(missile_boost.BOOSTER_DRY)


@pytest.fixture(scope="module")
def leo_run():
    return leo.run(50, device="cpu")


def test_leo_raise_matches_vis_viva_of_the_rocket_equation_delta_v(leo_run):
    """After the 600 s, 20 N along-velocity burn the (two-body: point-mass run) semi-major axis is that of an
    impulsive burn of the rocket-equation delta-v dv = g0 Isp ln(m0 / (m0 - T t / (g0 Isp))), within the
    finite-burn second-order term. Derivation: dE/dt = |v| f exactly (f = T/m along v), so
    E_finite - E_impulsive = integral of g du, with u the thrust's accumulated delta-v and g the speed
    change by gravity; Hill's equations give the radial drift x ~ n f t^3 / 3 and g ~ -n x, hence
    dE ~ -(n T_b)^2 dv^2 / 12 and da = 2 a^2 dE / mu ~ -(a / 6) (n T_b)^2 (dv / v)^2 (~5 m here, of 43 km);
    measured -5.12 m against the -5.14 m of this leading term; the test allows 10 % of it plus 5 cm."""
    d = leo_run
    r0, v0 = d["state0"]["r"], d["state0"]["v"]
    m_flow = leo.THRUST / (G0 * leo.ISP)
    m1 = leo.SAT_MASS - m_flow * leo.RAISE_LENGTH
    dv = G0 * leo.ISP * np.log(leo.SAT_MASS / m1)
    log = d["raise_log"]
    assert log["propellant"] == pytest.approx(leo.SAT_MASS - m1, rel=1e-12)
    assert log["delta_v"] == pytest.approx(dv, rel=1e-12)
    speed = np.linalg.norm(v0)
    a0 = leo.semi_major_axis(r0, v0)
    a_pred = 1.0 / (2.0 / np.linalg.norm(r0) - (speed + dv) ** 2 / EGM2008_GM)
    a1 = leo.semi_major_axis(d["state_raised"]["r"], d["state_raised"]["v"])
    n = np.sqrt(EGM2008_GM / a0**3)
    second_order = a0 / 6.0 * (n * leo.RAISE_LENGTH) ** 2 * (dv / speed) ** 2
    assert 40e3 < a_pred - a0 < 45e3
    assert abs((a1 - a_pred) + second_order) <= 0.1 * second_order + 0.05, (a1 - a_pred, -second_order)


def test_leo_avoidance_burn_reaches_the_requested_miss(leo_run):
    """The look-ahead finds the planted encounter (tca and miss as placed), the avoidance burn takes the
    run's own screened miss to the requested 2 km within 3 %, and the impulse uses the rocket equation's
    propellant."""
    d = leo_run
    w = d["warning"]
    assert w is not None and w["debris"] == 1  # the planted debris, added right after the satellite
    assert abs(w["tca"] - 6000.0) < 0.5
    assert abs(d["miss_without"] - 150.0) < 2.0
    assert d["miss_with"] == pytest.approx(2000.0, rel=0.03)
    burn = d["avoidance"]
    log = d["burn_log"]
    k = int(np.nonzero(log["kind"] == "impulse")[0][0])
    assert log["t_start"][k] == pytest.approx(6000.0 - 2700.0)
    assert log["delta_v"][k] == pytest.approx(np.linalg.norm(burn.dv_local), rel=1e-9)
    m_b = log["mass_before"][k]
    assert log["propellant"][k] == pytest.approx(m_b * (1.0 - np.exp(-np.linalg.norm(burn.dv_local) / (G0 * leo.ISP))),
                                                 rel=1e-9)
    assert 0.05 < np.linalg.norm(burn.dv_local) < 1.0  # along-track: tenths of m/s for 2 km half an orbit ahead
