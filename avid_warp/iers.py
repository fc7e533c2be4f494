"""IERS-conformant frames on the host: GCRF <-> ITRF (IAU 2006/2000A, CIO based) and TEME, via pyerfa.

GCRF -> ITRF is r_itrf = W(xp, yp, s') R3(ERA) Q(X + dX, Y + dY, s) r_gcrf (IERS Conventions 2010,
ch. 5): Q the celestial-to-intermediate matrix of IAU 2006/2000A precession-nutation (erfa.xys06a)
with the observed celestial pole offsets dX, dY added, ERA the Earth rotation angle of UT1 =
UTC + (UT1 - UTC) (erfa.era00), W the polar motion with the TIO locator s' (erfa.pom00, erfa.sp00).
TEME (the frame of SGP4 and TLEs, Vallado et al. 2006, AIAA 2006-6753) is r_itrf = W(xp, yp, 0)
R3(GMST82(UT1)) r_teme (TEME -> PEF -> ITRF), the route astropy takes too.

Velocities use the time derivative of the whole matrix: v_itrf = M v_gcrf + dM/dt r_gcrf. The
Earth-rotation part is analytic, dERA/dt = 2 pi 1.00273781191135448 / 86400 (1 + d(UT1-UTC)/dt)
[rad/s] with d(UT1-UTC)/dt the slope of the interpolated EOP (this is the LOD correction:
-LOD/86400 within a day); ``lod=False`` takes the nominal rate. The slow parts (precession-nutation,
~3e-12 rad/s, 2e-5 m/s at LEO; polar motion, ~2e-6 m/s) are differentiated by central differences.

Earth orientation parameters (EOP) come from an IERS finals2000A file (``EarthOrientation``); a
snapshot ships in ``assets/iers/`` (``EarthOrientation.default()``), and the environment variable
``AVID_WARP_IERS_FINALS`` or ``EarthOrientation.from_finals(path)`` points to a newer one.

Times are UTC: a ``datetime`` (naive taken as UTC), a ``numpy.datetime64`` or a sequence/array of
them. The simulation's own ECI/ECF (``avid_warp.frames``) remain the simple rotation about z.
"""

from dataclasses import dataclass
import datetime as _dt
import math
import os
from typing import NamedTuple

import numpy as np

from ._paths import asset_path

SNAPSHOT = "iers/finals2000A_2020_2027.txt"
"""The shipped finals2000A slice (assets/): MJD 58849 (2020-01-01) .. 61749 (2027-12-10), measured
values to 2026-12-03 and Bulletin A predictions after; from astropy-iers-data 0.2026.12.14."""

ENV_FINALS = "AVID_WARP_IERS_FINALS"
"""Environment variable naming a finals2000A file to use instead of the snapshot."""

ERA_RATE = 2.0 * math.pi * 1.00273781191135448 / 86400.0
"""Nominal rate of the Earth rotation angle [rad per UT1 second] (IERS 2010 eq. 5.15)."""

_ARCSEC = math.pi / (180.0 * 3600.0)
_MJD0 = 2400000.5
_FD_STEP_S = 30.0  # central-difference step of the slow matrices [s]

# finals2000A fixed columns (1-based, inclusive, as in the IERS readme.finals2000A)
_COLS = {
    "mjd": (8, 15), "pm_flag": (17, 17), "xp_a": (19, 27), "yp_a": (38, 46),
    "ut1_flag": (58, 58), "ut1_a": (59, 68), "dx_a": (98, 106), "dy_a": (117, 125),
    "xp_b": (135, 144), "yp_b": (145, 154), "ut1_b": (155, 165), "dx_b": (166, 175), "dy_b": (176, 185),
}


class EopSample(NamedTuple):
    """Earth orientation interpolated at some UTC instants (arrays of their shape)."""

    xp: np.ndarray       # polar motion x [rad]
    yp: np.ndarray       # polar motion y [rad]
    ut1_utc: np.ndarray  # UT1 - UTC [s]
    dx: np.ndarray       # celestial pole offset dX w.r.t. IAU 2006/2000A [rad]
    dy: np.ndarray       # celestial pole offset dY [rad]
    ut1_utc_rate: np.ndarray  # d(UT1 - UTC)/dt [s/s] (= -LOD/86400 s within a day)


