"""USD export: stage metadata, prim types, time samples, instance counts, positions to 1 mm at 7e6 m
(stage origin + centroid + float32 offsets, rebuilt with pxr's own transform code), invisibleIds."""

import argparse

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

pxr = pytest.importorskip("pxr")
from pxr import Usd, UsdGeom  # noqa: E402

import avid_warp  # noqa: E402
from avid_warp.io.recorder import Recorder, read_run  # noqa: E402
from avid_warp.io.usd import UsdSink, add_usd_arguments, export_usd, usd_main  # noqa: E402

from helpers import elements_to_state  # noqa: E402

SHAPES = [avid_warp.Sphere(1.0), avid_warp.Ellipsoid(1.0, 2.0, 3.0), avid_warp.Cylinder(0.5, 2.0),
          avid_warp.Cone(1.0, 2.0), avid_warp.Box(1.0, 2.0, 3.0)]
USD_TYPES = ["Sphere", "Sphere", "Cylinder", "Cone", "Cube"]


def cloud(device, n=7):
    """A tight cloud (offsets <= 2 km, <= 1 m/s) at 7,000 km: float32 alone would quantise it to 0.5 m."""
    sim = avid_warp.Simulation("ECI", avid_warp.GravityModel.point_mass(), device=device)
    r0, v0 = elements_to_state(7.0e6, 0.001, 0.9, 0.2, 0.1, 0.3)
    rng = np.random.default_rng(3)
    for i in range(n):
        q = rng.normal(size=4)
        sim.add(avid_warp.Body(f"d{i}", 2.0, shape=SHAPES[i % 5]), r=r0 + rng.uniform(-2e3, 2e3, 3),
                v=v0 + rng.uniform(-1.0, 1.0, 3), q=q / np.linalg.norm(q), omega=rng.normal(size=3) * 0.1)
    return sim


class Deactivate:
    """A sink that switches objects off after given output rows (stands in for re-entry or removal)."""

    def __init__(self, when):
        self.when = when  # row -> list of object indices
        self.k = 0

    def open(self, sim, meta):
        self.sim = sim

    def write(self, t, sample):
        off = self.when.get(self.k)
        if off:
            active = self.sim.population.numpy("obj_active")
            active[off] = 0
            self.sim.population.set_numpy("obj_active", active)
        self.k += 1

    def close(self, complete):
        pass


@pytest.fixture
def recorded(device, tmp_path):
    sim = cloud(device)
    path = tmp_path / "run.h5"
    sim.run(600.0, record_every=60.0, sinks=[Recorder(path), Deactivate({3: [1, 5]})])
    return path, read_run(path)


def world_positions(stage, prim_path, code):
    """Instance positions [m] in stage units rebuilt by pxr (instance transforms x instancer's world xform)."""
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath(prim_path))
    xforms = inst.ComputeInstanceTransformsAtTime(code, code, UsdGeom.PointInstancer.ExcludeProtoXform)
    world = UsdGeom.Xformable(inst).ComputeLocalToWorldTransform(code)
    mats = np.array([np.array(m * world) for m in xforms])  # row-vector convention: p' = p M
    return mats[:, 3, :3], mats[:, :3, :3]


