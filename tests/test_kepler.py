"""Kepler propagation: against a tight Taylor integration (heyoka, extended precision), closed forms,
conservation laws, a round trip, the Stumpff functions against mpmath, and Warp against NumPy."""

import mpmath
import numpy as np
import pytest

from avid_warp.constants import EGM2008_GM
from avid_warp.dynamics.kepler import propagate, propagate_device, stumpff

MU = EGM2008_GM
R_P = 7.0e6  # periapsis radius of the test orbits [m]


def _taylor(r0, v0, dt, mu=MU):
    """Reference: heyoka Taylor integration of the 2-body ODE in long double, tol 1e-19."""
    hy = pytest.importorskip("heyoka")
    fp = np.longdouble
    x, y, z, vx, vy, vz = hy.make_vars("x", "y", "z", "vx", "vy", "vz")
    k = -fp(mu) * (x * x + y * y + z * z) ** -1.5
    ode = [(x, vx), (y, vy), (z, vz), (vx, k * x), (vy, k * y), (vz, k * z)]
    state = np.array(list(r0) + list(v0), dtype=fp)
    ta = hy.taylor_adaptive(ode, state, tol=fp(1e-19), fp_type=fp)
    status = ta.propagate_until(fp(dt))[0]
    assert status == hy.taylor_outcome.time_limit
    return ta.state[:3].astype(np.float64), ta.state[3:].astype(np.float64)


def _periapsis_state(ecc, incl=0.3, rp=R_P, mu=MU):
    """(r, v) at periapsis of an orbit of eccentricity ``ecc`` inclined by ``incl`` [rad]."""
    vp = np.sqrt(mu * (1.0 + ecc) / rp)
    return np.array([rp, 0.0, 0.0]), np.array([0.0, vp * np.cos(incl), vp * np.sin(incl)])


def _rel(a, b):
    return np.linalg.norm(np.asarray(a) - b, axis=-1) / np.linalg.norm(b, axis=-1)


def _period(r, v, mu=MU):
    a = 1.0 / (2.0 / np.linalg.norm(r) - np.dot(v, v) / mu)
    return 2.0 * np.pi * np.sqrt(a**3 / mu)


# (eccentricity, span): elliptic spans in periods (ending away from periapsis, where the answer's
# sensitivity to the last bits of the period is lowest), open orbits in seconds
ELLIPTIC = [(0.0, 50.37), (0.3, 50.37), (0.9, 20.37), (0.999, 10.45)]
OPEN = [(1.0, 2.0e5), (1.5, 1.0e5), (3.0, 1.0e5), (10.0, 5.0e4)]


@pytest.mark.parametrize("ecc,periods", ELLIPTIC)
def test_elliptic_matches_taylor_integration_over_many_periods(ecc, periods):
    rp, vp = _periapsis_state(ecc)
    # start off periapsis, with a radial velocity component
    r0, v0 = propagate(rp, vp, 0.07 * _period(rp, vp))
    dt = periods * _period(r0, v0)
    r_ref, v_ref = _taylor(r0, v0, dt)
    r1, v1 = propagate(r0, v0, dt)
    assert _rel(r1, r_ref) < 1e-9
    assert _rel(v1, v_ref) < 1e-9


@pytest.mark.parametrize("ecc,dt", OPEN)
def test_parabolic_and_hyperbolic_match_taylor_integration(ecc, dt):
    rp, vp = _periapsis_state(ecc)
    r0, v0 = propagate(rp, vp, -2000.0)  # inbound, before periapsis
    if ecc == 1.0:
        v0 = v0 * np.sqrt(2.0 * MU / np.linalg.norm(r0)) / np.linalg.norm(v0)  # escape speed exactly
    for span in (dt, -0.3 * dt):
        r_ref, v_ref = _taylor(r0, v0, span)
        r1, v1 = propagate(r0, v0, span)
        assert _rel(r1, r_ref) < 1e-9
        assert _rel(v1, v_ref) < 1e-9


def test_circular_orbit_is_a_rotation_at_the_mean_motion():
    r0, v0 = _periapsis_state(0.0, incl=0.9)
    n = np.sqrt(MU / R_P**3)
    dt = np.array([1.0, 1234.5, 1000.25 * 2.0 * np.pi / n, -777.0])
    r1, v1 = propagate(np.tile(r0, (4, 1)), np.tile(v0, (4, 1)), dt)
    theta = n * dt
    u, w = r0 / R_P, v0 / np.linalg.norm(v0)
    r_exact = R_P * (np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * w)
    assert np.all(_rel(r1, r_exact) < 1e-11)


