"""Separations and break-ups applied by the event layer inside a running simulation."""

import os
import sys

import numpy as np

from avid_warp import Body, Box, GravityModel, Simulation
from avid_warp.attitude import quat_to_matrix
from avid_warp.events import EventLayer

from helpers import elements_to_state

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples"))


def momenta(sample, mass, inertia):
    """Total linear momentum and angular momentum about the origin (orbital + spin) of live objects."""
    act = sample["active"]
    r, v, m = sample["r"][act], sample["v"][act], mass[act]
    spin = np.einsum("nij,nj->ni", quat_to_matrix(sample["q"][act]), inertia[act] * sample["omega"][act])
    return m @ v, np.sum(np.cross(r, m[:, None] * v), 0) + spin.sum(0)


def run_to(t, events, device):
    sim = Simulation("ECI", GravityModel.zonal(2), device=device, events=events)
    r, v = elements_to_state(7000e3, 0.001, 0.9, 0.2, 0.1, 0.3)
    sim.add(Body("sat", 800.0, shape=Box(2.0, 1.5, 1.0)), r=r, v=v, omega=[0.01, 0.02, -0.01])
    sim.run(t)
    return sim


def test_explosion_spawns_fragments_that_keep_mass_and_momenta(device):
    before = run_to(50.0, None, device)
    events = EventLayer(seed=5)
    events.schedule(50.0, "explosion", [0], lc_min=0.1)
    after = run_to(50.0, events, device)
    pop_b, pop_a = before.population, after.population
    assert pop_a.obj_count > 10 and not pop_a.numpy("obj_active")[0]
    m_b, m_a = pop_b.numpy("obj_mass"), pop_a.numpy("obj_mass")
    act = pop_a.numpy("obj_active").astype(bool)
    assert np.isclose(m_a[act].sum(), m_b.sum(), rtol=1e-14)
    p_b, l_b = momenta(before.state(), m_b, pop_b.numpy("obj_inertia"))
    p_a, l_a = momenta(after.state(), m_a, pop_a.numpy("obj_inertia"))
    assert np.linalg.norm(p_a - p_b) <= 1e-12 * np.linalg.norm(p_b)
    assert np.linalg.norm(l_a - l_b) <= 1e-12 * np.linalg.norm(l_b)
    # lineage and birth group
    assert set(after.events.lineage["child"]) == set(range(1, pop_a.obj_count))
    assert np.all(pop_a.numpy("obj_group")[1:] == 0)
    # same seed, same fragments; another seed, others
    again = EventLayer(seed=5)
    again.schedule(50.0, "explosion", [0], lc_min=0.1)
    other = EventLayer(seed=6)
    other.schedule(50.0, "explosion", [0], lc_min=0.1)
    assert np.array_equal(run_to(50.0, again, device).state()["v"], after.state()["v"])
    assert not np.array_equal(run_to(50.0, other, device).state()["v"][1:5], after.state()["v"][1:5])


def test_missile_separation_example_conserves_momenta_and_tumbles(device):
    import missile_separation

    sim, traj = missile_separation.run(120.0, t_sep=60.0, device=device)
    assert sim.population.obj_count == 3
    k = int(np.argmin(np.abs(traj.t - 60.0)))
    mass = sim.population.numpy("obj_mass")
    inertia = sim.population.numpy("obj_inertia")

    def sample(j):
        return {"r": traj.position[j], "v": traj.velocity[j], "q": traj.q[j], "omega": traj.omega[j],
                "active": traj.active[j]}

    # the same flight without the split, at the separation instant: the parent alone
    ref_sim, ref = missile_separation.run(60.0, t_sep=1e9, device=device)
    sample_ref = {"r": ref.position[-1], "v": ref.velocity[-1], "q": ref.q[-1], "omega": ref.omega[-1],
                  "active": ref.active[-1]}
    p_b, l_b = momenta(sample_ref, ref_sim.population.numpy("obj_mass"), ref_sim.population.numpy("obj_inertia"))
    p_a, l_a = momenta(sample(k), mass, inertia)
    assert np.linalg.norm(p_a - p_b) <= 1e-12 * np.linalg.norm(p_b)
    assert np.linalg.norm(l_a - l_b) <= 1e-12 * np.linalg.norm(l_b)
    assert sample_ref["active"][0]
    # both parts tumble after the split and fly apart
    assert np.all(np.linalg.norm(traj.omega[-1, 1:], axis=1) > 1e-3)
    assert np.linalg.norm(traj.position[-1, 1] - traj.position[-1, 2]) > np.linalg.norm(
        traj.position[k, 1] - traj.position[k, 2]) + 10.0


def test_cascade_example_spawns_generations_and_keeps_mass(device):
    import fragmentation_cascade as cascade  # named so as not to shadow ESA's cascade package

    sim, _, mass0 = cascade.run(100, 1.0, margin=30e3, device=device)
    pop = sim.population
    gen = cascade.generations(sim, 100)
    assert sim.collision_count >= 2 and gen.max() >= 2  # fragments of fragments
    active = pop.numpy("obj_active").astype(bool)
    # the mass is kept: what is alive plus what re-entered (fragments flung towards the Earth)
    assert np.isclose(pop.numpy("obj_mass")[active].sum() + cascade.reentered_mass(sim), mass0, rtol=1e-12)
    # every break-up removed its two parents and recorded the lineage of each fragment; every re-entry
    # removed one object that was below the re-entry altitude or the ground
    for event, outcome in sim.events.applied:
        assert event.kind in ("collision_breakup", "reentry")
        assert len(outcome.removed) == (2 if event.kind == "collision_breakup" else 1)
        assert not active[list(outcome.removed)].any()
    assert len(sim.events.lineage["child"]) == pop.obj_count - 100
    # no pair of siblings collided inside its no-collide window
    log = sim.collision_log
    group, until = pop.numpy("obj_group"), pop.numpy("obj_no_collide_until")
    a, b = log["id_a"], log["id_b"]
    assert not np.any((group[a] >= 0) & (group[a] == group[b]) & (log["time"] < until[a]))
    r = pop.numpy("obj_r")[active]
    assert np.all(np.isfinite(r))
    assert np.all(np.linalg.norm(r, axis=1) > 6356752.0 + cascade.REENTRY_ALTITUDE)  # nothing live underground
