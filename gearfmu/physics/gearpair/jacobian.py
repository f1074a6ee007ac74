"""Analytic Jacobians of the gear-pair right-hand sides, for the variational equations.

``jac6(tau, y, p, J)`` and ``jac5(tau, y, p, J)`` fill ``J[i, j] = d rhs_i / d y_j`` of
:func:`~gearfmu.physics.gearpair.kernels.rhs6` and ``rhs5`` (same state, same parameter array,
same frozen backlash branch ``p[P_MODE]``), and return the rhs status (0, or 1 / 2 for
journal contact). The rhs kernels themselves are unchanged (they are compiled into the native
FMUs); these functions repeat their algebra with the derivatives:

* the bearing forces through :func:`gearfmu.physics.bearing.jacobian.film_force_jac`
  (forward-mode, exact) or the eight coefficients of the linear bearing;
* the mesh force ``fg = c W' + kg(theta) f(W)`` on the frozen branch: ``d fg/dW = kg`` in
  contact and 0 apart, ``d fg/dW' = c`` (0 apart when the damping acts only in contact),
  and, in the six-DOF model, the periodic stiffness and transmission error through the mesh
  angle ``theta = n1 phi1`` (``kg'(theta)``, ``e'(theta)``, ``e''(theta)``);
* the torque laws and the unbalance (six-DOF model: they follow phi1, Om1 and phi2, Om2).

With the branch frozen over a step, the derivative of the dead zone is constant on the
step; its jump at ``W = +-b`` is handled where the integrator restarts on the new branch
(docs/physics.md section 4.4: the saltation matrix).
"""
from __future__ import annotations


from gearfmu._jit import jit
from gearfmu.physics import fmath
from gearfmu.physics.bearing.jacobian import film_force_jac
from gearfmu.physics.gearpair.kernels import (
    BEARING_LINEAR, MODE_APART, MODE_DRIVE, NH_MAX, P_B, P_BMODEL, P_CG, P_DAMP, P_DL, P_E0,
    P_EC, P_EPS2, P_ES, P_EU1, P_EU2, P_KC, P_KS, P_LB1, P_LB2, P_MODE, P_MU1, P_MU2, P_N1,
    P_NH, P_OMEGA1, P_R1C, P_R2C, P_RR1, P_RR2, P_SIGMA, P_T1, P_T2)
from gearfmu.physics.mesh import DAMPING_CONTACT, fourier

_Z5 = (0.0, 0.0, 0.0, 0.0, 0.0)


@jit
def bearing_restoring_jac(p, off, X, Y, Xd, Yd, Om):
    """:func:`~gearfmu.physics.gearpair.kernels.bearing_restoring` with the partials of
    (fx, fy) in (X, Y, Xd, Yd, Om): returns (fx, fy, dfx, dfy, contact)."""
    if int(p[P_BMODEL]) == BEARING_LINEAR:
        dx = X - p[off]
        dy = Y - p[off + 1]
        fx = p[off + 2] + p[off + 4] * dx + p[off + 5] * dy + p[off + 8] * Xd + p[off + 9] * Yd
        fy = p[off + 3] + p[off + 6] * dx + p[off + 7] * dy + p[off + 10] * Xd + p[off + 11] * Yd
        return (fx, fy, (p[off + 4], p[off + 5], p[off + 8], p[off + 9], 0.0),
                (p[off + 6], p[off + 7], p[off + 10], p[off + 11], 0.0), False)
    if X * X + Y * Y >= p[P_EPS2]:
        return 0.0, 0.0, _Z5, _Z5, True
    gx, gy, dgx, dgy = film_force_jac(int(p[P_BMODEL]), X, Y, Xd, Yd, Om, p[P_DL])
    s = p[P_SIGMA]
    return (s * gx, s * gy, (s * dgx[0], s * dgx[1], s * dgx[2], s * dgx[3], s * dgx[4]),
            (s * dgy[0], s * dgy[1], s * dgy[2], s * dgy[3], s * dgy[4]), False)


@jit
def mesh_force_branch_jac(W, Wd, kg, b, cg, damping_mode, mode):
    """Mesh force of :func:`~gearfmu.physics.gearpair.kernels.mesh_force_branch` and its
    partials: returns (fg, dfg/dW, dfg/dW', dfg/dkg)."""
    if mode < 0:
        if W >= b:
            mode = MODE_DRIVE
        elif W <= -b:
            mode = 2
        else:
            mode = MODE_APART
        if mode == MODE_APART:
            if damping_mode == DAMPING_CONTACT and abs(W) < b:
                return 0.0, 0.0, 0.0, 0.0
            return cg * Wd, 0.0, cg, 0.0
    if mode == MODE_APART:
        if damping_mode == DAMPING_CONTACT:
            return 0.0, 0.0, 0.0, 0.0
        return cg * Wd, 0.0, cg, 0.0
    d = W - b if mode == MODE_DRIVE else W + b
    return cg * Wd + kg * d, kg, cg, d


