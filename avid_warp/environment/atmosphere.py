"""Atmosphere models on the host: a piecewise exponential table and NRLMSIS 2.1 (``pymsis``) sampled
onto a device table; each builds the ``kernels.atmosphere.Atmosphere`` struct a kernel reads.

Both give the mass density [kg/m^3] at an Earth-fixed point r_ecf [m]: the atmosphere co-rotates with
the Earth, so a caller forms the relative wind v - omega x r itself and the density never sees the
inertial velocity. Altitude and latitude are geodetic on WGS84 (NRLMSIS is defined on them; Vallado's
exponential table on the height above the ellipsoid).

``density(r_ecf, t)`` is the NumPy twin of the device function (the oracle the tests compare the
kernel against); ``MsisAtmosphere.msis_density`` calls ``pymsis`` directly at the same points.
docs/environment.md gives the sources, the interpolation error and the memory of the table.
"""

from dataclasses import dataclass
import csv
import datetime as dt
import math

import numpy as np

from ..coords.geodetic import WGS84, ecf_to_geodetic_position, geodetic_bowring
from ..frames import Earth
from ..kernels import ids

# Vallado, Fundamentals of Astrodynamics and Applications (4th ed., 2013), Table 8-4 (p. 567),
# "Exponential Atmospheric Model" (CIRA-72 below 25 km the U.S. Standard Atmosphere 1976):
# base altitude h0 [km], nominal density rho0 at h0 [kg/m^3], scale height H [km].
VALLADO_TABLE_8_4 = (
    (0.0, 1.225, 7.249),
    (25.0, 3.899e-2, 6.349),
    (30.0, 1.774e-2, 6.682),
    (40.0, 3.972e-3, 7.554),
    (50.0, 1.057e-3, 8.382),
    (60.0, 3.206e-4, 7.714),
    (70.0, 8.770e-5, 6.549),
    (80.0, 1.905e-5, 5.799),
    (90.0, 3.396e-6, 5.382),
    (100.0, 5.297e-7, 5.877),
    (110.0, 9.661e-8, 7.263),
    (120.0, 2.438e-8, 9.473),
    (130.0, 8.484e-9, 12.636),
    (140.0, 3.845e-9, 16.149),
    (150.0, 2.070e-9, 22.523),
    (180.0, 5.464e-10, 29.740),
    (200.0, 2.789e-10, 37.105),
    (250.0, 7.248e-11, 45.546),
    (300.0, 2.418e-11, 53.628),
    (350.0, 9.518e-12, 53.298),
    (400.0, 3.725e-12, 58.515),
    (450.0, 1.585e-12, 60.828),
    (500.0, 6.967e-13, 63.822),
    (600.0, 1.454e-13, 71.835),
    (700.0, 3.614e-14, 88.667),
    (800.0, 1.170e-14, 124.64),
    (900.0, 5.245e-15, 181.05),
    (1000.0, 3.019e-15, 268.00),
)
"""(h0 [km], rho0 [kg/m^3], H [km]) rows of Vallado's Table 8-4; the last band has no top."""

# U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562, 1976), Table 4 and eqs. 23-31: geopotential bases
# H_b [m'], molecular-scale temperatures T_M,b [K] and lapse rates L_b [K/m'] below 86 km (geometric).
USSA1976_LAYERS = (
    (0.0, 288.15, -0.0065),
    (11000.0, 216.65, 0.0),
    (20000.0, 216.65, 0.001),
    (32000.0, 228.65, 0.0028),
    (47000.0, 270.65, 0.0),
    (51000.0, 270.65, -0.0028),
    (71000.0, 214.65, -0.002),
)
"""(H_b [m'], T_M,b [K], L_b [K/m']) of the U.S. Standard Atmosphere 1976 below 84.852 km'."""
USSA1976_R0 = 6356766.0
"""Effective Earth radius of the geopotential altitude H = r0 Z / (r0 + Z) [m] (USSA 1976 eq. 18)."""


