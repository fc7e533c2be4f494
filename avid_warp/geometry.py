"""The true geometry of every object of a simulation: which ``Body`` (shape, mesh, surface points) each
object id is, kept once per distinct body, and its packed form on the device for the contact kernels.

Many objects share one Body (``Simulation.add_many(body, ...)`` of a million copies): the table keeps
each distinct Body once (by identity) and, per object, an int32 index into that list (``obj_geom``),
grown by doubling, so a population of 1e6 copies of one Body costs one Body and 4 MB of indices.

An object registered "bare" (``register_bare``; or never registered, e.g. appended to the population
directly) has no Body here: its geometry is exactly the population's ``obj_shape_id`` /
``obj_shape_params`` with no surface points. That is the case of break-up fragments (boxes) and of
remnants (the parent's shape scaled; a mesh parent's remnant is already its box). ``body_of(sim, id)``
rebuilds such an object's Body from the population.

``device_arrays(device)`` packs the geometry for the narrow phase and time of impact of
``avid_warp.kernels.contact`` with ``avid_warp.collision.contact.pack_geometry`` (the one home of
the packing): a ``Mesh`` enters as the vertices of its convex hull, a Body's ``surface_points`` join
its shape's hull. See ``DeviceGeometry`` for the layout.

``file_arrays`` / ``write_file`` put the same geometry in a run file (group ``FILE_GROUP``, appended as
objects arrive; the recorder does it), so that a stage exported from the file (``io/usd.py``) draws the
real meshes and surface points; ``read_file_arrays``, ``mesh_of`` and ``points_of`` read it back.
"""

import numbers
from typing import NamedTuple

import numpy as np

from .bodies import Body
from .collision.contact import pack_geometry
from .device import init_warp, pick_device
from .kernels import ids
from .shapes import shape_from_params

BARE = -1
"""``obj_geom`` value of an object without a registered Body: the population's shape id and
parameters are its whole geometry (no points)."""


class DeviceGeometry(NamedTuple):
    """Packed geometry on one device (Warp arrays), from ``GeometryTable.device_arrays``.

    Per distinct body g in [0, G) (G >= 1: a placeholder row when no Body is registered):

    * ``geom_shape_id``        shape id (``kernels/ids.py`` SHAPE_*), shape (G,), int32.
    * ``geom_shape_params``    shape parameters [m] (meaning per shape in kernels/shapes.py; a mesh: the
                               half-extents of its body-frame bounding box), shape (G,), vec3d.
    * ``geom_pt_offset``       first row of the body's points in ``pt_body``, shape (G,), int32.
    * ``geom_pt_count``        number of its points (0: the bare shape), shape (G,), int32.
    * ``geom_bounding_radius`` largest distance of the body's surface (shape and points) from its
                               centre of mass [m], shape (G,), float64.
    * ``pt_body``              points in the BODY frame (centre of mass, principal axes) [m], shape
                               (max(P, 1),), vec3d: per body, a mesh's convex-hull vertices, then its
                               ``surface_points``; the support of an object with points is the max of its
                               shape's support (a mesh: the points only) and its points.

    Per object slot i in [0, capacity) (capacity >= obj_count, the population's ``obj_capacity``):

    * ``obj_geom``      index g into the ``geom_*`` rows, or ``BARE`` (-1): no Body registered, the
                        geometry is the population's ``obj_shape_id`` / ``obj_shape_params`` without
                        points (also every slot >= count), shape (capacity,), int32.
    * ``obj_pt_offset`` ``geom_pt_offset[obj_geom[i]]`` (0 for bare slots), shape (capacity,), int32.
    * ``obj_pt_count``  ``geom_pt_count[obj_geom[i]]`` (0 for bare slots), shape (capacity,), int32.

    With the population's ``obj_shape_id`` and ``obj_shape_params`` (equal to ``geom_shape_id`` /
    ``geom_shape_params`` of each registered object), ``obj_pt_offset``, ``obj_pt_count`` and
    ``pt_body`` are the five model arrays that ``kernels.contact.narrow_phase_kernel`` and
    ``time_of_impact_kernel`` take, indexed by object id, in their order:
    ``(pop.obj_shape_id, pop.obj_shape_params, g.obj_pt_offset, g.obj_pt_count, g.pt_body)``. A kernel
    that works per distinct body gathers through ``obj_geom`` instead.

    ``count``: objects registered (slots [0, count) are meaningful); ``capacity``: length of the
    per-object arrays.
    """

    geom_shape_id: object
    geom_shape_params: object
    geom_pt_offset: object
    geom_pt_count: object
    geom_bounding_radius: object
    pt_body: object
    obj_geom: object
    obj_pt_offset: object
    obj_pt_count: object
    count: int
    capacity: int


