"""Swept broad phase + continuous closest approach (avid_warp.collision.screen, kernels/broadphase.py).

References: an all-pairs NumPy screen with exact polynomial roots (``brute_force_screen``), closed
forms of linear relative motion, and real orbits from ``Simulation.advance_dense`` whose collision
point is constructed by integrating two states that meet back in time.
"""

import numpy as np
import pytest

from avid_warp.collision.screen import (RECORD_DTYPE, CollisionConfig, CollisionLog, Screener, brute_force_screen,
                                  screen)

R_CENTRE = np.array([7.0e6, 0.0, 0.0])  # populations sit 7,000 km from the origin, like LEO


def cubic_population(n, m, h, seed, *, box=25e3, vmax=7.5e3, acc=10.0, jerk=1.0, rmin=50.0, rmax=300.0,
                     centre=R_CENTRE, boomerangs=0):
    """Objects on cubic paths (exact under quintic Hermite interpolation) in a box at 7e6 m.

    Speeds up to ``vmax`` in random directions: relative speeds up to 2 vmax = 15 km/s. With
    ``boomerangs`` = k, objects 2i + 1 (i < k) leave a point 2 km from object 2i (at rest), hit it at
    h / 2 and come back to 1 km from their start at h: overlap at neither end and a short chord, so only an
    enclosure of the curved path finds them. Returns (times, r, v, a (n, m + 1, 3), radius (n,),
    active (n,), path(t) -> (n, 3)).
    """
    rng = np.random.default_rng(seed)
    r0 = centre + rng.uniform(-box / 2, box / 2, (n, 3))
    v0 = rng.normal(size=(n, 3))
    v0 *= (rng.uniform(0.0, vmax, n) / np.linalg.norm(v0, axis=1))[:, None]
    a0 = rng.normal(0.0, acc, (n, 3))
    j0 = rng.normal(0.0, jerk, (n, 3))
    for i in range(boomerangs):  # r = r_hit + far u^2 + side h u / 2, u = 2 t / h - 1, side _|_ far
        far, side = np.linalg.qr(rng.normal(size=(3, 2)))[0].T * np.array([[2e3], [1e3]])
        v0[2 * i] = a0[2 * i] = j0[2 * i] = 0.0
        r0[2 * i + 1] = r0[2 * i] + far - 0.5 * h * side
        v0[2 * i + 1], a0[2 * i + 1], j0[2 * i + 1] = side - 4.0 * far / h, 8.0 * far / h**2, 0.0
    t = np.arange(m + 1) * h
    tt = t[None, :, None]
    r = r0[:, None] + v0[:, None] * tt + 0.5 * a0[:, None] * tt**2 + j0[:, None] * tt**3 / 6.0
    v = v0[:, None] + a0[:, None] * tt + 0.5 * j0[:, None] * tt**2
    a = a0[:, None] + j0[:, None] * tt
    path = lambda s: r0 + v0 * s + 0.5 * a0 * s**2 + j0 * s**3 / 6.0  # noqa: E731
    return t, r, v, a, rng.uniform(rmin, rmax, n), np.ones(n, np.int32), path


def keys(rec):
    return list(zip(rec["interval_index"].tolist(), rec["id_a"].tolist(), rec["id_b"].tolist()))


def assert_same_records(rec, ref, t_tol=1e-9, d_tol=1e-6):
    assert sorted(keys(rec)) == sorted(keys(ref))
    rec = rec[np.lexsort((rec["id_b"], rec["id_a"], rec["interval_index"]))]
    ref = ref[np.lexsort((ref["id_b"], ref["id_a"], ref["interval_index"]))]
    for name in ("impact", "local_min", "start_overlap"):
        np.testing.assert_array_equal(rec[name], ref[name])
    np.testing.assert_allclose(rec["time"], ref["time"], rtol=0, atol=t_tol)
    np.testing.assert_allclose(rec["tca"], ref["tca"], rtol=0, atol=1e-6)  # flat minimum: sqrt(eps) in time
    np.testing.assert_allclose(rec["miss"], ref["miss"], rtol=0, atol=d_tol)
    np.testing.assert_allclose(rec["r_rel"], ref["r_rel"], rtol=0, atol=d_tol)
    np.testing.assert_allclose(rec["v_rel"], ref["v_rel"], rtol=1e-9, atol=1e-6)


