"""True shapes inside a Simulation (issue 13 item 3): a Mesh body and a body with surface points collide as
the stand-alone contact API says they do, not as their bounding box.

Geometry of both cases: a target A (id 0) on a circular LEO orbit and a ball B (id 1) crossing it at
~7.5 km/s; both states are set at the meeting time T_MEET and taken back by Kepler (an independent
closed form), so the relative state there is exact. Over the few tenths of a millisecond of the
encounter the relative motion is a straight line (relative gravity ~1e-5 m/s^2 moves it by < 1e-12 m),
which gives the closed forms. The target does not turn (attitude off), and its attitude is chosen so
that the ball's relative velocity runs along a body axis of our choice.
"""

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.attitude import matrix_to_quat, quat_to_matrix
from avid_warp.collision.contact import Motion, narrow_phase, time_of_impact
from avid_warp.collision.overlaps import OverlapError
from avid_warp.collision.screen import CollisionConfig
from avid_warp.collision.step import Cascade
from avid_warp.dynamics import kepler
from avid_warp.events.separation import ChildPose, composite_body
from avid_warp.shapes import Box, Cone, Cylinder, Ellipsoid, Mesh

from helpers import MU, elements_to_state

T_MEET = 60.0  # s: the ball's centre passes the target's centre plus the offset then
BALL_RADIUS = 1.5  # m


def octahedron(a=2.0, b=1.5, c=1.0):
    """Closed octahedron with vertices (+-a, 0, 0), (0, +-b, 0), (0, 0, +-c), a > b > c: its principal
    axes are x, y, z in that order of ascending inertia, so its body frame is the mesh frame."""
    trimesh = pytest.importorskip("trimesh")
    v = np.array([[a, 0, 0], [-a, 0, 0], [0, b, 0], [0, -b, 0], [0, 0, c], [0, 0, -c]], dtype=np.float64)
    faces = []
    for sx, x in ((1, 0), (-1, 1)):
        for sy, y in ((1, 2), (-1, 3)):
            for sz, z in ((1, 4), (-1, 5)):
                f = [x, y, z]
                if sx * sy * sz < 0:  # keep every face wound outward
                    f = [x, z, y]
                faces.append(f)
    return Mesh(trimesh.Trimesh(v, np.array(faces), process=False))


def encounter(target, body_to_ref, offset_body, ball=None, config=None, device=None, ball_to_ref=None):
    """Simulation of target A and a ball B crossing it. The reference axes F (columns in ECI): x along B's
    velocity relative to A, z along x cross r_A. ``body_to_ref`` (3, 3) takes A's body components to
    reference components (A's attitude is F @ body_to_ref); B's centre passes A's centre plus
    ``offset_body`` (body frame) [m] at T_MEET. ``ball_to_ref``: B's body -> reference components (None: B
    keeps the identity attitude in ECI).

    Returns (sim, relative speed [m/s], F (3, 3), R = F @ body_to_ref (3, 3), body -> ECI)."""
    r_a, v_a = elements_to_state(7000e3, 0.0, 0.3, 0.0, 0.0, 0.0)
    _, v_b = elements_to_state(7000e3, 0.0, 1.3, 0.0, 0.0, 0.0)  # same point, orbit turned by 1 rad
    rel = v_b - v_a
    x = rel / np.linalg.norm(rel)
    z = np.cross(x, r_a)
    z /= np.linalg.norm(z)
    ref = np.stack([x, np.cross(z, x), z], axis=1)
    rot = ref @ np.asarray(body_to_ref, dtype=np.float64)  # columns: target body axes in ECI
    r_b = r_a + rot @ np.asarray(offset_body, dtype=np.float64)
    (ra0, va0), (rb0, vb0) = (kepler.propagate(r, v, -T_MEET, mu=MU) for r, v in ((r_a, v_a), (r_b, v_b)))
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, collisions=config)
    sim.add(target, r=ra0, v=va0, q=matrix_to_quat(rot))
    q_b = (0.0, 0.0, 0.0, 1.0) if ball_to_ref is None else matrix_to_quat(ref @ np.asarray(ball_to_ref, dtype=np.float64))
    sim.add(ball or Body("ball", 10.0, shape=Sphere(BALL_RADIUS)), r=rb0, v=vb0, q=q_b)
    return sim, float(np.linalg.norm(rel)), ref, rot


