"""Scenario faults: bodies inside the Earth or on orbits that meet it (``min_altitude``, ``suborbital``),
the re-entry setting (``[events] reentry_altitude``), errors of ``Simulation.add`` during ``build`` and
populations too large for memory, each refused before any array or output file exists, naming the key."""

import numpy as np
import pytest

from avid_warp.constants import WGS84_A
from avid_warp.cli.run import main as run_cli_main
from avid_warp.scenario import ScenarioError, loads_scenario

LEO = """
duration = 60.0
seed = 4
{top}

[gravity]
kind = "zonal"
degree = 2

[[bodies]]
name = "sat"
mass = 100.0
shape = {{kind = "sphere", radius = 0.5}}
state = {{system = "KEPLER", a = 7.0e6, e = 0.001, i_deg = 51.6, raan = 0.0, argp = 0.0, nu = 0.0}}
{rest}
"""

MOLE = """
[[bodies]]
name = "mole"
mass = 10.0
shape = {{kind = "sphere", radius = 0.5}}
state = {{system = "LLA", position_deg = [10.0, 20.0, -3000e3], velocity = [0.0, 0.0, 0.0]}}
{extra}
"""

# perigee 108 km below the equator (i = 0), apogee 400 km up, starting at apogee
R_P, R_A = WGS84_A - 108e3, WGS84_A + 400e3
SKIMMER = f"""
[[populations]]
name = "skimmers"
count = 3
mass = 1.0
shape = {{{{kind = "sphere", radius = 0.1}}}}
{{extra}}

[populations.generator]
kind = "cloud"
sigma_position = 0.0
sigma_velocity = 0.0
parent = {{{{system = "KEPLER", a = {0.5 * (R_P + R_A)!r}, e = {(R_A - R_P) / (R_A + R_P)!r}, i = 0.0, raan = 0.0, argp = 0.0, nu_deg = 180.0}}}}
"""


def scenario_text(top="", rest=""):
    return LEO.format(top=top, rest=rest)


def refused(text, **kwargs):
    """The ScenarioError of loading and building ``text`` (on the CPU)."""
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, source="s.toml", **kwargs).build("cpu")
    return info.value


# ---------------------------------------------------------------------------------------------
# bodies inside the Earth


def test_lla_position_underground_is_refused_naming_the_body():
    for extra in ("", "suborbital = true"):  # the opt-in covers orbits, never a position underground
        err = refused(scenario_text(rest=MOLE.format(extra=extra)))
        assert err.key == "bodies[1].state"
        assert str(err).startswith("s.toml: bodies[1].state: ") and "'mole'" in str(err)
        assert "-3e+06 m" in str(err) and "min_altitude" in str(err)


def test_cli_refuses_the_underground_body_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(rest=MOLE.format(extra="")))
    assert run_cli_main([str(path), "--device", "cpu", "--out", str(tmp_path / "x.h5"), "--no-progress"]) == 2
    assert "bodies[1].state:" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_kepler_population_meeting_the_earth_is_refused_unless_suborbital():
    err = refused(scenario_text(rest=SKIMMER.format(extra="")))
    assert err.key == "populations[0].generator"
    assert "'skimmers_0'" in str(err) and "3 rows in all" in str(err) and "suborbital = true in populations[0]" in str(err)
    altitude = float(str(err).split("geodetic altitude of ")[1].split(" m")[0])
    assert altitude == pytest.approx(-108e3, abs=1.0)
    sim = loads_scenario(scenario_text(rest=SKIMMER.format(extra="suborbital = true"))).build("cpu")
    assert sim.population.obj_count == 4
    r = sim.population.numpy("obj_r")[1:]
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), R_A, rtol=1e-14)


