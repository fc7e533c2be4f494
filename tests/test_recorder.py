"""HDF5 recorder: round trip against the in-memory Trajectory, ECI <-> ECF outputs against an independent
transform (scipy rotations), crash safety under SIGINT / SIGKILL, a population growing mid-run."""

import os
import signal
import sys

import h5py
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import avid_warp
from avid_warp.io.recorder import COLLISION_FIELDS, VARIABLES, Recorder, read_run
from helpers import signal_after_rows

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
THETA0 = 0.3  # Earth rotation angle at the epoch [rad]

# Shared by the tests and the subprocess that is killed: a small mixed population in LEO.
BUILD = r'''
import numpy as np
import avid_warp

def build(device, frame="ECI", n=5):
    """n bodies of mixed shapes on distinct LEO orbits, tumbling; state given in ``frame``."""
    from helpers import elements_to_state
    earth = avid_warp.Earth(theta_epoch=0.3)
    sim = avid_warp.Simulation(frame, avid_warp.GravityModel.point_mass(), earth=earth, device=device)
    shapes = [avid_warp.Sphere(1.0), avid_warp.Ellipsoid(1.0, 2.0, 3.0), avid_warp.Cylinder(0.5, 2.0),
              avid_warp.Cone(1.0, 2.0), avid_warp.Box(1.0, 2.0, 3.0)]
    rng = np.random.default_rng(7)
    c, s = np.cos(-0.3), np.sin(-0.3)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    w_e = np.array([0.0, 0.0, earth.omega])
    for i in range(n):
        r, v = elements_to_state(7.0e6 + 5e4 * i, 0.001 * (i + 1), 0.3 + 0.25 * i, 0.4 * i, 0.2, 0.5 * i)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        if frame == "ECF":
            r = rz @ r
            v = rz @ v - np.cross(w_e, r)
            h = -0.15  # half of -theta0: q_ecf = Rz(-theta0) q_eci
            x, y, z, w = q
            q = np.array([np.cos(h) * x - np.sin(h) * y, np.cos(h) * y + np.sin(h) * x,
                          np.cos(h) * z + np.sin(h) * w, np.cos(h) * w - np.sin(h) * z])
        sim.add(avid_warp.Body(f"b{i}", 10.0 + i, shape=shapes[i % 5]), r=r, v=v, q=q,
                omega=rng.normal(size=3) * 0.05)
    return sim
'''
_ns = {}
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
exec(BUILD, _ns)
build = _ns["build"]


def rot_z(theta):
    return Rotation.from_rotvec([0.0, 0.0, theta])


def eci_to_ecf_reference(t, r, v, a, q, w_body, omega_e):
    """Independent ECI -> ECF of one time's rows (scipy rotations); returns r, v, a, q, euler, body rates
    relative to ECF."""
    rot = rot_z(-(THETA0 + omega_e * t))
    w = np.array([0.0, 0.0, omega_e])
    r_f = rot.apply(r)
    v_f = rot.apply(v) - np.cross(w, r_f)
    a_f = rot.apply(a) - 2.0 * np.cross(w, v_f) - np.cross(w, np.cross(w, r_f))
    att = rot * Rotation.from_quat(q)
    yaw_pitch_roll = att.as_euler("ZYX")  # intrinsic z-y'-x'': the 3-2-1 sequence
    w_rel = w_body - att.inv().apply(w)  # body rate relative to ECF, body axes
    return r_f, v_f, a_f, att, yaw_pitch_roll[:, ::-1], w_rel


def body_rates_from_euler_rates(euler, rates):
    """p, q, r from 3-2-1 Euler angles and their rates (the forward kinematic relation)."""
    roll, pitch = euler[:, 0], euler[:, 1]
    d_roll, d_pitch, d_yaw = rates.T
    p = d_roll - d_yaw * np.sin(pitch)
    q = d_pitch * np.cos(roll) + d_yaw * np.cos(pitch) * np.sin(roll)
    r = -d_pitch * np.sin(roll) + d_yaw * np.cos(pitch) * np.cos(roll)
    return np.stack([p, q, r], axis=1)


def close_rel(a, b, rel, floor=0.0):
    err = np.linalg.norm(a - b, axis=-1)
    scale = np.linalg.norm(b, axis=-1)
    assert np.all(err <= rel * scale + floor), (err.max(), (err / np.maximum(scale, 1e-300)).max())


