"""Objects spawned in a rotating (ECF) simulation move as in the inertial one: a spinning parent's
separation and explosion at t = 0 (ECF = ECI there) give children whose states, turned back to ECI
after a coast, are the ECI run's. The break-up and separation models add omega x d with the inertial
rate; relative to the Earth a point of the parent moves with (omega - Omega_E) x d."""

import math

import numpy as np
import pytest

from avid_warp import Body, Box, EventLayer, GravityModel, Simulation, Sphere
from avid_warp.events.separation import ChildPose, composite_body

R0 = np.array([6.9e6, 1.0e5, -2.0e5])
V0 = np.array([10.0, 7500.0, 1200.0])
OMEGA = np.array([0.05, -0.08, 0.3])  # [rad/s], body axes: the children's rigid velocities are cm/s


def _stack():
    """(parent, children): two halves joined along the parent's body axes."""
    half = Body("half", 400.0, shape=Sphere(0.5), inertia=(40.0, 40.0, 40.0))
    return composite_body("sat", [ChildPose(half, [0.0, 1.5, 0.5]), ChildPose(half, [0.0, -1.5, -0.5])])


def _run(frame, kind):
    events = EventLayer(seed=3)
    parent, children = _stack()
    if kind == "separation":
        events.schedule(0.0, "separation", [0], children=children)
    else:
        events.schedule(0.0, "explosion", [0], lc_min=0.3)
    sim = Simulation(frame, GravityModel.zonal(2), device="cpu", events=events)
    omega_e = np.array([0.0, 0.0, sim.earth.omega])
    v = V0 if frame == "ECI" else V0 - np.cross(omega_e, R0)  # theta(0) = 0: the axes coincide at t = 0
    body = parent if kind == "separation" else Body("sat", 800.0, shape=Box(3.0, 1.5, 1.0), inertia=(300.0, 500.0, 600.0))
    sim.add(body, r=R0, v=v, omega=OMEGA)
    sim.run(20.0, rtol=1e-12, atol=1e-6)
    pop = sim.population
    r, v = pop.numpy("obj_r")[1:], pop.numpy("obj_v")[1:]
    if frame == "ECF":
        theta = sim.earth.omega * sim.t + sim.earth.theta_epoch
        rz = np.array([[math.cos(theta), -math.sin(theta), 0.0], [math.sin(theta), math.cos(theta), 0.0],
                       [0.0, 0.0, 1.0]])
        r, v = r @ rz.T, (v + np.cross(omega_e, r)) @ rz.T
    return r, v, pop.numpy("obj_mass")[1:]


@pytest.mark.parametrize("kind", ["separation", "explosion"])
def test_children_of_a_spinning_parent_move_the_same_in_ecf_and_eci(kind):
    r_i, v_i, m_i = _run("ECI", kind)
    r_f, v_f, m_f = _run("ECF", kind)
    assert len(m_i) >= 2 and np.array_equal(m_i, m_f)
    spread = np.max(np.linalg.norm(v_i - V0, axis=1))
    assert spread > 0.05  # the children move apart
    np.testing.assert_allclose(v_f, v_i, rtol=0.0, atol=1e-8)  # Omega_E x d would be ~1e-4 m/s
    np.testing.assert_allclose(r_f, r_i, rtol=0.0, atol=1e-5)