def ussa1976_temperature(h):
    """Temperature [K] of the U.S. Standard Atmosphere 1976 at geometric altitude ``h`` [m] (array or
    scalar; the kernels pass the geodetic height). NumPy twin of ``kernels.atmosphere.ussa1976_temperature``:
    below 86 km the molecular-scale temperature T_M of the seven geopotential layers (the standard's speed
    of sound uses it; the kinetic temperature T_M M/M0 is within 0.042 % of it in 80-86 km and equal
    below 80 km); 86-91 km 186.8673 K; 91-110 km the ellipse 263.1905 - 76.3232 sqrt(1 - ((Z - 91)/19.9429)^2);
    110-120 km 240 K + 12 K/km; above 120 km 1000 - 640 exp(-0.01875 xi), xi = (Z - 120)(r0 + 120)/(r0 + Z)
    (Z, r0 in km). Below -5 km (the standard's floor) the first lapse rate continues."""
    h = np.asarray(h, dtype=np.float64)
    hg = USSA1976_R0 * h / (USSA1976_R0 + h)
    base, t_base, lapse = (np.array(c) for c in zip(*USSA1976_LAYERS))
    k = np.clip(np.searchsorted(base, hg, side="right") - 1, 0, len(base) - 1)
    low = t_base[k] + lapse[k] * (hg - base[k])
    z = h * 1e-3
    x = (z - 91.0) / -19.9429
    ellipse = 263.1905 - 76.3232 * np.sqrt(np.clip(1.0 - x * x, 0.0, None))
    r0 = USSA1976_R0 * 1e-3
    xi = (z - 120.0) * (r0 + 120.0) / (r0 + z)
    high = 1000.0 - 640.0 * np.exp(-0.01875 * xi)
    return np.select([h < 86e3, z < 91.0, z < 110.0, z < 120.0], [low, 186.8673, ellipse, 240.0 + 12.0 * (z - 110.0)],
                     high)


F107_RANGE = (60.0, 400.0)
"""Accepted F10.7 and F10.7a [sfu = 1e-22 W m^-2 Hz^-1]."""
AP_RANGE = (0.0, 400.0)
"""Accepted daily Ap [-]."""
ALTITUDE_RANGE = (0.0, 2.0e6)
"""Accepted table altitudes [m] (geodetic)."""
MAX_DAYS = 400
"""Most daily tables one model holds."""
DAY = 86400.0
SUN_RA_RATE = 2.0 * math.pi / (365.2421897 * DAY)
"""Rate of the mean Sun's right ascension [rad/s] (one tropical year per turn)."""
CSV_COLUMNS = ("date", "f107", "f107a", "ap")
"""Columns of a space-weather file (header row, any order, case-insensitive; date as YYYY-MM-DD)."""


