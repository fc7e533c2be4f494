"""Scenario files and ``avid-warp run``: a CLI run recorded to HDF5 matches ``sim.run`` in memory; bad files
name the key and leave no output; ``-o`` overrides; initial states in LLA/ENU/RAE/KEPLER against pymap3d
and an independent elements -> state conversion; Ctrl-C keeps a readable partial file."""

import datetime as dt
import math

import numpy as np
import pymap3d
import pytest

from avid_warp import coords
from avid_warp.frames import earth_rotation_angle
from avid_warp.generators import elements_to_cartesian
from avid_warp.io.recorder import read_run
from avid_warp.cli.run import main as run_cli_main
from avid_warp.scenario import (ScenarioError, apply_overrides, load_scenario, loads_scenario,
                                parse_override)
from avid_warp.sim import Simulation

from helpers import MU, elements_to_state

EPOCH = dt.datetime(2024, 3, 20, 12, 0, 0, tzinfo=dt.timezone.utc)

BASE = """
name = "small"
epoch = 2024-03-20T12:00:00Z
frame = "ECI"
duration = 600.0
seed = 3

[gravity]
kind = "zonal"
degree = 4

[integrator]
method = "dop853"
rtol = 1e-10
atol = 1e-6

[output]
record_every = 120.0

[[bodies]]
name = "sat"
mass = 500.0
shape = {kind = "box", lx = 1.0, ly = 2.0, lz = 3.0}
state = {system = "KEPLER", a = 7.0e6, e = 0.01, i_deg = 51.6, raan_deg = 20.0, argp_deg = 30.0, nu_deg = 40.0}
omega_deg = [1.0, 2.0, 3.0]

[[bodies]]
name = "ball"
mass = 10.0
shape = {kind = "sphere", radius = 0.5}
state = {system = "LLA", position_deg = [10.0, 20.0, 800000.0], velocity = [0.0, 0.001, 0.0]}

[[populations]]
name = "shell"
count = 4
mass = 1.0
shape = {kind = "cylinder", radius = 0.1, length = 0.5}
random_attitude = true
omega_sigma = 0.05
generator = {kind = "shell", alt_min = 500e3, alt_max = 900e3}
"""


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def mesh_file(tmp_path):
    import trimesh

    path = tmp_path / "part.stl"
    trimesh.creation.box(extents=(1.0, 2.0, 0.5)).export(str(path))
    return "part.stl"


# ---------------------------------------------------------------------------------------------
# round trip


def test_cli_run_matches_in_memory(tmp_path, device, capsys):
    """The file written by `avid-warp run` holds the states `sim.run` returns in memory, bit for bit."""
    mesh = mesh_file(tmp_path)
    np.savez(tmp_path / "pop.npz", position=[[7.1e6, 0.0, 0.0], [0.0, 7.2e6, 0.0], [0.0, 0.0, 7.3e6]],
             velocity=[[0.0, 7500.0, 0.0], [-7400.0, 0.0, 100.0], [7300.0, 0.0, 0.0]])
    text = BASE + f"""
[[bodies]]
name = "panel"
mass = 20.0
shape = {{kind = "mesh", file = "{mesh}"}}
state = {{system = "ECI", position = [6.9e6, 1.0e5, 0.0], velocity = [0.0, 7600.0, 10.0]}}
q = [0.0, 0.0, 0.38268343236508984, 0.9238795325112867]

[[populations]]
name = "from_file"
mass = 2.0
shape = {{kind = "sphere", radius = 0.2}}
generator = {{kind = "file", file = "pop.npz"}}
"""
    path = write(tmp_path, text)
    out = tmp_path / "out" / "run.h5"
    out.parent.mkdir()
    usd = tmp_path / "out" / "run.usda"
    rc = run_cli_main([path, "--device", device, "--out", str(out), "--usd", str(usd)])
    assert rc == 0
    captured = capsys.readouterr()
    assert "100.0%" in captured.err and "objects 10" in captured.err
    assert "object-steps/s" in captured.out and "collisions     0" in captured.out
    data = read_run(out)
    sim, traj = load_scenario(path).run(device=device)
    assert data.meta["complete"] and data.meta["scenario"] == text
    assert list(data["name"])[:3] == ["sat", "ball", "panel"] and len(data["name"]) == 10
    np.testing.assert_array_equal(data["t"], [0.0, 120.0, 240.0, 360.0, 480.0, 600.0])
    for name in ("position", "velocity", "q", "omega", "acceleration"):
        np.testing.assert_allclose(data[name], traj[name], rtol=1e-14, atol=0.0, err_msg=name)
    # the npz rows are the population's initial states (same frame)
    np.testing.assert_array_equal(traj.position[0, 7:], np.load(tmp_path / "pop.npz")["position"])
    assert usd.stat().st_size > 0