def run_logged(sim):
    sim.run(2 * T_MEET, record_every=2 * T_MEET)
    return sim.collision_log


def standalone(bodies, sim_free, t0, window, tolerance=None):
    """The stand-alone contact API's time_of_impact of ``bodies`` from the free (collision-free) states at
    t0 over [t0, t0 + window]."""
    st = sim_free.state()
    motions = [Motion(r=st["r"][k], v=st["v"][k], q=st["q"][k], a=-MU * st["r"][k] / np.linalg.norm(st["r"][k]) ** 3)
               for k in range(2)]
    return time_of_impact(bodies[0], motions[0], bodies[1], motions[1], t0, t0 + window,
                                  tolerance=tolerance)


def config():
    return CollisionConfig(interval=10.0, margin=0.0)


def face_frame(a, b, c):
    """Unit normal (body) of the octahedron's face x/a + y/b + z/c = 1 and its distance h from the centre."""
    n = np.array([1 / a, 1 / b, 1 / c])
    h = 1.0 / np.linalg.norm(n)
    return n * h, h


def test_mesh_octahedron_and_ball_collide_on_the_face_not_the_bounding_box(device):
    a, b, c = 2.0, 1.5, 1.0
    n_body, h = face_frame(a, b, c)
    # body -> reference taking the face normal to reference -x: the ball, moving along +x, meets the face
    # head-on (rows: the reference axes in body components)
    e1 = -n_body
    e2 = np.cross([0.0, 0.0, 1.0], e1)
    e2 /= np.linalg.norm(e2)
    m = np.stack([e1, e2, np.cross(e1, e2)], axis=0)
    target = Body("octahedron", 200.0, shape=octahedron(a, b, c))
    ball = Body("ball", 10.0, shape=Sphere(BALL_RADIUS))
    sim, speed, ref, rot = encounter(target, m, np.zeros(3), ball=ball, config=config(), device=device)
    log = run_logged(sim)
    assert sim.collision_count == 1 and (log["id_a"][0], log["id_b"][0]) == (0, 1)
    # closed form: the ball's centre reaches h + R from the centre along the face's perpendicular
    t_hit = T_MEET - (h + BALL_RADIUS) / speed
    normal = rot @ n_body  # A -> B, ECI
    assert np.allclose(normal, -ref[:, 0], atol=1e-12)
    assert log["time"][0] == pytest.approx(t_hit, abs=1e-6)  # 1e-6 s = 7.5 mm along the path
    assert np.allclose(log["normal"][0], normal, atol=1e-6)
    free, _, _, _ = encounter(target, m, np.zeros(3), ball=ball, device=device)
    free.run(t_hit)
    st = free.state()
    # the contact point is the foot of the perpendicular, inside the face, h from the target's centre
    assert np.linalg.norm(log["point"][0] - (st["r"][0] + h * normal)) < 1e-3
    # the bounding box (half-extents a, b, c) reaches 3h along the normal (its corner): 1.54 m sooner
    assert float(np.dot(n_body, [a, b, c])) - h > 1.5
    # the stand-alone contact API on the free states agrees
    free2, _, _, _ = encounter(target, m, np.zeros(3), ball=ball, device=device)
    t0 = t_hit - 2e-3
    free2.run(t0)
    toi = standalone([target, ball], free2, t0, 4e-3)
    assert toi.status == "hit"
    assert log["time"][0] == pytest.approx(toi.time, abs=1e-7)
    assert np.allclose(log["normal"][0], toi.contact.normal, atol=1e-6)
    assert np.linalg.norm(log["point"][0] - toi.contact.point) < 1e-3
    dist, nrm, _ = narrow_phase([target, ball], st["r"], st["q"], [0], [1])
    assert abs(dist[0]) < 1e-2 and np.allclose(nrm[0], normal, atol=1e-6)


