"""Tumbling asymmetric bodies in every rotation mode of the simulator (issue 11, item 4).

Modes: "split" (DOP853 on the orbit, exact torque-free rotation per step), "coupled" (the quaternion
and body rates inside the DOP853 stages; chosen automatically when user force terms are present),
the exact path (point mass, ECI, no terms: Kepler + closed-form rotation), RK4 (always coupled), and
3DOF (attitude off). References: the closed-form torque-free solution (avid_warp.dynamics.torque_free, itself
checked against SciPy's DOP853 in test_torque_free.py) and two invariants that need no solver at all,
the angular-momentum vector in inertial space and the rotational kinetic energy.

Every body here is a 100 kg Box(1, 2, 3): principal inertias 108.3, 83.3, 41.7 kg m^2 (all distinct).
"""

import numpy as np
import pytest
import warp as wp
from scipy.spatial.transform import Rotation

import avid_warp
from avid_warp import Body, Box, GravityModel, Simulation
from avid_warp.dynamics import torque_free as tf
from avid_warp.kernels.dynamics import TermInput, Wrench
from avid_warp.sim import SimulationError

BOX = Body("box", 100.0, shape=Box(1.0, 2.0, 3.0))
INERTIA = BOX.inertia
R0 = np.array([7.0e6, 0.0, 0.0])
V0 = np.array([0.0, 7546.0, 0.0])
Q0 = Rotation.from_euler("zyx", [0.4, -0.7, 1.9]).as_quat()

# body rates [rad/s]: the tumble, a fast spin near the intermediate (y) axis (Dzhanibekov flips
# every 12.3 s), a fast tumble in the max-inertia family, a spin of ~8 rad/s, and the degenerate ones.
# Nearer the separatrix the closed form itself is ill-conditioned (its parameter m1 comes from a
# cancellation of the invariants: at 2e-3 rad/s off-axis, 300 composed closed-form steps and one 60 s
# step differ by 1e-8), so no integrator could be held to these tolerances there
OMEGAS = {
    "issue_tumble": [3.0, 1.0, 0.5],
    "near_intermediate": [0.05, 4.0, 0.05],
    "max_family_fast": [0.7, -1.2, 5.0],
    "fast_spin": [-6.0, 4.0, 2.5],
    "on_intermediate": [0.0, 4.0, 0.0],  # an unstable equilibrium: stays put without perturbation
    "at_rest": [0.0, 0.0, 0.0],
}
NAMES = list(OMEGAS)
W0 = np.array([OMEGAS[k] for k in NAMES])


# tolerances (relative drift of |H|-vector and energy; |dq|; |dw| [rad/s]) over the tests' 60 s, with
# 3-20x margin over what was measured: "split" applies the exact flow per step (rounding, amplified near
# the separatrix); "coupled" is DOP853 at rtol 1e-10 per step over 300-900 steps (measured 8.6e-9,
# 3.4e-7, 4.4e-7)
TOL = {"split": (1e-11, 1e-10, 1e-9), "coupled": (3e-8, 2e-6, 2e-6)}


def _tumblers(sim, q0=Q0):
    sim.add_many(BOX, r=np.tile(R0, (len(NAMES), 1)), v=np.tile(V0, (len(NAMES), 1)), q=q0, omega=W0)


def _h_inertial(q, w):
    """Angular momentum in the inertial frame [kg m^2/s] of attitudes q (..., 4) with body rates w (..., 3)."""
    return Rotation.from_quat(q.reshape(-1, 4)).apply((INERTIA * w).reshape(-1, 3)).reshape(w.shape)


def _energy(w):
    return 0.5 * np.sum(INERTIA * w * w, axis=-1)


