r"""Numba right-hand side of the flexible geared train (paper section 4, eqs. 21-26).

One kernel serves the reduced (Craig-Chang, :mod:`gearfmu.physics.train.cms`) and the complete (FE) train:
both are linear structures ``M q'' + (C + omega1 G) q' + K q = f`` whose non-linear elements
(two journal bearings, the gear mesh with backlash, the torque laws) act on a few physical
DOFs. :func:`gearfmu.physics.train.pack_train` writes the matrices, already transformed, into ``p``.

Kernel coordinates ``z`` (``q = Q z``, built in :mod:`gearfmu.physics.train`): ``z_j = phi1`` [rad]
is the rotation of the pinion (the free rigid-body rotation of the whole train); every other
coordinate is the deviation from that rigid rotation, ``z_k = (q_k - r_k phi1) / l_k``, in units
``l_k`` of one clearance ``Cr`` of displacement (a rotation: ``Cr / 0.1 m``). Because the
rigid rotation ``r`` is a null vector of K, C and G, the stiffness and damping forces never
see the unbounded angle phi1 (no cancellation between large angles, the same reason as the
``D`` coordinate of the six-DOF gear pair). Time is ``tau = omega0 t`` (eq. 13), forces are
divided by ``k0 Cr`` and the torque on shaft i by ``k0 Cr R_i``, as in the gear-pair kernels.

Equations (``'`` = d/dtau, ``Omega1 = z_j'``)::

    z'' = A_K z + A_C z' + g Omega1 A_G z' + a_0
          - B_x1 fx1 - B_y1 fy1 - B_x2 fx2 - B_y2 fy2          bearings, eqs. (1)-(6), (11)
          + B_mesh fg                                          mesh, eqs. (7), (9), (10)
          + B_M1 M1(tau, theta_m, Omega_m) - B_M2 M2(tau, theta_l, Omega_l)   shaft-end torques
    W  = h_W . z - e(phi1),  W' = h_W . z' - e'(phi1) Omega1                  eq. (7)
    fg = c W' + k_g(phi1) f_b(W)                                              eq. (9)

with ``A_K = -M_z^-1 K_z / omega0^2``, ``A_C = -M_z^-1 C_z / omega0``, ``A_G = -M_z^-1 G_z``
(``G`` per rad/s of omega1, shaft C spinning at ``-omega1 R1/R2`` about +z), the input columns
``B = M_z^-1 Q^T a k0 Cr / omega0^2`` (``a`` the generalised force of a unit force or torque)
and ``M_z = Q^T M Q`` etc. Bearing restoring forces ``f`` are minus the film force on the
journal (:mod:`gearfmu.physics.gearpair.kernels`), bearing 1 spins at ``+Omega1``, bearing 2 at
``-Omega2`` (``Omega2`` the driven gear's speed, counter-rotating).

Parameter layout (``TP_*`` header, then arrays whose offsets depend on ``n``, see
:func:`offsets`)::

    A   (3n, n) row-major: the columns of [A_K | A_C | A_G], each contiguous (the
        products by columns run over contiguous memory)
    H   (NROW, n): observation rows (R_*): journal 1/2 x, y; W; gear centres u1 v1 u2 v2;
                   motor angle, load angle, driven-gear angle (rad, driven-shaft sense)
    B   (NCOL, n): input columns (C_*): bearing 1/2 x, y; mesh; motor torque; load torque
    a0  (n): gravity
    X   (2 NROW): the column range [lo, hi) of the non-zero entries of each observation row
        (floats holding integers; :func:`write_ranges`)

The observation rows' products run over those ranges only: the same sums in the same order
(the same bits but for the sign of a zero). The reduced train's rows have 1 to 4 non-zero
entries of 26.

Each rhs returns 0, or 1 / 2 when journal 1 / 2 reaches eps >= 1.
"""
from __future__ import annotations

import numpy as np

