"""Shapes of rigid bodies: geometry, volume, principal inertia and bounding radius.

Every shape is expressed in its BODY FRAME: origin at the centre of mass, axes along the principal
axes of inertia (uniform density). The built-in shapes keep their symmetry axis along body z:
cylinder centred on the origin, cone with its apex at z = +3 h/4 and its base plane at z = -h/4
(the centroid of a cone lies a quarter of its height above the base). A ``Mesh`` is read in its own
frame and moved into the body frame by ``mesh_to_body``.

Shape ids are ``kernels/ids.py``'s (plain ints, so the host needs no Warp), re-exported here.
Each shape gives ``shape_id``, ``params`` (3 floats handed to the kernels, see kernels/shapes.py),
``volume`` [m^3], ``principal_inertia(mass)`` [kg m^2], ``bounding_radius()`` [m],
``surface_points(n, seed)`` [m] and ``to_trimesh()``, all in the body frame.
"""

import abc
from dataclasses import dataclass, field
import math
import numbers
import os

import numpy as np

from .kernels import ids
from .validation import as_float_array, positive

SHAPE_SPHERE = ids.SHAPE_SPHERE
SHAPE_ELLIPSOID = ids.SHAPE_ELLIPSOID
SHAPE_CYLINDER = ids.SHAPE_CYLINDER
SHAPE_CONE = ids.SHAPE_CONE
SHAPE_BOX = ids.SHAPE_BOX
SHAPE_MESH = ids.SHAPE_MESH
SHAPE_NAMES = dict(enumerate(ids.SHAPE_NAMES))
"""Name of each shape id, ``{0: "sphere", ...}`` (from ``kernels.ids.SHAPE_NAMES``)."""
"""Shape id -> name; ids equal the ``wp.constant`` values of ``avid_warp.kernels.shapes``."""


def _count(n, field):
    """A positive int (number of points)."""
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise TypeError(f"{field} must be an int, got {n!r}")
    if n < 1:
        raise ValueError(f"{field} must be >= 1, got {n!r}")
    return int(n)


