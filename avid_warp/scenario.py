"""Scenario files: a TOML document -> a frozen, validated ``Scenario`` in SI units -> a ``Simulation``.

Units: SI everywhere (m, s, kg, rad). A key that holds an angle may instead be written with a
``_deg`` suffix (``i_deg = 51.6``, ``position_deg = [28.5, -80.6, 3.0]`` for LLA, ``omega_body_deg``):
then its angular components are in degrees (rates in deg/s) and its lengths still in metres. Giving
both forms of one key is an error. Every key is checked: unknown keys, wrong types and values out of
range raise ``ScenarioError`` naming the file, the dotted key (``bodies[2].shape.radius``) and the
accepted values. Overrides (``-o key=value`` on the command line) are applied before validation.

Layout (every table optional except ``duration`` and at least one body or population)::

    name = "demo"                       # label (default: the file's stem)
    epoch = 2024-03-20T12:00:00Z        # ISO 8601 UTC (TOML datetime or string): Earth rotation angle
    frame = "ECI"                       # simulation frame: "ECI" or "ECF"
    duration = 5400.0                   # [s], non-zero (negative: backwards)
    attitude = true                     # 6DOF (false: 3DOF, attitudes held)
    seed = 0                            # every random draw derives from it (int >= 0)
    min_altitude = 0.0                  # [m] geodetic (WGS84), >= -6356752 m; false: no check. A body or
                                        # population row below it, or on an orbit reaching below it
                                        # (unless suborbital = true), is refused

    [earth]      rotating = true, omega = 7.292115e-5 [rad/s]
    [gravity]    kind = "point" | "zonal" | "harmonics" | "uniform"; degree, order, model ("EGM2008",
                 "EGM96"), symmetric, gradient_torque, mu [m^3/s^2] (point), g [m/s^2] and down_ecf
                 or down_site(_deg) = [lat, lon, h] (uniform)
    [forces]     reserved for force terms beyond gravity (none is built in yet: any entry is an error)
    [integrator] method = "dop853" | "rk4", rtol, atol, dt [s] (rk4 step / dop853 largest step),
                 max_steps, backprop_check [m], rotation ("auto", "split", "coupled"), exact ("auto", "off")
    [collisions] enabled, interval [s], margin [m], mode ("collide", "conjunction"), cascade (bool),
                 cascade_lc_min [m],
                 conjunction_threshold [m], energy_loss [0, 1]
    [events]     reentry_altitude [m] >= 0: objects below it over WGS84 are removed at output times
                 (default: no re-entry check); event draws are seeded from ``seed``
    [output]     path (.h5, relative to the working directory), record_every [s], frame (ECI, ECF, LLA,
                 SPH, CYL, SPH_ECI, CYL_ECI), usd (.usd/.usda/.usdc), chunk_times, compression

    [[bodies]]   name, mass [kg], shape = {kind = "sphere", radius = 1.0} (kinds and keys in
                 ``SHAPE_KEYS``; kind = "mesh" takes file = path relative to the scenario file),
                 inertia (3 principal moments or a 3x3 tensor [kg m^2]), surface_points [[x, y, z], ...],
                 state = {...}, quaternion = [x, y, z, w] (body -> simulation frame), omega_body [rad/s],
                 suborbital = true (accept a state whose orbit meets the Earth: launch, missile, re-entry)

    [[populations]]  name, mass, shape, inertia (one body shared by all), count, seed,
                 omega_sigma [rad/s] (normal body rates per axis), random_attitude, suborbital,
                 generator = {kind = "cloud", parent = {state}, sigma_position [m], sigma_velocity [m/s]}
                           | {kind = "shell", alt_min [m], alt_max [m], ecc_max}
                           | {kind = "file", file = "x.npz" | "x.csv", system = "ECI"}

States (``state``, ``generator.parent``): ``system`` is any ``avid_warp.coords.SYSTEMS`` name with
``position`` and ``velocity`` (the system's coordinates and their rates, at t = 0; ``site`` or
``site_deg`` = [lat, lon, h] for ENU-based systems, ``face = {r_ecf, q_face_to_ecf}`` for FACE-based
ones), or "KEPLER" with a [m], e [0, 1), i, raan, argp, nu [rad] (or ``_deg``) and optional mu
(default: the gravity model's GM), giving an inertial (ECI) state.

Population files: .npz with arrays ``position`` and ``velocity`` (N, 3) and optional ``quaternion``
(N, 4), ``omega_body`` (N, 3); or .csv with a header naming the columns x, y, z, vx, vy, vz and
optionally qx, qy, qz, qw, wx, wy, wz. Values in SI in the generator's ``system``.

Checked before any array of a population is generated: that every object fits in memory
(``avid_warp.population.check_memory``, on the device given to ``load_scenario``, else the default
one). Checked once the states exist: ``min_altitude`` and ``suborbital`` (``avid_warp.surface``, the
test ``Simulation.add`` applies), so an underground body fails at validation naming its key.
"""

