"""DOP853 on the translational state (r, v) alone: the adaptive kernel's path for 3DOF runs.

With the attitude frozen (``DynParams.attitude == 0``) the generic kernel (kernels/integrate.py) still
carried the 13-component ``State`` (r, v, q, omega) through every stage sum and normalised q after each
step, and its right-hand side went through ``loads`` (a TermInput per stage, the Earth angle's sin/cos
twice per stage). This path carries 6 components per stage and takes the acceleration from
``dynamics.make_translational_acc`` (gravity alone, no Earth angle for a zonal field in ECI, when the run
has no user terms). Step control, dense output and the re-entry stop are the generic kernel's, line for
line (kernels/step_control.py), so both give the same (r, v) to round-off; q and omega stay as they are.
"""

import warp as wp

from . import dop853_tableau as T
from .dynamics import DynParams, State, begin_burn_segment, burn_break, end_burns, has_burns
from .step_control import (ERR_REJECT, FAC_MAX, FAC_MIN, SAFETY, STATUS_MAX_STEPS, STATUS_NON_FINITE, STATUS_OK,
                           STATUS_REENTRY, STATUS_STEP_UNDERFLOW, dense_rest, dense_rows, group_scale,
                           height_over_stop, hermite_crossing, step_error)


@wp.struct
class RV:
    """Translational state or its rate: r [m] and v [m/s] (or v and a) in the simulation frame."""

    r: wp.vec3d
    v: wp.vec3d


@wp.func
def rv_axpy(y: RV, a: wp.float64, k: RV) -> RV:
    """y + a k (the generic ``state_axpy`` on r and v)."""
    out = RV()
    out.r = y.r + a * k.r
    out.v = y.v + a * k.v
    return out


@wp.func
def rv_is_finite(y: RV) -> int:
    if wp.isfinite(wp.dot(y.r, y.r) + wp.dot(y.v, y.v)):
        return 1
    return 0


@wp.func
def rv_weighted_sq(e: RV, y0: RV, y1: RV, rtol: wp.float64, atol: wp.float64) -> wp.float64:
    """Sum of (e_i / scale_i)^2 over r and v, each scale from the vector's norm (the generic ``weighted_sq``)."""
    sr = group_scale(atol, rtol, wp.length(y0.r), wp.length(y1.r))
    sv = group_scale(atol, rtol, wp.length(y0.v), wp.length(y1.v))
    return wp.dot(e.r, e.r) / (sr * sr) + wp.dot(e.v, e.v) / (sv * sv)


