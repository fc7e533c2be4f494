"""USD export of a run: a recorder file (or dict) -> stage, and an in-run ``UsdSink``.

Stage layout (metersPerUnit = 1, upAxis Z: the axes are those of the run's frame, ECI or ECF)::

    /World                              Xform, the default prim
    /World/Bodies/<name>                named bodies: Xform with double-precision time-sampled
                                        xformOp:translate and xformOp:orient, visibility by ``active``
    /World/Bodies/<name>/shape          Sphere, Sphere scaled for an ellipsoid, Cylinder, Cone, Cube
                                        (scaled box) or Mesh, in the body frame
    /World/Population                   PointInstancer of every other object: time-sampled double
                                        xformOp:translate = centroid of the live objects, float32
                                        positions relative to it, orientationsf, invisibleIds
    /World/Population/Prototypes/*      unit sphere, cylinder, cone, cube, scaled per instance

Positions are written relative to a stage origin (default: the mean position of the first sample),
stored with the run's frame and first time in the root layer's customLayerData (keys
``avid_warp:stage_origin``, ``avid_warp:frame``, ``avid_warp:t_first``, ``avid_warp:complete``). The
population's float32 offsets are taken from its centroid at each time, so they stay as small as
the cloud (a 10 km cloud keeps 1 mm) wherever it orbits. Time code = (t - t_first) *
time_codes_per_second, and the stage's timeCodesPerSecond is that same value, so one stage second
is one simulated second. Objects that do not exist yet or are inactive are hidden (invisibleIds, or
the Xform's visibility).

Real geometry: a ``Mesh`` body is drawn as a USD Mesh (named: its ``shape`` prim; in the population:
one prototype ``Prototypes/mesh_<g>`` per distinct mesh body g, instanced at unit scale) and a named
body's ``surface_points`` as a Points prim ``<name>/surface_points``, whenever the run's geometry is
known: the in-run sink reads the simulation's ``GeometryTable`` (``sim.geometry``); a run file gives
it when it holds the ``geometry`` group (``avid_warp.geometry.FILE_GROUP``, written by
``GeometryTable.write_file``); a dict, under the key ``geometry``. ``shapes`` ({name or index: Shape})
still overrides a named body's shape. A file without that group has only shape ids and bounding-box
parameters: a mesh is then a box stand-in (attribute ``avid_warp:stand_in``).

Overwriting follows the recorder's rule: an existing stage is replaced only with ``overwrite=True``
(``avid-warp usd --force``), and only once the new stage is saved complete: it is written as
``<name>.partial<ext>`` beside the old one and moved over it (``os.replace``); a run that ends
incomplete leaves the old stage unchanged and its own as the partial file (``UsdSink.final_path``).
The in-run sink keeps the stage in memory and saves it when the run closes (complete or not): unlike
the HDF5 file, a killed process leaves no stage.
"""

import numbers
import os
import sys

import numpy as np

from .._deprecated import warn_renamed
from ..geometry import BARE, FILE_GROUP, mesh_of, points_of, read_file_arrays
from ..shapes import SHAPE_BOX, SHAPE_CONE, SHAPE_CYLINDER, SHAPE_ELLIPSOID, SHAPE_MESH, SHAPE_SPHERE, Mesh, Shape
from .output_files import OutputError, check_output_path, partial_path
from .output_files import os_error as _os_error, remove_stale as _remove_stale
from .recorder import convert_sample
from .run_file import open_run_file

DEFAULT_NAMED = 8
"""Number of objects drawn as named Xforms when ``named`` is not given (the first ones)."""

_THIN = 1e-3  # stand-in thickness of the rod and disc limits of a cylinder, relative to its size
_PROTOS = ("sphere", "cylinder", "cone", "box")
_PROTO_OF_SHAPE = {SHAPE_SPHERE: 0, SHAPE_ELLIPSOID: 0, SHAPE_CYLINDER: 1, SHAPE_CONE: 2, SHAPE_BOX: 3,
                   SHAPE_MESH: 3}
_EXTENSIONS = (".usd", ".usda", ".usdc")


