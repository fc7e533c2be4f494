"""Scenario keys of the Sun, the Moon and the aero tables: the top-level ``epoch``, ``[third_body]``,
``[srp]``, per-object ``cr`` / ``srp_area`` and ``aero`` (a CSV table relative to the scenario file, or
constant coefficients). A scenario runs bit for bit as the simulation built through the API with the same
models and objects; the Sun and Moon run agrees with scipy's solve_ivp on the same equations with
astropy's Sun and Moon and the closed-form forces; a constant-CD aero table flies as the cannonball of
that Cd and area. Every bad key raises a ``ScenarioError`` naming the file, the dotted key and the
accepted range, at load time (before any run)."""

import datetime as dt
import math
import os
import shutil

import numpy as np
import pytest

from avid_warp import Body, Earth, EventLayer, GravityModel, Simulation, Sphere
from avid_warp.environment import (GM_MOON, GM_SUN, Aero, AeroCoefficients, AeroTable, ExponentialAtmosphere,
    SolarRadiationPressure, ThirdBodyGravity, body_positions)
from avid_warp.environment.ephemeris import AU
from avid_warp.frames import earth_rotation_angle
from avid_warp.generators import elements_to_cartesian
from avid_warp.scenario import ScenarioError, load_scenario, loads_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLE = os.path.join(ROOT, "assets", "aero", "sphere_cone_newtonian.csv")
EPOCH = dt.datetime(2026, 3, 20, 12, 0, 0, tzinfo=dt.timezone.utc)
BALL = (6.9e6, 0.001, math.radians(51.6), 0.3, 0.0, 0.0)  # a, e, i, raan, argp, nu of the ball

SUNMOON = """
epoch = 2026-03-20T12:00:00Z
duration = 1800.0
attitude = false

[integrator]
rtol = 1e-12
atol = 1e-8
exact = "off"

[third_body]

[srp]
model = "cannonball"
shadow = "conical"

[[bodies]]
name = "ball"
mass = 100.0
shape = {kind = "sphere", radius = 0.5}
state = {system = "KEPLER", a = 6.9e6, e = 0.001, i_deg = 51.6, raan = 0.3, argp = 0.0, nu = 0.0}
cr = 1.5
srp_area = 20.0

[[populations]]
name = "debris"
count = 3
mass = 1.0
shape = {kind = "sphere", radius = 0.05}
generator = {kind = "shell", alt_min = 500e3, alt_max = 700e3}
cr = [1.0, 1.3, 1.8]
"""

AERO = """
epoch = 2026-03-20T12:00:00Z
duration = 600.0
attitude = true

[integrator]
rtol = 1e-10
atol = 1e-6
exact = "off"

[atmosphere]
model = "exponential"

[[bodies]]
name = "rv"
mass = 100.0
shape = {kind = "cone", radius = 0.4, height = 1.8}
state = {system = "KEPLER", a = 6.62e6, e = 0.001, i_deg = 51.6, raan = 0.3, argp = 0.0, nu = 0.0}
omega = [0.0, 0.01, 0.0]
aero = {table = "tables/rv.csv", ref_area = 0.5, ref_length = 1.8, cop_body = [-0.14, 0, 0]}

[[bodies]]
name = "rv2"
mass = 80.0
shape = {kind = "cone", radius = 0.4, height = 1.8}
state = {system = "KEPLER", a = 6.63e6, e = 0.001, i_deg = 51.6, raan = 0.4, argp = 0.0, nu = 0.0}
aero = {table = "./tables/rv.csv", ref_area = 0.5}

[[populations]]
name = "debris"
count = 2
mass = 1.0
shape = {kind = "sphere", radius = 0.05}
generator = {kind = "shell", alt_min = 240e3, alt_max = 260e3}
aero = {cd = 2.2, ref_area = 0.05}
"""


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def aero_dir(tmp_path):
    """A scenario folder with the sphere-cone table at tables/rv.csv (relative to the scenario file)."""
    (tmp_path / "tables").mkdir(exist_ok=True)
    shutil.copy(TABLE, tmp_path / "tables" / "rv.csv")
    return tmp_path


def _kepler(*elements):
    r, v = elements_to_cartesian(*(np.array([x]) for x in elements), mu=GravityModel.point_mass().mu)
    return r[0], v[0]


