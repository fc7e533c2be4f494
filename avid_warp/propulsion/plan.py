"""The burns of one simulation: checked when they are added (time, overlaps, propellant), packed onto
the device (kernels/propulsion.py ``Propulsion``: per object a contiguous list in time order) and
logged when they end, with the propellant used and the delta-v delivered.

Each object with burns needs a propellant model (``Simulation.add(..., propellant=kg)``): its dry mass
is its mass less the propellant, and no burn may take it below the dry mass (``if_short="error"``
refuses it, ``"truncate"`` shortens a finite burn to the propellant left or scales an impulse down).
"""

import math

import numpy as np

from ..kernels import ids
from .burns import FiniteBurn, ImpulsiveBurn
from .profile import G0, ThrustProfile

LOG_FIELDS = ("burn", "obj", "kind", "t_start", "t_end", "propellant", "delta_v", "mass_before", "mass_after",
              "truncated")
"""Columns of ``Simulation.burn_log()``: burn id, object, "finite"/"impulse", start and end [s], propellant
used [kg], delta-v delivered [m/s] (the integral of the thrust acceleration; for an object removed
during its burn, up to its removal), mass before and after [kg], whether it was cut to the propellant."""


class BurnPlan:
    """Burns by object; ``version`` counts changes (the device table is repacked on the next launch)."""

    def __init__(self):
        self.burns = []  # dicts: seq, obj, burn, t0, t1, truncated, logged
        self._by_obj = {}  # obj -> its burn dicts
        self._unlogged = []  # burns not logged yet
        self.version = 0
        self._packed = {}
        self._table = None
        self.log_rows = []

    @property
    def active(self):
        return bool(self.burns)

    # -- adding -------------------------------------------------------------------------------------
    def add(self, sim, ids_, burn, *, start=None, if_short="error", now=None):
        """Schedule ``burn`` for each object of ``ids_`` (see ``Simulation.add_burn``); returns the burn ids.
        All objects are checked before any burn is added (one refused: none added). ``now`` [s]: the time
        the objects' states refer to (default ``sim.t``; an altitude trigger sets it to its crossing)."""
        now = sim.t if now is None else float(now)
        if not isinstance(burn, (FiniteBurn, ImpulsiveBurn)):
            raise TypeError(f"burn must be an avid_warp.propulsion.FiniteBurn or ImpulsiveBurn, got "
                            f"{type(burn).__name__}")
        if if_short not in ("error", "truncate"):
            raise ValueError(f"if_short must be 'error' or 'truncate', got {if_short!r}")
        pop = sim.population
        objects = _checked_objects(ids_, pop)
        starts = _checked_starts(burn.start if start is None else start, len(objects), now)
        active = pop.numpy("obj_active")
        dry = pop.numpy("obj_dry_mass")
        for obj in objects:
            if not active[obj]:
                raise ValueError(f"object {obj} ({pop.name(obj)!r}) is not active: it cannot burn")
            if dry[obj] <= 0.0:
                raise ValueError(f"object {obj} ({pop.name(obj)!r}) has no propellant model: add it with "
                                 "Simulation.add(..., propellant=kg)")
        pending = [[b for b in self._by_obj.get(obj, ()) if b["t1"] >= now] for obj in objects]
        t_ref = [min([now] + [b["t0"] for b in mine]) for mine in pending]  # a burn under way: from its start
        masses = sim.masses_at(objects, t_ref, applied=False)
        items = [self._checked_item(obj, pop.name(obj), burn, t0, mine, float(m), float(dry[obj]), if_short)
                 for obj, t0, mine, m in zip(objects, starts, pending, masses)]
        for item in items:
            item["seq"] = len(self.burns)
            self.burns.append(item)
            self._by_obj.setdefault(item["obj"], []).append(item)
        self._unlogged.extend(items)
        self.version += 1
        return [item["seq"] for item in items]

    @staticmethod
    def _checked_item(obj, name, burn, t0, mine, m, dry, if_short):
        """The burn of ``obj`` from t0, checked against its pending burns ``mine`` (overlap) and its mass m at
        their start (propellant), or cut to the propellant left."""
        t1 = t0 + burn.duration
        for b in mine:
            if (burn.kind == "finite" and b["burn"].kind == "finite" and t0 < b["t1"] and b["t0"] < t1) or \
                    (burn.kind == "impulse" and b["burn"].kind == "finite" and b["t0"] <= t0 < b["t1"]) or \
                    (burn.kind == "finite" and b["burn"].kind == "impulse" and t0 <= b["t0"] < t1):
                raise ValueError(f"object {obj} ({name!r}): the burn over [{t0:g}, {t1:g}] s overlaps burn "
                                 f"{b['seq']} over [{b['t0']:g}, {b['t1']:g}] s (one burn at a time)")
        item = {"seq": -1, "obj": obj, "burn": burn, "t0": t0, "t1": t1, "truncated": False, "logged": False}
        for b in sorted(mine + [item], key=lambda x: x["t0"]):
            after = _mass_after(b["burn"], m)
            if after < dry * (1.0 - 1e-12):
                if b is not item or if_short == "error":
                    raise ValueError(f"object {obj} ({name!r}): burn over [{t0:g}, {t1:g}] s would use "
                                     f"{m - after:.6g} kg of propellant after the earlier burns, but "
                                     f"{max(m - dry, 0.0):.6g} kg are left (dry mass {dry:g} kg); "
                                     "if_short='truncate' cuts it to what is left")
                item["burn"], item["truncated"] = _truncated(b["burn"], m, dry), True
                item["t1"] = t0 + item["burn"].duration
                after = dry
            m = after
        return item

    # -- device table -------------------------------------------------------------------------------
    def _host_table(self, device_key):
        """Host arrays of the burn table (sorted by object and start) and per object (first, count)."""
        if self._table is not None and self._table[0] == self.version:
            return self._table[1]
        order = sorted(range(len(self.burns)), key=lambda k: (self.burns[k]["obj"], self.burns[k]["t0"]))
        cols = {k: [] for k in ("kind", "t0", "t1", "frame", "vector", "point", "exhaust", "first", "count")}
        nodes = {"t": [], "value": [], "rate": [], "cum": []}
        n_nodes = 0
        for k in order:
            b = self.burns[k]
            burn = b["burn"]
            cols["t0"].append(b["t0"])
            cols["t1"].append(b["t1"])
            cols["frame"].append(ids.BURN_FRAMES.index(burn.frame))
            if burn.kind == "impulse":
                cols["kind"].append(ids.BURN_IMPULSE)
                cols["vector"].append(burn.delta_v)
                cols["point"].append(np.zeros(3))
                cols["exhaust"].append(G0 * burn.isp)
                cols["first"].append(0)
                cols["count"].append(0)
                continue
            prof = burn.profile
            cols["kind"].append(ids.BURN_THRUST if prof.kind == "thrust" else ids.BURN_ACCELERATION)
            cols["vector"].append(burn.direction)
            cols["point"].append(burn.thrust_point_body)
            cols["exhaust"].append(G0 * burn.isp if burn.isp else 0.0)
            cols["first"].append(n_nodes)
            cols["count"].append(len(prof.time))
            nodes["t"].append(prof.time)
            nodes["value"].append(prof.value)
            nodes["rate"].append(prof.rate(burn.isp))
            nodes["cum"].append(prof.cumulative(burn.isp))
            n_nodes += len(prof.time)
        objs = np.array([self.burns[k]["obj"] for k in order], dtype=np.int64)
        table = {"order": order, "objs": objs, "cols": cols,
                 "nodes": {k: np.concatenate(v) if v else np.zeros(1) for k, v in nodes.items()}}
        self._table = (self.version, table)
        return table

    def write_population(self, pop):
        """Point each object at its burns (obj_burn_first, obj_burn_count) after a change."""
        table = self._host_table(None)
        objs = table["objs"]
        first = np.full(pop.obj_count, -1, dtype=np.int32)
        count = np.zeros(pop.obj_count, dtype=np.int32)
        if objs.size:
            uniq, start, n = np.unique(objs, return_index=True, return_counts=True)
            first[uniq], count[uniq] = start, n
        changed = np.nonzero((pop.numpy("obj_burn_count") != count) | (pop.numpy("obj_burn_first") != first))[0]
        if changed.size:
            pop.update_rows("obj_burn_first", changed, first[changed])
            pop.update_rows("obj_burn_count", changed, count[changed])

    def device_struct(self, device, rows):
        """The ``kernels.propulsion.Propulsion`` of a launch over ``rows`` (burn table packed once per
        version and device; per-object arrays those of ``rows``)."""
        import warp as wp  # lazy: Warp only when a launch needs the table

        from ..kernels.propulsion import Propulsion  # lazy: Warp kernels

        key = str(device)
        cached = self._packed.get(key)
        if cached is None or cached[0] != self.version:
            t = self._host_table(key)
            c, nd = t["cols"], t["nodes"]
            s = Propulsion()

            def arr(values, dtype, zero):
                x = np.asarray(values if len(values) else [zero])
                return wp.array(np.ascontiguousarray(x), dtype=dtype, device=device)

            s.burn_kind = arr(c["kind"], wp.int32, 0)
            s.burn_t0, s.burn_t1 = arr(c["t0"], wp.float64, 0.0), arr(c["t1"], wp.float64, 0.0)
            s.burn_frame = arr(c["frame"], wp.int32, 0)
            s.burn_vector = arr(c["vector"], wp.vec3d, np.zeros(3))
            s.burn_point_body = arr(c["point"], wp.vec3d, np.zeros(3))
            s.burn_exhaust = arr(c["exhaust"], wp.float64, 1.0)
            s.burn_node_first, s.burn_node_count = arr(c["first"], wp.int32, 0), arr(c["count"], wp.int32, 0)
            for name in ("t", "value", "rate", "cum"):
                setattr(s, "node_" + name, wp.array(nd[name], dtype=wp.float64, device=device))
            cached = (self.version, s)
            self._packed[key] = cached
        s = cached[1]
        s.obj_first, s.obj_count = rows.obj_burn_first, rows.obj_burn_count
        s.obj_sync_t, s.obj_seg_t = rows.obj_burn_sync_t, rows.obj_burn_seg_t
        s.obj_dry_mass, s.obj_dry_inertia = rows.obj_dry_mass, rows.obj_dry_inertia
        s.obj_inertia_per_kg = rows.obj_inertia_per_kg
        return s

    # -- log ----------------------------------------------------------------------------------------
    def log_finished(self, sim):
        """Log (``sim.events`` kind "burn_end", and ``log_rows``) every burn that ended by ``sim.t`` or whose
        object was removed."""
        if not self._unlogged:
            return
        active = sim.population.numpy("obj_active")
        done = [b["t1"] < sim.t or (b["burn"].kind == "finite" and b["t1"] == sim.t) or not active[b["obj"]]
                for b in self._unlogged]
        todo = [b for b, d in zip(self._unlogged, done) if d]
        if not todo:
            return
        self._unlogged = [b for b, d in zip(self._unlogged, done) if not d]
        ends = {int(i): t for i, t in zip(sim.ends["id"], sim.ends["time"])}
        cut = [min(b["t1"], ends.get(b["obj"], b["t1"])) for b in todo]
        before = sim.masses_at([b["obj"] for b in todo], [b["t0"] for b in todo], applied=False)
        after = sim.masses_at([b["obj"] for b in todo], cut, applied=True)
        for b, t_cut, m0, m1 in zip(todo, cut, before, after):
            b["logged"] = True
            burn = b["burn"]
            dv = _delta_v(burn, m0, m1, t_cut - b["t0"])
            row = {"burn": b["seq"], "obj": b["obj"], "kind": burn.kind, "t_start": b["t0"], "t_end": t_cut,
                   "propellant": m0 - m1, "delta_v": dv, "mass_before": m0, "mass_after": m1,
                   "truncated": b["truncated"]}
            self.log_rows.append(row)
            sim.events.recorded(t_cut, "burn_end", [b["obj"]], row)

    def log(self):
        """The logged burns as numpy arrays (``LOG_FIELDS``), in the order they ended."""
        rows = self.log_rows
        return {k: np.array([r[k] for r in rows]) for k in LOG_FIELDS}


