"""Old output names (run-file format version 1) still work for one release, with a warning, and give
exactly what the new names give: Trajectory and RunData keys, the file's soft links, version-1 files,
``Recorder(frame=)`` and ``export_usd`` dicts."""

import h5py
import numpy as np
import pytest

import avid_warp as aw
from avid_warp.io.recorder import Recorder
from avid_warp.io.run_file import FORMAT_VERSION, RENAMED_VARIABLES, read_run
from avid_warp.io.usd import export_usd

pytestmark = pytest.mark.filterwarnings("default::avid_warp._deprecated.AvidWarpDeprecationWarning")


def _run(tmp_path, compression=None, **recorder):
    sim = aw.Simulation(device="cpu")
    sim.add(aw.Body("ball", 2.0, shape=aw.Sphere(0.5)), r=[7.0e6, 0.0, 0.0], v=[0.0, 7.546e3, 0.0],
            omega=[0.01, 0.02, 0.03])
    path = tmp_path / "run.h5"
    traj = sim.run(120.0, record_every=60.0, sinks=[Recorder(path, compression=compression, **recorder)])
    return traj, path


def test_trajectory_old_attributes_warn_and_match(tmp_path):
    traj, _ = _run(tmp_path)
    for old, new in RENAMED_VARIABLES.items():
        with pytest.deprecated_call(match=new):
            old_value = getattr(traj, old)
        np.testing.assert_array_equal(old_value, getattr(traj, new))


@pytest.mark.parametrize("compression", [None, "lzf"])
def test_file_keeps_soft_links_from_the_old_names(tmp_path, compression):
    traj, path = _run(tmp_path, compression)
    with h5py.File(path, "r") as f:
        assert f.attrs["format_version"] == FORMAT_VERSION == 2
        assert f.attrs["system"] == f.attrs["frame"] == "ECI"
        for old, new in RENAMED_VARIABLES.items():
            link = f.get(old, getlink=True)
            assert isinstance(link, h5py.SoftLink) and link.path == "/" + new  # a link, not a second copy
            np.testing.assert_array_equal(f[old][()], f[new][()])
    run = read_run(path)
    np.testing.assert_array_equal(run["q"], traj.q)
    for old, new in RENAMED_VARIABLES.items():
        with pytest.deprecated_call(match=new):
            np.testing.assert_array_equal(run[old], run[new])
        assert old in run and old not in list(run)  # readable, but only the new names are listed


def test_version_1_file_reads_with_the_new_names(tmp_path):
    traj, path = _run(tmp_path)
    with h5py.File(path, "r+") as f:  # turn it into the layout version 1 wrote
        for old, new in RENAMED_VARIABLES.items():
            del f[old]
            f.move(new, old)
        f.attrs["format_version"] = 1
        del f.attrs["system"]
    run = read_run(path)
    np.testing.assert_array_equal(run["q"], traj.q)
    np.testing.assert_array_equal(run["omega"], traj.omega)
    assert run.meta["system"] == "ECI"
    export_usd(path, tmp_path / "v1.usda")  # streams the old names too
    assert (tmp_path / "v1.usda").stat().st_size > 0


def test_recorder_frame_keyword_warns_and_sets_the_system(tmp_path):
    with pytest.deprecated_call(match="system="):
        rec = Recorder(tmp_path / "x.h5", frame="LLA")
    assert rec.system == Recorder(tmp_path / "y.h5", system="LLA").system == "LLA"
    with pytest.raises(TypeError, match="both frame="):
        Recorder(tmp_path / "z.h5", frame="LLA", system="ECF")


def test_export_usd_dict_with_old_quaternion_key(tmp_path):
    traj, _ = _run(tmp_path)
    new = {"t": traj.t, "position": traj.position, "q": traj.q}
    old = {"t": traj.t, "position": traj.position, "quaternion": traj.q}
    export_usd(new, tmp_path / "new.usda")
    with pytest.deprecated_call(match="'q'"):
        export_usd(old, tmp_path / "old.usda")
    assert (tmp_path / "new.usda").read_text() == (tmp_path / "old.usda").read_text()
