"""Collision response: conservation laws, closed-form impulses, energy-loss model, sequential order.

References: momentum and angular momentum about the origin (sum of r x m v + R I w, with SciPy
rotations), kinetic energy, the 1D two-body collision with restitution, the point-mass-on-rod
impulse J = (1 + e) v / (1/m1 + 1/m2 + d^2/I), and SciPy's KS test for the drawn loss fractions.
The contact mass matrix K is rebuilt here in NumPy. Compiles kernels/impulse.py (and
kernels/contact.py for the contacts of the shape-pair tests).
"""

import numpy as np
import pytest
import trimesh
from scipy import stats
from scipy.spatial.transform import Rotation

from avid_warp.collision import contact as C
from avid_warp.bodies import Body
from avid_warp.shapes import Box, Cone, Cylinder, Ellipsoid, Mesh, Sphere

IDENT = (0.0, 0.0, 0.0, 1.0)


def shapes6():
    pts = np.random.default_rng(1).normal(size=(30, 3)) * [0.6, 0.8, 1.0]
    return [Sphere(0.7), Ellipsoid(0.5, 0.9, 1.3), Cylinder(0.5, 1.6), Cone(0.6, 1.5), Box(0.7, 1.1, 1.6),
            Mesh(trimesh.convex.convex_hull(pts))]


def momenta(mass, inertia, r, v, q, w):
    """Total linear momentum and angular momentum about the origin of a set of bodies."""
    p = np.sum(mass[:, None] * v, axis=0)
    spin = Rotation.from_quat(q).apply(inertia * w)
    ang = np.sum(np.cross(r, mass[:, None] * v) + spin, axis=0)
    scale_p = np.sum(mass * np.linalg.norm(v, axis=1))
    scale_l = np.sum(np.linalg.norm(np.cross(r, mass[:, None] * v), axis=1) + np.linalg.norm(spin, axis=1))
    return p, ang, scale_p, scale_l


def contact_matrix(mass, inertia, r, q, ia, ib, point):
    """K = (1/ma + 1/mb) 1 - [a]x Ia^-1 [a]x - [b]x Ib^-1 [b]x in NumPy."""
    def skew(a):
        return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])

    k = (1.0 / mass[ia] + 1.0 / mass[ib]) * np.eye(3)
    for i in (ia, ib):
        rot = Rotation.from_quat(q[i]).as_matrix()
        inv = np.where(inertia[i] > 0, 1.0 / np.where(inertia[i] > 0, inertia[i], 1.0), 0.0)
        s = skew(point - r[i])
        k -= s @ rot @ np.diag(inv) @ rot.T @ s
    return k


def rel_velocity(r, v, q, w, ia, ib, point):
    def vel(i):
        return v[i] + np.cross(Rotation.from_quat(q[i]).apply(w[i]), point - r[i])

    return vel(ib) - vel(ia)


