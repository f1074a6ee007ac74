"""Analyses of recorded responses (gearfmu.postprocess): orbits, spectra, whirl, mesh force,
Poincare sections and the classification of motion.

Exactness (tight; closed forms and known answers):
* classification of synthetic section points with known answers: fixed point and period-2/4/8
  cycles of the logistic map (with noise below and above the tolerance), quasi-periodic torus
  sections from two incommensurate frequencies, chaos of the logistic map at r = 3.9 and of
  the Henon map (Lyapunov estimates against the exact exponent), a slowly turning curve and a
  decaying spiral;
* spectra and whirl of synthetic phasors (frequency, direction, amplitude);
* Poincare sections: stroboscopic points are the integrator's states at the section times;
  hyperplane crossings lie on the plane; the mesh-angle section from a general hyperplane
  equals the dedicated event; the cubic-Hermite estimate from samples converges to the exact
  event crossings at the stated rate.
Validation (the gear pair against the paper's relations; tolerances the physics supports):
* nominal five-DOF model at Omega1 = 0.02: period-1 (stroboscopic spread ~1e-9 Cr);
* the period-doubling cascade of this parameter set (paper Fig. 11 shows one at 0.08-0.11 for
  the paper's unprinted parameters): period-2 at Omega1 = 0.03, period-4 at 0.035, chaos at
  0.05 (nominal), period-2 at 0.045 with M20 = 0.026455;
* oil whirl at Omega1 = 0.15 (five- and six-DOF): amplitude near the clearance, whirl ratio
  just below 0.5, and the mesh-force peak far above its static value (Fig. 9).
"""
import math

import numpy as np
import pytest

from gearfmu.errors import ParameterError
from gearfmu.models.gearpair import GearPair5, GearPair6
from gearfmu.physics.params import GearPairParams, TorqueLaw
from gearfmu.postprocess import Orbit, classify, columns, correlation_dimension, forcing_period, gear_orbits, hermite_section, hyperplane_section, kernel_points, mesh_angle_section, mesh_force_ratio, mesh_force_stats, orbit, plot_bifurcation, plot_orbits, plot_section, plot_spectrum, plot_time_history, spectrum, static_mesh_force, stroboscopic_samples, stroboscopic_section, whirl

P0 = GearPairParams()
W0 = P0.omega0
CR = P0.clearance


# ------------------------------------------------------------------------------------------
# synthetic section data with known answers
# ------------------------------------------------------------------------------------------
def logistic(r, n=400, transient=3000, x=0.3):
    for _ in range(transient):
        x = r * x * (1 - x)
    out = np.empty(n)
    for k in range(n):
        x = r * x * (1 - x)
        out[k] = x
    return out


def logistic_lyapunov(r, n=200000, x=0.3):
    """Exact exponent by the orbit average of log|f'(x)| = log|r (1 - 2x)|."""
    for _ in range(1000):
        x = r * x * (1 - x)
    s = 0.0
    for _ in range(n):
        x = r * x * (1 - x)
        s += math.log(abs(r * (1 - 2 * x)))
    return s / n


def torus_section(n=500, rho=(math.sqrt(5) - 1) / 2, noise=0.0, seed=0):
    """Stroboscopic samples (period 2 pi / omega1) of a motion with two incommensurate
    frequencies omega1, omega2 = rho omega1: the section map is a rotation by 2 pi rho on a
    (deformed) closed curve."""
    th = 2 * np.pi * rho * np.arange(n) + 0.3
    P = np.column_stack([np.cos(th) + 0.3 * np.cos(2 * th),
                         np.sin(th) + 0.2 * np.sin(3 * th) + 0.1 * np.cos(th) ** 2,
                         0.5 * np.cos(th + 1.0)]) + 1.5
    return P + noise * np.random.default_rng(seed).normal(size=P.shape)


