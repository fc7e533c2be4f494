"""The member runner of campaigns: run members of one base scenario and report their outcomes (issue 19).

API (stable; the campaign engine, ``avid_warp.campaign.engine``, calls it once per task)::

    OUTCOMES: dict  name -> (dtype, unit, meaning) of every outcome run_members can report
    run_members(base, members, *, outcomes=None, asset=None, device=None, batch=True, base_dir=None,
                max_batch=64, miss_threshold=1000.0, prefetch=False) -> list[dict]

base:      a scenario file path (str or os.PathLike ending in ".toml") or the TOML text itself (paths in
           it relative to ``base_dir``, default the working directory).
members:   a list of {"index": int, "seed": int >= 0, "overrides": {dotted.key: value}}; the member's
           scenario is the base with ``overrides`` applied and ``seed`` as its top-level seed (an
           explicit "seed" override wins).
outcomes:  names of ``OUTCOMES`` to report (None: all of them); an unknown name is a ValueError. In
           screening mode "conjunction" (below) a list without "n_collisions" screens only the asset's
           pairs, O(N) per stretch instead of the whole broad phase (2x faster at 10,000 objects).
asset:     the name of the object whose collisions and misses are measured (a body's name, or a
           population object's ``name_k``); None: the base's first [[bodies]] entry.
device:    Warp device name (None: the default one).
batch:     True: members whose scenarios differ only in per-object things (states, masses, shapes,
           population draws, per-object manoeuvres) run together as groups of one population in one
           simulation (``campaign.ensemble``), at most ``max_batch`` per launch; members differing in a
           global setting (gravity, integrator, duration, epoch, atmosphere, frame, collisions, output
           cadence, ...) run in separate launches. False: one launch per member. Both give the same
           outcomes (tests/test_ensemble.py).
miss_threshold: [m] distance to the asset within which the closest approach is root-refined for
           ``min_miss`` (beyond it: the smallest distance at the collision-interval nodes).
prefetch:  True: the next launch's members are loaded (``loads_scenario``) in a worker thread while a
           launch runs, so their host work overlaps the device's (the thread makes no Warp array or
           launch); False: in turn. Members load launch by launch either way (two launches' scenarios
           in memory at most). Same outcomes.

Returns one dict per member, in the order given: {"index", "seed", "status": "ok" | "failed",
"error": "" or the message, then each requested outcome}. A member that fails (a bad parameter: its
``ScenarioError`` naming the key; an error while it is added or run) is returned as failed with the
message and its outcomes None; the others still run (a failed launch is retried member by member).

The outcomes need the collision screening: a base whose [collisions] are not enabled is screened in
mode "conjunction" (impacts detected, no collision response: the trajectories are those of the
unscreened run) with ``conjunction_threshold = SCREEN_THRESHOLD`` (``screening_overrides``); ``min_miss``
comes from the dense output whatever the threshold (``CollisionStepper.watch``).

``bench_members(device, n_members, batch, objects_per_member, duration)`` times members per second of
debris_field.toml-like members (1 satellite + debris).
"""

from concurrent.futures import ThreadPoolExecutor
import math
import os
import time
import tomllib

from .. import _paths
from ..scenario import ScenarioError, loads_scenario
from .ensemble import Launch, MemberBuildError, launch_key, local_index

OUTCOMES = {
    "collided": ("bool", "", "the asset collided with another object (a logged collision; in screening mode "
                 "\"conjunction\" an impact of the screening: the bounding spheres plus margin touched)"),
    "t_collision": ("float64", "s", "time of the asset's first collision since the run's start (NaN: none)"),
    "min_miss": ("float64", "m", "smallest centre distance of the asset to any other object of its member over "
                 "the run (continuous closest approach within miss_threshold, else the dense-output nodes; "
                 "NaN: no other object)"),
    "n_collisions": ("int64", "", "collisions (or screening impacts) between objects of the member"),
    "fragments": ("int64", "", "objects spawned by break-ups and other events of the member"),
    "alive_end": ("int64", "", "active objects of the member at the end of the run"),
    "reentered": ("int64", "", "objects of the member that re-entered: crossed the re-entry floor (the larger of "
                  "min_altitude, default the surface, and [events] reentry_altitude)"),
}
"""Outcome name -> (dtype, unit, meaning); what ``run_members`` reports per member."""

MEMBER_KEYS = ("index", "seed", "overrides")

SCREEN_THRESHOLD = 1e-3
"""[m] conjunction threshold of the screening ``run_members`` switches on for a base without one."""


