"""Floquet multipliers of shoot and continue_orbit against the flow they belong to (issue 22).

Oracle: the monodromy by central differences of the flow map (``FlowMap.central_monodromy``)
at the orbit found, at integrator tolerance 1e-13 with step h = 1e-5 (normalised units):
its truncation error is O(h^2) and the integration noise ~1e-13 / h, together below 1e-7 on
every orbit here (measured: 6e-8 on the period-2 orbit, 2e-8 on the others). shoot and
continue_orbit run at their default tolerances (1e-11, variational monodromy); their
multipliers must equal the oracle's to 1e-5 relative to max(1, |mu|) (the issue's
tolerance; the measured differences are 1e-8 to 4e-8).

Orbits (nominal set ``GearPairParams()``, paper eq. 18; test_analysis_bifurcations.py
locates its bifurcations):
* constant solutions: no transmission error and constant mesh stiffness, where the static
  state is the fixed point of the period map (paper Fig. 6(b)), at the issue's Omega1 =
  0.045 and 0.04001 and at 0.0728, just below the linear onset 0.07285 (the Hopf point of
  the constant branch). There the multipliers also equal exp(lambda T_M) with lambda the
  eigenvalues of the linearised model (eqs. 19-20, ``linear_model``), an independent
  assembly of the same linear system: Floquet theory of a constant-coefficient system;
* a period-1 rattling orbit at Omega1 = 0.045 (unstable: |mu| = 1.80);
* the stable period-2 orbit at Omega1 = 0.032 (born at the flip at 0.02999);
* the period-1 orbit at Omega1 = 0.0745, just below its Hopf point 0.07504, and the Hopf
  point located by continue_orbit.
Before the fix (variational equations without error control of their own) the constant
solutions gave |mu| = 8.9e4 at 0.045 and 36.6 at 0.04001 instead of 0.976 and 0.967.

The self-check (``PeriodicOrbit.check``, ``MonodromyCheckWarning``): passes on all these
orbits (every test here turns the warning into an error), and fails with both numbers in
its message when the monodromy is corrupted.
"""
import warnings

import numpy as np
import pytest

from gearfmu.analysis.continuation import ContinuationOptions, continue_orbit
from gearfmu.analysis.family import ParameterFamily
from gearfmu.analysis.linearised import linear_model
from gearfmu.analysis.shooting import (CHECK_THRESHOLD, FlowMap, MonodromyCheckWarning,
                                       ShootingOptions, check_monodromy, shoot,
                                       sort_multipliers)
from gearfmu.physics.params import GearPairParams
from helpers import EDGE_LAM, EDGE_Y0, GRAZE_LAM, GRAZE_Y0

P0 = GearPairParams()
P_CONST = P0.replace(e_cos=(), k_cos=())
TOL = 1e-5                       # the tolerance, relative to max(1, |mu|)
ORACLE = ShootingOptions(rtol=1e-13, atol=1e-13)
ORACLE_STEP = 1e-5

pytestmark = pytest.mark.filterwarnings("error::gearfmu.analysis.shooting.MonodromyCheckWarning")


def _oracle(fam, orb):
    """Multipliers of the central-difference monodromy of the flow map at ``orb``."""
    flow = FlowMap(fam.model_id, fam.kernel(orb.lam), orb.T, ORACLE)
    _, M = flow.central_monodromy(orb.y0, ORACLE_STEP)
    return np.linalg.eigvals(M)


def _mismatch(mu, ref):
    """max |mu_i - ref_pi(i)| / max(1, |ref|) over a greedy matching, largest first."""
    ref = list(np.asarray(ref, dtype=complex))
    err = 0.0
    for x in sorted(np.asarray(mu, dtype=complex), key=lambda z: -abs(z)):
        k = int(np.argmin([abs(x - r) for r in ref]))
        r = ref.pop(k)
        err = max(err, abs(x - r) / max(1.0, abs(r)))
    return err


def _exp_lambda_T(P, orb):
    """exp(lambda T) of the linearised model (eq. 20) at the orbit's speed."""
    return np.exp(linear_model(P, orb.Omega1).eigenvalues() * orb.T)