def _rng(seed, field):
    """A NumPy generator from an int seed (every draw in avid_warp is seeded)."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"{field} must be an int, got {seed!r}")
    if seed < 0:
        raise ValueError(f"{field} must be >= 0, got {seed!r}")
    return np.random.default_rng(int(seed))


def _disc_points(rng, n, radius):
    """``n`` points uniform over a disc of ``radius`` [m] in the xy plane, shape (n, 2)."""
    rho = radius * np.sqrt(rng.random(n))  # area grows as rho^2
    phi = 2.0 * math.pi * rng.random(n)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi)], axis=-1)


def _pick(rng, n, areas):
    """Index of the surface patch of each of ``n`` points, drawn in proportion to ``areas``."""
    weights = np.asarray(areas, dtype=np.float64)
    return rng.choice(len(weights), size=n, p=weights / weights.sum())


class Shape(abc.ABC):
    """Interface of every shape; all quantities in the body frame and SI units."""

    shape_id = -1

    @property
    @abc.abstractmethod
    def params(self):
        """Three floats handed to the kernels (meaning per shape in kernels/shapes.py) [m]."""

    @property
    @abc.abstractmethod
    def volume(self):
        """Volume [m^3] (0 for the rod and disc limits of a cylinder)."""

    @abc.abstractmethod
    def _unit_inertia(self):
        """Principal inertia per unit mass [m^2], body axes, shape (3,)."""

    @abc.abstractmethod
    def bounding_radius(self):
        """Largest distance from the centre of mass to the surface [m]."""

    @abc.abstractmethod
    def _sample(self, rng, n):
        """``n`` surface points in the body frame [m], shape (n, 3)."""

    @abc.abstractmethod
    def to_trimesh(self):
        """A ``trimesh.Trimesh`` of the shape in the body frame [m]."""

    def principal_inertia(self, mass):
        """Principal moments of inertia [kg m^2] of a uniform body of ``mass`` [kg], shape (3,)."""
        m = positive(mass, f"{type(self).__name__}.principal_inertia mass")
        return m * self._unit_inertia()

    def surface_points(self, n, seed=0):
        """``n`` points on the surface, body frame [m], shape (n, 3); uniform by area, same ``seed`` -> same points."""
        name = type(self).__name__
        n = _count(n, f"{name}.surface_points n")
        return self._sample(_rng(seed, f"{name}.surface_points seed"), n)


@dataclass(frozen=True)
class Sphere(Shape):
    """Solid sphere of ``radius`` [m]."""

    radius: float
    shape_id = SHAPE_SPHERE

    def __post_init__(self):
        object.__setattr__(self, "radius", positive(self.radius, "Sphere.radius"))

    @property
    def params(self):
        return (self.radius, 0.0, 0.0)

    @property
    def volume(self):
        return 4.0 / 3.0 * math.pi * self.radius**3

    def _unit_inertia(self):
        return np.full(3, 0.4 * self.radius**2)

    def bounding_radius(self):
        return self.radius

    def _sample(self, rng, n):
        v = rng.normal(size=(n, 3))  # isotropic, so the directions are uniform on the sphere
        return self.radius * v / np.linalg.norm(v, axis=1, keepdims=True)

    def to_trimesh(self, *, subdivisions=4):
        import trimesh

        return trimesh.creation.icosphere(subdivisions=subdivisions, radius=self.radius)


@dataclass(frozen=True)
class Ellipsoid(Shape):
    """Solid ellipsoid with semi-axes ``a``, ``b``, ``c`` [m] along body x, y, z."""

    a: float
    b: float
    c: float
    shape_id = SHAPE_ELLIPSOID

    def __post_init__(self):
        for name in ("a", "b", "c"):
            object.__setattr__(self, name, positive(getattr(self, name), f"Ellipsoid.{name}"))

    @property
    def params(self):
        return (self.a, self.b, self.c)

    @property
    def volume(self):
        return 4.0 / 3.0 * math.pi * self.a * self.b * self.c

    def _unit_inertia(self):
        a2, b2, c2 = self.a**2, self.b**2, self.c**2
        return np.array([b2 + c2, a2 + c2, a2 + b2]) / 5.0

    def bounding_radius(self):
        return max(self.a, self.b, self.c)

    def _sample(self, rng, n):
        # Map unit-sphere points u to x = D u, D = diag(a, b, c). The area element grows by
        # abc |D^-1 u|, so accepting u with probability |D^-1 u| min(a, b, c) makes x uniform by area.
        axes = np.array([self.a, self.b, self.c])
        out = np.empty((0, 3))
        while len(out) < n:
            u = rng.normal(size=(2 * n, 3))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            accept = rng.random(2 * n) < np.linalg.norm(u / axes, axis=1) * axes.min()
            out = np.concatenate([out, u[accept] * axes])
        return out[:n]

    def to_trimesh(self, *, subdivisions=4):
        import trimesh

        mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
        return trimesh.Trimesh(mesh.vertices * [self.a, self.b, self.c], mesh.faces)


@dataclass(frozen=True)
class Cylinder(Shape):
    """Solid right circular cylinder along body z, centred on the centre of mass.

    ``radius`` and ``length`` [m] must be > 0; the thin-rod (radius 0) and flat-disc (length 0)
    limits exist only through ``Cylinder.rod(length)`` and ``Cylinder.disc(radius)``.
    """

    radius: float
    length: float
    _limit: bool = field(default=False, repr=False, compare=False)
    shape_id = SHAPE_CYLINDER

    def __post_init__(self):
        radius = positive(self.radius, "Cylinder.radius", allow_zero=self._limit)
        length = positive(self.length, "Cylinder.length", allow_zero=self._limit)
        if radius == 0.0 and length == 0.0:
            raise ValueError("Cylinder.radius and Cylinder.length cannot both be 0")
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "length", length)

    @classmethod
    def rod(cls, length):
        """Thin rod of ``length`` [m] along body z (radius 0): I = (m L^2/12, m L^2/12, 0)."""
        return cls(0.0, positive(length, "Cylinder.rod length"), _limit=True)

    @classmethod
    def disc(cls, radius):
        """Flat disc of ``radius`` [m] in the body xy plane (length 0): I = (m r^2/4, m r^2/4, m r^2/2)."""
        return cls(positive(radius, "Cylinder.disc radius"), 0.0, _limit=True)

    @property
    def is_rod(self):
        return self.radius == 0.0

    @property
    def is_disc(self):
        return self.length == 0.0

    @property
    def params(self):
        return (self.radius, self.length, 0.0)

    @property
    def volume(self):
        return math.pi * self.radius**2 * self.length

    def _unit_inertia(self):
        r2, l2 = self.radius**2, self.length**2
        transverse = (3.0 * r2 + l2) / 12.0
        return np.array([transverse, transverse, 0.5 * r2])

    def bounding_radius(self):
        return math.hypot(self.radius, 0.5 * self.length)

    def _sample(self, rng, n):
        r, half = self.radius, 0.5 * self.length
        if self.is_rod:
            return np.stack([np.zeros(n), np.zeros(n), rng.uniform(-half, half, n)], axis=-1)
        patch = _pick(rng, n, [2.0 * math.pi * r * self.length, math.pi * r * r, math.pi * r * r])
        phi = 2.0 * math.pi * rng.random(n)
        side = np.stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-half, half, n)], axis=-1)
        z_cap = np.where(patch == 1, half, -half)
        cap = np.concatenate([_disc_points(rng, n, r), z_cap[:, None]], axis=-1)
        return np.where((patch == 0)[:, None], side, cap)

    def to_trimesh(self, *, sections=64, thin_fraction=1e-3):
        """Mesh in the body frame; the rod and disc limits get a stand-in ``thin_fraction`` of their size thick."""
        import trimesh

        radius = self.radius if not self.is_rod else thin_fraction * self.length
        length = self.length if not self.is_disc else thin_fraction * self.radius
        return trimesh.creation.cylinder(radius=radius, height=length, sections=sections)


@dataclass(frozen=True)
class Cone(Shape):
    """Solid right circular cone of base ``radius`` and ``height`` [m]; apex at z = +3h/4, base at z = -h/4."""

    radius: float
    height: float
    shape_id = SHAPE_CONE

    def __post_init__(self):
        object.__setattr__(self, "radius", positive(self.radius, "Cone.radius"))
        object.__setattr__(self, "height", positive(self.height, "Cone.height"))

    @property
    def params(self):
        return (self.radius, self.height, 0.0)

    @property
    def volume(self):
        return math.pi * self.radius**2 * self.height / 3.0

    def _unit_inertia(self):
        # about the centroid: Izz = 3/10 m r^2, Ixx = Iyy = 3/20 m r^2 + 3/80 m h^2
        r2, h2 = self.radius**2, self.height**2
        transverse = 3.0 * r2 / 20.0 + 3.0 * h2 / 80.0
        return np.array([transverse, transverse, 0.3 * r2])

    def bounding_radius(self):
        return max(0.75 * self.height, math.hypot(self.radius, 0.25 * self.height))

    def _sample(self, rng, n):
        r, h = self.radius, self.height
        patch = _pick(rng, n, [math.pi * r * math.hypot(r, h), math.pi * r * r])
        # lateral surface: area within slant distance s of the apex grows as s^2
        t = np.sqrt(rng.random(n))
        phi = 2.0 * math.pi * rng.random(n)
        side = np.stack([r * t * np.cos(phi), r * t * np.sin(phi), 0.75 * h - h * t], axis=-1)
        base = np.concatenate([_disc_points(rng, n, r), np.full((n, 1), -0.25 * h)], axis=-1)
        return np.where((patch == 0)[:, None], side, base)

    def to_trimesh(self, *, sections=64):
        import trimesh

        mesh = trimesh.creation.cone(radius=self.radius, height=self.height, sections=sections)
        mesh.apply_translation([0.0, 0.0, -0.25 * self.height])  # trimesh puts the base at z = 0
        return mesh


@dataclass(frozen=True)
class Box(Shape):
    """Solid rectangular box with full edge lengths ``lx``, ``ly``, ``lz`` [m] along body x, y, z."""

    lx: float
    ly: float
    lz: float
    shape_id = SHAPE_BOX

    def __post_init__(self):
        for name in ("lx", "ly", "lz"):
            object.__setattr__(self, name, positive(getattr(self, name), f"Box.{name}"))

    @property
    def params(self):
        return (self.lx, self.ly, self.lz)

    @property
    def volume(self):
        return self.lx * self.ly * self.lz

    def _unit_inertia(self):
        x2, y2, z2 = self.lx**2, self.ly**2, self.lz**2
        return np.array([y2 + z2, x2 + z2, x2 + y2]) / 12.0

    def bounding_radius(self):
        return 0.5 * math.sqrt(self.lx**2 + self.ly**2 + self.lz**2)

    def _sample(self, rng, n):
        edges = np.array([self.lx, self.ly, self.lz])
        axis = _pick(rng, n, [self.ly * self.lz, self.lx * self.lz, self.lx * self.ly])
        points = (rng.random((n, 3)) - 0.5) * edges
        sign = np.where(rng.random(n) < 0.5, -0.5, 0.5)
        points[np.arange(n), axis] = sign * edges[axis]  # push onto the face normal to `axis`
        return points

    def to_trimesh(self):
        import trimesh

        return trimesh.creation.box(extents=(self.lx, self.ly, self.lz))


# ---------------------------------------------------------------------------------------------
# Mesh


def _polyhedron_moments(vertices, faces):
    """Volume [m^3], centroid [m] and unit-density inertia tensor about it [m^5] of a closed mesh.

    Sums signed tetrahedra (origin, a, b, c) over the faces, with the exact tetrahedron second
    moment  integral of x x^T dV = V/20 (sum_i p_i p_i^T + s s^T),  s = sum_i p_i  over its four
    vertices p_i (F. Tonon, "Explicit exact formulas for the 3-D tetrahedron inertia tensor in
    terms of its vertex coordinates", J. Math. Stat. 1(1), 2004). Vertices are first taken
    relative to their mean so a mesh far from its origin keeps its digits.
    """
    ref = vertices.mean(axis=0)
    v = vertices - ref
    a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    det = np.einsum("ij,ij->i", a, np.cross(b, c))  # 6 x signed volume of each tetrahedron
    volume = det.sum() / 6.0
    s = a + b + c
    centroid = (det[:, None] * s).sum(axis=0) / (24.0 * volume)
    outer = lambda p: np.einsum("i,ij,ik->jk", det, p, p)  # noqa: E731 (sum of det * p p^T)
    second = (outer(a) + outer(b) + outer(c) + outer(s)) / 120.0
    second -= volume * np.outer(centroid, centroid)  # parallel-axis shift to the centroid
    inertia = np.trace(second) * np.eye(3) - second
    return volume, ref + centroid, 0.5 * (inertia + inertia.T)


def _oriented_axes(vectors):
    """Eigenvectors (columns) with a sign rule: largest component positive, right-handed."""
    axes = vectors.copy()
    for j in range(3):
        if axes[np.argmax(np.abs(axes[:, j])), j] < 0.0:
            axes[:, j] *= -1.0
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] *= -1.0
    return axes


def _load_trimesh(source):
    """A private ``trimesh.Trimesh`` copy from a Trimesh or a mesh file path."""
    import trimesh

    if isinstance(source, trimesh.Trimesh):
        return source.copy()
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        if not os.path.isfile(path):
            raise ValueError(f"Mesh.source must be an existing mesh file, got {path!r}")
        try:
            mesh = trimesh.load(path, force="mesh")
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise ValueError(f"Mesh.source could not be read as a mesh: {path!r} ({exc})") from exc
        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(f"Mesh.source holds no triangle mesh: {path!r}")
        return mesh
    raise TypeError(f"Mesh.source must be a trimesh.Trimesh or a file path, got {type(source).__name__}")


def _check_closed(mesh):
    """ValueError unless the mesh encloses a volume (needed for volume, centre of mass, inertia)."""
    import trimesh

    if len(mesh.faces) == 0:
        raise ValueError("Mesh.source has no faces")
    as_float_array(mesh.vertices, "Mesh.source vertices")
    if not mesh.is_watertight:
        open_edges = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        raise ValueError(
            "Mesh.source must be watertight (every edge shared by exactly two faces) to give a volume, "
            f"centre of mass and inertia; got {open_edges} open edge(s) "
            "(try trimesh's merge_vertices() or trimesh.repair.fill_holes)"
        )
    if not mesh.is_winding_consistent:
        raise ValueError("Mesh.source faces must be wound consistently (try trimesh.repair.fix_winding)")


class Mesh(Shape):
    """Closed triangle mesh of uniform density, from a ``trimesh.Trimesh`` or a mesh file path.

    The source's own frame ("mesh frame") is kept apart from the body frame:
    ``x_body = rot_mesh_to_body @ (x_mesh - com_mesh)``. Principal inertias ascend along body
    x, y, z. ``params`` are the half-extents of the body-frame bounding box [m].
    """

    shape_id = SHAPE_MESH

    def __init__(self, source):
        mesh = _load_trimesh(source)
        _check_closed(mesh)
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        volume, com, inertia = _polyhedron_moments(vertices, faces)
        if not volume > 0.0:
            raise ValueError(f"Mesh.source volume must be > 0, got {volume!r} (faces wound inward? try invert())")
        moments, vectors = np.linalg.eigh(inertia)  # ascending
        axes = _oriented_axes(vectors)
        self._volume = float(volume)
        self._unit = moments / volume
        self._com_mesh = com
        self._rot = axes.T
        self._vertices_body = (vertices - com) @ axes
        self._faces = faces
        for arr in (self._unit, self._com_mesh, self._rot, self._vertices_body, self._faces):
            arr.setflags(write=False)

    def __repr__(self):
        return f"Mesh(vertices={len(self._vertices_body)}, faces={len(self._faces)}, volume={self._volume:.6g})"

    @property
    def com_mesh(self):
        """Centre of mass in the mesh frame [m], shape (3,)."""
        return self._com_mesh

    @property
    def rot_mesh_to_body(self):
        """Rotation matrix taking mesh-frame components to body axes, shape (3, 3); rows = body axes."""
        return self._rot

    @property
    def mesh_to_body(self):
        """Homogeneous transform (4, 4) taking mesh-frame points to the body frame [m]."""
        transform = np.eye(4)
        transform[:3, :3] = self._rot
        transform[:3, 3] = -self._rot @ self._com_mesh
        return transform

    @property
    def vertices_body(self):
        """Vertices in the body frame [m], shape (V, 3)."""
        return self._vertices_body

    @property
    def faces(self):
        """Triangle vertex indices, shape (F, 3), int64, wound outward."""
        return self._faces

    @property
    def params(self):
        lo, hi = self._vertices_body.min(axis=0), self._vertices_body.max(axis=0)
        return tuple(float(x) for x in 0.5 * (hi - lo))

    @property
    def volume(self):
        return self._volume

    def _unit_inertia(self):
        return self._unit.copy()

    def bounding_radius(self):
        # the farthest point of a polyhedron from any point is one of its vertices
        return float(np.max(np.linalg.norm(self._vertices_body, axis=1)))

    def _sample(self, rng, n):
        import trimesh

        points, _ = trimesh.sample.sample_surface(self.to_trimesh(), n, seed=rng)
        return np.asarray(points, dtype=np.float64)

    def to_trimesh(self):
        import trimesh

        return trimesh.Trimesh(self._vertices_body.copy(), self._faces.copy(), process=False)


def shape_from_params(shape_id, params):
    """The shape of kernel id ``shape_id`` (``SHAPE_*``) and parameters ``params`` (3 floats [m]): the
    inverse of ``Shape.shape_id`` / ``Shape.params``, e.g. to rebuild a population row's body.

    A cylinder with radius 0 or length 0 becomes ``Cylinder.rod`` / ``Cylinder.disc``. A mesh keeps only
    its bounding-box half-extents in ``params``, so it comes back as the ``Box`` of those extents (same
    ``params``, not the same shape id): a simulation keeps the real Mesh in ``sim.geometry``
    (``avid_warp.geometry.body_of``). Raises ``ValueError`` for an unknown id or params not of 3 values.
    """
    if isinstance(shape_id, bool) or not isinstance(shape_id, numbers.Integral) or int(shape_id) not in SHAPE_NAMES:
        raise ValueError(f"shape_id must be one of {sorted(SHAPE_NAMES)} (SHAPE_*), got {shape_id!r}")
    p = np.asarray(params, dtype=np.float64)
    if p.shape != (3,):
        raise ValueError(f"params must have 3 values, got shape {p.shape}")
    sid = int(shape_id)
    if sid == SHAPE_SPHERE:
        return Sphere(p[0])
    if sid == SHAPE_ELLIPSOID:
        return Ellipsoid(p[0], p[1], p[2])
    if sid == SHAPE_CYLINDER:
        return Cylinder.rod(p[1]) if p[0] == 0 else Cylinder.disc(p[0]) if p[1] == 0 else Cylinder(p[0], p[1])
    if sid == SHAPE_CONE:
        return Cone(p[0], p[1])
    if sid == SHAPE_BOX:
        return Box(p[0], p[1], p[2])
    return Box(2 * p[0], 2 * p[1], 2 * p[2])  # mesh: params are the body-frame half extents


__all__ = [
    "Shape", "Sphere", "Ellipsoid", "Cylinder", "Cone", "Box", "Mesh", "SHAPE_SPHERE", "SHAPE_ELLIPSOID",
    "SHAPE_CYLINDER", "SHAPE_CONE", "SHAPE_BOX", "SHAPE_MESH", "SHAPE_NAMES", "shape_from_params",
]
