"""FlexibleTrain FMU (paper section 4): validation, equality with the package's direct
ReducedTrain simulation, FMU state replay, bad input. Exactness tests (same kernels)."""
import math

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from gearfmu.physics.train.model import ReducedTrain, TrainParams

W0 = 4176.36358875631
OM = round(0.15 * W0, 6)
TM = 2 * math.pi / (32 * OM)
CR = 76.2e-6


def vrs(path):
    return {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}


def test_validate_and_ports(fmu_path):
    path = fmu_path("FlexibleTrain")
    assert validate_fmu(str(path)) == []
    by = {v.name: v for v in read_model_description(str(path)).modelVariables}
    for o in ("u1", "v1", "u2", "v2", "w", "F_mesh", "Fb1x", "Fb2y", "omega_motor", "omega_load"):
        assert by[o].causality == "output" and by[o].unit
    for p in ("d_A", "span_C", "motor_mass", "zeta_s", "n_modes", "gyroscopic", "clearance", "k0"):
        assert by[p].causality == "parameter" and by[p].description


def test_equals_direct_reduced_train(fmu_path):
    r = simulate_fmu(str(fmu_path("FlexibleTrain")), stop_time=8 * TM, output_interval=TM / 8,
                     output=["u1", "v1", "w", "omega_motor", "F_mesh"])
    m = ReducedTrain(TrainParams())
    s = m.simulate(m.static_state(OM), (0, 8 * TM), t_eval=r["time"])
    o = m.outputs(s.t, s.x)
    for n in ("u1", "v1", "w"):
        assert np.abs(r[n] - o[n]).max() < 1e-7 * CR, n
    assert np.abs(r["omega_motor"] - o["omega_motor"]).max() < 1e-7 * OM


def test_rollback_replays_bit_for_bit(open_fmu, fmu_path):
    path = fmu_path("FlexibleTrain")
    v = vrs(path)
    slave, _ = open_fmu(path)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    h = TM / 8
    for k in range(4):
        slave.doStep(k * h, h)
    s = slave.getFMUstate()
    out = [v[n] for n in ("u1", "v1", "w", "omega_load")]
    ref = []
    for k in range(4, 8):
        slave.doStep(k * h, h)
        ref.append(slave.getReal(out))
    slave.setFMUstate(s)
    again = []
    for k in range(4, 8):
        slave.doStep(k * h, h)
        again.append(slave.getReal(out))
    assert again == ref


def test_bad_geometry_fails_initialisation(open_fmu, fmu_path):
    path = fmu_path("FlexibleTrain")
    v = vrs(path)
    slave, log = open_fmu(path)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([v["d_A"]], [-0.01])
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    assert any("'d_A'" in m and "valid range" in m for _, _, m in log), log
