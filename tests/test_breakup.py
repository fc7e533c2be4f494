"""NASA Standard Breakup Model: statistics against the model's formulas, exact conservation laws.

The reference formulas below are written out again from Johnson et al. 2001 ("NASA's new breakup
model of EVOLVE 4.0", Adv. Space Res. 28(9), eqs. 2-12) in the paper's own slope-intercept form, not
imported from avid_warp. Distribution tests use scipy.stats.kstest at significance 1e-3 on
probability-integral transforms (each sample through its own size-dependent CDF), for fragments
below the size where the mass bookkeeping rescales masses (``Fragments.lc_cut``); each comes with
a negative control (the wrong law must be rejected) so the test can fail. Rotations come from
scipy.spatial.transform.Rotation. Break-ups above ``breakup.PLACE_ALL_PAIRS_MAX`` objects per parent
place their fragments with a Warp kernel on the CPU; the large-break-up tests compare it with the
all-pairs rule and check non-overlap with scipy's cKDTree.
"""

import math
import re

import numpy as np
import pytest
from scipy import stats
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

import avid_warp.events.breakup as breakup_module
from avid_warp.bodies import Body
from avid_warp.events.breakup import (
    breakup_collision, breakup_explosion, collision_mass_parameter, is_catastrophic,
)
from avid_warp.events.separation import RigidState
from avid_warp.shapes import Box, Cylinder, Sphere

ALPHA = 1e-3  # KS significance

# ---------------------------------------------------------------- the paper's formulas (reference)


def pw(lam, lo, hi, below, above, mid):
    """The paper's three-branch parameter: ``below`` for lam <= lo, ``above`` for lam >= hi, else mid(lam)."""
    return np.where(lam <= lo, below, np.where(lam >= hi, above, mid(lam)))


def large_law(lam, kind):
    if kind == "rocket_body":
        return (pw(lam, -1.4, 0.0, 1.0, 0.5, lambda x: 1.0 - 0.3571 * (x + 1.4)),
                pw(lam, -0.5, 0.0, -0.45, -0.9, lambda x: -0.45 - 0.9 * (x + 0.5)), 0.55 + 0 * lam,
                -0.9 + 0 * lam, pw(lam, -1.0, 0.1, 0.28, 0.1, lambda x: 0.28 - 0.1636 * (x + 1.0)))
    return (pw(lam, -1.95, 0.55, 0.0, 1.0, lambda x: 0.3 + 0.4 * (x + 1.2)),
            pw(lam, -1.1, 0.0, -0.6, -0.95, lambda x: -0.6 - 0.318 * (x + 1.1)),
            pw(lam, -1.3, -0.3, 0.1, 0.3, lambda x: 0.1 + 0.2 * (x + 1.3)),
            pw(lam, -0.7, -0.1, -1.2, -2.0, lambda x: -1.2 - 1.333 * (x + 0.7)),
            pw(lam, -0.5, -0.3, 0.5, 0.3, lambda x: 0.5 - (x + 0.5)))


def small_law(lam):
    mu = pw(lam, -1.75, -1.25, -0.3, -1.0, lambda x: -0.3 - 1.4 * (x + 1.75))
    sigma = np.where(lam <= -3.5, 0.2, 0.2 + 0.1333 * (lam + 3.5))
    return mu, sigma


def chi_cdf(chi, lc, kind):
    """CDF of log10(A/m) at each fragment's own size: small law, large mixture, linear bridge in Lc."""
    lam = np.log10(lc)
    a, m1, s1, m2, s2 = large_law(lam, kind)
    large = a * stats.norm.cdf(chi, m1, s1) + (1 - a) * stats.norm.cdf(chi, m2, s2)
    mu, sg = small_law(lam)
    small = stats.norm.cdf(chi, mu, sg)
    b = np.clip((lc - 0.08) / 0.03, 0.0, 1.0)
    return (1 - b) * small + b * large


def box_lc(box):
    return (box.lx + box.ly + box.lz) / 3.0


def cyl_lc(cyl):
    return (4 * cyl.radius + cyl.length) / 3.0


# ---------------------------------------------------------------- reference events

