"""Strong coupling in the co-simulation master (gearfmu.cosim.coupling, gearfmu.cosim.stepper).

Numerics alone, against closed forms:
* constant relaxation on ``H(x) = g x + c`` contracts the error by ``|1 - w (1 - g)|``;
  Aitken's factor on a scalar (or isotropic) linear map is ``1 / (1 - g)`` after one
  update, so the second update is exact (the secant method), even where plain iteration
  diverges;
* IQN-ILS on a linear map of dimension n is exact after at most n + 1 updates (its
  least-squares secant model is the exact inverse Jacobian once n independent differences
  exist; Degroote et al. 2009), and with the columns of an earlier step reused, in one;
* the extrapolation weights reproduce polynomials of their degree exactly.

On FMUs (the toy oscillators of tests/toyfmus: ToyOscillator, pythonfmu, exact for held
inputs; ToyInterp, C, the same oscillator exact for linearly varying inputs with
``canInterpolateInputs`` and output derivatives), against the monolithic solution
``expm(A t) z0`` of the coupled linear system:
* stiff coupling (the coupling spring's mode period T_c = 2 h): explicit zero-order hold
  diverges (Jacobi) or is off by 40 times the coupling force's range (Gauss-Seidel);
  iterated steps stay bounded;
* T_c = 25 h: explicit zero-order hold off by more than 10 % of the coupling force's range
  (15 % Jacobi, 33 % Gauss-Seidel),
  iterated (Aitken and IQN-ILS) within 1 %, with the mean iterations per step recorded and
  bounded;
* the order of the coupling error with the step, on a ladder: zero-order hold 1,
  polynomial extrapolation, derivative extrapolation with input interpolation and iterated
  coupling 2 (tolerance 0.1: the measured orders are within 0.04 of these on this ladder);
* step control reaches the accuracy with fewer doStep calls than the fixed step using as
  many calls, and its rejected steps are rolled back exactly (a replay of the accepted steps
  is bit for bit the same);
* non-convergence names the connections; the halving option completes the step.
"""
from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.linalg import expm

import toyfmus
from gearfmu.cosim import ConfigurationError, MasterOptions, System, simulate
from gearfmu.cosim.coupling import IQNILS, Aitken, Constant, StepController, polynomial_weights
from gearfmu.cosim.errors import CouplingError

COUPLED = ["a.x -> b.x_in", "b.x -> a.x_in"]


def _exact(A, z0, times):
    """``expm(A t) z0`` at every t (rows), through the eigen-decomposition of A (distinct
    eigenvalues here); checked against scipy's expm at the last time."""
    w, V = np.linalg.eig(A)
    c = np.linalg.solve(V, z0)
    Z = np.real((V[None, :, :] * np.exp(np.outer(times, w))[:, None, :]) @ c)
    assert np.allclose(Z[-1], expm(A * times[-1]) @ z0, rtol=1e-10, atol=1e-12)
    return Z


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    out = dict(toyfmus.toy_fmus(tmp_path_factory))
    out["ToyInterp"] = toyfmus.toy_interp_fmu(tmp_path_factory)
    return out


# ---------------------------------------------------------------------- numerics alone
def _iterate(acc, H, x0, n):
    """x_0, x_1, ... of `n` accelerated updates of the fixed point x = H(x)."""
    acc.start_step()
    xs = [np.array(x0, dtype=float)]
    for _ in range(n):
        xs.append(acc.update(xs[-1], H(xs[-1])))
    return xs


@pytest.mark.parametrize("g, w", [(0.5, 1.0), (0.5, 0.5), (-0.8, 0.6), (0.9, 0.3)])
def test_constant_relaxation_contracts_as_closed_form(g, w):
    c = 0.7
    x_star = c / (1 - g)
    xs = _iterate(Constant(w), lambda x: g * x + c, [3.0], 6)
    err = np.abs(np.array(xs)[:, 0] - x_star)
    # e_{k+1} = (1 - w (1 - g)) e_k exactly (up to rounding)
    np.testing.assert_allclose(err[1:] / err[:-1], abs(1 - w * (1 - g)), rtol=1e-9)


