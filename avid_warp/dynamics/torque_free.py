"""Exact torque-free rotation of a rigid body (Euler-Poinsot motion), in closed form.

Conventions: ``q`` is a unit quaternion (x, y, z, w), scalar last, mapping body vectors into an
inertial frame (v_frame = R(q) v_body); ``omega`` is the inertial angular velocity in body axes
[rad/s] (``q_body_to_frame=`` and ``omega_body=`` are the deprecated keyword spellings);
``inertia`` holds the principal moments (I1, I2, I3) [kg m^2] about the body axes, in any order.
The motion solves I dw/dt + w x (I w) = 0 and dq/dt = 0.5 q (x) (w, 0), w = omega.

Method (same in NumPy here and in Warp in ``avid_warp.kernels.torque_free``):

* principal-axis spin (at most one non-zero rate component): q(t) = q0 (x) exp(w t / 2);
* axisymmetric or spherical body (two or three equal inertias): rotation about the fixed angular
  momentum H at H / I_t followed by a body spin about the symmetry axis at (I_t - I_s) w_s / I_t;
* tri-inertial body: the body rates are the Jacobi elliptic solution (cn, sn, dn) of either family,
  circulating about the max-inertia axis (2T I_mid < H^2) or the min-inertia axis (2T I_mid > H^2),
  with the sech/tanh limit exactly on the separatrix. The attitude is built in the frame where H is
  along z: body -> H-frame = Rz(psi) A(t), with A(t) a 3-1-3-type chart mapping h_body/|H| to z about
  the extreme axis that the polhode never reaches ("pole" axis e), and psi(t) the precession angle,
  whose rate H (2T - I_e w_e^2) / (H^2 - I_e^2 w_e^2) integrates in closed form to an incomplete
  elliptic integral of the third kind: psi = H t / I_c + H (1/I_c - 1/I_e) / omega_p * [Pi - F],
  with Pi - F = (n/3) s^3 R_J(c^2, d^2, 1, 1 - n s^2) (Carlson symmetric form, DLMF 19.25.14).
  No quadrature is used. Large |dt| (many periods) is reduced by the half-period 2K and the
  quasi-periodicity of Pi; the phase error then grows only as the unavoidable eps * omega * dt.

Jacobi functions: descending (m <= 1/2) or ascending (m > 1/2) Landen transformations with a fixed
number of levels (Abramowitz & Stegun 16.12 and 16.14), taking the complementary parameter
m1 = 1 - m directly so that the near-separatrix motion keeps its digits. Carlson's R_F and R_J come
from SciPy here (``scipy.special.elliprf``, ``elliprj``) and are written out in the Warp module.

Device twin: kernels/torque_free.py; this module is its oracle. Quaternion helpers: ``avid_warp.attitude``.
"""

import numpy as np

from .._deprecated import renamed_kwargs
from ..attitude import qaxis, qconj, qexp, qmul, rotate
from ..device import init_warp, pick_device
from ..validation import as_float_array, unit_quaternions

LANDEN_LEVELS = 6
"""Landen transformations applied to reach m = 0 or m = 1 to below 1e-40 from m = 1/2 [-]."""

M1_FLOOR = 1.0e-100
"""Smallest complementary parameter m1 = 1 - m kept off the separatrix (smaller is raised to it) [-]."""


# Rotations P_k taking body axis e_k to z (and e_{k+1} to x): cyclic, so proper.
_POLE_QUAT = np.array([[-0.5, -0.5, -0.5, 0.5], [0.5, 0.5, 0.5, 0.5], [0.0, 0.0, 0.0, 1.0]])


def _align_quat(h_body, pole):
    """Body -> aligned-frame quaternion whose rotation maps h_body/|h| to z (chart about ``pole``).

    A = Rx(beta) Rz(alpha) P_pole, singular only where h is along the pole axis, which the polhode
    of the family the pole was chosen for never reaches.
    """
    idx = np.arange(len(pole))
    v1 = h_body[idx, (pole + 1) % 3]
    v2 = h_body[idx, (pole + 2) % 3]
    v3 = h_body[idx, pole]
    alpha = np.arctan2(v1, v2)
    beta = np.arctan2(np.hypot(v1, v2), v3)
    return qmul(qmul(qaxis(beta, 0), qaxis(alpha, 2)), _POLE_QUAT[pole])


