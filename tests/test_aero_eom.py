"""Aerodynamic tables in the equations of motion: weathervane pitch oscillation against the pendulum
and small-angle closed forms, divergence with the centre of pressure ahead, a constant-CD table against
the cannonball drag, table swaps (``set_aero``, the "aero_change" event) exactly at their time, the
re-entry example and input checks.

The oscillation runs in a chamber: zero uniform gravity, an exponential atmosphere of 10,000 km scale
height (density 1 kg/m^3 within 6e-5 over the flight), a falling body on the Earth's axis (no
co-rotation wind), heavy enough (1e6 kg) that its speed and path stay fixed to 3e-4."""

import math

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.attitude import matrix_to_quat, rotate_inv
from avid_warp.constants import WGS84_A, WGS84_B
from avid_warp.environment import Aero, AeroCoefficients, AeroTable, ExponentialAtmosphere

CHAMBER = ExponentialAtmosphere(bands=((0.0, 1.0, 1.0e7),))
SPEED, I_PITCH, ARM = 200.0, 50.0, 0.1  # [m/s], [kg m^2], CoP offset [m]
R0 = np.array([0.0, 0.0, WGS84_B + 1000.0])  # over the north pole: omega_E x r = 0 on the axis


def _pitched(alpha0):
    """Attitude with body x turned by alpha0 [rad] from the velocity -z about ECI y (body y = ECI y)."""
    nose = np.array([math.sin(alpha0), 0.0, -math.cos(alpha0)])
    y_body = np.array([0.0, 1.0, 0.0])
    return matrix_to_quat(np.stack([nose, y_body, np.cross(nose, y_body)], axis=1))


def _chamber_flight(aero, alpha0, duration, *, rotation="coupled", record_every=0.002, mass=1.0e6, events=None):
    sim = Simulation("ECI", GravityModel.uniform(0.0), device="cpu", atmosphere=CHAMBER, rotation=rotation,
                     min_altitude=None)
    if events:
        for args, params in events:
            sim.events.schedule(*args, **params)
    body = Body("probe", mass, shape=Sphere(0.5), inertia=(I_PITCH, I_PITCH, I_PITCH))
    sim.add(body, r=R0, v=(0.0, 0.0, -SPEED), q=_pitched(alpha0), aero=aero)
    traj = sim.run(duration, rtol=1e-11, atol=1e-9, record_every=record_every)
    return sim, traj


def _alpha(traj):
    body = rotate_inv(traj.q[:, 0], traj.velocity[:, 0])  # no co-rotation wind on the axis
    return np.arctan2(body[:, 2], body[:, 0])


def _crossings(t, x):
    """Times where x crosses 0 upwards (linear interpolation between samples)."""
    k = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    return t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])


def _q_dyn():
    h = 1000.0
    return 0.5 * float(CHAMBER.density_at_altitude(h)) * SPEED ** 2


@pytest.mark.parametrize("rotation", ["coupled", "split"])
def test_weathervane_is_the_pendulum_of_the_drag_moment(rotation):
    """CD only, CoP a distance d behind the CoM: I alpha'' = -d q S CD sin(alpha), a pendulum; its period
    4 K(sin(alpha0 / 2)) / omega0 (scipy's elliptic K), omega0^2 = q S d CD / I, and its amplitude alpha0."""
    from scipy.special import ellipk

    alpha0, cd = math.radians(10.0), 1.0
    aero = Aero(AeroCoefficients(cd=cd), ref_area=1.0, cop_body=(-ARM, 0.0, 0.0))
    _, traj = _chamber_flight(aero, alpha0, 3.2, rotation=rotation)
    alpha = _alpha(traj)
    omega0 = math.sqrt(_q_dyn() * 1.0 * ARM * cd / I_PITCH)
    period = 4.0 * ellipk(math.sin(0.5 * alpha0) ** 2) / omega0  # scipy's ellipk takes m = k^2
    up = _crossings(traj.t, alpha)
    assert len(up) >= 3
    assert np.mean(np.diff(up)) == pytest.approx(period, rel=2e-3)
    assert np.max(np.abs(alpha)) == pytest.approx(alpha0, rel=2e-3)
    assert abs(alpha[0] + alpha0) < 1e-12  # nose turned so that w < 0: alpha starts at -alpha0


