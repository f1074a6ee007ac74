r"""Analytic derivatives of the film-force kernels (forward-mode differentiation in numba).

:func:`film_force_jac` returns the film force ``g`` of :func:`~gearfmu.physics.bearing.kernels.film_force_nd`
together with its partial derivatives with respect to the five inputs ``(X, Y, Xd, Yd, Om)``.
The kernels of :mod:`gearfmu.physics.bearing.kernels` are left untouched (they are compiled into
the native FMUs); the derivative kernels here re-trace the same operations on dual numbers
``(v, (dv/dX, dv/dY, dv/dvx, dv/dvy))``, ``v`` a value, the tuple its gradient in the
position and the squeeze velocity ``V = (Xd + Om/2 Y, Yd - Om/2 X)`` (module docstring of
:mod:`~gearfmu.physics.bearing.kernels`), and the chain rule through ``V`` gives the five
partials. The results are exact up to rounding (tests compare them with central differences
of the force kernels at random states).

Where the force is not differentiable (``Vs = 0``; ``eps = 0``) or outside the film
(``eps >= 1``) the derivatives returned are zero.
"""
from __future__ import annotations

import math

from gearfmu._jit import jit
from gearfmu.physics import fmath
from gearfmu.physics.bearing.kernels import FINITE, SHORT

_HALF_PI = 0.5 * math.pi
_Z4 = (0.0, 0.0, 0.0, 0.0)


# ---- dual-number helpers: gradients are 4-tuples ------------------------------------------
@jit
def _sc(c, d):
    return (c * d[0], c * d[1], c * d[2], c * d[3])


@jit
def _ax(a, da, b, db):
    """a da + b db (a, b scalars)."""
    return (a * da[0] + b * db[0], a * da[1] + b * db[1], a * da[2] + b * db[2],
            a * da[3] + b * db[3])


@jit
def _mul(a, da, b, db):
    return a * b, _ax(b, da, a, db)


@jit
def _div(a, da, b, db):
    q = a / b
    return q, _ax(1.0 / b, da, -q / b, db)


@jit
def _hyp(a, da, b, db):
    r = fmath.hypot(a, b)
    return r, _ax(a / r, da, b / r, db)


@jit
def _atan2(y, dy, x, dx):
    r2 = x * x + y * y
    return fmath.atan2(y, x), _ax(x / r2, dy, -y / r2, dx)


@jit
def _chain(dv, s):
    """The five partials (X, Y, Xd, Yd, Om) of a quantity whose gradient in
    (X, Y, vx, vy) is dv, with vx = Xd + Om/2 Y, vy = Yd - Om/2 X."""
    h = 0.5 * s[4]
    return (dv[0] - h * dv[3], dv[1] + h * dv[2], dv[2], dv[3],
            0.5 * (s[1] * dv[2] - s[0] * dv[3]))


@jit
def _squeeze(X, Y, vx, vy):
    """Common start of both laws: Vs, eps, (cb, sb), (ca, sa), each with its gradient."""
    Vs = fmath.hypot(vx, vy)
    dVs = (0.0, 0.0, vx / Vs, vy / Vs)
    eps = fmath.hypot(X, Y)
    deps = (X / eps, Y / eps, 0.0, 0.0)
    cv, dcv = _div(vx, (0.0, 0.0, 1.0, 0.0), Vs, dVs)
    sv, dsv = _div(vy, (0.0, 0.0, 0.0, 1.0), Vs, dVs)
    cb, dcb = _div(X, (1.0, 0.0, 0.0, 0.0), eps, deps)
    sb, dsb = _div(Y, (0.0, 1.0, 0.0, 0.0), eps, deps)
    ca = cb * cv + sb * sv
    dca = _ax(cv, dcb, cb, dcv)
    dca = _ax(1.0, dca, 1.0, _ax(sv, dsb, sb, dsv))
    sa = sb * cv - cb * sv
    dsa = _ax(cv, dsb, sb, dcv)
    dsa = _ax(1.0, dsa, -1.0, _ax(sv, dcb, cb, dsv))
    return Vs, dVs, eps, deps, cb, dcb, sb, dsb, ca, dca, sa, dsa