def sphere_overlaps(centre, radius, reach, radial=None, rad=None):
    """All-pairs (interval, a, b) whose enclosing spheres are within ``reach`` (NumPy reference); with
    ``radial`` (m, N, 2) and the object radii ``rad``, also their radial ranges within
    rad_a + rad_b + reach (the broad phase's second necessary condition)."""
    out = []
    for j in range(centre.shape[0]):
        ok = radius[j] >= 0
        d = np.linalg.norm(centre[j][:, None] - centre[j][None], axis=-1)
        lim = radius[j][:, None] + radius[j][None] + reach
        near = d <= lim
        if radial is not None:
            lo, hi = radial[j][:, 0], radial[j][:, 1]
            gap = np.maximum(np.maximum(lo[None] - hi[:, None], lo[:, None] - hi[None]), 0.0)
            near &= gap <= rad[:, None] + rad[None] + reach
        a, b = np.nonzero(np.triu(near, 1) & ok[:, None] & ok[None])
        out += [(j, int(x), int(y)) for x, y in zip(a, b)]
    return out


def assert_radial_bounds_hold(radial, path, t, m, tol=1e-6):
    """Every sampled point of each interval's true path lies within the interval's radial range."""
    for j in range(m):
        for s in np.linspace(0.0, 1.0, 41):
            dist = np.linalg.norm(path(t[j] + s * (t[j + 1] - t[j])), axis=1)
            assert np.all(dist >= radial[j][:, 0] - tol) and np.all(dist <= radial[j][:, 1] + tol)


# -- configuration ----------------------------------------------------------------------------------
def test_config_validates_and_names_the_field():
    cfg = CollisionConfig(interval=10.0)
    assert cfg.margin == 1.0 and cfg.mode == "collide" and cfg.threshold == 0.0
    for kwargs, field in (({"interval": 0.0}, "interval"), ({"interval": 1.0, "margin": -1.0}, "margin"),
                          ({"interval": 1.0, "mode": "bounce"}, "mode"),
                          ({"interval": 1.0, "mode": "conjunction"}, "conjunction_threshold"),
                          ({"interval": 1.0, "candidate_capacity": 0}, "candidate_capacity"),
                          ({"interval": 1.0, "samples": 2.5}, "samples")):
        with pytest.raises((ValueError, TypeError), match=field):
            CollisionConfig(**kwargs)
    t, r, v, a, rad, act, _ = cubic_population(4, 2, 1.0, 0)
    with pytest.raises(ValueError, match="interval"):
        screen(t, r, v, a, rad, act, 4, config=CollisionConfig(interval=2.0), device="cpu")
    with pytest.raises(ValueError, match="count"):
        screen(t, r, v, a, rad, act, 5, config=CollisionConfig(interval=1.0), device="cpu")


# -- no missed collisions ---------------------------------------------------------------------------
@pytest.mark.parametrize("acc", [10.0, 3.0e4])
def test_no_missed_collisions_against_all_pairs(device, acc):
    """Crossing population at up to 15 km/s, most impacts passing through within one interval
    (overlap at neither end); acc = 3e4 m/s^2 bends paths by ~15 km per interval."""
    n = 500
    t, r, v, a, rad, act, path = cubic_population(n, 3, 1.0, seed=2, acc=acc, boomerangs=3)
    cfg = CollisionConfig(interval=1.0)
    scr = Screener(cfg, device)
    rec = scr.screen(t, r, v, a, rad, act, n)
    ref = brute_force_screen(t, r, v, a, rad, act, n, config=cfg)
    assert len(ref) >= 15 and np.all(rec["impact"])
    assert_same_records(rec, ref)
    assert {(0, 2 * i, 2 * i + 1) for i in range(3)} <= set(keys(rec))
    # most of them overlap at neither end of their interval: an end-point test would miss them
    j = rec["interval_index"]
    d0 = np.linalg.norm(r[rec["id_b"], j] - r[rec["id_a"], j], axis=1)
    d1 = np.linalg.norm(r[rec["id_b"], j + 1] - r[rec["id_a"], j + 1], axis=1)
    assert np.sum((d0 > rec["contact"]) & (d1 > rec["contact"])) >= 0.7 * len(rec)
    # no false impacts: at the reported time the true paths are at the contact distance, approaching
    for row in rec:
        dp = path(row["time"])[row["id_b"]] - path(row["time"])[row["id_a"]]
        assert abs(np.linalg.norm(dp) - row["contact"]) < 1e-6
        assert dp @ row["v_rel"] < 0.0
    assert np.all(rec["miss"] <= rec["contact"])
    # the enclosing spheres hold the whole path; the broad phase's candidates are exactly the
    # overlapping spheres (all-pairs check)
    centre, radius, radial = scr.swept_spheres(t, r, v, a, rad, act, n, radial=True)
    for j in range(3):
        for s in np.linspace(0.0, 1.0, 41):
            gap = np.linalg.norm(path(t[j] + s) - centre[j], axis=1) - (radius[j] - rad)
            assert np.max(gap) < 1e-6
    assert_radial_bounds_hold(radial, path, t, 3)
    assert np.all(radial[..., 1] - radial[..., 0] < radius[..., None][..., 0] * 2.0 + 1e-6)
    expected = sorted(sphere_overlaps(centre, radius, cfg.margin, radial, rad))
    assert scr.candidates().tolist() == [list(x) for x in expected]
    assert len(expected) < len(sphere_overlaps(centre, radius, cfg.margin))  # the radial test prunes


