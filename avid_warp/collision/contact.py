"""Narrow phase (distance, normal, contact point), time of impact and hard-body collision response.

Host wrappers around ``avid_warp.kernels.contact`` and ``avid_warp.kernels.impulse`` (NumPy in,
NumPy out; each call launches the kernels, cheap enough for tests and single pairs). The same
kernels take the simulator's device arrays directly (``narrow_phase_kernel``,
``time_of_impact_kernel``, ``resolve_sequential_kernel``).

Geometry: each object is a ``Shape`` or a ``Body`` (whose ``surface_points`` widen its hull).
A ``Mesh`` enters as the convex hull of its vertices. Poses: position in a frame [m] and
``q_body_to_frame`` (x, y, z, w). Results: signed distance [m] (< 0 overlapping), unit normal from A
to B, witness points point_a / point_b on the two surfaces and their midpoint ``point`` [m].

Response: one impulse per pair at the contact point (see ``kernels/impulse.py`` for the
equations). Energy loss is a fraction of the energy available in the normal direction, fixed or
drawn (uniform or beta) deterministically from (seed, the pair's ids, event index); 0 by default
(elastic). Several collisions in one step are applied one after another in the order of
(time, id_a, id_b) (``sort_collisions``), each seeing the velocities left by the previous ones,
so the outcome does not depend on the order the pairs were found in.
"""

from dataclasses import dataclass
import numbers
from typing import NamedTuple

import numpy as np

from .._deprecated import alias_attr, alias_dict, renamed_kwargs
from ..bodies import Body, kinetic_energy  # kinetic_energy: re-exported (its home is bodies)
from ..device import init_warp, pick_device
from ..kernels import ids
from ..shapes import Mesh, Shape
from ..validation import as_float_array, positive, unit_quaternions

TOI_STATUS = dict(enumerate(ids.TOI_NAMES))
"""Name of each time-of-impact status id, ``{0: "none", 1: "hit", 2: "max_iterations"}``."""
"""Time-of-impact status codes (kernels.contact TOI_*) -> names."""

TOI_MAX_ITERATIONS = 200
"""Default cap on conservative-advancement steps [-]."""

TOI_REL_TOL = 1.0e-9
"""Default time-of-impact distance tolerance, as a fraction of the two bounding radii [-]."""


class Contact(NamedTuple):
    """Closest points (apart) or penetration (overlapping) of two shapes."""

    distance: float
    """Signed distance [m], < 0 when overlapping."""
    normal: np.ndarray
    """Unit normal from A to B, shape (3,)."""
    point: np.ndarray
    """Contact point, midpoint of the witnesses [m], shape (3,)."""
    point_a: np.ndarray
    """Witness point on A [m], shape (3,)."""
    point_b: np.ndarray
    """Witness point on B [m], shape (3,)."""


class _MotionFields(NamedTuple):
    r: object
    """Position at t0 [m], (3,)."""
    v: object
    """Velocity at t0 [m/s], (3,)."""
    q: object = (0.0, 0.0, 0.0, 1.0)
    """Attitude body -> frame at t0 (x, y, z, w)."""
    omega: object = (0.0, 0.0, 0.0)
    """Angular velocity in body axes [rad/s], constant over the interval."""
    a: object = (0.0, 0.0, 0.0)
    """Acceleration [m/s^2], constant over the interval."""


class Motion(_MotionFields):
    """Motion of a body over a short interval from t0: r(t) = r + v tau + a tau^2/2, attitude at constant body rate.

    Fields r, v, q, omega, a (``Motion(w=)`` and ``.w`` warn and mean ``omega``, for one release).
    """

    __slots__ = ()
    w = alias_attr("omega")

    @renamed_kwargs(w="omega")
    def __new__(cls, r, v, q=(0.0, 0.0, 0.0, 1.0), omega=(0.0, 0.0, 0.0), a=(0.0, 0.0, 0.0)):
        return super().__new__(cls, r, v, q, omega, a)


class TimeOfImpact(NamedTuple):
    time: float
    """First time the distance reaches the tolerance [s]; t1 when status is 'none'."""
    status: str
    """'hit', 'none' (apart over the whole interval) or 'max_iterations' (time is a safe lower bound)."""
    contact: Contact
    """Contact at ``time`` (for 'none': at the last time evaluated)."""