# ---------------------------------------------------------------- Jacobi elliptic functions
def jacobi_sn_cn_dn(u, m1):
    """Jacobi sn, cn, dn of real ``u`` for parameter m = 1 - ``m1`` (m1 in [0, 1], arrays).

    Fixed ``LANDEN_LEVELS`` Landen steps (A&S 16.12 descending for m <= 1/2, 16.14 ascending for
    m > 1/2), then sin/cos (m = 0) or tanh/sech (m = 1) at the top: accurate to rounding over the
    whole range, including m1 -> 0, which ``scipy.special.ellipj`` loses near m1 ~ 1e-11.
    """
    u, m1 = np.broadcast_arrays(np.asarray(u, dtype=np.float64), np.asarray(m1, dtype=np.float64))
    sn, cn, dn = np.empty_like(u), np.empty_like(u), np.empty_like(u)
    asc = m1 < 0.5
    sn[~asc], cn[~asc], dn[~asc] = _jacobi_descending(u[~asc], 1.0 - m1[~asc])
    sn[asc], cn[asc], dn[asc] = _jacobi_ascending(u[asc], m1[asc])
    return sn, cn, dn


def _jacobi_descending(u, m):
    roots, v, mu = [], u.copy(), m
    for _ in range(LANDEN_LEVELS):
        kc = np.sqrt(1.0 - mu)
        r = mu / (1.0 + kc) ** 2  # sqrt(mu_next) = (1 - kc)/(1 + kc) without cancellation
        roots.append(r)
        v = v / (1.0 + r)
        mu = r * r
    sn, cn, dn = np.sin(v), np.cos(v), np.ones_like(v)
    for r in reversed(roots):
        den = 1.0 + r * sn * sn
        sn, cn, dn = (1.0 + r) * sn / den, cn * dn / den, (1.0 - r * sn * sn) / den
    return sn, cn, dn


def _jacobi_ascending(u, m1):
    roots, v, mu1 = [], u.copy(), m1
    for _ in range(LANDEN_LEVELS):
        k = np.sqrt(1.0 - mu1)
        r = mu1 / (1.0 + k) ** 2  # sqrt(mu1_next) = (1 - k)/(1 + k)
        roots.append(r)
        v = v / (1.0 + r)
        mu1 = r * r
    e = np.exp(-np.abs(v))
    sn = np.sign(v) * (1.0 - e * e) / (1.0 + e * e)
    cn = 2.0 * e / (1.0 + e * e)
    dn = cn.copy()
    for r in reversed(roots):
        d2 = dn * dn
        sn, cn, dn = (1.0 + r) * sn * cn / dn, (d2 - r) / ((1.0 - r) * dn), (d2 + r) / ((1.0 + r) * dn)
    return sn, cn, dn


# ---------------------------------------------------------------- input handling
def _inputs(q, omega, inertia, dt):
    qa = unit_quaternions(q, "q")
    single = qa.ndim == 1
    qa = np.atleast_2d(qa)
    w = as_float_array(omega, "omega")
    if w.shape[-1:] != (3,) or w.ndim > 2:
        raise ValueError(f"omega must have shape (3,) or (N, 3), got {w.shape}")
    inert = as_float_array(inertia, "inertia")
    if inert.shape[-1:] != (3,) or inert.ndim > 2:
        raise ValueError(f"inertia must have shape (3,) or (N, 3), got {inert.shape}")
    if np.any(inert <= 0.0):
        raise ValueError(f"inertia must be > 0 [kg m^2], got {inert[inert <= 0.0].ravel()[0]!r}")
    t = as_float_array(dt, "dt")
    if t.ndim > 1:
        raise ValueError(f"dt must be a scalar or shape (N,), got {t.shape}")
    single = single and w.ndim == 1 and inert.ndim == 1 and t.ndim == 0
    n = max(a.shape[0] for a in (qa, np.atleast_2d(w), np.atleast_2d(inert), np.atleast_1d(t)))
    try:
        qa = np.broadcast_to(qa, (n, 4))
        w = np.broadcast_to(w, (n, 3))
        inert = np.broadcast_to(inert, (n, 3))
        t = np.broadcast_to(t, (n,))
    except ValueError as exc:
        lengths = f"{qa.shape}, {w.shape}, {inert.shape}, {t.shape}"
        raise ValueError(f"q, omega, inertia, dt have mismatched shapes {lengths}") from exc
    return np.array(qa), np.array(w), np.array(inert), np.array(t), single


