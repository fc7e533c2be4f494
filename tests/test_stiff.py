"""RODAS4 (avid_warp.dynamics.stiff, kernels/rosenbrock.py): against DOP853 on a smooth orbit, against scipy's
Radau on a stiff case where DOP853 is held to its stability limit, its finite-difference Jacobian against
the closed form, and its settings' validation."""

import numpy as np
import pytest
import warp as wp
from scipy.integrate import solve_ivp

import avid_warp
from avid_warp.dynamics.integrators import DOP853
from avid_warp.dynamics.stiff import Rosenbrock, advance_population, interval_inputs, stiff_kernel_for
from avid_warp.dynamics.forces import kernels_for
from avid_warp.kernels.dynamics import TermInput, Wrench
from user_terms import air_damping

A_ORBIT = 6778137.0  # 400 km circular orbit radius [m]
DAMPING = 1e4  # c/m of the stiff case [1/s]: DOP853's stable step is ~6.4e-4 s (measured)


@wp.func
def rate_damping(x: TermInput) -> Wrench:
    """Torque -b I omega, b = user column 1 [1/s]: for a sphere omega(t) = omega0 exp(-b t) exactly."""
    out = Wrench()
    out.force = wp.vec3d()
    out.torque = -x.user[x.obj, 1] * wp.cw_mul(x.inertia, x.omega)
    return out


DAMP = avid_warp.ForceTerm(air_damping, name="air damping", n_user=1)
SPIN_DAMP = avid_warp.ForceTerm(rate_damping, name="rate damping", n_user=1)  # column 1 (DAMP has 0)


def _simulation(attitude, c, device="cpu", *, b=None, omega=(0.01, -0.02, 0.03), r=None, v=None):
    """One 1 kg, 0.1 m sphere on a 400 km circular orbit inclined 51.6 deg (or at r, v), ECI, point mass,
    rotating Earth; c: the air damping [1/s]; b: the rate damping [1/s] (None: no such term)."""
    terms = [DAMP] if b is None else [DAMP, SPIN_DAMP]
    sim = avid_warp.Simulation("ECI", avid_warp.GravityModel.point_mass(), device=device, attitude=attitude,
                               terms=terms, rotation="coupled")
    speed = np.sqrt(sim.gravity.mu / A_ORBIT)
    inc = np.radians(51.6)
    r = [[A_ORBIT, 0.0, 0.0]] if r is None else r
    v = [[0.0, speed * np.cos(inc), speed * np.sin(inc)]] if v is None else v
    user = [[c]] if b is None else [[c, b]]
    sim.add_many(avid_warp.Body("b", 1.0, shape=avid_warp.Sphere(0.1)), r=r, v=v, omega=omega, user=user,
                 suborbital=True)
    return sim


def _launch(sim, kernel, integ, t_a, t_b, dense=None):
    """One interval launch over the population (no status handling): the statuses stay in the arrays."""
    wp.launch(kernel, dim=sim.population.obj_count, inputs=interval_inputs(sim, integ, t_a, t_b, dense),
              device=sim.device)


def _state(sim):
    pop = sim.population
    return tuple(pop.numpy(f)[0] for f in ("obj_r", "obj_v", "obj_q", "obj_omega"))


def _damped_rhs(mu, omega_earth, c):
    """(f, jac) of r'' = -mu r / |r|^3 - c (r' - omega_E z x r) in ECI, written here for scipy."""
    w = np.array([0.0, 0.0, omega_earth])
    w_cross = np.array([[0.0, -omega_earth, 0.0], [omega_earth, 0.0, 0.0], [0.0, 0.0, 0.0]])

    def f(t, y):
        r, v = y[:3], y[3:]
        return np.concatenate([v, -mu * r / np.linalg.norm(r) ** 3 - c * (v - np.cross(w, r))])

    def jac(t, y):
        r = y[:3]
        n = np.linalg.norm(r)
        out = np.zeros((6, 6))
        out[:3, 3:] = np.eye(3)
        out[3:, :3] = -mu / n**3 * (np.eye(3) - 3.0 * np.outer(r, r) / n**2) + c * w_cross
        out[3:, 3:] = -c * np.eye(3)
        return out

    return f, jac


