"""propagate_until with collision screening: one outcome per collision stretch with impacts (close
approaches in mode "conjunction"), run() unchanged bit for bit, and Simulation.conjunction_rows.

Three head-on pairs of 1 kg spheres (radius 0.5 m) 2 km apart along the track of a circular 7000 km
orbit, moving along the orbit normal: in each pair the first sphere starts d metres below the second
(at rest on the reference orbit) at 1 m/s towards it. Along the orbit normal the relative motion is
decoupled (Clohessy-Wiltshire: z'' = -n^2 z), so z_a(t) = -d cos(n t) + sin(n t) / n: contact (gap 1 m)
where d cos(n t) - sin(n t) / n = 1, closest approach of the centres at tan(n t) = d n, relative speed
there sqrt(1 + (d n)^2). Pairs with d = 3 m hit at t ~ 2 s, the pair with d = 30 m at t ~ 29 s: with a
1 s interval and 16 samples the stretches are [0, 16], [16, 32], [32, 48], [48, 60] s. A scheduled
event between the stretches and a break-up cascade (objects spawned inside a stretch) check that a loop
over propagate_until ends where run() ends, bit for bit.
"""

import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.collision import response
from avid_warp.collision.conjunctions import CONJUNCTION_DTYPE
from avid_warp.collision.screen import CollisionConfig
from avid_warp.collision.step import Cascade
from avid_warp.dynamics.integrators import make_integrator

from helpers import MU, elements_to_state

TOL = {"rtol": 1e-12, "atol": 1e-9}
N_MEAN = np.sqrt(MU / 7000e3**3)
PAIRS = ((0.0, 3.0), (2000.0, 30.0), (4000.0, 3.0))  # (along-track offset [m], start distance d [m])


def head_on(device, mode="collide"):
    r0, v0 = elements_to_state(7000e3, 0.0, 0.9, 0.3, 0.0, 0.0)
    z = np.cross(r0, v0)
    z /= np.linalg.norm(z)
    along = v0 / np.linalg.norm(v0)
    threshold = 5.0 if mode == "conjunction" else None
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device,
                     collisions=CollisionConfig(interval=1.0, mode=mode, conjunction_threshold=threshold))
    for k, (offset, d) in enumerate(PAIRS):
        sim.add(Body(f"a{k}", 1.0, shape=Sphere(0.5)), r=r0 + offset * along - d * z, v=v0 + z)
        sim.add(Body(f"b{k}", 1.0, shape=Sphere(0.5)), r=r0 + offset * along, v=v0)
    return sim


def contact_time(d):
    return brentq(lambda t: d * np.cos(N_MEAN * t) - np.sin(N_MEAN * t) / N_MEAN - 1.0, 0.0, d)


def closest_time(d):
    return np.arctan(d * N_MEAN) / N_MEAN


def loop(sim, t_end):
    """A user loop: every outcome with the simulation time it returned at."""
    seen = []
    while (outcome := sim.propagate_until(t_end, **TOL)).kind != "time_limit":
        seen.append((outcome, sim.t))
    assert sim.t == t_end
    return seen


