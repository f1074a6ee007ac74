r"""DOP853 with the variational equations: the state and a set of directional derivatives.

:func:`integrate_variational` integrates ``y' = f(t, y)`` together with
``Phi' = J(t, y) Phi`` (``J = df/dy`` from the analytic model Jacobians of
:mod:`gearfmu.physics.jacobian`; ``Phi`` an ``n x m`` matrix: the fundamental matrix for
``Phi(t0) = I``, or ``m`` directional derivatives of the flow). It is the loop of
:func:`gearfmu.integrate.dop853.integrate` on the augmented vector ``(y, vec Phi)`` with

* **error control on the state and on Phi**: the error norm of the state is that of
  :func:`~gearfmu.integrate.dop853.integrate` (same stages, same tolerances), and ``Phi`` gets
  the same norm with the tolerances of its row (``d y_i / d y0`` those of ``y_i``); a step
  is accepted when both are below 1 and the next step follows the larger. ``Phi`` is
  integrated by the same 8th-order Runge-Kutta method on these steps. Controlling the
  state alone is not enough: on a constant solution (an equilibrium, e.g. the static state
  of the gear pair with constant mesh stiffness and no transmission error) the state's
  local error vanishes, the step grows by the maximal factor until it spans most of the
  period (6 steps for T = 4.36 at Omega1 = 0.045, the last 3.8 long), far outside the
  method's stability region for the bearing modes in ``Phi' = J Phi``, and the monodromy
  came out with a multiplier 8.9e4 where the flow has 0.976. With ``Phi`` in the norm
  the same run takes 35 steps and the multipliers equal ``exp(lambda T)`` of the
  linearised model to 2e-10. On orbits with motion the state's error usually dominates
  (rattling orbits: about twice the plain integrator's steps, states equal to the plain
  integration within the tolerance, not bit for bit);
* **the backlash switching surfaces** handled as in the plain loop (branch frozen over each
  step, step truncated at the crossing, restart on the new branch). At a transversal
  crossing of a surface ``s(y) = 0`` the fundamental matrix jumps by the saltation matrix
  (Aizerman-Gantmakher; di Bernardo et al. 2008, sec. 2.5)

  .. math:: S = I + \frac{(f^+ - f^-)\,\nabla s^T}{\nabla s^T f^-},

  ``f^-``/``f^+`` the vector fields of the old and new branch at the crossing. With linear
  mesh damping the dead-zone force ``kg (W -+ b)`` vanishes on its surface ``W = +-b``
  from both sides (only its derivative jumps), so ``f^+ = f^-`` there and ``S = I``: the
  Jacobian jump is taken care of by the frozen branch of each step, nothing is applied.
  With damping only in contact (paper Fig. 9(b)) the field jumps by ``c W'`` and ``S`` is
  applied (:func:`gearfmu.physics.jacobian.field_jumps`). Grazing crossings
  (``\nabla s^T f^- = 0``) have no saltation matrix; they are skipped (counted) and the
  sensitivity there is not meaningful, as for finite differences.

With the tolerances of shooting (1e-11) the multipliers agree with central differences of
tight tolerance to 1e-7 and better (tests/test_variational.py,
tests/test_floquet_monodromy.py).
"""
from __future__ import annotations

import math

import numpy as np

from gearfmu._jit import jit
from gearfmu.integrate.core import (DENSE_DOP853, GRAZE_TOL, MAX_STEPS, NONFINITE,
                                    OK, STEP, begin_step, capture_at,
                                    capture_dense, dense_eval, initial_step, next_step,
                                    switch_step, SLIDE_RETRIES, wall_count)
from gearfmu.integrate.dop853 import (ACCEPT, C, N_EXT, N_STAGES, RETRY, dense_rows,
                                      end_state, error_norm, judge_error,
                                      stage_state)
from gearfmu.physics.jacobian import field_jumps, jac, second_order, switch_grad
from gearfmu.physics.gearpair.kernels import P_MODE as _P_MODE
from gearfmu.physics.rhs import GEARPAIR5, GEARPAIR6, TRAIN, clear_mode, rhs, set_mode, switch_value
from gearfmu.physics.train.kernels import TP_MODE as _TP_MODE


