"""The gravity angle (issue 28, docs/calibration.md section 5): the parameter
``GearPairParams.gravity_angle``, the reading G of the speed scale, the report's study kind.

Exactness:
* theta = 0 is the model before the parameter existed, bit for bit: kernel right-hand sides,
  the static equilibrium and the linearised onset equal the values computed at commit 8f95804
  (hex floats below), and ``PaperMapping(gravity_angle=0)`` is the nominal set;
* the weights are m_i g (sin theta, cos theta).
Validation against independent computations (tolerances from the methods):
* the linearised static equilibrium under gravity at theta is a fixed point of the five-DOF
  kernel (the kernel's new x-components of the weights and the analysis' loads agree);
* the journal bearing is isotropic: the equilibrium and the eight coefficients under a rotated
  load are the rotated ones;
* the onset's dependence on theta: an independent assembly of the linearised model from
  bearings solved for loads along y and rotated onto the actual loads gives the same onset;
* the fit: theta = 40.42 deg puts the onset at 0.195 (issue 28's audit: 40.4 deg), and the
  Hopf points there are 0.1953 / 0.1951 (the audit's numbers, slow test).
"""
import math

import numpy as np
import pytest

from gearfmu.errors import ParameterError
from gearfmu.physics.params import GearPairParams, PaperMapping

P0 = GearPairParams()

# --- computed with the code of commit 8f95804 (before gravity_angle existed):
#     P = GearPairParams(unbalance1=1e-5, unbalance2=2e-6), p = pack(P, omega1=0.1 omega0),
#     rhs5(3.7, Y5, p), rhs6(3.7, Y6, p); static_equilibrium(GearPairParams(), 0.1).journals;
#     onset_speed(GearPairParams(), (0.005, 1.5), n_scan=80, xtol=1e-10)
Y5 = [0.11, -0.23, 1.5, 0.07, 0.31, 0.013, -0.021, 0.05, 0.004, -0.009]
Y6 = [0.11, -0.23, 0.4, 0.07, 0.31, 1.5, 0.013, -0.021, 0.1, 0.004, -0.009, 0.02]
D5 = ['0x1.a9fbe76c8b439p-7', '-0x1.5810624dd2f1bp-6', '0x1.999999999999ap-5', '0x1.0624dd2f1a9fcp-8',
      '-0x1.26e978d4fdf3bp-7', '0x1.d611f01476a4cp-11', '-0x1.721bc3e98f8fbp-4', '0x1.d5d8b77a6d498p-5',
      '0x1.6bf04446bfaddp-14', '0x1.09c78b93c6ed2p-5']
D6 = ['0x1.a9fbe76c8b439p-7', '-0x1.5810624dd2f1bp-6', '0x1.999999999999ap-4', '0x1.0624dd2f1a9fcp-8',
      '-0x1.26e978d4fdf3bp-7', '0x1.47ae147ae147bp-6', '0x1.ce517f28ce98bp-11', '0x1.fcb28d807cc07p-8',
      '0x1.7cd4910205e7fp-17', '0x1.6b08ae9a188bdp-14', '0x1.0343c1f60343cp-7', '0x1.ca9da38cab5b2p-7']
EQ = ['0x1.b2cd9aeb9d80cp-16', '-0x1.b1da4d9244199p-17', '0x1.9304e00368776p-16', '0x1.1b075328d08e3p-14']
ONSET = '0x1.2a6906682ac0bp-4'


def _rhs(P):
    from gearfmu.models.gearpair import pack
    from gearfmu.physics.gearpair import kernels as K
    p = pack(P, omega1=0.1 * P.omega0)
    d5, d6 = np.zeros(10), np.zeros(12)
    assert K.rhs5(3.7, np.array(Y5), p, d5) == 0 and K.rhs6(3.7, np.array(Y6), p, d6) == 0
    return p, d5, d6


