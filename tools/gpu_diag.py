"""Stage-by-stage timing of one collision chunk on a device (diagnoses a slow or stuck stage)."""
import faulthandler
import sys
import time

import warp as wp

faulthandler.dump_traceback_later(float(sys.argv[3]) if len(sys.argv) > 3 else 60.0, exit=True)
from avid_warp.bench_collide import _simulation  # noqa: E402
from avid_warp.collisions import CollisionConfig, Screener  # noqa: E402
from avid_warp.generators import leo_shell  # noqa: E402

dev, n = sys.argv[1], int(sys.argv[2])
r, v = leo_shell(n, seed=n)
sim = _simulation(r, v, degree=2, radius=1.0, device=dev)
scr = Screener(CollisionConfig(interval=20.0), dev)
for name in ["_spheres", "_population_stats", "_radial_bins", "_hash", "_query_order", "_candidates", "_closest_approach"]:
    f = getattr(scr, name)

    def wrap(*a, _f=f, _n=name, **k):
        t = time.perf_counter()
        print("start", _n, flush=True)
        out = _f(*a, **k)
        wp.synchronize()
        print(f"  {_n} {time.perf_counter() - t:.4f} s", flush=True)
        return out
    setattr(scr, name, wrap)
for rep in range(2):
    t = time.perf_counter()
    dense = sim.advance_dense(120.0, 20.0)
    wp.synchronize()
    print(f"advance_dense {time.perf_counter() - t:.4f} s", flush=True)
    rec = scr.screen(*dense, sim.population.obj_radius, sim.population.obj_active, sim.population.obj_count)
    print("stats", {k: scr.stats[k] for k in ("candidates", "visits", "radial_bins", "dims")}, flush=True)
