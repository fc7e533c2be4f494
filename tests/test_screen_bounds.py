"""Bounds the screening relies on (kernels/approach.py, kernels/broadphase.py, collision/parts.py).

* ``hull_clearance`` (the pre-test of ``screen_pairs``) never exceeds the smallest distance of the
  relative path (dense sampling of the exact polynomial) and equals the closed-form miss distance of
  linear relative motion;
* swept spheres computed object by object (the CPU order) equal those computed interval by interval
  (the CUDA order) bit for bit;
* the population statistics and the screen are the same on one and on two CPU threads.
"""

import numpy as np
import warp as wp

from avid_warp.collision.screen import CollisionConfig, Screener, brute_force_screen
from avid_warp.device import init_warp
from avid_warp.kernels import broadphase

from test_broadphase import assert_same_records, cubic_population

init_warp()
DEV = "cpu"


def clearance(times, r, v, a, pairs):
    """hull_clearance [m] of each (interval, a, b) in ``pairs`` via the diagnostic kernel."""
    arr = [wp.array(x, dtype=wp.vec3d, device=DEV) for x in (r, v, a)]
    cols = [wp.array(np.ascontiguousarray(pairs[:, k]), dtype=wp.int32, device=DEV) for k in (1, 2, 0)]
    out = wp.empty(len(pairs), dtype=wp.float64, device=DEV)
    wp.launch(broadphase.pair_clearance, dim=len(pairs), inputs=[wp.array(times, dtype=wp.float64, device=DEV),
                                                                *arr, *cols, out], device=DEV)
    return out.numpy()


def relative_min_distance(times, r, v, a, j, ia, ib, samples=20001):
    """Smallest |p_b(s) - p_a(s)| [m] on interval j from the quintic Hermite interpolant (NumPy)."""
    h = times[j + 1] - times[j]
    s = np.linspace(0.0, 1.0, samples)[:, None]
    d = [x[ib, k] - x[ia, k] for k in (j, j + 1) for x in (r, v, a)]
    p0, v0, a0, p1, v1, a1 = d
    h0 = 1 - 10 * s**3 + 15 * s**4 - 6 * s**5
    h1 = s - 6 * s**3 + 8 * s**4 - 3 * s**5
    h2 = 0.5 * s**2 - 1.5 * s**3 + 1.5 * s**4 - 0.5 * s**5
    h4 = -4 * s**3 + 7 * s**4 - 3 * s**5
    h5 = 0.5 * s**3 - s**4 + 0.5 * s**5
    p = h0 * p0 + (1 - h0) * p1 + (h1 * v0 + h4 * v1) * h + (h2 * a0 + h5 * a1) * h * h
    return np.linalg.norm(p, axis=1).min()


def test_hull_clearance_bounds_curved_paths_from_below():
    times, r, v, a, _, _, _ = cubic_population(60, 3, 20.0, seed=3, box=40e3, acc=30.0, jerk=3.0)
    ia, ib = np.triu_indices(60, 1)
    pairs = np.stack([np.repeat(np.arange(3), ia.size), np.tile(ia, 3), np.tile(ib, 3)], axis=1)
    got = clearance(times, r, v, a, pairs)
    true = np.array([relative_min_distance(times, r, v, a, j, p, q, 2001) for j, p, q in pairs])
    assert np.all(got <= true + 1e-9)
    # and it is useful: on these km-scale relative paths it is within 5 km of the truth for most pairs
    assert np.mean(true - got < 5e3) > 0.5


def test_hull_clearance_is_the_miss_distance_of_linear_motion():
    rng = np.random.default_rng(7)
    n, h = 40, 60.0
    r0 = np.array([7.0e6, 0.0, 0.0]) + rng.uniform(-3e5, 3e5, (n, 3))
    v0 = rng.normal(0.0, 5e3, (n, 3))
    times = np.array([0.0, h])
    r = np.stack([r0, r0 + h * v0], axis=1)
    v = np.stack([v0, v0], axis=1)
    a = np.zeros_like(r)
    ia, ib = np.triu_indices(n, 1)
    pairs = np.stack([np.zeros_like(ia), ia, ib], axis=1)
    got = clearance(times, r, v, a, pairs)
    dp, dv = r0[ib] - r0[ia], v0[ib] - v0[ia]
    tau = np.clip(-np.sum(dp * dv, axis=1) / np.sum(dv * dv, axis=1), 0.0, h)  # closed form, t in [0, h]
    miss = np.linalg.norm(dp + tau[:, None] * dv, axis=1)
    np.testing.assert_allclose(got, miss, rtol=0, atol=5e-6)  # (lowered by 1e-12 of the path size, ~2e6 m)
    assert np.all(got <= miss)


