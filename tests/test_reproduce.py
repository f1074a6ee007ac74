"""Reproduction of the paper's study (gearfmu.report, scenarios/paper/).

Validation against the paper (the tolerance its relations support; docs/physics.md sections 5
and 7: the nominal set does not reproduce the paper's numbers, so the relations are checked,
on a quick reproduction with the scenarios' ``[study.quick]`` ranges):
* the linearised onset lies where Omega1/2 meets the lowest natural frequency (within 10 %),
  and the lowest mode is the one that loses stability (Fig. 5);
* the Hopf point of the periodic branch lies just above the onset and the emerging motion has
  a frequency near Omega1/2 (Figs. 4(c), 7(a));
* the period-doubling sequence exists at low speed in the nominal case (orbits of period 1,
  2, 4; flips located on the branch; Fig. 11). At the highest torque, M20 = 0.026455, the
  flips do NOT disappear in this set (the paper's Fig. 4(d) says they do): asserted as what
  is true, and the report says so;
* a lower viscosity raises the critical speed (Fig. 8(b));
* the peak mesh force is well above its static value (Fig. 9);
* Table 1: reduced and complete train agree (better than the paper's printed digits);
  Fig. 10 and Fig. 3 comparisons agree;
* the weight-balance torque found from the equilibrium is 0.0163 (by construction of k0).
Exactness (the interface): the report is one Markdown file with its PNGs, the headline table
and every scenario's section; a scenario that is invalid or fails while running is marked
FAILED and the rest of the report is written; scenario errors name file, key and reason.
"""
import shutil

import pytest

from gearfmu.report import KINDS, default_scenario_dir, load_paper_scenario, load_paper_scenarios, reproduce, reproduce_command
from gearfmu.scenario.types import ScenarioError

SCEN = default_scenario_dir()


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """The whole study with --quick ranges, on the default local dask cluster."""
    out = tmp_path_factory.mktemp("report")
    rep = reproduce(out, quick=True, progress=False)
    return rep


def nums(rep, name):
    r = rep.results[name]
    assert r.status == "ok", (name, r.status, r.error)
    return r.numbers


def test_every_scenario_runs_and_the_report_is_complete(quick):
    assert quick.failed == []
    files = sorted(p.name for p in quick.report.parent.iterdir())
    names = sorted(p.stem for p in SCEN.glob("*.toml"))
    assert files == sorted(["report.md"] + [f"{n}.png" for n in names])   # no data files
    text = quick.report.read_text()
    assert "gearfmu reproduce" in text and "--quick" in text and "wall time" in text
    assert "## Headline numbers" in text and "| quantity | this set | paper | note |" in text
    assert "## Every number the paper prints, against ours" in text
    for n in names:
        r = quick.results[n]
        assert f"### {r.title}" in text and f"({n}.png)" in text
    # a headline row per quantity of the brief
    for q in ("linearised onset", "Hopf point of the periodic branch", "emerging motion",
              "balances the weight", "period-doubling cascade", "Table 1", "peak mesh force"):
        assert q in text, q


def test_onset_where_half_speed_meets_lowest_frequency(quick):
    n = nums(quick, "fig5")
    assert n["critical_is_lowest"]
    assert n["onset"] == pytest.approx(0.0729, rel=0.01)          # this set (README)
    assert n["half_speed"] == pytest.approx(n["onset"], rel=0.10)  # the paper's relation
    assert n["onset_ratio"] == pytest.approx(1.0, abs=0.10)
    assert 0.10 < n["pinion_load_fraction"] < 0.17                 # why it is low: 0.135 m1 g


def test_weight_balance_torque_from_the_equilibrium(quick):
    n = nums(quick, "fig5")
    assert n["balance_M20"] == pytest.approx(0.0163, rel=1e-9)
    scan = {r["M20"]: r for r in n["torque_scan"]}
    assert scan[0.0163]["unstable_throughout"]                      # unloaded pinion bearing


def test_hopf_point_and_its_frequency(quick):
    n = nums(quick, "fig4c")["this set"]
    h = n["hopf"]
    assert h is not None
    assert 1.0 < h["Omega1"] / n["onset"] < 1.05                    # just above the onset
    assert h["frequency_over_Omega1"] == pytest.approx(0.5, abs=0.05)


def test_period_doubling_at_low_speed_in_the_fig8c_case(quick):
    """Fig. 11 in the paper's case zeta_g = 0.005: period 1, 2, then chaos backed by a positive
    largest Lyapunov exponent; the first doubling at the flip of the n = 1 branch."""
    n = nums(quick, "fig11")
    assert [r["label"] for r in n["orbits"]][:2] == ["period-1", "period-2"]
    ly = [r["lyapunov"]["lyapunov"] for r in n["orbits"]]
    assert ly[0] < 0 and ly[1] < 0 and ly[2] > 0.05
    assert n["cascade"]["steps"]["1->2"] == pytest.approx(0.02774, abs=5e-4)
    rows = {r.quantity: r for r in __import__("gearfmu.report.compare", fromlist=["x"]).paper_rows(quick.results)}
    assert rows["first period doubling (1 -> 2), zeta_g of Fig. 8(c)"].ours == n["cascade"]["steps"]["1->2"]
    assert rows["linearised onset of instability, Omega1"].ours == nums(quick, "fig5")["onset"]