def test_conjunction_mode_matches_all_pairs(device):
    n = 400
    t, r, v, a, rad, act, _ = cubic_population(n, 2, 1.0, seed=3, rmin=1.0, rmax=5.0)
    cfg = CollisionConfig(interval=1.0, mode="conjunction", conjunction_threshold=800.0)
    rec = screen(t, r, v, a, rad, act, n, config=cfg, device=device)
    ref = brute_force_screen(t, r, v, a, rad, act, n, config=cfg)
    assert len(ref) >= 10 and np.all(rec["local_min"] | rec["impact"])
    assert_same_records(rec, ref)
    assert np.all(rec["miss"][~rec["impact"]] < 800.0)
    # the all-pairs Warp broad phase (benchmark reference) gives the same records
    assert_same_records(brute_force_screen(t, r, v, a, rad, act, n, config=cfg, method="warp", device=device), rec,
                        t_tol=0.0, d_tol=0.0)


def test_inactive_objects_are_ignored(device):
    n = 300
    t, r, v, a, rad, act, _ = cubic_population(n, 2, 1.0, seed=4, box=15e3)
    cfg = CollisionConfig(interval=1.0)
    full = screen(t, r, v, a, rad, act, n, config=cfg, device=device)
    assert len(full) >= 5
    act[full["id_a"][::2]] = 0
    rec = screen(t, r, v, a, rad, act, n, config=cfg, device=device)
    off = np.nonzero(act == 0)[0]
    assert not np.isin(rec["id_a"], off).any() and not np.isin(rec["id_b"], off).any()
    assert_same_records(rec, brute_force_screen(t, r, v, a, rad, act, n, config=cfg))


