"""Scenario sections: one parser per table of a scenario file ([earth], [gravity], [integrator],
[collisions], [output], [[bodies]] with their shapes and states, [[populations]] and their generators).

Each parser takes a ``_Table`` (``avid_warp.scenario.schema``) and returns SI values or a spec of
``avid_warp.scenario.specs`` (re-exported by ``avid_warp.scenario``); the file format is described in
``avid_warp.scenario``'s docstring.
"""

import inspect
import math
import os

import numpy as np

from .. import shapes
from ..bodies import Body
from ..collision.contact import EnergyLoss
from ..collision.screen import CollisionConfig
from ..collision.step import Cascade
from ..constants import EARTH_OMEGA, EGM2008_GM, WGS84_B
from ..coords import convert, SYSTEMS
from ..device import pick_device
from ..dynamics.gravity import GravityModel, MAX_DEGREE
from ..dynamics.integrators import DOP853, RK4
from ..dynamics.stiff import Rosenbrock
from ..dynamics.surface import check_orbits, check_positions
from ..frames import Earth, earth_rotation_angle
from ..generators import elements_to_cartesian, leo_shell
from ..population import check_memory
from ..sim import Simulation
from ..validation import QUATERNION_UNIT_TOL
from .aero import aero_key
from .environment import drag_keys, srp_keys
from .manoeuvres import propellant_keys
from .schema import _REQUIRED, _range_text, config_from_table, warn_renamed_key
from .specs import (COLLISION_INTERVAL, OUTPUT_SYSTEMS, SHAPE_KEYS, BodySpec, CollisionSpec, EventsSpec,
    IntegratorSpec, OutputSpec, PopulationSpec)

# angular components of each coordinate system's position (for the `_deg` keys)
_ANGLES = {"SPH": (1, 2), "CYL": (1,), "RAE": (1, 2), "LLA": (0, 1)}


def _min_altitude(root):
    """``min_altitude`` [m]: a number >= -WGS84_B (the Earth's centre is the lowest geodetic altitude) or
    false (no check); default 0 m, the ellipsoid."""
    what = f"a number [m]{_range_text(-WGS84_B, None, False, 'm')} or false (no check)"
    value = root.raw("min_altitude", 0.0)
    if value is False:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        root.fail("min_altitude", f"must be {what}, got {value!r}", True)
    if not math.isfinite(value):
        root.fail("min_altitude", f"must be finite: {what}, got {value!r}")
    if value < -WGS84_B:
        root.fail("min_altitude", f"must be {what}, got {value!r}")
    return float(value)


def _surface(table, key, r, v, suborbital, names):
    """ScenarioError at ``key`` when a state is below the minimum altitude or (unless ``suborbital``) on an
    orbit that reaches below it: the test ``Simulation.add`` applies, run here so the run never starts."""
    ctx = table.ctx
    try:  # positions first (no opt-in helps there), then the orbits, each with its own scenario hint
        check_positions(r, min_altitude=ctx.min_altitude, names=names)
    except ValueError as exc:
        table.fail(key, f"{exc} (in the scenario: the top-level min_altitude [m], false for no check)")
    if suborbital:
        return
    try:
        check_orbits(r, v, frame=ctx.frame, earth_omega=float(ctx.earth.omega), mu=ctx.orbit_mu,
                     min_altitude=ctx.min_altitude, names=names)
    except ValueError as exc:
        table.fail(key, f"{exc} (in the scenario: suborbital = true in {table.path})")


def _events(table):
    spec = EventsSpec(reentry_altitude=table.number("reentry_altitude", None, lo=0.0, unit="m"))
    table.finish()
    return spec


def _earth(table, epoch):
    """[earth]: model = "simple" (default: rotating, omega) or "iers" (ECI = GCRF, ECF = ITRF; needs the
    epoch; optional eop = a finals2000A file relative to the scenario file, node_step [s])."""
    model = table.string("model", "simple", choices=("simple", "iers"))
    if model == "iers":
        return _iers_earth(table, epoch)
    rotating = table.boolean("rotating", True)
    theta = 0.0 if epoch is None else earth_rotation_angle(epoch)
    if not rotating:
        table.finish()
        return Earth.non_rotating(theta)
    omega = table.number("omega", EARTH_OMEGA, lo=0.0, lo_open=True, unit="rad/s")
    table.finish()
    return Earth(omega=omega, theta_epoch=theta)


