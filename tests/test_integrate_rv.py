"""The translation-only DOP853 of 3DOF runs (kernels/dop853_rv.py) against the generic kernel, heyoka and
Kepler's closed form.

The generic kernel's own (r, v) path is the 6DOF "split" mode with zero body rates: the same 6-component
error norm and step control, the attitude left out of the stages, the acceleration through ``loads``. So a
3DOF run and such a 6DOF run must give the same positions to round-off, the same step counts, the same
dense output and the same re-entry time. On the CPU a 3DOF run under gravity alone in ECI takes the
lockstep lanes (kernels/dop853_lanes.py, dense output included; ECF and user terms take the scalar (r, v)
path), so both 3DOF paths are compared here; a term of zero force sends the same 3DOF run to the scalar path. The kernel is compiled with multiply-adds fused across statements, so
"round-off" is ~1e-15 relative per step, grown along-track to micrometres after a few orbits.
"""

import numpy as np
import pytest
import warp as wp

from avid_warp import Body, Earth, ForceTerm, GravityModel, Simulation, Sphere
from avid_warp.bench import heyoka_ref
from avid_warp.constants import EGM2008_GM
from avid_warp.dynamics import kepler
from avid_warp.dynamics.gravity import load_coefficients
from avid_warp.dynamics.integrators import DOP853
from avid_warp.generators import leo_shell
from avid_warp.kernels import ids
from avid_warp.kernels.dynamics import TermInput, Wrench

BALL = Body("ball", 1.0, shape=Sphere(0.1))
DAY = 86400.0


def _pair(gravity, r, v, *, frame="ECI", earth=None, terms=(), min_altitude=0.0, suborbital=False):
    """A 3DOF simulation and its generic-kernel twin (6DOF, split rotation, zero rates), same objects."""
    sims = []
    for attitude in (False, True):
        sim = Simulation(frame, gravity, device="cpu", attitude=attitude, rotation="split", exact="off",
                         terms=terms, capacity=len(r), earth=earth or Earth(), min_altitude=min_altitude)
        sim.add_many(BALL, r=r, v=v, omega=(0.0, 0.0, 0.0), suborbital=suborbital)
        sims.append(sim)
    return sims


def _final(sim, span, **kwargs):
    traj = sim.run(span, **kwargs)
    return traj.position[-1], traj.velocity[-1], traj.steps


@pytest.mark.parametrize("gravity, earth, tol_m", [
    (GravityModel.zonal(6), Earth.non_rotating(), 1e-5),  # same recurrence, no Earth angle
    (GravityModel.zonal(6), None, 1e-5),  # turning Earth: the zonal field is evaluated without the turn
    (GravityModel.zonal(2), None, 1e-5),  # J2 in closed form against the recurrence
    (GravityModel.point_mass(), None, 1e-5),
    (GravityModel.harmonics(8), None, 1e-5),  # not axisymmetric: the scalar (r, v) path, rotated field
])
def test_rv_path_matches_the_generic_kernel_in_eci(gravity, earth, tol_m):
    r, v = leo_shell(30, seed=5)  # not a whole number of lane groups
    three, six = _pair(gravity, r, v, earth=earth)
    r3, v3, n3 = _final(three, 0.25 * DAY, rtol=1e-9, atol=1e-6)
    r6, v6, n6 = _final(six, 0.25 * DAY, rtol=1e-9, atol=1e-6)
    assert np.array_equal(n3, n6)  # the same accepted steps
    assert np.max(np.linalg.norm(r3 - r6, axis=1)) <= tol_m  # round-off over 3.5 orbits [m]
    assert np.max(np.linalg.norm(v3 - v6, axis=1)) <= tol_m * 1e-2
    assert np.allclose(three.population.numpy("obj_q"), [0.0, 0.0, 0.0, 1.0], rtol=0, atol=0)  # q untouched


def test_rv_path_matches_the_generic_kernel_in_ecf_and_with_a_user_term():
    @wp.func
    def radial_push(x: TermInput) -> Wrench:
        out = Wrench()
        out.force = wp.float64(1e-3) * wp.normalize(x.r)  # 1 mN outwards on 1 kg
        out.torque = wp.vec3d()
        return out

    term = ForceTerm(radial_push)
    r, v = leo_shell(8, seed=6)
    for frame, terms in (("ECF", ()), ("ECI", (term,))):
        if frame == "ECF":  # the same orbits, as ECF states (the Earth at angle 0: rotate the velocity only)
            omega = np.array([0.0, 0.0, Earth().omega])
            v_in = v - np.cross(omega, r)
        else:
            v_in = v
        three, six = _pair(GravityModel.zonal(4), r, v_in, frame=frame, terms=terms)
        r3, _, n3 = _final(three, 3.0 * 3600.0, rtol=1e-10, atol=1e-6)
        r6, _, n6 = _final(six, 3.0 * 3600.0, rtol=1e-10, atol=1e-6)
        assert np.array_equal(n3, n6), frame
        assert np.max(np.linalg.norm(r3 - r6, axis=1)) <= 1e-6, frame


