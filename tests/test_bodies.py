"""Bodies and shapes: closed-form mass properties against trimesh, mesh frames, validation.

References are independent of avid_warp: trimesh's own mass properties (``volume``,
``center_mass``, ``moment_inertia`` with density = mass / volume) of fine meshes built here with
``trimesh.creation``, and textbook limit formulas. No Warp launches.
"""

import dataclasses
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from avid_warp import shapes
from avid_warp.bodies import INERTIA_REL_TOL, Body, angular_momentum, bodies_to_arrays, kinetic_energy
from avid_warp.shapes import Box, Cone, Cylinder, Ellipsoid, Mesh, Sphere

MASS = 3.7  # [kg]


def trimesh_props(mesh, mass):
    """(volume, centre of mass, inertia tensor about it) from trimesh, for a body of ``mass``."""
    mesh = mesh.copy()
    mesh.density = mass / mesh.volume
    return mesh.volume, np.asarray(mesh.center_mass), np.asarray(mesh.moment_inertia)


def fine_reference(shape):
    """Fine mesh of ``shape`` built independently with trimesh.creation, in the body-frame convention."""
    if isinstance(shape, Sphere):
        return trimesh.creation.icosphere(subdivisions=5, radius=shape.radius)
    if isinstance(shape, Ellipsoid):
        unit = trimesh.creation.icosphere(subdivisions=5)
        return trimesh.Trimesh(unit.vertices * [shape.a, shape.b, shape.c], unit.faces)
    if isinstance(shape, Cylinder):
        return trimesh.creation.cylinder(radius=shape.radius, height=shape.length, sections=1024)
    if isinstance(shape, Cone):
        mesh = trimesh.creation.cone(radius=shape.radius, height=shape.height, sections=1024)
        mesh.apply_translation([0.0, 0.0, -shape.height / 4.0])
        return mesh
    if isinstance(shape, Box):
        return trimesh.creation.box(extents=(shape.lx, shape.ly, shape.lz))
    raise AssertionError(shape)


# (shape, relative tolerance): an icosphere is inscribed (error ~ 4e-4 at 5 subdivisions), a
# 1024-gon loses (2 pi/1024)^2/6 = 6e-6 of a circle's area, a box mesh is exact.
BUILTINS = [
    (Sphere(0.8), 1e-3),
    (Ellipsoid(0.5, 1.2, 2.0), 1e-3),
    (Cylinder(0.4, 2.5), 2e-5),
    (Cylinder(1.5, 0.3), 2e-5),
    (Cone(0.6, 1.8), 2e-5),
    (Box(0.3, 1.1, 2.4), 1e-12),
]
IDS = [repr(s) for s, _ in BUILTINS]


@pytest.mark.parametrize("shape,rtol", BUILTINS, ids=IDS)
def test_builtin_mass_properties_match_trimesh(shape, rtol):
    volume, com, tensor = trimesh_props(fine_reference(shape), MASS)
    size = shape.bounding_radius()
    assert shape.volume == pytest.approx(volume, rel=2 * rtol)
    np.testing.assert_allclose(com, 0.0, atol=1e-9 * size)  # body origin = centre of mass
    # body axes are principal: the reference tensor is diagonal in them, in natural x, y, z order
    np.testing.assert_allclose(tensor - np.diag(np.diag(tensor)), 0.0, atol=1e-9 * np.max(tensor))
    np.testing.assert_allclose(shape.principal_inertia(MASS), np.diag(tensor), rtol=rtol)


@pytest.mark.parametrize("shape,rtol", BUILTINS, ids=IDS)
def test_to_trimesh_is_in_body_frame(shape, rtol):
    mesh = shape.to_trimesh()
    assert mesh.is_volume
    volume, com, tensor = trimesh_props(mesh, MASS)
    np.testing.assert_allclose(com, 0.0, atol=1e-9 * shape.bounding_radius())
    # default display meshes are coarser than the references (4 subdivisions, 64 sections)
    np.testing.assert_allclose(np.diag(tensor), shape.principal_inertia(MASS), rtol=max(rtol, 5e-3))
    assert np.max(np.linalg.norm(mesh.vertices, axis=1)) <= shape.bounding_radius() * (1 + 1e-12)


