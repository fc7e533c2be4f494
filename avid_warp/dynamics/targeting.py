"""Impulsive targeting on two-body orbits: rendezvous and intercept (Lambert), Hohmann transfers, the IADC
GEO graveyard raise and a linear collision-avoidance burn refined on the exact Kepler propagation.

All host-side NumPy, SI units (m, m/s, s, m^3/s^2), states in an inertial frame centred on the attracting
body (named ECI here; any such frame works). Every manoeuvre is impulsive (an instantaneous velocity
change) and every coast is two-body motion (``kepler.propagate``): no drag, J2, third bodies or finite
burn arcs. docs/targeting.md lists what each function solves and the accuracy its tests measure.

Local frames (rows of a 3x3 matrix M, so ``x_local = M @ x_eci`` and ``x_eci = M.T @ x_local``):
  RTN: R = r/|r| (radial), N = (r x v)/|r x v| (orbit normal), T = N x R (transverse, along-track for
       a circular orbit); the convention of ``avid_warp.collision.conjunctions.rtn_axes``.
  VNB: V = v/|v| (velocity), N = (r x v)/|r x v| (orbit normal), B = V x N (binormal, radially outward
       for a circular orbit).
"""

from typing import NamedTuple

import numpy as np

from ..constants import EGM2008_GM
from ..validation import as_float_array, positive
from .kepler import propagate
from .lambert import LEFT, RIGHT, lambert

HOHMANN_CIRCULAR_TOL = 1e-6
"""Largest eccentricity [-] ``hohmann_burns`` accepts as a circular starting orbit."""
IADC_GRAVEYARD_BASE = 235.0e3
"""Constant term of the IADC GEO re-orbit altitude increase [m] (IADC-02-01, sec. 5.3.1)."""
IADC_GRAVEYARD_SRP = 1000.0e3
"""Metres of extra altitude per unit of Cr * A/m [m^2/kg] in the IADC rule [m kg/m^2]."""
CR_MAX = 2.5
"""Largest radiation-pressure coefficient accepted [-] (as ``Simulation.add``)."""
STM_STEP = 1e-3
"""Velocity step of the central finite differences of the Kepler transition matrix [m/s]."""
AVOID_MAX_NEWTON = 3
"""Most Newton iterations of ``avoidance_burn`` on the exact propagation [-]."""
AVOID_NEWTON_TOL = 1e-6
"""Relative miss-distance error at which the Newton refinement stops early [-]."""
AVOID_ACCEPT_TOL = 1e-2
"""Largest relative miss-distance error ``avoidance_burn`` returns (else RuntimeError) [-]."""


class Rendezvous(NamedTuple):
    """Two-impulse rendezvous (``rendezvous``); vectors in the frame of the inputs, shape (3,) or (N, 3)."""

    dv1_eci: np.ndarray  #: delta-v at departure [m/s]: v_depart_eci - v1_eci
    dv2_eci: np.ndarray  #: delta-v at arrival [m/s]: target velocity there - v_arrive_eci
    v_depart_eci: np.ndarray  #: transfer-orbit velocity at departure [m/s]
    v_arrive_eci: np.ndarray  #: transfer-orbit velocity at arrival [m/s]
    r_meet_eci: np.ndarray  #: target's position at arrival (departure + tof) [m]
    v_target_eci: np.ndarray  #: target's velocity at arrival [m/s]


class Intercept(NamedTuple):
    """One-impulse intercept (``transfer``); vectors in the frame of the inputs, shape (3,) or (N, 3)."""

    dv1_eci: np.ndarray  #: delta-v at departure [m/s]
    v_depart_eci: np.ndarray  #: transfer-orbit velocity at departure [m/s]
    v_arrive_eci: np.ndarray  #: transfer-orbit velocity at r2 [m/s]


class PlannedImpulse(NamedTuple):
    """One planned impulse: ``t_offset`` [s] after the epoch of the state it was planned from, delta-v
    ``dv_eci`` [m/s] (3,) in the inertial frame of that state. ``burn(t0, isp)`` makes it the
    ``avid_warp.propulsion.ImpulsiveBurn`` a simulation flies (``sim.add_burn``)."""

    t_offset: float
    dv_eci: np.ndarray

    def burn(self, t0, isp):
        """The ``ImpulsiveBurn`` at simulation time t0 + t_offset [s], inertial axes, Isp ``isp`` [s]."""
        from ..propulsion.burns import ImpulsiveBurn  # lazy: dynamics sits below propulsion in the layers

        return ImpulsiveBurn(self.dv_eci, float(t0) + float(self.t_offset), frame="inertial", isp=isp)


