"""Benchmark ``avid-warp bench collide``: LEO populations propagated with collision screening on.

For each population size N (``generators.leo_shell``, zonal gravity J2 by default) the simulation is
advanced in chunks with ``Simulation.advance_dense`` (dense output every collision interval) and each
chunk is screened by a ``collisions.Screener``. Reported per N: collision intervals per wall second,
simulated object-seconds per wall second (overall, and of the screening alone), the propagation and
screening wall times kept apart, candidate pairs per interval, events found, and for N <= --brute-max
the wall time of the all-pairs reference (an all-pairs Warp broad phase feeding the same
closest-approach kernel) on one chunk and its ratio to the hash-grid screen, and for every N the same
ratio for the plain sphere grid (no radial shells: the previous version). Compilation is excluded
(a small warm-up run first).
"""

import time

from .. import Body, GravityModel, Simulation, Sphere
from ..collision.screen import CollisionConfig, Screener
from ..device import pick_device
from ..frames import Earth
from ..generators import leo_shell


def _simulation(r, v, *, degree, radius, device):
    sim = Simulation("ECI", GravityModel.zonal(degree), earth=Earth.non_rotating(), device=device, attitude=False,
                     capacity=max(len(r), 1))
    sim.add_many(Body("debris", 1.0, shape=Sphere(radius)), r=r, v=v)
    return sim


def _run(sim, screener, span, chunk, rtol, *, keep_last=False):
    """Advance ``span`` [s] in chunks, screening each; (prop wall, screen wall, candidates, events, last chunk)."""
    wp = sim.wp
    prop = scr = 0.0
    candidates = events = 0
    last = None
    out = None
    for _ in range(int(round(span / chunk))):
        start = time.perf_counter()
        dense = sim.advance_dense(chunk, screener.config.interval, rtol=rtol, out=out)
        out = dense[1:]  # reuse the buffers (they end up holding the last chunk)
        wp.synchronize_device(sim.device)
        mid = time.perf_counter()
        pop = sim.population
        rec = screener.screen(*dense, pop.obj_bounding_radius, pop.obj_active, pop.obj_count)
        prop += mid - start
        scr += time.perf_counter() - mid
        candidates += screener.stats["candidates"]
        events += len(rec)
        if keep_last:
            last = (dense, rec)
    return prop, scr, candidates, events, last


def bench_collide(sizes, *, interval=60.0, span=720.0, chunk=None, margin=1.0, radius=1.0, mode="collide",
                  threshold=None, degree=2, rtol=1e-10, brute_max=10_000, device=None, sort_queries=None,
                  cell_lists=None, out=print):
    """Print and return the table (list of dict rows); times in seconds, see the module docstring."""
    dev = pick_device(device)
    cfg = CollisionConfig(interval=interval, margin=margin, mode=mode, conjunction_threshold=threshold)
    chunk = float(chunk) if chunk is not None else min(float(span), 6.0 * interval)
    n_chunks = int(round(span / chunk))
    if n_chunks < 1 or abs(n_chunks * chunk - span) > 1e-9 * span:
        raise ValueError(f"span ({span} s) must be a whole multiple of chunk ({chunk} s)")
    intervals = int(round(span / interval))
    out(f"# bench collide: LEO shell, zonal J2..J{degree}, collision interval {interval:g} s, span {span:g} s "
        f"(chunks of {chunk:g} s), radius {radius:g} m + margin {margin:g} m, mode {mode}, device {dev}")
    out(f"{'N':>9} {'prop s':>9} {'screen s':>9} {'intervals/s':>11} {'obj-s/s':>10} {'scr obj-s/s':>11} "
        f"{'cand/intv':>10} {'events':>7} {'allpairs s':>10} {'x allpairs':>10} {'x plain':>8}")
    warm_r, warm_v = leo_shell(8, seed=1)
    warm = _simulation(warm_r, warm_v, degree=degree, radius=radius, device=dev)
    _run(warm, Screener(cfg, dev), chunk, chunk, rtol)  # compile everything outside the timings
    rows = []
    for n in sizes:
        r, v = leo_shell(n, seed=n)
        sim = _simulation(r, v, degree=degree, radius=radius, device=dev)
        screener = Screener(cfg, dev)
        screener.sort_queries = sort_queries
        screener.cell_lists = cell_lists
        prop, scr, cand, events, last = _run(sim, screener, span, chunk, rtol, keep_last=True)
        row = {"n": n, "prop_s": prop, "screen_s": scr, "intervals_per_s": intervals / (prop + scr),
               "obj_s_per_s": n * span / (prop + scr), "screen_obj_s_per_s": n * span / scr,
               "candidates_per_interval": cand / intervals, "events": events, "allpairs_s": None, "ratio": None}
        if n <= brute_max:
            row["allpairs_s"], row["ratio"] = _all_pairs(sim, screener, last, scr / n_chunks)
        row["plain_ratio"] = _plain_grid(sim, cfg, dev, last, scr / n_chunks)
        rows.append(row)
        ap = "-" if row["allpairs_s"] is None else f"{row['allpairs_s']:.3g}"
        ratio = "-" if row["ratio"] is None else f"{row['ratio']:.1f}"
        out(f"{n:>9} {prop:>9.3g} {scr:>9.3g} {row['intervals_per_s']:>11.3g} {row['obj_s_per_s']:>10.3e} "
            f"{row['screen_obj_s_per_s']:>11.3e} {row['candidates_per_interval']:>10.3g} {events:>7} {ap:>10} "
            f"{ratio:>10} {row['plain_ratio']:>8.2f}")
    return rows


