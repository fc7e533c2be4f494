"""Separation of one rigid body into several children with internal forces only (host side, NumPy).

State convention (shared with ``avid_warp.events.breakup``): ``r`` [m] and ``v`` [m/s] in the inertial
simulation frame, ``q`` body -> frame (x, y, z, w), ``omega`` the inertial angular velocity in body axes
[rad/s] (``omega_frame``: the same in frame axes); body frame = centre of mass + principal axes
(``avid_warp.bodies``). Issue 12 renamed ``w`` -> ``omega`` (RigidState, SpawnSet) and ``group_id`` ->
``group`` (SpawnSet, ``separate``); the old names warn for one release.

Three modes, composable in one call of ``separate``:

(a) gentle separation: every child keeps the parent's rigid-body motion, v_c = v + omega x d_c and
    omega_c = omega, with d_c its centre of mass relative to the parent's. The children must add up
    to the parent (mass, centre of mass and inertia tensor: ``composite_body`` builds such a parent),
    so momentum, angular momentum and kinetic energy are all unchanged.
(b) impulses: pairs of equal and opposite impulses +J / -J applied to two children at the same point
    (an internal force pair on one line of action), so the system's momentum and angular momentum
    are unchanged while the children gain separation velocity and tumble.
(c) random impulses: ``random_impulses`` draws (b)'s impulse vectors and points within user bounds
    from a generator seeded by (seed, event id).
"""

from dataclasses import dataclass, field
import math
import numbers

import numpy as np

from .._deprecated import alias_attr, alias_dict, renamed_kwargs, warn_renamed
from ..attitude import matrix_to_quat, qmul, quat_to_matrix
from ..bodies import Body
from ..shapes import Sphere
from ..validation import as_float_array, positive, unit_quaternions

_IDENTITY_Q = (0.0, 0.0, 0.0, 1.0)

SEPARATION_CHECK_RTOL = 1e-6
"""Relative slack [-] on the children's centre of mass (of the parent's bounding radius) and inertia
tensor (of the parent's largest moment) before ``separate`` refuses them as not adding up to the parent."""

MASS_CHECK_RTOL = 1e-12
"""Relative slack [-] on sum(child masses) = parent mass: mass is conserved to rounding only."""


# ---------------------------------------------------------------------------- small helpers
def inertia_tensors(q, inertia):
    """Inertia tensors in the frame [kg m^2], (N, 3, 3), of principal moments (N, 3) at attitudes q (N, 4)."""
    rot = quat_to_matrix(q)
    return np.einsum("nij,nj,nkj->nik", rot, inertia, rot)


def point_mass_tensor(mass, d):
    """Sum over points of m (|d|^2 1 - d d^T) [kg m^2], (3, 3), for masses (N,) at offsets d (N, 3)."""
    d2 = np.einsum("ni,ni->n", d, d)
    return np.eye(3) * np.dot(mass, d2) - np.einsum("n,ni,nj->ij", mass, d, d)


