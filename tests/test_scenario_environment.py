"""Scenario keys of the space environment: ``[atmosphere]`` (exponential, NRLMSIS with indices or a
space-weather file) and the per-object ``cd`` / ``drag_area``. A scenario with drag runs bit for bit as
the simulation built through the API with the same models and objects (and the drag visibly moves it);
every bad key raises a ``ScenarioError`` naming the file, the dotted key and the accepted range."""

import datetime as dt
import math

import numpy as np
import pytest

from avid_warp import Body, Earth, EventLayer, GravityModel, Simulation, Sphere
from avid_warp.environment import ExponentialAtmosphere, MsisAtmosphere
from avid_warp.frames import earth_rotation_angle
from avid_warp.generators import elements_to_cartesian
from avid_warp.scenario import ScenarioError, load_scenario, loads_scenario

EPOCH = dt.datetime(2026, 3, 20, 6, 0, 0, tzinfo=dt.timezone.utc)
GRID = {"altitude_min": 150e3, "altitude_max": 500e3, "altitude_step": 10e3, "time_step": 21600.0}
"""A coarse NRLMSIS grid (fast to sample) for the comparisons; the same on both sides."""

BASE = """
epoch = 2026-03-20T06:00:00Z
duration = 1800.0
attitude = false

[integrator]
rtol = 1e-10
atol = 1e-6
exact = "off"

[atmosphere]
model = "exponential"

[[bodies]]
name = "ball"
mass = 100.0
shape = {kind = "sphere", radius = 0.5}
state = {system = "KEPLER", a = 6.65e6, e = 0.001, i_deg = 51.6, raan = 0.3, argp = 0.0, nu = 0.0}
cd = 2.3
drag_area = 2.0

[[populations]]
name = "debris"
count = 3
mass = 1.0
shape = {kind = "sphere", radius = 0.05}
generator = {kind = "shell", alt_min = 250e3, alt_max = 350e3}
cd = 2.2
drag_area = [0.01, 0.05, 0.2]
"""

WEATHER = "date,f107,f107a,ap\n2026-03-20,150,150,15\n2026-03-21,180,155,30\n"


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _ball_state():
    r, v = elements_to_cartesian(*(np.array([x]) for x in (6.65e6, 0.001, math.radians(51.6), 0.3, 0.0, 0.0)),
                                 mu=GravityModel.point_mass().mu)
    return r[0], v[0]


def _api_sim(scenario, atmosphere):
    """The scenario's run built through the API: same Earth, gravity, objects and drag keys."""
    earth = Earth(theta_epoch=earth_rotation_angle(EPOCH))
    assert scenario.earth.theta_epoch == earth.theta_epoch
    sim = Simulation("ECI", GravityModel.point_mass(), earth=earth, device="cpu", attitude=False, exact="off",
                     atmosphere=atmosphere, events=EventLayer(seed=0))
    r, v = _ball_state()
    sim.add(Body("ball", 100.0, shape=Sphere(0.5)), r=r, v=v, cd=2.3, drag_area=2.0)
    pop = scenario.populations[0]
    sim.add_many(Body("debris", 1.0, shape=Sphere(0.05)), r=pop.r, v=pop.v, name="debris", cd=2.2,
                 drag_area=[0.01, 0.05, 0.2])
    return sim


def _final(sim, duration=1800.0):
    return sim.run(duration, rtol=1e-10, atol=1e-6).position[-1]


def test_exponential_drag_scenario_runs_as_the_api_simulation():
    scenario = loads_scenario(BASE)
    assert isinstance(scenario.atmosphere, ExponentialAtmosphere)
    assert scenario.bodies[0].cd == 2.3 and scenario.bodies[0].drag_area == 2.0
    sim = scenario.build("cpu")
    np.testing.assert_array_equal(sim.population.obj_drag_area.numpy()[:4], [2.0, 0.01, 0.05, 0.2])
    np.testing.assert_array_equal(sim.population.obj_cd.numpy()[:4], [2.3, 2.2, 2.2, 2.2])
    _, traj = scenario.run(sim)
    api = _final(_api_sim(scenario, ExponentialAtmosphere()))
    np.testing.assert_array_equal(traj.position[-1], api)
    # the drag is there: without it the ball (B = 0.046 m^2/kg at ~270 km) ends elsewhere
    drag_free = loads_scenario(BASE, overrides={"bodies[0].drag_area": 0.0})
    _, free = drag_free.run(device="cpu")
    moved = np.linalg.norm(free.position[-1, 0] - traj.position[-1, 0])
    assert 1.0 < moved < 1e4, moved


