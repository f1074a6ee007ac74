r"""Numba kernels of the journal-bearing film force (dimensionless, scalar, allocation free).

Every kernel is compiled by ``gearfmu._jit.jit`` (numba, cached), uses scalar float64 ``math`` only, allocates
nothing and raises nothing, so that the model kernels can call it from their own numba code.
The plain-Python twin of each kernel is its ``.py_func`` (the numba helpers it calls, those of
``fmath`` and :func:`_squeeze_frame`, run compiled in it too); the tests compare the two.

Conventions (shared by all kernels)
-----------------------------------
Fixed frame ``(x, y)``, sleeve fixed, journal spin ``Om`` signed, counter-clockwise about
``+z`` positive. Inputs are dimensionless:

* ``X = x / Cr``, ``Y = y / Cr``: journal-centre position (eccentricity ratio
  ``eps = hypot(X, Y)``, attitude ``beta = atan2(Y, X)``);
* ``Xd = x' / Cr``, ``Yd = y' / Cr`` and ``Om``: journal-centre "velocity" and spin in one and
  the same, otherwise arbitrary, time unit (the film force is homogeneous of degree 1 in
  ``(Xd, Yd, Om)``, so ``g`` carries that time unit to the power -1);
* ``DL = D / L``: diameter over length.

Each kernel returns ``g = (gx, gy)`` scaled so that the **film force on the journal** in SI is

.. math:: \mathbf F = -\frac{2 \mu L R^3}{C_r^2}\, \mathbf g , \qquad R = D/2 ,

with ``Xd, Yd, Om`` in s^-1 (i.e. ``g`` in s^-1). ``g`` itself is the load the journal puts on
the film/sleeve (the paper's bearing force ``f_b`` of eq. 11, divided by ``2 mu L R^3/Cr^2``).

Both models work with the squeeze velocity in the frame turning at ``Om/2``
(docs/physics.md section 2; it is what the Reynolds equation gives, see ``short_force_nd``):

.. math:: \mathbf V = (\dot X + \tfrac{\Omega}{2} Y,\ \dot Y - \tfrac{\Omega}{2} X),
          \quad V_s = |\mathbf V|, \quad \eta_V = \operatorname{atan2}(V_y, V_x),
          \quad \alpha = \beta - \eta_V .

Preconditions: ``eps < 1``. For ``eps >= 1`` (contact) and for ``Vs == 0`` every kernel
returns ``(0.0, 0.0)``; callers must check ``eps`` themselves and report contact. Finite inputs
are the caller's responsibility too (a NaN position fails ``eps < 1`` and returns ``(0, 0)``,
a NaN velocity propagates).

References
----------
.. [1] D. Childs, H. Moes, H. van Leeuwen, "Journal bearing impedance descriptions for
   rotordynamic applications", ASME J. Lubrication Technology 99 (1977) 198-214.
.. [2] L. San Andres, "Short length open-ends squeeze film dampers / Static load performance
   of plain journal bearings", Modern Lubrication Theory, Notes 4-5, Texas A&M University
   (I-integral form of the short-bearing forces).
.. [3] S. Theodossiades, S. Natsiavas, "On geared rotordynamic systems with oil journal
   bearings", J. Sound Vib. 243(4) (2001) 721-745, section 2, eq. (11).
"""
from __future__ import annotations

import math

from gearfmu._jit import jit
from gearfmu.physics import fmath

#: Kernel id of the finite-length impedance model (Childs, Moes & van Leeuwen 1977).
FINITE = 0
#: Kernel id of the short-bearing (Ocvirk) pi-film model.
SHORT = 1

_HALF_PI = 0.5 * math.pi


@jit(inline="always")
def _squeeze_frame(X, Y, Xd, Yd, Om):
    """The squeeze frame both film laws start from (module docstring):
    ``(ok, eps, Vs, cos beta, sin beta, cos alpha, sin alpha)``; ``ok`` is False, and the
    rest meaningless, for ``eps >= 1`` (or NaN) and for ``Vs == 0`` (the kernels return 0).

    V = (Xd + Om/2 Y, Yd - Om/2 X); alpha = beta - eta_V via cos/sin, no atan2 round trip.
    At eps == 0, beta is undefined and taken as eta_V (alpha = 0): both laws are isotropic
    there, so the choice does not change the force. Inlined into each kernel by numba (the
    same operations in the same order as when it was written out in both)."""
    vx = Xd + 0.5 * Om * Y
    vy = Yd - 0.5 * Om * X
    Vs = fmath.hypot(vx, vy)
    eps = fmath.hypot(X, Y)
    if not (eps < 1.0) or Vs == 0.0:
        return False, eps, Vs, 1.0, 0.0, 1.0, 0.0
    cv = vx / Vs
    sv = vy / Vs
    if eps > 0.0:
        cb = X / eps
        sb = Y / eps
    else:
        cb = cv
        sb = sv
    ca = cb * cv + sb * sv
    sa = sb * cv - cb * sv
    return True, eps, Vs, cb, sb, ca, sa


