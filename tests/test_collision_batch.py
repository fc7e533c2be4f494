"""Collision response inside one stretch (collision.response): chains, batches, conservation, reports.

Bodies move along the orbit normal of a circular LEO orbit relative to each other: that relative motion
is decoupled from the others (Clohessy-Wiltshire, z'' = -n^2 z, n^2 z ~ 1e-6 m/s^2 here), so over a
few seconds the 1-D closed forms hold to ~1e-5 m/s.
"""

import warnings

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.attitude import matrix_to_quat, rotate
from avid_warp.collision import response
from avid_warp.collision.screen import CollisionConfig, Screener
from avid_warp.collision.step import Cascade
from avid_warp.device import init_warp
from avid_warp.shapes import Box

from helpers import MU, elements_to_state


def frame():
    """A circular 7000 km orbit: (r0, v0, unit orbit normal)."""
    r0, v0 = elements_to_state(7000e3, 0.0, 0.9, 0.3, 0.0, 0.0)
    z = np.cross(r0, v0)
    return r0, v0, z / np.linalg.norm(z)


def new_sim(device, collisions, attitude=False, cascade=None):
    return Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=attitude, collisions=collisions,
                      cascade=cascade)


def chain(device, collisions):
    """Spheres of radius 0.5 m, masses 1, 2, 4 kg on a line along the orbit normal: A (at -3 m) moves at
    1 m/s towards B (at 0), which rests 2.5 m from C."""
    r0, v0, z = frame()
    sim = new_sim(device, collisions)
    for name, mass, pos, vel in (("a", 1.0, -3.0, 1.0), ("b", 2.0, 0.0, 0.0), ("c", 4.0, 2.5, 0.0)):
        sim.add(Body(name, mass, shape=Sphere(0.5)), r=r0 + pos * z, v=v0 + vel * z)
    return sim, z


def test_a_chain_of_three_bodies_within_one_interval_matches_the_elastic_closed_form(device):
    # both impacts (t = 2 s and 4.25 s) fall in the first 10 s interval of a 4-interval stretch: the second
    # is found only by re-screening b's new path from the first impact on
    config = CollisionConfig(interval=10.0)
    sim, z = chain(device, config)
    sim.run(40.0, rtol=1e-12, atol=1e-9)
    free, _ = chain(device, None)
    free.run(40.0, rtol=1e-12, atol=1e-9)
    log = sim.collision_log
    assert sim.collision_count == 2
    assert [(int(a), int(b)) for a, b in zip(log["id_a"], log["id_b"])] == [(0, 1), (1, 2)]
    u = 1.0
    v_a1, v_b1 = -u / 3.0, 2.0 * u / 3.0  # masses 1 and 2
    v_b2, v_c2 = -2.0 * v_b1 / 6.0, 4.0 * v_b1 / 6.0  # masses 2 and 4
    assert log["time"][0] == pytest.approx(2.0, abs=1e-4)
    assert log["time"][1] == pytest.approx(2.0 + 1.5 / v_b1, abs=1e-4)
    assert log["impulse"] == pytest.approx([2.0 * v_b1, 4.0 * v_c2], rel=1e-4)
    assert log["rel_speed"] == pytest.approx([u, v_b1], rel=1e-4)  # normal approach speeds
    # after a kick dv at t_k the difference to the free run turns as dv cos(n (t - t_k)) (z'' = -n^2 z)
    n = np.sqrt(MU / 7000e3**3)
    c1, c2 = (np.cos(n * (40.0 - t)) for t in (2.0, 2.0 + 1.5 / v_b1))
    dv = (sim.state()["v"] - free.state()["v"]) @ z
    # (c's pull towards b over 4.25 s, n^2 x 2.5 m x 4.25 s = 1.2e-5 m/s, makes the second impact that much
    # faster than the closed form's: the tolerance)
    assert dv == pytest.approx([(v_a1 - u) * c1, v_b1 * c1 + (v_b2 - v_b1) * c2, v_c2 * c2], abs=3e-5)
    # no third impact: a and b move apart afterwards
    assert v_a1 < v_b2 < v_c2


