"""Exact two-body (Kepler) propagation by universal variables, vectorised with NumPy.

One formulation covers elliptic, parabolic and hyperbolic orbits (Battin 1999, "An Introduction to
the Mathematics and Methods of Astrodynamics", sec. 4.5; Vallado 2013, "Fundamentals of
Astrodynamics and Applications", 4th ed., algorithm 8). With alpha = 1/a = 2/|r0| - |v0|^2/mu, the
universal anomaly chi and z = alpha chi^2, the universal functions are

    U0 = 1 - z C(z),  U1 = chi (1 - z S(z)),  U2 = chi^2 C(z),  U3 = chi^3 S(z)

with the Stumpff functions C(z) = (1 - cos sqrt z)/z and S(z) = (sqrt z - sin sqrt z)/z^(3/2)
(their hyperbolic forms for z < 0, their Taylor series near z = 0). Kepler's equation in
universal form,

    F(chi) = |r0| U1 + sigma0 U2 + U3 - sqrt(mu) dt = 0,   sigma0 = r0 . v0 / sqrt(mu),

is strictly increasing (F' = |r| > 0), so its root is bracketed and found by Laguerre-Conway steps
(Conway 1986, "An improved algorithm due to Laguerre for the solution of Kepler's equation",
Celest. Mech. 39) with bisection whenever a step leaves the bracket. Elliptic time spans are first
reduced modulo the period, so accuracy does not decay with the number of revolutions.

The Warp version (``avid_warp.kernels.kepler``) implements the same algorithm step for step;
``propagate_device`` runs it on arrays.
"""

import numpy as np

from ..constants import EGM2008_GM
from ..device import init_warp, pick_device
from ..validation import as_float_array, positive

KEPLER_MAX_ITER = 200
"""Most root-finding iterations (Laguerre-Conway or bisection) before giving up [-]."""
KEPLER_TOL = 4.0 * np.finfo(np.float64).eps
"""Relative step size on chi below which the root is converged [-]."""
KEPLER_STALL_TOL = 1e-9
"""Relative step size under which a step that did not shrink counts as the rounding floor [-]."""
STUMPFF_SERIES_Z = 1.0
"""|z| below which the Stumpff functions are summed as Taylor series (no cancellation) [-]."""
STUMPFF_SERIES_TERMS = 14
"""Taylor terms of C(z), S(z) for |z| < STUMPFF_SERIES_Z: the last is 1/29! of the first [-]."""
_BIG = 1e300
"""Stand-in for an open bracket end (kept finite so the Warp version can mirror it)."""


def stumpff(z):
    """Stumpff functions C(z) = (1 - cos sqrt z)/z and S(z) = (sqrt z - sin sqrt z)/z^1.5 [-].

    ``z`` is an array (any shape). Near z = 0 both are summed as Taylor series; elsewhere
    1 - cos x is written 2 sin^2(x/2) (and cosh x - 1 = 2 sinh^2(x/2)) so nothing cancels.
    """
    z = np.asarray(z, dtype=np.float64)
    c_ser = np.zeros_like(z)
    s_ser = np.zeros_like(z)
    # Horner from the highest term: C = sum (-z)^k/(2k+2)!, S = sum (-z)^k/(2k+3)!
    for k in range(STUMPFF_SERIES_TERMS - 1, -1, -1):
        c_ser = 1.0 / _factorial(2 * k + 2) - z * c_ser
        s_ser = 1.0 / _factorial(2 * k + 3) - z * s_ser
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        x = np.sqrt(np.abs(z))
        ell = z > 0.0
        half = 0.5 * x
        c_far = np.where(ell, 2.0 * np.sin(half) ** 2, 2.0 * np.sinh(half) ** 2) / np.abs(z)
        s_far = np.where(ell, x - np.sin(x), np.sinh(x) - x) / (x * x * x)
    small = np.abs(z) < STUMPFF_SERIES_Z
    return np.where(small, c_ser, c_far), np.where(small, s_ser, s_far)