def test_a_user_loop_sees_the_collisions_one_stretch_at_a_time(device):
    sim = head_on(device)
    seen = loop(sim, 60.0)
    assert [(o.kind, t) for o, t in seen] == [("collision", 16.0), ("collision", 32.0)]
    (first, _), (second, _) = seen
    # first stretch: both d = 3 m pairs, (0, 1) and (4, 5), at the closed-form contact time; they touch at
    # the same instant, so their order is the round-off of their times (on CUDA (4, 5) came first)
    pairs = list(zip(first.detail["id_a"].tolist(), first.detail["id_b"].tolist()))
    assert sorted(pairs) == [(0, 1), (4, 5)]
    assert first.ids.tolist() == [i for pair in pairs for i in pair]  # the pairs in log order, flattened
    assert first.t == pytest.approx(contact_time(3.0), abs=1e-5)
    assert first.detail["time"] == pytest.approx([contact_time(3.0)] * 2, abs=1e-5)
    # equal masses, elastic: the impulse is the approach speed (the CW pull adds n^2 d t ~ 7e-6 m/s)
    assert first.detail["impulse"] == pytest.approx([1.0, 1.0], abs=2e-5)
    # second stretch: only the d = 30 m pair
    assert second.ids.tolist() == [2, 3]
    assert second.t == pytest.approx(contact_time(30.0), abs=1e-4)
    # approach speed z_a' = d n sin(n t) + cos(n t) at contact
    assert second.detail["rel_speed"] == pytest.approx([30.0 * N_MEAN * np.sin(N_MEAN * second.t)
                                                        + np.cos(N_MEAN * second.t)], rel=1e-5)
    # the stretches' rows are the whole log, in order
    log = sim.collision_log
    for key in ("time", "id_a", "id_b", "impulse"):
        np.testing.assert_array_equal(np.concatenate([first.detail[key], second.detail[key]]), log[key])


def _same_state(a, b):
    sa, sb = a.state(), b.state()
    for key in ("r", "v", "q", "omega", "active"):
        np.testing.assert_array_equal(sa[key], sb[key])
    assert a.t == b.t


def test_run_is_bit_identical_to_the_uninterrupted_collision_stepper(device):
    # run() loops over propagate_until, which now stops after each stretch with impacts; the stepper's
    # advance over a whole span without stopping is the path run() took before: same stretches, same bits
    integ = make_integrator("dop853", **TOL)
    for record_every, spans in ((None, [(0.0, 60.0)]), (20.0, [(0.0, 20.0), (20.0, 40.0), (40.0, 60.0)])):
        ran = head_on(device)
        ran.run(60.0, record_every=record_every, **TOL)
        ref = head_on(device)
        for t_a, t_b in spans:
            ref.collider.advance(integ, t_a, t_b)
        _same_state(ran, ref)
        assert ran.collision_count == ref.collision_count == 3
        for key, col in ran.collision_log.items():
            np.testing.assert_array_equal(col, ref.collision_log[key])


def test_the_user_loop_ends_where_run_ends_bit_for_bit(device):
    ran = head_on(device)
    ran.run(60.0, **TOL)
    looped = head_on(device)
    loop(looped, 60.0)
    _same_state(ran, looped)
    for key, col in ran.collision_log.items():
        np.testing.assert_array_equal(col, looped.collision_log[key])


def test_conjunction_outcomes_per_stretch_carry_their_rtn_rows(device):
    sim = head_on(device, "conjunction")
    seen = loop(sim, 60.0)
    # pair 0-1 and 4-5 close in [0, 16] s, pair 2-3 in [16, 32] s; no response: they pass through
    assert [(o.kind, t) for o, t in seen] == [("conjunction", 16.0), ("conjunction", 32.0)]
    rows = sim.conjunction_rows
    assert rows.dtype == CONJUNCTION_DTYPE
    np.testing.assert_array_equal(np.concatenate([o.detail["rows"] for o, _ in seen]), rows)
    assert sim.collision_count == 0
    for (outcome, t_end), d, pairs in zip(seen, (3.0, 30.0), ({(0, 1), (4, 5)}, {(2, 3)})):
        stretch = outcome.detail["rows"]
        assert {(int(a), int(b)) for a, b in zip(stretch["id_a"], stretch["id_b"])} == pairs
        assert set(outcome.ids.tolist()) == {i for p in pairs for i in p}
        assert np.all((stretch["time"] >= t_end - 16.0) & (stretch["time"] <= t_end))
        closest = stretch[~stretch["impact"]]  # the closest-approach rows (impact rows: the first touch)
        assert len(closest) == len(pairs)
        assert closest["time"] == pytest.approx(closest_time(d), abs=1e-4)
        assert np.all(closest["miss"] < 1e-6)  # through the centre
        # b relative to a moves along -N (a's orbit normal) at sqrt(1 + (d n)^2); RTN components in m/s
        speed = np.sqrt(1.0 + (d * N_MEAN) ** 2)
        assert closest["v_rtn"][:, 2] == pytest.approx(-speed, rel=1e-6)
        # a's T axis is along v_a = v_b + w (w = v_a - v_b, normal to v_b): T . (v_b - v_a) = -|w|^2 / |v_a|
        assert closest["v_rtn"][:, 1] == pytest.approx(-speed**2 / np.sqrt(MU / 7000e3), rel=1e-3)
        assert np.abs(closest["v_rtn"][:, 0]).max() < 1e-6
        assert closest["rel_speed"] == pytest.approx(speed, rel=1e-6)


