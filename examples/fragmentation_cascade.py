"""Example: a fragmentation cascade in LEO with enlarged radii, break-ups spawning new generations.

Every object's bounding sphere is inflated by the collision margin (as cascade studies do to get
statistics from a small population); collisions above the NASA model's 40 J/g become break-ups whose
fragments collide again later. Prints the generations and the invariants.

    python examples/fragmentation_cascade.py [--n 10000] [--hours 6] [--margin 500] [--device cpu]
"""

import argparse
import time

import numpy as np

import avid_warp
from avid_warp.collision.step import Cascade
from avid_warp.collision.screen import CollisionConfig
from avid_warp.generators import leo_shell


REENTRY_ALTITUDE = 100e3
"""Height [m] below which an object counts as re-entered and is removed."""


def reentered_mass(sim):
    """Mass [kg] of the objects removed by re-entry events."""
    mass = sim.population.numpy("obj_mass")
    return float(sum(mass[list(outcome.removed)].sum() for event, outcome in sim.events.applied
                     if event.kind == "reentry"))


def generations(sim, n_initial):
    """Generation of every object: 0 for the initial population, 1 + the parents' highest for fragments."""
    gen = np.zeros(sim.population.obj_count, dtype=int)
    lineage = sim.events.lineage
    for child, parents in zip(lineage["child"], lineage["parents"]):
        gen[child] = 1 + max(gen[p] for p in parents)
    return gen


def run(n=10000, hours=6.0, *, margin=500.0, device=None, seed=21, lc_min=0.5, record_every=None):
    """Propagate ``n`` satellites (500 kg boxes) in a 700-800 km shell with collisions and break-ups,
    sampled every ``record_every`` [s] (default: the whole intervals nearest to 1800 s); returns
    (sim, trajectory, initial mass [kg])."""
    duration = hours * 3600.0
    if record_every is None:
        record_every = duration / max(1, round(duration / 1800.0))
    gravity = avid_warp.GravityModel.zonal(2)
    # with spheres inflated by the margin, a fragment is often born inside a third object's sphere: a
    # contact of the cascade model, not an input error (the default "reject" would stop the run)
    config = CollisionConfig(interval=10.0, margin=margin, overlap="contact")
    sim = avid_warp.Simulation("ECI", gravity, device=device, attitude=False, capacity=4 * n, collisions=config,
                               cascade=Cascade(lc_min=lc_min, no_collide_s=3600.0, sphere_contact=True),
                               # fragments flung towards the Earth re-enter: removed below 100 km (they
                               # used to be integrated on through the ground)
                               events=avid_warp.EventLayer(seed=seed, reentry_altitude=REENTRY_ALTITUDE))
    r, v = leo_shell(n, seed=seed, alt_min=700e3, alt_max=800e3)
    sim.add_many(avid_warp.Body("sat", 500.0, shape=avid_warp.Box(1.5, 1.5, 1.5)), r=r, v=v)
    mass0 = float(sim.population.numpy("obj_mass").sum())
    traj = sim.run(duration, rtol=1e-9, record_every=record_every, store=False)
    return sim, traj, mass0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10000)
    parser.add_argument("--hours", type=float, default=6.0)
    parser.add_argument("--margin", type=float, default=500.0, help="collision margin added to radii [m]")
    parser.add_argument("--device", default=None)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    sim, _, mass0 = data = run(args.n, args.hours, margin=args.margin, device=args.device)
    wall = time.perf_counter() - start
    pop = sim.population
    active = pop.numpy("obj_active").astype(bool)
    gen = generations(sim, args.n)
    kinds = [event.kind for event, _ in sim.events.applied]
    print(f"{sim.collision_count} collisions, {kinds.count('collision_breakup')} break-ups, "
          f"{kinds.count('reentry')} re-entries, {pop.obj_count} objects ({active.sum()} live) in {wall:.1f} s")
    for g in range(gen.max() + 1):
        print(f"generation {g}: {np.sum(gen == g)} objects, {np.sum((gen == g) & active)} live")
    print(f"live mass {pop.numpy('obj_mass')[active].sum():.6f} kg + re-entered {reentered_mass(sim):.6f} kg "
          f"of {mass0:.6f} kg")
    return data


if __name__ == "__main__":
    main()