@jit
def finite_force_nd(X, Y, Xd, Yd, Om, DL):
    r"""Finite-length impedance film force (Childs, Moes & van Leeuwen 1977), dimensionless.

    Implements docs/physics.md section 2 (which corrects the OCR'd paper, section 2):

    .. math::
        a = \varepsilon\cos\alpha,\ b = \varepsilon\sin\alpha,\ B = (1-\varepsilon^2)(D/L)^2,\\
        A = \frac{4(1+2.12B)\sqrt{1-b^2}}{3(1+3.60B)\,b},\\
        \gamma = \Big[1-\frac{a}{\sqrt{1-b^2}}\Big]
                 \big(\tan^{-1}A - \tfrac{\pi}{2}\operatorname{sgn} b + \sin^{-1} b\big)
                 + \alpha - \sin^{-1} b,\\
        \zeta = \varepsilon\cos\gamma,\ \eta = \varepsilon\sin\gamma,\ Q = (1-\zeta)(D/L)^2,\
        E = 1+2.12Q,\ G = \frac{3\eta(1+3.60Q)}{4(1-\zeta)},\\
        W = \big[0.15\sqrt{E^2+G^2}\,(1-\zeta)^{3/2}\big]^{-1},\qquad
        \phi = \eta_V + \alpha - \gamma = \beta - \gamma,

    and returns :math:`\mathbf g = V_s W (\cos\phi, \sin\phi)`.

    Numerically, :math:`\tan^{-1}A - \tfrac{\pi}{2}\operatorname{sgn} b = -\tan^{-1}(1/A)`
    exactly for every ``b != 0`` (``A`` has the sign of ``b`` because ``|b| <= eps < 1``), and
    ``1/A`` is finite and continuous through ``b = 0``, where it vanishes. Evaluating the
    right-hand side gives the ``b -> 0`` limit ``gamma = alpha`` without a special case, without
    ``sgn`` and without overflow for tiny ``b``.

    Parameters
    ----------
    X, Y : float
        Journal-centre position over the radial clearance, ``x/Cr``, ``y/Cr``.
    Xd, Yd : float
        Journal-centre velocity over the radial clearance, ``x'/Cr``, ``y'/Cr``.
    Om : float
        Journal spin (signed, counter-clockwise about +z positive), same time unit as ``Xd``.
    DL : float
        Diameter over length ``D/L`` (> 0).

    Returns
    -------
    gx, gy : float
        ``g`` such that the SI film force on the journal is ``F = -2 mu L R^3 / Cr^2 * g``.
        ``(0, 0)`` for ``Vs == 0`` and for ``eps >= 1`` (precondition violated: contact).

    References
    ----------
    Childs, Moes & van Leeuwen (1977), ASME J. Lubr. Technol. 99, 198-214; paper section 2,
    eq. (11); docs/physics.md section 2.
    """
    ok, eps, Vs, cb, sb, ca, sa = _squeeze_frame(X, Y, Xd, Yd, Om)
    if not ok:
        return 0.0, 0.0
    a = eps * ca
    b = eps * sa
    DL2 = DL * DL
    B = (1.0 - eps * eps) * DL2
    sq = math.sqrt(1.0 - b * b)
    asb = fmath.asin(b)
    # 1/A, finite through b = 0 (see docstring)
    Ainv = 3.0 * (1.0 + 3.60 * B) * b / (4.0 * (1.0 + 2.12 * B) * sq)
    # gamma - alpha; gamma itself enters only through cos/sin and through phi = beta - gamma
    dg = (1.0 - a / sq) * (asb - fmath.atan(Ainv)) - asb
    # cos/sin of gamma = alpha + dg and of phi = beta - gamma = eta_V - dg
    sd, cd = fmath.sincos(dg)
    cg = ca * cd - sa * sd
    sg = sa * cd + ca * sd
    zeta = eps * cg
    eta = eps * sg
    omz = 1.0 - zeta
    Q = omz * DL2
    E = 1.0 + 2.12 * Q
    G = 3.0 * eta * (1.0 + 3.60 * Q) / (4.0 * omz)
    W = 1.0 / (0.15 * fmath.hypot(E, G) * omz * math.sqrt(omz))
    # phi = beta - gamma: cos(phi) = cb*cg + sb*sg, sin(phi) = sb*cg - cb*sg
    cphi = cb * cg + sb * sg
    sphi = sb * cg - cb * sg
    m = Vs * W
    return m * cphi, m * sphi