def test_whole_periods_return_to_the_start():
    rp, vp = _periapsis_state(0.7)
    r0, v0 = propagate(rp, vp, 1000.0)
    r1, v1 = propagate(r0, v0, 37.0 * _period(r0, v0))
    assert _rel(r1, r0) < 1e-11
    assert _rel(v1, v0) < 1e-11


def _batch(n=300, seed=7):
    """Mixed orbits (elliptic to e = 0.999, near-parabolic, hyperbolic to e = 10), periapsis above
    the Earth, and spans that keep open orbits within ~100 periapsis radii."""
    rng = np.random.default_rng(seed)
    ecc = np.concatenate([rng.uniform(0.0, 0.999, n // 2), rng.uniform(0.999, 1.001, n // 6)])
    ecc = np.concatenate([ecc, rng.uniform(1.0, 10.0, n - ecc.size)])
    rp = rng.uniform(6.6e6, 4.2e7, n)
    incl = rng.uniform(0.0, np.pi, n)
    vp = np.sqrt(MU * (1.0 + ecc) / rp)
    r0 = np.stack([rp, np.zeros(n), np.zeros(n)], axis=1)
    v0 = np.stack([np.zeros(n), vp * np.cos(incl), vp * np.sin(incl)], axis=1)
    r0, v0 = propagate(r0, v0, rng.uniform(-1500.0, 1500.0, n))
    period = 2.0 * np.pi * np.sqrt(rp**3 / MU)  # circular period at r_p: the time scale
    dt = rng.choice([-1.0, 1.0], n) * period * np.where(ecc < 0.99, rng.uniform(0, 30, n), rng.uniform(0, 3, n))
    return r0, v0, dt


def test_energy_and_angular_momentum_are_conserved():
    r0, v0, dt = _batch()
    r1, v1 = propagate(r0, v0, dt)

    def energy(r, v):
        return 0.5 * np.sum(v * v, axis=1) - MU / np.linalg.norm(r, axis=1)

    scale = MU / np.linalg.norm(r0, axis=1)  # |energy| of a circular orbit at r0
    assert np.max(np.abs(energy(r1, v1) - energy(r0, v0)) / scale) < 1e-13
    h0, h1 = np.cross(r0, v0), np.cross(r1, v1)
    assert np.max(_rel(h1, h0)) < 1e-12


def test_forward_then_backward_returns_to_the_start():
    r0, v0, dt = _batch(seed=11)
    r1, v1 = propagate(r0, v0, dt)
    r2, v2 = propagate(r1, v1, -dt)
    # elliptic spans of up to 30 periods: the rounding of alpha, hence of the period, is
    # amplified near periapsis of e -> 1 orbits; 1e-9 is that floor with margin
    assert np.max(_rel(r2, r0)) < 1e-9
    assert np.max(_rel(v2, v0)) < 1e-9
    assert np.median(_rel(r2, r0)) < 1e-13


def test_shapes_and_zero_span():
    r0, v0 = _periapsis_state(0.2)
    r1, v1 = propagate(r0, v0, 0.0)
    assert r1.shape == (3,) and v1.shape == (3,)
    np.testing.assert_array_equal(r1, r0)
    rb, vb = propagate(np.stack([r0, r0]), np.stack([v0, v0]), [100.0, -100.0])
    assert rb.shape == (2, 3)
    rs, _ = propagate(r0, v0, 100.0)
    np.testing.assert_allclose(rb[0], rs, rtol=0, atol=0)
    # scalar dt broadcasts over the batch
    rc, _ = propagate(np.stack([r0, r0]), np.stack([v0, v0]), 100.0)
    np.testing.assert_array_equal(rc[1], rs)


@pytest.mark.parametrize("z", [0.0, 1e-12, -1e-7, 0.3, -0.5, 0.999, 1.001, -0.999, -1.001, 9.0, 39.0, -25.0, -400.0])
def test_stumpff_functions_against_mpmath(z):
    mpmath.mp.dps = 40
    zm = mpmath.mpf(z)
    if z == 0.0:
        c_ref, s_ref = mpmath.mpf(1) / 2, mpmath.mpf(1) / 6
    elif z > 0:
        x = mpmath.sqrt(zm)
        c_ref, s_ref = (1 - mpmath.cos(x)) / zm, (x - mpmath.sin(x)) / x**3
    else:
        x = mpmath.sqrt(-zm)
        c_ref, s_ref = (mpmath.cosh(x) - 1) / (-zm), (mpmath.sinh(x) - x) / x**3
    c, s = stumpff(np.array([z]))
    # relative to the terms they enter (U0 = 1 - z C, U1 = chi (1 - z S)): near z = 4 pi^2, C -> 0
    # and its own relative error is that of sin(sqrt z)
    floor = 1.0 / max(1.0, abs(z))
    assert abs(c[0] - float(c_ref)) <= 4e-16 * (abs(float(c_ref)) + floor)
    assert abs(s[0] - float(s_ref)) <= 4e-16 * (abs(float(s_ref)) + floor)


@pytest.mark.parametrize(
    "kwargs,field",
    [
        (dict(r=[np.nan, 0, 0]), "r"),
        (dict(v=[0, np.inf, 0]), "v"),
        (dict(dt=np.nan), "dt"),
        (dict(r=[0.0, 0.0, 0.0]), "r"),
        (dict(mu=0.0), "mu"),
        (dict(mu=-1.0), "mu"),
        (dict(r=[1.0, 2.0]), "r"),
        (dict(dt=[1.0, 2.0]), "dt"),
    ],
)
def test_bad_input_raises_naming_the_field(kwargs, field):
    args = dict(r=[7e6, 0.0, 0.0], v=[0.0, 7.5e3, 0.0], dt=100.0, mu=MU)
    args.update(kwargs)
    mu = args.pop("mu")
    with pytest.raises(ValueError, match=field):
        propagate(args["r"], args["v"], args["dt"], mu=mu)


def test_warp_matches_numpy(device):
    r0, v0, dt = _batch(n=96, seed=3)
    # include the exact-zero span and a far hyperbolic leg
    dt[0] = 0.0
    r_np, v_np = propagate(r0, v0, dt)
    r_wp, v_wp = propagate_device(r0, v0, dt, MU, device)
    assert np.all(np.isfinite(r_wp)) and np.all(np.isfinite(v_wp))
    assert np.max(_rel(r_wp, r_np)) < 1e-12
    assert np.max(_rel(v_wp, v_np)) < 1e-12
    r1, v1 = propagate_device(r0[5], v0[5], dt[5], MU, device)
    assert r1.shape == (3,)
    assert _rel(r1, r_np[5]) < 1e-12


def test_frame_helpers_match_numpy(device):
    """kernels/frames.py: rotate_z (ECF -> ECI by the Earth angle) and the spheroid radius
    a (1 - f sin^2 phi) of kernels.kepler.flag_surface_arcs and kernels.population.detect_reentry."""
    import warp as wp

    from avid_warp.constants import WGS84_A, WGS84_F
    from avid_warp.kernels import dynamics, frames, kepler

    assert dynamics.rotate_z is frames.rotate_z and kepler.surface_radius is frames.surface_radius

    @wp.kernel
    def helpers(theta: wp.float64, x: wp.array(dtype=wp.vec3d), rot_out: wp.array(dtype=wp.vec3d),
                radius_out: wp.array(dtype=wp.float64)):
        i = wp.tid()
        rot_out[i] = frames.rotate_z(theta, x[i])
        radius_out[i] = frames.surface_radius(x[i], wp.float64(WGS84_A), wp.float64(WGS84_F))

    rng = np.random.default_rng(3)
    x = rng.normal(size=(64, 3)) * 7.0e6
    theta = 0.7
    xs = wp.array(x, dtype=wp.vec3d, device=device)
    rot = wp.full(64, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=device)
    radius = wp.full(64, np.nan, dtype=wp.float64, device=device)
    wp.launch(helpers, dim=64, inputs=[theta, xs, rot, radius], device=device)
    c, s = np.cos(theta), np.sin(theta)
    expected = np.stack([c * x[:, 0] - s * x[:, 1], s * x[:, 0] + c * x[:, 1], x[:, 2]], -1)
    np.testing.assert_allclose(rot.numpy(), expected, rtol=1e-15, atol=1e-8)
    sin_lat = x[:, 2] / np.linalg.norm(x, axis=1)
    np.testing.assert_allclose(radius.numpy(), WGS84_A * (1.0 - WGS84_F * sin_lat**2), rtol=1e-15)