def _iers_earth(table, epoch):
    from ..earth_orientation import IersEarth  # lazy: pyerfa and the EOP file only for model = "iers"
    from ..iers import EarthOrientation  # lazy: as above

    for key in ("rotating", "omega"):
        if table.has(key):
            table.fail(key, 'is not accepted with model = "iers" (the IERS Earth rotates at the rate of its '
                            'Earth orientation data); accepted here: model, eop, node_step')
    if epoch is None:
        table.fail("model", 'model = "iers" needs the top-level epoch (UTC), e.g. epoch = 2026-03-01T05:17:00Z')
    eop = None
    if table.has("eop"):
        path = table.path_to_file("eop")
        try:
            eop = EarthOrientation.from_finals(path)
        except (ValueError, OSError, UnicodeDecodeError) as exc:
            table.fail("eop", f"not a readable IERS finals2000A file ({exc})")
    step = table.number("node_step", 1800.0, lo=60.0, hi=3600.0, unit="s")
    table.finish()
    if not (86400.0 / step).is_integer():
        table.fail("node_step", f"must divide a day (86400 s), e.g. 900, 1800 or 3600, got {step!r}")
    try:
        return IersEarth(epoch, eop, node_step=step)
    except ValueError as exc:
        table.fail("eop" if eop is not None else "model", str(exc))


_GRAVITY_KEYS = {"point": ("mu",), "zonal": ("degree", "model"), "uniform": ("g", "down_ecf", "down_site"),
                 "harmonics": ("degree", "order", "model", "symmetric")}


def _gravity(table):
    kind = table.string("kind", "point", choices=tuple(_GRAVITY_KEYS))
    torque = table.boolean("gradient_torque", False)
    models = ("EGM2008", "EGM96")
    if kind == "point":
        model = GravityModel.point_mass(table.number("mu", EGM2008_GM, lo=0.0, lo_open=True, unit="m^3/s^2"),
                                        gradient_torque=torque)
    elif kind == "zonal":
        model = GravityModel.zonal(table.integer("degree", lo=2, hi=MAX_DEGREE),
                                   model=table.string("model", "EGM2008", choices=models, upper=True),
                                   gradient_torque=torque)
    elif kind == "harmonics":
        degree = table.integer("degree", lo=0, hi=MAX_DEGREE)
        order = table.integer("order", degree, lo=0, hi=degree)
        model = GravityModel.harmonics(degree, order, model=table.string("model", "EGM2008", choices=models,
                                                                         upper=True),
                                       symmetric=table.boolean("symmetric", False), gradient_torque=torque)
    else:
        model = GravityModel.uniform(table.number("g", 9.80665, lo=0.0, unit="m/s^2"),
                                     down_ecf=_down(table), gradient_torque=torque)
    table.finish(allowed=("kind", "gradient_torque") + _GRAVITY_KEYS[kind]
                 + (("down_site_deg",) if kind == "uniform" else ()))
    return model


def _down(table):
    """Direction of the uniform field in ECF: ``down_ecf``, or minus the geodetic up of ``down_site``."""
    has_site = table.has("down_site") or table.has("down_site_deg")
    if table.has("down_ecf") and has_site:
        table.fail("down_ecf", "give either down_ecf or down_site(_deg), not both")
    if has_site:
        lat, lon, _ = _site_lla(table, "down_site")
        return -np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)])
    down = table.array("down_ecf", (3,), np.array([0.0, 0.0, -1.0]))
    if not np.linalg.norm(down) > 0.0:
        table.fail("down_ecf", f"must be a non-zero direction, got {down.tolist()}")
    return down


