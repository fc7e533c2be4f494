"""The checks ``Simulation.run`` makes before any sink opens (so that a refused run leaves no file):
integrator settings, the RK4 turn limit, events, collision memory and initial overlaps; the Sun/Moon ephemeris
table is built here too (an astropy source may fail: before any file exists)."""

import datetime as _dt

import numpy as np

from . import population as population_arrays
from .environment.atmosphere import ExponentialAtmosphere, MsisAtmosphere
from .population import gib_text

RK4_MAX_TURN = 1.0
"""Largest rotation [rad] of a body in one fixed RK4 step that ``run`` accepts. Past ~2.8 rad a step
RK4 is unstable for the rotation (a 3.2 rad/step tumble collapsed to a pure spin, finite and wrong);
below the limit the accuracy is the user's choice of dt, as for any fixed step."""


class RunChecks:
    """The pre-run checks of ``Simulation`` (a mixin)."""

    def _checked_epoch(self, epoch):
        """The epoch of t = 0: for an IERS Earth its own epoch when ``epoch`` is None; ValueError when both
        are given and name different instants (``IersEarth(epoch)`` and ``Simulation(epoch=)`` are one t = 0)."""
        if self.earth.kind == "simple":
            return epoch
        if epoch is None:
            return self.earth.epoch
        if abs((_as_utc(epoch) - _as_utc(self.earth.epoch)).total_seconds()) > 1e-6:
            raise ValueError(f"epoch {epoch!r} must be the IERS earth's epoch {self.earth.epoch!r} "
                             "(IersEarth(epoch) and Simulation(epoch=) name the same t = 0)")
        return epoch

    def _checked_atmosphere(self, atmosphere):
        """``atmosphere`` (None or a model of avid_warp.environment), refused if its Earth is not ours."""
        if atmosphere is None:
            return None
        if not isinstance(atmosphere, (ExponentialAtmosphere, MsisAtmosphere)):
            raise TypeError("atmosphere must be None, an avid_warp.environment.ExponentialAtmosphere or "
                            f"MsisAtmosphere, got {type(atmosphere).__name__}")
        if isinstance(atmosphere, MsisAtmosphere):
            mine, its = self.earth, atmosphere.earth
            if abs(mine.omega - its.omega) > 1e-15 or abs(mine.theta_epoch - its.theta_epoch) > 1e-12:
                raise ValueError(f"atmosphere.earth (omega {its.omega!r} rad/s, theta_epoch {its.theta_epoch!r} rad) "
                                 f"must be the simulation's earth (omega {mine.omega!r}, theta_epoch "
                                 f"{mine.theta_epoch!r}): build MsisAtmosphere(..., earth=sim_earth) and pass "
                                 "Simulation(earth=sim_earth)")
        return atmosphere

    def _check_rk4_turn(self, dt):
        """ValueError when a fixed RK4 step turns a body by more than RK4_MAX_TURN (see there): the result
        would be finite but wrong, with nothing to tell the user."""
        pop = self.population
        if not self.attitude or pop.obj_count == 0:
            return
        rate = np.linalg.norm(pop.numpy("obj_omega"), axis=1) * (pop.numpy("obj_active") != 0)
        worst = int(np.argmax(rate))
        if rate[worst] * dt > RK4_MAX_TURN:
            raise ValueError(f"RK4 dt = {dt:g} s turns {pop.name(worst)!r} ({rate[worst]:.3g} rad/s) by "
                             f"{rate[worst] * dt:.3g} rad per step; a stable step needs <= {RK4_MAX_TURN} rad: use dt <= "
                             f"{RK4_MAX_TURN / rate[worst]:.3g} s, or 'dop853' (its rotation is exact)")

    def _check_collision_memory(self):
        """ValueError, with the numbers, when the collision stepper's buffers will not fit (checked
        before they are allocated, so before any output exists)."""
        need = self.collider.memory_bytes(self.population.obj_capacity)
        free_dev, free_host = population_arrays.available_memory(self.device)  # one seam for the memory query
        free = free_dev if self.device.is_cuda else free_host
        if free is not None and need > free:
            where = f"device memory on {self.device}" if self.device.is_cuda else "host memory"
            raise ValueError(f"collisions: the screening buffers of {self.population.obj_capacity} object slots need "
                             f"{gib_text(need)} of {where}; {gib_text(free)} is available (fewer objects, or a GPU "
                             f"with more memory)")

    def _check_before_run(self, duration):
        """Checks of the events and the initial overlaps that need the whole population (before any
        sink opens, so that a refusal leaves no file); the Sun/Moon ephemeris table is built over the run."""
        if getattr(self, "_sun_moon", None) is not None:
            self._sun_moon.cover(self.t, self.t + duration)
        self.events.validate(self, duration=duration)
        if self.collider is not None:
            self._check_collision_memory()
            if self.collider.config.mode != "conjunction":  # there it neither raises nor applies: skip its cost
                self.collider.check_overlaps()


def _as_utc(epoch):
    """A UTC-aware datetime of ``epoch`` (datetime, naive = UTC, or numpy.datetime64)."""
    if isinstance(epoch, np.datetime64):
        epoch = epoch.astype("datetime64[us]").item()
    if epoch.tzinfo is None:
        return epoch.replace(tzinfo=_dt.timezone.utc)
    return epoch.astimezone(_dt.timezone.utc)
