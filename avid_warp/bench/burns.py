"""``avid-warp bench burns``: the cost of a scheduled finite burn on every object, against the same
population without burns, in one process (issue 16: goal < 1.3x on one GPU at 1e5 objects).

The LEO benchmark population (1 kg debris, bench/common.py) under J2..J6, 3DOF by default, each object
with 0.2 kg of propellant and one finite burn: ``--thrust`` [N] along the velocity (VNB), Isp 300 s, for
``--burn`` seconds from a seeded start spread uniformly over the span (so every object lands its own
steps on its own burn start and end). Each row: object-steps/s, simulated object-s per wall second, the
position error after the span on a sample against DOP853 at rtol 1e-13 on the same equations, and the
cost = the baseline's object-s/s over this row's. Rows: "no" (no burns), "late" (every burn after the
span: the bookkeeping of a simulation with burns, no thrust), "yes". On the CPU the "no" row takes the 3DOF
lanes path (gravity alone, 4 objects per thread) and the others the scalar path: "yes" over "late" is
the cost of the burns themselves there.
"""

import time

import numpy as np

from .. import GravityModel
from ..device import init_warp, pick_device
from ..propulsion import FiniteBurn, ThrustProfile
from ..generators import leo_shell
from .common import leo_simulation
from .drag import _timed

PROPELLANT = 0.2
"""Propellant of each 1 kg benchmark object [kg]."""
ISP = 300.0
"""Specific impulse of the benchmark burns [s]."""
REFERENCE_RTOL = 1e-13
"""Tolerance of the reference run on the sample."""


def _population(gravity, r, v, device, attitude, starts, thrust, length):
    """The benchmark objects at (r, v) [m, m/s]; ``starts`` [s]: each one's burn start (None: no burns)."""
    sim = leo_simulation(gravity, len(r), device, attitude=attitude, r=r, v=v, propellant=PROPELLANT)
    if starts is not None:
        profile = ThrustProfile([0.0, length], thrust=[thrust, thrust], name="bench")
        sim.add_burn(np.arange(len(r)), FiniteBurn(profile, direction=(1.0, 0.0, 0.0), frame="VNB", isp=ISP),
                     start=starts)
    return sim


def bench_burns(sizes, *, device=None, span=21600.0, rtol=1e-9, thrust=0.01, length=300.0, attitude=False,
                sample=16, out=print):
    """Print and return the rows (see the module doc)."""
    wp = init_warp()
    dev = pick_device(device)
    gravity = GravityModel.zonal(6)
    method = ("dop853", rtol)
    out(f"# bench burns: {dev} ({getattr(dev, 'name', '')}), J2..J6, span {span:g} s, DOP853 rtol {rtol:g}, "
        f"{'6DOF' if attitude else '3DOF'}, burn {thrust:g} N x {length:g} s VNB along-track per 1 kg object")
    out(f"{'N':>8} {'burns':>5} {'add s':>6} {'wall s':>8} {'steps/obj':>9} {'obj-steps/s':>11} {'obj-s/s':>9} "
        f"{'err m':>8} {'cost x':>6}")
    rows = []
    for n in sizes:
        base = None
        r, v = leo_shell(n, seed=1)
        k = min(sample, n)
        for burns in ("no", "late", "yes"):
            starts = {"no": None, "late": np.full(n, span + 1.0),
                      "yes": np.random.default_rng(2).uniform(0.0, span - length, n)}[burns]
            warm = None if starts is None else np.full(16, 10.0)
            _timed(wp, _population(gravity, r[:16], v[:16], dev, attitude, warm, thrust, 60.0), 120.0, method)
            t_add = time.perf_counter()
            sim = _population(gravity, r, v, dev, attitude, starts, thrust, length)
            t_add = time.perf_counter() - t_add
            wall, steps = _timed(wp, sim, span, method)
            ref = _population(gravity, r[:k], v[:k], dev, attitude, None if starts is None else starts[:k], thrust,
                              length)
            ref.run(span, rtol=REFERENCE_RTOL, atol=1e-9, store=False)
            err = float(np.max(np.linalg.norm(sim.state()["r"][:k] - ref.state()["r"], axis=1)))
            rate = n * span / wall
            base = rate if base is None else base
            row = {"n": n, "burns": burns, "add_s": t_add, "wall": wall, "steps_per_obj": steps / n,
                   "obj_steps_per_s": steps / wall, "obj_s_per_s": rate, "err_m": err, "cost": base / rate}
            rows.append(row)
            out(f"{n:>8} {burns:>5} {t_add:>6.2f} {wall:>8.3g} {steps / n:>9.0f} "
                f"{steps / wall:>11.3e} {rate:>9.3e} {err:>8.1e} {base / rate:>6.2f}")
    return rows


def add_arguments(parser):
    parser.add_argument("--n", default="10000,100000", help="comma-separated population sizes")
    parser.add_argument("--span", type=float, default=21600.0, help="simulated span [s]")
    parser.add_argument("--rtol", type=float, default=1e-9, help="DOP853 rtol of the timed runs")
    parser.add_argument("--thrust", type=float, default=0.01, help="thrust of each burn [N] (1 kg objects)")
    parser.add_argument("--burn", type=float, default=300.0, help="length of each burn [s]")
    parser.add_argument("--attitude", choices=("on", "off"), default="off", help="6DOF (on) or 3DOF (off)")
    parser.add_argument("--sample", type=int, default=16, help="objects whose error is measured")
    parser.add_argument("--device", default=None)


def main(args):
    return bench_burns([int(float(x)) for x in args.n.split(",")], device=args.device, span=args.span,
                       rtol=args.rtol, thrust=args.thrust, length=args.burn, attitude=args.attitude == "on",
                       sample=args.sample)