def _classify(w, inert):
    """Per object: 0 principal-axis spin, 1 axisymmetric/spherical, 2 tri-inertial."""
    spin = np.count_nonzero(w, axis=1) <= 1
    a, b, c = inert[:, 0], inert[:, 1], inert[:, 2]
    axisym = (a == b) | (b == c) | (a == c)
    return np.where(spin, 0, np.where(axisym, 1, 2))


# ---------------------------------------------------------------- public API
@renamed_kwargs(q_body_to_frame="q", omega_body="omega")
def propagate(q, omega, inertia, dt):
    """Exact torque-free rotation over ``dt`` [s] (any size or sign).

    q:       unit quaternions (x, y, z, w), body -> inertial frame, shape (4,) or (N, 4).
    omega:   inertial angular velocity in body axes [rad/s], shape (3,) or (N, 3).
    inertia: principal moments of inertia about the body axes [kg m^2], (3,) or (N, 3), any order.
    dt:      time step [s], scalar or shape (N,).
    Returns (q, omega) at t + dt with the broadcast shapes; q's sign is chosen with
    q_new . q_old >= 0.
    """
    q, w, inert, t, single = _inputs(q, omega, inertia, dt)
    kind = _classify(w, inert)
    q_out, w_out = np.empty_like(q), np.empty_like(w)
    for code, step in ((0, _spin), (1, _axisymmetric), (2, _triaxial)):
        sel = kind == code
        if np.any(sel):
            q_out[sel], w_out[sel] = step(q[sel], w[sel], inert[sel], t[sel])
    q_out /= np.linalg.norm(q_out, axis=1, keepdims=True)
    q_out *= np.where(np.sum(q_out * q, axis=1, keepdims=True) < 0.0, -1.0, 1.0)
    if single:
        return q_out[0], w_out[0]
    return q_out, w_out


@renamed_kwargs(omega_body="omega")
def omega_period(omega, inertia):
    """Period [s] of the body-frame angular velocity omega(t), shape () or (N,).

    Tri-inertial: 4 K(m) / omega_p (for the intermediate-axis "Dzhanibekov" tumble: the time
    between two flips in the same direction); axisymmetric: 2 pi / |(I_t - I_s) w_s / I_t|;
    inf for a principal-axis spin, a spherical body and exactly on the separatrix.
    """
    w = np.atleast_2d(as_float_array(omega, "omega"))
    inert = np.broadcast_to(np.atleast_2d(as_float_array(inertia, "inertia")), w.shape)
    kind = _classify(w, inert)
    out = np.full(w.shape[0], np.inf)
    sel = kind == 1
    if np.any(sel):
        _, _, lam = _axis_of_symmetry(inert[sel], w[sel])
        with np.errstate(divide="ignore"):
            out[sel] = 2.0 * np.pi / np.abs(lam)
    sel = kind == 2
    if np.any(sel):
        p = _elliptic_params(w[sel], inert[sel])
        with np.errstate(divide="ignore"):
            out[sel] = 4.0 * _complete_k(p["m1"]) / p["omega_p"]
    return out if np.ndim(omega) == 2 else out[0]


def _complete_k(m1):
    from scipy.special import elliprf

    return elliprf(0.0, m1, 1.0)


# ---------------------------------------------------------------- the three cases
def _spin(q, w, inert, t):
    return qmul(q, qexp(w * t[:, None])), w.copy()


def _axis_of_symmetry(inert, w):
    """Symmetry-axis index s, transverse and axial inertia, and the body spin rate lambda."""
    idx = np.arange(len(inert))
    s = np.where(inert[:, 1] == inert[:, 2], 0, np.where(inert[:, 0] == inert[:, 2], 1, 2))
    i_s = inert[idx, s]
    i_t = inert[idx, (s + 1) % 3]
    lam = (i_t - i_s) * w[idx, s] / i_t
    return s, i_s, lam


def _axisymmetric(q, w, inert, t):
    idx = np.arange(len(q))
    s, _, lam = _axis_of_symmetry(inert, w)
    i_t = inert[idx, (s + 1) % 3]
    h = inert * w
    # precession about the fixed H at H / I_t, then body spin about the symmetry axis e_s
    spin_angle = lam * t
    q_new = qmul(qmul(q, qexp(h * (t / i_t)[:, None])), qaxis(spin_angle, s))
    w_new = rotate(qaxis(-spin_angle, s), w)
    return q_new, w_new