@jit
def _copy_mode(model, p, q):
    if model == GEARPAIR6 or model == GEARPAIR5:
        q[_P_MODE] = p[_P_MODE]
    elif model == TRAIN:
        q[_TP_MODE] = p[_TP_MODE]


@jit
def rhs_aug(model, t, Y, p, dY, n, m, J, so, pf):
    """f and J Phi on the augmented vector ``Y = (y, Phi row-major)``; with a parameter
    direction (``pf[2] = (p_hi, p_lo, 1/(2h))``, ``1/(2h) != 0``) the last column also gets
    the forcing ``df/dlam = (f(p_hi) - f(p_lo)) / 2h``: the sensitivity to a parameter."""
    st = rhs(model, t, Y[:n], p, dY[:n])
    if st != 0:
        return st
    st = jac(model, t, Y[:n], p, J)
    if st != 0:
        return st
    r0 = 0
    if so:
        # rows 0..n/2-1 of J are [0 I]: (J Phi)[i] = Phi[n/2 + i]
        r0 = n // 2
        for i in range(r0):
            for k in range(m):
                dY[n + i * m + k] = Y[n + (r0 + i) * m + k]
    for i in range(r0, n):
        base = n + i * m
        for k in range(m):
            dY[base + k] = 0.0
        for j in range(n):
            a = J[i, j]
            if a != 0.0:
                src = n + j * m
                for k in range(m):
                    dY[base + k] += a * Y[src + k]
    scale = pf[2][0]
    if scale != 0.0:
        phi, plo = pf[0], pf[1]
        _copy_mode(model, p, phi)
        _copy_mode(model, p, plo)
        # dY[n + i m + m-1] += scale (f_hi - f_lo)_i, with the state part of the
        # last column's slot as scratch space: evaluate into J's first two rows
        fh = J[0]
        fl = J[1]
        st = rhs(model, t, Y[:n], phi, fh)
        if st != 0:
            return st
        st = rhs(model, t, Y[:n], plo, fl)
        if st != 0:
            return st
        for i in range(n):
            dY[n + i * m + m - 1] += scale * (fh[i] - fl[i])
    return 0


@jit
def _stages_aug(model, p, t, y, h, K, ytmp, N, n, m, J, so, has_sw, pf):
    """:func:`gearfmu.integrate.dop853._stages` on the augmented vector (N = n + n m)."""
    mmin = np.inf
    for s in range(1, N_STAGES):
        stage_state(s, y, h, K, ytmp, N)
        st = rhs_aug(model, t + C[s] * h, ytmp, p, K[s], n, m, J, so, pf)
        if st != 0:
            return st, mmin
        if has_sw:
            mmin = min(mmin, switch_value(model, t + C[s] * h, ytmp[:n], p))
    end_state(y, h, K, ytmp, N)
    return rhs_aug(model, t + h, ytmp, p, K[N_STAGES], n, m, J, so, pf), mmin


@jit
def _dense_aug(model, p, t, y, ynew, h, K, ytmp, F, N, n, m, J, so, pf):
    for s in range(N_STAGES + 1, N_EXT):
        stage_state(s, y, h, K, ytmp, N)
        st = rhs_aug(model, t + C[s] * h, ytmp, p, K[s], n, m, J, so, pf)
        if st != 0:
            return st
    dense_rows(y, ynew, h, K, F, N)
    return 0


@jit
def _saltation(model, p, t, Y, n, m, fm, fp, g):
    """Apply S = I + (f+ - f-) g^T / (g^T f-) to Phi (in Y); False at a grazing crossing."""
    switch_grad(model, t, Y[:n], p, g)
    den = 0.0
    for i in range(n):
        den += g[i] * fm[i]
    scale = 0.0
    for i in range(n):
        scale += abs(g[i] * fm[i])
    if not (abs(den) > 1e-12 * scale):
        return False
    for k in range(m):
        s = 0.0
        for i in range(n):
            s += g[i] * Y[n + i * m + k]
        s /= den
        for i in range(n):
            Y[n + i * m + k] += (fp[i] - fm[i]) * s
    return True