def _require_pxr():
    try:
        from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt
    except ImportError as exc:  # pragma: no cover - usd-core is a declared dependency
        raise ImportError("USD export needs the pxr package: pip install usd-core") from exc
    return Gf, Sdf, Tf, Usd, UsdGeom, Vt


def _check_out_path(out_path):
    if not isinstance(out_path, (str, os.PathLike)):
        raise TypeError(f"out_path must be a str or os.PathLike, got {type(out_path).__name__}")
    path = os.fspath(out_path)
    if os.path.splitext(path)[1].lower() not in _EXTENSIONS:
        raise ValueError(f"out_path must end in one of {_EXTENSIONS} (.usdc/.usd: binary), got {path!r}")
    return path


def _check_tcps(value):
    x = float(value) if isinstance(value, numbers.Real) and not isinstance(value, bool) else None
    if x is None or not np.isfinite(x) or x <= 0.0:
        raise ValueError(f"time_codes_per_second must be a finite number > 0, got {value!r}")
    return x


def instance_scales(shape_id, shape_params):
    """Per-object (proto index (N,), scale of the unit prototype (N, 3) [m]) from shape ids and params."""
    shape_id = np.asarray(shape_id, dtype=np.int64)
    p = np.asarray(shape_params, dtype=np.float64).reshape(-1, 3)
    proto = np.full(shape_id.shape, 0, dtype=np.int32)
    scale = np.repeat(p[:, :1], 3, axis=1)  # sphere (r, r, r)
    for sid, index in _PROTO_OF_SHAPE.items():
        proto[shape_id == sid] = index
    ell = shape_id == SHAPE_ELLIPSOID
    scale[ell] = p[ell]
    round_ = (shape_id == SHAPE_CYLINDER) | (shape_id == SHAPE_CONE)
    radius = np.where(p[:, 0] > 0.0, p[:, 0], _THIN * p[:, 1])
    length = np.where(p[:, 1] > 0.0, p[:, 1], _THIN * p[:, 0])
    scale[round_] = np.stack([radius, radius, length], axis=1)[round_]
    box = shape_id == SHAPE_BOX
    scale[box] = p[box]
    mesh = shape_id == SHAPE_MESH
    scale[mesh] = 2.0 * p[mesh]  # mesh params are half-extents of its bounding box
    return proto, scale


def _resolve_named(named, names, n):
    """Indices (sorted, unique) of the named bodies: None -> the first DEFAULT_NAMED; an int K -> the
    first K; a sequence of names or indices."""
    if named is None:
        named = DEFAULT_NAMED
    if isinstance(named, numbers.Integral) and not isinstance(named, bool):
        if named < 0:
            raise ValueError(f"named must be >= 0 (a count), a name or index list, got {named!r}")
        return np.arange(min(int(named), n), dtype=np.int64)
    if isinstance(named, str):
        named = [named]
    out = []
    names = list(names)
    for item in named:
        if isinstance(item, str):
            hits = [i for i, name in enumerate(names) if name == item]
            if len(hits) != 1:
                raise ValueError(f"named entry {item!r} matches {len(hits)} objects (pass indices when names repeat)")
            out.append(hits[0])
        elif isinstance(item, numbers.Integral) and not isinstance(item, bool):
            if not 0 <= item < n:
                raise ValueError(f"named index must be in [0, {n}), got {item!r}")
            out.append(int(item))
        else:
            raise TypeError(f"named entries must be names (str) or indices (int), got {item!r}")
    return np.unique(np.asarray(out, dtype=np.int64))


