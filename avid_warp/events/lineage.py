"""Fragment lineage: for every object id, its parent, generation, birth event and birth time.

Ids are registered in order (the population's own order: id k is the k-th object added), either as
roots (objects given to the simulation: no parent, generation 0, birth event -1) or as children of
an event (fragments, separated parts, spawned objects: parent id, generation = parent's + 1, the
event's id). Storage is one NumPy array per column that grows by doubling, so registering N objects
costs O(N) however they come.

    parent       int64    id of the parent object (-1: a root, or a spawn without a parent)
    generation   int32    0 for roots; parent's generation + 1 for children (a child without parent: 0)
    birth_event  int64    event id (``EventLayer`` sequence number) that made the object; -1 for roots
    birth_time   float64  [s] time since the epoch at which the object was added
"""

import math
import numbers

import numpy as np

COLUMNS = {
    # name: (dtype, units, meaning)
    "parent": (np.int64, "1", "id of the parent object (-1: none)"),
    "generation": (np.int32, "1", "0 for objects given to the simulation; parent's generation + 1 for fragments"),
    "birth_event": (np.int64, "1", "id of the event that made the object (-1: given to the simulation)"),
    "birth_time": (np.float64, "s", "time since the epoch at which the object was added"),
}
"""Columns of ``Lineage.arrays()`` (and of the lineage datasets in a run file's /objects)."""

_INITIAL = 16


def _count(value, field):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{field} must be an integer, got {value!r}")
    if value < 0:
        raise ValueError(f"{field} must be >= 0, got {value!r}")
    return int(value)


def _time(value, field="t"):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{field} must be a number [s], got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{field} must be finite [s], got {value!r}")
    return value


class Lineage:
    """Per-object lineage, registered in id order; ``arrays()`` gives the columns (module docstring)."""

    def __init__(self):
        self._n = 0
        self._cols = {name: np.empty(_INITIAL, dtype=dtype) for name, (dtype, _, _) in COLUMNS.items()}

    def __len__(self):
        return self._n

    def _reserve(self, n_new):
        need = self._n + n_new
        cap = self._cols["parent"].shape[0]
        if need <= cap:
            return
        while cap < need:
            cap *= 2
        for name, arr in self._cols.items():
            grown = np.empty(cap, dtype=arr.dtype)
            grown[: self._n] = arr[: self._n]
            self._cols[name] = grown

    def _check_first(self, first_id, n, what):
        first_id = _count(first_id, "first_id")
        n = _count(n, "n")
        if first_id != self._n:
            raise ValueError(f"{what}: first_id must be {self._n} (the next unregistered id: ids are registered "
                             f"in order, each once), got {first_id}")
        return first_id, n

    def _append(self, n, parent, generation, event, t):
        self._reserve(n)
        sl = slice(self._n, self._n + n)
        self._cols["parent"][sl] = parent
        self._cols["generation"][sl] = generation
        self._cols["birth_event"][sl] = event
        self._cols["birth_time"][sl] = t
        self._n += n

    def add_roots(self, first_id, n, t):
        """Register ids first_id .. first_id + n - 1 as objects given to the simulation at time t [s]."""
        first_id, n = self._check_first(first_id, n, "Lineage.add_roots")
        self._append(n, -1, 0, -1, _time(t))

    def add_children(self, first_id, n, *, parent, event, t):
        """Register ids first_id .. first_id + n - 1 as made by event ``event`` (its id, >= 0) at time t [s].

        parent: the parent object's id (an already registered id) or -1 (none), either one int for all
        n children or one per child (a collision break-up's fragments come from two parents).
        """
        first_id, n = self._check_first(first_id, n, "Lineage.add_children")
        event = _count(event, "event")
        t = _time(t)
        parents = np.asarray(parent)
        if parents.dtype == bool or not np.issubdtype(parents.dtype, np.integer):
            raise TypeError(f"parent must be an integer object id or -1 (or one per child), got {parent!r}")
        if parents.ndim == 0:
            parents = np.full(n, int(parents), dtype=np.int64)
        elif parents.shape != (n,):
            raise ValueError(f"parent must be one id or one per child ({n},), got shape {parents.shape}")
        parents = parents.astype(np.int64)
        bad = (parents < -1) | (parents >= self._n)
        if bad.any():
            raise ValueError(f"parent must be -1 or a registered object id in [0, {self._n}), got "
                             f"{int(parents[bad][0])}")
        gen = np.zeros(n, dtype=np.int32)
        has = parents >= 0
        gen[has] = self._cols["generation"][parents[has]] + 1
        self._append(n, parents, gen, event, t)

    def arrays(self, start=0, stop=None):
        """Copies of the columns over the registered ids (``start`` .. ``stop`` - 1; default all): parent
        (int64), generation (int32), birth_event (int64, -1 for roots), birth_time (float64) [s]."""
        stop = self._n if stop is None else _count(stop, "stop")
        start = _count(start, "start")
        if not start <= stop <= self._n:
            raise ValueError(f"start, stop must satisfy 0 <= start <= stop <= {self._n} (the registered ids), "
                             f"got {start}, {stop}")
        return {name: arr[start:stop].copy() for name, arr in self._cols.items()}

    def __repr__(self):
        return f"Lineage({self._n} objects)"


__all__ = ["Lineage", "COLUMNS"]
