"""What a run gives back: the per-output-time ``Trajectory`` and the ``StepOutcome`` of one
``Simulation.propagate_until`` call (``SimulationError``, a failure of the whole run, is in
avid_warp.stepping, a leaf that the collision screening imports too)."""

from dataclasses import dataclass, field

import numpy as np

from ._deprecated import warn_renamed
from .io.run_file import RENAMED_VARIABLES, VARIABLES

OUTCOME_KINDS = ("time_limit", "collision", "conjunction", "reentry", "event", "failure", "overflow")
"""What can end a ``Simulation.propagate_until`` call (``StepOutcome.kind``)."""


@dataclass
class StepOutcome:
    """What ended one ``Simulation.propagate_until`` call.

    kind:   one of ``OUTCOME_KINDS``: "time_limit" (the requested time was reached, nothing else
            happened), "collision" (impacts resolved), "conjunction" (close approaches recorded),
            "reentry" (objects went below the re-entry altitude and were removed at their crossing
            times), "event" (scheduled events were applied), "failure" (objects whose integration
            failed were deactivated), "overflow" (a device buffer filled: detail says which).
    t:      [s] when it happened (for re-entries and failures: the earliest object's own time; the
            other objects of the population are at ``sim.t``).
    ids:    the objects concerned (numpy int64; for collisions the pairs, flattened).
    detail: kind-specific data (per-object ``times`` and ``reasons``, event ids, ...). "collision": the
            collision-log columns (``Simulation.collision_log``) of the stretch's collisions;
            "conjunction": ``records`` (screening records) and ``rows`` (``Simulation.conjunction_rows``
            rows, RTN relative states) of the stretch's close approaches.
    """

    kind: str
    t: float
    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    detail: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in OUTCOME_KINDS:
            raise ValueError(f"StepOutcome.kind must be one of {OUTCOME_KINDS}, got {self.kind!r}")
        self.ids = np.asarray(self.ids, dtype=np.int64).reshape(-1)
        self.t = float(self.t)


class Trajectory:
    """Per-output-time ground truth, numpy arrays with a leading time axis.

    t: (T,) [s] since the epoch. For N objects, in the simulation frame (``frame``):
    position (T, N, 3) [m], velocity (T, N, 3) [m/s], acceleration (T, N, 3) [m/s^2],
    euler_321 (T, N, 3) (roll, pitch, yaw) [rad] of body -> frame, euler_rates (T, N, 3) [rad/s],
    angular_acceleration (T, N, 3) [rad/s^2] in body axes, q (T, N, 4) body -> frame
    (x, y, z, w), omega (T, N, 3) [rad/s] inertial rate in body axes, active (T, N) bool.
    The version-1 names ``quaternion`` and ``omega_body`` still read, with a deprecation warning.
    The first 18 variables (position .. angular_acceleration) are the ground truth of the issue's
    "18-variable state". ``propagator`` (N,) names the method each object used; ``steps`` (N,)
    counts accepted steps; ``backprop_error`` (N, 2) the worst |dr| [m], |dv| [m/s] of the
    back-propagation check (None when off) and ``backprop_ok`` (N,) whether it met the threshold.
    ``ends``: ``Simulation.ends`` at the end of the run (id, time, reason of every object that stopped:
    re-entries, integration failures, removals).
    """

    VARIABLES = VARIABLES  # the per-row datasets of a run file, in its order (one tuple: run_file.VARIABLES)

    def __init__(self, frame, names):
        self.frame = frame
        self.names = names
        self._rows = {name: [] for name in ("t",) + self.VARIABLES}
        self.propagator = None
        self.steps = None
        self.backprop_error = None
        self.backprop_ok = None
        self.ends = None

    def append(self, t, **values):
        self._rows["t"].append(t)
        for name in self.VARIABLES:
            self._rows[name].append(values[name])

    def __getattr__(self, name):
        rows = self.__dict__.get("_rows", {})
        if name in RENAMED_VARIABLES:
            warn_renamed(f"Trajectory.{name}", f"Trajectory.{RENAMED_VARIABLES[name]}")
            name = RENAMED_VARIABLES[name]
        if name not in rows:
            raise AttributeError(name)
        if name == "t":
            return np.asarray(rows[name])
        if not rows[name]:
            return np.empty((0,))
        return _stack_padded(rows[name])

    def __getitem__(self, name):
        return getattr(self, name)

    def __len__(self):
        return len(self._rows["t"])


def _stack_padded(rows):
    """Stack per-time arrays whose object count may grow (fragments): later objects are NaN (False for
    the active flag) at the times before they existed."""
    n = max(row.shape[0] for row in rows)
    if all(row.shape[0] == n for row in rows):
        return np.stack(rows)
    fill = False if rows[0].dtype == bool else np.nan
    out = np.full((len(rows), n) + rows[0].shape[1:], fill, dtype=rows[0].dtype)
    for k, row in enumerate(rows):
        out[k, : row.shape[0]] = row
    return out
