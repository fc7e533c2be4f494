"""Example: a force term of your own, written as a Warp function, without editing the package.

Atmospheric drag with an exponential density model acts on LEO debris whose ballistic coefficients
(Cd A / m) differ per object; the per-object value is column 0 of the user parameter table.

    python examples/user_force.py [--n 100] [--days 2] [--device cpu]
"""

import argparse

import numpy as np
import warp as wp

import avid_warp
from avid_warp.kernels.dynamics import TermInput, Wrench, ecf_to_sim

RHO_0 = 3.6e-11  # density at H_REF [kg/m^3] (order of magnitude of a moderate-activity atmosphere)
H_REF = 400e3  # reference altitude [m]
H_SCALE = 58e3  # density scale height near 400 km [m]
R_EARTH = 6378137.0  # spherical Earth for the altitude [m]


@wp.func
def exponential_drag(x: TermInput) -> Wrench:
    """Drag force [N] against the velocity relative to the co-rotating air, F = -1/2 rho |v| v Cd A."""
    altitude = wp.length(x.r_ecf) - wp.float64(R_EARTH)
    rho = wp.float64(RHO_0) * wp.exp(-(altitude - wp.float64(H_REF)) / wp.float64(H_SCALE))
    ballistic = x.user[x.obj, 0]  # Cd A / m [m^2/kg]
    v_rel = x.v_ecf  # air turns with the Earth
    f_ecf = -wp.float64(0.5) * rho * ballistic * x.mass * wp.length(v_rel) * v_rel
    out = Wrench()
    out.force = ecf_to_sim(x, f_ecf)  # forces are returned in the simulation frame
    out.torque = wp.vec3d()
    return out


DRAG = avid_warp.ForceTerm(exponential_drag, name="exponential drag", n_user=1)


def run(n=100, days=2.0, *, device=None, altitude=400e3, seed=3, record_every=None):
    """Circular orbits at ``altitude`` [m] with ballistic coefficients in [0.005, 0.05] m^2/kg, sampled every
    ``record_every`` [s] (default: the whole intervals nearest to an hour); returns (trajectory, Cd A / m (n,))."""
    duration = days * 86400.0
    if record_every is None:
        record_every = duration / max(1, round(duration / 3600.0))
    sim = avid_warp.Simulation("ECI", avid_warp.GravityModel.point_mass(), device=device, attitude=False,
                               terms=[DRAG])
    rng = np.random.default_rng(seed)
    a = R_EARTH + altitude
    phase = rng.uniform(0.0, 2 * np.pi, n)
    inc = np.radians(51.6)
    r = a * np.stack([np.cos(phase), np.sin(phase) * np.cos(inc), np.sin(phase) * np.sin(inc)], 1)
    speed = np.sqrt(sim.gravity.mu / a)
    v = speed * np.stack([-np.sin(phase), np.cos(phase) * np.cos(inc), np.cos(phase) * np.sin(inc)], 1)
    ballistic = rng.uniform(0.005, 0.05, n)
    sim.add_many(avid_warp.Body("debris", 1.0, shape=avid_warp.Sphere(0.1)), r=r, v=v, user=ballistic[:, None])
    traj = sim.run(duration, rtol=1e-11, record_every=record_every)
    return traj, ballistic


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100)
    parser.add_argument("--days", type=float, default=2.0)
    parser.add_argument("--device", default=None)
    args = parser.parse_args(argv)
    traj, ballistic = data = run(args.n, args.days, device=args.device)
    drop = np.linalg.norm(traj.position[0], axis=1) - np.linalg.norm(traj.position[-1], axis=1)
    order = np.argsort(ballistic)
    for i in order[:: max(len(order) // 5, 1)]:
        print(f"Cd A/m = {ballistic[i]:.4f} m^2/kg: radius dropped {drop[i]:8.1f} m in {args.days:g} days")
    return data


if __name__ == "__main__":
    main()