@jit
def short_force_nd(X, Y, Xd, Yd, Om, DL):
    r"""Short-bearing (Ocvirk) pi-film force, general dynamic form, dimensionless.

    Short-bearing Reynolds equation with film :math:`h = C_r(1 - \varepsilon\cos\varphi)`
    (``varphi`` measured from the eccentricity direction ``beta``), sleeve fixed, journal spin
    ``Om``:

    .. math:: \frac{\partial}{\partial z}\Big(h^3\frac{\partial p}{\partial z}\Big)
              = 6\mu\Omega\frac{\partial h}{\partial\theta} + 12\mu\frac{\partial h}{\partial t}
              = -12\mu\,\mathbf V\cdot\mathbf n(\theta),

    with :math:`\mathbf V` the squeeze velocity of the module docstring: rotation and squeeze
    combine exactly into a pure squeeze at :math:`\mathbf V` in the frame turning at Om/2. With
    ``p = 0`` at ``z = +-L/2``, :math:`\int p\,dz = \mu L^3\,\mathbf V\cdot\mathbf n/h^3`.
    The pi-film keeps the half where this is positive, :math:`\mathbf V\cdot\mathbf n > 0`,
    i.e. :math:`\varphi + \alpha \in (-\pi/2, \pi/2)` (chosen from the squeeze-velocity
    direction as in the impedance formulation; the integrand vanishes at both ends, so the
    force is continuous in all inputs). The force on the journal is
    :math:`\mathbf F = -\int\!\!\int p\,\mathbf n\,R\,d\theta\,dz`:

    .. math:: F_r = -\frac{\mu R L^3 V_s}{C_r^3}\,(\cos\alpha\,I_{cc} - \sin\alpha\,I_{cs}),\quad
              F_t = -\frac{\mu R L^3 V_s}{C_r^3}\,(\cos\alpha\,I_{cs} - \sin\alpha\,I_{ss}),

    in the eccentricity frame (radial ``e_r`` along ``beta``, tangential ``e_t`` at
    ``beta + 90 deg``), with the integrals over :math:`\varphi\in(-\alpha-\pi/2,\,-\alpha+\pi/2)`

    .. math:: I_{cc}, I_{cs}, I_{ss} = \int \frac{(\cos^2\varphi,\ \cos\varphi\sin\varphi,\
              \sin^2\varphi)}{(1-\varepsilon\cos\varphi)^3}\,d\varphi

    (San Andres' I-integrals) in closed form: :math:`I_{cs}` has the antiderivative
    :math:`-\cos^2\varphi/(2(1-\varepsilon\cos\varphi)^2)`; the other two follow from the
    Sommerfeld substitution :math:`\tan(\Theta/2) = \sqrt{(1+\varepsilon)/(1-\varepsilon)}
    \tan(\varphi/2)`:

    .. math:: I_{cc} = \frac{\big[(\tfrac12+\varepsilon^2)\Theta + \tfrac12\sin\Theta\cos\Theta
              + 2\varepsilon\sin\Theta\big]}{(1-\varepsilon^2)^{5/2}},\qquad
              I_{ss} = \frac{\big[\tfrac12\Theta - \tfrac12\sin\Theta\cos\Theta\big]}
              {(1-\varepsilon^2)^{3/2}} .

    With the scaling of the module docstring, :math:`\mathbf g = 2 (L/D)^2 V_s
    \big[(\cos\alpha I_{cc} - \sin\alpha I_{cs})\,\mathbf e_r
    + (\cos\alpha I_{cs} - \sin\alpha I_{ss})\,\mathbf e_t\big]`.
    Checks: steady rotation gives Ocvirk's solution (``F_r = -mu Om R L^3 eps^2 /
    (Cr^2 (1-eps^2)^2)``, ``F_t = pi mu Om R L^3 eps / (4 Cr^2 (1-eps^2)^1.5)``); at
    ``eps = 0`` it gives ``g = pi (L/D)^2 V``, the ``eps -> 0`` limit of the finite model.

    Parameters
    ----------
    X, Y, Xd, Yd, Om, DL : float
        As :func:`finite_force_nd`.

    Returns
    -------
    gx, gy : float
        ``g`` such that the SI film force on the journal is ``F = -2 mu L R^3 / Cr^2 * g``.
        ``(0, 0)`` for ``Vs == 0`` and for ``eps >= 1``.

    References
    ----------
    F. W. Ocvirk, NACA TN 2808 (1952); L. San Andres, Modern Lubrication Theory, Notes 4-5
    (short-bearing I-integrals); docs/physics.md section 2 (short-bearing comparison).
    """
    ok, eps, Vs, cb, sb, ca, sa = _squeeze_frame(X, Y, Xd, Yd, Om)
    if not ok:
        return 0.0, 0.0
    # Integration limits varphi1,2 = -alpha -+ pi/2, alpha in (-pi, pi]: |varphi| <= 3 pi / 2.
    alpha = fmath.atan2(sa, ca)
    p1 = -alpha - _HALF_PI
    p2 = -alpha + _HALF_PI
    e2 = eps * eps
    om2 = 1.0 - e2
    k = math.sqrt((1.0 + eps) / (1.0 - eps))
    # Sommerfeld variable Theta = 2 atan2(k sin(varphi/2), cos(varphi/2)),
    # tan(Theta/2) = k tan(varphi/2): continuous for |varphi| < 2 pi, which holds here.
    sh1, ch1 = fmath.sincos(0.5 * p1)
    sh2, ch2 = fmath.sincos(0.5 * p2)
    t1 = 2.0 * fmath.atan2(k * sh1, ch1)
    t2 = 2.0 * fmath.atan2(k * sh2, ch2)
    # sin/cos of Theta from varphi directly (exact, better than trig of the atan2 result)
    s1, c1 = fmath.sincos(p1)
    s2, c2 = fmath.sincos(p2)
    h1 = 1.0 - eps * c1
    h2 = 1.0 - eps * c2
    sqom = math.sqrt(om2)
    cT1 = (c1 - eps) / h1
    sT1 = sqom * s1 / h1
    cT2 = (c2 - eps) / h2
    sT2 = sqom * s2 / h2
    Icc = ((0.5 + e2) * (t2 - t1) + 0.5 * (sT2 * cT2 - sT1 * cT1)
           + 2.0 * eps * (sT2 - sT1)) / (om2 * om2 * sqom)
    Iss = (0.5 * (t2 - t1) - 0.5 * (sT2 * cT2 - sT1 * cT1)) / (om2 * sqom)
    Ics = -0.5 * (c2 * c2 / (h2 * h2) - c1 * c1 / (h1 * h1))
    fac = 2.0 * Vs / (DL * DL)
    gr = fac * (ca * Icc - sa * Ics)
    gt = fac * (ca * Ics - sa * Iss)
    return gr * cb - gt * sb, gr * sb + gt * cb


