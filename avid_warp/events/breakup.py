"""NASA Standard Breakup Model (SBM) for explosions and collisions, with exact conservation laws.

Model (Johnson, Krisko, Liou, Anz-Meador, "NASA's new breakup model of EVOLVE 4.0", Adv. Space
Res. 28(9), 2001, eqs. 2-12; Krisko, "Proper implementation of the 1998 NASA breakup model",
Orbital Debris Quarterly News 15(4), 2011):

* number of fragments larger than Lc [m]: N = 6 S Lc^-1.6 (explosion, scaling factor S);
  N = 0.1 M^0.75 Lc^-1.71 (collision), M = m_t + m_p [kg] when catastrophic, else M = m_p v^2 with v
  the impact speed in km/s. Catastrophic when the projectile's kinetic energy per target mass is
  >= 40 J/g (target = the heavier body).
* log10 area-to-mass chi = log10(A/m [m^2/kg]) at lambda = log10(Lc): above 11 cm a bimodal normal
  mixture alpha N(mu1, s1) + (1 - alpha) N(mu2, s2) (spacecraft or rocket-body tables, eqs. 6-7);
  below 8 cm one normal N(mu, s) (eq. 8, both kinds); between 8 and 11 cm the bridge
  (1 - b) D_small + b D_large with b = (Lc - 0.08) / 0.03 (a pdf mixture, linear in Lc).
* average cross-section A = 0.540424 Lc^2 (Lc < 1.67 mm) else 0.556945 Lc^2.0047077 [m^2]; m = A / (A/m).
* ejection speed: log10(dv [m/s]) ~ N(0.2 chi + 1.85, 0.4) (explosion), N(0.9 chi + 2.9, 0.4)
  (collision), isotropic directions.

Bookkeeping (the SBM conserves neither mass nor momentum; this module closes both exactly):

* each parent is a "group" with a fragmenting-mass budget (catastrophic collision or explosion: its
  mass; non-catastrophic collision: the projectile min(m_p, M), the target M - m_p of ejecta). The
  group's share of the model's count (in proportion to the budgets) is drawn with sizes on
  [lc_min, Lc_parent] (the model's cumulative law truncated at the parent's characteristic length).
* mass: running the fragments' mass smallest first, those from where it would exceed the budget
  keep their sizes (so the counts are the model's) but share what is left of the budget in
  proportion to their drawn masses, their A/m rising: A/m is the model's below ``Fragments.lc_cut``.
  The parent's remaining mass becomes one remnant: the parent's shape scaled to that mass (same
  density), its attitude, at the group's centre. Total mass = parents' mass to rounding.
* positions: non-overlapping bounding spheres, packed outward from the parent's centre of mass along
  each fragment's ejection direction (the remnant first, at the centre), then shifted so the
  group's centre of mass is the parent's. For a collision the two groups are then moved apart along
  the relative velocity (momentum-weighted, which changes neither centre of mass nor angular momentum).
* velocities: the parent's rotation is first given to the whole group as one rigid rotation whose
  angular momentum about the group's centre of mass is the parent's spin angular momentum (omega_p
  itself if the cloud had the parent's inertia; slower, as it is spread wider). Each fragment then
  adds its SBM ejection along its ray and a random tumble. The "absorbers" (the remnant if it holds
  at least half the group's mass, else the heaviest objects holding half, at least 4) take the
  recoil, so the group's momentum is its parent's exactly, and the residual angular momentum, as a
  rigid rotation about their own centre of mass (no momentum); every other fragment keeps the
  parent's motion plus its drawn ejection and tumble unchanged. A final system-wide pass on the
  absorbers removes rounding. Mass, momentum, centre of mass and angular momentum (orbital + spin,
  about any fixed point) are thus the parents'; kinetic energy is not (explosions add it).
* shapes: every fragment is a Box whose mean edge is Lc, whose mean projected area (surface / 4, Cauchy)
  is the model's A, and whose volume is m / density (clamped to the feasible range), so inertia follows.
"""

from dataclasses import dataclass
import math
import sys

import numpy as np

from ..attitude import quat_to_matrix
from ..bodies import Body, angular_momentum
from ..device import init_warp
from ..shapes import SHAPE_BOX, Box, Cone, Cylinder, Ellipsoid, Mesh, Sphere
from ..validation import positive
from .separation import SpawnSet, as_state, point_mass_tensor, seeded_rng

CATASTROPHIC_SPECIFIC_ENERGY = 40.0e3
"""Threshold of projectile kinetic energy per target mass [J/kg] (40 J/g), Johnson et al. 2001."""

LC_SMALL_MAX = 0.08
"""Upper end [m] of the small-fragment A/m distribution (eq. 8)."""

LC_LARGE_MIN = 0.11
"""Lower end [m] of the bimodal A/m distributions (eqs. 6-7)."""

DV_SIGMA = 0.4
"""Standard deviation of log10(dv [m/s]) (eqs. 11-12)."""

DEFAULT_DENSITY = 2700.0
"""Material density [kg/m^3] (aluminium) that sets the fragments' box thickness."""

KINDS = ("spacecraft", "rocket_body")

_PLACE_REL, _PLACE_ABS = 1e-6, 1e-6  # clearance added to every sum of bounding radii [-], [m]

PLACE_ALL_PAIRS_MAX = 2048
"""Break-ups of up to this many objects per parent are placed by all-pairs NumPy work (no kernel)."""

PLACE_CHUNK = 16384
"""Objects placed per kernel launch of the grid placement (progress is reported between launches)."""

PROGRESS_MIN_FRAGMENTS = 100_000
"""Break-ups of at least this many fragments report their placement on stderr by default."""

PLACE_STATS = {}
"""Work of the last grid placement: spheres, jumps (moves along a ray), visits (placed spheres tested)."""

MAX_FRAGMENTS = 1_000_000
"""Default bound on the expected fragment count of one break-up (``max_fragments``)."""


