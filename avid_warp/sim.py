"""The simulator: owns the population, the clock, the launch order of a step and the output cadence."""

import math
import sys
import time

import numpy as np

from . import attitude as att
from ._signals import deferred_interrupt
from .aerodynamics import KEEP, AeroRows
from .bodies import Body, bodies_to_arrays
from .constants import WGS84_B
from .device import init_warp, pick_device
from .dynamics import surface
from .dynamics.forces import ForceTerm, kernels_for
from .dynamics.gravity import GravityModel
from .dynamics.integrators import DOP853, RK4, make_integrator
from .dynamics.stiff import Rosenbrock
from .environment.radiation import srp_columns
from .environment.third_body import SunMoon
from .events import EventLayer
from .events.lineage import Lineage
from .frames import Earth, check_frame
from .geometry import GeometryTable
from .population import Population
from .propulsion.plan import BurnPlan
from .propulsion import triggers
from .propulsion.simulation import Propulsion
from .run_checks import RK4_MAX_TURN, RunChecks
from .stepping import SimulationError, Stepping, cpu_threads
from .trajectory import OUTCOME_KINDS, StepOutcome, Trajectory
from .validation import as_float_array, positive

__all__ = ["Simulation", "Trajectory", "SimulationError", "StepOutcome", "OUTCOME_KINDS", "cpu_threads",
           "RK4_MAX_TURN"]

# Two kinds of import stay in the functions that need them, on purpose:
# - the Warp kernel modules (avid_warp.kernels.dynamics, .kepler, .population), so that
#   `import avid_warp.sim` stays Warp-free (warp and a kernel module cost 0.3-0.5 s);
# - avid_warp.collision.step, needed only with collisions=: it pulls in breakup and separation
#   (16 ms of the 70 ms `import avid_warp.sim` costs beyond numpy, measured with -X importtime).


