"""Scenario propulsion keys: per-object ``propellant`` / ``dry_inertia`` of ``[[bodies]]`` and ``[[populations]]``,
and the ``[[manoeuvres]]`` tables (an impulsive or a finite burn of a body, a population or listed objects).

Each manoeuvre becomes the API's own burn (``avid_warp.propulsion.ImpulsiveBurn`` / ``FiniteBurn`` with a
``ThrustProfile`` read from a CSV file relative to the scenario, from inline rows or from a constant thrust
and a duration), and ``Scenario.build`` hands it to ``Simulation.add_burn`` once the objects are added.
At load time the API's burn plan (``avid_warp.propulsion.BurnPlan``) runs every manoeuvre on a host stand-in
of the simulation at t = 0 (``_HostStart``), so an overlap or a shortage of propellant fails before any
Simulation exists, naming the scenario file and the manoeuvre's key. The keys are described in
``avid_warp.scenario``'s docstring.
"""

import re

import numpy as np

from ..propulsion import FRAMES, ISP_RANGE, BurnPlan, FiniteBurn, ImpulsiveBurn, ThrustProfile
from ..propulsion.burns import MAX_DELTA_V
from .environment import _per_object
from .schema import ScenarioError, _key_named
from .specs import ManoeuvreSpec

KINDS = ("impulse", "finite")
"""Values of ``[[manoeuvres]] kind``."""
IF_SHORT = ("error", "truncate")
"""Values of ``[[manoeuvres]] if_short`` (``Simulation.add_burn``)."""
THRUST_MAX = 1.0e9
"""Largest constant or inline thrust [N] (``ThrustProfile``'s typo guard)."""
ACCELERATION_MAX = 1.0e4
"""Largest constant or inline thrust acceleration [m/s^2] (``ThrustProfile``'s typo guard)."""
DURATION_MAX = 1.0e8
"""Longest constant-thrust burn [s] (three years: a typo guard)."""
POINT_MAX = 1.0e4
"""Largest |thrust_point_body| [m] (``FiniteBurn``'s check)."""
PROPELLANT_MAX = 1.0e9
"""Largest propellant mass [kg] (below the object's mass in any case)."""

_COMMON = ("target", "kind", "time", "start", "frame", "isp", "if_short")
_ONLY = {"impulse": ("delta_v",),
         "finite": ("profile", "thrust", "acceleration", "duration", "direction", "thrust_point_body")}
"""Keys of a manoeuvre: every kind's, and each kind's own."""
_SOURCES = ("profile", "thrust", "acceleration")
"""The thrust of a finite burn: a CSV file, or inline thrust [N] / acceleration [m/s^2]."""


# ---------------------------------------------------------------------------------------------
# per-object propellant


def propellant_keys(table, body, n=None):
    """(propellant [kg], dry_inertia [kg m^2]) of a ``[[bodies]]`` (``n`` None) or ``[[populations]]`` entry
    (``n`` objects: propellant a number or ``n`` numbers, dry_inertia 3 numbers or ``n`` rows of 3).
    propellant in [0, mass); dry_inertia (principal, like ``inertia``) in [0, the body's] and only with
    propellant > 0 (``Simulation.add``'s checks, run here to name the key)."""
    prop = _per_object(table, "propellant", 0.0, (0.0, PROPELLANT_MAX), "kg", n)
    heavy = np.flatnonzero(np.atleast_1d(prop) >= body.mass)
    if heavy.size:
        where = f"[{heavy[0]}] " if np.ndim(prop) else ""
        table.fail("propellant", f"{where}must be in [0, mass) kg: less than the mass {body.mass:g} kg (the dry mass "
                                 f"is mass - propellant), got {float(np.atleast_1d(prop)[heavy[0]])!r}")
    if not table.has("dry_inertia"):
        table.used.add("dry_inertia")
        return prop, None
    if not np.any(np.asarray(prop) > 0.0):
        table.fail("dry_inertia", "needs propellant > 0 [kg]: without propellant the inertia never changes")
    value = table.raw("dry_inertia")
    rows = n is not None and isinstance(value, list) and bool(value) and isinstance(value[0], list)
    dry = table.array("dry_inertia", (n, 3) if rows else (3,), unit="kg m^2")
    inertia = np.asarray(body.inertia, dtype=np.float64)
    bad = np.flatnonzero(np.any((np.atleast_2d(dry) < 0.0) | (np.atleast_2d(dry) > inertia * (1.0 + 1e-12)), axis=1))
    if bad.size:
        where = f"[{bad[0]}] " if rows else ""
        moments = ", ".join(f"{x:.6g}" for x in inertia)
        table.fail("dry_inertia", f"{where}must be 3 principal moments in [0, the body's inertia [{moments}]] kg m^2, "
                                  f"got {np.atleast_2d(dry)[bad[0]].tolist()}")
    dry.setflags(write=False)
    return prop, dry


