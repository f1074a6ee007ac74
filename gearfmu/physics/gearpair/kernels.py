"""Numba right-hand sides of the gear-pair models, in the normalised variables of eq. (13).

Lengths are divided by x_c = Cr, time is tau = omega0 t, forces are divided by k0 Cr and the
torque on gear i by k0 Cr R_i. With mu_i = m_i/m and r_i = m R_i^2 / I_i (r1 + r2 = 1):

Six-DOF model, eq. (12), state ``[U1, V1, phi1, U2, V2, D, U1', V1', Om1, U2', V2', D']``
with ``D = (R1 phi1 - R2 phi2)/Cr`` (the rigid-body part of the mesh deflection; using it
instead of phi2 keeps w free of cancellation between two large angles)::

    mu1 U1'' = Fx1 - fx1                      eq. (1)
    mu1 V1'' = Fy1 - fy1 - fg                 eq. (2)
    Om1'     = r1 (Cr/R1) (M1 - fg)           eq. (3)
    mu2 U2'' = Fx2 - fx2                      eq. (4)
    mu2 V2'' = Fy2 - fy2 + fg                 eq. (5)
    D''      = r1 M1 + r2 M2 - fg             eqs. (3), (6)
    W = D + V1 - V2 - e(phi1),  W' = D' + V1' - V2' - e'(phi1) Om1         eq. (7)
    fg = c W' + kg(phi1) f(W)                                             eq. (9)

Five-DOF model, eq. (18), state ``[U1, V1, W, U2, V2, U1', V1', W', U2', V2']`` with the
prescribed speed Omega1 (Omega2 = Omega1 R1/R2), forcing periodic at Omega_M = n1 Omega1::

    mu1 V1'' = Fy1 - fy1 - fg,   mu2 V2'' = Fy2 - fy2 + fg,
    W'' - V1'' + V2'' = F - fg,  F = r1 M1 + r2 M2 - e''(tau)             eqs. (15)-(17)

which is eq. (18) with the mass matrix row 5 = (0, -m, m, 0, m + m2) (docs/physics.md
section 4; tests check the residual of the matrix form).

Bearing restoring forces f_i (the f_x1... of eqs. 1-6) are minus the film force on the
journal; journal spins are +Omega1 (gear 1) and -Omega2 (gear 2 turns the other way).
Gravity acts along +y (the line of action) by default: Fy_i includes mu_i g_hat cos(theta)
and Fx_i mu_i g_hat sin(theta), theta = ``GearPairParams.gravity_angle`` (0 nominal).
Unbalance: force mu_i (e_u/Cr) Omega_i^2 along the rotating mass offset (angle phi1, and -phi2 for gear 2).

Each rhs returns 0, or 1 / 2 when the journal of bearing 1 / 2 reaches eps >= eps_contact
(``GearPairParams.eps_contact``, at most 1: the film model ends there; the integrator
reports it).
"""
from __future__ import annotations


from gearfmu._jit import jit
from gearfmu.physics import fmath
from gearfmu.physics.bearing.kernels import film_force_nd
from gearfmu.physics.mesh import DAMPING_CONTACT, fourier2, mesh_force

# ---- parameter-array layout (shared by the five- and six-DOF models) -----------------------
NH_MAX = 8          # harmonics of k_g and e kept in the kernel
NTL = 9             # coefficients of a torque law (see torque)
NLB = 12            # linear bearing: x0, y0, F0x, F0y, Kxx, Kxy, Kyx, Kyy, Cxx, Cxy, Cyx, Cyy

