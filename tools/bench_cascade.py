"""ESA cascade's peer workload (issue 13): collisions on against collisions off.

20,000 random LEO orbits (altitude 400-1200 km, e < 0.02, isotropic inclination), bounding radius
U(0.1, 1) m, zonal gravity J2, 3DOF (no attitude), one day, DOP853 (rtol 1e-10), collision screening
every ``--interval`` seconds (mode "collide", margin 1 m). Prints per run: wall time, object-steps/s
(accepted DOP853 steps of all objects per wall second), simulated object-s/s, collisions found, and the
ratio on/off. Compilation is excluded (a short warm-up run first); each case runs ``--repeat`` times and
the fastest counts (the machine may be shared).

    python tools/bench_cascade.py --n 20000 --hours 24 --repeat 2
    AVID_WARP_CPU_THREADS=1 python tools/bench_cascade.py          # one screening/propagation thread
"""

import argparse
import time

import numpy as np

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.collision.screen import CollisionConfig
from avid_warp.frames import Earth
from avid_warp.generators import leo_shell


def population(n, *, collisions, interval, device, seed=1):
    """The peer workload's Simulation (radii U(0.1, 1) m), with or without collision screening."""
    r, v = leo_shell(n, seed=seed, alt_min=400e3, alt_max=1200e3, ecc_max=0.02)
    radius = np.random.default_rng(seed + 1).uniform(0.1, 1.0, n)
    cfg = CollisionConfig(interval=interval) if collisions else None
    sim = Simulation("ECI", GravityModel.zonal(2), earth=Earth.non_rotating(), device=device, attitude=False,
                     capacity=max(n, 1), collisions=cfg)
    sim.add_many([Body("debris", 1.0, shape=Sphere(float(x))) for x in radius], r=r, v=v)
    return sim


def one_run(n, *, collisions, interval, span, device):
    sim = population(n, collisions=collisions, interval=interval, device=device)
    start = time.perf_counter()
    traj = sim.run(span, record_every=span)
    wall = time.perf_counter() - start
    steps = int(np.sum(traj.steps))
    found = sim.collision_count if collisions else 0
    return wall, steps, found


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000)
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--interval", type=float, default=60.0, help="collision interval [s]")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--only", choices=("on", "off", "both"), default="both")
    args = parser.parse_args(argv)
    span = args.hours * 3600.0
    one_run(64, collisions=True, interval=args.interval, span=2 * args.interval, device=args.device)  # compile
    one_run(64, collisions=False, interval=args.interval, span=2 * args.interval, device=args.device)
    print(f"# peer workload: N {args.n}, {args.hours:g} h, J2, 3DOF, interval {args.interval:g} s, "
          f"device {args.device}, fastest of {args.repeat}")
    print(f"{'case':>4} {'wall s':>8} {'obj-steps/s':>12} {'obj-s/s':>10} {'collisions':>10}  (all runs, s)")
    walls = {}
    for case in (("on", "off") if args.only == "both" else (args.only,)):
        runs = [one_run(args.n, collisions=case == "on", interval=args.interval, span=span, device=args.device)
                for _ in range(args.repeat)]
        wall, steps, found = min(runs)
        walls[case] = wall
        print(f"{case:>4} {wall:>8.2f} {steps / wall:>12.3e} {args.n * span / wall:>10.3e} {found:>10}  "
              + " ".join(f"{w:.2f}" for w, _, _ in runs), flush=True)
    if len(walls) == 2:
        print(f"on / off = {walls['on'] / walls['off']:.2f}")
    return walls


if __name__ == "__main__":
    main()
