"""Sensor views: what a ground site sees of each object at each time (issue 17, item 3).

A ``SensorSite`` is a geodetic point (lat, lon [rad], h [m] on WGS84) with an elevation mask and an
optional array face (boresight orientation in the site's ENU frame, half-angle limits in direction
cosines). ``sensor_view`` takes Earth-fixed states of objects, any leading shape (..., 3) (e.g. (T, N, 3)),
and returns a dict of arrays of shape (...):

    range [m], azimuth [rad] in [0, 2 pi) from north toward east, elevation [rad] above the geodetic
    horizontal plane (pymap3d's AER), range_rate [m/s], azimuth_rate, elevation_rate [rad/s]
    (analytic, from the ENU relative state; the site is fixed in ECF);
    with a face: u, v (direction cosines along the face's x, y axes), u_rate, v_rate [1/s];
    flags: visible_horizon (elevation >= mask), in_fov (in front of the face and |u| <= fov_u,
    |v| <= fov_v; True for a site without a face), sunlit (with a Sun position: the object sees part of
    the solar disk, shadow model ``shadow``), visible (all the flags);
    sun_fraction (visible fraction of the solar disk, NaN without a Sun position);
    with the attitude: los_body (..., 3) the unit line of sight object -> site in body axes, and its
    aspect_azimuth = atan2(y, x) in (-pi, pi], aspect_elevation = asin(z) [rad] (body axes).

Never an exception for geometry: values that do not exist are NaN (azimuth and its rate at the
zenith, where the horizontal range is 0; the elevation rate there too, since the elevation peaks with
a kink; u, v and their rates behind the face (z_face <= 0); every angle and rate at range 0 (the range is 0);
everything for NaN inputs,
e.g. the padded rows of objects that do not exist yet), and their flags are False. The functions of
``avid_warp.coords.convert`` (RAE, RUV) still raise at those points; this module does not.

Rates, with p = (e, n, u) and w = dp/dt the ENU relative position and velocity, rho = hypot(e, n):
    range_rate = p . w / |p|,  az_rate = (n w_e - e w_n) / rho^2,
    el_rate = (w_u rho^2 - u (e w_e + n w_n)) / (rho |p|^2),  u_rate = (w_x - u range_rate) / |p| (face).

Face axes built from a boresight (az, el): z = boresight, x = horizontal, to the right of the
boresight (toward increasing azimuth: east for a boresight looking north), y = z x x (in the
boresight's vertical plane, pointing down, toward lower elevation). A quaternion face -> ENU
(x, y, z, w) sets any other orientation.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from ..attitude import quat_to_matrix
from ..environment.ephemeris import body_positions
from ..environment.radiation import SHADOW_MODELS, shadow_factor
from ..frames import Earth, ecf_from_eci
from .cartesian import enu_axes
from .geodetic import WGS84, geodetic_to_ecf_position

ZENITH_TOL = 1e-12
"""Horizontal range / range [-] at or below which the azimuth (and the rates) are undefined (NaN)."""
FACE_AXES_TOL = 1e-9
"""Largest accepted |M^T M - I| entry of the face -> ENU rotation [-]."""


def _finite(value, name, lo=-math.inf, hi=math.inf):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"SensorSite.{name} must be a number in [{lo:g}, {hi:g}], got {value!r}") from None
    if not math.isfinite(x) or x < lo or x > hi:
        raise ValueError(f"SensorSite.{name} must be a finite number in [{lo:g}, {hi:g}], got {value!r}")
    return x


def face_from_boresight(az, el):
    """Rotation face -> ENU (3, 3) of a boresight at azimuth ``az``, elevation ``el`` [rad]:
    z = boresight, x = horizontal to its right, y = z x x (module docstring)."""
    sa, ca, se, ce = math.sin(az), math.cos(az), math.sin(el), math.cos(el)
    z = np.array([ce * sa, ce * ca, se])
    x = np.array([ca, -sa, 0.0])
    return np.stack([x, np.cross(z, x), z], axis=-1)


def _face_matrix(face):
    """Rotation face -> ENU (3, 3) from a quaternion (4,) face -> ENU or a boresight (az, el) [rad]."""
    arr = np.asarray(face, dtype=np.float64)
    if arr.shape == (2,) and np.all(np.isfinite(arr)):
        if abs(arr[1]) > 0.5 * np.pi:
            raise ValueError(f"SensorSite.face boresight elevation must be in [-pi/2, pi/2] rad, got {arr[1]!r}")
        return face_from_boresight(arr[0], arr[1])
    if arr.shape == (4,) and np.all(np.isfinite(arr)) and abs(np.linalg.norm(arr) - 1.0) < 1e-6:
        return quat_to_matrix(arr / np.linalg.norm(arr))
    if arr.shape == (3, 3) and np.all(np.isfinite(arr)):
        off = np.max(np.abs(arr.T @ arr - np.eye(3)))
        if off <= FACE_AXES_TOL and np.linalg.det(arr) > 0.0:
            return arr.copy()
    raise ValueError("SensorSite.face must be a unit quaternion face -> ENU (x, y, z, w), a boresight (az, el) "
                     f"[rad] or a rotation matrix face -> ENU (3, 3), got {face!r}")


@dataclass(frozen=True, eq=False)
class SensorSite:
    """A ground sensor.

    lat, lon: geodetic latitude [-pi/2, pi/2] and longitude [rad] (WGS84); h: height [m] above it.
    elevation_mask: lowest elevation seen [rad], in [-pi/2, pi/2] (0: the geodetic horizon).
    face: None (no array face: in_fov is always True), a unit quaternion face -> ENU (x, y, z, w), a
          boresight (az, el) [rad] or a rotation matrix face -> ENU (3, 3); the face's z is the boresight.
    fov_u, fov_v: half-angle limits of the field of view in direction cosines, |u| <= fov_u, |v| <= fov_v,
          in (0, 1]; None: no limit (the half-space in front of the face). Need a face.
    name: label.
    """

    lat: float
    lon: float
    h: float = 0.0
    elevation_mask: float = 0.0
    face: object = None
    fov_u: object = None
    fov_v: object = None
    name: str = ""
    m_face_to_enu: object = field(init=False, repr=False)

    def __post_init__(self):
        half = 0.5 * np.pi
        object.__setattr__(self, "lat", _finite(self.lat, "lat", -half, half))
        object.__setattr__(self, "lon", _finite(self.lon, "lon"))
        object.__setattr__(self, "h", _finite(self.h, "h", -1e5, 1e8))
        object.__setattr__(self, "elevation_mask", _finite(self.elevation_mask, "elevation_mask", -half, half))
        object.__setattr__(self, "m_face_to_enu", None if self.face is None else _face_matrix(self.face))
        for name in ("fov_u", "fov_v"):
            value = getattr(self, name)
            if value is not None:
                if self.face is None:
                    raise ValueError(f"SensorSite.{name} needs a face (face=None has no field of view), got {value!r}")
                x = _finite(value, name, 0.0, 1.0)
                if x == 0.0:
                    raise ValueError(f"SensorSite.{name} must be in (0, 1], got {value!r}")
                object.__setattr__(self, name, x)

    @property
    def r_ecf(self):
        """Site position in ECF [m], shape (3,)."""
        return geodetic_to_ecf_position(np.array([[self.lat, self.lon, self.h]]), WGS84)[0]

    @property
    def m_enu_to_ecf(self):
        """Rotation ENU -> ECF (3, 3): columns east, north, up."""
        return enu_axes(self.lat, self.lon)


def _states(r_ecf, v_ecf):
    r = np.asarray(r_ecf, dtype=np.float64)
    v = np.asarray(v_ecf, dtype=np.float64)
    if r.shape[-1:] != (3,) or v.shape != r.shape:
        raise ValueError(f"r_ecf and v_ecf must have the same shape (..., 3), got {r.shape} and {v.shape}")
    return r, v


def _safe_div(num, den, ok):
    """num / den where ok, NaN elsewhere (no warnings)."""
    out = np.full(np.broadcast(num, den).shape, np.nan)
    np.divide(num, den, out=out, where=ok)
    return out


def _rae(p, w):
    """Range, azimuth, elevation and their rates of ENU relative positions p and velocities w (..., 3)."""
    e, n, u = p[..., 0], p[..., 1], p[..., 2]
    we, wn, wu = w[..., 0], w[..., 1], w[..., 2]
    rng = np.linalg.norm(p, axis=-1)
    rho = np.hypot(e, n)
    has_range = rng > 0.0
    has_az = rho > ZENITH_TOL * rng
    out = {"range": rng}
    out["range_rate"] = _safe_div(np.sum(p * w, axis=-1), rng, has_range)
    out["azimuth"] = np.where(has_az, np.mod(np.arctan2(e, n), 2.0 * np.pi), np.nan)
    out["elevation"] = np.where(has_range, np.arctan2(u, rho), np.nan)
    out["azimuth_rate"] = _safe_div(n * we - e * wn, rho * rho, has_az)
    out["elevation_rate"] = _safe_div(wu * rho * rho - u * (e * we + n * wn), rho * rng * rng, has_az)
    return out


def _ruv(site, p, w, rng, range_rate):
    """u, v, their rates and the field-of-view flag of ENU relative states p, w (face frame of ``site``)."""
    m = site.m_face_to_enu
    pf, wf = p @ m, w @ m
    front = pf[..., 2] > 0.0
    out = {}
    for k, name in enumerate(("u", "v")):
        c = _safe_div(pf[..., k], rng, front)
        out[name] = c
        out[name + "_rate"] = np.where(front, (wf[..., k] - c * range_rate) / np.where(front, rng, 1.0), np.nan)
    inside = front
    for name in ("u", "v"):
        limit = getattr(site, "fov_" + name)
        if limit is not None:
            inside = inside & (np.abs(np.nan_to_num(out[name], nan=2.0)) <= limit)
    out["in_fov"] = inside
    return out


def _aspect(m_body_to_ecf, r_site, r):
    """Unit line of sight object -> site in body axes (..., 3) and its azimuth, elevation [rad]."""
    d = r_site - r
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    d = _safe_div(d, norm, norm > 0.0)
    los = np.einsum("...ji,...j->...i", m_body_to_ecf, d)
    return {"los_body": los, "aspect_azimuth": np.arctan2(los[..., 1], los[..., 0]),
            "aspect_elevation": np.arcsin(np.clip(los[..., 2], -1.0, 1.0))}


def _body_matrices(q):
    """Rotations body -> frame (..., 3, 3) of quaternions (..., 4) (x, y, z, w), normalised; NaN stays NaN."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"q_body_to_ecf must have shape (..., 4) in (x, y, z, w) order, got {q.shape}")
    with np.errstate(invalid="ignore", divide="ignore"):
        return quat_to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))