@jit
def torque_jac(p, off, tau, phi, Om):
    """Partials (dM/dphi, dM/dOm) of :func:`~gearfmu.physics.gearpair.kernels.torque`."""
    dOm = p[off + 1] + 2.0 * p[off + 2] * Om
    dphi = 0.0
    if p[off + 5] != 0.0:
        dphi = -p[off + 5] * p[off + 6] * fmath.sin(p[off + 6] * phi)
    return dphi, dOm


@jit
def _velocity_rows(p, J, n):
    """Zero the n x n Jacobian J but for its first half of rows, ``x' = v``: ``[0 I]``;
    returns the mass ratios ``(mu1, mu2)`` both models divide their force rows by."""
    for i in range(n):
        for j in range(n):
            J[i, j] = 0.0
    for i in range(n // 2):
        J[i, n // 2 + i] = 1.0
    return p[P_MU1], p[P_MU2]


@jit
def _bearings_jac(p, y, h, Om1, Om2):
    """Restoring-force partials of the two bearings of a gear pair (positions ``y[0:2]``,
    ``y[3:5]``, velocities at ``h`` further; bearing 2 spins at ``-Om2``):
    ``(dfx1, dfy1, dfx2, dfy2, status)``, status 1 or 2 for a bearing in contact."""
    _, _, dfx1, dfy1, c1 = bearing_restoring_jac(p, P_LB1, y[0], y[1], y[h], y[h + 1], Om1)
    if c1:
        return dfx1, dfy1, dfx1, dfy1, 1
    _, _, dfx2, dfy2, c2 = bearing_restoring_jac(p, P_LB2, y[3], y[4], y[h + 3], y[h + 4], -Om2)
    if c2:
        return dfx1, dfy1, dfx2, dfy2, 2
    return dfx1, dfy1, dfx2, dfy2, 0


@jit(inline="always")
def _unbalance_jac(mu, eu, phi, Om, sy):
    """Partials of the unbalance force ``mu eu Om^2 (cos phi, sy sin phi)`` (``sy`` = +1 for
    gear 1, -1 for gear 2: :func:`~gearfmu.physics.gearpair.kernels.applied_forces`):
    ``(dFx/dphi, dFx/dOm, dFy/dphi, dFy/dOm)``, zeros without unbalance. (``sy * (a c)`` is
    ``-a * c`` to the bit for ``sy = -1``: negation is exact.)"""
    if eu == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    a = mu * eu * Om * Om
    da = 2.0 * mu * eu * Om
    s, c = fmath.sincos(phi)
    return -a * s, da * c, sy * (a * c), sy * (da * s)


@jit
def jac6(tau, y, p, J):
    """Jacobian of rhs6 (state ``[U1, V1, phi1, U2, V2, D, U1', V1', Om1, U2', V2', D']``)."""
    n = 12
    mu1, mu2 = _velocity_rows(p, J, n)
    R1C = p[P_R1C]
    R2C = p[P_R2C]
    n1 = p[P_N1]
    Om1 = y[8]
    phi2 = (R1C * y[2] - y[5]) / R2C
    Om2 = (R1C * Om1 - y[11]) / R2C
    # mesh: W = D + V1 - V2 - e(n1 phi1),  W' = D' + V1' - V2' - e'(th) n1 Om1
    nh = int(p[P_NH])
    th = n1 * y[2]
    kg, dkg, _ = fourier(th, 1.0, p[P_KC:P_KC + NH_MAX], p[P_KS:P_KS + NH_MAX], nh)
    e, de, dde = fourier(th, p[P_E0], p[P_EC:P_EC + NH_MAX], p[P_ES:P_ES + NH_MAX], nh)
    W = y[5] + y[1] - y[4] - e
    Wd = y[11] + y[7] - y[10] - de * n1 * Om1
    fg, fW, fWd, fk = mesh_force_branch_jac(W, Wd, kg, p[P_B], p[P_CG], int(p[P_DAMP]),
                                            int(p[P_MODE]))
    # gradient of fg in y
    g = (0.0, fW, -fW * de * n1 - fWd * dde * n1 * n1 * Om1 + fk * dkg * n1, 0.0, -fW, fW,
         0.0, fWd, -fWd * de * n1, 0.0, -fWd, fWd)
    dfx1, dfy1, dfx2, dfy2, c = _bearings_jac(p, y, 6, Om1, Om2)
    if c:
        return c
    # bearing 2 spins at -Om2: d(-Om2)/dy8 = -R1C/R2C, d(-Om2)/dy11 = 1/R2C
    a8 = -R1C / R2C
    a11 = 1.0 / R2C
    dM1p, dM1o = torque_jac(p, P_T1, tau, y[2], Om1)
    dM2p, dM2o = torque_jac(p, P_T2, tau, phi2, Om2)
    # M2 depends on phi2 = (R1C y2 - y5)/R2C and Om2 = (R1C y8 - y11)/R2C
    dM2_2 = dM2p * R1C / R2C
    dM2_5 = -dM2p / R2C
    dM2_8 = dM2o * R1C / R2C
    dM2_11 = -dM2o / R2C
    # unbalance forces Fx1, Fy1 (of phi1 = y2, Om1 = y8) and Fx2, Fy2 (of phi2, Om2)
    ux1_2, ux1_8, uy1_2, uy1_8 = _unbalance_jac(mu1, p[P_EU1], y[2], Om1, 1.0)
    ux2_p, ux2_o, uy2_p, uy2_o = _unbalance_jac(mu2, p[P_EU2], phi2, Om2, -1.0)
    for j in range(n):
        J[7, j] = -g[j] / mu1
        J[8, j] = -p[P_RR1] / R1C * g[j]
        J[10, j] = g[j] / mu2
        J[11, j] = -g[j]
    # bearing 1 on (y0, y1, y6, y7, y8)
    idx1 = (0, 1, 6, 7, 8)
    for k in range(5):
        J[6, idx1[k]] -= dfx1[k] / mu1
        J[7, idx1[k]] -= dfy1[k] / mu1
    # bearing 2 on (y3, y4, y9, y10) and its spin -Om2 (y8, y11)
    idx2 = (3, 4, 9, 10)
    for k in range(4):
        J[9, idx2[k]] -= dfx2[k] / mu2
        J[10, idx2[k]] -= dfy2[k] / mu2
    J[9, 8] -= dfx2[4] * a8 / mu2
    J[9, 11] -= dfx2[4] * a11 / mu2
    J[10, 8] -= dfy2[4] * a8 / mu2
    J[10, 11] -= dfy2[4] * a11 / mu2
    # torques
    rr1 = p[P_RR1]
    rr2 = p[P_RR2]
    J[8, 2] += rr1 / R1C * dM1p
    J[8, 8] += rr1 / R1C * dM1o
    J[11, 2] += rr1 * dM1p + rr2 * dM2_2
    J[11, 8] += rr1 * dM1o + rr2 * dM2_8
    J[11, 5] += rr2 * dM2_5
    J[11, 11] += rr2 * dM2_11
    # unbalance
    J[6, 2] += ux1_2 / mu1
    J[6, 8] += ux1_8 / mu1
    J[7, 2] += uy1_2 / mu1
    J[7, 8] += uy1_8 / mu1
    J[9, 2] += ux2_p * R1C / R2C / mu2
    J[9, 5] -= ux2_p / R2C / mu2
    J[9, 8] += ux2_o * R1C / R2C / mu2
    J[9, 11] -= ux2_o / R2C / mu2
    J[10, 2] += uy2_p * R1C / R2C / mu2
    J[10, 5] -= uy2_p / R2C / mu2
    J[10, 8] += uy2_o * R1C / R2C / mu2
    J[10, 11] -= uy2_o / R2C / mu2
    return 0


@jit
def jac5(tau, y, p, J):
    """Jacobian of rhs5 (state ``[U1, V1, W, U2, V2, U1', V1', W', U2', V2']``)."""
    n = 10
    mu1, mu2 = _velocity_rows(p, J, n)
    Om1 = p[P_OMEGA1]
    Om2 = Om1 * p[P_R1C] / p[P_R2C]
    OmM = p[P_N1] * Om1
    nh = int(p[P_NH])
    kg, _, _ = fourier(OmM * tau, 1.0, p[P_KC:P_KC + NH_MAX], p[P_KS:P_KS + NH_MAX], nh)
    fg, fW, fWd, _ = mesh_force_branch_jac(y[2], y[7], kg, p[P_B], p[P_CG], int(p[P_DAMP]),
                                           int(p[P_MODE]))
    dfx1, dfy1, dfx2, dfy2, c = _bearings_jac(p, y, 5, Om1, Om2)
    if c:
        return c
    idx1 = (0, 1, 5, 6)
    idx2 = (3, 4, 8, 9)
    for k in range(4):
        J[5, idx1[k]] = -dfx1[k] / mu1
        J[6, idx1[k]] = -dfy1[k] / mu1
        J[8, idx2[k]] = -dfx2[k] / mu2
        J[9, idx2[k]] = -dfy2[k] / mu2
    # a1 = (Fy1 - fy1 - fg)/mu1, a2 = (Fy2 - fy2 + fg)/mu2, W'' = F - fg + a1 - a2
    J[6, 2] -= fW / mu1
    J[6, 7] -= fWd / mu1
    J[9, 2] += fW / mu2
    J[9, 7] += fWd / mu2
    for j in range(n):
        J[7, j] = J[6, j] - J[9, j]
    J[7, 2] -= fW
    J[7, 7] -= fWd
    return 0


@jit
def switch_grad(model6, tau, y, p, g):
    """Gradient of the mesh deflection W (whose level sets W = +-b are the switching
    surfaces) in the state, into g."""
    for i in range(g.shape[0]):
        g[i] = 0.0
    if model6:
        nh = int(p[P_NH])
        n1 = p[P_N1]
        _, de, _ = fourier(n1 * y[2], p[P_E0], p[P_EC:P_EC + NH_MAX], p[P_ES:P_ES + NH_MAX], nh)
        g[5] = 1.0
        g[1] = 1.0
        g[4] = -1.0
        g[2] = -de * n1
    else:
        g[2] = 1.0
