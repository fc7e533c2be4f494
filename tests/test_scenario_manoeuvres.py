"""Scenario propulsion keys: per-object ``propellant`` / ``dry_inertia`` and ``[[manoeuvres]]`` (impulses, and
finite burns from a CSV profile relative to the scenario file, inline rows or a constant thrust with a
duration). A scenario with both kinds runs bit for bit as the simulation built through the API with the same
objects and burns; a constant-thrust burn and an impulse agree with scipy's DOP853 on the same equations
(thrust / m(t), m linear in t; the impulse rotated from VNB) and the propellant with the rocket equation; the
shipped Hohmann scenario ends on the closed-form circular orbit. Every bad key, a missing or malformed profile,
a target that names no object or one without propellant, overlapping burns and a shortage of propellant raise
a ``ScenarioError`` naming the file and the key (and the CSV's line) at load time, before any run."""

import dataclasses
import math
import os

import numpy as np
import pytest

from avid_warp import Body, Box, Earth, EventLayer, GravityModel, Simulation, Sphere
from avid_warp.constants import EGM2008_GM
from avid_warp.generators import elements_to_cartesian
from avid_warp.propulsion import G0, FiniteBurn, ImpulsiveBurn, ThrustProfile
from avid_warp.scenario import ManoeuvreSpec, ScenarioError, load_scenario, loads_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAT = (7.0e6, 0.001, math.radians(51.6), 0.3, 0.0, 0.0)  # a, e, i, raan, argp, nu

BOOST = """# a small motor: thrust and mass flow, linear between the nodes
time [s], thrust [N], mass_flow [kg/s]
0, 0, 0
5, 20, 0.01
40, 15, 0.008
60, 0, 0
"""

SCENARIO = """
duration = 900.0
attitude = true

[integrator]
rtol = 1e-10
atol = 1e-6

[[bodies]]
name = "sat"
mass = 500.0
shape = {kind = "box", lx = 1.0, ly = 2.0, lz = 3.0}
state = {system = "KEPLER", a = 7.0e6, e = 0.001, i_deg = 51.6, raan = 0.3, argp = 0.0, nu = 0.0}
omega = [0.0, 0.0, 0.01]
propellant = 120.0
dry_inertia = [450.0, 350.0, 170.0]

[[populations]]
name = "cubes"
count = 3
mass = 12.0
shape = {kind = "box", lx = 0.2, ly = 0.2, lz = 0.3}
generator = {kind = "shell", alt_min = 500e3, alt_max = 700e3}
omega_sigma = 0.01
propellant = [2.0, 0.0, 3.0]

[[manoeuvres]]
target = "sat"
kind = "impulse"
time = 120.0
delta_v = [4.0, 0.0, 0.5]
frame = "VNB"
isp = 300.0

[[manoeuvres]]
target = ["cubes_0", 3]
kind = "finite"
start = 300.0
profile = "thrust/boost.csv"
direction = [0.0, 1.0, 0.0]
frame = "RTN"

[[manoeuvres]]
target = "sat"
kind = "finite"
time = 400.0
thrust = 400.0
duration = 120.0
thrust_point_body = [0.0, 0.01, 0.0]
isp = 310.0
"""


def scenario_dir(tmp_path, boost=BOOST):
    (tmp_path / "thrust").mkdir(exist_ok=True)
    (tmp_path / "thrust" / "boost.csv").write_text(boost)
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    return str(path)


def _kepler(*elements):
    r, v = elements_to_cartesian(*(np.array([x]) for x in elements), mu=EGM2008_GM)
    return r[0], v[0]