def _field(line, name):
    a, b = _COLS[name]
    return line[a - 1:b].strip()


def _number(text):
    return float(text) if text else math.nan


def _mjd_date(mjd):
    return (_dt.date(1858, 11, 17) + _dt.timedelta(days=float(mjd))).isoformat()


@dataclass(frozen=True, eq=False)
class EarthOrientation:
    """Daily Earth orientation parameters, interpolated linearly in UTC (as IERS and astropy do).

    mjd_utc: days of the table, MJD UTC at 0h [d], shape (n,), increasing.
    xp, yp:  polar motion [rad], shape (n,).
    ut1_utc: UT1 - UTC [s], shape (n,) (jumps by 1 s at leap seconds; interpolation removes the jump).
    dx, dy:  celestial pole offsets dX, dY w.r.t. IAU 2006/2000A [rad], shape (n,).
    predicted_from: first MJD whose values are Bulletin A predictions (flag 'P'); nan if none.
    source: where the values came from (a path or a description).
    """

    mjd_utc: np.ndarray
    xp: np.ndarray
    yp: np.ndarray
    ut1_utc: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    predicted_from: float = math.nan
    source: str = ""

    def __post_init__(self):
        n = np.shape(self.mjd_utc)
        for field in ("mjd_utc", "xp", "yp", "ut1_utc", "dx", "dy"):
            value = np.asarray(getattr(self, field), dtype=np.float64)
            if value.ndim != 1 or value.shape != n or not np.all(np.isfinite(value)):
                raise ValueError(f"EarthOrientation.{field} must be finite, shape {n}, got shape {value.shape}")
            object.__setattr__(self, field, value)
        if n[0] < 2 or np.any(np.diff(self.mjd_utc) <= 0):
            raise ValueError("EarthOrientation.mjd_utc must hold >= 2 strictly increasing days")

    @classmethod
    def from_finals(cls, path, *, prefer="B"):
        """Read an IERS finals2000A file (finals2000A.all / .data / .daily, fixed columns).

        Columns read (bytes, 1-based): MJD 8-15; Bulletin A PM-x 19-27, PM-y 38-46 [arcsec],
        UT1-UTC 59-68 [s], dX 98-106, dY 117-125 [mas]; Bulletin B PM-x 135-144, PM-y 145-154,
        UT1-UTC 155-165, dX 166-175, dY 176-185; flags 17 (PM) and 58 (UT1), 'I' or 'P'.
        ``prefer='B'`` (default, astropy's rule) takes the final Bulletin B values where a row has
        them and Bulletin A elsewhere; ``prefer='A'`` takes Bulletin A throughout. Rows without
        Bulletin A PM and UT1 (the file's blank tail) are dropped; dX, dY absent in the far
        prediction are taken as 0 (their size, <~0.5 mas, is ~1.5 cm at LEO).
        """
        if prefer not in ("A", "B"):
            raise ValueError(f"prefer must be 'A' or 'B', got {prefer!r}")
        rows, pred = [], math.nan
        with open(path, encoding="ascii") as f:
            for line in f:
                row = _finals_row(line.rstrip("\n"), prefer)
                if row is None:
                    continue
                if math.isnan(pred) and "P" in (_field(line, "pm_flag"), _field(line, "ut1_flag")):
                    pred = row[0]
                rows.append(row)
        if len(rows) < 2:
            raise ValueError(f"finals file {path!r} holds fewer than 2 rows with Bulletin A PM and UT1-UTC")
        table = np.array(rows, dtype=np.float64).T
        return cls(table[0], table[1] * _ARCSEC, table[2] * _ARCSEC, table[3],
                   table[4] * 1e-3 * _ARCSEC, table[5] * 1e-3 * _ARCSEC, predicted_from=pred, source=str(path))

    @classmethod
    def default(cls):
        """The file named by ``$AVID_WARP_IERS_FINALS`` if set, else the shipped snapshot."""
        path = os.environ.get(ENV_FINALS) or asset_path(SNAPSHOT)
        return _cached(path)

    @property
    def span(self):
        """(first, last) MJD UTC covered [d]."""
        return float(self.mjd_utc[0]), float(self.mjd_utc[-1])

    def _check_span(self, mjd):
        lo, hi = self.span
        bad = ~((mjd >= lo) & (mjd <= hi))
        if np.any(bad):
            first = float(np.asarray(mjd)[bad].flat[0])
            raise ValueError(
                f"mjd_utc {first!r} ({_mjd_date(first) if math.isfinite(first) else 'not finite'}) is outside "
                f"the Earth orientation data of {self.source or 'this table'}: MJD {lo:.0f} ({_mjd_date(lo)}) .. "
                f"{hi:.0f} ({_mjd_date(hi)}); point to a newer finals2000A file with EarthOrientation.from_finals "
                f"or ${ENV_FINALS}")

    def at(self, mjd_utc):
        """EOP at ``mjd_utc`` (MJD UTC [d], any shape), linear between the daily values.

        Raises ValueError naming the table's span for an instant outside it.
        """
        mjd = np.asarray(mjd_utc, dtype=np.float64)
        self._check_span(mjd)
        i = np.clip(np.searchsorted(self.mjd_utc, mjd, side="right") - 1, 0, len(self.mjd_utc) - 2)
        m0, m1 = self.mjd_utc[i], self.mjd_utc[i + 1]
        w = (mjd - m0) / (m1 - m0)

        def lerp(values):
            return values[i] + w * (values[i + 1] - values[i])

        du = self.ut1_utc[i + 1] - self.ut1_utc[i]
        du = du - np.round(du) * (np.abs(du) > 0.5)  # a leap second steps UT1-UTC by 1 s at the node
        ut1 = self.ut1_utc[i] + w * du
        rate = du / ((m1 - m0) * 86400.0)
        return EopSample(lerp(self.xp), lerp(self.yp), ut1, lerp(self.dx), lerp(self.dy), rate)


