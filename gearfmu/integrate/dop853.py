"""DOP853 (Dormand-Prince 8(5,3)) with 7th-order dense output, the whole loop in numba.

Same algorithm and coefficients as Hairer's DOP853 and scipy's ``DOP853`` (error estimate
combining the 5th- and 3rd-order embedded solutions, Hairer-Norsett-Wanner sec. II.10):
order 8, local error controlled per component to ``atol[i] + rtol[i] max(|y_i|, |y_new_i|)``.

The integrator state is exactly ``(t, y, h)``: every call starts by evaluating f(t, y), so
the same ``(t, y, h)`` and the same parameters replay bit for bit (the FMUs' rollback and the
shooting method rely on this). The right-hand side is selected by an integer model id and
dispatched in :func:`gearfmu.physics.rhs.rhs` (numba cannot cache functions that take other
jitted functions as arguments, so the dispatch is static).

Piecewise-smooth models (the backlash dead zone) declare switching surfaces through
:func:`gearfmu.physics.rhs.set_mode` / ``switch_value``: each step is integrated with the
current branch frozen (extended smoothly across its surface), and an accepted step that
leaves the branch is truncated at the crossing, located on the dense output; integration
restarts there on the new branch. Steps therefore never straddle a kink: no rejection
cascades at every contact loss, and the accuracy stays that of the smooth method.

Outputs: values on a requested time grid (from the dense output, or exact at step ends) and
event crossings of a hyperplane ``a . y = c + k period`` (k integer; period 0 means a single
plane) located on the dense output; the crossing times are roots of the interpolant to
machine precision.
"""
from __future__ import annotations

import math

import numpy as np

from gearfmu._jit import jit
from gearfmu.integrate import _dop853_coefficients as _co
from gearfmu.integrate.core import (CONTACT1, CONTACT2, DENSE_DOP853, EVENT_STOP,
                                    GRAZE_TOL, MAX_STEPS, N_SCAN, NONFINITE, OK, STATUS_TEXT,
                                    STEP, STEP_TOO_SMALL, SWITCHED, begin_step, capture_at,
                                    capture_dense, dense_eval, dot, step_event_levels, initial_step,
                                    locate_events, next_step, start_run, switch_step,
                                    SLIDE_RETRIES, wall_count)
from gearfmu.physics.fmath import inv_root8
from gearfmu.physics.rhs import clear_mode, rhs, set_mode, switch_value

__all__ = ["integrate", "integrate_cubic_out", "integrate_to_switch", "initial_step", "OK",
           "CONTACT1", "CONTACT2", "STEP_TOO_SMALL", "MAX_STEPS", "NONFINITE", "EVENT_STOP",
           "SWITCHED", "STATUS_TEXT", "N_SCAN", "GRAZE_TOL"]

N_STAGES = _co.N_STAGES                 # 12
N_EXT = _co.N_STAGES_EXTENDED           # 16
A = np.ascontiguousarray(_co.A)
B = np.ascontiguousarray(_co.B)
C = np.ascontiguousarray(_co.C)
E3 = np.ascontiguousarray(_co.E3)
E5 = np.ascontiguousarray(_co.E5)
D = np.ascontiguousarray(_co.D)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0             # error estimator of order 7: err^(-1/8) is fmath.inv_root8


# --- the method's stages, error estimate and controller (shared with dop853_var) --------------

@jit
def stage_state(s, y, h, K, ytmp, N):
    """The state of stage s: ``y + h sum_j A[s, j] K[j]`` into ``ytmp[:N]``."""
    for i in range(N):
        acc = 0.0
        for j in range(s):
            acc += A[s, j] * K[j, i]
        ytmp[i] = y[i] + h * acc


@jit
def end_state(y, h, K, ytmp, N):
    """The 8th-order solution at the step's end, ``y + h sum_j B[j] K[j]``, into ``ytmp``."""
    for i in range(N):
        acc = 0.0
        for j in range(N_STAGES):
            acc += B[j] * K[j, i]
        ytmp[i] = y[i] + h * acc


@jit
def dense_rows(y, ynew, h, K, F, N):
    """The 7 rows F of the dense output (scipy's layout, Hairer's contd8) from the 16 stages."""
    for i in range(N):
        dy = ynew[i] - y[i]
        F[0, i] = dy
        F[1, i] = h * K[0, i] - dy
        F[2, i] = 2.0 * dy - h * (K[N_STAGES, i] + K[0, i])
        for r in range(4):
            acc = 0.0
            for j in range(N_EXT):
                acc += D[r, j] * K[j, i]
            F[3 + r, i] = h * acc