def _qdist(a, b):
    """Distance between unit quaternions up to sign."""
    return np.minimum(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def _closed_form(times):
    """Exact (q, w) at each time for every tumbler, shapes (T, N, 4), (T, N, 3)."""
    qs, ws = [], []
    for t in times:
        q, w = tf.propagate(np.tile(Q0, (len(NAMES), 1)), W0, np.tile(INERTIA, (len(NAMES), 1)), float(t))
        qs.append(q)
        ws.append(w)
    return np.array(qs), np.array(ws)


def _assert_invariants(q, w, tol):
    """Inertial H vector and kinetic energy of every sample equal the initial ones to ``tol`` (relative)."""
    h = _h_inertial(q, w)
    tiny = np.finfo(float).tiny  # a body at rest must stay at rest exactly
    h_err = np.max(np.linalg.norm(h - h[0], axis=-1) / np.maximum(np.linalg.norm(h[0], axis=-1), tiny))
    e_err = np.max(np.abs(_energy(w) - _energy(w[0])) / np.maximum(_energy(w[0]), tiny))
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(w))
    assert h_err < tol, f"inertial angular momentum drifted by {h_err:.3e} (relative)"
    assert e_err < tol, f"rotational kinetic energy drifted by {e_err:.3e} (relative)"


def _assert_closed_form(t, q, w, q_tol, w_tol):
    """Attitudes q (T, N, 4) and rates w (T, N, 3) at times t (T,) equal the closed form to the tolerances."""
    q_ref, w_ref = _closed_form(t)
    q_err = np.max(_qdist(q, q_ref), axis=0)
    w_err = np.max(np.linalg.norm(w - w_ref, axis=-1), axis=0)
    for name, eq, ew in zip(NAMES, q_err, w_err):
        assert eq < q_tol and ew < w_tol, f"{name}: |dq| = {eq:.3e}, |dw| = {ew:.3e} rad/s against the closed form"


# ---------------------------------------------------------------- the reproduction
def test_coupled_tumbling_box_in_one_long_interval_stays_finite_and_exact():
    """Issue 11.4: one 60 s interval in "coupled" mode made the first DOP853 step 9.3 s long (a
    guess from the orbit alone, 30 rad of tumbling); the stages overflowed, the NaN error estimate
    read as zero and the step was accepted -> "state became non-finite"."""
    sim = Simulation("ECI", GravityModel.zonal(2), rotation="coupled", device="cpu")
    sim.add(BOX, r=R0, v=V0, omega=[3.0, 1.0, 0.5])
    traj = sim.run(60.0)
    q_ref, w_ref = tf.propagate([0.0, 0.0, 0.0, 1.0], [3.0, 1.0, 0.5], INERTIA, 60.0)
    assert _qdist(traj.q[-1, 0], q_ref) < 1e-6
    assert np.linalg.norm(traj.omega[-1, 0] - w_ref) < 1e-6
    # the first step is sized for the rotation, not the orbit: (almost) no rejected steps
    assert sim.population.obj_steps_rejected.numpy()[0] <= 2


def test_coupled_spin_up_after_long_steps_is_rejected_not_accepted():
    """A body whose rates jump (as after a collision impulse or a separation) keeps the step size
    of its slow phase (obj_h, ~100 s here): the first DOP853 step then overflows in the stages. An
    overflowed (NaN) error estimate must reject the step, whatever the first-step guess does."""
    sim = Simulation("ECI", GravityModel.zonal(2), rotation="coupled", device="cpu")
    sim.add(BOX, r=R0, v=V0, q=Q0)
    sim.run(600.0)
    pop = sim.population
    assert pop.obj_h.numpy()[0] > 30.0  # a step sized for the orbit
    q0 = pop.obj_q.numpy()[0].copy()
    w = pop.obj_omega.numpy()
    w[0] = [3.0, 1.0, 0.5]
    pop.obj_omega.assign(w)
    traj = sim.run(60.0)
    assert pop.obj_steps_rejected.numpy()[0] >= 3  # the long step and its first cuts
    q_ref, w_ref = tf.propagate(q0, [3.0, 1.0, 0.5], INERTIA, 60.0)
    assert _qdist(traj.q[-1, 0], q_ref) < 2e-6
    assert np.linalg.norm(traj.omega[-1, 0] - w_ref) < 2e-6