def _site_lla(table, name):
    """(lat [rad], lon [rad], h [m]) of a ``name`` / ``name_deg`` triple."""
    if table.has(name) and table.has(name + "_deg"):
        table.fail(name, f"give either {name} [rad] or {name}_deg [deg], not both")
    deg = table.has(name + "_deg")
    table.used.update((name, name + "_deg"))
    lla = table.array(name + "_deg" if deg else name, (3,), unit="deg, deg, m" if deg else "rad, rad, m").copy()
    if deg:
        lla[:2] = np.radians(lla[:2])
    if abs(lla[0]) > 0.5 * math.pi:
        table.fail(name + ("_deg" if deg else ""), f"latitude must be in [-90, 90] deg, got {lla.tolist()}")
    return lla


_SIM_DEFAULTS = {name: p.default for name, p in inspect.signature(Simulation).parameters.items()}
"""The ``Simulation`` keyword defaults (rotation, exact, rotation_substep): a scenario's defaults are the API's.
The choices of rotation / exact are restated here until sim.py exposes them as constants."""


def _integrator(table):
    method = table.string("method", "dop853", choices=("dop853", "rk4", "rosenbrock"))
    if method == "rk4":
        integ = config_from_table(table, RK4, keys=("dt",))
    else:  # dt is the largest step, as make_integrator maps it
        integ = config_from_table(table, DOP853 if method == "dop853" else Rosenbrock,
                                  keys=("rtol", "atol", "dt", "max_steps"), rename={"dt": "h_max"})
    backprop = table.number("backprop_check", None, lo=0.0, lo_open=True, unit="m")
    if backprop is not None and method != "dop853":
        table.fail("backprop_check", "needs method = 'dop853'")
    spec = IntegratorSpec(integ, backprop,
                          table.string("rotation", _SIM_DEFAULTS["rotation"], choices=("auto", "split", "coupled")),
                          table.string("exact", _SIM_DEFAULTS["exact"], choices=("auto", "off")),
                          table.number("rotation_substep", _SIM_DEFAULTS["rotation_substep"], lo=0.0, lo_open=True,
                                       unit="rad"),
                          table.string("attitude_coordinates", _SIM_DEFAULTS["attitude_coordinates"],
                                       choices=("quaternion", "euler321")))
    table.finish()
    return spec


_COLLISION_KEYS = ("interval", "margin", "mode", "conjunction_threshold", "samples", "refine", "edges", "overlap")
"""Keys of [collisions] that are ``CollisionConfig`` fields (same names)."""


def _collisions(table):
    """[collisions]: ``enabled``, the ``CollisionConfig`` fields (``_COLLISION_KEYS``), ``energy_loss`` (the
    fixed fraction, or a table of ``EnergyLoss`` fields) and ``cascade`` (true, or a table of ``Cascade``
    fields; ``cascade_lc_min`` is ``Cascade.lc_min``). Defaults and checks are the API's."""
    enabled = table.boolean("enabled", False)
    config = config_from_table(table, CollisionConfig, keys=_COLLISION_KEYS,
                               defaults={"interval": COLLISION_INTERVAL})
    if isinstance(table.raw("energy_loss", None), dict):
        sub = table.table("energy_loss")
        energy_loss = config_from_table(sub, EnergyLoss)
        sub.finish()
    else:
        energy_loss = config_from_table(table, EnergyLoss, keys=("energy_loss",), rename={"energy_loss": "fraction"})
    cascade = None
    value = table.raw("cascade", False)
    if isinstance(value, dict):
        if table.has("cascade_lc_min"):
            table.fail("cascade_lc_min", "give either cascade_lc_min or cascade = {lc_min = ...}, not both")
        sub = table.table("cascade")
        cascade = config_from_table(sub, Cascade)
        sub.finish()
    else:
        on = table.boolean("cascade", False)
        lc_min = config_from_table(table, Cascade, keys=("cascade_lc_min",), rename={"cascade_lc_min": "lc_min"})
        cascade = lc_min if on else None
    table.finish()
    return CollisionSpec(enabled, config, energy_loss, cascade)


def _multiple(a, b):
    """Whether a is a whole multiple of b (> 0), to the tolerance Simulation.run uses."""
    k = round(a / b)
    return k >= 1 and abs(k * b - a) <= 1e-9 * a


_USD_EXTENSIONS = (".usd", ".usda", ".usdc")


