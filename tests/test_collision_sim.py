"""Collisions inside a running simulation: detection time, impulse, conjunctions, cascade break-ups."""

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.collision.step import Cascade
from avid_warp.collision.screen import CollisionConfig

from helpers import MU, elements_to_state

T_MEET = 95.0  # s: both objects reach the crossing point then


def crossing_pair(offset=0.0, axis=2):
    """Two states that meet at T_MEET on two orbits inclined 60 deg apart (offset [m]: b moved along
    ECI ``axis`` at the meeting point; the orbits cross on the x axis, so x is radial there)."""
    kepler = pytest.importorskip("avid_warp.dynamics.kepler")
    r_a, v_a = elements_to_state(7000e3, 0.0, 0.2, 0.0, 0.0, 0.0)
    r_b, v_b = elements_to_state(7000e3, 0.0, 1.2, 0.0, 0.0, 0.0)
    r_b = r_b + offset * np.eye(3)[axis]
    back_a = kepler.propagate(r_a, v_a, -T_MEET, mu=MU)
    back_b = kepler.propagate(r_b, v_b, -T_MEET, mu=MU)
    return back_a, back_b


def collision_sim(device, config, masses=(100.0, 300.0), radii=(1.0, 1.5), cascade=None, offset=0.0, axis=2):
    (ra, va), (rb, vb) = crossing_pair(offset, axis)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, collisions=config,
                     cascade=cascade)
    sim.add(Body("a", masses[0], shape=Sphere(radii[0])), r=ra, v=va)
    sim.add(Body("b", masses[1], shape=Sphere(radii[1])), r=rb, v=vb)
    return sim


def test_elastic_sphere_collision_matches_the_closed_form_impulse(device):
    kepler = pytest.importorskip("avid_warp.dynamics.kepler")
    config = CollisionConfig(interval=10.0, margin=0.0)
    sim = collision_sim(device, config, offset=1.0)
    span = 200.0
    traj = sim.run(span, record_every=50.0)
    log = sim.collision_log
    assert sim.collision_count == 1 and (log["id_a"][0], log["id_b"][0]) == (0, 1)
    t_hit = log["time"][0]
    assert T_MEET - 0.01 < t_hit < T_MEET
    # independent: propagate without collisions to t_hit, apply the 1-D elastic impulse along the line of
    # centres, then Kepler to the end
    free = collision_sim(device, None, offset=1.0)
    free.run(t_hit)
    st = free.state()
    m_a, m_b = 100.0, 300.0
    n = (st["r"][1] - st["r"][0]) / np.linalg.norm(st["r"][1] - st["r"][0])
    assert np.linalg.norm(st["r"][1] - st["r"][0]) == pytest.approx(2.5, abs=1e-3)
    vn = np.dot(st["v"][1] - st["v"][0], n)
    j = 2.0 * m_a * m_b / (m_a + m_b) * vn
    v_a, v_b = st["v"][0] + j / m_a * n, st["v"][1] - j / m_b * n
    for k, (r0, v0) in enumerate(((st["r"][0], v_a), (st["r"][1], v_b))):
        r_end, v_end = kepler.propagate(r0, v0, span - t_hit, mu=MU)
        assert np.linalg.norm(traj.position[-1, k] - r_end) < 1e-2
        assert np.linalg.norm(traj.velocity[-1, k] - v_end) < 5e-5  # m/s, against a km/s impulse
    assert log["energy_lost"][0] == pytest.approx(0.0, abs=1e-6 * 0.5 * m_a * 7.5e3**2)


def test_conjunction_mode_reports_the_close_approach_without_impulses(device):
    config = CollisionConfig(interval=10.0, mode="conjunction", conjunction_threshold=500.0)
    sim = collision_sim(device, config, offset=120.0, axis=0)
    traj = sim.run(200.0)
    free = collision_sim(device, None, offset=120.0, axis=0).run(200.0)
    assert np.allclose(traj.position, free.position, rtol=0, atol=1e-3)  # nothing applied (metres)
    conj = sim.conjunctions
    close = conj[conj["local_min"]]
    assert len(close) == 1
    assert close["tca"][0] == pytest.approx(T_MEET, abs=0.05)
    # a radial offset is perpendicular to both velocities at the crossing: the miss is the offset
    assert close["miss"][0] == pytest.approx(120.0, rel=0.01)
    assert sim.collision_count == 0


def test_catastrophic_collision_becomes_a_breakup_in_cascade_mode(device):
    config = CollisionConfig(interval=10.0, margin=0.0)
    sim = collision_sim(device, config, masses=(50.0, 400.0), radii=(1.0, 1.5), cascade=Cascade(lc_min=0.2))
    traj = sim.run(200.0, record_every=100.0)
    pop = sim.population
    assert sim.collision_count == 1 and pop.obj_count > 10
    active = pop.numpy("obj_active").astype(bool)
    assert not active[0] and not active[1]
    assert np.isclose(pop.numpy("obj_mass")[active].sum(), 450.0, rtol=1e-13)
    kinds = list(sim.events.log()["kind"])
    assert kinds == ["collision_breakup"]
    # fragments born together do not collide with each other during their no-collide window
    assert np.all(pop.numpy("obj_group")[2:] == pop.numpy("obj_group")[2])
    assert np.all(np.isfinite(traj.position[-1][active]))


def test_collision_options_are_validated(device):
    with pytest.raises(TypeError, match="collisions"):
        Simulation(device=device, collisions={"interval": 10})
    with pytest.raises(ValueError, match="cascade"):
        Simulation(device=device, cascade=Cascade())
    sim = Simulation(device=device, collisions=CollisionConfig(interval=10.0))
    sim.add(Body("x", 1.0, shape=Sphere(1.0)), r=[7e6, 0, 0], v=[0, 7.5e3, 0])
    with pytest.raises(ValueError, match="dop853"):
        sim.run(20.0, integrator="rk4", dt=1.0)
