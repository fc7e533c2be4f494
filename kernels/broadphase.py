"""Swept broad phase and continuous closest-approach screening over collision intervals.

Serves ``avid_warp/collisions.py``. On a collision interval [t_j, t_j + h] (h: its length, the
``collision_interval`` of the code) an object's path is the quintic Hermite polynomial through
(r, v, a) at both ends (the same polynomial as ``integrate.hermite5``; ``Quintic`` and
``ControlPoints`` live in ``poly.py``), written in s = (t - t_j) / h in [0, 1]:

* monomial form p(s) = c0 + c1 s + ... + c5 s^5 (evaluation, derivatives),
* Bernstein form with control points b0..b5 (b0 = r0, b1 = r0 + h v0 / 5,
  b2 = r0 + 2 h v0 / 5 + h^2 a0 / 20, and mirrored at s = 1). The curve lies in the convex hull of
  its control points (G. Farin, "Curves and Surfaces for CAGD", 5th ed., 2002, ch. 4), so a sphere
  around them encloses the whole curved path; the derivative's control points 5 (b_{k+1} - b_k)
  bound the speed |dp/ds| the same way.

Broad phase: one point per (object, interval), the centre of its swept sphere taken relative to a
local origin, hashed in a float64 ``wp.HashGrid`` grouped by (interval, radial shell): each path's
range of distance from the Earth's centre over the interval is bounded from its control points, and
a query visits only the shells a partner's range can overlap (``RadialBins``). A LEO path over 60 s
spans ~450 km but only a few km radially, so this per-interval perigee-apogee filter removes most
neighbours before any distance is computed. Candidate pairs pass both exact tests (sphere overlap,
radial ranges within reach) and are appended below a capacity (the host grows and retries on
overflow).

Closest approach of a candidate pair: sampling of |dp(s)| on a coarse and, where a Lipschitz bound
cannot rule an event out, a fine grid; every sign change (- to +) of g = dp . dp' is refined by
safeguarded Newton/bisection (a local minimum of the distance), and the first downward crossing of
the contact distance by the same method on |dp|^2 - R^2. Minima and impacts are taken on s in (0, 1]
so an event at a node is reported by one interval only. All loops have fixed trip counts.

The instant-overlap and fragment-placement kernels (``overlap_pairs``, ``place_on_rays``) live in
``placement.py`` and the polynomial helpers in ``poly.py``; both are re-exported here.
"""

import warp as wp

from . import ids
from .placement import blocked_until, cell_coord, cell_slot, overlap_pairs, place_on_rays  # noqa: F401 (re-exported)
from .poly import (  # noqa: F401 (re-exported)
    ControlPoints, Quintic, control_points, control_points_sphere, quintic_curv, quintic_from_hermite, quintic_pos,
    quintic_rate, radial_range, relative_sphere,
)

wp.set_module_options({"enable_backward": False})

FLAG_IMPACT = wp.constant(ids.FLAG_IMPACT)
"""The pair's contact distance is crossed downwards in the interval (``time`` is the time of impact)."""
FLAG_LOCAL_MIN = wp.constant(ids.FLAG_LOCAL_MIN)
"""``tca`` is a local minimum of the distance (else the smaller end of the interval)."""
FLAG_START_OVERLAP = wp.constant(ids.FLAG_START_OVERLAP)
"""Overlapping and approaching at the start of the screened span: the impact time is the start."""

MODE_COLLIDE = wp.constant(ids.MODE_COLLIDE)
MODE_CONJUNCTION = wp.constant(ids.MODE_CONJUNCTION)

NEWTON_ITERS = wp.constant(60)
S_TOL = wp.constant(wp.float64(1.0e-15))


@wp.struct
class Approach:
    """Outcome of one pair on one interval (s in [0, 1]; -1 = none)."""

    s_min: wp.float64  # where the distance is smallest (local minimum, else an end)
    d_min: wp.float64  # that distance [m]
    s_hit: wp.float64  # first downward crossing of the contact distance, -1 when none
    flags: int


@wp.func
def radial_gap(lo_a: wp.float64, hi_a: wp.float64, lo_b: wp.float64, hi_b: wp.float64) -> wp.float64:
    """Separation [m] of two radial ranges (0 when they overlap): a lower bound of the objects' distance."""
    return wp.max(wp.max(lo_b - hi_a, lo_a - hi_b), wp.float64(0.0))