def _factorial(n):
    out = 1.0
    for k in range(2, n + 1):
        out *= k
    return out


def _check_inputs(r, v, dt, mu):
    mu = positive(mu, "mu")
    r = as_float_array(r, "r")
    v = as_float_array(v, "v")
    if r.shape[-1:] != (3,) or r.ndim > 2:
        raise ValueError(f"r must have shape (3,) or (N, 3), got {r.shape}")
    if v.shape != r.shape:
        raise ValueError(f"v must have the shape of r {r.shape}, got {v.shape}")
    dt = as_float_array(dt, "dt")
    n = 1 if r.ndim == 1 else r.shape[0]
    if dt.ndim > 1 or (dt.ndim == 1 and dt.shape[0] != n):
        raise ValueError(f"dt must be a scalar or have shape ({n},), got {dt.shape}")
    r2 = r.reshape(-1, 3)
    rn = np.linalg.norm(r2, axis=1)
    if np.any(rn == 0.0):
        raise ValueError(f"r must be non-zero (a body at the attracting centre), got r[{int(np.argmin(rn))}] = 0")
    return r2, v.reshape(-1, 3), np.broadcast_to(dt, (n,)).astype(np.float64), mu


def _universal(chi, alpha):
    """Universal functions U0..U3 at anomaly chi [m^0.5] for alpha = 1/a [1/m] (Battin sec. 4.5)."""
    z = alpha * chi * chi
    c, s = stumpff(z)
    u2 = chi * chi * c
    u3 = chi * chi * chi * s
    u1 = chi * (1.0 - z * s)
    u0 = 1.0 - z * c
    return u0, u1, u2, u3


def _reduce_and_bracket(dt, alpha, h2, mu):
    """Elliptic dt reduced modulo the period, and a bracket [lo, hi] on chi holding the root."""
    sqmu = np.sqrt(mu)
    ell = alpha > 0.0
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        a_ell = np.where(ell, alpha, 1.0)
        period = 2.0 * np.pi / (sqmu * a_ell * np.sqrt(a_ell))
        revs = np.where(ell & np.isfinite(period), np.floor(dt / period + 0.5), 0.0)
    dt_red = np.where(revs != 0.0, dt - revs * np.where(ell, period, 0.0), dt)
    # |chi| <= 2 pi / sqrt(alpha) for |dt| <= P/2 (|dE| < 2 pi); and |chi| <= sqrt(mu)|dt|/r_p as
    # F' = |r| >= r_p. Both bounds get a 1% margin against rounding in alpha, r_p.
    p = h2 / mu
    ecc = np.sqrt(np.maximum(0.0, 1.0 - p * alpha))
    r_p = p / (1.0 + ecc)
    with np.errstate(divide="ignore", over="ignore"):
        b_ell = np.where(ell, 2.0 * np.pi / np.sqrt(np.where(ell, alpha, 1.0)), _BIG)
        b_rp = np.where(r_p > 0.0, sqmu * np.abs(dt_red) / np.where(r_p > 0.0, r_p, 1.0), _BIG)
    bound = np.minimum(np.minimum(b_ell, b_rp) * 1.01, _BIG)
    lo = np.where(dt_red > 0.0, 0.0, -bound)
    hi = np.where(dt_red > 0.0, bound, 0.0)
    return dt_red, lo, hi


