"""Narrow phase: signed distance, normal and contact point of two posed convex shapes; time of impact.

Serves ``avid_warp/contact.py``. Every shape is convex and described by its support function
s(d) = argmax_{x in shape} x . d in the body frame (sphere, ellipsoid, cylinder incl. the rod and
disc limits, cone, box); a mesh, or a body's extra surface points, is the convex hull of a point
set, whose support is the vertex of largest x . d (points in one shared array, per object an
offset and a count). A shape with points takes the hull of its own geometry and its points.

Conventions: the Minkowski difference M = B - A = {b - a}. Signed distance d > 0 when apart, < 0
when overlapping; the normal n is a unit vector from A to B; point_a, point_b are the witness
points on each surface (point_b - point_a = d n when apart); the reported contact point is their
midpoint. Positions are taken relative to A's centre inside the functions, so objects at 7e6 m
keep their digits.

Methods (all loops have fixed trip counts):
* sphere-sphere and sphere-box: closed forms.
* apart: GJK distance (E. G. Gilbert, D. W. Johnson, S. S. Keerthi, "A fast procedure for
  computing the distance between complex objects in three-dimensional space", IEEE J. Robotics
  and Automation 4(2), 1988), with the closest point of each simplex found by Voronoi-region tests
  (C. Ericson, "Real-Time Collision Detection", 2005, ch. 5.1), stopped when the duality gap
  |v| - v.w/|v| falls below GJK_REL_TOL x scale. A sphere enters as its centre with a margin of
  its radius, so sphere-anything is exact up to a penetration of one radius.
* overlapping: Minkowski portal refinement (MPR; G. Snethen, "XenoCollide: complex collision made
  simple", Game Programming Gems 7, 2008) gives a depth along the ray from the centre difference
  through the origin (>= the minimum translation distance); a few GJK passes on B moved clear
  along the current normal then lower it towards the minimum translation (``refine_penetration``).
* time of impact: conservative advancement (B. Mirtich, "Impulse-based dynamic simulation of
  rigid body systems", PhD thesis, UC Berkeley, 1996): step by distance / (bound on the rate the
  distance can fall: relative speed bound + |w_a| R_a + |w_b| R_b).
"""

import warp as wp

from . import ids
from .shapes import SHAPE_BOX, SHAPE_CONE, SHAPE_CYLINDER, SHAPE_ELLIPSOID, SHAPE_MESH, SHAPE_SPHERE

wp.set_module_options({"enable_backward": False})

GJK_MAX_ITERS = wp.constant(96)
"""Most GJK iterations [-] (polytopes finish in a handful; smooth shapes converge linearly)."""
GJK_REL_TOL = wp.constant(wp.float64(1.0e-13))
"""GJK stops when the distance is within this fraction of the pair's size [-]; the normal of
smooth shapes is then within ~sqrt(2 x 1e-13 x size / curvature radius) ~ 1e-6 rad."""
TOUCH_REL = wp.constant(wp.float64(1.0e-10))
"""Core distances below this fraction of the size count as touching and go to MPR [-]."""
MPR_MAX_ITERS = wp.constant(96)
"""Most portal-discovery and most portal-refinement iterations of MPR [-]."""
MPR_REL_TOL = wp.constant(wp.float64(1.0e-13))
"""MPR stops when the portal is within this fraction of the size of the surface of M [-]."""

PEN_REFINE_PASSES = wp.constant(16)
"""Most GJK passes that lower an MPR penetration depth towards the minimum translation [-]."""
PEN_GAP_REL = wp.constant(wp.float64(1.0e-6))
"""Gap, as a fraction of the size, by which B is moved clear of A in those passes [-]."""

TOI_HIT = wp.constant(ids.TOI_HIT)
"""Time of impact: the distance reached the tolerance at ``toi_time``."""
TOI_NONE = wp.constant(ids.TOI_NONE)
"""Time of impact: no contact before t1."""
TOI_MAX_ITER = wp.constant(ids.TOI_MAX_ITER)
"""Time of impact: iterations ran out; ``toi_time`` is a safe lower bound of the impact time."""