P_MU1 = 0           # m1/m
P_MU2 = 1           # m2/m
P_R1C = 2           # R1/Cr
P_R2C = 3           # R2/Cr
P_RR1 = 4           # r1 = m R1^2 / I1
P_RR2 = 5           # r2 = m R2^2 / I2
P_N1 = 6            # teeth of gear 1
P_SIGMA = 7         # bearing number 2 mu omega0 L R^3 / (k0 Cr^3)
P_DL = 8            # D/L
P_BMODEL = 9        # 0 finite, 1 short, 2 linear (eight coefficients, eq. 20)
P_CG = 10           # c_g omega0 / k0 = 2 zeta_g
P_B = 11            # b/Cr
P_DAMP = 12         # mesh damping mode (mesh.DAMPING_*)
P_G1 = 13           # m1 g cos(theta) / (k0 Cr) (0 without gravity; theta = gravity_angle)
P_G2 = 14           # m2 g cos(theta) / (k0 Cr)
P_EU1 = 15          # unbalance eccentricity gear 1 / Cr
P_EU2 = 16          # unbalance eccentricity gear 2 / Cr
P_OMEGA1 = 17       # prescribed Omega1 (five-DOF model)
P_NH = 18           # number of harmonics used
P_E0 = 19           # e0/Cr
P_T1 = 20           # torque law of M1 (NTL)
P_T2 = P_T1 + NTL   # torque law of M2 (NTL)
P_KC = P_T2 + NTL   # k_cp/k0 (NH_MAX)
P_KS = P_KC + NH_MAX
P_EC = P_KS + NH_MAX   # e_cp/Cr
P_ES = P_EC + NH_MAX
P_LB1 = P_ES + NH_MAX  # linear bearing 1 (NLB)
P_LB2 = P_LB1 + NLB
P_MODE = P_LB2 + NLB   # frozen backlash branch during a step (set by the integrator), -1: from W
P_EPS2 = P_MODE + 1    # eps_contact^2: journal contact where eps >= eps_contact
P_GX1 = P_EPS2 + 1     # m1 g sin(theta) / (k0 Cr): weight component normal to the line of action
P_GX2 = P_EPS2 + 2     # m2 g sin(theta) / (k0 Cr)  (theta = gravity_angle; P_G1, P_G2: cos parts)
P_SIZE = P_EPS2 + 3

# backlash branches (eq. after 10): drive-side contact, teeth apart, back-side contact
MODE_FREE_W = -1
MODE_DRIVE = 0
MODE_APART = 1
MODE_BACK = 2
SURFACE_TOL = 1e-11    # |W -/+ b| below this (in Cr) counts as on the switching surface

BEARING_LINEAR = 2

N6 = 12
N5 = 10


@jit(inline="always")
def torque(p, off, tau, phi, Om):
    """Normalised torque law M_hat = M0 + c1 Om + c2 Om^2 + A_t cos(nu tau) + A_phi cos(k phi)
    + s_t (tau - tau_0), coefficients ``p[off:off + NTL]`` in that order; the time-linear
    term is an input that varies linearly over a communication step (FMI input
    derivatives, :mod:`gearfmu.fmus._native_gearpair`)."""
    m = p[off] + p[off + 1] * Om + p[off + 2] * Om * Om
    if p[off + 3] != 0.0:
        m += p[off + 3] * fmath.cos(p[off + 4] * tau)
    if p[off + 5] != 0.0:
        m += p[off + 5] * fmath.cos(p[off + 6] * phi)
    if p[off + 7] != 0.0:
        m += p[off + 7] * (tau - p[off + 8])
    return m


@jit(inline="always")
def bearing_restoring(p, off, X, Y, Xd, Yd, Om):
    """Restoring force (f_x, f_y) of eqs. (1)-(6) = minus the film force on the journal,
    normalised by k0 Cr; returns (fx, fy, contact)."""
    model = int(p[P_BMODEL])
    if model == BEARING_LINEAR:
        dx = X - p[off]
        dy = Y - p[off + 1]
        fx = p[off + 2] + p[off + 4] * dx + p[off + 5] * dy + p[off + 8] * Xd + p[off + 9] * Yd
        fy = p[off + 3] + p[off + 6] * dx + p[off + 7] * dy + p[off + 10] * Xd + p[off + 11] * Yd
        return fx, fy, False
    if X * X + Y * Y >= p[P_EPS2]:
        return 0.0, 0.0, True
    gx, gy = film_force_nd(model, X, Y, Xd, Yd, Om, p[P_DL])
    s = p[P_SIGMA]
    return s * gx, s * gy, False


@jit(inline="always")
def bearings(p, y, h, Om1, Om2):
    """Restoring forces of the two bearings of a gear pair (positions ``y[0:2]``, ``y[3:5]``,
    velocities ``h`` further; bearing 2 spins at ``-Om2``): ``(fx1, fy1, fx2, fy2, status)``,
    status 1 or 2 for a bearing in contact (bearing 2 is not evaluated when 1 is)."""
    fx1, fy1, c1 = bearing_restoring(p, P_LB1, y[0], y[1], y[h], y[h + 1], Om1)
    if c1:
        return fx1, fy1, fx1, fy1, 1
    fx2, fy2, c2 = bearing_restoring(p, P_LB2, y[3], y[4], y[h + 3], y[h + 4], -Om2)
    if c2:
        return fx1, fy1, fx2, fy2, 2
    return fx1, fy1, fx2, fy2, 0


