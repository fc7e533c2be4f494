"""The log groups of a run file: what happened, one row per occurrence, appended whole.

    /collisions/{time, id_a, id_b, point, normal, impulse, rel_speed, energy_lost}   ``COLLISION_FIELDS``
    /conjunctions/{time, miss, id_a, id_b, r_rtn, v_rtn, rel_speed, impact}         ``CONJUNCTION_FIELDS``
    /events/{time, kind, event, ids, params, removed, spawned}                      ``EVENT_FIELDS``
    /ends/{id, time, reason}                                                         ``END_FIELDS``

Each group is a set of equal-length 1-D datasets (chunked, resizable) and a ``count`` attribute.
Appending M rows: every dataset is resized and written, the file flushed, then ``count`` raised and
the file flushed again, so a process killed at any point leaves whole rows below ``count`` (the
reader reads only those). ``ids``, ``removed`` and ``spawned`` are variable-length int64 rows, kept
in CSR form: the flat ids in ``<field>`` and each row's end offset in ``<field>_end`` (row k is
``<field>[end[k - 1]:end[k]]``), so M rows are two bulk writes (an HDF5 variable-length dataset
takes ~60 us per row: 20 s for a cascade's 1e5 re-entries). ``kind``, ``params`` (the event's
parameters as JSON) and ``reason`` are UTF-8 strings.
"""

import dataclasses
import json
import math

import numpy as np

from ..collision.conjunctions import CONJUNCTION_FIELDS
from ..collision.screen import COLLISION_FIELDS

STR, IDS = "str", "ids"  # dtype markers: a UTF-8 string; a variable-length int64 row

EVENT_FIELDS = {
    # name: (trailing shape, dtype, units, meaning)
    "time": ((), np.float64, "s", "time the event was applied, since the epoch"),
    "kind": ((), STR, "", "event kind (avid_warp.events.KINDS or a registered one)"),
    "event": ((), np.int64, "1", "event id (EventLayer sequence number; a fragment's birth_event)"),
    "ids": ((), IDS, "1", "ids of the objects it acted on"),
    "params": ((), STR, "", "the event's parameters as JSON (arrays as lists, objects as their fields)"),
    "removed": ((), IDS, "1", "ids of the objects it removed"),
    "spawned": ((), IDS, "1", "ids of the objects it added"),
}
"""Fields of the event log (``/events``): one row per applied event, in the order applied."""

END_FIELDS = {
    "id": ((), np.int64, "1", "object id"),
    "time": ((), np.float64, "s", "time the object stopped, since the epoch"),
    "reason": ((), STR, "", "why it stopped (re-entry, integration failure, removal, ...)"),
}
"""Fields of the object ends (``/ends``): objects that stopped during the simulation (``sim.ends``)."""

GROUPS = {"collisions": COLLISION_FIELDS, "conjunctions": CONJUNCTION_FIELDS, "events": EVENT_FIELDS,
          "ends": END_FIELDS}
"""Log groups of a run file and their fields."""

_CHUNK = 1024  # rows of one chunk of a log dataset


def _h5_dtype(dtype, h5py):
    return h5py.string_dtype() if dtype == STR else np.int64 if dtype == IDS else dtype


def create_group(f, h5py, name, **attrs):
    """Create the empty log group ``name`` of ``GROUPS`` in the open file ``f``."""
    g = f.create_group(name)
    g.attrs["count"] = 0
    for key, value in attrs.items():
        g.attrs[key] = value
    for field, (trailing, dtype, units, meaning) in GROUPS[name].items():
        ds = g.create_dataset(field, shape=(0,) + trailing, maxshape=(None,) + trailing,
                              dtype=_h5_dtype(dtype, h5py), chunks=(_CHUNK,) + trailing)
        ds.attrs["units"] = units
        ds.attrs["meaning"] = meaning
        if dtype == IDS:
            ds.attrs["meaning"] = meaning + f" (flat; row k is {field}[{field}_end[k - 1]:{field}_end[k]])"
            end = g.create_dataset(field + "_end", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(_CHUNK,))
            end.attrs["units"] = "1"
            end.attrs["meaning"] = f"end offset of each row's ids in {field}"
    return g