class AvoidanceBurn(NamedTuple):
    """Result of ``avoidance_burn``."""

    t_offset: float  #: burn time [s] after the epoch of (r_eci, v_eci): tca - lead_time
    dv_eci: np.ndarray  #: delta-v [m/s] (3,), inertial
    dv_local: np.ndarray  #: the same delta-v in the primary's ``frame`` axes at the burn [m/s] (3,)
    frame: str  #: "RTN" or "VNB"
    miss_before: float  #: separation [m] without the burn (at tca, or in the encounter plane)
    miss_after: float  #: separation [m] with the burn, by exact Kepler propagation
    iterations: int  #: Newton iterations spent on the exact propagation


# -- checks and frames -----------------------------------------------------------------------------
def _vec(x, field):
    """A finite float64 (3,) or (N, 3) array."""
    arr = as_float_array(x, field)
    if arr.shape[-1:] != (3,) or arr.ndim > 2:
        raise ValueError(f"{field} must have shape (3,) or (N, 3) [inertial components], got {arr.shape}")
    return arr


def _nonzero(arr, field):
    norm = np.linalg.norm(arr, axis=-1)
    if np.any(norm == 0.0):
        raise ValueError(f"{field} must be a non-zero vector (|{field}| > 0), got a zero vector")
    return arr


def _state(r, v, r_field, v_field, *, single=False):
    r = _nonzero(_vec(r, r_field), r_field)
    v = _vec(v, v_field)
    if v.shape != r.shape:
        raise ValueError(f"{v_field} must have the shape of {r_field} {r.shape}, got {v.shape}")
    if single and r.shape != (3,):
        raise ValueError(f"{r_field} must have shape (3,), got {r.shape}")
    h = np.linalg.norm(np.cross(r, v), axis=-1)
    if np.any(~(h > 0.0)):
        raise ValueError(f"{r_field} x {v_field} must be non-zero (no orbit plane for a radial or zero velocity)")
    return r, v


def rtn_basis(r_eci, v_eci):
    """Radial-transverse-normal axes of the state (r_eci [m], v_eci [m/s]), shape (3,) each: a 3x3 matrix
    whose ROWS are R, T, N in ECI (module docstring), so ``dv_rtn = M @ dv_eci``, ``dv_eci = M.T @ dv_rtn``.
    ValueError if r_eci = 0 or r_eci x v_eci = 0."""
    r, v = _state(r_eci, v_eci, "r_eci", "v_eci", single=True)
    radial = r / np.linalg.norm(r)
    h = np.cross(r, v)
    normal = h / np.linalg.norm(h)
    return np.stack([radial, np.cross(normal, radial), normal])


def vnb_basis(r_eci, v_eci):
    """Velocity-normal-binormal axes of the state (r_eci [m], v_eci [m/s]), shape (3,) each: a 3x3 matrix
    whose ROWS are V, N, B in ECI (module docstring), so ``dv_vnb = M @ dv_eci``, ``dv_eci = M.T @ dv_vnb``.
    ValueError if r_eci = 0 or r_eci x v_eci = 0 (which includes v_eci = 0)."""
    r, v = _state(r_eci, v_eci, "r_eci", "v_eci", single=True)
    along = v / np.linalg.norm(v)
    h = np.cross(r, v)
    normal = h / np.linalg.norm(h)
    return np.stack([along, normal, np.cross(along, normal)])


def _basis(frame, r, v):
    if frame == "RTN":
        return rtn_basis(r, v)
    if frame == "VNB":
        return vnb_basis(r, v)
    raise ValueError(f"frame must be 'RTN' or 'VNB', got {frame!r}")


def _tof(tof, n, field="tof"):
    tof = as_float_array(tof, field)
    if tof.ndim > 1 or (tof.ndim == 1 and tof.shape[0] != n):
        raise ValueError(f"{field} must be a scalar or have shape ({n},) [s], got {tof.shape}")
    if np.any(tof <= 0.0):
        raise ValueError(f"{field} must be > 0 s, got {float(tof.ravel()[np.argmax(tof.ravel() <= 0.0)])!r}")
    return tof


