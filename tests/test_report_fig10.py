"""Fig. 10 from rest (gearfmu.report.points.TrainFromRestPoint): the reduced (CMS, 26 DOF) and
the complete (170 DOF) train, each on its own from its static state, over the first 8 mesh
periods at Omega1 = 0.2 (~10 s: the complete train costs ~0.2-0.4 s per mesh period with DOP853).

Expected: the two models' responses agree as their natural frequencies do. Table 1 puts the
reduced train's lowest 14 frequencies within 6.5e-5 of the complete train's, and the static
deflections come from the same stiffness; over 8 periods the transient from rest is a forced
response of those modes, so the displacements agree to far better than the paper's "virtually
identical": within 1 % (measured 0.04 % overall, 0.16 % dynamic). The whirl grows from the static
state over ~100 periods at this speed (the reduced train's window amplitude rises 0.03 -> 0.44
Cr over the first 64 periods), so after 8 periods neither run is settled: the last window's
change exceeds the 1 % of the settling test."""
import pytest

from gearfmu.report.points import TrainFromRestPoint, _simulate


def test_reduced_and_complete_train_from_rest_agree():
    r, state = TrainFromRestPoint(n_modes=5, periods=8, record=4, window=4, samples=16)(0.2, None)
    assert state is None
    for q in ("overall", "dynamic"):
        assert r[f"{q}_c"] == pytest.approx(r[f"{q}_r"], rel=0.01)
    assert 0.005 < r["dynamic_r"] < 0.5              # a motion has started, not yet the whirl
    assert len(r["amp_r"]) == len(r["amp_c"]) == 2
    for tag in "rc":
        assert r[f"settled_{tag}"] is None and r[f"last_change_{tag}"] > 0.01


def test_method_is_passed_to_the_model_only_when_not_the_default():
    seen = []

    class Model:
        def simulate(self, x0, t_span, **kw):
            seen.append(kw)

    _simulate(Model(), None, (0.0, 1.0), "dop853", t_eval=[0.0])
    _simulate(Model(), None, (0.0, 1.0), "radau5", t_eval=[0.0])
    assert seen == [{"t_eval": [0.0]}, {"t_eval": [0.0], "method": "radau5"}]
