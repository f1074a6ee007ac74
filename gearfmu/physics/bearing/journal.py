r"""Plain oil journal bearing in SI units: film force, static equilibrium, eight coefficients.

:class:`JournalBearing` is the SI front end of the dimensionless numba kernels in
:mod:`gearfmu.physics.bearing.kernels`; model code that integrates in numba passes
``bearing.kernel_id``, ``bearing.DL`` and scales with ``bearing.force_scale`` (and
``bearing.clearance``) itself.

Sign conventions
----------------
* Fixed frame ``(x, y)``; the sleeve is fixed, the journal centre is at ``(x, y)`` [m] and
  moves with ``(vx, vy)`` [m/s]; ``spin`` [rad/s] is the journal's angular velocity, signed,
  counter-clockwise about ``+z`` positive (gears counter-rotate: give each bearing its own sign).
* ``force`` is the film force **acting on the journal** (restoring: it pushes the journal back
  towards the sleeve centre). The paper's bearing force ``f_b`` of eqs. (1)-(6), (11) is the
  force the journal puts on the film, ``f_b = -force``.
* ``load`` is the external load on the journal (weight, tooth force, ...), e.g. gravity along
  ``-y`` is ``load = (0, -m g)``; at equilibrium ``force + load = 0``.
* Linearisation, eq. (20): ``F(x0 + d, d') ~ F0 - K d - C d'``, i.e.
  ``K = -dF/d(x, y)``, ``C = -dF/d(vx, vy)`` at zero velocity (so ``f_b ~ f_b0 + K d + C d'``).

References
----------
.. [1] D. Childs, H. Moes, H. van Leeuwen, "Journal bearing impedance descriptions for
   rotordynamic applications", ASME J. Lubrication Technology 99 (1977) 198-214.
.. [2] L. San Andres, Modern Lubrication Theory, Notes 4-5 (short-bearing I-integrals,
   static load performance of plain journal bearings), Texas A&M University.
.. [3] S. Theodossiades, S. Natsiavas, "On geared rotordynamic systems with oil journal
   bearings", J. Sound Vib. 243(4) (2001) 721-745, section 2 (eq. 11) and eq. (20).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from gearfmu.errors import BearingContactError, GearfmuError, ParameterError
from gearfmu.physics.bearing import kernels

__all__ = ["JournalBearing", "EquilibriumError", "MODELS"]

#: Model names accepted by :class:`JournalBearing` and their kernel ids.
MODELS = {"finite": kernels.FINITE, "short": kernels.SHORT}

#: Largest eccentricity ratio :meth:`JournalBearing.static_equilibrium` brackets to.
EPS_MAX = 1.0 - 1e-6
#: Relative force-balance residual :meth:`JournalBearing.static_equilibrium` guarantees.
EQUILIBRIUM_RTOL = 1e-9
#: Central-difference steps of :meth:`JournalBearing.coefficients`: position step
#: ``COEF_STEP * Cr``, velocity step ``COEF_STEP * Cr * |spin| / 2``.
COEF_STEP = 1e-6


class EquilibriumError(GearfmuError, RuntimeError):
    """The static-equilibrium solver did not reach the required force balance.

    Attributes
    ----------
    residual : float
        Relative force-balance residual ``|F + load| / |load|`` reached.
    """

    def __init__(self, message: str, residual: float):
        self.residual = float(residual)
        super().__init__(f"{message} (relative residual {self.residual:.3g})")


def _positive(name, value, unit):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite number > 0", unit) from None
    if not (math.isfinite(v) and v > 0.0):
        raise ParameterError(name, value, "finite and > 0", unit)
    return v


def _finite(name, value, unit):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite number", unit) from None
    if not math.isfinite(v):
        raise ParameterError(name, value, "finite", unit)
    return v


def _vector2(name, value, unit):
    try:
        vx, vy = value
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a pair (x, y) of finite numbers", unit) from None
    return _finite(name, vx, unit), _finite(name, vy, unit)


def _load_and_spin(load, spin):
    """The checked load ``(Wx, Wy)`` [N], its magnitude and spin [rad/s] of a static
    equilibrium; a nonzero load needs a spinning journal."""
    Wx, Wy = _vector2("load", load, "N")
    spin = _finite("spin", spin, "rad/s")
    Wmag = math.hypot(Wx, Wy)
    if Wmag != 0.0 and spin == 0.0:
        raise ParameterError("spin", spin, "!= 0 for a nonzero load (a bearing that does not "
                             "spin carries no steady load)", "rad/s")
    return Wx, Wy, Wmag, spin


class JournalBearing:
    r"""Plain cylindrical oil journal bearing (sleeve fixed, journal spinning).

    Parameters
    ----------
    length : float
        Bearing length ``L`` [m], finite and > 0.
    diameter : float
        Journal diameter ``D = 2R`` [m], finite and > 0.
    clearance : float
        Radial clearance ``Cr`` [m], finite, > 0 and < ``diameter / 2``.
    viscosity : float
        Dynamic oil viscosity ``mu`` [Pa s], finite and > 0.
    model : {"finite", "short"}
        ``"finite"``: finite-length impedance method (Childs, Moes & van Leeuwen 1977), the
        paper's eq. (11) with the corrections of docs/physics.md section 2;
        ``"short"``: short-bearing (Ocvirk) pi-film theory, general dynamic form.

    Raises
    ------
    ParameterError
        If a parameter is outside its valid range (the error names it and the range).

    Notes
    -----
    Both models give the film force on the journal as

    .. math:: \mathbf F = -\frac{2\mu L R^3}{C_r^2}\;
              \mathbf g\Big(\frac{x}{C_r}, \frac{y}{C_r}, \frac{v_x}{C_r}, \frac{v_y}{C_r},
              \dot\varphi, \frac{D}{L}\Big),

    ``g`` from :func:`gearfmu.physics.bearing.kernels.film_force_nd` (``force_scale`` is the prefactor).
    Sign conventions: see the module docstring of :mod:`gearfmu.physics.bearing.journal`.

    References
    ----------
    Childs, Moes & van Leeuwen (1977), ASME J. Lubr. Technol. 99, 198-214; San Andres, Modern
    Lubrication Theory, Notes 4-5; Theodossiades & Natsiavas (2001), section 2, eqs. (11), (20).

    Examples
    --------
    The paper's bearing (0.675 in long, 1.4 in diameter, 3 mil clearance, 1 microreyn):

    >>> b = JournalBearing(17.145e-3, 35.56e-3, 76.2e-6, 68.95e-4)
    >>> x, y = b.static_equilibrium((0.0, -100.0), spin=300.0)
    >>> Fx, Fy = b.force(x, y, 0.0, 0.0, 300.0)
    >>> round(Fx, 6) + 0.0, round(Fy, 6)
    (0.0, 100.0)
    >>> x > 0 > y          # below the centre, displaced in the direction of rotation
    True
    """

    def __init__(self, length, diameter, clearance, viscosity, model="finite"):
        self._L = _positive("length", length, "m")
        self._D = _positive("diameter", diameter, "m")
        c = _positive("clearance", clearance, "m")
        if not c < 0.5 * self._D:
            raise ParameterError("clearance", clearance,
                                 f"0 < clearance < diameter/2 = {0.5 * self._D:.6g} m", "m")
        self._Cr = c
        self._mu = _positive("viscosity", viscosity, "Pa s")
        if model not in MODELS:
            raise ParameterError("model", model, "one of " + ", ".join(map(repr, MODELS)))
        self._model = model
        self._kid = MODELS[model]
        self._DL = self._D / self._L
        R = 0.5 * self._D
        self._fs = 2.0 * self._mu * self._L * (R * R * R) / (self._Cr * self._Cr)

    # ------------------------------------------------------------------ properties
    @property
    def length(self) -> float:
        """Bearing length ``L`` [m]."""
        return self._L

    @property
    def diameter(self) -> float:
        """Journal diameter ``D`` [m]."""
        return self._D

    @property
    def radius(self) -> float:
        """Journal radius ``R = D/2`` [m]."""
        return 0.5 * self._D

    @property
    def clearance(self) -> float:
        """Radial clearance ``Cr`` [m]."""
        return self._Cr

    @property
    def viscosity(self) -> float:
        """Dynamic viscosity ``mu`` [Pa s]."""
        return self._mu

    @property
    def model(self) -> str:
        """Film model name, ``"finite"`` or ``"short"``."""
        return self._model

    @property
    def kernel_id(self) -> int:
        """Model id for :func:`gearfmu.physics.bearing.kernels.film_force_nd` (FINITE or SHORT)."""
        return self._kid

    @property
    def DL(self) -> float:
        """Diameter over length ``D/L`` [-], the kernels' ``DL`` argument."""
        return self._DL

    @property
    def force_scale(self) -> float:
        """``2 mu L R^3 / Cr^2`` [N s]: SI film force on the journal is ``-force_scale * g``."""
        return self._fs

    def __repr__(self):
        return (f"JournalBearing(length={self._L!r}, diameter={self._D!r}, "
                f"clearance={self._Cr!r}, viscosity={self._mu!r}, model={self._model!r})")

    # ------------------------------------------------------------------ helpers
    def _g(self, X, Y, Xd, Yd, Om):
        return kernels.film_force_nd(self._kid, X, Y, Xd, Yd, Om, self._DL)

    def eccentricity(self, x, y) -> float:
        """Eccentricity ratio ``eps = sqrt(x^2 + y^2) / Cr`` [-] (paper section 2).

        Parameters
        ----------
        x, y : float
            Journal-centre displacement [m].
        """
        return math.hypot(x, y) / self._Cr

    # ------------------------------------------------------------------ force
    def force(self, x, y, vx, vy, spin):
        """Film force on the journal [N] (paper eq. 11 with ``F = -f_b``).

        Parameters
        ----------
        x, y : float
            Journal-centre displacement from the sleeve centre [m].
        vx, vy : float
            Journal-centre velocity [m/s].
        spin : float
            Journal angular velocity [rad/s], counter-clockwise about +z positive.

        Returns
        -------
        Fx, Fy : float
            Film force acting on the journal [N].

        Raises
        ------
        BearingContactError
            If ``eps >= 1`` (the journal touches the sleeve); carries the state.
        ParameterError
            If an input is not finite.
        """
        x = _finite("x", x, "m")
        y = _finite("y", y, "m")
        vx = _finite("vx", vx, "m/s")
        vy = _finite("vy", vy, "m/s")
        spin = _finite("spin", spin, "rad/s")
        c = self._Cr
        eps = math.hypot(x, y) / c
        if eps >= 1.0:
            raise BearingContactError(
                eps, dict(x=x, y=y, vx=vx, vy=vy, spin=spin), where="JournalBearing.force")
        gx, gy = self._g(x / c, y / c, vx / c, vy / c, spin)
        return -self._fs * gx, -self._fs * gy

    # ------------------------------------------------------------------ equilibrium
    def static_equilibrium(self, load, spin):
        r"""Journal-centre position where the steady film force balances ``load``.

        Solves ``force(x, y, 0, 0, spin) + load = 0``. Because the bearing is isotropic, the
        steady force magnitude depends on ``eps`` only (and is monotonic in it) and its
        direction relative to the eccentricity vector too. So: (1) ``eps`` from the load
        magnitude by bisection on ``[0, EPS_MAX]`` to the last bit; (2) the attitude by
        rotating the force computed at ``(eps, 0)`` onto ``-load``; (3) Newton steps to polish
        while they lower the residual; (4) a check that ``|F + load| / |load| <
        EQUILIBRIUM_RTOL`` (1e-9). The solver is the numba kernel
        :func:`gearfmu.physics.bearing.kernels.static_equilibrium_nd`, which the native FMUs run too
        (so both backends and the direct model start from the same state, bit for bit);
        :meth:`_static_equilibrium_scipy` is the scipy solution it is tested against. This works for any load direction,
        both spin signs and eccentricities up to ``EPS_MAX``, where a root finder from a fixed
        guess fails (docs/physics.md section 2.7).

        Parameters
        ----------
        load : (float, float)
            External load ``(Wx, Wy)`` on the journal [N], e.g. ``(0, -m g)`` for gravity.
        spin : float
            Journal angular velocity [rad/s], signed.

        Returns
        -------
        x, y : float
            Equilibrium journal-centre position [m]; ``(0, 0)`` for zero load.

        Raises
        ------
        ParameterError
            ``spin == 0`` with nonzero load (no steady film force without rotation), or a load
            the film cannot carry below ``EPS_MAX``, or non-finite inputs.
        EquilibriumError
            If the force balance is not met to ``EQUILIBRIUM_RTOL``.
        """
        Wx, Wy, Wmag, spin = _load_and_spin(load, spin)
        if Wmag == 0.0:
            return 0.0, 0.0
        st, X, Y, res = kernels.static_equilibrium_nd(self._kid, self._DL, spin, Wx / self._fs,
                                                      Wy / self._fs, EPS_MAX, EQUILIBRIUM_RTOL,
                                                      COEF_STEP)
        if st == kernels.EQ_OVERLOAD:
            raise ParameterError(
                "load", tuple(load),
                f"|load| < {X * self._fs:.6g} N at spin = {spin:.6g} rad/s "
                f"(eccentricity ratio < {EPS_MAX})", "N")
        if st != kernels.EQ_OK:
            raise EquilibriumError(
                f"JournalBearing.static_equilibrium(load={tuple(load)!r}, spin={spin!r}) did "
                f"not balance the load", res)
        return float(X) * self._Cr, float(Y) * self._Cr

    def _static_equilibrium_scipy(self, load, spin):
        """The scipy solution of :meth:`static_equilibrium` (brentq on eps, then
        ``scipy.optimize.root``), the reference its numba kernel is tested against."""
        Wx, Wy, Wmag, spin = _load_and_spin(load, spin)
        if Wmag == 0.0:
            return 0.0, 0.0
        # dimensionless: the kernel g must equal load / force_scale
        tx, ty = Wx / self._fs, Wy / self._fs
        target = Wmag / self._fs

        def mag(eps):
            gx, gy = self._g(eps, 0.0, 0.0, 0.0, spin)
            return math.hypot(gx, gy)

        gmax = mag(EPS_MAX)
        if not gmax > target:
            raise ParameterError(
                "load", tuple(load),
                f"|load| < {gmax * self._fs:.6g} N at spin = {spin:.6g} rad/s "
                f"(eccentricity ratio < {EPS_MAX})", "N")
        eps = optimize.brentq(lambda e: mag(e) - target, 0.0, EPS_MAX,
                              xtol=1e-15, rtol=4.0 * np.finfo(float).eps, maxiter=200)
        gx, gy = self._g(eps, 0.0, 0.0, 0.0, spin)
        beta = math.atan2(ty, tx) - math.atan2(gy, gx)
        X0, Y0 = eps * math.cos(beta), eps * math.sin(beta)

        def resid(p):
            gx, gy = self._g(p[0], p[1], 0.0, 0.0, spin)
            return np.array([(gx - tx) / target, (gy - ty) / target])

        def jac(p):
            return self._jacobian_nd(p[0], p[1], 0.0, 0.0, spin)[0] / target

        best = np.array([X0, Y0])
        rbest = np.linalg.norm(resid(best))
        if rbest > 1e-13:
            sol = optimize.root(resid, best, jac=jac, method="hybr", options={"xtol": 1e-15})
            if math.hypot(*sol.x) < 1.0:
                r = np.linalg.norm(resid(sol.x))
                if r < rbest:
                    best, rbest = sol.x, r
        if not rbest < EQUILIBRIUM_RTOL:
            raise EquilibriumError(
                f"JournalBearing.static_equilibrium(load={tuple(load)!r}, spin={spin!r}) did "
                f"not balance the load", rbest)
        return float(best[0]) * self._Cr, float(best[1]) * self._Cr

    def sommerfeld(self, load, spin) -> float:
        r"""Sommerfeld number ``S = mu N L D (R/Cr)^2 / W`` [-], ``N = |spin| / (2 pi)`` rev/s.

        The short-bearing (Ocvirk) steady solution reads ``S (L/D)^2 = (1-eps^2)^2 /
        (pi eps sqrt(pi^2 (1-eps^2) + 16 eps^2))`` (docs/physics.md section 2, paper Fig. 8a).

        Parameters
        ----------
        load : float or (float, float)
            Load magnitude ``W`` [N], or a load vector (its norm is used).
        spin : float
            Journal angular velocity [rad/s] (its magnitude is used).
        """
        if np.ndim(load) == 0:
            W = abs(_finite("load", load, "N"))
        else:
            W = math.hypot(*_vector2("load", load, "N"))
        if W == 0.0:
            raise ParameterError("load", load, "nonzero", "N")
        N = abs(_finite("spin", spin, "rad/s")) / (2.0 * math.pi)
        R = 0.5 * self._D
        return self._mu * N * self._L * self._D * (R / self._Cr) ** 2 / W

    # ------------------------------------------------------------------ coefficients
    def _jacobian_nd(self, X, Y, Xd, Yd, Om):
        """Central-difference Jacobians ``dg/d(X, Y)`` and ``dg/d(Xd, Yd)`` (2x2 each).

        Position step ``COEF_STEP`` (of Cr), velocity step ``COEF_STEP * |Om| / 2`` (of the
        squeeze speed scale ``Cr |spin| / 2``; ``COEF_STEP`` if ``Om == 0``).
        """
        hx = COEF_STEP
        hv = COEF_STEP * (0.5 * abs(Om) if Om != 0.0 else 1.0)
        Jx = np.empty((2, 2))
        Jv = np.empty((2, 2))
        # v: where the perturbed pair starts in the arguments (X, Y, Xd, Yd)
        for J, h, v in ((Jx, hx, 0), (Jv, hv, 2)):
            for j, (dX, dY) in enumerate(((h, 0.0), (0.0, h))):
                ap = [X, Y, Xd, Yd]
                am = list(ap)
                ap[v] += dX
                ap[v + 1] += dY
                am[v] -= dX
                am[v + 1] -= dY
                gp = self._g(*ap, Om)
                gm = self._g(*am, Om)
                J[0, j] = (gp[0] - gm[0]) / (2.0 * h)
                J[1, j] = (gp[1] - gm[1]) / (2.0 * h)
        return Jx, Jv

    def coefficients(self, x, y, spin):
        r"""Linearised stiffness and damping coefficients at ``(x, y)``, zero velocity, eq. (20).

        ``F(x + dx, y + dy, dx', dy') ~ F0 - K (dx, dy) - C (dx', dy')``:
        ``K = -dF/d(x, y)`` [N/m], ``C = -dF/d(vx, vy)`` [N s/m], ``K[i, j] = -dF_i/dx_j``.
        By central differences of the same force function, position step ``1e-6 Cr`` and
        velocity step ``1e-6 Cr |spin| / 2`` (``COEF_STEP``). The truncation error is
        ``O(step^2)`` relative to the length scale of the force, ``min(eps, 1 - eps) Cr``:
        measured below 1e-9 of the matrix norm for ``0.1 <= eps <= 0.9`` and about 3e-8 at
        0.98. Near the centre the steady force is not smooth on the step scale (its direct
        stiffness goes like ``eps |eps|``), and the error there is ``O(COEF_STEP)``
        (1.3e-6 of ``|K|`` at ``eps = 0``; ``C`` is exact there).

        Parameters
        ----------
        x, y : float
            Journal-centre position [m], usually :meth:`static_equilibrium`.
        spin : float
            Journal angular velocity [rad/s], nonzero.

        Returns
        -------
        K, C : numpy.ndarray, shape (2, 2)
            Stiffness [N/m] and damping [N s/m] matrices.

        Raises
        ------
        ParameterError
            ``spin == 0``: the pi-film force is homogeneous of degree 1 in the squeeze velocity
            and not differentiable at zero velocity, so ``C`` does not exist there.
        BearingContactError
            If ``eps + 1e-6 >= 1``.
        """
        x = _finite("x", x, "m")
        y = _finite("y", y, "m")
        spin = _finite("spin", spin, "rad/s")
        if spin == 0.0:
            raise ParameterError("spin", spin, "!= 0 (the film is not differentiable at zero "
                                 "squeeze velocity, damping undefined)", "rad/s")
        c = self._Cr
        eps = math.hypot(x, y) / c
        if eps + COEF_STEP >= 1.0:
            raise BearingContactError(eps, dict(x=x, y=y, vx=0.0, vy=0.0, spin=spin),
                                      where="JournalBearing.coefficients")
        Jx, Jv = self._jacobian_nd(x / c, y / c, 0.0, 0.0, spin)
        # F = -fs g, X = x / Cr: K = -dF/dx = fs/Cr dg/dX, C = fs/Cr dg/dXd
        s = self._fs / c
        return s * Jx, s * Jv
