"""Output faults of ``avid-warp run`` and of the sinks: SIGKILL with every compression, a full disk
(writes failing with EFBIG under RLIMIT_FSIZE), overwriting, checks before the run, exit codes,
Ctrl-C while the scenario is prepared.

The subprocess tests run the real command (``python -m avid_warp.cli run``) on the debris-field
scenario made small with ``-o`` overrides."""

import errno
import os
import re
import resource
import signal
import subprocess
import sys
import threading
import time

import h5py
import numpy as np
import pytest

from avid_warp.io.recorder import VARIABLES, OutputError, Recorder, estimate_file_bytes, read_run
from avid_warp.cli.run import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_INVALID, EXIT_OK, EXIT_OUTPUT,
                               add_run_arguments)
from avid_warp.cli.run import main as run_cli_main
from avid_warp.scenario import load_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENARIO = os.path.join(ROOT, "assets", "scenarios", "debris_field.toml")
EVERY = 60.0  # output interval of the small runs [s]
SMALL = ["populations[0].count=20", f"output.record_every={EVERY}"]
LONG = SMALL + ["duration=576000"]  # 9,601 rows: about 30 s, far longer than any test waits
ENV = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""), PYTHONUNBUFFERED="1")
_REFERENCE = {}


def cli(*args):
    return [sys.executable, "-m", "avid_warp.cli", "run", *args]


def overrides(items):
    return [x for item in items for x in ("-o", item)]


def reference(rows):
    """Arrays (t and VARIABLES) of the first ``rows`` output rows of the small scenario, from an
    uninterrupted in-memory run on the CPU (each output interval starts from the state at its start, so
    the rows of a shorter run are those of a longer one); the longest run so far is cached."""
    if _REFERENCE.get("rows", 0) < rows:
        n = max(rows, 2 * _REFERENCE.get("rows", 0), 80)
        scenario = load_scenario(SCENARIO, overrides=SMALL + [f"duration={(n - 1) * EVERY}"])
        traj = scenario.run(device="cpu")[1]
        _REFERENCE.update({name: np.asarray(traj[name]) for name in VARIABLES}, t=np.asarray(traj.t), rows=n)
    return {name: _REFERENCE[name][:rows] for name in ("t",) + VARIABLES}


def assert_rows_equal_reference(run):
    """The complete rows of ``run`` equal an uninterrupted in-memory run, bit for bit."""
    ref = reference(run.meta["complete_rows"])
    for name in ("t",) + VARIABLES:
        np.testing.assert_array_equal(run[name], ref[name], err_msg=name)


