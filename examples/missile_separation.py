"""Example: a missile splits into a booster (cylinder) and a re-entry vehicle (cone), both tumbling.

The separation is a planned event (time table); its impulse pair (axial push plus a seeded random
off-axis part) is internal, so the system's momentum and angular momentum are unchanged.

    python examples/missile_separation.py [--duration 300] [--device cpu]
"""

import argparse

import numpy as np

import avid_warp
from avid_warp.events import EventLayer
from avid_warp.events.separation import ChildPose, Impulse, composite_body


def missile():
    """(parent Body, children ChildPose list in the parent's body frame): booster aft, RV forward."""
    booster = avid_warp.Body("booster", 2000.0, shape=avid_warp.Cylinder(0.6, 6.0))
    rv = avid_warp.Body("rv", 400.0, shape=avid_warp.Cone(0.6, 2.0))
    parts = [ChildPose(booster, np.array([0.0, 0.0, 0.0])), ChildPose(rv, np.array([0.0, 0.0, 3.5]))]
    return composite_body("missile", parts)


def run(duration=300.0, *, t_sep=60.0, device=None, seed=11, record_every=10.0):
    """Ballistic flight above the atmosphere under J2, separation at ``t_sep``; returns (sim, traj)."""
    parent, children = missile()
    events = EventLayer(seed=seed)
    axis = children[1].r_parent - children[0].r_parent
    axis = axis / np.linalg.norm(axis)
    mid = 0.5 * (children[0].r_parent + children[1].r_parent)
    push = [Impulse(1, 0, mid, 800.0 * axis)]  # N s: RV forward, booster back
    jitter = {"n": 1, "pairs": ((1, 0),), "magnitude": (20.0, 60.0), "point_low": mid - 0.6,
              "point_high": mid + 0.6, "cone_half_angle": np.pi}
    sim = avid_warp.Simulation("ECI", avid_warp.GravityModel.zonal(2), device=device, events=events)
    r0 = np.array([6678e3, 0.0, 0.0])
    v0 = np.array([1500.0, 6500.0, 1500.0])
    q0 = np.array([0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)])  # nose (body z) along ECI x
    index = sim.add(parent, r=r0, v=v0, q=q0, omega=[0.0, 0.01, 0.0], suborbital=True)  # a ballistic arc
    events.schedule(t_sep, "separation", [index], children=children, impulses=push, random_impulses=jitter)
    traj = sim.run(duration, record_every=record_every)
    return sim, traj


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--device", default=None)
    args = parser.parse_args(argv)
    sim, traj = data = run(args.duration, device=args.device)
    for i in range(1, sim.population.obj_count):
        w = traj.omega[-1, i]
        print(f"{sim.population.name(i):>14}: |omega| = {np.linalg.norm(w):.4f} rad/s, "
              f"distance from the other part {np.linalg.norm(traj.position[-1, 1] - traj.position[-1, 2]):.1f} m")
    return data


if __name__ == "__main__":
    main()