def _initial_guess(dt, alpha, r0n, sigma0, mu, lo, hi):
    """Vallado's starting chi (elliptic: mean motion; hyperbolic: log form), kept inside (lo, hi)."""
    sqmu = np.sqrt(mu)
    sgn = np.where(dt >= 0.0, 1.0, -1.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        a = 1.0 / alpha
        arg = (-2.0 * mu * alpha * dt) / (sigma0 * sqmu + sgn * np.sqrt(np.abs(mu * a)) * (1.0 - r0n * alpha))
        hyp = sgn * np.sqrt(np.abs(a)) * np.log(arg)
    guess = np.where(alpha > 0.0, sqmu * alpha * dt, np.where(alpha < 0.0, hyp, sqmu * dt / r0n))
    inside = np.isfinite(guess) & (guess > lo) & (guess < hi)
    fallback = np.clip(sqmu * dt / r0n, lo, hi)
    inside_fb = (fallback > lo) & (fallback < hi)
    return np.where(inside, guess, np.where(inside_fb, fallback, 0.5 * (lo + hi)))


def solve_universal_anomaly(dt, alpha, r0n, sigma0, mu, lo, hi):
    """Root chi of the universal Kepler equation in (lo, hi), and a converged flag, per element."""
    sqmu = np.sqrt(mu)
    chi = _initial_guess(dt, alpha, r0n, sigma0, mu, lo, hi)
    done = dt == 0.0
    chi = np.where(done, 0.0, chi)
    step_prev = np.full_like(chi, np.inf)
    for _ in range(KEPLER_MAX_ITER):
        if np.all(done):
            break
        with np.errstate(over="ignore", invalid="ignore"):
            u0, u1, u2, u3 = _universal(chi, alpha)
            f = r0n * u1 + sigma0 * u2 + u3 - sqmu * dt
            fp = r0n * u0 + sigma0 * u1 + u2
            fpp = sigma0 * u0 + (1.0 - alpha * r0n) * u1
            # F is increasing: a non-finite F (cosh overflow) lies on the side of chi's sign
            above = np.where(np.isfinite(f), f > 0.0, chi > 0.0)
            lo = np.where(~done & ~above, chi, lo)
            hi = np.where(~done & above, chi, hi)
            # Laguerre-Conway step with n = 5 (Conway 1986, eq. 9)
            root = np.sqrt(np.abs(16.0 * fp * fp - 20.0 * f * fpp))
            step = 5.0 * f / (fp + root)
            new = chi - step
        ok_step = np.isfinite(new) & (new > lo) & (new < hi)
        size = np.abs(step)
        tiny = (size <= KEPLER_TOL * np.abs(chi)) | (f == 0.0)
        stalled = ok_step & (size >= 0.5 * step_prev) & (size <= KEPLER_STALL_TOL * np.abs(chi))
        conv = tiny | stalled | ((hi - lo) <= KEPLER_TOL * np.maximum(np.abs(lo), np.abs(hi)))
        open_hi, open_lo = hi >= _BIG, lo <= -_BIG
        bisect = np.where(open_hi, 2.0 * np.abs(lo) + 1.0, np.where(open_lo, -2.0 * np.abs(hi) - 1.0, 0.5 * (lo + hi)))
        # a converged step may touch a bracket end (it moved chi by rounding only): keep it
        new = np.where(ok_step | tiny, new, bisect)
        chi = np.where(done, chi, new)
        step_prev = np.where(ok_step, size, np.inf)
        done = done | conv
    return chi, done


def propagate(r, v, dt, *, mu=EGM2008_GM):
    """Position and velocity after ``dt`` on the two-body orbit through (r, v).

    r: position [m] in any inertial frame centred on the attracting body, shape (3,) or (N, 3).
    v: velocity [m/s] in the same frame, shape of r.
    dt: time span [s], scalar or shape (N,); negative propagates backwards.
    mu: gravitational parameter GM [m^3/s^2] (default EGM2008).
    Returns (r, v) in the same frame, shapes of the inputs. Elliptic, parabolic and hyperbolic
    orbits are all handled; the error is at the rounding level of the elliptic period reduction
    and of alpha = 2/|r| - |v|^2/mu, whatever the number of revolutions.
    Raises ValueError for non-finite input, r = 0 or mu <= 0; RuntimeError if the root finder
    does not converge (it does for every finite orbit tried, see tests/test_kepler.py).
    """
    single = np.ndim(r) == 1
    r0, v0, dt, mu = _check_inputs(r, v, dt, mu)
    r_out, v_out, ok = _propagate_arrays(r0, v0, dt, mu)
    _raise_unconverged(ok, r0, v0, dt)
    if single:
        return r_out[0], v_out[0]
    return r_out, v_out


def _raise_unconverged(ok, r0, v0, dt):
    if not np.all(ok):
        i = int(np.argmin(ok))
        raise RuntimeError(f"Kepler solver did not converge for element {i} (r={r0[i]}, v={v0[i]}, dt={dt[i]})")


def _dot(a, b):
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _propagate_arrays(r0, v0, dt, mu):
    sqmu = np.sqrt(mu)
    # same operation order as the Warp version (so the two agree to rounding)
    r0n = np.sqrt(_dot(r0, r0))
    v0n2 = _dot(v0, v0)
    sigma0 = _dot(r0, v0) / sqmu
    alpha = 2.0 / r0n - v0n2 / mu
    h = np.cross(r0, v0)
    h2 = _dot(h, h)
    dt_red, lo, hi = _reduce_and_bracket(dt, alpha, h2, mu)
    chi, ok = solve_universal_anomaly(dt_red, alpha, r0n, sigma0, mu, lo, hi)
    u0, u1, u2, u3 = _universal(chi, alpha)
    rn = r0n * u0 + sigma0 * u1 + u2
    # Lagrange coefficients; g = (r0 U1 + sigma0 U2)/sqrt(mu) avoids dt - U3/sqrt(mu) cancelling
    f = 1.0 - u2 / r0n
    g = (r0n * u1 + sigma0 * u2) / sqmu
    fdot = -sqmu * u1 / (rn * r0n)
    gdot = 1.0 - u2 / rn
    r_new = f[:, None] * r0 + g[:, None] * v0
    v_new = fdot[:, None] * r0 + gdot[:, None] * v0
    ok = ok & np.all(np.isfinite(r_new), axis=1) & np.all(np.isfinite(v_new), axis=1)
    return r_new, v_new, ok


def propagate_device(r, v, dt, mu=EGM2008_GM, device=None):
    """``propagate`` run by the Warp kernel ``avid_warp.kernels.kepler`` on ``device``.

    Same arguments, units, shapes and errors as ``propagate``; ``device`` is "cpu", "cuda:0" or
    None (CUDA when present). Returns NumPy arrays (r [m], v [m/s]).
    """
    single = np.ndim(r) == 1
    r0, v0, dt, mu = _check_inputs(r, v, dt, mu)
    wp = init_warp()
    dev = pick_device(device)
    from ..kernels.kepler import kepler_propagate_kernel  # lazy: Warp kernels (0.3-0.5 s)

    n = r0.shape[0]
    r_in = wp.array(np.ascontiguousarray(r0), dtype=wp.vec3d, device=dev)
    v_in = wp.array(np.ascontiguousarray(v0), dtype=wp.vec3d, device=dev)
    dt_in = wp.array(np.ascontiguousarray(dt), dtype=wp.float64, device=dev)
    # outputs start as NaN so an element the kernel failed to write cannot pass as a result
    nan3 = wp.vec3d(np.nan, np.nan, np.nan)
    r_out = wp.full(n, value=nan3, dtype=wp.vec3d, device=dev)
    v_out = wp.full(n, value=nan3, dtype=wp.vec3d, device=dev)
    ok_out = wp.zeros(n, dtype=wp.int32, device=dev)
    wp.launch(kepler_propagate_kernel, dim=n, inputs=[r_in, v_in, dt_in, wp.float64(mu)],
              outputs=[r_out, v_out, ok_out], device=dev)
    _raise_unconverged(ok_out.numpy().astype(bool), r0, v0, dt)
    r_new, v_new = r_out.numpy(), v_out.numpy()
    if single:
        return r_new[0], v_new[0]
    return r_new, v_new