@pytest.mark.parametrize("r, period", [(2.8, 1), (3.2, 2), (3.5, 4), (3.56, 8)])
@pytest.mark.parametrize("noise", [0.0, 1e-6, 1e-4])
def test_classify_logistic_cycles(r, period, noise):
    """Period-n cycles of the logistic map, with noise below the tolerance (1e-3 of the
    attractor size): the period and the number of distinct points are exact."""
    x = logistic(r) + noise * np.random.default_rng(1).normal(size=400)
    c = classify(x)
    assert c.kind == "periodic" and c.period == period and c.n_distinct == period, c
    assert c.label == f"period-{period}"


def test_classify_fixed_point_in_state_space_with_noise():
    """A fixed point in 3-D with noise 1e-5 (far below tol = 1e-3 x |x|) is period-1; with
    noise 1e-2 above the tolerance it is not called periodic nor chaotic but 'noisy'."""
    rng = np.random.default_rng(2)
    x0 = np.array([0.6, -0.2, 0.3])
    quiet = classify(x0 + 1e-5 * rng.normal(size=(300, 3)))
    assert quiet.label == "period-1" and quiet.n_distinct == 1
    loud = classify(x0 + 1e-2 * rng.normal(size=(300, 3)))
    assert loud.kind == "noisy", loud


@pytest.mark.parametrize("n, noise", [(500, 0.0), (300, 0.0), (500, 1e-3), (500, 1e-2)])
def test_classify_quasi_periodic_torus(n, noise):
    """Torus section (golden-mean rotation on a deformed closed curve): many distinct points,
    correlation dimension ~1, nearest neighbours do not separate (stretch ~0, growth ~1),
    Lyapunov estimate ~0."""
    c = classify(torus_section(n, noise=noise))
    assert c.kind == "quasi-periodic", c
    assert c.n_distinct > 0.9 * n
    # noise of 1e-2 (about the tolerance) thickens the curve at the smallest scales
    assert abs(c.dimension - 1.0) < (0.15 if noise < 1e-2 else 0.3)
    assert abs(c.stretch) < 0.2 and c.growth < 2.5
    if noise == 0.0:
        assert abs(c.lyapunov) < 0.02


def test_classify_quasi_periodic_slow_rotation_and_near_resonance():
    """A rotation number near 1/100 (points crawl along the curve) and a slow rotation whose
    step is *below* the tolerance: neither is mistaken for period-1, because periodic also
    requires the points to form that many clusters."""
    near = classify(torus_section(500, rho=math.sqrt(2) / 100))
    assert near.kind == "quasi-periodic"
    th = 2 * np.pi * 1e-4 * np.arange(400)
    slow = np.column_stack([np.cos(th), np.sin(th)]) + 1.0
    c = classify(slow)
    assert np.max(np.linalg.norm(np.diff(slow, axis=0), axis=1)) < c.tol    # steps below tol
    assert c.kind == "quasi-periodic" and c.n_distinct > 20, c


@pytest.mark.parametrize("r", [3.9, 3.7])
def test_classify_logistic_chaos(r):
    """Logistic map chaos: chaotic, with the Rosenstein estimate of the largest Lyapunov
    exponent within 0.05 of the exact orbit average of log|f'| (0.494 at r = 3.9)."""
    c = classify(logistic(r, n=500))
    assert c.kind == "chaotic", c
    assert c.stretch > 0.8 and c.n_distinct > 100
    assert abs(c.lyapunov - logistic_lyapunov(r)) < 0.05, (c.lyapunov, logistic_lyapunov(r))


def test_classify_chaos_with_noise_banded_and_henon():
    """Chaos stays chaotic with small noise (1e-3), in its two-band form (r = 3.6: separation
    saturates at a band's size), and for the Henon map (2-D, lambda = 0.419)."""
    rng = np.random.default_rng(3)
    assert classify(logistic(3.9, 500) + 1e-3 * rng.normal(size=500)).kind == "chaotic"
    assert classify(logistic(3.6, 500)).kind == "chaotic"
    x, y, pts = 0.1, 0.1, []
    for i in range(1500):
        x, y = 1 - 1.4 * x * x + y, 0.3 * x
        if i >= 500:
            pts.append((x, y))
    c = classify(np.array(pts))
    assert c.kind == "chaotic" and abs(c.lyapunov - 0.419) < 0.05 and 1.0 < c.dimension < 1.4, c