@jit(inline="always")
def applied_forces(p, mu1, mu2, phi1, Om1, phi2, Om2):
    """The applied forces ``(Fx1, Fy1, Fx2, Fy2)`` of eqs. (1)-(5): gravity, and the unbalance
    ``mu_i (e_u/Cr) Omega_i^2`` along the mass offset at ``phi1`` and ``-phi2`` (module
    docstring)."""
    Fx1 = p[P_GX1]
    Fy1 = p[P_G1]
    Fx2 = p[P_GX2]
    Fy2 = p[P_G2]
    if p[P_EU1] != 0.0:
        a = mu1 * p[P_EU1] * Om1 * Om1
        Fx1 += a * fmath.cos(phi1)
        Fy1 += a * fmath.sin(phi1)
    if p[P_EU2] != 0.0:
        a = mu2 * p[P_EU2] * Om2 * Om2
        Fx2 += a * fmath.cos(phi2)
        Fy2 -= a * fmath.sin(phi2)
    return Fx1, Fy1, Fx2, Fy2


@jit
def mesh_force_branch(W, Wd, kg, b, cg, damping_mode, mode):
    """Mesh force eq. (9) on a given backlash branch (``mode`` >= 0), or on the branch that
    W lies in (``mode`` == -1). A frozen branch is extended analytically across its switching
    surface, so that an integration step that crosses it stays smooth; the integrator then
    truncates the step at the crossing (see :func:`switch_value`)."""
    if mode < 0:
        return mesh_force(W, Wd, kg, b, cg, damping_mode)
    if mode == MODE_APART:
        if damping_mode == DAMPING_CONTACT:
            return 0.0
        return cg * Wd
    if mode == MODE_DRIVE:
        return cg * Wd + kg * (W - b)
    return cg * Wd + kg * (W + b)


@jit
def region(W, Wd, b):
    """Backlash branch of state (W, W'); on a surface (within SURFACE_TOL) the direction of
    motion decides."""
    if W - b > SURFACE_TOL:
        return MODE_DRIVE
    if W + b < -SURFACE_TOL:
        return MODE_BACK
    if abs(W) < b - SURFACE_TOL:
        return MODE_APART
    if W > 0.0:
        return MODE_DRIVE if Wd >= 0.0 else MODE_APART
    return MODE_BACK if Wd <= 0.0 else MODE_APART


@jit
def branch_margin(W, b, mode):
    """>= 0 while W stays on branch ``mode``; its sign change is the switching event."""
    if mode == MODE_DRIVE:
        return W - b
    if mode == MODE_BACK:
        return -b - W
    return b - abs(W)


@jit(inline="always")
def mesh6(p, y, mode=-1):
    """Mesh quantities of the six-DOF model: (W, W', kg, fg)."""
    nh = int(p[P_NH])
    th = p[P_N1] * y[2]
    kg, _, _, e, de, _ = fourier2(th, p, 1.0, P_KC, P_KS, p[P_E0], P_EC, P_ES, nh)
    W = y[5] + y[1] - y[4] - e
    Wd = y[11] + y[7] - y[10] - de * p[P_N1] * y[8]
    fg = mesh_force_branch(W, Wd, kg, p[P_B], p[P_CG], int(p[P_DAMP]), mode)
    return W, Wd, kg, fg


@jit(inline="always")
def rhs6(tau, y, p, dy):
    """Six-DOF model, eq. (12), normalised (see module docstring)."""
    mu1 = p[P_MU1]
    mu2 = p[P_MU2]
    Om1 = y[8]
    phi2 = (p[P_R1C] * y[2] - y[5]) / p[P_R2C]
    Om2 = (p[P_R1C] * Om1 - y[11]) / p[P_R2C]
    W, Wd, kg, fg = mesh6(p, y, int(p[P_MODE]))
    fx1, fy1, fx2, fy2, c = bearings(p, y, 6, Om1, Om2)
    if c:
        return c
    M1 = torque(p, P_T1, tau, y[2], Om1)
    M2 = torque(p, P_T2, tau, phi2, Om2)
    Fx1, Fy1, Fx2, Fy2 = applied_forces(p, mu1, mu2, y[2], Om1, phi2, Om2)
    for i in range(6):
        dy[i] = y[6 + i]
    dy[6] = (Fx1 - fx1) / mu1
    dy[7] = (Fy1 - fy1 - fg) / mu1
    dy[8] = p[P_RR1] / p[P_R1C] * (M1 - fg)
    dy[9] = (Fx2 - fx2) / mu2
    dy[10] = (Fy2 - fy2 + fg) / mu2
    dy[11] = p[P_RR1] * M1 + p[P_RR2] * M2 - fg
    return 0