ROCKET = Body("upper_stage", 1000.0, Cylinder(1.2, 6.0))
SAT = Body("spacecraft", 800.0, Box(1.5, 1.5, 2.5))
IRIDIUM = Body("iridium", 560.0, Box(1.0, 1.0, 3.5))  # Iridium 33 / Cosmos 2251 (2009), 11.7 km/s
COSMOS = Body("cosmos", 950.0, Cylinder(1.0, 3.0))
DEBRIS = Body("debris", 0.5, Sphere(0.05))  # 26 J/g on COSMOS at 10 km/s: non-catastrophic
ORBIT_R = np.array([7.1e6, 0.0, 0.0])


def still(r, v):
    return RigidState(r, v)


def spinning(r, v, rotvec=(0.3, -1.2, 0.4), w=(0.02, -0.05, 0.11)):
    return RigidState(r, v, Rotation.from_rotvec(rotvec).as_quat(), w)


def collision_states(v_rel=11.7e3, offset=(0.0, 1.3, 0.6), spin=False):
    """Target (Cosmos) and projectile (Iridium) at contact, closing at ``v_rel`` [m/s] along -z."""
    v_orb = np.array([0.0, 7.45e3, 0.0])
    make = spinning if spin else still
    t = make(ORBIT_R, v_orb) if not spin else spinning(ORBIT_R, v_orb)
    p = make(ORBIT_R + offset, v_orb + [0.0, 0.0, -v_rel]) if not spin else spinning(
        ORBIT_R + np.array(offset), v_orb + [0.0, 0.0, -v_rel], rotvec=(1.0, 0.2, 0.0), w=(-0.3, 0.1, 0.05))
    return t, p


@pytest.fixture(scope="module")
def explosions():
    """40 explosions of each kind (non-spinning parents, lc_min = 5 cm)."""
    st = still(ORBIT_R, [0.0, 7.5e3, 0.0])
    return {
        "rocket_body": [breakup_explosion(ROCKET, st, seed=s, event_id=1, kind="rocket_body") for s in range(40)],
        "spacecraft": [breakup_explosion(SAT, st, seed=s, event_id=1, kind="spacecraft") for s in range(40)],
    }


@pytest.fixture(scope="module")
def collisions():
    """10 catastrophic collisions of the reference pair (non-spinning, lc_min = 5 cm)."""
    t, p = collision_states()
    return [breakup_collision(COSMOS, t, IRIDIUM, p, seed=s, event_id=9) for s in range(10)]


def pooled(events, name):
    keep = [~e.is_remnant for e in events]
    return np.concatenate([getattr(e, name)[k] for e, k in zip(events, keep)])


# ---------------------------------------------------------------- counts


def count_check(events, expected_above, sizes):
    """Mean counts above each size over ``events`` vs expected, within 4 binomial standard errors."""
    n_total = expected_above(sizes[-1])
    for lc in sizes:
        counts = np.array([np.sum(e.lc[~e.is_remnant] >= lc) for e in events])
        mean = expected_above(lc)
        p = mean / n_total
        sigma = math.sqrt(n_total * p * (1 - p) + 0.25) / math.sqrt(len(events))  # + rounding of the count
        assert abs(counts.mean() - mean) <= 4 * sigma + 1e-9, (lc, counts.mean(), mean, sigma)


def test_explosion_counts_match_model(explosions):
    # N(>Lc) = 6 S Lc^-1.6 with S = 1, truncated at the parent's characteristic length
    lmax = cyl_lc(ROCKET.shape)
    expected = lambda lc: 6.0 * (lc**-1.6 - lmax**-1.6)  # noqa: E731
    count_check(explosions["rocket_body"], expected, [0.5, 0.2, 0.1, 0.05])
    assert np.mean([len(e) - 1 for e in explosions["rocket_body"]]) == pytest.approx(expected(0.05), abs=0.5)


