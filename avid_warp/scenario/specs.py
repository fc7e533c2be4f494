"""The validated parts of a scenario (``avid_warp.scenario``): bodies, populations, integrator, collisions,
events and output.

Kept apart from ``avid_warp.scenario`` so that the section parsers (``avid_warp.scenario.sections``)
build them without importing the module that imports the parsers (no import circle). Every name is
re-exported by ``avid_warp.scenario``, their public home.

The integrator and collision specs hold the API's own configuration objects (``DOP853``/``RK4``,
``CollisionConfig``, ``EnergyLoss``, ``Cascade``), built from the TOML table by
``scenario_schema.config_from_table``: defaults, ranges and messages are the API's.
"""

from dataclasses import dataclass, field

import numpy as np

from .._deprecated import alias_attr, renamed_kwargs
from ..collision.contact import EnergyLoss
from ..collision.screen import CollisionConfig
from ..collision.step import Cascade
from ..coords import SYSTEMS

SHAPE_KEYS = {"sphere": ("radius",), "ellipsoid": ("a", "b", "c"), "cylinder": ("radius", "length"),
              "cone": ("radius", "height"), "box": ("lx", "ly", "lz"), "mesh": ("file",)}
"""Shape kind -> its keys (lengths [m] > 0; ``file`` of a mesh, relative to the scenario file)."""

OUTPUT_SYSTEMS = tuple(SYSTEMS)
"""Recorder output systems a scenario may name: every ``avid_warp.coords.SYSTEMS`` name (the ENU- and
FACE-based ones with ``[output] site`` / ``face``, as a state takes them)."""

COLLISION_INTERVAL = 10.0
"""Collision interval [s] of a scenario that names none (``CollisionConfig.interval`` has no default)."""


@dataclass(frozen=True, eq=False)
class BodySpec:
    """A named body and its initial state in the simulation frame.

    body: ``avid_warp.Body``; r [m], v [m/s] (3,); q (4,) body -> frame (x, y, z, w); omega (3,)
    [rad/s] inertial, body axes; system: the coordinate system the state was given in; suborbital: its
    orbit may meet the Earth (``Simulation.add(suborbital=True)``); cd [-] and drag_area [m^2]: its cannonball
    drag (``Simulation.add(cd=, drag_area=)``); cr [-] and srp_area [m^2]: its radiation pressure (None: the
    [srp] model's defaults); aero: its ``avid_warp.environment.Aero`` coefficient table or None
    (``Simulation.add(cr=, srp_area=, aero=)``); propellant [kg] (0: no propellant model, no burns) and
    dry_inertia [kg m^2] (3,) principal or None (``Simulation.add(propellant=, dry_inertia=)``).
    ``quaternion`` / ``omega_body`` (attributes and keywords) are the deprecated old names of ``q`` / ``omega``.
    """

    body: object
    r: np.ndarray
    v: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    system: str
    suborbital: bool = False
    cd: float = 2.2
    drag_area: float = 0.0
    cr: float = None
    srp_area: float = None
    aero: object = None
    propellant: float = 0.0
    dry_inertia: np.ndarray = None

    quaternion = alias_attr("q")
    omega_body = alias_attr("omega")


@dataclass(frozen=True, eq=False)
class PopulationSpec:
    """N objects sharing one ``Body``: r [m], v [m/s] (N, 3) in the simulation frame, q (N, 4) body ->
    frame, omega (N, 3) [rad/s] body axes; generator: "cloud", "shell" or "file"; suborbital: orbits may
    meet the Earth (``Simulation.add_many(suborbital=True)``); cd [-] and drag_area [m^2]: a number or (N,),
    the cannonball drag (``Simulation.add_many(cd=, drag_area=)``); cr [-], srp_area [m^2]: None, a number or
    (N,), the radiation pressure; aero: one ``avid_warp.environment.Aero`` for all or None
    (``Simulation.add_many(cr=, srp_area=, aero=)``); propellant [kg]: a number or (N,), dry_inertia [kg m^2]:
    None, (3,) or (N, 3) (``Simulation.add_many(propellant=, dry_inertia=)``). ``quaternion`` / ``omega_body``
    are the deprecated old names of ``q`` / ``omega``."""

    name: str
    body: object
    generator: str
    r: np.ndarray
    v: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    suborbital: bool = False
    cd: object = 2.2
    drag_area: object = 0.0
    cr: object = None
    srp_area: object = None
    aero: object = None
    propellant: object = 0.0
    dry_inertia: object = None

    quaternion = alias_attr("q")
    omega_body = alias_attr("omega")

    @property
    def count(self):
        return self.r.shape[0]


BodySpec.__init__ = renamed_kwargs(quaternion="q", omega_body="omega")(BodySpec.__init__)
PopulationSpec.__init__ = renamed_kwargs(quaternion="q", omega_body="omega")(PopulationSpec.__init__)


@dataclass(frozen=True, eq=False)
class ManoeuvreSpec:
    """One ``[[manoeuvres]]`` entry: ``key`` (its dotted key, ``manoeuvres[2]``), ``objects`` (the target's
    object indices, in the order the simulation adds them: bodies, then each population's objects),
    ``burn`` (an ``avid_warp.propulsion.FiniteBurn`` or ``ImpulsiveBurn`` with its start time) and
    ``if_short`` ("error" or "truncate"), for ``Simulation.add_burn(objects, burn, if_short=)``."""

    key: str
    objects: tuple
    burn: object
    if_short: str = "error"