def test_conjunction_rows_is_an_empty_table_without_conjunctions(device):
    r0, v0 = elements_to_state(7000e3, 0.0, 0.9, 0.3, 0.0, 0.0)
    plain = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device)
    plain.add(Body("s", 1.0, shape=Sphere(0.5)), r=r0, v=v0)
    collide = head_on(device)
    collide.run(20.0, **TOL)
    for sim in (plain, collide):
        rows = sim.conjunction_rows
        assert rows.dtype == CONJUNCTION_DTYPE and rows.shape == (0,)


def test_a_scheduled_event_between_collision_stretches_splits_the_stretches_as_run_does(device):
    # an event at 24 s ends a span: stretches [0, 16] (hits), [16, 24], then [24, 40] (the d = 30 m hit)
    sims = []
    for _ in range(2):
        sim = head_on(device)
        sim.events.schedule(24.0, "mass_change", [5], mass=2.0)
        sims.append(sim)
    looped, ran = sims
    seen = loop(looped, 60.0)
    assert [(o.kind, t) for o, t in seen] == [("collision", 16.0), ("event", 24.0), ("collision", 40.0)]
    assert seen[1][0].ids.tolist() == [5]
    assert seen[2][0].t == pytest.approx(contact_time(30.0), abs=1e-4)
    ran.run(60.0, **TOL)
    _same_state(ran, looped)
    np.testing.assert_array_equal(ran.collision_log["time"], looped.collision_log["time"])


def cascade_sim(device):
    """A 50 kg sphere breaks up on a 400 kg one at 2 km/s (t ~ 0.75 ms); fragments hit a wall 16 m off."""
    r0, v0 = elements_to_state(7000e3, 0.0, 0.9, 0.3, 0.0, 0.0)
    z = np.cross(r0, v0)
    z /= np.linalg.norm(z)
    y = np.cross(z, r0 / np.linalg.norm(r0))
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, collisions=CollisionConfig(interval=0.25),
                     cascade=Cascade(lc_min=0.2))
    sim.add(Body("a", 50.0, shape=Sphere(0.5)), r=r0 - 3.0 * y, v=v0 + 2000.0 * y)
    sim.add(Body("b", 400.0, shape=Sphere(1.0)), r=r0, v=v0)
    sim.add(Body("wall", 1e6, shape=Sphere(10.0)), r=r0 + 16.0 * z, v=v0)
    return sim


def test_a_loop_over_a_break_up_cascade_matches_run_bit_for_bit(device):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", response.TimeOfImpactWarning)
        ran = cascade_sim(device)
        ran.run(8.0, **TOL)
        looped = cascade_sim(device)
        seen = loop(looped, 8.0)
    # every impact (the break-up and the fragments on the wall) falls in the first 4 s stretch
    assert [(o.kind, t) for o, t in seen] == [("collision", 4.0)]
    assert ran.population.obj_count == looped.population.obj_count > 3  # fragments spawned
    _same_state(ran, looped)
    log = looped.collision_log
    assert len(log["time"]) > 1 and (log["id_a"][0], log["id_b"][0]) == (0, 1)
    np.testing.assert_array_equal(seen[0][0].detail["time"], log["time"])
    np.testing.assert_array_equal(seen[0][0].ids, np.stack([log["id_a"], log["id_b"]], 1).ravel())
    np.testing.assert_array_equal(ran.collision_log["time"], log["time"])