class _StageWriter:
    """Builds the stage sample by sample; objects may be appended between samples."""

    def __init__(self, out_path, *, frame, named, shapes, stage_origin, time_codes_per_second, source=""):
        self.pxr = _require_pxr()
        _, _, _, Usd, UsdGeom, _ = self.pxr
        self.path = _check_out_path(out_path)
        self.tcps = _check_tcps(time_codes_per_second)
        self.frame = frame
        self.named_arg = named
        self.shapes = dict(shapes or {})
        self.origin = None if stage_origin is None else np.asarray(stage_origin, dtype=np.float64).reshape(3)
        if self.origin is not None and not np.all(np.isfinite(self.origin)):
            raise ValueError(f"stage_origin must be 3 finite numbers [m], got {stage_origin!r}")
        self.source = str(source)
        self.stage = Usd.Stage.CreateNew(self.path)
        self.stage.SetMetadata("metersPerUnit", 1.0)
        UsdGeom.SetStageUpAxis(self.stage, UsdGeom.Tokens.z)
        self.stage.SetTimeCodesPerSecond(self.tcps)
        self.stage.SetFramesPerSecond(self.tcps)
        world = UsdGeom.Xform.Define(self.stage, "/World")
        self.stage.SetDefaultPrim(world.GetPrim())
        UsdGeom.Scope.Define(self.stage, "/World/Bodies")
        self.n = 0
        self.named = None
        self.bodies = []  # (index, translate op, orient op, visibility attr)
        self.t_first = None
        self.codes = []
        self.centre = None
        self._instancer_objects_changed = False
        self.geometry = None  # GeometryTable.file_arrays of the run (None: shape ids and params only)
        self.mesh_protos = {}  # distinct body g -> prototype index of its mesh


    # -- objects ---------------------------------------------------------------------------------
    def set_objects(self, names, shape_id, shape_params, geometry=None):
        """All objects so far (arrays of length N >= previous N): define new named bodies, refresh
        the instancer's per-object arrays. ``geometry``: ``GeometryTable.file_arrays`` of the run (the
        real meshes and surface points), or None."""
        n = len(shape_id)
        if geometry is not None:
            self.geometry = geometry
        if self.named is None:
            self.named = _resolve_named(self.named_arg, names, n)
            self._define_instancer()
            used = set()
            for i in self.named:
                self.bodies.append(self._define_body(int(i), str(names[i]), int(shape_id[i]), shape_params[i], used))
        self.n = n
        self.inst = np.setdiff1d(np.arange(n, dtype=np.int64), self.named)
        self.proto, self.scale = instance_scales(np.asarray(shape_id)[self.inst], np.asarray(shape_params)[self.inst])
        if self.geometry is not None:  # a mesh object is an instance of its own mesh, at unit scale
            g = self._geom_index(self.inst)
            for k in np.flatnonzero(g >= 0):
                proto = self._mesh_proto(int(g[k]))
                if proto is not None:
                    self.proto[k] = proto
                    self.scale[k] = 1.0
        self._instancer_objects_changed = True

    def _geom_index(self, index):
        """Distinct-body index (or BARE) of objects ``index`` from the run's geometry."""
        obj_geom = self.geometry["obj_geom"]
        index = np.asarray(index, dtype=np.int64)
        out = np.full(index.shape, BARE, dtype=np.int64)
        inside = index < len(obj_geom)
        out[inside] = obj_geom[index[inside]]
        return out

    def _mesh_proto(self, g):
        """Prototype index of distinct body g's mesh (defined on first use), None if g is not a Mesh."""
        if g not in self.mesh_protos:
            mesh = mesh_of(self.geometry, g)
            if mesh is None:
                self.mesh_protos[g] = None
            else:
                path = f"/World/Population/Prototypes/mesh_{g}"
                self._define_shape(path, SHAPE_MESH, np.zeros(3), mesh=mesh)
                self.proto_targets.append(path)
                self.instancer.CreatePrototypesRel().SetTargets(self.proto_targets)
                self.mesh_protos[g] = len(self.proto_targets) - 1
        return self.mesh_protos[g]

    def _define_body(self, index, name, shape_id, params, used):
        _, Sdf, Tf, _, UsdGeom, _ = self.pxr
        label = Tf.MakeValidIdentifier(name)
        if label in used:
            label = f"{label}_{index}"
        used.add(label)
        xform = UsdGeom.Xform.Define(self.stage, f"/World/Bodies/{label}")
        prim = xform.GetPrim()
        prim.CreateAttribute("avid_warp:id", Sdf.ValueTypeNames.Int64).Set(index)
        prim.CreateAttribute("avid_warp:name", Sdf.ValueTypeNames.String).Set(name)
        translate = xform.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
        orient = xform.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
        shape = self.shapes.get(name, self.shapes.get(index))
        if shape is not None and not isinstance(shape, Shape):
            raise TypeError(f"shapes[{name!r}] must be an avid_warp Shape, got {type(shape).__name__}")
        mesh, points = None, None
        if self.geometry is not None:
            g = int(self._geom_index([index])[0])
            if g != BARE:
                mesh, points = mesh_of(self.geometry, g), points_of(self.geometry, g)
        self._define_shape(f"/World/Bodies/{label}/shape", shape_id, np.asarray(params, dtype=np.float64), shape,
                           mesh=mesh)
        if points is not None and len(points):
            self._define_points(f"/World/Bodies/{label}/surface_points", points)
        return index, translate, orient, xform.GetVisibilityAttr()

    def _define_points(self, path, points):
        """A body's surface points (antenna tips, panel corners) as a Points prim in the body frame; width
        2 % of their largest distance from the centre of mass."""
        _, _, _, Usd, UsdGeom, Vt = self.pxr
        geom = UsdGeom.Points.Define(self.stage, path)
        geom.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(points, dtype=np.float32)))
        width = 0.02 * float(np.max(np.linalg.norm(points, axis=1)))
        geom.CreateWidthsAttr(Vt.FloatArray.FromNumpy(np.full(len(points), max(width, 1e-3), dtype=np.float32)))
        geom.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(geom, Usd.TimeCode.Default()))
        return geom

    def _define_shape(self, path, shape_id, p, shape=None, mesh=None):
        """A geometry prim of the shape in the body frame (the Shape object wins over the id/params; a
        Mesh is drawn from the Shape, else from ``mesh`` = (vertices (V, 3) [m], faces (F, 3)))."""
        Gf, _, _, Usd, UsdGeom, Vt = self.pxr
        if shape is not None:
            shape_id, p = shape.shape_id, np.asarray(shape.params, dtype=np.float64)
        stage = self.stage
        if shape_id == SHAPE_MESH and isinstance(shape, Mesh):
            mesh = (shape.vertices_body, shape.faces)
        elif shape is not None:
            mesh = None
        if shape_id == SHAPE_MESH and mesh is not None:
            vertices, faces = mesh
            geom = UsdGeom.Mesh.Define(stage, path)
            geom.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(vertices, dtype=np.float32)))
            faces = np.asarray(faces, dtype=np.int32)
            geom.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
            geom.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.reshape(-1)))
            geom.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        elif shape_id == SHAPE_SPHERE:
            geom = UsdGeom.Sphere.Define(stage, path)
            geom.CreateRadiusAttr(float(p[0]))
        elif shape_id == SHAPE_ELLIPSOID:
            geom = UsdGeom.Sphere.Define(stage, path)
            geom.CreateRadiusAttr(1.0)
            geom.AddScaleOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*p))
        elif shape_id in (SHAPE_CYLINDER, SHAPE_CONE):
            _, scale = instance_scales([shape_id], [p])
            cls = UsdGeom.Cylinder if shape_id == SHAPE_CYLINDER else UsdGeom.Cone
            geom = cls.Define(stage, path)
            geom.CreateRadiusAttr(float(scale[0, 0]))
            geom.CreateHeightAttr(float(scale[0, 2]))
            geom.CreateAxisAttr(UsdGeom.Tokens.z)
            if shape_id == SHAPE_CONE:  # USD's cone is centred on its mid-height; ours on its centroid
                geom.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(0.0, 0.0, 0.25 * scale[0, 2]))
        else:  # box, or the bounding box of a mesh whose Shape was not given
            _, scale = instance_scales([shape_id], [p])
            geom = UsdGeom.Cube.Define(stage, path)
            geom.CreateSizeAttr(1.0)
            geom.AddScaleOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*scale[0]))
            if shape_id == SHAPE_MESH:
                geom.GetPrim().CreateAttribute("avid_warp:stand_in", self.pxr[1].ValueTypeNames.Bool).Set(True)
        geom.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(geom, Usd.TimeCode.Default()))
        return geom

    def _define_instancer(self):
        _, _, _, _, UsdGeom, _ = self.pxr
        inst = UsdGeom.PointInstancer.Define(self.stage, "/World/Population")
        self.inst_translate = inst.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
        unit = np.array([1.0, 1.0, 1.0])
        UsdGeom.Scope.Define(self.stage, "/World/Population/Prototypes")
        targets = self.proto_targets = []
        for k, name in enumerate(_PROTOS):
            sid = (SHAPE_SPHERE, SHAPE_CYLINDER, SHAPE_CONE, SHAPE_BOX)[k]
            path = f"/World/Population/Prototypes/{name}"
            params = unit if sid == SHAPE_BOX else np.array([1.0, 1.0, 0.0])
            self._define_shape(path, sid, params)
            targets.append(path)
        inst.CreatePrototypesRel().SetTargets(targets)
        self.instancer = inst

    # -- samples ---------------------------------------------------------------------------------
    def add(self, t, position, quaternion, active):
        """One output time: position (N, 3) [m] in the stage frame, quaternion (N, 4) body -> frame,
        active (N,) bool; N equals the objects given to ``set_objects``."""
        Gf, _, _, Usd, UsdGeom, _ = self.pxr
        position = np.asarray(position, dtype=np.float64)
        finite = np.all(np.isfinite(position), axis=1) & np.all(np.isfinite(quaternion), axis=1)
        live = np.asarray(active, dtype=bool) & finite
        if self.t_first is None:
            self.t_first = float(t)
            if self.origin is None:
                self.origin = position[live].mean(axis=0) if live.any() else np.zeros(3)
        code = Usd.TimeCode((float(t) - self.t_first) * self.tcps)
        self.codes.append(code.GetValue())
        for index, translate, orient, visibility in self.bodies:
            if finite[index]:
                translate.Set(Gf.Vec3d(*(position[index] - self.origin)), code)
                x, y, z, w = (float(c) for c in quaternion[index])
                orient.Set(Gf.Quatd(w, x, y, z), code)
            visibility.Set(UsdGeom.Tokens.inherited if live[index] else UsdGeom.Tokens.invisible, code)
        self._add_instances(code, position, quaternion, live)

    def _add_instances(self, code, position, quaternion, live):
        Gf, _, _, _, _, Vt = self.pxr
        inst = self.instancer
        ids = self.inst
        if self._instancer_objects_changed:  # held until the population grows again
            inst.GetIdsAttr().Set(Vt.Int64Array.FromNumpy(ids), code)
            inst.GetProtoIndicesAttr().Set(Vt.IntArray.FromNumpy(self.proto), code)
            inst.GetScalesAttr().Set(Vt.Vec3fArray.FromNumpy(self.scale.astype(np.float32)), code)
            self._instancer_objects_changed = False
        pos = position[ids]
        alive = live[ids]
        if alive.any():
            self.centre = pos[alive].mean(axis=0)
        elif self.centre is None:
            self.centre = self.origin.copy()
        self.inst_translate.Set(Gf.Vec3d(*(self.centre - self.origin)), code)
        offsets = np.where(alive[:, None], pos - self.centre, 0.0).astype(np.float32)
        quat = np.where(alive[:, None], quaternion[ids], [0.0, 0.0, 0.0, 1.0]).astype(np.float32)
        inst.GetPositionsAttr().Set(Vt.Vec3fArray.FromNumpy(offsets), code)
        inst.GetOrientationsfAttr().Set(Vt.QuatfArray.FromNumpy(quat), code)  # (x, y, z, w) = GfQuatf layout
        inst.GetInvisibleIdsAttr().Set(Vt.Int64Array.FromNumpy(ids[~alive]), code)

    def save(self, complete=True):
        Gf = self.pxr[0]
        if self.codes:
            self.stage.SetStartTimeCode(min(self.codes))
            self.stage.SetEndTimeCode(max(self.codes))
        origin = self.origin if self.origin is not None else np.zeros(3)
        layer = self.stage.GetRootLayer()
        layer.customLayerData = {
            "avid_warp:stage_origin": Gf.Vec3d(*origin), "avid_warp:frame": self.frame,
            "avid_warp:t_first": float(self.t_first if self.t_first is not None else 0.0),
            "avid_warp:complete": bool(complete), "avid_warp:source": self.source,
        }
        self.stage.Save()
        return self.path