def _elliptic_params(w, inert):
    """Landau parameters of the tri-inertial motion in canonical labels (1 = pole e, 2 = mid, 3 = c).

    Family: max-inertia circulation (c = argmax, e = argmin) when H^2 - 2T I_mid >= 0, else the
    min-inertia one (c = argmin, e = argmax). Every quantity is formed from sums of like-signed
    terms, so only the separatrix distance (delta) carries the unavoidable cancellation.
    """
    idx = np.arange(len(w))
    order = np.argsort(inert, axis=1, kind="stable")
    lo, mid, hi = order[:, 0], order[:, 1], order[:, 2]
    i_lo, i_mid, i_hi = inert[idx, lo], inert[idx, mid], inert[idx, hi]
    w_lo, w_hi = w[idx, lo], w[idx, hi]
    delta = i_lo * (i_lo - i_mid) * w_lo**2 + i_hi * (i_hi - i_mid) * w_hi**2  # H^2 - 2T I_mid
    upper = delta >= 0.0
    e = np.where(upper, lo, hi)
    c = np.where(upper, hi, lo)
    b = mid
    i1, i2, i3 = inert[idx, e], inert[idx, b], inert[idx, c]
    w1, w2, w3 = w[idx, e], w[idx, b], w[idx, c]
    d31, d32, d21 = i3 - i1, i3 - i2, i2 - i1
    p1 = i1 * d31 * w1**2 + i2 * d32 * w2**2  # 2T I3 - H^2
    p3 = i2 * d21 * w2**2 + i3 * d31 * w3**2  # H^2 - 2T I1
    m = np.clip(d21 * p1 / (d32 * p3), 0.0, 1.0)
    m1 = np.clip(d31 * delta / (d32 * p3), 0.0, 1.0)
    m1 = np.where(m1 > 0.0, np.maximum(m1, M1_FLOOR), 0.0)  # as the Warp code (its R_F/R_J reach)
    sigma = np.where(w3 >= 0.0, 1.0, -1.0)
    s1 = np.where(w1 >= 0.0, 1.0, -1.0)
    parity = np.where((b - e) % 3 == 1, 1.0, -1.0)
    return dict(
        e=e, b=b, c=c, i1=i1, i3=i3, w1=w1, w2=w2,
        amp1=np.sqrt(p1 / (i1 * d31)), amp2=np.sqrt(p1 / (i2 * d32)), amp3=np.sqrt(p3 / (i3 * d31)),
        omega_p=np.sqrt(d32 * p3 / (i1 * i2 * i3)), m=m, m1=m1, n=-i1 * p1 / (i3 * p3),
        sigma=sigma, s1=s1, nu=s1 * parity * sigma * np.sign(d32),
        degenerate=(p1 * d31 <= 0.0) | (p3 * d31 <= 0.0),
    )


def _pi_minus_f(s, c, d, n):
    """Pi(n; phi | m) - F(phi | m) for |phi| <= pi/2 from s = sin phi, c = cos phi, d = dn."""
    from scipy.special import elliprj

    return (n / 3.0) * s**3 * elliprj(c * c, d * d, 1.0, 1.0 - n * s * s)


def _separatrix_pi_minus_f(u, n):
    """Pi - F on the separatrix (m = 1, sn = tanh u): [n u + r atan(r tanh u)] / (1 - n), r^2 = -n."""
    r = np.sqrt(-n)
    return (n * u + r * np.arctan(r * np.tanh(u))) / (1.0 - n)