def test_rv_dense_output_matches_the_generic_kernel():
    r, v = leo_shell(16, seed=7)
    width = 31  # 30 collision intervals of 60 s
    rows = {}
    for sim in _pair(GravityModel.zonal(6), r, v, earth=Earth.non_rotating()):
        dense = [wp.full((16, width), wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device="cpu")
                 for _ in range(3)]
        sim.advance_all(DOP853(rtol=1e-9, atol=1e-6), 0.0, 1800.0, dense=(60.0, *dense))
        rows[sim.attitude] = [d.numpy() for d in dense]
    # the 3DOF rows come from the lanes (fused stage sums): round-off of ~3e-13 relative after 30 min, as the
    # final states of test_rv_path_matches_the_generic_kernel_in_eci (m, m/s, m/s^2; a: 1e-9 relative)
    for a, b, tol in zip(rows[False], rows[True], (1e-5, 1e-7, 1e-8)):
        assert np.all(np.isfinite(a))
        assert np.max(np.abs(a - b)) <= tol


@wp.func
def _no_force(x: TermInput) -> Wrench:
    """Zero force and torque: the run's motion is gravity's, but the kernel takes the scalar (r, v) path."""
    return Wrench()


def _dense_run(sim, n, span, interval, **integrator):
    """Dense rows (r, v, a; NaN where never written) and the statuses of one ``advance_all`` over [0, span]."""
    width = int(round(span / interval)) + 1
    dense = [wp.full((n, width), wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device="cpu") for _ in range(3)]
    sim.advance_all(DOP853(**integrator), 0.0, span, dense=(interval, *dense))
    pop = sim.population
    return [d.numpy() for d in dense], pop.numpy("obj_status"), pop.numpy("obj_stop_time"), pop.numpy("obj_r")


def _lanes_and_scalar(r, v, *, min_altitude=0.0, suborbital=False, inactive=()):
    """The same 3DOF J2 run on the lanes (no term) and on the scalar (r, v) path (a zero-force term)."""
    sims = []
    for terms in ((), (ForceTerm(_no_force, name="none"),)):
        sim = Simulation("ECI", GravityModel.zonal(2), device="cpu", attitude=False, exact="off", terms=terms,
                         capacity=len(r), earth=Earth.non_rotating(), min_altitude=min_altitude)
        sim.add_many(BALL, r=r, v=v, suborbital=suborbital)
        if inactive:
            sim.population.deactivate(list(inactive))
        sims.append(sim)
    return sims


