"""Burns: a finite burn follows a thrust profile from its start time; an impulsive burn changes the
velocity at one instant. Directions are given in body axes or in a frame of the object's inertial
state: "inertial" (ECI axes), "RTN" (radial, transverse, normal: R along r, N along r x v, T = N x R)
or "VNB" (velocity, normal, binormal: V along v, N along r x v, B = V x N), all from the ECI position
and velocity (in an ECF run too)."""

import math

import numpy as np

from ..kernels import ids
from .profile import ISP_RANGE, ThrustProfile

FRAMES = ids.BURN_FRAMES
"""Accepted direction frames."""

MAX_DELTA_V = 2.0e4
"""Largest impulsive delta-v [m/s] accepted (a typo guard: Earth escape from LEO is 3.2 km/s)."""


def _frame(frame, key):
    if frame not in FRAMES:
        raise ValueError(f"{key} must be one of {', '.join(FRAMES)}, got {frame!r}")
    return frame


def _vector(value, key, *, unit=False, limit=None):
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{key} must be 3 numbers, got {value!r}") from None
    if x.shape != (3,) or not np.all(np.isfinite(x)):
        raise ValueError(f"{key} must be 3 finite numbers, got {value!r}")
    norm = float(np.linalg.norm(x))
    if unit:
        if norm == 0.0:
            raise ValueError(f"{key} must be a non-zero direction, got {value!r}")
        return x / norm
    if limit is not None and norm > limit:
        raise ValueError(f"{key} must have a norm <= {limit:g}, got {norm:g}")
    return x


def _isp(isp, key, required):
    if isp is None:
        if required:
            raise ValueError(f"{key} [s] is required (in [{ISP_RANGE[0]:g}, {ISP_RANGE[1]:g}])")
        return None
    if isinstance(isp, bool) or not isinstance(isp, (int, float, np.floating, np.integer)):
        raise TypeError(f"{key} must be a number [s], got {isp!r}")
    if not (math.isfinite(isp) and ISP_RANGE[0] <= isp <= ISP_RANGE[1]):
        raise ValueError(f"{key} must be in [{ISP_RANGE[0]:g}, {ISP_RANGE[1]:g}] s, got {isp!r}")
    return float(isp)


def _time(t, key):
    if t is None:
        return None
    if isinstance(t, bool) or not isinstance(t, (int, float, np.floating, np.integer)) or not math.isfinite(t):
        raise ValueError(f"{key} must be a finite time [s] (or None: the time of the event that triggers it), "
                         f"got {t!r}")
    return float(t)


class FiniteBurn:
    """A burn along ``profile`` from ``start`` [s] (None: when an event triggers it, ``at``).

    direction:         thrust direction (normalised) in ``frame`` ("body", "inertial", "RTN", "VNB").
    isp:               specific impulse [s] (required unless the profile gives its mass flow).
    thrust_point_body: where the thrust acts, from the centre of mass, body axes [m]: a line of action
                       off the centre of mass exerts point x F (a misaligned nozzle tumbles the body).
    """

    def __init__(self, profile, start=None, *, direction=(1.0, 0.0, 0.0), frame="body", isp=None,
                 thrust_point_body=(0.0, 0.0, 0.0)):
        if not isinstance(profile, ThrustProfile):
            raise TypeError(f"FiniteBurn.profile must be an avid_warp.propulsion.ThrustProfile, got "
                            f"{type(profile).__name__}")
        self.profile = profile
        self.start = _time(start, "FiniteBurn.start")
        self.frame = _frame(frame, "FiniteBurn.frame")
        self.direction = _vector(direction, "FiniteBurn.direction", unit=True)
        self.isp = _isp(isp, "FiniteBurn.isp", profile.mass_flow is None)
        self.thrust_point_body = _vector(thrust_point_body, "FiniteBurn.thrust_point_body", limit=1.0e4)

    kind = "finite"

    def at(self, start):
        """This burn starting at ``start`` [s]."""
        return FiniteBurn(self.profile, start, direction=self.direction, frame=self.frame, isp=self.isp,
                          thrust_point_body=self.thrust_point_body)

    @property
    def duration(self):
        return self.profile.duration

    def __repr__(self):
        return f"FiniteBurn({self.profile!r}, start={self.start}, frame={self.frame!r}, isp={self.isp})"


class ImpulsiveBurn:
    """An instantaneous velocity change ``delta_v`` [m/s] (components in ``frame``) at ``time`` [s]
    (None: when an event triggers it), using propellant by the rocket equation with ``isp`` [s]."""

    def __init__(self, delta_v, time=None, *, frame="VNB", isp):
        self.delta_v = _vector(delta_v, "ImpulsiveBurn.delta_v", limit=MAX_DELTA_V)
        self.start = _time(time, "ImpulsiveBurn.time")
        self.frame = _frame(frame, "ImpulsiveBurn.frame")
        self.isp = _isp(isp, "ImpulsiveBurn.isp", True)

    kind = "impulse"
    duration = 0.0

    def at(self, time):
        """This burn at ``time`` [s]."""
        return ImpulsiveBurn(self.delta_v, time, frame=self.frame, isp=self.isp)

    def __repr__(self):
        return f"ImpulsiveBurn({self.delta_v.tolist()} m/s, time={self.start}, frame={self.frame!r}, isp={self.isp})"
