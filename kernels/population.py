"""Row updates of the population arrays and device-side event detection (re-entry)."""

from typing import Any

import warp as wp


wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile


@wp.func
def ellipsoid_radius(x: wp.vec3d, radius_equator: wp.float64, flattening: wp.float64) -> wp.float64:
    """Distance [m] from the centre to the spheroid (equatorial radius a, flattening f) along the
    direction of x: a b / sqrt(b^2 cos^2 phi + a^2 sin^2 phi), phi the geocentric latitude. |x| minus it
    is the height along the radius: it differs from the geodetic height h by at most
    5.6e-6 |h| (the radius and the normal part by <= 0.19 deg: 6 mm at 1 km, 0.56 m at 100 km); frame-independent (only z matters)."""
    b = radius_equator * (wp.float64(1.0) - flattening)
    rho2 = x[0] * x[0] + x[1] * x[1]
    z2 = x[2] * x[2]
    return radius_equator * b * wp.sqrt((rho2 + z2) / (b * b * rho2 + radius_equator * radius_equator * z2))


@wp.kernel
def scatter_rows(
    # params
    ids: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    # out
    dest_out: wp.array(dtype=Any),
):
    """dest_out[ids[k]] = values[k] (host-chosen objects, e.g. an event changing a mass or a state); the
    other rows of dest_out are left as they are."""
    k = wp.tid()
    dest_out[ids[k]] = values[k]


@wp.kernel
def gather_rows(
    # params
    ids: wp.array(dtype=wp.int32),
    values: wp.array(dtype=Any),
    # out
    dest_out: wp.array(dtype=Any),
):
    """dest_out[k] = values[ids[k]]: the rows of some objects copied into a compact array."""
    k = wp.tid()
    dest_out[k] = values[ids[k]]


@wp.kernel
def gather_rows_2d(
    # params
    ids: wp.array(dtype=wp.int32),
    values: wp.array2d(dtype=Any),
    # out
    dest_out: wp.array2d(dtype=Any),
):
    """dest_out[k, j] = values[ids[k], j] (2-d tables: user parameters, dense output)."""
    k, j = wp.tid()
    dest_out[k, j] = values[ids[k], j]


@wp.kernel
def scatter_rows_2d(
    # params
    ids: wp.array(dtype=wp.int32),
    values: wp.array2d(dtype=Any),
    # out
    dest_out: wp.array2d(dtype=Any),
):
    """dest_out[ids[k], j] = values[k, j]; the other rows of dest_out are left as they are."""
    k, j = wp.tid()
    dest_out[ids[k], j] = values[k, j]


@wp.kernel
def detect_reentry(
    # state in
    active: wp.array(dtype=wp.int32),
    r: wp.array(dtype=wp.vec3d),
    # params
    altitude_min: wp.float64,
    radius_equator: wp.float64,
    flattening: wp.float64,
    capacity: int,
    # out
    event_count: wp.array(dtype=wp.int32),  # in/out: atomic counter, zeroed by the host
    event_obj_out: wp.array(dtype=wp.int32),
    overflow_out: wp.array(dtype=wp.int32),
):
    """Append objects whose height over the spheroid is below altitude_min: |x| less the spheroid's
    radius in the direction of x (``ellipsoid_radius``: the same height the integrators stop at);
    frame-independent, so the positions may be in ECI or ECF."""
    i = wp.tid()
    if active[i] == 0:
        return
    x = r[i]
    if wp.length(x) - ellipsoid_radius(x, radius_equator, flattening) < altitude_min:
        slot = wp.atomic_add(event_count, 0, 1)
        if slot < capacity:
            event_obj_out[slot] = i
        else:
            overflow_out[0] = 1


@wp.kernel
def count_failed(
    # state in
    active: wp.array(dtype=wp.int32),
    status: wp.array(dtype=wp.int32),
    # out
    failed: wp.array(dtype=wp.int32),  # in/out: atomic counter, zeroed by the host
):
    """Number of active objects whose integration status is not 0 (one int to read back instead of
    the whole status and active arrays)."""
    i = wp.tid()
    if active[i] != 0 and status[i] != 0:
        wp.atomic_add(failed, 0, 1)
