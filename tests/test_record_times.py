"""Outputs at given measurement times (``run(record_times=)``): every object lands on each time, so the
18 ground-truth variables there are the integrator's own state (checked against Kepler's closed form
at irregular times and against stopping the run at each of them), written by the sinks in any output
system; bad times are refused before anything opens."""

import numpy as np
import pytest

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.dynamics.kepler import propagate
from avid_warp.io.recorder import Recorder, read_run

R0 = np.array([7.0e6, 0.0, 0.0])
V0 = np.array([0.0, 7.4e3, 1.5e3])  # slightly elliptic, above the surface
TIMES = np.array([0.37, 13.7, 100.0, 101.25, 333.3, 1111.1, 2999.99])


def _sim(frame="ECI"):
    sim = Simulation(frame, GravityModel.point_mass(), device="cpu", attitude=False, exact="off")
    sim.add(Body("a", 1.0, shape=Sphere(0.1)), r=R0, v=V0)
    sim.add(Body("b", 1.0, shape=Sphere(0.1)), r=1.1 * R0, v=(0.0, 6.9e3, 0.0))
    return sim


def test_outputs_at_measurement_times_are_the_integrated_state():
    traj = _sim().run(3000.0, record_times=TIMES, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(traj.t, np.concatenate([[0.0], TIMES, [3000.0]]))
    for k, t in enumerate(traj.t):
        r, v = propagate(R0, V0, t, mu=GravityModel.point_mass().mu) if t else (R0, V0)
        assert np.linalg.norm(traj.position[k, 0] - r) < 1e-4 and np.linalg.norm(traj.velocity[k, 0] - v) < 1e-7
    # the same states as a run stopped at each time (the step lands there either way)
    stepped = _sim()
    rows = [stepped.run(b - a, rtol=1e-12, atol=1e-9).position[-1] for a, b in zip(traj.t[:-1], traj.t[1:])]
    np.testing.assert_array_equal(np.array(rows), traj.position[1:])
    # interpolating a 60 s grid instead would be metres off (a cubic through an orbit's arc is not exact)
    grid = _sim().run(3000.0, record_every=60.0, rtol=1e-12, atol=1e-9)
    off = np.interp(1111.1, grid.t, grid.position[:, 0, 0]) - traj.position[6, 0, 0]
    assert abs(off) > 1.0


def test_sinks_write_the_measurement_times_in_the_output_system(tmp_path):
    path = tmp_path / "meas.h5"
    _sim("ECF").run(500.0, record_times=TIMES[:4], sinks=[Recorder(path, system="LLA")], rtol=1e-11)
    run = read_run(path)
    np.testing.assert_array_equal(run["t"], np.concatenate([[0.0], TIMES[:4], [500.0]]))
    assert np.all(np.isfinite(run["position"]))


@pytest.mark.parametrize("kwargs, message", [
    ({"record_times": [10.0, 5.0]}, "strictly increasing"),
    ({"record_times": [0.0, 5.0]}, "start excluded"),
    ({"record_times": [5.0, 700.0]}, "must lie in the run's span"),
    ({"record_times": [[5.0]]}, "1-D"),
    ({"record_times": [5.0], "record_every": 100.0}, "not both"),
    ({"record_times": [5.0], "integrator": "rk4", "dt": 1.0}, "adaptive integrator"),
])
def test_bad_measurement_times_are_refused(tmp_path, kwargs, message):
    path = tmp_path / "never.h5"
    with pytest.raises(ValueError, match=message):
        _sim().run(600.0, sinks=[Recorder(path)], **kwargs)
    assert not path.exists()
