"""3-2-1 Euler-angle attitude propagation (``attitude_coordinates="euler321"``) against the quaternion
one: the same attitude and rates away from gimbal lock (torque-free tumbling, a torque, ECI and ECF,
DOP853 and RK4), and a clear stop at gimbal lock."""

import numpy as np
import pytest

from avid_warp import Body, Box, GravityModel, Simulation
from avid_warp.attitude import euler321_from_quat, quat_to_matrix

R0 = np.array([7.0e6, 0.0, 0.0])
V0 = np.array([0.0, 7546.0, 0.0])
INERTIA = (30.0, 50.0, 70.0)  # asymmetric: the tumbling is not a steady spin
Q0 = np.array([0.1, 0.2, -0.1, 0.97]) / np.linalg.norm([0.1, 0.2, -0.1, 0.97])


def _run(coordinates, omega, *, frame="ECI", integrator="dop853", gradient=False, duration=600.0, **kw):
    gravity = GravityModel.zonal(2, gradient_torque=gradient)
    sim = Simulation(frame, gravity, device="cpu", attitude_coordinates=coordinates, exact="off", rotation="coupled",
                     **kw)
    v = V0 if frame == "ECI" else V0 - np.cross([0.0, 0.0, sim.earth.omega], R0)
    sim.add(Body("b", 100.0, shape=Box(1.0, 2.0, 3.0), inertia=INERTIA), r=R0, v=v, q=Q0, omega=omega)
    opts = {"rtol": 1e-12, "atol": 1e-12} if integrator == "dop853" else {"dt": 0.05}
    traj = sim.run(duration, integrator=integrator, record_every=duration / 4, **opts)
    return sim, traj


def _angle(q_a, q_b):
    """Rotation angle [rad] between attitudes (sign-free)."""
    s = np.sign(np.sum(q_a * q_b, axis=-1, keepdims=True))
    chord = np.linalg.norm(q_a - s * q_b, axis=-1)  # 2 sin(angle / 4): no arccos rounding near 0
    return 4.0 * np.arcsin(np.clip(0.5 * chord, 0.0, 1.0))


@pytest.mark.parametrize("frame, integrator, gradient, tol", [
    ("ECI", "dop853", False, 1e-9), ("ECF", "dop853", False, 1e-9), ("ECI", "dop853", True, 1e-9),
    ("ECI", "rk4", False, 1e-8)])
def test_euler_angles_give_the_quaternion_attitude(frame, integrator, gradient, tol):
    omega = (0.02, 0.01, 0.03)  # [rad/s]: the pitch stays within about 40 deg over 10 min
    sim_q, quat = _run("quaternion", omega, frame=frame, integrator=integrator, gradient=gradient)
    sim_e, euler = _run("euler321", omega, frame=frame, integrator=integrator, gradient=gradient)
    pitch = euler321_from_quat(euler.q[:, 0])[:, 1]
    assert np.max(np.abs(pitch)) < np.radians(60.0)
    assert np.max(_angle(euler.q[:, 0], quat.q[:, 0])) < tol
    np.testing.assert_allclose(euler.omega, quat.omega, rtol=0.0, atol=tol * 0.1)
    np.testing.assert_allclose(euler.position, quat.position, rtol=0.0, atol=1e-6)
    assert _angle(euler.q[-1, 0], euler.q[0, 0]) > 0.3  # it did turn
    assert euler.propagator[0].endswith("+euler321") and not quat.propagator[0].endswith("euler321")
    np.testing.assert_allclose(euler.euler_321, quat.euler_321, rtol=0.0, atol=10 * tol)


def test_the_kinematics_match_the_quaternion_derivative():
    """One short step: the Euler-angle rates the chart integrates are those of the quaternion path (the
    attitude moves by omega dt to first order, both ways)."""
    omega = np.array([0.3, -0.2, 0.5])
    _, e = _run("euler321", omega, duration=1e-3)
    turned = quat_to_matrix(e.q[-1, 0]) @ quat_to_matrix(e.q[0, 0]).T  # frame axes
    rotvec = np.array([turned[2, 1] - turned[1, 2], turned[0, 2] - turned[2, 0], turned[1, 0] - turned[0, 1]]) / 2.0
    np.testing.assert_allclose(rotvec / 1e-3, quat_to_matrix(Q0) @ omega, rtol=1e-3)


def test_gimbal_lock_stops_the_object_with_its_reason():
    """A spin about body y from level: pitch reaches 90 deg after (pi/2) / 0.1 s = 15.7 s."""
    sim = Simulation("ECI", GravityModel.zonal(2), device="cpu", attitude_coordinates="euler321", exact="off")
    cube = Body("b", 100.0, shape=Box(1.0, 1.0, 1.0), inertia=(50.0, 50.0, 50.0))
    sim.add(cube, r=R0, v=V0, omega=(0.0, 0.1, 0.0))
    sim.add(Body("yawing", 100.0, shape=Box(1.0, 1.0, 1.0)), r=R0 + 100.0, v=V0, omega=(0.0, 0.0, 0.1))
    sim.run(30.0, rtol=1e-10, atol=1e-12, record_every=10.0)
    ends = sim.ends
    assert list(ends["reason"]) == ["gimbal_lock"] and list(ends["id"]) == [0]  # the yawing one goes on
    assert np.radians(89.43) / 0.1 - 1e-6 < ends["time"][0] < np.radians(89.9) / 0.1
    pitch = euler321_from_quat(sim.population.numpy("obj_q")[0])[1]
    assert np.radians(89.43) - 1e-9 < pitch < np.radians(89.9)  # stopped inside the band, not past 90 deg
    quat = Simulation("ECI", GravityModel.zonal(2), device="cpu", exact="off")
    quat.add(Body("b", 100.0, shape=Box(1.0, 1.0, 1.0), inertia=(50.0, 50.0, 50.0)), r=R0, v=V0, omega=(0.0, 0.1, 0.0))
    quat.run(30.0, rtol=1e-10, atol=1e-12)
    assert len(quat.ends["id"]) == 0  # quaternions have no such singularity


@pytest.mark.parametrize("kwargs, run_kwargs, message", [
    ({"attitude_coordinates": "euler123"}, None, "attitude_coordinates must be"),
    ({"attitude_coordinates": "euler321", "rotation": "split"}, None, "not 'split'"),
    ({"attitude_coordinates": "euler321"}, {"integrator": "rosenbrock"}, "needs the 'dop853' or 'rk4'"),
])
def test_bad_settings_are_refused(kwargs, run_kwargs, message):
    with pytest.raises(ValueError, match=message):
        sim = Simulation("ECI", GravityModel.zonal(2), device="cpu", **kwargs)
        sim.add(Body("b", 1.0, shape=Box(1.0, 1.0, 1.0)), r=R0, v=V0)
        sim.run(10.0, **run_kwargs)