# ---------------------------------------------------------------------------------------------
# export from a recorder file or a dict


def _rows_from_file(path):
    """(objects dict, frame, iterator of (t, position, quaternion, active)) streaming a recorder file."""
    f = open_run_file(path)
    objects = {"name": f["objects/name"].asstr()[:], "shape_id": f["objects/shape_id"][:],
               "shape_params": f["objects/shape_params"][:]}
    if FILE_GROUP in f:  # the real meshes and surface points (GeometryTable.write_file)
        objects["geometry"] = read_file_arrays(f[FILE_GROUP])
    frame = str(f.attrs["system"] if "system" in f.attrs else f.attrs["frame"])  # "frame": version 1
    rows = int(f.attrs["complete_rows"])

    def rows_iter():
        try:
            for k in range(rows):
                yield float(f["t"][k]), f["position"][k], f["q"][k] if "q" in f else f["quaternion"][k], f["active"][k]
        finally:
            f.close()

    return objects, frame, rows_iter()


def _rows_from_dict(data):
    if hasattr(data, "VARIABLES") and hasattr(data, "names"):  # an in-memory sim.Trajectory
        data = {"t": data.t, "position": data.position, "q": data.q, "active": data.active,
                "name": data.names, "frame": data.frame}
    if "q" not in data and "quaternion" in data:  # a version-1 dict
        warn_renamed("run dict key 'quaternion'", "'q'")
        data = {**data, "q": data["quaternion"]}
    for key in ("t", "position", "q"):
        if key not in data:
            raise ValueError(f"run dict must hold {key!r} (see export_usd)")
    n = np.asarray(data["position"]).shape[1]
    meta = data.get("meta", {})
    frame = str(meta.get("system", meta.get("frame", data.get("frame", "ECI"))))
    get = lambda key, default: data[key] if key in data else default  # noqa: E731
    objects = {"name": np.asarray(get("name", [f"obj_{i}" for i in range(n)]), dtype=object),
               "shape_id": np.asarray(get("shape_id", np.zeros(n, dtype=np.int32))),
               "shape_params": np.asarray(get("shape_params", np.tile([1.0, 0.0, 0.0], (n, 1)))),
               "geometry": None if data.get("geometry") is None else read_file_arrays(data["geometry"])}
    t = np.asarray(data["t"], dtype=np.float64)
    active = np.asarray(get("active", np.ones((len(t), n), dtype=bool)))
    rows = ((float(t[k]), data["position"][k], data["q"][k], active[k]) for k in range(len(t)))
    return objects, frame, rows