from gearfmu._jit import jit
from gearfmu.physics.bearing.kernels import film_force_nd
from gearfmu.physics.mesh import fourier2
from gearfmu.physics.gearpair.kernels import MODE_FREE_W, NH_MAX, NLB, NTL, branch_margin, mesh_force_branch, region, torque

# ---- header -------------------------------------------------------------------------------
TP_N = 0          # number of coordinates n
TP_J = 1          # index of phi1
TP_N1 = 2         # teeth of the pinion
TP_NH = 3         # harmonics used
TP_SIGMA = 4      # bearing number 2 mu omega0 L R^3 / (k0 Cr^3)
TP_DL = 5         # D/L
TP_BMODEL = 6     # 0 finite, 1 short, 2 linear (eq. 20)
TP_CG = 7         # c_g omega0 / k0
TP_B = 8          # b / Cr
TP_DAMP = 9       # mesh damping mode
TP_GYRO = 10      # 1: gyroscopic terms on, 0: off
TP_MODE = 11      # frozen backlash branch (set by the integrator), -1: from W
TP_E0 = 12        # e0 / Cr
TP_KC = 13                     # k_cp / k0 (NH_MAX)
TP_KS = TP_KC + NH_MAX
TP_EC = TP_KS + NH_MAX         # e_cp / Cr
TP_ES = TP_EC + NH_MAX
TP_T1 = TP_ES + NH_MAX         # motor torque law (NTL), normalised by k0 Cr R1
TP_T2 = TP_T1 + NTL            # load torque law (NTL), normalised by k0 Cr R2
TP_LB1 = TP_T2 + NTL           # linear bearing 1 (NLB), as the gear-pair kernels
TP_LB2 = TP_LB1 + NLB
TP_HDR = TP_LB2 + NLB

# observation rows
R_X1, R_Y1, R_X2, R_Y2, R_W, R_U1, R_V1, R_U2, R_V2, R_TM, R_TL, R_T2 = range(12)
NROW = 12
# input columns
C_FX1, C_FY1, C_FX2, C_FY2, C_MESH, C_M1, C_M2 = range(7)
NCOL = 7

BEARING_LINEAR = 2
#: derived outputs of :func:`aux_train` (normalised)
NAUX = 19


def size(n: int) -> int:
    """Length of the parameter array for ``n`` coordinates."""
    return TP_HDR + 3 * n * n + (NROW + NCOL + 1) * n + 2 * NROW


def write_ranges(p) -> None:
    """Fill the ranges X of ``p`` (module docstring) from its observation rows H."""
    n = int(p[TP_N])
    oA, oH, oB, o0 = offsets(n)
    for r in range(NROW):
        idx = np.flatnonzero(p[oH + r * n:oH + (r + 1) * n] != 0.0)
        lo, hi = (int(idx[0]), int(idx[-1]) + 1) if idx.size else (0, 0)
        p[o0 + n + 2 * r] = lo
        p[o0 + n + 2 * r + 1] = hi


@jit
def offsets(n):
    """(A, H, B, a0) offsets in p."""
    oA = TP_HDR
    oH = oA + 3 * n * n
    oB = oH + NROW * n
    return oA, oH, oB, oB + NCOL * n


@jit(inline="always")
def hdot(p, r, y, yoff, n):
    """Observation row r times ``y[yoff:yoff + n]``, over the row's range (X)."""
    oH = TP_HDR + 3 * n * n
    oX = oH + (NROW + NCOL + 1) * n + 2 * r
    off = oH + r * n
    acc = 0.0
    for k in range(int(p[oX]), int(p[oX + 1])):
        acc += p[off + k] * y[yoff + k]
    return acc


@jit
def journals(p, oH, y, n):
    """Journal-centre coordinates and speeds of the two bearings and the speed of shaft 2:
    ``(X1, Y1, X2, Y2, X1', Y1', X2', Y2', Omega2)``, rows ``h`` of ``p`` times ``z`` or ``z'``
    (:func:`hdot`)."""
    return (hdot(p, R_X1, y, 0, n), hdot(p, R_Y1, y, 0, n), hdot(p, R_X2, y, 0, n),
            hdot(p, R_Y2, y, 0, n), hdot(p, R_X1, y, n, n), hdot(p, R_Y1, y, n, n),
            hdot(p, R_X2, y, n, n), hdot(p, R_Y2, y, n, n), hdot(p, R_T2, y, n, n))


