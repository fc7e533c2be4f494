"""Cannonball drag of the co-rotating atmosphere (kernels/dynamics.drag_acc): a decaying LEO orbit against
``scipy.integrate.solve_ivp`` on the same equations written here, with the density from the models'
NumPy twins; no drag leaves a run bit for bit as it was; energy falls; ECI and ECF agree; 6DOF carries
the same drag; bad inputs raise.

Error budget of the scipy comparison (3 h, 2 orbits at 265-279 km geodetic, inside Vallado's 250-300 km
band, so the right-hand side is smooth): both sides integrate the same ODE with DOP853 at rtol 1e-12;
they agree to 9e-6 m (measured), converging with the tolerance (3e-3 m at rtol 1e-10, 3e-4 m at 1e-11,
2e-5 m at 1e-13); the host twin of the density equals the device's to ~1e-12 relative
(tests/test_atmosphere.py), 1e-8 m over the ~10 km drag displacement. Bound: 1 mm, a hundred times the
measured gap, which still resolves the drag displacement to 1e-7 relative. At a band base (an orbit at
250 km crosses it at the equator twice per orbit) the density's slope jumps (its value by < 1e-4): there
the two integrators step over the kink differently and agree only to 1.6 cm, not converging with rtol.
"""

import math
import os

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from avid_warp import Body, Box, Earth, EventLayer, GravityModel, Simulation, Sphere
from avid_warp.constants import EGM2008_GM
from avid_warp.environment import ExponentialAtmosphere, MsisAtmosphere
from avid_warp.events import _drag_columns
from avid_warp.frames import ecf_from_eci, eci_from_ecf

BALL = Body("ball", 100.0, shape=Sphere(0.5))
CD, AREA = 2.2, 2.0  # B = Cd A / m = 0.044 m^2/kg
SPAN = 3.0 * 3600.0
ATM = ExponentialAtmosphere()
EARTH = Earth()
DEVICE = os.environ.get("AVID_WARP_TEST_DEVICE", "cpu")  # "cuda:0" runs the same checks on a GPU


def _leo(altitude=265e3, inc=math.radians(51.6)):
    """A circular orbit (ECI) at ``altitude`` over the equatorial radius, inclination ``inc``."""
    a = 6378137.0 + altitude
    speed = math.sqrt(EGM2008_GM / a)
    return np.array([a, 0.0, 0.0]), np.array([0.0, speed * math.cos(inc), speed * math.sin(inc)])


def _sim(frame="ECI", attitude=False, atmosphere=ATM, area=AREA, n=1, **kw):
    sim = Simulation(frame, GravityModel.point_mass(), device=DEVICE, attitude=attitude, exact="off",
                     earth=EARTH, atmosphere=atmosphere, **kw)
    r, v = _leo()
    if frame == "ECF":
        r, v, _ = ecf_from_eci(EARTH, 0.0, r, v)
    sim.add_many(BALL, r=np.tile(r, (n, 1)), v=np.tile(v, (n, 1)), omega=(0.0, 0.01, 0.02), cd=CD,
                 drag_area=area)
    return sim


def _run(sim, span=SPAN, **kw):
    traj = sim.run(span, rtol=1e-12, atol=1e-6, **kw)
    return traj


def _scipy_final(span=SPAN):
    """The same equations, written here: point-mass gravity and -1/2 rho B |v_rel| v_rel in ECI, with
    v_rel = v - omega_E x r and rho from the host twin at the Earth-fixed position."""
    w = EARTH.omega_vector
    b = CD * AREA / BALL.mass

    def rhs(t, y):
        r, v = y[:3], y[3:]
        r_ecf = ecf_from_eci(EARTH, t, r)[0]
        v_rel = v - np.cross(w, r)
        rho = float(ATM.density(r_ecf, t))
        acc = -EGM2008_GM * r / np.linalg.norm(r) ** 3 - 0.5 * rho * b * np.linalg.norm(v_rel) * v_rel
        return np.concatenate([v, acc])

    r0, v0 = _leo()
    sol = solve_ivp(rhs, (0.0, span), np.concatenate([r0, v0]), method="DOP853", rtol=1e-12, atol=1e-6)
    assert sol.success
    return sol.y[:3, -1]


def test_decay_matches_scipy_and_drag_matters():
    r_ref = _scipy_final()
    r_drag = _run(_sim()).position[-1][0]
    r_free = _run(_sim(atmosphere=None, area=0.0)).position[-1][0]
    shift = np.linalg.norm(r_free - r_ref)
    assert shift > 5e3  # the drag moved it ~10 km: the 1 mm bound below resolves the drag to 1e-7
    assert np.linalg.norm(r_drag - r_ref) < 1e-3


