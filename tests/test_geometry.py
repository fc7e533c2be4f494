"""GeometryTable: each object's real Body, stored once per distinct body, and its packed device form."""

import tracemalloc

import numpy as np
import pytest

from avid_warp import Body, Simulation, Sphere
from avid_warp.collision.contact import narrow_phase, pack_geometry
from avid_warp.device import init_warp
from avid_warp.geometry import BARE, GeometryTable, body_of
from avid_warp.kernels import contact as kc
from avid_warp.shapes import Box, Cone, Cylinder, Mesh


def mesh_body(name="ico"):
    trimesh = pytest.importorskip("trimesh")
    return Body(name, 50.0, shape=Mesh(trimesh.creation.icosphere(subdivisions=1, radius=1.2)))


def test_a_million_copies_of_one_body_cost_one_body_and_an_int32_index():
    body = Body("sat", 100.0, shape=Box(1.0, 2.0, 3.0), surface_points=[[0.0, 0.0, 4.0]])
    table = GeometryTable()
    tracemalloc.start()
    table.register(0, body, n=10**6)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert len(table) == 10**6 and table.bodies == (body,)
    assert peak < 12 * 2**20  # the int32 index (4 MB at 2^20 slots) and one copy while doubling
    assert table.body(0) is body and table.body(999_999) is body
    assert table.obj_geom.dtype == np.int32 and not table.obj_geom.flags.writeable
    # a sequence repeating bodies keeps each distinct one once, in order of first appearance
    other = Body("ball", 1.0, shape=Sphere(0.5))
    table.register(10**6, [other, body, other] * 4)
    assert table.bodies == (body, other) and len(table) == 10**6 + 12
    assert table.body(10**6) is other and table.body(10**6 + 1) is body


def test_ids_in_order_gaps_are_bare_and_errors_name_the_field():
    a, b = Body("a", 1.0, shape=Sphere(1.0)), Body("b", 2.0, shape=Cone(1.0, 2.0))
    table = GeometryTable()
    assert table.register(0, [a, b]) == slice(0, 2)
    assert table.register_bare(2, 3) == slice(2, 5)
    table.register(7, a)  # ids 5, 6 were appended without a Body: bare
    assert len(table) == 8
    assert [table.is_bare(i) for i in range(8)] == [False, False, True, True, True, True, True, False]
    assert list(table.obj_geom) == [0, 1, BARE, BARE, BARE, BARE, BARE, 0]
    with pytest.raises(LookupError, match="no registered Body"):
        table.body(3)
    with pytest.raises(IndexError, match=r"id must be in \[0, 8\)"):
        table.body(8)
    with pytest.raises(ValueError, match="first_id must be >= 8"):
        table.register(5, a)
    with pytest.raises(TypeError, match=r"bodies\[1\] must be a Body"):
        table.register(8, [a, Sphere(1.0)])
    with pytest.raises(ValueError, match="n must be len"):
        table.register(8, [a, b], n=3)
    with pytest.raises(ValueError, match="first_id must be an int >= 0"):
        table.register(-1, a)
    assert len(table) == 8  # refused registrations changed nothing