def test_weathervane_small_angle_frequency_with_a_lift_slope_table():
    """CL = CL_a alpha from a table, CD constant: the normal-force slope CN_a = CL_a + CD sets
    omega^2 = q S d CN_a / I (the small-angle closed form)."""
    cl_alpha, cd = 2.0, 0.5
    nodes = np.radians([-30.0, -10.0, -2.0, 0.0, 2.0, 10.0, 30.0])
    table = AeroTable({"alpha": nodes}, {"CL": cl_alpha * nodes, "CD": np.full(7, cd)})
    alpha0 = math.radians(2.0)
    aero = Aero(table, ref_area=1.0, cop_body=(-ARM, 0.0, 0.0))
    _, traj = _chamber_flight(aero, alpha0, 3.0)
    alpha = _alpha(traj)
    omega = math.sqrt(_q_dyn() * ARM * (cl_alpha + cd) / I_PITCH)
    assert np.mean(np.diff(_crossings(traj.t, alpha))) == pytest.approx(2.0 * math.pi / omega, rel=1e-2)
    assert np.max(np.abs(alpha)) == pytest.approx(alpha0, rel=1e-2)


def test_centre_of_pressure_ahead_diverges_as_cosh():
    """CoP ahead of the CoM: alpha = alpha0 cosh(omega0 t) while small, then it leaves (no weathervane)."""
    alpha0, cd = math.radians(0.5), 1.0
    aero = Aero(AeroCoefficients(cd=cd), ref_area=1.0, cop_body=(ARM, 0.0, 0.0))
    _, traj = _chamber_flight(aero, alpha0, 0.6, record_every=0.01)
    alpha = -_alpha(traj)
    omega0 = math.sqrt(_q_dyn() * ARM * cd / I_PITCH)
    k = int(np.argmin(np.abs(traj.t - 0.3)))
    assert alpha[k] == pytest.approx(alpha0 * math.cosh(omega0 * traj.t[k]), rel=5e-3)
    assert alpha[-1] > 10.0 * alpha0


def _leo(aero=None, *, attitude=True, frame="ECI", **drag):
    sim = Simulation(frame, GravityModel.zonal(2), device="cpu", atmosphere=ExponentialAtmosphere(), attitude=attitude,
                     rotation="coupled")  # one scheme for both (auto picks coupled with a table only)
    r = np.array([WGS84_A + 250e3, 0.0, 0.0])
    speed = math.sqrt(GravityModel.zonal(2).mu / np.linalg.norm(r))
    v = speed * np.array([0.0, math.cos(0.9), math.sin(0.9)])
    if frame == "ECF":
        v = v - np.cross([0.0, 0.0, sim.earth.omega], r)
    sim.add(Body("sat", 500.0, shape=Sphere(0.8)), r=r, v=v, omega=(0.01, -0.02, 0.03), aero=aero, **drag)
    return sim, sim.run(3000.0, rtol=1e-11, atol=1e-6, record_every=1000.0)


