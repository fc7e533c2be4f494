"""Bodies overlapping where a run starts or where an event spawns objects: found, reported, treated.

Reference: brute-force all-pairs distances in NumPy (spheres overlap iff the centre distance is
below the sum of radii); momentum from the population before and after.
"""

import warnings

import numpy as np
import pytest

from avid_warp import Body, Box, GravityModel, Simulation, Sphere
from avid_warp.collision.screen import CollisionConfig, OverlapError, OverlapWarning
from avid_warp.events import EventLayer

from helpers import MU

R0 = np.array([7.0e6, 0.0, 0.0])
V0 = np.array([0.0, np.sqrt(MU / 7.0e6), 0.0])


def pair_sim(device, gap_centres, *, overlap="reject", margin=0.0, closing=1.0, masses=(100.0, 300.0), events=None):
    """Two 1 m spheres ``gap_centres`` [m] apart along z, closing at ``closing`` [m/s]."""
    config = CollisionConfig(interval=10.0, margin=margin, overlap=overlap)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, collisions=config,
                     events=events)
    sim.add(Body("a", masses[0], shape=Sphere(1.0)), r=R0, v=V0 + [0.0, 0.0, 0.5 * closing])
    sim.add(Body("b", masses[1], shape=Sphere(1.0)), r=R0 + [0.0, 0.0, gap_centres], v=V0 - [0.0, 0.0, 0.5 * closing])
    return sim


def momentum(sim):
    pop = sim.population
    return pop.numpy("obj_mass") @ pop.numpy("obj_v")


def test_overlapping_start_is_rejected_naming_the_pair(device):
    sim = pair_sim(device, 1.5)
    message = r"1 overlapping pair .*'a' \(index 0\) and 'b' \(index 1\) by 0\.5 m"
    with pytest.raises(OverlapError, match=message) as info:
        sim.collider.check_overlaps()
    assert isinstance(info.value, ValueError)
    report = info.value.report
    assert report.count == 1 and (report.id_a[0], report.id_b[0]) == (0, 1)
    assert report.distance[0] == pytest.approx(-0.5, abs=1e-9)
    assert "overlap='contact'" in str(info.value)
    apart = pair_sim(device, 2.5)
    assert apart.collider.check_overlaps().count == 0


def test_a_run_that_starts_overlapping_is_refused_before_any_output(device):
    class Sink:
        opened = False

        def open(self, sim, meta):
            self.opened = True

        def write(self, t, sample):
            pass

        def close(self, complete):
            pass

    sim, sink = pair_sim(device, 1.5), Sink()
    with pytest.raises(OverlapError, match="at the start of the run"):
        sim.run(10.0, sinks=[sink])
    assert not sink.opened and sim.t == 0.0 and sim.collision_count == 0


def test_overlapping_start_as_contact_gets_one_momentum_conserving_impulse(device):
    sim = pair_sim(device, 1.5, overlap="contact")
    p0 = momentum(sim)
    with pytest.warns(OverlapWarning, match="1 overlapping pair"):
        report = sim.collider.check_overlaps()
    assert report.count == 1 and report.impulse[0]
    v = sim.population.numpy("obj_v")
    # elastic, head-on along the line of centres: the normal relative velocity reverses (+1 m/s apart)
    assert (v[1] - v[0])[2] == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(momentum(sim), p0, rtol=0, atol=1e-12 * np.linalg.norm(p0))
    assert sim.collider.log.to_numpy()["impulse"][0] == pytest.approx(2 * 75.0 * 1.0, rel=1e-9)  # 2 mu v_n
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OverlapWarning)  # a run that checks again finds them separating
        sim.run(30.0)
    assert sim.collision_count == 1 and sim.collision_log["time"][0] == 0.0
    v = sim.state()["v"]
    assert (v[1] - v[0])[2] == pytest.approx(1.0, abs=1e-3)


def test_overlapping_pair_met_by_the_stepper_is_a_contact_not_a_pass_through(device):
    # propagation alone (no start check): an approaching overlapping pair must get its contact
    from avid_warp.dynamics.integrators import make_integrator

    sim = pair_sim(device, 1.5, overlap="contact")
    sim.collider.advance(make_integrator("dop853"), 0.0, 30.0)
    assert sim.collision_count == 1 and sim.collision_log["time"][0] == 0.0
    v = sim.state()["v"]
    assert (v[1] - v[0])[2] == pytest.approx(1.0, abs=1e-3)  # a pass-through keeps closing at 1 m/s