def test_cone_centre_of_mass_is_quarter_height_above_base():
    radius, height = 0.7, 2.2
    # any pyramid's centroid sits h/4 above its base, so the tessellated cone is exact here
    upright = trimesh.creation.cone(radius=radius, height=height, sections=256)  # base at z = 0
    assert upright.center_mass[2] == pytest.approx(height / 4.0, rel=1e-12)
    body = Cone(radius, height).to_trimesh()
    np.testing.assert_allclose(body.bounds[:, 2], [-height / 4.0, 3.0 * height / 4.0], rtol=1e-12)
    assert Cone(radius, height).bounding_radius() == pytest.approx(0.75 * height)
    flat = Cone(3.0, 1.0)  # base rim farther than the apex
    assert flat.bounding_radius() == pytest.approx(math.hypot(3.0, 0.25))


def test_rod_and_disc_limits():
    length, radius = 2.4, 0.9
    rod = Cylinder.rod(length)
    np.testing.assert_allclose(rod.principal_inertia(MASS), [MASS * length**2 / 12] * 2 + [0.0], rtol=1e-15)
    assert rod.params == (0.0, length, 0.0) and rod.volume == 0.0 and rod.is_rod
    assert rod.bounding_radius() == pytest.approx(length / 2)
    disc = Cylinder.disc(radius)
    expected = [MASS * radius**2 / 4, MASS * radius**2 / 4, MASS * radius**2 / 2]
    np.testing.assert_allclose(disc.principal_inertia(MASS), expected, rtol=1e-15)
    assert disc.params == (radius, 0.0, 0.0) and disc.is_disc
    assert disc.bounding_radius() == pytest.approx(radius)
    # the limits are the continuous ends of the ordinary cylinder family
    np.testing.assert_allclose(Cylinder(1e-5, length).principal_inertia(MASS), rod.principal_inertia(MASS), atol=1e-9)
    np.testing.assert_allclose(Cylinder(radius, 1e-5).principal_inertia(MASS), expected, rtol=1e-9)
    # a rod's points lie on its segment, a disc's on its face
    pts = rod.surface_points(50, seed=1)
    assert np.all(pts[:, :2] == 0.0) and np.all(np.abs(pts[:, 2]) <= length / 2)
    pts = disc.surface_points(50, seed=1)
    assert np.all(pts[:, 2] == 0.0) and np.all(np.hypot(pts[:, 0], pts[:, 1]) <= radius)
    # the trimesh stand-ins are thin but closed
    assert rod.to_trimesh().is_volume and disc.to_trimesh().is_volume


def _on_surface_residual(shape, p):
    """Distance-like residual of points ``p`` from the analytic surface of ``shape`` [m]."""
    x, y, z = p.T
    rho = np.hypot(x, y)
    if isinstance(shape, Sphere):
        return np.abs(np.linalg.norm(p, axis=1) - shape.radius)
    if isinstance(shape, Ellipsoid):
        return np.abs(np.sqrt((x / shape.a) ** 2 + (y / shape.b) ** 2 + (z / shape.c) ** 2) - 1.0)
    if isinstance(shape, Cylinder):
        r, half = shape.radius, shape.length / 2
        side = np.abs(rho - r) + np.maximum(np.abs(z) - half, 0.0)
        cap = np.abs(np.abs(z) - half) + np.maximum(rho - r, 0.0)
        return np.minimum(side, cap)
    if isinstance(shape, Cone):
        r, h = shape.radius, shape.height
        side = np.abs(rho - r * (0.75 * h - z) / h) + np.maximum(-0.25 * h - z, 0) + np.maximum(z - 0.75 * h, 0)
        base = np.abs(z + 0.25 * h) + np.maximum(rho - r, 0.0)
        return np.minimum(side, base)
    half = np.array(shape.params) / 2
    return np.abs(np.max(np.abs(p) / half, axis=1) - 1.0)


