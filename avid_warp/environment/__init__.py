"""The space environment on the host: atmosphere models (and, beside them, ephemerides and radiation).

Each model builds the Warp struct its kernel module reads (``device_struct(device)``) and evaluates
itself in NumPy for tests and users; docs/environment.md describes the models and their accuracy.
"""

from .atmosphere import (
    AP_RANGE,
    CSV_COLUMNS,
    F107_RANGE,
    VALLADO_TABLE_8_4,
    ExponentialAtmosphere,
    MsisAtmosphere,
    no_atmosphere_struct,
    read_space_weather,
)

# ephemeris.py and radiation.py (Sun and Moon positions, radiation pressure): their exports go here.

__all__ = [
    "AP_RANGE",
    "CSV_COLUMNS",
    "F107_RANGE",
    "VALLADO_TABLE_8_4",
    "ExponentialAtmosphere",
    "MsisAtmosphere",
    "no_atmosphere_struct",
    "read_space_weather",
]