def _api_sim(scenario, tmp_path):
    """SCENARIO built through the API: the same objects, propellant and burns."""
    sim = Simulation("ECI", GravityModel.point_mass(), earth=Earth(), device="cpu", attitude=True,
                     events=EventLayer(seed=0))
    r, v = _kepler(*SAT)
    sim.add(Body("sat", 500.0, shape=Box(1.0, 2.0, 3.0)), r=r, v=v, omega=[0.0, 0.0, 0.01], propellant=120.0,
            dry_inertia=[450.0, 350.0, 170.0])
    pop = scenario.populations[0]
    sim.add_many(Body("cubes", 12.0, shape=Box(0.2, 0.2, 0.3)), r=pop.r, v=pop.v, q=pop.q, omega=pop.omega,
                 name="cubes", propellant=[2.0, 0.0, 3.0])
    sim.add_burn([0], ImpulsiveBurn([4.0, 0.0, 0.5], time=120.0, frame="VNB", isp=300.0))
    boost = ThrustProfile.from_csv(str(tmp_path / "thrust" / "boost.csv"))
    sim.add_burn([1, 3], FiniteBurn(boost, 300.0, direction=(0.0, 1.0, 0.0), frame="RTN"))
    steady = ThrustProfile([0.0, 120.0], thrust=[400.0, 400.0])
    sim.add_burn([0], FiniteBurn(steady, 400.0, thrust_point_body=(0.0, 0.01, 0.0), isp=310.0))
    return sim


def test_manoeuvre_scenario_runs_as_the_api_simulation(tmp_path):
    scenario = load_scenario(scenario_dir(tmp_path))
    sat, cubes = scenario.bodies[0], scenario.populations[0]
    assert sat.propellant == 120.0 and sat.dry_inertia.tolist() == [450.0, 350.0, 170.0]
    assert cubes.propellant.tolist() == [2.0, 0.0, 3.0] and cubes.dry_inertia is None
    assert [m.objects for m in scenario.manoeuvres] == [(0,), (1, 3), (0,)]
    assert [m.key for m in scenario.manoeuvres] == ["manoeuvres[0]", "manoeuvres[1]", "manoeuvres[2]"]
    sim, traj = scenario.run(device="cpu")
    ref_sim = _api_sim(scenario, tmp_path)
    ref = ref_sim.run(900.0, rtol=1e-10, atol=1e-6)
    for name in ("position", "velocity", "q", "omega"):
        np.testing.assert_array_equal(getattr(traj, name)[-1], getattr(ref, name)[-1], err_msg=name)
    log, ref_log = sim.burn_log(), ref_sim.burn_log()
    assert log["obj"].tolist() == [0, 1, 3, 0] and not np.any(log["truncated"])
    for key in ("t_start", "t_end", "propellant", "delta_v", "mass_after"):
        np.testing.assert_array_equal(log[key], ref_log[key], err_msg=key)
    # the impulse's propellant is the rocket equation's; the CSV's mass flow integrates to 0.42 kg
    dv = math.hypot(4.0, 0.5)
    assert log["propellant"][0] == pytest.approx(500.0 * (1.0 - math.exp(-dv / (G0 * 300.0))), rel=1e-12)
    assert log["propellant"][1:3] == pytest.approx([0.42, 0.42], rel=1e-12)
    assert log["propellant"][3] == pytest.approx(400.0 * 120.0 / (G0 * 310.0), rel=1e-12)


def test_constant_thrust_rows_and_csv_are_the_same_burn(tmp_path):
    """thrust = 400 with duration = 120, thrust = [[0, 400], [120, 400]], a CSV of those rows and a CSV in
    minutes and kilonewtons (its units header converts) are one burn: bit-identical runs."""
    path = scenario_dir(tmp_path)
    (tmp_path / "steady.csv").write_text("time [s],thrust [N]\n0,400\n120,400\n")
    (tmp_path / "steady_min.csv").write_text("# the same motor\ntime [min],thrust [kN]\n0,0.4\n2,0.4\n")
    steady = {"target": "sat", "kind": "finite", "time": 400.0, "thrust_point_body": [0.0, 0.01, 0.0], "isp": 310.0}
    forms = [{}, {"manoeuvres[2]": {**steady, "thrust": [[0.0, 400.0], [120.0, 400.0]]}},
             {"manoeuvres[2]": {**steady, "profile": "steady.csv"}},
             {"manoeuvres[2]": {**steady, "profile": "steady_min.csv"}}]
    finals = []
    for overrides in forms:
        scenario = load_scenario(path, overrides=overrides)
        profile = scenario.manoeuvres[2].burn.profile
        np.testing.assert_array_equal(profile.time, [0.0, 120.0])
        np.testing.assert_array_equal(profile.value, [400.0, 400.0])
        _, traj = scenario.run(device="cpu")
        finals.append(np.concatenate([traj.position[-1], traj.q[-1]], axis=1))
    for other in finals[1:]:
        np.testing.assert_array_equal(other, finals[0])