@wp.func
def rate_bound(q: Quintic) -> wp.float64:
    """Upper bound of |dp/ds| on [0, 1] [m]: the largest control point of the derivative's Bernstein form."""
    fifth = wp.float64(0.2)
    b0 = q.p0
    b5 = q.p1
    b1 = b0 + fifth * q.w0
    b4 = b5 - fifth * q.w1
    b2 = b0 + wp.float64(2.0) * fifth * q.w0 + q.c2 * wp.float64(0.1)  # c2 = h^2 a0 / 2 -> h^2 a0 / 20
    # b3 from the s = 1 end: p''(1) = 2 c2 + 6 c3 + 12 c4 + 20 c5 = h^2 a1
    curv1 = wp.float64(2.0) * q.c2 + wp.float64(6.0) * q.c3 + wp.float64(12.0) * q.c4 + wp.float64(20.0) * q.c5
    b3 = b5 - wp.float64(2.0) * fifth * q.w1 + curv1 / wp.float64(20.0)
    m = wp.max(wp.max(wp.length(b1 - b0), wp.length(b2 - b1)), wp.max(wp.length(b3 - b2), wp.length(b4 - b3)))
    return wp.float64(5.0) * wp.max(m, wp.length(b5 - b4))


@wp.func
def approach_rate(q: Quintic, s: wp.float64) -> wp.float64:
    """g(s) = dp . dp/ds: half the derivative of the squared distance [m^2]."""
    return wp.dot(quintic_pos(q, s), quintic_rate(q, s))


@wp.func
def refine_minimum(q: Quintic, lo_in: wp.float64, hi_in: wp.float64) -> wp.float64:
    """Root of g in [lo, hi] with g(lo) < 0 <= g(hi): Newton steps kept inside the bracket, else bisection."""
    lo = lo_in
    hi = hi_in
    x = wp.float64(0.5) * (lo + hi)
    for _it in range(NEWTON_ITERS):
        p = quintic_pos(q, x)
        w = quintic_rate(q, x)
        g = wp.dot(p, w)
        if g < wp.float64(0.0):
            lo = x
        else:
            hi = x
        dg = wp.dot(w, w) + wp.dot(p, quintic_curv(q, x))
        xn = wp.float64(0.5) * (lo + hi)
        if dg > wp.float64(0.0):
            t = x - g / dg
            if t > lo and t < hi:
                xn = t
        step = wp.abs(xn - x)
        x = xn
        if step <= S_TOL or hi - lo <= S_TOL:
            break
    return x


@wp.func
def refine_crossing(q: Quintic, contact_sq: wp.float64, lo_in: wp.float64, hi_in: wp.float64) -> wp.float64:
    """First s in [lo, hi] with |dp|^2 = R^2, given |dp(lo)| > R >= |dp(hi)| (safeguarded Newton)."""
    lo = lo_in
    hi = hi_in
    x = wp.float64(0.5) * (lo + hi)
    for _it in range(NEWTON_ITERS):
        p = quintic_pos(q, x)
        f = wp.dot(p, p) - contact_sq
        if f > wp.float64(0.0):
            lo = x
        else:
            hi = x
        df = wp.float64(2.0) * wp.dot(p, quintic_rate(q, x))
        xn = wp.float64(0.5) * (lo + hi)
        if df < wp.float64(0.0):
            t = x - f / df
            if t > lo and t < hi:
                xn = t
        step = wp.abs(xn - x)
        x = xn
        if step <= S_TOL or hi - lo <= S_TOL:
            break
    return wp.min(x, hi)