def _api_sim(scenario, *, attitude=False, **models):
    earth = Earth(theta_epoch=earth_rotation_angle(EPOCH))
    assert scenario.earth.theta_epoch == earth.theta_epoch and scenario.epoch == EPOCH
    return Simulation("ECI", GravityModel.point_mass(), earth=earth, device="cpu", attitude=attitude, exact="off",
                      events=EventLayer(seed=0), epoch=EPOCH, **models)


# ---------------------------------------------------------------------------------------------
# [third_body], [srp], cr, srp_area


def test_sun_moon_scenario_runs_as_the_api_simulation():
    scenario = loads_scenario(SUNMOON)
    assert scenario.third_body == ThirdBodyGravity() and scenario.srp == SolarRadiationPressure()
    assert scenario.bodies[0].cr == 1.5 and scenario.populations[0].srp_area is None
    sim = scenario.build("cpu")
    assert sim.epoch == EPOCH
    np.testing.assert_array_equal(sim.population.numpy("obj_cr")[:4], [1.5, 1.0, 1.3, 1.8])
    np.testing.assert_array_equal(sim.population.numpy("obj_srp_area")[:4], [20.0, 0.01, 0.01, 0.01])  # A/m * m
    _, traj = scenario.run(sim)
    api = _api_sim(scenario, third_body=ThirdBodyGravity(), srp=SolarRadiationPressure())
    api.add(Body("ball", 100.0, shape=Sphere(0.5)), r=_kepler(*BALL)[0], v=_kepler(*BALL)[1], cr=1.5, srp_area=20.0)
    pop = scenario.populations[0]
    api.add_many(Body("debris", 1.0, shape=Sphere(0.05)), r=pop.r, v=pop.v, name="debris", cr=[1.0, 1.3, 1.8])
    np.testing.assert_array_equal(traj.position[-1], api.run(1800.0, rtol=1e-12, atol=1e-8).position[-1])


def test_string_epoch_is_the_toml_datetime():
    a = loads_scenario(SUNMOON)
    b = loads_scenario(SUNMOON.replace("epoch = 2026-03-20T12:00:00Z", 'epoch = "2026-03-20T12:00:00Z"'))
    assert a.epoch == b.epoch == EPOCH and a.earth.theta_epoch == b.earth.theta_epoch


def _reference(r0, v0, duration, cr, area_over_mass):
    """solve_ivp (DOP853, rtol 1e-12) of point-mass Earth + the Sun's and the Moon's direct and indirect
    terms (astropy's positions, splined every 60 s) + cannonball SRP without shadow (P = 4.56e-6 N/m^2 at
    1 AU, Montenbruck & Gill sec. 3.4.1)."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    nodes = np.arange(-120.0, duration + 121.0, 60.0)
    sun, moon = (CubicSpline(nodes, body_positions(EPOCH, nodes, b, "astropy")) for b in ("sun", "moon"))
    mu = GravityModel.point_mass().mu

    def rhs(t, y):
        r = y[:3]
        acc = -mu * r / np.linalg.norm(r) ** 3
        for s, gm in ((sun(t), GM_SUN), (moon(t), GM_MOON)):
            d = s - r
            acc += gm * (d / np.linalg.norm(d) ** 3 - s / np.linalg.norm(s) ** 3)
        d = sun(t) - r
        acc -= 4.56e-6 * (AU / np.linalg.norm(d)) ** 2 * cr * area_over_mass * d / np.linalg.norm(d)
        return np.concatenate([y[3:], acc])

    sol = solve_ivp(rhs, (0.0, duration), np.concatenate([r0, v0]), method="DOP853", rtol=1e-12, atol=1e-6)
    return sol.y[:3, -1]


def test_sun_moon_scenario_agrees_with_scipy_and_astropy():
    """Over one orbit (5400 s) the Sun, the Moon and the pressure (A/m 0.2 m^2/kg) move the ball by 35 m; the
    scenario's run is within 4 mm of the reference (the analytic series against astropy)."""
    pytest.importorskip("astropy")
    overrides = {"srp.shadow": "none", "duration": 5400.0, "output.record_every": 5400.0}
    _, traj = loads_scenario(SUNMOON, overrides=overrides).run(device="cpu")
    r0, v0 = _kepler(*BALL)
    ref = _reference(r0, v0, 5400.0, 1.5, 20.0 / 100.0)
    moved = np.linalg.norm(ref - _reference_free(r0, v0, 5400.0))
    assert 10.0 < moved < 100.0, moved
    assert np.linalg.norm(traj.position[-1, 0] - ref) < 1e-3 * moved