class CollisionResults(NamedTuple):
    """Per-collision outputs, rows in resolution order ``order`` (indices into the inputs)."""

    order: np.ndarray
    impulse: np.ndarray
    """Impulse on B, frame of the positions [N s], (N, 3); A receives the opposite."""
    vn_before: np.ndarray
    """Relative normal speed before [m/s], (N,) (< 0: approaching)."""
    vn_after: np.ndarray
    """Relative normal speed after [m/s], (N,)."""
    energy_lost: np.ndarray
    """Kinetic energy removed [J], (N,)."""
    loss_fraction: np.ndarray
    """Requested fraction of the normal-direction energy [-], (N,)."""


# ---------------------------------------------------------------- energy-loss model
def _fraction(value, field):
    x = float(as_float_array(value, field, shape=()))
    if not 0.0 <= x <= 1.0:
        raise ValueError(f"{field} must be in [0, 1], got {x!r}")
    return x


@dataclass(frozen=True)
class EnergyLoss:
    """Kinetic-energy loss of a collision, as a fraction of the energy available in the normal direction.

    distribution:     'fixed' (``fraction``), 'uniform' (on [a, b], 0 <= a <= b <= 1) or 'beta'
                      (shape parameters a, b > 0).
    fraction:         the fixed fraction [-], in [0, 1]; 0 = elastic (the default).
    a, b:             parameters of the distribution.
    seed:             int >= 0; each pair's draw comes from a generator seeded with
                      (seed, min id, max id, event), so it depends on nothing else.
    tangential_share: part of the lost energy taken from the tangential slip [-], in [0, 1].
    """

    distribution: str = "fixed"
    fraction: float = 0.0
    a: float = 0.0
    b: float = 1.0
    seed: int = 0
    tangential_share: float = 0.0

    def __post_init__(self):
        if self.distribution not in ("fixed", "uniform", "beta"):
            raise ValueError(f"EnergyLoss.distribution must be 'fixed', 'uniform' or 'beta', got {self.distribution!r}")
        object.__setattr__(self, "fraction", _fraction(self.fraction, "EnergyLoss.fraction"))
        object.__setattr__(self, "tangential_share", _fraction(self.tangential_share, "EnergyLoss.tangential_share"))
        if self.distribution == "uniform":
            a, b = _fraction(self.a, "EnergyLoss.a"), _fraction(self.b, "EnergyLoss.b")
            if a > b:
                raise ValueError(f"EnergyLoss.a must be <= EnergyLoss.b for 'uniform', got a={a!r}, b={b!r}")
        elif self.distribution == "beta":
            a, b = positive(self.a, "EnergyLoss.a"), positive(self.b, "EnergyLoss.b")
        else:
            a, b = float(self.a), float(self.b)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) or self.seed < 0:
            raise ValueError(f"EnergyLoss.seed must be an int >= 0, got {self.seed!r}")

    def draw(self, id_a, id_b, event=None):
        """Loss fraction per pair [-], shape (N,): same (seed, ids, event) -> same value."""
        id_a = np.atleast_1d(np.asarray(id_a, dtype=np.int64))
        id_b = np.atleast_1d(np.asarray(id_b, dtype=np.int64))
        events = np.zeros(len(id_a), dtype=np.int64) if event is None else np.broadcast_to(event, id_a.shape)
        if self.distribution == "fixed":
            return np.full(len(id_a), self.fraction)
        out = np.empty(len(id_a))
        for k, (ia, ib, ev) in enumerate(zip(id_a, id_b, events)):
            rng = np.random.default_rng([self.seed, int(min(ia, ib)), int(max(ia, ib)), int(ev)])
            out[k] = rng.uniform(self.a, self.b) if self.distribution == "uniform" else rng.beta(self.a, self.b)
        return out