@pytest.mark.parametrize("shape,rtol", BUILTINS, ids=IDS)
def test_surface_points_lie_on_surface_and_are_seeded(shape, rtol):
    pts = shape.surface_points(500, seed=7)
    assert pts.shape == (500, 3)
    assert np.max(_on_surface_residual(shape, pts)) < 1e-12 * max(1.0, shape.bounding_radius())
    assert np.max(np.linalg.norm(pts, axis=1)) <= shape.bounding_radius() * (1 + 1e-12)
    np.testing.assert_array_equal(pts, shape.surface_points(500, seed=7))
    assert not np.allclose(pts, shape.surface_points(500, seed=8))


def _area_fraction(mesh, mask_fn):
    """Fraction of the area of ``mesh`` whose face centres satisfy ``mask_fn``."""
    areas = mesh.area_faces
    return areas[mask_fn(mesh.triangles_center)].sum() / areas.sum()


def _rho(p):
    return np.hypot(p[:, 0], p[:, 1])


# (shape, region, expected area fraction): None = measured on the fine reference mesh
UNIFORM_CASES = [
    (Ellipsoid(1.0, 1.5, 4.0), lambda p: np.abs(p[:, 2]) > 2.0, None),  # naive mapping: 0.50, truth 0.41
    (Cylinder(0.5, 3.0), lambda p: np.abs(p[:, 2]) > 1.5 - 1e-9, None),  # both caps
    # inner half-radius of the caps: 2 pi (r/2)^2 over the total 2 pi r L + 2 pi r^2
    (Cylinder(0.5, 3.0), lambda p: (np.abs(p[:, 2]) > 1.5 - 1e-9) & (_rho(p) < 0.25), 0.25 * 0.5 / (3.0 + 0.5)),
    (Cone(1.0, 0.5), lambda p: p[:, 2] < -0.125 + 1e-9, None),  # base
    # lateral band nearer the apex than half the slant: a quarter of the lateral area pi r s
    (Cone(1.0, 0.5), lambda p: p[:, 2] > 0.375 - 0.25 + 1e-9, 0.25 * math.sqrt(1.25) / (math.sqrt(1.25) + 1.0)),
    (Cylinder.disc(2.0), lambda p: _rho(p) < 1.0, 0.25),
    (Cylinder.rod(2.0), lambda p: p[:, 2] > 0.5, 0.25),
    (Box(0.5, 1.0, 3.0), lambda p: np.abs(p[:, 0]) > 0.25 - 1e-9, None),  # x faces
]


UNIFORM_IDS = ["ellipsoid", "cyl-caps", "cyl-inner-caps", "cone-base", "cone-apex", "disc", "rod", "box"]


@pytest.mark.parametrize("shape,region,expected", UNIFORM_CASES, ids=UNIFORM_IDS)
def test_surface_points_are_uniform_by_area(shape, region, expected):
    n = 20000
    if expected is None:
        expected = _area_fraction(fine_reference(shape), region)
    got = np.mean(region(shape.surface_points(n, seed=0)))
    assert abs(got - expected) < 5.0 * math.sqrt(expected * (1 - expected) / n)


def test_bounding_radius_of_builtins_matches_fine_mesh_extremes():
    for shape, _ in BUILTINS:
        far = np.max(np.linalg.norm(fine_reference(shape).vertices, axis=1))
        # the references carry the extreme points (rim, apex, corners), except the ellipsoid's
        rel = 1e-3 if isinstance(shape, Ellipsoid) else 1e-12
        assert far <= shape.bounding_radius() * (1 + 1e-12)
        assert far == pytest.approx(shape.bounding_radius(), rel=rel)


def test_shape_ids_and_params():
    assert [shapes.SHAPE_SPHERE, shapes.SHAPE_ELLIPSOID, shapes.SHAPE_CYLINDER, shapes.SHAPE_CONE,
            shapes.SHAPE_BOX, shapes.SHAPE_MESH] == [0, 1, 2, 3, 4, 5]
    assert Sphere(2.0).params == (2.0, 0.0, 0.0) and Sphere(2.0).shape_id == 0
    assert Ellipsoid(1, 2, 3).params == (1.0, 2.0, 3.0) and Ellipsoid(1, 2, 3).shape_id == 1
    assert Cylinder(1, 2).params == (1.0, 2.0, 0.0) and Cylinder(1, 2).shape_id == 2
    assert Cone(1, 2).params == (1.0, 2.0, 0.0) and Cone(1, 2).shape_id == 3
    assert Box(1, 2, 3).params == (1.0, 2.0, 3.0) and Box(1, 2, 3).shape_id == 4
    assert Mesh(trimesh.creation.box(extents=(1, 2, 3))).shape_id == 5


