"""The space environment on the host: atmosphere models, aerodynamic coefficient tables, Sun and Moon
ephemerides, third-body gravity and solar radiation pressure.

Each model builds the Warp struct its kernel module reads (``device_struct(device)``) and evaluates
itself in NumPy for tests and users; docs/environment.md describes the models and their accuracy.
"""

from .aero import AERO_AXES, AERO_COEFFICIENTS, Aero, AeroCoefficients, AeroTable, aero_struct
from .atmosphere import (
    AP_RANGE,
    CSV_COLUMNS,
    F107_RANGE,
    VALLADO_TABLE_8_4,
    ExponentialAtmosphere,
    MsisAtmosphere,
    no_atmosphere_struct,
    read_space_weather,
    ussa1976_temperature,
)

from .ephemeris import AU, GM_MOON, GM_SUN, EphemerisTable, body_positions, build_table
from .radiation import (
    SHADOW_MODELS,
    SRP_MODELS,
    SRP_PRESSURE_1AU,
    SolarRadiationPressure,
    shadow_factor,
    srp_cannonball_acc,
    srp_flat_plate_force,
)
from .third_body import ThirdBodyGravity, no_third_bodies_struct, point_mass_acc, third_bodies_struct

__all__ = [
    "AU",
    "GM_MOON",
    "GM_SUN",
    "EphemerisTable",
    "body_positions",
    "build_table",
    "SHADOW_MODELS",
    "SRP_MODELS",
    "SRP_PRESSURE_1AU",
    "SolarRadiationPressure",
    "shadow_factor",
    "srp_cannonball_acc",
    "srp_flat_plate_force",
    "ThirdBodyGravity",
    "no_third_bodies_struct",
    "point_mass_acc",
    "third_bodies_struct",
    "AP_RANGE",
    "CSV_COLUMNS",
    "F107_RANGE",
    "VALLADO_TABLE_8_4",
    "ExponentialAtmosphere",
    "MsisAtmosphere",
    "no_atmosphere_struct",
    "read_space_weather",
    "ussa1976_temperature",
    "AERO_AXES",
    "AERO_COEFFICIENTS",
    "Aero",
    "AeroCoefficients",
    "AeroTable",
    "aero_struct",
]