@pytest.mark.parametrize("attitude, frame", [(True, "ECI"), (False, "ECI"), (True, "ECF")])
def test_constant_cd_table_is_the_cannonball_drag(attitude, frame):
    """A one-node table of CD (no CoP offset) is -1/2 rho CD S |v_rel| v_rel whatever the attitude: the
    trajectory of the cannonball with that Cd and area, to rounding."""
    _, ball = _leo(attitude=attitude, frame=frame, cd=2.2, drag_area=1.5)
    _, table = _leo(Aero(AeroCoefficients(cd=2.2), ref_area=1.5), attitude=attitude, frame=frame)
    _, free = _leo(attitude=attitude, frame=frame)
    moved = np.max(np.linalg.norm(ball.position - free.position, axis=-1))
    assert moved > 50.0  # the drag moved it
    assert np.max(np.linalg.norm(table.position - ball.position, axis=-1)) < 1e-6 * moved
    sign = np.sign(np.sum(table.q * ball.q, axis=-1, keepdims=True))  # q and -q: the same attitude
    np.testing.assert_allclose(sign * table.q, ball.q, atol=1e-12)  # no torque


def _decelerating(events=(), cd=1.0):
    mass, area = 10.0, 0.1
    aero = Aero(AeroCoefficients(cd=cd), ref_area=area)
    sim, traj = _chamber_flight(aero, 0.0, 1.0, record_every=0.25, mass=mass, events=list(events))
    k = 0.5 * float(CHAMBER.density_at_altitude(1000.0)) * area / mass  # dV/dt = -k CD V^2 (density ~ const)
    return sim, traj, k


def _speed_after(v0, k_cd, duration):
    return v0 / (1.0 + k_cd * v0 * duration)


def test_aero_change_event_switches_the_deceleration_exactly_at_its_time():
    t_switch = 0.4
    sim, traj, k = _decelerating([((t_switch, "aero_change", [0]), {"aero": Aero(AeroCoefficients(cd=3.0), 0.1)})])
    v_switch = _speed_after(SPEED, k * 1.0, t_switch)
    expected = _speed_after(v_switch, k * 3.0, 1.0 - t_switch)
    speed = np.linalg.norm(traj.velocity[-1, 0])
    assert speed == pytest.approx(expected, rel=2e-5)  # the density varies by 1e-5 over the flight
    wrong = _speed_after(_speed_after(SPEED, k, t_switch + 1e-3), 3.0 * k, 1.0 - t_switch - 1e-3)
    assert abs(speed - expected) < 0.02 * abs(wrong - expected)  # a millisecond off would show
    assert [k for k in sim.events.log()["kind"] if k == "aero_change"] == ["aero_change"]


def test_set_aero_between_runs_and_from_a_handler():
    from avid_warp.events import Outcome

    sim, traj, k = _decelerating()
    sim.set_aero([0], aero=Aero(AeroCoefficients(cd=2.0), 0.1))
    v1 = np.linalg.norm(traj.velocity[-1, 0])
    traj2 = sim.run(0.5, rtol=1e-11, atol=1e-9, record_every=0.5)
    assert np.linalg.norm(traj2.velocity[-1, 0]) == pytest.approx(_speed_after(v1, 2.0 * k, 0.5), rel=2e-5)
    sim.set_aero([0], aero=None, cd=2.0, drag_area=0.2)  # back to the cannonball: Cd A = 0.4
    traj3 = sim.run(0.5, rtol=1e-11, atol=1e-9, record_every=0.5)
    v2 = np.linalg.norm(traj2.velocity[-1, 0])
    assert np.linalg.norm(traj3.velocity[-1, 0]) == pytest.approx(_speed_after(v2, 4.0 * k, 0.5), rel=2e-5)

    def deploy(sim_, event, _rng):  # a handler that opens a drag chute
        sim_.set_aero(event.ids, aero=Aero(AeroCoefficients(cd=1.0), ref_area=0.5))
        return Outcome(removed=np.zeros(0, dtype=np.int64), spawned=np.zeros(0, dtype=np.int64))

    sim5 = Simulation("ECI", GravityModel.uniform(0.0), device="cpu", atmosphere=CHAMBER, min_altitude=None)
    sim5.events.register("chute", deploy)
    sim5.events.schedule(0.5, "chute", [0])
    sim5.add(Body("probe", 10.0, shape=Sphere(0.5)), r=R0, v=(0.0, 0.0, -SPEED),
             aero=Aero(AeroCoefficients(cd=1.0), ref_area=0.1))
    t5 = sim5.run(1.0, rtol=1e-11, atol=1e-9, record_every=1.0)
    expected = _speed_after(_speed_after(SPEED, k, 0.5), 5.0 * k, 0.5)
    assert np.linalg.norm(t5.velocity[-1, 0]) == pytest.approx(expected, rel=2e-5)