def test_catastrophic_collision_counts_match_model(collisions):
    v = 11.7e3
    assert 0.5 * 560.0 * v**2 / 950.0 / 1000.0 > 40.0  # J/g: catastrophic
    assert all(c.catastrophic for c in collisions)
    m = 560.0 + 950.0
    lmax = {0: cyl_lc(COSMOS.shape), 1: box_lc(IRIDIUM.shape)}
    share = {0: 950.0 / m, 1: 560.0 / m}
    expected = lambda lc: sum(share[k] * 0.1 * m**0.75 * (lc**-1.71 - lmax[k] ** -1.71) for k in (0, 1))  # noqa: E731
    count_check(collisions, expected, [0.5, 0.2, 0.1, 0.05])
    assert expected(0.1) == pytest.approx(0.1 * m**0.75 * 0.1**-1.71, rel=0.02)  # truncation is small


# ---------------------------------------------------------------- distributions


def below_cut(events, lo, hi, cut=True):
    """(lc, chi, |dv|) of SBM fragments with lo <= Lc < hi, not absorbers of the momentum bookkeeping,
    and (if ``cut``) below their parent's mass-rescaling size."""
    lc, chi, dv = [], [], []
    for e in events:
        top = np.array(e.lc_cut)[e.parent] if cut else np.inf
        k = (~e.is_remnant) & (~e.absorbs) & (e.lc >= lo) & (e.lc < np.minimum(hi, top))
        lc.append(e.lc[k])
        chi.append(np.log10(e.area_to_mass[k]))
        dv.append(np.linalg.norm(e.delta_v[k], axis=1))
    return np.concatenate(lc), np.concatenate(chi), np.concatenate(dv)


@pytest.mark.parametrize("kind", ["rocket_body", "spacecraft"])
@pytest.mark.parametrize("lo,hi", [(0.05, 0.08), (0.08, 0.095), (0.095, 0.11), (0.11, 10.0)])
def test_area_to_mass_follows_model(explosions, kind, lo, hi):
    lc, chi, _ = below_cut(explosions[kind], lo, hi)
    assert lc.size > 2000
    assert stats.kstest(chi_cdf(chi, lc, kind), "uniform").pvalue > ALPHA
    if lo >= 0.11:  # negative control: the other kind's bimodal law must be rejected
        other = "spacecraft" if kind == "rocket_body" else "rocket_body"
        assert stats.kstest(chi_cdf(chi, lc, other), "uniform").pvalue < ALPHA


def test_collision_area_to_mass_follows_model(collisions):
    lc, chi, _ = below_cut(collisions, 0.05, 10.0)
    assert stats.kstest(chi_cdf(chi, lc, "spacecraft"), "uniform").pvalue > ALPHA


def test_explosion_delta_v_follows_model(explosions):
    # dv | A/m holds for every non-absorber fragment, the mass-rescaled ones too (drawn from their final A/m)
    lc, chi, dv = below_cut(explosions["spacecraft"] + explosions["rocket_body"], 0.05, 10.0, cut=False)
    z = (np.log10(dv) - (0.2 * chi + 1.85)) / 0.4
    assert stats.kstest(z, "norm").pvalue > ALPHA
    z_wrong = (np.log10(dv) - (0.9 * chi + 2.9)) / 0.4  # collision law
    assert stats.kstest(z_wrong, "norm").pvalue < ALPHA


def test_collision_delta_v_follows_model(collisions):
    lc, chi, dv = below_cut(collisions, 0.05, 10.0, cut=False)
    z = (np.log10(dv) - (0.9 * chi + 2.9)) / 0.4
    assert stats.kstest(z, "norm").pvalue > ALPHA
    assert stats.kstest((np.log10(dv) - (0.2 * chi + 1.85)) / 0.4, "norm").pvalue < ALPHA


