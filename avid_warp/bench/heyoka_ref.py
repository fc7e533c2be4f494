"""heyoka (Taylor integrator; a test dependency, imported lazily) as the independent reference and the CPU
baseline of ``avid-warp bench propagate``.

The model is the benchmark's: point mass + zonal J2..Jn with the gravity model's own GM, reference radius
and unnormalised J_n, in a non-rotating frame (a zonal field is symmetric about z, so ECI = ECF). J2
alone is written as its closed-form acceleration (fewer Taylor terms, hence the faster heyoka baseline:
2.1e9 against 1.4e9 obj-s/s for the gradient of the potential on this machine); J2..Jn as the sum over
degrees of the derivatives of the Legendre polynomials (the formula of kernels/gravity.py's zonal field).
"""

import time

import numpy as np


def load_heyoka():
    """The heyoka module, or None when it is not installed (the benchmark then says so)."""
    try:
        import heyoka  # lazy: a test dependency (pip install heyoka), only the benchmark uses it
    except ImportError:
        return None
    return heyoka


def zonal_system(hy, mu, radius, j_n):
    """heyoka's ODE system [(x, vx), ..., (vz, az)] for point mass + zonal J2..Jn [SI].

    ``j_n[n]``: unnormalised J_n for n = 0..degree (entries 0 and 1 unused)."""
    x, y, z, vx, vy, vz = hy.make_vars("x", "y", "z", "vx", "vy", "vz")
    degree = len(j_n) - 1
    if degree == 2:
        inv_r2 = 1.0 / (x * x + y * y + z * z)
        k = mu * inv_r2 * hy.sqrt(inv_r2)
        c = 1.5 * float(j_n[2]) * radius * radius * inv_r2
        f = c * (5.0 * z * z * inv_r2 - 1.0)
        kxy = k * (f - 1.0)
        acc = (kxy * x, kxy * y, (kxy - 2.0 * k * c) * z)
    else:
        # a = mu/r^2 [(sum J_n q^n P'_(n+1)(u) - 1) rhat - zhat sum J_n q^n P'_n(u)], u = z/r, q = R/r, with
        # (j - 1) P'_j = (2j - 1) u P'_(j-1) - j P'_(j-2): a few products per degree (the gradient of the
        # potential by hy.diff was 5x slower to integrate for J2..J6)
        inv_r = 1.0 / hy.sqrt(x * x + y * y + z * z)
        u = z * inv_r
        q = radius * inv_r
        d_prev, d_cur = 0.0, 1.0  # P'_(j-2), P'_(j-1) while looping
        qn = q
        sum_r, sum_z = 0.0, 0.0
        for n in range(2, degree + 1):
            d_prev, d_cur = d_cur, ((2 * n - 1) * u * d_cur - n * d_prev) / (n - 1)  # P'_n
            d_next = ((2 * n + 1) * u * d_cur - (n + 1) * d_prev) / n  # P'_(n+1)
            qn = qn * q
            sum_z = sum_z + float(j_n[n]) * qn * d_cur
            sum_r = sum_r + float(j_n[n]) * qn * d_next
        k = mu * inv_r * inv_r
        radial = k * (sum_r - 1.0) * inv_r
        acc = (radial * x, radial * y, radial * z - k * sum_z)
    return [(x, vx), (y, vy), (z, vz), (vx, acc[0]), (vy, acc[1]), (vz, acc[2])]


def reference_positions(hy, system, r, v, span, tol=1e-15):
    """Positions [m] (k, 3) after ``span`` [s] of the k objects (r, v) by heyoka's scalar Taylor integrator
    at ``tol``; RuntimeError if one does not reach the end."""
    ta = hy.taylor_adaptive(system, np.zeros(6), tol=tol)
    out = np.empty((len(r), 3))
    for i in range(len(r)):
        ta.time = 0.0
        ta.state[:3] = r[i]
        ta.state[3:] = v[i]
        outcome = ta.propagate_until(span)[0]
        if outcome != hy.taylor_outcome.time_limit:
            raise RuntimeError(f"heyoka reference of object {i} stopped early: {outcome}")
        out[i] = ta.state[:3]
    return out


def batch_run(hy, system, r, v, span, tol=1e-9):
    """Time heyoka's batch mode (SIMD width ``hy.recommended_simd_size()``, one thread) on all objects.

    Returns {"wall": s, "batch": width, "positions": (n, 3) m}; the integrator's JIT compilation is done
    before the clock starts (as avid_warp's kernels are compiled by a warm-up run)."""
    width = int(hy.recommended_simd_size())
    n = len(r)
    ta = hy.taylor_adaptive_batch(system, np.zeros((6, width)), tol=tol)
    pad = (-n) % width  # the last batch repeats the first object to fill its lanes
    rr = np.concatenate([r, np.repeat(r[:1], pad, axis=0)])
    vv = np.concatenate([v, np.repeat(v[:1], pad, axis=0)])
    out = np.empty((len(rr), 3))
    start = time.perf_counter()
    for b in range(0, len(rr), width):
        ta.set_time(0.0)
        state = ta.state
        state[:3] = rr[b:b + width].T
        state[3:] = vv[b:b + width].T
        ta.propagate_until(span)
        out[b:b + width] = state[:3].T
    wall = time.perf_counter() - start
    return {"wall": wall, "batch": width, "positions": out[:n]}