def test_ballistic_kepler_body_is_accepted_with_the_opt_in():
    """Perigee radius 3,000 km (deep inside the Earth, a missile's arc), starting at its 622 km apogee."""
    body = """
[[bodies]]
name = "rv"
mass = 400.0
shape = {kind = "cone", radius = 0.6, height = 2.0}
state = {system = "KEPLER", a = 5.0e6, e = 0.4, i_deg = 30.0, raan = 0.0, argp = 0.0, nu_deg = 180.0}
"""
    err = refused(scenario_text(rest=body))
    assert err.key == "bodies[1].state" and "'rv'" in str(err) and "periapsis" in str(err)
    sim = loads_scenario(scenario_text(rest=body + "suborbital = true\n")).build("cpu")
    assert np.linalg.norm(sim.population.numpy("obj_r")[1]) == pytest.approx(7.0e6, rel=1e-14)


def test_min_altitude_moves_or_switches_off_the_check():
    assert loads_scenario(scenario_text()).min_altitude == 0.0
    err = refused(scenario_text(top="min_altitude = 700e3"))  # the satellite flies at about 620 km
    assert err.key == "bodies[0].state" and "700000" in str(err)
    off = loads_scenario(scenario_text(top="min_altitude = false", rest=MOLE.format(extra="")))
    assert off.min_altitude is None
    sim = off.build("cpu")
    assert sim.min_altitude is None and sim.population.obj_count == 2


@pytest.mark.parametrize("top, key, fragment", [
    ("min_altitude = 'low'", "min_altitude", "a number [m] >= -6.35675e+06 m or false"),
    ("min_altitude = true", "min_altitude", "or false"),
    ("min_altitude = -7e6", "min_altitude", ">= -6.35675e+06"),
    ("min_altitude = inf", "min_altitude", "finite"),
    ("[events]\nreentry_altitude = -1.0", "events.reentry_altitude", ">= 0 m"),
    ("[events]\nreentry_altitude = 'high'", "events.reentry_altitude", ">= 0 m"),
    ("[events]\nreentry = 100e3", "events.reentry", "accepted here: reentry_altitude"),
])
def test_bad_surface_keys_name_the_key_and_range(top, key, fragment):
    with pytest.raises(ScenarioError) as info:
        loads_scenario(scenario_text(top=top) if not top.startswith("[") else scenario_text(rest=top),
                       source="s.toml")
    assert info.value.key == key and fragment in str(info.value)
    assert str(info.value).startswith(f"s.toml: {key}: ")


def test_suborbital_must_be_a_boolean():
    with pytest.raises(ScenarioError, match=r"s.toml: bodies\[1\].suborbital: must be true or false"):
        loads_scenario(scenario_text(rest=MOLE.format(extra="suborbital = 1")), source="s.toml")
    with pytest.raises(ScenarioError, match=r"populations\[0\].suborbital: must be true or false"):
        loads_scenario(scenario_text(rest=SKIMMER.format(extra="suborbital = 'yes'")), source="s.toml")


# ---------------------------------------------------------------------------------------------
# the re-entry setting and the event layer


def test_reentry_altitude_removes_the_sub_orbital_population():
    text = scenario_text(rest="[events]\nreentry_altitude = 100e3\n[output]\nrecord_every = 60.0\n"
                              + SKIMMER.format(extra="suborbital = true")).replace("duration = 60.0", "duration = 3000.0")
    scenario = loads_scenario(text)
    assert scenario.events.reentry_altitude == 100e3
    sim, traj = scenario.run(device="cpu")
    assert sim.events.reentry_altitude == 100e3 and sim.events.seed == scenario.seed == 4
    assert traj.active[0].all() and traj.active[-1, 0] and not traj.active[-1, 1:].any()
    removed = [event for event, _ in sim.events.applied if event.kind == "reentry"]
    assert sorted(i for event in removed for i in event.ids) == [1, 2, 3]
    # removed at the first output time below 100 km, still above the ground
    for j in range(1, 4):
        k = int(np.argmin(traj.active[:, j]))
        radius = np.linalg.norm(traj.position[k - 1, j])
        assert WGS84_A < radius and not traj.active[k, j]
    assert loads_scenario(scenario_text()).events.reentry_altitude is None


# ---------------------------------------------------------------------------------------------
# errors of Simulation.add during build, memory