def test_flips_persist_at_the_highest_torque_in_this_set(quick):
    """The paper's Fig. 4(d) has no flips at M20 = 0.026455; this set keeps them (near 0.040
    and 0.061), and the report says so."""
    b = nums(quick, "fig4d")["this set"]["bifurcations"]
    flips = sorted(x["Omega1"] for x in b if x["kind"] == "flip" and x["period_multiple"] == 1)
    assert len(flips) == 2 and flips[0] == pytest.approx(0.0396, abs=1e-3)
    assert "do not disappear" in quick.report.read_text()


def test_lower_viscosity_raises_the_critical_speed(quick):
    n = nums(quick, "fig8b")
    nom, low = n["nominal, mu = 68.95e-4 Pa s"], n["1: mu = 30e-4 Pa s"]
    assert low["onset"] > nom["onset"]
    assert low["hopf"]["Omega1"] > nom["hopf"]["Omega1"]


def test_peak_mesh_force_well_above_its_static_value(quick):
    for name in ("fig9a", "fig9b"):
        n = nums(quick, name)
        peaks = [v["peak_mesh_force"][0] for v in n.values()
                 if isinstance(v, dict) and v.get("peak_mesh_force")]
        assert peaks and min(peaks) > 2.0, name


def test_table1_and_fig10_reduced_against_complete(quick):
    t = nums(quick, "table1")
    assert t["n_dof"] == (170, 26)
    assert t["accuracy"][5] < 1e-3 < t["accuracy"]["paper"]
    f = nums(quick, "fig10")
    assert f["max_rel_diff"] < 0.05


def test_six_and_five_dof_models_agree(quick):
    n = nums(quick, "fig3")["alpha=2"]
    assert n["max_dU1"] < 1e-3 and n["max_speed_dev"] < 1e-6


def test_failed_scenario_is_marked_and_the_rest_written(tmp_path):
    d = tmp_path / "scen"
    d.mkdir()
    shutil.copy(SCEN / "table1.toml", d / "table1.toml")
    (d / "broken.toml").write_text((SCEN / "fig12.toml").read_text().replace(
        "[gearpair]\n", "[gearpair]\nviscosity = -1.0\n"))
    # valid, but journal contact (eps_contact = 0.2) stops every integration
    (d / "crash.toml").write_text((SCEN / "fig12.toml").read_text().replace(
        "[gearpair]\n", "[gearpair]\neps_contact = 0.2\n"))
    out = tmp_path / "report"
    code = reproduce_command(out, quick=True, scenario_dir=d, scheduler="synchronous",
                             progress=False)
    assert code == 1
    text = (out / "report.md").read_text()
    assert "**FAILED**: invalid scenario" in text and "gearpair.viscosity: parameter" in text
    assert text.count("**FAILED**") == 2 and "BearingContactError" in text
    assert "![table1](table1.png)" in text and (out / "table1.png").is_file()
    assert not (out / "crash.png").exists() and not (out / "broken.png").exists()


def test_scenario_errors_name_file_key_and_reason(tmp_path):
    base = (SCEN / "fig4c.toml").read_text()
    cases = {"study.Omega1_rang": base.replace("Omega1_range = [0.015", "Omega1_rang = [0.015"),
             "study.max_period_multiple": base.replace("max_period_multiple = 2", "max_period_multiple = 0"),
             "study.kind": base.replace('kind = "branches"', 'kind = "branch"'),
             "torque.M2O": base.replace("M20 = 0.0185", "M2O = 0.0185"),
             "paper.hopf": base.replace("hopf_Omega1 = 0.198", "hopf = 0.198"),
             "gearpair.k0": base + "\n[gearpair]\nk0 = -1.0\n"}
    for key, text in cases.items():
        p = tmp_path / "case.toml"
        p.write_text(text)
        with pytest.raises(ScenarioError) as ei:
            load_paper_scenario(p)
        assert ei.value.key == key and ei.value.file == p and ei.value.reason
    with pytest.raises(ScenarioError, match="no scenario matches"):
        load_paper_scenarios(SCEN, only=["fig99"])


def test_shipped_scenarios_validate_full_and_quick():
    for q in (False, True):
        loaded = load_paper_scenarios(SCEN, quick=q)
        assert len(loaded) == 22                 # 20 of the paper, and two speed-scale studies
        for name, sc in loaded:
            assert not isinstance(sc, ScenarioError), sc
            assert sc.kind in KINDS and sc.report["caption"] and sc.report["paper"]
    sc = load_paper_scenario(SCEN / "fig7b.toml")
    assert sc.params.R2 / sc.params.R1 == pytest.approx(5.0)
    assert sc.params.m2 == pytest.approx(50.5 * 2.5 ** 2) and sc.params.I2 == pytest.approx(0.6465 * 2.5 ** 4)
    n = sc.params.norm
    assert n.torque(sc.params.M2.M0, 2) == pytest.approx(0.0185)
