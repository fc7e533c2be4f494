"""Lambert's problem by Izzo's method, vectorised over many (r1, r2, tof) with NumPy.

Izzo, D. (2015), "Revisiting Lambert's problem", Celest. Mech. Dyn. Astron. 121, 1-15. In the
non-dimensional variables of that paper, with chord c = |r2 - r1|, semi-perimeter
s = (|r1| + |r2| + c)/2, lambda^2 = 1 - c/s and T = sqrt(2 mu/s^3) tof, the time of flight of the
conic through r1 and r2 is a function T(x) of one variable x (x < 1 ellipse, x = 1 parabola,
x > 1 hyperbola), with y = sqrt(1 - lambda^2 (1 - x^2)):

    T(x) = [(psi + M pi)/sqrt|1 - x^2| - x + lambda y] / (1 - x^2)        (Lancaster's form)

and, near x = 1 (no revolution), Battin's hypergeometric form, both as given in the paper (sec. 2).
The paper's closed-form derivatives dT/dx, d2T/dx2, d3T/dx3 feed third-order Householder
iterations, started from the paper's guesses (eqs. 30, 31) and, here, kept inside a bracket of the root with bisection as a fallback, so a poor guess
can slow the solver but never send it to the wrong branch. For M >= 1 revolutions a solution
exists only for T >= T_min(M): T(x) has one minimum on (-1, 1), found by Halley iterations on
T'(x) = 0, and the two roots on either side of it are the "left" (x < x_Tmin) and "right"
(x > x_Tmin) branches of the paper. The velocities follow from x by the radial/tangential
reconstruction of the paper (sec. 2).

``lambert_min_tof`` gives the minimum time of flight of M revolutions in seconds.

Direction: r1 x r2 fixes the orbit plane. A prograde transfer has an angular momentum with a
positive z component (in the frame of r1, r2), a retrograde one a negative one; a plane containing
z (h_z = 0 exactly) counts as prograde when taken the short way.
"""

import numpy as np

from ..constants import EGM2008_GM
from ..validation import as_float_array, positive

LAMBERT_COLLINEAR_TOL = 1e-10
"""sin(transfer angle) at or below which r1, r2 are collinear: the orbit plane is undefined [-]."""
LAMBERT_MAX_ITER = 100
"""Most Householder/Halley/bisection iterations per solve [-]."""
LAMBERT_TOL = 4.0 * np.finfo(np.float64).eps
"""Relative step in x under which the root is converged [-]."""
LAMBERT_STALL_TOL = 1e-9
"""Relative step under which a step that did not shrink counts as the rounding floor [-]."""
BATTIN_ZONE = 0.4
"""|1 - x^2| below which, for x > 0 and M = 0, T(x) is Battin's series (Izzo 2015, sec. 2) [-]."""
HYP_TERMS = 60
"""Terms of the hypergeometric series; |S1| < 0.4 there, so the last is below 1e-21 [-]."""
LEFT, RIGHT = 0, 1
"""Index of the left (x < x_Tmin) and right (x > x_Tmin) branch in multi-revolution results."""
_BIG = 1e300


def _hyp2f1_3_1(s):
    """2F1(3, 1; 5/2; s) and its derivative 6/5 2F1(4, 2; 7/2; s), by their power series."""
    f = np.ones_like(s)
    g = np.ones_like(s)
    tf = np.ones_like(s)
    tg = np.ones_like(s)
    for k in range(HYP_TERMS):
        tf = tf * (3.0 + k) / (2.5 + k) * s
        tg = tg * (4.0 + k) * (2.0 + k) / ((3.5 + k) * (1.0 + k)) * s
        f = f + tf
        g = g + tg
    return f, 1.2 * g


def _battin(x):
    """Where Battin's series replaces Lancaster's form (x near 1, where that form cancels)."""
    return (x > 0.0) & (np.abs(1.0 - x * x) < BATTIN_ZONE)


