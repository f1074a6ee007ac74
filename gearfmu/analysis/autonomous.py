r"""Periodic orbits of autonomous models: free-period shooting, continuation from a Hopf
point, and the Hopf point's criticality (docs/analysis.md).

Without forcing (no transmission error, constant mesh stiffness, no unbalance: the paper's
Fig. 6(b)) eq. (18) is autonomous, ``y' = f(y; lam)``. Its constant solutions lose stability
at a Hopf point, and the periodic orbits born there have a period ``T`` that is an unknown.

Free-period shooting
--------------------
Unknowns ``(y_0, T)``; equations

.. math:: G(y_0, T) = \varphi_T(y_0) - y_0 = 0, \qquad
          g(y_0) = (y_0 - y_{ref}) \cdot f(y_{ref}) = 0

(the Poincare-plane phase condition: the orbit is taken where it crosses the plane through
``y_ref`` normal to the flow there). Newton's matrix is

.. math:: \begin{pmatrix} M - I & f(\varphi_T(y_0)) \\ f(y_{ref})^T & 0 \end{pmatrix}

with the monodromy ``M`` from the variational equations
(:meth:`gearfmu.analysis.shooting.FlowMap.variational`) and ``dG/dT = f(phi_T(y_0))``.
``M`` of an autonomous orbit has the trivial multiplier 1 (eigenvector ``f(y_0)``): the
eigenvalue of ``M`` near 1 whose eigenvector is most nearly parallel to ``f(y_0)`` is
reported apart (its distance from 1 measures the accuracy), the others are the nontrivial
multipliers (:func:`split_multipliers`).

Continuation
------------
Unknowns ``z = (y_0, T / s_T, lam / s_lam)``: the ``n + 1`` equations ``G = 0, g = 0`` (the
phase plane through the previous point) and the pseudo-arclength condition
``d . (z - z_pred) = 0`` along the secant ``d`` of the last two points (Keller 1977);
``dG/dlam`` by the parameter sensitivity of the variational equations.

Hopf point and first Lyapunov coefficient
-----------------------------------------
The equilibrium ``y_eq(lam)`` (Newton on ``f = 0``) loses stability where a complex pair
``alpha +- i omega`` of ``A = f_y`` crosses the imaginary axis (``alpha = 0``, located by
Brent's method). With ``A q = i omega q``, ``A^T p = -i omega p``, ``<q, q> = <p, q> = 1``
(``<a, b> = conj(a) . b``) and ``B, C`` the second and third derivatives of ``f`` at
``y_eq``, Kuznetsov's formula (2004, eq. 3.20)

.. math:: l_1 = \frac{1}{2\omega} \operatorname{Re}\big[\langle p, C(q,q,\bar q)\rangle
          - 2 \langle p, B(q, A^{-1} B(q, \bar q))\rangle
          + \langle p, B(\bar q, (2 i \omega I - A)^{-1} B(q, q))\rangle\big]

decides: ``l1 < 0`` supercritical (stable orbits where the equilibrium is unstable),
``l1 > 0`` subcritical. ``B`` and ``C`` are central differences of the analytic Jacobian
(:func:`gearfmu.physics.jacobian.jac`). On the normal-form coordinate
``w = <p, y - y_eq>``, the orbits near the Hopf point have
``|w|^2 = -alpha'(lam_H) (lam - lam_H) / (omega l1)`` (Kuznetsov 2004, sec. 3.5), which
:func:`hopf_branch` compares with the branch.

References
----------
Yu. A. Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed., Springer (2004),
sec. 3.5 (eq. 3.20), sec. 10.3; R. Seydel, *Practical Bifurcation and Stability Analysis*,
3rd ed., Springer (2010), sec. 7.3 (free-period shooting, phase conditions); H. B. Keller
(1977), pseudo-arclength continuation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from gearfmu.errors import GearfmuError, ParameterError
from gearfmu.physics.jacobian import jac
from gearfmu.physics.rhs import rhs
from gearfmu.analysis.shooting import FloquetStability, FlowMap, ShootingError, ShootingOptions, sort_multipliers

__all__ = ["AutonomousFamily", "AutonomousOrbit", "HopfPoint", "HopfBranch", "BranchOptions",
           "vector_field", "jacobian", "equilibrium", "hopf_point", "first_lyapunov",
           "shoot_autonomous", "continue_autonomous", "hopf_branch", "split_multipliers",
           "check_autonomous"]

SUPERCRITICAL = "supercritical"
SUBCRITICAL = "subcritical"


class AutonomousFamily:
    """A one-parameter family ``y' = f(y; lam)`` of a kernel model (:mod:`gearfmu.physics.rhs`).

    Parameters
    ----------
    model_id : int
        Model id.
    kernel : callable
        ``lam -> p``, the kernel parameter array at ``lam``.
    n : int
        State dimension.
    state_guess : callable, optional
        ``lam -> y``, a starting guess for the equilibrium (default zeros).
    parameter : str
        Name of ``lam`` (for messages).

    :class:`gearfmu.analysis.family.ParameterFamily` has the same interface
    (``model_id``, ``n``, ``kernel``, ``static_state``) and can be passed wherever this is.
    """

    def __init__(self, model_id: int, kernel, n: int, *, state_guess=None, parameter="lam"):
        self.model_id = int(model_id)
        self._kernel = kernel
        self.n = int(n)
        self._guess = state_guess
        self.parameter = parameter

    def kernel(self, lam: float) -> np.ndarray:
        return np.array(self._kernel(float(lam)), dtype=float)

    def static_state(self, lam: float) -> np.ndarray:
        if self._guess is None:
            return np.zeros(self.n)
        return np.array(self._guess(float(lam)), dtype=float)


def vector_field(family, lam: float, y, p=None) -> np.ndarray:
    """f(y; lam) (evaluated at t = 0)."""
    p = family.kernel(lam) if p is None else p
    out = np.empty(family.n)
    st = rhs(family.model_id, 0.0, np.asarray(y, dtype=float), p, out)
    if st != 0:
        raise ShootingError(f"vector field: the state left the model's domain (status {st})")
    return out


def jacobian(family, lam: float, y, p=None) -> np.ndarray:
    """A = df/dy (the analytic model Jacobian)."""
    p = family.kernel(lam) if p is None else p
    J = np.zeros((family.n, family.n))
    st = jac(family.model_id, 0.0, np.asarray(y, dtype=float), p, J)
    if st != 0:
        raise ShootingError(f"Jacobian: the state left the model's domain (status {st})")
    return J


def check_autonomous(family, lam: float, y, times=(0.37, 1.91, 13.3)) -> None:
    """Raise :class:`~gearfmu.errors.ParameterError` if ``f`` depends on t at ``y``."""
    p = family.kernel(lam)
    f0 = vector_field(family, lam, y, p)
    out = np.empty(family.n)
    for t in times:
        rhs(family.model_id, float(t), np.asarray(y, dtype=float), p, out)
        dev = float(np.max(np.abs(out - f0)))
        if dev > 1e-12 * (1.0 + np.max(np.abs(f0))):
            raise ParameterError("family", f"f(t, y) changing by {dev:.3g} between t = 0 and "
                                 f"t = {t:g}", "an autonomous model (no time-periodic "
                                 "forcing: e.g. e_cos = k_cos = () and no unbalance)")


def equilibrium(family, lam: float, y_guess=None, *, tol: float = 1e-12, max_iter: int = 30):
    """Equilibrium ``f(y_eq; lam) = 0`` by Newton from ``y_guess`` (default the family's
    static state); returns ``(y_eq, A)`` with ``A = f_y(y_eq)``."""
    p = family.kernel(lam)
    y = family.static_state(lam) if y_guess is None else np.array(y_guess, dtype=float)
    for _ in range(max_iter):
        f = vector_field(family, lam, y, p)
        A = jacobian(family, lam, y, p)
        dy = np.linalg.solve(A, -f)
        y = y + dy
        if np.max(np.abs(dy)) < tol * (1.0 + np.max(np.abs(y))):
            return y, jacobian(family, lam, y, p)
    raise ShootingError(f"equilibrium: Newton did not converge at {lam!r} "
                        f"(last |f| = {np.max(np.abs(f)):.2e})")


@dataclass
class HopfPoint:
    """A Hopf point of the equilibria.

    Attributes
    ----------
    lam : float
        Parameter value.
    y_eq : ndarray
        Equilibrium there.
    omega : float
        Imaginary part of the critical pair (angular frequency of the emerging orbits).
    q, p : complex ndarrays
        Right and left critical eigenvectors, ``A q = i omega q``, ``A^T p = -i omega p``,
        ``<q, q> = <p, q> = 1``.
    dalpha : float
        Transversality ``d Re lambda / d lam`` at the Hopf point.
    l1 : float or None
        First Lyapunov coefficient (Kuznetsov's normalisation, module notes).
    eigenvalues : complex ndarray
        All eigenvalues of A there.
    """

    lam: float
    y_eq: np.ndarray
    omega: float
    q: np.ndarray
    p: np.ndarray
    dalpha: float
    A: np.ndarray
    eigenvalues: np.ndarray
    l1: float | None = None

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega

    def predicted_w2(self, lam):
        """``|w|^2 = -alpha' (lam - lam_H) / (omega l1)`` of the normal form (module notes)."""
        return -self.dalpha * (np.asarray(lam) - self.lam) / (self.omega * self.l1)


def _growth(family, lam, guess):
    try:
        y, A = equilibrium(family, lam, guess)
    except (ShootingError, np.linalg.LinAlgError) as e:
        raise ShootingError(f"hopf_point: no equilibrium at {getattr(family, 'parameter', 'lam')}"
                            f" = {lam:.6g} ({e}); narrow the bracket") from e
    return float(np.max(np.linalg.eigvals(A).real)), y


def _critical(A):
    ev = np.linalg.eigvals(A)
    cand = ev[ev.imag > 1e-9 * np.maximum(np.abs(ev), 1e-300)]
    if cand.size == 0:
        return None, ev
    return cand[np.argmax(cand.real)], ev


def hopf_point(family, bracket, *, y_guess=None, n_scan: int = 40, xtol: float = 1e-12,
               lyapunov: bool = True) -> HopfPoint:
    """First Hopf point of the equilibria in ``bracket = (lo, hi)`` (scanned upward).

    The growth ``max Re lambda(A)`` is scanned on ``n_scan`` points and its first sign change
    located by Brent's method to ``xtol``; the crossing must be a complex pair.

    Raises
    ------
    ParameterError
        A bracket with lo >= hi, no crossing in it, or a real eigenvalue crossing.
    """
    lo, hi = map(float, bracket)
    if not lo < hi:
        raise ParameterError("bracket", bracket, "lo < hi")
    grid = np.linspace(lo, hi, int(n_scan))
    check_autonomous(family, grid[0], family.static_state(grid[0]) if y_guess is None
                     else np.asarray(y_guess, dtype=float))
    g_prev, y = _growth(family, grid[0], y_guess)
    if g_prev >= 0:
        raise ParameterError("bracket", bracket, f"a stable equilibrium at its lower end "
                             f"(max Re lambda = {g_prev:.3g} at {lo:g})")
    for a, b in zip(grid[:-1], grid[1:]):
        gb, yb = _growth(family, b, y)
        if gb >= 0:
            lam = float(optimize.brentq(lambda x: _growth(family, x, y)[0], a, b, xtol=xtol,
                                        rtol=4 * np.finfo(float).eps))
            return _hopf_at(family, lam, y, lyapunov)
        y = yb
    raise ParameterError("bracket", bracket, "a range where the equilibrium loses stability")


def _hopf_at(family, lam, guess, lyapunov):
    y_eq, A = equilibrium(family, lam, guess)
    lc, ev = _critical(A)
    if lc is None or abs(lc.real) > 1e-6 * abs(lc):
        raise ParameterError("lam", lam, "a Hopf point: the critical eigenvalue is real "
                             "(a saddle-node or a real crossing, not a Hopf bifurcation)")
    omega = float(lc.imag)
    w, V = np.linalg.eig(A)
    q = V[:, np.argmin(np.abs(w - lc))]
    q = q / np.linalg.norm(q)
    wl, U = np.linalg.eig(A.T)
    p = U[:, np.argmin(np.abs(wl - np.conj(lc)))]
    p = p / np.conj(np.vdot(p, q))
    h = 1e-6 * max(1.0, abs(lam))
    a_hi = _critical(equilibrium(family, lam + h, y_eq)[1])[0].real
    a_lo = _critical(equilibrium(family, lam - h, y_eq)[1])[0].real
    H = HopfPoint(float(lam), y_eq, omega, q, p, float((a_hi - a_lo) / (2 * h)), A, ev)
    if lyapunov:
        H.l1 = first_lyapunov(family, lam, y_eq, A, omega, q, p)
    return H


def first_lyapunov(family, lam, y_eq, A, omega, q, p, *, h: float = 1e-4) -> float:
    """Kuznetsov's first Lyapunov coefficient l1 (module notes) with ``B`` and ``C`` by
    central differences of the analytic Jacobian with step ``h`` (relative to the unit
    critical eigenvector; O(h^2) truncation, exact for a polynomial field of degree <= 3)."""
    P = family.kernel(lam)
    y_eq = np.asarray(y_eq, dtype=float)

    def J(dy):
        return jacobian(family, lam, y_eq + dy, P)

    a, b = q.real, q.imag
    # D_x J = B(x, .): central differences along the real directions a, b
    Ja = (J(h * a) - J(-h * a)) / (2 * h)
    Jb = (J(h * b) - J(-h * b)) / (2 * h)

    def Bq(v):        # B(q, v) = B(a, v) + i B(b, v)
        return Ja @ v + 1j * (Jb @ v)

    def Bqbar(v):     # B(qbar, v)
        return Ja @ v - 1j * (Jb @ v)

    def D2(x, y):     # C(x, y, .) as a matrix
        return (J(h * (x + y)) - J(h * (x - y)) - J(h * (y - x)) + J(-h * (x + y))) / (4 * h * h)

    qb = np.conj(q)
    # C(q, q, qbar) = C(a, a, qb) + 2i C(a, b, qb) - C(b, b, qb)
    Cqqqb = D2(a, a) @ qb + 2j * (D2(a, b) @ qb) - D2(b, b) @ qb
    Bqqb = Bq(qb)
    Bqq = Bq(q)
    n = y_eq.shape[0]
    t1 = np.vdot(p, Cqqqb)
    t2 = np.vdot(p, Bq(np.linalg.solve(A, Bqqb)))
    t3 = np.vdot(p, Bqbar(np.linalg.solve(2j * omega * np.eye(n) - A, Bqq)))
    return float((t1 - 2.0 * t2 + t3).real / (2.0 * omega))


def split_multipliers(M, f0):
    """(nontrivial multipliers sorted by decreasing modulus, trivial multiplier).

    The trivial multiplier is the eigenvalue of M whose eigenvector is most nearly parallel
    to ``f0`` among those within 1e-2 of 1 (``M f0 = f0`` in exact arithmetic); the others
    are the nontrivial ones. (Deflating instead, by the eigenvalues of ``B^T M B`` with B a
    basis normal to ``f0``, is exact only if ``M f0 = f0`` holds exactly, and the residual of
    that relation enters the deflated eigenvalues through the off-diagonal block of M.)
    """
    f0 = np.asarray(f0, dtype=float)
    ev, V = np.linalg.eig(M)
    near = np.abs(ev - 1.0) < 1e-2
    cos = np.abs(np.conj(V).T @ f0) / (np.linalg.norm(V, axis=0) * np.linalg.norm(f0))
    k = int(np.argmax(np.where(near, cos, -1.0))) if near.any() else int(np.argmin(np.abs(ev - 1.0)))
    return sort_multipliers(np.delete(ev, k)), complex(ev[k])


@dataclass
class AutonomousOrbit(FloquetStability):
    """A periodic orbit of an autonomous model.

    Attributes
    ----------
    lam, T : float
        Parameter and period.
    y0 : ndarray
        A point of the orbit (on the phase plane).
    monodromy : ndarray
    multipliers : complex ndarray
        Nontrivial Floquet multipliers (n - 1), by decreasing modulus.
    trivial : complex
        The computed trivial multiplier (1 in exact arithmetic).
    residuals : list of float
        Newton residual norms ``max(||phi_T(y0) - y0||_inf, |g|)``.
    amplitude : float or None
        ``max_t ||y(t) - y_eq||_2`` (set by :func:`hopf_branch`).
    w : float or None
        Mean over the period of ``|<p, y(t) - y_eq>|`` (normal-form amplitude, Hopf
        branches).
    """

    lam: float
    T: float
    y0: np.ndarray
    monodromy: np.ndarray
    multipliers: np.ndarray
    trivial: complex
    residuals: list = field(default_factory=list)
    amplitude: float | None = None
    w: float | None = None


class _Problem:
    """G, phase and their Jacobians in z = (y0, T / sT, lam / sl)."""

    def __init__(self, family, options, sT, sl, lam_step):
        self.fam = family
        self.o = options
        self.sT, self.sl, self.hl = float(sT), float(sl), float(lam_step)
        self.n = family.n

    def evaluate(self, z, with_lam=True):
        n, fam = self.n, self.fam
        y, T, lam = z[:n], z[n] * self.sT, z[n + 1] * self.sl
        if not T > 0:
            raise ShootingError(f"free-period shooting: the period became {T:.4g}")
        p = fam.kernel(lam)
        flow = FlowMap(fam.model_id, p, T, self.o)
        Phi0 = np.zeros((n, n + 1))
        Phi0[:, :n] = np.eye(n)
        dp = (fam.kernel(lam + self.hl), fam.kernel(lam - self.hl), self.hl) if with_lam else None
        fy, Phi = flow.variational(y, Phi0 if with_lam else np.eye(n), dp)
        M = Phi[:, :n]
        J = np.zeros((n, n + 2))
        J[:, :n] = M - np.eye(n)
        J[:, n] = vector_field(fam, lam, fy, p) * self.sT
        if with_lam:
            J[:, n + 1] = Phi[:, n] * self.sl
        return fy - y, J, M

    def orbit(self, z, M, res):
        n = self.n
        lam = z[n + 1] * self.sl
        if self.o.monodromy == "central":     # the multipliers from central differences
            flow = FlowMap(self.fam.model_id, self.fam.kernel(lam), z[n] * self.sT, self.o)
            M = flow.central_monodromy(z[:n])[1]
        mu, triv = split_multipliers(M, vector_field(self.fam, lam, z[:n]))
        return AutonomousOrbit(float(lam), float(z[n] * self.sT), z[:n].copy(), M, mu, triv,
                               list(res))


def _newton(prob: _Problem, z, extra, tol, max_iter, with_lam=True):
    """Newton on [G; extra rows] (each extra row (c, d): c . z - d = 0, linear in z)."""
    res = []
    n = prob.n
    rows = np.array([e[0] for e in extra])
    rhs_ = np.array([e[1] for e in extra])
    for k in range(max_iter):
        G, J, M = prob.evaluate(z, with_lam)
        g = rows @ z - rhs_
        r = float(max(np.max(np.abs(G)), np.max(np.abs(g))))
        res.append(r)
        if not np.isfinite(r):
            raise ShootingError("free-period shooting: non-finite residual", res)
        if not with_lam:      # lam fixed: drop its column, its row is the last extra one
            A = np.vstack([J[:, :n + 1], rows[:-1, :n + 1]])
            dz = np.zeros(n + 2)
            dz[:n + 1] = np.linalg.solve(A, -np.concatenate([G, g[:-1]]))
        else:
            dz = np.linalg.solve(np.vstack([J, rows]), -np.concatenate([G, g]))
        z = z + dz
        step = np.max(np.abs(dz))
        if r < tol and step < 1e3 * tol or step < 1e-3 * tol and r < 1e3 * tol:
            return z, M, res, k + 1
    raise ShootingError(f"free-period shooting: Newton did not converge in {max_iter} "
                        f"iterations (residuals {', '.join(f'{x:.1e}' for x in res)})", res)


def _phase_row(prob, lam, y_ref):
    """(c, d) of the Poincare-plane condition (y0 - y_ref) . f(y_ref) = 0."""
    f = vector_field(prob.fam, lam, y_ref)
    c = np.zeros(prob.n + 2)
    c[:prob.n] = f
    return c, float(f @ y_ref)


def shoot_autonomous(family, lam: float, y0, T: float, *, options: ShootingOptions | None = None,
                     y_ref=None, max_iter: int = 20) -> AutonomousOrbit:
    """Periodic orbit at fixed ``lam`` by free-period shooting from the guess ``(y0, T)``,
    phase plane through ``y_ref`` (default ``y0``) normal to ``f(y_ref)``. Newton always
    uses the variational monodromy and stops at ``options.tol``; with
    ``options.monodromy == "central"`` the reported monodromy and multipliers are recomputed
    at the converged orbit by central differences of the flow map (step
    ``options.fd_step``, 2n more integrations). That is the safer choice on stiff orbits:
    the variational equations share the state's steps and error control, so a strongly
    damped direction that the state no longer carries is not controlled in ``Phi``
    (measured on the gear pair at M20 = 0.017, Hopf orbit, T = 292: a spurious real
    multiplier 4.7e3, 52, 0.065 at tolerances 1e-9, 1e-11, 1e-13; central differences give
    5.4e-6 at h = 1e-5 and 1e-6).

    Raises
    ------
    ParameterError
        ``T <= 0``, or a model that is not autonomous.
    ShootingError
        Newton did not converge or the integration stopped.
    """
    o = options or ShootingOptions()
    if not T > 0:
        raise ParameterError("T", T, "> 0")
    y0 = np.array(y0, dtype=float)
    check_autonomous(family, lam, y0)
    prob = _Problem(family, o, T, max(1.0, abs(lam)), 1.0)
    z = np.concatenate([y0, [1.0, lam / prob.sl]])
    ph = _phase_row(prob, lam, y0 if y_ref is None else np.asarray(y_ref, dtype=float))
    fix = np.zeros(prob.n + 2)
    fix[-1] = 1.0
    z, M, res, _ = _newton(prob, z, [ph, (fix, z[-1])], o.tol, max_iter, with_lam=False)
    return prob.orbit(z, M, res)


@dataclass(frozen=True)
class BranchOptions:
    """Step control of :func:`continue_autonomous` and :func:`hopf_branch`.

    Attributes
    ----------
    ds, ds_min, ds_max : float
        Initial, smallest and largest arclength step in the scaled unknowns.
    max_points : int
        Branch points before stopping.
    lam_range : (float, float) or None
        Stop when lam leaves it.
    max_amplitude : float
        Stop when ``max |y0 - y_eq|`` exceeds it (e.g. the bearing clearance, 1 normalised).
    newton_max, good_newton : int
        Corrector iterations before halving ds; ds grows (x1.5) at most this many.
    tol : float
        Corrector tolerance.
    lam_scale : float or None
        s_lam (None: 1e-2 max(1, |lam_H|)).
    """

    ds: float = 0.02
    ds_min: float = 1e-6
    ds_max: float = 0.2
    max_points: int = 40
    lam_range: tuple | None = None
    max_amplitude: float = math.inf
    newton_max: int = 8
    good_newton: int = 3
    tol: float = 1e-9
    lam_scale: float | None = None


def _measure(prob, orbit, y_eq_guess, p_left, samples):
    """Set orbit.amplitude = max ||y - y_eq||_2 and orbit.w = mean |<p, y - y_eq>|."""
    fam = prob.fam
    y_eq, _ = equilibrium(fam, orbit.lam, y_eq_guess)
    tau = np.linspace(0.0, orbit.T, int(samples) + 1)[:-1]
    Y = FlowMap(fam.model_id, fam.kernel(orbit.lam), orbit.T, prob.o).trajectory(orbit.y0, tau)
    D = Y - y_eq
    orbit.amplitude = float(np.max(np.linalg.norm(D, axis=1)))
    if p_left is not None:
        orbit.w = float(np.mean(np.abs(D @ np.conj(p_left))))
    return y_eq


def continue_autonomous(family, orbit_a: AutonomousOrbit, orbit_b: AutonomousOrbit, *,
                        options: BranchOptions | None = None,
                        shooting: ShootingOptions | None = None, sT=None, sl=None,
                        on_point=None):
    """Pseudo-arclength continuation of autonomous orbits from two nearby ones (the secant
    ``b - a`` gives the direction); returns (orbits after b, stop reason).

    ``on_point(orbit)`` is called on each new orbit and may return a stop reason (str).
    """
    bo = options or BranchOptions()
    so = shooting or ShootingOptions()
    sT = orbit_b.T if sT is None else sT
    sl = (bo.lam_scale or 1e-2 * max(1.0, abs(orbit_b.lam))) if sl is None else sl
    prob = _Problem(family, so, sT, sl, 1e-6 * sl)
    n = prob.n

    def zof(o):
        return np.concatenate([o.y0, [o.T / sT, o.lam / sl]])

    za, zb = zof(orbit_a), zof(orbit_b)
    ds = min(bo.ds, bo.ds_max)
    out = []
    while len(out) < bo.max_points:
        d = zb - za
        d /= np.linalg.norm(d)
        z_pred = zb + ds * d
        ph = _phase_row(prob, zb[n + 1] * sl, zb[:n])
        try:
            z, M, res, its = _newton(prob, z_pred, [ph, (d, float(d @ z_pred))], bo.tol,
                                     bo.newton_max)
        except (ShootingError, GearfmuError, np.linalg.LinAlgError) as e:
            ds *= 0.5
            if ds < bo.ds_min:
                return out, f"step below ds_min ({e})"
            continue
        orb = prob.orbit(z, M, res)
        out.append(orb)
        za, zb = zb, z
        if on_point is not None:
            why = on_point(orb)
            if why:
                return out, why
        if bo.lam_range is not None and not (bo.lam_range[0] <= orb.lam <= bo.lam_range[1]):
            return out, f"lam = {orb.lam:.6g} left lam_range {tuple(bo.lam_range)}"
        if its <= bo.good_newton:
            ds = min(1.5 * ds, bo.ds_max)
    return out, f"max_points = {bo.max_points}"


@dataclass
class HopfBranch:
    """The branch of periodic orbits born at a Hopf point, and the criticality.

    Attributes
    ----------
    hopf : HopfPoint
    orbits : list of AutonomousOrbit
        In order from the Hopf point (amplitude and w set).
    verdict : str
        ``"subcritical"`` or ``"supercritical"`` (from the branch), or ``"inconsistent"``.
    verdict_l1 : str or None
        From the sign of l1.
    side : int
        +1 if the first orbits lie at lam > lam_H, -1 below.
    l1_branch : float
        ``-alpha' (lam - lam_H) / (omega |w|^2)`` on the first orbit: l1 measured by the
        branch (equal to l1 to O(|w|^2)).
    stop : str
        Why the continuation stopped.
    """

    hopf: HopfPoint
    orbits: list
    verdict: str
    verdict_l1: str | None
    side: int
    l1_branch: float
    stop: str

    @property
    def agree(self) -> bool:
        return self.verdict_l1 is None or self.verdict == self.verdict_l1

    @property
    def folds(self) -> list:
        """Indices i where lam turns between orbits i - 1, i, i + 1 (a saddle-node of
        cycles lies near orbit i; located only to the step size). Between two close folds
        the unstable middle part shows in :attr:`stability_changes` only if an orbit fell
        on it: a smaller ``BranchOptions.ds_max`` resolves it (gear pair, M20 = 0.025: two
        folds 4e-4 apart in Omega1 at ds_max = 0.05 without orbits between them, and with
        16 unstable orbits between them at ds_max = 0.005)."""
        lam = np.array([o.lam for o in self.orbits])
        d = np.sign(np.diff(lam))
        return [i + 1 for i in range(d.size - 1) if d[i] * d[i + 1] < 0]

    @property
    def stability_changes(self) -> list:
        """Indices i where orbit i's stability differs from orbit i - 1's."""
        st = [o.stable for o in self.orbits]
        return [i for i in range(1, len(st)) if st[i] != st[i - 1]]

    def table(self) -> dict:
        """Columns: lam, T, amplitude, w, max |mu| (nontrivial), stable."""
        o = self.orbits
        return {"lam": np.array([x.lam for x in o]), "T": np.array([x.T for x in o]),
                "amplitude": np.array([x.amplitude for x in o]),
                "w": np.array([x.w for x in o]),
                "max_abs_multiplier": np.array([x.max_abs_multiplier for x in o]),
                "stable": np.array([x.stable for x in o])}

    def as_dict(self) -> dict:
        H = self.hopf
        return {"lam_H": H.lam, "omega_H": H.omega, "T_H": H.period, "dalpha": H.dalpha,
                "l1": H.l1, "l1_branch": self.l1_branch, "verdict": self.verdict,
                "verdict_l1": self.verdict_l1, "side": self.side, "stop": self.stop,
                "folds": self.folds, "stability_changes": self.stability_changes,
                "branch": {k: v.tolist() for k, v in self.table().items()}}


def _start_orbit(prob, H, eps, lam_guess, so, max_iter=25):
    """Orbit with normal-form amplitude w = eps at t = 0 (Re<p, y0 - y_eq> = eps on the
    plane normal to f at y_eq + 2 eps Re q): lam is an unknown, found on its own side."""
    n = prob.n
    y_ref = H.y_eq + 2.0 * eps * H.q.real
    z = np.concatenate([y_ref, [H.period / prob.sT, lam_guess / prob.sl]])
    ph = _phase_row(prob, H.lam, y_ref)
    c = np.zeros(n + 2)
    c[:n] = H.p.real          # Re(conj(p) . y) = p.real . y
    z, M, res, _ = _newton(prob, z, [ph, (c, eps + float(H.p.real @ H.y_eq))], so.tol, max_iter)
    return prob.orbit(z, M, res)


def hopf_branch(family, bracket=None, *, hopf: HopfPoint | None = None, eps: float = 1e-2,
                options: BranchOptions | None = None, shooting: ShootingOptions | None = None,
                samples: int = 200, y_guess=None) -> HopfBranch:
    """The branch of periodic orbits born at the Hopf point in ``bracket`` (or ``hopf``),
    continued away from it, and the verdict sub- / supercritical.

    Two start orbits with normal-form amplitudes ``eps`` and ``2 eps`` (the parameter an
    unknown: they fall on the side where the orbits exist), then pseudo-arclength
    continuation with the period an unknown (:func:`continue_autonomous`). The verdict:
    orbits on the side where the equilibrium is unstable (``alpha' (lam - lam_H) > 0``) and
    stable: supercritical; on the stable side and unstable: subcritical. It is compared
    with the sign of Kuznetsov's l1 (:attr:`HopfBranch.verdict_l1`).

    Parameters
    ----------
    family : AutonomousFamily or ParameterFamily
    bracket : (float, float)
        Search range of :func:`hopf_point` (unless ``hopf`` is given).
    eps : float
        Normal-form amplitude |w| of the first orbit (state units).
    options : BranchOptions
    shooting : ShootingOptions
        Default: the multipliers by central differences (``monodromy="central"``, see
        :func:`shoot_autonomous`: they decide the verdict); Newton uses the variational
        monodromy either way.
    samples : int
        Samples per orbit for the amplitude measures.
    """
    bo = options or BranchOptions()
    so = shooting or ShootingOptions(monodromy="central")
    if not eps > 0:
        raise ParameterError("eps", eps, "> 0")
    H = hopf if hopf is not None else hopf_point(family, bracket, y_guess=y_guess)
    if H.l1 is None:
        H.l1 = first_lyapunov(family, H.lam, H.y_eq, H.A, H.omega, H.q, H.p)
    sl = bo.lam_scale or 1e-2 * max(1.0, abs(H.lam))
    prob = _Problem(family, so, H.period, sl, 1e-6 * sl)
    # first guess of lam from l1 (the normal form); the corrector finds the side itself
    lam0 = H.lam + (-H.omega * H.l1 * eps ** 2 / H.dalpha if H.l1 and H.dalpha else 0.0)
    o1 = _start_orbit(prob, H, eps, lam0, so)
    o2 = _start_orbit(prob, H, 2 * eps, H.lam + 4 * (o1.lam - H.lam), so)
    y_eq = H.y_eq
    for o in (o1, o2):
        y_eq = _measure(prob, o, y_eq, H.p, samples)
    state = {"y_eq": y_eq}

    def on_point(o):
        state["y_eq"] = _measure(prob, o, state["y_eq"], H.p, samples)
        if o.amplitude > bo.max_amplitude:
            return f"amplitude {o.amplitude:.4g} above max_amplitude {bo.max_amplitude:g}"
        return None

    rest, stop = continue_autonomous(family, o1, o2, options=bo, shooting=so, sT=H.period,
                                     sl=sl, on_point=on_point)
    orbits = [o1, o2] + rest
    side = 1 if o1.lam > H.lam else -1
    unstable_side = H.dalpha * (o1.lam - H.lam) > 0
    if unstable_side and o1.stable:
        verdict = SUPERCRITICAL
    elif not unstable_side and not o1.stable:
        verdict = SUBCRITICAL
    else:
        verdict = "inconsistent"
    v_l1 = None if H.l1 is None else (SUPERCRITICAL if H.l1 < 0 else SUBCRITICAL)
    l1_branch = float(-H.dalpha * (o1.lam - H.lam) / (H.omega * o1.w ** 2))
    return HopfBranch(H, orbits, verdict, v_l1, side, l1_branch, stop)