def test_ejection_directions_isotropic(explosions):
    dirs = np.concatenate([e.delta_v[~e.is_remnant] for e in explosions["spacecraft"][:10]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for k in range(3):
        assert stats.kstest(dirs[:, k], stats.uniform(loc=-1, scale=2).cdf).pvalue > ALPHA


# ---------------------------------------------------------------- conservation


def system_totals(mass, r, v, q, w, inertia, about):
    rot = Rotation.from_quat(q).as_matrix()
    p = (mass[:, None] * v).sum(0)
    h = np.cross(r - about, mass[:, None] * v).sum(0) + np.einsum("nij,nj->ni", rot, inertia * w).sum(0)
    return p, h


def parents_totals(pairs, about):
    mass = np.array([b.mass for b, _ in pairs])
    r = np.array([s.r for _, s in pairs])
    v = np.array([s.v for _, s in pairs])
    q = np.array([s.q for _, s in pairs])
    w = np.array([s.omega for _, s in pairs])
    inertia = np.array([b.inertia for b, _ in pairs])
    return system_totals(mass, r, v, q, w, inertia, about)


def check_conservation(frag, pairs, rtol=1e-12):
    m_parents = math.fsum(b.mass for b, _ in pairs)
    assert math.fsum(frag.mass) == pytest.approx(m_parents, rel=1e-15, abs=0)
    assert np.all(frag.mass > 0)
    origin = np.zeros(3)
    p0, h0 = parents_totals(pairs, origin)
    p1, h1 = system_totals(frag.mass, frag.r, frag.v, frag.q, frag.omega, frag.inertia, origin)
    np.testing.assert_allclose(p1, p0, rtol=0, atol=rtol * np.linalg.norm(p0))
    np.testing.assert_allclose(h1, h0, rtol=0, atol=rtol * np.linalg.norm(h0))
    # centre of mass kept
    r_cm = sum(b.mass * s.r for b, s in pairs) / m_parents
    np.testing.assert_allclose(frag.mass @ frag.r / math.fsum(frag.mass), r_cm, rtol=0, atol=1e-12 * np.linalg.norm(r_cm) + 1e-12)
    return p0, h0


@pytest.mark.parametrize("r0", [np.array([1.0, -2.0, 0.5]), ORBIT_R])
def test_explosion_conserves_mass_momentum_angular_momentum(r0):
    st = spinning(r0, [0.0, 7.5e3, 30.0])
    frag = breakup_explosion(ROCKET, st, seed=3, event_id=11, kind="rocket_body")
    check_conservation(frag, [(ROCKET, st)])
    if np.linalg.norm(r0) < 10.0:
        # about the centre of mass, where the orbital r x p cannot hide an error (near the origin only:
        # positions at 7,000 km carry ~1e-9 m, the float64 limit)
        _, h0 = parents_totals([(ROCKET, st)], st.r)
        _, h1 = system_totals(frag.mass, frag.r, frag.v, frag.q, frag.omega, frag.inertia, st.r)
        d = frag.r - st.r
        scale = np.sum(frag.mass * np.linalg.norm(d, axis=1) * np.linalg.norm(frag.v - st.v, axis=1))
        np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-12 * scale)
    # tumbling: every fragment spins, and the spins are not all the parent's
    assert np.all(np.linalg.norm(frag.omega, axis=1) > 0) and np.std(frag.omega[:, 0]) > 1e-3


@pytest.mark.parametrize("projectile,v_rel,catastrophic", [(IRIDIUM, 11.7e3, True), (DEBRIS, 10.0e3, False)])
@pytest.mark.parametrize("near_origin", [True, False])
def test_collision_conserves_mass_momentum_angular_momentum(projectile, v_rel, catastrophic, near_origin):
    t, p = collision_states(v_rel, spin=True)
    if near_origin:
        t = RigidState(t.r - ORBIT_R, t.v, t.q, t.omega)
        p = RigidState(p.r - ORBIT_R, p.v, p.q, p.omega)
    frag = breakup_collision(COSMOS, t, projectile, p, seed=5, event_id=2, lc_min=0.08)
    assert frag.catastrophic is catastrophic
    check_conservation(frag, [(COSMOS, t), (projectile, p)])
    if near_origin:
        m = COSMOS.mass + projectile.mass
        cm = (COSMOS.mass * t.r + projectile.mass * p.r) / m
        _, h0 = parents_totals([(COSMOS, t), (projectile, p)], cm)
        _, h1 = system_totals(frag.mass, frag.r, frag.v, frag.q, frag.omega, frag.inertia, cm)
        np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-12 * np.linalg.norm(h0))


