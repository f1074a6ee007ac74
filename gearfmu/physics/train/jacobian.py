"""Analytic Jacobian of the flexible-train right-hand side :func:`~gearfmu.physics.train.kernels.rhs_train`.

``jac_train(tau, y, p, J)`` fills the ``2n x 2n`` Jacobian (``y = (z, z')``) and returns the
rhs status. The linear structure gives ``[[0, I], [A_K, A_C + g Omega1 A_G]]``; the
non-linear elements act through observation rows and input columns, so each adds an outer
product ``B_col (grad of its force)^T``: the two bearings (forward-mode film-force partials),
the mesh force on the frozen backlash branch (with the periodic stiffness and transmission
error through ``theta = n1 phi1``), the torque laws and the gyroscopic coupling through
``Omega1 = z_j'``.
"""
from __future__ import annotations

import numpy as np

from gearfmu._jit import jit
from gearfmu.physics.gearpair.jacobian import mesh_force_branch_jac, torque_jac
from gearfmu.physics.bearing.jacobian import film_force_jac
from gearfmu.physics.mesh import fourier
from gearfmu.physics.train.kernels import (
    BEARING_LINEAR, C_FX1, C_FX2, C_FY1, C_FY2, C_M1, C_M2, C_MESH, NH_MAX, R_T2, R_TL, R_TM,
    R_W, R_X1, R_X2, R_Y1, R_Y2, TP_B, TP_BMODEL, TP_CG, TP_DAMP, TP_DL, TP_E0, TP_EC, TP_ES,
    TP_GYRO, TP_J, TP_LB1, TP_LB2, TP_MODE, TP_N, TP_N1, TP_NH, TP_SIGMA, TP_T1,
    TP_T2, hdot, journals, mesh_deflection, offsets)

_Z5 = (0.0, 0.0, 0.0, 0.0, 0.0)


@jit
def _restoring_jac(p, off, X, Y, Xd, Yd, Om):
    if int(p[TP_BMODEL]) == BEARING_LINEAR:
        return ((p[off + 4], p[off + 5], p[off + 8], p[off + 9], 0.0),
                (p[off + 6], p[off + 7], p[off + 10], p[off + 11], 0.0), False)
    if X * X + Y * Y >= 1.0:
        return _Z5, _Z5, True
    _, _, dgx, dgy = film_force_jac(int(p[TP_BMODEL]), X, Y, Xd, Yd, Om, p[TP_DL])
    s = p[TP_SIGMA]
    return ((s * dgx[0], s * dgx[1], s * dgx[2], s * dgx[3], s * dgx[4]),
            (s * dgy[0], s * dgy[1], s * dgy[2], s * dgy[3], s * dgy[4]), False)


@jit
def _grad_bearing(p, oH, rx, ry, n, j, d, om_row, om_sign, out):
    """Gradient in y of a force with partials d in (X, Y, Xd, Yd, Om), X = H_rx z etc.;
    the spin is z'_j (om_row < 0) or om_sign * H_om_row z'."""
    for k in range(n):
        hx = p[oH + rx * n + k]
        hy = p[oH + ry * n + k]
        out[k] = d[0] * hx + d[1] * hy
        out[n + k] = d[2] * hx + d[3] * hy
    if om_row < 0:
        out[n + j] += d[4]
    else:
        for k in range(n):
            out[n + k] += om_sign * d[4] * p[oH + om_row * n + k]


