"""Bad input refused before anything runs, states inside the Earth, exact arcs through the Earth, memory
refused with its numbers, long output intervals in pieces (progress, Ctrl-C keeps the finished part)."""

import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.collision.screen import CollisionConfig
from avid_warp.constants import WGS84_A
from avid_warp.events import EventLayer
from avid_warp.dynamics.integrators import DOP853
from avid_warp.dynamics.kepler import propagate as kepler_propagate
from avid_warp.population import Population, check_memory
from avid_warp.sim import SimulationError

from helpers import MU, elements_to_state

BALL = Body("ball", 10.0, shape=Sphere(0.5))
R_CIRC = 7000e3
V_CIRC = np.sqrt(MU / R_CIRC)


def leo_sim(device, **kwargs):
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, **kwargs)
    sim.add(BALL, r=[R_CIRC, 0, 0], v=[0, V_CIRC, 0])
    return sim


class Rows:
    """A sink keeping every row it is given, the progress calls and how it was closed."""

    def __init__(self, interrupt_at_progress=None):
        self.rows, self.progress_t, self.opened, self.closed = [], [], False, None
        self.interrupt_at_progress = interrupt_at_progress

    def open(self, sim, meta):
        self.opened = True

    def write(self, t, sample):
        self.rows.append((t, sample["position"].copy()))

    def progress(self, t, sim):
        self.progress_t.append(t)
        if len(self.progress_t) == self.interrupt_at_progress:
            raise KeyboardInterrupt

    def close(self, complete):
        self.closed = complete


# ---------------------------------------------------------------------------------------------
# API gaps


def test_api_gaps_give_named_errors(device):
    sim = leo_sim(device)
    with pytest.raises(TypeError, match="body must be an avid_warp.Body, got NoneType"):
        sim.add(None, r=[R_CIRC, 0, 0], v=[0, V_CIRC, 0])
    with pytest.raises(TypeError, match="bodies must hold avid_warp.Body"):
        sim.add_many([BALL, "ball"], r=[[R_CIRC, 0, 0], [0, R_CIRC, 0]], v=[[0, V_CIRC, 0], [-V_CIRC, 0, 0]])
    with pytest.raises(ValueError, match="capacity must be an integer >= 1, got -5"):
        Simulation(device=device, capacity=-5)
    with pytest.raises(TypeError, match="capacity"):
        Simulation(device=device, capacity=2.5)
    with pytest.raises(ValueError, match="rtol cannot be combined with an integrator instance"):
        sim.run(60.0, integrator=DOP853(rtol=1e-9), rtol=1e-6)
    with pytest.raises(ValueError, match="rtol and atol apply to 'dop853' and 'rosenbrock' only"):
        sim.run(60.0, integrator="rk4", dt=10.0, rtol=1e-6)
    with pytest.raises(ValueError, match=r"interval must be in \[0.001, 86400\] s, got 1e-12"):
        CollisionConfig(interval=1e-12)


def test_duplicate_names_are_refused(device):
    sim = leo_sim(device)  # "ball"
    with pytest.raises(ValueError, match="'ball' is already used by object 0"):
        sim.add(BALL, r=[0, R_CIRC, 0], v=[-V_CIRC, 0, 0])
    r = np.array([[R_CIRC * np.cos(a), R_CIRC * np.sin(a), 0] for a in np.linspace(0.1, 1.0, 10)])
    v = np.cross([0, 0, V_CIRC / R_CIRC], r)
    sim.add_many(BALL, r=r, v=v, name="deb")  # deb_0 .. deb_9
    with pytest.raises(ValueError, match="'deb' is already the prefix of objects 1..10"):
        sim.add_many(BALL, r=r, v=v, name="deb")
    with pytest.raises(ValueError, match="'deb_3' is already used by object 4"):
        sim.add(Body("deb_3", 1.0, shape=Sphere(0.1)), r=[0, 0, R_CIRC], v=[V_CIRC, 0, 0])
    sim.add(Body("deb_10", 1.0, shape=Sphere(0.1)), r=[0, 0, R_CIRC], v=[V_CIRC, 0, 0])  # not in the block
    assert sim.population.name(11) == "deb_10" and sim.population.index_of("deb_3") == 4


# ---------------------------------------------------------------------------------------------
# states inside the Earth


def test_positions_inside_the_earth_are_refused_naming_the_row(device):
    sim = leo_sim(device)
    with pytest.raises(ValueError, match=r"'ball_1' \(row 1\) is at a geodetic altitude of -5.378\d*e\+06 m"):
        sim.add_many(BALL, r=[[R_CIRC, 0, 0], [1e6, 0, 0]], v=[[0, V_CIRC, 0], [0, V_CIRC, 0]], name="ball")
    sim.min_altitude = None  # the explicit opt-out takes the same state
    sim.add(Body("core", 1.0, shape=Sphere(0.1)), r=[1e6, 0, 0], v=[0, 0, 0])