def _lambert(r1, r2, tof, mu, prograde, revs, branch, v1, v2_target, where):
    """Lambert velocities, the multi-revolution branch picked by ``branch`` or by the least total delta-v."""
    if branch not in (None, LEFT, RIGHT):
        raise ValueError(f"branch must be None (least delta-v), LEFT (0) or RIGHT (1), got {branch!r}")
    try:
        va, vb = lambert(r1, r2, tof, mu=mu, prograde=prograde, revs=revs)
    except ValueError as exc:
        raise ValueError(f"no transfer from r1_eci to {where} in tof: {exc}") from exc
    if revs == 0:
        return va, vb
    if branch is None:
        cost = np.linalg.norm(va - v1, axis=-1)
        if v2_target is not None:
            cost = cost + np.linalg.norm(v2_target - vb, axis=-1)
        pick = np.argmin(cost, axis=0)  # per problem: LEFT (0) or RIGHT (1)
    else:
        pick = np.full(va.shape[1:-1], branch)
    if va.ndim == 2:
        return va[pick], vb[pick]
    idx = np.arange(va.shape[1])
    return va[pick, idx], vb[pick, idx]


# -- Lambert targeting -----------------------------------------------------------------------------
def rendezvous(r1_eci, v1_eci, r2_eci, v2_eci, tof, *, mu=EGM2008_GM, revs=0, prograde=True, branch=None):
    """Two-impulse rendezvous: the chaser at (r1_eci, v1_eci) meets the target and matches its velocity
    after ``tof``.

    r1_eci [m], v1_eci [m/s]: the chaser at departure (t = 0), shape (3,) or (N, 3), inertial.
    r2_eci [m], v2_eci [m/s]: the TARGET AT DEPARTURE TIME (t = 0), same frame and shape; it is carried to
        the arrival time by Kepler propagation over ``tof`` (two-body, ``kepler.propagate``).
    tof: time of flight [s] > 0, scalar or (N,). mu: GM [m^3/s^2] > 0.
    revs: complete revolutions of the transfer (integer >= 0); for revs >= 1 ``branch`` picks Lambert's
        LEFT or RIGHT solution (``avid_warp.dynamics.lambert``), None the one of least |dv1| + |dv2|.
    prograde: transfer angular momentum with h_z >= 0 (True) or < 0 (False), as ``lambert``.
    Returns ``Rendezvous(dv1_eci, dv2_eci, v_depart_eci, v_arrive_eci, r_meet_eci, v_target_eci)``:
    dv1 = v_depart - v1 at departure, dv2 = v_target - v_arrive at arrival [m/s].
    Raises ValueError (argument named) for non-finite input, zero positions, r x v = 0, tof <= 0, mu <= 0,
    and when no transfer exists: the chaser's and the target's arrival positions collinear with the
    centre (transfer angle 0 or 180 deg) or, for revs >= 1, tof below the minimum of that many revolutions.
    The transfer orbit is not checked against the Earth's surface.
    """
    r1, v1 = _state(r1_eci, v1_eci, "r1_eci", "v1_eci")
    r2, v2 = _state(r2_eci, v2_eci, "r2_eci", "v2_eci")
    if r2.shape != r1.shape:
        raise ValueError(f"r2_eci must have the shape of r1_eci {r1.shape}, got {r2.shape}")
    mu = positive(mu, "mu")
    tof = _tof(tof, 1 if r1.ndim == 1 else r1.shape[0])
    r_meet, v_target = propagate(r2, v2, tof, mu=mu)
    va, vb = _lambert(r1, r_meet, tof, mu, prograde, revs, branch, v1, v_target,
                      "the target's arrival position (r2_eci, v2_eci propagated by tof)")
    return Rendezvous(va - v1, v_target - vb, va, vb, r_meet, v_target)