@jit
def film_force_nd(model, X, Y, Xd, Yd, Om, DL):
    """Film force of bearing model ``model`` (:data:`FINITE` or :data:`SHORT`), dimensionless.

    Parameters
    ----------
    model : int
        :data:`FINITE` (0) or :data:`SHORT` (1).
    X, Y, Xd, Yd, Om, DL : float
        As :func:`finite_force_nd`.

    Returns
    -------
    gx, gy : float
        As :func:`finite_force_nd`. An unknown ``model`` id returns ``(nan, nan)`` (a loud
        sentinel: kernels cannot raise, and a silent zero force would go unnoticed).
    """
    if model == FINITE:
        return finite_force_nd(X, Y, Xd, Yd, Om, DL)
    elif model == SHORT:
        return short_force_nd(X, Y, Xd, Yd, Om, DL)
    return math.nan, math.nan


# ---- static equilibrium (the numba twin of JournalBearing.static_equilibrium) -------------
EQ_OK = 0           #: balanced to the required residual
EQ_NO_SPIN = 1      #: nonzero load and spin == 0: no steady film force
EQ_OVERLOAD = 2     #: the film cannot carry the load below eps_max (X holds |g(eps_max)|)
EQ_UNBALANCED = 3   #: the force balance was not reached to rtol


