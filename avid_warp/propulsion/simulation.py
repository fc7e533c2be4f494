"""The propulsion half of ``Simulation`` (a mixin): the propellant model of ``add``, scheduling burns,
the masses they make and their log. The plan itself is ``avid_warp.propulsion.plan.BurnPlan``
(``self.burns``); the device side kernels/propulsion.py."""

import numpy as np

from ..dynamics.integrators import DOP853
from ..dynamics.stiff import Rosenbrock
from ..validation import as_float_array
from .triggers import AltitudeTrigger


class Propulsion:
    """Uses ``self.population``, ``self.burns``, ``self.wp``, ``self.device`` and ``self.t``."""

    @staticmethod
    def _propellant_columns(propellant, dry_inertia, model, n):
        """dry_mass, dry_inertia, inertia_per_kg columns of the propellant model (see ``add``)."""
        mass = np.broadcast_to(np.asarray(model["mass"], dtype=float), (n,))
        inertia = np.broadcast_to(np.asarray(model["inertia"], dtype=float), (n, 3))
        prop = as_float_array(propellant, "propellant")
        if prop.ndim > 1 or (prop.ndim == 1 and prop.shape[0] != n):
            raise ValueError(f"propellant must be a scalar or have shape ({n},) (one per object), got {prop.shape}")
        if prop.ndim == 0 and prop == 0.0 and dry_inertia is None and np.all(mass > 0.0):
            # no propellant on any row (most populations): the columns below are all zero
            return {"dry_mass": np.zeros(n), "dry_inertia": np.zeros((n, 3)), "inertia_per_kg": np.zeros((n, 3))}
        prop = np.broadcast_to(prop, (n,))
        bad = ~((prop >= 0.0) & (prop < mass))
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ValueError(f"propellant must be in [0, mass) kg (mass {mass[k]:g} kg), got {prop[k]!r} (row {k})")
        has = prop > 0.0
        dry = np.where(has, mass - prop, 0.0)
        if dry_inertia is None:
            dry_i = inertia * (dry / mass)[:, None]
        else:
            dry_i = np.broadcast_to(as_float_array(dry_inertia, "dry_inertia"), (n, 3))
            bad = np.any(~((dry_i >= 0.0) & (dry_i <= inertia * (1.0 + 1e-12))), axis=1) & has
            if np.any(bad):
                k = int(np.argmax(bad))
                raise ValueError(f"dry_inertia must be in [0, the body's inertia {inertia[k].tolist()}] kg m^2, got "
                                 f"{dry_i[k].tolist()} (row {k})")
        per_kg = np.where(has[:, None], (inertia - dry_i) / np.where(has, prop, 1.0)[:, None], 0.0)
        return {"dry_mass": dry, "dry_inertia": np.where(has[:, None], dry_i, 0.0), "inertia_per_kg": per_kg}

    def add_burn(self, ids, burn, *, start=None, if_short="error"):
        """Schedule ``burn`` (an ``avid_warp.propulsion.FiniteBurn`` or ``ImpulsiveBurn``) for each object of
        ``ids`` at its start time (or ``start`` [s]: one time, or one per id), from now or later: from the API between runs, or from
        an event handler (a triggered burn, at the event's time). Each object needs ``add(...,
        propellant=)``; a burn that overlaps another of the object, or that needs more propellant than the
        planned burns leave, is refused naming both (``if_short="truncate"``: cut to the propellant left).
        Returns the burn ids; ``burn_log()`` reports each burn once it ended."""
        had = self.population.numpy("obj_burn_count")
        out = self.burns.add(self, ids, burn, start=start, if_short=if_short)
        new = [int(i) for i in np.atleast_1d(np.asarray(ids)) if had[int(i)] == 0]
        if new:  # their mass is the one at the current time
            self.population.update_rows("obj_burn_sync_t", new, np.full(len(new), float(self.t)))
        self.burns.write_population(self.population)
        return out

    def _check_burn_integrator(self, integ):
        self._check_triggers(integ)
        if self.burns.active and isinstance(integ, Rosenbrock):
            raise ValueError("burns need the 'dop853' or 'rk4' integrator (they land a step on every burn "
                             "breakpoint); 'rosenbrock' does not yet")
        if self.attitude_coordinates != "quaternion" and isinstance(integ, Rosenbrock):
            raise ValueError("attitude_coordinates='euler321' needs the 'dop853' or 'rk4' integrator; 'rosenbrock' "
                             "carries the quaternion")

    def set_propellant(self, ids, propellant, *, dry_inertia=None):
        """Give objects ``ids`` (added without it, e.g. separated parts) a propellant model: ``propellant`` [kg]
        in [0, mass) of their current mass (one value or one per id), ``dry_inertia`` as in ``add``."""
        pop = self.population
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        if ids.ndim != 1 or ids.size == 0 or np.any((ids < 0) | (ids >= pop.obj_count)):
            raise ValueError(f"ids must be object indices in [0, {pop.obj_count}), got {ids.tolist()}")
        model = {"mass": pop.numpy("obj_mass")[ids], "inertia": pop.numpy("obj_inertia")[ids]}
        cols = self._propellant_columns(propellant, dry_inertia, model, ids.size)
        for name, values in cols.items():
            pop.update_rows("obj_" + name, ids, values)

    def add_burn_trigger(self, kind, burn, *, objects="event", propellant=None, if_short="error"):
        """Fly ``burn`` (without its own start time) whenever an event of ``kind`` is applied (a built-in kind
        such as "separation", a detected "collision_breakup", or a kind of your own), at the event's time:
        on the event's objects still alive (``objects="event"``) or on the objects it spawned
        (``"spawned"``: a separated stage that ignites). ``propellant`` [kg]: a propellant model given to
        targets that have none first (``set_propellant``)."""
        if objects not in ("event", "spawned"):
            raise ValueError(f"objects must be 'event' or 'spawned', got {objects!r}")
        if burn.start is not None:
            raise ValueError(f"a triggered burn takes the event's time: build it without a start time, got {burn!r}")
        if if_short not in ("error", "truncate"):
            raise ValueError(f"if_short must be 'error' or 'truncate', got {if_short!r}")

        def fire(sim, event, outcome):
            if event.kind != kind:
                return
            ids = np.asarray(outcome.spawned if objects == "spawned" else event.ids, dtype=np.int64)
            ids = ids[sim.population.numpy("obj_active")[ids] != 0] if ids.size else ids
            if not ids.size:
                return
            if propellant is not None:
                bare = ids[sim.population.numpy("obj_dry_mass")[ids] <= 0.0]
                if bare.size:
                    sim.set_propellant(bare, propellant)
            sim.add_burn(ids, burn, start=event.time, if_short=if_short)

        self.events.listen(fire)

    def add_altitude_trigger(self, ids, altitude, burn, *, crossing="down", propellant=None, if_short="error"):
        """Fly ``burn`` (without its own start time) on each object of ``ids`` when its geodetic altitude
        [m, WGS84] crosses ``altitude`` going ``crossing`` ("down" or "up"), once, at the crossing (found to
        1 microsecond: avid_warp/propulsion/triggers.py says how and what it cannot see). ``propellant``:
        as for ``add_burn_trigger``. DOP853 runs without collision screening."""
        if crossing not in ("down", "up"):
            raise ValueError(f"crossing must be 'down' or 'up', got {crossing!r}")
        if burn.start is not None:
            raise ValueError(f"a triggered burn takes the crossing's time: build it without a start time, got {burn!r}")
        h = float(as_float_array(altitude, "altitude", shape=()))
        if not -1.0e5 <= h <= 1.0e9:
            raise ValueError(f"altitude must be in [-1e5, 1e9] m, got {altitude!r}")
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        if ids.ndim != 1 or ids.size == 0 or np.any((ids < 0) | (ids >= self.population.obj_count)):
            raise ValueError(f"ids must be object indices in [0, {self.population.obj_count}), got {ids.tolist()}")
        if if_short not in ("error", "truncate"):
            raise ValueError(f"if_short must be 'error' or 'truncate', got {if_short!r}")
        self._altitude_triggers.append(AltitudeTrigger(ids, h, burn, crossing, propellant, if_short))

    def _check_triggers(self, integ):
        if getattr(self, "_altitude_triggers", None) and (self.collider is not None or type(integ) is not DOP853):
            raise ValueError("altitude triggers need the 'dop853' integrator and no collision screening")

    def masses_at(self, ids, times, *, applied=False):
        """Masses [kg] of objects ``ids`` at ``times`` [s] as their burns make them (impulses at the time
        itself included when ``applied``); the population's mass for objects without burns."""
        from ..kernels.propulsion import masses_kernel  # lazy: Warp kernels (0.3-0.5 s)

        wp = self.wp
        ids = np.asarray(ids, dtype=np.int32)
        times = np.broadcast_to(np.asarray(times, dtype=np.float64), ids.shape)
        out = wp.zeros(max(len(ids), 1), dtype=wp.float64, device=self.device)
        if len(ids):
            pr = self.burns.device_struct(self.device, self.population)
            wp.launch(masses_kernel, dim=len(ids), device=self.device,
                      inputs=[pr, self.population.obj_mass, wp.array(ids, dtype=wp.int32, device=self.device),
                              wp.array(np.ascontiguousarray(times), dtype=wp.float64, device=self.device),
                              wp.array(np.full(len(ids), int(bool(applied)), dtype=np.int32), dtype=wp.int32,
                                       device=self.device), out])
        return out.numpy()[: len(ids)]

    def burn_log(self):
        """Burns that ended (or whose object was removed), as numpy arrays: see
        ``avid_warp.propulsion.plan.LOG_FIELDS`` (propellant used [kg], delta-v delivered [m/s], ...)."""
        return self.burns.log()