PHYSICS = """
duration = 600.0
attitude = false

[integrator]
rtol = 1e-12
atol = 1e-9

[[bodies]]
name = "sat"
mass = 500.0
shape = {kind = "sphere", radius = 1.0}
state = {system = "KEPLER", a = 7.0e6, e = 0.001, i_deg = 51.6, raan = 0.3, argp = 0.0, nu = 0.0}
propellant = 100.0

[[manoeuvres]]
target = 0
kind = "finite"
time = 100.0
thrust = 400.0
duration = 120.0
direction = [0.0, 0.6, 0.8]
frame = "inertial"
isp = 310.0

[[manoeuvres]]
target = "sat"
kind = "impulse"
time = 400.0
delta_v = [3.0, -1.0, 2.0]
isp = 300.0
"""


def _scipy_reference():
    """solve_ivp (DOP853, rtol 1e-13) of point-mass gravity + T d / (m0 - mdot (t - 100)) over [100, 220] s,
    then v += the VNB impulse at 400 s (V along v, N along r x v, B = V x N) with the mass of the rocket
    equation; returns (position at 600 s, mass after the burn, mass after the impulse)."""
    from scipy.integrate import solve_ivp

    mu, thrust, mdot = EGM2008_GM, 400.0, 400.0 / (G0 * 310.0)
    d = np.array([0.0, 0.6, 0.8])

    def rhs(t, y, on):
        acc = -mu * y[:3] / np.linalg.norm(y[:3]) ** 3
        if on:
            acc = acc + thrust * d / (500.0 - mdot * (t - 100.0))
        return np.concatenate([y[3:], acc])

    def leg(y, t0, t1, on=False):
        return solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-13, atol=1e-9, args=(on,)).y[:, -1]

    y = leg(np.concatenate(_kepler(*SAT)), 0.0, 100.0)
    y = leg(leg(y, 100.0, 220.0, True), 220.0, 400.0)
    r, v = y[:3], y[3:]
    big_v = v / np.linalg.norm(v)
    big_n = np.cross(r, v) / np.linalg.norm(np.cross(r, v))
    y[3:] = v + np.column_stack([big_v, big_n, np.cross(big_v, big_n)]) @ np.array([3.0, -1.0, 2.0])
    m1 = 500.0 - mdot * 120.0
    return leg(y, 400.0, 600.0)[:3], m1, m1 * math.exp(-math.sqrt(14.0) / (G0 * 300.0))


def test_burns_agree_with_scipy_and_the_rocket_equation():
    """The two burns move the satellite by 44 km over 600 s; the scenario's run is within 1e-5 m of scipy's
    (measured: 4e-7 m), and the burn log's masses and delta-vs are the closed forms."""
    sim, traj = loads_scenario(PHYSICS).run(device="cpu")
    ref, m_burn, m_impulse = _scipy_reference()
    _, free = loads_scenario(PHYSICS.split("[[manoeuvres]]")[0]).run(device="cpu")
    moved = np.linalg.norm(free.position[-1, 0] - ref)
    assert moved > 1e3, moved
    assert np.linalg.norm(traj.position[-1, 0] - ref) < 1e-5
    log = sim.burn_log()
    assert log["mass_after"] == pytest.approx([m_burn, m_impulse], rel=1e-12)
    # delta-v of a constant-Isp burn: the rocket equation
    assert log["delta_v"][0] == pytest.approx(G0 * 310.0 * math.log(500.0 / m_burn), rel=1e-12)
    assert log["delta_v"][1] == pytest.approx(math.sqrt(14.0), rel=1e-12)


def test_truncate_cuts_the_burn_to_the_propellant():
    """propellant 10 kg, if_short = "truncate": the 15.8 kg burn ends after 10 kg / mdot, at the dry mass."""
    overrides = {"bodies[0].propellant": 12.0, "manoeuvres[0].if_short": "truncate", "manoeuvres[1].delta_v":
                 [0.0, 0.0, 0.0], "manoeuvres[1].isp": 300.0}
    scenario = loads_scenario(PHYSICS, overrides=overrides)
    assert scenario.manoeuvres[0].if_short == "truncate"
    sim, _ = scenario.run(device="cpu")
    log = sim.burn_log()
    mdot = 400.0 / (G0 * 310.0)
    assert log["truncated"].tolist() == [True, False]
    assert log["t_end"][0] - log["t_start"][0] == pytest.approx(12.0 / mdot, rel=1e-9)
    assert log["mass_after"][0] == pytest.approx(488.0, rel=1e-12)


