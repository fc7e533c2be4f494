"""Work-precision of DOP853 and RODAS4 (``avid_warp.dynamics.stiff.Rosenbrock``) on a stiff case.

The case: N small bodies (1 kg, 0.1 m) on the LEO benchmark shell (bench/common.py's ``leo_shell``), in ECI
under a point mass with the Earth turning, each under a strong linear damping against the co-rotating
air, F = -c m (v - omega_E x r) with c = 1e4 1/s (a user ``ForceTerm``). Each body is carried by the air
within about a millisecond (a transient of ~0.75 m from orbital speed), then sinks at g / c ~ 1 mm/s:
DOP853's step is held near its stability limit, ~6.4 / c (measured), at any tolerance, while RODAS4
(L-stable) resolves the transient and then steps as long as the slow motion allows.

Each row: method and rtol, wall time of the timed launch (the kernels compiled and warmed first), steps
per object (accepted + rejected), and the largest position [m] and velocity [m/s] error after the span on
the first ``sample`` objects against scipy's Radau IIA at rtol 1e-12 of the same equations (written here);
that reference's own position error is a few micrometres (rtol 1e-12 of 6.8e6 m per step), the floor of
the position column.
"""

import functools

import numpy as np

from ..generators import leo_shell

DAMPING = 1e4
"""c = damping force / (mass * relative speed) of the stiff case [1/s]."""
RTOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)
"""Relative tolerances of the table."""
REFERENCE_RTOL = 1e-12
"""Tolerance of scipy's Radau reference (atol the same, SI units)."""


@functools.lru_cache(maxsize=None)
def damping_term():
    """The ``ForceTerm`` F = -c m v_rel, c from user column 0 [1/s], v_rel against the co-rotating air."""
    import warp as wp  # lazy: Warp is not needed to parse the CLI

    from ..dynamics.forces import ForceTerm  # lazy: with Warp
    from ..kernels.dynamics import TermInput, Wrench, ecf_to_sim  # lazy: Warp kernels

    @wp.func
    def air_damping(x: TermInput) -> Wrench:
        out = Wrench()
        out.force = ecf_to_sim(x, -x.user[x.obj, 0] * x.mass * x.v_ecf)
        out.torque = wp.vec3d()
        return out

    return ForceTerm(air_damping, name="air damping", n_user=1)


def stiff_simulation(r, v, device, c=DAMPING):
    """A 3DOF Simulation of len(r) damped bodies at states r, v (n, 3) [m, m/s], ECI, point mass."""
    from .. import Body, GravityModel, Simulation, Sphere  # lazy: the simulator imports Warp

    sim = Simulation("ECI", GravityModel.point_mass(), device=device, attitude=False, terms=[damping_term()],
                     capacity=max(len(r), 1))
    sim.add_many(Body("debris", 1.0, shape=Sphere(0.1)), r=r, v=v, user=np.full((len(r), 1), float(c)))
    return sim


def reference_states(mu, omega_earth, r, v, span, c=DAMPING):
    """(r, v) (k, 3) after ``span`` [s] by scipy's Radau IIA at REFERENCE_RTOL, with the analytic Jacobian, of
    r'' = -mu r / |r|^3 - c (r' - omega_E z x r) (ECI)."""
    from scipy.integrate import solve_ivp  # lazy: scipy only for the reference

    w = np.array([0.0, 0.0, omega_earth])
    w_cross = np.array([[0.0, -omega_earth, 0.0], [omega_earth, 0.0, 0.0], [0.0, 0.0, 0.0]])

    def rhs(t, y):
        return np.concatenate([y[3:], -mu * y[:3] / np.linalg.norm(y[:3]) ** 3 - c * (y[3:] - np.cross(w, y[:3]))])

    def jac(t, y):
        n = np.linalg.norm(y[:3])
        out = np.zeros((6, 6))
        out[:3, 3:] = np.eye(3)
        out[3:, :3] = -mu / n**3 * (np.eye(3) - 3.0 * np.outer(y[:3], y[:3]) / n**2) + c * w_cross
        out[3:, 3:] = -c * np.eye(3)
        return out

    ends = []
    for ri, vi in zip(r, v):
        sol = solve_ivp(rhs, (0.0, span), np.concatenate([ri, vi]), method="Radau", rtol=REFERENCE_RTOL,
                        atol=REFERENCE_RTOL, jac=jac)
        if not sol.success:
            raise RuntimeError(f"the Radau reference failed: {sol.message}")
        ends.append(sol.y[:, -1])
    ends = np.array(ends)
    return ends[:, :3], ends[:, 3:]


HEADER = f"{'method':>12} {'rtol':>7} {'wall s':>9} {'steps/obj':>10} {'err r m':>9} {'err v m/s':>9}"


def bench_stiff(n=1000, *, rtols=RTOLS, span=10.0, sample=8, device="cpu", seed=7, out=print):
    """Print and return the work-precision rows (dicts) of DOP853 and RODAS4 at each of ``rtols`` (atol 1e-9)
    on ``n`` damped bodies over ``span`` [s]."""
    from ..device import pick_device  # lazy: Warp
    from ..dynamics.integrators import DOP853  # lazy: with the stepping code
    from ..dynamics.stiff import Rosenbrock, advance_population  # lazy: Warp kernels

    dev = pick_device(device)
    r, v = leo_shell(n, seed=seed)
    k = min(sample, n)
    probe = stiff_simulation(r[:1], v[:1], dev)
    ref_r, ref_v = reference_states(probe.gravity.mu, probe.earth.omega, r[:k], v[:k], span)
    out(f"# bench stiff: {n} bodies, c = {DAMPING:g} 1/s against the co-rotating air, point mass, {span:g} s, "
        f"device {dev}; errors: max over {k} objects against scipy Radau rtol {REFERENCE_RTOL:g}")
    out(HEADER)
    rows = []
    for rtol in rtols:
        for integ in (DOP853(rtol=rtol, atol=1e-9, max_steps=10**7), Rosenbrock(rtol=rtol, atol=1e-9)):
            advance_population(stiff_simulation(r[:2], v[:2], dev), integ, 1e-3)  # compile and warm
            sim = stiff_simulation(r, v, dev)
            wall, accepted, rejected = advance_population(sim, integ, span)
            pop = sim.population
            dr = np.linalg.norm(pop.numpy("obj_r")[:k] - ref_r, axis=1).max()
            dv = np.linalg.norm(pop.numpy("obj_v")[:k] - ref_v, axis=1).max()
            row = {"method": integ.name, "rtol": rtol, "wall": wall, "steps_per_obj": float(np.mean(accepted + rejected)),
                   "err_r_m": float(dr), "err_v_m_s": float(dv)}
            rows.append(row)
            out(f"{row['method']:>12} {rtol:>7.0e} {wall:>9.3g} {row['steps_per_obj']:>10.1f} {dr:>9.2e} {dv:>9.2e}")
    return rows


def add_arguments(parser):
    """Options of ``avid-warp bench stiff`` (or of ``bench propagate --stiff``)."""
    parser.add_argument("--n", type=int, default=1000, help="number of damped bodies")
    parser.add_argument("--span", type=float, default=10.0, help="simulated span [s]")
    parser.add_argument("--sample", type=int, default=8, help="objects checked against scipy's Radau")
    parser.add_argument("--device", default="cpu", help="Warp device")


def main(args):
    return bench_stiff(args.n, span=args.span, sample=args.sample, device=args.device)