@wp.func
def closest_approach(q: Quintic, contact: wp.float64, scan: wp.float64, samples: int, refine: int,
                     first: int, last: int, edges: int) -> Approach:
    """Smallest local minimum of |dp| on (0, 1] and first downward crossing of ``contact`` [m].

    scan: distance [m] below which minima matter; bins whose Lipschitz lower bound on |dp| exceeds it
    are skipped. first/last: this interval opens/closes the screened span (an overlap at the start,
    and with ``edges`` a minimum at either end, are then reported).
    """
    out = Approach()
    out.s_min = wp.float64(-1.0)
    out.d_min = wp.float64(1.0e300)
    out.s_hit = wp.float64(-1.0)
    out.flags = 0
    contact_sq = contact * contact
    rate = rate_bound(q)
    d0 = wp.length(q.p0)
    g0 = wp.dot(q.p0, q.w0)
    d1 = wp.length(q.p1)
    g1 = wp.dot(q.p1, q.w1)
    if first != 0 and d0 <= contact and g0 < wp.float64(0.0):
        out.s_hit = wp.float64(0.0)
        out.flags = FLAG_START_OVERLAP
    if first != 0 and edges != 0 and g0 >= wp.float64(0.0):
        out.s_min = wp.float64(0.0)
        out.d_min = d0
    if last != 0 and edges != 0 and g1 < wp.float64(0.0) and d1 < out.d_min:
        out.s_min = wp.float64(1.0)
        out.d_min = d1
    n_fine = samples * refine
    coarse_w = wp.float64(1.0) / wp.float64(samples)
    fine_w = wp.float64(1.0) / wp.float64(n_fine)
    sa = wp.float64(0.0)
    da = d0
    for k in range(samples):
        sb = wp.float64(k + 1) / wp.float64(samples)
        db = wp.length(quintic_pos(q, sb))
        if wp.float64(0.5) * (da + db - rate * coarse_w) <= scan:
            ua = sa
            ea = da
            ga = wp.dot(quintic_pos(q, ua), quintic_rate(q, ua))
            for m in range(refine):
                ub = wp.float64(k * refine + m + 1) / wp.float64(n_fine)
                pb = quintic_pos(q, ub)
                eb = wp.length(pb)
                gb = wp.dot(pb, quintic_rate(q, ub))
                if wp.float64(0.5) * (ea + eb - rate * fine_w) <= scan:
                    s_loc = wp.float64(-1.0)
                    d_loc = wp.float64(1.0e300)
                    if ga < wp.float64(0.0) and gb >= wp.float64(0.0):
                        s_loc = refine_minimum(q, ua, ub)
                        d_loc = wp.length(quintic_pos(q, s_loc))
                        # only minima within the scan distance count (skipped bins hold none of those)
                        if d_loc <= scan and d_loc < out.d_min:
                            out.d_min = d_loc
                            out.s_min = s_loc
                    if out.s_hit < wp.float64(0.0) and ea > contact:
                        if s_loc >= wp.float64(0.0) and d_loc <= contact:
                            out.s_hit = refine_crossing(q, contact_sq, ua, s_loc)
                        elif eb <= contact:
                            out.s_hit = refine_crossing(q, contact_sq, ua, ub)
                ua = ub
                ea = eb
                ga = gb
        sa = sb
        da = db
    if out.s_min >= wp.float64(0.0):
        out.flags = out.flags | FLAG_LOCAL_MIN
    else:
        out.s_min = wp.float64(0.0)
        out.d_min = d0
        if d1 < d0:
            out.s_min = wp.float64(1.0)
            out.d_min = d1
    if out.s_hit >= wp.float64(0.0):
        out.flags = out.flags | FLAG_IMPACT
    return out


@wp.func
def pair_reach(bounding_radius_a: wp.float64, bounding_radius_b: wp.float64, margin: wp.float64,
               threshold: wp.float64, mode: int) -> wp.float64:
    """Centre distance [m] below which a pair matters: the contact distance, or the conjunction threshold."""
    contact = bounding_radius_a + bounding_radius_b + margin
    if mode == MODE_CONJUNCTION:
        return wp.max(contact, threshold)
    return contact


@wp.func
def relative_quintic(r: wp.array2d(dtype=wp.vec3d), v: wp.array2d(dtype=wp.vec3d), a: wp.array2d(dtype=wp.vec3d),
                     ia: int, ib: int, j: int, collision_interval: wp.float64) -> Quintic:
    """Path of b relative to a over interval j (differences first: small numbers, full digits)."""
    return quintic_from_hermite(r[ib, j] - r[ia, j], v[ib, j] - v[ia, j], a[ib, j] - a[ia, j],
                                r[ib, j + 1] - r[ia, j + 1], v[ib, j + 1] - v[ia, j + 1],
                                a[ib, j + 1] - a[ia, j + 1], collision_interval)


# -- broad phase kernels ---------------------------------------------------------------------------
@wp.kernel
def swept_spheres(
    # state in
    times: wp.array(dtype=wp.float64),
    dense_r: wp.array2d(dtype=wp.vec3d),
    dense_v: wp.array2d(dtype=wp.vec3d),
    dense_a: wp.array2d(dtype=wp.vec3d),
    active: wp.array(dtype=wp.int32),
    reference: wp.array2d(dtype=wp.vec3d),
    # params
    n: int,
    i0: int,
    cloud_factor: wp.float64,
    # out
    sphere_centre_out: wp.array(dtype=wp.vec3d),
    sphere_hull_out: wp.array(dtype=wp.float64),
    radial_out: wp.array(dtype=wp.vec2d),
    rel_centre_out: wp.array(dtype=wp.vec3d),
    rel_hull_out: wp.array(dtype=wp.float64),
    member_out: wp.array(dtype=wp.int32),
):
    """Per (interval j, object i = i0 + thread) -> point j n + i: centre [m] and control-point radius [m]
    of the swept path (radius -1 marks an inactive object), and its radial range [m]. With
    cloud_factor > 0 also the sphere relative to the reference path's control points reference[j, k]
    (``poly.relative_sphere``; member 1 when it is at most cloud_factor of the absolute radius, else
    member 0 and rel_hull -1)."""
    j, t = wp.tid()
    i = i0 + t
    p = j * n + i
    zero = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    if cloud_factor > wp.float64(0.0):
        member_out[p] = 0
        rel_hull_out[p] = wp.float64(-1.0)
        rel_centre_out[p] = zero
    if active[i] == 0:
        sphere_centre_out[p] = zero
        sphere_hull_out[p] = wp.float64(-1.0)
        radial_out[p] = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
        return
    collision_interval = times[j + 1] - times[j]
    cp = control_points(dense_r[i, j], dense_v[i, j], dense_a[i, j], dense_r[i, j + 1], dense_v[i, j + 1],
                        dense_a[i, j + 1], collision_interval)
    sph = control_points_sphere(cp)
    centre = wp.vec3d(sph[0], sph[1], sph[2])
    sphere_centre_out[p] = centre
    sphere_hull_out[p] = sph[3]
    radial_out[p] = radial_range(cp, centre)
    # the moving-frame radius is at least half the relative chord |(b5 - r5) - (b0 - r0)|: most objects of
    # a shell fail on it without the full sphere
    chord = wp.length((cp.b5 - reference[j, 5]) - (cp.b0 - reference[j, 0]))
    if cloud_factor > wp.float64(0.0) and wp.float64(0.5) * chord <= cloud_factor * sph[3]:
        rel = relative_sphere(cp, reference[j, 0], reference[j, 1], reference[j, 2], reference[j, 3], reference[j, 4],
                              reference[j, 5])
        if rel[3] <= cloud_factor * sph[3]:
            member_out[p] = 1
            rel_hull_out[p] = rel[3]
            rel_centre_out[p] = wp.vec3d(rel[0], rel[1], rel[2])


