"""``avid-warp bench device --drag exponential,msis``: the cost of the cannonball drag against the same
gravity-only run, in one process.

For each gravity model, N, method and attitude mode it times the LEO benchmark population (1 kg,
0.1 m debris spheres, bench/common.py) three ways on the same device with the same states and the
same (rotating) Earth: gravity only (no atmosphere, drag area 0), then with the drag of each model
asked for (Cd 2.2, A = pi (0.1 m)^2, A/m = 0.0314 m^2/kg; the exponential model of Vallado Table 8-4,
or an NRLMSIS 2.1 table with F10.7 = F10.7a = 150 sfu, Ap = 15 sampled over the span, 0-1300 km).
Each row gives object-steps/s, simulated object-s per wall second, its position error after the span
on a sample against avid_warp's own DOP853 at rtol 1e-13 on the same equations (same atmosphere), and
the cost: the gravity-only row's object-s/s over this row's (1.00 for the gravity-only row).
"""

import datetime as dt
import math
import time

import numpy as np

from .. import GravityModel
from ..device import init_warp, pick_device
from ..environment import ExponentialAtmosphere, MsisAtmosphere
from ..frames import Earth
from ..generators import leo_shell
from ..stepping import cpu_threads
from .common import leo_simulation

DRAG_MODELS = ("none", "exponential", "msis")
"""Values of ``--drag`` (``none`` is the gravity-only baseline, always timed first)."""
EPOCH = dt.datetime(2026, 3, 20, 0, 0, tzinfo=dt.timezone.utc)
"""Epoch of the drag benchmark (Earth rotation angle, NRLMSIS date)."""
CD = 2.2
"""Drag coefficient of the benchmark debris [-]."""
DRAG_AREA = math.pi * 0.1**2
"""Drag area of the benchmark debris (the 0.1 m sphere's cross-section) [m^2]; its mass is 1 kg."""
REFERENCE_RTOL = 1e-13
"""Tolerance of the reference run on the sample (same equations, same atmosphere)."""


def parse_drag(text):
    """"exponential,msis" -> ("none", "exponential", "msis") (the baseline first); ValueError naming --drag."""
    names = [x.strip().lower() for x in text.split(",") if x.strip()]
    bad = [x for x in names if x not in DRAG_MODELS]
    if bad or not names:
        raise ValueError(f"--drag items must be among {list(DRAG_MODELS)}, got {text!r}")
    return ("none",) + tuple(x for x in DRAG_MODELS[1:] if x in names)


def atmosphere_for(name, span, earth):
    """The atmosphere of ``--drag`` item ``name`` for a run of ``span`` [s] from ``EPOCH`` (None: none)."""
    if name == "none":
        return None
    if name == "exponential":
        return ExponentialAtmosphere()
    days = max(int(math.ceil(span / 86400.0 - 1e-9)), 1)
    return MsisAtmosphere(EPOCH, f107=150.0, f107a=150.0, ap=15.0, days=days, altitude_max=1.3e6, earth=earth)


def _sim(gravity, r, v, device, attitude, atmosphere, earth):
    return leo_simulation(gravity, len(r), device, attitude=attitude, r=r, v=v, earth=earth, atmosphere=atmosphere,
                          cd=CD, drag_area=0.0 if atmosphere is None else DRAG_AREA)


def _timed(wp, sim, span, method):
    name, value = method
    kwargs = {"rtol": value, "atol": 1e-6} if name == "dop853" else {"integrator": "rk4", "dt": value}
    wp.synchronize_device(sim.device)
    start = time.perf_counter()
    traj = sim.run(span, store=False, **kwargs)  # no host samples: time the propagation only
    wp.synchronize_device(sim.device)
    return time.perf_counter() - start, float(traj.steps.sum())


def _reference(gravity, r, v, span, device, atmosphere, earth):
    """Final positions [m] of the sample by DOP853 at ``REFERENCE_RTOL``, 3DOF (the attitude does not
    enter the cannonball drag or zonal gravity)."""
    sim = _sim(gravity, r, v, device, False, atmosphere, earth)
    sim.run(span, rtol=REFERENCE_RTOL, atol=1e-9, store=False)
    return sim.state()["r"]


HEADER = (f"{'gravity':>9} {'N':>8} {'method':>12} {'6dof':>4} {'drag':>11} {'wall s':>8} {'steps/obj':>9} "
          f"{'obj-steps/s':>11} {'obj-s/s':>9} {'err m':>8} {'cost x':>6}")


def _line(row):
    return (f"{row['gravity']:>9} {row['n']:>8} {row['method']:>12} {'yes' if row['attitude'] else 'no':>4} "
            f"{row['drag']:>11} {row['wall']:>8.3g} {row['steps_per_obj']:>9.0f} {row['obj_steps_per_s']:>11.3e} "
            f"{row['obj_s_per_s']:>9.3e} {row['err_m']:>8.2e} {row['cost']:>6.2f}")


def drag_table(sizes, methods, drags, *, device=None, span=86400.0, gravity_specs=("zonal:6",),
               attitude_modes=(True,), sample=64, out=print):
    """Print and return the rows (dicts) of the drag-cost table; ``drags`` from ``parse_drag``."""
    wp = init_warp()
    dev = pick_device(device)
    earth = Earth.at_epoch(EPOCH)
    threads = "all" if dev.is_cuda else cpu_threads()
    out(f"# bench device --drag: {dev} ({getattr(dev, 'name', '')}), {threads} CPU thread(s), span {span:g} s, "
        f"LEO shell 300-1200 km, Cd {CD:g}, A/m {DRAG_AREA:.4f} m^2/kg, rotating Earth, epoch {EPOCH:%Y-%m-%d}")
    out(f"# err: max over {sample} objects after the span against DOP853 rtol {REFERENCE_RTOL:g} on the same "
        "equations; cost: gravity-only object-s/s over this row's (same N, method, attitude)")
    out(HEADER)
    atmospheres = {}
    for name in drags:
        start = time.perf_counter()
        atmospheres[name] = atmosphere_for(name, span, earth)
        if name == "msis":
            out(f"# msis table: {atmospheres[name].table_bytes / 1e6:.1f} MB, sampled in "
                f"{time.perf_counter() - start:.1f} s (not in the timings)")
    rows = []
    for spec in gravity_specs:
        kind, _, deg = spec.partition(":")
        gravity = GravityModel.zonal(int(deg)) if kind == "zonal" else GravityModel.harmonics(int(deg))
        for n in sizes:
            r, v = leo_shell(n, seed=1)
            k = min(sample, n)
            refs = {name: _reference(gravity, r[:k], v[:k], span, dev, atm, earth) for name, atm in atmospheres.items()}
            for method in methods:
                for attitude in attitude_modes:
                    base = None
                    for name, atm in atmospheres.items():
                        _timed(wp, _sim(gravity, r[:16], v[:16], dev, attitude, atm, earth), 60.0, method)  # compile
                        sim = _sim(gravity, r, v, dev, attitude, atm, earth)
                        wall, steps = _timed(wp, sim, span, method)
                        err = float(np.max(np.linalg.norm(sim.state()["r"][:k] - refs[name], axis=1)))
                        obj_s = n * span / wall
                        base = obj_s if base is None else base
                        row = {"gravity": spec, "n": n, "method": f"{method[0]}:{method[1]:g}", "attitude": attitude,
                               "drag": name, "wall": wall, "steps_per_obj": steps / n, "obj_steps_per_s": steps / wall,
                               "obj_s_per_s": obj_s, "err_m": err, "cost": base / obj_s}
                        rows.append(row)
                        out(_line(row))
    return rows