# ----------------------------------------------------------------------- the model's formulas
def explosion_count(lc, *, scale=1.0):
    """Number of explosion fragments larger than ``lc`` [m]: 6 S Lc^-1.6 (eq. 2)."""
    return 6.0 * scale * np.asarray(lc, dtype=np.float64) ** -1.6


def collision_count(lc, mass_parameter):
    """Number of collision fragments larger than ``lc`` [m]: 0.1 M^0.75 Lc^-1.71 (eq. 4), M [kg]."""
    return 0.1 * mass_parameter**0.75 * np.asarray(lc, dtype=np.float64) ** -1.71


def is_catastrophic(mass_a, mass_b, v_impact, threshold=CATASTROPHIC_SPECIFIC_ENERGY):
    """True when 0.5 m_p v^2 / m_t >= ``threshold`` [J/kg] (default 40 J/g), with target = the heavier of
    the two [kg], v [m/s] the impact speed (the one home of the criterion; ``Cascade`` uses it)."""
    m_t, m_p = max(mass_a, mass_b), min(mass_a, mass_b)
    return 0.5 * m_p * v_impact**2 / m_t >= threshold


def collision_mass_parameter(mass_a, mass_b, v_impact):
    """(M [kg], catastrophic): M = m_a + m_b if catastrophic, else m_p (v [km/s])^2 (Krisko 2011)."""
    if is_catastrophic(mass_a, mass_b, v_impact):
        return mass_a + mass_b, True
    return min(mass_a, mass_b) * (v_impact / 1000.0) ** 2, False


def area_from_lc(lc):
    """Average cross-sectional area [m^2] of a fragment of characteristic length ``lc`` [m] (eq. 9)."""
    lc = np.asarray(lc, dtype=np.float64)
    return np.where(lc < 0.00167, 0.540424 * lc**2, 0.556945 * lc**2.0047077)


def _ramp(lam, lam0, lam1, y0, y1):
    """y0 below lam0, y1 above lam1, linear between (the SBM's piecewise-linear parameters)."""
    return y0 + (y1 - y0) * np.clip((lam - lam0) / (lam1 - lam0), 0.0, 1.0)


def large_am_parameters(lam, kind):
    """(alpha, mu1, sigma1, mu2, sigma2) of the bimodal log10(A/m) law above 11 cm at lam = log10(Lc)."""
    lam = np.asarray(lam, dtype=np.float64)
    if kind == "rocket_body":  # eq. 6
        alpha = _ramp(lam, -1.4, 0.0, 1.0, 0.5)  # 1 - 0.3571 (lam + 1.4)
        mu1 = _ramp(lam, -0.5, 0.0, -0.45, -0.9)  # -0.45 - 0.9 (lam + 0.5)
        sigma1 = np.full_like(lam, 0.55)
        mu2 = np.full_like(lam, -0.9)
        sigma2 = _ramp(lam, -1.0, 0.1, 0.28, 0.1)  # 0.28 - 0.1636 (lam + 1)
    else:  # spacecraft, eq. 7
        alpha = _ramp(lam, -1.95, 0.55, 0.0, 1.0)  # 0.3 + 0.4 (lam + 1.2)
        mu1 = _ramp(lam, -1.1, 0.0, -0.6, -0.95)  # -0.6 - 0.318 (lam + 1.1)
        sigma1 = _ramp(lam, -1.3, -0.3, 0.1, 0.3)  # 0.1 + 0.2 (lam + 1.3)
        mu2 = _ramp(lam, -0.7, -0.1, -1.2, -2.0)  # -1.2 - 1.333 (lam + 0.7)
        sigma2 = _ramp(lam, -0.5, -0.3, 0.5, 0.3)  # 0.5 - (lam + 0.5)
    return alpha, mu1, sigma1, mu2, sigma2


def small_am_parameters(lam):
    """(mu, sigma) of the normal log10(A/m) law below 8 cm at lam = log10(Lc) (eq. 8)."""
    lam = np.asarray(lam, dtype=np.float64)
    mu = _ramp(lam, -1.75, -1.25, -0.3, -1.0)  # -0.3 - 1.4 (lam + 1.75)
    sigma = 0.2 + 0.1333 * np.maximum(lam + 3.5, 0.0)
    return mu, sigma


def bridge_weight(lc):
    """Weight of the large-fragment law in the 8-11 cm bridge (0 below 8 cm, 1 above 11 cm)."""
    return np.clip((np.asarray(lc, dtype=np.float64) - LC_SMALL_MAX) / (LC_LARGE_MIN - LC_SMALL_MAX), 0.0, 1.0)


def sample_log_area_to_mass(lc, kind, rng):
    """Draws of chi = log10(A/m [m^2/kg]) for fragments of sizes ``lc`` (n,) [m]; 5 numbers per fragment."""
    lam = np.log10(lc)
    n = lam.size
    u_bridge, u_mode = rng.random(n), rng.random(n)
    z = rng.standard_normal((3, n))
    alpha, mu1, s1, mu2, s2 = large_am_parameters(lam, kind)
    large = np.where(u_mode < alpha, mu1 + s1 * z[0], mu2 + s2 * z[1])
    mu, s = small_am_parameters(lam)
    return np.where(u_bridge < bridge_weight(lc), large, mu + s * z[2])


def delta_v_mean(chi, *, collision):
    """Mean of log10(dv [m/s]) given chi = log10(A/m): 0.9 chi + 2.9 (collision) or 0.2 chi + 1.85."""
    return 0.9 * chi + 2.9 if collision else 0.2 * chi + 1.85


def sample_lc(n, lc_min, lc_max, exponent, rng):
    """``n`` sizes [m] with N(>Lc) proportional to Lc^-exponent on [lc_min, lc_max] (inverse CDF)."""
    a, b = lc_min**-exponent, lc_max**-exponent
    return (a - rng.random(n) * (a - b)) ** (-1.0 / exponent)


