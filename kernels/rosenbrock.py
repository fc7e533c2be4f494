"""Adaptive RODAS4 (linearly implicit Rosenbrock 4(3), L-stable, stiffly accurate) per object on the device.

For stiff right-hand sides (a small body under strong damping, a stiff user term) where an explicit method's
step is held to its stability limit (measured 6.4 / |lambda| for DOP853 on a real eigenvalue lambda)
instead of its accuracy: the implicit stages damp the fast modes at any step length.

Method: RODAS4 of Hairer & Wanner, Solving Ordinary Differential Equations II, 2nd ed. (1996), VI.4
(code RODAS), 6 stages, order 4 with an embedded order-3 solution (both stiffly accurate: the error
estimate is the last stage, ``E = (0, 0, 0, 0, 0, 1)``), in the transformed form that needs no
matrix-vector product (as in KPP's Rosenbrock integrator, Sandu et al. 1997):

    W = I / (h gamma) - J,   W K_i = f(t + alpha_i h, y + sum_j a_ij K_j) + sum_j (c_ij / h) K_j + h gamma_i f_t
    y_new = y + sum_i m_i K_i,   error = sum_i e_i K_i

with gamma = 1/4 and the published coefficients below (16 digits, host float64 constants).

Per step: the Jacobian J = df/dy by forward differences of ``derivative`` (one evaluation per state
component; increment rule in ``jacobian``), the time derivative f_t likewise (one more), LU with partial
pivoting of W (a 13 x 13 local matrix, 6 x 6 used in 3DOF), 5 new stage evaluations and the rates at
the accepted end: 20 evaluations in 6DOF, 13 in 3DOF, against DOP853's 12. A finite-difference J is
not exact; RODAS4 keeps its order with an O(sqrt(eps)) relative error in J at the tolerances used here
(tests/test_stiff.py measures it against closed forms and scipy's Radau).

The state is the 13 numbers (r, v, q as x y z w, omega) with the attitude coupled into the stages, or
(r, v) alone in 3DOF (``p.attitude == 0``: q and omega frozen, their rates are zero). A ``DynParams``
with ``rotation_split`` is run coupled (the split scheme's kicks are DOP853's). The quaternion is
renormalised after each accepted step; the first step is also held to 1/100 of the time the rates take to
change v (and omega) by their own size (``first_step``); step control (``SAFETY``, ``FAC_MIN``, ``FAC_MAX``, exponent -1/4),
statuses, dense output (quintic Hermite from r, v, a at the step's ends, as DOP853's) and the re-entry
stop (the step that ends below is taken back and the next lands on the crossing) are DOP853's.
"""

import warp as wp

from .dynamics import DynParams, State
from .integrate import load_state, normalise_attitude, state_is_finite, store_state, weighted_sq
from .step_control import (ERR_REJECT, FAC_MAX, FAC_MIN, SAFETY, STATUS_MAX_STEPS, STATUS_NON_FINITE, STATUS_OK,
                           STATUS_REENTRY, STATUS_STEP_UNDERFLOW, dense_rest, dense_rows, first_step_guess,
                           height_over_stop, hermite_crossing)

vec13 = wp.types.vector(length=13, dtype=wp.float64)
"""A state as 13 numbers: r (0-2) [m], v (3-5) [m/s], q x y z w (6-9) [-], omega (10-12) [rad/s]."""
mat13 = wp.types.matrix(shape=(13, 13), dtype=wp.float64)
"""A 13 x 13 local matrix (Jacobian, iteration matrix and its LU factors)."""
ivec13 = wp.types.vector(length=13, dtype=wp.int32)
"""Row permutation of an LU factorisation."""