def test_antenna_tip_inside_a_passing_ball_collides(device):
    """A 1 m cube with an antenna tip at body (0, 0, 3): the ball's centre passes 0.5 m above the tip, so the
    tip is 1 m inside the ball; the cube alone (top at z = 0.5) stays 1.5 m clear of it."""
    tip = np.array([0.0, 0.0, 3.0])
    height = 0.5  # m above the tip
    target = Body("sat", 500.0, shape=Box(1.0, 1.0, 1.0), surface_points=[tip])
    ball = Body("ball", 10.0, shape=Sphere(BALL_RADIUS))
    offset = tip + [0.0, 0.0, height]
    sim, speed, ref, rot = encounter(target, np.eye(3), offset, ball=ball, config=config(), device=device)
    log = run_logged(sim)
    assert sim.collision_count == 1 and (log["id_a"][0], log["id_b"][0]) == (0, 1)
    # closed form: contact when the centre, at body (x, 0, 3.5), is R from the tip: x = -sqrt(R^2 - height^2);
    # the tip is the hull's nearest point there: (w - tip) . (x, 0, height) <= 0 for every top corner w
    # (w - tip = (+-0.5, +-0.5, -2.5)) while |x| <= 5 height
    x = -np.sqrt(BALL_RADIUS**2 - height**2)
    assert abs(x) <= 5.0 * height
    t_hit = T_MEET + x / speed
    normal = rot @ (np.array([x, 0.0, height]) / BALL_RADIUS)
    assert log["time"][0] == pytest.approx(t_hit, abs=1e-6)
    assert np.allclose(log["normal"][0], normal, atol=1e-6)
    free, _, _, _ = encounter(target, np.eye(3), offset, ball=ball, device=device)
    free.run(t_hit)
    st = free.state()
    assert np.linalg.norm(log["point"][0] - (st["r"][0] + rot @ tip)) < 1e-3
    free2, _, _, _ = encounter(target, np.eye(3), offset, ball=ball, device=device)
    t0 = t_hit - 2e-3
    free2.run(t0)
    toi = standalone([target, ball], free2, t0, 4e-3)
    assert toi.status == "hit" and log["time"][0] == pytest.approx(toi.time, abs=1e-7)
    assert np.allclose(log["normal"][0], toi.contact.normal, atol=1e-6)
    # the bare cube (all a bounding-box rebuild keeps) stays > 1 m from the ball at the contact time
    dist, _, _ = narrow_phase([target.shape, ball], st["r"], st["q"], [0], [1])
    assert dist[0] > 1.0


def test_a_ball_missing_the_real_octahedron_but_inside_its_bounding_box_logs_nothing(device):
    """The ball's centre passes 0.7 m off the face plane, parallel to the face, straight over the bounding
    box's corner: the true shape gives no collision; the box would (the centre passes inside it)."""
    a, b, c = 2.0, 1.5, 1.0
    radius = 0.5
    n_body, h = face_frame(a, b, c)
    e1 = np.cross(n_body, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)  # the path runs parallel to the face
    m = np.stack([e1, np.cross(n_body, e1), n_body], axis=0)
    corner = np.array([a, b, c])
    depth = float(np.dot(n_body, corner)) - (h + radius + 0.2)  # corner beyond the centre's path
    offset = corner - depth * n_body  # on the path, nearest the corner: inside the box
    assert depth > 0.3 and np.all(np.abs(offset) < corner)
    target = Body("octahedron", 200.0, shape=octahedron(a, b, c))
    ball = Body("ball", 1.0, shape=Sphere(radius))
    sim, _, _, _ = encounter(target, m, offset, ball=ball, config=config(), device=device)
    run_logged(sim)
    assert sim.collision_count == 0
    # the bounding box is hit on the same path
    boxed = Body("box", 200.0, shape=Box(2 * a, 2 * b, 2 * c))
    sim_box, _, _, _ = encounter(boxed, m, offset, ball=ball, config=config(), device=device)
    run_logged(sim_box)
    assert sim_box.collision_count == 1


def turn_to(u, target):
    """Rotation matrix taking the unit vector u to the unit vector target (Rodrigues; u = -target: a half
    turn about an axis normal to both)."""
    u, target = np.asarray(u, dtype=np.float64), np.asarray(target, dtype=np.float64)
    axis = np.cross(u, target)
    s, c = np.linalg.norm(axis), float(np.dot(u, target))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * kx @ kx