def _view(site, r, v, m_body_to_ecf, sun_ecf, shadow):
    """sensor_view on checked arrays; m_body_to_ecf (..., 3, 3) or None, sun_ecf broadcastable or None."""
    r_site = site.r_ecf
    m_enu = site.m_enu_to_ecf
    p, w = (r - r_site) @ m_enu, v @ m_enu
    out = _rae(p, w)
    with np.errstate(invalid="ignore"):
        out["visible_horizon"] = np.nan_to_num(out["elevation"], nan=-np.inf) >= site.elevation_mask
    if site.m_face_to_enu is not None:
        out.update(_ruv(site, p, w, out["range"], out["range_rate"]))
    else:
        out["in_fov"] = np.isfinite(out["range"])
    visible = out["visible_horizon"] & out["in_fov"]
    if sun_ecf is not None:
        frac = _sun_fraction(r, sun_ecf, shadow)
        out["sun_fraction"] = frac
        out["sunlit"] = np.nan_to_num(frac, nan=0.0) > 0.0
        visible = visible & out["sunlit"]
    else:
        out["sun_fraction"] = np.full(r.shape[:-1], np.nan)
    out["visible"] = visible
    if m_body_to_ecf is not None:
        out.update(_aspect(m_body_to_ecf, r_site, r))
    return out


