"""Radau IIA (order 5, RADAU5 after Hairer & Wanner II sec. IV.8): the stiff integrator.

Expected values: closed-form solutions of linear stiff problems (y' = A y; Prothero-Robinson),
the method's theoretical orders, an independent LU (numpy/LAPACK) for the linear algebra,
and DOP853 (an independent explicit method, order 8) at tight tolerance on the gear pair
and the flexible trains. Each tolerance says where it comes from.
"""
import math

import numpy as np
import pytest

from gearfmu.errors import ParameterError
from gearfmu.integrate import Integrator, resolve_method
from gearfmu.integrate import _radau5_coefficients as co
from gearfmu.integrate import _radau5_linalg as la
from gearfmu.integrate import radau5
from gearfmu.models.gearpair import GearPair6
from gearfmu.physics.linear import pack_linear
from gearfmu.physics.params import GearPairParams
from gearfmu.physics.rhs import GEARPAIR6, LINEAR, TRAIN

# y' = A y, eigenvalues -1 and -1e4 (stiffness ratio 1e4), eigenvectors not orthogonal
V2 = np.array([[1.0, 1.0], [1.0, -2.0]])
L2 = np.array([-1.0, -1e4])
A2 = V2 @ np.diag(L2) @ np.linalg.inv(V2)
Y2 = np.array([1.0, 0.5])


def exact2(t):
    return V2 @ (np.exp(L2 * t) * np.linalg.solve(V2, Y2))


def _lin(A, y0, **kw):
    kw.setdefault("method", "radau5")
    return Integrator(LINEAR, pack_linear(A), np.array(y0, float), 0.0, **kw)


# ----------------------------------------------------------------------------- coefficients
def test_transformation_block_diagonalises_inverse_A():
    """T^-1 A^-1 T = [[gamma, 0, 0], [0, alpha, -beta], [0, beta, alpha]] (HW II eq. IV.8.18)
    to roundoff (1e-14 on entries of size ~4), with gamma and alpha +- i beta the closed
    forms of RADAU5: gamma = 30 / (6 + 81^(1/3) - 9^(1/3)), alpha + i beta = 1 / mu with
    mu = (12 - 81^(1/3) + 9^(1/3)) / 60 + i (81^(1/3) + 9^(1/3)) sqrt 3 / 60."""
    M = co.TI @ np.linalg.inv(co.A) @ co.T
    np.testing.assert_allclose(M, co.LAMBDA, atol=1e-14 * 4)
    c81, c9 = 81 ** (1 / 3), 9 ** (1 / 3)
    assert co.GAMMA == pytest.approx(30 / (6 + c81 - c9), rel=1e-14)
    mu = complex((12 - c81 + c9) / 60, (c81 + c9) * math.sqrt(3) / 60)
    lam = 1 / mu
    assert co.ALPHA == pytest.approx(lam.real, rel=1e-14)
    assert co.BETA == pytest.approx(-lam.imag, rel=1e-14)


def test_root_is_the_real_root():
    """_root (Newton, arithmetic only) equals x ** (1/k) to a few ulp (2e-15: x ** (1/k) is
    itself rounded twice) over 40 decades; it only feeds step-size heuristics."""
    for x in np.geomspace(1e-20, 1e20, 57):
        for k in (3, 4, 5, 8):
            assert radau5._root(x, k) == pytest.approx(x ** (1 / k), rel=2e-15)