# ----------------------------------------------------------------------- geometry of fragments
def characteristic_length(body):
    """Mean of the three orthogonal extents [m] of ``body``'s shape (the SBM's Lc of a parent)."""
    s = body.shape
    if isinstance(s, Sphere):
        return 2.0 * s.radius
    if isinstance(s, Ellipsoid):
        return 2.0 * (s.a + s.b + s.c) / 3.0
    if isinstance(s, Cylinder):
        return (4.0 * s.radius + s.length) / 3.0
    if isinstance(s, Cone):
        return (4.0 * s.radius + s.height) / 3.0
    if isinstance(s, Box):
        return (s.lx + s.ly + s.lz) / 3.0
    return 2.0 * sum(s.params) / 3.0  # mesh: half-extents of its body-frame box


def box_edges(lc, area, volume):
    """Edges (n, 3) [m], descending, of boxes with mean edge ``lc``, surface/4 = ``area`` and ``volume``.

    The edges are the roots of x^3 - s x^2 + q x - p with s = 3 Lc, q = 2 A, p = volume; three real
    non-negative roots exist for 0 <= p <= g(x-) (g's local maximum, two equal small edges), so the
    volume is clamped to [1e-9 g(x-), g(x-)]. Trigonometric solution of the depressed cubic.
    """
    s, q = 3.0 * lc, 2.0 * area
    x_lo = (s - np.sqrt(s * s - 3.0 * q)) / 3.0
    p_max = x_lo**3 - s * x_lo**2 + q * x_lo
    p = np.clip(volume, 1e-9 * p_max, p_max)
    big_p = q - s * s / 3.0  # y^3 + P y + Q = 0 with x = y + s/3
    big_q = -2.0 * s**3 / 27.0 + s * q / 3.0 - p
    amp = 2.0 * np.sqrt(-big_p / 3.0)
    arg = np.clip(3.0 * big_q / (big_p * amp), -1.0, 1.0)
    phi = np.arccos(arg) / 3.0
    k = np.arange(3)[:, None]
    roots = (amp * np.cos(phi - 2.0 * np.pi * k / 3.0) + s / 3.0).T
    return np.maximum(-np.sort(-roots, axis=1), 1e-12 * lc[:, None])


def _scaled_shape(shape, f):
    """``shape`` scaled by the factor ``f`` (a mesh becomes the box of its body-frame extents)."""
    if isinstance(shape, Sphere):
        return Sphere(shape.radius * f)
    if isinstance(shape, Ellipsoid):
        return Ellipsoid(shape.a * f, shape.b * f, shape.c * f)
    if isinstance(shape, Cylinder):
        if shape.is_rod:
            return Cylinder.rod(shape.length * f)
        if shape.is_disc:
            return Cylinder.disc(shape.radius * f)
        return Cylinder(shape.radius * f, shape.length * f)
    if isinstance(shape, Cone):
        return Cone(shape.radius * f, shape.height * f)
    if isinstance(shape, Box):
        return Box(shape.lx * f, shape.ly * f, shape.lz * f)
    if isinstance(shape, Mesh):
        return Box(*(2.0 * f * np.asarray(shape.params)))
    raise TypeError(f"unsupported parent shape {type(shape).__name__}")


def _random_unit(rng, n):
    v = rng.standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _place(centre, dirs, rho0, radii, progress=None, offset=0, total=None):
    """Positions (n, 3) along rays centre + rho dirs, rho >= rho0, with no two bounding spheres overlapping.

    Inserted in the given order: each takes the first rho >= rho0 outside every sphere placed before
    (the forbidden rho of a sphere is an interval from a ray-sphere intersection). Up to
    ``PLACE_ALL_PAIRS_MAX`` spheres by all-pairs NumPy work; above, by the hash-grid kernel (same rule,
    work near-linear in n). progress: None or callable(done, total), called as the grid placement goes
    (``offset`` spheres of the break-up were placed before these, ``total`` in all).
    """
    if len(radii) <= PLACE_ALL_PAIRS_MAX:
        out = _place_all_pairs(centre, dirs, rho0, radii)
    else:
        out = centre + _place_grid(dirs, rho0, radii, progress, offset, total)
    if progress is not None:
        progress(offset + len(radii), total if total is not None else offset + len(radii))
    return out


def _place_all_pairs(centre, dirs, rho0, radii):
    """``_place`` by all-pairs vector work, O(n^2) (the reference for the grid placement)."""
    n = len(radii)
    pos_all = np.empty((n, 3))
    rad_all = np.empty(n)
    for k in range(n):
        e, b, rho = dirs[k], radii[k], rho0[k]
        if k:
            w = pos_all[:k] - centre
            t = w @ e
            h2 = np.einsum("ij,ij->i", w, w) - t * t
            reach = (b + rad_all[:k]) * (1.0 + _PLACE_REL) + _PLACE_ABS
            hit = np.nonzero(h2 < reach * reach)[0]
            if hit.size:
                half = np.sqrt(reach[hit] ** 2 - h2[hit])
                lo, hi = t[hit] - half, t[hit] + half
                order = np.argsort(lo)
                lo = lo[order]
                cover = np.maximum.accumulate(np.maximum(hi[order], rho))  # end of the run covered so far
                if lo[0] < rho:  # rho is blocked: take the first gap after the covered run
                    gaps = np.nonzero(lo[1:] >= cover[:-1])[0]
                    rho = cover[gaps[0]] if gaps.size else cover[-1]
        pos_all[k] = centre + rho * e
        rad_all[k] = b
    return pos_all


