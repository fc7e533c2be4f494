"""Which aerodynamic table each object flies with: the simulation's table registry, the population
columns of ``Simulation.add(..., aero=)``, table swaps during a run (``Simulation.set_aero``, the
"aero_change" event) and the device struct of a launch (kernels/aero.py ``AeroModel``).

An object has either an aerodynamic table (``Aero``: coefficients over Mach, alpha, beta, altitude,
Knudsen; force and moment, so it weathervanes in 6DOF) or the cannonball drag (Cd, area), never both:
giving a table sets its cannonball area to 0, removing it (``aero=None``) restores a cannonball only if
``drag_area`` is given.
"""

import numpy as np

from .environment.aero import Aero, aero_struct
from .validation import as_float_array

KEEP = object()
"""``set_aero``'s default for ``aero``: leave each object's table as it is."""


class AeroRows:
    """The tables of one simulation (each ``AeroTable`` packed once, by identity) and the device struct
    that carries them with the per-object table index, reference area, length and centre of pressure."""

    def __init__(self):
        self.tables = []
        self._packed = {}  # device alias -> (table count packed, AeroModel struct)

    @property
    def active(self):
        """True once some object was given a table (the equations of motion evaluate them)."""
        return bool(self.tables)

    def index(self, table):
        """Index of ``table`` in the registry, adding it (the device tables are repacked at the next launch)."""
        for k, t in enumerate(self.tables):
            if t is table:
                return k
        self.tables.append(table)
        return len(self.tables) - 1

    def columns(self, aero, n, *, atmosphere, drag_area):
        """Population columns (aero_table, aero_ref_area, aero_ref_length, aero_cop) for ``n`` new objects
        from ``aero``: None, one ``Aero`` for all, or a sequence of n (each an ``Aero`` or None).
        ``drag_area`` (n,): their cannonball areas, which must be 0 where a table is given."""
        if aero is None:  # no table on any row (most populations): no per-object list
            return self._defaults(n)
        items = self._per_object(aero, n, "aero")
        given = np.array([a is not None for a in items], dtype=bool)
        if given.any() and atmosphere is None:
            raise ValueError("aero needs an atmosphere: Simulation(..., atmosphere=ExponentialAtmosphere()) or "
                             "MsisAtmosphere(...)")
        both = given & (np.asarray(drag_area) > 0.0)
        if both.any():
            raise ValueError(f"row {int(np.argmax(both))}: give aero (a coefficient table) or drag_area (the "
                             "cannonball drag), not both")
        return self._columns_of(items)

    @staticmethod
    def _defaults(n):
        """The columns of n rows without a table."""
        return {"aero_table": np.full(n, -1, dtype=np.int32), "aero_ref_area": np.zeros(n),
                "aero_ref_length": np.ones(n), "aero_cop": np.zeros((n, 3))}

    def _columns_of(self, items):
        cols = self._defaults(len(items))
        table, area, length, cop = (cols[k] for k in ("aero_table", "aero_ref_area", "aero_ref_length", "aero_cop"))
        for k, a in enumerate(items):
            if a is not None:
                table[k] = self.index(a.table)
                area[k], length[k], cop[k] = a.ref_area, a.ref_length, a.cop_body
        return cols

    @staticmethod
    def _per_object(aero, n, key):
        if aero is None or isinstance(aero, Aero):
            return [aero] * n
        if isinstance(aero, (str, bytes)) or not hasattr(aero, "__iter__"):
            raise TypeError(f"{key} must be an avid_warp.environment.Aero, None or a sequence of them, got "
                            f"{type(aero).__name__}")
        items = list(aero)
        if len(items) != n:
            raise ValueError(f"{key} must be one Aero or {n} (one per object), got {len(items)}")
        for k, a in enumerate(items):
            if a is not None and not isinstance(a, Aero):
                raise TypeError(f"{key}[{k}] must be an avid_warp.environment.Aero or None, got {type(a).__name__}")
        return items

    def set(self, sim, ids, aero=KEEP, cd=None, drag_area=None, *, key="set_aero"):
        """Give objects ``ids`` a new table (``aero``: an ``Aero``, one per id, or None for none) and/or
        cannonball ``cd`` [-] in [0, 100], ``drag_area`` [m^2] in [0, 1e6]; effective from the next
        integration step (between runs, or from an event handler at the event's time)."""
        pop = sim.population
        ids = _checked_ids(ids, pop.obj_count, key)
        n = len(ids)
        items = None if aero is KEEP else self._per_object(aero, n, f"{key}.aero")
        checked = {}
        for name, value, hi in (("cd", cd, 100.0), ("drag_area", drag_area, 1.0e6)):
            if value is not None:
                arr = np.broadcast_to(as_float_array(value, f"{key}.{name}"), (n,))
                if not np.all((arr >= 0.0) & (arr <= hi)):
                    raise ValueError(f"{key}: {name} must be in [0, {hi:g}], got {value!r}")
                checked[name] = arr
        if items is not None:
            if any(a is not None for a in items) and sim.atmosphere is None:
                raise ValueError(f"{key}: aero needs an atmosphere (Simulation(..., atmosphere=...))")
            cols = self._columns_of(items)
            for name, values in cols.items():
                pop.update_rows("obj_" + name, ids, values)
            if "drag_area" not in checked:  # a table replaces the cannonball drag of its rows
                given = cols["aero_table"] >= 0
                area = pop.numpy("obj_drag_area")[list(ids)]
                checked["drag_area"] = np.where(given, 0.0, area)
        if checked.get("drag_area") is not None and np.any(checked["drag_area"] > 0.0) and sim.atmosphere is None:
            raise ValueError(f"{key}: drag_area > 0 needs an atmosphere")
        for name, values in checked.items():
            pop.update_rows("obj_" + name, ids, values)

    def device_struct(self, device, rows):
        """The ``AeroModel`` of a launch over ``rows`` (the population or gathered rows): the tables packed
        once per registry size and device, the per-object arrays those of ``rows`` (set every launch: the
        population reallocates when it grows)."""
        key = str(device)
        count, s = self._packed.get(key, (-1, None))
        if count != len(self.tables):
            s = aero_struct(self.tables, rows.obj_aero_table, rows.obj_aero_ref_area, rows.obj_aero_ref_length,
                            rows.obj_aero_cop, device=device)
            self._packed[key] = (len(self.tables), s)
        s.obj_table, s.obj_ref_area = rows.obj_aero_table, rows.obj_aero_ref_area
        s.obj_ref_length, s.obj_cop_body = rows.obj_aero_ref_length, rows.obj_aero_cop
        return s


def _checked_ids(ids, count, key):
    arr = np.atleast_1d(np.asarray(ids))
    if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{key}: ids must be a non-empty 1-D sequence of object indices, got {ids!r}")
    if np.any((arr < 0) | (arr >= count)):
        raise ValueError(f"{key}: ids must be object indices in [0, {count}), got {arr.tolist()}")
    return tuple(int(i) for i in arr)


_EMPTY = {}


def no_aero_struct(device):
    """An ``AeroModel`` with no table (aero off), one per device."""
    key = str(device)
    if key not in _EMPTY:
        _EMPTY[key] = aero_struct([], np.full(1, -1, dtype=np.int32), np.zeros(1), np.ones(1), np.zeros((1, 3)),
                                  device=device)
    return _EMPTY[key]
