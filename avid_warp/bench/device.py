"""``avid-warp bench device``: propagation throughput against the hardware (GPU or CPU device).

For each N and method it prints object-steps/s, simulated object-seconds per wall second, the
position error after the span on a sample (zonal fields: against heyoka's Taylor integrator at tolerance
1e-15 when heyoka is installed, bench/heyoka_ref.py; else and for harmonics: against avid_warp's own
DOP853 at rtol 1e-13; the ``ref`` column says which), the bytes the
kernel moves per object-step (state and model arrays read and written per launch divided by the
steps of that launch), the achieved fraction of the measured device copy bandwidth, and the device
memory per object. ``--cpu-ratio N`` also times the same code on Warp's CPU device at N objects
in the same process and prints the ratio. ``--drag exponential,msis,aero-exponential,aero-msis`` (and
``--attitude``, ``--rotation``) times the cannonball drag or a coefficient table (force and 6DOF
moment) against the same gravity-only run instead (``avid_warp.bench.drag``).
"""

import time

import numpy as np

from .. import Body, GravityModel, Simulation, Sphere
from ..device import init_warp, pick_device
from ..dynamics.gravity import load_coefficients
from ..frames import Earth
from . import drag as bench_drag, heyoka_ref
from .common import leo_simulation, parse_specs

DAY = 86400.0
# bytes one launch reads and writes per object: r, v, w (3 x 24 read + write), q (32 x 2), mass,
# inertia, active, h, status and step counters
BYTES_PER_OBJECT_LAUNCH = 3 * 24 * 2 + 32 * 2 + 8 + 24 + 4 + 8 * 2 + 4 * 3


def copy_bandwidth(wp, device, n_bytes=1 << 30, repeats=5):
    """Measured device-to-device copy bandwidth [B/s] (read + write counted)."""
    n = n_bytes // 8
    a = wp.zeros(n, dtype=wp.float64, device=device)
    b = wp.empty(n, dtype=wp.float64, device=device)
    wp.copy(b, a)
    wp.synchronize_device(device)
    start = time.perf_counter()
    for _ in range(repeats):
        wp.copy(b, a)
    wp.synchronize_device(device)
    return 2.0 * n * 8 * repeats / (time.perf_counter() - start)


def _sim(gravity, n, device, attitude=True, seed=1):
    """n LEO objects (the first k of a population of n are the same as those of any larger one)."""
    return leo_simulation(gravity, n, device, attitude=attitude, seed=seed)


def _timed(wp, sim, span, method):
    name, value = method
    kwargs = {"rtol": value, "atol": 1e-6} if name == "dop853" else {"integrator": "rk4", "dt": value}
    wp.synchronize_device(sim.device)
    start = time.perf_counter()
    traj = sim.run(span, store=False, **kwargs)  # no host samples: time the propagation only
    wp.synchronize_device(sim.device)
    return time.perf_counter() - start, traj


def run_table(sizes, methods, *, device=None, span=DAY, gravity_specs=("zonal:6", "harmonics:20"), sample=64,
              cpu_ratio=None, out=print):
    wp = init_warp()
    dev = pick_device(device)
    bw = copy_bandwidth(wp, dev) if dev.is_cuda else float("nan")
    out(f"# bench device: {dev} ({getattr(dev, 'name', '')}), copy bandwidth {bw / 1e9:.0f} GB/s, span {span:g} s")
    out(f"{'gravity':>12} {'N':>9} {'method':>13} {'wall s':>8} {'steps/obj':>9} {'obj-steps/s':>12} {'obj-s/s':>10} "
        f"{'err m':>9} {'ref':>7} {'B/obj-step':>10} {'bw frac':>8} {'B/obj':>6}")
    rows = []
    for spec in gravity_specs:
        kind, _, deg = spec.partition(":")
        gravity = GravityModel.zonal(int(deg)) if kind == "zonal" else GravityModel.harmonics(int(deg))
        for n in sizes:
            for method in methods:
                warm = _sim(gravity, 16, dev)
                _timed(wp, warm, 60.0, method)
                sim = _sim(gravity, n, dev)
                start = sim.state()
                mem = _memory_per_object(sim)
                wall, traj = _timed(wp, sim, span, method)
                steps = float(traj.steps.sum())
                err, ref = _error(gravity, start, sim.state(), span, sample, dev)
                launches = 1
                b_step = BYTES_PER_OBJECT_LAUNCH * launches * n / max(steps, 1.0)
                frac = (b_step * steps / wall) / bw if bw == bw else float("nan")
                row = {"gravity": spec, "n": n, "method": f"{method[0]}:{method[1]:g}", "wall": wall,
                       "steps_per_obj": steps / n, "obj_steps_per_s": steps / wall, "obj_s_per_s": n * span / wall,
                       "err_m": err, "reference": ref, "bytes_per_obj_step": b_step, "bw_fraction": frac, "bytes_per_obj": mem}
                rows.append(row)
                out(f"{spec:>12} {n:>9} {row['method']:>13} {wall:>8.3g} {row['steps_per_obj']:>9.0f} "
                    f"{row['obj_steps_per_s']:>12.3e} {row['obj_s_per_s']:>10.3e} {err:>9.2e} {ref:>7} {b_step:>10.3g} "
                    f"{frac:>8.1e} {mem:>6.0f}")
    if cpu_ratio:
        _cpu_ratio(wp, dev, cpu_ratio, methods[0], out)
    return rows