def _continued(fam, orb, lam_range, points=3):
    res = continue_orbit(fam, orb, lam_range, options=ContinuationOptions(
        ds=0.02, max_points=points, detect=False))
    assert len(res.points) == points
    return [p.orbit for p in res.points]


@pytest.mark.parametrize("Om", [0.045, 0.04001, 0.0728])
def test_constant_solution(Om):
    fam = ParameterFamily(P_CONST)
    orb = shoot(fam, Om)
    # the static state is the fixed point: no motion at all over the period
    assert orb.residuals[-1] < 1e-9
    assert _mismatch(orb.multipliers, _oracle(fam, orb)) < TOL
    assert _mismatch(orb.multipliers, _exp_lambda_T(P_CONST, orb)) < TOL
    assert orb.check.passed and orb.check.error < CHECK_THRESHOLD
    # the values: all multipliers inside the unit circle, largest 0.976 / 0.967
    if Om < 0.05:
        assert orb.max_abs_multiplier < 0.98


def test_constant_solutions_along_a_continuation():
    fam = ParameterFamily(P_CONST)
    for orb in _continued(fam, shoot(fam, 0.045), (0.04, 0.05)):
        assert _mismatch(orb.multipliers, _oracle(fam, orb)) < TOL
        assert _mismatch(orb.multipliers, _exp_lambda_T(P_CONST, orb)) < TOL
        assert orb.check.passed


def test_linearised_family_constant_solution():
    """The linearised family (Fig. 8(a): eight-coefficient bearings, b = 0) without
    transmission error and stiffness variation is the constant-coefficient system of
    eq. 20 itself."""
    fam = ParameterFamily(P_CONST, linearised=True)
    orb = shoot(fam, 0.045)
    assert _mismatch(orb.multipliers, _oracle(fam, orb)) < TOL
    assert _mismatch(orb.multipliers, _exp_lambda_T(P_CONST, orb)) < TOL


@pytest.mark.parametrize("Om, n, transient", [(0.045, 1, 30), (0.032, 2, 200),
                                              (0.0745, 1, 100)],
                         ids=["period-1", "period-2", "near-hopf"])
def test_orbits_shoot_and_continuation(Om, n, transient):
    fam = ParameterFamily(P0)
    orb = shoot(fam, Om, period_multiple=n, transient=transient)
    assert orb.period_multiple == n
    # a genuine period-n orbit with motion, not a fixed point of the n-1 map
    flow1 = FlowMap(fam.model_id, fam.kernel(Om), orb.T / n)
    if n == 2:
        assert np.max(np.abs(flow1(orb.y0) - orb.y0)) > 1e-3
    assert _mismatch(orb.multipliers, _oracle(fam, orb)) < TOL
    assert orb.check.passed
    for o in _continued(fam, orb, (Om - 5e-4, Om + 5e-4)):
        assert o.period_multiple == n
        assert _mismatch(o.multipliers, _oracle(fam, o)) < TOL
        assert o.check.passed


def test_located_hopf_point():
    """continue_orbit through the Hopf point at 0.07504: the located orbit's multipliers are
    those of the flow, the critical pair on the unit circle."""
    fam = ParameterFamily(P0)
    orb = shoot(fam, 0.0748, transient=100)
    res = continue_orbit(fam, orb, (0.0745, 0.0755), options=ContinuationOptions(
        ds=0.02, ds_max=0.05, lam_scale=0.01))
    (h,) = [b for b in res.bifurcations if b.kind == "hopf"]
    assert h.lam == pytest.approx(0.07504, rel=1e-4)
    assert _mismatch(h.orbit.multipliers, _oracle(fam, h.orbit)) < TOL
    assert h.orbit.check.passed
    assert abs(abs(h.critical) - 1.0) < TOL


# ------------------------------------------------------------------ the self-check itself
def _corrupt(monkeypatch, column=3, by=1e-3):
    """FlowMap.variational returning a monodromy with one column off by ``by``."""
    orig = FlowMap.variational

    def bad(self, y0, Phi0=None, dp=None):
        fy, Phi = orig(self, y0, Phi0, dp)
        Phi = Phi.copy()
        Phi[:, column] += by
        return fy, Phi

    monkeypatch.setattr(FlowMap, "variational", bad)