def boxes(device, collisions, cascade=None):
    """Three pairs 2 km apart along the track, each a sphere hitting a face of a cube (spinning about
    the face normal) 0.4 m off its centre at the same time (t = 0.75 s), in one stretch: a batch of
    simultaneous collisions."""
    r0, v0, z = frame()
    t_hat = v0 / np.linalg.norm(v0)
    x = r0 / np.linalg.norm(r0)
    y = np.cross(z, x)
    q_box = matrix_to_quat(np.stack([x, y, z], axis=1))  # body z along the orbit normal
    sim = new_sim(device, collisions, attitude=True, cascade=cascade)
    for k in range(3):
        base = r0 + 2000.0 * k * t_hat
        sim.add(Body(f"ball{k}", 3.0 + k, shape=Sphere(0.5)), r=base - 2.5 * z + 0.4 * y, v=v0 + 2.0 * z)
        sim.add(Body(f"box{k}", 5.0, shape=Box(1.0, 1.0, 1.0)), r=base, v=v0, q=q_box,
                omega=(0.0, 0.0, 0.05 * (k + 1)))
    return sim


def totals(sim):
    st = sim.state()
    pop = sim.population
    m, inertia = pop.numpy("obj_mass"), pop.numpy("obj_inertia")
    act = st["active"]
    m, inertia = m[act], inertia[act]
    r, v, q, w = st["r"][act], st["v"][act], st["q"][act], st["omega"][act]
    spin = np.array([rotate(qi, ii * wi) for qi, ii, wi in zip(q, inertia, w)])
    momentum = (m[:, None] * v).sum(axis=0)
    angular = (m[:, None] * np.cross(r, v)).sum(axis=0) + spin.sum(axis=0)
    energy = (0.5 * m * (v * v).sum(axis=1) - MU * m / np.linalg.norm(r, axis=1)).sum() \
        + 0.5 * (inertia * w * w).sum()
    return m.sum(), momentum, angular, energy


def test_a_batch_of_simultaneous_collisions_conserves_mass_momentum_angular_momentum_and_energy(device):
    config = CollisionConfig(interval=5.0)
    sim = boxes(device, config)
    free = boxes(device, None)
    before = totals(sim)
    sim.run(5.0, rtol=1e-13, atol=1e-10)
    free.run(5.0, rtol=1e-13, atol=1e-10)
    log = sim.collision_log
    assert sim.collision_count == 3 and np.allclose(log["time"], 0.75, atol=1e-6)
    with_, free_ = totals(sim), totals(free)
    assert with_[0] == before[0]  # mass
    # what the collisions moved between bodies (much larger than what must cancel)
    st, fr = sim.state(), free.state()
    m = sim.population.numpy("obj_mass")
    exchanged = np.abs(m[:, None] * (st["v"] - fr["v"])).sum()
    assert exchanged > 10.0
    # gravity changes the total momentum alike in both runs; the collisions add nothing
    assert np.linalg.norm(with_[1] - free_[1]) < 1e-6 * exchanged
    # central gravity keeps the orbital angular momentum about the Earth's centre: the total is conserved
    spin_change = np.abs(st["omega"] - fr["omega"]).max()
    assert spin_change > 0.1  # the off-centre impacts set the boxes tumbling
    assert np.linalg.norm(with_[2] - before[2]) < 1e-3
    assert np.linalg.norm(free_[2] - before[2]) < 1e-3
    # elastic impacts: kinetic + potential + spin energy conserved
    scale = np.abs((m[:, None] * st["v"] * (st["v"] - fr["v"])).sum(axis=1)).sum()  # [J] moved between bodies
    assert abs(with_[3] - before[3]) < 1e-7 * scale


def test_break_ups_in_a_batch_conserve_mass_and_momentum(device):
    config = CollisionConfig(interval=5.0)
    cascade = Cascade(lc_min=0.2, specific_energy=0.1)  # 2 m/s impacts become break-ups
    sim = boxes(device, config, cascade=cascade)
    free = boxes(device, None)
    before = totals(sim)
    sim.run(5.0, rtol=1e-12, atol=1e-9)
    free.run(5.0, rtol=1e-12, atol=1e-9)
    assert list(sim.events.log()["kind"]) == ["collision_breakup"] * 3
    after = totals(sim)
    assert after[0] == pytest.approx(before[0], rel=1e-13)
    assert np.linalg.norm(after[1] - totals(free)[1]) < 1e-6 * np.linalg.norm(after[1])


