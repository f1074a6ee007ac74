"""Independent plain-numpy twin of the gear-pair right-hand sides, written directly in SI.

Written from the paper (Theodossiades & Natsiavas, J. Sound Vib. 243(4), 2001, sections 2-3)
and ``docs/physics.md`` sections 2-5 only; it deliberately does **not** import or mirror
gearfmu's kernels (``gearfmu/models/kernels.py``, ``gearfmu/bearing/kernels.py``), nor the
normalisation of eq. (13): every quantity here is SI, so a derivation or scaling error in
either implementation shows up as a disagreement. Only :class:`gearfmu.physics.params.GearPairParams`
(the SI parameter container and its derived ``m``, ``c_g``) is shared.

Functions
---------
``film_force(u, v, ud, vd, spin, P) -> (Fx, Fy)``
    finite-length impedance film force ON THE JOURNAL [N] (notes section 1).
``f6(t, x, P) -> dx/dt``
    six-DOF model, eq. (12) (eqs. 1-7, 9, 10, backlash),
    ``x = [u1, v1, phi1, u2, v2, phi2, u1', v1', phi1', u2', v2', phi2']``.
``f5(t, x, P, omega1) -> dx/dt``
    five-DOF model, eq. (18) with the mass matrix derived below (corrected row 5),
    ``x = [u1, v1, w, u2, v2, u1', v1', w', u2', v2']``.
``mass_matrix5(P)``
    the 5x5 mass matrix of eq. (18).

Conventions (shared with gearfmu so that the twins are comparable): x horizontal, y along
the line of action; gravity +y on both gears; bearing 1 spins at +phi1', bearing 2 at
-phi2' (counter-rotating gears, phi2 measured so that rolling is R1 phi1 = R2 phi2);
unbalance force m_i e_ui phi_i'^2 along (cos phi1, sin phi1) on gear 1 and
(cos phi2, -sin phi2) on gear 2, tangential term neglected.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["ContactError", "film_force", "mesh_series", "f6", "f5", "mass_matrix5"]


class ContactError(ValueError):
    """eps >= 1 in a bearing: the impedance formula does not apply (journal contact)."""


# --------------------------------------------------------------------------------------------
# Journal bearing: finite-length impedance (Childs, Moes & van Leeuwen 1977), notes section 1
# --------------------------------------------------------------------------------------------
def film_force(u, v, ud, vd, spin, P):
    """Film force on the journal [N], finite-length impedance method (notes section 1).

    u, v [m] journal-centre displacement; ud, vd [m/s] its velocity; spin [rad/s] signed
    journal speed (counter-clockwise about +z positive), sleeve fixed.
    Returns ``F = -2 mu Vs L (R/Cr)^3 W (cos phi, sin phi)``. Raises :class:`ContactError`
    for eps >= 1.
    """
    Cr = P.clearance
    L = P.length
    D = P.diameter
    R = 0.5 * D
    DL = D / L
    eps = math.hypot(u, v) / Cr
    if not eps < 1.0:
        raise ContactError(f"eps = {eps} >= 1")
    beta = math.atan2(v, u)
    wbar = 0.5 * spin
    # squeeze velocity in the frame turning at wbar (notes: the paper's sign of wbar is wrong)
    Vx = ud + wbar * v
    Vy = vd - wbar * u
    Vs = math.hypot(Vx, Vy)
    if Vs == 0.0:
        return 0.0, 0.0
    eta_V = math.atan2(Vy, Vx)
    alpha = beta - eta_V
    a = eps * math.cos(alpha)
    b = eps * math.sin(alpha)
    B = (1.0 - eps * eps) * DL * DL
    if b == 0.0:
        gamma = alpha                      # the b -> 0 limit
    else:
        sq = math.sqrt(1.0 - b * b)
        A = 4.0 * (1.0 + 2.12 * B) * sq / (3.0 * (1.0 + 3.60 * B) * b)
        gamma = ((1.0 - a / sq) * (math.atan(A) - 0.5 * math.pi * math.copysign(1.0, b)
                                   + math.asin(b))
                 + alpha - math.asin(b))
    zeta = eps * math.cos(gamma)
    eta = eps * math.sin(gamma)
    Q = (1.0 - zeta) * DL * DL
    E = 1.0 + 2.12 * Q
    G = 3.0 * eta * (1.0 + 3.60 * Q) / (4.0 * (1.0 - zeta))
    W = 1.0 / (0.15 * math.sqrt(E * E + G * G) * (1.0 - zeta) ** 1.5)
    phi = eta_V + alpha - gamma
    mag = 2.0 * P.viscosity * Vs * L * (R / Cr) ** 3 * W
    return -mag * math.cos(phi), -mag * math.sin(phi)


# --------------------------------------------------------------------------------------------
# Gear mesh: Fourier series (eqs. 8, 10), backlash dead zone, mesh force (eq. 9)
# --------------------------------------------------------------------------------------------
def mesh_series(theta, P):
    """Static transmission error and mesh stiffness as functions of the mesh phase
    ``theta`` (= n1 phi1 in eq. 12, = omega_M t in eq. 18).

    Returns ``e, de/dtheta, d2e/dtheta2`` [m] and ``k_g`` [N/m];
    ``k_g = k0 [1 + sum_p (k_cos[p] cos(p theta) + k_sin[p] sin(p theta))]`` (relative
    amplitudes), ``e = e0 + sum_p (e_cos[p] cos(p theta) + e_sin[p] sin(p theta))``.
    """
    e = P.e0
    de = 0.0
    d2e = 0.0
    for i, c in enumerate(P.e_cos):
        p = i + 1
        e += c * math.cos(p * theta)
        de -= p * c * math.sin(p * theta)
        d2e -= p * p * c * math.cos(p * theta)
    for i, s in enumerate(P.e_sin):
        p = i + 1
        e += s * math.sin(p * theta)
        de += p * s * math.cos(p * theta)
        d2e -= p * p * s * math.sin(p * theta)
    rel = 1.0
    for i, c in enumerate(P.k_cos):
        rel += c * math.cos((i + 1) * theta)
    for i, s in enumerate(P.k_sin):
        rel += s * math.sin((i + 1) * theta)
    return e, de, d2e, P.k0 * rel


def _dead_zone(w, b):
    """Backlash function f_g(w) (equation after eq. 10), half-width b."""
    if w >= b:
        return w - b
    if w <= -b:
        return w + b
    return 0.0


def _mesh_force(w, wd, kg, P):
    """f_g = c_g w' + k_g f_g(w), eq. (9); with ``mesh_damping == 'contact'`` no damping
    while the teeth are apart (|w| < b, paper Fig. 9(b))."""
    b = P.backlash
    c = P.c_g
    if P.mesh_damping == "contact" and abs(w) < b:
        c = 0.0
    return c * wd + kg * _dead_zone(w, b)


def _check(P):
    assert P.bearing_model == "finite", "the twin implements the finite-length bearing only"


# --------------------------------------------------------------------------------------------
# Six-DOF model, eq. (12): eqs. (1)-(6) written out
# --------------------------------------------------------------------------------------------
def f6(t, x, P):
    """dx/dt of the six-DOF model (eq. 12) in SI.

    x = [u1, v1, phi1, u2, v2, phi2, u1', v1', phi1', u2', v2', phi2'].
    """
    _check(P)
    u1, v1, p1, u2, v2, p2, u1d, v1d, p1d, u2d, v2d, p2d = (float(q) for q in x)
    g = P.g if P.gravity else 0.0
    e, de, _, kg = mesh_series(P.n1 * p1, P)
    # eq. (7) and its time derivative (chain rule through e(phi1))
    w = P.R1 * p1 - P.R2 * p2 + v1 - v2 - e
    wd = P.R1 * p1d - P.R2 * p2d + v1d - v2d - de * P.n1 * p1d
    fg = _mesh_force(w, wd, kg, P)
    # film forces on the journals; the restoring forces f_x, f_y of eqs. (1)-(6) are minus these
    F1x, F1y = film_force(u1, v1, u1d, v1d, +p1d, P)
    F2x, F2y = film_force(u2, v2, u2d, v2d, -p2d, P)
    # external forces: gravity along +y, unbalance along the rotating mass offset
    ub1 = P.m1 * P.unbalance1 * p1d * p1d
    ub2 = P.m2 * P.unbalance2 * p2d * p2d
    Fx1 = ub1 * math.cos(p1)
    Fy1 = P.m1 * g + ub1 * math.sin(p1)
    Fx2 = ub2 * math.cos(p2)
    Fy2 = P.m2 * g - ub2 * math.sin(p2)
    M1 = P.M1(t, p1, p1d)
    M2 = P.M2(t, p2, p2d)
    acc = np.array([
        (Fx1 + F1x) / P.m1,                  # eq. (1)
        (Fy1 + F1y - fg) / P.m1,             # eq. (2)
        (M1 - P.R1 * fg) / P.I1,             # eq. (3)
        (Fx2 + F2x) / P.m2,                  # eq. (4)
        (Fy2 + F2y + fg) / P.m2,             # eq. (5)
        (-M2 + P.R2 * fg) / P.I2,            # eq. (6)
    ])
    return np.concatenate([np.array([u1d, v1d, p1d, u2d, v2d, p2d]), acc])


# --------------------------------------------------------------------------------------------
# Five-DOF model, eq. (18)
# --------------------------------------------------------------------------------------------
def mass_matrix5(P):
    """Mass matrix of eq. (18) for (u1, v1, w, u2, v2).

    Derivation (rigid-body rotation eliminated): from eqs. (3), (6),
    R1 phi1'' - R2 phi2'' = R1 M1/I1 + R2 M2/I2 - f_g / m with m = I1 I2/(I1 R2^2 + I2 R1^2);
    with eq. (7), w'' = R1 phi1'' - R2 phi2'' + v1'' - v2'' - e'', hence eq. (15)
    ``m (w'' - v1'' + v2'') + f_g = F``, F = m [R1 M1/I1 + R2 M2/I2 - e''].
    Substituting f_g = F - m (w'' - v1'' + v2'') into eq. (2):
    ``(m1 + m) v1'' - m w'' - m v2'' + f_y1 = F_y1 - F`` (row 2), and into eq. (5):
    ``(m2 + m) v2'' + m w'' - m v1'' + f_y2 = F_y2 + F`` (row 5 = (0, -m, m, 0, m + m2);
    the printed eq. (17) has the sign of v1'' wrong, its matrix is right).
    """
    m = P.m
    return np.array([
        [P.m1, 0.0, 0.0, 0.0, 0.0],
        [0.0, P.m1 + m, -m, 0.0, -m],
        [0.0, -m, m, 0.0, m],
        [0.0, 0.0, 0.0, P.m2, 0.0],
        [0.0, -m, m, 0.0, m + P.m2],
    ])


_M5_CACHE: dict = {}


def _m5(P):
    key = (P.m1, P.m2, P.m)
    M = _M5_CACHE.get(key)
    if M is None:
        M = _M5_CACHE[key] = mass_matrix5(P)
    return M


def f5(t, x, P, omega1):
    """dx/dt of the five-DOF model (eq. 18) in SI at prescribed speed omega1 [rad/s].

    x = [u1, v1, w, u2, v2, u1', v1', w', u2', v2']. omega2 = omega1 R1/R2,
    omega_M = n1 omega1; phases phi1 = omega1 t, phi2 = omega2 t.
    """
    _check(P)
    u1, v1, w, u2, v2, u1d, v1d, wd, u2d, v2d = (float(q) for q in x)
    g = P.g if P.gravity else 0.0
    om1 = float(omega1)
    om2 = om1 * P.R1 / P.R2
    omM = P.n1 * om1
    p1 = om1 * t
    p2 = om2 * t
    _, _, d2e_dth2, kg = mesh_series(omM * t, P)
    e_dd = d2e_dth2 * omM * omM                       # e''(t)
    M1 = P.M1(t, p1, om1)
    M2 = P.M2(t, p2, om2)
    F = P.m * (P.R1 * M1 / P.I1 + P.R2 * M2 / P.I2 - e_dd)   # eq. (15)
    fg = _mesh_force(w, wd, kg, P)
    F1x, F1y = film_force(u1, v1, u1d, v1d, +om1, P)
    F2x, F2y = film_force(u2, v2, u2d, v2d, -om2, P)
    ub1 = P.m1 * P.unbalance1 * om1 * om1
    ub2 = P.m2 * P.unbalance2 * om2 * om2
    Fx1 = ub1 * math.cos(p1)
    Fy1 = P.m1 * g + ub1 * math.sin(p1)
    Fx2 = ub2 * math.cos(p2)
    Fy2 = P.m2 * g - ub2 * math.sin(p2)
    # right-hand side f(t) - C u' - k(t, w) - f_b of eq. (18), with f_b = -(film force)
    rhs = np.array([
        Fx1 + F1x,
        Fy1 - F + F1y,
        F - fg,
        Fx2 + F2x,
        Fy2 + F + F2y,
    ])
    acc = np.linalg.solve(_m5(P), rhs)
    return np.concatenate([np.array([u1d, v1d, wd, u2d, v2d]), acc])