# -- curved paths of real orbits --------------------------------------------------------------------
def test_curved_orbits_caught_by_polynomial_enclosure(device):
    """Two LEO objects (circular, and e = 0.08 at 60 deg inclination, at true anomaly 90 deg so the
    relative velocity has a radial part and the relative path bends) meet at r_c at t_c = 150 s,
    inside a 120 s collision interval. The straight-line relative motion between the interval's
    ends misses by over ten contact distances; the screen finds the impact at t_c - contact / v_rel."""
    from avid_warp import Body, Simulation, Sphere
    from helpers import elements_to_state

    e = 0.08
    r_a, v_a = elements_to_state(7.0e6, 0.0, 0.0, 0.0, 0.0, 0.0)
    r_b, v_b = elements_to_state(7.0e6 / (1 - e * e), e, np.radians(60.0), 0.0, -np.pi / 2, np.pi / 2)
    assert np.linalg.norm(r_a - r_b) < 1e-6
    t_c, h, body = 150.0, 120.0, Body("sat", 10.0, shape=Sphere(2.0))
    back = Simulation("ECI", device=device, attitude=False)
    back.add_many(body, r=np.stack([r_a, r_b]), v=np.stack([v_a, v_b]))
    back.run(-t_c, rtol=1e-12, atol=1e-9)
    start = back.state()

    def dense(dt):
        sim = Simulation("ECI", device=device, attitude=False)
        sim.add_many(body, r=start["r"], v=start["v"])
        return sim, sim.advance_dense(360.0, dt, rtol=1e-12, atol=1e-9)

    sim, (times, dr, dv, da) = dense(h)
    pop = sim.population
    cfg = CollisionConfig(interval=h)
    scr = Screener(cfg, device)
    rec = scr.screen(times, dr, dv, da, pop.obj_bounding_radius, pop.obj_active, pop.obj_count)
    v_rel = np.linalg.norm(v_b - v_a)
    assert len(rec) == 1 and rec["impact"][0] and rec["interval_index"][0] == 1
    assert rec["contact"][0] == 5.0
    assert abs(rec["toi"][0] - (t_c - 5.0 / v_rel)) < 1e-4
    assert rec["miss"][0] < 0.5 and abs(rec["tca"][0] - t_c) < 1e-4
    assert abs(rec["rel_speed"][0] - v_rel) < 1e-3 * v_rel
    # the straight-line relative path between the interval's ends misses
    rr = dr.numpy()[:2]
    d0, d1 = rr[1, 1] - rr[0, 1], rr[1, 2] - rr[0, 2]
    s = np.clip(-d0 @ (d1 - d0) / ((d1 - d0) @ (d1 - d0)), 0.0, 1.0)
    assert np.linalg.norm(d0 + s * (d1 - d0)) > 10.0 * rec["contact"][0]
    # the enclosing spheres hold the true path (a 2 s dense output of the same orbits), the chord does not
    centre, radius = scr.swept_spheres(times, dr, dv, da, pop.obj_bounding_radius, pop.obj_active, pop.obj_count)
    _, (_, fine, _, _) = dense(2.0)
    fine = fine.numpy()[:2]
    for j in range(2):
        seg = fine[:, 60 * j:60 * (j + 1) + 1]
        inside = np.linalg.norm(seg - centre[j][:, None], axis=-1) - radius[j][:, None]
        assert np.max(inside) < 0.0
        sag = np.linalg.norm(seg[:, 30] - 0.5 * (seg[:, 0] + seg[:, -1]), axis=-1)
        assert np.all(sag > 1e3)  # km of bending per interval, radii of metres