def test_kernel_takes_the_dop853_arguments():
    ros = stiff_kernel_for([DAMP])[0]
    dop = kernels_for([DAMP])[0]
    assert [a.label for a in ros.adj.args][:11] == [a.label for a in dop.adj.args][:11]
    assert [a.label for a in ros.adj.args][12:] == [a.label for a in dop.adj.args][12:]  # p_in for p
    assert len(ros.adj.args) == len(dop.adj.args)


@pytest.mark.parametrize("attitude", [False, True])
def test_smooth_orbit_matches_dop853(attitude):
    """No damping, half an orbit: RODAS4 at rtol 1e-9 within its tolerance of DOP853 at rtol 1e-12; 6DOF
    (a tumbling body, rotation in the stages) also in q and omega, with q kept unit."""
    span = 3000.0
    ref = _simulation(attitude, 0.0)
    advance_population(ref, DOP853(rtol=1e-12, atol=1e-12), span)
    sim = _simulation(attitude, 0.0)
    _, accepted, _ = advance_population(sim, Rosenbrock(rtol=1e-9, atol=1e-12), span)
    (r, v, q, w), (r0, v0, q0, w0) = _state(sim), _state(ref)
    rtol = 1e-9
    assert np.linalg.norm(r - r0) < 10 * rtol * np.linalg.norm(r0)
    assert np.linalg.norm(v - v0) < 10 * rtol * np.linalg.norm(v0)
    assert 10 < accepted[0] < 5000
    if attitude:
        assert abs(np.linalg.norm(q) - 1.0) < 1e-14
        assert np.abs(q - q0).max() < 1e-7
        assert np.linalg.norm(w - w0) < 1e-7 * np.linalg.norm(w0)
    else:
        np.testing.assert_array_equal(q, q0)  # 3DOF: frozen
        np.testing.assert_array_equal(w, w0)


def test_stiff_damping_takes_far_fewer_steps_than_dop853(device):
    """c/m = 1e4 1/s against the co-rotating air from orbital speed, 20 s: the body is carried by the air
    within ~1 ms (a 0.75 m transient), then sinks at g/c. DOP853 stays at its stability limit; RODAS4
    resolves the transient and then steps seconds long. Both against scipy's Radau at rtol 1e-12."""
    span = 20.0
    sim = _simulation(False, DAMPING, device)
    f, jac = _damped_rhs(sim.gravity.mu, sim.earth.omega, DAMPING)
    r0, v0, _, _ = _state(sim)
    ref = solve_ivp(f, (0.0, span), np.concatenate([r0, v0]), method="Radau", rtol=1e-12, atol=1e-12, jac=jac)
    assert ref.success
    results = {}
    for integ in (DOP853(rtol=1e-6, atol=1e-9, max_steps=10**6), Rosenbrock(rtol=1e-6, atol=1e-9)):
        run = _simulation(False, DAMPING, device)
        _, accepted, rejected = advance_population(run, integ, span)
        r, v, _, _ = _state(run)
        results[integ.name] = (accepted[0] + rejected[0], np.linalg.norm(r - ref.y[:3, -1]),
                               np.linalg.norm(v - ref.y[3:, -1]))
    dop_steps, dop_dr, dop_dv = results["dop853"]
    ros_steps, ros_dr, ros_dv = results["rosenbrock"]
    assert dop_steps > 50 * ros_steps  # measured ~31300 against ~70
    assert ros_dr < 1e-4 and dop_dr < 1e-4  # [m]; the transient alone moves the body by 0.75 m
    assert ros_dv < 1e-6  # [m/s]: the air's speed is 490 m/s; the sink speed g/c = 0.9 mm/s
    assert ros_dv <= dop_dv  # DOP853's velocity carries the noise of its stability limit
    terminal = np.linalg.norm(ref.y[3:, -1] - np.cross([0.0, 0.0, sim.earth.omega], ref.y[:3, -1]))
    # the case is what it says: the air carries the body, c v_rel = gravity less the co-rotation's centripetal term
    expected = (sim.gravity.mu / A_ORBIT**2 - sim.earth.omega**2 * A_ORBIT) / DAMPING
    assert terminal == pytest.approx(expected, rel=1e-3)