def test_overrides_change_the_run(tmp_path, capsys):
    path = write(tmp_path, BASE)
    out = tmp_path / "o.h5"
    rc = run_cli_main([path, "--device", "cpu", "--out", str(out), "--no-progress", "-o", "duration=240",
                       "-o", "output.record_every=120", "-o", "populations[0].count=2", "-o", "frame=ECF"])
    assert rc == 0
    data = read_run(out)
    np.testing.assert_array_equal(data["t"], [0.0, 120.0, 240.0])
    assert len(data["name"]) == 4 and data.meta["sim_frame"] == "ECF"
    assert "# frame=ECF" in data.meta["scenario"]  # the overrides are kept with the stored text
    reloaded = load_scenario(path, overrides=["duration=240", "output.record_every=120",
                                              "populations[0].count=2", "frame=ECF"])
    assert reloaded.frame == "ECF" and reloaded.obj_count == 4


def test_parse_and_apply_overrides():
    assert parse_override("gravity.degree=8") == ("gravity.degree", 8)
    assert parse_override("frame = ECF") == ("frame", "ECF")
    assert parse_override("a.b=1e3") == ("a.b", 1000.0)
    assert parse_override("x=[1, 2.5]") == ("x", [1, 2.5])
    assert parse_override("s='a b'") == ("s", "a b")
    assert parse_override("t=true") == ("t", True)
    data = {"bodies": [{"shape": {"radius": 1.0}}]}
    apply_overrides(data, ["bodies[0].shape.radius=2", "gravity.kind=zonal"])
    assert data == {"bodies": [{"shape": {"radius": 2}}], "gravity": {"kind": "zonal"}}
    with pytest.raises(ScenarioError, match=r"bodies\[3\] does not exist"):
        apply_overrides(data, ["bodies[3].mass=1"])
    with pytest.raises(ValueError, match="key=value"):
        parse_override("gravity.degree")


# ---------------------------------------------------------------------------------------------
# invalid scenarios


BAD = [
    # (override or text edit, key in the message, fragment of the message)
    ({"bodies[0].colour": "red"}, "bodies[0].colour", "unknown key"),
    ({"gravity.degre": 4}, "gravity.degre", "unknown key"),
    ({"forces.drag": {"cd": 2.2}}, "forces.drag", "unknown force term"),
    ({"bodies[0].mass": "heavy"}, "bodies[0].mass", "must be a number"),
    ({"bodies[1].shape.radius": -1.0}, "bodies[1].shape.radius", "> 0"),
    ({"gravity.degree": 99}, "gravity.degree", "[2, 70]"),
    ({"bodies[0].state.e": 1.2}, "bodies[0].state.e", "[0, 1)"),
    ({"bodies[0].state.i": 0.3}, "bodies[0].state.i", "not both"),
    ({"bodies[1].state.system": "GPS"}, "bodies[1].state.system", "KEPLER"),
    ({"output.record_every": 7.0}, "output.record_every", "whole intervals"),
    ({"collisions.interval": -1.0}, "collisions.interval", "> 0"),
    ({"collisions.mode": "bounce"}, "collisions.mode", "conjunction"),
    ({"bodies[1].name": "sat"}, "bodies[1].name", "unique"),
    ({"populations[0].generator.kind": "swarm"}, "populations[0].generator.kind", "cloud"),
    ({"bodies[0].q": [0.0, 0.0, 0.0, 2.0]}, "bodies[0].q", "unit quaternion"),
    ({"bodies[1].shape": {"kind": "mesh", "file": "missing.stl"}}, "bodies[1].shape.file", "not found"),
    ({"epoch": "yesterday"}, "epoch", "ISO 8601"),
]


@pytest.mark.parametrize("override, key, fragment", BAD, ids=[b[1] for b in BAD])
def test_bad_scenarios_name_the_key(tmp_path, override, key, fragment):
    path = write(tmp_path, BASE)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides=override)
    assert info.value.key == key
    assert str(info.value).startswith(f"{path}: {key}: ") and fragment in str(info.value)


