"""Model + State of every object on the device, as structure-of-arrays with spare capacity.

Four groups own the arrays, as Newton separates Model and State: ``PopulationModel`` (what a body
is), ``PopulationState`` (where it is, whether it is live), ``IntegratorScratch`` (step size, status,
counters) and ``CollisionBookkeeping`` (birth groups, no-collide windows). ``Population`` holds one of
each (``pop.model``, ``pop.state``, ``pop.scratch``, ``pop.collision``) and gives kernels the flat view
``pop.obj_r``, ``pop.obj_mass``, ...

``obj_count`` objects are live in slots [0, obj_count); slots up to ``obj_capacity`` are allocated
so that events can append fragments without a reallocation each time (capacity doubles when full,
so appending N objects one by one costs O(N) copies in total).
"""

from typing import NamedTuple

import numpy as np

from ._deprecated import alias_attr, renamed_kwargs, warn_renamed
from .device import init_warp
from .validation import as_float_array, unit_quaternions

class FieldSpec(NamedTuple):
    """One per-object device array: warp dtype name, numpy trailing shape, value of an unused slot,
    unit, frame (or axes) and meaning."""

    dtype: str
    trailing: tuple
    fill: object
    unit: str
    frame: str
    doc: str

    def describe(self, field):
        shape = "(obj_capacity, n_user)" if field == "obj_user" else "(obj_capacity,)"
        unit = f" [{self.unit}]" if self.unit else ""
        frame = f"; {self.frame}" if self.frame else ""
        return f"{self.doc}{unit}{frame}; shape {shape}, {self.dtype}."


class ArrayGroup:
    """Base of the four groups of a Population's per-object arrays. A group OWNS its arrays (attributes
    named as in ``FIELDS``, each of length ``capacity``), reallocates them on growth keeping the live
    slots [0, count), and documents them (``describe()``: frame, unit, shape and dtype per field)."""

    name = ""
    FIELDS = {}

    def __init__(self, device, capacity, *, n_user=0):
        self.device = device
        self.n_user = int(n_user)
        self.count = 0
        self.capacity = 0
        self._allocate(capacity)

    @property
    def fields(self):
        return tuple(self.FIELDS)

    def _empty(self, field, capacity):
        wp = init_warp()
        spec = self.FIELDS[field]
        if field == "obj_user":
            return wp.zeros((capacity, max(self.n_user, 1)), dtype=wp.float64, device=self.device)
        dtype = getattr(wp, spec.dtype)
        fill = spec.fill
        if np.all(np.asarray(fill) == 0):
            return wp.zeros(capacity, dtype=dtype, device=self.device)
        value = dtype(*fill) if isinstance(fill, tuple) else fill  # a scalar fills every component
        # filled on the device: no host staging array and no host -> device copy of the whole capacity
        return wp.full(capacity, value, dtype=dtype, device=self.device)

    def _allocate(self, capacity):
        """(Re)allocate every array of the group at ``capacity`` slots, keeping the live ones."""
        wp = init_warp()
        for field in self.FIELDS:
            old = self.__dict__.get(field)
            arr = self._empty(field, capacity)
            if old is not None and self.count:
                if field == "obj_user":  # 2-d: copied through the host
                    full = np.zeros((capacity, max(self.n_user, 1)))
                    full[: self.count] = old.numpy()[: self.count]
                    arr = wp.array(full, dtype=wp.float64, device=self.device)
                else:
                    wp.copy(arr, old, count=self.count)
            self.__dict__[field] = arr
        self.capacity = capacity

    def __getattr__(self, field):  # only reached for names that are not attributes
        if field.startswith("_"):
            raise AttributeError(field)
        raise AttributeError(f"{self.name} has no field {field!r}; its fields are {list(self.FIELDS)}")

    def numpy(self):
        """Host copies of the group's arrays over the live objects, as a dict."""
        return {f: np.array(self.__dict__[f].numpy()[: self.count], copy=True) for f in self.FIELDS}

    @classmethod
    def describe(cls):
        """{field: its meaning, unit, frame, shape and dtype}."""
        return {f: spec.describe(f) for f, spec in cls.FIELDS.items()}

    def __repr__(self):
        return f"<{type(self).__name__} ({self.name}) of {self.count} objects: {', '.join(self.FIELDS)}>"