def _reference_free(r0, v0, duration):
    from scipy.integrate import solve_ivp

    mu = GravityModel.point_mass().mu
    sol = solve_ivp(lambda t, y: np.concatenate([y[3:], -mu * y[:3] / np.linalg.norm(y[:3]) ** 3]), (0.0, duration),
                    np.concatenate([r0, v0]), method="DOP853", rtol=1e-12, atol=1e-6)
    return sol.y[:3, -1]


def test_flat_plate_scenario_runs_as_the_api_simulation():
    """[srp] model = "flat_plate" with an offset (a torque: 6DOF), Moon only, per-object plate areas."""
    plate = {"model": "flat_plate", "shadow": "cylindrical", "normal_body": [0.0, 0.0, 2.0], "area": 3.0,
             "specular": 0.2, "diffuse": 0.3, "offset_body": [0.1, 0.0, 0.0]}
    text = SUNMOON.replace("cr = 1.5\n", "").replace("cr = [1.0, 1.3, 1.8]\n", "srp_area = [1.0, 2.0, 3.0]\n")
    overrides = {"srp": plate, "third_body": {"bodies": "moon", "step": 1800.0}, "attitude": True,
                 "duration": 600.0, "output.record_every": 600.0, "bodies[0].omega": [0.0, 0.01, 0.02]}
    scenario = loads_scenario(text, overrides=overrides)
    srp, third_body = SolarRadiationPressure(**plate), ThirdBodyGravity(bodies=("moon",), step=1800.0)
    assert scenario.srp == srp and scenario.third_body == third_body
    _, traj = scenario.run(device="cpu")
    api = _api_sim(scenario, attitude=True, third_body=third_body, srp=srp)
    r, v = _kepler(*BALL)
    api.add(Body("ball", 100.0, shape=Sphere(0.5)), r=r, v=v, omega=[0.0, 0.01, 0.02], srp_area=20.0)
    pop = scenario.populations[0]
    api.add_many(Body("debris", 1.0, shape=Sphere(0.05)), r=pop.r, v=pop.v, name="debris", srp_area=[1.0, 2.0, 3.0])
    ref = api.run(600.0, rtol=1e-12, atol=1e-8)
    np.testing.assert_array_equal(traj.position[-1], ref.position[-1])
    np.testing.assert_array_equal(traj.q[-1], ref.q[-1])


# ---------------------------------------------------------------------------------------------
# aero tables


def test_aero_scenario_runs_as_the_api_simulation_with_one_table_per_file(tmp_path):
    scenario = load_scenario(write(aero_dir(tmp_path), AERO))
    rv, rv2 = (b.aero for b in scenario.bodies)
    assert rv.table is rv2.table  # one AeroTable for the one file, named two ways
    assert rv.ref_length == 1.8 and rv2.ref_length == 1.0
    np.testing.assert_array_equal(rv.cop_body, [-0.14, 0.0, 0.0])
    sim = scenario.build("cpu")
    assert len(sim.aero.tables) == 2  # the file's table and the constants
    np.testing.assert_array_equal(sim.population.numpy("obj_aero_table")[:4], [0, 0, 1, 1])
    _, traj = scenario.run(sim)

    table = AeroTable.from_csv(str(tmp_path / "tables" / "rv.csv"))
    api = _api_sim(scenario, attitude=True, atmosphere=ExponentialAtmosphere())
    cone = Body("rv", 100.0, shape=scenario.bodies[0].body.shape)
    r, v = _kepler(6.62e6, 0.001, math.radians(51.6), 0.3, 0.0, 0.0)
    api.add(cone, r=r, v=v, omega=[0.0, 0.01, 0.0], aero=Aero(table, 0.5, ref_length=1.8, cop_body=(-0.14, 0, 0)))
    r, v = _kepler(6.63e6, 0.001, math.radians(51.6), 0.4, 0.0, 0.0)
    api.add(Body("rv2", 80.0, shape=scenario.bodies[1].body.shape), r=r, v=v, aero=Aero(table, 0.5))
    pop = scenario.populations[0]
    api.add_many(Body("debris", 1.0, shape=Sphere(0.05)), r=pop.r, v=pop.v, name="debris",
                 aero=Aero(AeroCoefficients(cd=2.2), ref_area=0.05))
    ref = api.run(600.0, rtol=1e-10, atol=1e-6)
    np.testing.assert_array_equal(traj.position[-1], ref.position[-1])
    np.testing.assert_array_equal(traj.q[-1], ref.q[-1])