# ---------------------------------------------------------------------------------------------
# [[manoeuvres]]


def manoeuvres_section(tables, bodies, populations, duration, backprop_check):
    """The ``ManoeuvreSpec`` of each ``[[manoeuvres]]`` table, checked against the scenario's objects (names,
    propellant) and, through the API's burn plan, against each other (overlaps, propellant left)."""
    if not tables:
        return ()
    source = tables[0].ctx.source
    if duration < 0.0:
        raise ScenarioError(source, "duration", f"must be > 0 s with [[manoeuvres]] (burns are not reversible), got "
                                                f"{duration!r}")
    if backprop_check is not None:
        raise ScenarioError(source, "integrator.backprop_check", "cannot be used with [[manoeuvres]] (burns are not "
                                                                 "reversible): leave it out")
    objects = _Objects(bodies, populations)
    specs = tuple(_manoeuvre(table, objects) for table in tables)
    _planned(tables, specs, objects)
    return specs


def _manoeuvre(table, objects):
    kind = table.string("kind", choices=KINDS)
    other = [k for k in _ONLY[KINDS[1 - KINDS.index(kind)]] if table.has(k)]
    if other:
        table.fail(other[0], f"applies to kind = {KINDS[1 - KINDS.index(kind)]!r} only; kind = {kind!r} takes "
                             f"{sorted(_COMMON[:2] + ('time (or start)',) + _COMMON[4:] + _ONLY[kind])}")
    ids = objects.resolve(table)
    start = _start(table)
    frame = _frame(table, "VNB" if kind == "impulse" else "body")  # the API's defaults
    if_short = table.string("if_short", "error", choices=IF_SHORT)
    isp = table.number("isp", None, lo=ISP_RANGE[0], hi=ISP_RANGE[1], unit="s")
    if kind == "impulse":
        burn = _impulse(table, start, frame, isp)
    else:
        burn = _finite(table, start, frame, isp)
    table.finish(allowed=_COMMON + _ONLY[kind])
    return ManoeuvreSpec(table.path, ids, burn, if_short)


def _start(table):
    """``time`` or ``start`` [s] >= 0 (the run starts at t = 0), not both."""
    if table.has("time") and table.has("start"):
        table.fail("start", "give either time or start [s] (the same key), not both")
    name = "start" if table.has("start") else "time"
    table.used.update(("time", "start"))
    if not table.has(name):
        table.fail("time", "is required (a number [s] >= 0: the burn's start, from the scenario's start; or start)")
    return table.number(name, lo=0.0, unit="s")


def _frame(table, default):
    value = table.raw("frame", default, f"one of {list(FRAMES)}")
    match = [f for f in FRAMES if isinstance(value, str) and f.lower() == value.lower()]
    if not match:
        table.fail("frame", f"must be one of {list(FRAMES)}, got {value!r}", not isinstance(value, str))
    return match[0]


def _impulse(table, start, frame, isp):
    dv = table.array("delta_v", (3,), unit="m/s")
    if float(np.linalg.norm(dv)) > MAX_DELTA_V:
        table.fail("delta_v", f"must have a norm <= {MAX_DELTA_V:g} m/s, got {float(np.linalg.norm(dv)):g}")
    if isp is None:
        table.fail("isp", f"is required for an impulse (a number in [{ISP_RANGE[0]:g}, {ISP_RANGE[1]:g}] s: the "
                          "rocket equation gives the propellant used)")
    return _built(table, ImpulsiveBurn, (dv,), {"time": start, "frame": frame, "isp": isp},
                  {"delta_v": "delta_v", "time": "time", "isp": "isp"})


def _finite(table, start, frame, isp):
    profile, source = _profile(table)
    if isp is None and profile.mass_flow is None:
        table.fail("isp", f"is required (a number in [{ISP_RANGE[0]:g}, {ISP_RANGE[1]:g}] s) unless the {source} "
                          "gives the mass flow (a mass_flow column)")
    direction = table.array("direction", (3,), np.array([1.0, 0.0, 0.0]))
    if not float(np.linalg.norm(direction)) > 0.0:
        table.fail("direction", f"must be a non-zero direction (3 numbers, in frame {frame!r}), got "
                                f"{direction.tolist()}")
    point = table.array("thrust_point_body", (3,), np.zeros(3), unit="m")
    if float(np.linalg.norm(point)) > POINT_MAX:
        table.fail("thrust_point_body", f"must have a norm <= {POINT_MAX:g} m (body axes, from the centre of mass), "
                                        f"got {float(np.linalg.norm(point)):g}")
    kwargs = {"direction": direction, "frame": frame, "isp": isp, "thrust_point_body": point}
    names = {"start": "time", "direction": "direction", "isp": "isp", "thrust_point_body": "thrust_point_body"}
    return _built(table, FiniteBurn, (profile, start), kwargs, names)