def test_errors_of_add_during_build_name_the_body_or_population(monkeypatch):
    from avid_warp.sim import Simulation

    def failing(self, bodies, **kwargs):
        raise ValueError("refused for a test")

    monkeypatch.setattr(Simulation, "add_many", failing)
    monkeypatch.setattr("avid_warp.dynamics.surface.check_states", lambda *args, **kwargs: None)  # reach the build
    err = refused(scenario_text())
    assert err.key == "bodies[0]" and "'sat'" in str(err) and "refused for a test" in str(err)
    text = scenario_text(rest=SKIMMER.format(extra="suborbital = true"))
    err = refused(text[:text.index("[[bodies]]")] + text[text.index("[[populations]]"):])
    assert err.key == "populations[0]" and "'skimmers'" in str(err) and "refused for a test" in str(err)


HUGE = """
[[populations]]
name = "cloud"
count = 10000000000
mass = 1.0
shape = {kind = "sphere", radius = 0.1}
generator = {kind = "shell"}
"""


def test_huge_population_is_refused_before_any_array(monkeypatch):
    import avid_warp.generators

    def never(*args, **kwargs):
        raise AssertionError("the population's arrays were generated before the memory check")

    monkeypatch.setattr(avid_warp.generators, "leo_shell", never)
    with pytest.raises(ScenarioError) as info:
        loads_scenario(scenario_text(rest=HUGE), source="s.toml")
    assert info.value.key == "populations[0].count"
    assert "10000000001 objects" in str(info.value) and "GiB" in str(info.value)


def test_cli_refuses_a_huge_population_with_exit_2(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(rest=HUGE))
    assert run_cli_main([str(path), "--device", "cpu", "--out", str(tmp_path / "x.h5"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "populations[0].count:" in err and "GiB" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_cli_reports_an_error_of_build_with_exit_2(tmp_path, monkeypatch, capsys):
    from avid_warp.sim import Simulation

    def failing(self, bodies, **kwargs):
        raise ValueError("refused for a test")

    monkeypatch.setattr(Simulation, "add_many", failing)
    path = tmp_path / "s.toml"
    path.write_text(scenario_text())
    assert run_cli_main([str(path), "--device", "cpu", "--out", str(tmp_path / "x.h5"), "--no-progress"]) == 2
    assert "bodies[0]: 'sat' could not be added: refused for a test" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


TWIN = """
[collisions]
enabled = true
interval = 10.0
{overlap}

[[bodies]]
name = "twin"
mass = 100.0
shape = {{kind = "sphere", radius = 0.5}}
state = {{system = "KEPLER", a = 7.0e6, e = 0.001, i_deg = 51.6, raan = 0.0, argp = 0.0, nu = 1e-7}}
"""


def test_overlap_treatment_is_a_scenario_key():
    # "twin" starts 0.7 m from "sat" (both spheres of 0.5 m): overlapping
    for line, expect in (("", "reject"), ('overlap = "contact"', "contact")):
        scenario = loads_scenario(scenario_text(rest=TWIN.format(overlap=line)))
        assert scenario.collisions.overlap == expect
        assert scenario.build("cpu").collider.config.overlap == expect
    with pytest.raises(ScenarioError, match="collisions.overlap"):
        loads_scenario(scenario_text(rest=TWIN.format(overlap='overlap = "merge"')))
    from avid_warp.collision.screen import OverlapError

    with pytest.raises(OverlapError, match="'sat' \\(index 0\\) and 'twin' \\(index 1\\)"):
        loads_scenario(scenario_text(rest=TWIN.format(overlap=""))).run(device="cpu", store=False)


def test_an_example_never_writes_over_its_scenario(tmp_path):
    """recorder_sinks (what the examples use for --out) refuses the scenario's own file, even with
    overwrite=True, and leaves it untouched."""
    from avid_warp.scenario import load_scenario, recorder_sinks

    path = tmp_path / "s.toml"
    path.write_text(scenario_text())
    before = path.read_bytes()
    scenario = load_scenario(str(path))
    for overwrite in (False, True):
        with pytest.raises(ValueError, match="is the scenario file"):
            recorder_sinks(scenario, str(path), overwrite=overwrite)
    assert path.read_bytes() == before
    assert len(recorder_sinks(scenario, str(tmp_path / "out.h5"))) == 1