def _finals_row(line, prefer):
    """(mjd, xp ["], yp ["], ut1-utc [s], dX [mas], dY [mas]) of one finals line, or None if blank."""
    if len(line) < 68 or not _field(line, "ut1_a") or not _field(line, "xp_a"):
        return None
    vals = {k: _number(_field(line, k)) if len(line) >= _COLS[k][0] else math.nan
            for k in ("xp_a", "yp_a", "ut1_a", "dx_a", "dy_a", "xp_b", "yp_b", "ut1_b", "dx_b", "dy_b")}

    def pick(a, b):
        return b if prefer == "B" and math.isfinite(b) else a

    xp, yp = (vals["xp_b"], vals["yp_b"]) if prefer == "B" and math.isfinite(vals["xp_b"] + vals["yp_b"]) \
        else (vals["xp_a"], vals["yp_a"])
    dx, dy = (vals["dx_b"], vals["dy_b"]) if prefer == "B" and math.isfinite(vals["dx_b"] + vals["dy_b"]) \
        else (vals["dx_a"], vals["dy_a"])
    dx, dy = (0.0, 0.0) if not math.isfinite(dx + dy) else (dx, dy)
    return float(_field(line, "mjd")), xp, yp, pick(vals["ut1_a"], vals["ut1_b"]), dx, dy


_CACHE = {}


def _cached(path):
    key = (os.path.abspath(path), os.path.getmtime(path))
    if key not in _CACHE:
        _CACHE[key] = EarthOrientation.from_finals(path)
    return _CACHE[key]


# -- time ---------------------------------------------------------------------------------------


def utc_instants(t):
    """``t`` as a numpy datetime64[ns] array (UTC) of the same shape.

    ``t``: a datetime (naive = UTC, aware converted), a numpy.datetime64, or a sequence/array of
    them. UTC leap seconds (23:59:60) cannot be written this way.
    """
    arr = np.asarray(t)
    if arr.dtype.kind == "O" or isinstance(t, _dt.datetime):
        flat = [_as_datetime64(x) for x in arr.reshape(-1)]
        arr = np.array(flat, dtype="datetime64[ns]").reshape(arr.shape)
    elif arr.dtype.kind != "M":
        raise TypeError(f"t must be datetime(s) or numpy.datetime64 values (UTC), got dtype {arr.dtype}")
    return arr.astype("datetime64[ns]")