def test_wrong_type_is_a_type_error(tmp_path):
    with pytest.raises(TypeError, match=r"s.toml: gravity.degree: must be an integer"):
        load_scenario(write(tmp_path, BASE), overrides={"gravity.degree": 4.5})


@pytest.mark.parametrize("edit, key", [
    (("radius = 0.5}", "radius = 0.5, colour = 1}"), "bodies[1].shape.colour"),
    (('file = "part.stl"', 'file = "nope.stl"'), "bodies[2].shape.file"),
    (("mass = 20.0", "mass = -20.0"), "bodies[2].mass"),
])
def test_cli_invalid_scenario_writes_nothing(tmp_path, capsys, edit, key):
    mesh = mesh_file(tmp_path)
    text = BASE + f"""
[[bodies]]
name = "panel"
mass = 20.0
shape = {{kind = "mesh", file = "{mesh}"}}
state = {{system = "ECI", position = [6.9e6, 0.0, 0.0], velocity = [0.0, 7600.0, 0.0]}}
"""
    path = write(tmp_path, text.replace(*edit))
    out = tmp_path / "never.h5"
    assert run_cli_main([path, "--device", "cpu", "--out", str(out), "--usd", str(tmp_path / "never.usdc")]) == 2
    assert f"{key}:" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["part.stl", "s.toml"]


def test_cli_bad_device_or_output_folder_writes_nothing(tmp_path, capsys):
    path = write(tmp_path, BASE)
    assert run_cli_main([path, "--device", "tpu:7", "--out", str(tmp_path / "x.h5")]) == 2
    assert run_cli_main([path, "--device", "cpu", "--out", str(tmp_path / "no" / "x.h5")]) == 2
    assert run_cli_main([path, "--device", "cpu", "--out", str(tmp_path / "x.h5"), "--usd", "x.txt"]) == 2
    assert "folder does not exist" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_ctrl_c_keeps_the_rows_so_far(tmp_path, monkeypatch, capsys):
    """KeyboardInterrupt in the third output interval: exit 130, a readable file with 3 whole rows."""
    calls = []
    advance = Simulation._advance

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return advance(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "_advance", interrupted)
    out = tmp_path / "partial.h5"
    assert run_cli_main([write(tmp_path, BASE), "--device", "cpu", "--out", str(out), "--no-progress"]) == 130
    data = read_run(out)
    assert data.meta["complete"] is False and data.meta["complete_rows"] == 3
    np.testing.assert_array_equal(data["t"], [0.0, 120.0, 240.0])
    assert np.all(np.isfinite(data["position"]))
    assert "3 output row(s) saved" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# initial states in other coordinate systems


def one_body(state, frame="ECF", extra=""):
    """One body with ``state``; sub-orbital, as most of these states are points fixed to the ground."""
    return f"""
frame = "{frame}"
epoch = 2024-03-20T12:00:00Z
duration = 60.0
{extra}
[[bodies]]
name = "b"
mass = 1.0
shape = {{kind = "sphere", radius = 1.0}}
state = {state}
suborbital = true
"""


def test_lla_state_matches_pymap3d_and_rotates_into_eci():
    lat, lon, h = 28.5, -80.6, 4.0e5
    s = loads_scenario(one_body(f'{{system = "LLA", position_deg = [{lat}, {lon}, {h}]}}')).bodies[0]
    np.testing.assert_allclose(s.r, pymap3d.geodetic2ecef(lat, lon, h), rtol=0, atol=1e-6)
    np.testing.assert_array_equal(s.v, 0.0)
    # the same point in ECI at the epoch: r = Rz(theta) r_ecf, v = omega x r (the ground turns)
    e = loads_scenario(one_body(f'{{system = "LLA", position_deg = [{lat}, {lon}, {h}]}}', "ECI")).bodies[0]
    theta = earth_rotation_angle(EPOCH)
    c, sn = math.cos(theta), math.sin(theta)
    r_eci = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]]) @ s.r
    np.testing.assert_allclose(e.r, r_eci, rtol=0, atol=1e-6)
    np.testing.assert_allclose(e.v, np.cross([0.0, 0.0, 7.2921150e-5], r_eci), rtol=1e-12)


def test_lla_radians_and_degrees_agree():
    deg = loads_scenario(one_body('{system = "LLA", position_deg = [10.0, 20.0, 100.0], '
                                  'velocity_deg = [0.01, 0.0, 5.0]}'))
    rad = loads_scenario(one_body(f'{{system = "LLA", position = [{math.radians(10)}, {math.radians(20)}, 100.0], '
                                  f'velocity = [{math.radians(0.01)}, 0.0, 5.0]}}'))
    np.testing.assert_allclose(deg.bodies[0].r, rad.bodies[0].r, rtol=1e-15)
    np.testing.assert_allclose(deg.bodies[0].v, rad.bodies[0].v, rtol=1e-13)


