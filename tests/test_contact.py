"""Narrow phase and time of impact against closed forms, sampled surfaces and exact optimality certificates.

References are independent of avid_warp's kernels: textbook distances (sphere, box, ellipsoid on an
axis, rod, disc, cone), NumPy point-in-shape tests, dense surface samples from ``Shape.surface_points``
(exact surface points) with SciPy's KD-tree, trimesh hulls, and the closed-form roots of
|dr + dv t + da t^2/2| = R. One Warp module (kernels/contact.py) is compiled.
"""

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull, cKDTree
from scipy.spatial.transform import Rotation

from avid_warp.collision import contact as C
from avid_warp.bodies import Body
from avid_warp.shapes import Box, Cone, Cylinder, Ellipsoid, Mesh, Sphere

IDENT = (0.0, 0.0, 0.0, 1.0)


def random_mesh(seed=1):
    pts = np.random.default_rng(seed).normal(size=(30, 3)) * [0.6, 0.8, 1.0]
    return Mesh(trimesh.convex.convex_hull(pts))


SHAPES = [Sphere(0.7), Ellipsoid(0.5, 0.9, 1.3), Cylinder(0.5, 1.6), Cone(0.6, 1.5), Box(0.7, 1.1, 1.6),
          random_mesh(), Cylinder.rod(2.0), Cylinder.disc(0.8)]
NAMES = ["sphere", "ellipsoid", "cylinder", "cone", "box", "mesh", "rod", "disc"]


def run_pairs(cases, device):
    """cases: list of (shape_a, (r, q), shape_b, (r, q)) -> (distance, normal, point) arrays."""
    items, r, q = [], [], []
    for sa, (ra, qa), sb, (rb, qb) in cases:
        items += [sa, sb]
        r += [ra, rb]
        q += [qa, qb]
    k = np.arange(len(cases))
    return C.narrow_phase(items, np.array(r, dtype=float), np.array(q, dtype=float), 2 * k, 2 * k + 1, device=device)


# ---------------------------------------------------------------- closed forms
def sphere_box_reference(center_box, half, radius):
    """Signed distance of a sphere (centre in box axes) from a box of half-extents ``half`` (textbook)."""
    p = np.clip(center_box, -half, half)
    if np.any(p != center_box):
        return np.linalg.norm(center_box - p) - radius
    return -np.min(half - np.abs(center_box)) - radius


