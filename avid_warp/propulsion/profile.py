"""Thrust profiles: thrust [N] (or acceleration [m/s^2]) versus time from a burn's start, with the
mass flow, read from CSV files whose header states the units.

Between nodes the thrust and the mass flow are linear (the integrators land a step on every node, so
the kinks cost no accuracy); before the first node (t = 0) and after the last the burn is off.
"""

import numpy as np

from ..io.unit_csv import COLUMN as _COLUMN, numbers, read_rows

G0 = 9.80665
"""Standard gravity [m/s^2] of the specific impulse (Isp [s] * G0 = effective exhaust speed [m/s])."""

ISP_RANGE = (1.0, 1.0e5)
"""Accepted specific impulse [s] (cold gas ~50 s .. ion engines ~10,000 s)."""

_UNITS = {
    "time": {"s": 1.0, "min": 60.0},
    "thrust": {"N": 1.0, "kN": 1.0e3},
    "acceleration": {"m/s^2": 1.0, "g": G0},
    "mass_flow": {"kg/s": 1.0, "g/s": 1.0e-3},
}
_MAX_VALUE = {"thrust": 1.0e9, "acceleration": 1.0e4, "mass_flow": 1.0e5}
"""Largest accepted values [N], [m/s^2], [kg/s] (a typo guard: a Saturn V first stage is 3.5e7 N)."""


def _units_text(column):
    return ", ".join(f"[{u}]" for u in _UNITS[column])


class ThrustProfile:
    """Thrust or acceleration versus time since the burn start.

    time:         node times [s], strictly increasing, the first 0 (the burn starts there), >= 2 nodes.
    thrust:       thrust [N] >= 0 at each node, or
    acceleration: thrust acceleration [m/s^2] >= 0 at each node (the mass then follows the rocket
                  equation with the burn's Isp).
    mass_flow:    optional propellant flow [kg/s] >= 0 at each node (thrust profiles only); without it
                  the burn's specific impulse gives it (T / (g0 Isp)).
    """

    def __init__(self, time, thrust=None, acceleration=None, mass_flow=None, *, name="profile", source=""):
        self.name, self.source = str(name), str(source)
        t = _nodes(time, f"{self.name}: time [s]")
        if (thrust is None) == (acceleration is None):
            raise ValueError(f"{self.name}: give thrust [N] or acceleration [m/s^2] (exactly one)")
        self.kind = "thrust" if thrust is not None else "acceleration"
        self.time = t
        self.value = _values(thrust if thrust is not None else acceleration, len(t), f"{self.name}: {self.kind}",
                             _MAX_VALUE[self.kind])
        if mass_flow is not None and self.kind != "thrust":
            raise ValueError(f"{self.name}: mass_flow applies to thrust profiles (an acceleration profile takes "
                             "the burn's isp)")
        self.mass_flow = None if mass_flow is None else _values(mass_flow, len(t), f"{self.name}: mass_flow [kg/s]",
                                                                _MAX_VALUE["mass_flow"])

    @property
    def duration(self):
        """Burn length [s] (the last node's time)."""
        return float(self.time[-1])

    def rate(self, isp):
        """Per node: mass flow [kg/s] (thrust profiles) or a / (g0 Isp) [1/s] (acceleration profiles)."""
        if self.mass_flow is not None:
            return self.mass_flow
        return self.value / (G0 * isp)

    def cumulative(self, isp):
        """Per node: the exact integral of the linear rate from the start (propellant [kg], or ln(m0/m))."""
        r = self.rate(isp)
        return np.concatenate([[0.0], np.cumsum(0.5 * np.diff(self.time) * (r[1:] + r[:-1]))])

    def impulse(self):
        """Total impulse [N s] of a thrust profile, or delta-v [m/s] of an acceleration profile."""
        return float(np.sum(0.5 * np.diff(self.time) * (self.value[1:] + self.value[:-1])))

    @classmethod
    def from_csv(cls, path, *, name=None):
        """Read ``time [s|min], thrust [N|kN]`` (or ``acceleration [m/s^2|g]``) and optionally
        ``mass_flow [kg/s|g/s]`` columns; ``#`` lines are comments (kept as ``source``). Errors name the
        file, the line and the column with the accepted range."""
        columns, rows, comments = _read_rows(path)
        data = {col: np.array([r[k] for _, r in rows]) * factor for col, (k, factor) in columns.items()}
        try:
            return cls(data["time"], thrust=data.get("thrust"), acceleration=data.get("acceleration"),
                       mass_flow=data.get("mass_flow"), name=name or str(path), source="\n".join(comments))
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None

    def __repr__(self):
        return f"ThrustProfile({self.name!r}, {self.kind}, {len(self.time)} nodes over {self.duration:g} s)"


def _nodes(time, field):
    try:
        t = np.asarray(time, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{field} must be numbers, got {time!r}") from None
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"{field} must be a 1-D sequence of at least 2 node times, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{field} must be finite")
    if t[0] != 0.0:
        raise ValueError(f"{field} must start at 0 (the burn's start), got {t[0]!r}")
    bad = np.nonzero(np.diff(t) <= 0.0)[0]
    if bad.size:
        raise ValueError(f"{field} must be strictly increasing: node {bad[0] + 1} ({t[bad[0] + 1]!r} s) does not "
                         f"follow node {bad[0]} ({t[bad[0]]!r} s)")
    return t


def _values(values, n, field, hi):
    try:
        x = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{field} must be numbers, got {values!r}") from None
    if x.shape != (n,):
        raise ValueError(f"{field} must have one value per node ({n}), got shape {x.shape}")
    bad = ~((x >= 0.0) & (x <= hi))
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ValueError(f"{field} must be in [0, {hi:g}], got {float(x[k])!r} at node {k}")
    return x


def _read_rows(path):
    header, header_line, rows, comments = read_rows(path, "time [s], thrust [N], mass_flow [kg/s]")
    columns = {}
    for k, cell in enumerate(header):
        m = _COLUMN.match(cell)
        col = m.group(1).lower() if m else None
        if col not in _UNITS:
            raise ValueError(f"{path}:{header_line}: column {k + 1} {cell.strip()!r} must be one of time "
                             f"({_units_text('time')}), thrust ({_units_text('thrust')}), acceleration "
                             f"({_units_text('acceleration')}), mass_flow ({_units_text('mass_flow')})")
        if m.group(2) not in _UNITS[col]:
            raise ValueError(f"{path}:{header_line}: column {k + 1} '{col}' needs its unit in brackets, one of "
                             f"{_units_text(col)}; got {cell.strip()!r}")
        if col in columns:
            raise ValueError(f"{path}:{header_line}: column '{col}' appears more than once")
        columns[col] = (k, _UNITS[col][m.group(2)])
    if "time" not in columns or ("thrust" in columns) == ("acceleration" in columns):
        raise ValueError(f"{path}:{header_line}: the columns must be time and thrust (or acceleration), "
                         f"optionally mass_flow; got {', '.join(c.strip() for c in header)}")
    data = numbers(path, header, header_line, rows)
    parsed = [(line, values.tolist()) for (line, _), values in zip(rows, data)]
    times = [values[columns["time"][0]] for _, values in parsed]
    for (line, _), a, b in zip(parsed[1:], times[:-1], times[1:]):
        if b <= a:
            raise ValueError(f"{path}:{line}: time must be strictly increasing ({b:g} after {a:g})")
    return columns, parsed, comments