def _pair_cases():
    ball = Body("ball", 10.0, shape=Sphere(0.8))
    octa = lambda: Body("octahedron", 200.0, shape=octahedron(2.0, 1.5, 1.0))  # noqa: E731
    face = face_frame(2.0, 1.5, 1.0)  # the octahedron's face x/a + y/b + z/c = 1: unit normal, distance
    # (name, A, A's body direction towards B, A's support distance along it [m], B, B's body direction
    #  towards A, B's support distance [m], contact point unique)
    return [
        ("sphere-ball", Body("s", 200.0, shape=Sphere(1.0)), [0, 0, 1.0], 1.0, ball, None, 0.8, True),
        ("ellipsoid-ball", Body("e", 200.0, shape=Ellipsoid(1.0, 2.0, 3.0)), [0, 1.0, 0], 2.0, ball, None, 0.8, True),
        ("cylinder side-ball", Body("c", 200.0, shape=Cylinder(0.5, 2.0)), [1.0, 0, 0], 0.5, ball, None, 0.8, True),
        ("cylinder end-ball", Body("c", 200.0, shape=Cylinder(0.5, 2.0)), [0, 0, -1.0], 1.0, ball, None, 0.8, True),
        ("cone apex-ball", Body("k", 200.0, shape=Cone(1.0, 2.0)), [0, 0, 1.0], 1.5, ball, None, 0.8, True),
        ("cone base-ball", Body("k", 200.0, shape=Cone(1.0, 2.0)), [0, 0, -1.0], 0.5, ball, None, 0.8, True),
        ("box-ball", Body("b", 200.0, shape=Box(1.0, 2.0, 3.0)), [0, 0, 1.0], 1.5, ball, None, 0.8, True),
        ("mesh vertex-ball", octa(), [0, -1.0, 0], 1.5, ball, None, 0.8, True),
        ("surface point-ball", Body("p", 200.0, shape=Box(1.0, 1.0, 1.0), surface_points=[[0, 0, 3.0]]),
         [0, 0, 1.0], 3.0, ball, None, 0.8, True),
        ("box-box faces", Body("b", 200.0, shape=Box(1.0, 1.0, 1.0)), [1.0, 0, 0], 0.5,
         Body("b2", 20.0, shape=Box(2.0, 2.0, 2.0)), [-1.0, 0, 0], 1.0, False),
        ("cylinder side-box face", Body("c", 200.0, shape=Cylinder(0.5, 2.0)), [1.0, 0, 0], 0.5,
         Body("b2", 20.0, shape=Box(1.0, 2.0, 3.0)), [0, 1.0, 0], 1.0, False),
        ("mesh vertex-cone base", octa(), [1.0, 0, 0], 2.0,
         Body("k", 20.0, shape=Cone(1.0, 2.0)), [0, 0, -1.0], 0.5, True),
        ("ellipsoid-ellipsoid", Body("e", 200.0, shape=Ellipsoid(1.0, 2.0, 3.0)), [0, 0, 1.0], 3.0,
         Body("e2", 20.0, shape=Ellipsoid(0.5, 1.0, 1.5)), [-1.0, 0, 0], 0.5, True),
        ("surface point-mesh face", Body("p", 200.0, shape=Box(1.0, 1.0, 1.0), surface_points=[[0, 0, 3.0]]),
         [0, 0, 1.0], 3.0, octa(), face[0], face[1], True),
    ]


PAIR_CASES = _pair_cases()


@pytest.mark.parametrize("case", PAIR_CASES, ids=[c[0] for c in PAIR_CASES])
def test_every_shape_pair_collides_head_on_at_its_support_distances(device, case):
    """A and B meet head-on along the line of their centres, each presenting a body axis whose support
    distance is known in closed form (semi-axis, radius, half-length, apex 3h/4 or base h/4, half edge,
    a mesh vertex, a surface point): contact when the centres are h_A + h_B apart, normal A -> B along the
    line, the contact point h_A from A's centre (unique unless faces or a side line meet flat) — and the
    stand-alone time_of_impact on the same states agrees."""
    _, a, u_a, h_a, b, u_b, h_b, unique = case
    m_a = turn_to(u_a, [-1.0, 0.0, 0.0])  # A presents u_a to B, which comes from reference -x
    m_b = None if u_b is None else turn_to(u_b, [1.0, 0.0, 0.0])
    sim, speed, ref, _ = encounter(a, m_a, np.zeros(3), ball=b, config=config(), device=device, ball_to_ref=m_b)
    log = run_logged(sim)
    assert sim.collision_count >= 1 and (log["id_a"][0], log["id_b"][0]) == (0, 1)
    t_hit = T_MEET - (h_a + h_b) / speed
    normal = -ref[:, 0]
    assert log["time"][0] == pytest.approx(t_hit, abs=1e-6)  # 7.5 mm along the path
    assert np.allclose(log["normal"][0], normal, atol=1e-5)
    free, _, _, _ = encounter(a, m_a, np.zeros(3), ball=b, device=device, ball_to_ref=m_b)
    t0 = t_hit - 2e-3
    free.run(t0)
    toi = standalone([a, b], free, t0, 4e-3)
    assert toi.status == "hit" and log["time"][0] == pytest.approx(toi.time, abs=1e-7)
    free.run(toi.time - t0)
    centre = free.state()["r"][0]
    lever = log["point"][0] - centre
    assert float(np.dot(lever, normal)) == pytest.approx(h_a, abs=1e-3)
    if unique:
        assert np.linalg.norm(lever - h_a * normal) < 1e-3


