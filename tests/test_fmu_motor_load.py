"""The Motor and Load FMUs, built and run through fmpy.

Exactness tests: outputs against the closed-form torque laws written out here (independent
of ``fmus/Motor.py``), tolerance 1e-13 relative (the laws are a few floating-point
operations; the Kloss curve is evaluated in a rearranged form inside the FMU). Interface
tests: modelDescription content and ``fmpy validate``, parameter checks, causality
enforcement, FMU state, independence of instances. Every test runs on both backends (native
and pythonfmu: the ``backend`` fixture), with the same expected values and messages.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from helpers import (  # the Motor/Load value references and laws
    A, ERROR, LAW, M, M0, M10_NOM, M20, M20_NOM, M_K, M_STALL, OMEGA, OMEGA_NOLOAD,
    OMEGA_SYNC, S_K, load_law, motor_law, start)

RTOL = 1e-13


@pytest.fixture
def fmu_path(fmu_path, backend):
    """The session's FMU builder bound to this test's backend."""
    return lambda name: fmu_path(name, backend)


# ---------------------------------------------------------------- modelDescription
@pytest.mark.parametrize("name", ["Motor", "Load"])
def test_fmpy_validate_reports_no_problems(fmu_path, name):
    assert validate_fmu(str(fmu_path(name))) == []


@pytest.mark.parametrize("name", ["Motor", "Load"])
def test_model_description_is_complete(fmu_path, name, backend):
    md = read_model_description(str(fmu_path(name)))
    cs = md.coSimulation
    assert (cs.needsExecutionTool, cs.canGetAndSetFMUstate, cs.canSerializeFMUstate) == (
        False, True, True)
    assert md.author and md.version and md.description
    assert float(md.defaultExperiment.stepSize) == 1e-3
    units = {u.name: u for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units and v.declaredType is not None, v.name
        if v.causality == "parameter":
            assert v.start is not None and v.min is not None and v.max is not None, v.name
    omega = next(v for v in md.modelVariables if v.name == "omega")
    assert omega.displayUnit == "rpm"
    rpm = next(d for d in units["rad/s"].displayUnits if d.name == "rpm")
    assert rpm.factor == pytest.approx(60 / (2 * math.pi), rel=1e-15)
    assert units["N.m"].baseUnit.kg == 1 and units["N.m"].baseUnit.m == 2
    assert units["N.m"].baseUnit.s == -2
    (out,) = md.outputs
    assert out.variable.name == "M" and [d.name for d in out.dependencies] == ["omega"]
    assert [u.variable.name for u in md.initialUnknowns] == ["M"]
    with zipfile.ZipFile(fmu_path(name)) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        assert root.find("ModelStructure/Outputs/Unknown").get("dependenciesKind") == "dependent"
        names = set(z.namelist())
    assert f"binaries/linux64/{name}.so" in names
    if backend == "pythonfmu":
        assert "resources/gearfmu/__init__.py" in names
        assert f"resources/gearfmu_fmu_{name}.py" in names
    else:  # the binaries and the documentation are all there is (win64 and aarch64-linux
        # too where the cross compilers are installed; no sources/: docs/fmus.md)
        from gearfmu.fmi.native.build import platform_status
        expected = {"modelDescription.xml", f"binaries/linux64/{name}.so",
                    "documentation/index.html", "model.png"}
        if platform_status()["win64"] is None:
            expected.add(f"binaries/win64/{name}.dll")
        if platform_status()["aarch64-linux"] is None:
            expected.add(f"binaries/aarch64-linux/{name}.so")
        assert names == expected
    assert not any("__pycache__" in n for n in names)


# ---------------------------------------------------------------- closed forms
@pytest.mark.parametrize("law", [1, 2, 3])
def test_motor_simulate_fmu_with_input_signal(fmu_path, law):
    t = np.linspace(0.0, 1.0, 11)
    signal = np.array(list(zip(t, 900.0 * t)), dtype=[("time", float), ("omega", float)])
    res = simulate_fmu(str(fmu_path("Motor")), stop_time=1.0, output_interval=0.01,
                       input=signal, output=["omega", "M"], start_values={"law": law})
    # fmpy records an input one step late: row k holds the value applied at t[k-1] ...
    np.testing.assert_allclose(res["omega"][1:], np.interp(res["time"][:-1], t, 900.0 * t),
                               rtol=RTOL, atol=1e-9)
    # ... and M is computed from the input the FMU holds (direct feedthrough).
    np.testing.assert_allclose(res["M"], motor_law(law, res["omega"]), rtol=RTOL)
    assert len(res) == 101 and np.ptp(res["omega"]) > 800


def test_load_simulate_fmu_with_input_signal(fmu_path):
    t = np.linspace(0.0, 0.5, 6)
    signal = np.array(list(zip(t, 1000.0 * t)), dtype=[("time", float), ("omega", float)])
    res = simulate_fmu(str(fmu_path("Load")), stop_time=0.5, output_interval=0.01,
                       input=signal, output=["omega", "M"], start_values={"a": 2e-5})
    np.testing.assert_allclose(res["M"], load_law(res["omega"], a=2e-5), rtol=RTOL)
    assert res["M"][-1] - res["M"][0] > 4.0  # the quadratic part is really there


@pytest.mark.parametrize("law, params", [
    (1, {M0: -3.5}),
    (2, {M_STALL: 40.0, OMEGA_NOLOAD: 500.0}),
    (3, {M_K: 30.0, S_K: 0.1, OMEGA_SYNC: 314.159}),
])
def test_motor_fmu2slave_steps_match_closed_form(open_fmu, fmu_path, law, params):
    slave, log = open_fmu(fmu_path("Motor"))
    start(slave, reals=params.items(), integers=[(LAW, law)])
    names = {M0: "M0", M_STALL: "M_stall", OMEGA_NOLOAD: "omega_noload", M_K: "M_k",
             S_K: "s_k", OMEGA_SYNC: "omega_sync"}
    kwargs = {names[vr]: value for vr, value in params.items()}
    h = 1e-3
    for n, omega in enumerate(np.linspace(-50.0, 700.0, 40)):
        slave.setReal([OMEGA], [omega])
        before = slave.getReal([M])[0]  # direct feedthrough: valid before the step too
        slave.doStep(n * h, h)
        (torque,) = slave.getReal([M])
        assert torque == before
        assert torque == pytest.approx(motor_law(law, omega, **kwargs), rel=RTOL, abs=1e-12)
    assert log == []


def test_motor_kloss_at_synchronous_speed_is_zero_not_nan(open_fmu, fmu_path):
    slave, _ = open_fmu(fmu_path("Motor"))
    start(slave, reals=[(OMEGA, 875.0)], integers=[(LAW, 3)])
    assert slave.getReal([M]) == [0.0]


def test_motor_defaults_give_nominal_torque_near_nominal_speed(open_fmu, fmu_path):
    # the docstring's claim: DC law at 835.5 rad/s and Kloss at about 838.5 rad/s give M10
    slip = 0.2 * (5 - math.sqrt(21)) / 2  # M/M_k = 0.4 on the Kloss curve
    for law, omega in [(1, 0.0), (2, 835.5), (3, 875.0 * (1 - slip))]:
        slave, _ = open_fmu(fmu_path("Motor"), instance_name=f"law{law}")
        start(slave, reals=[(OMEGA, omega)], integers=[(LAW, law)])
        assert slave.getReal([M])[0] == pytest.approx(M10_NOM, rel=1e-12)


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("fmu, vr, value, expected", [
    ("Motor", S_K, 0.0, "parameter 's_k' = 0.0 is invalid; valid range: 0 < s_k <= 1"),
    ("Motor", OMEGA_NOLOAD, -1.0,
     "parameter 'omega_noload' = -1.0 rad/s is invalid; valid range: "
     "0 < omega_noload <= 100000 rad/s"),
    ("Motor", M0, math.nan, "parameter 'M0' = nan N.m is invalid; valid range: "
                            "-10000 <= M0 <= 10000 N.m"),
    ("Motor", LAW, 4, "parameter 'law' = 4 is invalid; valid range: 1 <= law <= 3"),
    ("Load", A, -1.0, "parameter 'a' = -1.0 N.m.s2 is invalid; valid range: "
                      "0 <= a <= 1000 N.m.s2"),
])
def test_invalid_parameter_fails_initialisation_with_message(open_fmu, fmu_path, fmu, vr,
                                                             value, expected):
    slave, log = open_fmu(fmu_path(fmu))
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    (slave.setInteger if isinstance(value, int) else slave.setReal)([vr], [value])
    with pytest.raises(FMICallException) as e:
        slave.exitInitializationMode()
    assert e.value.status == ERROR
    assert log == [(ERROR, "logStatusError", f"{fmu}: {expected}")]
    with pytest.raises(FMICallException) as e:  # the instance does not step afterwards
        slave.doStep(0.0, 1e-3)
    assert e.value.status == ERROR and "error state" in log[-1][2]


def test_errors_are_logged_with_debug_logging_off(open_fmu, fmu_path):
    # pythonfmu alone drops every message when loggingOn is false; the shim passes errors on
    slave, log = open_fmu(fmu_path("Load"), logging_on=False)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([M20], [1e9])
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    assert len(log) == 1 and "'M20' = 1000000000.0 N.m" in log[0][2]


def test_fixed_parameter_is_refused_after_initialisation(open_fmu, fmu_path):
    slave, log = open_fmu(fmu_path("Motor"))
    start(slave, integers=[(LAW, 2)])
    with pytest.raises(FMICallException) as e:
        slave.setInteger([LAW], [1])
    assert e.value.status == ERROR
    assert log == [(ERROR, "logStatusError",
                    "fmi2SetInteger refused: fixed parameter 'law' cannot be set in step "
                    "mode; fixed parameters can only be set before fmi2ExitInitializationMode")]
    assert slave.getInteger([LAW]) == [2]
    slave.doStep(0.0, 1e-3)  # the instance is still usable
    slave.setReal([M0], [7.0])  # the tunable one is accepted
    assert slave.getReal([M0]) == [7.0]


def test_outputs_and_nonfinite_inputs_are_refused(open_fmu, fmu_path):
    slave, log = open_fmu(fmu_path("Load"))
    start(slave, reals=[(OMEGA, 10.0)])
    for vr, value, what in [(M, 1.0, "output 'M'"), (OMEGA, math.inf, "'omega' = inf")]:
        with pytest.raises(FMICallException):
            slave.setReal([vr], [value])
        assert what in log[-1][2]
    # all or nothing: a refused call changes none of its variables
    with pytest.raises(FMICallException):
        slave.setReal([OMEGA, M], [20.0, 1.0])
    assert slave.getReal([OMEGA, M]) == [10.0, M20_NOM]


# ---------------------------------------------------------------- state, instances
def test_motor_state_rollback_and_serialization(open_fmu, fmu_path):
    slave, _ = open_fmu(fmu_path("Motor"), instance_name="a")
    start(slave, reals=[(OMEGA, 100.0)])
    slave.doStep(0.0, 0.1)
    state = slave.getFMUstate()
    blob = slave.serializeFMUstate(state)
    slave.setReal([M0, OMEGA], [-2.0, 5.0])
    slave.doStep(0.1, 0.1)
    slave.setFMUstate(state)
    assert slave.getReal([OMEGA, M0, M]) == [100.0, M10_NOM, M10_NOM]
    slave.doStep(0.1, 0.1)  # the restored time is 0.1: this is the next step
    slave.freeFMUstate(state)

    fresh, _ = open_fmu(fmu_path("Motor"), instance_name="b")
    start(fresh, integers=[(LAW, 1)])
    fresh.setFMUstate(fresh.deSerializeFMUstate(blob))
    assert fresh.getReal([OMEGA, M0, M]) == [100.0, M10_NOM, M10_NOM]
    fresh.doStep(0.1, 0.1)


def test_instances_with_different_parameters_are_independent(open_fmu, fmu_path):
    dc, _ = open_fmu(fmu_path("Motor"), instance_name="dc")
    kloss, _ = open_fmu(fmu_path("Motor"), instance_name="kloss")
    load, _ = open_fmu(fmu_path("Load"), instance_name="load")
    start(dc, reals=[(M_STALL, 50.0)], integers=[(LAW, 2)])
    start(kloss, reals=[(S_K, 0.3)], integers=[(LAW, 3)])
    start(load, reals=[(M20, 3.0), (A, 1e-4)])
    for n, omega in enumerate([0.0, 200.0, 400.0, 600.0]):
        for slave in (dc, kloss, load):
            slave.setReal([OMEGA], [omega])
            slave.doStep(n * 0.01, 0.01)
        assert dc.getReal([M])[0] == pytest.approx(motor_law(2, omega, M_stall=50.0), rel=RTOL)
        assert kloss.getReal([M])[0] == pytest.approx(motor_law(3, omega, s_k=0.3), rel=RTOL)
        assert load.getReal([M])[0] == pytest.approx(load_law(omega, 3.0, 1e-4), rel=RTOL)