# ----------------------------------------------------------------------------- linear algebra
def test_lu_solves_equal_lapack():
    """The real and complex LU solves and the second-order reduction against numpy.linalg
    (LAPACK): relative error within 1e-12 (cond ~ 1e2 of these matrices times 1e-14)."""
    rng = np.random.default_rng(7)
    for n in (2, 6, 26):
        J = rng.normal(size=(n, n))
        S0, S1 = la.structure_array(n, False), la.structure_array(n, True)   # dense path
        fr, fi = 2.5, 3.1
        r = rng.normal(size=n)
        E = np.empty((n, n))
        ip = np.empty(n, dtype=np.int64)
        assert la.decomp_real(J, n, False, fr, E, ip, S0) == 0
        x = r.copy()
        la.solve_real(E, ip, J, n, False, fr, x, np.empty(n), S0)
        ref = np.linalg.solve(fr * np.eye(n) - J, r)
        assert np.abs(x - ref).max() < 1e-12 * np.abs(ref).max()
        Er, Ei = np.empty((n, n)), np.empty((n, n))
        assert la.decomp_complex(J, n, False, fr, fi, Er, Ei, ip, S0) == 0
        ri = rng.normal(size=n)
        xr, xi = r.copy(), ri.copy()
        la.solve_complex(Er, Ei, ip, J, n, False, fr, fi, xr, xi, np.empty(n), np.empty(n), S0)
        refc = np.linalg.solve((fr + 1j * fi) * np.eye(n) - J, r + 1j * ri)
        assert np.abs(xr + 1j * xi - refc).max() < 1e-12 * np.abs(refc).max()
        # second-order structure J = [[0, I], [Jx, Jv]] reduced to n/2 unknowns
        m = n // 2
        Jso = np.zeros((n, n))
        Jso[:m, m:] = np.eye(m)
        Jso[m:] = rng.normal(size=(m, n))
        Es = np.empty((m, m))
        ips = np.empty(m, dtype=np.int64)
        assert la.decomp_real(Jso, n, True, fr, Es, ips, S1) == 0
        x = r.copy()
        la.solve_real(Es, ips, Jso, n, True, fr, x, np.empty(m), S1)
        ref = np.linalg.solve(fr * np.eye(n) - Jso, r)
        assert np.abs(x - ref).max() < 1e-12 * np.abs(ref).max()
        Esr, Esi = np.empty((m, m)), np.empty((m, m))
        assert la.decomp_complex(Jso, n, True, fr, fi, Esr, Esi, ips, S1) == 0
        xr, xi = r.copy(), ri.copy()
        la.solve_complex(Esr, Esi, ips, Jso, n, True, fr, fi, xr, xi, np.empty(m), np.empty(m), S1)
        refc = np.linalg.solve((fr + 1j * fi) * np.eye(n) - Jso, r + 1j * ri)
        assert np.abs(xr + 1j * xi - refc).max() < 1e-12 * np.abs(refc).max()


def _sparse_second_order(rng, m, density):
    """A second-order Jacobian [[0, I], [Jx, Jv]] with sparse Jx, Jv (a strong diagonal in
    Jv, so that the natural order passes the pivot test at moderate shifts)."""
    n = 2 * m
    J = np.zeros((n, n))
    J[:m, m:] = np.eye(m)
    for blk in (slice(0, m), slice(m, n)):
        B = rng.normal(size=(m, m)) * (rng.random((m, m)) < density)
        J[m:, blk] = B
    J[m:, m:] -= 4.0 * np.eye(m)
    return J


def test_sparse_path_solves_equal_lapack():
    """The sparse path (no interchanges over the recorded fill pattern, reciprocal pivots in
    the solves) against numpy.linalg (LAPACK) for the real and the complex Newton matrix of a
    sparse second-order Jacobian (m = 26, 5 % of Jx and of Jv non-zero; the reduced train
    has 28 % in a block structure that fills less): relative error within 1e-12, and both
    factorisations took the sparse path."""
    rng = np.random.default_rng(11)
    m = 26
    n = 2 * m
    J = _sparse_second_order(rng, m, 0.05)
    S = la.structure_array(n, True)
    la.structure(J, n, True, S)
    assert S[la.S_USE] == 1
    fr, fi = 3.0, 2.0
    E = np.empty((m, m))
    ip = np.empty(m, dtype=np.int64)
    assert la.decomp_real(J, n, True, fr, E, ip, S) == 0 and S[la.S_REAL] == 1
    r = rng.normal(size=n)
    x = r.copy()
    la.solve_real(E, ip, J, n, True, fr, x, np.empty(m), S)
    ref = np.linalg.solve(fr * np.eye(n) - J, r)
    assert np.abs(x - ref).max() < 1e-12 * np.abs(ref).max()
    Er, Ei = np.empty((m, m)), np.empty((m, m))
    assert la.decomp_complex(J, n, True, fr, fi, Er, Ei, ip, S) == 0 and S[la.S_CPLX] == 1
    ri = rng.normal(size=n)
    xr, xi = r.copy(), ri.copy()
    la.solve_complex(Er, Ei, ip, J, n, True, fr, fi, xr, xi, np.empty(m), np.empty(m), S)
    refc = np.linalg.solve((fr + 1j * fi) * np.eye(n) - J, r + 1j * ri)
    assert np.abs(xr + 1j * xi - refc).max() < 1e-12 * np.abs(refc).max()


