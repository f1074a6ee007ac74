"""Shaft finite elements (gearfmu.physics.train.shaft): exactness against closed forms.

Exactness / convergence (tight, closed forms of beam and torsion theory):
* uniform free-free and pinned-pinned Euler-Bernoulli bending (rotary inertia and shear off)
  and fixed-free / free-free torsion: the FE frequencies converge to the closed forms at the
  theoretical rates (h^4 for cubic Hermite bending with consistent mass, h^2 for linear torsion);
* a thick pinned-pinned Timoshenko beam against the Timoshenko frequency equation;
* the gyroscopic matrix: an overhung disk on a massless cantilever (the static flexibility of
  cubic elements is exact, so the FE whirl frequencies equal the closed form to rounding) and
  the distributed shaft gyroscopics of a spinning pinned-pinned Rayleigh beam;
* structure of eq. (21): K and M block diagonal per plane, G skew and coupling the planes only;
  the consistent gravity load carries the total weight.
"""
import math

import numpy as np
from scipy import linalg

from gearfmu.physics.train.shaft import STEEL, Disk, Material, Segment, ShaftModel, TrainGeometry, shear_coefficient
from gearfmu.physics.params import GearPairParams

L = 1.0
D = 0.05
A = math.pi * D ** 2 / 4
I = math.pi * D ** 4 / 64
J = 2 * I
E, G, RHO = STEEL.E, STEEL.G, STEEL.rho
C_B = math.sqrt(E * I / (RHO * A))


def _eigs(K, M, keep):
    keep = np.asarray(keep)
    lam = linalg.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(np.clip(lam, 0, None))


def _rate(errs):
    """Observed convergence rates of errors at successively halved element sizes."""
    e = np.asarray(errs)
    return np.log2(e[:-1] / e[1:])


def _model(ne, **kw):
    return ShaftModel([Segment(L, D, n_elements=ne)], **kw)


def _xz(s):
    return np.arange(2 * s.n_nodes)


def test_pinned_pinned_bending_converges_at_rate_4():
    """omega_n = (n pi / L)^2 sqrt(EI / rho A); relative error ~ h^4."""
    exact = np.array([(k * math.pi / L) ** 2 * C_B for k in (1, 2, 3)])
    errs = []
    for ne in (4, 8, 16, 32):
        s = _model(ne, shear=False, rotary_inertia=False)
        keep = [i for i in _xz(s) if i not in (s.dof(0, "x"), s.dof(ne, "x"))]
        errs.append(np.abs(_eigs(s.K, s.M, keep)[:3] / exact - 1))
    errs = np.array(errs)
    assert errs[-1].max() < 1e-5
    rates = _rate(errs[:, 2])             # third mode: asymptotic over the whole range
    assert np.all((rates > 3.7) & (rates < 4.3)), rates


def test_free_free_bending_converges_at_rate_4():
    """cos(bL) cosh(bL) = 1: bL = 4.7300407, 7.8532046, 10.9956078; two rigid-body modes."""
    bl = np.array([4.730040745, 7.853204624, 10.99560784])
    exact = bl ** 2 * C_B / L ** 2
    errs = []
    for ne in (4, 8, 16, 32):
        s = _model(ne, shear=False, rotary_inertia=False)
        om = _eigs(s.K, s.M, _xz(s))
        assert om[1] < 1e-4 * exact[0]            # translation and rotation are free
        errs.append(np.abs(om[2:5] / exact - 1))
    errs = np.array(errs)
    assert errs[-1].max() < 2e-5
    rates = _rate(errs[:, 1])[1:]         # 4 -> 8 elements is pre-asymptotic for mode 2
    assert np.all((rates > 3.8) & (rates < 4.2)), rates


def test_torsion_fixed_free_and_free_free_converge_at_rate_2():
    """Fixed-free: omega_n = (2n - 1) pi / (2L) sqrt(G/rho); free-free: n pi / L sqrt(G/rho)."""
    c = math.sqrt(G / RHO)
    ff_exact = np.array([(2 * k - 1) * math.pi / (2 * L) * c for k in (1, 2)])
    fr_exact = np.array([k * math.pi / L * c for k in (1, 2)])
    e_ff, e_fr = [], []
    for ne in (8, 16, 32, 64):
        s = _model(ne)
        tz = np.arange(4 * s.n_nodes, 5 * s.n_nodes)
        e_ff.append(np.abs(_eigs(s.K, s.M, tz[1:])[:2] / ff_exact - 1))
        om = _eigs(s.K, s.M, tz)
        assert om[0] < 1e-6 * fr_exact[0]
        e_fr.append(np.abs(om[1:3] / fr_exact - 1))
    for errs in (np.array(e_ff), np.array(e_fr)):
        assert errs[-1].max() < 1e-3
        rates = _rate(errs[:, 1])
        assert np.all((rates > 1.9) & (rates < 2.1)), rates