def test_a_mesh_part_separated_during_the_run_collides_as_its_mesh(device):
    """A composite (octahedron + cube) separates at t = 10 s without impulses; at T_MEET a ball meets the
    octahedron part head-on at its face: the part is registered with its own Body (the Mesh), so the
    contact is at the face (closed form h + R), not at its bounding box. The part's state at T_MEET is
    Kepler's from the separation (independent of the integrator)."""
    a, b, c = 2.0, 1.5, 1.0
    n_body, h = face_frame(a, b, c)
    e1 = -n_body
    e2 = np.cross([0.0, 0.0, 1.0], e1)
    e2 /= np.linalg.norm(e2)
    m = np.stack([e1, e2, np.cross(e1, e2)], axis=0)  # the octahedron's body -> reference, as above
    octa = Body("octahedron", 100.0, shape=octahedron(a, b, c))
    cube = Body("cube", 100.0, shape=Box(1.0, 1.0, 1.0))
    parent, children = composite_body("stack", [ChildPose(octa, [0.0, 0.0, 3.0]), ChildPose(cube, [0.0, 0.0, -3.0])])
    assert children[0].body is octa
    t_sep = 10.0
    # the octahedron part at T_MEET (the encounter's target state), its reference frame and attitude
    r_c, v_c = elements_to_state(7000e3, 0.0, 0.3, 0.0, 0.0, 0.0)
    _, v_ball = elements_to_state(7000e3, 0.0, 1.3, 0.0, 0.0, 0.0)
    rel = v_ball - v_c
    x = rel / np.linalg.norm(rel)
    z = np.cross(x, r_c)
    z /= np.linalg.norm(z)
    ref = np.stack([x, np.cross(z, x), z], axis=1)
    rot_c = ref @ m
    rot_p = rot_c @ quat_to_matrix(children[0].q_parent).T  # parent attitude making the part's rot_c
    r_cs, v_cs = kepler.propagate(r_c, v_c, t_sep - T_MEET, mu=MU)
    r_p0, v_p0 = kepler.propagate(r_cs - rot_p @ children[0].r_parent, v_cs, -t_sep, mu=MU)
    r_b0, v_b0 = kepler.propagate(r_c, v_ball, -T_MEET, mu=MU)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, collisions=config())
    sim.add(parent, r=r_p0, v=v_p0, q=matrix_to_quat(rot_p))
    ball = Body("ball", 10.0, shape=Sphere(BALL_RADIUS))
    sim.add(ball, r=r_b0, v=v_b0)
    sim.events.schedule(t_sep, "separation", [0], children=list(children))
    log = run_logged(sim)
    assert sim.population.obj_count == 4 and sim.geometry.body(2) is octa and sim.geometry.body(3) is cube
    hit = [k for k in range(len(log["time"])) if {int(log["id_a"][k]), int(log["id_b"][k])} == {1, 2}]
    assert hit, "the ball and the separated octahedron logged no collision"
    k = hit[0]
    speed = float(np.linalg.norm(rel))
    assert log["time"][k] == pytest.approx(T_MEET - (h + BALL_RADIUS) / speed, abs=1e-6)
    normal = rot_c @ n_body * (1.0 if int(log["id_a"][k]) == 2 else -1.0)  # A -> B
    assert np.allclose(log["normal"][k], normal, atol=1e-6)