def _id(value, field):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ValueError(f"{field} must be an int >= 0, got {value!r}")
    return int(value)


class GeometryTable:
    """Object id -> the real ``Body`` it was added with, each distinct Body stored once.

    ``register(first_id, bodies)`` gives objects first_id, first_id + 1, ... their bodies;
    ``register_bare(first_id, n)`` marks n objects as having only the population's shape id and
    parameters. Ids are registered in increasing order; a gap (objects appended without registering)
    is bare. ``body(id)`` returns the Body as given; ``len(table)`` is the number of ids covered.
    """

    def __init__(self):
        self._bodies = []  # distinct bodies, in order of first registration
        self._where = {}  # id(Body) -> index in _bodies (Body hashes by identity; _bodies keeps it alive)
        self._index = np.full(16, BARE, dtype=np.int32)
        self._count = 0
        self._version = 0  # bumped on every change; device caches compare it
        self._packed = None  # pack_geometry of _bodies[:n_packed] (host), grown as bodies arrive
        self._n_packed = 0
        self._device = {}  # device name -> ((version, capacity), DeviceGeometry, distinct bodies packed in it)

    def __len__(self):
        return self._count

    @property
    def bodies(self):
        """The distinct registered bodies, in order of first registration (tuple of Body)."""
        return tuple(self._bodies)

    @property
    def obj_geom(self):
        """Per object, the index into ``bodies`` or ``BARE`` (-1), shape (len,), int32 (a read-only view)."""
        view = self._index[: self._count]
        view = view.view()
        view.setflags(write=False)
        return view

    def _reserve(self, n):
        if n > len(self._index):
            cap = len(self._index)
            while cap < n:
                cap *= 2
            grown = np.full(cap, BARE, dtype=np.int32)
            grown[: self._count] = self._index[: self._count]
            self._index = grown

    def _start(self, first_id, n):
        first_id = _id(first_id, "first_id")
        if first_id < self._count:
            raise ValueError(f"first_id must be >= {self._count} (ids [0, {self._count}) are registered), "
                             f"got {first_id}")
        self._reserve(first_id + n)
        return first_id

    def _slot(self, body):
        key = id(body)
        k = self._where.get(key)
        if k is None or self._bodies[k] is not body:
            k = len(self._bodies)
            self._bodies.append(body)
            self._where[key] = k
        return k

    def register(self, first_id, bodies, n=None):
        """Objects first_id .. first_id + N - 1 are ``bodies`` (a sequence of N Body, repeats welcome), or
        ``n`` copies of one Body (``bodies`` a Body). Returns the slice of the ids."""
        if isinstance(bodies, Body):
            n = 1 if n is None else _id(n, "n")
            first_id = self._start(first_id, n)
            self._index[first_id: first_id + n] = self._slot(bodies)
        else:
            if isinstance(bodies, (str, bytes)) or not hasattr(bodies, "__iter__"):
                raise TypeError(f"bodies must be a Body or a sequence of Body, got {type(bodies).__name__}")
            bodies = list(bodies)
            if n is not None and n != len(bodies):
                raise ValueError(f"n must be len(bodies) = {len(bodies)} for a sequence, got {n!r}")
            for i, b in enumerate(bodies):
                if not isinstance(b, Body):
                    raise TypeError(f"bodies[{i}] must be a Body, got {type(b).__name__}")
            n = len(bodies)
            first_id = self._start(first_id, n)
            self._index[first_id: first_id + n] = [self._slot(b) for b in bodies]
        self._count = first_id + n
        self._version += 1
        return slice(first_id, first_id + n)

    def register_bare(self, first_id, n):
        """Objects first_id .. first_id + n - 1 have no Body: the population's shape id and parameters are
        their geometry (break-up fragments). Returns the slice of the ids."""
        n = _id(n, "n")
        first_id = self._start(first_id, n)
        self._index[first_id: first_id + n] = BARE
        self._count = first_id + n
        self._version += 1
        return slice(first_id, first_id + n)

    def _checked(self, obj_id):
        i = _id(obj_id, "id") if not isinstance(obj_id, np.integer) else int(obj_id)
        if not 0 <= i < self._count:
            raise IndexError(f"id must be in [0, {self._count}) (registered objects), got {obj_id!r}")
        return i

    def is_bare(self, obj_id):
        """True when object ``obj_id`` has no registered Body (see ``register_bare``)."""
        return int(self._index[self._checked(obj_id)]) == BARE

    def body(self, obj_id):
        """The Body object ``obj_id`` was registered with (the very object: shape incl. Mesh, surface
        points). A bare object has none: LookupError (``body_of(sim, id)`` rebuilds it)."""
        k = int(self._index[self._checked(obj_id)])
        if k == BARE:
            raise LookupError(f"object {obj_id} has no registered Body (registered bare: its geometry is the "
                              "population's shape id and parameters; use avid_warp.geometry.body_of(sim, id))")
        return self._bodies[k]

    # -- device ------------------------------------------------------------------------------------------
    def _pack(self):
        """Host packing of every distinct body (pack_geometry of the bodies not packed yet, appended)."""
        if self._packed is None:
            self._packed = {"shape_id": np.zeros(0, np.int32), "shape_params": np.zeros((0, 3)),
                            "pt_offset": np.zeros(0, np.int32), "pt_count": np.zeros(0, np.int32),
                            "points": np.zeros((0, 3)), "bounding_radius": np.zeros(0)}
        if self._n_packed < len(self._bodies):
            new = pack_geometry(self._bodies[self._n_packed:])
            p = self._packed
            total = len(p["points"])
            points = new["points"][: int(new["pt_count"].sum())]
            self._packed = {
                "shape_id": np.concatenate([p["shape_id"], new["shape_id"]]),
                "shape_params": np.concatenate([p["shape_params"], new["shape_params"]]),
                "pt_offset": np.concatenate([p["pt_offset"], new["pt_offset"] + total]).astype(np.int32),
                "pt_count": np.concatenate([p["pt_count"], new["pt_count"]]),
                "points": np.concatenate([p["points"], points]),
                "bounding_radius": np.concatenate([p["bounding_radius"], new["bounding_radius"]]),
            }
            self._n_packed = len(self._bodies)
        return self._packed

    def host_arrays(self, capacity=None):
        """The ``DeviceGeometry`` layout as NumPy arrays (same names, dtypes int32 / float64, vec3d as
        (., 3)), a dict; per-object arrays have ``capacity`` rows (default len, at least 1)."""
        capacity = max(self._count, 1) if capacity is None else _id(capacity, "capacity")
        if capacity < self._count:
            raise ValueError(f"capacity must be >= {self._count} (registered objects), got {capacity}")
        p = self._pack()
        g = len(p["shape_id"])
        geom = {
            "geom_shape_id": p["shape_id"] if g else np.array([ids.SHAPE_SPHERE], np.int32),
            "geom_shape_params": p["shape_params"] if g else np.zeros((1, 3)),
            "geom_pt_offset": p["pt_offset"] if g else np.zeros(1, np.int32),
            "geom_pt_count": p["pt_count"] if g else np.zeros(1, np.int32),
            "geom_bounding_radius": p["bounding_radius"] if g else np.zeros(1),
            "pt_body": p["points"] if len(p["points"]) else np.zeros((1, 3)),
        }
        obj_geom = np.full(max(capacity, 1), BARE, dtype=np.int32)
        obj_geom[: self._count] = self._index[: self._count]
        real = obj_geom >= 0
        offset = np.zeros(len(obj_geom), dtype=np.int32)
        count = np.zeros(len(obj_geom), dtype=np.int32)
        offset[real] = geom["geom_pt_offset"][obj_geom[real]]
        count[real] = geom["geom_pt_count"][obj_geom[real]]
        return {**geom, "obj_geom": obj_geom, "obj_pt_offset": offset, "obj_pt_count": count}

    def device_arrays(self, device=None, *, capacity=None):
        """The packed geometry on ``device`` (``DeviceGeometry``), per-object arrays of ``capacity`` slots
        (pass the population's ``obj_capacity``; default len, at least 1). Cached per device: after a
        registration only the new objects' rows (and the distinct-body tables, when a new body came) are
        uploaded; another capacity uploads everything again."""
        wp = init_warp()
        dev = pick_device(device)
        capacity = max(self._count, 1) if capacity is None else max(_id(capacity, "capacity"), 1)
        if capacity < self._count:
            raise ValueError(f"capacity must be >= {self._count} (registered objects), got {capacity}")
        key = str(dev)
        cached = self._device.get(key)
        if cached is not None and cached[0] == (self._version, capacity):
            return cached[1]
        vec = {"geom_shape_params", "pt_body"}

        def upload(values, name):
            dtype = wp.vec3d if name in vec else wp.float64 if values.dtype == np.float64 else wp.int32
            return wp.array(np.ascontiguousarray(values), dtype=dtype, device=dev)

        if cached is None or cached[0][1] != capacity:
            host = self.host_arrays(capacity)  # packs every distinct body: _n_packed = len(_bodies)
            out = DeviceGeometry(**{name: upload(v, name) for name, v in host.items()}, count=self._count,
                                 capacity=capacity)
        else:  # ids only ever append: rows below the cached count are unchanged
            old = cached[1]
            p = self._pack()
            geom = {}
            if len(p["shape_id"]) != cached[2]:
                host = self.host_arrays(capacity)
                geom = {name: upload(host[name], name) for name in DeviceGeometry._fields if name.startswith("geom_")
                        or name == "pt_body"}
            lo, hi = old.count, self._count
            if hi > lo:
                idx = self._index[lo:hi]
                real = idx >= 0
                offset = np.zeros(hi - lo, dtype=np.int32)
                count = np.zeros(hi - lo, dtype=np.int32)
                offset[real] = p["pt_offset"][idx[real]]
                count[real] = p["pt_count"][idx[real]]
                for name, values in (("obj_geom", idx), ("obj_pt_offset", offset), ("obj_pt_count", count)):
                    wp.copy(getattr(old, name), upload(values, name), dest_offset=lo, count=hi - lo)
            out = old._replace(**geom, count=self._count)
        self._device[key] = ((self._version, capacity), out, self._n_packed)
        return out

    # -- file --------------------------------------------------------------------------------------------
    def file_arrays(self, count=None):
        """What a run file needs to draw (and rebuild) every registered body, as NumPy arrays (the
        ``FILE_GROUP`` datasets), CSR-packed per distinct body g in [0, G):

        obj_geom (count,) int32: per object the g of its Body, ``BARE`` (-1) without one (or past len);
        body_name (G,) str (object array); shape_id (G,) int32; shape_params (G, 3) float64 [m];
        mesh_vertex_offset (G + 1,) int64 and mesh_vertices (V, 3) float64: a Mesh body's vertices in
        its BODY frame [m] (rows offset[g]:offset[g + 1]; none for other shapes);
        mesh_face_offset (G + 1,) int64 and mesh_faces (F, 3) int64: its triangles, indices into its own
        vertex rows, wound outward; point_offset (G + 1,) int64 and surface_points (K, 3) float64 [m],
        body frame.
        """
        count = self._count if count is None else _id(count, "count")
        obj_geom = np.full(count, BARE, dtype=np.int32)
        m = min(count, self._count)
        obj_geom[:m] = self._index[:m]
        verts, faces, points = [], [], []
        for body in self._bodies:
            mesh = body.shape if body.shape_id == ids.SHAPE_MESH else None
            verts.append(np.zeros((0, 3)) if mesh is None else np.asarray(mesh.vertices_body, dtype=np.float64))
            faces.append(np.zeros((0, 3), np.int64) if mesh is None else np.asarray(mesh.faces, dtype=np.int64))
            points.append(np.zeros((0, 3)) if body.surface_points is None else np.asarray(body.surface_points))

        def csr(parts, dtype):
            offset = np.zeros(len(parts) + 1, dtype=np.int64)
            offset[1:] = np.cumsum([len(p) for p in parts])
            return offset, (np.concatenate(parts).astype(dtype) if parts else np.zeros((0, 3), dtype))

        v_off, v = csr(verts, np.float64)
        f_off, f = csr(faces, np.int64)
        p_off, p = csr(points, np.float64)
        return {
            "obj_geom": obj_geom, "body_name": np.array([b.name for b in self._bodies], dtype=object),
            "shape_id": np.array([b.shape_id for b in self._bodies], dtype=np.int32),
            "shape_params": np.array([b.shape_params for b in self._bodies], dtype=np.float64).reshape(-1, 3),
            "mesh_vertex_offset": v_off, "mesh_vertices": v, "mesh_face_offset": f_off, "mesh_faces": f,
            "point_offset": p_off, "surface_points": p,
        }


    def write_file(self, group, count=None):
        """Write ``file_arrays(count)`` into ``group`` (an h5py Group, e.g. ``f.require_group(FILE_GROUP)``),
        one resizable dataset per key, appending to what an earlier call wrote (bodies and ids only ever
        append, so a run's recorder calls this again whenever objects were added, without rewriting or
        leaving holes). The distinct-body tables are written before ``obj_geom``, so no object row ever
        names a body not yet in the file; ``obj_geom`` rows written past the registered ids (bare until
        registered) are rewritten by the next call."""
        import h5py  # lazy: only files need it (the recorder's dependency)

        arrays = self.file_arrays(count)
        n = len(arrays["obj_geom"])
        written = int(group.attrs.get("registered", 0))
        if "obj_geom" in group and n < group["obj_geom"].shape[0]:
            raise ValueError(f"count must be >= {group['obj_geom'].shape[0]} (objects already in the file), got {n}")
        for key in FILE_KEYS[1:] + FILE_KEYS[:1]:  # obj_geom last
            values = arrays[key]
            if key not in group:
                dtype = h5py.string_dtype() if key == "body_name" else values.dtype
                group.create_dataset(key, shape=(0,) + values.shape[1:], maxshape=(None,) + values.shape[1:],
                                     dtype=dtype, chunks=(1024,) + values.shape[1:])
            ds = group[key]
            start = min(ds.shape[0], written) if key == "obj_geom" else ds.shape[0]
            if len(values) > ds.shape[0]:
                ds.resize(len(values), axis=0)
            if len(values) > start:
                ds[start:] = values[start:]
        group.attrs["registered"] = min(n, self._count)
        group.attrs["meaning"] = ("each object's body geometry: obj_geom indexes the distinct bodies (-1: the "
                                  "population's shape id and params only); meshes and surface points in the body "
                                  "frame [m], CSR rows per body (avid_warp.geometry.GeometryTable.file_arrays)")