def test_pair_inside_the_margin_but_apart_collides_when_the_shapes_touch(device):
    # 0.5 m apart, margin 1 m: the bounding spheres plus margin overlap from the start, the shapes
    # meet after 0.5 s at 1 m/s (the start overlap used to hide the impact: no collision)
    sim = pair_sim(device, 2.5, margin=1.0)
    assert sim.collider.check_overlaps().count == 0
    sim.run(20.0)
    log = sim.collision_log
    assert sim.collision_count == 1
    assert log["time"][0] == pytest.approx(0.5, abs=1e-3)
    assert log["impulse"][0] == pytest.approx(2 * 75.0 * 1.0, rel=1e-5)  # 2 m_a m_b / (m_a + m_b) v_n
    assert log["energy_lost"][0] == pytest.approx(0.0, abs=1e-9)
    v = sim.state()["v"]
    assert (v[1] - v[0])[2] == pytest.approx(1.0, abs=1e-3)


def cloud_sim(device, n=600, seed=3, overlap="reject", margin=0.0):
    """Spheres of log-uniform radii 0.05..4 m (four size levels of the broad phase) in a 40 m box around
    one LEO point, all with the same velocity."""
    rng = np.random.default_rng(seed)
    radii = np.exp(rng.uniform(np.log(0.05), np.log(4.0), n))
    r = R0 + rng.uniform(-20.0, 20.0, (n, 3))
    config = CollisionConfig(interval=10.0, margin=margin, overlap=overlap)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, collisions=config,
                     capacity=n + 16)
    sim.add_many([Body(f"s{k}", 10.0, shape=Sphere(radii[k])) for k in range(n)], r=r, v=np.tile(V0, (n, 1)),
                 name="s")
    return sim, r, radii


def brute_force_pairs(r, radii, extra=0.0):
    d = np.linalg.norm(r[:, None, :] - r[None, :, :], axis=-1)
    a, b = np.nonzero(np.triu(d < radii[:, None] + radii[None, :] + extra, 1))
    return set(zip(a.tolist(), b.tolist())), d


def test_cloud_overlaps_match_brute_force(device):
    sim, r, radii = cloud_sim(device)
    expected, d = brute_force_pairs(r, radii)
    assert 100 < len(expected) < 2000  # a dense cloud: many overlapping pairs, most of unlike sizes
    with pytest.raises(OverlapError, match=f"{len(expected)} overlapping pairs") as info:
        sim.collider.check_overlaps()
    report = info.value.report
    assert set(zip(report.id_a.tolist(), report.id_b.tolist())) == expected
    np.testing.assert_allclose(report.distance, d[report.id_a, report.id_b] - radii[report.id_a] - radii[report.id_b],
                               rtol=0, atol=1e-9)
    # only the pairs of some objects (the after-spawn check)
    ids = [5, 17, 230]
    sub = sim.collider.check_overlaps(ids=ids, apply=False)
    assert set(zip(sub.id_a.tolist(), sub.id_b.tolist())) == {p for p in expected if set(p) & set(ids)}


def test_sphere_contact_mode_counts_the_margin(device):
    from avid_warp.collision.step import Cascade

    sim, r, radii = cloud_sim(device, n=150, seed=5)
    sim_margin = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False,
                            collisions=CollisionConfig(interval=10.0, margin=4.0),
                            cascade=Cascade(sphere_contact=True))
    sim_margin.add_many([Body(f"s{k}", 10.0, shape=Sphere(radii[k])) for k in range(150)], r=r,
                        v=np.tile(V0, (150, 1)), name="s")
    expected, _ = brute_force_pairs(r, radii, extra=4.0)
    plain, _ = brute_force_pairs(r, radii)
    assert len(expected) > len(plain)
    report = sim_margin.collider.check_overlaps(apply=False)
    assert set(zip(report.id_a.tolist(), report.id_b.tolist())) == expected
    assert sim.collider.check_overlaps(apply=False).count == len(plain)