def seeded_rng(seed, event_id, field="seed"):
    """NumPy generator seeded from (seed, event id): same pair -> same draws (ARCHITECTURE: seeding)."""
    for name, value in ((field, seed), ("event_id", event_id)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise TypeError(f"{name} must be an int, got {value!r}")
        if value < 0:
            raise ValueError(f"{name} must be >= 0, got {value!r}")
    return np.random.default_rng([int(seed), int(event_id)])


# ---------------------------------------------------------------------------- state containers
@dataclass(frozen=True)
class RigidState:
    """State of one rigid body: r [m], v [m/s] in the inertial simulation frame, q body -> frame
    (x, y, z, w), omega inertial angular velocity in body axes [rad/s]; ``omega_frame`` is the same
    in frame axes.

    Changed in issue 12: the body-axes rate ``w`` is now ``omega`` (``w`` and the keyword ``w=`` warn),
    and the frame-axes rate, which was the property ``omega``, is ``omega_frame``.
    """

    r: np.ndarray
    v: np.ndarray
    q: np.ndarray = _IDENTITY_Q
    omega: np.ndarray = (0.0, 0.0, 0.0)

    w = alias_attr("omega")

    def __post_init__(self):
        for name in ("r", "v", "omega"):
            object.__setattr__(self, name, as_float_array(getattr(self, name), f"RigidState.{name}", shape=(3,)))
        q = unit_quaternions(self.q, "RigidState.q")
        if q.shape != (4,):
            raise ValueError(f"RigidState.q must have shape (4,), got {q.shape}")
        object.__setattr__(self, "q", q)

    @property
    def omega_frame(self):
        """Inertial angular velocity in frame axes [rad/s], (3,)."""
        return quat_to_matrix(self.q) @ self.omega


RigidState.__init__ = renamed_kwargs(w="omega")(RigidState.__init__)

_STATE_KEYS = ("r", "v", "q", "omega")


def as_state(state, field):
    """A ``RigidState`` from a RigidState, a mapping with keys r, v, q, omega (the old key ``w`` warns),
    or a tuple (r, v, q, omega)."""
    if isinstance(state, RigidState):
        return state
    if isinstance(state, dict):
        state = dict(state)
        if "w" in state:
            if "omega" in state:
                raise ValueError(f"{field} has both 'w' (deprecated) and 'omega': give only 'omega'")
            warn_renamed(f"{field} key 'w'", "'omega'")
            state["omega"] = state.pop("w")
        unknown = set(state) - set(_STATE_KEYS)
        if unknown or not {"r", "v"} <= set(state):
            raise ValueError(f"{field} must have keys r, v (and optionally q, omega), got {sorted(state)}")
        return RigidState(**state)
    if isinstance(state, (tuple, list)) and len(state) in (2, 4):
        return RigidState(*state)
    raise TypeError(f"{field} must be a RigidState, a dict with r, v, q, omega or a tuple (r, v, q, omega), "
                    f"got {state!r}")


_RENAMED_COLUMNS = {"w": "omega", "radius": "bounding_radius"}
"""Old keys of ``SpawnSet.population_columns`` (the old ``Population.append`` keywords) -> new."""


@dataclass(frozen=True, eq=False)
class SpawnSet:
    """Objects created by an event, as arrays of length N (row i = object i).

    mass (N,) [kg]; r (N, 3) [m], v (N, 3) [m/s] in the inertial simulation frame; q (N, 4) body ->
    frame (x, y, z, w); omega (N, 3) inertial angular velocity in body axes [rad/s]; inertia (N, 3)
    principal moments [kg m^2]; shape_id (N,) int32 and shape_params (N, 3) [m] (``avid_warp.shapes``);
    bounding_radius (N,) [m]; group (N,) int64: objects born in one event share it, and the
    collision pipeline skips pairs of one group for ``no_collide_s`` [s] after the event.
    ``w`` / ``group_id`` are the deprecated old names of ``omega`` / ``group`` (attributes only: the
    constructors of SpawnSet and its subclasses take the new names).
    """

    mass: np.ndarray
    r: np.ndarray
    v: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    inertia: np.ndarray
    shape_id: np.ndarray
    shape_params: np.ndarray
    bounding_radius: np.ndarray
    group: np.ndarray
    no_collide_s: float

    w = alias_attr("omega")
    group_id = alias_attr("group")

    def __len__(self):
        return len(self.mass)

    def population_columns(self):
        """Keyword arguments of ``Population.append`` (r, v, q, omega, mass, inertia, shape_id, shape_params,
        bounding_radius); the old keys ``w`` / ``radius`` still read, with a warning."""
        return alias_dict({"r": self.r, "v": self.v, "q": self.q, "omega": self.omega, "mass": self.mass,
                           "inertia": self.inertia, "shape_id": self.shape_id, "shape_params": self.shape_params,
                           "bounding_radius": self.bounding_radius}, _RENAMED_COLUMNS)

    def state(self, i):
        """``RigidState`` of object ``i``."""
        return RigidState(self.r[i], self.v[i], self.q[i], self.omega[i])

    def momentum(self):
        """Total linear momentum [kg m/s], (3,), inertial frame."""
        return self.mass @ self.v

    def angular_momentum(self, about=(0.0, 0.0, 0.0)):
        """Total angular momentum about the fixed point ``about`` [kg m^2/s], (3,): sum m d x v + R I omega."""
        d = self.r - np.asarray(about, dtype=np.float64)
        spin = np.einsum("nij,nj->i", quat_to_matrix(self.q), self.inertia * self.omega)
        return np.cross(d, self.mass[:, None] * self.v).sum(axis=0) + spin

    def kinetic_energy(self):
        """Total kinetic energy [J] (translation + rotation)."""
        return 0.5 * float(self.mass @ np.einsum("ni,ni->n", self.v, self.v) + np.sum(self.inertia * self.omega**2))


# ---------------------------------------------------------------------------- children and impulses
@dataclass(frozen=True)
class ChildPose:
    """A child body placed in its parent: centre of mass ``r_parent`` [m] and attitude child body ->
    parent body ``q_parent`` (x, y, z, w), both in the parent's body frame."""

    body: Body
    r_parent: np.ndarray
    q_parent: np.ndarray = _IDENTITY_Q

    def __post_init__(self):
        if not isinstance(self.body, Body):
            raise TypeError(f"ChildPose.body must be a Body, got {type(self.body).__name__}")
        object.__setattr__(self, "r_parent", as_float_array(self.r_parent, "ChildPose.r_parent", shape=(3,)))
        q = unit_quaternions(self.q_parent, "ChildPose.q_parent")
        if q.shape != (4,):
            raise ValueError(f"ChildPose.q_parent must have shape (4,), got {q.shape}")
        object.__setattr__(self, "q_parent", q)


@dataclass(frozen=True)
class Impulse:
    """Internal impulse pair: child ``a`` receives +``impulse``, child ``b`` receives -``impulse``, both at
    ``point``; ``point`` [m] and ``impulse`` [N s] in the parent's body frame."""

    a: int
    b: int
    point: np.ndarray
    impulse: np.ndarray

    def __post_init__(self):
        for name in ("a", "b"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
                raise ValueError(f"Impulse.{name} must be a child index >= 0, got {value!r}")
        if self.a == self.b:
            raise ValueError(f"Impulse.a and Impulse.b must differ (an internal pair acts on two children), got {self.a}")
        object.__setattr__(self, "point", as_float_array(self.point, "Impulse.point", shape=(3,)))
        object.__setattr__(self, "impulse", as_float_array(self.impulse, "Impulse.impulse", shape=(3,)))


@dataclass(frozen=True, eq=False)
class Separation(SpawnSet):
    """Children after a separation (``SpawnSet`` arrays, row i = child i) and their ``bodies``."""

    bodies: tuple = field(default=())


def _children_arrays(children):
    children = list(children)
    if len(children) < 2:
        raise ValueError(f"children must hold at least 2 ChildPose, got {len(children)}")
    for i, child in enumerate(children):
        if not isinstance(child, ChildPose):
            raise TypeError(f"children[{i}] must be a ChildPose, got {type(child).__name__}")
    mass = np.array([c.body.mass for c in children])
    pos = np.array([c.r_parent for c in children])
    q_rel = np.array([c.q_parent for c in children])
    inertia = np.array([c.body.inertia for c in children])
    return children, mass, pos, q_rel, inertia


def composite_tensor(mass, pos, q_rel, inertia):
    """Centre of mass [m] and inertia tensor about it [kg m^2] of rigidly joined parts (parent frame)."""
    com = (mass @ pos) / math.fsum(mass)
    tensor = inertia_tensors(q_rel, inertia).sum(axis=0) + point_mass_tensor(mass, pos - com)
    return com, 0.5 * (tensor + tensor.T)


def composite_body(name, parts, *, shape=None):
    """Parent ``Body`` made of rigidly joined ``parts`` (ChildPose in any assembly frame).

    Returns (body, children): ``body`` has the summed mass and the composite principal inertia;
    ``children`` are the parts re-expressed in its body frame (origin at the composite centre of mass,
    principal axes), ready for ``separate``. ``shape`` defaults to the sphere that bounds every part.
    """
    parts, mass, pos, q_rel, inertia = _children_arrays(parts)
    com, tensor = composite_tensor(mass, pos, q_rel, inertia)
    if shape is None:
        reach = np.linalg.norm(pos - com, axis=1) + np.array([c.body.bounding_radius for c in parts])
        shape = Sphere(float(np.max(reach)))
    body = Body(name, math.fsum(mass), shape, inertia=tensor)
    axes = body.principal_axes  # columns: body axes in the assembly frame
    q_axes_inv = matrix_to_quat(axes.T)
    children = tuple(
        ChildPose(c.body, axes.T @ (c.r_parent - com), qmul(q_axes_inv, c.q_parent)) for c in parts
    )
    return body, children


def _check_children(parent, mass, pos, q_rel, inertia):
    """Children must add up to the parent: mass (to rounding), centre of mass and inertia tensor."""
    total = math.fsum(mass)
    if abs(total - parent.mass) > MASS_CHECK_RTOL * parent.mass:
        raise ValueError(f"children masses must sum to the parent's {parent.mass!r} kg, got {total!r} kg")
    com, tensor = composite_tensor(mass, pos, q_rel, inertia)
    if np.linalg.norm(com) > SEPARATION_CHECK_RTOL * parent.bounding_radius:
        raise ValueError(f"children centre of mass must be the parent's (origin of its body frame), got {com.tolist()} m")
    scale = float(np.max(parent.inertia))
    err = float(np.max(np.abs(tensor - np.diag(parent.inertia))))
    if err > SEPARATION_CHECK_RTOL * scale:
        raise ValueError(
            f"children inertia tensor about the parent's centre of mass {tensor.tolist()} must equal the parent's "
            f"principal inertia {parent.inertia.tolist()} kg m^2 (off by {err:.3g}); build the parent with composite_body"
        )
    return com, tensor


@renamed_kwargs(group_id="group")
def separate(parent, parent_state, children, *, impulses=(), group=0, no_collide_s=1.0):
    """Split ``parent`` into ``children`` (mode a), then apply internal ``impulses`` (mode b/c).

    parent: the ``Body`` before the split; parent_state: its ``RigidState`` (or dict / tuple).
    children: ChildPose sequence in the parent's body frame; their mass, centre of mass and inertia
    tensor must add up to the parent's (``SEPARATION_CHECK_RTOL``; use ``composite_body``).
    impulses: ``Impulse`` sequence (child indices into ``children``), applied at once.
    group: the children's birth group (``group_id=`` is its deprecated old name).
    Returns a ``Separation`` with the children's states (row i = children[i]).

    Mode (a) gives each child the velocity of its own centre of mass in the parent's rigid motion and
    the parent's angular velocity. The residual centre-of-mass offset allowed by the check is removed
    from the children's positions, and the common angular velocity solves I_children omega' = I_parent
    omega, so momentum and angular momentum are exact to rounding (kinetic energy to the check's slack).
    """
    if not isinstance(parent, Body):
        raise TypeError(f"parent must be a Body, got {type(parent).__name__}")
    state = as_state(parent_state, "parent_state")
    children, mass, pos, q_rel, inertia = _children_arrays(children)
    com, tensor = _check_children(parent, mass, pos, q_rel, inertia)
    rot = quat_to_matrix(state.q)
    d = (pos - com) @ rot.T  # offsets from the parent's centre of mass, inertial frame
    # rigid angular velocity of the children with the parent's angular momentum (equal to omega if consistent)
    omega_parent = np.linalg.solve(tensor, parent.inertia * state.omega)  # body axes
    omega = np.broadcast_to(rot @ omega_parent, (len(children), 3)).copy()  # frame axes until the end
    v = state.v + np.cross(omega, d)
    q = qmul(np.broadcast_to(state.q, q_rel.shape), q_rel)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rot_c = quat_to_matrix(q)
    for k, imp in enumerate(impulses):
        if not isinstance(imp, Impulse):
            raise TypeError(f"impulses[{k}] must be an Impulse, got {type(imp).__name__}")
        if max(imp.a, imp.b) >= len(children):
            raise ValueError(f"impulses[{k}] child index must be < {len(children)}, got ({imp.a}, {imp.b})")
        arm = rot @ (imp.point - com)
        jvec = rot @ imp.impulse
        for child, sign in ((imp.a, 1.0), (imp.b, -1.0)):
            v[child] += sign * jvec / mass[child]
            dh = np.cross(arm - d[child], sign * jvec)  # angular impulse about the child's centre of mass
            omega[child] += rot_c[child] @ ((rot_c[child].T @ dh) / inertia[child])
    omega_body = np.einsum("nji,nj->ni", rot_c, omega)
    n = len(children)
    return Separation(
        mass=mass, r=state.r + d, v=v, q=q, omega=omega_body, inertia=inertia,
        shape_id=np.array([c.body.shape_id for c in children], dtype=np.int32),
        shape_params=np.array([c.body.shape_params for c in children], dtype=np.float64),
        bounding_radius=np.array([c.body.bounding_radius for c in children]),
        group=np.full(n, int(group), dtype=np.int64),
        no_collide_s=positive(no_collide_s, "no_collide_s", allow_zero=True),
        bodies=tuple(c.body for c in children),
    )


def _unit_cap(rng, n, axis, half_angle):
    """``n`` unit vectors uniform on the spherical cap of ``half_angle`` [rad] about ``axis``."""
    cos_min = math.cos(half_angle)
    z = 1.0 - rng.random(n) * (1.0 - cos_min)  # area of a cap is linear in cos(angle)
    phi = 2.0 * math.pi * rng.random(n)
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    local = np.stack([s * np.cos(phi), s * np.sin(phi), z], -1)
    a = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    return local @ np.stack([e1, e2, a])


def random_impulses(n, *, seed, event_id, pairs=((0, 1),), magnitude, point_low, point_high,
                    axis=(0.0, 0.0, 1.0), cone_half_angle=math.pi):
    """``n`` random ``Impulse`` per child pair, seeded from (seed, event_id) (mode c).

    magnitude: (low, high) [N s], uniform; point_low, point_high: corners of the box [m] in the
    parent's body frame where the points of application are drawn uniformly; axis, cone_half_angle
    [rad]: impulse directions uniform on the cap about ``axis`` (parent body frame) given to child a
    (default: isotropic). pairs: (a, b) child indices. Returns a tuple of n * len(pairs) impulses.
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    rng = seeded_rng(seed, event_id)
    lo, hi = (positive(x, "magnitude", allow_zero=True) for x in magnitude)
    if hi < lo:
        raise ValueError(f"magnitude must be (low, high) with low <= high, got {tuple(magnitude)}")
    p_lo = as_float_array(point_low, "point_low", shape=(3,))
    p_hi = as_float_array(point_high, "point_high", shape=(3,))
    if np.any(p_hi < p_lo):
        raise ValueError(f"point_high must be >= point_low componentwise, got {p_lo.tolist()} and {p_hi.tolist()}")
    axis = as_float_array(axis, "axis", shape=(3,))
    if not np.linalg.norm(axis) > 0.0:
        raise ValueError(f"axis must be a non-zero vector, got {axis.tolist()}")
    half = positive(cone_half_angle, "cone_half_angle")
    if half > math.pi:
        raise ValueError(f"cone_half_angle must be in (0, pi] rad, got {half!r}")
    out = []
    for a, b in pairs:
        mags = lo + (hi - lo) * rng.random(n)
        dirs = _unit_cap(rng, n, axis, half)
        points = p_lo + (p_hi - p_lo) * rng.random((n, 3))
        out += [Impulse(int(a), int(b), points[k], mags[k] * dirs[k]) for k in range(n)]
    return tuple(out)


__all__ = [
    "RigidState", "SpawnSet", "Separation", "ChildPose", "Impulse", "composite_body", "composite_tensor",
    "separate", "random_impulses", "as_state", "seeded_rng", "SEPARATION_CHECK_RTOL", "MASS_CHECK_RTOL",
]