@jit
def integrate_variational(model, p, t0, y, Phi, t_end, h, atol, rtol, hmax, max_steps,
                          t_out, y_out, phi_out, p_hi, p_lo, inv2h):
    """Integrate the state ``y`` (n,) and ``Phi`` (n, m), both updated in place, from ``t0``
    to ``t_end``; outputs of both at ``t_out`` (dense output) into ``y_out`` (k, n) and
    ``phi_out`` (k, n, m). Arguments as :func:`gearfmu.integrate.dop853.integrate`.
    ``p_hi, p_lo, inv2h``: with ``inv2h != 0`` the last column of ``Phi`` is the sensitivity
    to a parameter ``lam`` with ``p_hi = p(lam + h)``, ``p_lo = p(lam - h)``,
    ``inv2h = 1/(2h)``: it gets the forcing ``(f(p_hi) - f(p_lo)) inv2h`` (central
    differences of the right-hand side, on the frozen branch of ``p``).

    Returns
    -------
    (status, t, h_next, n_accepted, n_rejected, n_fev, n_out, n_saltations, n_grazing)
    """
    r = _integrate_variational(model, p, t0, y, Phi, t_end, h, atol, rtol, hmax, max_steps,
                               t_out, y_out, phi_out, (p_hi, p_lo, np.full(1, inv2h)))
    clear_mode(model, p)
    return r


