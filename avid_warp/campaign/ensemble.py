"""Ensembles batched inside one simulation: many small members as groups of ONE population (issue 19).

A member is a scenario (the campaign's base with its own overrides and seed). Members that differ only
in per-object things (states, masses, shapes, population draws, per-object manoeuvres) share one
``Simulation``: every object carries its member id (``Population.obj_member``), and every pair filter
(the screening's closest approach, the instant-overlap check, hence the contacts, impulses and
break-ups that follow) passes over pairs of two different members; fragments inherit their parent's
member (``events._inherit_member``) and each member's event draws are seeded as in its own run
(``EventLayer.ensemble_draws``). Members that differ in a global setting (gravity, integrator,
duration, epoch, atmosphere, frame, collision settings, output cadence...) have different
``launch_key`` values and run in separate launches.

* ``launch_key(text, overrides, source)``: the scenario without its per-object tables, as a string.
* ``Launch(scenarios, device=None, asset=..., miss_threshold=..., outcomes=OUTCOME_KEYS)``: the merged
  simulation of members with equal keys; ``run()`` propagates it and returns one outcome dict per member
  (``OUTCOME_KEYS``). In screening mode "conjunction" (no response) without "n_collisions" among the
  outcomes, only the pairs of each asset are screened (``CollisionStepper.watch(only=True)``: O(N)).

Outcomes are split back from the shared logs by member id: the collision log (mode "collide") or the
impact records of the screening (mode "conjunction"), the event log (objects spawned), ``sim.ends``
("reentry"), the active flags at the end, and ``CollisionStepper.watch``'s smallest distance of each
object to its member's asset over the dense output (``kernels/approach.member_min_miss``, which also
gives the first contact with the asset where only those pairs are screened).
Known difference from separate runs: a random ``collisions.energy_loss`` draw is keyed by object
indices, which the merge shifts (a fixed fraction, the default, is the same).
"""

import dataclasses
import json
import math
import tomllib

import numpy as np

from ..scenario import ScenarioError, apply_overrides
from ..scenario.schema import copy_tables

PER_OBJECT_KEYS = ("bodies", "populations", "manoeuvres", "seed", "name", "description")
"""Top-level scenario keys members of one launch may differ in (every other key is a global setting)."""

OUTPUT_FILE_KEYS = ("path", "usd")
"""[output] keys that do not change a run (files are not written by member runs)."""

OUTCOME_KEYS = ("collided", "t_collision", "min_miss", "n_collisions", "fragments", "alive_end", "reentered")
"""The outcomes a ``Launch`` measures per member (``campaign.members.OUTCOMES`` describes them)."""


class MemberBuildError(ValueError):
    """A member could not be added to a launch; ``position`` is its place in the launch's list."""

    def __init__(self, position, message):
        super().__init__(message)
        self.position = position


def launch_key(text, overrides=None, source="<string>"):
    """The global settings of a scenario (TOML ``text``, or its parsed dict, with ``overrides`` applied) as
    one canonical string: equal keys may share a launch. ScenarioError for bad TOML or overrides."""
    if isinstance(text, dict):
        data = copy_tables(text)  # the tables copied (overrides and pops change them), the leaves shared
    else:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(source, "", f"not valid TOML: {exc}") from exc
    if overrides:
        apply_overrides(data, overrides, source)
    for key in PER_OBJECT_KEYS:
        data.pop(key, None)
    output = data.get("output")
    if isinstance(output, dict):
        for key in OUTPUT_FILE_KEYS:
            output.pop(key, None)
    return json.dumps(data, sort_keys=True, default=str)


def local_index(scenario, name):
    """Index of the object called ``name`` in the scenario's own simulation (bodies first, then each
    population's objects name_0 .., a population of one by its name); ValueError naming the choices."""
    for i, spec in enumerate(scenario.bodies):
        if spec.body.name == name:
            return i
    start = len(scenario.bodies)
    for pop in scenario.populations:
        if pop.count == 1 and name == pop.name:
            return start
        head, _, tail = str(name).rpartition("_")
        if head == pop.name and tail.isdigit() and str(int(tail)) == tail and int(tail) < pop.count:
            return start + int(tail)
        start += pop.count
    names = [b.body.name for b in scenario.bodies] + [f"{p.name}_0..{p.count - 1}" for p in scenario.populations]
    raise ValueError(f"asset {name!r} is not an object of the scenario; its objects are {names}")


