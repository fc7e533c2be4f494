"""Separations: conservation of momentum, angular momentum (and energy in mode a), closed-form kicks.

References are independent of avid_warp: rotation matrices from scipy.spatial.transform.Rotation,
composite mass properties from trimesh (a single mesh of the assembled missile at uniform density),
and hand-derived impulse responses (dv = J/m, dw = I^-1 (arm x J)). No Warp launches.
"""

import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from avid_warp.bodies import Body
from avid_warp.events.separation import (
    ChildPose, Impulse, RigidState, composite_body, random_impulses, separate,
)
from avid_warp.shapes import Cone, Cylinder, Sphere

BOOSTER = Cylinder(0.6, 8.0)
RV = Cone(0.5, 2.0)
RV_Z = 4.0 + RV.height / 4.0  # cone base on the booster's top (z = 4), centroid h/4 above its base


def missile(m_booster=9000.0, m_rv=600.0):
    """(parent, children) of a booster + re-entry vehicle stack along z, in the parent's body frame."""
    parts = [ChildPose(Body("booster", m_booster, BOOSTER), [0.0, 0.0, 0.0]),
             ChildPose(Body("rv", m_rv, RV), [0.0, 0.0, RV_Z])]
    return composite_body("missile", parts)


def tumbling_state(r=(7.0e6, 1.0e3, -2.0e3)):
    q = Rotation.from_euler("zyx", [0.3, -0.7, 1.1]).as_quat()
    return RigidState(r, [10.0, 7.5e3, 1.2e3], q, [0.05, -0.12, 0.4])


def totals(mass, r, v, q, w, inertia, about=np.zeros(3)):
    """(momentum, angular momentum about ``about``, kinetic energy), computed with scipy rotations."""
    mass, r, v = np.atleast_1d(mass), np.atleast_2d(r), np.atleast_2d(v)
    rot = Rotation.from_quat(np.atleast_2d(q)).as_matrix()
    w, inertia = np.atleast_2d(w), np.atleast_2d(inertia)
    p = (mass[:, None] * v).sum(0)
    spin = np.einsum("nij,nj->ni", rot, inertia * w).sum(0)
    h = np.cross(r - about, mass[:, None] * v).sum(0) + spin
    ke = 0.5 * (mass * (v * v).sum(1)).sum() + 0.5 * (inertia * w * w).sum()
    return p, h, ke


def parent_totals(body, st, about=np.zeros(3)):
    return totals(body.mass, st.r, st.v, st.q, st.omega, body.inertia, about)


def child_totals(sep, about=np.zeros(3)):
    return totals(sep.mass, sep.r, sep.v, sep.q, sep.omega, sep.inertia, about)


def assert_conserved(p0, h0, p1, h1, rtol=1e-12):
    np.testing.assert_allclose(p1, p0, rtol=0, atol=rtol * np.linalg.norm(p0))
    np.testing.assert_allclose(h1, h0, rtol=0, atol=rtol * np.linalg.norm(h0))


def test_composite_body_matches_trimesh():
    density = 1000.0
    parent, children = missile(density * BOOSTER.volume, density * RV.volume)
    cone = RV.to_trimesh(sections=1024)
    cone.apply_translation([0.0, 0.0, RV_Z])
    mesh = trimesh.util.concatenate([BOOSTER.to_trimesh(sections=1024), cone])
    mesh.density = density
    assert parent.mass == pytest.approx(mesh.mass, rel=2e-5)
    # the children's poses are relative to the composite centre of mass, so the booster sits at -com
    np.testing.assert_allclose(-children[0].r_parent, mesh.center_mass, rtol=2e-5, atol=1e-9)
    np.testing.assert_allclose(children[1].r_parent - children[0].r_parent, [0.0, 0.0, RV_Z], atol=1e-12)
    np.testing.assert_allclose(parent.inertia, np.diag(mesh.moment_inertia), rtol=5e-5)