def test_solve_pair_equals_the_two_solves_bit_for_bit():
    """solve_pair (one pass over the shared pattern for the real and the complex system)
    against solve_real then solve_complex: the same operations on each value in the same
    order, so equal to the last bit, on the sparse path and (falling back) on the dense."""
    rng = np.random.default_rng(5)
    m = 26
    n = 2 * m
    for sparse in (True, False):
        J = _sparse_second_order(rng, m, 0.05)
        S = la.structure_array(n, True)
        if sparse:
            la.structure(J, n, True, S)
        fac, fr, fi = 3.0, 2.5, 1.5
        E1, E2r, E2i = np.empty((m, m)), np.empty((m, m)), np.empty((m, m))
        ip1, ip2 = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        assert la.decomp_real(J, n, True, fac, E1, ip1, S) == 0
        assert la.decomp_complex(J, n, True, fr, fi, E2r, E2i, ip2, S) == 0
        assert (S[la.S_REAL], S[la.S_CPLX]) == ((1, 1) if sparse else (0, 0))
        r, rr, ri = rng.normal(size=(3, n))
        a, ar, ai = r.copy(), rr.copy(), ri.copy()
        w = np.empty((3, m))
        la.solve_real(E1, ip1, J, n, True, fac, a, w[0], S)
        la.solve_complex(E2r, E2i, ip2, J, n, True, fr, fi, ar, ai, w[1], w[2], S)
        b, br, bi = r.copy(), rr.copy(), ri.copy()
        la.solve_pair(E1, ip1, E2r, E2i, ip2, J, n, True, fac, fr, fi, b, br, bi, w[0], w[1],
                      w[2], S)
        assert a.tobytes() == b.tobytes() and ar.tobytes() == br.tobytes()
        assert ai.tobytes() == bi.tobytes()


def test_sparse_path_falls_back_to_partial_pivoting():
    """A pivot below PIV_U times its column's largest entry sends the factorisation to the
    dense partial-pivoting LU (S records it), which still solves exactly; a Jacobian with a
    non-zero outside the recorded pattern grows the pattern (the solve stays exact)."""
    n = 20                           # >= SPARSE_MIN
    J = np.zeros((n, n))
    J[0, 0] = 2.999                  # 3 I - J: pivot 1e-3 under a column entry of 1
    J[1, 0] = -1.0
    J[0, 1] = -1.0
    S = la.structure_array(n, False)
    la.structure(J, n, False, S)
    E = np.empty((n, n))
    ip = np.empty(n, dtype=np.int64)
    assert la.decomp_real(J, n, False, 3.0, E, ip, S) == 0
    assert S[la.S_REAL] == 0 and ip[0] == 1            # dense, rows interchanged
    r = np.arange(1.0, n + 1)
    x = r.copy()
    la.solve_real(E, ip, J, n, False, 3.0, x, np.empty(n), S)
    assert np.allclose(x, np.linalg.solve(3.0 * np.eye(n) - J, r), rtol=1e-13, atol=0)
    # a well-conditioned matrix on a pattern, then a new entry outside it
    J = -np.diag(np.arange(1.0, n + 1))
    S = la.structure_array(n, False)
    la.structure(J, n, False, S)
    J[4, 1] = 0.7
    J[1, 4] = -0.3
    la.structure(J, n, False, S)
    assert la.decomp_real(J, n, False, 3.0, E, ip, S) == 0 and S[la.S_REAL] == 1
    x = r.copy()
    la.solve_real(E, ip, J, n, False, 3.0, x, np.empty(n), S)
    assert np.allclose(x, np.linalg.solve(3.0 * np.eye(n) - J, r), rtol=1e-13, atol=0)