def _document(cls):
    """Append the per-field documentation to the class docstring (one source: ``FIELDS``)."""
    lines = [f"    {f}: {text}" for f, text in cls.describe().items()]
    cls.__doc__ = (cls.__doc__ or "") + "\n\n    Arrays:\n\n" + "\n".join(lines) + "\n"
    return cls


@_document
class PopulationModel(ArrayGroup):
    """What each body is (constant while it flies; events may change mass and inertia): mass, inertia,
    shape, bounding radius and the parameters of user force terms."""

    name = "model"
    FIELDS = {
        "obj_mass": FieldSpec("float64", (), 1.0, "kg", "", "Mass"),
        "obj_inertia": FieldSpec("vec3d", (3,), 1.0, "kg m^2", "body axes", "Principal inertias"),
        "obj_shape_id": FieldSpec("int32", (), 0, "", "", "Shape id (avid_warp.shapes SHAPE_*)"),
        "obj_shape_params": FieldSpec("vec3d", (3,), 0.0, "m", "body axes",
                                      "Shape parameters (see avid_warp.shapes)"),
        "obj_bounding_radius": FieldSpec("float64", (), 0.0, "m", "", "Bounding radius about the centre of mass"),
        "obj_cd": FieldSpec("float64", (), 2.2, "", "", "Drag coefficient Cd of the cannonball drag"),
        "obj_drag_area": FieldSpec("float64", (), 0.0, "m^2", "", "Drag reference area A (0: no drag); the "
                                   "drag is -1/2 rho Cd A / mass |v_rel| v_rel"),
        "obj_cr": FieldSpec("float64", (), 1.3, "", "", "Radiation-pressure coefficient Cr of the cannonball SRP "
                            "(1 absorbing, 2 mirror)"),
        "obj_srp_area": FieldSpec("float64", (), 0.0, "m^2", "", "SRP area A (0: no radiation pressure): the "
                                  "cannonball's nu P Cr A / mass, or the flat plate's area"),
        "obj_aero_table": FieldSpec("int32", (), -1, "", "", "Aerodynamic coefficient table (index into the "
                                    "simulation's tables; -1: none, the cannonball drag applies)"),
        "obj_aero_ref_area": FieldSpec("float64", (), 0.0, "m^2", "", "Aerodynamic reference area S"),
        "obj_aero_ref_length": FieldSpec("float64", (), 1.0, "m", "", "Aerodynamic reference length L"),
        "obj_aero_cop": FieldSpec("vec3d", (3,), 0.0, "m", "body axes", "Centre of pressure relative to the "
                                  "centre of mass"),
        "obj_dry_mass": FieldSpec("float64", (), 0.0, "kg", "", "Dry mass (mass less propellant; 0: no "
                                  "propulsion model, the object cannot burn)"),
        "obj_dry_inertia": FieldSpec("vec3d", (3,), 0.0, "kg m^2", "body axes", "Principal inertias without "
                                     "propellant"),
        "obj_inertia_per_kg": FieldSpec("vec3d", (3,), 0.0, "m^2", "body axes", "Principal inertia per kg of "
                                        "propellant: I = dry_inertia + (mass - dry_mass) inertia_per_kg"),
        "obj_burn_first": FieldSpec("int32", (), -1, "", "", "First burn of the object in the burn table (-1: none)"),
        "obj_burn_count": FieldSpec("int32", (), 0, "", "", "Burns of the object in the burn table"),
        "obj_burn_sync_t": FieldSpec("float64", (), 0.0, "s", "", "Time the mass and inertia refer to for the "
                                     "burns (impulses at it not yet applied)"),
        "obj_burn_seg_t": FieldSpec("float64", (), 0.0, "s", "", "Start of the current integration segment "
                                    "(scratch of the integrators: the burn phase)"),
        "obj_user": FieldSpec("float64", (), 0.0, "", "", "Per-object parameters of user force terms"),
    }
    obj_radius = alias_attr("obj_bounding_radius")