@pytest.mark.parametrize("g", [0.5, 0.85, -3.0, 2.5])  # |1/(1-g)| <= omega_max = 10
def test_aitken_is_exact_after_two_updates_on_an_isotropic_linear_map(g):
    # H(x) = g x + c (G = g I): Aitken's second factor is 1/(1 - g) whatever the first,
    # so x_2 = x*; for g = -3 and 2.5 the plain iteration diverges
    c = np.array([0.3, -1.2, 2.0])
    x_star = c / (1 - g)
    acc = Aitken(omega=0.4)
    xs = _iterate(acc, lambda x: g * x + c, np.zeros(3), 2)
    assert np.max(np.abs(xs[1] - x_star)) > 1e-3       # the first update is not exact
    np.testing.assert_allclose(xs[2], x_star, rtol=0, atol=1e-12 * (1 + np.abs(x_star).max()))
    assert acc._w == pytest.approx(1 / (1 - g), rel=1e-12)


@pytest.mark.parametrize("n, seed", [(3, 1), (6, 2), (10, 3)])
def test_iqn_ils_solves_a_linear_map_in_at_most_n_plus_1_updates(n, seed):
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(n, n))
    G *= 1.5 / np.max(np.abs(np.linalg.eigvals(G)))   # spectral radius 1.5: plain divergence
    b = rng.normal(size=n)
    x_star = np.linalg.solve(np.eye(n) - G, b)
    H = lambda x: G @ x + b  # noqa: E731
    acc = IQNILS(omega=0.5)
    xs = _iterate(acc, H, np.zeros(n), n + 1)
    errs = [np.linalg.norm(x - x_star) / np.linalg.norm(x_star) for x in xs]
    assert errs[n + 1] < 1e-9, errs  # exact (to rounding) after n + 1 updates
    assert errs[n - 1] > 1e-6        # and not trivially earlier
    # columns kept from the step above: the next linear problem (other b) in one update
    acc2 = IQNILS(omega=0.5, reuse=1)
    _iterate(acc2, H, np.zeros(n), n + 1)
    acc2.end_step()
    b2 = rng.normal(size=n)
    x2 = np.linalg.solve(np.eye(n) - G, b2)
    xs2 = _iterate(acc2, lambda x: G @ x + b2, np.ones(n), 1)
    assert np.linalg.norm(xs2[1] - x2) / np.linalg.norm(x2) < 1e-8


def test_polynomial_weights_are_exact_on_polynomials_of_their_degree():
    times = [-0.35, -0.1, 0.0]  # non-uniform history ending at a = 0; b = 0.2
    a, b = 0.0, 0.2
    p = lambda t: 1.5 - 2.0 * t + 4.0 * t ** 2  # noqa: E731
    w_end, w_slope, w_mean = polynomial_weights(times, a, b)
    Y = np.array([p(t) for t in times])
    assert w_end @ Y == pytest.approx(p(b), rel=1e-13)
    assert w_slope @ Y == pytest.approx(-2.0, rel=1e-12)                    # p'(0)
    mean = (1.5 * b - b ** 2 + 4.0 * b ** 3 / 3) / b                         # int_0^b p / b
    assert w_mean @ Y == pytest.approx(mean, rel=1e-13)


def test_step_controller_follows_the_error_law():
    c = StepController(1e-3, 1.0, safety=0.8, grow=2.0, shrink=0.2)
    # h_new = h * 0.8 * e^(-1/(q+1)), within [0.2, 2] h and [h_min, h_max]
    assert c.propose(0.1, 0.25, 1) == pytest.approx(0.1 * 0.8 * 2.0)
    assert c.propose(0.1, 0.01, 1) == pytest.approx(0.2)               # 8 -> capped at 2
    assert c.propose(0.1, 4.0, 1) == pytest.approx(0.1 * 0.8 / 2.0)    # (1/4)^(1/2) = 1/2
    assert c.propose(0.1, 1e9, 0) == pytest.approx(0.1 * 0.2)          # shrink limit
    assert c.propose(0.9, 0.0, 1) == 1.0                                # h_max
    assert c.accept(0.1, 1.0) and not c.accept(0.1, 1.01) and c.accept(1e-3, 50.0)


# ---------------------------------------------------------------------- stiff coupling
M1, K1, C1, M2, K2, C2 = 1.0, 1.0, 0.02, 2.0, 1.0, 0.02
H0 = 0.1


