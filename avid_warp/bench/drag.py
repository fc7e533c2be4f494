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

``aero-exponential`` and ``aero-msis`` fly every object on a tabulated ``Aero`` instead of the
cannonball, in the same atmosphere: the sphere-cone Newtonian table shipped in
assets/aero/sphere_cone_newtonian.csv (CD, CL over Mach 1.5-30 x alpha -180..180 deg; LEO flight sits
near Mach 8-12), reference area the debris cross-section (A/m as above), reference length 0.2 m
(its diameter), centre of pressure 0.02 m behind the centre of mass on body x. In 6DOF the force
and its moment turn the body (weathervaning about the relative wind), with the rotation of
``--rotation`` (default "auto": coupled for the objects on a table, whose force depends on the
attitude within a step, split for gravity only and the cannonball; "split" holds the attitude over the
translational stages, metres of error per hour here, and applies the torque as kicks). Their
reference is DOP853 at rtol 1e-13 with the attitude coupled into the stages (6DOF; 3DOF rows: the
attitude held), since the table's force depends on the attitude.
"""

import datetime as dt
import math
import time

import numpy as np

from .. import GravityModel
from ..device import init_warp, pick_device
from .._paths import asset_path
from ..environment import Aero, AeroTable, ExponentialAtmosphere, MsisAtmosphere
from ..frames import Earth
from ..generators import leo_shell
from ..stepping import cpu_threads
from .common import leo_simulation

DRAG_MODELS = ("none", "exponential", "msis", "aero-exponential", "aero-msis")
"""Values of ``--drag`` (``none`` is the gravity-only baseline, always timed first; ``aero-<atmosphere>``:
the coefficient table in that atmosphere)."""
EPOCH = dt.datetime(2026, 3, 20, 0, 0, tzinfo=dt.timezone.utc)
"""Epoch of the drag benchmark (Earth rotation angle, NRLMSIS date)."""
CD = 2.2
"""Drag coefficient of the benchmark debris [-]."""
DRAG_AREA = math.pi * 0.1**2
"""Drag area of the benchmark debris (the 0.1 m sphere's cross-section) [m^2]; its mass is 1 kg."""
AERO_TABLE = "aero/sphere_cone_newtonian.csv"
"""Coefficient table of the aero rows (in ``assets/``): modified Newtonian CD, CL over Mach x alpha."""
AERO_REF_LENGTH = 0.2
"""Reference length of the aero rows (the debris diameter) [m]; the reference area is ``DRAG_AREA``."""
AERO_COP_BODY = (-0.02, 0.0, 0.0)
"""Centre of pressure of the aero rows relative to the centre of mass, body axes [m] (behind it on x)."""
REFERENCE_RTOL = 1e-13
"""Tolerance of the reference run on the sample (same equations, same atmosphere)."""
REFERENCE_MAX_STEPS = 10**7
"""Step limit per object of the reference run (at rtol 1e-13 a tumbling body on a table, whose
coefficients have kinks at the nodes, can pass DOP853's default 1e5 in a day)."""


def parse_drag(text):
    """"exponential,msis" -> ("none", "exponential", "msis") (the baseline first, then in ``DRAG_MODELS``
    order); ValueError naming --drag."""
    names = [x.strip().lower() for x in text.split(",") if x.strip()]
    bad = [x for x in names if x not in DRAG_MODELS]
    if bad or not names:
        raise ValueError(f"--drag items must be among {list(DRAG_MODELS)}, got {text!r}")
    return ("none",) + tuple(x for x in DRAG_MODELS[1:] if x in names)


def atmosphere_for(name, span, earth):
    """The atmosphere of ``--drag`` item ``name`` (``aero-`` stripped) for a run of ``span`` [s] from
    ``EPOCH`` (None: none)."""
    name = name.removeprefix("aero-")
    if name == "none":
        return None
    if name == "exponential":
        return ExponentialAtmosphere()
    days = max(int(math.ceil(span / 86400.0 - 1e-9)), 1)
    return MsisAtmosphere(EPOCH, f107=150.0, f107a=150.0, ap=15.0, days=days, altitude_max=1.3e6, earth=earth)


def bench_aero():
    """The ``Aero`` of the aero rows: ``AERO_TABLE``, area ``DRAG_AREA``, ``AERO_REF_LENGTH``, ``AERO_COP_BODY``."""
    return Aero(AeroTable.from_csv(asset_path(AERO_TABLE)), ref_area=DRAG_AREA, ref_length=AERO_REF_LENGTH,
                cop_body=AERO_COP_BODY)


def _sim(gravity, r, v, device, attitude, atmosphere, earth, aero=None, rotation="auto"):
    cannonball = atmosphere is not None and aero is None
    return leo_simulation(gravity, len(r), device, attitude=attitude, r=r, v=v, earth=earth, atmosphere=atmosphere,
                          cd=CD, drag_area=DRAG_AREA if cannonball else 0.0, aero=aero, rotation=rotation)


def _timed(wp, sim, span, method):
    name, value = method
    kwargs = {"rtol": value, "atol": 1e-6} if name == "dop853" else {"integrator": "rk4", "dt": value}
    wp.synchronize_device(sim.device)
    start = time.perf_counter()
    traj = sim.run(span, store=False, **kwargs)  # no host samples: time the propagation only
    wp.synchronize_device(sim.device)
    return time.perf_counter() - start, float(traj.steps.sum())


def _reference(gravity, r, v, span, device, atmosphere, earth, aero=None, attitude=False):
    """(final positions [m] of the sample, ids of sample objects that ended in it) by DOP853 at
    ``REFERENCE_RTOL`` with up to ``REFERENCE_MAX_STEPS`` steps: 3DOF for gravity only and the cannonball
    (the attitude enters neither), else in ``attitude``'s mode with the rotation coupled into the stages
    and their error control (the table's force depends on the attitude)."""
    from ..dynamics.integrators import DOP853  # lazy: the integrator choice is only needed here

    attitude = attitude and aero is not None
    sim = _sim(gravity, r, v, device, attitude, atmosphere, earth, aero, "coupled" if attitude else "auto")
    sim.run(span, integrator=DOP853(rtol=REFERENCE_RTOL, atol=1e-9, max_steps=REFERENCE_MAX_STEPS), store=False)
    return sim.state()["r"], set(np.asarray(sim.ends["id"]).tolist())


def _errors(sim, ref, k):
    """(max, median position error [m] over the first ``k`` objects that ended in neither run, count of
    those that ended: a deactivated object keeps its last state, no error of the integrator)."""
    end_r, ended = ref
    ended = ended | set(np.asarray(sim.ends["id"]).tolist())
    keep = np.array([i not in ended for i in range(k)], dtype=bool)
    err = np.linalg.norm(sim.state()["r"][:k] - end_r, axis=1)[keep]
    return (float(np.max(err)), float(np.median(err))) if err.size else (float("nan"),) * 2, int(k - keep.sum())


HEADER = (f"{'gravity':>9} {'N':>8} {'method':>12} {'6dof':>4} {'drag':>16} {'wall s':>8} {'steps/obj':>9} "
          f"{'obj-steps/s':>11} {'obj-s/s':>9} {'err m':>8} {'med m':>8} {'cost x':>6}")


def _line(row):
    return (f"{row['gravity']:>9} {row['n']:>8} {row['method']:>12} {'yes' if row['attitude'] else 'no':>4} "
            f"{row['drag']:>16} {row['wall']:>8.3g} {row['steps_per_obj']:>9.0f} {row['obj_steps_per_s']:>11.3e} "
            f"{row['obj_s_per_s']:>9.3e} {row['err_m']:>8.2e} {row['err_median_m']:>8.2e} {row['cost']:>6.2f}")


def drag_table(sizes, methods, drags, *, device=None, span=86400.0, gravity_specs=("zonal:6",),
               attitude_modes=(True,), sample=64, rotation="auto", out=print):
    """Print and return the rows (dicts) of the drag-cost table; ``drags`` from ``parse_drag``;
    ``rotation``: ``Simulation(rotation=)`` of the timed runs."""
    wp = init_warp()
    dev = pick_device(device)
    earth = Earth.at_epoch(EPOCH)
    threads = "all" if dev.is_cuda else cpu_threads()
    out(f"# bench device --drag: {dev} ({getattr(dev, 'name', '')}), {threads} CPU thread(s), span {span:g} s, "
        f"LEO shell 300-1200 km, Cd {CD:g}, A/m {DRAG_AREA:.4f} m^2/kg, rotating Earth, epoch {EPOCH:%Y-%m-%d}")
    if any(name.startswith("aero-") for name in drags):
        out(f"# aero rows: {AERO_TABLE} (Mach x alpha), S {DRAG_AREA:.4f} m^2, L {AERO_REF_LENGTH:g} m, CoP "
            f"{AERO_COP_BODY} m from the CoM (body), rotation {rotation}; reference: rotation coupled")
    out(f"# err, med: max and median over {sample} objects after the span against DOP853 rtol {REFERENCE_RTOL:g} "
        "on the same equations; cost: gravity-only object-s/s over this row's (same N, method, attitude)")
    out(HEADER)
    aero = bench_aero() if any(name.startswith("aero-") for name in drags) else None
    cases = _cases(drags, span, earth, aero, out)
    rows = []
    for spec in gravity_specs:
        kind, _, deg = spec.partition(":")
        gravity = GravityModel.zonal(int(deg)) if kind == "zonal" else GravityModel.harmonics(int(deg))
        for n in sizes:
            r, v = leo_shell(n, seed=1)
            k = min(sample, n)
            refs = {}
            for method in methods:
                for attitude in attitude_modes:
                    base = None
                    for name, (atm, body_aero) in cases.items():
                        key = (name, attitude and body_aero is not None)
                        if key not in refs:
                            refs[key] = _reference(gravity, r[:k], v[:k], span, dev, atm, earth, body_aero, attitude)
                        args = (dev, attitude, atm, earth, body_aero, rotation)
                        _timed(wp, _sim(gravity, r[:16], v[:16], *args), 60.0, method)  # compile
                        sim = _sim(gravity, r, v, *args)
                        wall, steps = _timed(wp, sim, span, method)
                        (err, med), ended = _errors(sim, refs[key], k)
                        obj_s = n * span / wall
                        base = obj_s if base is None else base
                        row = {"gravity": spec, "n": n, "method": f"{method[0]}:{method[1]:g}", "attitude": attitude,
                               "drag": name, "wall": wall, "steps_per_obj": steps / n, "obj_steps_per_s": steps / wall,
                               "obj_s_per_s": obj_s, "err_m": err, "err_median_m": med,
                               "cost": base / obj_s, "ended": ended}
                        rows.append(row)
                        out(_line(row))
                        if ended:
                            out(f"#   {ended} of the {k} sampled objects ended (sim.ends) in this run or its "
                                "reference: left out of err and med")
    return rows


def _cases(drags, span, earth, aero, out):
    """{--drag item: (atmosphere, Aero or None)}, each atmosphere built once (msis and aero-msis share it)."""
    atmospheres, cases = {}, {}
    for name in drags:
        base = name.removeprefix("aero-")
        if base not in atmospheres:
            start = time.perf_counter()
            atmospheres[base] = atmosphere_for(base, span, earth)
            if base == "msis":
                out(f"# msis table: {atmospheres[base].table_bytes / 1e6:.1f} MB, sampled in "
                    f"{time.perf_counter() - start:.1f} s (not in the timings)")
        cases[name] = (atmospheres[base], aero if name.startswith("aero-") else None)
    return cases
