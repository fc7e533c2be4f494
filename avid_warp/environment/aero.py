"""Aerodynamic coefficient tables on the host: ``AeroTable`` (a full regular grid over any subset of
Mach, angle of attack, sideslip, altitude and Knudsen number, read from CSV), ``AeroCoefficients``
(constant coefficients: a one-node table) and ``Aero`` (one body's table, reference area and length,
centre-of-pressure offset). ``aero_struct`` packs tables and per-object arrays into the device struct
``kernels.aero.AeroModel``.

Coefficients are in wind axes (D along -V, L perpendicular to V in the body x-z plane, Y completing
the triad) and the moments in body axes; docs/aero.md states the conventions, the CSV format and the
interpolation (multilinear, clamped at each axis' ends). ``AeroTable.evaluate`` is the NumPy twin of
the device interpolation.
"""

import math

import numpy as np

from ..io.unit_csv import COLUMN as _COLUMN, numbers, read_rows

AERO_AXES = ("mach", "alpha", "beta", "altitude", "knudsen")
"""Axes of a table, in the device's storage order (mach varies slowest)."""
AERO_COEFFICIENTS = ("CD", "CL", "CY", "Cl", "Cm", "Cn")
"""Coefficient columns: drag, lift, side force (wind axes), roll, pitch, yaw moment (body axes)."""
AXIS_UNITS = {
    "mach": {"-": 1.0},
    "alpha": {"deg": math.pi / 180.0, "rad": 1.0},
    "beta": {"deg": math.pi / 180.0, "rad": 1.0},
    "altitude": {"m": 1.0, "km": 1.0e3},
    "knudsen": {"-": 1.0},
}
"""Accepted units of each axis column and their factor to SI (rad, m)."""
AXIS_RANGES = {
    "mach": (0.0, 100.0),
    "alpha": (-math.pi, math.pi),
    "beta": (-0.5 * math.pi, 0.5 * math.pi),
    "altitude": (-1.0e4, 2.0e6),
    "knudsen": (1.0e-12, 1.0e12),
}
"""Accepted node values per axis, SI (alpha, beta [rad], altitude [m]; Mach and Knudsen [-])."""
COEFFICIENT_RANGE = (-1.0e3, 1.0e3)
"""Accepted coefficient values [-]."""
REF_AREA_RANGE = (0.0, 1.0e6)
"""Accepted reference area [m^2] (lower end open)."""
REF_LENGTH_RANGE = (0.0, 1.0e4)
"""Accepted reference length [m] (lower end open)."""
COP_RANGE = 1.0e4
"""Largest centre-of-pressure offset component [m]."""
AXIS_MAX_NODES = 100000
"""Most nodes on one axis."""



def _range_text(name):
    lo, hi = AXIS_RANGES[name]
    if name in ("alpha", "beta"):
        return f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg"
    return f"[{lo:g}, {hi:g}]" + (" m" if name == "altitude" else "")