def test_non_catastrophic_collision_budgets():
    v = 10.0e3
    t, p = collision_states(v)
    frag = breakup_collision(COSMOS, t, DEBRIS, p, seed=1, event_id=4, lc_min=0.01)
    m_param, cat = collision_mass_parameter(COSMOS.mass, DEBRIS.mass, v)
    assert not cat and m_param == pytest.approx(0.5 * 10.0**2)
    assert frag.catastrophic is False
    # the target keeps a cratered remnant of at least m_t - (M - m_p); the projectile is consumed
    target_remnant = frag.mass[frag.is_remnant & (frag.parent == 0)]
    assert target_remnant.size == 1 and target_remnant[0] >= 950.0 - (m_param - 0.5) - 1e-9
    assert math.fsum(frag.mass[(frag.parent == 1) & ~frag.is_remnant]) <= 0.5 * (1 + 1e-12)
    # the count is the model's 0.1 M^0.75 Lc^-1.71 with M = m_p v^2 [kg (km/s)^2], to its rounding
    lmax = {0: cyl_lc(COSMOS.shape), 1: 0.1}
    share = {0: 49.5 / 50.0, 1: 0.5 / 50.0}
    expected = sum(share[k] * 0.1 * 50.0**0.75 * (0.01**-1.71 - lmax[k] ** -1.71) for k in (0, 1))
    assert abs(np.sum(~frag.is_remnant) - expected) <= 2.0


def test_catastrophic_threshold():
    # 40 J/g of the heavier body, either argument order
    v40 = math.sqrt(2 * 40e3 * 950.0 / 560.0)
    assert is_catastrophic(950.0, 560.0, v40 * 1.0001) and is_catastrophic(560.0, 950.0, v40 * 1.0001)
    assert not is_catastrophic(950.0, 560.0, v40 * 0.9999)
    assert collision_mass_parameter(950.0, 560.0, 11.7e3) == (1510.0, True)


def test_catastrophic_threshold_is_one_definition():
    from avid_warp.events.breakup import CATASTROPHIC_SPECIFIC_ENERGY
    from avid_warp.collision.step import Cascade

    assert Cascade().specific_energy == CATASTROPHIC_SPECIFIC_ENERGY == 40e3
    v = math.sqrt(2 * 10e3 * 950.0 / 560.0)  # 10 J/g
    assert is_catastrophic(950.0, 560.0, v * 1.0001, threshold=10e3)
    assert not is_catastrophic(950.0, 560.0, v * 0.9999, threshold=10e3)
    assert not is_catastrophic(950.0, 560.0, v * 1.0001)


# ---------------------------------------------------------------- geometry, seeds, placement


def test_fragment_shapes_follow_lc_and_area(explosions):
    frag = explosions["spacecraft"][0]
    k = ~frag.is_remnant
    edges = frag.shape_params[k]
    np.testing.assert_allclose(edges.mean(1), frag.lc[k], rtol=1e-12)
    surface = 2 * (edges[:, 0] * edges[:, 1] + edges[:, 1] * edges[:, 2] + edges[:, 0] * edges[:, 2])
    lc = frag.lc[k]
    np.testing.assert_allclose(surface / 4, 0.556945 * lc**2.0047077, rtol=1e-12)  # Cauchy: mean projection
    np.testing.assert_allclose(frag.area_to_mass * frag.mass, frag.area, rtol=1e-14)
    bodies = frag.bodies()
    assert len(bodies) == len(frag)
    for i in (0, 1, len(frag) - 1):
        assert bodies[i].mass == frag.mass[i]
        np.testing.assert_allclose(bodies[i].inertia, frag.inertia[i], rtol=1e-12)
        assert bodies[i].bounding_radius == pytest.approx(frag.bounding_radius[i], rel=1e-12)
    remnant = np.flatnonzero(frag.is_remnant)
    assert remnant.size == 1 and bodies[remnant[0]].shape.lx < SAT.shape.lx  # scaled-down parent


def test_same_seed_same_fragments_different_seed_differs():
    st = spinning(ORBIT_R, [0.0, 7.5e3, 0.0])
    a = breakup_explosion(SAT, st, seed=42, event_id=7)
    b = breakup_explosion(SAT, st, seed=42, event_id=7)
    fields = ("mass", "r", "v", "q", "omega", "inertia", "shape_params", "lc", "area_to_mass", "delta_v")
    for name in fields:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for other in (breakup_explosion(SAT, st, seed=43, event_id=7), breakup_explosion(SAT, st, seed=42, event_id=8)):
        assert len(other) != len(a) or not np.array_equal(other.lc, a.lc)