def export_usd(run_path_or_dict, out_path, *, stage_origin=None, named=None, time_codes_per_second=1.0,
               shapes=None, overwrite=False):
    """Write a USD stage of a recorded run; returns the path written.

    run_path_or_dict:      a recorder file (streamed row by row) or a dict with t (T,), position (T, N, 3) [m],
                           q (T, N, 4) body -> frame and optionally active, name, shape_id, shape_params, meta,
                           geometry (``GeometryTable.file_arrays``) (e.g. ``read_run``'s result).
    out_path:              .usdc or .usd (binary) or .usda (text).
    stage_origin:          (3,) [m] subtracted from every position (default: mean of the first sample).
    named:                 bodies drawn as Xforms: an int K (the first K), or names/indices (default the
                           first ``DEFAULT_NAMED``); the others go to the PointInstancer.
    time_codes_per_second: time codes per simulated second (also the stage's timeCodesPerSecond).
    shapes:                optional {name or index: Shape} for named bodies (overrides the file's geometry;
                           needed to draw a Mesh from a file without the ``geometry`` group).
    overwrite:             replace an existing ``out_path`` (default False: FileExistsError), once the new
                           stage is saved (module docstring).
    The run's frame must be Cartesian ("ECI" or "ECF"); the stage's axes are that frame's.
    """
    out = _check_out_path(out_path)
    full = check_output_path(out, what="out_path", overwrite=overwrite)
    if isinstance(run_path_or_dict, (str, os.PathLike)):
        path = os.fspath(run_path_or_dict)
        objects, frame, rows = _rows_from_file(path)
        source = path
    elif hasattr(run_path_or_dict, "keys") or hasattr(run_path_or_dict, "VARIABLES"):
        objects, frame, rows = _rows_from_dict(run_path_or_dict)
        source = ""
    else:
        raise TypeError(f"run_path_or_dict must be a path or a dict, got {type(run_path_or_dict).__name__}")
    if frame not in ("ECI", "ECF"):
        raise ValueError(f"USD export needs positions in a Cartesian frame (ECI or ECF), the run has {frame!r}")
    work = partial_path(full) if os.path.lexists(full) else full
    _remove_stale(work)
    writer = _StageWriter(work, frame=frame, named=named, shapes=shapes, stage_origin=stage_origin,
                          time_codes_per_second=time_codes_per_second, source=source)
    writer.set_objects(objects["name"], objects["shape_id"], objects["shape_params"], objects.get("geometry"))
    for t, position, quaternion, active in rows:
        writer.add(t, position, quaternion, active)
    try:
        writer.save(complete=True)
    except (OSError, RuntimeError) as exc:  # pxr raises RuntimeError (Tf.ErrorException) on a full disk
        writer.stage = None
        _remove_stale(work)  # a stage cut mid-save is of no use; an earlier stage at out_path stays
        raise OutputError(*_os_error(exc), work, what="the USD stage") from exc
    writer.stage = None  # release the layer before its file is renamed
    if work != full:
        os.replace(work, full)
    return out