def _profile(table):
    """(ThrustProfile, the key it came from) of ``profile`` (CSV), or ``thrust`` / ``acceleration``: a
    constant with ``duration`` [s], or rows [[t, value], ...] (thrust rows may add a mass_flow column)."""
    given = [k for k in _SOURCES if table.has(k)]
    if len(given) != 1:
        what = "is required" if not given else f"conflicts with {given[0]}"
        table.fail(given[1] if given else "profile",
                   f"{what}: a finite burn takes exactly one of profile = \"file.csv\" (time [s], thrust [N] or "
                   "acceleration [m/s^2], optionally mass_flow [kg/s]; relative to the scenario file), thrust = "
                   f"newtons in (0, {THRUST_MAX:g}] with duration [s], thrust = [[t, T], ...] rows, or acceleration "
                   "(likewise, m/s^2)")
    source = given[0]
    if source == "profile":
        if table.has("duration"):
            table.fail("duration", "applies to a constant thrust or acceleration: a profile's last time is its length")
        path = table.path_to_file("profile")
        try:
            return ThrustProfile.from_csv(path), "profile"
        except (OSError, ValueError, TypeError) as exc:
            table.fail("profile", f"malformed thrust profile: {exc} (the format: docs/propulsion.md)")
    hi, unit = (THRUST_MAX, "N") if source == "thrust" else (ACCELERATION_MAX, "m/s^2")
    if not isinstance(table.raw(source), list):
        value = table.number(source, lo=0.0, lo_open=True, hi=hi, unit=unit)
        length = table.number("duration", lo=0.0, lo_open=True, hi=DURATION_MAX, unit="s")
        return _inline(table, source, [0.0, length], [value, value], None, f"constant {source}"), source
    if table.has("duration"):
        table.fail("duration", f"applies to a constant {source}: the rows' last time is the burn's length")
    ncol = (2, 3) if source == "thrust" else (2,)
    value = table.raw(source)
    width = len(value[0]) if value and isinstance(value[0], list) else 0
    if width not in ncol:
        cols = "[t s, T N] or [t s, T N, mass_flow kg/s]" if source == "thrust" else "[t s, a m/s^2]"
        table.fail(source, f"must be a number [{unit}] (with duration) or rows {cols}, >= 2 rows from t = 0, got "
                           f"{value!r}", True)
    rows = table.array(source, (-1, width))
    return _inline(table, source, rows[:, 0], rows[:, 1], rows[:, 2] if width == 3 else None, f"{source} rows"), \
        source


def _inline(table, source, time, value, mass_flow, name):
    """The ThrustProfile ``name`` of inline nodes; its ValueError/TypeError at the key ``source``."""
    try:
        return ThrustProfile(time, mass_flow=mass_flow, name=name, **{source: value})
    except (ValueError, TypeError) as exc:
        table.fail(source, f"{exc} (rows [t s, {source}{', mass_flow' if mass_flow is not None else ''}]: t from 0, "
                           "strictly increasing)", isinstance(exc, TypeError))


def _built(table, cls, args, kwargs, names):
    """``cls(*args, **kwargs)``; its ValueError/TypeError at the key of ``names`` ({API field: TOML key}) that
    its message names first (else at the table). The checks above are the API's: not expected."""
    try:
        return cls(*args, **kwargs)
    except (ValueError, TypeError) as exc:
        table.fail(_key_named(str(exc), names), str(exc), isinstance(exc, TypeError))


# ---------------------------------------------------------------------------------------------
# targets and the plan