def test_stiff_rate_damping_in_6dof_against_the_closed_form(device):
    """Torque -b I omega with b = 1e4 1/s on a sphere (the rotation in the implicit stages): omega decays as
    omega0 exp(-b t) and the body turns about the fixed axis by |omega0| (1 - exp(-b t)) / b; DOP853 needs
    its stability limit's steps for the same state (the transient over 29 e-folds takes most of RODAS4's)."""
    span, b = 10.0, 1e4
    w0 = np.array([3.0, -1.0, 2.0])
    steps = {}
    for integ in (DOP853(rtol=1e-8, atol=1e-12, max_steps=10**6), Rosenbrock(rtol=1e-8, atol=1e-12)):
        sim = _simulation(True, 0.0, device, b=b, omega=w0)
        _, accepted, rejected = advance_population(sim, integ, span)
        steps[integ.name] = accepted[0] + rejected[0]
        _, _, q, w = _state(sim)
        np.testing.assert_allclose(w, w0 * np.exp(-b * span), rtol=0, atol=1e-12)
        angle = np.linalg.norm(w0) * (1.0 - np.exp(-b * span)) / b
        axis = w0 / np.linalg.norm(w0)
        expected = np.concatenate([np.sin(angle / 2) * axis, [np.cos(angle / 2)]])  # q0 = identity
        np.testing.assert_allclose(q, expected, rtol=0, atol=1e-10)
    assert steps["dop853"] > 20 * steps["rosenbrock"]  # measured ~16000 against ~330


def test_dense_output_and_reentry_stop_match_dop853():
    """Dense output (quintic Hermite of the steps' ends) on a smooth orbit, and the re-entry stop of a
    suborbital drop (a stop time on the crossing of 0 m), both against DOP853 at rtol 1e-12."""
    ros = stiff_kernel_for([DAMP])[0]
    dop = kernels_for([DAMP])[0]
    m, step = 30, 100.0
    out = {}
    for name, kernel, integ in (("dop853", dop, DOP853(rtol=1e-12, atol=1e-12)),
                                ("rosenbrock", ros, Rosenbrock(rtol=1e-10, atol=1e-12))):
        sim = _simulation(False, 0.0)
        dense = [wp.full((1, m + 1), wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=sim.device)
                 for _ in range(3)]
        _launch(sim, kernel, integ, 0.0, m * step, (step, *dense))
        out[name] = [d.numpy()[0] for d in dense]
        assert sim.population.numpy("obj_status")[0] == 0
    (r0, v0, a0), (r1, v1, a1) = out["dop853"], out["rosenbrock"]
    assert np.all(np.isfinite(r1)) and np.all(np.isfinite(v1)) and np.all(np.isfinite(a1))
    # measured 0.9 mm, 2.5e-5 m/s, 1.5e-6 m/s^2 (rtol 1e-10 per step on 6.8e6 m, 7.7 km/s, 8.7 m/s^2)
    assert np.linalg.norm(r1 - r0, axis=1).max() < 0.01  # [m]
    assert np.linalg.norm(v1 - v0, axis=1).max() < 1e-4  # [m/s]
    assert np.linalg.norm(a1 - a0, axis=1).max() < 1e-5  # [m/s^2] (of 8.7: the interpolant's, O(h^4))
    stops = {}
    drop_r = [[6378137.0 + 20e3, 0.0, 0.0]]  # 20 km over the equator, at rest in ECI: falls
    for name, kernel, integ in (("dop853", dop, DOP853(rtol=1e-12, atol=1e-12)),
                                ("rosenbrock", ros, Rosenbrock(rtol=1e-9, atol=1e-12))):
        sim = _simulation(False, 0.0, r=drop_r, v=[[0.0, 0.0, 0.0]])
        _launch(sim, kernel, integ, 0.0, 200.0)
        assert sim.population.numpy("obj_status")[0] == avid_warp.kernels.ids.STATUS_REENTRY
        stops[name] = sim.population.numpy("obj_stop_time")[0]
    assert 60.0 < stops["dop853"] < 70.0  # sqrt(2 h / g) = 63.9 s
    assert stops["rosenbrock"] == pytest.approx(stops["dop853"], abs=1e-6)