def shape_pair_collisions(device, seed=5):
    """Bodies of every ordered shape pair (6 x 6, mesh included) touching, with approaching velocities."""
    rng = np.random.default_rng(seed)
    shapes = shapes6()
    bodies, r, q = [], [], []
    for sa in shapes:
        for sb in shapes:
            qa, qb = Rotation.random(2, random_state=rng).as_quat()
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            ra = rng.normal(size=3) * 20.0
            bodies += [Body("a", rng.uniform(1, 5), sa), Body("b", rng.uniform(1, 5), sb)]
            r += [ra, ra + 1.2 * u * (sa.bounding_radius() + sb.bounding_radius())]
            q += [qa, qb]
    r, q = np.array(r), np.array(q)
    k = np.arange(len(bodies) // 2)
    d, n, _ = C.narrow_phase(bodies, r, q, 2 * k, 2 * k + 1, device=device)
    r[2 * k + 1] -= d[:, None] * n  # slide B along the normal until the two touch
    d, n, point = C.narrow_phase(bodies, r, q, 2 * k, 2 * k + 1, device=device)
    assert np.all(np.abs(d) < 1e-6)
    mass = np.array([b.mass for b in bodies])
    inertia = np.array([b.inertia for b in bodies])
    v = rng.normal(size=(len(bodies), 3))
    w = rng.normal(size=(len(bodies), 3))
    for j in k:  # make every pair approach
        if rel_velocity(r, v, q, w, 2 * j, 2 * j + 1, point[j]) @ n[j] > 0:
            v[2 * j : 2 * j + 2] *= -1.0
            w[2 * j : 2 * j + 2] *= -1.0
    return dict(mass=mass, inertia=inertia, r=r, v=v, q=q, omega=w, id_a=2 * k, id_b=2 * k + 1, point=point, normal=n)


@pytest.mark.parametrize("loss", [C.EnergyLoss(), C.EnergyLoss(fraction=0.35),
                                  C.EnergyLoss(fraction=0.6, tangential_share=0.5)])
def test_every_shape_pair_conserves_momenta(device, loss):
    s = shape_pair_collisions(device)
    v1, w1, res = C.resolve_collisions(**s, energy_loss=loss, device=device)
    mass, inertia, r, q = s["mass"], s["inertia"], s["r"], s["q"]
    for j, (ia, ib) in enumerate(zip(s["id_a"], s["id_b"])):
        sel = [ia, ib]
        p0, l0, sp, sl = momenta(mass[sel], inertia[sel], r[sel], s["v"][sel], q[sel], s["omega"][sel])
        p1, l1, _, _ = momenta(mass[sel], inertia[sel], r[sel], v1[sel], q[sel], w1[sel])
        assert np.linalg.norm(p1 - p0) <= 1e-12 * sp
        assert np.linalg.norm(l1 - l0) <= 1e-12 * sl
        e0 = C.kinetic_energy(mass[sel], inertia[sel], s["v"][sel], s["omega"][sel])
        e1 = C.kinetic_energy(mass[sel], inertia[sel], v1[sel], w1[sel])
        row = int(np.nonzero(res.order == j)[0][0])
        assert res.vn_before[row] < 0.0 and np.linalg.norm(res.impulse[row]) > 0.0
        k = contact_matrix(mass, inertia, r, q, ia, ib, s["point"][j])
        n = s["normal"][j]
        e_avail = 0.5 * res.vn_before[row] ** 2 / (n @ k @ n)
        assert e0 - e1 == pytest.approx(res.energy_lost[row], abs=1e-12 * e0)
        if loss.fraction == 0.0:
            assert abs(e1 - e0) <= 1e-12 * e0
            assert res.vn_after[row] == pytest.approx(-res.vn_before[row], rel=1e-12)
        elif loss.tangential_share == 0.0:
            assert e0 - e1 == pytest.approx(loss.fraction * e_avail, rel=1e-10)
            assert res.vn_after[row] == pytest.approx(-np.sqrt(1 - loss.fraction) * res.vn_before[row], rel=1e-12)
        else:
            # never more than requested; exactly the request unless the slip ran out first
            assert e0 - e1 <= loss.fraction * e_avail * (1 + 1e-10)
        # the relative velocity after follows from v_rel + K J (NumPy)
        v_after = rel_velocity(r, v1, q, w1, ia, ib, s["point"][j])
        v_pred = rel_velocity(r, s["v"], q, s["omega"], ia, ib, s["point"][j]) + k @ res.impulse[row]
        np.testing.assert_allclose(v_after, v_pred, atol=1e-12 * np.linalg.norm(v_pred) + 1e-13)


def two_spheres(m1, m2, v1, v2):
    return dict(mass=np.array([m1, m2]), inertia=np.array([[0.1, 0.1, 0.1], [0.2, 0.2, 0.2]]),
                r=np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0]]), v=np.array([[v1, 0, 0], [v2, 0, 0.0]]),
                q=np.array([IDENT, IDENT]), omega=np.zeros((2, 3)), id_a=[0], id_b=[1],
                point=[[1.0, 0.0, 0.0]], normal=[[1.0, 0.0, 0.0]])


