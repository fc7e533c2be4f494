"""Orbits that meet the Earth: the host screen of added states (escape decided by energy) and the exact
path's stop at the first crossing of an arc that dips below the surface between two ends that are both above it (the
"bounce" through the Earth a closed form would otherwise make), for ellipses, hyperbolas and radial
falls, forwards and backwards, with the arcs that must not be flagged beside them."""

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.constants import WGS84_A
from avid_warp.dynamics.kepler import propagate
from avid_warp.dynamics.surface import geodetic_altitude

from helpers import MU, elements_to_state

BALL = Body("ball", 1.0, shape=Sphere(0.1))


def exact_sim(device, r, v, *, suborbital=True):
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False)
    sim.add(BALL, r=r, v=v, suborbital=suborbital)
    return sim


def flagged(device, r, v, duration):
    """Whether a single exact interval of ``duration`` [s] from (r, v) re-enters (both ends are checked to
    be above the surface, so only the arc's inside can meet it). A re-entry must stop the object at the
    arc's first crossing of the surface: its stop time is checked against the host Kepler twin (the
    altitude there is ~0 and every earlier point of the arc is above)."""
    r_end, _ = propagate(np.asarray(r), np.asarray(v), duration, mu=MU)
    assert geodetic_altitude(np.asarray(r))[0] > 0 and geodetic_altitude(r_end)[0] > 0
    sim = exact_sim(device, r, v)
    traj = sim.run(duration)
    assert traj.propagator[0] == "kepler"
    ends = sim.ends
    if ends["id"].size == 0:
        assert traj.active[-1, 0]
        return False
    assert list(ends["reason"]) == ["reentry"] and not traj.active[-1, 0]
    t_hit = ends["time"][0]
    assert 0 < abs(t_hit) < abs(duration) and np.sign(t_hit) == np.sign(duration)
    r_hit, _ = propagate(np.asarray(r), np.asarray(v), t_hit, mu=MU)
    assert abs(geodetic_altitude(r_hit)[0]) < 0.01  # the geodetic surface (the kernel's radial height: < 1 mm off)
    np.testing.assert_allclose(sim.population.numpy("obj_r")[0], r_hit, atol=1e-3 * np.linalg.norm(r_hit) * 1e-6)
    before = np.array([propagate(np.asarray(r), np.asarray(v), f * t_hit, mu=MU)[0] for f in np.linspace(0, 0.99, 100)])
    assert np.all(geodetic_altitude(before) > -0.01)
    return True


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