@jit
def error_norm(K, h, y, ynew, atol, rtol, n):
    """Hairer's DOP853 error norm combining the 5th- and 3rd-order estimates (first n
    components)."""
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        sc = atol[i] + rtol[i] * max(abs(y[i]), abs(ynew[i]))
        a5 = 0.0
        a3 = 0.0
        for j in range(N_STAGES + 1):
            a5 += E5[j] * K[j, i]
            a3 += E3[j] * K[j, i]
        a5 /= sc
        a3 /= sc
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


#: verdicts of :func:`judge_attempt`
ACCEPT = 0          # the step is accepted
RETRY = 1           # rejected: try again with the smaller h
FAIL = 2            # stop with the status


@jit
def judge_attempt(st, K, h, y, ynew, atol, rtol, n, min_step, rejected, clipped, nrej):
    """The error control of one attempted step whose stages returned status ``st``:
    ``(verdict, h, factor, status, nrej, rejected, clipped)``. A stage that left the model's
    domain (journal contact) retries with ``h / 4``, or fails with its status when ``h`` is
    already within 1000 ``min_step`` (the trajectory itself reaches the boundary; a run
    that slides along it is stopped by the loop: ``core.SLIDE_RETRIES``). Otherwise the
    error norm of the first ``n`` components decides: accepted with ``factor`` the growth
    of the next step, or rejected (counted in ``nrej``; the step no longer ends at ``t_end``)
    and retried with the controller's smaller ``h``, or failed with ``STEP_TOO_SMALL`` when
    that is below ``min_step``."""
    err = error_norm(K, h, y, ynew, atol, rtol, n) if st == 0 else 0.0
    return judge_error(st, err, h, min_step, rejected, clipped, nrej)


@jit
def judge_error(st, err, h, min_step, rejected, clipped, nrej):
    """:func:`judge_attempt` given the attempt's error norm ``err`` (not used when ``st != 0``):
    the one step-size rule of DOP853 and its variational twin, whose norm also covers the
    fundamental matrix."""
    if st != 0:
        if h < 1e3 * min_step:
            return FAIL, h, 1.0, st, nrej, rejected, clipped
        return RETRY, h * 0.25, 1.0, 0, nrej + 1, True, False
    if not math.isfinite(err):
        err = 1e10
    if err < 1.0:
        return ACCEPT, h, accept_factor(err, rejected), 0, nrej, rejected, clipped
    h = h * reject_factor(err)
    if h < min_step:
        return FAIL, h, 1.0, STEP_TOO_SMALL, nrej + 1, True, False
    return RETRY, h, 1.0, 0, nrej + 1, True, False


@jit
def accept_factor(err, rejected):
    """Growth of the step after an accepted one with error ``err < 1`` (at most 1 right after
    a rejection)."""
    if err == 0.0:
        factor = MAX_FACTOR
    else:
        factor = min(MAX_FACTOR, SAFETY * inv_root8(err))
    if rejected:
        factor = min(1.0, factor)
    return factor


@jit
def reject_factor(err):
    """Shrinking of a step rejected with error ``err >= 1``."""
    return max(MIN_FACTOR, SAFETY * inv_root8(err))


@jit
def _stages(model, p, t, y, h, K, ytmp, n, has_sw):
    """Stages 1..11 (K[0] = f(t, y) given) and K[12] = f(t+h, y_new); y_new in ytmp.
    Returns the rhs status (non-zero: a stage state was invalid, e.g. journal contact) and,
    for a model with switching surfaces, the smallest branch margin over the stage states
    (a negative value reveals an excursion off the frozen branch inside the step)."""
    mmin = np.inf
    for s in range(1, N_STAGES):
        stage_state(s, y, h, K, ytmp, n)
        st = rhs(model, t + C[s] * h, ytmp, p, K[s])
        if st != 0:
            return st, mmin
        if has_sw:
            mmin = min(mmin, switch_value(model, t + C[s] * h, ytmp, p))
    end_state(y, h, K, ytmp, n)
    return rhs(model, t + h, ytmp, p, K[N_STAGES]), mmin


@jit
def _dense(model, p, t, y, ynew, h, K, ytmp, F, n):
    """Extra stages 13..15 and the 7 interpolation coefficient rows F (scipy's layout)."""
    for s in range(N_STAGES + 1, N_EXT):
        stage_state(s, y, h, K, ytmp, n)
        st = rhs(model, t + C[s] * h, ytmp, p, K[s])
        if st != 0:
            return st
    dense_rows(y, ynew, h, K, F, n)
    return 0