ZERO = wp.constant(wp.float64(0.0))
HALF = wp.constant(wp.float64(0.5))
ONE = wp.constant(wp.float64(1.0))
BIG = wp.constant(wp.float64(1.0e300))

mat43d = wp.types.matrix(shape=(4, 3), dtype=wp.float64)


@wp.struct
class Convex:
    """One posed convex shape inside a pair computation."""

    shape: int
    """Shape id (kernels/shapes.py)."""
    params: wp.vec3d
    """Shape parameters [m]."""
    pos: wp.vec3d
    """Centre of mass relative to the pair's origin (A's centre) [m]."""
    q: wp.quatd
    """Attitude body -> frame (x, y, z, w)."""
    pt_offset: int
    """First of the shape's points in the shared point array."""
    pt_count: int
    """Number of points (0: none)."""
    margin: wp.float64
    """Sphere radius handled as a margin around the centre [m] (0 for every other shape)."""


@wp.struct
class ContactResult:
    """Signed distance [m], unit normal A -> B and witness points (frame of the positions) [m]."""

    distance: wp.float64
    normal: wp.vec3d
    point_a: wp.vec3d
    point_b: wp.vec3d


@wp.func
def make_convex(shape: int, params: wp.vec3d, pos: wp.vec3d, q: wp.quatd, pt_offset: int, pt_count: int):
    c = Convex()
    c.shape = shape
    c.params = params
    c.pos = pos
    c.q = q
    c.pt_offset = pt_offset
    c.pt_count = pt_count
    c.margin = ZERO
    if shape == SHAPE_SPHERE and pt_count == 0:
        c.margin = params[0]
    return c


# ---------------------------------------------------------------- support functions
@wp.func
def sign0(x: wp.float64):
    """-1, 0 or +1 (0 keeps the support of a flat side at its middle, a tidy contact point)."""
    s = ZERO
    if x > ZERO:
        s = ONE
    elif x < ZERO:
        s = -ONE
    return s


@wp.func
def shape_support(shape: int, p: wp.vec3d, d: wp.vec3d):
    """Support point of a built-in shape in body axes for direction d (any length) [m]."""
    s = wp.vec3d(ZERO, ZERO, ZERO)
    rxy = wp.sqrt(d[0] * d[0] + d[1] * d[1])
    if shape == SHAPE_SPHERE:
        n = wp.length(d)
        if n > ZERO:
            s = d * (p[0] / n)
    elif shape == SHAPE_ELLIPSOID:
        e = wp.vec3d(p[0] * d[0], p[1] * d[1], p[2] * d[2])
        n = wp.length(e)
        if n > ZERO:
            s = wp.vec3d(p[0] * e[0], p[1] * e[1], p[2] * e[2]) / n
    elif shape == SHAPE_CYLINDER:
        s = wp.vec3d(ZERO, ZERO, HALF * p[1] * sign0(d[2]))
        if rxy > ZERO:
            s = wp.vec3d(p[0] * d[0] / rxy, p[0] * d[1] / rxy, s[2])
    elif shape == SHAPE_CONE:
        apex = wp.vec3d(ZERO, ZERO, wp.float64(0.75) * p[1])
        rim = wp.vec3d(ZERO, ZERO, wp.float64(-0.25) * p[1])
        if rxy > ZERO:
            rim = wp.vec3d(p[0] * d[0] / rxy, p[0] * d[1] / rxy, rim[2])
        s = rim
        if wp.dot(apex, d) >= wp.dot(rim, d):
            s = apex
    elif shape == SHAPE_BOX:
        s = HALF * wp.vec3d(p[0] * sign0(d[0]), p[1] * sign0(d[1]), p[2] * sign0(d[2]))
    else:  # mesh without points: its bounding box (params = half-extents)
        s = wp.vec3d(p[0] * sign0(d[0]), p[1] * sign0(d[1]), p[2] * sign0(d[2]))
    return s


