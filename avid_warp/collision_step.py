"""Propagation with collisions: dense output -> swept broad phase -> shape contact -> response.

Each stretch of at most ``max_samples`` collision intervals is propagated with dense output and
screened. If a bounding-sphere impact is found, the whole population is restored to the stretch's
start and propagated to that time only; the pair's real shapes are then advanced to contact
(conservative advancement) and the collision is applied there, either as a single-point impulse
or, in cascade mode above the catastrophic threshold, as a NASA-model break-up. Propagation then
resumes from the collision time, so every later collision sees the changed trajectories.
"""

from dataclasses import dataclass, replace
import math

import numpy as np

from .validation import positive


@dataclass(frozen=True)
class Cascade:
    """Collisions whose specific energy (1/2 m_p v^2 / m_t) reaches ``specific_energy`` [J/kg] (NASA
    model: 40 J/g) become break-ups with fragments down to ``lc_min`` [m]; others are impulses.

    no_collide_s:   fragments of one break-up ignore each other for this long [s].
    sphere_contact: take the bounding spheres plus the collision margin as the colliding surfaces
                    (for studies with enlarged radii, where the real shapes would never touch).
    """

    lc_min: float = 0.1
    specific_energy: float = 40e3
    no_collide_s: float = 10.0
    sphere_contact: bool = False

    def __post_init__(self):
        positive(self.lc_min, "Cascade.lc_min")
        positive(self.specific_energy, "Cascade.specific_energy")
        positive(self.no_collide_s, "Cascade.no_collide_s", allow_zero=True)


