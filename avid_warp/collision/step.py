"""Propagation with collisions: dense output -> swept broad phase -> shape contact -> response.

Each stretch of at most ``max_samples`` collision intervals is propagated with dense output and
screened. If a bounding-sphere impact is found, the whole population is restored to the stretch's
start and propagated to that time only; the pair's real shapes are then advanced to contact
(conservative advancement) and the collision is applied there, either as a single-point impulse
or, in cascade mode above the catastrophic threshold, as a NASA-model break-up. Propagation then
resumes from the collision time, so every later collision sees the changed trajectories.

A pair already inside its contact distance (radii plus margin) and approaching when a stretch starts
is not an impact of the bounding spheres: if the shapes touch there it is a contact (an impulse if
they approach at the contact point, else the pair is left to separate), otherwise the shapes are
advanced to their first contact as for an impact. ``check_overlaps`` finds shapes that overlap at
one instant (the start of a run, after a spawn) and applies ``CollisionConfig.overlap``.
"""

from dataclasses import dataclass, replace
import math
import warnings

import numpy as np

from ..bodies import kinetic_energy
from ..dynamics.integrators import DOP853
from ..events import body_of
from ..events.breakup import CATASTROPHIC_SPECIFIC_ENERGY, is_catastrophic
from ..validation import positive
from .contact import EnergyLoss, Motion, narrow_phase, resolve_collisions, time_of_impact, TOI_REL_TOL
from .screen import (CollisionConfig, CollisionLog, OVERLAP_NAMED_PAIRS, OverlapError, OverlapReport,
    OverlapWarning, Screener, sphere_overlaps)


@dataclass(frozen=True)
class Cascade:
    """Collisions whose specific energy (1/2 m_p v^2 / m_t) reaches ``specific_energy`` [J/kg] (NASA
    model: 40 J/g, ``breakup.CATASTROPHIC_SPECIFIC_ENERGY``; the test is ``breakup.is_catastrophic``)
    become break-ups with fragments down to ``lc_min`` [m]; others are impulses.

    no_collide_s:   fragments of one break-up ignore each other for this long [s].
    sphere_contact: take the bounding spheres plus the collision margin as the colliding surfaces
                    (for studies with enlarged radii, where the real shapes would never touch).
    """

    lc_min: float = 0.1
    specific_energy: float = CATASTROPHIC_SPECIFIC_ENERGY
    no_collide_s: float = 10.0
    sphere_contact: bool = False

    def __post_init__(self):
        positive(self.lc_min, "Cascade.lc_min")
        positive(self.specific_energy, "Cascade.specific_energy")
        positive(self.no_collide_s, "Cascade.no_collide_s", allow_zero=True)


