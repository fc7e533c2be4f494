"""Altitude-triggered burns: a burn that starts when an object's geodetic altitude crosses a level.

The host keeps the triggered objects' rows at the start of each span (the advance between output
times or events), compares their altitudes at its two ends, and for an object whose altitudes straddle
the level finds the crossing by bisection, re-integrating that object alone (``advance_subset``: O(1)
per object) from the span's start to 1 microsecond; the burn is added there and the object advanced
with it to the span's end. A span that dips below the level and back (or the reverse) shows no
crossing: record more often than the object stays on one side. DOP853 runs without collision
screening only.
"""

import numpy as np

from ..coords import ecf_to_geodetic
from ..frames import ecf_from_eci
from ..population import STATE_FIELDS

SNAPSHOT_FIELDS = STATE_FIELDS + ("obj_h", "obj_mass", "obj_inertia", "obj_burn_sync_t")
"""Rows restored before each bisection step (what an integration launch reads and writes)."""
TIME_TOLERANCE = 1.0e-6
"""Bisection stops when the crossing is bracketed to this [s]."""


class AltitudeTrigger:
    """Objects ``ids`` (armed until their crossing), level ``altitude`` [m], ``crossing`` "down"/"up"."""

    def __init__(self, ids, altitude, burn, crossing, propellant, if_short):
        self.ids, self.altitude, self.burn = np.asarray(ids, dtype=np.int64), float(altitude), burn
        self.crossing, self.propellant, self.if_short = crossing, propellant, if_short
        self.armed = np.ones(self.ids.size, dtype=bool)


def altitudes(sim, ids):
    """Geodetic altitudes [m] over WGS84 of objects ``ids`` at ``sim.t``."""
    r = sim.population.numpy("obj_r")[ids]
    if sim.frame == "ECI":
        r = ecf_from_eci(sim.earth, sim.t, r)[0]
    return ecf_to_geodetic(r)[..., 2]


def snapshot(sim, triggers):
    """The armed objects' rows and altitudes at the span's start (None when none is armed)."""
    ids = np.unique(np.concatenate([t.ids[t.armed] for t in triggers] or [np.zeros(0, dtype=np.int64)]))
    if not ids.size:
        return None
    rows = {f: sim.population.numpy(f)[ids] for f in SNAPSHOT_FIELDS}
    return {"t": sim.t, "ids": ids, "rows": rows, "h": dict(zip(ids.tolist(), altitudes(sim, ids)))}


def _restore(sim, snap, i):
    k = int(np.searchsorted(snap["ids"], i))
    for f, values in snap["rows"].items():
        sim.population.update_rows(f, [i], values[k:k + 1])


def _altitude_after(sim, integ, snap, i, t):
    """Altitude [m] of object i at t, integrated alone from the snapshot (it stays at t)."""
    _restore(sim, snap, i)
    if t > snap["t"]:
        sim.advance_subset(integ, [i], snap["t"], t)
    t_now, sim.t = sim.t, t
    try:
        return float(altitudes(sim, [i])[0])
    finally:
        sim.t = t_now


def fire(sim, integ, triggers, snap):
    """After a span from ``snap["t"]`` to ``sim.t``: start the burn of every armed object that crossed."""
    if snap is None:
        return
    t_a, t_b = snap["t"], sim.t
    h_now = dict(zip(snap["ids"].tolist(), altitudes(sim, snap["ids"])))
    active = sim.population.numpy("obj_active")
    for trig in triggers:
        for k in np.nonzero(trig.armed)[0]:
            i = int(trig.ids[k])
            if i not in h_now or not active[i]:
                continue
            above_a, above_b = snap["h"][i] > trig.altitude, h_now[i] > trig.altitude
            if above_a == above_b or above_a != (trig.crossing == "down"):
                continue
            lo, hi = t_a, t_b  # the object's side of the level at lo is its start's; at hi the other
            while hi - lo > TIME_TOLERANCE:
                mid = 0.5 * (lo + hi)
                if (_altitude_after(sim, integ, snap, i, mid) > trig.altitude) == above_a:
                    lo = mid
                else:
                    hi = mid
            _altitude_after(sim, integ, snap, i, hi)  # the state just past the crossing
            trig.armed[k] = False
            if trig.propellant is not None and sim.population.numpy("obj_dry_mass")[i] <= 0.0:
                sim.set_propellant([i], trig.propellant)
            had = sim.population.numpy("obj_burn_count")[i]
            sim.burns.add(sim, [i], trig.burn, start=hi, if_short=trig.if_short, now=hi)
            if had == 0:
                sim.population.update_rows("obj_burn_sync_t", [i], [hi])
            sim.burns.write_population(sim.population)
            if t_b > hi:
                sim.advance_subset(integ, [i], hi, t_b)
            sim.check_integration(hi, None, ids=[i])