def _output(table, duration, integ, ctx, name):
    path = table.string("path", f"{name}.h5")
    every = table.number("record_every", abs(duration), lo=0.0, lo_open=True, unit="s")
    if not _multiple(abs(duration), every):
        table.fail("record_every", f"must divide the duration ({duration} s) into whole intervals, got {every} s")
    dt = getattr(integ.integrator, "dt", None)
    if dt is not None and not _multiple(every, dt):
        table.fail("record_every", f"must be a whole multiple of the RK4 step integrator.dt ({dt} s), got {every} s")
    system = table.string(table.renamed("frame", "system"), ctx.frame, choices=OUTPUT_SYSTEMS, upper=True)
    options = _system_options(table, system) or None  # site / face of the ENU- and FACE-based systems
    usd = table.string("usd", None)
    if usd is not None and os.path.splitext(usd)[1].lower() not in _USD_EXTENSIONS:
        table.fail("usd", f"must end in one of {list(_USD_EXTENSIONS)}, got {usd!r}")
    chunk = table.integer("chunk_times", 64, lo=1)
    compression = table.string("compression", "none", choices=("none", "gzip", "lzf"))
    table.finish()
    return OutputSpec(path, every, system, usd, chunk, None if compression == "none" else compression, options)


# ---------------------------------------------------------------------------------------------
# bodies, shapes and states


def _shape(table):
    kind = table.string("kind", choices=tuple(SHAPE_KEYS))
    if kind == "mesh":
        path = table.path_to_file("file")
        table.finish()
        try:
            return shapes.Mesh(path)
        except (ValueError, TypeError) as exc:
            table.fail("file", str(exc))
    values = [table.number(k, lo=0.0, lo_open=True, unit="m") for k in SHAPE_KEYS[kind]]
    table.finish()
    cls = {"sphere": shapes.Sphere, "ellipsoid": shapes.Ellipsoid, "cylinder": shapes.Cylinder,
           "cone": shapes.Cone, "box": shapes.Box}[kind]
    return cls(*values)


def _make_body(table, name):
    mass = table.number("mass", lo=0.0, lo_open=True, unit="kg")
    shape = _shape(table.table("shape"))
    inertia = None
    if table.has("inertia"):
        value = table.raw("inertia")
        shape_ = (3, 3) if isinstance(value, list) and value and isinstance(value[0], list) else (3,)
        inertia = table.array("inertia", shape_, unit="kg m^2")
    points = table.array("surface_points", (-1, 3), None, unit="m")
    try:
        return Body(name, mass, shape, inertia=inertia, surface_points=points)
    except (ValueError, TypeError) as exc:
        table.fail("inertia" if inertia is not None else "", str(exc))


def _body(table):
    name = table.string("name")
    body = _make_body(table, name)
    r, v, system = _state(table.table("state"))
    q = _quaternion(table, table.renamed("quaternion", "q"), (4,))
    omega = _rates(table, table.renamed("omega_body", "omega", deg=True), (3,))
    suborbital = table.boolean("suborbital", False)
    cd, drag_area = drag_keys(table)
    cr, srp_area = srp_keys(table)
    aero = aero_key(table, drag_area)
    propellant, dry_inertia = propellant_keys(table, body)
    table.finish()
    _surface(table, "state", r[None], v[None], suborbital, lambda i: name)
    return BodySpec(body, r, v, q, omega, system, suborbital, cd, drag_area, cr, srp_area, aero, propellant,
                    dry_inertia)


def _quaternion(table, name, shape):
    default = np.array([0.0, 0.0, 0.0, 1.0])
    q = table.array(name, shape, None)
    if q is None:
        return default
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(np.abs(norm - 1.0) > QUATERNION_UNIT_TOL):
        table.fail(name, f"must be a unit quaternion (x, y, z, w) (| |q| - 1 | <= {QUATERNION_UNIT_TOL}), "
                         f"got |q| = {float(np.max(norm)):.9g}")
    return q / norm


