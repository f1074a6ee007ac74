r"""Pseudo-arclength continuation of periodic orbits, bifurcation detection and location,
branch switching at a flip.

Unknowns ``z = (y0, lam / s)`` (``s``: :attr:`ContinuationOptions.lam_scale`, which makes
the parameter's share of the arclength comparable with the state's). Along the branch
``G(y0, lam) = phi_{nT_M(lam)}(y0; lam) - y0 = 0`` (10 equations, 11 unknowns), each step

* predicts ``z_pred = z_k + ds t_k`` with the unit tangent ``t_k`` (null vector of
  ``J = [M - I, dG/dlam]``, oriented by the previous tangent);
* corrects with Newton on ``[G(z); t_k . (z - z_pred)] = 0`` (Keller's pseudo-arclength
  condition), Jacobian ``[J; t_k^T]``; ``M`` and ``dG/dlam`` from one variational
  integration (:attr:`ShootingOptions.monodromy` ``= "variational"``, the parameter column
  from the right-hand side differenced with step :attr:`ContinuationOptions.lam_step`), or
  by central differences of the flow map (``"central"``, steps
  :attr:`ShootingOptions.fd_step` and ``lam_step``); the monodromy stored with a point is
  the one of the last corrector iterate (the point itself moved by the last update, at
  most ``1e3 tol``), and every accepted point carries the monodromy self-check
  (:func:`gearfmu.analysis.shooting.check_monodromy`, a warning when it fails);
* adapts ``ds`` to the number of Newton iterations.

Bifurcations are detected by sign changes of three test functions of the Floquet
multipliers ``mu_i`` between consecutive points (Seydel 2010, sec. 7.4; Kuznetsov 2004,
sec. 10.3):

* saddle-node (a real multiplier through +1): ``psi_SN = det(M - I) = prod(mu_i - 1)``
  (also changes sign at a fold of the branch, where ``dlam/ds`` does);
* flip (a real multiplier through -1): ``psi_PD = det(M + I) = prod(mu_i + 1)``;
* Neimark-Sacker, the paper's "Hopf" (a complex pair through the unit circle):
  ``psi_NS = prod_{i<j} (mu_i mu_j - 1)`` (the determinant of the bialternate product
  ``M (.) M - I``), accepted only when the critical pair is complex (a real pair
  ``mu, 1/mu`` is a neutral saddle, no bifurcation).

Each sign change is located by the Illinois (modified regula falsi) method on the value of
the same test function (a smooth function of ``M``) along the arclength from the last
point before it, each trial point corrected onto the branch, to
:attr:`ContinuationOptions.locate_tol` in arclength; the critical multiplier is then the
one nearest +1, -1 or the unit circle. Steps are refused when the corrector moves far from
the predictor or the tangent turns sharply (a jump to another branch across a fold).

At a flip, :func:`switch_branch_at_flip` starts the period-2n branch: the 2n-period map
has a pitchfork there and the new branch leaves along ``(v, 0)``, ``v`` the eigenvector
of ``mu = -1`` (Seydel 2010, sec. 7.6.3). A 2n branch is followed until it rejoins its
parent at another flip (``continue_orbit(..., parent_period=n)``).

References
----------
H. B. Keller, "Numerical solution of bifurcation and nonlinear eigenvalue problems" (1977);
R. Seydel, *Practical Bifurcation and Stability Analysis*, 3rd ed., Springer (2010), ch. 4, 7;
Yu. A. Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed., Springer (2004), ch. 10.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from gearfmu.errors import GearfmuError
from gearfmu.integrate.core import illinois_point, illinois_update
from gearfmu.physics.rhs import rhs
from gearfmu.analysis.shooting import (FlowMap, PeriodicOrbit, ShootingError, ShootingOptions,
                                       check_monodromy, sort_multipliers)

__all__ = ["ContinuationOptions", "ContinuationResult", "Bifurcation", "BranchPoint",
           "continue_orbit", "switch_branch_at_flip", "test_values", "test_functions",
           "critical_multiplier", "classify"]

SADDLE_NODE = "saddle-node"
FLIP = "flip"
HOPF = "hopf"
#: imaginary part (relative) below which a multiplier counts as real
REAL_TOL = 1e-7
#: a branch born at a flip has rejoined its parent when its separation from the parent orbit
#: falls below this fraction of the separation at its first point
SEPARATION_TOL = 1e-4


@dataclass(frozen=True)
class ContinuationOptions:
    """Step control and tolerances of :func:`continue_orbit`.

    Attributes
    ----------
    ds, ds_min, ds_max : float
        Initial, smallest and largest arclength step (in the scaled unknowns).
    lam_scale : float or None
        Scale s of the parameter in the unknowns (lam / s); None: a tenth of the range.
    lam_step : float or None
        Central-difference step of dG/dlam in lam; None: 1e-6 of lam_scale.
    max_points : int
        Branch points before stopping.
    newton_max : int
        Corrector iterations before the step is halved.
    good_newton : int
        The step grows (x1.4) when the corrector needs at most this many iterations.
    tol : float
        Corrector: ``||G||_inf < tol`` and ``||dz||_inf < 1e3 tol``.
    locate_tol : float
        Bifurcation location tolerance in arclength.
    detect : bool
        Detect and locate bifurcations.
    max_correction : float
        A step is refused (and ds halved) when the corrector moves the point by more than
        this fraction of ds from the predictor ...
    min_cos_turn : float
        ... or when consecutive tangents make an angle with cosine below this (18 deg):
        both signal a jump to another branch, typically across a fold.
    """

    ds: float = 0.05
    ds_min: float = 1e-6
    ds_max: float = 0.25
    lam_scale: float | None = None
    lam_step: float | None = None
    max_points: int = 2000
    newton_max: int = 7
    good_newton: int = 3
    tol: float = 1e-9
    locate_tol: float = 1e-9
    detect: bool = True
    max_correction: float = 0.3
    min_cos_turn: float = 0.95


@dataclass
class BranchPoint:
    """A point of a branch: the orbit, its tangent (scaled unknowns) and arclength."""

    orbit: PeriodicOrbit
    tangent: np.ndarray
    s: float
    newton_iterations: int = 0


@dataclass
class Bifurcation:
    """A located bifurcation of a branch of periodic orbits.

    Attributes
    ----------
    kind : str
        ``"saddle-node"``, ``"flip"`` or ``"hopf"`` (Neimark-Sacker).
    orbit : PeriodicOrbit
        The orbit at the bifurcation.
    tangent : ndarray
        Branch tangent there (scaled unknowns).
    index : int
        The bifurcation lies between branch points ``index`` and ``index + 1``.
    critical : complex
        The critical multiplier (+1, -1 or exp(i theta)).
    frequency : float or None
        Hopf only: the frequency (normalised by omega0) of the emerging oscillation,
        ``|arg mu_c| / T`` (the lowest of the aliases ``(|arg mu_c| + 2 pi k) / T``).
    """

    kind: str
    orbit: PeriodicOrbit
    tangent: np.ndarray
    index: int
    critical: complex
    frequency: float | None = None

    @property
    def lam(self) -> float:
        return self.orbit.lam

    @property
    def frequency_ratio(self) -> float | None:
        """Hopf frequency over Omega1 (the paper: close to, and below, 1/2)."""
        return None if self.frequency is None else self.frequency / self.orbit.Omega1

    def as_dict(self) -> dict:
        d = {"kind": self.kind, "lam": self.orbit.lam, "Omega1": self.orbit.Omega1,
             "period_multiple": self.orbit.period_multiple,
             "critical_multiplier": [float(np.real(self.critical)), float(np.imag(self.critical))],
             "max_abs_multiplier_other": float(_others_max(self.orbit.multipliers, self.critical))}
        if self.frequency is not None:
            d["frequency"] = self.frequency
            d["frequency_over_Omega1"] = self.frequency_ratio
        return d


def _others_max(mu, crit):
    mu = np.asarray(mu)
    d = np.abs(mu - crit)
    keep = np.ones(mu.shape[0], bool)
    keep[np.argmin(d)] = False
    if abs(np.imag(crit)) > 0:
        d2 = np.abs(mu - np.conj(crit))
        d2[~keep] = np.inf
        keep[np.argmin(d2)] = False
    return np.max(np.abs(mu[keep])) if keep.any() else 0.0


def test_values(mu) -> dict:
    """Test functions of the multipliers (smooth functions of the monodromy matrix):
    psi_SN = det(M - I) = prod(mu - 1), psi_PD = det(M + I) = prod(mu + 1),
    psi_NS = det(M (.) M - I) = prod_{i<j}(mu_i mu_j - 1) (real by conjugate symmetry)."""
    mu = np.asarray(mu, dtype=complex)
    i, j = np.triu_indices(mu.shape[0], 1)
    return {SADDLE_NODE: float(np.prod(mu - 1.0).real), FLIP: float(np.prod(mu + 1.0).real),
            HOPF: float(np.prod(mu[i] * mu[j] - 1.0).real)}


def test_functions(mu) -> dict:
    """Signs of :func:`test_values` (a change between two branch points detects a
    bifurcation of that kind)."""
    return {k: float(np.sign(v)) for k, v in test_values(mu).items()}


def critical_multiplier(kind, mu):
    """The multiplier closest to the crossing of ``kind``: the real one nearest +1
    (saddle-node) or -1 (flip), or the complex one (Im > 0) with modulus nearest 1 (Hopf);
    None if there is none of that type."""
    mu = np.asarray(mu, dtype=complex)
    isreal = np.abs(mu.imag) <= REAL_TOL * np.maximum(np.abs(mu), 1e-300)
    if kind == SADDLE_NODE or kind == FLIP:
        target = 1.0 if kind == SADDLE_NODE else -1.0
        cand = mu[isreal]
        if cand.size == 0:
            return None
        c = cand[np.argmin(np.abs(cand.real - target))]
        return complex(c.real, 0.0)
    cand = mu[(~isreal) & (mu.imag > 0)]
    if cand.size == 0:
        return None
    return complex(cand[np.argmin(np.abs(np.abs(cand) - 1.0))])


def classify(mu) -> dict:
    """Counts of multipliers outside the unit circle by kind: real > 1, real < -1, complex."""
    mu = np.asarray(mu, dtype=complex)
    out = np.abs(mu) > 1.0
    isreal = np.abs(mu.imag) <= REAL_TOL * np.maximum(np.abs(mu), 1e-300)
    return {"real+": int(np.sum(out & isreal & (mu.real > 0))),
            "real-": int(np.sum(out & isreal & (mu.real < 0))),
            "complex": int(np.sum(out & ~isreal))}


class _Problem:
    """G(z) and its Jacobian for one family and period multiple, in scaled unknowns."""

    def __init__(self, family, period_multiple, options: ShootingOptions, lam_scale, lam_step):
        self.family = family
        self.nmult = int(period_multiple)
        self.opt = options
        self.s = float(lam_scale)
        self.hl = float(lam_step)
        self.n = family.n

    def flow(self, lam):
        T = self.nmult * self.family.mesh_period(lam)
        return FlowMap(self.family.model_id, self.family.kernel(lam), T, self.opt)

    def evaluate(self, z):
        """(G, J, M) at z = (y, lam/s): J is n x (n+1)."""
        y, lam = z[:-1], z[-1] * self.s
        try:
            flow = self.flow(lam)
        except GearfmuError as e:        # e.g. Newton left the valid parameter range
            raise ShootingError(f"corrector left the valid range: {e}") from e
        if self.opt.monodromy == "variational":
            # one integration: M and the parameter sensitivity at fixed period (the rhs
            # differenced in lam on each stage), plus the change of the period T(lam)
            n, hl, fam = self.n, self.hl, self.family
            Phi0 = np.zeros((n, n + 1))
            Phi0[:, :n] = np.eye(n)
            fy, Phi = flow.variational(y, Phi0, (fam.kernel(lam + hl), fam.kernel(lam - hl), hl))
            M = Phi[:, :n]
            dT = self.nmult * (fam.mesh_period(lam + hl) - fam.mesh_period(lam - hl)) / (2 * hl)
            f_end = np.empty(n)
            rhs(fam.model_id, flow.T, fy, flow.p, f_end)
            Gl = (Phi[:, n] + f_end * dT) * self.s
        else:
            fy, M = flow.monodromy(y)
            gp = self.flow(lam + self.hl)(y)
            gm = self.flow(lam - self.hl)(y)
            Gl = (gp - gm) / (2.0 * self.hl) * self.s
        G = fy - y
        J = np.empty((self.n, self.n + 1))
        J[:, :-1] = M - np.eye(self.n)
        J[:, -1] = Gl
        return G, J, M

    def orbit(self, z, M, residuals=(), check=True):
        """The orbit at z with monodromy M; ``check``: with its self-check
        (:func:`gearfmu.analysis.shooting.check_monodromy`; off for the trial points of a
        bifurcation search, whose result is checked by :meth:`check`)."""
        lam = z[-1] * self.s
        fam = self.family
        orb = PeriodicOrbit(float(lam), fam.Omega1_at(lam), self.nmult,
                            self.nmult * fam.mesh_period(lam), z[:-1].copy(), M,
                            sort_multipliers(np.linalg.eigvals(M)), list(residuals))
        return self.check(orb) if check else orb

    def check(self, orb):
        """Attach the monodromy self-check to ``orb`` (a warning when it fails)."""
        orb.check = check_monodromy(self.flow(orb.lam), orb.y0, orb.monodromy,
                                    f"lam = {orb.lam:.9g}, period {orb.period_multiple} T_M "
                                    f"(continuation)")
        return orb


def _tangent(J, t_prev=None):
    """Unit null vector of the n x (n+1) matrix J, oriented along t_prev."""
    if t_prev is None:
        _, _, Vt = np.linalg.svd(J)
        t = Vt[-1]
    else:
        A = np.vstack([J, t_prev])
        b = np.zeros(J.shape[0] + 1)
        b[-1] = 1.0
        t = np.linalg.solve(A, b)
    t = t / np.linalg.norm(t)
    if t_prev is not None and np.dot(t, t_prev) < 0:
        t = -t
    return t


def _correct(prob: _Problem, z_pred, t, tol, max_iter):
    """Newton on [G(z); t.(z - z_pred)] = 0. Returns (z, J, M, residuals, iterations)."""
    z = z_pred.copy()
    res = []
    for k in range(max_iter):
        G, J, M = prob.evaluate(z)
        r = float(np.max(np.abs(G)))
        res.append(r)
        if not np.isfinite(r):
            raise ShootingError("corrector: non-finite residual", res)
        A = np.vstack([J, t])
        rhs = -np.concatenate([G, [np.dot(t, z - z_pred)]])
        dz = np.linalg.solve(A, rhs)
        z = z + dz
        if r < tol and np.max(np.abs(dz)) < 1e3 * tol:
            return z, J, M, res, k + 1
        if k > 0 and np.max(np.abs(dz)) < 1e-3 * tol:
            return z, J, M, res, k + 1
    raise ShootingError(f"corrector did not converge in {max_iter} iterations "
                        f"(residuals {', '.join(f'{x:.1e}' for x in res)})", res)


def _point(prob, z, J, M, t_prev, s, res, its):
    """A candidate branch point, not yet checked (``prob.check`` once it is accepted)."""
    t = _tangent(J, t_prev)
    return BranchPoint(prob.orbit(z, M, res, check=False), t, s, its)


def _illinois(at, sb: float, fa: float, end: tuple, tol: float, max_iter: int = 80):
    """Zero of f on the arclength interval (0, sb) by the Illinois variant of regula falsi,
    with f(0) = fa and ``end = at(sb)`` of opposite signs; ``at(sigma)`` returns a tuple whose
    last entry is f(sigma). Stops at an exact zero, when the bracket is shorter than `tol`, or
    after `max_iter` evaluations. Returns the last ``at`` tuple and its sigma."""
    sa, fb = 0.0, end[-1]
    best, sig = end, sb
    side = 0
    for _ in range(max_iter):
        sig = illinois_point(sa, fa, sb, fb)
        best = at(sig)
        f = best[-1]
        if f == 0.0:
            break
        sa, fa, sb, fb, side = illinois_update(sig, f, sa, fa, sb, fb, side)
        if sb - sa < tol:
            break
    return best, sig


def _locate(prob: _Problem, a: BranchPoint, ds_ab: float, kind: str, opt: ContinuationOptions,
            index: int):
    """Zero of the test function of ``kind`` on the arclength sigma in (0, ds_ab) from point
    ``a`` (along its tangent, each sigma corrected onto the branch) by the Illinois method;
    returns a Bifurcation, or None when no genuine crossing of that kind is found (a neutral
    saddle for psi_NS, or a sign change that is not bracketed)."""
    za = np.concatenate([a.orbit.y0, [a.orbit.lam / prob.s]])
    t = a.tangent

    def at(sig):
        z, J, M, res, its = _correct(prob, za + sig * t, t, opt.tol, opt.newton_max + 3)
        orb = prob.orbit(z, M, res, check=False)
        return z, J, orb, test_values(orb.multipliers)[kind]

    fa = test_values(a.orbit.multipliers)[kind]
    zb, Jb, ob, fb = at(ds_ab)
    if not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb > 0:
        return None
    best, _ = _illinois(at, ds_ab, fa, (zb, Jb, ob, fb), opt.locate_tol)
    z, J, orb, f = best
    c = critical_multiplier(kind, orb.multipliers)
    if c is None:
        return None
    prob.check(orb)
    if kind == HOPF and abs(abs(c) - 1.0) > 1e-4:
        return None          # psi_NS vanished at a neutral saddle (real mu, 1/mu)
    freq = float(abs(np.angle(c)) / orb.T) if kind == HOPF else None
    return Bifurcation(kind, orb, _tangent(J, t), index, c, freq)


def _locate_junction(prob, a: BranchPoint, ds_ab, d_ref, shift, opt):
    """Point on the arclength (0, ds_ab) from ``a`` where d(y) = phi_{nT}(y) - y of a
    period-2n branch turns through zero (the junction with its n-periodic parent), as the
    zero of ``d . d_ref`` (Illinois); the returned BranchPoint is the parent's flip orbit."""
    za = np.concatenate([a.orbit.y0, [a.orbit.lam / prob.s]])
    t = a.tangent

    def at(sig):
        z, J, M, res, its = _correct(prob, za + sig * t, t, opt.tol, opt.newton_max + 3)
        orb = prob.orbit(z, M, res, check=False)
        return z, J, orb, float(np.dot(shift(orb), d_ref))

    try:
        fa = float(np.dot(d_ref, d_ref))
        end = at(ds_ab)
        if fa * end[3] > 0:
            return None
        best, sig = _illinois(at, ds_ab, fa, end, opt.locate_tol)
    except ShootingError:
        return None
    z, J, orb, _ = best
    return BranchPoint(prob.check(orb), _tangent(J, t), a.s + sig, 0)