# ---------------------------------------------------------------- geometry packing
def support_points(item):
    """Body-frame points whose hull joins the shape's geometry [m], shape (K, 3) (K may be 0).

    A ``Mesh`` gives its convex-hull vertices; a ``Body`` adds its ``surface_points``.
    """
    shape = item.shape if isinstance(item, Body) else item
    parts = []
    if isinstance(shape, Mesh):
        parts.append(np.asarray(shape.to_trimesh().convex_hull.vertices, dtype=np.float64))
    if isinstance(item, Body) and item.surface_points is not None:
        parts.append(np.asarray(item.surface_points, dtype=np.float64))
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def pack_geometry(items):
    """Kernel columns for a sequence of shapes or bodies.

    Returns a dict: shape_id (N,) int32, shape_params (N, 3) [m], pt_offset, pt_count (N,) int32,
    points (P, 3) body frame [m] (at least one row, so the array is never empty), bounding_radius (N,)
    [m] (the key ``radius`` still reads, with a warning, for one release).
    """
    ids, params, offsets, counts, chunks, radii = [], [], [], [], [], []
    total = 0
    for i, item in enumerate(items):
        if not isinstance(item, (Shape, Body)):
            raise TypeError(f"shapes[{i}] must be a Shape or a Body, got {type(item).__name__}")
        shape = item.shape if isinstance(item, Body) else item
        pts = support_points(item)
        ids.append(shape.shape_id)
        params.append(shape.params)
        offsets.append(total)
        counts.append(len(pts))
        chunks.append(pts)
        total += len(pts)
        bounding_radius = item.bounding_radius if isinstance(item, Body) else shape.bounding_radius()
        if len(pts):
            bounding_radius = max(bounding_radius, float(np.max(np.linalg.norm(pts, axis=1))))
        radii.append(bounding_radius)
    points = np.concatenate(chunks) if total else np.zeros((1, 3))
    return alias_dict({
        "shape_id": np.asarray(ids, dtype=np.int32),
        "shape_params": np.asarray(params, dtype=np.float64).reshape(-1, 3),
        "pt_offset": np.asarray(offsets, dtype=np.int32),
        "pt_count": np.asarray(counts, dtype=np.int32),
        "points": points,
        "bounding_radius": np.asarray(radii, dtype=np.float64),
    }, {"radius": "bounding_radius"})


def _geometry_arrays(wp, geom, dev):
    return [
        wp.array(geom["shape_id"], dtype=wp.int32, device=dev),
        wp.array(geom["shape_params"], dtype=wp.vec3d, device=dev),
        wp.array(geom["pt_offset"], dtype=wp.int32, device=dev),
        wp.array(geom["pt_count"], dtype=wp.int32, device=dev),
        wp.array(geom["points"], dtype=wp.vec3d, device=dev),
    ]


def _pairs(pair_a, pair_b, n_obj):
    pa = np.atleast_1d(np.asarray(pair_a))
    pb = np.atleast_1d(np.asarray(pair_b))
    for name, arr in (("pair_a", pa), ("pair_b", pb)):
        if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise TypeError(f"{name} must be a 1-D integer array, got dtype {arr.dtype} shape {arr.shape}")
        if len(arr) and (arr.min() < 0 or arr.max() >= n_obj):
            raise ValueError(f"{name} indices must be in [0, {n_obj}), got range [{arr.min()}, {arr.max()}]")
    if pa.shape != pb.shape:
        raise ValueError(f"pair_a and pair_b must have the same length, got {len(pa)} and {len(pb)}")
    if np.any(pa == pb):
        raise ValueError(f"a pair must join two different objects, got {int(pa[pa == pb][0])} twice")
    return pa.astype(np.int32), pb.astype(np.int32)


# ---------------------------------------------------------------- narrow phase
def narrow_phase(shapes, r, q, pair_a, pair_b, *, device=None):
    """Signed distance [m] (N,), unit normal A -> B (N, 3) and contact point [m] (N, 3) per pair.

    shapes: sequence of Shape/Body (M objects); r: (M, 3) positions [m]; q: (M, 4) body -> frame;
    pair_a, pair_b: (N,) object indices. The witness points are point -/+ distance/2 * normal.
    """
    geom = pack_geometry(shapes)
    m = len(geom["shape_id"])
    r = as_float_array(r, "r", shape=(m, 3))
    q = unit_quaternions(np.reshape(as_float_array(q, "q"), (-1, 4)), "q")
    if q.shape != (m, 4):
        raise ValueError(f"q must have shape ({m}, 4), got {q.shape}")
    pa, pb = _pairs(pair_a, pair_b, m)
    wp = init_warp()
    dev = pick_device(device)
    from ..kernels import contact as kc  # lazy: Warp kernels (0.3-0.5 s)

    n = len(pa)
    dist = wp.full(n, np.nan, dtype=wp.float64, device=dev)
    normal = wp.full(n, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=dev)
    point = wp.full(n, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=dev)
    if n:
        wp.launch(kc.narrow_phase_kernel, dim=n, device=dev, inputs=[
            *_geometry_arrays(wp, geom, dev),
            wp.array(r, dtype=wp.vec3d, device=dev), wp.array(q, dtype=wp.quatd, device=dev),
            wp.array(pa, dtype=wp.int32, device=dev), wp.array(pb, dtype=wp.int32, device=dev),
            dist, normal, point,
        ])
    return dist.numpy(), normal.numpy(), point.numpy()