# ---------------------------------------------------------------- every rotation mode
@pytest.mark.parametrize("frame", ["ECI", "ECF"])
@pytest.mark.parametrize("rotation", ["split", "coupled"])
def test_adaptive_modes_match_closed_form_and_conserve_h_and_energy(rotation, frame):
    """DOP853 with J2 (no torque): the rotation is torque-free in inertial space in both frames."""
    sim = Simulation(frame, GravityModel.zonal(2), rotation=rotation, device="cpu")
    _tumblers(sim)
    traj = sim.run(60.0, record_every=5.0)
    q = traj.q
    if frame == "ECF":  # body -> ECI = Rz(theta(t)) (body -> ECF)
        theta = sim.earth.theta_epoch + sim.earth.omega * traj.t
        turn = Rotation.from_rotvec(np.outer(theta, [0.0, 0.0, 1.0]))
        q = np.stack([(turn[k] * Rotation.from_quat(q[k])).as_quat() for k in range(len(theta))])
    tol_he, tol_q, tol_w = TOL[rotation]
    _assert_invariants(q, traj.omega, tol_he)
    _assert_closed_form(traj.t, q, traj.omega, q_tol=tol_q, w_tol=tol_w)


def test_exact_path_matches_closed_form_at_any_interval():
    """Point mass, ECI, no terms: Kepler + closed-form rotation, one launch per output interval."""
    sim = Simulation("ECI", GravityModel.point_mass(), device="cpu")
    _tumblers(sim)
    traj = sim.run(600.0, record_every=60.0)
    assert set(traj.propagator) == {"kepler+torque_free"}
    _assert_invariants(traj.q, traj.omega, 1e-12)
    # ten composed closed-form steps against one: rounding, amplified near the separatrix (~4e-11 rel.)
    _assert_closed_form(traj.t, traj.q, traj.omega, q_tol=1e-10, w_tol=1e-9)


# ---------------------------------------------------------------- user force terms select "coupled"
@wp.func
def _along_track_push(x: TermInput) -> Wrench:
    """A small force along the velocity (user column 0 [N]), no torque."""
    out = Wrench()
    out.force = x.user[x.obj, 0] * wp.normalize(x.v)
    out.torque = wp.vec3d()
    return out


PUSH = avid_warp.ForceTerm(_along_track_push, n_user=1)


@pytest.mark.parametrize("rotation", ["auto", "split"])
def test_user_force_term_tumblers(rotation):
    """A user term (a force, no torque) selects "coupled"; forced to "split" it runs the kicked
    sub-steps (zero kicks). Either way the rotation is the torque-free one and the push acts."""
    sim = Simulation("ECI", GravityModel.zonal(2), rotation=rotation, terms=[PUSH], device="cpu")
    assert sim.rotation == ("coupled" if rotation == "auto" else "split")
    _tumblers(sim)
    sim.population.obj_user.assign(np.full((sim.population.obj_capacity, 1), 0.5))
    traj = sim.run(60.0, record_every=10.0)
    # forced "split" composes ~3,000 kicked sub-steps of the exact flow per object (measured 2e-12,
    # 1e-10, 8.5e-10)
    tol_he, tol_q, tol_w = TOL["coupled"] if rotation == "auto" else (1e-11, 1e-9, 1e-8)
    _assert_invariants(traj.q, traj.omega, tol_he)
    _assert_closed_form(traj.t, traj.q, traj.omega, q_tol=tol_q, w_tol=tol_w)
    # the push acts as in a 3DOF run of the same term, and adds ~F t / m = 0.3 m/s of speed
    ref = Simulation("ECI", GravityModel.zonal(2), terms=[PUSH], attitude=False, device="cpu")
    _tumblers(ref)
    ref.population.obj_user.assign(np.full((ref.population.obj_capacity, 1), 0.5))
    ref_traj = ref.run(60.0)
    assert np.max(np.abs(traj.position[-1] - ref_traj.position[-1])) < 1e-5
    free = Simulation("ECI", GravityModel.zonal(2), attitude=False, device="cpu")
    free.add(BOX, r=R0, v=V0)
    drift = np.linalg.norm(free.run(60.0).velocity[-1, 0]) - np.linalg.norm(V0)
    gain = np.linalg.norm(traj.velocity[-1], axis=-1) - np.linalg.norm(V0) - drift
    np.testing.assert_allclose(gain, 0.3, rtol=3e-3)