def test_classify_transient_and_unresolved():
    """A decaying spiral (not settled) is 'transient'; too few points are 'unresolved';
    bad input raises ParameterError."""
    k = np.arange(400)
    q = 0.995 ** k
    spiral = np.column_stack([q * np.cos(0.3 * k), q * np.sin(0.3 * k)]) * 0.1 + 1.0
    c = classify(spiral)
    assert c.kind == "transient" and c.drift < 0.5, c
    assert classify(logistic(3.9, n=20)).kind == "unresolved"
    with pytest.raises(ParameterError):
        classify(np.array([[1.0, np.nan], [0.0, 1.0]]))
    with pytest.raises(ParameterError):
        classify(np.ones((1, 2)))


def test_correlation_dimension_of_curve_and_clusters():
    th = np.random.default_rng(4).uniform(0, 2 * np.pi, 800)
    assert abs(correlation_dimension(np.column_stack([np.cos(th), np.sin(th)])) - 1.0) < 0.1
    sq = np.random.default_rng(5).uniform(0, 1, (1200, 2))
    assert abs(correlation_dimension(sq) - 2.0) < 0.2


# ------------------------------------------------------------------------------------------
# records, orbits, spectra, whirl, mesh force
# ------------------------------------------------------------------------------------------
def test_columns_from_cosim_record_and_orbit_normalisation():
    t = np.linspace(0, 1, 11)
    rec = {"time": t, "gear.u1": CR * np.cos(t), "gear.v1": CR * np.sin(t),
           "gear.u2": 0.5 * CR * np.ones(11), "gear.v2": np.zeros(11)}
    tt, u1 = columns(rec, "time", "u1", prefix="gear.")
    np.testing.assert_array_equal(tt, t)
    o1, o2 = gear_orbits(rec, CR, prefix="gear.", t_start=0.5)
    assert o1.t[0] == pytest.approx(0.5) and o1.max_eccentricity == pytest.approx(1.0)
    assert o2.centre == pytest.approx((0.5, 0.0)) and o2.amplitude == pytest.approx(0.0)
    with pytest.raises(KeyError, match="gear.w"):
        columns(rec, "w", prefix="gear.")
    structured = np.zeros(3, dtype=[("time", float), ("gear.u1", float)])
    assert columns(structured, "u1", prefix="gear.")[0].shape == (3,)


def test_spectrum_and_whirl_of_synthetic_orbit():
    """z = forward whirl at 0.4321 f_spin (amplitude 0.8) + synchronous unbalance (0.1) +
    mesh-frequency ripple (n1 = 32, 0.05): ratio to 1e-4, direction, amplitude to 3 %."""
    f_spin = 50.0
    omega1 = 2 * np.pi * f_spin
    t = np.arange(0, 4.0, 1 / (64 * 32 * f_spin / 16))
    z = (0.8 * np.exp(2j * np.pi * 0.4321 * f_spin * t) + 0.1 * np.exp(2j * np.pi * f_spin * t)
         + 0.05 * np.exp(2j * np.pi * 32 * f_spin * t))
    w = whirl(t, z.real, z.imag, omega1)
    assert w.ratio == pytest.approx(0.4321, abs=1e-4)
    assert w.direction == "forward" and w.amplitude == pytest.approx(0.8, rel=0.03)
    assert w.power_fraction > 0.95 and w.resolution == pytest.approx(1 / (4.0 * f_spin), rel=1e-3)
    # the same orbit seen with the gear spinning clockwise is a backward whirl
    assert whirl(t, z.real, z.imag, -omega1).direction == "backward"
    # Welch on a real signal: one-sided, amplitude of a cosine
    s = spectrum(t, 0.3 * np.cos(2 * np.pi * 7.0 * t), method="welch", nperseg=4096)
    assert s.onesided and s.f.min() >= 0
    i = np.argmax(s.power)
    assert s.f[i] == pytest.approx(7.0, abs=s.resolution) and s.amplitude[i] == pytest.approx(0.3, rel=0.2)
    with pytest.raises(ParameterError, match="uniform"):
        spectrum(np.r_[t[:10], t[10:20] + 1e-4], np.ones(20))


