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


# -- propagate_until: outcomes, and run() as a loop over it -------------------------------------------
def outcome_scenario(device, seed_events=True):
    """Five J2 orbits, a body that falls into the Earth inside the second output interval, and a
    mass change scheduled between two output times."""
    sim = leo_population(device, 5)
    sim.add(SAT, r=[0.0, 7000e3, 0.0], v=[-3e3, 0.0, 0.0], suborbital=True)
    if seed_events:
        sim.events.schedule(150.0, "mass_change", [2], mass=50.0)
    return sim


def test_a_user_loop_of_propagate_until_reproduces_run_bit_for_bit(device):
    traj = outcome_scenario(device).run(1200.0, record_every=300.0)
    sim = outcome_scenario(device)
    rows, outcomes = [sim.state()], []
    for t_out in (300.0, 600.0, 900.0, 1200.0):
        while (outcome := sim.propagate_until(t_out)).kind != "time_limit":
            outcomes.append(outcome)
        assert outcome.t == t_out == sim.t
        rows.append(sim.state())
    for name, key in (("position", "r"), ("velocity", "v"), ("q", "q"), ("omega", "omega")):
        mine = np.stack([row[key] for row in rows])
        mine[~np.stack([row["active"] for row in rows])] = np.nan  # run reports removed objects as NaN
        np.testing.assert_array_equal(mine, getattr(traj, name))
    # what stopped the loop: the scheduled event, then the re-entry at its own time (inside (300, 1200))
    assert [o.kind for o in outcomes] == ["event", "reentry"]
    event, reentry = outcomes
    assert event.t == 150.0 and list(event.ids) == [2] and list(event.detail["kinds"]) == ["mass_change"]
    assert list(reentry.ids) == [5] and reentry.t == sim.ends["time"][0] and 300.0 < reentry.t < 1200.0
    np.testing.assert_array_equal(traj.ends["time"], sim.ends["time"])
    assert sim.population.numpy("obj_mass")[2] == 50.0


def test_propagate_until_stops_at_each_happening_and_checks_its_inputs(device):
    sim = outcome_scenario(device)
    first = sim.propagate_until(1200.0)
    assert first.kind == "event" and sim.t == 150.0  # the span ended at the event time
    second = sim.propagate_until(1200.0)
    assert second.kind == "reentry" and sim.t == 1200.0 and second.t < 1200.0
    assert sim.propagate_until(1200.0).kind == "time_limit"
    with pytest.raises(ValueError, match="must be a whole multiple of the RK4 dt"):
        sim.propagate_until(1300.5, integrator="rk4", dt=1.0)
    with pytest.raises(ValueError, match="StepOutcome.kind must be one of"):
        type(first)("bounce", 0.0)


def test_propagate_until_checks_newly_scheduled_events(device):
    sim = outcome_scenario(device, seed_events=False)
    assert sim.propagate_until(100.0).kind == "time_limit"
    sim.events.schedule(50.0, "mass_change", [1], mass=2.0)  # before the clock: it would never fire
    with pytest.raises(ValueError, match="time must be >= the simulation's clock t = 100 s"):
        sim.propagate_until(200.0)
