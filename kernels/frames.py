"""Frame and Earth-shape helpers shared by the kernels (one home for each formula).

- ``rotate_z(theta, x)``: Rz(theta) x, ECF -> ECI components for theta the Earth rotation angle
  (``rotate_z(-theta, x)`` goes back).
- ``surface_radius(x, a, f)``: the spheroid radius a (1 - f sin^2 phi) under the direction of x.

The Earth angle and rate of a run, ``earth_angle(p, t)`` and ``omega_earth(p)``, read the per-run
``DynParams`` and stay in ``kernels.dynamics`` with it.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile


@wp.func
def rotate_z(theta: wp.float64, x: wp.vec3d) -> wp.vec3d:
    """Rz(theta) x: ECF -> ECI components for theta the Earth rotation angle."""
    c = wp.cos(theta)
    s = wp.sin(theta)
    return wp.vec3d(c * x[0] - s * x[1], s * x[0] + c * x[1], x[2])


@wp.func
def surface_radius(x: wp.vec3d, radius_equator: wp.float64, flattening: wp.float64) -> wp.float64:
    """Spheroid radius [m] under the direction of x, a (1 - f sin^2 phi) (geocentric latitude phi;
    within 30 m of the ellipsoid: enough for a re-entry threshold or a surface check, and
    frame-independent since only z matters)."""
    s = x[2] / wp.length(x)
    return radius_equator * (wp.float64(1.0) - flattening * s * s)