@pytest.mark.parametrize("fraction", [0.0, 0.36, 1.0])
def test_head_on_spheres_closed_form(device, fraction):
    m1, m2, u1, u2 = 2.0, 3.0, 1.5, -0.5
    e = np.sqrt(1.0 - fraction)
    v, w, res = C.resolve_collisions(**two_spheres(m1, m2, u1, u2), energy_loss=C.EnergyLoss(fraction=fraction),
                                     device=device)
    p = m1 * u1 + m2 * u2
    v1 = (p - m2 * e * (u1 - u2)) / (m1 + m2)
    v2 = (p + m1 * e * (u1 - u2)) / (m1 + m2)
    np.testing.assert_allclose(v[:, 0], [v1, v2], rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(v[:, 1:], 0.0)
    np.testing.assert_array_equal(w, 0.0)
    lost = 0.5 * m1 * m2 / (m1 + m2) * (1 - e * e) * (u1 - u2) ** 2
    assert res.energy_lost[0] == pytest.approx(lost, rel=1e-13, abs=1e-15)
    assert res.vn_after[0] == pytest.approx(e * (u1 - u2), rel=1e-13, abs=1e-15)


@pytest.mark.parametrize("e", [1.0, 0.5])
def test_point_mass_on_rod_closed_form(device, e):
    """A point mass hits a thin rod (length L, along body z) at distance d from its centre."""
    m1, m2, length, d, speed = 0.5, 2.0, 3.0, 1.1, 4.0
    i_rod = m2 * length**2 / 12.0
    rod = Body("rod", m2, Cylinder.rod(length))
    assert rod.inertia[0] == pytest.approx(i_rod)
    q_rod = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_quat()
    axis = Rotation.from_quat(q_rod).apply([0.0, 0.0, 1.0])
    side = np.cross(axis, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    hit = d * axis  # on the rod's axis
    s = dict(mass=np.array([m1, m2]), inertia=np.array([[0.0, 0.0, 0.0], rod.inertia]),
             r=np.array([hit + 0.01 * side, [0.0, 0.0, 0.0]]), v=np.array([-speed * side, [0.0, 0.0, 0.0]]),
             q=np.array([IDENT, q_rod]), omega=np.zeros((2, 3)), id_a=[0], id_b=[1], point=[hit], normal=[-side])
    v, w, res = C.resolve_collisions(**s, energy_loss=C.EnergyLoss(fraction=1.0 - e * e), device=device)
    j = (1.0 + e) * speed / (1.0 / m1 + 1.0 / m2 + d**2 / i_rod)
    np.testing.assert_allclose(res.impulse[0], -j * side, rtol=0, atol=1e-13 * j)
    np.testing.assert_allclose(v[1], -j / m2 * side, rtol=0, atol=1e-13 * speed)
    spin = Rotation.from_quat(q_rod).apply(w[1])
    np.testing.assert_allclose(spin, np.cross(hit, -j * side) / i_rod, rtol=0, atol=1e-13 * speed)
    p0, l0, sp, sl = momenta(s["mass"], s["inertia"], s["r"], s["v"], s["q"], s["omega"])
    p1, l1, _, _ = momenta(s["mass"], s["inertia"], s["r"], v, s["q"], w)
    assert np.linalg.norm(p1 - p0) <= 1e-14 * sp and np.linalg.norm(l1 - l0) <= 1e-14 * sl


def test_tangential_share_stops_but_never_reverses_slip(device):
    """Asking the slip for more energy than it holds stops it (tangential relative speed -> 0)."""
    s = two_spheres(2.0, 3.0, 1.0, -0.5)
    s["v"][0, 1] = 0.05  # a little sliding along y
    loss = C.EnergyLoss(fraction=1.0, tangential_share=1.0)  # all of E_n from the tangential direction
    v, w, res = C.resolve_collisions(**s, energy_loss=loss, device=device)
    point = np.array(s["point"][0])
    v_rel = rel_velocity(s["r"], v, s["q"], w, 0, 1, point)
    assert abs(v_rel[1]) < 1e-15 and abs(v_rel[2]) < 1e-15  # slip stopped, not reversed
    assert res.vn_after[0] == pytest.approx(-res.vn_before[0], rel=1e-12)  # no normal loss asked
    e0 = C.kinetic_energy(s["mass"], s["inertia"], s["v"], s["omega"])
    e1 = C.kinetic_energy(s["mass"], s["inertia"], v, w)
    assert e0 - e1 == pytest.approx(res.energy_lost[0], rel=1e-9)
    m_red = 1.0 / (1.0 / 2.0 + 1.0 / 3.0 + 1.0**2 / 0.1 + 0.5**2 / 0.2)  # 1/K_yy, arms 1 and 0.5 along x
    assert res.energy_lost[0] == pytest.approx(0.5 * m_red * 0.05**2, rel=1e-12)


def test_sequential_order_newtons_cradle(device):
    """Three equal touching spheres, the first moving: resolved in (time, id_a, id_b) order the
    motion passes down the row (0, 0, v), whatever order the pairs are listed in."""
    base = dict(mass=np.ones(3), inertia=np.full((3, 3), 0.1), r=np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]]),
                v=np.array([[1.0, 0, 0], [0.0, 0, 0], [0.0, 0, 0]]), q=np.array([IDENT] * 3), omega=np.zeros((3, 3)))
    listed = dict(id_a=[1, 0], id_b=[2, 1], point=[[1.5, 0, 0], [0.5, 0, 0]], normal=[[1.0, 0, 0], [1.0, 0, 0]])
    v, w, res = C.resolve_collisions(**base, **listed, device=device)
    np.testing.assert_allclose(v[:, 0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_array_equal(res.order, [1, 0])
    swapped = {k: list(reversed(x)) for k, x in listed.items()}
    v2, w2, res2 = C.resolve_collisions(**base, **swapped, device=device)
    assert v2.tobytes() == v.tobytes() and w2.tobytes() == w.tobytes()
    # time stamps come first: (1, 2) at t = 0 finds both at rest (no impulse), then (0, 1) at t = 1
    v3, _, _ = C.resolve_collisions(**base, **listed, time=[0.0, 1.0], device=device)
    np.testing.assert_allclose(v3[:, 0], [0.0, 1.0, 0.0], atol=1e-15)


def test_energy_loss_draws():
    ids_a, ids_b = np.arange(2000), np.arange(2000) + 5000
    uni = C.EnergyLoss("uniform", a=0.2, b=0.6, seed=3)
    f = uni.draw(ids_a, ids_b)
    assert f.min() >= 0.2 and f.max() <= 0.6
    assert stats.kstest(f, stats.uniform(0.2, 0.4).cdf).pvalue > 1e-3
    beta = C.EnergyLoss("beta", a=2.0, b=5.0, seed=3)
    g = beta.draw(ids_a, ids_b)
    assert stats.kstest(g, stats.beta(2.0, 5.0).cdf).pvalue > 1e-3
    np.testing.assert_array_equal(beta.draw(ids_a, ids_b), g)  # same seed and ids -> same values
    np.testing.assert_array_equal(beta.draw(ids_b, ids_a), g)  # a pair is unordered
    assert not np.array_equal(C.EnergyLoss("beta", a=2.0, b=5.0, seed=4).draw(ids_a, ids_b), g)
    assert not np.array_equal(beta.draw(ids_a, ids_b, event=1), g)
    np.testing.assert_array_equal(C.EnergyLoss(fraction=0.3).draw(ids_a, ids_b), 0.3)


def test_drawn_loss_is_applied_and_runs_repeat_bit_identically(device):
    s = shape_pair_collisions(device, seed=9)
    loss = C.EnergyLoss("beta", a=2.0, b=3.0, seed=17, tangential_share=0.3)
    first = C.resolve_collisions(**s, energy_loss=loss, device=device)
    second = C.resolve_collisions(**s, energy_loss=loss, device=device)
    for a, b in zip(first[:2] + tuple(first[2]), second[:2] + tuple(second[2])):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
    res = first[2]
    np.testing.assert_array_equal(res.loss_fraction, loss.draw(s["id_a"][res.order], s["id_b"][res.order]))


def test_input_errors():
    s = two_spheres(1.0, 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="EnergyLoss.fraction"):
        C.EnergyLoss(fraction=1.5)
    with pytest.raises(ValueError, match="EnergyLoss.a"):
        C.EnergyLoss("uniform", a=0.7, b=0.2)
    with pytest.raises(ValueError, match="EnergyLoss.distribution"):
        C.EnergyLoss("gauss")
    with pytest.raises(ValueError, match="normal"):
        C.resolve_collisions(**{**s, "normal": [[2.0, 0.0, 0.0]]})
    with pytest.raises(ValueError, match="mass"):
        C.resolve_collisions(**{**s, "mass": np.array([1.0, -1.0])})