def _stiff(fmu, ratio):
    """Two oscillators coupled by a spring kc whose mode has period T_c = ratio * H0, started
    on the slow eigenmode of the coupled system (the coupling mode is not excited: any of
    it in the co-simulation is coupling error)."""
    wc = 2 * np.pi / (ratio * H0)
    kc = wc ** 2 / (1 / M1 + 1 / M2)
    A = np.array([[0, 1, 0, 0], [-(K1 + kc) / M1, -C1 / M1, kc / M1, 0], [0, 0, 0, 1],
                  [kc / M2, 0, -(K2 + kc) / M2, -C2 / M2]])
    w, V = np.linalg.eig(A)
    i = np.argmin(np.abs(w.imag))
    z0 = np.real(V[:, i] / V[0, i])
    comps = {"a": (fmu, dict(m=M1, k=K1, c=C1, kc=kc, x0=z0[0], v0=z0[1])),
             "b": (fmu, dict(m=M2, k=K2, c=C2, kc=kc, x0=z0[2], v0=z0[3]))}
    return comps, A, z0, kc


def _force_error(fmu, ratio, T, **kw):
    """Max error of the coupling force kc (x_b - x_a) over its range (monolithic
    reference), and the recording."""
    comps, A, z0, kc = _stiff(fmu, ratio)
    rec = simulate(comps, COUPLED, record=["a.x", "b.x"],
                   options=MasterOptions(step=H0, stop=T, **kw))
    ref = _exact(A, z0, rec.time)
    f_ref = kc * (ref[:, 2] - ref[:, 0])
    f = kc * (rec["b.x"] - rec["a.x"])
    return np.max(np.abs(f - f_ref)) / np.ptp(f_ref), rec


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_stiff_explicit_hold_diverges_iterated_stays_bounded(fmus, algorithm):
    f = fmus["ToyOscillator"]
    err, rec = _force_error(f, 2.0, 15.0, algorithm=algorithm)
    # measured 1.7e24 (Jacobi: unstable, the amplitude grows although the true motion, the
    # damped slow mode, does not) and 42 (Gauss-Seidel: a spurious undamped oscillation of
    # the coupling mode, 27 N against a force range of 0.66 N) times the force range
    assert err > 10.0
    if algorithm == "jacobi":
        assert np.max(np.abs(rec["a.x"][-10:])) > 5 * np.max(np.abs(rec["a.x"][:10]))
    for acc in ("iqn-ils", "aitken"):
        err, rec = _force_error(f, 2.0, 15.0, algorithm=algorithm, coupling="iterative",
                                accelerator=acc)
        # bounded: the amplitude does not grow (the monolithic one decays by 0.2 %). The
        # error itself is O(1) at T_c = 2 h for any scheme interpolating the partner's
        # position over the step (docs/coupling.md: about (w_c h)^2 / 12 of the force)
        assert np.max(np.abs(rec["a.x"])) < 1.05 * abs(rec["a.x"][0])


@pytest.mark.parametrize("fmu_name", ["ToyOscillator", "ToyInterp"])
def test_stiff_iterated_within_one_percent_explicit_off_by_ten(fmus, fmu_name):
    f = fmus[fmu_name]
    T = 5.0
    for algorithm in ("jacobi", "gauss-seidel"):
        err, _ = _force_error(f, 25.0, T, algorithm=algorithm)
        assert err > 0.10, (algorithm, err)  # measured 0.15 (Jacobi), 0.33 (Gauss-Seidel)
    for acc, reuse, max_mean in (("iqn-ils", 0, 5.0), ("iqn-ils", 4, 2.5), ("aitken", 0, 8.0)):
        err, rec = _force_error(f, 25.0, T, coupling="iterative", accelerator=acc,
                                iqn_reuse=reuse)
        # measured 0.59 % (held inputs, the mean of the line over the step) and 0.29 %
        # (ToyInterp: the line itself, through fmi2SetRealInputDerivatives)
        assert err < 0.01, (acc, err)
        its = rec.iterations[1:]
        assert rec.iterations[0] == 0 and np.all(its >= 1)
        # measured means (max): IQN-ILS 3.4-3.7 (4), with reuse 2.0 (3), Aitken 4.2-4.7 (5)
        assert its.mean() <= max_mean, (acc, reuse, its.mean())
        np.testing.assert_allclose(rec.step_sizes[1:], H0, rtol=1e-9)