def test_singular_matrix_is_reported():
    """A zero pivot returns its column + 1 (the integrator then halves the step)."""
    E = np.array([[1.0, 2.0], [2.0, 4.0]])
    assert la.lu_real(E, 2, np.empty(2, dtype=np.int64)) == 2


# ----------------------------------------------------------------------------- convergence
def test_order_five_on_a_stiff_linear_system():
    """y' = A y with eigenvalues -1 and -1e4 over [0, 1] at fixed steps h = 1/8 .. 1/32
    (h |lambda| up to 1250: the stiff regime). Radau IIA is L-stable (R(inf) = 0), so the
    stiff mode is damped to nothing and the global error is that of the smooth mode,
    C h^5 (classical order 2s - 1 = 5): the measured order is within 0.5 of 5. The Newton
    iteration converges in one step (linear problem, exact constant Jacobian), so the
    huge atol that fixes the step does not loosen it."""
    errs = []
    for ns in (8, 16, 32):
        h = 1.0 / ns
        it = _lin(A2, Y2, rtol=0.0, atol=1e300, hmax=h, h0=h)
        it.advance_or_raise(1.0)
        assert it.n_accepted == ns and it.n_rejected == 0
        errs.append(np.abs(it.y - exact2(1.0)).max())
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(abs(q - 5.0) < 0.5 for q in orders), (errs, orders)


def test_prothero_robinson_stiff_order():
    """Prothero-Robinson y' = lam (y - g) + g' with lam = -1e6 and g = a cos t + b sin t,
    a = -lam / (1 + lam^2), b = 1 / (1 + lam^2), i.e. y' = lam y + cos t (the linear test
    model's forcing), y(0) = g(0): the exact solution is g. With h |lam| >> 1 Radau IIA
    shows the order reduction of HW II sec. IV.15: the global error is governed by the
    stage order q = 3, not the classical order 5 (measured 3.0-3.1 for h = 1/4 .. 1/32);
    we assert each measured order within 0.5 of 3 and the relative error below 1e-11 at
    h = 1/16 (measured 1.7e-12)."""
    lam = -1e6
    b = 1.0 / (1.0 + lam * lam)
    a = -lam * b
    errs = []
    for ns in (4, 8, 16, 32):
        h = 1.0 / ns
        it = Integrator(LINEAR, pack_linear([[lam]], [1.0], 1.0), np.array([a]), 0.0,
                        rtol=0.0, atol=1e300, hmax=h, h0=h, method="radau5")
        it.advance_or_raise(1.0)
        errs.append(abs(it.y[0] - (a * math.cos(1.0) + b * math.sin(1.0))) / a)
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(3)]
    assert all(abs(q - 3.0) < 0.5 for q in orders), (errs, orders)
    assert errs[2] < 1e-11


def test_error_falls_with_tolerance():
    """Error control: the global error at t = 1 of the stiff 2 x 2 system stays within
    100 tol (the transformed tolerances aim at a global error ~ tol) and falls
    monotonically as tol goes 1e-4 -> 1e-12, with the step count growing like tol^(-1/5)
    at most a few times that (not the 1e4 x of an explicit method's stability limit)."""
    errs, steps = [], []
    for tol in (1e-4, 1e-6, 1e-8, 1e-10, 1e-12):
        it = _lin(A2, Y2, rtol=tol, atol=tol)
        it.advance_or_raise(1.0)
        errs.append(np.abs(it.y - exact2(1.0)).max())
        steps.append(it.n_accepted)
        assert errs[-1] < 100 * tol, (tol, errs[-1])
    assert all(errs[i] > errs[i + 1] for i in range(len(errs) - 1)), errs
    assert steps[-1] < 500, steps