class AeroTable:
    """Aerodynamic coefficients on a full regular grid (not necessarily uniform).

    axes:         {axis name: strictly increasing nodes, SI} for any subset of ``AERO_AXES``: "mach"
                  [-] in [0, 100], "alpha" (angle of attack) [rad] in [-pi, pi], "beta" (sideslip)
                  [rad] in [-pi/2, pi/2], "altitude" (geodetic) [m] in [-10, 2000] km, "knudsen"
                  (mean free path / ref_length) [-] in [1e-12, 1e12], interpolated in log10 Kn. An
                  axis of one node is dropped (the table is constant along it); no axes: constant.
    coefficients: {name: array of shape (len(nodes) for each axis, in the order of ``axes``)} for any
                  non-empty subset of ``AERO_COEFFICIENTS``; absent ones are 0. Values in [-1e3, 1e3].
    name, source: labels (file path, provenance) for messages and docs.
    Outside an axis' nodes the value of the end node holds (clamped, the usual rule for aero tables).
    """

    def __init__(self, axes, coefficients, *, name="table", source=""):
        self.name, self.source = str(name), str(source)
        if not isinstance(axes, dict) or not isinstance(coefficients, dict):
            raise TypeError(f"AeroTable {self.name}: axes and coefficients must be dicts, got "
                            f"{type(axes).__name__}, {type(coefficients).__name__}")
        order = list(axes)
        for a in order:
            if a not in AERO_AXES:
                raise ValueError(f"AeroTable {self.name}: unknown axis {a!r}; accepted: {', '.join(AERO_AXES)}")
        nodes = {a: self._nodes(a, axes[a]) for a in order}
        shape = tuple(len(nodes[a]) for a in order)
        if not coefficients:
            raise ValueError(f"AeroTable {self.name}: no coefficients; give some of {', '.join(AERO_COEFFICIENTS)}")
        values = np.zeros(shape + (len(AERO_COEFFICIENTS),))
        for c, v in coefficients.items():
            if c not in AERO_COEFFICIENTS:
                raise ValueError(f"AeroTable {self.name}: unknown coefficient {c!r}; accepted (case matters: "
                                 f"CL lift, Cl roll): {', '.join(AERO_COEFFICIENTS)}")
            v = np.asarray(v, dtype=np.float64)
            if v.shape != shape:
                raise ValueError(f"AeroTable {self.name}: coefficient {c} has shape {v.shape}, the axes "
                                 f"({', '.join(order) or 'none'}) need {shape}")
            bad = ~np.isfinite(v) | (v < COEFFICIENT_RANGE[0]) | (v > COEFFICIENT_RANGE[1])
            if np.any(bad):
                at = tuple(int(i) for i in np.argwhere(bad)[0])
                raise ValueError(f"AeroTable {self.name}: coefficient {c} must be finite in [{COEFFICIENT_RANGE[0]:g}, "
                                 f"{COEFFICIENT_RANGE[1]:g}], got {float(v[at])!r} at node {at}")
            values[..., AERO_COEFFICIENTS.index(c)] = v
        # canonical storage: the AERO_AXES order, axes of one node dropped
        canonical = [a for a in AERO_AXES if a in nodes]
        values = np.moveaxis(values, [order.index(a) for a in canonical], list(range(len(canonical))))
        keep = [a for a in canonical if len(nodes[a]) > 1]
        values = values.reshape(tuple(len(nodes[a]) for a in keep) + (6,))
        self.axes = {a: nodes[a] for a in keep}
        self.values = np.ascontiguousarray(values)
        self.coefficient_names = tuple(c for c in AERO_COEFFICIENTS if c in coefficients)

    def _nodes(self, axis, x):
        x = np.atleast_1d(np.asarray(x, dtype=np.float64))
        lo, hi = AXIS_RANGES[axis]
        if x.ndim != 1 or not 1 <= len(x) <= AXIS_MAX_NODES:
            raise ValueError(f"AeroTable {self.name}: axis {axis} must be 1 to {AXIS_MAX_NODES} nodes, got shape {x.shape}")
        for k, v in enumerate(x):
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"AeroTable {self.name}: axis {axis} node {k} must be finite in {_range_text(axis)} "
                                 f"(SI in the constructor), got {float(v)!r}")
            if k and v <= x[k - 1]:
                raise ValueError(f"AeroTable {self.name}: axis {axis} nodes must be strictly increasing (no "
                                 f"duplicates); node {k} = {float(v)!r} after {float(x[k - 1])!r}")
        return x.copy()

    @classmethod
    def from_csv(cls, path, *, name=None):
        """Table from a CSV file (docs/aero.md): ``#`` lines are comments (source, assumptions, kept as
        ``source``); the first other line is the header naming each column with its unit, axes first
        or in any order, e.g. ``mach [-], alpha [deg], CD [-], CL [-], Cm [-]``; then one row per grid
        node, every node of the full grid exactly once, in any order. Errors name file, line and column."""
        return _read_csv(cls, str(path), name)

    @property
    def shape(self):
        """Nodes per used axis, in ``AERO_AXES`` order."""
        return self.values.shape[:-1]

    def coefficient(self, name):
        """Node values of one coefficient, shape ``self.shape``."""
        return self.values[..., AERO_COEFFICIENTS.index(name)]

    def evaluate(self, **state):
        """Coefficients (N, 6) in ``AERO_COEFFICIENTS`` order at points given by keyword per used axis
        (mach=, alpha= [rad], beta= [rad], altitude= [m], knudsen=), arrays broadcast together: the
        multilinear interpolation of the device, clamped at each axis' ends (knudsen in log10)."""
        for a in state:
            if a not in AERO_AXES:
                raise ValueError(f"AeroTable.evaluate: unknown axis {a!r}; accepted: {', '.join(AERO_AXES)}")
        missing = [a for a in self.axes if a not in state]
        if missing:
            raise ValueError(f"AeroTable {self.name}.evaluate needs {', '.join(missing)}")
        given = [np.asarray(v, dtype=np.float64) for v in state.values()]
        n = np.broadcast(*given, np.zeros(())).size if given else 1
        cols = [np.broadcast_to(np.asarray(state[a], dtype=np.float64), np.broadcast(*given).shape) for a in self.axes]
        if not cols:
            return np.repeat(self.values.reshape(1, 6), n, axis=0)
        out = np.zeros((n, 6))
        cells = []
        for a, x in zip(self.axes, cols):
            nodes = np.log10(self.axes[a]) if a == "knudsen" else self.axes[a]
            x = np.log10(x.reshape(-1)) if a == "knudsen" else x.reshape(-1)
            i = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
            f = np.clip((x - nodes[i]) / (nodes[i + 1] - nodes[i]), 0.0, 1.0)
            cells.append((i, f))
        for corner in range(1 << len(cells)):
            w = np.ones(n)
            index = []
            for k, (i, f) in enumerate(cells):
                bit = (corner >> k) & 1
                w = w * (f if bit else 1.0 - f)
                index.append(i + bit)
            out += w[:, None] * self.values[tuple(index)]
        return out

    def __repr__(self):
        axes = ", ".join(f"{a}[{len(v)}]" for a, v in self.axes.items()) or "constant"
        return f"AeroTable({self.name!r}, {axes}, {', '.join(self.coefficient_names)})"


