"""The recorder's file format: its name and version, the per-row datasets, and reading a file back.

See ``avid_warp.io.recorder`` for the layout and the crash guarantee: ``read_run`` returns only the rows
a file claims complete (``complete_rows``), which a killed run leaves whole.
"""

import json
import numbers
import os

import numpy as np

from .._deprecated import AliasDict
from ..geometry import FILE_GROUP as GEOMETRY_GROUP, read_file_arrays
from . import logs
from .output_files import require_h5py

FORMAT = "avid_warp.run"
FORMAT_VERSION = 2
"""2: ``quaternion`` -> ``q`` and ``omega_body`` -> ``omega`` (the one noun of each quantity, issue 12);
the old names stay in the file as HDF5 soft links for one release. ``read_run`` reads versions 1 and 2.
Groups added since within version 2 (a reader of version 2 ignores them; ``read_run`` gives them empty
for a file written before): /conjunctions, /events, /ends, /geometry and the lineage columns of /objects."""

VARIABLES = ("position", "velocity", "acceleration", "euler_321", "euler_rates", "angular_acceleration",
             "q", "omega", "active")
"""Datasets of one output row per object (the Trajectory variables, in its order)."""

RENAMED_VARIABLES = {"quaternion": "q", "omega_body": "omega"}
"""Version-1 dataset names -> version-2 names (soft links in a version-2 file, deprecated keys of a
``RunData`` and attributes of a ``Trajectory``)."""

# ---------------------------------------------------------------------------------------------
# reading


class RunData(AliasDict):
    """A recorded run: a dict of numpy arrays with the file's metadata in ``meta`` (attributes,
    ``scenario``, ``units`` per dataset, ``<group>_units`` per log group). Keys:

    t (T,) [s]; the ``VARIABLES`` (T, N, ...) in the output system's units (``meta["units"]``);
    per object (N,): name, id, shape_id, shape_params (N, 3) [m], mass [kg], first_row, and its lineage
    parent (-1: none), generation (0: given to the simulation), birth_event (event id, -1: none),
    birth_time [s] (NaN: unknown, a file written without lineage);
    the log groups, each a dict of equal-length columns (whole rows only, ``io/logs.py``):
    ``collisions`` (``COLLISION_FIELDS``: time [s], id_a, id_b, point [m], normal, impulse [N s],
    rel_speed [m/s], energy_lost [J]); ``conjunctions`` (``CONJUNCTION_FIELDS``: time of closest
    approach [s], miss [m], id_a, id_b, r_rtn [m] and v_rtn [m/s] of b relative to a in a's radial,
    transverse, normal axes, rel_speed [m/s], impact); ``events`` (time [s], kind (str), event (id),
    ids, removed, spawned (lists of int64 arrays), params (list of dicts, decoded from JSON)); ``ends``
    (id, time [s], reason (str)); ``geometry``: the real bodies (``GeometryTable.file_arrays``: meshes,
    surface points, each object's body; None in a file without them). The version-1 keys
    (``RENAMED_VARIABLES``) still read, with a deprecation warning."""

    ALIASES = RENAMED_VARIABLES

    @property
    def meta(self):
        return self["meta"]


def _decode(value):
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def open_run_file(path):
    """The recorder file ``path`` opened read-only (an ``h5py.File``); ValueError naming the path when
    it does not exist, is not an HDF5 file or is not a recorder file."""
    h5py = require_h5py()
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"recorder file does not exist: {path!r}")
    if not h5py.is_hdf5(path):
        raise ValueError(f"{path!r} is not an HDF5 file (expected an avid_warp recorder file)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:  # e.g. a truncated file, or one locked by a writer
        raise ValueError(f"{path!r} cannot be opened as an HDF5 file: {exc}") from exc
    if _decode(f.attrs.get("format", "")) != FORMAT:
        f.close()
        raise ValueError(f"{path!r} is not an avid_warp recorder file (format attribute missing)")
    return f


_NO_LINEAGE = {"parent": (-1, np.int64), "generation": (0, np.int32), "birth_event": (-1, np.int64),
               "birth_time": (np.nan, np.float64)}


def read_run(path, *, rows=None):
    """Read a recorder file into a ``RunData``: only its first ``complete_rows`` rows (the whole ones),
    or the first ``rows`` of them."""
    with open_run_file(path) as f:
        meta = {key: _decode(value) for key, value in f.attrs.items()}
        meta["versions"] = json.loads(meta.get("versions", "{}"))
        meta["scenario"] = _decode(f["scenario"][()])
        n_rows = int(meta["complete_rows"])
        if rows is not None:
            if isinstance(rows, bool) or not isinstance(rows, numbers.Integral) or not 0 <= rows <= n_rows:
                raise ValueError(f"rows must be an int in [0, {n_rows}] (the complete rows), got {rows!r}")
            n_rows = int(rows)
        out = RunData(t=f["t"][:n_rows])
        units = {"t": "s"}
        old_names = {new: old for old, new in RENAMED_VARIABLES.items()}
        for name in VARIABLES:
            ds = f[name] if name in f else f[old_names[name]]  # a version-1 file has the old names
            out[name] = ds[:n_rows]
            units[name] = _decode(ds.attrs["units"])
        meta.setdefault("system", meta.get("frame"))  # version 1 named the output system "frame"
        g = f["objects"]
        for name in g:
            out[name] = g[name].asstr()[:] if name == "name" else g[name][:]
            units[name] = _decode(g[name].attrs["units"])
        for name, (fill, dtype) in _NO_LINEAGE.items():  # a file written without lineage columns
            if name not in out:
                out[name] = np.full(out["id"].shape, fill, dtype=dtype)
        # the distinct bodies' meshes and surface points (GeometryTable.file_arrays), None in older files
        out["geometry"] = read_file_arrays(f[GEOMETRY_GROUP]) if GEOMETRY_GROUP in f else None
        for name in logs.GROUPS:
            out[name] = logs.read_group(f, name)
            meta[f"{name[:-1]}_units"] = logs.units(name)
        meta["units"] = units
        out["meta"] = meta
    return out



__all__ = ["FORMAT", "FORMAT_VERSION", "VARIABLES", "RENAMED_VARIABLES", "RunData", "open_run_file", "read_run"]