@pytest.mark.parametrize("frame, compression", [("ECI", None), ("ECF", "gzip")])
def test_round_trip_is_bit_exact_in_the_simulation_frame(device, tmp_path, frame, compression):
    sim = build(device, frame)
    path = tmp_path / "run.h5"
    rec = Recorder(path, system=frame, chunk_times=4, compression=compression, scenario_text="name = 'x'\n")
    traj = sim.run(1200.0, record_every=120.0, sinks=[rec], store=True)
    run = read_run(path)
    assert len(run["t"]) == len(traj) == 11
    np.testing.assert_array_equal(run["t"], traj.t)
    for name in VARIABLES:
        np.testing.assert_array_equal(run[name], traj[name], err_msg=name)  # NaN/inf compare equal
    meta = run.meta
    assert meta["complete"] is True and meta["complete_until"] == traj.t[-1] and meta["complete_rows"] == 11
    assert meta["frame"] == frame and meta["sim_frame"] == frame and meta["scenario"] == "name = 'x'\n"
    assert set(meta["versions"]) == {"avid_warp", "warp", "numpy", "h5py"}
    assert meta["versions"]["h5py"] == h5py.__version__
    assert meta["units"]["position"] == "m" and meta["units"]["angular_acceleration"] == "rad/s^2"
    assert list(run["name"]) == [f"b{i}" for i in range(5)] and list(run["id"]) == list(range(5))
    np.testing.assert_array_equal(run["shape_id"], [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(run["mass"], 10.0 + np.arange(5))
    # plain h5py sees chunked, resizable datasets of the documented shapes
    with h5py.File(path, "r") as f:
        ds = f["position"]
        assert ds.shape == (11, 5, 3) and ds.maxshape == (None, None, 3) and ds.chunks[0] == 4
        assert f["q"].shape == (11, 5, 4) and f["active"].dtype == np.bool_
        assert (ds.compression == "gzip") == (compression == "gzip")
        assert f["collisions/time"].shape == (0,) and f["collisions/time"].maxshape == (None,)


def test_ecf_output_equals_independent_transform_of_eci(device, tmp_path):
    sim = build(device, "ECI")
    omega_e = sim.earth.omega
    paths = {f: tmp_path / f"{f}.h5" for f in ("ECI", "ECF")}
    traj = sim.run(1800.0, record_every=300.0, sinks=[Recorder(p, system=f) for f, p in paths.items()])
    eci, ecf = read_run(paths["ECI"]), read_run(paths["ECF"])
    assert ecf.meta["frame"] == "ECF" and ecf.meta["sim_frame"] == "ECI"
    for k, t in enumerate(traj.t):
        r, v, a, att, euler, w_rel = eci_to_ecf_reference(t, eci["position"][k], eci["velocity"][k],
                                                          eci["acceleration"][k], eci["q"][k],
                                                          eci["omega"][k], omega_e)
        close_rel(ecf["position"][k], r, 1e-12)
        close_rel(ecf["velocity"][k], v, 1e-11)
        close_rel(ecf["acceleration"][k], a, 1e-11)
        got = Rotation.from_quat(ecf["q"][k])
        assert np.max(np.abs(got.as_matrix() - att.as_matrix())) < 1e-12
        assert np.allclose(np.abs(np.einsum("ij,ij->i", ecf["q"][k], att.as_quat())), 1.0, atol=1e-12)
        assert np.max(np.abs(ecf["euler_321"][k] - euler)) < 1e-10
        # Euler rates in ECF map back to the body rate relative to the ECF frame
        back = body_rates_from_euler_rates(ecf["euler_321"][k], ecf["euler_rates"][k])
        close_rel(back, w_rel, 1e-9)
        # body-axis quantities do not depend on the frame
        np.testing.assert_array_equal(ecf["omega"][k], eci["omega"][k])
        np.testing.assert_array_equal(ecf["angular_acceleration"][k], eci["angular_acceleration"][k])
    # the ECF rates are not the ECI ones: the Earth's spin is taken out
    assert np.max(np.abs(ecf["euler_rates"] - eci["euler_rates"])) > 1e-5


def test_ecf_simulation_recorded_in_eci_matches_the_eci_simulation(device, tmp_path):
    """ECF -> ECI with the rotating-frame terms, against an independent run in ECI (integration error)."""
    runs = {}
    for frame in ("ECI", "ECF"):
        sim = build(device, frame)
        sim.run(1200.0, record_every=300.0, rtol=1e-13, atol=1e-12, sinks=[Recorder(tmp_path / f"{frame}.h5")])
        runs[frame] = read_run(tmp_path / f"{frame}.h5")
    eci, from_ecf = runs["ECI"], runs["ECF"]
    assert from_ecf.meta["sim_frame"] == "ECF" and from_ecf.meta["frame"] == "ECI"
    close_rel(from_ecf["position"], eci["position"], 1e-9)
    close_rel(from_ecf["velocity"], eci["velocity"], 1e-9)
    close_rel(from_ecf["acceleration"], eci["acceleration"], 1e-9)  # gravity only: the fictitious terms cancel
    dq = np.abs(np.einsum("tni,tni->tn", from_ecf["q"], eci["q"]))
    assert np.all(np.abs(dq - 1.0) < 1e-9)
    assert np.max(np.abs(from_ecf["euler_rates"] - eci["euler_rates"])) < 1e-8


def test_geodetic_output_agrees_with_pymap3d(device, tmp_path):
    pymap3d = pytest.importorskip("pymap3d")
    sim = build(device, "ECI", n=3)
    sim.run(600.0, record_every=300.0, sinks=[Recorder(tmp_path / "lla.h5", system="LLA"),
                                              Recorder(tmp_path / "ecf.h5", system="ECF")])
    lla, ecf = read_run(tmp_path / "lla.h5"), read_run(tmp_path / "ecf.h5")
    assert lla.meta["attitude_frame"] == "ECF" and lla.meta["units"]["position"] == "rad, rad, m"
    x, y, z = np.moveaxis(ecf["position"], -1, 0)
    lat, lon, h = pymap3d.ecef2geodetic(x, y, z, deg=False)
    # pymap3d's own geodetic solution is good to a few 1e-10 rad (~2 mm)
    assert np.max(np.abs(lla["position"][..., 0] - lat)) < 2e-9
    assert np.max(np.abs(np.angle(np.exp(1j * (lla["position"][..., 1] - lon))))) < 1e-12
    assert np.max(np.abs(lla["position"][..., 2] - h)) < 1e-2
    np.testing.assert_array_equal(lla["q"], ecf["q"])


KILLED = r'''
import sys, time
sys.path.insert(0, {tests!r})
exec({build!r})
from avid_warp.io.recorder import Recorder

class Slow:
    def open(self, sim, meta): pass
    def write(self, t, sample):
        print(f"row {{t}}", flush=True)
        time.sleep(0.05)
    def close(self, complete): pass

sim = build("cpu")
sim.run(2000 * 60.0, record_every=60.0, sinks=[Recorder({path!r}, chunk_times=8, compression={compression!r}), Slow()],
        store=False)
'''


@pytest.mark.parametrize("sig, compression", [(signal.SIGINT, None), (signal.SIGKILL, None), (signal.SIGKILL, "lzf"),
                                              (signal.SIGKILL, "gzip"), (signal.SIGKILL, 1), (signal.SIGKILL, 9)])
def test_killed_run_leaves_a_readable_complete_prefix(tmp_path, sig, compression):
    """A recording process interrupted (SIGINT) or killed (SIGKILL) mid-run, with every compression the
    Recorder offers (rows are written uncompressed during the run); CPU device in a subprocess."""
    path = str(tmp_path / "killed.h5")
    code = KILLED.format(tests=os.path.join(ROOT, "tests"), build=BUILD, path=path, compression=compression)
    proc = signal_after_rows(code, 12, sig, root=ROOT)
    assert proc.returncode != 0  # it did not finish its 2000 rows
    run = read_run(path)
    rows = run.meta["complete_rows"]
    assert 12 <= rows < 2001 and run.meta["complete"] is False
    assert run.meta["complete_until"] == run["t"][-1] == 60.0 * (rows - 1)
    with h5py.File(path, "r") as f:  # plain h5py opens it too; at most one row past complete_rows
        assert f["position"].shape[0] in (rows, rows + 1)
        if sig == signal.SIGKILL:  # no close ran: the rows are as written, uncompressed
            assert f["position"].compression is None
    # the prefix equals an uninterrupted run of the same length (same device, deterministic)
    ref = build("cpu").run((rows - 1) * 60.0, record_every=60.0)
    for name in VARIABLES:
        np.testing.assert_array_equal(run[name], ref[name], err_msg=name)


class Spawner:
    """A sink that appends a fragment after given output rows (stands in for a break-up event)."""

    def __init__(self, rows):
        self.rows = set(rows)
        self.k = 0
        self.samples = []

    def open(self, sim, meta):
        self.sim = sim

    def write(self, t, sample):
        self.samples.append((t, {k: np.array(v, copy=True) for k, v in sample.items()}))
        if self.k in self.rows:
            r = sample["position"][0] + [10.0, 0.0, 0.0]
            self.sim.add(avid_warp.Body(f"frag{self.k}", 0.5, shape=avid_warp.Box(0.1, 0.2, 0.3)),
                         r=r, v=sample["velocity"][0] + [0.0, 1.0, 0.0])
        self.k += 1

    def close(self, complete):
        pass


def test_population_growing_between_writes(device, tmp_path):
    sim = build(device, "ECI", n=3)
    spawn = Spawner(rows=[1, 3])
    path = tmp_path / "grow.h5"
    sim.run(600.0, integrator="rk4", dt=2.0, record_every=100.0, sinks=[Recorder(path, chunk_times=2), spawn],
            store=False)
    run = read_run(path)
    assert run["position"].shape == (7, 5, 3) and run["active"].shape == (7, 5)
    assert list(run["name"]) == ["b0", "b1", "b2", "frag1", "frag3"]
    np.testing.assert_array_equal(run["first_row"], [0, 0, 0, 2, 4])
    np.testing.assert_array_equal(run["shape_id"], [0, 1, 2, 4, 4])
    for k, (t, sample) in enumerate(spawn.samples):
        n = sample["position"].shape[0]
        assert run["t"][k] == t
        for name in VARIABLES:
            np.testing.assert_array_equal(run[name][k, :n], sample[name], err_msg=name)
        # objects that did not exist yet: inactive, NaN state
        assert not run["active"][k, n:].any()
        assert np.isnan(run["position"][k, n:]).all() and np.isnan(run["q"][k, n:]).all()
    assert [s["position"].shape[0] for _, s in spawn.samples] == [3, 3, 4, 4, 5, 5, 5]


def test_collision_log_and_input_checks(device, tmp_path):
    sim = build(device, "ECI", n=2)
    rec = Recorder(tmp_path / "c.h5")

    class Logger:
        def open(self, sim, meta):
            pass

        def write(self, t, sample):
            m = 2
            rec.log_collisions({"time": np.full(m, t), "id_a": [0, 0], "id_b": [1, 1],
                                "point": sample["position"][:m], "normal": np.tile([1.0, 0.0, 0.0], (m, 1)),
                                "impulse": [1.0, 2.0], "rel_speed": [3.0, 4.0], "energy_lost": [5.0, 6.0]})

        def close(self, complete):
            pass

    sim.run(200.0, record_every=100.0, sinks=[rec, Logger()])
    run = read_run(tmp_path / "c.h5")
    col = run["collisions"]
    assert set(col) == set(COLLISION_FIELDS)
    np.testing.assert_array_equal(col["time"], [0.0, 0.0, 100.0, 100.0, 200.0, 200.0])
    assert col["point"].shape == (6, 3) and col["id_b"].dtype == np.int64
    np.testing.assert_array_equal(col["point"][4:], run["position"][2])
    assert run.meta["collision_units"]["energy_lost"] == "J"
    with pytest.raises(RuntimeError, match="open run"):
        rec.log_collisions({})
    with pytest.raises(ValueError, match="system"):
        Recorder(tmp_path / "x.h5", system="GALACTIC")
    with pytest.raises(ValueError, match="chunk_times"):
        Recorder(tmp_path / "x.h5", chunk_times=0)
    with pytest.raises(ValueError, match="compression"):
        Recorder(tmp_path / "x.h5", compression="zstd")
    bad = Recorder(tmp_path / "bad.h5")
    bad.open(sim, {})
    try:
        with pytest.raises(ValueError, match="missing"):
            bad.log_collisions({"time": [0.0]})
        good = {name: np.zeros((1,) + spec[0]) for name, spec in COLLISION_FIELDS.items()}
        with pytest.raises(ValueError, match="point"):
            bad.log_collisions(dict(good, point=np.zeros((1, 2))))
    finally:
        bad.close(False)
    with pytest.raises(RuntimeError, match="already recorded"):
        bad.open(sim, {})
