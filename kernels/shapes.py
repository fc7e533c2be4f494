"""Shape ids shared by the kernels (broad/narrow phase, record, USD hand-off), as Warp constants.

The ids are defined once in ``kernels/ids.py`` (``SHAPE_*``, names ``SHAPE_NAMES``), which host code
imports without Warp. Parameters per shape, ``obj_shape_params`` (vec3d, [m]): sphere (r, 0, 0);
ellipsoid (a, b, c) semi-axes; cylinder (radius, length, 0) along body z; cone (radius, height, 0),
apex at +z, base plane at z = -height/4; box (lx, ly, lz) full edges; mesh: half-extents of its
body-frame bounding box. The mesh itself (its convex-hull vertices) and a body's surface points reach
the contact kernels as points (``obj_pt_offset``, ``obj_pt_count``, ``pt_body``), packed per distinct
body by ``avid_warp.geometry.GeometryTable.device_arrays``; a mesh id without points is its bounding box.
"""

import warp as wp

from . import ids

SHAPE_SPHERE = wp.constant(ids.SHAPE_SPHERE)
SHAPE_ELLIPSOID = wp.constant(ids.SHAPE_ELLIPSOID)
SHAPE_CYLINDER = wp.constant(ids.SHAPE_CYLINDER)
SHAPE_CONE = wp.constant(ids.SHAPE_CONE)
SHAPE_BOX = wp.constant(ids.SHAPE_BOX)
SHAPE_MESH = wp.constant(ids.SHAPE_MESH)