class _Objects:
    """The scenario's objects as the simulation will name and index them: bodies first (their names), then
    each population's (``name_k``, or ``name`` for a population of one)."""

    def __init__(self, bodies, populations):
        self.groups, self.names, self.keys = {}, [], []
        self.mass, self.propellant = [], []
        for i, spec in enumerate(bodies):
            self._add(spec.body.name, [spec.body.name], f"bodies[{i}]", spec.body.mass, spec.propellant)
        for i, pop in enumerate(populations):
            names = [pop.name] if pop.count == 1 else [f"{pop.name}_{k}" for k in range(pop.count)]
            self._add(pop.name, names, f"populations[{i}]", pop.body.mass, pop.propellant)
        self.index = {name: k for k, name in enumerate(self.names)}

    def _add(self, group, names, key, mass, propellant):
        start = len(self.names)
        self.groups[group] = tuple(range(start, start + len(names)))
        self.names += names
        self.keys += [key] * len(names)
        self.mass += [float(mass)] * len(names)
        self.propellant += np.broadcast_to(np.asarray(propellant, dtype=np.float64), (len(names),)).tolist()

    def resolve(self, table):
        """Object indices of ``target``: a body or population name, an object name, an index, or an array of
        them (no object twice); each must carry propellant."""
        value = table.raw("target", what="a body or population name, an object name or index, or an array of them")
        items = value if isinstance(value, list) else [value]
        if not items:
            table.fail("target", "must name at least one object, got []")
        out = []
        for k, item in enumerate(items):
            key = f"target[{k}]" if isinstance(value, list) else "target"
            for obj in self._one(table, key, item):
                if obj in out:
                    table.fail(key, f"names object {obj} ({self.names[obj]!r}) a second time: each object once")
                out.append(obj)
        for obj in out:
            if not self.propellant[obj] > 0.0:
                table.fail("target", f"object {obj} ({self.names[obj]!r}) has no propellant: give "
                                     f"{self.keys[obj]}.propellant [kg] > 0 (what its burns may use)")
        return tuple(out)

    def _one(self, table, key, item):
        if isinstance(item, bool) or not isinstance(item, (str, int)):
            table.fail(key, f"must be a name (a string) or an object index (an integer), got {item!r}", True)
        if isinstance(item, int):
            if not 0 <= item < len(self.names):
                table.fail(key, f"object index must be in [0, {len(self.names)}) (bodies first, then each "
                                f"population's objects), got {item}")
            return (item,)
        if item in self.groups:
            return self.groups[item]
        if item in self.index:
            return (self.index[item],)
        table.fail(key, f"names no object: {item!r} (bodies and populations: {list(self.groups)}; a population's "
                        "objects are name_0 .. name_{count-1}; or an object index)")


class _HostStart:
    """What ``BurnPlan.add`` reads of a ``Simulation`` at t = 0, before any burn, on the host: the objects'
    names, masses and dry masses. Every manoeuvre starts at t >= 0, so the plan asks for masses at t = 0 with
    the impulses there not applied: the initial masses."""

    t = 0.0

    def __init__(self, objects):
        self.population = self
        self.obj_count = len(objects.names)
        self._names = objects.names
        mass, prop = np.array(objects.mass), np.array(objects.propellant)
        self._mass = mass
        self._columns = {"obj_active": np.ones(self.obj_count, dtype=bool),
                         "obj_dry_mass": np.where(prop > 0.0, mass - prop, 0.0)}

    def numpy(self, field):
        return self._columns[field].copy()

    def name(self, index):
        return self._names[index]

    def masses_at(self, ids, times, *, applied=False):
        return self._mass[np.asarray(ids, dtype=np.int64)]


def _planned(tables, specs, objects):
    """Run the manoeuvres, in file order, through ``BurnPlan.add`` at t = 0: its overlap and propellant checks
    raise here, at the manoeuvre's key, naming the other manoeuvre of an overlap."""
    plan, host, owner = BurnPlan(), _HostStart(objects), []
    for table, spec in zip(tables, specs):
        try:
            seqs = plan.add(host, list(spec.objects), spec.burn, if_short=spec.if_short)
        except (ValueError, TypeError) as exc:
            text = str(exc)
            m = re.search(r"overlaps burn (\d+)", text)
            if m is not None:
                text += f" (burn {m.group(1)} is {owner[int(m.group(1))]})"
                table.fail("time" if table.has("time") else "start", text)
            m = re.match(r"object (\d+) ", text)
            if m is not None and "propellant" in text:
                text += f" (in the scenario: {objects.keys[int(m.group(1))]}.propellant [kg], or if_short = " \
                        f"\"truncate\" in {spec.key})"
            table.fail("", text, isinstance(exc, TypeError))
        owner += [spec.key] * len(seqs)


def burn_error_text(spec, exc):
    """The message of ``Simulation.add_burn``'s error for ``spec`` at build time (the load-time plan ran the
    same checks, so this is not expected)."""
    return f"the burn could not be scheduled for objects {list(spec.objects)}: {exc}"
