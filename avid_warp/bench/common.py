"""What the benchmarks share: the LEO test population and the ``dop853:RTOL,rk4:DT`` method lists.

Public so that tools and users can rebuild the exact population a benchmark timed.
"""

import numpy as np

from ..bodies import Body
from ..frames import Earth
from ..generators import leo_shell
from ..shapes import Sphere

OMEGA_SIGMA = 0.01
"""Standard deviation [rad/s] of each body-rate component of the benchmark debris (a slow tumble: the
fastest of 1e7 turns ~0.6 rad in a 10 s RK4 step, inside the RK4 turn limit)."""


def leo_simulation(gravity, n, device, *, attitude=True, seed=1, r=None, v=None, earth=None, atmosphere=None,
                   cd=2.2, drag_area=0.0, aero=None, rotation="auto", propellant=0.0):
    """A Simulation of ``n`` 1 kg, 0.1 m debris spheres in a LEO shell (ECI, ``earth`` default non-rotating),
    with seeded body rates when ``attitude``; ``r``, ``v`` (n, 3) [m, m/s] replace the shell's states. The
    first k objects of a population of n are those of any larger one (same seed). ``atmosphere``, ``cd``
    [-] and ``drag_area`` [m^2]: the drag (``Simulation(atmosphere=)``, ``add_many(cd=, drag_area=)``);
    ``aero``: None or one ``avid_warp.environment.Aero`` for every object (needs ``atmosphere`` and
    ``drag_area`` 0); ``rotation``: ``Simulation(rotation=)`` ("auto", "split", "coupled"); ``propellant``
    [kg] of each 1 kg object (what its burns may use)."""
    from ..sim import Simulation  # lazy: the simulator imports Warp, which the CLI parser does not need

    if r is None:
        r, v = leo_shell(max(n, 1), seed=seed)
        r, v = r[:n], v[:n]
    sim = Simulation("ECI", gravity, device=device, attitude=attitude, capacity=max(n, 1),
                     earth=Earth.non_rotating() if earth is None else earth, atmosphere=atmosphere,
                     rotation=rotation)
    omega = np.random.default_rng(seed).normal(0.0, OMEGA_SIGMA, (n, 3)) if attitude else (0.0, 0.0, 0.0)
    sim.add_many(Body("debris", 1.0, shape=Sphere(0.1)), r=r, v=v, omega=omega, cd=cd, drag_area=drag_area,
                 aero=aero, propellant=propellant)
    return sim


def parse_specs(text, field="--integrators"):
    """"dop853:1e-10,rk4:30" -> [("dop853", 1e-10), ("rk4", 30.0)]; ValueError naming ``field``."""
    specs = []
    for item in text.split(","):
        name, _, value = item.partition(":")
        name = name.strip().lower()
        if name not in ("dop853", "rk4") or not value:
            raise ValueError(f"{field} items must be dop853:RTOL or rk4:DT, got {item!r}")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"{field} items must be dop853:RTOL or rk4:DT with a number, got {item!r}") from None
        if not number > 0.0:
            raise ValueError(f"{field} items need a value > 0, got {item!r}")
        specs.append((name, number))
    return specs