@_document
class PopulationState(ArrayGroup):
    """Where each body is (what the integrator advances) and whether it is live."""

    name = "state"
    FIELDS = {
        "obj_r": FieldSpec("vec3d", (3,), 0.0, "m", "simulation frame", "Position"),
        "obj_v": FieldSpec("vec3d", (3,), 0.0, "m/s", "simulation frame", "Velocity"),
        "obj_q": FieldSpec("quatd", (4,), (0.0, 0.0, 0.0, 1.0), "", "body -> simulation frame",
                           "Attitude quaternion (x, y, z, w)"),
        "obj_omega": FieldSpec("vec3d", (3,), 0.0, "rad/s", "body axes",
                               "Angular velocity w.r.t. inertial space"),
        "obj_active": FieldSpec("int32", (), 0, "", "", "1 while the object is propagated, 0 for free or "
                                                     "removed slots"),
    }
    obj_w = alias_attr("obj_omega")


@_document
class IntegratorScratch(ArrayGroup):
    """The adaptive integrator's per-object scratch: next step size, status and step counters of the
    last interval."""

    name = "scratch"
    FIELDS = {
        "obj_h": FieldSpec("float64", (), 0.0, "s", "", "Adaptive integrator's next step size (0 = not started)"),
        "obj_status": FieldSpec("int32", (), 0, "", "", "Integrator status of the last interval "
                                                      "(kernels.ids STATUS_*)"),
        "obj_steps_accepted": FieldSpec("int32", (), 0, "", "", "Accepted integrator steps in the last interval"),
        "obj_steps_rejected": FieldSpec("int32", (), 0, "", "", "Rejected integrator steps in the last interval"),
        "obj_stop_time": FieldSpec("float64", (), 0.0, "s", "", "Time the state refers to after the last interval "
                                   "(its end; a re-entry's crossing; a failure's last finite state)"),
    }


@_document
class CollisionBookkeeping(ArrayGroup):
    """Birth groups (fragments of one event) and their no-collide windows: members of one group ignore
    each other's collisions until ``obj_no_collide_until``; ensemble members (``obj_member``): objects of
    two different members (both >= 0) never collide, conjoin or overlap (one launch runs many members)."""

    name = "collision"
    FIELDS = {
        "obj_group": FieldSpec("int32", (), -1, "", "", "Birth group (fragments of one event; -1: none)"),
        "obj_no_collide_until": FieldSpec("float64", (), -np.inf, "s", "",
                                          "Members of one birth group ignore each other's collisions until "
                                          "this time"),
        "obj_member": FieldSpec("int32", (), -1, "", "", "Ensemble member (objects of different members >= 0 "
                                "ignore each other; fragments inherit their parent's; -1: none, meets everyone)"),
    }
    obj_nocollide_until = alias_attr("obj_no_collide_until")


GROUP_CLASSES = {"model": PopulationModel, "state": PopulationState, "scratch": IntegratorScratch,
                 "collision": CollisionBookkeeping}
"""The four kinds of per-object arrays, as Newton separates Model and State: the model (what a body
is), the state (where it is and whether it is live), the integrator's scratch (step size, status,
counters) and the collision bookkeeping (birth groups and their no-collide windows)."""

FIELD_GROUPS = {name: tuple(cls.FIELDS) for name, cls in GROUP_CLASSES.items()}
"""Group name -> its fields; every per-object array is in exactly one group."""

_OWNER = {field: name for name, fields in FIELD_GROUPS.items() for field in fields}

_FIELDS = {f: spec for cls in GROUP_CLASSES.values() for f, spec in cls.FIELDS.items() if f != "obj_user"}
"""Every fixed-width per-object array (all but ``obj_user``) -> its FieldSpec."""

STATE_FIELDS = ("obj_r", "obj_v", "obj_q", "obj_omega")
"""The integrated state (what a step advances)."""

RENAMED_FIELDS = {"obj_w": "obj_omega", "obj_radius": "obj_bounding_radius",
                  "obj_nocollide_until": "obj_no_collide_until"}
"""Old device-array names (one release): attribute access and string field lookups warn and map."""


