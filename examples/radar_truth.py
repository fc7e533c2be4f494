"""Example: ground truth for a tracking filter: a LEO satellite seen by a radar, truth at the radar's
measurement times and the predicted measurement uncertainty from a propagated covariance.

    python examples/radar_truth.py [--hours 3] [--every 10] [--out truth.csv] [--device cpu]

A satellite on a 550 km, 53 deg orbit (J2, ECI, 3DOF) and a radar at 30 N, 20 E (5 deg elevation mask).
1. A first run finds the passes on a 60 s grid; the radar's measurement times are every ``--every``
   seconds inside them (irregular in absolute time: each pass starts where it starts).
2. ``sim.run(record_times=...)`` writes the truth at exactly those times (every step lands on each).
3. ``avid_warp.coords.sensors.trajectory_views`` gives range, azimuth, elevation, their rates and the
   visibility flag (NaN, never an error, where a value does not exist).
4. An initial 6x6 covariance (100 m, 0.1 m/s per axis) is propagated to each measurement time through
   the state transition matrix (``avid_warp.dynamics.variational``: the variational equations on the
   device) and turned into RAE (``avid_warp.coords.convert(..., cov=)``): the filter's predicted
   measurement covariance at each time.
``--out truth.csv`` writes one row per measurement (t, range, az, el, rates, sigmas) and, next to it,
``truth_rae.png``: the RAE track, its 1-sigma band and the visibility (matplotlib,
``pip install 'avid_warp[examples]'``). ``run`` returns a dict of arrays.
"""

import argparse
import csv
import math
import os

import numpy as np

import avid_warp
from avid_warp.coords import convert
from avid_warp.coords.sensors import SensorSite, trajectory_views
from avid_warp.dynamics.variational import propagate_covariance
from avid_warp.generators import elements_to_cartesian

SITE = SensorSite(math.radians(30.0), math.radians(20.0), 200.0, elevation_mask=math.radians(5.0), name="radar")
P0 = np.diag([100.0**2] * 3 + [0.1**2] * 3)
"""Initial (r, v) covariance, ECI [m^2, m^2/s^2]."""
STM_STEP = 5.0
"""Largest RK4 step of the state transition matrix [s]."""


def _satellite(device):
    sim = avid_warp.Simulation("ECI", avid_warp.GravityModel.zonal(2), device=device, attitude=False)
    r, v = elements_to_cartesian(*(np.array([x]) for x in (avid_warp.constants.WGS84_A + 550e3, 0.001,
                                                           math.radians(53.0), 0.4, 0.0, 2.0)))
    sim.add(avid_warp.Body("sat", 500.0, shape=avid_warp.Sphere(1.0)), r=r[0], v=v[0])
    return sim


def measurement_times(hours, every, device=None):
    """Times [s] every ``every`` seconds inside each pass above the mask (found on a 60 s grid)."""
    sim = _satellite(device)
    span = 3600.0 * hours
    grid = sim.run(span, record_every=60.0, rtol=1e-10)
    seen = trajectory_views(grid, SITE, earth=sim.earth)["visible_horizon"][:, 0]
    times = []
    for k in np.nonzero(seen)[0]:
        start = max(grid.t[k] - 60.0, 0.0) if (k == 0 or not seen[k - 1]) else grid.t[k]
        times.extend(np.arange(start, min(grid.t[k] + 60.0, span), every))
    times = np.unique(np.round(np.asarray(times), 6))
    return times[(times > 0.0) & (times < span)]


def predicted_covariances(device, times):
    """(RAE (T, 3), RAE covariance (T, 3, 3)) at each time from P0 through the state transition matrix."""
    rae, cov_rae = [], []
    for t in times:
        sim = _satellite(device)
        n = max(1, math.ceil(t / STM_STEP))
        r, v, cov = propagate_covariance(sim, P0, t, dt=t / n)
        earth = sim.earth
        state = np.concatenate([r[0], v[0]])
        values, c = convert(state, "ECI", "RAE", t=t, earth=earth, site=(SITE.lat, SITE.lon, SITE.h), cov=cov[0])
        rae.append(values[:3])
        cov_rae.append(c[:3, :3])
    return np.array(rae), np.array(cov_rae)