def _timoshenko_pp(k, kappa, d):
    """Lower root of the Timoshenko frequency equation of a pinned-pinned beam, wavenumber k:
    (kGA k^2 - rho A w^2)(EI k^2 + kGA - rho I w^2) = (kGA k)^2."""
    a_ = math.pi * d ** 2 / 4
    i_ = math.pi * d ** 4 / 64
    kga = kappa * G * a_
    # quadratic in w^2: (rho A)(rho I) w^4 - [rho A (EI k^2 + kGA) + rho I kGA k^2] w^2 + EI kGA k^4 = 0
    qa = RHO * a_ * RHO * i_
    qb = -(RHO * a_ * (E * i_ * k * k + kga) + RHO * i_ * kga * k * k)
    qc = E * i_ * kga * k ** 4
    w2 = (-qb - math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    return math.sqrt(w2)


def test_timoshenko_thick_pinned_pinned_beam():
    """A thick beam (L/d = 4): Timoshenko elements converge to the Timoshenko frequency
    equation at h^2 (the consistent mass of the interdependent interpolation), the
    Richardson-extrapolated value equals it to 5e-7, while Euler-Bernoulli is 7 % too stiff."""
    d = 0.25
    kappa = shear_coefficient(STEEL.nu)
    exact = np.array([_timoshenko_pp(n * math.pi / L, kappa, d) for n in (1, 2)])
    eb = (math.pi / L) ** 2 * math.sqrt(E * (math.pi * d ** 4 / 64) / (RHO * math.pi * d ** 2 / 4))
    errs = []
    for ne in (8, 16, 32, 64):
        s = ShaftModel([Segment(L, d, n_elements=ne)], shear=True, rotary_inertia=True)
        keep = [i for i in _xz(s) if i not in (s.dof(0, "x"), s.dof(ne, "x"))]
        errs.append(_eigs(s.K, s.M, keep)[:2] / exact - 1)
    errs = np.array(errs)
    assert np.all(errs > 0) and errs[-1].max() < 2e-4          # upper bounds, converging
    rates = _rate(errs[:, 1])
    assert np.all((rates > 1.95) & (rates < 2.05)), rates
    richardson = (4 * errs[-1] - errs[-2]) / 3
    assert np.abs(richardson).max() < 5e-7          # 1000x below the raw error
    assert eb / exact[0] - 1 > 0.05                  # shear + rotary inertia matter here


def _whirl_state_matrix(M, C, K):
    n = M.shape[0]
    Mi = linalg.inv(M)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])


def test_gyroscopic_overhung_disk_forward_backward_whirl():
    """Disk (m, Id, Ip) at the tip of a massless clamped shaft of stiffness matrix k (the
    cantilever's exact 2x2 stiffness). Forward whirl (x = cos wt, y = sin wt) solves
    det([[k11 - m w^2, k12], [k12, k22 - Id w^2 + Ip Omega w]]) = 0, backward with -Ip Omega w.
    The FE model (rho = 0, cubic elements: exact statics) gives the same frequencies."""
    Ls, ds = 0.4, 0.03
    mat = Material(E=E, nu=0.3, rho=0.0)
    m, Id, Ip = 10.0, 0.05, 0.2
    Omega = 800.0
    s = ShaftModel([Segment(Ls, ds, material=mat, n_elements=4)], [Disk(4, m, Id, Ip)],
                   shear=False)
    clamp = [s.dof(0, c) for c in ("x", "ty", "y", "tx", "tz")]
    free = np.setdiff1d(np.arange(s.n_dof), clamp + [s.dof(i, "tz") for i in range(5)])
    # static condensation onto the disk DOFs (the shaft is massless)
    Kf = s.K[np.ix_(free, free)]
    tip = [list(free).index(s.dof(4, c)) for c in ("x", "ty", "y", "tx")]
    Kc = linalg.inv(linalg.inv(Kf)[np.ix_(tip, tip)])
    Mc = s.M[np.ix_(*(2 * [[s.dof(4, c) for c in ("x", "ty", "y", "tx")]]))]
    Gc = s.G[np.ix_(*(2 * [[s.dof(4, c) for c in ("x", "ty", "y", "tx")]]))]
    lam = linalg.eigvals(_whirl_state_matrix(Mc, Omega * Gc, Kc))
    fe = np.sort(lam.imag[lam.imag > 0])
    ei = E * math.pi * ds ** 4 / 64
    k11, k12, k22 = 12 * ei / Ls ** 3, -6 * ei / Ls ** 2, 4 * ei / Ls
    closed = []
    for sgn in (+1, -1):      # forward, backward
        # (k11 - m w^2)(k22 - Id w^2 + sgn Ip Omega w) - k12^2 = 0 : quartic in w
        poly = np.polymul([-m, 0, k11], [-Id, sgn * Ip * Omega, k22]) - np.array([0, 0, 0, 0, k12 ** 2])
        r = np.roots(poly)
        closed += [x.real for x in r if abs(x.imag) < 1e-9 and x.real > 0]
    closed = np.sort(closed)
    assert np.allclose(fe, closed, rtol=1e-10)
    # the split is the gyroscopic one: forward whirl above, backward below the Omega = 0 value
    lam0 = linalg.eigvals(_whirl_state_matrix(Mc, 0 * Gc, Kc))
    f0 = np.sort(lam0.imag[lam0.imag > 0])
    assert fe[0] < f0[0] < fe[1] and fe[2] < f0[2] < fe[3]