def test_mesh_force_ratio_and_stats():
    F0 = static_mesh_force(P0)
    assert F0 == pytest.approx(P0.M1.M0 / P0.R1)
    t = np.linspace(0, 1, 1001)
    F = F0 * (1 + 1.5 * np.sin(2 * np.pi * 5 * t))
    st = mesh_force_stats(t, F, F0)
    assert st.max_ratio == pytest.approx(2.5, rel=1e-5) and st.min_ratio == pytest.approx(-0.5, rel=1e-4)
    assert st.dynamic_ratio == pytest.approx(1.5, rel=1e-4) and 0.0 < st.contact_loss_fraction < 0.5
    np.testing.assert_allclose(mesh_force_ratio(F, F0), F / F0)
    with pytest.raises(ParameterError):
        mesh_force_ratio(F, 0.0)


# ------------------------------------------------------------------------------------------
# Poincare sections on the models: exactness
# ------------------------------------------------------------------------------------------
def test_stroboscopic_points_are_states_at_section_times():
    """Each stroboscopic point equals the state of a separate run that ends exactly at that
    section time (a step end), to the integrator tolerance."""
    m = GearPair5(P0, omega1=0.03 * W0)
    x0 = m.static_state()
    sec = stroboscopic_section(m, x0, 5, transient=20)
    T = m.mesh_period
    np.testing.assert_allclose(sec.t, np.arange(20, 25) * T, rtol=1e-15)
    for k in (0, 4):
        end = m.simulate(x0, (0.0, (20 + k) * T), n_out=2).x[-1]
        np.testing.assert_allclose(sec.x[k, :5], end[:5], atol=1e-7 * CR)
    np.testing.assert_array_equal(sec.final_state, sec.x[-1])
    # a record on a grid that divides T_M gives the same points by selection, never
    # interpolation; a grid that does not divide T_M is refused
    tt = np.arange(0, 25 * 8 + 1) * T / 8
    rec = m.simulate(x0, (0, tt[-1]), t_eval=tt)
    picked = stroboscopic_samples(rec.t, rec.x, T, transient=20, names=m.state_names)
    np.testing.assert_allclose(picked.x[:5, :5], sec.x[:, :5], atol=1e-7 * CR)
    with pytest.raises(ParameterError, match="multiple of the record step"):
        stroboscopic_samples(rec.t, rec.x, T * 1.03)


def test_forcing_period_of_the_stroboscopic_map():
    """The map's period is T_M for the nominal set, the spin period n1 T_M with an unbalance
    on gear 1, twice that with one on gear 2 (R2 = 2 R1); an incommensurate torque ripple has
    no stroboscopic map."""
    om = 0.05 * W0
    TM = GearPair5(P0, omega1=om).mesh_period
    assert forcing_period(GearPair5(P0, omega1=om)) == TM
    assert forcing_period(GearPair5(P0.replace(unbalance1=10e-6), omega1=om)) == pytest.approx(32 * TM, rel=1e-12)
    assert forcing_period(GearPair5(P0.replace(unbalance2=5e-6), omega1=om)) == pytest.approx(64 * TM, rel=1e-12)
    ripple = P0.replace(M1=TorqueLaw(M0=P0.M1.M0, A_t=1.0, nu=om * math.sqrt(2)))
    with pytest.raises(ParameterError, match="commensurate"):
        forcing_period(GearPair5(ripple, omega1=om))
    m = GearPair5(P0.replace(unbalance1=10e-6), omega1=om)
    sec = stroboscopic_section(m, m.static_state(), 3)
    np.testing.assert_allclose(np.diff(sec.t), 32 * TM, rtol=1e-12)