def random_quaternions(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_device_arrays_drive_the_narrow_phase_kernel_as_the_standalone_api(device):
    """The packed table with the population's shape columns, handed to kernels.contact.narrow_phase_kernel
    indexed by object id, gives the distances, normals and points of the stand-alone narrow_phase on the
    real bodies (a mesh as its hull, surface points joining the shape) — and bare rows act as their shape."""
    wp = init_warp()
    ico = mesh_body()
    antenna = Body("antenna", 10.0, shape=Box(1.0, 1.0, 1.0), surface_points=[[0.0, 0.0, 2.5], [1.5, 0.0, 0.0]])
    ball = Body("ball", 1.0, shape=Sphere(0.7))
    rod = Body("rod", 1.0, shape=Cylinder(0.2, 3.0))
    per_object = [ico, ball, antenna, ico, rod, antenna, ball]  # ids 0..6; 7, 8 bare boxes (fragments)
    table = GeometryTable()
    table.register(0, per_object)
    table.register_bare(7, 2)
    bare = [Body("frag", 1.0, shape=Box(0.3, 0.4, 0.5)), Body("frag", 1.0, shape=Box(0.6, 0.2, 0.1))]
    everything = per_object + bare
    n = len(everything)
    geo = table.device_arrays(device, capacity=16)
    assert geo.capacity == 16 and geo.count == n and geo.obj_pt_count.shape == (16,)
    host = table.host_arrays(16)
    # the packing of the distinct bodies is pack_geometry's (one home)
    ref = pack_geometry(table.bodies)
    assert np.array_equal(host["geom_shape_id"], ref["shape_id"])
    assert np.array_equal(host["geom_pt_count"], ref["pt_count"])
    assert np.allclose(host["pt_body"], ref["points"][: ref["pt_count"].sum()], rtol=0, atol=0)
    assert np.array_equal(host["obj_pt_count"][7:], np.zeros(9, np.int32))
    assert table.device_arrays(device, capacity=16) is geo  # cached until the next registration

    rng = np.random.default_rng(3)
    r = rng.uniform(-2.0, 2.0, size=(n, 3))
    q = random_quaternions(rng, n)
    pa, pb = np.array([i for i in range(n) for j in range(i + 1, n)]), np.array([j for i in range(n)
                                                                                  for j in range(i + 1, n)])
    cols = pack_geometry(everything)  # what a Population holds: shape id and params per object
    dev = geo.obj_geom.device
    shape_id = wp.array(np.pad(cols["shape_id"], (0, 16 - n)), dtype=wp.int32, device=dev)
    params = wp.array(np.pad(cols["shape_params"], ((0, 16 - n), (0, 0))), dtype=wp.vec3d, device=dev)
    out = [wp.full(len(pa), np.nan, dtype=wp.float64, device=dev)] + [
        wp.full(len(pa), wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=dev) for _ in range(2)]
    wp.launch(kc.narrow_phase_kernel, dim=len(pa), device=dev, inputs=[
        shape_id, params, geo.obj_pt_offset, geo.obj_pt_count, geo.pt_body,
        wp.array(r, dtype=wp.vec3d, device=dev), wp.array(q, dtype=wp.quatd, device=dev),
        wp.array(pa.astype(np.int32), dtype=wp.int32, device=dev),
        wp.array(pb.astype(np.int32), dtype=wp.int32, device=dev), *out])
    dist, normal, point = (x.numpy() for x in out)
    ref_d, ref_n, ref_p = narrow_phase(everything, r, q, pa, pb, device=device)
    assert np.all(np.isfinite(dist))
    # same geometry, same kernel: equal to rounding (the points sit at other offsets of pt_body)
    assert np.allclose(dist, ref_d, rtol=0, atol=1e-12)
    assert np.allclose(normal, ref_n, rtol=0, atol=1e-9) and np.allclose(point, ref_p, rtol=0, atol=1e-9)
    assert np.min(dist) < 0 < np.max(dist)  # both overlapping and separated pairs were compared
    # a mesh is not its bounding box: the icosphere (radius 1.2) and a ball on the diagonal of its box
    d_diag, _, _ = narrow_phase([ico, ball], [[0.0, 0.0, 0.0], np.full(3, 1.6)], [[0, 0, 0, 1.0]] * 2, [0], [1])
    assert d_diag[0] == pytest.approx(np.sqrt(3) * 1.6 - 0.7 - 1.2, abs=0.08)  # icosphere facets: < 8 cm in


def test_registration_after_upload_refreshes_the_device_arrays(device):
    table = GeometryTable()
    table.register(0, Body("ball", 1.0, shape=Sphere(1.0)), n=3)
    first = table.device_arrays(device, capacity=4)
    assert list(first.obj_pt_count.numpy()) == [0, 0, 0, 0]
    table.register(3, Body("sat", 1.0, shape=Box(1, 1, 1), surface_points=[[0, 0, 2.0]]))
    second = table.device_arrays(device, capacity=4)
    assert second is not first and list(second.obj_pt_count.numpy()) == [0, 0, 0, 1]
    assert list(second.obj_geom.numpy()) == [0, 0, 0, 1]
    assert np.allclose(second.pt_body.numpy(), [[0, 0, 2.0]])
    assert np.allclose(second.geom_bounding_radius.numpy(), [1.0, 2.0])


def test_simulation_keeps_the_real_bodies_and_body_of_follows_mass_changes(device):
    """Needs Simulation.geometry registered in add/add_many (issue 13 interface 3)."""
    ico = mesh_body("ico")
    sat = Body("sat", 100.0, shape=Box(1.0, 1.0, 1.0), surface_points=[[0.0, 0.0, 3.0]])
    sim = Simulation(device=device, attitude=False)
    r = np.array([7.0e6, 0.0, 0.0])
    v = np.array([0.0, 7.5e3, 0.0])
    sim.add(ico, r=r, v=v)
    sim.add_many(sat, r=r + [[0, 10, 0], [0, 20, 0]], v=np.tile(v, (2, 1)), name="sats")
    assert len(sim.geometry) == 3 and sim.geometry.bodies == (ico, sat)
    assert sim.geometry.body(0) is ico and sim.geometry.body(2) is sat
    got = body_of(sim, 0)
    assert got is ico and isinstance(got.shape, Mesh)  # a Mesh stays a Mesh
    named = body_of(sim, 2)  # a block's objects are named sats_k: same geometry, that name
    assert named.name == "sats_1" and named.shape is sat.shape
    assert np.array_equal(named.surface_points, sat.surface_points)
    # the population's current mass and inertia (a mass change) with the registered geometry
    sim.population.update_rows("obj_mass", [1], [50.0])
    sim.population.update_rows("obj_inertia", [1], [sat.inertia * 0.5])
    changed = body_of(sim, 1)
    assert changed.mass == 50.0 and np.allclose(changed.inertia, sat.inertia * 0.5)
    assert changed.shape is sat.shape and changed.bounding_radius == sat.bounding_radius == 3.0


def test_body_of_rebuilds_bare_objects_from_the_population(device):
    sim = Simulation(device=device, attitude=False)
    sim.add(Body("ball", 1.0, shape=Sphere(1.0)), r=[7.0e6, 0, 0], v=[0, 7.5e3, 0])
    sl = sim.population.append(r=[[7.0e6, 5.0, 0]], v=[[0, 7.5e3, 0]], q=[0, 0, 0, 1.0], omega=[0, 0, 0.0],
                               mass=2.0, inertia=[0.1, 0.2, 0.25], shape_id=Box.shape_id,
                               shape_params=[0.3, 0.4, 0.5], bounding_radius=0.4, name="frag")
    frag = body_of(sim, sl.start)  # appended without a Body (a fragment): its shape is the population's
    assert isinstance(frag.shape, Box) and frag.shape.params == (0.3, 0.4, 0.5)
    assert frag.mass == 2.0 and np.allclose(frag.inertia, [0.1, 0.2, 0.25]) and frag.name == "frag"
    with pytest.raises(IndexError, match="id must be in"):
        body_of(sim, 5)



def test_incremental_uploads_equal_a_fresh_packing(device):
    """Registrations after an upload send only the new rows (and the body tables when a body is new);
    after each, every array equals the host packing, from an empty table (placeholder body row) on."""
    bodies = [Body("ball", 1.0, shape=Sphere(1.0)), mesh_body(),
              Body("sat", 1.0, shape=Box(1, 1, 1), surface_points=[[0, 0, 2.0], [0, 1.5, 0]])]
    table = GeometryTable()
    steps = [lambda: table.register_bare(0, 2), lambda: table.register(2, bodies[0], n=3),
             lambda: table.register(5, [bodies[1], bodies[0], bodies[2]]), lambda: table.register_bare(8, 1),
             lambda: table.register(10, bodies[2], n=2)]
    for step in [lambda: None] + steps:
        step()
        geo = table.device_arrays(device, capacity=32)
        host = table.host_arrays(32)
        assert geo.count == len(table)
        for name, values in host.items():
            got = getattr(geo, name).numpy()
            assert np.array_equal(got.reshape(values.shape), values), name
    assert list(table.obj_geom) == [BARE, BARE, 0, 0, 0, 1, 0, 2, BARE, BARE, 2, 2]


def test_write_file_appends_and_reads_back_what_the_table_holds(tmp_path):
    """Written as a recorder would, after each growth: the file always reads back as the table's
    file_arrays (ids registered after a write that covered them bare are rewritten); datasets are
    appended to, never deleted and made again (HDF5 would keep the old space)."""
    h5py = pytest.importorskip("h5py")
    from avid_warp.geometry import FILE_GROUP, FILE_KEYS, mesh_of, points_of, read_file_arrays

    ico = mesh_body()
    sat = Body("sat", 1.0, shape=Box(1, 1, 1), surface_points=[[0, 0, 2.0], [0, 1.5, 0]])
    table = GeometryTable()
    path = tmp_path / "geo.h5"
    steps = [(lambda: None, 0), (lambda: table.register(0, ico, n=2), 2), (lambda: table.register_bare(2, 3), 5),
             (lambda: None, 7),  # two objects appended without registering: written bare ...
             (lambda: table.register(5, [sat, ico]), 7),  # ... then registered: rewritten
             (lambda: table.register(7, sat, n=1000), 1007)]
    with h5py.File(path, "w") as f:
        group = f.require_group(FILE_GROUP)
        for step, count in steps:
            step()
            table.write_file(group, count=count)
            got = read_file_arrays(group)
            want = table.file_arrays(count)
            for key in FILE_KEYS:
                assert np.array_equal(got[key], want[key]), key
        with pytest.raises(ValueError, match="count must be >= 1007"):
            table.write_file(group, count=10)
    with h5py.File(path, "r") as f:
        arrays = read_file_arrays(f[FILE_GROUP])
    assert list(arrays["body_name"]) == ["ico", "sat"]
    assert list(arrays["obj_geom"][:8]) == [0, 0, BARE, BARE, BARE, 1, 0, 1]
    vertices, faces = mesh_of(arrays, 0)
    assert np.array_equal(vertices, ico.shape.vertices_body) and np.array_equal(faces, ico.shape.faces)
    assert mesh_of(arrays, 1) is None and np.array_equal(points_of(arrays, 1), sat.surface_points)
    assert len(points_of(arrays, 0)) == 0