@jit(inline="always")
def mesh5(p, tau, y, mode=-1):
    """Mesh quantities of the five-DOF model: (kg, e, e', e'', fg) with time derivatives in tau."""
    nh = int(p[P_NH])
    OmM = p[P_N1] * p[P_OMEGA1]
    th = OmM * tau
    kg, _, _, e, de, dde = fourier2(th, p, 1.0, P_KC, P_KS, p[P_E0], P_EC, P_ES, nh)
    fg = mesh_force_branch(y[2], y[7], kg, p[P_B], p[P_CG], int(p[P_DAMP]), mode)
    return kg, e, de * OmM, dde * OmM * OmM, fg


@jit(inline="always")
def rhs5(tau, y, p, dy):
    """Five-DOF model, eq. (18), normalised (see module docstring)."""
    mu1 = p[P_MU1]
    mu2 = p[P_MU2]
    Om1 = p[P_OMEGA1]
    Om2 = Om1 * p[P_R1C] / p[P_R2C]
    kg, e, ed, edd, fg = mesh5(p, tau, y, int(p[P_MODE]))
    fx1, fy1, fx2, fy2, c = bearings(p, y, 5, Om1, Om2)
    if c:
        return c
    phi1 = Om1 * tau
    phi2 = Om2 * tau
    M1 = torque(p, P_T1, tau, phi1, Om1)
    M2 = torque(p, P_T2, tau, phi2, Om2)
    F = p[P_RR1] * M1 + p[P_RR2] * M2 - edd
    Fx1, Fy1, Fx2, Fy2 = applied_forces(p, mu1, mu2, phi1, Om1, phi2, Om2)
    for i in range(5):
        dy[i] = y[5 + i]
    a1 = (Fy1 - fy1 - fg) / mu1
    a2 = (Fy2 - fy2 + fg) / mu2
    dy[5] = (Fx1 - fx1) / mu1
    dy[6] = a1
    dy[7] = F - fg + a1 - a2
    dy[8] = (Fx2 - fx2) / mu2
    dy[9] = a2
    return 0


@jit(inline="always")
def _aux(p, y, h, Om1, Om2, out, W, Wd, kg, fg, o8, o9):
    """Fill the derived outputs ``[W, W', kg, fg, Fb1x, Fb1y, Fb2x, Fb2y, o8, o9]`` of either
    model (film forces of both bearings, evaluated even in contact, as :func:`bearings` with
    velocities ``h`` further); returns the rhs status."""
    fx1, fy1, c1 = bearing_restoring(p, P_LB1, y[0], y[1], y[h], y[h + 1], Om1)
    fx2, fy2, c2 = bearing_restoring(p, P_LB2, y[3], y[4], y[h + 3], y[h + 4], -Om2)
    vals = (W, Wd, kg, fg, -fx1, -fy1, -fx2, -fy2, o8, o9)
    for i in range(10):
        out[i] = vals[i]
    return 1 if c1 else (2 if c2 else 0)


@jit
def aux6(tau, y, p, out):
    """Derived outputs of the six-DOF model, normalised:
    [W, W', kg, fg, Fb1x, Fb1y, Fb2x, Fb2y, phi2, Om2] (Fb: film force on the journal)."""
    W, Wd, kg, fg = mesh6(p, y)
    Om2 = (p[P_R1C] * y[8] - y[11]) / p[P_R2C]
    phi2 = (p[P_R1C] * y[2] - y[5]) / p[P_R2C]
    return _aux(p, y, 6, y[8], Om2, out, W, Wd, kg, fg, phi2, Om2)


@jit
def aux5(tau, y, p, out):
    """Derived outputs of the five-DOF model, normalised: [W, W', kg, fg, Fb1x, Fb1y, Fb2x, Fb2y, e, 0]."""
    kg, e, ed, edd, fg = mesh5(p, tau, y)
    Om1 = p[P_OMEGA1]
    Om2 = Om1 * p[P_R1C] / p[P_R2C]
    return _aux(p, y, 5, Om1, Om2, out, y[2], y[7], kg, fg, e, 0.0)


@jit(inline="always")
def set_mode(model6, tau, y, p):
    """Freeze the backlash branch of the state for the next step (p[P_MODE]); False when the
    mesh has no switching surface (b = 0)."""
    if p[P_B] <= 0.0:
        p[P_MODE] = MODE_FREE_W
        return False
    if model6:
        W, Wd, _, _ = mesh6(p, y, MODE_FREE_W)
    else:
        W, Wd = y[2], y[7]
    p[P_MODE] = region(W, Wd, p[P_B])
    return True


@jit(inline="always")
def switch_value(model6, tau, y, p):
    """Margin of the state to the boundary of the frozen branch (>= 0 inside)."""
    if model6:
        W, _, _, _ = mesh6(p, y, MODE_FREE_W)
    else:
        W = y[2]
    return branch_margin(W, p[P_B], int(p[P_MODE]))