def test_no_drag_is_bit_for_bit():
    """An atmosphere with zero area changes nothing on the paths that take drag (6DOF, ECF, RK4)."""
    for kw in ({"frame": "ECI", "attitude": True}, {"frame": "ECF", "attitude": False},
               {"frame": "ECF", "attitude": True}):
        a = _run(_sim(atmosphere=None, area=0.0, **kw))
        b = _run(_sim(area=0.0, **kw))
        assert np.array_equal(a.position, b.position) and np.array_equal(a.velocity, b.velocity)
        assert np.array_equal(a.steps, b.steps)
    a = _sim(atmosphere=None, area=0.0).run(600.0, integrator="rk4", dt=10.0)
    b = _sim(area=0.0).run(600.0, integrator="rk4", dt=10.0)
    assert np.array_equal(a.position, b.position)


def test_energy_decreases_monotonically():
    traj = _run(_sim(), record_every=60.0)
    r, v = traj.position[:, 0], traj.velocity[:, 0]
    energy = 0.5 * np.sum(v * v, axis=1) - EGM2008_GM / np.linalg.norm(r, axis=1)  # [J/kg]
    steps = np.diff(energy)
    assert np.all(steps < 0.0)
    # dE/dt = a_drag . v ~ -1/2 rho B |v_rel| v_rel . v: a few J/kg per minute at 250 km, far above round-off
    assert np.max(steps) < -1.0


def test_eci_and_ecf_agree():
    eci = _run(_sim("ECI")).position[-1][0]
    ecf_traj = _run(_sim("ECF"))
    r_ecf, v_ecf = ecf_traj.position[-1][0], ecf_traj.velocity[-1][0]
    eci_from_ecf_r = eci_from_ecf(EARTH, SPAN, r_ecf, v_ecf)[0]
    assert np.linalg.norm(eci_from_ecf_r - eci) < 1e-3  # measured 4e-6 m, as without drag


def test_6dof_carries_the_same_drag():
    three = _run(_sim(attitude=False)).position[-1][0]
    for rotation in ("split", "coupled"):
        six = _run(_sim(attitude=True, rotation=rotation)).position[-1][0]
        assert np.linalg.norm(six - three) < 1e-3


def test_per_object_areas_scale_the_decay():
    """Objects of one add_many with areas 0, A, 2A: the zero-area one stays on the drag-free orbit, the
    semi-major axis loss doubles with the area to first order (the second: the 2A object sinks ~1 km deeper
    into air with a scale height of ~45 km, so it loses 2-3 % more than twice)."""
    sim = Simulation("ECI", GravityModel.point_mass(), device=DEVICE, attitude=False, exact="off", earth=EARTH,
                     atmosphere=ATM)
    r, v = _leo()
    sim.add_many(BALL, r=np.tile(r, (3, 1)), v=np.tile(v, (3, 1)), cd=CD, drag_area=[0.0, AREA, 2 * AREA])
    traj = sim.run(SPAN, rtol=1e-12, atol=1e-6)
    rf, vf = traj.position[-1], traj.velocity[-1]
    sma = 1.0 / (2.0 / np.linalg.norm(rf, axis=1) - np.sum(vf * vf, axis=1) / EGM2008_GM)
    loss = np.linalg.norm(r) - sma
    assert abs(loss[0]) < 1e-3
    assert loss[1] > 100.0 and 2.0 < loss[2] / loss[1] < 2.06


def test_msis_drag_matches_scipy():
    """The NRLMSIS table's drag against the same scipy integration with its host twin (1 h)."""
    import datetime as dt

    epoch = dt.datetime(2026, 3, 20, 6, 0)
    earth = Earth.at_epoch(epoch)
    atm = MsisAtmosphere(epoch, f107=150.0, f107a=150.0, ap=15.0, days=1, altitude_min=100e3,
                         altitude_max=600e3, altitude_step=50e3, latitude_step=math.radians(30.0),
                         lst_step=4 * 3600.0, time_step=43200.0, earth=earth)
    sim = Simulation("ECI", GravityModel.point_mass(), device=DEVICE, attitude=False, exact="off", earth=earth,
                     atmosphere=atm)
    r0, v0 = _leo()
    sim.add(BALL, r=r0, v=v0, cd=CD, drag_area=AREA)
    span = 3600.0
    r_dev = sim.run(span, rtol=1e-12, atol=1e-6).position[-1][0]
    w, b = earth.omega_vector, CD * AREA / BALL.mass

    def rhs(t, y):
        r, v = y[:3], y[3:]
        v_rel = v - np.cross(w, r)
        rho = float(atm.density(ecf_from_eci(earth, t, r)[0], t))
        return np.concatenate([v, -EGM2008_GM * r / np.linalg.norm(r) ** 3
                               - 0.5 * rho * b * np.linalg.norm(v_rel) * v_rel])

    sol = solve_ivp(rhs, (0.0, span), np.concatenate([r0, v0]), method="DOP853", rtol=1e-12, atol=1e-6)
    assert np.linalg.norm(r_dev - sol.y[:3, -1]) < 1e-2

    other = Earth.at_epoch(epoch + dt.timedelta(hours=1))
    with pytest.raises(ValueError, match="atmosphere.earth"):
        Simulation("ECI", earth=other, device=DEVICE, atmosphere=atm)