def test_jacobian_matches_the_closed_form():
    """Finite-difference df/dy of the damped point-mass field against its closed form, at the start (7.6 km/s
    relative to the air); df/dt is zero analytically (ECI, point mass, air turning with the Earth)."""
    sim = _simulation(False, DAMPING)
    jac_kernel = stiff_kernel_for([DAMP])[1]
    pop = sim.population
    jac_out = wp.full((1, 13, 13), np.nan, dtype=wp.float64, device=sim.device)
    ft_out = wp.full((1, 13), np.nan, dtype=wp.float64, device=sim.device)
    wp.launch(jac_kernel, dim=1, inputs=[pop.obj_mass, pop.obj_inertia, pop.obj_cd, pop.obj_drag_area, pop.obj_user]
              + sim.state_arrays() + [sim._dyn_params(False), 0.0, jac_out, ft_out], device=sim.device)
    r0, v0, _, _ = _state(sim)
    _, jac = _damped_rhs(sim.gravity.mu, sim.earth.omega, DAMPING)
    expected = jac(0.0, np.concatenate([r0, v0]))
    got = jac_out.numpy()[0]
    np.testing.assert_array_equal(got[:3, :6], expected[:3])  # dr'/dy: exact
    # dv'/dr: c (omega_E x) ~ 0.7 1/s plus the gravity gradient ~ 1.3e-6 1/s^2, with the rounding of c v
    # (c ulp(7.6 km/s) ~ 1e-8 m/s^2) over the 0.1 m increment: measured 7e-8 off
    assert np.abs(got[3:6, :3] - expected[3:, :3]).max() < 1e-6
    assert np.abs(got[3:6, 3:6] - expected[3:, 3:]).max() < 2e-8 * DAMPING  # dv'/dv = -c I: measured 4e-9 c
    assert np.all(got[:6, 6:] == 0) and np.all(got[6:] == 0)  # 3DOF: the 6 x 6 block only
    ft = ft_out.numpy()[0]
    assert np.all(ft[:3] == 0)
    assert np.abs(ft[3:6]).max() < 1e-6 * DAMPING * np.linalg.norm(v0)  # rounding of c v only


@pytest.mark.parametrize("kwargs, field", [
    ({"rtol": 0.0}, "rtol"), ({"rtol": 1e-13}, "rtol"), ({"rtol": 0.1}, "rtol"), ({"atol": 0.0}, "atol"),
    ({"atol": float("nan")}, "atol"), ({"h_max": 0.0}, "h_max"), ({"h_max": float("inf")}, "h_max"),
    ({"max_steps": 0}, "max_steps"), ({"max_steps": 1.5}, "max_steps"), ({"max_steps": True}, "max_steps")])
def test_bad_settings_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"Rosenbrock.{field} "):
        Rosenbrock(**kwargs)


def test_defaults():
    integ = Rosenbrock()
    assert (integ.rtol, integ.atol, integ.h_max, integ.name) == (1e-6, 1e-9, None, "rosenbrock")


def test_simulation_run_takes_rosenbrock_by_name_and_refuses_burns():
    """``sim.run(integrator="rosenbrock")`` is the kernel of the tests above (same state as the direct
    launch, the method reported), and a simulation with burns is refused (no breakpoints in RODAS4)."""
    from avid_warp.propulsion import FiniteBurn, ThrustProfile

    span = 2.0
    direct = _simulation(False, DAMPING)
    advance_population(direct, Rosenbrock(rtol=1e-6, atol=1e-9), span)
    run = _simulation(False, DAMPING)
    traj = run.run(span, integrator="rosenbrock", rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(_state(run)[1], _state(direct)[1])
    assert traj.propagator[0] == "rodas4" and 0 < traj.steps[0] < 200
    burning = avid_warp.Simulation("ECI", avid_warp.GravityModel.point_mass(), device="cpu", attitude=False)
    burning.add(avid_warp.Body("b", 10.0, shape=avid_warp.Sphere(0.1)), r=[A_ORBIT, 0, 0],
                v=[0, np.sqrt(burning.gravity.mu / A_ORBIT), 0], propellant=1.0)
    burning.add_burn([0], FiniteBurn(ThrustProfile([0.0, 1.0], thrust=[1.0, 1.0]), 0.5, isp=300.0))
    with pytest.raises(ValueError, match="burns need the 'dop853' or 'rk4' integrator"):
        burning.run(span, integrator="rosenbrock")
