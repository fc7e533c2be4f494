"""Scenario files: a TOML document -> a frozen, validated ``Scenario`` in SI units -> a ``Simulation``.

Units: SI everywhere (m, s, kg, rad). A key that holds an angle may instead be written with a
``_deg`` suffix (``i_deg = 51.6``, ``position_deg = [28.5, -80.6, 3.0]`` for LLA, ``omega_deg``):
then its angular components are in degrees (rates in deg/s) and its lengths still in metres. Giving
both forms of one key is an error. Every key is checked: unknown keys, wrong types and values out of
range raise ``ScenarioError`` naming the file, the dotted key (``bodies[2].shape.radius``) and the
accepted values. Overrides (``-o key=value`` on the command line) are applied before validation.

Layout (every table optional except ``duration`` and at least one body or population)::

    name = "demo"                       # label (default: the file's stem)
    epoch = 2024-03-20T12:00:00Z        # ISO 8601 UTC (TOML datetime or string, "2024-03-20T12:00:00Z"; a
                                        # local date-time is UTC): Earth rotation angle, Simulation(epoch=);
                                        # needed by [third_body], [srp] and [atmosphere] model = "msis"
    frame = "ECI"                       # simulation frame: "ECI" or "ECF"
    duration = 5400.0                   # [s], non-zero (negative: backwards)
    attitude = true                     # 6DOF (false: 3DOF, attitudes held)
    seed = 0                            # every random draw derives from it (int >= 0)
    min_altitude = 0.0                  # [m] geodetic (WGS84), >= -6356752 m; false: no check. A body or
                                        # population row below it, or on an orbit reaching below it
                                        # (unless suborbital = true), is refused

    [earth]      model = "simple" (default: rotating = true, omega = 7.292115e-5 [rad/s]) or "iers" (ECI = GCRF,
                 ECF = ITRF; needs epoch; eop = "finals2000A file" relative to the scenario, node_step = 1800 [s])
    [gravity]    kind = "point" | "zonal" | "harmonics" | "uniform"; degree, order, model ("EGM2008",
                 "EGM96"), symmetric, gradient_torque, mu [m^3/s^2] (point), g [m/s^2] and down_ecf
                 or down_site(_deg) = [lat, lon, h] (uniform)
    [forces]     reserved for user force terms (none can be named yet: any entry is an error; drag is
                 [atmosphere] with the objects' cd and drag_area or aero, the Sun and the Moon [third_body]
                 and [srp] with the objects' cr and srp_area)
    [integrator] method = "dop853" | "rk4" | "rosenbrock", rtol, atol, dt [s] (rk4 step / largest step of the
                 adaptive ones), max_steps (defaults and ranges: ``avid_warp.dynamics.integrators.DOP853`` /
                 ``RK4`` / ``avid_warp.dynamics.stiff.Rosenbrock``), backprop_check [m], rotation ("auto",
                 "split", "coupled"), exact ("auto", "off"), attitude_coordinates ("quaternion", "euler321")
    [collisions] enabled, and the ``avid_warp.collision.screen.CollisionConfig`` fields under their own names:
                 interval [s] (default 10 s), margin [m] (default 1 m), mode ("collide",
                 "conjunction"), conjunction_threshold [m] (required in mode "conjunction"), samples,
                 refine, edges, overlap ("reject", "contact"); energy_loss = the fixed fraction [0, 1]
                 or a table of ``avid_warp.collision.contact.EnergyLoss`` fields (distribution, fraction, a, b,
                 seed, tangential_share); cascade = true (with cascade_lc_min [m]) or a table of
                 ``avid_warp.collision.step.Cascade`` fields (lc_min, specific_energy, no_collide_s,
                 sphere_contact). Defaults, ranges and messages are those classes'. Changed in issue 12:
                 the margin default was 0 m and conjunction_threshold defaulted to 1000 m
    [atmosphere] model = "exponential" | "msis": the atmosphere of the cannonball drag (objects with
                 drag_area > 0; without this table there is no drag and a drag_area > 0 is refused).
                 exponential: optional bands = [[h0 m, rho0 kg/m^3, H m], ...] (default Vallado Table 8-4).
                 msis (NRLMSIS 2.1 sampled onto a table, needs the top-level epoch and duration > 0):
                 f107, f107a [sfu] in [60, 400] and ap in [0, 400], each a number or one per UTC day
                 from the epoch's date covering the run; or space_weather = "file.csv" (columns date,
                 f107, f107a, ap; relative to the scenario file); days (default: the UTC days the run
                 touches); the grid altitude_min, altitude_max, altitude_step [m], latitude_step [rad]
                 (or latitude_step_deg), lst_step [s], time_step [s] (``MsisAtmosphere``'s defaults
                 and checks; docs/environment.md gives the interpolation error of each grid)
    [third_body] Sun and Moon point-mass gravity (``avid_warp.environment.ThirdBodyGravity``; needs the
                 epoch; an empty table takes every default): bodies = "sun" | "moon" | ["sun", "moon"]
                 (default both), ephemeris = "analytic" (default) | "astropy" (the astropy package),
                 step [s] in [60, 86400] (ephemeris nodes, default 3600), mu_sun, mu_moon [m^3/s^2] in
                 (0, 1e21] (default DE430), astropy_ephemeris (ephemeris = "astropy" only: astropy's
                 name, "builtin", "de440", ..., or a .bsp file relative to the scenario file)
    [srp]        solar radiation pressure (``avid_warp.environment.SolarRadiationPressure``; needs the
                 epoch): model = "cannonball" (default) with cr [-] in [0, 2.5] (default 1.3) and
                 area_over_mass [m^2/kg] in (0, 100] (default 0.01): the defaults of objects that name
                 no cr / srp_area; or model = "flat_plate" with normal_body (3, body axes, norm in
                 [0.5, 2]), area [m^2] in (0, 1e4], specular, diffuse in [0, 1] (sum <= 1) and
                 offset_body [m] (3, norm <= 1e3: the torque arm); a key of the other model is an error.
                 shadow = "none" | "cylindrical" | "conical" (default)
    [events]     reentry_altitude [m] >= 0: objects below it over WGS84 are removed at output times
                 (default: no re-entry check); event draws are seeded from ``seed``
    [output]     path (.h5, relative to the working directory), record_every [s], system (the output
                 coordinate system: any ``avid_warp.coords.SYSTEMS`` name, ``OUTPUT_SYSTEMS``; default:
                 the simulation frame; the ENU-based ones need ``site`` or ``site_deg`` = [lat, lon, h],
                 the FACE-based ones ``face = {r_ecf, q_face_to_ecf}``, as in a state), usd
                 (.usd/.usda/.usdc), chunk_times, compression

    [[bodies]]   name, mass [kg], shape = {kind = "sphere", radius = 1.0} (kinds and keys in
                 ``SHAPE_KEYS``; kind = "mesh" takes file = path relative to the scenario file),
                 inertia (3 principal moments or a 3x3 tensor [kg m^2]), surface_points [[x, y, z], ...],
                 state = {...}, q = [x, y, z, w] (body -> simulation frame), omega [rad/s] (inertial,
                 body axes; or omega_deg [deg/s]),
                 suborbital = true (accept a state whose orbit meets the Earth: launch, missile, re-entry),
                 cd [-] in [0, 100] (default 2.2) and drag_area [m^2] in [0, 1e6] (default 0: no drag),
                 cr [-] in [0, 2.5] and srp_area [m^2] in [0, 1e6] (need [srp]; default: the [srp]
                 model's cr and area_over_mass x mass, or the plate's area; cr not with a flat plate),
                 aero = {table = "tables/rv.csv", ref_area = 0.5, ref_length = 1.8, cop_body = [-0.14,
                 0, 0]}: an aerodynamic coefficient table (CSV, docs/aero.md; path relative to the
                 scenario file; one table object per distinct file), or constant coefficients instead of
                 table: cd, cl, cy, cl_roll, cm, cn [-] each in [-1000, 1000] (default 0);
                 ref_area [m^2] in (0, 1e6] (required), ref_length [m] in (0, 1e4] (default 1),
                 cop_body [m] body axes (default 0, each within +-1e4). Needs [atmosphere]; replaces the
                 cannonball drag, so drag_area > 0 with aero is an error. A missing or malformed table
                 fails at load time, naming the scenario file, the key and the table's line
                 propellant [kg] in [0, mass) (default 0: no propellant model; an object with burns needs
                 > 0; the dry mass is mass - propellant), dry_inertia [kg m^2] (3 principal moments in
                 [0, the body's], only with propellant; default: the body's scaled by dry / wet mass)

    [[populations]]  name, mass, shape, inertia (one body shared by all), count, seed,
                 omega_sigma [rad/s] (normal body rates per axis), random_attitude, suborbital, cd,
                 drag_area, cr, srp_area and propellant (as for a body: a number, or one per object),
                 dry_inertia (3 numbers, or one row of 3 per object), aero (one table for every object),
                 generator = {kind = "cloud", parent = {state}, sigma_position [m], sigma_velocity [m/s]}
                           | {kind = "shell", alt_min [m], alt_max [m], ecc_max}
                           | {kind = "file", file = "x.npz" | "x.csv", system = "ECI"}

    [[manoeuvres]]  a burn (``avid_warp.propulsion``; docs/propulsion.md "Scenarios"), scheduled with
                 ``Simulation.add_burn`` once the objects are added: target = a body or population name (all
                 its objects), an object name (a population's are name_0 .. name_{count-1}, a population of one
                 is its name), an object index (bodies first, then each population's objects) or an array of
                 these (each object once; each needs propellant > 0); kind = "impulse" | "finite";
                 time (or start) [s] >= 0; frame = "body" | "inertial" | "RTN" | "VNB" (default "VNB" for an
                 impulse, "body" for a finite burn); isp [s] in [1, 1e5]; if_short = "error" (default) |
                 "truncate" (cut to the propellant left).
                 impulse: delta_v [m/s] (3, in frame, norm <= 2e4), isp required.
                 finite: exactly one of profile = "thrust/boost.csv" (columns time [s|min], thrust [N|kN] or
                 acceleration [m/s^2|g], optional mass_flow [kg/s|g/s]; relative to the scenario file),
                 thrust = T [N] in (0, 1e9] with duration [s] in (0, 1e8], thrust = [[t, T], ...] or
                 [[t, T, mass_flow], ...] rows (t from 0, increasing; linear between them), or acceleration
                 (the same, [m/s^2] in (0, 1e4], rows of 2); direction (3, non-zero, default [1, 0, 0]);
                 thrust_point_body [m] (3, body axes, norm <= 1e4: off the centre of mass it torques);
                 isp required unless the profile gives mass_flow. Checked at load time by the API's burn
                 plan: overlapping burns of an object and burns needing more propellant than is left are
                 refused naming the manoeuvre (and a malformed profile names its CSV line); needs
                 duration > 0 and no integrator.backprop_check (burns are not reversible)

States (``state``, ``generator.parent``): ``system`` is any ``avid_warp.coords.SYSTEMS`` name with
``position`` and ``velocity`` (the system's coordinates and their rates, at t = 0; ``site`` or
``site_deg`` = [lat, lon, h] for ENU-based systems, ``face = {r_ecf, q_face_to_ecf}`` for FACE-based
ones), or "KEPLER" with a [m], e [0, 1), i, raan, argp, nu [rad] (or ``_deg``) and optional mu
(default: the gravity model's GM), giving an inertial (ECI) state.

Population files: .npz with arrays ``position`` and ``velocity`` (N, 3) and optional ``q`` (N, 4),
``omega`` (N, 3); or .csv with a header naming the columns x, y, z, vx, vy, vz and optionally qx, qy,
qz, qw, wx, wy, wz. Values in SI in the generator's ``system``.

Renamed keys (issue 12, one noun per quantity; the old spelling is read for one release with a
``ScenarioKeyDeprecationWarning`` naming the file and the dotted key, and giving both is an error):
``bodies[].quaternion`` -> ``q``, ``bodies[].omega_body(_deg)`` -> ``omega(_deg)``, ``output.frame`` ->
``output.system`` (the top-level ``frame`` is the simulation frame and stays), and the .npz arrays
``quaternion`` -> ``q``, ``omega_body`` -> ``omega``.

Checked before any array of a population is generated: that every object fits in memory
(``avid_warp.population.check_memory``, on the device given to ``load_scenario``, else the default
one). Checked once the states exist: ``min_altitude`` and ``suborbital`` (``avid_warp.dynamics.surface``, the
test ``Simulation.add`` applies), so an underground body fails at validation naming its key.
"""