@pytest.mark.parametrize("kw, match", [
    ({"cd": -1.0}, r"cd must be in \[0, 100\]"),
    ({"cd": 1e3}, r"cd must be in \[0, 100\]"),
    ({"drag_area": -0.5}, r"drag_area must be in \[0, 1e\+06\] m\^2"),
    ({"drag_area": float("nan")}, "drag_area must be finite"),
    ({"drag_area": [1.0, 2.0]}, r"drag_area must be a scalar or have shape \(1,\)"),
])
def test_bad_drag_inputs_raise(kw, match):
    sim = Simulation("ECI", device=DEVICE, atmosphere=ATM)
    r, v = _leo()
    with pytest.raises(ValueError, match=match):
        sim.add_many(BALL, r=r[None], v=v[None], **kw)


def test_area_without_atmosphere_and_bad_atmosphere_raise():
    r, v = _leo()
    with pytest.raises(ValueError, match="drag_area > 0 needs an atmosphere"):
        Simulation("ECI", device=DEVICE).add(BALL, r=r, v=v, drag_area=1.0)
    with pytest.raises(TypeError, match="atmosphere must be None"):
        Simulation("ECI", device=DEVICE, atmosphere="exponential")


def test_advance_subset_carries_the_drag():
    """The collision layer's advance_subset gathers cd and drag_area: one object advanced alone ends
    where advance_all takes it, bit for bit."""
    from avid_warp.dynamics.integrators import DOP853

    integ = DOP853(rtol=1e-12, atol=1e-6)
    ends = []
    for subset in (False, True):
        sim = _sim(n=3)
        sim.population.update_rows("obj_drag_area", [0, 2], np.array([0.5, 4.0]))
        if subset:
            sim.advance_subset(integ, [2], 0.0, 1800.0)
        else:
            sim.advance_all(integ, 0.0, 1800.0)
        ends.append(sim.population.numpy("obj_r")[2])
    assert np.array_equal(ends[0], ends[1])
    assert np.linalg.norm(ends[0] - _run(_sim(area=4.0), span=1800.0).position[-1][0]) < 1e-3


def _exploded(area):
    events = EventLayer(seed=5)
    events.schedule(50.0, "explosion", [0], lc_min=0.1)
    sim = Simulation("ECI", GravityModel.point_mass(), device=DEVICE, earth=EARTH, atmosphere=ATM, events=events)
    r, v = _leo(altitude=400e3)
    sim.add(Body("sat", 800.0, shape=Box(2.0, 1.5, 1.0)), r=r, v=v, cd=2.4, drag_area=area)
    sim.run(60.0, rtol=1e-10)
    pop = sim.population
    born = np.arange(1, pop.obj_count)
    return pop.numpy("obj_cd")[born], pop.numpy("obj_drag_area")[born], pop.numpy("obj_mass")[born]


def test_fragments_of_a_parent_with_drag_carry_the_break_up_models_area():
    """Fragments take NASA SBM's average cross-section and the parent's Cd (so debris decays); the
    fragments of a drag-free parent stay drag-free."""
    cd, area, mass = _exploded(area=4.0)
    assert cd.size > 10 and np.all(cd == 2.4)
    log_am = np.log10(area / mass)
    assert np.all(area > 0.0) and -3.0 < np.median(log_am) < 1.0  # SBM's A/m range for fragments
    cd0, area0, _ = _exploded(area=0.0)
    assert cd0.size == cd.size and np.all(area0 == 0.0)


def test_separated_parts_scale_the_parents_area_with_mass_to_the_two_thirds():
    """A separated part takes the parent's Cd and its area scaled by (m / M)^(2/3) (same density, shape)."""
    sim = _sim(area=3.0)
    mass = np.array([12.5, 87.5])
    cd, area = _drag_columns(sim.population, _Parts(mass), 0)
    np.testing.assert_allclose(cd, [CD, CD])
    np.testing.assert_allclose(area, 3.0 * (mass / BALL.mass) ** (2.0 / 3.0), rtol=1e-15)


class _Parts:
    """The part of a ``Separation`` that ``_drag_columns`` reads: the parts' masses, no ``area``."""

    def __init__(self, mass):
        self.mass = mass

    def __len__(self):
        return len(self.mass)
