"""Solar radiation pressure (SRP) and the Earth's shadow: host configuration and NumPy twins.

``SolarRadiationPressure`` is what a simulation is given (``Simulation(..., epoch=, srp=)``, docs/third_body.md);
``srp_columns`` checks the per-object inputs of ``Simulation.add`` (``cr``, ``srp_area``), ``device_struct``
builds the kernels' ``Radiation`` struct; the functions below evaluate the device formulas of
kernels/third_body.py in NumPy, for users and as test oracles. Positions are geocentric, in the
simulation's ECI [m] (the Sun from ``avid_warp.environment.ephemeris``); results in ECI.

Sources: P = 4.56e-6 N/m^2 at 1 AU (Montenbruck & Gill 2000, Satellite Orbits, sec. 3.4.1: solar flux
1367 W/m^2 over c), scaled by (AU / distance)^2; shadow models of M&G sec. 3.4.2 (cylindrical, and
conical with umbra, penumbra and annular phases, the Earth a sphere of the WGS84 equatorial radius);
flat plate of M&G eq. 3.75 with a Lambertian diffuse part:
    F = -nu P A cos(theta) [(1 - rho_s) e + 2 (rho_s cos(theta) + rho_d / 3) n],  cos(theta) = n . e > 0,
e the unit vector to the Sun, n the plate's outward normal, rho_s / rho_d specular / diffuse reflectivity.
"""

import math
from dataclasses import dataclass

import numpy as np

from ..constants import WGS84_A
from ..kernels import ids
from .ephemeris import AU

SRP_PRESSURE_1AU = 4.56e-6
"""Solar radiation pressure at 1 AU [N/m^2] (Montenbruck & Gill 2000, sec. 3.4.1)."""
R_SUN = 6.957e8
"""Nominal solar radius [m] (IAU 2015 resolution B3)."""
R_EARTH_SHADOW = WGS84_A
"""Radius of the spherical Earth that casts the shadow [m] (WGS84 equatorial)."""
SHADOW_MODELS = ids.SHADOW_MODELS
"""Shadow models; the index is the kernels' id (kernels/ids.py SHADOW_*)."""
SRP_MODELS = ids.SRP_MODELS
"""Radiation-pressure models; the index is the kernels' id (kernels/ids.py SRP_*)."""
CR_RANGE = (0.0, 2.5)
"""Accepted cannonball radiation-pressure coefficients Cr (1 absorbing, 2 mirror; fits may exceed 2)."""
SRP_AREA_MAX = 1e6
"""Largest per-object SRP area [m^2] ``Simulation.add`` accepts (the drag area's bound)."""
OFFSET_MAX = 1e3
"""Largest flat-plate centre-of-pressure offset [m]."""


def _number(value, name, lo, hi):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"SolarRadiationPressure.{name} must be a number in [{lo:g}, {hi:g}], got {value!r}") from None
    if not math.isfinite(x) or x < lo or x > hi:
        raise ValueError(f"SolarRadiationPressure.{name} must be in [{lo:g}, {hi:g}], got {value!r}")
    return x