# ---------------------------------------------------------------------- orders
MN1, KN1, CN1, MN2, KN2, CN2, KCN = 1.0, 1.0, 0.1, 2.0, 3.0, 0.05, 0.5
A_N = np.array([[0.0, 1.0, 0.0, 0.0], [-(KN1 + KCN) / MN1, -CN1 / MN1, KCN / MN1, 0.0],
                [0.0, 0.0, 0.0, 1.0], [KCN / MN2, 0.0, -(KN2 + KCN) / MN2, -CN2 / MN2]])
Z0_N = np.array([1.0, 0.0, 0.0, 0.5])


def _mild(fmu, **extra):
    return {"a": (fmu, dict(m=MN1, k=KN1, c=CN1, kc=KCN, x0=Z0_N[0], v0=Z0_N[1])),
            "b": (fmu, dict(m=MN2, k=KN2, c=CN2, kc=KCN, x0=Z0_N[2], v0=Z0_N[3], **extra))}


def _state_error(fmu, h, T=4.0, **kw):
    rec = simulate(_mild(fmu), COUPLED, record=["a.x", "a.v", "b.x", "b.v"],
                   options=MasterOptions(step=h, stop=T, **kw))
    ref = _exact(A_N, Z0_N, rec.time)
    return np.max(np.abs(rec.values - ref))


@pytest.mark.parametrize("fmu_name, kw, order", [
    ("ToyOscillator", dict(), 1.0),
    ("ToyOscillator", dict(extrapolation="polynomial"), 2.0),
    ("ToyOscillator", dict(extrapolation="polynomial", extrapolation_order=2,
                           algorithm="jacobi"), 2.0),
    ("ToyInterp", dict(extrapolation="derivative"), 2.0),
    ("ToyOscillator", dict(coupling="iterative", coupling_tolerance=1e-10), 2.0),
    ("ToyInterp", dict(coupling="iterative", accelerator="aitken",
                       coupling_tolerance=1e-10), 2.0),
    ("ToyInterp", dict(coupling="iterative", iterate_slopes=True, extrapolation="derivative",
                       iteration_order="gauss-seidel", coupling_tolerance=1e-10), 2.0),
])
def test_convergence_order_with_the_step(fmus, fmu_name, kw, order):
    steps = [0.1, 0.05, 0.025, 0.0125]
    e = np.array([_state_error(fmus[fmu_name], h, **kw) for h in steps])
    orders = np.log2(e[:-1] / e[1:])
    # measured: hold 1.00; polynomial 1.97-1.99; derivative 2.00; iterated 2.00
    assert np.all(np.abs(orders - order) < 0.1), orders


def test_derivative_extrapolation_uses_the_fmu_calls_and_falls_back(fmus, caplog):
    # ToyInterp's output derivatives (x' = v) beat the order-1 polynomial through past
    # points at the same step (measured 1.15e-3 against 3.2e-3 at h = 0.1) ...
    e_der = _state_error(fmus["ToyInterp"], 0.1, extrapolation="derivative")
    e_pol = _state_error(fmus["ToyInterp"], 0.1, extrapolation="polynomial")
    assert e_der < 0.6 * e_pol
    # ... held inputs: ToyInterp equals ToyOscillator (both exact for held inputs)
    e_c = _state_error(fmus["ToyInterp"], 0.1)
    e_py = _state_error(fmus["ToyOscillator"], 0.1)
    assert e_c == pytest.approx(e_py, rel=1e-8)
    # ... and an FMU without derivatives falls back to the polynomial, saying so once
    with caplog.at_level(logging.INFO, logger="gearfmu.cosim.master"):
        e_fb = _state_error(fmus["ToyOscillator"], 0.1, extrapolation="derivative")
    assert e_fb == _state_error(fmus["ToyOscillator"], 0.1, extrapolation="polynomial")
    msgs = [r.getMessage() for r in caplog.records if "maxOutputDerivativeOrder" in r.getMessage()]
    assert len(msgs) == 1 and "'a'" in msgs[0] and "'b'" in msgs[0]