def test_term_with_non_finite_force_still_reports_non_finite_state():
    """Rejecting overflowed steps must not turn a genuinely non-finite right-hand side (a term that
    computes NaN: here its parameter, written past the API's finiteness check) into ever shorter
    steps ending in "step size underflow": the object stops at once with "non_finite", is deactivated
    and listed in sim.ends, and the other object finishes with the result it has alone (bit for bit);
    with on_failure="raise" the run stops, naming the object."""
    def build(bad, **kwargs):
        sim = Simulation("ECI", GravityModel.zonal(2), terms=[PUSH], device="cpu", **kwargs)
        sim.add(BOX, r=R0, v=V0, omega=[3.0, 1.0, 0.5], user=[0.0])
        if bad:
            sim.add(Body("bad", 100.0, shape=Box(1.0, 2.0, 3.0)), r=R0 + 100.0, v=V0, omega=[3.0, 1.0, 0.5],
                    user=[0.0])
            user = sim.population.obj_user.numpy()
            user[1, 0] = np.nan
            sim.population.obj_user.assign(user)
        return sim

    sim = build(True)
    traj = sim.run(60.0, record_every=20.0)
    assert list(sim.ends["id"]) == [1] and list(sim.ends["reason"]) == ["non_finite"]
    assert sim.ends["time"][0] == 0.0  # its very first rates are NaN: the last finite state is the start
    assert sim.population.obj_steps_rejected.numpy()[1] == 0
    assert not traj.active[-1, 1] and np.all(np.isnan(traj.position[1:, 1]))
    alone = build(False).run(60.0, record_every=20.0)
    for name in ("position", "velocity", "q", "omega"):
        np.testing.assert_array_equal(getattr(traj, name)[:, 0], getattr(alone, name)[:, 0])
    with pytest.raises(SimulationError, match=r"bad.*state became non-finite") as info:
        build(True, on_failure="raise").run(60.0)
    assert list(info.value.objects) == [1]


# ---------------------------------------------------------------- 3DOF and RK4
@pytest.mark.parametrize("gravity, rotation", [("zonal", "split"), ("zonal", "coupled"), ("point", "auto")])
def test_three_dof_freezes_attitude_and_keeps_orbital_steps(gravity, rotation):
    """attitude=False: q and omega are carried unchanged (bit for bit), the adaptive steps follow the
    orbit (a few for 60 s, not hundreds), and the orbit equals the 6DOF one; point mass: exact path."""
    model = GravityModel.zonal(2) if gravity == "zonal" else GravityModel.point_mass()
    runs = []
    for attitude in (False, True):
        sim = Simulation("ECI", model, rotation=rotation, attitude=attitude, device="cpu")
        _tumblers(sim)
        runs.append(sim.run(60.0))
    three, six = runs
    np.testing.assert_array_equal(three.omega[-1], W0)
    np.testing.assert_array_equal(three.q[-1], np.tile(Q0, (len(NAMES), 1)))
    if gravity == "point":
        assert set(three.propagator) == {"kepler"} and set(six.propagator) == {"kepler+torque_free"}
    assert np.all(three.steps <= 10)
    assert np.max(np.abs(six.position[-1] - three.position[-1])) < 1e-5