def test_an_undecided_time_of_impact_is_reported_not_taken_as_a_miss(device, monkeypatch):
    monkeypatch.setattr(response, "TOI_MAX_ITERATIONS", 1)
    monkeypatch.setattr(response, "RESUMES_OF_TOI", 0)
    sim, _ = chain(device, CollisionConfig(interval=10.0))
    with pytest.warns(response.TimeOfImpactWarning, match="undecided"):
        sim.run(10.0)
    assert sim.collider.undecided and sim.collider.undecided[0][1:3] == (0, 1)


def test_break_up_rel_speed_is_the_normal_approach_speed(device):
    # an oblique sphere impact: the log's rel_speed is the approach speed along the normal, not |v_a - v_b|
    r0, v0, z = frame()
    y = np.cross(z, r0 / np.linalg.norm(r0))
    sim = new_sim(device, CollisionConfig(interval=10.0), cascade=Cascade(lc_min=0.2, specific_energy=0.1))
    sim.add(Body("a", 2.0, shape=Sphere(0.5)), r=r0 - 3.0 * z + 0.6 * y, v=v0 + 2.0 * z)
    sim.add(Body("b", 2.0, shape=Sphere(0.5)), r=r0, v=v0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", response.TimeOfImpactWarning)
        sim.run(5.0, rtol=1e-12, atol=1e-9)
    log = sim.collision_log
    assert sim.collision_count == 1 and list(sim.events.log()["kind"]) == ["collision_breakup"]
    normal = log["normal"][0]
    cos = np.sqrt(1.0 - 0.6**2)  # centres 1 m apart at contact, 0.6 m sideways
    assert abs(normal @ z) == pytest.approx(cos, rel=1e-4)
    assert log["rel_speed"][0] == pytest.approx(2.0 * cos, rel=1e-4)


@pytest.mark.parametrize("cell_lists", [True, False], ids=["cells", "hash_grid"])
def test_grid_partners_of_new_paths_match_all_pairs(device, cell_lists):
    """``Screener.partners`` (the re-screen's broad phase: new paths of a few objects queried against
    the stretch's cell lists, or its hash grid) finds exactly the objects the all-pairs broad phase
    pairs them with."""
    wp = init_warp()
    rng = np.random.default_rng(7)
    n, m, h = 3000, 4, 10.0
    r0 = np.array([7.0e6, 0.0, 0.0]) + rng.uniform(-5e3, 5e3, (n, 3))
    v = rng.uniform(-100.0, 100.0, (n, 3))
    t = h * np.arange(m + 1)
    path = lambda r_, v_: (r_[:, None] + v_[:, None] * t[None, :, None], np.repeat(v_[:, None], m + 1, 1))  # noqa: E731
    r, vv = path(r0, v)
    zero = np.zeros_like(r)
    rad, act = rng.uniform(20.0, 100.0, n), np.ones(n, np.int32)
    cfg = CollisionConfig(interval=h, margin=10.0)
    grid = Screener(cfg, device)
    grid.cell_lists = cell_lists
    grid.screen(t, r, vv, zero, rad, act, n)
    assert ("cells" in grid._ctx) == cell_lists  # the path under test
    ids = np.sort(rng.choice(n, 8, replace=False))
    v_new = v[ids] + rng.uniform(-300.0, 300.0, (ids.size, 3))
    r_new, vv_new = path(r0[ids], v_new)
    # the reference: all pairs on the population with the new paths in place
    r_all, vv_all = r.copy(), vv.copy()
    r_all[ids], vv_all[ids] = r_new, vv_new
    ref = Screener(cfg, device)
    ref.screen(t, r_all, vv_all, zero, rad, act, n, method="all_pairs")
    cand = ref.candidates()
    mine_a, mine_b = np.isin(cand[:, 1], ids), np.isin(cand[:, 2], ids)
    expected = set(cand[mine_a & ~mine_b, 2].tolist()) | set(cand[mine_b & ~mine_a, 1].tolist())
    assert len(expected) > 20
    dev = wp.get_device(device)
    vec = lambda x: wp.array(np.ascontiguousarray(x), dtype=wp.vec3d, device=dev)  # noqa: E731
    skip = np.zeros(n, np.int32)
    skip[ids] = 1
    found = grid.partners(t, vec(r_new), vec(vv_new), vec(np.zeros_like(r_new)), ids, 0,
                          wp.array(skip, dtype=wp.int32, device=dev), wp.array(rad, dtype=wp.float64, device=dev))
    assert set(found.tolist()) == expected
    # from inside interval 1 on (the rest of a cut interval): a subset of the whole-span partners
    later = grid.partners(t[1:], vec(r_new[:, 1:]), vec(vv_new[:, 1:]), vec(np.zeros_like(r_new[:, 1:])), ids, 1,
                          wp.array(skip, dtype=wp.int32, device=dev), wp.array(rad, dtype=wp.float64, device=dev))
    late = set(cand[(cand[:, 0] >= 1) & mine_a & ~mine_b, 2].tolist()) | set(
        cand[(cand[:, 0] >= 1) & mine_b & ~mine_a, 1].tolist())
    assert set(later.tolist()) == late


def test_fragments_of_a_break_up_hit_a_third_body_in_the_same_stretch(device):
    """A catastrophic impact 15 m from a large sphere: the fragments flying towards it hit its surface
    within the stretch (found by the re-screen of the fragments from their birth)."""
    kepler = pytest.importorskip("avid_warp.dynamics.kepler")
    r0, v0, z = frame()
    y = np.cross(z, r0 / np.linalg.norm(r0))
    sim = new_sim(device, CollisionConfig(interval=5.0), cascade=Cascade(lc_min=0.2))
    sim.add(Body("a", 50.0, shape=Sphere(0.5)), r=r0 - 3.0 * y, v=v0 + 2000.0 * y)
    sim.add(Body("b", 400.0, shape=Sphere(1.0)), r=r0, v=v0)
    r_wall = r0 + 16.0 * z
    sim.add(Body("wall", 1e6, shape=Sphere(10.0)), r=r_wall, v=v0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", response.TimeOfImpactWarning)
        sim.run(10.0, rtol=1e-12, atol=1e-9)
    log = sim.collision_log
    assert int(log["id_a"][0]) == 0 and int(log["id_b"][0]) == 1  # the break-up first
    t_break = log["time"][0]
    hits = (log["id_b"] == 2) & (log["id_a"] >= 3) | (log["id_a"] == 2) & (log["id_b"] >= 3)
    assert hits.sum() >= 3
    assert np.all(log["time"][hits] > t_break) and np.all(log["time"][hits] < 10.0)
    for t, p in zip(log["time"][hits], log["point"][hits]):
        centre, _ = kepler.propagate(r_wall, v0, t, mu=MU)  # the wall barely moves under 1e6 kg
        assert np.linalg.norm(p - centre) == pytest.approx(10.0, abs=3e-3)  # on its surface (a missed hit: > 0.1 m)
    pop = sim.population
    active = pop.numpy("obj_active").astype(bool)
    assert pop.numpy("obj_mass")[active].sum() == pytest.approx(450.0 + 1e6, rel=1e-13)


def test_a_broken_up_body_has_no_later_collision(device):
    """a breaks up on b; its old path would go on to hit c later in the same stretch: that impact is
    dropped (c may still be hit by fragments)."""
    r0, v0, z = frame()
    sim = new_sim(device, CollisionConfig(interval=5.0), cascade=Cascade(lc_min=0.2))
    sim.add(Body("a", 50.0, shape=Sphere(0.5)), r=r0 - 3.0 * z, v=v0 + 1000.0 * z)
    sim.add(Body("b", 400.0, shape=Sphere(1.0)), r=r0, v=v0)
    sim.add(Body("c", 400.0, shape=Sphere(1.0)), r=r0 + 5.0 * z, v=v0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", response.TimeOfImpactWarning)
        sim.run(5.0, rtol=1e-12, atol=1e-9)
    log = sim.collision_log
    assert (int(log["id_a"][0]), int(log["id_b"][0])) == (0, 1)
    assert not np.any((log["id_a"][1:] <= 1) | (log["id_b"][1:] <= 1))  # neither parent collides again
    assert sim.population.numpy("obj_active")[:2].sum() == 0