@wp.func
def core_support_body(c: Convex, pts: wp.array(dtype=wp.vec3d), d: wp.vec3d):
    """Support of the shape without its margin, body axes [m]: max of the geometry and the points."""
    s = wp.vec3d(ZERO, ZERO, ZERO)
    if c.margin > ZERO:
        return s  # sphere: its centre
    best = -BIG
    if c.shape != SHAPE_MESH or c.pt_count == 0:
        s = shape_support(c.shape, c.params, d)
        best = wp.dot(s, d)
    for k in range(c.pt_count):
        x = pts[c.pt_offset + k]
        h = wp.dot(x, d)
        if h > best:
            best = h
            s = x
    return s


@wp.func
def support(c: Convex, pts: wp.array(dtype=wp.vec3d), d: wp.vec3d, full: int):
    """Support point in the pair frame for direction d [m]; ``full`` != 0 adds the margin."""
    s = c.pos + wp.quat_rotate(c.q, core_support_body(c, pts, wp.quat_rotate_inv(c.q, d)))
    if full != 0 and c.margin > ZERO:
        s = s + d * (c.margin / wp.length(d))
    return s


# ---------------------------------------------------------------- closed forms
@wp.func
def sphere_sphere(ca: Convex, cb: Convex):
    r = ContactResult()
    diff = cb.pos - ca.pos
    dist = wp.length(diff)
    n = wp.vec3d(ONE, ZERO, ZERO)  # concentric: any direction; +x by convention
    if dist > ZERO:
        n = diff / dist
    r.distance = dist - ca.margin - cb.margin
    r.normal = n
    r.point_a = ca.pos + ca.margin * n
    r.point_b = cb.pos - cb.margin * n
    return r


@wp.func
def sphere_box(cs: Convex, cb: Convex):
    """Closed form; the normal points from the box to the sphere, point_a on the box, point_b on the sphere."""
    c = wp.quat_rotate_inv(cb.q, cs.pos - cb.pos)
    h = HALF * cb.params
    p = wp.vec3d(wp.clamp(c[0], -h[0], h[0]), wp.clamp(c[1], -h[1], h[1]), wp.clamp(c[2], -h[2], h[2]))
    diff = c - p
    dd = wp.length(diff)
    n = wp.vec3d(ONE, ZERO, ZERO)
    dist = ZERO
    if dd > ZERO:
        n = diff / dd
        dist = dd - cs.margin
    else:  # centre inside the box: leave through the nearest face
        k = int(0)
        depth = h[0] - wp.abs(c[0])
        for i in range(1, 3):
            di = h[i] - wp.abs(c[i])
            if di < depth:
                depth = di
                k = i
        sk = sign0(c[k])
        if sk == ZERO:
            sk = ONE
        n = wp.vec3d(ZERO, ZERO, ZERO)
        n[k] = sk
        p[k] = sk * h[k]
        dist = -depth - cs.margin
    r = ContactResult()
    r.distance = dist
    r.normal = wp.quat_rotate(cb.q, n)
    r.point_a = cb.pos + wp.quat_rotate(cb.q, p)
    r.point_b = cs.pos - cs.margin * r.normal
    return r


# ---------------------------------------------------------------- GJK
@wp.func
def segment_weight(a: wp.vec3d, b: wp.vec3d):
    """Weight t of b of the point (1 - t) a + t b of segment ab nearest the origin."""
    ab = b - a
    den = wp.dot(ab, ab)
    t = ZERO
    if den > ZERO:
        t = wp.clamp(-wp.dot(a, ab) / den, ZERO, ONE)
    return t


@wp.func
def triangle_weights(a: wp.vec3d, b: wp.vec3d, c: wp.vec3d):
    """Barycentric weights of the point of triangle abc nearest the origin (face or best edge)."""
    n = wp.cross(b - a, c - a)
    nn = wp.dot(n, n)
    size2 = wp.max(wp.length_sq(b - a), wp.length_sq(c - a))
    if nn > wp.float64(1.0e-24) * size2 * size2:
        p = n * (wp.dot(n, a) / nn)  # origin projected onto the plane
        la = wp.dot(wp.cross(b - p, c - p), n) / nn
        lb = wp.dot(wp.cross(c - p, a - p), n) / nn
        lc = ONE - la - lb
        if la >= ZERO and lb >= ZERO and lc >= ZERO:
            return wp.vec3d(la, lb, lc)
    t = segment_weight(a, b)
    best = wp.vec3d(ONE - t, t, ZERO)
    dbest = wp.length_sq(a + t * (b - a))
    t = segment_weight(b, c)
    dt = wp.length_sq(b + t * (c - b))
    if dt < dbest:
        dbest = dt
        best = wp.vec3d(ZERO, ONE - t, t)
    t = segment_weight(c, a)
    dt = wp.length_sq(c + t * (a - c))
    if dt < dbest:
        best = wp.vec3d(t, ZERO, ONE - t)
    return best