def test_enu_and_rae_states_match_pymap3d():
    site = (28.5729, -80.649, 3.0)
    state = (f'{{system = "ENU", site_deg = [{site[0]}, {site[1]}, {site[2]}], position = [100.0, -50.0, 20.0], '
             f'velocity = [150.0, 60.0, 900.0]}}')
    s = loads_scenario(one_body(state)).bodies[0]
    np.testing.assert_allclose(s.r, pymap3d.enu2ecef(100.0, -50.0, 20.0, *site), rtol=0, atol=1e-6)
    np.testing.assert_allclose(s.v, pymap3d.enu2uvw(150.0, 60.0, 900.0, site[0], site[1]), rtol=0, atol=1e-9)
    rae = f'{{system = "RAE", site_deg = [{site[0]}, {site[1]}, {site[2]}], position_deg = [2.0e5, 40.0, 30.0]}}'
    s = loads_scenario(one_body(rae)).bodies[0]
    np.testing.assert_allclose(s.r, pymap3d.aer2ecef(40.0, 30.0, 2.0e5, *site), rtol=0, atol=1e-6)


def test_kepler_state_matches_independent_elements():
    state = '{system = "KEPLER", a = 7.2e6, e = 0.02, i_deg = 63.4, raan_deg = 100.0, argp_deg = 270.0, nu_deg = 45.0}'
    s = loads_scenario(one_body(state, "ECI")).bodies[0]
    r, v = elements_to_state(7.2e6, 0.02, *np.radians([63.4, 100.0, 270.0, 45.0]), mu=MU)
    np.testing.assert_allclose(s.r, r, rtol=1e-14, atol=1e-7)
    np.testing.assert_allclose(s.v, v, rtol=1e-14, atol=1e-10)
    r2, v2 = elements_to_cartesian(*(np.array([x]) for x in (7.2e6, 0.02, *np.radians([63.4, 100.0, 270.0, 45.0]))))
    np.testing.assert_allclose(s.r, r2[0], rtol=1e-15)
    # in ECF: the ECI state seen from the rotating Earth at the epoch
    f = loads_scenario(one_body(state, "ECF")).bodies[0]
    back = coords.convert(np.concatenate([f.r, f.v]), "ECF", "ECI", earth=loads_scenario(one_body(state)).earth)
    np.testing.assert_allclose(back, np.concatenate([r, v]), rtol=1e-13, atol=1e-6)


def test_epoch_forms_and_non_rotating_earth():
    a = loads_scenario(one_body('{system = "ECF", position = [7e6, 0.0, 0.0]}')).earth
    b = loads_scenario(one_body('{system = "ECF", position = [7e6, 0.0, 0.0]}').replace(
        "2024-03-20T12:00:00Z", '"2024-03-20T14:00:00+02:00"')).earth
    assert a == b and a.theta_epoch == pytest.approx(earth_rotation_angle(EPOCH), abs=1e-15)
    c = loads_scenario(one_body('{system = "ECF", position = [7e6, 0.0, 0.0]}', extra="[earth]\nrotating = false"))
    assert c.earth.omega == 0.0 and c.earth.theta_epoch == a.theta_epoch


def test_populations_are_seeded(tmp_path):
    path = write(tmp_path, BASE)
    a, b = load_scenario(path).populations[0], load_scenario(path).populations[0]
    c = load_scenario(path, overrides={"seed": 4}).populations[0]
    np.testing.assert_array_equal(a.r, b.r)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.allclose(a.r, c.r)
    np.testing.assert_allclose(np.linalg.norm(a.q, axis=1), 1.0, rtol=1e-14)
    alt = np.linalg.norm(a.r, axis=1) - 6378137.0
    assert np.all((alt > 0.99 * 500e3 * (1 - 0.01) - 7e4) & (alt < 900e3 * 1.01 + 7e4))