def _at_bound(prob, a: BranchPoint, b: BranchPoint, bound, opt):
    """The branch point at lam = bound between points a and b (lam(a) inside the range,
    lam(b) outside): Newton on [G; lam - bound] from the linear interpolation; None if the
    corrector fails."""
    la, lb = a.orbit.lam, b.orbit.lam
    if lb == la:
        return None
    th = (bound - la) / (lb - la)
    za = np.concatenate([a.orbit.y0, [la / prob.s]])
    zb = np.concatenate([b.orbit.y0, [lb / prob.s]])
    zp = za + th * (zb - za)
    zp[-1] = bound / prob.s
    e = np.zeros(zp.shape[0])
    e[-1] = 1.0
    try:
        z, J, M, res, its = _correct(prob, zp, e, opt.tol, opt.newton_max)
    except ShootingError:
        return None
    ds = float(np.linalg.norm(z - za))
    return BranchPoint(prob.orbit(z, M, res), _tangent(J, a.tangent), a.s + ds, its)


@dataclass
class ContinuationResult:
    """Points and located bifurcations of one continuation run."""

    points: list
    bifurcations: list
    period_multiple: int
    stop_reason: str = ""
    wall_time: float = 0.0
    extra: dict = field(default_factory=dict)


def _scales(family, lam_range, opt: ContinuationOptions):
    lo, hi = map(float, lam_range)
    s = opt.lam_scale if opt.lam_scale is not None else (hi - lo) / 10.0
    hl = opt.lam_step if opt.lam_step is not None else 1e-6 * s
    return s, hl