@wp.func
def tetra_weights(a: wp.vec3d, b: wp.vec3d, c: wp.vec3d, d: wp.vec3d):
    """Weights of the point of tetrahedron abcd nearest the origin; all > 0 means the origin is inside."""
    ab = b - a
    ac = c - a
    ad = d - a
    vol = wp.dot(ab, wp.cross(ac, ad))
    size = wp.max(wp.max(wp.length(ab), wp.length(ac)), wp.length(ad))
    if wp.abs(vol) > wp.float64(1.0e-15) * size * size * size:
        lb = -wp.dot(a, wp.cross(ac, ad)) / vol
        lc = -wp.dot(ab, wp.cross(a, ad)) / vol
        ld = -wp.dot(ab, wp.cross(ac, a)) / vol
        la = ONE - lb - lc - ld
        if la > ZERO and lb > ZERO and lc > ZERO and ld > ZERO:
            return wp.vec4d(la, lb, lc, ld)
    # outside (or flat): nearest of the four faces
    w = triangle_weights(a, b, c)
    best = wp.vec4d(w[0], w[1], w[2], ZERO)
    dbest = wp.length_sq(w[0] * a + w[1] * b + w[2] * c)
    w = triangle_weights(a, b, d)
    dt = wp.length_sq(w[0] * a + w[1] * b + w[2] * d)
    if dt < dbest:
        dbest = dt
        best = wp.vec4d(w[0], w[1], ZERO, w[2])
    w = triangle_weights(a, c, d)
    dt = wp.length_sq(w[0] * a + w[1] * c + w[2] * d)
    if dt < dbest:
        dbest = dt
        best = wp.vec4d(w[0], ZERO, w[1], w[2])
    w = triangle_weights(b, c, d)
    dt = wp.length_sq(w[0] * b + w[1] * c + w[2] * d)
    if dt < dbest:
        best = wp.vec4d(ZERO, w[0], w[1], w[2])
    return best


@wp.struct
class GjkResult:
    """Closest points of the two cores (margins excluded)."""

    v: wp.vec3d
    """point_b - point_a, the point of M = B - A nearest the origin [m]."""
    point_a: wp.vec3d
    point_b: wp.vec3d
    overlap: int
    """1 when the cores overlap (origin inside M, or |v| below rounding)."""