def assert_no_overlap(frag):
    d = np.linalg.norm(frag.r[:, None, :] - frag.r[None, :, :], axis=-1)
    reach = frag.bounding_radius[:, None] + frag.bounding_radius[None, :]
    off = ~np.eye(len(frag), dtype=bool)
    assert np.all(d[off] > reach[off]), np.min((d - reach)[off])


def test_born_together_fragments_do_not_overlap():
    st = spinning(ORBIT_R, [0.0, 7.5e3, 0.0])
    frag = breakup_explosion(ROCKET, st, seed=2, event_id=5, kind="rocket_body")
    assert_no_overlap(frag)
    assert np.all(frag.group == 5) and frag.no_collide_s > 0
    t, p = collision_states(spin=True)
    coll = breakup_collision(COSMOS, t, IRIDIUM, p, seed=2, event_id=6, lc_min=0.1)
    assert_no_overlap(coll)
    assert np.all(coll.group == 6)


def test_population_columns_shape():
    frag = breakup_explosion(SAT, still(ORBIT_R, [0.0, 7.5e3, 0.0]), seed=0, event_id=0, lc_min=0.2)
    cols = frag.population_columns()
    n = len(frag)
    assert cols["r"].shape == (n, 3) and cols["q"].shape == (n, 4) and cols["bounding_radius"].shape == (n,)
    np.testing.assert_allclose(np.linalg.norm(cols["q"], axis=1), 1.0, atol=1e-15)


def test_input_errors():
    st = still(ORBIT_R, [0.0, 7.5e3, 0.0])
    with pytest.raises(ValueError, match="kind"):
        breakup_explosion(SAT, st, seed=0, event_id=0, kind="satellite")
    with pytest.raises(ValueError, match="lc_min"):
        breakup_explosion(SAT, st, seed=0, event_id=0, lc_min=-0.1)
    with pytest.raises(TypeError, match="seed"):
        breakup_explosion(SAT, st, seed=1.0, event_id=0)
    with pytest.raises(ValueError, match="event_id"):
        breakup_explosion(SAT, st, seed=1, event_id=-1)
    with pytest.raises(TypeError, match="target"):
        breakup_collision("sat", st, SAT, st, seed=0, event_id=0)


# ---------------------------------------------------------------- large break-ups


def assert_no_overlap_large(frag, n_big=500):
    """No two bounding spheres overlap: the n_big largest against everyone (chunked), the rest through
    a k-d tree (two of them can only overlap within twice the largest remaining radius)."""
    r, b = frag.r - frag.r.mean(0), frag.bounding_radius
    order = np.argsort(-b)
    big, small = order[:n_big], order[n_big:]
    for i in big:
        d = np.linalg.norm(r - r[i], axis=1) - (b + b[i])
        d[i] = np.inf
        assert d.min() > 0.0, (i, d.min())
    pairs = cKDTree(r[small]).query_pairs(2.0 * b[small].max(), output_type="ndarray")
    ia, ib = small[pairs[:, 0]], small[pairs[:, 1]]
    gap = np.linalg.norm(r[ia] - r[ib], axis=1) - (b[ia] + b[ib])
    assert gap.size == 0 or gap.min() > 0.0, gap.min()


