"""Example: a LEO debris population decaying under atmospheric drag until re-entry, and its lifetimes.

    python examples/leo_decay.py [--n 1000] [--days 60] [--msis] [--out decay.npz] [--device cpu]

Debris on near-circular orbits between 250 and 450 km (geodetic, over the equator), inclinations 0-98
deg, area-to-mass ratios log-uniform over 0.01-1 m^2/kg (fragments to insulation blankets), Cd 2.2,
zonal gravity J2, the cannonball drag of the co-rotating atmosphere: Vallado's exponential model by
default, NRLMSIS 2.1 sampled onto a table with ``--msis`` (F10.7, F10.7a, Ap from ``--f107``,
``--f107a``, ``--ap``). An object whose altitude drops below the re-entry floor (120 km) is stopped
at its crossing and removed; its lifetime is that time (``sim.ends``). Prints the lifetime
statistics; ``--out decay.npz`` (or .csv) writes the objects and their lifetimes, and next to it
``decay_lifetimes.png``: the histogram and the cumulative distribution of the lifetimes (matplotlib,
``pip install 'avid_warp[examples]'``).

``run`` returns a dict of arrays (lifetime [s], NaN for objects still in orbit at the end).
"""

import argparse
import csv
import datetime as dt
import math
import os
import time

import numpy as np

import avid_warp
from avid_warp.constants import WGS84_A
from avid_warp.environment import ExponentialAtmosphere, MsisAtmosphere
from avid_warp.generators import elements_to_cartesian

DAY = 86400.0
REENTRY_ALTITUDE = 120e3
"""Re-entry floor [m] over WGS84: below it an object is removed (its lifetime ends)."""
EPOCH = dt.datetime(2026, 3, 20, 0, 0, tzinfo=dt.timezone.utc)
"""Epoch of the run (Earth rotation angle, and NRLMSIS's date and local solar time)."""


def population(n, *, seed=1, alt_range=(250e3, 450e3), am_range=(0.01, 1.0), inc_max=math.radians(98.0),
               ecc_max=0.002):
    """Seeded debris: dict of (n,) arrays altitude [m] (semi-major axis minus the equatorial radius),
    area_to_mass [m^2/kg] (log-uniform), inclination [rad], eccentricity, raan, argp, nu [rad]."""
    rng = np.random.default_rng(seed)
    return {"altitude": rng.uniform(*alt_range, n),
            "area_to_mass": np.exp(rng.uniform(math.log(am_range[0]), math.log(am_range[1]), n)),
            "inclination": rng.uniform(0.0, inc_max, n), "eccentricity": rng.uniform(0.0, ecc_max, n),
            "raan": rng.uniform(0.0, 2.0 * math.pi, n), "argp": rng.uniform(0.0, 2.0 * math.pi, n),
            "nu": rng.uniform(0.0, 2.0 * math.pi, n)}


def atmosphere_model(msis, days, earth, *, f107=150.0, f107a=150.0, ap=15.0):
    """ExponentialAtmosphere, or an NRLMSIS table over the run's ``days`` from 100 to 600 km."""
    if not msis:
        return ExponentialAtmosphere()
    return MsisAtmosphere(EPOCH, f107=f107, f107a=f107a, ap=ap, days=max(int(math.ceil(days)), 1),
                          altitude_min=100e3, altitude_max=600e3, earth=earth)