def test_theta_zero_is_the_previous_model_bit_for_bit():
    from gearfmu.analysis.linearised import onset_speed, static_equilibrium
    from gearfmu.physics.gearpair import kernels as K
    for P in (GearPairParams(unbalance1=1e-5, unbalance2=2e-6),
              GearPairParams(unbalance1=1e-5, unbalance2=2e-6, gravity_angle=0.0)):
        p, d5, d6 = _rhs(P)
        assert [x.hex() for x in d5] == D5
        assert [x.hex() for x in d6] == D6
        assert p[K.P_GX1] == 0.0 and p[K.P_GX2] == 0.0
        assert p[K.P_G1].hex() == (P.m1 * P.g / (P.k0 * P.clearance)).hex()
    eq = static_equilibrium(P0, 0.1)
    assert [x.hex() for j in eq.journals for x in j] == EQ
    assert onset_speed(P0, (0.005, 1.5), n_scan=80, xtol=1e-10).hex() == ONSET
    assert PaperMapping(gravity_angle=0.0).params() == P0


def test_weights_and_validation():
    assert P0.weights == ((0.0, P0.m1 * P0.g), (0.0, P0.m2 * P0.g))
    th = math.radians(40.0)
    (x1, y1), (x2, y2) = P0.replace(gravity_angle=th).weights
    assert math.hypot(x1, y1) == pytest.approx(P0.m1 * P0.g, rel=1e-15)
    assert math.atan2(x1, y1) == pytest.approx(th, rel=1e-15)          # from +y towards +x
    assert (x2, y2) == pytest.approx((P0.m2 * P0.g * math.sin(th), P0.m2 * P0.g * math.cos(th)), rel=1e-15)
    assert P0.replace(gravity=False, gravity_angle=th).weights == ((0.0, 0.0), (0.0, 0.0))
    for bad in (float("nan"), 3.2, -4.0):
        with pytest.raises(ParameterError, match="gravity_angle"):
            GearPairParams(gravity_angle=bad)
    with pytest.raises(ParameterError, match="gravity_angle"):
        PaperMapping(gravity_angle=math.pi / 2)
    from gearfmu.models.train import TrainParams
    with pytest.raises(ParameterError, match="gravity_angle"):
        TrainParams(gear=P0.replace(gravity_angle=0.1))


def test_equilibrium_under_rotated_gravity_is_a_fixed_point_of_the_kernel():
    """No mesh forcing (k_g = k0, e = 0): the analysis' static state, loaded with the weights at
    theta, has zero accelerations in the five-DOF kernel. Tolerance: the equilibrium solver's
    force balance 1e-9 of the load (EQUILIBRIUM_RTOL), in units of the load / (m1 Cr omega0^2)."""
    from gearfmu.analysis.linearised import static_equilibrium
    from gearfmu.models.gearpair import pack
    from gearfmu.physics.gearpair import kernels as K
    for deg in (40.0, -65.0):
        P = P0.replace(gravity_angle=math.radians(deg), k_cos=(), e_cos=())
        Om = 0.15
        eq = static_equilibrium(P, Om)
        assert eq.loads[0][0] == P.m1 * P.g * math.sin(P.gravity_angle)
        y = eq.state() / P.clearance
        p = pack(P, omega1=Om * P.omega0)
        dy = np.zeros(10)
        assert K.rhs5(0.0, y, p, dy) == 0
        scale = P.m1 * P.g / (P.k0 * P.clearance) / p[K.P_MU1]     # weight of gear 1 as acceleration
        assert np.max(np.abs(dy[5:])) < 1e-8 * scale, (deg, dy[5:] / scale)