@jit
def _capture_hermite(y0, y1, f0, f1, t, h, t_new, t_out, y_out, k_out, ytmp, n):
    """:func:`gearfmu.integrate.core.capture_dense` with the cubic Hermite interpolant of the
    step (end states and slopes) instead of the dense output."""
    while k_out < t_out.shape[0] and t_out[k_out] < t_new:
        x = (t_out[k_out] - t) / h
        x2 = x * x
        x3 = x2 * x
        a0 = 2.0 * x3 - 3.0 * x2 + 1.0
        b0 = (x3 - 2.0 * x2 + x) * h
        a1 = 3.0 * x2 - 2.0 * x3
        b1 = (x3 - x2) * h
        for i in range(n):
            y_out[k_out, i] = a0 * y0[i] + b0 * f0[i] + a1 * y1[i] + b1 * f1[i]
        k_out += 1
    return k_out


@jit
def _cleared(model, p, r):
    """``r`` (the result of :func:`_integrate`, evaluated first) after the model's frozen
    branch in ``p`` is cleared."""
    clear_mode(model, p)
    return r


@jit
def integrate(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps,
              t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev, y_ev):
    """See :func:`_integrate`; afterwards the model's frozen branch in ``p`` is cleared, so
    that direct rhs evaluations outside the integrator use the branch of the state."""
    return _cleared(model, p, _integrate(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps,
                                         t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev,
                                         y_ev, False, False))


@jit
def integrate_cubic_out(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps,
                        t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev, y_ev):
    """:func:`integrate` with the outputs at ``t_out`` from the cubic Hermite interpolant of
    each step (its end states and slopes, which the method has anyway) instead of the
    7th-order dense output, which costs three more stages per step: for sampling a signal
    (e.g. a force's extremes over an interval) where O(h^4) interpolation error is far below
    the sampling error. Events and switching surfaces still use the dense output."""
    return _cleared(model, p, _integrate(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps,
                                         t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev,
                                         y_ev, True, False))


@jit
def integrate_to_switch(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps,
                        t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev, y_ev, cubic_out):
    """:func:`integrate` (``cubic_out``: :func:`integrate_cubic_out`) that stops where the
    state reaches a switching surface before ``t_end``: status ``SWITCHED``, ``t`` the
    crossing (located on the dense output like every truncated step), ``y`` the state
    there and ``h_next`` the step the run continues with. Called again from there with
    that ``h_next``, it takes the steps an uninterrupted run takes, bit for bit: the
    integrator state is exactly ``(t, y, h)``, and the stop comes after the restart on the
    new branch that the uninterrupted run makes at the same point."""
    return _cleared(model, p, _integrate(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps,
                                         t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev,
                                         y_ev, cubic_out, True))