def run(n=1000, days=60.0, *, msis=False, device=None, seed=1, degree=2, cd=2.2, rtol=1e-9, objects=None,
        f107=150.0, f107a=150.0, ap=15.0, reentry_altitude=REENTRY_ALTITUDE):
    """Propagate ``n`` debris for ``days`` (or until all re-enter) with drag; ``objects``: a dict as
    ``population`` returns (overrides ``n``, ``seed``); ``degree``: zonal gravity degree (0: point mass).

    Returns a dict: the ``objects`` arrays, ``lifetime`` [s] (n,) (NaN: still in orbit at the end),
    ``duration`` [s], ``wall`` [s], ``steps`` (object-steps), ``atmosphere`` (the model), ``sim``."""
    objects = population(n, seed=seed) if objects is None else {k: np.asarray(v, dtype=np.float64)
                                                                for k, v in objects.items()}
    n = len(objects["altitude"])
    gravity = avid_warp.GravityModel.zonal(degree) if degree >= 2 else avid_warp.GravityModel.point_mass()
    earth = avid_warp.Earth.at_epoch(EPOCH)
    atmosphere = atmosphere_model(msis, days, earth, f107=f107, f107a=f107a, ap=ap)
    sim = avid_warp.Simulation("ECI", gravity, device=device, attitude=False, capacity=n, earth=earth,
                               atmosphere=atmosphere, events=avid_warp.EventLayer(reentry_altitude=reentry_altitude))
    a = WGS84_A + objects["altitude"]
    r, v = elements_to_cartesian(a, objects["eccentricity"], objects["inclination"], objects["raan"],
                                 objects["argp"], objects["nu"], mu=gravity.mu)
    mass = 1.0  # [kg]: the drag depends on A/m only
    sim.add_many(avid_warp.Body("debris", mass, shape=avid_warp.Sphere(0.1)), r=r, v=v, cd=cd,
                 drag_area=objects["area_to_mass"] * mass)
    start = time.perf_counter()
    traj = sim.run(days * DAY, rtol=rtol, atol=1e-3, store=False)
    wall = time.perf_counter() - start
    ends = sim.ends
    lifetime = np.full(n, np.nan)
    reentry = ends["reason"] == "reentry"
    lifetime[ends["id"][reentry]] = ends["time"][reentry]
    return {**objects, "lifetime": lifetime, "duration": days * DAY, "wall": wall,
            "steps": int(traj.steps.sum()), "atmosphere": atmosphere, "sim": sim}


def statistics(data):
    """Lifetime statistics [days]: count, re-entered, fraction, mean / percentiles of the re-entered,
    and the median lifetime per A/m decade."""
    life = data["lifetime"] / DAY
    done = np.isfinite(life)
    out = {"count": life.size, "reentered": int(done.sum()), "fraction": float(done.mean())}
    if done.any():
        out.update(mean=float(life[done].mean()), p10=float(np.percentile(life[done], 10)),
                   median=float(np.median(life[done])), p90=float(np.percentile(life[done], 90)),
                   max=float(life[done].max()))
    out["median_all"] = float(np.median(np.where(done, life, np.inf))) if out["fraction"] >= 0.5 else None
    decades = []
    am = data["area_to_mass"]
    for lo in 10.0 ** np.arange(math.floor(math.log10(am.min())), math.ceil(math.log10(am.max()))):
        sel = (am >= lo) & (am < 10.0 * lo)
        if sel.any():
            med = float(np.median(np.where(done[sel], life[sel], np.inf)))
            decades.append((lo, 10.0 * lo, int(sel.sum()), int(done[sel].sum()), med))
    out["by_area_to_mass"] = decades
    return out


def write_outputs(data, path):
    """The objects and lifetimes at ``path`` (.csv, else .npz) and the plot at stem + "_lifetimes.png";
    returns the image path."""
    columns = ("altitude", "area_to_mass", "inclination", "eccentricity", "lifetime")
    if path.lower().endswith(".csv"):
        with open(path, "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(["altitude_m", "area_to_mass_m2_per_kg", "inclination_rad", "eccentricity",
                             "lifetime_s"])
            writer.writerows(zip(*(data[k] for k in columns)))
    else:
        with open(path, "wb") as fh:  # a file object: np.savez keeps the name as given
            np.savez(fh, duration=data["duration"], **{k: data[k] for k in columns})
    image = os.path.splitext(path)[0] + "_lifetimes.png"
    plot_lifetimes(data, image)
    return image


