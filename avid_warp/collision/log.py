"""The collision log: one row per collision response (impulse or break-up), its fields and units.

``rel_speed`` has one meaning for every row: the speed at which the two contact points approach along
the contact normal just before the response, -(v_rel . n) [m/s] with v_rel the velocity of B's contact
point relative to A's (spin included) and n the unit normal from A to B; >= 0 for a collision. A
break-up is decided on the centre-of-mass speed |v_a - v_b| (the NASA model's impact speed), which
is not logged here but follows from the event log's parents.
"""

import numpy as np


# -- collision log -----------------------------------------------------------------------------------
COLLISION_FIELDS = {
    # name: (trailing shape, dtype, units, meaning)
    "time": ((), np.float64, "s", "time of contact since the epoch"),
    "id_a": ((), np.int64, "1", "object id (index) of the first body"),
    "id_b": ((), np.int64, "1", "object id (index) of the second body"),
    "point": ((3,), np.float64, "m", "contact point, simulation frame"),
    "normal": ((3,), np.float64, "1", "unit contact normal from a to b, simulation frame"),
    "impulse": ((), np.float64, "N s", "magnitude of the normal impulse"),
    "rel_speed": ((), np.float64, "m/s", "normal approach speed of the contact points, -(v_rel . normal) >= 0"),
    "energy_lost": ((), np.float64, "J", "kinetic energy dissipated (negative: a break-up added energy)"),
}
"""Fields of a collision response: ``CollisionLog`` rows, ``Recorder.log_collisions`` records and the
``/collisions`` datasets of a run file (defined here, where collisions are made; sinks import it)."""
LOG_FIELDS = COLLISION_FIELDS


class CollisionLog:
    """Collision responses appended by the event layer; ``to_numpy()`` feeds ``Recorder.log_collisions``."""

    def __init__(self):
        self._rows = {name: [] for name in LOG_FIELDS}

    def append(self, time, id_a, id_b, point, normal, impulse, rel_speed, energy_lost):
        """One collision: time [s], ids, point [m] and unit normal a -> b (simulation frame), normal
        impulse magnitude [N s], relative speed [m/s], kinetic energy lost [J] (>= 0)."""
        self.extend({"time": [time], "id_a": [id_a], "id_b": [id_b], "point": [point], "normal": [normal],
                     "impulse": [impulse], "rel_speed": [rel_speed], "energy_lost": [energy_lost]})

    def extend(self, records):
        """Append many: a dict of equal-length arrays with every key of ``LOG_FIELDS``."""
        if not isinstance(records, dict):
            raise TypeError(f"records must be a dict of arrays, got {type(records).__name__}")
        missing = sorted(set(LOG_FIELDS) - set(records))
        if missing:
            raise ValueError(f"records is missing the field(s) {missing}")
        values, size = {}, None
        for name, (trailing, dtype, _, _) in LOG_FIELDS.items():
            arr = np.asarray(records[name], dtype=dtype).reshape((-1,) + trailing)
            if size is not None and arr.shape[0] != size:
                raise ValueError(f"records[{name!r}] must have {size} rows, got {arr.shape[0]}")
            if arr.dtype == np.float64 and not np.all(np.isfinite(arr)):
                raise ValueError(f"records[{name!r}] must be finite")
            size = arr.shape[0]
            values[name] = arr
        if np.any(values["id_a"] == values["id_b"]):
            raise ValueError("records id_a and id_b must differ")
        for name, arr in values.items():
            self._rows[name].append(arr)

    def __len__(self):
        return int(sum(len(a) for a in self._rows["time"]))

    def to_numpy(self):
        """Dict of arrays: time (M,) [s], id_a, id_b (M,) int64, point (M, 3) [m], normal (M, 3), impulse
        (M,) [N s], rel_speed (M,) [m/s], energy_lost (M,) [J], in order of appending."""
        out = {}
        for name, (trailing, dtype, _, _) in LOG_FIELDS.items():
            parts = self._rows[name]
            out[name] = np.concatenate(parts) if parts else np.zeros((0,) + trailing, dtype=dtype)
        return out
