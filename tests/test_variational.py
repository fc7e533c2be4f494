"""State transition matrix from the variational equations on the device (kernels/variational.py):
against the closed form's own (Kepler, by central differences of the universal-variable solution),
and a covariance mapped through it against a Monte Carlo of the same propagation (J2 and drag)."""

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.dynamics.kepler import propagate
from avid_warp.dynamics.variational import propagate_covariance, state_transition
from avid_warp.environment import ExponentialAtmosphere

R0 = np.array([7.0e6, 1.0e5, 0.0])
V0 = np.array([0.0, 7.4e3, 1.1e3])


def test_stm_of_the_two_body_problem_is_keplers():
    mu = GravityModel.point_mass().mu
    sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", attitude=False, exact="off")
    sim.add(Body("a", 1.0, shape=Sphere(0.1)), r=R0, v=V0)
    r, v, phi = state_transition(sim, 3000.0, dt=2.0)
    rk, vk = propagate(R0, V0, 3000.0, mu=mu)
    assert np.linalg.norm(r[0] - rk) < 1e-4 and np.linalg.norm(v[0] - vk) < 1e-7
    x0, ref = np.concatenate([R0, V0]), np.zeros((6, 6))
    for k in range(6):
        h = 1e-2 if k < 3 else 1e-5
        plus, minus = x0.copy(), x0.copy()
        plus[k] += h
        minus[k] -= h
        ref[:, k] = (np.concatenate(propagate(plus[:3], plus[3:], 3000.0, mu=mu))
                     - np.concatenate(propagate(minus[:3], minus[3:], 3000.0, mu=mu))) / (2.0 * h)
    scale = np.abs(ref).max(axis=1, keepdims=True)  # each row's size (m/m, m/(m/s), ...)
    assert np.max(np.abs(phi[0] - ref) / scale) < 1e-6
    assert np.linalg.det(phi[0]) == pytest.approx(1.0, abs=1e-8)  # Hamiltonian flow: volume kept
    assert sim.population.numpy("obj_r")[0].tolist() == R0.tolist()  # the simulation did not move


def test_covariance_through_the_stm_matches_a_monte_carlo():
    """400 km, J2 and drag, one orbit: 3000 sampled states propagated by the simulation (DOP853) give a
    sample covariance that Phi P Phi^T matches within the Monte Carlo error."""
    gravity = GravityModel.zonal(2)
    atmosphere = ExponentialAtmosphere()
    r0 = np.array([6.78e6, 0.0, 0.0])
    v0 = np.sqrt(gravity.mu / 6.78e6) * np.array([0.0, np.cos(0.9), np.sin(0.9)])
    p0 = np.diag([100.0**2] * 3 + [0.1**2] * 3)
    body = Body("d", 10.0, shape=Sphere(0.3))
    sim = Simulation("ECI", gravity, device="cpu", attitude=False, atmosphere=atmosphere)
    sim.add(body, r=r0, v=v0, cd=2.2, drag_area=0.5)
    _, _, cov = propagate_covariance(sim, p0, 5400.0, dt=5.0)
    rng = np.random.default_rng(7)
    n = 3000
    x = rng.multivariate_normal(np.concatenate([r0, v0]), p0, n)
    mc = Simulation("ECI", gravity, device="cpu", attitude=False, atmosphere=atmosphere, capacity=n)
    mc.add_many(body, r=x[:, :3], v=x[:, 3:], cd=2.2, drag_area=0.5)
    mc.run(5400.0, rtol=1e-11, atol=1e-6)
    end = np.concatenate([mc.population.numpy("obj_r"), mc.population.numpy("obj_v")], axis=1)
    sample = np.cov(end.T)
    # the standard error of a variance from n samples is sqrt(2 / n) = 2.6 %: 4 sigma per diagonal entry
    np.testing.assert_allclose(np.diag(sample), np.diag(cov[0]), rtol=4.0 * np.sqrt(2.0 / n))
    along = cov[0][:3, :3]
    assert np.sqrt(np.max(np.linalg.eigvalsh(along))) > 1000.0  # the along-track spread grew (m)


def test_bad_steps_and_covariances_are_refused():
    sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", attitude=False)
    sim.add(Body("a", 1.0, shape=Sphere(0.1)), r=R0, v=V0)
    with pytest.raises(ValueError, match="whole multiple of dt"):
        state_transition(sim, 100.0, dt=7.0)
    with pytest.raises(ValueError, match="cov must have shape"):
        propagate_covariance(sim, np.eye(3), 100.0, dt=10.0)
    with pytest.raises(ValueError, match="symmetric"):
        propagate_covariance(sim, np.triu(np.ones((6, 6))), 100.0, dt=10.0)