def checked_columns(records, name, what):
    """(columns, M): ``records`` (a dict of equal-length arrays, or a structured array with the fields)
    as the arrays of group ``name``; ValueError naming the field for a missing one, a wrong shape or a
    non-finite float."""
    fields = GROUPS[name]
    if isinstance(records, np.ndarray) and records.dtype.names:
        records = {key: records[key] for key in records.dtype.names}
    if not isinstance(records, dict):
        raise TypeError(f"records must be a dict of arrays, got {type(records).__name__}")
    missing = sorted(set(fields) - set(records))
    if missing:
        raise ValueError(f"records is missing the {what} field(s) {missing}")
    values, m = {}, None
    for field, (trailing, dtype, _, _) in fields.items():
        if dtype in (STR, IDS):
            arr = list(records[field])
            if dtype == IDS:
                arr = [np.asarray(x, dtype=np.int64).ravel() for x in arr]
            else:
                arr = [str(x) for x in arr]
            size = len(arr)
        else:
            arr = np.asarray(records[field], dtype=dtype)
            arr = arr.reshape((-1,) + trailing) if arr.ndim <= len(trailing) else arr
            if arr.shape[1:] != trailing:
                raise ValueError(f"records[{field!r}] must have shape ({m if m is not None else 'M'},"
                                 f"{''.join(f' {s},' for s in trailing)}), got {arr.shape}")
            if dtype is np.float64 and not np.all(np.isfinite(arr)):
                raise ValueError(f"records[{field!r}] must be finite")
            size = arr.shape[0]
        if m is not None and size != m:
            raise ValueError(f"records[{field!r}] must have {m} rows (as {next(iter(fields))!r}), got {size}")
        m = size
        values[field] = arr
    return values, m


def row_bytes(name, values, m):
    """Bytes the rows ``values`` (of ``checked_columns``) take in the file, with room for the heap."""
    total = 0
    for field, (trailing, dtype, _, _) in GROUPS[name].items():
        if dtype == STR:
            total += sum(len(s.encode("utf-8")) + 32 for s in values[field])
        elif dtype == IDS:
            total += sum(8 * x.size + 32 for x in values[field])
        else:
            total += m * int(np.prod(trailing, dtype=np.int64)) * np.dtype(dtype).itemsize
    return total + m * 16


def append(f, name, values, m):
    """Append ``m`` rows (``checked_columns``) to group ``name`` of the open file ``f``: every dataset
    written and flushed before ``count`` claims the rows (module docstring)."""
    if m == 0:
        return
    g = f[name]
    start = int(g.attrs["count"])
    for field, arr in values.items():
        ds = g[field]
        dtype = GROUPS[name][field][1]
        if dtype == IDS:  # CSR: the flat ids, then each row's end offset
            end = g[field + "_end"]
            base = int(end[start - 1]) if start else 0
            sizes = np.array([x.size for x in arr], dtype=np.int64)
            flat = np.concatenate(arr) if arr else np.zeros(0, dtype=np.int64)
            ds.resize(base + flat.size, axis=0)
            if flat.size:
                ds[base:] = flat
            end.resize(start + m, axis=0)
            end[start:] = base + np.cumsum(sizes)
            continue
        ds.resize(start + m, axis=0)
        if isinstance(arr, list):  # strings: one object array, one write
            obj = np.empty(m, dtype=object)
            obj[:] = arr
            arr = obj
        ds[start:] = arr
    f.flush()
    g.attrs["count"] = start + m
    f.flush()


def read_group(f, name):
    """The whole rows (``count``) of log group ``name`` as a dict of arrays (strings as str, variable-
    length rows as int64 arrays; the event parameters parsed from JSON); empty arrays for a file
    without the group (written before it existed)."""
    fields = GROUPS[name]
    if name not in f:
        return {field: ([] if dtype in (STR, IDS) else np.zeros((0,) + trailing, dtype=dtype))
                for field, (trailing, dtype, _, _) in fields.items()}
    g = f[name]
    count = int(g.attrs["count"]) if "count" in g.attrs else min(
        g[field if spec[1] != IDS else field + "_end"].shape[0] for field, spec in fields.items())
    out = {}
    for field, (_, dtype, _, _) in fields.items():
        ds = g[field]
        if dtype == STR:
            out[field] = list(ds.asstr()[:count])
        elif dtype == IDS:
            end = g[field + "_end"][:count]
            flat = ds[: int(end[-1])] if count else np.zeros(0, dtype=np.int64)
            out[field] = np.split(flat, end[:-1]) if count else []
        else:
            out[field] = ds[:count]
    if name == "events":
        out["params"] = [json.loads(text) for text in out["params"]]
    return out


