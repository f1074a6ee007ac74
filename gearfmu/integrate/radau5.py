r"""Radau IIA of order 5 (RADAU5) for stiff models, the whole loop in numba.

The method and its implementation follow Hairer & Wanner, *Solving Ordinary Differential
Equations II* (2nd ed.), section IV.8, and their code RADAU5:

* **Simplified Newton** on the collocation equations, with the transformation ``T`` of
  :mod:`._radau5_coefficients` (eq. IV.8.18) that splits the ``3n`` system into one real
  system with ``gamma/h I - J`` and one complex system with ``(alpha + i beta)/h I - J``,
  factored by the LU of :mod:`._radau5_linalg` (no LAPACK; for the mechanical models the
  second-order reduction to ``n/2`` unknowns; sparse matrices such as the trains' in their
  recorded fill pattern, :func:`._radau5_linalg.structure` after each Jacobian). Starting values are
  the previous step's collocation polynomial extrapolated (eq. IV.8.23); the iteration
  stops when ``theta/(1 - theta) ||dZ|| <= kappa Tol`` (eq. IV.8.10-8.11, RADAU5's FNEWT),
  and a slow contraction shortens the step before the iteration limit (RADAU5's DYTH rule).
* **Error estimate** ``err = (I - h gamma0 J)^-1 (gamma0 h f(t, y) + sum e_i z_i)``
  (eq. IV.8.19-8.20): the filter by ``(I - h gamma0 J)^-1`` keeps the estimate bounded for
  stiff components; after a rejected (or the first) step it is re-evaluated with
  ``f(t, y + err)`` (eq. IV.8.21).
* **Step control** with RADAU5's safety factor from the Newton count and **Gustafsson's
  predictive controller** (eq. IV.8.25): ``h_new = h / max(quot, quot_gus)``.
* **Jacobian and LU reuse** (RADAU5's rules): after an accepted step the Jacobian is kept
  when the Newton contraction ``theta <= 0.001``; if also ``1 <= h_new/h <= 1.2`` the step
  size and the factorisation are kept (``0.99 .. 2`` for systems of ``LARGE`` unknowns or
  more, RADAU5's advice for large full systems: there the LU dominates). A rejected step recomputes the Jacobian unless it was
  computed at this step's start, in which case only the factorisation is redone.
* **Dense output**: the collocation polynomial of degree 3 through ``y_n`` and the stages
  (RADAU5's CONTR5).
* **Tolerances** are transformed as in RADAU5 (``rtol' = 0.1 rtol^(2/3)``, ``atol' = rtol'
  atol/rtol``) because the embedded estimate is of order 3: a given ``rtol`` then means a
  global accuracy of about ``rtol``, as for DOP853 (tests).

Same contract as :func:`gearfmu.integrate.dop853.integrate` (same arguments, same return
tuple, same status codes): the state is exactly ``(t, y, h)`` (every call starts with
``f(t, y)``, a fresh Jacobian and zero Newton starting values, so a restored state replays
bit for bit); outputs on a time grid from the dense output; crossings of
``a . y = c + k period`` located on the dense output; the backlash branch frozen over each
step. A step that leaves its branch is not cut on the interpolant in its middle (the
collocation polynomial is only O(h^4) there): it is redone with the length that ends just
past the switching surface, and that step is cut on its own dense output within
``X_NEAR`` of its end, where the polynomial interpolates ``y_{n+1}`` with slope
``f(t_{n+1}, y_{n+1})`` (the node ``c3 = 1``), so the cut state is as accurate as the step.

No libm function in the loop (portable bits): fractional powers are ``sqrt`` or
:func:`_root` (Newton's method, arithmetic only).
"""
from __future__ import annotations

import math

import numpy as np

from gearfmu._jit import jit
from gearfmu.integrate import _radau5_coefficients as _co
from gearfmu.integrate import _radau5_linalg as _la
from gearfmu.integrate.core import (DENSE_RADAU, GRAZE_TOL, MAX_STEPS, NONFINITE, OK,
                                    STEP, STEP_TOO_SMALL, at_switch, begin_step, capture_at,
                                    capture_dense, dense_eval, dot, step_event_levels, event_root,
                                    locate_events, next_step, switch_root, SLIDE_RETRIES,
                                    wall_count)