def test_lanes_dense_rows_are_the_scalar_paths_with_reentries_and_inactive_rows():
    # 13 objects (three lane groups and one row over); row 2 and row 9 re-enter inside the stretch (150 km up,
    # 2 % under circular speed: through 100 km within half an orbit), row 12 (the row over, 105 km up, 5 %
    # under) within its first steps; rows 5 and 10 are inactive
    r, v = leo_shell(13, seed=12)
    for row in (2, 9):
        r[row] = [0.0, 6378137.0 + 150e3, 0.0] if row == 2 else [6378137.0 + 150e3, 0.0, 0.0]
        speed = 0.98 * np.sqrt(EGM2008_GM / np.linalg.norm(r[row]))
        v[row] = [-speed, 0.0, 0.0] if row == 2 else [0.0, 0.0, speed]
    r[12] = [0.0, 0.0, 6356752.0 + 105e3]
    v[12] = [0.95 * np.sqrt(EGM2008_GM / r[12, 2]), 0.0, 0.0]
    span, interval = 3000.0, 60.0
    runs = [_dense_run(sim, 13, span, interval, rtol=1e-10, atol=1e-6)
            for sim in _lanes_and_scalar(r, v, min_altitude=100e3, suborbital=True, inactive=(5, 10))]
    (lane_rows, lane_status, lane_stop, lane_r), (rows, status, stop, r_end) = runs
    reentry = np.array([row in (2, 9, 12) for row in range(13)])
    live = np.array([row not in (5, 10) for row in range(13)])
    assert np.all(status[reentry] == ids.STATUS_REENTRY) and np.all(status[live & ~reentry] == ids.STATUS_OK)
    assert np.array_equal(lane_status[live], status[live])
    assert np.all((0.0 < stop[reentry]) & (stop[reentry] < span))
    # handed over: the scalar path's own crossing (the zero-force twin's gravity differs in the last bits)
    assert np.max(np.abs(lane_stop[reentry] - stop[reentry])) < 1e-6
    assert np.all(lane_stop[live & ~reentry] == span)
    for a, b, tol in zip(lane_rows, rows, (1e-5, 1e-7, 1e-9)):  # m, m/s, m/s^2
        assert np.all(np.isnan(a[~live])) and np.all(np.isnan(b[~live]))  # inactive rows never written
        assert np.all(np.isfinite(a[live])) and np.all(np.isfinite(b[live]))  # every node of every live row
        # round-off: the lanes fuse their stage sums (fma), the scalar path does not: ~1e-12 of r and v after
        # 50 min; a's interpolant divides position differences by h^2 (~1e4 s^2): ~1e-10 m/s^2
        assert np.max(np.abs(a[live] - b[live])) <= tol
    # the last node is the end state itself, at rest where a re-entered object stopped
    np.testing.assert_array_equal(lane_rows[0][live, -1], lane_r[live])
    np.testing.assert_array_equal(lane_rows[1][reentry, -1], np.zeros((3, 3)))


def test_lanes_dense_rows_between_nodes_follow_kepler():
    """With a point mass the lanes' dense rows are positions, velocities and accelerations of Kepler orbits
    (a = -mu r / |r|^3), to the quintic interpolant's own error."""
    r, v = leo_shell(7, seed=13)
    sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", attitude=False, exact="off", capacity=7)
    sim.add_many(BALL, r=r, v=v)
    (dr, dv, da), status, _, _ = _dense_run(sim, 7, 5400.0, 45.0, rtol=1e-12, atol=1e-6)
    assert np.all(status == ids.STATUS_OK)
    for j in range(0, dr.shape[1], 7):
        r_ref, v_ref = kepler.propagate(r, v, 45.0 * j, mu=EGM2008_GM)
        assert np.max(np.linalg.norm(dr[:, j] - r_ref, axis=1)) < 0.05  # [m]
        assert np.max(np.linalg.norm(dv[:, j] - v_ref, axis=1)) < 1e-4  # [m/s]
        a_ref = -EGM2008_GM * r_ref / np.linalg.norm(r_ref, axis=1)[:, None] ** 3
        # [m/s^2]: the interpolant's second derivative, O(h^4): ~1e-7 of |a|
        assert np.max(np.linalg.norm(da[:, j] - a_ref, axis=1)) < 5e-6


def test_lanes_leave_inactive_rows_alone_and_hand_failures_to_the_scalar_path():
    r, v = leo_shell(11, seed=10)
    three, six = _pair(GravityModel.zonal(2), r, v, earth=Earth.non_rotating())
    for sim in (three, six):
        sim.population.deactivate([5])  # inside the second lane group
    r3, _, n3 = _final(three, 3600.0, rtol=1e-9, atol=1e-6)
    r6, _, n6 = _final(six, 3600.0, rtol=1e-9, atol=1e-6)
    assert np.array_equal(three.population.numpy("obj_r")[5], r[5])  # never written
    live = np.arange(11) != 5
    assert np.array_equal(n3[live], n6[live])
    assert np.max(np.linalg.norm(r3[live] - r6[live], axis=1)) < 1e-6
    # too few steps allowed: each lane is redone by the scalar path, which reports the same failure
    ends = []
    for sim in _pair(GravityModel.zonal(2), r[:6], v[:6], earth=Earth.non_rotating()):
        sim.advance_all(DOP853(rtol=1e-9, atol=1e-6, max_steps=3), 0.0, 3600.0)
        ends.append((sim.population.numpy("obj_status"), sim.population.numpy("obj_stop_time")))
    assert np.all(ends[0][0] == ids.STATUS_MAX_STEPS) and np.array_equal(ends[0][0], ends[1][0])
    # after 3 steps of ~330 s: the step sizes carry the error estimate's round-off (~1e-8 relative)
    assert np.max(np.abs(ends[0][1] - ends[1][1])) < 1e-3