def _y(x, lam):
    return np.sqrt(1.0 - lam * lam * (1.0 - x * x))


def _tof(x, y, lam, revs):
    """Non-dimensional time of flight T(x) (Lancaster's form; Battin's series near x = 1 for M = 0)."""
    one_m = 1.0 - x * x
    q = np.sqrt(np.abs(one_m))
    with np.errstate(invalid="ignore", divide="ignore"):
        # psi from sin/cos (elliptic) or sinh (hyperbolic): accurate at both ends of [0, pi]
        psi_e = np.arctan2((y - lam * x) * q, x * y + lam * one_m)
        psi_h = np.arcsinh((y - lam * x) * q)
        psi = np.where(x < 1.0, psi_e + revs * np.pi, psi_h)
        t_gen = (psi / q - x + lam * y) / one_m
    if revs > 0:
        return t_gen
    t_ser, _ = _tof_series(x, y, lam)
    return np.where(_battin(x), t_ser, t_gen)


def _tof_series(x, y, lam):
    """Battin's form T = (eta^3 Q + 4 lam eta)/2 (M = 0) and its exact derivative dT/dx."""
    eta = y - lam * x
    s1 = 0.5 * (1.0 - lam - x * eta)
    f, df = _hyp2f1_3_1(np.where(_battin(x), s1, 0.0))
    q, dq = 4.0 / 3.0 * f, 4.0 / 3.0 * df
    deta = -lam * eta / y
    ds1 = -0.5 * eta * eta / y
    t = 0.5 * (eta**3 * q + 4.0 * lam * eta)
    dt = 0.5 * (3.0 * eta * eta * deta * q + eta**3 * dq * ds1 + 4.0 * lam * deta)
    return t, dt


def _derivatives(x, y, t, lam):
    """dT/dx, d2T/dx2, d3T/dx3 (Izzo 2015, sec. 2)."""
    one_m = 1.0 - x * x
    with np.errstate(invalid="ignore", divide="ignore"):
        d1 = (3.0 * t * x - 2.0 + 2.0 * lam**3 * x / y) / one_m
        d2 = (3.0 * t + 5.0 * x * d1 + 2.0 * (1.0 - lam * lam) * lam**3 / y**3) / one_m
        d3 = (7.0 * x * d2 + 8.0 * d1 - 6.0 * (1.0 - lam * lam) * lam**5 * x / y**5) / one_m
    return d1, d2, d3


def _bisect(lo, hi):
    return np.where(hi >= _BIG, 2.0 * np.maximum(lo, 1.0) + 1.0, 0.5 * (lo + hi))


def _solve_x(x0, lo, hi, t_target, lam, revs, increasing):
    """Root x of T(x) = t_target in (lo, hi): Householder (Newton in Battin's zone), bracketed."""
    x = np.clip(x0, lo, hi)
    x = np.where((x > lo) & (x < hi), x, _bisect(lo, hi))
    done = np.zeros(x.shape, dtype=bool)
    step_prev = np.full(x.shape, np.inf)
    for _ in range(LAMBERT_MAX_ITER):
        if np.all(done):
            break
        y = _y(x, lam)
        t = _tof(x, y, lam, revs)
        f = t - t_target
        too_far = (f < 0.0) if not increasing else (f > 0.0)  # x beyond the root
        hi = np.where(~done & too_far, x, hi)
        lo = np.where(~done & ~too_far, x, lo)
        d1, d2, d3 = _derivatives(x, y, t, lam)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            house = f * (d1 * d1 - 0.5 * f * d2) / (d1 * (d1 * d1 - f * d2) + d3 * f * f / 6.0)
            step = house
            if revs == 0:
                # those derivatives lose digits as 1 - x^2 -> 0: Newton with the series' exact derivative
                _, d1s = _tof_series(x, y, lam)
                step = np.where(_battin(x), f / d1s, house)
            new = x - step
        ok_step = np.isfinite(new) & (new > lo) & (new < hi)
        size = np.abs(step)
        scale = 1.0 + np.abs(x)
        tiny = (size <= LAMBERT_TOL * scale) | (f == 0.0)
        stalled = ok_step & (size >= 0.5 * step_prev) & (size <= LAMBERT_STALL_TOL * scale)
        narrow = (hi - lo) <= LAMBERT_TOL * scale
        new = np.where(ok_step | tiny, new, _bisect(lo, hi))
        x = np.where(done, x, new)
        step_prev = np.where(ok_step, size, np.inf)
        done |= tiny | stalled | narrow
    if not np.all(done):
        raise RuntimeError(f"Lambert iteration did not converge for {int(np.sum(~done))} of {done.size} problems")
    return x


