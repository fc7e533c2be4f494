"""Every example and every shipped scenario is exercised: each ``examples/*.py`` has a physics test (listed in
``EXAMPLE_TESTS``, which this file checks against the folder and the test files) and its ``main()`` runs with
small arguments; each ``assets/scenarios/*.toml`` runs through the real ``avid-warp run`` command (short
settings from ``SCENARIO_OVERRIDES``) and its file holds complete, finite rows that start at the scenario's
initial state. A new example or scenario without an entry here fails ``test_every_example_and_scenario_is_tested``."""

import ast
import glob
import importlib.util
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from avid_warp import read_run
from avid_warp.constants import WGS84_A
from avid_warp.scenario import load_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

EXAMPLE_TESTS = {
    "fragmentation_cascade": "tests/test_fragmentation_events.py::test_cascade_example_spawns_generations_and_keeps_mass",
    "debris_field": "tests/test_examples.py::test_debris_field_small",
    "launch_ecf": "tests/test_examples.py::test_launch_without_rotation_is_the_parabola",
    "leo_debris": "tests/test_examples.py::test_leo_debris_keeps_the_zonal_invariants",
    "leo_decay": "tests/test_leo_decay.py::test_leo_decay_lifetime_matches_the_averaged_decay_equation",
    "leo_raise_and_avoid": "tests/test_propulsion_examples.py::test_leo_avoidance_burn_reaches_the_requested_miss",
    "missile_boost": "tests/test_propulsion_examples.py::"
                     "test_missile_boost_burnout_matches_solve_ivp_and_the_motor_integrals",
    "missile_separation": "tests/test_fragmentation_events.py::"
                          "test_missile_separation_example_conserves_momenta_and_tumbles",
    "radar_truth": "tests/test_radar_truth.py::test_predicted_sigmas_match_a_monte_carlo_of_the_simulation",
    "reentry_weathervane": "tests/test_aero_eom.py::test_reentry_weathervane_example_oscillates_and_damps_in_amplitude",
    "tumbling_rocket_body": "tests/test_examples.py::test_rocket_body_momentum_changes_by_the_torque_integral",
    "user_force": "tests/test_forces.py::test_drag_example_decays_at_the_analytic_rate",
}
"""Example (file stem) -> the test that checks the physics of its ``run(...)`` result."""

EXAMPLE_MAIN_ARGS = {
    "fragmentation_cascade": ["--n", "20", "--hours", "0.05", "--margin", "1000", "--device", "cpu"],
    "debris_field": ["--n", "10", "--duration", "240", "--device", "cpu"],
    "launch_ecf": ["--n", "3", "--duration", "10", "--device", "cpu"],
    "leo_debris": ["--n", "10", "--hours", "0.05", "--device", "cpu"],
    "leo_decay": ["--n", "5", "--days", "0.5", "--device", "cpu"],
    "leo_raise_and_avoid": ["--n", "10", "--device", "cpu"],
    "missile_boost": ["--duration", "80", "--device", "cpu"],
    "radar_truth": ["--hours", "2", "--every", "60", "--device", "cpu"],
    "reentry_weathervane": ["--duration", "2", "--device", "cpu"],
    "missile_separation": ["--duration", "80", "--device", "cpu"],
    "tumbling_rocket_body": ["--duration", "120", "--device", "cpu"],
    "user_force": ["--n", "3", "--days", "0.05", "--device", "cpu"],
}
"""Example -> command-line arguments that make its ``main()`` small (the README's first command runs
``examples/leo_debris.py`` with its defaults)."""

SCENARIO_OVERRIDES = {
    "debris_field": ["duration=240.0", "output.record_every=120.0", "populations[0].count=20"],
    "launch_ecf": ["duration=20.0", "output.record_every=5.0"],
    "reentry_capsule": ["duration=4.0", "output.record_every=2.0"],
    "orbit_raise": ["duration=120.0", "output.record_every=60.0", "manoeuvres[1].time=100.0",
                    "manoeuvres[2].time=30.0"],
    "tumbling_rocket_body": ["duration=120.0", "output.record_every=60.0"],
}
"""Shipped scenario (file stem) -> ``-o`` overrides for a short run."""


def stems(pattern):
    return sorted(os.path.splitext(os.path.basename(p))[0] for p in glob.glob(os.path.join(ROOT, pattern)))