@dataclass(frozen=True)
class IntegratorSpec:
    """Integrator choice: ``integrator`` is an ``avid_warp.dynamics.integrators.DOP853``/``RK4`` (built with that
    class's own defaults and checks); backprop_check [m] and the ``Simulation`` attitude options."""

    integrator: object
    backprop_check: float = None
    rotation: str = "auto"
    exact: str = "auto"
    rotation_substep: float = 0.05
    attitude_coordinates: str = "quaternion"


@dataclass(frozen=True)
class CollisionSpec:
    """Collision settings as the API's objects: ``config`` (``avid_warp.collision.screen.CollisionConfig``),
    ``energy_loss_config`` (``avid_warp.collision.contact.EnergyLoss``) and ``cascade_config``
    (``avid_warp.collision.step.Cascade``, None: no break-ups); ``enabled``: pass them to the simulation.

    The defaults are the API's, with one scenario default: ``interval`` = ``COLLISION_INTERVAL`` (10 s).
    Behaviour change (issue 12): the screening margin of a scenario is now ``CollisionConfig``'s
    1 m (it was 0 m), and ``conjunction_threshold`` has no default (it was 1000 m): mode
    "conjunction" needs it, as ``CollisionConfig`` does.

    The old flat attributes (interval, margin, mode, conjunction_threshold, overlap, energy_loss = the
    loss fraction, cascade = a bool, cascade_lc_min) read through to these objects.
    """

    enabled: bool = False
    config: CollisionConfig = field(default_factory=lambda: CollisionConfig(interval=COLLISION_INTERVAL))
    energy_loss_config: EnergyLoss = field(default_factory=EnergyLoss)
    cascade_config: Cascade = None

    interval = property(lambda self: self.config.interval, doc="Collision interval [s].")
    margin = property(lambda self: self.config.margin, doc="Screening margin [m].")
    mode = property(lambda self: self.config.mode, doc='"collide" or "conjunction".')
    conjunction_threshold = property(lambda self: self.config.conjunction_threshold,
                                     doc="Conjunction threshold [m] (None: not set).")
    overlap = property(lambda self: self.config.overlap, doc='"reject" or "contact".')
    energy_loss = property(lambda self: self.energy_loss_config.fraction, doc="Fixed energy-loss fraction [-].")
    cascade = property(lambda self: self.cascade_config is not None, doc="Whether collisions may break up.")
    cascade_lc_min = property(lambda self: (self.cascade_config or Cascade()).lc_min,
                              doc="Smallest fragment size of a break-up [m].")

    def as_dict(self):
        """The settings as plain values."""
        return {"interval": self.interval, "margin": self.margin, "mode": self.mode,
                "conjunction_threshold": self.conjunction_threshold, "energy_loss": self.energy_loss,
                "cascade": self.cascade, "cascade_lc_min": self.cascade_lc_min, "overlap": self.overlap}

    def simulation_kwargs(self):
        """Keyword arguments of ``Simulation`` (collisions, energy_loss, cascade) for these settings."""
        kwargs = {"collisions": self.config, "energy_loss": self.energy_loss_config}
        if self.cascade_config is not None:
            kwargs["cascade"] = self.cascade_config
        return kwargs


@dataclass(frozen=True)
class EventsSpec:
    """Event-layer settings: ``reentry_altitude`` [m] over WGS84 (None: no re-entry removal)."""

    reentry_altitude: float = None

    def event_layer(self, seed):
        """An ``avid_warp.events.EventLayer`` with these settings, its draws seeded from ``seed``."""
        from ..events import EventLayer  # lazy: events pulls in the break-up and separation layers

        return EventLayer(seed=seed, reentry_altitude=self.reentry_altitude)


@dataclass(frozen=True)
class OutputSpec:
    """Outputs: HDF5 ``path``, ``record_every`` [s], the recorder's output coordinate ``system`` (one of
    ``OUTPUT_SYSTEMS``), optional ``usd`` path, ``chunk_times`` and ``compression`` of the recorder, and
    ``system_options`` (``site`` / ``face`` of the ENU- and FACE-based systems, for
    ``avid_warp.coords.convert``; None: none needed). ``frame`` (attribute and keyword) is the deprecated
    old name of ``system``."""

    path: str
    record_every: float
    system: str
    usd: str = None
    chunk_times: int = 64
    compression: str = None
    system_options: dict = None

    frame = alias_attr("system")

    def recorder(self, path=None, *, scenario_text=None, overwrite=False):
        """An ``avid_warp.io.recorder.Recorder`` at ``path`` (default: this spec's) with these settings."""
        from ..io.recorder import Recorder  # lazy: the recorder needs h5py only when a file is written

        return Recorder(self.path if path is None else path, system=self.system, scenario_text=scenario_text,
                        chunk_times=self.chunk_times, compression=self.compression,
                        system_options=self.system_options, overwrite=overwrite)


OutputSpec.__init__ = renamed_kwargs(frame="system")(OutputSpec.__init__)
