"""The speed scale (issue #17, docs/calibration.md): the map from the paper's dimensionless data
to SI (gearfmu.physics.params.PaperMapping), the readings fitted to the onset
(gearfmu.analysis.calibration), and the report's table of the paper's numbers
(gearfmu.report.compare).

Exactness:
* the mapping with x_c = Cr is the nominal set bit for bit (every field, ``==`` on floats);
* with x_c free, k0 x_c = m1 g / 0.0163 and the physical torques do not depend on x_c; e and b
  follow the length they are declared to scale with;
* the report's table of the paper's numbers carries exactly the computed numbers it is given.
Validation (the study's key numbers, recomputed from the parameter sets; tolerances from the
methods): the onset of each fitted reading is 0.195 within the fit's tolerance, and the
onset and Hopf points equal those docs/calibration.md reports, to the digits it reports.
"""
import dataclasses
import math

import pytest

from gearfmu.physics.params import GearPairParams, PaperMapping, TorqueLaw

P0 = GearPairParams()


def test_mapping_with_xc_equal_Cr_is_the_nominal_set_bit_for_bit():
    for m in (PaperMapping(), PaperMapping(x_c=P0.clearance)):
        P = m.params()
        assert P == P0
        for f in dataclasses.fields(P0):
            a, b = getattr(P, f.name), getattr(P0, f.name)
            if isinstance(b, float):
                assert a.hex() == b.hex(), f.name
            elif isinstance(b, TorqueLaw):
                assert a.M0.hex() == b.M0.hex() and a.c2 == b.c2, f.name
    assert PaperMapping().torque_factor == 1.0


def test_mapping_with_xc_free():
    xc = 0.5e-3
    for e_ref, b_ref in (("x_c", "Cr"), ("Cr", "Cr"), ("x_c", "x_c")):
        m = PaperMapping(x_c=xc, e_ref=e_ref, b_ref=b_ref)
        P = m.params()
        assert P.k0 * xc == pytest.approx(P0.m1 * P0.g / 0.0163, rel=1e-14)
        assert P.M1.M0 == pytest.approx(P0.M1.M0, rel=1e-14)          # physical torques
        assert P.M2.M0 == pytest.approx(P0.M2.M0, rel=1e-14)
        assert P.e_cos[0] == pytest.approx(0.05 * (xc if e_ref == "x_c" else P0.clearance), rel=1e-14)
        assert P.backlash == pytest.approx(1.312 * (xc if b_ref == "x_c" else P0.clearance), rel=1e-14)
        assert P.clearance == P0.clearance
    assert PaperMapping(x_c=xc).torque_factor == pytest.approx(xc / P0.clearance)
    # the weight balance: at M20 = 0.0163 the tooth load M1/R1 equals m1 g
    P = PaperMapping(x_c=xc, M20=0.0163).params()
    assert P.M1.M0 / P.R1 == pytest.approx(P.m1 * P.g, rel=1e-14)
    # alpha (eq. 27): M2 = (M20 + alpha Omega2^2) k0 x_c R2
    P = PaperMapping(x_c=xc).params(alpha=2.0)
    assert P.M2.c2 * P.omega0 ** 2 == pytest.approx(2.0 * P.k0 * xc * P.R2, rel=1e-14)


# ------------------------------------------------------------------ the report's table
def _fake_results():
    from gearfmu.report.common import StudyResult

    class Sc:
        def __init__(self, paper):
            self.paper = paper

    def r(name, paper, numbers):
        return StudyResult(name, name, numbers=numbers, scenario=Sc(paper))

    return {
        "fig5": r("fig5", {"onset_Omega1": 0.195, "balance_M20": 0.0163, "onset_half_speed_ratio": 1.0},
                  {"onset": 0.0731234, "onset_ratio": 1.0456, "balance_M20": 0.01629871}),
        "fig4c": r("fig4c", {"hopf_Omega1": 0.198, "hopf_frequency": 0.5},
                   {"this set": {"hopf": {"Omega1": 0.0754321, "frequency_over_Omega1": 0.51234}}}),
        "fig11": r("fig11", {"orbit_speeds": [0.08, 0.1, 0.1053, 0.1093, 0.1096, 0.11]},
                   {"cascade": {"steps": {"1->2": 0.0277123, "2->4": 0.0306789}},
                    "first_chaos": 0.0412345}),
        "fig12": r("fig12", {"orbit_speeds": [0.19, 0.1963, 0.1966, 0.2]},
                   {"branch": {"bifurcations": [{"kind": "hopf", "period_multiple": 1, "Omega1": 0.0746789}]},
                    "orbits": [{"Omega1": 0.0755, "whirl": True, "radius": 0.3},
                               {"Omega1": 0.077, "whirl": True, "radius": 0.7}]}),
    }