def screening_overrides(text):
    """Overrides that switch on the collision screening when the base TOML ``text`` does not enable it
    (mode "conjunction": impacts detected, no response; threshold ``SCREEN_THRESHOLD``); {} when it does."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return {}  # the member's own load reports the error
    table = data.get("collisions", {})
    if not isinstance(table, dict) or table.get("enabled", False) is True:
        return {}
    # the records are read for impacts only (min_miss comes from CollisionStepper.watch): a threshold of
    # SCREEN_THRESHOLD keeps the candidate reach at the contact distance, the cheapest screen
    return {"collisions.enabled": True, "collisions.mode": "conjunction",
            "collisions.conjunction_threshold": SCREEN_THRESHOLD}


def _base_text(base, base_dir):
    """(text, source, base_dir) of ``base``: a path (".toml", or an existing file) or TOML text."""
    if isinstance(base, os.PathLike) or (isinstance(base, str) and "\n" not in base
                                         and (base.endswith(".toml") or os.path.isfile(base))):
        path = os.fspath(base)
        if not os.path.isfile(path):
            raise ScenarioError(path, "", "scenario file not found")
        with open(path, encoding="utf-8") as fh:
            return fh.read(), path, base_dir or os.path.dirname(os.path.abspath(path))
    if not isinstance(base, str):
        raise TypeError(f"base must be a scenario path or TOML text, got {type(base).__name__}")
    return base, "<base>", base_dir or "."


def _checked_member(member, pos):
    """(index, seed, overrides) of one entry of ``members``; TypeError/ValueError naming the entry."""
    if not isinstance(member, dict) or set(member) - set(MEMBER_KEYS) or not {"index", "seed"} <= set(member):
        raise TypeError(f"members[{pos}] must be a dict with keys {MEMBER_KEYS} ('overrides' optional), got "
                        f"{member!r}")
    index, seed, overrides = member["index"], member["seed"], member.get("overrides") or {}
    for name, value in (("index", index), ("seed", seed)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"members[{pos}].{name} must be an integer >= 0, got {value!r}")
    if not isinstance(overrides, dict):
        raise TypeError(f"members[{pos}].overrides must be a dict {{dotted.key: value}}, got {overrides!r}")
    return index, seed, dict(overrides)


def _checked_outcomes(outcomes):
    if outcomes is None:
        return tuple(OUTCOMES)
    names = (outcomes,) if isinstance(outcomes, str) else tuple(outcomes)
    bad = [n for n in names if n not in OUTCOMES]
    if bad:
        raise ValueError(f"outcomes must be names of OUTCOMES {list(OUTCOMES)}, got {bad}")
    return names


def run_members(base, members, *, outcomes=None, asset=None, device=None, batch=True, base_dir=None,
                max_batch=64, miss_threshold=1000.0, prefetch=False):
    """Run ``members`` of the scenario ``base`` and return one outcome dict per member (module docstring).
    ``prefetch``: load the next launch's member scenarios in a thread while a launch runs (host work that
    overlaps the device's; the thread touches no Warp array). Same outcomes either way."""
    names = _checked_outcomes(outcomes)
    if isinstance(max_batch, bool) or not isinstance(max_batch, int) or max_batch < 1:
        raise ValueError(f"max_batch must be an integer >= 1, got {max_batch!r}")
    if not (isinstance(miss_threshold, (int, float)) and math.isfinite(miss_threshold) and miss_threshold >= 0):
        raise ValueError(f"miss_threshold must be a finite distance >= 0 m, got {miss_threshold!r}")
    checked = [_checked_member(m, pos) for pos, m in enumerate(members)]
    results = [{"index": i, "seed": s, "status": "ok", "error": "", **{n: None for n in names}}
               for i, s, _ in checked]
    try:
        text, source, base_dir = _base_text(base, base_dir)
    except ScenarioError as exc:
        for row in results:
            _fail(row, exc)
        return results
    screening = screening_overrides(text)
    try:
        parsed = tomllib.loads(text)  # once: each member's launch key starts from a copy
    except tomllib.TOMLDecodeError:
        parsed = text  # each member's load reports the error
    groups = {}  # launch key -> [(position, overrides, error of the key)]: the launches, before any load
    for pos, (_index, seed, overrides) in enumerate(checked):
        full = {**screening, "seed": seed, **overrides}
        try:
            key, error = launch_key(parsed, full, source), None
        except Exception as exc:  # reported if the member's own load passes (it names the bad key first)
            key, error = ("unkeyed", pos), exc
        groups.setdefault(key, []).append((pos, full, error))

    def load(item):
        pos, full, error = item
        scen = loads_scenario(text, source=source, base_dir=base_dir, overrides=full, device=device)
        name = asset if asset is not None else _first_body(scen)
        local_index(scen, name)
        if error is not None:
            raise error
        return pos, scen, name

    chunks = _loaded_chunks(groups.values(), load, max_batch if batch else 1)
    for chunk, failed in _prefetched(chunks) if prefetch else chunks:
        for pos, exc in failed:
            _fail(results[pos], exc)
        if chunk:
            _run_chunk(chunk, results, names, device, miss_threshold)
    return results