def _sun_fraction(r, sun_ecf, shadow):
    """Visible fraction of the solar disk [0, 1] at ECF positions r (..., 3); NaN for NaN positions."""
    if shadow not in SHADOW_MODELS:
        raise ValueError(f"shadow must be one of {SHADOW_MODELS}, got {shadow!r}")
    sun = np.broadcast_to(np.asarray(sun_ecf, dtype=np.float64), r.shape)
    flat_r, flat_s = r.reshape(-1, 3), sun.reshape(-1, 3)
    ok = np.all(np.isfinite(flat_r), axis=1) & np.all(np.isfinite(flat_s), axis=1)
    frac = np.full(len(flat_r), np.nan)
    if np.any(ok):
        frac[ok] = shadow_factor(flat_r[ok], flat_s[ok], shadow)
    return frac.reshape(r.shape[:-1])


def sensor_view(site, r_ecf, v_ecf, *, q_body_to_ecf=None, t=None, sun_ecf=None, epoch=None, earth=None,
                shadow="conical"):
    """What ``site`` sees of objects at ECF positions ``r_ecf`` [m] with ECF velocities ``v_ecf`` [m/s].

    r_ecf, v_ecf: (..., 3), e.g. (T, N, 3). q_body_to_ecf: (..., 4) quaternions body -> ECF (x, y, z, w)
    for the aspect angles. sun_ecf: geocentric Sun in ECF [m], broadcastable to (..., 3), for the sunlit
    flag; without it, ``epoch`` (UTC datetime of t = 0), ``t`` [s] (broadcastable to r_ecf.shape[:-1],
    e.g. (T, 1)) and ``earth`` (``avid_warp.Earth``, default ``Earth()``) give it from the analytic
    ephemeris; with none of them there is no ``sunlit`` key and ``visible`` leaves it out. shadow:
    "conical" (umbra and penumbra: sunlit while any part of the disk shows) or "cylindrical"
    (avid_warp.environment.shadow_factor, spherical Earth of the WGS84 equatorial radius).
    Returns the dict of the module docstring, each value of shape r_ecf.shape[:-1] (los_body (..., 3)).
    """
    if not isinstance(site, SensorSite):
        raise TypeError(f"site must be a SensorSite, got {type(site).__name__}")
    r, v = _states(r_ecf, v_ecf)
    m_body = None if q_body_to_ecf is None else _body_matrices(q_body_to_ecf)
    if m_body is not None and m_body.shape[:-2] != r.shape[:-1]:
        raise ValueError(f"q_body_to_ecf must have shape {r.shape[:-1] + (4,)}, got {m_body.shape[:-2] + (4,)}")
    if sun_ecf is None and epoch is not None:
        if t is None:
            raise ValueError("t [s] is required with epoch (the Sun's position at each time), got None")
        sun_ecf = _sun_ecf(epoch, t, r.shape[:-1], earth if earth is not None else Earth())
    return _view(site, r, v, m_body, sun_ecf, shadow)