def test_paper_table_carries_the_computed_numbers():
    from gearfmu.report.compare import paper_rows, paper_table
    res = _fake_results()
    rows = {r.quantity: r for r in paper_rows(res)}
    on = rows["linearised onset of instability, Omega1"]
    assert on.ours == 0.0731234 and on.paper == 0.195 and on.ratio == 0.0731234 / 0.195
    h = rows["Hopf point of the nominal branch, Omega1"]
    assert h.ours == 0.0754321 and h.ratio == 0.0754321 / 0.198
    assert rows["Hopf point / linearised onset"].ours == 0.0754321 / 0.0731234
    assert rows["lowest natural frequency / (Omega1/2) at the onset"].ours == 1.0456
    f1 = rows["first period doubling (1 -> 2), zeta_g of Fig. 8(c)"]
    assert f1.ours == 0.0277123 and f1.paper == (0.08, 0.1) and f1.ratio == 0.0277123 / 0.09
    assert rows["chaos reached by"].ours == 0.0412345
    assert rows["Hopf point, zeta_g of Fig. 8(c)"].ours == 0.0746789
    assert rows["near-clearance motion present at"].ours == 0.077
    text = "\n".join(paper_table(res))
    for v in (0.0731234, 0.0754321, 0.0277123, 0.0306789, 0.0412345, 0.0746789):
        assert f"{v:.4g}" in text
    assert f"| {0.0731234 / 0.195:.3f} |" in text
    # a missing result gives a dash, not a number
    del res["fig11"].numbers["first_chaos"]
    assert rows_of(res)["chaos reached by"].ours is None


def rows_of(res):
    from gearfmu.report.compare import paper_rows
    return {r.quantity: r for r in paper_rows(res)}


# ------------------------------------------------------------------ the study's key numbers
#: (onset, Hopf at zeta_g = 0.05, Hopf at 0.005) as docs/calibration.md reports them
KEY = {"A": (0.07285, 0.07504, 0.07470), "B1": (0.1950, 0.2054, 0.1995),
       "B2": (0.1950, 0.1952, 0.1951), "B3": (0.1950, 0.2054, 0.1995),
       "C": (0.1950, 0.2151, 0.2051)}


@pytest.mark.parametrize("name", list(KEY))
def test_key_numbers_of_each_reading(name):
    """Recomputed from the parameter set at its reported fitted value. Tolerance: half a unit
    of the last reported digit (the onset is located to 1e-10, the Hopf points to the
    continuation's 1e-9; the rounding of the fitted value moves the onset by < 2e-5)."""
    from gearfmu.analysis.calibration import hopf_points, parameter_set
    got = hopf_points(parameter_set(name))
    for g, want in zip(got, KEY[name]):
        digits = 4 - int(math.floor(math.log10(abs(want)))) - 1
        assert g == pytest.approx(want, abs=0.5 * 10 ** -digits + 2e-5), (name, got)


def test_fit_of_xc_reproduces_the_reported_value():
    from gearfmu.analysis.calibration import FITTED, onset, reading
    _, mp, pname, xc = reading("B2")
    assert pname == "x_c" and xc == pytest.approx(FITTED["B2"], rel=1e-4)
    assert onset(mp.params()) == pytest.approx(0.195, abs=1e-6)
    assert mp.params().k0 * xc == pytest.approx(P0.m1 * P0.g / 0.0163, rel=1e-14)
