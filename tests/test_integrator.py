"""DOP853 integrator: exactness against closed forms (tight tolerances).

Expected values come from closed-form solutions of linear ODEs (harmonic oscillator,
forced oscillator) and from the method's theoretical order (8).
"""
import math

import numpy as np
import pytest

from gearfmu.integrate import Event, Integrator
from gearfmu.physics.linear import pack_linear
from gearfmu.physics.rhs import LINEAR

OSC = np.array([[0.0, 1.0], [-1.0, 0.0]])      # y'' = -y


def _osc(y0=(1.0, 0.0), **kw):
    return Integrator(LINEAR, pack_linear(OSC), np.array(y0), 0.0, **kw)


def exact_osc(t):
    return np.column_stack([np.cos(t), -np.sin(t)])


def test_error_follows_tolerance():
    """Global error of the harmonic oscillator over 10 periods scales with the tolerance."""
    T = 20 * math.pi
    errs = []
    for tol in (1e-6, 1e-9, 1e-12):
        it = _osc(rtol=tol, atol=tol)
        r = it.advance_or_raise(T)
        errs.append(np.max(np.abs(it.y - exact_osc(T)[0])))
    # error bounded by ~100 x tol over 10 periods and decreasing with it
    assert errs[0] < 1e-4 and errs[1] < 1e-7 and errs[2] < 1e-10
    assert errs[0] > errs[1] > errs[2]


def test_convergence_order_8():
    """With the step fixed (rtol=0, huge atol, hmax = h) the global error falls as h^8."""
    T = 2 * math.pi
    errs = []
    for nsteps in (16, 32):
        h = T / nsteps
        it = _osc(rtol=0.0, atol=1e300, hmax=h, h0=h)
        it.advance_or_raise(T)
        assert it.n_accepted == nsteps
        errs.append(np.max(np.abs(it.y - exact_osc(T)[0])))
    order = math.log2(errs[0] / errs[1])
    assert 7.5 < order < 9.0, order


def test_dense_output_matches_closed_form():
    """Regular output comes from the 7th-order dense output: accurate between step ends."""
    t = np.linspace(0, 30, 777)
    it = _osc(rtol=1e-11, atol=1e-11)
    r = it.advance_or_raise(30.0, t_out=t)
    assert r.y_out.shape == (777, 2)
    np.testing.assert_allclose(r.y_out, exact_osc(t), atol=2e-9)
    # the last output is the step end itself: exact copy of the state
    assert np.array_equal(r.y_out[-1], it.y)


def test_forced_oscillator_closed_form():
    """x'' + 2 z x' + x = cos(w t) from rest: exact solution by superposition."""
    z, w = 0.1, 1.7
    A = np.array([[0, 1], [-1, -2 * z]])
    it = Integrator(LINEAR, pack_linear(A, f=[0, 1.0], omega=w), np.zeros(2), rtol=1e-11, atol=1e-12)
    t = np.linspace(0, 40, 401)
    r = it.advance_or_raise(40.0, t_out=t)
    # particular solution X cos(wt) + Y sin(wt); homogeneous part fitted to x(0)=x'(0)=0
    den = (1 - w * w) ** 2 + (2 * z * w) ** 2
    X, Y = (1 - w * w) / den, 2 * z * w / den
    wd = math.sqrt(1 - z * z)
    c1 = -X
    c2 = (-Y * w + z * c1) / wd
    x = X * np.cos(w * t) + Y * np.sin(w * t) + np.exp(-z * t) * (c1 * np.cos(wd * t) + c2 * np.sin(wd * t))
    np.testing.assert_allclose(r.y_out[:, 0], x, atol=1e-9)