def test_constant_aero_coefficients_fly_as_the_cannonball(tmp_path):
    """aero = {cd = 2.2, ref_area = 0.05} is the cannonball of Cd 2.2 and 0.05 m^2 (tests/test_drag.py checks
    that one against scipy), to rounding, and the drag moved the debris."""
    _, table = load_scenario(write(aero_dir(tmp_path), AERO)).run(device="cpu")
    text = AERO.replace("aero = {cd = 2.2, ref_area = 0.05}", "cd = 2.2\ndrag_area = 0.05")
    _, ball = load_scenario(write(tmp_path, text, "ball.toml")).run(device="cpu")
    _, free = load_scenario(write(tmp_path, text, "free.toml"), overrides={"populations[0].drag_area": 0.0}
                            ).run(device="cpu")
    moved = np.linalg.norm(ball.position[-1, 2:] - free.position[-1, 2:], axis=-1)
    assert np.all(moved > 1.0), moved
    assert np.max(np.linalg.norm(table.position[-1, 2:] - ball.position[-1, 2:], axis=-1)) < 1e-6 * moved.min()


# ---------------------------------------------------------------------------------------------
# bad keys: file, key and accepted range, before any run

BAD_SUNMOON = [
    ({"third_body.bodies": ["sun", "jupiter"]}, "third_body.bodies", "subset of ['sun', 'moon']"),
    ({"third_body.bodies": ["sun", "sun"]}, "third_body.bodies", "each once"),
    ({"third_body.bodies": 3}, "third_body.bodies", "subset of ['sun', 'moon']"),
    ({"third_body.ephemeris": "jpl"}, "third_body.ephemeris", "['analytic', 'astropy']"),
    ({"third_body.step": 10.0}, "third_body.step", "in [60, 86400] s"),
    ({"third_body.step": "1h"}, "third_body.step", "must be a number in [60, 86400] s"),
    ({"third_body.mu_sun": 0.0}, "third_body.mu_sun", "in (0, 1e+21] m^3/s^2"),
    ({"third_body.mu_moon": -1.0}, "third_body.mu_moon", "in (0, 1e+21] m^3/s^2"),
    ({"third_body.astropy_ephemeris": "de440"}, "third_body.astropy_ephemeris", "ephemeris = 'astropy' only"),
    ({"third_body.sun": True}, "third_body.sun", "unknown key (accepted here: astropy_ephemeris, bodies"),
    ({"srp.model": "box_wing"}, "srp.model", "['cannonball', 'flat_plate']"),
    ({"srp.shadow": "dual_cone"}, "srp.shadow", "['none', 'cylindrical', 'conical']"),
    ({"srp.cr": 3.0}, "srp.cr", "in [0, 2.5]"),
    ({"srp.area_over_mass": 0.0}, "srp.area_over_mass", "in (0, 100] m^2/kg"),
    ({"srp.area": 2.0}, "srp.area", "applies to model = 'flat_plate' only"),
    ({"srp.colour": 2.0}, "srp.colour", "unknown key (accepted here: area_over_mass, cr, model, shadow)"),
    ({"srp": {"model": "flat_plate", "cr": 1.2}}, "srp.cr", "applies to model = 'cannonball' only"),
    ({"srp": {"model": "flat_plate", "area": 0.0}}, "srp.area", "in (0, 10000] m^2"),
    ({"srp": {"model": "flat_plate", "specular": 1.2}}, "srp.specular", "in [0, 1]"),
    ({"srp": {"model": "flat_plate", "specular": 0.6, "diffuse": 0.6}}, "srp.specular", "must be <= 1"),
    ({"srp": {"model": "flat_plate", "normal_body": [0.0, 0.0, 0.1]}}, "srp.normal_body", "norm in [0.5, 2]"),
    ({"srp": {"model": "flat_plate", "normal_body": [1.0, 0.0]}}, "srp.normal_body", "an array of 3 numbers"),
    ({"srp": {"model": "flat_plate", "offset_body": [2e3, 0.0, 0.0]}}, "srp.offset_body", "norm <= 1000"),
    ({"bodies[0].cr": 2.6}, "bodies[0].cr", "in [0, 2.5]"),
    ({"bodies[0].cr": [1.0]}, "bodies[0].cr", "must be a number in [0, 2.5]"),
    ({"bodies[0].srp_area": -1.0}, "bodies[0].srp_area", "in [0, 1e+06] m^2"),
    ({"populations[0].cr": [1.0, 1.0]}, "populations[0].cr", "one per object (3), got 2"),
    ({"populations[0].srp_area": [1.0, 2.0, 2e6]}, "populations[0].srp_area", "[2] must be in [0, 1e+06] m^2"),
    ({"srp": {"model": "flat_plate"}}, "bodies[0].cr", "cannonball's coefficient"),
    ({"epoch": "20 March 2026"}, "epoch", "ISO 8601 UTC date-time (e.g. 2024-03-20T12:00:00Z)"),
    ({"forces.srp": {}}, "forces.srp", "[srp] with the objects' cr and srp_area"),
]


