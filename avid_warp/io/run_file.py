"""The recorder's file format: its name and version, the per-row datasets, and reading a file back.

See ``avid_warp.io.recorder`` for the layout and the crash guarantee: ``read_run`` returns only the rows
a file claims complete (``complete_rows``), which a killed run leaves whole.
"""

import json
import numbers
import os

import numpy as np

from .._deprecated import AliasDict
from ..collision.screen import COLLISION_FIELDS
from .output_files import require_h5py

FORMAT = "avid_warp.run"
FORMAT_VERSION = 2
"""2: ``quaternion`` -> ``q`` and ``omega_body`` -> ``omega`` (the one noun of each quantity, issue 12);
the old names stay in the file as HDF5 soft links for one release. ``read_run`` reads versions 1 and 2."""

VARIABLES = ("position", "velocity", "acceleration", "euler_321", "euler_rates", "angular_acceleration",
             "q", "omega", "active")
"""Datasets of one output row per object (the Trajectory variables, in its order)."""

RENAMED_VARIABLES = {"quaternion": "q", "omega_body": "omega"}
"""Version-1 dataset names -> version-2 names (soft links in a version-2 file, deprecated keys of a
``RunData`` and attributes of a ``Trajectory``)."""

# ---------------------------------------------------------------------------------------------
# reading


class RunData(AliasDict):
    """A recorded run: a dict of numpy arrays (``t``, the ``VARIABLES``, ``name``, ``id``,
    ``shape_id``, ``shape_params``, ``mass``, ``first_row``, ``collisions`` (a dict)) with the file's
    metadata in ``meta`` (attributes, ``scenario``, ``units`` per dataset). The version-1 keys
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
        out["collisions"] = {name: f["collisions"][name][:] for name in COLLISION_FIELDS}
        meta["units"] = units
        meta["collision_units"] = {name: spec[2] for name, spec in COLLISION_FIELDS.items()}
        out["meta"] = meta
    return out



__all__ = ["FORMAT", "FORMAT_VERSION", "VARIABLES", "RENAMED_VARIABLES", "RunData", "open_run_file", "read_run"]