# ---------------------------------------------------------------------------------------------
# the in-run sink


class UsdSink:
    """``Simulation.run`` sink writing the USD stage during the run (saved at close).

    Arguments as ``export_usd``; ``frame`` ("ECI"/"ECF", default the simulation's) is the stage's
    frame. Objects appended during the run join the PointInstancer (named bodies are chosen at open).
    After close, ``final_path`` is where the stage is (``out_path``, or the partial file an incomplete
    run leaves beside an earlier stage); a failure to save raises ``avid_warp.io.recorder.OutputError``.
    """

    def __init__(self, out_path, *, frame=None, stage_origin=None, named=None, time_codes_per_second=1.0,
                 shapes=None, overwrite=False):
        self.out_path = _check_out_path(out_path)
        if frame is not None and str(frame).upper() not in ("ECI", "ECF"):
            raise ValueError(f"frame must be 'ECI', 'ECF' or None (the simulation's), got {frame!r}")
        if not isinstance(overwrite, bool):
            raise TypeError(f"overwrite must be a bool, got {type(overwrite).__name__}")
        self.overwrite = overwrite
        check_output_path(self.out_path, what="out_path", overwrite=overwrite)
        self.frame = None if frame is None else str(frame).upper()
        self._options = {"stage_origin": stage_origin, "named": named,
                         "time_codes_per_second": _check_tcps(time_codes_per_second), "shapes": shapes}
        self._writer = None
        self.work_path = None
        self.final_path = None

    def open(self, sim, meta):
        if self._writer is not None:
            raise RuntimeError("this UsdSink is already open; make one per run")
        full = check_output_path(self.out_path, what="out_path", overwrite=self.overwrite)
        self._sim = sim
        self._frame = self.frame or sim.frame
        self.work_path = partial_path(full) if os.path.lexists(full) else full
        try:
            _remove_stale(self.work_path)
            self._writer = _StageWriter(self.work_path, frame=self._frame, **self._options)
        except (OSError, RuntimeError) as exc:  # pxr reports a failed save as a RuntimeError (Tf.ErrorException)
            raise OutputError(*_os_error(exc), self.work_path, what="the USD stage") from exc
        self._refresh(sim.population.obj_count)

    def _refresh(self, n):
        pop = self._sim.population
        names = [pop.name(i) for i in range(n)]
        table = getattr(self._sim, "geometry", None)  # the real bodies (GeometryTable), when the simulation has them
        self._writer.set_objects(names, pop.numpy("obj_shape_id")[:n], pop.numpy("obj_shape_params")[:n],
                                 None if table is None else table.file_arrays(n))

    def write(self, t, sample):
        out = convert_sample(sample, t, src=self._sim.frame, dst=self._frame, earth=self._sim.earth)
        n = out["position"].shape[0]
        if n != self._writer.n:
            self._refresh(n)
        self._writer.add(t, out["position"], out["q"], out["active"])

    def close(self, complete):
        writer, self._writer = self._writer, None
        if writer is None:
            return
        try:
            writer.save(complete=complete)
        except (OSError, RuntimeError) as exc:
            self.final_path = self.work_path
            raise OutputError(*_os_error(exc), self.work_path, what="the USD stage") from exc
        writer.stage = None  # release the layer before its file is renamed
        full = os.path.abspath(self.out_path)
        if complete and self.work_path != full:
            os.replace(self.work_path, full)
            self.final_path = full
        else:
            self.final_path = self.work_path


