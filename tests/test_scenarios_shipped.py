"""Each shipped scenario runs and its summary holds the physics it claims (validation on
this parameter set; the regimes are located independently by gearfmu.analysis: linear onset
0.0729, flips at 0.02999 and 0.0337).

* nominal.toml / whirl.toml (co-simulation, GearPair6 above the onset): forward whirl with
  frequency close to and below half the spin frequency (the film force depends on the
  velocity relative to a frame turning at half the spin speed, so a self-excited whirl sits at
  or just below 0.5), amplitude a large fraction of the clearance, mesh force well above static.
* period-doubling.toml (direct, sweep over the cascade): period 2 at Omega1 = 0.032; the sweep
  shows period-1 below the first flip, period-2 after it, period-4 after the second.
* frequency-response.toml: period-1 orbit at Omega1 = 0.02.
* speed-sweep.toml parses and its sweep section is valid (run in the benchmark / by users).
* flexible-train.toml (Motor + FlexibleTrain FMU + Load) runs and whirls like the rigid pair.
"""
import json
from pathlib import Path

import pytest

from gearfmu.scenario.load import load_scenario
from gearfmu.scenario.run import run_scenario
from gearfmu.scenario.analyses import scenario_analyses

ROOT = Path(__file__).resolve().parents[1]
SC = ROOT / "scenarios"


@pytest.fixture(scope="module")
def fmu_dir(fmu_path):
    for name in ("GearPair6", "GearPair5", "Motor", "Load"):
        path = fmu_path(name)
    return path.parent


@pytest.fixture
def runner():
    """(The scenario's mode chooses its runner; nothing to install.)"""
    yield


def _run(name, out, fmu_dir):
    sc = load_scenario(SC / f"{name}.toml", fmu_dir=fmu_dir)
    run_scenario(sc, out, progress=False, analyses=scenario_analyses(sc))
    return sc, json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("name", ["nominal", "whirl"])
def test_whirl_scenarios(name, tmp_path, fmu_dir, runner):
    sc, s = _run(name, tmp_path, fmu_dir)
    assert s["mode"] == "cosim" and s["rejections"] == 0
    assert s["spectrum"]["direction"] == "forward"
    assert 0.47 < s["spectrum"]["whirl_ratio"] <= 0.502
    assert s["spectrum"]["whirl_amplitude_Cr"] > 0.85
    assert s["orbit"]["eps1_max"] > 0.9
    assert s["mesh_force"]["max_over_static"] > 2.5
    assert s["poincare"]["kind"] == "quasi-periodic"      # whirl incommensurate with the mesh
    for f in ("timeseries.csv", "poincare.csv", "orbit.png", "spectrum.png", "poincare.png"):
        assert (tmp_path / f).is_file()
    # one communication step per mesh period: the section comes from the FMU's event outputs
    # and loses no crossing (one per mesh period of the recorded window), the mesh-force
    # extremes from its in-step samples
    TM = 2 * 3.141592653589793 / (32 * sc.fmus["gear"].parameters["omega1_start"])
    assert abs(sc.run.step - TM) < 1e-9 * TM
    assert "located by the gear FMU" in s["poincare"]["section"]
    assert "missed_crossings" not in s["poincare"]
    periods = (sc.run.stop - sc.run.transient) / TM
    assert abs(s["poincare"]["points"] - periods) <= 1
    assert "F_mesh_max" in s["mesh_force"]["extrema"]