def test_hyperplane_sections_exact_crossings():
    """(c) General hyperplanes: SI crossings lie on the plane to rounding; the mesh-angle
    family written as a general plane (phi1 with period 2 pi / n1) equals the dedicated event,
    and a plane mixing kernel coordinates (phi2) is mapped correctly."""
    m6 = GearPair6(P0)
    om = 0.15 * W0
    x0 = m6.static_state(om)
    TM = 2 * np.pi / (P0.n1 * om)
    dur = 60 * TM
    ref = mesh_angle_section(m6, x0, dur, transient=20 * TM)
    gen = hyperplane_section(m6, x0, dur, {"phi1": 1.0}, 0.0, period=2 * np.pi / P0.n1, transient=20 * TM)
    assert len(ref) == len(gen) == 60
    np.testing.assert_allclose(gen.t, ref.t, rtol=0, atol=1e-15)
    phase = np.mod(P0.n1 * ref.column("phi1") + 1e-3, 2 * np.pi) - 1e-3
    assert np.max(np.abs(phase)) < 1e-9
    g2 = hyperplane_section(m6, x0, dur, {"phi2": 1.0}, 0.0, period=2 * np.pi / 64, transient=20 * TM)
    ph2 = np.mod(64 * g2.column("phi2") + 1e-3, 2 * np.pi) - 1e-3
    assert len(g2) > 50 and np.max(np.abs(ph2)) < 1e-8
    # five-DOF: u1 = 0 crossed upwards during the whirl, once per whirl revolution
    m5 = GearPair5(P0, omega1=om)
    Ts = 2 * np.pi / om
    s5 = hyperplane_section(m5, m5.static_state(), 40 * Ts, {"u1": 1.0}, 0.0, transient=60 * Ts)
    assert np.max(np.abs(s5.column("u1"))) < 1e-12 * CR
    assert np.all(s5.column("u1_dot") > 0)
    assert abs(len(s5) - 40 * 0.499) <= 1.5


def test_hermite_section_from_samples_converges_to_event():
    """(b) From samples only: crossing times of the cubic-Hermite estimate against the exact
    event crossings of the torque-driven model in its whirl (speed ripple present). Measured:
    6e-11 T_M at h = T_M / 6, falling about 8x per halving of h (order 3-4); positions
    (Hermite with recorded rates) within 2e-8 Cr."""
    m6 = GearPair6(P0)
    om = 0.15 * W0
    TM = 2 * np.pi / (P0.n1 * om)
    x0 = m6.simulate(m6.static_state(om), (0, 100 * TM), n_out=2).x[-1]
    exact = mesh_angle_section(m6, x0, 150 * TM, t0=100 * TM)
    errs = []
    for N in (6, 12):
        tt = 100 * TM + np.arange(0, 150 * N + 1) * TM / N
        rec = m6.simulate(x0, (tt[0], tt[-1]), t_eval=tt)
        rates = np.full_like(rec.x, np.nan)
        rates[:, :6] = rec.x[:, 6:]
        est = hermite_section(rec.t, rec["phi1"], rec["omega1"], n1=P0.n1, states=rec.x, rates=rates,
                              names=m6.state_names)
        k = min(len(est), len(exact))
        assert k >= 149
        errs.append(np.max(np.abs(est.t[:k] - exact.t[:k])) / TM)
        assert np.max(np.abs(est.x[:k, [0, 1]] - exact.x[:k, [0, 1]])) < 2e-8 * CR
    assert errs[0] < 1e-9 and errs[1] < errs[0] / 5, errs


# ------------------------------------------------------------------------------------------
# the gear pair: validation
# ------------------------------------------------------------------------------------------
def _section(Omega1, params=P0, n=200, transient=600):
    m = GearPair5(params, omega1=Omega1 * W0)
    sec = stroboscopic_section(m, m.static_state(), n, transient=transient)
    return m, sec, classify(kernel_points(m, sec))