@jit
def jac_train(tau, y, p, J):
    """Jacobian of rhs_train (module docstring); J is (2n, 2n)."""
    n = int(p[TP_N])
    j = int(p[TP_J])
    N = 2 * n
    oA, oH, oB, o0 = offsets(n)
    Om1 = y[n + j]
    gyro = p[TP_GYRO] * Om1
    for i in range(n):
        for k in range(N):
            J[i, k] = 0.0
        J[i, n + i] = 1.0
    nn = n * n
    for i in range(n):
        # column k of [A_K | A_C | A_G] at oA + k n (kernels.py, parameter layout)
        for k in range(n):
            J[n + i, k] = p[oA + k * n + i]
            J[n + i, n + k] = p[oA + nn + k * n + i] + gyro * p[oA + 2 * nn + k * n + i]
        if p[TP_GYRO] != 0.0:
            g = 0.0
            for k in range(n):
                g += p[oA + 2 * nn + k * n + i] * y[n + k]
            J[n + i, n + j] += p[TP_GYRO] * g
    X1, Y1, X2, Y2, Xd1, Yd1, Xd2, Yd2, Om2 = journals(p, oH, y, n)
    dfx1, dfy1, c1 = _restoring_jac(p, TP_LB1, X1, Y1, Xd1, Yd1, Om1)
    if c1:
        return 1
    dfx2, dfy2, c2 = _restoring_jac(p, TP_LB2, X2, Y2, Xd2, Yd2, -Om2)
    if c2:
        return 2
    G = np.empty((7, N))
    _grad_bearing(p, oH, R_X1, R_Y1, n, j, dfx1, -1, 1.0, G[0])
    _grad_bearing(p, oH, R_X1, R_Y1, n, j, dfy1, -1, 1.0, G[1])
    _grad_bearing(p, oH, R_X2, R_Y2, n, j, dfx2, R_T2, -1.0, G[2])
    _grad_bearing(p, oH, R_X2, R_Y2, n, j, dfy2, R_T2, -1.0, G[3])
    # mesh
    n1 = p[TP_N1]
    W, Wd, kg, dkg, de, dde = mesh_deflection(p, y, n, j, oH)
    _, fW, fWd, fk = mesh_force_branch_jac(W, Wd, kg, p[TP_B], p[TP_CG], int(p[TP_DAMP]),
                                           int(p[TP_MODE]))
    for k in range(n):
        h = p[oH + R_W * n + k]
        G[4, k] = fW * h
        G[4, n + k] = fWd * h
    G[4, j] += -fW * de * n1 - fWd * dde * n1 * n1 * Om1 + fk * dkg * n1
    G[4, n + j] += -fWd * de * n1
    # torques
    d1p, d1o = torque_jac(p, TP_T1, tau, hdot(p, R_TM, y, 0, n),
                          hdot(p, R_TM, y, n, n))
    d2p, d2o = torque_jac(p, TP_T2, tau, hdot(p, R_TL, y, 0, n),
                          hdot(p, R_TL, y, n, n))
    for k in range(n):
        G[5, k] = d1p * p[oH + R_TM * n + k]
        G[5, n + k] = d1o * p[oH + R_TM * n + k]
        G[6, k] = d2p * p[oH + R_TL * n + k]
        G[6, n + k] = d2o * p[oH + R_TL * n + k]
    cols = (C_FX1, C_FY1, C_FX2, C_FY2, C_MESH, C_M1, C_M2)
    sgn = (-1.0, -1.0, -1.0, -1.0, 1.0, 1.0, -1.0)
    for q in range(7):
        c = oB + cols[q] * n
        s = sgn[q]
        nz = False
        for k in range(N):
            if G[q, k] != 0.0:
                nz = True
                break
        if not nz:
            continue
        for i in range(n):
            b = s * p[c + i]
            if b != 0.0:
                for k in range(N):
                    J[n + i, k] += b * G[q, k]
    return 0


@jit
def switch_grad_train(tau, y, p, g):
    """Gradient of the mesh deflection W in the state, into g."""
    n = int(p[TP_N])
    j = int(p[TP_J])
    oA, oH, oB, o0 = offsets(n)
    for i in range(g.shape[0]):
        g[i] = 0.0
    nh = int(p[TP_NH])
    n1 = p[TP_N1]
    _, de, _ = fourier(n1 * y[j], p[TP_E0], p[TP_EC:TP_EC + NH_MAX], p[TP_ES:TP_ES + NH_MAX], nh)
    for k in range(n):
        g[k] = p[oH + R_W * n + k]
    g[j] -= de * n1