class AeroCoefficients(AeroTable):
    """Constant coefficients (a table of one node): ``cd``, ``cl``, ``cy`` (wind axes) and ``cl_roll``,
    ``cm``, ``cn`` (body axes) [-], each finite in [-1e3, 1e3]."""

    def __init__(self, cd=0.0, cl=0.0, cy=0.0, cl_roll=0.0, cm=0.0, cn=0.0, *, name="constant"):
        given = dict(zip(AERO_COEFFICIENTS, (cd, cl, cy, cl_roll, cm, cn)))
        for c, v in given.items():
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"AeroCoefficients.{c} must be a number, got {type(v).__name__}")
        super().__init__({}, {c: np.float64(v) for c, v in given.items()}, name=name)


class Aero:
    """Aerodynamics of one body (``Simulation.add(..., aero=Aero(...))``).

    table:      an ``AeroTable`` (or ``AeroCoefficients``), or a CSV path read with ``AeroTable.from_csv``.
    ref_area:   reference area S [m^2] in (0, 1e6]; force = q S C, q = rho |V|^2 / 2.
    ref_length: reference length L [m] in (0, 1e4] (moments q S L C_m; Knudsen number lambda / L).
    cop_body:   centre-of-pressure offset from the centre of mass, body axes [m] (each component within
                +-1e4 m): the force also exerts cop_body x F. (0, 0, 0) with zero moment coefficients:
                no aerodynamic torque.
    """

    __slots__ = ("table", "ref_area", "ref_length", "cop_body")

    def __init__(self, table, ref_area, ref_length=1.0, cop_body=(0.0, 0.0, 0.0)):
        if isinstance(table, str) or hasattr(table, "__fspath__"):
            table = AeroTable.from_csv(table)
        if not isinstance(table, AeroTable):
            raise TypeError(f"Aero.table must be an AeroTable, AeroCoefficients or CSV path, got {type(table).__name__}")
        self.table = table
        self.ref_area = _positive(ref_area, "Aero.ref_area [m^2]", REF_AREA_RANGE[1])
        self.ref_length = _positive(ref_length, "Aero.ref_length [m]", REF_LENGTH_RANGE[1])
        self.cop_body = _cop(cop_body, "Aero.cop_body [m]")

    def __repr__(self):
        return (f"Aero({self.table!r}, ref_area={self.ref_area:g}, ref_length={self.ref_length:g}, "
                f"cop_body={tuple(self.cop_body.tolist())})")