def field_name(field, stacklevel=4):
    """``field`` with an old name (``RENAMED_FIELDS``) mapped to its new one, with a warning."""
    new = RENAMED_FIELDS.get(field)
    if new is None:
        return field
    warn_renamed(f"Population field {field!r}", repr(new), stacklevel=stacklevel)
    return new


_BYTES = {"vec3d": 24, "quatd": 32, "float64": 8, "int32": 4}
_HOST_STAGING = 3  # host copies made while appending or growing (values, staging array, old buffer)


def bytes_per_object(n_user=0):
    """Device bytes one object slot takes (every ``_FIELDS`` array plus its user parameters)."""
    return sum(_BYTES[spec[0]] for spec in _FIELDS.values()) + 8 * max(int(n_user), 1)


def _count(value, field, *, lo):
    """An int >= lo (bools and non-integral numbers refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{field} must be an integer >= {lo}, got {value!r}")
    if value < lo:
        raise ValueError(f"{field} must be an integer >= {lo}, got {value!r}")
    return int(value)


def available_memory(device):
    """(device bytes free, host bytes available) on this machine; None where it cannot be read."""
    host = None
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    host = int(line.split()[1]) * 1024
    except OSError:  # not Linux: no host figure, only the device one is checked
        host = None
    dev = None
    if getattr(device, "is_cuda", False):
        dev = int(getattr(device, "free_memory", 0)) or None
    return dev, host


def memory_estimate(n_objects, *, n_user=0, device=None):
    """Bytes needed for ``n_objects`` slots: dict with ``device`` (the population's arrays, doubled
    capacity included) and ``host`` (staging copies while appending; on the CPU device the arrays
    themselves live in host memory too)."""
    n = _count(n_objects, "n_objects", lo=0)
    per = bytes_per_object(n_user)
    capacity = 1
    while capacity < n:
        capacity *= 2
    dev = per * capacity
    host = _HOST_STAGING * per * n
    if not getattr(device, "is_cuda", False):
        host += dev
    return {"device": dev, "host": host, "per_object": per, "capacity": capacity}


def gib_text(b):
    return f"{b / 2**30:.3g} GiB"


def check_memory(n_objects, *, n_user=0, device=None, what="population"):
    """ValueError, with the numbers, when ``n_objects`` slots will not fit the free device memory or
    the available host memory (checked before anything is allocated). ``what`` names the field."""
    need = memory_estimate(n_objects, n_user=n_user, device=device)
    free_dev, free_host = available_memory(device)
    if free_dev is not None and need["device"] > free_dev:
        raise ValueError(f"{what}: {n_objects} objects need {gib_text(need['device'])} of device memory on {device} "
                         f"({need['per_object']} B per object, capacity {need['capacity']}); {gib_text(free_dev)} "
                         f"is free")
    if free_host is not None and need["host"] > free_host:
        raise ValueError(f"{what}: {n_objects} objects need about {gib_text(need['host'])} of host memory "
                         f"({need['per_object']} B per object and its staging copies); {gib_text(free_host)} is "
                         f"available")
    return need


def _head(rows):
    """``rows`` (N, ...), or its first row only when every row is that one (a zero-stride broadcast): a
    check of it finds what the check of all rows would (the first bad row is row 0 either way)."""
    return rows[:1] if rows.ndim and rows.shape[0] > 1 and rows.strides[0] == 0 else rows


def _checked_rows(check, value, field, shape):
    """``check(rows, field)`` of ``value`` broadcast to ``shape`` (N, ...); a value that is the same for every
    row is checked once and broadcast (no N-row pass for a scalar mass or a shared inertia). A refusal
    comes from the check of all rows, so its message is the one it always was."""
    rows = np.broadcast_to(value, shape)
    if rows.ndim and rows.shape[0] > 1 and rows.strides[0] == 0:
        try:
            return np.broadcast_to(check(rows[:1], field), shape)
        except (TypeError, ValueError):
            pass  # refused: the full check below raises with the message of all rows
    return check(rows, field)


class Population:
    """The container of every object's device arrays, in four groups that own them (``GROUP_CLASSES``):
    ``model`` (PopulationModel), ``state`` (PopulationState), ``scratch`` (IntegratorScratch) and
    ``collision`` (CollisionBookkeeping); each group's ``describe()`` gives its arrays' frame, unit,
    shape and dtype.

    ``pop.obj_r``, ``pop.obj_mass``, ... are the flat view that kernels take: each resolves to the
    array of the group that owns it (Warp arrays of length ``obj_capacity``; ``obj_user`` is a
    (obj_capacity, n_user) float64 array of per-object parameters for user force terms). Growth
    reallocates the arrays in every group; the group objects themselves stay the same.
    """

    def __init__(self, device, *, capacity=1024, n_user=0):
        self.wp = init_warp()
        self.device = device
        self.n_user = _count(n_user, "n_user", lo=0)
        self._names = []  # (start, count, name, numbered) blocks: no per-object Python strings
        self._single_names = {}  # name -> index of each object added under its own name
        self._prefixes = {}  # prefix -> (start, count) of each block named prefix_0 .. prefix_{count-1}
        capacity = _count(capacity, "capacity", lo=1)
        check_memory(capacity, n_user=self.n_user, device=device, what="capacity")
        self.model = PopulationModel(device, capacity, n_user=self.n_user)
        """What each body is: mass, inertia, shape, bounding radius, user parameters."""
        self.state = PopulationState(device, capacity)
        """Where each body is: position, velocity, attitude, body rates, and whether it is live."""
        self.scratch = IntegratorScratch(device, capacity)
        """The integrator's per-object scratch: next step size, status, step counters."""
        self.collision = CollisionBookkeeping(device, capacity)
        """Collision bookkeeping: birth groups and their no-collide windows."""

    @property
    def groups(self):
        """{group name: group} in the order of ``GROUP_CLASSES``."""
        return {name: getattr(self, name) for name in GROUP_CLASSES}

    @property
    def obj_count(self):
        """Live objects: slots [0, obj_count)."""
        return self.state.count

    @obj_count.setter
    def obj_count(self, n):
        for group in self.groups.values():
            group.count = int(n)

    @property
    def obj_capacity(self):
        """Allocated slots of every array."""
        return self.state.capacity

    # -- storage ---------------------------------------------------------------------------------
    def _allocate(self, capacity):
        for group in self.groups.values():
            group._allocate(capacity)

    def reserve(self, capacity, *, exact=False):
        """Make room for at least ``capacity`` objects (doubling, so appends stay amortised O(1); ``exact``:
        exactly ``capacity`` slots, for a build that knows its count: no unused half of every array and of
        the buffers sized by ``obj_capacity``); ValueError with the numbers, before anything is allocated,
        when that will not fit in memory."""
        if capacity > self.obj_capacity:
            new = int(capacity) if exact else self.obj_capacity
            while new < capacity:
                new *= 2
            check_memory(new, n_user=self.n_user, device=self.device, what="population")
            self._allocate(new)

    # -- appending -------------------------------------------------------------------------------
    @renamed_kwargs(w="omega", radius="bounding_radius", nocollide_until="no_collide_until")
    def append(self, *, r, v, q, omega, mass, inertia, shape_id, shape_params, bounding_radius, user=None,
               name="obj", group=-1, no_collide_until=-np.inf, member=-1, cd=2.2, drag_area=0.0, cr=1.3, srp_area=0.0,
               aero_table=-1, aero_ref_area=0.0, aero_ref_length=1.0, aero_cop=(0.0, 0.0, 0.0), dry_mass=0.0,
               dry_inertia=(0.0, 0.0, 0.0), inertia_per_kg=(0.0, 0.0, 0.0), burn_sync_t=0.0):
        """Append N objects from arrays (bulk copies, no per-object Python loop); returns their slice.

        r, v: (N, 3) [m, m/s] in the simulation frame; q: (N, 4) body -> frame; omega: (N, 3) [rad/s]
        body axes; mass: (N,) [kg]; inertia: (N, 3) [kg m^2]; shape_id: (N,); shape_params: (N, 3) [m];
        bounding_radius: (N,) [m]; user: (N, n_user) or None; name: the name (N == 1) or a prefix
        (N > 1); group: birth group id (fragments of one event); no_collide_until: time [s] before which
        members of one group do not collide with each other (fragments born together overlap at birth);
        member: ensemble member id (-1: none; objects of two different members >= 0 never interact);
        cd: (N,) drag coefficient [-] in [0, 100]; drag_area: (N,) drag reference area [m^2] >= 0 (0: no drag);
        cr: (N,) radiation-pressure coefficient [-] in [0, 2.5]; srp_area: (N,) SRP area [m^2] >= 0 (0: none);
        aero_table: (N,) index of the simulation's aerodynamic table (-1: none), with aero_ref_area [m^2],
        aero_ref_length [m] and aero_cop (N, 3) [m, body axes] (checked by ``Aero``); dry_mass (N,) [kg]
        (0: no propulsion), dry_inertia and inertia_per_kg (N, 3) [kg m^2, m^2]: the propellant model
        (checked by ``Simulation.add``); burn_sync_t: the time [s] the mass refers to.
        (``w=``, ``radius=``, ``nocollide_until=`` are the deprecated spellings.)
        """
        r = as_float_array(r, "r", shape=(-1, 3))
        n = r.shape[0]
        columns = {
            "obj_r": r,
            "obj_v": as_float_array(v, "v", shape=(n, 3)),
            "obj_q": _checked_rows(unit_quaternions, q, "q", (n, 4)),
            "obj_omega": _checked_rows(as_float_array, omega, "omega", (n, 3)),
            "obj_mass": _checked_rows(as_float_array, mass, "mass", (n,)),
            "obj_inertia": _checked_rows(as_float_array, inertia, "inertia", (n, 3)),
            "obj_shape_id": np.broadcast_to(np.asarray(shape_id, dtype=np.int32), (n,)),
            "obj_shape_params": _checked_rows(as_float_array, shape_params, "shape_params", (n, 3)),
            "obj_bounding_radius": _checked_rows(as_float_array, bounding_radius, "bounding_radius", (n,)),
            "obj_active": np.broadcast_to(np.int32(1), (n,)),
            "obj_group": np.broadcast_to(np.asarray(group, dtype=np.int32), (n,)),
            "obj_no_collide_until": np.broadcast_to(np.asarray(no_collide_until, dtype=np.float64), (n,)),
            "obj_member": np.broadcast_to(np.asarray(member, dtype=np.int32), (n,)),
            "obj_cd": _checked_rows(as_float_array, cd, "cd", (n,)),
            "obj_drag_area": _checked_rows(as_float_array, drag_area, "drag_area", (n,)),
            "obj_cr": _checked_rows(as_float_array, cr, "cr", (n,)),
            "obj_srp_area": _checked_rows(as_float_array, srp_area, "srp_area", (n,)),
            "obj_aero_table": np.broadcast_to(np.asarray(aero_table, dtype=np.int32), (n,)),
            "obj_aero_ref_area": _checked_rows(as_float_array, aero_ref_area, "aero_ref_area", (n,)),
            "obj_aero_ref_length": _checked_rows(as_float_array, aero_ref_length, "aero_ref_length", (n,)),
            "obj_aero_cop": _checked_rows(as_float_array, aero_cop, "aero_cop", (n, 3)),
            "obj_dry_mass": _checked_rows(as_float_array, dry_mass, "dry_mass", (n,)),
            "obj_dry_inertia": _checked_rows(as_float_array, dry_inertia, "dry_inertia", (n, 3)),
            "obj_inertia_per_kg": _checked_rows(as_float_array, inertia_per_kg, "inertia_per_kg", (n, 3)),
            "obj_burn_sync_t": np.broadcast_to(np.float64(burn_sync_t), (n,)),
        }
        for field, key, hi, unit in (("obj_cd", "cd", 100.0, ""), ("obj_drag_area", "drag_area", 1e6, " m^2"),
                                     ("obj_cr", "cr", 2.5, ""), ("obj_srp_area", "srp_area", 1e6, " m^2")):
            col = _head(columns[field])
            bad = ~((col >= 0.0) & (col <= hi))  # NaN fails too
            if np.any(bad):
                raise ValueError(f"{key} must be in [0, {hi:g}]{unit}, got {col[bad][0]!r} "
                                 f"(row {int(np.argmax(bad))})")
        mass_rows = _head(columns["obj_mass"])
        if np.any(mass_rows <= 0.0):
            bad = mass_rows[mass_rows <= 0.0][0]
            raise ValueError(f"mass must be > 0 kg, got {bad!r}")
        name = str(name)
        self._check_new_name(name, n)
        start = self.obj_count
        self.reserve(start + n)
        wp = self.wp
        for field, values in columns.items():
            self._put_rows(field, values, start, n)
        if user is not None:
            user = as_float_array(user, "user", shape=(n, self.n_user))
            full = self.obj_user.numpy()
            full[start : start + n] = user
            self.obj_user = wp.array(full, dtype=wp.float64, device=self.device)
        self._names.append((start, n, name, n > 1))
        if n > 1:
            self._prefixes[name] = (start, n)
        else:
            self._single_names[name] = start
        self.obj_count = start + n
        return slice(start, start + n)

    def _put_rows(self, field, values, start, n):
        """Write host ``values`` (n rows) into slots [start, start + n) of ``field``: one value broadcast to
        every row (a zero stride) is filled on the device, other rows are copied once from a host view."""
        wp = self.wp
        dtype = getattr(wp, _FIELDS[field][0])
        if n == 0:
            return
        if values.strides[0] == 0:
            row = values[0]
            getattr(self, field)[start:start + n].fill_(dtype(*row.tolist()) if row.ndim else row.item())
            return
        host = np.ascontiguousarray(values, dtype=np.int32 if _FIELDS[field][0] == "int32" else np.float64)
        src = wp.array(host, dtype=dtype, device="cpu", copy=False)
        wp.copy(getattr(self, field), src, dest_offset=start, count=n)

    def _check_new_name(self, name, n):
        """ValueError if ``name`` (one object) or the block ``name_0 .. name_{n-1}`` repeats a name in use:
        names identify objects in files, logs and events."""
        if not name:
            raise ValueError("name must be a non-empty string")
        if n > 1:
            if name in self._prefixes:
                start, count = self._prefixes[name]
                raise ValueError(f"name {name!r} is already the prefix of objects {start}..{start + count - 1} "
                                 f"({name}_0 ...): give this block another name")
            for single, index in self._single_names.items():
                head, _, tail = single.rpartition("_")
                if head == name and tail.isdigit() and str(int(tail)) == tail and int(tail) < n:
                    raise ValueError(f"name {name!r} would repeat the name {single!r} of object {index}")
            return
        if name in self._single_names:
            raise ValueError(f"name {name!r} is already used by object {self._single_names[name]}: names must be "
                             f"unique")
        head, _, tail = name.rpartition("_")
        if head in self._prefixes and tail.isdigit() and str(int(tail)) == tail:
            start, count = self._prefixes[head]
            if int(tail) < count:
                raise ValueError(f"name {name!r} is already used by object {start + int(tail)}: names must be unique")

    def names_like(self, pattern):
        """Names in use that a compiled regular expression ``pattern`` matches whole (a block of numbered
        names counts by its prefix and by its first name), in the order they were added."""
        found = []
        for start, count, name, numbered in self._names:
            if pattern.fullmatch(name) or (numbered and pattern.fullmatch(f"{name}_0")):
                found.append(f"{name}_0" if numbered and not pattern.fullmatch(name) else name)
        return found

    def index_of(self, name):
        """Index of the object called ``name`` (KeyError naming it when there is none)."""
        if name in self._single_names:
            return self._single_names[name]
        head, _, tail = str(name).rpartition("_")
        if head in self._prefixes and tail.isdigit() and str(int(tail)) == tail:
            start, count = self._prefixes[head]
            if int(tail) < count:
                return start + int(tail)
        raise KeyError(f"no object is called {name!r}")

    # -- reading ---------------------------------------------------------------------------------
    def name(self, index):
        """Name of object ``index`` (bulk-added objects are named prefix_k)."""
        for start, count, name, numbered in self._names:
            if start <= index < start + count:
                return f"{name}_{index - start}" if numbered else name
        raise IndexError(f"object index must be in [0, {self.obj_count}), got {index}")

    def names(self, stop=None):
        """Names of objects [0, ``stop``) (default all live ones), as ``name(i)`` gives them, built per
        block (no per-object lookup: 100,000 names in ~15 ms instead of ~100 ms)."""
        stop = self.obj_count if stop is None else min(int(stop), self.obj_count)
        out = []
        for start, count, name, numbered in self._names:
            if start >= stop:
                break
            end = min(start + count, stop)
            out += [f"{name}_{k}" for k in range(end - start)] if numbered else [name]
        return out

    def numpy(self, field):
        """Host copy of ``field`` for the live objects [0, obj_count)."""
        arr = getattr(self, field_name(field))
        # copy: on the CPU device .numpy() is a view of the live device buffer
        return np.array(arr.numpy()[: self.obj_count], copy=True)

    @renamed_kwargs(rows="ids")
    def update_rows(self, field, ids, values):
        """Overwrite ``field`` at object indices ``ids`` (host arrays) with ``values``, on the device."""
        wp = self.wp
        from .kernels.population import scatter_rows  # lazy: Warp kernels (0.3-0.5 s)

        field = field_name(field, stacklevel=5)  # called through renamed_kwargs
        ids = np.asarray(ids, dtype=np.int32).ravel()
        if ids.size == 0:
            return
        if ids.min() < 0 or ids.max() >= self.obj_count:
            raise IndexError(f"ids must be object indices in [0, {self.obj_count}), got {ids.min()}..{ids.max()}")
        dtype_name = _FIELDS[field][0]
        vals = wp.array(np.ascontiguousarray(np.asarray(values, dtype=np.int32 if dtype_name == "int32" else np.float64)
                                             .reshape((ids.size,) + _FIELDS[field][1])),
                        dtype=getattr(wp, dtype_name), device=self.device)
        wp.launch(scatter_rows, dim=ids.size, inputs=[wp.array(ids, dtype=wp.int32, device=self.device), vals,
                                                       getattr(self, field)], device=self.device)

    def set_member(self, ids, member):
        """Put objects ``ids`` (indices, or a slice of them) in ensemble member ``member`` (int >= -1)."""
        if isinstance(ids, slice):
            ids = np.arange(*ids.indices(self.obj_count))
        ids = np.asarray(ids, dtype=np.int64).ravel()
        member = np.broadcast_to(np.asarray(member), ids.shape)
        if member.size and (not np.issubdtype(member.dtype, np.integer) or member.min() < -1):
            raise ValueError(f"member must be an integer >= -1 (-1: none), got {member.ravel()[0]!r}")
        self.update_rows("obj_member", ids, member.astype(np.int32))

    @renamed_kwargs(rows="ids")
    def deactivate(self, ids):
        """Flag objects as removed: no longer propagated; their slot (and id) is never reused."""
        ids = np.asarray(ids, dtype=np.int32).ravel()
        self.update_rows("obj_active", ids, np.zeros(ids.size, dtype=np.int32))

    def set_numpy(self, field, values):
        """Overwrite ``field`` for the live objects from a host array."""
        wp = self.wp
        field = field_name(field)
        dtype_name = _FIELDS[field][0] if field in _FIELDS else "float64"
        src = wp.array(np.ascontiguousarray(values), dtype=getattr(wp, dtype_name), device=self.device)
        wp.copy(getattr(self, field), src, count=self.obj_count)

    # -- old names (one release) -----------------------------------------------------------------
    obj_w = alias_attr("obj_omega")
    obj_radius = alias_attr("obj_bounding_radius")
    obj_nocollide_until = alias_attr("obj_no_collide_until")


def _flat_view(field, group):
    def get(self):
        return getattr(getattr(self, group), field)

    def put(self, value):
        setattr(getattr(self, group), field, value)

    return property(get, put, doc=f"``{group}.{field}``: {GROUP_CLASSES[group].FIELDS[field].describe(field)}")


for _field, _group in _OWNER.items():
    setattr(Population, _field, _flat_view(_field, _group))
del _field, _group
