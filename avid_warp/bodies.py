"""Rigid bodies: mass, principal inertia, shape and bounding radius, validated and immutable.

Body frame: origin at the centre of mass, axes along the principal axes (see ``avid_warp.shapes``).
The dynamics work in this frame, so ``Body.inertia`` is always the 3 principal moments.
"""

from dataclasses import dataclass, field
import itertools

import numpy as np

from .attitude import quat_to_matrix
from .shapes import Shape
from .validation import as_float_array, positive

INERTIA_REL_TOL = 1e-6
"""Relative slack [-] (of the largest moment) allowed on I >= 0, I1 + I2 >= I3 and tensor symmetry."""


def _check_principal(moments, field):
    """Principal moments [kg m^2]: >= 0, not all zero, triangle inequality, within INERTIA_REL_TOL."""
    largest = float(np.max(moments))
    if not largest > 0.0:
        raise ValueError(f"{field} must have a positive principal moment, got {moments.tolist()}")
    tol = INERTIA_REL_TOL * largest
    if np.any(moments < -tol):
        raise ValueError(f"{field} principal moments must be >= 0, got {moments.tolist()}")
    for k in range(3):
        others = moments.sum() - moments[k]
        if others < moments[k] - tol:
            raise ValueError(
                f"{field} violates the triangle inequality (each principal moment <= sum of the other "
                f"two, relative tolerance {INERTIA_REL_TOL}): got {moments.tolist()}"
            )
    return np.maximum(moments, 0.0)  # clear rounding-level negatives of a zero moment (rod axis)


def _diagonalise(tensor, field):
    """Principal moments and axes of a symmetric 3x3 inertia tensor.

    Returns (moments (3,), axes (3, 3) with columns = principal axes in the tensor's frame, right-
    handed). Axes are matched to the tensor's own x, y, z where they are close, so a (nearly)
    diagonal tensor keeps its order and signs.
    """
    scale = float(np.max(np.abs(tensor)))
    asym = float(np.max(np.abs(tensor - tensor.T)))
    if asym > INERTIA_REL_TOL * scale:
        raise ValueError(f"{field} 3x3 tensor must be symmetric, got an asymmetry of {asym:.3g}: {tensor.tolist()}")
    moments, vectors = np.linalg.eigh(0.5 * (tensor + tensor.T))
    order = max(itertools.permutations(range(3)), key=lambda p: sum(vectors[i, p[i]] ** 2 for i in range(3)))
    moments, axes = moments[list(order)], vectors[:, list(order)]
    axes = axes * np.where(np.diag(axes) < 0.0, -1.0, 1.0)
    if np.linalg.det(axes) < 0.0:
        j = int(np.argmin(np.abs(np.diag(axes))))
        axes[:, j] *= -1.0
    return moments, axes


