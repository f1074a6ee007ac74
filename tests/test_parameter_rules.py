"""The parameter rules are written once (gearfmu.physics.params: the fields' Bounds and the
Relations; the FMU variable tables for the components without a Python parameter class):
for the same bad value, the Python ParameterError and the FMU's fmi2Error log message are
the same text, on both backends.

Expected texts are not written here: each case compares the message of one implementation
(the Python API) with the other (the FMU's kernels and its C or Python layer), so a rule
changed on one side only fails the test."""
from __future__ import annotations

import pytest
from fmpy.fmi1 import FMICallException

from gearfmu.errors import ParameterError
from gearfmu.fmus._gearpair import params_from_values, values_from_params
from gearfmu.physics.params import (CLEARANCE, STIFFNESS_SUM, UNBALANCE, GearPairParams,
                                    clearance_fits, stiffness_sum_fits, unbalance_fits)

ERROR = 3                                           # fmi2Error

#: bad GearPair6 parameter values: (FMU parameter values set, the rule they break)
GEARPAIR_CASES = [
    ({"clearance": 0.02}, "range"),                 # above the Bound's 0.01 m
    ({"viscosity": 0.0}, "range"),                  # open lower end
    ({"zeta_g": 1.0}, "range"),                     # open upper end
    ({"k_cos2": -1.5}, "range"),                    # one amplitude of a harmonics tuple
    ({"diameter": 0.01, "clearance": 0.006}, "clearance"),   # Cr < D/2 = 0.005
    ({"k_cos1": 0.7, "k_sin1": 0.4}, "ksum"),       # sum |k| = 1.1
    ({"unbalance1": 1e-4}, "unbalance"),            # >= Cr = 7.62e-5
    ({"unbalance2": 8e-5}, "unbalance"),
]


def _python_message(values: dict) -> str:
    """The Python API's ParameterError for the FMU's parameter values."""
    with pytest.raises(ParameterError) as e:
        params_from_values({**values_from_params(GearPairParams()), **values})
    return str(e.value)


def _fmu_message(open_fmu, path, values: dict) -> str:
    from fmpy import read_model_description
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave, log = open_fmu(path)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr[k] for k in values], list(values.values()))
    with pytest.raises(FMICallException) as e:
        slave.exitInitializationMode()
    assert e.value.status == ERROR
    errors = [m for st, _, m in log if st == ERROR]
    assert errors, log
    return errors[-1]


@pytest.mark.parametrize("values,rule", GEARPAIR_CASES,
                         ids=[",".join(v) for v, _ in GEARPAIR_CASES])
def test_gearpair6_error_text_is_the_python_parameter_error(open_fmu, fmu_path, backend,
                                                             values, rule):
    expected = _python_message(values)
    got = _fmu_message(open_fmu, fmu_path("GearPair6", backend), values)
    # the FMU may name the call before the message; the message itself is the same text
    assert got == expected or got.endswith(": " + expected), (got, expected)


def test_motor_error_text_is_its_table_rule(open_fmu, fmu_path):
    """Motor has no Python parameter class: its rule is its variable table, whose check the
    pythonfmu slave and the scenario loader raise as ParameterError; the native binary's C
    layer prints the same text."""
    from gearfmu.fmus.Motor import Motor
    path = fmu_path("Motor", "native")
    for name, bad in (("M_stall", 0.0), ("s_k", 1.5), ("omega_sync", -1.0), ("M0", 2e4)):
        expected = Motor.table[name].problem(bad)
        assert expected.startswith("parameter ") and f"{name!r} = {bad!r}" in expected
        got = _fmu_message(open_fmu, path, {name: bad})
        assert got == expected or got.endswith(": " + expected), (got, expected)


def test_relations_and_predicates():
    """The relations' predicates hold exactly at the rule's boundary, and their errors are
    their kernels' templates formatted (printf's %g is Python's :g for these values)."""
    assert clearance_fits(0.0049, 0.01) and not clearance_fits(0.005, 0.01)
    assert stiffness_sum_fits(0.999) and not stiffness_sum_fits(1.0)
    assert unbalance_fits(7e-5, 7.62e-5) and not unbalance_fits(7.62e-5, 7.62e-5)
    assert str(CLEARANCE.error(0.006, 0.005)) == CLEARANCE.template.format(0.006, 0.005)
    assert str(STIFFNESS_SUM.error(1.1)) == STIFFNESS_SUM.template.format(1.1)
    assert str(UNBALANCE[1].error(8e-5, 7.62e-5)) == UNBALANCE[1].template.format(8e-5, 7.62e-5)


def _outside(v):
    """Values just outside the variable's range at each finite end (and at an open end, the
    end itself)."""
    out = []
    for end, is_open, sign in ((v.min, v.min_open, -1), (v.max, v.max_open, 1)):
        out.append(end if is_open else end + sign * max(abs(end), 1.0) * 1e-3)
    return [int(x) if v.type == "Integer" else float(x) for x in out]


def test_every_gearpair_range_is_the_python_rule():
    """Every ranged GearPair6 parameter, just outside each end: the variable table's check
    (the text the C layer and the pythonfmu slave print) is the Python ParameterError."""
    from gearfmu.fmus.GearPair6 import GearPair6
    names = [v.name for v in GearPair6.table if v.causality == "parameter"
             and v.min is not None and v.name not in ("rtol", "atol", "max_steps",
                                                      "mesh_samples", "bearing_model",
                                                      "mesh_damping", "omega1_start",
                                                      "phi1_start")]
    assert len(names) == 31                 # 19 fields + 4 harmonics tuples x 3
    for name in names:
        v = GearPair6.table[name]
        for bad in _outside(v):
            assert _python_message({name: bad}) == v.problem(bad), (name, bad)


def test_train_geometry_ranges_are_the_python_rule():
    """FlexibleTrain's geometry parameters: TrainGeometry's ParameterError is the table's."""
    from gearfmu.fmus.FlexibleTrain import FlexibleTrain
    from gearfmu.physics.train.shaft import GEOMETRY_BOUNDS, TrainGeometry
    for name in GEOMETRY_BOUNDS:
        v = FlexibleTrain.table[name]
        for bad in _outside(v):
            with pytest.raises(ParameterError) as e:
                TrainGeometry(**{name: bad})
            assert str(e.value) == v.problem(bad), (name, bad)