@jit
def _g_mag(model, eps, Om, DL):
    gx, gy = film_force_nd(model, eps, 0.0, 0.0, 0.0, Om, DL)
    return fmath.hypot(gx, gy)


@jit
def _eq_residual(model, X, Y, Om, DL, tx, ty, target):
    gx, gy = film_force_nd(model, X, Y, 0.0, 0.0, Om, DL)
    return fmath.hypot((gx - tx) / target, (gy - ty) / target)


@jit
def static_equilibrium_nd(model, DL, Om, tx, ty, eps_max, rtol, h_fd):
    """Journal position (X, Y) [Cr] where the steady film force g balances the load
    (tx, ty) (dimensionless: load / force_scale), spin Om [rad/s].

    The bearing is isotropic: |g| at rest depends on eps only and grows with it, and so
    does the angle between g and the eccentricity vector. (1) eps from |g(eps, 0)| = |t| by
    bisection on [0, eps_max] to the last bit; (2) the attitude by rotating g(eps, 0) onto
    t; (3) a Newton polish (central-difference Jacobian, step `h_fd`) while it lowers the
    residual, if the residual is above 1e-13; (4) the check |g - t| / |t| < rtol.

    Returns
    -------
    (status, X, Y, residual)
        status: EQ_OK, EQ_NO_SPIN, EQ_OVERLOAD (then X = |g(eps_max)|) or EQ_UNBALANCED.
    """
    target = fmath.hypot(tx, ty)
    if target == 0.0:
        return EQ_OK, 0.0, 0.0, 0.0
    if Om == 0.0:
        return EQ_NO_SPIN, 0.0, 0.0, math.inf
    gmax = _g_mag(model, eps_max, Om, DL)
    if not gmax > target:
        return EQ_OVERLOAD, gmax, 0.0, math.inf
    lo = 0.0
    hi = eps_max
    for _ in range(2000):
        mid = 0.5 * (lo + hi)
        if not (lo < mid < hi):
            break
        if _g_mag(model, mid, Om, DL) < target:
            lo = mid
        else:
            hi = mid
    eps = lo if abs(_g_mag(model, lo, Om, DL) - target) <= abs(_g_mag(model, hi, Om, DL) - target) else hi
    gx, gy = film_force_nd(model, eps, 0.0, 0.0, 0.0, Om, DL)
    beta = fmath.atan2(ty, tx) - fmath.atan2(gy, gx)
    sbeta, cbeta = fmath.sincos(beta)
    X = eps * cbeta
    Y = eps * sbeta
    r = _eq_residual(model, X, Y, Om, DL, tx, ty, target)
    if r > 1e-13:
        for _ in range(20):
            gx, gy = film_force_nd(model, X, Y, 0.0, 0.0, Om, DL)
            fx = gx - tx
            fy = gy - ty
            a1, c1 = film_force_nd(model, X + h_fd, Y, 0.0, 0.0, Om, DL)
            a2, c2 = film_force_nd(model, X - h_fd, Y, 0.0, 0.0, Om, DL)
            b1, d1 = film_force_nd(model, X, Y + h_fd, 0.0, 0.0, Om, DL)
            b2, d2 = film_force_nd(model, X, Y - h_fd, 0.0, 0.0, Om, DL)
            j00 = (a1 - a2) / (2.0 * h_fd)
            j10 = (c1 - c2) / (2.0 * h_fd)
            j01 = (b1 - b2) / (2.0 * h_fd)
            j11 = (d1 - d2) / (2.0 * h_fd)
            det = j00 * j11 - j01 * j10
            if det == 0.0 or not math.isfinite(det):
                break
            Xn = X - (j11 * fx - j01 * fy) / det
            Yn = Y - (-j10 * fx + j00 * fy) / det
            if not fmath.hypot(Xn, Yn) < 1.0:
                break
            rn = _eq_residual(model, Xn, Yn, Om, DL, tx, ty, target)
            if not rn < r:
                break
            X = Xn
            Y = Yn
            r = rn
            if r <= 1e-15:
                break
    if not r < rtol:
        return EQ_UNBALANCED, X, Y, r
    return EQ_OK, X, Y, r
