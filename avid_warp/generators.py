"""Initial-state generators for test and benchmark populations (seeded, vectorised)."""

import numpy as np

from .constants import EGM2008_GM, WGS84_A


def leo_shell(n, *, seed=0, alt_min=300e3, alt_max=1200e3, ecc_max=0.01, mu=EGM2008_GM, r_earth=WGS84_A):
    """``n`` random LEO orbits: (r_eci, v_eci), each (n, 3) [m, m/s].

    Semi-major axes uniform in [r_earth + alt_min, r_earth + alt_max] (r_earth default: WGS84_A [m]),
    eccentricity uniform in [0, ecc_max], inclination with isotropic orbit normals, other angles uniform.
    """
    rng = np.random.default_rng(seed)
    a = rng.uniform(r_earth + alt_min, r_earth + alt_max, n)
    e = rng.uniform(0.0, ecc_max, n)
    inc = np.arccos(rng.uniform(-1.0, 1.0, n))
    raan, argp, nu = (rng.uniform(0.0, 2 * np.pi, n) for _ in range(3))
    return elements_to_cartesian(a, e, inc, raan, argp, nu, mu=mu)


def elements_to_cartesian(a, e, inc, raan, argp, nu, *, mu=EGM2008_GM):
    """Classical elements (arrays) [m, -, rad] -> (r, v) (n, 3) in the inertial frame."""
    p = a * (1.0 - e * e)
    radius = p / (1.0 + e * np.cos(nu))
    r_pf = np.stack([radius * np.cos(nu), radius * np.sin(nu), np.zeros_like(nu)], -1)
    v_pf = np.sqrt(mu / p)[:, None] * np.stack([-np.sin(nu), e + np.cos(nu), np.zeros_like(nu)], -1)
    cO, sO, ci, si, cw, sw = np.cos(raan), np.sin(raan), np.cos(inc), np.sin(inc), np.cos(argp), np.sin(argp)
    rot = np.stack([
        np.stack([cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si], -1),
        np.stack([sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si], -1),
        np.stack([sw * si, cw * si, ci], -1),
    ], -2)
    return np.einsum("nij,nj->ni", rot, r_pf), np.einsum("nij,nj->ni", rot, v_pf)