def transfer(r1_eci, v1_eci, r2_eci, tof, *, mu=EGM2008_GM, revs=0, prograde=True, branch=None):
    """One-impulse intercept: the delta-v at (r1_eci, v1_eci) that reaches the point r2_eci after ``tof``.

    r1_eci [m], v1_eci [m/s]: the chaser at departure, shape (3,) or (N, 3), inertial.
    r2_eci [m]: the position to reach AT ARRIVAL (departure + tof), same frame and shape.
    tof [s] > 0, mu [m^3/s^2] > 0, revs, prograde, branch (None: least |dv1|): as ``rendezvous``.
    Returns ``Intercept(dv1_eci, v_depart_eci, v_arrive_eci)`` [m/s]; no arrival burn is planned.
    Raises ValueError as ``rendezvous``.
    """
    r1, v1 = _state(r1_eci, v1_eci, "r1_eci", "v1_eci")
    r2 = _nonzero(_vec(r2_eci, "r2_eci"), "r2_eci")
    if r2.shape != r1.shape:
        raise ValueError(f"r2_eci must have the shape of r1_eci {r1.shape}, got {r2.shape}")
    mu = positive(mu, "mu")
    tof = _tof(tof, 1 if r1.ndim == 1 else r1.shape[0])
    va, vb = _lambert(r1, r2, tof, mu, prograde, revs, branch, v1, None, "r2_eci")
    return Intercept(va - v1, va, vb)


# -- Hohmann and the graveyard orbit ---------------------------------------------------------------
def hohmann(r1, r2, *, mu=EGM2008_GM):
    """Hohmann transfer between coplanar circular orbits of radii r1 -> r2 [m] (both > 0).

    Returns (dv1, dv2, tof): the two along-track speed changes [m/s], SIGNED (> 0 along the velocity:
    a raise, r2 > r1, has both > 0; a lowering both < 0; magnitudes are abs()), and the transfer time
    [s], half the period of the ellipse of semi-major axis (r1 + r2)/2. Scalars (floats).
    """
    r1 = positive(r1, "r1")
    r2 = positive(r2, "r2")
    mu = positive(mu, "mu")
    a = 0.5 * (r1 + r2)
    dv1 = np.sqrt(mu / r1) * (np.sqrt(r2 / a) - 1.0)
    dv2 = np.sqrt(mu / r2) * (1.0 - np.sqrt(r1 / a))
    return float(dv1), float(dv2), float(np.pi * np.sqrt(a**3 / mu))


def _eccentricity(r, v, mu):
    e_vec = ((np.dot(v, v) - mu / np.linalg.norm(r)) * r - np.dot(r, v) * v) / mu
    return float(np.linalg.norm(e_vec))


def hohmann_burns(r_eci, v_eci, r_target, *, mu=EGM2008_GM, circular_tol=HOHMANN_CIRCULAR_TOL):
    """The two burns of a Hohmann transfer from the circular state (r_eci [m], v_eci [m/s]), shape (3,),
    to the coplanar circular orbit of radius ``r_target`` [m] > 0.

    Returns (burn1, burn2), ``PlannedImpulse(t_offset [s], dv_eci [m/s])``, delta-v IN ECI (the frame of
    the input): burn1 at t_offset 0 along v_eci; burn2 at the half period of the transfer ellipse, from
    the Kepler-propagated transfer state, equal to the circular velocity there (magnitude sqrt(mu/|r|),
    perpendicular to r in the orbit plane) minus the transfer velocity: along-track to rounding.
    The starting orbit must be circular: eccentricity <= ``circular_tol`` (default HOHMANN_CIRCULAR_TOL),
    else ValueError naming the eccentricity; ValueError also for r_eci x v_eci = 0, r_target <= 0, mu <= 0.
    """
    r, v = _state(r_eci, v_eci, "r_eci", "v_eci", single=True)
    mu = positive(mu, "mu")
    r_target = positive(r_target, "r_target")
    circular_tol = positive(circular_tol, "circular_tol")
    ecc = _eccentricity(r, v, mu)
    if ecc > circular_tol:
        raise ValueError(f"r_eci, v_eci must be a circular orbit (eccentricity <= circular_tol = {circular_tol:g}), "
                         f"got eccentricity {ecc:.3g}")
    dv1, _, tof = hohmann(np.linalg.norm(r), r_target, mu=mu)
    dv1_eci = dv1 * v / np.linalg.norm(v)
    r_a, v_a = propagate(r, v + dv1_eci, tof, mu=mu)
    h = np.cross(r_a, v_a)
    along = np.cross(h, r_a)
    v_circ = np.sqrt(mu / np.linalg.norm(r_a)) * along / np.linalg.norm(along)
    return PlannedImpulse(0.0, dv1_eci), PlannedImpulse(tof, v_circ - v_a)


