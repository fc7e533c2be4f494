"""Row updates of the population arrays and device-side event detection (re-entry)."""

from typing import Any

import warp as wp

from .frames import surface_radius

wp.set_module_options({"enable_backward": False})  # forward only: no adjoint code to compile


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
    """Append objects whose height over the spheroid (approximate, < 30 m error) is below altitude_min.

    The height uses the geocentric-latitude radius of the spheroid, r_s = a (1 - f sin^2 phi)
    (kernels.frames.surface_radius), which is exact enough for a re-entry threshold (~100 km) and
    frame-independent (only z matters): the positions may be in ECI or ECF.
    """
    i = wp.tid()
    if active[i] == 0:
        return
    x = r[i]
    if wp.length(x) - surface_radius(x, radius_equator, flattening) < altitude_min:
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