def require_matplotlib():
    """matplotlib's pyplot with the file-only backend, or SystemExit saying how to install it."""
    try:
        import matplotlib
    except ImportError:
        raise SystemExit("leo_decay: --out writes a lifetime plot with matplotlib, which is not installed: "
                         "pip install matplotlib (or pip install 'avid_warp[examples]'), or run without --out") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_lifetimes(data, image):
    """Histogram of the lifetimes and their cumulative distribution (per A/m decade) as a PNG."""
    plt = require_matplotlib()
    life = data["lifetime"] / DAY
    done = np.isfinite(life)
    fig, (ax_h, ax_c) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    horizon = data["duration"] / DAY
    ax_h.hist(life[done], bins=np.linspace(0.0, horizon, 41), color="tab:blue")
    ax_h.set(xlabel="lifetime [days]", ylabel="objects",
             title=f"{int(done.sum())} of {life.size} re-entered within {horizon:g} days")
    for lo, hi, count, _, _ in statistics(data)["by_area_to_mass"]:
        sel = (data["area_to_mass"] >= lo) & (data["area_to_mass"] < hi)
        t = np.sort(life[sel & done])
        ax_c.step(np.concatenate([[0.0], t, [horizon]]), np.concatenate([[0.0], np.arange(1, t.size + 1),
                                                                         [t.size]]) / count,
                  where="post", label=f"A/m {lo:g}-{hi:g} m$^2$/kg ({count})")
    t = np.sort(life[done])
    ax_c.step(np.concatenate([[0.0], t, [horizon]]), np.concatenate([[0.0], np.arange(1, t.size + 1), [t.size]])
              / life.size, where="post", color="k", label="all")
    ax_c.set(xlabel="time [days]", ylabel="fraction re-entered", ylim=(0.0, 1.02), xlim=(0.0, horizon),
             title=f"cumulative distribution ({type(data['atmosphere']).__name__})")
    ax_c.legend(loc="lower right", fontsize=8)
    fig.savefig(image, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="number of debris objects")
    parser.add_argument("--days", type=float, default=60.0, help="simulated time [days]")
    parser.add_argument("--msis", action="store_true", help="NRLMSIS 2.1 table instead of the exponential model")
    parser.add_argument("--f107", type=float, default=150.0, help="F10.7 [sfu] (--msis)")
    parser.add_argument("--f107a", type=float, default=150.0, help="81-day mean F10.7 [sfu] (--msis)")
    parser.add_argument("--ap", type=float, default=15.0, help="daily Ap (--msis)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default=None, help="output file (.npz or .csv); the plot goes next to it")
    parser.add_argument("--device", default=None, help="Warp device (cpu, cuda:0)")
    args = parser.parse_args(argv)
    if args.out:
        require_matplotlib()  # before the run, not after it
    data = run(args.n, args.days, msis=args.msis, device=args.device, seed=args.seed, f107=args.f107,
               f107a=args.f107a, ap=args.ap)
    stats = statistics(data)
    sim = data["sim"]
    print(f"device {sim.device}: {stats['count']} debris, {type(data['atmosphere']).__name__}, {args.days:g} days "
          f"in {data['wall']:.1f} s wall ({data['steps']} object-steps)")
    print(f"re-entered (below {REENTRY_ALTITUDE / 1e3:g} km): {stats['reentered']} ({100 * stats['fraction']:.1f} %)")
    if stats["reentered"]:
        print(f"lifetime of the re-entered [days]: mean {stats['mean']:.2f}, 10 % {stats['p10']:.2f}, "
              f"median {stats['median']:.2f}, 90 % {stats['p90']:.2f}, longest {stats['max']:.2f}")
    if stats["median_all"] is not None:
        print(f"median lifetime of the population: {stats['median_all']:.2f} days")
    for lo, hi, count, done, med in stats["by_area_to_mass"]:
        median = f"{med:.2f} days" if math.isfinite(med) else f"> {args.days:g} days"
        print(f"  A/m {lo:g}-{hi:g} m^2/kg: {count} objects, {done} re-entered, median lifetime {median}")
    if args.out:
        image = write_outputs(data, args.out)
        print(f"wrote {args.out} and {image}")
    return data


if __name__ == "__main__":
    main()