def _place_grid(dirs, rho0, radii, progress, offset, total):
    """``_place`` about the origin by ``kernels.broadphase.place_on_rays`` on the CPU: placed spheres are
    hashed by size level (radii within a factor 2 share a grid), so each query visits a few cells."""
    from ..kernels import broadphase as kb  # lazy: Warp kernels (0.3-0.5 s)

    wp = init_warp()
    dev = wp.get_device("cpu")
    n = len(radii)
    rest = radii[1:]  # sphere 0 (the remnant, whatever its size) is tested directly by the kernel
    level = np.zeros(n, dtype=np.int32)
    level[1:] = np.floor(np.log2(rest / rest.min())).astype(np.int32)
    n_levels = int(level.max()) + 1
    rmax = np.zeros(n_levels)
    np.maximum.at(rmax, level[1:], rest)
    cell = np.where(rmax > 0.0, 2.0 * (2.0 * rmax * (1.0 + _PLACE_REL) + _PLACE_ABS), 1.0)
    table = 1 << max(10, (2 * n - 1).bit_length())
    f64 = lambda x: wp.array(np.ascontiguousarray(x, dtype=np.float64), dtype=wp.float64, device=dev)  # noqa: E731
    args = [wp.array(np.ascontiguousarray(dirs, dtype=np.float64), dtype=wp.vec3d, device=dev), f64(rho0),
            f64(radii), wp.array(level, dtype=wp.int32, device=dev), f64(cell), f64(rmax), n_levels, _PLACE_REL,
            _PLACE_ABS, table - 1]
    state = [wp.zeros(n_levels, dtype=wp.int32, device=dev), wp.full(table, -1, dtype=wp.int32, device=dev),
             wp.full(n, -1, dtype=wp.int32, device=dev), wp.zeros(n, dtype=wp.vec3d, device=dev),
             wp.zeros(2, dtype=wp.int64, device=dev)]
    for k0 in range(0, n, PLACE_CHUNK):
        k1 = min(n, k0 + PLACE_CHUNK)
        wp.launch(kb.place_on_rays, dim=1, inputs=args + [k0, k1] + state, device=dev)
        if progress is not None and k1 < n:
            progress(offset + k1, total if total is not None else n)
    jumps, visits = (int(x) for x in state[4].numpy())
    PLACE_STATS.update(spheres=n, jumps=jumps, visits=visits)
    return state[3].numpy().copy()


def _progress_reporter(progress, total):
    """None or callable(done, total) from the ``progress`` argument (None: stderr from
    ``PROGRESS_MIN_FRAGMENTS`` fragments on; True: stderr; False: silent; or a callable)."""
    if progress is None:
        progress = total >= PROGRESS_MIN_FRAGMENTS
    if callable(progress) and not isinstance(progress, bool):
        return progress
    if not isinstance(progress, (bool, np.bool_)):
        raise TypeError(f"progress must be None, True, False or a callable(done, total), got {progress!r}")
    if not progress:
        return None

    def to_stderr(done, total):
        sys.stderr.write(f"\rbreak-up: {done:,} of {total:,} fragments placed")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return to_stderr


# ----------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class Fragments(SpawnSet):
    """Objects of one break-up (``SpawnSet`` arrays, N rows) and the model's per-fragment quantities.

    lc (N,) characteristic length [m]; area (N,) average cross-section [m^2]; area_to_mass (N,)
    [m^2/kg]; delta_v (N, 3) [m/s] velocity relative to the parent's centre-of-mass velocity (ejection,
    rigid rotation and the momentum/angular-momentum corrections); parent (N,) int8 index into
    ``parent_names``; is_remnant (N,) bool (the scaled leftover of a parent, not an SBM draw);
    absorbs (N,) bool: objects that took the momentum / angular-momentum corrections (the others keep
    the parent's motion plus their SBM ejection and tumble exactly);
    lc_cut: per parent, the size [m] above which drawn fragments were dropped to respect the mass
    budget (inf if none); catastrophic: None for explosions; event_id; parent_names.
    """

    lc: np.ndarray = None
    area: np.ndarray = None
    area_to_mass: np.ndarray = None
    delta_v: np.ndarray = None
    parent: np.ndarray = None
    is_remnant: np.ndarray = None
    absorbs: np.ndarray = None
    lc_cut: tuple = ()
    catastrophic: object = None
    event_id: int = 0
    parent_names: tuple = ()
    remnant_shapes: dict = None

    def bodies(self, prefix=None):
        """One ``Body`` per row: fragments are Box shapes, remnants the parent's scaled shape."""
        out = []
        for i in range(len(self)):
            owner = self.parent_names[self.parent[i]]
            if self.is_remnant[i]:
                out.append(Body(f"{prefix or owner}_remnant", float(self.mass[i]), self.remnant_shapes[i],
                                inertia=self.inertia[i]))
            else:
                out.append(Body(f"{prefix or owner}_frag_{i}", float(self.mass[i]), Box(*self.shape_params[i])))
        return out


@dataclass
class _Group:
    """One parent's share of a break-up (host work record)."""

    body: Body
    state: object
    index: int
    budget: float
    count_mean: float
    lc_max: float
    kind: str


def _check_common(lc_min, density, tumble_rate, no_collide_s):
    lc_min = positive(lc_min, "lc_min")
    density = positive(density, "density")
    if np.shape(tumble_rate) != (2,):
        raise ValueError(f"tumble_rate must be (low, high) [rad/s], got {tumble_rate!r}")
    lo, hi = (positive(x, "tumble_rate", allow_zero=True) for x in tumble_rate)
    if not 0.0 < lo <= hi:
        raise ValueError(f"tumble_rate must be (low, high) [rad/s] with 0 < low <= high, got {tuple(tumble_rate)}")
    return lc_min, density, (lo, hi), positive(no_collide_s, "no_collide_s", allow_zero=True)


def _check_kind(kind, field):
    if kind not in KINDS:
        raise ValueError(f"{field} must be one of {KINDS}, got {kind!r}")
    return kind