@pytest.mark.parametrize("overrides, key, fragment", BAD_SUNMOON,
                         ids=[f"{i}-{b[1]}" for i, b in enumerate(BAD_SUNMOON)])
def test_bad_sun_moon_keys_name_the_file_key_and_range(tmp_path, overrides, key, fragment):
    path = write(tmp_path, SUNMOON)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides=overrides)
    assert info.value.key == key, str(info.value)
    assert str(info.value).startswith(f"{path}: {key}: ") and fragment in str(info.value), str(info.value)


SUN_MOON_TABLES = ('[third_body]\n', '[srp]\nmodel = "cannonball"\nshadow = "conical"\n')
PER_OBJECT_SRP = ("cr = 1.5\nsrp_area = 20.0\n", "cr = [1.0, 1.3, 1.8]\n")


def _without(text, *parts):
    for part in parts:
        assert part in text
        text = text.replace(part, "")
    return text


@pytest.mark.parametrize("table", ["third_body", "srp"])
def test_sun_and_moon_need_the_epoch(tmp_path, table):
    gone = SUN_MOON_TABLES[1] if table == "third_body" else SUN_MOON_TABLES[0]
    text = _without(SUNMOON, "epoch = 2026-03-20T12:00:00Z\n", gone, *PER_OBJECT_SRP)
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key == table
    assert str(info.value).startswith(f"{path}: {table}: needs the top-level epoch (UTC, e.g. epoch = 2026-"), \
        str(info.value)


def test_cr_and_srp_area_need_srp(tmp_path):
    path = write(tmp_path, _without(SUNMOON, SUN_MOON_TABLES[1]))
    with pytest.raises(ScenarioError, match=r"s.toml: bodies\[0\].cr: needs an \[srp\] table"):
        load_scenario(path)
    path = write(tmp_path, _without(SUNMOON, SUN_MOON_TABLES[1], "cr = 1.5\n", PER_OBJECT_SRP[1]))
    with pytest.raises(ScenarioError, match=r"s.toml: bodies\[0\].srp_area: > 0 needs an \[srp\] table"):
        load_scenario(path)
    plain = load_scenario(path, overrides={"bodies[0].srp_area": 0.0})  # 0: no pressure, nothing missing
    assert plain.srp is None and plain.third_body == ThirdBodyGravity()