@jit
def _restoring(p, off, X, Y, Xd, Yd, Om):
    """Bearing restoring force (minus the film force on the journal), normalised by k0 Cr;
    returns (fx, fy, contact)."""
    if int(p[TP_BMODEL]) == BEARING_LINEAR:
        dx = X - p[off]
        dy = Y - p[off + 1]
        fx = p[off + 2] + p[off + 4] * dx + p[off + 5] * dy + p[off + 8] * Xd + p[off + 9] * Yd
        fy = p[off + 3] + p[off + 6] * dx + p[off + 7] * dy + p[off + 10] * Xd + p[off + 11] * Yd
        return fx, fy, False
    if X * X + Y * Y >= 1.0:
        return 0.0, 0.0, True
    gx, gy = film_force_nd(int(p[TP_BMODEL]), X, Y, Xd, Yd, Om, p[TP_DL])
    s = p[TP_SIGMA]
    return s * gx, s * gy, False


@jit(inline="always")
def mesh_deflection(p, y, n, j, oH):
    """The mesh deflection of the train, eq. (7), ``W = h_W . z - e(phi1)`` and
    ``W' = h_W . z' - e'(phi1) Omega1`` (``theta = n1 phi1``), with the stiffness and the
    error series there: ``(W, W', kg, dkg/dtheta, de/dtheta, d2e/dtheta2)``. Both series in
    one pass, offsets instead of slices (fourier2: the bits of fourier)."""
    nh = int(p[TP_NH])
    n1 = p[TP_N1]
    th = n1 * y[j]
    kg, dkg, _, e, de, dde = fourier2(th, p, 1.0, TP_KC, TP_KS, p[TP_E0], TP_EC, TP_ES, nh)
    W = hdot(p, R_W, y, 0, n) - e
    Wd = hdot(p, R_W, y, n, n) - de * n1 * y[n + j]
    return W, Wd, kg, dkg, de, dde


@jit
def mesh_train(p, y, mode):
    """Mesh quantities (W, W', kg, fg) of the train, eqs. (7)-(10)."""
    n = int(p[TP_N])
    j = int(p[TP_J])
    oA, oH, oB, o0 = offsets(n)
    W, Wd, kg, _, _, _ = mesh_deflection(p, y, n, j, oH)
    fg = mesh_force_branch(W, Wd, kg, p[TP_B], p[TP_CG], int(p[TP_DAMP]), mode)
    return W, Wd, kg, fg


@jit
def rhs_train(tau, y, p, dy):
    """Reduced or complete train (module docstring); state ``y = (z, z')``."""
    n = int(p[TP_N])
    j = int(p[TP_J])
    oA, oH, oB, o0 = offsets(n)
    Om1 = y[n + j]
    W, Wd, kg, fg = mesh_train(p, y, int(p[TP_MODE]))
    X1, Y1, X2, Y2, Xd1, Yd1, Xd2, Yd2, Om2 = journals(p, oH, y, n)
    fx1, fy1, c1 = _restoring(p, TP_LB1, X1, Y1, Xd1, Yd1, Om1)
    if c1:
        return 1
    fx2, fy2, c2 = _restoring(p, TP_LB2, X2, Y2, Xd2, Yd2, -Om2)
    if c2:
        return 2
    M1 = torque(p, TP_T1, tau, hdot(p, R_TM, y, 0, n), hdot(p, R_TM, y, n, n))
    M2 = torque(p, TP_T2, tau, hdot(p, R_TL, y, 0, n), hdot(p, R_TL, y, n, n))
    gyro = p[TP_GYRO] * Om1
    for i in range(n):
        dy[i] = y[n + i]
        dy[n + i] = p[o0 + i]
    # [A_K | A_C] (z, z') column by column: each row's sum is accumulated in the same order
    # as a row-wise dot product (the same bits), but the rows' sums are independent, so the
    # loop is not bound by the latency of one chain of n additions per row, and each column
    # is contiguous in p (the inner loop vectorises)
    nn = n * n
    for k in range(n):
        zk = y[k]
        vk = y[n + k]
        ck = oA + k * n
        for i in range(n):
            dy[n + i] += p[ck + i] * zk + p[ck + nn + i] * vk
    for i in range(n):
        acc = dy[n + i]
        if gyro != 0.0:
            g = 0.0
            for k in range(n):
                g += p[oA + 2 * nn + k * n + i] * y[n + k]
            acc += gyro * g
        acc -= (p[oB + C_FX1 * n + i] * fx1 + p[oB + C_FY1 * n + i] * fy1
                + p[oB + C_FX2 * n + i] * fx2 + p[oB + C_FY2 * n + i] * fy2)
        acc += p[oB + C_MESH * n + i] * fg + p[oB + C_M1 * n + i] * M1 - p[oB + C_M2 * n + i] * M2
        dy[n + i] = acc
    return 0