# -- radial shells ------------------------------------------------------------------------------------
def test_radial_shells_with_eccentric_objects_match_all_pairs(device):
    """Real orbits in a 200 km thick shell plus eccentric objects crossing it near perigee (radial speeds
    of ~1.4 km/s: ranges wider than a shell, screened through the wide bin): the binned grid reports
    exactly the all-pairs records, and the plain sphere grid's, while visiting far fewer points."""
    from avid_warp import Body, GravityModel, Simulation, Sphere
    from avid_warp.frames import Earth
    from avid_warp.generators import elements_to_cartesian, leo_shell

    n = 1200
    r, v = leo_shell(n, seed=11, alt_min=700e3, alt_max=900e3, ecc_max=1e-3)
    k = 30
    rng = np.random.default_rng(12)
    re, ve = elements_to_cartesian(np.full(k, (6378137.0 + 800e3) / 0.8), np.full(k, 0.2),
                                   np.arccos(rng.uniform(-1, 1, k)), rng.uniform(0, 2 * np.pi, k),
                                   rng.uniform(0, 2 * np.pi, k), rng.uniform(0.2, 0.4, k))
    sim = Simulation("ECI", GravityModel.zonal(2), earth=Earth.non_rotating(), device=device, attitude=False)
    sim.add_many(Body("debris", 1.0, shape=Sphere(1.0)), r=np.vstack([r, re]), v=np.vstack([v, ve]))
    times, dr, dv, da = sim.advance_dense(60.0, 30.0)
    pop = sim.population
    args = (times, dr, dv, da, pop.obj_bounding_radius, pop.obj_active, pop.obj_count)
    cfg = CollisionConfig(interval=30.0, mode="conjunction", conjunction_threshold=40e3)
    binned = Screener(cfg, device)
    binned.cell_lists = True  # the cell lists on every device (CUDA's default is the hash grid, compared below)
    rec = binned.screen(*args)
    plain = Screener(cfg, device)
    plain.cell_lists = True
    plain.radial_bins = False
    assert plain.screen(*args).tobytes() == rec.tobytes()
    for sort in (False, True):  # queries in (group, cell) order or not: the same records
        ordered = Screener(cfg, device)
        ordered.sort_queries = sort
        assert ordered.screen(*args).tobytes() == rec.tobytes()
    assert len(rec) >= 5
    assert_same_records(rec, brute_force_screen(*args, config=cfg), t_tol=1e-6, d_tol=1e-6)
    assert binned.stats["radial_bins"] >= 4 and plain.stats["radial_bins"] == 1
    assert binned.stats["radial_bin_width"] >= 40e3  # shells at least one reach wide
    assert binned.stats["visits"] < plain.stats["visits"]
    # the grouped hash grid (the previous query structure): the same records; there the shells cut the
    # visits by more, as the grid's cells are coarser than the cell lists'
    hashed = {}
    for bins in (True, False):
        hashed[bins] = Screener(cfg, device)
        hashed[bins].cell_lists = False
        hashed[bins].radial_bins = bins
        assert hashed[bins].screen(*args).tobytes() == rec.tobytes()
        assert hashed[bins].stats["candidates"] == binned.stats["candidates"]
    assert hashed[True].stats["visits"] < hashed[False].stats["visits"] / 1.5
    assert binned.stats["visits"] < hashed[True].stats["visits"]
    # collide mode (reach of metres): candidates are exactly the all-pairs sphere + radial overlaps,
    # found with a fraction of the plain grid's visits
    hit = CollisionConfig(interval=30.0, margin=500.0)
    centre, radius, radial = Screener(hit, device).swept_spheres(*args, radial=True)
    expected = sorted(sphere_overlaps(centre, radius, hit.margin, radial, pop.numpy("obj_bounding_radius")[:n + k]))
    for cell_lists, cut in ((True, 1.5), (False, 3.0)):  # (the cell lists' finer cells do part of the shells' work)
        binned, plain = Screener(hit, device), Screener(hit, device)
        binned.cell_lists = plain.cell_lists = cell_lists
        plain.radial_bins = False
        binned.screen(*args)
        plain.screen(*args)
        assert binned.candidates().tolist() == [list(x) for x in expected] and len(expected) >= 1
        assert binned.stats["visits"] < plain.stats["visits"] / cut
    width = radial[..., 1] - radial[..., 0]
    assert np.all(width[:, n:] > binned.stats["radial_bin_width"])  # the eccentric ones are "wide"
    assert np.all(width[:, :n] < binned.stats["radial_bin_width"])


def test_radial_shells_with_a_reach_far_beyond_the_shell_widths(device):
    """Objects at rest (radial widths of ~1e-5 m) spread over 1 m radially, with conjunction thresholds
    up to 1e7 m: shells are at least one reach wide, so a query spans a handful of them, and every
    sphere-overlap pair within reach is still a candidate (a reach / width ratio past int32 once
    converted to a wrong shell index on the CPU)."""
    rng = np.random.default_rng(1)
    n, m = 200, 2
    r0 = np.zeros((n, 3))
    r0[:, 0] = 7.0e6 + rng.uniform(0.0, 1.0, n)
    r0[:, 1:] = rng.uniform(-10e3, 10e3, (n, 2))
    t = np.arange(m + 1) * 1.0
    r = np.repeat(r0[:, None], m + 1, axis=1)
    zero = np.zeros_like(r)
    rad, act = np.full(n, 1.0), np.ones(n, np.int32)
    for threshold in (1.0e3, 1.0e7):
        cfg = CollisionConfig(interval=1.0, mode="conjunction", conjunction_threshold=threshold)
        grid, ref = Screener(cfg, device), Screener(cfg, device)
        rec = grid.screen(t, r, zero, zero, rad, act, n)
        ref.screen(t, r, zero, zero, rad, act, n, method="all_pairs")
        assert grid.stats["radial_bin_width"] >= threshold and grid.stats["radial_bins"] <= 2
        assert grid.candidates().tolist() == ref.candidates().tolist()
        assert len(rec) == 0  # at rest: no minimum inside an interval
    assert len(grid.candidates()) == m * n * (n - 1) // 2  # 1e7 m: every pair is within reach