STAT_COUNT = ids.STAT_COUNT
"""Population statistics per block, slots ``ids.STAT_*``: min xyz, max xyz, sum of hull + radius, max
hull, max radius, active count, min radial low, max radial high, sum of log(radial width + 1 mm) (a
geometric mean: a few eccentric objects do not widen every shell)."""
STAT_LO = wp.constant(ids.STAT_LO)
STAT_HI = wp.constant(ids.STAT_HI)
STAT_REACH_SUM = wp.constant(ids.STAT_REACH_SUM)
STAT_HULL_MAX = wp.constant(ids.STAT_HULL_MAX)
STAT_BOUNDING_RADIUS_MAX = wp.constant(ids.STAT_BOUNDING_RADIUS_MAX)
STAT_ACTIVE = wp.constant(ids.STAT_ACTIVE)
STAT_RADIAL_MIN = wp.constant(ids.STAT_RADIAL_MIN)
STAT_RADIAL_MAX = wp.constant(ids.STAT_RADIAL_MAX)
STAT_LOG_WIDTH_SUM = wp.constant(ids.STAT_LOG_WIDTH_SUM)


@wp.kernel
def sphere_stats_blocks(
    # model
    obj_bounding_radius: wp.array(dtype=wp.float64),
    # state in
    sphere_centre: wp.array(dtype=wp.vec3d),
    sphere_hull: wp.array(dtype=wp.float64),
    radial: wp.array(dtype=wp.vec2d),
    # params
    n: int,
    total: int,
    block: int,
    # out
    stats_out: wp.array2d(dtype=wp.float64),
):
    """Per block of points: the ``STAT_COUNT`` statistics (folded by ``sphere_stats_reduce``)."""
    b = wp.tid()
    big = wp.float64(1.0e300)
    lo = wp.vec3d(big, big, big)
    hi = wp.vec3d(-big, -big, -big)
    s_sum = wp.float64(0.0)
    h_max = wp.float64(0.0)
    r_max = wp.float64(0.0)
    cnt = wp.float64(0.0)
    rad_lo = big
    rad_hi = -big
    width_sum = wp.float64(0.0)
    start = b * block
    end = wp.min(start + block, total)
    for p in range(start, end):
        hull = sphere_hull[p]
        if hull >= wp.float64(0.0):
            c = sphere_centre[p]
            lo = wp.min(lo, c)
            hi = wp.max(hi, c)
            rad = obj_bounding_radius[p % n]
            s_sum += hull + rad
            h_max = wp.max(h_max, hull)
            r_max = wp.max(r_max, rad)
            cnt += wp.float64(1.0)
            rr = radial[p]
            rad_lo = wp.min(rad_lo, rr[0])
            rad_hi = wp.max(rad_hi, rr[1])
            width_sum += wp.log(rr[1] - rr[0] + wp.float64(1.0e-3))
    for c in range(3):
        stats_out[b, STAT_LO + c] = lo[c]
        stats_out[b, STAT_HI + c] = hi[c]
    stats_out[b, STAT_REACH_SUM] = s_sum
    stats_out[b, STAT_HULL_MAX] = h_max
    stats_out[b, STAT_BOUNDING_RADIUS_MAX] = r_max
    stats_out[b, STAT_ACTIVE] = cnt
    stats_out[b, STAT_RADIAL_MIN] = rad_lo
    stats_out[b, STAT_RADIAL_MAX] = rad_hi
    stats_out[b, STAT_LOG_WIDTH_SUM] = width_sum


