"""Wall time per collision response against the population size (issue 13 item 2).

A LEO shell of N objects (``generators.leo_shell``, point-mass gravity, 0.1 m spheres) plus K pairs
built to collide: in each pair a 1 kg sphere of radius 0.5 m approaches a second one along the orbit
normal at 1 m/s, the impacts spread over the stretch. The same population with the approaching
spheres turned round (no collision) is the reference; both run one stretch (16 intervals of 20 s)
with collisions on. Time per collision = (wall with collisions - wall without) / collisions logged.

    python tools/bench_collision_response.py --n 10000,100000 --pairs 40 --device cpu
"""

import argparse
import time

import numpy as np

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.collision.screen import CollisionConfig
from avid_warp.generators import leo_shell

MU = 3.986004418e14
INTERVAL = 20.0
SPAN = 16 * INTERVAL


def population(n, pairs, collide, device, seed=1):
    r, v = leo_shell(n, seed=seed)
    rng = np.random.default_rng(seed + 1)
    base_r, base_v = leo_shell(pairs, seed=seed + 2)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False,
                     collisions=CollisionConfig(interval=INTERVAL), capacity=n + 2 * pairs)
    sim.add_many(Body("debris", 1.0, shape=Sphere(0.1)), r=r, v=v)
    t_hit = rng.uniform(0.05, 0.95, pairs) * SPAN
    z = np.cross(base_r, base_v)
    z /= np.linalg.norm(z, axis=1)[:, None]
    gap = 1.0 + 1.0 * t_hit  # centre distance: contact (1 m) plus 1 m/s x t_hit
    sign = 1.0 if collide else -1.0
    sim.add_many(Body("striker", 1.0, shape=Sphere(0.5)), r=base_r - gap[:, None] * z, v=base_v + sign * z)
    sim.add_many(Body("target", 1.0, shape=Sphere(0.5)), r=base_r, v=base_v)
    return sim


def wall(n, pairs, collide, device):
    sim = population(n, pairs, collide, device)
    start = time.perf_counter()
    sim.run(SPAN, record_every=SPAN)
    return time.perf_counter() - start, sim.collision_count


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", default="10000,100000", help="comma-separated background population sizes")
    parser.add_argument("--pairs", type=int, default=40, help="colliding pairs added")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeat", type=int, default=2, help="runs per case (the fastest counts)")
    args = parser.parse_args()
    wall(200, 2, True, args.device)  # compile first
    print(f"{'N':>9} {'collisions':>10} {'with [s]':>9} {'without [s]':>11} {'per collision [ms]':>19}")
    for n in (int(x) for x in args.n.split(",")):
        with_ = min(wall(n, args.pairs, True, args.device) for _ in range(args.repeat))
        without = min(wall(n, args.pairs, False, args.device) for _ in range(args.repeat))
        per = (with_[0] - without[0]) / max(with_[1], 1) * 1e3
        print(f"{n:>9} {with_[1]:>10} {with_[0]:>9.3f} {without[0]:>11.3f} {per:>19.2f}", flush=True)


if __name__ == "__main__":
    main()