def test_nominal_results_do_not_depend_on_the_communication_step(tmp_path, fmu_dir, runner):
    """nominal.toml at its step T_M against the same scenario at T_M/16 recording only the
    ports and the torques (section by cubic Hermite crossing of the recorded phi1, omega1; mesh-force
    extremes from the samples): the same motion (constant torques: the zero-order hold is
    exact), so the same whirl, orbit and classification, and the same peak mesh force (at
    T_M the FMU samples the force 16 times per mesh period, at the phases T_M/16 reaches).
    Measured: whirl ratio 0.50059 vs 0.50045, amplitude 0.9275 vs 0.9270 Cr, peak
    3.62708 vs 3.62708 static."""
    a_sc, a = _run("nominal", tmp_path / "a", fmu_dir)
    text = (SC / "nominal.toml").read_text()
    step = a_sc.run.step
    text = text.replace(f"step = {step!r}", f"step = {step / 16!r}")
    ports = ["u1", "v1", "u2", "v2", "phi1", "phi2", "omega1", "omega2", "w", "F_mesh", "M1",
             "M2"]
    text = text.replace("[run]", "[run]\nrecord = [" + ", ".join(f'"gear.{p}"' for p in ports)
                        + "]")
    text = text.replace('path = "../fmus/', f'path = "{fmu_dir.as_posix()}/')  # the built FMUs
    f = tmp_path / "nominal-fine.toml"
    f.write_text(text)
    b_sc = load_scenario(f, fmu_dir=fmu_dir)
    assert b_sc.run.step == step / 16
    run_scenario(b_sc, tmp_path / "b", progress=False, analyses=scenario_analyses(b_sc))
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert "Hermite" in b["poincare"]["section"]
    assert a["spectrum"]["whirl_ratio"] == pytest.approx(b["spectrum"]["whirl_ratio"], abs=1e-3)
    assert a["spectrum"]["whirl_amplitude_Cr"] == pytest.approx(
        b["spectrum"]["whirl_amplitude_Cr"], abs=5e-3)
    assert a["orbit"]["eps1_max"] == pytest.approx(b["orbit"]["eps1_max"], abs=2e-3)
    assert a["poincare"]["kind"] == b["poincare"]["kind"]
    assert a["poincare"]["points"] == b["poincare"]["points"]
    assert a["mesh_force"]["max_over_static"] == pytest.approx(
        b["mesh_force"]["max_over_static"], rel=1e-4)
    assert a["mesh_force"]["min_over_static"] == pytest.approx(
        b["mesh_force"]["min_over_static"], rel=1e-4)


def test_period_doubling_scenario(tmp_path, fmu_dir, runner):
    from gearfmu.scenario.sweep import run_scenario_sweep
    sc, s = _run("period-doubling", tmp_path, fmu_dir)
    assert s["poincare"]["kind"] == "periodic" and s["poincare"]["period"] == 2
    res = run_scenario_sweep(sc, tmp_path / "sweep", scheduler="synchronous", progress=False)
    assert res.complete and res.n_failed == 0
    w0 = 4176.36358875631
    labels = {round(r.value / w0, 4): r.label for r in res.branch("up")}
    assert labels[0.026] == labels[0.029] == "period-1"
    assert labels[0.0305] == labels[0.033] == "period-2"
    assert labels[0.0345] == "period-4"
    assert (tmp_path / "sweep" / "bifurcation.png").is_file()


def test_frequency_response_scenario_runs(tmp_path, fmu_dir, runner):
    sc, s = _run("frequency-response", tmp_path, fmu_dir)
    assert s["poincare"]["period"] == 1


def test_speed_sweep_scenario_is_valid(fmu_dir):
    sc = load_scenario(SC / "speed-sweep.toml", fmu_dir=fmu_dir)
    assert sc.sweep.parameter == "gear.omega1" and len(sc.sweep.values) == 38
    assert sc.sweep.direction == "both" and sc.sweep.continuation


def test_flexible_train_scenario(tmp_path, fmu_path, runner):
    """Motor + FlexibleTrain + Load co-simulated: runs without rejections; the pinion journal
    whirls forward below half the spin frequency (the train is above its onset at this
    torque, like the rigid pair)."""
    for name in ("FlexibleTrain", "Motor", "Load"):
        path = fmu_path(name)
    sc, s = _run("flexible-train", tmp_path, path.parent)
    assert s["rejections"] == 0
    assert s["spectrum"]["direction"] == "forward" and 0.4 < s["spectrum"]["whirl_ratio"] <= 0.502
    assert s["mesh_force"]["max_over_static"] > 1.5
