"""User force and torque terms: composition, per-object parameters, closed-form motion."""

import os
import sys

import numpy as np
import pytest
import warp as wp

import avid_warp
from avid_warp import Body, Earth, ForceTerm, GravityModel, Simulation, Sphere
from avid_warp.kernels.dynamics import TermInput, Wrench

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples"))


@wp.func
def push_x(x: TermInput) -> Wrench:
    """Force along +x of the frame, magnitude in user column 0 [N]."""
    out = Wrench()
    out.force = wp.vec3d(x.user[x.obj, 0], wp.float64(0.0), wp.float64(0.0))
    out.torque = wp.vec3d()
    return out


@wp.func
def twist_z(x: TermInput) -> Wrench:
    """Torque about body z, magnitude in user column 1 [N m]."""
    out = Wrench()
    out.force = wp.vec3d()
    out.torque = wp.vec3d(wp.float64(0.0), wp.float64(0.0), x.user[x.obj, 1])
    return out


def test_user_force_and_torque_give_closed_form_motion(device):
    g = 9.80665
    terms = [ForceTerm(push_x, n_user=1), ForceTerm(twist_z, n_user=1)]
    sim = Simulation("ECI", GravityModel.uniform(g), earth=Earth.non_rotating(), device=device, terms=terms)
    body = Body("ball", 2.0, shape=Sphere(0.5))  # I = 2/5 m r^2 = 0.2 kg m^2
    force = np.array([1.0, 4.0, -3.0])
    torque = np.array([0.02, -0.01, 0.05])
    r0, v0 = np.array([0.0, 0.0, 1000.0]), np.array([10.0, 5.0, 50.0])
    sim.add_many(body, r=np.tile(r0, (3, 1)), v=np.tile(v0, (3, 1)), omega=(0.0, 0.0, 0.1),
                 user=np.stack([force, torque], 1))
    span = 20.0
    traj = sim.run(span, rtol=1e-13, atol=1e-13, record_every=5.0)
    t = traj.t[:, None]
    acc = np.stack([force / 2.0, np.zeros(3), np.full(3, -g)], 1)  # (3 objects, 3 axes)
    for k in range(len(traj.t)):
        expected = r0 + v0 * t[k] + 0.5 * acc * t[k] ** 2
        assert np.allclose(traj.position[k], expected, rtol=1e-12, atol=1e-9)
        assert np.allclose(traj.acceleration[k], acc, rtol=1e-12, atol=1e-12)
    alpha = torque / 0.2
    assert np.allclose(traj.angular_acceleration[-1][:, 2], alpha, rtol=1e-12)
    assert np.allclose(traj.omega[-1][:, 2], 0.1 + alpha * span, rtol=1e-12)
    yaw = 0.1 * span + 0.5 * alpha * span**2
    expected_yaw = np.angle(np.exp(1j * yaw))
    assert np.allclose(traj.euler_321[-1][:, 2], expected_yaw, atol=1e-9)
    assert np.allclose(traj.euler_rates[-1][:, 2], 0.1 + alpha * span, rtol=1e-12)


def test_drag_example_decays_at_the_analytic_rate(device):
    import user_force

    traj, ballistic = user_force.run(n=4, days=0.25, device=device)
    mu = GravityModel.point_mass().mu
    energy = 0.5 * np.sum(traj.velocity**2, axis=2) - mu / np.linalg.norm(traj.position, axis=2)
    sma = -mu / (2.0 * energy)  # semi-major axis, free of the orbit's short-period wobble
    rate = (sma[-1] - sma[0]) / (traj.t[-1] - traj.t[0])
    a = 0.5 * (sma[0] + sma[-1])  # density grows as the orbit sinks: take it at the mean radius
    rho = user_force.RHO_0 * np.exp(-(a - user_force.R_EARTH - user_force.H_REF) / user_force.H_SCALE)
    # circular orbit: da/dt = -B rho sqrt(mu a) (1 - x)^2 with the air turning with the Earth,
    # x = omega a cos(i) / v (the along-track part of omega x r, averaged over the orbit)
    x = avid_warp.constants.EARTH_OMEGA * a * np.cos(np.radians(51.6)) / np.sqrt(mu / a)
    expected = -ballistic * rho * np.sqrt(mu * a) * (1.0 - x) ** 2
    assert np.allclose(rate, expected, rtol=0.01)
    assert np.all(np.diff(sma, axis=0) < 0)  # drag only ever lowers the orbit


def test_force_term_rejects_non_warp_functions():
    with pytest.raises(TypeError, match="ForceTerm.func"):
        ForceTerm(lambda x: x)
    with pytest.raises(ValueError, match="n_user"):
        ForceTerm(push_x, n_user=-1)
    with pytest.raises(TypeError, match="terms"):
        Simulation(terms=[push_x])


def test_no_kernel_builds_adjoint_code():
    """Every kernel is forward-only: with adjoints the DOP853 module took 97 s to compile for CUDA
    (sm_90, NVRTC) instead of 3.3 s, and the cold-cache suite 2m43s instead of 1m12s."""
    import importlib
    import pkgutil

    import avid_warp.kernels as kernels
    from avid_warp.dynamics.forces import kernels_for

    def forward_only(kernel):
        return kernel.options.get("enable_backward", kernel.module.options["enable_backward"]) is False

    sim = Simulation("ECI", GravityModel.zonal(2), device="cpu")
    generated = list(kernels_for(sim.terms))
    assert len(generated) == 4 and all(forward_only(k) for k in generated)
    found = 0
    for info in pkgutil.iter_modules(kernels.__path__):
        module = importlib.import_module(f"avid_warp.kernels.{info.name}")
        for obj in vars(module).values():
            if isinstance(obj, wp.Kernel):
                found += 1
                assert forward_only(obj), f"{info.name}.{obj.key} would compile adjoint code"
    assert found >= 15  # the kernel files hold 18 kernels


def test_kernel_cache_never_hands_one_term_the_kernels_of_another(monkeypatch):
    """Terms created and dropped in a loop: CPython reuses the id of a collected function at once, so
    a cache keyed by id() returned the previous term's kernels. Compilation is stubbed out: each
    "kernel" is the label of the function it was built for."""
    import gc
    import types

    from avid_warp.dynamics import forces as forces
    from avid_warp.kernels import dynamics, integrate

    class Func:  # stands for a @wp.func: hashable by identity, collected when dropped
        def __init__(self, label):
            self.label = label

    monkeypatch.setattr(forces, "_KERNEL_CACHE", {})
    monkeypatch.setattr(dynamics, "compose_terms", lambda funcs: tuple(f.label for f in funcs))
    monkeypatch.setattr(dynamics, "make_derivative", lambda composed: (composed, None))
    monkeypatch.setattr(integrate, "make_integrators", lambda derivative, kick: derivative)
    for k in range(50):
        for label in (f"a{k}", f"b{k}"):
            term = types.SimpleNamespace(func=Func(label))
            assert forces.kernels_for([term]) == (label,)
            del term
            gc.collect()
    assert forces.kernels_for([]) == ()