import contextlib
from dataclasses import dataclass
import datetime as _dt
import os
import tomllib

import numpy as np

from .constants import EGM2008_GM
from .frames import FRAMES, Earth
# the error types and the override helpers live in scenario_schema; imported here, they stay public here
from .scenario_schema import (ScenarioError, ScenarioTypeError, _Context, _Table, _toml_text, apply_overrides,
                              parse_override)

__all__ = ["Scenario", "ScenarioError", "BodySpec", "PopulationSpec", "IntegratorSpec", "CollisionSpec",
           "EventsSpec", "OutputSpec", "load_scenario", "loads_scenario", "apply_overrides", "parse_override", "SHAPE_KEYS",
           "OUTPUT_SYSTEMS"]

SHAPE_KEYS = {"sphere": ("radius",), "ellipsoid": ("a", "b", "c"), "cylinder": ("radius", "length"),
              "cone": ("radius", "height"), "box": ("lx", "ly", "lz"), "mesh": ("file",)}
"""Shape kind -> its keys (lengths [m] > 0; ``file`` of a mesh, relative to the scenario file)."""

OUTPUT_SYSTEMS = ("ECI", "ECF", "LLA", "SPH", "CYL", "SPH_ECI", "CYL_ECI")
"""Recorder output systems a scenario may name (those that need no site or face)."""


# ---------------------------------------------------------------------------------------------
# the validated spec


@dataclass(frozen=True, eq=False)
class BodySpec:
    """A named body and its initial state in the simulation frame.

    body: ``avid_warp.Body``; r [m], v [m/s] (3,); quaternion (4,) body -> frame (x, y, z, w);
    omega_body (3,) [rad/s] body axes; system: the coordinate system the state was given in;
    suborbital: its orbit may meet the Earth (``Simulation.add(suborbital=True)``).
    """

    body: object
    r: np.ndarray
    v: np.ndarray
    quaternion: np.ndarray
    omega_body: np.ndarray
    system: str
    suborbital: bool = False


@dataclass(frozen=True, eq=False)
class PopulationSpec:
    """N objects sharing one ``Body``: r [m], v [m/s] (N, 3) in the simulation frame, quaternion (N, 4)
    body -> frame, omega_body (N, 3) [rad/s]; generator: "cloud", "shell" or "file"; suborbital: orbits
    may meet the Earth (``Simulation.add_many(suborbital=True)``)."""

    name: str
    body: object
    generator: str
    r: np.ndarray
    v: np.ndarray
    quaternion: np.ndarray
    omega_body: np.ndarray
    suborbital: bool = False

    @property
    def count(self):
        return self.r.shape[0]


@dataclass(frozen=True)
class IntegratorSpec:
    """Integrator choice: ``integrator`` is an ``avid_warp.integrators.DOP853``/``RK4``."""

    integrator: object
    backprop_check: float = None
    rotation: str = "auto"
    exact: str = "auto"
    rotation_substep: float = 0.05


