"""Event layer: scheduled events land at their times, removals, spawns, re-entries, lineage, order."""

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.events import EventLayer

from helpers import MU, elements_to_state

BALL = Body("ball", 10.0, shape=Sphere(0.5))


def kepler_sim(device, events=None, n=2):
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, events=events)
    states = [elements_to_state(7000e3 + 500e3 * k, 0.01, 0.4, 0.1 * k, 0.0, 0.3 * k) for k in range(n)]
    sim.add_many(BALL, r=np.array([s[0] for s in states]), v=np.array([s[1] for s in states]))
    return sim


def test_removal_freezes_the_object_at_the_event_time(device):
    events = EventLayer()
    events.schedule(250.0, "removal", [1])
    sim = kepler_sim(device, events)
    traj = sim.run(600.0, record_every=200.0)
    ref = kepler_sim(device).run(250.0)
    # the removed object keeps its state at the event time; samples after it read NaN
    assert np.allclose(sim.population.numpy("obj_r")[1], ref.position[-1, 1], rtol=1e-12)
    assert np.all(np.isnan(traj.position[2:, 1])) and np.all(np.isfinite(traj.position[:2, 1]))
    assert traj.active[1, 1] and not traj.active[2, 1] and traj.active[-1, 0]
    log = sim.events.log()
    assert list(log["kind"]) == ["removal"] and log["time"][0] == 250.0


def test_spawned_object_starts_at_the_event_time_and_records_its_lineage(device):
    kepler = pytest.importorskip("avid_warp.dynamics.kepler")
    r_new, v_new = elements_to_state(8000e3, 0.1, 1.0, 0.5, 0.5, 0.5)
    events = EventLayer()
    events.schedule(130.0, "spawn", [0], r=r_new[None], v=v_new[None], q=(0, 0, 0, 1), omega=(0, 0, 0), mass=1.0,
                    inertia=(1, 1, 1), shape_id=0, shape_params=(0.1, 0, 0), bounding_radius=0.1, name="child")
    sim = kepler_sim(device, events)
    traj = sim.run(500.0, record_every=100.0)
    assert traj.position.shape == (6, 3, 3)
    assert np.all(np.isnan(traj.position[:2, 2])) and not traj.active[1, 2] and traj.active[2, 2]
    r_ref, _ = kepler.propagate(r_new, v_new, 500.0 - 130.0, mu=MU)
    assert np.linalg.norm(traj.position[-1, 2] - r_ref) < 1e-9 * np.linalg.norm(r_ref)
    assert sim.events.lineage == {"child": [2], "event": [0], "parents": [(0,)]}
    assert sim.population.name(2) == "child"


def test_events_apply_in_time_then_id_order_whatever_the_scheduling_order(device):
    events = EventLayer(seed=3)
    events.schedule(300.0, "mass_change", [1], mass=4.0)
    events.schedule(100.0, "mass_change", [1], mass=7.0)
    events.schedule(100.0, "mass_change", [0], mass=8.0)
    sim = kepler_sim(device, events)
    sim.run(400.0, record_every=400.0)
    log = sim.events.log()
    assert list(log["time"]) == [100.0, 100.0, 300.0] and list(log["obj"]) == [0, 1, 1]
    assert np.array_equal(sim.population.numpy("obj_mass"), [8.0, 4.0])
    # inertia follows the mass when not given
    assert np.allclose(sim.population.numpy("obj_inertia")[1], BALL.inertia * 4.0 / BALL.mass)


def test_reentry_removes_objects_below_the_threshold(device):
    events = EventLayer(reentry_altitude=100e3)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, events=events,
                     exact="off")
    # a suborbital lob from 300 km altitude falling back, and a safe orbit
    sim.add(BALL, r=[6678e3, 0, 0], v=[0, 3.0e3, 0], suborbital=True)
    r, v = elements_to_state(7000e3, 0.0, 0.3, 0.0, 0.0, 0.0)
    sim.add(Body("safe", BALL.mass, shape=BALL.shape), r=r, v=v)
    traj = sim.run(1800.0, record_every=60.0)
    height = np.linalg.norm(traj.position[:, 0], axis=1) - 6378137.0
    k = np.argmax(~traj.active[:, 0])
    # removed at the first output time below the threshold: its frozen state is there, its samples NaN
    frozen = np.linalg.norm(sim.population.numpy("obj_r")[0]) - 6378137.0
    assert k > 0 and frozen < 100e3 + 25.0 and height[k - 1] >= 100e3 - 25.0
    assert np.all(np.isnan(height[k:])) and np.all(np.isfinite(height[:k]))
    assert traj.active[-1, 1]
    assert list(sim.events.log()["kind"]) == ["reentry"]


def test_bad_events_raise_named_errors():
    events = EventLayer()
    with pytest.raises(ValueError, match="kind"):
        events.schedule(1.0, "teleport", [0])
    with pytest.raises(ValueError, match="time"):
        events.schedule(float("nan"), "removal", [0])
    with pytest.raises(ValueError, match="seed"):
        EventLayer(seed=-1)
    with pytest.raises(ValueError, match="reentry_altitude"):
        EventLayer(reentry_altitude=-5.0)


def test_failure_events_are_seeded_draws_of_time_and_occurrence():
    times = []
    for draw in range(400):
        layer = EventLayer(seed=9)
        if layer.schedule_failure("removal", [0], probability=0.3, t_min=100.0, t_max=200.0, draw_id=draw) is not None:
            times.append(layer.pending()[0].time)
    times = np.array(times)
    # occurrence rate within 4 binomial standard errors, times uniform on [100, 200]
    assert abs(len(times) / 400 - 0.3) < 4 * np.sqrt(0.3 * 0.7 / 400)
    assert times.min() >= 100.0 and times.max() <= 200.0 and abs(times.mean() - 150.0) < 4 * 100 / np.sqrt(12 * len(times))
    a, b = EventLayer(seed=9), EventLayer(seed=9)
    assert a.schedule_failure("removal", [0], probability=1.0, t_min=0.0, t_max=10.0) == 0
    b.schedule_failure("removal", [0], probability=1.0, t_min=0.0, t_max=10.0)
    assert a.pending()[0].time == b.pending()[0].time
    with pytest.raises(ValueError, match="probability"):
        a.schedule_failure("removal", [0], probability=1.5, t_min=0.0, t_max=1.0)
