"""examples/radar_truth.py: truth at the radar's measurement times and the predicted measurement
covariance. The STM-propagated state sees the same RAE as the recorded truth; the predicted range and
elevation sigmas match a Monte Carlo of the simulation itself; the files are written."""

import importlib.util
import math
import os

import numpy as np
import pytest

from avid_warp.coords import convert

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
spec = importlib.util.spec_from_file_location("radar_truth", os.path.join(ROOT, "examples", "radar_truth.py"))
radar_truth = importlib.util.module_from_spec(spec)
spec.loader.exec_module(radar_truth)


@pytest.fixture(scope="module")
def data():
    return radar_truth.run(3.0, 30.0, device="cpu")


def test_measurements_are_inside_the_passes_and_agree_with_the_stm_state(data):
    assert len(data["t"]) > 20 and np.all(np.diff(data["t"]) > 0.0)
    np.testing.assert_array_equal(data["visible"], data["elevation"] >= math.radians(5.0))
    assert np.mean(data["visible"]) > 0.8  # the times are the passes' (a 60 s margin each side)
    np.testing.assert_allclose(data["rae_from_stm"][:, 0], data["range"], rtol=0.0, atol=1.0)  # RK4 5 s vs DOP853
    np.testing.assert_allclose(data["rae_from_stm"][:, 2], data["elevation"], rtol=0.0, atol=1e-6)


def test_predicted_sigmas_match_a_monte_carlo_of_the_simulation(data):
    """400 satellites drawn from P0, propagated by the simulation (DOP853) to the highest measurement:
    their range and elevation spreads are the predicted sigmas within the sampling error."""
    k = int(np.argmax(data["elevation"]))
    t = float(data["t"][k])
    rng = np.random.default_rng(11)
    n = 400
    sim = radar_truth._satellite("cpu")
    x0 = np.concatenate([sim.population.numpy("obj_r")[0], sim.population.numpy("obj_v")[0]])
    draws = rng.multivariate_normal(x0, radar_truth.P0, n)
    mc = radar_truth.avid_warp.Simulation("ECI", sim.gravity, device="cpu", attitude=False, capacity=n)
    mc.add_many(radar_truth.avid_warp.Body("s", 500.0, shape=radar_truth.avid_warp.Sphere(1.0)), r=draws[:, :3],
                v=draws[:, 3:])
    mc.run(t, rtol=1e-11, atol=1e-6)
    site = (radar_truth.SITE.lat, radar_truth.SITE.lon, radar_truth.SITE.h)
    rae = convert(np.concatenate([mc.population.numpy("obj_r"), mc.population.numpy("obj_v")], axis=1), "ECI",
                  "RAE", t=t, earth=mc.earth, site=site)
    tol = 4.0 / math.sqrt(2.0 * n)  # the relative standard error of a standard deviation is 1 / sqrt(2 n)
    assert np.std(rae[:, 0], ddof=1) == pytest.approx(data["sigma"][k, 0], rel=tol)
    assert np.std(rae[:, 2], ddof=1) == pytest.approx(data["sigma"][k, 2], rel=tol)


def test_writes_the_csv_and_the_plot(data, tmp_path):
    pytest.importorskip("matplotlib")
    path = tmp_path / "truth.csv"
    image = radar_truth.write(data, str(path))
    lines = path.read_text().splitlines()
    assert lines[0].startswith("t [s],range [m]") and len(lines) == 1 + len(data["t"])
    assert os.path.getsize(image) > 10_000
