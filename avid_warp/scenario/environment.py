"""Scenario sections of the space environment: ``[atmosphere]``, ``[third_body]``, ``[srp]`` and the
per-object drag and radiation keys (``cd``, ``drag_area``, ``cr``, ``srp_area``) of ``[[bodies]]`` and
``[[populations]]`` (their ``aero`` tables: ``avid_warp.scenario.aero``).

Each parser builds the API's own model (``avid_warp.environment.ExponentialAtmosphere`` /
``MsisAtmosphere`` / ``ThirdBodyGravity`` / ``SolarRadiationPressure``) from a ``_Table``
(``avid_warp.scenario.schema``); an error of the model's own checks becomes a ``ScenarioError`` at the
key its message names. The keys are described in ``avid_warp.scenario``'s docstring.
"""

import dataclasses
import datetime as _dt
import importlib.util
import math
import os

import numpy as np

from ..environment import (GM_MOON, GM_SUN, SHADOW_MODELS, SRP_MODELS, ExponentialAtmosphere, MsisAtmosphere,
    SolarRadiationPressure, ThirdBodyGravity, read_space_weather)
from ..environment.atmosphere import ALTITUDE_RANGE, AP_RANGE, F107_RANGE, MAX_DAYS
from ..environment.ephemeris import BODIES, SOURCES
from ..environment.radiation import CR_RANGE, SRP_AREA_MAX
from ..environment.third_body import DEFAULT_STEP, STEP_RANGE
from .schema import _REQUIRED, _key_named

DAY = 86400.0

ATMOSPHERE_MODELS = ("exponential", "msis")
"""Values of ``[atmosphere] model``."""

CD_RANGE = (0.0, 100.0)
"""Accepted drag coefficients Cd [-] (``Simulation.add`` checks the same range)."""
DRAG_AREA_RANGE = (0.0, 1.0e6)
"""Accepted drag reference areas [m^2] (``Simulation.add`` checks the same range)."""
CD_DEFAULT = 2.2
"""Cd of an object that names none (``Simulation.add``'s default)."""

_MSIS_GRID = ("altitude_min", "altitude_max", "altitude_step", "lst_step", "time_step")
"""[atmosphere] keys of the NRLMSIS table grid [m or s] (``MsisAtmosphere`` keywords, same names)."""
_INDICES = (("f107", F107_RANGE, "sfu"), ("f107a", F107_RANGE, "sfu"), ("ap", AP_RANGE, ""))
"""Space-weather indices of [atmosphere] (number or one per UTC day), their ranges and units."""


def atmosphere_section(table, epoch, duration):
    """The atmosphere model of the ``[atmosphere]`` table (None when the table is absent): model =
    "exponential" (optional ``bands`` = [[h0 m, rho0 kg/m^3, H m], ...]) or "msis" (needs the top-level
    ``epoch``; the Earth is the scenario's)."""
    if table is None:
        return None
    model = table.string("model", choices=ATMOSPHERE_MODELS)
    if model == "exponential":
        bands = table.array("bands", (-1, 3), None, unit="m, kg/m^3, m")
        table.finish()
        kwargs = {} if bands is None else {"bands": tuple(map(tuple, bands.tolist()))}
        return _built(table, ExponentialAtmosphere, kwargs, {"bands": "bands"})
    return _msis(table, epoch, duration)


def run_days(epoch, duration):
    """UTC days, from the epoch's date, that a run of ``duration`` [s] > 0 from ``epoch`` touches."""
    midnight = _dt.datetime.combine(epoch.date(), _dt.time(), tzinfo=_dt.timezone.utc)
    end = (epoch - midnight).total_seconds() + duration
    return max(int(math.ceil(end / DAY - 1e-9)), 1)