@pytest.mark.filterwarnings("default::gearfmu.analysis.shooting.MonodromyCheckWarning")
def test_corrupted_monodromy_warns_from_shoot(monkeypatch):
    fam = ParameterFamily(P_CONST)
    _corrupt(monkeypatch)
    with pytest.warns(MonodromyCheckWarning, match=r"\(M v\)\[\d\] = .* central difference "
                                                   r"of the flow map gives .*relative error"):
        orb = shoot(fam, 0.045)
    c = orb.check
    assert not c.passed
    # the error is the corruption's: every entry of M v is off by 1e-3 v_3, up to the
    # check's own floor (1.1e-7 relative to ||fd column||_inf = 4.2 on this orbit: 1e-6
    # absolute), relative to max(1, ||fd column||_inf)
    assert np.allclose(c.M_column - c.fd_column, 1e-3 * c.direction[3], rtol=0, atol=1e-6)
    assert c.error == pytest.approx(1e-3 * abs(c.direction[3])
                                    / max(1.0, np.max(np.abs(c.fd_column))), rel=1e-2)


@pytest.mark.filterwarnings("default::gearfmu.analysis.shooting.MonodromyCheckWarning")
def test_corrupted_monodromy_warns_from_continuation(monkeypatch):
    fam = ParameterFamily(P_CONST)
    orb = shoot(fam, 0.045)
    _corrupt(monkeypatch)
    with pytest.warns(MonodromyCheckWarning, match="continuation"):
        res = continue_orbit(fam, orb, (0.04, 0.05), options=ContinuationOptions(
            max_points=2, detect=False))
    assert all(not p.orbit.check.passed for p in res.points)


def test_check_threshold_separates_small_corruptions():
    """At the check's threshold: the monodromy of shoot passes with a margin of 10 (the
    check's floor: truncation O(h^2) and integration noise, measured 1.1e-7 here and at most
    4.6e-7 on the orbits of this file), a corruption of 5 thresholds in one entry fails."""
    fam = ParameterFamily(P_CONST)
    orb = shoot(fam, 0.045)
    flow = FlowMap(fam.model_id, fam.kernel(orb.lam), orb.T)
    assert orb.check.error < 0.1 * CHECK_THRESHOLD
    M = orb.monodromy.copy()
    j = 0
    scale = max(1.0, np.max(np.abs(orb.check.fd_column)))
    M[2, j] += 5 * CHECK_THRESHOLD * scale / abs(orb.check.direction[j])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        c = check_monodromy(flow, orb.y0, M, "test")
    # 5 thresholds of relative error in entry 2 of M v, plus the floor (0.01 threshold)
    assert not c.passed and c.error == pytest.approx(5 * CHECK_THRESHOLD, rel=0.05)
    assert len(w) == 1 and issubclass(w[0].category, MonodromyCheckWarning)
    assert "at test" in str(w[0].message)


# ------------------------------------------------------------ orbits at the domain's edge
# (helpers.EDGE_Y0: an orbit whose journal is within 1e-5 of the contact wall)
def test_check_at_the_contact_wall_is_one_sided():
    from gearfmu.analysis.calibration import parameter_set
    fam = ParameterFamily(parameter_set("C").replace(zeta_g=0.05))
    flow = FlowMap(fam.model_id, fam.kernel(EDGE_LAM), fam.mesh_period(EDGE_LAM))
    y0 = np.array(EDGE_Y0)
    from gearfmu.analysis.shooting import CHECK_STEP, ShootingError, _check_direction
    with pytest.raises(ShootingError, match="stopped"):
        FlowMap(flow.model_id, flow.p, flow.T, ORACLE)(y0 + CHECK_STEP * _check_direction(10))
    _, M = flow.monodromy(y0)
    c = check_monodromy(flow, y0, M, "edge")
    # the backward second-order difference: its floor is the central one's (O(h^2) and
    # 8 x 1e-13 / 2h = 4e-8), so the variational monodromy passes with the usual margin
    assert c.formula == "backward"
    assert c.passed and c.error < 0.1 * CHECK_THRESHOLD