def test_targets_name_bodies_populations_objects_and_indices(tmp_path):
    path = scenario_dir(tmp_path)
    cases = [("sat", (0,)), ("cubes_2", (3,)), ([3, "sat", "cubes_0"], (3, 0, 1)), (0, (0,))]
    for target, objects in cases:
        scenario = load_scenario(path, overrides={"manoeuvres[1].target": target})
        assert scenario.manoeuvres[1].objects == objects, target
    single = load_scenario(path, overrides={"populations[0].count": 1, "populations[0].propellant": 1.0,
                                            "manoeuvres[1].target": "cubes"})
    assert single.manoeuvres[1].objects == (1,)  # a population of one is its name, as in the simulation
    sim = single.build("cpu")
    assert sim.population.index_of("cubes") == 1
    every = load_scenario(path, overrides={"populations[0].propellant": 3.0, "manoeuvres[1].target": "cubes"})
    assert every.manoeuvres[1].objects == (1, 2, 3)
    assert load_scenario(path, overrides={"manoeuvres[0].frame": "vnb"}).manoeuvres[0].burn.frame == "VNB"


def test_build_names_the_manoeuvre_of_an_add_burn_error(tmp_path):
    scenario = load_scenario(scenario_dir(tmp_path))
    bad = dataclasses.replace(scenario, manoeuvres=(ManoeuvreSpec("manoeuvres[0]", (2,), scenario.manoeuvres[0].burn),))
    with pytest.raises(ScenarioError) as info:
        bad.build("cpu")
    assert info.value.key == "manoeuvres[0]" and "no propellant model" in str(info.value)
    assert str(info.value).startswith(f"{scenario.source}: manoeuvres[0]: the burn could not be scheduled")


# ---------------------------------------------------------------------------------------------
# bad keys: file, key and accepted range, before any run

