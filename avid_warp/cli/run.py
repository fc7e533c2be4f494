"""``avid-warp run SCENARIO.toml``: validate a scenario, run it with a progress line, record it.

    avid-warp run scenario.toml [-o key=value ...] [--device cpu|cuda:0] [--out run.h5] [--usd run.usdc]
                                [--force] [--no-progress]

Before any output file is created, everything that can be checked is: the scenario, its mesh and
population files, the device, the output paths (folder exists and is writable, the suffix of the USD
stage, neither output is the scenario file), the memory the population needs and the size of the
HDF5 file (rows x objects x 201 bytes, against the free space of its file system, shown on the start
line); then ``Simulation.run`` checks the run settings (integrator, collisions, events, overlaps)
before it opens the outputs. So bad input leaves nothing behind.

Outputs are never overwritten silently: an existing ``--out``/``--usd`` file is refused (exit 2)
unless ``--force`` is given, and the scenario file is refused even then. With ``--force`` the earlier
file stays until the new run completes: the new one is written beside it (``run.partial.h5``) and
replaces it only at a clean end; after a failure or Ctrl-C the earlier file is unchanged and the
message names the partial one. A file that does not exist yet is written in place.

While the run goes, the HDF5 recorder (and the optional USD stage) receive every sample; the
recorder's crash guarantee (a killed run keeps every complete row, whatever the compression) and the
cost of each ``output.compression`` are described in ``avid_warp.io.recorder``. On Ctrl-C the run stops
after the current output interval's launch and the files are closed with ``complete = False``; a
full disk stops the run at the row that does not fit, keeping the rows before it.

Exit codes:
    0    done: the run is complete and the files are in place
    1    run failed (an object's integration failed, or an error stopped the run after its output
         opened, e.g. fragments spawned into a third body under overlap = "reject"): the partial
         file is kept
    2    bad input (scenario, arguments, paths, memory or file-size estimate): nothing written
    3    output write failed (disk full, file-size limit, I/O error): the complete rows are kept
    130  interrupted (Ctrl-C): before the run started nothing is written, after it the rows so far are kept
"""

import argparse
import os
import sys
import time
import warnings

from ..device import pick_device
from ..io.output_files import same_file
from ..io.recorder import check_free_space, check_output_path, format_bytes, OutputError
from ..io.usd import UsdSink
from ..scenario import load_scenario, ScenarioError, ScenarioKeyDeprecationWarning
from ..sim import SimulationError

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_OUTPUT, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
DEFAULT_PROGRESS_EVERY = 3600.0
"""Longest piece [s] of simulated time between progress updates (one extra step per object per piece)."""

_EPILOG = "exit codes:\n" + __doc__.split("Exit codes:\n", 1)[1].rstrip()
_OUT = "output (--out / output.path)"
_USD = "USD stage (--usd / output.usd)"
_USD_SUFFIXES = (".usd", ".usda", ".usdc")


def add_run_arguments(subparser):
    """Arguments of ``avid-warp run`` on an argparse (sub)parser; returns it."""
    subparser.formatter_class = argparse.RawDescriptionHelpFormatter
    subparser.epilog = _EPILOG
    subparser.add_argument("scenario", help="scenario file (.toml), see avid_warp.scenario")
    subparser.add_argument("-o", "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                           help="override a scenario key before validation, e.g. -o gravity.degree=8 "
                                "-o populations[0].count=100 (TOML values; bare words are strings)")
    subparser.add_argument("--device", default=None, help="Warp device: cpu or cuda:N (default: CUDA if present)")
    subparser.add_argument("--out", default=None, help="HDF5 output file (default: the scenario's output.path)")
    subparser.add_argument("--usd", default=None, help="also write a USD stage (.usdc/.usd/.usda)")
    subparser.add_argument("--force", action="store_true",
                           help="replace existing output files (each is kept until the new run completes)")
    subparser.add_argument("--no-progress", action="store_true", help="do not show the progress line")
    subparser.add_argument("--progress-every", type=float, default=DEFAULT_PROGRESS_EVERY, metavar="SECONDS",
                           help="split output intervals longer than this simulated time [s] so that the progress "
                                "line moves and Ctrl-C keeps the finished part (about one extra integrator step "
                                f"per piece; default {DEFAULT_PROGRESS_EVERY:g} s; 0: never split)")
    return subparser