def test_gentle_separation_conserves_momentum_angular_momentum_energy():
    parent, children = missile()
    st = tumbling_state()
    sep = separate(parent, st, children)
    p0, h0, e0 = parent_totals(parent, st)
    p1, h1, e1 = child_totals(sep)
    assert_conserved(p0, h0, p1, h1)
    assert e1 == pytest.approx(e0, rel=1e-12)
    assert math.fsum(sep.mass) == parent.mass
    # closed form: each child moves with the parent's rigid motion, same angular velocity in space
    rot = Rotation.from_quat(st.q).as_matrix()
    omega = rot @ st.omega
    for i, child in enumerate(children):
        d = rot @ child.r_parent
        np.testing.assert_allclose(sep.r[i], st.r + d, rtol=1e-15)
        np.testing.assert_allclose(sep.v[i], st.v + np.cross(omega, d), rtol=1e-13)
        np.testing.assert_allclose(Rotation.from_quat(sep.q[i]).as_matrix() @ sep.omega[i], omega, atol=1e-14)


def test_gentle_separation_of_offset_rotated_parts():
    # parts at arbitrary attitudes: the composite's principal frame is not the assembly frame
    parts = [ChildPose(Body("a", 5.0, Cylinder(0.2, 1.5)), [0.3, -0.2, 0.1], Rotation.from_rotvec([0.4, 0.1, 0.0]).as_quat()),
             ChildPose(Body("b", 2.0, Cone(0.3, 0.8)), [-0.4, 0.5, 0.9], Rotation.from_rotvec([0.0, -1.0, 0.3]).as_quat()),
             ChildPose(Body("c", 1.5, Sphere(0.25)), [0.6, 0.7, -0.8])]
    parent, children = composite_body("assembly", parts)
    st = RigidState([1.0, 2.0, 3.0], [0.1, -0.2, 0.3], Rotation.from_rotvec([0.2, 0.5, -0.1]).as_quat(), [0.7, -0.3, 1.1])
    sep = separate(parent, st, children)
    p0, h0, e0 = parent_totals(parent, st)
    p1, h1, e1 = child_totals(sep)
    assert_conserved(p0, h0, p1, h1)
    assert e1 == pytest.approx(e0, rel=1e-12)
    # the composite frame is principal: the children's inertia about their centre of mass is diagonal
    rot = Rotation.from_quat(sep.q).as_matrix()
    d = sep.r - sep.mass @ sep.r / sep.mass.sum()
    tensor = np.einsum("nij,nj,nkj->ik", rot, sep.inertia, rot)
    tensor += np.eye(3) * np.dot(sep.mass, (d * d).sum(1)) - np.einsum("n,ni,nj->ij", sep.mass, d, d)
    rot_p = Rotation.from_quat(st.q).as_matrix()
    np.testing.assert_allclose(rot_p.T @ tensor @ rot_p, np.diag(parent.inertia), atol=1e-12 * parent.inertia.max())


def test_axial_impulse_closed_form():
    parent, children = missile()
    st = RigidState([7.0e6, 0.0, 0.0], [0.0, 7.5e3, 0.0])
    jz = 3000.0  # [N s] spring between the stages, along the common axis
    point = children[0].r_parent + [0.0, 0.0, 4.0]
    sep = separate(parent, st, children, impulses=[Impulse(1, 0, point, [0.0, 0.0, jz])])
    np.testing.assert_allclose(sep.v[1] - st.v, [0.0, 0.0, jz / 600.0], atol=1e-12)
    np.testing.assert_allclose(sep.v[0] - st.v, [0.0, 0.0, -jz / 9000.0], atol=1e-12)
    np.testing.assert_allclose(sep.omega, 0.0, atol=1e-15)  # on the axis through both centres: no spin
    _, _, e1 = child_totals(sep)
    _, _, e0 = parent_totals(parent, st)
    assert e1 - e0 == pytest.approx(0.5 * jz**2 * (1 / 600.0 + 1 / 9000.0), rel=1e-6)


def test_off_axis_impulses_make_both_stages_tumble():
    parent, children = missile()
    st = tumbling_state()
    point = children[0].r_parent + [0.3, 0.0, 4.0]  # on the interface ring, off the axis
    jvec = np.array([40.0, -25.0, 2500.0])
    sep = separate(parent, st, children, impulses=[Impulse(1, 0, point, jvec)])
    p0, h0, _ = parent_totals(parent, st)
    p1, h1, _ = child_totals(sep)
    assert_conserved(p0, h0, p1, h1)
    gentle = separate(parent, st, children)
    rot = Rotation.from_quat(st.q).as_matrix()
    for i, sign in ((1, 1.0), (0, -1.0)):
        m, inertia = children[i].body.mass, children[i].body.inertia
        arm = rot @ (point - children[i].r_parent)
        dh = np.cross(arm, sign * rot @ jvec)
        rot_c = Rotation.from_quat(sep.q[i]).as_matrix()
        np.testing.assert_allclose(sep.v[i] - gentle.v[i], sign * rot @ jvec / m, atol=1e-12)
        np.testing.assert_allclose(sep.omega[i] - gentle.omega[i], (rot_c.T @ dh) / inertia, atol=1e-12)
        # tumbling: a transverse rate (about a non-symmetry axis) well above rounding
        assert math.hypot(sep.omega[i][0], sep.omega[i][1]) > 1e-3