def test_gyroscopic_spinning_pinned_pinned_rayleigh_beam():
    """Rayleigh beam (rotary inertia, no shear) spinning at Omega, pinned-pinned, wavenumber
    k = pi/L: forward/backward whirl solve (rho A + rho I k^2) w^2 -/+ rho Ip Omega k^2 w
    = EI k^4 (the distributed version of the disk's +/- Ip Omega w)."""
    Omega = 3000.0
    k = math.pi / L
    a2 = RHO * A + RHO * I * k * k
    b = RHO * J * Omega * k * k
    c = E * I * k ** 4
    fwd = (b + math.sqrt(b * b + 4 * a2 * c)) / (2 * a2)
    bwd = (-b + math.sqrt(b * b + 4 * a2 * c)) / (2 * a2)
    errs = []
    for ne in (8, 16, 32):
        s = _model(ne, shear=False, rotary_inertia=True)
        pins = [s.dof(0, "x"), s.dof(0, "y"), s.dof(ne, "x"), s.dof(ne, "y")]
        lat = [i for i in range(4 * s.n_nodes) if i not in pins]
        ix = np.ix_(lat, lat)
        lam = linalg.eigvals(_whirl_state_matrix(s.M[ix], Omega * s.G[ix], s.K[ix]))
        w = np.sort(lam.imag[lam.imag > 0])[:2]
        errs.append(np.abs(w / np.array([bwd, fwd]) - 1))
    assert errs[-1].max() < 1e-6
    assert fwd / bwd - 1 > 0.01                     # the split is resolved, not noise
    assert errs[0].max() / errs[-1].max() > 100     # converging (h^4)


def test_matrix_structure_eq21_and_gravity():
    """K and M block diagonal per plane (eq. 21), G skew-symmetric and coupling only the two
    bending planes; consistent gravity carries the total weight; torsion rigid rotation and
    rigid tilts cost no strain energy (free-free)."""
    g = TrainGeometry()
    s = g.component_A(GearPairParams())
    nn = s.n_nodes
    blocks = [slice(0, 2 * nn), slice(2 * nn, 4 * nn), slice(4 * nn, 5 * nn)]
    for Mx in (s.K, s.M):
        for i, bi in enumerate(blocks):
            for j, bj in enumerate(blocks):
                if i != j:
                    assert np.all(Mx[bi, bj] == 0.0)
    assert np.allclose(s.G, -s.G.T)
    assert np.all(s.G[blocks[2], :] == 0.0)
    assert np.all(s.G[blocks[0], blocks[0]] == 0.0) and np.all(s.G[blocks[1], blocks[1]] == 0.0)
    mass = float(np.sum(s.M[np.ix_(range(0, 2 * nn, 2), range(0, 2 * nn, 2))]))
    assert math.isclose(float(np.sum(s.gravity(9.81))), 9.81 * mass, rel_tol=1e-12)
    P = GearPairParams()
    shaft_mass = RHO * math.pi / 4 * (g.d_A ** 2 * g.span_A + g.d_journal ** 2 * g.overhang_A)
    assert math.isclose(mass, shaft_mass + P.m1 + g.motor_mass, rel_tol=1e-12)
    assert np.linalg.norm(s.K @ s.rotation()) < 1e-9 * np.linalg.norm(s.K)


def test_element_matrices_symmetric_and_kappa():
    """Cowper's kappa for a solid circular section, 6(1+nu)/(7+6nu)."""
    assert math.isclose(shear_coefficient(0.3), 6 * 1.3 / 8.8, rel_tol=1e-15)
    s = _model(3)
    assert np.allclose(s.K, s.K.T) and np.allclose(s.M, s.M.T)
    assert np.all(np.linalg.eigvalsh(s.M) > 0)
