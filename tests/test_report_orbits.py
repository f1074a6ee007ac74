"""Fig. 11/12 orbit labels against the largest Lyapunov exponent
(gearfmu.report.orbits.label_with_exponent). The exponents below are the report's own at
zeta_g = 0.005 (docs/report/report.md, Fig. 11): Omega1 = 0.0341 gave points no period fits
with lambda_1 = -0.036 +- 0.002 (negative: not chaos), 0.039 gave +0.335 +- 0.008 (chaos)."""
from gearfmu.report.orbits import label_with_exponent


def test_chaos_label_needs_a_non_negative_exponent():
    neg = {"lyapunov": -0.036, "spread": 0.002}
    pos = {"lyapunov": 0.335, "spread": 0.008}
    zero = {"lyapunov": -0.004, "spread": 0.003}        # zero within its spread: undecided
    assert label_with_exponent("chaotic", pos) == "chaotic"
    assert label_with_exponent("chaotic", neg).startswith("aperiodic, lambda_1 < 0")
    assert label_with_exponent("chaotic", zero) == "chaotic"
    assert label_with_exponent("chaotic", None) == "chaotic"
    assert label_with_exponent("period-2", neg) == "period-2"