def _draw_group(rng, g, lc_min, exponent, collision, tumble_rate):
    """SBM draws of one group, the mass cut and the remnant; arrays of that group's objects."""
    mean = max(g.count_mean, 0.0)
    n = int(math.floor(mean)) + int(rng.random() < mean - math.floor(mean))  # unbiased rounding
    lc_max = max(g.lc_max, lc_min)
    lc = sample_lc(n, lc_min, lc_max, exponent, rng)
    chi = sample_log_area_to_mass(lc, g.kind, rng)
    z_dv = rng.standard_normal(n)
    e = _random_unit(rng, n)
    rho0 = g.body.bounding_radius * rng.random(n) ** (1.0 / 3.0)
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    tumble = _random_unit(rng, n) * np.exp(rng.uniform(math.log(tumble_rate[0]), math.log(tumble_rate[1]), n))[:, None]
    area = area_from_lc(lc)
    mass = area / 10.0**chi
    # mass budget: running mass, smallest first; the fragments from where it first exceeds the budget
    # keep their sizes and share what is left of it (their A/m rises), so the counts stay the model's
    order = np.argsort(lc, kind="stable")
    over = order[np.cumsum(mass[order]) > g.budget]
    lc_cut = math.inf
    if over.size:
        lc_cut = float(lc[over[0]])
        under = order[: order.size - over.size]
        left = max(g.budget - math.fsum(mass[under]), 0.0)
        mass[over] *= left / math.fsum(mass[over])
        if left == 0.0:  # nothing left for them at all: drop them rather than make massless bodies
            keep = np.ones(n, dtype=bool)
            keep[over] = False
            lc, z_dv, e, rho0, q, tumble, area, mass = (x[keep] for x in (lc, z_dv, e, rho0, q, tumble, area, mass))
    # ejection speed from each fragment's final A/m (rescaled ones included), so dv | A/m is the model's
    dv = 10.0 ** (delta_v_mean(np.log10(area / mass), collision=collision) + DV_SIGMA * z_dv)
    cols = {"lc": lc, "dv": dv, "e": e, "rho0": rho0, "q": q, "tumble": tumble, "area": area, "mass": mass}
    rest = g.body.mass - math.fsum(cols["mass"])
    remnant = None
    if cols["mass"].size and abs(rest) <= 1e-9 * g.body.mass:
        cols["mass"][np.argmax(cols["mass"])] += rest  # rounding-level leftover: no remnant needed
    elif rest > 0.0:
        f = (rest / g.body.mass) ** (1.0 / 3.0)
        remnant = {"mass": rest, "shape": _scaled_shape(g.body.shape, f),
                   "inertia": g.body.inertia * (rest / g.body.mass) * f * f, "lc": characteristic_length(g.body) * f}
    return cols, remnant, lc_cut


def _group_objects(g, cols, remnant, density):
    """Stack a group's remnant (first) and fragments into object arrays (before positions/velocities)."""
    edges = box_edges(cols["lc"], cols["area"], cols["mass"] / density) if cols["lc"].size else np.zeros((0, 3))
    n = len(cols["lc"])
    out = {
        "mass": cols["mass"], "lc": cols["lc"], "area": cols["area"], "am": cols["area"] / cols["mass"],
        "e": cols["e"], "dv": cols["dv"], "rho0": cols["rho0"], "q": cols["q"], "tumble": cols["tumble"],
        "inertia": cols["mass"][:, None] * (np.sum(edges**2, 1, keepdims=True) - edges**2) / 12.0,
        "shape_id": np.full(n, SHAPE_BOX, dtype=np.int32), "shape_params": edges,
        "bounding_radius": 0.5 * np.linalg.norm(edges, axis=1), "remnant": np.zeros(n, dtype=bool),
        "shape": [None] * n,
    }
    if remnant is not None:
        area = float(area_from_lc(remnant["lc"]))
        head = {
            "mass": [remnant["mass"]], "lc": [remnant["lc"]], "area": [area], "am": [area / remnant["mass"]],
            "e": [[1.0, 0.0, 0.0]], "dv": [0.0], "rho0": [0.0], "q": [g.state.q], "tumble": [[0.0, 0.0, 0.0]],
            "inertia": [remnant["inertia"]], "shape_id": [remnant["shape"].shape_id],
            "shape_params": [remnant["shape"].params], "bounding_radius": [remnant["shape"].bounding_radius()],
            "remnant": [True], "shape": [remnant["shape"]],
        }
        out = {k: (head[k] + v if k == "shape" else np.concatenate([np.asarray(head[k], dtype=v.dtype), v]))
               for k, v in out.items()}
    return out


def _absorbers(mass, remnant):
    """Objects that take a group's momentum and angular-momentum corrections, (N,) bool.

    The remnant alone if it holds at least half the group's mass (the ejection rays start at its
    centre, so its recoil adds no angular momentum about the group's centre of mass); otherwise the
    heaviest objects holding half the mass, at least 4 of them so that their spread gives the
    correction rotation a large inertia (a small spin rate) in every direction.
    """
    heavy = np.zeros(len(mass), dtype=bool)
    total = math.fsum(mass)
    rem = np.flatnonzero(remnant)
    if rem.size and mass[rem[0]] >= 0.5 * total:
        heavy[rem[0]] = True
        return heavy
    order = np.argsort(-mass, kind="stable")
    k = int(np.searchsorted(np.cumsum(mass[order]), 0.5 * total)) + 1
    heavy[order[: max(k, 4)]] = True
    return heavy


def _spin_tensors(rot, inertia):
    return np.einsum("nij,nj,nkj->nik", rot, inertia, rot)


def _angular_momentum(mass, d, u, spin_tensors, omega):
    """Angular momentum about the origin of d [kg m^2/s]: sum m d x u + I omega (inertial axes)."""
    return angular_momentum(mass, spin_tensors, d, u, None, omega)