@dataclass(frozen=True)
class CollisionSpec:
    """Collision settings: interval [s], margin [m], mode, conjunction_threshold [m], energy_loss [-],
    overlap ("reject" or "contact": what bodies that start overlapping get, see CollisionConfig)."""

    enabled: bool = False
    interval: float = 10.0
    margin: float = 0.0
    mode: str = "collide"
    conjunction_threshold: float = 1000.0
    energy_loss: float = 0.0
    cascade: bool = False
    cascade_lc_min: float = 0.1
    overlap: str = "reject"

    def as_dict(self):
        """The settings as plain values."""
        return {"interval": self.interval, "margin": self.margin, "mode": self.mode,
                "conjunction_threshold": self.conjunction_threshold, "energy_loss": self.energy_loss,
                "cascade": self.cascade, "cascade_lc_min": self.cascade_lc_min, "overlap": self.overlap}

    def simulation_kwargs(self):
        """Keyword arguments of ``Simulation`` (collisions, energy_loss, cascade) for these settings."""
        from .collision_step import Cascade
        from .collisions import CollisionConfig
        from .contact import EnergyLoss

        config = CollisionConfig(interval=self.interval, margin=self.margin, mode=self.mode,
                                 conjunction_threshold=self.conjunction_threshold if self.mode == "conjunction"
                                 else None, overlap=self.overlap)
        kwargs = {"collisions": config, "energy_loss": EnergyLoss(fraction=self.energy_loss)}
        if self.cascade:
            kwargs["cascade"] = Cascade(lc_min=self.cascade_lc_min)
        return kwargs


@dataclass(frozen=True)
class EventsSpec:
    """Event-layer settings: ``reentry_altitude`` [m] over WGS84 (None: no re-entry removal)."""

    reentry_altitude: float = None

    def event_layer(self, seed):
        """An ``avid_warp.events.EventLayer`` with these settings, its draws seeded from ``seed``."""
        from .events import EventLayer

        return EventLayer(seed=seed, reentry_altitude=self.reentry_altitude)