def run(hours=3.0, every=10.0, *, device=None):
    times = measurement_times(hours, every, device)
    sim = _satellite(device)
    traj = sim.run(3600.0 * hours, record_times=times, rtol=1e-11, atol=1e-6)
    views = trajectory_views(traj, SITE, earth=sim.earth)
    rows = slice(1, 1 + len(times))  # the start and the end of the run are recorded too
    out = {"t": traj.t[rows]}
    for key in ("range", "azimuth", "elevation", "range_rate", "azimuth_rate", "elevation_rate", "visible"):
        out[key] = views[key][rows, 0]
    rae, cov = predicted_covariances(device, out["t"])
    out["rae_from_stm"] = rae
    out["sigma"] = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))  # range [m], az, el [rad]
    return out


def write(data, path):
    """CSV of the measurements and the RAE plot next to it; returns the image path."""
    keys = ("t", "range", "azimuth", "elevation", "range_rate", "azimuth_rate", "elevation_rate", "visible")
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["t [s]", "range [m]", "azimuth [rad]", "elevation [rad]", "range_rate [m/s]",
                    "azimuth_rate [rad/s]", "elevation_rate [rad/s]", "visible", "sigma_range [m]",
                    "sigma_azimuth [rad]", "sigma_elevation [rad]"])
        for k in range(len(data["t"])):
            w.writerow([repr(float(data[key][k])) for key in keys[:-1]] + [int(data["visible"][k])]
                       + [repr(float(s)) for s in data["sigma"][k]])
    image = os.path.splitext(path)[0] + "_rae.png"
    plot(data, image)
    return image


def plot(data, image):
    try:
        import matplotlib
    except ImportError:
        raise SystemExit("radar_truth: --out writes a plot with matplotlib, which is not installed: "
                         "pip install matplotlib (or pip install 'avid_warp[examples]')") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    t = data["t"] / 60.0
    cuts = np.nonzero(np.diff(data["t"]) > 3.0 * np.median(np.diff(data["t"])))[0] + 1
    for n, part in enumerate(np.split(np.arange(len(t)), cuts)):  # one pass at a time: no line across the gaps
        for ax, key, k, scale, unit in ((axes[0], "range", 0, 1e-3, "km"),
                                        (axes[1], "azimuth", 1, 180 / math.pi, "deg"),
                                        (axes[2], "elevation", 2, 180 / math.pi, "deg")):
            y = data[key][part] * scale
            band = data["sigma"][part, k] * scale * 100
            ax.plot(t[part], y, ".", ms=2, color="C0", label="truth" if n == 0 else None)
            ax.fill_between(t[part], y - band, y + band, color="C0", alpha=0.3,
                            label="predicted 1 sigma x 100" if n == 0 else None)
            ax.set_ylabel(f"{key} [{unit}]")
        axes[3].plot(t[part], data["visible"][part].astype(int), ".", ms=2, color="C1")
    axes[0].legend(loc="upper right", fontsize=7)
    axes[3].set_ylabel("visible (mask 5 deg)")
    axes[3].set_xlabel("time [min]")
    fig.suptitle("radar at 30 N, 20 E: truth at the measurement times")
    fig.tight_layout()
    fig.savefig(image, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=3.0, help="simulated time [h]")
    parser.add_argument("--every", type=float, default=10.0, help="measurement interval inside a pass [s]")
    parser.add_argument("--out", default=None, help="CSV of the measurements; the plot goes next to it")
    parser.add_argument("--device", default=None, help="Warp device (cpu, cuda:0)")
    args = parser.parse_args(argv)
    data = run(args.hours, args.every, device=args.device)
    print(f"{len(data['t'])} measurements, {int(np.sum(data['visible']))} visible; range sigma "
          f"{np.nanmin(data['sigma'][:, 0]):.0f}..{np.nanmax(data['sigma'][:, 0]):.0f} m")
    if args.out:
        print(f"wrote {args.out} and {write(data, args.out)}")
    return data


if __name__ == "__main__":
    main()