def test_closed_form_distances(device):
    rng = np.random.default_rng(7)
    cases, expected, normals = [], [], []
    far = np.array([7.0e6, -1.2e6, 3.0e5])  # orbital-size coordinates: the kernel works relative to A
    # sphere-sphere, apart and overlapping
    for gap in (0.3, 1e-4, -0.2):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        cases.append((Sphere(1.0), (far, IDENT), Sphere(0.5), (far + (1.5 + gap) * u, IDENT)))
        expected.append(gap)
        normals.append(u)
    # sphere-box: outside a face, an edge, a corner, and inside
    box = Box(1.0, 2.0, 3.0)
    half = np.array([0.5, 1.0, 1.5])
    rot = Rotation.random(random_state=3)
    for c_box, radius in (([1.2, 0.3, -0.4], 0.4), ([0.9, 1.3, 0.2], 0.3), ([0.8, -1.4, 1.9], 0.5),
                          ([0.1, 0.2, -0.3], 0.6), ([0.4, 0.0, 0.0], 0.2)):
        c_box = np.array(c_box)
        center = far + rot.apply(c_box)
        cases.append((box, (far, rot.as_quat()), Sphere(radius), (center, IDENT)))
        expected.append(sphere_box_reference(c_box, half, radius))
        normals.append(None)
        cases.append((Sphere(radius), (center, IDENT), box, (far, rot.as_quat())))
        expected.append(expected[-1])
        normals.append(None)
    # box-box face contact (same attitude, offset along A's x, faces overlapping laterally)
    q = Rotation.random(random_state=4)
    for gap in (0.25, 1e-3, -0.1):
        offset = np.array([0.5 * (1.0 + 0.6) + gap, 0.2, -0.3])
        cases.append((box, (far, q.as_quat()), Box(0.6, 0.8, 1.0), (far + q.apply(offset), q.as_quat())))
        expected.append(gap)
        normals.append(q.apply([1.0, 0.0, 0.0]))
    # ellipsoid vs sphere on each axis: apart, overlapping with the centre outside, centre inside
    ell = Ellipsoid(2.0, 1.0, 0.5)
    semi = [2.0, 1.0, 0.5]
    for axis in range(3):
        for x0, radius in ((semi[axis] + 0.9, 0.4), (semi[axis] + 0.1, 0.4)):
            e = np.eye(3)[axis]
            cases.append((ell, (far, q.as_quat()), Sphere(radius), (far + q.apply(x0 * e), IDENT)))
            expected.append(x0 - semi[axis] - radius)
            normals.append(q.apply(e))
    for axis, x0, radius in ((0, 1.8, 0.5), (2, 0.3, 0.4)):  # centre inside: nearest exit along the axis
        e = np.eye(3)[axis]
        cases.append((ell, (far, q.as_quat()), Sphere(radius), (far + q.apply(x0 * e), IDENT)))
        expected.append(x0 - semi[axis] - radius)
        normals.append(q.apply(e))
    # rod, disc, cone and cylinder vs spheres at known distances (body axes of A)
    for shape_a, c_body, radius, dist in (
        (Cylinder.rod(2.0), [0.7, 0.0, 0.4], 0.3, 0.4),  # beside the rod
        (Cylinder.rod(2.0), [0.0, 0.0, 1.6], 0.3, 0.3),  # beyond its tip
        (Cylinder.disc(0.8), [0.1, -0.2, 0.9], 0.5, 0.4),  # above the face
        (Cylinder.disc(0.8), [1.5, 0.0, 0.0], 0.5, 0.2),  # beside the rim
        (Cone(0.6, 1.6), [0.0, 0.0, 1.2 + 0.35], 0.25, 0.1),  # above the apex (at 0.75 h = 1.2)
        (Cone(0.6, 1.6), [0.2, 0.1, -0.4 - 0.5], 0.3, 0.2),  # below the base (at -h/4 = -0.4)
        (Cylinder(0.5, 1.6), [1.3, 0.0, 0.1], 0.3, 0.5),  # beside the side
    ):
        cases.append((shape_a, (far, q.as_quat()), Sphere(radius), (far + q.apply(c_body), IDENT)))
        expected.append(dist)
        normals.append(None)
    d, n, p = run_pairs(cases, device)
    np.testing.assert_allclose(d, expected, rtol=0, atol=2e-8)  # 7e6 m coordinates: ~1e-9 m rounding
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-12)
    for k, u in enumerate(normals):
        if u is not None:
            # GJK stops at a 1e-13 gap: ~1e-6 rad on curved shapes
            np.testing.assert_allclose(n[k], u, atol=2e-6, err_msg=f"case {k}")
    # contact point: witnesses differ by d n, and the sphere's witness lies on the sphere
    for k, (sa, (ra, _), sb, (rb, _)) in enumerate(cases):
        if isinstance(sb, Sphere):
            wb = p[k] + 0.5 * d[k] * n[k]
            assert abs(np.linalg.norm(wb - rb) - sb.radius) < 2e-8


def test_body_surface_points_widen_the_hull(device):
    """A box with an antenna tip: a sphere near the tip is at |c - tip| - r."""
    tip = np.array([0.0, 0.0, 2.0])
    body = Body("sat", 10.0, Box(1.0, 1.0, 1.0), surface_points=[tip])
    center = tip + np.array([0.3, 0.2, 0.4])
    c = C.contact(body, ((0, 0, 0), IDENT), Sphere(0.1), (center, IDENT), device=device)
    assert c.distance == pytest.approx(np.linalg.norm(center - tip) - 0.1, abs=1e-12)
    np.testing.assert_allclose(c.point_a, tip, atol=1e-12)