def continue_orbit(family, orbit: PeriodicOrbit, lam_range, *, direction: int = 1,
                   tangent=None, options: ContinuationOptions | None = None,
                   shooting: ShootingOptions | None = None, progress=None,
                   parent_period: int | None = None) -> ContinuationResult:
    """Pseudo-arclength continuation of a periodic orbit of ``family`` within ``lam_range``.

    Parameters
    ----------
    family : ParameterFamily
    orbit : PeriodicOrbit
        Converged start orbit (:func:`gearfmu.analysis.shooting.shoot`); its
        ``period_multiple`` is kept along the branch.
    lam_range : (float, float)
        The branch is followed while lam stays inside.
    direction : +1 or -1
        Initial direction in lam (ignored when ``tangent`` is given).
    tangent : array, optional
        Initial tangent in scaled unknowns (branch switching).
    options, shooting : ContinuationOptions, ShootingOptions
    progress : callable, optional
        Called with each new lam (a progress bar's hook).
    parent_period : int, optional
        For a branch born at a flip of a ``parent_period``-periodic branch: the separation
        ``||phi_{parent T}(y0) - y0||_inf`` is monitored, and the branch ends where it rejoins
        its parent (at the parent's other flip, where the 2n map has a pitchfork) instead of
        running onto the parent branch traversed twice or through the junction onto the
        phase-shifted copy of itself. The
        junction is where ``d = phi_{parent T}(y0) - y0`` turns through zero (``d`` reverses),
        located as the zero of ``d . d_prev``; it is appended as the last point.

    Returns
    -------
    ContinuationResult
        Branch points (first = the start orbit; the last lies on the range boundary when the
        branch leaves the range) and the located bifurcations, in order.
    """
    t0 = time.perf_counter()
    opt = options or ContinuationOptions()
    sopt = shooting or ShootingOptions()
    lo, hi = sorted(map(float, lam_range))
    s, hl = _scales(family, (lo, hi), opt)
    prob = _Problem(family, orbit.period_multiple, sopt, s, hl)
    z = np.concatenate([orbit.y0, [orbit.lam / s]])
    G, J, M = prob.evaluate(z)
    if tangent is None:
        t = _tangent(J)
        if np.sign(t[-1]) != np.sign(direction) and t[-1] != 0:
            t = -t
    else:
        t = _tangent(J, np.asarray(tangent, dtype=float))
    pts = [BranchPoint(prob.orbit(z, M, orbit.residuals), t, 0.0, 0)]
    bifs = []
    ds = opt.ds
    reason = "max_points"
    tf_prev = test_functions(pts[-1].orbit.multipliers)

    def shift(orb):
        """d = phi_{parent T}(y0) - y0: zero on the parent branch, +/- 2 a v near the flip."""
        T = parent_period * family.mesh_period(orb.lam)
        f = FlowMap(family.model_id, family.kernel(orb.lam), T, sopt)
        return f(orb.y0) - orb.y0

    d_prev = shift(orbit) if parent_period else None
    sep0 = float(np.max(np.abs(d_prev))) if parent_period else None
    end_point = None          # appended last: the junction with the parent, or the boundary
    junction = None
    while len(pts) < opt.max_points:
        a = pts[-1]
        za = np.concatenate([a.orbit.y0, [a.orbit.lam / s]])
        try:
            zn, Jn, Mn, res, its = _correct(prob, za + ds * a.tangent, a.tangent, opt.tol,
                                            opt.newton_max)
            if not np.all(np.isfinite(zn)):
                raise ShootingError("non-finite corrector result")
        except ShootingError as e:
            ds *= 0.5
            if ds < opt.ds_min:
                reason = f"step size below ds_min ({e})"
                break
            continue
        pn = _point(prob, zn, Jn, Mn, a.tangent, a.s + ds, res, its)
        # step acceptance: a corrector that moved far from the predictor, or a tangent that
        # turned sharply, signals a jump to another branch (typically across a fold)
        dist = float(np.linalg.norm(zn - (za + ds * a.tangent)))
        if ds > opt.ds_min and (dist > opt.max_correction * ds
                                or float(np.dot(pn.tangent, a.tangent)) < opt.min_cos_turn):
            ds = max(opt.ds_min, 0.5 * ds)
            continue
        if parent_period:
            d_new = shift(pn.orbit)
            if np.max(np.abs(d_new)) < SEPARATION_TOL * sep0:
                # the corrector landed on the parent branch (traversed twice)
                reason = f"rejoined the period-{parent_period} branch"
                break
            if np.dot(d_new, d_prev) < 0:
                # passed through the junction with the parent (a pitchfork of the 2n map,
                # the parent's flip) onto the phase-shifted copy of this branch: end there
                end_point = junction = _locate_junction(prob, a, ds, d_prev, shift, opt)
                reason = (f"ended at a flip of the period-{parent_period} branch"
                          if end_point is not None else
                          f"passed a junction with the period-{parent_period} branch")
                break
            d_prev = d_new
        if opt.detect:
            tf = test_functions(pn.orbit.multipliers)
            for kind in (SADDLE_NODE, FLIP, HOPF):
                if tf[kind] != tf_prev[kind]:
                    try:
                        b = _locate(prob, a, ds, kind, opt, len(pts) - 1)
                    except ShootingError:
                        b = None
                    if b is not None:
                        bifs.append(b)
            tf_prev = tf
        if not (lo <= pn.orbit.lam <= hi):
            # end on the boundary; keep only the bifurcations inside the range
            reason = "left the parameter range"
            bifs = [b for b in bifs if lo <= b.orbit.lam <= hi]
            end_point = _at_bound(prob, a, pn, lo if pn.orbit.lam < lo else hi, opt)
            break
        prob.check(pn.orbit)
        pts.append(pn)
        if progress is not None:
            progress(pn.orbit.lam)
        if its <= opt.good_newton:
            ds = min(opt.ds_max, ds * 1.4)
        elif its >= opt.newton_max - 1:
            ds = max(opt.ds_min, ds * 0.6)
    if end_point is not None:
        pts.append(end_point)
    bifs.sort(key=lambda b: (b.index, b.orbit.lam))
    return ContinuationResult(pts, bifs, orbit.period_multiple, reason,
                              time.perf_counter() - t0, {"junction": junction})