@dataclass(frozen=True)
class OutputSpec:
    """Outputs: HDF5 ``path``, ``record_every`` [s], recorder ``frame`` (system), optional ``usd`` path,
    ``chunk_times`` and ``compression`` of the recorder."""

    path: str
    record_every: float
    frame: str
    usd: str = None
    chunk_times: int = 64
    compression: str = None


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario in SI units (see the module docstring for the file format).

    source: file path (or "<string>"); text: the TOML text; overrides: the ``key=value`` strings applied;
    epoch: UTC datetime or None; earth: ``Earth``; gravity: ``GravityModel``; frame: "ECI"/"ECF";
    duration [s]; attitude: 6DOF; seed; integrator, collisions, output: the specs above; bodies,
    populations: tuples of ``BodySpec`` / ``PopulationSpec``; min_altitude [m] over WGS84 (None: no
    check); events: ``EventsSpec``.
    """

    source: str
    text: str
    overrides: tuple
    name: str
    epoch: object
    frame: str
    earth: Earth
    gravity: object
    duration: float
    attitude: bool
    seed: int
    integrator: IntegratorSpec
    collisions: CollisionSpec
    output: OutputSpec
    bodies: tuple
    populations: tuple
    min_altitude: float = 0.0
    events: EventsSpec = EventsSpec()

    @property
    def obj_count(self):
        """Number of objects at the start."""
        return len(self.bodies) + sum(p.count for p in self.populations)

    @property
    def recorded_text(self):
        """The scenario text with the overrides appended as TOML comments (stored by the recorder)."""
        if not self.overrides:
            return self.text
        lines = "".join(f"# {item}\n" for item in self.overrides)
        return f"{self.text.rstrip()}\n\n# command-line overrides, applied before validation:\n{lines}"

    def build(self, device=None):
        """A ``Simulation`` holding every body and population of the scenario, on ``device``; an error of
        ``Simulation.add`` / ``add_many`` becomes a ``ScenarioError`` naming the body or population."""
        from .sim import Simulation

        kwargs = {}
        if self.collisions.enabled:
            kwargs.update(self.collisions.simulation_kwargs())
        integ = self.integrator
        sim = Simulation(self.frame, self.gravity, earth=self.earth, device=device, attitude=self.attitude,
                         capacity=max(self.obj_count, 1), rotation=integ.rotation, exact=integ.exact,
                         rotation_substep=integ.rotation_substep, min_altitude=self.min_altitude,
                         events=self.events.event_layer(self.seed), **kwargs)
        for i, spec in enumerate(self.bodies):
            with self._naming(f"bodies[{i}]", spec.body.name):
                sim.add(spec.body, r=spec.r, v=spec.v, q=spec.quaternion, omega=spec.omega_body,
                        suborbital=spec.suborbital)
        for i, pop in enumerate(self.populations):
            with self._naming(f"populations[{i}]", pop.name):
                sim.add_many(pop.body, r=pop.r, v=pop.v, q=pop.quaternion, omega=pop.omega_body, name=pop.name,
                             suborbital=pop.suborbital)
        return sim

    @contextlib.contextmanager
    def _naming(self, key, name):
        """Re-raise a ValueError/TypeError of adding ``name`` as a ScenarioError at ``key``."""
        try:
            yield
        except ScenarioError:
            raise
        except (ValueError, TypeError) as exc:
            raise ScenarioError(self.source, key, f"{name!r} could not be added: {exc}") from exc

    def run_kwargs(self):
        """Keyword arguments of ``Simulation.run`` (duration included)."""
        return {"duration": self.duration, "integrator": self.integrator.integrator,
                "record_every": self.output.record_every, "backprop_check": self.integrator.backprop_check}

    def run(self, sim=None, *, device=None, sinks=(), store=True, progress=False):
        """Build (unless ``sim`` is given) and run; returns (sim, Trajectory)."""
        sim = self.build(device) if sim is None else sim
        return sim, sim.run(sinks=sinks, store=store, progress=progress, **self.run_kwargs())


# ---------------------------------------------------------------------------------------------
# loading


def load_scenario(path, overrides=None, *, device=None):
    """Read, override and validate the scenario file ``path``; returns a ``Scenario``. ``device`` (Warp
    device name, default: the one ``build`` picks) is the one the populations' memory is checked for."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ScenarioError(path, "", "scenario file not found")
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    return loads_scenario(text, source=path, base_dir=os.path.dirname(os.path.abspath(path)), overrides=overrides,
                          device=device)


def timing_overrides(duration=None, record_every=None):
    """Overrides for a run of ``duration`` [s] recorded every ``record_every`` [s] (None: the file's);
    a new duration without a cadence records only its start and end."""
    overrides = {}
    if duration is not None:
        overrides["duration"] = float(duration)
        overrides["output.record_every"] = float(record_every if record_every is not None else duration)
    elif record_every is not None:
        overrides["output.record_every"] = float(record_every)
    return overrides


def recorder_sinks(scenario, out, *, overwrite=False):
    """[Recorder(out, ...)] with the scenario's output settings (frame, chunk_times, compression) and its
    text as metadata; [] for no ``out``. An existing ``out`` is refused unless ``overwrite``."""
    if not out:
        return []
    from .recorder import Recorder

    return [Recorder(out, frame=scenario.output.frame, scenario_text=scenario.recorded_text,
                     chunk_times=scenario.output.chunk_times, compression=scenario.output.compression,
                     overwrite=overwrite)]