@dataclass(frozen=True)
class SolarRadiationPressure:
    """Solar radiation pressure on every object.

    model:          "cannonball" (Cr, A/m, force along the Sun line) or "flat_plate" (one-sided plate
                    fixed in the body frame: normal_body, area, specular, diffuse; force and torque)
    shadow:         "none", "cylindrical" or "conical" (penumbra)
    cr:             cannonball radiation-pressure coefficient [-], in CR_RANGE
    area_over_mass: cannonball area-to-mass ratio [m^2/kg], in (0, 100]
    normal_body:    plate's outward unit normal in body axes [-] (normalised here; norm in [0.5, 2])
    area:           plate area [m^2], in (0, 1e4]
    specular, diffuse: plate reflectivities [-], each in [0, 1], sum <= 1 (the rest is absorbed)
    offset_body:    plate's centre of pressure relative to the centre of mass, body axes [m] (norm <= 1e3):
                    the torque offset x F of a 6DOF run
    In a simulation each object carries its own ``cr`` and ``srp_area`` (``Simulation.add``); cr,
    area_over_mass (times the object's mass) and area are the defaults of objects added without them.
    """

    model: str = "cannonball"
    shadow: str = "conical"
    cr: float = 1.3
    area_over_mass: float = 0.01
    normal_body: tuple = (1.0, 0.0, 0.0)
    area: float = 1.0
    specular: float = 0.0
    diffuse: float = 0.0
    offset_body: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if self.model not in SRP_MODELS:
            raise ValueError(f"SolarRadiationPressure.model must be one of {SRP_MODELS}, got {self.model!r}")
        if self.shadow not in SHADOW_MODELS:
            raise ValueError(f"SolarRadiationPressure.shadow must be one of {SHADOW_MODELS}, got {self.shadow!r}")
        values = {"cr": _number(self.cr, "cr", *CR_RANGE),
                  "area_over_mass": _number(self.area_over_mass, "area_over_mass", 0.0, 100.0),
                  "area": _number(self.area, "area", 0.0, 1e4),
                  "specular": _number(self.specular, "specular", 0.0, 1.0),
                  "diffuse": _number(self.diffuse, "diffuse", 0.0, 1.0)}
        for name in ("area_over_mass", "area"):
            if values[name] == 0.0:
                raise ValueError(f"SolarRadiationPressure.{name} must be > 0, got {getattr(self, name)!r}")
        if values["specular"] + values["diffuse"] > 1.0:
            raise ValueError(f"SolarRadiationPressure.specular + diffuse must be <= 1 (the rest is absorbed), got "
                             f"{values['specular']!r} + {values['diffuse']!r}")
        try:
            n = np.asarray(self.normal_body, dtype=np.float64)
        except (TypeError, ValueError):
            n = np.full(1, np.nan)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or not 0.5 <= np.linalg.norm(n) <= 2.0:
            raise ValueError(f"SolarRadiationPressure.normal_body must be a finite 3-vector of norm in [0.5, 2], "
                             f"got {self.normal_body!r}")
        values["normal_body"] = tuple(float(x) for x in n / np.linalg.norm(n))
        try:
            off = np.asarray(self.offset_body, dtype=np.float64)
        except (TypeError, ValueError):
            off = np.full(1, np.nan)
        if off.shape != (3,) or not np.all(np.isfinite(off)) or np.linalg.norm(off) > OFFSET_MAX:
            raise ValueError(f"SolarRadiationPressure.offset_body must be a finite 3-vector [m] of norm <= "
                             f"{OFFSET_MAX:g}, got {self.offset_body!r}")
        values["offset_body"] = tuple(float(x) for x in off)
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @property
    def shadow_id(self):
        """The kernels' id of ``shadow`` (kernels/ids.py SHADOW_*)."""
        return SHADOW_MODELS.index(self.shadow)

    @property
    def model_id(self):
        """The kernels' id of ``model`` (kernels/ids.py SRP_*)."""
        return SRP_MODELS.index(self.model)

    @property
    def exerts_torque(self):
        """True for a flat plate whose centre of pressure is off the centre of mass."""
        return self.model == "flat_plate" and any(x != 0.0 for x in self.offset_body)

    def device_struct(self):
        """The kernels' ``Radiation`` struct of this model, its per-object arrays unset (the caller sets
        ``obj_cr`` and ``obj_area`` to the rows of each launch)."""
        from ..kernels import third_body as kt  # lazy: Warp kernels (0.3-0.5 s)

        s = kt.Radiation()
        s.model, s.shadow = self.model_id, self.shadow_id
        s.normal_body, s.offset_body = self.normal_body, self.offset_body
        s.specular, s.diffuse = self.specular, self.diffuse
        return s

    def acceleration(self, r, r_sun, *, mass=None, q=None):
        """SRP acceleration [m/s^2] in ECI at r (N, 3) [m] with the Sun at r_sun (N, 3) or (3,) [m], shadow
        included. Flat plate: needs ``mass`` [kg] and the attitude ``q`` (x, y, z, w), body -> ECI."""
        r, r_sun = _rows(r, "r"), _rows(r_sun, "r_sun")
        nu = shadow_factor(r, r_sun, self.shadow)
        if self.model == "cannonball":
            return srp_cannonball_acc(r, r_sun, self.cr, self.area_over_mass, nu)
        if mass is None or q is None:
            raise ValueError("SolarRadiationPressure.acceleration: model 'flat_plate' needs mass [kg] and q")
        normal = _rotate(np.atleast_2d(np.asarray(q, dtype=np.float64)), np.asarray(self.normal_body))
        force = srp_flat_plate_force(normal, self.area, r, r_sun, self.specular, self.diffuse, nu)
        return force / np.asarray(mass, dtype=np.float64).reshape(-1, 1)


def srp_columns(srp, cr, srp_area, mass):
    """{"cr": (n,), "srp_area": (n,)} for n objects of masses ``mass`` (n,) [kg] added with ``cr`` and
    ``srp_area`` (None, a scalar or (n,)) under the model ``srp`` (None: no radiation pressure).

    None takes the model's default: cr = srp.cr; srp_area = srp.area_over_mass * mass (cannonball) or
    srp.area (flat plate), 0 without a model. ValueError for a value out of range (cr in CR_RANGE,
    srp_area in [0, SRP_AREA_MAX] m^2), a shape other than () or (n,), an srp_area > 0 without a model
    (the force would silently be missing), or a cr given to a flat plate (its reflection is the model's
    specular/diffuse; a per-object Cr would be ignored)."""
    mass = np.asarray(mass, dtype=np.float64).reshape(-1)
    n = mass.shape[0]
    if srp is not None and srp.model == "flat_plate" and cr is not None:
        raise ValueError("cr is the cannonball's coefficient: a flat plate's reflection is set by "
                         "SolarRadiationPressure(specular=, diffuse=); leave cr out (or use model='cannonball')")
    if cr is None:
        cr = srp.cr if srp is not None else 1.3
    if srp_area is None:
        srp_area = 0.0 if srp is None else (srp.area_over_mass * mass if srp.model == "cannonball" else srp.area)
    out = {}
    for key, value, (lo, hi), unit in (("cr", cr, CR_RANGE, ""), ("srp_area", srp_area, (0.0, SRP_AREA_MAX), " m^2")):
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{key} must be a number or ({n},) numbers in [{lo:g}, {hi:g}]{unit}, got {value!r}") from None
        if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != n):
            raise ValueError(f"{key} must be a scalar or have shape ({n},) (one per object), got {arr.shape}")
        arr = np.broadcast_to(arr, (n,))
        bad = ~((arr >= lo) & (arr <= hi))  # NaN fails too
        if np.any(bad):
            raise ValueError(f"{key} must be in [{lo:g}, {hi:g}]{unit}, got {float(arr[bad][0])!r} "
                             f"(row {int(np.argmax(bad))})")
        out[key] = arr
    if srp is None and np.any(out["srp_area"] > 0.0):
        raise ValueError("srp_area > 0 needs radiation pressure: Simulation(..., epoch=datetime, "
                         "srp=SolarRadiationPressure(...))")
    return out


