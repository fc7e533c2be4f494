"""GPU vs Warp CPU device, same code and N in one process (1 and all CPU threads). Used by gpu_job.sh.

Usage: gpu_ratio.py N GPU_SPAN CPU_SPAN [s]. Rates are object-steps/s (each object's step cost does not
depend on the span), so the CPU may run a shorter span than the GPU, which needs a long one (a day:
288 steps per object) to be saturated.
"""
import os
import sys
import time

import warp as wp

from avid_warp import GravityModel
from avid_warp.bench.common import leo_simulation as _sim

n, gpu_span = int(sys.argv[1]), float(sys.argv[2])
cpu_span = float(sys.argv[3]) if len(sys.argv) > 3 else gpu_span
gravity = GravityModel.zonal(6)
rates = {}
for device, threads, span in (("cuda:0", None, gpu_span), ("cpu", "1", cpu_span), ("cpu", str(os.cpu_count()), cpu_span)):
    if threads:
        os.environ["AVID_WARP_CPU_THREADS"] = threads
    _sim(gravity, 16, device).run(60.0, rtol=1e-9)
    sim = _sim(gravity, n, device)
    wp.synchronize()
    start = time.perf_counter()
    traj = sim.run(span, rtol=1e-9, atol=1e-6, store=False)
    wp.synchronize()
    wall = time.perf_counter() - start
    rates[(device, threads)] = traj.steps.sum() / wall
    print(f"{device} threads={threads}: N={n} span {span:g} s dop853:1e-9 {rates[(device, threads)]:.3e} object-steps/s "
          f"{n * span / wall:.3e} object-s/s ({wall:.3g} s)", flush=True)
gpu = rates[("cuda:0", None)]
for (device, threads), rate in rates.items():
    if device == "cpu":
        print(f"GPU / CPU ({threads} threads): {gpu / rate:.0f}x")