def _msis(table, epoch, duration):
    if epoch is None:
        table.fail("model", "'msis' needs the top-level epoch (its tables are sampled at UTC dates)")
    if duration < 0.0:
        table.fail("model", "'msis' tables run forward from 00:00 UTC of the epoch's date: a backward run "
                            f"(duration {duration} s < 0) is not covered; put the epoch at the run's start")
    needed = run_days(epoch, duration)
    days = table.integer("days", None, lo=1, hi=MAX_DAYS)
    if days is None and needed > MAX_DAYS:
        table.fail("days", f"the run covers {needed} UTC days, more than the {MAX_DAYS} one NRLMSIS table holds")
    if days is not None and days < needed:
        table.fail("days", f"must cover the run: it touches {needed} UTC day(s) from {epoch.date()}, got {days}")
    grid = {k: table.number(k, None, lo=0.0, hi=ALTITUDE_RANGE[1] if k.startswith("alt") else DAY,
                            lo_open=k.endswith("step"), unit="m" if k.startswith("alt") else "s")
            for k in _MSIS_GRID}
    lat = table.angle("latitude_step", None, lo=0.0, hi=math.pi)
    grid = {k: v for k, v in grid.items() if v is not None}
    if lat is not None:
        grid["latitude_step"] = lat
    weather = table.has("space_weather")
    table.used.add("space_weather")  # listed among the accepted keys either way
    given = [k for k, _, _ in _INDICES if table.has(k)]
    if weather and given:
        table.fail(given[0], "give either space_weather (a CSV file) or f107, f107a and ap, not both")
    if weather:
        path = table.path_to_file("space_weather")
        table.finish()
        try:
            f107, f107a, ap = read_space_weather(path, epoch, days if days is not None else needed)
        except (OSError, ValueError) as exc:
            table.fail("space_weather", str(exc))
        indices = {"f107": f107, "f107a": f107a, "ap": ap}
    else:
        indices = {k: _index(table, k, rng, unit, needed, days) for k, rng, unit in _INDICES}
        table.finish()
    count = days if days is not None else max(needed, *(np.size(v) for v in indices.values()))
    names = {k: k for k in ("days", *grid, *indices)}
    return _built(table, MsisAtmosphere, {"days": count, **indices, **grid, "earth": table.ctx.earth},
                  names, epoch)


def _index(table, name, rng, unit, needed, days):
    """F10.7, F10.7a or Ap: a number, or one per UTC day from the epoch's date covering the run."""
    rng_text = f"in [{rng[0]:g}, {rng[1]:g}]{f' {unit}' if unit else ''}"
    value = table.raw(name, _REQUIRED, f"a number {rng_text}, or one per UTC day (or give space_weather)")
    if isinstance(value, list):
        arr = table.array(name, (-1,), unit=unit)
        want = days if days is not None else needed
        if (days is not None and len(arr) != days) or len(arr) < want:
            what = f"exactly days = {days}" if days is not None else f"at least the {needed} the run touches"
            table.fail(name, f"needs one value per UTC day from the epoch's date, {what}; got {len(arr)}")
        bad = np.flatnonzero((arr < rng[0]) | (arr > rng[1]))
        if bad.size:
            table.fail(name, f"[{bad[0]}] must be {rng_text}, got {float(arr[bad[0]])!r}")
        return arr
    return table.number(name, lo=rng[0], hi=rng[1], unit=unit)


def _built(table, cls, kwargs, names, *args):
    """``cls(*args, **kwargs)``, its ValueError/TypeError as a ScenarioError at the key of ``names``
    ({keyword: TOML key}) that its message names first (else at the table)."""
    try:
        return cls(*args, **kwargs)
    except (ValueError, TypeError) as exc:
        table.fail(_key_named(str(exc), names), str(exc), isinstance(exc, TypeError))


# ---------------------------------------------------------------------------------------------
# per-object drag keys


def drag_keys(table, n=None):
    """(cd, drag_area) of a ``[[bodies]]`` (``n`` None: numbers) or ``[[populations]]`` entry (``n``
    objects: a number or ``n`` numbers each). ``drag_area`` > 0 needs ``[atmosphere]``."""
    cd = _per_object(table, "cd", CD_DEFAULT, CD_RANGE, "", n)
    area = _per_object(table, "drag_area", 0.0, DRAG_AREA_RANGE, "m^2", n)
    if table.ctx.atmosphere is None and np.any(np.asarray(area) > 0.0):
        table.fail("drag_area", "> 0 needs an [atmosphere] table (model = \"exponential\" or \"msis\"): "
                                "without one the drag would be missing")
    return cd, area