def _triaxial(q, w, inert, t):
    p = _elliptic_params(w, inert)
    degenerate = p["degenerate"]
    if np.any(degenerate):  # off-axis rates underflowed: a principal-axis spin to rounding
        q_out, w_out = _spin(q, w, inert, t)
        keep = ~degenerate
        if np.any(keep):
            q_out[keep], w_out[keep] = _triaxial(q[keep], w[keep], inert[keep], t[keep])
        return q_out, w_out
    m, m1, n = p["m"], p["m1"], p["n"]
    # initial amplitude phi0 in [-pi/2, pi/2] (s1 carries the sign of w1)
    sn0, cn0 = p["w2"] / p["amp2"], np.abs(p["w1"]) / p["amp1"]
    norm = np.hypot(sn0, cn0)
    sn0, cn0 = sn0 / norm, cn0 / norm
    dn0 = np.sqrt(m1 + m * cn0 * cn0)
    sep = m1 == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        u0 = np.where(sep, np.arcsinh(sn0 / cn0), sn0 * _elliprf(cn0**2, dn0**2))  # sinh u = sn/cn at m = 1
        j0 = np.where(sep, _separatrix_pi_minus_f(u0, n), _pi_minus_f(sn0, cn0, dn0, n))
    u = u0 + p["nu"] * p["omega_p"] * t
    sn, cn, dn, ju = np.empty_like(u), np.empty_like(u), np.empty_like(u), np.empty_like(u)
    # separatrix: sech/tanh, no period
    e = np.exp(-np.abs(u[sep]))
    sn[sep] = np.tanh(u[sep])
    cn[sep] = dn[sep] = 2.0 * e / (1.0 + e * e)
    ju[sep] = _separatrix_pi_minus_f(u[sep], n[sep])
    # periodic: reduce by the half period 2K (sn, cn change sign; Pi - F gains 2 (Pi_c - K))
    per = ~sep
    k = _complete_k(m1[per])
    jc = _pi_minus_f(1.0, 0.0, np.sqrt(m1[per]), n[per])
    half = np.floor((u[per] + k) / (2.0 * k))
    ur = u[per] - 2.0 * k * half
    s_r, c_r, d_r = jacobi_sn_cn_dn(ur, m1[per])
    flip = np.where(half % 2.0 == 0.0, 1.0, -1.0)
    sn[per], cn[per], dn[per] = flip * s_r, flip * c_r, d_r
    ju[per] = 2.0 * half * jc + _pi_minus_f(s_r, c_r, d_r, n[per])
    # body rates back in body axes
    idx = np.arange(len(w))
    w_new = np.empty_like(w)
    w_new[idx, p["e"]] = p["s1"] * p["amp1"] * cn
    w_new[idx, p["b"]] = p["amp2"] * sn
    w_new[idx, p["c"]] = p["sigma"] * p["amp3"] * dn
    # precession about H, then the attitude body -> frame
    h_norm = np.linalg.norm(inert * w, axis=1)
    psi = h_norm * t / p["i3"] + h_norm * (1.0 / p["i3"] - 1.0 / p["i1"]) * p["nu"] / p["omega_p"] * (ju - j0)
    a0 = _align_quat(inert * w, p["e"])
    a1 = _align_quat(inert * w_new, p["e"])
    q_new = qmul(qmul(qmul(q, qconj(a0)), qaxis(psi, 2)), a1)
    return q_new, w_new


def _elliprf(x, y):
    from scipy.special import elliprf

    return elliprf(x, y, 1.0)


@renamed_kwargs(q_body_to_frame="q", omega_body="omega")
def propagate_device(q, omega, inertia, dt, device=None):
    """``propagate`` run by the Warp kernel on ``device`` ("cpu", "cuda:0"; default: cuda if any).

    Takes and returns NumPy arrays as ``propagate`` does (shapes (N, 4), (N, 3), (N, 3) or single
    rows; ``dt`` a scalar [s]). The kernel is ``avid_warp.kernels.torque_free.torque_free_kernel``;
    inside other kernels use the ``torque_free_step`` @wp.func directly.
    """
    t = float(as_float_array(dt, "dt", shape=()))
    q, w, inert, _, single = _inputs(q, omega, inertia, t)
    wp = init_warp()
    dev = pick_device(device)
    from ..kernels import torque_free as ktf  # lazy: Warp kernels (0.3-0.5 s)

    n = q.shape[0]
    q_in = wp.array(q, dtype=wp.quatd, device=dev)
    w_in = wp.array(w, dtype=wp.vec3d, device=dev)
    i_in = wp.array(inert, dtype=wp.vec3d, device=dev)
    q_out = wp.empty(n, dtype=wp.quatd, device=dev)
    w_out = wp.empty(n, dtype=wp.vec3d, device=dev)
    wp.launch(ktf.torque_free_kernel, dim=n, inputs=[i_in, q_in, w_in, t], outputs=[q_out, w_out], device=dev)
    q_new, w_new = q_out.numpy(), w_out.numpy()
    if single:
        return q_new[0], w_new[0]
    return q_new, w_new
