"""All-pairs reference of the collision screening in NumPy, independent of the kernels.

Serves ``screen.brute_force_screen(method="exact")``: every pair's relative quintic, a rigorous
Lipschitz bound to discard pairs that cannot come within the scan distance, then the exact real
roots of d|dp|^2/ds (degree 9) and of |dp|^2 - contact^2 (degree 10), polished by Newton steps.
"""

import numpy as np
from numpy.polynomial import polynomial as P

from ..kernels import ids

_FLAG_IMPACT, _FLAG_LOCAL_MIN, _FLAG_START_OVERLAP = ids.FLAG_IMPACT, ids.FLAG_LOCAL_MIN, ids.FLAG_START_OVERLAP

REF_CHUNK = 1 << 17  # pairs per NumPy batch of the reference


def ref_quintic(node, collision_interval):
    """Monomial coefficients (P, 6, 3) (or (6, 3)) of relative paths from node data (r0, v0, a0, r1, v1, a1)."""
    p0, v0, a0, p1, v1, a1 = node
    ci, ci2 = collision_interval, collision_interval * collision_interval
    d, hv0, hv1, ha0, ha1 = p0 - p1, ci * v0, ci * v1, ci2 * a0, ci2 * a1
    c3 = -10.0 * d - 6.0 * hv0 - 4.0 * hv1 - 1.5 * ha0 + 0.5 * ha1
    c4 = 15.0 * d + 8.0 * hv0 + 7.0 * hv1 + 1.5 * ha0 - ha1
    c5 = -6.0 * d - 3.0 * hv0 - 3.0 * hv1 - 0.5 * ha0 + 0.5 * ha1
    return np.stack([p0, hv0, 0.5 * ha0, c3, c4, c5], axis=-2)


def ref_may_approach(node, collision_interval, scan):
    """Pairs whose distance may fall to ``scan``: sampled minimum - (speed bound) x (half spacing) <= scan,
    a rigorous bound (|dp/ds| <= largest Bernstein control point of dp/ds); refined on a finer grid."""
    p0, v0, a0, p1, v1, a1 = node
    ci, ci2 = collision_interval, collision_interval * collision_interval
    ctrl = [p0, p0 + ci * v0 / 5, p0 + 2 * ci * v0 / 5 + ci2 * a0 / 20, p1 - 2 * ci * v1 / 5 + ci2 * a1 / 20,
            p1 - ci * v1 / 5, p1]
    rate = 5.0 * np.max([np.linalg.norm(b - a, axis=-1) for a, b in zip(ctrl[:-1], ctrl[1:])], axis=0)
    keep = np.ones(p0.shape[0], dtype=bool)
    for k in (8, 64):
        sel = np.nonzero(keep)[0]
        c = ref_quintic([x[sel] for x in node], collision_interval)
        d_min = np.full(sel.size, np.inf)
        for s in np.arange(k + 1) / k:
            d_min = np.minimum(d_min, np.linalg.norm(ref_eval(c, s), axis=-1))
        keep[sel] = d_min - rate[sel] / (2 * k) <= scan[sel]
    return keep


def ref_eval(c, s):
    out = c[..., 5, :]
    for k in range(4, -1, -1):
        out = out * s + c[..., k, :]
    return out


def ref_roots(coef):
    """Real roots in (0, 1] of the polynomial with ascending coefficients, polished by Newton steps."""
    coef = np.trim_zeros(np.asarray(coef, dtype=np.float64), "b")
    if coef.size < 2:
        return np.zeros(0)
    der = P.polyder(coef)
    out = []
    for z in P.polyroots(coef):
        if abs(z.imag) > 1e-6 * max(1.0, abs(z)) or not -1e-6 <= z.real <= 1.0 + 1e-6:
            continue
        s = z.real
        for _ in range(8):
            slope = P.polyval(s, der)
            if slope == 0.0:
                break
            s -= P.polyval(s, coef) / slope
        if 0.0 < s <= 1.0:
            out.append(s)
    return np.unique(out)


def ref_pair(node, collision_interval, contact, scan, j, m, config):
    """Exact closest approach of one pair (roots of its polynomials); None when nothing is reported."""
    c = ref_quintic(node, collision_interval)
    dist2 = np.zeros(11)
    for k in range(6):
        for l in range(6):
            dist2[k + l] += c[k] @ c[l]
    rate = P.polyder(dist2) / 2.0  # g = dp . dp/ds
    p0, w0, p1, w1 = node[0], collision_interval * node[1], node[3], collision_interval * node[4]
    d0, d1, g0, g1 = np.linalg.norm(p0), np.linalg.norm(p1), p0 @ w0, p1 @ w1
    first, last = j == 0, j == m - 1
    s_min, d_min, flags, s_hit = -1.0, np.inf, 0, -1.0
    if first and config.edges and g0 >= 0.0:
        s_min, d_min = 0.0, d0
    if last and config.edges and g1 < 0.0 and d1 < d_min:
        s_min, d_min = 1.0, d1
    for s in ref_roots(rate):
        d = np.linalg.norm(ref_eval(c, s))  # from the vector: |dp|^2's expansion cancels near 0
        if P.polyval(s, P.polyder(rate)) > 0.0 and d <= scan and d < d_min:
            s_min, d_min = s, d
    if s_min >= 0.0:
        flags |= _FLAG_LOCAL_MIN
    else:
        s_min, d_min = (1.0, d1) if d1 < d0 else (0.0, d0)
    if first and d0 <= contact and g0 < 0.0:
        s_hit, flags = 0.0, flags | _FLAG_START_OVERLAP
    else:
        crossing = dist2.copy()
        crossing[0] -= contact * contact
        down = [s for s in ref_roots(crossing) if P.polyval(s, rate) < 0.0]
        if down:
            s_hit = down[0]
    if s_hit >= 0.0:
        flags |= _FLAG_IMPACT
    report = bool(flags & _FLAG_IMPACT) or (config.mode == "conjunction" and bool(flags & _FLAG_LOCAL_MIN)
                                            and d_min < config.threshold)
    if not report:
        return None
    s_at = s_hit if s_hit >= 0.0 else s_min
    r_rel = p0 if s_at == 0.0 else p1 if s_at == 1.0 else ref_eval(c, s_at)
    dc = c[1:] * np.arange(1, 6)[:, None]
    rate_at = (((dc[4] * s_at + dc[3]) * s_at + dc[2]) * s_at + dc[1]) * s_at + dc[0]
    v_rel = w0 if s_at == 0.0 else w1 if s_at == 1.0 else rate_at
    return (s_at, s_min, d_min, s_hit, flags, r_rel, v_rel, contact)