class CollisionStepper:
    """Owns the screeners, the collision log and the conjunction records of one simulation."""

    def __init__(self, sim, config, *, energy_loss=None, cascade=None, max_samples=16):
        from .collisions import CollisionConfig, CollisionLog
        from .contact import EnergyLoss

        if not isinstance(config, CollisionConfig):
            raise TypeError(f"collisions must be an avid_warp.collisions.CollisionConfig, got {type(config).__name__}")
        if energy_loss is not None and not isinstance(energy_loss, EnergyLoss):
            raise TypeError(f"energy_loss must be an avid_warp.contact.EnergyLoss, got {type(energy_loss).__name__}")
        if cascade is not None and not isinstance(cascade, Cascade):
            raise TypeError(f"cascade must be an avid_warp.collision_step.Cascade, got {type(cascade).__name__}")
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

    @property
    def count(self):
        return len(self.log)

    def _screener(self, spacing):
        from .collisions import Screener

        key = round(spacing, 9)
        if key not in self._screeners:
            self._screeners[key] = Screener(replace(self.config, interval=spacing), device=self.sim.device)
        return self._screeners[key]

    # -- the propagation loop ------------------------------------------------------------------------
    def advance(self, integ, t_a, t_b):
        """Propagate from t_a to t_b [s] (forward) with collisions; returns accepted steps per object."""
        from .integrators import DOP853

        if not isinstance(integ, DOP853) or t_b < t_a:
            raise ValueError("collisions need the adaptive integrator ('dop853') and forward time")
        sim = self.sim
        steps = np.zeros(sim.population.obj_count, dtype=np.int64)
        t = t_a
        while t < t_b:
            m = max(1, min(self.max_samples, math.ceil((t_b - t) / self.config.interval - 1e-9)))
            c_b = t_b if m == math.ceil((t_b - t) / self.config.interval - 1e-9) else t + m * self.config.interval
            spacing = (c_b - t) / m
            saved = self._save()
            dense = self._dense_arrays(m)
            steps = _add(steps, self._propagate(integ, t, c_b, (spacing, *dense)))
            records = self._screener(spacing).screen(t + spacing * np.arange(m + 1), *dense, sim.population.obj_radius,
                                                     sim.population.obj_active, sim.population.obj_count)
            if self.config.mode == "conjunction":
                self.conjunctions.append(records)
                t = c_b
                continue
            # a pair already overlapping when the stretch starts (fragments born inside another object's
            # sphere, or bodies given overlapping) is in contact, not colliding: only a downward crossing
            # of the contact distance inside the stretch is an impact
            impacts = self._relevant(records[records["impact"] & ~records["start_overlap"]])
            if impacts.size == 0:
                t = c_b
                continue
            first = impacts[0]
            self._restore(saved)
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

    def _save(self):
        pop = self.sim.population
        return {f: self.sim.wp.clone(getattr(pop, f)) for f in ("obj_r", "obj_v", "obj_q", "obj_w", "obj_h")}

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
        until = pop.numpy("obj_nocollide_until")
        a, b = impacts["id_a"], impacts["id_b"]
        siblings = (group[a] >= 0) & (group[a] == group[b]) & (impacts["time"] < np.maximum(until[a], until[b]))
        ignored = np.array([impacts["time"][k] < self._ignored.get((int(a[k]), int(b[k])), -np.inf)
                            for k in range(impacts.size)], dtype=bool)
        return impacts[~siblings & ~ignored]

    # -- one collision -------------------------------------------------------------------------------
    def _collide(self, integ, a, b, t_c, rel_speed):
        """Bounding spheres of a and b touch at t_c: find the shapes' contact and apply it; returns the time
        propagation resumes from."""
        from .contact import Motion, narrow_phase, time_of_impact
        from .events import body_of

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
        radius = pop.numpy("obj_radius")[[a, b]]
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
                      w=pop.obj_w.numpy()[i].copy(), a=-mu * r / np.linalg.norm(r) ** 3)

    def _catastrophic(self, a, b):
        pop = self.sim.population
        mass = pop.numpy("obj_mass")[[a, b]]
        dv = np.linalg.norm(pop.obj_v.numpy()[a] - pop.obj_v.numpy()[b])
        return 0.5 * mass.min() * dv * dv / mass.max() >= self.cascade.specific_energy

    def _impulse(self, a, b, t, point, normal):
        from .contact import resolve_collisions

        pop = self.sim.population
        ids = [a, b]
        cols = {f: pop.numpy(f)[ids] for f in ("obj_mass", "obj_inertia", "obj_r", "obj_v", "obj_q", "obj_w")}
        v_new, w_new, res = resolve_collisions(cols["obj_mass"], cols["obj_inertia"], cols["obj_r"], cols["obj_v"],
                                               cols["obj_q"], cols["obj_w"], id_a=[0], id_b=[1], point=point[None],
                                               normal=normal[None], time=[t], energy_loss=self.energy_loss)
        pop.update_rows("obj_v", ids, v_new)
        pop.update_rows("obj_w", ids, w_new)
        self._log(t, a, b, point, normal, float(np.dot(res.impulse[0], normal)), float(-res.vn_before[0]),
                  float(res.energy_lost[0]))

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
        m, inertia = pop.numpy("obj_mass")[ids], pop.numpy("obj_inertia")[ids]
        v, w = pop.numpy("obj_v")[ids], pop.numpy("obj_w")[ids]
        return float(0.5 * (m @ np.sum(v * v, 1)) + 0.5 * np.sum(inertia * w * w))

    def _log(self, t, a, b, point, normal, impulse, rel_speed, energy_lost):
        self.log.append(t, a, b, point, normal, impulse, rel_speed, energy_lost)
        for sink in self.sim._sinks:
            if hasattr(sink, "log_collisions"):
                sink.log_collisions({"time": [t], "id_a": [a], "id_b": [b], "point": [point], "normal": [normal],
                                     "impulse": [impulse], "rel_speed": [rel_speed], "energy_lost": [energy_lost]})


def _add(steps, new):
    """Add per-object step counts, growing ``steps`` when objects were spawned."""
    if np.isscalar(new):
        return steps
    if new.size > steps.size:
        steps = np.concatenate([steps, np.zeros(new.size - steps.size, dtype=np.int64)])
    return steps + new[: steps.size] if new.size == steps.size else steps + np.pad(new, (0, steps.size - new.size))