def _message_altitude(message):
    return float(re.search(r"altitude of (-?[\d.e+]+) m", message).group(1))


def test_an_orbit_that_meets_the_earth_needs_the_suborbital_opt_in(device):
    # equatorial orbit: its periapsis lies on the equator, where the geodetic altitude is r_p - a exactly
    r_p, r_a = WGS84_A - 108e3, 7000e3
    r, v = elements_to_state(0.5 * (r_p + r_a), (r_a - r_p) / (r_a + r_p), 0.0, 0.0, 0.0, np.pi, mu=MU)
    sim = leo_sim(device)
    with pytest.raises(ValueError, match="periapsis") as info:
        sim.add(Body("missile", 100.0, shape=Sphere(0.5)), r=r, v=v)
    assert _message_altitude(str(info.value)) == pytest.approx(-108e3, abs=1e-3)
    sim.add(Body("missile", 100.0, shape=Sphere(0.5)), r=r, v=v, suborbital=True)
    # an escape path leaving the Earth is fine even though its (past) periapsis is below the surface;
    # the same path coming in is not
    r_out = np.array([7000e3, 0.0, 0.0])
    v_out = np.array([12e3, 300.0, 0.0])
    sim.add(Body("leaving", 1.0, shape=Sphere(0.1)), r=r_out, v=v_out)
    with pytest.raises(ValueError, match="periapsis"):
        sim.add(Body("arriving", 1.0, shape=Sphere(0.1)), r=r_out, v=-v_out)


def test_exact_arc_through_the_earth_reenters_at_its_crossing_not_bounced(device):
    def falling(events=None):
        sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, events=events)
        sim.add(BALL, r=[R_CIRC, 0, 0], v=[0, V_CIRC, 0])
        # near its apoapsis: the first minute stays high, the fall (periapsis ~ 1900 km) comes later
        sim.add(Body("faller", 1.0, shape=Sphere(0.1)), r=[0, R_CIRC, 0], v=[-3e3, 0, 0], suborbital=True)
        return sim

    r0, v0 = np.array([0.0, R_CIRC, 0.0]), np.array([-3e3, 0.0, 0.0])
    for events, altitude in ((None, 0.0), (EventLayer(reentry_altitude=100e3), 100e3)):
        # the equatorial crossing of the two-body arc (host twin + a scalar root find)
        height = lambda t: np.linalg.norm(kepler_propagate(r0, v0, t, mu=MU)[0]) - WGS84_A - altitude  # noqa: E731
        t_ref = brentq(height, 60.0, 3000.0, xtol=1e-9)
        sim = falling(events)
        assert sim.run(60.0).active[-1, 1]  # the arc of this interval is above: still there
        traj = sim.run(2940.0, record_every=980.0)
        assert traj.propagator[0].startswith("kepler")
        assert [event.kind for event, _ in sim.events.applied] == ["reentry"]
        assert list(sim.ends["id"]) == [1] and list(sim.ends["reason"]) == ["reentry"]
        assert abs(sim.ends["time"][0] - t_ref) < 1e-6
        assert not traj.active[-1, 1] and np.all(np.isnan(traj.position[-1, 1])) and traj.active[-1, 0]
        np.testing.assert_allclose(np.linalg.norm(traj.position[:, 0], axis=1), R_CIRC, rtol=1e-12)


def j2_crossing_time(r0, v0, altitude):
    """When the J2 orbit from (r0, v0) first goes below ``altitude`` over the spheroid a (1 - f sin^2 phi)
    (scipy's DOP853 with an event: independent of the package)."""
    j2, radius, f = 1.082626173852223e-03, 6378136.3, 1 / 298.257223563

    def rhs(_t, y):
        r = y[:3]
        rn = np.linalg.norm(r)
        k = -1.5 * j2 * MU * radius**2 / rn**5
        zz = 5 * r[2] ** 2 / rn**2
        acc = -MU * r / rn**3 + k * np.array([r[0] * (1 - zz), r[1] * (1 - zz), r[2] * (3 - zz)])
        return np.concatenate([y[3:], acc])

    def below(_t, y):
        s = y[2] / np.linalg.norm(y[:3])
        return np.linalg.norm(y[:3]) - WGS84_A * (1 - f * s * s) - altitude

    below.terminal, below.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 5000.0), np.concatenate([r0, v0]), method="DOP853", rtol=1e-12, atol=1e-6,
                    events=below)
    return sol.t_events[0][0]