def _sun_ecf(epoch, t, shape, earth):
    """Geocentric Sun in ECF [m], shape ``shape`` + (3,), at times ``t`` [s] broadcast to ``shape``."""
    t = np.broadcast_to(np.asarray(t, dtype=np.float64), shape).reshape(-1)
    times, inverse = np.unique(t, return_inverse=True)
    sun_eci = body_positions(epoch, times, "sun", "analytic")
    sun = np.stack([ecf_from_eci(earth, tk, s)[0] for tk, s in zip(times, sun_eci)]) if len(times) else sun_eci
    return sun[inverse.reshape(-1)].reshape(shape + (3,))


def trajectory_views(traj, site, *, earth=None, epoch=None, shadow="conical"):
    """``sensor_view`` of every object of ``traj`` (an ``avid_warp.Trajectory``) at every output time.

    An ECI trajectory is turned into ECF with ``earth`` (the simulation's ``avid_warp.Earth``; default
    ``Earth()``) at each time; its attitude q (body -> sim frame) gives the aspect angles. With ``epoch``
    (the simulation's UTC epoch) the analytic Sun gives the sunlit flag. Objects not active at a time
    (or not yet spawned) are NaN with False flags. Returns the dict with (T, N) arrays (los_body (T, N, 3)).
    """
    earth = earth if earth is not None else Earth()
    t = np.asarray(traj.t, dtype=np.float64)
    r, v, q = (np.asarray(traj[name], dtype=np.float64) for name in ("position", "velocity", "q"))
    if r.ndim != 3 or r.shape[0] != t.shape[0]:
        raise ValueError(f"traj.position must have shape (T, N, 3) with T = {t.shape[0]}, got {r.shape}")
    m_body = _body_matrices(q)
    if str(traj.frame).upper() == "ECI":
        r, v, m_body = _eci_to_ecf(earth, t, r, v, m_body)
    elif str(traj.frame).upper() != "ECF":
        raise ValueError(f"traj.frame must be 'ECI' or 'ECF', got {traj.frame!r}")
    active = np.asarray(traj.active, dtype=bool)
    if active.shape == r.shape[:-1]:
        r = np.where(active[..., None], r, np.nan)
    sun = None if epoch is None else _sun_ecf(epoch, t[:, None], r.shape[:-1], earth)
    return _view(site, r, v, m_body, sun, shadow)


def _eci_to_ecf(earth, t, r, v, m_body):
    """ECI states (T, N, 3) and body -> ECI rotations (T, N, 3, 3) -> ECF at the times t (T,)."""
    r_f, v_f = np.empty_like(r), np.empty_like(v)
    for k, tk in enumerate(t):
        r_f[k], v_f[k], _ = ecf_from_eci(earth, tk, r[k], v[k])
    m_eci_to_ecf = np.swapaxes(earth.ecf_to_eci_matrix(t), -1, -2)  # (T, 3, 3)
    return r_f, v_f, np.einsum("tij,tnjk->tnik", m_eci_to_ecf, m_body)