@wp.func
def gjk(ca: Convex, cb: Convex, pts: wp.array(dtype=wp.vec3d), scale: wp.float64):
    """Closest points of the cores of ca and cb by GJK (margins not included)."""
    tol = GJK_REL_TOL * scale
    d = cb.pos - ca.pos
    if wp.length_sq(d) == ZERO:
        d = wp.vec3d(ONE, ZERO, ZERO)
    sa = mat43d()
    sb = mat43d()
    sa[0] = support(ca, pts, d, 0)
    sb[0] = support(cb, pts, -d, 0)
    lam = wp.vec4d(ONE, ZERO, ZERO, ZERO)
    n = int(1)
    v = sb[0] - sa[0]
    overlap = int(0)
    for _it in range(GJK_MAX_ITERS):
        vv = wp.dot(v, v)
        if vv <= (wp.float64(1.0e-15) * scale) * (wp.float64(1.0e-15) * scale):
            overlap = 1
            break
        a = support(ca, pts, v, 0)
        b = support(cb, pts, -v, 0)
        if vv - wp.dot(v, b - a) <= tol * wp.sqrt(vv):
            break  # duality gap closed: |v| is within tol of the distance
        sa[n] = a
        sb[n] = b
        n += 1
        if n == 2:
            t = segment_weight(sb[0] - sa[0], sb[1] - sa[1])
            lam = wp.vec4d(ONE - t, t, ZERO, ZERO)
        elif n == 3:
            w3 = triangle_weights(sb[0] - sa[0], sb[1] - sa[1], sb[2] - sa[2])
            lam = wp.vec4d(w3[0], w3[1], w3[2], ZERO)
        else:
            lam = tetra_weights(sb[0] - sa[0], sb[1] - sa[1], sb[2] - sa[2], sb[3] - sa[3])
        # keep only the vertices that carry weight (in place: the write index never passes the read index)
        m = int(0)
        for i in range(4):
            if i < n and lam[i] > ZERO:
                sa[m] = sa[i]
                sb[m] = sb[i]
                lam[m] = lam[i]
                m += 1
        n = m
        v_new = wp.vec3d(ZERO, ZERO, ZERO)
        for i in range(4):
            if i < n:
                v_new = v_new + lam[i] * (sb[i] - sa[i])
        v = v_new
        if n == 4:
            overlap = 1
            break
        if wp.dot(v_new, v_new) >= vv:
            break  # no progress left at rounding level
    r = GjkResult()
    pa = wp.vec3d(ZERO, ZERO, ZERO)
    pb = wp.vec3d(ZERO, ZERO, ZERO)
    for i in range(4):
        if i < n:
            pa = pa + lam[i] * sa[i]
            pb = pb + lam[i] * sb[i]
    r.v = pb - pa
    r.point_a = pa
    r.point_b = pb
    r.overlap = overlap
    return r


# ---------------------------------------------------------------- MPR (penetration)
@wp.func
def portal_witness(n: wp.vec3d, depth: wp.float64, w1: wp.vec3d, w2: wp.vec3d, w3: wp.vec3d):
    """Weights of the point of portal (w1, w2, w3) nearest the origin's projection depth n onto its plane."""
    p = depth * n
    return triangle_weights(w1 - p, w2 - p, w3 - p)