def utc_julian_dates(t):
    """(jd1, jd2) UTC quasi Julian dates (erfa's two-part form, jd1 the day's 0h) of ``t``.

    ``t`` as in ``utc_instants``; result shape that of ``t``; resolution 1 ns.
    """
    arr = utc_instants(t)
    day = arr.astype("datetime64[D]")
    mjd = (day - np.datetime64("1858-11-17", "D")).astype(np.float64)
    frac = (arr - day).astype("timedelta64[ns]").astype(np.float64) / 86400e9
    return mjd + _MJD0, frac


def _per_distinct_instant(fn, t, n_out):
    """Evaluate fn(unique instants) -> n_out arrays (k, 3, 3) once per distinct instant of ``t``."""
    arr = utc_instants(t)
    uniq, inverse = np.unique(arr.reshape(-1), return_inverse=True)
    outs = fn(uniq)
    return tuple(o[inverse.reshape(-1)].reshape(arr.shape + (3, 3)) for o in outs[:n_out])


def _as_datetime64(x):
    if isinstance(x, _dt.datetime):
        if x.tzinfo is not None:
            x = x.astimezone(_dt.timezone.utc).replace(tzinfo=None)
        return np.datetime64(x, "ns")
    if isinstance(x, np.datetime64):
        return x.astype("datetime64[ns]")
    raise TypeError(f"t must hold datetime or numpy.datetime64 values (UTC), got {type(x).__name__}")


def _scales(t, eop):
    """UTC, TT and UT1 two-part JDs and the EOP sample of ``t``."""
    import erfa  # lazy: pyerfa (a dependency) only when an IERS frame is used

    utc1, utc2 = utc_julian_dates(t)
    sample = (eop or EarthOrientation.default()).at(utc1 - _MJD0 + utc2)
    tai1, tai2 = erfa.utctai(utc1, utc2)
    tt1, tt2 = erfa.taitt(tai1, tai2)
    ut11, ut12 = erfa.utcut1(utc1, utc2, sample.ut1_utc)
    return (tt1, tt2), (ut11, ut12), sample


# -- matrices -----------------------------------------------------------------------------------


def _q_matrix(tt, sample, pole_offsets):
    """GCRF -> CIRS matrix Q (IAU 2006/2000A, X, Y plus dX, dY if ``pole_offsets``)."""
    import erfa  # lazy: pyerfa (a dependency) only when an IERS frame is used

    x, y, _ = erfa.xys06a(*tt)
    if pole_offsets:
        x, y = x + sample.dx, y + sample.dy
    return erfa.c2ixys(x, y, erfa.s06(tt[0], tt[1], x, y))


def _w_matrix(tt, sample, with_sp=True):
    """TIRS (or PEF) -> ITRF polar-motion matrix W (erfa.pom00); s' = 0 when not ``with_sp``."""
    import erfa  # lazy: pyerfa (a dependency) only when an IERS frame is used

    sp = erfa.sp00(*tt) if with_sp else np.zeros_like(tt[0])
    return erfa.pom00(sample.xp, sample.yp, sp)


def _r3(theta):
    """Frame rotation R3(theta) [[c, s, 0], [-s, c, 0], [0, 0, 1]] and its derivative d/dtheta."""
    c, s = np.cos(theta), np.sin(theta)
    z, o = np.zeros_like(c), np.ones_like(c)
    r = np.stack([np.stack([c, s, z], -1), np.stack([-s, c, z], -1), np.stack([z, z, o], -1)], -2)
    d = np.stack([np.stack([-s, c, z], -1), np.stack([-c, -s, z], -1), np.stack([z, z, z], -1)], -2)
    return r, d


def _shift(jd, seconds):
    return jd[0], jd[1] + seconds / 86400.0


def _slow_rate(fn, tt, sample, eop, t_mjd):
    """Central difference d fn / dt [1/s] of a slowly varying matrix fn(tt, sample)."""
    h = _FD_STEP_S
    fwd = eop.at(np.clip(t_mjd + h / 86400.0, *eop.span))
    back = eop.at(np.clip(t_mjd - h / 86400.0, *eop.span))
    return (fn(_shift(tt, h), fwd) - fn(_shift(tt, -h), back)) / (2.0 * h)