@jit
def aux_train(tau, y, p, out):
    """Derived outputs, normalised: [U1, V1, U2, V2, W, W', kg, fg, Fb1x, Fb1y, Fb2x, Fb2y,
    Omega_motor, Omega_load, X1, Y1, X2, Y2, phi1] (Fb: film force on the journal)."""
    n = int(p[TP_N])
    j = int(p[TP_J])
    oA, oH, oB, o0 = offsets(n)
    W, Wd, kg, fg = mesh_train(p, y, MODE_FREE_W)
    X1, Y1, X2, Y2, Xd1, Yd1, Xd2, Yd2, Om2 = journals(p, oH, y, n)
    Om1 = y[n + j]
    fx1, fy1, c1 = _restoring(p, TP_LB1, X1, Y1, Xd1, Yd1, Om1)
    fx2, fy2, c2 = _restoring(p, TP_LB2, X2, Y2, Xd2, Yd2, -Om2)
    out[0] = hdot(p, R_U1, y, 0, n)
    out[1] = hdot(p, R_V1, y, 0, n)
    out[2] = hdot(p, R_U2, y, 0, n)
    out[3] = hdot(p, R_V2, y, 0, n)
    out[4] = W
    out[5] = Wd
    out[6] = kg
    out[7] = fg
    out[8] = -fx1
    out[9] = -fy1
    out[10] = -fx2
    out[11] = -fy2
    out[12] = hdot(p, R_TM, y, n, n)
    out[13] = hdot(p, R_TL, y, n, n)
    out[14] = X1
    out[15] = Y1
    out[16] = X2
    out[17] = Y2
    out[18] = y[j]
    return 1 if c1 else (2 if c2 else 0)


@jit
def aux_series(tau, Y, p, out):
    """:func:`aux_train` along a trajectory (rows of Y); returns the first non-zero status."""
    st = 0
    for k in range(tau.shape[0]):
        s = aux_train(tau[k], Y[k], p, out[k])
        if s != 0 and st == 0:
            st = s
    return st


@jit
def set_mode_train(tau, y, p):
    """Freeze the backlash branch for the next step; False without backlash (b = 0)."""
    if p[TP_B] <= 0.0:
        p[TP_MODE] = MODE_FREE_W
        return False
    W, Wd, _, _ = mesh_train(p, y, MODE_FREE_W)
    p[TP_MODE] = region(W, Wd, p[TP_B])
    return True


@jit
def switch_value_train(tau, y, p):
    """Margin of the state to the boundary of the frozen backlash branch (>= 0 inside)."""
    W, _, _, _ = mesh_train(p, y, MODE_FREE_W)
    return branch_margin(W, p[TP_B], int(p[TP_MODE]))


@jit
def clear_mode_train(p):
    p[TP_MODE] = MODE_FREE_W