import contextlib
from dataclasses import dataclass
import datetime as _dt
import os
import tomllib

from ..constants import EGM2008_GM
from ..frames import FRAMES, Earth
from ..io.output_files import same_file
# the error types and the override helpers live in scenario_schema; imported here, they stay public here
from .schema import (ScenarioError, ScenarioKeyDeprecationWarning, ScenarioTypeError, _Context, _Table, _toml_text,
    apply_overrides, copy_tables, parse_override)
from .environment import ATMOSPHERE_MODELS, atmosphere_section, srp_section, third_body_section
from .manoeuvres import burn_error_text, manoeuvres_section
from .sections import _body, _collisions, _earth, _events, _gravity, _integrator, _min_altitude, _output, _population
# the specs live in scenario_specs (the section parsers build them); imported here, they stay public here
from ..sim import Simulation
from .specs import (OUTPUT_SYSTEMS, SHAPE_KEYS, BodySpec, CollisionSpec, EventsSpec, IntegratorSpec,
    ManoeuvreSpec, OutputSpec, PopulationSpec)

__all__ = ["Scenario", "ScenarioError", "ScenarioKeyDeprecationWarning", "BodySpec", "PopulationSpec",
           "ManoeuvreSpec", "IntegratorSpec", "CollisionSpec", "EventsSpec", "OutputSpec", "load_scenario",
           "loads_scenario", "apply_overrides", "parse_override", "SHAPE_KEYS", "OUTPUT_SYSTEMS", "ATMOSPHERE_MODELS"]