def _positive(value, name, hi):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(x) and 0.0 < x <= hi):
        raise ValueError(f"{name} must be in (0, {hi:g}], got {value!r}")
    return x


def _cop(value, name):
    try:
        c = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be 3 numbers, got {value!r}") from None
    if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(np.abs(c) > COP_RANGE):
        raise ValueError(f"{name} must be 3 finite numbers within +-{COP_RANGE:g} m, got {value!r}")
    return c


def _read_csv(cls, path, name):
    header, header_line, rows, comments = read_rows(path, "mach [-], alpha [deg], CD [-]")
    axes, coefs = [], []  # (column index, name, factor)
    for k, cell in enumerate(header):
        m = _COLUMN.match(cell)
        if not m:
            raise ValueError(f"{path}:{header_line}: column {k + 1} {cell.strip()!r} must read 'name [unit]'")
        col, unit = m.group(1), m.group(2)
        if col.lower() in AERO_AXES:
            col = col.lower()
            units = AXIS_UNITS[col]
            if unit is None or unit not in units:
                raise ValueError(f"{path}:{header_line}: column {k + 1} '{col}' needs its unit in brackets, one of "
                                 f"{', '.join('[' + u + ']' for u in units)}; got {cell.strip()!r}")
            axes.append((k, col, units[unit]))
        elif col in AERO_COEFFICIENTS:
            if unit not in (None, "-", ""):
                raise ValueError(f"{path}:{header_line}: column {k + 1} '{col}' is dimensionless: [-], got [{unit}]")
            coefs.append((k, col, 1.0))
        else:
            raise ValueError(f"{path}:{header_line}: column {k + 1} {col!r} is neither an axis ({', '.join(AERO_AXES)}) "
                             f"nor a coefficient ({', '.join(AERO_COEFFICIENTS)}; case matters: CL lift, Cl roll)")
    seen = [c for _, c, _ in axes + coefs]
    dup = sorted({c for c in seen if seen.count(c) > 1})
    if dup:
        raise ValueError(f"{path}:{header_line}: column(s) {', '.join(dup)} appear more than once")
    if not coefs:
        raise ValueError(f"{path}:{header_line}: no coefficient column; give some of {', '.join(AERO_COEFFICIENTS)}")
    data = numbers(path, header, header_line, rows)
    for k, col, factor in axes:
        lo, hi = AXIS_RANGES[col]
        for r, (line, _) in enumerate(rows):
            v = data[r, k] * factor
            if not lo - 1e-12 * abs(lo) <= v <= hi + 1e-12 * abs(hi):  # the tolerance: 180 deg in rad
                raise ValueError(f"{path}:{line}: column {k + 1} '{header[k].strip()}' must be in {_range_text(col)}, "
                                 f"got {rows[r][1][k].strip()!r}")
    for k, col, _ in coefs:
        for r, (line, _) in enumerate(rows):
            if not COEFFICIENT_RANGE[0] <= data[r, k] <= COEFFICIENT_RANGE[1]:
                raise ValueError(f"{path}:{line}: column {k + 1} '{col}' must be in [{COEFFICIENT_RANGE[0]:g}, "
                                 f"{COEFFICIENT_RANGE[1]:g}], got {rows[r][1][k].strip()!r}")
    nodes = [np.unique(data[:, k]) for k, _, _ in axes]
    shape = tuple(len(n) for n in nodes)
    index = tuple(np.searchsorted(n, data[:, k]) for n, (k, _, _) in zip(nodes, axes))
    flat = np.ravel_multi_index(index, shape) if axes else np.zeros(len(rows), dtype=int)
    first = {}
    for r, cell in enumerate(flat.tolist()):
        if cell in first:
            raise ValueError(f"{path}:{rows[r][0]}: duplicate grid node (same axis values as line {first[cell]})")
        first[cell] = rows[r][0]
    total = int(np.prod(shape)) if axes else 1
    if len(first) != total:
        missing = np.setdiff1d(np.arange(total), flat)[:3]
        where = "; ".join(", ".join(f"{col}={nodes[j][i]:g}" for j, ((_, col, _), i) in
                                    enumerate(zip(axes, np.unravel_index(m, shape)))) for m in missing)
        raise ValueError(f"{path}: not a full regular grid: {len(first)} rows for {' x '.join(map(str, shape))} = "
                         f"{total} nodes of the axes {', '.join(c for _, c, _ in axes)}; missing e.g. {where}")
    table_axes = {col: np.clip(nodes[j] * factor, *AXIS_RANGES[col]) for j, (_, col, factor) in enumerate(axes)}
    values = {col: np.empty(shape) for _, col, _ in coefs}
    for k, col, _ in coefs:
        values[col].reshape(-1)[flat] = data[:, k]
    source = "\n".join(comments)
    try:
        return cls(table_axes, values, name=name or path, source=source)
    except ValueError as e:  # e.g. nodes closer than float64 after the unit factor
        raise ValueError(f"{path}: {e}") from None