@jit
def _integrate(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps,
               t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev, y_ev, cubic_out,
               stop_switch):
    """Integrate from ``(t0, y)`` to ``t_end`` (> t0), updating ``y`` in place.

    Parameters
    ----------
    h : float
        Step size to try first (the ``h`` returned by the previous call to continue a run);
        ``<= 0`` selects one automatically.
    atol, rtol : (n,) arrays
        Per-component tolerances.
    hmax : float
        Largest step (``inf`` for none).
    t_out : (m,) array
        Output times, increasing, within [t0, t_end]; ``y_out[k]`` receives y(t_out[k]).
    ev_a, ev_c, ev_period, ev_dir
        Event surface ``ev_a . y = ev_c + k ev_period``; direction +1 (increasing), -1, 0 (both).
        ``t_ev``/``y_ev`` receive the crossings (capacity ``len(t_ev)``; 0 disables events;
        crossings beyond the capacity are counted in ``n_events``, up to 2^53, not located).
    stop_switch : bool
        Return ``SWITCHED`` at the first switching-surface crossing before ``t_end``
        (:func:`integrate_to_switch`).

    Returns
    -------
    (status, t, h_next, n_accepted, n_rejected, n_fev, n_out, n_events)
        ``t`` is where integration stopped (``t_end`` on success; the last accepted time
        otherwise, with ``y`` the state there).
    """
    n = y.shape[0]
    K = np.empty((N_EXT, n))
    ytmp = np.empty(n)
    ynew = np.empty(n)
    F = np.empty((7, n))
    f1 = np.empty(n)
    n_out = t_out.shape[0]
    use_ev = t_ev.shape[0] > 0
    n_ev = 0
    nacc = 0
    nrej = 0
    nfev = 0
    t = t0
    k_out, has_sw, st = start_run(model, p, t0, y, t_out, y_out, K[0], n)
    nfev += 1
    if st != OK or not (t_end > t0):
        return st, t, h, nacc, nrej, nfev, k_out, n_ev
    if not (h > 0.0):
        h = initial_step(model, p, t0, y, K[0], t_end, atol, rtol, ytmp, f1)
        nfev += 1
    h = min(h, hmax)
    g_old = dot(ev_a, y, n) if use_ev else 0.0
    ndom = 0
    nclean = 0
    while t < t_end:
        if nacc + nrej >= max_steps:
            return MAX_STEPS, t, h, nacc, nrej, nfev, k_out, n_ev
        t, h, h_prop, clipped, min_step, k_out, go = begin_step(t, h, t_end, y, t_out, y_out,
                                                                k_out, n)
        if go != STEP:
            return go, t, h, nacc, nrej, nfev, k_out, n_ev
        rejected = False
        verdict = RETRY
        hit = False
        while verdict == RETRY:
            st, stage_margin = _stages(model, p, t, y, h, K, ynew, n, has_sw)
            nfev += N_STAGES
            if st != 0:
                hit = True
                ndom += 1
                if ndom > SLIDE_RETRIES:   # sliding along the wall (core.SLIDE_RETRIES)
                    return st, t, h, nacc, nrej, nfev, k_out, n_ev
            verdict, h, factor, st, nrej, rejected, clipped = judge_attempt(
                st, K, h, y, ynew, atol, rtol, n, min_step, rejected, clipped, nrej)
        if verdict != ACCEPT:
            return st, t, h, nacc, nrej, nfev, k_out, n_ev
        ndom, nclean = wall_count(ndom, nclean, hit)
        for i in range(n):
            if not math.isfinite(ynew[i]):
                return NONFINITE, t, h, nacc, nrej, nfev, k_out, n_ev
        t_new = t_end if clipped else t + h
        # a step leaving the frozen branch is truncated at the switching surface; an
        # excursion that leaves and re-enters inside the step (a grazing contact) shows in the
        # stage states: then the dense output is scanned, and if the excursion is too short
        # for the scan the step is halved
        dense_ok = False
        truncated = False
        xmax = 1.0
        if has_sw and (switch_value(model, t_new, ynew, p) < 0.0 or stage_margin < -GRAZE_TOL):
            st = _dense(model, p, t, y, ynew, h, K, ytmp, F, n)
            nfev += 3
            if st != 0:
                return st, t, h, nacc, nrej, nfev, k_out, n_ev
            dense_ok = True
            truncated, xmax, t_new, h, nrej, clipped, again = switch_step(
                DENSE_DOP853, model, p, F, y, ytmp, n, stage_margin, t, t_new, h, nrej, clipped,
                min_step, ynew, n)
            if again:
                continue
        # dense output, computed only when a requested output or an event lies in the step
        # (outputs by cubic Hermite instead when cubic_out, unless the dense output exists)
        need_out = k_out < n_out and t_out[k_out] < t_new
        need_dense = need_out and (dense_ok or not cubic_out)
        g_new, lo, hi = step_event_levels(use_ev, ev_a, ynew, n, g_old, ev_c, ev_period, ev_dir)
        if hi >= lo:
            need_dense = True
        if need_dense and not dense_ok:
            st = _dense(model, p, t, y, ynew, h, K, ytmp, F, n)
            nfev += 3
            if st != 0:
                return st, t, h, nacc, nrej, nfev, k_out, n_ev
            dense_ok = True
        if need_out:
            if dense_ok:
                k_out = capture_dense(DENSE_DOP853, F, y, t, h, t_new, t_out, y_out, k_out, ytmp, n)
            else:  # cubic_out on a step that is not truncated: K[N_STAGES] = f(t + h, ynew)
                k_out = _capture_hermite(y, ynew, K[0], K[N_STAGES], t, h, t_new, t_out, y_out,
                                         k_out, ytmp, n)
        if use_ev and hi >= lo:
            n_ev = locate_events(DENSE_DOP853, F, y, t, h, ev_a, ev_c, ev_period, lo, hi,
                                 g_old, g_new, xmax, t_ev, y_ev, n_ev, ytmp, n)
        # accept
        for i in range(n):
            y[i] = ynew[i]
            K[0, i] = K[N_STAGES, i]
        t = t_new
        g_old = g_new
        nacc += 1
        switched = truncated or (has_sw and switch_value(model, t, y, p) < 0.0)
        if switched:
            # restart on the new branch at the surface
            set_mode(model, t, y, p)
            st = rhs(model, t, y, p, K[0])
            nfev += 1
            if st != 0:
                return st, t, h, nacc, nrej, nfev, k_out, n_ev
        k_out = capture_at(t, y, t_out, y_out, k_out, n)
        h = next_step(h * factor, clipped, h_prop, hmax)
        if stop_switch and switched and t < t_end:
            return SWITCHED, t, h, nacc, nrej, nfev, k_out, n_ev
    return OK, t, h, nacc, nrej, nfev, k_out, n_ev