def iadc_graveyard_delta_altitude(cr, area_over_mass):
    """Minimum altitude increase [m] above the GEO altitude for end-of-life re-orbit, IADC rule
    (IADC-02-01 Space Debris Mitigation Guidelines, sec. 5.3.1): 235 km + 1000 km * Cr * A/m.

    cr: radiation-pressure coefficient [-] in [0, CR_MAX]; area_over_mass: A/m [m^2/kg] >= 0.
    """
    cr = positive(cr, "cr", allow_zero=True)
    if cr > CR_MAX:
        raise ValueError(f"cr must be in [0, {CR_MAX}], got {cr!r}")
    am = positive(area_over_mass, "area_over_mass", allow_zero=True)
    return IADC_GRAVEYARD_BASE + IADC_GRAVEYARD_SRP * cr * am


def graveyard_raise(r_eci, v_eci, delta_altitude, *, mu=EGM2008_GM, circular_tol=HOHMANN_CIRCULAR_TOL):
    """Hohmann raise of the circular orbit (r_eci [m], v_eci [m/s]) by ``delta_altitude`` [m] > 0 (e.g.
    ``iadc_graveyard_delta_altitude(cr, a_over_m)`` from GEO): ``hohmann_burns`` to |r_eci| + delta_altitude.
    Returns (burn1, burn2) as ``hohmann_burns`` (delta-v in ECI)."""
    delta_altitude = positive(delta_altitude, "delta_altitude")
    r = _nonzero(_vec(r_eci, "r_eci"), "r_eci")
    return hohmann_burns(r, v_eci, float(np.linalg.norm(r)) + delta_altitude, mu=mu, circular_tol=circular_tol)


# -- collision avoidance ---------------------------------------------------------------------------
def _direction(direction, frame):
    """Unit burn direction in ``frame`` axes, or None for the minimum-norm mode."""
    if direction is None:
        return np.array([0.0, 1.0, 0.0]) if frame == "RTN" else np.array([1.0, 0.0, 0.0])
    if isinstance(direction, str):
        if direction == "min-norm":
            return None
        raise ValueError(f"direction must be None (along-track), 'min-norm' or a 3-vector in {frame} axes, "
                         f"got {direction!r}")
    u = _nonzero(as_float_array(direction, "direction", shape=(3,)), "direction")
    return u / np.linalg.norm(u)


class _Encounter:
    """Separation of the primary from the secondary at tca as a function of the burn's delta-v (exact Kepler)."""

    def __init__(self, r_b, v_b, lead_time, r_sec, v_sec, mu):
        self.r_b, self.v_b, self.lead, self.r_sec, self.v_sec, self.mu = r_b, v_b, lead_time, r_sec, v_sec, mu

    def miss(self, dv):
        """Separation vectors [m] for delta-v rows dv (K, 3) [m/s]: r_primary(tca) - r_secondary(tca),
        projected on the encounter plane (normal to the relative velocity) when v_sec is given."""
        dv = np.atleast_2d(dv)
        r_t, v_t = propagate(np.broadcast_to(self.r_b, dv.shape), self.v_b + dv, self.lead, mu=self.mu)
        d = r_t - self.r_sec
        if self.v_sec is None:
            return d
        w = v_t - self.v_sec
        wn = np.linalg.norm(w, axis=1, keepdims=True)
        if np.any(wn == 0.0):
            raise ValueError("v_secondary_at_tca_eci must differ from the primary's velocity at tca (no encounter "
                             "plane for zero relative velocity)")
        w = w / wn
        return d - np.sum(d * w, axis=1, keepdims=True) * w

    def jacobian(self):
        """d miss / d dv (3, 3) [s]: the position block of the Kepler state transition matrix from the burn
        to tca (projected as ``miss``), by central differences of step STM_STEP."""
        steps = np.vstack([np.eye(3), -np.eye(3)]) * STM_STEP
        m = self.miss(steps)
        return (m[:3] - m[3:]).T / (2.0 * STM_STEP)