def test_boxes_use_their_shapes_not_their_bounding_spheres(device):
    config = CollisionConfig(interval=10.0, margin=0.0)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=True, collisions=config)
    box = Body("box", 10.0, shape=Box(2.0, 2.0, 2.0))  # bounding radius sqrt(3) m
    turned = (0.0, 0.0, np.sin(np.pi / 8), np.cos(np.pi / 8))  # 45 deg about z: corner towards +x
    sim.add(box, r=R0, v=V0)
    # spheres overlap, boxes 0.5 m apart
    sim.add(Body("near", 10.0, shape=Box(2.0, 2.0, 2.0)), r=R0 + [2.5, 0.0, 0.0], v=V0)
    sim.add(Body("deep", 10.0, shape=Box(2.0, 2.0, 2.0)), r=R0 + [0.0, 0.0, -1.8], v=V0, q=turned)  # 0.2 m into box
    report = sim.collider.check_overlaps(apply=False)
    assert (report.id_a.tolist(), report.id_b.tolist()) == ([0], [2])
    assert report.distance[0] == pytest.approx(-0.2, abs=1e-9)


def test_birth_group_siblings_are_exempt_inside_their_window(device):
    sim = pair_sim(device, 1.5)
    pop = sim.population
    # two more objects born together (group 7) overlapping each other and not the pair
    pop.append(r=R0 + [0.0, 50.0, 0.0] + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), v=np.tile(V0, (2, 1)),
               q=(0, 0, 0, 1), omega=(0, 0, 0), mass=1.0, inertia=(0.4, 0.4, 0.4), shape_id=0,
               shape_params=(1.0, 0, 0), bounding_radius=1.0, name="frag", group=7, no_collide_until=20.0)
    report = sim.collider.check_overlaps(apply=False)
    assert set(zip(report.id_a.tolist(), report.id_b.tolist())) == {(0, 1)}
    sim.t = 20.0  # the window is over: they are an ordinary overlapping pair
    report = sim.collider.check_overlaps(apply=False)
    assert set(zip(report.id_a.tolist(), report.id_b.tolist())) == {(0, 1), (2, 3)}


def spawn_params(r, v=V0, name="newcomer", radius=1.0):
    return dict(r=np.atleast_2d(r), v=np.atleast_2d(v), q=(0, 0, 0, 1), omega=(0, 0, 0), mass=5.0, inertia=(2, 2, 2),
                shape_id=0, shape_params=(radius, 0, 0), bounding_radius=radius, name=name)


def test_an_object_spawned_into_another_is_rejected_naming_the_event(device):
    kepler = pytest.importorskip("avid_warp.dynamics.kepler")
    r5, v5 = kepler.propagate(R0, V0, 5.0, mu=MU)
    events = EventLayer()
    # at t = 5 s the newcomer appears 1.5 m from a's centre (0.5 m inside it), 8.5 m from b
    events.schedule(5.0, "spawn", [0], **spawn_params(r5 + [0.0, 0.0, 1.5], v5))
    sim = pair_sim(device, 10.0, closing=0.0, events=events)
    with pytest.raises(OverlapError, match=r"after event 0 \(spawn at t = 5 s\).*'a' \(index 0\) and "
                                           r"'newcomer' \(index 2\) by 0\.5 m"):
        sim.run(10.0)


def test_an_object_spawned_into_another_as_contact_is_pushed_apart(device):
    events = EventLayer()
    # born 0.5 m inside a, approaching it at 2 m/s
    events.schedule(0.0, "spawn", [0], **spawn_params(R0 + [0.0, 0.0, -1.5], V0 + [0.0, 0.0, 2.0]))
    sim = pair_sim(device, 10.0, closing=0.0, overlap="contact", events=events)
    with pytest.warns(OverlapWarning, match="after event 0"):
        sim.run(10.0)
    assert sim.collision_count == 1
    log = sim.collision_log
    assert (log["id_a"][0], log["id_b"][0]) == (0, 2) and log["time"][0] == 0.0
    v = sim.state()["v"]
    assert v[2, 2] - v[0, 2] < -1.5  # elastic, m = 5 kg on 100 kg: the newcomer bounces back