def _error(gravity, start, end, span, sample, dev):
    """(largest position error [m] after ``span`` on the first ``sample`` objects, reference name): against
    heyoka at tolerance 1e-15 for a zonal field when heyoka is installed ("heyoka"), else against DOP853 at
    rtol 1e-13 ("self")."""
    k = min(sample, len(start["r"]))
    hy = heyoka_ref.load_heyoka() if gravity.kind == "zonal" else None
    if hy is not None:
        c, _ = load_coefficients(gravity.model, gravity.degree)
        j_n = -c[:, 0] * np.sqrt(2.0 * np.arange(gravity.degree + 1) + 1.0)
        system = heyoka_ref.zonal_system(hy, gravity.mu, gravity.radius, j_n)
        ref_end = heyoka_ref.reference_positions(hy, system, start["r"][:k], start["v"][:k], span)
        name = "heyoka"
    else:
        ref = Simulation("ECI", gravity, device=dev, attitude=False, earth=Earth.non_rotating())
        ref.add_many(Body("ref", 1.0, shape=Sphere(0.1)), r=start["r"][:k], v=start["v"][:k])
        ref_end = ref.run(span, rtol=1e-13, atol=1e-9).position[-1]
        name = "self"
    return float(np.max(np.linalg.norm(end["r"][:k] - ref_end, axis=1))), name


def _memory_per_object(sim):
    pop = sim.population
    total = 0
    for group in (pop.model, pop.state, pop.scratch, pop.collision):
        for name in group.fields:
            arr = getattr(pop, name)
            if hasattr(arr, "capacity") and hasattr(arr, "ptr"):
                total += arr.capacity
    return total / max(pop.obj_capacity, 1)


def _cpu_ratio(wp, dev, n, method, out, span=600.0):
    """Same code, same N, on the GPU and on Warp's CPU device, in this process."""
    gravity = GravityModel.zonal(6)
    rates = {}
    for name in (str(dev), "cpu"):
        warm = _sim(gravity, 16, name)
        _timed(wp, warm, 60.0, method)
        sim = _sim(gravity, n, name)
        wall, traj = _timed(wp, sim, span, method)
        rates[name] = float(traj.steps.sum()) / wall
        out(f"# {name}: N={n} {method[0]}:{method[1]:g} span {span:g} s: {rates[name]:.3e} object-steps/s "
            f"({wall:.3g} s)")
    out(f"# GPU / CPU device = {rates[str(dev)] / rates['cpu']:.1f}x")


def add_arguments(parser):
    parser.add_argument("--n", default="10000,100000,1000000,10000000")
    parser.add_argument("--methods", default="dop853:1e-9,rk4:10")
    parser.add_argument("--gravity", default="zonal:6,harmonics:20")
    parser.add_argument("--span", type=float, default=DAY)
    parser.add_argument("--cpu-ratio", type=int, default=None, help="N for the GPU vs CPU-device ratio")
    parser.add_argument("--device", default=None)
    parser.add_argument("--drag", default="none",
                        help="comma-separated drag models to time against gravity only in the same process: "
                             "exponential, msis (cannonball), aero-exponential, aero-msis (the sphere-cone "
                             "coefficient table: force and, in 6DOF, moment); default none: the gravity-only table")
    parser.add_argument("--attitude", choices=("both", "on", "off"), default="on",
                        help="6DOF (on, the default), 3DOF (off) or both (with --drag)")
    parser.add_argument("--rotation", choices=("auto", "split", "coupled"), default="auto",
                        help="Simulation(rotation=) of the timed runs with --drag (auto: coupled with an aero "
                             "table, split without)")
    parser.add_argument("--sample", type=int, default=64, help="objects whose error is measured")


def main(args):
    if args.drag != "none" or args.attitude != "on" or args.rotation != "auto":
        drags = bench_drag.parse_drag(args.drag)
        modes = {"both": (False, True), "on": (True,), "off": (False,)}[args.attitude]
        return bench_drag.drag_table([int(float(x)) for x in args.n.split(",")],
                                     parse_specs(args.methods, "--methods"), drags, device=args.device, span=args.span,
                                     gravity_specs=tuple(args.gravity.split(",")), attitude_modes=modes,
                                     sample=args.sample, rotation=args.rotation)
    run_table([int(float(x)) for x in args.n.split(",")], parse_specs(args.methods, "--methods"), device=args.device,
              span=args.span, gravity_specs=tuple(args.gravity.split(",")), sample=args.sample,
              cpu_ratio=args.cpu_ratio)