def _scalar_step(d, a, target):
    """Smallest |s| with |d + s a| = target (linear model), ValueError when none is real."""
    aa, b, c = np.dot(a, a), np.dot(d, a), np.dot(d, d) - target * target
    disc = b * b - aa * c
    if disc < 0.0:
        closest = np.sqrt(max(np.dot(d, d) - b * b / aa, 0.0))
        raise ValueError(f"miss_distance {target:.6g} m cannot be reached along the burn direction: the closest "
                         f"separation it gives is {closest:.6g} m (choose another direction or miss_distance)")
    q = -(b + np.copysign(np.sqrt(disc), b if b != 0.0 else 1.0))
    roots = (q / aa, c / q) if q != 0.0 else (0.0, 0.0)
    return min(roots, key=abs)


def _min_norm_step(jac, d, target):
    """Least |x| with |d + jac x| = target > |d| (the linear model's exact minimum-norm delta-v [m/s]).

    With jac = U S V^T and c = U^T d, stationarity gives (c + S y)_i = c_i / ((1 - q_i) + t q_i), q_i =
    s_i^2/s_1^2, for one t in (0, 1] fixed by the constraint (found by bisection on log t); when that
    constraint cannot be met for t > 0 (c has no component on the most sensitive axis: e.g. a direct hit,
    d = 0) the solution is t = 0 with the free part along the first right singular vector."""
    u, sv, vt = np.linalg.svd(jac)
    if not sv[0] > 0.0:
        raise ValueError("the burn does not change the separation at tca (zero Kepler sensitivity): change lead_time")
    c = u.T @ d
    q = (sv / sv[0]) ** 2
    lead_axes = q >= 1.0 - 1e-12

    def reached(t):
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            terms = c * c / ((1.0 - q) + t * q) ** 2
        return float(np.sum(np.where(c == 0.0, 0.0, terms)))

    y = np.zeros(3)
    rest = ~lead_axes
    if np.sum((c[lead_axes]) ** 2) == 0.0 and _reached_rest(c, q, rest) <= target * target:
        y[rest] = sv[rest] / sv[0] ** 2 * c[rest] / (1.0 - q[rest])
        free = np.sqrt(max(target * target - _reached_rest(c, q, rest), 0.0))
        y[0] = free / sv[0]
        return vt.T @ y
    lo, hi = -745.0, 0.0  # log t: reached(exp(lo)) > target^2 >= reached(1) = |d|^2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if reached(np.exp(mid)) > target * target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-14:
            break
    t = np.exp(0.5 * (lo + hi))
    y = (1.0 - t) * sv / sv[0] ** 2 * c / ((1.0 - q) + t * q)
    return vt.T @ y


def _reached_rest(c, q, rest):
    """|c + S y|^2 of the axes ``rest`` at t = 0 (``_min_norm_step``'s hard case)."""
    return float(np.sum(c[rest] ** 2 / (1.0 - q[rest]) ** 2))


def _correction(jac, d, target, u_eci):
    """Newton step [m/s] on |miss| = target from separation d: along u_eci (the smaller root of the linear
    model) or, u_eci None, the least-norm step along the gradient jac^T d/|d| of |miss|."""
    if u_eci is not None:
        return _scalar_step(d, jac @ u_eci, target) * u_eci
    grad = jac.T @ (d / np.linalg.norm(d))
    return (target - np.linalg.norm(d)) * grad / np.dot(grad, grad)