class CollisionStepper:
    """Owns the screeners, the collision log and the conjunction records of one simulation."""

    def __init__(self, sim, config, *, energy_loss=None, cascade=None, max_samples=16):
        if not isinstance(config, CollisionConfig):
            raise TypeError(f"collisions must be an avid_warp.collision.screen.CollisionConfig, got {type(config).__name__}")
        if energy_loss is not None and not isinstance(energy_loss, EnergyLoss):
            raise TypeError(f"energy_loss must be an avid_warp.collision.contact.EnergyLoss, got {type(energy_loss).__name__}")
        if cascade is not None and not isinstance(cascade, Cascade):
            raise TypeError(f"cascade must be an avid_warp.collision.step.Cascade, got {type(cascade).__name__}")
        self.sim = sim
        self.config = config
        self.energy_loss = energy_loss
        self.cascade = cascade
        self.max_samples = int(max_samples)
        self.log = CollisionLog()
        self.conjunctions = []
        self._screeners = {}
        self._dense = None  # dense-output buffers, reused while their shape fits
        self._ignored = {}  # (a, b) -> time until which a bounding-sphere-only "impact" is ignored
        self._contacts_at = {}  # (a, b) -> (time, contact impulses given to the pair at that time)
        self._held = []  # collision-log rows of a start-of-run check, sent to the sinks by advance()
        self.overlaps = []  # OverlapReport of every check that found overlapping pairs

    @property
    def count(self):
        return len(self.log)

    def _screener(self, collision_interval):
        key = round(collision_interval, 9)
        if key not in self._screeners:
            self._screeners[key] = Screener(replace(self.config, interval=collision_interval), device=self.sim.device)
        return self._screeners[key]

    # -- the propagation loop ------------------------------------------------------------------------
    def advance(self, integ, t_a, t_b):
        """Propagate from t_a to t_b [s] (forward) with collisions; returns accepted steps per object."""
        if not isinstance(integ, DOP853) or t_b < t_a:
            raise ValueError("collisions need the adaptive integrator ('dop853') and forward time")
        self._send_held()
        sim = self.sim
        steps = np.zeros(sim.population.obj_count, dtype=np.int64)
        t = t_a
        while t < t_b:
            m = max(1, min(self.max_samples, math.ceil((t_b - t) / self.config.interval - 1e-9)))
            c_b = t_b if m == math.ceil((t_b - t) / self.config.interval - 1e-9) else t + m * self.config.interval
            collision_interval = (c_b - t) / m
            saved = self._save()
            dense = self._dense_arrays(m)
            steps = _add(steps, self._propagate(integ, t, c_b, (collision_interval, *dense)))
            records = self._screener(collision_interval).screen(
                t + collision_interval * np.arange(m + 1), *dense, sim.population.obj_bounding_radius,
                sim.population.obj_active, sim.population.obj_count)
            if self.config.mode == "conjunction":
                self.conjunctions.append(records)
                t = c_b
                sim._tell_progress(t < t_b)  # the progress line moves stretch by stretch
                continue
            impacts = self._relevant(records[records["impact"]])
            if impacts.size == 0:
                t = c_b
                sim._tell_progress(t < t_b)
                continue
            self._restore(saved)
            # a pair inside its contact distance and approaching at the stretch start (bodies given or
            # spawned close, a contact just resolved): a contact where the shapes touch, else their
            # first contact is looked for as for any impact (it used to be skipped: a pass-through)
            start = impacts[impacts["start_overlap"]]
            if start.size and self._start_contacts(start, t):
                continue
            first = impacts[0]
            t_c = float(first["time"])
            steps = _add(steps, self._propagate(integ, t, t_c, None))
            t = self._collide(integ, int(first["id_a"]), int(first["id_b"]), t_c, float(first["rel_speed"]))
        sim.t = t_b
        return steps

    def _propagate(self, integ, t_from, t_to, dense):
        sim = self.sim
        if t_to > t_from:
            sim._advance(integ, t_from, t_to, sim._state_arrays(), sim.population.obj_h, dense=dense)
            sim._check_status(t_from, None)
        sim.t = t_to
        return sim.population.numpy("obj_steps_accepted") if t_to > t_from else 0

    def _dense_arrays(self, m):
        """Dense-output buffers (obj_capacity, m + 1), kept for the next stretch of the same shape."""
        wp = self.sim.wp
        shape = (self.sim.population.obj_capacity, m + 1)
        if self._dense is None or self._dense[0].shape != shape:
            self._dense = [wp.empty(shape, dtype=wp.vec3d, device=self.sim.device) for _ in range(3)]
        return self._dense

    def memory_bytes(self, capacity):
        """Bytes the stepper allocates for ``capacity`` object slots: the dense-output buffers (r, v, a at
        up to ``max_samples`` + 1 nodes, vec3d) and the saved state of a stretch (r, v, q, omega, h); the
        screener's candidate buffers come on top (they grow with the pairs found)."""
        dense = 3 * capacity * (self.max_samples + 1) * 24
        saved = capacity * (24 + 24 + 32 + 24 + 8)
        return dense + saved

    def _save(self):
        pop = self.sim.population
        return {f: self.sim.wp.clone(getattr(pop, f)) for f in ("obj_r", "obj_v", "obj_q", "obj_omega", "obj_h")}

    def _restore(self, saved):
        pop = self.sim.population
        for field, arr in saved.items():
            self.sim.wp.copy(getattr(pop, field), arr)

    def _relevant(self, impacts):
        """Drop pairs of one birth group inside their no-collide window and pairs found not to touch."""
        if impacts.size == 0:
            return impacts
        pop = self.sim.population
        group = pop.numpy("obj_group")
        until = pop.numpy("obj_no_collide_until")
        a, b = impacts["id_a"], impacts["id_b"]
        siblings = (group[a] >= 0) & (group[a] == group[b]) & (impacts["time"] < np.maximum(until[a], until[b]))
        ignored = np.array([impacts["time"][k] < self._ignored.get((int(a[k]), int(b[k])), -np.inf)
                            for k in range(impacts.size)], dtype=bool)
        return impacts[~siblings & ~ignored]

    # -- one collision -------------------------------------------------------------------------------
    def _collide(self, integ, a, b, t_c, rel_speed):
        """Bounding spheres of a and b touch at t_c: find the shapes' contact and apply it; returns the time
        propagation resumes from."""
        sim = self.sim
        pop = sim.population
        if self.cascade is not None and self.cascade.sphere_contact:
            return self._sphere_collision(a, b, t_c)
        body_a, body_b = body_of(sim, a), body_of(sim, b)
        reach = body_a.bounding_radius + body_b.bounding_radius + self.config.margin
        window = 2.0 * reach / max(rel_speed, 1e-9)
        motions = [self._motion(i, Motion) for i in (a, b)]
        toi = time_of_impact(body_a.shape, motions[0], body_b.shape, motions[1], t_c, t_c + window)
        if toi.status != "hit":
            self._ignored[(a, b)] = t_c + window
            return t_c
        t_hit = toi.time
        self._propagate(integ, t_c, t_hit, None)
        r = pop.numpy("obj_r")[[a, b]]
        q = pop.numpy("obj_q")[[a, b]]
        dist, normal, point = narrow_phase([body_a.shape, body_b.shape], r, q, [0], [1])
        if self.cascade is not None and self._catastrophic(a, b):
            self._breakup(a, b, t_hit, point[0], normal[0])
        else:
            self._impulse(a, b, t_hit, point[0], normal[0])
        return t_hit

    def _sphere_collision(self, a, b, t):
        """Bounding spheres (plus margin) are the surfaces: normal along the line of centres."""
        pop = self.sim.population
        r = pop.numpy("obj_r")[[a, b]]
        radius = pop.numpy("obj_bounding_radius")[[a, b]]
        gap = r[1] - r[0]
        normal = gap / np.linalg.norm(gap)
        point = r[0] + normal * (radius[0] + 0.5 * self.config.margin)
        if self._catastrophic(a, b):
            self._breakup(a, b, t, point, normal)
        else:
            self._impulse(a, b, t, point, normal)
        return t

    def _motion(self, i, Motion):
        pop = self.sim.population
        r = pop.obj_r.numpy()[i]
        mu = self.sim.gravity.mu
        return Motion(r=r.copy(), v=pop.obj_v.numpy()[i].copy(), q=pop.obj_q.numpy()[i].copy(),
                      omega=pop.obj_omega.numpy()[i].copy(), a=-mu * r / np.linalg.norm(r) ** 3)

    def _catastrophic(self, a, b):
        pop = self.sim.population
        mass = pop.numpy("obj_mass")[[a, b]]
        dv = np.linalg.norm(pop.obj_v.numpy()[a] - pop.obj_v.numpy()[b])
        return is_catastrophic(mass[0], mass[1], dv, self.cascade.specific_energy)

    def _impulse(self, a, b, t, point, normal):
        if not self._contact_impulses(np.array([a]), np.array([b]), t, point[None], normal[None])[0]:
            self._ignore(a, b, t)  # touching but separating at the contact point: no collision

    def _contact_impulses(self, a, b, t, point, normal, to_sinks=True):
        """Impulses of the contacts (a[k], b[k]) at time t [s] (points [m], unit normals a -> b), applied in
        (a, b) order; pairs separating at their contact point get none. Returns (K,) bool: applied."""
        pop = self.sim.population
        ids, local = np.unique(np.concatenate([a, b]), return_inverse=True)
        la, lb = local[: a.size], local[a.size:]
        cols = {f: pop.numpy(f)[ids] for f in ("obj_mass", "obj_inertia", "obj_r", "obj_v", "obj_q", "obj_omega")}
        v_new, w_new, res = resolve_collisions(cols["obj_mass"], cols["obj_inertia"], cols["obj_r"], cols["obj_v"],
                                               cols["obj_q"], cols["obj_omega"], id_a=la, id_b=lb, point=point,
                                               normal=normal, time=np.full(a.size, t), energy_loss=self.energy_loss)
        applied = np.zeros(a.size, dtype=bool)
        for row, k in enumerate(res.order):
            if not res.vn_before[row] < 0.0:
                continue
            applied[k] = True
            self._log(t, int(a[k]), int(b[k]), point[k], normal[k], float(np.dot(res.impulse[row], normal[k])),
                      float(-res.vn_before[row]), float(res.energy_lost[row]), to_sinks=to_sinks)
        if applied.any():
            pop.update_rows("obj_v", ids, v_new)
            pop.update_rows("obj_omega", ids, w_new)
        return applied

    def _ignore(self, a, b, t):
        """Leave the pair (a, b) alone for the time its bounding spheres take to pass through each other."""
        pop = self.sim.population
        reach = float(pop.obj_bounding_radius.numpy()[a] + pop.obj_bounding_radius.numpy()[b]) + self.config.margin
        rel = float(np.linalg.norm(pop.obj_v.numpy()[a] - pop.obj_v.numpy()[b]))
        self._ignored[(a, b)] = t + 2.0 * reach / max(rel, 1e-9)

    # -- contacts at one instant -----------------------------------------------------------------------
    def _pair_contacts(self, a, b):
        """Signed distance [m] (K,), unit normal a -> b (K, 3) and contact point [m] (K, 3) of the pairs now:
        the shapes' narrow phase (a mesh as its bounding box, as in ``_collide``), or in
        ``Cascade.sphere_contact`` mode the bounding spheres plus the margin."""
        pop = self.sim.population
        wp = self.sim.wp
        if a.size == 0:
            return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        if self.cascade is not None and self.cascade.sphere_contact:
            r, radius = pop.numpy("obj_r"), pop.numpy("obj_bounding_radius")
            gap = r[b] - r[a]
            centre = np.linalg.norm(gap, axis=1)
            normal = gap / np.where(centre > 0.0, centre, 1.0)[:, None]
            normal[centre == 0.0] = (1.0, 0.0, 0.0)  # concentric: any direction
            dist = centre - (radius[a] + radius[b] + self.config.margin)
            return dist, normal, r[a] + normal * (radius[a] + 0.5 * self.config.margin)[:, None]
        from ..kernels import contact as kc  # lazy: Warp kernels (0.3-0.5 s)

        dev = self.sim.device
        no_points = wp.zeros(pop.obj_capacity, dtype=wp.int32, device=dev)
        n = a.size
        out = [wp.full(n, np.nan, dtype=wp.float64, device=dev)] + [
            wp.full(n, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=dev) for _ in range(2)]
        wp.launch(kc.narrow_phase_kernel, dim=n, device=dev, inputs=[
            pop.obj_shape_id, pop.obj_shape_params, no_points, no_points, wp.zeros(1, dtype=wp.vec3d, device=dev),
            pop.obj_r, pop.obj_q, wp.array(a.astype(np.int32), dtype=wp.int32, device=dev),
            wp.array(b.astype(np.int32), dtype=wp.int32, device=dev), *out])
        return tuple(x.numpy() for x in out)

    def _start_contacts(self, start, t):
        """Contacts at the stretch start t [s] of the records ``start`` (inside their contact distance and
        approaching): pairs whose shapes touch get their contact (a break-up in cascade mode above the
        threshold, else impulses; separating ones are left alone); True if any pair touched."""
        pop = self.sim.population
        a, b = start["id_a"].astype(np.int64), start["id_b"].astype(np.int64)
        dist, normal, point = self._pair_contacts(a, b)
        radius = pop.numpy("obj_bounding_radius")
        touch = np.flatnonzero(dist <= TOI_REL_TOL * (radius[a] + radius[b]))
        if touch.size == 0:
            return False
        if self.cascade is not None:
            for k in touch:
                if self._catastrophic(int(a[k]), int(b[k])):
                    self._breakup(int(a[k]), int(b[k]), t, point[k], normal[k])
                    return True
        # a pair given a few impulses at this very time and still approaching: leave it (no endless loop)
        for k in touch:
            key = (int(a[k]), int(b[k]))
            when, times = self._contacts_at.get(key, (None, 0))
            self._contacts_at[key] = (t, times + 1 if when == t else 1)
        fresh = np.array([self._contacts_at[(int(a[k]), int(b[k]))][1] <= 8 for k in touch], dtype=bool)
        applied = np.zeros(touch.size, dtype=bool)
        if fresh.any():
            sel = touch[fresh]
            applied[fresh] = self._contact_impulses(a[sel], b[sel], t, point[sel], normal[sel])
        for k in touch[~applied]:
            self._ignore(int(a[k]), int(b[k]), t)
        return True

    def check_overlaps(self, ids=None, *, where=None, apply=True):
        """Pairs of objects whose shapes overlap now (``sim.t``), involving ``ids`` (None: all objects);
        birth-group siblings inside their no-collide window are exempt. Returns an ``OverlapReport``.

        With ``apply`` (and in "collide" mode) ``config.overlap`` is applied: "reject" raises an
        ``OverlapError`` (a ValueError) naming the first pairs and the count; "contact" warns
        (``OverlapWarning``) and gives every pair approaching at its contact point an impulse, logged as
        a collision at this time. where: when they were found, for the message (default "at the start
        of the run" without ids, else "after a spawn"). Broad phase: ``collisions.sphere_overlaps``
        (near-linear); narrow phase: the shapes' signed distance (< -1e-9 x the sum of radii counts).
        """
        sim = self.sim
        pop = sim.population
        t = float(sim.t)
        sphere = self.cascade is not None and self.cascade.sphere_contact
        if ids is not None:
            ids = np.unique(np.asarray(ids, dtype=np.int64).ravel())
            if ids.size and (ids.min() < 0 or ids.max() >= pop.obj_count):
                raise ValueError(f"ids must be object indices in [0, {pop.obj_count}), got {ids.min()}..{ids.max()}")
        a, b = sphere_overlaps(pop, t, margin=self.config.margin if sphere else 0.0, ids=ids)
        dist, normal, point = self._pair_contacts(a, b)
        radius = pop.numpy("obj_bounding_radius")
        keep = dist < -1e-9 * (radius[a] + radius[b]) if a.size else np.zeros(0, dtype=bool)
        a, b, dist, normal, point = a[keep], b[keep], dist[keep], normal[keep], point[keep]
        names = tuple((pop.name(int(i)), pop.name(int(j))) for i, j in zip(a[:OVERLAP_NAMED_PAIRS],
                                                                            b[:OVERLAP_NAMED_PAIRS]))
        where = where or ("at the start of the run" if ids is None else "after a spawn")
        impulse = np.zeros(a.size, dtype=bool)
        report = OverlapReport(t, a, b, dist, normal, point, names, where, self.config.overlap, impulse)
        if a.size == 0 or not apply or self.config.mode == "conjunction":
            return report
        self.overlaps.append(report)
        if self.config.overlap == "reject":
            raise OverlapError(report.message(), report)
        impulse[:] = self._contact_impulses(a, b, t, point, normal, to_sinks=ids is not None)
        warnings.warn(report.message(), OverlapWarning, stacklevel=2)
        return report

    def _breakup(self, a, b, t, point, normal):
        """Replace the pair by NASA-model fragments; the log's energy_lost is the kinetic energy (orbital +
        spin) of the pair minus that of the fragments [J]."""
        pop = self.sim.population
        rel = float(np.linalg.norm(pop.obj_v.numpy()[a] - pop.obj_v.numpy()[b]))
        before = self._kinetic([a, b])
        outcome = self.sim.events.detected(self.sim, t, "collision_breakup", [a, b], lc_min=self.cascade.lc_min,
                                           no_collide_s=self.cascade.no_collide_s)
        after = self._kinetic(list(outcome.spawned))
        self._log(t, a, b, point, normal, 0.0, rel, before - after)

    def _kinetic(self, ids):
        pop = self.sim.population
        return kinetic_energy(pop.numpy("obj_mass")[ids], pop.numpy("obj_inertia")[ids], pop.numpy("obj_v")[ids],
                              pop.numpy("obj_omega")[ids])

    def _log(self, t, a, b, point, normal, impulse, rel_speed, energy_lost, to_sinks=True):
        """Append a collision to the log and to the sinks (``to_sinks=False``: held until the next
        ``advance``, for a check made before the run's sinks are open)."""
        self.log.append(t, a, b, point, normal, impulse, rel_speed, energy_lost)
        row = {"time": [t], "id_a": [a], "id_b": [b], "point": [point], "normal": [normal], "impulse": [impulse],
               "rel_speed": [rel_speed], "energy_lost": [energy_lost]}
        if not to_sinks:
            self._held.append(row)
            return
        self._send(row)

    def _send(self, row):
        for sink in self.sim._sinks:
            if hasattr(sink, "log_collisions"):
                sink.log_collisions(row)

    def _send_held(self):
        held, self._held = self._held, []
        for row in held:
            self._send(row)


def _add(steps, new):
    """Add per-object step counts, growing ``steps`` when objects were spawned."""
    if np.isscalar(new):
        return steps
    if new.size > steps.size:
        steps = np.concatenate([steps, np.zeros(new.size - steps.size, dtype=np.int64)])
    return steps + new[: steps.size] if new.size == steps.size else steps + np.pad(new, (0, steps.size - new.size))