def test_rk4_tumbler_converges_at_fourth_order_to_closed_form():
    """RK4 (coupled rotation, normalised quaternion) at dt = 0.01 s over 10 s: close to the closed
    form, and halving dt cuts the error by ~16."""
    errors = []
    for dt in (0.02, 0.01):
        sim = Simulation("ECI", GravityModel.zonal(2), device="cpu")
        _tumblers(sim)
        traj = sim.run(10.0, integrator="rk4", dt=dt)
        assert set(traj.propagator) == {"rk4"}
        q_ref, w_ref = _closed_form(traj.t[-1:])
        errors.append(np.linalg.norm(traj.omega[-1] - w_ref[0], axis=-1))
        # measured: 1.7e-6 and 1.0e-7 (the 8 rad/s spin turns 0.16 and 0.08 rad per step)
        _assert_invariants(traj.q, traj.omega, 1e-5 if dt == 0.02 else 1e-6)
    tumbling = slice(0, 4)  # the others are integrated exactly (rates constant)
    ratio = errors[0][tumbling] / errors[1][tumbling]
    assert np.all(errors[1] < 2e-5), errors[1]  # measured up to 5.6e-6 rad/s
    assert np.all((ratio > 10.0) & (ratio < 25.0)), ratio


def test_kernel_attitude_helpers_match_the_host_twins(device):
    """kernels/attitude.py against avid_warp.attitude: quat_exp / qexp, quat_axis / qaxis and the body
    rate relative to a rotating frame, rate_relative (the ECF attitude equation's w - R^T Omega)."""
    from avid_warp import attitude as att
    from avid_warp.kernels import attitude as katt
    from avid_warp.kernels import torque_free as ktf

    assert ktf.quat_exp is katt.quat_exp and ktf.quat_axis is katt.quat_axis

    @wp.kernel
    def helpers(q: wp.array(dtype=wp.quatd), w: wp.array(dtype=wp.vec3d), omega_frame: wp.vec3d,
                angle: wp.array(dtype=wp.float64), rel_out: wp.array(dtype=wp.vec3d),
                exp_out: wp.array(dtype=wp.quatd), axis_out: wp.array2d(dtype=wp.quatd)):
        i = wp.tid()
        rel_out[i] = katt.rate_relative(q[i], w[i], omega_frame)
        exp_out[i] = katt.quat_exp(w[i])
        for k in range(3):
            axis_out[i, k] = katt.quat_axis(angle[i], k)

    n = 32
    rng = np.random.default_rng(5)
    q = Rotation.random(n, random_state=6).as_quat()
    w = rng.normal(size=(n, 3)) * np.logspace(-8, 0, n)[:, None]  # both branches of quat_exp
    angle = rng.uniform(-4.0, 4.0, n)
    omega_frame = np.array([1e-5, -2e-5, 7.292115e-5])
    nan4 = wp.quatd(np.nan, np.nan, np.nan, np.nan)
    rel = wp.full(n, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=device)
    exp = wp.full(n, nan4, dtype=wp.quatd, device=device)
    axis = wp.full((n, 3), nan4, dtype=wp.quatd, device=device)
    wp.launch(helpers, dim=n, inputs=[wp.array(q, dtype=wp.quatd, device=device),
                                      wp.array(w, dtype=wp.vec3d, device=device), wp.vec3d(*omega_frame),
                                      wp.array(angle, dtype=wp.float64, device=device), rel, exp, axis],
              device=device)
    np.testing.assert_allclose(rel.numpy(), att.rate_relative(q, w, omega_frame), rtol=0, atol=1e-15)
    np.testing.assert_allclose(exp.numpy(), att.qexp(w), rtol=0, atol=1e-15)
    expected = np.stack([att.qaxis(angle, k) for k in range(3)], axis=1)
    np.testing.assert_allclose(axis.numpy(), expected, rtol=0, atol=1e-15)