def test_random_impulses_seeded_within_bounds_and_conserving():
    parent, children = missile()
    st = tumbling_state()
    kw = dict(magnitude=(100.0, 500.0), point_low=[-0.5, -0.5, 0.8], point_high=[0.5, 0.5, 1.2],
              axis=[0.0, 0.0, 1.0], cone_half_angle=0.3, pairs=((1, 0),))
    imps = random_impulses(50, seed=7, event_id=3, **kw)
    again = random_impulses(50, seed=7, event_id=3, **kw)
    other = random_impulses(50, seed=8, event_id=3, **kw)
    assert all(np.array_equal(a.impulse, b.impulse) and np.array_equal(a.point, b.point) for a, b in zip(imps, again))
    assert not np.array_equal(imps[0].impulse, other[0].impulse)
    mags = np.array([np.linalg.norm(i.impulse) for i in imps])
    assert mags.min() >= 100.0 and mags.max() <= 500.0
    cos_axis = np.array([i.impulse[2] for i in imps]) / mags
    assert cos_axis.min() >= math.cos(0.3) - 1e-12
    pts = np.array([i.point for i in imps])
    assert np.all(pts >= [-0.5, -0.5, 0.8]) and np.all(pts <= [0.5, 0.5, 1.2])
    sep = separate(parent, st, children, impulses=imps)
    p0, h0, _ = parent_totals(parent, st)
    p1, h1, _ = child_totals(sep)
    assert_conserved(p0, h0, p1, h1)
    # about the centre of mass too, where r x p cannot hide an error: near the origin, as positions
    # at 7,000 km carry only ~1e-9 m (the float64 limit, not the method's)
    near = RigidState([1.0, -2.0, 0.5], st.v, st.q, st.omega)
    sep = separate(parent, near, children, impulses=imps)
    _, h0c, _ = parent_totals(parent, near, about=near.r)
    _, h1c, _ = child_totals(sep, about=near.r)
    np.testing.assert_allclose(h1c, h0c, atol=1e-12 * np.linalg.norm(h0c))


def test_random_impulse_directions_isotropic_by_default():
    from scipy import stats

    imps = random_impulses(2000, seed=1, event_id=0, magnitude=(1.0, 1.0), point_low=[0, 0, 0], point_high=[0, 0, 0])
    z = np.array([i.impulse for i in imps])
    for k in range(3):  # each component of a uniform unit vector is uniform on [-1, 1]
        assert stats.kstest(z[:, k], stats.uniform(loc=-1, scale=2).cdf).pvalue > 1e-3


def test_children_must_add_up_to_parent():
    parent, children = missile()
    st = tumbling_state()
    heavy = (ChildPose(Body("booster", 9001.0, BOOSTER), children[0].r_parent), children[1])
    with pytest.raises(ValueError, match="masses must sum"):
        separate(parent, st, heavy)
    moved = (children[0], ChildPose(children[1].body, children[1].r_parent + [0.0, 0.0, 0.1]))
    with pytest.raises(ValueError, match="centre of mass"):
        separate(parent, st, moved)
    wrong = Body("missile", parent.mass, parent.shape, inertia=parent.inertia * [1.0, 1.0, 1.1])
    with pytest.raises(ValueError, match="inertia"):
        separate(wrong, st, children)
    with pytest.raises(ValueError, match="child index"):
        separate(parent, st, children, impulses=[Impulse(0, 2, [0, 0, 0], [1, 0, 0])])
    with pytest.raises(ValueError, match="must differ"):
        Impulse(1, 1, [0, 0, 0], [1, 0, 0])
    with pytest.raises(TypeError, match="seed"):
        random_impulses(3, seed=1.5, event_id=0, magnitude=(1, 2), point_low=[0, 0, 0], point_high=[1, 1, 1])
