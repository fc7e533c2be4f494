"""Exact torque-free rotation (avid_warp.dynamics.torque_free, kernels/torque_free.py).

References: SciPy DOP853 integration of Euler's equations + quaternion kinematics (independent),
scipy.special.ellipj / ellipk / elliprf / elliprj, the Landau-Lifshitz closed forms written out here,
and the invariants (kinetic energy, inertial angular-momentum vector).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation
from scipy.special import ellipj, ellipk, elliprf

from avid_warp.dynamics import torque_free as tf

EPS = np.finfo(float).eps
Q0 = Rotation.from_euler("zyx", [0.3, -1.1, 2.0]).as_quat()

# (inertia, omega_body): both families, permuted and odd-permuted axes, near and on the separatrix
CASES = {
    "max_family": ([1.0, 2.0, 3.0], [0.3, 0.2, 1.0]),
    "min_family": ([1.0, 2.0, 3.0], [1.0, 0.2, 0.3]),
    "max_family_permuted": ([3.0, 1.0, 2.0], [1.0, 0.3, -0.2]),
    "min_family_permuted": ([2.0, 3.0, 1.0], [0.2, 0.3, -1.0]),
    "odd_permutation": ([2.0, 1.0, 3.0], [-0.2, 0.3, 1.0]),
    "dzhanibekov": ([1.0, 2.0, 3.0], [1e-3, 1.0, 1e-3]),
    "near_separatrix": ([1.0, 4.0, 6.0], [2.0, 0.5, 1.0 + 1e-7]),
    "oblate": ([2.0, 2.0, 3.0], [0.3, -0.4, 1.0]),
    "prolate": ([1.0, 3.0, 3.0], [0.3, -0.4, 1.0]),
    "sphere": ([2.0, 2.0, 2.0], [0.3, -0.4, 1.0]),
    "spin_intermediate": ([1.0, 2.0, 3.0], [0.0, 1.3, 0.0]),
}


def _rhs(t, y, inertia):
    w, qv, qw = y[:3], y[3:6], y[6]
    dw = -np.cross(w, inertia * w) / inertia
    dqv = 0.5 * (qw * w + np.cross(qv, w))  # q (x) (w, 0)
    return np.concatenate([dw, dqv, [-0.5 * np.dot(qv, w)]])


def _dop853(q, w, inertia, t_end, **kw):
    y0 = np.concatenate([w, q])
    args = (np.asarray(inertia),)
    sol = solve_ivp(_rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-12, atol=1e-14, args=args, **kw)
    assert sol.success
    return sol


def _qdist(a, b):
    """Distance between quaternions up to sign, shape (...)."""
    return np.minimum(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def _h_inertial(q, w, inertia):
    return Rotation.from_quat(q).apply(np.asarray(inertia) * w)


# ---------------------------------------------------------------- special functions
def test_jacobi_matches_scipy_and_quarter_period_values():
    rng = np.random.default_rng(0)
    m = np.concatenate([[0.0, 0.5, 0.5 - 1e-12], rng.uniform(0.0, 0.999999, 200)])
    u = rng.uniform(-8.0, 8.0, m.size)
    sn, cn, dn = tf.jacobi_sn_cn_dn(u, 1.0 - m)
    ref = ellipj(u, m)
    assert np.max(np.abs(np.stack([sn, cn, dn]) - np.stack(ref[:3]))) < 2e-14
    # near m = 1 (where ellipj itself loses digits): the quarter period values sn(K) = 1,
    # cn(K) = 0, dn(K) = sqrt(m1), with K = R_F(0, m1, 1) from SciPy's Carlson integral
    m1 = np.array([1e-4, 1e-9, 1e-11, 1e-14, 1e-20, 1e-40])
    k = elliprf(0.0, m1, 1.0)
    sn, cn, dn = tf.jacobi_sn_cn_dn(k, m1)
    assert np.max(np.abs(sn - 1.0)) < 4 * EPS
    assert np.all(np.abs(cn) < 50 * EPS * k * np.sqrt(m1))  # |dcn/du| = sqrt(m1) at K
    np.testing.assert_allclose(dn, np.sqrt(m1), rtol=1e-13)
    # the m = 1 limit is tanh / sech
    sn, cn, dn = tf.jacobi_sn_cn_dn(np.array([0.3, 4.0]), np.zeros(2))
    np.testing.assert_allclose(sn, np.tanh([0.3, 4.0]), rtol=1e-15)
    np.testing.assert_allclose(cn, 1.0 / np.cosh([0.3, 4.0]), rtol=1e-15)


# ---------------------------------------------------------------- against DOP853
@pytest.mark.parametrize("name", sorted(CASES))
def test_matches_dop853(name):
    inertia, w0 = (np.array(v) for v in CASES[name])
    sol = _dop853(Q0, w0, inertia, 40.0, dense_output=True)
    ts = np.array([0.5, 7.3, 23.0, 40.0]) if name != "near_separatrix" else np.array([0.5, 3.0, 6.0])
    # near the separatrix DOP853's own error grows (1e-10 at t = 40 for any rtol in 1e-11..1e-13)
    tol = 2e-10 if name == "dzhanibekov" else 2e-11
    for t in ts:
        ref = sol.sol(t)
        q, w = tf.propagate(Q0, w0, inertia, t)
        assert _qdist(q, ref[3:] / np.linalg.norm(ref[3:])) < tol, t
        assert np.max(np.abs(w - ref[:3])) < tol * np.linalg.norm(w0), t
    # backwards in time
    sol = _dop853(Q0, w0, inertia, -17.0)
    q, w = tf.propagate(Q0, w0, inertia, -17.0)
    assert _qdist(q, sol.y[3:, -1]) < tol
    assert np.max(np.abs(w - sol.y[:3, -1])) < tol * np.linalg.norm(w0)


def test_exact_separatrix_matches_dop853_while_it_is_trustworthy():
    # delta = H^2 - 2T I2 = 1*(1-4)*4 + 6*(6-4)*1 = 0 exactly: the sech/tanh branch
    inertia, w0 = np.array([1.0, 4.0, 6.0]), np.array([2.0, 0.5, 1.0])
    for t in (1.0, 3.0, -2.0):
        sol = _dop853(Q0, w0, inertia, t)
        q, w = tf.propagate(Q0, w0, inertia, t)
        assert _qdist(q, sol.y[3:, -1]) < 1e-11
        assert np.max(np.abs(w - sol.y[:3, -1])) < 1e-11
    # long after, the body approaches the intermediate-axis rotation, energy and H kept exactly
    q, w = tf.propagate(Q0, w0, inertia, 1e4)
    h_body = inertia * w
    np.testing.assert_allclose(np.abs(h_body[1]), np.linalg.norm(inertia * w0), rtol=1e-14)
    np.testing.assert_allclose(_h_inertial(q, w, inertia), _h_inertial(Q0, w0, inertia), atol=1e-13)


# ---------------------------------------------------------------- invariants, group properties
LONG_CASES = ["max_family", "min_family_permuted", "dzhanibekov", "near_separatrix", "oblate", "prolate"]


@pytest.mark.parametrize("name", LONG_CASES)
def test_invariants_over_ten_thousand_periods(name):
    inertia, w0 = (np.array(v) for v in CASES[name])
    period = tf.omega_period(w0, inertia)
    t = 1e4 * period
    q, w = tf.propagate(Q0, w0, inertia, t)
    h0 = _h_inertial(Q0, w0, inertia)
    energy0 = np.dot(inertia * w0, w0)
    assert np.linalg.norm(_h_inertial(q, w, inertia) - h0) < 1e-13 * np.linalg.norm(h0)
    assert abs(np.dot(inertia * w, w) - energy0) < 1e-13 * energy0
    # after a whole number of body periods the body rates come back (phase error ~ eps * t / period)
    assert np.max(np.abs(w - w0)) < 1e4 * 4 * EPS * period * np.max(np.abs(w0)) * 20


@pytest.mark.parametrize("name", ["max_family", "min_family", "odd_permutation", "dzhanibekov", "oblate"])
def test_secular_precession_over_hundreds_of_periods(name):
    """q(N P) = q0 (x) exp(N Psi u0): one polhode period P rotates the body about H_body0 by Psi.

    Psi is checked against DOP853 over one period; the closed form must then carry it over 300
    periods (the half-period bookkeeping of the elliptic integrals), where no integrator reaches.
    """
    inertia, w0 = (np.array(v) for v in CASES[name])
    period = tf.omega_period(w0, inertia)
    u0 = inertia * w0 / np.linalg.norm(inertia * w0)
    q1, _ = tf.propagate(Q0, w0, inertia, period)
    rel = Rotation.from_quat(Q0).inv() * Rotation.from_quat(q1)  # body-frame rotation over a period
    rotvec = rel.as_rotvec()
    assert np.linalg.norm(np.cross(rotvec, u0)) < 1e-12  # about H (in body axes)
    psi = np.dot(rotvec, u0)
    sol = _dop853(Q0, w0, inertia, period)
    rel_ref = Rotation.from_quat(Q0).inv() * Rotation.from_quat(sol.y[3:, -1] / np.linalg.norm(sol.y[3:, -1]))
    assert abs(np.dot(rel_ref.as_rotvec(), u0) - psi) < 1e-10
    n_periods = 300
    qn, wn = tf.propagate(Q0, w0, inertia, n_periods * period)
    expected = (Rotation.from_quat(Q0) * Rotation.from_rotvec(n_periods * psi * u0)).as_quat()
    assert _qdist(qn, expected) < 2e-12 * n_periods * max(1.0, abs(psi))
    assert np.max(np.abs(wn - w0)) < 1e-13 * n_periods * np.linalg.norm(w0)


def _random_states(n, seed):
    rng = np.random.default_rng(seed)
    q = Rotation.random(n, random_state=seed).as_quat()
    w = rng.normal(size=(n, 3))
    inertia = rng.uniform(0.5, 3.0, size=(n, 3))
    inertia[: n // 8, 1] = inertia[: n // 8, 0]  # axisymmetric
    inertia[n // 8 : n // 6] = 1.7  # spheres
    w[n // 6 : n // 5, :2] = 0.0  # principal-axis spins
    inertia[n // 5 : n // 4] = [1.0, 4.0, 6.0]  # exactly on the separatrix (delta = 0)
    w[n // 5 : n // 4] = [2.0, 0.5, 1.0]
    return q, w, inertia


def test_composition_and_reversibility():
    q, w, inertia = _random_states(64, 1)
    rate = np.linalg.norm(w, axis=1) * np.max(inertia, axis=1) / np.min(inertia, axis=1)
    for dt1, dt2 in [(0.3, 0.45), (37.0, -12.5), (-250.0, 410.0)]:
        qa, wa = tf.propagate(q, w, inertia, dt1)
        qb, wb = tf.propagate(qa, wa, inertia, dt2)
        qc, wc = tf.propagate(q, w, inertia, dt1 + dt2)
        scale = 50 * EPS * (1.0 + rate * (abs(dt1) + abs(dt2)))
        assert np.all(_qdist(qb, qc) < scale)
        assert np.all(np.max(np.abs(wb - wc), axis=1) < scale * np.linalg.norm(w, axis=1))
        qr, wr = tf.propagate(qa, wa, inertia, -dt1)
        scale = 50 * EPS * (1.0 + rate * abs(dt1))
        assert np.all(_qdist(qr, q) < scale)
        assert np.all(np.max(np.abs(wr - w), axis=1) < scale * np.linalg.norm(w, axis=1))


def test_single_and_batched_calls_agree_and_zero_step_is_identity():
    q, w, inertia = _random_states(16, 2)
    qb, wb = tf.propagate(q, w, inertia, 3.0)
    q5, w5 = tf.propagate(q[5], w[5], inertia[5], 3.0)
    assert q5.shape == (4,) and w5.shape == (3,)
    np.testing.assert_allclose(q5, qb[5], atol=1e-15)
    np.testing.assert_allclose(w5, wb[5], atol=1e-15)
    q0, w0 = tf.propagate(q, w, inertia, 0.0)
    assert np.all(_qdist(q0, q) < 1e-14)
    np.testing.assert_allclose(w0, w, atol=1e-14)


# ---------------------------------------------------------------- Dzhanibekov flip period
def test_dzhanibekov_flip_period_closed_form_and_dop853():
    inertia, w0 = np.array([1.0, 2.0, 3.0]), np.array([1e-3, 1.0, 1e-3])
    i1, i2, i3 = inertia
    energy2 = np.dot(inertia * w0, w0)  # 2T
    h2 = np.dot(inertia * w0, inertia * w0)  # H^2 > 2T I2: circulation about the max axis
    # Landau & Lifshitz, Mechanics, sec. 37: omega_p and m for I1 < I2 < I3
    omega_p = np.sqrt((i3 - i2) * (h2 - energy2 * i1) / (i1 * i2 * i3))
    m = (i2 - i1) * (energy2 * i3 - h2) / ((i3 - i2) * (h2 - energy2 * i1))
    period = 4.0 * ellipk(m) / omega_p
    # m1 = 1 - m ~ 1e-6 here, so K from m (rounded) carries ~eps / m1 relative error
    np.testing.assert_allclose(tf.omega_period(w0, inertia), period, rtol=1e-10)
    # DOP853: the intermediate-axis rate w2 changes sign every half period (one flip)
    def w2_zero(t, y, inertia):
        return y[1]

    w2_zero.direction = -1.0
    sol = _dop853(Q0, w0, inertia, 2.2 * period, events=w2_zero)
    crossings = sol.t_events[0]
    assert len(crossings) == 2
    np.testing.assert_allclose(crossings[1] - crossings[0], period, rtol=1e-10)
    # the closed form flips on the same schedule: w2 < 0 after half a period, back after one
    _, w_half = tf.propagate(Q0, w0, inertia, 0.5 * period)
    _, w_full = tf.propagate(Q0, w0, inertia, period)
    np.testing.assert_allclose(w_half, [-w0[0], -w0[1], w0[2]], atol=1e-12)  # u + 2K: cn, sn flip
    np.testing.assert_allclose(w_full, w0, atol=1e-12)


# ---------------------------------------------------------------- Warp
def test_warp_matches_numpy(device):
    from avid_warp.device import init_warp
    from avid_warp.kernels import torque_free as ktf

    wp = init_warp()
    q, w, inertia = _random_states(96, 3)
    rate = np.linalg.norm(w, axis=1) * np.max(inertia, axis=1) / np.min(inertia, axis=1)
    for dt in (0.25, 61.0, -900.0):
        q_ref, w_ref = tf.propagate(q, w, inertia, dt)
        q_out = wp.array(np.full(q.shape, np.nan), dtype=wp.quatd, device=device)  # poisoned
        w_out = wp.array(np.full(w.shape, np.nan), dtype=wp.vec3d, device=device)
        wp.launch(
            ktf.torque_free_kernel,
            dim=len(q),
            inputs=[
                wp.array(inertia, dtype=wp.vec3d, device=device),
                wp.array(q, dtype=wp.quatd, device=device),
                wp.array(w, dtype=wp.vec3d, device=device),
                dt,
            ],
            outputs=[q_out, w_out],
            device=device,
        )
        scale = 1e-13 + 20 * EPS * rate * abs(dt)
        assert np.all(_qdist(q_out.numpy(), q_ref) < scale)
        assert np.all(np.max(np.abs(w_out.numpy() - w_ref), axis=1) < scale * np.linalg.norm(w, axis=1))
    q1, w1 = tf.propagate_device(q[7], w[7], inertia[7], 5.0, device)
    q2, w2 = tf.propagate(q[7], w[7], inertia[7], 5.0)
    assert _qdist(q1, q2) < 1e-12 and np.max(np.abs(w1 - w2)) < 1e-12


# ---------------------------------------------------------------- input checks
def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="inertia"):
        tf.propagate(Q0, [1.0, 0.0, 0.0], [1.0, -2.0, 3.0], 1.0)
    with pytest.raises(ValueError, match="q must be unit quaternions"):
        tf.propagate([0.0, 0.0, 0.0, 2.0], [1.0, 0.0, 0.0], [1.0, 2.0, 3.0], 1.0)
    with pytest.raises(ValueError, match="omega must"):
        tf.propagate(Q0, [1.0, 0.0], [1.0, 2.0, 3.0], 1.0)
    with pytest.raises(ValueError, match="dt"):
        tf.propagate(Q0, [1.0, 0.0, 0.0], [1.0, 2.0, 3.0], np.nan)