def test_gear_pair_period1_at_Omega1_002():
    """Nominal five-DOF model at Omega1 = 0.02, 300 mesh periods from the static state: the
    stroboscopic points of both journals agree to ~1e-9 Cr (transient and integrator
    tolerance): period-1."""
    m, sec, c = _section(0.02, n=100, transient=300)
    assert c.label == "period-1" and c.n_distinct == 1
    for name in ("u1", "v1", "u2", "v2"):
        assert np.ptp(sec.column(name)) < 1e-8 * CR
    assert c.recurrence < 1e-3        # the spread is < 1e-3 of the tolerance


def test_gear_pair_period_doubling_cascade():
    """This parameter set's cascade (nominal M20 = 0.0185): period-1 at 0.025, period-2 at
    0.03, period-4 at 0.035, chaos at 0.05 (positive Lyapunov exponent of the section map);
    with M20 = 0.026455 period-2 at 0.045. The paper's Fig. 11 cascade lies at 0.08-0.11 for
    its unprinted parameters; the sequence, not the speeds, is what carries over."""
    labels = {Om: _section(Om)[2] for Om in (0.025, 0.03, 0.035, 0.05)}
    assert [labels[Om].label for Om in (0.025, 0.03, 0.035)] == ["period-1", "period-2", "period-4"]
    chaos = labels[0.05]
    assert chaos.kind == "chaotic" and chaos.lyapunov > 0.1 and chaos.dimension > 1.5, chaos
    m, sec, c = _section(0.045, params=P0.with_normalised_torque(0.026455))
    assert c.label == "period-2"
    pts = kernel_points(m, sec)
    assert np.linalg.norm(pts[0] - pts[1]) > 50 * c.tol        # two well separated points


def test_gear_pair_oil_whirl_at_Omega1_015():
    """Oil whirl at Omega1 = 0.15 (nominal): after 100 revolutions the driving journal whirls
    forward at a radius of 0.93 Cr with whirl ratio 0.4991; five- and six-DOF models agree.

    Tolerances: the ratio must lie in (0.47, 0.5]. The film force depends on the journal
    velocity relative to the frame turning at phi'/2 (docs/physics.md section 2.1), so a
    circular whirl at exactly half the spin speed carries no film damping; the self-excited
    whirl settles at or just below 0.5 (the paper: "almost half"). The spectral resolution
    (100 revolutions: 0.01 of f_spin, refined by peak interpolation) is far inside that band;
    the two models agree to 1e-4. Amplitude near the clearance: max eccentricity > 0.85. The
    mesh force peaks at over twice its static value (Fig. 9's 'great deviation from one')."""
    om = 0.15 * W0
    Ts = 2 * np.pi / om
    TM = Ts / P0.n1
    tt = 100 * Ts + np.arange(0, 100 * P0.n1 * 2) * TM / 2
    m5 = GearPair5(P0, omega1=om)
    x5 = m5.simulate(m5.static_state(), (0, tt[0]), n_out=2).x[-1]
    r5 = m5.simulate(x5, (tt[0], tt[-1]), t_eval=tt)
    w5 = whirl(r5.t, r5["u1"] / CR, r5["v1"] / CR, om)
    o1, _ = gear_orbits(r5, CR)
    assert 0.47 < w5.ratio <= 0.5 and w5.direction == "forward", w5
    assert w5.power_fraction > 0.9 and w5.amplitude > 0.85 and o1.max_eccentricity > 0.85
    mf = mesh_force_stats(r5.t, r5["F_mesh"], static_mesh_force(P0))
    assert mf.max_ratio > 2.0
    m6 = GearPair6(P0)
    x6 = m6.simulate(m6.static_state(om), (0, tt[0]), n_out=2).x[-1]
    r6 = m6.simulate(x6, (tt[0], tt[-1]), t_eval=tt)
    w6 = whirl(r6.t, r6["u1"], r6["v1"], r6["omega1"])
    assert abs(w6.ratio - w5.ratio) < 1e-4 and w6.direction == "forward"
    # at the mesh section the whirl (incommensurate with the mesh) is quasi-periodic
    sec = mesh_angle_section(m6, x6, 150 * TM, t0=tt[0])
    c = classify(kernel_points(m6, sec, drop=("phi1",)))
    assert c.kind == "quasi-periodic" and abs(c.dimension - 1) < 0.3, c


