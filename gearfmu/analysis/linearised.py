r"""Linearised five-DOF gear pair: static equilibrium, eight-coefficient bearings, eigenvalues.

The five-DOF model of eq. (18), ``M q'' + C q' + k(t, w) + f_b(q, q') = f(t)`` with
``q = (u1, v1, w, u2, v2)``, is linearised about its static equilibrium (paper section 3,
eqs. 19-20):

* mean mesh stiffness ``k0`` and damping ``c_g``, no transmission error, teeth in contact;
* each journal bearing replaced by its eight coefficients ``K_b, C_b`` (eq. 20) at the
  static journal position, evaluated at its own signed spin: ``+omega1`` for gear 1 and
  ``-omega1 R1/R2`` for gear 2 (the gears counter-rotate);
* the mass matrix of eq. (18) with row 5 = ``(0, -m, m, 0, m + m2)`` (docs/physics.md
  section 4: eliminating phi1, phi2 from eqs. 2, 3, 5, 6, 7 gives it; the printed eq. 17 has
  a sign slip).

Static equilibrium (time average of eq. 18)
-------------------------------------------
At a constant state the rates vanish and every periodic term averages to zero
(``<e''> = 0``, ``<k_g - k0> = 0`` with the constant deflection, unbalance forces rotate).
Row 3 of eq. (18) then gives the mean tooth load

.. math:: F = \langle f_g \rangle = m\,\big(R_1 \langle M_1\rangle / I_1
          + R_2 \langle M_2 \rangle / I_2\big),

which is ``M1/R1`` whenever ``M1/R1 = M2/R2`` (the steady state of eq. 27 with alpha = 0,
``M10 = M20``); normalised, ``F / (k0 Cr) = r1 M10 + r2 M20`` with ``r_i = m R_i^2 / I_i``,
``r1 + r2 = 1``. The mesh deflection is ``w = b + F/k0`` (drive-side contact, also taken for
``F = 0``) or ``-b + F/k0`` for ``F < 0``. Rows 1, 2, 4, 5 give the bearing restoring forces
``f_b1 = (0, m1 g - F)`` and ``f_b2 = (0, m2 g + F)`` (gravity along +y, the line of action;
with ``gravity_angle`` theta the weights are ``m_i g (sin theta, cos theta)``: ``f_b1 =
(m1 g sin theta, m1 g cos theta - F)`` and so on), i.e. the journals carry these loads in the sense of
:meth:`gearfmu.physics.bearing.JournalBearing.static_equilibrium`.

Eigenvalues and their reading
-----------------------------
The eigenvalues ``lambda`` of the first-order form ``A = [[0, I], [-M^-1 K, -M^-1 C]]`` are
normalised by omega0 (eq. 13). For each complex pair this module reports

.. math:: \omega_n = |\lambda| / \omega_0, \qquad \zeta = -\operatorname{Re}\lambda / |\lambda| ,

the "undamped natural frequency" and damping ratio of the factor
``s^2 + 2 zeta omega_n s + omega_n^2`` (the convention of MATLAB ``damp`` and ROSS). It is
chosen over the eigenvalues of ``(K, M)`` because the bearing stiffness is not symmetric (its
cross-coupled part is what destabilises the journal): ``det(K - w^2 M) = 0`` has complex
roots and no damping ratios to go with them. With this definition the frequency at the
onset of instability (``zeta = 0``) is exactly the frequency of the emerging whirl, which
is what the paper compares with ``Omega1/2`` (Fig. 5). Real eigenvalues (overdamped film
modes, common in the heavily loaded driven-gear bearing) have no frequency; they are kept
in :attr:`CampbellResult.eigenvalues` and in the stability measure ``growth = max Re
lambda``, not in the frequency columns.

References
----------
S. Theodossiades, S. Natsiavas, J. Sound Vib. 243(4) (2001) 721-745: eqs. (13), (15)-(20),
section 5 (Fig. 5: natural frequencies and damping ratios; Fig. 7: decoupled gears).
D. Childs, H. Moes, H. van Leeuwen, ASME J. Lubr. Technol. 99 (1977): the eight
coefficients of the finite-length impedance bearing.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from gearfmu.physics.bearing import JournalBearing
from gearfmu.errors import ParameterError
from gearfmu.models.gearpair import LinearBearing
from gearfmu.physics.params import GearPairParams, TorqueLaw

__all__ = ["StaticEquilibrium", "LinearModel", "CampbellResult", "static_equilibrium",
           "mean_tooth_force", "mass_matrix", "linear_model", "linear_bearings", "campbell",
           "onset_speed", "half_speed_crossing", "modes_from_eigenvalues", "OnsetWarning"]

#: eigenvalues with |Im| below this fraction of |lambda| count as real (overdamped)
REAL_TOL = 1e-9


class OnsetWarning(UserWarning):
    """The equilibrium is already unstable at the lower end of the searched speed range."""


def _mean_torque(law: TorqueLaw, omega: float) -> float:
    """Time average [N m] of a :class:`~gearfmu.physics.params.TorqueLaw` at constant speed omega:
    the harmonics average to zero unless their frequency (nu, k) is zero."""
    m = law.M0 + law.c1 * omega + law.c2 * omega * omega
    if law.nu == 0.0:
        m += law.A_t
    if law.k == 0.0:
        m += law.A_phi
    return m


def mean_tooth_force(params: GearPairParams, omega1: float) -> float:
    """Mean mesh force F = m (R1 <M1>/I1 + R2 <M2>/I2) [N] at speed omega1 [rad/s]
    (time average of row 3 of eq. 18; F(t) after eq. 15)."""
    P = params
    omega2 = omega1 / P.gear_ratio
    return P.m * (P.R1 * _mean_torque(P.M1, omega1) / P.I1 + P.R2 * _mean_torque(P.M2, omega2) / P.I2)


@dataclass(frozen=True)
class StaticEquilibrium:
    """Static equilibrium of eq. (18) at constant speed (SI).

    Attributes
    ----------
    Omega1 : float
        Normalised speed omega1 / omega0.
    omega1 : float
        Speed of gear 1 [rad/s].
    spins : (float, float)
        Signed journal spins [rad/s]: (+omega1, -omega1 R1/R2).
    tooth_force : float
        Mean mesh force F [N].
    loads : ((float, float), (float, float))
        External loads on the journals [N]: (0, m1 g - F), (0, m2 g + F) (plus the x parts
        m_i g sin theta of weights at ``gravity_angle`` theta).
    journals : ((float, float), (float, float))
        Static journal-centre positions (x, y) [m].
    w : float
        Static mesh deflection (dynamic transmission error) [m].
    """

    Omega1: float
    omega1: float
    spins: tuple
    tooth_force: float
    loads: tuple
    journals: tuple
    w: float

    @property
    def eccentricities(self):
        """Eccentricity ratios of the two journals [-]."""
        return tuple(math.hypot(*j) for j in self.journals)

    def state(self) -> np.ndarray:
        """SI state of :class:`~gearfmu.models.gearpair.GearPair5` (u1, v1, w, u2, v2, rates = 0)."""
        (x1, y1), (x2, y2) = self.journals
        return np.array([x1, y1, self.w, x2, y2, 0, 0, 0, 0, 0], dtype=float)


def _bearing(params: GearPairParams) -> JournalBearing:
    return JournalBearing(params.length, params.diameter, params.clearance, params.viscosity,
                          model=params.bearing_model)


def static_equilibrium(params: GearPairParams, Omega1: float) -> StaticEquilibrium:
    """Static equilibrium of the five-DOF model at normalised speed Omega1 (see module notes).

    Parameters
    ----------
    params : GearPairParams
    Omega1 : float
        omega1 / omega0, > 0.

    Returns
    -------
    StaticEquilibrium

    Raises
    ------
    ParameterError
        ``Omega1 <= 0`` (a bearing that does not spin carries no steady load) or a load the
        film cannot carry.
    """
    if not (math.isfinite(Omega1) and Omega1 > 0):
        raise ParameterError("Omega1", Omega1, "> 0")
    P = params
    omega1 = Omega1 * P.omega0
    spins = (omega1, -omega1 / P.gear_ratio)
    F = mean_tooth_force(P, omega1)
    (gx1, gy1), (gx2, gy2) = P.weights
    loads = ((gx1, gy1 - F), (gx2, gy2 + F))
    brg = _bearing(P)
    journals = tuple(brg.static_equilibrium(ld, s) for ld, s in zip(loads, spins))
    w = (P.backlash + F / P.k0) if F >= 0 else (-P.backlash + F / P.k0)
    return StaticEquilibrium(float(Omega1), omega1, spins, F, loads, journals, w)


def mass_matrix(params: GearPairParams) -> np.ndarray:
    """Mass matrix of eq. (18) [kg], coordinates (u1, v1, w, u2, v2), row 5 corrected to
    (0, -m, m, 0, m + m2) (docs/physics.md section 4)."""
    P = params
    m, m1, m2 = P.m, P.m1, P.m2
    return np.array([[m1, 0.0, 0.0, 0.0, 0.0],
                     [0.0, m1 + m, -m, 0.0, -m],
                     [0.0, -m, m, 0.0, m],
                     [0.0, 0.0, 0.0, m2, 0.0],
                     [0.0, -m, m, 0.0, m + m2]])


def linear_bearings(params: GearPairParams, eq: StaticEquilibrium):
    """The two eight-coefficient bearings (eq. 20) at the equilibrium ``eq``, as
    :class:`~gearfmu.models.gearpair.LinearBearing` (restoring force ``F0 + K (x - x0) + C x'``)."""
    brg = _bearing(params)
    out = []
    for (x, y), s, ld in zip(eq.journals, eq.spins, eq.loads):
        Kb, Cb = brg.coefficients(x, y, s)
        out.append(LinearBearing(K=Kb, C=Cb, x0=(x, y), F0=tuple(ld)))
    return tuple(out)


@dataclass(frozen=True)
class LinearModel:
    """Linearised eq. (18): ``M q'' + C q' + K q = 0`` about ``eq`` [SI], q = (u1, v1, w, u2, v2)."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    eq: StaticEquilibrium
    bearings: tuple
    omega0: float

    def first_order(self) -> np.ndarray:
        """A = [[0, I], [-M^-1 K, -M^-1 C]] [1/s] for the state (q, q')."""
        n = self.M.shape[0]
        Minv = np.linalg.inv(self.M)
        return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ self.K, -Minv @ self.C]])

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of :meth:`first_order` normalised by omega0, sorted by |lambda|."""
        lam = np.linalg.eigvals(self.first_order()) / self.omega0
        return lam[np.lexsort((lam.imag, np.abs(lam)))]


def linear_model(params: GearPairParams, Omega1: float, *, decoupled: bool = False,
                 eq: StaticEquilibrium | None = None) -> LinearModel:
    """Linearised five-DOF model at normalised speed Omega1 (eqs. 18-20).

    Parameters
    ----------
    decoupled : bool
        Set ``k_g = c_g = 0`` (paper Fig. 7): the gears move independently, each a mass m_i
        on its bearing (the w coordinate becomes a free rigid-body motion with two zero
        eigenvalues). The bearing coefficients stay those of the coupled, loaded equilibrium.
    eq : StaticEquilibrium, optional
        Reuse an equilibrium already computed at Omega1.
    """
    P = params
    eq = static_equilibrium(P, Omega1) if eq is None else eq
    lbs = linear_bearings(P, eq)
    K = np.zeros((5, 5))
    C = np.zeros((5, 5))
    if not decoupled:
        K[2, 2] = P.k0
        C[2, 2] = P.c_g
    for lb, idx in zip(lbs, ([0, 1], [3, 4])):
        K[np.ix_(idx, idx)] += lb.K
        C[np.ix_(idx, idx)] += lb.C
    return LinearModel(mass_matrix(P), C, K, eq, lbs, P.omega0)


def modes_from_eigenvalues(lam: np.ndarray):
    """Natural frequencies and damping ratios of the complex pairs (see module notes).

    Parameters
    ----------
    lam : complex array
        Eigenvalues (normalised).

    Returns
    -------
    freq, zeta : arrays
        omega_n = |lambda| and zeta = -Re lambda / |lambda| of each eigenvalue with Im > 0,
        sorted by omega_n.
    real : array
        The real eigenvalues (overdamped; zero eigenvalues of a free coordinate included).
    """
    lam = np.asarray(lam, dtype=complex)
    mag = np.abs(lam)
    cplx = np.abs(lam.imag) > REAL_TOL * np.maximum(mag, 1e-300)
    up = lam[cplx & (lam.imag > 0)]
    freq = np.abs(up)
    order = np.argsort(freq)
    freq = freq[order]
    zeta = -up.real[order] / freq
    return freq, zeta, np.sort(lam[~cplx].real)


@dataclass
class CampbellResult:
    """Eigenvalues of the linearised model versus speed (paper Figs. 5, 7).

    Attributes
    ----------
    Omega1 : (n,) array
        Normalised speeds.
    freq, zeta : (n, k) arrays
        Natural frequencies omega_n / omega0 and damping ratios of the oscillatory modes,
        lowest first at each speed; NaN where fewer than k modes are oscillatory.
    eigenvalues : (n, 10) complex array
        All eigenvalues lambda / omega0 (decoupled: the eight of the two gears, the two zero
        eigenvalues of the free w coordinate dropped).
    growth : (n,) array
        max Re lambda / omega0 (> 0: the equilibrium is unstable).
    gear : (n, k) int array or None
        Decoupled only: 1 or 2, the gear each mode belongs to (0 for padding).
    decoupled : bool
    params : GearPairParams
    """

    Omega1: np.ndarray
    freq: np.ndarray
    zeta: np.ndarray
    eigenvalues: np.ndarray
    growth: np.ndarray
    decoupled: bool
    params: GearPairParams
    gear: np.ndarray | None = None
    equilibria: list = field(default_factory=list, repr=False)

    @property
    def n_modes(self) -> int:
        return self.freq.shape[1]

    def columns(self) -> dict:
        """CSV columns: ``Omega1``, then ``freq_1, zeta_1, freq_2, zeta_2, ...`` (lowest first);
        decoupled results add ``gear_k`` after each pair."""
        cols = {"Omega1": self.Omega1}
        for k in range(self.n_modes):
            cols[f"freq_{k + 1}"] = self.freq[:, k]
            cols[f"zeta_{k + 1}"] = self.zeta[:, k]
            if self.gear is not None:
                cols[f"gear_{k + 1}"] = self.gear[:, k]
        return cols

    def to_csv(self, path) -> None:
        cols = self.columns()
        from gearfmu.atomicio import atomic_open
        with atomic_open(path, "w") as fh:
            np.savetxt(fh, np.column_stack(list(cols.values())), delimiter=",",
                       header=",".join(cols), comments="", fmt="%.12g")


def _pad(rows, k):
    out = np.full((len(rows), k), np.nan)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def campbell(params: GearPairParams, Omega1_values, *, decoupled: bool = False) -> CampbellResult:
    """Natural frequencies and damping ratios of the linearised model versus speed.

    Parameters
    ----------
    params : GearPairParams
    Omega1_values : array_like
        Normalised speeds omega1 / omega0 (> 0).
    decoupled : bool
        Gears decoupled, ``k_g = c_g = 0`` (paper Fig. 7(a), broken and dashed curves): each
        gear's two bearing modes, labelled in :attr:`CampbellResult.gear`.

    Returns
    -------
    CampbellResult

    Examples
    --------
    >>> from gearfmu.physics.params import GearPairParams
    >>> r = campbell(GearPairParams(), [0.05, 0.1])
    >>> bool(r.growth[0] < 0 < r.growth[1])     # the onset lies in between (~0.073)
    True
    """
    Om = np.asarray(Omega1_values, dtype=float).ravel()
    freqs, zetas, lams, growth, gears, eqs = [], [], [], [], [], []
    for O in Om:
        lm = linear_model(params, float(O), decoupled=decoupled)
        eqs.append(lm.eq)
        if not decoupled:
            lam = lm.eigenvalues()
            f, z, _ = modes_from_eigenvalues(lam)
            freqs.append(f)
            zetas.append(z)
            lams.append(lam)
            growth.append(lam.real.max())
            continue
        # each gear alone: m_i q'' + C_b q' + K_b q = 0 (the exact decoupled system)
        fl, zl, gl, ll = [], [], [], []
        for gi, (lb, mi) in enumerate(zip(lm.bearings, (params.m1, params.m2)), start=1):
            A = np.block([[np.zeros((2, 2)), np.eye(2)], [-lb.K / mi, -lb.C / mi]])
            lam = np.linalg.eigvals(A) / params.omega0
            f, z, _ = modes_from_eigenvalues(lam)
            fl.extend(f)
            zl.extend(z)
            gl.extend([gi] * len(f))
            ll.extend(lam)
        order = np.argsort(fl)
        freqs.append(np.asarray(fl)[order])
        zetas.append(np.asarray(zl)[order])
        gears.append(np.asarray(gl)[order])
        ll = np.asarray(ll)
        lams.append(ll[np.lexsort((ll.imag, np.abs(ll)))])
        growth.append(ll.real.max())
    k = max((len(f) for f in freqs), default=0)
    gear = None
    if decoupled:
        gear = np.zeros((len(Om), k), dtype=int)
        for i, g in enumerate(gears):
            gear[i, : len(g)] = g
    return CampbellResult(Om, _pad(freqs, k), _pad(zetas, k), np.array(lams), np.array(growth),
                          decoupled, params, gear, eqs)


def _growth(params, Omega1, decoupled):
    return campbell(params, [Omega1], decoupled=decoupled).growth[0]


def onset_speed(params: GearPairParams, bracket=(0.005, 1.0), *, n_scan: int = 60,
                decoupled: bool = False, xtol: float = 1e-10) -> float | None:
    """Lowest speed Omega1 in ``bracket`` where the linearised equilibrium loses stability.

    The stability measure is ``g(Omega1) = max Re lambda`` (a damping ratio turning negative
    is a complex pair crossing into Re > 0; a real eigenvalue crossing zero counts too). It is
    scanned on ``n_scan`` equally spaced speeds, and the first sign change from negative to
    positive is located with :func:`scipy.optimize.brentq` to ``xtol``.

    Parameters
    ----------
    params : GearPairParams
    bracket : (float, float)
        Speed range searched, 0 < lo < hi.
    n_scan : int
        Scan points (a stable window narrower than the spacing can be missed).
    decoupled : bool
        Gears decoupled (k_g = c_g = 0).
    xtol : float
        Absolute tolerance on Omega1.

    Returns
    -------
    float or None
        The onset speed; None if the equilibrium is stable throughout the range. If it is
        already unstable at ``bracket[0]``, returns ``bracket[0]`` with an :class:`OnsetWarning`
        (e.g. at M20 = 0.0163, where the pinion bearing carries no load and the unloaded
        journal is unstable at every speed).
    """
    lo, hi = map(float, bracket)
    if not (0 < lo < hi):
        raise ParameterError("bracket", bracket, "0 < lo < hi")
    grid = np.linspace(lo, hi, int(n_scan))
    prev = _growth(params, grid[0], decoupled)
    if prev >= 0:
        warnings.warn(f"the linearised equilibrium is already unstable at Omega1 = {lo:g} "
                      f"(max Re lambda = {prev:.3g})", OnsetWarning, stacklevel=2)
        return lo
    for a, b in zip(grid[:-1], grid[1:]):
        gb = _growth(params, b, decoupled)
        if gb >= 0:
            return float(optimize.brentq(lambda O: _growth(params, O, decoupled), a, b, xtol=xtol))
        prev = gb
    return None


def half_speed_crossing(params: GearPairParams, bracket=(0.005, 1.0), *, n_scan: int = 60,
                        xtol: float = 1e-10) -> float | None:
    """Speed where the lowest natural frequency equals Omega1/2 (the paper's reading of
    Fig. 5(a): the broken line Omega = Omega1/2 crossing the lowest curve), or None."""
    lo, hi = map(float, bracket)

    def f(O):
        return campbell(params, [O]).freq[0, 0] - 0.5 * O

    grid = np.linspace(lo, hi, int(n_scan))
    fa = f(grid[0])
    for a, b in zip(grid[:-1], grid[1:]):
        fb = f(b)
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb <= 0:
            return float(optimize.brentq(f, a, b, xtol=xtol))
        fa = fb
    return None