class Watched:
    """A subprocess whose stderr is collected by a thread; a watchdog kills it after ``limit`` s."""

    def __init__(self, cmd, limit=120.0, **kwargs):
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, cwd=ROOT,
                                     **kwargs)
        self.err = b""
        self.out = b""
        self._lock = threading.Lock()
        self._readers = [threading.Thread(target=self._read, args=(self.proc.stderr, "err"), daemon=True),
                         threading.Thread(target=self._read, args=(self.proc.stdout, "out"), daemon=True)]
        for r in self._readers:
            r.start()
        self._watchdog = threading.Timer(limit, self.proc.kill)
        self._watchdog.start()

    def _read(self, stream, name):
        while True:
            chunk = stream.read1(4096)
            if not chunk:
                return
            with self._lock:
                setattr(self, name, getattr(self, name) + chunk)

    def wait_for(self, predicate, timeout=90.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                text = self.err.decode(errors="replace")
            if predicate(text):
                return text
            if self.proc.poll() is not None:
                raise AssertionError(f"the command ended (rc {self.proc.returncode}) early:\n{text[-3000:]}")
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting; stderr so far:\n{text[-3000:]}")

    def finish(self, timeout=90.0):
        try:
            self.proc.wait(timeout=timeout)
        finally:
            self._watchdog.cancel()
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
        for r in self._readers:
            r.join(timeout=10)
        return self.proc.returncode, self.out.decode(errors="replace"), self.err.decode(errors="replace")


def progress_time(text):
    """Last simulated time shown by the progress line [s], or -1."""
    found = re.findall(r"t = ([0-9.e+]+) s", text)
    return float(found[-1]) if found else -1.0


# ---------------------------------------------------------------------------------------------
# 1. SIGKILL with every compression


@pytest.mark.parametrize("compression", ["none", "lzf", "gzip"])
def test_sigkill_keeps_every_complete_row_with_every_compression(tmp_path, compression):
    out = tmp_path / "k.h5"
    run = Watched(cli(SCENARIO, "--device", "cpu", "--out", str(out),
                      *overrides(LONG + [f"output.compression={compression}"])))
    # the progress line is the last sink: a time it shows is written and flushed by the recorder
    run.wait_for(lambda text: progress_time(text) >= 2 * EVERY)
    run.proc.send_signal(signal.SIGKILL)
    rc, _, err = run.finish()
    assert rc == -signal.SIGKILL, err[-2000:]
    data = read_run(out)  # opened only now that the writer is dead
    assert data.meta["complete"] is False and data.meta["complete_rows"] >= 3
    assert data.meta["complete_until"] == data["t"][-1] == EVERY * (data.meta["complete_rows"] - 1)
    assert_rows_equal_reference(data)
    with h5py.File(out, "r") as f:  # rows are written uncompressed while the run goes
        assert f["position"].compression is None and f.attrs["compression"] == "none"  # what the data has
        assert f.attrs["compression_pending"] == compression


@pytest.mark.parametrize("compression, level", [("lzf", None), ("gzip", 4)])
def test_compression_is_applied_when_the_run_ends(tmp_path, compression, level):
    plain, packed = tmp_path / "plain.h5", tmp_path / "packed.h5"
    common = ["--device", "cpu", "--no-progress", *overrides(SMALL + ["duration=1200"])]
    assert run_cli_main([SCENARIO, "--out", str(plain), *common]) == EXIT_OK
    assert run_cli_main([SCENARIO, "--out", str(packed), *common, "-o", f"output.compression={compression}"]) == 0
    a, b = read_run(plain), read_run(packed)
    for name in ("t",) + VARIABLES + ("name", "mass", "first_row"):
        np.testing.assert_array_equal(b[name], a[name], err_msg=name)
    with h5py.File(packed, "r") as f:
        assert f["position"].compression == compression and f["position"].compression_opts == level
        assert f.attrs["compression"] == compression and f.attrs["complete"]
        assert "compression_pending" not in f.attrs
    assert os.path.getsize(packed) < os.path.getsize(plain)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["packed.h5", "plain.h5"]  # no temporary left


def test_sigkill_during_the_compression_at_close_keeps_the_uncompressed_file(tmp_path):
    """The process is killed while it copies the finished file into a compressed one (seen by the
    temporary file appearing): the uncompressed file is there, complete, with every row."""
    out = tmp_path / "k.h5"
    items = ["populations[0].count=1999", "output.record_every=60", "duration=12000"]
    run = Watched(cli(SCENARIO, "--device", "cpu", "--no-progress", "--out", str(out),
                      *overrides(items + ["output.compression=gzip"])))
    tmp = tmp_path / "k.compressing.h5"
    end = time.monotonic() + 90.0
    while not tmp.exists() and run.proc.poll() is None and time.monotonic() < end:
        time.sleep(0.002)
    run.proc.send_signal(signal.SIGKILL)
    rc, _, err = run.finish()
    assert rc == -signal.SIGKILL, f"the copy was not caught running: rc {rc}\n{err[-2000:]}"
    data = read_run(out)
    assert data.meta["complete"] is True and data.meta["complete_rows"] == 201
    with h5py.File(out, "r") as f:
        assert f["position"].compression is None
    ref = tmp_path / "ref.h5"
    assert run_cli_main([SCENARIO, "--device", "cpu", "--no-progress", "--out", str(ref), *overrides(items)]) == 0
    expected = read_run(ref)
    for name in ("t",) + VARIABLES:
        np.testing.assert_array_equal(data[name], expected[name], err_msg=name)


def test_interrupted_compression_keeps_the_whole_uncompressed_file(tmp_path, monkeypatch):
    """A failure (here Ctrl-C) while the finished file is being compressed leaves the uncompressed one."""
    import avid_warp.io.recorder as recorder

    copy = recorder._copy_time_rows
    calls = []

    def interrupted(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return copy(*args)

    monkeypatch.setattr(recorder, "_copy_time_rows", interrupted)
    scenario = load_scenario(SCENARIO, overrides=SMALL + ["duration=600"])
    rec = Recorder(tmp_path / "r.h5", compression="gzip")
    scenario.run(device="cpu", sinks=[rec], store=False)
    assert len(calls) == 3 and "compression" in " ".join(rec.warnings)
    data = read_run(tmp_path / "r.h5")
    assert data.meta["complete"] is True and data.meta["complete_rows"] == 11
    assert_rows_equal_reference(data)
    with h5py.File(tmp_path / "r.h5", "r") as f:
        assert f["position"].compression is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5"]


# ---------------------------------------------------------------------------------------------
# 2. write failures: a full disk, a failing sink


def _limit_file_size(limit):
    def preexec():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes beyond the limit fail with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def test_full_disk_stops_cleanly_keeping_the_complete_rows(tmp_path):
    out = tmp_path / "full.h5"
    run = Watched(cli(SCENARIO, "--device", "cpu", "--out", str(out), "--no-progress", *overrides(LONG)),
                  preexec_fn=_limit_file_size(1_200_000))
    rc, _, err = run.finish()
    assert rc == EXIT_OUTPUT, err[-3000:]
    assert "Traceback" not in err and "Segmentation" not in err
    match = re.search(r"writing row (\d+) \(t = [0-9.e+]+ s\) of '([^']+)' failed: \[Errno 27\] File too large",
                      err)
    assert match, err[-3000:]
    assert match.group(2) == str(out)
    data = read_run(out)
    rows = data.meta["complete_rows"]
    assert rows == int(match.group(1)) >= 2 and data.meta["complete"] is False
    assert f"{rows} output row(s) saved to {out}" in err
    assert_rows_equal_reference(data)


CHILD = os.path.join(ROOT, "tests", "output_fault_child.py")


def test_a_failure_inside_hdf5_never_crashes_the_process(tmp_path):
    """Without the space reservation HDF5 itself meets EFBIG mid-flush: the error names the file and the
    row, the file is left alone, and the process ends normally (today: a segmentation fault)."""
    out = tmp_path / "raw.h5"
    proc = subprocess.run([sys.executable, CHILD, "no-reserve", str(out)], capture_output=True, text=True,
                          env=ENV, cwd=ROOT, timeout=120, preexec_fn=_limit_file_size(1_000_000))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "OutputError" in proc.stdout and f"of '{out}' failed" in proc.stdout
    assert "may be unreadable" in proc.stdout and "closed" in proc.stdout


class FailingSink:
    """A sink whose write raises OSError(ENOSPC) at output row ``at``."""

    def __init__(self, at):
        self.at, self.k, self.closed = at, 0, None

    def open(self, sim, meta):
        pass

    def write(self, t, sample):
        if self.k == self.at:
            raise OSError(errno.ENOSPC, "No space left on device", "other.bin")
        self.k += 1

    def close(self, complete):
        self.closed = complete


def test_a_sink_failing_to_write_stops_the_run_and_closes_the_others(tmp_path):
    scenario = load_scenario(SCENARIO, overrides=SMALL + ["duration=1200"])
    rec, bad, tail = Recorder(tmp_path / "r.h5"), FailingSink(3), FailingSink(99)
    with pytest.raises(OSError, match="No space left"):
        scenario.run(device="cpu", sinks=[rec, bad, tail], store=False)
    assert bad.closed is False and tail.closed is False
    data = read_run(tmp_path / "r.h5")
    assert data.meta["complete"] is False and data.meta["complete_rows"] == 4  # the recorder wrote row 3
    assert_rows_equal_reference(data)


def test_recorder_write_failure_is_an_output_error_naming_path_and_row(tmp_path, monkeypatch):
    """The space reservation for row 3 fails (ENOSPC): OutputError, the rows before it kept whole."""
    reserve = Recorder._reserve
    rows = []

    def full(self, need):
        rows.append(self.rows)
        if self.rows == 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return reserve(self, need)

    monkeypatch.setattr(Recorder, "_reserve", full)
    scenario = load_scenario(SCENARIO, overrides=SMALL + ["duration=1200"])
    path = tmp_path / "r.h5"
    rec = Recorder(path)
    with pytest.raises(OutputError) as info:
        scenario.run(device="cpu", sinks=[rec], store=False)
    exc = info.value
    assert isinstance(exc, OSError) and exc.errno == errno.ENOSPC and exc.filename == str(path)
    assert exc.row == 3 and exc.rows_kept == 3 and exc.intact
    assert f"writing row 3 (t = 180 s) of '{path}' failed: [Errno 28] No space left on device" in str(exc)
    rec.close(False)  # a second close is harmless
    data = read_run(path)
    assert data.meta["complete_rows"] == 3 and data.meta["complete"] is False
    assert_rows_equal_reference(data)


# ---------------------------------------------------------------------------------------------
# 3. overwriting


def _small(tmp_path, *extra, duration=600):
    return [SCENARIO, "--device", "cpu", "--no-progress", *overrides(SMALL + [f"duration={duration}"]), *extra]


def test_existing_output_is_refused_without_force(tmp_path, capsys):
    out = tmp_path / "r.h5"
    assert run_cli_main(_small(tmp_path, "--out", str(out))) == EXIT_OK
    before = out.read_bytes()
    capsys.readouterr()
    assert run_cli_main(_small(tmp_path, "--out", str(out), duration=1200)) == EXIT_INVALID
    err = capsys.readouterr().err
    assert "exists" in err and "--force" in err and str(out) in err
    assert out.read_bytes() == before
    assert run_cli_main(_small(tmp_path, "--out", str(out), "--force", duration=1200)) == EXIT_OK
    assert read_run(out).meta["complete_rows"] == 21
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5"]


def test_the_scenario_file_is_never_an_output(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_bytes(open(SCENARIO, "rb").read())
    text = scenario.read_bytes()
    for flag in ("--out", "--usd"):
        for force in ([], ["--force"]):
            args = [str(scenario), "--device", "cpu", "--no-progress", *overrides(SMALL + ["duration=600"]), *force]
            args += ["--out", str(scenario)] if flag == "--out" else ["--out", str(tmp_path / "r.h5"),
                                                                       "--usd", str(scenario)]
            assert run_cli_main(args) == EXIT_INVALID
            err = capsys.readouterr().err
            assert "scenario file" in err, err
    assert scenario.read_bytes() == text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_a_failing_rerun_keeps_the_complete_earlier_file(tmp_path, monkeypatch, capsys):
    """--force with a run interrupted after 3 rows: the earlier complete file and stage stay as they
    were; the partial ones are kept beside them, and the message says where."""
    from avid_warp.sim import Simulation

    out, usd = tmp_path / "r.h5", tmp_path / "r.usda"
    assert run_cli_main(_small(tmp_path, "--out", str(out), "--usd", str(usd))) == EXIT_OK
    before, stage = out.read_bytes(), usd.read_bytes()
    calls = []
    advance = Simulation._advance

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return advance(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "_advance", interrupted)
    capsys.readouterr()
    rc = run_cli_main(_small(tmp_path, "--out", str(out), "--usd", str(usd), "--force", duration=1200))
    assert rc == EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert out.read_bytes() == before and usd.read_bytes() == stage
    partial = tmp_path / "r.partial.h5"
    assert f"{out} is unchanged" in err and str(partial) in err
    data = read_run(partial)
    assert data.meta["complete_rows"] == 3 and data.meta["complete"] is False
    assert (tmp_path / "r.partial.usda").exists()
    # a later complete run replaces the file and removes nothing else of the user's
    monkeypatch.setattr(Simulation, "_advance", advance)
    assert run_cli_main(_small(tmp_path, "--out", str(out), "--usd", str(usd), "--force", duration=1200)) == 0
    assert read_run(out).meta["complete_rows"] == 21 and usd.read_bytes() != stage
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5", "r.usda"]


def test_api_refuses_to_overwrite_unless_asked(tmp_path):
    from avid_warp.io.usd import UsdSink, export_usd

    path = tmp_path / "r.h5"
    path.write_bytes(b"precious")
    with pytest.raises(FileExistsError, match="overwrite=True"):
        Recorder(path)
    scenario = load_scenario(SCENARIO, overrides=SMALL + ["duration=600"])
    sim = scenario.build("cpu")
    rec = Recorder(path, overwrite=True)
    sim.run(**scenario.run_kwargs(), sinks=[rec], store=False)
    assert read_run(path).meta["complete_rows"] == 11
    stage = tmp_path / "s.usda"
    stage.write_text("#usda 1.0\n")
    with pytest.raises(FileExistsError, match="overwrite=True"):
        UsdSink(stage)
    with pytest.raises(FileExistsError, match="overwrite=True"):
        export_usd(path, stage)
    assert stage.read_text() == "#usda 1.0\n"
    assert export_usd(path, stage, overwrite=True) == str(stage) and "avid_warp" in stage.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5", "s.usda"]


# ---------------------------------------------------------------------------------------------
# 4. checks before any output file exists


def test_output_folder_missing_or_read_only_is_refused_before_any_file(tmp_path, capsys):
    folders = [tmp_path / "missing"]
    if os.path.isdir("/proc/sys"):  # procfs refuses new files even to root
        folders.append("/proc/sys")
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        folders.append(locked)
    for folder in folders:
        for flag in ("--out", "--usd"):
            target = os.path.join(folder, "r.h5" if flag == "--out" else "r.usdc")
            extra = ["--out", target] if flag == "--out" else ["--out", str(tmp_path / "r.h5"), "--usd", target]
            assert run_cli_main(_small(tmp_path, *extra)) == EXIT_INVALID
            err = capsys.readouterr().err
            assert ("does not exist" in err) if folder == folders[0] else ("not writable" in err), err
            assert flag in err
    assert [p.name for p in tmp_path.iterdir()] in ([], ["locked"])


def test_usd_option_names_itself_and_the_suffixes(tmp_path, capsys):
    assert run_cli_main(_small(tmp_path, "--out", str(tmp_path / "r.h5"), "--usd", str(tmp_path / "x.h5"))) == 2
    err = capsys.readouterr().err
    assert "--usd" in err and ".usdc" in err and "out_path" not in err
    assert list(tmp_path.iterdir()) == []


def test_a_reader_holding_the_old_file_keeps_it_and_the_new_run_replaces_it(tmp_path):
    """HDF5 locks a file a reader holds; the new run never opens the old file, so it neither fails on
    the lock nor truncates what the reader sees (h5py 'w' on a locked file truncates it first)."""
    out = tmp_path / "r.h5"
    assert run_cli_main(_small(tmp_path, "--out", str(out), duration=300)) == EXIT_OK
    reader = subprocess.Popen([sys.executable, "-c", (
        "import sys, h5py\n"
        f"f = h5py.File({str(out)!r}, 'r')\n"
        "print(f['t'].shape[0], flush=True)\n"
        "sys.stdin.readline()\n"
        "print(f['t'].shape[0], float(f['position'][-1, 0, 0]), flush=True)\n")],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=ENV)
    try:
        assert reader.stdout.readline().strip() == "6"
        assert run_cli_main(_small(tmp_path, "--out", str(out), "--force", duration=600)) == EXIT_OK
        reader.stdin.write("\n")
        reader.stdin.flush()
        rows, x = reader.stdout.readline().split()
    finally:
        reader.kill()
        reader.wait()
    assert rows == "6" and float(x) == reference(6)["position"][-1, 0, 0]
    assert read_run(out).meta["complete_rows"] == 11


RK4_COLLISIONS = """
name = "rk4_collide"
duration = 600.0

[integrator]
method = "rk4"
dt = 1.0

[collisions]
enabled = true

[output]
record_every = 60.0

[[bodies]]
name = "a"
mass = 10.0
shape = {kind = "sphere", radius = 0.5}
state = {system = "KEPLER", a = 7.0e6, e = 0.001, i_deg = 51.6, raan = 0.0, argp = 0.0, nu = 0.0}

[[bodies]]
name = "b"
mass = 10.0
shape = {kind = "sphere", radius = 0.5}
state = {system = "KEPLER", a = 7.0e6, e = 0.001, i_deg = 51.6, raan = 0.0, argp = 0.0, nu = 0.01}
"""


def test_rk4_with_collisions_is_refused_before_any_file(tmp_path, capsys):
    """Relies on Simulation.run checking its settings before it opens a sink (the lead's sim.py)."""
    scenario = tmp_path / "s.toml"
    scenario.write_text(RK4_COLLISIONS)
    rc = run_cli_main([str(scenario), "--device", "cpu", "--no-progress", "--out", str(tmp_path / "r.h5"),
                       "--usd", str(tmp_path / "r.usdc")])
    err = capsys.readouterr().err
    assert rc == EXIT_INVALID, err
    assert "collisions need the adaptive integrator" in err and "Traceback" not in err
    assert [p.name for p in tmp_path.iterdir()] == ["s.toml"]


def test_output_larger_than_the_free_space_is_refused_with_the_numbers(tmp_path, capsys):
    import shutil

    free = shutil.disk_usage(tmp_path).free
    rows = int(free // (21 * 201)) + 10  # beyond the free space even before metadata
    duration = (rows - 1) * EVERY
    assert estimate_file_bytes(21, rows) > free
    rc = run_cli_main(_small(tmp_path, "--out", str(tmp_path / "r.h5"), duration=duration))
    assert rc == EXIT_INVALID
    err = capsys.readouterr().err
    assert re.search(r"needs about [0-9.]+ [KMGT]?i?B .* only [0-9.]+ [KMGT]?i?B (are )?free", err), err
    assert list(tmp_path.iterdir()) == []


def test_estimate_matches_the_file_written(tmp_path, capsys):
    out = tmp_path / "r.h5"
    assert run_cli_main(_small(tmp_path, "--out", str(out), duration=6000)) == EXIT_OK
    err = capsys.readouterr().err
    size = os.path.getsize(out)
    est = estimate_file_bytes(21, 101)
    assert 0.9 * size <= est <= 1.3 * size + 65536, (est, size)
    assert re.search(r"output .*r\.h5 \(about [0-9.]+ [KMG]?i?B", err), err


def test_usd_command_on_a_missing_or_foreign_file_is_exit_2(tmp_path, capsys):
    from avid_warp.cli import main as cli_main

    plain = tmp_path / "plain.h5"
    with h5py.File(plain, "w") as f:
        f["x"] = np.arange(3)
    text = tmp_path / "notes.h5"
    text.write_text("not HDF5")
    for path, fragment in ((tmp_path / "missing.h5", "does not exist"), (plain, "not an avid_warp recorder"),
                           (text, "not an HDF5 file")):
        assert cli_main(["usd", str(path)]) == EXIT_INVALID
        err = capsys.readouterr().err
        assert err.startswith("avid-warp usd: error: ") and fragment in err and str(path) in err, err
        assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.h5", "plain.h5"]
    # a recorder file: written once, then refused without --force, replaced with it
    run = tmp_path / "r.h5"
    assert run_cli_main(_small(tmp_path, "--out", str(run))) == EXIT_OK
    assert cli_main(["usd", str(run)]) == EXIT_OK
    stage = (tmp_path / "r.usdc").read_bytes()
    capsys.readouterr()
    assert cli_main(["usd", str(run), "--named", "2"]) == EXIT_INVALID
    assert "--force" in capsys.readouterr().err and (tmp_path / "r.usdc").read_bytes() == stage
    assert cli_main(["usd", str(run), "--named", "2", "--force"]) == EXIT_OK
    assert (tmp_path / "r.usdc").read_bytes() != stage
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.h5", "plain.h5", "r.h5", "r.usdc"]


# ---------------------------------------------------------------------------------------------
# 5. exit codes, Ctrl-C while preparing


def test_exit_codes_are_documented_in_help_and_docstring():
    import argparse

    import avid_warp.cli.run as run_cli

    parser = add_run_arguments(argparse.ArgumentParser(prog="avid-warp run"))
    text = parser.format_help()
    for code, word in ((EXIT_OK, "done"), (EXIT_FAILED, "failed"), (EXIT_INVALID, "bad input"),
                       (EXIT_OUTPUT, "output"), (EXIT_INTERRUPTED, "interrupted")):
        assert re.search(rf"\b{code}\b[^\n]*{word}", text), (code, text)
        assert re.search(rf"\b{code}\b[^\n]*{word}", run_cli.__doc__), code
    assert (EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_OUTPUT, EXIT_INTERRUPTED) == (0, 1, 2, 3, 130)


def test_ctrl_c_while_the_scenario_is_prepared(tmp_path):
    """SIGINT during the generation of a 300,000-object cloud (several seconds of real work)."""
    out = tmp_path / "r.h5"
    run = Watched(cli(SCENARIO, "--device", "cpu", "--out", str(out), *overrides(["populations[0].count=300000"])))
    run.wait_for(lambda text: "preparing" in text)
    time.sleep(0.3)
    run.proc.send_signal(signal.SIGINT)
    rc, out_text, err = run.finish()
    assert rc == EXIT_INTERRUPTED, err[-3000:]
    assert "interrupted before the run started; nothing written" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_usd_stage_that_cannot_be_saved_is_an_output_error(tmp_path, monkeypatch, capsys):
    """pxr reports a failed save as Tf.ErrorException (a RuntimeError) with the system's text: exit 3
    naming the stage; the HDF5 file keeps its rows."""
    from avid_warp.io.usd import _StageWriter

    def full(self, complete=True):
        raise RuntimeError("\n\tError in 'ArFilesystemWritableAsset::Write': 'Error occurred writing file: "
                           "No space left on device'")

    monkeypatch.setattr(_StageWriter, "save", full)
    out, usd = tmp_path / "r.h5", tmp_path / "r.usdc"
    assert run_cli_main(_small(tmp_path, "--out", str(out), "--usd", str(usd))) == EXIT_OUTPUT
    err = capsys.readouterr().err
    assert f"writing the USD stage of '{usd}' failed: [Errno 28] No space left on device" in err, err
    assert read_run(out).meta["complete_rows"] == 11


# ---------------------------------------------------------------------------------------------
# a long output interval: the progress line moves and Ctrl-C keeps the finished part


def test_ctrl_c_in_one_long_interval_keeps_the_finished_part(tmp_path):
    out = tmp_path / "long.h5"
    span = 576000.0  # one output interval of 160 h, advanced in pieces of 600 s
    run = Watched(cli(SCENARIO, "--device", "cpu", "--out", str(out), "--progress-every", "600",
                      *overrides(["populations[0].count=200", f"duration={span}", f"output.record_every={span}"])))
    # the line moves inside the interval (it used to sit at 0 % until the end)
    run.wait_for(lambda text: 1200.0 <= progress_time(text) < span)
    run.proc.send_signal(signal.SIGINT)
    rc, _, err = run.finish()
    assert rc == EXIT_INTERRUPTED, err[-2000:]
    data = read_run(out)
    t = data["t"]
    assert data.meta["complete"] is False and len(t) == 2 and t[0] == 0.0
    assert data.meta["progress_every"] == 600.0  # recorded: it changes the step sequence
    assert 1200.0 <= t[1] < span and t[1] % 600.0 == 0.0  # the state at the last finished piece
    assert np.all(np.isfinite(data["position"][1])) and data["active"][1].all()
    # the piece's state is where an uninterrupted run is at that time, within the integration error (the
    # pieces change the step sequence: ~1-2 cm after a few hours at the scenario's rtol)
    ref = load_scenario(SCENARIO, overrides=["populations[0].count=200", f"duration={t[1]}",
                                             f"output.record_every={t[1]}"]).run(device="cpu")[1]
    assert np.max(np.linalg.norm(data["position"][1] - ref.position[-1], axis=1)) < 0.1  # m


def test_progress_every_must_not_be_negative(tmp_path, capsys):
    assert run_cli_main([SCENARIO, "--device", "cpu", "--out", str(tmp_path / "x.h5"), "--progress-every", "-5",
                         "--no-progress", *overrides(SMALL)]) == EXIT_INVALID
    assert "--progress-every must be >= 0 s" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


def test_cli_writes_a_site_system_given_in_the_scenario(tmp_path):
    """avid-warp run with an ENU output system and its site (the recorder gets the scenario's system
    options): the rows equal pymap3d's ENU of the ECF rows of the same run."""
    pymap3d = pytest.importorskip("pymap3d")
    site = (28.5729, -80.649, 3.0)
    paths = {}
    for system in ("ECF", "ENU"):
        paths[system] = tmp_path / f"{system}.h5"
        extra = [f"output.system={system}"] + ([f"output.site_deg=[{site[0]}, {site[1]}, {site[2]}]"]
                                               if system == "ENU" else [])
        assert run_cli_main([SCENARIO, "--device", "cpu", "--out", str(paths[system]), "--no-progress",
                             *overrides(SMALL + ["duration=120"] + extra)]) == EXIT_OK
    ecf, enu = read_run(paths["ECF"]), read_run(paths["ENU"])
    assert enu.meta["frame"] == "ENU"
    x, y, z = (ecf["position"][-1, :, k] for k in range(3))
    ref = np.stack(pymap3d.ecef2enu(x, y, z, *site), axis=-1)
    np.testing.assert_allclose(enu["position"][-1], ref, rtol=0, atol=1e-6)


def test_an_error_after_the_output_opened_is_exit_1_with_the_rows_kept(tmp_path, monkeypatch, capsys):
    """An error that stops the run once its file exists (here injected into the third launch, standing in
    for an overlap refused after a break-up or a population outgrowing memory) is reported like an
    integration failure: message, rows kept, exit 1 — never a traceback."""
    from avid_warp.sim import Simulation

    calls = {"n": 0}
    advance = Simulation._advance

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise ValueError("refused mid-run for a test")
        return advance(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "_advance", failing)
    out = tmp_path / "mid.h5"
    rc = run_cli_main([SCENARIO, "--device", "cpu", "--out", str(out), "--no-progress",
                       *overrides(SMALL + ["duration=600"])])
    err = capsys.readouterr().err
    assert rc == EXIT_FAILED, err
    assert "ValueError: refused mid-run for a test" in err and "row(s) saved" in err and "Traceback" not in err
    data = read_run(out)
    assert data.meta["complete"] is False and data.meta["complete_rows"] == 3  # t = 0, 60, 120
    assert_rows_equal_reference(data)


def test_usd_command_write_failure_is_exit_3_and_keeps_the_earlier_stage(tmp_path, monkeypatch, capsys):
    """`avid-warp usd` whose save fails (pxr's RuntimeError on a full disk): exit 3 naming the stage, no
    traceback, the earlier stage kept untouched and no partial stage left; Ctrl-C is exit 130."""
    from avid_warp.cli import main as cli_main
    from avid_warp.io.usd import _StageWriter

    out, usd = tmp_path / "r.h5", tmp_path / "r.usdc"
    assert run_cli_main(_small(tmp_path, "--out", str(out))) == EXIT_OK
    assert cli_main(["usd", str(out), "-o", str(usd)]) == 0
    before = usd.read_bytes()

    def full(self, complete=True):
        raise RuntimeError("Error in 'ArFilesystemWritableAsset::Write': 'No space left on device'")

    monkeypatch.setattr(_StageWriter, "save", full)
    assert cli_main(["usd", str(out), "-o", str(usd), "--force"]) == EXIT_OUTPUT
    err = capsys.readouterr().err
    assert "output write failed" in err and "No space left on device" in err and "Traceback" not in err
    assert usd.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["r.h5", "r.usdc"]

    def interrupted(self, complete=True):
        raise KeyboardInterrupt

    monkeypatch.setattr(_StageWriter, "save", interrupted)
    fresh = tmp_path / "fresh.usdc"
    assert cli_main(["usd", str(out), "-o", str(fresh)]) == EXIT_INTERRUPTED
    assert not fresh.exists() and "interrupted; no stage written" in capsys.readouterr().err


def test_a_sink_failing_to_open_leaves_no_empty_file(tmp_path):
    """The recorder opened, the next sink's open failed: no header-only file stays behind (a rerun then
    needs no --force), and an earlier complete file is untouched."""
    from avid_warp.scenario import load_scenario

    class Broken:
        def open(self, sim, meta):
            raise OSError(28, "No space left on device", "stage.usdc")

        def write(self, t, sample):
            pass

        def close(self, complete):
            pass

    scenario = load_scenario(SCENARIO, overrides=SMALL + ["duration=120"])
    out = tmp_path / "r.h5"
    with pytest.raises(OSError, match="No space left"):
        scenario.run(device="cpu", sinks=[Recorder(out), Broken()], store=False)
    assert not out.exists() and list(tmp_path.iterdir()) == []
    scenario.run(device="cpu", sinks=[Recorder(out)], store=False)  # no --force needed
    before = out.read_bytes()
    with pytest.raises(OSError, match="No space left"):
        scenario.run(device="cpu", sinks=[Recorder(out, overwrite=True), Broken()], store=False)
    assert out.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["r.h5"]