def pack_tables(tables):
    """Flat arrays of the device struct for a list of ``AeroTable``: per table and axis the node count
    (1 = unused) and the offset of its nodes (knudsen nodes as log10); per table the offset of its
    values (6 per node, C order over ``AERO_AXES``)."""
    counts, offsets, nodes, value_offsets, values = [], [], [], [], []
    n_nodes, n_values = 0, 0
    for t in tables:
        for a in AERO_AXES:
            x = t.axes.get(a, np.zeros(1))
            x = np.log10(x) if a == "knudsen" and a in t.axes else x
            counts.append(len(x))
            offsets.append(n_nodes)
            nodes.append(x)
            n_nodes += len(x)
        value_offsets.append(n_values)
        values.append(t.values.reshape(-1))
        n_values += t.values.size
    cat = (lambda parts: np.concatenate(parts)) if tables else (lambda parts: np.zeros(1))
    return dict(axis_count=np.asarray(counts or [1], dtype=np.int32), axis_offset=np.asarray(offsets or [0], dtype=np.int32),
                axis_nodes=cat(nodes), value_offset=np.asarray(value_offsets or [0], dtype=np.int32),
                values=cat(values) if tables else np.zeros(6))


def aero_struct(tables, obj_table, obj_ref_area, obj_ref_length, obj_cop_body, device=None):
    """The ``kernels.aero.AeroModel`` struct of ``tables`` with per-object arrays (Warp arrays, or NumPy
    arrays copied to ``device``): table index per object (-1 none), reference area [m^2] and length
    [m], centre-of-pressure offset in body axes [m] (vec3d)."""
    import warp as wp  # lazy: Warp (0.3-0.5 s) only when a device struct is built

    from ..kernels import aero as ka  # lazy: Warp kernels

    dev = wp.get_device(device)
    flat = pack_tables(tables)
    s = ka.AeroModel()
    s.table_count = len(tables)
    s.axis_count = wp.array(flat["axis_count"], dtype=wp.int32, device=dev)
    s.axis_offset = wp.array(flat["axis_offset"], dtype=wp.int32, device=dev)
    s.axis_nodes = wp.array(flat["axis_nodes"], dtype=wp.float64, device=dev)
    s.value_offset = wp.array(flat["value_offset"], dtype=wp.int32, device=dev)
    s.values = wp.array(flat["values"], dtype=wp.float64, device=dev)

    def arr(x, dtype):
        return x if isinstance(x, wp.array) else wp.array(np.ascontiguousarray(x), dtype=dtype, device=dev)

    s.obj_table = arr(np.asarray(obj_table, dtype=np.int32) if not isinstance(obj_table, wp.array) else obj_table, wp.int32)
    s.obj_ref_area = arr(obj_ref_area, wp.float64)
    s.obj_ref_length = arr(obj_ref_length, wp.float64)
    s.obj_cop_body = arr(obj_cop_body, wp.vec3d)
    return s