# ---------------------------------------------------------------------------------------------
# command line: avid-warp usd RUN.h5 -o run.usdc


def _origin_arg(text):
    import argparse

    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"--origin must be x,y,z in metres, got {text!r}")
    return values


def add_usd_arguments(subparser):
    """Arguments of ``avid-warp usd`` on an argparse (sub)parser."""
    subparser.add_argument("run", help="recorder file (.h5) written by avid_warp.io.recorder.Recorder")
    subparser.add_argument("-o", "--output", default=None, help="output stage (.usdc/.usd/.usda; default RUN.usdc)")
    subparser.add_argument("--named", default=None,
                           help=f"bodies drawn as Xforms: a count K (the first K) or comma-separated names "
                                f"(default {DEFAULT_NAMED})")
    subparser.add_argument("--origin", type=_origin_arg, default=None,
                           help="stage origin x,y,z [m] (default: mean position of the first sample)")
    subparser.add_argument("--time-codes-per-second", type=float, default=1.0,
                           help="time codes per simulated second (default 1)")
    subparser.add_argument("--force", action="store_true",
                           help="replace an existing stage (kept until the new one is saved)")
    subparser.epilog = "exit codes: 0 written, 2 bad input (missing or foreign run file, existing output)"
    return subparser


def usd_main(args):
    """Run ``avid-warp usd`` from parsed ``args``; returns the exit code: 0 written, 2 bad input
    (missing or foreign run file, bad suffix, an existing stage without --force), 3 the stage could not
    be written, 130 interrupted (nothing is left but an earlier stage)."""
    named = args.named
    if named is not None:
        named = int(named) if named.strip().isdigit() else [s for s in named.split(",") if s]
    out = args.output or os.path.splitext(args.run)[0] + ".usdc"
    what = "output stage (-o / --output)"
    existed = os.path.lexists(out)
    try:
        open_run_file(args.run).close()  # clear messages before anything is created
        if os.path.splitext(out)[1].lower() not in _EXTENSIONS:
            raise ValueError(f"{what} must end in one of {_EXTENSIONS} (.usdc/.usd: binary), got {out!r}")
        check_output_path(out, what=what, overwrite=args.force, force="--force")
        path = export_usd(args.run, out, stage_origin=args.origin, named=named,
                          time_codes_per_second=args.time_codes_per_second, overwrite=args.force)
    except OutputError as exc:
        print(f"avid-warp usd: output write failed: {exc}", file=sys.stderr)
        return 3
    except OSError as exc:  # FileExistsError: the message is in strerror
        print(f"avid-warp usd: error: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as exc:
        print(f"avid-warp usd: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # export_usd wrote to the partial file beside an earlier stage, or to out itself when there was none
        _remove_stale(partial_path(out) if existed else out)
        print("\navid-warp usd: interrupted; no stage written" + (" (the earlier one is kept)" if existed else ""),
              file=sys.stderr)
        return 130
    print(f"wrote {path}")
    return 0


__all__ = ["export_usd", "UsdSink", "add_usd_arguments", "usd_main", "instance_scales", "DEFAULT_NAMED"]
