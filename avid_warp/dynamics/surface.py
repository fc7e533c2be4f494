"""Initial states against the Earth's surface: positions below a minimum altitude and orbits that meet it.

A state added to a simulation is refused (``ValueError`` naming the row) when

- its geodetic altitude over the WGS84 ellipsoid is below ``min_altitude`` [m], or
- (unless the caller opts in with ``suborbital=True``) its osculating two-body orbit reaches below
  ``min_altitude`` before it escapes: the altitude tested is that of the periapsis point (for a
  circular orbit, the equatorial radius, where an orbit of constant radius is lowest). The lowest
  geodetic point of a conic lies within the ellipsoid's 21 km of flattening of its periapsis, which is
  the accuracy of this screen; it is meant to catch a state given in the wrong unit, frame or sign,
  not to predict a re-entry.

Latitude and altitude do not depend on the rotation about z, so a position in ECI and in ECF gives
the same altitude; the orbit uses the inertial velocity (v + omega x r in ECF: ``frames.inertial_velocity``).

Device twin of the periapsis altitude: kernels/kepler.py (the exact two-body arc's surface test).
"""

import numpy as np

from ..constants import WGS84_A
from ..coords.geodetic import Ellipsoid, ecf_to_geodetic_position
from ..frames import Earth, inertial_velocity

_WGS84 = Ellipsoid()
_CIRCULAR_E = 1e-10  # below this eccentricity the periapsis direction is undefined: use the equator
SCREEN_MARGIN = 1.0
"""[m] rows whose bound |r| - a clears the floor by this much skip the exact geodetic inverse (its error
is below 1e-6 m): same decisions, same messages, without the Newton iterations for every row."""


def geodetic_altitude(r):
    """Geodetic altitude [m] over WGS84 of positions ``r`` (N, 3) [m] in ECI or ECF."""
    return ecf_to_geodetic_position(np.asarray(r, dtype=np.float64).reshape(-1, 3), _WGS84)[:, 2]


def periapsis_altitude(r, v_inertial, mu):
    """Geodetic altitude [m] of the lowest point each osculating orbit (N, 3 position [m] and inertial
    velocity [m/s] in one frame) still has ahead of it: its periapsis, or the current position for an
    orbit leaving on an escape path (non-negative energy, past periapsis)."""
    return _periapsis_altitude(r, v_inertial, mu, None)


def _screened_altitude(r, floor):
    """Geodetic altitude [m] of positions ``r`` (N, 3) [m] where it may be below ``floor`` [m]; elsewhere
    (|r| - a >= floor + SCREEN_MARGIN) the lower bound |r| - a >= floor. The ellipsoid lies inside the
    sphere of radius a, so the signed distance to it is >= |r| - a: the bound only skips the exact inverse
    for rows that certainly pass. ``floor`` None: exact everywhere (``geodetic_altitude``)."""
    r = np.asarray(r, dtype=np.float64).reshape(-1, 3)
    if floor is None:
        return geodetic_altitude(r)
    bound = np.sqrt(np.einsum("ij,ij->i", r, r)) - WGS84_A
    near = ~(bound >= floor + SCREEN_MARGIN)  # NaN rows take the exact path too
    if np.any(near):
        bound[near] = geodetic_altitude(r[near])
    return bound