class ProgressLine:
    """``Simulation.run`` sink printing one line, rewritten in place: simulated time, objects, events.

    ``events`` is a callable returning the number of events (collisions) so far. Put it last among the
    sinks: ``t`` is then the last time every sink has written. ``show=False`` only tracks ``t``.
    """

    def __init__(self, duration, *, stream=None, events=None, min_interval=0.2, width=24, show=True):
        self.duration = abs(float(duration))
        self.stream = sys.stderr if stream is None else stream
        self.events = events or (lambda: 0)
        self.min_interval = min_interval
        self.width = width
        self.show = show
        self._last = -1.0e9
        self.t = None

    def open(self, sim, meta):
        self._t0 = meta.get("t_start", sim.t)
        self._wall = time.perf_counter()

    def write(self, t, sample):
        self.t = t
        self.objects = int(sample["active"].sum())
        now = time.perf_counter()
        done = abs(t - self._t0) >= self.duration * (1.0 - 1e-12)
        if self.show and (done or now - self._last >= self.min_interval):
            self._last = now
            self._draw(now)

    def progress(self, t, sim):
        """A piece of a long output interval ended at t [s] (``Simulation.run(progress_every=...)``)."""
        self.t = t
        now = time.perf_counter()
        if self.show and now - self._last >= self.min_interval:
            self._last = now
            self._draw(now)

    def _draw(self, now):
        frac = min(abs(self.t - self._t0) / self.duration, 1.0) if self.duration else 1.0
        bar = "#" * int(round(frac * self.width))
        self.stream.write(f"\r[{bar:<{self.width}}] {100.0 * frac:5.1f}%  t = {self.t:.6g} s  "
                          f"objects {self.objects}  events {self.events()}  wall {now - self._wall:.1f} s ")
        self.stream.flush()

    def close(self, complete):
        if self.show and self.t is not None:
            self.stream.write("\n")
            self.stream.flush()


def _event_count(sim):
    """Events (collisions) so far: the simulation's ``collision_count`` once the pipeline provides it."""
    return int(getattr(sim, "collision_count", 0) or 0)


def _fail(message):
    print(f"avid-warp run: error: {message}", file=sys.stderr)
    return EXIT_INVALID


def _check_targets(args, out, usd):
    """The output paths checked before anything is written (ValueError / FileExistsError)."""
    for path, what in ((out, _OUT), (usd, _USD)):
        if path is not None and same_file(path, args.scenario):
            raise ValueError(f"{what} is the scenario file {path!r}: choose another name (the scenario is "
                             f"never overwritten, even with --force)")
    if usd is not None:
        if os.path.splitext(usd)[1].lower() not in _USD_SUFFIXES:
            raise ValueError(f"{_USD} must end in {', '.join(_USD_SUFFIXES)} (.usdc/.usd binary, .usda text), "
                             f"got {usd!r}")
        if same_file(usd, out):
            raise ValueError(f"the USD stage and the HDF5 file must differ, both are {out!r}")
    check_output_path(out, what=_OUT, overwrite=args.force, force="--force")
    if usd is not None:
        check_output_path(usd, what=_USD, overwrite=args.force, force="--force")


def _prepare(args):
    """(scenario, device, sinks, estimated bytes) with everything validated; no file is created here."""
    scenario = _load_showing_renamed_keys(load_scenario, args)
    out = args.out or scenario.output.path
    usd = args.usd or scenario.output.usd
    _check_targets(args, out, usd)
    device = pick_device(args.device)
    recorder = scenario.output.recorder(out, scenario_text=scenario.recorded_text, overwrite=args.force)
    rows = round(abs(scenario.duration) / scenario.output.record_every) + 1
    estimate = recorder.expected_bytes(scenario.obj_count, rows)
    check_free_space(out, estimate, what=_OUT)
    sinks = [recorder]
    if usd is not None:
        sinks.append(UsdSink(usd, overwrite=args.force))
    return scenario, device, sinks, estimate


