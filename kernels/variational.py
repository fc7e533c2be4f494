"""State transition matrix of the translational state from the variational equations, float64, one
object per thread.

    d/dt (r, v) = (v, a(t, r, v)),   d/dt Phi = A(t, r, v) Phi,   A = [[0, I], [da/dr, da/dv]],   Phi(t0) = I

integrated together by classical RK4 with a fixed step (the same stages for the state and its STM).
a is the simulation's own translational acceleration (``dynamics.make_translational_acc``: gravity,
drag, tables, Sun/Moon, user terms, in ECI or ECF with the frame's terms), the attitude held; its
partials by central differences in each component, steps 1e-5 (|r| + 1 m) and 1e-5 (|v| + 1 m/s): the
truncation is O(h^2) of the third derivatives, ~1e-10 relative for gravity, and the rounding ~1e-11.
"""

import warp as wp

from .dynamics import DynParams, State
from .inlining import OUT_OF_LINE

# forward only: no adjoint code to compile; loops not unrolled, so the Jacobian's 3 columns share one copy of
# the acceleration's code (unrolled with the Jacobian inlined at the 4 stages: 52 copies, a > 10 min CUDA build)
wp.set_module_options({"enable_backward": False, "max_unroll": 1})

Mat66 = wp.types.matrix(shape=(6, 6), dtype=wp.float64)
REL_STEP = wp.constant(wp.float64(1.0e-5))


def make_stm_kernel(acc):
    """``stm_rk4`` around ``acc(p, t, y: State, obj, mass, inertia, cda, user) -> vec3d`` [m/s^2]."""

    # out of line: 12 accelerations per call amortise the by-value DynParams (kernels/inlining.py)
    @wp.func(**OUT_OF_LINE)
    def jacobian(p: DynParams, t: wp.float64, y: State, obj: int, m: wp.float64, inert: wp.vec3d,
                 cda: wp.float64, user: wp.array2d(dtype=wp.float64)) -> Mat66:
        """A = d(v, a)/d(r, v) at (t, y), the acceleration's partials by central differences."""
        out = Mat66()
        hr = REL_STEP * (wp.length(y.r) + wp.float64(1.0))
        hv = REL_STEP * (wp.length(y.v) + wp.float64(1.0))
        for k in range(3):
            out[k, k + 3] = wp.float64(1.0)
            e = wp.vec3d()
            e[k] = wp.float64(1.0)
            yp = y
            ym = y
            yp.r = y.r + hr * e
            ym.r = y.r - hr * e
            dr = (acc(p, t, yp, obj, m, inert, cda, user) - acc(p, t, ym, obj, m, inert, cda, user)) / (
                wp.float64(2.0) * hr)
            yp = y
            ym = y
            yp.v = y.v + hv * e
            ym.v = y.v - hv * e
            dv = (acc(p, t, yp, obj, m, inert, cda, user) - acc(p, t, ym, obj, m, inert, cda, user)) / (
                wp.float64(2.0) * hv)
            for i in range(3):
                out[i + 3, k] = dr[i]
                out[i + 3, k + 3] = dv[i]
        return out

    @wp.func
    def shifted(y: State, a: wp.float64, kr: wp.vec3d, kv: wp.vec3d) -> State:
        out = y
        out.r = y.r + a * kr
        out.v = y.v + a * kv
        return out

    @wp.kernel(enable_backward=False)
    def stm_rk4(
        # model
        mass: wp.array(dtype=wp.float64),
        inertia: wp.array(dtype=wp.vec3d),
        cd: wp.array(dtype=wp.float64),
        drag_area: wp.array(dtype=wp.float64),
        user: wp.array2d(dtype=wp.float64),
        # state in
        active: wp.array(dtype=wp.int32),
        r: wp.array(dtype=wp.vec3d),
        v: wp.array(dtype=wp.vec3d),
        q: wp.array(dtype=wp.quatd),
        omega: wp.array(dtype=wp.vec3d),
        # params
        p: DynParams,
        t_start: wp.float64,
        dt: wp.float64,
        n_steps: int,
        # outputs
        r_out: wp.array(dtype=wp.vec3d),
        v_out: wp.array(dtype=wp.vec3d),
        phi_out: wp.array(dtype=Mat66),
    ):
        """(r, v) and Phi(t_start + n_steps dt, t_start) of object i by RK4 with step dt [s]."""
        i = wp.tid()
        if active[i] == 0:
            return
        m = mass[i]
        inert = inertia[i]
        cda = cd[i] * drag_area[i]
        y = State()
        y.r = r[i]
        y.v = v[i]
        y.q = q[i]
        y.omega = omega[i]
        phi = Mat66()
        for k in range(6):
            phi[k, k] = wp.float64(1.0)
        half = wp.float64(0.5) * dt
        for s in range(n_steps):
            t = t_start + wp.float64(s) * dt
            a1 = acc(p, t, y, i, m, inert, cda, user)
            p1 = jacobian(p, t, y, i, m, inert, cda, user) @ phi
            y2 = shifted(y, half, y.v, a1)
            a2 = acc(p, t + half, y2, i, m, inert, cda, user)
            p2 = jacobian(p, t + half, y2, i, m, inert, cda, user) @ (phi + half * p1)
            y3 = shifted(y, half, y2.v, a2)
            a3 = acc(p, t + half, y3, i, m, inert, cda, user)
            p3 = jacobian(p, t + half, y3, i, m, inert, cda, user) @ (phi + half * p2)
            y4 = shifted(y, dt, y3.v, a3)
            a4 = acc(p, t + dt, y4, i, m, inert, cda, user)
            p4 = jacobian(p, t + dt, y4, i, m, inert, cda, user) @ (phi + dt * p3)
            sixth = dt / wp.float64(6.0)
            y.r = y.r + sixth * (y.v + wp.float64(2.0) * y2.v + wp.float64(2.0) * y3.v + y4.v)
            y.v = y.v + sixth * (a1 + wp.float64(2.0) * a2 + wp.float64(2.0) * a3 + a4)
            phi = phi + sixth * (p1 + wp.float64(2.0) * p2 + wp.float64(2.0) * p3 + p4)
        r_out[i] = y.r
        v_out[i] = y.v
        phi_out[i] = phi

    return stm_rk4