@wp.kernel
def sphere_stats_reduce(
    # state in
    blocks: wp.array2d(dtype=wp.float64),
    # params
    n_blocks: int,
    # out
    stats_out: wp.array(dtype=wp.float64),
):
    """One thread: fold the block statistics in a fixed order (bit-reproducible on every device)."""
    big = wp.float64(1.0e300)
    for c in range(STAT_COUNT):
        stats_out[c] = wp.float64(0.0)
    for c in range(3):
        stats_out[STAT_LO + c] = big
        stats_out[STAT_HI + c] = -big
    stats_out[STAT_RADIAL_MIN] = big
    stats_out[STAT_RADIAL_MAX] = -big
    for b in range(n_blocks):
        for c in range(3):
            stats_out[STAT_LO + c] = wp.min(stats_out[STAT_LO + c], blocks[b, STAT_LO + c])
            stats_out[STAT_HI + c] = wp.max(stats_out[STAT_HI + c], blocks[b, STAT_HI + c])
        stats_out[STAT_REACH_SUM] = stats_out[STAT_REACH_SUM] + blocks[b, STAT_REACH_SUM]
        stats_out[STAT_HULL_MAX] = wp.max(stats_out[STAT_HULL_MAX], blocks[b, STAT_HULL_MAX])
        stats_out[STAT_BOUNDING_RADIUS_MAX] = wp.max(stats_out[STAT_BOUNDING_RADIUS_MAX], blocks[b, STAT_BOUNDING_RADIUS_MAX])
        stats_out[STAT_ACTIVE] = stats_out[STAT_ACTIVE] + blocks[b, STAT_ACTIVE]
        stats_out[STAT_RADIAL_MIN] = wp.min(stats_out[STAT_RADIAL_MIN], blocks[b, STAT_RADIAL_MIN])
        stats_out[STAT_RADIAL_MAX] = wp.max(stats_out[STAT_RADIAL_MAX], blocks[b, STAT_RADIAL_MAX])
        stats_out[STAT_LOG_WIDTH_SUM] = stats_out[STAT_LOG_WIDTH_SUM] + blocks[b, STAT_LOG_WIDTH_SUM]


@wp.struct
class RadialBins:
    """Radial shells grouping the hash grid: bin k holds points whose radial range starts in
    [r_min + k width, r_min + (k + 1) width) and is at most ``width`` wide; wider ranges (eccentric or
    fast radial motion) share the extra bin ``count``. Group of a point = interval * (count + 1) + bin."""

    r_min: wp.float64  # [m]
    width: wp.float64  # [m]
    count: int


@wp.func
def radial_bin(bins: RadialBins, r_lo: wp.float64) -> int:
    """Bin of a range starting at r_lo [m], clamped to [0, count - 1] before the integer conversion (a
    float past int32 would convert to INT_MIN on the CPU and clamp to bin 0)."""
    k = wp.clamp(wp.floor((r_lo - bins.r_min) / bins.width), wp.float64(0.0), wp.float64(bins.count - 1))
    return int(k)


@wp.kernel
def grid_inputs(
    # state in
    sphere_centre: wp.array(dtype=wp.vec3d),
    sphere_hull: wp.array(dtype=wp.float64),
    radial: wp.array(dtype=wp.vec2d),
    # params
    n: int,
    bins: RadialBins,
    origin: wp.vec3d,
    cell: wp.float64,
    dim_x: wp.int64,
    dim_y: wp.int64,
    dim_z: wp.int64,
    # out (wide_count_out: atomic counters the host zeroes)
    points_out: wp.array(dtype=wp.vec3d),
    groups_out: wp.array(dtype=wp.int32),
    order_keys_out: wp.array(dtype=wp.int64),
    order_out: wp.array(dtype=wp.int32),
    wide_count_out: wp.array(dtype=wp.int32),
):
    """Everything the hash grid and its queries need, in one pass over the points:
    * the sphere centre relative to the local origin [m] (the grid's int32 cell index stays in range
      however small the cells are: at 7e6 m a 1 mm cell would be cell 7e9);
    * the group (``RadialBins``), or -1 for inactive objects (never visited);
    * a sort key (group, cell) and the identity order: queries issued in key order visit the same
      cells one after another (coherent warps on the GPU) instead of jumping across the grid;
    * per interval, the number of points in the wide bin (queries skip an empty one)."""
    p = wp.tid()
    rel = sphere_centre[p] - origin
    points_out[p] = rel
    g = int(-1)
    if sphere_hull[p] >= wp.float64(0.0):
        rr = radial[p]
        k = bins.count
        if rr[1] - rr[0] <= bins.width:
            k = radial_bin(bins, rr[0])
        else:
            wp.atomic_add(wide_count_out, p / n, 1)
        g = (p / n) * (bins.count + 1) + k
    groups_out[p] = g
    c = rel / cell  # cell coordinates clamped as floats, then converted (no int64 overflow)
    cx = wp.int64(wp.clamp(wp.floor(c[0]), wp.float64(0.0), wp.float64(dim_x - wp.int64(1))))
    cy = wp.int64(wp.clamp(wp.floor(c[1]), wp.float64(0.0), wp.float64(dim_y - wp.int64(1))))
    cz = wp.int64(wp.clamp(wp.floor(c[2]), wp.float64(0.0), wp.float64(dim_z - wp.int64(1))))
    order_keys_out[p] = (wp.int64(g) * dim_z + cz) * (dim_x * dim_y) + cy * dim_x + cx
    order_out[p] = p