def test_state_restore_replays_bit_for_bit():
    """(t, y, h) is the whole integrator state: restoring it replays identically."""
    it = _osc(rtol=1e-8, atol=1e-8)
    it.advance_or_raise(3.3)
    s = it.get_state()
    r1 = it.advance_or_raise(11.0, t_out=np.linspace(3.3, 11.0, 50))
    y1, h1 = it.y.copy(), it.h
    it.set_state(s)
    r2 = it.advance_or_raise(11.0, t_out=np.linspace(3.3, 11.0, 50))
    assert np.array_equal(r1.y_out, r2.y_out)
    assert np.array_equal(y1, it.y) and h1 == it.h
    # a fresh integrator given the same state replays too
    it2 = _osc(rtol=1e-8, atol=1e-8)
    it2.set_state(s)
    it2.advance_or_raise(11.0)
    assert np.array_equal(it2.y, y1)


def test_chunked_integration_independent_of_chunks():
    """Integrating in many short calls (an FMU's communication steps) keeps the accuracy:
    the step size carries over and clipped last steps do not shrink it."""
    it = _osc(rtol=1e-10, atol=1e-10)
    for k in range(1, 1001):
        it.advance_or_raise(k * 0.0314)
    err = np.max(np.abs(it.y - exact_osc(31.4)[0]))
    assert err < 1e-8
    one = _osc(rtol=1e-10, atol=1e-10)
    one.advance_or_raise(31.4)
    # cost of chunking: each call is at least one step, but not many more
    assert it.n_accepted <= 1000 + 2 * one.n_accepted


def test_events_single_plane_exact_crossings():
    """Crossings of y0 = 0 downward for cos(t): t = pi/2 + 2 pi k, located to ~1e-13."""
    it = _osc(rtol=1e-10, atol=1e-10)
    r = it.advance_or_raise(40.0, event=Event(np.array([1.0, 0.0]), 0.0, 0.0, direction=-1))
    expected = np.pi / 2 + 2 * np.pi * np.arange(7)
    np.testing.assert_allclose(r.t_events, expected[expected < 40], atol=1e-9)
    np.testing.assert_allclose(r.y_events[:, 0], 0.0, atol=1e-12)


def test_events_periodic_levels():
    """Levels a.y = c + k period (the mesh-angle section): y0 = 1.5 t crosses 0.2 + k 0.7 at
    t = (0.2 + 0.7 k)/1.5, many per step; found in order, one per level."""
    A = np.zeros((2, 2))
    it = Integrator(LINEAR, pack_linear(A, f=[1.5, 0.0], omega=0.0), np.zeros(2), rtol=1e-10, atol=1e-10)
    r = it.advance_or_raise(10.0, event=Event(np.array([1.0, 0.0]), 0.2, 0.7, direction=1))
    k = np.arange(0, 30)
    te = (0.2 + 0.7 * k) / 1.5
    te = te[te <= 10.0]
    np.testing.assert_allclose(r.t_events, te, atol=1e-12)


def test_bad_tolerance_rejected():
    with pytest.raises(ValueError):
        _osc(rtol=-1.0)


def test_cubic_outputs_interpolate_each_step_to_fourth_order():
    """integrate_cubic_out: outputs from each step's cubic Hermite interpolant (end states and
    slopes), no extra stages. On the linear oscillator y'' = -y (exact solution cos t), with
    steps forced to h by hmax and a loose tolerance, the interpolation error inside a step is
    at most h^4 / 384 max|y''''| = h^4 / 384 (closed form of the cubic Hermite remainder), and
    halving h divides it by about 16; the 7th-order dense output is far more accurate, and the
    cubic path costs 3 fewer rhs evaluations per step with outputs."""
    from gearfmu.integrate import dop853

    p = pack_linear(np.array([[0.0, 1.0], [-1.0, 0.0]]))
    errs, fev = [], {}
    t_out = np.linspace(0.01, 9.99, 500)
    for h in (0.2, 0.1):
        for fn in (dop853.integrate_cubic_out, dop853.integrate):
            y = np.array([1.0, 0.0])
            y_out = np.empty((t_out.size, 2))
            st, t, _, nacc, _, nfev, nout, _ = fn(
                LINEAR, p, 0.0, y, 10.0, h, np.full(2, 1e-3), np.full(2, 1e-3), h,
                10_000, t_out, y_out, np.zeros(2), 0.0, 0.0, 0, np.zeros(0), np.zeros((0, 2)))
            assert st == 0 and nout == t_out.size
            err = np.abs(y_out[:, 0] - np.cos(t_out)).max()
            if fn is dop853.integrate_cubic_out:
                errs.append(err)
                assert err <= h ** 4 / 384 * 1.05, (h, err)
                fev[h, "cubic"] = nfev
            else:
                assert err < 1e-2 * errs[-1]
                fev[h, "dense"] = nfev
    assert 12 < errs[0] / errs[1] < 20
    for h in (0.2, 0.1):
        assert fev[h, "dense"] > fev[h, "cubic"]


