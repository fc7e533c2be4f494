"""Orbits that meet the Earth: the host screen of added states (escape decided by energy) and the exact
path's flag of an arc that dips below the surface between two ends that are both above it (the
"bounce" through the Earth a closed form would otherwise make), for ellipses, hyperbolas and radial
falls, forwards and backwards, with the arcs that must not be flagged beside them."""

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.constants import WGS84_A
from avid_warp.dynamics.kepler import propagate
from avid_warp.sim import SimulationError
from avid_warp.dynamics.surface import geodetic_altitude

from helpers import MU, elements_to_state

BALL = Body("ball", 1.0, shape=Sphere(0.1))


def exact_sim(device, r, v, *, suborbital=True):
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False)
    sim.add(BALL, r=r, v=v, suborbital=suborbital)
    return sim


def flagged(device, r, v, duration):
    """Whether a single exact interval of ``duration`` [s] from (r, v) is flagged as meeting the Earth
    (both ends are checked to be above the surface, so only the arc's inside can meet it)."""
    r_end, _ = propagate(np.asarray(r), np.asarray(v), duration, mu=MU)
    assert geodetic_altitude(np.asarray(r))[0] > 0 and geodetic_altitude(r_end)[0] > 0
    sim = exact_sim(device, r, v)
    try:
        traj = sim.run(duration)
    except SimulationError as exc:
        assert "below min_altitude" in str(exc)
        return True
    assert traj.propagator[0] == "kepler"
    return False


def test_a_bound_radial_climb_is_not_an_escape():
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device="cpu", attitude=False)
    for v in ([100.0, 0.0, 0.0], [5000.0, 0.0, 0.0], [100.0, 1e-6, 0.0]):  # e = 1 (or rounds above): bound
        with pytest.raises(ValueError, match="periapsis"):
            sim.add(BALL, r=[7e6, 0.0, 0.0], v=v)
    sim.add(BALL, r=[7e6, 0.0, 0.0], v=[12e3, 0.0, 0.0])  # unbound and leaving: it never comes back


def test_grazing_ellipse_is_flagged_inside_one_period_both_ways(device):
    r_a, r_p = 7000e3, 6200e3
    a, e = 0.5 * (r_a + r_p), (r_a - r_p) / (r_a + r_p)
    period = 2 * np.pi * np.sqrt(a**3 / MU)
    r, v = elements_to_state(a, e, 0.3, 0.2, 0.1, np.pi, mu=MU)  # at apoapsis
    assert flagged(device, r, v, 0.7 * period) and flagged(device, r, v, -0.7 * period)
    assert not flagged(device, r, v, 0.1 * period)  # the arc near apoapsis stays high
    assert not flagged(device, r, v, -0.1 * period)


def test_hyperbola_through_the_earth_is_flagged_and_an_outbound_one_is_not(device):
    r_p, e = 3000e3, 1.5
    a = r_p / (1 - e)  # negative
    p = a * (1 - e * e)
    nu = -np.arccos((p / 20000e3 - 1) / e)  # inbound, 20,000 km out
    r, v = elements_to_state(a, e, 0.5, 0.0, 0.0, nu, mu=MU)
    # the time to the periapsis, from the hyperbolic anomaly
    f = 2 * np.arctanh(np.sqrt((e - 1) / (e + 1)) * np.tan(nu / 2))
    t_peri = -(e * np.sinh(f) - f) * np.sqrt(-a**3 / MU)
    assert t_peri > 0
    assert flagged(device, r, v, 2 * t_peri)  # in at 20,000 km, out at 20,000 km, through the Earth
    r_out, v_out = propagate(r, v, 2 * t_peri, mu=MU)
    assert flagged(device, r_out, v_out, -2 * t_peri)  # the same arc backwards
    assert not flagged(device, r_out, v_out, 5000.0)  # leaving: no periapsis ahead


def test_radial_fall_through_the_centre_is_flagged(device):
    r, v = np.array([7e6, 0.0, 0.0]), np.array([-100.0, 0.0, 0.0])
    energy = 0.5 * 100.0**2 - MU / 7e6
    period = 2 * np.pi * np.sqrt((-MU / (2 * energy)) ** 3 / MU)
    assert 2000.0 < period  # not the full-period shortcut: the arc's inside must be found
    assert flagged(device, r, v, 2000.0)


def test_circular_orbit_a_day_long_is_not_flagged(device):
    r = np.array([WGS84_A + 400e3, 0.0, 0.0])
    assert not flagged(device, r, np.array([0.0, 0.0, np.sqrt(MU / r[0])]), 86400.0)  # polar