# ------------------------------------------------------------------------------------------ Mesh

EDGES = np.array([1.0, 2.0, 3.0])  # distinct moments, ascending order = edges 3, 2, 1 as body x, y, z
ROT = Rotation.from_euler("zyx", [0.7, -0.4, 1.9]).as_matrix()
OFFSET = np.array([12.0, -5.0, 3.5])


def _moved_box():
    mesh = trimesh.creation.box(extents=EDGES)
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = ROT, OFFSET
    return mesh.apply_transform(transform)


def _check_recovered_box(mesh_shape, tol):
    lx, ly, lz = EDGES
    box = np.array([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2]) * MASS / 12
    np.testing.assert_allclose(mesh_shape.principal_inertia(MASS), np.sort(box), rtol=tol)
    assert mesh_shape.volume == pytest.approx(lx * ly * lz, rel=tol)
    np.testing.assert_allclose(mesh_shape.com_mesh, OFFSET, atol=tol * 10)
    rot = mesh_shape.rot_mesh_to_body
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    # body x, y, z = box edges 3, 2, 1, i.e. the moved box's z, y, x axes (up to sign)
    for body_axis, box_axis in zip(range(3), (2, 1, 0)):
        assert abs(rot[body_axis] @ ROT[:, box_axis]) == pytest.approx(1.0, abs=tol)
    np.testing.assert_allclose(mesh_shape.params, [1.5, 1.0, 0.5], rtol=tol)
    np.testing.assert_allclose(np.abs(mesh_shape.vertices_body), np.tile([1.5, 1.0, 0.5], (8, 1)), rtol=tol)
    assert mesh_shape.bounding_radius() == pytest.approx(0.5 * np.linalg.norm(EDGES), rel=tol)


def test_mesh_from_trimesh_recovers_box():
    mesh = _moved_box()
    _check_recovered_box(Mesh(mesh), 1e-12)
    np.testing.assert_allclose(mesh.vertices, _moved_box().vertices)  # the source is not modified


def test_mesh_from_stl_file_recovers_box(tmp_path):
    path = tmp_path / "box.stl"
    _moved_box().export(path)
    _check_recovered_box(Mesh(path), 1e-6)  # STL stores float32 vertices
    _check_recovered_box(Mesh(str(path)), 1e-6)


def test_mesh_mass_properties_match_trimesh_on_irregular_solid():
    rng = np.random.default_rng(4)
    hull = trimesh.convex.convex_hull(rng.normal(size=(60, 3)) * [1.0, 2.0, 0.5] + [3.0, 1.0, -2.0])
    annulus = trimesh.creation.annulus(r_min=0.5, r_max=1.0, height=0.4, sections=64)  # not convex
    for source in (hull, annulus):
        volume, com, tensor = trimesh_props(source, MASS)
        shape = Mesh(source)
        assert shape.volume == pytest.approx(volume, rel=1e-12)
        np.testing.assert_allclose(shape.com_mesh, com, atol=1e-12)
        np.testing.assert_allclose(shape.principal_inertia(MASS), np.linalg.eigvalsh(tensor), rtol=1e-10)
        assert np.all(np.diff(shape.principal_inertia(MASS)) >= 0.0)
        # the body-frame mesh is centred and principal: trimesh sees a diagonal tensor
        body = shape.to_trimesh()
        _, com_b, tensor_b = trimesh_props(body, MASS)
        np.testing.assert_allclose(com_b, 0.0, atol=1e-12)
        np.testing.assert_allclose(tensor_b, np.diag(shape.principal_inertia(MASS)), atol=1e-10 * np.max(tensor))
        moved = source.copy().apply_transform(shape.mesh_to_body)
        np.testing.assert_allclose(moved.vertices, shape.vertices_body, atol=1e-12)
        pts = shape.surface_points(200, seed=3)
        np.testing.assert_array_equal(pts, shape.surface_points(200, seed=3))
        assert np.max(np.linalg.norm(pts, axis=1)) <= shape.bounding_radius() * (1 + 1e-12)