def _earth_angle_rate(sample, lod, base_rate):
    return base_rate * (1.0 + sample.ut1_utc_rate) if lod else base_rate * np.ones_like(sample.ut1_utc)


def gcrf_to_itrf_matrix(t, eop=None, *, pole_offsets=True, rate=False, lod=True):
    """Rotation M with r_itrf = M r_gcrf at UTC instants ``t``, shape t.shape + (3, 3).

    ``eop``: an EarthOrientation (default ``EarthOrientation.default()``). ``pole_offsets``: add the
    file's dX, dY to the IAU 2006/2000A pole (IERS-conformant; astropy leaves them out, ~1 cm at
    LEO). ``rate=True`` returns (M, dM/dt [1/s]); dM/dt uses dERA/dt = ERA_RATE (1 + d(UT1-UTC)/dt)
    (LOD-corrected; ``lod=False``: nominal ERA_RATE) plus the precession-nutation and polar-motion
    rates by central differences. Cost ~0.05 ms per distinct instant (0.17 ms with the rate); many
    states at one instant: pass one ``t``, it broadcasts.
    """
    eop = eop or EarthOrientation.default()
    out = _per_distinct_instant(lambda u: _gcrf_to_itrf(u, eop, pole_offsets, rate, lod), t, 2 if rate else 1)
    return out if rate else out[0]


def _gcrf_to_itrf(t, eop, pole_offsets, rate, lod):
    """(M,) or (M, dM/dt) at the datetime64 instants ``t`` (shape (k,)); see gcrf_to_itrf_matrix."""
    import erfa  # lazy: pyerfa (a dependency) only when an IERS frame is used

    tt, ut1, sample = _scales(t, eop)
    q = _q_matrix(tt, sample, pole_offsets)
    w = _w_matrix(tt, sample)
    r3, dr3 = _r3(erfa.era00(*ut1))
    m = w @ r3 @ q
    if not rate:
        return (m,)
    t_mjd = utc_julian_dates(t)
    t_mjd = t_mjd[0] - _MJD0 + t_mjd[1]
    dq = _slow_rate(lambda a, s: _q_matrix(a, s, pole_offsets), tt, sample, eop, t_mjd)
    dw = _slow_rate(_w_matrix, tt, sample, eop, t_mjd)
    omega = _earth_angle_rate(sample, lod, ERA_RATE)[..., None, None]
    return m, w @ (omega * dr3) @ q + dw @ r3 @ q + w @ r3 @ dq


def _gmst82_rate(ut1):
    """dGMST82/dt [rad per UT1 second] (derivative of the GMST 1982 polynomial, Aoki et al. 1982)."""
    tu = (ut1[0] - 2451545.0 + ut1[1]) / 36525.0
    ds_per_century = 8640184.812866 + 2.0 * 0.093104 * tu - 3.0 * 6.2e-6 * tu**2
    return 2.0 * math.pi / 86400.0 * (1.0 + ds_per_century / (36525.0 * 86400.0))


def teme_to_itrf_matrix(t, eop=None, *, rate=False, lod=True):
    """Rotation T with r_itrf = T r_teme = W(xp, yp, 0) R3(GMST82(UT1)) r_teme (Vallado et al. 2006).

    Shape t.shape + (3, 3); ``rate=True`` returns (T, dT/dt [1/s]) with the GMST82 rate times
    (1 + d(UT1-UTC)/dt) (``lod=False``: without that factor) and the polar-motion rate.
    """
    eop = eop or EarthOrientation.default()
    out = _per_distinct_instant(lambda u: _teme_to_itrf(u, eop, rate, lod), t, 2 if rate else 1)
    return out if rate else out[0]