@wp.func
def mpr(ca: Convex, cb: Convex, pts: wp.array(dtype=wp.vec3d), scale: wp.float64):
    """Penetration of the full shapes by MPR; returns (hit, ContactResult); hit 0 = origin outside M."""
    res = ContactResult()
    a0 = ca.pos
    b0 = cb.pos
    v0 = b0 - a0
    if wp.length(v0) <= wp.float64(1.0e-12) * scale:
        v0 = wp.vec3d(wp.float64(1.0e-10) * scale, ZERO, ZERO)  # concentric: any interior point
    # phase 1: a portal (v1, v2, v3) that the ray from v0 through the origin passes through
    n = -v0
    a1 = support(ca, pts, -n, 1)
    b1 = support(cb, pts, n, 1)
    v1 = b1 - a1
    if wp.dot(v1, n) <= ZERO:
        return 0, res
    n = wp.cross(v1, v0)
    if wp.length_sq(n) <= wp.float64(1.0e-28) * wp.length_sq(v1) * wp.length_sq(v0):
        # origin on the segment v0 -> v1: v1 is the support toward the origin, its plane is exact
        u = wp.normalize(v1 - v0)
        res.distance = -wp.dot(v1, u)
        res.normal = -u
        res.point_a = a1
        res.point_b = b1
        return 1, res
    a2 = support(ca, pts, -n, 1)
    b2 = support(cb, pts, n, 1)
    v2 = b2 - a2
    if wp.dot(v2, n) <= ZERO:
        return 0, res
    n = wp.cross(v1 - v0, v2 - v0)
    if wp.dot(n, v0) > ZERO:  # orient the portal normal away from v0
        t = v1
        v1 = v2
        v2 = t
        t = a1
        a1 = a2
        a2 = t
        t = b1
        b1 = b2
        b2 = t
        n = -n
    a3 = wp.vec3d(ZERO, ZERO, ZERO)
    b3 = wp.vec3d(ZERO, ZERO, ZERO)
    v3 = wp.vec3d(ZERO, ZERO, ZERO)
    found = int(0)
    for _it in range(MPR_MAX_ITERS):
        a3 = support(ca, pts, -n, 1)
        b3 = support(cb, pts, n, 1)
        v3 = b3 - a3
        if wp.dot(v3, n) <= ZERO:
            return 0, res
        if wp.dot(wp.cross(v1, v3), v0) < ZERO:  # origin outside plane (v0, v1, v3): drop v2
            v2 = v3
            a2 = a3
            b2 = b3
            n = wp.cross(v1 - v0, v3 - v0)
            continue
        if wp.dot(wp.cross(v3, v2), v0) < ZERO:  # origin outside plane (v0, v3, v2): drop v1
            v1 = v3
            a1 = a3
            b1 = b3
            n = wp.cross(v3 - v0, v2 - v0)
            continue
        found = 1
        break
    if found == 0:
        return 0, res
    # phase 2: move the portal onto the surface of M
    tol = MPR_REL_TOL * scale
    u = wp.vec3d(ONE, ZERO, ZERO)
    for it in range(MPR_MAX_ITERS):
        nn = wp.cross(v2 - v1, v3 - v1)
        if wp.length_sq(nn) == ZERO:
            break  # flat portal: keep the last normal
        u = wp.normalize(nn)
        a4 = support(ca, pts, -u, 1)
        b4 = support(cb, pts, u, 1)
        v4 = b4 - a4
        if wp.dot(v4 - v3, u) <= tol or it == MPR_MAX_ITERS - 1:
            break
        x = wp.cross(v4, v0)
        if wp.dot(v1, x) > ZERO:
            if wp.dot(v2, x) > ZERO:
                v1 = v4
                a1 = a4
                b1 = b4
            else:
                v3 = v4
                a3 = a4
                b3 = b4
        else:
            if wp.dot(v3, x) > ZERO:
                v2 = v4
                a2 = a4
                b2 = b4
            else:
                v1 = v4
                a1 = a4
                b1 = b4
    depth = wp.dot(v1, u)  # origin to the portal plane, along its outward normal u
    w = portal_witness(u, depth, v1, v2, v3)
    res.distance = -depth
    res.normal = -u  # u points out of M on the far side from v0, i.e. from B towards A
    res.point_a = w[0] * a1 + w[1] * a2 + w[2] * a3
    res.point_b = w[0] * b1 + w[1] * b2 + w[2] * b3
    return 1, res


# ---------------------------------------------------------------- pair dispatch
@wp.func
def pair_scale(ca: Convex, cb: Convex):
    """Length scale of a pair for the relative tolerances [m]."""
    return wp.max(wp.length(ca.params) + wp.length(cb.params), wp.float64(1.0e-300))


@wp.func
def refine_penetration(ca: Convex, cb: Convex, pts: wp.array(dtype=wp.vec3d), scale: wp.float64, m: ContactResult):
    """Lower an MPR depth towards the minimum translation distance.

    Move B out along the current normal n by s = depth + a small gap and run GJK: its distance d_s
    and normal n_s say that B overlaps A along n_s by only s (n . n_s) - d_s. Keep that normal
    when it is shallower, and repeat (PEN_REFINE_PASSES times at most): the depth never grows,
    and a minimum-translation normal is a fixed point. The passes converge linearly; tests find
    the result within 1e-4 x depth of the minimum translation for random convex pairs.
    """
    best = m
    depth = -m.distance
    n = m.normal
    for _p in range(PEN_REFINE_PASSES):
        s = depth + PEN_GAP_REL * scale
        moved = make_convex(cb.shape, cb.params, cb.pos + s * n, cb.q, cb.pt_offset, cb.pt_count)
        g = gjk(ca, moved, pts, scale)
        core = wp.length(g.v)
        if g.overlap != 0 or core <= TOUCH_REL * scale:
            break
        ns = g.v / core
        dep = s * wp.dot(n, ns) - (core - ca.margin - cb.margin)
        if dep >= depth:
            break
        depth = dep
        best.distance = -dep
        best.normal = ns
        best.point_a = g.point_a + ca.margin * ns
        best.point_b = g.point_b - cb.margin * ns - s * n
        n = ns
    return best