def _rates(table, name, shape):
    """Body rates [rad/s] from ``name`` or ``name_deg`` [deg/s] (default zero)."""
    if table.has(name) and table.has(name + "_deg"):
        table.fail(name, f"give either {name} [rad/s] or {name}_deg [deg/s], not both")
    table.used.update((name, name + "_deg"))
    if table.has(name + "_deg"):
        return np.radians(table.array(name + "_deg", shape, unit="deg/s"))
    return table.array(name, shape, np.zeros(3), unit="rad/s")


def _state(table):
    """(r, v) (3,) in the simulation frame at t = 0, and the system name, of a ``state`` table."""
    ctx = table.ctx
    system = table.string("system", choices=tuple(SYSTEMS) + ("KEPLER",), upper=True)
    if system == "KEPLER":
        r_eci, v_eci = _kepler(table)
        rows = np.concatenate([r_eci, v_eci])
        src, options = "ECI", {}
    else:
        pos = _component_array(table, "position", system, required=True)
        vel = _component_array(table, "velocity", system, required=False)
        rows = np.concatenate([pos, vel])
        src, options = system, _system_options(table, system)
    table.finish()
    if src == ctx.frame:
        return rows[:3].copy(), rows[3:].copy(), system  # no round trip through ECF: keep the digits
    try:
        out = convert(rows, src, ctx.frame, t=0.0, earth=ctx.earth, **options)
    except (ValueError, TypeError) as exc:
        table.fail("", f"cannot convert this {system} state to {ctx.frame}: {exc}")
    return out[:3], out[3:], system


def _component_array(table, name, system, required):
    """Position or velocity (3,) of ``system``: SI, or with angular components in degrees for ``name_deg``."""
    angles = _ANGLES.get(system.split("_")[0], ())
    if table.has(name) and table.has(name + "_deg"):
        table.fail(name, f"give either {name} (SI, rad) or {name}_deg (angles in deg), not both")
    table.used.update((name, name + "_deg"))
    if table.has(name + "_deg"):
        if not angles:
            table.fail(name + "_deg", f"system {system} has no angular components: use {name}")
        arr = table.array(name + "_deg", (3,)).copy()
        arr[list(angles)] = np.radians(arr[list(angles)])
        return arr
    return table.array(name, (3,), _REQUIRED if required else np.zeros(3))


def _system_options(table, system):
    base = SYSTEMS[system][0]
    if base == "ENU":
        return {"site": _site_lla(table, "site")}
    if base == "FACE":
        face = table.table("face")
        r = face.array("r_ecf", (3,), unit="m")
        q = _quaternion(face, "q_face_to_ecf", (4,))
        face.finish()
        return {"face": (r, q)}
    return {}


def _kepler(table):
    """Inertial (r, v) of classical elements (the gravity model's GM unless ``mu`` is given)."""
    a = table.number("a", lo=0.0, lo_open=True, unit="m")
    e = table.number("e", lo=0.0)
    if e >= 1.0:
        table.fail("e", f"must be in [0, 1) (elliptic orbits), got {e!r}")
    inc = table.angle("i", lo=0.0, hi=math.pi)
    raan, argp, nu = (table.angle(k) for k in ("raan", "argp", "nu"))
    mu = table.number("mu", table.ctx.mu, lo=0.0, lo_open=True, unit="m^3/s^2")
    r, v = elements_to_cartesian(*(np.array([x]) for x in (a, e, inc, raan, argp, nu)), mu=mu)
    return r[0], v[0]


# ---------------------------------------------------------------------------------------------
# populations