@wp.func
def append_candidate(ia: int, ib: int, j: int, capacity: int, cand_count_out: wp.array(dtype=wp.int32),
                     cand_a_out: wp.array(dtype=wp.int32), cand_b_out: wp.array(dtype=wp.int32),
                     cand_interval_out: wp.array(dtype=wp.int32)):
    """Take a slot with an atomic counter and write pair (ia, ib, interval j) only below capacity; the
    host sees count > capacity, grows the buffers and runs the step again (nothing is dropped)."""
    slot = wp.atomic_add(cand_count_out, 0, 1)
    if slot < capacity:
        cand_a_out[slot] = ia
        cand_b_out[slot] = ib
        cand_interval_out[slot] = j


@wp.func
def pair_is_candidate(p: int, q: int, n: int, j: int, ia: int, ca: wp.vec3d, hull_a: wp.float64, ra: wp.float64,
                      rad_a: wp.vec2d, obj_bounding_radius: wp.array(dtype=wp.float64),
                      sphere_centre: wp.array(dtype=wp.vec3d),
                      sphere_hull: wp.array(dtype=wp.float64), radial: wp.array(dtype=wp.vec2d),
                      margin: wp.float64, threshold: wp.float64, mode: int) -> int:
    """Object index of q when (a, q) can come within their reach on interval j, else -1: their swept
    spheres overlap and their radial ranges are within reach (both necessary, the test is symmetric)."""
    hull_b = sphere_hull[q]
    if hull_b < wp.float64(0.0):
        return -1
    ib = q - j * n
    reach = pair_reach(ra, obj_bounding_radius[ib], margin, threshold, mode)
    rad_b = radial[q]
    if radial_gap(rad_a[0], rad_a[1], rad_b[0], rad_b[1]) > reach:
        return -1
    if wp.length(sphere_centre[q] - ca) > hull_a + hull_b + reach:
        return -1
    return ib


@wp.kernel
def query_pairs(
    # model
    grid: wp.uint64,
    obj_bounding_radius: wp.array(dtype=wp.float64),
    # state in
    sphere_centre: wp.array(dtype=wp.vec3d),
    sphere_hull: wp.array(dtype=wp.float64),
    radial: wp.array(dtype=wp.vec2d),
    points: wp.array(dtype=wp.vec3d),
    order: wp.array(dtype=wp.int32),
    wide_count: wp.array(dtype=wp.int32),
    member: wp.array(dtype=wp.int32),
    # params
    n: int,
    bins: RadialBins,
    hull_max: wp.float64,
    bounding_radius_max: wp.float64,
    margin: wp.float64,
    threshold: wp.float64,
    mode: int,
    capacity: int,
    # out (cand_count_out and cand_visits_out: atomic counters the host zeroes)
    cand_count_out: wp.array(dtype=wp.int32),
    cand_visits_out: wp.array(dtype=wp.int64),
    cand_a_out: wp.array(dtype=wp.int32),
    cand_b_out: wp.array(dtype=wp.int32),
    cand_interval_out: wp.array(dtype=wp.int32),
):
    """Candidate pairs (a < b, interval j) whose swept spheres overlap and whose radial ranges are
    within reach: grid queries in every radial bin a partner can start in, and in the wide bin.
    Thread t queries point order[t]. Points with member[p] != 0 (the co-moving cloud: their pairs
    come from ``comoving.query_cloud_pairs``) issue no query; pairs of a non-member with a member are
    found from the non-member's side."""
    p = order[wp.tid()]
    hull_a = sphere_hull[p]
    if hull_a < wp.float64(0.0) or member[p] != 0:
        return
    j = p / n
    ia = p - j * n
    ra = obj_bounding_radius[ia]
    ca = sphere_centre[p]
    rad_a = radial[p]
    reach_max = pair_reach(ra, bounding_radius_max, margin, threshold, mode)
    reach = hull_a + hull_max + reach_max
    # slack for the rounding of centres taken relative to the origin
    reach = reach * wp.float64(1.0 + 1.0e-12) + wp.float64(1.0e-9)
    # a binned partner's range starts in [lo_a - reach - width, hi_a + reach]
    k_lo = radial_bin(bins, rad_a[0] - reach_max - bins.width)
    k_hi = radial_bin(bins, rad_a[1] + reach_max)
    visits = wp.int64(0)
    base = j * (bins.count + 1)
    k_end = k_hi + 1
    if wide_count[j] > 0:
        k_end = k_hi + 2
    for kk in range(k_lo, k_end):
        k = kk
        if kk == k_hi + 1:
            k = bins.count  # the wide bin
        query = wp.hash_grid_query(grid, points[p], reach, base + k)
        q = int(0)
        while wp.hash_grid_query_next(query, q):
            visits += wp.int64(1)
            if q > p or member[q] != 0:
                ib = pair_is_candidate(p, q, n, j, ia, ca, hull_a, ra, rad_a, obj_bounding_radius, sphere_centre,
                                       sphere_hull, radial, margin, threshold, mode)
                if ib >= 0:
                    append_candidate(wp.min(ia, ib), wp.max(ia, ib), j, capacity, cand_count_out, cand_a_out,
                                     cand_b_out, cand_interval_out)
    wp.atomic_add(cand_visits_out, 0, visits)