def _checked_objects(ids_, pop):
    arr = np.atleast_1d(np.asarray(ids_))
    if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"ids must be a non-empty 1-D sequence of object indices, got {ids_!r}")
    if np.any((arr < 0) | (arr >= pop.obj_count)):
        raise ValueError(f"ids must be object indices in [0, {pop.obj_count}), got {arr.tolist()}")
    if len(set(arr.tolist())) != arr.size:
        raise ValueError(f"ids must not repeat an object, got {arr.tolist()}")
    return [int(i) for i in arr]


def _checked_starts(start, n, t_now):
    """Start times [s] per object: one for all or one per object, finite and not before ``t_now``."""
    if start is None:
        raise ValueError("the burn has no start time: give FiniteBurn(..., start=) / ImpulsiveBurn(..., time=) "
                         "or add_burn(..., start=)")
    t = np.asarray(start, dtype=np.float64)
    if t.ndim > 1 or (t.ndim == 1 and t.shape[0] != n):
        raise ValueError(f"start must be one time or one per id ({n}), got shape {t.shape}")
    t = np.broadcast_to(t, (n,))
    bad = ~(np.isfinite(t) & (t >= t_now))
    if np.any(bad):
        raise ValueError(f"burn start must be >= the simulation time {t_now:g} s (a burn cannot act in the "
                         f"past), got {float(t[bad][0])!r}")
    return [float(x) for x in t]


