"""User force terms shared by the tests (Warp functions ``f(TermInput) -> Wrench``)."""

import warp as wp

from avid_warp.kernels.dynamics import TermInput, Wrench, ecf_to_sim


@wp.func
def air_damping(x: TermInput) -> Wrench:
    """Linear damping against the co-rotating air, F = -c m v_rel, c = user column 0 [1/s] (a stiff term),
    computed from the ECF velocity and turned into the simulation frame."""
    out = Wrench()
    out.force = ecf_to_sim(x, -x.user[x.obj, 0] * x.mass * x.v_ecf)
    out.torque = wp.vec3d()
    return out