class Simulation(Propulsion, Stepping, RunChecks):
    """Many rigid bodies under gravity and user terms, integrated on one Warp device.

    frame:    "ECI" or "ECF": the frame of positions, velocities and attitudes.
    gravity:  an ``avid_warp.GravityModel`` (default: point mass with EGM2008's GM).
    earth:    ``avid_warp.Earth`` rotation model (default: simple rotation, WGS84 rate, angle 0 at the epoch)
              or ``avid_warp.earth_orientation.IersEarth(epoch)`` (ECI = GCRF, ECF = ITRF; docs/frames_iers.md).
    device:   Warp device ("cpu", "cuda:0"); default CUDA when present, else CPU.
    attitude: True for 6DOF, False for 3DOF (attitude and body rates held constant).
    terms:    user ``ForceTerm``s added to gravity.
    capacity: initial number of object slots (grows by doubling).
    rotation: how the adaptive integrator treats attitude: "split" (exact torque-free rotation per step,
              torques as half kicks: tumbling does not shorten the orbit's steps), "coupled" (attitude
              inside the Runge-Kutta stages and its error control), or "auto" ("split" unless user
              terms are present, since those may depend on attitude within a step).
    rotation_substep: with "split" and a torque, the largest angle [rad] the body turns per
              sub-step of the 4th-order kick-drift-kick composition (error ~ its 4th power).
    collisions: an ``avid_warp.collision.screen.CollisionConfig`` to screen for collisions (mode "collide":
              impulses or, with ``cascade``, break-ups; mode "conjunction": close approaches are only
              reported in ``sim.conjunctions``); None: no screening.
    energy_loss: ``avid_warp.collision.contact.EnergyLoss`` of the impulses (default: elastic).
    cascade:  ``avid_warp.collision.step.Cascade``: catastrophic collisions become break-ups.
    events:   an ``avid_warp.events.EventLayer`` (scheduled separations, break-ups, mass changes,
              re-entry removal); default: an empty one with seed 0 (``sim.events``).
    exact:    "auto" uses closed forms where they are exact (point-mass gravity, no other term, no
              torque, ECI frame: Kepler + torque-free rotation, any step length); "off" never does.
              An exact arc that passes below the re-entry floor ends at its first crossing (a closed
              form would carry on through the Earth): a re-entry (see ``min_altitude``).
    min_altitude: geodetic altitude [m] over WGS84 below which ``add``/``add_many`` refuse a position,
              and an orbit that reaches it refuses unless added with ``suborbital=True``; None turns
              both checks off (see ``avid_warp.dynamics.surface``). Default 0 m (the ellipsoid). A uniform
              gravity field (a local flat-Earth model for short flights) is not checked.
              Re-entry: an object that goes below the larger of ``min_altitude`` and the event layer's
              ``reentry_altitude`` (``reentry_floor()``) is stopped inside the step at its crossing
              time (from the step's interpolant; a closed-form arc at its root) and removed by a
              "reentry" event; it is listed in ``sim.ends`` and reported by ``propagate_until``.
    atmosphere: None (no drag, default) or an ``avid_warp.environment.ExponentialAtmosphere`` /
              ``MsisAtmosphere`` (built with this simulation's ``earth``): cannonball drag
              -1/2 rho Cd A / m |v_rel| v_rel on every object added with ``drag_area`` > 0, v_rel the velocity
              relative to the co-rotating atmosphere (docs/environment.md, "Drag").
    epoch:    None, or the UTC ``datetime`` of t = 0 (needed by third_body and srp; docs/third_body.md,
              "Frame and time": ECI is the CIRS of the epoch, so ``Earth.at_epoch(epoch)`` places the Sun
              and the Moon correctly over the ground, which ECF runs and Earth-fixed forces need).
    third_body: None or an ``avid_warp.environment.ThirdBodyGravity``: Sun and/or Moon point-mass gravity.
    srp:      None or an ``avid_warp.environment.SolarRadiationPressure``: radiation pressure on every object
              added with ``srp_area`` > 0 (by default each object's area comes from the model).
    on_failure: "deactivate" (default): an object whose integration fails (non-finite state, step-size
              underflow, too many steps) is deactivated at its last finite state, listed in ``sim.ends``
              with the reason and time, and the run goes on (unless every active object failed: then
              SimulationError); "raise": SimulationError at the first failure.
    attitude_coordinates: "quaternion" (default) or "euler321": the 6DOF integrators carry the attitude
              as a unit quaternion, or as 3-2-1 Euler angles (roll, pitch, yaw: R = Rz(yaw) Ry(pitch)
              Rx(roll)) with their kinematic equations (the rotation coupled into the stages). Euler angles
              are singular at pitch +-90 deg: an object whose |pitch| passes 89.43 deg stops there with
              the status "gimbal_lock" (``on_failure``). Outputs are the same in both.
    """

    def __init__(self, frame="ECI", gravity=None, *, earth=None, device=None, attitude=True, terms=(),
                 capacity=1024, rotation="auto", exact="auto", rotation_substep=0.05, events=None, collisions=None,
                 energy_loss=None, cascade=None, min_altitude=0.0,
                 on_failure="deactivate", atmosphere=None, epoch=None, third_body=None, srp=None,
                 attitude_coordinates="quaternion"):
        self.wp = init_warp()
        self.frame = check_frame(frame)
        self.gravity = gravity if gravity is not None else GravityModel.point_mass()
        if not isinstance(self.gravity, GravityModel):
            raise TypeError(f"gravity must be an avid_warp.GravityModel, got {type(gravity).__name__}")
        self.earth = earth if earth is not None else Earth()
        if not isinstance(self.earth, Earth):
            raise TypeError(f"earth must be an avid_warp.Earth, got {type(earth).__name__}")
        self.device = pick_device(device)
        epoch = self._checked_epoch(epoch)
        self.atmosphere = self._checked_atmosphere(atmosphere)
        self._sun_moon = None if third_body is None and srp is None else SunMoon(epoch, third_body, srp, self.earth)
        self.epoch = epoch if self._sun_moon is None else self._sun_moon.epoch
        self.third_body, self.srp = third_body, srp
        self.aero = AeroRows()
        self.burns = BurnPlan()
        self._altitude_triggers = []
        self.attitude = bool(attitude)
        self.terms = tuple(terms)
        for term in self.terms:
            if not isinstance(term, ForceTerm):
                raise TypeError(f"terms must hold avid_warp.ForceTerm objects, got {type(term).__name__}")
        if rotation not in ("auto", "split", "coupled"):
            raise ValueError(f"rotation must be 'auto', 'split' or 'coupled', got {rotation!r}")
        if exact not in ("auto", "off"):
            raise ValueError(f"exact must be 'auto' or 'off', got {exact!r}")
        self._rotation = rotation
        if attitude_coordinates not in ("quaternion", "euler321"):
            raise ValueError(f"attitude_coordinates must be 'quaternion' or 'euler321', got {attitude_coordinates!r}")
        if attitude_coordinates == "euler321" and rotation == "split":
            raise ValueError("attitude_coordinates='euler321' integrates the angles in the RK stages: rotation must "
                             "be 'auto' or 'coupled', not 'split'")
        self.attitude_coordinates = attitude_coordinates
        self.exact = exact
        self.rotation_substep = positive(rotation_substep, "rotation_substep")
        self.min_altitude = None if min_altitude is None else float(as_float_array(min_altitude, "min_altitude",
                                                                                     shape=()))
        if self.min_altitude is not None and self.min_altitude < -WGS84_B:
            raise ValueError(f"min_altitude must be >= -{WGS84_B:.0f} m (the Earth's centre) or None, got "
                             f"{self.min_altitude!r}")
        self._sinks = ()
        self.collider = None
        if collisions is not None:
            from .collision.step import CollisionStepper  # lazy: only with collisions= (see the imports)

            self.collider = CollisionStepper(self, collisions, energy_loss=energy_loss, cascade=cascade)
        elif energy_loss is not None or cascade is not None:
            raise ValueError("energy_loss and cascade need collisions=CollisionConfig(...)")
        self.events = events if events is not None else EventLayer()
        if not isinstance(self.events, EventLayer):
            raise TypeError(f"events must be an avid_warp.events.EventLayer, got {type(events).__name__}")
        n_user = sum(term.n_user for term in self.terms)
        self.population = Population(self.device, capacity=capacity, n_user=n_user)
        self.geometry = GeometryTable()  # each object's real Body (meshes, surface points): the narrow phase's
        self.lineage = Lineage()  # parent, generation, birth event and time of every object
        self.t = 0.0
        if on_failure not in ("deactivate", "raise"):
            raise ValueError(f"on_failure must be 'deactivate' or 'raise', got {on_failure!r}")
        self.on_failure = on_failure
        self._ends = []  # (id, time, reason) of integration failures; removals come from the event log
        self._ends_seen = 0
        self._happened = []  # (kind, time, id, reason) since the last outcome was collected
        self._outcomes = []  # outcomes of the last span not yet returned by propagate_until
        self._checked_events = set()  # ids of the scheduled events propagate_until has validated
        self._steps = np.zeros(0, dtype=np.int64)
        self._piece = None
        self._progress = False
        self._settled_t = None
        self._params = {}
        self._pool = None

    # -- building the population -----------------------------------------------------------------
    def add(self, body, *, r, v, q=(0.0, 0.0, 0.0, 1.0), omega=(0.0, 0.0, 0.0), user=None, suborbital=False,
            cd=2.2, drag_area=0.0, cr=None, srp_area=None, aero=None, propellant=0.0, dry_inertia=None):
        """Add one body with position ``r`` [m], velocity ``v`` [m/s] (simulation frame), attitude
        ``q`` (body -> frame, x, y, z, w) and body rates ``omega`` [rad/s]; returns its index.
        ``suborbital=True`` accepts a state whose orbit meets the Earth (see ``min_altitude``).
        ``cd`` [-] in [0, 100] and ``drag_area`` [m^2] >= 0: its cannonball drag (needs ``atmosphere=``;
        the default area 0 means no drag). ``cr`` [-] in [0, 2.5] and ``srp_area`` [m^2] >= 0: its radiation
        pressure (needs ``srp=``; None: the model's cr and area_over_mass * mass, or a flat plate's area;
        0 without ``srp``). ``aero``: None or an ``avid_warp.environment.Aero``, its aerodynamic force and
        moment from a coefficient table (needs ``atmosphere=``; replaces the cannonball drag: leave
        ``drag_area`` 0). ``propellant`` [kg] in [0, mass): what its burns may use (``add_burn``); the dry
        mass is mass - propellant, with principal inertias ``dry_inertia`` [kg m^2] (None: the body's
        scaled by dry mass / mass), the inertia linear in the propellant mass in between."""
        if not isinstance(body, Body):
            raise TypeError(f"body must be an avid_warp.Body, got {type(body).__name__}")
        r = as_float_array(r, "r", shape=(3,))
        sl = self.add_many(body, r=r[None], v=as_float_array(v, "v", shape=(3,))[None],
                           q=as_float_array(q, "q", shape=(4,))[None],
                           omega=as_float_array(omega, "omega", shape=(3,))[None],
                           user=None if user is None else np.atleast_2d(user), name=body.name, suborbital=suborbital,
                           cd=as_float_array(cd, "cd", shape=())[None],
                           drag_area=as_float_array(drag_area, "drag_area", shape=())[None],
                           cr=None if cr is None else as_float_array(cr, "cr", shape=())[None],
                           srp_area=None if srp_area is None else as_float_array(srp_area, "srp_area", shape=())[None],
                           aero=aero, propellant=propellant,
                           dry_inertia=None if dry_inertia is None else np.asarray(dry_inertia, dtype=float)[None])
        return sl.start

    def add_many(self, bodies, *, r, v, q=(0.0, 0.0, 0.0, 1.0), omega=(0.0, 0.0, 0.0), user=None, name=None,
                 suborbital=False, cd=2.2, drag_area=0.0, cr=None, srp_area=None, aero=None, propellant=0.0,
                 dry_inertia=None):
        """Add N objects from arrays (no per-object Python loop): ``bodies`` is one Body shared by all
        or a sequence of N Bodies; r, v (N, 3); q (N, 4) or (4,); omega (N, 3) or (3,); user
        (N, n_user). Returns the slice of their indices. Objects are named ``name`` (one object) or
        ``name_0 .. name_{N-1}``; a name already in use is refused. States below ``min_altitude``, and
        (unless ``suborbital``) orbits that reach below it, are refused naming the row. ``cd`` [-] and
        ``drag_area`` [m^2]: scalars or (N,), the cannonball drag; ``cr``, ``srp_area``: None, scalars or (N,),
        the radiation pressure (see ``add``); ``aero``: None, one ``Aero`` or N (each an ``Aero`` or None);
        ``propellant`` [kg]: scalar or (N,), ``dry_inertia``: None, (3,) or (N, 3) (see ``add``)."""
        r = as_float_array(r, "r", shape=(-1, 3))
        n = r.shape[0]
        drag = self._checked_drag(cd, drag_area, n)
        aero_columns = self.aero.columns(aero, n, atmosphere=self.atmosphere, drag_area=drag["drag_area"])
        v_checked = as_float_array(v, "v", shape=(n, 3))
        if not isinstance(suborbital, (bool, np.bool_)):
            raise TypeError(f"suborbital must be True or False, got {suborbital!r}")
        if not isinstance(bodies, Body) and (isinstance(bodies, (str, bytes)) or not hasattr(bodies, "__iter__")):
            raise TypeError(f"bodies must be an avid_warp.Body or a sequence of Bodies, got {type(bodies).__name__}")
        if not isinstance(bodies, Body):
            bodies = list(bodies)
            wrong = [type(b).__name__ for b in bodies if not isinstance(b, Body)]
            if wrong:
                raise TypeError(f"bodies must hold avid_warp.Body objects, got a {wrong[0]}")
        if not isinstance(bodies, Body) and len(bodies) != n:
            raise ValueError(f"bodies must be one Body or {n} Bodies (one per row of r), got {len(bodies)}")
        label = name or (bodies.name if isinstance(bodies, Body) else "obj")
        if self.gravity.kind != "uniform":  # a uniform field is a local flat-Earth model: no surface to test
            surface.check_states(r, v_checked, frame=self.frame, earth_omega=float(self.earth.omega),
                                 mu=float(self.gravity.mu), min_altitude=self.min_altitude,
                                 suborbital=bool(suborbital), names=lambda i: label if n == 1 else f"{label}_{i}")
        if isinstance(bodies, Body):
            model = {"mass": bodies.mass, "inertia": bodies.inertia, "shape_id": bodies.shape_id,
                     "shape_params": bodies.shape_params, "bounding_radius": bodies.bounding_radius}
            label = name or bodies.name
        else:
            arrays = bodies_to_arrays(bodies)
            model = {"mass": arrays["mass"], "inertia": arrays["inertia"], "shape_id": arrays["shape_id"],
                     "shape_params": arrays["shape_params"], "bounding_radius": arrays["bounding_radius"]}
            label = name or "obj"
        if user is None and self.population.n_user:
            user = np.zeros((n, self.population.n_user))
        drag.update(srp_columns(self.srp, cr, srp_area, np.broadcast_to(model["mass"], (n,))))
        drag.update(aero_columns)
        drag.update(self._propellant_columns(propellant, dry_inertia, model, n))
        sl = self.population.append(r=r, v=v_checked, q=q, omega=omega, user=user, name=label, **model, **drag)
        self.geometry.register(sl.start, bodies, n=n if isinstance(bodies, Body) else None)
        self.lineage.add_roots(sl.start, n, self.t)
        return sl

    @property
    def rotation(self):
        """The rotation scheme of the adaptive integrator, "split" or "coupled": as asked, or for "auto"
        coupled when some term depends on the attitude inside a step (user terms, aerodynamic tables)
        or the inertia changes (burns), split otherwise. Read at every launch: a table or a burn added
        between runs switches it."""
        if self._rotation != "auto":
            return self._rotation
        euler = self.attitude_coordinates == "euler321"
        return "coupled" if (self.terms or self.aero.active or self.burns.active or euler) else "split"

    def set_aero(self, ids, aero=KEEP, *, cd=None, drag_area=None):
        """Change the aerodynamics of objects ``ids`` without rebuilding the simulation: ``aero`` an
        ``avid_warp.environment.Aero`` (or one per id) gives them that coefficient table (and sets their
        cannonball area to 0 unless ``drag_area`` is given), None removes their table; ``cd`` [-] in
        [0, 100] and ``drag_area`` [m^2] in [0, 1e6] set their cannonball drag. Effective from the next
        step: between runs, or from an event handler at the event's time (the "aero_change" event does it
        at a scheduled time)."""
        self.aero.set(self, ids, aero, cd, drag_area)

    def _checked_drag(self, cd, drag_area, n):
        """{"cd": (n,), "drag_area": (n,)} checked: finite, cd in [0, 100], area in [0, 1e6] m^2, an area
        > 0 only with an atmosphere (else the drag would silently be missing)."""
        out = {}
        for key, value, hi, unit in (("cd", cd, 100.0, ""), ("drag_area", drag_area, 1e6, " m^2")):
            arr = as_float_array(value, key)
            if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != n):
                raise ValueError(f"{key} must be a scalar or have shape ({n},) (one per object), got {arr.shape}")
            arr = np.broadcast_to(arr, (n,))
            bad = (arr < 0.0) | (arr > hi)
            if np.any(bad):
                raise ValueError(f"{key} must be in [0, {hi:g}]{unit}, got {float(arr[bad][0])!r} "
                                 f"(row {int(np.argmax(bad))})")
            out[key] = arr
        if self.atmosphere is None and np.any(out["drag_area"] > 0.0):
            raise ValueError("drag_area > 0 needs an atmosphere: Simulation(..., atmosphere=ExponentialAtmosphere()) "
                             "or MsisAtmosphere(...)")
        return out

    # -- outputs ---------------------------------------------------------------------------------
    def _sample(self):
        """The output variables at the current time, as host arrays over the live objects."""
        wp = self.wp
        pop = self.population
        n = pop.obj_count
        _, _, rates, _ = kernels_for(self.terms)
        if self._sun_moon is not None:
            self._sun_moon.cover(self.t, self.t)
        acc = wp.empty(pop.obj_capacity, dtype=wp.vec3d, device=self.device)
        omega_dot = wp.empty(pop.obj_capacity, dtype=wp.vec3d, device=self.device)
        self._launch(rates, [pop.obj_mass, pop.obj_inertia, pop.obj_cd, pop.obj_drag_area, pop.obj_user]
                     + self.state_arrays()
                     + [self._dyn_params(), float(self.t), acc, omega_dot])
        q = pop.numpy("obj_q")
        w = pop.numpy("obj_omega")
        euler = att.euler321_from_quat(q)
        w_rel = w
        if self.frame == "ECF":
            w_rel = att.rate_relative(q, w, self.earth.omega_vector_ecf(self.t))
        sample = {"position": pop.numpy("obj_r"), "velocity": pop.numpy("obj_v"),
                  "acceleration": acc.numpy()[:n].copy(), "euler_321": euler,
                  "euler_rates": att.euler321_rates(euler, w_rel), "angular_acceleration": omega_dot.numpy()[:n].copy(),
                  "q": q, "omega": w, "active": pop.numpy("obj_active").astype(bool)}
        gone = ~sample["active"]
        if gone.any():  # removed objects keep their last state on the device: never report it as current
            for name, values in sample.items():
                if name != "active":
                    values[gone] = np.nan
        return sample

    def _record(self, traj, sinks):
        if traj is None and not sinks:
            return  # nobody wants the sample: skip the rates launch and the host copies
        sample = self._sample()
        if traj is not None:
            traj.append(self.t, **sample)
        with deferred_interrupt():  # a Ctrl-C lands between samples, never inside a file write
            for sink in sinks:
                sink.write(self.t, sample)
            self._last_recorded = self.t  # before a held-back Ctrl-C is raised at the block's end

    @property
    def collision_count(self):
        """Number of collisions applied so far (0 without collision screening)."""
        return 0 if self.collider is None else self.collider.count

    @property
    def collision_log(self):
        """Dict of arrays of every collision (time, id_a, id_b, point, normal, impulse, rel_speed,
        energy_lost), or None without collision screening."""
        return None if self.collider is None else self.collider.log.to_numpy()

    @property
    def conjunction_rows(self):
        """Every close approach of the conjunction mode so far with its relative state, one row per pair
        and approach (``collision.conjunctions.CONJUNCTION_DTYPE``, a structured array in time order of
        the stretches): ``time`` [s] of closest approach (tca), ``miss`` [m] centre distance at tca,
        ``id_a`` < ``id_b``, ``r_rtn`` [m] and ``v_rtn`` [m/s] position and (inertial) velocity of b
        relative to a at tca in a's radial / transverse / normal axes, ``rel_speed`` [m/s], ``impact``
        (the bounding spheres plus margin touched); ``CONJUNCTION_FIELDS`` describes each. A zero-length
        array of that dtype when there are none (no screening, mode "collide", or no approach yet).
        ``conjunctions`` has the screening records the rows come from."""
        if self.collider is None:
            from .collision.conjunctions import empty_rows  # lazy: keeps the collision modules out (see the imports)

            return empty_rows()
        return self.collider.conjunction_array()

    @property
    def conjunctions(self):
        """Close-approach records of the conjunction mode (``collisions.RECORD_DTYPE``), concatenated."""
        if self.collider is None or not self.collider.conjunctions:
            return None
        return np.concatenate(self.collider.conjunctions)

    def state(self):
        """Host copy of the current state: dict with t [s], r [m], v [m/s] (simulation frame),
        q (N, 4) body -> frame, omega (N, 3) [rad/s] body axes, active (N,)."""
        pop = self.population
        return {"t": self.t, "r": pop.numpy("obj_r"), "v": pop.numpy("obj_v"), "q": pop.numpy("obj_q"),
                "omega": pop.numpy("obj_omega"), "active": pop.numpy("obj_active").astype(bool)}

    # -- the run loop ----------------------------------------------------------------------------
    def run(self, duration, *, dt=None, integrator="dop853", rtol=None, atol=None, record_every=None,
            backprop_check=None, progress=False, sinks=(), store=True, progress_every=None, record_times=None):
        """Propagate all objects for ``duration`` [s] (negative: backwards) and return a ``Trajectory``.

        integrator:     "dop853" (adaptive; ``dt`` then caps the step), "rosenbrock" (adaptive, L-stable RODAS4
                        for stiff terms: ``avid_warp.dynamics.stiff.Rosenbrock``) or "rk4" (fixed step ``dt``),
                        or an ``avid_warp.dynamics.integrators.DOP853``/``RK4``/``Rosenbrock`` instance.
        rtol, atol:     DOP853 / Rosenbrock tolerances (see ``DOP853``).
        record_every:   output interval [s] (default: only the start and the end); ``duration`` must be a
                        whole multiple of it, and, for RK4, it a whole multiple of ``dt``.
        record_times:   instead of ``record_every``: simulation times [s] (increasing, inside the run's span)
                        at which the outputs are written, e.g. a radar's measurement times; every object's
                        step lands on each of them, so the values are the integrator's own (no
                        interpolation of a recorded grid). The run's end is recorded too. Adaptive
                        integrators only.
        backprop_check: None, or a position threshold [m]: each output interval is integrated back to its
                        start and the recovered state compared with the initial one (DOP853 only).
        progress:       print progress (simulated time, objects) to stderr.
        sinks:          objects with ``open(sim, meta)``, ``write(t, sample)`` and ``close(complete)`` that receive
                        every output sample as it is made (e.g. the HDF5 recorder); ``sample`` is a dict of
                        host arrays (the Trajectory variables plus ``active``). On an error or Ctrl-C the
                        sinks are closed with ``complete=False`` after the last finished sample.
        store:          keep the samples in the returned Trajectory (False: only the sinks see them).
        progress_every: None, or a simulated time [s]: long output intervals are then advanced in pieces
                        of at most this length (the integrator lands on each piece's end: about one extra
                        step per piece), so that progress moves (``progress`` and every sink with a
                        ``progress(t, sim)`` method are told after each piece) and a Ctrl-C keeps the
                        finished pieces: the state at the last one is written to the sinks as a final row
                        (off the ``record_every`` grid) before they close with ``complete=False``. RK4 pieces
                        are whole multiples of ``dt``; the exact closed-form path and the collision
                        stepper are not split. None (default): one launch per output interval.

        Everything that can be checked (durations, integrator settings, events, collisions, initial
        overlaps) is checked before any sink is opened, so bad input leaves no output file behind.
        """
        duration = float(as_float_array(duration, "duration", shape=()))
        if duration == 0.0:
            raise ValueError("duration must be non-zero (seconds; negative integrates backwards)")
        integ = make_integrator(integrator, dt=dt, rtol=rtol, atol=atol)
        edges, interval = self._output_times(duration, record_every, record_times, integ)
        if isinstance(integ, RK4):
            n_sub = interval / integ.dt
            if abs(n_sub - round(n_sub)) > 1e-9 * n_sub:
                raise ValueError(f"record_every ({interval} s) must be a whole multiple of the RK4 dt ({integ.dt} s)")
            self._check_rk4_turn(integ.dt)
        if backprop_check is not None:
            backprop_check = positive(backprop_check, "backprop_check")
            if not isinstance(integ, DOP853):
                raise ValueError("backprop_check needs the adaptive integrator ('dop853')")
            if self.events.pending() or self.events.reentry_altitude is not None:
                raise ValueError("backprop_check cannot be combined with events (they are not reversible)")
        if self.burns.active and (duration < 0.0 or backprop_check is not None):
            raise ValueError("burns are not reversible: a run with burns needs a positive duration and no "
                             "backprop_check")
        self._check_burn_integrator(integ)
        if self.collider is not None and (not isinstance(integ, DOP853) or duration < 0.0):
            raise ValueError(f"collisions need the adaptive integrator ('dop853') and a positive duration, got "
                             f"integrator {integ.name!r} and duration {duration:g} s")
        piece = None if progress_every is None else positive(progress_every, "progress_every")
        self._check_before_run(duration)
        sign = math.copysign(1.0, duration)
        pop = self.population
        traj = Trajectory(self.frame, pop.names(100_000))
        meta = {"frame": self.frame, "duration": duration, "record_every": interval, "integrator": integ,
                "t_start": self.t, "progress_every": piece}
        if record_times is not None:
            meta["record_times"] = np.asarray(edges[1:])
        self._sinks = tuple(sinks)
        self._piece = piece
        self._progress = progress
        self._last_recorded = None
        self._settled_t = None
        self.cover_earth(self.t, self.t + duration)  # an EOP span error before any sink opens
        opened = []
        try:
            for sink in sinks:
                sink.open(self, meta)
                opened.append(sink)
            try:
                self._run_intervals(integ, traj, store, sinks, edges, backprop_check, progress)
            except KeyboardInterrupt:
                self._record_partial(traj if store else None, sinks)
                raise
        except BaseException:
            self._close_sinks(opened, False, raise_errors=False)  # the error in flight is the one to report
            raise
        self._close_sinks(opened, True)
        return traj

    def _record_partial(self, traj, sinks):
        """After a Ctrl-C inside an output interval: the state at the last finished piece as a final row.
        Not with collisions: the collision stepper may be between its save and restore (rows up to the
        last output time are kept)."""
        if (self._last_recorded is None or self.t == self._last_recorded or self.collider is not None
                or self.t != self._settled_t):  # an output time whose events and re-entries did not run yet
            return
        try:
            self._record(traj, sinks)
        except KeyboardInterrupt:  # a second Ctrl-C: give up the partial row, keep what is written
            pass

    @staticmethod
    def _close_sinks(sinks, complete, *, raise_errors=True):
        """Close every opened sink, even when one of them fails to close; the first close error is
        re-raised when ``raise_errors`` (not while another error is already on its way out)."""
        error = None
        for sink in sinks:
            try:
                sink.close(complete)
            except Exception as exc:  # noqa: BLE001 - the others must still be closed
                error = error or exc
        if error is not None and raise_errors:
            raise error

    def _output_times(self, duration, record_every, record_times, integ):
        """(output times [s], from the start to the end, and the output interval [s] or NaN for
        ``record_times``) of a run (see ``run``)."""
        t0 = self.t
        sign = math.copysign(1.0, duration)
        if record_times is None:
            interval = abs(duration) if record_every is None else positive(record_every, "record_every")
            n = int(round(abs(duration) / interval))
            if n < 1 or abs(n * interval - abs(duration)) > 1e-9 * abs(duration):
                raise ValueError(f"duration ({duration} s) must be a whole multiple of record_every ({interval} s)")
            return [t0 + sign * k * interval for k in range(n + 1)], interval
        if record_every is not None:
            raise ValueError("give record_every or record_times, not both")
        if isinstance(integ, RK4):
            raise ValueError("record_times needs an adaptive integrator ('dop853', 'rosenbrock'): RK4 steps are fixed")
        times = as_float_array(record_times, "record_times")
        if times.ndim != 1 or times.size == 0:
            raise ValueError(f"record_times must be a non-empty 1-D array of times [s], got shape {times.shape}")
        t_end = t0 + duration
        lo, hi = min(t0, t_end), max(t0, t_end)
        bad = ~((times > lo) & (times <= hi)) if sign > 0 else ~((times >= lo) & (times < hi))
        if np.any(bad):
            raise ValueError(f"record_times must lie in the run's span ({t0:g} s to {t_end:g} s, start excluded), got "
                             f"{float(times[bad][0])!r}")
        step = np.diff(times) * sign
        if np.any(step <= 0.0):
            k = int(np.argmax(step <= 0.0))
            raise ValueError(f"record_times must be strictly {'increasing' if sign > 0 else 'decreasing'} (the run's "
                             f"direction): {times[k + 1]!r} follows {times[k]!r}")
        edges = [t0] + [float(x) for x in times]
        if edges[-1] != t_end:
            edges.append(t_end)
        return edges, math.nan

    def _run_intervals(self, integ, report, store, sinks, edges, backprop_check, progress):
        pop = self.population
        traj = report if store else None
        self.events.apply_due(self, self.t)
        self._record(traj, sinks)
        self._steps = np.zeros(pop.obj_count, dtype=np.int64)
        worst = np.zeros((pop.obj_count, 2)) if backprop_check is not None else None
        wall = time.perf_counter()
        n_intervals = len(edges) - 1
        for k in range(n_intervals):
            t_a, t_b = edges[k], edges[k + 1]
            start = [self.wp.clone(a) for a in self.state_arrays()] if worst is not None else None
            while self._propagate_until(integ, t_b, report).kind != "time_limit":
                pass  # run records at its cadence; what happened in between is in the logs and sim.ends
            if worst is not None:
                worst = np.maximum(worst, self._backprop_errors(integ, t_a, t_b, start, report))
            self._settled_t = self.t
            self._record(traj, sinks)
            if progress:
                self._print_progress(k + 1, n_intervals, wall)
        if progress:
            sys.stderr.write("\n")
        # one name for every row: a read-only broadcast view (np.full of 1e5 strings is ~30 ms per run)
        report.propagator = np.broadcast_to(np.array(self.propagator_name(integ)), (pop.obj_count,))
        report.steps = self._grown(self._steps)
        report.ends = self.ends
        if worst is not None:
            report.backprop_error = worst
            report.backprop_ok = worst[:, 0] <= backprop_check

    # -- stepping by outcomes --------------------------------------------------------------------
    def propagate_until(self, t, *, integrator="dop853", dt=None, rtol=None, atol=None):
        """Advance towards time ``t`` [s] and stop at the first thing that happened; returns a ``StepOutcome``.

        A span ends at the next scheduled event time or at ``t``, or, with collision screening, at the
        end of the first collision stretch (``CollisionConfig.interval`` times up to 16 samples) that
        logged collisions or, in mode "conjunction", recorded close approaches: ``sim.t`` is then that
        stretch's end, and the outcome's ``detail`` has that stretch's rows only (collision-log columns;
        ``records`` and RTN ``rows`` for conjunctions). When something happened in a span, the
        call returns at its end with the earliest happening (re-entries and failures, each object
        stopped at its own time; collisions and conjunctions of the span; scheduled events applied);
        the others of that span come from the next calls, before anything is advanced again. When
        nothing happened the call goes on, and returns ``StepOutcome("time_limit", t)`` at ``t``. So a
        user loop is::

            sim = avid_warp.Simulation(...)
            ...                                        # add objects, schedule events
            for t_out in np.arange(1, 25) * 3600.0:   # output every hour
                while (outcome := sim.propagate_until(t_out)).kind != "time_limit":
                    print(outcome.kind, outcome.t, outcome.ids)   # re-entry, failure, event, ...
                save(sim.state())

        which gives, at every t_out, the state ``run(..., record_every=3600)`` records, bit for bit
        (``run`` is this loop). Objects stopped by a re-entry or a failure are in ``sim.ends``.
        ``integrator``, ``dt``, ``rtol``, ``atol``: as for ``run`` (the same ones on every call of a
        loop). Newly scheduled events are checked against the simulation (``EventLayer.validate``) at the
        first call that sees them; the initial overlaps and collision memory are checked by ``run`` only.
        """
        t = float(as_float_array(t, "t", shape=()))
        integ = make_integrator(integrator, dt=dt, rtol=rtol, atol=atol)
        if isinstance(integ, RK4) and t != self.t:
            n_sub = abs(t - self.t) / integ.dt
            if abs(n_sub - round(n_sub)) > 1e-9 * n_sub:
                raise ValueError(f"t - sim.t ({t - self.t:g} s) must be a whole multiple of the RK4 dt ({integ.dt} s)")
        self._check_burn_integrator(integ)
        if self.burns.active and t < self.t:
            raise ValueError(f"burns are not reversible: with burns t must be >= sim.t ({self.t:g} s), got {t:g}")
        if self.collider is not None and (not isinstance(integ, DOP853) or t < self.t):
            raise ValueError(f"collisions need the adaptive integrator ('dop853') and t >= sim.t ({self.t:g} s), "
                             f"got integrator {integ.name!r} and t = {t:g} s")
        self.cover_earth(self.t, t)  # the IERS tables too: an EOP span error before anything moves
        if self._sun_moon is not None:
            self._sun_moon.cover(self.t, t)  # the ephemeris table over the whole call, before anything moves
        pending = {e.seq for e in self.events.pending()}
        if t != self.t and not pending <= self._checked_events:  # newly scheduled events: check them once
            self.events.validate(self, duration=t - self.t)
            self._checked_events = pending
        return self._propagate_until(integ, t, None)

    def _propagate_until(self, integ, t_target, report):
        if self._outcomes:
            return self._outcomes.pop(0)
        due = [e for e in self.events.pending() if e.time == self.t]
        if due:  # events at the current time that nobody applied yet (a loop's start)
            mark = len(self.events.applied)
            self.events.apply_due(self, self.t)
            self._outcomes = self._collected(self.events.applied[mark:], None)
        while not self._outcomes and self.t != t_target:
            marks = self._collision_marks()
            scheduled = self._span(integ, t_target, report)
            self._outcomes = self._collected(scheduled, marks)
        if self._outcomes:
            return self._outcomes.pop(0)
        return StepOutcome("time_limit", self.t)

    def _span(self, integ, t_target, report):
        """Advance to the next scheduled event time or ``t_target`` and apply the events due then;
        returns the (event, Outcome) pairs of those scheduled events."""
        pop = self.population
        t = self.t
        t_next = self.events.next_time_in(t, t_target)
        t_next = t_target if t_next is None else t_next
        if self.collider is not None:
            # returns early at the end of a stretch with impacts (close approaches): the span ends there
            advanced = self.collider.advance(integ, t, t_next, stop_at_hits=True)  # may spawn objects
            self._steps = self._grown(self._steps) + self._grown(advanced)
            if self.t != t_next:  # nothing is due at a stretch's end: no events, no ground check (as before)
                self._settled_t = self.t
                return []
        else:
            snap = triggers.snapshot(self, self._altitude_triggers) if self._altitude_triggers else None
            for c_a, c_b in self._pieces(integ, t, t_next):
                with deferred_interrupt():  # threads of one piece finish together: the state stays whole
                    self._advance(integ, c_a, c_b, self.state_arrays(), pop.obj_h)
                    self._steps = self._grown(self._steps)
                    if isinstance(integ, (DOP853, Rosenbrock)):
                        self._steps = self._steps + pop.numpy("obj_steps_accepted")[: self._steps.size]
                    else:
                        self._steps = self._steps + int(round(abs(c_b - c_a) / integ.dt))
                    self.check_integration(c_a, report)
                    self.t = c_b
                    if c_b != t_next:
                        self._remove_below()
                        self._settled_t = c_b  # a whole state: a Ctrl-C may write it as the last row
                self.report_progress(c_b != t_target)
            triggers.fire(self, integ, self._altitude_triggers, snap)
        self.t = t_next
        with deferred_interrupt():  # events and the ground check of one instant apply together
            self._remove_below()
            if self.burns.active:
                self.burns.log_finished(self)
            mark = len(self.events.applied)
            self.events.apply_due(self, t_next)
            if t_next != t_target:
                self._settled_t = t_next
        self._steps = self._grown(self._steps)
        return self.events.applied[mark:]

    def _grown(self, steps):
        """Per-object step counts grown to the current object count (events spawn objects)."""
        steps = np.asarray(steps, dtype=np.int64)
        if steps.ndim == 0:
            steps = np.full(self.population.obj_count, int(steps), dtype=np.int64)
        n = self.population.obj_count
        if steps.size < n:
            steps = np.concatenate([steps, np.zeros(n - steps.size, dtype=np.int64)])
        return steps

    def _collision_marks(self):
        if self.collider is None:
            return None
        c = self.collider
        return c.count, sum(len(r) for r in c.conjunctions), len(c.conjunction_table)

    def _collected(self, scheduled, marks):
        """The outcomes of one span, earliest first: re-entries, failures, collisions, conjunctions, events."""
        out = []
        happened, self._happened = self._happened, []
        for kind in ("reentry", "failure"):
            rows = [h for h in happened if h[0] == kind]
            if rows:
                times = np.array([h[1] for h in rows])
                out.append(StepOutcome(kind, times.min(), [h[2] for h in rows],
                                       {"times": times, "reasons": np.array([h[3] for h in rows])}))
        if marks is not None:
            n_coll, n_conj, n_rows = marks
            if self.collider.count > n_coll:
                log = self.collider.log.to_numpy()
                new = {k: np.asarray(v)[n_coll:] for k, v in log.items()}
                out.append(StepOutcome("collision", new["time"].min(), np.stack([new["id_a"], new["id_b"]], 1), new))
            if self.collider.conjunctions and sum(len(c) for c in self.collider.conjunctions) > n_conj:
                records = np.concatenate(self.collider.conjunctions)[n_conj:]
                out.append(StepOutcome("conjunction", records["time"].min(),
                                       np.stack([records["id_a"], records["id_b"]], 1),
                                       {"records": records, "rows": self.collider.conjunction_array(n_rows)}))
        if scheduled:
            out.append(StepOutcome("event", scheduled[0][0].time, [i for e, _ in scheduled for i in e.ids],
                                   {"events": np.array([e.seq for e, _ in scheduled]),
                                    "kinds": np.array([e.kind for e, _ in scheduled]),
                                    "removed": np.concatenate([o.removed for _, o in scheduled]).astype(np.int64),
                                    "spawned": np.concatenate([o.spawned for _, o in scheduled]).astype(np.int64)}))
        order = np.argsort([o.t for o in out], kind="stable") if out else []
        return [out[i] for i in order]

    def _pieces(self, integ, t_a, t_b):
        """[(start, end)] pieces of [t_a, t_b] no longer than ``progress_every`` (see ``run``)."""
        span = abs(t_b - t_a)
        if self._piece is None or span <= self._piece or self._uses_exact(integ):
            return [(t_a, t_b)]
        if isinstance(integ, RK4):
            n_steps = int(round(span / integ.dt))
            per = max(1, int(self._piece // integ.dt))
            cuts = list(range(0, n_steps, per)) + [n_steps]
            edges = [t_a + (t_b - t_a) * k / n_steps for k in cuts]
        else:
            k = math.ceil(span / self._piece - 1e-9)
            edges = [t_a + (t_b - t_a) * j / k for j in range(k + 1)]
        edges[-1] = t_b
        return list(zip(edges[:-1], edges[1:]))

    def report_progress(self, inside):
        """Tell the sinks that follow progress (and the ``progress`` line) that a piece ended."""
        if not inside:
            return  # the interval's end: the sample itself tells them
        for sink in self._sinks:
            tell = getattr(sink, "progress", None)
            if tell is not None:
                tell(self.t, self)
        if self._progress:
            sys.stderr.write(f"\r t = {self.t:12.1f} s  objects {self.population.obj_count}")
            sys.stderr.flush()


    @property
    def sinks(self):
        """The sinks of the run in progress (empty outside ``run``)."""
        return self._sinks

    def _remove_below(self):
        """Objects below ``reentry_floor()`` that no kernel stopped (spawned below it, an arc that dipped
        inside one step) re-enter now: one "reentry" event each."""
        floor = self.reentry_floor()
        if floor is None:
            return
        for i in self._objects_below(floor):
            self._note_happened("reentry", self.t, int(i), "reentry")
            self.events.detected(self, self.t, "reentry", [int(i)])

    @property
    def ends(self):
        """Objects that stopped: dict of numpy arrays ``id`` (int64), ``time`` [s] (float64) and ``reason``
        (str): "reentry" (below ``reentry_floor()``, at the crossing time), an integration failure
        ("non_finite", "step_underflow", "max_steps"; the object keeps its last finite state), or the
        kind of the event that removed it ("removal", "explosion", "collision_breakup", "separation").
        In time order."""
        for event, outcome in self.events.applied[self._ends_seen:]:
            for i in outcome.removed:
                self._ends.append((int(i), float(event.time), event.kind))
        self._ends_seen = len(self.events.applied)
        rows = sorted(self._ends, key=lambda e: (e[1], e[0]))
        return {"id": np.array([e[0] for e in rows], dtype=np.int64),
                "time": np.array([e[1] for e in rows], dtype=np.float64),
                "reason": np.array([e[2] for e in rows], dtype=str)}

    def _print_progress(self, done, total, wall):
        elapsed = time.perf_counter() - wall
        sys.stderr.write(f"\r t = {self.t:12.1f} s  [{done}/{total}]  objects {self.population.obj_count}  "
                         f"wall {elapsed:8.1f} s")
        sys.stderr.flush()