def test_start_overlap_check_uses_the_true_shapes(device):
    """At the start of a run (overlap="reject"): a ball inside the octahedron's bounding box but clear of
    its face is no overlap; a ball around the cube's antenna tip is one, though the cube alone is clear."""
    a, b, c = 2.0, 1.5, 1.0
    n_body, h = face_frame(a, b, c)
    radius = 0.3
    r0, v0 = elements_to_state(7000e3, 0.0, 0.3, 0.0, 0.0, 0.0)
    corner = np.array([a, b, c])
    centre = corner - (2 * h - radius - 0.1) * n_body  # towards the corner, 0.1 m beyond the face plane
    assert float(np.dot(centre, n_body)) == pytest.approx(h + radius + 0.1)  # clear of the octahedron
    assert np.all(np.abs(centre) + radius < corner)  # the whole ball lies inside the bounding box
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, collisions=config())
    sim.add(Body("octahedron", 200.0, shape=octahedron(a, b, c)), r=r0, v=v0)
    sim.add(Body("ball", 1.0, shape=Sphere(radius)), r=r0 + centre, v=v0)
    sim.run(10.0)
    assert sim.collision_count == 0
    boxed = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, collisions=config())
    boxed.add(Body("box", 200.0, shape=Box(2 * a, 2 * b, 2 * c)), r=r0, v=v0)  # the bounding box: refused
    boxed.add(Body("ball", 1.0, shape=Sphere(radius)), r=r0 + centre, v=v0)
    with pytest.raises(OverlapError, match="overlap"):
        boxed.run(10.0)
    sat = Body("sat", 500.0, shape=Box(1.0, 1.0, 1.0), surface_points=[[0.0, 0.0, 3.0]])
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, collisions=config())
    sim.add(sat, r=r0, v=v0)
    sim.add(Body("ball", 1.0, shape=Sphere(0.5)), r=r0 + [0.0, 0.0, 3.2], v=v0)
    with pytest.raises(OverlapError, match="overlap"):
        sim.run(10.0)