def _load_showing_renamed_keys(load_scenario, args):
    """``load_scenario`` of the command's file; each deprecated key it uses (``ScenarioKeyDeprecationWarning``:
    the file, the dotted key and the new spelling) is printed on stderr, which a DeprecationWarning is
    not by default. Other warnings go on as they came."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioKeyDeprecationWarning)
        scenario = load_scenario(args.scenario, overrides=list(args.overrides or ()), device=args.device)
    for item in caught:
        if issubclass(item.category, ScenarioKeyDeprecationWarning):
            print(f"avid-warp run: warning: {item.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(item.message, item.category, item.filename, item.lineno, source=item.source)
    return scenario


def run_main(args):
    """Run ``avid-warp run`` from parsed ``args`` (see ``add_run_arguments``); returns the exit code."""
    try:
        setup = _setup(args)
    except KeyboardInterrupt:  # while loading, validating or building: no output file exists yet
        print("\navid-warp run: interrupted before the run started; nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    if isinstance(setup, int):
        return setup
    return _run(args, *setup)


def _setup(args):
    """(scenario, sim, sinks) ready to run, or the exit code of bad input (reported on stderr)."""
    if not args.progress_every >= 0.0:  # NaN included; checked before the (possibly long) preparation
        return _fail(f"--progress-every must be >= 0 s (0: never split), got {args.progress_every!r}")
    print(f"avid-warp run: preparing {args.scenario}", file=sys.stderr, flush=True)
    try:
        scenario, device, sinks, estimate = _prepare(args)
    except ScenarioError as exc:
        return _fail(str(exc))
    except OSError as exc:  # FileExistsError, no space: the message is in strerror
        return _fail(exc.strerror or str(exc))
    except (ValueError, TypeError) as exc:
        return _fail(f"{args.scenario}: {exc}")
    try:
        sim = scenario.build(device)
    except ScenarioError as exc:
        return _fail(str(exc))
    except (ValueError, TypeError, MemoryError) as exc:
        return _fail(f"{args.scenario}: {type(exc).__name__ + ': ' if isinstance(exc, MemoryError) else ''}{exc}")
    recorder = sinks[0]
    note = f", compressed ({recorder.compression}) at the end" if recorder.compression != "none" else ""
    print(f"avid-warp run: {scenario.name}: {sim.population.obj_count} objects, {scenario.duration:g} s in "
          f"{scenario.frame} on {sim.device}, output {recorder.path} (about {format_bytes(estimate)}{note})",
          file=sys.stderr)
    return scenario, sim, sinks


def _run(args, scenario, sim, sinks):
    progress = ProgressLine(scenario.duration, events=lambda: _event_count(sim), show=not args.no_progress)
    wall = time.perf_counter()
    try:
        piece = args.progress_every if args.progress_every > 0.0 else None
        traj = sim.run(sinks=sinks + [progress], store=False, progress_every=piece, **scenario.run_kwargs())
    except KeyboardInterrupt:
        _report_stop(sim, sinks, progress.t, time.perf_counter() - wall, "interrupted")
        return EXIT_INTERRUPTED
    except SimulationError as exc:
        print(f"\navid-warp run: {exc}", file=sys.stderr)
        _report_stop(sim, sinks, progress.t, time.perf_counter() - wall, "failed")
        return EXIT_FAILED
    except OSError as exc:  # OutputError of the recorder or the stage, or another sink's write error
        text = str(exc) if isinstance(exc, OutputError) else f"{getattr(exc, 'filename', '') or 'a sink'}: {exc}"
        print(f"\navid-warp run: output write failed: {text}", file=sys.stderr)
        _report_stop(sim, sinks, progress.t, time.perf_counter() - wall, "stopped")
        return EXIT_OUTPUT
    except (ValueError, TypeError) as exc:
        if sinks[0].work_path is None:  # refused by Simulation.run before it opened any output
            return _fail(f"{args.scenario}: {exc}")
        return _failed_mid_run(sim, sinks, progress, wall, exc)
    except Exception as exc:  # noqa: BLE001 - whatever stops a run that has output gets the same report
        return _failed_mid_run(sim, sinks, progress, wall, exc)
    try:
        print(summary(sim, traj, scenario.duration, time.perf_counter() - wall, sinks))
        for sink in sinks:
            for warning in getattr(sink, "warnings", ()):
                print(f"avid-warp run: note: {warning}", file=sys.stderr)
    except KeyboardInterrupt:
        print("\navid-warp run: interrupted after the run completed; the output files are complete", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK


def _failed_mid_run(sim, sinks, progress, wall, exc):
    """A run stopped by an error after its outputs opened (e.g. fragments of a break-up spawned into a
    third body under overlap = "reject", or a population outgrowing memory): the message, the rows kept,
    exit 1 (run failure), never a bare traceback."""
    print(f"\navid-warp run: {type(exc).__name__}: {exc}", file=sys.stderr)
    _report_stop(sim, sinks, progress.t, time.perf_counter() - wall, "failed")
    return EXIT_FAILED


def _report_stop(sim, sinks, t_saved, wall, why):
    recorder = sinks[0]
    where = recorder.final_path or recorder.work_path or recorder.path
    last = "" if t_saved is None else f", the last at t = {t_saved:.6g} s"
    if recorder.rows or os.path.exists(where):
        lines = [f"avid-warp run: {why} at t = {sim.t:.6g} s after {wall:.1f} s wall; {recorder.rows} output "
                 f"row(s) saved to {where}{last} (complete = {bool(getattr(recorder, 'complete', False))})"]
    else:
        lines = [f"avid-warp run: {why} at t = {sim.t:.6g} s after {wall:.1f} s wall; no output file was made"]
    for sink in sinks:
        target = os.path.abspath(getattr(sink, "path", None) or sink.out_path)
        kept = getattr(sink, "final_path", None)
        if kept and os.path.abspath(kept) != target:
            lines.append(f"avid-warp run: {getattr(sink, 'path', None) or sink.out_path} is unchanged (the "
                         f"earlier run's file); this run's partial output is {kept}")
    for sink in sinks:
        for warning in getattr(sink, "warnings", ()):
            lines.append(f"avid-warp run: note: {warning}")
    print("\n".join(lines), file=sys.stderr)


def summary(sim, traj, duration, wall, sinks=()):
    """Text summary of a finished run: objects, steps, collisions, conjunctions, events (and the objects
    born in them), object ends, wall time and throughput."""
    n = sim.population.obj_count
    steps = int(traj.steps.sum()) if traj.steps is not None else 0
    wall = max(wall, 1e-9)
    lines = [
        f"objects        {n}",
        f"simulated      {duration:g} s ({traj.propagator[0] if traj.propagator is not None and n else '-'})",
        f"steps          {steps} object-steps",
        f"collisions     {_event_count(sim)}",
        *_log_lines(sim),
        f"wall time      {wall:.3f} s",
        f"throughput     {steps / wall:.4g} object-steps/s, "
        f"{n * abs(duration) / wall:.4g} simulated object-s per wall s",
    ]
    lines += [f"wrote          {getattr(s, 'final_path', None) or getattr(s, 'path', None) or s.out_path}"
              for s in sinks]
    return "\n".join(lines)


def log_counts(sim):
    """What the run's file logs, counted on the simulation: conjunctions, events applied, objects born in
    events (fragments, separated parts, spawns) and object ends (``sim.ends``)."""
    conj = getattr(sim, "conjunctions", None)
    ends = getattr(sim, "ends", None)
    lineage = getattr(sim, "lineage", None)
    born = int((lineage.arrays()["birth_event"] >= 0).sum()) if lineage is not None else \
        len(sim.events.lineage["child"])
    return {"conjunctions": 0 if conj is None else len(conj), "events": len(sim.events.applied),
            "fragments": born, "ends": 0 if ends is None else len(ends["id"])}


def _log_lines(sim):
    counts = log_counts(sim)
    return [f"conjunctions   {counts['conjunctions']}",
            f"events         {counts['events']} ({counts['fragments']} objects born in them)",
            f"object ends    {counts['ends']}"]


def main(argv=None):
    """Stand-alone entry point: ``python -m avid_warp.cli.run SCENARIO.toml ...``."""
    parser = add_run_arguments(argparse.ArgumentParser(prog="avid-warp run", description=__doc__.splitlines()[0]))
    return run_main(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