def test_lanes_step_backwards_like_the_generic_kernel():
    r, v = leo_shell(9, seed=11)
    ends = []
    sims = _pair(GravityModel.zonal(4), r, v, earth=Earth.non_rotating())
    for sim in sims:
        sim.advance_all(DOP853(rtol=1e-10, atol=1e-6), 0.0, -5400.0)  # an orbit into the past
        pop = sim.population
        ends.append((pop.numpy("obj_r"), pop.numpy("obj_stop_time"), pop.numpy("obj_steps_accepted")))
    (r3, t3, n3), (r6, t6, n6) = ends
    assert np.all(t3 == -5400.0) and np.all(t6 == -5400.0)
    assert np.array_equal(n3, n6)
    assert np.max(np.linalg.norm(r3 - r6, axis=1)) < 1e-6
    sims[0].population.obj_h.zero_()  # a fresh first step for the way back
    sims[0].advance_all(DOP853(rtol=1e-10, atol=1e-6), -5400.0, 0.0)  # and back: the start again, to mm
    assert np.max(np.linalg.norm(sims[0].population.numpy("obj_r") - r, axis=1)) < 5e-3


def test_rv_reentry_stops_at_the_generic_kernels_crossing():
    # 150 km up, 2 % under circular speed: down through 100 km within the first half orbit
    r = np.array([[6378137.0 + 150e3, 0.0, 0.0]])
    v = np.array([[0.0, 0.98 * np.sqrt(EGM2008_GM / r[0, 0]), 0.0]])
    stops = []
    for sim in _pair(GravityModel.zonal(2), r, v, min_altitude=100e3, suborbital=True):
        sim.advance_all(DOP853(rtol=1e-10, atol=1e-6), 0.0, 3000.0)
        pop = sim.population
        assert pop.numpy("obj_status")[0] == ids.STATUS_REENTRY
        stops.append((pop.numpy("obj_stop_time")[0], pop.numpy("obj_r")[0]))
    (t3, r3), (t6, r6) = stops
    assert 0.0 < t3 < 3000.0
    assert t3 == pytest.approx(t6, abs=1e-6)
    assert np.linalg.norm(r3 - r6) < 1e-3


def test_rv_point_mass_follows_kepler_over_a_day():
    r, v = leo_shell(16, seed=8)
    sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", attitude=False, exact="off", capacity=16)
    sim.add_many(BALL, r=r, v=v)
    r_end, v_end, _ = _final(sim, DAY, rtol=1e-12, atol=1e-6)
    r_ref, v_ref = kepler.propagate(r, v, DAY, mu=EGM2008_GM)
    assert np.max(np.linalg.norm(r_end - r_ref, axis=1)) < 0.05  # [m] after ~15 orbits
    assert np.max(np.linalg.norm(v_end - v_ref, axis=1)) < 1e-4  # [m/s]


@pytest.mark.parametrize("degree", [2, 6])
def test_rv_j2_within_half_a_metre_of_heyoka_after_a_day(degree):
    """The issue-14 accuracy target of the CPU benchmark: rtol 1e-9, <= 0.5 m after a day, against heyoka's
    Taylor integrator at tolerance 1e-15 with the same GM, radius and J_n."""
    hy = pytest.importorskip("heyoka")
    gravity = GravityModel.zonal(degree)
    c, _ = load_coefficients(gravity.model, degree)
    j_n = -c[:, 0] * np.sqrt(2.0 * np.arange(degree + 1) + 1.0)
    r, v = leo_shell(24, seed=9)
    sim = Simulation("ECI", gravity, device="cpu", attitude=False, capacity=24, earth=Earth.non_rotating())
    sim.add_many(BALL, r=r, v=v)
    r_end, _, _ = _final(sim, DAY, rtol=1e-9, atol=1e-6)
    ref = heyoka_ref.reference_positions(hy, heyoka_ref.zonal_system(hy, gravity.mu, gravity.radius, j_n), r, v, DAY)
    err = np.linalg.norm(r_end - ref, axis=1)
    assert np.max(err) <= 0.5
    # and at rtol 1e-12 the two integrators agree to a few mm: the same model, not just the same size
    sim2 = Simulation("ECI", gravity, device="cpu", attitude=False, capacity=24, earth=Earth.non_rotating())
    sim2.add_many(BALL, r=r, v=v)
    r_tight, _, _ = _final(sim2, DAY, rtol=1e-12, atol=1e-6)
    assert np.max(np.linalg.norm(r_tight - ref, axis=1)) < 5e-3
