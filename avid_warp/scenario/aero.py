"""Scenario key ``aero`` of ``[[bodies]]`` and ``[[populations]]``: an object's aerodynamic coefficient table.

``aero = {table = "tables/rv.csv", ref_area = 0.5, ref_length = 1.8, cop_body = [-0.14, 0, 0]}`` reads a
CSV table (docs/aero.md; the path relative to the scenario file) with ``AeroTable.from_csv``;
``aero = {cd = 1.2, cl = 0.1, ref_area = 0.5}`` gives constant coefficients (``AeroCoefficients``). Both
become an ``avid_warp.environment.Aero`` for ``Simulation.add(..., aero=)`` / ``add_many(aero=)``. One
``AeroTable`` object serves every entry naming the same file (or the same constants): the simulation packs
its tables by identity. A missing or malformed file is a ``ScenarioError`` naming the scenario file, the
dotted key and, through ``AeroTable.from_csv``'s message, the table file, its line and the accepted range.
"""

import os

import numpy as np

from ..environment import Aero, AeroCoefficients, AeroTable
from ..environment.aero import COEFFICIENT_RANGE, COP_RANGE, REF_AREA_RANGE, REF_LENGTH_RANGE

AERO_CONSTANTS = {"cd": "CD", "cl": "CL", "cy": "CY", "cl_roll": "Cl", "cm": "Cm", "cn": "Cn"}
"""Inline constant coefficients of ``aero`` (``AeroCoefficients`` keywords) -> the table's column names."""
AERO_KEYS = ("table", *AERO_CONSTANTS, "ref_area", "ref_length", "cop_body")
"""Keys of an ``aero`` table."""


def aero_key(table, drag_area):
    """The ``Aero`` of the entry ``table``'s ``aero`` key (None when absent). ``drag_area``: the entry's
    cannonball area (a number or one per object), which must be 0 with a table; needs ``[atmosphere]``."""
    if not table.has("aero"):
        table.used.add("aero")
        return None
    sub = table.table("aero")
    if table.ctx.atmosphere is None:
        table.fail("aero", "needs an [atmosphere] table (model = \"exponential\" or \"msis\"): the coefficients "
                           "act through the air density")
    area = np.asarray(drag_area, dtype=np.float64)
    if np.any(area > 0.0):
        table.fail("aero", f"give aero (a coefficient table) or drag_area > 0 (the cannonball drag), not both: "
                           f"{table.key('drag_area')} = {area.tolist()!r}; leave drag_area out (0) with aero")
    coefficients = _coefficients(sub)
    ref_area = sub.number("ref_area", lo=0.0, lo_open=True, hi=REF_AREA_RANGE[1], unit="m^2")
    ref_length = sub.number("ref_length", 1.0, lo=0.0, lo_open=True, hi=REF_LENGTH_RANGE[1], unit="m")
    cop = sub.array("cop_body", (3,), np.zeros(3), unit="m")
    if np.any(np.abs(cop) > COP_RANGE):
        sub.fail("cop_body", f"must be 3 numbers [m] each in [{-COP_RANGE:g}, {COP_RANGE:g}], got {cop.tolist()}")
    sub.finish(allowed=AERO_KEYS)
    try:
        return Aero(coefficients, ref_area, ref_length=ref_length, cop_body=cop)
    except (ValueError, TypeError) as exc:  # the checks above are the API's: not expected
        sub.fail("", str(exc), isinstance(exc, TypeError))


def _coefficients(sub):
    """The ``AeroTable`` of ``table = "file.csv"`` or of the constants cd, cl, ... (one object per distinct one)."""
    constants = [k for k in AERO_CONSTANTS if sub.has(k)]
    if sub.has("table") and constants:
        sub.fail(constants[0], "give either table = \"file.csv\" or constant coefficients "
                               f"({', '.join(AERO_CONSTANTS)}), not both")
    cache = sub.ctx.aero_tables
    if sub.has("table"):
        path = os.path.realpath(sub.path_to_file("table"))
        if path not in cache:
            try:
                cache[path] = AeroTable.from_csv(path)
            except (OSError, ValueError) as exc:
                sub.fail("table", f"malformed coefficient table: {exc} (the format: docs/aero.md)")
        return cache[path]
    if not constants:
        sub.fail("table", "is required: a CSV coefficient table (relative to the scenario file), or constant "
                          f"coefficients {', '.join(AERO_CONSTANTS)} [-] each in [{COEFFICIENT_RANGE[0]:g}, "
                          f"{COEFFICIENT_RANGE[1]:g}]")
    values = {k: sub.number(k, 0.0, lo=COEFFICIENT_RANGE[0], hi=COEFFICIENT_RANGE[1]) for k in AERO_CONSTANTS}
    key = ("constants",) + tuple(values.values())
    if key not in cache:
        label = ", ".join(f"{AERO_CONSTANTS[k]}={v:g}" for k, v in values.items() if v != 0.0)
        cache[key] = AeroCoefficients(**values, name=f"constant({label or 'zero'})")
    return cache[key]