def test_csv_population_in_lla(tmp_path):
    (tmp_path / "pop.csv").write_text("x,y,z,vx,vy,vz\n0.1,0.2,5e5,0,0,0\n-0.3,1.0,6e5,0,0,1\n")
    text = one_body('{system = "ECF", position = [7e6, 0.0, 0.0]}') + """
[[populations]]
name = "p"
mass = 1.0
shape = {kind = "sphere", radius = 0.1}
generator = {kind = "file", file = "pop.csv", system = "LLA"}
suborbital = true
"""
    pop = load_scenario(write(tmp_path, text)).populations[0]
    np.testing.assert_allclose(pop.r[1], pymap3d.geodetic2ecef(-0.3, 1.0, 6e5, deg=False), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(pop.v[1]), 1.0, rtol=1e-12)
    with pytest.raises(ScenarioError, match=r"populations\[0\].count: must be <= the 2 rows"):
        load_scenario(write(tmp_path, text), overrides={"populations[0].count": 3})


# ---------------------------------------------------------------------------------------------
# the scenario builds the API's own config objects (issue 12)


def test_collision_spec_takes_the_api_defaults_and_objects():
    import dataclasses

    from avid_warp.collision.step import Cascade
    from avid_warp.collision.screen import CollisionConfig
    from avid_warp.collision.contact import EnergyLoss

    spec = loads_scenario(BASE).collisions
    assert isinstance(spec.config, CollisionConfig) and isinstance(spec.energy_loss_config, EnergyLoss)
    api = {f.name: f.default for f in dataclasses.fields(CollisionConfig)}
    assert spec.margin == api["margin"] == 1.0  # changed in issue 12: the scenario margin was 0 m
    assert spec.conjunction_threshold is api["conjunction_threshold"] is None
    assert spec.interval == 10.0 and spec.mode == "collide" and spec.overlap == "reject"
    assert spec.energy_loss_config == EnergyLoss() and spec.cascade_config is None and not spec.cascade
    assert spec.cascade_lc_min == Cascade().lc_min
    assert spec.simulation_kwargs() == {"collisions": spec.config, "energy_loss": spec.energy_loss_config}
    assert set(spec.as_dict()) == {"interval", "margin", "mode", "conjunction_threshold", "energy_loss", "cascade",
                                   "cascade_lc_min", "overlap"}


def test_collision_keys_reach_every_api_field():
    from avid_warp.collision.step import Cascade
    from avid_warp.collision.contact import EnergyLoss

    spec = loads_scenario(BASE, overrides={
        "collisions.margin": 0.0, "collisions.samples": 8, "collisions.refine": 4, "collisions.mode": "Conjunction",
        "collisions.conjunction_threshold": 500.0, "collisions.overlap": "contact",
        "collisions.energy_loss": {"distribution": "uniform", "a": 0.1, "b": 0.3, "seed": 2},
        "collisions.cascade": {"lc_min": 0.05, "no_collide_s": 30.0}}).collisions
    c = spec.config
    assert (c.margin, c.samples, c.refine, c.mode, c.conjunction_threshold, c.overlap) == \
        (0.0, 8, 4, "conjunction", 500.0, "contact")
    assert spec.energy_loss_config == EnergyLoss(distribution="uniform", a=0.1, b=0.3, seed=2)
    assert spec.cascade_config == Cascade(lc_min=0.05, no_collide_s=30.0)
    assert spec.simulation_kwargs()["cascade"] is spec.cascade_config
    old = loads_scenario(BASE, overrides={"collisions.energy_loss": 0.25, "collisions.cascade": True,
                                          "collisions.cascade_lc_min": 0.2}).collisions
    assert old.energy_loss == 0.25 and old.cascade_config == Cascade(lc_min=0.2) and old.cascade_lc_min == 0.2