def _one_side_stops(monkeypatch, y0, sign):
    """FlowMap.__call__ stopping (ShootingError) for states on the ``sign`` side of ``y0``
    along the check's direction (both sides with sign 0)."""
    from gearfmu.analysis.shooting import ShootingError, _check_direction
    orig = FlowMap.__call__
    v = _check_direction(len(y0))

    def stops(self, y):
        s = float(np.dot(np.asarray(y) - y0, v))
        if s != 0.0 and (sign == 0 or np.sign(s) == sign):
            raise ShootingError("flow map: integration stopped (test)")
        return orig(self, y)

    monkeypatch.setattr(FlowMap, "__call__", stops)


@pytest.mark.parametrize("sign, formula", [(-1, "forward"), (1, "backward")])
def test_one_sided_check_equals_central(monkeypatch, sign, formula):
    """Where one side's run stops, the one-sided column equals the central one to the sum
    of their floors: the one-sided truncation term is twice the central one (h^2 / 3 against
    h^2 / 6 times the third derivative), measured 2.3e-7 against 1.1e-7 relative to
    ||fd column||_inf = 4.2 on this orbit; asserted: 5e-7 relative, 5 % of the threshold."""
    fam = ParameterFamily(P_CONST)
    orb = shoot(fam, 0.045)
    flow = FlowMap(fam.model_id, fam.kernel(orb.lam), orb.T)
    _one_side_stops(monkeypatch, orb.y0, sign)
    c = check_monodromy(flow, orb.y0, orb.monodromy)
    assert c.formula == formula and c.passed and c.error < 0.1 * CHECK_THRESHOLD
    scale = max(1.0, np.max(np.abs(orb.check.fd_column)))
    assert np.allclose(c.fd_column, orb.check.fd_column, rtol=0, atol=5e-7 * scale)


@pytest.mark.filterwarnings("default::gearfmu.analysis.shooting.MonodromyCheckWarning")
def test_check_not_made_warns(monkeypatch):
    fam = ParameterFamily(P_CONST)
    orb = shoot(fam, 0.045)
    flow = FlowMap(fam.model_id, fam.kernel(orb.lam), orb.T)
    _one_side_stops(monkeypatch, orb.y0, 0)
    with pytest.warns(MonodromyCheckWarning, match=r"could not be made at here: from y0 \+ h v"
                                                   r".*stopped.*unchecked"):
        c = check_monodromy(flow, orb.y0, orb.monodromy, "here")
    assert c.formula == "none" and not c.passed and c.error == float("inf")


def test_check_near_a_grazing_orbit_takes_smaller_steps():
    """Near a grazing orbit the central difference at h = 1e-5 is off M v by the flow map's
    curvature (5.2e-4 measured, forward and backward differences 1.1e-2 apart), at 1e-6 by
    4.9e-6 and at 1e-7 by 3e-8, while the variational monodromy at 1e-13 equals the one at
    1e-11 to 1.6e-8: the check tries the smaller steps of CHECK_STEPS and passes, without a
    warning (this module turns one into an error)."""
    from gearfmu.analysis.calibration import parameter_set
    from gearfmu.analysis.shooting import CHECK_STEP, _check_direction
    fam = ParameterFamily(parameter_set("A").replace(zeta_g=0.005))
    flow = FlowMap(fam.model_id, fam.kernel(GRAZE_LAM), 2 * fam.mesh_period(GRAZE_LAM))
    y0 = np.array(GRAZE_Y0)
    _, M = flow.monodromy(y0)
    c = check_monodromy(flow, y0, M, "grazing")
    assert c.passed and c.step < CHECK_STEP and c.formula == "central"
    # the first step alone would have failed it (the report's warning before)
    v = _check_direction(10)
    tight = FlowMap(flow.model_id, flow.p, flow.T, ORACLE)
    d = (tight(y0 + CHECK_STEP * v) - tight(y0 - CHECK_STEP * v)) / (2 * CHECK_STEP)
    assert np.max(np.abs(M @ v - d)) / max(1.0, np.max(np.abs(d))) > 10 * CHECK_THRESHOLD
