"""Child process of tests/test_output_faults.py: a run whose output write fails inside HDF5.

    python tests/output_fault_child.py no-reserve OUT.h5

Runs the small debris-field scenario into a Recorder whose space reservation is switched off, so that a
file-size limit set by the parent (RLIMIT_FSIZE, SIGXFSZ ignored) makes HDF5's own flush fail. Prints the
OutputError and "closed" once Simulation.run has closed the sinks, then exits 0 (the parent checks that the
process is not killed by a segmentation fault on the way out)."""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from avid_warp.io.recorder import OutputError, Recorder  # noqa: E402
from avid_warp.scenario import load_scenario  # noqa: E402


def main(mode, out):
    if mode != "no-reserve":
        raise SystemExit(f"unknown mode {mode!r}")
    Recorder._reserve = lambda self, need: None  # HDF5 meets the limit itself
    scenario = load_scenario(os.path.join(ROOT, "assets", "scenarios", "debris_field.toml"),
                             overrides=["populations[0].count=20", "output.record_every=60", "duration=576000"])
    rec = Recorder(out)
    try:
        scenario.run(device="cpu", sinks=[rec], store=False)
    except OutputError as exc:
        print(f"OutputError: {exc}", flush=True)
    rec.close(False)  # closing again after the failure must not touch the file either
    print("closed", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