@wp.kernel
def query_partners(
    # model
    grid: wp.uint64,
    obj_bounding_radius: wp.array(dtype=wp.float64),
    # state in (the grid's points: the last full screen)
    sphere_centre: wp.array(dtype=wp.vec3d),
    sphere_hull: wp.array(dtype=wp.float64),
    radial: wp.array(dtype=wp.vec2d),
    wide_count: wp.array(dtype=wp.int32),
    # state in (the queries: new paths of a few objects)
    query_centre: wp.array(dtype=wp.vec3d),
    query_hull: wp.array(dtype=wp.float64),
    query_radial: wp.array(dtype=wp.vec2d),
    query_ids: wp.array(dtype=wp.int32),
    skip: wp.array(dtype=wp.int32),
    # params
    n: int,
    n_query: int,
    j0: int,
    bins: RadialBins,
    origin: wp.vec3d,
    hull_max: wp.float64,
    bounding_radius_max: wp.float64,
    margin: wp.float64,
    threshold: wp.float64,
    mode: int,
    capacity: int,
    # out (partner_count_out: an atomic counter the host zeroes)
    partner_count_out: wp.array(dtype=wp.int32),
    partner_out: wp.array(dtype=wp.int32),
):
    """Objects of the grid that may meet the new path of a query object: query point t = jj n_query + k
    is object query_ids[k] on the grid's interval j0 + jj (its swept sphere and radial range there);
    grid objects with skip[i] != 0 (stale points: objects whose path changed) are passed over. The
    same tests as ``query_pairs`` with the query's own hull in the radius, so a path that moved or
    widened is bounded as rigorously. Writes partner object ids (duplicates possible) below capacity."""
    t = wp.tid()
    hull_a = query_hull[t]
    if hull_a < wp.float64(0.0):
        return
    jj = t / n_query
    j = j0 + jj
    ia = query_ids[t - jj * n_query]
    ra = obj_bounding_radius[ia]
    ca = query_centre[t]
    rad_a = query_radial[t]
    reach_max = pair_reach(ra, bounding_radius_max, margin, threshold, mode)
    reach = (hull_a + hull_max + reach_max) * wp.float64(1.0 + 1.0e-12) + wp.float64(1.0e-9)
    k_lo = radial_bin(bins, rad_a[0] - reach_max - bins.width)
    k_hi = radial_bin(bins, rad_a[1] + reach_max)
    base = j * (bins.count + 1)
    k_end = k_hi + 1
    if wide_count[j] > 0:
        k_end = k_hi + 2
    for kk in range(k_lo, k_end):
        k = kk
        if kk == k_hi + 1:
            k = bins.count  # the wide bin
        query = wp.hash_grid_query(grid, ca - origin, reach, base + k)
        q = int(0)
        while wp.hash_grid_query_next(query, q):
            ib = q - j * n
            if ib < 0 or ib >= n or ib == ia or skip[ib] != 0:
                continue
            if pair_is_candidate(-1, q, n, j, ia, ca, hull_a, ra, rad_a, obj_bounding_radius, sphere_centre,
                                 sphere_hull, radial, margin, threshold, mode) >= 0:
                slot = wp.atomic_add(partner_count_out, 0, 1)
                if slot < capacity:
                    partner_out[slot] = ib