BAD_AERO = [
    ({"bodies[0].aero.ref_area": 0.0}, "bodies[0].aero.ref_area", "in (0, 1e+06] m^2"),
    ({"bodies[0].aero.ref_area": "big"}, "bodies[0].aero.ref_area", "must be a number in (0, 1e+06] m^2"),
    ({"bodies[0].aero.ref_length": 2e4}, "bodies[0].aero.ref_length", "in (0, 10000] m"),
    ({"bodies[0].aero.cop_body": [0.0, 0.0]}, "bodies[0].aero.cop_body", "an array of 3 numbers [m]"),
    ({"bodies[0].aero.cop_body": [2e4, 0.0, 0.0]}, "bodies[0].aero.cop_body", "each in [-10000, 10000]"),
    ({"bodies[0].aero.cd": 1.0}, "bodies[0].aero.cd", "give either table = \"file.csv\" or constant coefficients"),
    ({"bodies[0].aero.colour": 1}, "bodies[0].aero.colour", "unknown key (accepted here: cd, cl, cl_roll, cm, cn"),
    ({"bodies[0].aero.table": "tables/none.csv"}, "bodies[0].aero.table", "file not found: 'tables/none.csv'"),
    ({"bodies[0].aero.table": 5}, "bodies[0].aero.table", "must be a string"),
    ({"bodies[0].aero": 1.2}, "bodies[0].aero", "must be a table"),
    ({"bodies[0].aero": {"ref_area": 1.0}}, "bodies[0].aero.table", "is required: a CSV coefficient table"),
    ({"bodies[0].aero": {"ref_area": 1.0}}, "bodies[0].aero.table", "each in [-1000, 1000]"),
    ({"populations[0].aero.cd": 2e3}, "populations[0].aero.cd", "in [-1000, 1000]"),
    ({"populations[0].aero.cl_roll": "x"}, "populations[0].aero.cl_roll", "must be a number in [-1000, 1000]"),
    ({"bodies[0].drag_area": 0.5}, "bodies[0].aero", "give aero (a coefficient table) or drag_area > 0"),
    ({"populations[0].drag_area": [0.0, 0.1]}, "populations[0].aero", "not both: populations[0].drag_area"),
]


@pytest.mark.parametrize("overrides, key, fragment", BAD_AERO, ids=[f"{i}-{b[1]}" for i, b in enumerate(BAD_AERO)])
def test_bad_aero_keys_name_the_file_key_and_range(tmp_path, overrides, key, fragment):
    path = write(aero_dir(tmp_path), AERO)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides=overrides)
    assert info.value.key == key, str(info.value)
    assert str(info.value).startswith(f"{path}: {key}: ") and fragment in str(info.value), str(info.value)


def test_aero_needs_an_atmosphere(tmp_path):
    path = write(aero_dir(tmp_path), AERO.replace('[atmosphere]\nmodel = "exponential"\n', ""))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key == "bodies[0].aero"
    assert str(info.value).startswith(f"{path}: bodies[0].aero: needs an [atmosphere] table (model = \"exponential\"")


@pytest.mark.parametrize("content, fragment", [
    ("", "no header line"),
    ("mach [-],alpha [deg]\n1.5,0\n", "no coefficient column"),
    ("mach,CD [-]\n1.5,1.0\n", "column 1 'mach' needs its unit in brackets"),
    ("mach [-],CD [-]\n1.5,one\n", "rv.csv:2: column 2 'CD [-]' must be a number"),
    ("mach [-],CD [-]\n200,1.0\n", "rv.csv:2: column 1 'mach [-]' must be in [0, 100]"),
    ("mach [-],alpha [deg],CD [-]\n1.5,0,1.0\n1.5,10,1.1\n3.0,0,1.0\n", "not a full regular grid"),
    ("mach [-],CD [-]\n1.5,1.0\n1.5,1.1\n", "duplicate grid node"),
    ("mach [-],CD [-],CX [-]\n1.5,1.0,0.0\n", "column 3 'CX' is neither an axis"),
])
def test_a_malformed_aero_table_is_refused_before_the_run(tmp_path, content, fragment):
    aero_dir(tmp_path)
    (tmp_path / "tables" / "rv.csv").write_text(content)
    path = write(tmp_path, AERO)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key == "bodies[0].aero.table"
    message = str(info.value)
    assert message.startswith(f"{path}: bodies[0].aero.table: malformed coefficient table: ") and fragment in message, \
        message
    assert str(tmp_path / "tables" / "rv.csv") in message


def test_shipped_reentry_capsule_scenario_uses_every_new_section():
    scenario = load_scenario(os.path.join(ROOT, "assets", "scenarios", "reentry_capsule.toml"))
    capsule, satellite = scenario.bodies
    np.testing.assert_array_equal(capsule.aero.table.values, AeroTable.from_csv(TABLE).values)
    assert capsule.aero.cop_body[0] < 0.0 and capsule.drag_area == 0.0  # behind the centre of mass: stable
    assert scenario.populations[0].aero.table.coefficient("CD") == 1.2
    assert scenario.third_body.bodies == ("sun", "moon") and scenario.srp.model == "cannonball"
    assert satellite.cr == 1.4 and satellite.srp_area == 6.0 and scenario.epoch == EPOCH