class Launch:
    """Members with one ``launch_key`` merged into one ``Simulation`` on ``device``.

    scenarios: validated ``Scenario`` objects (one per member, in order); asset: the name of the object
    whose collisions and misses are measured in every member (its name in the member's own scenario);
    miss_threshold [m]: the distance within which the closest approach to the asset is root-refined
    (beyond it ``min_miss`` is the smallest distance at the dense-output nodes). A scenario without
    collision screening must be screened for these outcomes: build it with
    ``members.screening_overrides`` (mode "conjunction": no response, the unscreened trajectories).
    Object names get the prefix ``m<k>_`` (k: the member's place in the launch).
    """

    def __init__(self, scenarios, *, asset, device=None, miss_threshold=1000.0, outcomes=OUTCOME_KEYS):
        if not scenarios:
            raise ValueError("scenarios must hold at least one member scenario, got none")
        self.scenarios = list(scenarios)
        self.asset = str(asset)
        self.device = device
        self.miss_threshold = float(miss_threshold)
        unknown = sorted(set(outcomes) - set(OUTCOME_KEYS))
        if unknown:
            raise ValueError(f"outcomes must be names of {OUTCOME_KEYS}, got {unknown}")
        self.outcome_names = tuple(outcomes)
        if not (math.isfinite(self.miss_threshold) and self.miss_threshold >= 0.0):
            raise ValueError(f"miss_threshold must be a finite distance >= 0 m, got {miss_threshold!r}")
        self.sim = None
        self.rows = []  # member k's global row of each of its objects (its scenario's order: bodies first)
        self.assets = []  # the asset's global row of each member
        self._build()

    def _build(self):
        first = self.scenarios[0]
        if first.collisions is None or not first.collisions.enabled:
            raise ValueError("members need collision screening: add members.screening_overrides(...) to the base")
        locals_ = []
        for k, scen in enumerate(self.scenarios):
            try:
                locals_.append(local_index(scen, self.asset))
            except ValueError as exc:
                raise MemberBuildError(k, str(exc)) from exc
        sim = self._merged(first)
        if sim is None:  # members of different layouts, or a row the merged add refuses: one add per member
            sim = self._empty(first)
            for k, scen in enumerate(self.scenarios):
                try:
                    self.rows.append(self._add_member(sim, k, scen))
                except (ScenarioError, ValueError, TypeError) as exc:
                    raise MemberBuildError(k, str(exc)) from exc
        pop = sim.population
        pop.set_member(np.concatenate(self.rows), np.repeat(np.arange(len(self.rows)), [r.size for r in self.rows]))
        for k, scen in enumerate(self.scenarios):
            for spec in scen.manoeuvres:
                try:
                    sim.add_burn([int(self.rows[k][int(i)]) for i in spec.objects], spec.burn, if_short=spec.if_short)
                except (ValueError, TypeError) as exc:
                    raise MemberBuildError(k, f"{spec.key}: {exc}") from exc
        self.assets = [int(rows[i]) for rows, i in zip(self.rows, locals_)]
        # mode "conjunction" responds to nothing: without n_collisions only the asset's pairs need screening
        only = sim.collider.config.mode == "conjunction" and "n_collisions" not in self.outcome_names
        sim.collider.watch(self.assets, self.miss_threshold, only=only)
        sim.events.ensemble_draws({k: s.seed for k, s in enumerate(self.scenarios)}, lambda i: _member_of(sim, i))
        self.sim = sim

    def _empty(self, first):
        """The launch's Simulation (the first member's global settings) with room for every member."""
        sim = dataclasses.replace(first, bodies=(), populations=(), manoeuvres=()).build(self.device)
        sim.population.reserve(max(sum(s.obj_count for s in self.scenarios), 1), exact=True)
        return sim

    def _merged(self, first):
        """The launch with one ``add_many`` per body and per population of the layout, rows of every member
        together (body i of member k is ``<name>_k``); None where the members' layouts differ or a column
        mixes None and values. The members' scenarios validated their states (min_altitude, suborbital):
        the surface tests are not repeated. Sets ``rows``: member k's global row of each of its local objects."""
        layout = [(len(s.bodies), tuple(p.name for p in s.populations)) for s in self.scenarios]
        if len(set(layout)) != 1:
            return None
        sim = self._empty(first)
        starts, blocks = [], []
        floor, sim.min_altitude = sim.min_altitude, None  # validated by each member's scenario: not tested again
        try:
            for i in range(len(first.bodies)):
                specs = [s.bodies[i] for s in self.scenarios]
                starts.append(sim.add_many([b.body for b in specs], name=specs[0].body.name, suborbital=True,
                                           **_columns(specs, [1] * len(specs))).start)
                blocks.append([1] * len(specs))
            for i in range(len(first.populations)):
                specs = [s.populations[i] for s in self.scenarios]
                counts = [p.count for p in specs]
                body = specs[0].body if all(_same_body(p.body, specs[0].body) for p in specs) else \
                    [p.body for p, c in zip(specs, counts) for _ in range(c)]
                starts.append(sim.add_many(body, name=specs[0].name, suborbital=True,
                                           **_columns(specs, counts)).start)
                blocks.append(counts)
        except (_Mixed, ValueError, TypeError):
            return None
        finally:
            sim.min_altitude = floor
        self.rows = []
        for k in range(len(self.scenarios)):
            parts = [np.arange(c[k]) + start + sum(c[:k]) for start, c in zip(starts, blocks)]
            self.rows.append(np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, dtype=np.int64))
        return sim

    def _add_member(self, sim, k, scen):
        """Add member k's bodies and populations (named ``m<k>_...``); returns its rows."""
        pop = sim.population
        start = pop.obj_count
        prefix = f"m{k}_"
        for i, spec in enumerate(scen.bodies):
            with scen._naming(f"bodies[{i}]", spec.body.name):
                sim.add(dataclasses.replace(spec.body, name=prefix + spec.body.name), r=spec.r, v=spec.v, q=spec.q,
                        omega=spec.omega, suborbital=spec.suborbital, cd=spec.cd, drag_area=spec.drag_area,
                        cr=spec.cr, srp_area=spec.srp_area, aero=spec.aero, propellant=spec.propellant,
                        dry_inertia=spec.dry_inertia)
        for i, p in enumerate(scen.populations):
            with scen._naming(f"populations[{i}]", p.name):
                sim.add_many(p.body, r=p.r, v=p.v, q=p.q, omega=p.omega, name=prefix + p.name,
                             suborbital=p.suborbital, cd=p.cd, drag_area=p.drag_area, cr=p.cr, srp_area=p.srp_area,
                             aero=p.aero, propellant=p.propellant, dry_inertia=p.dry_inertia)
        return np.arange(start, pop.obj_count, dtype=np.int64)

    def run(self):
        """Propagate every member together (the first scenario's run settings: they are global) and
        return one dict of ``OUTCOME_KEYS`` per member, in order."""
        self.sim.run(store=False, **self.scenarios[0].run_kwargs())
        return self.outcomes()

    def outcomes(self):
        """Per-member outcomes split from the shared logs by member id (see the module docstring)."""
        sim = self.sim
        pop = sim.population
        member = pop.numpy("obj_member")
        n_members = len(self.scenarios)
        miss, hit_time = sim.collider.watched()
        hits = _hits(sim)  # (time, id_a, id_b) of every collision / impact
        if sim.collider.watch_only:  # the asset's impacts from the watched pairs (nothing else was screened)
            first = {}
            for i in np.flatnonzero(np.isfinite(hit_time) & (member >= 0)):
                k, t = int(member[i]), float(hit_time[i])
                if t < first.get(k, (math.inf, 0))[0]:
                    first[k] = (t, int(i))
            hits = sorted((t, min(i, self.assets[k]), max(i, self.assets[k])) for k, (t, i) in first.items())
        t_hit = [math.nan] * n_members
        n_hits = np.zeros(n_members, dtype=np.int64)
        assets = {row: k for k, row in enumerate(self.assets)}
        for t, a, b in hits:
            k = int(member[a])
            if 0 <= k < n_members:
                n_hits[k] += 1
            for i in (a, b):
                m = assets.get(int(i))
                if m is not None and not t_hit[m] <= t:
                    t_hit[m] = float(t)
        spawned = np.zeros(n_members, dtype=np.int64)
        for _event, outcome in sim.events.applied:
            ks = member[np.asarray(outcome.spawned, dtype=np.int64)]
            spawned += np.bincount(ks[ks >= 0], minlength=n_members)[:n_members]
        ends = sim.ends
        gone = member[ends["id"][ends["reason"] == "reentry"]]
        reentered = np.bincount(gone[gone >= 0], minlength=n_members)[:n_members]
        live = member[(pop.numpy("obj_active") != 0) & (member >= 0)]
        alive = np.bincount(live, minlength=n_members)[:n_members]
        out = []
        for k in range(n_members):
            mine = miss[member == k]
            best = float(mine.min()) if mine.size and np.isfinite(mine.min()) else math.nan
            out.append({"collided": not math.isnan(t_hit[k]), "t_collision": t_hit[k], "min_miss": best,
                        "n_collisions": None if sim.collider.watch_only else int(n_hits[k]),
                        "fragments": int(spawned[k]), "alive_end": int(alive[k]),
                        "reentered": int(reentered[k])})
        return out