def _t_min(lam, revs):
    """x_Tmin and T_min of the M-revolution time of flight: Halley on T'(x) = 0, bracketed in (-1, 1)."""
    lo = np.full(lam.shape, -1.0)
    hi = np.full(lam.shape, 1.0)
    x = np.zeros(lam.shape)
    done = np.zeros(lam.shape, dtype=bool)
    for _ in range(LAMBERT_MAX_ITER):
        if np.all(done):
            break
        y = _y(x, lam)
        t = _tof(x, y, lam, revs)
        d1, d2, d3 = _derivatives(x, y, t, lam)
        hi = np.where(~done & (d1 > 0.0), x, hi)
        lo = np.where(~done & (d1 <= 0.0), x, lo)
        with np.errstate(invalid="ignore", divide="ignore"):
            step = 2.0 * d1 * d2 / (2.0 * d2 * d2 - d1 * d3)
        new = x - step
        ok_step = np.isfinite(new) & (new > lo) & (new < hi)
        tiny = (np.abs(step) <= LAMBERT_TOL) | (d1 == 0.0) | (hi - lo <= LAMBERT_TOL)
        new = np.where(ok_step | tiny, new, 0.5 * (lo + hi))
        x = np.where(done, x, new)
        done |= tiny
    if not np.all(done):
        raise RuntimeError("Lambert: the minimum time of flight did not converge")
    return x, _tof(x, _y(x, lam), lam, revs)


def _guess_single(t, lam):
    """Izzo 2015 eq. 30: start for M = 0; the middle piece interpolates x = 0 at T_0 and x = 1 at T_1."""
    t0 = np.arccos(lam) + lam * np.sqrt(1.0 - lam * lam)
    t1 = 2.0 / 3.0 * (1.0 - lam**3)
    with np.errstate(divide="ignore", invalid="ignore"):
        far = (t0 / t) ** (2.0 / 3.0) - 1.0
        near = 2.5 * t1 * (t1 - t) / (t * (1.0 - lam**5)) + 1.0
        mid = 2.0 ** (np.log(t / t0) / np.log(t1 / t0)) - 1.0
    return np.where(t >= t0, far, np.where(t < t1, near, mid))


def _guess_multi(t, revs):
    """Izzo 2015 eq. 31: starts of the left and right branches for M >= 1."""
    a = ((revs * np.pi + np.pi) / (8.0 * t)) ** (2.0 / 3.0)
    b = (8.0 * t / (revs * np.pi)) ** (2.0 / 3.0)
    return (a - 1.0) / (a + 1.0), (b - 1.0) / (b + 1.0)