def _solve(tensor, rhs):
    try:
        return np.linalg.solve(tensor, rhs)
    except np.linalg.LinAlgError:  # a lone rod-like object: no inertia about its axis
        return np.linalg.lstsq(tensor, rhs, rcond=None)[0]


def _rotate_set(mass, d, spin_tensors, u, omega, sel, dh):
    """Add to the objects ``sel`` the rigid rotation about their own centre of mass that adds ``dh``."""
    dm = d[sel] - (mass[sel] @ d[sel]) / math.fsum(mass[sel])
    lam = _solve(point_mass_tensor(mass[sel], dm) + spin_tensors[sel].sum(0), dh)
    u, omega = u.copy(), omega.copy()
    u[sel] += np.cross(lam, dm)
    omega[sel] += lam
    return u, omega


def _group_velocities(g, o, d, rot):
    """Velocities relative to the parent (N, 3) and spins (N, 3), inertial axes, of one group.

    Stage 1: the parent's rotation, as one rigid rotation of the whole cloud that carries the parent's
    spin angular momentum (omega_p, corrected for the cloud being spread wider than the parent).
    Stage 2: SBM ejection along each ray and the random tumbles; the absorbers take the recoil and the
    residual angular momentum (a rigid rotation about their own centre of mass), the rest keep them exactly.
    """
    st = g.state
    rot_p = quat_to_matrix(st.q)
    h_parent = rot_p @ (g.body.inertia * st.omega)
    mass = o["mass"]
    spin_t = _spin_tensors(rot, o["inertia"])
    everyone = np.ones(len(mass), dtype=bool)
    omega = np.broadcast_to(rot_p @ st.omega, d.shape).copy()
    u = np.cross(omega, d)
    u, omega = _rotate_set(mass, d, spin_t, u, omega, everyone, h_parent - _angular_momentum(mass, d, u, spin_t, omega))
    u = u + o["dv"][:, None] * o["e"]
    omega = omega + o["tumble"]
    heavy = _absorbers(mass, o["remnant"])
    u[heavy] -= (mass @ u) / math.fsum(mass[heavy])
    dh = h_parent - _angular_momentum(mass, d, u, spin_t, omega)
    u, omega = _rotate_set(mass, d, spin_t, u, omega, heavy, dh)
    return u, omega, heavy


def _assemble(groups, drawn, density, event_id, no_collide_s, catastrophic, progress=None):
    """Place, move and spin every group's objects; returns the ``Fragments``."""
    objs = [_group_objects(g, cols, rem, density) for g, (cols, rem, _) in zip(groups, drawn)]
    total = sum(len(o["bounding_radius"]) for o in objs)
    report = _progress_reporter(progress, total)
    pos = []
    done = 0
    for g, o in zip(groups, objs):
        order = np.lexsort((np.arange(len(o["bounding_radius"])), -o["bounding_radius"]))
        order = np.concatenate([np.flatnonzero(o["remnant"]), order[~o["remnant"][order]]])
        placed = np.empty((len(order), 3))
        placed[order] = _place(np.zeros(3), o["e"][order], o["rho0"][order], o["bounding_radius"][order], report,
                               done, total)
        done += len(order)
        placed -= (o["mass"] @ placed) / math.fsum(o["mass"])  # group centre of mass = parent's
        pos.append(placed)
    shifts = [np.zeros(3) for _ in groups]
    if len(groups) == 2:
        shifts = _separate_groups(groups, objs, pos)
    kin = []
    for g, o, d, shift in zip(groups, objs, pos, shifts):
        rot = quat_to_matrix(o["q"])
        u, omega, heavy = _group_velocities(g, o, d, rot)
        kin.append((g.state.r + shift + d, g.state.v + u, omega, rot, heavy))
    mass = np.concatenate([o["mass"] for o in objs])
    r = np.concatenate([k[0] for k in kin])
    v = np.concatenate([k[1] for k in kin])
    omega = np.concatenate([k[2] for k in kin])
    rot = np.concatenate([k[3] for k in kin])
    inertia = np.concatenate([o["inertia"] for o in objs])
    absorbs = np.concatenate([k[4] for k in kin])
    r, v, omega = _close_system(groups, mass, r, v, omega, rot, inertia, absorbs)
    parent = np.concatenate([np.full(len(o["mass"]), g.index, dtype=np.int8) for g, o in zip(groups, objs)])
    v_parent = np.array([g.state.v for g in groups])[np.argsort([g.index for g in groups])]
    shapes = [s for o in objs for s in o["shape"]]
    names = [None, None]
    for g in groups:
        names[g.index] = g.body.name
    lc_cut = [math.inf, math.inf]
    for g, (_, _, cut) in zip(groups, drawn):
        lc_cut[g.index] = cut
    n = len(mass)
    return Fragments(
        mass=mass, r=r, v=v, q=np.concatenate([o["q"] for o in objs]), omega=np.einsum("nji,nj->ni", rot, omega),
        inertia=inertia, shape_id=np.concatenate([o["shape_id"] for o in objs]),
        shape_params=np.concatenate([o["shape_params"] for o in objs]),
        bounding_radius=np.concatenate([o["bounding_radius"] for o in objs]),
        group=np.full(n, int(event_id), dtype=np.int64), no_collide_s=no_collide_s,
        lc=np.concatenate([o["lc"] for o in objs]), area=np.concatenate([o["area"] for o in objs]),
        area_to_mass=np.concatenate([o["am"] for o in objs]), delta_v=v - v_parent[parent],
        parent=parent, is_remnant=np.concatenate([o["remnant"] for o in objs]), absorbs=absorbs,
        lc_cut=tuple(lc_cut[: len(groups)]), catastrophic=catastrophic, event_id=int(event_id),
        parent_names=tuple(names[: len(groups)]), remnant_shapes={i: s for i, s in enumerate(shapes) if s is not None},
    )


