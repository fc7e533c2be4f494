"""Scenario sections of the space environment: ``[atmosphere]`` and the per-object drag keys (``cd``,
``drag_area``) of ``[[bodies]]`` and ``[[populations]]``.

Each parser builds the API's own model (``avid_warp.environment.ExponentialAtmosphere`` /
``MsisAtmosphere``) from a ``_Table`` (``avid_warp.scenario.schema``); an error of the model's own
checks becomes a ``ScenarioError`` at the key its message names. The keys are described in
``avid_warp.scenario``'s docstring.
"""

import datetime as _dt
import math

import numpy as np

from ..environment import ExponentialAtmosphere, MsisAtmosphere, read_space_weather
from ..environment.atmosphere import ALTITUDE_RANGE, AP_RANGE, F107_RANGE, MAX_DAYS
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
            table.fail(name, f"[{bad[0]}] must be {rng_text}, got {arr[bad[0]]!r}")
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
        table.fail(name, f"[{bad[0]}] must be in [{rng[0]:g}, {rng[1]:g}]{u}, got {arr[bad[0]]!r}")
    arr.setflags(write=False)
    return arr