def _check(r1, r2, tof, mu, prograde, revs):
    mu = positive(mu, "mu")
    if not isinstance(revs, (int, np.integer)) or isinstance(revs, bool) or revs < 0:
        raise ValueError(f"revs must be an integer >= 0, got {revs!r}")
    if not isinstance(prograde, (bool, np.bool_)):
        raise TypeError(f"prograde must be a bool, got {prograde!r}")
    r1 = as_float_array(r1, "r1")
    r2 = as_float_array(r2, "r2")
    if r1.shape[-1:] != (3,) or r1.ndim > 2:
        raise ValueError(f"r1 must have shape (3,) or (N, 3), got {r1.shape}")
    if r2.shape != r1.shape:
        raise ValueError(f"r2 must have the shape of r1 {r1.shape}, got {r2.shape}")
    n = 1 if r1.ndim == 1 else r1.shape[0]
    tof = as_float_array(tof, "tof")
    if tof.ndim > 1 or (tof.ndim == 1 and tof.shape[0] != n):
        raise ValueError(f"tof must be a scalar or have shape ({n},), got {tof.shape}")
    tof = np.broadcast_to(tof, (n,)).astype(np.float64)
    if np.any(tof <= 0.0):
        raise ValueError(f"tof must be > 0 s, got {tof[np.argmax(tof <= 0.0)]!r}")
    r1, r2 = r1.reshape(-1, 3), r2.reshape(-1, 3)
    for name, r in (("r1", r1), ("r2", r2)):
        zero = np.linalg.norm(r, axis=1) == 0.0
        if np.any(zero):
            raise ValueError(f"{name} must be non-zero, got {name}[{int(np.argmax(zero))}] = 0")
    return r1, r2, tof, mu, int(revs), bool(prograde)


def _geometry(r1, r2, tof, mu, prograde):
    """lambda, T and the unit vectors of the transfer (Izzo sec. 2, lambda from cos(theta/2))."""
    r1n = np.linalg.norm(r1, axis=1)
    r2n = np.linalg.norm(r2, axis=1)
    c = np.linalg.norm(r2 - r1, axis=1)
    s = 0.5 * (r1n + r2n + c)
    ir1, ir2 = r1 / r1n[:, None], r2 / r2n[:, None]
    h = np.cross(ir1, ir2)
    sin_theta = np.linalg.norm(h, axis=1)
    if np.any(sin_theta <= LAMBERT_COLLINEAR_TOL):
        i = int(np.argmin(sin_theta))
        raise ValueError(
            f"r1 and r2 are collinear (transfer angle 0 or 180 deg: |sin| = {sin_theta[i]:.3g} <= "
            f"{LAMBERT_COLLINEAR_TOL}) for problem {i}: the transfer plane is undefined"
        )
    ih = h / sin_theta[:, None]
    # |lambda| = sqrt(r1 r2) cos(theta/2)/s with 2 cos(theta/2) = |ir1 + ir2|: unlike
    # sqrt(1 - c/s) it keeps its digits near 180 deg, where lambda -> 0
    lam = np.sqrt(r1n * r2n) * np.linalg.norm(ir1 + ir2, axis=1) / (2.0 * s)
    long_way = (ih[:, 2] < 0.0) != (not prograde)
    lam = np.where(long_way, -lam, lam)
    normal = np.where(long_way[:, None], -ih, ih)
    it1, it2 = np.cross(normal, ir1), np.cross(normal, ir2)
    t = np.sqrt(2.0 * mu / s**3) * tof
    return r1n, r2n, c, s, ir1, ir2, it1, it2, lam, t


def _velocities(x, lam, mu, r1n, r2n, c, s, ir1, ir2, it1, it2):
    """v1, v2 from x (Izzo sec. 2: radial and tangential components)."""
    y = _y(x, lam)
    gamma = np.sqrt(0.5 * mu * s)
    rho = (r1n - r2n) / c
    sigma = np.sqrt(1.0 - rho * rho)
    vr1 = gamma * ((lam * y - x) - rho * (lam * y + x)) / r1n
    vr2 = -gamma * ((lam * y - x) + rho * (lam * y + x)) / r2n
    vt1 = gamma * sigma * (y + lam * x) / r1n
    vt2 = gamma * sigma * (y + lam * x) / r2n
    return vr1[:, None] * ir1 + vt1[:, None] * it1, vr2[:, None] * ir2 + vt2[:, None] * it2


