"""Example: a launch-phase coast in the Earth-fixed frame, from assets/scenarios/launch_ecf.toml.

    python examples/launch_ecf.py [--duration 180] [--no-rotation] [--device cpu]

A vehicle leaves Cape Canaveral (site given in LLA) with a velocity in the site's east/north/up axes
and coasts under a uniform field along the site's vertical, integrated with RK4 in ECF. With the
Earth turning, the Coriolis and centrifugal terms bend the path; without, it is the textbook
parabola r0 + v0 t + g t^2 / 2. ``n > 1`` adds n - 1 vehicles with velocities spread by 20 m/s.
"""

import argparse

import numpy as np

from avid_warp import coords
from avid_warp import asset_path
from avid_warp.scenario import load_scenario, recorder_sinks, timing_overrides

SCENARIO = "scenarios/launch_ecf.toml"
SITE_DEG = (28.5729, -80.6490, 3.0)
"""Launch site of the scenario file (lat [deg], lon [deg], h [m])."""


def _spread(n):
    return [{"name": "vehicles", "count": n, "mass": 25000.0, "shape": {"kind": "cone", "radius": 1.8, "height": 14.0},
             "suborbital": True,
             "generator": {"kind": "cloud", "sigma_position": 0.0, "sigma_velocity": 20.0,
                           "parent": {"system": "ENU", "site_deg": list(SITE_DEG), "position": [0.0, 0.0, 0.0],
                                      "velocity": [150.0, 60.0, 900.0]}}}]


def run(n=1, duration=None, *, record_every=None, rotating=True, device=None, out=None, force=False):
    """Run the scenario for ``duration`` [s] (default: the file's 180 s), Earth turning or not.

    Returns a dict: scenario, sim, traj (ECF), enu (T, N, 3) [m] positions in the site's east/north/up
    axes, site_lla (lat [rad], lon [rad], h [m]).
    """
    overrides = {"earth.rotating": bool(rotating)}
    overrides.update(timing_overrides(duration, record_every))
    if n > 1:
        overrides["populations"] = _spread(int(n) - 1)
    scenario = load_scenario(asset_path(SCENARIO), overrides=overrides)
    sinks = recorder_sinks(scenario, out, overwrite=force)
    sim, traj = scenario.run(device=device, sinks=sinks)
    site = np.array([np.radians(SITE_DEG[0]), np.radians(SITE_DEG[1]), SITE_DEG[2]])
    shape = traj.position.shape
    enu = coords.convert(traj.position.reshape(-1, 3), "ECF", "ENU", site=site).reshape(shape)
    return {"scenario": scenario, "sim": sim, "traj": traj, "enu": enu, "site_lla": site}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1, help="number of vehicles")
    parser.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    parser.add_argument("--no-rotation", action="store_true", help="non-rotating Earth (no Coriolis)")
    parser.add_argument("--device", default=None, help="Warp device (cpu, cuda:0)")
    parser.add_argument("--out", default=None, help="also record the run to this HDF5 file")
    parser.add_argument("--force", action="store_true", help="replace an existing --out file (at the end of the run)")
    args = parser.parse_args(argv)
    data = run(args.n, args.duration, rotating=not args.no_rotation, device=args.device, out=args.out, force=args.force)
    enu = data["enu"][:, 0]
    k = int(np.argmax(enu[:, 2]))
    print(f"after {data['traj'].t[-1]:.0f} s: east {enu[-1, 0] / 1e3:.3f} km, north {enu[-1, 1] / 1e3:.3f} km, "
          f"up {enu[-1, 2] / 1e3:.3f} km; apex {enu[k, 2] / 1e3:.3f} km at t = {data['traj'].t[k]:.0f} s")
    return data


if __name__ == "__main__":
    main()