def _mass_after(burn, m):
    """Mass [kg] after ``burn`` from mass m (host twin of kernels/propulsion.py for the checks)."""
    if burn.kind == "impulse":
        return m * math.exp(-float(np.linalg.norm(burn.delta_v)) / (G0 * burn.isp))
    used = float(burn.profile.cumulative(burn.isp)[-1])
    return m - used if burn.profile.kind == "thrust" else m * math.exp(-used)


def _truncated(burn, m, dry):
    """``burn`` cut so that it ends with the mass ``dry`` [kg] from m."""
    if burn.kind == "impulse":
        dv = G0 * burn.isp * math.log(m / dry) if m > dry else 0.0
        scale = dv / float(np.linalg.norm(burn.delta_v))
        return ImpulsiveBurn(burn.delta_v * scale, burn.start, frame=burn.frame, isp=burn.isp)
    prof = burn.profile
    cum = prof.cumulative(burn.isp)
    budget = (m - dry) if prof.kind == "thrust" else math.log(m / dry)
    k = int(np.searchsorted(cum, budget, side="right"))  # cum[k - 1] <= budget < cum[k]
    if k <= 1 and budget <= 0.0:
        raise ValueError(f"no propellant left for the burn at {burn.start} s (mass {m:g} kg, dry {dry:g} kg)")
    t_a, r = prof.time[k - 1], prof.rate(burn.isp)
    # the exact end: cum[k-1] + (x - t_a) (2 r_a + s (x - t_a)) / 2 = budget, s the rate's slope
    slope = (r[k] - r[k - 1]) / (prof.time[k] - t_a)
    need = budget - cum[k - 1]
    dx = 2.0 * need / (r[k - 1] + math.sqrt(r[k - 1] ** 2 + 2.0 * slope * need)) if need > 0 else 0.0
    t_end = t_a + dx
    f = dx / (prof.time[k] - t_a)
    time = np.append(prof.time[:k], t_end)
    value = np.append(prof.value[:k], prof.value[k - 1] + f * (prof.value[k] - prof.value[k - 1]))
    flow = None if prof.mass_flow is None else np.append(prof.mass_flow[:k], r[k - 1] + f * (r[k] - r[k - 1]))
    kwargs = {prof.kind: value}
    cut = ThrustProfile(time, mass_flow=flow, name=f"{prof.name} (cut to the propellant)", **kwargs)
    return FiniteBurn(cut, burn.start, direction=burn.direction, frame=burn.frame, isp=burn.isp,
                      thrust_point_body=burn.thrust_point_body)


def _delta_v(burn, m0, m1, length):
    """Delta-v [m/s] the burn delivered over ``length`` [s] from its start (masses m0 -> m1)."""
    if burn.kind == "impulse":
        return G0 * burn.isp * math.log(m0 / m1) if m1 > 0 else math.nan
    prof = burn.profile
    if prof.kind == "acceleration":
        t = np.linspace(0.0, length, 4001)
        return float(np.trapezoid(np.interp(t, prof.time, prof.value), t))
    if prof.mass_flow is None:
        return G0 * burn.isp * math.log(m0 / m1)  # the rocket equation: exact for a constant Isp
    t = np.union1d(np.linspace(0.0, length, 4001), prof.time[prof.time <= length])
    thrust = np.interp(t, prof.time, prof.value)
    flow = np.interp(t, prof.time, prof.mass_flow)
    used = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (flow[1:] + flow[:-1]))])
    return float(np.trapezoid(thrust / (m0 - used), t))