def test_stage_from_recorder_file(recorded, tmp_path):
    path, run = recorded
    out = export_usd(path, tmp_path / "run.usdc", named=2, time_codes_per_second=2.0)
    with open(out, "rb") as f:
        assert f.read(8) == b"PXR-USDC"  # binary crate
    stage = Usd.Stage.Open(out)
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0 and UsdGeom.GetStageUpAxis(stage) == "Z"
    assert stage.GetTimeCodesPerSecond() == 2.0
    assert stage.GetStartTimeCode() == 0.0 and stage.GetEndTimeCode() == 1200.0
    data = stage.GetRootLayer().customLayerData
    origin = np.array(data["avid_warp:stage_origin"])
    np.testing.assert_allclose(origin, run["position"][0].mean(axis=0), rtol=0, atol=1e-9)
    assert data["avid_warp:frame"] == "ECI" and data["avid_warp:complete"]
    # named bodies: Xform + shape prim; double-precision time-sampled translate and orient
    for i, name in enumerate(["d0", "d1"]):
        xform = UsdGeom.Xform(stage.GetPrimAtPath(f"/World/Bodies/{name}"))
        assert xform and stage.GetPrimAtPath(f"/World/Bodies/{name}/shape").GetTypeName() == USD_TYPES[i]
        ops = xform.GetOrderedXformOps()
        assert [op.GetOpType() for op in ops] == [UsdGeom.XformOp.TypeTranslate, UsdGeom.XformOp.TypeOrient]
        assert all(op.GetPrecision() == UsdGeom.XformOp.PrecisionDouble for op in ops)
        live = run["active"][:, i]  # a removed object reads NaN: it gets no further transform samples
        assert ops[0].GetTimeSamples() == [2.0 * t for t, alive in zip(run["t"], live) if alive]
        for k, t in enumerate(run["t"]):
            if not live[k]:
                continue
            world = np.array(xform.ComputeLocalToWorldTransform(Usd.TimeCode(2.0 * t)))
            assert np.max(np.abs(world[3, :3] + origin - run["position"][k, i])) < 1e-6
            ref = Rotation.from_quat(run["q"][k, i]).as_matrix()
            assert np.max(np.abs(world[:3, :3].T - ref)) < 1e-12
    assert stage.GetPrimAtPath("/World/Bodies/d1/shape").GetAttribute("radius").Get() == 1.0  # unit, scaled
    # d1 was switched off after row 3: hidden from row 4 on
    vis = UsdGeom.Imageable(stage.GetPrimAtPath("/World/Bodies/d1")).GetVisibilityAttr()
    assert [vis.Get(Usd.TimeCode(2.0 * t)) for t in run["t"]] == ["inherited"] * 4 + ["invisible"] * 7
    # the population: one PointInstancer of the other 5
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Population"))
    assert inst.GetPositionsAttr().GetTimeSamples() == [2.0 * t for t in run["t"]]
    assert [p.GetTypeName() for p in stage.GetPrimAtPath("/World/Population/Prototypes").GetChildren()] == \
        ["Sphere", "Cylinder", "Cone", "Cube"]
    ids = np.array(inst.GetIdsAttr().Get(0.0))
    np.testing.assert_array_equal(ids, [2, 3, 4, 5, 6])
    np.testing.assert_array_equal(inst.GetProtoIndicesAttr().Get(0.0), [1, 2, 3, 0, 0])
    scales = np.array(inst.GetScalesAttr().Get(0.0))
    np.testing.assert_allclose(scales, [[0.5, 0.5, 2.0], [1.0, 1.0, 2.0], [1.0, 2.0, 3.0], [1.0, 1.0, 1.0],
                                        [1.0, 2.0, 3.0]])
    for k, t in enumerate(run["t"]):
        code = Usd.TimeCode(2.0 * t)
        assert len(inst.GetPositionsAttr().Get(code)) == 5
        assert list(inst.GetInvisibleIdsAttr().Get(code)) == ([] if k <= 3 else [5])
        pos, rot = world_positions(stage, "/World/Population", code)  # visible instances only
        shown = run["active"][k, ids]
        assert len(pos) == shown.sum()
        err = np.linalg.norm(pos + origin - run["position"][k, ids[shown]], axis=1)
        assert err.max() < 1e-3, err  # 1 mm at 7e6 m from float32 offsets
        ref = Rotation.from_quat(run["q"][k, ids[shown]]).as_matrix()
        rot = rot / scales[shown][:, :, None]  # row-vector M = S R^T: unscale the rows
        assert np.max(np.abs(np.swapaxes(rot, 1, 2) - ref)) < 1e-6
    # float32 positions taken absolutely would not keep 1 mm: the test is sensitive to the origin
    assert np.nanmax(np.abs(run["position"][-1] - run["position"][-1].astype(np.float32))) > 1e-2


def test_export_from_dict_with_origin_and_names(recorded, tmp_path):
    _, run = recorded
    origin = [7.0e6, 1.0e3, -2.0e3]
    out = export_usd(run, tmp_path / "run.usda", stage_origin=origin, named=["d4", 0])
    stage = Usd.Stage.Open(out)
    assert np.array_equal(np.array(stage.GetRootLayer().customLayerData["avid_warp:stage_origin"]), origin)
    assert stage.GetPrimAtPath("/World/Bodies/d4/shape").GetTypeName() == "Cube"
    assert stage.GetPrimAtPath("/World/Bodies/d0/shape").GetTypeName() == "Sphere"
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Population"))
    np.testing.assert_array_equal(inst.GetIdsAttr().Get(0.0), [1, 2, 3, 5, 6])
    assert list(inst.GetInvisibleIdsAttr().Get(600.0)) == [1, 5]
    code = Usd.TimeCode(600.0)
    pos, _ = world_positions(stage, "/World/Population", code)  # the visible 2, 3, 6
    assert np.max(np.linalg.norm(pos + origin - run["position"][-1, [2, 3, 6]], axis=1)) < 1e-3
    with pytest.raises(ValueError, match="named"):
        export_usd(run, tmp_path / "x.usda", named=["nope"])
    with pytest.raises(ValueError, match="out_path"):
        export_usd(run, tmp_path / "x.abc")