# ---------------------------------------------------------------- random poses: certificates + sampling
def inside(shape, x, tol=1e-9):
    """Whether body-frame points x (N, 3) lie in the shape (NumPy, independent of the kernels)."""
    if isinstance(shape, Sphere):
        return np.linalg.norm(x, axis=-1) <= shape.radius + tol
    if isinstance(shape, Ellipsoid):
        return np.linalg.norm(x / [shape.a, shape.b, shape.c], axis=-1) <= 1.0 + tol
    if isinstance(shape, Cylinder):
        rho = np.hypot(x[..., 0], x[..., 1])
        return (rho <= shape.radius + tol) & (np.abs(x[..., 2]) <= 0.5 * shape.length + tol)
    if isinstance(shape, Cone):
        h = shape.height
        z = x[..., 2]
        rho_max = shape.radius * (0.75 * h - z) / h
        return (z >= -0.25 * h - tol) & (z <= 0.75 * h + tol) & (np.hypot(x[..., 0], x[..., 1]) <= rho_max + tol)
    if isinstance(shape, Box):
        return np.all(np.abs(x) <= 0.5 * np.array([shape.lx, shape.ly, shape.lz]) + tol, axis=-1)
    eq = ConvexHull(shape.vertices_body).equations  # mesh: its convex hull
    return np.all(x @ eq[:, :3].T + eq[:, 3] <= tol, axis=-1)


def random_cases(rng, factors):
    cases, meta = [], []
    for i, sa in enumerate(SHAPES):
        for j, sb in enumerate(SHAPES):
            for fac in factors:
                qa, qb = Rotation.random(2, random_state=rng).as_quat()
                u = rng.normal(size=3)
                u /= np.linalg.norm(u)
                ra = rng.normal(size=3) * 10.0
                rb = ra + u * fac * (sa.bounding_radius() + sb.bounding_radius())
                cases.append((sa, (ra, qa), sb, (rb, qb)))
                meta.append((i, j))
    return cases, meta


def test_random_pairs_apart_certified_and_sampled(device):
    """Every shape pair, random poses: the witnesses lie in the shapes, no surface sample crosses the
    separating planes through them (so d is the exact distance), and d <= the brute-force minimum
    over 20000 x 20000 surface samples, which exceeds it only by the sampling spacing."""
    rng = np.random.default_rng(11)
    cases, meta = random_cases(rng, (1.15, 0.85))
    d, n, p = run_pairs(cases, device)
    samples = [s.surface_points(20000, seed=k) for k, s in enumerate(SHAPES)]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-12)
    checked = 0
    for k, ((sa, (ra, qa), sb, (rb, qb)), (i, j)) in enumerate(zip(cases, meta)):
        if d[k] <= 0.0:
            continue
        checked += 1
        rot_a, rot_b = Rotation.from_quat(qa), Rotation.from_quat(qb)
        wa, wb = p[k] - 0.5 * d[k] * n[k], p[k] + 0.5 * d[k] * n[k]
        assert inside(sa, rot_a.inv().apply(wa - ra)), (NAMES[i], NAMES[j])
        assert inside(sb, rot_b.inv().apply(wb - rb)), (NAMES[i], NAMES[j])
        xa = rot_a.apply(samples[i]) + ra
        xb = rot_b.apply(samples[j]) + rb
        assert np.max(xa @ n[k]) <= wa @ n[k] + 1e-9, (NAMES[i], NAMES[j])  # A below its plane
        assert np.min(xb @ n[k]) >= wb @ n[k] - 1e-9, (NAMES[i], NAMES[j])  # B above its plane
        assert n[k] @ (rb - ra) > 0.0  # A -> B
        brute = cKDTree(xb).query(xa, distance_upper_bound=d[k] + 0.05)[0].min()  # the bound keeps it fast
        assert d[k] <= brute + 1e-12, (NAMES[i], NAMES[j], d[k], brute)
        assert brute - d[k] < 0.04, (NAMES[i], NAMES[j], d[k], brute)
    assert checked >= 90


def test_random_pairs_overlapping_minimum_translation(device):
    """Overlapping pairs: moving B out along n by |d| (+1e-7 m) just separates them, by 0.999 |d| not
    (the refinement passes converge linearly: within 1e-4 |d| of the minimum translation)."""
    rng = np.random.default_rng(12)
    cases, meta = random_cases(rng, (0.6,))
    d, n, _ = run_pairs(cases, device)
    over = [k for k in range(len(cases)) if d[k] < -1e-3]
    assert len(over) >= 40
    for scale, delta in ((1.0, 1e-7), (0.999, 0.0)):
        moved = [(sa, pa, sb, (rb + (-d[k] * scale + delta) * n[k], qb))
                 for k, (sa, pa, sb, (rb, qb)) in enumerate(cases) if k in over]
        d2, _, _ = run_pairs(moved, device)
        if delta > 0:
            ok = [0.0 < g < 1e-7 + 1e-4 * abs(d[k]) for k, g in zip(over, d2)]
        else:
            ok = [g < 0.0 for g in d2]
        bad = [(NAMES[meta[k][0]], NAMES[meta[k][1]], d[k], g) for k, g, good in zip(over, d2, ok) if not good]
        assert not bad, bad


