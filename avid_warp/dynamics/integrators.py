"""Choice of integrator and its tolerances (the kernels are in kernels/integrate.py).

- ``DOP853``: adaptive embedded Runge-Kutta 8(5,3) of Hairer & Wanner, one step size per object,
  every object landing exactly on each output time. The default for orbital work.
- ``RK4``: classical fixed-step 4th-order Runge-Kutta, several steps per kernel launch; for short
  flights and convergence tests.
- ``Rosenbrock`` (avid_warp.dynamics.stiff): RODAS4, L-stable, for stiff terms (strong damping).
"""

from dataclasses import dataclass
import math

from ..kernels import ids
from .stiff import Rosenbrock


STATUS_TEXT = ids.STATUS_TEXT
"""Message per integrator status code (re-exported from kernels.ids, where the codes are defined)."""

STATUS_MEETS_SURFACE = ids.STATUS_MEETS_SURFACE
"""Status of an object whose exact arc met the surface (kernels.kepler.STATUS_MEETS_SURFACE)."""


@dataclass(frozen=True)
class DOP853:
    """Adaptive DOP853.

    rtol:      relative tolerance per step [-] on the norm of each state vector (r, v, q, omega).
    atol:      absolute tolerance per step, in the SI unit of each component (m, m/s, -, rad/s).
    h_max:     largest step [s] (None: no limit).
    max_steps: most steps (accepted + rejected) one object may take in one output interval.
    """

    rtol: float = 1e-10
    atol: float = 1e-9
    h_max: float = None
    max_steps: int = 100_000

    def __post_init__(self):
        if not (isinstance(self.rtol, (int, float)) and 1e-16 <= self.rtol <= 1e-2):
            raise ValueError(f"DOP853.rtol must be in [1e-16, 1e-2], got {self.rtol!r}")
        if not (isinstance(self.atol, (int, float)) and math.isfinite(self.atol) and self.atol > 0):
            raise ValueError(f"DOP853.atol must be > 0, got {self.atol!r}")
        if self.h_max is not None and not (math.isfinite(self.h_max) and self.h_max > 0):
            raise ValueError(f"DOP853.h_max must be > 0 s or None, got {self.h_max!r}")
        if not (isinstance(self.max_steps, int) and self.max_steps > 0):
            raise ValueError(f"DOP853.max_steps must be an int > 0, got {self.max_steps!r}")

    name = "dop853"


@dataclass(frozen=True)
class RK4:
    """Fixed-step RK4 with step ``dt`` [s] (> 0); output intervals must be whole multiples of dt."""

    dt: float

    def __post_init__(self):
        if not (isinstance(self.dt, (int, float)) and math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"RK4.dt must be > 0 s, got {self.dt!r}")

    name = "rk4"


def make_integrator(integrator, *, dt=None, rtol=None, atol=None):
    """Resolve ``integrator`` ("dop853", "rk4", or an instance) with keyword overrides.

    An instance carries its own settings: passing ``dt``, ``rtol`` or ``atol`` beside it is refused
    (they would otherwise be ignored silently); use ``dataclasses.replace(instance, ...)`` instead.
    """
    if isinstance(integrator, (DOP853, RK4, Rosenbrock)):
        given = [name for name, value in (("dt", dt), ("rtol", rtol), ("atol", atol)) if value is not None]
        if given:
            raise ValueError(f"{', '.join(given)} cannot be combined with an integrator instance "
                             f"({integrator!r} has its own settings): set them on the instance")
        return integrator
    name = str(integrator).lower()
    if name in ("dop853", "rosenbrock"):
        kwargs = {}
        if rtol is not None:
            kwargs["rtol"] = rtol
        if atol is not None:
            kwargs["atol"] = atol
        if dt is not None:
            kwargs["h_max"] = dt
        return DOP853(**kwargs) if name == "dop853" else Rosenbrock(**kwargs)
    if name == "rk4":
        if rtol is not None or atol is not None:
            raise ValueError("rtol and atol apply to 'dop853' and 'rosenbrock' only; 'rk4' takes the fixed step dt")
        if dt is None:
            raise ValueError("integrator 'rk4' needs dt (the fixed step, s > 0)")
        return RK4(dt=dt)
    raise ValueError(f"integrator must be 'dop853', 'rosenbrock' or 'rk4' (or an instance), got {integrator!r}")