def test_python_loop_is_used_and_logged(fmus, caplog):
    opts = dict(step=0.1, stop=1.0, coupling="iterative")
    with caplog.at_level(logging.INFO, logger="gearfmu.cosim.master"):
        with System(_mild(fmus["ToyInterp"]), COUPLED, options=MasterOptions(**opts)) as s:
            s.run()
            assert not s.compiled_loop
            assert "coupling = 'iterative'" in s.compiled_loop_note
    assert sum("Python loop" in r.getMessage() for r in caplog.records) == 1
    with pytest.raises(ConfigurationError, match="compiled_loop"):
        with System(_mild(fmus["ToyInterp"]), COUPLED,
                    options=MasterOptions(compiled_loop="on", **opts)):
            pass


# ---------------------------------------------------------------------- failure modes
def test_no_convergence_names_the_connections_and_halving_completes(fmus):
    comps, _, _, _ = _stiff(fmus["ToyOscillator"], 2.0)
    opts = dict(step=H0, stop=1.0, coupling="iterative", accelerator="constant",
                relaxation=1.0, max_iterations=3)
    with System(comps, COUPLED, options=MasterOptions(**opts)) as s:
        x0 = s.get("a.x")
        with pytest.raises(CouplingError) as ei:
            s.step()
        assert set(ei.value.residuals) == set(COUPLED) and ei.value.iterations == 3
        assert "a.x -> b.x_in" in str(ei.value) and "did not converge" in str(ei.value)
        assert s.time == 0.0 and s.get("a.x") == x0  # back at the start of the step
    # halving: at h / 2^4 the plain iteration contracts (kc h^2 small) and converges
    opts.update(on_no_convergence="halve", max_iterations=10)
    with System(comps, COUPLED, options=MasterOptions(**opts)) as s:
        s.step_to(0.3)
        assert s.time == pytest.approx(0.3) and s.stats.rejections > 0


@pytest.mark.parametrize("kw", [dict(extrapolation="polynomial"),
                                dict(coupling="iterative", coupling_tolerance=1e-12)])
def test_feedthrough_outputs_stay_consistent(fmus, kw):
    # g1.y = 2 osc.x depends directly on its input: it gets the value at the step's end
    # (stepped after osc in Gauss-Seidel order: the new osc.x; iterated: the converged
    # iterate), not the mean over the step, so its output matches its source at every point
    comps = {"g1": (fmus["ToyGain"], dict(k=2.0)), "osc": (fmus["ToyOscillator"],
                                                            dict(x0=1.0, kc=0.3))}
    conns = ["osc.x -> g1.u", "g1.y -> osc.x_in"]
    with System(comps, conns, options=MasterOptions(step=0.05, **kw)) as s:
        rec = s.recorder(["osc.x", "g1.y"])
        s.step_to(2.0)
        r = rec.recording()
    if "coupling" in kw:  # to the convergence tolerance (relative to max |osc.x| = 1)
        np.testing.assert_allclose(r["g1.y"], 2.0 * r["osc.x"], rtol=0, atol=1e-10)
    else:
        assert np.array_equal(r["g1.y"], 2.0 * r["osc.x"])


@pytest.mark.parametrize("accelerator", ["iqn-ils", "aitken"])
def test_discarded_iterated_step_is_halved_and_equals_the_half_step_run(fmus, accelerator):
    # b discards every step longer than h_max = 0.07 s: each 0.125 s step is rolled back
    # (from inside its first iteration, after a has stepped) and done as two 0.0625 s steps;
    # with the hold prediction and no reuse every iterated sub-step starts from the same
    # state, inputs and accelerator state as in the run at 0.0625 s: bit for bit the same
    f = fmus["ToyOscillator"]
    opts = dict(stop=2.0, coupling="iterative", accelerator=accelerator)
    with System(_mild(f, h_max=0.07), COUPLED, options=MasterOptions(step=0.125, **opts)) as s:
        rec = s.recorder(["a.x", "b.x"])
        s.run()
        halved, rejections = rec.recording(), s.stats.rejections
    with System(_mild(f), COUPLED, options=MasterOptions(step=0.0625, **opts)) as s:
        rec = s.recorder(["a.x", "b.x"])
        s.run()
        fine = rec.recording()
    assert rejections == 16
    assert np.array_equal(halved.values, fine.values[::2])