def _hits(sim):
    """(time [s], id_a, id_b) of every collision: the collision log in mode "collide", the impact records
    of the screening in mode "conjunction" (time of impact)."""
    log = sim.collision_log
    rows = []
    if log is not None and len(log["time"]):
        rows += list(zip(np.asarray(log["time"], dtype=float), np.asarray(log["id_a"], dtype=np.int64),
                         np.asarray(log["id_b"], dtype=np.int64)))
    if sim.collider.config.mode == "conjunction":
        rec = sim.conjunctions
        if rec is not None and rec.size:
            rec = rec[rec["impact"]]
            rows += list(zip(rec["toi"].astype(float), rec["id_a"].astype(np.int64), rec["id_b"].astype(np.int64)))
    return sorted(rows)


def _member_of(sim, i):
    """Ensemble member of object ``i`` now (-1: none, or not an object yet)."""
    pop = sim.population
    i = int(i)
    return int(pop.obj_member[i:i + 1].numpy()[0]) if 0 <= i < pop.obj_count else -1


class _Mixed(ValueError):
    """A column mixes None (the model's default) and values across members: no merged add."""


def _same_body(a, b):
    """Bodies of equal mass, shape, inertia and surface points (one Body may serve both)."""
    if a is b:
        return True
    same = a.mass == b.mass and type(a.shape) is type(b.shape) and a.shape_id == b.shape_id
    same = same and np.array_equal(a.shape_params, b.shape_params) and np.array_equal(a.inertia, b.inertia)
    pa, pb = getattr(a, "surface_points", None), getattr(b, "surface_points", None)
    return bool(same and (pa is None) == (pb is None) and (pa is None or np.array_equal(pa, pb)))


