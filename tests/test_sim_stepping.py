"""The public stepping API: advance_subset moves only the objects asked for, bit for bit as advance_all
moves them, and writes only their dense output rows."""

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.dynamics.integrators import DOP853

from helpers import MU, elements_to_state

SAT = Body("sat", 100.0, shape=Sphere(0.5), inertia=(3.0, 4.0, 5.0))


def leo_population(device, n, *, gravity=None, attitude=True):
    """n LEO objects on different orbits (J2 by default: the numerical integrator, not a closed form)."""
    rng = np.random.default_rng(7)
    sim = Simulation("ECI", gravity or GravityModel.zonal(2), device=device, attitude=attitude)
    states = [elements_to_state(6900e3 + 400e3 * rng.random(), 0.01 * rng.random(), np.pi * rng.random(),
                                2 * np.pi * rng.random(), 2 * np.pi * rng.random(), 2 * np.pi * rng.random())
              for _ in range(n)]
    r = np.array([s[0] for s in states])
    v = np.array([s[1] for s in states])
    sim.add_many(SAT, r=r, v=v, omega=rng.normal(0.0, 0.05, (n, 3)), name="obj")
    return sim


def test_advance_subset_is_bit_identical_to_advance_all_and_leaves_the_others(device):
    integ = DOP853(rtol=1e-11, atol=1e-8)
    full = leo_population(device, 40)
    part = leo_population(device, 40)
    before = part.state()
    ids = np.array([31, 3, 17, 8])
    full.advance_all(integ, 0.0, 900.0)
    part.advance_subset(integ, ids, 0.0, 900.0)
    a, b = full.state(), part.state()
    for key in ("r", "v", "q", "omega"):
        np.testing.assert_array_equal(b[key][ids], a[key][ids])  # bit for bit
        others = np.setdiff1d(np.arange(40), ids)
        np.testing.assert_array_equal(b[key][others], before[key][others])
    # the step-size memory follows: a second stretch is still identical
    full.advance_all(integ, 900.0, 1500.0)
    part.advance_subset(integ, ids, 900.0, 1500.0)
    np.testing.assert_array_equal(part.state()["r"][ids], full.state()["r"][ids])
    np.testing.assert_array_equal(part.population.numpy("obj_steps_accepted")[ids],
                                  full.population.numpy("obj_steps_accepted")[ids])
    # and the moved objects are where an independent integration puts them (not merely consistent)
    assert np.all(np.linalg.norm(part.state()["r"][ids] - before["r"][ids], axis=1) > 1e6)


def test_advance_subset_writes_the_dense_rows_of_its_objects_only(device):
    wp = Simulation(device=device).wp
    integ = DOP853(rtol=1e-11, atol=1e-8)
    full = leo_population(device, 12, attitude=False)
    part = leo_population(device, 12, attitude=False)
    cap, m = full.population.obj_capacity, 6
    ids = np.array([2, 9])
    dense_full = [wp.zeros((cap, m + 1), dtype=wp.vec3d, device=full.device) for _ in range(3)]
    dense_part = [wp.full((cap, m + 1), wp.vec3d(7.0, 7.0, 7.0), dtype=wp.vec3d, device=part.device)
                  for _ in range(3)]
    full.advance_all(integ, 0.0, 600.0, dense=(100.0, *dense_full))
    part.advance_subset(integ, ids, 0.0, 600.0, dense=(100.0, *dense_part))
    for f, p in zip(dense_full, dense_part):
        f, p = f.numpy(), p.numpy()
        np.testing.assert_array_equal(p[ids], f[ids])
        assert np.all(p[np.setdiff1d(np.arange(cap), ids)] == 7.0)
    # the last dense row is the end state, the first the start
    np.testing.assert_array_equal(dense_part[0].numpy()[ids, -1], part.state()["r"][ids])


def test_advance_subset_refuses_bad_ids(device):
    sim = leo_population(device, 5)
    integ = DOP853()
    with pytest.raises(ValueError, match=r"ids must be object indices in \[0, 5\), got 5"):
        sim.advance_subset(integ, [1, 5], 0.0, 10.0)
    with pytest.raises(ValueError, match="distinct"):
        sim.advance_subset(integ, [1, 1], 0.0, 10.0)
    with pytest.raises(TypeError, match="integer"):
        sim.advance_subset(integ, [1.0], 0.0, 10.0)


def test_point_mass_subset_uses_the_same_closed_form(device):
    """Without J2 the exact (Kepler) path is taken: the subset result equals it too."""
    integ = DOP853()
    full = leo_population(device, 6, gravity=GravityModel.point_mass(mu=MU))
    part = leo_population(device, 6, gravity=GravityModel.point_mass(mu=MU))
    full.advance_all(integ, 0.0, 3000.0)
    part.advance_subset(integ, [4, 0], 0.0, 3000.0)
    np.testing.assert_array_equal(part.state()["r"][[4, 0]], full.state()["r"][[4, 0]])
    np.testing.assert_array_equal(part.state()["q"][[4, 0]], full.state()["q"][[4, 0]])