def test_iterated_slopes_need_output_derivatives(fmus):
    # iterate_slopes takes the slopes at the step's end from fmi2GetRealOutputDerivatives:
    # ToyOscillator (pythonfmu) declares none, so the first step says so
    with System(_mild(fmus["ToyOscillator"]), COUPLED,
                options=MasterOptions(step=0.1, stop=1.0, coupling="iterative",
                                      iterate_slopes=True)) as s:
        with pytest.raises(ConfigurationError, match="iterate_slopes.*ToyOscillator|"
                                                     "iterate_slopes.*'a'"):
            s.step()


def test_options_are_validated():
    for kw, name in ((dict(coupling="implicit"), "coupling"), (dict(accelerator="newton"),
                     "accelerator"), (dict(relaxation=0.0), "relaxation"),
                     (dict(max_iterations=0), "max_iterations"),
                     (dict(extrapolation_order=3), "extrapolation_order"),
                     (dict(iteration_order="serial"), "iteration_order"),
                     (dict(iterate_slopes=1), "iterate_slopes"),
                     (dict(step_min=0.5), "step")):
        with pytest.raises(ConfigurationError, match=f"MasterOptions.{name}"):
            MasterOptions(step=0.1, **kw)


# ---------------------------------------------------------------------- step control
MD1, KD1, CD1, MD2, KD2, CD2, KCD = 1.0, 1.0, 1.0, 2.0, 3.0, 1.0, 0.5
A_D = np.array([[0.0, 1.0, 0.0, 0.0], [-(KD1 + KCD) / MD1, -CD1 / MD1, KCD / MD1, 0.0],
                [0.0, 0.0, 0.0, 1.0], [KCD / MD2, 0.0, -(KD2 + KCD) / MD2, -CD2 / MD2]])
T_D = 20.0


def _damped(fmus, h, **kw):
    """A damped pair (the motion decays by e^-5 over T_D): max position error against the
    monolithic solution, doStep calls, the recording and the stats."""
    f = fmus["ToyOscillator"]
    comps = {"a": (f, dict(m=MD1, k=KD1, c=CD1, kc=KCD, x0=Z0_N[0], v0=Z0_N[1])),
             "b": (f, dict(m=MD2, k=KD2, c=CD2, kc=KCD, x0=Z0_N[2], v0=Z0_N[3]))}
    with System(comps, COUPLED, options=MasterOptions(step=h, stop=T_D,
                                                      extrapolation="polynomial",
                                                      **kw)) as s:
        rec = s.recorder(["a.x", "b.x"])
        s.run()
        calls = sum(v["do_step_calls"] for v in s.timing().values())
        r, st = rec.recording(), s.stats
    ref = _exact(A_D, Z0_N, r.time)[:, [0, 2]]
    return np.max(np.abs(r.values - ref)), calls, r, st


def test_step_control_reaches_the_accuracy_with_fewer_fmu_steps(fmus):
    target = 1e-3  # of the initial amplitude 1 m
    e_a, calls_a, r, st = _damped(fmus, 0.05, step_control=True, step_tolerance=0.015)
    assert e_a <= target  # measured 6.7e-4
    assert st.coupling_rejections > 0 and calls_a > 2 * st.steps  # rejections are counted
    # the fixed step that spends as many doStep calls misses the accuracy (the best fixed
    # step reaching 1e-3 takes 135 steps, 270 calls, found by bisection; adaptive: 204)
    n_fixed = calls_a // 2
    e_f, calls_f, _, _ = _damped(fmus, T_D / n_fixed)
    assert calls_f <= calls_a and e_f > target, (e_f, calls_f, calls_a)
    # recorded step sizes are the accepted steps; they grow as the motion decays
    np.testing.assert_allclose(r.step_sizes[1:], np.diff(r.time), rtol=1e-12)
    assert r.step_sizes[-1] > 5 * r.step_sizes[1]
    assert r.time[-1] == T_D and np.all(r.iterations[1:] == 1)
    # step(): to the time the controller proposes (one step, two if the first is rejected)
    f = fmus["ToyOscillator"]
    comps = {"a": (f, dict(m=MD1, k=KD1, c=CD1, kc=KCD, x0=Z0_N[0], v0=Z0_N[1])),
             "b": (f, dict(m=MD2, k=KD2, c=CD2, kc=KCD, x0=Z0_N[2], v0=Z0_N[3]))}
    with System(comps, COUPLED, options=MasterOptions(step=0.05, extrapolation="polynomial",
                                                      step_control=True,
                                                      step_tolerance=0.015)) as s:
        rec = s.recorder(["a.x"])
        times = [s.step() for _ in range(40)]
        r2 = rec.recording()
        assert 40 <= s.step_index <= 40 + s.stats.coupling_rejections
    assert np.all(np.diff(times) > 0) and times[-1] == r2.time[-1]
    assert r2.step_sizes[1:].max() > 3 * r2.step_sizes[1:].min()