def test_a_spinning_mesh_meets_a_slow_ball_where_trimesh_says(device):
    """The octahedron spins about its body z (a principal axis: a steady spin) at 0.5 rad/s while a ball
    comes in at 2 m/s, so it turns by ~0.5 rad during the approach. Reference: trimesh's exact closest
    point of the rotating mesh to the ball's straight relative path, first distance = R by bisection."""
    trimesh = pytest.importorskip("trimesh")
    a, b, c = 2.0, 1.5, 1.0
    shape = octahedron(a, b, c)
    radius, speed, spin, t_meet = 0.5, 2.0, 0.5, 30.0
    r_a, v_a = elements_to_state(7000e3, 0.0, 0.3, 0.0, 0.0, 0.0)
    x = v_a / np.linalg.norm(v_a)  # the ball overtakes along the velocity, in the orbit plane
    z = np.cross(r_a, v_a)
    z /= np.linalg.norm(z)
    ref = np.stack([x, np.cross(z, x), z], axis=1)  # body axes at T_MEET - t_meet: the reference axes
    (ra0, va0), (rb0, vb0) = (kepler.propagate(r, v, -t_meet, mu=MU) for r, v in ((r_a, v_a), (r_a, v_a + speed * x)))
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=True, collisions=config())
    sim.add(Body("octahedron", 200.0, shape=shape), r=ra0, v=va0, q=matrix_to_quat(ref), omega=[0.0, 0.0, spin])
    sim.add(Body("ball", 1.0, shape=Sphere(radius)), r=rb0, v=vb0)
    sim.run(2 * t_meet, record_every=2 * t_meet)
    log = sim.collision_log
    assert sim.collision_count >= 1 and (log["id_a"][0], log["id_b"][0]) == (0, 1)
    mesh = shape.to_trimesh()

    def body_point(t):
        """Ball centre in the octahedron's body frame at t (straight relative path; the body turns by spin t)."""
        rel = -speed * (t_meet - t) * np.array([1.0, 0.0, 0.0])  # reference axes
        turn = np.array([[np.cos(spin * t), -np.sin(spin * t), 0], [np.sin(spin * t), np.cos(spin * t), 0], [0, 0, 1]])
        return turn.T @ rel

    triangles = mesh.triangles

    def closest(p):
        """Point of the mesh surface nearest p (trimesh's per-triangle closest points, the nearest of them)."""
        points = trimesh.triangles.closest_point(triangles, np.repeat(p[None], len(triangles), axis=0))
        return points[np.argmin(np.linalg.norm(points - p, axis=1))]

    def gap(t):
        p = body_point(t)
        return float(np.linalg.norm(p - closest(p))) - radius

    ts = np.arange(t_meet - 3.0, t_meet, 1e-3)
    k = next(i for i, t in enumerate(ts) if gap(t) <= 0.0)
    lo, hi = ts[k - 1], ts[k]
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) > 0.0 else (lo, mid)
    t_hit = hi
    assert log["time"][0] == pytest.approx(t_hit, abs=2e-5)  # 40 um along the path at 2 m/s
    p_body = body_point(t_hit)
    foot = closest(p_body)
    turn = ref @ np.array([[np.cos(spin * t_hit), -np.sin(spin * t_hit), 0],
                           [np.sin(spin * t_hit), np.cos(spin * t_hit), 0], [0, 0, 1]])
    normal = turn @ (p_body - foot) / np.linalg.norm(p_body - foot)
    assert np.allclose(log["normal"][0], normal, atol=1e-4)
    # the contact point from the octahedron's centre at the logged time (a collision-free run: the same
    # integration error, ~rtol x 7e6 m = 0.7 mm against Kepler, as the logged run)
    free = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=True)
    free.add(Body("octahedron", 200.0, shape=shape), r=ra0, v=va0, q=matrix_to_quat(ref), omega=[0.0, 0.0, spin])
    free.run(float(log["time"][0]))
    centre = free.state()["r"][0]
    assert np.linalg.norm(log["point"][0] - (centre + turn @ foot)) < 1e-4
    # the turn matters: the mesh held at the attitude it has 1 s before the contact would be met > 1 mm
    # of path (0.5 ms) away from the logged time
    def gap_held(t, angle=spin * (t_hit - 1.0)):
        rel = -speed * (t_meet - t) * np.array([1.0, 0.0, 0.0])
        turn_held = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
        p = turn_held.T @ rel
        return float(np.linalg.norm(p - closest(p))) - radius

    t_held = next(t for t in ts if gap_held(t) <= 0.0)
    assert abs(t_held - log["time"][0]) > 5e-4


def test_catastrophic_hit_on_a_mesh_breaks_it_up_from_its_real_body(device):
    """Cascade mode: a 10 kg ball at 7.5 km/s on a 200 kg octahedron (specific energy ~1.4e6 J/kg, far over
    the NASA threshold) is a break-up of the real Mesh body: the logged contact is at its face (time
    closed form as above), the fragments keep the pair's mass and are registered bare (their boxes)."""
    a, b, c = 2.0, 1.5, 1.0
    n_body, h = face_frame(a, b, c)
    e1 = -n_body
    e2 = np.cross([0.0, 0.0, 1.0], e1)
    e2 /= np.linalg.norm(e2)
    m = np.stack([e1, e2, np.cross(e1, e2)], axis=0)
    target = Body("octahedron", 200.0, shape=octahedron(a, b, c))
    ball = Body("ball", 10.0, shape=Sphere(BALL_RADIUS))
    sim, speed, _, _ = encounter(target, m, np.zeros(3), ball=ball, device=device)  # its initial states
    cascade_sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False,
                             collisions=config(), cascade=Cascade(lc_min=0.5))
    st = sim.state()
    for k, body in enumerate((target, ball)):
        cascade_sim.add(body, r=st["r"][k], v=st["v"][k], q=st["q"][k])
    log = run_logged(cascade_sim)
    assert (log["id_a"][0], log["id_b"][0]) == (0, 1)
    assert log["time"][0] == pytest.approx(T_MEET - (h + BALL_RADIUS) / speed, abs=1e-6)
    pop = cascade_sim.population
    assert cascade_sim.events.log()["kind"][0] == "collision_breakup" and pop.obj_count > 2
    active = pop.numpy("obj_active").astype(bool)
    assert not active[0] and not active[1]
    assert np.isclose(pop.numpy("obj_mass")[2:].sum(), 210.0, rtol=1e-12)
    assert all(cascade_sim.geometry.is_bare(i) for i in range(2, pop.obj_count))