def _all_pairs(sim, screener, last, screen_per_chunk):
    """Wall time of the all-pairs reference on the last chunk and its ratio to the hash-grid screen;
    the two must report the same events."""
    (dense, rec) = last
    pop = sim.population
    start = time.perf_counter()
    ref = screener.screen(*dense, pop.obj_bounding_radius, pop.obj_active, pop.obj_count, method="all_pairs")
    wall = time.perf_counter() - start
    if ref.tobytes() != rec.tobytes():
        raise RuntimeError(f"all-pairs reference disagrees with the hash-grid screen ({len(ref)} vs {len(rec)} events)")
    return wall, wall / max(screen_per_chunk, 1e-12)


def _plain_grid(sim, cfg, dev, last, screen_per_chunk):
    """Screen time of the plain sphere grid (one radial shell) on the last chunk over the binned grid's
    mean chunk time (a warm-up call sizes its buffers first); both must report the same events."""
    (dense, rec) = last
    pop = sim.population
    plain = Screener(cfg, dev)
    plain.radial_bins = False
    args = (*dense, pop.obj_bounding_radius, pop.obj_active, pop.obj_count)
    plain.screen(*args)
    start = time.perf_counter()
    ref = plain.screen(*args)
    wall = time.perf_counter() - start
    if ref.tobytes() != rec.tobytes():
        raise RuntimeError(f"plain grid disagrees with the radial-shell grid ({len(ref)} vs {len(rec)} events)")
    return wall / max(screen_per_chunk, 1e-12)


def add_arguments(parser):
    """Options of ``avid-warp bench collide`` on ``parser`` (the ``collide`` sub-parser)."""
    parser.add_argument("--n", default="1000,10000,100000,1000000", help="comma-separated population sizes")
    parser.add_argument("--interval", type=float, default=60.0,
                        help="collision interval [s] (60 s: fastest measured on one CPU thread for 2e4 LEO objects)")
    parser.add_argument("--span", type=float, default=720.0, help="simulated span [s]")
    parser.add_argument("--chunk", type=float, default=None,
                        help="span of one advance_dense + screen [s] (default min(span, 6 intervals))")
    parser.add_argument("--radius", type=float, default=1.0, help="bounding radius of every object [m]")
    parser.add_argument("--margin", type=float, default=1.0, help="margin added to the radii [m]")
    parser.add_argument("--mode", choices=("collide", "conjunction"), default="collide")
    parser.add_argument("--threshold", type=float, default=None, help="conjunction threshold [m]")
    parser.add_argument("--degree", type=int, default=2, help="zonal degree (J2..Jn)")
    parser.add_argument("--rtol", type=float, default=1e-10, help="DOP853 relative tolerance")
    parser.add_argument("--brute-max", type=int, default=10_000, help="largest N timed against all pairs")
    parser.add_argument("--device", default=None, help="Warp device (default: cuda:0 if present, else cpu)")
    parser.add_argument("--sort-queries", choices=("auto", "on", "off"), default="auto",
                        help="run grid queries in (group, cell) order (auto: on CUDA only)")
    parser.add_argument("--cell-lists", choices=("auto", "on", "off"), default="auto",
                        help="dense cell lists instead of the grouped wp.HashGrid (auto: on the CPU only)")


def main(args):
    sizes = [int(float(x)) for x in args.n.split(",")]
    return bench_collide(sizes, interval=args.interval, span=args.span, chunk=args.chunk, margin=args.margin,
                         radius=args.radius, mode=args.mode, threshold=args.threshold, degree=args.degree,
                         rtol=args.rtol, brute_max=args.brute_max, device=args.device,
                         sort_queries={"auto": None, "on": True, "off": False}[args.sort_queries],
                         cell_lists={"auto": None, "on": True, "off": False}[args.cell_lists])


def cli():
    import argparse

    parser = argparse.ArgumentParser(prog="avid-warp bench collide")
    add_arguments(parser)
    return main(parser.parse_args())


if __name__ == "__main__":  # python -m avid_warp.bench.collide --n 1000 --device cpu
    cli()