def avoidance_burn(r_eci, v_eci, r_secondary_at_tca_eci, tca, lead_time, miss_distance, *, mu=EGM2008_GM,
                   frame="RTN", direction=None, v_secondary_at_tca_eci=None):
    """Impulsive collision-avoidance burn at tca - lead_time that puts the primary ``miss_distance`` [m] from
    the secondary at the time of closest approach ``tca``.

    r_eci [m], v_eci [m/s]: the primary at t = 0, shape (3,), inertial. r_secondary_at_tca_eci [m]: the
    secondary's position at tca, same frame. tca [s] > 0 after t = 0; lead_time [s] in (0, tca]: the burn is
    at t_offset = tca - lead_time. miss_distance [m]: the separation wanted, larger than the unperturbed one.
    frame: "RTN" or "VNB", the primary's local axes at the burn (module docstring) in which ``direction`` is
        given and ``dv_local`` returned.
    direction: None: along-track (T of RTN, V of VNB); a 3-vector in ``frame`` axes: that direction (either
        sign: the smaller burn); "min-norm": any direction, the least |dv| that reaches miss_distance.
    v_secondary_at_tca_eci: None: the separation is |r_primary(tca) - r_secondary(tca)| at the fixed time tca;
        a velocity [m/s]: it is measured in the encounter plane (normal to the relative velocity at tca),
        the closest-approach distance of rectilinear relative motion near tca.
    Method: the separation's Jacobian with respect to the delta-v (the position block of the Kepler state
    transition matrix from the burn to tca, by central finite differences of ``kepler.propagate``) gives the
    linear solution (along a direction: the smaller root of |d + s J u| = miss_distance; "min-norm": the least
    |x| with |d + J x| = miss_distance, by the SVD of J); then up to AVOID_MAX_NEWTON Newton steps with the same
    Jacobian on the exact Kepler propagation bring the achieved miss within AVOID_NEWTON_TOL (relative), at
    worst AVOID_ACCEPT_TOL. Returns ``AvoidanceBurn``. Raises ValueError naming the argument for bad input, a
    miss_distance not above the unperturbed miss, or one the direction cannot reach; RuntimeError if the
    refinement ends more than AVOID_ACCEPT_TOL off.
    """
    r, v = _state(r_eci, v_eci, "r_eci", "v_eci", single=True)
    r_sec = as_float_array(r_secondary_at_tca_eci, "r_secondary_at_tca_eci", shape=(3,))
    v_sec = None if v_secondary_at_tca_eci is None else as_float_array(v_secondary_at_tca_eci,
                                                                        "v_secondary_at_tca_eci", shape=(3,))
    mu = positive(mu, "mu")
    tca = positive(tca, "tca")
    lead = positive(lead_time, "lead_time")
    if lead > tca:
        raise ValueError(f"lead_time must be in (0, tca = {tca!r}] s (a burn after t = 0), got {lead!r}")
    target = positive(miss_distance, "miss_distance")
    if frame not in ("RTN", "VNB"):
        raise ValueError(f"frame must be 'RTN' or 'VNB', got {frame!r}")
    u_local = _direction(direction, frame)
    t_burn = tca - lead
    r_b, v_b = propagate(r, v, t_burn, mu=mu) if t_burn > 0.0 else (r, v)
    basis = _basis(frame, r_b, v_b)
    u_eci = None if u_local is None else basis.T @ u_local
    enc = _Encounter(r_b, v_b, lead, r_sec, v_sec, mu)
    d0 = enc.miss(np.zeros(3))[0]
    if np.linalg.norm(d0) >= target:
        raise ValueError(f"miss_distance must exceed the unperturbed miss {np.linalg.norm(d0):.6g} m (no burn "
                         f"needed), got {target!r}")
    jac = enc.jacobian()
    if u_eci is not None and np.linalg.norm(jac @ u_eci) <= 1e-9 * lead:
        raise ValueError("direction does not change the separation at tca (Kepler sensitivity ~0 for this "
                         "lead_time): choose another direction or lead_time")
    dv = _scalar_step(d0, jac @ u_eci, target) * u_eci if u_eci is not None else _min_norm_step(jac, d0, target)
    iters, d = 0, enc.miss(dv)[0]
    while iters < AVOID_MAX_NEWTON and abs(np.linalg.norm(d) - target) > AVOID_NEWTON_TOL * target:
        dv = dv + _correction(jac, d, target, u_eci)
        iters, d = iters + 1, enc.miss(dv)[0]
    achieved = float(np.linalg.norm(d))
    if abs(achieved - target) > AVOID_ACCEPT_TOL * target:
        raise RuntimeError(f"avoidance_burn: the refined burn gives a miss of {achieved:.6g} m, more than "
                           f"{AVOID_ACCEPT_TOL:.0%} from miss_distance {target:.6g} m (strongly non-linear case)")
    return AvoidanceBurn(float(t_burn), dv, basis @ dv, frame, float(np.linalg.norm(d0)), achieved, iters)