_STEADY = {"target": "sat", "kind": "finite", "time": 400.0, "isp": 310.0}
BAD = [
    ({"bodies[0].propellant": 500.0}, "bodies[0].propellant", "must be in [0, mass) kg: less than the mass 500 kg"),
    ({"bodies[0].propellant": -1.0}, "bodies[0].propellant", "in [0, 1e+09] kg"),
    ({"bodies[0].propellant": "lots"}, "bodies[0].propellant", "must be a number in [0, 1e+09] kg"),
    ({"populations[0].propellant": [1.0, 2.0]}, "populations[0].propellant", "one per object (3), got 2"),
    ({"populations[0].propellant": [1.0, 2.0, 12.0]}, "populations[0].propellant", "[2] must be in [0, mass) kg"),
    ({"bodies[0].dry_inertia": [600.0, 350.0, 170.0]}, "bodies[0].dry_inertia",
     "must be 3 principal moments in [0, the body's inertia [541.667, 416.667, 208.333]] kg m^2"),
    ({"bodies[0].dry_inertia": [1.0, 2.0]}, "bodies[0].dry_inertia", "an array of 3 numbers [kg m^2]"),
    ({"populations[0].dry_inertia": [[0.05, 0.05, 0.05]] * 2}, "populations[0].dry_inertia", "got shape (2, 3)"),
    ({"populations[0].dry_inertia": [[0.05, 0.05, 0.05]] * 2 + [[0.05, 0.05, 1.0]]}, "populations[0].dry_inertia",
     "[2] must be 3 principal moments in [0, the body's inertia [0.13, 0.13, 0.08]] kg m^2, got [0.05, 0.05, 1.0]"),
    ({"bodies[0].propellant": 0.0}, "bodies[0].dry_inertia", "needs propellant > 0 [kg]"),
    ({"manoeuvres": 5}, "manoeuvres", "must be an array of tables ([[manoeuvres]])"),
    ({"manoeuvres[0].kind": "coast"}, "manoeuvres[0].kind", "must be one of ['impulse', 'finite']"),
    ({"manoeuvres[0].time": -5.0}, "manoeuvres[0].time", "must be >= 0 s"),
    ({"manoeuvres[0].time": "noon"}, "manoeuvres[0].time", "must be a number >= 0 s"),
    ({"manoeuvres[0].start": 10.0}, "manoeuvres[0].start", "give either time or start"),
    ({"manoeuvres[0]": {"target": "sat", "kind": "impulse", "delta_v": [1.0, 0.0, 0.0], "isp": 300.0}},
     "manoeuvres[0].time", "is required (a number [s] >= 0"),
    ({"manoeuvres[0].delta_v": [1.0, 2.0]}, "manoeuvres[0].delta_v", "an array of 3 numbers [m/s]"),
    ({"manoeuvres[0].delta_v": [3e4, 0.0, 0.0]}, "manoeuvres[0].delta_v", "norm <= 20000 m/s"),
    ({"manoeuvres[0].isp": 0.5}, "manoeuvres[0].isp", "in [1, 100000] s"),
    ({"manoeuvres[0]": {"target": "sat", "kind": "impulse", "time": 1.0, "delta_v": [1.0, 0.0, 0.0]}},
     "manoeuvres[0].isp", "is required for an impulse (a number in [1, 100000] s"),
    ({"manoeuvres[0].frame": "LVLH"}, "manoeuvres[0].frame", "must be one of ['body', 'inertial', 'RTN', 'VNB']"),
    ({"manoeuvres[0].frame": 3}, "manoeuvres[0].frame", "must be one of ['body', 'inertial', 'RTN', 'VNB']"),
    ({"manoeuvres[0].thrust": 10.0}, "manoeuvres[0].thrust", "applies to kind = 'finite' only"),
    ({"manoeuvres[0].if_short": "maybe"}, "manoeuvres[0].if_short", "['error', 'truncate']"),
    ({"manoeuvres[0].colour": 1}, "manoeuvres[0].colour", "unknown key (accepted here: delta_v, frame, if_short, isp"),
    ({"manoeuvres[0]": {"kind": "impulse", "time": 1.0, "delta_v": [1.0, 0.0, 0.0], "isp": 300.0}},
     "manoeuvres[0].target", "is required (a body or population name, an object name or index"),
    ({"manoeuvres[0].target": "nobody"}, "manoeuvres[0].target",
     "names no object: 'nobody' (bodies and populations: ['sat', 'cubes']"),
    ({"manoeuvres[0].target": "cubes_7"}, "manoeuvres[0].target", "names no object: 'cubes_7'"),
    ({"manoeuvres[0].target": ["sat", 0]}, "manoeuvres[0].target[1]", "names object 0 ('sat') a second time"),
    ({"manoeuvres[0].target": 9}, "manoeuvres[0].target", "object index must be in [0, 4)"),
    ({"manoeuvres[0].target": [1, -1]}, "manoeuvres[0].target[1]", "object index must be in [0, 4)"),
    ({"manoeuvres[0].target": []}, "manoeuvres[0].target", "must name at least one object"),
    ({"manoeuvres[0].target": 1.5}, "manoeuvres[0].target", "must be a name (a string) or an object index"),
    ({"manoeuvres[0].target": "cubes_1"}, "manoeuvres[0].target",
     "object 2 ('cubes_1') has no propellant: give populations[0].propellant [kg] > 0"),
    ({"manoeuvres[0].target": "cubes"}, "manoeuvres[0].target", "object 2 ('cubes_1') has no propellant"),
    ({"manoeuvres[1].profile": "thrust/none.csv"}, "manoeuvres[1].profile", "file not found: 'thrust/none.csv'"),
    ({"manoeuvres[1].thrust": 5.0}, "manoeuvres[1].thrust", "conflicts with profile: a finite burn takes exactly one"),
    ({"manoeuvres[1].duration": 10.0}, "manoeuvres[1].duration", "a profile's last time is its length"),
    ({"manoeuvres[1].delta_v": [1.0, 0.0, 0.0]}, "manoeuvres[1].delta_v", "applies to kind = 'impulse' only"),
    ({"manoeuvres[1].direction": [0.0, 0.0, 0.0]}, "manoeuvres[1].direction", "must be a non-zero direction"),
    ({"manoeuvres[1].thrust_point_body": [2e4, 0.0, 0.0]}, "manoeuvres[1].thrust_point_body", "norm <= 10000 m"),
    ({"manoeuvres[2].thrust": 0.0}, "manoeuvres[2].thrust", "in (0, 1e+09] N"),
    ({"manoeuvres[2].thrust": 2e9}, "manoeuvres[2].thrust", "in (0, 1e+09] N"),
    ({"manoeuvres[2].duration": 0.0}, "manoeuvres[2].duration", "in (0, 1e+08] s"),
    ({"manoeuvres[2]": {**_STEADY, "thrust": 400.0}}, "manoeuvres[2].duration", "is required"),
    ({"manoeuvres[2]": _STEADY}, "manoeuvres[2].profile", "is required: a finite burn takes exactly one of profile"),
    ({"manoeuvres[2]": {**_STEADY, "thrust": 1.0, "acceleration": 1.0, "duration": 1.0}}, "manoeuvres[2].acceleration",
     "conflicts with thrust"),
    ({"manoeuvres[2].thrust": [[0.0, 1.0], [10.0, 1.0]]}, "manoeuvres[2].duration", "the rows' last time"),
    ({"manoeuvres[2]": {**_STEADY, "thrust": [[5.0, 1.0], [10.0, 1.0]]}}, "manoeuvres[2].thrust",
     "thrust rows: time [s] must start at 0"),
    ({"manoeuvres[2]": {**_STEADY, "thrust": [[0.0, 1.0], [0.0, 1.0]]}}, "manoeuvres[2].thrust", "strictly increasing"),
    ({"manoeuvres[2]": {**_STEADY, "thrust": [[0.0, -1.0], [10.0, 1.0]]}}, "manoeuvres[2].thrust",
     "thrust rows: thrust must be in [0, 1e+09], got"),
    ({"manoeuvres[2]": {**_STEADY, "thrust": [[0.0, 1.0, 2.0, 3.0]]}}, "manoeuvres[2].thrust",
     "must be a number [N] (with duration) or rows [t s, T N] or [t s, T N, mass_flow kg/s]"),
    ({"manoeuvres[2]": {**_STEADY, "thrust": [[0.0, 1.0], [1.0, 2.0, 3.0]]}}, "manoeuvres[2].thrust", "ragged"),
    ({"manoeuvres[2]": {**_STEADY, "acceleration": [[0.0, 1.0, 0.1], [1.0, 1.0, 0.1]]}},
     "manoeuvres[2].acceleration", "rows [t s, a m/s^2]"),
    ({"manoeuvres[2]": {**_STEADY, "acceleration": 2e4, "duration": 1.0}}, "manoeuvres[2].acceleration",
     "in (0, 10000] m/s^2"),
    ({"manoeuvres[2].isp": None}, "manoeuvres[2].isp", "must be a number in [1, 100000] s"),
    ({"manoeuvres[2]": {**_STEADY, "isp": 0.1}}, "manoeuvres[2].isp", "in [1, 100000] s"),
    ({"manoeuvres[2]": {"target": "sat", "kind": "finite", "time": 400.0, "thrust": 4.0, "duration": 1.0}},
     "manoeuvres[2].isp", "is required (a number in [1, 100000] s) unless the thrust gives the mass flow"),
    ({"manoeuvres[2].time": 100.0}, "manoeuvres[2].time",
     "overlaps burn 0 over [120, 120] s (one burn at a time) (burn 0 is manoeuvres[0])"),
    ({"manoeuvres[2].time": 330.0, "manoeuvres[2].target": "cubes_2", "manoeuvres[2].thrust": 1.0},
     "manoeuvres[2].time", "(burn 2 is manoeuvres[1])"),
    ({"bodies[0].propellant": 10.0}, "manoeuvres[2]",
     "would use 15.7892 kg of propellant after the earlier burns, but 9.31537 kg are left"),
    ({"bodies[0].propellant": 10.0}, "manoeuvres[2]",
     "(in the scenario: bodies[0].propellant [kg], or if_short = \"truncate\" in manoeuvres[2])"),
    ({"duration": -900.0}, "duration", "must be > 0 s with [[manoeuvres]] (burns are not reversible)"),
    ({"integrator.backprop_check": 1.0}, "integrator.backprop_check", "cannot be used with [[manoeuvres]]"),
]