def test_mesh_axes_are_right_handed_for_any_orientation():
    for rot in Rotation.random(8, random_state=6).as_matrix():
        source = trimesh.creation.box(extents=EDGES)
        source.vertices = source.vertices @ rot.T
        assert np.linalg.det(Mesh(source).rot_mesh_to_body) == pytest.approx(1.0)


def test_mesh_surface_points_on_box_faces():
    shape = Mesh(_moved_box())
    pts = shape.surface_points(300, seed=2)
    half = np.array(shape.params)
    np.testing.assert_allclose(np.max(np.abs(pts) / half, axis=1), 1.0, atol=1e-9)


def test_mesh_rejects_open_inverted_and_bad_sources(tmp_path):
    box = trimesh.creation.box()
    open_box = trimesh.Trimesh(box.vertices, box.faces[1:])
    with pytest.raises(ValueError, match=r"Mesh\.source must be watertight.*open edge"):
        Mesh(open_box)
    inverted = box.copy()
    inverted.invert()
    with pytest.raises(ValueError, match=r"Mesh\.source volume must be > 0"):
        Mesh(inverted)
    faces = box.faces.copy()
    faces[0] = faces[0][::-1]
    with pytest.raises(ValueError, match=r"Mesh\.source faces must be wound consistently"):
        Mesh(trimesh.Trimesh(box.vertices, faces, process=False))
    vertices = box.vertices.copy()
    vertices[0, 1] = np.nan
    with pytest.raises(ValueError, match=r"Mesh\.source vertices must be finite, got .*nan"):
        Mesh(trimesh.Trimesh(vertices, box.faces, process=False))
    with pytest.raises(ValueError, match=r"Mesh\.source must be an existing mesh file.*missing\.stl"):
        Mesh(tmp_path / "missing.stl")
    with pytest.raises(TypeError, match=r"Mesh\.source"):
        Mesh(42)


# ------------------------------------------------------------------------------------------ Body


def test_body_defaults_from_shape():
    body = Body("panel", MASS, Box(0.1, 2.0, 1.0))
    np.testing.assert_allclose(body.inertia, Box(0.1, 2.0, 1.0).principal_inertia(MASS), rtol=0)
    assert body.surface_points is None
    assert body.bounding_radius == pytest.approx(0.5 * math.sqrt(0.01 + 4.0 + 1.0))
    assert body.shape_id == shapes.SHAPE_BOX and body.shape_params == (0.1, 2.0, 1.0)
    np.testing.assert_array_equal(body.principal_axes, np.eye(3))


def test_body_bounding_radius_with_surface_points():
    antenna = [[0.0, 0.0, 4.0], [0.3, 0.0, 0.0]]
    assert Body("sat", 1.0, Sphere(1.0), surface_points=antenna).bounding_radius == pytest.approx(4.0)
    inside = [[0.2, 0.1, -0.3]]
    assert Body("sat", 1.0, Sphere(1.0), surface_points=inside).bounding_radius == pytest.approx(1.0)
    mesh_body = Body("m", 1.0, Mesh(_moved_box()), surface_points=[[0.0, -6.0, 0.0]])
    assert mesh_body.bounding_radius == pytest.approx(6.0)


