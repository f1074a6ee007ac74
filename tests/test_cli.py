"""End-to-end: the command line, scenario runs in both modes and their analyses.

Exactness: with constant motor and load torques the zero-order hold of the co-simulation is
exact, so a co-simulated GearPair6 + Motor + Load equals the direct (monolithic) run of the
same scenario to the integrator tolerance. Validation: the shipped scenarios give the regimes
this parameter set has (period-1 orbit at Omega1 = 0.02; oil whirl near half the spin speed
at Omega1 = 0.15).
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
W0 = 4176.36358875631
OM = 0.15 * W0
TM = 2 * math.pi / (32 * OM)


def _gearfmu(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "gearfmu.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def _scenario(tmp, fmu_dir, mode, periods=60, transient=20, motor_law=1):
    text = f'''
name = "t-{mode}"
mode = "{mode}"
main = "gear"
connections = ["motor.M -> gear.M1", "gear.omega1 -> motor.omega", "load.M -> gear.M2", "gear.omega2 -> load.omega"]
[fmus.gear]
path = "{fmu_dir}/GearPair6.fmu"
model = "GearPair6"
parameters = {{ omega1_start = {OM!r} }}
[fmus.motor]
path = "{fmu_dir}/Motor.fmu"
model = "Motor"
parameters = {{ law = {motor_law}, M0 = 10.571394630814554 }}
[fmus.load]
path = "{fmu_dir}/Load.fmu"
model = "Load"
parameters = {{ M20 = 21.142789261629108, a = 0.0 }}
[run]
stop = {periods * TM!r}
step = {TM / 16!r}
transient = {transient * TM!r}
[analyses.orbit]
[analyses.spectrum]
[analyses.poincare]
[analyses.mesh_force]
'''
    p = tmp / f"{mode}.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def fmu_dir(fmu_path):
    for name in ("GearPair6", "Motor", "Load"):
        path = fmu_path(name)
    return path.parent


def test_cosim_equals_direct_for_constant_torques(tmp_path, fmu_dir):
    from gearfmu.scenario.run import run_scenario
    from gearfmu.scenario.analyses import scenario_analyses
    from gearfmu.scenario.load import load_scenario
    res = {}
    for mode in ("cosim", "direct"):      # the scenario's mode chooses the runner
        sc = load_scenario(_scenario(tmp_path, fmu_dir, mode))
        res[mode] = run_scenario(sc, tmp_path / mode, progress=False, analyses=scenario_analyses(sc))
    a, b = res["cosim"], res["direct"]
    assert np.array_equal(a.time, b.time)
    Cr = 76.2e-6
    for name in ("gear.u1", "gear.v1", "gear.u2", "gear.v2", "gear.w"):
        assert np.abs(a[name] - b[name]).max() < 1e-6 * Cr, name
    for mode in ("cosim", "direct"):
        out = tmp_path / mode
        for f in ("timeseries.csv", "summary.json", "orbit.png", "spectrum.png", "poincare.csv",
                  "poincare.png", "mesh_force.png"):
            assert (out / f).is_file(), (mode, f)
    sa = json.loads((tmp_path / "cosim" / "summary.json").read_text())
    sb = json.loads((tmp_path / "direct" / "summary.json").read_text())
    assert sa["orbit"]["eps1_max"] == pytest.approx(sb["orbit"]["eps1_max"], rel=1e-6)


def test_run_direct_scenario_period_one(tmp_path):
    """scenarios/frequency-response.toml runs directly: Omega1 = 0.02 is a period-1 orbit
    (one distinct stroboscopic point; shooting finds it stable, test_analysis_*)."""
    r = _gearfmu("run", "scenarios/frequency-response.toml", "--out", str(tmp_path / "fr"), "--no-progress")
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "fr" / "summary.json").read_text())
    assert s["mode"] == "direct"
    assert s["poincare"]["kind"] == "periodic" and s["poincare"]["period"] == 1
    assert s["mesh_force"]["max_over_static"] > 1.0


def test_cli_reports_scenario_errors_with_file_and_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nmode = "direct"\n[fmus.gear]\nmodel = "GearPair6"\n[run]\nstop = 1.0\nstep = 0.1\nsetp = 3\n')
    r = _gearfmu("run", str(bad))
    assert r.returncode == 2
    assert "bad.toml" in r.stderr and "run.setp" in r.stderr and "step" in r.stderr   # did-you-mean
    missing = tmp_path / "missing.toml"
    missing.write_text('name = "x"\nmode = "cosim"\n[fmus.gear]\npath = "nope.fmu"\n[run]\nstop = 1.0\nstep = 0.1\n')
    r = _gearfmu("run", str(missing))
    assert r.returncode == 2 and "fmus.gear.path" in r.stderr and "nope.fmu" in r.stderr


def test_cli_campbell_writes_onset(tmp_path):
    r = _gearfmu("campbell", "scenarios/frequency-response.toml", "--out", str(tmp_path / "c"))
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "c" / "summary.json").read_text())
    # this set's linearised onset (gearfmu.analysis tests derive it; paper: 0.195)
    assert s["onset_Omega1"] == pytest.approx(0.07285, abs=2e-4)
    header = (tmp_path / "c" / "campbell.csv").read_text().splitlines()[0]
    assert header.startswith("Omega1,freq_1,zeta_1,freq_2,zeta_2")