def test_dense_output_is_the_collocation_polynomial():
    """Outputs between step ends come from the degree-3 collocation polynomial: on the
    smooth oscillator y'' = -y at rtol = 1e-10 its error is O(h^4) per step, within the
    transformed tolerance 0.1 rtol^(2/3) ~ 2e-8 times the 10 periods' growth; the step
    ends are exact copies of the state."""
    osc = np.array([[0.0, 1.0], [-1.0, 0.0]])
    t = np.linspace(0, 20 * math.pi, 501)
    it = _lin(osc, [1.0, 0.0], rtol=1e-10, atol=1e-10)
    r = it.advance_or_raise(t[-1], t_out=t)
    ex = np.column_stack([np.cos(t), -np.sin(t)])
    assert np.abs(r.y_out - ex).max() < 1e-7
    np.testing.assert_array_equal(r.y_out[-1], it.y)


# ----------------------------------------------------------------------------- method choice
def test_method_choice():
    """"auto" is Radau IIA for the trains and DOP853 for everything else; a bad name is a
    ParameterError naming the parameter and the valid values."""
    assert resolve_method("auto", TRAIN) == "radau5"
    assert resolve_method("auto", GEARPAIR6) == "dop853"
    assert resolve_method("auto", LINEAR) == "dop853"
    assert resolve_method("dop853", TRAIN) == "dop853"
    with pytest.raises(ParameterError, match="method"):
        resolve_method("rk4", TRAIN)
    with pytest.raises(ParameterError, match="jacobian"):
        _lin(A2, Y2, jacobian="exact")
    from gearfmu.models.train import ReducedTrain
    assert ReducedTrain().integrator(ReducedTrain().static_state(500.0)).method == "radau5"
    assert ReducedTrain(method="dop853").method == "dop853"


# ----------------------------------------------------------------------------- gear pair
P0 = GearPairParams()
W0 = P0.omega0


def _run(m, x0, tau1, method, n_out=201, event=True, rtol=None):
    it = m.integrator(x0, method=method)
    t_out = np.linspace(0, tau1, n_out)
    r = it.advance(tau1, t_out, m.mesh_section_event() if event else None)
    assert r.ok, r.message
    return it, r


def test_gear_pair_through_tooth_separation_equals_dop853():
    """GearPair6 at Omega1 = 0.1, M = 0.025 (the run loses tooth contact: min |w| < b), 20
    mesh periods at rtol = atol = 1e-11, against DOP853 at 1e-13 (its error ~1e-13, so
    the differences are Radau's): step-end state within 1e-9 (measured 2e-11 for Radau and
    4e-11 for DOP853 at 1e-11: both meet their tolerance times the ~1e2 error growth of the
    rattling orbit); section crossings (events) in time within 1e-11 and in state within
    1e-9 (each crossing is landed within X_NEAR of a step end: measured 1e-10); outputs
    between step ends within 2e-8 (the collocation polynomial is O(h^4): measured 2.5e-9,
    about the transformed tolerance 0.1 rtol^(2/3) = 5e-9). Linear mesh damping (nominal)."""
    P = P0.with_normalised_torque(0.025)
    m = GearPair6(P, rtol=1e-11, atol=1e-11)
    ref_m = GearPair6(P, rtol=1e-13, atol=1e-13)
    x0 = m.static_state(0.1 * W0)
    tau1 = m.norm.time(20 * 2 * math.pi / (P.n1 * 0.1 * W0))
    it, r = _run(m, x0, tau1, "radau5")
    ref_it, ref = _run(ref_m, x0, tau1, "dop853")
    w = m.outputs(m.norm.time_si(np.linspace(0, tau1, 201)), m.from_kernel(ref.y_out))["w"]
    assert np.min(np.abs(w)) < P.backlash, "the run must lose tooth contact"
    assert it.radau_stats[radau5.ST_SWITCH_REDO] > 0
    assert np.abs(it.y - ref_it.y).max() < 1e-9
    assert len(r.t_events) == len(ref.t_events) >= 19     # one per mesh period
    assert np.abs(r.t_events - ref.t_events).max() < 1e-11
    assert np.abs(r.y_events - ref.y_events).max() < 1e-9
    assert np.abs(r.y_out - ref.y_out).max() < 2e-8