def _number(value, name, lo=-math.inf, hi=math.inf, *, lo_open=False):
    """``value`` as a float in [lo, hi] (or (lo, hi]), else a ValueError naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    bad = not math.isfinite(x) or x > hi or (x <= lo if lo_open else x < lo)
    if bad:
        bracket = "(" if lo_open else "["
        raise ValueError(f"{name} must be in {bracket}{lo:g}, {hi:g}], got {value!r}")
    return x


def _positions(r_ecf):
    r = np.asarray(r_ecf, dtype=np.float64)
    if r.shape[-1:] != (3,):
        raise ValueError(f"r_ecf must have shape (3,) or (N, 3) [m], got {r.shape}")
    return r.reshape(-1, 3), r.shape[:-1]


def _device_arrays(device, *arrays):
    import warp as wp  # lazy: Warp (0.3-0.5 s) only when a device struct is built

    dev = wp.get_device(device)
    return dev, [wp.array(np.ascontiguousarray(a, dtype=np.float64), dtype=wp.float64, device=dev)
                 for a in arrays]


def _device_key(device):
    import warp as wp  # lazy: Warp (0.3-0.5 s) only when a device struct is built

    return wp.get_device(device).alias


def _empty_struct(device, ellipsoid):
    """An ``Atmosphere`` struct of kind none with 1-element arrays (every field valid to read)."""
    from ..kernels import atmosphere as ka  # lazy: Warp kernels (0.3-0.5 s)

    dev, (one,) = _device_arrays(device, np.zeros(1))
    s = ka.Atmosphere()
    s.kind = ids.ATMOSPHERE_NONE
    s.radius_equator, s.flattening = float(ellipsoid.a), float(ellipsoid.f)
    s.band_count = 1
    s.band_base = s.band_rho = s.band_scale = one
    s.h_min, s.dh, s.h_count = 0.0, 1.0, 2
    s.dlat, s.lat_count, s.dlst, s.lst_count = math.pi, 2, 2.0 * math.pi, 1
    s.time_t0, s.time_step, s.time_count = 0.0, DAY, 1
    s.sun_ra_epoch, s.sun_ra_rate = 0.0, 0.0
    s.log_rho = s.temperature = one
    return ka, dev, s


@dataclass(frozen=True, eq=False)
class ExponentialAtmosphere:
    """Piecewise exponential density rho = rho0_k exp(-(h - h0_k) / H_k) for h0_k <= h < h0_{k+1}.

    bands:     (h0 [m], rho0 [kg/m^3], H [m]) rows with ascending h0; default Vallado Table 8-4
               (``VALLADO_TABLE_8_4``, 0-1000 km). Below the first base the first band continues,
               above the last base the last band (Vallado's 1000 km row has no top).
    ellipsoid: the ellipsoid of the geodetic height h (default WGS84).
    Temperature (the speed of sound of aerodynamic tables): the U.S. Standard Atmosphere 1976 profile at
    h (``ussa1976_temperature``), whatever the bands.
    """

    bands: tuple = tuple((h * 1e3, rho, s * 1e3) for h, rho, s in VALLADO_TABLE_8_4)
    ellipsoid: object = WGS84

    def __post_init__(self):
        rows = np.asarray(self.bands, dtype=np.float64) if len(self.bands) else np.zeros((0, 3))
        if rows.ndim != 2 or rows.shape[1] != 3 or len(rows) < 1:
            raise ValueError(f"ExponentialAtmosphere.bands must be (h0 [m], rho0 [kg/m^3], H [m]) rows, "
                             f"at least one, got shape {rows.shape}")
        for k, (h0, rho0, scale) in enumerate(rows):
            _number(h0, f"ExponentialAtmosphere.bands[{k}].h0 [m]", -1e5, ALTITUDE_RANGE[1])
            _number(rho0, f"ExponentialAtmosphere.bands[{k}].rho0 [kg/m^3]", 0.0, 1e3, lo_open=True)
            _number(scale, f"ExponentialAtmosphere.bands[{k}].H [m]", 0.0, 1e7, lo_open=True)
        if np.any(np.diff(rows[:, 0]) <= 0.0):
            raise ValueError("ExponentialAtmosphere.bands: base altitudes h0 must be strictly ascending, got "
                             f"{rows[:, 0].tolist()}")
        object.__setattr__(self, "_rows", rows)
        object.__setattr__(self, "_structs", {})

    def density_at_altitude(self, h):
        """Density [kg/m^3] at geodetic height ``h`` [m] (array or scalar)."""
        h = np.asarray(h, dtype=np.float64)
        base, rho0, scale = self._rows.T
        k = np.clip(np.searchsorted(base, h, side="right") - 1, 0, len(base) - 1)
        return rho0[k] * np.exp(-(h - base[k]) / scale[k])

    def density(self, r_ecf, t=0.0):
        """Density [kg/m^3] at Earth-fixed positions ``r_ecf`` [m], shape (3,) or (N, 3); ``t`` [s]
        is accepted for a common signature and not used (the model is static)."""
        r, shape = _positions(r_ecf)
        return self.density_at_altitude(geodetic_bowring(r, self.ellipsoid)[1]).reshape(shape)

    def temperature_at(self, r_ecf, t=0.0):
        """Temperature [K] at Earth-fixed ``r_ecf`` [m]: the U.S. Standard Atmosphere 1976 profile at the
        geodetic height (NumPy twin of the device ``atmosphere_temperature`` for this kind)."""
        r, shape = _positions(r_ecf)
        return ussa1976_temperature(geodetic_bowring(r, self.ellipsoid)[1]).reshape(shape)

    def device_struct(self, device=None):
        """The ``Atmosphere`` struct of this model on ``device`` (Warp device or name; cached per device)."""
        key = _device_key(device)
        if key not in self._structs:
            ka, dev, s = _empty_struct(device, self.ellipsoid)
            _, (base, rho, scale) = _device_arrays(dev, *self._rows.T)
            s.kind = ids.ATMOSPHERE_EXPONENTIAL
            s.band_count = len(self._rows)
            s.band_base, s.band_rho, s.band_scale = base, rho, scale
            self._structs[key] = s
        return self._structs[key]


def no_atmosphere_struct(device=None, ellipsoid=WGS84):
    """An ``Atmosphere`` struct of kind none (density 0 everywhere) on ``device``."""
    return _empty_struct(device, ellipsoid)[2]


def _utc(epoch):
    if not isinstance(epoch, dt.datetime):
        raise TypeError(f"epoch must be a datetime.datetime (UTC), got {type(epoch).__name__}")
    if epoch.tzinfo is None:
        return epoch.replace(tzinfo=dt.timezone.utc)
    return epoch.astimezone(dt.timezone.utc)


def _per_day(value, name, lo, hi, days):
    """Per-day float64 array of length ``days`` from a scalar or a sequence, each in [lo, hi]."""
    values = np.atleast_1d(np.asarray(value, dtype=object))
    if values.ndim != 1 or (len(values) != 1 and len(values) != days):
        raise ValueError(f"{name} must be a number or one value per day ({days}), got {len(values)} values")
    out = np.array([_number(v, f"{name}[{k}]" if len(values) > 1 else name, lo, hi) for k, v in
                    enumerate(values)], dtype=np.float64)
    return np.broadcast_to(out, (days,)).copy()


def read_space_weather(path, epoch, days=None):
    """(f107, f107a, ap) per day from a CSV file with a header naming ``CSV_COLUMNS`` (date as
    YYYY-MM-DD, F10.7 and F10.7a [sfu], daily Ap), for ``days`` consecutive days from the epoch's UTC
    date (default: every consecutive day the file has from there). Errors name the file, line and column."""
    day0 = _utc(epoch).date()
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = [c.strip().lower() for c in next(reader, [])]
        missing = [c for c in CSV_COLUMNS if c not in header]
        if missing:
            raise ValueError(f"{path}: header must name the columns {', '.join(CSV_COLUMNS)}; missing "
                             f"{', '.join(missing)} (header: {header})")
        col = {c: header.index(c) for c in CSV_COLUMNS}
        rows = {}
        for line, row in enumerate(reader, start=2):
            if not row or not "".join(row).strip():
                continue
            try:
                date = dt.date.fromisoformat(row[col["date"]].strip())
            except (IndexError, ValueError):
                raise ValueError(f"{path}:{line}: column 'date' must be YYYY-MM-DD, got {row}") from None
            values = []
            for c, (lo, hi) in (("f107", F107_RANGE), ("f107a", F107_RANGE), ("ap", AP_RANGE)):
                cell = row[col[c]] if col[c] < len(row) else ""
                values.append(_number(cell.strip(), f"{path}:{line}: column '{c}'", lo, hi))
            rows[date] = values
    if day0 not in rows:
        raise ValueError(f"{path}: no row for the epoch's date {day0.isoformat()}")
    out = []
    while (days is None or len(out) < days) and day0 + dt.timedelta(days=len(out)) in rows:
        out.append(rows[day0 + dt.timedelta(days=len(out))])
    if days is not None and len(out) < days:
        missing = day0 + dt.timedelta(days=len(out))
        raise ValueError(f"{path}: {days} days asked from {day0.isoformat()}, no row for {missing.isoformat()}")
    return tuple(np.array(c, dtype=np.float64) for c in zip(*out))


def _axis(lo, hi, step, name):
    """Nodes lo, lo + step, ... covering hi (the last node at or above hi)."""
    step = _number(step, name, 0.0, hi - lo, lo_open=True)
    count = int(math.ceil((hi - lo) / step - 1e-9)) + 1
    return lo + step * np.arange(count), step


class MsisAtmosphere:
    """NRLMSIS 2.1 (``pymsis``) sampled onto a table: log density and temperature on geodetic altitude
    x geodetic latitude x local solar time, one table per time slot over whole UTC days from the
    epoch's date.

    epoch:            simulation epoch (t = 0), ``datetime`` in UTC (naive taken as UTC).
    f107, f107a, ap:  F10.7 of the previous day and its 81-day centred mean [sfu], in [60, 400], and
                      the daily Ap in [0, 400]: numbers, or one value per day (as pymsis takes them).
    days:             number of UTC days covered (default: the length of the per-day inputs, else 1).
    time_step:        time between tables [s] (default 3 h), shrunk to divide the day; slots run
                      from 00:00 UTC of the epoch's date to 00:00 after the last day, each sampled at
                      its own UT with the indices of its UTC day; the device interpolates linearly
                      in log density between slots (smooth in time for the integrator: a step in
                      F10.7 at midnight becomes a ramp over one slot; the first/last table holds
                      before/after). One slot per day (86400 s) loses NRLMSIS's UT/longitude terms
                      (up to 5 % at 400 km, docs/environment.md).
    altitude_min, altitude_max, altitude_step: geodetic altitude nodes [m] (default 0..1000 km by
                      10 km); outside them the log density continues along the end cell's line.
    latitude_step:    [rad] (default 5 deg), nodes from -90 to +90 deg (the step is shrunk to
                      divide 180 deg).
    lst_step:         local solar time step [s] (default 1 h), shrunk to divide the day; periodic.
    earth:            the simulation's Earth rotation (default ``Earth.at_epoch(epoch)``): it fixes
                      the mean Sun's right ascension in the frame of theta.
    Local solar time is NRLMSIS's mean local time UT + lon / 15 h: each slot is sampled at its UT
    with the longitude that gives each LST node.
    """

    def __init__(self, epoch, *, f107, f107a, ap, days=None, altitude_min=0.0, altitude_max=1.0e6,
                 altitude_step=1.0e4, latitude_step=math.radians(5.0), lst_step=3600.0, time_step=10800.0,
                 earth=None):
        self.epoch = _utc(epoch)
        if days is None:
            days = max(np.size(f107), np.size(f107a), np.size(ap), 1)
        self.days = int(_number(days, "MsisAtmosphere.days", 1, MAX_DAYS))
        self.f107 = _per_day(f107, "MsisAtmosphere.f107 [sfu]", *F107_RANGE, self.days)
        self.f107a = _per_day(f107a, "MsisAtmosphere.f107a [sfu]", *F107_RANGE, self.days)
        self.ap = _per_day(ap, "MsisAtmosphere.ap", *AP_RANGE, self.days)
        lo = _number(altitude_min, "MsisAtmosphere.altitude_min [m]", *ALTITUDE_RANGE)
        hi = _number(altitude_max, "MsisAtmosphere.altitude_max [m]", lo, ALTITUDE_RANGE[1], lo_open=True)
        self.altitudes, self.altitude_step = _axis(lo, hi, altitude_step, "MsisAtmosphere.altitude_step [m]")
        _number(latitude_step, "MsisAtmosphere.latitude_step [rad]", 0.0, math.pi, lo_open=True)
        lat_count = max(int(round(math.pi / latitude_step)), 1) + 1
        self.latitudes = np.linspace(-0.5 * math.pi, 0.5 * math.pi, lat_count)
        _number(lst_step, "MsisAtmosphere.lst_step [s]", 0.0, DAY, lo_open=True)
        self.lst_count = max(int(round(DAY / lst_step)), 1)
        self.earth = Earth.at_epoch(self.epoch) if earth is None else earth
        if not isinstance(self.earth, Earth):
            raise TypeError(f"MsisAtmosphere.earth must be an avid_warp.Earth, got {type(earth).__name__}")
        _number(time_step, "MsisAtmosphere.time_step [s]", 0.0, DAY, lo_open=True)
        self.time_step = DAY / max(int(round(DAY / time_step)), 1)
        self.time_count = int(round(self.days * DAY / self.time_step)) + 1
        midnight = dt.datetime.combine(self.epoch.date(), dt.time(), tzinfo=dt.timezone.utc)
        self.time_t0 = (midnight - self.epoch).total_seconds()
        ut_epoch = (self.epoch - midnight).total_seconds()
        # LST angle = theta + lon - ra_sun + pi equals 2 pi (UT / day) + lon at t = 0
        self.sun_ra_epoch = (self.earth.theta_epoch - 2.0 * math.pi * ut_epoch / DAY - math.pi) % (2.0 * math.pi)
        self.sun_ra_rate = SUN_RA_RATE
        self.log_rho, self.temperature = self._sample()
        self._structs = {}

    @classmethod
    def from_csv(cls, path, epoch, *, days=None, **grid):
        """Model with F10.7, F10.7a and Ap per day read from a CSV file (``read_space_weather``)."""
        f107, f107a, ap = read_space_weather(path, epoch, days)
        return cls(epoch, f107=f107, f107a=f107a, ap=ap, days=len(f107), **grid)

    @property
    def table_bytes(self):
        """Device memory of the two tables (log density, temperature) [bytes]."""
        return 2 * self.log_rho.nbytes

    def _dates(self, times):
        """numpy datetime64[us] of simulation times ``times`` [s]."""
        base = np.datetime64(self.epoch.replace(tzinfo=None), "us")
        return base + np.round(np.asarray(times, dtype=np.float64) * 1e6).astype("timedelta64[us]")

    def _msis(self, dates, lons_deg, lats_deg, alts_m, day_index):
        from pymsis import msis  # lazy: pymsis loads its Fortran library (only to sample or compare)

        d = np.asarray(day_index)
        aps = np.repeat(self.ap[d][..., None], 7, axis=-1).reshape(-1, 7)
        return msis.calculate(dates, lons_deg, lats_deg, np.asarray(alts_m) / 1e3, self.f107[d].reshape(-1),
                              self.f107a[d].reshape(-1), aps, version=2.1)

    def _day_of(self, t):
        """Index of the UTC day (of the per-day inputs) holding simulation time ``t`` [s], clipped."""
        return np.clip(np.floor((np.asarray(t) - self.time_t0) / DAY).astype(int), 0, self.days - 1)

    def _sample(self):
        lst_hours = np.arange(self.lst_count) * (24.0 / self.lst_count)
        shape = (self.time_count, len(self.altitudes), len(self.latitudes), self.lst_count)
        log_rho, temperature = np.empty(shape), np.empty(shape)
        for k in range(self.time_count):
            t = self.time_t0 + k * self.time_step
            ut_hours = (k * self.time_step % DAY) / 3600.0
            lons = (15.0 * (lst_hours - ut_hours)) % 360.0  # LST = UT + lon / 15 h
            out = self._msis(self._dates([t]), lons, np.degrees(self.latitudes), self.altitudes,
                             [self._day_of(t)])
            out = np.asarray(out, dtype=np.float64).reshape(self.lst_count, len(self.latitudes),
                                                            len(self.altitudes), 11)
            log_rho[k] = np.log(out[..., 0]).transpose(2, 1, 0)
            temperature[k] = out[..., 10].transpose(2, 1, 0)
        if not np.all(np.isfinite(log_rho)):
            raise ValueError("MsisAtmosphere: pymsis returned non-positive densities on the grid "
                             f"(altitudes {self.altitudes[0]:g}..{self.altitudes[-1]:g} m)")
        return log_rho, temperature

    def msis_density(self, r_ecf, t=0.0):
        """Density [kg/m^3] straight from ``pymsis`` at ``r_ecf`` [m] and times ``t`` [s] (the
        reference the table is measured against), with the indices of the UTC day of each time."""
        r, shape = _positions(r_ecf)
        t = np.broadcast_to(np.asarray(t, dtype=np.float64), shape).reshape(-1)
        lla = ecf_to_geodetic_position(r, WGS84)
        day = self._day_of(t)
        # pymsis takes UT and the geographic (ECF) longitude: no inertial angle enters
        out = self._msis(self._dates(t), np.degrees(lla[:, 1]), np.degrees(lla[:, 0]), lla[:, 2], day)
        return np.asarray(out[:, 0], dtype=np.float64).reshape(shape)

    def _lookup(self, values, r_ecf, t, extrapolate):
        """NumPy twin of ``kernels.atmosphere.table_lookup``."""
        r, shape = _positions(r_ecf)
        t = np.broadcast_to(np.asarray(t, dtype=np.float64), shape).reshape(-1)
        lat, h = geodetic_bowring(r, WGS84)
        theta = self.earth.rotation_angle(t)
        xh = (h - self.altitudes[0]) / self.altitude_step
        xlat = (lat + 0.5 * math.pi) / (self.latitudes[1] - self.latitudes[0])
        angle = (theta + np.arctan2(r[:, 1], r[:, 0]) - (self.sun_ra_epoch + self.sun_ra_rate * t) + math.pi) % (2.0 * math.pi)
        xlst = angle / (2.0 * math.pi / self.lst_count)
        xd = np.clip((t - self.time_t0) / self.time_step, 0.0, self.time_count - 1)
        d0 = np.minimum(np.floor(xd).astype(int), self.time_count - 1)
        fd = xd - d0
        ih = np.clip(np.floor(xh).astype(int), 0, len(self.altitudes) - 2)
        fh = xh - ih if extrapolate else np.clip(xh - ih, 0.0, 1.0)
        ilat = np.clip(np.floor(xlat).astype(int), 0, len(self.latitudes) - 2)
        flat = np.clip(xlat - ilat, 0.0, 1.0)
        il0 = np.floor(xlst).astype(int)
        fl = xlst - il0
        il0 %= self.lst_count
        il1 = (il0 + 1) % self.lst_count

        def trilinear(day):
            out = np.zeros(len(r))
            for a, wa in ((0, 1.0 - fh), (1, fh)):
                for b, wb in ((0, 1.0 - flat), (1, flat)):
                    v0 = values[day, ih + a, ilat + b, il0]
                    v1 = values[day, ih + a, ilat + b, il1]
                    out += wa * wb * (v0 + fl * (v1 - v0))
            return out

        out = trilinear(d0)
        later = fd > 0.0
        if np.any(later):
            out[later] += fd[later] * (trilinear(np.minimum(d0 + 1, self.time_count - 1))[later] - out[later])
        return out.reshape(shape)

    def density(self, r_ecf, t=0.0):
        """Density [kg/m^3] of the table at Earth-fixed ``r_ecf`` [m], shape (3,) or (N, 3), and
        simulation times ``t`` [s] (NumPy twin of the device ``atmosphere_density``)."""
        return np.exp(self._lookup(self.log_rho, r_ecf, t, True))

    def temperature_at(self, r_ecf, t=0.0):
        """Temperature [K] of the table at ``r_ecf`` [m] and times ``t`` [s] (held at the end nodes)."""
        return self._lookup(self.temperature, r_ecf, t, False)

    def device_struct(self, device=None):
        """The ``Atmosphere`` struct of this table on ``device`` (cached per device)."""
        key = _device_key(device)
        if key in self._structs:
            return self._structs[key]
        ka, dev, s = _empty_struct(device, WGS84)
        _, (log_rho, temperature) = _device_arrays(dev, self.log_rho.reshape(-1), self.temperature.reshape(-1))
        s.kind = ids.ATMOSPHERE_TABLE
        s.h_min, s.dh, s.h_count = float(self.altitudes[0]), float(self.altitude_step), len(self.altitudes)
        s.dlat, s.lat_count = float(self.latitudes[1] - self.latitudes[0]), len(self.latitudes)
        s.dlst, s.lst_count = 2.0 * math.pi / self.lst_count, self.lst_count
        s.time_t0, s.time_step, s.time_count = float(self.time_t0), float(self.time_step), self.time_count
        s.sun_ra_epoch, s.sun_ra_rate = float(self.sun_ra_epoch), float(self.sun_ra_rate)
        s.log_rho, s.temperature = log_rho, temperature
        self._structs[key] = s
        return s