def test_body_inertia_given_as_principal_values_or_tensor():
    body = Body("b", MASS, Sphere(1.0), inertia=[2.0, 3.0, 4.0])
    np.testing.assert_array_equal(body.inertia, [2.0, 3.0, 4.0])
    # a rotated tensor: principal values recovered, tensor rebuilt from the kept axes
    moments = np.array([1.0, 2.0, 2.5])
    rot = Rotation.from_rotvec([0.4, -1.1, 0.8]).as_matrix()
    tensor = rot @ np.diag(moments) @ rot.T
    body = Body("b", MASS, Sphere(1.0), inertia=tensor)
    np.testing.assert_allclose(np.sort(body.inertia), moments, rtol=1e-12)
    axes = body.principal_axes
    np.testing.assert_allclose(axes @ np.diag(body.inertia) @ axes.T, tensor, atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)
    for rot in Rotation.random(20, random_state=5).as_matrix():  # always right-handed
        axes = Body("b", MASS, Sphere(1.0), inertia=rot @ np.diag(moments) @ rot.T).principal_axes
        assert np.linalg.det(axes) == pytest.approx(1.0)
    # a slightly rotated tensor keeps the natural x, y, z order (no sorting)
    small = Rotation.from_rotvec([0.0, 0.0, 1e-3]).as_matrix()
    body = Body("b", MASS, Box(1, 2, 3), inertia=small @ np.diag([3.0, 1.0, 3.5]) @ small.T)
    np.testing.assert_allclose(body.inertia, [3.0, 1.0, 3.5], rtol=1e-12)
    np.testing.assert_allclose(body.principal_axes, small, atol=1e-12)
    # the rod axis keeps a zero moment through the tensor path
    rod_tensor = np.diag(Cylinder.rod(2.0).principal_inertia(MASS))
    np.testing.assert_allclose(Body("rod", MASS, Cylinder.rod(2.0), inertia=rod_tensor).inertia, np.diag(rod_tensor))


def test_builtin_inertias_satisfy_triangle_inequality():
    for shape in [s for s, _ in BUILTINS] + [Cylinder.rod(1.0), Cylinder.disc(1.0), Mesh(_moved_box())]:
        i1, i2, i3 = shape.principal_inertia(1.0)
        assert i1 + i2 >= i3 * (1 - 1e-15) and i1 + i3 >= i2 and i2 + i3 >= i1


def test_triangle_inequality_enforced_with_tolerance():
    with pytest.raises(ValueError, match=r"Body\.inertia violates the triangle inequality.*3\.0"):
        Body("b", 1.0, Sphere(1.0), inertia=[1.0, 1.0, 3.0])
    with pytest.raises(ValueError, match=r"Body\.inertia violates the triangle inequality"):
        Body("b", 1.0, Sphere(1.0), inertia=np.diag([5.0, 1.0, 2.0]))
    with pytest.raises(ValueError, match=r"Body\.inertia violates"):
        Body("b", 1.0, Sphere(1.0), inertia=[1.0, 1.0, 2.0 * (1 + 10 * INERTIA_REL_TOL)])
    # at the limit (a flat plate) and within the rounding tolerance: accepted
    Body("b", 1.0, Sphere(1.0), inertia=[1.0, 1.0, 2.0])
    Body("b", 1.0, Sphere(1.0), inertia=[1.0, 1.0, 2.0 * (1 + 0.1 * INERTIA_REL_TOL)])


@pytest.mark.parametrize(
    "kwargs,error,pattern",
    [
        (dict(mass=0.0), ValueError, r"Body\.mass must be > 0, got 0\.0"),
        (dict(mass=-2.0), ValueError, r"Body\.mass must be > 0, got -2\.0"),
        (dict(mass=float("nan")), ValueError, r"Body\.mass must be finite, got .*nan"),
        (dict(mass=float("inf")), ValueError, r"Body\.mass must be finite, got .*inf"),
        (dict(inertia=[-1.0, 2.0, 2.0]), ValueError, r"Body\.inertia principal moments must be >= 0.*-1\.0"),
        (dict(inertia=[0.0, 0.0, 0.0]), ValueError, r"Body\.inertia must have a positive principal moment"),
        (dict(inertia=[1.0, float("nan"), 1.0]), ValueError, r"Body\.inertia must be finite, got .*nan"),
        (dict(inertia=[1.0, 2.0]), ValueError, r"Body\.inertia must have shape \(3,\) or \(3, 3\)"),
        (dict(inertia=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]), ValueError, r"Body\.inertia 3x3 tensor must be symmetric"),
        (dict(surface_points=[[0, 0, float("nan")]]), ValueError, r"Body\.surface_points must be finite, got .*nan"),
        (dict(surface_points=[1.0, 2.0, 3.0]), ValueError, r"Body\.surface_points must have shape"),
        (dict(surface_points=np.zeros((0, 3))), ValueError, r"Body\.surface_points must hold at least one point"),
        (dict(shape="sphere"), TypeError, r"Body\.shape must be a Shape.*'sphere'"),
        (dict(name=""), ValueError, r"Body\.name must not be empty"),
        (dict(name=7), TypeError, r"Body\.name must be a str, got 7"),
    ],
)
def test_body_bad_input_names_field(kwargs, error, pattern):
    args = dict(name="b", mass=1.0, shape=Sphere(1.0)) | kwargs
    with pytest.raises(error, match=pattern):
        Body(**args)