def test_swept_spheres_object_order_equals_interval_order():
    times, r, v, a, _, active, _ = cubic_population(300, 5, 30.0, seed=11)
    n, m = 300, 5
    arr = [wp.array(x, dtype=wp.vec3d, device=DEV) for x in (r, v, a)]
    t_d = wp.array(times, dtype=wp.float64, device=DEV)
    act = wp.array(active, dtype=wp.int32, device=DEV)
    ref = wp.array(np.ascontiguousarray(r.mean(axis=0)[:m, None].repeat(6, axis=1)), dtype=wp.vec3d, device=DEV)
    outs = []
    for by_object in (0, 1):
        o = [wp.zeros(n * m, dtype=t, device=DEV) for t in (wp.vec3d, wp.float64, wp.vec2d, wp.vec3d, wp.float64,
                                                             wp.int32)]
        wp.launch(broadphase.swept_spheres, dim=n * m, inputs=[t_d, *arr, act, ref, n, 0, n, m, by_object, 0.25, *o],
                  device=DEV)
        outs.append([x.numpy() for x in o])
    for x, y in zip(*outs):
        np.testing.assert_array_equal(x, y)


def test_screen_on_one_and_two_threads_matches_all_pairs():
    # enough points for two thread parts (>= 2 x 4096), with impacts and near misses
    n, m = 1400, 6
    times, r, v, a, rad, active, _ = cubic_population(n, m, 10.0, seed=5, box=50e3, rmin=20.0, rmax=120.0)
    cfg = CollisionConfig(interval=10.0, margin=1.0, mode="conjunction", conjunction_threshold=400.0)
    ref = brute_force_screen(times, r, v, a, rad, active, n, config=cfg)
    assert ref.size > 50 and ref["impact"].sum() > 5
    stats = []
    for threads in (1, 2):
        scr = Screener(cfg, DEV)
        scr.threads = threads
        assert len(scr._parts(n * m)) == threads
        assert_same_records(scr.screen(times, r, v, a, rad, active, n), ref)
        stats.append(scr._population_stats(*(scr._buffers[k] for k in ("centre", "hull", "radial")),
                                           wp.array(rad, dtype=wp.float64, device=DEV), n, n * m))
    for key in stats[0]:
        np.testing.assert_array_equal(stats[0][key], stats[1][key])


def test_slow_relative_motion_closed_form_impact_and_minimum():
    """Co-moving pairs (relative speeds of m/s over a 60 s interval: g = dp . dp' keeps its sign in most
    coarse bins, whose fine samples are skipped): impact time and closest approach of linear relative
    motion against the closed forms."""
    h, n_pairs = 60.0, 30
    rng = np.random.default_rng(21)
    base_r = np.array([7.0e6, 0.0, 0.0])
    base_v = np.array([0.0, 7.5e3, 0.0])
    speed = rng.uniform(1.0, 5.0, n_pairs)
    t_min = rng.uniform(10.0, 57.0, n_pairs)  # time of the closest approach (impacts after t = 6 s)
    miss = rng.uniform(0.0, 8.0, n_pairs)  # [m], about half of the pairs touch (contact 1 + 2 + 1 = 4 m)
    r0, v0 = [], []
    for k in range(n_pairs):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        w = np.cross(u, rng.normal(size=3))
        w /= np.linalg.norm(w)
        a_pos = base_r + np.array([0.0, 0.0, 3e4 * k])  # pairs 30 km apart
        r0 += [a_pos, a_pos + miss[k] * w - speed[k] * t_min[k] * u]
        v0 += [base_v, base_v + speed[k] * u]
    r0, v0 = np.array(r0), np.array(v0)
    times = np.array([0.0, h])
    r = np.stack([r0, r0 + h * v0], axis=1)
    v = np.stack([v0, v0], axis=1)
    a = np.zeros_like(r)
    rad = np.tile([1.0, 2.0], n_pairs)
    cfg = CollisionConfig(interval=h, margin=1.0, mode="conjunction", conjunction_threshold=50.0, edges=True)
    rec = Screener(cfg, DEV).screen(times, r, v, a, rad, np.ones(2 * n_pairs, np.int32), 2 * n_pairs)
    assert sorted(rec["id_a"].tolist()) == list(range(0, 2 * n_pairs, 2))
    k = rec["id_a"] // 2
    np.testing.assert_allclose(rec["tca"], t_min[k], rtol=0, atol=1e-6)
    np.testing.assert_allclose(rec["miss"], miss[k], rtol=0, atol=1e-6)
    touch = miss[k] < 4.0
    np.testing.assert_array_equal(rec["impact"], touch)
    t_hit = t_min[k] - np.sqrt(np.maximum(16.0 - miss[k] ** 2, 0.0)) / speed[k]
    np.testing.assert_allclose(rec["toi"][touch], t_hit[touch], rtol=0, atol=1e-6)