def _loaded_chunks(groups, load, size):
    """(chunk, failed) per launch, in order: up to ``size`` loaded members (position, scenario, asset) of
    one group, and the (position, error) of the members of the group that failed to load on the way.
    Members load chunk by chunk, so a campaign holds two launches' scenarios at most, not all of them."""
    for group in groups:
        items = iter(group)
        while True:
            chunk, failed = [], []
            for item in items:
                try:
                    chunk.append(load(item))
                except (ScenarioError, ValueError, TypeError) as exc:
                    failed.append((item[0], exc))
                if len(chunk) == size:
                    break
            yield chunk, failed
            if len(chunk) < size:  # the group is exhausted
                break


def _prefetched(chunks):
    """The items of the iterator ``chunks``, the next one computed in a worker thread while the caller
    uses the current one (the first in the caller's thread: nothing runs before it)."""
    item = next(chunks, None)
    if item is None:
        return
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="avid-warp-member-load") as pool:
        while item is not None:
            ahead = pool.submit(next, chunks, None)
            yield item
            item = ahead.result()


def _first_body(scen):
    if not scen.bodies:
        raise ValueError("asset must name an object: the scenario has no [[bodies]] entry to default to")
    return scen.bodies[0].body.name


def _fail(row, exc):
    row["status"] = "failed"
    row["error"] = f"{type(exc).__name__}: {exc}"


def _run_chunk(chunk, results, names, device, miss_threshold):
    """Run members (position, scenario, asset) in one launch; a member that cannot be added fails alone,
    and a launch that fails while running is retried member by member (so only the culprit fails)."""
    chunk = list(chunk)
    while chunk:
        by_asset = {}
        for item in chunk:
            by_asset.setdefault(item[2], []).append(item)
        if len(by_asset) > 1:  # one asset name per launch
            for part in by_asset.values():
                _run_chunk(part, results, names, device, miss_threshold)
            return
        try:
            launch = Launch([s for _, s, _ in chunk], asset=chunk[0][2], device=device, miss_threshold=miss_threshold,
                            outcomes=names)
        except MemberBuildError as exc:
            pos = chunk[exc.position][0]
            _fail(results[pos], exc.__cause__ or exc)
            chunk = chunk[:exc.position] + chunk[exc.position + 1:]
            continue
        try:
            outs = launch.run()
        except Exception as exc:  # a run error: isolate the member that causes it
            if len(chunk) == 1:
                _fail(results[chunk[0][0]], exc)
                return
            for item in chunk:
                _run_chunk([item], results, names, device, miss_threshold)
            return
        for (pos, _, _), out in zip(chunk, outs):
            results[pos].update({n: out[n] for n in names})
        return


def bench_members(device=None, n_members=32, batch=True, objects_per_member=21, duration=600.0, *,
                  max_batch=None, miss_threshold=1000.0, outcomes=None, prefetch=False):
    """Members per second of debris_field.toml members (1 satellite + ``objects_per_member`` - 1 debris,
    each member its own seed, ``duration`` [s], screened in mode "conjunction"), run ``batch``-ed
    (``max_batch`` per launch, default all) or one per launch, reporting ``outcomes`` (None: all; without
    "n_collisions" only the satellite's pairs are screened). Returns {"members", "seconds",
    "members_per_s", "members_per_min", "objects", "batch", "device", "failed"}. The first call also
    compiles the kernels: time a second call."""
    path = _paths.asset_path("scenarios/debris_field.toml")
    overrides = {"populations[0].count": int(objects_per_member) - 1, "duration": float(duration),
                 "output.record_every": float(duration)}
    members = [{"index": k, "seed": 1000 + k, "overrides": overrides} for k in range(int(n_members))]
    t0 = time.perf_counter()
    rows = run_members(path, members, device=device, batch=batch, max_batch=max_batch or max(int(n_members), 1),
                       prefetch=prefetch,
                       miss_threshold=miss_threshold, outcomes=outcomes)
    seconds = time.perf_counter() - t0
    return {"members": int(n_members), "seconds": seconds, "members_per_s": n_members / seconds,
            "members_per_min": 60.0 * n_members / seconds, "objects": int(objects_per_member), "batch": bool(batch),
            "device": str(device), "failed": [r["error"] for r in rows if r["status"] != "ok"]}