def test_numerical_path_stops_a_body_at_the_ground_between_output_times(device):
    r0, v0 = np.array([0.0, R_CIRC, 0.0]), np.array([-3e3, 0.0, 0.0])
    alone = Simulation("ECI", GravityModel.zonal(2), device=device, attitude=False)
    alone.add(BALL, r=[R_CIRC, 0, 0], v=[0, V_CIRC, 0])
    reference = alone.run(1200.0, record_every=100.0)
    for events, altitude in ((None, 0.0), (EventLayer(reentry_altitude=100e3), 100e3)):
        t_ref = j2_crossing_time(r0, v0, altitude)
        sim = suborbital_faller(device, events)
        traj = sim.run(1200.0, record_every=100.0)
        assert [event.kind for event, _ in sim.events.applied] == ["reentry"]
        assert list(sim.ends["id"]) == [1] and list(sim.ends["reason"]) == ["reentry"]
        assert abs(sim.ends["time"][0] - t_ref) < 1e-4 and 5.0 < sim.ends["time"][0] % 100.0 < 95.0
        r_stop = sim.population.numpy("obj_r")[1]
        assert abs(np.linalg.norm(r_stop) - WGS84_A - altitude) < 1e-2  # stopped at the crossing, not past it
        assert not traj.active[-1, 1] and np.all(np.isnan(traj.position[-1, 1])) and traj.active[-1, 0]
        np.testing.assert_array_equal(traj.position[:, 0], reference.position[:, 0])  # the other one: unchanged


def test_exact_arc_dipping_below_the_reentry_altitude_is_a_reentry(device):
    # periapsis 80 km up (above the ground, below the 100 km re-entry altitude), both ends of the one
    # interval far above: only the arc's inside tells
    r_p, r_a = WGS84_A + 80e3, 7000e3
    r, v = elements_to_state(0.5 * (r_p + r_a), (r_a - r_p) / (r_a + r_p), 0.0, 0.0, 0.0, np.pi, mu=MU)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False,
                     events=EventLayer(reentry_altitude=100e3))
    sim.add(BALL, r=r, v=v)
    traj = sim.run(3000.0)  # apoapsis -> periapsis (~2600 s) -> back up
    assert traj.propagator[0] == "kepler"
    assert [event.kind for event, _ in sim.events.applied] == ["reentry"] and not traj.active[-1, 0]
    height = lambda t: np.linalg.norm(kepler_propagate(r, v, t, mu=MU)[0]) - WGS84_A - 100e3  # noqa: E731
    assert abs(sim.ends["time"][0] - brentq(height, 1000.0, 2600.0, xtol=1e-9)) < 1e-6
    with pytest.raises(ValueError, match=r"min_altitude must be >= -6356752 m"):
        Simulation(device=device, min_altitude=-1e12)


# ---------------------------------------------------------------------------------------------
# memory


def test_memory_is_estimated_and_refused_with_the_numbers(device):
    with pytest.raises(ValueError, match=r"capacity: 10000000000 objects need .* GiB .* is (free|available)"):
        Simulation(device=device, capacity=10**10)
    with pytest.raises(ValueError, match="population: 10000000000 objects need"):
        check_memory(10**10, device=device)
    need = check_memory(1000, device=device)
    assert need["per_object"] >= 200 and need["capacity"] == 1024
    pop = Population(device, capacity=4)
    with pytest.raises(ValueError, match="GiB"):
        pop.reserve(10**10)
    assert pop.obj_capacity == 4  # nothing was allocated or lost


# ---------------------------------------------------------------------------------------------
# checks before any sink opens


def test_collision_settings_are_refused_before_any_sink_opens(device):
    sim = leo_sim(device, collisions=CollisionConfig(interval=10.0))
    for kwargs in ({"integrator": "rk4", "dt": 10.0}, {}):
        sink = Rows()
        duration = 60.0 if kwargs else -60.0
        with pytest.raises(ValueError, match="collisions need the adaptive integrator"):
            sim.run(duration, sinks=[sink], **kwargs)
        assert not sink.opened


# ---------------------------------------------------------------------------------------------
# long output intervals in pieces


def test_pieces_report_progress_and_agree_with_one_launch(device):
    whole = leo_sim(device, exact="off").run(3600.0, rtol=1e-11)
    sink = Rows()
    pieces = leo_sim(device, exact="off").run(3600.0, rtol=1e-11, progress_every=600.0, sinks=[sink])
    assert sink.progress_t == pytest.approx([600.0, 1200.0, 1800.0, 2400.0, 3000.0], abs=1e-9)
    assert [t for t, _ in sink.rows] == [0.0, 3600.0] and sink.closed is True
    assert np.linalg.norm(pieces.position[-1, 0] - whole.position[-1, 0]) < 1e-3  # m, both at rtol 1e-11
    assert 0 <= pieces.steps[0] - whole.steps[0] <= 6  # at most one extra step per piece