def _rot(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def test_bearing_is_rotation_invariant_for_the_load_direction():
    """Equilibrium and (K, C) under the load R(a) W are R(a) x0 and R K R^T, R C R^T, with x0,
    K, C those under W = (0, |W|). Tolerance: the equilibrium to 1e-9 of Cr (its force balance
    1e-9 relative, film stiffness ~ |W| / Cr); the coefficients to 1e-6 of their norm (central
    differences, step 1e-6 Cr: O(step^2) truncation, rounding ~1e-10 / 1e-6)."""
    from gearfmu.physics.bearing import JournalBearing
    brg = JournalBearing(P0.length, P0.diameter, P0.clearance, P0.viscosity)
    W = 0.75 * P0.m1 * P0.g
    for spin in (600.0, -300.0):
        x0 = np.array(brg.static_equilibrium((0.0, W), spin))
        K0, C0 = brg.coefficients(*x0, spin)
        for a in (math.radians(40.42), math.radians(-110.0), 2.5):
            R = _rot(a)
            load = R @ np.array([0.0, W])
            x = np.array(brg.static_equilibrium(tuple(load), spin))
            assert np.allclose(x, R @ x0, rtol=0, atol=1e-9 * P0.clearance), (spin, a)
            Kb, Cb = brg.coefficients(*x, spin)
            assert np.allclose(Kb, R @ K0 @ R.T, rtol=0, atol=1e-6 * np.linalg.norm(K0))
            assert np.allclose(Cb, R @ C0 @ R.T, rtol=0, atol=1e-6 * np.linalg.norm(C0))


def _onset_by_rotation(P, bracket):
    """The linear onset assembled independently of linearised.py's load path: each bearing
    solved for its load magnitude along +y, then rotated onto the load (m_i g sin theta,
    m_i g cos theta -/+ F), F = M1/R1 (torque balance of gear 1 at M10 = M20)."""
    from scipy import optimize

    from gearfmu.analysis.linearised import mass_matrix
    from gearfmu.physics.bearing import JournalBearing
    brg = JournalBearing(P.length, P.diameter, P.clearance, P.viscosity)
    th, g, F = P.gravity_angle, P.g, P.M1.M0 / P.R1
    loads = (np.array([P.m1 * g * math.sin(th), P.m1 * g * math.cos(th) - F]),
             np.array([P.m2 * g * math.sin(th), P.m2 * g * math.cos(th) + F]))
    M = mass_matrix(P)

    def growth(Om):
        w1 = Om * P.omega0
        K = np.zeros((5, 5))
        C = np.zeros((5, 5))
        K[2, 2], C[2, 2] = P.k0, P.c_g
        for L, spin, idx in zip(loads, (w1, -w1 / P.gear_ratio), ([0, 1], [3, 4])):
            W = float(np.hypot(*L))
            R = _rot(math.atan2(-L[0], L[1]))          # R (0, W) = L
            x0 = brg.static_equilibrium((0.0, W), spin)
            Kb, Cb = brg.coefficients(*x0, spin)
            K[np.ix_(idx, idx)] += R @ Kb @ R.T
            C[np.ix_(idx, idx)] += R @ Cb @ R.T
        Mi = np.linalg.inv(M)
        A = np.block([[np.zeros((5, 5)), np.eye(5)], [-Mi @ K, -Mi @ C]])
        return np.max(np.linalg.eigvals(A).real)

    return optimize.brentq(growth, *bracket, xtol=1e-12)


@pytest.mark.parametrize("deg", [0.0, 25.0, 40.42, -30.0])
def test_onset_dependence_on_theta_against_rotated_bearings(deg):
    """Tolerance 2e-6 relative: the two paths differ by the coefficients' central-difference
    error (~1e-9..1e-6 of |K|, test above) moving the root of the growth rate."""
    from gearfmu.analysis.calibration import mapping_G, onset
    P = mapping_G(math.radians(deg)).params()
    on = onset(P)
    assert on is not None
    assert _onset_by_rotation(P, (0.9 * on, 1.1 * on)) == pytest.approx(on, rel=2e-6)


def test_fit_of_theta_to_the_onset():
    """theta fitted to 0.195: 40.42 deg (issue 28's independent audit: 40.4, to its 3 digits);
    k0 balances the weight's part along the line of action at M20 = 0.0163."""
    from gearfmu.analysis.calibration import onset, reading
    _, mp, pname, th = reading("G")
    assert pname == "theta"
    assert math.degrees(th) == pytest.approx(40.4, abs=0.05)
    assert onset(mp.params()) == pytest.approx(0.195, abs=1e-6)
    P = mp.params()
    assert P.k0 * P.clearance == pytest.approx(P.m1 * P.g * math.cos(th) / 0.0163, rel=1e-14)
    Q = PaperMapping(gravity_angle=th, M20=0.0163).params()
    assert Q.M1.M0 / Q.R1 == pytest.approx(Q.weights[0][1], rel=1e-14)      # the balance remark


@pytest.mark.slow
def test_hopf_points_at_the_fitted_theta():
    """The Hopf points of the n = 1 branch at theta = 40.42 deg, n1 = 32: 0.1953 (zeta_g 0.05)
    and 0.1951 (0.005), issue 28's audit and docs/calibration.md section 5; half a unit of the
    last digit (continuation to 1e-9, fit moves the onset < 1e-6)."""
    from gearfmu.analysis.calibration import hopf_points, reading
    _, mp, _, _ = reading("G")
    on, h, hz = hopf_points(mp.params())
    assert on == pytest.approx(0.195, abs=1e-6)
    assert h == pytest.approx(0.1953, abs=5e-5)
    assert hz == pytest.approx(0.1951, abs=5e-5)


# ------------------------------------------------------------------ issue 28 part 3: Fig. 9(a)
def test_fig9a_inset_at_0_05_is_the_unstable_n1_orbit():
    """Omega1 = 0.05 lies inside the flip range of Fig. 9(a)'s n = 1 branch (0.030-0.063, the
    report): the 300-period transient leaves the unstable orbit, so the inset shoots from the
    static state. The orbit found is periodic (the force closes over one mesh period, to the
    Newton tolerance of the state, 1e-9 relative) and unstable (a multiplier outside the unit
    circle); its peak is above the static value (Fig. 9: "far from the static value 1")."""
    from gearfmu.report.jobs import job_force_history
    h = job_force_history(P0, 0.05)
    assert h["start"] == "static" and not h["stable"]
    assert h["t"][0] == 0.0 and h["t"][-1] == pytest.approx(1.0, abs=1e-12)
    assert h["F"][-1] == pytest.approx(h["F"][0], rel=1e-6)
    assert h["F_max"] > 1.0
    # a stable speed keeps the transient start (the earlier insets unchanged)
    assert job_force_history(P0, 0.07)["start"] == "transient"


# ------------------------------------------------------------------ the report's study kind
def _finish(readings):
    """The gravity_angle kind's section from given job results (numbers made up per case)."""
    from gearfmu.report.common import StudyResult
    from gearfmu.report.gravity_angle import GravityAngle
    from gearfmu.scenario.study import load_paper_scenarios
    sc = load_paper_scenarios(only=["speed_scale_gravity"])[0][1]
    jobs = {"theta": {"theta": 0.7055, "onset": 0.195, "curve": [(0, 0.0729), (40, 0.193)],
                      "onset_minus": 0.18}}
    for n1 in sc.study["n1"]:
        d = readings[n1]
        jobs[(n1, "hopf")] = {k: d[k] for k in ("onset", "hopf", "hopf_z005", "stable_below_hopf",
                                                "stable_below_hopf_z005")}
        jobs[(n1, "cascade")] = {k: d[k] for k in ("flip1_z005", "flip2_z005")}
    res = StudyResult(sc.name, sc.title)
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as d:
        GravityAngle().finish(sc, jobs, {}, Path(d), res)
    return res


def _reading(flip1, stable=True, hopf=0.197):
    return {"onset": 0.195, "hopf": hopf, "hopf_z005": 0.195, "stable_below_hopf": stable,
            "stable_below_hopf_z005": stable, "flip1_z005": flip1, "flip2_z005": 1.12 * flip1}


def test_gravity_study_verdict_needs_every_printed_speed_and_the_stable_orbit():
    # n1 fit: the candidate nearest (log ratio) to the middle 0.09 of 0.08-0.1 is chosen
    rs = {32: _reading(0.0266), 11: _reading(0.0797), 10: _reading(0.0878), 9: _reading(0.0977)}
    res = _finish(rs)
    assert res.numbers["n1_fit"] == 10
    assert res.numbers["n1_relation"] == pytest.approx(32 * 0.0266 / 0.09)
    assert res.numbers["consistent"] == [10]
    text = "\n".join(res.findings)
    assert "0.0878 (ratio 0.976; fitted)" in text           # 0.0878 / 0.09
    # the same numbers with the n = 1 orbit unstable below the Hopf point: not consistent
    rs = {32: _reading(0.0266), 11: _reading(0.0797, stable=False),
          10: _reading(0.0878, stable=False), 9: _reading(0.0977, stable=False)}
    res = _finish(rs)
    assert res.numbers["consistent"] == []
    assert "no second parameter set is shipped" in res.findings[-1]
    assert "stable n = 1 window before the Hopf point" in res.findings[-1]
    # a Hopf point 4 % off the paper's 0.198 is a miss (SHIP_TOL 3 %)
    rs = {32: _reading(0.0266), 11: _reading(0.0797, hopf=0.21),
          10: _reading(0.0878, hopf=0.198 * 1.04), 9: _reading(0.0977, hopf=0.21)}
    assert _finish(rs).numbers["consistent"] == []