@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario in SI units (see the module docstring for the file format).

    source: file path (or "<string>"); text: the TOML text; overrides: the ``key=value`` strings applied;
    epoch: UTC datetime or None; earth: ``Earth``; gravity: ``GravityModel``; frame: "ECI"/"ECF";
    duration [s]; attitude: 6DOF; seed; integrator, collisions, output: the specs above; bodies,
    populations: tuples of ``BodySpec`` / ``PopulationSpec``; min_altitude [m] over WGS84 (None: no
    check); events: ``EventsSpec``; atmosphere: ``avid_warp.environment.ExponentialAtmosphere`` /
    ``MsisAtmosphere`` (with this scenario's Earth) or None (no drag); third_body: ``ThirdBodyGravity`` or
    None; srp: ``SolarRadiationPressure`` or None (both with the epoch: ``Simulation(epoch=, third_body=, srp=)``);
    manoeuvres: a tuple of ``ManoeuvreSpec`` (``Simulation.add_burn`` once the objects are added).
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
    atmosphere: object = None
    third_body: object = None
    srp: object = None
    manoeuvres: tuple = ()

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
        ``Simulation.add`` / ``add_many`` becomes a ``ScenarioError`` naming the body or population, one of
        ``Simulation.add_burn`` a ``ScenarioError`` naming the manoeuvre."""
        kwargs = {}
        if self.collisions.enabled:
            kwargs.update(self.collisions.simulation_kwargs())
        integ = self.integrator
        sim = Simulation(self.frame, self.gravity, earth=self.earth, device=device, attitude=self.attitude,
                         capacity=max(self.obj_count, 1), rotation=integ.rotation, exact=integ.exact,
                         rotation_substep=integ.rotation_substep, min_altitude=self.min_altitude,
                         attitude_coordinates=integ.attitude_coordinates,
                         events=self.events.event_layer(self.seed), atmosphere=self.atmosphere, epoch=self.epoch,
                         third_body=self.third_body, srp=self.srp, **kwargs)
        for i, spec in enumerate(self.bodies):
            with self._naming(f"bodies[{i}]", spec.body.name):
                sim.add(spec.body, r=spec.r, v=spec.v, q=spec.q, omega=spec.omega, suborbital=spec.suborbital,
                        cd=spec.cd, drag_area=spec.drag_area, cr=spec.cr, srp_area=spec.srp_area, aero=spec.aero,
                        propellant=spec.propellant, dry_inertia=spec.dry_inertia)
        for i, pop in enumerate(self.populations):
            with self._naming(f"populations[{i}]", pop.name):
                sim.add_many(pop.body, r=pop.r, v=pop.v, q=pop.q, omega=pop.omega, name=pop.name,
                             suborbital=pop.suborbital, cd=pop.cd, drag_area=pop.drag_area, cr=pop.cr,
                             srp_area=pop.srp_area, aero=pop.aero, propellant=pop.propellant,
                             dry_inertia=pop.dry_inertia)
        for spec in self.manoeuvres:
            try:
                sim.add_burn(list(spec.objects), spec.burn, if_short=spec.if_short)
            except (ValueError, TypeError) as exc:
                raise ScenarioError(self.source, spec.key, burn_error_text(spec, exc)) from exc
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
    """[Recorder(out, ...)] with the scenario's output settings (``OutputSpec.recorder``: system, chunk_times,
    compression, system_options) and its text as metadata; [] for no ``out``. An existing ``out`` is
    refused unless ``overwrite``; the scenario's own file never (ValueError, even with ``overwrite``)."""
    if not out:
        return []
    if os.path.isfile(scenario.source) and same_file(out, scenario.source):
        raise ValueError(f"out {os.fspath(out)!r} is the scenario file: the output must go elsewhere")
    return [scenario.output.recorder(out, scenario_text=scenario.recorded_text, overwrite=overwrite)]