@pytest.mark.parametrize(
    "make,pattern",
    [
        (lambda: Sphere(0.0), r"Sphere\.radius must be > 0, got 0\.0"),
        (lambda: Sphere(-1.0), r"Sphere\.radius must be > 0, got -1\.0"),
        (lambda: Sphere(float("nan")), r"Sphere\.radius must be finite, got .*nan"),
        (lambda: Sphere(float("inf")), r"Sphere\.radius must be finite, got .*inf"),
        (lambda: Ellipsoid(1.0, 0.0, 1.0), r"Ellipsoid\.b must be > 0, got 0\.0"),
        (lambda: Ellipsoid(1.0, 1.0, float("nan")), r"Ellipsoid\.c must be finite, got .*nan"),
        (lambda: Cylinder(0.0, 1.0), r"Cylinder\.radius must be > 0, got 0\.0"),
        (lambda: Cylinder(1.0, 0.0), r"Cylinder\.length must be > 0, got 0\.0"),
        (lambda: Cylinder(-1.0, 1.0), r"Cylinder\.radius must be > 0, got -1\.0"),
        (lambda: Cylinder.rod(0.0), r"Cylinder\.rod length must be > 0, got 0\.0"),
        (lambda: Cylinder.rod(float("nan")), r"Cylinder\.rod length must be finite, got .*nan"),
        (lambda: Cylinder.disc(-1.0), r"Cylinder\.disc radius must be > 0, got -1\.0"),
        (lambda: Cone(0.0, 1.0), r"Cone\.radius must be > 0, got 0\.0"),
        (lambda: Cone(1.0, -2.0), r"Cone\.height must be > 0, got -2\.0"),
        (lambda: Box(1.0, 1.0, 0.0), r"Box\.lz must be > 0, got 0\.0"),
        (lambda: Box(float("nan"), 1.0, 1.0), r"Box\.lx must be finite, got .*nan"),
        (lambda: Sphere(1.0).principal_inertia(0.0), r"Sphere\.principal_inertia mass must be > 0, got 0\.0"),
        (lambda: Box(1, 1, 1).surface_points(0), r"Box\.surface_points n must be >= 1, got 0"),
        (lambda: Box(1, 1, 1).surface_points(5, seed=-1), r"Box\.surface_points seed must be >= 0, got -1"),
    ],
)
def test_shape_bad_input_names_field(make, pattern):
    with pytest.raises(ValueError, match=pattern):
        make()