# RODAS4 (Hairer & Wanner 1996, transformed coefficients as in KPP): A_i_j, C_i_j (stage i from stage j),
# ALPHA_i (nodes), GAMMA_i (sums of the gamma_ij row, the f_t weights), M_i (solution weights); E = stage 6.
GAMMA = wp.constant(wp.float64(0.25))
ALPHA_2 = wp.constant(wp.float64(0.386))
ALPHA_3 = wp.constant(wp.float64(0.21))
ALPHA_4 = wp.constant(wp.float64(0.63))
GAMMA_2 = wp.constant(wp.float64(-0.1043))
GAMMA_3 = wp.constant(wp.float64(0.1035))
GAMMA_4 = wp.constant(wp.float64(-0.0362))
A_2_1 = wp.constant(wp.float64(1.544))
A_3_1 = wp.constant(wp.float64(0.9466785280815826))
A_3_2 = wp.constant(wp.float64(0.2557011698983284))
A_4_1 = wp.constant(wp.float64(3.314825187068521))
A_4_2 = wp.constant(wp.float64(2.896124015972201))
A_4_3 = wp.constant(wp.float64(0.9986419139977817))
M_1 = wp.constant(wp.float64(1.221224509226641))  # = A_5_1 = A_6_1
M_2 = wp.constant(wp.float64(6.019134481288629))  # = A_5_2 = A_6_2
M_3 = wp.constant(wp.float64(12.53708332932087))  # = A_5_3 = A_6_3
M_4 = wp.constant(wp.float64(-0.687886036105895))  # = A_5_4 = A_6_4 (A_6_5 = M_5 = M_6 = 1)
C_2_1 = wp.constant(wp.float64(-5.6688))
C_3_1 = wp.constant(wp.float64(-2.430093356833875))
C_3_2 = wp.constant(wp.float64(-0.2063599157091915))
C_4_1 = wp.constant(wp.float64(-0.1073529058151375))
C_4_2 = wp.constant(wp.float64(-9.594562251023355))
C_4_3 = wp.constant(wp.float64(-20.47028614809616))
C_5_1 = wp.constant(wp.float64(7.496443313967647))
C_5_2 = wp.constant(wp.float64(-10.24680431464352))
C_5_3 = wp.constant(wp.float64(-33.99990352819905))
C_5_4 = wp.constant(wp.float64(11.7089089320616))
C_6_1 = wp.constant(wp.float64(8.083246795921522))
C_6_2 = wp.constant(wp.float64(-7.981132988064893))
C_6_3 = wp.constant(wp.float64(-31.52159432874371))
C_6_4 = wp.constant(wp.float64(16.31930543123136))
C_6_5 = wp.constant(wp.float64(-6.058818238834054))

FD_REL = wp.constant(wp.float64(1.4901161193847656e-08))
"""Relative finite-difference increment, sqrt(float64 eps)."""


@wp.func
def pack(y: State) -> vec13:
    x = vec13()
    for k in range(3):
        x[k] = y.r[k]
        x[3 + k] = y.v[k]
        x[10 + k] = y.omega[k]
    for k in range(4):
        x[6 + k] = y.q[k]
    return x


@wp.func
def unpack(x: vec13) -> State:
    y = State()
    y.r = wp.vec3d(x[0], x[1], x[2])
    y.v = wp.vec3d(x[3], x[4], x[5])
    y.q = wp.quatd(x[6], x[7], x[8], x[9])
    y.omega = wp.vec3d(x[10], x[11], x[12])
    return y


@wp.func
def fd_increment(y: State, j: int) -> wp.float64:
    """Increment of component j: sqrt(eps) times the norm of its vector (r, v, q or omega) or 1 in its SI
    unit (1 m, 1 m/s, 1, 1 rad/s), whichever is larger (a zero component of a large vector is moved by
    as much as its siblings, so the difference resolves the same rounding)."""
    size = wp.float64(1.0)
    if j < 3:
        size = wp.length(y.r)
    elif j < 6:
        size = wp.length(y.v)
    elif j >= 10:
        size = wp.length(y.omega)
    return FD_REL * wp.max(size, wp.float64(1.0))


