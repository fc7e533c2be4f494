"""CPU vs CUDA agreement of the same runs (6DOF J2..J6 + gradient torque in ECF, DOP853 and RK4; a
collision cascade). Prints the largest differences per quantity. Used by gpu_job.sh."""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples"))

import avid_warp  # noqa: E402
from avid_warp.generators import leo_shell  # noqa: E402


def run(device, method):
    sim = avid_warp.Simulation("ECF", avid_warp.GravityModel.harmonics(8, gradient_torque=True), device=device)
    r, v = leo_shell(500, seed=4)
    rng = np.random.default_rng(4)
    sim.add_many(avid_warp.Body("b", 10.0, shape=avid_warp.Box(1.0, 0.5, 0.2)), r=r, v=v - np.cross([0, 0, 7.292115e-5], r),
                 omega=rng.normal(0, 0.05, (500, 3)))
    kwargs = {"rtol": 1e-10} if method == "dop853" else {"integrator": "rk4", "dt": 2.0}
    return sim.run(3600.0, record_every=1800.0, **kwargs)


for method in ("dop853", "rk4"):
    a, b = run("cpu", method), run("cuda:0", method)
    for name in ("position", "velocity", "q", "omega", "acceleration"):
        x, y = getattr(a, name), getattr(b, name)
        rel = np.max(np.abs(x - y)) / np.max(np.abs(x))
        print(f"{method:>7} {name:>13}: max |cpu - cuda| / max |cpu| = {rel:.2e}", flush=True)
    print(f"{method:>7} steps equal: {np.array_equal(a.steps, b.steps)}", flush=True)

import fragmentation_cascade as cascade  # noqa: E402

out = {}
for device in ("cpu", "cuda:0"):
    sim, _, mass0 = cascade.run(100, 1.0, margin=30e3, device=device)
    out[device] = (sim.collision_count, sim.population.obj_count, sim.collision_log["time"])
    print(f"cascade on {device}: {sim.collision_count} collisions, {sim.population.obj_count} objects, "
          f"times {np.round(sim.collision_log['time'], 6)}", flush=True)
