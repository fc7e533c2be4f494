"""Co-moving clouds in the broad phase (kernels/comoving.py) and the CPU-thread partition of the screen.

A break-up cloud moves as a block at orbital speed: every member's absolute swept sphere overlaps
every other's, so the absolute grid alone passes ~N^2 / 2 pairs per interval. The moving-frame pass
must give exactly the all-pairs reference's records (NumPy, exact polynomial roots) with far fewer
candidates, for a pure cloud and for a cloud crossed by fast objects (pairs of a member and a
non-member come from the absolute grid).
"""

import numpy as np
import pytest

from avid_warp.collision.screen import CollisionConfig, Screener, brute_force_screen
from test_broadphase import assert_same_records, cubic_population, keys

V_CLOUD = np.array([0.0, 7.5e3, 0.0])  # [m/s] common motion of the cloud
A_CLOUD = np.array([-8.4, 0.0, 0.3])  # [m/s^2] common acceleration (gravity at ~7,000 km)


def cloud(n, m, h, seed, *, crossers=0, spread=4e3, dv=15.0):
    """n objects co-moving at V_CLOUD (relative speeds up to ``dv``, box ``spread``) plus ``crossers``
    objects crossing the same box at up to 7.5 km/s (relative to the cloud); cubic paths (exact)."""
    t, r, v, a, rad, act, path = cubic_population(n, m, h, seed, box=spread, vmax=dv, acc=0.05, jerk=0.002,
                                                  rmin=1.0, rmax=20.0)
    tt = t[None, :, None]
    r = r + V_CLOUD * tt + 0.5 * A_CLOUD * tt**2
    v = v + V_CLOUD + A_CLOUD * tt
    a = a + A_CLOUD + 0.0 * tt
    if crossers:
        tc, rc, vc, ac, radc, actc, _ = cubic_population(crossers, m, h, seed + 100, box=spread, vmax=7.5e3, acc=1.0,
                                                          rmin=1.0, rmax=20.0)
        r, v, a = (np.concatenate([x, y]) for x, y in ((r, rc + V_CLOUD * tt + 0.5 * A_CLOUD * tt**2),
                                                     (v, vc + V_CLOUD + A_CLOUD * tt), (a, ac + A_CLOUD)))
        rad, act = np.concatenate([rad, radc]), np.concatenate([act, actc])
    return t, r, v, a, rad, act


@pytest.mark.parametrize("crossers", [0, 60])
def test_cloud_matches_all_pairs_with_few_candidates(device, crossers):
    n = 500
    t, r, v, a, rad, act = cloud(n, 3, 20.0, seed=5, crossers=crossers)
    total = n + crossers
    cfg = CollisionConfig(interval=20.0, mode="conjunction", conjunction_threshold=250.0, margin=1.0)
    scr = Screener(cfg, device)
    rec = scr.screen(t, r, v, a, rad, act, total)
    ref = brute_force_screen(t, r, v, a, rad, act, total, config=cfg)
    assert len(ref) >= 20
    assert_same_records(rec, ref)
    hashed = Screener(cfg, device)  # the moving-frame pass through wp.HashGrid: the same pairs
    hashed.cell_lists = False
    assert hashed.screen(t, r, v, a, rad, act, total).tobytes() == rec.tobytes()
    assert hashed.stats["candidates"] == scr.stats["candidates"]
    assert scr.stats["cloud"] >= 3 * n  # every cloud member, every interval, is screened in the moving frame
    cand = scr.stats["candidates"]
    # the absolute grid alone (no moving frame): the same records, a large share of all pairs candidates
    plain = Screener(cfg, device)
    plain.cloud_factor = 0.0
    assert_same_records(plain.screen(t, r, v, a, rad, act, total), rec, t_tol=0.0, d_tol=0.0)
    assert plain.stats["candidates"] > 0.25 * 3 * n * (n - 1) / 2  # (the radial test removes some)
    # member pairs: a few percent of the plain grid's; a crosser passes through the whole cloud in an
    # interval, so its pairs with every member stay candidates
    assert cand < 0.05 * plain.stats["candidates"] + 3 * n * crossers
    if crossers:  # crosser-member pairs are found (they come from the absolute grid)
        mixed = [(j, x, y) for j, x, y in keys(rec) if (x < n) != (y < n)]
        assert mixed == [(j, x, y) for j, x, y in keys(ref) if (x < n) != (y < n)]


def test_cloud_impacts_match_all_pairs(device):
    """Collide mode, large bodies in a tight cloud: impacts (not only conjunctions) are all found."""
    n = 400
    t, r, v, a, rad, act = cloud(n, 4, 10.0, seed=8, spread=600.0, dv=5.0)
    rad = rad * 0.5
    cfg = CollisionConfig(interval=10.0, margin=1.0)
    scr = Screener(cfg, device)
    rec = scr.screen(t, r, v, a, rad, act, n)
    ref = brute_force_screen(t, r, v, a, rad, act, n, config=cfg)
    assert len(ref) >= 5 and np.all(rec["impact"])
    assert_same_records(rec, ref)
    assert scr.stats["cloud"] > 0


def test_cpu_threads_give_identical_records_and_candidates():
    """The CPU partition (interleaved query points per thread, candidates split evenly for the closest
    approach) changes no record, candidate or visit count."""
    n = 6000
    t, r, v, a, rad, act = cloud(n, 3, 20.0, seed=9, crossers=3000, spread=30e3)
    total = n + 3000
    cfg = CollisionConfig(interval=20.0, mode="conjunction", conjunction_threshold=300.0)
    out = {}
    for threads in (1, 2, 3):
        scr = Screener(cfg, "cpu")
        scr.threads = threads
        rec = scr.screen(t, r, v, a, rad, act, total)
        out[threads] = (rec, scr.candidates(), scr.stats["visits"])
    for threads in (2, 3):
        assert out[threads][0].tobytes() == out[1][0].tobytes()
        assert np.array_equal(out[threads][1], out[1][1])
        assert out[threads][2] == out[1][2]
    assert len(out[1][0]) > 50


def test_cell_table_by_scan_matches_the_fill_kernel():
    """The first-point table built from a scan of per-key counts (the CUDA path) and by the fill kernel
    (the CPU path) give the same records, candidates and visits, with and without a cloud."""
    t, r, v, a, rad, act = cloud(3000, 3, 20.0, seed=10, crossers=2000, spread=30e3)
    cfg = CollisionConfig(interval=20.0, mode="conjunction", conjunction_threshold=300.0)
    for factor in (0.25, 0.0):
        out = []
        for scan in (False, True):
            scr = Screener(cfg, "cpu")
            scr.cells_scan, scr.cloud_factor = scan, factor
            rec = scr.screen(t, r, v, a, rad, act, 5000)
            out.append((rec.tobytes(), scr.candidates().tobytes(), scr.stats["visits"], len(rec)))
        assert out[0] == out[1] and out[0][3] > 20