def test_reentry_weathervane_example_oscillates_and_damps_in_amplitude():
    """examples/reentry_weathervane.py: the angle of attack oscillates about 0 with a falling amplitude,
    as the slowly varying oscillator's q^(-1/4) while the lift's path damping is small."""
    import importlib.util
    import os

    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples",
                        "reentry_weathervane.py")
    spec = importlib.util.spec_from_file_location("reentry_weathervane", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sim, traj, alpha, beta = module.run(45.0, device="cpu", record_every=0.05)
    assert alpha[0] == pytest.approx(math.radians(20.0), abs=1e-9)
    assert np.all(np.isfinite(alpha))
    t = traj.t
    assert len(_crossings(t, alpha)) >= 5  # it oscillates about zero
    centres, amps = module.amplitudes(t, alpha, window=3.0)
    assert amps[-1] < 0.5 * amps[0]
    # the adiabatic invariant: amplitude ~ q^(-1/4) (omega ~ sqrt(q)) between two late windows
    r = traj.position[:, 0]
    v_rel = traj.velocity[:, 0] - np.cross([0.0, 0.0, sim.earth.omega], r)
    q = 0.5 * ExponentialAtmosphere().density(r) * np.sum(v_rel ** 2, axis=1)
    qa, qb = (float(np.interp(c, t, q)) for c in centres[[-4, -1]])
    assert amps[-1] / amps[-4] == pytest.approx((qb / qa) ** -0.25, rel=0.1)
    assert np.max(np.abs(beta)) < math.radians(1.0)


@pytest.mark.parametrize("build, error, message", [
    (lambda sim: sim.add(Body("b", 1.0, shape=Sphere(0.1)), r=R0, v=(0, 0, -1), aero="x"), TypeError,
     "aero must be an avid_warp.environment.Aero"),
    (lambda sim: sim.add_many(Body("b", 1.0, shape=Sphere(0.1)), r=[R0, R0 + 10], v=[(0, 0, -1)] * 2,
                              aero=[Aero(AeroCoefficients(cd=1.0), 1.0)]), ValueError, "aero must be one Aero or 2"),
    (lambda sim: sim.set_aero([5], aero=None), ValueError, "ids must be object indices in [0, 1)"),
    (lambda sim: sim.set_aero([0], cd=-1.0), ValueError, "cd must be in [0, 100]"),
    (lambda sim: sim.events.schedule(1.0, "aero_change", [0], area=1.0), ValueError, "aero_change"),
    (lambda sim: sim.events.schedule(1.0, "aero_change", [0], aero=3), TypeError, "aero_change.aero must be"),
])
def test_aero_input_errors(build, error, message):
    sim = Simulation("ECI", GravityModel.uniform(0.0), device="cpu", atmosphere=CHAMBER, min_altitude=None)
    sim.add(Body("a", 1.0, shape=Sphere(0.1)), r=R0, v=(0, 0, -1.0))
    with pytest.raises(error) as e:
        build(sim)
    assert message in str(e.value)


def test_aero_needs_an_atmosphere():
    sim = Simulation("ECI", GravityModel.uniform(0.0), device="cpu", min_altitude=None)
    with pytest.raises(ValueError, match="aero needs an atmosphere"):
        sim.add(Body("a", 1.0, shape=Sphere(0.1)), r=R0, v=(0, 0, -1.0), aero=Aero(AeroCoefficients(cd=1.0), 1.0))