@jit
def finite_force_grad(X, Y, vx, vy, DL):
    """Finite-length impedance force g and its gradients in (X, Y, vx, vy) (0 < eps < 1, Vs > 0)."""
    Vs, dVs, eps, deps, cb, dcb, sb, dsb, ca, dca, sa, dsa = _squeeze(X, Y, vx, vy)
    a, da = _mul(eps, deps, ca, dca)
    b, db = _mul(eps, deps, sa, dsa)
    DL2 = DL * DL
    B = (1.0 - eps * eps) * DL2
    dB = _sc(-2.0 * eps * DL2, deps)
    sq = math.sqrt(1.0 - b * b)
    dsq = _sc(-b / sq, db)
    asb = fmath.asin(b)
    dasb = _sc(1.0 / sq, db)
    # Ainv = 3 (1 + 3.60 B) b / (4 (1 + 2.12 B) sq)
    num, dnum = _mul(3.0 * (1.0 + 3.60 * B), _sc(3.0 * 3.60, dB), b, db)
    den, dden = _mul(4.0 * (1.0 + 2.12 * B), _sc(4.0 * 2.12, dB), sq, dsq)
    Ainv, dAinv = _div(num, dnum, den, dden)
    at = fmath.atan(Ainv)
    dat = _sc(1.0 / (1.0 + Ainv * Ainv), dAinv)
    r, dr = _div(a, da, sq, dsq)
    u = asb - at
    du = _ax(1.0, dasb, -1.0, dat)
    dg, ddg = _mul(1.0 - r, _sc(-1.0, dr), u, du)
    dg -= asb
    ddg = _ax(1.0, ddg, -1.0, dasb)
    sd, cd = fmath.sincos(dg)
    dcd = _sc(-sd, ddg)
    dsd = _sc(cd, ddg)
    cg = ca * cd - sa * sd
    dcg = _ax(1.0, _ax(cd, dca, ca, dcd), -1.0, _ax(sd, dsa, sa, dsd))
    sg = sa * cd + ca * sd
    dsg = _ax(1.0, _ax(cd, dsa, sa, dcd), 1.0, _ax(sd, dca, ca, dsd))
    zeta, dzeta = _mul(eps, deps, cg, dcg)
    eta, deta = _mul(eps, deps, sg, dsg)
    omz = 1.0 - zeta
    domz = _sc(-1.0, dzeta)
    Q = omz * DL2
    dQ = _sc(DL2, domz)
    E = 1.0 + 2.12 * Q
    dE = _sc(2.12, dQ)
    # G = 3 eta (1 + 3.60 Q) / (4 omz)
    gn, dgn = _mul(3.0 * eta, _sc(3.0, deta), 1.0 + 3.60 * Q, _sc(3.60, dQ))
    G, dG = _div(gn, dgn, 4.0 * omz, _sc(4.0, domz))
    hy, dhy = _hyp(E, dE, G, dG)
    s15 = math.sqrt(omz)
    o15 = omz * s15
    do15 = _sc(1.5 * s15, domz)
    wd, dwd = _mul(0.15 * hy, _sc(0.15, dhy), o15, do15)
    W = 1.0 / wd
    dW = _sc(-W * W, dwd)
    cphi = cb * cg + sb * sg
    dcphi = _ax(1.0, _ax(cg, dcb, cb, dcg), 1.0, _ax(sg, dsb, sb, dsg))
    sphi = sb * cg - cb * sg
    dsphi = _ax(1.0, _ax(cg, dsb, sb, dcg), -1.0, _ax(sg, dcb, cb, dsg))
    m, dm = _mul(Vs, dVs, W, dW)
    gx, dgx = _mul(m, dm, cphi, dcphi)
    gy, dgy = _mul(m, dm, sphi, dsphi)
    return gx, dgx, gy, dgy