@wp.kernel
def all_pairs(
    # model
    obj_bounding_radius: wp.array(dtype=wp.float64),
    # state in
    sphere_centre: wp.array(dtype=wp.vec3d),
    sphere_hull: wp.array(dtype=wp.float64),
    radial: wp.array(dtype=wp.vec2d),
    # params
    n: int,
    margin: wp.float64,
    threshold: wp.float64,
    mode: int,
    capacity: int,
    # out (cand_count_out: an atomic counter the host zeroes)
    cand_count_out: wp.array(dtype=wp.int32),
    cand_a_out: wp.array(dtype=wp.int32),
    cand_b_out: wp.array(dtype=wp.int32),
    cand_interval_out: wp.array(dtype=wp.int32),
):
    """Brute-force broad phase (reference for benchmarks): thread (j, a) tests a against every b > a."""
    j, ia = wp.tid()
    p = j * n + ia
    hull_a = sphere_hull[p]
    if hull_a < wp.float64(0.0):
        return
    ca = sphere_centre[p]
    ra = obj_bounding_radius[ia]
    rad_a = radial[p]
    for ib in range(ia + 1, n):
        q = j * n + ib
        if pair_is_candidate(p, q, n, j, ia, ca, hull_a, ra, rad_a, obj_bounding_radius, sphere_centre, sphere_hull,
                             radial, margin, threshold, mode) >= 0:
            append_candidate(ia, ib, j, capacity, cand_count_out, cand_a_out, cand_b_out, cand_interval_out)


# -- closest approach of the candidates --------------------------------------------------------------
@wp.kernel
def screen_pairs(
    # model
    obj_bounding_radius: wp.array(dtype=wp.float64),
    # state in
    times: wp.array(dtype=wp.float64),
    dense_r: wp.array2d(dtype=wp.vec3d),
    dense_v: wp.array2d(dtype=wp.vec3d),
    dense_a: wp.array2d(dtype=wp.vec3d),
    cand_a: wp.array(dtype=wp.int32),
    cand_b: wp.array(dtype=wp.int32),
    cand_interval: wp.array(dtype=wp.int32),
    # params
    n_intervals: int,
    margin: wp.float64,
    threshold: wp.float64,
    mode: int,
    edges: int,
    samples: int,
    refine: int,
    capacity: int,
    # out (ev_count_out: an atomic counter the host zeroes)
    ev_count_out: wp.array(dtype=wp.int32),
    ev_a_out: wp.array(dtype=wp.int32),
    ev_b_out: wp.array(dtype=wp.int32),
    ev_interval_out: wp.array(dtype=wp.int32),
    ev_flags_out: wp.array(dtype=wp.int32),
    ev_time_out: wp.array(dtype=wp.float64),
    ev_tca_out: wp.array(dtype=wp.float64),
    ev_miss_out: wp.array(dtype=wp.float64),
    ev_toi_out: wp.array(dtype=wp.float64),
    ev_contact_out: wp.array(dtype=wp.float64),
    ev_r_rel_out: wp.array(dtype=wp.vec3d),
    ev_v_rel_out: wp.array(dtype=wp.vec3d),
):
    """Closest approach / impact of each candidate; reported ones are appended below ``capacity``."""
    c = wp.tid()
    ia = cand_a[c]
    ib = cand_b[c]
    j = cand_interval[c]
    t0 = times[j]
    collision_interval = times[j + 1] - t0
    q = relative_quintic(dense_r, dense_v, dense_a, ia, ib, j, collision_interval)
    contact = obj_bounding_radius[ia] + obj_bounding_radius[ib] + margin
    scan = pair_reach(obj_bounding_radius[ia], obj_bounding_radius[ib], margin, threshold, mode)
    first = int(0)
    if j == 0:
        first = 1
    last = int(0)
    if j == n_intervals - 1:
        last = 1
    res = closest_approach(q, contact, scan, samples, refine, first, last, edges)
    impact = (res.flags & FLAG_IMPACT) != 0
    report = impact
    if mode == MODE_CONJUNCTION and (res.flags & FLAG_LOCAL_MIN) != 0 and res.d_min < threshold:
        report = True
    if not report:
        return
    s_at = res.s_min
    if impact:
        s_at = res.s_hit
    slot = wp.atomic_add(ev_count_out, 0, 1)
    if slot >= capacity:
        return
    ev_a_out[slot] = ia
    ev_b_out[slot] = ib
    ev_interval_out[slot] = j
    ev_flags_out[slot] = res.flags
    ev_time_out[slot] = t0 + s_at * collision_interval
    ev_tca_out[slot] = t0 + res.s_min * collision_interval
    ev_miss_out[slot] = res.d_min
    toi = wp.float64(wp.nan)
    if impact:
        toi = t0 + res.s_hit * collision_interval
    ev_toi_out[slot] = toi
    ev_contact_out[slot] = contact
    ev_r_rel_out[slot] = quintic_pos(q, s_at)
    ev_v_rel_out[slot] = quintic_rate(q, s_at) / collision_interval
