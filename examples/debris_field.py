"""Example: a satellite in a debris field, from assets/scenarios/debris_field.toml.

    python examples/debris_field.py [--n 10000] [--duration 5760] [--device cpu] [--out debris.h5]

One 6DOF satellite and ``n`` tumbling fragments spread (20 km, 10 m/s per axis, seeded) about a point
half a degree ahead of it on the same LEO orbit, under zonal gravity J2..J6, for one orbit. The
scenario file holds every setting; ``run`` only overrides the debris count, the duration and the
output cadence. Same as ``avid-warp run assets/scenarios/debris_field.toml -o populations[0].count=N``.
"""

import argparse
import time

import numpy as np

from avid_warp import asset_path
from avid_warp.constants import WGS84_A
from avid_warp.scenario import load_scenario, recorder_sinks, timing_overrides

SCENARIO = "scenarios/debris_field.toml"


def run(n=10_000, duration=None, *, record_every=None, device=None, out=None, force=False):
    """Run the scenario with ``n`` debris for ``duration`` [s] (default: the file's, one orbit).

    Returns a dict: scenario, sim, traj (the Trajectory, ECI), altitude (T, N) [m] above the WGS84
    equatorial radius, wall [s]; with ``out``, the run is also recorded to that HDF5 file.
    """
    overrides = {"populations[0].count": int(n)}
    overrides.update(timing_overrides(duration, record_every))
    scenario = load_scenario(asset_path(SCENARIO), overrides=overrides)
    sinks = recorder_sinks(scenario, out, overwrite=force)
    start = time.perf_counter()
    sim, traj = scenario.run(device=device, sinks=sinks)
    wall = time.perf_counter() - start
    altitude = np.linalg.norm(traj.position, axis=-1) - WGS84_A
    return {"scenario": scenario, "sim": sim, "traj": traj, "altitude": altitude, "wall": wall}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="number of debris objects")
    parser.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: one orbit)")
    parser.add_argument("--device", default=None, help="Warp device (cpu, cuda:0)")
    parser.add_argument("--out", default=None, help="also record the run to this HDF5 file")
    parser.add_argument("--force", action="store_true", help="replace an existing --out file (at the end of the run)")
    args = parser.parse_args(argv)
    data = run(args.n, args.duration, device=args.device, out=args.out, force=args.force)
    traj, wall = data["traj"], data["wall"]
    n_obj = traj.position.shape[1]
    alt = data["altitude"][:, 1:]
    miss = np.linalg.norm(traj.position[:, 1:] - traj.position[:, :1], axis=-1).min()
    print(f"device {data['sim'].device}: {n_obj} objects, {traj.t[-1]:.0f} s in {wall:.2f} s wall "
          f"({int(traj.steps.sum())} object-steps, {n_obj * traj.t[-1] / wall:.3g} object-s/s)")
    print(f"debris altitude {alt.min() / 1e3:.1f} .. {alt.max() / 1e3:.1f} km; closest sampled debris to "
          f"the satellite {miss / 1e3:.2f} km")
    return data


if __name__ == "__main__":
    main()