def test_repeated_runs_bit_identical(device):
    rng = np.random.default_rng(13)
    cases, _ = random_cases(rng, (1.1, 0.7))
    first = run_pairs(cases, device)
    second = run_pairs(cases, device)
    for a, b in zip(first, second):
        assert a.tobytes() == b.tobytes()


# ---------------------------------------------------------------- time of impact
def first_root(dr, dv, da, radius):
    """Smallest t > 0 with |dr + dv t + da t^2/2| = radius (closed-form polynomial roots), or None."""
    c4 = 0.25 * da @ da
    c3 = dv @ da
    c2 = dv @ dv + dr @ da
    c1 = 2.0 * dr @ dv
    c0 = dr @ dr - radius**2
    roots = np.roots([c4, c3, c2, c1, c0]) if c4 > 0 else np.roots([c2, c1, c0])
    real = [r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0]
    return min(real) if real else None


@pytest.mark.parametrize("offset, accel", [(0.0, 0.0), (0.9, 0.0), (1.45, 0.0), (0.5, 0.3), (2.0, 0.0)])
def test_time_of_impact_spheres(device, offset, accel):
    ra, rb = 1.0, 0.5
    r_a = np.array([7.0e6, 0.0, 0.0])
    dr = np.array([10.0, offset, 0.0])
    dv = np.array([-3.0, 0.0, 0.0])
    da = np.array([0.0, -accel, accel])
    ma = C.Motion(r_a, (1.0, 2.0, 0.0))
    mb = C.Motion(r_a + dr, np.array([1.0, 2.0, 0.0]) + dv, a=da)
    toi = C.time_of_impact(Sphere(ra), ma, Sphere(rb), mb, 0.0, 5.0, device=device)
    t_ref = first_root(dr, dv, da, ra + rb)
    if t_ref is None or t_ref > 5.0:
        assert toi.status == "none" and toi.time == 5.0
        return
    assert toi.status == "hit"
    tol = C.TOI_REL_TOL * (ra + rb)
    # conservative advancement never passes the impact; it stops within tol of contact distance
    assert t_ref - toi.time >= -1e-12
    assert abs(toi.contact.distance) <= tol
    assert toi.time == pytest.approx(t_ref, abs=1e-6)


def test_time_of_impact_spinning_rod(device):
    """A rod of length 6 spinning at 1 rad/s about x, a sphere (r = 0.5) at distance 2 on y:
    the rod's line is at distance 2 |cos(theta)| from the centre, so contact at theta = acos(1/4)."""
    ma = C.Motion((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), omega=(1.0, 0.0, 0.0))
    mb = C.Motion((0.0, 2.0, 0.0), (0.0, 0.0, 0.0))
    toi = C.time_of_impact(Cylinder.rod(6.0), ma, Sphere(0.5), mb, 0.0, 3.0, device=device)
    assert toi.status == "hit"
    assert toi.time == pytest.approx(np.arccos(0.25), abs=1e-6)
    assert toi.time <= np.arccos(0.25) + 1e-12
    early = C.time_of_impact(Cylinder.rod(6.0), ma, Sphere(0.5), mb, 0.0, 1.0, device=device)
    assert early.status == "none" and early.contact.distance > 0.5


def test_input_errors():
    with pytest.raises(TypeError, match="pose_a"):
        C.contact(Sphere(1.0), (0.0, 0.0, 0.0), Sphere(1.0), ((3, 0, 0), IDENT))
    with pytest.raises(ValueError, match="pair_b"):
        C.narrow_phase([Sphere(1.0), Sphere(1.0)], np.zeros((2, 3)), [IDENT, IDENT], [0], [2])
    with pytest.raises(TypeError, match="shapes\\[1\\]"):
        C.narrow_phase([Sphere(1.0), "box"], np.zeros((2, 3)), [IDENT, IDENT], [0], [1])
    with pytest.raises(ValueError, match="t1"):
        C.time_of_impact(Sphere(1.0), C.Motion((0, 0, 0), (0, 0, 0)), Sphere(1.0), C.Motion((3, 0, 0), (0, 0, 0)),
                         1.0, 0.0)
