"""Example: a tumbling rocket body, from assets/scenarios/tumbling_rocket_body.toml.

    python examples/tumbling_rocket_body.py [--n 1] [--duration 5400] [--no-torque] [--device cpu]

A spent upper stage (solid cylinder 3.9 m x 11 m, 9 t) tumbling at about 10 deg/s end over end in
LEO, under zonal gravity J2..J6 with the gravity-gradient torque. Without the torque its rotational
energy and inertial angular momentum are constant (torque-free rotation is propagated exactly); with
it, the angular momentum changes by the time integral of the torque. ``n > 1`` adds n - 1 copies
on nearby orbits with random attitudes and tumble rates (seeded).
"""

import argparse

import numpy as np

from avid_warp import attitude as att
from avid_warp import asset_path
from avid_warp.scenario import load_scenario, recorder_sinks, timing_overrides

SCENARIO = "scenarios/tumbling_rocket_body.toml"


def _copies(n):
    """A population of n rocket bodies about the scenario's orbit (a cloud generator)."""
    return [{"name": "rocket_bodies", "count": n, "mass": 9000.0,
             "shape": {"kind": "cylinder", "radius": 1.95, "length": 11.0},
             "random_attitude": True, "omega_sigma_deg": 6.0,
             "generator": {"kind": "cloud", "sigma_position": 5000.0, "sigma_velocity": 5.0,
                           "parent": {"system": "KEPLER", "a": 7200000.0, "e": 0.01, "i_deg": 71.0,
                                      "raan_deg": 120.0, "argp_deg": 40.0, "nu_deg": 12.0}}}]


def run(n=1, duration=None, *, record_every=None, gradient_torque=True, device=None, out=None, force=False):
    """Run the scenario (``n`` rocket bodies) for ``duration`` [s] (default: the file's).

    Returns a dict: scenario, sim, traj (ECI), inertia (N, 3) [kg m^2], h_eci (T, N, 3) inertial angular
    momentum [kg m^2/s], rot_energy (T, N) rotational kinetic energy [J].
    """
    overrides = {"gravity.gradient_torque": bool(gradient_torque)}
    overrides.update(timing_overrides(duration, record_every))
    if n > 1:
        overrides["populations"] = _copies(int(n) - 1)
    scenario = load_scenario(asset_path(SCENARIO), overrides=overrides)
    sinks = recorder_sinks(scenario, out, overwrite=force)
    sim, traj = scenario.run(device=device, sinks=sinks)
    inertia = sim.population.numpy("obj_inertia")
    h_body = inertia * traj.omega
    h_eci = np.einsum("tnij,tnj->tni", att.quat_to_matrix(traj.q), h_body)
    rot_energy = 0.5 * np.sum(inertia * traj.omega**2, axis=-1)
    return {"scenario": scenario, "sim": sim, "traj": traj, "inertia": inertia, "h_eci": h_eci,
            "rot_energy": rot_energy}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1, help="number of rocket bodies")
    parser.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    parser.add_argument("--no-torque", action="store_true", help="switch the gravity-gradient torque off")
    parser.add_argument("--device", default=None, help="Warp device (cpu, cuda:0)")
    parser.add_argument("--out", default=None, help="also record the run to this HDF5 file")
    parser.add_argument("--force", action="store_true", help="replace an existing --out file (at the end of the run)")
    args = parser.parse_args(argv)
    data = run(args.n, args.duration, gradient_torque=not args.no_torque, device=args.device, out=args.out, force=args.force)
    h, e = data["h_eci"][:, 0], data["rot_energy"][:, 0]
    rates = np.degrees(np.linalg.norm(data["traj"].omega[:, 0], axis=-1))
    print(f"rocket body over {data['traj'].t[-1]:.0f} s: |omega| {rates[0]:.3f} -> {rates[-1]:.3f} deg/s, "
          f"rotational energy {e[0]:.6g} -> {e[-1]:.6g} J, |dH| = {np.linalg.norm(h[-1] - h[0]):.4g} kg m^2/s "
          f"(|H| = {np.linalg.norm(h[0]):.6g})")
    return data


if __name__ == "__main__":
    main()