FILE_GROUP = "geometry"
"""Name of the run-file group holding ``GeometryTable.file_arrays`` (one dataset per key)."""

FILE_KEYS = ("obj_geom", "body_name", "shape_id", "shape_params", "mesh_vertex_offset", "mesh_vertices",
             "mesh_face_offset", "mesh_faces", "point_offset", "surface_points")
"""Datasets of ``FILE_GROUP`` (``GeometryTable.file_arrays``)."""


def read_file_arrays(group):
    """``GeometryTable.file_arrays`` read back from a run file's ``FILE_GROUP`` (an h5py Group or a dict):
    a dict of NumPy arrays; ValueError naming the missing datasets."""
    missing = [k for k in FILE_KEYS if k not in group]
    if missing:
        raise ValueError(f"the {FILE_GROUP!r} group of the run file lacks the dataset(s) {missing}")
    out = {k: np.asarray(group[k][()]) for k in FILE_KEYS}
    out["body_name"] = np.array([v.decode("utf-8") if isinstance(v, bytes) else str(v) for v in out["body_name"]],
                                dtype=object)
    return out


def mesh_of(arrays, g):
    """(vertices (V, 3) [m] body frame, faces (F, 3) int64) of distinct body ``g`` of ``file_arrays``,
    or None when that body is not a Mesh."""
    v0, v1 = int(arrays["mesh_vertex_offset"][g]), int(arrays["mesh_vertex_offset"][g + 1])
    f0, f1 = int(arrays["mesh_face_offset"][g]), int(arrays["mesh_face_offset"][g + 1])
    if v1 == v0:
        return None
    return arrays["mesh_vertices"][v0:v1], arrays["mesh_faces"][f0:f1]