def test_an_end_within_a_few_ulp_of_a_step_end_is_reached():
    """Steps of 0.1 (hmax) sum to 9.999999999999998 after 100 steps: the 2e-15 s left to
    t_end = 10 is below the smallest step the integrator takes (10 ulp); it counts as
    arrived instead of failing with STEP_TOO_SMALL."""
    from gearfmu.integrate import dop853

    p = pack_linear(np.array([[0.0, 1.0], [-1.0, 0.0]]))
    assert sum([0.1] * 100) != 10.0
    y = np.array([1.0, 0.0])
    st, t, h, nacc, *_ = dop853.integrate(
        LINEAR, p, 0.0, y, 10.0, 0.1, np.full(2, 1e-3), np.full(2, 1e-3), 0.1, 10_000,
        np.zeros(0), np.zeros((0, 2)), np.zeros(2), 0.0, 0.0, 0, np.zeros(0), np.zeros((0, 2)))
    assert st == dop853.OK and t == 10.0 and h == 0.1
    assert abs(y[0] - np.cos(10.0)) < 1e-6


def test_a_trajectory_sliding_along_the_contact_wall_stops_as_contact():
    """A run whose journal slides along the contact wall (the field pushing outward, each
    step's stages refused at eps >= eps_contact and retried at h / 4) stops with the contact
    status after integrator.core.SLIDE_RETRIES retries, as a run crossing the wall does,
    instead of creeping on at steps of ~1e-11 to max_steps (it took 2e6 steps to cover 1e-5
    of tau before). The case: the speed-scale study's reading C (docs/calibration.md) at
    zeta_g = 0.05, the n = 1 orbit at Omega1 = 0.0155487727 (eps2 = 0.994992) moved by the
    monodromy check's step 1e-5 towards the wall (tests/test_floquet_monodromy.py)."""
    from gearfmu.analysis.calibration import parameter_set
    from gearfmu.analysis.family import ParameterFamily
    from gearfmu.analysis.shooting import CHECK_STEP, _check_direction
    from gearfmu.integrate.core import CONTACT2, SLIDE_RETRIES
    from gearfmu.physics.rhs import rhs
    from helpers import EDGE_LAM, EDGE_Y0
    fam = ParameterFamily(parameter_set("C").replace(zeta_g=0.05))
    p = fam.kernel(EDGE_LAM)
    y0 = np.array(EDGE_Y0) + CHECK_STEP * _check_direction(10)
    T = fam.mesh_period(EDGE_LAM)
    cases = {"dop853": lambda it: it.advance(T).status,
             "variational": lambda it: it.advance_variational(T, np.eye(10))[0],
             "radau5": lambda it: it.advance(T).status}
    for method, run in cases.items():
        it = Integrator(fam.model_id, p, y0, 0.0, rtol=1e-11, atol=1e-11, max_steps=100_000,
                        method="radau5" if method == "radau5" else "dop853")
        status = run(it)
        # stopped at the wall (at tau = 0.3899 for DOP853), well before max_steps
        assert status == CONTACT2, method
        assert 0.3 < it.t < 0.4, method
        assert it.n_accepted + it.n_rejected < 20 * SLIDE_RETRIES + 2000, method
        # the state where it stopped: inside the domain, at the wall (eps2 = 0.995 to 1e-6)
        assert rhs(fam.model_id, it.t, it.y, p, np.empty(10)) == 0, method
        assert math.hypot(it.y[3], it.y[4]) == pytest.approx(0.995, abs=1e-6), method