@wp.func
def first_step(y: State, f0: State, n_dims: int) -> wp.float64:
    """First step [s]: ``first_step_guess`` (1/100 of the orbit's and the tumble's time scales), and 1/100 of
    the time in which the rates would change the velocity (and, in 6DOF, the body rate) by its own size: a
    stiff term's transient (7.6 km/s damped at 1e4 1/s: 1e-4 s) is then entered, not stepped over."""
    h = first_step_guess(y, n_dims)
    tiny = wp.float64(1e-300)
    dv = wp.length(f0.v)
    if dv > tiny:
        h = wp.min(h, wp.float64(0.01) * wp.max(wp.length(y.v), wp.float64(1.0)) / dv)
    dw = wp.length(f0.omega)
    if n_dims == 13 and dw > tiny:
        h = wp.min(h, wp.float64(0.01) * wp.max(wp.length(y.omega), wp.float64(1e-3)) / dw)
    return h


@wp.struct
class StepResult:
    """One step's end state and its embedded error estimate, 13 numbers each (``vec13`` layout)."""

    y: vec13
    err: vec13


@wp.struct
class LU:
    """LU factors of a 13 x 13 matrix (unit lower part below the diagonal) and the row permutation."""

    m: mat13
    piv: ivec13


@wp.func
def lu_factor(a: mat13, n: int) -> LU:
    """Gaussian elimination with partial pivoting of the leading n x n block of ``a``."""
    out = LU()
    m = a
    piv = ivec13()
    for k in range(n):
        piv[k] = k
    for k in range(n):
        best = k
        for i in range(k + 1, n):
            if wp.abs(m[i, k]) > wp.abs(m[best, k]):
                best = i
        if best != k:
            for j in range(n):
                tmp = m[k, j]
                m[k, j] = m[best, j]
                m[best, j] = tmp
            tp = piv[k]
            piv[k] = piv[best]
            piv[best] = tp
        inv = wp.float64(1.0) / m[k, k]  # a zero pivot gives inf: the step's stages are non-finite, rejected
        for i in range(k + 1, n):
            f = m[i, k] * inv
            m[i, k] = f
            for j in range(k + 1, n):
                m[i, j] = m[i, j] - f * m[k, j]
    out.m = m
    out.piv = piv
    return out


@wp.func
def lu_solve(lu: LU, b: vec13, n: int) -> vec13:
    """x with A x = b for the factors of ``lu_factor`` (components n .. 12 of x are 0)."""
    y = vec13()
    for i in range(n):
        s = b[lu.piv[i]]
        for j in range(i):
            s = s - lu.m[i, j] * y[j]
        y[i] = s
    x = vec13()
    for ii in range(n):
        i = n - 1 - ii
        s = y[i]
        for j in range(i + 1, n):
            s = s - lu.m[i, j] * x[j]
        x[i] = s / lu.m[i, i]
    return x


