"""Command functions and the scenario adapter of gearfmu.analysis (files, columns, JSON).

Exactness (regression of the interface): campbell.csv / branch.csv columns and order as
specified, summary.json values equal to the library functions' results (1e-12), null onset
when stable over the range, a TOML scenario's [gearpair] fields reaching GearPairParams.
"""
import csv
import json

import numpy as np
import pytest

from gearfmu.analysis import onset_speed
from gearfmu.commands import campbell_command, response_command
from gearfmu.scenario.options import load_scenario
from gearfmu.analysis.frequency_response import BRANCH_COLUMNS
from gearfmu.physics.params import GearPairParams

P0 = GearPairParams()


def _read(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_campbell_command_files_and_summary(tmp_path):
    s = campbell_command(P0, tmp_path, Omega1_range=(0.03, 0.12), n_points=25, progress=False)
    for f in ("campbell.csv", "campbell_decoupled.csv", "summary.json",
              "campbell_frequencies.png", "campbell_damping.png"):
        assert (tmp_path / f).stat().st_size > 0
    rows = _read(tmp_path / "campbell.csv")
    assert len(rows) == 25
    assert list(rows[0])[:5] == ["Omega1", "freq_1", "zeta_1", "freq_2", "zeta_2"]
    js = json.loads((tmp_path / "summary.json").read_text())
    assert js["onset_Omega1"] == pytest.approx(onset_speed(P0, (0.03, 0.12), n_scan=20), abs=1e-12)
    assert js["onset_Omega1"] == pytest.approx(0.072854, rel=1e-5)
    assert js["critical_mode_is_lowest"] is True
    assert js["lowest_natural_frequency_at_onset"] == pytest.approx(js["onset_whirl_frequency"])
    assert js["decoupled_critical_gear"] == 1


def test_campbell_command_null_onset_when_stable(tmp_path):
    campbell_command(P0, tmp_path, Omega1_range=(0.01, 0.05), n_points=10, progress=False)
    js = json.loads((tmp_path / "summary.json").read_text())
    assert js["onset_Omega1"] is None and "onset_whirl_ratio" not in js


def test_scenario_toml(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(
        '[gearpair]\nviscosity = 50e-4\nbearing_model = "short"\nk_cos = [0.2, 0.05]\n'
        '[gearpair.M1]\nM0 = 1.0\n'
        '[analysis]\nOmega1_range = [0.03, 0.12]\nn_points = 12\nM20 = 0.02\n')
    sc = load_scenario(path)
    P = sc.params
    assert sc.name == "study" and P.viscosity == 50e-4 and P.bearing_model == "short"
    assert P.k_cos == (0.2, 0.05)
    n = P.norm
    assert n.torque(P.M1.M0, 1) == pytest.approx(0.02) and n.torque(P.M2.M0, 2) == pytest.approx(0.02)
    s = campbell_command(path, tmp_path / "out", progress=False)
    assert s["Omega1_range"] == [0.03, 0.12] and s["n_points"] == 12
    assert s["scenario"] == "study"
    with pytest.raises(Exception):
        path.write_text("[gearpair]\nnot_a_field = 1\n")
        load_scenario(path)


def test_response_command_files_columns_and_hopf(tmp_path):
    s = response_command(P0, tmp_path, Omega1_range=(0.07, 0.08), progress=False)
    rows = _read(tmp_path / "branch.csv")
    assert tuple(list(rows[0])[:len(BRANCH_COLUMNS)]) == BRANCH_COLUMNS
    hopf_rows = [r for r in rows if r["bifurcation"] == "hopf"]
    assert len(hopf_rows) == 1
    h = float(hopf_rows[0]["Omega1"])
    assert h == pytest.approx(0.07504, rel=1e-4)
    st = np.array([int(r["stable"]) for r in rows if not r["bifurcation"]])
    om = np.array([float(r["Omega1"]) for r in rows if not r["bifurcation"]])
    assert st[om < h].all() and not st[om > h].any()
    mu = np.array([float(r["max_abs_multiplier"]) for r in rows if not r["bifurcation"]])
    assert np.all((mu < 1) == st.astype(bool))
    js = json.loads((tmp_path / "summary.json").read_text())
    assert [b["kind"] for b in js["bifurcations"]] == ["hopf"]
    assert js["hopf"]["frequency_over_Omega1"] == pytest.approx(0.51, abs=0.01)
    assert js["linear_onset_Omega1"] == pytest.approx(0.072854, rel=1e-5)
    assert [b["kind"] for b in js["linearised"]["bifurcations"]] == ["hopf"]
    for f in ("branch_linearised.csv", "response.png"):
        assert (tmp_path / f).stat().st_size > 0
    # F_mesh_max: the mesh force over the static M10/R1 is well above 1 (Fig. 9)
    F = np.array([float(r["F_mesh_max"]) for r in rows])
    assert np.all(F > 1.5)