@wp.func
def contact_convex(ca: Convex, cb: Convex, pts: wp.array(dtype=wp.vec3d)):
    """Signed distance, normal A -> B and witness points of two posed convex shapes."""
    if ca.margin > ZERO and cb.margin > ZERO:
        return sphere_sphere(ca, cb)
    if ca.margin > ZERO and cb.shape == SHAPE_BOX and cb.pt_count == 0:
        r = sphere_box(ca, cb)
        out = ContactResult()
        out.distance = r.distance
        out.normal = -r.normal
        out.point_a = r.point_b
        out.point_b = r.point_a
        return out
    if cb.margin > ZERO and ca.shape == SHAPE_BOX and ca.pt_count == 0:
        return sphere_box(cb, ca)
    scale = pair_scale(ca, cb)
    g = gjk(ca, cb, pts, scale)
    core = wp.length(g.v)
    res = ContactResult()
    if g.overlap == 0 and core > TOUCH_REL * scale:
        n = g.v / core
        res.distance = core - ca.margin - cb.margin
        res.normal = n
        res.point_a = g.point_a + ca.margin * n
        res.point_b = g.point_b - cb.margin * n
        return res
    hit, m = mpr(ca, cb, pts, scale)
    if hit != 0:
        return refine_penetration(ca, cb, pts, scale, m)
    # touching within rounding (or a flat M, e.g. two rods): keep GJK's answer
    n = cb.pos - ca.pos
    if core > ZERO:
        n = g.v
    if wp.length_sq(n) == ZERO:
        n = wp.vec3d(ONE, ZERO, ZERO)
    n = wp.normalize(n)
    res.distance = core - ca.margin - cb.margin
    res.normal = n
    res.point_a = g.point_a + ca.margin * n
    res.point_b = g.point_b - cb.margin * n
    return res


@wp.kernel
def narrow_phase_kernel(
    # model
    obj_shape_id: wp.array(dtype=wp.int32),
    obj_shape_params: wp.array(dtype=wp.vec3d),
    obj_pt_offset: wp.array(dtype=wp.int32),
    obj_pt_count: wp.array(dtype=wp.int32),
    pt_body: wp.array(dtype=wp.vec3d),
    # state in
    obj_r: wp.array(dtype=wp.vec3d),
    obj_q: wp.array(dtype=wp.quatd),
    # params
    pair_a: wp.array(dtype=wp.int32),
    pair_b: wp.array(dtype=wp.int32),
    # out
    contact_distance_out: wp.array(dtype=wp.float64),
    contact_normal_out: wp.array(dtype=wp.vec3d),
    contact_point_out: wp.array(dtype=wp.vec3d),
):
    """Per candidate pair: signed distance [m], unit normal A -> B, contact point (midpoint of the
    witness points, frame of obj_r) [m]. The witnesses are point -/+ distance/2 * normal."""
    k = wp.tid()
    ia = pair_a[k]
    ib = pair_b[k]
    origin = obj_r[ia]
    ca = make_convex(obj_shape_id[ia], obj_shape_params[ia], wp.vec3d(ZERO, ZERO, ZERO), obj_q[ia],
                     obj_pt_offset[ia], obj_pt_count[ia])
    cb = make_convex(obj_shape_id[ib], obj_shape_params[ib], obj_r[ib] - origin, obj_q[ib],
                     obj_pt_offset[ib], obj_pt_count[ib])
    c = contact_convex(ca, cb, pt_body)
    contact_distance_out[k] = c.distance
    contact_normal_out[k] = c.normal
    contact_point_out[k] = origin + HALF * (c.point_a + c.point_b)


# ---------------------------------------------------------------- time of impact
@wp.func
def turned(q: wp.quatd, w_body: wp.vec3d, tau: wp.float64):
    """Attitude after turning at the constant body rate w_body [rad/s] for tau [s]: q (x) exp(w tau / 2)."""
    rate = wp.length(w_body)
    if rate == ZERO:
        return q
    return q * wp.quat_from_axis_angle(w_body / rate, rate * tau)