def test_msis_scenario_from_a_space_weather_file_runs_as_the_api_simulation(tmp_path):
    (tmp_path / "weather.csv").write_text(WEATHER)
    grid = "\n".join(f"{k} = {v!r}" for k, v in GRID.items())
    text = BASE.replace('model = "exponential"', f'model = "msis"\nspace_weather = "weather.csv"\n{grid}')
    scenario = load_scenario(write(tmp_path, text.replace("duration = 1800.0", "duration = 86400.0")),
                             overrides={"duration": 1800.0})  # 1800 s from 06:00: day 0 only
    atm = scenario.atmosphere
    assert isinstance(atm, MsisAtmosphere) and atm.days == 1 and atm.earth is scenario.earth
    api_atm = MsisAtmosphere.from_csv(str(tmp_path / "weather.csv"), EPOCH, days=1, earth=scenario.earth, **GRID)
    np.testing.assert_array_equal(atm.log_rho, api_atm.log_rho)
    _, traj = scenario.run(device="cpu")
    np.testing.assert_array_equal(traj.position[-1], _final(_api_sim(scenario, api_atm)))
    # a run into the next UTC day reads the file's second row
    two = load_scenario(write(tmp_path, text.replace("duration = 1800.0", "duration = 86400.0")))
    np.testing.assert_array_equal(two.atmosphere.f107, [150.0, 180.0])
    np.testing.assert_array_equal(two.atmosphere.ap, [15.0, 30.0])


def test_msis_indices_as_numbers_or_per_day_lists():
    msis = 'model = "msis"\nf107 = [150, 170]\nf107a = 150\nap = [10, 20]\n' + \
        "\n".join(f"{k} = {v!r}" for k, v in GRID.items())
    text = BASE.replace('model = "exponential"', msis).replace("duration = 1800.0", "duration = 86400.0")
    atm = loads_scenario(text).atmosphere
    assert atm.days == 2  # 06:00 + 24 h touches two UTC days
    np.testing.assert_array_equal(atm.f107, [150.0, 170.0])
    np.testing.assert_array_equal(atm.f107a, [150.0, 150.0])
    np.testing.assert_array_equal(atm.ap, [10.0, 20.0])
    with pytest.raises(ScenarioError, match=r"atmosphere\.f107: needs one value per UTC day .* at least the 2"):
        loads_scenario(text, overrides={"atmosphere.f107": [150]})


def test_exponential_bands_reach_the_model():
    atm = loads_scenario(BASE, overrides={"atmosphere.bands": [[0.0, 1.2, 8e3], [100e3, 5e-7, 6e3]]}).atmosphere
    assert atm.density_at_altitude(100e3 + 6e3) == pytest.approx(5e-7 / math.e, rel=1e-15)