# ------------------------------------------------------------------------------------------
# plotting helpers
# ------------------------------------------------------------------------------------------
def _is_png(path):
    with open(path, "rb") as fh:
        return fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_plot_helpers_return_figures_and_write_png(tmp_path):
    th = np.linspace(0, 2 * np.pi, 200)
    o = Orbit(th, 0.5 * np.cos(th), 0.5 * np.sin(th))
    fig = plot_orbits([o, orbit(th, 0.2 * CR * np.cos(th), 0.1 * CR * np.sin(th), CR)], path=tmp_path / "o.png")
    assert len(fig.axes[0].lines) == 3 and _is_png(tmp_path / "o.png")      # circle + 2 orbits
    fig = plot_time_history(th, {"a": np.sin(th), "b": np.cos(th)}, path=tmp_path / "t.png")
    assert len(fig.axes[0].lines) == 2 and _is_png(tmp_path / "t.png")
    t = np.arange(4096) / 1000.0
    spec = spectrum(t, np.exp(2j * np.pi * 20 * t), method="fft")
    fig = plot_spectrum(spec, f_spin=40.0, path=tmp_path / "s.png")
    assert len(fig.axes[0].lines) == 5 and _is_png(tmp_path / "s.png")       # spectrum + 4 markers
    # the log axis' decades in plain text (no mathtext), minor ticks off
    fmt = fig.axes[0].yaxis.get_major_formatter()
    assert [fmt(y) for y in (1e-5, 1.0, 100.0, 3e-5)] == ["10\u207b\u2075", "10\u2070", "10\u00b2", ""]
    assert len(fig.axes[0].yaxis.get_minorticklocs()) == 0
    fig = plot_section(torus_section(100), path=tmp_path / "p.png")
    assert fig.axes[0].lines[0].get_xdata().size == 100 and _is_png(tmp_path / "p.png")
    fig = plot_bifurcation({"up": ([1.0, 2.0], [np.ones((3, 2)), None]), "down": ([2.0], [np.zeros((2, 2))])},
                           path=tmp_path / "b.png", failed={"up": [2.0]})
    assert len(fig.axes) == 2 and fig.axes[0].lines[0].get_xdata().size == 3
    assert _is_png(tmp_path / "b.png")


def test_whirl_amplitude_is_the_orbit_radius_off_the_frequency_bins():
    """A whirl of mean radius 0.962 whose radius breathes by 5 % (a real orbit's does), at a
    frequency between spectral bins (0.49 f_spin over a 0.4 s window), plus a mean offset, a
    backward component and a mesh ripple. The amplitude is the orbit's mean radius: the
    least-squares fit leaves the breathing's leakage over its 2.8 cycles in the window,
    0.05 / (2 pi 2.8) ~ 0.3 %; the spectral peak height (the former estimate) reads 0.983,
    2.2 % high."""
    f_spin = 100.0
    f_w = 0.49 * f_spin
    t = np.arange(0.0, 0.8, 1e-4)
    ph = 2 * np.pi * f_w * t + 0.3
    z = 0.1 + 0.05j + 0.962 * np.exp(1j * ph) * (1 + 0.05 * np.sin(2 * np.pi * 7 * t)) \
        + 0.05 * np.exp(-1j * ph) + 0.01 * np.exp(1j * 2 * np.pi * 32 * f_spin * t)
    w = whirl(t, z.real, z.imag, 2 * np.pi * f_spin, t_start=0.4)
    assert w.direction == "forward" and w.ratio == pytest.approx(0.49, abs=w.resolution)
    assert w.amplitude == pytest.approx(0.962, rel=5e-3)