from gearfmu.physics.fmath import ipow
from gearfmu.physics.jacobian import jac, second_order
from gearfmu.physics.rhs import GEARPAIR5, GEARPAIR6, LINEAR, TRAIN, clear_mode, rhs, set_mode, switch_value

C1, C2, C1M1, C2M1, C1MC2 = _co.C1, _co.C2, _co.C1M1, _co.C2M1, _co.C1MC2
DD1, DD2, DD3 = _co.DD1, _co.DD2, _co.DD3
U1, ALPH, BETA = _co.GAMMA, _co.ALPHA, _co.BETA
TI11, TI12, TI13, TI21, TI22, TI23, TI31, TI32, TI33 = (
    _co.TI11, _co.TI12, _co.TI13, _co.TI21, _co.TI22, _co.TI23, _co.TI31, _co.TI32, _co.TI33)
#: T and T^-1 by rows, for :func:`_set_pair`
T_ROWS = (_co.T11, _co.T12, _co.T13, _co.T21, _co.T22, _co.T23, _co.T31, _co.T32, _co.T33)
TI_ROWS = (TI11, TI12, TI13, TI21, TI22, TI23, TI31, TI32, TI33)

UROUND = 2.220446049250313e-16
NIT = 7             # Newton iterations per step at most (RADAU5 IWORK(3))
SAFE = 0.9          # safety factor (WORK(2))
THET = 0.001        # Jacobian reuse threshold on the Newton contraction (WORK(3))
QUOT1 = 1.0         # keep h and the LU when QUOT1 <= h_new/h <= QUOT2 (WORK(5), WORK(6))
QUOT2 = 1.2
#: RADAU5's advice for large full systems (WORK(5) = 0.99, WORK(6) = 2), used from this many
#: unknowns of the factored systems on: there the LU pair dominates a step (the complete
#: train, 170: 4.5 ms per pair against ~0.2 ms for the rest of a step)
LARGE = 64
QUOT1_LARGE = 0.99
QUOT2_LARGE = 2.0
FACL = 5.0          # 1/8 <= h_new/h <= 5 (WORK(8) = 0.2, WORK(9) = 8)
FACR = 0.125
CFAC = SAFE * (1 + 2 * NIT)
H_START = 1e-6      # RADAU5's first step when none is given (kernel time units)
X_NEAR = 0.02       # a branch leaving the step within this fraction of its end is cut there
#: statistics returned by :func:`integrate_stats` (indices)
ST_JAC, ST_LU, ST_NEWTON, ST_SWITCH_REDO = 0, 1, 2, 3


@jit(inline="always")
def _set_pair(X, Y, M, i, x1, x2, x3):
    """Column ``i`` of a pair of stage blocks related by the transformation ``T`` (HW II,
    section IV.8: ``W = T^-1 Z``): ``X[:, i] = x`` and ``Y[:, i] = M x``, ``M`` by rows
    (``TI_ROWS`` for ``(X, Y) = (Z, W)``, ``T_ROWS`` for ``(W, Z)``)."""
    X[0, i] = x1
    X[1, i] = x2
    X[2, i] = x3
    Y[0, i] = M[0] * x1 + M[1] * x2 + M[2] * x3
    Y[1, i] = M[3] * x1 + M[4] * x2 + M[5] * x3
    Y[2, i] = M[6] * x1 + M[7] * x2 + M[8] * x3


@jit(inline="always")
def _err_norm(E1, ip1, J, n, so, fac1, cr, wr, scal, S):
    """RADAU5's error estimate (ESTRAD): ``cr`` <- (fac1 I - J)^-1 cr with the real factors,
    then its scaled RMS norm, at least 1e-10."""
    _la.solve_real(E1, ip1, J, n, so, fac1, cr, wr, S)
    err = 0.0
    for i in range(n):
        e = cr[i] / scal[i]
        err += e * e
    return max(math.sqrt(err / n), 1e-10)