def test_gear_pair_contact_only_damping_converges():
    """The same run with mesh damping only in contact (paper Fig. 9(b): the vector field
    jumps by c_g W' at the surfaces). Radau's step-end error against DOP853 at 1e-13 is
    larger here than with linear damping, and known to be so: measured 1.0e-9 at rtol
    1e-11 (DOP853: 1e-11), growing steadily over the sections in the journal-2 x
    displacement rather than jumping at the contacts, and 2.6e-11 at 1e-12. The Newton
    iteration's stopping tolerance is what limits it: with newton_tol = 1e-8 (RADAU5's
    default FNEWT is min(0.03, sqrt(0.1 rtol^(2/3))) = 6.8e-5 here) the error at 1e-11 is
    8.8e-11 (the step sizes are the same within 6 %; hmax does not help as much). Asserted:
    below 3e-9 at 1e-11 and 1e-10 at 1e-12 (convergence with the tolerance), below 2e-10
    at 1e-11 with newton_tol = 1e-8, crossings in time within 1e-11."""
    from dataclasses import replace
    P = replace(P0.with_normalised_torque(0.025), mesh_damping="contact")
    x0 = GearPair6(P).static_state(0.1 * W0)
    ref_m = GearPair6(P, rtol=1e-13, atol=1e-13)
    tau1 = ref_m.norm.time(20 * 2 * math.pi / (P.n1 * 0.1 * W0))
    ref_it, ref = _run(ref_m, x0, tau1, "dop853")
    for tol, bound, kw in ((1e-11, 3e-9, {}), (1e-12, 1e-10, {}),
                           (1e-11, 2e-10, {"newton_tol": 1e-8})):
        m = GearPair6(P, rtol=tol, atol=tol)
        it = m.integrator(x0, method="radau5", **kw)
        r = it.advance(tau1, None, m.mesh_section_event())
        assert r.ok, r.message
        assert np.abs(it.y - ref_it.y).max() < bound, (tol, kw)
        assert np.abs(r.t_events - ref.t_events).max() < 1e-11


# ----------------------------------------------------------------------------- trains
def _train_runs(M, n_periods, **kw):
    from gearfmu.models.train import TrainParams
    tp = TrainParams()
    om1 = 0.15 * tp.gear.omega0
    m = M(tp, rtol=1e-11, atol=1e-11, **kw)
    ref_m = M(tp, rtol=1e-13, atol=1e-13, **kw)
    x0 = m.static_state(om1)
    tau1 = m.norm.time(n_periods * m.mesh_period(om1))
    it, r = _run(m, x0, tau1, "radau5", n_out=11)
    ref_it, ref = _run(ref_m, x0, tau1, "dop853", n_out=11)
    return m, it, r, ref_it, ref