def _population(table, seed, index, before):
    """The population of ``table`` (``before``: objects listed ahead of it, for the memory check)."""
    ctx = table.ctx
    name = table.string("name")
    body = _make_body(table, name)
    pop_seed = table.integer("seed", None, lo=0)
    entropy = [seed, index] if pop_seed is None else [pop_seed]
    suborbital = table.boolean("suborbital", False)
    gen = table.table("generator")
    kind = gen.string("kind", choices=("cloud", "shell", "file"))
    count_needed = kind != "file"
    count = table.integer("count", _REQUIRED if count_needed else None, lo=1)
    if count is not None:
        _check_memory(table, "count", before + count, before)  # before any array of it is generated
    extra = {}
    if kind == "cloud":
        r, v = _cloud(gen, count, np.random.default_rng(entropy + [0]))
    elif kind == "shell":
        r, v = _shell(gen, count, entropy + [0])
        r, v = _to_frame(r, v, "ECI", ctx)
    else:
        r, v, extra, system = _read_population_file(gen)
        if count is not None:
            if count > r.shape[0]:
                table.fail("count", f"must be <= the {r.shape[0]} rows of {gen.data['file']!r}, got {count}")
            r, v = r[:count], v[:count]
            extra = {k: a[:count] for k, a in extra.items()}
        else:
            _check_memory(gen, "file", before + r.shape[0], before)
        try:
            r, v = _to_frame(r, v, system, ctx)
        except (ValueError, TypeError) as exc:
            gen.fail("file", f"cannot convert its {system} rows to {ctx.frame}: {exc}")
    gen.finish()
    n = r.shape[0]
    q, omega = _population_attitudes(table, n, extra, np.random.default_rng(entropy + [1]))
    cd, drag_area = drag_keys(table, n)
    cr, srp_area = srp_keys(table, n)
    aero = aero_key(table, drag_area)
    propellant, dry_inertia = propellant_keys(table, body, n)
    table.finish()
    _surface(table, "generator", r, v, suborbital, lambda i: f"{name}_{i}" if n > 1 else name)
    return PopulationSpec(name, body, kind, _frozen(r), _frozen(v), _frozen(q), _frozen(omega), suborbital, cd,
                          drag_area, cr, srp_area, aero, propellant, dry_inertia)


def _check_memory(table, key, n_total, before):
    """ScenarioError at ``key``, with the numbers, when ``n_total`` objects will not fit in memory on the
    scenario's device (``avid_warp.population.check_memory``)."""
    device = pick_device(table.ctx.device)  # a bad device name is its own error, not a memory one
    try:
        check_memory(n_total, device=device, what="the scenario's objects")
    except ValueError as exc:
        listed = f" ({before} listed before this population)" if before else ""
        table.fail(key, f"too many objects{listed}: {exc}")


def _frozen(arr):
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    arr.setflags(write=False)
    return arr


def _to_frame(r, v, src, ctx):
    if src == ctx.frame:
        return r, v
    rows = convert(np.concatenate([r, v], axis=1), src, ctx.frame, t=0.0, earth=ctx.earth)
    return rows[:, :3], rows[:, 3:]


def _cloud(gen, n, rng):
    """Isotropic normal spread (sigma_position [m], sigma_velocity [m/s] per axis) about a parent state."""
    r0, v0, _ = _state(gen.table("parent"))
    s_r = gen.number("sigma_position", lo=0.0, unit="m")
    s_v = gen.number("sigma_velocity", lo=0.0, unit="m/s")
    r = rng.standard_normal((n, 3))  # positions first, then velocities: the draws' order is the seed's
    r *= s_r
    r += r0  # in place: the same products and sums as r0 + s_r * draws, without two temporaries
    v = rng.standard_normal((n, 3))
    v *= s_v
    v += v0
    return r, v


def _shell(gen, n, entropy):
    alt_min = gen.number("alt_min", 300e3, lo=0.0, lo_open=True, unit="m")
    alt_max = gen.number("alt_max", 1200e3, lo=alt_min, unit="m")
    ecc_max = gen.number("ecc_max", 0.01, lo=0.0, hi=0.5)
    return leo_shell(n, seed=entropy, alt_min=alt_min, alt_max=alt_max, ecc_max=ecc_max, mu=gen.ctx.mu)


_CSV_COLUMNS = {"position": ("x", "y", "z"), "velocity": ("vx", "vy", "vz"),
                "q": ("qx", "qy", "qz", "qw"), "omega": ("wx", "wy", "wz")}
"""Arrays of a population file (.npz names) and their .csv columns."""

_RENAMED_ARRAYS = {"quaternion": "q", "omega_body": "omega"}
"""Deprecated .npz array names (old -> new): read with a warning."""