def _rows(x, name):
    a = np.asarray(x, dtype=np.float64)
    if a.shape[-1:] != (3,) or a.ndim > 2:
        raise ValueError(f"{name} must have shape (3,) or (N, 3) [m], got {a.shape}")
    return np.atleast_2d(a)


def _rotate(q, v):
    """v (3,) turned by unit quaternions q (N, 4) (x, y, z, w): body -> frame."""
    w, u = q[:, 3:4], q[:, :3]
    t = 2.0 * np.cross(u, np.broadcast_to(v, u.shape))
    return v + w * t + np.cross(u, t)


def _norm(x):
    return np.linalg.norm(x, axis=-1, keepdims=True)


def shadow_factor(r, r_sun, model="conical"):
    """Fraction of the solar disk visible from r (N,) in [0, 1]; r, r_sun (N, 3) or (3,) geocentric [m].
    NumPy twin of kernels/third_body.shadow_factor."""
    r, r_sun = _rows(r, "r"), _rows(r_sun, "r_sun")
    r, r_sun = np.broadcast_arrays(r, r_sun)
    if model not in SHADOW_MODELS:
        raise ValueError(f"shadow model must be one of {SHADOW_MODELS}, got {model!r}")
    if model == "none":
        return np.ones(len(r))
    if model == "cylindrical":
        u = r_sun / _norm(r_sun)
        along = np.sum(r * u, axis=1)
        perp = np.linalg.norm(r - along[:, None] * u, axis=1)
        return np.where((along < 0.0) & (perp < R_EARTH_SHADOW), 0.0, 1.0)
    d = r_sun - r
    a = np.arcsin(np.minimum(R_SUN / _norm(d)[:, 0], 1.0))
    b = np.arcsin(np.minimum(R_EARTH_SHADOW / _norm(r)[:, 0], 1.0))
    c = np.arctan2(np.linalg.norm(np.cross(r, d), axis=1), -np.sum(r * d, axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        x = (c * c + a * a - b * b) / (2.0 * c)
        y = np.sqrt(np.maximum(a * a - x * x, 0.0))
        area = a * a * np.arccos(np.clip(x / a, -1, 1)) + b * b * np.arccos(np.clip((c - x) / b, -1, 1)) - c * y
        partial = 1.0 - area / (np.pi * a * a)
    return np.select([c >= a + b, c <= b - a, c <= a - b], [1.0, 0.0, 1.0 - b * b / (a * a)], partial)


def srp_pressure(r, r_sun):
    """Radiation pressure [N/m^2] at r (N,): P(1 AU) (AU / |r_sun - r|)^2."""
    d = _rows(r_sun, "r_sun") - _rows(r, "r")
    return SRP_PRESSURE_1AU * AU * AU / np.sum(d * d, axis=1)


def srp_cannonball_acc(r, r_sun, cr, area_over_mass, nu=1.0):
    """Cannonball SRP acceleration [m/s^2] (N, 3), away from the Sun: nu P Cr (A/m) (r - s)/|r - s|."""
    r, r_sun = _rows(r, "r"), _rows(r_sun, "r_sun")
    d = r - r_sun
    scale = np.asarray(nu) * srp_pressure(r, r_sun) * cr * area_over_mass
    return d / _norm(d) * np.reshape(scale, (-1, 1))


def srp_flat_plate_force(normal_world, area, r, r_sun, specular, diffuse, nu=1.0):
    """SRP force [N] (N, 3) on a one-sided flat plate (outward unit normal ``normal_world`` in ECI, area
    [m^2], reflectivities ``specular``, ``diffuse``); 0 where the plate faces away from the Sun."""
    r, r_sun, n = _rows(r, "r"), _rows(r_sun, "r_sun"), _rows(normal_world, "normal_world")
    e = r_sun - r
    e = e / _norm(e)
    cos_t = np.sum(n * e, axis=1, keepdims=True)
    scale = -np.reshape(np.asarray(nu) * srp_pressure(r, r_sun), (-1, 1)) * area * cos_t
    force = scale * ((1.0 - specular) * e + 2.0 * (specular * cos_t + diffuse / 3.0) * n)
    return np.where(cos_t > 0.0, force, 0.0)