def test_reduced_train_equals_dop853():
    """Reduced train (26 DOF) at Omega1 = 0.15 from its static state, 10 mesh periods, rtol =
    atol = 1e-11 against DOP853 at 1e-13. Errors in kernel units (clearances; phi1 in rad
    with absolute tolerance only, it grows to ~1.7e3): the step-end state within 1e-8
    (1e-11 per step over ~1300 steps of a response whose amplitudes grow: measured 8e-9
    between the two methods at 1e-11), section crossings in time within 1e-11, in state
    within 1e-8."""
    from gearfmu.models.train import ReducedTrain
    m, it, r, ref_it, ref = _train_runs(ReducedTrain, 10)
    assert np.abs(it.y - ref_it.y).max() < 1e-8
    assert len(r.t_events) == len(ref.t_events) >= 9
    assert np.abs(r.t_events - ref.t_events).max() < 1e-11
    assert np.abs(r.y_events - ref.y_events).max() < 1e-8


def test_complete_train_converges_to_dop853():
    """Complete train (170 DOF) over one mesh period from its static state against DOP853
    at 1e-13 (DOP853 at 1e-11 is within 1e-12 of it). Radau's step-end error is larger than
    its tolerance here: at rtol = 1e-11 measured 1.1e-8, at 1e-12 1.6e-9, in the velocities
    of lightly damped high-frequency FE modes (the error estimate filtered by
    (I - h gamma0 J)^-1 is built for decaying stiff modes and under-reads oscillating
    ones). Asserted: within 2e-8 at 1e-11, falling by at least 3x at 1e-12 (convergence),
    and outputs (collocation polynomial) within 1e-7."""
    from gearfmu.models.train import CompleteTrain
    m, it, r, ref_it, ref = _train_runs(CompleteTrain, 1)
    e1 = np.abs(it.y - ref_it.y).max()
    assert e1 < 2e-8
    assert np.abs(r.y_out - ref.y_out).max() < 1e-7
    m2 = CompleteTrain(m.params, rtol=1e-12, atol=1e-12)
    om1 = 0.15 * m.norm.omega0
    it2 = m2.integrator(m2.static_state(om1))
    it2.advance_or_raise(m2.norm.time(m2.mesh_period(om1)))
    assert np.abs(it2.y - ref_it.y).max() < e1 / 3


def test_state_restores_bit_for_bit():
    """get_state / set_state: a restored Radau run replays bit for bit (the state is
    (t, y, h); every call starts afresh from it), outputs and events included."""
    from gearfmu.models.train import ReducedTrain
    m = ReducedTrain()
    om1 = 0.15 * m.norm.omega0
    T = m.norm.time(m.mesh_period(om1))
    it = m.integrator(m.static_state(om1))
    assert it.method == "radau5"
    it.advance_or_raise(3 * T)
    s = it.get_state()
    ev = m.mesh_section_event()
    r1 = it.advance_or_raise(5 * T, np.linspace(3 * T, 5 * T, 9), ev)
    y1 = it.y.copy()
    it.set_state(s)
    r2 = it.advance_or_raise(5 * T, np.linspace(3 * T, 5 * T, 9), ev)
    np.testing.assert_array_equal(it.y, y1)
    np.testing.assert_array_equal(r1.y_out, r2.y_out)
    np.testing.assert_array_equal(r1.t_events, r2.t_events)
    np.testing.assert_array_equal(r1.y_events, r2.y_events)
    assert it.h == it.get_state().h


def test_finite_difference_jacobian_fallback():
    """jacobian="fd" (forward differences, RADAU5's increments) integrates the reduced
    train to the same result as the analytic Jacobian within the tolerance (the Jacobian
    only steers Newton and the error filter: 2 mesh periods at 1e-10 agree within 1e-8)."""
    from gearfmu.models.train import ReducedTrain
    m = ReducedTrain(rtol=1e-10, atol=1e-10)
    om1 = 0.15 * m.norm.omega0
    tau1 = m.norm.time(2 * m.mesh_period(om1))
    x0 = m.static_state(om1)
    a = m.integrator(x0)
    a.advance_or_raise(tau1)
    b = m.integrator(x0, jacobian="fd")
    b.advance_or_raise(tau1)
    assert np.abs(a.y - b.y).max() < 1e-8
    assert b.n_fev > a.n_fev            # n rhs per Jacobian