def test_every_example_and_scenario_is_tested():
    assert stems("examples/*.py") == sorted(EXAMPLE_TESTS), "add the new example to EXAMPLE_TESTS with its test"
    assert stems("examples/*.py") == sorted(EXAMPLE_MAIN_ARGS), "add small main() arguments to EXAMPLE_MAIN_ARGS"
    assert stems("assets/scenarios/*.toml") == sorted(SCENARIO_OVERRIDES), "add the scenario to SCENARIO_OVERRIDES"
    for name, where in EXAMPLE_TESTS.items():
        path, func = where.split("::")
        tree = ast.parse(open(os.path.join(ROOT, path), encoding="utf-8").read())
        names = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
        assert func in names, f"{name}: {where} does not exist"
        with open(os.path.join(ROOT, path), encoding="utf-8") as fh:
            assert name in fh.read(), f"{where} does not use the example {name!r}"


def example(name):
    spec = importlib.util.spec_from_file_location(f"example_main_{name}", os.path.join(ROOT, "examples", f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", sorted(EXAMPLE_MAIN_ARGS))
def test_example_main_runs_small(name, capsys):
    """Every example follows the style rule: ``run(...)`` returns data, ``main(argv)`` prints a summary of it."""
    module = example(name)
    assert callable(module.run) and callable(module.main)
    data = module.main(EXAMPLE_MAIN_ARGS[name])
    assert data is not None, f"{name}.main() must return the data of run(...)"
    out = capsys.readouterr().out
    assert out.strip(), f"{name}.main() printed nothing"
    assert "nan" not in out.lower()


def avid_warp_command():
    exe = shutil.which("avid-warp", path=os.path.dirname(sys.executable))
    return [exe] if exe else [sys.executable, "-m", "avid_warp.cli"]


@pytest.mark.parametrize("name", sorted(SCENARIO_OVERRIDES))
def test_shipped_scenario_runs_through_the_cli(name, tmp_path):
    scenario_path = os.path.join(ROOT, "assets", "scenarios", f"{name}.toml")
    overrides = SCENARIO_OVERRIDES[name]
    out = tmp_path / f"{name}.h5"
    args = [a for o in overrides for a in ("-o", o)]
    proc = subprocess.run(avid_warp_command() + ["run", scenario_path, *args, "--out", str(out), "--device", "cpu",
                                                 "--no-progress"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = read_run(out)
    scenario = load_scenario(scenario_path, overrides=overrides)
    n_rows = round(abs(scenario.duration) / scenario.output.record_every) + 1
    assert data.meta["complete"] and int(data.meta["complete_rows"]) == n_rows
    assert data["t"].shape == (n_rows,) and data["t"][-1] == pytest.approx(scenario.duration)
    n_obj = scenario.obj_count
    assert data["position"].shape == (n_rows, n_obj, 3)
    for key in ("position", "velocity", "acceleration", "euler_321", "euler_rates", "angular_acceleration"):
        assert np.all(np.isfinite(data[key])), key
    # the file starts at the scenario's initial state (output frame = simulation frame here) ...
    assert scenario.output.system == scenario.frame
    r0 = np.concatenate([[b.r for b in scenario.bodies]] + [p.r for p in scenario.populations]).reshape(-1, 3)
    np.testing.assert_allclose(data["position"][0], r0, rtol=1e-14, atol=1e-6)
    # ... and every object stays above the ground (none of these scenarios reaches it)
    assert np.all(np.linalg.norm(data["position"], axis=-1) > WGS84_A - 22e3)
    # nothing but the named output was written next to the run
    assert sorted(os.listdir(tmp_path)) == [out.name]


def test_readme_first_simulation_block_runs_and_keeps_its_orbit():
    """The README's "A first simulation" code (its first ```python block), run as written on the CPU
    (Warp's default device here): 91 rows over 5400 s on a near-circular orbit, finite outputs."""
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        text = f.read()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    scope = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - the project's own README
    traj = scope["traj"]
    assert traj.position.shape == (91, 1, 3) and traj.euler_321.shape == (91, 1, 3)
    radius = np.linalg.norm(traj.position[:, 0], axis=1)
    assert np.all(np.abs(radius - 7.0e6) < 30e3)  # a near-circular LEO orbit, J2 wobble only
    assert np.all(np.isfinite(traj.angular_acceleration))