def _separate_groups(groups, objs, pos):
    """Shifts (2 x (3,)) moving the two groups apart along the relative velocity until no spheres overlap.

    Group b moves ahead of a by sigma along v_rel; the shifts are weighted -m_b/M and +m_a/M so the
    system's centre of mass stays, and angular momentum stays because each group's velocity relative
    to the system's centre of mass is parallel to v_rel.
    """
    ga, gb = groups
    v_rel = gb.state.v - ga.state.v
    axis = v_rel if np.linalg.norm(v_rel) > 0.0 else gb.state.r - ga.state.r
    if not np.linalg.norm(axis) > 0.0:
        axis = np.array([1.0, 0.0, 0.0])
    axis = axis / np.linalg.norm(axis)
    xa = (ga.state.r + pos[0]) @ axis
    xb = (gb.state.r + pos[1]) @ axis
    reach = 1.0 + _PLACE_REL
    front_a = np.max(xa + reach * objs[0]["bounding_radius"])
    back_b = np.min(xb - reach * objs[1]["bounding_radius"])
    sigma = max(float(front_a - back_b) + _PLACE_ABS, 0.0)
    ma, mb = ga.body.mass, gb.body.mass
    return [-sigma * mb / (ma + mb) * axis, sigma * ma / (ma + mb) * axis]


def _close_system(groups, mass, r, v, omega, rot, inertia, absorbs):
    """Remove the rounding-level residual of momentum and angular momentum, on the absorbers."""
    m_total = math.fsum(g.body.mass for g in groups)
    r_cm = sum(g.body.mass * g.state.r for g in groups) / m_total
    v_cm = sum(g.body.mass * g.state.v for g in groups) / m_total
    h_target = np.zeros(3)
    for g in groups:
        rot_p = quat_to_matrix(g.state.q)
        h_target += g.body.mass * np.cross(g.state.r - r_cm, g.state.v - v_cm) + rot_p @ (g.body.inertia * g.state.omega)
    u = v - v_cm
    u[absorbs] -= (mass @ u) / math.fsum(mass[absorbs])
    d = r - r_cm
    spin_t = _spin_tensors(rot, inertia)
    u, omega = _rotate_set(mass, d, spin_t, u, omega, absorbs, h_target - _angular_momentum(mass, d, u, spin_t, omega))
    return r, v_cm + u, omega


# ----------------------------------------------------------------------- public entry points
def explosion_fragments_expected(parent, *, lc_min=0.05, scale=1.0, lc_max=None):
    """Expected number of fragments [-] of ``breakup_explosion(parent, ...)`` with these options:
    6 S (lc_min^-1.6 - lc_max^-1.6), lc_max defaulting to the parent's characteristic length."""
    if not isinstance(parent, Body):
        raise TypeError(f"parent must be a Body, got {type(parent).__name__}")
    lc_min, scale = positive(lc_min, "lc_min"), positive(scale, "scale")
    lc_max = characteristic_length(parent) if lc_max is None else positive(lc_max, "lc_max")
    if lc_max <= lc_min:
        return 0.0
    return float(explosion_count(lc_min, scale=scale) - explosion_count(lc_max, scale=scale))


def check_fragment_count(expected, max_fragments, lc_min, what, lc_for_bound):
    """Refuse a break-up expected to make more than ``max_fragments`` fragments (ValueError naming
    lc_min, the count and the smallest lc_min [m] that fits, ``lc_for_bound``)."""
    if isinstance(max_fragments, bool) or not isinstance(max_fragments, (int, np.integer)) or max_fragments < 1:
        raise ValueError(f"max_fragments must be an integer >= 1, got {max_fragments!r}")
    if expected > max_fragments:
        raise ValueError(
            f"{what} with lc_min = {lc_min:g} m would make about {expected:.4g} fragments, more than "
            f"max_fragments = {int(max_fragments):,}: use lc_min >= {lc_for_bound:.3g} m or raise max_fragments")


def check_explosion_options(*, lc_min=0.05, kind="spacecraft", scale=1.0, density=DEFAULT_DENSITY,
                            tumble_rate=(0.01, 1.0), lc_max=None, no_collide_s=10.0, max_fragments=MAX_FRAGMENTS,
                            progress=None):
    """Check the options of ``breakup_explosion`` without a parent (the event layer's schedule-time check):
    ValueError / TypeError naming the field; unknown options are a TypeError."""
    _check_common(lc_min, density, tumble_rate, no_collide_s)
    positive(scale, "scale")
    if lc_max is not None:
        positive(lc_max, "lc_max")
    _check_kind(kind, "kind")
    check_fragment_count(0.0, max_fragments, lc_min, "", 0.0)
    _progress_reporter(progress, 0)


def check_collision_options(*, lc_min=0.05, target_kind="spacecraft", projectile_kind="spacecraft",
                            density=DEFAULT_DENSITY, tumble_rate=(0.01, 1.0), no_collide_s=10.0,
                            max_fragments=MAX_FRAGMENTS, progress=None):
    """Check the options of ``breakup_collision`` without the parents (as ``check_explosion_options``)."""
    _check_common(lc_min, density, tumble_rate, no_collide_s)
    _check_kind(target_kind, "target_kind")
    _check_kind(projectile_kind, "projectile_kind")
    check_fragment_count(0.0, max_fragments, lc_min, "", 0.0)
    _progress_reporter(progress, 0)