def _teme_to_itrf(t, eop, rate, lod):
    """(T,) or (T, dT/dt) at the datetime64 instants ``t`` (shape (k,)); see teme_to_itrf_matrix."""
    import erfa  # lazy: pyerfa (a dependency) only when an IERS frame is used

    tt, ut1, sample = _scales(t, eop)
    w = _w_matrix(tt, sample, with_sp=False)
    r3, dr3 = _r3(erfa.gmst82(*ut1))
    m = w @ r3
    if not rate:
        return (m,)
    t_mjd = utc_julian_dates(t)
    t_mjd = t_mjd[0] - _MJD0 + t_mjd[1]
    dw = _slow_rate(lambda a, s: _w_matrix(a, s, with_sp=False), tt, sample, eop, t_mjd)
    omega = _earth_angle_rate(sample, lod, _gmst82_rate(ut1))[..., None, None]
    return m, w @ (omega * dr3) + dw @ r3


# -- vectors ------------------------------------------------------------------------------------


def _apply(m, dm, r, v):
    """(m r, m v + dm r) for vectors r, v of shape (..., 3); v may be None."""
    r = np.asarray(r, dtype=np.float64)
    if r.shape[-1:] != (3,):
        raise ValueError(f"r must have shape (..., 3), got {r.shape}")
    r_out = np.einsum("...ij,...j->...i", m, r)
    if v is None:
        return r_out, None
    v = np.asarray(v, dtype=np.float64)
    if v.shape != r.shape:
        raise ValueError(f"v must have the shape of r {r.shape}, got {v.shape}")
    return r_out, np.einsum("...ij,...j->...i", m, v) + np.einsum("...ij,...j->...i", dm, r)


def _transpose(m):
    return np.swapaxes(m, -1, -2)


def gcrf_to_itrf(r, v, t, eop=None, *, pole_offsets=True, lod=True):
    """GCRF position r [m] and velocity v [m/s] (shape (..., 3); v may be None) -> ITRF at UTC ``t``.

    ``t`` broadcasts against r's leading shape. Returns (r_itrf [m], v_itrf [m/s] or None).
    """
    m, dm = gcrf_to_itrf_matrix(t, eop, pole_offsets=pole_offsets, rate=True, lod=lod)
    return _apply(m, dm, r, v)


def itrf_to_gcrf(r, v, t, eop=None, *, pole_offsets=True, lod=True):
    """ITRF position r [m] and velocity v [m/s] -> GCRF at UTC ``t`` (inverse of ``gcrf_to_itrf``)."""
    m, dm = gcrf_to_itrf_matrix(t, eop, pole_offsets=pole_offsets, rate=True, lod=lod)
    return _apply(_transpose(m), _transpose(dm), r, v)


def teme_to_itrf(r, v, t, eop=None, *, lod=True):
    """TEME position r [m] and velocity v [m/s] (SGP4 output) -> ITRF at UTC ``t``."""
    m, dm = teme_to_itrf_matrix(t, eop, rate=True, lod=lod)
    return _apply(m, dm, r, v)


def _teme_to_gcrf_matrix(t, eop, pole_offsets, lod):
    """(G, dG/dt) with r_gcrf = G r_teme, G = M^T T."""
    m, dm = gcrf_to_itrf_matrix(t, eop, pole_offsets=pole_offsets, rate=True, lod=lod)
    tm, dtm = teme_to_itrf_matrix(t, eop, rate=True, lod=lod)
    return _transpose(m) @ tm, _transpose(dm) @ tm + _transpose(m) @ dtm


def teme_to_gcrf(r, v, t, eop=None, *, pole_offsets=True, lod=True):
    """TEME position r [m] and velocity v [m/s] -> GCRF at UTC ``t`` (through ITRF)."""
    g, dg = _teme_to_gcrf_matrix(t, eop or EarthOrientation.default(), pole_offsets, lod)
    return _apply(g, dg, r, v)


def gcrf_to_teme(r, v, t, eop=None, *, pole_offsets=True, lod=True):
    """GCRF position r [m] and velocity v [m/s] -> TEME at UTC ``t`` (inverse of ``teme_to_gcrf``)."""
    g, dg = _teme_to_gcrf_matrix(t, eop or EarthOrientation.default(), pole_offsets, lod)
    # d(G^T)/dt = (dG/dt)^T; G orthogonal so G^-1 = G^T
    return _apply(_transpose(g), _transpose(dg), r, v)