def make_rv_interval(acc):
    """``rv_interval(...)``: one object's DOP853 interval on (r, v) around ``acc(p, t, y: State, obj, mass,
    inertia, cda, user) -> vec3d`` [m/s^2]; same arguments and outputs as the generic kernel, plus the row i."""

    # inlined (the heavy models inside are out of line on their own structs: kernels/inlining.py)
    @wp.func
    def rate(p: DynParams, t: wp.float64, y: RV, frozen: State, obj: int, m: wp.float64,
             inert: wp.vec3d, cda: wp.float64, user: wp.array2d(dtype=wp.float64)) -> RV:
        """(v, a) at (t, y); ``frozen`` carries the object's q and omega for terms that read them."""
        x = frozen
        x.r = y.r
        x.v = y.v
        out = RV()
        out.r = y.v
        out.v = acc(p, t, x, obj, m, inert, cda, user)
        return out

    @wp.func
    def rv_interval(
        mass: wp.array(dtype=wp.float64),
        inertia: wp.array(dtype=wp.vec3d),
        cd: wp.array(dtype=wp.float64),  # drag coefficient [-]
        drag_area: wp.array(dtype=wp.float64),  # drag reference area [m^2]
        user: wp.array2d(dtype=wp.float64),
        r: wp.array(dtype=wp.vec3d),  # in/out
        v: wp.array(dtype=wp.vec3d),  # in/out
        q: wp.array(dtype=wp.quatd),
        omega: wp.array(dtype=wp.vec3d),
        obj_h: wp.array(dtype=wp.float64),  # in/out
        p: DynParams,
        t_start: wp.float64,
        t_end: wp.float64,
        rtol: wp.float64,
        atol: wp.float64,
        h_max: wp.float64,
        max_steps: int,
        collision_interval: wp.float64,
        status_out: wp.array(dtype=wp.int32),
        steps_accepted_out: wp.array(dtype=wp.int32),
        steps_rejected_out: wp.array(dtype=wp.int32),
        stop_time_out: wp.array(dtype=wp.float64),
        dense_r_out: wp.array2d(dtype=wp.vec3d),
        dense_v_out: wp.array2d(dtype=wp.vec3d),
        dense_a_out: wp.array2d(dtype=wp.vec3d),
        i: int,
    ):
        m = mass[i]
        inert = inertia[i]
        cda = cd[i] * drag_area[i]  # Cd A [m^2]
        frozen = State()
        frozen.q = q[i]
        frozen.omega = omega[i]
        y = RV()
        y.r = r[i]
        y.v = v[i]
        direction = wp.float64(1.0)
        if t_end < t_start:
            direction = wp.float64(-1.0)
        span = wp.abs(t_end - t_start)
        n_dims = 6
        h = wp.abs(obj_h[i])
        if h == wp.float64(0.0):
            h = wp.float64(0.01) * wp.length(y.r) / wp.max(wp.length(y.v), wp.float64(1e-3))  # first_step_guess
        if h_max > wp.float64(0.0):
            h = wp.min(h, h_max)
        burns = has_burns(p, i)  # forward only (the host refuses a backward run with burns)
        if burns == 1:
            y.v = begin_burn_segment(p, i, t_start, y.r, y.v, frozen.q)
        t = t_start
        done = wp.float64(0.0)
        k1 = rate(p, t, y, frozen, i, m, inert, cda, user)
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
        if rv_is_finite(y) == 0 or rv_is_finite(k1) == 0:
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
            at_break = int(0)  # the step lands on a burn's breakpoint: a new segment begins there
            t_break = t
            if burns == 1:
                t_break = burn_break(p, i, t)
                if t_break - t < span_run - done and t_break - t <= hs:
                    hs = t_break - t
                    at_break = 1
            last = int(0)
            if hs >= span_run - done:
                last = 1
            done_prev = done
            t_prev = t
            hh = direction * hs
            k2 = rate(p, t + T.C_2 * hh, rv_axpy(y, hh * T.A_2_1, k1), frozen, i, m, inert, cda, user)
            y3 = rv_axpy(rv_axpy(y, hh * T.A_3_1, k1), hh * T.A_3_2, k2)
            k3 = rate(p, t + T.C_3 * hh, y3, frozen, i, m, inert, cda, user)
            y4 = rv_axpy(rv_axpy(y, hh * T.A_4_1, k1), hh * T.A_4_3, k3)
            k4 = rate(p, t + T.C_4 * hh, y4, frozen, i, m, inert, cda, user)
            y5 = rv_axpy(rv_axpy(rv_axpy(y, hh * T.A_5_1, k1), hh * T.A_5_3, k3), hh * T.A_5_4, k4)
            k5 = rate(p, t + T.C_5 * hh, y5, frozen, i, m, inert, cda, user)
            y6 = rv_axpy(rv_axpy(rv_axpy(y, hh * T.A_6_1, k1), hh * T.A_6_4, k4), hh * T.A_6_5, k5)
            k6 = rate(p, t + T.C_6 * hh, y6, frozen, i, m, inert, cda, user)
            y7 = rv_axpy(y, hh * T.A_7_1, k1)
            y7 = rv_axpy(rv_axpy(rv_axpy(y7, hh * T.A_7_4, k4), hh * T.A_7_5, k5), hh * T.A_7_6, k6)
            k7 = rate(p, t + T.C_7 * hh, y7, frozen, i, m, inert, cda, user)
            y8 = rv_axpy(rv_axpy(y, hh * T.A_8_1, k1), hh * T.A_8_4, k4)
            y8 = rv_axpy(rv_axpy(rv_axpy(y8, hh * T.A_8_5, k5), hh * T.A_8_6, k6), hh * T.A_8_7, k7)
            k8 = rate(p, t + T.C_8 * hh, y8, frozen, i, m, inert, cda, user)
            y9 = rv_axpy(rv_axpy(rv_axpy(y, hh * T.A_9_1, k1), hh * T.A_9_4, k4), hh * T.A_9_5, k5)
            y9 = rv_axpy(rv_axpy(rv_axpy(y9, hh * T.A_9_6, k6), hh * T.A_9_7, k7), hh * T.A_9_8, k8)
            k9 = rate(p, t + T.C_9 * hh, y9, frozen, i, m, inert, cda, user)
            y10 = rv_axpy(rv_axpy(rv_axpy(y, hh * T.A_10_1, k1), hh * T.A_10_4, k4), hh * T.A_10_5, k5)
            y10 = rv_axpy(rv_axpy(rv_axpy(y10, hh * T.A_10_6, k6), hh * T.A_10_7, k7), hh * T.A_10_8, k8)
            y10 = rv_axpy(y10, hh * T.A_10_9, k9)
            k10 = rate(p, t + T.C_10 * hh, y10, frozen, i, m, inert, cda, user)
            y11 = rv_axpy(rv_axpy(rv_axpy(y, hh * T.A_11_1, k1), hh * T.A_11_4, k4), hh * T.A_11_5, k5)
            y11 = rv_axpy(rv_axpy(rv_axpy(y11, hh * T.A_11_6, k6), hh * T.A_11_7, k7), hh * T.A_11_8, k8)
            y11 = rv_axpy(rv_axpy(y11, hh * T.A_11_9, k9), hh * T.A_11_10, k10)
            k11 = rate(p, t + T.C_11 * hh, y11, frozen, i, m, inert, cda, user)
            y12 = rv_axpy(rv_axpy(rv_axpy(y, hh * T.A_12_1, k1), hh * T.A_12_4, k4), hh * T.A_12_5, k5)
            y12 = rv_axpy(rv_axpy(rv_axpy(y12, hh * T.A_12_6, k6), hh * T.A_12_7, k7), hh * T.A_12_8, k8)
            y12 = rv_axpy(rv_axpy(rv_axpy(y12, hh * T.A_12_9, k9), hh * T.A_12_10, k10), hh * T.A_12_11, k11)
            k12 = rate(p, t + hh, y12, frozen, i, m, inert, cda, user)

            y_new = rv_axpy(rv_axpy(rv_axpy(y, hh * T.B_1, k1), hh * T.B_6, k6), hh * T.B_7, k7)
            y_new = rv_axpy(rv_axpy(rv_axpy(y_new, hh * T.B_8, k8), hh * T.B_9, k9), hh * T.B_10, k10)
            y_new = rv_axpy(rv_axpy(y_new, hh * T.B_11, k11), hh * T.B_12, k12)

            zero = RV()
            e5 = rv_axpy(rv_axpy(rv_axpy(zero, T.E5_1, k1), T.E5_6, k6), T.E5_7, k7)
            e5 = rv_axpy(rv_axpy(rv_axpy(e5, T.E5_8, k8), T.E5_9, k9), T.E5_10, k10)
            e5 = rv_axpy(rv_axpy(e5, T.E5_11, k11), T.E5_12, k12)
            e3 = rv_axpy(rv_axpy(rv_axpy(zero, T.E3_1, k1), T.E3_6, k6), T.E3_7, k7)
            e3 = rv_axpy(rv_axpy(rv_axpy(e3, T.E3_8, k8), T.E3_9, k9), T.E3_10, k10)
            e3 = rv_axpy(rv_axpy(e3, T.E3_11, k11), T.E3_12, k12)
            err = step_error(hs, rv_weighted_sq(e5, y, y_new, rtol, atol), rv_weighted_sq(e3, y, y_new, rtol, atol),
                             n_dims)
            if rv_is_finite(y_new) == 0:
                err = ERR_REJECT  # the stages overflowed: shrink and retry

            retract = int(0)
            k_new = RV()
            if err <= wp.float64(1.0):
                accepted += 1
                if last == 1:
                    done = span_run
                    t = t_run_end
                else:
                    done = done + hs
                    t = t_start + direction * done
                if at_break == 1:
                    t = t_break  # exactly: the next breakpoint search starts after it
                    done = t_break - t_start
                k_new = rate(p, t, y_new, frozen, i, m, inert, cda, user)
                if rv_is_finite(k_new) == 0:
                    code = STATUS_NON_FINITE  # the last finite state is kept
                    break
                if p.stop_on != 0 and stopping == 0 and height_over_stop(p, y_new.r) < wp.float64(0.0):
                    # the step ends below the re-entry altitude: take it back, land the next on the crossing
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
                if at_break == 1:  # the next phase (and its impulses) from here: FSAL does not hold
                    y.v = begin_burn_segment(p, i, t, y.r, y.v, frozen.q)
                    k1 = rate(p, t, y, frozen, i, m, inert, cda, user)
                fac = FAC_MAX
                if err > wp.float64(0.0):
                    fac = wp.min(FAC_MAX, wp.max(FAC_MIN, SAFETY * wp.pow(err, wp.float64(-0.125))))
                if last_rejected == 1:
                    fac = wp.min(fac, wp.float64(1.0))
                if (last == 0 and at_break == 0) or hs >= h:
                    h = hs * fac
                last_rejected = 0
            elif err > wp.float64(1.0):
                rejected += 1
                last_rejected = 1
                h = hs * wp.max(FAC_MIN, SAFETY * wp.pow(err, wp.float64(-0.125)))
                if h < wp.float64(1e-12) * span:
                    code = STATUS_STEP_UNDERFLOW
                    break
            if h_max > wp.float64(0.0):
                h = wp.min(h, h_max)
        if stopping == 1 and code == STATUS_OK:
            code = STATUS_REENTRY
            dense_rest(i, next_dense, n_dense, y.r, dense_r_out, dense_v_out, dense_a_out)
        r[i] = y.r
        v[i] = y.v
        if burns == 1:
            end_burns(p, i, t, m, mass, inertia)
        obj_h[i] = h
        status_out[i] = code
        steps_accepted_out[i] = accepted
        steps_rejected_out[i] = rejected
        stop_time_out[i] = t

    return rv_interval
