"""Every integer id shared by the kernels and the host, defined once (issue 12).

Plain Python, no ``import warp``: host modules import it without paying for Warp (``from
avid_warp.kernels import ids``); a kernel module wraps what it uses, e.g.
``SHAPE_SPHERE = wp.constant(ids.SHAPE_SPHERE)``. Where a tuple of names exists, each id is the index
of its name, so ``ids.FRAMES.index(frame)`` gives the id and ``ids.FRAMES[id]`` the name.
"""

# -- frames (kernels.dynamics DynParams.frame) --------------------------------------------------------
FRAMES = ("ECI", "ECF")
FRAME_ECI, FRAME_ECF = range(2)

# -- gravity kinds (kernels.gravity GravityField.kind) and coefficient-table row widths --------------
GRAVITY_KINDS = ("point", "zonal", "harmonics", "uniform")
GRAVITY_POINT, GRAVITY_ZONAL, GRAVITY_HARMONICS, GRAVITY_UNIFORM = range(4)
HARM_STRIDE = 8  # float64 values per (n, m) row of the harmonics table
ZONAL_STRIDE = 4  # float64 values per degree row of the zonal table

# -- atmosphere kinds (kernels.atmosphere Atmosphere.kind) -------------------------------------------
ATMOSPHERE_KINDS = ("none", "exponential", "table")
ATMOSPHERE_NONE, ATMOSPHERE_EXPONENTIAL, ATMOSPHERE_TABLE = range(3)

# -- Earth shadow models of radiation pressure (kernels.third_body shadow_factor) ----------------------
SHADOW_MODELS = ("none", "cylindrical", "conical")
SHADOW_NONE, SHADOW_CYLINDRICAL, SHADOW_CONICAL = range(3)

# -- radiation-pressure models (kernels.third_body Radiation.model) ------------------------------------
SRP_MODELS = ("cannonball", "flat_plate")
SRP_CANNONBALL, SRP_FLAT_PLATE = range(2)

# -- shapes (obj_shape_id) ----------------------------------------------------------------------------
SHAPE_NAMES = ("sphere", "ellipsoid", "cylinder", "cone", "box", "mesh")
SHAPE_SPHERE, SHAPE_ELLIPSOID, SHAPE_CYLINDER, SHAPE_CONE, SHAPE_BOX, SHAPE_MESH = range(6)

# -- integrator status per object (obj_status) --------------------------------------------------------
STATUS_OK, STATUS_MAX_STEPS, STATUS_NON_FINITE, STATUS_STEP_UNDERFLOW, STATUS_MEETS_SURFACE, STATUS_REENTRY = range(6)
STATUS_GIMBAL_LOCK = 6
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_MAX_STEPS: "maximum number of steps reached in one output interval (raise max_steps or record more "
                      "often)",
    STATUS_NON_FINITE: "state became non-finite (NaN/inf)",
    STATUS_STEP_UNDERFLOW: "step size underflow (the dynamics are too stiff or singular, e.g. a trajectory "
                           "through the Earth's centre)",
    STATUS_MEETS_SURFACE: "the exact two-body arc went below min_altitude (it meets the Earth; set a re-entry "
                          "altitude on the event layer to remove such objects instead)",
    STATUS_REENTRY: "re-entry: the object went below the re-entry altitude and stopped at the crossing time",
    STATUS_GIMBAL_LOCK: "Euler-angle attitude at gimbal lock (|pitch| reached 89.43 deg, where the 3-2-1 angle "
                        "rates diverge): the object stopped there; use attitude_coordinates='quaternion'",
}
STATUS_REASONS = {
    STATUS_MAX_STEPS: "max_steps",
    STATUS_NON_FINITE: "non_finite",
    STATUS_STEP_UNDERFLOW: "step_underflow",
    STATUS_MEETS_SURFACE: "reentry",
    STATUS_REENTRY: "reentry",
    STATUS_GIMBAL_LOCK: "gimbal_lock",
}
"""Short reason per non-zero status, as ``Simulation.ends`` reports it."""

# -- collision screening: modes and record flags (kernels.broadphase) ---------------------------------
COLLISION_MODES = ("collide", "conjunction")
MODE_COLLIDE, MODE_CONJUNCTION = range(2)
FLAG_IMPACT = 1  # the pair's distance crosses the contact distance downwards
FLAG_LOCAL_MIN = 2  # a local minimum of the distance (a close approach)
FLAG_START_OVERLAP = 4  # the pair is already within the contact distance at the span's start

# -- time-of-impact search (kernels.contact) ----------------------------------------------------------
TOI_NAMES = ("none", "hit", "max_iterations")
TOI_NONE, TOI_HIT, TOI_MAX_ITER = range(3)

# -- population statistics slots of the broad phase (kernels.broadphase sphere_stats*) ----------------
STAT_LO = 0  # 3 slots: min x, y, z of the swept-sphere centres [m]
STAT_HI = 3  # 3 slots: max x, y, z [m]
STAT_REACH_SUM = 6  # sum of hull + radius [m]
STAT_HULL_MAX = 7  # largest hull radius [m]
STAT_BOUNDING_RADIUS_MAX = 8  # largest bounding radius [m]
STAT_ACTIVE = 9  # active count
STAT_RADIAL_MIN = 10  # lowest radial bound [m]
STAT_RADIAL_MAX = 11  # highest radial bound [m]
STAT_LOG_WIDTH_SUM = 12  # sum of log(radial width + 1 mm): a geometric mean
STAT_COUNT = 13

# -- event kinds (avid_warp.events) -------------------------------------------------------------------
EVENT_KINDS = ("removal", "mass_change", "reentry", "spawn", "separation", "explosion", "collision_breakup")
SPAWNING_EVENT_KINDS = ("spawn", "separation", "explosion", "collision_breakup")

# -- burns (kernels.propulsion Propulsion.burn_kind, burn_frame) ---------------------------------------
BURN_KINDS = ("thrust", "acceleration", "impulse")
BURN_THRUST, BURN_ACCELERATION, BURN_IMPULSE = range(3)
BURN_FRAMES = ("body", "inertial", "RTN", "VNB")
BURN_FRAME_BODY, BURN_FRAME_INERTIAL, BURN_FRAME_RTN, BURN_FRAME_VNB = range(4)