def switch_branch_at_flip(family, flip: Bifurcation, *, ds=(0.005, 0.01, 0.02, 0.002, 0.001),
                          shooting: ShootingOptions | None = None,
                          options: ContinuationOptions | None = None, lam_range=None):
    """First orbit of the period-2n branch born at a flip, and its tangent.

    At a flip of the n-periodic orbit the 2n-period map has a pitchfork: the trivial branch
    (the n-periodic orbit, traversed twice) and a new branch leaving along ``(v, 0)``, with
    ``v`` the real eigenvector of the multiplier -1 (normalised to unit length). The
    predictor ``y* + ds v`` is corrected with the pseudo-arclength condition along
    ``(v, 0)``; the returned orbit is checked to differ from the n-periodic one and to lie
    within ``ds`` of the flip in the parameter (scaled), else the next ``ds`` is tried.

    Parameters
    ----------
    family : ParameterFamily
    flip : Bifurcation
        A located flip (``kind == "flip"``).
    ds : float or sequence of float
        Distance along v (normalised state units, Cr) of the first point; a sequence is
        tried in order until the corrector converges to a genuine period-2n orbit.
    lam_range : (float, float), optional
        Used only for the parameter scale (as in :func:`continue_orbit`).

    Returns
    -------
    (PeriodicOrbit, tangent)
        The period-2n orbit and the tangent to continue along (scaled unknowns, pointing
        away from the flip).

    Raises
    ------
    ShootingError
        If the corrector fails or returns to the n-periodic orbit.
    """
    if flip.kind != FLIP:
        raise ValueError(f"branch switching needs a flip, got {flip.kind!r}")
    opt = options or ContinuationOptions()
    sopt = shooting or ShootingOptions()
    orb = flip.orbit
    rng = lam_range if lam_range is not None else (orb.lam * 0.5, orb.lam * 1.5)
    s, hl = _scales(family, rng, opt)
    w, V = np.linalg.eig(orb.monodromy)
    k = int(np.argmin(np.abs(w + 1.0)))
    v = np.real(V[:, k])
    v /= np.linalg.norm(v)
    prob = _Problem(family, 2 * orb.period_multiple, sopt, s, hl)
    zstar = np.concatenate([orb.y0, [orb.lam / s]])
    tdir = np.concatenate([v, [0.0]])
    errors = []
    for d in np.atleast_1d(ds):
        try:
            z, J, M, res, its = _correct(prob, zstar + d * tdir, tdir, opt.tol, opt.newton_max + 5)
        except ShootingError as e:
            errors.append(f"ds = {d:g}: {e}")
            continue
        new = prob.orbit(z, M, res, check=False)
        # a genuine period-2n orbit: one n-period map does not return to the start
        f1 = FlowMap(family.model_id, family.kernel(new.lam), orb.T, sopt)(new.y0)
        sep = float(np.max(np.abs(f1 - new.y0)))
        if sep < 0.1 * d:
            errors.append(f"ds = {d:g}: returned to the period-{orb.period_multiple} orbit "
                          f"(|phi_nT(y) - y| = {sep:.2e})")
            continue
        if abs(new.lam - orb.lam) / s > d:
            # the branch leaves the flip tangentially to (v, 0): a corrector that moves lam
            # by more than ds has converged to another branch
            errors.append(f"ds = {d:g}: converged to a distant orbit (lam = {new.lam:.6g})")
            continue
        break
    else:
        raise ShootingError("branch switching failed: " + "; ".join(errors))
    prob.check(new)
    t = _tangent(J, z - zstar)
    return new, t