def _per_object(table, name, default, rng, unit, n):
    if n is None or not isinstance(table.raw(name, None), list):
        return table.number(name, default, lo=rng[0], hi=rng[1], unit=unit)
    arr = table.array(name, (-1,), unit=unit)
    if len(arr) != n:
        table.fail(name, f"must be a number or one per object ({n}), got {len(arr)} values")
    bad = np.flatnonzero((arr < rng[0]) | (arr > rng[1]))
    if bad.size:
        u = f" {unit}" if unit else ""
        table.fail(name, f"[{bad[0]}] must be in [{rng[0]:g}, {rng[1]:g}]{u}, got {float(arr[bad[0]])!r}")
    arr.setflags(write=False)
    return arr


# ---------------------------------------------------------------------------------------------
# Sun and Moon: [third_body], [srp] and the per-object cr, srp_area

MU_RANGE = (0.0, 1.0e21)
"""Accepted GM of the Sun and the Moon [m^3/s^2] (lower end open; ``ThirdBodyGravity``'s check)."""
_EPOCH_HINT = "the top-level epoch (UTC, e.g. epoch = 2026-03-20T12:00:00Z): the Sun's and the Moon's positions"


def third_body_section(table, epoch):
    """``ThirdBodyGravity`` of the ``[third_body]`` table (None when absent): bodies ("sun", "moon" or
    both, default both), ephemeris ("analytic", "astropy"), step [s], mu_sun, mu_moon [m^3/s^2],
    astropy_ephemeris (astropy's name, or a .bsp file relative to the scenario file). Needs the epoch."""
    if table is None:
        return None
    if epoch is None:
        table.fail("", f"needs {_EPOCH_HINT} are taken at it")
    kwargs = {"bodies": _bodies(table),
              "ephemeris": table.string("ephemeris", "analytic", choices=SOURCES),
              "step": table.number("step", DEFAULT_STEP, lo=STEP_RANGE[0], hi=STEP_RANGE[1], unit="s"),
              "mu_sun": table.number("mu_sun", GM_SUN, lo=MU_RANGE[0], hi=MU_RANGE[1], lo_open=True, unit="m^3/s^2"),
              "mu_moon": table.number("mu_moon", GM_MOON, lo=MU_RANGE[0], hi=MU_RANGE[1], lo_open=True,
                                      unit="m^3/s^2")}
    if kwargs["ephemeris"] == "astropy" and importlib.util.find_spec("astropy") is None:
        table.fail("ephemeris", "'astropy' needs the astropy package, which is not installed (pip install astropy); "
                                f"accepted without it: {['analytic']}")
    if table.has("astropy_ephemeris"):
        if kwargs["ephemeris"] != "astropy":
            table.fail("astropy_ephemeris", "applies to ephemeris = 'astropy' only")
        kwargs["astropy_ephemeris"] = _astropy_ephemeris(table)
    table.finish(allowed=("bodies", "ephemeris", "step", "mu_sun", "mu_moon", "astropy_ephemeris"))
    return _built(table, ThirdBodyGravity, kwargs, {k: k for k in kwargs})


def _bodies(table):
    """``bodies``: "sun", "moon" or an array of them (no repeats); default both."""
    what = f"a non-empty subset of {list(BODIES)} (a string or an array of strings, each once)"
    value = table.raw("bodies", list(BODIES), what)
    names = [value] if isinstance(value, str) else value
    if not isinstance(names, list) or not all(isinstance(b, str) for b in names):
        table.fail("bodies", f"must be {what}, got {value!r}", True)
    names = [b.lower() for b in names]
    if not names or any(b not in BODIES for b in names) or len(set(names)) != len(names):
        table.fail("bodies", f"must be {what}, got {value!r}")
    return tuple(names)