def breakup_explosion(parent, state, *, seed, event_id, lc_min=0.05, kind="spacecraft", scale=1.0,
                      density=DEFAULT_DENSITY, tumble_rate=(0.01, 1.0), lc_max=None, no_collide_s=10.0,
                      max_fragments=MAX_FRAGMENTS, progress=None):
    """Fragments of an explosion of ``parent`` (a ``Body``) in ``state`` (``RigidState``, dict or tuple).

    lc_min [m]: smallest fragment drawn; kind: "spacecraft" or "rocket_body" A/m tables; scale: the
    SBM's S; density [kg/m^3]: sets the fragments' box thickness; tumble_rate (low, high) [rad/s]:
    log-uniform magnitude of each fragment's random tumble (isotropic axis) on top of the parent's
    rate; lc_max [m]: largest fragment (default: the parent's characteristic length); no_collide_s [s]:
    how long the collision pipeline should ignore pairs of this event. max_fragments: a ValueError
    (naming lc_min) when the model's expected count is larger (default ``MAX_FRAGMENTS``, 1e6).
    progress: None (fragments placed reported on stderr from ``PROGRESS_MIN_FRAGMENTS`` on), True,
    False, or a callable(done, total). Same (seed, event_id) -> same fragments, bit for bit. See the
    module docstring for the bookkeeping.
    """
    if not isinstance(parent, Body):
        raise TypeError(f"parent must be a Body, got {type(parent).__name__}")
    st = as_state(state, "state")
    lc_min, density, tumble_rate, no_collide_s = _check_common(lc_min, density, tumble_rate, no_collide_s)
    scale = positive(scale, "scale")
    lc_max = characteristic_length(parent) if lc_max is None else positive(lc_max, "lc_max")
    mean = explosion_fragments_expected(parent, lc_min=lc_min, scale=scale, lc_max=lc_max)
    check_fragment_count(mean, max_fragments, lc_min, f"the explosion of {parent.name!r}",
                         (max_fragments / (6.0 * scale) + lc_max**-1.6) ** (-1.0 / 1.6))
    _progress_reporter(progress, 0)  # type check before any work
    group = _Group(parent, st, 0, parent.mass, mean, lc_max, _check_kind(kind, "kind"))
    rng = seeded_rng(seed, event_id)
    drawn = [_draw_group(rng, group, lc_min, 1.6, False, tumble_rate)]
    return _assemble([group], drawn, density, event_id, no_collide_s, None, progress)


def breakup_collision(target, target_state, projectile, projectile_state, *, seed, event_id, lc_min=0.05,
                      target_kind="spacecraft", projectile_kind="spacecraft", density=DEFAULT_DENSITY,
                      tumble_rate=(0.01, 1.0), no_collide_s=10.0, max_fragments=MAX_FRAGMENTS, progress=None):
    """Fragments of a collision between ``target`` and ``projectile`` (Bodies with their states).

    Parent index 0 = target, 1 = projectile (``Fragments.parent``); the SBM's roles (target = heavier)
    are assigned by mass. Catastrophic (>= 40 J/g): both parents fragment, M = m_t + m_p; otherwise the
    projectile fragments (budget min(m_p, M)) and the target loses M - m_p of ejecta, M = m_p v^2 [kg
    (km/s)^2]. The count 0.1 M^0.75 Lc^-1.71 is shared between the parents in proportion to their
    budgets and truncated at each parent's characteristic length. Other arguments as in
    ``breakup_explosion`` (max_fragments bounds both parents' fragments together); kinds select each
    parent's A/m table.
    """
    for name, body in (("target", target), ("projectile", projectile)):
        if not isinstance(body, Body):
            raise TypeError(f"{name} must be a Body, got {type(body).__name__}")
    st_t, st_p = as_state(target_state, "target_state"), as_state(projectile_state, "projectile_state")
    lc_min, density, tumble_rate, no_collide_s = _check_common(lc_min, density, tumble_rate, no_collide_s)
    v_impact = float(np.linalg.norm(st_p.v - st_t.v))
    m_param, catastrophic = collision_mass_parameter(target.mass, projectile.mass, v_impact)
    heavy_is_target = target.mass >= projectile.mass
    m_light = min(target.mass, projectile.mass)
    if catastrophic:
        budgets = [target.mass, projectile.mass]
    else:
        light_budget, heavy_budget = min(m_light, m_param), max(m_param - m_light, 0.0)
        budgets = [heavy_budget, light_budget] if heavy_is_target else [light_budget, heavy_budget]
    total_budget = sum(budgets)
    groups = []
    for index, (body, st, kind) in enumerate(((target, st_t, target_kind), (projectile, st_p, projectile_kind))):
        share = budgets[index] / total_budget if total_budget > 0.0 else 0.0
        lc_max = characteristic_length(body)
        mean = share * float(collision_count(lc_min, m_param) - collision_count(lc_max, m_param)) if (
            lc_max > lc_min and m_param > 0.0) else 0.0
        kind = _check_kind(kind, ("target_kind", "projectile_kind")[index])
        groups.append(_Group(body, st, index, budgets[index], mean, lc_max, kind))
    check_fragment_count(sum(g.count_mean for g in groups), max_fragments, lc_min,
                         f"the collision of {target.name!r} and {projectile.name!r}",
                         (max_fragments / (0.1 * max(m_param, 1e-300) ** 0.75)) ** (-1.0 / 1.71))
    _progress_reporter(progress, 0)
    rng = seeded_rng(seed, event_id)
    drawn = [_draw_group(rng, g, lc_min, 1.71, True, tumble_rate) for g in groups]
    return _assemble(groups, drawn, density, event_id, no_collide_s, catastrophic, progress)


__all__ = [
    "Fragments", "breakup_explosion", "breakup_collision", "is_catastrophic", "collision_mass_parameter",
    "explosion_count", "collision_count", "area_from_lc", "large_am_parameters", "small_am_parameters",
    "bridge_weight", "sample_log_area_to_mass", "delta_v_mean", "sample_lc", "characteristic_length",
    "box_edges", "CATASTROPHIC_SPECIFIC_ENERGY", "DV_SIGMA", "DEFAULT_DENSITY", "KINDS",
    "explosion_fragments_expected", "check_fragment_count", "check_explosion_options", "check_collision_options",
    "MAX_FRAGMENTS", "PROGRESS_MIN_FRAGMENTS",
]