def _read_population_file(gen):
    """(r, v, {q, omega}, system) of a .npz or .csv population file."""
    path = gen.path_to_file("file")
    system = gen.string("system", gen.ctx.frame, choices=tuple(SYSTEMS), upper=True)
    if SYSTEMS[system][0] in ("ENU", "FACE"):
        gen.fail("system", f"population files need a system without site or face, got {system!r}")
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".npz":
            with np.load(path, allow_pickle=False) as f:
                arrays = {k: np.asarray(f[k], dtype=np.float64) for k in f.files}
        elif ext == ".csv":
            arrays = _read_csv(path)
        else:
            gen.fail("file", f"must be a .npz or .csv file, got {os.path.basename(path)!r}")
    except (OSError, ValueError, KeyError) as exc:
        gen.fail("file", f"could not be read: {exc}")
    _rename_arrays(gen, arrays, path)
    unknown = sorted(set(arrays) - set(_CSV_COLUMNS))
    if unknown:
        gen.fail("file", f"has unknown array(s) {unknown} (accepted: {list(_CSV_COLUMNS)})")
    for key in ("position", "velocity"):
        if key not in arrays:
            gen.fail("file", f"must hold {key!r} (N, 3)")
    n = arrays["position"].shape[0]
    for key, arr in arrays.items():
        want = (n, len(_CSV_COLUMNS[key]))
        if arr.shape != want or n == 0:
            gen.fail("file", f"array {key!r} must have shape {want} (N >= 1), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            gen.fail("file", f"array {key!r} holds non-finite values")
    extra = {k: arrays[k] for k in ("q", "omega") if k in arrays}
    return arrays["position"], arrays["velocity"], extra, system


def _rename_arrays(gen, arrays, path):
    """Old .npz array names (``_RENAMED_ARRAYS``) read as the new ones, with a warning naming the file;
    both spellings of one array: ScenarioError."""
    for old, new in _RENAMED_ARRAYS.items():
        if old not in arrays:
            continue
        what = f"{gen.key('file')} ({os.path.basename(path)})"
        if new in arrays:
            gen.fail("file", f"has both {new!r} and its deprecated old name {old!r}: keep only {new!r}")
        warn_renamed_key(gen.ctx.source, f"array {old!r} of {what}", f"{new!r}")
        arrays[new] = arrays.pop(old)


def _read_csv(path):
    with open(path, encoding="utf-8") as fh:
        header = [h.strip() for h in fh.readline().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.shape[1] != len(header):
        raise ValueError(f"{len(header)} header names but {data.shape[1]} columns")
    index = {h: i for i, h in enumerate(header)}
    known = {c for cols in _CSV_COLUMNS.values() for c in cols}
    if set(header) - known:
        raise ValueError(f"unknown column(s) {sorted(set(header) - known)} (accepted: {sorted(known)})")
    out = {}
    for key, cols in _CSV_COLUMNS.items():
        present = [c in index for c in cols]
        if any(present) and not all(present):
            raise ValueError(f"columns {list(cols)} must all be present or all absent")
        if all(present):
            out[key] = data[:, [index[c] for c in cols]]
    return out


def _population_attitudes(table, n, extra, rng):
    """Quaternions (n, 4) and body rates (n, 3) [rad/s]: from the file, or drawn (seeded)."""
    random_q = table.boolean("random_attitude", False)
    sigma = table.angle("omega_sigma", None, lo=0.0, per="/s")
    if "q" in extra:
        if random_q:
            table.fail("random_attitude", "conflicts with the file's q array")
        q = extra["q"]
        norm = np.linalg.norm(q, axis=1, keepdims=True)
        if np.any(np.abs(norm - 1.0) > 1e-6):
            table.fail("generator.file", "q rows must be unit quaternions (x, y, z, w)")
        q = q / norm
    elif random_q:
        q = rng.standard_normal((n, 4))  # isotropic in R^4: uniform rotations once normalised
        q /= np.linalg.norm(q, axis=1, keepdims=True)
    else:
        q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    if "omega" in extra:
        if sigma is not None:
            table.fail("omega_sigma", "conflicts with the file's omega array")
        omega = extra["omega"]
    else:
        omega = rng.standard_normal((n, 3))
        omega *= 0.0 if sigma is None else sigma
    return q, omega