def test_usd_sink_in_run_with_a_growing_population_and_a_mesh(device, tmp_path):
    trimesh = pytest.importorskip("trimesh")
    sim = cloud(device, n=3)
    mesh = avid_warp.Mesh(trimesh.creation.icosphere(subdivisions=1, radius=0.7))
    sim.add(avid_warp.Body("hull", 5.0, shape=mesh), r=sim.state()["r"][0] + [50.0, 0, 0], v=sim.state()["v"][0])

    class Spawn:
        def open(self, sim, meta):
            self.sim, self.k = sim, 0

        def write(self, t, sample):
            if self.k == 1:
                self.sim.add(avid_warp.Body("frag", 0.1, shape=avid_warp.Sphere(0.1)),
                             r=sample["position"][0] + [5.0, 0, 0], v=sample["velocity"][0])
            self.k += 1

        def close(self, complete):
            pass

    out = tmp_path / "live.usdc"
    sink = UsdSink(out, named=["hull"], shapes={"hull": mesh}, frame="ECF")
    sim.run(300.0, integrator="rk4", dt=2.0, record_every=100.0, sinks=[sink, Spawn()], store=True)  # 0.2 rad a step
    stage = Usd.Stage.Open(str(out))
    shape = stage.GetPrimAtPath("/World/Bodies/hull/shape")
    assert shape.GetTypeName() == "Mesh"
    assert len(UsdGeom.Mesh(shape).GetPointsAttr().Get()) == len(mesh.vertices_body)
    assert stage.GetRootLayer().customLayerData["avid_warp:frame"] == "ECF"
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Population"))
    counts = [len(inst.GetPositionsAttr().Get(Usd.TimeCode(t))) for t in (0.0, 100.0, 200.0, 300.0)]
    assert counts == [3, 3, 4, 4]  # the fragment joins after the second sample
    assert inst.GetIdsAttr().GetTimeSamples() == [0.0, 200.0]
    np.testing.assert_array_equal(inst.GetIdsAttr().Get(300.0), [0, 1, 2, 4])


def test_cli_writes_binary_stage(recorded, tmp_path):
    path, _ = recorded
    parser = argparse.ArgumentParser()
    add_usd_arguments(parser)
    args = parser.parse_args([str(path), "--named", "3", "--origin", "7e6,0,0"])
    assert usd_main(args) == 0
    out = str(path)[:-3] + ".usdc"
    stage = Usd.Stage.Open(out)
    assert len(stage.GetPrimAtPath("/World/Bodies").GetChildren()) == 3
    assert tuple(stage.GetRootLayer().customLayerData["avid_warp:stage_origin"]) == (7e6, 0.0, 0.0)
    with pytest.raises(SystemExit):
        parser.parse_args([str(path), "--origin", "1,2"])


def true_shape_sim(device):
    """A named mesh hull, a named box with an antenna tip, and two mesh objects in the population."""
    trimesh = pytest.importorskip("trimesh")
    sim = cloud(device, n=2)
    hull = avid_warp.Mesh(trimesh.creation.icosphere(subdivisions=1, radius=0.7))
    tank = avid_warp.Mesh(trimesh.creation.capsule(height=2.0, radius=0.4))
    r0, v0 = sim.state()["r"][0], sim.state()["v"][0]
    sim.add(avid_warp.Body("hull", 5.0, shape=hull), r=r0 + [50.0, 0, 0], v=v0)
    sim.add(avid_warp.Body("sat", 5.0, shape=avid_warp.Box(1.0, 1.0, 1.0), surface_points=[[0, 0, 3.0], [2.0, 0, 0]]),
            r=r0 + [80.0, 0, 0], v=v0)
    sim.add_many(avid_warp.Body("tank", 3.0, shape=tank), r=r0 + [[0, 60.0, 0], [0, 90.0, 0]], v=np.tile(v0, (2, 1)))
    return sim, hull, tank