def _pose(pose, field):
    if not isinstance(pose, (tuple, list)) or len(pose) != 2:
        raise TypeError(f"{field} must be a (r_frame, q_body_to_frame) pair, got {pose!r}")
    return as_float_array(pose[0], f"{field} r", shape=(3,)), unit_quaternions(pose[1], f"{field} q")


def contact(shape_a, pose_a, shape_b, pose_b, *, device=None):
    """Contact of two posed shapes (Shape or Body); pose = (r [m] (3,), q_body_to_frame (4,)). Returns ``Contact``."""
    ra, qa = _pose(pose_a, "pose_a")
    rb, qb = _pose(pose_b, "pose_b")
    dist, normal, point = narrow_phase([shape_a, shape_b], [ra, rb], [qa, qb], [0], [1], device=device)
    d, n, p = float(dist[0]), normal[0], point[0]
    return Contact(d, n, p, p - 0.5 * d * n, p + 0.5 * d * n)


def time_of_impact(shape_a, motion_a, shape_b, motion_b, t0, t1, *, tolerance=None,
                   max_iterations=TOI_MAX_ITERATIONS, device=None):
    """First time in [t0, t1] [s] that the two shapes come within ``tolerance`` [m] (conservative advancement).

    motion_a, motion_b: ``Motion`` (state at t0; quadratic position, constant body rate).
    tolerance: distance counted as contact [m]; default TOI_REL_TOL x (sum of bounding radii).
    Returns ``TimeOfImpact``; a pair already within the tolerance at t0 returns t0.
    """
    t0 = float(as_float_array(t0, "t0", shape=()))
    t1 = float(as_float_array(t1, "t1", shape=()))
    if not t1 >= t0:
        raise ValueError(f"t1 must be >= t0, got t0={t0!r}, t1={t1!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, numbers.Integral) or max_iterations < 1:
        raise ValueError(f"max_iterations must be an int >= 1, got {max_iterations!r}")
    geom = pack_geometry([shape_a, shape_b])
    tol = TOI_REL_TOL * float(geom["bounding_radius"].sum()) if tolerance is None else positive(tolerance, "tolerance")
    cols = {}
    for name, mo in (("motion_a", motion_a), ("motion_b", motion_b)):
        if not isinstance(mo, Motion):
            raise TypeError(f"{name} must be a Motion, got {type(mo).__name__}")
    for key in ("r", "v", "a", "omega"):
        cols[key] = np.stack([as_float_array(getattr(mo, key), f"motion_{s}.{key}", shape=(3,))
                              for s, mo in (("a", motion_a), ("b", motion_b))])
    cols["q"] = np.stack([unit_quaternions(motion_a.q, "motion_a.q"), unit_quaternions(motion_b.q, "motion_b.q")])
    wp = init_warp()
    dev = pick_device(device)
    from ..kernels import contact as kc  # lazy: Warp kernels (0.3-0.5 s)

    out = [wp.full(1, np.nan, dtype=wp.float64, device=dev), wp.full(1, -1, dtype=wp.int32, device=dev),
           wp.full(1, np.nan, dtype=wp.float64, device=dev),
           wp.full(1, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=dev),
           wp.full(1, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=dev)]
    vec = lambda x: wp.array(x, dtype=wp.vec3d, device=dev)  # noqa: E731
    wp.launch(kc.time_of_impact_kernel, dim=1, device=dev, inputs=[
        *_geometry_arrays(wp, geom, dev), wp.array(geom["bounding_radius"], dtype=wp.float64, device=dev),
        vec(cols["r"]), vec(cols["v"]), vec(cols["a"]), wp.array(cols["q"], dtype=wp.quatd, device=dev),
        vec(cols["omega"]),
        wp.array([0], dtype=wp.int32, device=dev), wp.array([1], dtype=wp.int32, device=dev),
        t0, t1, tol, int(max_iterations), *out,
    ])
    t, status, d, n, p = (a.numpy()[0] for a in out)
    d = float(d)
    return TimeOfImpact(float(t), TOI_STATUS[int(status)], Contact(d, n, p, p - 0.5 * d * n, p + 0.5 * d * n))


# ---------------------------------------------------------------- response
def sort_collisions(time, id_a, id_b):
    """Resolution order: indices sorting the collisions by (time, id_a, id_b), ties kept stable."""
    return np.lexsort((np.asarray(id_b), np.asarray(id_a), np.asarray(time)))


@renamed_kwargs(w="omega")
def resolve_collisions(mass, inertia, r, v, q, omega, *, id_a, id_b, point, normal, time=None,
                       energy_loss=None, event=None, device=None):
    """Apply one impulse per collision, sequentially in (time, id_a, id_b) order.

    mass (M,) [kg]; inertia (M, 3) principal moments [kg m^2] (>= 0; 0 = no response about that
    axis); r, v (M, 3) [m, m/s] in one frame; q (M, 4) body -> frame; omega (M, 3) body axes [rad/s]
    (keyword ``w=`` warns, one release).
    Collisions (N): id_a, id_b object indices, point (N, 3) contact points [m], normal (N, 3) unit
    A -> B, time (N,) [s] (only for the order; default 0), energy_loss an ``EnergyLoss`` (default
    elastic), event (N,) optional ints mixed into the random draws.
    Returns (v_new (M, 3), omega_new (M, 3), ``CollisionResults``).
    """
    mass = as_float_array(mass, "mass", shape=(-1,))
    m = len(mass)
    if np.any(mass <= 0.0):
        raise ValueError(f"mass must be > 0 kg, got {float(mass[mass <= 0.0][0])!r}")
    inertia = as_float_array(inertia, "inertia", shape=(m, 3))
    if np.any(inertia < 0.0):
        raise ValueError(f"inertia must be >= 0 kg m^2, got {float(inertia[inertia < 0.0][0])!r}")
    r = as_float_array(r, "r", shape=(m, 3))
    v = as_float_array(v, "v", shape=(m, 3))
    omega = as_float_array(omega, "omega", shape=(m, 3))
    q = unit_quaternions(np.reshape(as_float_array(q, "q"), (-1, 4)), "q")
    if q.shape != (m, 4):
        raise ValueError(f"q must have shape ({m}, 4), got {q.shape}")
    pa, pb = _pairs(id_a, id_b, m)
    n = len(pa)
    point = as_float_array(point, "point", shape=(n, 3))
    normal = as_float_array(normal, "normal", shape=(n, 3))
    if n and np.max(np.abs(np.linalg.norm(normal, axis=1) - 1.0)) > 1e-9:
        raise ValueError("normal must hold unit vectors (| |n| - 1 | <= 1e-9)")
    time = np.zeros(n) if time is None else as_float_array(time, "time", shape=(n,))
    model = EnergyLoss() if energy_loss is None else energy_loss
    if not isinstance(model, EnergyLoss):
        raise TypeError(f"energy_loss must be an EnergyLoss, got {type(model).__name__}")
    order = sort_collisions(time, pa, pb)
    ev = None if event is None else np.broadcast_to(np.asarray(event, dtype=np.int64), (n,))[order]
    loss = model.draw(pa[order], pb[order], ev)

    wp = init_warp()
    dev = pick_device(device)
    from ..kernels import impulse as ki  # lazy: Warp kernels (0.3-0.5 s)

    vec = lambda x: wp.array(np.ascontiguousarray(x), dtype=wp.vec3d, device=dev)  # noqa: E731
    f64 = lambda x: wp.array(np.ascontiguousarray(x), dtype=wp.float64, device=dev)  # noqa: E731
    v_dev, omega_dev = vec(v), vec(omega)
    out = [wp.full(n, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=dev)] + [
        wp.full(n, np.nan, dtype=wp.float64, device=dev) for _ in range(3)]
    if n:
        wp.launch(ki.resolve_sequential_kernel, dim=1, device=dev, inputs=[
            f64(mass), vec(inertia), vec(r), wp.array(q, dtype=wp.quatd, device=dev),
            wp.array(pa[order], dtype=wp.int32, device=dev), wp.array(pb[order], dtype=wp.int32, device=dev),
            vec(point[order]), vec(normal[order]), f64(loss), f64(np.full(n, model.tangential_share)),
            v_dev, omega_dev, *out,
        ])
    imp, vn0, vn1, lost = (a.numpy() for a in out)
    return v_dev.numpy(), omega_dev.numpy(), CollisionResults(order, imp, vn0, vn1, lost, loss)


__all__ = [
    "Contact", "Motion", "TimeOfImpact", "CollisionResults", "EnergyLoss", "TOI_STATUS", "TOI_MAX_ITERATIONS",
    "TOI_REL_TOL", "support_points", "pack_geometry", "narrow_phase", "contact", "time_of_impact",
    "sort_collisions", "resolve_collisions", "kinetic_energy",
]