@jit
def _integrate_variational(model, p, t0, y0, Phi, t_end, h, atol, rtol, hmax, max_steps,
                           t_out, y_out, phi_out, pf):
    n = y0.shape[0]
    m = Phi.shape[1]
    N = n + n * m
    so = second_order(model)
    jumps = field_jumps(model, p)
    y = np.empty(N)
    for i in range(n):
        y[i] = y0[i]
        for k in range(m):
            y[n + i * m + k] = Phi[i, k]
    # Phi's tolerances: row i of Phi (d y_i / d y0) gets those of y_i
    atol_phi = np.empty(n * m)
    rtol_phi = np.empty(n * m)
    for i in range(n):
        for k in range(m):
            atol_phi[i * m + k] = atol[i]
            rtol_phi[i * m + k] = rtol[i]
    J = np.empty((n, n))
    K = np.empty((N_EXT, N))
    ytmp = np.empty(N)
    ynew = np.empty(N)
    F = np.empty((7, N))
    Y_out = np.empty((t_out.shape[0], N))     # outputs of (y, Phi), split by _finish
    f1 = np.empty(n)
    fm = np.empty(n)
    g = np.empty(n)
    nacc = 0
    nrej = 0
    nfev = 0
    nsalt = 0
    ngraze = 0
    t = t0
    status = OK
    k_out = capture_at(t0, y, t_out, Y_out, 0, N)
    has_sw = set_mode(model, t, y[:n], p)
    st = rhs_aug(model, t, y, p, K[0], n, m, J, so, pf)
    nfev += 1
    if st != 0 or not (t_end > t0):
        return _finish(st, t, h, nacc, nrej, nfev, k_out, nsalt, ngraze, y, y0, Phi, Y_out,
                       y_out, phi_out, n, m)
    if not (h > 0.0):
        h = initial_step(model, p, t0, y[:n], K[0, :n], t_end, atol, rtol, ytmp[:n], f1)
        nfev += 1
    h = min(h, hmax)
    ndom = 0
    nclean = 0
    while t < t_end:
        if nacc + nrej >= max_steps:
            status = MAX_STEPS
            break
        t, h, h_prop, clipped, min_step, k_out, go = begin_step(t, h, t_end, y, t_out, Y_out,
                                                                k_out, N)
        if go != STEP:
            status = go
            break
        rejected = False
        verdict = RETRY
        hit = False
        while verdict == RETRY:
            st, stage_margin = _stages_aug(model, p, t, y, h, K, ynew, N, n, m, J, so, has_sw, pf)
            nfev += N_STAGES
            if st != 0:
                hit = True
                ndom += 1
                if ndom > SLIDE_RETRIES:   # sliding along the wall (core.SLIDE_RETRIES)
                    break
            err = 0.0
            if st == 0:   # the norm of the state and of Phi (its rows with y_i's tolerances)
                err = max(error_norm(K, h, y, ynew, atol, rtol, n),
                          error_norm(K[:, n:], h, y[n:], ynew[n:], atol_phi, rtol_phi, n * m))
            verdict, h, factor, st, nrej, rejected, clipped = judge_error(
                st, err, h, min_step, rejected, clipped, nrej)
        if verdict != ACCEPT:
            status = st
            break
        ndom, nclean = wall_count(ndom, nclean, hit)
        nonfinite = False
        for i in range(N):
            if not math.isfinite(ynew[i]):
                nonfinite = True
        if nonfinite:
            status = NONFINITE
            break
        t_new = t_end if clipped else t + h
        dense_ok = False
        truncated = False
        at_surface = has_sw and (switch_value(model, t_new, ynew[:n], p) < 0.0
                                 or stage_margin < -GRAZE_TOL)
        # the dense output, once, where the switching surface or an output needs it
        if at_surface or (k_out < t_out.shape[0] and t_out[k_out] < t_new):
            st = _dense_aug(model, p, t, y, ynew, h, K, ytmp, F, N, n, m, J, so, pf)
            nfev += 3
            if st != 0:
                status = st
                break
            dense_ok = True
        if at_surface:
            truncated, _, t_new, h, nrej, clipped, again = switch_step(
                DENSE_DOP853, model, p, F, y, ytmp, n, stage_margin, t, t_new, h, nrej, clipped,
                min_step, ynew, N)
            if again:
                continue
        if k_out < t_out.shape[0] and t_out[k_out] < t_new:
            k_out = capture_dense(DENSE_DOP853, F, y, t, h, t_new, t_out, Y_out, k_out, ytmp, N)
        for i in range(N):
            y[i] = ynew[i]
            K[0, i] = K[N_STAGES, i]
        t = t_new
        nacc += 1
        if truncated or (has_sw and switch_value(model, t, y[:n], p) < 0.0):
            old = _mode_of(model, p)
            if jumps:
                rhs(model, t, y[:n], p, fm)
                nfev += 1
            set_mode(model, t, y[:n], p)
            if jumps and _mode_of(model, p) != old:
                st = rhs(model, t, y[:n], p, f1)
                nfev += 1
                if st != 0:
                    status = st
                    break
                if _saltation(model, p, t, y, n, m, fm, f1, g):
                    nsalt += 1
                else:
                    ngraze += 1
            st = rhs_aug(model, t, y, p, K[0], n, m, J, so, pf)
            nfev += 1
            if st != 0:
                status = st
                break
        k_out = capture_at(t, y, t_out, Y_out, k_out, N)
        h = next_step(h * factor, clipped, h_prop, hmax)
    return _finish(status, t, h, nacc, nrej, nfev, k_out, nsalt, ngraze, y, y0, Phi, Y_out,
                   y_out, phi_out, n, m)


@jit
def _mode_of(model, p):
    """The frozen branch stored in p (gear pairs and trains), for detecting a switch."""
    if model == GEARPAIR6 or model == GEARPAIR5:
        return int(p[_P_MODE])
    if model == TRAIN:
        return int(p[_TP_MODE])
    return -1


@jit
def _finish(status, t, h, nacc, nrej, nfev, k_out, nsalt, ngraze, Y, y0, Phi, Y_out, y_out,
            phi_out, n, m):
    """The end state back into ``y0`` and ``Phi``, the outputs split into ``y_out`` and
    ``phi_out``; the return tuple of :func:`integrate_variational`."""
    for i in range(n):
        y0[i] = Y[i]
        for k in range(m):
            Phi[i, k] = Y[n + i * m + k]
    for r in range(k_out):
        for i in range(n):
            y_out[r, i] = Y_out[r, i]
            for q in range(m):
                phi_out[r, i, q] = Y_out[r, n + i * m + q]
    return status, t, h, nacc, nrej, nfev, k_out, nsalt, ngraze