def units(name):
    """Units of each field of log group ``name``."""
    return {field: spec[2] for field, spec in GROUPS[name].items()}


# -- the event log ------------------------------------------------------------------------------
def _jsonable(value):
    """``value`` in JSON types: arrays as (nested) lists, dataclasses (ChildPose, Impulse, Body, shapes)
    as {"type": name, field: value, ...}, non-finite floats as strings; anything else as its repr."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, str) or value is None:
        return value
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {"type": type(value).__name__}
        for fld in dataclasses.fields(value):
            if fld.repr:
                out[fld.name] = _jsonable(getattr(value, fld.name))
        return out
    return repr(value)


def params_json(params):
    """An event's parameters as JSON text (``_jsonable``)."""
    return json.dumps(_jsonable(dict(params)), sort_keys=True, allow_nan=False)


def event_rows(applied):
    """Columns of ``EVENT_FIELDS`` of applied events, a sequence of (Event, Outcome)."""
    return {"time": np.array([e.time for e, _ in applied], dtype=np.float64),
            "kind": [e.kind for e, _ in applied],
            "event": np.array([e.seq for e, _ in applied], dtype=np.int64),
            "ids": [np.asarray(e.ids, dtype=np.int64) for e, _ in applied],
            "params": [params_json(e.params) for e, _ in applied],
            "removed": [np.asarray(o.removed, dtype=np.int64).ravel() for _, o in applied],
            "spawned": [np.asarray(o.spawned, dtype=np.int64).ravel() for _, o in applied]}


def end_rows(ends, written):
    """Columns of ``END_FIELDS`` of the entries of ``sim.ends`` (a dict of arrays, in time order) whose id
    is not in the set ``written`` (an object ends once; a late-found end may sort before earlier ones)."""
    ids = np.asarray(ends["id"], dtype=np.int64)
    new = np.array([i not in written for i in ids.tolist()], dtype=bool) if ids.size else np.zeros(0, dtype=bool)
    return {"id": ids[new], "time": np.asarray(ends["time"], dtype=np.float64)[new],
            "reason": [str(x) for x, keep in zip(list(ends["reason"]), new) if keep]}


# -- per-object columns of /objects and /geometry ----------------------------------------------------
def geometry_bytes(sim, n):
    """Bytes the /geometry group may take for ``n`` objects (every distinct body's mesh and points, the
    per-object indices), for the space reservation."""
    table = getattr(sim, "geometry", None)
    if table is None:
        return 0
    total = 4 * n + 4096
    for body in table.bodies:
        shape = body.shape
        total += 128 + 24 * (len(getattr(shape, "vertices_body", ())) + len(getattr(shape, "faces", ())))
        total += 0 if body.surface_points is None else 24 * len(body.surface_points)
    return total


def lineage_columns(sim, start, stop):
    """Lineage columns of objects start .. stop - 1 (``sim.lineage``); a simulation without one: unknown
    (parent -1, generation 0, birth_event -1, birth_time NaN)."""
    lineage = getattr(sim, "lineage", None)
    if lineage is not None and len(lineage) >= stop:
        return lineage.arrays(start, stop)
    n = stop - start
    return {"parent": np.full(n, -1, dtype=np.int64), "generation": np.zeros(n, dtype=np.int32),
            "birth_event": np.full(n, -1, dtype=np.int64), "birth_time": np.full(n, np.nan)}


__all__ = ["GROUPS", "EVENT_FIELDS", "END_FIELDS", "create_group", "checked_columns", "append", "read_group",
           "units", "params_json", "event_rows", "end_rows", "geometry_bytes", "lineage_columns"]