def make_rosenbrock_interval(derivative):
    """Kernels (rosenbrock_interval, jacobian_rows) around ``derivative`` (``dynamics.make_derivative``).

    ``rosenbrock_interval`` takes the argument list of ``integrate.make_integrators``' ``dop853_interval``, so
    the host launches either the same way; ``jacobian_rows`` writes the finite-difference df/dy and df/dt it
    uses (for tests)."""

    @wp.func
    def jacobian(p: DynParams, t: wp.float64, y: State, f0: vec13, n: int, obj: int, m: wp.float64,
                 inert: wp.vec3d, cda: wp.float64, user: wp.array2d(dtype=wp.float64)) -> mat13:
        """df/dy (n x n leading block) by forward differences, column j from f(t, y + d_j e_j) - f0 over the
        increment actually represented, d_j = ``fd_increment``."""
        jac = mat13()
        x = pack(y)
        for j in range(n):
            xj = x
            xj[j] = x[j] + fd_increment(y, j)
            d = xj[j] - x[j]
            col = (pack(derivative(p, t, unpack(xj), obj, m, inert, cda, user)) - f0) / d
            for i in range(n):
                jac[i, j] = col[i]
        return jac

    @wp.func
    def time_derivative(p: DynParams, t: wp.float64, y: State, f0: vec13, obj: int, m: wp.float64,
                        inert: wp.vec3d, cda: wp.float64, user: wp.array2d(dtype=wp.float64)) -> vec13:
        """df/dt by a forward difference, increment sqrt(eps) max(|t|, 1 s)."""
        t1 = t + FD_REL * wp.max(wp.abs(t), wp.float64(1.0))
        return (pack(derivative(p, t1, y, obj, m, inert, cda, user)) - f0) / (t1 - t)

    @wp.func
    def stage(p: DynParams, t: wp.float64, x: vec13, obj: int, m: wp.float64, inert: wp.vec3d, cda: wp.float64,
              user: wp.array2d(dtype=wp.float64)) -> vec13:
        return pack(derivative(p, t, unpack(x), obj, m, inert, cda, user))

    @wp.func
    def rodas4_step(p: DynParams, t: wp.float64, y: State, f0: vec13, hh: wp.float64, n: int, obj: int,
                    m: wp.float64, inert: wp.vec3d, cda: wp.float64, user: wp.array2d(dtype=wp.float64)) -> StepResult:
        """One RODAS4 step of signed length hh [s] from (t, y) with f0 = f(t, y): the end state and the
        embedded error estimate (the last stage: both solutions are stiffly accurate)."""
        jac = jacobian(p, t, y, f0, n, obj, m, inert, cda, user)
        ft = time_derivative(p, t, y, f0, obj, m, inert, cda, user)
        w = mat13()
        ghinv = wp.float64(1.0) / (hh * GAMMA)
        for i in range(n):
            for j in range(n):
                w[i, j] = -jac[i, j]
            w[i, i] = w[i, i] + ghinv
        lu = lu_factor(w, n)
        x = pack(y)
        inv_h = wp.float64(1.0) / hh
        k1 = lu_solve(lu, f0 + (hh * GAMMA) * ft, n)
        f2 = stage(p, t + ALPHA_2 * hh, x + A_2_1 * k1, obj, m, inert, cda, user)
        k2 = lu_solve(lu, f2 + (C_2_1 * inv_h) * k1 + (hh * GAMMA_2) * ft, n)
        f3 = stage(p, t + ALPHA_3 * hh, x + A_3_1 * k1 + A_3_2 * k2, obj, m, inert, cda, user)
        k3 = lu_solve(lu, f3 + inv_h * (C_3_1 * k1 + C_3_2 * k2) + (hh * GAMMA_3) * ft, n)
        f4 = stage(p, t + ALPHA_4 * hh, x + A_4_1 * k1 + A_4_2 * k2 + A_4_3 * k3, obj, m, inert, cda, user)
        k4 = lu_solve(lu, f4 + inv_h * (C_4_1 * k1 + C_4_2 * k2 + C_4_3 * k3) + (hh * GAMMA_4) * ft, n)
        x5 = x + M_1 * k1 + M_2 * k2 + M_3 * k3 + M_4 * k4
        f5 = stage(p, t + hh, x5, obj, m, inert, cda, user)
        k5 = lu_solve(lu, f5 + inv_h * (C_5_1 * k1 + C_5_2 * k2 + C_5_3 * k3 + C_5_4 * k4), n)
        x6 = x5 + k5
        f6 = stage(p, t + hh, x6, obj, m, inert, cda, user)
        k6 = lu_solve(lu, f6 + inv_h * (C_6_1 * k1 + C_6_2 * k2 + C_6_3 * k3 + C_6_4 * k4 + C_6_5 * k5), n)
        out = StepResult()
        out.y = x6 + k6
        out.err = k6
        return out

    @wp.kernel(module="unique", enable_backward=False)  # no adjoints: half the code, half the compile
    def rosenbrock_interval(
        # model
        mass: wp.array(dtype=wp.float64),
        inertia: wp.array(dtype=wp.vec3d),
        cd: wp.array(dtype=wp.float64),  # drag coefficient [-]
        drag_area: wp.array(dtype=wp.float64),  # drag reference area [m^2]
        user: wp.array2d(dtype=wp.float64),
        # state in
        active: wp.array(dtype=wp.int32),
        # state in/out (advanced in place from t_start to t_end)
        r: wp.array(dtype=wp.vec3d),  # in/out
        v: wp.array(dtype=wp.vec3d),  # in/out
        q: wp.array(dtype=wp.quatd),  # in/out
        omega: wp.array(dtype=wp.vec3d),  # in/out
        obj_h: wp.array(dtype=wp.float64),  # in/out: next step size [s]
        # params
        p_in: DynParams,
        t_start: wp.float64,
        t_end: wp.float64,
        rtol: wp.float64,
        atol: wp.float64,
        h_max: wp.float64,
        max_steps: int,
        collision_interval: wp.float64,
        # out
        status_out: wp.array(dtype=wp.int32),
        steps_accepted_out: wp.array(dtype=wp.int32),
        steps_rejected_out: wp.array(dtype=wp.int32),
        stop_time_out: wp.array(dtype=wp.float64),
        dense_r_out: wp.array2d(dtype=wp.vec3d),
        dense_v_out: wp.array2d(dtype=wp.vec3d),
        dense_a_out: wp.array2d(dtype=wp.vec3d),
    ):
        # as dop853_interval: dense output at t_start + j collision_interval (collision_interval > 0) from each
        # accepted step's quintic Hermite interpolant; with p.stop_on the step that ends below p.stop_altitude
        # is taken back and the next lands on the crossing (STATUS_REENTRY, the time in stop_time_out)
        i = wp.tid()
        if active[i] == 0:
            return
        p = p_in
        p.rotation_split = 0  # the attitude, when integrated, goes through the implicit stages
        m = mass[i]
        inert = inertia[i]
        cda = cd[i] * drag_area[i]  # Cd A [m^2]
        y = load_state(r, v, q, omega, i)
        direction = wp.float64(1.0)
        if t_end < t_start:
            direction = wp.float64(-1.0)
        span = wp.abs(t_end - t_start)
        n_dims = 6
        if p.attitude != 0:
            n_dims = 13
        t = t_start
        done = wp.float64(0.0)
        k1 = derivative(p, t, y, i, m, inert, cda, user)
        h = wp.abs(obj_h[i])
        if h == wp.float64(0.0):
            h = first_step(y, k1, n_dims)
        if h_max > wp.float64(0.0):
            h = wp.min(h, h_max)
        n_dense = int(0)
        next_dense = int(1)
        if collision_interval > wp.float64(0.0):
            n_dense = int(wp.round(span / collision_interval))
            dense_r_out[i, 0] = y.r
            dense_v_out[i, 0] = y.v
            dense_a_out[i, 0] = k1.v
        accepted = int(0)
        rejected = int(0)
        code = STATUS_OK
        last_rejected = int(0)
        if state_is_finite(y) == 0 or state_is_finite(k1) == 0:
            code = STATUS_NON_FINITE
        span_run = span
        t_run_end = t_end
        stopping = int(0)
        if p.stop_on != 0 and code == STATUS_OK and height_over_stop(p, y.r) < wp.float64(0.0):
            span_run = wp.float64(0.0)
            t_run_end = t_start
            stopping = 1
        while done < span_run:
            if code != STATUS_OK:
                break
            if accepted + rejected >= max_steps:
                code = STATUS_MAX_STEPS
                break
            hs = wp.min(h, span_run - done)
            last = int(0)
            if hs >= span_run - done:
                last = 1
            done_prev = done
            t_prev = t
            hh = direction * hs
            res = rodas4_step(p, t, y, pack(k1), hh, n_dims, i, m, inert, cda, user)
            y_new = unpack(res.y)
            err = wp.sqrt(weighted_sq(unpack(res.err), y, y_new, rtol, atol, p.attitude) / wp.float64(n_dims))
            if not wp.isfinite(err) or state_is_finite(y_new) == 0:
                err = ERR_REJECT  # the stages overflowed (or W was singular): shrink and retry
            retract = int(0)
            k_new = State()
            if err <= wp.float64(1.0):
                y_new = normalise_attitude(y_new)
                accepted += 1
                if last == 1:
                    done = span_run
                    t = t_run_end
                else:
                    done = done + hs
                    t = t_start + direction * done
                k_new = derivative(p, t, y_new, i, m, inert, cda, user)
                if state_is_finite(k_new) == 0:
                    code = STATUS_NON_FINITE  # the last finite state is kept
                    break
                if p.stop_on != 0 and stopping == 0 and height_over_stop(p, y_new.r) < wp.float64(0.0):
                    frac = hermite_crossing(p, y.r, y.v, k1.v, y_new.r, y_new.v, k_new.v, hh)
                    retract = 1
                    stopping = 1
                    accepted -= 1
                    rejected += 1
                    done = done_prev
                    t = t_prev
                    span_run = done + frac * hs
                    t_run_end = t_start + direction * span_run
                    h = span_run - done
            if err <= wp.float64(1.0) and retract == 0:
                next_dense = dense_rows(i, next_dense, n_dense, collision_interval, done, hs, hh, last, y.r, y.v, k1.v,
                                        y_new.r, y_new.v, k_new.v, dense_r_out, dense_v_out, dense_a_out)
                y = y_new
                k1 = k_new
                fac = FAC_MAX
                if err > wp.float64(0.0):
                    fac = wp.min(FAC_MAX, wp.max(FAC_MIN, SAFETY * wp.pow(err, wp.float64(-0.25))))
                if last_rejected == 1:
                    fac = wp.min(fac, wp.float64(1.0))
                if last == 0 or hs >= h:  # a step cut short to land on t_end says nothing of the size allowed
                    h = hs * fac
                last_rejected = 0
            elif err > wp.float64(1.0):
                rejected += 1
                last_rejected = 1
                h = hs * wp.max(FAC_MIN, SAFETY * wp.pow(err, wp.float64(-0.25)))
                if h < wp.float64(1e-12) * span:
                    code = STATUS_STEP_UNDERFLOW
                    break
            if h_max > wp.float64(0.0):
                h = wp.min(h, h_max)
        if stopping == 1 and code == STATUS_OK:
            code = STATUS_REENTRY
            dense_rest(i, next_dense, n_dense, y.r, dense_r_out, dense_v_out, dense_a_out)
        store_state(y, r, v, q, omega, i)
        obj_h[i] = h
        status_out[i] = code
        steps_accepted_out[i] = accepted
        steps_rejected_out[i] = rejected
        stop_time_out[i] = t

    @wp.kernel(module="unique", enable_backward=False)
    def jacobian_rows(
        # model
        mass: wp.array(dtype=wp.float64),
        inertia: wp.array(dtype=wp.vec3d),
        cd: wp.array(dtype=wp.float64),  # drag coefficient [-]
        drag_area: wp.array(dtype=wp.float64),  # drag reference area [m^2]
        user: wp.array2d(dtype=wp.float64),
        # state in
        r: wp.array(dtype=wp.vec3d),
        v: wp.array(dtype=wp.vec3d),
        q: wp.array(dtype=wp.quatd),
        omega: wp.array(dtype=wp.vec3d),
        # params
        p_in: DynParams,
        t: wp.float64,
        # out
        jac_out: wp.array3d(dtype=wp.float64),  # (n, 13, 13): df/dy at t, the kernel's finite differences
        ft_out: wp.array2d(dtype=wp.float64),  # (n, 13): df/dt at t
    ):
        """The Jacobian and time derivative ``rosenbrock_interval`` uses, per object (for tests)."""
        i = wp.tid()
        p = p_in
        p.rotation_split = 0
        n = 6
        if p.attitude != 0:
            n = 13
        y = load_state(r, v, q, omega, i)
        cda = cd[i] * drag_area[i]
        f0 = pack(derivative(p, t, y, i, mass[i], inertia[i], cda, user))
        jac = jacobian(p, t, y, f0, n, i, mass[i], inertia[i], cda, user)
        ft = time_derivative(p, t, y, f0, i, mass[i], inertia[i], cda, user)
        for a in range(13):
            ft_out[i, a] = ft[a]
            for b in range(13):
                jac_out[i, a, b] = jac[a, b]

    return rosenbrock_interval, jacobian_rows