@jit
def _redo_past(x, h, min_step, nrej, stats):
    """A crossing (switching surface or event) at ``x`` of the step, not within ``X_NEAR`` of
    its end: the step is redone to end just past it, ``h x (1 + X_NEAR / 2)`` (a rejection
    and an ``ST_SWITCH_REDO``) while that is above ``1e3 min_step``; returns
    ``(redo, h, nrej)``."""
    if x < 1.0 - X_NEAR and x * h > 1e3 * min_step:
        stats[ST_SWITCH_REDO] += 1
        return True, h * (x * (1.0 + 0.5 * X_NEAR)), nrej + 1
    return False, h, nrej


@jit
def _root(x, k):
    """x^(1/k) for x > 0 and integer k >= 1, by Newton's method on y^k = x after scaling x
    into [1, 2^k) by exact powers of two (only + - * /: the same bits everywhere)."""
    if x == 1.0 or k == 1 or not (x < np.inf) or not (x > 0.0):
        return x
    base = ipow(2.0, k)
    s = 1.0
    while x >= base:
        x /= base
        s *= 2.0
    while x < 1.0:
        x *= base
        s *= 0.5
    y = 2.0                    # >= x^(1/k): Newton from above decreases monotonically
    for _ in range(100):
        yk1 = ipow(y, k - 1)
        ynew = y - (yk1 * y - x) / (k * yk1)
        if not (ynew < y):
            break
        y = ynew
    yk1 = ipow(y, k - 1)
    return s * (y - (yk1 * y - x) / (k * yk1))     # one more step, either way


@jit
def has_analytic_jacobian(model):
    """The models of :mod:`gearfmu.physics.jacobian` (others use finite differences)."""
    return model == LINEAR or model == GEARPAIR6 or model == GEARPAIR5 or model == TRAIN


@jit
def jac_fd(model, t, y, p, f0, J, ytmp, ftmp, so):
    """Forward-difference Jacobian (RADAU5's default: ``delta = sqrt(uround max(1e-5, |y_j|))``);
    with the second-order structure the rows ``x' = v`` are set exactly."""
    n = y.shape[0]
    for i in range(n):
        ytmp[i] = y[i]
    r0 = n // 2 if so else 0
    if so:
        for i in range(r0):
            for k in range(n):
                J[i, k] = 0.0
            J[i, r0 + i] = 1.0
    for k in range(n):
        d = math.sqrt(UROUND * max(1e-5, abs(y[k])))
        ytmp[k] = y[k] + d
        st = rhs(model, t, ytmp, p, ftmp)
        ytmp[k] = y[k]
        if st != 0:
            return st
        for i in range(r0, n):
            J[i, k] = (ftmp[i] - f0[i]) / d
    return 0


@jit
def integrate(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps,
              t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev, y_ev):
    """Radau IIA integration with the arguments and results of
    :func:`gearfmu.integrate.dop853.integrate` (analytic Jacobian where the model has one)."""
    stats = np.zeros(4, dtype=np.int64)
    r = _integrate(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps, t_out, y_out,
                   ev_a, ev_c, ev_period, ev_dir, t_ev, y_ev, not has_analytic_jacobian(model),
                   0.0, stats)
    clear_mode(model, p)
    return r


@jit
def integrate_stats(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps,
                    t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev, y_ev, fd_jac,
                    newton_tol, stats):
    """:func:`integrate` with the choices ``fd_jac`` (finite-difference Jacobian) and
    ``newton_tol`` (RADAU5's FNEWT; 0: its default) and counts in ``stats`` (int64, 4:
    Jacobians, factorisations, Newton iterations, steps redone to end at a switching
    surface)."""
    r = _integrate(model, p, t0, y, t_end, h, atol, rtol, hmax, max_steps, t_out, y_out,
                   ev_a, ev_c, ev_period, ev_dir, t_ev, y_ev,
                   fd_jac or not has_analytic_jacobian(model), newton_tol, stats)
    clear_mode(model, p)
    return r