def loads_scenario(text, *, source="<string>", base_dir=".", overrides=None, device=None):
    """Validate scenario ``text`` (TOML); file paths in it are relative to ``base_dir``; ``device`` as in
    ``load_scenario``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "", f"not valid TOML: {exc}") from exc
    items = ()
    if overrides:
        items = tuple(f"{k}={_toml_text(v)}" for k, v in overrides.items()) if isinstance(overrides, dict) \
            else tuple(overrides)
        try:
            apply_overrides(data, overrides, source)
        except ValueError as exc:
            if isinstance(exc, ScenarioError):
                raise
            raise ScenarioError(source, "", str(exc)) from exc
    ctx = _Context(source, base_dir, device=device)
    return _scenario(_Table(data, "", ctx), text, items)


def _scenario(root, text, overrides):
    # imported here: the section parsers build the specs above, so they import this module
    from .scenario_sections import (_body, _collisions, _earth, _events, _gravity, _integrator, _min_altitude,
                                    _output, _population)

    ctx = root.ctx
    default_name = os.path.splitext(os.path.basename(ctx.source))[0] if not ctx.source.startswith("<") else "scenario"
    name = root.string("name", default_name)
    root.string("description", "")
    seed = root.integer("seed", 0, lo=0)
    epoch = _epoch(root)
    ctx.frame = root.string("frame", "ECI", choices=FRAMES, upper=True)
    duration = root.number("duration", unit="s")
    if duration == 0.0:
        root.fail("duration", "must be non-zero [s] (negative integrates backwards)")
    attitude = root.boolean("attitude", True)
    ctx.min_altitude = _min_altitude(root)
    ctx.earth = _earth(root.table("earth", {}), epoch)
    gravity = _gravity(root.table("gravity", {}))
    ctx.mu = gravity.mu if gravity.mu > 0.0 else EGM2008_GM
    ctx.orbit_mu = None if gravity.kind == "uniform" else gravity.mu  # a uniform field has no orbit
    forces = root.table("forces", {})
    for key in sorted(forces.data):  # reserved: no term beyond gravity (and its gradient torque) exists yet
        forces.fail(key, "unknown force term: the built-in terms are gravity ([gravity]) and its gradient "
                         "torque (gravity.gradient_torque); other terms cannot be named in a scenario yet")
    integ = _integrator(root.table("integrator", {}))
    collisions = _collisions(root.table("collisions", {}))
    events = _events(root.table("events", {}))
    output = _output(root.table("output", {}), duration, integ, ctx, name)
    bodies = tuple(_body(t) for t in root.tables("bodies"))
    populations = []
    for i, table in enumerate(root.tables("populations")):
        before = len(bodies) + sum(p.count for p in populations)
        populations.append(_population(table, seed, i, before))
    populations = tuple(populations)
    root.finish()
    if not bodies and not populations:
        root.fail("", "needs at least one [[bodies]] or [[populations]] entry")
    _unique_names(root, bodies, populations)
    return Scenario(ctx.source, text, overrides, name, epoch, ctx.frame, ctx.earth, gravity, duration, attitude,
                    seed, integ, collisions, output, bodies, populations, ctx.min_altitude, events)


def _unique_names(root, bodies, populations):
    seen = {}
    entries = [(f"bodies[{i}]", b.body.name) for i, b in enumerate(bodies)]
    entries += [(f"populations[{i}]", p.name) for i, p in enumerate(populations)]
    for key, name in entries:
        if name in seen:
            root.fail(f"{key}.name", f"{name!r} is already used by {seen[name]}; names must be unique")
        seen[name] = key


def _epoch(root):
    value = root.raw("epoch", None)
    if value is None:
        return None
    if isinstance(value, str):
        try:
            value = _dt.datetime.fromisoformat(value)
        except ValueError:
            root.fail("epoch", f"must be an ISO 8601 UTC date-time (e.g. 2024-03-20T12:00:00Z), got {value!r}")
    if not isinstance(value, _dt.datetime):
        root.fail("epoch", f"must be an ISO 8601 UTC date-time (e.g. 2024-03-20T12:00:00Z), got {value!r}", True)
    if value.tzinfo is None:
        return value.replace(tzinfo=_dt.timezone.utc)  # a local date-time is taken as UTC
    return value.astimezone(_dt.timezone.utc)