def test_step_control_rolls_back_rejected_steps_exactly(fmus):
    _, _, r, st = _damped(fmus, 0.05, step_control=True, step_tolerance=0.015)
    assert st.coupling_rejections > 0
    # replay the accepted communication points with explicit off-grid steps (no control, no
    # rejection): bit for bit the same, so the rejected tries left no trace
    f = fmus["ToyOscillator"]
    comps = {"a": (f, dict(m=MD1, k=KD1, c=CD1, kc=KCD, x0=Z0_N[0], v0=Z0_N[1])),
             "b": (f, dict(m=MD2, k=KD2, c=CD2, kc=KCD, x0=Z0_N[2], v0=Z0_N[3]))}
    with System(comps, COUPLED, options=MasterOptions(step=1e3, stop=T_D,
                                                      extrapolation="polynomial")) as s:
        rec = s.recorder(["a.x", "b.x"])
        for t in r.time[1:]:
            s.step_to(float(t))
        replay = rec.recording()
    assert np.array_equal(replay.time, r.time)
    assert np.array_equal(replay.values, r.values)


@pytest.mark.parametrize("kw", [
    dict(extrapolation="polynomial", extrapolation_order=2, step_control=True),
    dict(coupling="iterative", iqn_reuse=4, extrapolation="polynomial")])
def test_system_state_replays_bit_for_bit_with_strong_coupling(fmus, kw):
    # the saved state carries the extrapolation history, the next controlled step and the
    # IQN-ILS columns: the run from a restored state repeats the first one bit for bit
    with System(_mild(fmus["ToyOscillator"]), COUPLED,
                options=MasterOptions(step=0.05, **kw)) as s:
        rec = s.recorder(["a.x", "b.x"])
        s.step_to(1.0)
        st = s.get_state()
        s.step_to(2.0)
        first = rec.recording()
        s.step_to(3.0)  # elsewhere, then back
        s.set_state(st)
        rec.clear()
        s.step_to(2.0)
        again = rec.recording()
    n = len(again)
    assert n > 5 and np.array_equal(again.time, first.time[-n:])
    assert np.array_equal(again.values, first.values[-n:])


# ---------------------------------------------------------------------- scenario keys
def test_scenario_run_keys(tmp_path, fmus):
    from gearfmu.scenario.load import load_scenario
    from gearfmu.scenario.types import ScenarioValueError

    f = fmus["ToyOscillator"]
    body = f"""
mode = "cosim"
main = "a"
[fmus.a]
path = "{f.as_posix()}"
[fmus.b]
path = "{f.as_posix()}"
[[connections]]
from = "a.x"
to = "b.x_in"
[[connections]]
from = "b.x"
to = "a.x_in"
[run]
stop = 1.0
step = 0.1
record = ["a.x"]
"""
    p = tmp_path / "s.toml"
    p.write_text(body + 'coupling = "iterative"\naccelerator = "aitken"\nmax_iterations = 7\n'
                 "step_control = true\nstep_tolerance = 1e-2\n")
    o = load_scenario(p).master_options()
    assert (o.coupling, o.accelerator, o.max_iterations, o.step_control, o.step_tolerance) \
        == ("iterative", "aitken", 7, True, 1e-2)
    p.write_text(body)
    assert load_scenario(p).master_options().coupling == "explicit"
    p.write_text(body + "relaxation = 1.5\n")
    with pytest.raises(ScenarioValueError, match="run.relaxation"):
        load_scenario(p)
    p.write_text(body + 'iteration_order = "gauss-seidel"\niterate_slopes = true\n')
    o = load_scenario(p).master_options()
    assert (o.iteration_order, o.iterate_slopes) == ("gauss-seidel", True)
    p.write_text(body + 'iteration_order = "serial"\n')
    with pytest.raises(ScenarioValueError, match="run.iteration_order"):
        load_scenario(p)