def points_of(arrays, g):
    """Surface points (K, 3) [m] body frame of distinct body ``g`` of ``file_arrays`` (K may be 0)."""
    return arrays["surface_points"][int(arrays["point_offset"][g]): int(arrays["point_offset"][g + 1])]


def body_of(sim, obj_id):
    """The Body of object ``obj_id`` of simulation ``sim``: ``sim.geometry.body(id)`` (the real shape, a
    Mesh included, and its surface points) with the population's current name, mass and principal
    inertia (a mass change or a renamed block makes a new Body of the same geometry; otherwise the
    registered object itself). A bare object (fragments) is rebuilt from the population's shape id
    and parameters (``shapes.shape_from_params``), which are its whole geometry."""
    pop = sim.population
    i = int(obj_id)
    if not 0 <= i < pop.obj_count:
        raise IndexError(f"id must be in [0, {pop.obj_count}) (objects of the simulation), got {obj_id!r}")
    name = pop.name(i)
    mass = float(pop.obj_mass[i: i + 1].numpy()[0])
    inertia = np.array(pop.obj_inertia[i: i + 1].numpy()[0], dtype=np.float64)
    table = getattr(sim, "geometry", None)  # None: a simulation-like object without a table (all bare)
    if table is None or i >= len(table) or table.is_bare(i):
        shape = shape_from_params(int(pop.obj_shape_id[i: i + 1].numpy()[0]), pop.obj_shape_params[i: i + 1].numpy()[0])
        return Body(name, mass, shape=shape, inertia=inertia)
    body = table.body(i)
    if body.name == name and body.mass == mass and np.array_equal(body.inertia, inertia):
        return body
    return Body(name, mass, shape=body.shape, inertia=inertia, surface_points=body.surface_points)


__all__ = ["GeometryTable", "DeviceGeometry", "body_of", "BARE", "FILE_GROUP", "FILE_KEYS", "read_file_arrays",
           "mesh_of", "points_of"]