def check_true_shapes(stage, hull, tank):
    shape = stage.GetPrimAtPath("/World/Bodies/hull/shape")
    assert shape.GetTypeName() == "Mesh"
    points = np.array(UsdGeom.Mesh(shape).GetPointsAttr().Get())
    np.testing.assert_allclose(points, hull.vertices_body, rtol=0, atol=1e-6)  # float32 of the body frame
    faces = np.array(UsdGeom.Mesh(shape).GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    np.testing.assert_array_equal(faces, hull.faces)
    antenna = UsdGeom.Points(stage.GetPrimAtPath("/World/Bodies/sat/surface_points"))
    np.testing.assert_allclose(np.array(antenna.GetPointsAttr().Get()), [[0, 0, 3.0], [2.0, 0, 0]])
    assert stage.GetPrimAtPath("/World/Bodies/sat/shape").GetTypeName() == "Cube"
    # the population's tanks are instances of the tank's own mesh at unit scale, not scaled cubes
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Population"))
    targets = [str(p) for p in inst.GetPrototypesRel().GetTargets()]
    ids = np.array(inst.GetIdsAttr().Get(0.0))
    proto = np.array(inst.GetProtoIndicesAttr().Get(0.0))
    scales = np.array(inst.GetScalesAttr().Get(0.0))
    tanks = np.isin(ids, [4, 5])
    assert tanks.sum() == 2 and len(set(proto[tanks])) == 1
    tank_proto = stage.GetPrimAtPath(targets[proto[tanks][0]])
    assert tank_proto.GetTypeName() == "Mesh"
    np.testing.assert_allclose(np.array(UsdGeom.Mesh(tank_proto).GetPointsAttr().Get()), tank.vertices_body,
                               rtol=0, atol=1e-6)
    np.testing.assert_array_equal(scales[tanks], 1.0)
    # and the rest keep the built-in prototypes (a sphere and an ellipsoid: the unit sphere, scaled)
    assert set(proto[~tanks]) == {0} and stage.GetPrimAtPath(targets[0]).GetTypeName() == "Sphere"


def test_live_sink_draws_the_real_meshes_and_surface_points(device, tmp_path):
    """Needs Simulation.geometry (issue 13 interface 3): no ``shapes=`` given."""
    sim, hull, tank = true_shape_sim(device)
    out = tmp_path / "live.usda"
    sim.run(120.0, record_every=60.0, sinks=[UsdSink(out, named=["hull", "sat"])])
    check_true_shapes(Usd.Stage.Open(str(out)), hull, tank)


def test_export_from_a_file_draws_the_meshes_its_geometry_group_holds(device, tmp_path):
    """A run file with the ``geometry`` group (GeometryTable.write_file) draws the real meshes; without
    it (a file from before), a mesh is a box stand-in (the file has only the shape id and the bounding box)."""
    h5py = pytest.importorskip("h5py")
    from avid_warp.geometry import FILE_GROUP, GeometryTable

    sim, hull, tank = true_shape_sim(device)
    path = tmp_path / "run.h5"
    sim.run(120.0, record_every=60.0, sinks=[Recorder(path)])
    with h5py.File(path, "a") as f:  # as a file written before the recorder kept the geometry
        del f[FILE_GROUP]
    bare = export_usd(path, tmp_path / "bare.usda", named=["hull", "sat"])
    bare_stage = Usd.Stage.Open(str(bare))
    stand_in = bare_stage.GetPrimAtPath("/World/Bodies/hull/shape")
    assert stand_in.GetTypeName() == "Cube" and stand_in.GetAttribute("avid_warp:stand_in").Get() is True
    # the table of the same bodies, written as the recorder would
    table = GeometryTable()
    table.register_bare(0, 2)  # the cloud's built-in shapes: the population's columns say it all
    table.register(2, avid_warp.Body("hull", 5.0, shape=hull))
    table.register(3, avid_warp.Body("sat", 5.0, shape=avid_warp.Box(1.0, 1.0, 1.0),
                                     surface_points=[[0, 0, 3.0], [2.0, 0, 0]]))
    table.register(4, avid_warp.Body("tank", 3.0, shape=tank), n=2)
    with h5py.File(path, "a") as f:
        table.write_file(f.require_group(FILE_GROUP))
    out = export_usd(path, tmp_path / "real.usda", named=["hull", "sat"])
    check_true_shapes(Usd.Stage.Open(str(out)), hull, tank)


def test_recorder_file_carries_the_geometry_for_export(device, tmp_path):
    """The recorder writes the simulation's geometry (``/geometry``) and ``read_run`` returns it: the stage
    exported from the file, or from ``read_run``'s dict, draws the real meshes and surface points."""
    sim, hull, tank = true_shape_sim(device)
    path = tmp_path / "run.h5"
    sim.run(120.0, record_every=60.0, sinks=[Recorder(path)])
    run = read_run(path)
    assert run["geometry"] is not None and list(run["geometry"]["body_name"])[-3:] == ["hull", "sat", "tank"]
    for source, name in ((path, "file.usda"), (run, "dict.usda")):
        out = export_usd(source, tmp_path / name, named=["hull", "sat"])
        check_true_shapes(Usd.Stage.Open(str(out)), hull, tank)