@pytest.mark.parametrize("overrides, key, fragment", BAD, ids=[f"{i}-{b[1]}" for i, b in enumerate(BAD)])
def test_bad_keys_name_the_file_key_and_range(tmp_path, overrides, key, fragment):
    path = scenario_dir(tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides=overrides)
    assert info.value.key == key, str(info.value)
    assert str(info.value).startswith(f"{path}: {key}: ") and fragment in str(info.value), str(info.value)


@pytest.mark.parametrize("content, fragment", [
    ("", "boost.csv: no header line"),
    ("# only a comment\n", "no header line"),
    ("time [s], force [N]\n0,1\n1,1\n", "boost.csv:1: column 2 'force [N]' must be one of time"),
    ("time [s], thrust [lbf]\n0,1\n1,1\n", "boost.csv:1: column 2 'thrust' needs its unit in brackets"),
    ("# motor\ntime [s], thrust [N]\n0,1\n1,x\n", "boost.csv:4: column 2 'thrust [N]' must be a number, got 'x'"),
    ("time [s], thrust [N]\n0,1\n0,1\n", "boost.csv:3: time must be strictly increasing"),
    ("time [s], thrust [N]\n0,1,2\n", "boost.csv:2: 3 values, the header has 2 columns"),
    ("time [s], thrust [N]\n1,1\n2,1\n", "time [s] must start at 0"),
    ("time [s], thrust [N]\n", "no data rows after the header (line 1)"),
])
def test_a_malformed_profile_is_refused_before_the_run(tmp_path, content, fragment):
    path = scenario_dir(tmp_path, boost=content)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key == "manoeuvres[1].profile"
    message = str(info.value)
    assert message.startswith(f"{path}: manoeuvres[1].profile: malformed thrust profile: ") and fragment in message, \
        message
    assert str(tmp_path / "thrust" / "boost.csv") in message