def test_ctrl_c_inside_an_interval_keeps_the_finished_pieces(device):
    sink = Rows(interrupt_at_progress=3)
    sim = leo_sim(device, exact="off")
    with pytest.raises(KeyboardInterrupt):
        sim.run(3600.0, rtol=1e-11, progress_every=600.0, sinks=[sink])
    assert sink.closed is False
    times = [t for t, _ in sink.rows]
    assert times == pytest.approx([0.0, 1800.0])  # the start, then the state at the last finished piece
    ref = leo_sim(device, exact="off").run(1800.0, rtol=1e-11)
    assert np.linalg.norm(sink.rows[-1][1][0] - ref.position[-1, 0]) < 1e-3


def test_rk4_pieces_are_whole_steps(device):
    sink = Rows()
    traj = leo_sim(device).run(600.0, integrator="rk4", dt=7.5, progress_every=100.0, sinks=[sink])
    assert sink.progress_t == pytest.approx([97.5 * k for k in range(1, 7)])  # 13 steps of 7.5 s a piece
    assert traj.steps[0] == 80


def test_rk4_step_too_long_for_a_tumbler_is_refused(device):
    sim = Simulation("ECI", GravityModel.zonal(2), device=device)
    sim.add(Body("box", 100.0, shape=Sphere(0.5), inertia=[108.3, 83.3, 41.7]), r=[R_CIRC, 0, 0], v=[0, V_CIRC, 0],
            omega=[3.0, 1.0, 0.5])
    with pytest.raises(ValueError, match=r"RK4 dt = 1 s turns 'box' \(3.2 rad/s\) by 3.2 rad per step"):
        sim.run(60.0, integrator="rk4", dt=1.0)
    sim.run(1.0, integrator="rk4", dt=0.25)  # 0.8 rad a step: accepted


# ---------------------------------------------------------------------------------------------
# the numerical path meets the ground; re-entry on the exact path; rows after a Ctrl-C


def suborbital_faller(device, events=None):
    """zonal(2) (the integrator, not the exact path): a satellite and a body near its apoapsis whose orbit
    dives into the Earth within ~1000 s."""
    sim = Simulation("ECI", GravityModel.zonal(2), device=device, attitude=False, events=events)
    sim.add(BALL, r=[R_CIRC, 0, 0], v=[0, V_CIRC, 0])
    sim.add(Body("faller", 1.0, shape=Sphere(0.1)), r=[0, R_CIRC, 0], v=[-3e3, 0, 0], suborbital=True)
    return sim


def test_ctrl_c_at_an_output_time_never_writes_a_row_without_its_events(device):
    """A Ctrl-C while the events of an output time apply: the row of that time is not written half-way
    (its events not applied); the rows before it are kept."""
    events = EventLayer()

    def interrupted(sim, event, rng):
        raise KeyboardInterrupt

    events.register("boom", interrupted)
    events.schedule(600.0, "boom", [])
    sink = Rows()
    sim = leo_sim(device, exact="off", events=events)
    with pytest.raises(KeyboardInterrupt):
        sim.run(1200.0, record_every=600.0, sinks=[sink])
    assert [t for t, _ in sink.rows] == [0.0] and sink.closed is False


def test_progress_moves_with_collisions_on(device):
    sink = Rows()
    sim = leo_sim(device, collisions=CollisionConfig(interval=10.0))
    sim.run(600.0, progress_every=600.0, sinks=[sink])  # one output interval, stretches of 16 x 10 s
    assert sink.progress_t == pytest.approx([160.0, 320.0, 480.0])


def test_collision_buffers_that_will_not_fit_are_refused_before_any_sink(device, monkeypatch):
    from avid_warp import population

    sim = leo_sim(device, collisions=CollisionConfig(interval=10.0))
    need = sim.collider.memory_bytes(sim.population.obj_capacity)
    assert need >= sim.population.obj_capacity * 3 * 17 * 24  # the dense r, v, a buffers at 17 nodes
    monkeypatch.setattr(population, "available_memory", lambda dev: (need // 2, need // 2))
    sink = Rows()
    with pytest.raises(ValueError, match=r"collisions: the screening buffers of \d+ object slots need .* is available"):
        sim.run(60.0, sinks=[sink])
    assert not sink.opened
