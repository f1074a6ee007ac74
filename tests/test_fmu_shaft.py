"""The Shaft FMU (fmus/Shaft.py), built and run through fmpy on both backends.

Exactness tests: the torque against docs/drivetrain.md eqs. (1)-(3) written out here
(independent of the FMU's code), tolerance 1e-13 relative (a few floating-point
operations); both backends call the same numba function, so they agree bit for bit.
Interface tests: ``fmpy validate``, the initialisation output T_start, parameter checks
(fmi2Error naming parameter, value and range).
"""
from __future__ import annotations

import math

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from helpers import start          # setupExperiment .. exitInitializationMode

RTOL = 1e-13
ERROR = 3
# value references = positions in the variable table of fmus/Shaft.py
(PHI_A, OM_A, PHI_B, OM_B, T, TWIST, SFROM, KT, G, D, L, DFROM, CT, ZETA, JREF, DELTA0,
 T_START) = range(17)


def test_fmpy_validate_reports_no_problems(fmu_path, backend):
    assert validate_fmu(str(fmu_path("Shaft", backend))) == []


def test_torque_given_stiffness_and_damping(open_fmu, fmu_path, backend):
    slave, log = open_fmu(fmu_path("Shaft", backend))
    k, c, d0 = 2.5e5, 12.0, 1.5e-3
    start(slave, reals=[(KT, k), (CT, c), (DELTA0, d0)], integers=[(SFROM, 1), (DFROM, 1)])
    for n, (pa, wa, pb, wb) in enumerate([(0.0, 0.0, 0.0, 0.0), (10.3, 400.0, 10.2987, 399.5),
                                          (-3.0, -20.0, -2.9, -21.0)]):
        slave.setReal([PHI_A, OM_A, PHI_B, OM_B], [pa, wa, pb, wb])
        torque, twist = slave.getReal([T, TWIST])
        # docs/drivetrain.md eq. (1)
        assert torque == pytest.approx(k * (pa - pb - d0) + c * (wa - wb), rel=RTOL, abs=1e-12)
        assert twist == pytest.approx(pa - pb - d0, rel=RTOL, abs=1e-18)
        slave.doStep(n * 1e-3, 1e-3)
        assert slave.getReal([T])[0] == torque   # static map: the step changes nothing
    assert log == []


def test_stiffness_from_geometry_and_damping_from_ratio(open_fmu, fmu_path, backend):
    slave, _ = open_fmu(fmu_path("Shaft", backend))
    Gm, d, Ls, zeta, J = 80e9, 0.04, 0.25, 0.02, 0.3
    start(slave, reals=[(G, Gm), (D, d), (L, Ls), (ZETA, zeta), (JREF, J)],
          integers=[(SFROM, 2), (DFROM, 2)])
    k = Gm * (math.pi * d ** 4 / 32) / Ls          # eq. (2): G J / L, J = pi d^4 / 32
    c = 2 * zeta * math.sqrt(k * J)                # eq. (3)
    slave.setReal([PHI_A, OM_A, PHI_B, OM_B], [1e-3, 5.0, 0.0, 0.0])
    assert slave.getReal([T])[0] == pytest.approx(k * 1e-3 + c * 5.0, rel=RTOL)


def test_initialisation_output_is_T_start_then_eq1(open_fmu, fmu_path, backend):
    slave, _ = open_fmu(fmu_path("Shaft", backend))
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([T_START, PHI_A, DELTA0], [42.0, 1.0, 0.0])
    assert slave.getReal([T]) == [42.0]        # what the gear pairs' equilibria see
    slave.exitInitializationMode()
    # after initialisation eq. (1) with the default k_t: the table's start value, steel
    # (G = E / (2 (1 + nu)), E = 211 GPa, nu = 0.3), d = 50 mm, L = 300 mm, eq. (2)
    k = 211e9 / 2.6 * (math.pi * 0.05 ** 4 / 32) / 0.3
    assert slave.getReal([T])[0] == pytest.approx(k * 1.0, rel=RTOL)


@pytest.mark.parametrize("vr, value, expected", [
    (KT, -1.0, "parameter 'k_t' = -1.0 N.m/rad is invalid; valid range: "
               "0 < k_t <= 1000000000000 N.m/rad"),
    (D, 0.0, "parameter 'd' = 0.0 m is invalid; valid range: 0 < d <= 10 m"),
    (ZETA, math.nan, "parameter 'zeta_t' = nan is invalid; valid range: 0 <= zeta_t <= 10"),
    (SFROM, 3, "parameter 'stiffness_from' = 3 is invalid; valid range: "
               "1 <= stiffness_from <= 2"),
])
def test_invalid_parameter_fails_initialisation_with_message(open_fmu, fmu_path, backend, vr,
                                                             value, expected):
    slave, log = open_fmu(fmu_path("Shaft", backend))
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    (slave.setInteger if isinstance(value, int) else slave.setReal)([vr], [value])
    with pytest.raises(FMICallException) as e:
        slave.exitInitializationMode()
    assert e.value.status == ERROR
    assert log == [(ERROR, "logStatusError", f"Shaft: {expected}")]