def _periapsis_altitude(r, v_inertial, mu, floor):
    """``periapsis_altitude``, exact where the altitude may be below ``floor`` [m]; elsewhere the bound
    r_p - a >= floor + SCREEN_MARGIN (``_orbit_bound``; floor None: exact everywhere)."""
    r = np.asarray(r, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(v_inertial, dtype=np.float64).reshape(-1, 3)
    if floor is None:
        return _exact_periapsis_altitude(r, v, mu, None)
    bound = _orbit_bound(r, v, mu)
    near = ~(bound >= floor + SCREEN_MARGIN)  # NaN rows take the exact path too
    if np.any(near):
        bound[near] = _exact_periapsis_altitude(r[near], v[near], mu, floor)
    return bound


def _orbit_bound(r, v, mu):
    """r_p - a [m] per row: the periapsis radius of the osculating conic less the equatorial radius, from
    the energy and |h|^2 = |r|^2 |v|^2 - (r . v)^2 (no cross product, no eccentricity vector). A lower
    bound of the altitude ``periapsis_altitude`` tests (the periapsis point, or for an escaping orbit the
    current position, both at radii >= r_p, lie outside the sphere r_p - a above the ellipsoid's
    circumscribed sphere) to within the rounding of the near-circular e (cm), far inside SCREEN_MARGIN."""
    rr = np.einsum("ij,ij->i", r, r)
    vv = np.einsum("ij,ij->i", v, v)
    rv = np.einsum("ij,ij->i", r, v)
    h2 = np.maximum(rr * vv - rv * rv, 0.0)
    energy = 0.5 * vv - mu / np.sqrt(rr)
    e = np.sqrt(np.maximum(1.0 + 2.0 * energy * h2 / (mu * mu), 0.0))
    return h2 / (mu * (1.0 + e)) - WGS84_A


def _exact_periapsis_altitude(r, v, mu, floor):
    """``periapsis_altitude`` of rows (N, 3) ``r`` [m], ``v`` [m/s]; its geodetic inverses exact where the
    altitude may be below ``floor`` [m] (``_screened_altitude``; None: exact everywhere)."""
    rn = np.linalg.norm(r, axis=1)
    rv = np.einsum("ij,ij->i", r, v)
    e_vec = ((np.einsum("ij,ij->i", v, v) - mu / rn)[:, None] * r - rv[:, None] * v) / mu
    e = np.linalg.norm(e_vec, axis=1)
    h2 = np.einsum("ij,ij->i", *(2 * [np.cross(r, v)]))
    r_p = h2 / (mu * (1.0 + e))
    elliptic = e > _CIRCULAR_E
    direction = np.where(elliptic[:, None], e_vec / np.maximum(e, _CIRCULAR_E)[:, None], 0.0)
    altitude = r_p - WGS84_A  # circular: the equator, where an orbit of constant radius is lowest
    if np.any(elliptic):
        altitude[elliptic] = _screened_altitude(r_p[elliptic, None] * direction[elliptic], floor)
    # escape is decided by the energy, not by e >= 1: a bound radial climb (e = 1 exactly, or rounded
    # above it) falls back into the Earth
    unbound = 0.5 * np.einsum("ij,ij->i", v, v) - mu / rn >= 0.0
    escaping = unbound & (rv >= 0.0)
    if np.any(escaping):
        altitude[escaping] = _screened_altitude(r[escaping], floor)
    return altitude


def check_states(r, v, *, frame, earth_omega, mu, min_altitude, suborbital, names):
    """ValueError naming the first offending row (and how many there are) of states ``r`` [m], ``v``
    [m/s] (N, 3) in ``frame`` ("ECI"/"ECF"); ``names(i)`` gives row i's name. ``mu`` None skips the
    orbit test (a uniform field has no orbit); ``min_altitude`` None skips both tests. The positions
    are tested first (``check_positions``), then the orbits (``check_orbits``)."""
    check_positions(r, min_altitude=min_altitude, names=names)
    if not suborbital:
        check_orbits(r, v, frame=frame, earth_omega=earth_omega, mu=mu, min_altitude=min_altitude, names=names)


def check_positions(r, *, min_altitude, names):
    """ValueError naming the first row (and how many there are) of positions ``r`` (N, 3) [m] in ECI or
    ECF below ``min_altitude`` [m] (None: no test); ``names(i)`` gives row i's name."""
    if min_altitude is None:
        return
    altitude = _screened_altitude(r, min_altitude)
    _refuse(altitude < min_altitude, altitude, names, min_altitude,
            "is at a geodetic altitude of {:.6g} m, below min_altitude = {:g} m (inside the Earth?); check "
            "the unit (m) and frame of r, or lower Simulation(min_altitude=...)")


def check_orbits(r, v, *, frame, earth_omega, mu, min_altitude, names):
    """ValueError naming the first row (and how many there are) of states ``r`` [m], ``v`` [m/s] (N, 3)
    in ``frame`` whose orbit reaches below ``min_altitude`` [m] (None, or ``mu`` None: no test)."""
    if min_altitude is None or mu is None:
        return
    v_in = np.asarray(v, dtype=np.float64).reshape(-1, 3)
    if frame == "ECF":
        v_in = inertial_velocity(Earth(omega=float(earth_omega)), r, v_in)
    low = _periapsis_altitude(r, v_in, mu, min_altitude)
    _refuse(low < min_altitude, low, names, min_altitude,
            "has an orbit whose periapsis is at a geodetic altitude of {:.6g} m, below min_altitude = {:g} m: "
            "it meets the Earth; pass suborbital=True for a sub-orbital start (launch, missile, re-entry)")


def _refuse(bad, values, names, limit, text):
    rows = np.nonzero(bad)[0]
    if rows.size:
        i = int(rows[0])
        more = f" ({rows.size} rows in all)" if rows.size > 1 else ""
        raise ValueError(f"object {names(i)!r} (row {i}) " + text.format(float(values[i]), limit) + more)