def test_body_and_shapes_are_immutable():
    body = Body("b", 1.0, Box(1, 2, 3), surface_points=[[0, 0, 2]])
    with pytest.raises(dataclasses.FrozenInstanceError):
        body.mass = 2.0
    with pytest.raises(ValueError, match="read-only"):
        body.inertia[0] = 0.0
    with pytest.raises(ValueError, match="read-only"):
        body.surface_points[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        body.shape.lx = 4.0
    mesh = Mesh(_moved_box())
    with pytest.raises(AttributeError):
        mesh.volume = 1.0
    with pytest.raises(ValueError, match="read-only"):
        mesh.vertices_body[0, 0] = 0.0


def test_bodies_to_arrays():
    bodies = [
        Body("a", 2.0, Box(1, 2, 3)),
        Body("b", 1.5, Cylinder.rod(2.0), surface_points=[[0, 0, 3.0]]),
        Body("c", 0.5, Sphere(0.2), inertia=[1e-3, 2e-3, 2.5e-3]),
    ]
    arrays = bodies_to_arrays(bodies)
    assert arrays["mass"].shape == (3,) and arrays["mass"].dtype == np.float64
    assert arrays["inertia"].shape == (3, 3) and arrays["shape_params"].shape == (3, 3)
    assert arrays["shape_id"].dtype == np.int32
    np.testing.assert_array_equal(arrays["shape_id"], [shapes.SHAPE_BOX, shapes.SHAPE_CYLINDER, shapes.SHAPE_SPHERE])
    np.testing.assert_array_equal(arrays["mass"], [2.0, 1.5, 0.5])
    np.testing.assert_array_equal(arrays["inertia"][2], [1e-3, 2e-3, 2.5e-3])
    np.testing.assert_array_equal(arrays["shape_params"][1], [0.0, 2.0, 0.0])
    np.testing.assert_allclose(arrays["bounding_radius"], [0.5 * math.sqrt(14.0), 3.0, 0.2])
    empty = bodies_to_arrays([])
    assert empty["inertia"].shape == (0, 3) and empty["shape_id"].shape == (0,)
    with pytest.raises(TypeError, match=r"bodies\[1\] must be a Body"):
        bodies_to_arrays([bodies[0], "x"])


def test_kinetic_energy_and_angular_momentum():
    rng = np.random.default_rng(4)
    mass = rng.uniform(1.0, 5.0, 4)
    inertia = rng.uniform(0.5, 2.0, (4, 3))
    r, v, omega = rng.normal(size=(4, 3)), rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    q = Rotation.random(4, random_state=5).as_quat()  # x, y, z, w
    e = sum(0.5 * m * vi @ vi + 0.5 * wi @ (ii * wi) for m, ii, vi, wi in zip(mass, inertia, v, omega))
    assert kinetic_energy(mass, inertia, v, omega) == pytest.approx(e, rel=1e-14)
    assert kinetic_energy(2.0, (1.0, 2.0, 3.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)) == pytest.approx(2.0)
    about = np.array([0.3, -0.2, 0.1])
    rot = Rotation.from_quat(q).as_matrix()
    h = sum(np.cross(ri - about, m * vi) + R @ (ii * wi)
            for m, ii, ri, vi, wi, R in zip(mass, inertia, r, v, omega, rot))
    assert np.allclose(angular_momentum(mass, inertia, r, v, q, omega, about), h, rtol=1e-13, atol=1e-13)
    # the frame-axes form: tensors R I R^T and omega R w give the same momentum
    tensors = np.einsum("nij,nj,nkj->nik", rot, inertia, rot)
    h_frame = angular_momentum(mass, tensors, r, v, None, np.einsum("nij,nj->ni", rot, omega), about)
    assert np.allclose(h_frame, h, rtol=1e-13, atol=1e-13)


def test_shape_from_params_inverts_params():
    for shape in (Sphere(2.0), Ellipsoid(1, 2, 3), Cylinder(1, 2), Cylinder.rod(3.0), Cylinder.disc(0.5),
                  Cone(1, 2), Box(1, 2, 3)):
        back = shapes.shape_from_params(shape.shape_id, shape.params)
        assert back == shape and type(back) is type(shape) and back.params == shape.params
    assert shapes.shape_from_params(np.int32(shapes.SHAPE_BOX), np.array([1.0, 2.0, 3.0])) == Box(1, 2, 3)
    mesh = Mesh(trimesh.creation.box(extents=(1, 2, 3)))
    box = shapes.shape_from_params(mesh.shape_id, mesh.params)  # a mesh keeps only its half extents
    assert isinstance(box, Box) and box.params == tuple(2 * x for x in mesh.params)
    assert sorted(box.params) == pytest.approx([1.0, 2.0, 3.0])
    assert shapes.shape_from_params(shapes.SHAPE_MESH, (0.5, 1.0, 1.5)) == Box(1, 2, 3)
    with pytest.raises(ValueError, match="shape_id"):
        shapes.shape_from_params(6, (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="shape_id"):
        shapes.shape_from_params(True, (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="3 values"):
        shapes.shape_from_params(shapes.SHAPE_SPHERE, (1.0,))