def lambert_min_tof(r1, r2, revs, *, mu=EGM2008_GM, prograde=True):
    """Shortest time of flight [s] of a ``revs``-revolution transfer (revs >= 1) from r1 to r2 [m].

    Shapes and directions as in ``lambert``; returns a float, or shape (N,) for (N, 3) inputs.
    Below it ``lambert(..., revs=revs)`` has no solution; at it, the two branches meet.
    """
    single = np.ndim(r1) == 1
    r1, r2, _, mu, revs, prograde = _check(r1, r2, 1.0, mu, prograde, revs)
    if revs < 1:
        raise ValueError(f"revs must be >= 1 for a minimum time of flight, got {revs}")
    _, _, _, s, _, _, _, _, lam, _ = _geometry(r1, r2, np.ones(r1.shape[0]), mu, prograde)
    _, t_min = _t_min(lam, revs)
    tof_min = t_min / np.sqrt(2.0 * mu / s**3)
    return float(tof_min[0]) if single else tof_min


def lambert(r1, r2, tof, *, mu=EGM2008_GM, prograde=True, revs=0):
    """Velocities of the two-body transfer from r1 to r2 in time tof, with ``revs`` full revolutions.

    r1, r2: positions [m] in an inertial frame centred on the attracting body, shape (3,) or (N, 3).
    tof: time of flight [s] > 0, scalar or shape (N,).
    mu: gravitational parameter GM [m^3/s^2] (default EGM2008).
    prograde: True for angular momentum with h_z >= 0 (counter-clockwise seen from +z), False for
        retrograde. The transfer angle follows: short or long way.
    revs: number of complete revolutions M >= 0.
    Returns (v1, v2) [m/s], velocities at r1 and r2 in the same frame: for revs = 0 each of the
    shape of r1; for revs >= 1 each of shape (2,) + r1.shape, index LEFT (0) the left branch
    (x < x_Tmin in Izzo 2015) and RIGHT (1) the right branch (x > x_Tmin).
    Raises ValueError for non-finite input, tof <= 0, mu <= 0, r1 or r2 = 0, collinear r1 and r2
    (transfer angle 0 or 180 deg: plane undefined; see LAMBERT_COLLINEAR_TOL), or, for revs >= 1,
    tof below the minimum time of flight of ``revs`` revolutions (no solution).
    """
    single = np.ndim(r1) == 1
    r1, r2, tof, mu, revs, prograde = _check(r1, r2, tof, mu, prograde, revs)
    r1n, r2n, c, s, ir1, ir2, it1, it2, lam, t = _geometry(r1, r2, tof, mu, prograde)
    geom = (mu, r1n, r2n, c, s, ir1, ir2, it1, it2)
    if revs == 0:
        lo, hi = np.full(t.shape, -1.0), np.full(t.shape, _BIG)
        x = _solve_x(_guess_single(t, lam), lo, hi, t, lam, 0, increasing=False)
        v1, v2 = _velocities(x, lam, *geom)
        return (v1[0], v2[0]) if single else (v1, v2)
    x_min, t_min = _t_min(lam, revs)
    short = t < t_min
    if np.any(short):
        i = int(np.argmax(short))
        tof_min = t_min[i] / np.sqrt(2.0 * mu / s[i] ** 3)
        raise ValueError(
            f"no {revs}-revolution solution for problem {i}: tof = {tof[i]!r} s is below the "
            f"minimum {tof_min:.10g} s for revs={revs}"
        )
    x0l, x0r = _guess_multi(t, revs)
    xl = _solve_x(x0l, np.full(t.shape, -1.0), x_min, t, lam, revs, increasing=False)
    xr = _solve_x(x0r, x_min, np.full(t.shape, 1.0), t, lam, revs, increasing=True)
    v1l, v2l = _velocities(xl, lam, *geom)
    v1r, v2r = _velocities(xr, lam, *geom)
    v1, v2 = np.stack([v1l, v1r]), np.stack([v2l, v2r])
    return (v1[:, 0], v2[:, 0]) if single else (v1, v2)
