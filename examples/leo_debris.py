"""Example: a satellite among LEO debris under zonal gravity (J2..J6), one orbit, 6DOF.

    python examples/leo_debris.py [--n 2000] [--hours 1.5] [--device cpu]

Runs on CUDA when present, else on Warp's CPU device. Prints a summary; ``run`` returns (sim, trajectory).
"""

import argparse
import time

import numpy as np

import avid_warp
from avid_warp.generators import leo_shell


def run(n_debris=2000, hours=1.5, *, device=None, seed=7, record_every=None):
    """Propagate one satellite plus ``n_debris`` debris for ``hours``, sampled every ``record_every`` [s]
    (default: the whole intervals nearest to 600 s); returns (sim, trajectory)."""
    duration = hours * 3600.0
    if record_every is None:
        record_every = duration / max(1, round(duration / 600.0))
    gravity = avid_warp.GravityModel.zonal(6)
    sim = avid_warp.Simulation("ECI", gravity, device=device, capacity=n_debris + 1)
    sat = avid_warp.Body("sat", 1200.0, shape=avid_warp.Box(2.0, 1.5, 1.2))
    r_sat, v_sat = leo_shell(1, seed=seed)
    sim.add(sat, r=r_sat[0], v=v_sat[0], omega=[0.0, 0.0, 0.001])
    debris = avid_warp.Body("debris", 0.5, shape=avid_warp.Sphere(0.05))
    r, v = leo_shell(n_debris, seed=seed + 1)
    rng = np.random.default_rng(seed)
    sim.add_many(debris, r=r, v=v, omega=rng.normal(0.0, 0.05, (n_debris, 3)))
    traj = sim.run(duration, rtol=1e-10, atol=1e-6, record_every=record_every)
    return sim, traj


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="number of debris objects")
    parser.add_argument("--hours", type=float, default=1.5, help="simulated time [h]")
    parser.add_argument("--device", default=None, help="Warp device (cpu, cuda:0)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    sim, traj = data = run(args.n, args.hours, device=args.device)
    wall = time.perf_counter() - start
    alt = np.linalg.norm(traj.position[-1], axis=1) - 6378137.0
    n_obj = traj.position.shape[1]
    print(f"device {sim.device}: {n_obj} objects, {traj.t[-1]:.0f} s simulated in {wall:.1f} s wall "
          f"({n_obj * traj.t[-1] / wall:.3g} object-s/s), {int(traj.steps.sum())} object-steps")
    print(f"satellite after {traj.t[-1]:.0f} s: r = {traj.position[-1, 0]} m, "
          f"euler_321 = {np.degrees(traj.euler_321[-1, 0])} deg")
    print(f"debris altitude range {alt[1:].min() / 1e3:.1f} .. {alt[1:].max() / 1e3:.1f} km")
    return data


if __name__ == "__main__":
    main()