# -- positions at 7e6 m with tiny cells -------------------------------------------------------------
def test_local_origin_keeps_small_cells_correct(device):
    """Millimetre objects at 7e6 m: 1 mm-class cells would be cell index ~4e9 in a global grid (past
    int32, every point clamps into one cell and each query visits the whole population); relative to
    the local origin the grid stays sparse and its candidates equal the all-pairs sphere overlaps."""
    n = 400
    t, r, v, a, rad, act, _ = cubic_population(n, 2, 1.0, seed=6, box=0.01, vmax=2e-4, acc=2e-5, jerk=0.0,
                                               rmin=5e-5, rmax=2e-4, centre=np.full(3, 7.0e6 / np.sqrt(3.0)))
    cfg = CollisionConfig(interval=1.0, margin=0.0)
    local = Screener(cfg, device)
    local.cell_factor = 4.0  # millimetre cells (the default factor gives ~3 mm, index ~1.4e9: still in int32)
    rec = local.screen(t, r, v, a, rad, act, n)
    assert local.stats["cell"] < 1e-2 and np.max(np.abs(r)) / local.stats["cell"] > 2**31
    centre, radius, radial = local.swept_spheres(t, r, v, a, rad, act, n, radial=True)
    overlaps = sorted(sphere_overlaps(centre, radius, 0.0, radial, rad))
    assert len(overlaps) >= 10
    assert local.candidates().tolist() == [list(x) for x in overlaps]
    assert local.stats["visits"] < 20 * n * 2
    assert_same_records(rec, brute_force_screen(t, r, v, a, rad, act, n, config=cfg), t_tol=1e-7, d_tol=1e-9)
    naive = Screener(cfg, device, local_origin=False)
    naive.cell_factor = 4.0
    naive.radial_bins = False  # one radial shell: the grid alone decides what is visited
    naive.cell_lists = False  # the hash grid's global-origin form (the cell lists always take the local origin)
    naive.screen(t, r, v, a, rad, act, n)
    assert naive.stats["visits"] >= n * n * 2  # degenerate: everything in one cell
    assert naive.candidates().tolist() == local.candidates().tolist()  # (Warp clamps, so only slow here)


# -- buffers --------------------------------------------------------------------------------------------
def test_buffer_overflow_grows_and_retries(device):
    n = 300
    t, r, v, a, rad, act, _ = cubic_population(n, 2, 1.0, seed=7, box=15e3)
    big = Screener(CollisionConfig(interval=1.0), device)
    ref = big.screen(t, r, v, a, rad, act, n)
    tiny = Screener(CollisionConfig(interval=1.0, candidate_capacity=1, event_capacity=1), device)
    rec = tiny.screen(t, r, v, a, rad, act, n)
    assert tiny.stats["candidate_grows"] >= 1 and tiny.stats["event_grows"] >= 1
    assert big.stats["candidate_grows"] == 0 and len(ref) >= 5
    assert rec.tobytes() == ref.tobytes()
    assert tiny.candidates().tolist() == big.candidates().tolist()


# -- closed forms and reproducibility ---------------------------------------------------------------
def linear_pairs(h=10.0):
    """Pairs on straight lines: b - a = d0 + w t; returns the dense arrays and (d0, w) per pair."""
    rng = np.random.default_rng(8)
    k = 6
    base = R_CENTRE + rng.uniform(-1e3, 1e3, (k, 3)) + np.arange(k)[:, None] * np.array([0.0, 5e5, 0.0])
    va = rng.normal(0.0, 7e3, (k, 3))
    w = rng.normal(0.0, 5e3, (k, 3))
    t_star = rng.uniform(0.5, 9.5, k)  # closest approach inside (0, h)
    miss = np.array([0.0, 2.0, 30.0, 150.0, 600.0, 2500.0])
    perp = np.cross(w, rng.normal(size=(k, 3)))
    perp /= np.linalg.norm(perp, axis=1)[:, None]
    d0 = miss[:, None] * perp - w * t_star[:, None]
    t = np.array([0.0, h])
    ra = base[:, None] + va[:, None] * t[None, :, None]
    rb = ra + d0[:, None] + w[:, None] * t[None, :, None]
    r = np.concatenate([ra, rb])  # pair p is (p, p + k)
    v = np.concatenate([np.repeat(va[:, None], 2, 1), np.repeat((va + w)[:, None], 2, 1)])
    return t, r, v, np.zeros_like(r), d0, w, miss