def _columns(specs, counts):
    """``add_many`` keyword arguments of the rows of ``specs`` (one BodySpec or PopulationSpec per member,
    with ``counts`` rows each), stacked in member order."""
    def cat(name, trailing=(), optional=False):
        values = [getattr(s, name) for s in specs]
        if optional and all(v is None for v in values):
            return None
        if any(v is None for v in values):
            raise _Mixed(name)
        first = np.asarray(values[0], dtype=np.float64)
        if first.shape == trailing and all(np.array_equal(np.asarray(v, dtype=np.float64), first) for v in values[1:]):
            # one value for every row (a shared cd, the same initial state): a zero-stride view, which
            # Population.append fills on the device instead of copying N equal rows
            return np.broadcast_to(first, (sum(counts),) + trailing)
        return np.concatenate([np.broadcast_to(np.asarray(v, dtype=np.float64), (c,) + trailing)
                               for v, c in zip(values, counts)])

    aeros = [s.aero for s in specs]
    aero = aeros[0] if all(a is aeros[0] for a in aeros) else [a for a, c in zip(aeros, counts) for _ in range(c)]
    return {"r": cat("r", (3,)), "v": cat("v", (3,)), "q": cat("q", (4,)), "omega": cat("omega", (3,)),
            "cd": cat("cd"), "drag_area": cat("drag_area"), "cr": cat("cr", optional=True),
            "srp_area": cat("srp_area", optional=True), "aero": aero, "propellant": cat("propellant"),
            "dry_inertia": cat("dry_inertia", (3,), optional=True)}