@jit
def short_force_grad(X, Y, vx, vy, DL):
    """Short-bearing force g and its gradients in (X, Y, vx, vy) (0 < eps < 1, Vs > 0)."""
    Vs, dVs, eps, deps, cb, dcb, sb, dsb, ca, dca, sa, dsa = _squeeze(X, Y, vx, vy)
    alpha, dalpha = _atan2(sa, dsa, ca, dca)
    p1 = -alpha - _HALF_PI
    p2 = -alpha + _HALF_PI
    dp = _sc(-1.0, dalpha)
    e2 = eps * eps
    de2 = _sc(2.0 * eps, deps)
    om2 = 1.0 - e2
    dom2 = _sc(-1.0, de2)
    k2, dk2 = _div(1.0 + eps, deps, 1.0 - eps, _sc(-1.0, deps))
    k = math.sqrt(k2)
    dk = _sc(0.5 / k, dk2)
    s1, c1 = fmath.sincos(p1)
    s2, c2 = fmath.sincos(p2)
    dc1 = _sc(-s1, dp)
    ds1 = _sc(c1, dp)
    dc2 = _sc(-s2, dp)
    ds2 = _sc(c2, dp)
    sh1, ch1 = fmath.sincos(0.5 * p1)
    sh2, ch2 = fmath.sincos(0.5 * p2)
    y1, dy1 = _mul(k, dk, sh1, _sc(0.5 * ch1, dp))
    y2, dy2 = _mul(k, dk, sh2, _sc(0.5 * ch2, dp))
    t1, dt1 = _atan2(y1, dy1, ch1, _sc(-0.5 * sh1, dp))
    t2, dt2 = _atan2(y2, dy2, ch2, _sc(-0.5 * sh2, dp))
    t1 *= 2.0
    t2 *= 2.0
    dt1 = _sc(2.0, dt1)
    dt2 = _sc(2.0, dt2)
    h1, dh1 = _mul(eps, deps, c1, dc1)
    h1 = 1.0 - h1
    dh1 = _sc(-1.0, dh1)
    h2, dh2 = _mul(eps, deps, c2, dc2)
    h2 = 1.0 - h2
    dh2 = _sc(-1.0, dh2)
    sqom = math.sqrt(om2)
    dsqom = _sc(0.5 / sqom, dom2)
    cT1, dcT1 = _div(c1 - eps, _ax(1.0, dc1, -1.0, deps), h1, dh1)
    u1, du1 = _mul(sqom, dsqom, s1, ds1)
    sT1, dsT1 = _div(u1, du1, h1, dh1)
    cT2, dcT2 = _div(c2 - eps, _ax(1.0, dc2, -1.0, deps), h2, dh2)
    u2, du2 = _mul(sqom, dsqom, s2, ds2)
    sT2, dsT2 = _div(u2, du2, h2, dh2)
    dT = t2 - t1
    ddT = _ax(1.0, dt2, -1.0, dt1)
    sc2, dsc2 = _mul(sT2, dsT2, cT2, dcT2)
    sc1, dsc1 = _mul(sT1, dsT1, cT1, dcT1)
    sc = sc2 - sc1
    dsc = _ax(1.0, dsc2, -1.0, dsc1)
    dS = sT2 - sT1
    ddS = _ax(1.0, dsT2, -1.0, dsT1)
    # Icc = ((0.5 + e2) dT + 0.5 sc + 2 eps dS) / (om2^2 sqom)
    n1, dn1 = _mul(0.5 + e2, de2, dT, ddT)
    n3, dn3 = _mul(2.0 * eps, _sc(2.0, deps), dS, ddS)
    ncc = n1 + 0.5 * sc + n3
    dncc = _ax(1.0, _ax(1.0, dn1, 0.5, dsc), 1.0, dn3)
    o4, do4 = _mul(om2 * om2, _sc(2.0 * om2, dom2), sqom, dsqom)
    Icc, dIcc = _div(ncc, dncc, o4, do4)
    o3, do3 = _mul(om2, dom2, sqom, dsqom)
    Iss, dIss = _div(0.5 * (dT - sc), _ax(0.5, ddT, -0.5, dsc), o3, do3)
    q2, dq2 = _div(c2 * c2, _sc(2.0 * c2, dc2), h2 * h2, _sc(2.0 * h2, dh2))
    q1, dq1 = _div(c1 * c1, _sc(2.0 * c1, dc1), h1 * h1, _sc(2.0 * h1, dh1))
    Ics = -0.5 * (q2 - q1)
    dIcs = _ax(-0.5, dq2, 0.5, dq1)
    fac = 2.0 * Vs / (DL * DL)
    dfac = _sc(2.0 / (DL * DL), dVs)
    a1, da1 = _mul(ca, dca, Icc, dIcc)
    a2, da2 = _mul(sa, dsa, Ics, dIcs)
    gr, dgr = _mul(fac, dfac, a1 - a2, _ax(1.0, da1, -1.0, da2))
    b1, db1 = _mul(ca, dca, Ics, dIcs)
    b2, db2 = _mul(sa, dsa, Iss, dIss)
    gt, dgt = _mul(fac, dfac, b1 - b2, _ax(1.0, db1, -1.0, db2))
    x1, dx1 = _mul(gr, dgr, cb, dcb)
    x2, dx2 = _mul(gt, dgt, sb, dsb)
    z1, dz1 = _mul(gr, dgr, sb, dsb)
    z2, dz2 = _mul(gt, dgt, cb, dcb)
    return x1 - x2, _ax(1.0, dx1, -1.0, dx2), z1 + z2, _ax(1.0, dz1, 1.0, dz2)


@jit
def film_force_jac(model, X, Y, Xd, Yd, Om, DL):
    """Film force of bearing model ``model`` and its partial derivatives.

    Returns
    -------
    gx, gy : float
        As :func:`~gearfmu.physics.bearing.kernels.film_force_nd`.
    dgx, dgy : 5-tuples
        ``(d/dX, d/dY, d/dXd, d/dYd, d/dOm)`` of gx and gy; zeros where the force is not
        differentiable (``Vs = 0`` or ``eps = 0``) or outside the film (``eps >= 1``).
    """
    vx = Xd + 0.5 * Om * Y
    vy = Yd - 0.5 * Om * X
    eps = fmath.hypot(X, Y)
    z5 = (0.0, 0.0, 0.0, 0.0, 0.0)
    if not (eps < 1.0) or eps == 0.0 or (vx == 0.0 and vy == 0.0):
        return 0.0, 0.0, z5, z5
    if model == FINITE:
        gx, dgx, gy, dgy = finite_force_grad(X, Y, vx, vy, DL)
    elif model == SHORT:
        gx, dgx, gy, dgy = short_force_grad(X, Y, vx, vy, DL)
    else:
        return math.nan, math.nan, z5, z5
    s = (X, Y, Xd, Yd, Om)
    return gx, gy, _chain(dgx, s), _chain(dgy, s)