# ---------------------------------------------------------------------------------------------
# the shipped scenario


def test_shipped_orbit_raise_ends_on_the_hohmann_orbit():
    """assets/scenarios/orbit_raise.toml: a Hohmann transfer 400 -> 800 km (point-mass Earth): after the
    second impulse the satellite is on the closed-form circular orbit (radius within 5 cm, speed within
    5e-5 m/s; measured 1.6 mm and 1.5e-6 m/s; the file's delta-vs are the closed form to 1e-6 m/s), and the
    cubesat's finite burn used the rocket equation's propellant for its 118 N s."""
    path = os.path.join(ROOT, "assets", "scenarios", "orbit_raise.toml")
    scenario = load_scenario(path)
    r1, r2 = 6378137.0 + 400e3, 6378137.0 + 800e3
    a = 0.5 * (r1 + r2)
    dv1 = math.sqrt(EGM2008_GM / r1) * (math.sqrt(r2 / a) - 1.0)
    dv2 = math.sqrt(EGM2008_GM / r2) * (1.0 - math.sqrt(r1 / a))
    first, second, deorbit = scenario.manoeuvres
    assert first.burn.delta_v.tolist() == pytest.approx([dv1, 0.0, 0.0], abs=1e-6)
    assert second.burn.delta_v.tolist() == pytest.approx([dv2, 0.0, 0.0], abs=1e-6)
    assert second.burn.start - first.burn.start == pytest.approx(math.pi * math.sqrt(a ** 3 / EGM2008_GM), abs=1e-3)
    sim, traj = scenario.run(device="cpu")
    after = traj.t >= second.burn.start
    radius = np.linalg.norm(traj.position[after, 0], axis=-1)
    speed = np.linalg.norm(traj.velocity[after, 0], axis=-1)
    assert np.all(np.abs(radius - r2) < 0.05), np.abs(radius - r2).max()
    assert np.all(np.abs(speed - math.sqrt(EGM2008_GM / r2)) < 5e-5)
    log = sim.burn_log()
    cube = log["obj"] == 1
    assert log["propellant"][cube] == pytest.approx([118.0 / (G0 * deorbit.burn.isp)], rel=1e-12)