def _readonly(arr):
    arr = np.array(arr, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Body:
    """A named rigid body.

    name:            identifier (non-empty str).
    mass:            [kg], > 0.
    shape:           a ``Shape`` (Sphere, Ellipsoid, Cylinder, Cone, Box, Mesh), in the body frame.
    inertia:         None -> principal moments of the uniform ``shape`` of ``mass``; 3 values ->
                     principal moments [kg m^2] along body x, y, z; a symmetric 3x3 inertia tensor
                     [kg m^2] in the shape's frame -> diagonalised (``principal_axes`` keeps the
                     axes; the shape is still taken as aligned with them). Stored as shape (3,).
    surface_points:  optional extra points (antenna tips, panel corners) in the body frame [m],
                     shape (K, 3); they widen the bounding radius, and the body collides as the
                     convex hull of its shape and these points (stand-alone contact API and inside a
                     Simulation alike: ``avid_warp.geometry``).
    bounding_radius: largest distance from the centre of mass to the shape or a surface point [m].
    principal_axes:  (3, 3), columns = body axes in the frame of a 3x3 ``inertia``; else identity.
    """

    name: str
    mass: float
    shape: Shape
    inertia: np.ndarray = None
    surface_points: np.ndarray = None
    bounding_radius: float = field(init=False)
    principal_axes: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise TypeError(f"Body.name must be a str, got {self.name!r}")
        if not self.name:
            raise ValueError("Body.name must not be empty, got ''")
        mass = positive(self.mass, "Body.mass")
        if not isinstance(self.shape, Shape):
            raise TypeError(f"Body.shape must be a Shape (Sphere, Box, Mesh, ...), got {self.shape!r}")
        moments, axes = self._principal(mass)
        points = self._points()
        radius = self.shape.bounding_radius()
        if points is not None:
            radius = max(radius, float(np.max(np.linalg.norm(points, axis=1))))
        for name, value in (("mass", mass), ("inertia", _readonly(moments)), ("surface_points", points),
                            ("bounding_radius", float(radius)), ("principal_axes", _readonly(axes))):
            object.__setattr__(self, name, value)

    def _principal(self, mass):
        """Principal moments (3,) [kg m^2] and their axes from the ``inertia`` argument."""
        if self.inertia is None:
            return self.shape.principal_inertia(mass), np.eye(3)
        value = as_float_array(self.inertia, "Body.inertia")
        if value.shape == (3,):
            return _check_principal(value, "Body.inertia"), np.eye(3)
        if value.shape == (3, 3):
            moments, axes = _diagonalise(value, "Body.inertia")
            return _check_principal(moments, "Body.inertia"), axes
        raise ValueError(f"Body.inertia must have shape (3,) or (3, 3), got {value.shape}")

    def _points(self):
        if self.surface_points is None:
            return None
        points = as_float_array(self.surface_points, "Body.surface_points", shape=(-1, 3))
        if len(points) == 0:
            raise ValueError("Body.surface_points must hold at least one point (or be None), got shape (0, 3)")
        return _readonly(points)

    @property
    def shape_id(self):
        """Shape id (``avid_warp.shapes.SHAPE_*``), int."""
        return self.shape.shape_id

    @property
    def shape_params(self):
        """Shape parameters handed to the kernels [m], tuple of 3 floats."""
        return self.shape.params


def bodies_to_arrays(bodies):
    """Model columns of a sequence of bodies, for bulk adds.

    Returns a dict of NumPy arrays: mass (N,) [kg], inertia (N, 3) principal [kg m^2] in body axes,
    shape_id (N,) int32, shape_params (N, 3) [m], bounding_radius (N,) [m].
    """
    bodies = list(bodies)
    for i, body in enumerate(bodies):
        if not isinstance(body, Body):
            raise TypeError(f"bodies[{i}] must be a Body, got {type(body).__name__}")
    n = len(bodies)
    return {
        "mass": np.array([b.mass for b in bodies], dtype=np.float64).reshape(n),
        "inertia": np.array([b.inertia for b in bodies], dtype=np.float64).reshape(n, 3),
        "shape_id": np.array([b.shape_id for b in bodies], dtype=np.int32).reshape(n),
        "shape_params": np.array([b.shape_params for b in bodies], dtype=np.float64).reshape(n, 3),
        "bounding_radius": np.array([b.bounding_radius for b in bodies], dtype=np.float64).reshape(n),
    }


def kinetic_energy(mass, inertia, v, omega):
    """Total kinetic energy sum(m v.v / 2 + omega.I omega / 2) [J], a float, of bodies (the one home of
    the formula).

    mass (M,) [kg]; inertia (M, 3) principal moments [kg m^2] in body axes; v (M, 3) velocity [m/s]
    in any inertial frame; omega (M, 3) angular velocity [rad/s] in BODY axes (the axes of
    ``inertia``). A single body may pass a scalar mass and (3,) vectors.
    """
    mass, inertia, v, omega = (np.asarray(x, dtype=np.float64) for x in (mass, inertia, v, omega))
    return float(0.5 * np.sum(mass * np.sum(v * v, axis=-1)) + 0.5 * np.sum(inertia * omega * omega))


def angular_momentum(mass, inertia, r, v, q, omega, about=(0.0, 0.0, 0.0)):
    """Total angular momentum sum(m (r - about) x v) + sum(spin) [kg m^2/s], (3,), about the fixed point
    ``about`` [m], in the axes of the frame of r and v (the one home of the formula).

    mass (M,) [kg]; r (M, 3) [m] and v (M, 3) [m/s] in an inertial frame. The spin is taken in one of
    two forms:

    * ``q`` (M, 4) attitudes body -> frame (x, y, z, w): ``inertia`` (M, 3) principal moments
      [kg m^2] and ``omega`` (M, 3) [rad/s] in BODY axes; spin = R(q) (I omega).
    * ``q=None``: ``inertia`` (M, 3, 3) inertia tensors [kg m^2] and ``omega`` (M, 3) [rad/s], both in
      FRAME axes; spin = I omega.
    """
    mass = np.asarray(mass, dtype=np.float64)
    r, v, omega = (np.asarray(x, dtype=np.float64) for x in (r, v, omega))
    d = r - np.asarray(about, dtype=np.float64)
    if q is None:
        spin = np.einsum("nij,nj->i", np.asarray(inertia, dtype=np.float64), omega)
    else:
        spin = np.einsum("nij,nj->i", quat_to_matrix(q), np.asarray(inertia, dtype=np.float64) * omega)
    return np.cross(d, mass[:, None] * v).sum(axis=0) + spin


__all__ = ["Body", "bodies_to_arrays", "INERTIA_REL_TOL", "kinetic_energy", "angular_momentum"]