def test_linear_motion_closed_form(device):
    t, r, v, a, d0, w, miss = linear_pairs()
    k = len(d0)
    radius = np.full(2 * k, 5.0)
    act = np.ones(2 * k, np.int32)
    cfg = CollisionConfig(interval=10.0, mode="conjunction", conjunction_threshold=1000.0)
    rec = screen(t, r, v, a, radius, act, 2 * k, config=cfg, device=device)
    rec = rec[np.argsort(rec["id_a"])]
    assert rec["id_a"].tolist() == [0, 1, 2, 3, 4] and np.all(rec["id_b"] == rec["id_a"] + k)  # 2500 m: none
    p = rec["id_a"]
    ww = np.einsum("ij,ij->i", w[p], w[p])
    tca = -np.einsum("ij,ij->i", d0[p], w[p]) / ww
    np.testing.assert_allclose(rec["tca"], tca, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec["miss"], miss[p], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(rec["v_rel"], w[p], rtol=1e-12, atol=1e-9)
    contact = 11.0
    hit = miss[p] < contact
    np.testing.assert_array_equal(rec["impact"], hit)
    # first root of |d0 + w t| = contact
    b = np.einsum("ij,ij->i", d0[p], w[p])
    c = np.einsum("ij,ij->i", d0[p], d0[p]) - contact**2
    toi = (-b - np.sqrt(np.maximum(b * b - ww * c, 0.0))) / ww
    np.testing.assert_allclose(rec["toi"][hit], toi[hit], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec["time"][hit], toi[hit], rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(rec["r_rel"][hit], axis=1), contact, rtol=0, atol=1e-8)
    assert np.all(np.isnan(rec["toi"][~hit]))
    # collide mode keeps only the impacts
    col = screen(t, r, v, a, radius, act, 2 * k, config=CollisionConfig(interval=10.0), device=device)
    assert sorted(col["id_a"].tolist()) == [0, 1]


def test_event_at_a_node_is_reported_by_one_interval(device):
    """A closest approach exactly at the shared node of two intervals (and of two chunks) is reported once."""
    t, r, v, a, d0, w, _ = linear_pairs(h=10.0)
    k = len(d0)
    # shift pair 3 so its minimum falls on t = 10 s, then screen [0, 10], [10, 20] as two chunks and one span
    d0s = -w[3] * 10.0 + (d0[3] + w[3] * (-d0[3] @ w[3] / (w[3] @ w[3])))
    t2 = np.array([0.0, 10.0, 20.0])
    ra = r[3, 0] + v[3, 0] * t2[:, None]
    rb = ra + d0s + w[3] * t2[:, None]
    rr, vv = np.stack([ra, rb]), np.stack([np.repeat(v[3, :1], 3, 0), np.repeat(v[3 + k, :1], 3, 0)])
    cfg = CollisionConfig(interval=10.0, mode="conjunction", conjunction_threshold=1000.0)
    args = (np.full(2, 1.0), np.ones(2, np.int32), 2)
    whole = screen(t2, rr, vv, np.zeros_like(rr), *args, config=cfg, device=device)
    first = screen(t2[:2], rr[:, :2], vv[:, :2], np.zeros_like(rr[:, :2]), *args, config=cfg, device=device)
    second = screen(t2[1:], rr[:, 1:], vv[:, 1:], np.zeros_like(rr[:, 1:]), *args, config=cfg, device=device)
    assert len(whole) == 1 and len(first) + len(second) == 1
    assert abs(whole["tca"][0] - 10.0) < 1e-9


def test_repeated_runs_are_bit_identical(device):
    n = 300
    t, r, v, a, rad, act, _ = cubic_population(n, 3, 1.0, seed=9, box=15e3, acc=3e4)
    for cfg in (CollisionConfig(interval=1.0), CollisionConfig(interval=1.0, mode="conjunction",
                                                               conjunction_threshold=500.0)):
        runs = [screen(t, r, v, a, rad, act, n, config=cfg, device=device) for _ in range(3)]
        assert len(runs[0]) >= 5 and runs[0].dtype == RECORD_DTYPE
        assert runs[0].tobytes() == runs[1].tobytes() == runs[2].tobytes()
        order = np.lexsort((runs[0]["id_b"], runs[0]["id_a"], runs[0]["time"]))
        np.testing.assert_array_equal(order, np.arange(len(runs[0])))


# -- collision log ----------------------------------------------------------------------------------
def test_collision_fields_are_defined_by_the_collision_layer():
    import subprocess
    import sys

    from avid_warp.collision import screen as collisions

    assert collisions.LOG_FIELDS is collisions.COLLISION_FIELDS
    code = "import sys, avid_warp.collision.screen; print('avid_warp.io.recorder' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"  # the collision layer does not import an output sink


def test_collision_log_round_trip_and_recorder_fields():
    from avid_warp.collision.screen import LOG_FIELDS
    from avid_warp.io.recorder import COLLISION_FIELDS

    assert COLLISION_FIELDS is LOG_FIELDS  # one definition, re-exported by the recorder
    log = CollisionLog()
    assert len(log) == 0 and log.to_numpy()["point"].shape == (0, 3)
    log.append(12.5, 3, 7, (7e6, 1.0, 2.0), (1.0, 0.0, 0.0), 40.0, 7.5e3, 1.2e6)
    log.extend({"time": [13.0, 14.0], "id_a": [1, 2], "id_b": [4, 5], "point": np.zeros((2, 3)),
                "normal": [[0, 1, 0], [0, 0, 1]], "impulse": [1.0, 2.0], "rel_speed": [3.0, 4.0],
                "energy_lost": [0.0, 5.0]})
    out = log.to_numpy()
    assert len(log) == 3 and out["time"].tolist() == [12.5, 13.0, 14.0] and out["id_b"].dtype == np.int64
    assert out["point"][0].tolist() == [7e6, 1.0, 2.0] and out["normal"].shape == (3, 3)
    with pytest.raises(ValueError, match="energy_lost"):
        log.append(1.0, 0, 1, (0, 0, 0), (1, 0, 0), 1.0, 1.0, float("nan"))
    with pytest.raises(ValueError, match="impulse"):
        log.extend({k: v for k, v in out.items() if k != "impulse"})
    assert len(log) == 3


# -- benchmark (small) ------------------------------------------------------------------------------
def test_bench_collide_runs_small(device):
    """The benchmark end to end at a small size; it raises if the all-pairs reference disagrees."""
    import argparse

    from avid_warp.bench import collide as bench_collide

    parser = argparse.ArgumentParser()
    bench_collide.add_arguments(parser)
    args = parser.parse_args(["--n", "600", "--span", "20", "--interval", "10", "--mode", "conjunction",
                              "--threshold", "3e5", "--device", device])
    lines = []
    rows = bench_collide.bench_collide([600], interval=args.interval, span=args.span, mode=args.mode,
                                       threshold=args.threshold, brute_max=args.brute_max, device=args.device,
                                       out=lines.append)
    assert len(rows) == 1 and len(lines) == 3
    row = rows[0]
    assert row["events"] > 0 and row["candidates_per_interval"] > 0 and row["ratio"] > 0.0
    assert row["obj_s_per_s"] == pytest.approx(600 * 20.0 / (row["prop_s"] + row["screen_s"]))


def test_half_stencil_finds_the_full_stencils_candidates(device):
    """The cell lists' half stencil (each pair visited from its lower (cell, sorted point) side only) gives
    exactly the full stencil's candidates and the independent sphere + radial overlaps, for a dense box
    population where many pairs share a cell and many straddle cells, with about half the visits."""
    n, m, h = 600, 3, 2.0
    times, r, v, a, radius, active, _ = cubic_population(n, m, h, seed=21, box=8e3)
    cfg = CollisionConfig(interval=h, margin=50.0)
    args = (times, r, v, a, radius, active, n)
    centre, hull, radial = Screener(cfg, device).swept_spheres(*args, radial=True)
    expected = sorted(sphere_overlaps(centre, hull, cfg.margin, radial, radius))
    found = {}
    for half in (True, False):
        scr = Screener(cfg, device)
        scr.cell_lists = True  # the cell lists on every device (CUDA defaults to the hash grid)
        scr.cells_half = half
        found[half] = (scr.screen(*args), scr.candidates().tolist(), scr.stats["visits"])
    assert len(expected) >= 50
    assert found[True][1] == found[False][1] == [list(x) for x in expected]
    assert found[True][0].tobytes() == found[False][0].tobytes()
    assert found[True][2] < 0.7 * found[False][2]