def test_grid_placement_follows_the_all_pairs_rule(monkeypatch):
    # the same rule (first free point along each ray, in size order) by the hash-grid kernel
    st = spinning(ORBIT_R, [0.0, 7.5e3, 0.0])
    monkeypatch.setattr(breakup_module, "PLACE_ALL_PAIRS_MAX", 10**9)
    ref = breakup_explosion(ROCKET, st, seed=4, event_id=3, kind="rocket_body", lc_min=0.025)
    monkeypatch.setattr(breakup_module, "PLACE_ALL_PAIRS_MAX", 0)
    grid = breakup_explosion(ROCKET, st, seed=4, event_id=3, kind="rocket_body", lc_min=0.025)
    assert len(grid) == len(ref) > 2000
    assert breakup_module.PLACE_STATS["spheres"] == len(grid)
    np.testing.assert_allclose(grid.r, ref.r, rtol=0, atol=1e-9)  # m, at 7,100 km
    assert_no_overlap(grid)
    check_conservation(grid, [(ROCKET, st)])
    t, p = collision_states(spin=True)
    coll = breakup_collision(COSMOS, t, IRIDIUM, p, seed=2, event_id=6, lc_min=0.04)  # both groups > 2048
    assert min(np.sum(coll.parent == k) for k in (0, 1)) > 2048
    assert_no_overlap_large(coll)
    check_conservation(coll, [(COSMOS, t), (IRIDIUM, p)])


def test_placement_work_per_fragment_does_not_grow_with_the_count():
    # all-pairs placement tests every earlier sphere (work per fragment ~ n); the grid a few cells
    st = spinning(ORBIT_R, [0.0, 7.5e3, 0.0])
    per_fragment = []
    for lc_min in (0.01, 0.0042):  # ~9.5e3 and ~3.8e4 fragments
        frag = breakup_explosion(ROCKET, st, seed=1, event_id=1, kind="rocket_body", lc_min=lc_min, progress=False)
        work = dict(breakup_module.PLACE_STATS)
        assert work["spheres"] == len(frag)
        per_fragment.append(work["visits"] / len(frag))
    assert len(frag) > 35_000
    assert per_fragment[1] < 1.5 * per_fragment[0], per_fragment
    assert_no_overlap_large(frag)
    check_conservation(frag, [(ROCKET, st)])


def test_large_breakups_report_progress_small_ones_stay_quiet(capsys, monkeypatch):
    st = still(ORBIT_R, [0.0, 7.5e3, 0.0])
    breakup_explosion(SAT, st, seed=0, event_id=0, lc_min=0.05)
    assert capsys.readouterr().err == ""
    calls = []
    monkeypatch.setattr(breakup_module, "PLACE_CHUNK", 2048)
    frag = breakup_explosion(ROCKET, st, seed=1, event_id=1, lc_min=0.01, progress=lambda d, n: calls.append((d, n)))
    done = [d for d, _ in calls]
    assert len(calls) > 3 and done == sorted(done) and calls[-1] == (len(frag), len(frag))
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(breakup_module, "PROGRESS_MIN_FRAGMENTS", 5000)  # the default switches stderr on
    frag = breakup_explosion(ROCKET, st, seed=1, event_id=1, lc_min=0.01)
    assert f"{len(frag):,} of {len(frag):,} fragments placed" in capsys.readouterr().err
    with pytest.raises(TypeError, match="progress"):
        breakup_explosion(SAT, st, seed=0, event_id=0, progress="yes")


def test_fragment_bound_refuses_a_tiny_lc_min_before_drawing():
    st = still(ORBIT_R, [0.0, 7.5e3, 0.0])
    with pytest.raises(ValueError, match=r"lc_min = 1e-05 m .*about 6e\+08 fragments.*max_fragments = 1,000,000"):
        breakup_explosion(ROCKET, st, seed=0, event_id=0, lc_min=1e-5)
    with pytest.raises(ValueError, match=r"lc_min >= (\S+) m") as info:
        breakup_explosion(ROCKET, st, seed=0, event_id=0, lc_min=0.01, max_fragments=1000)
    suggested = float(re.search(r"lc_min >= (\S+) m", str(info.value)).group(1))
    frag = breakup_explosion(ROCKET, st, seed=0, event_id=0, lc_min=suggested * 1.01, max_fragments=1000)
    assert 900 < np.sum(~frag.is_remnant) < 1100
    t, p = collision_states()
    with pytest.raises(ValueError, match="lc_min = 1e-05 m"):
        breakup_collision(COSMOS, t, IRIDIUM, p, seed=0, event_id=0, lc_min=1e-5)
    for bad in (0, True, 2.5):
        with pytest.raises(ValueError, match="max_fragments"):
            breakup_explosion(SAT, st, seed=0, event_id=0, max_fragments=bad)