def loads_scenario(text, *, source="<string>", base_dir=".", overrides=None, device=None):
    """Validate scenario ``text`` (TOML); file paths in it are relative to ``base_dir``; ``device`` as in
    ``load_scenario``."""
    data = _parsed(text, source)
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


_PARSED = {}
"""TOML text -> its parsed tables, for the last ``_PARSED_TEXTS`` texts: the members of a campaign load one
base text many times (each load gets its own copy, which the overrides then change)."""
_PARSED_TEXTS = 8


def _parsed(text, source):
    """A fresh copy of the parsed TOML ``text`` (ScenarioError naming ``source`` for bad TOML)."""
    data = _PARSED.get(text) if isinstance(text, str) else None
    if data is None:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(source, "", f"not valid TOML: {exc}") from exc
        while len(_PARSED) >= _PARSED_TEXTS:
            _PARSED.pop(next(iter(_PARSED)), None)
        _PARSED[text] = data
    return copy_tables(data)


def _scenario(root, text, overrides):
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
    ctx.atmosphere = atmosphere_section(root.table("atmosphere", None), epoch, duration)
    third_body = third_body_section(root.table("third_body", None), epoch)
    ctx.srp = srp_section(root.table("srp", None), epoch)
    ctx.mu = gravity.mu if gravity.mu > 0.0 else EGM2008_GM
    ctx.orbit_mu = None if gravity.kind == "uniform" else gravity.mu  # a uniform field has no orbit
    forces = root.table("forces", {})
    for key in sorted(forces.data):  # reserved: no term beyond gravity (and its gradient torque) exists yet
        forces.fail(key, "unknown force term: the built-in terms are gravity ([gravity]) and its gradient "
                         "torque (gravity.gradient_torque), the drag of [atmosphere] with the objects' cd and "
                         "drag_area or aero tables, the Sun's and the Moon's gravity ([third_body]) and the "
                         "radiation pressure of [srp] with the objects' cr and srp_area; other terms cannot be "
                         "named in a scenario yet")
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
    manoeuvre_tables = root.tables("manoeuvres")
    root.finish()
    if not bodies and not populations:
        root.fail("", "needs at least one [[bodies]] or [[populations]] entry")
    _unique_names(root, bodies, populations)
    manoeuvres = manoeuvres_section(manoeuvre_tables, bodies, populations, duration, integ.backprop_check)
    return Scenario(ctx.source, text, overrides, name, epoch, ctx.frame, ctx.earth, gravity, duration, attitude,
                    seed, integ, collisions, output, bodies, populations, ctx.min_altitude, events,
                    atmosphere=ctx.atmosphere, third_body=third_body, srp=ctx.srp, manoeuvres=manoeuvres)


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