def _astropy_ephemeris(table):
    """astropy's ephemeris name ("builtin", "de440", ...), or an SPK kernel (.bsp) relative to the scenario."""
    text = table.string("astropy_ephemeris")
    if text.lower().endswith(".bsp") or os.sep in text or "/" in text:
        return table.path_to_file("astropy_ephemeris")
    return text


_SRP_DEFAULTS = {f.name: f.default for f in dataclasses.fields(SolarRadiationPressure)}
_SRP_KEYS = {"cannonball": ("cr", "area_over_mass"),
             "flat_plate": ("normal_body", "area", "specular", "diffuse", "offset_body")}
"""[srp] keys of each model, beside model and shadow (``SolarRadiationPressure`` fields, same names)."""


def srp_section(table, epoch):
    """``SolarRadiationPressure`` of the ``[srp]`` table (None when absent): model ("cannonball",
    "flat_plate"), shadow ("none", "cylindrical", "conical") and the model's keys (``_SRP_KEYS``). Needs
    the epoch."""
    if table is None:
        return None
    if epoch is None:
        table.fail("", f"needs {_EPOCH_HINT} (the Sun's direction and distance) are taken at it")
    model = table.string("model", _SRP_DEFAULTS["model"], choices=SRP_MODELS)
    kwargs = {"model": model, "shadow": table.string("shadow", _SRP_DEFAULTS["shadow"], choices=SHADOW_MODELS)}
    other = [k for m, keys in _SRP_KEYS.items() if m != model for k in keys if table.has(k)]
    if other:
        owner = next(m for m, keys in _SRP_KEYS.items() if other[0] in keys)
        table.fail(other[0], f"applies to model = {owner!r} only; model = {model!r} takes {list(_SRP_KEYS[model])}")
    if model == "cannonball":
        kwargs["cr"] = table.number("cr", _SRP_DEFAULTS["cr"], lo=CR_RANGE[0], hi=CR_RANGE[1])
        kwargs["area_over_mass"] = table.number("area_over_mass", _SRP_DEFAULTS["area_over_mass"], lo=0.0,
                                                lo_open=True, hi=100.0, unit="m^2/kg")
    else:
        kwargs["normal_body"] = tuple(table.array("normal_body", (3,), np.array(_SRP_DEFAULTS["normal_body"])).tolist())
        kwargs["area"] = table.number("area", _SRP_DEFAULTS["area"], lo=0.0, lo_open=True, hi=1e4, unit="m^2")
        for key in ("specular", "diffuse"):
            kwargs[key] = table.number(key, _SRP_DEFAULTS[key], lo=0.0, hi=1.0)
        kwargs["offset_body"] = tuple(table.array("offset_body", (3,), np.zeros(3), unit="m").tolist())
    table.finish(allowed=("model", "shadow") + _SRP_KEYS[model])
    return _built(table, SolarRadiationPressure, kwargs, {k: k for k in kwargs})


def srp_keys(table, n=None):
    """(cr, srp_area) of a ``[[bodies]]`` (``n`` None: numbers) or ``[[populations]]`` entry (``n`` objects:
    a number or ``n`` numbers each); None where absent (the model's defaults: ``Simulation.add``). Both need
    ``[srp]``; ``cr`` a cannonball model."""
    cr = _per_object(table, "cr", None, CR_RANGE, "", n)
    area = _per_object(table, "srp_area", None, (0.0, SRP_AREA_MAX), "m^2", n)
    srp = table.ctx.srp
    if srp is None:
        if cr is not None:
            table.fail("cr", "needs an [srp] table (model = \"cannonball\"): without one it would be ignored")
        if area is not None and np.any(np.asarray(area) > 0.0):
            table.fail("srp_area", "> 0 needs an [srp] table (model = \"cannonball\" or \"flat_plate\"): without "
                                   "one the radiation pressure would be missing")
    elif srp.model == "flat_plate" and cr is not None:
        table.fail("cr", "is the cannonball's coefficient: a flat plate reflects by [srp] specular and diffuse "
                         "(leave cr out, or use [srp] model = \"cannonball\")")
    return cr, area