@wp.kernel
def time_of_impact_kernel(
    # model
    obj_shape_id: wp.array(dtype=wp.int32),
    obj_shape_params: wp.array(dtype=wp.vec3d),
    obj_pt_offset: wp.array(dtype=wp.int32),
    obj_pt_count: wp.array(dtype=wp.int32),
    pt_body: wp.array(dtype=wp.vec3d),
    obj_bounding_radius: wp.array(dtype=wp.float64),
    # state in (at t0)
    obj_r: wp.array(dtype=wp.vec3d),
    obj_v: wp.array(dtype=wp.vec3d),
    obj_a: wp.array(dtype=wp.vec3d),
    obj_q: wp.array(dtype=wp.quatd),
    obj_omega: wp.array(dtype=wp.vec3d),
    # params
    pair_a: wp.array(dtype=wp.int32),
    pair_b: wp.array(dtype=wp.int32),
    t0: wp.float64,
    t1: wp.float64,
    tolerance: wp.float64,
    max_iters: int,
    # out
    toi_time_out: wp.array(dtype=wp.float64),
    toi_status_out: wp.array(dtype=wp.int32),
    contact_distance_out: wp.array(dtype=wp.float64),
    contact_normal_out: wp.array(dtype=wp.vec3d),
    contact_point_out: wp.array(dtype=wp.vec3d),
):
    """First time in [t0, t1] [s] the distance of each pair falls to ``tolerance`` [m].

    Motion over the interval: r(t) = r + v tau + a tau^2 / 2 (tau = t - t0, frame of obj_r),
    attitude turning at the constant body rate obj_omega [rad/s]. obj_bounding_radius bounds the distance
    of every surface point from the centre of mass [m]. Outputs: toi_time_out [s] (t1 when no hit),
    toi_status_out (TOI_*), and the last contact evaluated, at toi_time_out unless TOI_NONE (distance
    [m], normal A -> B, point in the frame of obj_r at that time [m]).
    """
    k = wp.tid()
    ia = pair_a[k]
    ib = pair_b[k]
    dr = obj_r[ib] - obj_r[ia]  # relative motion keeps the digits far from the origin
    dv = obj_v[ib] - obj_v[ia]
    da = obj_a[ib] - obj_a[ia]
    spin = wp.length(obj_omega[ia]) * obj_bounding_radius[ia] + wp.length(obj_omega[ib]) * obj_bounding_radius[ib]
    t = t0
    status = TOI_MAX_ITER
    c = ContactResult()
    for _it in range(max_iters):
        tau = t - t0
        ca = make_convex(obj_shape_id[ia], obj_shape_params[ia], wp.vec3d(ZERO, ZERO, ZERO),
                         turned(obj_q[ia], obj_omega[ia], tau), obj_pt_offset[ia], obj_pt_count[ia])
        cb = make_convex(obj_shape_id[ib], obj_shape_params[ib], dr + tau * dv + HALF * tau * tau * da,
                         turned(obj_q[ib], obj_omega[ib], tau), obj_pt_offset[ib], obj_pt_count[ib])
        c = contact_convex(ca, cb, pt_body)
        if c.distance <= tolerance:
            status = TOI_HIT
            break
        # the distance cannot fall faster than this anywhere in [t, t1]
        rate = wp.length(dv + tau * da) + wp.length(da) * (t1 - t) + spin
        t_next = t1 + ONE
        if rate > ZERO:
            t_next = t + c.distance / rate
        if t_next > t1:
            status = TOI_NONE
            break
        t = t_next
    tau = t - t0  # time of the last contact evaluated
    origin = obj_r[ia] + tau * obj_v[ia] + HALF * tau * tau * obj_a[ia]
    if status == TOI_NONE:
        t = t1
    toi_time_out[k] = t
    toi_status_out[k] = status
    contact_distance_out[k] = c.distance
    contact_normal_out[k] = c.normal
    contact_point_out[k] = origin + HALF * (c.point_a + c.point_b)