@pytest.mark.parametrize("override, key, fragment", [
    ({"collisions.mode": "conjunction"}, "collisions.conjunction_threshold", "required in mode 'conjunction'"),
    ({"collisions.interval": 1e6}, "collisions.interval", "86400"),
    ({"collisions.margin": -1.0}, "collisions.margin", ">= 0"),
    ({"collisions.energy_loss": 1.5}, "collisions.energy_loss", "EnergyLoss.fraction"),
    ({"collisions.energy_loss": {"distribution": "uniform", "a": 0.5, "b": 0.2}}, "collisions.energy_loss.a",
     "<= EnergyLoss.b"),
    ({"collisions.energy_loss": {"kind": "fixed"}}, "collisions.energy_loss.kind", "unknown key"),
    ({"collisions.cascade": {"lc_min": -1.0}}, "collisions.cascade.lc_min", "Cascade.lc_min"),
    ({"collisions.cascade": {"lc_min": 0.1}, "collisions.cascade_lc_min": 0.1}, "collisions.cascade_lc_min",
     "not both"),
    ({"collisions.samples": 2.5}, "collisions.samples", "must be an integer"),
    ({"integrator.rtol": 1.0}, "integrator.rtol", "DOP853.rtol must be in [1e-16, 1e-2]"),
    ({"integrator.dt": -5.0}, "integrator.dt", "DOP853.h_max"),
    ({"integrator.max_steps": 0}, "integrator.max_steps", "DOP853.max_steps"),
    ({"integrator.method": "rk4", "integrator.rtol": None}, "integrator.dt", "is required"),
    ({"output.system": "ENU"}, "output.site", "is required"),
])
def test_api_messages_name_the_scenario_key(override, key, fragment):
    override = {k: v for k, v in override.items() if v is not None}
    text = BASE
    if override.get("integrator.method") == "rk4":  # the rk4 branch reads dt only
        text = BASE.replace("rtol = 1e-10\natol = 1e-6\n", "")
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, overrides=override)
    assert info.value.key == key and fragment in str(info.value), str(info.value)


def test_integrator_spec_builds_the_api_integrator():
    from avid_warp.dynamics.integrators import DOP853, RK4

    assert loads_scenario(BASE).integrator.integrator == DOP853(rtol=1e-10, atol=1e-6)
    text = BASE.replace("rtol = 1e-10\natol = 1e-6\n", "dt = 30\nmax_steps = 500\n")
    assert loads_scenario(text).integrator.integrator == DOP853(h_max=30.0, max_steps=500)
    text = BASE.replace('method = "dop853"\nrtol = 1e-10\natol = 1e-6\n', 'method = "rk4"\ndt = 10\n')
    assert loads_scenario(text).integrator.integrator == RK4(10.0)
    from avid_warp.dynamics.stiff import Rosenbrock

    text = BASE.replace('method = "dop853"\nrtol = 1e-10\n', 'method = "rosenbrock"\nrtol = 1e-6\n')
    scenario = loads_scenario(text, overrides={"integrator.attitude_coordinates": "euler321"})
    assert scenario.integrator.integrator == Rosenbrock(rtol=1e-6, atol=1e-6)
    assert scenario.build(device="cpu").attitude_coordinates == "euler321"
    with pytest.raises(ScenarioError, match="attitude_coordinates"):
        loads_scenario(BASE, overrides={"integrator.attitude_coordinates": "euler123"})


def test_every_recorder_system_is_an_output_system(tmp_path):
    from avid_warp.scenario import OUTPUT_SYSTEMS, recorder_sinks

    assert OUTPUT_SYSTEMS == tuple(coords.SYSTEMS)
    enu = loads_scenario(BASE, overrides={"output.system": "rae", "output.site_deg": [28.5, -80.6, 3.0]}).output
    assert enu.system == "RAE"
    np.testing.assert_allclose(enu.system_options["site"], [math.radians(28.5), math.radians(-80.6), 3.0])
    face = loads_scenario(BASE, overrides={"output.system": "RUV", "output.face": {
        "r_ecf": [6378137.0, 0.0, 0.0], "q_face_to_ecf": [0.0, 0.7071067811865476, 0.0, 0.7071067811865476]}}).output
    r, q = face.system_options["face"]
    np.testing.assert_array_equal(r, [6378137.0, 0.0, 0.0])
    assert loads_scenario(BASE).output.system_options is None
    with pytest.raises(ScenarioError, match="output.site"):  # a site where the system takes none
        loads_scenario(BASE, overrides={"output.system": "LLA", "output.site": [0.0, 0.0, 0.0]})
    site = [0.5, -1.4, 0.0]
    scenario = loads_scenario(BASE, overrides={"output.system": "ENU", "output.site": site, "duration": 240.0})
    (rec,) = recorder_sinks(scenario, str(tmp_path / "enu.h5"))
    np.testing.assert_array_equal(rec.system_options["site"], site)
    sim, traj = scenario.run(device="cpu", sinks=[rec])
    data = read_run(tmp_path / "enu.h5")
    k = len(data["t"]) - 1
    rows = np.concatenate([traj.position[k], traj.velocity[k], traj.acceleration[k]], axis=1)
    expect = coords.convert(rows, "ECI", "ENU", t=data["t"][k], earth=scenario.earth, site=site)
    np.testing.assert_allclose(data["position"][k], expect[:, :3], rtol=1e-12, atol=1e-6)