BAD = [
    # (overrides, key in the message, fragment of the message)
    ({"atmosphere.model": "jacchia"}, "atmosphere.model", "['exponential', 'msis']"),
    ({"atmosphere.colour": 1}, "atmosphere.colour", "unknown key (accepted here: bands, model)"),
    ({"atmosphere.model": 7}, "atmosphere.model", "must be one of"),
    ({"atmosphere.bands": [[0.0, -1.0, 8e3]]}, "atmosphere.bands", "rho0"),
    ({"atmosphere.bands": [1.0, 2.0]}, "atmosphere.bands", "Nx3 numbers"),
    ({"bodies[0].cd": -0.5}, "bodies[0].cd", "in [0, 100]"),
    ({"bodies[0].cd": "high"}, "bodies[0].cd", "must be a number in [0, 100]"),
    ({"bodies[0].drag_area": 2e6}, "bodies[0].drag_area", "in [0, 1e+06] m^2"),
    ({"bodies[0].drag_area": [1.0]}, "bodies[0].drag_area", "must be a number"),
    ({"populations[0].drag_area": [0.1, 0.2]}, "populations[0].drag_area", "one per object (3), got 2"),
    ({"populations[0].cd": [2.0, 2.0, 200.0]}, "populations[0].cd", "[2] must be in [0, 100]"),
    ({"atmosphere": {}}, "atmosphere.model", "is required"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150}}, "atmosphere.ap", "is required"),
    ({"atmosphere": {"model": "msis", "f107": 50, "f107a": 150, "ap": 4}}, "atmosphere.f107", "in [60, 400] sfu"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": [4, 500]}}, "atmosphere.ap",
     "[1] must be in [0, 400]"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4, "days": 0}}, "atmosphere.days",
     "[1, 400]"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4, "altitude_step": 0.0}},
     "atmosphere.altitude_step", "in (0, 2e+06] m"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4, "altitude_step": 2e6}},
     "atmosphere.altitude_step", "MsisAtmosphere.altitude_step [m] must be in (0, 1e+06]"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4, "altitude_min": 6e5,
                     "altitude_max": 5e5}}, "atmosphere.altitude_max", "MsisAtmosphere.altitude_max"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4, "lst_step": 1e5}},
     "atmosphere.lst_step", "in (0, 86400] s"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4, "latitude_step_deg": -5}},
     "atmosphere.latitude_step_deg", "in [0, 180] deg"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4, "space_weather": "w.csv"}},
     "atmosphere.f107", "not both"),
    ({"atmosphere": {"model": "msis", "space_weather": "missing.csv"}}, "atmosphere.space_weather",
     "file not found"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4, "days": 1}, "duration": 86400.0},
     "atmosphere.days", "must cover the run: it touches 2 UTC day(s)"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4}, "duration": -600.0},
     "atmosphere.model", "backward run"),
    ({"atmosphere": {"model": "msis", "f107": 150, "f107a": 150, "ap": 4}, "duration": 450 * 86400.0,
      "output.record_every": 450 * 86400.0}, "atmosphere.days", "more than the 400"),
]


@pytest.mark.parametrize("overrides, key, fragment", BAD, ids=[f"{i}-{b[1]}" for i, b in enumerate(BAD)])
def test_bad_environment_keys_name_the_file_key_and_range(tmp_path, overrides, key, fragment):
    path = write(tmp_path, BASE)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides=overrides)
    assert info.value.key == key, str(info.value)
    assert str(info.value).startswith(f"{path}: {key}: ") and fragment in str(info.value), str(info.value)


def test_drag_area_needs_an_atmosphere_and_msis_needs_an_epoch(tmp_path):
    no_atm = BASE.replace('[atmosphere]\nmodel = "exponential"\n', "")
    with pytest.raises(ScenarioError, match=r"s.toml: bodies\[0\].drag_area: > 0 needs an \[atmosphere\] table"):
        load_scenario(write(tmp_path, no_atm))
    # without an atmosphere and without areas: no drag, the model is None
    plain = load_scenario(write(tmp_path, no_atm), overrides={"bodies[0].drag_area": 0.0,
                                                             "populations[0].drag_area": 0.0})
    assert plain.atmosphere is None
    no_epoch = BASE.replace("epoch = 2026-03-20T06:00:00Z\n", "").replace(
        'model = "exponential"', 'model = "msis"\nf107 = 150\nf107a = 150\nap = 15')
    with pytest.raises(ScenarioError, match=r"atmosphere.model: 'msis' needs the top-level epoch"):
        load_scenario(write(tmp_path, no_epoch))


@pytest.mark.parametrize("content, fragment", [
    ("date,f107,ap\n2026-03-20,150,15\n", "missing f107a"),
    ("date,f107,f107a,ap\n2026-03-20,150,150,fifteen\n", ":2: column 'ap'"),
    ("date,f107,f107a,ap\n2026-03-20,150,150,15\n", "no row for 2026-03-21"),
    ("date,f107,f107a,ap\n2026-03-19,150,150,15\n", "no row for the epoch's date 2026-03-20"),
    ("date,f107,f107a,ap\n2026/03/20,150,150,15\n", "column 'date' must be YYYY-MM-DD"),
])
def test_a_malformed_space_weather_file_is_refused_before_the_run(tmp_path, content, fragment):
    (tmp_path / "w.csv").write_text(content)
    path = write(tmp_path, BASE)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides={"atmosphere": {"model": "msis", "space_weather": "w.csv"},
                                       "duration": 86400.0, "output.record_every": 86400.0})
    assert info.value.key == "atmosphere.space_weather"
    assert str(info.value).startswith(f"{path}: atmosphere.space_weather: ") and fragment in str(info.value), \
        str(info.value)