@jit
def _stage_rhs(model, p, t, h, y, Z, FZ, ytmp, n):
    """f at the three stage states y + Z_s into FZ; the rhs status."""
    for s in range(3):
        for i in range(n):
            ytmp[i] = y[i] + Z[s, i]
        cs = C1 if s == 0 else (C2 if s == 1 else 1.0)
        st = rhs(model, t + cs * h, ytmp, p, FZ[s])
        if st != 0:
            return st
    return 0


@jit
def _integrate(model, p, t0, y, t_end, h, atol_in, rtol_in, hmax, max_steps,
               t_out, y_out, ev_a, ev_c, ev_period, ev_dir, t_ev, y_ev, fd_jac, newton_tol,
               stats):
    """The RADAU5 loop (module docstring); arguments and return as
    :func:`gearfmu.integrate.dop853.integrate`."""
    n = y.shape[0]
    so = second_order(model) and n % 2 == 0
    m = n // 2 if so else n
    # RADAU5's tolerance transformation
    atol = np.empty(n)
    rtol = np.empty(n)
    tolst = np.inf
    amin = np.inf
    for i in range(n):
        if rtol_in[i] > 0.0:
            r = 0.1 * ipow(_root(rtol_in[i], 3), 2)
            atol[i] = r * atol_in[i] / rtol_in[i]
            rtol[i] = r
            tolst = min(tolst, r)
        else:
            atol[i] = 0.1 * ipow(_root(atol_in[i], 3), 2) if atol_in[i] > 0.0 else 0.0
            rtol[i] = 0.0
        if atol[i] > 0.0:
            amin = min(amin, atol[i])
    if tolst == np.inf:
        tolst = amin
    quot1 = QUOT1_LARGE if m >= LARGE else QUOT1
    quot2 = QUOT2_LARGE if m >= LARGE else QUOT2
    fnewt = newton_tol if newton_tol > 0.0 else max(10.0 * UROUND / tolst, min(0.03, math.sqrt(tolst)))
    J = np.empty((n, n))
    E1 = np.empty((m, m))
    E2r = np.empty((m, m))
    E2i = np.empty((m, m))
    ip1 = np.empty(m, dtype=np.int64)
    ip2 = np.empty(m, dtype=np.int64)
    S = _la.structure_array(n, so)       # the Newton matrices' sparsity (_radau5_linalg)
    Z = np.zeros((3, n))
    W = np.zeros((3, n))           # transformed stage increments (Hairer's F1, F2, F3)
    FZ = np.empty((3, n))
    CONT = np.zeros((4, n))        # collocation polynomial of the last accepted step
    CN = np.zeros((4, n))          # ... of the step being tried
    f0 = np.empty(n)
    ftmp = np.empty(n)
    ytmp = np.empty(n)
    ynew = np.empty(n)
    scal = np.empty(n)
    cr = np.empty(n)
    ci = np.empty(n)
    wr = np.empty(m)
    wi = np.empty(m)
    wq = np.empty(m)
    use_ev = t_ev.shape[0] > 0
    k_out = 0
    n_ev = 0
    nacc = 0
    nrej = 0
    nfev = 0
    t = t0
    k_out = capture_at(t0, y, t_out, y_out, k_out, n)
    has_sw = set_mode(model, t, y, p)
    st = rhs(model, t, y, p, f0)
    nfev += 1
    if st != 0:
        return st, t, h, nacc, nrej, nfev, k_out, n_ev
    if not (t_end > t0):
        return OK, t, h, nacc, nrej, nfev, k_out, n_ev
    if not (h > 0.0):
        h = H_START
    h = min(h, hmax)
    for i in range(n):
        scal[i] = atol[i] + rtol[i] * abs(y[i])
    g_old = dot(ev_a, y, n) if use_ev else 0.0
    need_jac = True
    h_lu = -1.0            # step size of the current factorisation (-1: none)
    caljac = False
    first = True           # no step accepted yet in this call
    startn = True          # zero Newton starting values (first step, after a branch switch)
    reject = False
    faccon = 1.0
    theta = THET
    hold = h
    hacc = h
    erracc = 1e-2
    naccpt = 0
    hnew = h
    quot = 1.0
    err = 1.0
    g_new = 0.0
    lo = 0.0
    hi = -1.0
    ndom = 0
    nclean = 0
    while t < t_end:
        t, h, h_prop, clipped, min_step, k_out, go = begin_step(t, h, t_end, y, t_out, y_out,
                                                                k_out, n)
        if go != STEP:
            return go, t, h, nacc, nrej, nfev, k_out, n_ev
        # ---- attempts of one step, until accepted
        hit = False
        while True:
            if nacc + nrej >= max_steps:
                return MAX_STEPS, t, h, nacc, nrej, nfev, k_out, n_ev
            if h < min_step:
                return STEP_TOO_SMALL, t, h, nacc, nrej, nfev, k_out, n_ev
            if need_jac:
                if fd_jac:
                    st = jac_fd(model, t, y, p, f0, J, ytmp, ftmp, so)
                    nfev += n
                else:
                    st = jac(model, t, y, p, J)
                if st != 0:
                    return st, t, h, nacc, nrej, nfev, k_out, n_ev
                _la.structure(J, n, so, S)
                stats[ST_JAC] += 1
                need_jac = False
                caljac = True
                h_lu = -1.0
            fac1 = U1 / h
            alphn = ALPH / h
            betan = BETA / h
            if h != h_lu:
                ier = _la.decomp_real(J, n, so, fac1, E1, ip1, S)
                if ier == 0:
                    ier = _la.decomp_complex(J, n, so, alphn, betan, E2r, E2i, ip2, S)
                stats[ST_LU] += 1
                if ier != 0:          # singular Newton matrix: halve the step
                    h *= 0.5
                    clipped = False
                    nrej += 1
                    reject = True
                    continue
                h_lu = h
            # starting values: the last collocation polynomial extrapolated (eq. IV.8.23)
            if startn:
                for s in range(3):
                    for i in range(n):
                        Z[s, i] = 0.0
                        W[s, i] = 0.0
            else:
                c3q = h / hold
                c1q = C1 * c3q
                c2q = C2 * c3q
                for i in range(n):
                    ak1 = CONT[1, i]
                    ak2 = CONT[2, i]
                    ak3 = CONT[3, i]
                    z1 = c1q * (ak1 + (c1q - C2M1) * (ak2 + (c1q - C1M1) * ak3))
                    z2 = c2q * (ak1 + (c2q - C2M1) * (ak2 + (c2q - C1M1) * ak3))
                    z3 = c3q * (ak1 + (c3q - C2M1) * (ak2 + (c3q - C1M1) * ak3))
                    _set_pair(Z, W, TI_ROWS, i, z1, z2, z3)
            # ---- simplified Newton iteration
            faccon = _root(ipow(max(faccon, UROUND), 4), 5)        # faccon^0.8
            theta = THET
            newt = 0
            dynold = 0.0
            thqold = 0.0
            outcome = 0           # 1 converged, 2 slow (h *= hhfac), 3 failed (h *= 0.5)
            hhfac = 0.5
            while outcome == 0:
                if newt >= NIT:
                    outcome = 3
                    break
                st = _stage_rhs(model, p, t, h, y, Z, FZ, ytmp, n)
                nfev += 3
                if st != 0:
                    hit = True
                    ndom += 1
                    if h < 1e3 * min_step or ndom > SLIDE_RETRIES:   # reached or sliding
                        return st, t, h, nacc, nrej, nfev, k_out, n_ev
                    outcome = 4           # a stage left the domain (journal contact)
                    break
                for i in range(n):
                    a1 = FZ[0, i]
                    a2 = FZ[1, i]
                    a3 = FZ[2, i]
                    ytmp[i] = TI11 * a1 + TI12 * a2 + TI13 * a3 - W[0, i] * fac1
                    cr[i] = TI21 * a1 + TI22 * a2 + TI23 * a3 - W[1, i] * alphn + W[2, i] * betan
                    ci[i] = TI31 * a1 + TI32 * a2 + TI33 * a3 - W[2, i] * alphn - W[1, i] * betan
                _la.solve_pair(E1, ip1, E2r, E2i, ip2, J, n, so, fac1, alphn, betan, ytmp, cr,
                               ci, wq, wr, wi, S)
                newt += 1
                stats[ST_NEWTON] += 1
                dyno = 0.0
                for i in range(n):
                    d1 = ytmp[i] / scal[i]
                    d2 = cr[i] / scal[i]
                    d3 = ci[i] / scal[i]
                    dyno += d1 * d1 + d2 * d2 + d3 * d3
                dyno = math.sqrt(dyno / (3 * n))
                if not math.isfinite(dyno):
                    outcome = 3
                    break
                if newt > 1 and newt < NIT:
                    thq = dyno / dynold
                    theta = thq if newt == 2 else math.sqrt(thq * thqold)
                    thqold = thq
                    if theta < 0.99:
                        faccon = theta / (1.0 - theta)
                        dyth = faccon * dyno * ipow(theta, NIT - 1 - newt) / fnewt
                        if dyth >= 1.0:
                            qnewt = max(1e-4, min(20.0, dyth))
                            hhfac = 0.8 / _root(qnewt, 4 + NIT - 1 - newt)
                            outcome = 2
                            break
                    else:
                        outcome = 3
                        break
                dynold = max(dyno, UROUND)
                for i in range(n):
                    f1i = W[0, i] + ytmp[i]
                    f2i = W[1, i] + cr[i]
                    f3i = W[2, i] + ci[i]
                    _set_pair(W, Z, T_ROWS, i, f1i, f2i, f3i)
                if faccon * dyno <= fnewt:
                    outcome = 1
            if outcome != 1:
                # unexpected rejection: shorten the step, new LU (and Jacobian unless fresh)
                if outcome == 2:
                    h *= hhfac
                elif outcome == 4:
                    h *= 0.25
                else:
                    h *= 0.5
                clipped = False
                reject = True
                nrej += 1
                if not caljac:
                    need_jac = True
                continue
            # ---- error estimate (ESTRAD)
            hee1 = DD1 / h
            hee2 = DD2 / h
            hee3 = DD3 / h
            for i in range(n):
                f2 = hee1 * Z[0, i] + hee2 * Z[1, i] + hee3 * Z[2, i]
                ftmp[i] = f2
                cr[i] = f2 + f0[i]
            err = _err_norm(E1, ip1, J, n, so, fac1, cr, wr, scal, S)
            if err >= 1.0 and (first or reject):
                for i in range(n):
                    ytmp[i] = y[i] + cr[i]
                st = rhs(model, t, ytmp, p, ci)
                nfev += 1
                if st == 0:
                    for i in range(n):
                        cr[i] = ci[i] + ftmp[i]
                    err = _err_norm(E1, ip1, J, n, so, fac1, cr, wr, scal, S)
            if not math.isfinite(err):
                err = 1e10
            # ---- new step size (RADAU5, Gustafsson's predictive controller)
            fac = min(SAFE, CFAC / (newt + 2 * NIT))
            quot = max(FACR, min(FACL, math.sqrt(math.sqrt(err)) / fac))
            hnew = h / quot
            if err >= 1.0:
                reject = True
                if first:
                    h *= 0.1
                else:
                    h = hnew
                clipped = False
                nrej += 1
                if not caljac:
                    need_jac = True
                continue
            # the error test passed: the step's end state and collocation polynomial
            for i in range(n):
                z1 = Z[0, i]
                z2 = Z[1, i]
                z3 = Z[2, i]
                ynew[i] = y[i] + z3
                CN[0, i] = ynew[i]
                CN[1, i] = (z2 - z3) / C2M1
                ak = (z1 - z2) / C1MC2
                acont3 = (ak - z1 / C1) / C2
                CN[2, i] = (ak - CN[1, i]) / C1M1
                CN[3, i] = CN[2, i] - acont3
            nonfinite = False
            for i in range(n):
                if not math.isfinite(ynew[i]):
                    nonfinite = True
            if nonfinite:
                return NONFINITE, t, h, nacc, nrej, nfev, k_out, n_ev
            t_new = t_end if clipped else t + h
            truncated = False
            xmax = 1.0
            if has_sw:
                # the branch margin at the stage states (the last one is the step's end)
                margin = np.inf
                for s in range(2):
                    for i in range(n):
                        ytmp[i] = y[i] + Z[s, i]
                    margin = min(margin, switch_value(model, t + (C1 if s == 0 else C2) * h, ytmp, p))
                end_margin = switch_value(model, t_new, ynew, p)
                margin = min(margin, end_margin)
                if end_margin < 0.0 or margin < -GRAZE_TOL:
                    xs = switch_root(DENSE_RADAU, model, p, t, h, CN, y, ytmp, n)
                    if xs > 0.0 and xs < 1.0:
                        # redo the step so that it ends just past the surface
                        redo, h, nrej = _redo_past(xs, h, min_step, nrej, stats)
                        if redo:
                            clipped = False
                            continue
                    truncated, xmax, t_new, h, nrej, clipped, again = at_switch(
                        DENSE_RADAU, CN, y, xs, 0.0, margin, t, t_new, h, nrej, clipped, True,
                        min_step, ynew, n)
                    if again:
                        continue
            # an event crossing in the step's middle: redo the step to end just past it,
            # so that the crossing is located within X_NEAR of the end (as the switching)
            g_new, lo, hi = step_event_levels(use_ev, ev_a, ynew, n, g_old, ev_c, ev_period,
                                              ev_dir)
            if hi >= lo:
                level = ev_c + (lo if g_new > g_old else hi) * ev_period
                xe = event_root(DENSE_RADAU, CN, y, ev_a, level, g_old - level, g_new - level,
                                xmax, ytmp, n)
                redo, h, nrej = _redo_past(xe, h, min_step, nrej, stats)
                if redo:
                    clipped = False
                    continue
            break
        # ---- accepted: Gustafsson's step-size prediction
        ndom, nclean = wall_count(ndom, nclean, hit)
        naccpt += 1
        if naccpt > 1:
            facgus = (hacc / h) * math.sqrt(math.sqrt(err * err / erracc)) / SAFE
            facgus = max(FACR, min(FACL, facgus))
            quot = max(quot, facgus)
            hnew = h / quot
        hacc = h
        erracc = max(1e-2, err)
        # outputs and events from the collocation polynomial
        k_out = capture_dense(DENSE_RADAU, CN, y, t, h, t_new, t_out, y_out, k_out, ytmp, n)
        if use_ev and hi >= lo:
            n_ev = locate_events(DENSE_RADAU, CN, y, t, h, ev_a, ev_c, ev_period, lo, hi,
                                 g_old, g_new, xmax, t_ev, y_ev, n_ev, ytmp, n)
        for i in range(n):
            y[i] = ynew[i]
            for r4 in range(4):
                CONT[r4, i] = CN[r4, i]
        hold = h
        t = t_new
        g_old = g_new
        nacc += 1
        first = False
        caljac = False
        startn = False
        if truncated or (has_sw and switch_value(model, t, y, p) < 0.0):
            # restart on the new branch at the surface: new Jacobian, zero starting values
            set_mode(model, t, y, p)
            need_jac = True
            startn = True
        st = rhs(model, t, y, p, f0)
        nfev += 1
        if st != 0:
            return st, t, h, nacc, nrej, nfev, k_out, n_ev
        for i in range(n):
            scal[i] = atol[i] + rtol[i] * abs(y[i])
        k_out = capture_at(t, y, t_out, y_out, k_out, n)
        hnew = min(hnew, hmax)
        if reject:
            hnew = min(hnew, h)
        reject = False
        if clipped:
            h = next_step(hnew, clipped, h_prop, hmax)
            break
        qt = hnew / h
        if theta <= THET and qt >= quot1 and qt <= quot2 and not need_jac:
            continue                      # keep h, the Jacobian and the LU
        h = hnew
        if theta > THET:
            need_jac = True
    return OK, t, h, nacc, nrej, nfev, k_out, n_ev
